//! The TP-MDDN wire contract (package `tpmddn.v1`) and its gRPC adapters.
//!
//! * [`v1`]: messages, clients and servers generated from `proto/tpmddn/v1/*.proto` (no
//!   `protoc` needed), and [`FILE_DESCRIPTOR_SET`] for gRPC reflection.
//! * [`convert`]: `From` (domain → wire) and `TryFrom` (wire → domain, validating) conversions
//!   between `tpmddn_core` types and the messages.
//! * [`status`]: the error table between [`tpmddn_core::CoreError`] and [`tonic::Status`].
//! * [`simulator`]: [`SimulatorGrpc`], the server adapter of any
//!   [`tpmddn_core::ports::Simulator`], and [`SimulatorClient`], a client that implements the
//!   same port, so callers run the same code in one process or across machines.
//! * [`run_length`]: the run-length coding of a frame's RGB, instance and depth buffers on the
//!   wire.
//! * [`bank`]: `tpmddn.v1.MemoryBankInfo`, which memory bank a service works on.
//! * [`bounds`]: the bounds of every request of the mapping, decision, planner, policy and
//!   detector services.
//! * [`client`]: [`grpc_endpoint`], the endpoint settings of every client.
//! * [`reference`]: the API reference (`docs/api/`) written from the protos' comments.
//! * [`codec`]: [`codec::ReservingCodec`], prost's codec reserving each message's length.
//! * [`server`]: routers with gRPC health and reflection, and [`serve_simulator`].
//! * [`serving`]: the guards every server sits behind (timeouts, caps on connections and
//!   requests in flight with load shedding, message limits, per-token rate limits) and the
//!   one [`serving::Shutdown`] signal of a process.
//!
//! Every server and client built here accepts messages up to [`MAX_MESSAGE_BYTES`] (a 12-view
//! 300×300 panorama sent raw is about 12 MB, three times tonic's default limit; with RGB,
//! segmentation and depth run-length coded, as this crate's conversions send them, about 3 MB)
//! and HTTP/2 frames up to [`MAX_FRAME_BYTES`].

#![warn(missing_docs)]

pub mod bank;
pub mod bounds;
pub mod client;
pub mod codec;
pub mod convert;
pub mod decision;
pub mod detector;
pub mod mapping;
pub mod planner;
pub mod reference;
pub mod run_length;
pub mod server;
pub mod serving;
pub mod simulator;
pub mod status;

/// Generated code of package `tpmddn.v1`: messages, `*_client` and `*_server` modules.
pub mod v1 {
    #![allow(missing_docs, clippy::all, clippy::pedantic, clippy::nursery)]
    tonic::include_proto!("tpmddn.v1");
}

/// The encoded `google.protobuf.FileDescriptorSet` of `tpmddn.v1` (with its imports and source
/// comments), for gRPC reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/tpmddn_v1_descriptor.bin"));

/// Largest message, in bytes, that servers and clients of this crate encode or decode
/// (64 MiB; tonic's default is 4 MiB).
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024 * 1024;

/// HTTP/2 initial stream window, bytes, of servers and clients of this crate (8 MiB: a
/// panorama streams in without waiting on window updates every megabyte).
pub const STREAM_WINDOW_BYTES: u32 = 8 * 1024 * 1024;

/// HTTP/2 initial connection window, bytes, of servers and clients of this crate (16 MiB).
pub const CONNECTION_WINDOW_BYTES: u32 = 16 * 1024 * 1024;

/// HTTP/2 largest frame, bytes, servers and clients of this crate accept (1 MiB; the
/// protocol's default is 16 KiB, which cuts a panorama into hundreds of frames and syscalls).
pub const MAX_FRAME_BYTES: u32 = 1024 * 1024;

/// Fully-qualified gRPC name of the simulator service (`tpmddn.v1.Simulator`).
pub const SIMULATOR_SERVICE_NAME: &str = v1::simulator_server::SERVICE_NAME;

pub use client::grpc_endpoint;
pub use server::{
    ServeError, grpc_router, grpc_router_with, grpc_server_with, serve_router, serve_router_with,
    serve_simulator, simulator_router,
};
pub use serving::{ServeSettings, Shutdown};
pub use simulator::{SimulatorClient, SimulatorGrpc, simulator_service};
pub use status::{error_from_status, server_status, status_from_error};
