//! Stand-in for `umbral simulate` until the CLI is wired:
//! `cargo run --release --example simulate -- --out DIR --length M --seed S
//! [--config FILE] [--kind K] [--density-scale F] [--no-progress]`.
//! Prints the run summary as JSON on stdout.

use std::path::PathBuf;
use umbral::sim::{self, SimConfig};

fn main() {
    if let Err(e) = try_main() {
        eprintln!("simulate: {e}");
        std::process::exit(2);
    }
}

fn try_main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let mut out: Option<PathBuf> = None;
    let mut length = None;
    let mut seed = None;
    let mut config = None;
    let mut kind = None;
    let mut scale = None;
    let mut progress = true;
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(val()?)),
            "--length" => {
                length = Some(
                    val()?
                        .parse::<f64>()
                        .map_err(|e| format!("--length: {e}"))?,
                )
            }
            "--seed" => seed = Some(val()?.parse::<u64>().map_err(|e| format!("--seed: {e}"))?),
            "--config" => config = Some(PathBuf::from(val()?)),
            "--kind" => kind = Some(val()?.parse::<sim::StreetKind>()?),
            "--density-scale" => {
                scale = Some(
                    val()?
                        .parse::<f64>()
                        .map_err(|e| format!("--density-scale: {e}"))?,
                )
            }
            "--no-progress" => progress = false,
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    let out = out.ok_or("--out DIR is required")?;
    let mut cfg = match config {
        Some(p) => SimConfig::from_toml_file(&p).map_err(|e| e.to_string())?,
        None => SimConfig::default(),
    };
    if let Some(l) = length {
        cfg.street.length = l;
    }
    if let Some(s) = seed {
        cfg.seed = s;
    }
    if let Some(k) = kind {
        cfg.street.kind = k;
    }
    if let Some(f) = scale {
        cfg.scanner.density_scale = f;
    }
    let summary = sim::run(&cfg, &out, progress).map_err(|e| e.to_string())?;
    println!(
        "{}",
        serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?
    );
    Ok(())
}
