//! `umbral axis`: a street axis derived from a point cloud alone, for scans
//! that ship without their trajectory (Paris-Lille-3D crops, Oakland 3-D).
//!
//! The axis is a path without time: `x y z` samples every `step_m` along
//! the street, at the ground height plus a nominal scanner height, which
//! `umbral diagnose --trajectory AXIS --traj-no-time` segments like a
//! trajectory. Method (every number from `config/axis.toml`):
//!
//! 1. **Direction.** Plan cells of `direction_cell_m`; the "tall" cells
//!    (height extent ≥ `tall_extent_m`: façades, which run along the street)
//!    each get a local direction from their tall neighbours, and the
//!    weighted mean of those (as doubled angles, so opposite senses agree)
//!    is the street direction when they agree (coherence ≥
//!    `min_coherence`); otherwise the principal axis of every occupied cell
//!    is (the shape of the scanned strip).
//! 2. **Bins.** The cloud is cut into bins of `bin_m` along that direction;
//!    in each bin, a cross-section of cells of `cell_m` across it.
//! 3. **Ground strip.** A cell is ground when most of its points lie in a
//!    thin band above its low height (road, curb, sidewalk — not a façade,
//!    a car or a tree). Neighbouring ground cells form a strip while their
//!    heights differ by at most `max_rise_m` (a curb passes, a wall does
//!    not) and gaps stay under `max_gap_m`. The widest strip of the bin is
//!    the street; the axis goes through its middle, at its median height.
//! 4. **Smoothing and output.** Strips narrower than `min_width_share` of
//!    the median one (partial cross-sections at the scan's ends) are
//!    dropped; per-bin positions and heights are median-filtered, then a
//!    local linear fit (`fit_half_window_m`) smooths them, bridges bins
//!    without a strip and carries the trend to the ends; the polyline is
//!    extended `end_margin_m` beyond both ends of the cloud (so the end
//!    cutting planes of `diagnose` drop no corner of it) and resampled every
//!    `step_m`.
//!
//! Limits: bins follow one straight principal direction, so a street that
//! turns by more than ~45° over the cloud, a crossing or a square gives a
//! poor axis; the axis lies in the middle of the ground strip between the
//! façades (or between a façade and the end of the scan), not in the lane
//! the vehicle drove in.

use crate::cli::AxisArgs;
use crate::error::{Error, Result};
use crate::io::open_cloud;
use crate::model::PointColumns;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The axis configuration shipped with umbral.
pub const DEFAULT_TOML: &str = include_str!("../config/axis.toml");

/// Parameters of the axis derivation (`config/axis.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    /// Points kept in memory at most (thinned in file order beyond).
    pub max_points: usize,
    /// Plan cell of the direction estimate, m.
    pub direction_cell_m: f64,
    /// Height extent of a "tall" (façade) cell, m.
    pub tall_extent_m: f64,
    /// Radius of a tall cell's neighbourhood for its local direction, m.
    pub direction_radius_m: f64,
    /// Coherence (0-1) of the local façade directions needed to use them.
    pub min_coherence: f64,
    /// Tall cells needed for them to give the direction.
    pub min_tall_cells: usize,
    /// Along-axis bin, m.
    pub bin_m: f64,
    /// Cross-section cell, m.
    pub cell_m: f64,
    /// Points a cell needs to be judged.
    pub min_cell_points: usize,
    /// Band above a cell's low height that holds its ground points, m.
    pub flat_band_m: f64,
    /// Share of a cell's points in that band for it to be ground.
    pub min_flat_share: f64,
    /// Largest height change between neighbouring cells of one strip, m.
    pub max_rise_m: f64,
    /// Largest non-ground gap inside one strip, m.
    pub max_gap_m: f64,
    /// Narrowest strip the axis is placed in, m.
    pub min_strip_m: f64,
    /// Half-window of the median filter, bins.
    pub smooth_bins: usize,
    /// Half-window of the local linear fit after it, m.
    pub fit_half_window_m: f64,
    /// Strips narrower than this share of the median strip are dropped.
    pub min_width_share: f64,
    /// Half-window of the reference line the strips are chosen by, bins.
    pub reference_bins: usize,
    /// The axis runs this far beyond both ends of the cloud, m.
    pub end_margin_m: f64,
    /// Spacing of the output samples, m.
    pub step_m: f64,
    /// Height of the output samples above the ground, m.
    pub scanner_height_m: f64,
}

