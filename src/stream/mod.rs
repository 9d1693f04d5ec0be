//! The engine: clouds in, per-stretch results out, in bounded memory.
//!
//! ```text
//! clouds ──producer──▶ chunks ──router──▶ closed stretches ──workers──▶ results ──sink
//!         (own thread,  (bounded   (owned + overlap,   (bounded: 2 ×   (rayon, one     (stretch
//!          file order    channel)   drop counts)        threads)        stretch each)   order)
//!          by schedule)
//! ```
//!
//! The producer ([`producer`]) reads the inputs in chunks on its own thread;
//! the [`router`] fills one buffer per open stretch (its owned points, then
//! the overlap it receives from its neighbours) and counts the points it
//! drops; the [`schedule`] says when a stretch is complete (the time stream
//! has provably passed it, or every input that may hold its points has been
//! read), and the [`engine`] then hands it to
//! [`crate::detect::detect_stretch`] on the rayon pool. Results come back in
//! stretch order, labels go to a sorted map of the labelled points only
//! ([`labels`]), and [`merge`] joins the steps that straddle a stretch
//! border before the width test. [`progress`] shows it on stderr. Past a
//! point budget, open stretches are spilled to disk ([`spill`]). When
//! `points.laz` holds labelled points only, the raw records travel with the
//! points and the labelled ones are spooled in stretch order ([`carry`]),
//! so that no input is decoded twice.
//!
//! Results never depend on the number of threads or on how the points are
//! split into files (see [`engine`]).

pub mod carry;
pub mod engine;
pub mod journal;
pub mod labels;
pub mod merge;
pub mod producer;
pub mod progress;
pub mod router;
pub mod schedule;
pub mod spill;

pub use engine::{EngineInput, EngineOutput, EngineStats, Resume};
pub use labels::LabelStore;
pub use merge::{merge_steps, MergeOutcome};
pub use producer::CloudPass;
pub use progress::Progress;
pub use router::{RouteCounts, Router};
