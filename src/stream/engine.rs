//! The bounded-memory engine: threads, channels, backpressure.
//!
//! ```text
//! producer thread ──(bounded: CHUNKS_IN_FLIGHT chunks)──▶ router (this thread)
//!    reads inputs in the schedule's order,               routes points, closes the
//!    LAZ decoded in parallel on the rayon pool           stretches the schedule allows
//!                                                              │ at most 2 × threads
//!                                                              ▼ stretches queued or running
//!                         sink ◀──(results)── rayon tasks: detect_stretch, one stretch each
//!                  (stretch order)
//! ```
//!
//! Memory is what the router holds (the open stretches: those the stream
//! has not provably passed, see [`super::schedule`]), the stretches queued
//! or in the workers (at most twice the thread count: when they lag, the
//! router stops reading and the producer, whose channel is full, waits),
//! the few chunks in the channel (with their raw records when carried,
//! and then the open stretches' owned records too: record length bytes per
//! owned point), and the results: steps and per-side
//! reports (small) and the labels of the labelled points
//! ([`LabelStore`], 8 bytes per point kept: every ROI point when
//! `points.laz` is written by reading the inputs again, only the step
//! points when the records are carried, their labels then going to the
//! on-disk spool with them). For a time-ordered street this is flat in its
//! length (but for the step points); for spatial tiles it is bounded by the
//! stretches one tile touches.
//!
//! With a run journal ([`super::journal`], [`run_journalled`]) each
//! diagnosed stretch is committed to disk as the sink receives it, and the
//! stretches a resumed run finds committed are not diagnosed again: their
//! points are still read and located, but only counted, not kept
//! ([`Router::skip`]: every count and engine statistic is the uninterrupted
//! run's), and when such a stretch closes its journalled result goes to the
//! sink.
//!
//! Results do not depend on the thread count or on how the points are split
//! into files: the router is one thread reading in a fixed order, each
//! stretch's points are put in a canonical order (by time, then position)
//! before the stages, and results are emitted in stretch order.

use super::carry::{kept_records, Carry, RecordSpool};
use super::journal::{Committed, JournalWriter};
use super::labels::LabelStore;
use super::producer::{produce, CloudPass, Msg};
use super::progress::Progress;
use super::router::{RouteCounts, Router};
use super::schedule::{Closing, Cursor, Schedule};
use crate::config::{PipelineConfig, Profile};
use crate::detect::{detect_stretch, Method};
use crate::error::{Error, Result};
use crate::io::CloudInfo;
use crate::model::{Stretch, StretchFrame, StretchPoints, StretchResult};
use crate::trajectory::{SegmentParams, StretchIndex};
use crossbeam_channel::{bounded, unbounded, Receiver, Sender};
use serde::Serialize;
use std::cmp::Ordering;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Decoded chunks the producer may have ready ahead of the router.
const CHUNKS_IN_FLIGHT: usize = 4;

/// What the engine needs.
#[derive(Debug, Clone)]
pub struct EngineInput<'a> {
    /// Input clouds, in command-line order (point ids use this order).
    pub clouds: &'a [PathBuf],
    /// Their header facts, same order.
    pub infos: &'a [CloudInfo],
    /// Stretch frames, times in the trajectory's base.
    pub frames: &'a [StretchFrame],
    /// The index of those stretches.
    pub index: &'a StretchIndex,
    /// The segmentation parameters (reach of the closing rules).
    pub params: &'a SegmentParams,
    /// Time range of the trajectory, when it has time.
    pub traj_range: Option<[f64; 2]>,
    /// Pipeline configuration.
    pub cfg: &'a PipelineConfig,
    /// Regulation profile.
    pub profile: &'a Profile,
    /// Detector.
    pub method: Method,
    /// Where to spill open stretches past the point budget (None: never).
    pub spill_dir: Option<PathBuf>,
    /// A read error ends that input only (`--keep-going`).
    pub keep_going: bool,
    /// Carry the raw records of the labelled points into a spool for
    /// `points.laz` (see [`super::carry`]); every input must then be
    /// LAS/LAZ with `record_len`-byte records.
    pub carry: Option<Carry>,
}

