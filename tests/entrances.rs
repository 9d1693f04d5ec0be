//! Entrances on a small simulated street (35 m, half the default density):
//! found entrances against `truth.json`, the entrance layers (RFC 7946
//! validity, back-projection onto the CSV positions), and the distractors
//! (kerbs, plinths, shop-window bases) that must not become entrances; then
//! a street with kerbs, baseboards, plinths and shop-window bases on both
//! sides, diagnosed under every profile.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use umbral::cli::DiagnoseArgs;
use umbral::config::Profile;
use umbral::entrance::score::{score, truth_entrances};
use umbral::entrance::{Entrance, ReportInput};

struct Run {
    street: PathBuf,
    out: PathBuf,
    report: ReportInput,
}

/// The street (simulated once) and its diagnosis under `uk`.
fn run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let street = tempfile::tempdir().unwrap().keep();
        let mut cfg = umbral::sim::SimConfig {
            seed: 21,
            ..Default::default()
        };
        cfg.street.length = 35.0;
        cfg.scanner.density_scale = 0.5;
        let _ = umbral::sim::run(&cfg, &street, false).unwrap();
        let out = street.join("diag");
        let a = DiagnoseArgs {
            profile: "uk".into(),
            points: umbral::diagnose::PointsChoice::None,
            ..DiagnoseArgs::new(
                vec![street.join("cloud.laz")],
                street.join("trajectory.csv"),
                out.clone(),
            )
        };
        let rep = umbral::diagnose::run(&a, true).unwrap();
        Run {
            street,
            out,
            report: rep.entrances,
        }
    })
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn describe(e: &[Entrance]) -> String {
    e.iter()
        .map(|e| {
            format!(
                "#{} {:?} ({:.1}, {:.1}) {:?} {:?} w {:.2}: {}\n",
                e.id, e.side, e.centre[0], e.centre[1], e.kind, e.verdict, e.width_m, e.reason
            )
        })
        .collect()
}

#[test]
fn entrances_match_the_truth() {
    let r = run();
    let truth = json(&r.street.join("truth.json"));
    let profile = Profile::load("uk").unwrap();
    let t = truth_entrances(&truth, &profile);
    let found = &r.report.entrances;
    let s = score(found, &t, 0.4);
    let msg = format!("{s:?}\nfound:\n{}truth: {t:#?}", describe(found));
    eprintln!("{s:?}\n{}", describe(found));
    assert!(s.truth >= 4, "{msg}");
    // Bars, honestly: at half density (≈1,500 points/m² on the foot) most
    // doors are found, few false ones, and a verdict is seldom the opposite
    // of the truth (undetermined is allowed: it is never "accessible").
    assert!(s.matched * 10 >= s.truth * 6, "recall below 60 %: {msg}");
    assert!(
        s.false_entrances * 5 <= s.found.max(1),
        "over 20 % false entrances: {msg}"
    );
    let wrong = s.confusion[0][1] + s.confusion[1][0];
    assert!(wrong * 4 <= s.matched, "over 25 % opposite verdicts: {msg}");
    assert!(s.kind_right * 2 >= s.matched, "kinds below 50 %: {msg}");
    // A level-looking entrance is never accessible where the density is too
    // low for the profile's threshold.
    for e in found {
        if e.verdict == umbral::entrance::Verdict::Accessible && e.ramp.is_none() {
            assert!(e.min_detectable_m <= profile.max_level_m(), "{msg}");
        }
    }
    // Statistics add up.
    let st = &r.report.stats;
    assert_eq!(st[0].entrances as usize, found.len());
    assert_eq!(st[0].entrances, st[1].entrances + st[2].entrances);
    assert_eq!(
        st[0].entrances,
        st[0].accessible + st[0].inaccessible + st[0].undetermined
    );
    let summary = json(&r.out.join("summary.json"));
    assert_eq!(summary["entrances"]["run"]["entrances"], st[0].entrances);
}

