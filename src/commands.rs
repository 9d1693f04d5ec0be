//! The `simulate` and `demo` commands.

use crate::cli::{DemoArgs, SimulateArgs};
use crate::error::Result;

/// `umbral simulate`.
pub fn simulate(_a: &SimulateArgs, _progress: bool) -> Result<()> {
    Err(crate::Error::Internal("simulate: not wired yet".into()))
}

/// `umbral demo`.
pub fn demo(_a: &DemoArgs, _progress: bool) -> Result<()> {
    Err(crate::Error::Internal("demo: not wired yet".into()))
}
