//! `umbral diagnose`: the paper's pipeline end to end, from clouds and a
//! trajectory to the files of `docs/outputs.md`.
//!
//! Order of work, so that a bad input fails before the long pass:
//! configuration and profile, the CRS transformation to WGS84, the
//! trajectory and its segmentation, the plan distance between each cloud's
//! header bounds and the path (over 1 km: different CRSs), then one pass
//! over the points ([`crate::stream`]), the time-base check (cloud and
//! trajectory must overlap in time once [`crate::timebase::reconcile`] has
//! brought them into one base), the stages, the border merge, and the
//! outputs, each written atomically.
//!
//! Decisions:
//! - **Unknown CRS** is an error before any work, unless `--crs` is given:
//!   `steps.geojson` must be WGS84 (RFC 7946) and a silent source-CRS
//!   fallback would be misread by GIS users.
//! - **Several inputs**: one `points.laz` when every input is LAS/LAZ with
//!   the same point format, record length, scale, offset and Extra Bytes
//!   descriptors; otherwise one `points-K.laz` per input (K its position on
//!   the command line, from 0). PLY/XYZ inputs are written as LAS 1.4 point
//!   format 6 from their columns (their extra columns as f64 extra bytes).
//! - **Profile**: `config.toml` holds the pipeline parameters (loadable by
//!   `--config`), `profile.toml` the regulation profile (loadable by
//!   `--profile`); both are also in `summary.json`.

use crate::cli::DiagnoseArgs;
use crate::config::{PipelineConfig, Profile};
use crate::error::{Error, Result};
use crate::io::geo::Georef;
use crate::io::trajectory::{read_trajectory, ColumnMap, Trajectory, TrajectoryOptions};
use crate::io::{open_cloud, CloudInfo};
use crate::model::{label, Step};
use crate::stream::{self, CloudPass, EngineOutput, LabelStore, Progress, RouteCounts};
use crate::trajectory::{segment, PathSample, Segmentation, StretchIndex};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

mod outputs;
use outputs::{carry_plan, write_carried, write_points, write_steps};

/// Which points `points.laz` holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PointsChoice {
    /// Points in some ROI (label ≠ 0).
    Roi,
    /// Every point of the inputs.
    All,
    /// Step points: labels 4 (level change), 5 (barrier step), 7 (narrow step).
    Steps,
    /// No point file.
    None,
}

impl PointsChoice {
    fn keeps(self, l: u8) -> bool {
        match self {
            PointsChoice::Roi => l != label::OUTSIDE,
            PointsChoice::All => true,
            PointsChoice::Steps => matches!(
                l,
                label::LEVEL_CHANGE | label::BARRIER_STEP | label::NARROW_STEP
            ),
            PointsChoice::None => false,
        }
    }
}

/// Distance beyond which a cloud and its trajectory are taken to be in
/// different CRSs (no MLS scanner sees this far).
const FAR_APART_M: f64 = 1_000.0;

/// Counts written to `summary.json`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Counts {
    /// Points read from the inputs.
    pub points_read: u64,
    /// Points owned by some stretch.
    pub points_in_stretches: u64,
    /// Points dropped outside every stretch, per reason.
    pub dropped: Dropped,
    /// Overlap copies handed to neighbouring stretches.
    pub overlap_copies: u64,
    /// Owned points per label code (index = code).
    pub labels: Vec<u64>,
    /// Points in some ROI (label ≠ 0).
    pub in_roi: u64,
    /// Vertical ROI points (from the per-side reports).
    pub vertical: u64,
    /// Barrier step points (label 5).
    pub step_points: u64,
    /// Barrier steps (after the border merge).
    pub steps: u64,
    /// Steps found, barrier or not, after the merge.
    pub candidate_steps: u64,
    /// Pieces joined across stretch borders.
    pub border_joins: u64,
    /// Points written to the point file(s).
    pub points_written: u64,
    /// Stretches.
    pub stretches: u64,
}

