//! Where a writer's bytes go: a file that appears only when finished, or any stream.
//!
//! [`FileOutput`] keeps the promises of every rispa output path:
//! - it writes a new file beside the target (`NAME.partial`, or a shorter
//!   hashed name when `NAME.partial` would exceed the file system's name
//!   limit) and renames it over the target only when finished, so a target
//!   is never half-written;
//! - it renames only over a regular file or a missing one; a symbolic link
//!   is followed to its target, and a directory, device, FIFO or socket is
//!   refused before anything is written;
//! - it holds an exclusive lock on the temporary while it writes, so a second
//!   writer to the same path is refused at once instead of corrupting the
//!   first one's file; a temporary that nobody holds is what a killed writer
//!   left, and is refused too (it can be recovered, see `rispa recover`);
//! - [`Output::abandon`] removes the temporary, so bad input or a failed
//!   run leaves nothing behind.
//!
//! [`Stream`] writes to any `Write + Seek` (a `Vec<u8>` in a `Cursor`, an
//! open file) and hands it back when finished.

use std::fs::{File, OpenOptions, TryLockError};
use std::hash::{Hash, Hasher};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Suffix of the file a writer fills before it renames it to its final path.
pub const PARTIAL_SUFFIX: &str = ".partial";

/// Longest file name (bytes) most file systems take.
const NAME_LIMIT_BYTES: usize = 255;

/// Where a writer's bytes go, and what finishing or abandoning it means.
pub trait Output: Write + Seek {
    /// What a finished output gives back: the path of a file, the stream.
    type Done;
    /// Makes the written bytes final (flush, sync, rename).
    ///
    /// # Errors
    /// The I/O error; a file output then keeps its temporary.
    fn complete(self) -> Result<Self::Done>;
    /// Throws the written bytes away (removes a temporary).
    ///
    /// # Errors
    /// The I/O error of the removal.
    fn abandon(self) -> Result<()>;
    /// The name to use in error messages.
    fn name(&self) -> &Path;
    /// The temporary being filled, if the output has one.
    fn temporary(&self) -> Option<&Path> {
        None
    }
    /// A second handle on the file being written, to push it to the disk
    /// while the writer owns the first ([`crate::TrajectoryWriter::flush`]).
    fn sync_handle(&self) -> Option<File> {
        None
    }
}

/// Any `Write + Seek`, handed back by [`Output::complete`].
#[derive(Debug)]
pub struct Stream<W> {
    inner: W,
    name: PathBuf,
}

impl<W: Write + Seek> Stream<W> {
    /// Wraps `inner`; `name` stands for it in error messages.
    pub fn new(inner: W, name: impl Into<PathBuf>) -> Self {
        Stream {
            inner,
            name: name.into(),
        }
    }
}

impl<W: Write + Seek> Write for Stream<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Write + Seek> Seek for Stream<W> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

impl<W: Write + Seek> Output for Stream<W> {
    type Done = W;
    fn complete(mut self) -> Result<W> {
        self.inner
            .flush()
            .map_err(|e| Error::io(self.name.clone(), e))?;
        Ok(self.inner)
    }
    fn abandon(self) -> Result<()> {
        Ok(())
    }
    fn name(&self) -> &Path {
        &self.name
    }
}

/// A file written beside its target and renamed over it when finished (see the
/// [module docs](self)).
#[derive(Debug)]
pub struct FileOutput {
    file: BufWriter<File>,
    /// Where the finished file goes (a symbolic link's target, if the path was one).
    target: PathBuf,
    /// The path as the caller gave it (for messages).
    given: PathBuf,
    partial: PathBuf,
}

/// The temporary beside `target`: `NAME.partial`, or `.rispa-<hash>.partial`
/// when that name would be too long.
///
/// # Errors
/// [`Error::InvalidInput`] if `target` names no file.
pub fn partial_path(target: &Path) -> Result<PathBuf> {
    let Some(name) = target.file_name() else {
        return Err(Error::InvalidInput {
            what: format!("output path {}", target.display()),
            why: "it must name a file".into(),
        });
    };
    let mut partial = name.to_os_string();
    partial.push(PARTIAL_SUFFIX);
    if partial.len() <= NAME_LIMIT_BYTES {
        return Ok(target.with_file_name(partial));
    }
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    name.hash(&mut hasher);
    Ok(target.with_file_name(format!(".rispa-{:016x}{PARTIAL_SUFFIX}", hasher.finish())))
}

