//! The run's configuration: pipeline parameters (`config/default.toml`) and
//! the regulation profile (`config/profiles/*.toml`).
//!
//! Every threshold lives in those TOML files, compiled in as defaults; a user
//! file given with `--config` may set any subset of keys (the rest keep the
//! defaults) and unknown keys are refused. A run writes its effective
//! configuration next to its results, so it can be repeated exactly.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A TOML error as one line (error messages are one line, README
/// "Errors"): where, when the parser knows (1-based line and column of
/// `text`, which the error is about), then what, the parser's own lines
/// joined with "; " (its message can span several lines, found by fuzzing).
pub(crate) fn toml_problem(e: &toml::de::Error, text: &str) -> String {
    let what = one_line(e.message());
    let Some(span) = e.span() else {
        return what;
    };
    let bytes = text.as_bytes();
    let at = span.start.min(bytes.len());
    let before = bytes.get(..at).unwrap_or_default();
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    // Characters, not bytes: UTF-8 continuation bytes are not counted.
    let column = before
        .get(line_start..)
        .unwrap_or_default()
        .iter()
        .filter(|&&b| b & 0xC0 != 0x80)
        .count()
        + 1;
    format!("line {line}, column {column}: {what}")
}

/// `text` on one line: its non-empty lines, trimmed, joined with "; ".
pub(crate) fn one_line(text: &str) -> String {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// The compiled-in default configuration.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

/// Regulation profiles shipped with umbral: (name, TOML text).
pub const PROFILES: &[(&str, &str)] = &[
    ("paper", include_str!("../config/profiles/paper.toml")),
    ("uk", include_str!("../config/profiles/uk.toml")),
    ("eu-20mm", include_str!("../config/profiles/eu-20mm.toml")),
    ("us-ada", include_str!("../config/profiles/us-ada.toml")),
    ("es", include_str!("../config/profiles/es.toml")),
];

/// Step thresholds of a regulation profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRules {
    /// Smallest level change that is a barrier, metres.
    pub min_height_m: f64,
    /// Largest riser still counted as a step (higher is a wall), metres.
    pub max_height_m: f64,
    /// A step's top must be within this of the ground in front, metres.
    pub ground_proximity_m: f64,
    /// Minimum free passage: narrower step groups are dropped, metres.
    pub min_width_m: f64,
}

/// A regulation profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Short name (`paper`, `uk`, ...).
    pub name: String,
    /// One line saying where the numbers come from.
    pub description: String,
    /// Step thresholds.
    pub step: StepRules,
    /// Entrance verdict rules (`[entrance]`); every key has a default, so a
    /// profile with `[step]` only still loads.
    #[serde(default)]
    pub entrance: EntranceRules,
    /// Ramp rules (`[[ramp]]`), steepest first: a ramp is allowed when some
    /// rule admits its slope, length and rise. None: ramps are not judged
    /// (their verdict is undetermined).
    #[serde(default)]
    pub ramp: Vec<RampRule>,
}

/// What an entrance may have and still be accessible under a profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EntranceRules {
    /// Largest level change (vertical threshold) of an accessible entrance,
    /// metres; `None`: `step.min_height_m` (a smaller change is no step).
    pub max_level_m: Option<f64>,
    /// Largest level change allowed when bevelled (e.g. ADA 303.3: 13 mm at
    /// 1:2), metres; `None`: no bevelled allowance. A scan cannot tell a
    /// bevel, so a change between `max_level_m` and this is undetermined.
    pub bevelled_max_m: Option<f64>,
    /// Smallest clear width of an accessible entrance, metres; `None`:
    /// `step.min_width_m`.
    pub min_clear_width_m: Option<f64>,
}

/// One ramp rule: ramps up to `max_slope_pct` are allowed over at most
/// `max_length_m` (horizontal going) and `max_rise_m` (either may be absent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RampRule {
    /// Steepest slope of the rule, percent.
    pub max_slope_pct: f64,
    /// Longest horizontal going at that slope, metres.
    #[serde(default)]
    pub max_length_m: Option<f64>,
    /// Largest rise of one run at that slope, metres.
    #[serde(default)]
    pub max_rise_m: Option<f64>,
}

