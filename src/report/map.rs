//! The map-like overview of the street: a plan view in the source CRS,
//! rotated so that the direction of travel runs from left to right (the
//! left side of the street on top), cut into panels of at most
//! [`PANEL_M`] metres along the street so that a long run stays readable.
//! Each panel is one inline SVG with the scanner path, the façade foot
//! lines, the entrance openings and markers (linked to their cards), a
//! scale bar and a north arrow.

use super::text::{esc, nice_step, num, px, pxs};
use super::{side_word, verdict_style};
use crate::entrance::{ReportInput, Verdict};
use crate::model::Side;
use std::fmt::Write as _;

/// Width of a panel (CSS px) when the street fills it.
const PANEL_W: f64 = 1000.0;
/// Longest stretch of street (m) in one panel.
const PANEL_M: f64 = 160.0;
/// Largest scale (px per m), for short streets.
const MAX_PX_PER_M: f64 = 40.0;
/// Tallest map area of a panel (px), for wide or winding scenes.
const MAX_MAP_H: f64 = 600.0;
/// Space kept before and after what is drawn along the street (m).
const MARGIN_M: f64 = 4.0;
/// Space kept above and below what is drawn (px): room for the labels.
const PAD_PX: f64 = 48.0;
/// Height of the strip under the map holding the scale bar (px).
const STRIP_H: f64 = 46.0;
/// Rows of id labels on each side; a label that fits in none is left out
/// (its marker keeps the link and the tooltip).
const LABEL_ROWS: usize = 3;
/// Spacing of the label rows (px) and the width of one digit (px).
const LABEL_ROW_PX: f64 = 12.0;
const DIGIT_PX: f64 = 7.0;
/// Path vertices closer than this (px) to the last kept one are dropped.
const PATH_THIN_PX: f64 = 2.0;

/// Plan coordinates rotated into the map frame: `u` along the street
/// (direction of travel), `v` to its left.
struct Frame {
    ox: f64,
    oy: f64,
    c: f64,
    s: f64,
    /// Rotation of the map (radians): the angle of the travel direction
    /// from the CRS x axis.
    theta: f64,
}

impl Frame {
    fn new(input: &ReportInput) -> Frame {
        let finite = |p: &[f64; 2]| p[0].is_finite() && p[1].is_finite();
        let path: Vec<[f64; 2]> = input.path.iter().copied().filter(finite).collect();
        let mut pts = path.clone();
        if pts.len() < 2 {
            pts.extend(input.facades.iter().flatten().copied().filter(finite));
            pts.extend(
                input
                    .entrances
                    .iter()
                    .map(|e| [e.centre[0], e.centre[1]])
                    .filter(finite),
            );
        }
        if pts.is_empty() {
            return Frame {
                ox: 0.0,
                oy: 0.0,
                c: 1.0,
                s: 0.0,
                theta: 0.0,
            };
        }
        let n = pts.len() as f64;
        let ox = pts.iter().map(|p| p[0]).sum::<f64>() / n;
        let oy = pts.iter().map(|p| p[1]).sum::<f64>() / n;
        let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
        for p in &pts {
            let (dx, dy) = (p[0] - ox, p[1] - oy);
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
        // Principal axis of the points, turned to point along travel.
        let mut theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        if let (Some(a), Some(b)) = (path.first(), path.last()) {
            if (b[0] - a[0]) * theta.cos() + (b[1] - a[1]) * theta.sin() < 0.0 {
                theta += std::f64::consts::PI;
            }
        }
        Frame {
            ox,
            oy,
            c: theta.cos(),
            s: theta.sin(),
            theta,
        }
    }

    fn uv(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.ox, y - self.oy);
        (dx * self.c + dy * self.s, -dx * self.s + dy * self.c)
    }
}

/// One panel: the along-street range it shows and its scale.
struct Panel {
    u0: f64,
    u1: f64,
    vmax: f64,
    scale: f64,
    w: f64,
    map_h: f64,
}

