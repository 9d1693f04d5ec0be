//! The producer: every input cloud read in chunks, on its own thread.
//!
//! LAZ inputs are decompressed in parallel by the reader (chunks of the
//! LASzip stream on the rayon pool, see [`crate::io::las`]); the producer
//! sends each decoded chunk down a bounded channel, so it waits when the
//! router is behind. It also notes, per chunk, the range and order of the
//! GPS times, which the router needs to close stretches.

use crate::error::{Error, Result};
use crate::io::las::LasSource;
use crate::io::{open_cloud, CloudInfo, PointSource};
use crate::model::PointColumns;
use crossbeam_channel::{Receiver, Sender};
use std::path::PathBuf;

/// Points per read call.
pub const CHUNK: usize = 65_536;

/// What the producer saw of each cloud.
#[derive(Debug, Clone)]
pub struct CloudPass {
    /// Header facts.
    pub info: CloudInfo,
    /// Points read.
    pub points: u64,
    /// Smallest and largest finite GPS time, when the points carry time.
    pub time_range: Option<[f64; 2]>,
    /// Why reading stopped before the end of the file (`--keep-going`):
    /// `points` holds the points before the break.
    pub broken: Option<String>,
    /// LAZ chunks that could not be decoded and were skipped
    /// (`--keep-going`; their points are not in `points`).
    pub lost: Vec<crate::io::las::LostChunk>,
}

/// The GPS times of one chunk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChunkTimes {
    /// Smallest and largest finite time, when any.
    pub range: Option<[f64; 2]>,
    /// First and last time of the chunk (may be NaN).
    pub first: f64,
    /// Last time of the chunk.
    pub last: f64,
    /// True when every time is finite and none is smaller than the one
    /// before it.
    pub ordered: bool,
}

impl ChunkTimes {
    /// The times of `t`.
    pub fn of(t: &[f64]) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut ordered = !t.is_empty();
        let mut prev = f64::NEG_INFINITY;
        for &v in t {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
                ordered &= v >= prev;
                prev = v;
            } else {
                ordered = false;
            }
        }
        ChunkTimes {
            range: (lo <= hi).then_some([lo, hi]),
            first: t.first().copied().unwrap_or(f64::NAN),
            last: t.last().copied().unwrap_or(f64::NAN),
            ordered,
        }
    }
}

/// One message from the producer.
#[derive(Debug)]
pub enum Msg {
    /// A chunk of input `file`.
    Chunk {
        /// Input number.
        file: usize,
        /// The points.
        cols: PointColumns,
        /// Their times.
        times: ChunkTimes,
        /// The raw LAS records of the same points, concatenated, when the
        /// producer carries them (else empty).
        raw: Vec<u8>,
    },
    /// Input `file` has been read to its end.
    Done {
        /// Input number.
        file: usize,
        /// What was read.
        pass: CloudPass,
    },
    /// Reading failed; nothing follows.
    Failed(Error),
}

/// Reads the inputs `paths` in `order` and sends their chunks, then a
/// [`Msg::Done`] per file, to `tx`; stops at the first error (sent as
/// [`Msg::Failed`]) or when the receiver has gone. With `keep_going`, a
/// read error ends that file only: its [`CloudPass`] says why, and holds
/// the points read before the break; and a LAZ chunk that fails to decode
/// is skipped (listed in the pass), the chunks after it are read. With `carry`, every input must be
/// LAS/LAZ and each chunk also carries its raw records (decoded once: the
/// columns and the bytes come from the same pass). Chunk buffers the
/// receiver is done with may come back on `free`, to be filled again
/// instead of allocating new ones.
pub fn produce(
    paths: &[PathBuf],
    order: &[usize],
    keep_going: bool,
    carry: bool,
    tx: &Sender<Msg>,
    free: &Receiver<(PointColumns, Vec<u8>)>,
) {
    if let Err(e) = produce_all(paths, order, keep_going, carry, tx, free) {
        let _ = tx.send(Msg::Failed(e));
    }
}

/// The sentence of an error without the file name (the caller names it).
pub fn reason(e: &Error) -> String {
    match e {
        Error::BadInput { what, .. } => what.clone(),
        Error::Io { source, .. } => source.to_string(),
        other => other.to_string(),
    }
}

/// An input opened for the producer.
enum Input {
    Columns(Box<dyn crate::io::PointSource>),
    Raw(Box<LasSource>),
}

fn produce_all(
    paths: &[PathBuf],
    order: &[usize],
    keep_going: bool,
    carry: bool,
    tx: &Sender<Msg>,
    free: &Receiver<(PointColumns, Vec<u8>)>,
) -> Result<()> {
    let gone = || Error::Internal("the router stopped".into());
    for &k in order {
        let p = paths
            .get(k)
            .ok_or_else(|| Error::Internal("read order".into()))?;
        let mut src = if carry {
            Input::Raw(Box::new(LasSource::open(p)?))
        } else {
            Input::Columns(open_cloud(p)?)
        };
        // Routing needs positions, times and indices only (with `carry`
        // the records carry the rest).
        if let Input::Columns(s) = &mut src {
            s.geometry_only();
        }
        if keep_going {
            match &mut src {
                Input::Columns(s) => s.skip_bad_chunks(),
                Input::Raw(s) => s.skip_bad_chunks(),
            }
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut n = 0u64;
        let mut broken = None;
        loop {
            // Both are cleared by the read.
            let (mut cols, mut raw) = free.try_recv().unwrap_or_default();
            let read = match &mut src {
                Input::Columns(s) => s.read_chunk(CHUNK, &mut cols),
                // The router needs positions, times and indices only; the
                // records carry the rest.
                Input::Raw(s) => s.read_geometry_raw(CHUNK, &mut cols, &mut raw),
            };
            let got = match read {
                Ok(got) => got,
                Err(e) if keep_going => {
                    broken = Some(reason(&e));
                    break;
                }
                Err(e) => return Err(e),
            };
            if got == 0 {
                break;
            }
            n += got as u64;
            let times = ChunkTimes::of(&cols.gps_time);
            if let Some([a, b]) = times.range {
                lo = lo.min(a);
                hi = hi.max(b);
            }
            tx.send(Msg::Chunk {
                file: k,
                cols,
                times,
                raw,
            })
            .map_err(|_| gone())?;
        }
        let (info, lost) = match &src {
            Input::Columns(s) => (s.info().clone(), s.lost_chunks()),
            Input::Raw(s) => (s.info().clone(), s.lost_chunks().to_vec()),
        };
        let pass = CloudPass {
            info,
            points: n,
            time_range: (lo <= hi).then_some([lo, hi]),
            broken,
            lost,
        };
        tx.send(Msg::Done { file: k, pass }).map_err(|_| gone())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::ChunkTimes;

    #[test]
    fn chunk_times_see_order_and_gaps() {
        let t = ChunkTimes::of(&[1.0, 2.0, 2.0, 3.5]);
        assert!(t.ordered);
        assert_eq!(t.range, Some([1.0, 3.5]));
        assert!(!ChunkTimes::of(&[1.0, 0.5]).ordered);
        let nan = ChunkTimes::of(&[f64::NAN, 1.0]);
        assert!(!nan.ordered);
        assert_eq!(nan.range, Some([1.0, 1.0]));
        assert_eq!(ChunkTimes::of(&[f64::NAN]).range, None);
    }
}