#[test]
fn kerbs_plinths_and_shop_windows_are_not_entrances() {
    let r = run();
    let truth = json(&r.street.join("truth.json"));
    let profile = Profile::load("uk").unwrap();
    let t = truth_entrances(&truth, &profile);
    let all_doors: Vec<(String, f64, f64, f64)> = truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["side"].as_str().unwrap().to_string(),
                e["x"].as_f64().unwrap(),
                e["y"].as_f64().unwrap(),
                e["width"].as_f64().unwrap(),
            )
        })
        .collect();
    let found = &r.report.entrances;
    let kinds: Vec<&str> = truth["distractors"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|d| d["kind"].as_str())
        .collect();
    assert!(kinds.contains(&"shop_window"), "the scene has shop windows");
    let _ = t;
    for e in found {
        let side = match e.side {
            umbral::model::Side::Left => "left",
            umbral::model::Side::Right => "right",
        };
        // Every entrance stands at a door of the scene (closed ones
        // included): none on a shop-window base, a plinth or the kerb.
        let near_door = all_doors.iter().any(|(s, x, y, w)| {
            s == side && (e.centre[0] - x).hypot(e.centre[1] - y) <= 0.5 * w + 0.5
        });
        assert!(
            near_door,
            "entrance away from any door: {}",
            describe(std::slice::from_ref(e))
        );
    }
}

fn lonlat_ok(c: &Value) -> (f64, f64) {
    let a = c.as_array().expect("position array");
    assert!(a.len() == 2 || a.len() == 3, "{c}");
    let (lon, lat) = (a[0].as_f64().unwrap(), a[1].as_f64().unwrap());
    assert!(
        (-180.0..=180.0).contains(&lon) && (-90.0..=90.0).contains(&lat),
        "{c}"
    );
    (lon, lat)
}