impl AxisConfig {
    /// The shipped configuration.
    pub fn load_default() -> Result<Self> {
        Self::from_toml(DEFAULT_TOML, Path::new("config/axis.toml"))
    }

    /// The configuration in `path`, or the shipped one.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        match path {
            None => Self::load_default(),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                Self::from_toml(&text, p)
            }
        }
    }

    /// Parses and validates a configuration; errors name `origin`.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self> {
        let c: AxisConfig = toml::from_str(text).map_err(|e| {
            Error::bad_input(
                origin,
                format!("invalid axis configuration: {}", e.message()),
            )
        })?;
        let positive = [
            ("direction_cell_m", c.direction_cell_m),
            ("tall_extent_m", c.tall_extent_m),
            ("direction_radius_m", c.direction_radius_m),
            ("min_coherence", c.min_coherence),
            ("bin_m", c.bin_m),
            ("cell_m", c.cell_m),
            ("flat_band_m", c.flat_band_m),
            ("min_flat_share", c.min_flat_share),
            ("max_rise_m", c.max_rise_m),
            ("min_strip_m", c.min_strip_m),
            ("step_m", c.step_m),
            ("fit_half_window_m", c.fit_half_window_m),
            ("min_width_share", c.min_width_share),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::bad_input(
                    origin,
                    format!("{name} must be a positive number, not {v}"),
                ));
            }
        }
        let non_negative = c.max_gap_m >= 0.0 && c.end_margin_m >= 0.0;
        if !(non_negative
            && c.max_gap_m.is_finite()
            && c.end_margin_m.is_finite()
            && c.scanner_height_m.is_finite())
        {
            return Err(Error::bad_input(
                origin,
                "max_gap_m and end_margin_m must be 0 or more and scanner_height_m finite",
            ));
        }
        if c.min_flat_share > 1.0 || c.max_points < 1000 || c.min_cell_points == 0 {
            return Err(Error::bad_input(
                origin,
                "min_flat_share must be at most 1, max_points at least 1000 and \
                 min_cell_points at least 1",
            ));
        }
        Ok(c)
    }
}

/// A derived street axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// The samples (x, y, z), `step_m` apart along the axis.
    pub samples: Vec<[f64; 3]>,
    /// Unit plan direction of the bins (the street's principal direction).
    pub direction: [f64; 2],
    /// What gave the direction: `"facades"` or `"occupied cells"`.
    pub direction_from: &'static str,
    /// Along-axis bins.
    pub bins: usize,
    /// Bins in which a ground strip was found.
    pub bins_with_strip: usize,
    /// Median width of the ground strips, m.
    pub strip_width_median_m: f64,
    /// Points used (after thinning).
    pub points_used: usize,
}

impl Axis {
    /// Horizontal length of the axis, m.
    pub fn length_m(&self) -> f64 {
        self.samples
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }
}

/// Reads the clouds (thinned to `max_points`) as x, y, z.
pub fn read_points(clouds: &[PathBuf], cfg: &AxisConfig) -> Result<Vec<[f64; 3]>> {
    let mut pts: Vec<[f64; 3]> = Vec::new();
    let mut stride = 1u64;
    let mut seen = 0u64;
    let mut cols = PointColumns::default();
    for c in clouds {
        let mut src = open_cloud(c)?;
        while src.read_chunk(65_536, &mut cols)? > 0 {
            for i in 0..cols.len() {
                if seen.is_multiple_of(stride) {
                    let p = [cols.x[i], cols.y[i], cols.z[i]];
                    if p.iter().all(|v| v.is_finite()) {
                        pts.push(p);
                    }
                }
                seen += 1;
                if pts.len() >= cfg.max_points {
                    // Keep every 2nd of those kept: the stride doubles.
                    pts = pts.into_iter().step_by(2).collect();
                    stride *= 2;
                }
            }
        }
    }
    Ok(pts)
}

