//! [`RunManager`]: accepts runs, runs their episodes in the background through a
//! [`RunExecutor`], persists every ended episode in a [`RunStore`], and broadcasts progress to
//! watchers.
//!
//! One run at a time, its episodes one after another (episode-major: every repeat of an
//! episode, then the next episode). Each [`EpisodeRun`] is stored as it ends, keyed by
//! `(run_id, episode_id, repeat)`, so a run left queued or running by a previous process is
//! resumed by [`RunManager::start`] without losing or repeating an episode. An episode whose
//! `run_episode` fails is tried once more, then recorded as an error record (stop reason
//! `error`) and the run goes on. Cancelling stops the run at once (the episode in progress is
//! abandoned and not stored).

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use tokio::sync::{Notify, broadcast, mpsc};
use tokio::task::JoinHandle;
use tpmddn_api::{fresh_id, rfc3339};
use tpmddn_bench::record::EpisodeRecord;
use tpmddn_core::CoreError;
use tpmddn_core::runs::{EpisodeResultRow, NewRun, RunRow, RunState, RunStore};
use tracing::Instrument;

use super::model::{
    EpisodeRecordView, ErrorView, MetricsView, RunEvent, RunEventKind, RunList, RunView, SubmitRun,
    metrics_of,
};
use crate::executor::{
    Capabilities, EpisodeEvent, EpisodeRun, EpisodeSelection, RunExecutor, RunSpec, TopDownPicture,
};

/// Events buffered per run for slow watchers (a watcher that falls further behind skips
/// events, never blocks the run).
const EVENT_BUFFER: usize = 1024;

/// Attempts of one episode before it is recorded as failed.
const EPISODE_ATTEMPTS: u32 = 2;

/// Default longest side of a top-down picture, pixels.
pub const DEFAULT_TOP_DOWN_PX: u32 = 800;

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

struct Inner {
    store: Arc<dyn RunStore>,
    executor: Arc<dyn RunExecutor>,
    queue: mpsc::UnboundedSender<String>,
    channels: Mutex<HashMap<String, Arc<RunChannel>>>,
    worker: Mutex<Option<JoinHandle<()>>>,
}

/// Per-run broadcast of events and the cancellation signal.
struct RunChannel {
    tx: broadcast::Sender<RunEvent>,
    /// The last sequence number handed out; events are sent while it is locked, so they
    /// reach receivers in sequence order.
    sequence: Mutex<u64>,
    /// Held across "store an ended episode, announce it" and across a watcher's "subscribe,
    /// read the run": a watcher's snapshot then counts an episode exactly when its
    /// `episode_finished` event does not reach that watcher (never both, never neither).
    publish: tokio::sync::Mutex<()>,
    cancelled: AtomicBool,
    cancel: Notify,
}

fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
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

/// A fresh run id: `run-` and 16 hex digits (see [`fresh_id`]).
fn new_run_id() -> String {
    fresh_id("run")
}

/// The record of an episode that could not be run at all.
fn failed_episode(
    spec: &RunSpec,
    episode_id: &str,
    repeat: u32,
    error: &CoreError,
    wall_s: f64,
) -> EpisodeRun {
    let instruction = match &spec.selection {
        EpisodeSelection::Custom(c) => c.instruction.clone(),
        EpisodeSelection::Dataset { .. } => String::new(),
    };
    let mut record = EpisodeRecord::failed(
        episode_id,
        None,
        spec.method.name(),
        repeat,
        spec.max_steps.unwrap_or(0),
        error.message.clone(),
        error.kind,
    );
    record.instruction = instruction;
    record.wall_time_s = wall_s;
    EpisodeRun::failed(record)
}

