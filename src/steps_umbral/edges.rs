//! Cross-sections: walkable levels fitted in windows, and the edges between
//! them (steps 2 and 3 of the method, see the parent module).

use super::UmbralParams;
use crate::roi::percentile;

/// One edge found in one cross-section.
#[derive(Debug, Clone, Copy)]
pub(super) struct Edge {
    pub(super) bin: usize,
    pub(super) d: f64,
    pub(super) lower: f64,
    pub(super) upper: f64,
    /// Residual RMS of the lower and upper level's inliers.
    pub(super) s_lower: f64,
    pub(super) s_upper: f64,
    /// Inliers of the lower and upper level's fits.
    pub(super) n_lower: u32,
    pub(super) n_upper: u32,
    /// Slope across the façade of the upper level's fit (d grows away
    /// from the building: a ramp rising towards the door is negative).
    pub(super) slope_upper: f64,
    /// Slope across the façade of the lower level's fit.
    pub(super) slope_lower: f64,
    /// Mean `d` of the lower level's inliers: where its mean height
    /// `lower` is measured, in front of the edge.
    pub(super) d_lower: f64,
    /// Whether either level was fitted on the section of the bin and its
    /// two neighbours (so its fit shares points with the adjacent bins').
    pub(super) wide: bool,
}

impl Edge {
    pub(super) fn delta(&self) -> f64 {
        self.upper - self.lower
    }

    /// How much the lower level, carried along its own slope from where it
    /// is measured to the edge, rises on the way (m; 0 when it falls or is
    /// level): at a ramp's top the lower window lies on the ramp, and its
    /// mean height stands below the ramp's top by this much.
    pub(super) fn lower_rise(&self) -> f64 {
        (-self.slope_lower * (self.d_lower - self.d).max(0.0)).max(0.0)
    }

    /// Standard error of this bin's offset: each level's residual RMS
    /// (floored by `floor`) over the square root of its inlier count,
    /// combined in quadrature.
    pub(super) fn delta_se(&self, floor: f64) -> f64 {
        let v = |s: f64, n: u32| s.max(floor).powi(2) / f64::from(n.max(1));
        (v(self.s_lower, self.n_lower) + v(self.s_upper, self.n_upper)).sqrt()
    }
}

/// A fitted walkable level: mean height, residual RMS, inlier count.
#[derive(Debug, Clone, Copy)]
pub(super) struct Level {
    pub(super) z: f64,
    pub(super) rms: f64,
    pub(super) n: u32,
    /// Least-squares slope of the inliers' height across the façade (per
    /// metre of d; 0 when undefined).
    pub(super) slope: f64,
    /// Mean `d` of the inliers (where the mean height `z` stands).
    pub(super) d: f64,
    /// Fitted on the wide (3-bin) section.
    pub(super) wide: bool,
}

/// Level of the surface in `pts` (sorted by d) within `[d0, d1)`:
/// `Some(level)` when it is a walkable surface.
pub(super) fn surface(
    pts: &[(f64, f64, u32)],
    d0: f64,
    d1: f64,
    up: &UmbralParams,
    hs: &mut Vec<f64>,
) -> Option<Level> {
    surface_seeded(pts, d0, d1, up, hs, None)
}

