//! The cross-section of an entrance and the ramp in it.
//!
//! The points of an entrance's span (ROI points, along-façade extent of the
//! entrance) are folded onto one cross-section: `d` (distance in front of
//! the façade) against `hg` (height above the local ground). In cells of
//! `ramp_cell_m` across the façade the *walkable surface* is the lowest
//! cluster of heights (seeded by a low percentile, then the median of the
//! points within a few centimetres of it): a pedestrian, a door face or a
//! riser face above it do not move it; a cell where that cluster holds
//! less than `surface_min_share` of the points is a vertical face, no
//! surface.
//!
//! **Ramp.** From the façade out to `ramp_depth_m`, the surface profile is
//! fitted by two lines joined at a break (least squares, every break tried):
//! the inner one is the ramp candidate, the outer one the sidewalk. It is a
//! ramp when the inner line falls away from the façade at least
//! `ramp_min_slope_pct`, at least `ramp_min_slope_change_pct` more steeply
//! than the sidewalk, rises at least `ramp_min_rise_m` over at least
//! `ramp_min_length_m`, and has no jump between neighbouring cells larger
//! than `ramp_max_jump_m` (a riser is not a ramp). Its slope is the inner
//! line's, its length the distance from the façade to the break, its rise
//! the slope times the length. A ramp reaching the end of the searched
//! depth is measured only as far as the search goes.
//!
//! **Sidewalk reference.** The outer line (or, without a ramp, a line fitted
//! to the outer half of the profile) extended to the façade is the sidewalk
//! level there: the sidewalk's cross slope (1-2 %, rising towards the
//! façade) is not taken for a level change.

use crate::config::EntranceParams;

/// The surface profile of a cross-section: one height per cell (NaN where
/// a cell has too few points), cell `k` centred at `d0 + (k + 0.5) * cell`.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// `d` of the start of cell 0.
    pub d0: f64,
    /// Cell size across the façade.
    pub cell: f64,
    /// Surface height per cell.
    pub s: Vec<f64>,
}

/// A fitted line `hg = a + b * d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Height at the façade (`d = 0`).
    pub a: f64,
    /// Slope (height per metre across the façade).
    pub b: f64,
}

impl Line {
    /// Height at `d`.
    pub fn at(&self, d: f64) -> f64 {
        self.a + self.b * d
    }
}

/// A ramp measured on a profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampFit {
    /// The ramp surface.
    pub line: Line,
    /// Distance from the façade where the ramp meets the sidewalk.
    pub foot_d: f64,
    /// Slope, percent (positive: rising towards the façade).
    pub slope_pct: f64,
    /// Horizontal length, m.
    pub length_m: f64,
    /// Rise, m.
    pub rise_m: f64,
}

impl Profile {
    /// The surface profile of `(d, hg)` points over `[d0, d1)`.
    pub fn build(pts: &[(f64, f64)], d0: f64, d1: f64, p: &EntranceParams) -> Profile {
        let n = (((d1 - d0) / p.ramp_cell_m).ceil() as usize).max(1);
        let mut cells: Vec<Vec<f64>> = vec![Vec::new(); n];
        for &(d, h) in pts {
            if d >= d0 && d < d1 {
                let k = (((d - d0) / p.ramp_cell_m) as usize).min(n - 1);
                cells[k].push(h);
            }
        }
        let s = cells
            .into_iter()
            .map(|mut c| lowest_surface(&mut c, p))
            .collect();
        Profile {
            d0,
            cell: p.ramp_cell_m,
            s,
        }
    }

    /// Centre `d` of cell `k`.
    pub fn d(&self, k: usize) -> f64 {
        self.d0 + (k as f64 + 0.5) * self.cell
    }

    /// Cells (d, s) with a surface within `[lo, hi)`.
    fn known(&self, lo: f64, hi: f64) -> Vec<(f64, f64)> {
        (0..self.s.len())
            .filter(|&k| self.s[k].is_finite() && self.d(k) >= lo && self.d(k) < hi)
            .map(|k| (self.d(k), self.s[k]))
            .collect()
    }

    /// The `q`-th percentile of the surface over `[lo, hi)`.
    pub fn level(&self, lo: f64, hi: f64, q: f64) -> Option<f64> {
        let mut v: Vec<f64> = self.known(lo, hi).into_iter().map(|c| c.1).collect();
        (!v.is_empty()).then(|| crate::roi::percentile(&mut v, q))
    }

