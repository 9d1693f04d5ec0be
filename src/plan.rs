//! `umbral plan`: splits a campaign along its trajectory into contiguous
//! shards for a cluster, from the headers and the trajectory alone.
//!
//! A shard is a run of consecutive stretches. Every stretch is diagnosed
//! from its own points plus the overlap buffers of its neighbours, so a
//! shard that reads every point within reach of its stretches (its box
//! grown by the path distance and the overlap) computes each of them
//! exactly as a single run would; steps cut by a shard border are joined
//! afterwards by the same border merge that joins them across stretch
//! borders in one run. Nothing is lost or counted twice at a shard border
//! because each stretch is owned by exactly one shard.
//!
//! The plan directory holds `plan.json` (the manifest: the diagnose
//! options, the inputs' identity, the configuration hash and, per shard,
//! its stretches, stations, time span, box, input files and point
//! estimate), `umbral-array.sbatch` (a Slurm job array, one task per
//! shard, from `scripts/slurm/umbral-array.sbatch.in` with the
//! requests of `config/cluster.toml`) and an empty `logs/`.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::cli::{DiagnoseArgs, MergeArgs, PlanArgs, RunPlanArgs};
use crate::error::{Error, Result};
use crate::io::CloudInfo;
use crate::model::StretchFrame;
use crate::stream::journal::{self, Committed};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The shipped cluster defaults.
pub const CLUSTER_TOML: &str = include_str!("../config/cluster.toml");
/// The Slurm array template.
pub const SBATCH_TEMPLATE: &str = include_str!("../scripts/slurm/umbral-array.sbatch.in");
/// Format tag of `plan.json`.
pub const PLAN_FORMAT: &str = "umbral-plan/1";

/// `config/cluster.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterConfig {
    /// `[slurm]`.
    pub slurm: SlurmConfig,
}

/// What each array task asks Slurm for; see `config/cluster.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmConfig {
    /// Cores per task.
    pub cpus_per_task: u32,
    /// Memory per task, MB.
    pub mem_per_task_mb: u64,
    /// Throughput per core, points per second, for the time limit.
    pub points_per_cpu_second: f64,
    /// Factor on the estimated run time.
    pub time_safety_factor: f64,
    /// Smallest time limit, minutes.
    pub min_time_minutes: u64,
}

impl ClusterConfig {
    /// The shipped configuration, or the file at `path` instead.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        let (text, origin) = match path {
            None => (CLUSTER_TOML.to_string(), Path::new("config/cluster.toml")),
            Some(p) => (std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?, p),
        };
        let c: ClusterConfig = toml::from_str(&text).map_err(|e| {
            Error::bad_input(
                origin,
                format!("invalid cluster configuration: {}", e.message()),
            )
        })?;
        let s = &c.slurm;
        let bad = |what: &str| Err(Error::bad_input(origin, what.to_string()));
        if s.cpus_per_task == 0 {
            return bad("[slurm] cpus_per_task must be at least 1");
        }
        if s.mem_per_task_mb < 64 {
            return bad("[slurm] mem_per_task_mb must be at least 64");
        }
        if !(s.points_per_cpu_second.is_finite() && s.points_per_cpu_second > 0.0) {
            return bad("[slurm] points_per_cpu_second must be a positive number");
        }
        if !(s.time_safety_factor.is_finite() && s.time_safety_factor >= 1.0) {
            return bad("[slurm] time_safety_factor must be at least 1");
        }
        Ok(c)
    }
}

/// Identity of an input file, so a shard run can tell the file changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputFile {
    /// Absolute path.
    pub path: PathBuf,
    /// Size in bytes.
    pub size: u64,
    /// Points the header announces (None without a header).
    pub points: Option<u64>,
}

/// The `diagnose` options every shard runs with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedDiagnose {
    /// Absolute path of the trajectory.
    pub trajectory: PathBuf,
    /// Detector.
    pub method: crate::detect::Method,
    /// Profile name or absolute path of a profile file.
    pub profile: String,
    /// Absolute path of the pipeline configuration file, if any.
    pub config: Option<PathBuf>,
    /// Which points go to the point file.
    pub points: crate::diagnose::PointsChoice,
    /// `--traj-columns`.
    pub traj_columns: Option<String>,
    /// `--traj-no-time`.
    pub traj_no_time: bool,
    /// `--crs`.
    pub crs: Option<String>,
}

/// One shard: a run of consecutive stretches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shard {
    /// Shard id, 0-based, in travel order (the Slurm array index).
    pub id: usize,
    /// Stretches owned: `[first, end)`.
    pub stretches: [usize; 2],
    /// Stations (arc length along the path) of the owned stretches, m.
    pub station_m: [f64; 2],
    /// When the scanner was in them (trajectory time), if it has time.
    pub time_s: Option<[f64; 2]>,
    /// Plan box of every point the shard needs: the owned stretches grown
    /// by the path distance, the overlap and one vector length,
    /// `[min_x, min_y, max_x, max_y]`.
    pub bbox: [f64; 4],
    /// Indices into the plan's `inputs` of the files whose header box
    /// meets `bbox` (files without a header box are always listed).
    pub inputs: Vec<usize>,
    /// Points in reach, estimated from the header boxes and counts
    /// (uniform density within each file's box).
    pub estimated_points: u64,
}

