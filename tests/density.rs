//! The test-step scene of the density sweep (`config/simulate-step.toml`):
//! its truth is the requested step, umbral finds and measures a 30 mm step
//! at the scene's default density, and the measured foot density follows
//! the density setting.

use serde_json::Value;
use std::path::Path;
use std::process::Command;
use umbral::sim::{self, SimConfig};

/// The shipped step scene, cut down to one step of `height` on a 6 m street.
fn step_config(height: f64, scale: f64, seed: u64) -> SimConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/simulate-step.toml");
    let mut cfg = SimConfig::from_toml_file(&path).unwrap();
    cfg.step_scene.as_mut().unwrap().heights = vec![height];
    cfg.street.length = 6.0;
    cfg.scanner.density_scale = scale;
    cfg.seed = seed;
    cfg.validate(&path).unwrap();
    cfg
}

fn truth(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap()
}

/// (z, truth class) of every point of the cloud.
fn heights_and_classes(path: &Path) -> Vec<(f64, u8)> {
    let mut r = las::Reader::from_path(path).unwrap();
    let d = r.read_all().unwrap();
    let rl = d.record_len();
    d.z()
        .zip(d.raw_bytes().chunks(rl))
        .map(|(z, rec)| (z, rec[30]))
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    assert!(!v.is_empty());
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `umbral diagnose` of the street simulated into `street`, into `diag`
/// (with `extra` arguments): the text of its steps.csv.
fn diagnose_steps(street: &Path, diag: &Path, extra: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_umbral"))
        .arg("--quiet")
        .arg("diagnose")
        .arg(street.join("cloud.laz"))
        .arg("--trajectory")
        .arg(street.join("trajectory.csv"))
        .arg("--out")
        .arg(diag)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(diag.join("steps.csv")).unwrap()
}

#[test]
fn step_scene_holds_the_step_and_umbral_measures_it() {
    let dir = tempfile::tempdir().unwrap();
    let street = dir.path().join("street");
    let s = sim::run(&step_config(0.03, 1.0, 7), &street, false).unwrap();
    let fd = s
        .foot_density
        .expect("a step scene reports its foot density");
    assert!(fd > 5_000.0, "default step-scene density: {fd}");

    // Truth: one 30 mm single step, 150 mm deep, a barrier by the paper.
    let t = truth(&street);
    let e = t["entrances"].as_array().unwrap();
    assert_eq!(e.len(), 1, "{e:?}");
    let e = &e[0];
    assert_eq!(e["kind"], "step");
    assert_eq!(e["riser_heights"], serde_json::json!([0.03]));
    assert_eq!(e["protrusion"], 0.15);
    assert_eq!(e["paper_barrier"], true);
    assert!(t["distractors"].as_array().unwrap().is_empty());
    assert_eq!(t["step_scene"]["foot_density"].as_f64(), Some(fd));

    // The cloud: the tread stands 30 mm above the sidewalk at the façade
    // foot (the truth's z; 150 mm in front of it the cross slope lowers the
    // sidewalk by at most 3 mm), and the riser points lie between the two.
    let pts = heights_and_classes(&street.join("cloud.laz"));
    let ground = e["z"].as_f64().unwrap();
    let tread = median(pts.iter().filter(|p| p.1 == 6).map(|p| p.0).collect());
    assert!(
        ((tread - ground) - 0.03).abs() < 0.005,
        "tread {tread} ground {ground}"
    );
    let riser: Vec<f64> = pts.iter().filter(|p| p.1 == 5).map(|p| p.0).collect();
    assert!(riser.len() > 50, "riser points: {}", riser.len());
    let mid = median(riser) - ground;
    assert!((-0.003..0.03).contains(&mid), "riser middle {mid}");

    // umbral (default method, paper profile) finds it and measures it.
    let diag = dir.path().join("diag");
    let csv = diagnose_steps(&street, &diag, &[]);
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 1, "{csv}");
    let r = &rows[0];
    let (ex, ey) = (e["x"].as_f64().unwrap(), e["y"].as_f64().unwrap());
    let dist = (r[col("x")] - ex).hypot(r[col("y")] - ey);
    assert!(dist < 0.5, "step {dist:.2} m from the truth: {csv}");
    let h = r[col("height_median_m")];
    assert!((h - 0.03).abs() <= 0.005, "height {h}: {csv}");

    // The calibration's key, measured at run time on diagnose's ROI ground
    // points (label 2) between the stations the simulator measured (the
    // street ends are scanned from one side only), agrees with the
    // simulator's own figure.
    let o = &t["config"]["crs"]["origin"];
    let (ox, oy) = (o[0].as_f64().unwrap(), o[1].as_f64().unwrap());
    let psi = (90.0 - t["config"]["crs"]["bearing_deg"].as_f64().unwrap()).to_radians();
    let st = &t["step_scene"]["stations"];
    let (s0, s1) = (st[0].as_f64().unwrap(), st[1].as_f64().unwrap());
    let station = |x: f64, y: f64| (x - ox) * psi.cos() + (y - oy) * psi.sin();
    let mut rd = las::Reader::from_path(diag.join("points.laz")).unwrap();
    let d = rd.read_all().unwrap();
    let rl = d.record_len();
    let ground: Vec<[f64; 2]> = d
        .x()
        .zip(d.y())
        .zip(d.raw_bytes().chunks(rl))
        .filter(|((x, y), rec)| rec[rl - 1] == 2 && (s0..=s1).contains(&station(*x, *y)))
        .map(|((x, y), _)| [x, y])
        .collect();
    let cell = umbral::detectability::Detectability::load_default()
        .unwrap()
        .density_cell_m;
    let mut acc = umbral::detectability::FootDensity::new(cell);
    acc.extend(ground);
    let runtime = acc.density();
    let sim_pts = t["step_scene"]["foot_points"].as_u64().unwrap();
    let sim_cells = t["step_scene"]["foot_cells"].as_u64().unwrap();
    eprintln!(
        "foot density: diagnose {runtime:.0} ({} points, {} cells), simulator {fd:.0} ({sim_pts} points, {sim_cells} cells)",
        acc.points(),
        acc.cells()
    );
    // Not equal: label 2 is the ground within 3 cm of each bin's level, so
    // with the 1-2 % cross slope it covers less of the 1.5 m band, and its
    // ragged outer edge leaves more partly filled cells (docs/accuracy.md).
    assert!(
        (0.6..=1.05).contains(&(runtime / fd)),
        "diagnose's ROI ground {runtime:.0} vs simulator {fd:.0} pts/m²"
    );
}

