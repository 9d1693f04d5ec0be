//! The paper's step detector (method `paper`), as Balado et al. (2018),
//! section 3.3, describe it:
//!
//! 1. normals by PCA of the `steps.knn` (25) nearest neighbours of every ROI
//!    point (one exact grid k-NN index, [`GridKnn`], per side, over the
//!    side's ROI points including the overlap);
//! 2. vertical points: |n_z| < `steps.vertical_nz_max`;
//! 3. rotation about Z by the façade angle α (eq. 1) so the raster follows the
//!    façade, and a raster of `steps.pixel_m` (100 mm) pixels keeping per pixel
//!    the height jump (max z − min z) and the mean z of its vertical points;
//! 4. step pixels: jump within the profile's `[min_height_m, max_height_m]`
//!    and mean z − ground z ≤ `ground_proximity_m`, ground z being the 25th
//!    percentile of the side's ROI ground points;
//! 5. connected components of the step points, linked below `steps.link_m`
//!    (200 mm); the width of a group is the largest plan distance between its
//!    points and groups narrower than `min_width_m` are dropped.
//!
//! Coordinates are f64 relative to the stretch origin.

use crate::config::{PaperStepParams, StepRules};
use crate::model::{label, Step, Stretch};
use crate::roi::{LocalFrame, SideRoi};
use nalgebra::{Matrix3, SymmetricEigen};
use std::collections::HashMap;

pub mod knn;
pub use knn::GridKnn;

/// What a detector found on one side: a label per ROI point (aligned with
/// `SideRoi::idx`) and the steps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SideDetection {
    /// Label per ROI point.
    pub labels: Vec<u8>,
    /// Steps found (barriers, and narrow candidates at the stretch's ends).
    pub steps: Vec<Step>,
    /// ROI points that are vertical (paper: |n_z| below the threshold;
    /// umbral: riser points).
    pub vertical_points: usize,
}

/// |n_z| of the PCA normal of each point of `pts`, from its `k` nearest
/// neighbours (itself included). Fewer than 3 points (or a non-finite
/// coordinate): all 1 (horizontal).
///
/// The neighbours come from [`GridKnn::each_self_knn`] (exact, ties broken
/// by index, one reusable buffer), and are summed nearest first. The eigen
/// decomposition is nalgebra's `SymmetricEigen`, as before.
pub fn normal_nz(pts: &[[f64; 3]], k: usize) -> Vec<f64> {
    if pts.len() < 3 || pts.iter().flatten().any(|v| !v.is_finite()) {
        return vec![1.0; pts.len()];
    }
    let k = k.clamp(3, pts.len());
    let grid = GridKnn::new(pts, k);
    let mut out = vec![1.0; pts.len()];
    grid.each_self_knn(k, |i, nn| out[i] = pca_nz(pts, nn));
    out
}

/// |n_z| of the smallest-eigenvalue eigenvector of the covariance of the
/// points `nn` designates (summed in the order given).
fn pca_nz(pts: &[[f64; 3]], nn: &[(f64, u32)]) -> f64 {
    let mut m = [0.0f64; 3];
    for &(_, i) in nn {
        let p = &pts[i as usize];
        for j in 0..3 {
            m[j] += p[j];
        }
    }
    let n = nn.len() as f64;
    m.iter_mut().for_each(|v| *v /= n);
    let mut c = [0.0f64; 6];
    for &(_, i) in nn {
        let p = &pts[i as usize];
        let d = [p[0] - m[0], p[1] - m[1], p[2] - m[2]];
        c[0] += d[0] * d[0];
        c[1] += d[0] * d[1];
        c[2] += d[0] * d[2];
        c[3] += d[1] * d[1];
        c[4] += d[1] * d[2];
        c[5] += d[2] * d[2];
    }
    let mat = Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]);
    let e = SymmetricEigen::new(mat);
    let mut kmin = 0;
    for j in 1..3 {
        if e.eigenvalues[j] < e.eigenvalues[kmin] {
            kmin = j;
        }
    }
    e.eigenvectors[(2, kmin)].abs()
}

