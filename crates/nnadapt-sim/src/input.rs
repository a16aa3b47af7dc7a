//! The one way the simulator opens an input file (a URDF named by a scenario
//! or by the C ABI). A path may name a FIFO (reading blocks until a writer
//! comes, and a blocked `read` ignores SIGTERM), `/dev/zero` (endless; `stat`
//! says 0 bytes), a socket, a folder or a symlink loop. So: open without
//! blocking (`O_NONBLOCK`), ask the open descriptor what it is (`fstat`:
//! the answer is about the file read, not about a name that may change),
//! refuse all but regular files, and read at most `limit` bytes (one byte
//! more is asked, so a file that grows while read is caught too). Python's
//! twin is `python/nnadapt/inputs.py`.

use std::fs::File;
use std::io::{ErrorKind, Read};
use std::path::Path;

/// Largest input file read (64 MiB): robot descriptions are kilobytes to a few megabytes.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// The UTF-8 text of the regular file `path`, at most `limit` bytes; otherwise why not, in a few
/// words meant to follow the file's name ("no such file", "is a FIFO (named pipe), expected a regular file").
pub fn read_input(path: &Path, limit: u64) -> Result<String, String> {
    let file = open(path)?;
    let meta = file.metadata().map_err(|e| format!("cannot read: {}", plain(&e)))?;
    let kind = file_kind(&meta);
    if let Some(kind) = kind {
        return Err(format!("is {kind}, expected a regular file"));
    }
    if meta.len() > limit {
        return Err(format!("{} bytes, more than the {limit} an input file may have", meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(|e| format!("cannot read: {}", plain(&e)))?;
    if bytes.len() as u64 > limit {
        return Err(format!("more than the {limit} bytes an input file may have"));
    }
    String::from_utf8(bytes).map_err(|e| format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()))
}

#[cfg(unix)]
fn open(path: &Path) -> Result<File, String> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => "a symlink loop (a link that leads back to itself)".to_string(),
            _ if e.kind() == ErrorKind::NotFound => "no such file".to_string(),
            _ => format!("cannot read: {}", plain(&e)),
        })
}

#[cfg(not(unix))]
fn open(path: &Path) -> Result<File, String> {
    File::open(path).map_err(|e| if e.kind() == ErrorKind::NotFound { "no such file".to_string() } else { format!("cannot read: {}", plain(&e)) })
}

/// What a file that is not a regular file is, in words; `None` for a regular file.
fn file_kind(meta: &std::fs::Metadata) -> Option<&'static str> {
    let t = meta.file_type();
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some("a folder");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some("a FIFO (named pipe)");
        }
        if t.is_char_device() {
            return Some("a character device");
        }
        if t.is_block_device() {
            return Some("a block device");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a regular file")
}

/// An OS error without Rust's " (os error N)" tail.
fn plain(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_folders_and_loops_are_refused_without_reading() {
        assert_eq!(read_input(Path::new("/dev/zero"), MAX_INPUT_BYTES).unwrap_err(), "is a character device, expected a regular file");
        assert_eq!(read_input(Path::new("/"), MAX_INPUT_BYTES).unwrap_err(), "is a folder, expected a regular file");
        assert_eq!(read_input(Path::new("/no/such/file.urdf"), MAX_INPUT_BYTES).unwrap_err(), "no such file");
        let dir = std::env::temp_dir().join(format!("nnadapt-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let link = dir.join("loop.urdf");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&link, &link).unwrap();
        assert_eq!(read_input(&link, MAX_INPUT_BYTES).unwrap_err(), "a symlink loop (a link that leads back to itself)");
        let big = dir.join("big.urdf");
        std::fs::write(&big, "x".repeat(11)).unwrap();
        assert_eq!(read_input(&big, 10).unwrap_err(), "11 bytes, more than the 10 an input file may have");
        assert_eq!(read_input(&big, 11).unwrap(), "x".repeat(11));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
