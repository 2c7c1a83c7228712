//! [`RunManager`]: accepts runs, has a pool of run workers execute their episodes through a
//! [`RunExecutor`], persists every ended episode in a [`RunStore`], and broadcasts progress to
//! watchers.
//!
//! [`RunSettings::workers`] workers each take the next episode run (one episode, one repeat)
//! from a fair queue ([`super::scheduler`]): round robin across submitters ([`Submitter`]),
//! and within a submitter its oldest run first, so one huge run does not hold back a later
//! run of another submitter, even with one worker. A run is `running` from its first episode
//! started until its last is stored, then `succeeded` (no episode failed), `degraded` (some
//! did) or `failed` (more than [`RunSettings::failed_episode_threshold`] of them did; its
//! error says how many and their most common cause).
//!
//! Each [`EpisodeRun`](crate::executor::EpisodeRun) is stored as it ends, keyed by `(run_id, episode_id, repeat)`, so a run
//! left queued or running by a previous process is resumed by [`RunManager::start`] (with its
//! submitter, in its place) without losing or repeating an episode. An episode that fails (its
//! `run_episode` is an error, or its record ends in an error) is tried once more after
//! [`RunSettings::retry_pause`], then stored as failed with its cause. Cancelling stops a run
//! at once (the episodes in progress are abandoned and not stored).

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::sync::Notify;
use tokio::task::JoinHandle;
use tpmddn_api::fresh_id;
use tpmddn_core::CoreError;
use tpmddn_core::runs::{NewRun, RunState, RunStore};

use super::bounds::{check_episode_runs, check_id};
use super::model::{RunEventKind, RunView, SubmitRun};
use super::scheduler::Scheduler;
use super::submitter::Submitter;
use super::worker::{self, Results};
use crate::executor::{Capabilities, RunExecutor};

mod inner;
mod reads;

pub(super) use inner::{ActiveRun, Inner, RunChannel, encode, lock};
use inner::{decode, now_ms};
use reads::view;

/// Default longest side of a top-down picture, pixels.
pub const DEFAULT_TOP_DOWN_PX: u32 = 800;

/// Default number of run workers (episodes run at once).
pub const DEFAULT_RUN_WORKERS: usize = 2;

/// Most run workers.
pub const MAX_RUN_WORKERS: usize = 256;

/// Default share of a run's episodes that may fail before the run ends `failed`.
pub const DEFAULT_FAILED_EPISODE_THRESHOLD: f64 = 0.5;

/// Default most unfinished (queued or running) runs of one submitter.
pub const DEFAULT_MAX_RUNS_PER_SUBMITTER: usize = 100;

/// Default pause before an episode's retry.
pub const DEFAULT_RETRY_PAUSE: Duration = Duration::from_secs(1);

/// How a [`RunManager`] runs episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Run workers: episode runs executed at once (1 to [`MAX_RUN_WORKERS`]).
    pub workers: usize,
    /// A run with more than this share of its episodes failed ends `failed` (with fewer
    /// failed, but some, `degraded`), in [0, 1]: 0 fails a run on its first failed episode,
    /// 1 never fails a run for its episodes.
    pub failed_episode_threshold: f64,
    /// Most unfinished runs (queued or running) of one submitter; one more is
    /// `ResourceExhausted` (at least 1).
    pub max_runs_per_submitter: usize,
    /// Pause before a failed episode is tried again (a dependency that restarts gets that
    /// long); cancelling the run cuts it short.
    pub retry_pause: Duration,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            workers: DEFAULT_RUN_WORKERS,
            failed_episode_threshold: DEFAULT_FAILED_EPISODE_THRESHOLD,
            max_runs_per_submitter: DEFAULT_MAX_RUNS_PER_SUBMITTER,
            retry_pause: DEFAULT_RETRY_PAUSE,
        }
    }
}

