//! Point → stretch routing: owned buffers, overlap copies, drop counts, and
//! the closing of a stretch.
//!
//! A stretch is *open* from its first point until the engine closes it
//! ([`Router::close`]); its buffers are then handed out as a [`Stretch`] and
//! freed. A point that arrives for a stretch already closed is *late*: it is
//! counted and dropped (its owner has been diagnosed), as is a late overlap
//! copy. The engine's closing rules make this impossible for the layouts it
//! knows (see [`super::schedule`]); the counts say if it ever happens.

use super::spill::SpillDir;
use crate::error::Result;
use crate::model::PointColumns;
use crate::model::{point_id, Stretch, StretchFrame, StretchPoints};
use crate::trajectory::{Outside, StretchIndex};
use serde::Serialize;
use std::path::PathBuf;

/// Makes room for `n` more points in every column (`reserve_exact` does
/// nothing when they fit already).
fn reserve(p: &mut StretchPoints, n: usize) {
    p.x.reserve_exact(n);
    p.y.reserve_exact(n);
    p.z.reserve_exact(n);
    p.gps_time.reserve_exact(n);
    p.id.reserve_exact(n);
}

/// Appends the points of `b` to `a`, leaving `b` empty (its capacity kept).
fn append(a: &mut StretchPoints, b: &mut StretchPoints) {
    a.x.append(&mut b.x);
    a.y.append(&mut b.y);
    a.z.append(&mut b.z);
    a.gps_time.append(&mut b.gps_time);
    a.id.append(&mut b.id);
}

fn clear(p: &mut StretchPoints) {
    p.x.clear();
    p.y.clear();
    p.z.clear();
    p.gps_time.clear();
    p.id.clear();
}

/// Appends points `sel` of the chunk `cols` (of file number `file`) to `p`,
/// in the order of `sel`.
fn gather(p: &mut StretchPoints, file: usize, cols: &PointColumns, sel: &[u32]) {
    p.x.extend(sel.iter().map(|&i| cols.x[i as usize]));
    p.y.extend(sel.iter().map(|&i| cols.y[i as usize]));
    p.z.extend(sel.iter().map(|&i| cols.z[i as usize]));
    let t = &cols.gps_time;
    p.gps_time.extend(
        sel.iter()
            .map(|&i| t.get(i as usize).copied().unwrap_or(f64::NAN)),
    );
    p.id.extend(sel.iter().map(|&i| point_id(file, cols.index[i as usize])));
}

/// Column sets (and record buffers) of each kind kept for reuse by new
/// stretches: a stretch closes about as often as one opens, so two are
/// enough to avoid nearly every fresh allocation of large columns (each a
/// fresh mapping whose pages the kernel zeroes on first touch). Owned and
/// overlap columns are pooled apart (the overlap ones are smaller), so that
/// reuse does not make a stretch hold more memory than it fills.
const POOL_MAX: usize = 2;

/// Takes from `pool` a buffer for `need` elements: the smallest that holds
/// them, or else the largest (it grows).
fn take_fitting<T>(pool: &mut Vec<T>, need: usize, cap: impl Fn(&T) -> usize) -> Option<T> {
    let k = (0..pool.len())
        .filter(|&k| cap(&pool[k]) >= need)
        .min_by_key(|&k| cap(&pool[k]))
        .or_else(|| (0..pool.len()).max_by_key(|&k| cap(&pool[k])))?;
    Some(pool.swap_remove(k))
}

/// Spare capacity released to the kernel only from this many bytes on.
const RELEASE_MIN_BYTES: usize = 1 << 20;

