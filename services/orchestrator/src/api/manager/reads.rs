//! The run manager's reads: the run list, one run, an episode, its top-down picture, a run's
//! events as they happen, and the caller's view of a stored run.

use std::sync::Arc;

use tokio::sync::{broadcast, mpsc};
use tpmddn_api::rfc3339;
use tpmddn_core::CoreError;
use tpmddn_core::runs::{RunRow, RunState};

use super::super::bounds::{check_id, check_page_size, check_top_down_px};
use super::super::model::{
    EpisodeRecordView, ErrorView, MetricsView, RunEvent, RunEventKind, RunList, RunView, SubmitRun,
};
use super::{DEFAULT_TOP_DOWN_PX, RunManager, decode, lock, now_ms};
use crate::executor::{EpisodeRun, RunSpec, TopDownPicture};

impl RunManager {
    /// A page of runs, newest first (without episode records). `page_size` past
    /// [`tpmddn_core::limits::MAX_PAGE_SIZE`] and a `page_token` longer than an id are
    /// `InvalidArgument`.
    pub async fn list(
        &self,
        states: &[RunState],
        page_size: u32,
        page_token: &str,
    ) -> Result<RunList, CoreError> {
        check_page_size(page_size)?;
        check_id("page_token", page_token)?;
        let page = self
            .inner
            .store
            .list_runs(states, page_size, page_token)
            .await?;
        Ok(RunList {
            runs: page
                .runs
                .iter()
                .map(|r| view(r, Vec::new()))
                .collect::<Result<_, _>>()?,
            next_page_token: page.next_page_token,
        })
    }

    /// A run, with its episode records when `include_episodes`.
    pub async fn get(&self, run_id: &str, include_episodes: bool) -> Result<RunView, CoreError> {
        check_id("run_id", run_id)?;
        let row = self.inner.store.get_run(run_id).await?;
        let episodes = if include_episodes {
            self.episode_runs(run_id)
                .await?
                .iter()
                .map(EpisodeRecordView::from)
                .collect()
        } else {
            Vec::new()
        };
        view(&row, episodes)
    }

    /// The stored result of one episode run.
    pub async fn episode(
        &self,
        run_id: &str,
        episode_id: &str,
        repeat: u32,
    ) -> Result<EpisodeRun, CoreError> {
        check_id("run_id", run_id)?;
        check_id("episode_id", episode_id)?;
        let row = self
            .inner
            .store
            .episode_result(run_id, episode_id, repeat)
            .await?;
        decode("episode result", &row.result_json)
    }

    /// The top-down picture of one episode run; `max_side_px` 0: [`DEFAULT_TOP_DOWN_PX`];
    /// more than [`crate::api::bounds::MAX_TOP_DOWN_PX`]: `InvalidArgument`.
    pub async fn top_down(
        &self,
        run_id: &str,
        episode_id: &str,
        repeat: u32,
        max_side_px: u32,
    ) -> Result<TopDownPicture, CoreError> {
        check_id("run_id", run_id)?;
        check_id("episode_id", episode_id)?;
        check_top_down_px(max_side_px)?;
        let row = self.inner.store.get_run(run_id).await?;
        let spec: RunSpec = decode("run spec", &row.spec_json)?;
        let run = self.episode(run_id, episode_id, repeat).await?;
        let side = if max_side_px == 0 {
            DEFAULT_TOP_DOWN_PX
        } else {
            max_side_px
        };
        self.inner.executor.top_down(&spec, &run, side)
    }

