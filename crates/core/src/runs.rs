//! The run store port: where the episodes API keeps runs and their episode results.
//!
//! The core knows nothing of what a run's spec or an episode's result contain (those types
//! live in the orchestrator): rows carry them as JSON text, written and read by the API. A
//! store guarantees that a run is created at most once per idempotency key (`request_id`),
//! that an episode result is keyed by `(run_id, episode_id, repeat)` (a repeated put replaces,
//! never duplicates), and that every write is one transaction. Times are milliseconds since
//! the Unix epoch.
//!
//! A run records who submitted it ([`NewRun::submitter`], an opaque key: never a credential)
//! so that a restarted scheduler gives it back its place among its submitter's runs, and how
//! many of its stored episode results are failures ([`RunRow::episodes_failed`]).

use std::fmt;
use std::str::FromStr;

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use crate::CoreError;

/// Default page size of [`RunStore::list_runs`].
pub const DEFAULT_RUN_PAGE_SIZE: u32 = 50;

/// Largest page size of [`RunStore::list_runs`] (larger requests are clamped by the store;
/// the episodes API refuses them first): [`crate::limits::MAX_PAGE_SIZE`].
pub const MAX_RUN_PAGE_SIZE: u32 = crate::limits::MAX_PAGE_SIZE;

/// Most stored JSON (spec, request, work list and summary, bytes) one page of
/// [`RunStore::list_runs`] carries: a page ends early, before the run that would pass it (but
/// always holds at least one run), so a listing of runs with large requests (house JSON) stays
/// bounded whatever its page size.
pub const MAX_RUN_PAGE_BYTES: u64 = 8 * 1024 * 1024;

/// A run's lifecycle state (serialised as its [`RunState::as_str`] name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunState {
    /// Accepted, not started.
    Queued,
    /// Episodes are running.
    Running,
    /// Every episode ran and none failed.
    Succeeded,
    /// Every episode ended, some of them failed (error records), no more than the failure
    /// threshold allows.
    Degraded,
    /// The run could not go on, or more of its episodes failed than the threshold allows.
    Failed,
    /// Cancelled by a caller.
    Cancelled,
}

impl RunState {
    /// Every state, in lifecycle order.
    pub const ALL: [RunState; 6] = [
        RunState::Queued,
        RunState::Running,
        RunState::Succeeded,
        RunState::Degraded,
        RunState::Failed,
        RunState::Cancelled,
    ];

    /// The state's name in storage and on REST (`queued`, `running`, ...).
    pub const fn as_str(self) -> &'static str {
        match self {
            RunState::Queued => "queued",
            RunState::Running => "running",
            RunState::Succeeded => "succeeded",
            RunState::Degraded => "degraded",
            RunState::Failed => "failed",
            RunState::Cancelled => "cancelled",
        }
    }

    /// Whether the run has ended (succeeded, degraded, failed or cancelled).
    pub const fn is_terminal(self) -> bool {
        matches!(
            self,
            RunState::Succeeded | RunState::Degraded | RunState::Failed | RunState::Cancelled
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
                    "unknown run state {s:?}: expected queued, running, succeeded, degraded, failed or \
                     cancelled"
                ))
            })
    }
}

/// A run to create.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewRun {
    /// The run's id (unique; 1 to [`crate::limits::MAX_ID_BYTES`] bytes).
    pub run_id: String,
    /// Idempotency key (at most [`crate::limits::MAX_ID_BYTES`] bytes); empty: none. A second
    /// run with the same non-empty key is not created.
    pub request_id: String,
    /// Who submitted it, as the scheduler keys submitters (a hash of a token, a peer address,
    /// `anonymous`; at most [`crate::limits::MAX_LABEL_BYTES`] bytes).
    pub submitter: String,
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
    /// Who submitted it (see [`NewRun::submitter`]); empty for runs stored before submitters
    /// were kept.
    pub submitter: String,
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
    /// Of those, results stored as failed ([`EpisodeResultRow::failed`]).
    pub episodes_failed: u32,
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
    /// Whether the episode failed (could not be run, or an error ended it): counted in
    /// [`RunRow::episodes_failed`].
    pub failed: bool,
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
    /// default, [`DEFAULT_RUN_PAGE_SIZE`]; more than [`MAX_RUN_PAGE_SIZE`]: that) and, past
    /// the first run, at most [`MAX_RUN_PAGE_BYTES`] of stored JSON, after `page_token` (a
    /// previous page's `next_page_token`; empty: the first page). A malformed token is
    /// `InvalidArgument`.
    async fn list_runs(
        &self,
        states: &[RunState],
        page_size: u32,
        page_token: &str,
    ) -> Result<RunPage, CoreError>;

    /// The run `run_id`.
    async fn get_run(&self, run_id: &str) -> Result<RunRow, CoreError>;

    /// The run created with idempotency key `request_id` (non-empty), if any.
    async fn run_by_request_id(&self, request_id: &str) -> Result<Option<RunRow>, CoreError>;

    /// Stores an episode result (replacing one with the same run, episode and repeat) and
    /// returns the run's number of stored results afterwards (`episodes_done`; its
    /// `episodes_failed` is updated likewise).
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
        assert!(RunState::Degraded.is_terminal());
        assert_eq!("DEGRADED".parse::<RunState>().unwrap(), RunState::Degraded);
        assert!(!RunState::Running.is_terminal());
        assert!(!RunState::Queued.is_terminal());
    }
}
