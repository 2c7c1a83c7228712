//! The leaderboard's domain: replayable submissions (the actions an agent took on each episode
//! of a split), their lifecycle, the ranking, and the store port where they are kept.
//!
//! A submission is scored by replaying its actions in the simulator, never by trusting claimed
//! numbers. The core knows nothing of what the scores contain beyond the ranking measures
//! ([`Scores`]): the full aggregate measures and the per-episode records are JSON text written
//! and read by the leaderboard service (their types live in the bench crate). Rates are
//! fractions in [0, 1]; STL is in steps; times are milliseconds since the Unix epoch.

use std::fmt;
use std::str::FromStr;

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use crate::{Action, CoreError};

/// Default page size of [`SubmissionStore::leaderboard`].
pub const DEFAULT_LEADERBOARD_PAGE_SIZE: u32 = 50;

/// Largest page size of [`SubmissionStore::leaderboard`] (larger requests are clamped).
pub const MAX_LEADERBOARD_PAGE_SIZE: u32 = 500;

/// A submission's lifecycle state (serialised as its [`SubmissionState::as_str`] name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SubmissionState {
    /// Accepted, waiting to be replayed.
    Pending,
    /// Being replayed.
    Scoring,
    /// Scored; listed on the leaderboard.
    Scored,
    /// Could not be scored (the submission's error says why).
    Rejected,
}

impl SubmissionState {
    /// Every state, in lifecycle order.
    pub const ALL: [SubmissionState; 4] = [
        SubmissionState::Pending,
        SubmissionState::Scoring,
        SubmissionState::Scored,
        SubmissionState::Rejected,
    ];

    /// The state's name in storage and on REST (`pending`, `scoring`, `scored`, `rejected`).
    pub const fn as_str(self) -> &'static str {
        match self {
            SubmissionState::Pending => "pending",
            SubmissionState::Scoring => "scoring",
            SubmissionState::Scored => "scored",
            SubmissionState::Rejected => "rejected",
        }
    }

    /// Whether the submission is finished (scored or rejected).
    pub const fn is_terminal(self) -> bool {
        matches!(self, SubmissionState::Scored | SubmissionState::Rejected)
    }
}

impl fmt::Display for SubmissionState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for SubmissionState {
    type Err = CoreError;

    /// Parses a state name (case-insensitive); unknown names are `InvalidArgument`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SubmissionState::ALL
            .into_iter()
            .find(|st| st.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| {
                CoreError::invalid_argument(format!(
                    "unknown submission state {s:?}: expected pending, scoring, scored or rejected"
                ))
            })
    }
}

/// One action of a submission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReplayStep {
    /// The primitive action.
    pub action: Action,
    /// For [`Action::Done`]: the subtask (index in the instruction, from 0) the agent declares
    /// satisfied; `None`: the evaluator checks every pending subtask. Always `None` for other
    /// actions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subtask_index: Option<u32>,
}

impl ReplayStep {
    /// `action` with no declared subtask.
    pub const fn act(action: Action) -> Self {
        ReplayStep {
            action,
            subtask_index: None,
        }
    }
}

/// The actions of one episode of a submission, in order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodeActions {
    /// The dataset episode id.
    pub episode_id: String,
    /// The actions, at most the episode's step budget.
    pub steps: Vec<ReplayStep>,
}

/// The table columns a participant declares about the method (the paper's Table 1; declared,
/// not checked).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeclaredColumns {
    /// The method is zero-shot (no training on the benchmark).
    pub zero_shot: bool,
    /// The method uses large-model inference.
    pub large_model_inference: bool,
    /// The method keeps an explicit history.
    pub explicit_history: bool,
}

/// What a participant submits: who, which method, which split, the declared columns and the
/// actions of each episode.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SubmissionRequest {
    /// Who submits (a team or a person).
    pub participant: String,
    /// The method's name, for the table.
    pub method: String,
    /// A description or a link.
    pub description: String,
    /// The dataset split.
    pub split: String,
    /// The declared table columns.
    pub declared: DeclaredColumns,
    /// The actions, one entry per submitted episode.
    pub episodes: Vec<EpisodeActions>,
}

/// A validated submission to store (state pending).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewSubmission {
    /// The submission's id (unique; 1 to 200 bytes).
    pub submission_id: String,
    /// What was submitted (validated by the leaderboard service).
    pub request: SubmissionRequest,
}

/// The ranking measures of a scored submission (fractions in [0, 1]; STL in steps).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Success rate.
    pub sr: f64,
    /// Independent success rate.
    pub isr: f64,
    /// Independent success weighted by path length.
    pub ispl: f64,
    /// Successful trajectory length, steps; `None` when no episode succeeded.
    pub stl: Option<f64>,
}

