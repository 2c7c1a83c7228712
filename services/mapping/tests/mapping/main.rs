//! MASMap's integration tests in one binary: the mapping service over real gRPC servers, an
//! external detector through the Detector contract, and the map against the simulator's ground
//! truth; `support` makes the simulator houses and mappers they share.

mod detector_grpc;
mod ground_truth;
mod grpc;
mod support;
