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
//! - **Bad input** stops the run before any output is written (exit 2).
//!   With `--keep-going` an input cloud that cannot be used is skipped,
//!   a truncated one is used up to the break, both are listed under
//!   `skipped` in `summary.json` and on stderr, and the exit code is 3.
//! - **A trajectory that covers only part of the cloud** (in time) is not an
//!   error: the covered part is diagnosed, the rest is dropped and counted,
//!   and a warning says so (stderr and `summary.json` `warnings`). Time gaps
//!   in the trajectory are warned about the same way.
//! - **A failure while writing** (a full disk) removes the outputs this run
//!   had already written, so the directory never holds a mix of runs.
//! - **Journal** ([`crate::stream::journal`]): every run keeps one in
//!   `OUT/.umbral-journal/` while it works and removes it once every output
//!   is written. A journal found in `OUT` means an interrupted run: without
//!   `--resume` that is an error (exit 2) saying to pass `--resume` or to
//!   remove it, never a silent overwrite of the night's work. `--resume`
//!   with no journal is a plain run (so a wrapper can always pass it).
//!   `--points` is not part of the run's identity: it only selects what
//!   `points.laz` holds, written after the pass.

use crate::cli::DiagnoseArgs;
use crate::config::{PipelineConfig, Profile};
use crate::error::{Error, Result};
use crate::io::geo::Georef;
use crate::io::trajectory::{read_trajectory, ColumnMap, Trajectory, TrajectoryOptions};
use crate::io::{open_cloud, CloudInfo};
use crate::model::{label, Step};
use crate::stream::journal::{Journal, RunIdentity, Settings};
use crate::stream::{self, CloudPass, EngineOutput, LabelStore, Progress, RouteCounts};
use crate::trajectory::{segment, PathSample, Segmentation, StretchIndex};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

mod outputs;
use outputs::{carry_plan, write_carried, write_points, write_steps};

/// Which points `points.laz` holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PointsChoice {
    /// Points in some ROI (label ≠ 0).
    Roi,
    /// Every point of the inputs.
    All,
    /// Step points: labels 4 (level change), 5 (barrier step), 7 (narrow
    /// step), 8 (step below the detectable height).
    Steps,
    /// No point file; the quickest run (only x, y, z and GPS time are
    /// decoded from the inputs).
    None,
}