/// How a replay ended, for [`SubmissionStore::finish_submission`].
#[derive(Debug, Clone, PartialEq)]
pub enum SubmissionOutcome {
    /// Replayed and scored.
    Scored {
        /// The ranking measures.
        scores: Scores,
        /// The full aggregate measures, JSON.
        metrics_json: String,
        /// The per-episode replay records, JSON.
        records_json: String,
    },
    /// Could not be scored.
    Rejected {
        /// Why: the kind (`NotFound` for a split the dataset no longer has, `Internal` for an
        /// episode that could not be replayed) and a message.
        error: CoreError,
    },
}

/// A stored submission (without its actions and per-episode records, which are read apart).
#[derive(Debug, Clone, PartialEq)]
pub struct SubmissionRow {
    /// The submission's id.
    pub submission_id: String,
    /// Its state.
    pub state: SubmissionState,
    /// Who submitted.
    pub participant: String,
    /// The method's name.
    pub method: String,
    /// The description.
    pub description: String,
    /// The split.
    pub split: String,
    /// The declared table columns.
    pub declared: DeclaredColumns,
    /// Episodes submitted.
    pub episodes_submitted: u32,
    /// The ranking measures, once scored.
    pub scores: Option<Scores>,
    /// The full aggregate measures, JSON; empty until scored.
    pub metrics_json: String,
    /// Why it was rejected: the error's kind and message.
    pub error: Option<CoreError>,
    /// When it was received, ms since the epoch.
    pub submitted_ms: i64,
    /// When it was scored or rejected, ms since the epoch.
    pub scored_ms: Option<i64>,
}

/// The measure a leaderboard is ranked by (descending; ties by ISPL, then earlier submission).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RankBy {
    /// Success rate (the default).
    #[default]
    Sr,
    /// Independent success rate.
    Isr,
    /// Independent success weighted by path length.
    Ispl,
}

impl RankBy {
    /// Every ranking, default first.
    pub const ALL: [RankBy; 3] = [RankBy::Sr, RankBy::Isr, RankBy::Ispl];

    /// The ranking's name on REST (`sr`, `isr`, `ispl`).
    pub const fn as_str(self) -> &'static str {
        match self {
            RankBy::Sr => "sr",
            RankBy::Isr => "isr",
            RankBy::Ispl => "ispl",
        }
    }

    /// The value of this measure in `scores`.
    pub const fn value(self, scores: &Scores) -> f64 {
        match self {
            RankBy::Sr => scores.sr,
            RankBy::Isr => scores.isr,
            RankBy::Ispl => scores.ispl,
        }
    }

    /// The leaderboard order of two submissions (`Less`: `a` ranks first): this measure
    /// descending, then ISPL descending, then the earlier submission (`submitted_ms`, then id),
    /// so the order is total. Unscored submissions come last.
    pub fn compare(self, a: &SubmissionRow, b: &SubmissionRow) -> std::cmp::Ordering {
        let (sa, sb) = (a.scores.as_ref(), b.scores.as_ref());
        let key = |s: Option<&Scores>| s.map_or((f64::MIN, f64::MIN), |s| (self.value(s), s.ispl));
        let (ka, kb) = (key(sa), key(sb));
        kb.0.total_cmp(&ka.0)
            .then(kb.1.total_cmp(&ka.1))
            .then(a.submitted_ms.cmp(&b.submitted_ms))
            .then(a.submission_id.cmp(&b.submission_id))
    }
}

impl fmt::Display for RankBy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RankBy {
    type Err = CoreError;

    /// Parses `sr`, `isr` or `ispl` (case-insensitive; empty: the default, SR).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s.is_empty() {
            return Ok(RankBy::default());
        }
        RankBy::ALL
            .into_iter()
            .find(|r| r.as_str().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                CoreError::invalid_argument(format!("rank_by {s:?}: expected sr, isr or ispl"))
            })
    }
}

/// One row of a leaderboard.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderboardEntry {
    /// Rank, from 1.
    pub rank: u32,
    /// The scored submission.
    pub submission: SubmissionRow,
}

/// A page of a leaderboard, best first.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderboardPage {
    /// The rows.
    pub entries: Vec<LeaderboardEntry>,
    /// The token of the next page; empty: none.
    pub next_page_token: String,
}

/// Where the leaderboard keeps submissions. Every method on an unknown submission is
/// `NotFound`; every write is one transaction.
#[async_trait]
pub trait SubmissionStore: Send + Sync {
    /// Stores `submission` in state pending and returns it. A duplicate id is
    /// `AlreadyExists`.
    async fn create_submission(
        &self,
        submission: NewSubmission,
    ) -> Result<SubmissionRow, CoreError>;

