//! The episodes API's own types: what a caller submits ([`SubmitRun`]) and what it reads back
//! ([`RunView`], [`RunEvent`], [`TrajectoryView`]). Field names mirror the messages of
//! `proto/tpmddn/v1/episodes.proto` (snake_case), so the REST JSON bodies are these types
//! serialised and the gRPC adapter converts them field by field.
//!
//! Nested domain values (poses, subtasks, steps, target memory, episode records) are the
//! domain types' own serde forms. Frames and units: the AI2-THOR world frame (floor x–z,
//! metres; yaw in degrees about +y); rates in [0, 1]; times RFC 3339 (UTC).

use serde::{Deserialize, Serialize};
pub use tpmddn_api::{EpisodeRecordView, ErrorView, MetricsView};
use tpmddn_core::decision::{N_TOLERANCE, Subtask};
use tpmddn_core::memory::TargetMemoryEntry;
use tpmddn_core::runs::RunState;
use tpmddn_core::scene::SceneSource;
use tpmddn_core::{AgentPose, CoreError};
use tpmddn_proto::v1 as pb;

use crate::executor::{
    CustomEpisode, CustomGoal, EpisodeRun, EpisodeSelection, RunSpec, StatusJudgement, StepRecord,
};
use crate::method::Method;

/// Episodes of the benchmark dataset (`DatasetSelection`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DatasetSelection {
    /// The split (`test`, `val`, `train`, `test-long`).
    pub split: String,
    /// Only these episodes; empty: the whole split.
    pub episode_ids: Vec<String>,
    /// At most this many; 0: no limit.
    pub limit: u32,
}

/// A generated house (`GeneratedScene`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GeneratedScene {
    /// Generator seed.
    pub seed: u64,
    /// Number of rooms; unset: the generator chooses.
    pub rooms: Option<u32>,
    /// ProcTHOR asset split; unset: all.
    pub asset_split: Option<String>,
}

/// A house JSON (`HouseJson`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HouseJson {
    /// A name for errors and reports.
    pub name: String,
    /// The AI2-THOR house JSON text.
    pub json: String,
}

/// An iTHOR room (`IthorScene`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IthorScene {
    /// The scene name (`FloorPlan1`).
    pub scene: String,
}

/// A dataset episode's house (`EpisodeScene`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EpisodeScene {
    /// The split.
    pub split: String,
    /// The episode id.
    pub episode_id: String,
}

/// Where a house comes from (`SceneSource`): exactly one field set.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SceneSourceBody {
    /// A generated house.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generated: Option<GeneratedScene>,
    /// A house JSON.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub house_json: Option<HouseJson>,
    /// An iTHOR room.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ithor: Option<IthorScene>,
    /// A dataset episode's house.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub episode: Option<EpisodeScene>,
}

/// What satisfies one subtask of a custom episode (`SubtaskGoal`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SubtaskGoal {
    /// The subtask text.
    pub text: String,
    /// AI2-THOR object types any of which satisfies it.
    pub object_types: Vec<String>,
}

/// One episode made up by the caller (`CustomEpisode`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CustomEpisodeBody {
    /// The long-horizon instruction.
    pub instruction: String,
    /// The house (required).
    pub scene: Option<SceneSourceBody>,
    /// The start pose, world frame (metres, degrees); unset: random with `start_seed`.
    pub start_pose: Option<AgentPose>,
    /// Seed of the random start pose.
    pub start_seed: u64,
    /// What satisfies each subtask; empty: not scored.
    pub goals: Vec<SubtaskGoal>,
}

/// The reasoner (`ReasonerSpec`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ReasonerBody {
    /// Backend name; empty: the default.
    pub backend: String,
    /// Model name; empty: the backend's default.
    pub model: String,
    /// Sampling temperature.
    pub temperature: Option<f64>,
    /// Sampling seed.
    pub seed: Option<u64>,
}

/// Planner settings (`PlannerSettings`); unset fields take their defaults.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlannerBody {
    /// τ_obs, metres.
    pub tau_obs_m: Option<f64>,
    /// n_waypoint, move steps.
    pub n_waypoint: Option<u32>,
    /// n_block, move steps.
    pub n_block: Option<u32>,
    /// Length of the finely spaced segment, waypoints.
    pub block_segment_waypoints: Option<u32>,
    /// BlockCorrect on.
    pub block_correct: Option<bool>,
    /// BeyondCorrect on.
    pub beyond_correct: Option<bool>,
    /// One MoveAhead, metres.
    pub move_step_m: Option<f64>,
    /// One rotation, degrees.
    pub rotate_step_deg: Option<f64>,
    /// Agent radius, metres.
    pub agent_radius_m: Option<f64>,
    /// Loop detection radius, metres.
    pub loop_radius_m: Option<f64>,
    /// Repeats of a failure that make a loop.
    pub loop_repeats: Option<u32>,
}