/// What is at `path` now, if anything, and whether a writer may replace it.
///
/// Returns the path to write to: `path` itself, or a symbolic link's target.
fn resolve_target(path: &Path) -> Result<PathBuf> {
    let refuse = |why: &str| Error::InvalidInput {
        what: format!("output {}", path.display()),
        why: why.into(),
    };
    let mut target = path.to_path_buf();
    // Follow a chain of symbolic links (bounded, as the kernel does).
    for _ in 0..40 {
        let metadata = match std::fs::symlink_metadata(&target) {
            Ok(metadata) => metadata,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(target),
            Err(e) => return Err(Error::io(path, e)),
        };
        let kind = metadata.file_type();
        if kind.is_symlink() {
            let link = std::fs::read_link(&target).map_err(|e| Error::io(path, e))?;
            target = match target.parent() {
                Some(parent) if link.is_relative() => parent.join(link),
                _ => link,
            };
            continue;
        }
        if kind.is_dir() {
            return Err(refuse(
                "it is a directory; give a file name such as run.mcap",
            ));
        }
        if !kind.is_file() {
            return Err(refuse(
                "it is a device, FIFO or socket, not a regular file; rispa writes regular files only",
            ));
        }
        return Ok(target);
    }
    Err(refuse("it is a loop of symbolic links"))
}

/// Checks, without writing anything, that a writer could create `path`: its
/// directory exists and nothing there refuses to be replaced.
///
/// # Errors
/// As [`FileOutput::create`] would, for the same reasons (a busy or leftover
/// temporary included).
pub fn check_target(path: impl AsRef<Path>) -> Result<()> {
    let given = path.as_ref();
    let target = resolve_target(given)?;
    let directory = match target.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    if !directory.is_dir() {
        return Err(Error::Io {
            path: given.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("directory {} does not exist", directory.display()),
            ),
        });
    }
    let partial = partial_path(&target)?;
    if std::fs::symlink_metadata(&partial).is_ok() {
        return Err(busy_or_leftover(given, &partial));
    }
    Ok(())
}

/// The temporary a writer to `path` would fill (see [`partial_path`]), once
/// a symbolic link at `path` is followed; None for a path no writer takes.
pub fn temporary_for(path: &Path) -> Option<PathBuf> {
    resolve_target(path)
        .ok()
        .and_then(|target| partial_path(&target).ok())
}

/// Renames the finished file `from` to `to`, which must be a regular file or
/// missing (a symbolic link is followed, as [`FileOutput`] does); returns `to`.
///
/// For a step that finishes a file under one name and decides its final
/// name afterwards (a calibration's staircase, kept under another name when
/// the calibration fails).
///
/// # Errors
/// [`Error::InvalidInput`] for a `to` that is a directory or a special file,
/// [`Error::Io`] for the rename.
pub fn rename_finished(from: &Path, to: &Path) -> Result<PathBuf> {
    let target = resolve_target(to)?;
    std::fs::rename(from, &target).map_err(|e| Error::io(to, e))?;
    Ok(to.to_path_buf())
}

impl FileOutput {
    /// Starts the temporary for `path`, locked (see the [module docs](self)).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a path that names no file, a directory, a
    /// special file, another writer's temporary or a killed writer's
    /// leftover; [`Error::Io`] when the temporary cannot be created.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let given = path.as_ref().to_path_buf();
        check_target(&given)?;
        let target = resolve_target(&given)?;
        let partial = partial_path(&target)?;
        let mut options = OpenOptions::new();
        // `create_new` is O_CREAT | O_EXCL: a file, FIFO or link put there
        // in between is never opened, and O_NOFOLLOW says so once more.
        options.write(true).read(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            options.custom_flags(libc::O_NOFOLLOW);
        }
        let file = match options.open(&partial) {
            Ok(file) => file,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                return Err(busy_or_leftover(&given, &partial))
            }
            Err(e) => return Err(Error::io(&given, e)),
        };
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                // Another process created and locked it between our create and lock: not ours.
                return Err(busy_or_leftover(&given, &partial));
            }
            Err(TryLockError::Error(e)) => {
                let _ = std::fs::remove_file(&partial);
                return Err(Error::io(&partial, e));
            }
        }
        Ok(FileOutput {
            file: BufWriter::new(file),
            target,
            given,
            partial,
        })
    }

    /// The temporary being written.
    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    /// The path the finished file will have, as the caller gave it (a
    /// symbolic link's target is what gets replaced).
    pub fn path(&self) -> &Path {
        &self.given
    }

    /// Pushes the buffered bytes to the operating system and to the disk.
    ///
    /// # Errors
    /// The I/O error.
    pub fn sync(&mut self) -> Result<()> {
        self.file.flush().map_err(|e| Error::io(&self.partial, e))?;
        self.file
            .get_ref()
            .sync_data()
            .map_err(|e| Error::io(&self.partial, e))
    }
}

/// Whether another process holds the lock on the regular file `partial`.
///
/// Opened without following a link and without blocking, so that whatever
/// is there cannot make the check wait.
fn locked_by_another(partial: &Path) -> bool {
    let mut options = OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    options
        .open(partial)
        .map(|f| matches!(f.try_lock(), Err(TryLockError::WouldBlock)))
        .unwrap_or(false)
}