/// `plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// [`PLAN_FORMAT`].
    pub format: String,
    /// umbral's version that made the plan.
    pub umbral_version: String,
    /// Inputs, in command-line order.
    pub inputs: Vec<InputFile>,
    /// Options of every shard's diagnose.
    pub diagnose: PlannedDiagnose,
    /// Hash of the effective configuration, profile and method
    /// ([`config_hash`]): shards made with another one are refused.
    pub config_hash: String,
    /// Stretches of the whole campaign.
    pub stretches: usize,
    /// Path length, m.
    pub length_m: f64,
    /// The shards.
    pub shards: Vec<Shard>,
    /// The Slurm requests written into the batch script.
    pub slurm: SlurmRequest,
}

/// Requests of each array task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlurmRequest {
    /// Batch script file name in the plan directory.
    pub script: String,
    /// `--cpus-per-task`.
    pub cpus_per_task: u32,
    /// `--mem`, MB.
    pub mem_mb: u64,
    /// `--time`, as Slurm writes it.
    pub time_limit: String,
}

/// Hash of what decides a shard's results: the effective pipeline
/// configuration, the profile and the method, as their TOML/JSON text.
pub fn config_hash(
    cfg: &crate::config::PipelineConfig,
    profile: &crate::config::Profile,
    method: crate::detect::Method,
) -> Result<String> {
    let mut text = cfg.to_toml()?;
    text.push('\n');
    text.push_str(
        &toml::to_string(profile)
            .map_err(|e| Error::Internal(format!("cannot write the profile as TOML: {e}")))?,
    );
    text.push('\n');
    text.push_str(&serde_json::to_string(&method).unwrap_or_default());
    Ok(format!("{:016x}", journal::Fnv64::of(text.as_bytes())))
}

/// Splits `n` stretches into `shards` contiguous runs as even as possible;
/// `[first, end)` per shard.
pub fn split_even(n: usize, shards: usize) -> Vec<[usize; 2]> {
    let k = shards.clamp(1, n.max(1));
    (0..k).map(|i| [i * n / k, (i + 1) * n / k]).collect()
}

/// Splits the stretches into shards of `length_m` of path each: shard k
/// starts at the first stretch border at or past k × `length_m` from the
/// start of the path (the last shard takes the remainder; a remainder
/// under half a shard joins the previous one).
pub fn split_by_length(frames: &[StretchFrame], length_m: f64) -> Vec<[usize; 2]> {
    let Some(first) = frames.first() else {
        return Vec::new();
    };
    let s0 = first.station_start;
    let total = frames.last().map_or(0.0, |f| f.station_end) - s0;
    let mut cuts = vec![0usize];
    let mut k = 1.0;
    while k * length_m < total - 0.5 * length_m {
        let at = s0 + k * length_m;
        // Borders within a millimetre of the mark count as on it.
        if let Some(i) = frames.iter().position(|f| f.station_start >= at - 1e-3) {
            if i > *cuts.last().unwrap_or(&0) {
                cuts.push(i);
            }
        }
        k += 1.0;
    }
    cuts.push(frames.len());
    cuts.iter()
        .zip(cuts.iter().skip(1))
        .map(|(a, e)| [*a, *e])
        .collect()
}

fn grow(b: &mut [f64; 4], x: f64, y: f64) {
    let [x0, y0, x1, y1] = b;
    *x0 = x0.min(x);
    *y0 = y0.min(y);
    *x1 = x1.max(x);
    *y1 = y1.max(y);
}

/// Plan box of the owned stretches `[a, e)` grown by `margin`.
fn shard_bbox(frames: &[StretchFrame], a: usize, e: usize, margin: f64) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for f in frames.iter().take(e).skip(a) {
        grow(&mut b, f.origin[0], f.origin[1]);
        grow(&mut b, f.end[0], f.end[1]);
    }
    let [x0, y0, x1, y1] = b;
    [x0 - margin, y0 - margin, x1 + margin, y1 + margin]
}

/// Points of `info` inside `bbox` if they fill the header box evenly;
/// `None` when the file meets the box not at all.
fn points_in(info: &CloudInfo, bbox: &[f64; 4]) -> Option<u64> {
    let Some(b) = info.bounds.filter(|b| !b.is_empty()) else {
        return Some(info.point_count.unwrap_or(0));
    };
    let ix = (b.max[0].min(bbox[2]) - b.min[0].max(bbox[0])).max(0.0);
    let iy = (b.max[1].min(bbox[3]) - b.min[1].max(bbox[1])).max(0.0);
    let meets =
        b.min[0] <= bbox[2] && bbox[0] <= b.max[0] && b.min[1] <= bbox[3] && bbox[1] <= b.max[1];
    if !meets {
        return None;
    }
    let area = (b.max[0] - b.min[0]) * (b.max[1] - b.min[1]);
    let n = info.point_count.unwrap_or(0) as f64;
    let share = if area > 0.0 {
        (ix * iy / area).min(1.0)
    } else {
        1.0
    };
    Some((n * share).round() as u64)
}

/// Slurm's `[D-]HH:MM:SS` for `minutes`.
pub fn slurm_time(minutes: u64) -> String {
    let (d, rem) = (minutes / 1440, minutes % 1440);
    let (h, m) = (rem / 60, rem % 60);
    if d > 0 {
        format!("{d}-{h:02}:{m:02}:00")
    } else {
        format!("{h:02}:{m:02}:00")
    }
}