/// The agent to evaluate (`AgentSpec`; its `body` is not supported by this API yet and is
/// ignored).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AgentSpecBody {
    /// The method name (`awm`, `random`, ...; see capabilities).
    pub method: String,
    /// The reasoner.
    pub reasoner: Option<ReasonerBody>,
    /// The MASMap segmenter; empty: the method's.
    pub segmenter: String,
    /// Planner settings.
    pub planner: Option<PlannerBody>,
    /// n_tolerance; unset: 2.
    pub n_tolerance: Option<u32>,
    /// The fast policy; empty: the default.
    pub policy: String,
}

/// A run to start (`SubmitRunRequest`): exactly one of `dataset` and `custom`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SubmitRun {
    /// Episodes of the dataset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dataset: Option<DatasetSelection>,
    /// One custom episode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub custom: Option<CustomEpisodeBody>,
    /// The agent.
    pub agent: AgentSpecBody,
    /// Step budget per episode (Len_max); unset: the episode's own.
    pub max_steps: Option<u32>,
    /// ε_dis, metres; unset: 1.5.
    pub success_distance_m: Option<f64>,
    /// Times each episode is run; 0: 1.
    pub repeats: u32,
    /// Base seed.
    pub seed: u64,
    /// A label for listings.
    pub label: String,
    /// Idempotency key; empty: none.
    pub request_id: String,
}

fn scene_from_body(body: &SceneSourceBody) -> Result<SceneSource, CoreError> {
    let mut found = Vec::new();
    if let Some(g) = &body.generated {
        found.push(SceneSource::Generated {
            seed: g.seed,
            rooms: g.rooms,
            asset_split: g.asset_split.clone(),
        });
    }
    if let Some(h) = &body.house_json {
        found.push(SceneSource::HouseJson {
            name: h.name.clone(),
            json: h.json.clone(),
        });
    }
    if let Some(i) = &body.ithor {
        found.push(SceneSource::Ithor {
            scene: i.scene.clone(),
        });
    }
    if let Some(e) = &body.episode {
        found.push(SceneSource::Episode {
            split: e.split.clone(),
            episode_id: e.episode_id.clone(),
        });
    }
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(CoreError::invalid_argument(
            "custom.scene: one of generated, house_json, ithor, episode is required",
        )),
        _ => Err(CoreError::invalid_argument(
            "custom.scene: only one of generated, house_json, ithor, episode may be set",
        )),
    }
}

impl SubmitRun {
    /// The run spec this request asks for, validated (the executor checks the rest in
    /// `resolve`): every field within its bound ([`super::bounds::check_submit`]), exactly one
    /// of dataset and custom, a known method, valid planner settings, a positive finite
    /// success distance, a custom episode's scene. Repeated `dataset.episode_ids` are run once,
    /// at their first occurrence (the run order is the order of first occurrences).
    pub fn to_spec(&self) -> Result<RunSpec, CoreError> {
        super::bounds::check_submit(self)?;
        let selection = match (&self.dataset, &self.custom) {
            (Some(d), None) => EpisodeSelection::Dataset {
                split: d.split.clone(),
                episode_ids: super::bounds::dedup_keeping_first(&d.episode_ids),
                limit: d.limit,
            },
            (None, Some(c)) => {
                let scene = c
                    .scene
                    .as_ref()
                    .ok_or_else(|| CoreError::invalid_argument("custom.scene is required"))?;
                if let Some(p) = &c.start_pose
                    && !p.is_finite()
                {
                    return Err(CoreError::invalid_argument(
                        "custom.start_pose must be finite",
                    ));
                }
                EpisodeSelection::Custom(CustomEpisode {
                    instruction: c.instruction.clone(),
                    scene: scene_from_body(scene)?,
                    start_pose: c.start_pose,
                    start_seed: c.start_seed,
                    goals: c
                        .goals
                        .iter()
                        .map(|g| CustomGoal {
                            text: g.text.clone(),
                            object_types: g.object_types.clone(),
                        })
                        .collect(),
                })
            }
            (None, None) => {
                return Err(CoreError::invalid_argument(
                    "episodes: one of dataset or custom is required",
                ));
            }
            (Some(_), Some(_)) => {
                return Err(CoreError::invalid_argument(
                    "episodes: only one of dataset or custom may be set",
                ));
            }
        };
        if self.agent.method.trim().is_empty() {
            return Err(CoreError::invalid_argument(
                "agent.method is required (see capabilities for the names)",
            ));
        }
        let method: Method =
            self.agent.method.parse().map_err(|e: CoreError| {
                CoreError::invalid_argument(format!("agent.method: {e}"))
            })?;
        let planner = tpmddn_proto::planner::settings_from_wire(
            self.agent.planner.map(planner_to_wire),
            "agent.planner",
        )?;
        if let Some(d) = self.success_distance_m
            && !(d.is_finite() && d > 0.0)
        {
            return Err(CoreError::invalid_argument(format!(
                "success_distance_m must be positive and finite, got {d}"
            )));
        }
        if self.max_steps == Some(0) {
            return Err(CoreError::invalid_argument(
                "max_steps must be positive when set",
            ));
        }
        Ok(RunSpec {
            selection,
            method,
            reasoner_backend: self
                .agent
                .reasoner
                .as_ref()
                .map(|r| r.backend.clone())
                .unwrap_or_default(),
            segmenter: self.agent.segmenter.clone(),
            planner,
            n_tolerance: self.agent.n_tolerance.unwrap_or(N_TOLERANCE),
            max_steps: self.max_steps,
            success_distance_m: self.success_distance_m,
            repeats: self.repeats.max(1),
            seed: self.seed,
            label: self.label.clone(),
        })
    }
}

