//! AWMSystem's dual-tempo episode loop (paper §4.1), over the ports only, and the baselines
//! that are variations of it.
//!
//! One [`TempoAgent`] drives an episode through the evaluator's [`Sensors`] (frames, pose and
//! each action's feedback: what a robot has) and the services behind [`Services`]:
//!
//! * BreakLLM once: the instruction becomes subtasks, status all false (kept in the memory
//!   bank).
//! * **Slow tempo**, when no plan is under way, a waypoint is reached (every `n_waypoint` move
//!   steps) or a plan fails: a panorama (free, not a step) is integrated by MASMap; LocateLLM
//!   picks the next target object and its (x, z) from object memory and target memory, or
//!   "explore" with a direction; the planner computes the affordance map and A* on MASMap's
//!   grids and the actions to the next waypoints. A failed action goes to the Adaptive Error
//!   Corrector, which replans (BlockCorrect, BeyondCorrect) or reports a loop.
//! * **Fast tempo**, once the plan to an object is spent or the agent is within ε_dis of it:
//!   the specialist policy acts on the current frame (when the map puts the object in reach
//!   but out of view, the agent first tilts its camera toward the object's remembered height);
//!   when it says Done, the agent stops there (the Done is scored) and StatusMLLM judges from
//!   the frame which subtask, if any, was completed and updates the status.
//! * A target already within ε_dis and in one of the slow round's panorama views is stopped
//!   at there (Done, StatusMLLM on that view), without turning to face it first.
//! * An object whose surroundings the map has no floor for yet is approached through the
//!   known floor nearest it (reachable from the agent), and looked at again from there.
//! * The feedback of every target (Success, Obstructed, Out-of-Bounds or another failure) is
//!   recorded in target memory, so LocateLLM avoids a target that failed `n_tolerance` times.
//!
//! [`Variant`] switches parts off to make the ablations and the baselines (see
//! [`crate::method::Method`]). Everything here talks to ports, so the same code runs in one
//! process or against gRPC services.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use async_trait::async_trait;
use nalgebra::Point3;
use tokio::sync::mpsc::UnboundedSender;
use tpmddn_bench::agents::{Agent, AgentTask, Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::decision::{
    BreakRequest, EXPLORE_TARGET, EpisodeContext, Exclusion, LocateDecision, LocateRequest,
    Reasoner, ReasonerSpec, ReasonerUsage, StatusRequest, Subtask, is_failure, loop_exclusions,
    merge_exclusions,
};
use tpmddn_core::memory::{
    MemoryBank, NewEpisode, ObjectMemoryEntry, SubtaskRecord, TargetFeedback, TargetMemoryEntry,
    TrajectoryStep,
};
use tpmddn_core::perception::{GridLayer, Mapper, MappingSettings};
use tpmddn_core::planning::{
    ActRequest, CorrectOutcome, CorrectRequest, Correction, FailureEvent, GridCell, NoPathReason,
    Plan, PlanOutcome, PlanRequest, PlanTarget, Planner, PlannerSettings, PlanningGrid, Policy,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError, ErrorKind, Frame, Panorama};

use crate::executor::{EpisodeEvent, StatusJudgement, StepRecord, Tempo};

/// The services an agent talks to, behind their ports (in process or gRPC clients).
#[derive(Clone)]
pub struct Services {
    /// MASMap.
    pub mapper: Arc<dyn Mapper>,
    /// BreakLLM, LocateLLM and StatusMLLM.
    pub reasoner: Arc<dyn Reasoner>,
    /// Affordance map, A*, waypoints, the Adaptive Error Corrector.
    pub planner: Arc<dyn Planner>,
    /// The fast-tempo specialist policy.
    pub policy: Arc<dyn Policy>,
    /// The memory bank the episode's state lives in (shared with the mapper and the reasoner).
    pub bank: Arc<dyn MemoryBank>,
}

/// Which parts of AWMSystem run: AWMSystem itself, its ablations and the baselines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// AWMSystem (ablations switch the corrector parts in the planner settings, StatusMLLM
    /// with `status_mllm`, the detector with the mapping segmenter).
    Awm,
    /// The reasoner every step: panorama, MASMap, LocateLLM and a new plan each step, its first
    /// action taken; no corrector, no fast policy, no StatusMLLM (a stand-in for InstructNav).
    InstructNavLike,
    /// MASMap and the fast policy without LocateLLM: the nearest remembered object of a pending
    /// subtask's candidate types, else the nearest frontier (a stand-in for MO-DDN).
    MoDdnLike,
    /// The fast policy alone over the instruction's candidate types: no map, no planner, no
    /// StatusMLLM (a stand-in for DDN).
    DdnLike,
}

/// Settings of a [`TempoAgent`]: every constant the paper names, with its values by default.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSettings {
    /// The parts that run.
    pub variant: Variant,
    /// τ_obs, n_waypoint, n_block and the corrector switches.
    pub planner: PlannerSettings,
    /// MASMap's settings (the segmenter among them).
    pub mapping: MappingSettings,
    /// The reasoner backend for the three decision modules.
    pub reasoner: ReasonerSpec,
    /// n_tolerance: consecutive failures of a target before LocateLLM avoids it (2).
    pub n_tolerance: u32,
    /// Whether StatusMLLM judges each Done (off: the pursued subtask is declared done).
    pub status_mllm: bool,
    /// The fast tempo takes over within this planar distance of the target object, metres
    /// (ε_dis, 1.5).
    pub fast_radius_m: f64,
    /// Most fast-tempo actions spent on one target before it is given up (8).
    pub fast_max_steps: u32,
    /// The fast policy's name; empty: the service's default.
    pub policy: String,
    /// Prefix of the memory-bank episode ids (a run id), so runs never collide.
    pub episode_prefix: String,
    /// Seed of the fast policy's exploration.
    pub seed: u64,
    /// Whether AWMSystem stops (Done, StatusMLLM judging the view) when its path passes within
    /// ε_dis of a remembered object of a pending subtask's candidate types (once per object).
    pub stop_in_passing: bool,
    /// Unseen cells within this distance of a place the agent stood are planned through,
    /// metres: a level camera 1.5 m up with a 90° field of view sees the floor only from
    /// 1.5 m away (1.5).
    pub blind_radius_m: f64,
}

impl Default for AgentSettings {
    fn default() -> Self {
        AgentSettings {
            variant: Variant::Awm,
            planner: PlannerSettings::default(),
            mapping: MappingSettings::default(),
            reasoner: ReasonerSpec::default(),
            n_tolerance: tpmddn_core::decision::N_TOLERANCE,
            status_mllm: true,
            fast_radius_m: 1.5,
            fast_max_steps: 8,
            policy: String::new(),
            episode_prefix: String::new(),
            seed: 0,
            stop_in_passing: true,
            blind_radius_m: 1.5,
        }
    }
}

/// The target being pursued.
#[derive(Debug, Clone, PartialEq)]
struct Target {
    subtask_index: u32,
    object_class: String,
    object_id: Option<u64>,
    position: [f64; 2],
    bbox: Option<[f64; 4]>,
    /// Height (world y) of the remembered object's centre, metres.
    center_y: Option<f64>,
    explore: bool,
    /// Whether the slow tempo already turned the agent to face it.
    faced: bool,
    /// The known floor point the current plan heads for instead, when the map has no
    /// navigable cell near the object yet (world x, z, metres).
    via: Option<[f64; 2]>,
}

impl Target {
    /// The rotations that turn an agent at `pose` to face the target (`rotate_step_deg` each),
    /// empty when it is within half a step of facing it.
    fn facing_turns(&self, pose: AgentPose, rotate_step_deg: f64) -> Vec<Action> {
        let (dx, dz) = (self.position[0] - pose.x, self.position[1] - pose.z);
        if dx.hypot(dz) < 0.3 {
            return Vec::new();
        }
        let want = dx.atan2(dz).to_degrees();
        let diff = (want - pose.yaw_deg + 540.0).rem_euclid(360.0) - 180.0;
        let n = (diff / rotate_step_deg).round() as i64;
        let turn = if n > 0 {
            Action::RotateRight
        } else {
            Action::RotateLeft
        };
        vec![turn; n.unsigned_abs() as usize]
    }

