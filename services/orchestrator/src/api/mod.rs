//! The episodes API (`tpmddn.v1.Episodes`): runs of episodes, submitted, watched, listed and
//! cancelled over gRPC and REST, persisted in a [`tpmddn_core::runs::RunStore`].
//!
//! * [`model`]: the API's types (field names mirror `episodes.proto`; REST bodies are them
//!   in JSON), and [`bounds`]: the bound of every field they carry.
//! * [`manager`]: [`RunManager`], which accepts runs and has a pool of workers ([`worker`])
//!   run their episodes through a [`crate::executor::RunExecutor`], taking them from a fair
//!   queue ([`scheduler`]: round robin across [`submitter::Submitter`]s), stores each as it
//!   ends and resumes unfinished runs on start.
//! * [`grpc`]: the `Episodes` gRPC service over a [`RunManager`], and a router with health and
//!   reflection.
//! * [`rest`]: the same over HTTP/JSON (axum), with server-sent events and `/openapi.json`.

pub mod bounds;
pub mod grpc;
pub mod manager;
pub mod model;
pub mod rest;
pub mod scheduler;
pub mod submitter;
pub mod worker;

pub use manager::{RunManager, RunSettings};
pub use submitter::Submitter;
