//! The Arena (`tpmddn.v1.Arena`): outside agents evaluated live on what a robot sees.
//!
//! An evaluation plays dataset episodes through the bench evaluator with a [`remote`] agent
//! that forwards each observation to the caller's stream and waits for its action, so an
//! episode played here scores exactly as `tpmddn eval` and the leaderboard's replay score it.