/// Hands the pages of `v`'s spare capacity beyond its first `keep` elements
/// back to the kernel (`madvise(MADV_DONTNEED)`; they read as zero when
/// touched again). A reused buffer keeps resident every page it has once
/// filled: without this, each buffer of the pools would end up holding as
/// much as the largest stretch it ever served, and over a long street the
/// resident memory would creep up towards that of the largest stretches
/// (measured: +70 MB over a 5 km street). Freeing and allocating afresh
/// instead fragments the allocator's heap, which costs more.
fn release_spare<T: Copy>(v: &mut Vec<T>, keep: usize) {
    #[cfg(target_os = "linux")]
    {
        let size = std::mem::size_of::<T>();
        // SAFETY: sysconf has no preconditions.
        let page = usize::try_from(unsafe { libc::sysconf(libc::_SC_PAGESIZE) }).unwrap_or(0);
        if page == 0 || size == 0 {
            return;
        }
        let base = v.as_mut_ptr() as usize;
        let start = (base + keep.max(v.len()).min(v.capacity()) * size).next_multiple_of(page);
        let end = (base + v.capacity() * size) / page * page;
        if end >= start + RELEASE_MIN_BYTES {
            // SAFETY: [start, end) lies inside the allocation of `v`, in its
            // spare capacity beyond `len` (uninitialised as far as `v` is
            // concerned, so zero pages are as good as any), and is
            // page-aligned; MADV_DONTNEED on private anonymous memory only
            // drops those pages' contents.
            let _ = unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_DONTNEED)
            };
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (v, keep);
}

/// [`release_spare`] on every column.
fn release_spare_columns(p: &mut StretchPoints, keep: usize) {
    release_spare(&mut p.x, keep);
    release_spare(&mut p.y, keep);
    release_spare(&mut p.z, keep);
    release_spare(&mut p.gps_time, keep);
    release_spare(&mut p.id, keep);
}

/// Keeps `v` in `pool` if there is room, or in place of a smaller one.
fn keep_largest<T>(pool: &mut Vec<T>, v: T, cap: impl Fn(&T) -> usize) {
    if cap(&v) == 0 {
        return;
    }
    if pool.len() < POOL_MAX {
        pool.push(v);
    } else if let Some(k) = (0..pool.len()).min_by_key(|&k| cap(&pool[k])) {
        if cap(&pool[k]) < cap(&v) {
            pool[k] = v;
        }
    }
}

/// How many points went where.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RouteCounts {
    /// Points seen.
    pub read: u64,
    /// Points owned by some stretch.
    pub routed: u64,
    /// Copies made into neighbours' overlap buffers.
    pub overlap_copies: u64,
    /// Dropped: behind the first cutting plane.
    pub before_start: u64,
    /// Dropped: ahead of the last cutting plane.
    pub after_end: u64,
    /// Dropped: farther than `max_distance_m` from the path (or not finite).
    pub too_far: u64,
    /// Dropped: in the scanner's own lane, nearer the path than
    /// `roi.min_distance_m` ([`Router::with_lane`]).
    pub in_lane: u64,
    /// Dropped: owned by a stretch that had already been closed.
    pub late: u64,
    /// Overlap copies not made: the neighbour had already been closed.
    pub late_overlap: u64,
}

impl RouteCounts {
    /// Points dropped, for any reason.
    pub fn dropped(&self) -> u64 {
        self.before_start + self.after_end + self.too_far + self.in_lane + self.late
    }
}

/// Buffers of one open stretch.
#[derive(Debug, Default)]
struct Buffers {
    owned: StretchPoints,
    overlap: StretchPoints,
    /// Raw records of the owned points, in the same order, when carried.
    records: Vec<u8>,
}

/// Routes points into per-stretch buffers with a [`StretchIndex`].
#[derive(Debug)]
pub struct Router<'a> {
    index: &'a StretchIndex,
    buffers: Vec<Option<Buffers>>,
    closed: Vec<bool>,
    open: usize,
    max_open: usize,
    held: usize,
    max_held: usize,
    hint: usize,
    counts: RouteCounts,
    spill: Option<(SpillDir, usize)>,
    spilled: Vec<bool>,
    spill_rounds: u64,
    /// Stretches whose points are counted but not kept (a resumed run's
    /// committed stretches, [`Router::skip`]).
    skip: Vec<bool>,
    /// Points of each skipped stretch counted as held since its last spill.
    virt: Vec<usize>,
    /// Bytes per carried raw record (0: records are not carried).
    record_len: usize,
    /// Owned and overlap points the last closed stretch held in memory: the
    /// capacity a new stretch's buffers start with, so that they rarely
    /// grow (each growth of a large column copies it).
    size_hint: [usize; 2],
    /// Emptied buffers for new stretches' owned points (diagnosed
    /// stretches' points, [`Router::recycle`]) and overlap points (closed
    /// stretches' overlap buffers).
    pool: [Vec<StretchPoints>; 2],
    /// Emptied record buffers for new stretches.
    record_pool: Vec<Vec<u8>>,
    /// Per point of the chunk being routed: its owning stretch, or
    /// [`NOWHERE`] (kept between chunks for its capacity).
    owner: Vec<u32>,
    /// Overlap copies of the chunk being routed: (point, stretch).
    copies: Vec<(u32, u32)>,
    /// The stretches a chunk's points go to (scratch of `route_raw`).
    targets: Vec<u32>,
    /// The chunk's points going to one stretch (scratch of `route_raw`).
    sel: Vec<u32>,
    /// Points nearer the path than this are not kept ([`Router::with_lane`];
    /// 0: every point is).
    lane: f64,
}

