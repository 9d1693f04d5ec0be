//! umbral's own step detector (method `umbral`, the default).
//!
//! The paper's detector decides per point, from a 25-point neighbourhood,
//! whether the surface is vertical; at ordinary MLS density (500–3,000
//! points/m² on the façade foot, 8 mm noise) that neighbourhood is wider than
//! a 15–65 mm riser is tall, so small risers are not vertical, partly seen
//! risers fragment into groups narrower than a door, and one ground height
//! per 5 m fails on a grade. This detector measures instead what a step *is*:
//! a level offset between two walkable surfaces.
//!
//! # Method
//! 1. **Cross-sections.** The side's ROI points are cut into bins of
//!    `umbral.bin_m` (0.2 m) along the façade; in each bin a point is
//!    `(d, hg)`: distance in front of the local façade and height above the
//!    local ground model of the ROI (so a grade is followed bin by bin).
//! 2. **Level offset across a candidate edge.** Every `scan_step_m` across the
//!    façade, the surface behind (towards the building) and in front of the
//!    candidate edge is measured in a window `window_m` deep, leaving
//!    `gap_m` out around the edge (the riser and its noise; where the scan
//!    ends inside the ROI band, a window may run past the section's last
//!    point by all but `min_surface_extent_m`: a tread hidden but for a
//!    strip is still a surface): the level is
//!    seeded by the window's densest height slice (a tread or the sidewalk;
//!    a door behind a shallow sill puts many points in the window, spread
//!    over their height) and is the mean of the points within
//!    `level_tolerance_m` of it. Averaging tens of points beats both the
//!    point spacing and the 8 mm noise, so a 15 mm offset stands out where no
//!    normal would see it. A window is a *surface* only when its inliers are
//!    a fair share (`min_inlier_share`), spread across the façade by at least
//!    `min_surface_extent_m` (the points of a wall or of a plinth face seen
//!    edge-on do not) and are nearly level (`max_surface_slope`: the foot of
//!    a wall mixed with the ground in front of it is not). A window that
//!    holds fewer than `min_window_points` in its own bin (a sparse scan) is
//!    fitted on the points of the bin and its two neighbours. An upper
//!    window that is no surface is fitted once more on its points at most
//!    `face_cap_m` above the lower level, seeded by their lowest slice and
//!    with inliers within `face_level_tolerance_m`: a door standing on the
//!    tread, or a pedestrian on it, fills the window from the tread up.
//! 3. **Edges** are the local maxima of the offset ≥ `detect_min_m`. An edge
//!    is dropped when a vertical face rises again less than `min_tread_m`
//!    behind it (plinths and baseboards, 5–30 mm proud of the wall, have no
//!    walkable top), and when the offset keeps growing as the windows are
//!    moved apart (a ramp, not a step).
//! 4. **Chains along the façade.** Edges of successive bins are linked when
//!    their position across the street (`link_across_m`; the façade model's
//!    distance less the edge's: the model is piecewise constant and can
//!    follow a door recess over part of a step) and their upper
//!    level (`link_level_m`, from the last edge or along the trend of the
//!    last few: a variable step's top slopes; then also over the same lower
//!    level, above the ground model or at the same absolute height: one
//!    riser has one foot; or, between adjacent bins
//!    over the same lower level, within `link_slope_max` × `bin_m` more, so
//!    that such a chain can start; or, at any distance up to the gap
//!    below, when the two upper levels lie at the same absolute height
//!    within `link_level_m`, the ground model added back: a level tread on
//!    a grade, whose height above the sidewalk changes by the grade along
//!    the façade, 3-5 cm across a pedestrian standing on it) agree,
//!    tolerating `max_gap_m` without an edge (a pedestrian, a bollard in
//!    front). A chain is a riser, a line along the façade: in a chain of
//!    three or more edges each edge is placed at the running median (over
//!    it and two neighbours on each side) of their positions across the
//!    street, since a low riser's offset peaks on a plateau a few
//!    centimetres wide and one bin's edge, above all a partly covered end
//!    bin's, can lie outside the riser band there.
//! 5. **Measures.** Height: the largest running median of `height_run_bins`
//!    offsets (max; the smallest, for the verdict's upper bound, with the
//!    lower median of a two-edge chain) and the median offset; width: the along-façade extent of
//!    its riser points, the riser being followed point by point into the
//!    `end_follow_bins` bins beyond the chain's end bins (a bin only partly
//!    covered by the step often fails the surface tests, more so at low
//!    density, and beside a flush step's jamb the three-bin fit window of
//!    the next bin in holds the wall too) while the gaps stay within
//!    `end_gap_factor` times the riser's measured mean point spacing and
//!    until a wall rises above the tread on the riser line, and never
//!    beyond the open ground behind the riser line (sidewalk points in the
//!    upper window, where a protruding step's body stands: beside its end
//!    the sidewalk runs on behind the riser line, whose points near the
//!    ground pass the riser test; "behind" the nearer to the façade of the
//!    end edge's and the chain's median riser plane, since a partly covered
//!    end bin can place its edge centimetres in front of the riser; riser
//!    points lie at most the noise beyond it, in the riser
//!    plane's scale or, on a riser too low to measure it, the sidewalk's;
//!    no new parameter, the windows' and the noise scales' own); riser
//!    points:
//!    of the band within `riser_halfwidth_m` of the edge and between the two
//!    levels (widened by `riser_level_margin_m` only on the side where the
//!    other level does not continue), those within `riser_max_sigma` of
//!    the plane that came from the riser: where the trajectory is the
//!    scanner's timed path, those whose line along their beam (range noise
//!    moves a point along it only) crosses the riser plane between the two
//!    levels (`beam_riser_test`: the profile falls towards the street, the
//!    beam rises towards it, so they meet once); otherwise those nearer,
//!    in units of each surface's measured noise, to the riser plane than
//!    to either level (in the bins beyond the chain's ends, within the
//!    extent the following found, by the end edge's plane and levels: the
//!    following itself takes only the points above `end_min_rise_share`
//!    of the step, which leaves the riser's foot there); plus the end faces of
//!    protruding steps (found where their candidates, between the ground's
//!    and the tread's noise, gather most densely within the riser plane's
//!    noise along the façade, within `end_face_search_m` of the riser's end;
//!    their points reach `end_face_m` into the step but outwards only that
//!    noise, since beyond a face stand the wall, a plinth, the sidewalk; kept
//!    when they rise over `end_face_min_span_share` of the step; a step with an end
//!    face found is as wide as from that face, which the riser's corner
//!    points can fall a few centimetres short of or run beyond, and keeps
//!    no riser point beyond it by more than the riser plane's noise). An end without a face
//!    lies beyond the riser's last point: by half the length-biased gap
//!    between its points along the façade (the sampling's expected
//!    shortfall), or at the wall point that stopped the following (the
//!    jamb's points lie at the end or, by their noise, a few millimetres
//!    inside it; the riser's last point a sampling gap short of it);
//!    only for risers sampled finely enough (`shortfall_min_points`,
//!    `shortfall_max_share`), otherwise the width is the points' extent;
//!    never beyond the open ground.
//! 6. **Verdict** under the profile: a riser whose bottom is within
//!    `ground_proximity_m` of the local ground, or which sits on the tread of
//!    such a riser (a stair: `stair_link_m`), with height in
//!    `[min_height_m, max_height_m + height_tolerance_m]` (some part of it: on a grade a level
//!    tread makes the riser's height change along its width) and width ≥ `min_width_m` is a barrier
//!    (label 5); lower than the minimum: a level change (4); narrower: 7,
//!    unless it is the next riser of a barrier's stair, both at least
//!    `stair_min_riser_m` high (a stair riser seen only in part: then 5),
//!    or it stands in a door opening at least `min_width_m` wide that it
//!    and the opening's other risers of barrier height leave with no run
//!    that wide free of them (the door's threshold: a fading riser on a
//!    grade, a step partly hidden; then 5 and listed; [`door_thresholds`]);
//!    higher than the maximum (a shop-window base, a wall) or away from the
//!    ground: not a step (its points keep label 3, vertical).

