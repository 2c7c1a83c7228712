//! Evaluating a motion planner on the simulator's ground truth, for `tpmddn plan eval` and the
//! planner's tests: [`grid`], the planner's grid built from a house's ground truth (the map a
//! perfect MASMap would give), and [`tasks`], navigation tasks drawn from a house (a start
//! pose, an object to reach within ε_dis, whether it is reachable, an obstacle to hide from the
//! planner).
//!
//! Nothing here knows a planner: the choice of an obstacle to hide asks the caller's planner
//! for its route. Frames and units: the AI2-THOR world frame (floor x–z, metres; yaw in
//! degrees about +y).

pub mod grid;
pub mod tasks;

pub use grid::{blocking_object_ids, ground_truth_grid};
pub use tasks::{Task, choose_hidden_obstacle, nearest_object_task, sample_tasks, task_to_object};