/// Points (owned and overlap copies, 40 bytes each) the router may hold
/// before it spills its open stretches to disk: 320 MB of buffers. A
/// time-ordered simulated street at default density (~100 000 points per
/// metre) holds at most 5.3 M (9 open stretches of 5 m), whatever its
/// length; an unordered single file, or one read against a trajectory
/// without time, reaches the budget and spills.
pub const SPILL_BUDGET_POINTS: usize = 8_000_000;

/// How the engine ran; the same for any thread count.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EngineStats {
    /// Inputs in the order they were read (positions on the command line).
    pub read_order: Vec<usize>,
    /// Stretches closed because the time stream had passed them.
    pub closed_by_time: u64,
    /// Stretches closed because every input that may hold their points had
    /// been read.
    pub closed_by_files: u64,
    /// Most stretches holding points in the router at once.
    pub max_open_stretches: u64,
    /// Most points (owned and overlap copies) held by the router at once.
    pub max_points_held: u64,
    /// Labelled points kept for the writing pass.
    pub labelled_points: u64,
    /// Times the open stretches were spilled to disk.
    pub spill_rounds: u64,
    /// Points written to the spill buckets.
    pub spilled_points: u64,
}

/// What the engine produced.
#[derive(Debug)]
pub struct EngineOutput {
    /// Per input, in command-line order.
    pub passes: Vec<CloudPass>,
    /// Routing counts.
    pub route: RouteCounts,
    /// Per stretch, in stretch order; `labels` are moved to `labels`.
    pub results: Vec<StretchResult>,
    /// Labels of the labelled owned points, sealed.
    pub labels: LabelStore,
    /// Deterministic statistics.
    pub stats: EngineStats,
    /// Most stretches open or in the workers at once (depends on timing).
    pub max_in_flight: usize,
    /// Per input: the shift from trajectory to cloud time base used for
    /// closing (from its first timed chunk).
    pub shifts: Vec<Option<f64>>,
    /// The raw records of the labelled points, in stretch order, when
    /// carried ([`EngineInput::carry`]).
    pub spool: Option<RecordSpool>,
}

/// One diagnosed stretch.
struct Done {
    result: StretchResult,
    labelled: Vec<(u64, u8)>,
    /// Raw records of the `labelled` points, same order (when carried).
    records: Vec<u8>,
    /// Taken from the journal ([`replay`]): not committed again.
    replayed: bool,
}

/// Orders `r` of `p` by (time, x, y, z, id), unless it already is; returns
/// the permutation applied (`perm[k]`: the former index of the point now at
/// `r.start + k`), None when the order was kept.
fn canonical_range(p: &mut StretchPoints, r: std::ops::Range<usize>) -> Option<Vec<usize>> {
    let cmp = |p: &StretchPoints, a: usize, b: usize| {
        p.gps_time[a]
            .total_cmp(&p.gps_time[b])
            .then(p.x[a].total_cmp(&p.x[b]))
            .then(p.y[a].total_cmp(&p.y[b]))
            .then(p.z[a].total_cmp(&p.z[b]))
            .then(p.id[a].cmp(&p.id[b]))
    };
    // Time alone settles almost every pair of a time-ordered stream: a
    // strictly earlier time (`<` is false for NaN and for -0 against +0,
    // which the full comparison then orders) is `Less` in the full order.
    let t = &p.gps_time;
    if r.clone()
        .skip(1)
        .all(|i| t[i - 1] < t[i] || cmp(p, i - 1, i) != Ordering::Greater)
    {
        return None;
    }
    let mut perm: Vec<usize> = r.clone().collect();
    let by_time = r
        .clone()
        .skip(1)
        .all(|i| p.gps_time[i - 1].total_cmp(&p.gps_time[i]) != Ordering::Greater);
    if by_time {
        // The usual case (a time-ordered stream): only points of equal time
        // (returns of one pulse) are out of order; sorting each such run is
        // the whole sort, since the order is total (ids are unique).
        let mut s = 0;
        while s < perm.len() {
            let t = p.gps_time[perm[s]];
            let mut e = s + 1;
            while e < perm.len() && p.gps_time[perm[e]].total_cmp(&t) == Ordering::Equal {
                e += 1;
            }
            if e - s > 1 {
                perm[s..e].sort_unstable_by(|&a, &b| cmp(p, a, b));
            }
            s = e;
        }
    } else {
        perm.sort_unstable_by(|&a, &b| cmp(p, a, b));
    }
    fn apply<T: Copy>(v: &mut [T], start: usize, perm: &[usize]) {
        let tmp: Vec<T> = perm.iter().map(|&i| v[i]).collect();
        v[start..start + perm.len()].copy_from_slice(&tmp);
    }
    apply(&mut p.x, r.start, &perm);
    apply(&mut p.y, r.start, &perm);
    apply(&mut p.z, r.start, &perm);
    apply(&mut p.gps_time, r.start, &perm);
    apply(&mut p.id, r.start, &perm);
    Some(perm)
}

