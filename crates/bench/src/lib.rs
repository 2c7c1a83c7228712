//! The TP-MDDN benchmark (paper sections 3 and 5.1).
//!
//! - [`demands`]: the hand-made demand catalogue (sub-demand = requirement + preference, with
//!   the object types that satisfy it) and its validation;
//! - [`compose`]: joins L sub-demands into one long-horizon instruction;
//! - [`episode`], [`generate`], [`stats`]: episodes, the `train` / `val` / `test` /
//!   `test-long` splits, their generation (byte-reproducible) and statistics;
//! - [`goals`], [`measures`], [`record`]: goal geometry, the habitat-lab style measures (SR,
//!   ISR, ISPL, STL and their parts; definitions in `docs/metrics.md`) and per-episode records;
//! - [`plan`], [`agents`], [`eval`]: the oracle's planner, the reference agents (`oracle`,
//!   `random`) and the evaluator that drives agents through the `Simulator` port;
//! - [`custom`], [`picture`]: houses for episodes a caller makes up (prepared, a start pose
//!   checked or drawn, goal objects) and top-down pictures of episodes;
//! - [`planner_eval`]: a motion planner's evaluation on the ground truth (the planner's grid
//!   from a house, navigation tasks, an obstacle to hide), for `tpmddn plan eval` and the
//!   planner's tests.
//!
//! Frames and units are AI2-THOR's: floor plane x–z in metres, yaw in degrees about +y.

#![warn(missing_docs)]

pub mod agents;
pub mod compose;
pub mod custom;
pub mod demands;
pub mod episode;
pub mod error;
pub mod eval;
pub mod generate;
pub mod goals;
pub mod measures;
pub mod picture;
pub mod plan;
pub mod planner_eval;
pub mod record;
pub mod stats;

pub use agents::{Agent, HouseSource, OracleAgent, RandomAgent, ReplayAgent};
pub use demands::{Demand, DemandCatalogue};
pub use episode::{Dataset, Episode, Split};
pub use error::BenchError;
pub use eval::{EvalReport, EvalSettings, Evaluator};
pub use measures::Measurements;
pub use record::{EpisodeRecord, Metrics};
