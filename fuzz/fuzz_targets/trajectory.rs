//! Trajectory files: `read_trajectory` on the fuzz input, with the default
//! options, with a path without time allowed, and with the column map and
//! delimiter of optional directives in the input's first lines (comment
//! lines, which the reader skips): `#cols time=0,x=1,y=2,z=3` (parsed by
//! `ColumnMap::parse`, as the CLI's `--traj-columns`) and `#delim ;`.
//! A trajectory that is accepted must hold what the reader promises: at
//! least 2 samples, finite coordinates, strictly increasing times, gaps
//! longer than the limit. Any panic or an error that does not name the file
//! is a failure.
#![no_main]

use libfuzzer_sys::fuzz_target;
use umbral::io::trajectory::{read_trajectory, ColumnMap, Trajectory, TrajectoryOptions};

fn check(t: &Trajectory, opts: &TrajectoryOptions) {
    assert!(t.points.len() >= 2, "accepted {} samples", t.points.len());
    for p in &t.points {
        assert!(
            p.x.is_finite() && p.y.is_finite() && p.z.is_finite(),
            "accepted a non-finite sample {p:?}"
        );
        for a in [p.roll, p.pitch, p.heading].into_iter().flatten() {
            assert!(a.is_finite(), "accepted a non-finite angle {p:?}");
        }
        assert_eq!(p.time.is_nan(), !t.has_time, "time of {p:?}");
    }
    if t.has_time {
        for w in t.points.windows(2) {
            assert!(w[0].time.is_finite() && w[1].time.is_finite());
            assert!(w[1].time > w[0].time, "times not increasing: {w:?}");
        }
        for g in &t.gaps {
            assert!(g.duration_s() > opts.max_gap_s, "gap {g:?}");
        }
    } else {
        assert!(opts.allow_no_time, "a path without time was accepted");
        assert!(t.gaps.is_empty());
    }
    let _ = t.length_m();
    let _ = t.bounds();
    let _ = t.time_range();
}

fuzz_target!(|data: &[u8]| {
    let path = umbral_fuzz::write_scratch("trajectory.csv", data);
    let mut variants = vec![
        TrajectoryOptions::default(),
        TrajectoryOptions {
            allow_no_time: true,
            max_gap_s: 0.05,
            ..TrajectoryOptions::default()
        },
    ];
    let text = String::from_utf8_lossy(data);
    let mut directed = TrajectoryOptions::default();
    let mut any = false;
    for line in text.lines().take(3) {
        if let Some(map) = line.strip_prefix("#cols ") {
            match ColumnMap::parse(map) {
                Ok(m) => {
                    directed.allow_no_time = m.time.is_none();
                    directed.columns = Some(m);
                    any = true;
                }
                Err(e) => {
                    // A map error is a usage error about the option.
                    assert_eq!(e.exit_code(), 2, "{e}");
                    assert!(matches!(e, umbral::Error::Usage(_)), "{e:?}");
                }
            }
        } else if let Some(d) = line.strip_prefix("#delim ") {
            if let Some(c) = d.chars().next() {
                directed.delimiter = Some(c);
                any = true;
            }
        }
    }
    if any {
        variants.push(directed);
    }
    for opts in &variants {
        match read_trajectory(&path, opts) {
            Ok(t) => check(&t, opts),
            Err(e) => umbral_fuzz::check_error(&e, &path),
        }
    }
});
