//! What the run manager and its workers share: the queue's runs, each run's event channel and
//! cancel signal, and the bookkeeping of events, enqueueing, resuming and failing runs.

use std::collections::{HashMap, HashSet};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, PoisonError};

use tokio::sync::{Notify, broadcast, watch};
use tokio::task::JoinHandle;
use tpmddn_core::CoreError;
use tpmddn_core::runs::{RunRow, RunState, RunStore};

use super::super::model::{RunEvent, RunEventKind};
use super::super::scheduler::Scheduler;
use super::super::submitter::Submitter;
use super::super::worker::{self, Results};
use super::{RunSettings, view};
use crate::executor::{EpisodeRun, RunExecutor, RunSpec};

/// What the manager and its workers share.
pub(in crate::api) struct Inner {
    pub(in crate::api) store: Arc<dyn RunStore>,
    pub(in crate::api) executor: Arc<dyn RunExecutor>,
    pub(in crate::api) settings: RunSettings,
    pub(in crate::api) channels: Mutex<HashMap<String, Arc<RunChannel>>>,
    /// The fair queue of episode runs.
    pub(in crate::api) scheduler: Mutex<Scheduler>,
    /// The runs in the queue, what their workers need.
    pub(in crate::api) active: Mutex<HashMap<String, Arc<ActiveRun>>>,
    /// Woken when the queue may have work (a run added or started).
    pub(in crate::api) work: Notify,
    /// Set by [`RunManager::drain`]: workers take no new episode run.
    pub(in crate::api) draining: AtomicBool,
    pub(in crate::api) workers: Mutex<Vec<JoinHandle<()>>>,
}

/// A run in the queue: its spec and work list, and its stored results so far.
pub(in crate::api) struct ActiveRun {
    pub(in crate::api) spec: RunSpec,
    /// Episode ids in run order.
    pub(in crate::api) episodes: Vec<String>,
    /// The stored episode runs so far, for the measures and the final state.
    pub(in crate::api) results: Mutex<Results>,
}

/// Per-run broadcast of events and the cancellation signal.
pub(in crate::api) struct RunChannel {
    pub(in crate::api) tx: broadcast::Sender<RunEvent>,
    /// The last sequence number handed out; events are sent while it is locked, so they
    /// reach receivers in sequence order.
    pub(in crate::api) sequence: Mutex<u64>,
    /// Held across "store an ended episode, announce it, update the run" (and the final state,
    /// and a cancel) and across a watcher's "subscribe, read the run": a watcher's snapshot
    /// then counts an episode exactly when its `episode_finished` event does not reach that
    /// watcher (never both, never neither), and no episode is stored after a cancel.
    pub(in crate::api) publish: tokio::sync::Mutex<()>,
    /// `true` once the run is cancelled or failed: episodes in progress are abandoned.
    pub(in crate::api) cancel: watch::Sender<bool>,
}

impl RunChannel {
    /// Whether the run was cancelled (or failed).
    pub(in crate::api) fn is_cancelled(&self) -> bool {
        *self.cancel.borrow()
    }

    /// Resolves once the run is cancelled (or failed).
    pub(in crate::api) async fn cancelled(&self) {
        let mut rx = self.cancel.subscribe();
        // The sender lives as long as `self`.
        let _ = rx.wait_for(|c| *c).await;
    }
}

pub(in crate::api) use tpmddn_api::now_ms;

pub(in crate::api) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

pub(in crate::api) fn decode<T: serde::de::DeserializeOwned>(
    what: &str,
    json: &str,
) -> Result<T, CoreError> {
    serde_json::from_str(json)
        .map_err(|e| CoreError::internal(format!("stored {what} cannot be read: {e}")))
}

pub(in crate::api) fn encode<T: serde::Serialize>(
    what: &str,
    value: &T,
) -> Result<String, CoreError> {
    serde_json::to_string(value).map_err(|e| CoreError::internal(format!("encoding {what}: {e}")))
}

/// Events buffered per run for slow watchers (a watcher that falls further behind skips
/// events, never blocks the run).
pub(in crate::api) const EVENT_BUFFER: usize = 1024;

impl Inner {
    /// The channel of `run_id` (made when missing).
    pub(in crate::api) fn channel(&self, run_id: &str) -> Arc<RunChannel> {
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
    pub(in crate::api) fn drop_idle_channel(&self, run_id: &str) {
        let mut channels = lock(&self.channels);
        if channels
            .get(run_id)
            .is_some_and(|c| c.tx.receiver_count() == 0)
        {
            channels.remove(run_id);
        }
    }

    /// The queued run `run_id`, if it is in the queue.
    pub(in crate::api) fn active(&self, run_id: &str) -> Option<Arc<ActiveRun>> {
        lock(&self.active).get(run_id).cloned()
    }

    pub(in crate::api) fn next_sequence(&self, run_id: &str) -> u64 {
        let channel = self.channel(run_id);
        let mut seq = lock(&channel.sequence);
        *seq += 1;
        *seq
    }

    /// Broadcasts `event` for `run_id` with the next sequence number.
    pub(in crate::api) fn emit(&self, run_id: &str, event: RunEventKind) {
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
    pub(in crate::api) async fn emit_run(&self, run_id: &str) -> Result<(), CoreError> {
        let row = self.store.get_run(run_id).await?;
        self.emit(run_id, RunEventKind::Run(Box::new(view(&row, Vec::new())?)));
        Ok(())
    }

    /// Puts a run in the queue: `stored` are the ordinals of its results stored before (a
    /// resumed run), `results` those results. Wakes the workers; returns whether the run has
    /// an episode run left.
    pub(in crate::api) fn enqueue(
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
    pub(in crate::api) async fn resume(&self, row: RunRow) -> Result<(), CoreError> {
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
    pub(in crate::api) async fn fail_run(&self, run_id: &str, error: &CoreError) {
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
    pub(in crate::api) fn retire(&self, run_id: &str) {
        lock(&self.scheduler).remove(run_id);
        lock(&self.active).remove(run_id);
        lock(&self.channels).remove(run_id);
    }
}
