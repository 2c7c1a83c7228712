//! What a run is and the port through which the episodes API has runs executed.
//!
//! A [`RunSpec`] names the episodes (a dataset selection or one custom episode), the method and
//! its settings. A [`RunExecutor`] resolves it into episode ids before anything runs (unknown
//! split, episode or method: `InvalidArgument`/`NotFound`), runs one episode (one repeat) at a
//! time, streaming [`EpisodeEvent`]s, and draws an episode's top-down picture. The episodes API
//! (`crate::api`) persists runs and drives an executor; `tpmddn bench` drives the same
//! executor directly, so both score identically.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};
use tokio::sync::mpsc::UnboundedSender;
use tpmddn_bench::record::EpisodeRecord;
use tpmddn_core::decision::{ReasonerUsage, Subtask};
use tpmddn_core::memory::TargetMemoryEntry;
use tpmddn_core::planning::PlannerSettings;
use tpmddn_core::scene::SceneSource;
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError};

use crate::method::Method;

/// Which episodes a run covers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EpisodeSelection {
    /// Episodes of a dataset split.
    Dataset {
        /// The split (`test`, `val`, `train`, `test-long`).
        split: String,
        /// Only these episodes, in this order; empty: the whole split in dataset order.
        episode_ids: Vec<String>,
        /// At most this many (after `episode_ids`); 0: no limit.
        limit: u32,
    },
    /// One episode made up by the caller.
    Custom(CustomEpisode),
}

/// What satisfies one subtask of a custom episode (for scoring it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CustomGoal {
    /// The subtask text.
    pub text: String,
    /// AI2-THOR object types any of which satisfies the subtask.
    pub object_types: Vec<String>,
}

/// One episode made up by the caller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CustomEpisode {
    /// The long-horizon instruction.
    pub instruction: String,
    /// The house.
    pub scene: SceneSource,
    /// The start pose, world frame; `None`: a random navigable pose drawn with `start_seed`.
    pub start_pose: Option<AgentPose>,
    /// Seed of that random start pose.
    pub start_seed: u64,
    /// What satisfies each subtask; empty: the episode runs but is not scored.
    pub goals: Vec<CustomGoal>,
}

/// A run: which episodes, which method, which settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// The episodes.
    pub selection: EpisodeSelection,
    /// The method.
    pub method: Method,
    /// The reasoner backend for BreakLLM/LocateLLM/StatusMLLM; empty: the executor's default.
    pub reasoner_backend: String,
    /// The MASMap segmenter; empty: the method's (ground truth, or noisy for `awm-noisy`).
    pub segmenter: String,
    /// Planner settings; an ablation method overrides the corrector switch it names.
    pub planner: PlannerSettings,
    /// Consecutive failures on a target before LocateLLM is told to avoid it (n_tolerance).
    pub n_tolerance: u32,
    /// Step budget per episode (Len_max); `None`: each episode's own (50; 150 for test-long).
    pub max_steps: Option<u32>,
    /// Success distance ε_dis, metres; `None`: 1.5.
    pub success_distance_m: Option<f64>,
    /// Times each episode is run (at least 1).
    pub repeats: u32,
    /// Base seed of the run.
    pub seed: u64,
    /// A label for listings.
    pub label: String,
}

impl RunSpec {
    /// A run of `method` on the whole `split` with the paper's settings.
    pub fn split(split: impl Into<String>, method: Method) -> Self {
        RunSpec {
            selection: EpisodeSelection::Dataset {
                split: split.into(),
                episode_ids: Vec::new(),
                limit: 0,
            },
            method,
            reasoner_backend: String::new(),
            segmenter: String::new(),
            planner: PlannerSettings::default(),
            n_tolerance: tpmddn_core::decision::N_TOLERANCE,
            max_steps: None,
            success_distance_m: None,
            repeats: 1,
            seed: 0,
            label: String::new(),
        }
    }
}

/// Which tempo chose an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Tempo {
    /// Not known (reference agents).
    Unspecified,
    /// The planner (slow tempo).
    Slow,
    /// The specialist policy (fast tempo).
    Fast,
}

/// One action of an episode as the orchestrator saw it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step number, from 1.
    pub step: u32,
    /// The action.
    pub action: Action,
    /// Its feedback.
    pub feedback: ActionFeedback,
    /// The pose after it, world frame.
    pub pose: AgentPose,
    /// Which tempo chose it.
    pub tempo: Tempo,
    /// The subtask pursued (0 when none was).
    pub subtask_index: u32,
}

