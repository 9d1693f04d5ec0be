//! The run's configuration: pipeline parameters (`config/default.toml`) and
//! the regulation profile (`config/profiles/*.toml`).
//!
//! Every threshold lives in those TOML files, compiled in as defaults; a user
//! file given with `--config` may set any subset of keys (the rest keep the
//! defaults) and unknown keys are refused. A run writes its effective
//! configuration next to its results, so it can be repeated exactly.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The compiled-in default configuration.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

/// Regulation profiles shipped with umbral: (name, TOML text).
pub const PROFILES: &[(&str, &str)] = &[("paper", include_str!("../config/profiles/paper.toml"))];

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
}

impl Profile {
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
        let p: Profile = toml::from_str(text)
            .map_err(|e| Error::bad_input(origin, format!("invalid profile: {}", e.message())))?;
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
        let v: toml::Value = toml::from_str(&text)
            .map_err(|e| Error::bad_input(p, format!("invalid TOML: {}", e.message())))?;
        merge(&mut base, v);
    }
    let origin = user.unwrap_or_else(|| Path::new("config/default.toml"));
    base.try_into().map_err(|e: toml::de::Error| {
        Error::bad_input(origin, format!("invalid configuration: {}", e.message()))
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
    /// Half-thickness (along the façade) of a step's end faces.
    pub end_face_m: f64,
    /// A chain's riser is followed into the bins beyond its ends while its
    /// points are no farther apart along the façade than this many times the
    /// chain's own mean riser point spacing.
    pub end_gap_factor: f64,
    /// ... and lie at least this share of the step height above its lower
    /// level (the ground in front of the riser is not riser).
    pub end_min_rise_share: f64,
    /// Stair linking tolerance between a riser's lower and the next's upper level.
    pub stair_link_m: f64,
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
}

impl PipelineConfig {
    /// The defaults, or the defaults with `user` laid over them.
    pub fn load(user: Option<&Path>) -> Result<PipelineConfig> {
        load_layered(user)
    }

    /// The configuration as TOML text (what a run writes as `config.toml`).
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self)
            .map_err(|e| Error::Internal(format!("cannot write the configuration as TOML: {e}")))
    }
}
