//! The side-profile picture of one entrance: its points (distance from the
//! façade vs height above the sidewalk) with the measured risers and ramp
//! drawn over them, as one inline SVG with axis ticks in m and mm.

use super::text::{decimals_for, nice_step, num, px, pxs, ticks};
use crate::entrance::Entrance;
use std::collections::HashSet;
use std::fmt::Write as _;

/// Picture size (CSS px) and the margins holding the axes.
const W: f64 = 440.0;
const H: f64 = 230.0;
const LEFT: f64 = 52.0;
const RIGHT: f64 = 12.0;
const TOP: f64 = 12.0;
const BOTTOM: f64 = 38.0;
/// Points closer than this on the picture (px) are drawn once.
const DEDUPE_PX: f64 = 1.5;
/// At most this many points per picture (after the de-duplication).
const MAX_POINTS: usize = 700;

/// The measured shape in picture coordinates (across m, up m), from the
/// sidewalk (outermost, height 0) to the door: each riser is a vertical
/// segment at its offset; a ramp, when there is one, is placed just outside
/// the outermost riser (the façade when there is none) — the model does not
/// say where it lies, and a ramp up to a door step is the common layout.
/// `outer` is the across coordinate where the sidewalk line starts, `inner`
/// where the door level ends.
pub(crate) fn outline(e: &Entrance, outer: f64, inner: f64) -> Vec<(f64, f64)> {
    let mut risers: Vec<(f64, f64)> = e
        .risers
        .iter()
        .filter(|r| r.offset_m.is_finite() && r.height_m.is_finite())
        .map(|r| (r.offset_m, r.height_m))
        .collect();
    risers.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut pts = vec![(outer, 0.0)];
    let mut z = 0.0;
    if let Some(r) = e
        .ramp
        .as_ref()
        .filter(|r| r.length_m.is_finite() && r.rise_m.is_finite() && r.length_m > 0.0)
    {
        let top = ramp_top(e);
        pts.push((top + r.length_m, 0.0));
        pts.push((top, r.rise_m));
        z = r.rise_m;
    }
    for (off, h) in risers {
        pts.push((off, z));
        z += h;
        pts.push((off, z));
    }
    pts.push((inner, z));
    pts
}

/// Where the drawn ramp ends at the top: the outermost riser, or the façade.
fn ramp_top(e: &Entrance) -> f64 {
    e.risers
        .iter()
        .map(|r| r.offset_m)
        .filter(|o| o.is_finite())
        .reduce(f64::max)
        .unwrap_or(0.0)
}