    /// The camera tilt (LookUp or LookDown, `tilt_step_deg` each) that brings the remembered
    /// object's centre nearer the middle of the view of a camera `camera_height_m` above the
    /// floor at `pose`, within the camera's tilt range; `None` when the current tilt is already
    /// the nearest to it, or the object's height is unknown.
    fn gaze_action(
        &self,
        pose: AgentPose,
        camera_height_m: f64,
        tilt_step_deg: f64,
    ) -> Option<Action> {
        let height = self.center_y?;
        let planar = (self.position[0] - pose.x)
            .hypot(self.position[1] - pose.z)
            .max(0.1);
        // Horizon is positive looking down.
        let want = -(height - camera_height_m).atan2(planar).to_degrees();
        // The robot's tilt range (AI2-THOR's, -30° to 60°).
        let body = tpmddn_core::scene::AgentConfig::default();
        let want = ((want / tilt_step_deg).round() * tilt_step_deg)
            .clamp(body.min_horizon_deg, body.max_horizon_deg);
        if (want - pose.horizon_deg).abs() < 0.5 * tilt_step_deg {
            None
        } else if want < pose.horizon_deg {
            Some(Action::LookUp)
        } else {
            Some(Action::LookDown)
        }
    }

    fn plan_target(&self) -> PlanTarget {
        PlanTarget {
            position: self.position,
            object_bbox: self.bbox,
            object_class: if self.explore {
                EXPLORE_TARGET.to_string()
            } else {
                self.object_class.clone()
            },
        }
    }
}

/// What the agent is doing.
#[derive(Debug, Clone, PartialEq)]
enum Mode {
    /// Nothing under way: the next act starts a slow tempo.
    Idle,
    /// Following a plan: the actions left, and how many to take before the next slow tempo.
    Slow {
        actions: Vec<Action>,
        cursor: usize,
        until_replan: usize,
    },
    /// The specialist policy, with the actions it spent so far.
    Fast { spent: u32 },
}

/// Counters of one episode, for reports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TempoStats {
    /// Slow-tempo rounds (panorama, map, locate, plan).
    pub slow_rounds: u32,
    /// Actions chosen by the planner.
    pub slow_actions: u32,
    /// Actions chosen by the fast policy.
    pub fast_actions: u32,
    /// Corrector calls.
    pub corrections: u32,
    /// Seconds spent in slow-tempo rounds.
    pub slow_s: f64,
    /// Seconds spent choosing fast-tempo actions.
    pub fast_s: f64,
}

/// AWMSystem's dual-tempo agent (and, by [`Variant`], the baselines built from its parts).
pub struct TempoAgent {
    name: String,
    services: Services,
    settings: AgentSettings,
    events: Option<UnboundedSender<EpisodeEvent>>,
    // Episode state.
    episode_key: String,
    dataset_episode: String,
    repeat: u32,
    instruction: String,
    max_steps: u32,
    subtasks: Vec<Subtask>,
    status: Vec<bool>,
    targets: Vec<TargetMemoryEntry>,
    objects: Vec<ObjectMemoryEntry>,
    grid: Option<PlanningGrid>,
    failures: Vec<FailureEvent>,
    target: Option<Target>,
    mode: Mode,
    last_choice: Option<(Action, Tempo, u32)>,
    steps: Vec<StepRecord>,
    judgements: Vec<StatusJudgement>,
    usage: ReasonerUsage,
    stats: TempoStats,
    ddn_types: Vec<String>,
    start: Option<AgentPose>,
    /// The latest panorama's views (taken where the agent stands during a slow round), decoded
    /// only when looked at.
    panorama: Panorama,
    /// Object-memory ids of the objects the agent has already stopped at.
    stopped_at: Vec<u64>,
    /// Targets no path was found to, with where the agent stood then ((x, z), world frame,
    /// metres): not chosen again from there (the paper's loop rule only looks at the latest
    /// target, so two unplannable targets taken in turn kept the agent turning on the spot).
    unplannable: Vec<(Exclusion, [f64; 2])>,
}

/// A target no path was found to from a point is not chosen again within this distance of
/// it, metres (half a metre: two moves).
const UNPLANNABLE_FROM_M: f64 = 0.5;

fn err(e: CoreError) -> BenchError {
    BenchError::from(e)
}

impl TempoAgent {
    /// An agent named `name` (for reports) over `services` with `settings`.
    pub fn new(name: impl Into<String>, services: Services, settings: AgentSettings) -> Self {
        TempoAgent {
            name: name.into(),
            services,
            settings,
            events: None,
            episode_key: String::new(),
            dataset_episode: String::new(),
            repeat: 0,
            instruction: String::new(),
            max_steps: 0,
            subtasks: Vec::new(),
            status: Vec::new(),
            targets: Vec::new(),
            objects: Vec::new(),
            grid: None,
            failures: Vec::new(),
            target: None,
            mode: Mode::Idle,
            last_choice: None,
            steps: Vec::new(),
            judgements: Vec::new(),
            usage: ReasonerUsage::default(),
            stats: TempoStats::default(),
            ddn_types: Vec::new(),
            start: None,
            panorama: Panorama::default(),
            stopped_at: Vec::new(),
            unplannable: Vec::new(),
        }
    }

    /// Sends progress events of the following episodes to `events`.
    pub fn set_events(&mut self, events: Option<UnboundedSender<EpisodeEvent>>) {
        self.events = events;
    }

    /// The settings.
    pub fn settings(&self) -> &AgentSettings {
        &self.settings
    }

    /// The memory-bank episode id of the current episode.
    pub fn episode_key(&self) -> &str {
        &self.episode_key
    }

    /// BreakLLM's subtasks of the current episode.
    pub fn subtasks(&self) -> &[Subtask] {
        &self.subtasks
    }

    /// Every step of the current episode with its feedback, pose, tempo and subtask (the last
    /// one is seen by [`Agent::finish`]).
    pub fn steps(&self) -> &[StepRecord] {
        &self.steps
    }

    /// The StatusMLLM judgements of the current episode.
    pub fn judgements(&self) -> &[StatusJudgement] {
        &self.judgements
    }

    /// The target memory of the current episode.
    pub fn targets(&self) -> &[TargetMemoryEntry] {
        &self.targets
    }

    /// Reasoner calls and tokens of the current episode.
    pub fn usage(&self) -> &ReasonerUsage {
        &self.usage
    }

    /// Tempo counters of the current episode.
    pub fn stats(&self) -> &TempoStats {
        &self.stats
    }

    fn emit(&self, event: EpisodeEvent) {
        if let Some(tx) = &self.events {
            let _ = tx.send(event);
        }
    }

    fn context(&self, pose: AgentPose, step: u32) -> EpisodeContext {
        EpisodeContext {
            instruction: self.instruction.clone(),
            subtasks: self.subtasks.clone(),
            status: self.status.clone(),
            target_memory: self.targets.clone(),
            object_memory: self.objects.clone(),
            pose: Some(pose),
            step,
            max_steps: self.max_steps,
        }
    }

    fn pending(&self) -> Vec<u32> {
        self.status
            .iter()
            .enumerate()
            .filter(|(_, d)| !**d)
            .map(|(i, _)| i as u32)
            .collect()
    }

    async fn record_target(
        &mut self,
        target: &Target,
        feedback: TargetFeedback,
        step: u32,
    ) -> Result<(), BenchError> {
        let entry = TargetMemoryEntry {
            target_object: if target.explore {
                EXPLORE_TARGET.to_string()
            } else {
                target.object_class.clone()
            },
            object_id: target.object_id,
            position_xz: target.position,
            feedback,
            subtask_index: target.subtask_index,
            step,
        };
        self.services
            .bank
            .record_target(&self.episode_key, entry.clone())
            .await
            .map_err(err)?;
        self.targets.push(entry);
        Ok(())
    }

    /// Ends the current target with `feedback` and goes idle.
    async fn end_target(&mut self, feedback: TargetFeedback, step: u32) -> Result<(), BenchError> {
        if let Some(t) = self.target.take() {
            self.record_target(&t, feedback, step).await?;
        }
        self.mode = Mode::Idle;
        Ok(())
    }

    async fn set_done(&mut self, index: u32, step: u32) -> Result<(), BenchError> {
        if let Some(s) = self.status.get_mut(index as usize) {
            *s = true;
            self.services
                .bank
                .set_subtask_status(&self.episode_key, index, true, step)
                .await
                .map_err(err)?;
        }
        Ok(())
    }

