//! The streaming engine end to end, on one small simulated street (30 m):
//! a step cut by a stretch border is found whole; the same points as one
//! file, as 4 time-ordered files and as 4 spatially sorted tiles give the
//! same steps and labels; the thread count changes no byte; and the
//! stretches held at once stay bounded by the closing reach, not by the
//! street.

use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use umbral::io::las_writer::LasWriter;
use umbral::io::open_cloud;
use umbral::io::trajectory::{read_trajectory, TrajectoryOptions};
use umbral::model::PointColumns;
use umbral::trajectory::{segment, PathSample, SegmentParams};

const BIN: &str = env!("CARGO_BIN_EXE_umbral");

fn sim_config() -> umbral::sim::SimConfig {
    let mut cfg = umbral::sim::SimConfig {
        seed: 3,
        ..Default::default()
    };
    cfg.street.length = 30.0;
    cfg.scanner.density_scale = 0.25;
    cfg
}

/// The simulated street, made once per test binary.
fn street() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let _ = umbral::sim::run(&sim_config(), &dir, false).unwrap();
        dir
    })
}

fn read_all(path: &Path) -> PointColumns {
    let mut src = open_cloud(path).unwrap();
    let mut all = PointColumns::default();
    let mut c = PointColumns::default();
    while src.read_chunk(1 << 20, &mut c).unwrap() > 0 {
        all.append(&c);
    }
    all
}

fn write_cloud(path: &Path, pts: &PointColumns) {
    let mut w = LasWriter::create(path, &umbral::sim::cloud_writer_config(&sim_config())).unwrap();
    w.write(pts).unwrap();
    let _ = w.finish().unwrap();
}

/// The street's cloud as 4 time-ordered pieces and as 4 tiles along the
/// street, each sorted by x then y (not in time order), given in a
/// scrambled order. Made once.
fn layouts() -> &'static (Vec<PathBuf>, Vec<PathBuf>) {
    static L: OnceLock<(Vec<PathBuf>, Vec<PathBuf>)> = OnceLock::new();
    L.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let all = read_all(&street().join("cloud.laz"));
        let n = all.len();
        let mut pieces = Vec::new();
        for k in 0..4 {
            let idx: Vec<usize> = (k * n / 4..(k + 1) * n / 4).collect();
            let p = dir.join(format!("piece-{k}.laz"));
            write_cloud(&p, &all.select(&idx));
            pieces.push(p);
        }
        // Along-street coordinate: the street runs from the first to the
        // last trajectory sample.
        let traj = read_trajectory(
            &street().join("trajectory.csv"),
            &TrajectoryOptions::default(),
        )
        .unwrap();
        let (a, b) = (&traj.points[0], traj.points.last().unwrap());
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len = dx.hypot(dy);
        let along = |i: usize| ((all.x[i] - a.x) * dx + (all.y[i] - a.y) * dy) / len;
        let mut tiles = Vec::new();
        for k in [2usize, 0, 3, 1] {
            let lo = if k == 0 {
                f64::NEG_INFINITY
            } else {
                len * k as f64 / 4.0
            };
            let hi = if k == 3 {
                f64::INFINITY
            } else {
                len * (k + 1) as f64 / 4.0
            };
            let mut idx: Vec<usize> = (0..n).filter(|&i| (lo..hi).contains(&along(i))).collect();
            idx.sort_by(|&p, &q| {
                all.x[p]
                    .total_cmp(&all.x[q])
                    .then(all.y[p].total_cmp(&all.y[q]))
            });
            let p = dir.join(format!("tile-{k}.laz"));
            write_cloud(&p, &all.select(&idx));
            tiles.push(p);
        }
        (pieces, tiles)
    })
}

fn diagnose(clouds: &[PathBuf], out: &Path, extra: &[&str]) -> Value {
    let o = Command::new(BIN)
        .arg("diagnose")
        .args(clouds)
        .arg("--trajectory")
        .arg(street().join("trajectory.csv"))
        .arg("--out")
        .arg(out)
        .args(if extra.contains(&"--points") {
            &[][..]
        } else {
            &["--points", "all"][..]
        })
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// Every output point as (time, x, y, z) bits and its label, sorted.
fn labelled_points(out: &Path) -> Vec<([u64; 4], u8)> {
    let c = read_all(&out.join("points.laz"));
    let l = c.extra("umbral_label").unwrap();
    let mut v: Vec<([u64; 4], u8)> = (0..c.len())
        .map(|i| {
            (
                [c.gps_time[i], c.x[i], c.y[i], c.z[i]].map(f64::to_bits),
                l[i] as u8,
            )
        })
        .collect();
    v.sort_unstable();
    v
}

fn one_file_run() -> &'static (PathBuf, Value) {
    static R: OnceLock<(PathBuf, Value)> = OnceLock::new();
    R.get_or_init(|| {
        let out = tempfile::tempdir().unwrap().keep();
        let s = diagnose(&[street().join("cloud.laz")], &out, &["--threads", "1"]);
        (out, s)
    })
}

