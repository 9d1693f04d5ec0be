//! Riser points of an edge chain: noise scales, the nearest-surface test,
//! and the riser followed beyond the chain's ends (step 5 of the method).

use super::edges::Edge;
use super::UmbralParams;
use crate::roi::{percentile, SideRoi};

/// Noise scales of a chain's three surfaces (see `umbral.riser_max_sigma`).
pub(super) struct Scales {
    pub(super) lower: f64,
    pub(super) upper: f64,
    pub(super) riser: f64,
    /// Median across-façade offset of the riser's points from the edges.
    pub(super) offset: f64,
    /// Whether `riser` was measured on the riser's own points (false: the
    /// riser is too low to have points clear of both levels' noise, and
    /// `riser` is the band's own scale, not a noise measure).
    pub(super) riser_measured: bool,
}

/// Measures a chain's noise scales: each level's from its fits' residual
/// RMS (median over the chain), the riser plane's from the across-façade
/// scatter (1.4826 x MAD) of the candidates at mid-height, more than two
/// level scales from both levels. A riser too low to have such points keeps
/// the band's own scale.
pub(super) fn chain_scales(
    c: &Chain,
    cands: &[(usize, f64, f64, f64, f64, f64)],
    up: &UmbralParams,
) -> Scales {
    let mut tmp: Vec<f64> = c.edges.iter().map(|e| e.s_lower).collect();
    let lower = percentile(&mut tmp, 50.0).max(up.min_noise_m);
    tmp.clear();
    tmp.extend(c.edges.iter().map(|e| e.s_upper));
    let upper = percentile(&mut tmp, 50.0).max(up.min_noise_m);
    tmp.clear();
    tmp.extend(
        cands
            .iter()
            .filter(|q| q.2 > q.4 + 2.0 * lower && q.2 < q.5 - 2.0 * upper)
            .map(|q| q.1 - q.3),
    );
    let riser_measured = tmp.len() >= up.min_window_points;
    let (riser, offset) = if riser_measured {
        let med = percentile(&mut tmp, 50.0);
        for v in tmp.iter_mut() {
            *v = (*v - med).abs();
        }
        (
            (1.4826 * percentile(&mut tmp, 50.0)).max(up.min_noise_m),
            med,
        )
    } else {
        (up.riser_halfwidth_m / up.riser_max_sigma, 0.0)
    };
    Scales {
        lower,
        upper,
        riser,
        offset,
        riser_measured,
    }
}

/// Whether the point `(pd, ph)` near an edge at `d0` between the levels
/// `lo` and `hi` lies within `riser_max_sigma` of the riser plane and came
/// from the riser, not from the upper level (behind the edge) or the lower
/// level (in front of it).
///
/// With `beam`, the slope of the scanner's beam through the point in the
/// cross-section (its rise per metre of `d` towards the street, > 0):
/// range noise moves a point along its beam only, so the point's surface
/// is where the beam's line through it meets the step's profile (the tread
/// for `d` behind the riser plane, the riser, the sidewalk in front). The
/// profile falls towards the street and the line rises, so they meet once:
/// at the riser plane the line lies between the levels exactly when the
/// beam met the riser (above the upper level: the tread; below the lower:
/// the sidewalk), however far the noise moved the point. Without it: the
/// point is nearer, in noise scales, to the riser (the vertical segment at
/// the plane from `lo` to `hi`) than to either level.
#[allow(clippy::too_many_arguments)]
pub(super) fn is_riser(
    pd: f64,
    ph: f64,
    d0: f64,
    lo: f64,
    hi: f64,
    sc: &Scales,
    up: &UmbralParams,
    beam: Option<f64>,
) -> bool {
    let dx = (pd - d0 - sc.offset) / sc.riser;
    if dx.abs() > up.riser_max_sigma {
        return false;
    }
    if let Some(t) = beam {
        let at_plane = ph + (d0 + sc.offset - pd) * t;
        return at_plane >= lo && at_plane <= hi;
    }
    let over = if ph > hi {
        (ph - hi) / sc.upper
    } else if ph < lo {
        (lo - ph) / sc.lower
    } else {
        0.0
    };
    let r_riser = dx.hypot(over);
    let r_upper = ((ph - hi) / sc.upper).hypot(dx.max(0.0));
    let r_lower = ((ph - lo) / sc.lower).hypot((-dx).max(0.0));
    r_riser < r_upper && r_riser < r_lower
}

/// A chain of edges along the façade: one riser.
pub(super) struct Chain {
    pub(super) edges: Vec<Edge>,
}

