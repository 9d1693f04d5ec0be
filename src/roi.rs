//! ROI isolation (SPEC "The pipeline" step 2): per stretch and side of the
//! street, the façade line, the local ground in front of it and the region of
//! interest at the façade foot where entrance steps are.
//!
//! Everything is computed in the stretch frame, as f64 metres relative to
//! the stretch origin: `a` = horizontal distance along the street (along the
//! plan direction of `v`), `x` = plan distance across the street from the
//! chord, towards the side (positive on both sides), `h` = world z minus the
//! origin's z (vertical, so risers stay vertical on a grade).
//!
//! # Method
//! - **Bins along the street** (`roi.bin_m`, 0.5 m). The façade and the ground
//!   are estimated per bin, never as one plane per stretch: a setback between
//!   two buildings, the sagitta of a curved street and a 6 % grade are all
//!   followed bin by bin.
//! - **Façade.** In each bin, the points between `facade_band_low_m` and
//!   `facade_band_high_m` above a rough ground (a low percentile of every
//!   height in the bin) are binned across the street in `facade_cell_m`
//!   cells; a cell whose points cover at least `facade_min_coverage` of the
//!   band's height cells is vertical support, and the façade is the farthest
//!   such cell (cars, pedestrians, trees in front are skipped because they are
//!   nearer and because they rarely cover the band). Its position is the
//!   median `x` of the supporting points, then a median filter over
//!   neighbouring bins removes single posts. A side where too few bins find a
//!   façade (a square, a park) has no ROI, and its report says so.
//! - **Ground.** Per bin, from the points between the façade and
//!   `ground_band_m` in front of it (the sidewalk, not the road beyond the
//!   kerb): a low percentile seeds the level, the median of the points within
//!   `ground_tolerance_m` of it is the bin's ground; the ground between bin
//!   centres is interpolated linearly.
//! - **ROI** = points from `behind_m` behind to `front_m` in front of the
//!   façade and from `below_ground_m` below to `above_ground_m` above the local
//!   ground. ROI ground points are those within `ground_tolerance_m` of it.
//!   The side's ground z (SideReport, paper's proximity test) is the
//!   `ground_percentile` (25th, paper) percentile of the ROI ground points.

use crate::config::RoiParams;
use crate::model::{Side, SideReport, Stretch};

/// The local frame of a stretch: plan directions along and across.
#[derive(Debug, Clone, Copy)]
pub struct LocalFrame {
    /// World origin.
    pub origin: [f64; 3],
    /// Horizontal unit vector along the street.
    pub along: [f64; 2],
    /// Horizontal unit vector to the left.
    pub left: [f64; 2],
}

impl LocalFrame {
    /// The frame of `stretch`.
    pub fn of(stretch: &Stretch) -> LocalFrame {
        let f = &stretch.frame;
        let n = f.w[0].hypot(f.w[1]).max(1e-12);
        let left = [f.w[0] / n, f.w[1] / n];
        LocalFrame {
            origin: f.origin,
            along: [left[1], -left[0]],
            left,
        }
    }

    /// `(a, c, h)`: along, across (positive left), height above the origin.
    #[inline]
    pub fn local(&self, x: f64, y: f64, z: f64) -> (f64, f64, f64) {
        let dx = x - self.origin[0];
        let dy = y - self.origin[1];
        (
            dx * self.along[0] + dy * self.along[1],
            dx * self.left[0] + dy * self.left[1],
            z - self.origin[2],
        )
    }

    /// World point of local `(a, c, h)`.
    pub fn world(&self, a: f64, c: f64, h: f64) -> [f64; 3] {
        [
            self.origin[0] + a * self.along[0] + c * self.left[0],
            self.origin[1] + a * self.along[1] + c * self.left[1],
            self.origin[2] + h,
        ]
    }
}

/// Per-bin façade and ground model of one side.
#[derive(Debug, Clone, PartialEq)]
pub struct SideModel {
    /// `a` of the start of bin 0.
    pub a0: f64,
    /// Bin length along the street.
    pub bin_m: f64,
    /// Façade distance `x` per bin (filled where a bin found none).
    pub facade_x: Vec<f64>,
    /// Ground height `h` per bin (filled where a bin found none).
    pub ground_h: Vec<f64>,
    /// Plan distance from the chord within which points are the scanner's
    /// own lane (`roi.min_distance_m`): no stage looks at them.
    pub lane_m: f64,
}

