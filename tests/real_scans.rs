//! Real scans without a trajectory (docs/real-scans.md): the derived street
//! axis against the simulator's true trajectory (straight and curved), a
//! path without time, `--crs local`, `diagnose` on the Lille scan with its
//! derived axis, and `evaluate` matching by coordinates on a hand-made case.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use umbral::axis::{derive_from_points, read_points, AxisConfig};
use umbral::io::las_writer::{ExtraDataType, ExtraFieldDef, LasWriter, LasWriterConfig};
use umbral::io::trajectory::{read_trajectory, TrajectoryOptions};
use umbral::model::{ExtraColumn, PointColumns};
use umbral::sim::{SimConfig, StreetKind};

const BIN: &str = env!("CARGO_BIN_EXE_umbral");

fn lille() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/urban/lille/Lille_street_small.ply")
}

/// A small, sparse simulated street (30 m, 5 % of the default density).
fn simulate(kind: StreetKind, dir: &Path) {
    let mut cfg = SimConfig {
        seed: 3,
        ..Default::default()
    };
    cfg.street.length = 30.0;
    cfg.street.kind = kind;
    cfg.scanner.density_scale = 0.05;
    let _ = umbral::sim::run(&cfg, dir, false).unwrap();
}

/// Plan distance from `p` to the polyline `line`, and the unit direction of
/// the nearest segment.
fn to_polyline(p: [f64; 2], line: &[[f64; 2]]) -> (f64, [f64; 2]) {
    let mut best = (f64::INFINITY, [1.0, 0.0]);
    for s in line.windows(2) {
        let (dx, dy) = (s[1][0] - s[0][0], s[1][1] - s[0][1]);
        let len2 = dx * dx + dy * dy;
        if len2 == 0.0 {
            continue;
        }
        let t = (((p[0] - s[0][0]) * dx + (p[1] - s[0][1]) * dy) / len2).clamp(0.0, 1.0);
        let d = (p[0] - s[0][0] - t * dx).hypot(p[1] - s[0][1] - t * dy);
        if d < best.0 {
            let l = len2.sqrt();
            best = (d, [dx / l, dy / l]);
        }
    }
    best
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The derived axis lies within 2 m of the true trajectory and parallel to
/// it (within 10° per 1 m piece), over the part of the street both cover
/// but its last 2 m at each end, where the scan thins out (the street's
/// own end). On 30 m curved streets at this 5 % density (`umbral axis`,
/// 2026-12-21), the worst piece over the whole path is 6.9-12.8° off on
/// seeds 3, 4, 5, 7 and 8, the largest in the last metres; 2 m from the
/// ends 4.7-8.5°. Seed 6 (15° there, its axis 3.5 m off the path in the
/// middle) is a weakness of the derivation on sparse curved streets that
/// this test does not cover.
#[test]
fn axis_follows_simulated_straight_and_curved_streets() {
    let cfg = AxisConfig::load_default().unwrap();
    for kind in [StreetKind::Straight, StreetKind::Curved] {
        let dir = tempfile::tempdir().unwrap();
        simulate(kind, dir.path());
        let pts = read_points(&[dir.path().join("cloud.laz")], &cfg).unwrap();
        let axis = derive_from_points(&pts, &cfg).unwrap();
        let traj =
            read_trajectory(&dir.path().join("trajectory.csv"), &Default::default()).unwrap();
        let truth: Vec<[f64; 2]> = traj.points.iter().map(|p| [p.x, p.y]).collect();
        let (first, last) = (truth[0], truth[truth.len() - 1]);
        let mut checked = 0;
        let mut worst = 0.0f64;
        let mut worst_angle = 0.0f64;
        for w in axis.samples.windows(2) {
            let p = [w[0][0], w[0][1]];
            // Only where the trajectory runs, 2 m from its ends.
            let (d, t) = to_polyline(p, &truth);
            let d0 = (p[0] - first[0]).hypot(p[1] - first[1]);
            let d1 = (p[0] - last[0]).hypot(p[1] - last[1]);
            if d0.min(d1) <= d + 2.0 {
                continue;
            }
            let a = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
            let cos = (a[0] * t[0] + a[1] * t[1]).abs() / a[0].hypot(a[1]);
            worst = worst.max(d);
            worst_angle = worst_angle.max(cos.min(1.0).acos().to_degrees());
            checked += 1;
        }
        assert!(checked >= 20, "{kind:?}: {checked} samples checked");
        assert!(
            worst <= 2.0,
            "{kind:?}: axis {worst:.2} m from the trajectory"
        );
        assert!(worst_angle <= 10.0, "{kind:?}: axis {worst_angle:.1}° off");
        // The ground under the axis: the road or sidewalk level (the
        // simulated road is at the trajectory's height minus 2.4 m), plus
        // 2 m.
        let road = traj.points[0].z - 2.4;
        let worst_z = axis
            .samples
            .iter()
            .map(|s| (s[2] - 2.0 - road).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{kind:?}: {checked} samples, worst {worst:.2} m, {worst_angle:.1}°, z {worst_z:.2} m"
        );
        assert!(
            worst_z < 0.5,
            "{kind:?}: ground {worst_z:.2} m off the road"
        );
    }
}

/// A trajectory file without a time column (x y z) diagnoses a cloud with
/// GPS time when allowed, and is refused (exit 2, naming the way out)
/// otherwise.
#[test]
fn a_path_without_time_diagnoses() {
    let dir = tempfile::tempdir().unwrap();
    simulate(StreetKind::Straight, dir.path());
    let traj = read_trajectory(&dir.path().join("trajectory.csv"), &Default::default()).unwrap();
    let mut text = String::from("# centreline without time\n");
    for p in traj.points.iter().step_by(20) {
        text.push_str(&format!("{:.3} {:.3} {:.3}\n", p.x, p.y, p.z));
    }
    let path = dir.path().join("path.txt");
    std::fs::write(&path, text).unwrap();
    let opts = TrajectoryOptions {
        allow_no_time: true,
        ..Default::default()
    };
    let t = read_trajectory(&path, &opts).unwrap();
    assert!(!t.has_time && t.time_range().is_none());

    let cloud = dir.path().join("cloud.laz");
    let out = dir.path().join("out");
    let base = [
        "diagnose",
        cloud.to_str().unwrap(),
        "--trajectory",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--points",
        "none",
    ];
    let refused = run(&base);
    assert_eq!(refused.status.code(), Some(2));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("path.txt") && err.contains("--traj-no-time"),
        "{err}"
    );
    let ok = run(&[&base[..], &["--traj-no-time"]].concat());
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let s = summary(&out);
    assert!(s["counts"]["stretches"].as_u64().unwrap() >= 5);
    assert!(s["trajectory"]["time_base_note"].is_null());
    assert_eq!(s["trajectory"]["time_shift_s"].as_f64(), Some(0.0));
}