impl RunSettings {
    /// Checks the settings; out of range: `InvalidArgument` naming the setting.
    pub fn validate(&self) -> Result<(), CoreError> {
        if !(1..=MAX_RUN_WORKERS).contains(&self.workers) {
            return Err(CoreError::invalid_argument(format!(
                "run workers: 1 to {MAX_RUN_WORKERS}, got {}",
                self.workers
            )));
        }
        let t = self.failed_episode_threshold;
        if !(t.is_finite() && (0.0..=1.0).contains(&t)) {
            return Err(CoreError::invalid_argument(format!(
                "failed episode threshold: a fraction in [0, 1], got {t}"
            )));
        }
        if self.max_runs_per_submitter == 0 {
            return Err(CoreError::invalid_argument(
                "runs per submitter: at least 1",
            ));
        }
        Ok(())
    }
}

/// Runs episodes for the episodes API. Cheap to clone (shared state).
#[derive(Clone)]
pub struct RunManager {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for RunManager {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunManager").finish_non_exhaustive()
    }
}

/// A fresh run id: `run-` and 16 hex digits (see [`fresh_id`]).
fn new_run_id() -> String {
    fresh_id("run")
}

impl RunManager {
    /// A manager over `store` and `executor` with the default [`RunSettings`].
    pub async fn start(
        store: Arc<dyn RunStore>,
        executor: Arc<dyn RunExecutor>,
    ) -> Result<RunManager, CoreError> {
        Self::start_with(store, executor, RunSettings::default()).await
    }

    /// A manager over `store` and `executor`, with its workers running on the current tokio
    /// runtime. Runs left queued or running by a previous process are queued again (oldest
    /// first, each with its submitter), skipping the episodes already stored. Settings out of
    /// range are `InvalidArgument`.
    pub async fn start_with(
        store: Arc<dyn RunStore>,
        executor: Arc<dyn RunExecutor>,
        settings: RunSettings,
    ) -> Result<RunManager, CoreError> {
        settings.validate()?;
        let workers = settings.workers;
        let inner = Arc::new(Inner {
            store,
            executor,
            settings,
            channels: Mutex::new(HashMap::new()),
            scheduler: Mutex::new(Scheduler::new()),
            active: Mutex::new(HashMap::new()),
            work: Notify::new(),
            draining: AtomicBool::new(false),
            workers: Mutex::new(Vec::new()),
        });
        // Unfinished runs, oldest first.
        let mut pending = Vec::new();
        let mut token = String::new();
        loop {
            let page = inner
                .store
                .list_runs(&[RunState::Queued, RunState::Running], 0, &token)
                .await?;
            pending.extend(page.runs);
            if page.next_page_token.is_empty() {
                break;
            }
            token = page.next_page_token;
        }
        pending.reverse();
        if !pending.is_empty() {
            tracing::info!(runs = pending.len(), "resuming unfinished runs");
        }
        for row in pending {
            let run_id = row.run_id.clone();
            if let Err(e) = inner.resume(row).await {
                inner.fail_run(&run_id, &e).await;
                inner.retire(&run_id);
            }
        }
        let handles = (0..workers)
            .map(|i| tokio::spawn(worker::work(Arc::clone(&inner), i)))
            .collect();
        *lock(&inner.workers) = handles;
        Ok(RunManager { inner })
    }

    /// Stops the workers gently: none takes another episode run; those in progress have
    /// `grace` to finish and be stored, then the rest are stopped as [`RunManager::shutdown`]
    /// stops them (their runs stay running in the store and are resumed, those episodes from
    /// their start, by the next [`RunManager::start`]). Returns how many episode runs were
    /// still going when the grace ended.
    pub async fn drain(&self, grace: Duration) -> usize {
        self.inner.draining.store(true, Ordering::SeqCst);
        self.inner.work.notify_waiters();
        let handles: Vec<JoinHandle<()>> = std::mem::take(&mut *lock(&self.inner.workers));
        let deadline = tokio::time::Instant::now() + grace;
        let mut handles = handles.into_iter();
        let mut late = Vec::new();
        while let Some(mut handle) = handles.next() {
            if tokio::time::timeout_at(deadline, &mut handle)
                .await
                .is_err()
            {
                late.push(handle);
                late.extend(handles.by_ref());
            }
        }
        let cut = late.iter().filter(|h| !h.is_finished()).count();
        for handle in &late {
            handle.abort();
        }
        for handle in late {
            let _ = handle.await;
        }
        if cut > 0 {
            tracing::warn!(
                cut,
                ?grace,
                "episode runs still going when the shutdown grace ended; they are run again on the next start"
            );
        }
        cut
    }

