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

use tpmddn_core::planning::{
    FailureEvent, GridCell, LoopDetected, PlannerSettings, PlanningGrid, half_diagonal,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose};

/// What [`mark_failure`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Marked {
    /// Cells newly set to [`GridCell::Obstacle`].
    pub obstacle_cells: usize,
    /// Navigable cells that are no longer navigable.
    pub cleared_cells: usize,
}

fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (vx, vz) = (b[0] - a[0], b[1] - a[1]);
    let len2 = vx * vx + vz * vz;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * vx + (p[1] - a[1]) * vz) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * vx).powi(2) + (p[1] - a[1] - t * vz).powi(2)).sqrt()
}

/// Cells (col, row) whose centres lie within `reach_m` of the floor point `p`, clipped to the
/// grid.
fn cells_near(grid: &PlanningGrid, p: [f64; 2], reach_m: f64) -> Vec<(usize, usize)> {
    let g = grid.geometry;
    let lo_c = ((p[0] - reach_m - g.origin_xz[0]) / g.cell_m)
        .floor()
        .max(0.0) as usize;
    let lo_r = ((p[1] - reach_m - g.origin_xz[1]) / g.cell_m)
        .floor()
        .max(0.0) as usize;
    let hi_c = (((p[0] + reach_m - g.origin_xz[0]) / g.cell_m)
        .ceil()
        .max(0.0) as usize)
        .min(g.cols);
    let hi_r = (((p[1] + reach_m - g.origin_xz[1]) / g.cell_m)
        .ceil()
        .max(0.0) as usize)
        .min(g.rows);
    let mut out = Vec::new();
    for r in lo_r..hi_r {
        for c in lo_c..hi_c {
            let q = g.center_of(c, r);
            if ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() <= reach_m {
                out.push((c, r));
            }
        }
    }
    out
}

/// Marks on `grid` what the failure of `action` with `feedback` at `pose` revealed (see the
/// module docs). Only MoveAhead failures change the grid; a failed look changes nothing.
pub fn mark_failure(
    grid: &mut PlanningGrid,
    pose: &AgentPose,
    action: Action,
    feedback: ActionFeedback,
    settings: &PlannerSettings,
) -> Marked {
    let mut marked = Marked::default();
    if action != Action::MoveAhead || feedback == ActionFeedback::Success {
        return marked;
    }
    let g = grid.geometry;
    let h = half_diagonal(g.cell_m);
    let r = settings.agent_radius_m;
    let s = settings.move_step_m;
    let p = [pose.x, pose.z];
    let f = pose.forward_xz();
    let end = [p[0] + f[0] * s, p[1] + f[1] * s];
    let own = g.cell_of(p[0], p[1]);
    match feedback {
        ActionFeedback::Obstructed => {
            // The swept region beyond the agent's disc (kept 2h clear of it so that the
            // inflation below leaves the agent's own cell).
            let inner = r + 2.0 * h;
            let mut blob: Vec<(usize, usize)> = cells_near(grid, end, r + s)
                .into_iter()
                .filter(|&(c, rr)| {
                    let q = g.center_of(c, rr);
                    let (dx, dz) = (q[0] - p[0], q[1] - p[1]);
                    (dx * dx + dz * dz).sqrt() >= inner
                        && dx * f[0] + dz * f[1] > 0.0
                        && distance_to_segment(q, p, end) <= r
                })
                .collect();
            if blob.is_empty()
                && let Some(cell) = g.cell_of(p[0] + f[0] * (r + s), p[1] + f[1] * (r + s))
            {
                blob.push(cell);
            }
            for &(c, rr) in &blob {
                if grid.get(c, rr) != GridCell::Obstacle {
                    if grid.get(c, rr) == GridCell::Navigable {
                        marked.cleared_cells += 1;
                    }
                    grid.set(c, rr, GridCell::Obstacle);
                    marked.obstacle_cells += 1;
                }
            }
            for &(c, rr) in &blob {
                for (cc, r2) in cells_near(grid, g.center_of(c, rr), r + h) {
                    if Some((cc, r2)) != own && grid.get(cc, r2) == GridCell::Navigable {
                        grid.set(cc, r2, GridCell::Unknown);
                        marked.cleared_cells += 1;
                    }
                }
            }
        }
        ActionFeedback::OutOfBounds => {
            for (c, rr) in cells_near(grid, end, 0.5 * s + h) {
                let q = g.center_of(c, rr);
                let ahead = (q[0] - p[0]) * f[0] + (q[1] - p[1]) * f[1] > 0.0;
                if ahead && Some((c, rr)) != own && grid.get(c, rr) == GridCell::Navigable {
                    grid.set(c, rr, GridCell::Unknown);
                    marked.cleared_cells += 1;
                }
            }
        }
        ActionFeedback::Success => {}
    }
    marked
}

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
