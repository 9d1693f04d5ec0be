//! The `simulate` and `demo` commands: thin glue between the CLI and
//! [`crate::sim`] / [`crate::inspect`].

use crate::cli::{DemoArgs, DiagnoseArgs, EvaluateArgs, InfoArgs, SimulateArgs};
use crate::error::{Error, Result};
use crate::inspect_text::thousands;
use crate::sim::{self, SimConfig, SimSummary, StreetKind};
use std::path::Path;

/// Builds the simulation configuration: the embedded defaults or `--config`,
/// then the flags on top, validated.
pub fn sim_config(a: &SimulateArgs) -> Result<SimConfig> {
    let mut cfg = match &a.config {
        Some(p) => SimConfig::from_toml_file(p)?,
        None => SimConfig::default(),
    };
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    if let Some(l) = a.length {
        cfg.street.length = l;
    }
    if let Some(k) = &a.kind {
        cfg.street.kind = k
            .parse::<StreetKind>()
            .map_err(|e| Error::Usage(format!("--kind {k}: {e}")))?;
    }
    if let Some(f) = a.density_scale {
        cfg.scanner.density_scale = f;
    }
    if let Some(v) = a.speed_kmh {
        cfg.scanner.speed_kmh = v;
    }
    let origin = a
        .config
        .as_deref()
        .unwrap_or_else(|| Path::new("command line"));
    cfg.validate(origin)?;
    Ok(cfg)
}

/// Prints what a simulation produced (stdout).
fn print_summary(s: &SimSummary) {
    println!(
        "simulated {:.1} m of street in {:.1} s of scanning: {} points ({} pulses) in {:.1} s",
        s.street_length,
        s.duration,
        thousands(s.points),
        thousands(s.pulses),
        s.elapsed_seconds
    );
    for d in &s.density {
        println!(
            "  façade foot, {:?} side, {:.1} m from the scanner: {:.0} pts/m² measured, {:.0} by the paper's eq. 2",
            d.side, d.range, d.measured, d.predicted
        );
    }
    if let Some(f) = s.foot_density {
        println!("  step scene: foot density {f:.0} pts/m² (detectability::foot_density)");
    }
    println!("  entrances: {}", s.entrances);
    for f in &s.files {
        println!("  wrote {}", f.display());
    }
}

/// `umbral simulate`.
pub fn simulate(a: &SimulateArgs, progress: bool) -> Result<()> {
    let cfg = sim_config(a)?;
    let s = sim::run(&cfg, &a.out, progress)?;
    print_summary(&s);
    Ok(())
}

/// `umbral demo`: simulates a street into `OUT/street/` and inspects it
/// against its trajectory, diagnoses it into `OUT/diagnosis/` and scores
/// the diagnosis against the simulated truth; then prints where the
/// diagnosis's `report.html` is, when it wrote one.
pub fn demo(a: &DemoArgs, progress: bool) -> Result<()> {
    let street = a.out.join("street");
    let args = SimulateArgs {
        out: street.clone(),
        config: None,
        seed: Some(a.seed),
        length: Some(a.length),
        kind: None,
        density_scale: None,
        speed_kmh: None,
    };
    let cfg = sim_config(&args)?;
    println!(
        "umbral demo: simulating a {:.0} m street into {}",
        a.length,
        street.display()
    );
    let s = sim::run(&cfg, &street, progress)?;
    print_summary(&s);
    println!();
    crate::inspect::run_info(&InfoArgs {
        files: vec![street.join("cloud.laz")],
        trajectory: Some(street.join("trajectory.csv")),
        traj_columns: None,
        traj_no_time: false,
        header_only: false,
        json: false,
    })?;
    println!();
    let out = a.out.join("diagnosis");
    let d = DiagnoseArgs::new(
        vec![street.join("cloud.laz")],
        street.join("trajectory.csv"),
        out.clone(),
    );
    let _ = crate::diagnose::run(&d, false)?;
    println!();
    crate::eval::run(&EvaluateArgs {
        prediction: out.clone(),
        reference: street.join("cloud.laz"),
        label_field: crate::sim::TRUTH_FIELD.into(),
        positive: "5".into(),
        truth: Some(street.join("truth.json")),
        json: false,
    })?;
    let report = out.join(crate::report::REPORT_FILE);
    if report.exists() {
        println!("\nreport: {}", report.display());
    }
    Ok(())
}
