//! What the TP-MDDN APIs share (the episodes API in `tpmddn-orchestrator`, the leaderboard in
//! `tpmddn-leaderboard`), so that neither builds the other:
//!
//! * [`error`]: [`ErrorView`], the `{"code", "message"}` body of a failed request, and
//!   [`ApiError`], a [`tpmddn_core::CoreError`] answered with the HTTP status of the core error
//!   table ([`tpmddn_core::ErrorKind::mapping`]; gRPC uses the same table through
//!   [`tpmddn_proto::server_status`]).
//! * [`serve`]: serving an axum router behind the guards of `tpmddn_proto::serving`, and
//!   serving REST and gRPC routers on loopback port 0.
//! * [`body`]: [`JsonBody`], a JSON body answered 413 over the limit and 400 when malformed.
//! * [`ids`]: fresh ids and timestamps (RFC 3339 for JSON, protobuf `Timestamp` for gRPC).
//! * [`views`]: aggregate measures and episode records with the reasoner's cost, and their
//!   wire forms (`episodes.proto`'s `Metrics` and `EpisodeRecord`, which `leaderboard.proto`
//!   imports).

pub mod body;
pub mod error;
pub mod ids;
pub mod serve;
pub mod views;

pub use body::JsonBody;
pub use error::{ApiError, ErrorView, no_such_route};
pub use ids::{fresh_id, now_ms, rfc3339, timestamp};
pub use serve::{
    guard_rest_router, serve_rest_with, spawn_api_on_loopback, spawn_rest_on_loopback,
    spawn_rest_on_loopback_with,
};
pub use views::{EpisodeRecordView, MetricsView, metrics_to_wire, record_to_wire};