    /// Stops the workers at once (the runs in progress stay running in the store and are
    /// resumed by the next [`RunManager::start`]), as if the process had died.
    pub async fn shutdown(&self) {
        let handles: Vec<JoinHandle<()>> = std::mem::take(&mut *lock(&self.inner.workers));
        for handle in &handles {
            handle.abort();
        }
        for handle in handles {
            let _ = handle.await;
        }
    }

    /// What the executor offers.
    pub fn capabilities(&self) -> Capabilities {
        self.inner.executor.capabilities()
    }

    /// Starts a run for `submitter`: validates `request` (every field within its bound, see
    /// [`super::bounds`]) and resolves its episodes with the executor (bad input is an error
    /// and nothing is stored), then stores it queued and hands it to the queue. With a
    /// `request_id` already used, returns that run as it is now. A submitter with
    /// [`RunSettings::max_runs_per_submitter`] unfinished runs is `ResourceExhausted`.
    pub async fn submit(
        &self,
        request: SubmitRun,
        submitter: &Submitter,
    ) -> Result<RunView, CoreError> {
        let spec = request.to_spec()?;
        if !request.request_id.is_empty()
            && let Some(row) = self
                .inner
                .store
                .run_by_request_id(&request.request_id)
                .await?
        {
            return view(&row, Vec::new());
        }
        let max = self.inner.settings.max_runs_per_submitter;
        let unfinished = lock(&self.inner.scheduler).runs_of(submitter);
        if unfinished >= max {
            return Err(CoreError::resource_exhausted(format!(
                "this submitter has {unfinished} unfinished runs (queued or running), at most \
                 {max}: wait for one to end, or cancel one"
            )));
        }
        let episodes = self.inner.executor.resolve(&spec).await?;
        if episodes.is_empty() {
            return Err(CoreError::invalid_argument("the run selects no episodes"));
        }
        let total = check_episode_runs(episodes.len(), spec.repeats)?;
        let run = NewRun {
            run_id: new_run_id(),
            request_id: request.request_id.clone(),
            submitter: submitter.as_str().to_string(),
            label: request.label.clone(),
            spec_json: encode("the run spec", &spec)?,
            request_json: encode("the request", &request)?,
            episodes_json: encode("the episode list", &episodes)?,
            // At most MAX_EPISODE_RUNS.
            episodes_total: u32::try_from(total).unwrap_or(u32::MAX),
        };
        let (row, created) = self.inner.store.create_run(run).await?;
        if created {
            tracing::info!(run_id = %row.run_id, episodes = total, %submitter, "run submitted");
            self.inner.enqueue(
                &row.run_id,
                submitter.clone(),
                spec,
                episodes,
                HashSet::new(),
                Results::default(),
            );
        }
        view(&row, Vec::new())
    }

    /// Cancels a run: a queued or running run becomes cancelled (the episodes in progress are
    /// abandoned); a finished run is returned unchanged.
    pub async fn cancel(&self, run_id: &str) -> Result<RunView, CoreError> {
        check_id("run_id", run_id)?;
        // Unknown runs are NotFound before any channel is made for them.
        self.inner.store.get_run(run_id).await?;
        let channel = self.inner.channel(run_id);
        let publishing = channel.publish.lock().await;
        let (row, moved) = self
            .inner
            .store
            .set_run_state(
                run_id,
                RunState::Cancelled,
                None,
                &[RunState::Queued, RunState::Running],
            )
            .await?;
        let v = view(&row, Vec::new())?;
        if moved {
            tracing::info!(%run_id, "run cancelled");
            channel.cancel.send_replace(true);
            self.inner
                .emit(run_id, RunEventKind::Run(Box::new(v.clone())));
        }
        drop(publishing);
        if moved && lock(&self.inner.scheduler).stop(run_id) {
            self.inner.retire(run_id);
        } else if !lock(&self.inner.scheduler).contains(run_id) {
            // Not in the queue (a finished run): no channel to keep.
            self.inner.drop_idle_channel(run_id);
        }
        Ok(v)
    }
}
