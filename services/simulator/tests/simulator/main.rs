//! The simulator's integration tests in one binary: the engine (sessions, kinematics, collision,
//! rendering), the house generator and the house JSON loader.

mod engine;
mod generator;
mod houses;
