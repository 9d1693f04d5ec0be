//! Per stretch and side (inside the per-stretch stage): door openings in the
//! façade, the entrance candidates (openings and the steps found at the
//! façade foot), and for each candidate its cross-section: level change,
//! ramp, foot density and a side-profile picture.
//!
//! # Door openings
//! In bins of `bin_m` along the façade, the *wall line* is the median plan
//! distance of the points `wall_band_*` above the local ground (above any
//! door; a median over `wall_median_bins` bins each way removes windows),
//! and the *door surface* the median distance of the points
//! `door_band_*` above it. A bin is open when the door surface lies at least
//! `recess_min_m` behind the wall line: a door set back in its reveal, a
//! recessed porch, a garage door. A setback between two buildings moves
//! both lines, so it is no opening. Runs of open bins (tolerating
//! `door_gap_bins`) `door_min_width_m`–`door_max_width_m` wide are openings.
//! A flush closed door or shutter is not seen (no recess).
//!
//! The points of a candidate are then folded onto its cross-section
//! ([`super::ramp::Profile`]); what it shows (level at the door, sidewalk
//! line, ramp) goes with the candidate to the grouping after the
//! cross-border merge of the steps ([`super::group`]).

use std::sync::OnceLock;

use super::model::{ProfilePoint, Ramp};
use super::ramp::Profile as Section;
use crate::config::EntranceParams;
use crate::model::{label, Side, Step, Stretch};
use crate::roi::{percentile, LocalCoords, LocalFrame, SideRoi};

/// One entrance candidate of one stretch and side.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Candidate {
    /// Stretch that found it.
    pub stretch: usize,
    /// Side of the street.
    pub side: Side,
    /// Ends of the span along the façade foot (world, m), in travel order.
    pub span: [[f64; 3]; 2],
    /// Unit plan vector from the façade towards the street.
    pub outward: [f64; 2],
    /// Station of the span's centre along the path (m), for ordering.
    pub station_m: f64,
    /// A door opening (recess) was seen.
    pub opening: bool,
    /// Depth of the opening behind the wall (m), when seen.
    pub recess_m: Option<f64>,
    /// Level of the walkable surface at the door above the sidewalk line
    /// extended to the façade (m); None when not measured.
    pub door_rise_m: Option<f64>,
    /// Bottom of what is recessed behind the wall line above the sidewalk
    /// line (m; openings only): a door leaf reaches down to its sill, a
    /// shop window to its base. Used only to tell shop windows.
    pub opening_bottom_m: Option<f64>,
    /// The ramp, if one was found.
    pub ramp: Option<Ramp>,
    /// Sidewalk height at the façade foot (world z, m).
    pub ground_z: f64,
    /// Foot density around the candidate (points per occupied m²).
    pub density_pts_m2: f64,
    /// A thinned side profile.
    pub profile_points: Vec<ProfilePoint>,
}

/// Foot density of one side of one stretch.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SideFoot {
    /// Side.
    pub side: Side,
    /// Points per occupied m² on the ground in front of the façade.
    pub density_pts_m2: f64,
    /// Façade length of the owned extent (m).
    pub facade_m: f64,
    /// Façade foot line over the owned extent (world plan x, y).
    pub facade_line: [[f64; 2]; 2],
}

/// The entrance part of a stretch's result.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StretchEntrances {
    /// Candidates, in along-street order per side.
    pub candidates: Vec<Candidate>,
    /// Foot density per side with a ROI.
    pub sides: Vec<SideFoot>,
}

/// Plan cell of the density measure, from the shipped calibration (None if
/// it cannot be read: densities are then NaN and verdicts undetermined).
fn density_cell() -> Option<f64> {
    static CELL: OnceLock<Option<f64>> = OnceLock::new();
    *CELL.get_or_init(|| {
        crate::detectability::Detectability::load_default()
            .ok()
            .map(|d| d.density_cell_m)
    })
}

fn density(plan: Vec<[f64; 2]>) -> f64 {
    match density_cell() {
        Some(c) => crate::detectability::foot_density(plan, c),
        None => f64::NAN,
    }
}

/// A door opening: `(a0, a1, recess, wall)` along the stretch frame, `wall`
/// the plan distance of the wall line beside the opening.
pub type Opening = (f64, f64, f64, f64);

