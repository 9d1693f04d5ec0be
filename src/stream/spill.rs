//! Spilling open stretches to disk when the router holds too many points.
//!
//! The closing rules bound the open stretches for time-ordered streams and
//! for tiles, but not for one big file that is neither time-ordered nor
//! split (or a trajectory without time read from one file): then every
//! stretch stays open until the file ends. So the router also has a point
//! budget; past it, every open stretch's buffers are appended to its own
//! bucket files (`s<i>.own`, `s<i>.ovl`: 40-byte records x, y, z, time, id,
//! little-endian) in a private directory and freed, and a closing stretch
//! reads its buckets back before its points in memory (arrival order is
//! kept). Memory is then the budget plus the stretches being diagnosed.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::error::{Error, Result};
use crate::model::StretchPoints;
use std::fs::{File, OpenOptions};
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

const RECORD: usize = 40;

/// The bucket directory (removed, with what is left in it, on drop).
#[derive(Debug)]
pub struct SpillDir {
    dir: PathBuf,
    created: bool,
    /// Points written to buckets so far.
    pub points: u64,
}

impl SpillDir {
    /// A bucket directory at `dir`, created on first use.
    pub fn new(dir: PathBuf) -> Self {
        SpillDir {
            dir,
            created: false,
            points: 0,
        }
    }

    fn ensure(&mut self) -> Result<()> {
        if !self.created {
            std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
            self.created = true;
        }
        Ok(())
    }

    /// Appends raw point records (carried for `points.laz`) to the record
    /// bucket of `stretch` (`s<i>.rec`, the bytes as they are).
    pub fn append_raw(&mut self, stretch: usize, bytes: &[u8]) -> Result<()> {
        if bytes.is_empty() {
            return Ok(());
        }
        self.ensure()?;
        let path = self.dir.join(format!("s{stretch}.rec"));
        let mut f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        f.write_all(bytes).map_err(|e| Error::io(&path, e))
    }

    /// Takes the record bucket of `stretch` (empty when it has none),
    /// removing its file.
    pub fn take_raw(&mut self, stretch: usize) -> Result<Vec<u8>> {
        if !self.created {
            return Ok(Vec::new());
        }
        let path = self.dir.join(format!("s{stretch}.rec"));
        match std::fs::read(&path) {
            Ok(b) => {
                std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
                Ok(b)
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
            Err(e) => Err(Error::io(&path, e)),
        }
    }

    fn bucket(&self, stretch: usize, overlap: bool) -> PathBuf {
        self.dir.join(format!(
            "s{stretch}.{}",
            if overlap { "ovl" } else { "own" }
        ))
    }

    /// Appends `p` to the bucket of `stretch`.
    pub fn append(&mut self, stretch: usize, overlap: bool, p: &StretchPoints) -> Result<()> {
        if p.is_empty() {
            return Ok(());
        }
        self.ensure()?;
        let path = self.bucket(stretch, overlap);
        let f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        let n = p.len();
        if [p.y.len(), p.z.len(), p.gps_time.len(), p.id.len()] != [n; 4] {
            return Err(Error::Internal(format!(
                "stretch {stretch}: point columns of different lengths cannot be spilled to {}",
                path.display()
            )));
        }
        let mut w = BufWriter::with_capacity(1 << 16, f);
        let columns = p.x.iter().zip(&p.y).zip(&p.z).zip(&p.gps_time).zip(&p.id);
        for ((((x, y), z), t), id) in columns {
            let fields = [
                x.to_le_bytes(),
                y.to_le_bytes(),
                z.to_le_bytes(),
                t.to_le_bytes(),
                id.to_le_bytes(),
            ];
            let mut rec = [0u8; RECORD];
            for (dst, src) in rec.chunks_exact_mut(8).zip(&fields) {
                dst.copy_from_slice(src);
            }
            w.write_all(&rec).map_err(|e| Error::io(&path, e))?;
        }
        w.flush().map_err(|e| Error::io(&path, e))?;
        self.points += p.len() as u64;
        Ok(())
    }

    /// Takes the bucket of `stretch` (empty when it has none), removing its
    /// file.
    pub fn take(&mut self, stretch: usize, overlap: bool) -> Result<StretchPoints> {
        let mut out = StretchPoints::default();
        if !self.created {
            return Ok(out);
        }
        let path = self.bucket(stretch, overlap);
        let f = match File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
            Err(e) => return Err(Error::io(&path, e)),
        };
        read_records(f, &path, &mut out)?;
        std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        Ok(out)
    }
}

