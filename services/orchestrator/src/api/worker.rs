//! The run workers of a [`super::RunManager`]: each takes the next episode run from the fair
//! queue ([`super::scheduler`]), runs it through the executor (trying a failed one once more),
//! stores it, and gives a run whose last episode ended its final state: `succeeded` with no
//! failed episode, `degraded` with some, `failed` with more than the threshold
//! ([`verdict`]).

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

use tokio::sync::mpsc;
use tpmddn_bench::record::{EpisodeRecord, Metrics, StopReason};
use tpmddn_core::decision::ReasonerUsage;
use tpmddn_core::runs::{EpisodeResultRow, RunState};
use tpmddn_core::{CoreError, ErrorKind};
use tracing::Instrument;

use super::manager::{ActiveRun, Inner, RunChannel, encode, lock};
use super::model::{EpisodeRecordView, MetricsView, RunEventKind};
use super::scheduler::{Finish, Pick};
use crate::executor::{EpisodeEvent, EpisodeRun, EpisodeSelection, RunSpec};

/// Attempts of one episode before it is stored as failed.
pub const EPISODE_ATTEMPTS: u32 = 2;

/// The stored results of a run so far, as its measures and final state need them.
#[derive(Debug, Default)]
pub(super) struct Results {
    /// Each stored episode run's record, without its action list.
    records: Vec<EpisodeRecord>,
    /// Their reasoner cost, summed.
    usage: ReasonerUsage,
}

impl Results {
    /// Adds a stored episode run.
    pub(super) fn add(&mut self, run: &EpisodeRun) {
        let mut record = run.record.clone();
        record.actions = Vec::new();
        self.records.push(record);
        self.usage.add(&run.usage);
    }

    fn metrics(&self) -> MetricsView {
        MetricsView {
            metrics: Metrics::from_records(&self.records),
            usage: self.usage.clone(),
        }
    }
}

/// Whether an episode run failed: it could not be run, or an error ended it.
pub fn is_failure(record: &EpisodeRecord) -> bool {
    record.stop_reason == StopReason::Error || record.error.is_some()
}

/// The final state of a run whose every episode ended with `records`: `Succeeded` when none
/// failed; `Degraded` when some did, but no more than `threshold` (a fraction) of them;
/// otherwise `Failed`, with an error saying how many failed and their most common cause (of
/// that cause's kind; ties go to the cause met first).
pub fn verdict(records: &[EpisodeRecord], threshold: f64) -> (RunState, Option<CoreError>) {
    let total = records.len();
    let failed: Vec<&EpisodeRecord> = records.iter().filter(|r| is_failure(r)).collect();
    if failed.is_empty() {
        return (RunState::Succeeded, None);
    }
    if failed.len() as f64 <= threshold * total as f64 {
        return (RunState::Degraded, None);
    }
    let mut counts: HashMap<(ErrorKind, &str), (usize, usize)> = HashMap::new();
    for (i, r) in failed.iter().enumerate() {
        let kind = r.error_kind.unwrap_or(ErrorKind::Internal);
        let message = r.error.as_deref().unwrap_or("no cause recorded");
        counts.entry((kind, message)).or_insert((0, i)).0 += 1;
    }
    let ((kind, message), (n, _)) = counts
        .into_iter()
        .max_by(|a, b| a.1.0.cmp(&b.1.0).then(b.1.1.cmp(&a.1.1)))
        .unwrap_or(((ErrorKind::Internal, "no cause recorded"), (0, 0)));
    let error = CoreError::new(
        kind,
        format!(
            "{} of {total} episode runs failed, more than the failed-episode threshold \
             ({threshold} of them); the most common cause, of {n}: {message}",
            failed.len()
        ),
    );
    (RunState::Failed, Some(error))
}

/// One worker: takes episode runs from the queue until the task is aborted, or the manager
/// drains (then it ends after the episode run in progress).
pub(super) async fn work(inner: Arc<Inner>, index: usize) {
    loop {
        let Some(pick) = next_pick(&inner).await else {
            return;
        };
        let run_id = pick.run_id.clone();
        let span = tracing::info_span!("run", %run_id, worker = index);
        run_pick(&inner, pick).instrument(span).await;
        let finish = lock(&inner.scheduler).finished(&run_id);
        match finish {
            Finish::Going => {}
            Finish::Complete => finalize(&inner, &run_id).await,
            Finish::Retire => inner.retire(&run_id),
        }
    }
}