/// The stages on one stretch, its points first put in canonical order;
/// `records` are the raw records of its owned points in arrival order,
/// `len` bytes each (empty when not carried). The stretch's buffers go
/// back to the router through `back` for new stretches to reuse.
fn work(
    mut s: Stretch,
    records: Vec<u8>,
    len: usize,
    cfg: &PipelineConfig,
    profile: &Profile,
    method: Method,
    back: &Sender<Buffers>,
) -> Done {
    let n = s.points.len();
    let perm = canonical_range(&mut s.points, 0..s.owned);
    let _ = canonical_range(&mut s.points, s.owned..n);
    let mut result = detect_stretch(&s, cfg, profile, method);
    let labels = std::mem::take(&mut result.labels);
    let (labelled, kept) = kept_records(
        &s.points.id[..s.owned],
        &labels,
        &records,
        len,
        perm.as_deref(),
    );
    // The router may be gone (an error ended the run): then they are freed.
    let _ = back.send((s.points, records));
    Done {
        result,
        labelled,
        records: kept,
        replayed: false,
    }
}

/// A diagnosed stretch's point columns and record buffer, for reuse.
type Buffers = (StretchPoints, Vec<u8>);

/// A stretch committed by an interrupted run, with carried records: its
/// owned points are put in the canonical order [`work`] gives them, and the
/// records of the points the journal labelled are kept, in that order.
/// The journal's labels must be exactly the labelled points found: else
/// the inputs are not those the journal was made from.
fn replay(
    mut s: Stretch,
    records: Vec<u8>,
    len: usize,
    c: Committed,
) -> std::result::Result<Done, String> {
    let perm = canonical_range(&mut s.points, 0..s.owned);
    let ids = &s.points.id[..s.owned];
    let by_id: std::collections::HashMap<u64, u8> = c.labelled.iter().copied().collect();
    let labels: Vec<u8> = ids
        .iter()
        .map(|id| {
            by_id
                .get(id)
                .copied()
                .unwrap_or(crate::model::label::OUTSIDE)
        })
        .collect();
    let (labelled, records) = kept_records(ids, &labels, &records, len, perm.as_deref());
    if labelled != c.labelled {
        return Err(format!(
            "stretch {}: the journal labels {} points but the inputs hold {} of them in this stretch",
            s.frame.index,
            c.labelled.len(),
            labelled.len()
        ));
    }
    Ok(Done {
        result: c.result,
        labelled,
        records,
        replayed: true,
    })
}

/// Per-input reading state.
#[derive(Debug, Clone, Copy)]
struct FileState {
    ordered: bool,
    last: f64,
}

/// Results arriving in any order, emitted in stretch order.
#[derive(Default)]
struct Sink {
    pending: BTreeMap<usize, Done>,
    next: usize,
    results: Vec<StretchResult>,
    labels: LabelStore,
    spool: Option<RecordSpool>,
}