    /// Integrates a panorama, refreshes object memory and the planning grid.
    async fn perceive(&mut self, sensors: &mut Sensors<'_>) -> Result<(), BenchError> {
        // Over gRPC the panorama goes on to the mapping service as the simulator sent it; the
        // agent decodes it only if a target is in reach in one of its views.
        let panorama = sensors.panorama().await?;
        self.services
            .mapper
            .integrate_panorama(
                &self.episode_key,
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
            .objects(&self.episode_key, &[])
            .await
            .map_err(err)?;
        let grids = self
            .services
            .mapper
            .grids(
                &self.episode_key,
                &[GridLayer::Navigable, GridLayer::Obstacle],
            )
            .await
            .map_err(err)?;
        let mut grid = tpmddn_planner::planning_grid_from_mapped(&grids).map_err(err)?;
        if let Some(g) = grid.as_mut() {
            // The floor round the places the agent stood is below its camera's view: unseen
            // but not an obstacle as far as the agent knows (the corrector handles surprises).
            let mut stood: Vec<[f64; 2]> = vec![[sensors.pose.x, sensors.pose.z]];
            stood.extend(self.steps.iter().map(|s| [s.pose.x, s.pose.z]));
            if let Some(start) = self.start {
                stood.push([start.x, start.z]);
            }
            fill_unknown_near(g, &stood, self.settings.blind_radius_m);
            // What earlier failures revealed stays marked (the corrector's marks), last.
            tpmddn_planner::mapped::mark_failures(g, &self.failures, &self.settings.planner);
        }
        self.grid = grid;
        Ok(())
    }

    /// LocateLLM (or, for the MO-DDN-like baseline, the nearest candidate) picks a target.
    async fn choose_target(
        &mut self,
        pose: AgentPose,
        step: u32,
    ) -> Result<Option<Target>, BenchError> {
        let pending = self.pending();
        if pending.is_empty() {
            return Ok(None);
        }
        if self.settings.variant == Variant::MoDdnLike {
            return Ok(Some(self.nearest_candidate(pose, &pending)));
        }
        let request = LocateRequest {
            episode_id: self.episode_key.clone(),
            reasoner: self.settings.reasoner.clone(),
            context: Some(self.context(pose, step)),
            do_not_select: self.unplannable_from(pose),
        };
        let answer = match self.services.reasoner.locate(request).await {
            Ok(a) => a,
            Err(e) if e.kind == ErrorKind::FailedPrecondition => return Ok(None),
            Err(e) => return Err(err(e)),
        };
        self.usage.add(&answer.usage);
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
            LocateDecision::Explore(e) => {
                let position = self
                    .grid
                    .as_ref()
                    .and_then(|g| explore_goal(g, pose, e.yaw_deg, &self.targets))
                    .or(e.position)
                    .unwrap_or_else(|| {
                        let yaw = e.yaw_deg.to_radians();
                        [pose.x + 2.0 * yaw.sin(), pose.z + 2.0 * yaw.cos()]
                    });
                Target {
                    subtask_index,
                    object_class: EXPLORE_TARGET.to_string(),
                    object_id: None,
                    position,
                    bbox: None,
                    center_y: None,
                    explore: true,
                    faced: false,
                    via: None,
                }
            }
        }))
    }

    /// The targets no path was found to from within [`UNPLANNABLE_FROM_M`] of `pose`.
    fn unplannable_from(&self, pose: AgentPose) -> Vec<Exclusion> {
        self.unplannable
            .iter()
            .filter(|(_, from)| (from[0] - pose.x).hypot(from[1] - pose.z) <= UNPLANNABLE_FROM_M)
            .map(|(e, _)| e.clone())
            .collect()
    }

    /// The nearest remembered object of a pending subtask's candidate types that has not
    /// failed n_tolerance times and is not unplannable from here; else the best frontier
    /// (MO-DDN-like).
    fn nearest_candidate(&self, pose: AgentPose, pending: &[u32]) -> Target {
        let excluded = merge_exclusions(
            self.unplannable_from(pose),
            loop_exclusions(&self.targets, self.settings.n_tolerance),
        );
        let mut best: Option<(f64, Target)> = None;
        for &k in pending {
            let Some(sub) = self.subtasks.get(k as usize) else {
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
        let position = self
            .grid
            .as_ref()
            .and_then(|g| explore_goal(g, pose, pose.yaw_deg, &self.targets))
            .unwrap_or_else(|| {
                let yaw = pose.yaw_deg.to_radians();
                [pose.x + 2.0 * yaw.sin(), pose.z + 2.0 * yaw.cos()]
            });
        Target {
            subtask_index: pending[0],
            object_class: EXPLORE_TARGET.to_string(),
            object_id: None,
            position,
            bbox: None,
            center_y: None,
            explore: true,
            faced: false,
            via: None,
        }
    }

    /// Hands over to the fast tempo, after turning to face the target (slow-tempo turns).
    fn approach(&mut self, pose: AgentPose) {
        let turns = match self.target.as_mut() {
            Some(t) if !t.faced => {
                t.faced = true;
                t.facing_turns(pose, self.settings.planner.rotate_step_deg)
            }
            _ => Vec::new(),
        };
        self.mode = if turns.is_empty() {
            Mode::Fast { spent: 0 }
        } else {
            let n = turns.len();
            Mode::Slow {
                actions: turns,
                cursor: 0,
                until_replan: n,
            }
        };
    }

    /// One slow-tempo round: perceive, choose a target, plan. Returns the next decision, or
    /// `None` when the agent has nothing left to do.
    async fn slow_round(
        &mut self,
        sensors: &mut Sensors<'_>,
    ) -> Result<Option<Decision>, BenchError> {
        let started = Instant::now();
        self.stats.slow_rounds += 1;
        self.perceive(sensors).await?;
        let pose = sensors.pose;
        let step = sensors.steps;
        let mut decision = None;
        for _attempt in 0..3 {
            let Some(target) = self.choose_target(pose, step).await? else {
                self.stats.slow_s += started.elapsed().as_secs_f64();
                return Ok(None);
            };
            if target.explore && near_failed(&failed_explorations(&self.targets), target.position) {
                // No exploration goal is left but near one that failed (the frontiers all
                // failed and so did the reasoner's own point): look around from another
                // heading instead.
                break;
            }
            let near = target.plan_target().distance_xz(pose.x, pose.z);
            tracing::debug!(
                episode = %self.episode_key,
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
        self.stats.slow_s += started.elapsed().as_secs_f64();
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
    async fn approach_plan(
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
    fn plan_request(&self, pose: AgentPose, target: PlanTarget, grid: PlanningGrid) -> PlanRequest {
        PlanRequest {
            episode_id: self.episode_key.clone(),
            start: pose,
            target,
            settings: self.settings.planner,
            grid: Some(grid),
            include_affordance: false,
        }
    }

    /// Follows `plan` up to its first waypoint (the next slow round comes there); the
    /// InstructNav-like baseline replans after every action.
    fn follow(&mut self, plan: Plan) {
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

    /// Declares the pursued subtask done without StatusMLLM.
    async fn declare_done(&mut self, step: u32) -> Result<Decision, BenchError> {
        if let Some(t) = self.target.clone() {
            self.set_done(t.subtask_index, step).await?;
        }
        self.end_target(TargetFeedback::Success, step).await?;
        Ok(self.choose(Action::Done, Tempo::Fast))
    }

    fn choose(&mut self, action: Action, tempo: Tempo) -> Decision {
        let subtask = self.target.as_ref().map_or(0, |t| t.subtask_index);
        self.last_choice = Some((action, tempo, subtask));
        match tempo {
            Tempo::Fast => self.stats.fast_actions += 1,
            _ => self.stats.slow_actions += 1,
        }
        // The evaluator credits every pending subtask a Done satisfies (the agent does not
        // name one): the same rule for every method, reference agents included.
        Decision::act(action)
    }

    /// One fast-tempo step: the policy's action, and StatusMLLM on Done.
    async fn fast_step(
        &mut self,
        sensors: &mut Sensors<'_>,
        spent: u32,
    ) -> Result<Option<Decision>, BenchError> {
        let started = Instant::now();
        let step = sensors.steps;
        if spent >= self.settings.fast_max_steps {
            self.end_target(
                TargetFeedback::OtherFailure(
                    "the fast policy did not finish near the target".into(),
                ),
                step,
            )
            .await?;
            self.stats.fast_s += started.elapsed().as_secs_f64();
            return Ok(None);
        }
        let frame = sensors.observe().await?;
        let Some(target) = self.target.clone() else {
            self.mode = Mode::Idle;
            return Ok(None);
        };
        let mut candidates = vec![target.object_class.clone()];
        if let Some(sub) = self.subtasks.get(target.subtask_index as usize) {
            for t in &sub.candidate_types {
                if !candidates.iter().any(|c| c.eq_ignore_ascii_case(t)) {
                    candidates.push(t.clone());
                }
            }
        }
        let text = self
            .subtasks
            .get(target.subtask_index as usize)
            .map(|s| s.text.clone())
            .unwrap_or_default();
        let answer = self
            .services
            .policy
            .act(ActRequest {
                episode_id: self.episode_key.clone(),
                frame: frame.clone(),
                subtask_text: text,
                candidate_types: candidates,
                step,
                policy: self.settings.policy.clone(),
                seed: Some(self.settings.seed),
                success_distance_m: Some(self.settings.fast_radius_m),
            })
            .await
            .map_err(err)?;
        self.stats.fast_s += started.elapsed().as_secs_f64();
        // The agent's own map may already place it within ε_dis of the target, in view.
        let near = self.arrived(sensors.pose, &target);
        let in_view = near
            && visible_types_within(&frame, self.settings.fast_radius_m)
                .iter()
                .any(|t| t.eq_ignore_ascii_case(&target.object_class));
        if near && !in_view {
            // Near it and facing it, but it is out of the view: above or below. Look where
            // the map puts it.
            let camera_height_m = frame.world_from_camera.translation.vector.y;
            if let Some(look) = target.gaze_action(
                sensors.pose,
                camera_height_m,
                self.settings.planner.rotate_step_deg,
            ) {
                self.mode = Mode::Fast { spent: spent + 1 };
                return Ok(Some(self.choose(look, Tempo::Fast)));
            }
        }
        let arrived = in_view;
        if answer.action != Action::Done && !arrived {
            self.mode = Mode::Fast { spent: spent + 1 };
            return Ok(Some(self.choose(answer.action, Tempo::Fast)));
        }
        self.stop_at_target(frame, sensors.pose, step)
            .await
            .map(Some)
    }

    /// The agent has reached the pursued target: Done, and StatusMLLM judges from `frame` (a
    /// view from `pose` with the target in it) which subtask, if any, that completed.
    async fn stop_at_target(
        &mut self,
        frame: Frame,
        pose: AgentPose,
        step: u32,
    ) -> Result<Decision, BenchError> {
        if !self.settings.status_mllm {
            return self.declare_done(step).await;
        }
        // The navigation to the target succeeded; StatusMLLM judges whether it completes a
        // subtask (a reached target that does not stays in memory, so it is not chosen again
        // for that subtask).
        if let Some(t) = self.target.take() {
            if let Some(id) = t.object_id {
                self.stopped_at.push(id);
            }
            self.record_target(&t, TargetFeedback::Success, step)
                .await?;
        }
        self.mode = Mode::Idle;
        self.judge_and_stop(frame, pose, step).await
    }

    /// Done at `pose`, StatusMLLM judging from `frame` which pending subtask, if any, that
    /// completed (the agent stops there whatever its verdict, as the paper's fast tempo does;
    /// the verdict only decides what is still pending).
    async fn judge_and_stop(
        &mut self,
        frame: Frame,
        pose: AgentPose,
        step: u32,
    ) -> Result<Decision, BenchError> {
        let request = StatusRequest {
            episode_id: self.episode_key.clone(),
            reasoner: self.settings.reasoner.clone(),
            context: Some(self.context(pose, step)),
            frame,
            success_distance_m: Some(self.settings.fast_radius_m),
        };
        let judged = self
            .services
            .reasoner
            .update_status(request)
            .await
            .map_err(err)?;
        self.usage.add(&judged.usage);
        let judgement = StatusJudgement {
            step,
            completed_subtask: judged.completed_subtask,
            reason: judged.reason.clone(),
            status: judged.status.clone(),
        };
        self.judgements.push(judgement.clone());
        self.emit(EpisodeEvent::Status {
            episode_id: self.dataset_episode.clone(),
            repeat: self.repeat,
            judgement,
        });
        for k in newly_done(&self.status, judged.completed_subtask, &judged.status) {
            self.set_done(k, step).await?;
        }
        Ok(self.choose(Action::Done, Tempo::Fast))
    }

    /// On a slow-tempo path: when the agent at `pose` is within ε_dis (less a 0.15 m margin)
    /// of a remembered object of a pending subtask's candidate types that it has not stopped at
    /// yet, it stops there (Done, StatusMLLM judging the current view); `None` otherwise. A
    /// judgement that completes the pursued target's subtask ends that target; otherwise the
    /// plan goes on (a Done does not move the agent).
    async fn stop_in_passing(
        &mut self,
        sensors: &Sensors<'_>,
    ) -> Result<Option<Decision>, BenchError> {
        if self.settings.variant != Variant::Awm || !self.settings.stop_in_passing {
            return Ok(None);
        }
        let pose = sensors.pose;
        let reach = self.settings.fast_radius_m - 0.15;
        // The types StatusMLLM can accept: each pending subtask's first candidate.
        let wanted: Vec<&str> = self
            .pending()
            .iter()
            .filter_map(|&i| self.subtasks.get(i as usize))
            .filter_map(|s| s.candidate_types.first().map(String::as_str))
            .collect();
        let Some(object_id) =
            object_in_reach(&self.objects, &wanted, &self.stopped_at, pose, reach)
        else {
            return Ok(None);
        };
        self.stopped_at.push(object_id);
        let frame = sensors.observe().await?;
        let pursued = self.target.as_ref().map(|t| t.subtask_index);
        let decision = self.judge_and_stop(frame, pose, sensors.steps).await?;
        if let Some(k) = pursued
            && self.status.get(k as usize) == Some(&true)
        {
            self.target = None;
            self.mode = Mode::Idle;
        }
        Ok(Some(decision))
    }

    /// The view of the latest panorama (taken at `pose`) that shows `target`'s class within
    /// ε_dis, when the remembered object is within ε_dis less a 0.15 m margin of `pose`; an
    /// error when the panorama's frames do not decode.
    fn panorama_view(&self, pose: AgentPose, target: &Target) -> Result<Option<Frame>, BenchError> {
        if target.explore
            || target.plan_target().distance_xz(pose.x, pose.z) > self.settings.fast_radius_m - 0.15
        {
            return Ok(None);
        }
        Ok(self
            .panorama
            .frames()
            .map_err(err)?
            .iter()
            .find(|f| {
                visible_types_within(f, self.settings.fast_radius_m)
                    .iter()
                    .any(|t| t.eq_ignore_ascii_case(&target.object_class))
            })
            .cloned())
    }

    /// Whether the target's remembered floor box is within ε_dis (less a 0.15 m margin) of
    /// `pose` and within the camera's horizontal field of view (the caller also checks that its
    /// class is in view).
    fn arrived(&self, pose: AgentPose, target: &Target) -> bool {
        if target.explore || target.bbox.is_none() {
            return false;
        }
        let d = target.plan_target().distance_xz(pose.x, pose.z);
        if d > self.settings.fast_radius_m - 0.15 {
            return false;
        }
        let turns = target.facing_turns(pose, self.settings.planner.rotate_step_deg);
        turns.len() <= 1
    }

    /// Handles the outcome of the previous action (trajectory, corrector).
    async fn observe_outcome(&mut self, sensors: &Sensors<'_>) -> Result<(), BenchError> {
        let (Some(last), Some((action, tempo, subtask))) = (&sensors.last, self.last_choice) else {
            return Ok(());
        };
        let record = StepRecord {
            step: sensors.steps,
            action,
            feedback: last.feedback,
            pose: sensors.pose,
            tempo,
            subtask_index: subtask,
        };
        if self.steps.last().is_some_and(|s| s.step == record.step) {
            return Ok(());
        }
        self.steps.push(record);
        self.services
            .bank
            .record_step(
                &self.episode_key,
                TrajectoryStep {
                    step: record.step,
                    action,
                    feedback: last.feedback,
                    pose: sensors.pose,
                },
            )
            .await
            .map_err(err)?;
        self.emit(EpisodeEvent::Step {
            episode_id: self.dataset_episode.clone(),
            repeat: self.repeat,
            step: record,
        });
        if last.feedback == ActionFeedback::Success || tempo != Tempo::Slow {
            return Ok(());
        }
        let Mode::Slow { .. } = self.mode else {
            return Ok(());
        };
        let Some(target) = self.target.clone() else {
            return Ok(());
        };
        let failure = FailureEvent {
            pose: sensors.pose,
            action,
            feedback: last.feedback,
            step: sensors.steps,
        };
        let Some(grid) = self.grid.as_mut() else {
            return Ok(());
        };
        let before = grid.clone();
        if self.settings.planner.block_correct || self.settings.planner.beyond_correct {
            tpmddn_planner::corrector::mark_failure(
                grid,
                &failure.pose,
                failure.action,
                failure.feedback,
                &self.settings.planner,
            );
        }
        let request = CorrectRequest {
            episode_id: self.episode_key.clone(),
            pose: sensors.pose,
            failed_action: action,
            feedback: last.feedback,
            target: target.plan_target(),
            settings: self.settings.planner,
            history: self.failures.clone(),
            grid: Some(before),
        };
        self.failures.push(failure);
        if matches!(self.settings.variant, Variant::InstructNavLike) {
            // No corrector: the next step replans anyway.
            return Ok(());
        }
        self.stats.corrections += 1;
        let response = self.services.planner.correct(request).await.map_err(err)?;
        match (response.correction, response.outcome) {
            (Correction::Disabled, _) | (_, None) => {}
            (_, Some(CorrectOutcome::Plan(plan))) if !plan.actions.is_empty() => {
                let n_block = plan
                    .waypoint_action_ends
                    .get(self.settings.planner.block_segment_waypoints as usize)
                    .or(plan.waypoint_action_ends.last())
                    .map_or(plan.actions.len(), |&e| (e as usize).max(1));
                self.mode = Mode::Slow {
                    actions: plan.actions,
                    cursor: 0,
                    until_replan: n_block,
                };
            }
            (_, Some(CorrectOutcome::Plan(_))) => {
                self.mode = Mode::Idle;
            }
            (_, Some(CorrectOutcome::Loop(l))) => {
                let feedback = TargetFeedback::from(last.feedback);
                tracing::debug!(episode = %self.episode_key, "loop: {}", l.detail);
                self.end_target(feedback, sensors.steps).await?;
            }
            (_, Some(CorrectOutcome::NoPath(n))) => {
                let _ = n;
                self.end_target(TargetFeedback::from(last.feedback), sensors.steps)
                    .await?;
            }
        }
        Ok(())
    }

    /// The DDN-like baseline's step: the policy over the instruction's candidate types.
    async fn ddn_step(
        &mut self,
        sensors: &mut Sensors<'_>,
    ) -> Result<Option<Decision>, BenchError> {
        let started = Instant::now();
        let frame = sensors.observe().await?;
        let answer = self
            .services
            .policy
            .act(ActRequest {
                episode_id: self.episode_key.clone(),
                frame: frame.clone(),
                subtask_text: self.instruction.clone(),
                candidate_types: self.ddn_types.clone(),
                step: sensors.steps,
                policy: self.settings.policy.clone(),
                seed: Some(self.settings.seed),
                success_distance_m: Some(self.settings.fast_radius_m),
            })
            .await
            .map_err(err)?;
        self.stats.fast_s += started.elapsed().as_secs_f64();
        if answer.action == Action::Done {
            // Move on from what was just reached: its types are no longer sought.
            let near = visible_types_within(&frame, self.settings.fast_radius_m);
            self.ddn_types
                .retain(|t| !near.iter().any(|n| n.eq_ignore_ascii_case(t)));
        }
        Ok(Some(self.choose(answer.action, Tempo::Fast)))
    }
}

#[async_trait]
impl Agent for TempoAgent {
    fn name(&self) -> &str {
        &self.name
    }

    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        self.dataset_episode = task.episode.episode_id.clone();
        self.repeat = task.repeat;
        self.episode_key = format!(
            "{}{}#{}",
            self.settings.episode_prefix, task.episode.episode_id, task.repeat
        );
        self.instruction = task.instruction.to_string();
        self.max_steps = task.max_steps;
        self.start = Some(task.start_pose);
        self.panorama = Panorama::default();
        self.stopped_at.clear();
        self.unplannable.clear();
        self.targets.clear();
        self.objects.clear();
        self.grid = None;
        self.failures.clear();
        self.target = None;
        self.mode = Mode::Idle;
        self.last_choice = None;
        self.steps.clear();
        self.judgements.clear();
        self.usage = ReasonerUsage::default();
        self.stats = TempoStats::default();
        let bank = &self.services.bank;
        // A leftover of an interrupted earlier attempt of the same episode is replaced.
        match bank.delete_episode(&self.episode_key).await {
            Ok(()) => {}
            Err(e) if e.kind == ErrorKind::NotFound => {}
            Err(e) => return Err(err(e)),
        }
        bank.create_episode(NewEpisode {
            episode_id: self.episode_key.clone(),
            house_id: task.episode.house.house_id.clone(),
            instruction: self.instruction.clone(),
        })
        .await
        .map_err(err)?;
        let decomposition = self
            .services
            .reasoner
            .decompose(BreakRequest {
                episode_id: self.episode_key.clone(),
                instruction: self.instruction.clone(),
                reasoner: self.settings.reasoner.clone(),
            })
            .await
            .map_err(err)?;
        self.usage.add(&decomposition.usage);
        self.subtasks = decomposition.subtasks;
        self.status = vec![false; self.subtasks.len()];
        bank.set_subtasks(
            &self.episode_key,
            self.subtasks
                .iter()
                .map(|s| SubtaskRecord {
                    index: s.index,
                    text: s.text.clone(),
                    requirement: s.requirement.clone(),
                    preference: s.preference.clone(),
                    candidate_types: s.candidate_types.clone(),
                    done: false,
                    status_step: None,
                })
                .collect(),
        )
        .await
        .map_err(err)?;
        self.ddn_types.clear();
        for s in &self.subtasks {
            for t in &s.candidate_types {
                if !self.ddn_types.iter().any(|d| d.eq_ignore_ascii_case(t)) {
                    self.ddn_types.push(t.clone());
                }
            }
        }
        self.emit(EpisodeEvent::Started {
            episode_id: self.dataset_episode.clone(),
            repeat: self.repeat,
            subtasks: self.subtasks.clone(),
        });
        Ok(())
    }

    async fn finish(&mut self, sensors: &Sensors<'_>) -> Result<(), BenchError> {
        self.observe_outcome(sensors).await
    }

    async fn act(&mut self, sensors: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        self.observe_outcome(sensors).await?;
        if self.settings.variant == Variant::DdnLike {
            return self.ddn_step(sensors).await;
        }
        // A few internal transitions (slow -> fast -> slow) may happen before an action.
        for _ in 0..6 {
            if self.pending().is_empty() {
                return Ok(None);
            }
            match self.mode.clone() {
                Mode::Slow {
                    actions,
                    cursor,
                    until_replan,
                } => {
                    if cursor < actions.len() && until_replan > 0 {
                        if let Some(stop) = self.stop_in_passing(sensors).await? {
                            return Ok(Some(stop));
                        }
                        let action = actions[cursor];
                        self.mode = Mode::Slow {
                            actions,
                            cursor: cursor + 1,
                            until_replan: until_replan - 1,
                        };
                        return Ok(Some(self.choose(action, Tempo::Slow)));
                    }
                    if cursor >= actions.len() {
                        // The plan is spent: at an object the fast tempo takes over.
                        match self.target.clone() {
                            Some(t) if t.explore => {
                                self.end_target(TargetFeedback::Success, sensors.steps)
                                    .await?;
                            }
                            Some(t) if t.via.is_some() => {
                                // Only near the object's floor: look again (a slow round).
                                self.mode = Mode::Idle;
                            }
                            Some(_) if self.settings.variant == Variant::InstructNavLike => {
                                return Ok(Some(self.declare_done(sensors.steps).await?));
                            }
                            Some(_) => {
                                self.approach(sensors.pose);
                                continue;
                            }
                            None => self.mode = Mode::Idle,
                        }
                    }
                    // A waypoint is reached: a new slow-tempo round.
                    match self.slow_round(sensors).await? {
                        Some(d) => return Ok(Some(d)),
                        None if self.pending().is_empty() => return Ok(None),
                        None => continue,
                    }
                }
                Mode::Fast { spent } => match self.fast_step(sensors, spent).await? {
                    Some(d) => return Ok(Some(d)),
                    None => continue,
                },
                Mode::Idle => match self.slow_round(sensors).await? {
                    Some(d) => return Ok(Some(d)),
                    None if self.pending().is_empty() || self.target.is_none() => {
                        if self.pending().is_empty() {
                            return Ok(None);
                        }
                        continue;
                    }
                    None => continue,
                },
            }
        }
        // Undecided after several transitions: look around.
        Ok(Some(self.choose(Action::RotateRight, Tempo::Slow)))
    }
}

/// The subtasks a StatusMLLM judgement completes, in index order: those pending in `status`
/// (the agent's status before the judgement) that the judgement names or its status marks done
/// (one view may satisfy several demands).
fn newly_done(status: &[bool], completed: Option<u32>, judged_status: &[bool]) -> Vec<u32> {
    (0..status.len() as u32)
        .filter(|&k| {
            !status[k as usize]
                && (completed == Some(k) || judged_status.get(k as usize) == Some(&true))
        })
        .collect()
}

/// Marks the unknown cells of `grid` within `radius_m` of any point of `stood` (x, z) as
/// navigable; obstacles stay.
pub fn fill_unknown_near(grid: &mut PlanningGrid, stood: &[[f64; 2]], radius_m: f64) {
    let g = grid.geometry;
    let reach = (radius_m / g.cell_m).ceil() as i64;
    let mut seen_cells = std::collections::HashSet::new();
    for p in stood {
        let Some((c0, r0)) = g.cell_of(p[0], p[1]) else {
            continue;
        };
        if !seen_cells.insert((c0, r0)) {
            continue;
        }
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let (c, r) = (c0 as i64 + dc, r0 as i64 + dr);
                if c < 0 || r < 0 || c >= g.cols as i64 || r >= g.rows as i64 {
                    continue;
                }
                let (c, r) = (c as usize, r as usize);
                let q = g.center_of(c, r);
                if (q[0] - p[0]).hypot(q[1] - p[1]) <= radius_m
                    && grid.get(c, r) == GridCell::Unknown
                {
                    grid.set(c, r, GridCell::Navigable);
                }
            }
        }
    }
}

/// The navigable cell of `grid` under `pose`, (col, row); `None` off the grid or on another
/// cell.
fn navigable_cell_under(grid: &PlanningGrid, pose: AgentPose) -> Option<(usize, usize)> {
    grid.geometry
        .cell_of(pose.x, pose.z)
        .filter(|&(c, r)| grid.get(c, r) == GridCell::Navigable)
}

/// The navigable 8-neighbours of cell (c, r) of `grid`, each with the cost of the step in
/// tenths of a cell (10 to a side neighbour, 14 to a diagonal one).
fn navigable_neighbours(grid: &PlanningGrid, (c, r): (usize, usize)) -> Vec<((usize, usize), u32)> {
    let g = grid.geometry;
    let (c, r) = (c as i64, r as i64);
    (-1..=1)
        .flat_map(|dr| (-1..=1).map(move |dc| (dc, dr)))
        .filter(|&d| d != (0, 0))
        .map(|(dc, dr)| (c + dc, r + dr, if dc != 0 && dr != 0 { 14 } else { 10 }))
        .filter(|&(cc, rr, _)| cc >= 0 && rr >= 0)
        .map(|(cc, rr, w)| ((cc as usize, rr as usize), w))
        .filter(|&((cc, rr), _)| {
            cc < g.cols && rr < g.rows && grid.get(cc, rr) == GridCell::Navigable
        })
        .collect()
}

/// The navigable cells of `grid` joined to the cell under `pose` by navigable cells (8-connected),
/// as (col, row); empty when `pose` is not on a navigable cell.
pub fn reachable_cells(grid: &PlanningGrid, pose: AgentPose) -> Vec<(usize, usize)> {
    let Some(start) = navigable_cell_under(grid, pose) else {
        return Vec::new();
    };
    pathfinding::directed::bfs::bfs_reach(start, |&cell| {
        navigable_neighbours(grid, cell).into_iter().map(|(n, _)| n)
    })
    .collect()
}

/// Path distances (metres, along 8-connected navigable cells, diagonals √2 cells) from the cell
/// under `pose` to every navigable cell joined to it, by (col, row); empty when `pose` is not on
/// a navigable cell.
pub fn path_distances(grid: &PlanningGrid, pose: AgentPose) -> HashMap<(usize, usize), f64> {
    let Some(start) = navigable_cell_under(grid, pose) else {
        return HashMap::new();
    };
    let cell_m = grid.geometry.cell_m;
    let mut out: HashMap<(usize, usize), f64> =
        pathfinding::directed::dijkstra::dijkstra_all(&start, |&cell| {
            navigable_neighbours(grid, cell)
        })
        .into_iter()
        .map(|(cell, (_, cost))| (cell, f64::from(cost) / 10.0 * cell_m))
        .collect();
    out.insert(start, 0.0);
    out
}

/// Fraction of the cells of `grid` within `radius_cells` (a square window) of (col, row) that
/// are unknown, from the summed-area table `unknown_sums` of [`unknown_sums`].
fn unknown_fraction(
    unknown_sums: &[u32],
    cols: usize,
    rows: usize,
    (c, r): (usize, usize),
    radius_cells: usize,
) -> f64 {
    let (c0, r0) = (
        c.saturating_sub(radius_cells),
        r.saturating_sub(radius_cells),
    );
    let (c1, r1) = (
        (c + radius_cells + 1).min(cols),
        (r + radius_cells + 1).min(rows),
    );
    let at = |c: usize, r: usize| unknown_sums[r * (cols + 1) + c];
    let n = at(c1, r1) + at(c0, r0) - at(c0, r1) - at(c1, r0);
    f64::from(n) / ((c1 - c0) * (r1 - r0)) as f64
}

/// The summed-area table of `grid`'s unknown cells: (cols + 1) × (rows + 1), row-major, entry
/// (c, r) counting the unknown cells of columns < c and rows < r.
fn unknown_sums(grid: &PlanningGrid) -> Vec<u32> {
    let g = grid.geometry;
    let w = g.cols + 1;
    let mut sums = vec![0u32; w * (g.rows + 1)];
    for r in 0..g.rows {
        let mut row = 0u32;
        for c in 0..g.cols {
            row += u32::from(grid.get(c, r) == GridCell::Unknown);
            sums[(r + 1) * w + c + 1] = sums[r * w + c + 1] + row;
        }
    }
    sums
}

/// Half the side of the window around a frontier cell in which [`explore_goal`] counts unknown
/// cells, metres.
pub const EXPLORE_GAIN_RADIUS_M: f64 = 1.0;

/// Weight of the unknown fraction around a frontier cell in [`explore_goal`]'s score.
pub const EXPLORE_GAIN_WEIGHT: f64 = 2.0;

/// Weight in [`explore_goal`]'s score of a frontier's alignment with the reasoner's heading (the
/// cosine of the angle between them): a preference, below the unknown space it opens on.
pub const EXPLORE_ALIGN_WEIGHT: f64 = 0.5;

/// Cost in [`explore_goal`]'s scores of each metre between the agent and a candidate cell.
pub const EXPLORE_COST_PER_M: f64 = 0.1;

/// [`explore_goal`] leaves out cells within this distance of an exploration target that
/// failed (no path to it, say), metres.
pub const EXPLORE_FAILED_RADIUS_M: f64 = 1.0;

/// Where the exploration targets in `targets` that failed lay (world x, z, metres). Unlike an
/// unplannable object, which may be reached from elsewhere, a failed exploration goal is left
/// out from anywhere: another frontier serves as well (in test-0004 the same unplannable
/// frontier was chosen thirty times, the agent turning on the spot between).
fn failed_explorations(targets: &[TargetMemoryEntry]) -> Vec<[f64; 2]> {
    targets
        .iter()
        .filter(|t| t.target_object == EXPLORE_TARGET && is_failure(&t.feedback))
        .map(|t| t.position_xz)
        .collect()
}

/// Whether `p` lies within [`EXPLORE_FAILED_RADIUS_M`] of one of `failed` (world x, z, metres).
fn near_failed(failed: &[[f64; 2]], p: [f64; 2]) -> bool {
    failed
        .iter()
        .any(|f| (f[0] - p[0]).hypot(f[1] - p[1]) < EXPLORE_FAILED_RADIUS_M)
}

/// The best frontier cell (navigable, next to unknown) to explore towards heading `yaw_deg`
/// from `pose`: aligned with the heading, opening on much unknown space (within
/// [`EXPLORE_GAIN_RADIUS_M`]), near, and away from earlier exploration targets (and not near
/// one that failed: [`EXPLORE_FAILED_RADIUS_M`]). Frontiers are
/// judged by their path over known floor from the agent's cell (at least 1 m; those not joined
/// to it are left out); with none, the least visited reachable cell ([`least_visited_cell`]).
/// Only when the agent does not stand on a navigable cell (no path from it is known) is every
/// frontier 1–8 m away in a straight line a candidate. World (x, z), metres; `None` when there
/// is none of these.
pub fn explore_goal(
    grid: &PlanningGrid,
    pose: AgentPose,
    yaw_deg: f64,
    targets: &[TargetMemoryEntry],
) -> Option<[f64; 2]> {
    let paths = path_distances(grid, pose);
    let failed = failed_explorations(targets);
    if paths.is_empty() {
        return best_frontier(grid, pose, yaw_deg, targets, &failed, |_, straight| {
            Some(straight).filter(|d| (1.0..=8.0).contains(d))
        });
    }
    best_frontier(grid, pose, yaw_deg, targets, &failed, |cell, _| {
        paths.get(&cell).copied().filter(|&d| d >= 1.0)
    })
    .or_else(|| least_visited_cell(grid, pose, yaw_deg, targets, &failed, &paths))
}

/// With no frontier left (the reachable floor all known): the reachable cell 1–4 m of path
/// away that lies farthest from every target the agent has pursued (up to 3 m counted),
/// preferring the heading `yaw_deg`, to look again from somewhere new, and not near a `failed`
/// exploration target ([`failed_explorations`]). World (x, z), metres.
fn least_visited_cell(
    grid: &PlanningGrid,
    pose: AgentPose,
    yaw_deg: f64,
    targets: &[TargetMemoryEntry],
    failed: &[[f64; 2]],
    paths: &HashMap<(usize, usize), f64>,
) -> Option<[f64; 2]> {
    let g = grid.geometry;
    let dir = AgentPose { yaw_deg, ..pose }.forward_xz();
    paths
        .iter()
        .filter(|&(&(c, r), &d)| {
            (1.0..=4.0).contains(&d) && !near_failed(failed, g.center_of(c, r))
        })
        .map(|(&(c, r), &d)| {
            let p = g.center_of(c, r);
            let align = alignment(dir, pose, p);
            let away = targets
                .iter()
                .map(|t| (t.position_xz[0] - p[0]).hypot(t.position_xz[1] - p[1]))
                .fold(3.0f64, f64::min);
            (
                away + EXPLORE_ALIGN_WEIGHT * align - EXPLORE_COST_PER_M * d,
                p,
            )
        })
        .max_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(b.1[0].total_cmp(&a.1[0]))
                .then(b.1[1].total_cmp(&a.1[1]))
        })
        .map(|(_, p)| p)
}

/// The cosine of the angle between the heading `dir` (unit, x–z) and the direction from `pose`
/// to `p` (world x, z, metres); 0 when `p` is at the pose.
fn alignment(dir: [f64; 2], pose: AgentPose, p: [f64; 2]) -> f64 {
    let (dx, dz) = (p[0] - pose.x, p[1] - pose.z);
    (dx * dir[0] + dz * dir[1]) / dx.hypot(dz).max(1e-9)
}

/// The frontier cell of `grid` with the best exploration score, `distance(cell, straight-line
/// metres)` giving each cell's distance in metres or `None` to leave it out; cells near a
/// `failed` exploration target ([`failed_explorations`]) are left out too.
fn best_frontier(
    grid: &PlanningGrid,
    pose: AgentPose,
    yaw_deg: f64,
    targets: &[TargetMemoryEntry],
    failed: &[[f64; 2]],
    distance: impl Fn((usize, usize), f64) -> Option<f64>,
) -> Option<[f64; 2]> {
    let g = grid.geometry;
    let dir = AgentPose { yaw_deg, ..pose }.forward_xz();
    let sums = unknown_sums(grid);
    let radius_cells = (EXPLORE_GAIN_RADIUS_M / g.cell_m).round().max(1.0) as usize;
    let mut best: Option<(f64, [f64; 2])> = None;
    for r in 1..g.rows.saturating_sub(1) {
        for c in 1..g.cols.saturating_sub(1) {
            if grid.get(c, r) != GridCell::Navigable {
                continue;
            }
            let frontier = [(c - 1, r), (c + 1, r), (c, r - 1), (c, r + 1)]
                .iter()
                .any(|&(cc, rr)| grid.get(cc, rr) == GridCell::Unknown);
            if !frontier {
                continue;
            }
            let p = g.center_of(c, r);
            let (dx, dz) = (p[0] - pose.x, p[1] - pose.z);
            let straight = dx.hypot(dz);
            if straight < 1e-9 {
                continue;
            }
            let Some(d) = distance((c, r), straight) else {
                continue;
            };
            if near_failed(failed, p) {
                continue;
            }
            let align = alignment(dir, pose, p);
            let gain = unknown_fraction(&sums, g.cols, g.rows, (c, r), radius_cells);
            let visited = targets
                .iter()
                .filter(|t| t.target_object == EXPLORE_TARGET)
                .any(|t| (t.position_xz[0] - p[0]).hypot(t.position_xz[1] - p[1]) < 1.0);
            let score = EXPLORE_ALIGN_WEIGHT * align + EXPLORE_GAIN_WEIGHT * gain
                - EXPLORE_COST_PER_M * d
                - if visited { 5.0 } else { 0.0 };
            if best.as_ref().is_none_or(|(s, _)| score > *s) {
                best = Some((score, p));
            }
        }
    }
    best.map(|(_, p)| p)
}

/// The id of the remembered object nearest `pose` whose class is one of `wanted` (ASCII
/// case-insensitive), whose floor box is within `reach_m` metres of `pose`, and which is not in
/// `stopped_at`; `None` when there is none.
fn object_in_reach(
    objects: &[ObjectMemoryEntry],
    wanted: &[&str],
    stopped_at: &[u64],
    pose: AgentPose,
    reach_m: f64,
) -> Option<u64> {
    objects
        .iter()
        .filter(|o| {
            !stopped_at.contains(&o.object_id)
                && wanted
                    .iter()
                    .any(|t| t.eq_ignore_ascii_case(&o.object_class))
        })
        .map(|o| (o.distance_xz(pose.x, pose.z), o.object_id))
        .filter(|(d, _)| *d <= reach_m)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, id)| id)
}