/// A StatusMLLM judgement during an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatusJudgement {
    /// The step at which it was made.
    pub step: u32,
    /// The subtask judged completed; `None`: none.
    pub completed_subtask: Option<u32>,
    /// The explanation.
    pub reason: String,
    /// The status afterwards.
    pub status: Vec<bool>,
}

/// Everything about one episode run (one repeat) that the API keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRun {
    /// The evaluator's record (measures, actions, stop reason).
    pub record: EpisodeRecord,
    /// The subtasks BreakLLM produced (empty for agents without one).
    pub subtasks: Vec<Subtask>,
    /// Every action, in order.
    pub steps: Vec<StepRecord>,
    /// The StatusMLLM judgements.
    pub status_events: Vec<StatusJudgement>,
    /// The target memory at the end.
    pub targets: Vec<TargetMemoryEntry>,
    /// Reasoner calls and tokens of the episode.
    pub usage: ReasonerUsage,
    /// Wall time of the agent's slow-tempo rounds, seconds (0 for the reference agents).
    #[serde(default)]
    pub slow_tempo_s: f64,
    /// Wall time of the agent choosing fast-tempo actions, seconds (0 for the reference
    /// agents).
    #[serde(default)]
    pub fast_tempo_s: f64,
}

impl EpisodeRun {
    /// The run of an episode that could not be run at all: only `record` (see
    /// [`EpisodeRecord::failed`]), no subtasks, steps, judgements, targets or usage.
    pub fn failed(record: EpisodeRecord) -> Self {
        EpisodeRun {
            record,
            subtasks: Vec::new(),
            steps: Vec::new(),
            status_events: Vec::new(),
            targets: Vec::new(),
            usage: ReasonerUsage::default(),
            slow_tempo_s: 0.0,
            fast_tempo_s: 0.0,
        }
    }
}

/// A progress event of one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EpisodeEvent {
    /// The episode started; BreakLLM's subtasks (empty for agents without one).
    Started {
        /// The episode.
        episode_id: String,
        /// The repeat.
        repeat: u32,
        /// The subtasks.
        subtasks: Vec<Subtask>,
    },
    /// An action was taken.
    Step {
        /// The episode.
        episode_id: String,
        /// The repeat.
        repeat: u32,
        /// The step.
        step: StepRecord,
    },
    /// StatusMLLM judged.
    Status {
        /// The episode.
        episode_id: String,
        /// The repeat.
        repeat: u32,
        /// The judgement.
        judgement: StatusJudgement,
    },
}

/// A method, reasoner backend or segmenter name with what it is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NamedOption {
    /// The name to put in a [`RunSpec`].
    pub name: String,
    /// What it is.
    pub description: String,
}

/// What an executor offers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Capabilities {
    /// The methods.
    pub methods: Vec<NamedOption>,
    /// Reasoner backend names.
    pub reasoner_backends: Vec<String>,
    /// Segmenter names.
    pub segmenters: Vec<String>,
}

/// A top-down PNG of an episode (the bench draws it).
pub use tpmddn_bench::picture::TopDownPicture;

/// Executes runs: the port between the episodes API and the agents.
#[async_trait]
pub trait RunExecutor: Send + Sync {
    /// The methods, reasoner backends and segmenters on offer.
    fn capabilities(&self) -> Capabilities;
    /// The episode ids `spec` covers, in run order, checked before anything runs: an unknown
    /// split or method is `InvalidArgument`, an unknown episode `NotFound`, a bad setting
    /// `InvalidArgument`. A custom episode resolves to the single id `custom`.
    async fn resolve(&self, spec: &RunSpec) -> Result<Vec<String>, CoreError>;
    /// Runs episode `episode_id` of `spec` (repeat `repeat`) to its end, sending progress to
    /// `events` when given. An agent failure mid-episode is a record with stop reason `Error`;
    /// an `Err` means the episode could not be run at all (its house cannot be made, a
    /// service is down).
    async fn run_episode(
        &self,
        spec: &RunSpec,
        episode_id: &str,
        repeat: u32,
        events: Option<UnboundedSender<EpisodeEvent>>,
    ) -> Result<EpisodeRun, CoreError>;
    /// The top-down picture of an episode run: the house's map, the trajectory, the targets.
    fn top_down(
        &self,
        spec: &RunSpec,
        run: &EpisodeRun,
        max_side_px: u32,
    ) -> Result<TopDownPicture, CoreError>;
}
