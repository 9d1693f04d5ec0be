//! LAZ chunks decoded ahead of the reader, each chunk a rayon task of its own.
//!
//! Decoding a batch of chunks with one parallel call and waiting for the
//! whole batch left the workers idle at the end of every batch (its last
//! chunk decoding on one worker while the other waited) and while the
//! reader turned the batch into columns: on the 100 m benchmark street at
//! 2 threads the two workers slept ~0.84 s of a ~4 s run, ~0.6 s of it in
//! those two waits (`perf record -e sched:sched_switch`). Here each chunk
//! is one task; up to a window of chunks is decoding or decoded ahead of the
//! reader, so a worker that finishes a chunk takes the next at once, and the
//! reader takes the chunks in file order. The decoded bytes are the same
//! (each chunk is decoded from its own start, as in the batch call).

use crate::io::guard::guarded;
use crossbeam_channel::{bounded, Receiver};
use std::collections::VecDeque;
use std::sync::Arc;

/// One chunk to decode: its bytes in the file and how many points to take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ChunkJob {
    /// Offset of its first byte in the file.
    pub start: usize,
    /// Its compressed size (from the chunk table).
    pub bytes: usize,
    /// Points decoded from it (its count, or fewer for the last chunk when
    /// the header counts fewer).
    pub points: u64,
}

/// Why a chunk could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum ChunkFailure {
    /// The decoder returned an error (its text).
    Failed(String),
    /// The decoder panicked (the panic's text).
    Crashed(String),
}

/// A decoded chunk: its records, or why it failed (the buffer comes back
/// either way, for reuse).
type Decoded = (Vec<u8>, Result<(), ChunkFailure>);

/// Chunks in flight, oldest first.
pub(crate) struct ChunkPipeline<M> {
    map: M,
    vlr: Arc<laz::LazVlr>,
    record_len: usize,
    jobs: Vec<ChunkJob>,
    /// The next job to start.
    next: usize,
    /// Started and not yet taken, in file order.
    pending: VecDeque<(ChunkJob, Receiver<Decoded>)>,
    /// Decoded bytes the pending chunks make.
    pending_bytes: usize,
    window_chunks: usize,
    window_bytes: usize,
    /// Buffers handed back by the reader.
    free: Vec<Vec<u8>>,
    /// The fields decoded.
    selection: laz::DecompressionSelection,
}

impl<M> ChunkPipeline<M>
where
    M: AsRef<[u8]> + Clone + Send + Sync + 'static,
{
    /// A pipeline over `jobs` (in file order) of the file in `map`, with at
    /// most `window_chunks` chunks and (beyond the first) `window_bytes`
    /// decoded bytes in flight.
    pub fn new(
        map: M,
        vlr: laz::LazVlr,
        record_len: usize,
        jobs: Vec<ChunkJob>,
        window_chunks: usize,
        window_bytes: usize,
    ) -> Self {
        ChunkPipeline {
            map,
            vlr: Arc::new(vlr),
            record_len,
            jobs,
            next: 0,
            pending: VecDeque::new(),
            pending_bytes: 0,
            window_chunks: window_chunks.max(1),
            window_bytes,
            free: Vec::new(),
            selection: laz::DecompressionSelection::all(),
        }
    }

    /// From now on only the fields routing needs are decoded: x, y, the
    /// return and channel fields (always decoded), z and GPS time. In the
    /// layered chunks of LAS 1.4 point formats 6 to 10 the other layers
    /// are skipped, and their bytes in the records are left as they are
    /// (zero, or a recycled buffer's); other formats decode every field.
    /// Chunks already started are decoded whole.
    pub fn decode_geometry_only(&mut self) {
        self.selection = laz::DecompressionSelection::base()
            .decompress_z()
            .decompress_gps_time();
    }

    fn out_len(&self, job: &ChunkJob) -> usize {
        usize::try_from(job.points)
            .unwrap_or(usize::MAX)
            .saturating_mul(self.record_len)
    }

    /// Starts chunks until the window is full.
    fn fill(&mut self) {
        while let Some(&job) = self.jobs.get(self.next) {
            let len = self.out_len(&job);
            let room = self.pending.is_empty()
                || (self.pending.len() < self.window_chunks
                    && self.pending_bytes.saturating_add(len) <= self.window_bytes);
            if !room {
                break;
            }
            let mut buf = self.free.pop().unwrap_or_default();
            let (tx, rx) = bounded(1);
            let (map, vlr) = (self.map.clone(), Arc::clone(&self.vlr));
            let selection = self.selection;
            rayon::spawn(move || {
                // Every byte is written by the decoder; only a longer
                // buffer gets new (zeroed) bytes.
                buf.resize(len, 0);
                let r = decode_chunk(map.as_ref(), job, &vlr, selection, &mut buf);
                // The reader may be gone (an error ended the run).
                let _ = tx.send((buf, r));
            });
            self.pending.push_back((job, rx));
            self.pending_bytes = self.pending_bytes.saturating_add(len);
            self.next += 1;
        }
    }

    /// The next chunk in file order, waiting for it to be decoded: its
    /// records (`points × record_len` bytes) or why it failed, and its job.
    /// None when every chunk has been taken.
    pub fn take(&mut self) -> Option<(ChunkJob, Decoded)> {
        self.fill();
        let (job, rx) = self.pending.pop_front()?;
        self.pending_bytes = self.pending_bytes.saturating_sub(self.out_len(&job));
        // On the reader's own thread, a plain wait; on a pool thread, it
        // decodes (this chunk, or others) meanwhile (`crate::pool`).
        let got = crate::pool::recv_helping(&rx).unwrap_or_else(|_| {
            (
                Vec::new(),
                Err(ChunkFailure::Crashed("the decoding task vanished".into())),
            )
        });
        // Start the next ones before the reader uses this one.
        self.fill();
        Some((job, got))
    }

    /// Gives a buffer back for a later chunk.
    pub fn recycle(&mut self, buf: Vec<u8>) {
        if buf.capacity() > 0 && self.free.len() < self.window_chunks {
            self.free.push(buf);
        }
    }

    /// Bytes of the file before which no chunk still to be decoded reads.
    pub fn read_to(&self) -> usize {
        self.pending
            .front()
            .map(|(j, _)| j.start)
            .or_else(|| self.jobs.get(self.next).map(|j| j.start))
            .unwrap_or(usize::MAX)
    }
}