/// On the Lille scan (no CRS, no time, no trajectory): the derived axis,
/// then `diagnose --crs local`: the run completes, finds the façade on one
/// side only, writes no steps.geojson (and removes a stale one), says why,
/// and reports no step at the curb (every step it reports lies at the
/// façade foot and is lower than the 0.10-0.12 m curb).
#[test]
fn lille_with_a_derived_axis_and_local_crs() {
    let dir = tempfile::tempdir().unwrap();
    let axis = dir.path().join("axis.csv");
    let cloud = lille();
    let a = run(&[
        "axis",
        cloud.to_str().unwrap(),
        "--out",
        axis.to_str().unwrap(),
    ]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let out = dir.path().join("out");
    let args = [
        "diagnose",
        cloud.to_str().unwrap(),
        "--trajectory",
        axis.to_str().unwrap(),
        "--traj-no-time",
        "--out",
        out.to_str().unwrap(),
    ];
    // Without a CRS: refused, naming --crs local.
    let r = run(&args);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--crs local"));

    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("steps.geojson"), "stale").unwrap();
    std::fs::write(out.join("entrances.geojson"), "stale").unwrap();
    let r = run(&[&args[..], &["--crs", "local"]].concat());
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!out.join("steps.geojson").exists());
    assert!(!out.join("entrances.geojson").exists());
    assert!(out.join("steps.csv").exists());
    assert!(out.join("entrances.csv").exists());
    assert!(out.join("entrances-source.geojson").exists());
    assert!(out.join("report.html").exists());
    let s = summary(&out);
    assert_eq!(s["crs"]["local"], Value::Bool(true));
    assert!(s["crs"]["note"].as_str().unwrap().contains("steps.geojson"));
    assert!(!s["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .any(|o| o == "steps.geojson"));
    assert_eq!(s["counts"]["points_read"].as_u64(), Some(170_610));
    assert_eq!(s["counts"]["dropped"]["before_start"].as_u64(), Some(0));
    assert_eq!(s["counts"]["dropped"]["after_end"].as_u64(), Some(0));

    // The façade: on one side, in most stretches; never on the other.
    let sides = s["sides"].as_array().unwrap();
    let with_roi = |name: &str| {
        sides
            .iter()
            .filter(|x| x["report"]["side"] == name && x["report"]["has_roi"] == true)
            .count()
    };
    let (l, r) = (with_roi("Left"), with_roi("Right"));
    let n = s["counts"]["stretches"].as_u64().unwrap() as usize;
    assert!(
        l.min(r) == 0 && l.max(r) * 2 >= n,
        "left {l} right {r} of {n}"
    );

    // Every reported step is at the façade foot (within the ROI band in
    // front of the façade of its stretch and side) and lower than a curb.
    let front = s["config"]["roi"]["front_m"].as_f64().unwrap();
    let behind = s["config"]["roi"]["behind_m"].as_f64().unwrap();
    let vector = s["config"]["segmentation"]["vector_length_m"]
        .as_f64()
        .unwrap();
    let line: Vec<[f64; 2]> = std::fs::read_to_string(&axis)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('x'))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            [v[0], v[1]]
        })
        .collect();
    let csv = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    let mut rows = csv.lines();
    let head: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let mut demoted = 0usize;
    for row in rows {
        let f: Vec<&str> = row.split(',').collect();
        let num = |n: &str| f[col(n)].parse::<f64>().unwrap();
        let (stretch, side) = (num("stretch") as u64, f[col("side")]);
        let rep = sides
            .iter()
            .find(|x| {
                x["stretch"].as_u64() == Some(stretch)
                    && x["report"]["side"]
                        .as_str()
                        .unwrap()
                        .eq_ignore_ascii_case(side)
            })
            .unwrap();
        let facade = rep["report"]["facade_offset_m"].as_f64().unwrap();
        let (d, dir) = to_polyline([num("x"), num("y")], &line);
        // The offset is the façade's distance from the stretch's chord, at
        // the chord. A façade at an angle to the axis (a corner: the wall
        // turns into the side street) moves away from the axis along the
        // stretch, by up to one stretch length times the tangent of the
        // angle between them; a façade parallel to the axis gets no slack.
        let alpha = rep["report"]["facade_angle_rad"].as_f64().unwrap();
        let off_parallel = (alpha.sin() * dir[0] - alpha.cos() * dir[1])
            .abs()
            .asin()
            .min(1.2);
        let slack = if off_parallel > 0.3 {
            vector * off_parallel.tan()
        } else {
            0.0
        };
        assert!(
            d <= facade + behind + 0.3 + slack && d >= facade - front - 0.3 - slack,
            "step {row}: {d:.2} m from the axis, façade at {facade:.2} m, {off_parallel:.2} rad off the axis"
        );
        assert!(num("height_max_m") < 0.10, "step {row}");
        // Each step carries the smallest height detectable at its foot
        // density; one lower than that is flagged and is no barrier unless
        // its own measurement is well supported (the evidence rule).
        let below = num("height_max_m") < num("detectable_m");
        assert_eq!(f[col("below_detectable")], below.to_string(), "{row}");
        let supported = f[col("well_supported")] == "true";
        let is_demoted = below && !supported;
        assert_eq!(f[col("barrier")], (!is_demoted).to_string(), "{row}");
        demoted += usize::from(is_demoted);
    }
    // At 41-169 points/m² most of the sidewalk's unevenness at the wall is
    // below what can be told: demoted, and not counted as barrier steps.
    assert!(demoted > 0, "no step demoted");
    assert_eq!(
        s["counts"]["below_detectable_steps"].as_u64(),
        Some(demoted as u64)
    );
}

