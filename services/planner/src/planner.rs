//! [`AffordancePlanner`]: the slow-tempo planner of the paper — affordance map, A*, waypoints,
//! actions — and its Adaptive Error Corrector, behind the [`Planner`] port.

use async_trait::async_trait;
use tpmddn_core::planning::{
    CorrectOutcome, CorrectRequest, CorrectResponse, Correction, FailureEvent, GridCell, NoPath,
    NoPathReason, Plan, PlanOutcome, PlanRequest, PlanTarget, Planner, PlannerSettings,
    PlanningGrid,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError};

use crate::affordance::AffordanceMap;
use crate::corrector::{Marked, detect_loop, mark_failure};
use crate::motion::{Tracker, polyline_length, sample_waypoints};
use crate::search::{nearest_navigable, plan_path};

/// How far a start off the navigable cells may be snapped to one in normal planning, metres.
pub const START_SNAP_M: f64 = 0.5;
/// How far the corrector may look for known (navigable) space to recover into, metres.
pub const RECOVERY_SNAP_M: f64 = 2.0;

/// How waypoints are sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampling {
    /// Every n_waypoint move steps (normal operation).
    Normal,
    /// Every n_block move steps for the first `block_segment_waypoints` waypoints, every
    /// n_waypoint after (a corrected plan).
    Corrected,
}

/// A plan with what it was made from, for pictures, evaluation and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanReport {
    /// The plan or why there is none.
    pub outcome: PlanOutcome,
    /// The affordance map planned on (`None` when planning stopped before computing it).
    pub affordance: Option<AffordanceMap>,
    /// The agent's poses along the plan's actions as the planner simulated them (start first).
    pub trajectory: Vec<AgentPose>,
    /// Cells A* expanded.
    pub expansions: u32,
}

impl PlanReport {
    fn no_path(reason: NoPathReason, detail: impl Into<String>) -> Self {
        PlanReport {
            outcome: PlanOutcome::NoPath(NoPath {
                reason,
                detail: detail.into(),
            }),
            affordance: None,
            trajectory: Vec::new(),
            expansions: 0,
        }
    }

    /// The plan, if there is one.
    pub fn plan(&self) -> Option<&Plan> {
        match &self.outcome {
            PlanOutcome::Plan(p) => Some(p),
            PlanOutcome::NoPath(_) => None,
        }
    }

    /// The plan with the agent's poses along its actions as the planner simulated them (start
    /// first, world frame), if there is a plan.
    pub fn into_route(self) -> Option<(Plan, Vec<AgentPose>)> {
        match self.outcome {
            PlanOutcome::Plan(p) => Some((p, self.trajectory)),
            PlanOutcome::NoPath(_) => None,
        }
    }
}

/// A corrector's answer with the plan report behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrectReport {
    /// The answer.
    pub response: CorrectResponse,
    /// The replan's report, when the corrector replanned.
    pub replan: Option<PlanReport>,
    /// What the failure marked on the grid.
    pub marked: Marked,
}

/// The paper's planner over a [`PlanningGrid`]. Stateless: every call gets the grid.
///
/// Synchronous and CPU-only; the [`Planner`] port's async methods call the same code. Without a
/// memory bank, a request without a grid is answered with [`NoPathReason::NoMap`].
#[derive(Debug, Clone, Copy, Default)]
pub struct AffordancePlanner;

fn check_inputs(
    grid: &PlanningGrid,
    pose: &AgentPose,
    target: &PlanTarget,
    settings: &PlannerSettings,
) -> Result<(), CoreError> {
    settings.validate()?;
    target.validate()?;
    if !pose.is_finite() {
        return Err(CoreError::invalid_argument("start pose must be finite"));
    }
    grid.validate()
}

