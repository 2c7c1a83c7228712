//! [`LeaderboardService`]: accepts submissions (validated against the dataset, stored
//! pending), scores them one after another in a background task by replaying them
//! ([`Replayer`]), and ranks the scored ones.
//!
//! Nothing is lost on a crash: a submission is stored before `submit` returns, and
//! [`LeaderboardService::start`] queues every submission a previous process left pending or
//! scoring (oldest first), which is then replayed from the start (a replay is deterministic).

use std::sync::{Arc, Mutex, PoisonError};

use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tpmddn_api::{ErrorView, fresh_id, rfc3339};
use tpmddn_bench::record::{EpisodeRecord, Metrics};
use tpmddn_core::CoreError;
use tpmddn_core::leaderboard::{
    NewSubmission, RankBy, Scores, SubmissionOutcome, SubmissionRequest, SubmissionRow,
    SubmissionState, SubmissionStore,
};
use tracing::Instrument;

use crate::model::{LeaderboardEntryView, LeaderboardView, SubmissionView};
use crate::replay::Replayer;

/// The leaderboard. Cheap to clone (shared state).
#[derive(Clone)]
pub struct LeaderboardService {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for LeaderboardService {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LeaderboardService").finish_non_exhaustive()
    }
}

struct Inner {
    store: Arc<dyn SubmissionStore>,
    replayer: Arc<Replayer>,
    queue: mpsc::UnboundedSender<String>,
    worker: Mutex<Option<JoinHandle<()>>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn decode<T: serde::de::DeserializeOwned>(what: &str, json: &str) -> Result<T, CoreError> {
    serde_json::from_str(json)
        .map_err(|e| CoreError::internal(format!("stored {what} cannot be read: {e}")))
}

fn encode<T: serde::Serialize>(what: &str, value: &T) -> Result<String, CoreError> {
    serde_json::to_string(value).map_err(|e| CoreError::internal(format!("encoding {what}: {e}")))
}

impl LeaderboardService {
    /// A leaderboard over `store`, replaying with `replayer`, its worker running on the
    /// current tokio runtime. Submissions left pending or scoring by a previous process are
    /// queued again, oldest first.
    pub async fn start(
        store: Arc<dyn SubmissionStore>,
        replayer: Arc<Replayer>,
    ) -> Result<LeaderboardService, CoreError> {
        let (queue, rx) = mpsc::unbounded_channel();
        let unfinished = store
            .submissions_in(&[SubmissionState::Pending, SubmissionState::Scoring])
            .await?;
        if !unfinished.is_empty() {
            tracing::info!(
                submissions = unfinished.len(),
                "scoring unfinished submissions"
            );
        }
        for row in unfinished {
            // The receiver is alive (it is in this scope).
            let _ = queue.send(row.submission_id);
        }
        let inner = Arc::new(Inner {
            store,
            replayer,
            queue,
            worker: Mutex::new(None),
        });
        let worker = tokio::spawn(worker(Arc::clone(&inner), rx));
        *lock(&inner.worker) = Some(worker);
        Ok(LeaderboardService { inner })
    }

    /// Stops the background worker at once (a submission being scored stays scoring in the
    /// store and is scored again by the next [`LeaderboardService::start`]), as if the process
    /// had died.
    pub async fn shutdown(&self) {
        let handle = lock(&self.inner.worker).take();
        if let Some(handle) = handle {
            handle.abort();
            let _ = handle.await;
        }
    }

    /// The splits submissions may be made on.
    pub fn splits(&self) -> Vec<String> {
        self.inner.replayer.split_names()
    }

    /// Accepts a submission: validates it against the dataset (bad input is
    /// `InvalidArgument` and nothing is stored), stores it pending and queues it for scoring.
    pub async fn submit(&self, request: SubmissionRequest) -> Result<SubmissionView, CoreError> {
        let request = self.inner.replayer.validate(request)?;
        let row = self
            .inner
            .store
            .create_submission(NewSubmission {
                submission_id: fresh_id("sub"),
                request,
            })
            .await?;
        tracing::info!(submission_id = %row.submission_id, split = %row.split,
            participant = %row.participant, method = %row.method, "submission accepted");
        self.inner
            .queue
            .send(row.submission_id.clone())
            .map_err(|_| CoreError::unavailable("the scoring worker has stopped"))?;
        view(&row, Vec::new())
    }

    /// A submission, with its per-episode replay records when `include_episodes`.
    pub async fn get(
        &self,
        submission_id: &str,
        include_episodes: bool,
    ) -> Result<SubmissionView, CoreError> {
        let row = self.inner.store.get_submission(submission_id).await?;
        let episodes = if include_episodes {
            let json = self.inner.store.submission_records(submission_id).await?;
            if json.is_empty() {
                Vec::new()
            } else {
                decode("episode records", &json)?
            }
        } else {
            Vec::new()
        };
        view(&row, episodes)
    }

