//! Atomic file output: a result file is either complete or absent.
//!
//! An overnight run can be killed at any moment (time limit, node failure,
//! full disk). Readers of the results, and the resume logic, must never see
//! half a GeoJSON or CSV file, so every output is written to `NAME.tmp` in
//! the same directory and renamed over `NAME` only once all of it is on disk.
//! A rename within one directory is atomic on POSIX file systems; writing the
//! temporary file elsewhere (e.g. `/tmp`) would make it a copy across file
//! systems, which is not.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written under a temporary name, renamed into place on
/// [`AtomicFile::commit`].
///
/// Dropping it without committing removes the temporary file, so an error
/// (or a panic) half-way leaves neither a partial `NAME` nor a stale
/// `NAME.tmp`. A `NAME.tmp` left by a killed process is overwritten by the
/// next writer of `NAME`.
///
/// It implements [`Write`] (buffered); the raw `std::io::Error`s it returns
/// do not carry the path, so wrap them with [`Error::io`] and
/// [`AtomicFile::path`].
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Starts writing `path` by creating (or truncating) `path.tmp` in the
    /// same directory. Errors name `path` (a missing or unwritable directory,
    /// a `path` whose name is empty).
    ///
    /// A `path` that exists and is not a regular file or a directory (a
    /// device such as `/dev/null` or `/dev/stdout`, a FIFO) is written to
    /// directly: renaming over it would replace the device with a regular
    /// file, for every other program on the machine.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if is_special(&path) {
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(&path)
                .map_err(|e| Error::io(&path, e))?;
            return Ok(AtomicFile {
                path,
                tmp: PathBuf::new(),
                out: Some(BufWriter::with_capacity(64 * 1024, file)),
            });
        }
        let tmp = temp_path(&path)?;
        let file = File::create(&tmp).map_err(|e| Error::io(&path, e))?;
        Ok(AtomicFile {
            path,
            tmp,
            out: Some(BufWriter::with_capacity(64 * 1024, file)),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The temporary path being written (`NAME.tmp`).
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Makes the file durable and visible under its final name: flushes the
    /// buffer, fsyncs the data, renames `NAME.tmp` over `NAME` and fsyncs the
    /// directory so the rename itself survives a crash. On error the
    /// temporary file is removed and `NAME` is left as it was.
    pub fn commit(mut self) -> Result<()> {
        let out = self.out.take().expect("AtomicFile used after commit");
        let file = out
            .into_inner()
            .map_err(|e| Error::io(&self.path, e.into_error()))?;
        if self.tmp.as_os_str().is_empty() {
            // Written in place (a device or FIFO): nothing to rename.
            return Ok(());
        }
        file.sync_all().map_err(|e| Error::io(&self.path, e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::io(&self.path, e))?;
        // From here on the temp name no longer exists: nothing to clean up.
        self.tmp = PathBuf::new();
        sync_dir(&self.path)
    }

    fn writer(&mut self) -> std::io::Result<&mut BufWriter<File>> {
        self.out
            .as_mut()
            .ok_or_else(|| std::io::Error::other("AtomicFile written after commit"))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer()?.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.writer()?.write_all(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.writer()?.flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Close the handle first (without flushing what is buffered: it is
        // thrown away anyway), then remove the temp name.
        if let Some(out) = self.out.take() {
            let (file, _unflushed) = out.into_parts();
            drop(file);
        }
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes a small file (summary.json, config.toml) atomically: all of
/// `bytes` or nothing ends up at `path`.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|e| Error::io(f.path(), e))?;
    f.commit()
}

/// True when `path` exists and is neither a regular file nor a directory
/// (a character or block device, a FIFO, a socket), following symlinks.
/// Such a path must never be the target of a rename.
pub fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// `dir/NAME` → `dir/NAME.tmp`.
fn temp_path(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::bad_input(path, "not a file name to write to"))?;
    let mut tmp = name.to_os_string();
    tmp.push(".tmp");
    Ok(path.with_file_name(tmp))
}

/// Fsyncs the directory holding `path`, so a rename into it is durable.
#[cfg(unix)]
pub(crate) fn sync_dir(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let d = File::open(dir).map_err(|e| Error::io(dir, e))?;
    d.sync_all().map_err(|e| Error::io(dir, e))
}

/// Directories cannot be opened for fsync on this platform; the rename is
/// still atomic, only its durability across a power cut is up to the OS.
#[cfg(not(unix))]
pub(crate) fn sync_dir(_path: &Path) -> Result<()> {
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commit_renames_and_removes_temp() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        let mut f = AtomicFile::create(&path).unwrap();
        let tmp = f.temp_path().to_path_buf();
        assert_eq!(tmp, dir.path().join("out.txt.tmp"));
        f.write_all(b"hello").unwrap();
        assert!(tmp.exists());
        assert!(
            !path.exists(),
            "the final name must not appear before commit"
        );
        f.commit().unwrap();
        assert!(!tmp.exists());
        assert_eq!(std::fs::read(&path).unwrap(), b"hello");
    }

    #[test]
    fn drop_without_commit_removes_temp_and_keeps_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        std::fs::write(&path, b"old").unwrap();
        {
            let mut f = AtomicFile::create(&path).unwrap();
            f.write_all(&vec![b'x'; 200_000]).unwrap();
        }
        assert!(!dir.path().join("out.txt.tmp").exists());
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
    }

    #[test]
    fn stale_temp_is_overwritten() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.json");
        std::fs::write(dir.path().join("s.json.tmp"), b"stale stale stale").unwrap();
        write_atomic(&path, b"{}").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"{}");
        assert!(!dir.path().join("s.json.tmp").exists());
    }

    #[test]
    fn missing_dir_error_names_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no/such/dir/out.txt");
        let e = write_atomic(&path, b"x").unwrap_err();
        assert!(e.to_string().contains("no/such/dir/out.txt"), "{e}");
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn rename_over_directory_fails_cleanly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("taken");
        std::fs::create_dir(&path).unwrap();
        std::fs::write(path.join("keep"), b"k").unwrap();
        let e = write_atomic(&path, b"x").unwrap_err();
        assert!(e.to_string().contains("taken"), "{e}");
        assert!(!dir.path().join("taken.tmp").exists());
        assert!(path.join("keep").exists());
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_written_in_place_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, b"through the pipe").unwrap();
        assert_eq!(reader.join().unwrap(), b"through the pipe");
        let t = std::fs::metadata(&fifo).unwrap().file_type();
        assert!(t.is_fifo(), "the FIFO was replaced by a {t:?}");
        assert!(!dir.path().join("pipe.tmp").exists());
    }

    #[test]
    fn devices_are_special_files_and_dirs_are_not() {
        assert!(is_special(Path::new("/dev/null")));
        assert!(!is_special(Path::new("/")));
        assert!(!is_special(Path::new("Cargo.toml")));
        assert!(!is_special(Path::new("no such file")));
    }

    #[test]
    fn relative_path_in_current_dir_syncs() {
        // sync_dir must cope with a bare file name (parent "").
        assert!(sync_dir(Path::new("Cargo.toml")).is_ok());
    }
}