mod edges;
mod risers;

use crate::config::{StepRules, UmbralParams};
use crate::model::{label, Step, Stretch};
use crate::roi::{percentile, LocalFrame, SideRoi};
use crate::steps::{base_labels, touches_border, SideDetection};
use edges::{densest_centre, section_edges, Wide};
use risers::{
    bins_beyond, chain_scales, end_shortfall, extend_ends, is_riser, open_ground, running_median,
    Chain,
};

/// Whether edge `e` continues edge `l` of the adjacent bin as the riser of
/// a tread whose top slopes along the façade (`umbral.link_slope_max`): the
/// same lower level (the sidewalk at the riser's foot) and an upper level
/// changed by no more than that slope over one bin, beyond `link_level_m`.
fn sloping_top(l: &edges::Edge, e: &edges::Edge, up: &UmbralParams) -> bool {
    e.bin == l.bin + 1
        && (l.lower - e.lower).abs() <= up.link_level_m
        && (l.upper - e.upper).abs() <= up.link_level_m + up.link_slope_max * up.bin_m
}

/// Whether edge `e` continues edge `l` (of an earlier bin, possibly across
/// a gap) as the riser of a level tread on a grade: the same lower level
/// (the sidewalk, in height above the ground model) and upper levels at the
/// same absolute height within `link_level_m`, the ground model's height
/// `ground_of_bin` added back. Heights above the ground model follow the
/// grade; a level tread or landing does not, so its offset from the
/// sidewalk changes by the grade times the distance along the façade: 6 %
/// over a 0.6 m gap (a pedestrian standing on the tread) is 3.6 cm, more
/// than `link_level_m`, and the chain's own trend ([`Chain::upper_at`])
/// needs two linked edges first.
fn level_tread(
    l: &edges::Edge,
    e: &edges::Edge,
    ground_of_bin: &impl Fn(usize) -> f64,
    up: &UmbralParams,
) -> bool {
    (l.lower - e.lower).abs() <= up.link_level_m
        && same_absolute(l.upper, l.bin, e.upper, e.bin, ground_of_bin, up)
}

/// Whether heights above the ground model `hl` (at bin `bl`) and `he` (at
/// bin `be`) lie at the same absolute height, the model's added back,
/// within `link_level_m`.
fn same_absolute(
    hl: f64,
    bl: usize,
    he: f64,
    be: usize,
    ground_of_bin: &impl Fn(usize) -> f64,
    up: &UmbralParams,
) -> bool {
    (hl + ground_of_bin(bl) - he - ground_of_bin(be)).abs() <= up.link_level_m
}

/// Whether edges `l` and `e` stand on the same lower level, within
/// `link_level_m`: as heights above the ground model (a step's foot on the
/// sidewalk, which the model follows up a grade) or as absolute heights, the
/// model's added back (a level tread in front of a stair's next riser, on a
/// sloped street). The foot of one riser is one surface; an edge whose
/// lower level jumps is another riser, or the lateral face of a ramp or a
/// step seen across a cross-section, which linked to a ramp's pseudo-edges
/// and made a false entrance (docs/accuracy.md, "Round 14"). Except between
/// two edges both at least `stair_min_riser_m` high: a stair's riser whose
/// tread in front is hidden in part (a parked car) stands there on the
/// next surface seen below, and is still one riser.
fn same_foot(
    l: &edges::Edge,
    e: &edges::Edge,
    ground_of_bin: &impl Fn(usize) -> f64,
    up: &UmbralParams,
) -> bool {
    (l.lower - e.lower).abs() <= up.link_level_m
        || same_absolute(l.lower, l.bin, e.lower, e.bin, ground_of_bin, up)
        || l.delta().min(e.delta()) >= up.stair_min_riser_m
}

