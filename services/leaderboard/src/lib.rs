//! The TP-MDDN leaderboard: participants submit the actions their agent took on each episode
//! of a split; the server replays them in the simulator from each episode's start, scores the
//! replay with the bench measures (SR, ISR, ISPL, STL; `docs/metrics.md`) and ranks the
//! submissions. Claimed numbers are never trusted. See `docs/leaderboard.md`.
//!
//! * [`replay`]: [`Replayer`], validation against the dataset and the replay through the bench
//!   evaluator and its `ReplayAgent`.
//! * [`service`]: [`LeaderboardService`], submissions stored in a
//!   [`tpmddn_core::leaderboard::SubmissionStore`] and scored by a background worker (pending
//!   and scoring ones are scored again after a restart).
//! * [`model`]: the API's types (field names mirror `leaderboard.proto`; REST bodies are them
//!   in JSON).
//! * [`grpc`]: the `tpmddn.v1.Leaderboard` gRPC service, and a router with health and
//!   reflection.
//! * [`rest`]: the same over HTTP/JSON (axum), `/openapi.json`, and the web page at `/`.

#![warn(missing_docs)]

pub mod grpc;
pub mod model;
pub mod replay;
pub mod rest;
pub mod service;

pub use replay::Replayer;
pub use service::LeaderboardService;
