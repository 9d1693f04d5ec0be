//! Rough throughput of point → stretch assignment (not a benchmark suite).
//!
//! A 500 m S-shaped path (four arcs of radius 60 m, 100 Hz, 2 cm GNSS
//! jitter) and 2 M points within 30 m of it. Measures `try_locate` on the
//! points in random order, and `try_locate_near` on the same points in
//! acquisition order (sorted along the path, previous answer as hint).
//!
//! Run with `cargo run --release --example locate_speed`. Rates are given
//! per second of wall clock and, on Linux, per second this thread actually
//! ran (from `/proc/thread-self/schedstat`), which does not depend on what
//! else the machine is doing.

use std::hint::black_box;
use std::time::Instant;
use umbral::trajectory::{segment, PathSample, SegmentParams, StretchIndex};

/// SplitMix64: a tiny deterministic generator, so runs are comparable.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

/// Wall-clock and on-CPU time of this thread, seconds (CPU time is `None`
/// where `/proc/thread-self/schedstat` does not exist).
fn clocks() -> (Instant, Option<f64>) {
    let cpu = std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map(|ns| ns * 1e-9);
    (Instant::now(), cpu)
}

/// Rates in Mpts/s over wall clock and CPU time since `start`, and the
/// seconds used (CPU where known) to pick the best pass.
fn rates(n: usize, start: (Instant, Option<f64>)) -> (String, f64) {
    let end = clocks();
    let wall_s = (end.0 - start.0).as_secs_f64();
    let wall = n as f64 / wall_s / 1e6;
    match (start.1, end.1) {
        (Some(a), Some(b)) => (
            format!(
                "{wall:6.1} Mpts/s wall, {:6.1} Mpts/s on-CPU",
                n as f64 / (b - a) / 1e6
            ),
            b - a,
        ),
        _ => (format!("{wall:6.1} Mpts/s wall"), wall_s),
    }
}

const RADIUS: f64 = 60.0;
const ARC: f64 = 125.0;
const LENGTH: f64 = 4.0 * ARC;

/// Position and heading at arc length `s` of the S-curve: arcs alternately
/// turning left and right.
fn s_curve(s: f64) -> ([f64; 2], f64) {
    let (mut p, mut heading) = ([500_000.0, 4_600_000.0], 0.0f64);
    let mut rest = s;
    for k in 0..4 {
        let d = rest.min(ARC);
        let turn = if k % 2 == 0 { 1.0 } else { -1.0 };
        let h1 = heading + turn * d / RADIUS;
        // Chord of the arc travelled so far in this piece.
        let chord = 2.0 * RADIUS * (d / (2.0 * RADIUS)).sin();
        let mid = 0.5 * (heading + h1);
        p = [p[0] + chord * mid.cos(), p[1] + chord * mid.sin()];
        heading = h1;
        rest -= d;
        if rest <= 0.0 {
            break;
        }
    }
    (p, heading)
}

fn main() {
    let mut rng = Rng(2018);
    let speed = 8.0;
    let hz = 100.0;
    let n_samples = (LENGTH / speed * hz) as usize;
    let path: Vec<PathSample> = (0..=n_samples)
        .map(|k| {
            let t = k as f64 / hz;
            let (p, _) = s_curve((t * speed).min(LENGTH));
            // Uniform jitter of ±3.5 cm: about 2 cm standard deviation.
            PathSample::timed(
                t,
                p[0] + rng.range(-0.035, 0.035),
                p[1] + rng.range(-0.035, 0.035),
                40.0 + rng.range(-0.035, 0.035),
            )
        })
        .collect();

    let t0 = Instant::now();
    let seg = segment(&path, &SegmentParams::default()).expect("segmentation");
    let idx = StretchIndex::new(&seg);
    let build = t0.elapsed();

    let n = 2_000_000;
    let mut pts: Vec<(f64, [f64; 3])> = (0..n)
        .map(|_| {
            let s = rng.range(-5.0, LENGTH + 5.0);
            let (p, h) = s_curve(s.clamp(0.0, LENGTH));
            let off = s - s.clamp(0.0, LENGTH);
            let across = rng.range(-30.0, 30.0);
            let x = p[0] + off * h.cos() - across * h.sin();
            let y = p[1] + off * h.sin() + across * h.cos();
            (s, [x, y, 40.0 + rng.range(-1.0, 15.0)])
        })
        .collect();

    // Best of three passes: the first pays for warming caches and clocks.
    let mut random = String::new();
    let mut ordered = String::new();
    let mut owned = 0usize;
    let mut best = (f64::INFINITY, f64::INFINITY);
    for _ in 0..3 {
        let t = clocks();
        owned = 0;
        for (_, p) in &pts {
            if let Ok(l) = black_box(idx.try_locate(p[0], p[1], p[2])) {
                owned += 1;
                black_box(l.along);
            }
        }
        let (r, secs) = rates(n, t);
        if secs < best.0 {
            best.0 = secs;
            random = r;
        }
    }

    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    for _ in 0..3 {
        let t = clocks();
        let mut hint = 0;
        let mut owned_near = 0usize;
        for (_, p) in &pts {
            if let Ok(l) = black_box(idx.try_locate_near(hint, p[0], p[1], p[2])) {
                hint = l.stretch;
                owned_near += 1;
            }
        }
        let (r, secs) = rates(n, t);
        assert_eq!(owned, owned_near);
        if secs < best.1 {
            best.1 = secs;
            ordered = r;
        }
    }

    println!(
        "path {:.1} m, {} samples -> {} stretches; segment + index in {:.1} ms",
        seg.length_m(),
        path.len(),
        idx.stretch_count(),
        build.as_secs_f64() * 1e3
    );
    println!("{n} points, {owned} in a stretch (the rest farther than 25 m or beyond the ends)");
    println!("locate, random order:    {random}");
    println!("locate_near, path order: {ordered}");
}