impl Chain {
    /// Upper level expected at `bin`, extrapolated from the trend of the
    /// chain's last edges (a variable step's top is a line along the façade:
    /// across a gap of a few bins it changes by more than `link_level_m`).
    pub(super) fn upper_at(&self, bin: usize) -> f64 {
        let n = self.edges.len();
        let l = self.edges[n - 1];
        let f = self.edges[n.saturating_sub(4)];
        if f.bin >= l.bin {
            return l.upper;
        }
        let slope = (l.upper - f.upper) / (l.bin - f.bin) as f64;
        l.upper + slope * (bin as f64 - l.bin as f64)
    }
}

/// Where the open ground is seen behind the riser line beyond each end of
/// a chain (the start, then the end along the façade), if it is: behind a
/// protruding step's riser stands its body, so no point of the sidewalk
/// can be seen in the upper window there (more than `riser_max_sigma` riser
/// scales and at most `gap_m + window_m` behind the riser plane: the end
/// edge's, or the chain's median edge position `d_riser` where that lies
/// nearer the façade); beside the step's end the sidewalk runs on behind
/// it. The points there within `riser_max_sigma` of either level's noise
/// scale are the lower level's (nearer to it, in their own scales) or the
/// upper's, and the end is where they change from upper to lower: the
/// split of the points, ordered from the chain's interior outwards, that
/// leaves the most upper-level points before it and lower-level points
/// after it; the open ground begins at the second lower-level point after
/// the split (one stray point does not end a step; with no upper-level
/// point among them, the second lower-level point from the interior). On
/// a chain of fewer than `open_split_min_bins` edges there is no split:
/// the end is that second lower-level point. A split, not the first few
/// lower-level points: on a low step (15-20 mm, a few noise scales high) a
/// few per cent of the tread's points lie nearer the sidewalk's level by
/// their noise alone, and at a dense scan (tens of thousands of points per
/// m²) their count, not the riser, ended the step 15 cm inside its ends (a
/// 1 m step measured 0.65-0.69 m, label 7). The search runs in the chain's
/// end bins and the bins beyond them (where [`extend_ends`] follows the
/// riser) outside `inner` (the end of the chain's first bin and the start
/// of its last: between them the chain's edges measured the step). A flush
/// step has the building behind it, an occluded end no points: then
/// `None`.
#[allow(clippy::too_many_arguments)]
pub(super) fn open_ground(
    c: &Chain,
    d_riser: f64,
    sc: &Scales,
    sec: &[(f64, f64, u32)],
    start: &[usize],
    roi: &SideRoi,
    inner: (f64, f64),
    up: &UmbralParams,
) -> [Option<f64>; 2] {
    let nb = start.len() - 1;
    let first = c.edges[0];
    let last = c.edges[c.edges.len() - 1];
    let mut out = [None; 2];
    let k = up.riser_max_sigma;
    for (end, e) in [first, last].into_iter().enumerate() {
        let (b0, b1) = if end == 0 {
            (e.bin.saturating_sub(1), e.bin)
        } else {
            (e.bin, (e.bin + 1).min(nb - 1))
        };
        // The riser plane: the end edge's, or the chain's median where that
        // lies nearer the façade (an end bin only partly covered by the
        // step can place its edge centimetres in front of the riser, and
        // the sidewalk in front of the riser would then lie "behind" it).
        let plane = e.d.min(d_riser) + sc.offset;
        // (distance outwards from the chain's interior, a, lower level?)
        let mut ts: Vec<(f64, f64, bool)> = sec[start[b0]..start[b1 + 1]]
            .iter()
            .filter_map(|p| {
                let behind = plane - p.0;
                if behind <= k * sc.riser || behind > up.gap_m + up.window_m {
                    return None;
                }
                let zl = (p.1 - e.lower).abs() / sc.lower;
                let zu = (e.upper - p.1).abs() / sc.upper;
                let lower = zl <= k && zl < zu;
                if !lower && zu > k {
                    return None;
                }
                let a = roi.a[p.2 as usize];
                let inside = if end == 0 { a < inner.0 } else { a > inner.1 };
                inside.then_some((if end == 0 { -a } else { a }, a, lower))
            })
            .collect();
        ts.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        // The split: the prefix with the largest surplus of upper-level
        // points (the first such, nearest the interior); none on a chain
        // too short to have an interior (`open_split_min_bins`).
        let (mut run, mut best, mut split) = (0i64, 0i64, 0usize);
        if c.edges.len() >= up.open_split_min_bins {
            for (i, t) in ts.iter().enumerate() {
                run += if t.2 { -1 } else { 1 };
                if run > best {
                    best = run;
                    split = i + 1;
                }
            }
        }
        if let Some(t) = ts[split..].iter().filter(|t| t.2).nth(1) {
            out[end] = Some(t.1);
        }
    }
    out
}

