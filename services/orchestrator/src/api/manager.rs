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
//! Each [`EpisodeRun`] is stored as it ends, keyed by `(run_id, episode_id, repeat)`, so a run
//! left queued or running by a previous process is resumed by [`RunManager::start`] (with its
//! submitter, in its place) without losing or repeating an episode. An episode that fails (its
//! `run_episode` is an error, or its record ends in an error) is tried once more after
//! [`RunSettings::retry_pause`], then stored as failed with its cause. Cancelling stops a run
//! at once (the episodes in progress are abandoned and not stored).

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tokio::sync::{Notify, broadcast, mpsc, watch};
use tokio::task::JoinHandle;
use tpmddn_api::{fresh_id, rfc3339};
use tpmddn_core::CoreError;
use tpmddn_core::runs::{NewRun, RunRow, RunState, RunStore};

use super::bounds::{check_episode_runs, check_id, check_page_size, check_top_down_px};
use super::model::{
    EpisodeRecordView, ErrorView, MetricsView, RunEvent, RunEventKind, RunList, RunView, SubmitRun,
};
use super::scheduler::Scheduler;
use super::submitter::Submitter;
use super::worker::{self, Results};
use crate::executor::{Capabilities, EpisodeRun, RunExecutor, RunSpec, TopDownPicture};

/// Events buffered per run for slow watchers (a watcher that falls further behind skips
/// events, never blocks the run).
const EVENT_BUFFER: usize = 1024;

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

/// What the manager and its workers share.
pub(super) struct Inner {
    pub(super) store: Arc<dyn RunStore>,
    pub(super) executor: Arc<dyn RunExecutor>,
    pub(super) settings: RunSettings,
    channels: Mutex<HashMap<String, Arc<RunChannel>>>,
    /// The fair queue of episode runs.
    pub(super) scheduler: Mutex<Scheduler>,
    /// The runs in the queue, what their workers need.
    active: Mutex<HashMap<String, Arc<ActiveRun>>>,
    /// Woken when the queue may have work (a run added or started).
    pub(super) work: Notify,
    /// Set by [`RunManager::drain`]: workers take no new episode run.
    pub(super) draining: AtomicBool,
    workers: Mutex<Vec<JoinHandle<()>>>,
}

/// A run in the queue: its spec and work list, and its stored results so far.
pub(super) struct ActiveRun {
    pub(super) spec: RunSpec,
    /// Episode ids in run order.
    pub(super) episodes: Vec<String>,
    /// The stored episode runs so far, for the measures and the final state.
    pub(super) results: Mutex<Results>,
}

/// Per-run broadcast of events and the cancellation signal.
pub(super) struct RunChannel {
    tx: broadcast::Sender<RunEvent>,
    /// The last sequence number handed out; events are sent while it is locked, so they
    /// reach receivers in sequence order.
    sequence: Mutex<u64>,
    /// Held across "store an ended episode, announce it, update the run" (and the final state,
    /// and a cancel) and across a watcher's "subscribe, read the run": a watcher's snapshot
    /// then counts an episode exactly when its `episode_finished` event does not reach that
    /// watcher (never both, never neither), and no episode is stored after a cancel.
    pub(super) publish: tokio::sync::Mutex<()>,
    /// `true` once the run is cancelled or failed: episodes in progress are abandoned.
    cancel: watch::Sender<bool>,
}

impl RunChannel {
    /// Whether the run was cancelled (or failed).
    pub(super) fn is_cancelled(&self) -> bool {
        *self.cancel.borrow()
    }

    /// Resolves once the run is cancelled (or failed).
    pub(super) async fn cancelled(&self) {
        let mut rx = self.cancel.subscribe();
        // The sender lives as long as `self`.
        let _ = rx.wait_for(|c| *c).await;
    }
}

pub(super) fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

pub(super) fn decode<T: serde::de::DeserializeOwned>(
    what: &str,
    json: &str,
) -> Result<T, CoreError> {
    serde_json::from_str(json)
        .map_err(|e| CoreError::internal(format!("stored {what} cannot be read: {e}")))
}

