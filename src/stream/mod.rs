//! The engine: clouds in, per-stretch results out.
//!
//! ```text
//! clouds ──producer──▶ chunks ──router──▶ stretch buffers ──workers──▶ results ──sink
//!         (file order)          (owned + overlap,          (rayon, one       (stretch order,
//!                                drop counts)               stretch each)     step merging)
//! ```
//!
//! This is the simple version of the engine of `DESIGN.md`: the producer
//! reads every cloud in chunks ([`producer`]), the [`router`] fills one
//! buffer per stretch (its owned points, then the overlap it receives from
//! its neighbours) and counts the points it drops, then every stretch is
//! handed to [`crate::detect::detect_stretch`] on the rayon pool
//! ([`workers`]) and the results come back in stretch order, where
//! [`merge`] joins the steps that straddle a stretch border.
//!
//! All stretches are held until the pass is over, so memory grows with the
//! cloud. The stages are already separated the way the bounded-memory
//! engine needs them (a router that could close a stretch once the sensor
//! has passed it, workers that take one stretch at a time, a sink that
//! receives results in order), so that engine replaces the driver, not the
//! parts.
//!
//! Results never depend on the number of threads: the router runs on one
//! thread in file order, workers are pure per stretch, and results are
//! collected and merged in stretch order.

pub mod merge;
pub mod producer;
pub mod router;
pub mod workers;

pub use merge::{merge_steps, MergeOutcome};
pub use producer::{read_clouds, CloudPass};
pub use router::{RouteCounts, Router};
pub use workers::run_stretches;