/// How the riser following of [`extend_ends`] went.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Followed {
    /// The widest gap along the façade the following bridges (0 when the
    /// chain has fewer than two points).
    pub(super) max_gap: f64,
    /// Per end (the start, then the end of the chain along the façade):
    /// where the first point of a wall rising above the upper level stood
    /// on the riser line, when such a point stopped the following (the
    /// riser then ends there: a flush step's riser runs on into the
    /// coplanar wall beside the door, whose jamb marks its end).
    pub(super) wall_at: [Option<f64>; 2],
}

/// The bins (first, last) beyond a chain's end at `bin` (`before`: the
/// start of the chain, else its end) that the riser is followed into:
/// `umbral.end_follow_bins` of them, fewer at the side's ends (none past
/// the first or last of its `nb` bins).
pub(super) fn bins_beyond(
    bin: usize,
    before: bool,
    nb: usize,
    up: &UmbralParams,
) -> Option<(usize, usize)> {
    let n = up.end_follow_bins;
    if n == 0 {
        return None;
    }
    if before {
        (bin > 0).then(|| (bin.saturating_sub(n), bin - 1))
    } else {
        (bin + 1 < nb).then(|| (bin + 1, (bin + n).min(nb - 1)))
    }
}

/// Follows a chain's riser point by point into the bins beyond each of its
/// ends (see `umbral.end_gap_factor`, `umbral.end_follow_bins`), adding the
/// riser points found there.
pub(super) fn extend_ends(
    c: &Chain,
    points: &mut Vec<usize>,
    sec: &[(f64, f64, u32)],
    start: &[usize],
    roi: &SideRoi,
    up: &UmbralParams,
) -> Followed {
    let nb = start.len() - 1;
    let mut a: Vec<f64> = points.iter().map(|&k| roi.a[k]).collect();
    let mut out = Followed::default();
    if a.len() < 2 {
        return out;
    }
    a.sort_unstable_by(f64::total_cmp);
    let (amin, amax) = (a[0], a[a.len() - 1]);
    let first = c.edges[0];
    let last = c.edges[c.edges.len() - 1];
    // The riser's mean point spacing: its points spread over its area
    // (width x height), or along its width alone when it is lower than that.
    let mut hs: Vec<f64> = c.edges.iter().map(|e| e.delta()).collect();
    let height = percentile(&mut hs, 50.0).max(0.0);
    let (w, np) = ((amax - amin).max(0.0), a.len() as f64);
    let spacing = (w * height / np).sqrt().max(w / np);
    let max_gap = up.end_gap_factor * spacing;
    out.max_gap = max_gap;
    for (end, (e, dir, from)) in [(first, -1.0f64, amin), (last, 1.0, amax)]
        .into_iter()
        .enumerate()
    {
        let Some((b0, b1)) = bins_beyond(e.bin, dir < 0.0, nb, up) else {
            continue;
        };
        let rise = e.lower + up.end_min_rise_share * e.delta();
        // Points on the riser line beyond the end, outwards.
        let mut line: Vec<(f64, bool, usize)> = sec[start[b0]..start[b1 + 1]]
            .iter()
            .filter(|p| (p.0 - e.d).abs() <= up.riser_halfwidth_m)
            .filter_map(|p| {
                let k = p.2 as usize;
                let t = dir * (roi.a[k] - from);
                if t <= 0.0 {
                    return None;
                }
                if p.1 > e.upper + up.level_tolerance_m {
                    Some((t, false, k))
                } else if p.1 > rise && p.1 <= e.upper + up.riser_level_margin_m {
                    Some((t, true, k))
                } else {
                    None
                }
            })
            .collect();
        line.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        let mut reach = 0.0;
        let mut walls = 0usize;
        for (t, riser, k) in line {
            if t - reach > max_gap {
                break;
            }
            reach = t;
            if !riser {
                // One point above the tread may be a stray (the range noise
                // of a door reveal seen obliquely reaches into the opening);
                // the wall is `end_wall_points` of them.
                walls += 1;
                if walls == 1 || walls >= up.end_wall_points {
                    out.wall_at[end] = Some(from + dir * t);
                }
                if walls >= up.end_wall_points {
                    break;
                }
                continue;
            }
            points.push(k);
        }
    }
    out
}