/// Refuses paths a batch script cannot carry unquoted (Slurm reads
/// `#SBATCH --output=` lines without shell quoting).
fn script_safe(p: &Path, what: &str) -> Result<String> {
    let s = p.to_string_lossy().into_owned();
    if s.chars()
        .any(|c| c.is_whitespace() || c.is_control() || "'\"`$\\;&|<>*?!#%".contains(c))
    {
        return Err(Error::bad_input(
            p,
            format!("{what}: the path has a space, a quote or a shell character; the Slurm script cannot carry it (choose a plain path)"),
        ));
    }
    Ok(s)
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::io(p, e))
}

/// Builds the plan of `a` (without writing it).
pub fn make_plan(a: &PlanArgs, cluster: &ClusterConfig) -> Result<Plan> {
    let d = &a.diagnose;
    let setup = crate::diagnose::prepare(d)?;
    let frames = setup.seg.stretches();
    if frames.is_empty() {
        return Err(Error::bad_input(
            &d.trajectory,
            "the trajectory makes no stretch: nothing to plan",
        ));
    }
    let runs = match (a.shards, a.shard_length_m) {
        (Some(n), None) if n >= 1 => split_even(frames.len(), n),
        (None, Some(l)) if l.is_finite() && l > 0.0 => split_by_length(frames, l),
        (Some(_), None) => return Err(Error::Usage("--shards must be at least 1".into())),
        (None, Some(_)) => {
            return Err(Error::Usage(
                "--shard-length must be a positive length in metres".into(),
            ))
        }
        _ => {
            return Err(Error::Usage(
                "give exactly one of --shards N and --shard-length M".into(),
            ))
        }
    };
    let params = setup.seg.params();
    let margin = params.max_distance_m + params.overlap_m + params.vector_length_m;
    let mut shards = Vec::with_capacity(runs.len());
    for (id, &[s, e]) in runs.iter().enumerate() {
        let bbox = shard_bbox(frames, s, e, margin);
        let mut inputs = Vec::new();
        let mut estimated = 0u64;
        for (k, info) in setup.infos.iter().enumerate() {
            if let Some(n) = points_in(info, &bbox) {
                inputs.push(k);
                estimated += n;
            }
        }
        // The split functions give non-empty runs inside the path.
        let owned = frames.get(s..e).unwrap_or_default();
        let (Some(first), Some(last)) = (owned.first(), owned.last()) else {
            return Err(Error::Internal(format!(
                "shard {id}: stretches {s}..{e} are not a non-empty run of the path's {}",
                frames.len()
            )));
        };
        let time_s = match (first.t_enter, last.t_exit) {
            (Some(t0), Some(t1)) => Some([
                owned.iter().filter_map(|f| f.t_enter).fold(t0, f64::min),
                owned.iter().filter_map(|f| f.t_exit).fold(t1, f64::max),
            ]),
            _ => None,
        };
        shards.push(Shard {
            id,
            stretches: [s, e],
            station_m: [first.station_start, last.station_end],
            time_s,
            bbox,
            inputs,
            estimated_points: estimated,
        });
    }
    let sl = &cluster.slurm;
    let most = shards.iter().map(|s| s.estimated_points).max().unwrap_or(0);
    let seconds = most as f64 / (sl.points_per_cpu_second * f64::from(sl.cpus_per_task));
    let minutes = ((seconds * sl.time_safety_factor / 60.0).ceil() as u64).max(sl.min_time_minutes);
    let mut inputs = Vec::new();
    for (c, info) in d.clouds.iter().zip(&setup.infos) {
        inputs.push(InputFile {
            path: absolute(c)?,
            size: info.file_size,
            points: info.point_count,
        });
    }
    let profile = if Path::new(&d.profile).is_file() {
        absolute(Path::new(&d.profile))?
            .to_string_lossy()
            .into_owned()
    } else {
        d.profile.clone()
    };
    Ok(Plan {
        format: PLAN_FORMAT.into(),
        umbral_version: env!("CARGO_PKG_VERSION").into(),
        inputs,
        diagnose: PlannedDiagnose {
            trajectory: absolute(&d.trajectory)?,
            method: d.method,
            profile,
            config: d.config.as_deref().map(absolute).transpose()?,
            points: d.points,
            traj_columns: d.traj_columns.clone(),
            traj_no_time: d.traj_no_time,
            crs: d.crs.clone(),
        },
        config_hash: config_hash(&setup.cfg, &setup.profile, d.method)?,
        stretches: frames.len(),
        length_m: setup.seg.length_m(),
        shards,
        slurm: SlurmRequest {
            script: "umbral-array.sbatch".into(),
            cpus_per_task: sl.cpus_per_task,
            mem_mb: sl.mem_per_task_mb,
            time_limit: slurm_time(minutes),
        },
    })
}

/// The batch script of `plan` in `dir`, running `umbral`.
pub fn sbatch_script(plan: &Plan, dir: &Path, umbral: &Path) -> Result<String> {
    let dir_s = script_safe(dir, "plan directory")?;
    let bin_s = script_safe(umbral, "umbral binary")?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plan".into());
    let job: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    Ok(SBATCH_TEMPLATE
        .replace("@PLAN_DIR@", &dir_s)
        .replace("@UMBRAL@", &bin_s)
        .replace("@JOB_NAME@", &format!("umbral-{job}"))
        .replace("@LAST_SHARD@", &(plan.shards.len() - 1).to_string())
        .replace("@CPUS@", &plan.slurm.cpus_per_task.to_string())
        .replace("@MEM_MB@", &plan.slurm.mem_mb.to_string())
        .replace("@TIME_LIMIT@", &plan.slurm.time_limit))
}