/// [`surface`], its level seeded by the densest height slice of the
/// window or, with `lowest = Some(tol)`, by the lowest slice `2 x tol`
/// thick that holds `min_window_points`, its inliers within `tol` of it.
fn surface_seeded(
    pts: &[(f64, f64, u32)],
    d0: f64,
    d1: f64,
    up: &UmbralParams,
    hs: &mut Vec<f64>,
    lowest: Option<f64>,
) -> Option<Level> {
    let tol = lowest.unwrap_or(up.level_tolerance_m);
    let i0 = pts.partition_point(|p| p.0 < d0);
    let i1 = pts.partition_point(|p| p.0 < d1);
    let w = &pts[i0..i1];
    if w.len() < up.min_window_points {
        return None;
    }
    hs.clear();
    hs.extend(w.iter().map(|p| p.1));
    // Seed: the densest height slice of the window (a tread or the
    // sidewalk), not the median: a door or a riser behind a shallow sill
    // puts many points in the window, but spread over their height.
    hs.sort_unstable_by(f64::total_cmp);
    let span = 2.0 * tol;
    let (mut best, mut bi, mut j) = (0usize, 0usize, 0usize);
    for i in 0..hs.len() {
        while hs[j] < hs[i] - span {
            j += 1;
        }
        if i + 1 - j > best {
            best = i + 1 - j;
            bi = i;
            if lowest.is_some() && best >= up.min_window_points {
                break;
            }
        }
    }
    let med = hs[bi + 1 - best + (best - 1) / 2];
    let (mut n, mut sum, mut dmin, mut dmax) = (0usize, 0.0, f64::INFINITY, f64::NEG_INFINITY);
    let (mut sd, mut sdd, mut sdh, mut shh) = (0.0, 0.0, 0.0, 0.0);
    for p in w {
        if (p.1 - med).abs() <= tol {
            n += 1;
            sum += p.1;
            shh += p.1 * p.1;
            dmin = dmin.min(p.0);
            dmax = dmax.max(p.0);
            sd += p.0;
            sdd += p.0 * p.0;
            sdh += p.0 * p.1;
        }
    }
    if n < up.min_window_points
        || (n as f64) < up.min_inlier_share * w.len() as f64
        || dmax - dmin < up.min_surface_extent_m
    {
        return None;
    }
    // A walkable surface is nearly level across the façade; the foot of a
    // wall mixed with the ground in front of it is not.
    let nf = n as f64;
    let den = nf * sdd - sd * sd;
    let slope = if den > 0.0 {
        (nf * sdh - sd * sum) / den
    } else {
        0.0
    };
    if slope.abs() > up.max_surface_slope {
        return None;
    }
    let mean = sum / nf;
    Some(Level {
        z: mean,
        rms: (shh / nf - mean * mean).max(0.0).sqrt(),
        n: u32::try_from(n).unwrap_or(u32::MAX),
        slope,
        d: sd / nf,
        wide: false,
    })
}

/// `surface` in the bin's own section `pts`, or, when the window holds
/// fewer than `min_window_points` there (a sparse scan: at a quarter of
/// the ordinary density a 0.1 m window of a tread holds ~2 points per
/// 0.2 m bin), in `wide`, the section of the bin and its two neighbours
/// (the level of a tread or a sidewalk changes little over 3 bins).
fn surface_or_wide(
    pts: &[(f64, f64, u32)],
    wide: &mut Wide<'_>,
    d0: f64,
    d1: f64,
    up: &UmbralParams,
    hs: &mut Vec<f64>,
) -> Option<Level> {
    let (src, is_wide) = window_section(pts, wide, d0, d1, up);
    surface(src, d0, d1, up, hs).map(|l| Level { wide: is_wide, ..l })
}

/// The section a window `[d0, d1)` is fitted on: the bin's own `pts`, or
/// `wide` when the window holds fewer than `min_window_points` there
/// (`true`).
fn window_section<'s>(
    pts: &'s [(f64, f64, u32)],
    wide: &'s mut Wide<'_>,
    d0: f64,
    d1: f64,
    up: &UmbralParams,
) -> (&'s [(f64, f64, u32)], bool) {
    let n = pts.partition_point(|p| p.0 < d1) - pts.partition_point(|p| p.0 < d0);
    if n >= up.min_window_points {
        (pts, false)
    } else {
        (wide.get(), true)
    }
}