#[test]
fn low_steps_of_a_dense_scan_are_found_at_their_width() {
    // At the step scene's default density (~18,000 points per m² on the
    // foot) the 8 mm range noise puts a few per cent of a 15-20 mm step's
    // tread points nearer the sidewalk's level: the open ground behind the
    // riser line must be where the levels change, not where the first few
    // such points lie (they ended these 1 m steps at 0.65-0.69 m, narrow,
    // no barrier).
    for (h, seed) in [(0.015, 1), (0.02, 2)] {
        let dir = tempfile::tempdir().unwrap();
        let street = dir.path().join("street");
        sim::run(&step_config(h, 1.0, seed), &street, false).unwrap();
        let csv = diagnose_steps(&street, &dir.path().join("diag"), &["--points", "none"]);
        let mut lines = csv.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| head.iter().position(|c| *c == name).unwrap();
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 1, "{h}: {csv}");
        let r = &rows[0];
        assert_eq!(r[col("barrier")], "true", "{h}: {csv}");
        let w: f64 = r[col("width_m")].parse().unwrap();
        let hm: f64 = r[col("height_median_m")].parse().unwrap();
        eprintln!("{h}: width {w:.3} m, height {hm:.4} m");
        assert!((w - 1.0).abs() <= 0.05, "{h}: width {w}: {csv}");
        assert!((hm - h).abs() <= 0.004, "{h}: height {hm}: {csv}");
    }
}

#[test]
fn foot_density_follows_the_density_setting() {
    let dir = tempfile::tempdir().unwrap();
    let lo = sim::run(&step_config(0.03, 0.1, 3), &dir.path().join("lo"), false).unwrap();
    let hi = sim::run(&step_config(0.03, 0.4, 3), &dir.path().join("hi"), false).unwrap();
    let (a, b) = (lo.foot_density.unwrap(), hi.foot_density.unwrap());
    let ratio = b / a;
    assert!((3.4..=4.6).contains(&ratio), "{a} -> {b}: ratio {ratio}");
    // Only the façade side is scanned: the pulses fired follow the setting.
    let pulses = hi.pulses as f64 / lo.pulses as f64;
    assert!((pulses - 4.0).abs() < 0.2, "pulses {pulses}");
}

#[test]
fn a_step_street_needs_its_scene() {
    let mut cfg = SimConfig::default();
    cfg.street.kind = "step".parse().unwrap();
    cfg.street.length = 10.0;
    let e = cfg
        .validate(Path::new("street.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("street.toml") && e.contains("[step_scene]"),
        "{e}"
    );
}
