//! The planner's integration tests in one binary: the affordance map, planning and correction,
//! the fast policy, and plans on real houses.

mod affordance;
mod houses;
mod planning;
mod policy;