impl RunManager {
    /// A manager over `store` and `executor`, with its worker running on the current tokio
    /// runtime. Runs left queued or running by a previous process are resumed (oldest
    /// first), skipping the episodes already stored.
    pub async fn start(
        store: Arc<dyn RunStore>,
        executor: Arc<dyn RunExecutor>,
    ) -> Result<RunManager, CoreError> {
        let (queue, rx) = mpsc::unbounded_channel();
        let inner = Arc::new(Inner {
            store,
            executor,
            queue,
            channels: Mutex::new(HashMap::new()),
            worker: Mutex::new(None),
        });
        // Unfinished runs, oldest first.
        let mut pending = Vec::new();
        let mut token = String::new();
        loop {
            let page = inner
                .store
                .list_runs(&[RunState::Queued, RunState::Running], 0, &token)
                .await?;
            pending.extend(page.runs.into_iter().map(|r| r.run_id));
            if page.next_page_token.is_empty() {
                break;
            }
            token = page.next_page_token;
        }
        pending.reverse();
        if !pending.is_empty() {
            tracing::info!(runs = pending.len(), "resuming unfinished runs");
        }
        for id in pending {
            // The receiver is alive (it is in this scope).
            let _ = inner.queue.send(id);
        }
        let worker = tokio::spawn(worker(Arc::clone(&inner), rx));
        *lock(&inner.worker) = Some(worker);
        Ok(RunManager { inner })
    }

    /// Stops the background worker at once (the run in progress stays running in the store
    /// and is resumed by the next [`RunManager::start`]), as if the process had died.
    pub async fn shutdown(&self) {
        let handle = lock(&self.inner.worker).take();
        if let Some(handle) = handle {
            handle.abort();
            let _ = handle.await;
        }
    }

    /// What the executor offers.
    pub fn capabilities(&self) -> Capabilities {
        self.inner.executor.capabilities()
    }

    /// Starts a run: validates `request` and resolves its episodes with the executor (bad
    /// input is an error and nothing is stored), then stores it queued and hands it to the
    /// worker. With a `request_id` already used, returns that run as it is now.
    pub async fn submit(&self, request: SubmitRun) -> Result<RunView, CoreError> {
        let spec = request.to_spec()?;
        let episodes = self.inner.executor.resolve(&spec).await?;
        if episodes.is_empty() {
            return Err(CoreError::invalid_argument("the run selects no episodes"));
        }
        let total = u32::try_from(episodes.len())
            .ok()
            .and_then(|n| n.checked_mul(spec.repeats))
            .ok_or_else(|| CoreError::invalid_argument("too many episodes × repeats"))?;
        let run = NewRun {
            run_id: new_run_id(),
            request_id: request.request_id.clone(),
            label: request.label.clone(),
            spec_json: encode("the run spec", &spec)?,
            request_json: encode("the request", &request)?,
            episodes_json: encode("the episode list", &episodes)?,
            episodes_total: total,
        };
        let (row, created) = self.inner.store.create_run(run).await?;
        if created {
            tracing::info!(run_id = %row.run_id, episodes = total, "run submitted");
            self.inner
                .queue
                .send(row.run_id.clone())
                .map_err(|_| CoreError::unavailable("the run worker has stopped"))?;
        }
        view(&row, Vec::new())
    }