/// Reads and checks `DIR/plan.json`.
pub fn read_plan(dir: &Path) -> Result<Plan> {
    let path = dir.join("plan.json");
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let plan: Plan = serde_json::from_str(&text)
        .map_err(|e| Error::bad_input(&path, format!("not an umbral plan: {e}")))?;
    if plan.format != PLAN_FORMAT {
        return Err(Error::bad_input(
            &path,
            format!(
                "plan format {:?}, this umbral reads {PLAN_FORMAT:?}",
                plan.format
            ),
        ));
    }
    plan.check().map_err(|what| {
        Error::bad_input(
            &path,
            format!("{what}: the plan was edited or damaged; make it again with `umbral plan`"),
        )
    })?;
    Ok(plan)
}

impl Plan {
    /// What `umbral plan` guarantees and the shard runs and the merge rely
    /// on: shard `k` has id `k`; the shards own non-empty, consecutive runs
    /// of stretches that together are `0..stretches`; each lists plan
    /// inputs in increasing order (so moving point ids from a shard's input
    /// list to the plan's keeps their order). Says what is wrong otherwise.
    pub fn check(&self) -> std::result::Result<(), String> {
        let mut next = 0usize;
        for (k, sh) in self.shards.iter().enumerate() {
            if sh.id != k {
                return Err(format!("shard {k} of the list has id {}", sh.id));
            }
            let [s, e] = sh.stretches;
            if s != next || e <= s {
                return Err(format!(
                    "shard {k} owns stretches {s}..{e}, but it must start at stretch {next} and own at least one"
                ));
            }
            next = e;
            if let Some(&i) = sh.inputs.iter().find(|&&i| i >= self.inputs.len()) {
                return Err(format!(
                    "shard {k} reads input {i}, but the plan has {} input(s)",
                    self.inputs.len()
                ));
            }
            if sh
                .inputs
                .iter()
                .zip(sh.inputs.iter().skip(1))
                .any(|(a, b)| a >= b)
            {
                return Err(format!(
                    "shard {k} lists its inputs {:?} out of increasing order",
                    sh.inputs
                ));
            }
        }
        if self.shards.is_empty() || next != self.stretches {
            return Err(format!(
                "the shards own stretches 0..{next}, but the plan has {} stretches",
                self.stretches
            ));
        }
        Ok(())
    }

    /// Input `i` of the plan (checked by [`Plan::check`]: every shard's
    /// inputs are in range).
    fn input(&self, i: usize, plan_dir: &Path) -> Result<&InputFile> {
        self.inputs.get(i).ok_or_else(|| {
            Error::bad_input(
                plan_dir.join("plan.json"),
                format!("no input {i} (the plan has {})", self.inputs.len()),
            )
        })
    }

    /// The `diagnose` arguments of shard runs (output directory `out`).
    pub fn diagnose_args(&self, out: PathBuf) -> DiagnoseArgs {
        let d = &self.diagnose;
        DiagnoseArgs {
            clouds: self.inputs.iter().map(|i| i.path.clone()).collect(),
            trajectory: d.trajectory.clone(),
            out,
            method: d.method,
            profile: d.profile.clone(),
            config: d.config.clone(),
            points: d.points,
            traj_columns: d.traj_columns.clone(),
            traj_no_time: d.traj_no_time,
            crs: d.crs.clone(),
            keep_going: false,
            resume: false,
            plan: None,
            shard: None,
        }
    }
}

/// `umbral plan`.
pub fn run(a: &PlanArgs) -> Result<()> {
    if a.diagnose.plan.is_some() || a.diagnose.resume {
        return Err(Error::Usage(
            "--plan, --shard and --resume belong to `umbral diagnose`, not to `umbral plan`".into(),
        ));
    }
    let cluster = ClusterConfig::load(a.cluster_config.as_deref())?;
    let plan = make_plan(a, &cluster)?;
    let dir = absolute(&a.diagnose.out)?;
    let umbral = match &a.umbral {
        Some(p) => absolute(p)?,
        None => std::env::current_exe().map_err(|e| Error::io("umbral", e))?,
    };
    let script = sbatch_script(&plan, &dir, &umbral)?;
    std::fs::create_dir_all(dir.join("logs")).map_err(|e| Error::io(dir.join("logs"), e))?;
    let json = serde_json::to_string_pretty(&plan)
        .map_err(|e| Error::Internal(format!("cannot write plan.json: {e}")))?;
    crate::io::atomic::write_atomic(dir.join("plan.json"), format!("{json}\n").as_bytes())?;
    let script_path = dir.join(&plan.slurm.script);
    crate::io::atomic::write_atomic(&script_path, script.as_bytes())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&script_path, std::fs::Permissions::from_mode(0o755))
            .map_err(|e| Error::io(&script_path, e))?;
    }
    println!(
        "planned {} stretches ({:.0} m) in {} shards into {}",
        plan.stretches,
        plan.length_m,
        plan.shards.len(),
        dir.display()
    );
    for s in &plan.shards {
        println!(
            "  shard {}: stretches {}..{} ({:.0}-{:.0} m), {} input file(s), ~{} points",
            s.id,
            s.stretches[0],
            s.stretches[1],
            s.station_m[0],
            s.station_m[1],
            s.inputs.len(),
            s.estimated_points
        );
    }
    println!(
        "  submit: sbatch {}   (each task: {} CPUs, {} MB, {})",
        script_path.display(),
        plan.slurm.cpus_per_task,
        plan.slurm.mem_mb,
        plan.slurm.time_limit
    );
    Ok(())
}