/// Principal direction (unit, canonical sign) and eigenvalue ratio of 2-D
/// points.
fn principal(cells: &[[f64; 2]]) -> ([f64; 2], f64) {
    let n = cells.len().max(1) as f64;
    let (mx, my) = cells
        .iter()
        .fold((0.0, 0.0), |a, c| (a.0 + c[0] / n, a.1 + c[1] / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for c in cells {
        let (dx, dy) = (c[0] - mx, c[1] - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (tr, det) = (sxx + syy, sxx * syy - sxy * sxy);
    let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
    let mut d = [angle.cos(), angle.sin()];
    if d[0] < 0.0 || (d[0] == 0.0 && d[1] < 0.0) {
        d = [-d[0], -d[1]];
    }
    (d, if l2 > 0.0 { l1 / l2 } else { f64::INFINITY })
}

/// The street direction and what gave it.
fn direction(points: &[[f64; 3]], cfg: &AxisConfig) -> ([f64; 2], &'static str) {
    let mut cells: BTreeMap<(i64, i64), (f64, f64)> = BTreeMap::new();
    for p in points {
        let k = (
            (p[0] / cfg.direction_cell_m).floor() as i64,
            (p[1] / cfg.direction_cell_m).floor() as i64,
        );
        let e = cells.entry(k).or_insert((p[2], p[2]));
        e.0 = e.0.min(p[2]);
        e.1 = e.1.max(p[2]);
    }
    let tall: BTreeSet<(i64, i64)> = cells
        .iter()
        .filter(|(_, (lo, hi))| hi - lo >= cfg.tall_extent_m)
        .map(|(k, _)| *k)
        .collect();
    if tall.len() >= cfg.min_tall_cells {
        if let Some(d) = facade_direction(&tall, cfg) {
            return (d, "facades");
        }
    }
    let centre = |k: &(i64, i64)| {
        [
            (k.0 as f64 + 0.5) * cfg.direction_cell_m,
            (k.1 as f64 + 0.5) * cfg.direction_cell_m,
        ]
    };
    let all: Vec<[f64; 2]> = cells.keys().map(centre).collect();
    (principal(&all).0, "occupied cells")
}

/// The mean orientation of the façade lines: each tall cell's local
/// direction (principal axis of its tall neighbours within
/// `direction_radius_m`), weighted by how line-like it is, averaged as
/// doubled angles; None when the orientations disagree (coherence below
/// `min_coherence`: no dominant façade direction).
fn facade_direction(tall: &BTreeSet<(i64, i64)>, cfg: &AxisConfig) -> Option<[f64; 2]> {
    let r = (cfg.direction_radius_m / cfg.direction_cell_m).ceil() as i64;
    let (mut c, mut s, mut wsum) = (0.0, 0.0, 0.0);
    let mut near = Vec::new();
    for &(i, j) in tall {
        near.clear();
        for di in -r..=r {
            for dj in -r..=r {
                if di * di + dj * dj <= r * r && tall.contains(&(i + di, j + dj)) {
                    near.push([di as f64, dj as f64]);
                }
            }
        }
        if near.len() < 3 {
            continue;
        }
        let (d, ratio) = principal(&near);
        let w = 1.0 - 1.0 / ratio;
        let angle = d[1].atan2(d[0]);
        c += w * (2.0 * angle).cos();
        s += w * (2.0 * angle).sin();
        wsum += w;
    }
    if wsum <= 0.0 || c.hypot(s) < cfg.min_coherence * wsum {
        return None;
    }
    let angle = 0.5 * s.atan2(c);
    let mut d = [angle.cos(), angle.sin()];
    if d[0] < 0.0 || (d[0] == 0.0 && d[1] < 0.0) {
        d = [-d[0], -d[1]];
    }
    Some(d)
}

/// The ground strips of one bin at least `min_strip_m` wide: (w start,
/// w end, median low height), in order across the bin.
fn bin_strips(cells: &[(i64, Vec<f64>)], cfg: &AxisConfig) -> Vec<(f64, f64, f64)> {
    // Ground cells: (index, low height).
    let mut ground: Vec<(i64, f64)> = Vec::new();
    for (k, zs) in cells {
        if zs.len() < cfg.min_cell_points {
            continue;
        }
        let low = zs[zs.len() / 10];
        let flat = zs.iter().filter(|z| **z <= low + cfg.flat_band_m).count();
        if flat as f64 >= cfg.min_flat_share * zs.len() as f64 {
            ground.push((*k, low));
        }
    }
    let mut out = Vec::new();
    let mut i = 0;
    while i < ground.len() {
        let mut j = i;
        while j + 1 < ground.len() {
            let gap = (ground[j + 1].0 - ground[j].0 - 1) as f64 * cfg.cell_m;
            if gap > cfg.max_gap_m || (ground[j + 1].1 - ground[j].1).abs() > cfg.max_rise_m {
                break;
            }
            j += 1;
        }
        let (a, b) = (
            ground[i].0 as f64 * cfg.cell_m,
            (ground[j].0 + 1) as f64 * cfg.cell_m,
        );
        if b - a >= cfg.min_strip_m {
            let mut lows: Vec<f64> = ground[i..=j].iter().map(|g| g.1).collect();
            lows.sort_by(f64::total_cmp);
            out.push((a, b, lows[lows.len() / 2]));
        }
        i = j + 1;
    }
    out
}

/// The widest of some strips (the first of equals).
fn widest(strips: &[(f64, f64, f64)]) -> Option<(f64, f64, f64)> {
    strips
        .iter()
        .copied()
        .reduce(|best, s| if s.1 - s.0 > best.1 - best.0 { s } else { best })
}

/// The strip holding `w`, else the one nearest to it.
fn nearest(strips: &[(f64, f64, f64)], w: f64) -> Option<(f64, f64, f64)> {
    let dist = |s: &(f64, f64, f64)| (s.0 - w).max(w - s.1).max(0.0);
    strips
        .iter()
        .copied()
        .reduce(|best, s| if dist(&s) < dist(&best) { s } else { best })
}

/// The valid values of `src` within `half` of `k`.
fn window(src: &[Option<f64>], k: usize, half: usize) -> Vec<f64> {
    let lo = k.saturating_sub(half);
    let hi = (k + half + 1).min(src.len());
    src[lo..hi].iter().flatten().copied().collect()
}

/// Running median over valid values; None stays None.
fn median(v: &[Option<f64>], half: usize) -> Vec<Option<f64>> {
    (0..v.len())
        .map(|k| {
            v[k]?;
            let mut w = window(v, k, half);
            w.sort_by(f64::total_cmp);
            Some(w[w.len() / 2])
        })
        .collect()
}

/// A local linear fit (tricube weights within `half_m`) of the valid
/// values at every bin, also where a bin has none (interpolating gaps and
/// extending the trend at the ends); None where fewer than two valid bins
/// are within reach.
fn local_fit(v: &[Option<f64>], bin_m: f64, half_m: f64) -> Vec<Option<f64>> {
    let reach = (half_m / bin_m).floor() as usize;
    (0..v.len())
        .map(|k| {
            let lo = k.saturating_sub(reach);
            let hi = (k + reach + 1).min(v.len());
            let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let mut n = 0;
            for (j, y) in v.iter().enumerate().take(hi).skip(lo) {
                let Some(y) = *y else { continue };
                let x = (j as f64 - k as f64) * bin_m;
                let u = (x.abs() / (half_m + bin_m)).min(1.0);
                let w = (1.0 - u * u * u).powi(3);
                sw += w;
                sx += w * x;
                sy += w * y;
                sxx += w * x * x;
                sxy += w * x * y;
                n += 1;
            }
            if n < 2 || sw <= 0.0 {
                return None;
            }
            let det = sw * sxx - sx * sx;
            if det.abs() <= 1e-12 * sw * sxx.max(1.0) {
                return Some(sy / sw);
            }
            Some((sxx * sy - sx * sxy) / det)
        })
        .collect()
}

/// [`fill`], or None when no value is known.
fn fill_or_none(v: &[Option<f64>]) -> Option<Vec<f64>> {
    v.iter().any(Option::is_some).then(|| fill(v))
}

/// Fills the gaps of `v` by linear interpolation (constant at the ends).
fn fill(v: &[Option<f64>]) -> Vec<f64> {
    let known: Vec<(usize, f64)> = v
        .iter()
        .enumerate()
        .filter_map(|(k, x)| x.map(|x| (k, x)))
        .collect();
    (0..v.len())
        .map(|k| match known.binary_search_by_key(&k, |p| p.0) {
            Ok(i) => known[i].1,
            Err(0) => known[0].1,
            Err(i) if i == known.len() => known[i - 1].1,
            Err(i) => {
                let ((k0, a), (k1, b)) = (known[i - 1], known[i]);
                a + (b - a) * (k - k0) as f64 / (k1 - k0) as f64
            }
        })
        .collect()
}

/// Derives the axis of a street from its points; the error says why none
/// could be found.
pub fn derive_from_points(
    points: &[[f64; 3]],
    cfg: &AxisConfig,
) -> std::result::Result<Axis, String> {
    if points.len() < 100 {
        return Err(format!(
            "only {} points: too few to find a street",
            points.len()
        ));
    }
    let (u, direction_from) = direction(points, cfg);
    let v = [-u[1], u[0]];
    let origin = points[0];
    let sw = |p: &[f64; 3]| {
        let (dx, dy) = (p[0] - origin[0], p[1] - origin[1]);
        (dx * u[0] + dy * u[1], dx * v[0] + dy * v[1])
    };
    let (mut smin, mut smax) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        let s = sw(p).0;
        smin = smin.min(s);
        smax = smax.max(s);
    }
    let nbins = (((smax - smin) / cfg.bin_m).ceil() as usize).max(1);
    // (bin, cell, z) sorted: every bin's cross-section in order.
    let mut keyed: Vec<(usize, i64, f64)> = points
        .iter()
        .map(|p| {
            let (s, w) = sw(p);
            let b = (((s - smin) / cfg.bin_m) as usize).min(nbins - 1);
            (b, (w / cfg.cell_m).floor() as i64, p[2])
        })
        .collect();
    keyed.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)).then(a.2.total_cmp(&b.2)));
    let mut strips: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); nbins];
    let mut i = 0;
    while i < keyed.len() {
        let b = keyed[i].0;
        let mut cells: Vec<(i64, Vec<f64>)> = Vec::new();
        while i < keyed.len() && keyed[i].0 == b {
            let c = keyed[i].1;
            let mut zs = Vec::new();
            while i < keyed.len() && keyed[i].0 == b && keyed[i].1 == c {
                zs.push(keyed[i].2);
                i += 1;
            }
            cells.push((c, zs));
        }
        strips[b] = bin_strips(&cells, cfg);
    }
    // First pass: the widest strip of each bin, median-filtered over a wide
    // window, is the reference line; second pass: in each bin, the strip on
    // (or nearest to) that line, so a wide yard or a side street in a few
    // bins does not pull the axis away.
    let first: Vec<Option<f64>> = strips
        .iter()
        .map(|s| widest(s).map(|(a, b, _)| (a + b) / 2.0))
        .collect();
    let reference = fill_or_none(&median(&first, cfg.reference_bins));
    let mut pos: Vec<Option<f64>> = vec![None; nbins];
    let mut height: Vec<Option<f64>> = vec![None; nbins];
    let mut width: Vec<Option<f64>> = vec![None; nbins];
    for b in 0..nbins {
        let chosen = match &reference {
            Some(r) => nearest(&strips[b], r[b]),
            None => None,
        };
        if let Some((a, e, z)) = chosen {
            pos[b] = Some((a + e) / 2.0);
            height[b] = Some(z);
            width[b] = Some(e - a);
        }
    }
    // A strip much narrower than the street's usual one is a partial
    // cross-section (the fan of the scan at its ends, a parked van): its
    // middle is not the street's.
    let mut widths: Vec<f64> = width.iter().flatten().copied().collect();
    widths.sort_by(f64::total_cmp);
    let usual = widths.get(widths.len() / 2).copied().unwrap_or(0.0);
    for b in 0..nbins {
        if width[b].is_some_and(|x| x < cfg.min_width_share * usual) {
            pos[b] = None;
            height[b] = None;
        }
    }
    let bins_with_strip = pos.iter().flatten().count();
    if bins_with_strip < 2 {
        return Err(format!(
            "a ground strip at least {} m wide was found in {bins_with_strip} of {nbins} bins \
             of {} m; at least 2 are needed (is this a street scan?)",
            cfg.min_strip_m, cfg.bin_m
        ));
    }
    let fit = |v: &[Option<f64>]| {
        fill(&local_fit(
            &median(v, cfg.smooth_bins),
            cfg.bin_m,
            cfg.fit_half_window_m,
        ))
    };
    let (w, z) = (fit(&pos), fit(&height));
    // Bin centres, plus both ends of the cloud.
    let mut line: Vec<(f64, f64, f64)> = Vec::with_capacity(nbins + 2);
    line.push((smin - cfg.end_margin_m, w[0], z[0]));
    for b in 0..nbins {
        let s = (smin + (b as f64 + 0.5) * cfg.bin_m).min(smax);
        line.push((s, w[b], z[b]));
    }
    line.push((smax + cfg.end_margin_m, w[nbins - 1], z[nbins - 1]));
    line.dedup_by(|b, a| b.0 <= a.0);
    let world = |(s, w, z): (f64, f64, f64)| {
        [
            origin[0] + s * u[0] + w * v[0],
            origin[1] + s * u[1] + w * v[1],
            z + cfg.scanner_height_m,
        ]
    };
    let samples = resample(&line.into_iter().map(world).collect::<Vec<_>>(), cfg.step_m);
    Ok(Axis {
        samples,
        direction: u,
        direction_from,
        bins: nbins,
        bins_with_strip,
        strip_width_median_m: widths[widths.len() / 2],
        points_used: points.len(),
    })
}

