//! `umbral axis`: a street axis derived from a point cloud alone, for scans
//! that ship without their trajectory (Paris-Lille-3D crops, Oakland 3-D).
//!
//! The axis is a path without time: `x y z` samples every `step_m` along
//! the street, at the ground height plus a nominal scanner height, which
//! `umbral diagnose --trajectory AXIS --traj-no-time` segments like a
//! trajectory. Method (every number from `config/axis.toml`):
//!
//! 1. **Direction.** Plan cells of `direction_cell_m`; the "tall" cells
//!    (height extent ≥ `tall_extent_m`: façades, which run along the street)
//!    each get a local direction from their tall neighbours, and the
//!    weighted mean of those (as doubled angles, so opposite senses agree)
//!    is the street direction when they agree (coherence ≥
//!    `min_coherence`); otherwise the principal axis of every occupied cell
//!    is (the shape of the scanned strip).
//! 2. **Bins.** The cloud is cut into bins of `bin_m` along that direction;
//!    in each bin, a cross-section of cells of `cell_m` across it.
//! 3. **Ground strip.** A cell is ground when most of its points lie in a
//!    thin band above its low height (road, curb, sidewalk — not a façade,
//!    a car or a tree). Neighbouring ground cells form a strip while their
//!    heights differ by at most `max_rise_m` (a curb passes, a wall does
//!    not) and gaps stay under `max_gap_m`. The widest strip of the bin is
//!    the street; the axis goes through its middle, at its median height.
//! 4. **Smoothing and output.** Strips narrower than `min_width_share` of
//!    the median one (partial cross-sections at the scan's ends) are
//!    dropped; per-bin positions and heights are median-filtered, then a
//!    local linear fit (`fit_half_window_m`) smooths them, bridges bins
//!    without a strip and carries the trend to the ends; the polyline is
//!    extended `end_margin_m` beyond both ends of the cloud (so the end
//!    cutting planes of `diagnose` drop no corner of it) and resampled every
//!    `step_m`.
//!
//! Limits: bins follow one straight principal direction, so a street that
//! turns by more than ~45° over the cloud, a crossing or a square gives a
//! poor axis; the axis lies in the middle of the ground strip between the
//! façades (or between a façade and the end of the scan), not in the lane
//! the vehicle drove in.

mod derive;

pub use derive::derive_from_points;

use crate::cli::AxisArgs;
use crate::error::{Error, Result};
use crate::io::open_cloud;
use crate::model::PointColumns;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The axis configuration shipped with umbral.
pub const DEFAULT_TOML: &str = include_str!("../../config/axis.toml");

/// Parameters of the axis derivation (`config/axis.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    /// Points kept in memory at most (thinned in file order beyond).
    pub max_points: usize,
    /// Plan cell of the direction estimate, m.
    pub direction_cell_m: f64,
    /// Height extent of a "tall" (façade) cell, m.
    pub tall_extent_m: f64,
    /// Radius of a tall cell's neighbourhood for its local direction, m.
    pub direction_radius_m: f64,
    /// Coherence (0-1) of the local façade directions needed to use them.
    pub min_coherence: f64,
    /// Tall cells needed for them to give the direction.
    pub min_tall_cells: usize,
    /// Along-axis bin, m.
    pub bin_m: f64,
    /// Cross-section cell, m.
    pub cell_m: f64,
    /// Points a cell needs to be judged.
    pub min_cell_points: usize,
    /// Band above a cell's low height that holds its ground points, m.
    pub flat_band_m: f64,
    /// Share of a cell's points in that band for it to be ground.
    pub min_flat_share: f64,
    /// Largest height change between neighbouring cells of one strip, m.
    pub max_rise_m: f64,
    /// Largest non-ground gap inside one strip, m.
    pub max_gap_m: f64,
    /// Narrowest strip the axis is placed in, m.
    pub min_strip_m: f64,
    /// Half-window of the median filter, bins.
    pub smooth_bins: usize,
    /// Half-window of the local linear fit after it, m.
    pub fit_half_window_m: f64,
    /// Strips narrower than this share of the median strip are dropped.
    pub min_width_share: f64,
    /// Half-window of the reference line the strips are chosen by, bins.
    pub reference_bins: usize,
    /// The axis runs this far beyond both ends of the cloud, m.
    pub end_margin_m: f64,
    /// Spacing of the output samples, m.
    pub step_m: f64,
    /// Height of the output samples above the ground, m.
    pub scanner_height_m: f64,
}

impl AxisConfig {
    /// The shipped configuration.
    pub fn load_default() -> Result<Self> {
        Self::from_toml(DEFAULT_TOML, Path::new("config/axis.toml"))
    }