/// The error for a temporary that exists already: something that is not a
/// writer's file, another writer's, or a leftover.
fn busy_or_leftover(given: &Path, partial: &Path) -> Error {
    let regular = std::fs::symlink_metadata(partial).is_ok_and(|m| m.file_type().is_file());
    let why = if !regular {
        format!(
            "{} is there and is not a regular file (a directory, a link, a FIFO, a device or a socket); rispa writes its temporary there: remove it, or give another name",
            partial.display()
        )
    } else if locked_by_another(partial) {
        format!(
            "another rispa process is writing it ({} is locked); wait for it or give another name",
            partial.display()
        )
    } else {
        format!(
            "{} is left from a writer that was killed: recover it with `rispa recover {} -o FIXED.mcap`, or delete it",
            partial.display(),
            partial.display()
        )
    };
    Error::InvalidInput {
        what: format!("output {}", given.display()),
        why,
    }
}

impl Write for FileOutput {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for FileOutput {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos)
    }
}

impl Output for FileOutput {
    type Done = PathBuf;

    fn complete(mut self) -> Result<PathBuf> {
        self.sync()?;
        // The target may have become something else while we wrote.
        resolve_target(&self.target)?;
        std::fs::rename(&self.partial, &self.target).map_err(|e| Error::io(&self.given, e))?;
        Ok(self.given)
    }

    fn abandon(self) -> Result<()> {
        let partial = self.partial.clone();
        drop(self.file.into_inner());
        std::fs::remove_file(&partial).map_err(|e| Error::io(partial, e))
    }

    fn name(&self) -> &Path {
        &self.given
    }

    fn temporary(&self) -> Option<&Path> {
        Some(&self.partial)
    }

    fn sync_handle(&self) -> Option<File> {
        self.file.get_ref().try_clone().ok()
    }
}

/// Whether two paths name the same file: the same path, or, once symbolic
/// links are followed, the same device and inode (a hard link, another
/// spelling of the path, a link to it).
///
/// The one check of every step that reads some files and writes others: an
/// output (or a file it derives, such as its temporary) that is one of the
/// inputs is refused before anything is written.
pub fn same_file(a: &Path, b: &Path) -> bool {
    if a == b {
        return true;
    }
    let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        x.dev() == y.dev() && x.ino() == y.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (x, y);
        matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_temporary_is_beside_the_target_and_short_enough() {
        assert_eq!(
            partial_path(Path::new("dir/run.mcap")).unwrap(),
            PathBuf::from("dir/run.mcap.partial")
        );
        let long = "x".repeat(250);
        let partial = partial_path(Path::new(&long)).unwrap();
        assert!(partial.file_name().unwrap().len() <= NAME_LIMIT_BYTES);
        assert!(partial.to_string_lossy().ends_with(PARTIAL_SUFFIX));
        assert!(partial_path(Path::new("/")).is_err());
    }

    #[test]
    fn a_second_writer_is_refused_and_a_leftover_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let first = FileOutput::create(&path).unwrap();
        let err = FileOutput::create(&path).unwrap_err().to_string();
        assert!(err.contains("another rispa process"), "{err}");
        // A temporary nobody holds is a killed writer's.
        std::mem::forget(first);
        let leftover = dir.path().join("other.mcap.partial");
        std::fs::write(&leftover, b"half").unwrap();
        let err = FileOutput::create(dir.path().join("other.mcap"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("rispa recover"), "{err}");
        assert_eq!(std::fs::read(&leftover).unwrap(), b"half");
    }

    #[test]
    fn special_files_are_refused_and_links_are_followed() {
        let dir = tempfile::tempdir().unwrap();
        let err = FileOutput::create(dir.path()).unwrap_err().to_string();
        assert!(err.contains("directory"), "{err}");
        let err = FileOutput::create("/dev/null").unwrap_err().to_string();
        assert!(err.contains("not a regular file"), "{err}");
        let real = dir.path().join("real.mcap");
        std::fs::write(&real, b"old").unwrap();
        let link = dir.path().join("link.mcap");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let mut out = FileOutput::create(&link).unwrap();
        out.write_all(b"new").unwrap();
        out.complete().unwrap();
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
    }

    #[test]
    fn links_name_the_same_file_and_a_fifo_temporary_is_refused_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("t.csv");
        std::fs::write(&real, b"x").unwrap();
        let soft = dir.path().join("soft.csv");
        std::os::unix::fs::symlink(&real, &soft).unwrap();
        let hard = dir.path().join("hard.csv");
        std::fs::hard_link(&real, &hard).unwrap();
        let other = dir.path().join("other.csv");
        std::fs::write(&other, b"x").unwrap();
        assert!(same_file(&real, &soft) && same_file(&hard, &soft));
        assert!(same_file(&real, &dir.path().join(".").join("t.csv")));
        assert!(!same_file(&real, &other));
        assert!(!same_file(&real, &dir.path().join("missing.csv")));
        let fifo = dir.path().join("p3.mcap.partial");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let err = FileOutput::create(dir.path().join("p3.mcap"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("is not a regular file"), "{err}");
    }

    #[test]
    fn abandon_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gone.mcap");
        let mut out = FileOutput::create(&path).unwrap();
        out.write_all(b"x").unwrap();
        out.abandon().unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