/// The wire form of planner settings (unset fields stay unset).
pub fn planner_to_wire(p: PlannerBody) -> pb::PlannerSettings {
    pb::PlannerSettings {
        tau_obs_m: p.tau_obs_m,
        n_waypoint: p.n_waypoint,
        n_block: p.n_block,
        block_segment_waypoints: p.block_segment_waypoints,
        block_correct: p.block_correct,
        beyond_correct: p.beyond_correct,
        move_step_m: p.move_step_m,
        rotate_step_deg: p.rotate_step_deg,
        agent_radius_m: p.agent_radius_m,
        loop_radius_m: p.loop_radius_m,
        loop_repeats: p.loop_repeats,
        // A run's goal radius follows its success distance (`Executor::agent_settings`).
        goal_radius_m: None,
    }
}

/// The measures over `runs`, with their reasoner cost summed.
pub fn metrics_of<'a>(runs: impl IntoIterator<Item = &'a EpisodeRun>) -> MetricsView {
    MetricsView::from_episodes(runs.into_iter().map(|r| (&r.record, &r.usage)))
}

/// An episode run's record as the API shows it.
impl From<&EpisodeRun> for EpisodeRecordView {
    fn from(run: &EpisodeRun) -> Self {
        EpisodeRecordView {
            record: run.record.clone(),
            usage: run.usage.clone(),
            slow_tempo_s: run.slow_tempo_s,
            fast_tempo_s: run.fast_tempo_s,
        }
    }
}

/// A run (`Run`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunView {
    /// The run's id.
    pub run_id: String,
    /// Its state.
    pub state: RunState,
    /// The request that started it.
    pub request: SubmitRun,
    /// Episode runs in total (episodes × repeats).
    pub episodes_total: u32,
    /// Episode runs ended.
    pub episodes_done: u32,
    /// Of those, episode runs that failed (could not be run, or an error ended them, after
    /// their retry): not scored.
    pub episodes_failed: u32,
    /// Measures over the ended episodes; unset before the first ends.
    pub metrics: Option<MetricsView>,
    /// Per-episode records (only when asked for).
    pub episodes: Vec<EpisodeRecordView>,
    /// When it was submitted, RFC 3339.
    pub created_at: String,
    /// When it started running, RFC 3339.
    pub started_at: Option<String>,
    /// When it ended, RFC 3339.
    pub finished_at: Option<String>,
    /// Why it failed (state failed): the cause, or how many episodes failed and their most
    /// common cause.
    pub error: Option<ErrorView>,
    /// `created_at`, ms since the Unix epoch (not serialised).
    #[serde(skip)]
    pub created_ms: i64,
    /// `started_at`, ms since the Unix epoch (not serialised).
    #[serde(skip)]
    pub started_ms: Option<i64>,
    /// `finished_at`, ms since the Unix epoch (not serialised).
    #[serde(skip)]
    pub finished_ms: Option<i64>,
}

/// A page of runs (`ListRunsResponse`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunList {
    /// The runs, newest first, without episode records.
    pub runs: Vec<RunView>,
    /// The next page's token; empty: none.
    pub next_page_token: String,
}