impl AffordancePlanner {
    /// Plans on `grid` from `start` to `target`: the affordance map, A* toward the best
    /// reachable cells near the target, waypoints sampled by `sampling`, and the actions that
    /// follow them. Malformed input is an error; "no path" is an answer.
    pub fn plan_on(
        &self,
        grid: &PlanningGrid,
        start: &AgentPose,
        target: &PlanTarget,
        settings: &PlannerSettings,
        sampling: Sampling,
    ) -> Result<PlanReport, CoreError> {
        check_inputs(grid, start, target, settings)?;
        let g = grid.geometry;
        if g.is_empty() || grid.navigable_count() == 0 {
            return Ok(PlanReport::no_path(
                NoPathReason::NoMap,
                "the grid has no navigable cell",
            ));
        }
        let [x0, z0, x1, z1] = g.bounds_xz();
        let inside = |x: f64, z: f64| x >= x0 && x < x1 && z >= z0 && z < z1;
        let bbox_meets = target
            .object_bbox
            .is_some_and(|b| b[0] < x1 && b[2] >= x0 && b[1] < z1 && b[3] >= z0);
        if !inside(target.position[0], target.position[1]) && !bbox_meets {
            return Ok(PlanReport::no_path(
                NoPathReason::TargetOutsideMap,
                format!(
                    "target ({:.2}, {:.2}) is outside the map x in [{x0:.2}, {x1:.2}), z in [{z0:.2}, {z1:.2})",
                    target.position[0], target.position[1]
                ),
            ));
        }
        let snap = match sampling {
            Sampling::Normal => START_SNAP_M,
            Sampling::Corrected => RECOVERY_SNAP_M,
        };
        let Some(start_cell) = nearest_navigable(grid, start.x, start.z, snap) else {
            return Ok(PlanReport::no_path(
                NoPathReason::StartNotNavigable,
                format!(
                    "no navigable cell within {snap} m of the start ({:.2}, {:.2})",
                    start.x, start.z
                ),
            ));
        };
        let map = AffordanceMap::compute(grid, target, settings.tau_obs_m);
        let mut recovering = false;
        let mut found = plan_path(grid, &map, start_cell, settings);
        if sampling == Sampling::Corrected
            && matches!(&found, Err(n) if n.reason == NoPathReason::Unreachable)
        {
            // The agent may be on a patch its own marks cut off: recover into the nearest
            // navigable space beyond it.
            for cell in recovery_starts(grid, start_cell, start, RECOVERY_SNAP_M) {
                let retry = plan_path(grid, &map, cell, settings);
                if retry.is_ok() {
                    found = retry;
                    recovering = true;
                    break;
                }
            }
        }
        let found = match found {
            Ok(p) => p,
            Err(no_path) => {
                return Ok(PlanReport {
                    outcome: PlanOutcome::NoPath(no_path),
                    affordance: Some(map),
                    trajectory: Vec::new(),
                    expansions: 0,
                });
            }
        };
        let path: Vec<[f64; 2]> = found
            .cells
            .iter()
            .map(|&(c, r)| g.center_of(c, r))
            .collect();
        let step = settings.move_step_m;
        let (normal, fine, fine_count) = (
            f64::from(settings.n_waypoint) * step,
            f64::from(settings.n_block) * step,
            settings.block_segment_waypoints as usize,
        );
        let mut waypoints = sample_waypoints(&path, |k| match sampling {
            Sampling::Corrected if k < fine_count => fine,
            _ => normal,
        });
        let off_start = grid.geometry.cell_of(start.x, start.z) != Some(start_cell);
        let recover_first = recovering || off_start;
        if recover_first && let Some(&first) = path.first() {
            waypoints.insert(0, first);
        }
        let tracker = Tracker {
            grid,
            map: &map,
            move_step_m: step,
            rotate_step_deg: settings.rotate_step_deg,
        };
        let tracked = tracker.follow(*start, &waypoints, recover_first);
        let goal = g.center_of(found.goal.0, found.goal.1);
        let end = tracked.poses.last().copied().unwrap_or(*start);
        if end.distance_xz(goal[0], goal[1]) > 2.0 * step {
            return Ok(PlanReport {
                outcome: PlanOutcome::NoPath(NoPath {
                    reason: NoPathReason::Unreachable,
                    detail: format!(
                        "the agent's discrete moves cannot follow the path: they stop at ({:.2}, {:.2}), {:.2} m from the goal ({:.2}, {:.2})",
                        end.x,
                        end.z,
                        end.distance_xz(goal[0], goal[1]),
                        goal[0],
                        goal[1]
                    ),
                }),
                affordance: Some(map),
                trajectory: tracked.poses,
                expansions: found.expansions,
            });
        }
        let plan = Plan {
            path_length_m: polyline_length(&path),
            path,
            waypoints,
            actions: tracked.actions,
            waypoint_action_ends: tracked.waypoint_action_ends,
            goal,
            affordance: None,
        };
        Ok(PlanReport {
            outcome: PlanOutcome::Plan(plan),
            affordance: Some(map),
            trajectory: tracked.poses,
            expansions: found.expansions,
        })
    }

    /// The Adaptive Error Corrector on a grid the caller keeps: detects a loop, marks what the
    /// failure revealed on `grid` (it stays marked for later plans), recomputes the affordance
    /// map from `pose` and replans with the corrected sampling. A Success feedback is
    /// `InvalidArgument`.
    #[allow(clippy::too_many_arguments)]
    pub fn correct_in_place(
        &self,
        grid: &mut PlanningGrid,
        pose: &AgentPose,
        failed_action: Action,
        feedback: ActionFeedback,
        target: &PlanTarget,
        settings: &PlannerSettings,
        history: &[FailureEvent],
    ) -> Result<CorrectReport, CoreError> {
        check_inputs(grid, pose, target, settings)?;
        let correction = match feedback {
            ActionFeedback::Success => {
                return Err(CoreError::invalid_argument(
                    "feedback is Success: there is nothing to correct",
                ));
            }
            ActionFeedback::Obstructed if settings.block_correct => Correction::BlockCorrect,
            ActionFeedback::OutOfBounds if settings.beyond_correct => Correction::BeyondCorrect,
            _ => {
                return Ok(CorrectReport {
                    response: CorrectResponse {
                        correction: Correction::Disabled,
                        outcome: None,
                    },
                    replan: None,
                    marked: Marked::default(),
                });
            }
        };
        if let Some(found) = detect_loop(pose, failed_action, feedback, history, settings) {
            return Ok(CorrectReport {
                response: CorrectResponse {
                    correction,
                    outcome: Some(CorrectOutcome::Loop(found)),
                },
                replan: None,
                marked: Marked::default(),
            });
        }
        let marked = mark_failure(grid, pose, failed_action, feedback, settings);
        let report = self.plan_on(grid, pose, target, settings, Sampling::Corrected)?;
        let outcome = match &report.outcome {
            PlanOutcome::Plan(p) => CorrectOutcome::Plan(p.clone()),
            PlanOutcome::NoPath(n) => CorrectOutcome::NoPath(n.clone()),
        };
        Ok(CorrectReport {
            response: CorrectResponse {
                correction,
                outcome: Some(outcome),
            },
            replan: Some(report),
            marked,
        })
    }
}