/// Dropped points per reason.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Dropped {
    /// Behind the first cutting plane.
    pub before_start: u64,
    /// Ahead of the last cutting plane.
    pub after_end: u64,
    /// Farther than `segmentation.max_distance_m` from the path.
    pub too_far: u64,
    /// Owned by a stretch the engine had already closed (0 unless the
    /// inputs break the engine's assumptions; see `docs/`).
    pub late: u64,
}

impl From<&RouteCounts> for Dropped {
    fn from(c: &RouteCounts) -> Self {
        Dropped {
            before_start: c.before_start,
            after_end: c.after_end,
            too_far: c.too_far,
            late: c.late,
        }
    }
}

/// What `diagnose` did, for the caller (`demo`) and the terminal.
#[derive(Debug, Clone)]
pub struct DiagnoseReport {
    /// The counts.
    pub counts: Counts,
    /// Total wall time, seconds.
    pub seconds: f64,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The entrances and everything `report.html` shows.
    pub entrances: crate::entrance::ReportInput,
}

fn lock_stage(times: &mut Vec<(String, f64)>, name: &str, t: Instant) -> Instant {
    times.push((name.to_string(), t.elapsed().as_secs_f64()));
    Instant::now()
}

/// Peak resident set size of this process in bytes (Linux `VmHWM`).
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Reads the trajectory as the flags say.
fn load_trajectory(a: &DiagnoseArgs) -> Result<Trajectory> {
    let opts = TrajectoryOptions {
        columns: a
            .traj_columns
            .as_deref()
            .map(|s| ColumnMap::parse(s).map_err(|e| Error::Usage(format!("--traj-columns: {e}"))))
            .transpose()?,
        allow_no_time: a.traj_no_time,
        ..TrajectoryOptions::default()
    };
    read_trajectory(&a.trajectory, &opts)
}

fn path_samples(t: &Trajectory, shift_s: f64) -> Vec<PathSample> {
    t.points
        .iter()
        .map(|p| {
            if t.has_time {
                PathSample::timed(p.time + shift_s, p.x, p.y, p.z)
            } else {
                PathSample::untimed(p.x, p.y, p.z)
            }
        })
        .collect()
}

fn segment_path(t: &Trajectory, shift_s: f64, cfg: &PipelineConfig) -> Result<Segmentation> {
    segment(&path_samples(t, shift_s), &cfg.segmentation)
        .map_err(|e| Error::bad_input(&t.path, e.to_string()))
}

/// Shortest plan distance from the path's samples to the box of `info`.
fn path_to_bounds(t: &Trajectory, info: &CloudInfo) -> Option<f64> {
    let b = info.bounds?;
    if b.is_empty() {
        return None;
    }
    t.points
        .iter()
        .map(|p| {
            let dx = (b.min[0] - p.x).max(0.0).max(p.x - b.max[0]);
            let dy = (b.min[1] - p.y).max(0.0).max(p.y - b.max[1]);
            dx.hypot(dy)
        })
        .reduce(f64::min)
}

/// Checks that cloud and trajectory overlap in time (after reconciling the
/// bases) and returns the shift to add to trajectory times and a note.
fn check_time(traj: &Trajectory, passes: &[CloudPass]) -> Result<(f64, Option<String>)> {
    let Some((t0, t1)) = traj.time_range() else {
        return Ok((0.0, None));
    };
    let mut shift = None;
    let mut note = None;
    for p in passes {
        let Some(cr) = p.time_range else { continue };
        let r = crate::timebase::reconcile(p.info.gps_time_type, cr, [t0, t1]);
        let [a, b] = r.trajectory_range;
        if cr[1] < a || b < cr[0] {
            return Err(Error::bad_input(
                &traj.path,
                format!(
                    "the trajectory does not cover the cloud {} in time: cloud GPS time {:.3} to {:.3}, trajectory {:.3} to {:.3}{}; {}",
                    p.info.path.display(),
                    cr[0],
                    cr[1],
                    a,
                    b,
                    if r.converted { " after conversion" } else { "" },
                    r.note
                ),
            ));
        }
        match shift {
            None => {
                shift = Some(r.shift_s);
                note = Some(r.note);
            }
            Some(s) if s != r.shift_s => {
                return Err(Error::bad_input(
                    &p.info.path,
                    "its GPS time base differs from the other clouds' (the trajectory needs a different conversion for it); run the clouds separately",
                ))
            }
            Some(_) => {}
        }
    }
    Ok((shift.unwrap_or(0.0), note))
}