/// Reads a bucket back. A bucket that is not a whole number of records was
/// cut short or damaged on disk after it was written: an error naming it,
/// never a silently dropped point.
fn read_records(f: File, path: &Path, out: &mut StretchPoints) -> Result<()> {
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    if len % RECORD as u64 != 0 {
        return Err(torn_bucket(path, len));
    }
    let mut r = BufReader::with_capacity(1 << 16, f);
    let mut rec = [0u8; RECORD];
    loop {
        match r.read_exact(&mut rec) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(Error::io(path, e)),
        }
        let (fields, _) = rec.as_chunks::<8>();
        let [x, y, z, t, id] = fields else {
            // RECORD is 5 fields of 8 bytes, so this cannot happen.
            return Err(torn_bucket(path, len));
        };
        out.push(
            f64::from_le_bytes(*x),
            f64::from_le_bytes(*y),
            f64::from_le_bytes(*z),
            f64::from_le_bytes(*t),
            u64::from_le_bytes(*id),
        );
    }
}

fn torn_bucket(path: &Path, len: u64) -> Error {
    Error::io(
        path,
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "spill bucket of {len} bytes is not a whole number of {RECORD}-byte point records: it was cut short or damaged on disk"
            ),
        ),
    )
}

impl Drop for SpillDir {
    fn drop(&mut self) {
        if self.created {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(n: usize) -> StretchPoints {
        let mut p = StretchPoints::default();
        for i in 0..n {
            let f = i as f64;
            p.push(f + 0.25, -f, 1e300, f64::NAN, (3 << 40) | i as u64);
        }
        p
    }

    #[test]
    fn buckets_round_trip_bit_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = SpillDir::new(dir.path().join("spill"));
        s.append(4, false, &points(3)).unwrap();
        s.append(4, false, &points(2)).unwrap();
        let back = s.take(4, false).unwrap();
        let mut want = points(3);
        for (i, (x, id)) in points(2).x.iter().zip(points(2).id).enumerate() {
            want.push(*x, -(i as f64), 1e300, f64::NAN, id);
        }
        assert_eq!(back.x, want.x);
        assert_eq!(back.y, want.y);
        assert_eq!(back.z, want.z);
        assert_eq!(back.id, want.id);
        assert!(back.gps_time.iter().all(|t| t.is_nan()));
        // Taken buckets are gone; a stretch without one reads as empty.
        assert!(s.take(4, false).unwrap().is_empty());
        assert!(s.take(5, true).unwrap().is_empty());
    }

    #[test]
    fn a_bucket_cut_short_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = SpillDir::new(dir.path().join("spill"));
        s.append(1, true, &points(2)).unwrap();
        let path = s.bucket(1, true);
        let f = OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(2 * RECORD as u64 - 3).unwrap();
        drop(f);
        let e = s.take(1, true).unwrap_err().to_string();
        assert!(e.contains("s1.ovl"), "{e}");
        assert!(e.contains("77 bytes"), "{e}");
        assert!(
            e.contains("not a whole number of 40-byte point records"),
            "{e}"
        );
    }

    #[test]
    fn columns_of_different_lengths_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = SpillDir::new(dir.path().join("spill"));
        let mut p = points(2);
        let _ = p.id.pop();
        assert!(matches!(s.append(0, false, &p), Err(Error::Internal(_))));
    }
}
