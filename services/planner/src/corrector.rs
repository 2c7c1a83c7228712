//! The Adaptive Error Corrector's grid updates and loop detection (paper section 4.1.3).
//!
//! * **BlockCorrect** (after Obstructed): the obstacle that stopped the move lies in the region
//!   the agent's disc would have swept, beyond its current disc. [`mark_failure`] marks that
//!   region's cells as obstacles and makes every cell within the agent radius plus half a cell
//!   diagonal of them not navigable (the same inflation the ground-truth grid uses), keeping
//!   the agent's own cell. The caller then recomputes the affordance map from the current pose
//!   and replans with the finer n_block sampling on the initial segment.
//! * **BeyondCorrect** (after Out-of-Bounds): the move's destination is outside known space;
//!   the cells around it become unknown, and the replan starts by recovering into known
//!   (navigable) space when the agent is not on it.
//! * **Loops**: a failure repeats an earlier one when it has the same action and feedback
//!   within `loop_radius_m`; `loop_repeats` repeats (default 2: the third such failure) make a
//!   loop, reported so that the decision side can avoid the target (the paper's
//!   n_CFE ≥ n_tolerance).

use tpmddn_core::planning::{FailureEvent, LoopDetected, PlannerSettings};
use tpmddn_core::{Action, ActionFeedback, AgentPose};

pub use tpmddn_core::mapped_grid::{Marked, mark_failure};

/// The loop this failure closes, if any: it counts the earlier failures in `history` with the
/// same action and feedback within `settings.loop_radius_m` of `pose`; `settings.loop_repeats`
/// of them (at least 1) make a loop.
pub fn detect_loop(
    pose: &AgentPose,
    action: Action,
    feedback: ActionFeedback,
    history: &[FailureEvent],
    settings: &PlannerSettings,
) -> Option<LoopDetected> {
    let earlier = history
        .iter()
        .filter(|e| {
            e.action == action
                && e.feedback == feedback
                && e.pose.distance_xz(pose.x, pose.z) <= settings.loop_radius_m
        })
        .count() as u32;
    (earlier >= settings.loop_repeats.max(1)).then(|| LoopDetected {
        position: [pose.x, pose.z],
        repeats: earlier + 1,
        detail: format!(
            "{action} failed with {feedback} {} times within {} m of ({:.2}, {:.2})",
            earlier + 1,
            settings.loop_radius_m,
            pose.x,
            pose.z
        ),
    })
}
