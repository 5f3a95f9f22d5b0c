//! Rotated recordings: `NAME-0000.EXT`, `NAME-0001.EXT`, … beside the name given, and the disk
//! budget of a logger that runs for the life of a train (`rig log --keep`).

use std::path::{Path, PathBuf};

/// The `k`-th file of a rotation of `base` (`base` itself when not rotating).
pub fn numbered(base: &Path, k: usize, rotating: bool) -> PathBuf {
    if !rotating {
        return base.to_path_buf();
    }
    let (stem, ext) = stem_ext(base);
    base.with_file_name(format!("{stem}-{k:04}{ext}"))
}

fn stem_ext(base: &Path) -> (String, String) {
    let stem = base.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let ext = base.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
    (stem, ext)
}

/// The rotation's files already on disk, by number, oldest first.
pub fn existing(base: &Path) -> Vec<(usize, PathBuf)> {
    let (stem, ext) = stem_ext(base);
    let dir = match base.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let prefix = format!("{stem}-");
    let mut found: Vec<(usize, PathBuf)> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let digits = name.strip_prefix(&prefix)?.strip_suffix(&ext)?;
            let k =
                (digits.len() >= 4 && digits.bytes().all(|b| b.is_ascii_digit())).then(|| digits.parse().ok())??;
            Some((k, base.with_file_name(name)))
        })
        .collect();
    found.sort();
    found
}

/// The first free number: a restarted logger continues the rotation instead of overwriting it.
pub fn next_free(base: &Path) -> usize {
    existing(base).last().map_or(0, |(k, _)| k + 1)
}

/// Deletes the oldest files of the rotation until at most `keep` remain; returns how many went.
/// A file that cannot be removed is reported and kept (the logger goes on).
pub fn prune(base: &Path, keep: usize) -> usize {
    let files = existing(base);
    let excess = files.len().saturating_sub(keep);
    let mut removed = 0;
    for (_, p) in files.into_iter().take(excess) {
        match std::fs::remove_file(&p) {
            Ok(()) => removed += 1,
            Err(e) => tracing::warn!(file = %p.display(), error = %e, "cannot remove an old recording"),
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rotation_continues_after_a_restart_and_keeps_its_budget() {
        let dir = std::env::temp_dir().join(format!("railrig-rotation-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let base = dir.join("state.mcap");
        assert_eq!(next_free(&base), 0);
        for k in [0, 1, 2, 7] {
            std::fs::write(numbered(&base, k, true), b"x").unwrap();
        }
        // Files of another rotation or name are not ours.
        std::fs::write(dir.join("state-12.mcap"), b"x").unwrap();
        std::fs::write(dir.join("other-0009.mcap"), b"x").unwrap();
        std::fs::write(dir.join("state-0009.log"), b"x").unwrap();
        assert_eq!(next_free(&base), 8);
        assert_eq!(prune(&base, 2), 2);
        let left: Vec<usize> = existing(&base).into_iter().map(|(k, _)| k).collect();
        assert_eq!(left, vec![2, 7]);
        assert!(dir.join("other-0009.mcap").exists() && dir.join("state-12.mcap").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
