//! The simulator over gRPC: [`SimulatorGrpc`] serves any
//! [`Simulator`](tpmddn_core::ports::Simulator) port behind a session guard
//! ([`SimulatorSessions`]: unguessable session tokens, a per-caller cap, idle expiry, ground
//! truth only on a trusted listener), and [`SimulatorClient`] implements the port against a
//! remote server, carrying each session's token for its caller.
//!
//! One file a concern: `sessions` (the session guard), `server` (the adapter and its
//! handlers) and `client`.

mod client;
mod server;
mod sessions;

pub use client::SimulatorClient;
pub use server::{SimulatorGrpc, simulator_service};
pub use sessions::{
    AUTHORIZATION_METADATA, Caller, DEFAULT_MAX_SESSIONS_PER_CALLER, DEFAULT_SESSION_IDLE_TIMEOUT,
    Lease, Listener, MAX_BEARER_TOKEN_BYTES, MAX_SWEEP_PERIOD, MIN_SWEEP_PERIOD,
    SESSION_TOKEN_METADATA, SessionLimits, SimulatorSessions, format_duration,
};