impl Sink {
    fn take(&mut self, d: Done) -> Result<()> {
        let _ = self.pending.insert(d.result.stretch, d);
        self.drain()
    }

    /// Emits the pending results that come next in stretch order.
    fn drain(&mut self) -> Result<()> {
        while let Some(d) = self.pending.remove(&self.next) {
            if let Some(sp) = &mut self.spool {
                sp.push(&d.labelled, &d.records)?;
            }
            for (id, l) in d.labelled {
                self.labels.push(id, l);
            }
            self.results.push(d.result);
            self.next += 1;
        }
        Ok(())
    }
}

type Reply = std::result::Result<Done, String>;

/// The journal side of a run: where to commit diagnosed stretches, and the
/// stretches a previous run committed.
#[derive(Debug, Default)]
pub struct Resume {
    /// Appends each diagnosed stretch (None: no journal).
    pub writer: Option<JournalWriter>,
    /// Stretches already committed, by index: not diagnosed again.
    pub committed: BTreeMap<usize, Committed>,
    /// A shard of a plan (`umbral plan`) owns the stretches `[first, end)`
    /// only: the others are neither diagnosed nor in the output, their
    /// points give context (overlap) to the owned ones. None: every stretch.
    pub owned: Option<[usize; 2]>,
    /// The journal's record file, when `committed` left their labelled
    /// points in it ([`super::journal::Committed::load_labels`]): they are
    /// read when their stretch is replayed.
    pub labels_file: Option<PathBuf>,
}

struct Driver<'a> {
    input: &'a EngineInput<'a>,
    sched: Schedule,
    router: Router<'a>,
    lo: usize,
    in_flight: usize,
    max_in_flight: usize,
    cap: usize,
    sink: Sink,
    stats: EngineStats,
    shifts: Vec<Option<f64>>,
    files: Vec<FileState>,
    passes: Vec<Option<CloudPass>>,
    replies: Receiver<Reply>,
    reply_tx: Sender<Reply>,
    /// Buffers of diagnosed stretches coming back from the workers.
    recycled: Receiver<Buffers>,
    recycle_tx: Sender<Buffers>,
    /// Routed chunks' buffers going back to the producer.
    free_chunks: Sender<(crate::model::PointColumns, Vec<u8>)>,
    journal: Option<JournalWriter>,
    committed: Vec<bool>,
    /// Committed stretches whose carried records are still to be taken
    /// from their points ([`replay`]); empty when records are not carried.
    replays: BTreeMap<usize, Committed>,
    /// Where `replays` left their labelled points (see [`Resume`]).
    labels_file: Option<PathBuf>,
}

impl<'a> Driver<'a> {
    fn receive(&mut self, progress: &mut Progress) -> Result<()> {
        let r = crate::pool::recv_helping(&self.replies)
            .map_err(|_| Error::Internal("a worker vanished".into()))?;
        self.in_flight -= 1;
        progress.stretch_done();
        let d = r.map_err(|e| Error::Internal(format!("a stage failed: {e}")))?;
        if let (Some(j), false) = (&mut self.journal, d.replayed) {
            j.commit(&d.result, &d.labelled)?;
        }
        self.sink.take(d)
    }

