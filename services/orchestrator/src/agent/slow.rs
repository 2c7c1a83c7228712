//! The slow tempo: a panorama integrated by MASMap, LocateLLM's target (or the MO-DDN-like
//! baseline's nearest candidate), and the planner's actions to the next waypoint.

use std::time::Instant;

use tpmddn_bench::agents::{Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::decision::{
    Exclusion, LocateDecision, LocateRequest, loop_exclusions, merge_exclusions,
};
use tpmddn_core::mapped_grid::{mark_failures, planning_grid_from_mapped};
use tpmddn_core::memory::TargetFeedback;
use tpmddn_core::perception::GridLayer;
use tpmddn_core::planning::{
    NoPathReason, Plan, PlanOutcome, PlanRequest, PlanTarget, PlanningGrid,
};
use tpmddn_core::{Action, AgentPose, ErrorKind};

use super::exploration::{
    explore_goal, failed_explorations, fill_unknown_near, near_failed, reachable_cells,
};
use super::target::{Mode, Target};
use super::{TempoAgent, UNPLANNABLE_FROM_M, Variant, err};
use crate::executor::Tempo;

impl TempoAgent {
    /// Integrates a panorama, refreshes object memory and the planning grid.
    pub(super) async fn perceive(&mut self, sensors: &mut Sensors<'_>) -> Result<(), BenchError> {
        // Over gRPC the panorama goes on to the mapping service as the simulator sent it; the
        // agent decodes it only if a target is in reach in one of its views.
        let panorama = sensors.panorama().await?;
        self.services
            .mapper
            .integrate_panorama(
                &self.log.episode_key,
                sensors.steps,
                &panorama,
                &self.settings.mapping,
            )
            .await
            .map_err(err)?;
        self.panorama = panorama;
        self.objects = self
            .services
            .mapper
            .objects(&self.log.episode_key, &[])
            .await
            .map_err(err)?;
        let grids = self
            .services
            .mapper
            .grids(
                &self.log.episode_key,
                &[GridLayer::Navigable, GridLayer::Obstacle],
            )
            .await
            .map_err(err)?;
        let mut grid = planning_grid_from_mapped(&grids).map_err(err)?;
        if let Some(g) = grid.as_mut() {
            // The floor round the places the agent stood is below its camera's view: unseen
            // but not an obstacle as far as the agent knows (the corrector handles surprises).
            let mut stood: Vec<[f64; 2]> = vec![[sensors.pose.x, sensors.pose.z]];
            stood.extend(self.log.steps.iter().map(|s| [s.pose.x, s.pose.z]));
            if let Some(start) = self.start {
                stood.push([start.x, start.z]);
            }
            fill_unknown_near(g, &stood, self.settings.blind_radius_m);
            // What earlier failures revealed stays marked (the corrector's marks), last.
            mark_failures(g, &self.failures, &self.settings.planner);
        }
        self.grid = grid;
        Ok(())
    }

    /// LocateLLM (or, for the MO-DDN-like baseline, the nearest candidate) picks a target.
    pub(super) async fn choose_target(
        &mut self,
        pose: AgentPose,
        step: u32,
    ) -> Result<Option<Target>, BenchError> {
        let pending = self.log.pending();
        if pending.is_empty() {
            return Ok(None);
        }
        if self.settings.variant == Variant::MoDdnLike {
            return Ok(Some(self.nearest_candidate(pose, &pending)));
        }
        let request = LocateRequest {
            episode_id: self.log.episode_key.clone(),
            reasoner: self.settings.reasoner.clone(),
            context: Some(self.context(pose, step)),
            do_not_select: self.unplannable_from(pose),
        };
        let answer = match self.services.reasoner.locate(request).await {
            Ok(a) => a,
            Err(e) if e.kind == ErrorKind::FailedPrecondition => return Ok(None),
            Err(e) => return Err(err(e)),
        };
        self.log.usage.add(&answer.usage);
        let subtask_index = answer.subtask_index;
        Ok(Some(match answer.decision {
            LocateDecision::Target(t) => {
                let remembered = t
                    .object_id
                    .and_then(|id| self.objects.iter().find(|o| o.object_id == id));
                let bbox = remembered.map(|o| o.bbox_xz);
                let center_y = remembered.map(|o| o.center_y);
                Target {
                    subtask_index,
                    object_class: t.object_class,
                    object_id: t.object_id,
                    position: t.position,
                    bbox,
                    center_y,
                    explore: false,
                    faced: false,
                    via: None,
                }
            }
            LocateDecision::Explore(e) => Target::exploring(
                subtask_index,
                self.explore_position(pose, e.yaw_deg, e.position),
            ),
        }))
    }

    /// The targets no path was found to from within [`UNPLANNABLE_FROM_M`] of `pose`.
    pub(super) fn unplannable_from(&self, pose: AgentPose) -> Vec<Exclusion> {
        self.unplannable
            .iter()
            .filter(|(_, from)| (from[0] - pose.x).hypot(from[1] - pose.z) <= UNPLANNABLE_FROM_M)
            .map(|(e, _)| e.clone())
            .collect()
    }

    /// The nearest remembered object of a pending subtask's candidate types that has not
    /// failed n_tolerance times and is not unplannable from here; else the best frontier
    /// (MO-DDN-like).
    pub(super) fn nearest_candidate(&self, pose: AgentPose, pending: &[u32]) -> Target {
        let excluded = merge_exclusions(
            self.unplannable_from(pose),
            loop_exclusions(&self.log.targets, self.settings.n_tolerance),
        );
        let mut best: Option<(f64, Target)> = None;
        for &k in pending {
            let Some(sub) = self.log.subtasks.get(k as usize) else {
                continue;
            };
            for o in &self.objects {
                if !sub
                    .candidate_types
                    .iter()
                    .any(|t| t.eq_ignore_ascii_case(&o.object_class))
                {
                    continue;
                }
                if excluded
                    .iter()
                    .any(|e| e.excludes(&o.object_class, Some(o.object_id), o.center_xz))
                {
                    continue;
                }
                let d = (o.center_xz[0] - pose.x).hypot(o.center_xz[1] - pose.z);
                if best.as_ref().is_none_or(|(bd, _)| d < *bd) {
                    best = Some((
                        d,
                        Target {
                            subtask_index: k,
                            object_class: o.object_class.clone(),
                            object_id: Some(o.object_id),
                            position: o.center_xz,
                            bbox: Some(o.bbox_xz),
                            center_y: Some(o.center_y),
                            explore: false,
                            faced: false,
                            via: None,
                        },
                    ));
                }
            }
        }
        if let Some((_, t)) = best {
            return t;
        }
        Target::exploring(pending[0], self.explore_position(pose, pose.yaw_deg, None))
    }

    /// Where to explore from `pose` toward heading `yaw_deg`: the best frontier of the map
    /// ([`explore_goal`]), else `fallback`, else 2 m ahead along the heading (world x, z,
    /// metres).
    fn explore_position(
        &self,
        pose: AgentPose,
        yaw_deg: f64,
        fallback: Option<[f64; 2]>,
    ) -> [f64; 2] {
        self.grid
            .as_ref()
            .and_then(|g| explore_goal(g, pose, yaw_deg, &self.log.targets))
            .or(fallback)
            .unwrap_or_else(|| {
                let yaw = yaw_deg.to_radians();
                [pose.x + 2.0 * yaw.sin(), pose.z + 2.0 * yaw.cos()]
            })
    }

    /// One slow-tempo round: perceive, choose a target, plan. Returns the next decision, or
    /// `None` when the agent has nothing left to do.
    pub(super) async fn slow_round(
        &mut self,
        sensors: &mut Sensors<'_>,
    ) -> Result<Option<Decision>, BenchError> {
        let started = Instant::now();
        self.log.stats.slow_rounds += 1;
        self.perceive(sensors).await?;
        let pose = sensors.pose;
        let step = sensors.steps;
        let mut decision = None;
        for _attempt in 0..3 {
            let Some(target) = self.choose_target(pose, step).await? else {
                self.log.stats.slow_s += started.elapsed().as_secs_f64();
                return Ok(None);
            };
            if target.explore
                && near_failed(&failed_explorations(&self.log.targets), target.position)
            {
                // No exploration goal is left but near one that failed (the frontiers all
                // failed and so did the reasoner's own point): look around from another
                // heading instead.
                break;
            }
            let near = target.plan_target().distance_xz(pose.x, pose.z);
            tracing::debug!(
                episode = %self.log.episode_key,
                step,
                subtask = target.subtask_index,
                class = %target.object_class,
                x = target.position[0],
                z = target.position[1],
                distance_m = near,
                "slow tempo target"
            );
            let fast_allowed = !matches!(self.settings.variant, Variant::InstructNavLike);
            if !target.explore && fast_allowed && near <= self.settings.fast_radius_m {
                let view = self.panorama_view(pose, &target)?;
                self.target = Some(target);
                match view {
                    // In reach and in one of the panorama's views already: stop here.
                    Some(frame) => decision = Some(self.stop_at_target(frame, pose, step).await?),
                    None => self.approach(pose),
                }
                break;
            }
            let Some(grid) = self.grid.clone() else {
                self.target = Some(target);
                self.end_target(TargetFeedback::OtherFailure("no map yet".into()), step)
                    .await?;
                continue;
            };
            let request = self.plan_request(pose, target.plan_target(), grid);
            let outcome = self.services.planner.plan(request).await.map_err(err)?;
            self.target = Some(target.clone());
            match outcome {
                PlanOutcome::Plan(plan) if !plan.actions.is_empty() => {
                    self.follow(plan);
                    break;
                }
                PlanOutcome::Plan(_) => {
                    // Already at the goal.
                    if target.explore {
                        // An exploration goal the planner cannot take the agent nearer (its
                        // affordable cells reach no nearer than where the agent stands)
                        // explores nothing: a failure, so that exploration looks elsewhere
                        // (recorded as a success, it was chosen again every round while the
                        // agent turned on the spot: val-0076's last 15 steps).
                        self.end_target(
                            TargetFeedback::OtherFailure(
                                "the exploration goal is as near as the planner goes from here"
                                    .into(),
                            ),
                            step,
                        )
                        .await?;
                        continue;
                    }
                    if fast_allowed {
                        self.approach(pose);
                    } else {
                        decision = Some(self.declare_done(step).await?);
                    }
                    break;
                }
                PlanOutcome::NoPath(n) => {
                    if matches!(
                        n.reason,
                        NoPathReason::NoAffordance | NoPathReason::Unreachable
                    ) && !target.explore
                        && let Some(plan) = self.approach_plan(pose, &target).await?
                    {
                        // No floor known near the object yet, or none joined to the agent's:
                        // head for the known floor reachable nearest it, and look again from there.
                        self.follow(plan);
                        break;
                    }
                    let why = format!("no path: {:?}: {}", n.reason, n.detail);
                    if !target.explore {
                        self.unplannable.push((
                            Exclusion {
                                object_class: target.object_class.clone(),
                                object_id: target.object_id,
                                position: Some(target.position),
                                radius_m: 0.0,
                                failures: 1,
                            },
                            [pose.x, pose.z],
                        ));
                    }
                    self.end_target(TargetFeedback::OtherFailure(why), step)
                        .await?;
                }
            }
        }
        self.log.stats.slow_s += started.elapsed().as_secs_f64();
        if decision.is_some() {
            return Ok(decision);
        }
        if matches!(self.mode, Mode::Idle) {
            // Nothing plannable: look around from another heading.
            return Ok(Some(self.choose(Action::RotateRight, Tempo::Slow)));
        }
        // A plan or the fast tempo is under way: the caller takes its next action.
        Ok(None)
    }

    /// A plan toward the navigable cell of the agent's grid nearest the pursued object, when
    /// that cell is at least a metre from `pose` and the plan has actions (recorded as the
    /// target's `via`); `None` otherwise.
    pub(super) async fn approach_plan(
        &mut self,
        pose: AgentPose,
        target: &Target,
    ) -> Result<Option<Plan>, BenchError> {
        let Some(grid) = self.grid.clone() else {
            return Ok(None);
        };
        let object = target.plan_target();
        let g = grid.geometry;
        let mut nearest: Option<(f64, [f64; 2])> = None;
        for (c, r) in reachable_cells(&grid, pose) {
            let p = g.center_of(c, r);
            let d = object.distance_xz(p[0], p[1]);
            if nearest.is_none_or(|(best, _)| d < best) {
                nearest = Some((d, p));
            }
        }
        let Some((_, via)) = nearest else {
            return Ok(None);
        };
        if (via[0] - pose.x).hypot(via[1] - pose.z) < 1.0 {
            return Ok(None);
        }
        let request = self.plan_request(
            pose,
            PlanTarget {
                position: via,
                object_bbox: None,
                object_class: object.object_class,
            },
            grid,
        );
        match self.services.planner.plan(request).await.map_err(err)? {
            PlanOutcome::Plan(plan) if !plan.actions.is_empty() => {
                if let Some(t) = self.target.as_mut() {
                    t.via = Some(via);
                }
                Ok(Some(plan))
            }
            _ => Ok(None),
        }
    }

    /// The planner request from `pose` to `target` on `grid`, with the agent's settings.
    pub(super) fn plan_request(
        &self,
        pose: AgentPose,
        target: PlanTarget,
        grid: PlanningGrid,
    ) -> PlanRequest {
        PlanRequest {
            episode_id: self.log.episode_key.clone(),
            start: pose,
            target,
            settings: self.settings.planner,
            grid: Some(grid),
            include_affordance: false,
        }
    }

    /// Follows `plan` up to its first waypoint (the next slow round comes there); the
    /// InstructNav-like baseline replans after every action.
    pub(super) fn follow(&mut self, plan: Plan) {
        let until_replan = match self.settings.variant {
            Variant::InstructNavLike => 1,
            _ => plan
                .waypoint_action_ends
                .first()
                .map_or(plan.actions.len(), |&e| (e as usize).max(1)),
        };
        self.mode = Mode::Slow {
            actions: plan.actions,
            cursor: 0,
            until_replan,
        };
    }
}
