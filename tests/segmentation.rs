//! Trajectory segmentation on synthetic paths: straight, curved with GNSS
//! jitter, sloped, stop-and-go, without time, tight bends and a street
//! driven twice. Point assignment is checked against a brute-force search
//! over every stretch.

use umbral::trajectory::{
    segment, Outside, PathSample, SegmentParams, Segmentation, Side, StretchIndex,
};

/// Deterministic generator (SplitMix64) with uniform and normal draws.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

const X0: f64 = 537_000.0;
const Y0: f64 = 4_702_000.0;

/// Samples at `hz` of a path given as position by arc length `s`, at
/// `speed` m/s, with Gaussian jitter `sigma` on every coordinate.
fn sample(
    length: f64,
    speed: f64,
    hz: f64,
    sigma: f64,
    seed: u64,
    pos: impl Fn(f64) -> [f64; 3],
) -> Vec<PathSample> {
    let mut rng = Rng(seed);
    let n = (length / speed * hz).round() as usize;
    (0..=n)
        .map(|k| {
            let t = k as f64 / hz;
            let p = pos((t * speed).min(length));
            PathSample::timed(
                1000.0 + t,
                p[0] + sigma * rng.normal(),
                p[1] + sigma * rng.normal(),
                p[2] + sigma * rng.normal(),
            )
        })
        .collect()
}

fn straight(length: f64, heading: f64, grade: f64) -> Vec<PathSample> {
    let (c, s) = (heading.cos(), heading.sin());
    sample(length, 10.0, 100.0, 0.0, 1, |d| {
        [X0 + d * c, Y0 + d * s, 50.0 + grade * d]
    })
}

/// Counter-clockwise (left-turning) arc of radius `r` around (X0, Y0).
fn arc(r: f64, length: f64, sigma: f64, seed: u64) -> Vec<PathSample> {
    sample(length, 8.0, 100.0, sigma, seed, |d| {
        let a = d / r;
        [X0 + r * a.cos(), Y0 + r * a.sin(), 20.0]
    })
}

fn params() -> SegmentParams {
    SegmentParams::default()
}