/// Largest plan distance between points of `xy` (exact: convex hull, then
/// all hull pairs).
pub fn plan_diameter(xy: &[[f64; 2]]) -> f64 {
    let mut p: Vec<[f64; 2]> = xy.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 2 {
        return 0.0;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let base = hull.len();
        let it: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in it {
            while hull.len() >= base + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                let _ = hull.pop();
            }
            hull.push(q);
        }
        let _ = hull.pop();
    }
    let mut best = 0.0f64;
    for i in 0..hull.len() {
        for j in i + 1..hull.len() {
            best = best.max((hull[i][0] - hull[j][0]).hypot(hull[i][1] - hull[j][1]));
        }
    }
    best
}

/// Union-find root with path halving.
pub(crate) fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

/// Connected components of `pts` linked at distance ≤ `link`: a component
/// id per point, ids in order of first appearance.
pub fn components(pts: &[[f64; 3]], link: f64) -> Vec<u32> {
    let n = pts.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let key = |p: &[f64; 3]| {
        [
            (p[0] / link).floor() as i64,
            (p[1] / link).floor() as i64,
            (p[2] / link).floor() as i64,
        ]
    };
    let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, p) in pts.iter().enumerate() {
        cells.entry(key(p)).or_default().push(i as u32);
    }
    let l2 = link * link;
    for (i, p) in pts.iter().enumerate() {
        let k = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = cells.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) else {
                        continue;
                    };
                    for &j in list {
                        if j as usize <= i {
                            continue;
                        }
                        let q = &pts[j as usize];
                        let d2 =
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                        if d2 <= l2 {
                            let (ri, rj) = (find(&mut parent, i as u32), find(&mut parent, j));
                            if ri != rj {
                                parent[ri.max(rj) as usize] = ri.min(rj);
                            }
                        }
                    }
                }
            }
        }
    }
    let mut ids: HashMap<u32, u32> = HashMap::new();
    (0..n as u32)
        .map(|i| {
            let r = find(&mut parent, i);
            let next = ids.len() as u32;
            *ids.entry(r).or_insert(next)
        })
        .collect()
}

/// Base labels of a side's ROI points: ground (2) or ROI (1).
pub fn base_labels(roi: &SideRoi) -> Vec<u8> {
    roi.ground
        .iter()
        .map(|&g| if g { label::ROI_GROUND } else { label::ROI })
        .collect()
}

/// Does an along-street extent touch the ends of the stretch's owned part?
pub fn touches_border(a_min: f64, a_max: f64, owned_a: (f64, f64), margin: f64) -> bool {
    a_min <= owned_a.0 + margin || a_max >= owned_a.1 - margin
}

