//! The file lifecycle both LAS writers share (`LasWriter` and
//! `LabelledLasWriter`): the `NAME.tmp` file, the
//! `las::Writer` over it, bulk writes of packed records, the header patch
//! and rename on finish, and the removal of the temporary file when dropped
//! unfinished.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A `las::Writer` over `NAME.tmp`, renamed to `NAME` by [`TmpLasFile::finish`].
pub(crate) struct TmpLasFile {
    writer: Option<las::Writer<BufWriter<File>>>,
    tmp: PathBuf,
    dest: PathBuf,
    format: las::point::Format,
    transforms: las::Vector<las::Transform>,
    written: u64,
}

impl TmpLasFile {
    /// Creates `path.tmp` and writes `header` (whose point format is
    /// `format`) to it.
    pub(crate) fn create(
        path: &Path,
        header: las::Header,
        format: las::point::Format,
    ) -> Result<Self> {
        if crate::io::atomic::is_special(path) {
            return Err(Error::bad_input(
                path,
                "a LAS/LAZ file cannot be written to a device or pipe (it is patched after writing); give a file name",
            ));
        }
        let transforms = *header.transforms();
        let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
        tmp_name.push(".tmp");
        let tmp = path.with_file_name(tmp_name);
        // Read and write: the header is patched after the las writer closes
        // (see `finish_file`).
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .map_err(|e| Error::io(&tmp, e))?;
        let writer = match las::Writer::new(BufWriter::with_capacity(1 << 20, file), header) {
            Ok(w) => w,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(las_err(&tmp, e));
            }
        };
        Ok(TmpLasFile {
            writer: Some(writer),
            tmp,
            dest: path.to_path_buf(),
            format,
            transforms,
            written: 0,
        })
    }

    /// The final file name.
    pub(crate) fn dest(&self) -> &Path {
        &self.dest
    }

    /// Number of points written so far.
    pub(crate) fn written(&self) -> u64 {
        self.written
    }

    /// Writes `n` packed point records (`bytes`, in the file's format).
    pub(crate) fn write_records(&mut self, bytes: Vec<u8>, n: usize) -> Result<()> {
        let data = las::PointDataBuilder::new()
            .with_format(self.format)
            .with_transforms(self.transforms)
            .build_from_bytes(bytes)
            .map_err(|e| las_err(&self.tmp, e))?;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| Error::Internal("write after finish".into()))?;
        w.write_points(&data).map_err(|e| las_err(&self.tmp, e))?;
        self.written += n as u64;
        Ok(())
    }

    /// Completes the header, flushes and renames the file into place;
    /// returns the number of points.
    pub(crate) fn finish(mut self) -> Result<u64> {
        let w = self
            .writer
            .take()
            .ok_or_else(|| Error::Internal("finish called twice".into()))?;
        finish_file(w, &self.tmp, &self.dest)?;
        Ok(self.written)
    }
}

/// Closes a `las::Writer` over a temporary file, makes its header conform
/// to LAS 1.4 R15, syncs it, renames it to `dest` and syncs the directory.
///
/// The `las` crate fills the legacy 32-bit point counts whenever the count
/// fits, but R15 requires them to be zero for point formats 6–10 (which
/// cannot be read by legacy readers anyway); strict readers and validators
/// (lasinfo, PDAL's writers.las conformance) flag a non-zero value.
fn finish_file(w: las::Writer<BufWriter<File>>, tmp: &Path, dest: &Path) -> Result<()> {
    use std::io::{Read, Seek, SeekFrom, Write};
    let buf = w.into_inner().map_err(|e| las_err(tmp, e))?;
    let mut file = buf
        .into_inner()
        .map_err(|e| Error::io(tmp, e.into_error()))?;
    let mut head = [0u8; 105];
    file.seek(SeekFrom::Start(0))
        .and_then(|_| file.read_exact(&mut head))
        .map_err(|e| Error::io(tmp, e))?;
    let (major, minor, format) = (head[24], head[25], head[104] & 0x3f);
    if major == 1 && minor >= 4 && format >= 6 {
        // Legacy point count (offset 107) and the five legacy counts by
        // return (111..131).
        file.seek(SeekFrom::Start(107))
            .and_then(|_| file.write_all(&[0u8; 24]))
            .map_err(|e| Error::io(tmp, e))?;
    }
    file.sync_all().map_err(|e| Error::io(tmp, e))?;
    drop(file);
    std::fs::rename(tmp, dest).map_err(|e| Error::io(dest, e))?;
    // The rename itself must survive a power cut, as for AtomicFile.
    crate::io::atomic::sync_dir(dest)
}

impl Drop for TmpLasFile {
    fn drop(&mut self) {
        if let Some(mut w) = self.writer.take() {
            // `las::Writer` closes itself on drop and panics if that fails;
            // close it here and, if that fails, leak it rather than panic
            // inside a drop.
            if w.close().is_ok() {
                drop(w);
            } else {
                std::mem::forget(w);
            }
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// An error of the `las` crate, naming the file.
fn las_err(path: &Path, e: las::Error) -> Error {
    match e {
        las::Error::Io(io) => Error::io(path, io),
        other => Error::bad_input(path, format!("LAS writer: {other}")),
    }
}