impl Panel {
    fn xy(&self, (u, v): (f64, f64)) -> (f64, f64) {
        (
            (u - self.u0) * self.scale,
            PAD_PX + (self.vmax - v) * self.scale,
        )
    }
    /// Whether the along range `[a, b]` reaches into the panel (with the
    /// width of a label to spare).
    fn near(&self, a: f64, b: f64) -> bool {
        let pad = 24.0 / self.scale;
        a.max(b) >= self.u0 - pad && a.min(b) <= self.u1 + pad
    }
}

fn seg(h: &mut String, p: &Panel, a: (f64, f64), b: (f64, f64)) {
    let (a, b) = (p.xy(a), p.xy(b));
    h.push('M');
    px(h, a.0);
    h.push(' ');
    px(h, a.1);
    h.push('L');
    px(h, b.0);
    h.push(' ');
    px(h, b.1);
}

/// Appends the overview (panels, legend) to `h`.
pub(crate) fn overview(input: &ReportInput, h: &mut String) {
    let f = Frame::new(input);
    let fin = |x: f64, y: f64| x.is_finite() && y.is_finite();
    let path: Vec<(f64, f64)> = input
        .path
        .iter()
        .filter(|p| fin(p[0], p[1]))
        .map(|p| f.uv(p[0], p[1]))
        .collect();
    let facades: Vec<((f64, f64), (f64, f64))> = input
        .facades
        .iter()
        .filter(|s| fin(s[0][0], s[0][1]) && fin(s[1][0], s[1][1]))
        .map(|s| (f.uv(s[0][0], s[0][1]), f.uv(s[1][0], s[1][1])))
        .collect();
    // Entrances with a position: (index, centre, span ends or None).
    type Placed = (usize, (f64, f64), Option<((f64, f64), (f64, f64))>);
    let placed: Vec<Placed> = input
        .entrances
        .iter()
        .enumerate()
        .filter(|(_, e)| fin(e.centre[0], e.centre[1]))
        .map(|(i, e)| {
            let [a, b] = e.span;
            let span = fin(a[0], a[1]) && fin(b[0], b[1]);
            let span = span.then(|| (f.uv(a[0], a[1]), f.uv(b[0], b[1])));
            (i, f.uv(e.centre[0], e.centre[1]), span)
        })
        .collect();
    let mut all: Vec<(f64, f64)> = path.clone();
    all.extend(facades.iter().flat_map(|s| [s.0, s.1]));
    for (_, c, span) in &placed {
        all.push(*c);
        all.extend(span.iter().flat_map(|s| [s.0, s.1]));
    }
    if all.is_empty() {
        h.push_str("<p class=\"note\">Nothing to draw: no scanner path, façade or entrance position.</p>\n");
        return;
    }
    let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(u, v) in &all {
        umin = umin.min(u);
        umax = umax.max(u);
        vmin = vmin.min(v);
        vmax = vmax.max(v);
    }
    let (umin, umax) = (umin - MARGIN_M, umax + MARGIN_M);
    let (vmin, vmax) = (vmin, vmax.max(vmin + 1.0));
    let n = ((umax - umin) / PANEL_M).ceil().max(1.0) as usize;
    let len = (umax - umin) / n as f64;
    let scale = (PANEL_W / len)
        .min(MAX_PX_PER_M)
        .min((MAX_MAP_H - 2.0 * PAD_PX) / (vmax - vmin));
    // The panel of each placed entrance's marker: exactly one.
    let panel_of = |u: f64| (((u - umin) / len).floor().max(0.0) as usize).min(n - 1);

    let _ = writeln!(
        h,
        "<p class=\"cap\">Plan view ({}), rotated so that the scanner travels from left to right: \
         the left side of the street is at the top. {} panel{} of up to {} m.</p>",
        esc(&input.crs),
        n,
        if n == 1 { "" } else { "s" },
        num(PANEL_M, 0)
    );
    for k in 0..n {
        let p = Panel {
            u0: umin + k as f64 * len,
            u1: umin + (k + 1) as f64 * len,
            vmax,
            scale,
            w: len * scale,
            map_h: (vmax - vmin) * scale + 2.0 * PAD_PX,
        };
        let total_h = p.map_h + STRIP_H;
        let _ = write!(
            h,
            "<svg class=\"map\" viewBox=\"0 0 {w} {th}\" width=\"{w}\" height=\"{th}\" role=\"img\" \
             aria-label=\"street overview, panel {} of {n}\"><rect class=\"bg\" width=\"{w}\" height=\"{mh}\"/>",
            k + 1,
            w = pxs(p.w),
            th = pxs(total_h),
            mh = pxs(p.map_h)
        );
        h.push_str("<path class=\"fc\" d=\"");
        for &(a, b) in facades.iter().filter(|s| p.near(s.0 .0, s.1 .0)) {
            seg(h, &p, a, b);
        }
        h.push_str("\"/>");
        path_runs(&p, &path, h);
        for v in [
            Verdict::Accessible,
            Verdict::Inaccessible,
            Verdict::Undetermined,
        ] {
            let _ = write!(h, "<path class=\"sp v-{}\" d=\"", verdict_style(v).0);
            for (i, _, span) in &placed {
                if let Some((a, b)) = span {
                    if input.entrances[*i].verdict == v && p.near(a.0, b.0) {
                        seg(h, &p, *a, *b);
                    }
                }
            }
            h.push_str("\"/>");
        }
        // Markers left to right; each label takes the first free row.
        let mut mine: Vec<(usize, (f64, f64))> = placed
            .iter()
            .filter(|(_, c, _)| panel_of(c.0) == k)
            .map(|(i, c, _)| (*i, p.xy(*c)))
            .collect();
        mine.sort_by(|a, b| a.1 .0.total_cmp(&b.1 .0).then(a.0.cmp(&b.0)));
        let mut row_end = [[f64::MIN; LABEL_ROWS]; 2];
        for (i, xy) in mine {
            let e = &input.entrances[i];
            let half = (e.id.to_string().len() as f64 * DIGIT_PX + 4.0) / 2.0;
            let ends = &mut row_end[usize::from(e.side == Side::Right)];
            let row = ends.iter().position(|&end| xy.0 - half > end);
            if let Some(r) = row {
                ends[r] = xy.0 + half;
            }
            marker(input, i, xy, row, h);
        }
        strip(&p, &f, k, n, umin, h);
        h.push_str("</svg>\n");
    }
    let missing = input.entrances.len() - placed.len();
    if missing > 0 {
        let _ = writeln!(
            h,
            "<p class=\"note\">{missing} entrance(s) without a position are not on the map.</p>"
        );
    }
    h.push_str(
        "<p class=\"legend\"><span class=\"lg v-acc\">● accessible</span> \
         <span class=\"lg v-ina\">▲ inaccessible</span> \
         <span class=\"lg v-und\">◆ undetermined</span> \
         <span class=\"lg tr\">— scanner path</span> \
         <span class=\"lg fc\">━ façade foot</span> · a coloured bar along the façade is the \
         entrance opening; click a marker for its card.</p>\n",
    );
}