/// Format tag of a finished shard's `shard.json`.
pub const SHARD_FORMAT: &str = "umbral-shard/1";

/// `PLAN_DIR/shards/K/shard.json`: written once the shard's every stretch
/// is committed to its journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardDone {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// Shard id.
    pub shard: usize,
    /// Stretches owned and committed, `[first, end)`.
    pub stretches: [usize; 2],
    /// The plan's inputs it read (indices into the plan's `inputs`).
    pub inputs: Vec<usize>,
    /// Configuration hash it ran with.
    pub config_hash: String,
    /// Points it read.
    pub points_read: u64,
}

/// The directory of shard `k`'s results.
pub fn shard_dir(plan_dir: &Path, k: usize) -> PathBuf {
    plan_dir.join("shards").join(k.to_string())
}

/// `umbral diagnose --plan PLAN_DIR --shard K`.
pub fn run_shard(a: &DiagnoseArgs, progress: bool) -> Result<()> {
    let (Some(dir), Some(k)) = (a.plan.as_deref(), a.shard) else {
        return Err(Error::Usage("--plan needs --shard K".into()));
    };
    let plan = read_plan(dir)?;
    let Some(shard) = plan.shards.get(k) else {
        return Err(Error::Usage(format!(
            "--shard {k}: the plan in {} has shards 0 to {}",
            dir.display(),
            plan.shards.len().saturating_sub(1)
        )));
    };
    for i in &shard.inputs {
        let f = plan.input(*i, dir)?;
        let size = std::fs::metadata(&f.path)
            .map_err(|e| Error::io(&f.path, e))?
            .len();
        if size != f.size {
            return Err(Error::bad_input(
                &f.path,
                format!("the file changed since the plan was made ({} bytes, the plan says {}): plan again", size, f.size),
            ));
        }
    }
    let out = shard_dir(dir, k);
    let done = out.join("shard.json");
    // A rerun of a finished shard (a resubmitted array) does nothing.
    if let Ok(d) = read_shard_done(&done) {
        if d.config_hash == plan.config_hash && d.stretches == shard.stretches {
            println!("shard {k} was already done: {}", done.display());
            return Ok(());
        }
    }
    let mut args = plan.diagnose_args(out.clone());
    args.clouds = shard
        .inputs
        .iter()
        .map(|&i| plan.input(i, dir).map(|f| f.path.clone()))
        .collect::<Result<_>>()?;
    let pass =
        crate::diagnose::run_shard_pass(&args, shard.stretches, &plan.config_hash, progress)?;
    let record = ShardDone {
        format: SHARD_FORMAT.into(),
        shard: k,
        stretches: shard.stretches,
        inputs: shard.inputs.clone(),
        config_hash: pass.config_hash,
        points_read: pass.points_read,
    };
    let json = serde_json::to_string_pretty(&record)
        .map_err(|e| Error::Internal(format!("cannot write shard.json: {e}")))?;
    crate::io::atomic::write_atomic(&done, format!("{json}\n").as_bytes())?;
    println!(
        "shard {k}: stretches {}..{} diagnosed ({} committed), {} points read from {} file(s)",
        shard.stretches[0],
        shard.stretches[1],
        pass.committed,
        pass.points_read,
        shard.inputs.len()
    );
    Ok(())
}

fn read_shard_done(path: &Path) -> Result<ShardDone> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let d: ShardDone = serde_json::from_str(&text)
        .map_err(|e| Error::bad_input(path, format!("not a shard record: {e}")))?;
    if d.format != SHARD_FORMAT {
        return Err(Error::bad_input(
            path,
            format!("shard record format {:?}", d.format),
        ));
    }
    Ok(d)
}

/// The last non-empty line of a shard's Slurm/run-plan error log, if any.
fn log_tail(plan_dir: &Path, k: usize) -> Option<String> {
    let text =
        std::fs::read_to_string(plan_dir.join("logs").join(format!("shard-{k}.err"))).ok()?;
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .map(|l| l.trim().to_string())
}

/// Point id with its file index moved from the shard's input list to the
/// plan's (`inputs[j]` is the plan index of the shard's file `j`). The map
/// is increasing, so every order by id is kept. None when the id names a
/// file the shard did not read.
fn remap_id(id: u64, inputs: &[usize]) -> Option<u64> {
    let file = usize::try_from(id >> 40).ok()?;
    let global = inputs.get(file)?;
    Some(crate::model::point_id(*global, id & ((1u64 << 40) - 1)))
}