/// The object types of `frame`'s segmentation with a visible point within `max_m` metres
/// (planar) of the agent.
pub fn visible_types_within(frame: &Frame, max_m: f64) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let pose = frame.agent_pose;
    let w = frame.width as usize;
    for (i, (&d, &id)) in frame.depth_m.iter().zip(&frame.instance).enumerate() {
        if id == 0 || d <= 0.0 {
            continue;
        }
        let Some(t) = frame.instance_types.get(&id) else {
            continue;
        };
        if out.contains(t) {
            continue;
        }
        let cam = frame
            .intrinsics
            .unproject((i % w) as u32, (i / w) as u32, f64::from(d));
        let p = frame.world_from_camera * Point3::new(cam[0], cam[1], cam[2]);
        if (p.x - pose.x).hypot(p.z - pose.z) <= max_m {
            out.push(t.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use tpmddn_core::planning::GridGeometry;

    fn target_at(position: [f64; 2], center_y: Option<f64>) -> Target {
        Target {
            subtask_index: 0,
            object_class: "Pot".into(),
            object_id: Some(1),
            position,
            bbox: None,
            center_y,
            explore: false,
            faced: true,
            via: None,
        }
    }

    #[test]
    fn a_judgement_completes_every_pending_subtask_it_names_or_marks_done() {
        // Subtask 2 named, 1 marked too, 0 done before (marked again): 1 and 2.
        assert_eq!(
            newly_done(&[true, false, false], Some(2), &[true, true, true]),
            vec![1, 2]
        );
        // Named without its status marked (a backend's slip): still completed.
        assert_eq!(
            newly_done(&[false, false], Some(0), &[false, false]),
            vec![0]
        );
        // Nothing named, one marked.
        assert_eq!(newly_done(&[false, false], None, &[false, true]), vec![1]);
        // Named but already done, or out of range: nothing.
        assert!(newly_done(&[true, false], Some(0), &[true, false]).is_empty());
        assert!(newly_done(&[false], Some(3), &[false]).is_empty());
    }

    #[test]
    fn a_stop_in_passing_picks_the_nearest_wanted_object_not_stopped_at_yet() {
        let pose = AgentPose::new(0.0, 0.0, 0.0);
        let objects = [
            // A sofa whose near end is 1.2 m away (its centre is 2.2 m away).
            ObjectMemoryEntry::seen_once(1, "Sofa", [1.2, -1.0, 3.2, 1.0], 0.5),
            // An armchair 0.8 m away, and another 1.6 m away (out of reach).
            ObjectMemoryEntry::seen_once(2, "ArmChair", [0.0, 0.8, 0.5, 1.3], 0.5),
            ObjectMemoryEntry::seen_once(3, "ArmChair", [-2.1, -0.3, -1.6, 0.3], 0.5),
            // A television 0.5 m away, not wanted.
            ObjectMemoryEntry::seen_once(4, "Television", [-0.5, -0.9, 0.5, -0.5], 0.5),
        ];
        let wanted = ["sofa", "ArmChair"];
        assert_eq!(object_in_reach(&objects, &wanted, &[], pose, 1.35), Some(2));
        assert_eq!(
            object_in_reach(&objects, &wanted, &[2], pose, 1.35),
            Some(1)
        );
        assert_eq!(
            object_in_reach(&objects, &wanted, &[1, 2], pose, 1.35),
            None
        );
        assert_eq!(object_in_reach(&objects, &wanted, &[2], pose, 1.0), None);
        assert_eq!(
            object_in_reach(&objects, &["Television"], &[], pose, 0.4),
            None
        );
    }

    #[test]
    fn the_agent_looks_toward_the_remembered_height_of_its_target() {
        let pose = AgentPose::new(0.0, 0.0, 0.0);
        // A pot on a high shelf 0.7 m ahead (2.33 m up) is 52° above a level camera 1.5 m up,
        // out of its 45° half field of view: look up (one step of 30°, the most allowed).
        let high = target_at([0.0, 0.7], Some(2.33));
        assert_eq!(high.gaze_action(pose, 1.5, 30.0), Some(Action::LookUp));
        let looking_up = AgentPose {
            horizon_deg: -30.0,
            ..pose
        };
        assert_eq!(high.gaze_action(looking_up, 1.5, 30.0), None);
        // A cup on a low table 0.8 m ahead (0.45 m up) is 53° below: look down twice.
        let low = target_at([0.0, 0.8], Some(0.45));
        assert_eq!(low.gaze_action(pose, 1.5, 30.0), Some(Action::LookDown));
        let down_once = AgentPose {
            horizon_deg: 30.0,
            ..pose
        };
        assert_eq!(
            low.gaze_action(down_once, 1.5, 30.0),
            Some(Action::LookDown)
        );
        // At eye height, or with no remembered height: nothing to do.
        assert_eq!(
            target_at([0.0, 1.0], Some(1.4)).gaze_action(pose, 1.5, 30.0),
            None
        );
        assert_eq!(
            target_at([0.0, 1.0], None).gaze_action(pose, 1.5, 30.0),
            None
        );
    }

    #[test]
    fn reachable_cells_stop_at_obstacles_and_unknown_cells() {
        // 5 × 3 cells of 0.5 m: a navigable left patch, a wall column, a navigable right patch.
        let geometry = GridGeometry {
            origin_xz: [0.0, 0.0],
            cell_m: 0.5,
            cols: 5,
            rows: 3,
        };
        let mut grid = PlanningGrid::filled(geometry, GridCell::Navigable).unwrap();
        for r in 0..3 {
            grid.set(2, r, GridCell::Obstacle);
        }
        grid.set(0, 2, GridCell::Unknown);
        let left = reachable_cells(&grid, AgentPose::new(0.25, 0.25, 0.0));
        assert_eq!(left.len(), 5, "{left:?}");
        assert!(left.iter().all(|&(c, _)| c < 2));
        assert!(!left.contains(&(0, 2)));
        let right = reachable_cells(&grid, AgentPose::new(2.25, 1.25, 0.0));
        assert_eq!(right.len(), 6);
        assert!(right.iter().all(|&(c, _)| c > 2));
        // Standing on the wall or off the grid: nothing.
        assert!(reachable_cells(&grid, AgentPose::new(1.25, 0.25, 0.0)).is_empty());
        assert!(reachable_cells(&grid, AgentPose::new(-1.0, 0.25, 0.0)).is_empty());
    }

    /// A grid of 0.1 m cells, `cols` × `rows`, every cell `fill`.
    fn grid_of(cols: usize, rows: usize, fill: GridCell) -> PlanningGrid {
        let geometry = GridGeometry {
            origin_xz: [0.0, 0.0],
            cell_m: 0.1,
            cols,
            rows,
        };
        PlanningGrid::filled(geometry, fill).unwrap()
    }

    #[test]
    fn path_distances_go_around_walls() {
        // 30 × 10 cells; a wall at column 10 open only in row 9.
        let mut grid = grid_of(30, 10, GridCell::Navigable);
        for r in 0..9 {
            grid.set(10, r, GridCell::Obstacle);
        }
        let d = path_distances(&grid, AgentPose::new(0.55, 0.05, 0.0));
        // Straight along row 0 to (4, 0): 0.1 m a cell.
        assert!((d[&(9, 0)] - 0.4).abs() < 1e-9, "{}", d[&(9, 0)]);
        // Across the wall: up 9 rows (4 diagonal steps and 5 straight ones) and back down.
        let across = d[&(11, 0)];
        assert!(across > 1.5 && across < 2.5, "{across}");
        assert!(!d.contains_key(&(10, 0)));
        assert_eq!(d.len(), 30 * 10 - 9);
        assert!(path_distances(&grid, AgentPose::new(1.05, 0.05, 0.0)).is_empty());
    }

    #[test]
    fn exploration_heads_for_a_reachable_frontier_opening_on_unknown_space() {
        // 60 × 40 cells of 0.1 m, all known floor; the agent at (1.0, 2.0) heading +x.
        let agent = AgentPose::new(1.0, 2.0, 90.0);
        let mut grid = grid_of(60, 40, GridCell::Navigable);
        // A single unknown cell straight ahead, 3 m away (a pocket behind furniture), and a
        // large unknown region off to the side (rows 0..8, x beyond 3 m): without the unknown
        // space counted, the pocket's frontier is the better aligned and nearer.
        grid.set(40, 20, GridCell::Unknown);
        for r in 0..8 {
            for c in 30..60 {
                grid.set(c, r, GridCell::Unknown);
            }
        }
        let goal = explore_goal(&grid, agent, 90.0, &[]).unwrap();
        assert!(goal[1] < 1.0 && goal[0] > 3.0, "{goal:?}");

        // Walled off at x = 2.5 m: nothing beyond is reachable, so a frontier on the agent's
        // side is chosen although it lies behind the agent.
        for r in 0..40 {
            grid.set(25, r, GridCell::Obstacle);
        }
        for r in 15..25 {
            grid.set(0, r, GridCell::Unknown);
        }
        let goal = explore_goal(&grid, agent, 90.0, &[]).unwrap();
        assert!(goal[0] < 0.5, "{goal:?}");

        // Every cell known: a reachable cell 1–4 m of path away at least 3 m from the target
        // pursued 1 m ahead (so past it, ahead being preferred).
        let known = grid_of(60, 40, GridCell::Navigable);
        let pursued = TargetMemoryEntry {
            target_object: "Sofa".into(),
            object_id: Some(1),
            position_xz: [2.0, 2.0],
            feedback: TargetFeedback::Success,
            subtask_index: 0,
            step: 3,
        };
        let goal = explore_goal(&known, agent, 90.0, std::slice::from_ref(&pursued)).unwrap();
        let from_agent = (goal[0] - agent.x).hypot(goal[1] - agent.z);
        let from_pursued = (goal[0] - 2.0).hypot(goal[1] - 2.0);
        assert!((0.9..=4.1).contains(&from_agent), "{goal:?}");
        assert!(from_pursued >= 3.0, "{goal:?}");
        // Standing off the known floor (no path from there is known): frontiers by straight
        // line, 1–8 m away.
        let mut off = grid_of(60, 40, GridCell::Navigable);
        off.set(10, 20, GridCell::Obstacle);
        for r in 0..40 {
            off.set(45, r, GridCell::Unknown);
        }
        let goal = explore_goal(&off, agent, 90.0, &[]).unwrap();
        assert!(
            (goal[0] - 4.45).abs() < 0.11 || (goal[0] - 4.65).abs() < 0.11,
            "{goal:?}"
        );
        // No navigable cell at all: none.
        let unknown = grid_of(60, 40, GridCell::Unknown);
        assert_eq!(explore_goal(&unknown, agent, 90.0, &[]), None);
    }

    #[test]
    fn exploration_does_not_choose_again_where_it_failed() {
        // 60 × 40 cells of 0.1 m, known floor; unknown beyond x = 5 m and a small unknown
        // pocket at (3.0, 0.5). The agent at (1.0, 2.0) heading +x.
        let agent = AgentPose::new(1.0, 2.0, 90.0);
        let mut grid = grid_of(60, 40, GridCell::Navigable);
        for r in 0..40 {
            for c in 50..60 {
                grid.set(c, r, GridCell::Unknown);
            }
        }
        grid.set(30, 5, GridCell::Unknown);
        let first = explore_goal(&grid, agent, 90.0, &[]).unwrap();
        assert!(first[0] > 4.8, "{first:?}");
        let failed = |p: [f64; 2]| TargetMemoryEntry {
            target_object: EXPLORE_TARGET.into(),
            object_id: None,
            position_xz: p,
            feedback: TargetFeedback::OtherFailure("no path: NoAffordance".into()),
            subtask_index: 0,
            step: 7,
        };
        // That frontier failed: the next is at least a metre from it.
        let memory = vec![failed(first)];
        let second = explore_goal(&grid, agent, 90.0, &memory).unwrap();
        let apart = (second[0] - first[0]).hypot(second[1] - first[1]);
        assert!(
            apart >= EXPLORE_FAILED_RADIUS_M,
            "{first:?} then {second:?}"
        );
        // A reached exploration target only lowers a frontier's score; a failed one rules out
        // every frontier near it: with the whole unknown band failed, the pocket is chosen.
        let band: Vec<TargetMemoryEntry> = (0..40)
            .step_by(5)
            .map(|r| failed([4.95, r as f64 * 0.1 + 0.05]))
            .collect();
        let third = explore_goal(&grid, agent, 90.0, &band).unwrap();
        assert!((third[0] - 3.05).abs() < 0.2 && third[1] < 0.8, "{third:?}");
        // Every frontier failed: the least visited reachable cell, away from the failures.
        let mut all = band.clone();
        all.push(failed([3.05, 0.55]));
        let fourth = explore_goal(&grid, agent, 90.0, &all).unwrap();
        assert!(all.iter().all(|t| {
            (t.position_xz[0] - fourth[0]).hypot(t.position_xz[1] - fourth[1])
                >= EXPLORE_FAILED_RADIUS_M
        }));
    }
}
