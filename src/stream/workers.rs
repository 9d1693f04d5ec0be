//! The workers: the per-stretch stages on the rayon pool.

use crate::config::{PipelineConfig, Profile};
use crate::detect::{detect_stretch, Method};
use crate::model::{Stretch, StretchResult};
use rayon::prelude::*;

/// Runs [`detect_stretch`] on every stretch, in parallel, and returns the
/// results in stretch order (whatever the number of threads).
pub fn run_stretches(
    stretches: &[Stretch],
    cfg: &PipelineConfig,
    profile: &Profile,
    method: Method,
) -> Vec<StretchResult> {
    stretches
        .par_iter()
        .map(|s| detect_stretch(s, cfg, profile, method))
        .collect()
}
