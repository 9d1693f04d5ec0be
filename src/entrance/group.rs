//! After the cross-border merge of the steps: the candidates of all
//! stretches joined into entrances, their risers attached, their kind and
//! their verdict under the profile, and the street statistics.
//!
//! # Grouping
//! - Candidates of the same side in the same or adjacent stretches whose
//!   spans come within `merge_gap_m` in plan are one entrance (a door cut by
//!   a cutting plane is seen by both stretches, each with the other's
//!   overlap); the joined span runs between the two farthest ends of the
//!   pieces that saw a door opening (pieces without one, e.g. a step
//!   running on along the façade past the door, add their risers but do
//!   not widen the entrance), or of all pieces when none did.
//! - Each merged step (from [`crate::stream::merge_steps`]) goes to the
//!   entrance whose span overlaps it most along the façade (at least
//!   `riser_overlap_share` of the step's width): its risers, ordered from
//!   the sidewalk inwards (offset from the façade, largest first).
//! - Without a door opening, an entrance needs a riser at least as high as
//!   the smallest detectable step at its density; without a ramp either,
//!   that riser must stand at least `step_min_tread_m` in front of the wall
//!   (a tread before the door: a riser against the wall is a plinth,
//!   baseboard or shop-window base) and the run of risers must be shorter
//!   than `ledge_min_length_m` (a longer one is a ledge along the façade).
//! - An opening without ramp and without a riser at least the smallest
//!   detectable height whose door stands higher above the sidewalk than any
//!   single step (`step.max_height_m + sill_tolerance_m`) is not an
//!   entrance: a shop window on its base. The door level is the walkable
//!   surface at the door, or where vertical faces hide it, the bottom of
//!   what is recessed behind the wall line (the window's base).
//! - Without a measured riser, a door level that the cross-section shows at
//!   least the profile's level threshold (and at least the smallest
//!   detectable height) above the sidewalk is one riser of that height
//!   (a step the detector saw but did not report, e.g. a narrow door).
//!
//! # Verdict (worst of the checks wins: inaccessible, undetermined, accessible)
//! - a riser higher than `entrance.bevelled_max_m` (or `max_level_m` without
//!   a bevelled allowance): inaccessible; between the two: undetermined (a
//!   scan cannot tell a bevel); one lower than the smallest detectable
//!   height at the entrance's density: undetermined (within the noise);
//! - a ramp no `[[ramp]]` rule admits: inaccessible; no rule at all:
//!   undetermined;
//! - a clear width below `entrance.min_clear_width_m`: inaccessible;
//! - a level-looking entrance (no riser, no ramp) where the smallest
//!   detectable height at its density is above `max_level_m`: undetermined,
//!   never accessible.

use super::find::{Candidate, SideFoot};
use super::model::{Entrance, EntranceKind, Riser, StreetStats, Verdict};
use crate::config::{EntranceParams, Profile};
use crate::detectability::Detectability;
use crate::model::{Side, Step, StretchResult};
use crate::stream::merge::{join_groups, segment_distance};

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn span_len(s: &[[f64; 3]; 2]) -> f64 {
    let d = sub(s[1], s[0]);
    d[0].hypot(d[1])
}