/// One committed stretch of a shard, read from its journal with its
/// labelled points left in the file: `umbral merge` loads them one stretch
/// at a time, so it never holds a campaign's labels at once.
#[derive(Debug, Clone)]
pub struct ShardStretch {
    /// The result (steps already in the plan's point ids) and where its
    /// labelled points are.
    pub committed: Committed,
    /// The shard's journal file.
    pub records: std::sync::Arc<Path>,
    /// The shard's id.
    pub shard: usize,
    /// The plan's input index of each of the shard's inputs.
    pub inputs: std::sync::Arc<[usize]>,
}

impl ShardStretch {
    /// The stretch's labelled points, in the plan's point ids (read from
    /// the shard's journal each time: nothing is kept).
    pub fn labels(&self) -> Result<Vec<(u64, u8)>> {
        let mut labelled = self.committed.read_labels(&self.records)?;
        for (id, _) in &mut labelled {
            *id = remap_id(*id, &self.inputs).ok_or_else(|| self.foreign(*id))?;
        }
        Ok(labelled)
    }

    fn foreign(&self, id: u64) -> Error {
        Error::bad_input(
            &self.records,
            format!(
                "stretch {}: point id {id} names input {} but shard {} read {} input(s): not this plan's shard journal",
                self.committed.result.stretch,
                id >> 40,
                self.shard,
                self.inputs.len()
            ),
        )
    }
}

/// Reads every shard's committed stretches, in the plan's point ids;
/// refuses a plan with a missing, failed or foreign shard, naming them.
/// Each stretch's labelled points are checked here and left in the shard's
/// journal ([`ShardStretch::labels`]).
pub fn collect_shards(dir: &Path, plan: &Plan) -> Result<BTreeMap<usize, ShardStretch>> {
    let mut problems = Vec::new();
    let mut all = BTreeMap::new();
    for s in &plan.shards {
        let sd = shard_dir(dir, s.id);
        let done = match read_shard_done(&sd.join("shard.json")) {
            Ok(d) => d,
            Err(_) => {
                let why = match log_tail(dir, s.id) {
                    Some(l) => format!("shard {}: not finished; its log ends: {l}", s.id),
                    None => format!(
                        "shard {}: not run or not finished (no {})",
                        s.id,
                        sd.join("shard.json").display()
                    ),
                };
                problems.push(why);
                continue;
            }
        };
        if done.config_hash != plan.config_hash {
            problems.push(format!(
                "shard {}: made with another configuration (hash {}, plan {})",
                s.id, done.config_hash, plan.config_hash
            ));
            continue;
        }
        if done.stretches != s.stretches || done.inputs != s.inputs {
            problems.push(format!("shard {}: made from another plan", s.id));
            continue;
        }
        let records: std::sync::Arc<Path> = sd
            .join(journal::DIR_NAME)
            .join(journal::RECORDS_FILE)
            .into();
        let inputs: std::sync::Arc<[usize]> = s.inputs.clone().into();
        let mut loaded = journal::read_records(&records, plan.stretches, true)?;
        for i in s.stretches[0]..s.stretches[1] {
            let Some(c) = loaded.committed.remove(&i) else {
                problems.push(format!(
                    "shard {}: stretch {i} missing from {}",
                    s.id,
                    records.display()
                ));
                break;
            };
            let mut st = ShardStretch {
                committed: c,
                records: records.clone(),
                shard: s.id,
                inputs: inputs.clone(),
            };
            let mut steps = std::mem::take(&mut st.committed.result.steps);
            for step in &mut steps {
                for id in &mut step.point_ids {
                    *id = remap_id(*id, &st.inputs).ok_or_else(|| st.foreign(*id))?;
                }
            }
            st.committed.result.steps = steps;
            // Every label is checked now, so that the merge refuses a
            // foreign journal before it writes anything; it is read again,
            // one stretch at a time, when the merged journal is written.
            let _ = st.labels()?;
            let _ = all.insert(i, st);
        }
    }
    if !problems.is_empty() {
        return Err(Error::bad_input(
            dir,
            format!(
                "{} of {} shards cannot be merged: {}. Rerun those shards (e.g. sbatch --array=K) and merge again",
                problems.len(),
                plan.shards.len(),
                problems.join("; ")
            ),
        ));
    }
    Ok(all)
}

/// `umbral merge PLAN_DIR --out DIR`: the outputs of one run over the
/// whole campaign, from the shards' committed stretches (the points are
/// read once more for the point file and the counts; nothing is diagnosed
/// again). Byte-identical to a single `diagnose` of the plan's inputs.
pub fn merge(a: &MergeArgs, progress: bool) -> Result<crate::diagnose::DiagnoseReport> {
    let plan = read_plan(&a.plan)?;
    let all = collect_shards(&a.plan, &plan)?;
    let mut full = plan.diagnose_args(a.out.clone());
    full.resume = true;
    let _ = crate::diagnose::write_full_journal(&full, &all)?;
    crate::diagnose::run_with_progress(&full, false, progress)
}

