//! The robot's body: its size and the sizes of its actions, as AI2-THOR's default agent has
//! them. The simulator's collision world and the planner's fast policy judge what blocks the
//! body with the same constants, and [`AgentConfig::default`](crate::AgentConfig) starts from
//! them.
//!
//! Heights are metres above the floor (world y, AI2-THOR's y up); lengths are metres on the
//! floor plane x–z; angles are degrees (yaw about +y, horizon positive looking down).

/// Radius of the agent's body on the floor plane, metres (a disc about the agent's position).
pub const AGENT_RADIUS_M: f64 = 0.2;

/// Height of the agent's body above the floor, metres: objects whose bottom is above it do
/// not block, and a wall blocks where its openings leave less headroom than this.
pub const AGENT_BODY_HEIGHT_M: f64 = 1.8;

/// Objects whose top is below this height above the floor (rugs, mats) do not block the body,
/// metres.
pub const MIN_BLOCKING_HEIGHT_M: f64 = 0.05;

/// Height of the agent's camera (its eyes) above the floor, metres.
pub const AGENT_EYE_HEIGHT_M: f64 = 1.5;

/// Distance of one MoveAhead on the floor plane, metres.
pub const MOVE_STEP_M: f64 = 0.25;

/// Angle of one RotateLeft/RotateRight about +y, degrees.
pub const ROTATE_STEP_DEG: f64 = 30.0;

/// Angle of one LookUp/LookDown, degrees.
pub const LOOK_STEP_DEG: f64 = 30.0;

/// Lowest horizon the camera tilts to (looking up), degrees.
pub const MIN_HORIZON_DEG: f64 = -30.0;

/// Highest horizon the camera tilts to (looking down), degrees.
pub const MAX_HORIZON_DEG: f64 = 60.0;