    /// Closes every stretch the schedule allows and hands it to a worker.
    fn close_ready<'s>(
        &mut self,
        cur: Option<Cursor>,
        at_end: bool,
        rs: &rayon::Scope<'s>,
        progress: &mut Progress,
    ) -> Result<()>
    where
        'a: 's,
    {
        let n = self.input.frames.len();
        for i in self.lo..n {
            if self.router.is_closed(i) {
                continue;
            }
            let why = if at_end {
                Closing::Files
            } else {
                self.sched.can_close(i, cur)
            };
            match why {
                Closing::No => continue,
                Closing::Files => self.stats.closed_by_files += 1,
                Closing::Time => self.stats.closed_by_time += 1,
            }
            // Diagnosed by the interrupted run, records carried: the result
            // comes from the journal, the records of its labelled points
            // from the stretch's points, on a worker ([`replay`]).
            let mut replay_of = self.replays.remove(&i);
            if let (Some(c), Some(path)) = (&mut replay_of, &self.labels_file) {
                c.load_labels(path)?;
            }
            if self.committed[i] && replay_of.is_none() {
                // Its result is already in the sink; only the buffers go.
                drop(self.router.close(i, &self.input.frames[i])?);
                progress.stretch_done();
                continue;
            }
            while self.in_flight >= self.cap {
                self.receive(progress)?;
            }
            let (s, records) = self.router.close_carried(i, &self.input.frames[i])?;
            self.in_flight += 1;
            let (cfg, profile, method) = (self.input.cfg, self.input.profile, self.input.method);
            let len = self.input.carry.as_ref().map_or(0, |c| c.record_len);
            let tx = self.reply_tx.clone();
            let back = self.recycle_tx.clone();
            rs.spawn(move |_| {
                let r =
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match replay_of {
                        Some(c) => replay(s, records, len, c),
                        None => Ok(work(s, records, len, cfg, profile, method, &back)),
                    }))
                    .map_err(|p| {
                        p.downcast_ref::<String>()
                            .cloned()
                            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_else(|| "panic".into())
                    })
                    .and_then(|r| r);
                let _ = tx.send(r);
            });
            self.max_in_flight = self.max_in_flight.max(self.in_flight + self.router_open());
        }
        while self.lo < n && self.router.is_closed(self.lo) {
            self.lo += 1;
        }
        Ok(())
    }

    fn router_open(&self) -> usize {
        self.router.open()
    }

    fn drive<'s>(
        &mut self,
        rx: Receiver<Msg>,
        rs: &rayon::Scope<'s>,
        progress: &mut Progress,
    ) -> Result<()>
    where
        'a: 's,
    {
        self.close_ready(None, false, rs, progress)?;
        // The main thread is a pool worker (`crate::pool`): while no chunk
        // has come, it decodes chunks and diagnoses stretches.
        while let Ok(msg) = crate::pool::recv_helping(&rx) {
            match msg {
                Msg::Chunk {
                    file,
                    cols,
                    times,
                    raw,
                } => {
                    let st = &mut self.files[file];
                    st.ordered &= times.ordered && (st.last.is_nan() || times.first >= st.last);
                    st.last = times.last;
                    if self.shifts[file].is_none() {
                        if let (Some(c), Some(t)) = (times.range, self.input.traj_range) {
                            let gt = self.input.infos[file].gps_time_type;
                            self.shifts[file] = Some(crate::timebase::reconcile(gt, c, t).shift_s);
                        }
                    }
                    let watermark =
                        (st.ordered && self.input.traj_range.is_some()).then_some(times.last);
                    while let Ok((p, r)) = self.recycled.try_recv() {
                        self.router.recycle(p, r);
                    }
                    self.router.route_raw(file, &cols, &raw);
                    let _ = self.router.spill_if_over()?;
                    progress.points(cols.len());
                    // The producer fills them again; never waits (when it
                    // has enough, or has finished, they are freed here).
                    let _ = self.free_chunks.try_send((cols, raw));
                    let cur = Cursor {
                        file,
                        watermark,
                        shift_s: self.shifts[file].unwrap_or(0.0),
                    };
                    self.close_ready(Some(cur), false, rs, progress)?;
                }
                Msg::Done { file, pass } => {
                    self.sched.file_done(file);
                    self.passes[file] = Some(pass);
                    self.close_ready(None, false, rs, progress)?;
                }
                Msg::Failed(e) => return Err(e),
            }
        }
        self.close_ready(None, true, rs, progress)?;
        while self.in_flight > 0 {
            self.receive(progress)?;
        }
        Ok(())
    }
}

/// Runs the engine over every input (module docs), without a journal.
pub fn run(input: &EngineInput<'_>, progress: &mut Progress) -> Result<EngineOutput> {
    run_journalled(input, progress, Resume::default())
}