/// The scanner path inside the panel, thinned, as one `<path>`.
fn path_runs(p: &Panel, path: &[(f64, f64)], h: &mut String) {
    h.push_str("<path class=\"tr\" d=\"");
    let mut last: Option<(f64, f64)> = None;
    let mut pending: Option<(f64, f64)> = None;
    for (i, &q) in path.iter().enumerate() {
        let next_in = path.get(i + 1).is_some_and(|n| p.near(n.0, n.0));
        let prev_in = i > 0 && p.near(path[i - 1].0, path[i - 1].0);
        if !(p.near(q.0, q.0) || next_in || prev_in) {
            if let Some(e) = pending.take() {
                line_to(h, e);
            }
            last = None;
            continue;
        }
        let xy = p.xy(q);
        match last {
            None => {
                h.push('M');
                px(h, xy.0);
                h.push(' ');
                px(h, xy.1);
                last = Some(xy);
            }
            Some(l) if (xy.0 - l.0).hypot(xy.1 - l.1) >= PATH_THIN_PX => {
                line_to(h, xy);
                last = Some(xy);
                pending = None;
            }
            Some(_) => pending = Some(xy),
        }
    }
    if let Some(e) = pending {
        line_to(h, e);
    }
    h.push_str("\"/>");
}

fn line_to(h: &mut String, xy: (f64, f64)) {
    h.push('L');
    px(h, xy.0);
    h.push(' ');
    px(h, xy.1);
}

