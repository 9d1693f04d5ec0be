//! umbral: accessibility diagnosis of building entrances from Mobile Laser
//! Scanning street point clouds.
#![warn(missing_docs)]

pub mod error;
pub mod io;
pub mod model;
pub mod sim;
pub mod trajectory;

pub use error::{Error, Result};