/// [`run`], committing each diagnosed stretch to `resume.writer` and taking
/// the stretches of `resume.committed` from it instead of diagnosing them.
pub fn run_journalled(
    input: &EngineInput<'_>,
    progress: &mut Progress,
    resume: Resume,
) -> Result<EngineOutput> {
    let bounds: Vec<_> = input.infos.iter().map(|i| i.bounds).collect();
    let sched = Schedule::new(input.frames, &bounds, input.params);
    let order = sched.read_order().to_vec();
    let threads = rayon::current_num_threads().max(1);
    let (reply_tx, replies) = unbounded();
    let (recycle_tx, recycled) = unbounded();
    // Bounded like the chunk channel: at most as many chunk buffers wait
    // to be refilled as chunks wait to be routed.
    let (free_chunks, free_rx) = bounded(CHUNKS_IN_FLIGHT);
    let nfiles = input.clouds.len();
    let spool = input
        .carry
        .as_ref()
        .map(|c| RecordSpool::create(&c.spool, c.record_len))
        .transpose()?;
    let mut router = match &input.spill_dir {
        Some(dir) => Router::new(input.index).with_spill(dir.clone(), SPILL_BUDGET_POINTS),
        None => Router::new(input.index),
    };
    if let Some(c) = &input.carry {
        router = router.with_records(c.record_len);
    }
    router = router.with_lane(input.cfg.roi.min_distance_m);
    let mut d = Driver {
        input,
        sched,
        router,
        lo: 0,
        in_flight: 0,
        max_in_flight: 0,
        cap: 2 * threads,
        sink: Sink {
            // With a spool, the labels of the ROI points travel with their
            // records; the map keeps the step points' only.
            labels: if spool.is_some() {
                LabelStore::steps_only()
            } else {
                LabelStore::default()
            },
            spool,
            ..Sink::default()
        },
        stats: EngineStats {
            read_order: order.clone(),
            ..EngineStats::default()
        },
        shifts: vec![None; nfiles],
        files: vec![
            FileState {
                ordered: true,
                last: f64::NAN,
            };
            nfiles
        ],
        passes: vec![None; nfiles],
        replies,
        reply_tx,
        recycled,
        recycle_tx,
        free_chunks,
        journal: resume.writer,
        committed: vec![false; input.frames.len()],
        replays: BTreeMap::new(),
        labels_file: resume.labels_file.clone(),
    };
    for (i, mut c) in resume.committed {
        if i < d.committed.len() {
            d.committed[i] = true;
            if input.carry.is_some() {
                // `points.laz` needs the records of its labelled points:
                // its points are kept, and the result waits for them.
                let _ = d.replays.insert(i, c);
                continue;
            }
            if let Some(path) = &d.labels_file {
                // Not replayed: the sink takes the labels now.
                c.load_labels(path)?;
            }
            d.router.skip(i);
            let _ = d.sink.pending.insert(
                i,
                Done {
                    result: c.result,
                    labelled: c.labelled,
                    records: Vec::new(),
                    replayed: true,
                },
            );
        }
    }
    let owned = resume.owned;
    let owns = |i: usize| owned.is_none_or(|[a, e]| (a..e).contains(&i));
    for i in (0..input.frames.len()).filter(|&i| !owns(i)) {
        if !d.committed[i] {
            // Another shard's stretch: skipped like a committed one, with
            // an empty stand-in result that is dropped below.
            d.committed[i] = true;
            d.router.skip(i);
            let _ = d.sink.pending.insert(
                i,
                Done {
                    result: StretchResult {
                        stretch: i,
                        labels: Vec::new(),
                        steps: Vec::new(),
                        sides: Vec::new(),
                        entrances: Default::default(),
                    },
                    labelled: Vec::new(),
                    records: Vec::new(),
                    replayed: true,
                },
            );
        }
    }
    let (tx, rx) = bounded::<Msg>(CHUNKS_IN_FLIGHT);
    let clouds = input.clouds;
    let carry = input.carry.is_some();
    std::thread::scope(|ts| {
        let order = &order;
        let keep_going = input.keep_going;
        let producer = ts.spawn(move || produce(clouds, order, keep_going, carry, &tx, &free_rx));
        let out = rayon::in_place_scope(|rs| d.drive(rx, rs, progress));
        // After an error the producer may still wait for a chunk's decoding.
        let joined = crate::pool::join_helping(producer);
        out?;
        joined.map_err(|_| Error::Internal("the reader thread panicked".into()))
    })?;
    let passes = d
        .passes
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| Error::Internal("an input was not read to its end".into()))?;
    // Stretches taken from the journal after the last diagnosed one.
    d.sink.drain()?;
    if !d.sink.pending.is_empty() || d.sink.results.len() != input.frames.len() {
        return Err(Error::Internal(format!(
            "{} of {} stretches reached the sink",
            d.sink.results.len(),
            input.frames.len()
        )));
    }
    d.sink.results.retain(|r| owns(r.stretch));
    let mut labels = d.sink.labels;
    labels.seal();
    let mut stats = d.stats;
    stats.max_open_stretches = d.router.max_open() as u64;
    stats.max_points_held = d.router.max_held() as u64;
    stats.labelled_points = labels.len() as u64;
    (stats.spill_rounds, stats.spilled_points) = d.router.spill_counts();
    let route = d.router.counts().clone();
    // The stretch buffers are no longer needed: freed while the outputs
    // are written.
    let spare: Vec<Buffers> = d.recycled.try_iter().collect();
    super::router::free_later(Box::new((d.router.take_memory(), spare)));
    Ok(EngineOutput {
        passes,
        route,
        results: d.sink.results,
        labels,
        stats,
        max_in_flight: d.max_in_flight,
        shifts: d.shifts,
        spool: d.sink.spool,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_order_sorts_by_time_then_position() {
        let mut p = StretchPoints::default();
        p.push(1.0, 0.0, 0.0, 2.0, 10);
        p.push(0.0, 0.0, 0.0, 1.0, 11);
        p.push(0.5, 0.0, 0.0, 1.0, 12);
        p.push(9.0, 0.0, 0.0, 0.0, 13);
        assert_eq!(canonical_range(&mut p, 0..3), Some(vec![1, 2, 0]));
        assert_eq!(canonical_range(&mut p, 0..3), None);
        // Time-ordered with ties: only the runs of equal time move.
        let mut q = StretchPoints::default();
        for (k, (t, x)) in [
            (0.0, 2.0),
            (0.0, 1.0),
            (1.0, 0.0),
            (2.0, 5.0),
            (2.0, 4.0),
            (2.0, 3.0),
        ]
        .into_iter()
        .enumerate()
        {
            q.push(x, 0.0, 0.0, t, 20 + k as u64);
        }
        assert_eq!(canonical_range(&mut q, 0..6), Some(vec![1, 0, 2, 5, 4, 3]));
        assert_eq!(q.x, vec![1.0, 2.0, 0.0, 3.0, 4.0, 5.0]);
        assert_eq!(q.id, vec![21, 20, 22, 25, 24, 23]);
        assert_eq!(p.id, vec![11, 12, 10, 13]);
        assert_eq!(p.x, vec![0.0, 0.5, 1.0, 9.0]);
        // Times that `<` does not order (NaN, +0 before -0) are ordered by
        // the full comparison: total order, NaN last, -0 before +0.
        let mut z = StretchPoints::default();
        z.push(0.0, 0.0, 0.0, 0.0, 30);
        z.push(0.0, 0.0, 0.0, -0.0, 31);
        z.push(0.0, 0.0, 0.0, f64::NAN, 32);
        z.push(0.0, 0.0, 0.0, 1.0, 33);
        assert_eq!(canonical_range(&mut z, 0..4), Some(vec![1, 0, 3, 2]));
        assert_eq!(z.id, vec![31, 30, 33, 32]);
        assert_eq!(canonical_range(&mut z, 0..4), None);
    }
}
