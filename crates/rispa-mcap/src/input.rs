//! Where rispa's input files are opened: regular files only, never blocking.
//!
//! A FIFO opened for reading waits for a writer, perhaps for ever, and a
//! character device such as `/dev/zero` never ends: neither is a file rispa
//! can read. [`open`] looks at what a path names before opening it (a
//! symbolic link is followed), opens it with `O_NONBLOCK` so that a FIFO put
//! there in between cannot block, and checks the open file again. The errors
//! are plain [`std::io::Error`]s (kind `InvalidInput` for a file that is not
//! regular), so that each crate wraps them as it wraps any other I/O error:
//! `p.csv: it is a FIFO, not a regular file; rispa reads regular files only`.

use std::fs::{File, Metadata, OpenOptions};
use std::io::Read;
use std::path::Path;

/// What kind of file `metadata` describes, in words, if it is not a regular file.
fn special_kind(metadata: &Metadata) -> Option<&'static str> {
    let kind = metadata.file_type();
    if kind.is_file() {
        return None;
    }
    if kind.is_dir() {
        return Some("a directory");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return Some("a FIFO");
        }
        if kind.is_char_device() {
            return Some("a character device");
        }
        if kind.is_block_device() {
            return Some("a block device");
        }
        if kind.is_socket() {
            return Some("a socket");
        }
    }
    Some("a special file")
}

/// The error for a file that is not regular.
fn not_regular(kind: &str) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("it is {kind}, not a regular file; rispa reads regular files only"),
    )
}

/// Checks, without opening it, that `path` names a regular file (a symbolic
/// link is followed).
///
/// # Errors
/// The operating system's error (e.g. not found), or an `InvalidInput`
/// error naming what the path is instead (a directory, a FIFO, a device, a
/// socket).
pub fn check(path: &Path) -> std::io::Result<()> {
    match special_kind(&std::fs::metadata(path)?) {
        None => Ok(()),
        Some(kind) => Err(not_regular(kind)),
    }
}

/// Opens `path` for reading if it is a regular file, without ever blocking
/// (see the [module docs](self)).
///
/// # Errors
/// As [`check`], before and after opening.
pub fn open(path: &Path) -> std::io::Result<File> {
    check(path)?;
    let mut options = OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // A FIFO swapped in after the check then opens at once instead of
        // waiting for a writer; on a regular file the flag changes nothing.
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path)?;
    match special_kind(&file.metadata()?) {
        None => Ok(file),
        Some(kind) => Err(not_regular(kind)),
    }
}

/// Reads the whole of the regular file at `path` (see [`open`]).
///
/// # Errors
/// As [`open`], and the read's error.
pub fn read(path: &Path) -> std::io::Result<Vec<u8>> {
    let mut file = open(path)?;
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// Reads the whole of the regular file at `path` as UTF-8 text (see [`open`]).
///
/// # Errors
/// As [`read`]; kind `InvalidData` for text that is not UTF-8.
pub fn read_to_string(path: &Path) -> std::io::Result<String> {
    let mut file = open(path)?;
    let mut text = String::new();
    file.read_to_string(&mut text)?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_are_read_and_nothing_blocks() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("t.csv");
        std::fs::write(&file, "x").unwrap();
        assert_eq!(read_to_string(&file).unwrap(), "x");
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        assert_eq!(read(&link).unwrap(), b"x");
        let err = read(dir.path()).unwrap_err();
        assert!(err.to_string().contains("a directory"), "{err}");
        let err = read(Path::new("/dev/zero")).unwrap_err();
        assert!(err.to_string().contains("a character device"), "{err}");
        let fifo = dir.path().join("p.csv");
        let status = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(status.success());
        let err = read(&fifo).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains("a FIFO"), "{err}");
        assert_eq!(
            read(&dir.path().join("missing")).unwrap_err().kind(),
            std::io::ErrorKind::NotFound
        );
    }
}