    /// Watches a run: the first event carries the run as it is now; then every event until
    /// the run ends (agent steps only when `include_steps`). The receiver closes after the
    /// event reporting a terminal state. `NotFound` for an unknown run.
    pub async fn watch(
        &self,
        run_id: &str,
        include_steps: bool,
    ) -> Result<mpsc::Receiver<RunEvent>, CoreError> {
        check_id("run_id", run_id)?;
        let row = self.inner.store.get_run(run_id).await?;
        let (tx, out) = mpsc::channel(64);
        if row.state.is_terminal() {
            // Nothing more will happen: the run as it is, and the end.
            let snapshot = RunEvent {
                run_id: run_id.to_string(),
                sequence: 1,
                at_ms: now_ms(),
                event: RunEventKind::Run(Box::new(view(&row, Vec::new())?)),
            };
            // The receiver is in this scope, with room for one event.
            let _ = tx.try_send(snapshot);
            return Ok(out);
        }
        let channel = self.inner.channel(run_id);
        let publishing = channel.publish.lock().await;
        let (mut rx, first) = {
            let mut seq = lock(&channel.sequence);
            *seq += 1;
            (channel.tx.subscribe(), *seq)
        };
        // Read after subscribing: whatever happens from here on reaches `rx`; and with no
        // episode between being stored and being announced.
        let row = self.inner.store.get_run(run_id).await?;
        drop(publishing);
        let snapshot = RunEvent {
            run_id: run_id.to_string(),
            sequence: first,
            at_ms: now_ms(),
            event: RunEventKind::Run(Box::new(view(&row, Vec::new())?)),
        };
        let inner = Arc::clone(&self.inner);
        let run_id = run_id.to_string();
        tokio::spawn(async move {
            let terminal = snapshot.is_terminal();
            if tx.send(snapshot).await.is_err() || terminal {
                return;
            }
            loop {
                match rx.recv().await {
                    Ok(event) => {
                        if event.sequence <= first {
                            continue;
                        }
                        if !include_steps && matches!(event.event, RunEventKind::EpisodeStep { .. })
                        {
                            continue;
                        }
                        let terminal = event.is_terminal();
                        if tx.send(event).await.is_err() || terminal {
                            return;
                        }
                    }
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        tracing::debug!(%run_id, skipped = n, "slow watcher skipped events");
                        // The terminal event may be among those skipped: look.
                        if let Ok(row) = inner.store.get_run(&run_id).await
                            && row.state.is_terminal()
                        {
                            if let Ok(v) = view(&row, Vec::new()) {
                                let seq = inner.next_sequence(&run_id);
                                let _ = tx
                                    .send(RunEvent {
                                        run_id: run_id.clone(),
                                        sequence: seq,
                                        at_ms: now_ms(),
                                        event: RunEventKind::Run(Box::new(v)),
                                    })
                                    .await;
                            }
                            return;
                        }
                    }
                    Err(broadcast::error::RecvError::Closed) => return,
                }
            }
        });
        Ok(out)
    }

    /// The stored episode runs of a run, in run order.
    pub(super) async fn episode_runs(&self, run_id: &str) -> Result<Vec<EpisodeRun>, CoreError> {
        self.inner
            .store
            .episode_results(run_id)
            .await?
            .iter()
            .map(|r| decode("episode result", &r.result_json))
            .collect()
    }
}

/// The caller's view of a stored run.
pub(in crate::api) fn view(
    row: &RunRow,
    episodes: Vec<EpisodeRecordView>,
) -> Result<RunView, CoreError> {
    let request: SubmitRun = decode("run request", &row.request_json)?;
    let metrics: Option<MetricsView> = if row.summary_json.is_empty() {
        None
    } else {
        Some(decode("run metrics", &row.summary_json)?)
    };
    Ok(RunView {
        run_id: row.run_id.clone(),
        state: row.state,
        request,
        episodes_total: row.episodes_total,
        episodes_done: row.episodes_done,
        episodes_failed: row.episodes_failed,
        metrics,
        episodes,
        created_at: rfc3339(row.created_ms),
        started_at: row.started_ms.map(rfc3339),
        finished_at: row.finished_ms.map(rfc3339),
        error: row.error.as_ref().map(ErrorView::from),
        created_ms: row.created_ms,
        started_ms: row.started_ms,
        finished_ms: row.finished_ms,
    })
}