/// Appends the `<svg>` picture of `e` to `h`.
pub(crate) fn picture(e: &Entrance, h: &mut String) {
    let pts: Vec<(f64, f64)> = e
        .profile_points
        .iter()
        .map(|p| (f64::from(p.across), f64::from(p.up)))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    // Extent: the points, the façade plane, and the measured shape.
    let shape0 = outline(e, 0.0, 0.0);
    let (mut x0, mut x1, mut y0, mut y1) = (0.0f64, 0.5f64, 0.0f64, 0.05f64);
    for &(x, y) in pts.iter().chain(shape0.iter()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if e.total_rise_m.is_finite() {
        y1 = y1.max(e.total_rise_m);
    }
    let (dx, dy) = ((x1 - x0) * 0.05, (y1 - y0) * 0.08);
    let (x0, x1, y0, y1) = (x0 - dx.max(0.1), x1 + dx, y0 - dy, y1 + dy);
    let sx = (W - LEFT - RIGHT) / (x1 - x0);
    let sy = (H - TOP - BOTTOM) / (y1 - y0);
    let fx = |x: f64| LEFT + (x - x0) * sx;
    let fy = |y: f64| H - BOTTOM - (y - y0) * sy;

    let _ = write!(
        h,
        "<svg class=\"prof\" viewBox=\"0 0 {W} {H}\" width=\"{W}\" height=\"{H}\" role=\"img\" \
         aria-label=\"side profile of entrance {}\">",
        e.id
    );
    // Axes with ticks: metres across, millimetres up.
    let _ = write!(
        h,
        "<path class=\"ax\" d=\"M{l} {t}V{b}H{r}\"/>",
        l = pxs(LEFT),
        t = pxs(TOP),
        b = pxs(H - BOTTOM),
        r = pxs(W - RIGHT)
    );
    // Tick marks and grid lines in one path each, then their labels.
    let xs = nice_step(x1 - x0, 6.0);
    let xt = ticks(x0, x1, xs);
    let ys = nice_step((y1 - y0) * 1e3, 5.0);
    let yt = ticks(y0 * 1e3, y1 * 1e3, ys);
    h.push_str("<path class=\"tk\" d=\"");
    for &t in &xt {
        let _ = write!(h, "M{} {}v4", pxs(fx(t)), pxs(H - BOTTOM));
    }
    for &t in &yt {
        let _ = write!(h, "M{} {}h-4", pxs(LEFT), pxs(fy(t / 1e3)));
    }
    h.push_str("\"/><path class=\"gr\" d=\"");
    for &t in &yt {
        let _ = write!(h, "M{} {}H{}", pxs(LEFT), pxs(fy(t / 1e3)), pxs(W - RIGHT));
    }
    h.push_str("\"/><g class=\"tl\" text-anchor=\"middle\">");
    for &t in &xt {
        let _ = write!(
            h,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            pxs(fx(t)),
            pxs(H - BOTTOM + 15.0),
            num(t, decimals_for(xs))
        );
    }
    h.push_str("</g><g class=\"tl\" text-anchor=\"end\">");
    for &t in &yt {
        let _ = write!(
            h,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            pxs(LEFT - 6.0),
            pxs(fy(t / 1e3) + 4.0),
            num(t, decimals_for(ys))
        );
    }
    h.push_str("</g>");
    let _ = write!(
        h,
        "<text class=\"at\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">distance from façade (m)</text>\
         <text class=\"at\" transform=\"translate(12 {}) rotate(-90)\" text-anchor=\"middle\">height (mm)</text>",
        pxs((LEFT + W - RIGHT) / 2.0),
        pxs(H - 4.0),
        pxs((TOP + H - BOTTOM) / 2.0)
    );
    // The band of heights too small to be told at this density.
    let md = e.min_detectable_m;
    if md.is_finite() && md > 0.0 {
        let _ = write!(
            h,
            "<rect class=\"md\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\">\
             <title>smallest detectable step here: {} mm</title></rect>",
            pxs(LEFT),
            pxs(fy(md.min(y1))),
            pxs(W - RIGHT - LEFT),
            pxs((fy(0.0) - fy(md.min(y1))).max(0.0)),
            num(md * 1e3, 0)
        );
    }
    // The façade plane.
    if (x0..=x1).contains(&0.0) {
        let x = pxs(fx(0.0));
        let _ = write!(
            h,
            "<path class=\"fa\" d=\"M{x} {t}V{b}\"/><text class=\"tl\" x=\"{x}\" y=\"{ty}\" dx=\"3\">façade</text>",
            t = pxs(TOP),
            b = pxs(H - BOTTOM),
            ty = pxs(TOP + 10.0)
        );
    }
    // The points, one short round-capped stroke each, in one path.
    let mut seen = HashSet::new();
    let mut kept: Vec<(f64, f64)> = Vec::new();
    for &(x, y) in &pts {
        let (a, b) = (fx(x), fy(y));
        let cell = (
            (a / DEDUPE_PX).floor() as i64,
            (b / DEDUPE_PX).floor() as i64,
        );
        if seen.insert(cell) {
            kept.push((a, b));
        }
    }
    let stride = kept.len().div_ceil(MAX_POINTS).max(1);
    if !kept.is_empty() {
        // Relative moves in whole tenths of a pixel: short, and exact.
        h.push_str("<path class=\"pt\" d=\"");
        let mut at = (0i64, 0i64);
        for (i, &(a, b)) in kept.iter().step_by(stride).enumerate() {
            let q = ((a * 10.0).round() as i64, (b * 10.0).round() as i64);
            h.push(if i == 0 { 'M' } else { 'm' });
            px(h, (q.0 - at.0) as f64 / 10.0);
            if q.1 - at.1 >= 0 {
                h.push(' ');
            }
            px(h, (q.1 - at.1) as f64 / 10.0);
            h.push_str("h0");
            at = q;
        }
        h.push_str("\"/>");
    } else {
        let _ = write!(
            h,
            "<text class=\"tl\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">no profile points</text>",
            pxs((LEFT + W - RIGHT) / 2.0),
            pxs(TOP + 24.0)
        );
    }
    // The measured shape and its labels.
    let shape = outline(e, x1, x0);
    h.push_str("<path class=\"ms\" d=\"");
    for (i, &(x, y)) in shape.iter().enumerate() {
        h.push(if i == 0 { 'M' } else { 'L' });
        px(h, fx(x));
        h.push(' ');
        px(h, fy(y));
    }
    h.push_str("\"/>");
    let mut z = e.ramp.as_ref().map_or(0.0, |r| r.rise_m);
    let mut risers: Vec<_> = e.risers.iter().collect();
    risers.sort_by(|a, b| b.offset_m.total_cmp(&a.offset_m));
    for r in risers {
        if !(r.offset_m.is_finite() && r.height_m.is_finite()) {
            continue;
        }
        let _ = write!(
            h,
            "<text class=\"ml\" x=\"{}\" y=\"{}\" dy=\"4\">{} mm</text>",
            pxs(fx(r.offset_m) + 4.0),
            pxs(fy(z + r.height_m / 2.0)),
            num(r.height_m * 1e3, 0)
        );
        z += r.height_m;
    }
    if let Some(r) = &e.ramp {
        let top = ramp_top(e);
        let _ = write!(
            h,
            "<text class=\"ml\" x=\"{}\" y=\"{}\">ramp {} %, {} m</text>",
            pxs(fx(top + r.length_m / 2.0) + 8.0),
            pxs(fy(r.rise_m / 2.0) - 6.0),
            num(r.slope_pct, 1),
            num(r.length_m, 2)
        );
    }
    h.push_str("</svg>");
}