/// Runs the paper's detector on one side's ROI.
pub fn detect(
    stretch: &Stretch,
    roi: &SideRoi,
    sp: &PaperStepParams,
    rules: &StepRules,
) -> SideDetection {
    let mut labels = base_labels(roi);
    let n = roi.len();
    let (Some(alpha), Some(ground_z)) = (roi.report.facade_angle_rad, roi.report.ground_z) else {
        return SideDetection {
            labels,
            ..Default::default()
        };
    };
    let o = stretch.frame.origin;
    let pts = &stretch.points;
    let rel: Vec<[f64; 3]> = roi
        .idx
        .iter()
        .map(|&i| {
            let i = i as usize;
            [pts.x[i] - o[0], pts.y[i] - o[1], pts.z[i] - o[2]]
        })
        .collect();
    let nz = normal_nz(&rel, sp.knn);
    let vertical: Vec<usize> = (0..n).filter(|&k| nz[k] < sp.vertical_nz_max).collect();
    for &k in &vertical {
        labels[k] = label::ROI_VERTICAL;
    }
    // Eq. 1: H = W R, rows are points; x' = x cos α + y sin α.
    let (s, c) = alpha.sin_cos();
    let rot = |p: &[f64; 3]| [p[0] * c + p[1] * s, -p[0] * s + p[1] * c, p[2]];
    let mut pix: HashMap<(i64, i64), (f64, f64, f64, usize)> = HashMap::new();
    let key = |q: &[f64; 3]| {
        (
            (q[0] / sp.pixel_m).floor() as i64,
            (q[1] / sp.pixel_m).floor() as i64,
        )
    };
    for &k in &vertical {
        let q = rot(&rel[k]);
        let e = pix
            .entry(key(&q))
            .or_insert((f64::INFINITY, f64::NEG_INFINITY, 0.0, 0));
        e.0 = e.0.min(q[2]);
        e.1 = e.1.max(q[2]);
        e.2 += q[2];
        e.3 += 1;
    }
    let gz = ground_z - o[2];
    let is_step_pixel = |v: &(f64, f64, f64, usize)| {
        let jump = v.1 - v.0;
        let mean = v.2 / v.3 as f64;
        jump >= rules.min_height_m
            && jump <= rules.max_height_m
            && mean - gz <= rules.ground_proximity_m
    };
    let cand: Vec<usize> = vertical
        .iter()
        .copied()
        .filter(|&k| is_step_pixel(&pix[&key(&rot(&rel[k]))]))
        .collect();
    let cpts: Vec<[f64; 3]> = cand.iter().map(|&k| rel[k]).collect();
    let comp = components(&cpts, sp.link_m);
    let ngroups = comp.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); ngroups];
    for (j, &g) in comp.iter().enumerate() {
        members[g as usize].push(cand[j]);
    }
    let fr = LocalFrame::of(stretch);
    let mut steps = Vec::new();
    for m in &members {
        let xy: Vec<[f64; 2]> = m.iter().map(|&k| [rel[k][0], rel[k][1]]).collect();
        let width = plan_diameter(&xy);
        let barrier = width >= rules.min_width_m;
        let code = if barrier {
            label::BARRIER_STEP
        } else {
            label::NARROW_STEP
        };
        for &k in m {
            labels[k] = code;
        }
        let (amin, amax) = m
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |acc, &k| {
                (acc.0.min(roi.a[k]), acc.1.max(roi.a[k]))
            });
        let owns = m.iter().any(|&k| (roi.idx[k] as usize) < stretch.owned);
        if !owns || (!barrier && !touches_border(amin, amax, roi.owned_a, sp.border_margin_m)) {
            continue;
        }
        let mut keys: Vec<(i64, i64)> = m.iter().map(|&k| key(&rot(&rel[k]))).collect();
        keys.sort_unstable();
        keys.dedup();
        // Reported height: the jump of all ROI points of the group's pixels
        // (the vertical points alone miss the riser's top and foot, whose
        // neighbourhoods reach the tread and the ground). Detection above
        // used the vertical points only, as the paper does.
        // Robust extremes (5th and 95th percentiles) so that the noise on
        // the two extreme points does not add to the height.
        let mut full: HashMap<(i64, i64), Vec<f64>> =
            keys.iter().map(|&q| (q, Vec::new())).collect();
        for p in &rel {
            let q = rot(p);
            if let Some(e) = full.get_mut(&key(&q)) {
                e.push(q[2]);
            }
        }
        let mut jumps: Vec<f64> = keys
            .iter()
            .map(|q| {
                let v = full.get_mut(q).expect("pixel of the group");
                crate::roi::percentile(v, 95.0) - crate::roi::percentile(v, 5.0)
            })
            .collect();
        let hmax = jumps.iter().copied().fold(0.0, f64::max);
        let hmed = crate::roi::percentile(&mut jumps, 50.0);
        // Edge: the group's extent along the façade direction.
        let (mut lo, mut hi) = (0usize, 0usize);
        for (j, &k) in m.iter().enumerate() {
            if rot(&rel[k])[0] < rot(&rel[m[lo]])[0] {
                lo = j;
            }
            if rot(&rel[k])[0] > rot(&rel[m[hi]])[0] {
                hi = j;
            }
        }
        let end = |k: usize| [rel[k][0] + o[0], rel[k][1] + o[1], ground_z];
        let mut edge = [end(m[lo]), end(m[hi])];
        let ta = |p: &[f64; 3]| fr.local(p[0], p[1], p[2]).0;
        if ta(&edge[0]) > ta(&edge[1]) {
            edge.swap(0, 1);
        }
        steps.push(Step {
            stretch: stretch.frame.index,
            side: roi.report.side,
            height_max_m: hmax,
            height_median_m: hmed,
            width_m: width,
            edge,
            ground_z,
            point_ids: m.iter().map(|&k| pts.id[roi.idx[k] as usize]).collect(),
            barrier,
            evidence: Default::default(),
            door_width_m: None,
        });
    }
    SideDetection {
        labels,
        steps,
        vertical_points: vertical.len(),
    }
}
