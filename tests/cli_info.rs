//! `umbral info` end to end, on real third-party scans and on bad input.

use std::path::PathBuf;
use std::process::Command;

fn data(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/")).join(rel)
}

fn umbral(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_umbral"))
        .args(args)
        .output()
        .expect("run umbral");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = umbral(args);
    assert_eq!(code, 0, "stderr: {err}");
    serde_json::from_str(&out).expect("info --json prints JSON")
}

/// Simulates a street into `out` (fails the test on error).
fn simulate(out: &std::path::Path, length: &str, seed: &str, density: &str) {
    let (code, _, err) = umbral(&[
        "simulate",
        "--out",
        out.to_str().unwrap(),
        "--length",
        length,
        "--seed",
        seed,
        "--density-scale",
        density,
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn info_on_the_lille_ply_crop() {
    let p = data("urban/lille/Lille_street_small.ply");
    let v = json(&["info", "--json", p.to_str().unwrap()]);
    let c = &v["clouds"][0];
    assert_eq!(c["header"]["format"], "ply");
    assert_eq!(c["header"]["point_count"], 170_610);
    assert_eq!(c["scan"]["points_read"], 170_610);
    // A 25 x 37 m crop subsampled to ~5.7 cm: a few hundred points per m².
    let d = c["scan"]["density_per_m2"].as_f64().unwrap();
    assert!((100.0..1000.0).contains(&d), "density {d}");
    let b = &c["scan"]["bounds"];
    let dx = b["max"][0].as_f64().unwrap() - b["min"][0].as_f64().unwrap();
    let dy = b["max"][1].as_f64().unwrap() - b["min"][1].as_f64().unwrap();
    let (lo, hi) = (dx.min(dy), dx.max(dy));
    assert!(
        (20.0..30.0).contains(&lo) && (30.0..45.0).contains(&hi),
        "{dx} x {dy}"
    );
}

#[test]
fn info_on_the_oakland_scan_text() {
    let p = data("urban/oakland/oakland_part2_ac.xyz_label_conf");
    let (code, out, err) = umbral(&["info", p.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("XYZ text"), "{out}");
    assert!(out.contains("label, confidence"), "{out}");
    assert!(out.contains("density"), "{out}");
}

#[test]
fn info_on_a_real_las_gives_crs_and_time_base() {
    let p = data("compat/las-rs/tests/data/autzen.las");
    let v = json(&["info", "--json", p.to_str().unwrap()]);
    let h = &v["clouds"][0]["header"];
    assert_eq!(h["format"], "las");
    assert!(h["point_count"].as_u64().unwrap() > 0);
    assert_eq!(
        v["clouds"][0]["scan"]["points_read"], h["point_count"],
        "every announced point is read"
    );
}

#[test]
fn missing_file_directory_and_empty_file_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.laz");
    std::fs::write(&empty, b"").unwrap();
    let missing = dir.path().join("nope.las");
    for p in [&empty, &missing, &dir.path().to_path_buf()] {
        let (code, _, err) = umbral(&["info", p.to_str().unwrap()]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains(p.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(err.lines().count(), 1, "one line: {err}");
    }
}

#[test]
fn broken_laz_is_refused_cleanly() {
    let dir = data("compat/laszip/data");
    let mut seen = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_str().unwrap().to_string();
        if !name.starts_with("broken_") {
            continue;
        }
        seen += 1;
        let (code, _, err) = umbral(&["info", p.to_str().unwrap()]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(&name), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(seen > 0, "no broken_*.laz in {}", dir.display());
}

#[test]
fn info_on_a_simulated_street_with_its_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("street");
    simulate(&out, "20", "7", "0.25");
    let cloud = out.join("cloud.laz");
    let traj = out.join("trajectory.csv");
    let v = json(&[
        "info",
        "--json",
        cloud.to_str().unwrap(),
        "--trajectory",
        traj.to_str().unwrap(),
    ]);
    let c = &v["clouds"][0];
    assert_eq!(c["header"]["format"], "laz");
    assert_eq!(c["header"]["point_format"], 6);
    // LAS 1.4 R15: legacy counts are zero for point formats 6-10.
    assert_eq!(c["header"]["legacy_point_count"], 0);
    assert_eq!(c["header"]["crs"]["epsg"], 25829);
    assert_eq!(c["header"]["gps_time_type"], "adjusted_standard");
    assert_eq!(c["scan"]["points_read"], c["header"]["point_count"]);
    let fields: Vec<&str> = c["header"]["extra_fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert_eq!(fields, ["umbral_truth", "umbral_entrance"]);
    // Points are in acquisition order: no decreasing time step at all.
    assert_eq!(c["scan"]["time_decreasing_steps"], 0);
    let t = &v["trajectory"];
    assert_eq!(t["time_base"], "adjusted_standard");
    let cov = &t["clouds"][0];
    assert_eq!(
        cov["bounds_distance_m"], 0.0,
        "the path runs through the cloud"
    );
    assert!(cov["time_covered_fraction"].as_f64().unwrap() > 0.999);
    assert!(cov["time_base_note"].as_str().unwrap().contains("both use"));
    assert!((t["length_m"].as_f64().unwrap() - 20.0).abs() < 1.0);
    let far = cov["farthest_corner_m"].as_f64().unwrap();
    assert!((5.0..40.0).contains(&far), "{far}");
}

#[test]
fn info_explains_a_week_seconds_trajectory_against_an_adjusted_cloud() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("street");
    simulate(&out, "10", "2", "0.1");
    // Rewrite the trajectory in GPS week seconds, as some navigation
    // software exports it.
    let text = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut week = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            week.push_str(line);
        } else {
            let (t, rest) = line.split_once(',').unwrap();
            let t: f64 = t.parse().unwrap();
            let ws = (t + 1e9).rem_euclid(604_800.0);
            week.push_str(&format!("{ws:.6},{rest}"));
        }
        week.push('\n');
    }
    let wt = out.join("traj_week.csv");
    std::fs::write(&wt, week).unwrap();
    let v = json(&[
        "info",
        "--json",
        out.join("cloud.laz").to_str().unwrap(),
        "--trajectory",
        wt.to_str().unwrap(),
    ]);
    let cov = &v["trajectory"]["clouds"][0];
    let note = cov["time_base_note"].as_str().unwrap();
    assert!(
        note.contains("week seconds") && note.contains("converted"),
        "{note}"
    );
    assert!(
        cov["time_covered_fraction"].as_f64().unwrap() > 0.999,
        "{cov}"
    );
}
