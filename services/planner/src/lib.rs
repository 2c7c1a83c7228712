//! TP-MDDN motion planning: the paper's Dual-Tempo Action Generator below the decision layer
//! (section 4.1.3).
//!
//! * [`affordance`]: the affordance map exactly as the paper defines it, over an exact
//!   Euclidean distance transform ([`edt`], Felzenszwalb–Huttenlocher).
//! * [`search`]: A* (the `pathfinding` crate) over the affordance map toward the best reachable
//!   cells near the target, bounded in expansions, with typed "no path" answers.
//! * [`motion`]: waypoints every n_waypoint move steps and the discrete actions (MoveAhead
//!   0.25 m, Rotate 30°) that reach them, found on the agent's own kinematics.
//! * [`corrector`]: the Adaptive Error Corrector (BlockCorrect, BeyondCorrect, loop detection).
//! * [`planner::AffordancePlanner`]: all of it behind the `Planner` port; [`bank::MappedPlanner`]
//!   reads the episode's grids from MASMap when a request carries none.
//! * [`policy::DetectionPolicy`]: the fast-tempo specialist policy behind the `Policy` port — a
//!   stand-in for the paper's pretrained DDN network, over ground-truth detections.
//!
//! The planner's grid from the simulator's ground truth and the navigation tasks it is
//! evaluated on are `tpmddn_bench::planner_eval`'s; the planning grid from MASMap's grids and
//! the corrector's failure marks are `tpmddn_core::mapped_grid`'s (the agent builds its grid
//! with them too); pictures of plans (like the paper's Figure 2) are drawn by `tpmddn plan eval
//! --pictures`. This crate depends on `tpmddn-core` only.
//!
//! Everything here is synchronous, CPU-only and free of IO. Frames and units: the AI2-THOR
//! world frame (floor x–z, metres; yaw in degrees, 0 faces +z, 90 faces +x).

#![warn(missing_docs)]

pub mod affordance;
pub mod bank;
pub mod corrector;
pub mod edt;
pub mod execute;
pub mod motion;
pub mod planner;
pub mod policy;
pub mod search;

pub use affordance::AffordanceMap;
pub use bank::MappedPlanner;
pub use planner::{AffordancePlanner, CorrectReport, PlanReport, Sampling};
pub use policy::{DetectionPolicy, POLICY_NAME, PolicySettings};