    /// The submission `submission_id`.
    async fn get_submission(&self, submission_id: &str) -> Result<SubmissionRow, CoreError>;

    /// The submission's actions, as submitted (episode order kept).
    async fn submission_actions(
        &self,
        submission_id: &str,
    ) -> Result<Vec<EpisodeActions>, CoreError>;

    /// The submission's per-episode replay records, JSON; empty until scored.
    async fn submission_records(&self, submission_id: &str) -> Result<String, CoreError>;

    /// Moves the submission to `state` if its current state is one of `from` (empty: any).
    /// Returns it afterwards and whether it moved.
    async fn set_submission_state(
        &self,
        submission_id: &str,
        state: SubmissionState,
        from: &[SubmissionState],
    ) -> Result<(SubmissionRow, bool), CoreError>;

    /// Ends a submission that is pending or scoring: scored with its measures and records, or
    /// rejected with an error; sets `scored_ms`. Returns it afterwards and whether it moved
    /// (a submission already finished is left as it is).
    async fn finish_submission(
        &self,
        submission_id: &str,
        outcome: SubmissionOutcome,
    ) -> Result<(SubmissionRow, bool), CoreError>;

    /// Every submission in one of `states` (empty: all), oldest first (for resuming work).
    async fn submissions_in(
        &self,
        states: &[SubmissionState],
    ) -> Result<Vec<SubmissionRow>, CoreError>;

    /// The scored submissions of `split` ranked by `rank_by` (see [`RankBy::compare`]), at most
    /// `page_size` (0: [`DEFAULT_LEADERBOARD_PAGE_SIZE`]; larger than
    /// [`MAX_LEADERBOARD_PAGE_SIZE`] is clamped), after `page_token` (a previous page's
    /// `next_page_token`; empty: the first page). A malformed token is `InvalidArgument`.
    async fn leaderboard(
        &self,
        split: &str,
        rank_by: RankBy,
        page_size: u32,
        page_token: &str,
    ) -> Result<LeaderboardPage, CoreError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scored(id: &str, submitted_ms: i64, sr: f64, isr: f64, ispl: f64) -> SubmissionRow {
        SubmissionRow {
            submission_id: id.into(),
            state: SubmissionState::Scored,
            participant: "p".into(),
            method: "m".into(),
            description: String::new(),
            split: "val".into(),
            declared: DeclaredColumns::default(),
            episodes_submitted: 1,
            scores: Some(Scores {
                sr,
                isr,
                ispl,
                stl: None,
            }),
            metrics_json: String::new(),
            error: None,
            submitted_ms,
            scored_ms: Some(submitted_ms),
        }
    }

    #[test]
    fn states_and_rankings_round_trip_through_their_names() {
        for s in SubmissionState::ALL {
            assert_eq!(s.as_str().parse::<SubmissionState>().unwrap(), s);
        }
        assert!("done".parse::<SubmissionState>().is_err());
        assert!(SubmissionState::Rejected.is_terminal());
        assert!(!SubmissionState::Scoring.is_terminal());
        for r in RankBy::ALL {
            assert_eq!(r.as_str().parse::<RankBy>().unwrap(), r);
        }
        assert_eq!("".parse::<RankBy>().unwrap(), RankBy::Sr);
        assert_eq!("ISPL".parse::<RankBy>().unwrap(), RankBy::Ispl);
        let e = "stl".parse::<RankBy>().unwrap_err();
        assert!(e.message.contains("stl"), "{}", e.message);
    }

    #[test]
    fn ranking_is_by_the_measure_then_ispl_then_submission_time() {
        let a = scored("a", 3, 0.5, 0.6, 0.2);
        let b = scored("b", 2, 0.5, 0.9, 0.4); // same SR as a, better ISPL
        let c = scored("c", 1, 0.7, 0.1, 0.1);
        let d = scored("d", 0, 0.5, 0.6, 0.2); // a's twin, earlier
        let mut rows = [a, b, c, d];
        rows.sort_by(|x, y| RankBy::Sr.compare(x, y));
        let ids: Vec<&str> = rows.iter().map(|r| r.submission_id.as_str()).collect();
        assert_eq!(ids, ["c", "b", "d", "a"]);
        rows.sort_by(|x, y| RankBy::Isr.compare(x, y));
        let ids: Vec<&str> = rows.iter().map(|r| r.submission_id.as_str()).collect();
        assert_eq!(ids, ["b", "d", "a", "c"]);
    }
}