    /// The ramp in front of the façade (from `d = 0` to `ramp_depth_m`) and
    /// the sidewalk line: `(ramp, sidewalk)`.
    pub fn ramp(&self, p: &EntranceParams) -> (Option<RampFit>, Option<Line>) {
        let c = self.known(0.0, p.ramp_depth_m);
        let n = c.len();
        let outer = |from: usize| fit(&c[from..]);
        let half = c
            .iter()
            .position(|x| x.0 >= 0.5 * p.ramp_depth_m)
            .unwrap_or(n);
        let fallback = if n - half >= 3 { outer(half) } else { None };
        if n < 6 {
            return (None, fallback);
        }
        let mut best: Option<(f64, usize, Line, Option<Line>)> = None;
        for brk in 3..=n {
            let Some(inner) = fit(&c[..brk]) else {
                continue;
            };
            let out = if n - brk >= 3 { fit(&c[brk..]) } else { None };
            if n - brk > 0 && out.is_none() {
                continue;
            }
            let mut sse = sse(&c[..brk], inner);
            if let Some(o) = out {
                sse += self::sse(&c[brk..], o);
            }
            if best.as_ref().is_none_or(|b| sse < b.0) {
                best = Some((sse, brk, inner, out));
            }
        }
        let Some((_, brk, inner, out)) = best else {
            return (None, fallback);
        };
        let side = out.or(fallback);
        let slope = -inner.b * 100.0;
        // A ramp reaching the end of the search has no sidewalk beyond it
        // to compare with: its slope is compared with level ground.
        let side_slope = out.map_or(0.0, |o| -o.b * 100.0);
        let foot = match out {
            Some(_) => 0.5 * (c[brk - 1].0 + c[brk].0),
            None => c[n - 1].0,
        };
        let start = 0.0;
        let length = foot - start;
        let rise = slope / 100.0 * length;
        let smooth = c[..brk]
            .windows(2)
            .all(|w| (w[1].1 - w[0].1).abs() <= p.ramp_max_jump_m);
        let meets = out.is_none_or(|o| (o.at(foot) - inner.at(foot)).abs() <= p.ramp_max_jump_m);
        let is_ramp = slope >= p.ramp_min_slope_pct
            && slope - side_slope >= p.ramp_min_slope_change_pct
            && rise >= p.ramp_min_rise_m
            && length >= p.ramp_min_length_m
            && smooth
            && meets;
        let ramp = is_ramp.then_some(RampFit {
            line: inner,
            foot_d: foot,
            slope_pct: slope,
            length_m: length,
            rise_m: rise,
        });
        // Without a ramp the sidewalk is the outer half's line (the best
        // break of a level profile is noise; its outer piece may be short).
        (ramp, if is_ramp { out } else { fallback.or(side) })
    }
}

/// Lowest walkable surface of one cell's heights (NaN with too few).
fn lowest_surface(h: &mut [f64], p: &EntranceParams) -> f64 {
    if h.len() < p.min_bin_points.max(3) {
        return f64::NAN;
    }
    let seed = crate::roi::percentile(h, 10.0);
    let mut near: Vec<f64> = h
        .iter()
        .copied()
        .filter(|v| (v - seed).abs() <= p.ramp_label_tolerance_m)
        .collect();
    // A vertical face (a door, a riser) spreads its points over its
    // height: no walkable surface in this cell.
    if (near.len() as f64) < p.surface_min_share * h.len() as f64 || near.is_empty() {
        return f64::NAN;
    }
    crate::roi::percentile(&mut near, 50.0)
}

/// Least-squares line through `(d, s)` (None with fewer than 2 points).
pub fn fit(c: &[(f64, f64)]) -> Option<Line> {
    if c.len() < 2 {
        return None;
    }
    let n = c.len() as f64;
    let (sx, sy) = c.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / n, sy / n);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for &(x, y) in c {
        sxx += (x - mx) * (x - mx);
        sxy += (x - mx) * (y - my);
    }
    if sxx <= 1e-12 {
        return None;
    }
    let b = sxy / sxx;
    Some(Line { a: my - b * mx, b })
}

fn sse(c: &[(f64, f64)], l: Line) -> f64 {
    c.iter().map(|&(x, y)| (y - l.at(x)).powi(2)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PipelineConfig;

    fn params() -> EntranceParams {
        PipelineConfig::load(None).unwrap().entrances
    }

    /// Points of a surface `f(d)` with a deterministic ±4 mm pattern.
    fn section(f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
        let mut v = Vec::new();
        for i in 0..3000 {
            let d = -0.3 + i as f64 * 0.0008;
            let noise = ((i * 7919) % 9) as f64 / 8.0 * 0.008 - 0.004;
            v.push((d, f(d) + noise));
        }
        v
    }

    #[test]
    fn an_8_percent_ramp_of_1_5_m_is_measured() {
        let p = params();
        let pts = section(|d| if d < 1.5 { 0.12 - 0.08 * d } else { 0.0 });
        // The default search depth (1.4 m) is shorter than the ramp.
        let mut q = p.clone();
        q.ramp_depth_m = 2.0;
        let prof = Profile::build(&pts, -0.3, q.ramp_depth_m, &p);
        let (r, side) = prof.ramp(&q);
        let r = r.expect("a ramp");
        assert!((r.slope_pct - 8.0).abs() < 1.0, "{r:?}");
        assert!((r.length_m - 1.5).abs() < 0.1, "{r:?}");
        assert!((r.rise_m - 0.12).abs() < 0.015, "{r:?}");
        assert!(side.is_some_and(|s| s.b.abs() < 0.01));
    }

    #[test]
    fn a_step_and_a_cross_slope_are_not_ramps() {
        let p = params();
        let step = section(|d| if d < 0.3 { 0.1 } else { 0.0 });
        let prof = Profile::build(&step, -0.3, 1.8, &p);
        assert!(prof.ramp(&p).0.is_none());
        let flat = section(|d| 0.03 - 0.02 * d);
        let prof = Profile::build(&flat, -0.3, 1.8, &p);
        let (r, side) = prof.ramp(&p);
        assert!(r.is_none(), "{r:?}");
        let s = side.unwrap();
        assert!(
            (s.a - 0.03).abs() < 0.005 && (s.b + 0.02).abs() < 0.01,
            "{s:?}"
        );
    }
}
