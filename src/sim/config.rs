//! Scene and scanner parameters of the simulator (`config/simulate.toml`).
//!
//! Every number that shapes the synthetic street lives here, so a run is
//! fully described by its TOML (which `truth.json` repeats).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The embedded default configuration.
pub const DEFAULT_TOML: &str = include_str!("../../config/simulate.toml");

/// Street layout kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StreetKind {
    /// A straight, level street.
    Straight,
    /// A circular arc turning left with radius `street.radius`.
    Curved,
    /// A straight street climbing at `street.grade_percent`.
    Sloped,
    /// A pedestrian street: no road, no curb, `street.narrow_width` wall to
    /// wall, the scanner in the middle.
    Narrow,
    /// A short straight test street with one plain façade on the scanner's
    /// side and a row of single steps in front of it (`[step_scene]`), for
    /// density sweeps (paper Fig. 10).
    Step,
}

impl std::str::FromStr for StreetKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "straight" => Ok(StreetKind::Straight),
            "curved" => Ok(StreetKind::Curved),
            "sloped" => Ok(StreetKind::Sloped),
            "narrow" => Ok(StreetKind::Narrow),
            "step" => Ok(StreetKind::Step),
            _ => Err(format!(
                "unknown street kind {s:?}: expected straight, curved, sloped, narrow or step"
            )),
        }
    }
}

/// Scanner head arrangements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Heads {
    /// One head whose profile plane is turned by `head_tilt_deg` about the
    /// vertical from the perpendicular to the travel direction.
    One,
    /// Two heads turned by ±`head_tilt_deg` (an X pattern).
    Two,
}

/// The whole simulator configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Seed of every random choice (scene and noise).
    pub seed: u64,
    /// Street geometry.
    pub street: StreetConfig,
    /// Buildings along the street.
    pub buildings: BuildingConfig,
    /// Georeferencing.
    pub crs: CrsConfig,
    /// The moving scanner.
    pub scanner: ScannerConfig,
    /// Entrance mix.
    pub entrances: EntranceConfig,
    /// Distractor switches and spacing.
    pub distractors: DistractorConfig,
    /// The test-step scene of `street.kind = "step"` (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_scene: Option<StepSceneConfig>,
}

/// `[step_scene]`: the controlled scene of `street.kind = "step"`. One
/// plain façade on the right (scanner) side, the given steps in a row in
/// front of it, nothing on the left, no distractors; the heads fire only
/// towards the façade side within `sector_deg` of elevation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepSceneConfig {
    /// Riser heights, one single step each, in the direction of travel, m.
    pub heights: Vec<f64>,
    /// How far each step's tread reaches in front of the façade, m.
    pub depth: f64,
    /// Width of each step along the façade, m.
    pub width: f64,
    /// Plain façade between two steps, m.
    pub gap: f64,
    /// Elevation window of the fired pulses (degrees from the horizontal,
    /// negative down), on the façade side only.
    pub sector_deg: [f64; 2],
    /// Foot density: ground points at most this far in front of the
    /// façade, m (the ROI's ground band).
    pub foot_band_m: f64,
}

impl StepSceneConfig {
    /// Façade length taken by the steps and the gaps between them, m.
    pub fn row_length(&self) -> f64 {
        let n = self.heights.len() as f64;
        n * self.width + (n - 1.0).max(0.0) * self.gap
    }

    /// Station range of step `k` on a street of `length` (the row is
    /// centred on the street).
    pub fn step_range(&self, k: usize, length: f64) -> (f64, f64) {
        let a = 0.5 * (length - self.row_length()) + k as f64 * (self.width + self.gap);
        (a, a + self.width)
    }
}

