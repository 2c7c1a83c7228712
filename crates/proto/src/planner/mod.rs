//! Motion planning over gRPC: [`PlannerGrpc`] and [`PolicyGrpc`] serve any
//! [`Planner`](tpmddn_core::planning::Planner) and [`Policy`](tpmddn_core::planning::Policy)
//! port as `tpmddn.v1.Planner` and `tpmddn.v1.Policy`; [`PlannerClient`] and [`PolicyClient`]
//! implement the same ports against a remote server; and the conversions between the planning
//! domain types and the wire.
//!
//! Grids travel inline: a request's `grids` carry a `GRID_LAYER_NAVIGABLE` layer (required when
//! any grid is given) and optionally a `GRID_LAYER_OBSTACLE` layer of the same shape (U8 cells;
//! obstacle wins over navigable; other layers are ignored). A request without grids asks the
//! service to read the episode's grids from the memory bank; a planner without one answers
//! `NO_PATH_REASON_NO_MAP`. Serving the memory bank's grids comes with the memory bank.
//!
//! One file a concern: `grids` (settings, targets, grids) and `plans` (plans, no-path answers,
//! corrections, requests) hold the conversions, `server` the adapters, `client` the clients.

mod client;
mod grids;
mod plans;
mod server;

use tpmddn_core::CoreError;

use crate::v1 as pb;

pub use client::{PlannerClient, PolicyClient};
pub use grids::{
    affordance_from_wire, affordance_to_wire, grid_from_wire, grid_to_wire, settings_from_wire,
    settings_to_wire, target_from_wire, target_to_wire,
};
pub use plans::{
    act_request_from_wire, act_request_to_wire, correct_request_from_wire, correct_request_to_wire,
    correct_response_from_wire, correct_response_to_wire, no_path_from_wire, no_path_to_wire,
    plan_from_wire, plan_outcome_from_wire, plan_outcome_to_wire, plan_request_from_wire,
    plan_request_to_wire, plan_to_wire,
};
pub use server::{PlannerGrpc, PolicyGrpc, planner_router, planner_service, policy_service};

/// Fully-qualified gRPC name of the planner service (`tpmddn.v1.Planner`).
pub const PLANNER_SERVICE_NAME: &str = pb::planner_server::SERVICE_NAME;
/// Fully-qualified gRPC name of the fast policy service (`tpmddn.v1.Policy`).
pub const POLICY_SERVICE_NAME: &str = pb::policy_server::SERVICE_NAME;

fn invalid(field: &str, what: impl std::fmt::Display) -> CoreError {
    CoreError::invalid_argument(format!("{field}: {what}"))
}

fn required<T>(value: Option<T>, field: &str) -> Result<T, CoreError> {
    value.ok_or_else(|| invalid(field, "is required but missing"))
}