#[test]
fn one_file_four_time_pieces_and_four_tiles_agree() {
    let (one, s1) = one_file_run();
    let (pieces, tiles) = layouts();
    let base = tempfile::tempdir().unwrap();
    let (dp, dt) = (base.path().join("pieces"), base.path().join("tiles"));
    let sp = diagnose(pieces, &dp, &[]);
    let st = diagnose(tiles, &dt, &[]);
    assert!(
        s1["counts"]["steps"].as_u64().unwrap() > 0,
        "the street has barrier steps"
    );
    let truth = labelled_points(one);
    for (dir, s, what) in [(&dp, &sp, "4 time-ordered files"), (&dt, &st, "4 tiles")] {
        for f in ["steps.csv", "steps.geojson"] {
            assert_eq!(
                std::fs::read(one.join(f)).unwrap(),
                std::fs::read(dir.join(f)).unwrap(),
                "{f}: one file vs {what}"
            );
        }
        assert_eq!(s1["counts"], s["counts"], "counts: one file vs {what}");
        assert_eq!(s["counts"]["dropped"]["late"], 0);
        assert!(truth == labelled_points(dir), "labels: one file vs {what}");
    }
    // The tiles were read along the street (2, 0, 3, 1 on the command
    // line: positions 1, 3, 0, 2), and spatially sorted tiles close their
    // stretches as they end.
    assert_eq!(st["engine"]["read_order"], serde_json::json!([1, 3, 0, 2]));
    assert_eq!(st["engine"]["closed_by_time"], 0);
}

#[test]
fn threads_change_no_byte_on_tiles_and_on_time_closing() {
    let (_, tiles) = layouts();
    let cfg = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(
        cfg.path(),
        "[segmentation]\nvector_length_m = 2.0\nmax_distance_m = 12.0\n",
    )
    .unwrap();
    let c = cfg.path().to_str().unwrap();
    let cases: [(Vec<PathBuf>, Vec<&str>); 2] = [
        (tiles.clone(), vec![]),
        (vec![street().join("cloud.laz")], vec!["--config", c]),
    ];
    for (clouds, extra) in cases {
        let base = tempfile::tempdir().unwrap();
        let mut sums = Vec::new();
        for t in ["1", "2"] {
            let mut args = extra.clone();
            args.extend(["--threads", t]);
            let s = diagnose(&clouds, &base.path().join(t), &args);
            sums.push(s);
        }
        for f in [
            "points.laz",
            "steps.geojson",
            "steps.csv",
            "config.toml",
            "profile.toml",
        ] {
            assert!(
                std::fs::read(base.path().join("1").join(f)).unwrap()
                    == std::fs::read(base.path().join("2").join(f)).unwrap(),
                "{f} differs between --threads 1 and 2"
            );
        }
        for s in &mut sums {
            let _ = s.as_object_mut().unwrap().remove("run");
        }
        assert_eq!(sums[0], sums[1]);
    }
}

#[test]
fn stretches_in_flight_stay_bounded_by_the_closing_reach() {
    // 1 m stretches, points kept within 6 m of the path: a stretch closes
    // once the scanner is 6.5 m (max distance + overlap) past its end, so
    // about 13 stretches are open at once, whatever the street's length.
    let cfg = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(
        cfg.path(),
        "[segmentation]\nvector_length_m = 1.0\nmax_distance_m = 6.0\noverlap_m = 0.5\n",
    )
    .unwrap();
    let out = tempfile::tempdir().unwrap();
    let s = diagnose(
        &[street().join("cloud.laz")],
        out.path(),
        &["--config", cfg.path().to_str().unwrap(), "--points", "none"],
    );
    let n = s["counts"]["stretches"].as_u64().unwrap();
    let e = &s["engine"];
    let open = e["max_open_stretches"].as_u64().unwrap();
    assert!(n >= 28, "{n} stretches");
    // Open at once: those the scanner already sees ahead of it (at most
    // max_distance_m ahead, by the same 45° bound) and those it has not
    // yet left 6.5 m behind, plus the one it is in, its overlap neighbour
    // and one chunk (65 536 points, ~1.3 m of street here) of slack.
    assert!(open <= 6 + 7 + 4, "{open} stretches open of {n}");
    assert!(e["closed_by_time"].as_u64().unwrap() >= n / 2, "{e}");
    assert_eq!(s["counts"]["dropped"]["late"], 0);
    let threads = s["run"]["threads"].as_u64().unwrap();
    let flight = s["run"]["max_in_flight"].as_u64().unwrap();
    assert!(flight <= open + 2 * threads, "{flight} in flight");
}