/// How far inside the lane's edge a point must be to be dropped: the
/// stages measure the distance in their own frame ([`crate::roi::LocalFrame`]),
/// which can differ from the router's in the last bits; the margin keeps
/// every point a stage could look at.
const LANE_MARGIN_M: f64 = 1e-6;

/// [`Router::route_raw`]'s owner of a point that no stretch takes.
const NOWHERE: u32 = u32::MAX;

impl<'a> Router<'a> {
    /// A router with every stretch of `index` open and empty.
    pub fn new(index: &'a StretchIndex) -> Self {
        let n = index.stretch_count();
        Router {
            index,
            buffers: (0..n).map(|_| None).collect(),
            closed: vec![false; n],
            open: 0,
            max_open: 0,
            held: 0,
            max_held: 0,
            hint: 0,
            counts: RouteCounts::default(),
            spill: None,
            spilled: vec![false; n],
            spill_rounds: 0,
            skip: vec![false; n],
            virt: vec![0; n],
            record_len: 0,
            size_hint: [0; 2],
            pool: [Vec::new(), Vec::new()],
            record_pool: Vec::new(),
            owner: Vec::new(),
            copies: Vec::new(),
            targets: Vec::new(),
            sel: Vec::new(),
            lane: 0.0,
        }
    }

    /// Gives back the buffers of a diagnosed stretch (its points, and the
    /// raw records of its owned points) for new stretches to reuse; at most
    /// [`POOL_MAX`] of each are kept, the others are freed.
    pub fn recycle(&mut self, mut points: StretchPoints, mut records: Vec<u8>) {
        clear(&mut points);
        keep_largest(&mut self.pool[0], points, |p| p.x.capacity());
        records.clear();
        keep_largest(&mut self.record_pool, records, Vec::capacity);
    }

    /// Takes every buffer the router holds (its pools of emptied buffers
    /// and those of any stretch still open), leaving it empty, so that the
    /// caller can free them off the critical path ([`free_later`]). The
    /// router must not route or close stretches afterwards.
    pub fn take_memory(&mut self) -> Box<dyn Send> {
        Box::new((
            std::mem::take(&mut self.buffers),
            std::mem::take(&mut self.pool),
            std::mem::take(&mut self.record_pool),
            std::mem::take(&mut self.owner),
            std::mem::take(&mut self.copies),
        ))
    }

    /// An empty column set with room for `n` points, from pool `kind` (0
    /// owned, 1 overlap) when it holds one that fits ([`take_fitting`]).
    fn fresh(&mut self, kind: usize, n: usize) -> StretchPoints {
        let mut p = take_fitting(&mut self.pool[kind], n, |p| p.x.capacity()).unwrap_or_default();
        reserve(&mut p, n);
        release_spare_columns(&mut p, n);
        p
    }

    /// Carries the raw records (`record_len` bytes each) of the owned
    /// points: [`Router::route_raw`] takes them beside the columns and
    /// [`Router::close_carried`] hands them out with the stretch.
    pub fn with_records(mut self, record_len: usize) -> Self {
        self.record_len = record_len;
        self
    }

    /// Drops the points nearer the path than `lane_m` (plan distance from
    /// the chord of the stretch they would go to), counted as `in_lane`:
    /// the scanner's own lane, `roi.min_distance_m`, where no stage looks
    /// (the ROI's façade and ground search starts beyond it, and the
    /// entrance stage's openings and cross-sections skip it; see
    /// [`crate::roi::SideModel::lane_m`]). On a street scan that is the
    /// road under and beside the vehicle, a quarter of the points: the
    /// router neither copies nor holds them. An overlap copy is made only
    /// where the point lies outside the lane of the stretch it goes to
    /// (measured in that stretch's frame: on a curve the chords differ).
    pub fn with_lane(mut self, lane_m: f64) -> Self {
        self.lane = lane_m.max(0.0);
        self
    }