impl PointsChoice {
    fn keeps(self, l: u8) -> bool {
        match self {
            PointsChoice::Roi => l != label::OUTSIDE,
            PointsChoice::All => true,
            PointsChoice::Steps => matches!(
                l,
                label::LEVEL_CHANGE
                    | label::BARRIER_STEP
                    | label::NARROW_STEP
                    | label::BELOW_DETECTABLE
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
    /// Steps a barrier by their measured height but lower than the smallest
    /// height detectable at their foot density: not counted in `steps`.
    pub below_detectable_steps: u64,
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
    /// Nearer the path than `roi.min_distance_m`: the scanner's own lane,
    /// where no stage looks (not kept by the streaming engine).
    pub in_lane: u64,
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
            in_lane: c.in_lane,
            late: c.late,
        }
    }
}

/// An input cloud `--keep-going` skipped, or read only up to a break.
#[derive(Debug, Clone, Serialize)]
pub struct Skipped {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub reason: String,
    /// Points of it that were used (those before the break).
    pub points_read: u64,
    /// Points its header announces that were not used, when it says.
    pub points_lost: Option<u64>,
    /// The LAZ chunks of it that could not be decoded and were skipped:
    /// `[first point, points]` each (the points before and after them were
    /// used).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub chunks_skipped: Vec<[u64; 2]>,
}

/// The reason of a [`Skipped`] entry for the LAZ chunks of a file that
/// could not be decoded: how many, and the first few with their errors.
fn chunks_skipped_reason(lost: &[crate::io::las::LostChunk]) -> String {
    const SHOWN: usize = 3;
    let mut r = format!(
        "{} LAZ chunk{} could not be decoded and {} skipped, the chunks after {} read: ",
        lost.len(),
        if lost.len() == 1 { "" } else { "s" },
        if lost.len() == 1 { "was" } else { "were" },
        if lost.len() == 1 { "it" } else { "each" },
    );
    let parts: Vec<&str> = lost.iter().take(SHOWN).map(|c| c.reason.as_str()).collect();
    r.push_str(&parts.join("; "));
    if lost.len() > SHOWN {
        r.push_str(&format!("; and {} more", lost.len() - SHOWN));
    }
    r
}

/// What `diagnose` did, for the caller (`demo`) and the terminal.
#[derive(Debug, Clone)]
pub struct DiagnoseReport {
    /// Inputs skipped or cut short (`--keep-going`); not empty means exit
    /// code 3.
    pub skipped: Vec<Skipped>,
    /// Warnings (also on stderr and in `summary.json`).
    pub warnings: Vec<String>,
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
fn check_time(
    traj: &Trajectory,
    passes: &[CloudPass],
    route: &RouteCounts,
    warnings: &mut Vec<String>,
) -> Result<(f64, Option<String>)> {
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
        if cr[0] < a || b < cr[1] {
            warnings.push(format!(
                "{}: the trajectory does not cover all of {} in time (cloud GPS time {:.3} to {:.3}, trajectory {:.3} to {:.3}{}): the points not covered are dropped; over all inputs {} points lie before the start of the path and {} after its end",
                traj.path.display(),
                p.info.path.display(),
                cr[0],
                cr[1],
                a,
                b,
                if r.converted { " after conversion" } else { "" },
                route.before_start,
                route.after_end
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
pub(crate) struct Setup {
    /// The input clouds used (all of them, unless `--keep-going` skipped some).
    pub(crate) clouds: Vec<PathBuf>,
    pub(crate) skipped: Vec<Skipped>,
    pub(crate) warnings: Vec<String>,
    pub(crate) cfg: PipelineConfig,
    pub(crate) profile: Profile,
    pub(crate) infos: Vec<CloudInfo>,
    pub(crate) geo: Georef,
    pub(crate) traj: Trajectory,
    pub(crate) seg: Segmentation,
    pub(crate) index: StretchIndex,
}

/// Opens a cloud and checks that it holds points.
fn open_input(path: &std::path::Path) -> Result<CloudInfo> {
    let info = open_cloud(path)?.info().clone();
    if info.point_count == Some(0) {
        return Err(Error::bad_input(
            path,
            "holds no points (its header says 0)",
        ));
    }
    Ok(info)
}

/// Keeps the inputs for which `check` passes; with `keep_going` the others
/// are skipped (and recorded), else the first failure is the error.
fn keep_usable(
    a: &DiagnoseArgs,
    inputs: Vec<(PathBuf, CloudInfo)>,
    skipped: &mut Vec<Skipped>,
    mut check: impl FnMut(&CloudInfo) -> Result<()>,
) -> Result<Vec<(PathBuf, CloudInfo)>> {
    let mut kept = Vec::new();
    for (c, info) in inputs {
        match check(&info) {
            Ok(()) => kept.push((c, info)),
            Err(e) if a.keep_going => skipped.push(Skipped {
                path: c,
                reason: stream::producer::reason(&e),
                points_read: 0,
                points_lost: info.point_count,
                chunks_skipped: Vec::new(),
            }),
            Err(e) => return Err(e),
        }
    }
    Ok(kept)
}

/// Configuration, inputs, CRS, trajectory and segmentation: every check
/// that can fail before the long pass.
pub(crate) fn prepare(a: &DiagnoseArgs) -> Result<Setup> {
    let cfg = PipelineConfig::load(a.config.as_deref())?;
    let profile = Profile::load(&a.profile)?;
    let mut skipped = Vec::new();
    let mut inputs = Vec::new();
    for c in &a.clouds {
        match open_input(c) {
            Ok(info) => inputs.push((c.clone(), info)),
            Err(e) if a.keep_going => skipped.push(Skipped {
                path: c.clone(),
                reason: stream::producer::reason(&e),
                points_read: 0,
                points_lost: None,
                chunks_skipped: Vec::new(),
            }),
            Err(e) => return Err(e),
        }
    }
    let none_left = |skipped: &[Skipped]| match skipped.first() {
        Some(s) => Error::bad_input(
            &s.path,
            format!(
                "no input cloud is usable (--keep-going skipped all {}); this one: {}",
                skipped.len(),
                s.reason
            ),
        ),
        None => Error::Usage("no input cloud given".into()),
    };
    let first = inputs.first().ok_or_else(|| none_left(&skipped))?.1.clone();
    let inputs = keep_usable(a, inputs, &mut skipped, |i| {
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
        Ok(())
    })?;
    // `--crs local`: local coordinates, nothing is placed in WGS84.
    let geo = Georef::resolve(a.crs.as_deref(), &first.crs, &first.path)?;
    if !a.trajectory.exists() {
        return Err(Error::bad_input(&a.trajectory, "trajectory file not found"));
    }
    let traj = load_trajectory(a)?;
    // Before the segmentation: a path in another CRS fails there with a
    // less telling message.
    let inputs = keep_usable(a, inputs, &mut skipped, |i| {
        match path_to_bounds(&traj, i) {
            Some(d) if d > FAR_APART_M => Err(Error::bad_input(
                &i.path,
                format!(
                    "the cloud lies {d:.0} m from the trajectory {}: are they in the same CRS?",
                    traj.path.display()
                ),
            )),
            _ => Ok(()),
        }
    })?;
    if inputs.is_empty() {
        return Err(none_left(&skipped));
    }
    let seg = segment_path(&traj, 0.0, &cfg)?;
    let mut warnings = Vec::new();
    if let Some(g) = traj.gaps.first() {
        warnings.push(format!(
            "{}: the trajectory has {} time gap(s) longer than {} s, the first of {:.3} s before line {} (GPS time {:.3} to {:.3}); the path is taken as straight across a gap",
            traj.path.display(),
            traj.gaps.len(),
            TrajectoryOptions::default().max_gap_s,
            g.end - g.start,
            g.line,
            g.start,
            g.end
        ));
    }
    let index = StretchIndex::new(&seg);
    let (clouds, infos) = inputs.into_iter().unzip();
    Ok(Setup {
        clouds,
        skipped,
        warnings,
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
    resume: stream::Resume,
) -> Result<EngineOutput> {
    let input = stream::EngineInput {
        clouds: &s.clouds,
        infos: &s.infos,
        frames: s.seg.stretches(),
        index: &s.index,
        params: s.seg.params(),
        traj_range: s.traj.time_range().map(|(t0, t1)| [t0, t1]),
        cfg: &s.cfg,
        profile: &s.profile,
        method: a.method,
        spill_dir: Some(a.out.join(format!(".umbral-spill-{}", std::process::id()))),
        keep_going: a.keep_going,
        carry,
    };
    stream::engine::run_journalled(&input, progress, resume)
}

/// The method's name as the outputs spell it.
fn method_name(method: crate::detect::Method) -> String {
    serde_json::to_value(method)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// The identity of this run, as the journal records it.
fn run_identity(a: &DiagnoseArgs, s: &Setup) -> Result<RunIdentity> {
    let config_toml = s.cfg.to_toml()?;
    let profile_toml = toml::to_string_pretty(&s.profile)
        .map_err(|e| Error::Internal(format!("cannot write the profile as TOML: {e}")))?;
    let settings = Settings::new(
        &method_name(a.method),
        &config_toml,
        &profile_toml,
        a.crs.as_deref(),
        a.traj_columns.as_deref(),
        a.traj_no_time,
    );
    RunIdentity::new(&a.clouds, &a.trajectory, settings, s.seg.stretches().len())
}

/// Removes the spill directories (`.umbral-spill-PID`) and record spools
/// (`.umbral-points-PID.spool`) that a killed run left in `out`: those
/// whose process is gone (Linux: no `/proc/PID`).
fn remove_stale_spills(out: &std::path::Path) {
    let Ok(entries) = std::fs::read_dir(out) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        // Spill directories and the carried-records spool of points.laz.
        let Some(pid) = name.strip_prefix(".umbral-spill-").or_else(|| {
            name.strip_prefix(".umbral-points-")
                .and_then(|r| r.strip_suffix(".spool"))
        }) else {
            continue;
        };
        let gone = pid.parse::<u32>().is_ok_and(|p| {
            p != std::process::id()
                && std::path::Path::new("/proc/self").exists()
                && !std::path::Path::new("/proc").join(p.to_string()).exists()
        });
        if gone {
            let _ = std::fs::remove_dir_all(e.path()).or_else(|_| std::fs::remove_file(e.path()));
        }
    }
}

/// Opens the journal of `a.out`: a new one, or with `--resume` the one an
/// interrupted run left (checked against this run's identity).
///
/// With `lazy_labels` (the run carries records: committed stretches are
/// replayed one by one), the journal's labelled points are left in its
/// file until their stretch is replayed, so a resumed run does not hold
/// them all at once.
fn open_journal(
    a: &DiagnoseArgs,
    s: &Setup,
    journal: &Journal,
    quiet: bool,
    lazy_labels: bool,
) -> Result<stream::Resume> {
    let id = run_identity(a, s)?;
    if journal.exists() {
        if !a.resume {
            return Err(Error::bad_input(
                journal.dir(),
                "the output directory holds the journal of an interrupted run: pass --resume to continue it, or remove this directory (or choose another --out) to start again",
            ));
        }
        let (loaded, writer) = journal.resume(&id, lazy_labels)?;
        remove_stale_spills(&a.out);
        if !quiet {
            eprintln!(
                "resuming: {} of {} stretches are committed in the journal{}",
                loaded.committed.len(),
                id.stretches,
                if loaded.ignored_bytes > 0 {
                    format!(
                        " ({} bytes of a torn last record ignored)",
                        loaded.ignored_bytes
                    )
                } else {
                    String::new()
                }
            );
        }
        return Ok(stream::Resume {
            writer: Some(writer),
            committed: loaded.committed,
            owned: None,
            labels_file: lazy_labels.then(|| journal.records_file()),
        });
    }
    if a.resume && !quiet {
        eprintln!(
            "--resume: no journal in {}, nothing to resume: running from the start",
            a.out.display()
        );
    }
    Ok(stream::Resume {
        writer: Some(journal.start(&id)?),
        committed: Default::default(),
        owned: None,
        labels_file: None,
    })
}

/// What a shard's pass did ([`run_shard_pass`]).
#[derive(Debug, Clone)]
pub(crate) struct ShardPass {
    /// Points read from the shard's inputs.
    pub points_read: u64,
    /// Stretches diagnosed and committed (the owned ones).
    pub committed: usize,
    /// Hash of configuration, profile and method ([`crate::plan::config_hash`]).
    pub config_hash: String,
}

/// The pass of one shard of a plan: the engine over `a.clouds` diagnosing
/// the stretches `owned` only, each committed to the journal in `a.out`
/// (continued when one is there), which is the shard's result; no other
/// output is written.
pub(crate) fn run_shard_pass(
    a: &DiagnoseArgs,
    owned: [usize; 2],
    expected_hash: &str,
    progress: bool,
) -> Result<ShardPass> {
    let setup = prepare(a)?;
    let config_hash = crate::plan::config_hash(&setup.cfg, &setup.profile, a.method)?;
    if config_hash != expected_hash {
        return Err(Error::Usage(format!(
            "the configuration, profile or method now differs from the plan's (hash {config_hash}, plan {expected_hash}): a config or profile file changed since `umbral plan`; plan again"
        )));
    }
    let n = setup.seg.stretches().len();
    if owned[0] >= owned[1] || owned[1] > n {
        return Err(Error::Usage(format!(
            "the shard owns stretches {}..{} but the trajectory makes {n}: was the plan made with another trajectory or configuration?",
            owned[0], owned[1]
        )));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let journal = Journal::in_dir(&a.out);
    // Held for the shard's whole pass: one process per shard directory (a
    // requeued Slurm task cannot race the one it replaces).
    let _lock = journal.lock()?;
    let resume_args = DiagnoseArgs {
        resume: true,
        ..a.clone()
    };
    let mut resume = open_journal(&resume_args, &setup, &journal, true, false)?;
    resume.owned = Some(owned);
    let total: Option<u64> = setup.infos.iter().map(|i| i.point_count).sum();
    let mut bar = Progress::new(progress, total, owned[1] - owned[0]);
    // A shard writes no points.laz (the merge does): nothing to carry.
    let engine = stream_pass(a, &setup, None, &mut bar, resume)?;
    bar.finish();
    let mut warnings = Vec::new();
    let (_, _) = check_time(&setup.traj, &engine.passes, &engine.route, &mut warnings)?;
    // The merge repeats these in summary.json; here they go to the shard's log.
    for w in &warnings {
        eprintln!("umbral: warning: {w}");
    }
    Ok(ShardPass {
        points_read: engine.route.read,
        committed: engine.results.len(),
        config_hash,
    })
}

/// Starts the journal of the run `a` in `a.out` holding `committed` (every
/// stretch of the run, from the shards of a plan), so that a `--resume`
/// run of `a` writes the outputs without diagnosing anything again.
pub(crate) fn write_full_journal(
    a: &DiagnoseArgs,
    committed: &std::collections::BTreeMap<usize, crate::plan::ShardStretch>,
) -> Result<usize> {
    let setup = prepare(a)?;
    let n = setup.seg.stretches().len();
    if let Some(missing) = (0..n).find(|i| !committed.contains_key(i)) {
        // The plan was made against another segmentation: the trajectory
        // or the configuration changed since `umbral plan`.
        return Err(Error::bad_input(
            &a.trajectory,
            format!(
                "segments into {n} stretches now, but stretch {missing} is in no shard's results ({} stretches in all): the trajectory or the configuration changed since `umbral plan`; make the plan again",
                committed.len()
            ),
        ));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let journal = Journal::in_dir(&a.out);
    // `start` replaces a journal left by an earlier merge; the lock keeps
    // another umbral process out of the directory meanwhile.
    let _lock = journal.lock()?;
    let mut w = journal.start(&run_identity(a, &setup)?)?;
    // One stretch's labelled points in memory at a time.
    for c in committed.values() {
        w.commit(&c.committed.result, &c.labels()?)?;
    }
    Ok(n)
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

/// A step's detectability, and whether it was demoted from barrier.
struct Demotion {
    flags: crate::detectability::StepDetectability,
    demoted: bool,
}

/// Barrier steps lower than the smallest height detectable at their foot
/// density, unless their own measurement is well supported (the
/// calibration's `[evidence]` rule: many bins that each stand well above
/// their standard error, over level surfaces), are demoted: no longer
/// barriers, their points go from label 5 to 8 (`label::BELOW_DETECTABLE`).
/// Label 5 claims "point of an inaccessible step"; where steps of that
/// height are not reliably found, a weakly measured one is within what
/// noise, joints and ramps make, so the data supports neither that claim
/// nor its opposite. They stay listed in `steps.csv`/`steps.geojson`,
/// flagged.
fn demote_below_detectable(
    steps: &mut [Step],
    results: &[crate::model::StretchResult],
    det: &crate::detectability::Detectability,
    min_height_m: f64,
    labels: &mut LabelStore,
) -> Vec<Demotion> {
    let flags = crate::detectability::step_detectability(steps, results, det, min_height_m);
    steps
        .iter_mut()
        .zip(flags)
        .map(|(s, flags)| {
            let demoted = s.barrier && flags.below_detectable && !flags.well_supported;
            if demoted {
                s.barrier = false;
                for &id in &s.point_ids {
                    if labels.get(id) == label::BARRIER_STEP {
                        labels.set(id, label::BELOW_DETECTABLE);
                    }
                }
            }
            Demotion { flags, demoted }
        })
        .collect()
}

/// The whole `umbral diagnose` command; prints a short report on stdout
/// unless `quiet_stdout`. No progress bar (see [`run_with_progress`]).
pub fn run(a: &DiagnoseArgs, quiet_stdout: bool) -> Result<DiagnoseReport> {
    run_with_progress(a, quiet_stdout, false)
}

/// [`run`], with a progress bar on stderr when `progress`.
///
/// A run that fails on bad input once its journal is open removes the
/// journal (a resume would fail the same way); one that fails on an I/O
/// error (a full disk, say) keeps it for `--resume`.
pub fn run_with_progress(
    a: &DiagnoseArgs,
    quiet_stdout: bool,
    progress: bool,
) -> Result<DiagnoseReport> {
    let mut opened = false;
    let r = run_inner(a, quiet_stdout, progress, &mut opened);
    if opened && matches!(r, Err(Error::BadInput { .. } | Error::Usage(_))) {
        let _ = Journal::in_dir(&a.out).remove();
    }
    r
}

fn run_inner(
    a: &DiagnoseArgs,
    quiet_stdout: bool,
    progress: bool,
    opened: &mut bool,
) -> Result<DiagnoseReport> {
    let started = Instant::now();
    let since = std::time::SystemTime::now();
    let mut times: Vec<(String, f64)> = Vec::new();
    let t = Instant::now();
    let setup = prepare(a)?;
    lock_stage(&mut times, "setup", t);
    let done = run_prepared(a, setup, started, times, quiet_stdout, progress, opened);
    if done.is_err() {
        remove_outputs_since(&a.out, since);
    }
    done
}

/// Output files of a run: what [`remove_outputs_since`] may remove.
fn is_output_name(name: &str) -> bool {
    const FIXED: &[&str] = &[
        "steps.geojson",
        "steps.csv",
        "report.html",
        "config.toml",
        "profile.toml",
        "summary.json",
    ];
    FIXED.contains(&name)
        || (name.starts_with("points") && name.ends_with(".laz"))
        || (name.starts_with("entrances") && (name.ends_with(".geojson") || name.ends_with(".csv")))
}

/// After a failed run: removes the output files of `out` written since
/// `since` (by this run), so that the directory holds no mix of this run's
/// and an earlier run's results. Best effort: what cannot be removed stays.
fn remove_outputs_since(out: &std::path::Path, since: std::time::SystemTime) {
    let Ok(dir) = std::fs::read_dir(out) else {
        return;
    };
    for e in dir.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let fresh = e
            .metadata()
            .and_then(|m| m.modified())
            .is_ok_and(|m| m >= since);
        if fresh && is_output_name(&name) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The run after [`prepare`]: the streaming pass, the checks that need the
/// points, and the outputs.
fn run_prepared(
    a: &DiagnoseArgs,
    setup: Setup,
    started: Instant,
    mut times: Vec<(String, f64)>,
    quiet_stdout: bool,
    progress: bool,
    opened: &mut bool,
) -> Result<DiagnoseReport> {
    let mut t = Instant::now();
    let method = a.method;

    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let total: Option<u64> = setup.infos.iter().map(|i| i.point_count).sum();
    let journal = Journal::in_dir(&a.out);
    // Held until the run returns: one process per output directory.
    let _lock = journal.lock()?;
    let plan = carry_plan(&setup.clouds, &setup.infos, a.points, &a.out)?;
    let (carry, layout) = plan.unzip();
    let resume = open_journal(a, &setup, &journal, quiet_stdout, carry.is_some())?;
    *opened = true;
    let resumed = resume.committed.len();
    let mut bar = Progress::new(progress, total, setup.seg.stretches().len());
    let engine = stream_pass(a, &setup, carry, &mut bar, resume)?;
    t = lock_stage(&mut times, "stream", t);
    let Setup {
        clouds,
        mut skipped,
        mut warnings,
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

    for p in &passes {
        let in_chunks: u64 = p.lost.iter().map(|c| c.points).sum();
        if !p.lost.is_empty() {
            skipped.push(Skipped {
                path: p.info.path.clone(),
                reason: chunks_skipped_reason(&p.lost),
                points_read: p.points,
                points_lost: Some(in_chunks),
                chunks_skipped: p.lost.iter().map(|c| [c.first, c.points]).collect(),
            });
        }
        if let Some(why) = &p.broken {
            skipped.push(Skipped {
                path: p.info.path.clone(),
                reason: why.clone(),
                points_read: p.points,
                points_lost: p
                    .info
                    .point_count
                    .map(|n| n.saturating_sub(p.points + in_chunks)),
                chunks_skipped: Vec::new(),
            });
        }
    }

    // Time base.
    let (shift, time_note) = check_time(&traj, &passes, &route, &mut warnings)?;
    check_shifts(&passes, &shifts, shift)?;

    let mut merged = merge_stage(&results, &mut labels, &cfg, &profile, method);
    let det = crate::detectability::Detectability::load_default()?;
    let detect = demote_below_detectable(
        &mut merged.steps,
        &results,
        &det,
        profile.step.min_height_m,
        &mut labels,
    );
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
        _ => write_points(&clouds, &passes, &labels, a.points, &a.out, &bar)?,
    };
    bar.finish();
    t = lock_stage(&mut times, "write_points", t);
    let barriers: Vec<&Step> = merged.steps.iter().filter(|s| s.barrier).collect();
    let listed: Vec<(&Step, crate::detectability::StepDetectability)> = merged
        .steps
        .iter()
        .zip(&detect)
        .filter(|(s, d)| s.barrier || d.demoted)
        .map(|(s, d)| (s, d.flags))
        .collect();
    let demoted = listed.len() - barriers.len();
    write_steps(&listed, geo.wgs84(), &profile.name, &a.out)?;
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
        clouds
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
        below_detectable_steps: demoted as u64,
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
        method_name(method),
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
        "skipped": skipped,
        "warnings": warnings,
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
            "resumed_stretches": resumed,
        },
    });
    let text = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Internal(format!("cannot write summary.json: {e}")))?;
    crate::io::atomic::write_atomic(a.out.join("summary.json"), format!("{text}\n").as_bytes())?;
    files.push(a.out.join("summary.json"));
    // Every output is in place: the journal has served its purpose.
    journal.remove()?;

    if !quiet_stdout {
        println!(
            "diagnosed {} points in {} stretches ({:.1} s, {:.0} points/s): {} in ROI, {} barrier step points, {} barrier steps; dropped {} before the start, {} after the end, {} too far from the path, {} in the scanner's lane",
            route.read,
            counts.stretches,
            seconds,
            if seconds > 0.0 { route.read as f64 / seconds } else { 0.0 },
            counts.in_roi,
            counts.step_points,
            counts.steps,
            route.before_start,
            route.after_end,
            route.too_far,
            route.in_lane
        );
        for f in &files {
            println!("  wrote {}", f.display());
        }
        if geo.wgs84().is_none() {
            println!("  {}", crate::io::geo::LOCAL_NOTE);
        }
    }
    for w in &warnings {
        eprintln!("umbral: warning: {w}");
    }
    for s in &skipped {
        match s.points_lost {
            Some(lost) if !s.chunks_skipped.is_empty() => eprintln!(
                "umbral: warning: {}: {lost} points lost in LAZ chunks that could not be decoded, the {} others used (--keep-going): {}",
                s.path.display(),
                s.points_read,
                s.reason
            ),
            Some(lost) if s.points_read > 0 => eprintln!(
                "umbral: warning: {}: used the first {} points, lost {lost} after the break (--keep-going): {}",
                s.path.display(),
                s.points_read,
                s.reason
            ),
            _ => eprintln!(
                "umbral: warning: skipped {} (--keep-going): {}",
                s.path.display(),
                s.reason
            ),
        }
    }
    Ok(DiagnoseReport {
        skipped,
        warnings,
        counts,
        seconds,
        files,
        entrances: ent.report,
    })
}
