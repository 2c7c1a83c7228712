//! [`Replayer`]: checks a submission against the dataset, and scores it by replaying its
//! actions in the simulator through the bench evaluator (a [`ReplayAgent`]), so the
//! leaderboard and the orchestrator measure the same way (`docs/metrics.md`).

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use tpmddn_bench::agents::{Decision, HouseSource, ReplayAgent};
use tpmddn_bench::episode::Dataset;
use tpmddn_bench::eval::{EvalReport, EvalSettings, Evaluator};
use tpmddn_core::leaderboard::{EpisodeActions, ReplayStep, SubmissionRequest};
use tpmddn_core::limits::{
    MAX_EPISODE_IDS, MAX_ID_BYTES, MAX_LABEL_BYTES, MAX_TEXT_BYTES, check_items, check_len,
};
use tpmddn_core::ports::Simulator;
use tpmddn_core::{Action, CoreError};

/// Replays submissions on the episodes of a dataset.
pub struct Replayer {
    dataset: Arc<Dataset>,
    evaluator: Evaluator,
}

impl std::fmt::Debug for Replayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Replayer")
            .field("splits", &self.dataset.split_names())
            .field("settings", self.evaluator.settings())
            .finish_non_exhaustive()
    }
}

impl Replayer {
    /// A replayer of the episodes of `dataset`, stepping `simulator` and reading the
    /// ground-truth geometry (for the path-length measures) from `houses`, under `settings`
    /// (the defaults are the paper's).
    pub fn new(
        dataset: Arc<Dataset>,
        simulator: Arc<dyn Simulator>,
        houses: Arc<dyn HouseSource>,
        settings: EvalSettings,
    ) -> Result<Self, CoreError> {
        let evaluator = Evaluator::new(simulator, houses, settings)
            .map_err(|e| CoreError::invalid_argument(e.to_string()))?;
        Ok(Replayer { dataset, evaluator })
    }

    /// The names of the splits submissions may be made on.
    pub fn split_names(&self) -> Vec<String> {
        self.dataset
            .split_names()
            .into_iter()
            .map(str::to_string)
            .collect()
    }

    /// `request` checked against the dataset, as it will be stored: participant and method
    /// given, every text within its bound (`tpmddn_core::limits`: participant and method
    /// [`MAX_LABEL_BYTES`], description [`MAX_TEXT_BYTES`]; at most [`MAX_EPISODE_IDS`]
    /// episodes), a known split, known episode ids each at most once, a declared subtask only on
    /// `Done` and within the episode's subtasks. Actions beyond an episode's step budget are
    /// dropped (they would never be replayed); a declared subtask on another action is
    /// dropped too. The message of an error names the offending field and value.
    pub fn validate(&self, request: SubmissionRequest) -> Result<SubmissionRequest, CoreError> {
        let mut request = request;
        request.participant = request.participant.trim().to_string();
        request.method = request.method.trim().to_string();
        request.split = request.split.trim().to_string();
        if request.participant.is_empty() {
            return Err(CoreError::invalid_argument("participant is required"));
        }
        check_len("participant", &request.participant, MAX_LABEL_BYTES)?;
        check_len("method", &request.method, MAX_LABEL_BYTES)?;
        check_len("description", &request.description, MAX_TEXT_BYTES)?;
        check_len("split", &request.split, MAX_ID_BYTES)?;
        check_items("episodes", request.episodes.len(), MAX_EPISODE_IDS)?;
        if request.method.is_empty() {
            return Err(CoreError::invalid_argument("method is required"));
        }
        let split = self.dataset.split(&request.split).ok_or_else(|| {
            CoreError::invalid_argument(format!(
                "split {:?} is unknown; the known splits are {}",
                request.split,
                self.split_names().join(", ")
            ))
        })?;
        let mut seen: HashMap<String, usize> = HashMap::new();
        for (i, episode) in request.episodes.iter_mut().enumerate() {
            let Some(spec) = self.dataset.episode(&request.split, &episode.episode_id) else {
                return Err(CoreError::invalid_argument(format!(
                    "episodes[{i}].episode_id: episode {:?} is not in split {:?} ({} episodes, \
                     {} to {})",
                    episode.episode_id,
                    request.split,
                    split.episodes.len(),
                    split.episodes.first().map_or("", |e| e.episode_id.as_str()),
                    split.episodes.last().map_or("", |e| e.episode_id.as_str()),
                )));
            };
            if let Some(first) = seen.insert(episode.episode_id.clone(), i) {
                return Err(CoreError::invalid_argument(format!(
                    "episodes[{i}].episode_id: episode {:?} is repeated (first in episodes[{first}])",
                    episode.episode_id
                )));
            }
            let budget = self.evaluator.settings().step_budget(spec) as usize;
            episode.steps.truncate(budget);
            let subtasks = spec.subtasks.len();
            for (j, step) in episode.steps.iter_mut().enumerate() {
                if step.action != Action::Done {
                    step.subtask_index = None;
                } else if let Some(k) = step.subtask_index
                    && k as usize >= subtasks
                {
                    return Err(CoreError::invalid_argument(format!(
                        "episodes[{i}].steps[{j}].subtask_index: {k} is out of range; episode \
                         {:?} has {subtasks} subtasks (0 to {})",
                        episode.episode_id,
                        subtasks.saturating_sub(1)
                    )));
                }
            }
        }
        Ok(request)
    }

    /// Replays `episodes` on every episode of `split`, in the split's order: an episode
    /// without actions is replayed with none (the agent stops at once, so it scores as a
    /// failure and counts in every denominator). A record with an error means the episode
    /// could not be replayed.
    pub async fn replay(
        &self,
        split: &str,
        episodes: &[EpisodeActions],
    ) -> Result<EvalReport, CoreError> {
        let split = self
            .dataset
            .split(split)
            .ok_or_else(|| CoreError::not_found(format!("no dataset split {split:?}")))?;
        let decisions: BTreeMap<String, Vec<Decision>> = episodes
            .iter()
            .map(|e| (e.episode_id.clone(), e.steps.iter().map(decision).collect()))
            .collect();
        let mut agent = ReplayAgent::new(decisions);
        Ok(self
            .evaluator
            .run(&mut agent, &split.episodes, 0, &mut |_| {})
            .await)
    }
}

/// The evaluator's decision for a submitted step.
fn decision(step: &ReplayStep) -> Decision {
    Decision {
        action: step.action,
        subtask: step.subtask_index.map(|k| k as usize),
    }
}
