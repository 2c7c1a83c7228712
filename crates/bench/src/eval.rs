//! The evaluator: runs agents on episodes through the `Simulator` port and scores them with the
//! standard [`Measurements`].

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Instant;

use tpmddn_core::Action;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{AgentConfig, SceneInfo, SessionSpec};

use crate::agents::{Agent, AgentTask, HouseSource, Sensors};
use crate::episode::Episode;
use crate::error::BenchError;
use crate::goals::{Footprint, GoalObject, GridGoalDistance, SubtaskGoal};
use crate::measures::{
    DEFAULT_SUCCESS_DISTANCE_M, EpisodeContext, EpisodeOver, Measurements, StepEvent,
};
use crate::record::{DeclaredSubtask, EpisodeRecord, Metrics, StopReason};

/// Evaluation settings; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalSettings {
    /// Success distance ε_dis, metres (1.5).
    pub success_distance_m: f64,
    /// Step budget Len_max overriding every episode's own (50 for the standard splits, 150
    /// for `test-long`); `None` keeps each episode's.
    pub max_steps: Option<u32>,
    /// The agent's body and camera.
    pub agent: AgentConfig,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings {
            success_distance_m: DEFAULT_SUCCESS_DISTANCE_M,
            max_steps: None,
            agent: AgentConfig::default(),
        }
    }
}

impl EvalSettings {
    /// Checks the settings; the message names the bad one.
    pub fn validate(&self) -> Result<(), BenchError> {
        tpmddn_core::planning::check_success_distance(self.success_distance_m, "success distance")
            .map_err(|e| BenchError::Settings(e.message))?;
        if self.max_steps == Some(0) {
            return Err(BenchError::Settings("max steps must be at least 1".into()));
        }
        self.agent.validate()?;
        Ok(())
    }

    /// The step budget Len_max of `episode` under these settings: the override when set,
    /// else the episode's own.
    pub fn step_budget(&self, episode: &Episode) -> u32 {
        self.max_steps.unwrap_or(episode.max_steps)
    }
}

/// The outcome of a run over many episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// The aggregate measures.
    pub metrics: Metrics,
    /// One record per episode, in episode order.
    pub records: Vec<EpisodeRecord>,
}

/// Drives agents through a simulator and scores them.
pub struct Evaluator {
    sim: Arc<dyn Simulator>,
    houses: Arc<dyn HouseSource>,
    settings: EvalSettings,
}

/// The goals of `episode` in the house described by `info`: the objects of each subtask's
/// types, which must be exactly the episode's listed objects.
pub fn goals_from_scene(
    episode: &Episode,
    info: &SceneInfo,
) -> Result<Vec<SubtaskGoal>, BenchError> {
    episode
        .subtasks
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let objects: Vec<GoalObject> = info
                .objects
                .iter()
                .filter(|o| s.object_types.contains(&o.object_type))
                .map(|o| GoalObject {
                    id: o.id,
                    name: o.name.clone(),
                    footprint: Footprint::of(o),
                })
                .collect();
            let found: BTreeSet<(u32, &str)> =
                objects.iter().map(|o| (o.id, o.name.as_str())).collect();
            let listed: BTreeSet<(u32, &str)> =
                s.objects.iter().map(|o| (o.id, o.name.as_str())).collect();
            if found != listed {
                return Err(BenchError::episode(
                    &episode.episode_id,
                    format!(
                        "subtask {i}: house {} holds {:?} of its types but the dataset lists {:?}; \
                         the dataset does not match this simulator (regenerate it)",
                        info.house_id, found, listed
                    ),
                ));
            }
            Ok(SubtaskGoal {
                text: s.text.clone(),
                objects,
            })
        })
        .collect()
}

