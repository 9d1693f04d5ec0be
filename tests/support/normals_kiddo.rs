//! The paper detector's normals as they were before the grid search: one
//! kiddo `ImmutableKdTree`, one `nearest_n` (a new `Vec`) per query. Kept
//! as the reference of `tests/normals.rs` and the "before" of
//! `benches/stages.rs`; not used by the crate.
#![allow(dead_code)]

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, SymmetricEigen};
use std::num::NonZeroUsize;

/// |n_z| of the PCA normal of each point from its `k` nearest neighbours.
pub fn normal_nz_kiddo(pts: &[[f64; 3]], k: usize) -> Vec<f64> {
    if pts.len() < 3 {
        return vec![1.0; pts.len()];
    }
    let k = k.clamp(3, pts.len());
    let tree: ImmutableKdTree<f64, 3> = match ImmutableKdTree::new_from_slice(pts) {
        Ok(t) => t,
        Err(_) => return vec![1.0; pts.len()],
    };
    let nn = NonZeroUsize::new(k).expect("k >= 3");
    pts.iter()
        .map(|q| {
            let res = tree
                .query(q)
                .nearest_n::<SquaredEuclidean<f64>>(nn)
                .execute();
            let mut m = [0.0f64; 3];
            for r in &res {
                let p = &pts[r.item as usize];
                for j in 0..3 {
                    m[j] += p[j];
                }
            }
            let n = res.len() as f64;
            m.iter_mut().for_each(|v| *v /= n);
            let mut c = [0.0f64; 6];
            for r in &res {
                let p = &pts[r.item as usize];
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
        })
        .collect()
}

/// The ROI points of every side of every stretch of `street`, relative to
/// the stretch origin (what `steps::detect` feeds `normal_nz`).
pub fn roi_clouds(
    stretches: &[umbral::model::Stretch],
    cfg: &umbral::config::PipelineConfig,
) -> Vec<Vec<[f64; 3]>> {
    let mut out = Vec::new();
    for st in stretches {
        let o = st.frame.origin;
        for roi in umbral::roi::isolate(st, &cfg.roi) {
            if roi.report.facade_angle_rad.is_none() || roi.report.ground_z.is_none() {
                continue;
            }
            let p = &st.points;
            out.push(
                roi.idx
                    .iter()
                    .map(|&i| {
                        let i = i as usize;
                        [p.x[i] - o[0], p.y[i] - o[1], p.z[i] - o[2]]
                    })
                    .collect(),
            );
        }
    }
    out
}