/// Everything a run needs before it reads the points.
struct Setup {
    cfg: PipelineConfig,
    profile: Profile,
    infos: Vec<CloudInfo>,
    geo: Georef,
    traj: Trajectory,
    seg: Segmentation,
    index: StretchIndex,
}

/// Configuration, inputs, CRS, trajectory and segmentation: every check
/// that can fail before the long pass.
fn prepare(a: &DiagnoseArgs) -> Result<Setup> {
    let cfg = PipelineConfig::load(a.config.as_deref())?;
    let profile = Profile::load(&a.profile)?;
    let mut infos = Vec::new();
    for c in &a.clouds {
        infos.push(open_cloud(c)?.info().clone());
    }
    let first = &infos[0];
    for i in &infos[1..] {
        if i.crs.epsg != first.crs.epsg && a.crs.is_none() {
            return Err(Error::bad_input(
                &i.path,
                format!(
                    "its CRS (EPSG {:?}) differs from that of {} (EPSG {:?}); all inputs must share one CRS",
                    i.crs.epsg,
                    first.path.display(),
                    first.crs.epsg
                ),
            ));
        }
    }
    // `--crs local`: local coordinates, nothing is placed in WGS84.
    let geo = Georef::resolve(a.crs.as_deref(), &first.crs, &first.path)?;
    if !a.trajectory.exists() {
        return Err(Error::bad_input(&a.trajectory, "trajectory file not found"));
    }
    let traj = load_trajectory(a)?;
    let seg = segment_path(&traj, 0.0, &cfg)?;
    for i in &infos {
        if let Some(d) = path_to_bounds(&traj, i) {
            if d > FAR_APART_M {
                return Err(Error::bad_input(
                    &i.path,
                    format!(
                        "the cloud lies {d:.0} m from the trajectory {}: are they in the same CRS?",
                        traj.path.display()
                    ),
                ));
            }
        }
    }
    let index = StretchIndex::new(&seg);
    Ok(Setup {
        cfg,
        profile,
        infos,
        geo,
        traj,
        seg,
        index,
    })
}

/// The streaming pass ([`crate::stream::engine`]): every point read once,
/// every stretch diagnosed once the stream has passed it.
fn stream_pass(
    a: &DiagnoseArgs,
    s: &Setup,
    carry: Option<stream::carry::Carry>,
    progress: &mut Progress,
) -> Result<EngineOutput> {
    let input = stream::EngineInput {
        clouds: &a.clouds,
        infos: &s.infos,
        frames: s.seg.stretches(),
        index: &s.index,
        params: s.seg.params(),
        traj_range: s.traj.time_range().map(|(t0, t1)| [t0, t1]),
        cfg: &s.cfg,
        profile: &s.profile,
        method: a.method,
        spill_dir: Some(a.out.join(format!(".umbral-spill-{}", std::process::id()))),
        carry,
    };
    stream::engine::run(&input, progress)
}

/// The time shift the engine closed stretches with must be the one the
/// whole pass supports (it is read from each input's first timed chunk).
fn check_shifts(passes: &[CloudPass], used: &[Option<f64>], shift: f64) -> Result<()> {
    for (p, u) in passes.iter().zip(used) {
        if u.is_some_and(|u| u != shift) {
            return Err(Error::bad_input(
                &p.info.path,
                "its GPS times change time base within the file (its first points and the whole file call for different trajectory conversions)",
            ));
        }
    }
    Ok(())
}

/// Joins steps across stretch borders ([`stream::merge_steps`]) and fixes
/// the labels of steps that became barriers.
fn merge_stage(
    results: &[crate::model::StretchResult],
    labels: &mut LabelStore,
    cfg: &PipelineConfig,
    profile: &Profile,
    method: crate::detect::Method,
) -> stream::MergeOutcome {
    // Pieces of one step on both sides of a border are joined with the
    // detector's own linking distance along the façade.
    let link = match method {
        crate::detect::Method::Paper => cfg.steps.link_m,
        crate::detect::Method::Umbral => cfg.umbral.max_gap_m,
    };
    let merged = stream::merge_steps(results, profile, link, |id| Some(labels.get(id)));
    for id in &merged.relabel {
        labels.set(*id, label::BARRIER_STEP);
    }
    merged
}

