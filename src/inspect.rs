//! `umbral info`: what a user runs first on new data.
//!
//! Header facts come from the readers in [`crate::io`]; unless asked for
//! headers only, one chunked pass over the points checks that they can all be
//! read and measures what headers do not say reliably (bounds, time range,
//! occupied-area density). With a trajectory, it says whether cloud and
//! trajectory share a time base and a CRS, and how much of the cloud the
//! trajectory covers.

use crate::cli::InfoArgs;
use crate::error::Result;
use crate::io::trajectory::{read_trajectory, ColumnMap, Trajectory, TrajectoryOptions};
use crate::io::{open_cloud, CloudInfo, GpsTimeType, PointSource};
use crate::model::{Bounds3, PointColumns};
use crate::timebase::{self, TimeBase};
use serde::Serialize;
use std::collections::HashSet;
use std::path::Path;

/// Side of the square cells used to measure occupied area, metres.
const DENSITY_CELL_M: f64 = 1.0;
/// Points per read call in the scan.
const CHUNK: usize = 65_536;

/// What one pass over a cloud's points measured.
#[derive(Debug, Clone, Serialize)]
pub struct ScanStats {
    /// Points actually read.
    pub points_read: u64,
    /// Bounds of the points read.
    pub bounds: Option<Bounds3>,
    /// Smallest and largest finite GPS time, when the points carry time.
    pub time_range: Option<[f64; 2]>,
    /// Points whose GPS time is NaN or infinite.
    pub time_not_finite: u64,
    /// Points whose time is smaller than the previous point's.
    pub time_decreasing_steps: u64,
    /// Area covered by points, in m², counted as occupied square cells of
    /// `cell_m` side in plan view.
    pub occupied_area_m2: f64,
    /// Cell side used for `occupied_area_m2`.
    pub cell_m: f64,
    /// Points per m² of occupied plan area.
    pub density_per_m2: f64,
}

/// Reads every point of `src` once and measures it.
pub fn scan_cloud(src: &mut dyn PointSource) -> Result<ScanStats> {
    let mut cols = PointColumns::default();
    let mut bounds = Bounds3::empty();
    let mut tmin = f64::INFINITY;
    let mut tmax = f64::NEG_INFINITY;
    let mut not_finite = 0u64;
    let mut decreasing = 0u64;
    let mut prev_t = f64::NEG_INFINITY;
    let mut cells: HashSet<(i64, i64)> = HashSet::new();
    let mut n = 0u64;
    loop {
        let got = src.read_chunk(CHUNK, &mut cols)?;
        if got == 0 {
            break;
        }
        n += got as u64;
        for i in 0..cols.len() {
            let (x, y, z) = (cols.x[i], cols.y[i], cols.z[i]);
            bounds.grow([x, y, z]);
            let _ = cells.insert((
                (x / DENSITY_CELL_M).floor() as i64,
                (y / DENSITY_CELL_M).floor() as i64,
            ));
            let t = cols.gps_time[i];
            if t.is_finite() {
                tmin = tmin.min(t);
                tmax = tmax.max(t);
                if t < prev_t {
                    decreasing += 1;
                }
                prev_t = t;
            } else if src.info().gps_time_type.is_some() {
                not_finite += 1;
            }
        }
    }
    let area = cells.len() as f64 * DENSITY_CELL_M * DENSITY_CELL_M;
    Ok(ScanStats {
        points_read: n,
        bounds: (!bounds.is_empty()).then_some(bounds),
        time_range: (tmin <= tmax).then_some([tmin, tmax]),
        time_not_finite: not_finite,
        time_decreasing_steps: decreasing,
        occupied_area_m2: area,
        cell_m: DENSITY_CELL_M,
        density_per_m2: if area > 0.0 { n as f64 / area } else { 0.0 },
    })
}

/// Everything `info` says about one cloud.
#[derive(Debug, Clone, Serialize)]
pub struct FileReport {
    /// Header facts.
    pub header: CloudInfo,
    /// Measured facts (absent with `--header-only`).
    pub scan: Option<ScanStats>,
    /// Problems worth a user's attention.
    pub warnings: Vec<String>,
}

