//! Files that railrig reads from users and writes for them, handled so that a hostile or
//! mistaken path cannot hang, exhaust or destroy anything.
//!
//! - [`read_text`] and [`open_regular`] read only regular files: a FIFO would block the reader
//!   forever and `/dev/zero` would grow it without end, so both are refused before a byte is
//!   read, and a text input larger than its kind's cap is refused by its size.
//! - [`Pending`] and [`write_atomic`] write an output to a temporary file in the target's own
//!   folder and rename it into place when it is complete: a reader never sees half a file, a
//!   failed write (a full disk) leaves nothing behind, and a symlink at the target is replaced,
//!   never followed.
//! - [`same_file`] compares two paths by device and inode, so `out ./out` and a hard link are
//!   the same file however they are spelt.
//! - [`toml_error`] says where a TOML file is wrong without quoting it: a config option pointed
//!   at `/etc/shadow` must not print its first line.
//! - [`one_line`] says an error and its causes on one line, each once: a message that already
//!   quotes its cause is not followed by the cause again.
//! - [`FolderLock`] keeps a second process out of an output folder another one is writing (two
//!   cluster tasks given one shard, a study started twice).

use std::fs::File;
use std::io::{self, Read, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Largest text input of the small kinds: daemon configs, vehicle files, gain files, study
/// specs, damper tables, FMU maps. The largest checked-in one is under 40 KiB; a file a
/// hundred times larger is not one of them.
pub const TEXT_MAX_BYTES: u64 = 4 << 20;

/// What kind of file system object a path is, for a message.
fn kind_of(t: std::fs::FileType) -> &'static str {
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Opens `path` for reading if it is a regular file (symlinks to one are followed).
///
/// The open itself cannot block: it is made non-blocking (a FIFO without a writer would
/// otherwise wait in `open(2)`), the descriptor is checked by `fstat` (no window between a check
/// and the open), and only then made blocking again for ordinary reads.
pub fn open_regular(path: &Path) -> io::Result<File> {
    let f = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path)?;
    let t = f.metadata()?.file_type();
    if !t.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{}: railrig reads its inputs from regular files only", kind_of(t)),
        ));
    }
    // SAFETY: fcntl on a descriptor this function owns; F_GETFL/F_SETFL touch only its flags.
    let fd = std::os::fd::AsRawFd::as_raw_fd(&f);
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 || unsafe { libc::fcntl(fd, libc::F_SETFL, flags & !libc::O_NONBLOCK) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(f)
}

/// Reads a regular file of at most `max_bytes` as UTF-8 text. The error's message does not
/// repeat the path: callers name the file once, in front of it.
pub fn read_text(path: &Path, max_bytes: u64) -> io::Result<String> {
    let bytes = read_bytes(path, max_bytes)?;
    String::from_utf8(bytes).map_err(|e| {
        io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()))
    })
}

/// Reads a regular file of at most `max_bytes`.
pub fn read_bytes(path: &Path, max_bytes: u64) -> io::Result<Vec<u8>> {
    let f = open_regular(path)?;
    let len = f.metadata()?.len();
    let too_large = |len: u64| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{len} bytes, more than the {max_bytes} a file of this kind may have"),
        )
    };
    if len > max_bytes {
        return Err(too_large(len));
    }
    let mut out = Vec::with_capacity(len as usize);
    // A file that grows while it is read is still cut at the cap.
    f.take(max_bytes + 1).read_to_end(&mut out)?;
    if out.len() as u64 > max_bytes {
        return Err(too_large(out.len() as u64));
    }
    Ok(out)
}

/// A file's content fingerprint, `fnv1a64:` and 16 hex digits (FNV-1a over the bytes): names
/// which version of a config, vehicle or gain file a run used, in reports and `rig run --check`.
/// It identifies, it does not protect: the checks that a file is what it claims are its loader's.
pub fn fingerprint(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    format!("fnv1a64:{h:016x}")
}

/// `e` and its causes on one line (`a: b: c`), a cause whose text is already in the line
/// left out: the one-line error every railrig command prints.
pub fn one_line(e: &(dyn std::error::Error + 'static)) -> String {
    let mut line = String::new();
    let mut cause = Some(e);
    while let Some(c) = cause {
        let text = c.to_string();
        if !text.is_empty() && !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        cause = c.source();
    }
    line
}

/// Where a TOML document is wrong, as `line L, column C: message`, without the source line the
/// parser's own `Display` quotes (the file may not be the user's to show).
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim_end();
    match e.span() {
        Some(span) => {
            let at = span.start.min(text.len());
            let before = text.get(..at).unwrap_or("");
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("line {line}, column {column}: {message}")
        }
        None => message.to_string(),
    }
}

/// Parses TOML text into `T`, the error in [`toml_error`]'s form.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    toml::from_str(text).map_err(|e| toml_error(text, &e))
}