    /// A page of runs, newest first (without episode records).
    pub async fn list(
        &self,
        states: &[RunState],
        page_size: u32,
        page_token: &str,
    ) -> Result<RunList, CoreError> {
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

    /// Cancels a run: a queued or running run becomes cancelled (the episode in progress is
    /// abandoned); a finished run is returned unchanged.
    pub async fn cancel(&self, run_id: &str) -> Result<RunView, CoreError> {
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
        if moved {
            tracing::info!(%run_id, "run cancelled");
            let channel = self.inner.channel(run_id);
            channel.cancelled.store(true, Ordering::SeqCst);
            channel.cancel.notify_one();
            let v = view(&row, Vec::new())?;
            self.inner
                .emit(run_id, RunEventKind::Run(Box::new(v.clone())));
            return Ok(v);
        }
        view(&row, Vec::new())
    }

    /// The stored result of one episode run.
    pub async fn episode(
        &self,
        run_id: &str,
        episode_id: &str,
        repeat: u32,
    ) -> Result<EpisodeRun, CoreError> {
        let row = self
            .inner
            .store
            .episode_result(run_id, episode_id, repeat)
            .await?;
        decode("episode result", &row.result_json)
    }

    /// The top-down picture of one episode run; `max_side_px` 0: [`DEFAULT_TOP_DOWN_PX`].
    pub async fn top_down(
        &self,
        run_id: &str,
        episode_id: &str,
        repeat: u32,
        max_side_px: u32,
    ) -> Result<TopDownPicture, CoreError> {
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
        self.inner.store.get_run(run_id).await?;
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
        let (tx, out) = mpsc::channel(64);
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
fn view(row: &RunRow, episodes: Vec<EpisodeRecordView>) -> Result<RunView, CoreError> {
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
    fn channel(&self, run_id: &str) -> Arc<RunChannel> {
        let mut channels = lock(&self.channels);
        Arc::clone(channels.entry(run_id.to_string()).or_insert_with(|| {
            Arc::new(RunChannel {
                tx: broadcast::channel(EVENT_BUFFER).0,
                sequence: Mutex::new(0),
                publish: tokio::sync::Mutex::new(()),
                cancelled: AtomicBool::new(false),
                cancel: Notify::new(),
            })
        }))
    }

    fn next_sequence(&self, run_id: &str) -> u64 {
        let channel = self.channel(run_id);
        let mut seq = lock(&channel.sequence);
        *seq += 1;
        *seq
    }

    /// Broadcasts `event` for `run_id` with the next sequence number.
    fn emit(&self, run_id: &str, event: RunEventKind) {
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

    async fn emit_run(&self, run_id: &str) -> Result<(), CoreError> {
        let row = self.store.get_run(run_id).await?;
        self.emit(run_id, RunEventKind::Run(Box::new(view(&row, Vec::new())?)));
        Ok(())
    }
}

async fn worker(inner: Arc<Inner>, mut rx: mpsc::UnboundedReceiver<String>) {
    while let Some(run_id) = rx.recv().await {
        let span = tracing::info_span!("run", %run_id);
        if let Err(e) = drive(&inner, &run_id).instrument(span).await {
            tracing::error!(%run_id, kind = %e.kind, error = %e.message, "run failed");
            let failed = inner
                .store
                .set_run_state(
                    &run_id,
                    RunState::Failed,
                    Some(&e),
                    &[RunState::Queued, RunState::Running],
                )
                .await;
            if failed.is_ok() {
                let _ = inner.emit_run(&run_id).await;
            }
        }
        // Watchers already subscribed drain what was sent; later ones start afresh.
        lock(&inner.channels).remove(&run_id);
    }
}

/// Runs (or resumes) one run to its end.
async fn drive(inner: &Inner, run_id: &str) -> Result<(), CoreError> {
    let row = inner.store.get_run(run_id).await?;
    if row.state.is_terminal() {
        return Ok(());
    }
    let spec: RunSpec = decode("run spec", &row.spec_json)?;
    let episodes: Vec<String> = decode("episode list", &row.episodes_json)?;
    let (_, moved) = inner
        .store
        .set_run_state(
            run_id,
            RunState::Running,
            None,
            &[RunState::Queued, RunState::Running],
        )
        .await?;
    if !moved {
        return Ok(()); // cancelled meanwhile
    }
    inner.emit_run(run_id).await?;
    let channel = inner.channel(run_id);

    let stored = inner.store.episode_results(run_id).await?;
    let done: HashSet<(String, u32)> = stored
        .iter()
        .map(|r| (r.episode_id.clone(), r.repeat))
        .collect();
    let mut runs: Vec<EpisodeRun> = stored
        .iter()
        .map(|r| decode("episode result", &r.result_json))
        .collect::<Result<_, _>>()?;
    if !done.is_empty() {
        tracing::info!(%run_id, stored = done.len(), "resuming run");
    }
    let repeats = spec.repeats.max(1);
    'episodes: for (i, episode_id) in episodes.iter().enumerate() {
        for repeat in 0..repeats {
            if done.contains(&(episode_id.clone(), repeat)) {
                continue;
            }
            if channel.cancelled.load(Ordering::SeqCst) {
                break 'episodes;
            }
            let Some(run) = run_one(inner, &channel, &spec, run_id, episode_id, repeat).await
            else {
                break 'episodes; // cancelled mid-episode
            };
            let ordinal = u32::try_from(i)
                .ok()
                .and_then(|i| i.checked_mul(repeats))
                .and_then(|o| o.checked_add(repeat))
                .unwrap_or(u32::MAX);
            let publishing = channel.publish.lock().await;
            inner
                .store
                .put_episode_result(EpisodeResultRow {
                    run_id: run_id.to_string(),
                    episode_id: episode_id.clone(),
                    repeat,
                    ordinal,
                    result_json: encode("the episode result", &run)?,
                    finished_ms: 0,
                })
                .await?;
            inner.emit(
                run_id,
                RunEventKind::EpisodeFinished(Box::new(EpisodeRecordView::from(&run))),
            );
            drop(publishing);
            runs.push(run);
            let metrics = metrics_of(&runs);
            inner
                .store
                .set_run_summary(run_id, &encode("the run metrics", &metrics)?)
                .await?;
            inner.emit_run(run_id).await?;
        }
    }
    let (_, moved) = inner
        .store
        .set_run_state(run_id, RunState::Succeeded, None, &[RunState::Running])
        .await?;
    if moved {
        tracing::info!(%run_id, "run succeeded");
    }
    // Cancelled runs were reported by `cancel`; report the end either way.
    inner.emit_run(run_id).await
}

/// Runs one episode (retrying once); `None` when the run was cancelled meanwhile.
async fn run_one(
    inner: &Inner,
    channel: &RunChannel,
    spec: &RunSpec,
    run_id: &str,
    episode_id: &str,
    repeat: u32,
) -> Option<EpisodeRun> {
    let started = Instant::now();
    let mut last_error = CoreError::internal("the episode was not run");
    for attempt in 1..=EPISODE_ATTEMPTS {
        let (tx, mut events) = mpsc::unbounded_channel::<EpisodeEvent>();
        let span = tracing::info_span!("episode", %run_id, %episode_id, repeat, attempt);
        let run = inner
            .executor
            .run_episode(spec, episode_id, repeat, Some(tx))
            .instrument(span);
        tokio::pin!(run);
        let mut events_open = true;
        let outcome = loop {
            tokio::select! {
                biased;
                () = channel.cancel.notified() => break None,
                event = events.recv(), if events_open => match event {
                    Some(e) => inner.emit(run_id, event_kind(e)),
                    None => events_open = false,
                },
                result = &mut run => {
                    // Events sent before the episode ended, in order; later ones (from a
                    // task the executor left behind) are dropped with the receiver.
                    while let Ok(e) = events.try_recv() {
                        inner.emit(run_id, event_kind(e));
                    }
                    break Some(result);
                }
            }
        };
        match outcome {
            None => return None,
            Some(Ok(run)) => return Some(run),
            Some(Err(e)) => {
                tracing::warn!(%run_id, %episode_id, repeat, attempt, kind = %e.kind,
                    error = %e.message, "episode could not be run");
                last_error = e;
            }
        }
        if channel.cancelled.load(Ordering::SeqCst) {
            return None;
        }
    }
    Some(failed_episode(
        spec,
        episode_id,
        repeat,
        &last_error,
        started.elapsed().as_secs_f64(),
    ))
}

fn event_kind(e: EpisodeEvent) -> RunEventKind {
    match e {
        EpisodeEvent::Started {
            episode_id,
            repeat,
            subtasks,
        } => RunEventKind::EpisodeStarted {
            episode_id,
            repeat,
            subtasks,
        },
        EpisodeEvent::Step {
            episode_id,
            repeat,
            step,
        } => RunEventKind::EpisodeStep {
            episode_id,
            repeat,
            step,
        },
        EpisodeEvent::Status {
            episode_id,
            repeat,
            judgement,
        } => RunEventKind::Status {
            episode_id,
            repeat,
            judgement,
        },
    }
}