    /// Counts the points of stretch `i` (owned and overlap) without keeping
    /// them: its result is known (a resumed run's journal). Every count and
    /// statistic (points held, open stretches, spills) is what it would be
    /// if they were kept; [`Router::close`] then hands out no points.
    pub fn skip(&mut self, i: usize) {
        self.skip[i] = true;
    }

    /// Spills the open stretches into buckets under `dir` whenever more than
    /// `budget` points are held ([`super::spill`]).
    pub fn with_spill(mut self, dir: PathBuf, budget: usize) -> Self {
        self.spill = Some((SpillDir::new(dir), budget));
        self
    }

    /// Writes every open stretch's buffers to its buckets and frees them,
    /// when more points than the budget are held. Returns whether it did.
    pub fn spill_if_over(&mut self) -> Result<bool> {
        let Some((dir, budget)) = &mut self.spill else {
            return Ok(false);
        };
        if self.held <= *budget {
            return Ok(false);
        }
        for (i, b) in self.buffers.iter_mut().enumerate() {
            if let Some(b) = b {
                dir.append(i, false, &b.owned)?;
                dir.append(i, true, &b.overlap)?;
                // Skipped points count as spilled, as they would have been.
                dir.points += self.virt[i] as u64;
                self.virt[i] = 0;
                dir.append_raw(i, &b.records)?;
                *b = Buffers::default();
                self.spilled[i] = true;
            }
        }
        self.held = 0;
        self.spill_rounds += 1;
        Ok(true)
    }

    /// Times the buffers were spilled, and points written to buckets.
    pub fn spill_counts(&self) -> (u64, u64) {
        (
            self.spill_rounds,
            self.spill.as_ref().map_or(0, |(d, _)| d.points),
        )
    }

    /// The buffers of stretch `i`, opened (from the pools) at its first
    /// point; called for every point routed, so the usual case (open
    /// already) is inlined into the routing loop.
    #[inline]
    fn buffers(&mut self, i: usize) -> &mut Buffers {
        if self.buffers[i].is_none() {
            self.open_buffers(i);
        }
        self.buffers[i].get_or_insert_with(Buffers::default)
    }

    /// Opens the buffers of stretch `i`.
    #[cold]
    fn open_buffers(&mut self, i: usize) {
        self.open += 1;
        self.max_open = self.max_open.max(self.open);
        let [own, ovl] = self.size_hint;
        // The owned columns have room for the overlap too, which is
        // appended to them when the stretch closes.
        let owned = self.fresh(0, own + ovl);
        let overlap = self.fresh(1, ovl);
        let need = own * self.record_len;
        let mut records =
            take_fitting(&mut self.record_pool, need, Vec::capacity).unwrap_or_default();
        records.reserve_exact(need);
        release_spare(&mut records, need);
        self.buffers[i] = Some(Buffers {
            owned,
            overlap,
            records,
        });
    }

    /// Routes a chunk of file number `file`: each point goes to its owning
    /// stretch and, near a cutting plane, also to the neighbour's overlap.
    pub fn route(&mut self, file: usize, cols: &PointColumns) {
        self.route_raw(file, cols, &[]);
    }