/// `surface_or_wide` on the points of the window at most `cap` high (the
/// window's points above it belong to a face rising from the surface: a
/// door on a tread), seeded by their lowest slice that holds enough points
/// (the tread the face stands on, not a slice of the face; a wall's foot
/// in the window gives the ground there, no step), its inliers within
/// `face_level_tolerance_m` (the face's own foot, within the usual
/// tolerance, lifted the level by 1 cm at a wall). `None` when no point of
/// the window lies above the cap: then the window failed on its own
/// points, which this would only repeat.
fn capped_surface(
    pts: &[(f64, f64, u32)],
    wide: &mut Wide<'_>,
    (d0, d1): (f64, f64),
    cap: f64,
    up: &UmbralParams,
    (hs, kept): (&mut Vec<f64>, &mut Vec<(f64, f64, u32)>),
) -> Option<Level> {
    let (src, is_wide) = window_section(pts, wide, d0, d1, up);
    let w = &src[src.partition_point(|p| p.0 < d0)..src.partition_point(|p| p.0 < d1)];
    if !w.iter().any(|p| p.1 > cap) {
        return None;
    }
    kept.clear();
    kept.extend(w.iter().copied().filter(|p| p.1 <= cap));
    surface_seeded(kept, d0, d1, up, hs, Some(up.face_level_tolerance_m))
        .map(|l| Level { wide: is_wide, ..l })
}

/// The section of a bin and its two neighbours sorted by d, built the
/// first time a window too sparse in its own bin asks for it: at ordinary
/// density most bins never need it, and sorting it for every bin was half
/// of the detector's time.
pub(super) struct Wide<'a> {
    /// The three bins' points (each bin sorted by d).
    src: &'a [(f64, f64, u32)],
    /// Reused from bin to bin.
    buf: &'a mut Vec<(f64, f64, u32)>,
    ready: bool,
}

impl<'a> Wide<'a> {
    pub(super) fn new(src: &'a [(f64, f64, u32)], buf: &'a mut Vec<(f64, f64, u32)>) -> Self {
        Wide {
            src,
            buf,
            ready: false,
        }
    }

    fn get(&mut self) -> &[(f64, f64, u32)] {
        if !self.ready {
            self.buf.clear();
            self.buf.extend_from_slice(self.src);
            self.buf.sort_unstable_by(|p, q| p.0.total_cmp(&q.0));
            self.ready = true;
        }
        self.buf
    }
}

/// Centre (median) and count of the densest slice `2 x half` thick of
/// `v` (sorted in place); `None` when `v` is empty.
pub(super) fn densest_centre(v: &mut [f64], half: f64) -> Option<(f64, usize)> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable_by(f64::total_cmp);
    let (mut best, mut bi, mut j) = (0usize, 0usize, 0usize);
    for i in 0..v.len() {
        while v[j] < v[i] - 2.0 * half {
            j += 1;
        }
        if i + 1 - j > best {
            best = i + 1 - j;
            bi = i;
        }
    }
    Some((v[bi + 1 - best + (best - 1) / 2], best))
}