/// A polyline resampled every `step` of plan arc length (the last vertex
/// kept).
fn resample(line: &[[f64; 3]], step: f64) -> Vec<[f64; 3]> {
    let mut out = vec![line[0]];
    let mut next = step;
    let mut at = 0.0;
    for seg in line.windows(2) {
        let len = (seg[1][0] - seg[0][0]).hypot(seg[1][1] - seg[0][1]);
        while len > 0.0 && next <= at + len {
            let t = (next - at) / len;
            out.push(std::array::from_fn(|k| {
                seg[0][k] + t * (seg[1][k] - seg[0][k])
            }));
            next += step;
        }
        at += len;
    }
    let last = line[line.len() - 1];
    let tail = out[out.len() - 1];
    if (last[0] - tail[0]).hypot(last[1] - tail[1]) > step * 1e-3 {
        out.push(last);
    }
    out
}

/// Writes the axis as a path without time: comment lines, an `x,y,z`
/// header, one sample per line (millimetres).
pub fn write_axis(path: &Path, axis: &Axis, clouds: &[PathBuf]) -> Result<()> {
    let mut text = String::new();
    text.push_str("# umbral axis: street axis derived from the cloud alone (no time)\n");
    for c in clouds {
        text.push_str(&format!("# cloud: {}\n", c.display()));
    }
    text.push_str(&format!(
        "# direction ({:.6}, {:.6}) from {}; ground strip in {} of {} bins\n",
        axis.direction[0], axis.direction[1], axis.direction_from, axis.bins_with_strip, axis.bins
    ));
    text.push_str("# use: umbral diagnose CLOUD --trajectory THIS --traj-no-time ...\n");
    text.push_str("x,y,z\n");
    for p in &axis.samples {
        text.push_str(&format!("{:.3},{:.3},{:.3}\n", p[0], p[1], p[2]));
    }
    crate::io::atomic::write_atomic(path, text.as_bytes())
}