/// An entrance marker: shape and colour by verdict, id label, link.
fn marker(input: &ReportInput, i: usize, (x, y): (f64, f64), row: Option<usize>, h: &mut String) {
    let e = &input.entrances[i];
    let (cls, word, _) = verdict_style(e.verdict);
    let shape = match e.verdict {
        Verdict::Accessible => "<circle r=\"5.5\"/>",
        Verdict::Inaccessible => "<path d=\"M0 -7.5L6.5 4H-6.5Z\"/>",
        Verdict::Undetermined => "<path d=\"M0 -7L7 0L0 7L-7 0Z\"/>",
    };
    // Labels go away from the street: above on the left side (top).
    let label = match row {
        Some(r) => {
            let dy = LABEL_ROW_PX * r as f64;
            let ly = if e.side == Side::Left {
                -10.0 - dy
            } else {
                19.0 + dy
            };
            format!(
                "<text y=\"{}\" text-anchor=\"middle\">{}</text>",
                pxs(ly),
                e.id
            )
        }
        None => String::new(),
    };
    let _ = write!(
        h,
        "<a class=\"mk v-{cls}\" href=\"#entrance-{id}\" data-id=\"{id}\">\
         <g transform=\"translate({x} {y})\">{shape}{label}</g>\
         <title>Entrance {id} ({side}): {word}. {reason}</title></a>",
        id = e.id,
        x = pxs(x),
        y = pxs(y),
        side = side_word(e.side),
        reason = esc(&e.reason)
    );
}

/// The strip under a panel's map: scale bar, along-street range, north.
fn strip(p: &Panel, f: &Frame, k: usize, n: usize, umin: f64, h: &mut String) {
    let y = p.map_h + 12.0;
    let bar_m = nice_step(p.u1 - p.u0, 5.0);
    let bar = bar_m * p.scale;
    let (x0, half) = (12.0, bar / 2.0);
    let _ = write!(
        h,
        "<g class=\"sb\"><rect x=\"{x0}\" y=\"{y}\" width=\"{hw}\" height=\"5\"/>\
         <rect class=\"w\" x=\"{xm}\" y=\"{y}\" width=\"{hw}\" height=\"5\"/>\
         <text x=\"{x0}\" y=\"{ty}\" text-anchor=\"middle\">0</text>\
         <text x=\"{xe}\" y=\"{ty}\" text-anchor=\"middle\">{} m</text></g>",
        num(bar_m, super::text::decimals_for(bar_m)),
        x0 = pxs(x0),
        y = pxs(y),
        hw = pxs(half),
        xm = pxs(x0 + half),
        xe = pxs(x0 + bar),
        ty = pxs(y + 16.0)
    );
    let _ = write!(
        h,
        "<text class=\"rg\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">panel {} of {n} · {}–{} m along the street</text>",
        pxs(p.w / 2.0),
        pxs(y + 12.0),
        k + 1,
        num(p.u0 - umin, 0),
        num(p.u1 - umin, 0)
    );
    // SVG rotates clockwise; north on the map is the CRS +y axis turned by
    // -theta, i.e. the up arrow turned clockwise by theta.
    let _ = write!(
        h,
        "<g class=\"na\" transform=\"translate({} {}) rotate({})\"><path d=\"M0 -16L7 8L0 3L-7 8Z\"/>\
         <text y=\"-19\" text-anchor=\"middle\">N</text></g>",
        pxs(p.w - 24.0),
        pxs(p.map_h + 28.0),
        num(f.theta.to_degrees(), 1)
    );
}