pub(super) fn encode<T: serde::Serialize>(what: &str, value: &T) -> Result<String, CoreError> {
    serde_json::to_string(value).map_err(|e| CoreError::internal(format!("encoding {what}: {e}")))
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
    /// more than [`super::bounds::MAX_TOP_DOWN_PX`]: `InvalidArgument`.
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
    async fn episode_runs(&self, run_id: &str) -> Result<Vec<EpisodeRun>, CoreError> {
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
pub(super) fn view(row: &RunRow, episodes: Vec<EpisodeRecordView>) -> Result<RunView, CoreError> {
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

impl Inner {
    /// The channel of `run_id` (made when missing).
    pub(super) fn channel(&self, run_id: &str) -> Arc<RunChannel> {
        let mut channels = lock(&self.channels);
        Arc::clone(channels.entry(run_id.to_string()).or_insert_with(|| {
            Arc::new(RunChannel {
                tx: broadcast::channel(EVENT_BUFFER).0,
                sequence: Mutex::new(0),
                publish: tokio::sync::Mutex::new(()),
                cancel: watch::Sender::new(false),
            })
        }))
    }

    /// Forgets the channel of a run that is not in the queue when nobody watches it.
    fn drop_idle_channel(&self, run_id: &str) {
        let mut channels = lock(&self.channels);
        if channels
            .get(run_id)
            .is_some_and(|c| c.tx.receiver_count() == 0)
        {
            channels.remove(run_id);
        }
    }

    /// The queued run `run_id`, if it is in the queue.
    pub(super) fn active(&self, run_id: &str) -> Option<Arc<ActiveRun>> {
        lock(&self.active).get(run_id).cloned()
    }

    fn next_sequence(&self, run_id: &str) -> u64 {
        let channel = self.channel(run_id);
        let mut seq = lock(&channel.sequence);
        *seq += 1;
        *seq
    }

    /// Broadcasts `event` for `run_id` with the next sequence number.
    pub(super) fn emit(&self, run_id: &str, event: RunEventKind) {
        let channel = self.channel(run_id);
        let mut seq = lock(&channel.sequence);
        *seq += 1;
        // No receivers is fine: nobody watches.
        let _ = channel.tx.send(RunEvent {
            run_id: run_id.to_string(),
            sequence: *seq,
            at_ms: now_ms(),
            event,
        });
    }

    /// Broadcasts the run as stored now.
    pub(super) async fn emit_run(&self, run_id: &str) -> Result<(), CoreError> {
        let row = self.store.get_run(run_id).await?;
        self.emit(run_id, RunEventKind::Run(Box::new(view(&row, Vec::new())?)));
        Ok(())
    }

    /// Puts a run in the queue: `stored` are the ordinals of its results stored before (a
    /// resumed run), `results` those results. Wakes the workers; returns whether the run has
    /// an episode run left.
    fn enqueue(
        &self,
        run_id: &str,
        submitter: Submitter,
        spec: RunSpec,
        episodes: Vec<String>,
        stored: HashSet<u32>,
        results: Results,
    ) -> bool {
        let repeats = spec.repeats.max(1);
        let count = episodes.len();
        self.channel(run_id);
        lock(&self.active).insert(
            run_id.to_string(),
            Arc::new(ActiveRun {
                spec,
                episodes,
                results: Mutex::new(results),
            }),
        );
        let pending = lock(&self.scheduler).add(run_id, submitter, count, repeats, stored);
        self.work.notify_waiters();
        pending
    }

    /// Queues a run left unfinished by a previous process, with what it stored; one whose
    /// every episode was stored gets its final state now.
    async fn resume(&self, row: RunRow) -> Result<(), CoreError> {
        let spec: RunSpec = decode("run spec", &row.spec_json)?;
        let episodes: Vec<String> = decode("episode list", &row.episodes_json)?;
        let repeats = spec.repeats.max(1);
        // Ordinals by key, so that results are matched to the work list whatever ordinal
        // they were stored with.
        let mut ordinal_of: HashMap<(&str, u32), u32> = HashMap::new();
        for (i, id) in episodes.iter().enumerate() {
            for r in 0..repeats {
                let o = u32::try_from(i)
                    .ok()
                    .and_then(|i| i.checked_mul(repeats))
                    .and_then(|o| o.checked_add(r))
                    .unwrap_or(u32::MAX);
                ordinal_of.entry((id.as_str(), r)).or_insert(o);
            }
        }
        let mut stored = HashSet::new();
        let mut results = Results::default();
        for r in self.store.episode_results(&row.run_id).await? {
            let run: EpisodeRun = decode("episode result", &r.result_json)?;
            if let Some(&o) = ordinal_of.get(&(r.episode_id.as_str(), r.repeat)) {
                stored.insert(o);
                results.add(&run);
            }
        }
        drop(ordinal_of);
        if !stored.is_empty() {
            tracing::info!(run_id = %row.run_id, stored = stored.len(), "resuming run");
        }
        let submitter = Submitter::from_stored(&row.submitter);
        if !self.enqueue(&row.run_id, submitter, spec, episodes, stored, results) {
            // Everything was stored before the previous process could end the run.
            worker::finalize(self, &row.run_id).await;
        }
        Ok(())
    }

    /// Marks `run_id` failed with `error` (if it is still queued or running), stops handing
    /// out its episodes and abandons those in progress.
    pub(super) async fn fail_run(&self, run_id: &str, error: &CoreError) {
        tracing::error!(%run_id, kind = %error.kind, error = %error.message, "run failed");
        lock(&self.scheduler).stop(run_id);
        // A later run of the same submitter may have been waiting for this one to start.
        self.work.notify_waiters();
        let channel = self.channel(run_id);
        let publishing = channel.publish.lock().await;
        channel.cancel.send_replace(true);
        let failed = self
            .store
            .set_run_state(
                run_id,
                RunState::Failed,
                Some(error),
                &[RunState::Queued, RunState::Running],
            )
            .await;
        if failed.is_ok() {
            let _ = self.emit_run(run_id).await;
        }
        drop(publishing);
    }

    /// Forgets a run that left the queue (ended, stopped with nothing in flight). Watchers
    /// already subscribed drain what was sent; later ones start afresh.
    pub(super) fn retire(&self, run_id: &str) {
        lock(&self.scheduler).remove(run_id);
        lock(&self.active).remove(run_id);
        lock(&self.channels).remove(run_id);
    }
}