#[test]
fn entrances_geojson_is_rfc7946_and_projects_back_onto_the_csv() {
    let r = run();
    let g = json(&r.out.join("entrances.geojson"));
    assert_eq!(g["type"], "FeatureCollection");
    assert!(g.get("crs").is_none(), "RFC 7946 has no crs member");
    let feats = g["features"].as_array().unwrap();
    assert_eq!(feats.len(), r.report.entrances.len());
    let csv = std::fs::read_to_string(r.out.join("entrances.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (cx, cy, cid) = (col("x"), col("y"), col("id"));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), feats.len());
    let geo = umbral::io::geo::ToWgs84::from_epsg(25829).unwrap();
    for f in feats {
        assert_eq!(f["type"], "Feature");
        assert_eq!(f["geometry"]["type"], "Point");
        let (lon, lat) = lonlat_ok(&f["geometry"]["coordinates"]);
        let p = &f["properties"];
        for k in [
            "kind",
            "verdict",
            "reason",
            "entrance",
            "step_count",
            "width",
        ] {
            assert!(p.get(k).is_some(), "missing {k}: {p}");
        }
        let id = p["id"].as_u64().unwrap().to_string();
        let row = rows.iter().find(|r| r[cid] == id).expect("csv row");
        let (x, y): (f64, f64) = (row[cx].parse().unwrap(), row[cy].parse().unwrap());
        let (bx, by) = geo.to_source(lon, lat).unwrap();
        let d = (bx - x).hypot(by - y);
        assert!(d <= 0.05, "entrance {id}: {d} m from its CSV position");
        let w = p.get("wheelchair").and_then(Value::as_str);
        match p["verdict"].as_str().unwrap() {
            "accessible" => assert_eq!(w, Some("yes")),
            "inaccessible" => assert!(matches!(w, Some("no" | "limited"))),
            _ => assert_eq!(w, None),
        }
    }
    // The source-CRS layer: same features, not reprojected, its CRS named.
    let s = json(&r.out.join("entrances-source.geojson"));
    assert_eq!(
        s["crs"]["properties"]["name"],
        "urn:ogc:def:crs:EPSG::25829"
    );
    let sf = s["features"].as_array().unwrap();
    assert_eq!(sf.len(), feats.len());
    for (f, row) in sf.iter().zip(&rows) {
        let c = f["geometry"]["coordinates"].as_array().unwrap();
        let x: f64 = row[cx].parse().unwrap();
        assert!((c[0].as_f64().unwrap() - x).abs() < 0.002);
    }
}

/// Side name as `truth.json` writes it.
fn side_name(s: umbral::model::Side) -> &'static str {
    match s {
        umbral::model::Side::Left => "left",
        umbral::model::Side::Right => "right",
    }
}

/// A 35 m street (half density, seed 8) where every building has a plinth
/// or a baseboard (`distractors.baseboard_share`), with shop windows on
/// their bases and kerbs on both sides, diagnosed under every profile:
/// none of those is an entrance, and the scene's entrances are found with
/// verdicts that are never the opposite of the truth for an inaccessible
/// one.
#[test]
fn kerbs_baseboards_plinths_and_window_bases_are_no_entrance_under_any_profile() {
    let street = tempfile::tempdir().unwrap();
    let mut cfg = umbral::sim::SimConfig {
        seed: 8,
        ..Default::default()
    };
    cfg.street.length = 35.0;
    cfg.scanner.density_scale = 0.5;
    cfg.distractors.plinth_share = 0.5;
    cfg.distractors.baseboard_share = 1.0;
    let _ = umbral::sim::run(&cfg, street.path(), false).unwrap();
    let truth = json(&street.path().join("truth.json"));
    let kinds: Vec<&str> = truth["distractors"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|d| d["kind"].as_str())
        .collect();
    for k in ["baseboard", "plinth", "shop_window"] {
        assert!(kinds.contains(&k), "the scene has a {k}: {kinds:?}");
    }
    for s in truth["sides"].as_array().unwrap() {
        assert!(s["curb_height"].as_f64().unwrap() > 0.1, "kerbs: {s}");
    }
    let doors: Vec<(String, f64, f64, f64)> = truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["side"].as_str().unwrap().to_string(),
                e["x"].as_f64().unwrap(),
                e["y"].as_f64().unwrap(),
                e["width"].as_f64().unwrap(),
            )
        })
        .collect();
    for prof in ["paper", "uk", "eu-20mm", "us-ada", "es"] {
        let out = street.path().join(format!("diag-{prof}"));
        let a = DiagnoseArgs {
            profile: prof.into(),
            points: umbral::diagnose::PointsChoice::None,
            ..DiagnoseArgs::new(
                vec![street.path().join("cloud.laz")],
                street.path().join("trajectory.csv"),
                out,
            )
        };
        let rep = umbral::diagnose::run(&a, true).unwrap();
        let found = &rep.entrances.entrances;
        let profile = Profile::load(prof).unwrap();
        let t = truth_entrances(&truth, &profile);
        let s = score(found, &t, 0.4);
        let msg = format!("{prof}: {s:?}\nfound:\n{}", describe(found));
        // Every entrance stands at a door of the scene (closed ones
        // included): none on a baseboard, plinth, window base or kerb.
        for e in found {
            let near = doors.iter().any(|(sd, x, y, w)| {
                sd == side_name(e.side) && (e.centre[0] - x).hypot(e.centre[1] - y) <= 0.5 * w + 0.5
            });
            assert!(near, "{prof}: entrance away from any door: {msg}");
        }
        // The real entrances are still found, and judged.
        assert!(s.truth >= 8, "{msg}");
        assert!(s.matched * 10 >= s.truth * 8, "recall below 80 %: {msg}");
        assert_eq!(
            s.confusion[1][0], 0,
            "inaccessible called accessible: {msg}"
        );
        let right = s.confusion[0][0] + s.confusion[1][1];
        let wrong = s.confusion[0][1] + s.confusion[1][0];
        assert!(wrong * 5 <= s.matched, "over 20 % opposite verdicts: {msg}");
        assert!(
            right * 2 >= s.matched,
            "under half the verdicts right: {msg}"
        );
    }
}