    /// The configuration in `path`, or the shipped one.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        match path {
            None => Self::load_default(),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                Self::from_toml(&text, p)
            }
        }
    }

    /// Parses and validates a configuration; errors name `origin`.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self> {
        let c: AxisConfig = toml::from_str(text).map_err(|e| {
            Error::bad_input(
                origin,
                format!(
                    "invalid axis configuration: {}",
                    crate::config::toml_problem(&e, text)
                ),
            )
        })?;
        let positive = [
            ("direction_cell_m", c.direction_cell_m),
            ("tall_extent_m", c.tall_extent_m),
            ("direction_radius_m", c.direction_radius_m),
            ("min_coherence", c.min_coherence),
            ("bin_m", c.bin_m),
            ("cell_m", c.cell_m),
            ("flat_band_m", c.flat_band_m),
            ("min_flat_share", c.min_flat_share),
            ("max_rise_m", c.max_rise_m),
            ("min_strip_m", c.min_strip_m),
            ("step_m", c.step_m),
            ("fit_half_window_m", c.fit_half_window_m),
            ("min_width_share", c.min_width_share),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::bad_input(
                    origin,
                    format!("{name} must be a positive number, not {v}"),
                ));
            }
        }
        let non_negative = c.max_gap_m >= 0.0 && c.end_margin_m >= 0.0;
        if !(non_negative
            && c.max_gap_m.is_finite()
            && c.end_margin_m.is_finite()
            && c.scanner_height_m.is_finite())
        {
            return Err(Error::bad_input(
                origin,
                "max_gap_m and end_margin_m must be 0 or more and scanner_height_m finite",
            ));
        }
        if c.min_flat_share > 1.0 || c.max_points < 1000 || c.min_cell_points == 0 {
            return Err(Error::bad_input(
                origin,
                "min_flat_share must be at most 1, max_points at least 1000 and \
                 min_cell_points at least 1",
            ));
        }
        Ok(c)
    }
}

/// A derived street axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// The samples (x, y, z), `step_m` apart along the axis.
    pub samples: Vec<[f64; 3]>,
    /// Unit plan direction of the bins (the street's principal direction).
    pub direction: [f64; 2],
    /// What gave the direction: `"facades"` or `"occupied cells"`.
    pub direction_from: &'static str,
    /// Along-axis bins.
    pub bins: usize,
    /// Bins in which a ground strip was found.
    pub bins_with_strip: usize,
    /// Median width of the ground strips, m.
    pub strip_width_median_m: f64,
    /// Points used (after thinning).
    pub points_used: usize,
}

impl Axis {
    /// Horizontal length of the axis, m.
    pub fn length_m(&self) -> f64 {
        self.samples
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }
}

/// Reads the clouds (thinned to `max_points`) as x, y, z.
pub fn read_points(clouds: &[PathBuf], cfg: &AxisConfig) -> Result<Vec<[f64; 3]>> {
    let mut pts: Vec<[f64; 3]> = Vec::new();
    let mut stride = 1u64;
    let mut seen = 0u64;
    let mut cols = PointColumns::default();
    for c in clouds {
        let mut src = open_cloud(c)?;
        while src.read_chunk(65_536, &mut cols)? > 0 {
            for i in 0..cols.len() {
                if seen.is_multiple_of(stride) {
                    let p = [cols.x[i], cols.y[i], cols.z[i]];
                    if p.iter().all(|v| v.is_finite()) {
                        pts.push(p);
                    }
                }
                seen += 1;
                if pts.len() >= cfg.max_points {
                    // Keep every 2nd of those kept: the stride doubles.
                    pts = pts.into_iter().step_by(2).collect();
                    stride *= 2;
                }
            }
        }
    }
    Ok(pts)
}

/// Writes the axis as a path without time: comment lines, an `x,y,z`
/// header, one sample per line (millimetres).
pub fn write_axis(path: &Path, axis: &Axis, clouds: &[PathBuf]) -> Result<()> {
    let mut text = String::new();
    text.push_str("# umbral axis: street axis derived from the cloud alone (no time)\n");
    for c in clouds {
        text.push_str(&format!("# cloud: {}\n", c.display()));
    }
    text.push_str(&format!(
        "# direction ({:.6}, {:.6}) from {}; ground strip in {} of {} bins\n",
        axis.direction[0], axis.direction[1], axis.direction_from, axis.bins_with_strip, axis.bins
    ));
    text.push_str("# use: umbral diagnose CLOUD --trajectory THIS --traj-no-time ...\n");
    text.push_str("x,y,z\n");
    for p in &axis.samples {
        text.push_str(&format!("{:.3},{:.3},{:.3}\n", p[0], p[1], p[2]));
    }
    crate::io::atomic::write_atomic(path, text.as_bytes())
}

/// The whole `umbral axis` command.
pub fn run(a: &AxisArgs) -> Result<()> {
    let cfg = AxisConfig::load(a.config.as_deref())?;
    let started = std::time::Instant::now();
    let points = read_points(&a.clouds, &cfg)?;
    let axis = derive_from_points(&points, &cfg).map_err(|e| Error::bad_input(&a.clouds[0], e))?;
    write_axis(&a.out, &axis, &a.clouds)?;
    let bearing = axis.direction[0].atan2(axis.direction[1]).to_degrees();
    println!(
        "derived a {:.1} m street axis ({} samples) from {} points in {:.1} s",
        axis.length_m(),
        axis.samples.len(),
        axis.points_used,
        started.elapsed().as_secs_f64()
    );
    println!(
        "  direction: bearing {:.1}° (from {}); ground strip in {} of {} bins, median width {:.1} m",
        bearing.rem_euclid(180.0),
        axis.direction_from,
        axis.bins_with_strip,
        axis.bins,
        axis.strip_width_median_m
    );
    println!("  wrote {}", a.out.display());
    println!(
        "  next: umbral diagnose {} --trajectory {} --traj-no-time --out DIR",
        a.clouds
            .iter()
            .map(|c| c.display().to_string())
            .collect::<Vec<_>>()
            .join(" "),
        a.out.display()
    );
    Ok(())
}