fn write_prediction(path: &Path, pts: &[[f64; 3]], labels: &[f64]) {
    let mut c = PointColumns::default();
    for p in pts {
        c.x.push(p[0]);
        c.y.push(p[1]);
        c.z.push(p[2]);
        // Times that match nothing: by coordinates, they must not matter.
        c.gps_time.push(1234.5);
    }
    c.extra = vec![ExtraColumn {
        name: "umbral_label".into(),
        values: labels.to_vec(),
    }];
    let cfg = LasWriterConfig {
        extra_fields: vec![ExtraFieldDef::new("umbral_label", ExtraDataType::U8, "")],
        compress: true,
        ..LasWriterConfig::default()
    };
    let mut w = LasWriter::create(path, &cfg).unwrap();
    w.write(&c).unwrap();
    let _ = w.finish().unwrap();
}

/// A reference in XYZ text (no GPS time) with Oakland-style labels: the
/// points are matched by coordinates, and the counts are exact.
#[test]
fn evaluate_matches_by_coordinates_without_time() {
    let dir = tempfile::tempdir().unwrap();
    let pt = |k: usize| {
        [
            10.0 + k as f64 * 0.37,
            -5.0 + k as f64 * 0.11,
            1.25 + k as f64 * 0.01,
        ]
    };
    // Points 0-4 are stairs (1402), 5-9 walkway (1206).
    let mut text = String::from("# x y z label confidence\n");
    for k in 0..10 {
        let p = pt(k);
        let l = if k < 5 { 1402 } else { 1206 };
        text.push_str(&format!("{:.2} {:.2} {:.2} {l} 2\n", p[0], p[1], p[2]));
    }
    let reference = dir.path().join("ref.xyz_label_conf");
    std::fs::write(&reference, text).unwrap();
    // Prediction: 0, 1, 2 barrier steps (TP), 3 ROI ground (FN, but written),
    // 4 absent (FN), 6 barrier step (FP), and a barrier step point at a
    // position the reference lacks (FP, unmatched).
    let pred = dir.path().join("pred");
    std::fs::create_dir_all(&pred).unwrap();
    let round = |p: [f64; 3]| p.map(|v| (v * 100.0).round() / 100.0);
    let pts: Vec<[f64; 3]> = [0, 1, 2, 3, 6]
        .iter()
        .map(|k| round(pt(*k)))
        .chain([[50.0, 50.0, 1.0]])
        .collect();
    write_prediction(
        &pred.join("points.laz"),
        &pts,
        &[5.0, 5.0, 5.0, 2.0, 5.0, 5.0],
    );
    let e = run(&[
        "evaluate",
        "--prediction",
        pred.to_str().unwrap(),
        "--reference",
        reference.to_str().unwrap(),
        "--label-field",
        "label",
        "--positive",
        "1402",
        "--json",
    ]);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let v: Value = serde_json::from_slice(&e.stdout).unwrap();
    let p = &v["points"];
    assert_eq!(p["matched_by"], "coordinates");
    assert_eq!(p["tp"].as_u64(), Some(3));
    assert_eq!(p["fp"].as_u64(), Some(2));
    assert_eq!(p["fn_"].as_u64(), Some(2));
    assert_eq!(p["unmatched_predicted_positives"].as_u64(), Some(1));
    assert_eq!(p["reference_positives_written"].as_u64(), Some(4));
    assert_eq!(p["reference_points"].as_u64(), Some(10));
    assert!((p["precision"].as_f64().unwrap() - 0.6).abs() < 1e-12);
    assert!((p["recall"].as_f64().unwrap() - 0.6).abs() < 1e-12);
}

/// A missing cloud or a cloud with no street in it: exit 2, naming the file.
#[test]
fn axis_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("axis.csv");
    let missing = dir.path().join("missing.ply");
    let r = run(&[
        "axis",
        missing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("missing.ply"));
    let few = dir.path().join("few.xyz");
    std::fs::write(&few, "0 0 0\n1 0 0\n0 1 0\n").unwrap();
    let r = run(&[
        "axis",
        few.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("few.xyz") && err.contains("too few"), "{err}");
    assert!(!out.exists());
}