/// Door openings of one side (module docs), in along-façade order.
pub fn door_openings(local: &LocalCoords, roi: &SideRoi, p: &EntranceParams) -> Vec<Opening> {
    let Some(model) = &roi.model else {
        return Vec::new();
    };
    let sign = if roi.report.side == Side::Left {
        1.0
    } else {
        -1.0
    };
    let a0 = model.a0;
    let a1 = model.a0 + model.bin_m * model.facade_x.len() as f64;
    let nb = (((a1 - a0) / p.bin_m).ceil() as usize).max(1);
    let mut wall: Vec<Vec<f64>> = vec![Vec::new(); nb];
    let mut door: Vec<Vec<f64>> = vec![Vec::new(); nb];
    // No point beyond these bounds passes the façade test below.
    let (fmin, fmax) = model
        .facade_x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &f| {
            (l.min(f), h.max(f))
        });
    // Nor any point in the scanner's own lane (not looked at by any stage).
    let (x_lo, x_hi) = (
        (fmin - p.front_window_m - p.max_recess_m).max(model.lane_m),
        fmax + p.max_recess_m,
    );
    for i in 0..local.len() {
        let x = sign * local.c[i];
        if x < x_lo || x > x_hi {
            continue;
        }
        let (a, h) = (local.a[i], local.h[i]);
        if a < a0 || a >= a1 {
            continue;
        }
        let f = model.facade_at(a);
        if x < f - p.front_window_m - p.max_recess_m || x > f + p.max_recess_m {
            continue;
        }
        let hg = h - model.ground_at(a);
        let b = (((a - a0) / p.bin_m) as usize).min(nb - 1);
        if (p.wall_band_low_m..p.wall_band_high_m).contains(&hg) {
            wall[b].push(x);
        } else if (p.door_band_low_m..p.door_band_high_m).contains(&hg) {
            door[b].push(x);
        }
    }
    let raw: Vec<Option<f64>> = wall
        .iter_mut()
        .map(|w| (w.len() >= p.min_bin_points).then(|| percentile(w, 50.0)))
        .collect();
    let k = p.wall_median_bins;
    let mut tmp = Vec::new();
    // Open (Some((recess, wall))), closed (Some(None)) or unknown (None).
    let state: Vec<Option<Option<(f64, f64)>>> = (0..nb)
        .map(|b| {
            tmp.clear();
            tmp.extend((b.saturating_sub(k)..(b + k + 1).min(nb)).filter_map(|j| raw[j]));
            if tmp.is_empty() {
                return None;
            }
            let wl = percentile(&mut tmp, 50.0);
            let mut dv: Vec<f64> = door[b]
                .iter()
                .copied()
                .filter(|&x| x >= wl - p.front_window_m && x <= wl + p.max_recess_m)
                .collect();
            if dv.len() < p.min_bin_points {
                return None;
            }
            let r = percentile(&mut dv, 50.0) - wl;
            Some((r >= p.recess_min_m).then_some((r, wl)))
        })
        .collect();
    let mut out = Vec::new();
    let mut b = 0;
    while b < nb {
        if !matches!(state[b], Some(Some(_))) {
            b += 1;
            continue;
        }
        let (start, mut end, mut gap) = (b, b, 0);
        let (mut rs, mut ws) = (Vec::new(), Vec::new());
        let mut j = b;
        while j < nb {
            match state[j] {
                Some(Some((r, w))) => {
                    end = j;
                    gap = 0;
                    rs.push(r);
                    ws.push(w);
                }
                _ => {
                    gap += 1;
                    if gap > p.door_gap_bins {
                        break;
                    }
                }
            }
            j += 1;
        }
        let (s0, s1) = (a0 + start as f64 * p.bin_m, a0 + (end + 1) as f64 * p.bin_m);
        let w = s1 - s0;
        if w >= p.door_min_width_m && w <= p.door_max_width_m {
            out.push((s0, s1, percentile(&mut rs, 50.0), percentile(&mut ws, 50.0)));
        }
        b = end + 1;
    }
    out
}

/// Along-street extent `(a0, a1)` of a step's edge in the stretch frame.
fn step_extent(fr: &LocalFrame, s: &Step) -> (f64, f64) {
    let a = fr.local(s.edge[0][0], s.edge[0][1], s.edge[0][2]).0;
    let b = fr.local(s.edge[1][0], s.edge[1][1], s.edge[1][2]).0;
    (a.min(b), a.max(b))
}

fn overlap(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.1.min(b.1) - a.0.max(b.0)).max(0.0)
}