/// Brute force over every stretch, from the public planes and frames only:
/// the accepting stretch with the smallest |across| (the first on a tie).
fn brute(seg: &Segmentation, x: f64, y: f64) -> (Option<usize>, usize) {
    let planes = seg.planes();
    let n = seg.stretches().len();
    let max = seg.params().max_distance_m;
    let mut best: Option<(usize, f64)> = None;
    let mut accepting = 0;
    for (i, f) in seg.stretches().iter().enumerate() {
        let a = planes[i].signed_distance(x, y);
        let b = planes[i + 1].signed_distance(x, y);
        let inside = a >= 0.0 && if i + 1 == n { b <= 0.0 } else { b < 0.0 };
        let across = ((x - f.origin[0]) * f.w[0] + (y - f.origin[1]) * f.w[1]).abs();
        if inside && across <= max {
            accepting += 1;
            if best.is_none_or(|(_, d)| across < d) {
                best = Some((i, across));
            }
        }
    }
    (best.map(|(i, _)| i), accepting)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn assert_orthonormal(seg: &Segmentation) {
    for f in seg.stretches() {
        for (a, b, want) in [
            (f.v, f.v, 1.0),
            (f.w, f.w, 1.0),
            (f.u, f.u, 1.0),
            (f.v, f.w, 0.0),
            (f.v, f.u, 0.0),
            (f.w, f.u, 0.0),
        ] {
            assert!((dot(a, b) - want).abs() < 1e-12, "stretch {}", f.index);
        }
        assert_eq!(f.w[2], 0.0);
        assert!(f.u[2] > 0.0);
        // u = v × w.
        let c = [
            f.v[1] * f.w[2] - f.v[2] * f.w[1],
            f.v[2] * f.w[0] - f.v[0] * f.w[2],
            f.v[0] * f.w[1] - f.v[1] * f.w[0],
        ];
        assert!(dot(c, f.u) > 1.0 - 1e-12);
        // w is to the left of the horizontal direction of travel.
        assert!(f.v[0] * f.w[1] - f.v[1] * f.w[0] > 0.0);
    }
}

#[test]
fn straight_path_count_frames_and_sides() {
    for (length, want) in [(103.0, 21), (100.0, 20), (7.0, 2), (3.0, 1), (100.5, 20)] {
        let seg = segment(&straight(length, 0.7, 0.0), &params()).unwrap();
        let s = seg.stretches();
        assert_eq!(s.len(), want, "length {length}");
        // ceil(length / l), except a remainder under min_remainder_m (here
        // 0.5 m of 100.5 m), which the last vector absorbs.
        if length != 100.5 {
            assert_eq!(s.len(), (length / 5.0f64).ceil() as usize);
        }
        assert!((seg.length_m() - length).abs() < 1e-6);
        assert_eq!(s[0].station_start, 0.0);
        assert!((s[s.len() - 1].station_end - length).abs() < 1e-6);
        for f in &s[..s.len() - 1] {
            assert!((f.length_m() - 5.0).abs() < 1e-9);
        }
        assert_orthonormal(&seg);
    }
    let seg = segment(&straight(103.0, 0.7, 0.0), &params()).unwrap();
    assert!((seg.stretches()[20].length_m() - 3.0).abs() < 1e-9);
    let idx = StretchIndex::new(&seg);
    // 30 m along the heading, 4 m to the left (heading + 90°) and right.
    let (c, s) = (0.7f64.cos(), 0.7f64.sin());
    let left = idx
        .locate(X0 + 30.01 * c - 4.0 * s, Y0 + 30.01 * s + 4.0 * c, 51.5)
        .unwrap();
    assert_eq!(left.stretch, 6);
    assert_eq!(left.side, Side::Left);
    assert!((left.across - 4.0).abs() < 1e-9);
    assert!((left.along - 0.01).abs() < 1e-9 && (left.up - 1.5).abs() < 1e-9);
    assert!((left.from_start - 0.01).abs() < 1e-9 && (left.to_end - 4.99).abs() < 1e-9);
    let right = idx
        .locate(X0 + 32.0 * c + 4.0 * s, Y0 + 32.0 * s - 4.0 * c, 50.0)
        .unwrap();
    assert_eq!((right.stretch, right.side), (6, Side::Right));
    assert!((right.along - 2.0).abs() < 1e-9 && (right.distance - 4.0).abs() < 1e-9);
}

#[test]
fn curved_path_with_jitter() {
    let r = 40.0;
    let path = arc(r, 120.0, 0.02, 7);
    let seg = segment(&path, &params()).unwrap();
    let s = seg.stretches();
    assert_eq!(s.len(), 24, "length {}", seg.length_m());
    assert_orthonormal(&seg);
    let angle = |p: [f64; 3]| (p[1] - Y0).atan2(p[0] - X0);
    for f in s {
        for p in [f.origin, f.end] {
            let off = ((p[0] - X0).hypot(p[1] - Y0) - r).abs();
            assert!(off < 0.03, "stretch {} end {off} m off the arc", f.index);
        }
        // The chord is parallel to the tangent at the middle of the arc.
        let mid = 0.5 * (angle(f.origin) + angle(f.end));
        let tangent = [-mid.sin(), mid.cos()];
        let h = f.v[0].hypot(f.v[1]);
        let cos = (f.v[0] * tangent[0] + f.v[1] * tangent[1]) / h;
        let err = cos.clamp(-1.0, 1.0).acos().to_degrees();
        assert!(
            err < 1.0,
            "stretch {}: v is {err}° off the tangent",
            f.index
        );
        assert!(f.t_enter.unwrap() < f.t_exit.unwrap());
    }
    for pair in s.windows(2) {
        assert!(pair[0].t_exit.unwrap() >= pair[1].t_enter.unwrap() - 1e-9);
        assert!(pair[0].t_enter.unwrap() < pair[1].t_enter.unwrap());
    }

    // A dense band of points from 20 m inside to 20 m outside the arc, from
    // 10° before its start to 10° after its end.
    let idx = StretchIndex::new(&seg);
    let node_angles: Vec<f64> = seg.planes().iter().map(|p| angle(p.point)).collect();
    let (a_start, a_end) = (node_angles[0], node_angles[node_angles.len() - 1]);
    let (mut inside, mut sector_checked) = (0usize, 0usize);
    let mut a = a_start - 10f64.to_radians();
    while a < a_end + 10f64.to_radians() {
        let mut rr = r - 20.0;
        while rr <= r + 20.0 {
            let (x, y) = (X0 + rr * a.cos(), Y0 + rr * a.sin());
            let (want, accepting) = brute(&seg, x, y);
            let got = idx.try_locate(x, y, 21.0);
            assert_eq!(
                got.ok().map(|l| l.stretch),
                want,
                "at angle {a}, radius {rr}"
            );
            // The first and last planes are perpendicular to their chord,
            // which turns by half a vector's angle (3.6°) from the radius:
            // 1.3 m along the arc at 20 m from the path.
            let end_margin = 0.08;
            if a > a_start + end_margin && a < a_end - end_margin {
                // Every point of the band within the path's extent is in
                // exactly one stretch.
                assert_eq!(accepting, 1, "at angle {a}, radius {rr}");
                let loc = got.unwrap();
                inside += 1;
                let back = s[loc.stretch].to_world([loc.along, loc.across, loc.up]);
                assert!((back[0] - x).abs() < 1e-7 && (back[1] - y).abs() < 1e-7);
                // The chord runs up to 8 cm inside the arc.
                if (rr - r).abs() > 0.1 {
                    assert_eq!(loc.side, if rr < r { Side::Left } else { Side::Right });
                }
                // Independent check: the angular sector between the nodes,
                // away from its borders (joint planes are radial to within
                // the jitter).
                let k = node_angles.partition_point(|&na| na <= a) - 1;
                let margin = 0.5 / rr;
                if a - node_angles[k] > margin && node_angles[k + 1] - a > margin {
                    assert_eq!(loc.stretch, k);
                    sector_checked += 1;
                }
            } else if a < a_start - end_margin {
                assert_eq!(got.unwrap_err(), Outside::BeforeStart);
            } else if a > a_end + end_margin {
                assert_eq!(got.unwrap_err(), Outside::AfterEnd);
            }
            rr += 0.25;
        }
        a += 0.002;
    }
    assert!(inside > 200_000, "{inside}");
    assert!(
        sector_checked > inside * 7 / 10,
        "{sector_checked} of {inside}"
    );
}

#[test]
fn sloped_path_tilts_v_and_u() {
    let grade = 0.06;
    let seg = segment(&straight(60.0, -2.0, grade), &params()).unwrap();
    assert_orthonormal(&seg);
    let tilt = grade.atan();
    for f in seg.stretches() {
        let h = f.v[0].hypot(f.v[1]);
        assert!((f.v[2] / h - grade).abs() < 1e-9);
        assert!(dot(f.u, f.v).abs() < 1e-12);
        assert!((f.u[2] - tilt.cos()).abs() < 1e-9);
        assert!((f.length_m() - 5.0).abs() < 1e-9);
    }
    // A point 1.2 m straight above the path, 12.5 m along it.
    let (c, s) = ((-2.0f64).cos(), (-2.0f64).sin());
    let idx = StretchIndex::new(&seg);
    let loc = idx
        .locate(X0 + 12.5 * c, Y0 + 12.5 * s, 50.0 + grade * 12.5 + 1.2)
        .unwrap();
    assert_eq!(loc.stretch, 2);
    assert!((loc.up - 1.2 * tilt.cos()).abs() < 1e-9);
    assert!((loc.along - (2.5 / tilt.cos() + 1.2 * tilt.sin())).abs() < 1e-9);
}

/// 80 m east with a 10 s stop (jittered) at 20 m, exactly on a joint, and a
/// 10 s stop of identical repeated samples at 52.5 m, mid-stretch.
fn stop_and_go(with_time: bool) -> Vec<PathSample> {
    let mut rng = Rng(99);
    let mut path = Vec::new();
    let (mut t, mut x) = (0.0, 0.0);
    let mut push = |t: f64, x: f64, jitter: bool, rng: &mut Rng| {
        let j = if jitter { 0.02 } else { 0.0 };
        path.push(PathSample {
            time: with_time.then_some(t),
            x: X0 + x + j * rng.normal(),
            y: Y0 + j * rng.normal(),
            z: 3.0 + j * rng.normal(),
        });
    };
    while x < 80.0 {
        push(t, x, true, &mut rng);
        t += 0.005;
        let stop_here = |at: f64| x < at && x + 0.025 >= at;
        if stop_here(20.0) {
            for _ in 0..2000 {
                push(t, 20.0, true, &mut rng);
                t += 0.005;
            }
        }
        if stop_here(52.5) {
            for _ in 0..2000 {
                push(t, 52.5, false, &mut rng);
                t += 0.005;
            }
        }
        x += 0.025;
    }
    push(t, 80.0, false, &mut rng);
    path
}

#[test]
fn stop_and_go_has_no_degenerate_vectors() {
    let seg = segment(&stop_and_go(true), &params()).unwrap();
    let s = seg.stretches();
    assert_eq!(s.len(), 16, "length {}", seg.length_m());
    assert_orthonormal(&seg);
    for f in s {
        for c in f.v.iter().chain(&f.w).chain(&f.u).chain(&f.origin) {
            assert!(c.is_finite());
        }
        let chord = (f.end[0] - f.origin[0]).hypot(f.end[1] - f.origin[1]);
        assert!(chord > 4.9, "stretch {}: chord {chord}", f.index);
        assert!(f.v[2].abs() < 0.02, "stretch {} tilts: {:?}", f.index, f.v);
        assert!(f.t_enter.unwrap() <= f.t_exit.unwrap());
    }
    // The stop at 52.5 m is inside stretch 10, for all of its 10 s.
    assert!(s[10].t_exit.unwrap() - s[10].t_enter.unwrap() > 10.0);
    // The stop at 20 m straddles the joint of stretches 3 and 4: both saw it.
    assert!(s[3].t_exit.unwrap() - s[4].t_enter.unwrap() > 5.0);
    for pair in s.windows(2) {
        assert!(pair[0].t_enter.unwrap() <= pair[1].t_enter.unwrap());
        assert!(pair[0].t_exit.unwrap() >= pair[1].t_enter.unwrap());
    }
}

#[test]
fn uneven_dense_sampling_with_a_gap() {
    // 200 Hz nominal with random intervals, 2 cm jitter, and a 2 s outage
    // (20 m without samples) in the middle of a 6 % climb.
    let mut rng = Rng(31);
    let mut path = Vec::new();
    let mut t = 0.0;
    while t * 10.0 < 150.0 {
        let d = t * 10.0;
        if !(60.0..80.0).contains(&d) {
            path.push(PathSample::timed(
                t,
                X0 + d + 0.02 * rng.normal(),
                Y0 + 0.02 * rng.normal(),
                0.06 * d + 0.02 * rng.normal(),
            ));
        }
        t += rng.range(0.001, 0.009);
    }
    let seg = segment(&path, &params()).unwrap();
    let s = seg.stretches();
    assert_eq!(s.len(), 30, "length {}", seg.length_m());
    assert_orthonormal(&seg);
    for f in s {
        let err = f.v[1].atan2(f.v[0]).to_degrees().abs();
        assert!(err < 0.5, "stretch {}: {err}°", f.index);
        assert!((f.v[2] / f.v[0].hypot(f.v[1]) - 0.06).abs() < 0.01);
    }
    // Stretches inside the outage get times interpolated across it.
    for pair in s.windows(2) {
        assert!(pair[0].t_enter.unwrap() < pair[1].t_enter.unwrap());
        assert!((pair[0].t_exit.unwrap() - pair[1].t_enter.unwrap()).abs() < 0.05);
    }
    assert!((s[13].t_enter.unwrap() - 6.5).abs() < 0.05);
}

#[test]
fn path_without_time() {
    let path = stop_and_go(false);
    assert!(path.iter().all(|p| p.time.is_none()));
    let seg = segment(&path, &params()).unwrap();
    assert!(!seg.has_time());
    assert_eq!(seg.stretches().len(), 16);
    assert!(seg
        .stretches()
        .iter()
        .all(|f| f.t_enter.is_none() && f.t_exit.is_none()));
    let idx = StretchIndex::new(&seg);
    assert_eq!(idx.locate(X0 + 41.0, Y0 - 3.0, 0.0).unwrap().stretch, 8);
}

#[test]
fn outside_points_give_their_reason() {
    let path = sample(100.0, 10.0, 100.0, 0.0, 1, |d| [X0 + d, Y0, 0.0]);
    let seg = segment(&path, &params()).unwrap();
    let idx = StretchIndex::new(&seg);
    let at = |x: f64, y: f64| idx.try_locate(X0 + x, Y0 + y, 0.0);
    assert_eq!(at(-10.0, 0.0), Err(Outside::BeforeStart));
    assert_eq!(at(-0.01, 24.0), Err(Outside::BeforeStart));
    assert_eq!(at(-1000.0, 0.0), Err(Outside::BeforeStart));
    assert_eq!(at(110.0, -3.0), Err(Outside::AfterEnd));
    assert_eq!(at(50.0, 25.5), Err(Outside::TooFar));
    assert_eq!(at(-10.0, 40.0), Err(Outside::TooFar));
    assert_eq!(at(3000.0, 3000.0), Err(Outside::TooFar));
    assert_eq!(
        idx.try_locate(f64::NAN, Y0, 0.0),
        Err(Outside::TooFar),
        "NaN"
    );
    let edge = at(50.0, -24.9).unwrap();
    assert_eq!((edge.stretch, edge.side), (10, Side::Right));
    // Both ends belong to the path.
    assert_eq!(at(0.0, 0.0).unwrap().stretch, 0);
    assert_eq!(at(100.0, 0.0).unwrap().stretch, 19);
    assert_eq!(at(100.0 + 1e-9, 0.0), Err(Outside::AfterEnd));
    // locate_near gives the same reasons.
    for hint in [0, 5, 19, 1000] {
        assert_eq!(
            idx.try_locate_near(hint, X0 - 10.0, Y0, 0.0),
            Err(Outside::BeforeStart)
        );
        assert_eq!(
            idx.try_locate_near(hint, X0 + 50.0, Y0 + 30.0, 0.0),
            Err(Outside::TooFar)
        );
    }
}

#[test]
fn overlap_near_cutting_planes() {
    let path = sample(100.0, 10.0, 100.0, 0.0, 1, |d| [X0 + d, Y0, 0.0]);
    let seg = segment(&path, &params()).unwrap();
    let idx = StretchIndex::new(&seg);
    let loc = |x: f64| idx.locate(X0 + x, Y0 + 7.0, 1.0).unwrap();
    let t = idx.overlap_targets(&loc(15.4));
    assert_eq!((t.previous, t.next), (Some(2), None));
    let t = idx.overlap_targets(&loc(19.5));
    assert_eq!((t.previous, t.next), (None, Some(4)));
    assert!(idx.overlap_targets(&loc(17.5)).is_empty());
    assert_eq!(idx.overlap_targets(&loc(0.2)).iter().count(), 0);
    assert!(idx.overlap_targets(&loc(99.9)).is_empty());
    let t = idx.neighbours_within(&loc(17.5), 3.0);
    assert_eq!(t.iter().collect::<Vec<_>>(), vec![2, 4]);
}

/// Points anywhere around the path: locate_near (random and sequential
/// hints) must agree with locate, and locate with the brute force.
fn check_against_brute(seg: &Segmentation, n: usize, seed: u64) {
    let idx = StretchIndex::new(seg);
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in seg.planes() {
        for k in 0..2 {
            lo[k] = lo[k].min(p.point[k] - 40.0);
            hi[k] = hi[k].max(p.point[k] + 40.0);
        }
    }
    let mut rng = Rng(seed);
    let mut prev = 0;
    let mut located = 0;
    for _ in 0..n {
        let (x, y, z) = (
            rng.range(lo[0], hi[0]),
            rng.range(lo[1], hi[1]),
            rng.range(0.0, 30.0),
        );
        let full = idx.try_locate(x, y, z);
        assert_eq!(full.ok().map(|l| l.stretch), brute(seg, x, y).0);
        let hint = (rng.next_u64() % (idx.stretch_count() as u64 + 3)) as usize;
        assert_eq!(idx.try_locate_near(hint, x, y, z), full);
        assert_eq!(idx.try_locate_near(prev, x, y, z), full);
        if let Ok(l) = full {
            prev = l.stretch;
            located += 1;
        }
    }
    assert!(located > n / 20, "{located}");
}

#[test]
fn locate_near_agrees_with_locate() {
    let seg = segment(&arc(60.0, 300.0, 0.02, 3), &params()).unwrap();
    check_against_brute(&seg, 100_000, 11);
    // Points in acquisition order along the path, with the previous answer
    // as hint.
    let idx = StretchIndex::new(&seg);
    let mut rng = Rng(5);
    let mut hint = 0;
    for k in 0..50_000 {
        let a = k as f64 / 50_000.0 * 300.0 / 60.0;
        let r = 60.0 + rng.range(-30.0, 30.0);
        let (x, y) = (X0 + r * a.cos(), Y0 + r * a.sin());
        let full = idx.try_locate(x, y, 0.0);
        assert_eq!(idx.try_locate_near(hint, x, y, 0.0), full);
        if let Ok(l) = full {
            hint = l.stretch;
        }
    }
}

#[test]
fn tight_bend_and_street_driven_twice() {
    // A bend of radius 10 m (tighter than max_distance_m): stretch regions
    // overlap on its inner side and the nearest chord decides.
    let seg = segment(&arc(10.0, 40.0, 0.02, 8), &params()).unwrap();
    check_against_brute(&seg, 50_000, 12);
    // Out along y = 0, a U-turn of radius 8 m, back along y = 16: most
    // points are within reach of both passes.
    let out = 60.0;
    let turn = std::f64::consts::PI * 8.0;
    let path = sample(2.0 * out + turn, 8.0, 100.0, 0.02, 9, |d| {
        if d < out {
            [X0 + d, Y0, 0.0]
        } else if d < out + turn {
            let a = (d - out) / 8.0;
            [X0 + out + 8.0 * a.sin(), Y0 + 8.0 - 8.0 * a.cos(), 0.0]
        } else {
            [X0 + out - (d - out - turn), Y0 + 16.0, 0.0]
        }
    });
    let seg = segment(&path, &params()).unwrap();
    check_against_brute(&seg, 50_000, 13);
    let idx = StretchIndex::new(&seg);
    // Between the passes, the nearer one owns the point.
    let n = idx.stretch_count();
    assert!(idx.locate(X0 + 20.0, Y0 + 3.0, 0.0).unwrap().stretch < 12);
    assert!(idx.locate(X0 + 20.0, Y0 + 13.0, 0.0).unwrap().stretch > n - 13);
}

#[test]
fn segmentation_is_deterministic() {
    let a = segment(&arc(35.0, 200.0, 0.03, 21), &params()).unwrap();
    let b = segment(&arc(35.0, 200.0, 0.03, 21), &params()).unwrap();
    assert_eq!(a, b);
    let (ia, ib) = (StretchIndex::new(&a), StretchIndex::new(&b));
    let mut rng = Rng(4);
    for _ in 0..20_000 {
        let (x, y) = (X0 + rng.range(-70.0, 70.0), Y0 + rng.range(-70.0, 70.0));
        let (la, lb) = (ia.try_locate(x, y, 1.0), ib.try_locate(x, y, 1.0));
        assert_eq!(format!("{la:?}"), format!("{lb:?}"));
    }
}
