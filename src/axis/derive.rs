//! The axis derivation itself: street direction, ground strips per bin,
//! the choice of strip, smoothing and resampling (see the [parent
//! module](super) for the method).

use super::{Axis, AxisConfig};
use std::collections::{BTreeMap, BTreeSet};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axis::DEFAULT_TOML;
    use std::path::Path;

    /// A hand-built street along bearing 60°: ground for |w| ≤ 6 m (a
    /// 0.12 m curb at |w| = 3.5), façades at w = -7 and w = +6.5, 40 m long.
    fn street() -> (Vec<[f64; 3]>, [f64; 2]) {
        let a = 30f64.to_radians();
        let (u, v) = ([a.cos(), a.sin()], [-a.sin(), a.cos()]);
        let mut pts = Vec::new();
        let at =
            |s: f64, w: f64, z: f64| [100.0 + s * u[0] + w * v[0], 50.0 + s * u[1] + w * v[1], z];
        let mut s = 0.0;
        while s < 40.0 {
            let mut w: f64 = -7.0;
            while w <= 6.5 {
                let z = if w.abs() > 3.5 { 10.12 } else { 10.0 };
                pts.push(at(s, w, z));
                w += 0.1;
            }
            let mut h = 0.0;
            while h < 6.0 {
                pts.push(at(s, -7.0, 10.12 + h));
                pts.push(at(s, 6.5, 10.12 + h));
                h += 0.1;
            }
            s += 0.1;
        }
        (pts, u)
    }

    #[test]
    fn axis_of_a_hand_built_street() {
        let cfg = AxisConfig::load_default().unwrap();
        let (pts, u) = street();
        let axis = derive_from_points(&pts, &cfg).unwrap();
        assert_eq!(axis.direction_from, "facades");
        let cos = (axis.direction[0] * u[0] + axis.direction[1] * u[1]).abs();
        assert!(cos > 0.999, "direction {:?}", axis.direction);
        // The strip runs from the foot of one façade to the other: its
        // middle is at w = -0.25.
        for p in &axis.samples {
            let (dx, dy) = (p[0] - 100.0, p[1] - 50.0);
            let w = -dx * u[1] + dy * u[0];
            assert!((w + 0.25).abs() < 0.3, "w {w}");
            assert!((p[2] - 12.0).abs() < 0.15, "z {}", p[2]);
        }
        // 40 m of street plus 3 m at each end, one sample a metre.
        assert!((axis.length_m() - 46.0).abs() < 1.5, "{}", axis.length_m());
        for w in axis.samples.windows(2) {
            let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!(d <= cfg.step_m + 1e-9);
        }
    }

    #[test]
    fn no_street_is_an_error() {
        let cfg = AxisConfig::load_default().unwrap();
        let e = derive_from_points(&[[0.0, 0.0, 0.0]; 10], &cfg).unwrap_err();
        assert!(e.contains("too few"), "{e}");
        // A block of noise in height: no ground strip.
        let pts: Vec<[f64; 3]> = (0..20_000)
            .map(|i| {
                let k = i as f64;
                [(k * 0.37) % 20.0, (k * 0.73) % 20.0, (k * 0.91) % 5.0]
            })
            .collect();
        let e = derive_from_points(&pts, &cfg).unwrap_err();
        assert!(e.contains("ground strip"), "{e}");
    }

    #[test]
    fn config_is_validated() {
        let bad = DEFAULT_TOML.replace("bin_m = 2.0", "bin_m = -1.0");
        let e = AxisConfig::from_toml(&bad, Path::new("a.toml")).unwrap_err();
        assert!(e.to_string().contains("a.toml") && e.to_string().contains("bin_m"));
        let e = AxisConfig::from_toml("bin_m = 2.0", Path::new("b.toml")).unwrap_err();
        assert!(e.to_string().contains("b.toml"));
    }

    #[test]
    fn local_fit_keeps_a_line_and_fills_gaps() {
        let v: Vec<Option<f64>> = (0..20)
            .map(|k| (k % 4 != 1).then_some(1.0 + 0.5 * k as f64))
            .collect();
        let f = local_fit(&v, 2.0, 8.0);
        for (k, x) in f.iter().enumerate() {
            assert!((x.unwrap() - (1.0 + 0.5 * k as f64)).abs() < 1e-9);
        }
        assert_eq!(local_fit(&[None, Some(1.0), None], 2.0, 8.0), [None; 3]);
    }
}