#[test]
fn a_step_cut_by_a_stretch_border_is_found_whole() {
    let truth: Value =
        serde_json::from_str(&std::fs::read_to_string(street().join("truth.json")).unwrap())
            .unwrap();
    let traj = read_trajectory(
        &street().join("trajectory.csv"),
        &TrajectoryOptions::default(),
    )
    .unwrap();
    let samples: Vec<PathSample> = traj
        .points
        .iter()
        .map(|p| PathSample::timed(p.time, p.x, p.y, p.z))
        .collect();
    // A door-wide barrier step in full view (an occluding car makes the
    // detector's width short whatever the engine does).
    let steps: Vec<&Value> = truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| {
            e["kind"] == "step"
                && e["paper_barrier"] == true
                && e["occluders"].as_array().is_some_and(|o| o.is_empty())
                && (0.9..2.5).contains(&e["width"].as_f64().unwrap())
        })
        .collect();
    assert!(!steps.is_empty(), "the street has a door-wide step");
    // The vector length whose cutting plane passes closest to the middle
    // of one of them (the plane through a stretch's end node is
    // perpendicular to the path there).
    let mut best: Option<(f64, f64, &Value)> = None;
    for k in 0..=100 {
        let l = 3.0 + 0.05 * k as f64;
        let params = SegmentParams {
            vector_length_m: l,
            ..SegmentParams::default()
        };
        let seg = segment(&samples, &params).unwrap();
        for e in &steps {
            let (x, y) = (e["x"].as_f64().unwrap(), e["y"].as_f64().unwrap());
            for f in seg.stretches() {
                let d = f.to_local([x, y, f.origin[2]])[0] - f.length_m();
                if best.is_none_or(|b| d.abs() < b.0) {
                    best = Some((d.abs(), l, e));
                }
            }
        }
    }
    let (off, l, e) = best.unwrap();
    assert!(off < 0.05, "no vector length cuts a step in its middle");
    let out = tempfile::tempdir().unwrap();
    let cfg = out.path().join("seg.toml");
    std::fs::write(&cfg, format!("[segmentation]\nvector_length_m = {l}\n")).unwrap();
    let run = out.path().join("run");
    let s = diagnose(
        &[street().join("cloud.laz")],
        &run,
        &["--config", cfg.to_str().unwrap(), "--points", "steps"],
    );
    assert!(s["counts"]["border_joins"].as_u64().unwrap() >= 1);
    let csv = std::fs::read_to_string(run.join("steps.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (x, y) = (e["x"].as_f64().unwrap(), e["y"].as_f64().unwrap());
    let found: Vec<HashMap<&str, f64>> = lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            ["x", "y", "width_m"]
                .into_iter()
                .map(|k| (k, v[col(k)].parse::<f64>().unwrap()))
                .collect()
        })
        .filter(|m: &HashMap<&str, f64>| (m["x"] - x).hypot(m["y"] - y) < 1.0)
        .collect();
    assert_eq!(
        found.len(),
        1,
        "one barrier step at the cut entrance: {csv}"
    );
    let w = found[0]["width_m"];
    let true_w = e["width"].as_f64().unwrap();
    assert!(
        (w - true_w).abs() <= 0.1,
        "width {w:.3} m, true {true_w:.3} m"
    );
}

/// Raw records of a LAS/LAZ file, one `Vec` per point, in file order.
fn raw_records(path: &Path) -> Vec<Vec<u8>> {
    let mut src = umbral::io::las::LasSource::open(path).unwrap();
    let len = src.raw_layout().record_len;
    let mut out = Vec::new();
    let mut buf = Vec::new();
    while src.read_raw_chunk(1 << 16, &mut buf).unwrap() > 0 {
        out.extend(buf.chunks_exact(len).map(<[u8]>::to_vec));
    }
    out
}

#[test]
fn carried_roi_records_are_the_records_of_the_second_pass() {
    // `--points roi` writes points.laz from the records the streaming pass
    // carried (no second decode); `--points all` reads the input again.
    // The ROI points of the latter, bytes and label, are the former's.
    let (all, _) = one_file_run();
    let (_, tiles) = layouts();
    let base = tempfile::tempdir().unwrap();
    let (one, tl) = (base.path().join("one"), base.path().join("tiles"));
    let s = diagnose(
        &[street().join("cloud.laz")],
        &one,
        &["--points", "roi", "--threads", "1"],
    );
    let st = diagnose(tiles, &tl, &["--points", "roi", "--threads", "2"]);
    let mut want: Vec<Vec<u8>> = raw_records(&all.join("points.laz"))
        .into_iter()
        .filter(|r| *r.last().unwrap() != 0)
        .collect();
    let mut got = raw_records(&one.join("points.laz"));
    assert!(got.len() > 1000, "{} ROI points", got.len());
    assert_eq!(
        s["counts"]["points_written"].as_u64(),
        Some(got.len() as u64)
    );
    assert_eq!(s["counts"]["in_roi"].as_u64(), Some(got.len() as u64));
    want.sort_unstable();
    got.sort_unstable();
    assert!(got == want, "carried records differ from the second pass's");
    // Stretch order, canonical within: the same file from 4 tiles read
    // with 2 threads, and no spool left behind.
    assert!(
        std::fs::read(one.join("points.laz")).unwrap()
            == std::fs::read(tl.join("points.laz")).unwrap(),
        "points.laz: one file (1 thread) vs 4 tiles (2 threads)"
    );
    assert_eq!(s["counts"], st["counts"]);
    for d in [&one, &tl] {
        let left: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with(".umbral"))
            .collect();
        assert!(left.is_empty(), "left in {}: {left:?}", d.display());
    }
}
