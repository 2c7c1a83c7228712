//! TP-MDDN domain types and ports.
//!
//! Everything here is transport- and storage-free: the service crates implement the ports
//! (traits) listed in [`ports`], and `tpmddn-proto` adapts any implementation to gRPC.
//!
//! Conventions (AI2-THOR's): world frame with y up and the floor in the x–z plane, left-handed
//! like Unity (x right, y up, z forward); lengths in metres; yaw is the rotation about +y in
//! degrees (yaw 0 faces +z, yaw 90 faces +x, `RotateRight` increases yaw); the camera horizon is
//! in degrees, positive looking down.

pub mod action;
pub mod arena;
pub mod body;
pub mod decision;
pub mod error;
pub mod frame;
pub mod leaderboard;
pub mod limits;
pub mod mapped_grid;
pub mod memory;
pub mod panorama;
pub mod perception;
pub mod planning;
pub mod ports;
pub mod pose;
pub mod runs;
pub mod scene;

pub use action::{Action, ActionFeedback};
pub use error::{CoreError, ErrorKind};
pub use frame::{Frame, Intrinsics};
pub use panorama::Panorama;
pub use pose::AgentPose;
pub use scene::{AgentConfig, SceneSource, SessionSpec};
