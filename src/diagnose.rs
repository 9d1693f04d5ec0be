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
use crate::io::csv_out::{CsvColumn, CsvWriter, Field};
use crate::io::geo::ToWgs84;
use crate::io::geojson::{Feature, GeoJsonOptions, GeoJsonWriter, Geometry, Position};
use crate::io::las::{LasSource, RawLayout};
use crate::io::las_labelled::{LabelledLasWriter, LABEL_FIELD};
use crate::io::las_writer::{ExtraDataType, ExtraFieldDef, LasWriter, LasWriterConfig};
use crate::io::trajectory::{read_trajectory, ColumnMap, Trajectory, TrajectoryOptions};
use crate::io::{open_cloud, CloudFormat, CloudInfo, GpsTimeType};
use crate::model::{label, ExtraColumn, PointColumns, Side, Step};
use crate::stream::{self, CloudPass, RouteCounts};
use crate::trajectory::{segment, PathSample, Segmentation, StretchIndex};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
}

impl From<&RouteCounts> for Dropped {
    fn from(c: &RouteCounts) -> Self {
        Dropped {
            before_start: c.before_start,
            after_end: c.after_end,
            too_far: c.too_far,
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

/// Per-file label store: one byte per point, by index in the file.
struct Labels {
    files: Vec<Vec<u8>>,
}

impl Labels {
    fn new(passes: &[CloudPass]) -> Self {
        Labels {
            files: passes
                .iter()
                .map(|p| vec![0u8; p.points as usize])
                .collect(),
        }
    }
    fn get(&self, id: u64) -> Option<u8> {
        let (f, i) = ((id >> 40) as usize, (id & ((1 << 40) - 1)) as usize);
        self.files.get(f)?.get(i).copied()
    }
    fn set(&mut self, id: u64, l: u8) {
        let (f, i) = ((id >> 40) as usize, (id & ((1 << 40) - 1)) as usize);
        if let Some(v) = self.files.get_mut(f).and_then(|v| v.get_mut(i)) {
            *v = l;
        }
    }
}

/// The layout key of a LAS input: inputs with equal keys share one file.
fn las_key(l: &RawLayout) -> (u8, usize, [u64; 3], [u64; 3], Vec<u8>) {
    (
        l.point_format,
        l.record_len,
        l.scale.map(f64::to_bits),
        l.offset.map(f64::to_bits),
        l.extra_bytes_vlr().unwrap_or_default().to_vec(),
    )
}

/// Writes the chosen points of every input with their labels; returns the
/// files written and the number of points.
fn write_points(
    clouds: &[PathBuf],
    passes: &[CloudPass],
    labels: &Labels,
    choice: PointsChoice,
    out: &Path,
) -> Result<(Vec<PathBuf>, u64)> {
    if choice == PointsChoice::None {
        return Ok((Vec::new(), 0));
    }
    let is_las = |p: &CloudPass| matches!(p.info.format, CloudFormat::Las | CloudFormat::Laz);
    let mut layouts = Vec::new();
    for (c, p) in clouds.iter().zip(passes) {
        layouts.push(if is_las(p) {
            Some(LasSource::open(c)?.raw_layout())
        } else {
            None
        });
    }
    let one_file = clouds.len() == 1
        || (layouts.iter().all(Option::is_some)
            && layouts
                .windows(2)
                .all(|w| las_key(w[0].as_ref().unwrap()) == las_key(w[1].as_ref().unwrap())));
    let name = |k: usize| {
        if one_file {
            out.join("points.laz")
        } else {
            out.join(format!("points-{k}.laz"))
        }
    };
    let mut files = Vec::new();
    let mut total = 0u64;
    let mut shared: Option<LabelledLasWriter> = None;
    let mut records = Vec::new();
    let mut kept = Vec::new();
    let mut lab = Vec::new();
    for (k, c) in clouds.iter().enumerate() {
        let file_labels = &labels.files[k];
        if let Some(layout) = &layouts[k] {
            let mut src = LasSource::open(c)?;
            let mut own: Option<LabelledLasWriter> = None;
            let w: &mut LabelledLasWriter = if one_file {
                if shared.is_none() {
                    shared = Some(LabelledLasWriter::create(&name(0), layout, true)?);
                    files.push(name(0));
                }
                shared.as_mut().unwrap()
            } else {
                files.push(name(k));
                own.insert(LabelledLasWriter::create(&name(k), layout, true)?)
            };
            let len = layout.record_len;
            let mut at = 0usize;
            // Nothing of this file is kept: no need to decode it again.
            let any = file_labels.iter().any(|l| choice.keeps(*l));
            loop {
                if !any {
                    break;
                }
                let n = src.read_raw_chunk(stream::producer::CHUNK, &mut records)?;
                if n == 0 {
                    break;
                }
                kept.clear();
                lab.clear();
                for i in 0..n {
                    let l = file_labels.get(at + i).copied().unwrap_or(0);
                    if choice.keeps(l) {
                        kept.extend_from_slice(&records[i * len..(i + 1) * len]);
                        lab.push(l);
                    }
                }
                w.write(&kept, &lab)?;
                total += lab.len() as u64;
                at += n;
            }
            if let Some(w) = own {
                let _ = w.finish()?;
            }
        } else {
            total += write_columns(c, &name(k), file_labels, choice)?;
            files.push(name(k));
        }
    }
    if let Some(w) = shared {
        let _ = w.finish()?;
    }
    Ok((files, total))
}

/// A PLY/XYZ input written as LAS 1.4 format 6 from its columns.
fn write_columns(cloud: &Path, dest: &Path, labels: &[u8], choice: PointsChoice) -> Result<u64> {
    let mut src = open_cloud(cloud)?;
    let info = src.info().clone();
    let mut fields: Vec<ExtraFieldDef> = info
        .extra_fields
        .iter()
        .filter(|n| n.as_str() != LABEL_FIELD)
        .map(|n| ExtraFieldDef::new(n, ExtraDataType::F64, ""))
        .collect();
    fields.push(ExtraFieldDef::new(
        LABEL_FIELD,
        ExtraDataType::U8,
        "umbral label",
    ));
    let offset = info
        .bounds
        .filter(|b| !b.is_empty())
        .map(|b| [b.min[0].floor(), b.min[1].floor(), 0.0])
        .unwrap_or([0.0; 3]);
    let cfg = LasWriterConfig {
        offset,
        extra_fields: fields,
        compress: true,
        gps_time_type: info.gps_time_type.unwrap_or(GpsTimeType::AdjustedStandard),
        crs_wkt: info.crs.wkt.clone(),
        ..LasWriterConfig::default()
    };
    let mut w = LasWriter::create(dest, &cfg)?;
    let mut cols = PointColumns::default();
    let mut sel = PointColumns::default();
    loop {
        let n = src.read_chunk(stream::producer::CHUNK, &mut cols)?;
        if n == 0 {
            break;
        }
        sel.clear();
        sel.extra = cfg.extra_fields[..cfg.extra_fields.len() - 1]
            .iter()
            .map(|f| ExtraColumn {
                name: f.name.clone(),
                values: Vec::new(),
            })
            .chain([ExtraColumn {
                name: LABEL_FIELD.into(),
                values: Vec::new(),
            }])
            .collect();
        for i in 0..n {
            let l = labels.get(cols.index[i] as usize).copied().unwrap_or(0);
            if !choice.keeps(l) {
                continue;
            }
            sel.x.push(cols.x[i]);
            sel.y.push(cols.y[i]);
            sel.z.push(cols.z[i]);
            sel.gps_time.push(cols.gps_time[i]);
            sel.intensity.push(cols.intensity[i]);
            sel.classification.push(cols.classification[i]);
            sel.return_number.push(cols.return_number[i].min(15));
            sel.number_of_returns
                .push(cols.number_of_returns[i].min(15));
            sel.point_source_id.push(cols.point_source_id[i]);
            let last = sel.extra.len() - 1;
            for e in &mut sel.extra[..last] {
                let v = cols.extra(&e.name).map_or(f64::NAN, |c| c[i]);
                e.values.push(v);
            }
            sel.extra[last].values.push(f64::from(l));
        }
        w.write(&sel)?;
    }
    w.finish()
}

fn side_name(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// Writes `steps.geojson` (WGS84) and `steps.csv` (source CRS).
fn write_steps(steps: &[&Step], geo: &ToWgs84, profile: &str, out: &Path) -> Result<()> {
    let mut gj = GeoJsonWriter::create(out.join("steps.geojson"), &GeoJsonOptions::wgs84("steps"))?;
    let cols = [
        CsvColumn::new("id"),
        CsvColumn::new("stretch"),
        CsvColumn::new("side"),
        CsvColumn::fixed("x", 3),
        CsvColumn::fixed("y", 3),
        CsvColumn::fixed("x0", 3),
        CsvColumn::fixed("y0", 3),
        CsvColumn::fixed("z0", 3),
        CsvColumn::fixed("x1", 3),
        CsvColumn::fixed("y1", 3),
        CsvColumn::fixed("z1", 3),
        CsvColumn::fixed("height_max_m", 4),
        CsvColumn::fixed("height_median_m", 4),
        CsvColumn::fixed("width_m", 3),
        CsvColumn::fixed("ground_z", 3),
        CsvColumn::new("points"),
        CsvColumn::new("profile"),
    ];
    let mut csv = CsvWriter::create(out.join("steps.csv"), &cols)?;
    for (k, s) in steps.iter().enumerate() {
        let [a, b] = s.edge;
        let (cx, cy) = ((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0);
        let (lon0, lat0) = geo.lonlat(a[0], a[1])?;
        let (lon1, lat1) = geo.lonlat(b[0], b[1])?;
        let r3 = |v: f64| (v * 1000.0).round() / 1000.0;
        let r4 = |v: f64| (v * 10000.0).round() / 10000.0;
        let f = Feature::new(Geometry::LineString(vec![
            Position::xyz(lon0, lat0, a[2]),
            Position::xyz(lon1, lat1, b[2]),
        ]))
        .with("id", k as u64)
        .with(
            "height_m",
            serde_json::json!({"max": r4(s.height_max_m), "median": r4(s.height_median_m)}),
        )
        .with("width_m", r3(s.width_m))
        .with("side", side_name(s.side))
        .with("stretch", s.stretch as u64)
        .with("x", r3(cx))
        .with("y", r3(cy))
        .with("profile", profile);
        gj.write_feature(&f)?;
        csv.write_row(&[
            Field::from(k),
            Field::from(s.stretch),
            Field::from(side_name(s.side)),
            Field::from(cx),
            Field::from(cy),
            Field::from(a[0]),
            Field::from(a[1]),
            Field::from(a[2]),
            Field::from(b[0]),
            Field::from(b[1]),
            Field::from(b[2]),
            Field::from(s.height_max_m),
            Field::from(s.height_median_m),
            Field::from(s.width_m),
            Field::from(s.ground_z),
            Field::from(s.point_ids.len()),
            Field::from(profile),
        ])?;
    }
    let _ = gj.finish()?;
    let _ = csv.finish()?;
    Ok(())
}

/// The whole `umbral diagnose` command; prints a short report on stdout
/// unless `quiet_stdout`.
pub fn run(a: &DiagnoseArgs, quiet_stdout: bool) -> Result<DiagnoseReport> {
    let started = Instant::now();
    let mut times: Vec<(String, f64)> = Vec::new();
    let mut t = Instant::now();
    let cfg = PipelineConfig::load(a.config.as_deref())?;
    let profile = Profile::load(&a.profile)?;
    let method = a.method;

    // Inputs and CRS, before any long work.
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
    let geo = match &a.crs {
        Some(c) => ToWgs84::from_user(c)?,
        None => ToWgs84::for_file(&first.crs, &first.path)?,
    };

    // Trajectory, segmentation, plan distance.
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
    t = lock_stage(&mut times, "setup", t);

    // Producer → router.
    let mut router = stream::Router::new(&index);
    let passes = stream::read_clouds(&a.clouds, |k, cols| router.route(k, cols))?;
    t = lock_stage(&mut times, "read_route", t);

    // Time base.
    let (shift, time_note) = check_time(&traj, &passes)?;
    let seg = if shift != 0.0 {
        segment_path(&traj, shift, &cfg)?
    } else {
        seg
    };
    let (stretches, route) = router.finish(seg.stretches());

    // Workers.
    let results = stream::run_stretches(&stretches, &cfg, &profile, method);
    t = lock_stage(&mut times, "detect", t);

    // Labels per file, then the merge across borders.
    let mut labels = Labels::new(&passes);
    for (s, r) in stretches.iter().zip(&results) {
        for (id, l) in s.points.id[..s.owned].iter().zip(&r.labels) {
            labels.set(*id, *l);
        }
    }
    // Pieces of one step on both sides of a border are joined with the
    // detector's own linking distance along the façade.
    let link = match method {
        crate::detect::Method::Paper => cfg.steps.link_m,
        crate::detect::Method::Umbral => cfg.umbral.max_gap_m,
    };
    let merged = stream::merge_steps(&results, &profile, link, |id| labels.get(id));
    for id in &merged.relabel {
        labels.set(*id, label::BARRIER_STEP);
    }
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
    drop(stretches);
    t = lock_stage(&mut times, "merge", t);

    // Outputs.
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let (mut files, written) = write_points(&a.clouds, &passes, &labels, a.points, &a.out)?;
    t = lock_stage(&mut times, "write_points", t);
    let barriers: Vec<&Step> = merged.steps.iter().filter(|s| s.barrier).collect();
    write_steps(&barriers, &geo, &profile.name, &a.out)?;
    files.push(a.out.join("steps.geojson"));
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
    let _ = lock_stage(&mut times, "entrances", t);

    let mut per_label = vec![0u64; 8];
    for f in &labels.files {
        for l in f {
            let k = usize::from(*l);
            if k >= per_label.len() {
                per_label.resize(k + 1, 0);
            }
            per_label[k] += 1;
        }
    }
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
        },
        "method": method,
        "points_choice": a.points,
        "counts": counts,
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
    }
    Ok(DiagnoseReport {
        counts,
        seconds,
        files,
        entrances: ent.report,
    })
}
