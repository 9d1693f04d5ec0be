//! The whole pipeline on a simulated street whose truth is known:
//! simulate → diagnose → evaluate, through the binary, on a seed that no
//! detector parameter was tuned on.

use std::process::Command;

fn umbral(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_umbral"))
        .args(args)
        .output()
        .expect("run umbral");
    assert!(
        out.status.success(),
        "umbral {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn barrier_entrances_are_found_and_measured_on_an_unseen_street() {
    let dir = tempfile::tempdir().unwrap();
    let street = dir.path().join("street");
    let diag = dir.path().join("diag");
    let (s, d) = (street.to_str().unwrap(), diag.to_str().unwrap());
    umbral(&["simulate", "--out", s, "--length", "30", "--seed", "21"]);
    let cloud = street.join("cloud.laz");
    let traj = street.join("trajectory.csv");
    umbral(&[
        "--quiet",
        "diagnose",
        cloud.to_str().unwrap(),
        "--trajectory",
        traj.to_str().unwrap(),
        "--out",
        d,
    ]);
    let out = umbral(&[
        "evaluate",
        "--prediction",
        d,
        "--reference",
        cloud.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let e = &v["entrances"];
    let barriers = e["barrier_entrances"].as_u64().unwrap();
    assert!(barriers >= 2, "the scene must hold barrier entrances: {e}");
    let tp = e["tp"].as_u64().unwrap();
    assert!(
        tp + 1 >= barriers,
        "at most one barrier entrance missed: {e}"
    );
    assert_eq!(e["fp"], 0, "no step where there is none: {e}");
    let err = e["mean_abs_height_error_m"].as_f64().unwrap();
    assert!(err < 0.01, "heights within 10 mm on average: {e}");
    let p = &v["points"];
    let (precision, f1) = (p["precision"].as_f64().unwrap(), p["f1"].as_f64().unwrap());
    // Measured on this street: precision 0.956, F1 0.888 (per stretch,
    // tests/support/sim_eval.rs); bars with a margin.
    assert!(precision >= 0.9 && f1 >= 0.82, "per-point scores: {p}");
    // The outputs a GIS user opens: one GeoJSON feature per barrier step.
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(diag.join("steps.geojson")).unwrap())
            .unwrap();
    assert!(gj["features"].as_array().unwrap().len() as u64 >= tp);
}
