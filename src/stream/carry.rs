//! Raw records carried through the streaming pass for `points.laz`.
//!
//! When every input is LAS/LAZ with one record layout and `points.laz`
//! holds only labelled points (`--points roi` or `steps`), the producer
//! hands the router each chunk's raw records beside its columns (decoded
//! once), the router keeps the records of the owned points of each open
//! stretch, and a worker, once the stretch is diagnosed, keeps the records
//! of its labelled points only ([`kept_records`]). The sink appends those,
//! stretch by stretch in stretch order, to a spool file in the output
//! directory ([`RecordSpool`]: the point id, its label at the end of the
//! pass, then the record). The border merge and the detectability
//! demotion can still relabel step points (7 → 5, 5 → 8) after every
//! stretch is done, so those few are looked up in the step-point labels
//! ([`super::LabelStore::resolve`]) when the spool is read back and
//! compressed into `points.laz`. Memory stays flat: the spool and the ROI
//! points' labels are on disk and read back in batches.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::error::{Error, Result};
use crate::model::label;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// How the engine carries raw records.
#[derive(Debug, Clone)]
pub struct Carry {
    /// Bytes per record (every input has the same layout).
    pub record_len: usize,
    /// The spool file to create (removed when the spool is dropped).
    pub spool: PathBuf,
}

/// The ids, labels and raw records of the labelled owned points of one
/// stretch, in the order of `ids` (the stretch's canonical order).
///
/// `ids` and `labels` are per owned point, in canonical order; `records`
/// are the raw records of the owned points in arrival order, `len` bytes
/// each (empty when not carried); `perm[k]` is the arrival position of the
/// `k`-th point in canonical order (None: the same order).
pub fn kept_records(
    ids: &[u64],
    labels: &[u8],
    records: &[u8],
    len: usize,
    perm: Option<&[usize]>,
) -> (Vec<(u64, u8)>, Vec<u8>) {
    let carried = len > 0 && records.len() == len * ids.len();
    let mut labelled = Vec::new();
    let mut kept = Vec::new();
    for (k, (id, l)) in ids.iter().zip(labels).enumerate() {
        if *l == label::OUTSIDE {
            continue;
        }
        labelled.push((*id, *l));
        if carried {
            // `perm` is a permutation of 0..ids.len() (from the canonical
            // sort) and `records` holds ids.len() records: both in range.
            #[allow(clippy::indexing_slicing)]
            let at = perm.map_or(k, |p| p[k]);
            #[allow(clippy::indexing_slicing)]
            kept.extend_from_slice(&records[at * len..(at + 1) * len]);
        }
    }
    (labelled, kept)
}

/// Records of labelled points on disk, in the order they were pushed.
#[derive(Debug)]
pub struct RecordSpool {
    path: PathBuf,
    writer: Option<BufWriter<File>>,
    record_len: usize,
    count: u64,
}

impl RecordSpool {
    /// Creates (truncates) the spool file `path` for records of
    /// `record_len` bytes.
    pub fn create(path: &Path, record_len: usize) -> Result<Self> {
        let f = File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(RecordSpool {
            path: path.to_path_buf(),
            writer: Some(BufWriter::with_capacity(1 << 20, f)),
            record_len,
            count: 0,
        })
    }

    /// Bytes per record.
    pub fn record_len(&self) -> usize {
        self.record_len
    }

    /// Records pushed.
    pub fn len(&self) -> u64 {
        self.count
    }

    /// True when nothing was pushed.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Appends the records of the `labelled` points (id and label each;
    /// records concatenated in `records`, same order).
    pub fn push(&mut self, labelled: &[(u64, u8)], records: &[u8]) -> Result<()> {
        let n = labelled.len();
        if records.len() != n * self.record_len {
            return Err(Error::Internal(format!(
                "{}: {} record bytes for {n} records of {} bytes",
                self.path.display(),
                records.len(),
                self.record_len
            )));
        }
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| Error::Internal("spool written after reading".into()))?;
        let len = self.record_len;
        for (k, (id, l)) in labelled.iter().enumerate() {
            // In range: records.len() == n * len was checked above.
            let rec = records.get(k * len..(k + 1) * len).ok_or_else(|| {
                Error::Internal(format!("{}: record {k} missing", self.path.display()))
            })?;
            w.write_all(&id.to_le_bytes())
                .and_then(|_| w.write_all(&[*l]))
                .and_then(|_| w.write_all(rec))
                .map_err(|e| Error::io(&self.path, e))?;
        }
        self.count += n as u64;
        Ok(())
    }

    /// Ends the writing and reads the records back from the start, in
    /// batches.
    pub fn reader(&mut self) -> Result<SpoolReader<'_>> {
        if let Some(w) = self.writer.take() {
            let f = w
                .into_inner()
                .map_err(|e| Error::io(&self.path, e.into_error()))?;
            drop(f);
        }
        let f = File::open(&self.path).map_err(|e| Error::io(&self.path, e))?;
        let size = f.metadata().map_err(|e| Error::io(&self.path, e))?.len();
        let want = (9 + self.record_len as u64).checked_mul(self.count);
        if want != Some(size) {
            return Err(Error::io(
                &self.path,
                std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!(
                        "the record spool holds {size} bytes but its {} records of {} bytes (with id and label) need {}: it was cut short or damaged on disk",
                        self.count,
                        self.record_len,
                        want.map_or_else(|| "more than 2^64".to_string(), |w| w.to_string())
                    ),
                ),
            ));
        }
        Ok(SpoolReader {
            spool: self,
            reader: BufReader::with_capacity(1 << 20, f),
            left: 0,
            started: false,
        })
    }
}