    /// A page of the leaderboard of `split` ranked by `rank_by` (ties: ISPL, then the earlier
    /// submission); `page_size` 0 is 50. An unknown split is `InvalidArgument`.
    pub async fn leaderboard(
        &self,
        split: &str,
        rank_by: RankBy,
        page_size: u32,
        page_token: &str,
    ) -> Result<LeaderboardView, CoreError> {
        let split = split.trim();
        let known = self.splits();
        if !known.iter().any(|s| s == split) {
            return Err(CoreError::invalid_argument(format!(
                "split {split:?} is unknown; the known splits are {}",
                known.join(", ")
            )));
        }
        let page = self
            .inner
            .store
            .leaderboard(split, rank_by, page_size, page_token)
            .await?;
        Ok(LeaderboardView {
            split: split.to_string(),
            rank_by,
            entries: page
                .entries
                .iter()
                .map(|e| {
                    Ok(LeaderboardEntryView {
                        rank: e.rank,
                        submission: view(&e.submission, Vec::new())?,
                    })
                })
                .collect::<Result<_, CoreError>>()?,
            next_page_token: page.next_page_token,
        })
    }
}

/// The caller's view of a stored submission.
fn view(row: &SubmissionRow, episodes: Vec<EpisodeRecord>) -> Result<SubmissionView, CoreError> {
    let metrics: Option<Metrics> = if row.metrics_json.is_empty() {
        None
    } else {
        Some(decode("submission metrics", &row.metrics_json)?)
    };
    Ok(SubmissionView {
        submission_id: row.submission_id.clone(),
        state: row.state,
        participant: row.participant.clone(),
        method: row.method.clone(),
        description: row.description.clone(),
        split: row.split.clone(),
        episodes_submitted: row.episodes_submitted,
        metrics,
        episodes,
        submitted_at: rfc3339(row.submitted_ms),
        scored_at: row.scored_ms.map(rfc3339),
        error: row.error.as_ref().map(ErrorView::from),
        zero_shot: row.declared.zero_shot,
        large_model_inference: row.declared.large_model_inference,
        explicit_history: row.declared.explicit_history,
        submitted_ms: row.submitted_ms,
        scored_ms: row.scored_ms,
    })
}

async fn worker(inner: Arc<Inner>, mut rx: mpsc::UnboundedReceiver<String>) {
    while let Some(submission_id) = rx.recv().await {
        let span = tracing::info_span!("score", %submission_id);
        if let Err(e) = score(&inner, &submission_id).instrument(span).await {
            // A store failure: the submission stays pending or scoring and is scored again
            // by the next start.
            tracing::error!(%submission_id, kind = %e.kind, error = %e.message,
                "scoring failed");
        }
    }
}

/// Replays and scores one submission (unless it is finished already).
async fn score(inner: &Inner, submission_id: &str) -> Result<(), CoreError> {
    let (row, moved) = inner
        .store
        .set_submission_state(
            submission_id,
            SubmissionState::Scoring,
            &[SubmissionState::Pending, SubmissionState::Scoring],
        )
        .await?;
    if !moved {
        return Ok(());
    }
    let actions = inner.store.submission_actions(submission_id).await?;
    let outcome = match inner.replayer.replay(&row.split, &actions).await {
        Ok(report) => outcome_of(&report.metrics, &report.records)?,
        Err(e) => SubmissionOutcome::Rejected {
            error: CoreError::new(e.kind, format!("the replay failed: {}", e.message)),
        },
    };
    let (row, _) = inner
        .store
        .finish_submission(submission_id, outcome)
        .await?;
    match &row.scores {
        Some(s) => tracing::info!(%submission_id, sr = s.sr, isr = s.isr, ispl = s.ispl,
            "submission scored"),
        None => tracing::warn!(%submission_id, error = ?row.error, "submission rejected"),
    }
    Ok(())
}

/// What a replay amounts to: scored, or rejected when an episode could not be replayed (its
/// record carries an error; scoring the rest would leave it out of the denominators).
fn outcome_of(
    metrics: &Metrics,
    records: &[EpisodeRecord],
) -> Result<SubmissionOutcome, CoreError> {
    if let Some(failed) = records.iter().find(|r| r.error.is_some()) {
        return Ok(SubmissionOutcome::Rejected {
            error: CoreError::internal(format!(
                "{} of {} episodes could not be replayed; the first, {}: {}",
                metrics.errors,
                records.len(),
                failed.episode_id,
                failed.error.as_deref().unwrap_or_default()
            )),
        });
    }
    Ok(SubmissionOutcome::Scored {
        scores: Scores {
            sr: metrics.sr,
            isr: metrics.isr,
            ispl: metrics.ispl,
            stl: metrics.stl,
        },
        metrics_json: encode("the metrics", metrics)?,
        records_json: encode("the episode records", &records)?,
    })
}