    /// [`Router::route`], with the raw records of the chunk's points
    /// (`raw`, concatenated; used when the router carries records, see
    /// [`Router::with_records`], and then it must hold every point's).
    ///
    /// In three passes: every point is located first (the stretch that
    /// owns it, and the overlaps it is copied into); then the owned points
    /// are gathered stretch by stretch (a chunk spans a few; consecutive
    /// points rarely share their owner, the heads' scan lines interleaving
    /// and the lane's points going nowhere: on the benchmark street, runs
    /// of the same owner are 1.25 points long); then the overlap copies,
    /// likewise. Each buffer receives its points in the chunk's order, as
    /// one pass point by point would give them.
    pub fn route_raw(&mut self, file: usize, cols: &PointColumns, raw: &[u8]) {
        let len = self.record_len;
        let n = cols.len();
        debug_assert!(len == 0 || raw.len() == len * n);
        self.counts.read += n as u64;
        let lane = self.lane - LANE_MARGIN_M;
        let mut owner = std::mem::take(&mut self.owner);
        let mut copies = std::mem::take(&mut self.copies);
        owner.clear();
        copies.clear();
        for i in 0..n {
            match self
                .index
                .try_locate_near(self.hint, cols.x[i], cols.y[i], cols.z[i])
            {
                Ok(loc) => {
                    self.hint = loc.stretch;
                    // In the owner's lane, it may still be outside a
                    // neighbour's (on a curve), and context there.
                    if loc.distance < lane {
                        owner.push(NOWHERE);
                        self.counts.in_lane += 1;
                    } else {
                        owner.push(loc.stretch as u32);
                    }
                    // A late point (its owner closed) is context for no one.
                    if !self.closed[loc.stretch] {
                        for j in self.index.overlap_targets(&loc).iter() {
                            if lane > 0.0 && self.index.across(j, cols.x[i], cols.y[i]).abs() < lane
                            {
                                continue;
                            }
                            copies.push((i as u32, j as u32));
                        }
                    }
                }
                Err(why) => {
                    owner.push(NOWHERE);
                    match why {
                        Outside::BeforeStart => self.counts.before_start += 1,
                        Outside::AfterEnd => self.counts.after_end += 1,
                        Outside::TooFar => self.counts.too_far += 1,
                    }
                }
            }
        }
        // The stretches the chunk's points go to, in order of first
        // appearance (a chunk spans a few). The
        // owners of consecutive points alternate (the scanner's heads
        // interleave, and the lane's points go nowhere), so the points are
        // gathered per stretch rather than copied in runs.
        let mut targets = std::mem::take(&mut self.targets);
        let mut sel = std::mem::take(&mut self.sel);
        targets.clear();
        let mut last = NOWHERE;
        for &s in &owner {
            if s != NOWHERE && s != last {
                last = s;
                if !targets.contains(&s) {
                    targets.push(s);
                }
            }
        }
        for &t in &targets {
            sel.clear();
            sel.extend((0..n as u32).filter(|&i| owner[i as usize] == t));
            self.take_owned(file, cols, raw, t as usize, &sel);
        }
        targets.clear();
        let mut last = NOWHERE;
        for &(_, j) in &copies {
            if j != last {
                last = j;
                if !targets.contains(&j) {
                    targets.push(j);
                }
            }
        }
        for &t in &targets {
            sel.clear();
            sel.extend(copies.iter().filter(|&&(_, j)| j == t).map(|&(i, _)| i));
            self.take_overlap(file, cols, t as usize, &sel);
        }
        self.targets = targets;
        self.sel = sel;
        self.owner = owner;
        self.copies = copies;
        self.max_held = self.max_held.max(self.held);
    }

    /// Points `sel` of the chunk (in chunk order), all owned by stretch
    /// `s`, into its buffers (or counted as late, or as skipped).
    fn take_owned(&mut self, file: usize, cols: &PointColumns, raw: &[u8], s: usize, sel: &[u32]) {
        let k = sel.len();
        if self.closed[s] {
            self.counts.late += k as u64;
            return;
        }
        self.counts.routed += k as u64;
        self.held += k;
        if self.skip[s] {
            let _ = self.buffers(s);
            self.virt[s] += k;
            return;
        }
        let len = self.record_len;
        let b = self.buffers(s);
        gather(&mut b.owned, file, cols, sel);
        if len > 0 {
            b.records.reserve(k * len);
            for &i in sel {
                let i = i as usize;
                b.records.extend_from_slice(&raw[i * len..(i + 1) * len]);
            }
        }
    }

    /// Points `sel` of the chunk (in chunk order) into the overlap buffer of
    /// stretch `j` as context (or counted as late, or as skipped).
    fn take_overlap(&mut self, file: usize, cols: &PointColumns, j: usize, sel: &[u32]) {
        let k = sel.len();
        if self.closed[j] {
            self.counts.late_overlap += k as u64;
            return;
        }
        self.held += k;
        self.counts.overlap_copies += k as u64;
        if self.skip[j] {
            let _ = self.buffers(j);
            self.virt[j] += k;
            return;
        }
        gather(&mut self.buffers(j).overlap, file, cols, sel);
    }