/// `umbral run-plan PLAN_DIR --jobs J [--out DIR]`: every unfinished shard
/// as a child `umbral diagnose --plan PLAN_DIR --shard K`, J at a time,
/// logs in `PLAN_DIR/logs/` as under Slurm; then the merge.
pub fn run_plan(a: &RunPlanArgs, threads: Option<usize>, progress: bool) -> Result<()> {
    if a.jobs == 0 {
        return Err(Error::Usage("--jobs must be at least 1".into()));
    }
    let plan = read_plan(&a.plan)?;
    let exe = std::env::current_exe().map_err(|e| Error::io("umbral", e))?;
    let logs = a.plan.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| Error::io(&logs, e))?;
    let cores = threads.unwrap_or_else(rayon::current_num_threads);
    let per_job = (cores / a.jobs).max(1);
    let mut queue: Vec<usize> = plan.shards.iter().map(|s| s.id).rev().collect();
    let mut running: Vec<(usize, std::process::Child)> = Vec::new();
    let mut failed = Vec::new();
    while !queue.is_empty() || !running.is_empty() {
        while running.len() < a.jobs {
            let Some(k) = queue.pop() else { break };
            let out = std::fs::File::create(logs.join(format!("shard-{k}.out")))
                .map_err(|e| Error::io(logs.join(format!("shard-{k}.out")), e))?;
            let err = std::fs::File::create(logs.join(format!("shard-{k}.err")))
                .map_err(|e| Error::io(logs.join(format!("shard-{k}.err")), e))?;
            let child = std::process::Command::new(&exe)
                .arg("--quiet")
                .arg("--threads")
                .arg(per_job.to_string())
                .arg("diagnose")
                .arg("--plan")
                .arg(&a.plan)
                .arg("--shard")
                .arg(k.to_string())
                .stdin(std::process::Stdio::null())
                .stdout(out)
                .stderr(err)
                .spawn()
                .map_err(|e| Error::io(&exe, e))?;
            running.push((k, child));
        }
        // Wait for the oldest child (shards are similar in size).
        let (k, mut child) = running.remove(0);
        let status = child.wait().map_err(|e| Error::io(&exe, e))?;
        if status.success() {
            if !progress {
                continue;
            }
            eprintln!("run-plan: shard {k} done");
        } else {
            failed.push(k);
            eprintln!(
                "run-plan: shard {k} failed ({status}): {}",
                log_tail(&a.plan, k).unwrap_or_default()
            );
        }
    }
    if !failed.is_empty() {
        return Err(Error::bad_input(
            &a.plan,
            format!(
                "shards {failed:?} failed (logs in {}); rerun with the same command to retry them",
                logs.display()
            ),
        ));
    }
    println!(
        "run-plan: {} shards done in {}",
        plan.shards.len(),
        a.plan.display()
    );
    if let Some(out) = &a.out {
        let _ = merge(
            &MergeArgs {
                plan: a.plan.clone(),
                out: out.clone(),
            },
            progress,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn even_split_covers_every_stretch_once() {
        for n in [1usize, 2, 7, 20, 101] {
            for k in [1usize, 2, 3, 4, 50, 200] {
                let runs = split_even(n, k);
                assert_eq!(runs.len(), k.min(n));
                assert_eq!(runs[0][0], 0);
                assert_eq!(runs.last().unwrap()[1], n);
                for w in runs.windows(2) {
                    assert_eq!(w[0][1], w[1][0]);
                }
                let sizes: Vec<usize> = runs.iter().map(|r| r[1] - r[0]).collect();
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1 && *lo >= 1, "{n} in {k}: {sizes:?}");
            }
        }
    }

    fn sample_plan() -> Plan {
        let shard = |id: usize, stretches: [usize; 2], inputs: Vec<usize>| Shard {
            id,
            stretches,
            station_m: [0.0, 1.0],
            time_s: None,
            bbox: [0.0, 0.0, 1.0, 1.0],
            inputs,
            estimated_points: 10,
        };
        let input = |n: &str| InputFile {
            path: PathBuf::from(n),
            size: 100,
            points: Some(10),
        };
        Plan {
            format: PLAN_FORMAT.into(),
            umbral_version: "0".into(),
            inputs: vec![input("/a.laz"), input("/b.laz"), input("/c.laz")],
            diagnose: PlannedDiagnose {
                trajectory: PathBuf::from("/t.csv"),
                method: crate::detect::Method::Umbral,
                profile: "paper".into(),
                config: None,
                points: crate::diagnose::PointsChoice::Roi,
                traj_columns: None,
                traj_no_time: false,
                crs: None,
            },
            config_hash: "0".into(),
            stretches: 7,
            length_m: 70.0,
            shards: vec![shard(0, [0, 3], vec![0, 1]), shard(1, [3, 7], vec![1, 2])],
            slurm: SlurmRequest {
                script: "umbral-array.sbatch".into(),
                cpus_per_task: 1,
                mem_mb: 64,
                time_limit: "00:10:00".into(),
            },
        }
    }

    /// Writes `plan` as `dir/plan.json` and reads it back.
    fn round_trip(dir: &Path, plan: &Plan) -> Result<Plan> {
        std::fs::write(
            dir.join("plan.json"),
            serde_json::to_string_pretty(plan).unwrap(),
        )
        .unwrap();
        read_plan(dir)
    }

    #[test]
    fn an_edited_plan_json_is_refused_naming_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let good = sample_plan();
        assert_eq!(round_trip(dir.path(), &good).unwrap(), good);
        type Edit = Box<dyn Fn(&mut Plan)>;
        let cases: Vec<(&str, Edit)> = vec![
            (
                "shard 1 reads input 3, but the plan has 3 input(s)",
                Box::new(|p| p.shards[1].inputs = vec![1, 3]),
            ),
            (
                "shard 0 lists its inputs [1, 0] out of increasing order",
                Box::new(|p| p.shards[0].inputs = vec![1, 0]),
            ),
            (
                "shard 1 of the list has id 4",
                Box::new(|p| p.shards[1].id = 4),
            ),
            (
                "shard 1 owns stretches 4..7, but it must start at stretch 3",
                Box::new(|p| p.shards[1].stretches = [4, 7]),
            ),
            (
                "shard 1 owns stretches 3..3, but it must start at stretch 3 and own at least one",
                Box::new(|p| p.shards[1].stretches = [3, 3]),
            ),
            (
                "the shards own stretches 0..9, but the plan has 7 stretches",
                Box::new(|p| p.shards[1].stretches = [3, 9]),
            ),
            (
                "the shards own stretches 0..7, but the plan has 8 stretches",
                Box::new(|p| p.stretches = 8),
            ),
            (
                "the shards own stretches 0..0, but the plan has 7 stretches",
                Box::new(|p| p.shards.clear()),
            ),
        ];
        for (want, edit) in cases {
            let mut p = good.clone();
            edit(&mut p);
            let e = round_trip(dir.path(), &p).unwrap_err();
            assert_eq!(e.exit_code(), 2);
            let msg = e.to_string();
            assert!(msg.contains("plan.json: "), "{msg}");
            assert!(msg.contains(want), "{want}: {msg}");
            assert!(msg.ends_with("make it again with `umbral plan`"), "{msg}");
        }
    }

    #[test]
    fn a_shard_journal_naming_an_unread_input_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut plan = sample_plan();
        plan.stretches = 1;
        plan.shards.truncate(1);
        plan.shards[0].stretches = [0, 1];
        let sd = shard_dir(dir.path(), 0);
        let jd = sd.join(journal::DIR_NAME);
        std::fs::create_dir_all(&jd).unwrap();
        let done = ShardDone {
            format: SHARD_FORMAT.into(),
            shard: 0,
            stretches: [0, 1],
            inputs: vec![0, 1],
            config_hash: plan.config_hash.clone(),
            points_read: 3,
        };
        std::fs::write(sd.join("shard.json"), serde_json::to_string(&done).unwrap()).unwrap();
        let result = crate::model::StretchResult {
            stretch: 0,
            labels: Vec::new(),
            steps: Vec::new(),
            sides: Vec::new(),
            entrances: Default::default(),
        };
        let records = jd.join(journal::RECORDS_FILE);
        let mut w = journal::JournalWriter::open(&records, 0).unwrap();
        // The shard read two inputs; its file 1 is the plan's input 1.
        let ok = [(crate::model::point_id(1, 4), 1u8)];
        w.commit(&result, &ok).unwrap();
        drop(w);
        let all = collect_shards(dir.path(), &plan).unwrap();
        assert!(all[&0].committed.labelled.is_empty());
        assert_eq!(all[&0].labels().unwrap(), ok.to_vec());
        // A point of the shard's file 2, which it never read.
        let mut w = journal::JournalWriter::open(&records, 0).unwrap();
        w.commit(&result, &[(crate::model::point_id(2, 4), 1)])
            .unwrap();
        drop(w);
        let e = collect_shards(dir.path(), &plan).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let msg = e.to_string();
        assert!(msg.contains(journal::RECORDS_FILE), "{msg}");
        assert!(
            msg.contains(
                "stretch 0: point id 2199023255556 names input 2 but shard 0 read 2 input(s)"
            ),
            "{msg}"
        );

        assert_eq!(
            remap_id(crate::model::point_id(1, 5), &[0, 2]),
            Some(crate::model::point_id(2, 5))
        );
        assert_eq!(remap_id(crate::model::point_id(2, 5), &[0, 2]), None);
        assert_eq!(remap_id(u64::MAX, &[0, 2]), None);
    }

    #[test]
    fn slurm_time_format() {
        assert_eq!(slurm_time(10), "00:10:00");
        assert_eq!(slurm_time(125), "02:05:00");
        assert_eq!(slurm_time(1440 + 61), "1-01:01:00");
    }

    #[test]
    fn fnv_is_stable() {
        // Reference values of FNV-1a 64 (the plan's configuration hash).
        assert_eq!(journal::Fnv64::of(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(journal::Fnv64::of(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn shipped_cluster_config_loads_and_bad_values_are_refused() {
        let c = ClusterConfig::load(None).unwrap();
        assert!(c.slurm.cpus_per_task >= 1);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(
            &p,
            CLUSTER_TOML.replace("cpus_per_task = 2", "cpus_per_task = 0"),
        )
        .unwrap();
        let e = ClusterConfig::load(Some(&p)).unwrap_err();
        assert!(
            e.to_string().contains("cpus_per_task") && e.to_string().contains("c.toml"),
            "{e}"
        );
        std::fs::write(&p, format!("{CLUSTER_TOML}\nnodes = 3\n")).unwrap();
        assert!(ClusterConfig::load(Some(&p)).is_err());
    }

    #[test]
    fn unsafe_paths_are_refused_for_the_script() {
        assert!(script_safe(Path::new("/data/plan-1"), "d").is_ok());
        for bad in ["/data/my plan", "/data/it's", "/data/$HOME", "/a\nb"] {
            let e = script_safe(Path::new(bad), "plan directory").unwrap_err();
            assert_eq!(e.exit_code(), 2);
        }
    }
}
