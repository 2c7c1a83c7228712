//! Per-episode records and the aggregate measures (the paper's Table 1 columns). Field names
//! follow `EpisodeRecord`, `SubtaskResult` and `Metrics` of `proto/tpmddn/v1/episodes.proto`;
//! rates are fractions in [0, 1] (reports print percentages), lengths metres, STL steps.

use serde::{Deserialize, Serialize};
use tpmddn_core::{Action, AgentPose, ErrorKind};

use crate::episode::Episode;
use crate::measures::{
    IndependentSuccess, Ispl, MeasureValues, PathLength, StepCount, SubtaskSplMeasure,
    SubtaskSuccess, Success,
};

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Every subtask was credited.
    AllDone,
    /// The step budget ran out.
    MaxSteps,
    /// The agent stopped on its own.
    GaveUp,
    /// An error ended it (`EpisodeRecord::error`).
    Error,
    /// The agent did not answer within its deadline (an outside agent in the Arena); scored
    /// as it stood, like any other ending.
    TimedOut,
}

/// The score of one subtask of an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubtaskResult {
    /// The subtask's index in the instruction.
    pub index: u32,
    /// The subtask text.
    pub text: String,
    /// The demand catalogue id.
    pub demand_id: String,
    /// Whether it was credited.
    pub found: bool,
    /// The step of the crediting `Done`.
    pub found_step: Option<u32>,
    /// The object (`SceneObject::name`) nearest the agent at the crediting `Done`; empty if
    /// not found.
    pub found_object: String,
    /// Geodesic distance from the segment start to the goal region, metres (see
    /// `docs/metrics.md`); `None` when unreachable.
    pub shortest_path_m: Option<f64>,
    /// Path walked in the segment, metres.
    pub path_length_m: f64,
    /// found × shortest / max(shortest, walked), [0, 1].
    pub spl: f64,
}

/// A Done that declared the subtask it satisfies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeclaredSubtask {
    /// The Done's step, from 1 (its position in [`EpisodeRecord::actions`] plus one).
    pub step: u32,
    /// The subtask index it declared.
    pub subtask: usize,
}

/// One episode's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The dataset episode id.
    pub episode_id: String,
    /// Which repeat, from 0.
    pub repeat: u32,
    /// The agent's name.
    pub agent: String,
    /// The house.
    pub house_id: String,
    /// The instruction.
    pub instruction: String,
    /// Why it ended.
    pub stop_reason: StopReason,
    /// Whether every subtask was credited.
    pub success: bool,
    /// Primitive actions taken, `Done` included.
    pub steps: u32,
    /// The step budget it ran under.
    pub max_steps: u32,
    /// Panoramas taken (free, not counted as steps).
    pub panoramas: u32,
    /// Path walked, metres.
    pub path_length_m: f64,
    /// Per-subtask scores.
    pub subtasks: Vec<SubtaskResult>,
    /// Share of subtasks credited, [0, 1].
    pub isr: f64,
    /// Mean subtask SPL, [0, 1].
    pub ispl: f64,
    /// Wall time, seconds.
    pub wall_time_s: f64,
    /// The start pose, world frame.
    pub start_pose: AgentPose,
    /// The actions taken, in order (a replayable trajectory).
    pub actions: Vec<Action>,
    /// The subtask each Done that declared one declared (so that a replay credits as the agent
    /// did), in step order; empty when no Done declared one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub declared_subtasks: Vec<DeclaredSubtask>,
    /// The error that ended it, for [`StopReason::Error`].
    pub error: Option<String>,
    /// That error's kind (`Unavailable` for a service that died...); absent in records
    /// written before kinds were kept, which read as `Internal`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_kind: Option<ErrorKind>,
}

impl EpisodeRecord {
    /// The record of an episode before anything is scored: stop reason `MaxSteps` (what an
    /// episode ends with unless something else happens first), no steps, no error. `episode`
    /// (when known) gives the house, instruction and start pose.
    pub fn unscored(
        episode_id: &str,
        episode: Option<&Episode>,
        agent: &str,
        repeat: u32,
        max_steps: u32,
    ) -> Self {
        EpisodeRecord {
            episode_id: episode_id.to_string(),
            repeat,
            agent: agent.to_string(),
            house_id: episode
                .map(|e| e.house.house_id.clone())
                .unwrap_or_default(),
            instruction: episode.map(|e| e.instruction.clone()).unwrap_or_default(),
            stop_reason: StopReason::MaxSteps,
            success: false,
            steps: 0,
            max_steps,
            panoramas: 0,
            path_length_m: 0.0,
            subtasks: Vec::new(),
            isr: 0.0,
            ispl: 0.0,
            wall_time_s: 0.0,
            start_pose: episode.map_or(AgentPose::new(0.0, 0.0, 0.0), |e| e.start_pose),
            actions: Vec::new(),
            declared_subtasks: Vec::new(),
            error: None,
            error_kind: None,
        }
    }

