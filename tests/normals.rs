//! The paper detector's normals after the grid k-NN: the neighbours are
//! exactly the brute-force ones (ties broken by index), and on a simulated
//! street the vertical points (the only thing `steps::detect` takes from
//! the normals) are those of the former kiddo implementation, whose |n_z|
//! differ only where kiddo broke a distance tie at the k-th neighbour
//! another way.

#[path = "support/normals_kiddo.rs"]
mod normals_kiddo;
#[path = "support/sim_eval.rs"]
mod sim_eval;

use umbral::config::{PipelineConfig, Profile};
use umbral::steps::{normal_nz, GridKnn};

/// Small deterministic generator (xorshift), uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The `k` nearest by brute force, sorted by (d², index).
fn brute(pts: &[[f64; 3]], q: &[f64; 3], k: usize) -> Vec<(f64, u32)> {
    let mut all: Vec<(f64, u32)> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            (dx * dx + dy * dy + dz * dz, i as u32)
        })
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.truncate(k);
    all
}

fn check(name: &str, pts: &[[f64; 3]], queries: &[[f64; 3]]) {
    let mut buf = Vec::new();
    for k in [1, 3, 25, pts.len()] {
        let grid = GridKnn::new(pts, k);
        for (qi, q) in queries.iter().enumerate() {
            grid.nearest(q, k, &mut buf);
            assert_eq!(buf, brute(pts, q, k), "{name}: query {qi}, k {k}");
        }
        // The batched path normal_nz takes: every point's own neighbours.
        let mut seen = vec![false; pts.len()];
        grid.each_self_knn(k, |i, nn| {
            assert_eq!(
                nn,
                &brute(pts, &pts[i], k)[..],
                "{name}: self query {i}, k {k}"
            );
            seen[i] = true;
        });
        assert!(seen.iter().all(|&s| s), "{name}: a point without a query");
    }
}

#[test]
fn grid_knn_is_brute_force_on_uniform_surface_lattice_and_sparse_clouds() {
    let mut r = Rng(11);
    // Uniform in a box.
    let uni: Vec<[f64; 3]> = (0..1000)
        .map(|_| [r.unit() * 3.0, r.unit() * 0.7, r.unit() * 1.2])
        .collect();
    check("uniform", &uni, &uni);
    // Millimetre lattice with duplicates: many exact ties in distance.
    let lat: Vec<[f64; 3]> = (0..1200)
        .map(|_| {
            [
                (r.unit() * 12.0).floor() * 0.01,
                (r.unit() * 10.0).floor() * 0.01,
                (r.unit() * 8.0).floor() * 0.01,
            ]
        })
        .collect();
    check("lattice", &lat, &lat);
    // A façade foot: a wall and the ground in front, 1 cm noise.
    let mut foot = Vec::new();
    for _ in 0..800 {
        foot.push([r.unit() * 5.0, r.unit() * 0.01, r.unit() * 1.5]);
        foot.push([r.unit() * 5.0, r.unit() * 1.5, r.unit() * 0.01]);
    }
    check("foot", &foot, &foot);
    // Two far clusters (a mostly empty grid) and queries outside the box.
    let mut far: Vec<[f64; 3]> = (0..300)
        .map(|_| [r.unit() * 0.2, r.unit() * 0.2, r.unit() * 0.2])
        .collect();
    far.extend((0..300).map(|_| [40.0 + r.unit() * 0.2, 9.0 + r.unit(), 3.0]));
    let mut qs = far.clone();
    qs.extend([[-5.0, -5.0, -5.0], [20.0, 4.0, 1.0], [100.0, 100.0, 100.0]]);
    check("far", &far, &qs);
    // k = 0 gives no neighbour, to every point.
    let mut calls = 0;
    GridKnn::new(&far, 0).each_self_knn(0, |_, nn| {
        assert!(nn.is_empty());
        calls += 1;
    });
    assert_eq!(calls, far.len());
    // Tiny clouds.
    check("one", &[[1.0, 2.0, 3.0]], &[[0.0, 0.0, 0.0]]);
    check("same", &[[0.5; 3]; 7], &[[0.5; 3], [0.0; 3]]);
}

#[test]
fn grid_normals_match_the_kiddo_normals_on_a_simulated_street() {
    let cfg = PipelineConfig::load(None).unwrap();
    let _ = Profile::load("paper").unwrap();
    let dir = tempfile::tempdir().unwrap();
    sim_eval::simulate(dir.path(), "straight", 20.0, 4, 1.0);
    let street = sim_eval::load(dir.path(), &cfg);
    let clouds = normals_kiddo::roi_clouds(&street.stretches, &cfg);
    assert!(clouds.len() >= 4, "{} sides with a ROI", clouds.len());
    // The neighbour sets differ from kiddo's only where the k-th and the
    // (k+1)-th neighbours are at the same distance (coordinates are on the
    // file's millimetre grid, so ties happen): kiddo breaks such ties by its
    // tree layout, the grid by the point index. The vertical test, which is
    // all that `steps::detect` takes from the normals, must not change.
    let k = cfg.steps.knn;
    let t = cfg.steps.vertical_nz_max;
    let (mut total, mut vertical, mut ties) = (0usize, 0usize, 0usize);
    let mut buf = Vec::new();
    for pts in &clouds {
        let new = normal_nz(pts, k);
        let old = normals_kiddo::normal_nz_kiddo(pts, k);
        assert_eq!(new.len(), old.len());
        let grid = GridKnn::new(pts, k + 1);
        for (i, (a, b)) in new.iter().zip(&old).enumerate() {
            assert_eq!(*a < t, *b < t, "vertical test differs: {a} vs {b}");
            vertical += usize::from(*a < t);
            if (a - b).abs() > 1e-12 {
                grid.nearest(&pts[i], k + 1, &mut buf);
                assert_eq!(
                    buf[k - 1].0,
                    buf[k].0,
                    "point {i}: n_z {a} vs {b} without a tie"
                );
                ties += 1;
            }
        }
        total += pts.len();
    }
    println!("{total} ROI points, {vertical} vertical, {ties} differ by a tie at the k-th");
    assert!(
        total > 10_000 && vertical > 100,
        "{total} points, {vertical} vertical"
    );
    assert!(ties * 20 < total, "{ties} ties of {total}");
}