impl Drop for RecordSpool {
    fn drop(&mut self) {
        drop(self.writer.take());
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Reads a [`RecordSpool`] back.
pub struct SpoolReader<'a> {
    spool: &'a RecordSpool,
    reader: BufReader<File>,
    left: u64,
    started: bool,
}

impl SpoolReader<'_> {
    /// Clears `ids`, `labels` and `records` and fills them with up to
    /// `max` next records; returns how many (0 at the end).
    pub fn next_batch(
        &mut self,
        max: usize,
        ids: &mut Vec<u64>,
        labels: &mut Vec<u8>,
        records: &mut Vec<u8>,
    ) -> Result<usize> {
        if !self.started {
            self.left = self.spool.count;
            self.started = true;
        }
        ids.clear();
        labels.clear();
        records.clear();
        let n = (max as u64).min(self.left) as usize;
        let len = self.spool.record_len;
        records.resize(n * len, 0);
        let path = &self.spool.path;
        let mut head = [0u8; 9];
        for k in 0..n {
            // In range: records was just resized to n * len bytes.
            let rec = records.get_mut(k * len..(k + 1) * len).ok_or_else(|| {
                Error::Internal(format!("{}: record {k} missing", path.display()))
            })?;
            self.reader
                .read_exact(&mut head)
                .and_then(|_| self.reader.read_exact(rec))
                .map_err(|e| Error::io(path, e))?;
            let [i0, i1, i2, i3, i4, i5, i6, i7, l] = head;
            ids.push(u64::from_le_bytes([i0, i1, i2, i3, i4, i5, i6, i7]));
            labels.push(l);
        }
        self.left -= n as u64;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_records_follow_the_canonical_order_and_skip_unlabelled() {
        // Arrival order: records "a", "b", "c", "d" (2 bytes each); canonical
        // order is arrival 2, 0, 3, 1.
        let records = b"aabbccdd";
        let ids = [12, 10, 13, 11];
        let labels = [1, 0, 5, 2];
        let perm = [2, 0, 3, 1];
        let (l, r) = kept_records(&ids, &labels, records, 2, Some(&perm));
        assert_eq!(l, vec![(12, 1), (13, 5), (11, 2)]);
        assert_eq!(r, b"ccddbb".to_vec());
        let (l, r) = kept_records(&ids, &labels, records, 2, None);
        assert_eq!(l.len(), 3);
        assert_eq!(r, b"aaccdd".to_vec());
        let (_, r) = kept_records(&ids, &labels, &[], 0, None);
        assert!(r.is_empty());
    }

    #[test]
    fn spool_gives_back_what_was_pushed_and_removes_its_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.spool");
        let mut s = RecordSpool::create(&path, 3).unwrap();
        s.push(&[(7, 1), (9, 5)], b"abcdef").unwrap();
        s.push(&[(1, 2)], b"xyz").unwrap();
        assert!(s.push(&[(2, 1)], b"xy").is_err());
        assert_eq!(s.len(), 3);
        let (mut ids, mut lab, mut rec) = (Vec::new(), Vec::new(), Vec::new());
        let mut r = s.reader().unwrap();
        assert_eq!(r.next_batch(2, &mut ids, &mut lab, &mut rec).unwrap(), 2);
        assert_eq!(
            (ids.clone(), lab.clone(), rec.clone()),
            (vec![7, 9], vec![1, 5], b"abcdef".to_vec())
        );
        assert_eq!(r.next_batch(2, &mut ids, &mut lab, &mut rec).unwrap(), 1);
        assert_eq!(
            (ids.clone(), lab.clone(), rec.clone()),
            (vec![1], vec![2], b"xyz".to_vec())
        );
        assert_eq!(r.next_batch(2, &mut ids, &mut lab, &mut rec).unwrap(), 0);
        drop(s);
        assert!(!path.exists());
    }

    #[test]
    fn a_spool_cut_short_on_disk_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.spool");
        let mut s = RecordSpool::create(&path, 3).unwrap();
        s.push(&[(7, 1), (9, 5)], b"abcdef").unwrap();
        // Flush the writer, then cut the file behind the spool's back.
        drop(s.reader().unwrap());
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(20).unwrap();
        drop(f);
        let e = s.reader().err().unwrap().to_string();
        assert!(e.contains("s.spool"), "{e}");
        assert!(e.contains("holds 20 bytes"), "{e}");
        assert!(e.contains("need 24"), "{e}");
    }
}