/// Edges of one cross-section (points sorted by d; `band`: the least and
/// the greatest `d` of the side's ROI).
#[allow(clippy::too_many_arguments)]
pub(super) fn section_edges(
    bin: usize,
    pts: &[(f64, f64, u32)],
    band: (f64, f64),
    wide: &mut Wide<'_>,
    up: &UmbralParams,
    (hs, kept): (&mut Vec<f64>, &mut Vec<(f64, f64, u32)>),
    out: &mut Vec<Edge>,
) {
    if pts.len() < 2 * up.min_window_points {
        return;
    }
    let reach = up.gap_m + up.window_m;
    // Candidate edges run to where a window holds `min_surface_extent_m`
    // of the section, not only where it lies whole inside, when the scan
    // ends there: a surface whose far part is hidden (a stair's first
    // tread behind a parked car, seen only over the few centimetres before
    // the next riser) is still a surface, and the riser on it the stair's
    // lowest in sight. Not at the ROI band's limits (`band`, the side's
    // extreme `d`): there the surface runs on unseen by choice, and a
    // window cut short there also loses the ramp test below (its windows
    // moved apart lie beyond the band), so a driveway's slope at the
    // band's front read as a 15 mm step.
    let part = up.gap_m + up.min_surface_extent_m;
    let (dlo, dhi) = (
        (pts[0].0 + part).max(band.0 + reach),
        (pts[pts.len() - 1].0 - part).min(band.1 - reach),
    );
    if dhi <= dlo {
        return;
    }
    // The candidates keep one grid across the façade, `scan_step_m` apart
    // from `gap_m + window_m` inside the first point, however far the
    // range reaches beyond it (a shifted grid moves every edge by a
    // fraction of a step).
    let base = pts[0].0 + reach;
    let k0 = ((dlo - base) / up.scan_step_m).ceil() as i64;
    let k1 = ((dhi - base) / up.scan_step_m).floor() as i64;
    let mut cand: Vec<Edge> = Vec::new();
    for s in k0..=k1 {
        let d = base + s as f64 * up.scan_step_m;
        let Some(l) = surface_or_wide(pts, wide, d + up.gap_m, d + reach, up, hs) else {
            continue;
        };
        let Some(u) = surface_or_wide(pts, wide, d - reach, d - up.gap_m, up, hs).or_else(|| {
            let cap = l.z + up.face_cap_m;
            capped_surface(pts, wide, (d - reach, d - up.gap_m), cap, up, (hs, kept))
        }) else {
            continue;
        };
        if u.z - l.z >= up.detect_min_m {
            cand.push(Edge {
                bin,
                d,
                lower: l.z,
                upper: u.z,
                s_lower: l.rms,
                s_upper: u.rms,
                n_lower: l.n,
                n_upper: u.n,
                slope_upper: u.slope,
                slope_lower: l.slope,
                d_lower: l.d,
                wide: l.wide || u.wide,
            });
        }
    }
    // Non-maximum suppression across the façade.
    cand.sort_by(|a, b| b.delta().total_cmp(&a.delta()));
    let first = out.len();
    for e in cand {
        if out[first..].iter().any(|k| (k.d - e.d).abs() < reach) {
            continue;
        }
        // Plinth test: a vertical face rising again right behind the edge.
        let i0 = pts.partition_point(|p| p.0 < e.d - up.min_tread_m);
        let i1 = pts.partition_point(|p| p.0 < e.d + up.gap_m);
        let above = pts[i0..i1]
            .iter()
            .filter(|p| p.1 > e.upper + up.level_tolerance_m)
            .count();
        let on = pts[i0..i1]
            .iter()
            .filter(|p| (p.1 - e.upper).abs() <= up.level_tolerance_m)
            .count();
        if above >= up.min_window_points && above > on {
            continue;
        }
        // Ramp test: moving the windows apart must not raise the offset.
        let far = up.gap_m + up.window_m;
        if let (Some(Level { z: u2, .. }), Some(Level { z: l2, .. })) = (
            surface_or_wide(pts, wide, e.d - far - up.window_m, e.d - far, up, hs),
            surface_or_wide(pts, wide, e.d + far, e.d + far + up.window_m, up, hs),
        ) {
            let grow = (u2 - l2) - e.delta();
            if grow > up.detect_min_m.max(0.5 * e.delta()) {
                continue;
            }
        }
        // Refine the edge on the riser's own points (strictly between the
        // two levels), when the riser is tall enough to have them.
        let m = up.riser_level_margin_m;
        let i0 = pts.partition_point(|p| p.0 < e.d - reach);
        let i1 = pts.partition_point(|p| p.0 < e.d + reach);
        hs.clear();
        hs.extend(
            pts[i0..i1]
                .iter()
                .filter(|p| p.1 > e.lower + m && p.1 < e.upper - m)
                .map(|p| p.0),
        );
        let mut e = e;
        if hs.len() >= up.min_window_points {
            e.d = percentile(hs, 50.0);
        }
        out.push(e);
    }
}
