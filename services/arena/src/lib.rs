//! The Arena (`tpmddn.v1.Arena`): outside agents evaluated live on what a robot sees.
//!
//! An evaluation plays dataset episodes through the bench evaluator with a
//! [`remote::RemoteAgent`] that forwards each observation to the caller's stream and waits for
//! its action, so an episode played here scores exactly as `tpmddn eval` and the leaderboard's
//! replay score it. [`client`] plays any bench agent (AWMSystem included) from the other end.

pub mod client;
pub mod grpc;
pub mod link;
pub mod phases;
pub mod remote;
pub mod service;
pub mod view;

pub use grpc::{ARENA_SERVICE_NAME, arena_router, arena_service};
pub use phases::{Phase, Phases};
pub use service::{ArenaService, EvaluationRequest};