/// Decodes `job.points` points of the chunk `job` of `file` into `out`
/// (the fields of `selection`).
fn decode_chunk(
    file: &[u8],
    job: ChunkJob,
    vlr: &laz::LazVlr,
    selection: laz::DecompressionSelection,
    out: &mut [u8],
) -> Result<(), ChunkFailure> {
    let src = job
        .start
        .checked_add(job.bytes)
        .and_then(|end| file.get(job.start..end))
        .ok_or_else(|| ChunkFailure::Failed("the chunk lies outside the file".into()))?;
    let entry = laz::laszip::ChunkTableEntry {
        point_count: job.points,
        byte_count: job.bytes as u64,
    };
    match guarded(|| laz::par_decompress_selective(src, out, vlr, &[entry], selection)) {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(ChunkFailure::Failed(e.to_string())),
        Err(p) => Err(ChunkFailure::Crashed(p)),
    }
}

/// The jobs of a checked chunk table: chunk `k` starts where chunk `k - 1`
/// ends, the first at `first_byte`; they cover the header's `count` points
/// (the last one cut to them), chunks without points are left out.
pub(crate) fn jobs_of(
    table: &[laz::laszip::ChunkTableEntry],
    first_byte: u64,
    count: u64,
) -> Vec<ChunkJob> {
    let mut jobs = Vec::with_capacity(table.len());
    let (mut at, mut covered) = (first_byte, 0u64);
    for e in table {
        if covered >= count {
            break;
        }
        let points = e.point_count.min(count - covered);
        if points > 0 {
            jobs.push(ChunkJob {
                start: usize::try_from(at).unwrap_or(usize::MAX),
                bytes: usize::try_from(e.byte_count).unwrap_or(usize::MAX),
                points,
            });
        }
        covered += points;
        at = at.saturating_add(e.byte_count);
    }
    jobs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_follow_the_table_and_stop_at_the_header_count() {
        let e = |p, b| laz::laszip::ChunkTableEntry {
            point_count: p,
            byte_count: b,
        };
        let jobs = jobs_of(&[e(10, 100), e(0, 8), e(10, 90), e(10, 95)], 1000, 25);
        assert_eq!(
            jobs,
            vec![
                ChunkJob {
                    start: 1000,
                    bytes: 100,
                    points: 10
                },
                ChunkJob {
                    start: 1108,
                    bytes: 90,
                    points: 10
                },
                ChunkJob {
                    start: 1198,
                    bytes: 95,
                    points: 5
                },
            ]
        );
    }
}
