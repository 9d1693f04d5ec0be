//! Steps that straddle a stretch border, joined into one.
//!
//! Each stretch finds its steps on its own points plus the overlap from its
//! neighbours, so a step across a cutting plane comes back twice (both
//! halves, often sharing the overlap points) or as two pieces, each maybe
//! narrower than the minimum free passage. Here steps on the same side of
//! adjacent stretches are joined when they share a point or when their edges
//! come within the linking distance in plan; chains of joins (a long step
//! over three stretches) become one step. The profile's width test is then
//! applied again to the joined step, and the points of a joined step that
//! became a barrier are relabelled from 7 (narrow step) to 5 (barrier step).
//!
//! A joined step's properties: its points are the union; its width the
//! largest plan distance between the ends of its pieces' edges (or the
//! widest piece, if larger); its edge those two farthest ends; its largest
//! height the largest of the pieces'; its median height the median of the
//! pieces' medians weighted by their point counts (the per-point heights are
//! not in a [`Step`]); its ground height the point-weighted mean; its
//! stretch the piece with the most points.

use crate::config::Profile;
use crate::model::{label, Step, StretchResult};
use std::collections::HashSet;

/// The merged steps and the label fixes they need.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MergeOutcome {
    /// Every step (barrier or not), in the order of their first piece.
    pub steps: Vec<Step>,
    /// Ids of points whose label changes from 7 (narrow) to 5 (barrier),
    /// sorted.
    pub relabel: Vec<u64>,
    /// Number of joins made (pieces − steps).
    pub joins: usize,
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Groups `0..n` into the connected sets of the relation `linked(a, b)`
/// (asked for every pair a < b); groups come in order of their smallest
/// member, members in increasing order. Shared by the cross-border joins
/// of steps and of entrance candidates.
pub fn join_groups(n: usize, mut linked: impl FnMut(usize, usize) -> bool) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..n).collect();
    for a in 0..n {
        for b in a + 1..n {
            if linked(a, b) {
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut slot = vec![usize::MAX; n];
    for i in 0..n {
        let r = find(&mut parent, i);
        if slot[r] == usize::MAX {
            slot[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[slot[r]].push(i);
    }
    groups
}

fn plan_dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn point_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

fn cross(o: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Plan distance between two segments (0 when they cross).
pub fn segment_distance(a: [[f64; 3]; 2], b: [[f64; 3]; 2]) -> f64 {
    let d1 = cross(a[0], a[1], b[0]);
    let d2 = cross(a[0], a[1], b[1]);
    let d3 = cross(b[0], b[1], a[0]);
    let d4 = cross(b[0], b[1], a[1]);
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    point_segment(a[0], b[0], b[1])
        .min(point_segment(a[1], b[0], b[1]))
        .min(point_segment(b[0], a[0], a[1]))
        .min(point_segment(b[1], a[0], a[1]))
}

/// Joins the steps of `results` (in stretch order) across stretch borders.
/// `label_of` gives the label of an owned point by id (None when unknown);
/// it tells which non-barrier pieces are barriers by height but too narrow
/// (label 7).
pub fn merge_steps(
    results: &[StretchResult],
    profile: &Profile,
    link_m: f64,
    label_of: impl Fn(u64) -> Option<u8>,
) -> MergeOutcome {
    let pieces: Vec<&Step> = results.iter().flat_map(|r| r.steps.iter()).collect();
    let n = pieces.len();
    let sets: Vec<HashSet<u64>> = pieces
        .iter()
        .map(|s| s.point_ids.iter().copied().collect())
        .collect();
    let groups = join_groups(n, |a, b| {
        let (pa, pb) = (pieces[a], pieces[b]);
        if pb.stretch != pa.stretch + 1 || pa.side != pb.side {
            return false;
        }
        let shares = pb.point_ids.iter().any(|id| sets[a].contains(id));
        shares || segment_distance(pa.edge, pb.edge) <= link_m
    });
    let mut out = MergeOutcome::default();
    let mut relabel = Vec::new();
    for g in &groups {
        if g.len() == 1 {
            out.steps.push(pieces[g[0]].clone());
            continue;
        }
        out.joins += g.len() - 1;
        let parts: Vec<&Step> = g.iter().map(|&i| pieces[i]).collect();
        let step = join(&parts, profile, &label_of);
        if step.barrier {
            relabel.extend(
                step.point_ids
                    .iter()
                    .copied()
                    .filter(|id| label_of(*id) == Some(label::NARROW_STEP)),
            );
        }
        out.steps.push(step);
    }
    relabel.sort_unstable();
    relabel.dedup();
    out.relabel = relabel;
    out
}

/// One step from several pieces (module docs).
fn join(parts: &[&Step], profile: &Profile, label_of: &impl Fn(u64) -> Option<u8>) -> Step {
    let mut ids: Vec<u64> = parts
        .iter()
        .flat_map(|s| s.point_ids.iter().copied())
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let ends: Vec<[f64; 3]> = parts.iter().flat_map(|s| s.edge).collect();
    let mut best = (0usize, 1usize, -1.0f64);
    for i in 0..ends.len() {
        for j in i + 1..ends.len() {
            let d = plan_dist(ends[i], ends[j]);
            if d > best.2 {
                best = (i, j, d);
            }
        }
    }
    let (mut p, mut q) = (ends[best.0], ends[best.1]);
    let e0 = parts[0].edge;
    let dir = [e0[1][0] - e0[0][0], e0[1][1] - e0[0][1]];
    if (q[0] - p[0]) * dir[0] + (q[1] - p[1]) * dir[1] < 0.0 {
        std::mem::swap(&mut p, &mut q);
    }
    let widest = parts.iter().map(|s| s.width_m).fold(0.0, f64::max);
    let width = best.2.max(widest);
    let weight = |s: &Step| s.point_ids.len().max(1) as f64;
    let total: f64 = parts.iter().map(|s| weight(s)).sum();
    let mut medians: Vec<(f64, f64)> = parts
        .iter()
        .map(|s| (s.height_median_m, weight(s)))
        .collect();
    medians.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut acc = 0.0;
    let mut median = medians[medians.len() - 1].0;
    for (m, w) in &medians {
        acc += w;
        if acc >= total / 2.0 {
            median = *m;
            break;
        }
    }
    let owner = parts
        .iter()
        .enumerate()
        .max_by(|a, b| {
            a.1.point_ids
                .len()
                .cmp(&b.1.point_ids.len())
                .then(b.0.cmp(&a.0))
        })
        .map(|(_, s)| s.stretch)
        .unwrap_or(parts[0].stretch);
    let height_ok = parts.iter().any(|s| {
        s.barrier
            || s.point_ids
                .iter()
                .any(|id| label_of(*id) == Some(label::NARROW_STEP))
    });
    Step {
        stretch: owner,
        side: parts[0].side,
        height_max_m: parts
            .iter()
            .map(|s| s.height_max_m)
            .fold(f64::MIN, f64::max),
        height_median_m: median,
        width_m: width,
        edge: [p, q],
        ground_z: parts.iter().map(|s| s.ground_z * weight(s)).sum::<f64>() / total,
        point_ids: ids,
        // A piece that is a barrier keeps the whole a barrier (a door's
        // threshold narrower than the door, `steps_umbral::door_thresholds`).
        barrier: (height_ok && width >= profile.step.min_width_m - 1e-9)
            || parts.iter().any(|s| s.barrier),
        // Still narrower than a door: the widest door a piece was the
        // threshold of.
        door_width_m: if width >= profile.step.min_width_m - 1e-9 {
            None
        } else {
            parts
                .iter()
                .filter_map(|s| s.door_width_m)
                .max_by(f64::total_cmp)
        },
        evidence: crate::model::StepEvidence::joined(parts.iter().map(|s| &s.evidence)),
    }
}

#[cfg(test)]
mod tests {
    /// The paper's 200 mm linking distance, as in `config/default.toml`.
    const LINK_M: f64 = 0.2;

    use super::*;
    use crate::model::Side;

    fn step(stretch: usize, x0: f64, x1: f64, ids: std::ops::Range<u64>, barrier: bool) -> Step {
        Step {
            stretch,
            side: Side::Left,
            height_max_m: 0.06,
            height_median_m: 0.05,
            width_m: x1 - x0,
            edge: [[x0, 5.0, 0.0], [x1, 5.0, 0.0]],
            ground_z: 0.0,
            point_ids: ids.collect(),
            barrier,
            evidence: Default::default(),
            door_width_m: None,
        }
    }

    fn result(stretch: usize, steps: Vec<Step>) -> StretchResult {
        StretchResult {
            entrances: Default::default(),
            stretch,
            labels: Vec::new(),
            steps,
            sides: Vec::new(),
        }
    }

    #[test]
    fn two_narrow_halves_become_one_barrier() {
        let profile = Profile::load("paper").unwrap();
        let r = vec![
            result(0, vec![step(0, 4.5, 5.0, 0..10, false)]),
            result(1, vec![step(1, 5.1, 5.6, 10..20, false)]),
        ];
        let m = merge_steps(&r, &profile, LINK_M, |_| Some(label::NARROW_STEP));
        assert_eq!(m.steps.len(), 1);
        assert_eq!(m.joins, 1);
        let s = &m.steps[0];
        assert!(s.barrier);
        assert!((s.width_m - 1.1).abs() < 1e-9);
        assert_eq!(s.edge[0][0], 4.5);
        assert_eq!(m.relabel, (0..20).collect::<Vec<u64>>());
    }

    #[test]
    fn shared_points_join_and_far_steps_do_not() {
        let profile = Profile::load("paper").unwrap();
        let r = vec![
            result(0, vec![step(0, 3.0, 5.5, 0..30, true)]),
            result(
                1,
                vec![
                    step(1, 4.2, 6.0, 20..40, true),
                    step(1, 8.0, 9.0, 50..60, true),
                ],
            ),
            result(3, vec![step(3, 16.0, 17.0, 70..80, true)]),
        ];
        let m = merge_steps(&r, &profile, LINK_M, |_| Some(label::BARRIER_STEP));
        assert_eq!(m.steps.len(), 3);
        assert_eq!(m.steps[0].point_ids.len(), 40);
        assert!((m.steps[0].width_m - 3.0).abs() < 1e-9);
        assert!(m.relabel.is_empty());
    }

    #[test]
    fn a_doors_threshold_cut_by_the_border_stays_a_barrier() {
        // A 0.4 m piece that is a barrier in its door
        // (`steps_umbral::door_thresholds`) and the narrow rest of the same
        // riser in the next stretch: 0.7 m joined, still a barrier, and the
        // narrow piece's points become barrier points.
        let profile = Profile::load("paper").unwrap();
        let mut piece = step(0, 4.6, 5.0, 0..8, true);
        piece.door_width_m = Some(1.4);
        let r = vec![
            result(0, vec![piece]),
            result(1, vec![step(1, 5.0, 5.3, 6..12, false)]),
        ];
        let narrow = |id: u64| {
            Some(if id < 8 {
                label::BARRIER_STEP
            } else {
                label::NARROW_STEP
            })
        };
        let m = merge_steps(&r, &profile, LINK_M, narrow);
        assert_eq!(m.steps.len(), 1);
        assert!(m.steps[0].barrier && m.steps[0].width_m < 0.8);
        assert_eq!(m.steps[0].door_width_m, Some(1.4));
        assert_eq!(m.relabel, (8..12).collect::<Vec<u64>>());
    }

    #[test]
    fn merged_but_still_narrow_stays_narrow() {
        let profile = Profile::load("paper").unwrap();
        let r = vec![
            result(0, vec![step(0, 4.8, 5.0, 0..5, false)]),
            result(1, vec![step(1, 5.0, 5.3, 5..10, false)]),
        ];
        let m = merge_steps(&r, &profile, LINK_M, |_| Some(label::NARROW_STEP));
        assert_eq!(m.steps.len(), 1);
        assert!(!m.steps[0].barrier);
        assert!(m.relabel.is_empty());
    }
}
