//! `umbral evaluate` (stub).
use crate::cli::EvaluateArgs;
use crate::error::Result;
/// Runs the evaluation.
pub fn run(_a: &EvaluateArgs) -> Result<()> { Ok(()) }
