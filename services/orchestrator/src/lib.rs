//! TP-MDDN episode orchestration (paper §4.1 and §5).
//!
//! * [`method`]: the methods that can be evaluated (AWMSystem, ablations, baselines, references).
//! * [`executor`]: what a run is, and the [`executor::RunExecutor`] port through which the
//!   episodes API and `tpmddn bench` have episodes run.
//!
//! Frames and units: the AI2-THOR world frame (floor x–z, metres; yaw in degrees about +y).

#![warn(missing_docs)]

pub mod executor;
pub mod method;

pub use executor::{EpisodeRun, EpisodeSelection, RunExecutor, RunSpec};
pub use method::Method;
