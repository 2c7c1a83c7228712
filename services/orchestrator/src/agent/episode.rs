//! What an agent keeps of its episode and leaves behind, shared by AWMSystem's agent and the
//! DDN-like baseline: the memory bank's episode and BreakLLM's subtasks at the start, the
//! status, each step's record (memory bank, progress events), the StatusMLLM judgements, the
//! target memory, the reasoner's usage and the tempo counters.

use tokio::sync::mpsc::UnboundedSender;
use tpmddn_bench::agents::{AgentTask, Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::decision::{BreakRequest, ReasonerSpec, ReasonerUsage, Subtask};
use tpmddn_core::memory::{NewEpisode, SubtaskRecord, TargetMemoryEntry, TrajectoryStep};
use tpmddn_core::{Action, ErrorKind};

use super::{Services, TempoStats, err};
use crate::executor::{EpisodeEvent, StatusJudgement, StepRecord, Tempo};

/// One episode as an agent keeps it (see the module docs); `EpisodeLog::begin` starts the
/// next.
#[derive(Default)]
pub struct EpisodeLog {
    pub(super) events: Option<UnboundedSender<EpisodeEvent>>,
    /// The memory-bank episode id: the run's prefix, the dataset episode and the repeat.
    pub(super) episode_key: String,
    pub(super) dataset_episode: String,
    pub(super) repeat: u32,
    pub(super) instruction: String,
    pub(super) max_steps: u32,
    pub(super) subtasks: Vec<Subtask>,
    /// Whether each subtask is done, as far as the agent knows.
    pub(super) status: Vec<bool>,
    pub(super) targets: Vec<TargetMemoryEntry>,
    pub(super) steps: Vec<StepRecord>,
    pub(super) judgements: Vec<StatusJudgement>,
    pub(super) usage: ReasonerUsage,
    pub(super) stats: TempoStats,
    /// The action last chosen, its tempo and the subtask it served.
    pub(super) last_choice: Option<(Action, Tempo, u32)>,
}

impl EpisodeLog {
    /// BreakLLM's subtasks of the current episode.
    pub fn subtasks(&self) -> &[Subtask] {
        &self.subtasks
    }

    /// Every step of the current episode with its feedback, pose, tempo and subtask (the last
    /// one is seen by `Agent::finish`).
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

    pub(super) fn emit(&self, event: EpisodeEvent) {
        if let Some(tx) = &self.events {
            let _ = tx.send(event);
        }
    }

    /// The indices of the subtasks not done yet.
    pub(super) fn pending(&self) -> Vec<u32> {
        self.status
            .iter()
            .enumerate()
            .filter(|(_, d)| !**d)
            .map(|(i, _)| i as u32)
            .collect()
    }

    /// Forgets the previous episode and names the next (`episode_prefix`, the task's episode
    /// and repeat).
    pub(super) fn clear_for(&mut self, task: &AgentTask<'_>, episode_prefix: &str) {
        self.dataset_episode = task.episode.episode_id.clone();
        self.repeat = task.repeat;
        self.episode_key = format!(
            "{}{}#{}",
            episode_prefix, task.episode.episode_id, task.repeat
        );
        self.instruction = task.instruction.to_string();
        self.max_steps = task.max_steps;
        self.targets.clear();
        self.last_choice = None;
        self.steps.clear();
        self.judgements.clear();
        self.usage = ReasonerUsage::default();
        self.stats = TempoStats::default();
    }

    /// Starts the episode named by [`EpisodeLog::clear_for`]: its memory-bank episode (a
    /// leftover of an interrupted earlier attempt is replaced), BreakLLM's subtasks with
    /// `reasoner`, status all false.
    pub(super) async fn begin(
        &mut self,
        services: &Services,
        reasoner: &ReasonerSpec,
        task: &AgentTask<'_>,
    ) -> Result<(), BenchError> {
        let bank = &services.bank;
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
        let decomposition = services
            .reasoner
            .decompose(BreakRequest {
                episode_id: self.episode_key.clone(),
                instruction: self.instruction.clone(),
                reasoner: reasoner.clone(),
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
        Ok(())
    }

    /// Tells the listener the episode started, with its subtasks.
    pub(super) fn announce_start(&self) {
        self.emit(EpisodeEvent::Started {
            episode_id: self.dataset_episode.clone(),
            repeat: self.repeat,
            subtasks: self.subtasks.clone(),
        });
    }

    /// Keeps `action`, chosen by `tempo` for subtask `subtask`, as the one whose outcome comes
    /// next, and counts it.
    pub(super) fn choose(&mut self, action: Action, tempo: Tempo, subtask: u32) -> Decision {
        self.last_choice = Some((action, tempo, subtask));
        match tempo {
            Tempo::Fast => self.stats.fast_actions += 1,
            _ => self.stats.slow_actions += 1,
        }
        // The evaluator credits every pending subtask a Done satisfies (the agent does not
        // name one): the same rule for every method, reference agents included.
        Decision::act(action)
    }

    /// Records the outcome of the last chosen action (the step list, the memory bank's
    /// trajectory, a progress event); the record, or `None` when there was no action yet or
    /// the step was recorded already.
    pub(super) async fn record_outcome(
        &mut self,
        services: &Services,
        sensors: &Sensors<'_>,
    ) -> Result<Option<StepRecord>, BenchError> {
        let (Some(last), Some((action, tempo, subtask))) = (&sensors.last, self.last_choice) else {
            return Ok(None);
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
            return Ok(None);
        }
        self.steps.push(record);
        services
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
        Ok(Some(record))
    }
}
