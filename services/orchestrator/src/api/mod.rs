//! The episodes API (`tpmddn.v1.Episodes`): runs of episodes, submitted, watched, listed and
//! cancelled over gRPC and REST, persisted in a [`tpmddn_core::runs::RunStore`].
//!
//! * [`model`]: the API's types (field names mirror `episodes.proto`; REST bodies are them
//!   in JSON).
//! * [`manager`]: [`RunManager`], which runs the episodes in the background through a
//!   [`crate::executor::RunExecutor`], stores each as it ends and resumes unfinished runs on
//!   start.
//! * [`grpc`]: the `Episodes` gRPC service over a [`RunManager`], and a router with health and
//!   reflection.
//! * [`rest`]: the same over HTTP/JSON (axum), with server-sent events and `/openapi.json`.

pub mod grpc;
pub mod manager;
pub mod model;
pub mod rest;

pub use manager::RunManager;