/// Joins candidates of one entrance seen by neighbouring stretches.
fn join(parts: &[&Candidate]) -> Candidate {
    let main = parts
        .iter()
        .max_by(|a, b| span_len(&a.span).total_cmp(&span_len(&b.span)))
        .expect("non-empty group");
    let mut c = (*main).clone();
    // The entrance is the door opening where one was seen: pieces without
    // one (steps running on along the façade) add their risers but do not
    // widen it.
    let doors: Vec<&&Candidate> = parts.iter().filter(|p| p.opening).collect();
    let shape: Vec<&Candidate> = if doors.is_empty() {
        parts.to_vec()
    } else {
        doors.iter().map(|p| **p).collect()
    };
    // The two farthest ends along the main span's direction.
    let dir = sub(main.span[1], main.span[0]);
    let l = span_len(&main.span).max(1e-9);
    let dir = [dir[0] / l, dir[1] / l];
    let ends: Vec<[f64; 3]> = shape.iter().flat_map(|p| p.span).collect();
    let t = |e: &[f64; 3]| dot(sub(*e, main.span[0]), dir);
    let lo = ends.iter().min_by(|a, b| t(a).total_cmp(&t(b))).copied();
    let hi = ends.iter().max_by(|a, b| t(a).total_cmp(&t(b))).copied();
    if let (Some(lo), Some(hi)) = (lo, hi) {
        c.span = [lo, hi];
    }
    c.opening = parts.iter().any(|p| p.opening);
    c.recess_m = parts.iter().filter_map(|p| p.recess_m).reduce(f64::max);
    // The highest door level measured on a piece of the opening (a shop
    // window cut by a border shows its base on one piece at least).
    c.door_rise_m = shape.iter().filter_map(|p| p.door_rise_m).reduce(f64::max);
    c.opening_bottom_m = shape
        .iter()
        .filter_map(|p| p.opening_bottom_m)
        .reduce(f64::max);
    c.ramp = parts
        .iter()
        .filter_map(|p| p.ramp.clone())
        .max_by(|a, b| a.length_m.total_cmp(&b.length_m));
    let n: usize = parts.iter().map(|p| p.profile_points.len()).sum();
    let w: Vec<f64> = parts
        .iter()
        .map(|p| p.profile_points.len().max(1) as f64)
        .collect();
    let wsum: f64 = w.iter().sum();
    c.density_pts_m2 = parts
        .iter()
        .zip(&w)
        .map(|(p, w)| p.density_pts_m2 * w)
        .sum::<f64>()
        / wsum;
    c.ground_z = parts
        .iter()
        .zip(&w)
        .map(|(p, w)| p.ground_z * w)
        .sum::<f64>()
        / wsum;
    c.station_m = 0.5
        * (main.station_m + parts.iter().map(|p| p.station_m).sum::<f64>() / parts.len() as f64);
    let keep = main.profile_points.len().max(1);
    let step = n.div_ceil(keep).max(1);
    c.profile_points = parts
        .iter()
        .flat_map(|p| p.profile_points.iter().copied())
        .step_by(step)
        .collect();
    c
}

/// Candidates of all stretches joined across borders, in stretch order.
pub fn join_candidates(results: &[StretchResult], p: &EntranceParams) -> Vec<Candidate> {
    let all: Vec<&Candidate> = results
        .iter()
        .flat_map(|r| r.entrances.candidates.iter())
        .collect();
    let n = all.len();
    let groups = join_groups(n, |a, b| {
        let (ca, cb) = (all[a], all[b]);
        ca.side == cb.side
            && cb.stretch == ca.stretch + 1
            && segment_distance(ca.span, cb.span) <= p.merge_gap_m
    });
    groups
        .iter()
        .map(|g| {
            let parts: Vec<&Candidate> = g.iter().map(|&i| all[i]).collect();
            join(&parts)
        })
        .collect()
}

/// Along-façade overlap (m) of a step with a candidate's span, and the
/// step edge's offset in front of the façade line (m).
fn placement(c: &Candidate, s: &Step) -> (f64, f64) {
    let l = span_len(&c.span).max(1e-9);
    let d = sub(c.span[1], c.span[0]);
    let dir = [d[0] / l, d[1] / l];
    let t0 = dot(sub(s.edge[0], c.span[0]), dir);
    let t1 = dot(sub(s.edge[1], c.span[0]), dir);
    let ov = (t0.max(t1).min(l) - t0.min(t1).max(0.0)).max(0.0);
    let mid = [
        0.5 * (s.edge[0][0] + s.edge[1][0]),
        0.5 * (s.edge[0][1] + s.edge[1][1]),
        0.0,
    ];
    let off = dot(sub(mid, c.span[0]), c.outward);
    (ov, off)
}

fn mm(v: f64) -> String {
    let m = v * 1000.0;
    if m < 10.0 {
        format!("{m:.1} mm")
    } else {
        format!("{m:.0} mm")
    }
}