/// What a chain's height rests on: its bins' offsets and their standard
/// errors (see [`crate::model::StepEvidence`]).
fn chain_evidence(c: &Chain, up: &UmbralParams) -> crate::model::StepEvidence {
    let se: Vec<f64> = c.edges.iter().map(|e| e.delta_se(up.min_noise_m)).collect();
    let mut tmp = se.clone();
    let bin_se_m = percentile(&mut tmp, 50.0);
    let (mut wsum, mut strong) = (0.0, 0u32);
    for (e, &s) in c.edges.iter().zip(&se) {
        wsum += 1.0 / (s * s);
        if e.delta() >= up.evidence_z * s {
            strong += 1;
        }
    }
    let sum = |f: fn(&edges::Edge) -> u32| c.edges.iter().map(f).fold(0u32, u32::saturating_add);
    crate::model::StepEvidence {
        bins: u32::try_from(c.edges.len()).unwrap_or(u32::MAX),
        wide_bins: sum(|e| u32::from(e.wide)),
        support_lower: sum(|e| e.n_lower),
        support_upper: sum(|e| e.n_upper),
        bin_se_m,
        height_se_m: 1.0 / wsum.sqrt(),
        strong_bins: strong,
        upper_slope: {
            tmp.clear();
            tmp.extend(c.edges.iter().map(|e| e.slope_upper));
            percentile(&mut tmp, 50.0)
        },
        lower_slope: {
            tmp.clear();
            tmp.extend(c.edges.iter().map(|e| e.slope_lower));
            percentile(&mut tmp, 50.0)
        },
        lower_rise_m: {
            tmp.clear();
            tmp.extend(c.edges.iter().map(edges::Edge::lower_rise));
            percentile(&mut tmp, 50.0)
        },
    }
}

/// The door openings of one side, for the verdict on steps narrower than
/// a door ([`door_thresholds`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Doors<'a> {
    /// Openings along the stretch frame, `(a0, a1)`
    /// ([`crate::entrance::find::door_openings`]).
    pub spans: &'a [(f64, f64)],
    /// Share of a riser's extent an opening must hold for the riser to
    /// stand in it (`entrances.riser_overlap_share`).
    pub overlap_share: f64,
}

/// [`detect`] with the side's door openings found as `umbral diagnose`
/// finds them (`local` must be `LocalCoords::of(stretch)`).
pub fn detect_with_doors(
    stretch: &Stretch,
    local: &crate::roi::LocalCoords,
    roi: &SideRoi,
    cfg: &crate::config::PipelineConfig,
    rules: &StepRules,
) -> SideDetection {
    let open = crate::entrance::find::door_openings(local, roi, &cfg.entrances);
    detect_at_openings(stretch, roi, cfg, rules, &open)
}

/// [`detect`] with the side's door openings `open`
/// ([`crate::entrance::find::door_openings`]).
pub fn detect_at_openings(
    stretch: &Stretch,
    roi: &SideRoi,
    cfg: &crate::config::PipelineConfig,
    rules: &StepRules,
    open: &[crate::entrance::find::Opening],
) -> SideDetection {
    let spans: Vec<(f64, f64)> = open.iter().map(|o| (o.0, o.1)).collect();
    let doors = Doors {
        spans: &spans,
        overlap_share: cfg.entrances.riser_overlap_share,
    };
    detect(stretch, roi, &cfg.umbral, rules, doors)
}

