//! Entrances: grouping what is found at the façade foot into entrances, and
//! the verdict per entrance under a regulation profile.

pub mod find;
pub mod group;
pub mod model;
pub mod ramp;
pub mod run;
pub mod score;

pub use find::{Candidate, SideFoot, StretchEntrances};

pub use model::{
    Entrance, EntranceKind, ProfilePoint, Ramp, ReportInput, Riser, StreetStats, Verdict,
};

#[cfg(test)]
mod tests;
