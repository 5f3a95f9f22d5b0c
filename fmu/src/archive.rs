//! The FMU archive, opened as untrusted input.
//!
//! An FMU is a zip file from somebody else's tool. Before anything is written, every entry is
//! checked: no absolute path, no `..`, no symlink, at most [`Limits::max_entries`] entries and
//! [`Limits::max_total_bytes`] declared uncompressed bytes. Extraction goes into a private
//! temporary directory (mode 0700, removed on drop) and counts the bytes really inflated, so an
//! entry whose header lies about its size is stopped at the same cap.

use std::fs;
use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
use std::path::{Component, Path, PathBuf};

/// Caps on what an archive may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Most entries (files and folders).
    pub max_entries: usize,
    /// Most uncompressed bytes over all entries.
    pub max_total_bytes: u64,
}

impl Default for Limits {
    /// 65 536 entries and 2 GiB: more than any vehicle model's FMU with its resources, far less
    /// than a zip bomb expands to.
    fn default() -> Self {
        Self { max_entries: 65_536, max_total_bytes: 2 << 30 }
    }
}

/// Why an archive is refused.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path} is not a zip archive (an FMU is one): {reason}")]
    NotZip { path: PathBuf, reason: String },
    #[error("{path} has {count} entries, more than the {max} an FMU may have")]
    TooManyEntries { path: PathBuf, count: usize, max: usize },
    #[error("{path} expands to more than {max} bytes: refused (a zip bomb, or not an FMU)")]
    TooLarge { path: PathBuf, max: u64 },
    #[error("{path}: entry \"{entry}\" {why}: refused before anything was extracted")]
    UnsafeEntry { path: PathBuf, entry: String, why: &'static str },
    #[error("{path}: {what}")]
    Extract { path: PathBuf, what: String },
}

/// An extracted archive; the directory is removed on drop.
#[derive(Debug)]
pub struct Extracted {
    dir: PathBuf,
}

impl Extracted {
    /// The directory the archive was extracted into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for Extracted {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.dir);
    }
}

/// Checks every entry of the archive at `path`, then extracts it into a new private directory
/// under `parent` (the system's temporary directory for [`crate::Fmu::open`]).
pub fn extract(path: &Path, limits: Limits, parent: &Path) -> Result<Extracted, ArchiveError> {
    let file = fs::File::open(path).map_err(|source| ArchiveError::Read { path: path.into(), source })?;
    let mut zip =
        zip::ZipArchive::new(file).map_err(|e| ArchiveError::NotZip { path: path.into(), reason: e.to_string() })?;
    if zip.len() > limits.max_entries {
        return Err(ArchiveError::TooManyEntries { path: path.into(), count: zip.len(), max: limits.max_entries });
    }
    // Every entry is checked before the first byte is written.
    let mut declared: u64 = 0;
    let mut names = Vec::with_capacity(zip.len());
    for i in 0..zip.len() {
        let entry = zip.by_index_raw(i).map_err(|e| extract_error(path, e))?;
        let raw_name = String::from_utf8_lossy(entry.name_raw()).into_owned();
        let unsafe_entry =
            |why| ArchiveError::UnsafeEntry { path: path.into(), entry: crate::clip(&raw_name, 120), why };
        if entry.is_symlink() {
            return Err(unsafe_entry("is a symbolic link"));
        }
        let relative = safe_relative(&raw_name).ok_or_else(|| unsafe_entry("is absolute or walks out with \"..\""))?;
        declared = declared.saturating_add(entry.size());
        if declared > limits.max_total_bytes {
            return Err(ArchiveError::TooLarge { path: path.into(), max: limits.max_total_bytes });
        }
        names.push((relative, entry.is_dir()));
    }
    let dir = private_temp_dir(parent).map_err(|e| ArchiveError::Extract { path: path.into(), what: e })?;
    let extracted = Extracted { dir };
    let mut budget = limits.max_total_bytes;
    let mut buf = vec![0u8; 64 << 10];
    for (i, (relative, is_dir)) in names.iter().enumerate() {
        let target = extracted.dir.join(relative);
        let io = |e: std::io::Error| ArchiveError::Extract {
            path: path.into(),
            what: format!("{}: {e}", relative.display()),
        };
        if *is_dir {
            fs::DirBuilder::new().recursive(true).mode(0o700).create(&target).map_err(io)?;
            continue;
        }
        if let Some(parent) = target.parent() {
            fs::DirBuilder::new().recursive(true).mode(0o700).create(parent).map_err(io)?;
        }
        let mut entry = zip.by_index(i).map_err(|e| extract_error(path, e))?;
        // create_new with O_NOFOLLOW: a name that appears twice, or anything already there, is
        // not written through.
        let mut out = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&target)
            .map_err(io)?;
        loop {
            let n = entry.read(&mut buf).map_err(io)?;
            if n == 0 {
                break;
            }
            budget = budget
                .checked_sub(n as u64)
                .ok_or(ArchiveError::TooLarge { path: path.into(), max: limits.max_total_bytes })?;
            out.write_all(&buf[..n]).map_err(io)?;
        }
    }
    Ok(extracted)
}

/// The entry's path as a relative path of normal components, or `None` if it is absolute,
/// walks up, or is empty.
fn safe_relative(name: &str) -> Option<PathBuf> {
    if name.contains('\\') || name.contains('\0') {
        return None;
    }
    let p = Path::new(name);
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::Normal(s) => out.push(s),
            Component::CurDir => {}
            Component::ParentDir | Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    (!out.as_os_str().is_empty()).then_some(out)
}

fn private_temp_dir(parent: &Path) -> Result<PathBuf, String> {
    let template = parent.join("railrig-fmu-XXXXXX");
    let mut bytes = template.into_os_string().into_encoded_bytes();
    bytes.push(0);
    // SAFETY: `bytes` is a NUL-terminated template that mkdtemp rewrites in place.
    let p = unsafe { libc::mkdtemp(bytes.as_mut_ptr().cast()) };
    if p.is_null() {
        return Err(format!("cannot create a temporary directory: {}", std::io::Error::last_os_error()));
    }
    bytes.pop();
    // SAFETY: the bytes came from an OsString and mkdtemp only replaced ASCII X's.
    Ok(PathBuf::from(unsafe { std::ffi::OsString::from_encoded_bytes_unchecked(bytes) }))
}

fn extract_error(path: &Path, e: zip::result::ZipError) -> ArchiveError {
    ArchiveError::Extract { path: path.into(), what: e.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_plain_relative_paths_are_safe() {
        assert_eq!(safe_relative("binaries/x86_64-linux/a.so"), Some(PathBuf::from("binaries/x86_64-linux/a.so")));
        assert_eq!(safe_relative("./resources/y.txt"), Some(PathBuf::from("resources/y.txt")));
        for bad in ["../evil", "resources/../../evil", "/etc/passwd", "a\\..\\b", "", "."] {
            assert_eq!(safe_relative(bad), None, "{bad}");
        }
    }
}