impl RampRule {
    /// True when a ramp of `slope_pct`, `length_m`, `rise_m` is allowed.
    pub fn admits(&self, slope_pct: f64, length_m: f64, rise_m: f64) -> bool {
        slope_pct <= self.max_slope_pct
            && self.max_length_m.is_none_or(|l| length_m <= l)
            && self.max_rise_m.is_none_or(|r| rise_m <= r)
    }

    /// The rule in words: "8.3 % up to 2.0 m".
    pub fn describe(&self) -> String {
        let mut s = format!("{:.1} %", self.max_slope_pct);
        if let Some(l) = self.max_length_m {
            s.push_str(&format!(" up to {l:.1} m long"));
        }
        if let Some(r) = self.max_rise_m {
            s.push_str(&format!(" up to {:.0} mm rise", r * 1000.0));
        }
        s
    }
}

impl Profile {
    /// Largest level change of an accessible entrance (m).
    pub fn max_level_m(&self) -> f64 {
        self.entrance.max_level_m.unwrap_or(self.step.min_height_m)
    }

    /// Smallest clear width of an accessible entrance (m).
    pub fn min_clear_width_m(&self) -> f64 {
        self.entrance
            .min_clear_width_m
            .unwrap_or(self.step.min_width_m)
    }

    /// Loads a shipped profile by name, or a profile file by path.
    pub fn load(name_or_path: &str) -> Result<Profile> {
        if let Some((_, text)) = PROFILES.iter().find(|(n, _)| *n == name_or_path) {
            return Profile::from_toml(text, Path::new(&format!("profile {name_or_path}")));
        }
        let p = Path::new(name_or_path);
        if !p.exists() {
            let names: Vec<&str> = PROFILES.iter().map(|(n, _)| *n).collect();
            return Err(Error::Usage(format!(
                "unknown profile {name_or_path:?}: not a shipped profile ({}) nor an existing file",
                names.join(", ")
            )));
        }
        let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
        Profile::from_toml(&text, p)
    }