/// Runs umbral's detector on one side's ROI.
pub fn detect(
    stretch: &Stretch,
    roi: &SideRoi,
    up: &UmbralParams,
    rules: &StepRules,
    doors: Doors<'_>,
) -> SideDetection {
    let mut labels = base_labels(roi);
    let n = roi.len();
    let Some(model) = &roi.model else {
        return SideDetection {
            labels,
            ..Default::default()
        };
    };
    if n == 0 {
        return SideDetection {
            labels,
            ..Default::default()
        };
    }
    let a0 = roi.a.iter().copied().fold(f64::INFINITY, f64::min);
    let a1 = roi.a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let nb = ((a1 - a0) / up.bin_m) as usize + 1;
    let bin_of = |a: f64| (((a - a0) / up.bin_m) as usize).min(nb - 1);
    // Points by bin, each bin sorted by d.
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_unstable_by(|&i, &j| {
        let (i, j) = (i as usize, j as usize);
        bin_of(roi.a[i])
            .cmp(&bin_of(roi.a[j]))
            .then(roi.d[i].total_cmp(&roi.d[j]))
    });
    let sec: Vec<(f64, f64, u32)> = order
        .iter()
        .map(|&k| (roi.d[k as usize], roi.hg[k as usize], k))
        .collect();
    let mut start = vec![0usize; nb + 1];
    for &k in &order {
        start[bin_of(roi.a[k as usize]) + 1] += 1;
    }
    for b in 0..nb {
        start[b + 1] += start[b];
    }
    let mut hs = Vec::new();
    let mut edges = Vec::new();
    // Each bin's section with its two neighbours, for windows too sparse
    // to fit in the bin alone (see `edges::section_edges`).
    let band = roi
        .d
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &d| {
            (lo.min(d), hi.max(d))
        });
    let mut wide_buf: Vec<(f64, f64, u32)> = Vec::new();
    let mut kept: Vec<(f64, f64, u32)> = Vec::new();
    for b in 0..nb {
        let mut wide = Wide::new(
            &sec[start[b.saturating_sub(1)]..start[(b + 2).min(nb)]],
            &mut wide_buf,
        );
        section_edges(
            b,
            &sec[start[b]..start[b + 1]],
            band,
            &mut wide,
            up,
            (&mut hs, &mut kept),
            &mut edges,
        );
    }
    // Chains along the façade.
    let gap_bins = (up.max_gap_m / up.bin_m).round() as usize;
    let ground_of_bin = |b: usize| model.ground_at(a0 + (b as f64 + 0.5) * up.bin_m);
    // An edge's position across the street (the façade model's distance
    // less the edge's distance in front of it): the façade model is
    // piecewise constant and follows a door recess where the door fills
    // most of its median window (at a stretch's end, where that window is
    // cut short), so a riser's `d` jumps by the recess there while the
    // riser itself runs straight on.
    let across = |e: &edges::Edge| model.facade_at(a0 + (e.bin as f64 + 0.5) * up.bin_m) - e.d;
    let mut chains: Vec<Chain> = Vec::new();
    let mut e_i = 0;
    while e_i < edges.len() {
        let b = edges[e_i].bin;
        let mut e_j = e_i;
        while e_j < edges.len() && edges[e_j].bin == b {
            e_j += 1;
        }
        let mut taken: Vec<usize> = Vec::new();
        for e in &edges[e_i..e_j] {
            let best = chains
                .iter()
                .enumerate()
                .filter(|(ci, c)| {
                    let l = c.edges.last().expect("non-empty chain");
                    !taken.contains(ci)
                        && l.bin < b
                        && b - l.bin <= gap_bins + 1
                        && (across(l) - across(e)).abs() <= up.link_across_m
                        && ((((l.upper - e.upper).abs() <= up.link_level_m
                            || (c.upper_at(b) - e.upper).abs() <= up.link_level_m)
                            && same_foot(l, e, &ground_of_bin, up))
                            || sloping_top(l, e, up)
                            || level_tread(l, e, &ground_of_bin, up))
                })
                .min_by(|x, y| {
                    let dx = (x.1.edges.last().map_or(0.0, across) - across(e)).abs();
                    let dy = (y.1.edges.last().map_or(0.0, across) - across(e)).abs();
                    dx.total_cmp(&dy)
                })
                .map(|(ci, _)| ci);
            match best {
                Some(ci) => {
                    chains[ci].edges.push(*e);
                    taken.push(ci);
                }
                None => {
                    taken.push(chains.len());
                    chains.push(Chain { edges: vec![*e] });
                }
            }
        }
        e_i = e_j;
    }
    chains.retain(|c| c.edges.len() >= up.min_bins);
    // A riser is a line along the façade, but one bin's edge lies where
    // the offset of its two windows peaks, and on a low riser that peak is
    // a plateau a few centimetres wide (the windows leave `gap_m` out
    // around the edge, and the tread or the sidewalk fill them alike over
    // it): a chain's end bin, only partly covered by the step, put its edge
    // 4 cm in front of a 30 mm flush riser, outside the riser band
    // (`riser_halfwidth_m`), and the step lost that bin's riser points. So
    // each edge of a chain of three or more lies at the median position
    // across the street of it and its two neighbours on each side (two on
    // the one side at a chain's end); the position is the façade model's
    // distance less the edge's, as for the linking above.
    for c in chains.iter_mut().filter(|c| c.edges.len() >= 3) {
        let xs: Vec<f64> = c.edges.iter().map(&across).collect();
        for (e, x) in c.edges.iter_mut().zip(running_median(&xs)) {
            e.d = model.facade_at(a0 + (e.bin as f64 + 0.5) * up.bin_m) - x;
        }
    }

    // Measures and riser points of each chain.
    struct Riser {
        points: Vec<usize>,
        hmax: f64,
        hlow: f64,
        hmed: f64,
        lower: f64,
        upper: f64,
        d: f64,
        amin: f64,
        amax: f64,
        near: bool,
        /// Levels (lower, upper) of the chain's first and last edge.
        ends: [(f64, f64); 2],
        /// Noise scale of the lower level.
        s_lower: f64,
        /// Noise scale of the riser plane (across the façade).
        s_riser: f64,
        /// Noise scale of the upper level.
        s_upper: f64,
        /// Expected distance from each end's last point to the riser's
        /// true end ([`end_shortfall`]).
        shortfall: f64,
        /// Whether an end face fixed the riser's (start, end).
        faced: [bool; 2],
        /// Per end, the wall point that stopped the riser following.
        wall_at: [Option<f64>; 2],
        /// Per end, where the open ground behind the riser line begins
        /// ([`open_ground`]; infinite where it is not seen).
        open: [f64; 2],
        evidence: crate::model::StepEvidence,
    }
    // The slope of the scanner's beam through ROI point `k` in the
    // cross-section (`umbral.beam_riser_test`): the scanner is on the
    // trajectory, at the frame's origin and along its chord (which climbs
    // with the street's grade), so the beam rises by the scanner's height
    // above the point over their distance across the street (`x`; `d` is
    // the façade's `x` less the point's). Only where it descends towards
    // the point (one above the scanner keeps the nearest-surface test),
    // and only where the trajectory is the scanner's timed path: a street
    // axis without time (`umbral axis`, `--traj-no-time`) is a plan line at
    // a nominal height, which says where no beam came from.
    let grade = {
        let v = stretch.frame.v;
        let run = v[0].hypot(v[1]);
        if run > 1e-9 {
            v[2] / run
        } else {
            0.0
        }
    };
    let beam = |k: usize| -> Option<f64> {
        if !up.beam_riser_test || stretch.frame.t_enter.is_none() || roi.x[k] <= 0.0 {
            return None;
        }
        let t = (grade * roi.a[k] - roi.h[k]) / roi.x[k];
        (t.is_finite() && t > 0.0).then_some(t)
    };
    let mut risers: Vec<Riser> = Vec::new();
    for c in &chains {
        let deltas: Vec<f64> = c.edges.iter().map(|e| e.delta()).collect();
        let r = up.height_run_bins.clamp(1, deltas.len());
        let (mut hmax, mut hlow) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut tmp = Vec::new();
        for w in deltas.windows(r) {
            tmp.clear();
            tmp.extend_from_slice(w);
            tmp.sort_unstable_by(f64::total_cmp);
            // The upper median for the highest part, the lower for the
            // lowest (they differ only for a chain of two edges, whose
            // window holds both: on a grade a level tread's riser is
            // higher at one end than at the other).
            hmax = hmax.max(tmp[tmp.len() / 2]);
            hlow = hlow.min(tmp[(tmp.len() - 1) / 2]);
        }
        tmp.clear();
        tmp.extend_from_slice(&deltas);
        let hmed = percentile(&mut tmp, 50.0);
        tmp.clear();
        tmp.extend(c.edges.iter().map(|e| e.lower));
        let lower = percentile(&mut tmp, 50.0);
        tmp.clear();
        tmp.extend(c.edges.iter().map(|e| e.upper));
        let upper = percentile(&mut tmp, 50.0);
        tmp.clear();
        tmp.extend(c.edges.iter().map(|e| e.d));
        let dmed = percentile(&mut tmp, 50.0);
        // Riser point candidates, bin by bin (inside gaps the edge is
        // interpolated): within the band around the edge and between the
        // levels, widened only on the side where the other level does not
        // continue (behind the edge the tread, in front of it the ground go
        // on at their own level).
        let m = up.riser_level_margin_m;
        let in_band = |p: &(f64, f64, u32), d: f64, lo: f64, hi: f64| {
            let (lo_m, hi_m) = if p.0 < d { (m, 0.0) } else { (0.0, m) };
            (p.0 - d).abs() <= up.riser_halfwidth_m && p.1 >= lo - lo_m && p.1 <= hi + hi_m
        };
        let mut cands: Vec<(usize, f64, f64, f64, f64, f64)> = Vec::new();
        for w in 0..c.edges.len() {
            let e = c.edges[w];
            let next = c.edges.get(w + 1).copied();
            let last_bin = next.map_or(e.bin, |x| x.bin - 1);
            for b in e.bin..=last_bin {
                let t = match next {
                    Some(x) => (b - e.bin) as f64 / (x.bin - e.bin) as f64,
                    None => 0.0,
                };
                let lerp = |p: f64, q: f64| p + (q - p) * t;
                let nx = next.unwrap_or(e);
                let (d, lo, hi) = (
                    lerp(e.d, nx.d),
                    lerp(e.lower, nx.lower),
                    lerp(e.upper, nx.upper),
                );
                for p in &sec[start[b]..start[b + 1]] {
                    if in_band(p, d, lo, hi) {
                        cands.push((p.2 as usize, p.0, p.1, d, lo, hi));
                    }
                }
            }
        }
        let sc = chain_scales(c, &cands, up);
        let mut points: Vec<usize> = cands
            .iter()
            .filter(|q| is_riser(q.1, q.2, q.3, q.4, q.5, &sc, up, beam(q.0)))
            .map(|q| q.0)
            .collect();
        if points.is_empty() {
            continue;
        }
        let (s_lower, s_riser, s_upper) = (sc.lower, sc.riser, sc.upper);
        let evidence = chain_evidence(c, up);
        let followed = extend_ends(c, &mut points, &sec, &start, roi, up);
        // Beyond the open ground behind the riser line no step stands: the
        // riser line crosses the sidewalk there, whose points near the
        // ground pass the nearest-surface test as often as the riser's foot
        // does (low protruding steps came out ~11 cm too wide).
        let inner = (
            a0 + (c.edges[0].bin + 1) as f64 * up.bin_m,
            a0 + c.edges[c.edges.len() - 1].bin as f64 * up.bin_m,
        );
        // (The sidewalk is seen up to a protruding step's end face: its
        // last points there lie at the face within the noise, as the
        // riser's corner points do; `riser_max_sigma` noise scales: the
        // riser plane's, or, on a riser too low for its own scale to be
        // measured, the sidewalk's, whose points the open ground is: the
        // band's default riser scale is no noise measure, and on 15-30 mm
        // steps it let the riser line run 2.5 cm past each end.)
        let open = open_ground(c, dmed, &sc, &sec, &start, roi, inner, up);
        let tight = up.riser_max_sigma * if sc.riser_measured { s_riser } else { s_lower };
        let (o0, o1) = (
            open[0].map_or(f64::NEG_INFINITY, |o| o - tight),
            open[1].map_or(f64::INFINITY, |o| o + tight),
        );
        points.retain(|&k| roi.a[k] > o0 && roi.a[k] < o1);
        if points.is_empty() {
            continue;
        }
        let mut along: Vec<f64> = points.iter().map(|&k| roi.a[k]).collect();
        along.sort_unstable_by(f64::total_cmp);
        let (amin, amax) = (along[0], along[along.len() - 1]);
        let shortfall = if along.len() >= up.shortfall_min_points {
            let s = end_shortfall(&along, followed.max_gap);
            if 2.0 * s <= up.shortfall_max_share * (amax - amin) {
                s
            } else {
                0.0
            }
        } else {
            0.0
        };
        // The bins beyond the chain's ends, within the riser's extent: the
        // following took there only the points above `end_min_rise_share`
        // of the step (enough to say how far the riser runs), so the
        // riser's foot is told from the sidewalk there as in the chain's
        // own bins, by the end edge's levels and plane and the chain's
        // scales.
        let nb = start.len() - 1;
        let last = c.edges[c.edges.len() - 1];
        let beyond = [
            (c.edges[0], bins_beyond(c.edges[0].bin, true, nb, up)),
            (last, bins_beyond(last.bin, false, nb, up)),
        ];
        let mut foot = Vec::new();
        for (e, bins) in beyond {
            let Some((b0, b1)) = bins else { continue };
            for p in &sec[start[b0]..start[b1 + 1]] {
                let k = p.2 as usize;
                if roi.a[k] >= amin
                    && roi.a[k] <= amax
                    && in_band(p, e.d, e.lower, e.upper)
                    && is_riser(p.0, p.1, e.d, e.lower, e.upper, &sc, up, beam(k))
                    && !points.contains(&k)
                {
                    foot.push(k);
                }
            }
        }
        points.extend(foot);
        risers.push(Riser {
            points,
            hmax,
            hlow,
            hmed,
            lower,
            upper,
            d: dmed,
            amin,
            amax,
            near: lower <= rules.ground_proximity_m,
            s_lower,
            s_riser,
            s_upper,
            shortfall,
            faced: [false; 2],
            wall_at: followed.wall_at,
            open: [o0, o1],
            evidence,
            ends: [
                (c.edges[0].lower, c.edges[0].upper),
                (
                    c.edges[c.edges.len() - 1].lower,
                    c.edges[c.edges.len() - 1].upper,
                ),
            ],
        });
    }
    // Stairs: a riser standing on the tread of a near-ground riser in front
    // of it is part of the same entrance.
    let mut by_lower: Vec<usize> = (0..risers.len()).collect();
    by_lower.sort_by(|&i, &j| risers[i].lower.total_cmp(&risers[j].lower));
    for (pos, &j) in by_lower.iter().enumerate() {
        if risers[j].near {
            continue;
        }
        let linked = by_lower[..pos].iter().any(|&i| {
            let (ri, rj) = (&risers[i], &risers[j]);
            ri.near
                && ri.hmax >= rules.min_height_m
                && ri.hlow <= rules.max_height_m + up.height_tolerance_m
                && (rj.lower - ri.upper).abs() <= up.stair_link_m
                && rj.d < ri.d
                && rj.amin < ri.amax
                && ri.amin < rj.amax
        });
        if linked {
            risers[j].near = true;
        }
    }

    // End faces: the vertical sides of a protruding step or stair, at the
    // ends of its risers, between the façade and the riser, from the ground
    // to the riser's top, both as measured at that end (on a grade the
    // ground model's height of a level tread changes along the façade).
    for r in risers.iter_mut() {
        if !r.near || r.upper - r.lower < 2.0 * up.riser_level_margin_m {
            continue;
        }
        let mut extra = Vec::new();
        let mut faces = [r.amin, r.amax];
        for (end, (a_end, (lo, hi))) in [(r.amin, r.ends[0]), (r.amax, r.ends[1])]
            .into_iter()
            .enumerate()
        {
            // Face candidates near the riser's end; the face itself is
            // where they gather along the façade (the riser's measured end
            // can fall a few centimetres short of it).
            let reach = up.end_face_search_m.max(up.end_face_m);
            // Above the ground's noise, not only a fixed margin: the
            // sidewalk beside a step's end is no face.
            let floor = up.riser_level_margin_m.max(up.riser_max_sigma * r.s_lower);
            // ... and below the tread's, by the same rule: a face reaches up
            // to its tread, whose own points lie within its noise.
            let ceil = up.riser_max_sigma * r.s_upper;
            let b0 = bin_of(a_end - reach);
            let b1 = bin_of(a_end + reach);
            let cand: Vec<usize> = sec[start[b0]..start[b1 + 1]]
                .iter()
                .filter(|p| {
                    (roi.a[p.2 as usize] - a_end).abs() <= reach
                        && p.0 >= up.riser_halfwidth_m
                        && p.0 < r.d - up.riser_halfwidth_m
                        && p.1 > lo.min(0.0) + floor
                        && p.1 < hi - ceil
                })
                .map(|p| p.2 as usize)
                .collect();
            let mut on: Vec<f64> = cand
                .iter()
                .filter(|&&k| roi.d[k] >= up.riser_halfwidth_m)
                .map(|&k| roi.a[k])
                .collect();
            // A face is a plane across the façade: its points gather along
            // the façade within the noise of a plane (as the riser's own,
            // `riser_max_sigma` of its scale), where the wall beside the
            // step and the sidewalk spread. The face's position is the
            // densest such slice; its points run from there into the step
            // by `end_face_m` (inside a solid step nothing else is seen)
            // but outwards only by that noise: beyond the face lie the
            // wall, the plinth and the sidewalk beside the step.
            let tight = up.riser_max_sigma * r.s_riser;
            let a_face = densest_centre(&mut on, tight)
                .filter(|&(_, n)| n >= up.min_window_points)
                .map_or(a_end, |(a, _)| a);
            let outward = if end == 0 { -1.0 } else { 1.0 };
            let face: Vec<usize> = cand
                .into_iter()
                .filter(|&k| {
                    let x = outward * (roi.a[k] - a_face);
                    x <= tight && x >= -up.end_face_m
                })
                .collect();
            // A face rises: its points spread over a good part of the step's
            // height (stray points above the ground's noise do not).
            let mut hs: Vec<f64> = face.iter().map(|&k| roi.hg[k]).collect();
            if hs.len() >= up.min_window_points
                && percentile(&mut hs, 90.0) - percentile(&mut hs, 10.0)
                    >= up.end_face_min_span_share * (hi - lo)
            {
                extra.extend(face);
                faces[end] = a_face;
                r.faced[end] = true;
            }
        }
        // The step ends at its end faces: its width runs from face to face
        // (the riser's own points near a corner are ambiguous and can stop
        // a few centimetres short of it, enough to fail a door's width), and
        // no riser point lies beyond a face by more than the riser plane's
        // noise: there the riser line crosses the sidewalk beside the step,
        // whose points near the ground pass the nearest-surface test.
        let tight = up.riser_max_sigma * r.s_riser;
        if r.faced[0] {
            r.points.retain(|&k| roi.a[k] >= faces[0] - tight);
            r.amin = faces[0];
        }
        if r.faced[1] {
            r.points.retain(|&k| roi.a[k] <= faces[1] + tight);
            r.amax = faces[1];
        }
        r.points.extend(extra);
        r.points.sort_unstable();
        r.points.dedup();
    }
    // Elsewhere the riser's last points are not its ends: sampling leaves
    // the true end beyond them. Where the following stopped at a wall
    // point (a flush riser running into the coplanar wall beside the
    // door), the end is that wall point: the wall and the door's reveal
    // stand at or beyond the end, and a reveal seen obliquely puts a few of
    // its points millimetres inside it by their range noise (the first of
    // them stops the following, and the riser's points beyond it are not
    // taken), while the riser's last point lies a sampling gap short
    // (midway between the two, flush door steps came out 1-2.5 cm narrow,
    // docs/accuracy.md, Round 11). Where it stopped for want of riser points,
    // the end lies on average `shortfall` beyond the last one. Taking the
    // extent of the points alone made free ends too short (a 0.82 m door
    // step measured under 0.8 m and failed the paper's 0.8 m).
    for r in risers.iter_mut().filter(|r| r.shortfall > 0.0) {
        let hard = |(lo, hi): (f64, f64)| hi - lo >= up.shortfall_min_end_share * r.hmed;
        // Nor beyond the open ground behind the riser line.
        if !r.faced[0] && hard(r.ends[0]) {
            r.amin = match r.wall_at[0] {
                Some(w) if w < r.amin => w,
                _ => r.amin - r.shortfall,
            }
            .max(r.open[0]);
        }
        if !r.faced[1] && hard(r.ends[1]) {
            r.amax = match r.wall_at[1] {
                Some(w) if w > r.amax => w,
                _ => r.amax + r.shortfall,
            }
            .min(r.open[1]);
        }
    }

    let fr = LocalFrame::of(stretch);
    let pts = &stretch.points;
    let mut codes: Vec<u8> = risers
        .iter()
        .map(|r| {
            if r.hlow > rules.max_height_m + up.height_tolerance_m || !r.near {
                label::ROI_VERTICAL
            } else if r.hmax < rules.min_height_m {
                label::LEVEL_CHANGE
            } else if r.amax - r.amin < rules.min_width_m {
                label::NARROW_STEP
            } else {
                label::BARRIER_STEP
            }
        })
        .collect();
    let mut own = codes.clone();
    let geom: Vec<[f64; 6]> = risers
        .iter()
        .map(|r| [r.amin, r.amax, r.d, r.lower, r.upper, r.hmed])
        .collect();
    stair_of_barrier(&geom, &mut codes, up);
    // A step narrower than a door that leaves the door no step-free
    // passage is the door's threshold: a barrier, and listed as a step.
    // Extents along the façade and positions across the street (the
    // façade model's distance less the riser's, as for the chains).
    let extents: Vec<(f64, f64, f64)> = risers
        .iter()
        .map(|r| {
            let mid = 0.5 * (r.amin + r.amax);
            (r.amin, r.amax, model.facade_at(mid) - r.d)
        })
        .collect();
    // Only a narrow riser of barrier height all along (its lowest running
    // median) blocks its whole extent; one high bin beside a low one (a
    // ramp's side seen across a section) does not.
    let mut blocking = codes.clone();
    for (c, r) in blocking.iter_mut().zip(&risers) {
        if *c == label::NARROW_STEP && r.hlow < rules.min_height_m {
            *c = label::LEVEL_CHANGE;
        }
    }
    let mut door_of: Vec<Option<f64>> = vec![None; risers.len()];
    for (i, w) in door_thresholds(
        &extents,
        &blocking,
        doors,
        rules.min_width_m,
        up.link_across_m,
    ) {
        codes[i] = label::BARRIER_STEP;
        own[i] = label::BARRIER_STEP;
        door_of[i] = Some(w);
    }
    let mut steps = Vec::new();
    let mut vertical = 0usize;
    for (((r, &code), &own), &door) in risers.iter().zip(&codes).zip(&own).zip(&door_of) {
        vertical += r.points.len();
        let width = r.amax - r.amin;
        for &k in &r.points {
            labels[k] = code;
        }
        let barrier = code == label::BARRIER_STEP;
        // A stair's riser seen in part is labelled with its stair but not
        // listed as a step of its own: its measured width is not the
        // stair's, and the stair is listed by its wide riser.
        let report = (barrier && own == label::BARRIER_STEP)
            || (code == label::NARROW_STEP
                && touches_border(r.amin, r.amax, roi.owned_a, up.border_margin_m));
        let owns = r
            .points
            .iter()
            .any(|&k| (roi.idx[k] as usize) < stretch.owned);
        if !report || !owns {
            continue;
        }
        let sign = if roi.report.side == crate::model::Side::Left {
            1.0
        } else {
            -1.0
        };
        let amid = 0.5 * (r.amin + r.amax);
        let gz = model.ground_at(amid) + fr.origin[2];
        let end = |a: f64| {
            let x = model.facade_at(a) - r.d;
            let mut p = fr.world(a, sign * x, 0.0);
            p[2] = model.ground_at(a) + fr.origin[2] + r.lower;
            p
        };
        steps.push(Step {
            stretch: stretch.frame.index,
            side: roi.report.side,
            height_max_m: r.hmax,
            height_median_m: r.hmed,
            width_m: width,
            edge: [end(r.amin), end(r.amax)],
            ground_z: gz,
            point_ids: r
                .points
                .iter()
                .map(|&k| pts.id[roi.idx[k] as usize])
                .collect(),
            barrier,
            evidence: r.evidence,
            door_width_m: door,
        });
        let _ = r.upper;
    }
    SideDetection {
        labels,
        steps,
        vertical_points: vertical,
    }
}