    /// True when stretch `i` has been closed.
    pub fn is_closed(&self, i: usize) -> bool {
        self.closed[i]
    }

    /// Closes stretch `i` and hands out its points (owned first, then
    /// overlap) with `frame`; later points for it are late.
    pub fn close(&mut self, i: usize, frame: &StretchFrame) -> Result<Stretch> {
        Ok(self.close_carried(i, frame)?.0)
    }

    /// [`Router::close`], also handing out the raw records of the owned
    /// points (in the order of `points`; empty unless carried).
    pub fn close_carried(&mut self, i: usize, frame: &StretchFrame) -> Result<(Stretch, Vec<u8>)> {
        debug_assert!(!self.closed[i]);
        self.closed[i] = true;
        let b = match self.buffers[i].take() {
            Some(b) => {
                self.open -= 1;
                b
            }
            None => Buffers::default(),
        };
        self.held -= b.owned.len() + b.overlap.len() + self.virt[i];
        self.virt[i] = 0;
        if !b.owned.is_empty() {
            self.size_hint = [b.owned.len(), b.overlap.len()];
        }
        let (mut points, mut o, mut records) = (b.owned, b.overlap, b.records);
        if self.spilled[i] {
            if let Some((dir, _)) = &mut self.spill {
                let mut own = dir.take(i, false)?;
                append(&mut own, &mut points);
                points = own;
                let mut ovl = dir.take(i, true)?;
                append(&mut ovl, &mut o);
                o = ovl;
                let mut rec = dir.take_raw(i)?;
                rec.extend_from_slice(&records);
                records = rec;
            }
        }
        let owned = points.len();
        append(&mut points, &mut o);
        keep_largest(&mut self.pool[1], o, |p| p.x.capacity());
        Ok((
            Stretch {
                frame: frame.clone(),
                points,
                owned,
            },
            records,
        ))
    }

    /// The counts so far.
    pub fn counts(&self) -> &RouteCounts {
        &self.counts
    }

    /// Stretches holding points now.
    pub fn open(&self) -> usize {
        self.open
    }

    /// Most stretches open (holding points) at once so far.
    pub fn max_open(&self) -> usize {
        self.max_open
    }

    /// Most points (owned and overlap copies) held at once so far, counted
    /// after each chunk.
    pub fn max_held(&self) -> usize {
        self.max_held
    }
}