/// The next episode run to start, waiting until there is one; `None` once the manager drains.
async fn next_pick(inner: &Inner) -> Option<Pick> {
    loop {
        // Registered before looking, so that work added meanwhile (or the drain) wakes this
        // worker.
        let notified = inner.work.notified();
        tokio::pin!(notified);
        notified.as_mut().enable();
        if inner.draining.load(Ordering::SeqCst) {
            return None;
        }
        if let Some(pick) = lock(&inner.scheduler).take_next() {
            return Some(pick);
        }
        notified.await;
    }
}

/// Runs and stores one episode run (moving its run to running first when it is the run's
/// first); a store failure fails the run.
async fn run_pick(inner: &Inner, pick: Pick) {
    let run_id = pick.run_id.as_str();
    let Some(active) = inner.active(run_id) else {
        return;
    };
    if pick.first {
        match start_run(inner, run_id).await {
            Ok(true) => {}
            Ok(false) => return,
            Err(e) => {
                inner.fail_run(run_id, &e).await;
                return;
            }
        }
    }
    let Some(episode_id) = active.episodes.get(pick.index) else {
        let e = CoreError::internal(format!(
            "episode {} of a run of {} episodes",
            pick.index,
            active.episodes.len()
        ));
        inner.fail_run(run_id, &e).await;
        return;
    };
    let channel = inner.channel(run_id);
    let Some(run) = run_one(
        inner,
        &channel,
        &active.spec,
        run_id,
        episode_id,
        pick.repeat,
    )
    .await
    else {
        return; // cancelled mid-episode
    };
    if let Err(e) = persist(inner, &active, &channel, &pick, episode_id, run).await {
        inner.fail_run(run_id, &e).await;
    }
}

/// Moves a run to running (its first episode starts); `false` when it was cancelled
/// meanwhile (then nothing more of it is handed out).
async fn start_run(inner: &Inner, run_id: &str) -> Result<bool, CoreError> {
    let channel = inner.channel(run_id);
    let publishing = channel.publish.lock().await;
    let (_, moved) = inner
        .store
        .set_run_state(
            run_id,
            RunState::Running,
            None,
            &[RunState::Queued, RunState::Running],
        )
        .await?;
    if moved {
        inner.emit_run(run_id).await?;
    }
    drop(publishing);
    {
        let mut scheduler = lock(&inner.scheduler);
        if moved {
            scheduler.started(run_id);
        } else {
            scheduler.stop(run_id);
        }
    }
    inner.work.notify_waiters();
    Ok(moved)
}

/// Stores an ended episode run, announces it and updates the run's measures, unless the run
/// was cancelled meanwhile.
async fn persist(
    inner: &Inner,
    active: &ActiveRun,
    channel: &RunChannel,
    pick: &Pick,
    episode_id: &str,
    run: EpisodeRun,
) -> Result<(), CoreError> {
    let run_id = pick.run_id.as_str();
    let _publishing = channel.publish.lock().await;
    if channel.is_cancelled() {
        return Ok(());
    }
    inner
        .store
        .put_episode_result(EpisodeResultRow {
            run_id: run_id.to_string(),
            episode_id: episode_id.to_string(),
            repeat: pick.repeat,
            ordinal: pick.ordinal,
            result_json: encode("the episode result", &run)?,
            failed: is_failure(&run.record),
            finished_ms: 0,
        })
        .await?;
    inner.emit(
        run_id,
        RunEventKind::EpisodeFinished(Box::new(EpisodeRecordView::from(&run))),
    );
    let metrics = {
        let mut results = lock(&active.results);
        results.add(&run);
        results.metrics()
    };
    inner
        .store
        .set_run_summary(run_id, &encode("the run metrics", &metrics)?)
        .await?;
    inner.emit_run(run_id).await
}

