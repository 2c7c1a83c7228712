//! The run store port: where the episodes API keeps runs and their episode results.
//!
//! The core knows nothing of what a run's spec or an episode's result contain (those types
//! live in the orchestrator): rows carry them as JSON text, written and read by the API. A
//! store guarantees that a run is created at most once per idempotency key (`request_id`),
//! that an episode result is keyed by `(run_id, episode_id, repeat)` (a repeated put replaces,
//! never duplicates), and that every write is one transaction. Times are milliseconds since
//! the Unix epoch.

use std::fmt;
use std::str::FromStr;

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use crate::CoreError;

/// Default page size of [`RunStore::list_runs`].
pub const DEFAULT_RUN_PAGE_SIZE: u32 = 50;

/// Largest page size of [`RunStore::list_runs`] (larger requests are clamped).
pub const MAX_RUN_PAGE_SIZE: u32 = 500;

/// A run's lifecycle state (serialised as its [`RunState::as_str`] name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunState {
    /// Accepted, not started.
    Queued,
    /// Episodes are running.
    Running,
    /// Every episode ended.
    Succeeded,
    /// The run could not go on.
    Failed,
    /// Cancelled by a caller.
    Cancelled,
}

impl RunState {
    /// Every state, in lifecycle order.
    pub const ALL: [RunState; 5] = [
        RunState::Queued,
        RunState::Running,
        RunState::Succeeded,
        RunState::Failed,
        RunState::Cancelled,
    ];

    /// The state's name in storage and on REST (`queued`, `running`, ...).
    pub const fn as_str(self) -> &'static str {
        match self {
            RunState::Queued => "queued",
            RunState::Running => "running",
            RunState::Succeeded => "succeeded",
            RunState::Failed => "failed",
            RunState::Cancelled => "cancelled",
        }
    }

    /// Whether the run has ended (succeeded, failed or cancelled).
    pub const fn is_terminal(self) -> bool {
        matches!(
            self,
            RunState::Succeeded | RunState::Failed | RunState::Cancelled
        )
    }
}

impl fmt::Display for RunState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RunState {
    type Err = CoreError;

    /// Parses a state name (`queued`, ...; case-insensitive); unknown names are
    /// `InvalidArgument`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RunState::ALL
            .into_iter()
            .find(|st| st.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| {
                CoreError::invalid_argument(format!(
                    "unknown run state {s:?}: expected queued, running, succeeded, failed or cancelled"
                ))
            })
    }
}

/// A run to create.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewRun {
    /// The run's id (unique; 1 to 200 bytes).
    pub run_id: String,
    /// Idempotency key; empty: none. A second run with the same non-empty key is not created.
    pub request_id: String,
    /// A label for listings.
    pub label: String,
    /// The run's spec, JSON (what the executor runs).
    pub spec_json: String,
    /// The request as submitted, JSON (echoed back to callers).
    pub request_json: String,
    /// The resolved work list, JSON (episode ids in run order).
    pub episodes_json: String,
    /// Episode runs in total (episodes × repeats).
    pub episodes_total: u32,
}

/// A stored run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunRow {
    /// The run's id.
    pub run_id: String,
    /// Idempotency key; empty: none.
    pub request_id: String,
    /// Its state.
    pub state: RunState,
    /// A label for listings.
    pub label: String,
    /// The run's spec, JSON.
    pub spec_json: String,
    /// The request as submitted, JSON.
    pub request_json: String,
    /// The resolved work list, JSON.
    pub episodes_json: String,
    /// Episode runs in total.
    pub episodes_total: u32,
    /// Episode results stored.
    pub episodes_done: u32,
    /// Aggregate measures over the stored results, JSON; empty: none yet.
    pub summary_json: String,
    /// Why it failed (state failed): the error's kind and message.
    pub error: Option<CoreError>,
    /// When it was created, ms since the epoch.
    pub created_ms: i64,
    /// When it first started running, ms since the epoch.
    pub started_ms: Option<i64>,
    /// When it ended, ms since the epoch.
    pub finished_ms: Option<i64>,
}

/// A page of runs, newest first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunPage {
    /// The runs.
    pub runs: Vec<RunRow>,
    /// The token of the next page; empty: none.
    pub next_page_token: String,
}

/// The stored result of one episode run (one repeat) of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EpisodeResultRow {
    /// The run.
    pub run_id: String,
    /// The episode.
    pub episode_id: String,
    /// The repeat, from 0.
    pub repeat: u32,
    /// Its position in the run's order (results are listed by it).
    pub ordinal: u32,
    /// The result, JSON.
    pub result_json: String,
    /// When it was stored, ms since the epoch (set by the store).
    pub finished_ms: i64,
}

/// Where the episodes API keeps runs. Every method on an unknown run is `NotFound`.
#[async_trait]
pub trait RunStore: Send + Sync {
    /// Creates `run` in state queued. With a non-empty `request_id` already used, creates
    /// nothing and returns the existing run with `false`; else the new run with `true`. A
    /// duplicate `run_id` is `AlreadyExists`.
    async fn create_run(&self, run: NewRun) -> Result<(RunRow, bool), CoreError>;

    /// Moves run `run_id` to `state` (with `error`, kind and message) if its current state is one of `from`
    /// (empty: any). The first move to running sets `started_ms`; a move to a terminal state
    /// sets `finished_ms`. Returns the run afterwards and whether it moved.
    async fn set_run_state(
        &self,
        run_id: &str,
        state: RunState,
        error: Option<&CoreError>,
        from: &[RunState],
    ) -> Result<(RunRow, bool), CoreError>;

    /// Replaces the run's aggregate measures (JSON).
    async fn set_run_summary(&self, run_id: &str, summary_json: &str) -> Result<(), CoreError>;

    /// Runs newest first, only those in `states` (empty: all), at most `page_size` (0: the
    /// default, [`DEFAULT_RUN_PAGE_SIZE`]), after `page_token` (a previous page's
    /// `next_page_token`; empty: the first page). A malformed token is `InvalidArgument`.
    async fn list_runs(
        &self,
        states: &[RunState],
        page_size: u32,
        page_token: &str,
    ) -> Result<RunPage, CoreError>;

    /// The run `run_id`.
    async fn get_run(&self, run_id: &str) -> Result<RunRow, CoreError>;

    /// Stores an episode result (replacing one with the same run, episode and repeat) and
    /// returns the run's number of stored results afterwards.
    async fn put_episode_result(&self, result: EpisodeResultRow) -> Result<u32, CoreError>;

    /// The run's episode results in run order (by ordinal).
    async fn episode_results(&self, run_id: &str) -> Result<Vec<EpisodeResultRow>, CoreError>;

    /// One episode result; `NotFound` when the run or the result does not exist.
    async fn episode_result(
        &self,
        run_id: &str,
        episode_id: &str,
        repeat: u32,
    ) -> Result<EpisodeResultRow, CoreError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_round_trip_through_their_names() {
        for s in RunState::ALL {
            assert_eq!(s.as_str().parse::<RunState>().unwrap(), s);
        }
        assert!("done".parse::<RunState>().is_err());
        assert!(RunState::Cancelled.is_terminal());
        assert!(!RunState::Running.is_terminal());
    }
}
