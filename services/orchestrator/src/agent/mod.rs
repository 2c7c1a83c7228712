//! AWMSystem's dual-tempo episode loop (paper §4.1), over the ports only, and the baselines
//! that are variations of it.
//!
//! One [`TempoAgent`] drives an episode through the evaluator's [`Sensors`](tpmddn_bench::agents::Sensors) (frames, pose and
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
//!
//! One file a concern, each adding its `impl` block to [`TempoAgent`]:
//!
//! * `settings`: [`AgentSettings`] and [`Variant`];
//! * `target`: the pursued target and the agent's mode (idle, following a plan, fast tempo);
//! * `machine`: the [`Agent`] impl, `act` as a state machine over the mode;
//! * `slow`: the slow tempo (perceive, LocateLLM, plan);
//! * `fast`: the fast tempo (the policy, stopping at a target, StatusMLLM);
//! * `correction`: each action's outcome, the trajectory and the Adaptive Error Corrector;
//! * `episode`: [`EpisodeLog`], what an agent keeps of its episode and leaves behind;
//! * `ddn`: the DDN-like baseline, its own agent ([`DdnAgent`]);
//! * [`exploration`]: the pure grid and frontier algorithms.

mod correction;
mod ddn;
mod episode;
pub mod exploration;
mod fast;
mod machine;
mod settings;
mod slow;
mod target;

use std::sync::Arc;

use tokio::sync::mpsc::UnboundedSender;
use tpmddn_bench::agents::Agent;
use tpmddn_bench::error::BenchError;
use tpmddn_core::decision::{EXPLORE_TARGET, EpisodeContext, Exclusion, Reasoner};
use tpmddn_core::memory::{MemoryBank, ObjectMemoryEntry, TargetFeedback, TargetMemoryEntry};
use tpmddn_core::perception::Mapper;
use tpmddn_core::planning::{FailureEvent, Planner, PlanningGrid, Policy};
use tpmddn_core::{AgentPose, CoreError, Panorama};

use crate::executor::EpisodeEvent;

pub use ddn::DdnAgent;
pub use episode::EpisodeLog;
pub use settings::{AgentSettings, Variant};
use target::{Mode, Target};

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

/// An agent of the orchestrator's methods: an [`Agent`] that keeps a log of its episode for
/// the report and sends progress events.
pub trait LoggedAgent: Agent {
    /// What the agent keeps of the current episode.
    fn log(&self) -> &EpisodeLog;
    /// Sends progress events of the following episodes to `events`.
    fn set_events(&mut self, events: Option<UnboundedSender<EpisodeEvent>>);
}

/// The agent that runs `settings.variant`, named `name` (for reports): the DDN-like baseline's
/// own agent, or the dual-tempo [`TempoAgent`] with the parts the variant keeps.
pub fn method_agent(
    name: impl Into<String>,
    services: Services,
    settings: AgentSettings,
) -> Box<dyn LoggedAgent> {
    match settings.variant {
        Variant::DdnLike => Box::new(DdnAgent::new(name, services, settings)),
        _ => Box::new(TempoAgent::new(name, services, settings)),
    }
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
    /// What the agent keeps of the episode and leaves behind.
    log: EpisodeLog,
    // Episode state.
    objects: Vec<ObjectMemoryEntry>,
    grid: Option<PlanningGrid>,
    failures: Vec<FailureEvent>,
    target: Option<Target>,
    mode: Mode,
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
            log: EpisodeLog::default(),
            objects: Vec::new(),
            grid: None,
            failures: Vec::new(),
            target: None,
            mode: Mode::Idle,
            start: None,
            panorama: Panorama::default(),
            stopped_at: Vec::new(),
            unplannable: Vec::new(),
        }
    }

    fn context(&self, pose: AgentPose, step: u32) -> EpisodeContext {
        EpisodeContext {
            instruction: self.log.instruction.clone(),
            subtasks: self.log.subtasks.clone(),
            status: self.log.status.clone(),
            target_memory: self.log.targets.clone(),
            object_memory: self.objects.clone(),
            pose: Some(pose),
            step,
            max_steps: self.log.max_steps,
        }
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
            .record_target(&self.log.episode_key, entry.clone())
            .await
            .map_err(err)?;
        self.log.targets.push(entry);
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
        if let Some(s) = self.log.status.get_mut(index as usize) {
            *s = true;
            self.services
                .bank
                .set_subtask_status(&self.log.episode_key, index, true, step)
                .await
                .map_err(err)?;
        }
        Ok(())
    }
}

impl LoggedAgent for TempoAgent {
    fn log(&self) -> &EpisodeLog {
        &self.log
    }

    fn set_events(&mut self, events: Option<UnboundedSender<EpisodeEvent>>) {
        self.log.events = events;
    }
}