/// What happened, in a [`RunEvent`] (the `event` oneof of `RunEvent`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunEventKind {
    /// The run changed state or progressed (without episode records).
    Run(Box<RunView>),
    /// An episode started.
    EpisodeStarted {
        /// The episode.
        episode_id: String,
        /// The repeat.
        repeat: u32,
        /// BreakLLM's subtasks.
        subtasks: Vec<Subtask>,
    },
    /// An agent step (only for watchers asking for steps).
    EpisodeStep {
        /// The episode.
        episode_id: String,
        /// The repeat.
        repeat: u32,
        /// The step.
        step: StepRecord,
    },
    /// A StatusMLLM judgement.
    Status {
        /// The episode.
        episode_id: String,
        /// The repeat.
        repeat: u32,
        /// The judgement.
        judgement: StatusJudgement,
    },
    /// An episode ended.
    EpisodeFinished(Box<EpisodeRecordView>),
}

impl RunEventKind {
    /// The event's name (the oneof field name; the SSE event type).
    pub fn name(&self) -> &'static str {
        match self {
            RunEventKind::Run(_) => "run",
            RunEventKind::EpisodeStarted { .. } => "episode_started",
            RunEventKind::EpisodeStep { .. } => "episode_step",
            RunEventKind::Status { .. } => "status",
            RunEventKind::EpisodeFinished(_) => "episode_finished",
        }
    }
}

/// A progress event of a run (`RunEvent`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEvent {
    /// The run.
    pub run_id: String,
    /// Increasing number of the event within the run (within one server process), from 1.
    pub sequence: u64,
    /// When it happened, ms since the Unix epoch.
    pub at_ms: i64,
    /// What happened.
    #[serde(flatten)]
    pub event: RunEventKind,
}

impl RunEvent {
    /// Whether this event reports the run in a terminal state.
    pub fn is_terminal(&self) -> bool {
        matches!(&self.event, RunEventKind::Run(r) if r.state.is_terminal())
    }
}

/// The trajectory of one episode (`Trajectory`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryView {
    /// The run.
    pub run_id: String,
    /// The episode.
    pub episode_id: String,
    /// The repeat.
    pub repeat: u32,
    /// The house.
    pub house_id: String,
    /// The instruction.
    pub instruction: String,
    /// The subtasks.
    pub subtasks: Vec<Subtask>,
    /// The start pose, world frame.
    pub start_pose: AgentPose,
    /// Every action, in order.
    pub steps: Vec<StepRecord>,
    /// The target memory at the end.
    pub targets: Vec<TargetMemoryEntry>,
    /// The StatusMLLM judgements.
    pub status_events: Vec<StatusJudgement>,
    /// The episode's record.
    pub record: EpisodeRecordView,
}

impl TrajectoryView {
    /// The trajectory of `run` (episode `run.record.episode_id`) of run `run_id`.
    pub fn new(run_id: &str, run: &EpisodeRun) -> Self {
        TrajectoryView {
            run_id: run_id.to_string(),
            episode_id: run.record.episode_id.clone(),
            repeat: run.record.repeat,
            house_id: run.record.house_id.clone(),
            instruction: run.record.instruction.clone(),
            subtasks: run.subtasks.clone(),
            start_pose: run.record.start_pose,
            steps: run.steps.clone(),
            targets: run.targets.clone(),
            status_events: run.status_events.clone(),
            record: EpisodeRecordView::from(run),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_needs_exactly_one_episode_source_and_a_method() {
        let mut r = SubmitRun::default();
        assert!(r.to_spec().is_err());
        r.dataset = Some(DatasetSelection {
            split: "test".into(),
            ..Default::default()
        });
        assert!(r.to_spec().unwrap_err().message.contains("agent.method"));
        r.agent.method = "nope".into();
        assert!(r.to_spec().is_err());
        r.agent.method = "random".into();
        let spec = r.to_spec().unwrap();
        assert_eq!(spec.method, Method::Random);
        assert_eq!(spec.repeats, 1);
        r.dataset.as_mut().unwrap().episode_ids = ["e2", "e1", "e2", "e2", "e3", "e1"]
            .map(String::from)
            .into();
        let EpisodeSelection::Dataset { episode_ids, .. } = r.to_spec().unwrap().selection else {
            panic!("a dataset run");
        };
        assert_eq!(
            episode_ids,
            ["e2", "e1", "e3"],
            "first occurrences, in order"
        );
        r.repeats = 101;
        assert!(r.to_spec().unwrap_err().message.starts_with("repeats:"));
        r.repeats = 0;
        r.custom = Some(CustomEpisodeBody::default());
        assert!(r.to_spec().is_err());
    }
}
