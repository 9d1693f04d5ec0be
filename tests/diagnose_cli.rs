//! End-to-end tests of `umbral diagnose` and `umbral evaluate`: the binary
//! run on a small simulated street (30 m, a quarter of the default density)
//! and on hand-made LAS files. Written to hold for the placeholder detector
//! (no steps) and for the real one: counts are checked for consistency,
//! never for being zero.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use umbral::io::las::LasSource;
use umbral::io::las_writer::{ExtraDataType, ExtraFieldDef, LasWriter, LasWriterConfig};
use umbral::io::open_cloud;
use umbral::model::{ExtraColumn, PointColumns};

const BIN: &str = env!("CARGO_BIN_EXE_umbral");

/// The simulated street, made once per test binary.
fn street() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let mut cfg = umbral::sim::SimConfig {
            seed: 11,
            ..Default::default()
        };
        cfg.street.length = 30.0;
        cfg.scanner.density_scale = 0.25;
        let _ = umbral::sim::run(&cfg, &dir, false).unwrap();
        dir
    })
}

/// A `--points all` run with 1 and one with 2 threads, made once.
fn runs() -> &'static (PathBuf, PathBuf) {
    static RUNS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    RUNS.get_or_init(|| {
        let base = tempfile::tempdir().unwrap().keep();
        let (a, b) = (base.join("t1"), base.join("t2"));
        for (dir, threads) in [(&a, "1"), (&b, "2")] {
            let out = diagnose(&[
                "--threads",
                threads,
                "--points",
                "all",
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        (a, b)
    })
}

fn diagnose(extra: &[&str]) -> std::process::Output {
    let s = street();
    Command::new(BIN)
        .arg("diagnose")
        .arg(s.join("cloud.laz"))
        .arg("--trajectory")
        .arg(s.join("trajectory.csv"))
        .args(extra)
        .output()
        .unwrap()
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

fn raw_records(path: &Path) -> (usize, Vec<u8>) {
    let mut src = LasSource::open(path).unwrap();
    let len = src.raw_layout().record_len;
    let mut all = Vec::new();
    let mut buf = Vec::new();
    while src.read_raw_chunk(1 << 16, &mut buf).unwrap() > 0 {
        all.extend_from_slice(&buf);
    }
    (len, all)
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn every_file_is_written_and_points_keep_their_attributes() {
    let (dir, _) = runs();
    for f in [
        "points.laz",
        "steps.geojson",
        "steps.csv",
        "entrances.geojson",
        "entrances-source.geojson",
        "entrances.csv",
        "summary.json",
        "config.toml",
        "profile.toml",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    assert!(std::fs::read_dir(dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .ends_with(".tmp")));
    let input = read_all(&street().join("cloud.laz"));
    let output = read_all(&dir.join("points.laz"));
    // --points all: every point, in input order.
    assert_eq!(output.len(), input.len());
    assert_eq!(output.x, input.x);
    assert_eq!(output.y, input.y);
    assert_eq!(output.z, input.z);
    assert_eq!(output.gps_time, input.gps_time);
    assert_eq!(output.intensity, input.intensity);
    assert_eq!(output.classification, input.classification);
    assert_eq!(output.return_number, input.return_number);
    assert_eq!(output.number_of_returns, input.number_of_returns);
    assert_eq!(output.point_source_id, input.point_source_id);
    for e in &input.extra {
        assert_eq!(
            output.extra(&e.name),
            Some(e.values.as_slice()),
            "{}",
            e.name
        );
    }
    let labels = output.extra("umbral_label").expect("umbral_label");
    assert!(labels.iter().all(|l| (0.0..=8.0).contains(l)));
    // Byte for byte: every attribute of the record, then the label byte.
    let (li, ri) = raw_records(&street().join("cloud.laz"));
    let (lo, ro) = raw_records(&dir.join("points.laz"));
    assert_eq!(lo, li + 1);
    for (k, (a, b)) in ri.chunks_exact(li).zip(ro.chunks_exact(lo)).enumerate() {
        assert_eq!(a, &b[..li], "record {k}");
        assert_eq!(f64::from(b[li]), labels[k]);
    }
    let info = open_cloud(&dir.join("points.laz")).unwrap().info().clone();
    let src = open_cloud(&street().join("cloud.laz"))
        .unwrap()
        .info()
        .clone();
    assert_eq!(info.crs, src.crs);
    assert_eq!(info.gps_time_type, src.gps_time_type);
    assert_eq!(info.point_format, src.point_format);
}

#[test]
fn summary_counts_add_up_and_steps_are_in_lon_lat() {
    let (dir, _) = runs();
    let s = summary(dir);
    let c = &s["counts"];
    let n = |k: &str| c[k].as_u64().unwrap();
    let read = n("points_read");
    assert_eq!(read, read_all(&street().join("cloud.laz")).len() as u64);
    let d = &c["dropped"];
    let dropped: u64 = ["before_start", "after_end", "too_far", "in_lane", "late"]
        .iter()
        .map(|k| d[k].as_u64().unwrap())
        .sum();
    assert_eq!(n("points_in_stretches") + dropped, read);
    let labels: Vec<u64> = c["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(labels.iter().sum::<u64>(), read);
    assert_eq!(n("in_roi"), labels[1..].iter().sum::<u64>());
    assert_eq!(n("step_points"), labels[5]);
    assert_eq!(n("points_written"), read);
    assert!(n("steps") <= n("candidate_steps"));
    assert!(n("stretches") >= 5);
    assert!(s["run"]["peak_rss_bytes"].as_u64().unwrap() > 0);
    assert!(s["config"]["segmentation"]["vector_length_m"].is_number());
    assert_eq!(s["profile"]["name"], "paper");
    assert_eq!(s["crs"]["epsg"], 25829);

    let g: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("steps.geojson")).unwrap()).unwrap();
    assert_eq!(g["type"], "FeatureCollection");
    let feats = g["features"].as_array().unwrap();
    // Barrier steps, and the steps demoted for being lower than the
    // detectable height (kept, flagged, not counted as steps).
    assert_eq!(feats.len() as u64, n("steps") + n("below_detectable_steps"));
    let barriers = feats
        .iter()
        .filter(|f| f["properties"]["barrier"] == Value::Bool(true))
        .count();
    assert_eq!(barriers as u64, n("steps"));
    for f in feats {
        let pr = &f["properties"];
        // Listed: barriers, and the steps demoted below the detectable
        // height (below it, and not well supported by their own evidence).
        let demoted =
            pr["below_detectable"].as_bool().unwrap() && !pr["well_supported"].as_bool().unwrap();
        assert_eq!(pr["barrier"].as_bool(), Some(!demoted));
        assert_eq!(f["geometry"]["type"], "LineString");
        for p in f["geometry"]["coordinates"].as_array().unwrap() {
            let (lon, lat) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            assert!(
                (-9.0..-8.4).contains(&lon) && (42.0..42.5).contains(&lat),
                "{lon} {lat}"
            );
        }
        let pr = &f["properties"];
        // At least the profile's 0.8 m, or narrower than a door of at
        // least 0.8 m that it leaves no step-free passage through.
        let w = pr["width_m"].as_f64().unwrap();
        match pr["door_width_m"].as_f64() {
            None => assert!(w >= 0.8 - 1e-6, "{w}"),
            Some(door) => assert!(w < 0.8 && door >= 0.8 - 1e-6 && w < door, "{w} {door}"),
        }
        assert!(
            pr["height_m"]["max"].as_f64().unwrap() >= pr["height_m"]["median"].as_f64().unwrap()
        );
        assert_eq!(pr["profile"], "paper");
    }
    let csv = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, feats.len() as u64 + 1);
    assert!(csv.starts_with("id,stretch,side,x,y,"));
    // The step points of the file are exactly the barrier steps' points.
    let out = read_all(&dir.join("points.laz"));
    let fives = out
        .extra("umbral_label")
        .unwrap()
        .iter()
        .filter(|l| **l == 5.0)
        .count() as u64;
    assert_eq!(fives, n("step_points"));
}

#[test]
fn outputs_do_not_depend_on_threads() {
    let (a, b) = runs();
    for f in [
        "points.laz",
        "steps.geojson",
        "steps.csv",
        "entrances.geojson",
        "entrances-source.geojson",
        "entrances.csv",
        "config.toml",
        "profile.toml",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between --threads 1 and 2");
    }
    let (mut x, mut y) = (summary(a), summary(b));
    for s in [&mut x, &mut y] {
        let _ = s.as_object_mut().unwrap().remove("run");
    }
    assert_eq!(x, y);
}

#[test]
fn roi_points_with_the_written_config_and_profile() {
    let (dir, _) = runs();
    let out = tempfile::tempdir().unwrap();
    let o = diagnose(&[
        "--out",
        out.path().to_str().unwrap(),
        "--config",
        dir.join("config.toml").to_str().unwrap(),
        "--profile",
        dir.join("profile.toml").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(out.path());
    assert_eq!(s["config"], summary(dir)["config"]);
    assert_eq!(s["profile"], summary(dir)["profile"]);
    let pts = read_all(&out.path().join("points.laz"));
    assert_eq!(pts.len() as u64, s["counts"]["in_roi"].as_u64().unwrap());
    assert!(pts
        .extra("umbral_label")
        .is_none_or(|l| l.iter().all(|v| *v != 0.0)));
    // And the evaluation of it prints Table 3's columns.
    let e = Command::new(BIN)
        .args(["evaluate", "--prediction"])
        .arg(out.path())
        .arg("--reference")
        .arg(street().join("cloud.laz"))
        .output()
        .unwrap();
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let text = String::from_utf8_lossy(&e.stdout);
    for w in ["TP", "FP", "FN", "precision", "recall", "F1", "entrances:"] {
        assert!(text.contains(w), "{text}");
    }
}

fn write_las(path: &Path, pts: &[(f64, f64, f64, f64)], field: &str, values: &[f64]) {
    let mut c = PointColumns::default();
    for (x, y, z, t) in pts {
        c.x.push(*x);
        c.y.push(*y);
        c.z.push(*z);
        c.gps_time.push(*t);
    }
    c.extra = vec![ExtraColumn {
        name: field.into(),
        values: values.to_vec(),
    }];
    let cfg = LasWriterConfig {
        offset: [520_000.0, 4_670_000.0, 0.0],
        extra_fields: vec![ExtraFieldDef::new(field, ExtraDataType::U8, "")],
        ..LasWriterConfig::default()
    };
    let mut w = LasWriter::create(path, &cfg).unwrap();
    w.write(&c).unwrap();
    let _ = w.finish().unwrap();
}

#[test]
fn evaluate_counts_a_hand_made_pair_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let pt = |k: usize| {
        (
            520_000.0 + k as f64 * 0.1,
            4_670_000.0 + 0.5,
            20.0,
            4.5e8 + k as f64 * 0.01,
        )
    };
    let all: Vec<_> = (0..10).map(pt).collect();
    // Reference: points 0..5 are risers (5), the rest façade (4).
    let truth: Vec<f64> = (0..10).map(|k| if k < 5 { 5.0 } else { 4.0 }).collect();
    write_las(&dir.path().join("ref.las"), &all, "umbral_truth", &truth);
    // Prediction, in reverse order and without points 0, 1, 8, 9: 2..5 and
    // 5, 6 predicted barrier (3 TP, 2 FP), 7 ROI only, plus one barrier
    // point the reference does not have (1 more FP). 0 and 1 are FN.
    let pred_dir = dir.path().join("pred");
    std::fs::create_dir(&pred_dir).unwrap();
    let mut pts: Vec<_> = (2..8).rev().map(pt).collect();
    let mut labels: Vec<f64> = (2..8)
        .rev()
        .map(|k| if k < 7 { 5.0 } else { 1.0 })
        .collect();
    pts.push((520_050.0, 4_670_000.0, 20.0, 4.5e8 + 99.0));
    labels.push(5.0);
    write_las(&pred_dir.join("points.laz"), &pts, "umbral_label", &labels);
    let o = Command::new(BIN)
        .args(["evaluate", "--json", "--prediction"])
        .arg(&pred_dir)
        .arg("--reference")
        .arg(dir.path().join("ref.las"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let p = &v["points"];
    assert_eq!(
        (p["tp"].as_u64(), p["fp"].as_u64(), p["fn_"].as_u64()),
        (Some(3), Some(3), Some(2))
    );
    assert!((p["precision"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert!((p["recall"].as_f64().unwrap() - 0.6).abs() < 1e-12);
    assert_eq!(p["unmatched_predicted_positives"], 1);
    // The two matched false positives are façade points of the reference
    // (the unmatched one has no reference label).
    assert_eq!(p["fp_reference_labels"], serde_json::json!([0, 0, 0, 0, 2]));
    assert!(v["entrances"].is_null());
}

fn expect_bad_input(o: &std::process::Output, names: &str, says: &str) {
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(names) && err.contains(says), "{err}");
}

/// The street's trajectory with times and positions changed.
fn altered_trajectory(
    dir: &Path,
    name: &str,
    dt: f64,
    dx: f64,
    time: impl Fn(f64) -> f64,
) -> PathBuf {
    let text = std::fs::read_to_string(street().join("trajectory.csv")).unwrap();
    let mut out = String::new();
    for (k, line) in text.lines().enumerate() {
        if k == 0 {
            out.push_str(line);
        } else {
            let mut f: Vec<String> = line.split(',').map(String::from).collect();
            let t: f64 = f[0].parse().unwrap();
            let x: f64 = f[1].parse().unwrap();
            f[0] = format!("{:.6}", time(t) + dt);
            f[1] = format!("{:.4}", x + dx);
            out.push_str(&f.join(","));
        }
        out.push('\n');
    }
    let p = dir.join(name);
    std::fs::write(&p, out).unwrap();
    p
}

fn diagnose_with(traj: &Path, out: &Path) -> std::process::Output {
    Command::new(BIN)
        .arg("diagnose")
        .arg(street().join("cloud.laz"))
        .arg("--trajectory")
        .arg(traj)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn bad_inputs_exit_2_with_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let missing = dir.path().join("nowhere.csv");
    expect_bad_input(&diagnose_with(&missing, &out), "nowhere.csv", "not found");
    // Same time base, an hour later: no overlap.
    let later = altered_trajectory(dir.path(), "later.csv", 3600.0, 0.0, |t| t);
    expect_bad_input(&diagnose_with(&later, &out), "later.csv", "does not cover");
    // Week seconds that no conversion brings onto the cloud's times.
    let week = altered_trajectory(dir.path(), "week.csv", 0.0, 0.0, |t| t - 457_690_000.0);
    expect_bad_input(&diagnose_with(&week, &out), "week.csv", "does not cover");
    // 5 km away: another CRS.
    let far = altered_trajectory(dir.path(), "far.csv", 0.0, 5000.0, |t| t);
    expect_bad_input(&diagnose_with(&far, &out), "cloud.laz", "same CRS");
    assert!(!out.join("summary.json").exists());
}