/// The narrow risers (label 7 in `codes`) that stand in a door opening
/// and leave it no step-free passage, each with the width of its opening
/// (the widest, if it stands in two).
///
/// A riser stands in an opening when the opening holds `overlap_share` of
/// its extent along the façade. Where the opening's risers of barrier
/// height (labels 5 and 7; the caller gives, as another label, the narrow
/// ones not of that height all along) leave no run of it at least
/// `min_width` wide free of them, its narrow risers are the door's
/// threshold: a barrier, however narrow each is. On a grade a level
/// tread's riser fades out along the door (its height changes by the grade
/// across the width, and the part above the smallest barrier height is
/// narrower than the door); a car or a pedestrian hides part of a step;
/// the rest of the door is then either a riser lower than a barrier or
/// hidden, and in neither case a passage that was seen.
///
/// A door its barrier risers (label 5) already close takes only the narrow
/// pieces of those risers (on one's line across the street within
/// `line_m`: the same riser seen past a pedestrian); a mat or a grating on
/// the sidewalk in front of a barrier step stays narrow. Openings narrower
/// than `min_width` are no door a wheelchair passes, and are left alone: a
/// step narrower than the minimum passage in front of a narrow door is no
/// entrance's barrier (the paper's 800 mm rule). `extents` are the risers'
/// `(amin, amax, across)`, `across` their position across the street.
fn door_thresholds(
    extents: &[(f64, f64, f64)],
    codes: &[u8],
    doors: Doors<'_>,
    min_width: f64,
    line_m: f64,
) -> Vec<(usize, f64)> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    for &(o0, o1) in doors.spans {
        if o1 - o0 < min_width {
            continue;
        }
        let inside: Vec<usize> = (0..extents.len())
            .filter(|&i| {
                let (a0, a1, _) = extents[i];
                let held = a1.min(o1) - a0.max(o0);
                matches!(codes[i], label::BARRIER_STEP | label::NARROW_STEP)
                    && held > 0.0
                    && held >= doors.overlap_share * (a1 - a0)
            })
            .collect();
        if !inside.iter().any(|&i| codes[i] == label::NARROW_STEP) {
            continue;
        }
        // The widest run of the opening free of the given risers.
        let free = |with: &dyn Fn(usize) -> bool| {
            let mut spans: Vec<(f64, f64)> = inside
                .iter()
                .filter(|&&i| with(i))
                .map(|&i| (extents[i].0.max(o0), extents[i].1.min(o1)))
                .collect();
            spans.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (mut free, mut at) = (0.0f64, o0);
            for (a0, a1) in spans {
                free = free.max(a0 - at);
                at = at.max(a1);
            }
            free.max(o1 - at)
        };
        // A door that its barrier risers close already needs no narrow
        // one to close it: those stay narrow (a mat or a grating on the
        // sidewalk in front of a barrier step is no riser of the door).
        let barrier = |i: usize| codes[i] == label::BARRIER_STEP;
        let narrow = inside
            .iter()
            .copied()
            .filter(|&i| codes[i] == label::NARROW_STEP);
        if free(&barrier) < min_width {
            // Closed by its barrier risers: only the pieces of one of them
            // (on its line across the street, within `line_m`: the same
            // riser seen past a pedestrian) are the threshold's.
            let on_line = |i: usize| {
                inside
                    .iter()
                    .any(|&j| barrier(j) && (extents[i].2 - extents[j].2).abs() <= line_m)
            };
            out.extend(narrow.filter(|&i| on_line(i)).map(|i| (i, o1 - o0)));
        } else if free(&|_| true) < min_width {
            out.extend(narrow.map(|i| (i, o1 - o0)));
        }
    }
    out.sort_by(|x, y| x.0.cmp(&y.0).then(y.1.total_cmp(&x.1)));
    out.dedup_by_key(|x| x.0);
    out
}