/// True if both paths exist and are the same file (device and inode; symlinks followed).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// An output being written: a temporary file beside its target, renamed into place by
/// [`Pending::commit`]. Dropped without a commit (an error, a panic, a full disk), it removes
/// the temporary file: nothing half written is left under either name.
#[derive(Debug)]
pub struct Pending {
    tmp: PathBuf,
    path: PathBuf,
    armed: bool,
    /// The target is a character device or a FIFO (`--out /dev/null`, `/dev/stdout`, a pipe),
    /// written in place: renaming onto it would replace the device node with a file.
    direct: bool,
}

static SERIAL: AtomicU64 = AtomicU64::new(0);

impl Pending {
    /// Creates the temporary file for `path` (mode 0644, created new: never an existing file
    /// or a symlink's target) and returns it with its guard.
    ///
    /// A character device or a FIFO at `path` (`/dev/null`, `/dev/stdout`, a named pipe) is
    /// opened and written in place, as a user who names one means; a block device or a socket
    /// is refused.
    pub fn create(path: &Path) -> io::Result<(File, Pending)> {
        use std::os::unix::fs::FileTypeExt;
        if let Ok(m) = std::fs::symlink_metadata(path) {
            let t = m.file_type();
            if t.is_dir() {
                return Err(io::Error::new(io::ErrorKind::IsADirectory, "a directory is in the way"));
            }
            if t.is_block_device() || t.is_socket() {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "a block device or a socket is in the way, not an output file",
                ));
            }
            if t.is_char_device() || t.is_fifo() {
                let f = std::fs::OpenOptions::new().write(true).open(path)?;
                let pending = Pending { tmp: PathBuf::new(), path: path.to_path_buf(), armed: false, direct: true };
                return Ok((f, pending));
            }
        }
        let name = path
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "not a file name"))?
            .to_string_lossy();
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let n = SERIAL.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
        let f = std::fs::OpenOptions::new()
            .write(true)
            .read(true)
            .create_new(true)
            .mode(0o644)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&tmp)?;
        Ok((f, Pending { tmp, path: path.to_path_buf(), armed: true, direct: false }))
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the temporary file onto the target (replacing a file or a symlink there, never
    /// writing through it). `file`, if given, is synced to the disk first.
    pub fn commit(mut self, file: Option<&File>) -> io::Result<()> {
        if self.direct {
            // Written in place: nothing to rename, and a device or a pipe has no disk to sync.
            return Ok(());
        }
        if let Some(f) = file {
            f.sync_all()?;
        }
        std::fs::rename(&self.tmp, &self.path)?;
        self.armed = false;
        Ok(())
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Creates (or truncates) `path` for a live recording, written in place so that what was written
/// before a crash or a power loss is there under its name. A symlink at the target is refused,
/// never written through (`O_NOFOLLOW`); so is anything but a regular file.
pub fn create_in_place(path: &Path) -> io::Result<File> {
    let f = std::fs::OpenOptions::new()
        .write(true)
        .read(true)
        .create(true)
        .truncate(false)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::ELOOP) {
                io::Error::new(io::ErrorKind::InvalidInput, "a symlink: railrig does not write through one")
            } else {
                e
            }
        })?;
    let t = f.metadata()?.file_type();
    if !t.is_file() {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("{}: not a file to write", kind_of(t))));
    }
    f.set_len(0)?;
    Ok(f)
}

/// An exclusive `flock(2)` on `DIR/.lock`, held until dropped (or the process ends, however it
/// ends: the kernel releases it, so a killed holder leaves no stale lock). The file holds the
/// holder's PID, for the message of the one refused.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

impl FolderLock {
    /// Name of the lock file inside the folder.
    pub const FILE: &'static str = ".lock";

    /// Takes the lock on `dir` (which must exist), or says who holds it; never waits.
    pub fn take(dir: &Path) -> io::Result<Self> {
        let path = dir.join(Self::FILE);
        let mut f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o644)
            .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
            .open(&path)?;
        match f.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut pid = String::new();
                let _ = (&f).take(32).read_to_string(&mut pid);
                let pid = pid.trim();
                let by = if pid.is_empty() { String::new() } else { format!(" (pid {pid})") };
                return Err(io::Error::new(
                    io::ErrorKind::WouldBlock,
                    format!("in use by another process{by}: one writer per folder"),
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(e),
        }
        f.set_len(0)?;
        writeln!(f, "{}", std::process::id())?;
        Ok(Self { _file: f })
    }
}

