//! Entrance-level accuracy on simulated streets: diagnoses each street
//! directory (cloud.laz, trajectory.csv, truth.json) under a profile and
//! prints one Markdown table row aggregated over them. Used by
//! `scripts/entrances.sh`.
//!
//!     cargo run --release --example entrance_table -- LABEL PROFILE DIR...

use std::path::PathBuf;
use umbral::cli::DiagnoseArgs;
use umbral::config::Profile;
use umbral::entrance::score::{score, truth_entrances, Scores};

fn pct(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((q / 100.0) * (v.len() - 1) as f64).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        eprintln!("usage: entrance_table LABEL PROFILE DIR...");
        std::process::exit(2);
    }
    let (label, prof) = (&args[0], &args[1]);
    let profile = Profile::load(prof).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let mut all = Scores::default();
    for d in &args[2..] {
        let dir = PathBuf::from(d);
        let a = DiagnoseArgs {
            profile: prof.clone(),
            points: umbral::diagnose::PointsChoice::None,
            ..DiagnoseArgs::new(
                vec![dir.join("cloud.laz")],
                dir.join("trajectory.csv"),
                dir.join(format!("diag-entrances-{prof}")),
            )
        };
        let rep = umbral::diagnose::run(&a, true).unwrap_or_else(|e| {
            eprintln!("{}: {e}", dir.display());
            std::process::exit(1)
        });
        let text = std::fs::read_to_string(dir.join("truth.json")).expect("truth.json");
        let truth: serde_json::Value = serde_json::from_str(&text).expect("truth.json parses");
        let t = truth_entrances(&truth, &profile);
        let s = score(&rep.entrances.entrances, &t, 0.4);
        all.truth += s.truth;
        all.found += s.found;
        all.matched += s.matched;
        all.kind_right += s.kind_right;
        all.false_entrances += s.false_entrances;
        for r in 0..2 {
            for c in 0..4 {
                all.confusion[r][c] += s.confusion[r][c];
            }
        }
        all.height_errors.extend(s.height_errors);
        all.slope_errors.extend(s.slope_errors);
    }
    let c = all.confusion;
    let right = c[0][0] + c[1][1];
    let wrong = c[0][1] + c[1][0];
    let mut h = all.height_errors.clone();
    let mut sl = all.slope_errors.clone();
    let (hm, hx) = (pct(&mut h, 50.0) * 1000.0, pct(&mut h, 100.0) * 1000.0);
    let (sm, sx) = (pct(&mut sl, 50.0), pct(&mut sl, 100.0));
    let f = |v: f64, d: usize| {
        if v.is_finite() {
            format!("{v:.d$}")
        } else {
            "–".into()
        }
    };
    println!(
        "| {label} | {prof} | {} | {} | {} | {} | {} {} {} {} | {} {} {} {} | {right} | {wrong} | {} / {} | {} / {} |",
        all.truth,
        all.matched,
        all.false_entrances,
        all.kind_right,
        c[0][0],
        c[0][1],
        c[0][2],
        c[0][3],
        c[1][0],
        c[1][1],
        c[1][2],
        c[1][3],
        f(hm, 1),
        f(hx, 1),
        f(sm, 2),
        f(sx, 2),
    );
}
