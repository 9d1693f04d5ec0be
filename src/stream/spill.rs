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
        let mut w = BufWriter::with_capacity(1 << 16, f);
        for i in 0..p.len() {
            let mut rec = [0u8; RECORD];
            for (k, v) in [p.x[i], p.y[i], p.z[i], p.gps_time[i]].iter().enumerate() {
                rec[k * 8..k * 8 + 8].copy_from_slice(&v.to_le_bytes());
            }
            rec[32..].copy_from_slice(&p.id[i].to_le_bytes());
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

fn read_records(f: File, path: &Path, out: &mut StretchPoints) -> Result<()> {
    let mut r = BufReader::with_capacity(1 << 16, f);
    let mut rec = [0u8; RECORD];
    loop {
        match r.read_exact(&mut rec) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(Error::io(path, e)),
        }
        let f = |k: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&rec[k * 8..k * 8 + 8]);
            b
        };
        out.push(
            f64::from_le_bytes(f(0)),
            f64::from_le_bytes(f(1)),
            f64::from_le_bytes(f(2)),
            f64::from_le_bytes(f(3)),
            u64::from_le_bytes(f(4)),
        );
    }
}

impl Drop for SpillDir {
    fn drop(&mut self) {
        if self.created {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