/// Inspects one cloud: header, and a pass over its points unless
/// `header_only`.
pub fn inspect_file(path: &Path, header_only: bool) -> Result<FileReport> {
    let mut src = open_cloud(path)?;
    let header = src.info().clone();
    let scan = if header_only {
        None
    } else {
        Some(scan_cloud(src.as_mut())?)
    };
    let mut warnings = Vec::new();
    if let (Some(s), Some(c)) = (&scan, header.point_count) {
        if s.points_read != c {
            warnings.push(format!(
                "header announces {c} points but {} were read",
                s.points_read
            ));
        }
    }
    if let Some(s) = &scan {
        if s.time_not_finite > 0 {
            warnings.push(format!(
                "{} points have a NaN or infinite GPS time",
                s.time_not_finite
            ));
        }
        if s.points_read > 0 && s.time_decreasing_steps * 20 > s.points_read {
            warnings.push(
                "points are not in acquisition (GPS time) order: a tiled or spatially sorted file"
                    .to_string(),
            );
        }
    }
    if header.crs.epsg.is_none()
        && matches!(
            header.format,
            crate::io::CloudFormat::Las | crate::io::CloudFormat::Laz
        )
    {
        warnings
            .push("no EPSG code found in the CRS VLRs: outputs cannot be placed in WGS84".into());
    }
    Ok(FileReport {
        header,
        scan,
        warnings,
    })
}

/// How a trajectory relates to the clouds.
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryReport {
    /// The trajectory file.
    pub path: std::path::PathBuf,
    /// Number of samples.
    pub samples: usize,
    /// Horizontal length of the path, metres.
    pub length_m: f64,
    /// First and last time (absent for a path without time).
    pub time_range: Option<[f64; 2]>,
    /// What the trajectory's times look like.
    pub time_base: Option<TimeBase>,
    /// Time gaps longer than the allowed step: (start, end).
    pub gaps: Vec<[f64; 2]>,
    /// Per cloud: coverage facts.
    pub clouds: Vec<CoverageReport>,
}

/// How a trajectory covers one cloud.
#[derive(Debug, Clone, Serialize)]
pub struct CoverageReport {
    /// The cloud file.
    pub path: std::path::PathBuf,
    /// Seconds of the cloud's time span that the trajectory covers, after any
    /// time-base conversion that could be made.
    pub time_overlap_s: Option<f64>,
    /// Fraction of the cloud's time span covered (0..1).
    pub time_covered_fraction: Option<f64>,
    /// A sentence on the two time bases.
    pub time_base_note: Option<String>,
    /// Shortest plan distance from the path to the cloud's bounds (0 when the
    /// path enters them), metres.
    pub bounds_distance_m: f64,
    /// Plan distance from the path to the farthest corner of the bounds.
    pub farthest_corner_m: f64,
    /// Problems worth a user's attention.
    pub warnings: Vec<String>,
}

/// Distance beyond which a cloud and its trajectory are taken to be in
/// different CRSs (no MLS scanner sees this far).
const FAR_APART_M: f64 = 1_000.0;

fn plan_bounds(r: &FileReport) -> Option<Bounds3> {
    r.scan.as_ref().and_then(|s| s.bounds).or(r.header.bounds)
}

fn time_range(r: &FileReport) -> Option<[f64; 2]> {
    r.scan.as_ref().and_then(|s| s.time_range)
}

/// Compares a trajectory with inspected clouds.
pub fn check_trajectory(traj: &Trajectory, clouds: &[FileReport]) -> TrajectoryReport {
    let xy: Vec<[f64; 2]> = traj.points.iter().map(|p| [p.x, p.y]).collect();
    let traj_range = traj
        .time_range()
        .filter(|_| traj.has_time)
        .map(|(a, b)| [a, b]);
    let traj_base = traj_range.map(|[a, b]| timebase::classify(a, b));
    let mut out = Vec::new();
    for c in clouds {
        let mut warnings = Vec::new();
        let (mut dmin, mut dfar) = (f64::NAN, f64::NAN);
        if let Some(b) = plan_bounds(c) {
            dmin = distance_path_to_rect(&xy, &b);
            dfar = farthest_corner(&xy, &b);
            if dmin > FAR_APART_M {
                warnings.push(format!(
                    "the cloud lies {dmin:.0} m from the trajectory: are they in the same CRS?"
                ));
            }
        }
        let mut overlap = None;
        let mut frac = None;
        let mut note = None;
        if let (Some(tr), Some(cr)) = (traj_range, time_range(c)) {
            let cloud_base = c.header.gps_time_type;
            let m = timebase::reconcile(cloud_base, cr, tr);
            note = Some(m.note.clone());
            let [a, b] = m.trajectory_range;
            let ov = (cr[1].min(b) - cr[0].max(a)).max(0.0);
            overlap = Some(ov);
            let span = cr[1] - cr[0];
            let f = if span > 0.0 {
                ov / span
            } else if cr[0] >= a && cr[0] <= b {
                1.0
            } else {
                0.0
            };
            frac = Some(f);
            if f < 0.999 {
                warnings.push(format!(
                    "the trajectory covers only {:.1} % of the cloud's time span",
                    100.0 * f
                ));
            }
        } else if traj.has_time && c.header.gps_time_type.is_none() {
            note = Some(
                "the cloud carries no GPS time: stretches will be cut by position only".into(),
            );
        }
        out.push(CoverageReport {
            path: c.header.path.clone(),
            time_overlap_s: overlap,
            time_covered_fraction: frac,
            time_base_note: note,
            bounds_distance_m: dmin,
            farthest_corner_m: dfar,
            warnings,
        });
    }
    TrajectoryReport {
        path: traj.path.clone(),
        samples: traj.points.len(),
        length_m: traj.length_m(),
        time_range: traj_range,
        time_base: traj_base,
        gaps: traj.gaps.iter().map(|g| [g.start, g.end]).collect(),
        clouds: out,
    }
}

fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a[0] + t * dx, a[1] + t * dy);
    ((p[0] - qx).powi(2) + (p[1] - qy).powi(2)).sqrt()
}

/// Plan distance from a point to a polyline.
pub fn distance_to_path(path: &[[f64; 2]], p: [f64; 2]) -> f64 {
    match path.len() {
        0 => f64::INFINITY,
        1 => point_segment_distance(p, path[0], path[0]),
        _ => path
            .windows(2)
            .map(|w| point_segment_distance(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

fn distance_path_to_rect(path: &[[f64; 2]], b: &Bounds3) -> f64 {
    // Sampled at the trajectory's own vertices plus segment midpoints, which
    // at MLS sampling rates (centimetres apart) is far finer than needed.
    let rect = |p: [f64; 2]| {
        let dx = (b.min[0] - p[0]).max(0.0).max(p[0] - b.max[0]);
        let dy = (b.min[1] - p[1]).max(0.0).max(p[1] - b.max[1]);
        (dx * dx + dy * dy).sqrt()
    };
    let mut d = path.iter().map(|p| rect(*p)).fold(f64::INFINITY, f64::min);
    for w in path.windows(2) {
        d = d.min(rect([(w[0][0] + w[1][0]) / 2.0, (w[0][1] + w[1][1]) / 2.0]));
    }
    d
}

fn farthest_corner(path: &[[f64; 2]], b: &Bounds3) -> f64 {
    [
        [b.min[0], b.min[1]],
        [b.min[0], b.max[1]],
        [b.max[0], b.min[1]],
        [b.max[0], b.max[1]],
    ]
    .iter()
    .map(|c| distance_to_path(path, *c))
    .fold(0.0, f64::max)
}

/// The whole `umbral info` command.
pub fn run_info(args: &InfoArgs) -> Result<()> {
    let mut reports = Vec::new();
    for f in &args.files {
        reports.push(inspect_file(f, args.header_only)?);
    }
    let traj = match &args.trajectory {
        Some(t) => {
            let opts = TrajectoryOptions {
                columns: args
                    .traj_columns
                    .as_deref()
                    .map(|s| {
                        ColumnMap::parse(s)
                            .map_err(|e| crate::Error::Usage(format!("--traj-columns: {e}")))
                    })
                    .transpose()?,
                allow_no_time: args.traj_no_time,
                ..TrajectoryOptions::default()
            };
            let tr = read_trajectory(t, &opts)?;
            Some(check_trajectory(&tr, &reports))
        }
        None => None,
    };
    if args.json {
        let v = serde_json::json!({ "clouds": reports, "trajectory": traj });
        let s = serde_json::to_string_pretty(&v)
            .map_err(|e| crate::Error::Internal(format!("cannot write JSON: {e}")))?;
        println!("{s}");
    } else {
        for r in &reports {
            print!("{}", crate::inspect_text::file_text(r));
        }
        if let Some(t) = &traj {
            print!("{}", crate::inspect_text::trajectory_text(t));
        }
    }
    Ok(())
}

/// Describes a GPS time base in words.
pub fn describe_time_type(t: Option<GpsTimeType>) -> &'static str {
    match t {
        Some(GpsTimeType::WeekSeconds) => "GPS week seconds",
        Some(GpsTimeType::AdjustedStandard) => "adjusted standard GPS time (GPS seconds - 1e9)",
        None => "no GPS time",
    }
}