impl SideModel {
    fn bin_of(&self, a: f64) -> usize {
        // The float-to-int cast truncates, which is the floor here: a
        // negative (or NaN) quotient saturates to bin 0, as the floor would
        // after clamping. (`floor` is a libm call on the baseline target.)
        let b = ((a - self.a0) / self.bin_m) as usize;
        b.min(self.facade_x.len().saturating_sub(1))
    }

    /// Façade distance at `a` (piecewise constant: setbacks are sharp).
    pub fn facade_at(&self, a: f64) -> f64 {
        self.facade_x[self.bin_of(a)]
    }

    /// Ground height at `a` (linear between bin centres).
    pub fn ground_at(&self, a: f64) -> f64 {
        self.ground_at_q((a - self.a0) / self.bin_m)
    }

    /// [`SideModel::ground_at`] from `q = (a - a0) / bin_m`, the position in
    /// bins (for a caller that has it already).
    #[inline]
    fn ground_at_q(&self, q: f64) -> f64 {
        let n = self.ground_h.len();
        let t = q - 0.5;
        if t <= 0.0 || n == 1 {
            return self.ground_h[0];
        }
        // t > 0: truncation is the floor.
        let i = t as usize;
        if i + 1 >= n {
            return self.ground_h[n - 1];
        }
        let f = t - i as f64;
        self.ground_h[i] * (1.0 - f) + self.ground_h[i + 1] * f
    }
}

/// The ROI of one side of a stretch: its points and the model behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct SideRoi {
    /// What is reported about this side.
    pub report: SideReport,
    /// The façade and ground model (None without a façade).
    pub model: Option<SideModel>,
    /// Indices (into the stretch's points, owned and overlap) of ROI points.
    pub idx: Vec<u32>,
    /// Along-street coordinate of each ROI point.
    pub a: Vec<f64>,
    /// Plan distance from the chord, towards the side.
    pub x: Vec<f64>,
    /// Distance in front of the local façade (positive towards the street).
    pub d: Vec<f64>,
    /// Height above the stretch origin.
    pub h: Vec<f64>,
    /// Height above the local ground.
    pub hg: Vec<f64>,
    /// ROI ground point.
    pub ground: Vec<bool>,
    /// Along-street extent of the stretch's owned points.
    pub owned_a: (f64, f64),
}

impl SideRoi {
    /// Number of ROI points.
    pub fn len(&self) -> usize {
        self.idx.len()
    }

    /// True when the side has no ROI point.
    pub fn is_empty(&self) -> bool {
        self.idx.is_empty()
    }

    fn empty(side: Side, note: String, owned_a: (f64, f64)) -> SideRoi {
        SideRoi {
            report: SideReport {
                side,
                has_roi: false,
                facade_offset_m: None,
                facade_angle_rad: None,
                ground_z: None,
                roi_points: 0,
                vertical_points: 0,
                foot_density_per_m2: None,
                note: Some(note),
            },
            model: None,
            idx: Vec::new(),
            a: Vec::new(),
            x: Vec::new(),
            d: Vec::new(),
            h: Vec::new(),
            hg: Vec::new(),
            ground: Vec::new(),
            owned_a,
        }
    }
}

/// The `q`-th percentile (0–100) of `v` (reordered), nearest rank.
pub fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = (((q / 100.0) * (v.len() - 1) as f64).round() as usize).min(v.len() - 1);
    let (_, m, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *m
}

/// Every point of a stretch in its [`LocalFrame`]: computed once per
/// stretch and shared by the stages that need the local coordinates of all
/// its points (ROI isolation, door openings, entrance cross-sections), so
/// that none of them transforms the whole stretch again. The values are
/// exactly those of [`LocalFrame::local`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LocalCoords {
    /// Along the street.
    pub a: Vec<f64>,
    /// Across the street (positive left).
    pub c: Vec<f64>,
    /// Height above the frame's origin.
    pub h: Vec<f64>,
}