/// Finds the entrance candidates of one side and labels ramp points (6) in
/// `labels` (one per ROI point). `steps` are the steps found on this side.
pub fn side_candidates(
    stretch: &Stretch,
    roi: &SideRoi,
    steps: &[Step],
    labels: &mut [u8],
    p: &EntranceParams,
) -> (Vec<Candidate>, Option<SideFoot>) {
    if roi.model.is_none() {
        return (Vec::new(), None);
    }
    let local = LocalCoords::of(stretch);
    let open = door_openings(&local, roi, p);
    side_candidates_in(stretch, &local, roi, &open, steps, labels, p)
}

/// [`side_candidates`] with the stretch's local coordinates and the side's
/// door openings already computed (`local` must be `LocalCoords::of(stretch)`,
/// `open` the side's [`door_openings`]).
pub fn side_candidates_in(
    stretch: &Stretch,
    local: &LocalCoords,
    roi: &SideRoi,
    open: &[Opening],
    steps: &[Step],
    labels: &mut [u8],
    p: &EntranceParams,
) -> (Vec<Candidate>, Option<SideFoot>) {
    debug_assert_eq!(local.len(), stretch.points.len());
    let Some(model) = &roi.model else {
        return (Vec::new(), None);
    };
    let fr = LocalFrame::of(stretch);
    let side = roi.report.side;
    let sign = if side == Side::Left { 1.0 } else { -1.0 };
    let foot_world = |a: f64, wall: Option<f64>| {
        let mut w = fr.world(a, sign * wall.unwrap_or_else(|| model.facade_at(a)), 0.0);
        w[2] = fr.origin[2] + model.ground_at(a);
        w
    };
    // Spans: openings, then steps that no opening holds (joined when they
    // overlap along the façade, as the risers of one stair do).
    // (a0, a1, recess, wall line) per span.
    type Span = (f64, f64, Option<f64>, Option<f64>);
    let mut spans: Vec<Span> = open
        .iter()
        .map(|&(a, b, r, w)| (a, b, Some(r), Some(w)))
        .collect();
    let n_open = spans.len();
    for s in steps {
        let e = step_extent(&fr, s);
        let w = (e.1 - e.0).max(1e-6);
        if spans[..n_open]
            .iter()
            .any(|o| overlap((o.0, o.1), e) >= p.riser_overlap_share * w)
        {
            continue;
        }
        match spans[n_open..]
            .iter_mut()
            .find(|o| overlap((o.0, o.1), e) > 0.0)
        {
            Some(o) => {
                o.0 = o.0.min(e.0);
                o.1 = o.1.max(e.1);
            }
            None => spans.push((e.0, e.1, None, None)),
        }
    }
    spans.sort_by(|x, y| x.0.total_cmp(&y.0));
    let owned = roi.owned_a;
    // The façade's outward normal (plan), from the façade angle.
    let ang = roi.report.facade_angle_rad.unwrap_or(0.0);
    let dir = [ang.cos(), ang.sin()];
    let mut outward = [dir[1], -dir[0]];
    let to_path = [-sign * fr.left[0], -sign * fr.left[1]];
    if outward[0] * to_path[0] + outward[1] * to_path[1] < 0.0 {
        outward = [-outward[0], -outward[1]];
    }
    let mut out = Vec::new();
    spans.retain(|s| overlap((s.0, s.1), owned) > 0.0);
    // The cross-section of each span, from all the stretch's points of the
    // span (the ROI's height band may cut the sidewalk off beyond a ramp):
    // one pass over the points for every span, each span's points in point
    // order.
    let mut sections: Vec<Vec<(f64, f64)>> = vec![Vec::new(); spans.len()];
    let (lo, hi) = spans
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| {
            (l.min(s.0), h.max(s.1))
        });
    for i in 0..local.len() {
        let a = local.a[i];
        if a < lo || a >= hi {
            continue;
        }
        for (k, &(a0, a1, recess, wall)) in spans.iter().enumerate() {
            if a < a0 || a >= a1 {
                continue;
            }
            let back = recess.unwrap_or(0.0) + p.ramp_cell_m;
            let (c, h) = (local.c[i], local.h[i]);
            if sign * c < model.lane_m {
                // The scanner's own lane (looked at by no stage).
                continue;
            }
            let d = wall.unwrap_or_else(|| model.facade_at(a)) - sign * c;
            let hg = h - model.ground_at(a);
            if d >= -back && d < p.ramp_depth_m && hg.abs() <= p.door_band_low_m {
                sections[k].push((d, hg));
            }
        }
    }
    for ((a0, a1, recess, wall), sec_pts) in spans.into_iter().zip(sections) {
        let inside: Vec<usize> = (0..roi.len())
            .filter(|&k| roi.a[k] >= a0 && roi.a[k] < a1)
            .collect();
        // Distance in front of this opening's wall line (the ROI's façade
        // model may follow a wide door's plane instead of the wall).
        let dd: Vec<f64> = inside
            .iter()
            .map(|&k| match wall {
                Some(w) => roi.d[k] - (model.facade_at(roi.a[k]) - w),
                None => roi.d[k],
            })
            .collect();
        let back = recess.unwrap_or(0.0) + p.ramp_cell_m;
        let sec = Section::build(&sec_pts, -back, p.ramp_depth_m, p);
        let (ramp, walk) = sec.ramp(p);
        let ref0 = walk.map_or(0.0, |l| l.a);
        let door_rise = sec
            .level(-back + p.ramp_cell_m, p.ramp_cell_m, 75.0)
            .map(|l| l - ref0);
        // Where vertical faces leave no surface cell at the door, the
        // bottom of what is recessed behind the wall line still tells a
        // shop window (its base) from a door (its sill).
        let opening_bottom = recess.and_then(|_| {
            let mut low: Vec<f64> = sec_pts
                .iter()
                .filter(|&&(d, _)| d <= -p.recess_min_m)
                .map(|&(_, h)| h)
                .collect();
            (low.len() >= p.min_bin_points).then(|| percentile(&mut low, 10.0) - ref0)
        });
        if let Some(r) = &ramp {
            for (&k, &d) in inside.iter().zip(&dd) {
                let hg = roi.hg[k];
                if d >= 0.0
                    && d <= r.foot_d
                    && (hg - r.line.at(d)).abs() <= p.ramp_label_tolerance_m
                    && matches!(labels[k], label::ROI | label::ROI_GROUND)
                {
                    labels[k] = label::RAMP;
                }
            }
        }
        let plan: Vec<[f64; 2]> = (0..roi.len())
            .filter(|&k| {
                roi.ground[k]
                    && roi.d[k] >= 0.0
                    && roi.d[k] <= p.density_band_m
                    && roi.a[k] >= a0 - 0.5 * p.door_max_width_m.min(a1 - a0)
                    && roi.a[k] <= a1 + 0.5 * p.door_max_width_m.min(a1 - a0)
            })
            .map(|k| {
                let i = roi.idx[k] as usize;
                [stretch.points.x[i], stretch.points.y[i]]
            })
            .collect();
        let step = (sec_pts.len() / p.profile_points.max(1)).max(1);
        let profile_points = sec_pts
            .iter()
            .step_by(step)
            .take(p.profile_points)
            .map(|&(d, hg)| ProfilePoint {
                across: d as f32,
                up: (hg - ref0) as f32,
            })
            .collect();
        let am = 0.5 * (a0 + a1);
        out.push(Candidate {
            stretch: stretch.frame.index,
            side,
            span: [foot_world(a0, wall), foot_world(a1, wall)],
            outward,
            station_m: stretch.frame.station_start + am,
            opening: recess.is_some(),
            recess_m: recess,
            door_rise_m: door_rise,
            opening_bottom_m: opening_bottom,
            ramp: ramp.map(|r| Ramp {
                slope_pct: r.slope_pct,
                length_m: r.length_m,
                rise_m: r.rise_m,
            }),
            ground_z: fr.origin[2] + model.ground_at(am) + ref0,
            density_pts_m2: density(plan),
            profile_points,
        });
    }
    let plan: Vec<[f64; 2]> = (0..roi.len())
        .filter(|&k| {
            roi.ground[k]
                && roi.d[k] >= 0.0
                && roi.d[k] <= p.density_band_m
                && (roi.idx[k] as usize) < stretch.owned
        })
        .map(|k| {
            let i = roi.idx[k] as usize;
            [stretch.points.x[i], stretch.points.y[i]]
        })
        .collect();
    let (f0, f1) = (foot_world(owned.0, None), foot_world(owned.1, None));
    let foot = SideFoot {
        side,
        density_pts_m2: density(plan),
        facade_m: (f1[0] - f0[0]).hypot(f1[1] - f0[1]),
        facade_line: [[f0[0], f0[1]], [f1[0], f1[1]]],
    };
    (out, Some(foot))
}