/// `[street]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreetConfig {
    /// `straight`, `curved`, `sloped` or `narrow`.
    pub kind: StreetKind,
    /// Length along the centre line, metres.
    pub length: f64,
    /// Arc radius of a `curved` street, metres (turns left).
    pub radius: f64,
    /// Grade of a `sloped` street, percent (positive climbs).
    pub grade_percent: f64,
    /// Road width kerb to kerb, metres.
    pub road_width: f64,
    /// Wall-to-wall width of a `narrow` street, metres.
    pub narrow_width: f64,
    /// Kerb height range, metres (one value per side).
    pub curb_height: [f64; 2],
    /// Sidewalk width range, metres (one value per side).
    pub sidewalk_width: [f64; 2],
    /// Sidewalk cross-slope range, percent (rising towards the façade).
    pub cross_slope_percent: [f64; 2],
    /// Scene block length, metres: the scene is generated and kept in
    /// blocks of this length.
    pub block_length: f64,
}

/// `[buildings]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildingConfig {
    /// Frontage width range, metres.
    pub width: [f64; 2],
    /// Height range, metres.
    pub height: [f64; 2],
    /// Set-back range of a building behind the building line, metres.
    pub setback: [f64; 2],
}

/// `[crs]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrsConfig {
    /// World position (EPSG:25829 easting, northing, height) of the street
    /// centre line at station 0, road surface.
    pub origin: [f64; 3],
    /// Direction of travel at station 0, degrees clockwise from grid north.
    pub bearing_deg: f64,
}

/// `[scanner]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScannerConfig {
    /// Vehicle speed, km/h.
    pub speed_kmh: f64,
    /// Scanner height above the road, metres.
    pub height: f64,
    /// Lateral position of the scanner right of the centre line, metres
    /// (ignored on `narrow` streets, where it runs in the middle).
    pub lane_offset: f64,
    /// Profiles (rotations) per second of each head.
    pub profile_rate: f64,
    /// Pulse repetition rate of all heads together, pulses per second.
    pub pulse_rate: f64,
    /// Multiplies the pulse rate (density sweeps).
    pub density_scale: f64,
    /// `one` or `two` heads.
    pub heads: Heads,
    /// Angle of the profile planes about the vertical from the
    /// perpendicular to the travel direction, degrees.
    pub head_tilt_deg: f64,
    /// Gaussian range noise, 1σ, metres.
    pub range_noise: f64,
    /// Maximum range, metres (no return beyond).
    pub max_range: f64,
    /// GPS time of the first pulse, adjusted standard GPS time (s − 1e9).
    pub start_gps_time: f64,
    /// Trajectory sampling rate, Hz.
    pub trajectory_rate: f64,
    /// Seconds of scanning generated and written per chunk.
    pub chunk_seconds: f64,
}

/// `[entrances]`: relative weights of the entrance kinds and their sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntranceConfig {
    /// Gap between entrances along a façade, metres.
    pub gap: [f64; 2],
    /// Weight of level entrances.
    pub level: f64,
    /// Weight of single steps.
    pub step: f64,
    /// Weight of variable-height steps.
    pub variable_step: f64,
    /// Weight of stairs.
    pub stairs: f64,
    /// Weight of ramps.
    pub ramp: f64,
    /// Weight of a step plus a ramp.
    pub step_ramp: f64,
    /// Weight of recessed doors.
    pub recessed: f64,
    /// Weight of closed doors / shutters.
    pub closed: f64,
    /// Weight of garage entrances.
    pub garage: f64,
    /// Single-step riser heights to draw from, metres.
    pub step_heights: Vec<f64>,
    /// Entrance width range, metres.
    pub width: [f64; 2],
    /// Share of single steps that are narrow (0.6 m) service doors.
    pub narrow_share: f64,
    /// Stair riser range, metres.
    pub stair_riser: [f64; 2],
    /// Stair tread range, metres.
    pub stair_tread: [f64; 2],
    /// Ramp slope range, percent.
    pub ramp_slope_percent: [f64; 2],
    /// Door recess range of recessed doors, metres.
    pub recess_depth: [f64; 2],
}