impl LocalCoords {
    /// The local coordinates of every point of `stretch` (owned, then
    /// overlap).
    pub fn of(stretch: &Stretch) -> LocalCoords {
        let mut l = LocalCoords::default();
        l.fill(stretch);
        l
    }

    /// Replaces the coordinates by those of `stretch`, reusing the buffers.
    pub fn fill(&mut self, stretch: &Stretch) {
        let fr = LocalFrame::of(stretch);
        let pts = &stretch.points;
        let n = pts.len();
        let LocalCoords { a, c, h } = self;
        for v in [&mut *a, &mut *c, &mut *h] {
            v.clear();
            v.reserve(n);
        }
        for ((&x, &y), &z) in pts.x.iter().zip(&pts.y).zip(&pts.z) {
            let (la, lc, lh) = fr.local(x, y, z);
            a.push(la);
            c.push(lc);
            h.push(lh);
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// True without points.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
}

/// Isolates the ROI of both sides of `stretch` (left first).
pub fn isolate(stretch: &Stretch, p: &RoiParams) -> [SideRoi; 2] {
    isolate_in(stretch, &LocalCoords::of(stretch), p)
}

/// [`isolate`] with the stretch's local coordinates already computed
/// (`local` must be `LocalCoords::of(stretch)`).
pub fn isolate_in(stretch: &Stretch, local: &LocalCoords, p: &RoiParams) -> [SideRoi; 2] {
    debug_assert_eq!(local.len(), stretch.points.len());
    let (la, lc, lh) = (&local.a[..], &local.c[..], &local.h[..]);
    // The along extent of the owned points outside the scanner's lane
    // (the points the stages look at; the streaming engine does not keep
    // the others, see `crate::stream::Router::with_lane`).
    let (mut oa0, mut oa1) = (f64::INFINITY, f64::NEG_INFINITY);
    let owned = stretch.owned.min(la.len());
    for (&a, &c) in la[..owned].iter().zip(&lc[..owned]) {
        if c.abs() >= p.min_distance_m {
            oa0 = oa0.min(a);
            oa1 = oa1.max(a);
        }
    }
    if oa0 > oa1 {
        oa0 = 0.0;
        oa1 = stretch.frame.length_m();
    }
    let owned_a = (oa0, oa1);
    // Working columns, reused by this thread from one side and stretch to
    // the next.
    thread_local! {
        static SCRATCH: std::cell::RefCell<SideScratch> = Default::default();
    }
    let mut scratch = SCRATCH.with(|s| std::mem::take(&mut *s.borrow_mut()));
    let out = [Side::Left, Side::Right].map(|side| {
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        isolate_side(stretch, side, sign, la, lc, lh, owned_a, p, &mut scratch)
    });
    SCRATCH.with(|s| *s.borrow_mut() = scratch);
    out
}

/// Per-side working columns of [`isolate_side`] (their contents do not
/// outlive a call).
#[derive(Debug, Default)]
struct SideScratch {
    cand: Vec<u32>,
    cq: Vec<f64>,
    cb: Vec<u32>,
    bx: Vec<f64>,
    bh: Vec<f64>,
}

#[allow(clippy::too_many_arguments)]
fn isolate_side(
    stretch: &Stretch,
    side: Side,
    sign: f64,
    la: &[f64],
    lc: &[f64],
    lh: &[f64],
    owned_a: (f64, f64),
    p: &RoiParams,
    scratch: &mut SideScratch,
) -> SideRoi {
    let SideScratch {
        cand,
        cq,
        cb,
        bx,
        bh,
    } = scratch;
    // Points of this side, beyond the scanner's own lane.
    cand.clear();
    cand.extend(
        (0..la.len())
            .filter(|&i| sign * lc[i] >= p.min_distance_m)
            .map(|i| i as u32),
    );
    let cand = &cand[..];
    if cand.is_empty() {
        return SideRoi::empty(side, "no points on this side".into(), owned_a);
    }
    let (mut a_lo, mut a_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut x_hi = f64::NEG_INFINITY;
    for &i in cand {
        a_lo = a_lo.min(la[i as usize]);
        a_hi = a_hi.max(la[i as usize]);
        x_hi = x_hi.max(sign * lc[i as usize]);
    }
    let nb = (((a_hi - a_lo) / p.bin_m).floor() as usize + 1).max(1);
    // Per candidate (in `cand` order): its position in bins `(a - a_lo) /
    // bin_m` (the model's `bin_of` and `ground_at` compute the same
    // quotient, its `a0` being `a_lo`) and its bin.
    cq.clear();
    cq.extend(cand.iter().map(|&i| (la[i as usize] - a_lo) / p.bin_m));
    cb.clear();
    cb.extend(cq.iter().map(|&q| (q as usize).min(nb - 1) as u32));
    let (cq, cb) = (&cq[..], &cb[..]);
    // Counting sort of the side's points by bin, gathering their across
    // (`sign * c`) and height into bin-ordered columns: the passes per bin
    // below then read contiguous memory.
    let mut start = vec![0usize; nb + 1];
    for &b in cb {
        start[b as usize + 1] += 1;
    }
    for b in 0..nb {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    bx.clear();
    bx.resize(cand.len(), 0.0);
    bh.clear();
    bh.resize(cand.len(), 0.0);
    for (&i, &b) in cand.iter().zip(cb) {
        let k = &mut fill[b as usize];
        bx[*k] = sign * lc[i as usize];
        bh[*k] = lh[i as usize];
        *k += 1;
    }

    // Façade per bin.
    let ncell = (((x_hi - p.min_distance_m) / p.facade_cell_m).floor() as usize + 1).max(1);
    let nh = (((p.facade_band_high_m - p.facade_band_low_m) / p.facade_height_cell_m).round()
        as usize)
        .clamp(1, 64);
    let need = (p.facade_min_coverage * nh as f64).ceil() as u32;
    let mut masks = vec![0u64; ncell];
    let mut hs: Vec<f64> = Vec::new();
    let mut xs: Vec<f64> = Vec::new();
    let mut facade: Vec<Option<f64>> = vec![None; nb];
    let mut rough = vec![0.0; nb];
    for b in 0..nb {
        let (bxs, bhs) = (&bx[start[b]..start[b + 1]], &bh[start[b]..start[b + 1]]);
        if bxs.is_empty() {
            continue;
        }
        hs.clear();
        hs.extend_from_slice(bhs);
        let g0 = percentile(&mut hs, 5.0);
        rough[b] = g0;
        masks.iter_mut().for_each(|m| *m = 0);
        for (&x, &h) in bxs.iter().zip(bhs) {
            let hr = h - g0 - p.facade_band_low_m;
            if hr < 0.0 || hr >= p.facade_band_high_m - p.facade_band_low_m {
                continue;
            }
            let k = ((x - p.min_distance_m) / p.facade_cell_m) as usize;
            let hk = ((hr / p.facade_height_cell_m) as usize).min(nh - 1);
            masks[k.min(ncell - 1)] |= 1u64 << hk;
        }
        if let Some(k) = (0..ncell).rev().find(|&k| masks[k].count_ones() >= need) {
            let lo = p.min_distance_m + (k as f64 - 1.0) * p.facade_cell_m;
            let hi = p.min_distance_m + (k as f64 + 2.0) * p.facade_cell_m;
            xs.clear();
            for (&x, &h) in bxs.iter().zip(bhs) {
                let hr = h - g0;
                if x >= lo && x < hi && hr >= p.facade_band_low_m && hr < p.facade_band_high_m {
                    xs.push(x);
                }
            }
            if !xs.is_empty() {
                facade[b] = Some(percentile(&mut xs, 50.0));
            }
        }
    }
    let found = facade.iter().filter(|f| f.is_some()).count();
    if (found as f64) < p.facade_min_bin_share * nb as f64 || found == 0 {
        return SideRoi::empty(
            side,
            format!(
                "no façade: {found} of {nb} along-street bins show a vertical surface \
                 covering {:.0} % of {:.1}-{:.1} m above the ground (a square, a park or an \
                 open plot)",
                p.facade_min_coverage * 100.0,
                p.facade_band_low_m,
                p.facade_band_high_m
            ),
            owned_a,
        );
    }
    // Median filter, then fill empty bins from the nearest filled one.
    let k = p.facade_median_bins;
    let mut fx: Vec<Option<f64>> = (0..nb)
        .map(|b| {
            facade[b]?;
            xs.clear();
            xs.extend((b.saturating_sub(k)..(b + k + 1).min(nb)).filter_map(|j| facade[j]));
            Some(percentile(&mut xs, 50.0))
        })
        .collect();
    fill_nearest(&mut fx);
    let facade_x: Vec<f64> = fx.into_iter().map(|v| v.unwrap_or(0.0)).collect();

    // Ground per bin.
    let mut gh: Vec<Option<f64>> = vec![None; nb];
    for b in 0..nb {
        hs.clear();
        for (&x, &h) in bx[start[b]..start[b + 1]]
            .iter()
            .zip(&bh[start[b]..start[b + 1]])
        {
            let d = facade_x[b] - x;
            if (p.ground_clearance_m..=p.ground_band_m).contains(&d)
                && h <= rough[b] + p.facade_band_low_m
            {
                hs.push(h);
            }
        }
        if hs.len() < 5 {
            continue;
        }
        let mut g = percentile(&mut hs, p.ground_seed_percentile);
        for _ in 0..2 {
            xs.clear();
            xs.extend(
                hs.iter()
                    .copied()
                    .filter(|h| (h - g).abs() <= p.ground_tolerance_m),
            );
            if xs.is_empty() {
                break;
            }
            g = percentile(&mut xs, 50.0);
        }
        gh[b] = Some(g);
    }
    robust_ground_line(&mut gh, p.ground_tolerance_m);
    if gh.iter().all(|g| g.is_none()) {
        for b in 0..nb {
            gh[b] = Some(rough[b]);
        }
    }
    fill_linear(&mut gh);
    let model = SideModel {
        a0: a_lo,
        bin_m: p.bin_m,
        facade_x,
        ground_h: gh.into_iter().map(|g| g.unwrap_or(0.0)).collect(),
        lane_m: p.min_distance_m,
    };

    // ROI membership.
    let mut roi = SideRoi::empty(side, String::new(), owned_a);
    roi.report.note = None;
    let mut foot = 0usize;
    let mut gz: Vec<f64> = Vec::new();
    for (k, &i) in cand.iter().enumerate() {
        let iu = i as usize;
        let (a, x, h) = (la[iu], sign * lc[iu], lh[iu]);
        // `model.facade_at(a)` and `model.ground_at(a)`, from the bin and
        // quotient computed above.
        let d = model.facade_x[cb[k] as usize] - x;
        if d < -p.behind_m || d > p.front_m {
            continue;
        }
        let hg = h - model.ground_at_q(cq[k]);
        if hg < -p.below_ground_m || hg > p.above_ground_m {
            continue;
        }
        let is_ground = hg.abs() <= p.ground_tolerance_m && d >= -p.ground_tolerance_m;
        if is_ground {
            gz.push(stretch.points.z[iu]);
        }
        if iu < stretch.owned && d.abs() <= 0.1 && (0.0..=0.5).contains(&hg) {
            foot += 1;
        }
        roi.idx.push(i);
        roi.a.push(a);
        roi.x.push(x);
        roi.d.push(d);
        roi.h.push(h);
        roi.hg.push(hg);
        roi.ground.push(is_ground);
    }
    // Façade angle: least-squares line through the bins' façade positions.
    let (mut sa, mut sx, mut saa, mut sax, mut cnt) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut offs: Vec<f64> = Vec::new();
    for (b, f) in facade.iter().enumerate() {
        if let Some(x) = f {
            let a = a_lo + (b as f64 + 0.5) * p.bin_m;
            sa += a;
            sx += x;
            saa += a * a;
            sax += a * x;
            cnt += 1.0;
            offs.push(*x);
        }
    }
    let den = cnt * saa - sa * sa;
    let slope = if den.abs() > 1e-9 {
        (cnt * sax - sa * sx) / den
    } else {
        0.0
    };
    let fr = LocalFrame::of(stretch);
    let dir = [
        fr.along[0] + slope * sign * fr.left[0],
        fr.along[1] + slope * sign * fr.left[1],
    ];
    let r = &mut roi.report;
    r.has_roi = true;
    r.facade_offset_m = Some(percentile(&mut offs, 50.0));
    r.facade_angle_rad = Some(dir[1].atan2(dir[0]));
    r.ground_z = (!gz.is_empty()).then(|| percentile(&mut gz, p.ground_percentile));
    r.roi_points = roi.idx.len();
    let owned_len = (owned_a.1 - owned_a.0).max(1e-6);
    r.foot_density_per_m2 = Some(foot as f64 / (owned_len * 0.5));
    roi.model = Some(model);
    roi
}

fn fill_nearest(v: &mut [Option<f64>]) {
    let known: Vec<usize> = (0..v.len()).filter(|&i| v[i].is_some()).collect();
    if known.is_empty() {
        return;
    }
    for i in 0..v.len() {
        if v[i].is_some() {
            continue;
        }
        let next = known.partition_point(|&k| k < i);
        let l = next.checked_sub(1).map(|j| known[j]);
        let r = known.get(next).copied();
        let k = match (l, r) {
            (Some(l), Some(r)) => {
                if i - l <= r - i {
                    l
                } else {
                    r
                }
            }
            (Some(l), None) => l,
            (None, Some(r)) => r,
            (None, None) => continue,
        };
        v[i] = v[k];
    }
}

fn fill_linear(v: &mut [Option<f64>]) {
    let known: Vec<usize> = (0..v.len()).filter(|&i| v[i].is_some()).collect();
    if known.is_empty() {
        return;
    }
    for i in 0..v.len() {
        if v[i].is_some() {
            continue;
        }
        let next = known.partition_point(|&k| k < i);
        let val = match (next.checked_sub(1).map(|j| known[j]), known.get(next)) {
            (Some(l), Some(&r)) => {
                let f = (i - l) as f64 / (r - l) as f64;
                v[l].unwrap_or(0.0) * (1.0 - f) + v[r].unwrap_or(0.0) * f
            }
            (Some(l), None) => v[l].unwrap_or(0.0),
            (None, Some(&r)) => v[r].unwrap_or(0.0),
            (None, None) => 0.0,
        };
        v[i] = Some(val);
    }
}

/// Bins whose ground is off the robust line through all bins by more than
/// `tol` (a stair tread seen where a parked car hides the sidewalk) take the
/// line's value: along 5-7 m a street's grade is a line.
fn robust_ground_line(g: &mut [Option<f64>], tol: f64) {
    let pts: Vec<(f64, f64)> = g
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i as f64, v)))
        .collect();
    if pts.len() < 3 {
        return;
    }
    let mut keep = vec![true; pts.len()];
    let mut line = (0.0, 0.0);
    for _ in 0..4 {
        let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, &(x, y)) in pts.iter().enumerate() {
            if keep[k] {
                n += 1.0;
                sx += x;
                sy += y;
                sxx += x * x;
                sxy += x * y;
            }
        }
        if n < 2.0 {
            break;
        }
        let den = n * sxx - sx * sx;
        let slope = if den.abs() > 1e-12 {
            (n * sxy - sx * sy) / den
        } else {
            0.0
        };
        line = ((sy - slope * sx) / n, slope);
        let mut res: Vec<f64> = pts.iter().map(|&(x, y)| y - line.0 - line.1 * x).collect();
        // One-sided: what lies wrongly in a ground band is above the ground
        // (treads, people), never below it.
        for (k, r) in res.iter_mut().enumerate() {
            keep[k] = *r <= tol;
        }
    }
    for (i, v) in g.iter_mut().enumerate() {
        if let Some(y) = v {
            let fit = line.0 + line.1 * i as f64;
            if (*y - fit).abs() > tol {
                *v = Some(fit);
            }
        }
    }
}