impl Evaluator {
    /// An evaluator driving `sim`, reading ground-truth geometry from `houses`.
    pub fn new(
        sim: Arc<dyn Simulator>,
        houses: Arc<dyn HouseSource>,
        settings: EvalSettings,
    ) -> Result<Self, BenchError> {
        settings.validate()?;
        Ok(Evaluator {
            sim,
            houses,
            settings,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &EvalSettings {
        &self.settings
    }

    /// Runs `agent` on `episode` (repeat `repeat`) and scores it. Errors before the first step
    /// (the house cannot be made, the dataset does not match it) are returned; an agent or
    /// simulator error mid-episode ends the episode with [`StopReason::Error`].
    pub async fn run_episode(
        &self,
        agent: &mut dyn Agent,
        episode: &Episode,
        repeat: u32,
    ) -> Result<EpisodeRecord, BenchError> {
        let started = Instant::now();
        let max_steps = self.settings.step_budget(episode);
        let session = self
            .sim
            .create_session(SessionSpec {
                scene: episode.house.scene_source(),
                agent: self.settings.agent,
                start_pose: Some(episode.start_pose),
                start_seed: 0,
            })
            .await?;
        let result = self
            .drive(agent, episode, repeat, max_steps, &session.session_id)
            .await;
        let closed = self.sim.close_session(&session.session_id).await;
        let mut record = result?;
        closed?;
        record.wall_time_s = started.elapsed().as_secs_f64();
        Ok(record)
    }

    async fn drive(
        &self,
        agent: &mut dyn Agent,
        episode: &Episode,
        repeat: u32,
        max_steps: u32,
        session_id: &str,
    ) -> Result<EpisodeRecord, BenchError> {
        let info = self.sim.scene_info(session_id).await?;
        let goals = goals_from_scene(episode, &info)?;
        let house = self.houses.house(&episode.house, &self.settings.agent)?;
        let distance =
            GridGoalDistance::new(house, goals.clone(), self.settings.success_distance_m);
        let ctx = EpisodeContext {
            goals: &goals,
            start_pose: episode.start_pose,
            max_steps,
            success_distance_m: self.settings.success_distance_m,
            goal_distance: &distance,
        };
        let mut measures = Measurements::standard();
        measures.reset(&ctx);
        let texts: Vec<String> = episode.subtasks.iter().map(|s| s.text.clone()).collect();
        let demand_ids: Vec<String> = episode
            .subtasks
            .iter()
            .map(|s| s.demand_id.clone())
            .collect();
        let mut record = EpisodeRecord::unscored(
            &episode.episode_id,
            Some(episode),
            agent.name(),
            repeat,
            max_steps,
        );
        let task = AgentTask {
            episode,
            instruction: &episode.instruction,
            start_pose: Sensors::start_pose(episode.start_pose),
            max_steps,
            success_distance_m: self.settings.success_distance_m,
            agent: &self.settings.agent,
            repeat,
        };
        let mut sensors = Sensors::new(self.sim.as_ref(), session_id, episode.start_pose);
        // The world pose, for the measures (the agent senses it relative to the start).
        let mut pose = episode.start_pose;
        let mut gave_up = false;
        let outcome: Result<(), BenchError> = async {
            agent.reset(&task).await?;
            while !measures.values().flag(EpisodeOver::UUID) {
                let Some(decision) = agent.act(&mut sensors).await? else {
                    gave_up = true;
                    break;
                };
                let before = pose;
                let out = self.sim.step(session_id, decision.action).await?;
                pose = out.pose;
                sensors.record_step(out);
                record.actions.push(decision.action);
                if let (Action::Done, Some(subtask)) = (decision.action, decision.subtask) {
                    record.declared_subtasks.push(DeclaredSubtask {
                        step: sensors.steps,
                        subtask,
                    });
                }
                let event = StepEvent {
                    step: sensors.steps,
                    action: decision.action,
                    feedback: out.feedback,
                    pose_before: before,
                    pose: out.pose,
                    declared_subtask: decision.subtask,
                };
                measures.update(&ctx, &event);
            }
            agent.finish(&sensors).await?;
            Ok(())
        }
        .await;
        record.fill_from(measures.values(), &texts, &demand_ids);
        record.panoramas = sensors.panoramas;
        match outcome {
            Ok(()) => {
                record.stop_reason = if record.success {
                    StopReason::AllDone
                } else if gave_up {
                    StopReason::GaveUp
                } else {
                    StopReason::MaxSteps
                };
            }
            Err(BenchError::AgentTimedOut { .. }) => record.stop_reason = StopReason::TimedOut,
            Err(e) => {
                record.stop_reason = StopReason::Error;
                record.error = Some(e.to_string());
                record.error_kind = Some(e.kind());
            }
        }
        Ok(record)
    }

    /// Runs `agent` on every episode in order; `on_record` sees each record as it is made.
    /// An episode that cannot be run at all gets a record with [`StopReason::Error`].
    pub async fn run(
        &self,
        agent: &mut dyn Agent,
        episodes: &[Episode],
        repeat: u32,
        on_record: &mut (dyn FnMut(&EpisodeRecord) + Send),
    ) -> EvalReport {
        let mut records = Vec::with_capacity(episodes.len());
        for ep in episodes {
            let record = match self.run_episode(agent, ep, repeat).await {
                Ok(r) => r,
                Err(e) => error_record(ep, agent.name(), repeat, &e, &self.settings),
            };
            on_record(&record);
            records.push(record);
        }
        EvalReport {
            metrics: Metrics::from_records(&records),
            records,
        }
    }
}

fn error_record(
    ep: &Episode,
    agent: &str,
    repeat: u32,
    e: &BenchError,
    settings: &EvalSettings,
) -> EpisodeRecord {
    EpisodeRecord::failed(
        &ep.episode_id,
        Some(ep),
        agent,
        repeat,
        settings.step_budget(ep),
        e.to_string(),
        e.kind(),
    )
}
