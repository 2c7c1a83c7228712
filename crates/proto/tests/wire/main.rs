//! The wire contract's integration tests in one binary: conversions both ways, every service's
//! gRPC adapter and client over real servers on 127.0.0.1:0, and the simulator's sessions.

mod conversions;
mod decision_grpc;
mod detector_grpc;
mod grpc;
mod simulator_sessions;