/// Frees `memory` on a thread of its own, without waiting for it.
///
/// A run's last buffers are hundreds of MB: giving their pages back to the
/// kernel takes ~0.1 s on the 100 m benchmark street, on one thread, while
/// the run's last work (compressing `points.laz`) leaves a core idle.
pub fn free_later(memory: Box<dyn Send>) {
    // When no thread can be started, `spawn` drops the closure, and the
    // memory with it, here.
    let _ = std::thread::Builder::new()
        .name("umbral-free".into())
        .spawn(move || drop(memory));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{segment, PathSample, SegmentParams};

    #[test]
    fn a_pooled_buffer_is_the_smallest_that_fits_and_its_spare_pages_can_go() {
        let pool_of = |caps: &[usize]| -> Vec<Vec<u8>> {
            caps.iter().map(|&c| Vec::with_capacity(c)).collect()
        };
        let mut pool = pool_of(&[10, 40, 100]);
        let got = take_fitting(&mut pool, 30, Vec::capacity).unwrap();
        assert!(got.capacity() >= 40 && got.capacity() < 100);
        assert_eq!(pool.len(), 2);
        // None holds it: the largest, to be grown.
        let mut pool = pool_of(&[10, 20]);
        let got = take_fitting(&mut pool, 30, Vec::capacity).unwrap();
        assert!(got.capacity() >= 20 && got.capacity() < 30);
        assert!(take_fitting(&mut Vec::<Vec<u8>>::new(), 30, Vec::capacity).is_none());
        // Releasing the spare pages keeps the elements and the capacity.
        let mut v: Vec<u64> = Vec::with_capacity(1 << 20);
        v.extend((0..1000u64).map(|k| k * 3));
        v.spare_capacity_mut().iter_mut().for_each(|s| {
            let _ = s.write(7);
        });
        release_spare(&mut v, 10);
        assert_eq!(v.len(), 1000);
        assert!(v.capacity() >= 1 << 20);
        assert!(v.iter().enumerate().all(|(k, &x)| x == k as u64 * 3));
        v.resize(1 << 20, 1);
        assert!(v[1000..].iter().all(|&x| x == 1));
    }

    fn street() -> (crate::trajectory::Segmentation, PointColumns) {
        let path: Vec<PathSample> = (0..=300)
            .map(|k| PathSample::timed(k as f64 * 0.1, k as f64 * 0.1, 0.0, 0.0))
            .collect();
        let seg = segment(&path, &SegmentParams::default()).unwrap();
        let mut c = PointColumns::default();
        for k in 0..3000u64 {
            let t = k as f64 * 0.01;
            c.x.push(t);
            c.y.push(if k % 2 == 0 { 6.0 } else { -5.0 });
            c.z.push((k % 7) as f64 * 0.1);
            c.gps_time.push(t);
            c.index.push(k);
        }
        (seg, c)
    }

    #[test]
    fn points_in_the_lane_are_counted_not_kept_and_copied_where_outside_a_neighbours_lane() {
        // A path that turns by 40 degrees at x = 15: near the joint a point
        // can lie within 1.5 m of one chord and beyond it from the other.
        let path: Vec<PathSample> = (0..=300)
            .map(|k| {
                let s = k as f64 * 0.1;
                let (x, y) = if s <= 15.0 {
                    (s, 0.0)
                } else {
                    let a = 40f64.to_radians();
                    (15.0 + (s - 15.0) * a.cos(), (s - 15.0) * a.sin())
                };
                PathSample::timed(s, x, y, 0.0)
            })
            .collect();
        let seg = segment(&path, &SegmentParams::default()).unwrap();
        let index = StretchIndex::new(&seg);
        let lane = 1.5;
        let mut c = PointColumns::default();
        let (mut inside, mut bridged, mut outside) = (0u64, 0u64, 0u64);
        let mut k = 0u64;
        for i in 0..600 {
            for j in 0..40 {
                let (x, y) = (i as f64 * 0.05, -4.0 + j as f64 * 0.2);
                let Ok(loc) = index.try_locate(x, y, 0.0) else {
                    continue;
                };
                let targets: Vec<usize> = index.overlap_targets(&loc).iter().collect();
                if loc.distance < lane {
                    inside += 1;
                    bridged += targets
                        .iter()
                        .filter(|&&t| index.across(t, x, y).abs() >= lane)
                        .count() as u64;
                } else {
                    outside += 1;
                }
                c.x.push(x);
                c.y.push(y);
                c.z.push(0.0);
                c.gps_time.push(k as f64 * 1e-3);
                c.index.push(k);
                k += 1;
            }
        }
        assert!(inside > 0 && outside > 0 && bridged > 0);
        let mut all = Router::new(&index);
        let mut laned = Router::new(&index).with_lane(lane);
        all.route(0, &c);
        laned.route(0, &c);
        assert_eq!(laned.counts().in_lane, inside);
        assert_eq!(laned.counts().routed, outside);
        assert_eq!(all.counts().routed, inside + outside);
        assert_eq!(laned.counts().dropped(), all.counts().dropped() + inside);
        let mut copies = 0;
        for (i, f) in seg.stretches().iter().enumerate() {
            let a = all.close(i, f).unwrap();
            let b = laned.close(i, f).unwrap();
            // What the lane router keeps is what the other keeps outside
            // the lane of the stretch, in the same order.
            let kept = |p: &Stretch, r: std::ops::Range<usize>| -> Vec<u64> {
                r.filter(|&q| index.across(i, p.points.x[q], p.points.y[q]).abs() >= lane)
                    .map(|q| p.points.id[q])
                    .collect()
            };
            assert_eq!(kept(&a, 0..a.owned), b.points.id[..b.owned].to_vec());
            assert_eq!(
                kept(&a, a.owned..a.points.len()),
                b.points.id[b.owned..].to_vec()
            );
            copies += b.points.len() - b.owned;
        }
        assert_eq!(copies as u64, laned.counts().overlap_copies);
    }

    #[test]
    fn spilled_stretches_come_back_whole_and_in_arrival_order() {
        let (seg, c) = street();
        let index = StretchIndex::new(&seg);
        let dir = std::env::temp_dir().join(format!("umbral-spill-test-{}", std::process::id()));
        // Each point's raw "record": its index in the file, 8 bytes.
        let mut plain = Router::new(&index).with_records(8);
        let mut spilling = Router::new(&index)
            .with_spill(dir.clone(), 100)
            .with_records(8);
        for part in 0..3 {
            let idx: Vec<usize> = (part * 1000..(part + 1) * 1000).collect();
            let mut chunk = PointColumns::default();
            for &i in &idx {
                chunk.x.push(c.x[i]);
                chunk.y.push(c.y[i]);
                chunk.z.push(c.z[i]);
                chunk.gps_time.push(c.gps_time[i]);
                chunk.index.push(c.index[i]);
            }
            let raw: Vec<u8> = chunk.index.iter().flat_map(|i| i.to_le_bytes()).collect();
            plain.route_raw(0, &chunk, &raw);
            spilling.route_raw(0, &chunk, &raw);
            assert!(spilling.spill_if_over().unwrap());
        }
        assert_eq!(spilling.spill_counts().0, 3);
        assert!(dir.exists());
        for (i, f) in seg.stretches().iter().enumerate() {
            let (a, ra) = plain.close_carried(i, f).unwrap();
            let (b, rb) = spilling.close_carried(i, f).unwrap();
            assert_eq!(a, b, "stretch {i}");
            assert_eq!(ra, rb, "records of stretch {i}");
            // One record per owned point, its own.
            let own: Vec<u8> = a.points.id[..a.owned]
                .iter()
                .flat_map(|id| (id & ((1 << 40) - 1)).to_le_bytes())
                .collect();
            assert_eq!(ra, own, "stretch {i}");
            assert!(a.owned > 0 && a.points.len() > a.owned);
        }
        assert_eq!(plain.counts(), spilling.counts());
        drop(spilling);
        assert!(!dir.exists());
    }

    #[test]
    fn skipped_stretches_are_counted_as_if_kept_but_hold_no_points() {
        let (seg, c) = street();
        let index = StretchIndex::new(&seg);
        let base = std::env::temp_dir().join(format!("umbral-skip-test-{}", std::process::id()));
        let mut kept = Router::new(&index).with_spill(base.join("a"), 1500);
        let mut skipping = Router::new(&index).with_spill(base.join("b"), 1500);
        let n = seg.stretches().len();
        assert!(n >= 4);
        skipping.skip(1);
        skipping.skip(n - 1);
        for part in 0..3 {
            let mut chunk = PointColumns::default();
            for i in part * 1000..(part + 1) * 1000 {
                chunk.x.push(c.x[i]);
                chunk.y.push(c.y[i]);
                chunk.z.push(c.z[i]);
                chunk.gps_time.push(c.gps_time[i]);
                chunk.index.push(c.index[i]);
            }
            kept.route(0, &chunk);
            skipping.route(0, &chunk);
            assert_eq!(
                kept.spill_if_over().unwrap(),
                skipping.spill_if_over().unwrap()
            );
            assert_eq!(kept.held, skipping.held);
        }
        assert!(kept.spill_counts().0 > 0);
        assert_eq!(kept.spill_counts(), skipping.spill_counts());
        assert_eq!(kept.max_held(), skipping.max_held());
        assert_eq!(kept.max_open(), skipping.max_open());
        assert_eq!(kept.counts(), skipping.counts());
        for (i, f) in seg.stretches().iter().enumerate() {
            let a = kept.close(i, f).unwrap();
            let b = skipping.close(i, f).unwrap();
            if i == 1 || i == n - 1 {
                assert!(a.owned > 0);
                assert!(b.points.is_empty() && b.owned == 0, "stretch {i}");
            } else {
                assert_eq!(a, b, "stretch {i}");
            }
        }
        assert_eq!(kept.held, 0);
        assert_eq!(skipping.held, 0);
        drop((kept, skipping));
        let _ = std::fs::remove_dir_all(&base);
    }
}
