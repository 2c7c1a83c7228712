//! The decision modules over gRPC: [`DecisionGrpc`] serves any implementation of the
//! [`BreakLlm`](tpmddn_core::decision::BreakLlm), [`LocateLlm`](tpmddn_core::decision::LocateLlm)
//! and [`StatusMllm`](tpmddn_core::decision::StatusMllm) ports as `tpmddn.v1.BreakLlm`,
//! `tpmddn.v1.LocateLlm` and `tpmddn.v1.StatusMllm`, and [`DecisionClient`] implements the
//! three ports against a remote server. The conversions between the decision types of
//! [`tpmddn_core::decision`] and the wire messages are here too.
//!
//! One file a concern: `conversions`, `server` (the adapter, services and router) and
//! `client`.

mod client;
mod conversions;
mod server;

use crate::v1 as pb;

pub use client::DecisionClient;
pub use conversions::{
    context_from_wire, target_feedback_from_wire, target_feedback_to_wire, target_memory_from_wire,
    target_memory_to_wire,
};
pub use server::{
    DecisionGrpc, break_llm_service, decision_router, locate_llm_service, serve_decision,
    status_mllm_service,
};

/// Fully-qualified gRPC name of BreakLLM (`tpmddn.v1.BreakLlm`).
pub const BREAK_LLM_SERVICE_NAME: &str = pb::break_llm_server::SERVICE_NAME;
/// Fully-qualified gRPC name of LocateLLM (`tpmddn.v1.LocateLlm`).
pub const LOCATE_LLM_SERVICE_NAME: &str = pb::locate_llm_server::SERVICE_NAME;
/// Fully-qualified gRPC name of StatusMLLM (`tpmddn.v1.StatusMllm`).
pub const STATUS_MLLM_SERVICE_NAME: &str = pb::status_mllm_server::SERVICE_NAME;