/// Gives a run whose every episode ended its final state ([`verdict`]), announces it and
/// takes the run out of the queue.
pub(super) async fn finalize(inner: &Inner, run_id: &str) {
    let Some(active) = inner.active(run_id) else {
        inner.retire(run_id);
        return;
    };
    let (state, error) = verdict(
        &lock(&active.results).records,
        inner.settings.failed_episode_threshold,
    );
    let channel = inner.channel(run_id);
    {
        let _publishing = channel.publish.lock().await;
        match inner
            .store
            .set_run_state(
                run_id,
                state,
                error.as_ref(),
                &[RunState::Running, RunState::Queued],
            )
            .await
        {
            Ok((row, true)) => tracing::info!(
                %run_id,
                state = %row.state,
                failed = row.episodes_failed,
                "run ended"
            ),
            Ok((_, false)) => {} // cancelled meanwhile: reported by the cancel
            Err(e) => tracing::error!(
                %run_id, kind = %e.kind, error = %e.message,
                "the run's final state could not be stored (it is given again on restart)"
            ),
        }
        let _ = inner.emit_run(run_id).await;
    }
    inner.retire(run_id);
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

/// Runs one episode, trying a failed one (an error, or a record that an error ended) once
/// more after the retry pause; `None` when the run was cancelled meanwhile. After the last
/// attempt a failure is returned as its record (stop reason `error`, with the cause).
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
    let mut last_record = None;
    for attempt in 1..=EPISODE_ATTEMPTS {
        if attempt > 1 && !inner.settings.retry_pause.is_zero() {
            tokio::select! {
                biased;
                () = channel.cancelled() => return None,
                () = tokio::time::sleep(inner.settings.retry_pause) => {}
            }
        }
        if channel.is_cancelled() {
            return None;
        }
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
                () = channel.cancelled() => break None,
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
            Some(Ok(run)) if !is_failure(&run.record) => return Some(run),
            Some(Ok(run)) => {
                tracing::warn!(%run_id, %episode_id, repeat, attempt,
                    error = run.record.error.as_deref().unwrap_or(""), "an error ended the episode");
                last_record = Some(run);
            }
            Some(Err(e)) => {
                tracing::warn!(%run_id, %episode_id, repeat, attempt, kind = %e.kind,
                    error = %e.message, "episode could not be run");
                last_error = e;
                last_record = None;
            }
        }
    }
    Some(last_record.unwrap_or_else(|| {
        failed_episode(
            spec,
            episode_id,
            repeat,
            &last_error,
            started.elapsed().as_secs_f64(),
        )
    }))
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

#[cfg(test)]
mod tests {
    use super::*;
    use tpmddn_core::AgentPose;

    fn record(i: usize, error: Option<(&str, ErrorKind)>) -> EpisodeRecord {
        let mut r = EpisodeRecord::unscored(&format!("ep-{i}"), None, "random", 0, 50);
        r.start_pose = AgentPose::new(0.0, 0.0, 0.0);
        if let Some((message, kind)) = error {
            r = EpisodeRecord::failed(&r.episode_id, None, "random", 0, 50, message.into(), kind);
        }
        r
    }

    #[test]
    fn no_failure_succeeds_some_degrade_and_more_than_the_threshold_fail() {
        let ok: Vec<EpisodeRecord> = (0..4).map(|i| record(i, None)).collect();
        assert_eq!(verdict(&ok, 0.5), (RunState::Succeeded, None));
        let mut some = ok.clone();
        some[1] = record(1, Some(("tcp connect error", ErrorKind::Unavailable)));
        some[2] = record(2, Some(("tcp connect error", ErrorKind::Unavailable)));
        // 2 of 4 is not more than half.
        assert_eq!(verdict(&some, 0.5), (RunState::Degraded, None));
        // ...but more than a quarter.
        let (state, error) = verdict(&some, 0.25);
        assert_eq!(state, RunState::Failed);
        let error = error.unwrap();
        assert_eq!(error.kind, ErrorKind::Unavailable);
        assert!(
            error.message.starts_with("2 of 4 episode runs failed"),
            "{}",
            error.message
        );
        assert!(
            error.message.ends_with("of 2: tcp connect error"),
            "{}",
            error.message
        );
        // The most common cause wins; threshold 1 never fails a run, 0 fails it on one.
        some[3] = record(3, Some(("no house", ErrorKind::InvalidArgument)));
        some[0] = record(0, Some(("no house", ErrorKind::InvalidArgument)));
        some[1] = record(1, Some(("no house", ErrorKind::InvalidArgument)));
        let (state, error) = verdict(&some, 0.5);
        assert_eq!(state, RunState::Failed);
        let error = error.unwrap();
        assert_eq!(error.kind, ErrorKind::InvalidArgument);
        assert!(
            error.message.ends_with("of 3: no house"),
            "{}",
            error.message
        );
        assert_eq!(verdict(&some, 1.0).0, RunState::Degraded);
        let one = vec![record(0, None), record(1, Some(("x", ErrorKind::Internal)))];
        assert_eq!(verdict(&one, 0.0).0, RunState::Failed);
    }
}