/// `[distractors]`: switches and spacings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistractorConfig {
    /// Share of buildings with a plinth / baseboard.
    pub plinth_share: f64,
    /// Share of the buildings without a plinth that get a baseboard: a low
    /// thin board (`baseboard_height`, `baseboard_proud`) along the wall
    /// foot between the openings. 0, the default, draws nothing, so every
    /// scene made without this key is unchanged (and it is left out of the
    /// config echoed in `truth.json`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub baseboard_share: f64,
    /// Baseboard height range above the sidewalk, metres.
    #[serde(
        default = "baseboard_height",
        skip_serializing_if = "is_baseboard_height"
    )]
    pub baseboard_height: [f64; 2],
    /// How far a baseboard stands proud of the wall, metres.
    #[serde(
        default = "baseboard_proud",
        skip_serializing_if = "is_baseboard_proud"
    )]
    pub baseboard_proud: [f64; 2],
    /// Shop windows with a base wall.
    pub shop_windows: bool,
    /// Parked cars (not on narrow streets).
    pub cars: bool,
    /// Share of the kerb length taken by parked cars.
    pub car_share: f64,
    /// Street trees.
    pub trees: bool,
    /// Tree spacing range, metres.
    pub tree_spacing: [f64; 2],
    /// Pedestrians (in front of façades and on steps).
    pub pedestrians: bool,
    /// Pedestrians per 100 m per side.
    pub pedestrians_per_100m: f64,
    /// Bollards.
    pub bollards: bool,
    /// A-board signs.
    pub a_boards: bool,
    /// Benches.
    pub benches: bool,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn baseboard_height() -> [f64; 2] {
    [0.06, 0.15]
}

fn is_baseboard_height(v: &[f64; 2]) -> bool {
    *v == baseboard_height()
}

fn baseboard_proud() -> [f64; 2] {
    [0.008, 0.02]
}

fn is_baseboard_proud(v: &[f64; 2]) -> bool {
    *v == baseboard_proud()
}

impl Default for SimConfig {
    fn default() -> Self {
        toml::from_str(DEFAULT_TOML).expect("embedded config/simulate.toml parses")
    }
}