/// Verdict and reason of one entrance: `risers` as (median, largest)
/// height, `from_section` when the one riser was measured on the
/// cross-section rather than by the step detector.
#[allow(clippy::too_many_arguments)]
pub fn verdict(
    kind: EntranceKind,
    risers: &[(f64, f64)],
    ramp: Option<&super::model::Ramp>,
    width: f64,
    profile: &Profile,
    min_detectable: f64,
    from_section: bool,
) -> (Verdict, String) {
    let name = &profile.name;
    let lvl = profile.max_level_m();
    let bev = profile.entrance.bevelled_max_m.unwrap_or(lvl).max(lvl);
    let mut bad: Vec<String> = Vec::new();
    let mut unsure: Vec<String> = Vec::new();
    let mut good: Vec<String> = Vec::new();
    // Risers: (median height, largest height).
    let hs: Vec<String> = risers.iter().map(|r| mm(r.0)).collect();
    let worst = risers.iter().map(|r| r.1).fold(0.0, f64::max);
    if !risers.is_empty() {
        let what = if risers.len() == 1 {
            format!(
                "single {} step{}",
                hs[0],
                if from_section {
                    " (from the cross-section)"
                } else {
                    ""
                }
            )
        } else {
            format!("{} steps ({})", risers.len(), hs.join(", "))
        };
        if worst > bev && min_detectable.is_finite() && worst < min_detectable {
            // A riser lower than what this density can tell is within the
            // noise: no evidence either way.
            unsure.push(format!(
                "{what}, lower than the {} this point density can tell; profile {name} allows {}",
                mm(min_detectable),
                mm(lvl)
            ));
        } else if worst > bev {
            bad.push(format!("{what}; profile {name} allows {}", mm(lvl)));
        } else if worst > lvl {
            unsure.push(format!(
                "{what}; profile {name} allows {}, or {} bevelled, which a scan cannot tell",
                mm(lvl),
                mm(bev)
            ));
        } else {
            good.push(format!(
                "{what}, within the {} profile {name} allows",
                mm(lvl)
            ));
        }
    }
    if let Some(r) = ramp {
        let what = format!("ramp {:.1} % over {:.2} m", r.slope_pct, r.length_m);
        if profile.ramp.is_empty() {
            unsure.push(format!("{what}; profile {name} sets no ramp rule"));
        } else if profile
            .ramp
            .iter()
            .any(|rule| rule.admits(r.slope_pct, r.length_m, r.rise_m))
        {
            good.push(format!("{what}, allowed by profile {name}"));
        } else {
            let rules: Vec<String> = profile.ramp.iter().map(|r| r.describe()).collect();
            bad.push(format!(
                "{what}; profile {name} allows {}",
                rules.join(", ")
            ));
        }
    }
    let need = profile.min_clear_width_m();
    if width < need {
        bad.push(format!(
            "{width:.2} m wide; profile {name} needs {need:.2} m"
        ));
    }
    if matches!(kind, EntranceKind::Level) {
        if min_detectable > lvl {
            let md = if min_detectable.is_finite() {
                format!("only steps of {} and more can be told", mm(min_detectable))
            } else {
                "no point density could be measured".to_string()
            };
            unsure.push(format!(
                "no step seen, but at this point density {md}; profile {name} allows {}",
                mm(lvl)
            ));
        } else {
            good.push(format!(
                "level: no step over {} (profile {name}); steps of {} can be told here",
                mm(lvl),
                mm(min_detectable)
            ));
        }
    }
    if !bad.is_empty() {
        (Verdict::Inaccessible, bad.join("; "))
    } else if !unsure.is_empty() {
        (Verdict::Undetermined, unsure.join("; "))
    } else {
        (Verdict::Accessible, good.join("; "))
    }
}

/// `reason` with, for an inaccessible entrance whose barrier is a step
/// narrower than its door (`Step::door_width_m`), why that step is one:
/// it leaves the door no step-free passage as wide as the profile needs
/// (`need`). `attached` are the entrance's steps (index into `steps`).
pub(super) fn door_note(
    reason: String,
    v: Verdict,
    attached: &[(usize, f64)],
    steps: &[Step],
    need: f64,
) -> String {
    let door = attached
        .iter()
        .filter_map(|&(si, _)| {
            let s = &steps[si];
            s.door_width_m.filter(|_| s.barrier).map(|d| (s.width_m, d))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1).then(a.0.total_cmp(&b.0)));
    match door {
        Some((w, d)) if v == Verdict::Inaccessible => format!(
            "{reason}; the step is {w:.2} m wide and leaves the {d:.2} m door no {need:.2} m step-free passage"
        ),
        _ => reason,
    }
}