/// How far, on average, a riser's true end lies beyond its last sampled
/// point, from the gaps between its points along the façade (`a`, sorted):
/// an end falls at a random place of the sampling pattern, so into a gap
/// with probability proportional to the gap's length, and lies on average
/// half that gap beyond the last point before it: `Σg² / (2 Σg)` (the
/// length-biased mean gap, halved). Points of one scan line lie
/// millimetres apart and scan lines centimetres, so the large gaps
/// between lines dominate, as they should. Gaps wider than `max_gap` (the
/// widest the riser following bridges; an occluded stretch of the riser)
/// are not sampling gaps and are left out.
pub(super) fn end_shortfall(a: &[f64], max_gap: f64) -> f64 {
    let (mut s1, mut s2) = (0.0, 0.0);
    for w in a.windows(2) {
        let g = w[1] - w[0];
        if g > 0.0 && g <= max_gap {
            s1 += g;
            s2 += g * g;
        }
    }
    if s1 > 0.0 {
        s2 / (2.0 * s1)
    } else {
        0.0
    }
}

/// The running median of `xs` over each value and up to two neighbours on
/// each side (the window cut short at the ends): a chain's edge positions
/// across the street, one per bin, as a line along the façade.
pub(super) fn running_median(xs: &[f64]) -> Vec<f64> {
    let mut w = Vec::with_capacity(5);
    (0..xs.len())
        .map(|i| {
            w.clear();
            w.extend_from_slice(&xs[i.saturating_sub(2)..(i + 3).min(xs.len())]);
            percentile(&mut w, 50.0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{end_shortfall, running_median};

    #[test]
    fn running_median_puts_a_stray_end_edge_on_the_riser_line() {
        // A riser line at 6.685 m, its first edge 4 cm in front of it (a
        // partly covered end bin) and one inner edge 3 cm behind: both come
        // back onto the line, which a real drift (a step not parallel to the
        // façade model, 1 cm per bin) follows.
        let xs = [6.645, 6.685, 6.684, 6.715, 6.686, 6.685];
        for (i, m) in running_median(&xs).into_iter().enumerate() {
            assert!((m - 6.685).abs() <= 0.0015, "{i}: {m}");
        }
        let drift: Vec<f64> = (0..8).map(|k| 6.6 + 0.01 * k as f64).collect();
        let m = running_median(&drift);
        for (k, v) in m.iter().enumerate().skip(2).take(4) {
            assert!((v - drift[k]).abs() < 1e-12, "{k}: {v}");
        }
        assert!(m
            .iter()
            .zip(&drift)
            .all(|(a, b)| (a - b).abs() <= 0.0100001));
        assert!(running_median(&[]).is_empty());
    }

    #[test]
    fn shortfall_is_half_the_length_biased_gap() {
        // Evenly spaced points 4 cm apart: an end at a random place lies on
        // average 2 cm beyond the last point before it.
        let even: Vec<f64> = (0..21).map(|k| k as f64 * 0.04).collect();
        assert!((end_shortfall(&even, 0.1) - 0.02).abs() < 1e-12);
        // Scan lines 4 cm apart, 5 points 2 mm apart in each: the ends fall
        // mostly into the 3.2 cm gaps between lines, 1.6 cm from the last
        // point on average; rarely into the tiny gaps within a line.
        let lines: Vec<f64> = (0..10)
            .flat_map(|l| (0..5).map(move |k| l as f64 * 0.04 + k as f64 * 0.002))
            .collect();
        let s = end_shortfall(&lines, 0.1);
        let (g1, g2) = (
            9.0 * 0.032 + 40.0 * 0.002,
            9.0 * 0.032f64.powi(2) + 40.0 * 0.002f64.powi(2),
        );
        assert!((s - g2 / (2.0 * g1)).abs() < 1e-12, "{s}");
        assert!(s > 0.012 && s < 0.016, "{s}");
        // A hidden stretch wider than the following bridges (an occlusion)
        // is no sampling gap; coincident points and a single point give 0.
        let mut hidden = even.clone();
        hidden.extend((0..21).map(|k| 1.5 + k as f64 * 0.04));
        assert!((end_shortfall(&hidden, 0.1) - 0.02).abs() < 1e-12);
        assert_eq!(end_shortfall(&[1.0, 1.0], 0.1), 0.0);
        assert_eq!(end_shortfall(&[1.0], 0.1), 0.0);
    }
}