impl SimConfig {
    /// Reads and validates a TOML file; unknown keys are refused.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates TOML text; `path` names it in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let cfg: SimConfig = toml::from_str(text)
            .map_err(|e| Error::bad_input(path, crate::config::toml_problem(&e, text)))?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// Checks every value; errors name `path` and the key.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |key: &str, what: String| Err(Error::bad_input(path, format!("{key}: {what}")));
        let pos = |key: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(key, format!("must be a positive number, got {v}"))
            }
        };
        let range = |key: &str, r: [f64; 2], lo: f64, hi: f64| -> Result<()> {
            if r.iter().all(|v| v.is_finite()) && r[0] <= r[1] && r[0] >= lo && r[1] <= hi {
                Ok(())
            } else {
                bad(
                    key,
                    format!("must be [min, max] with {lo} <= min <= max <= {hi}, got {r:?}"),
                )
            }
        };
        let s = &self.street;
        pos("street.length", s.length)?;
        if s.length > 100_000.0 {
            return bad("street.length", "at most 100 km".into());
        }
        if s.radius.is_nan() || s.radius < 20.0 {
            return bad(
                "street.radius",
                format!("must be at least 20 m, got {}", s.radius),
            );
        }
        if s.grade_percent.is_nan() || s.grade_percent.abs() > 20.0 {
            return bad("street.grade_percent", "must be within ±20 %".into());
        }
        range("street.road_width", [s.road_width, s.road_width], 3.0, 30.0)?;
        range(
            "street.narrow_width",
            [s.narrow_width, s.narrow_width],
            3.0,
            20.0,
        )?;
        range("street.curb_height", s.curb_height, 0.0, 0.3)?;
        range("street.sidewalk_width", s.sidewalk_width, 1.5, 10.0)?;
        range(
            "street.cross_slope_percent",
            s.cross_slope_percent,
            0.0,
            5.0,
        )?;
        range(
            "street.block_length",
            [s.block_length, s.block_length],
            10.0,
            200.0,
        )?;
        let b = &self.buildings;
        range("buildings.width", b.width, 4.0, 100.0)?;
        range("buildings.height", b.height, 3.0, 200.0)?;
        range("buildings.setback", b.setback, 0.0, 2.0)?;
        let c = &self.crs;
        if !c.origin.iter().all(|v| v.is_finite()) || !c.bearing_deg.is_finite() {
            return bad("crs.origin", "must be finite".into());
        }
        let sc = &self.scanner;
        pos("scanner.speed_kmh", sc.speed_kmh)?;
        range("scanner.height", [sc.height, sc.height], 0.5, 5.0)?;
        range(
            "scanner.lane_offset",
            [sc.lane_offset, sc.lane_offset],
            -s.road_width / 2.0 + 0.5,
            s.road_width / 2.0 - 0.5,
        )?;
        range(
            "scanner.profile_rate",
            [sc.profile_rate, sc.profile_rate],
            1.0,
            1000.0,
        )?;
        pos("scanner.pulse_rate", sc.pulse_rate)?;
        pos("scanner.density_scale", sc.density_scale)?;
        let pulses = sc.pulse_rate * sc.density_scale / sc.profile_rate;
        if !(8.0..=2_000_000.0).contains(&pulses) {
            return bad(
                "scanner.pulse_rate",
                format!("gives {pulses:.0} pulses per profile (pulse_rate × density_scale / profile_rate); must be 8 to 2,000,000"),
            );
        }
        range(
            "scanner.head_tilt_deg",
            [sc.head_tilt_deg, sc.head_tilt_deg],
            -60.0,
            60.0,
        )?;
        range(
            "scanner.range_noise",
            [sc.range_noise, sc.range_noise],
            0.0,
            0.5,
        )?;
        range(
            "scanner.max_range",
            [sc.max_range, sc.max_range],
            5.0,
            500.0,
        )?;
        if !sc.start_gps_time.is_finite() {
            return bad("scanner.start_gps_time", "must be finite".into());
        }
        range(
            "scanner.trajectory_rate",
            [sc.trajectory_rate, sc.trajectory_rate],
            1.0,
            1000.0,
        )?;
        range(
            "scanner.chunk_seconds",
            [sc.chunk_seconds, sc.chunk_seconds],
            0.05,
            10.0,
        )?;
        let e = &self.entrances;
        range("entrances.gap", e.gap, 0.5, 100.0)?;
        let w = [
            e.level,
            e.step,
            e.variable_step,
            e.stairs,
            e.ramp,
            e.step_ramp,
            e.recessed,
            e.closed,
            e.garage,
        ];
        if w.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad("entrances", "kind weights must be >= 0".into());
        }
        if w.iter().sum::<f64>() <= 0.0 {
            return bad(
                "entrances",
                "at least one kind weight must be positive".into(),
            );
        }
        if e.step_heights.is_empty() || e.step_heights.iter().any(|h| !(*h > 0.0 && *h <= 0.4)) {
            return bad(
                "entrances.step_heights",
                "must be a non-empty list of heights in (0, 0.4] m".into(),
            );
        }
        range("entrances.width", e.width, 0.5, 3.0)?;
        range(
            "entrances.narrow_share",
            [e.narrow_share, e.narrow_share],
            0.0,
            1.0,
        )?;
        range("entrances.stair_riser", e.stair_riser, 0.05, 0.25)?;
        range("entrances.stair_tread", e.stair_tread, 0.2, 0.5)?;
        range(
            "entrances.ramp_slope_percent",
            e.ramp_slope_percent,
            1.0,
            25.0,
        )?;
        range("entrances.recess_depth", e.recess_depth, 0.05, 1.0)?;
        if s.kind == StreetKind::Step {
            self.validate_step_scene(path)?;
        }
        let d = &self.distractors;
        range(
            "distractors.plinth_share",
            [d.plinth_share, d.plinth_share],
            0.0,
            1.0,
        )?;
        range(
            "distractors.baseboard_share",
            [d.baseboard_share, d.baseboard_share],
            0.0,
            1.0,
        )?;
        range(
            "distractors.baseboard_height",
            d.baseboard_height,
            0.02,
            0.3,
        )?;
        range(
            "distractors.baseboard_proud",
            d.baseboard_proud,
            0.002,
            0.05,
        )?;
        range(
            "distractors.car_share",
            [d.car_share, d.car_share],
            0.0,
            1.0,
        )?;
        range("distractors.tree_spacing", d.tree_spacing, 3.0, 1000.0)?;
        range(
            "distractors.pedestrians_per_100m",
            [d.pedestrians_per_100m, d.pedestrians_per_100m],
            0.0,
            100.0,
        )?;
        Ok(())
    }

    fn validate_step_scene(&self, path: &Path) -> Result<()> {
        let bad = |key: &str, what: String| Err(Error::bad_input(path, format!("{key}: {what}")));
        let Some(t) = &self.step_scene else {
            return bad(
                "step_scene",
                "street.kind = \"step\" needs a [step_scene] section (see config/simulate-step.toml)"
                    .into(),
            );
        };
        if t.heights.is_empty() || t.heights.iter().any(|h| !(*h > 0.0 && *h <= 0.4)) {
            return bad(
                "step_scene.heights",
                "must be a non-empty list of heights in (0, 0.4] m".into(),
            );
        }
        let within = |key: &str, v: f64, lo: f64, hi: f64| -> Result<()> {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                bad(key, format!("must be within [{lo}, {hi}], got {v}"))
            }
        };
        within("step_scene.depth", t.depth, 0.05, 1.0)?;
        within("step_scene.width", t.width, 0.3, 5.0)?;
        within("step_scene.gap", t.gap, 0.0, 20.0)?;
        within("step_scene.foot_band_m", t.foot_band_m, 0.1, 5.0)?;
        let [lo, hi] = t.sector_deg;
        if !(lo.is_finite() && hi.is_finite() && -90.0 <= lo && lo < hi && hi <= 90.0) {
            return bad(
                "step_scene.sector_deg",
                format!(
                    "must be [low, high] with -90 <= low < high <= 90, got {:?}",
                    t.sector_deg
                ),
            );
        }
        let room = self.street.length - t.row_length();
        if room < 2.0 {
            return bad(
                "street.length",
                format!(
                    "{} m leaves {room:.2} m beside the row of steps ({:.2} m); needs at least 2 m",
                    self.street.length,
                    t.row_length()
                ),
            );
        }
        if self.street.length > self.street.block_length {
            return bad(
                "street.length",
                format!(
                    "a step scene is one block: at most street.block_length ({} m)",
                    self.street.block_length
                ),
            );
        }
        if self.street.sidewalk_width[0] < t.foot_band_m.max(t.depth + 0.5) {
            return bad(
                "street.sidewalk_width",
                format!(
                    "must hold the foot band and the steps: at least {:.2} m",
                    t.foot_band_m.max(t.depth + 0.5)
                ),
            );
        }
        Ok(())
    }

    /// Vehicle speed in m/s.
    pub fn speed(&self) -> f64 {
        self.scanner.speed_kmh / 3.6
    }

    /// The effective pulse rate of all heads (pulse rate × density scale).
    pub fn effective_pulse_rate(&self) -> f64 {
        self.scanner.pulse_rate * self.scanner.density_scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_parses_and_validates() {
        let c = SimConfig::default();
        c.validate(Path::new("default")).unwrap();
        assert_eq!(c.scanner.speed_kmh, 20.0);
    }

    #[test]
    fn unknown_key_and_bad_value_refused() {
        let mut t = DEFAULT_TOML.replace("[street]", "[street]\ncolour = 3");
        let e = SimConfig::from_toml_str(&t, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("colour"), "{e}");
        t = DEFAULT_TOML.replace("speed_kmh = 20.0", "speed_kmh = -1.0");
        let e = SimConfig::from_toml_str(&t, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("scanner.speed_kmh"), "{e}");
    }
}