/// A narrow riser (label 7) that is one of the risers of a barrier's stair
/// is a barrier too. It is the barrier riser's neighbour in the stair: it
/// stands in front of it with its upper level at the barrier's lower one,
/// or behind it with its lower level at the barrier's upper one (within
/// `link`); it is as high as the barrier riser (within `link`: a stair's
/// risers are equal); and at least half of its extent along the façade
/// lies within the barrier's. A stair's risers are as wide as each other,
/// but one seen only in part (a parked car or a pedestrian hides the rest)
/// measures narrower than the stair; the stair is already a barrier by its
/// wide riser, and code 5 means a point of an inaccessible step. Repeated
/// until nothing changes, so the promotion runs down (and up) a stair
/// riser by riser. Only between risers at least `stair_min_riser_m` high
/// (a stair's, by building codes; a ramp's pseudo-edges along its slope
/// are lower). `geom` gives each riser's along-façade extent, its distance
/// in front of the façade, its two levels and its height.
fn stair_of_barrier(geom: &[[f64; 6]], codes: &mut [u8], up: &UmbralParams) {
    let (link, tall) = (up.stair_link_m, up.stair_min_riser_m);
    loop {
        let mut changed = false;
        for j in 0..geom.len() {
            if codes[j] != label::NARROW_STEP {
                continue;
            }
            let [a0, a1, d, lower, upper, h] = geom[j];
            let stacked = geom.iter().zip(codes.iter()).any(|(g, &code)| {
                if code != label::BARRIER_STEP {
                    return false;
                }
                let [b0, b1, bd, blower, bupper, bh] = *g;
                let within = a1.min(b1) - a0.max(b0);
                let next = (d > bd && (upper - blower).abs() <= link)
                    || (d < bd && (lower - bupper).abs() <= link);
                next && h.min(bh) >= tall && (h - bh).abs() <= link && within >= 0.5 * (a1 - a0)
            });
            if stacked {
                codes[j] = label::BARRIER_STEP;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: u8 = label::NARROW_STEP;
    const B: u8 = label::BARRIER_STEP;

    fn ids(v: Vec<(usize, f64)>) -> Vec<usize> {
        v.into_iter().map(|x| x.0).collect()
    }

    fn doors(spans: &[(f64, f64)]) -> Doors<'_> {
        Doors {
            spans,
            overlap_share: 0.3,
        }
    }

    #[test]
    fn a_narrow_riser_is_a_doors_threshold_only_when_no_passage_is_left() {
        let t = |ext: &[(f64, f64, f64)], codes: &[u8], spans: &[(f64, f64)]| {
            ids(door_thresholds(ext, codes, doors(spans), 0.8, 0.06))
        };
        // A 1.44 m door whose riser fades out on a grade: 0.76 m of it
        // reach a barrier's height, 0.68 m are left, under 0.8 m.
        let d = [(3.0, 4.44)];
        assert_eq!(t(&[(3.02, 3.78, 0.3)], &[N], &d), vec![0]);
        // The same riser in a 2.9 m shop front leaves 2.1 m step-free.
        assert!(t(&[(3.02, 3.78, 0.3)], &[N], &[(3.0, 5.9)]).is_empty());
        // Two pieces of one step (a pedestrian between them) leave 0.3 m.
        assert_eq!(
            t(&[(3.0, 3.6, 0.3), (3.9, 4.44, 0.3)], &[N, N], &d),
            vec![0, 1]
        );
        // A barrier riser that closes the door by itself (0.54 m left):
        // the narrow rest of the same riser (on its line) is the
        // threshold's; a narrow block 0.3 m in front of it stays narrow.
        assert_eq!(
            t(&[(3.0, 3.9, 0.3), (4.0, 4.4, 0.32)], &[B, N], &d),
            vec![1]
        );
        assert!(t(&[(3.0, 3.9, 0.3), (3.2, 3.7, 0.6)], &[B, N], &d).is_empty());
        // A barrier riser that leaves 1.15 m of a 2 m door, and a narrow
        // one elsewhere that closes the rest: the narrow one is the
        // threshold's, with the door's width; the barrier is not returned.
        let got = door_thresholds(
            &[(3.0, 3.85, 0.3), (4.2, 4.8, 0.6)],
            &[B, N],
            doors(&[(3.0, 5.0)]),
            0.8,
            0.06,
        );
        assert_eq!(got, vec![(1, 2.0)]);
        // A riser lower than a barrier (label 4) crosses no threshold.
        assert!(t(&[(3.0, 3.7, 0.3)], &[label::LEVEL_CHANGE], &d).is_empty());
        // A 0.6 m step in front of a 0.6 m door: no door a wheelchair
        // passes, the step stays narrow.
        assert!(t(&[(3.0, 3.6, 0.3)], &[N], &[(3.0, 3.6)]).is_empty());
        // A riser that lies mostly beside the door is not in it.
        assert!(t(&[(2.3, 3.1, 0.3)], &[N], &d).is_empty());
        // No openings, nothing to promote.
        assert!(t(&[(3.02, 3.78, 0.3)], &[N], &[]).is_empty());
    }
}