    /// The record of an episode that could not be run at all: stop reason `Error`, the cause
    /// in `error`, nothing scored. `episode` (when known) gives the house, instruction and
    /// start pose.
    pub fn failed(
        episode_id: &str,
        episode: Option<&Episode>,
        agent: &str,
        repeat: u32,
        max_steps: u32,
        error: String,
        error_kind: ErrorKind,
    ) -> Self {
        EpisodeRecord {
            stop_reason: StopReason::Error,
            error: Some(error),
            error_kind: Some(error_kind),
            ..Self::unscored(episode_id, episode, agent, repeat, max_steps)
        }
    }

    /// Fills the measure-derived fields (success, steps, path, subtasks, ISR, ISPL) from
    /// `values`; `texts` and `demand_ids` are the subtasks' texts and demand ids.
    pub fn fill_from(&mut self, values: &MeasureValues, texts: &[String], demand_ids: &[String]) {
        self.success = values.flag(Success::UUID);
        self.steps = values.count(StepCount::UUID);
        self.path_length_m = values.scalar(PathLength::UUID);
        self.isr = values.scalar(IndependentSuccess::UUID);
        self.ispl = values.scalar(Ispl::UUID);
        let credits = values.credits(SubtaskSuccess::UUID);
        let spl = values.spl(SubtaskSplMeasure::UUID);
        self.subtasks = texts
            .iter()
            .enumerate()
            .map(|(i, text)| {
                let credit = credits.get(i).and_then(Option::as_ref);
                let term = spl.get(i);
                SubtaskResult {
                    index: i as u32,
                    text: text.clone(),
                    demand_id: demand_ids.get(i).cloned().unwrap_or_default(),
                    found: credit.is_some(),
                    found_step: credit.map(|c| c.step),
                    found_object: credit.map(|c| c.object_name.clone()).unwrap_or_default(),
                    shortest_path_m: term.and_then(|t| t.shortest_m),
                    path_length_m: term.map_or(0.0, |t| t.travelled_m),
                    spl: term.map_or(0.0, |t| t.spl),
                }
            })
            .collect();
    }
}

/// Aggregate measures over scored episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Episodes scored (records without an error).
    pub episodes: u32,
    /// Episodes that ended in an error (not scored).
    pub errors: u32,
    /// Success rate: share of episodes with every subtask credited, [0, 1].
    pub sr: f64,
    /// Independent success rate: share of all subtasks credited, [0, 1].
    pub isr: f64,
    /// Mean over episodes of the mean subtask SPL, [0, 1].
    pub ispl: f64,
    /// Successful trajectory length: mean steps of fully successful episodes; `None` when
    /// none succeeded.
    pub stl: Option<f64>,
    /// Subtasks scored.
    pub subtasks: u32,
    /// Subtasks credited.
    pub subtasks_found: u32,
    /// Mean steps over all scored episodes.
    pub mean_steps: f64,
    /// Mean wall time of an episode, seconds.
    pub mean_episode_s: f64,
}

impl Metrics {
    /// The measures over `records` (records with an error are counted but not scored).
    pub fn from_records(records: &[EpisodeRecord]) -> Metrics {
        let scored: Vec<&EpisodeRecord> = records.iter().filter(|r| r.error.is_none()).collect();
        let n = scored.len();
        let mean = |f: &dyn Fn(&EpisodeRecord) -> f64| {
            if n == 0 {
                0.0
            } else {
                scored.iter().map(|r| f(r)).sum::<f64>() / n as f64
            }
        };
        let subtasks: usize = scored.iter().map(|r| r.subtasks.len()).sum();
        let found: usize = scored
            .iter()
            .map(|r| r.subtasks.iter().filter(|s| s.found).count())
            .sum();
        let successes: Vec<&&EpisodeRecord> = scored.iter().filter(|r| r.success).collect();
        Metrics {
            episodes: n as u32,
            errors: (records.len() - n) as u32,
            sr: mean(&|r| if r.success { 1.0 } else { 0.0 }),
            isr: if subtasks == 0 {
                0.0
            } else {
                found as f64 / subtasks as f64
            },
            ispl: mean(&|r| r.ispl),
            stl: (!successes.is_empty()).then(|| {
                successes.iter().map(|r| f64::from(r.steps)).sum::<f64>() / successes.len() as f64
            }),
            subtasks: subtasks as u32,
            subtasks_found: found as u32,
            mean_steps: mean(&|r| f64::from(r.steps)),
            mean_episode_s: mean(&|r| r.wall_time_s),
        }
    }
}
