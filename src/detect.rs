//! The per-stretch stages composed: ROI isolation, then step detection by
//! the chosen method. This is the one function the engine calls per stretch.

use crate::config::{PipelineConfig, Profile};
use crate::model::{label, Stretch, StretchResult};

/// Which step detector to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// A faithful reproduction of Balado et al. (2018), for comparison.
    Paper,
    /// umbral's own detector (the default).
    Umbral,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Method::Paper),
            "umbral" => Ok(Method::Umbral),
            _ => Err(format!("unknown method {s:?} (expected umbral or paper)")),
        }
    }
}

/// Runs the stages on one stretch. Pure: no files, no threads of its own.
///
/// PLACEHOLDER until the ROI and step stages land: labels every owned point
/// as outside and finds nothing.
pub fn detect_stretch(
    stretch: &Stretch,
    _cfg: &PipelineConfig,
    _profile: &Profile,
    _method: Method,
) -> StretchResult {
    StretchResult {
        stretch: stretch.frame.index,
        labels: vec![label::OUTSIDE; stretch.owned],
        steps: Vec::new(),
        sides: Vec::new(),
    }
}
