//! TP-MDDN episode orchestration (paper §4.1 and §5).
//!
//! * [`method`]: the methods that can be evaluated (AWMSystem, ablations, baselines, references).
//! * [`agent`]: AWMSystem's dual-tempo loop over the ports ([`agent::TempoAgent`]) and the
//!   baselines made of its parts.
//! * [`executor`]: what a run is, and the [`executor::RunExecutor`] port through which the
//!   episodes API and `tpmddn bench` have episodes run.
//! * [`bench`](mod@bench): `tpmddn bench`'s method comparison and its report.
//! * [`runner`]: the executor of dataset runs over the ports (custom episodes' houses and
//!   episode pictures come from `tpmddn_bench::{custom, picture}`), and [`picture`]: the
//!   tempo colours of those pictures.
//!
//! The services the agents drive are wired (in process, or gRPC clients) by the `tpmddn-app`
//! crate, the composition root; this crate sees only their ports.
//!
//! Frames and units: the AI2-THOR world frame (floor x–z, metres; yaw in degrees about +y).

#![warn(missing_docs)]

pub mod agent;
pub mod api;
pub mod bench;
pub mod cpu;
pub mod executor;
pub mod method;
pub mod picture;
pub mod runner;

pub use executor::{EpisodeRun, EpisodeSelection, RunExecutor, RunSpec};
pub use method::Method;