/// The entrances of a run: candidates joined across borders, merged steps
/// attached, kinds and verdicts under `profile`.
pub fn entrances(
    results: &[StretchResult],
    steps: &[Step],
    profile: &Profile,
    p: &EntranceParams,
    det: &Detectability,
) -> Vec<Entrance> {
    let cands = join_candidates(results, p);
    let mut attached: Vec<Vec<(usize, f64)>> = vec![Vec::new(); cands.len()];
    let mut orphans: Vec<usize> = Vec::new();
    for (si, s) in steps.iter().enumerate() {
        let best = cands
            .iter()
            .enumerate()
            .filter(|(_, c)| c.side == s.side)
            .map(|(ci, c)| (ci, placement(c, s)))
            .filter(|(_, (ov, off))| {
                *ov >= p.riser_overlap_share * s.width_m.max(1e-6)
                    && off.abs() <= p.ramp_depth_m + p.max_recess_m
            })
            .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0));
        match best {
            Some((ci, (_, off))) => attached[ci].push((si, off)),
            None => orphans.push(si),
        }
    }
    let mut out: Vec<(f64, Entrance)> = Vec::new();
    for (ci, c) in cands.iter().enumerate() {
        let mut rs = attached[ci].clone();
        rs.sort_by(|a, b| b.1.total_cmp(&a.1));
        let mut risers: Vec<Riser> = rs
            .iter()
            .map(|&(si, off)| Riser {
                height_m: steps[si].height_median_m,
                offset_m: off,
                width_m: steps[si].width_m,
            })
            .collect();
        let mut heights: Vec<(f64, f64)> = rs
            .iter()
            .map(|&(si, _)| (steps[si].height_median_m, steps[si].height_max_m))
            .collect();
        let door = c.door_rise_m.unwrap_or(0.0);
        let min_det = det.min_detectable_m(c.density_pts_m2);
        // An opening without ramp or riser (none lower than what can be
        // told counts: the level changes a strict profile finds along a
        // base) whose door stands higher than one step is a shop window
        // on its base, not a door.
        let real_riser = rs.iter().any(|&(si, _)| steps[si].height_max_m >= min_det);
        let sill = c.door_rise_m.or(c.opening_bottom_m).unwrap_or(0.0);
        if c.opening
            && !real_riser
            && c.ramp.is_none()
            && sill > profile.step.max_height_m + p.sill_tolerance_m
        {
            continue;
        }
        if !c.opening && !rs.iter().any(|&(si, _)| steps[si].barrier) {
            let wide = rs
                .iter()
                .any(|&(si, _)| steps[si].width_m >= p.door_min_width_m);
            if !wide {
                continue;
            }
        }
        // Without a door opening the step alone makes the entrance: one
        // lower than what can be told at this density is no evidence (the
        // 8-12 mm level changes a 6.4 mm profile finds along plinths).
        if !c.opening && !rs.iter().any(|&(si, _)| steps[si].height_max_m >= min_det) {
            continue;
        }
        // ... and it needs the geometry of an entrance step: a riser
        // standing in front of the wall with a tread behind it, in a run no
        // longer than a door. A riser against the wall (a plinth, a
        // baseboard, a shop-window base) or one running on along the façade
        // is a ledge.
        if !c.opening && c.ramp.is_none() {
            let tread = rs
                .iter()
                .any(|&(si, off)| off >= p.step_min_tread_m && steps[si].height_max_m >= min_det);
            if !tread || span_len(&c.span) >= p.ledge_min_length_m {
                continue;
            }
        }
        let mut from_section = false;
        if risers.is_empty()
            && c.ramp.is_none()
            && door >= profile.max_level_m().max(min_det)
            && door <= profile.step.max_height_m + p.sill_tolerance_m
        {
            from_section = true;
            risers.push(Riser {
                height_m: door,
                offset_m: 0.0,
                width_m: span_len(&c.span),
            });
            heights.push((door, door));
        }
        let kind = match (risers.len(), c.ramp.is_some()) {
            (0, false) => EntranceKind::Level,
            (0, true) => EntranceKind::Ramp,
            (_, true) => EntranceKind::StepAndRamp,
            (1, false) => EntranceKind::SingleStep,
            _ => EntranceKind::Stairs,
        };
        let width = if c.opening {
            span_len(&c.span)
        } else {
            risers.iter().map(|r| r.width_m).fold(0.0, f64::max)
        };
        let total = risers.iter().map(|r| r.height_m).sum::<f64>()
            + c.ramp.as_ref().map_or(0.0, |r| r.rise_m);
        let total = if risers.is_empty() && c.ramp.is_none() {
            door.max(0.0)
        } else {
            total
        };
        let (v, reason) = verdict(
            kind,
            &heights,
            c.ramp.as_ref(),
            width,
            profile,
            min_det,
            from_section,
        );
        let reason = door_note(reason, v, &rs, steps, profile.step.min_width_m);
        let centre = [
            0.5 * (c.span[0][0] + c.span[1][0]),
            0.5 * (c.span[0][1] + c.span[1][1]),
            c.ground_z,
        ];
        out.push((
            c.station_m,
            Entrance {
                id: 0,
                stretch: c.stretch,
                side: c.side,
                centre,
                span: c.span,
                width_m: width,
                kind,
                risers,
                ramp: c.ramp.clone(),
                total_rise_m: total,
                verdict: v,
                reason,
                profile: profile.name.clone(),
                density_pts_m2: c.density_pts_m2,
                min_detectable_m: min_det,
                profile_points: c.profile_points.clone(),
            },
        ));
    }
    // Steps no candidate holds (should be rare): entrances of their own.
    for si in orphans {
        let s = &steps[si];
        if !s.barrier {
            continue;
        }
        let min_det = f64::INFINITY;
        let h = [(s.height_median_m, s.height_max_m)];
        let kind = EntranceKind::SingleStep;
        let (v, reason) = verdict(kind, &h, None, s.width_m, profile, min_det, false);
        let centre = [
            0.5 * (s.edge[0][0] + s.edge[1][0]),
            0.5 * (s.edge[0][1] + s.edge[1][1]),
            s.ground_z,
        ];
        out.push((
            f64::INFINITY,
            Entrance {
                id: 0,
                stretch: s.stretch,
                side: s.side,
                centre,
                span: s.edge,
                width_m: s.width_m,
                kind,
                risers: vec![Riser {
                    height_m: s.height_median_m,
                    offset_m: 0.0,
                    width_m: s.width_m,
                }],
                ramp: None,
                total_rise_m: s.height_median_m,
                verdict: v,
                reason,
                profile: profile.name.clone(),
                density_pts_m2: f64::NAN,
                min_detectable_m: min_det,
                profile_points: Vec::new(),
            },
        ));
    }
    out.sort_by(|a, b| {
        a.1.stretch
            .cmp(&b.1.stretch)
            .then(a.0.total_cmp(&b.0))
            .then((a.1.side == Side::Right).cmp(&(b.1.side == Side::Right)))
    });
    out.into_iter()
        .enumerate()
        .map(|(k, (_, mut e))| {
            e.id = k as u32 + 1;
            e
        })
        .collect()
}

/// Street statistics: whole run, left side, right side.
pub fn street_stats(entrances: &[Entrance], feet: &[&SideFoot]) -> [StreetStats; 3] {
    let mut st: [StreetStats; 3] = Default::default();
    let idx = |s: Side| if s == Side::Left { 1 } else { 2 };
    for f in feet {
        for k in [0, idx(f.side)] {
            st[k].facade_m += f.facade_m;
        }
    }
    for e in entrances {
        for k in [0, idx(e.side)] {
            let s = &mut st[k];
            s.entrances += 1;
            match e.verdict {
                Verdict::Accessible => s.accessible += 1,
                Verdict::Inaccessible => {
                    s.inaccessible += 1;
                    s.inaccessible_facade_m += e.width_m;
                }
                Verdict::Undetermined => s.undetermined += 1,
            }
        }
    }
    st
}