    /// Parses and validates a profile; errors name `origin`.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Profile> {
        let p: Profile = toml::from_str(text).map_err(|e| {
            Error::bad_input(
                origin,
                format!("invalid profile: {}", toml_problem(&e, text)),
            )
        })?;
        p.validate(origin)?;
        Ok(p)
    }

    /// Checks that the numbers make sense.
    pub fn validate(&self, origin: &Path) -> Result<()> {
        let s = &self.step;
        let bad = |what: &str| Err(Error::bad_input(origin, format!("invalid profile: {what}")));
        for (k, v) in [
            ("step.min_height_m", s.min_height_m),
            ("step.max_height_m", s.max_height_m),
            ("step.ground_proximity_m", s.ground_proximity_m),
            ("step.min_width_m", s.min_width_m),
        ] {
            if !v.is_finite() || v < 0.0 {
                return bad(&format!("{k} must be a finite number ≥ 0, got {v}"));
            }
        }
        if s.max_height_m <= s.min_height_m {
            return bad("step.max_height_m must be larger than step.min_height_m");
        }
        if s.max_height_m > 2.0 || s.min_width_m > 10.0 {
            return bad("step thresholds are out of any plausible range (metres expected)");
        }
        let e = &self.entrance;
        for (k, v) in [
            ("entrance.max_level_m", e.max_level_m),
            ("entrance.bevelled_max_m", e.bevelled_max_m),
            ("entrance.min_clear_width_m", e.min_clear_width_m),
        ] {
            if let Some(v) = v {
                if !v.is_finite() || v < 0.0 {
                    return bad(&format!("{k} must be a finite number ≥ 0, got {v}"));
                }
            }
        }
        if self.max_level_m() > s.max_height_m {
            return bad("entrance.max_level_m must not exceed step.max_height_m");
        }
        if e.bevelled_max_m.is_some_and(|b| b < self.max_level_m()) {
            return bad("entrance.bevelled_max_m must be at least entrance.max_level_m");
        }
        if self.min_clear_width_m() > 10.0 {
            return bad(
                "entrance.min_clear_width_m is out of any plausible range (metres expected)",
            );
        }
        for (k, r) in self.ramp.iter().enumerate() {
            let n = k + 1;
            if !(r.max_slope_pct > 0.0 && r.max_slope_pct <= 100.0) {
                return bad(&format!(
                    "ramp rule {n}: max_slope_pct must be in (0, 100], got {}",
                    r.max_slope_pct
                ));
            }
            for (what, v) in [
                ("max_length_m", r.max_length_m),
                ("max_rise_m", r.max_rise_m),
            ] {
                if v.is_some_and(|v| !(v > 0.0 && v.is_finite())) {
                    return bad(&format!("ramp rule {n}: {what} must be positive"));
                }
            }
            if let Some(prev) = k.checked_sub(1).and_then(|j| self.ramp.get(j)) {
                if r.max_slope_pct >= prev.max_slope_pct {
                    return bad(&format!(
                        "ramp rules must be sorted steepest first: rule {n} ({} %) is not less steep than rule {k} ({} %)",
                        r.max_slope_pct, prev.max_slope_pct
                    ));
                }
                let shorter = |a: Option<f64>, b: Option<f64>| match (a, b) {
                    (Some(a), Some(b)) => a < b,
                    (Some(_), None) => true,
                    _ => false,
                };
                if shorter(r.max_length_m, prev.max_length_m)
                    || shorter(r.max_rise_m, prev.max_rise_m)
                {
                    return bad(&format!(
                        "ramp rule {n} is less steep than rule {k} but allows a shorter ramp: gentler ramps must allow at least as long a run"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Merges `overlay` into `base`, table by table (keys of `overlay` win).
fn merge(base: &mut toml::Value, overlay: toml::Value) {
    match (base, overlay) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(bv) if bv.is_table() && v.is_table() => merge(bv, v),
                    _ => {
                        let _ = b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// Parses the default configuration with an optional user file laid over it,
/// into any deserialisable configuration type (strict: unknown keys refused).
pub fn load_layered<T: serde::de::DeserializeOwned>(user: Option<&Path>) -> Result<T> {
    let mut base: toml::Value = toml::from_str(DEFAULT_TOML)
        .map_err(|e| Error::Internal(format!("config/default.toml: {}", e.message())))?;
    if let Some(p) = user {
        let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
        let v: toml::Value = toml::from_str(&text).map_err(|e| {
            Error::bad_input(p, format!("invalid TOML: {}", toml_problem(&e, &text)))
        })?;
        merge(&mut base, v);
    }
    let origin = user.unwrap_or_else(|| Path::new("config/default.toml"));
    base.try_into().map_err(|e: toml::de::Error| {
        Error::bad_input(
            origin,
            format!("invalid configuration: {}", one_line(e.message())),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_profile_has_the_papers_numbers() {
        let p = Profile::load("paper").unwrap();
        assert_eq!(p.step.min_height_m, 0.015);
        assert_eq!(p.step.max_height_m, 0.2);
        assert_eq!(p.step.ground_proximity_m, 0.2);
        assert_eq!(p.step.min_width_m, 0.8);
    }

    #[test]
    fn every_shipped_profile_loads_with_its_rules() {
        for (name, _) in PROFILES {
            let p = Profile::load(name).unwrap();
            assert_eq!(&p.name, name);
            assert!(p.max_level_m() <= p.step.max_height_m);
        }
        let uk = Profile::load("uk").unwrap();
        assert_eq!(uk.max_level_m(), 0.015);
        assert_eq!(uk.ramp.len(), 3);
        assert!(uk.ramp[0].admits(8.0, 1.9, 0.15) && !uk.ramp[0].admits(8.0, 2.1, 0.17));
        assert!(uk.ramp[1].admits(6.0, 4.0, 0.24));
        let ada = Profile::load("us-ada").unwrap();
        assert_eq!(ada.entrance.bevelled_max_m, Some(0.013));
        assert!(!ada.ramp[0].admits(8.0, 10.0, 0.8));
        // A profile with [step] only still loads: no ramp rule, defaults.
        let paper = Profile::load("paper").unwrap();
        assert!(paper.ramp.is_empty());
        assert_eq!(paper.min_clear_width_m(), 0.8);
    }

    #[test]
    fn bad_entrance_and_ramp_rules_are_refused_naming_the_file() {
        let head = "name='x'\ndescription='y'\n[step]\nmin_height_m=0.015\nmax_height_m=0.2\nground_proximity_m=0.2\nmin_width_m=0.8\n";
        let cases = [
            ("[entrance]\nmax_level_m=-0.01\n", "entrance.max_level_m"),
            ("[entrance]\nmax_level_m=0.3\n", "must not exceed"),
            ("[entrance]\nmax_level_m=0.02\nbevelled_max_m=0.01\n", "bevelled_max_m"),
            ("[[ramp]]\nmax_slope_pct=0\n", "ramp rule 1"),
            ("[[ramp]]\nmax_slope_pct=8\nmax_length_m=-2\n", "max_length_m"),
            (
                "[[ramp]]\nmax_slope_pct=5\nmax_length_m=10\n[[ramp]]\nmax_slope_pct=8\nmax_length_m=2\n",
                "steepest first",
            ),
            (
                "[[ramp]]\nmax_slope_pct=8\nmax_length_m=5\n[[ramp]]\nmax_slope_pct=5\nmax_length_m=2\n",
                "shorter ramp",
            ),
            ("[[ramp]]\nmax_slope_pct=8\nmax_going=2\n", "max_going"),
        ];
        for (tail, says) in cases {
            let e = Profile::from_toml(&format!("{head}{tail}"), Path::new("mine.toml"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("mine.toml") && e.contains(says), "{tail}: {e}");
        }
    }

    #[test]
    fn pipeline_config_round_trips_and_takes_a_partial_user_file() {
        let c = PipelineConfig::load(None).unwrap();
        let back: PipelineConfig = toml::from_str(&c.to_toml().unwrap()).unwrap();
        assert_eq!(back, c);
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("u.toml");
        std::fs::write(&f, "[umbral]\nbin_m = 0.15\n").unwrap();
        let u = PipelineConfig::load(Some(&f)).unwrap();
        assert_eq!(u.umbral.bin_m, 0.15);
        assert_eq!(u.roi, c.roi);
        std::fs::write(&f, "[roi]\nfront = 1.0\n").unwrap();
        assert!(PipelineConfig::load(Some(&f)).is_err());
    }

    #[test]
    fn umbral_tolerances_must_be_positive_and_finite() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("u.toml");
        for (text, key) in [
            (
                "[umbral]\nface_level_tolerance_m = -0.01\n",
                "umbral.face_level_tolerance_m",
            ),
            (
                "[umbral]\nlevel_tolerance_m = 0.0\n",
                "umbral.level_tolerance_m",
            ),
            ("[umbral]\nface_cap_m = nan\n", "umbral.face_cap_m"),
            ("[umbral]\nlink_level_m = -1.0\n", "umbral.link_level_m"),
        ] {
            std::fs::write(&f, text).unwrap();
            let e = PipelineConfig::load(Some(&f)).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("u.toml"), "{text:?}: {e}");
        }
        // Zero is a valid value where nothing divides by it.
        std::fs::write(&f, "[umbral]\nlink_slope_max = 0.0\n").unwrap();
        assert!(PipelineConfig::load(Some(&f)).is_ok());
    }

    /// Found by fuzzing (fuzz target `config`): toml's message for a bad
    /// number spans two lines, so the error did too.
    #[test]
    fn fuzz_toml_syntax_errors_are_one_line_with_the_place() {
        let bytes = include_bytes!("../fuzz/regressions/config/float-two-line-message.toml");
        let text = std::str::from_utf8(bytes).unwrap();
        let e = Profile::from_toml(text, Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(!e.contains('\n'), "{e:?}");
        assert!(
            e.starts_with("p.toml: invalid profile: line 2, column 11: "),
            "{e}"
        );
        assert!(e.contains("floating-point number; expected digit"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("u.toml");
        std::fs::write(&f, bytes).unwrap();
        let e = PipelineConfig::load(Some(&f)).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let e = e.to_string();
        assert!(
            !e.contains('\n') && e.contains("u.toml") && e.contains("line 2"),
            "{e:?}"
        );
        // Columns count characters, not bytes.
        let at = |t: &str| toml_problem(&toml::from_str::<toml::Value>(t).unwrap_err(), t);
        assert_eq!(at("k = \"é\" x"), at("k = \"e\" x"));
        assert!(at("k = \"e\" x").starts_with("line 1, column "));
    }

    #[test]
    fn profile_errors_are_clear() {
        let e = Profile::load("atlantis").unwrap_err().to_string();
        assert!(e.contains("unknown profile"), "{e}");
        let t = "name='x'\ndescription='y'\n[step]\nmin_height_m=0.2\nmax_height_m=0.1\nground_proximity_m=0.2\nmin_width_m=0.8\n";
        let e = Profile::from_toml(t, Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.toml") && e.contains("max_height_m"), "{e}");
        let t = "name='x'\ndescription='y'\ncolour='red'\n[step]\nmin_height_m=0.01\nmax_height_m=0.1\nground_proximity_m=0.2\nmin_width_m=0.8\n";
        let e = Profile::from_toml(t, Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("colour"), "{e}");
    }
}

/// The pipeline parameters: `config/default.toml` with an optional user file
/// over it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// Trajectory segmentation (`[segmentation]`).
    pub segmentation: crate::trajectory::SegmentParams,
    /// ROI isolation (`[roi]`).
    pub roi: RoiParams,
    /// The paper's step detector (`[steps]`).
    pub steps: PaperStepParams,
    /// umbral's own step detector (`[umbral]`).
    pub umbral: UmbralParams,
    /// Entrances: door openings, ramps, grouping (`[entrances]`).
    pub entrances: EntranceParams,
}

/// Entrance search parameters (`[entrances]`); each key is explained in
/// `config/default.toml`. Lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntranceParams {
    /// Along-façade bin of the door search.
    pub bin_m: f64,
    /// Bottom of the band above the ground where a door opening is recessed.
    pub door_band_low_m: f64,
    /// Top of the door band.
    pub door_band_high_m: f64,
    /// The wall the opening is recessed from is seen in this band above the
    /// ground (above any door).
    pub wall_band_low_m: f64,
    /// Top of the wall band.
    pub wall_band_high_m: f64,
    /// Half-window (bins) of the median of the wall line.
    pub wall_median_bins: usize,
    /// An opening is at least this far behind the wall.
    pub recess_min_m: f64,
    /// Points farther behind the wall are ignored.
    pub max_recess_m: f64,
    /// Points farther in front of the wall are ignored (people, cars).
    pub front_window_m: f64,
    /// Points a band needs in one bin.
    pub min_bin_points: usize,
    /// Height slice of the sill search.
    pub sill_slice_m: f64,
    /// Bins without an opening tolerated inside one.
    pub door_gap_bins: usize,
    /// Openings narrower than this are not doors.
    pub door_min_width_m: f64,
    /// Openings wider than this are not doors.
    pub door_max_width_m: f64,
    /// A sill this much above what risers and ramp explain is no entrance.
    pub sill_tolerance_m: f64,
    /// A riser belongs to an opening overlapping this share of it.
    pub riser_overlap_share: f64,
    /// Across-façade cell of the ramp profile.
    pub ramp_cell_m: f64,
    /// A cell is a walkable surface when its lowest height cluster holds
    /// this share of its points.
    pub surface_min_share: f64,
    /// Depth in front of the façade searched for a ramp.
    pub ramp_depth_m: f64,
    /// An inclined surface at least this steep.
    pub ramp_min_slope_pct: f64,
    /// And this much steeper than the sidewalk beyond it.
    pub ramp_min_slope_change_pct: f64,
    /// Rising at least this much.
    pub ramp_min_rise_m: f64,
    /// Over at least this length is a ramp.
    pub ramp_min_length_m: f64,
    /// Largest height jump between profile cells on a ramp (no riser).
    pub ramp_max_jump_m: f64,
    /// Ramp points (label 6) lie within this of the fitted surface.
    pub ramp_label_tolerance_m: f64,
    /// Depth in front of the façade where the foot density is measured.
    pub density_band_m: f64,
    /// Points kept for each entrance's side-profile picture.
    pub profile_points: usize,
    /// Pieces of one entrance across a stretch border this close are joined.
    pub merge_gap_m: f64,
    /// Without a door opening or ramp, a riser run at least this long along
    /// the façade is a ledge (plinth, shop-window base), not an entrance.
    pub ledge_min_length_m: f64,
    /// Without a door opening or ramp, an entrance needs a riser standing at
    /// least this far in front of the wall (a tread to stand on before the
    /// door); a riser against the wall is a plinth or baseboard.
    pub step_min_tread_m: f64,
    /// OSM `wheelchair=limited`: an inaccessible single step no higher
    /// than this (the OSM convention: one step of at most 7 cm).
    pub osm_limited_step_m: f64,
}

/// ROI isolation parameters (`[roi]`); each key is explained in
/// `config/default.toml`. Lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoiParams {
    /// Along-street bin of the façade and ground estimates.
    pub bin_m: f64,
    /// Nearest plan distance from the trajectory searched for a façade.
    pub min_distance_m: f64,
    /// Across-street cell of the façade search.
    pub facade_cell_m: f64,
    /// Bottom of the façade support band, above the rough ground.
    pub facade_band_low_m: f64,
    /// Top of the façade support band, above the rough ground.
    pub facade_band_high_m: f64,
    /// Height cell of the support count.
    pub facade_height_cell_m: f64,
    /// Share of the band's height cells a façade cell must cover.
    pub facade_min_coverage: f64,
    /// Half-window (bins) of the median filter of façade positions.
    pub facade_median_bins: usize,
    /// Share of bins that must find a façade for the side to have one.
    pub facade_min_bin_share: f64,
    /// ROI depth in front of the façade.
    pub front_m: f64,
    /// ROI depth behind the façade.
    pub behind_m: f64,
    /// ROI extent below the local ground.
    pub below_ground_m: f64,
    /// ROI extent above the local ground.
    pub above_ground_m: f64,
    /// Depth in front of the façade where the local ground is estimated.
    pub ground_band_m: f64,
    /// The ground estimate skips points this close to the façade (its foot).
    pub ground_clearance_m: f64,
    /// Percentile (0–100) of the ground band's heights seeding the ground.
    pub ground_seed_percentile: f64,
    /// Height tolerance of ROI ground points around the local ground.
    pub ground_tolerance_m: f64,
    /// Percentile (0–100) of the ROI ground heights reported as ground z.
    pub ground_percentile: f64,
}

/// The paper's detector parameters (`[steps]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperStepParams {
    /// Neighbours of the PCA normal.
    pub knn: usize,
    /// Vertical points have |n_z| below this.
    pub vertical_nz_max: f64,
    /// Raster pixel, metres.
    pub pixel_m: f64,
    /// Connected-component linking distance, metres.
    pub link_m: f64,
    /// Narrow groups this close to the owned extent's ends are reported.
    pub border_margin_m: f64,
}

/// umbral's detector parameters (`[umbral]`); see `src/steps_umbral/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UmbralParams {
    /// Along-façade bin of one cross-section.
    pub bin_m: f64,
    /// Spacing of the candidate edges across the façade.
    pub scan_step_m: f64,
    /// Depth of each surface window.
    pub window_m: f64,
    /// Gap between the edge and each window.
    pub gap_m: f64,
    /// Points a window needs.
    pub min_window_points: usize,
    /// Inlier distance from a window's median height.
    pub level_tolerance_m: f64,
    /// Share of inliers a window needs.
    pub min_inlier_share: f64,
    /// An upper window that fails the level tests (a door or a wall rising
    /// from a tread fills it) is fitted again on its points at most this
    /// high above the lower level.
    pub face_cap_m: f64,
    /// ... seeded by its lowest slice, inliers within this of it.
    pub face_level_tolerance_m: f64,
    /// Spread across the façade a window's inliers need.
    pub min_surface_extent_m: f64,
    /// Largest across-façade slope of a window's inliers (a surface).
    pub max_surface_slope: f64,
    /// Depth of the upper surface before a vertical face rises again.
    pub min_tread_m: f64,
    /// Smallest level offset that is a level change.
    pub detect_min_m: f64,
    /// Across-façade tolerance of linking edges along the façade.
    pub link_across_m: f64,
    /// Upper-level tolerance of linking edges along the façade.
    pub link_level_m: f64,
    /// Steepest along-façade slope of a tread's top over its sidewalk
    /// that still links an edge to the edge of the adjacent bin (a
    /// variable step), on top of `link_level_m`, when the lower level
    /// continues within `link_level_m`.
    pub link_slope_max: f64,
    /// Longest gap along the façade inside one step.
    pub max_gap_m: f64,
    /// Bins with an edge a chain needs.
    pub min_bins: usize,
    /// Run of bins whose median gives the step height.
    pub height_run_bins: usize,
    /// Measurement allowance above the profile's maximum step height.
    pub height_tolerance_m: f64,
    /// Riser point distance from the edge across the façade.
    pub riser_halfwidth_m: f64,
    /// Riser point height margin beyond the two levels.
    pub riser_level_margin_m: f64,
    /// How far into the step (along the façade) a step's end-face points
    /// reach from the face's position; outwards they reach only the riser
    /// plane's noise (`riser_max_sigma` of its scale).
    pub end_face_m: f64,
    /// A chain's riser is followed into the bins beyond its ends while its
    /// points are no farther apart along the façade than this many times the
    /// chain's own mean riser point spacing.
    pub end_gap_factor: f64,
    /// How many bins beyond each end of a chain its riser is followed
    /// into (a flush step's chain can stop two bins short of a jamb).
    pub end_follow_bins: usize,
    /// The following stops at a wall after this many points above the
    /// tread on the riser line (one can be a stray).
    pub end_wall_points: usize,
    /// ... and lie at least this share of the step height above its lower
    /// level (the ground in front of the riser is not riser).
    pub end_min_rise_share: f64,
    /// Fewest riser points whose gaps along the façade are trusted to tell
    /// how far the riser's ends lie beyond its last points (below, the
    /// width is the points' extent).
    pub shortfall_min_points: usize,
    /// ... and the two ends' shortfall together may add at most this share
    /// of the points' extent (a riser crossed by fewer scan lines is too
    /// sparsely sampled to extrapolate its ends).
    pub shortfall_max_share: f64,
    /// ... and only at an end whose edge still offsets at least this share
    /// of the riser's median height (a hard end, not a riser fading out).
    pub shortfall_min_end_share: f64,
    /// Stair linking tolerance between a riser's lower and the next's upper level.
    pub stair_link_m: f64,
    /// A narrow riser of a barrier's stair is a barrier when both are at
    /// least this high (building codes' smallest stair riser).
    pub stair_min_riser_m: f64,
    /// Narrow chains this close to the owned extent's ends are reported.
    pub border_margin_m: f64,
    /// Search half-width, along the façade, for a step's end face.
    pub end_face_search_m: f64,
    /// Share of the step height an end face's points must span (10-90 %).
    pub end_face_min_span_share: f64,
    /// Floor of the measured noise scales (level and riser residuals).
    pub min_noise_m: f64,
    /// A riser point lies within this many noise scales of the riser plane
    /// and nearer to it (in noise scales) than to either level.
    pub riser_max_sigma: f64,
    /// A bin of a step's chain is *strong* evidence when its offset is at
    /// least this many of its own standard errors (`Step::evidence`).
    pub evidence_z: f64,
    /// Whether a riser candidate is told from the two levels by the beam's
    /// line through it (range noise moves a point along its beam only),
    /// where the scanner's place is known; otherwise by the nearest surface.
    pub beam_riser_test: bool,
    /// Chains of at least this many edges end where the points behind the
    /// riser line change from the tread's level to the sidewalk's (a
    /// split); shorter ones at the second sidewalk-level point.
    pub open_split_min_bins: usize,
}

impl UmbralParams {
    /// Every number finite and not negative, and the bins, the scan step,
    /// the windows and the level tolerances positive (a zero or negative
    /// one makes no section, or a height slice that ends below where it
    /// starts).
    pub fn validate(&self) -> std::result::Result<(), String> {
        let all = [
            ("bin_m", self.bin_m),
            ("scan_step_m", self.scan_step_m),
            ("window_m", self.window_m),
            ("gap_m", self.gap_m),
            ("level_tolerance_m", self.level_tolerance_m),
            ("min_inlier_share", self.min_inlier_share),
            ("face_cap_m", self.face_cap_m),
            ("face_level_tolerance_m", self.face_level_tolerance_m),
            ("min_surface_extent_m", self.min_surface_extent_m),
            ("max_surface_slope", self.max_surface_slope),
            ("min_tread_m", self.min_tread_m),
            ("detect_min_m", self.detect_min_m),
            ("link_across_m", self.link_across_m),
            ("link_level_m", self.link_level_m),
            ("link_slope_max", self.link_slope_max),
            ("max_gap_m", self.max_gap_m),
            ("height_tolerance_m", self.height_tolerance_m),
            ("riser_halfwidth_m", self.riser_halfwidth_m),
            ("riser_level_margin_m", self.riser_level_margin_m),
            ("end_face_m", self.end_face_m),
            ("end_gap_factor", self.end_gap_factor),
            ("end_min_rise_share", self.end_min_rise_share),
            ("shortfall_max_share", self.shortfall_max_share),
            ("shortfall_min_end_share", self.shortfall_min_end_share),
            ("stair_link_m", self.stair_link_m),
            ("stair_min_riser_m", self.stair_min_riser_m),
            ("border_margin_m", self.border_margin_m),
            ("end_face_search_m", self.end_face_search_m),
            ("end_face_min_span_share", self.end_face_min_span_share),
            ("min_noise_m", self.min_noise_m),
            ("riser_max_sigma", self.riser_max_sigma),
            ("evidence_z", self.evidence_z),
        ];
        const POSITIVE: [&str; 5] = [
            "bin_m",
            "scan_step_m",
            "window_m",
            "level_tolerance_m",
            "face_level_tolerance_m",
        ];
        for (k, v) in all {
            if !v.is_finite() || v < 0.0 || (v == 0.0 && POSITIVE.contains(&k)) {
                let want = if POSITIVE.contains(&k) { "> 0" } else { ">= 0" };
                return Err(format!(
                    "umbral.{k} must be a finite number {want}, got {v}"
                ));
            }
        }
        Ok(())
    }
}

impl PipelineConfig {
    /// The defaults, or the defaults with `user` laid over them.
    pub fn load(user: Option<&Path>) -> Result<PipelineConfig> {
        let cfg: PipelineConfig = load_layered(user)?;
        let origin = user.unwrap_or_else(|| Path::new("config/default.toml"));
        cfg.segmentation
            .validate()
            .map_err(|e| Error::bad_input(origin, format!("invalid configuration: {e}")))?;
        cfg.umbral
            .validate()
            .map_err(|e| Error::bad_input(origin, format!("invalid configuration: {e}")))?;
        Ok(cfg)
    }

    /// The configuration as TOML text (what a run writes as `config.toml`).
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self)
            .map_err(|e| Error::Internal(format!("cannot write the configuration as TOML: {e}")))
    }
}