fn no_map() -> NoPath {
    NoPath {
        reason: NoPathReason::NoMap,
        detail: "no grid in the request, and this planner has no memory bank to read the \
                 episode's grids from"
            .into(),
    }
}

#[async_trait]
impl Planner for AffordancePlanner {
    async fn plan(&self, request: PlanRequest) -> Result<PlanOutcome, CoreError> {
        let Some(grid) = request.grid else {
            return Ok(PlanOutcome::NoPath(no_map()));
        };
        let report = self.plan_on(
            &grid,
            &request.start,
            &request.target,
            &request.settings,
            Sampling::Normal,
        )?;
        Ok(match report.outcome {
            PlanOutcome::Plan(mut plan) => {
                if request.include_affordance {
                    plan.affordance = report.affordance.map(|m| m.to_grid());
                }
                PlanOutcome::Plan(plan)
            }
            other => other,
        })
    }

    async fn correct(&self, request: CorrectRequest) -> Result<CorrectResponse, CoreError> {
        let Some(mut grid) = request.grid else {
            if request.feedback == ActionFeedback::Success {
                return Err(CoreError::invalid_argument(
                    "feedback is Success: there is nothing to correct",
                ));
            }
            let correction = match request.feedback {
                ActionFeedback::OutOfBounds => Correction::BeyondCorrect,
                _ => Correction::BlockCorrect,
            };
            return Ok(CorrectResponse {
                correction,
                outcome: Some(CorrectOutcome::NoPath(no_map())),
            });
        };
        let report = self.correct_in_place(
            &mut grid,
            &request.pose,
            request.failed_action,
            request.feedback,
            &request.target,
            &request.settings,
            &request.history,
        )?;
        Ok(report.response)
    }
}

/// Navigable cells within `max_m` of `pose` outside the navigable patch that holds `cell`
/// (when that patch is small), nearest first: where a walled-in agent can recover to.
fn recovery_starts(
    grid: &PlanningGrid,
    cell: (usize, usize),
    pose: &AgentPose,
    max_m: f64,
) -> Vec<(usize, usize)> {
    const PATCH_LIMIT: usize = 4096;
    let g = grid.geometry;
    let mut patch = std::collections::HashSet::new();
    let mut stack = vec![cell];
    patch.insert(cell);
    while let Some((c, r)) = stack.pop() {
        if patch.len() > PATCH_LIMIT {
            return Vec::new();
        }
        for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (nc, nr) = (c as i64 + dc, r as i64 + dr);
            if nc < 0 || nr < 0 {
                continue;
            }
            let n = (nc as usize, nr as usize);
            if grid.get(n.0, n.1) == GridCell::Navigable && patch.insert(n) {
                stack.push(n);
            }
        }
    }
    let reach = (max_m / g.cell_m).ceil() as i64;
    let (pc, pr) = (cell.0 as i64, cell.1 as i64);
    let mut out: Vec<(f64, (usize, usize))> = Vec::new();
    for r in (pr - reach).max(0)..=(pr + reach).min(g.rows as i64 - 1) {
        for c in (pc - reach).max(0)..=(pc + reach).min(g.cols as i64 - 1) {
            let n = (c as usize, r as usize);
            if grid.get(n.0, n.1) != GridCell::Navigable || patch.contains(&n) {
                continue;
            }
            let q = g.center_of(n.0, n.1);
            let d = pose.distance_xz(q[0], q[1]);
            if d <= max_m {
                out.push((d, n));
            }
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Try a few, spread out (neighbouring cells belong to the same patch).
    let mut picked: Vec<(usize, usize)> = Vec::new();
    for (_, n) in out {
        if picked
            .iter()
            .all(|p| p.0.abs_diff(n.0) + p.1.abs_diff(n.1) > 4)
        {
            picked.push(n);
        }
        if picked.len() == 4 {
            break;
        }
    }
    picked
}

/// Whether `grid` is navigable at the floor point (`x`, `z`) metres.
pub fn is_navigable(grid: &PlanningGrid, x: f64, z: f64) -> bool {
    grid.at(x, z) == GridCell::Navigable
}