/// The whole `umbral axis` command.
pub fn run(a: &AxisArgs) -> Result<()> {
    let cfg = AxisConfig::load(a.config.as_deref())?;
    let started = std::time::Instant::now();
    let points = read_points(&a.clouds, &cfg)?;
    let axis = derive_from_points(&points, &cfg).map_err(|e| Error::bad_input(&a.clouds[0], e))?;
    write_axis(&a.out, &axis, &a.clouds)?;
    let bearing = axis.direction[0].atan2(axis.direction[1]).to_degrees();
    println!(
        "derived a {:.1} m street axis ({} samples) from {} points in {:.1} s",
        axis.length_m(),
        axis.samples.len(),
        axis.points_used,
        started.elapsed().as_secs_f64()
    );
    println!(
        "  direction: bearing {:.1}° (from {}); ground strip in {} of {} bins, median width {:.1} m",
        bearing.rem_euclid(180.0),
        axis.direction_from,
        axis.bins_with_strip,
        axis.bins,
        axis.strip_width_median_m
    );
    println!("  wrote {}", a.out.display());
    println!(
        "  next: umbral diagnose {} --trajectory {} --traj-no-time --out DIR",
        a.clouds
            .iter()
            .map(|c| c.display().to_string())
            .collect::<Vec<_>>()
            .join(" "),
        a.out.display()
    );
    Ok(())
}