/// The whole `umbral diagnose` command; prints a short report on stdout
/// unless `quiet_stdout`. No progress bar (see [`run_with_progress`]).
pub fn run(a: &DiagnoseArgs, quiet_stdout: bool) -> Result<DiagnoseReport> {
    run_with_progress(a, quiet_stdout, false)
}

/// [`run`], with a progress bar on stderr when `progress`.
pub fn run_with_progress(
    a: &DiagnoseArgs,
    quiet_stdout: bool,
    progress: bool,
) -> Result<DiagnoseReport> {
    let started = Instant::now();
    let mut times: Vec<(String, f64)> = Vec::new();
    let mut t = Instant::now();
    let setup = prepare(a)?;
    let method = a.method;
    t = lock_stage(&mut times, "setup", t);

    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let total: Option<u64> = setup.infos.iter().map(|i| i.point_count).sum();
    let mut bar = Progress::new(progress, total, setup.seg.stretches().len());
    let plan = carry_plan(&a.clouds, &setup.infos, a.points, &a.out)?;
    let (carry, layout) = plan.unzip();
    let engine = stream_pass(a, &setup, carry, &mut bar)?;
    t = lock_stage(&mut times, "stream", t);
    let Setup {
        cfg,
        profile,
        geo,
        traj,
        seg,
        ..
    } = setup;
    let EngineOutput {
        passes,
        route,
        results,
        mut labels,
        stats,
        max_in_flight,
        shifts,
        spool,
    } = engine;

    // Time base.
    let (shift, time_note) = check_time(&traj, &passes)?;
    check_shifts(&passes, &shifts, shift)?;

    let merged = merge_stage(&results, &mut labels, &cfg, &profile, method);
    let vertical: u64 = results
        .iter()
        .flat_map(|r| r.sides.iter())
        .map(|s| s.vertical_points as u64)
        .sum();
    let sides: Vec<_> = results
        .iter()
        .flat_map(|r| r.sides.iter().map(move |s| (r.stretch, s)))
        .map(|(i, s)| serde_json::json!({"stretch": i, "report": s}))
        .collect();
    t = lock_stage(&mut times, "merge", t);

    // Outputs.
    bar.phase("writing points");
    let (mut files, written) = match (spool, &layout) {
        (Some(mut sp), Some(l)) => write_carried(&mut sp, l, &labels, a.points, &a.out, &bar)?,
        _ => write_points(&a.clouds, &passes, &labels, a.points, &a.out, &bar)?,
    };
    bar.finish();
    t = lock_stage(&mut times, "write_points", t);
    let barriers: Vec<&Step> = merged.steps.iter().filter(|s| s.barrier).collect();
    write_steps(&barriers, geo.wgs84(), &profile.name, &a.out)?;
    if geo.wgs84().is_some() {
        files.push(a.out.join("steps.geojson"));
    }
    files.push(a.out.join("steps.csv"));
    t = lock_stage(&mut times, "write_steps", t);

    // Entrances (src/entrance): grouping, verdicts, entrance files.
    let ent = crate::entrance::run::diagnose_entrances(
        &results,
        &merged.steps,
        &profile,
        &cfg,
        &geo,
        &traj.points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
        a.clouds
            .iter()
            .map(|c| {
                c.file_name().map_or_else(
                    || c.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                )
            })
            .collect::<Vec<_>>()
            .join(", "),
        &a.out,
    )?;
    files.extend(ent.files.iter().cloned());
    t = lock_stage(&mut times, "entrances", t);
    files.push(crate::report::write_report(&ent.report, &a.out)?);
    let _ = lock_stage(&mut times, "report", t);

    let mut per_label = labels.per_label();
    per_label[0] = route.read - labels.len() as u64;
    let counts = Counts {
        points_read: route.read,
        points_in_stretches: route.routed,
        dropped: Dropped::from(&route),
        overlap_copies: route.overlap_copies,
        in_roi: per_label[1..].iter().sum(),
        vertical,
        step_points: per_label[usize::from(label::BARRIER_STEP)],
        steps: barriers.len() as u64,
        candidate_steps: merged.steps.len() as u64,
        border_joins: merged.joins as u64,
        points_written: written,
        stretches: seg.stretches().len() as u64,
        labels: per_label,
    };

    let config_toml = cfg.to_toml()?;
    let profile_toml = toml::to_string_pretty(&profile)
        .map_err(|e| Error::Internal(format!("cannot write the profile as TOML: {e}")))?;
    let header = format!(
        "# Effective pipeline configuration of an `umbral diagnose` run (method {}, profile {:?}).\n# Rerun with: --config config.toml --profile profile.toml\n",
        serde_json::to_value(method).unwrap_or_default().as_str().unwrap_or("?"),
        profile.name
    );
    crate::io::atomic::write_atomic(
        a.out.join("config.toml"),
        format!("{header}{config_toml}").as_bytes(),
    )?;
    crate::io::atomic::write_atomic(a.out.join("profile.toml"), profile_toml.as_bytes())?;
    files.push(a.out.join("config.toml"));
    files.push(a.out.join("profile.toml"));

    let seconds = started.elapsed().as_secs_f64();
    let inputs: Vec<_> = passes
        .iter()
        .map(|p| {
            serde_json::json!({
                "path": p.info.path,
                "format": p.info.format,
                "point_format": p.info.point_format,
                "points": p.points,
                "gps_time_type": p.info.gps_time_type,
                "time_range": p.time_range,
            })
        })
        .collect();
    let summary = serde_json::json!({
        "format": "umbral-diagnose-summary/1",
        "umbral_version": env!("CARGO_PKG_VERSION"),
        "inputs": inputs,
        "trajectory": {
            "path": traj.path,
            "samples": traj.points.len(),
            "length_m": traj.length_m(),
            "time_shift_s": shift,
            "time_base_note": time_note,
        },
        "crs": {
            "epsg": geo.epsg(),
            "name": geo.name(),
            "source": if a.crs.is_some() { "--crs" } else { "cloud" },
            "local": geo.wgs84().is_none(),
            "note": geo.wgs84().is_none().then_some(crate::io::geo::LOCAL_NOTE),
        },
        "method": method,
        "points_choice": a.points,
        "counts": counts,
        "engine": stats,
        "sides": sides,
        "entrances": ent.summary,
        "outputs": files.iter().map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned())).collect::<Vec<_>>(),
        "config": cfg,
        "profile": profile,
        // Everything below depends on the machine and the moment; the rest
        // of the file is the same for any --threads.
        "run": {
            "threads": rayon::current_num_threads(),
            "stage_seconds": times.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            "wall_seconds": seconds,
            "points_per_second": if seconds > 0.0 { route.read as f64 / seconds } else { 0.0 },
            "peak_rss_bytes": peak_rss_bytes(),
            "max_in_flight": max_in_flight,
        },
    });
    let text = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Internal(format!("cannot write summary.json: {e}")))?;
    crate::io::atomic::write_atomic(a.out.join("summary.json"), format!("{text}\n").as_bytes())?;
    files.push(a.out.join("summary.json"));

    if !quiet_stdout {
        println!(
            "diagnosed {} points in {} stretches ({:.1} s, {:.0} points/s): {} in ROI, {} barrier step points, {} barrier steps; dropped {} before the start, {} after the end, {} too far from the path",
            route.read,
            counts.stretches,
            seconds,
            if seconds > 0.0 { route.read as f64 / seconds } else { 0.0 },
            counts.in_roi,
            counts.step_points,
            counts.steps,
            route.before_start,
            route.after_end,
            route.too_far
        );
        for f in &files {
            println!("  wrote {}", f.display());
        }
        if geo.wgs84().is_none() {
            println!("  {}", crate::io::geo::LOCAL_NOTE);
        }
    }
    Ok(DiagnoseReport {
        counts,
        seconds,
        files,
        entrances: ent.report,
    })
}