/// Writes `contents` to `path` whole or not at all ([`Pending`]).
pub fn write_atomic(path: &Path, contents: impl AsRef<[u8]>) -> io::Result<()> {
    let (mut f, pending) = Pending::create(path)?;
    f.write_all(contents.as_ref())?;
    f.flush()?;
    pending.commit(None)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// An error whose message quotes its cause, as `thiserror`'s `"{path}: {source}"` does.
    #[derive(Debug)]
    struct Quoting {
        path: String,
        source: io::Error,
    }
    impl std::fmt::Display for Quoting {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "{}: {}", self.path, self.source)
        }
    }
    impl std::error::Error for Quoting {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.source)
        }
    }

    #[derive(Debug)]
    struct Outer(Quoting);
    impl std::fmt::Display for Outer {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("loading the run")
        }
    }
    impl std::error::Error for Outer {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn one_line_says_each_cause_once() {
        let e = Outer(Quoting { path: "v.toml".into(), source: io::Error::other("gone") });
        assert_eq!(one_line(&e), "loading the run: v.toml: gone");
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fileio-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_fifo_or_dev_null_is_written_in_place_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let d = dir("fifo");
        let fifo = d.join("out.pipe");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(&fifo).unwrap())
        };
        write_atomic(&fifo, b"report\n").unwrap();
        assert_eq!(reader.join().unwrap(), b"report\n");
        assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO was replaced");
        // `--out /dev/null`: discarded, and /dev/null stays the device.
        write_atomic(Path::new("/dev/null"), b"discarded").unwrap();
        assert!(std::fs::symlink_metadata("/dev/null").unwrap().file_type().is_char_device());
        assert_eq!(std::fs::read("/dev/null").unwrap(), b"");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_folder_lock_refuses_a_second_holder_and_names_the_first() {
        let d = dir("lock");
        let first = FolderLock::take(&d).unwrap();
        let e = FolderLock::take(&d).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::WouldBlock);
        assert!(e.to_string().contains(&format!("(pid {})", std::process::id())), "{e}");
        drop(first);
        FolderLock::take(&d).unwrap();
    }

    #[test]
    fn devices_fifos_and_directories_are_refused_before_any_read() {
        let d = dir("special");
        let e = read_text(Path::new("/dev/zero"), TEXT_MAX_BYTES).unwrap_err().to_string();
        assert!(e.contains("a character device"), "{e}");
        let fifo = d.join("x.mcap");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path this test owns.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let t0 = std::time::Instant::now();
        let e = open_regular(&fifo).unwrap_err().to_string();
        assert!(e.contains("a FIFO"), "{e}");
        assert!(t0.elapsed().as_secs() < 2, "the open of a FIFO returned at once");
        let e = read_text(&d, TEXT_MAX_BYTES).unwrap_err().to_string();
        assert!(e.contains("a directory"), "{e}");
    }

    #[test]
    fn a_file_over_its_cap_is_refused_by_its_size() {
        let d = dir("cap");
        let p = d.join("big.toml");
        std::fs::write(&p, vec![b'#'; 1001]).unwrap();
        let e = read_text(&p, 1000).unwrap_err().to_string();
        assert!(e.contains("1001 bytes, more than the 1000"), "{e}");
        assert_eq!(read_text(&p, 1001).unwrap().len(), 1001);
    }

    #[test]
    fn toml_errors_say_where_without_quoting_the_file() {
        let text = "a = 1\nroot:$6$secret:19000:0:99999:7:::\n";
        let e = toml::from_str::<toml::Table>(text).unwrap_err();
        let m = toml_error(text, &e);
        assert!(m.starts_with("line 2, column "), "{m}");
        assert!(!m.contains("secret"), "{m}");
    }

    /// `DIR/victim.txt` holding "keep", and a symlink `DIR/NAME` to it.
    fn victim_behind(d: &Path, name: &str) -> (PathBuf, PathBuf) {
        let victim = d.join("victim.txt");
        std::fs::write(&victim, "keep").unwrap();
        let link = d.join(name);
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        (victim, link)
    }

    #[test]
    fn an_atomic_write_replaces_a_symlink_and_never_writes_through_it() {
        let (victim, out) = victim_behind(&dir("symlink"), "passive.mcap");
        write_atomic(&out, "new").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "new");
        assert!(!std::fs::symlink_metadata(&out).unwrap().file_type().is_symlink());
    }

    #[test]
    fn a_live_recording_refuses_a_symlink_and_a_fifo() {
        let d = dir("inplace");
        let (victim, out) = victim_behind(&d, "drive.mcap");
        let e = create_in_place(&out).unwrap_err().to_string();
        assert!(e.contains("symlink"), "{e}");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        let fifo = d.join("f.mcap");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path this test owns.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(create_in_place(&fifo).is_err());
        let plain = d.join("plain.log");
        std::fs::write(&plain, "old contents").unwrap();
        drop(create_in_place(&plain).unwrap());
        assert_eq!(std::fs::read(&plain).unwrap().len(), 0);
    }

    #[test]
    fn an_uncommitted_output_leaves_nothing_behind() {
        let d = dir("drop");
        let out = d.join("run.mcap");
        {
            let (mut f, _pending) = Pending::create(&out).unwrap();
            f.write_all(b"half").unwrap();
        }
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
    }

    #[test]
    fn the_same_file_is_found_by_inode_whatever_its_spelling() {
        let d = dir("same");
        let a = d.join("same.mcap");
        std::fs::write(&a, "x").unwrap();
        let dotted = d.join(".").join("same.mcap");
        assert!(same_file(&a, &dotted));
        let link = d.join("hard.mcap");
        std::fs::hard_link(&a, &link).unwrap();
        assert!(same_file(&a, &link));
        assert!(!same_file(&a, &d.join("missing.mcap")));
    }
}
