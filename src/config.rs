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
