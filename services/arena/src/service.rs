//! [`ArenaService`]: starts evaluations (authenticated, validated against the dataset and the
//! phases, stored before they begin), plays each one in a background task over its [`Link`]
//! with the bench evaluator, stores every scored episode (with its actions, for replay
//! verification), and answers for them.
//!
//! Bounds: at most [`MAX_CONCURRENCY`] episodes at once an evaluation,
//! [`MAX_RUNNING_PER_PARTICIPANT`] running evaluations a participant and
//! [`MAX_RUNNING_EVALUATIONS`] in all; beyond them `ResourceExhausted`.

use std::collections::{BTreeSet, HashMap, VecDeque};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use tpmddn_api::{EpisodeRecordView, MetricsView, metrics_to_wire, now_ms, record_to_wire};
use tpmddn_bench::episode::{Dataset, Episode};
use tpmddn_bench::eval::Evaluator;
use tpmddn_bench::record::{EpisodeRecord, Metrics};
use tpmddn_core::arena::{
    EvaluationEpisodeRow, EvaluationRow, EvaluationStore, MAX_TOKEN_BYTES, ParticipantStore,
    check_display_name, token_hash,
};
use tpmddn_core::limits::{MAX_EPISODE_IDS, MAX_ID_BYTES, check_items, check_len, unguessable_id};
use tpmddn_core::{CoreError, ErrorKind};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::arena_message::Message;
use tracing::Instrument;

use crate::link::Link;
use crate::phases::{Phase, Phases};
use crate::remote::RemoteAgent;
use crate::view::sensor_spec;

/// Most episodes one evaluation plays at once.
pub const MAX_CONCURRENCY: u32 = 16;

/// Most evaluations one participant may have running.
pub const MAX_RUNNING_PER_PARTICIPANT: usize = 4;

/// Most evaluations running in all.
pub const MAX_RUNNING_EVALUATIONS: usize = 64;

/// What an evaluation is asked for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EvaluationRequest {
    /// The phase (empty: the phase of `split`).
    pub phase: String,
    /// The split (when `phase` is empty).
    pub split: String,
    /// Episode ids to play, in order (empty: the whole split).
    pub episode_ids: Vec<String>,
    /// The agent's name.
    pub agent_name: String,
    /// Episodes at once (0: 1).
    pub concurrency: u32,
    /// The agent decodes run-length coded views.
    pub run_length: bool,
}

/// A running evaluation.
struct Running {
    row: EvaluationRow,
    link: Arc<Link>,
    sensors: pb::SensorSpec,
}

struct Inner {
    dataset: Arc<Dataset>,
    evaluator: Arc<Evaluator>,
    phases: Phases,
    participants: Arc<dyn ParticipantStore>,
    store: Arc<dyn EvaluationStore>,
    running: Mutex<HashMap<String, Arc<Running>>>,
}

/// The Arena. Cheap to clone (shared state).
#[derive(Clone)]
pub struct ArenaService {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for ArenaService {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArenaService")
            .field("phases", &self.inner.phases.names())
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn encode<T: serde::Serialize>(what: &str, value: &T) -> Result<String, CoreError> {
    serde_json::to_string(value).map_err(|e| CoreError::internal(format!("encoding {what}: {e}")))
}

impl ArenaService {
    /// An Arena playing the episodes of `dataset` with `evaluator` under `phases`, reading
    /// tokens from `participants` and keeping evaluations in `store`.
    pub fn new(
        dataset: Arc<Dataset>,
        evaluator: Arc<Evaluator>,
        phases: Phases,
        participants: Arc<dyn ParticipantStore>,
        store: Arc<dyn EvaluationStore>,
    ) -> Self {
        ArenaService {
            inner: Arc::new(Inner {
                dataset,
                evaluator,
                phases,
                participants,
                store,
                running: Mutex::new(HashMap::new()),
            }),
        }
    }

    /// The participant whose bearer token is `authorization` (the metadata value,
    /// `Bearer TOKEN`); `Unauthenticated` for a missing, malformed, unknown or revoked token.
    pub async fn authenticate(&self, authorization: Option<&str>) -> Result<String, CoreError> {
        let unauthenticated = |why: &str| CoreError::new(ErrorKind::Unauthenticated, why);
        let value = authorization.ok_or_else(|| {
            unauthenticated("authorization: missing; send `authorization: Bearer TOKEN`")
        })?;
        let token = value
            .strip_prefix("Bearer ")
            .map(str::trim)
            .filter(|t| !t.is_empty() && t.len() <= MAX_TOKEN_BYTES)
            .ok_or_else(|| unauthenticated("authorization: not of the form `Bearer TOKEN`"))?;
        self.inner
            .participants
            .participant_for_token(&token_hash(token))
            .await?
            .ok_or_else(|| unauthenticated("authorization: unknown or revoked token"))
    }

    /// Starts an evaluation for `participant`; returns it before any episode began.
    pub async fn start(
        &self,
        participant: &str,
        request: EvaluationRequest,
    ) -> Result<pb::Evaluation, CoreError> {
        let phase = self
            .inner
            .phases
            .resolve(&request.phase, &request.split)?
            .clone();
        check_display_name("agent_name", &request.agent_name)?;
        let concurrency = request.concurrency.max(1);
        if concurrency > MAX_CONCURRENCY {
            return Err(CoreError::invalid_argument(format!(
                "concurrency: at most {MAX_CONCURRENCY}, got {concurrency}"
            )));
        }
        let episodes = self.episodes(&phase, &request.episode_ids)?;
        let row = EvaluationRow {
            evaluation_id: unguessable_id("ev")?,
            participant: participant.to_string(),
            agent_name: request.agent_name.clone(),
            phase: phase.name.clone(),
            split: phase.split.clone(),
            episode_ids: episodes.iter().map(|e| e.episode_id.clone()).collect(),
            created_ms: now_ms(),
            metrics_json: None,
            finished_ms: None,
        };
        let grace = Duration::from_millis(u64::from(phase.switches.resume_grace_ms));
        let running = Arc::new(Running {
            link: Arc::new(Link::new(&row.evaluation_id, grace)),
            sensors: pb::SensorSpec {
                run_length: request.run_length,
                ..sensor_spec(&self.inner.evaluator.settings().agent, &phase.switches)
            },
            row,
        });
        let id = running.row.evaluation_id.clone();
        // Counted and taken in one step, so concurrent starts cannot pass the bounds together.
        {
            let mut all = lock(&self.inner.running);
            let mine = all
                .values()
                .filter(|r| r.row.participant == participant)
                .count();
            if mine >= MAX_RUNNING_PER_PARTICIPANT || all.len() >= MAX_RUNNING_EVALUATIONS {
                return Err(CoreError::new(
                    ErrorKind::ResourceExhausted,
                    format!(
                        "evaluations: {participant} has {mine} running (at most \
                         {MAX_RUNNING_PER_PARTICIPANT}; the Arena at most \
                         {MAX_RUNNING_EVALUATIONS}); wait for one to end"
                    ),
                ));
            }
            all.insert(id.clone(), running.clone());
        }
        if let Err(e) = self.inner.store.create_evaluation(&running.row).await {
            lock(&self.inner.running).remove(&id);
            return Err(e);
        }
        let span = tracing::info_span!("evaluation", id = %running.row.evaluation_id);
        tokio::spawn(
            play(self.inner.clone(), running.clone(), episodes, concurrency).instrument(span),
        );
        Ok(evaluation_view(&running, None))
    }

    /// The episodes a request names, in order: the split's, or the given ids, each known
    /// and at most once.
    fn episodes(&self, phase: &Phase, ids: &[String]) -> Result<Vec<Episode>, CoreError> {
        let split = self.inner.dataset.split(&phase.split).ok_or_else(|| {
            CoreError::invalid_argument(format!(
                "split: the dataset holds no split {:?}",
                phase.split
            ))
        })?;
        if ids.is_empty() {
            return Ok(split.episodes.clone());
        }
        check_items("episode_ids", ids.len(), MAX_EPISODE_IDS)?;
        let mut seen = BTreeSet::new();
        ids.iter()
            .enumerate()
            .map(|(i, id)| {
                check_len(&format!("episode_ids[{i}]"), id, MAX_ID_BYTES)?;
                if !seen.insert(id.as_str()) {
                    return Err(CoreError::invalid_argument(format!(
                        "episode_ids[{i}]: {id:?} is given twice"
                    )));
                }
                self.inner
                    .dataset
                    .episode(&phase.split, id)
                    .cloned()
                    .ok_or_else(|| {
                        CoreError::invalid_argument(format!(
                            "episode_ids[{i}]: split {} holds no episode {id:?}",
                            phase.split
                        ))
                    })
            })
            .collect()
    }

    /// The link of `participant`'s running evaluation `evaluation_id`; `NotFound` for an
    /// unknown one or another participant's, `FailedPrecondition` for one that has ended.
    pub async fn link(
        &self,
        participant: &str,
        evaluation_id: &str,
    ) -> Result<Arc<Link>, CoreError> {
        check_len("evaluation_id", evaluation_id, MAX_ID_BYTES)?;
        let running = lock(&self.inner.running).get(evaluation_id).cloned();
        if let Some(r) = running.filter(|r| r.row.participant == participant) {
            return Ok(r.link.clone());
        }
        match self.inner.store.evaluation(evaluation_id).await? {
            Some(row) if row.participant == participant => Err(CoreError::new(
                ErrorKind::FailedPrecondition,
                format!("evaluation_id: evaluation {evaluation_id} has ended"),
            )),
            _ => Err(not_found(evaluation_id)),
        }
    }

    /// Cancels `participant`'s running evaluation `evaluation_id`: its remaining episodes end
    /// as timed out. Errors as [`ArenaService::link`].
    pub async fn cancel(
        &self,
        participant: &str,
        evaluation_id: &str,
    ) -> Result<pb::Evaluation, CoreError> {
        let link = self.link(participant, evaluation_id).await?;
        link.abandon();
        self.get(participant, evaluation_id).await
    }

    /// `participant`'s evaluation `evaluation_id`; `NotFound` for an unknown one or another
    /// participant's.
    pub async fn get(
        &self,
        participant: &str,
        evaluation_id: &str,
    ) -> Result<pb::Evaluation, CoreError> {
        check_len("evaluation_id", evaluation_id, MAX_ID_BYTES)?;
        let running = lock(&self.inner.running).get(evaluation_id).cloned();
        if let Some(r) = running.filter(|r| r.row.participant == participant) {
            return Ok(evaluation_view(&r, None));
        }
        let row = self
            .inner
            .store
            .evaluation(evaluation_id)
            .await?
            .filter(|row| row.participant == participant)
            .ok_or_else(|| not_found(evaluation_id))?;
        let metrics =
            match &row.metrics_json {
                Some(json) => Some(serde_json::from_str::<MetricsView>(json).map_err(|e| {
                    CoreError::internal(format!("stored metrics cannot be read: {e}"))
                })?),
                None => None,
            };
        let phase = self.inner.phases.resolve(&row.phase, "").ok();
        let sensors =
            phase.map(|p| sensor_spec(&self.inner.evaluator.settings().agent, &p.switches));
        let done = self
            .inner
            .store
            .evaluation_episodes(evaluation_id)
            .await?
            .len() as u32;
        Ok(evaluation_wire(&row, done, metrics.as_ref(), sensors))
    }
}

fn not_found(evaluation_id: &str) -> CoreError {
    CoreError::new(
        ErrorKind::NotFound,
        format!("evaluation_id: no evaluation {evaluation_id} of yours"),
    )
}

/// The wire form of evaluation `row` with `done` episodes scored: DONE with `metrics` once
/// they are known, RUNNING before.
fn evaluation_wire(
    row: &EvaluationRow,
    done: u32,
    metrics: Option<&MetricsView>,
    sensors: Option<pb::SensorSpec>,
) -> pb::Evaluation {
    pb::Evaluation {
        evaluation_id: row.evaluation_id.clone(),
        participant: row.participant.clone(),
        agent_name: row.agent_name.clone(),
        phase: row.phase.clone(),
        split: row.split.clone(),
        state: if metrics.is_some() {
            pb::EvaluationState::Done
        } else {
            pb::EvaluationState::Running
        } as i32,
        episodes_total: row.episode_ids.len() as u32,
        episodes_done: done,
        metrics: metrics.map(metrics_to_wire),
        sensors,
    }
}

fn evaluation_view(r: &Running, metrics: Option<&MetricsView>) -> pb::Evaluation {
    evaluation_wire(
        &r.row,
        r.link.done.load(Ordering::SeqCst),
        metrics,
        Some(r.sensors),
    )
}

/// Plays `episodes` of `running`, `concurrency` at once, then ends the evaluation.
async fn play(inner: Arc<Inner>, running: Arc<Running>, episodes: Vec<Episode>, concurrency: u32) {
    let queue: Arc<Mutex<VecDeque<(u32, Episode)>>> = Arc::new(Mutex::new(
        episodes
            .into_iter()
            .enumerate()
            .map(|(i, e)| (i as u32, e))
            .collect(),
    ));
    let mut workers = tokio::task::JoinSet::new();
    for _ in 0..concurrency {
        let (inner, running, queue) = (inner.clone(), running.clone(), queue.clone());
        workers.spawn(
            async move {
                let mut records = Vec::new();
                loop {
                    let next = lock(&queue).pop_front();
                    let Some((index, episode)) = next else { break };
                    let record = play_episode(&inner, &running, index, &episode).await;
                    records.push((index, record));
                }
                records
            }
            .in_current_span(),
        );
    }
    let mut records: Vec<(u32, EpisodeRecord)> = Vec::new();
    while let Some(done) = workers.join_next().await {
        match done {
            Ok(mut r) => records.append(&mut r),
            Err(e) => tracing::error!("an episode worker failed: {e}"),
        }
    }
    records.sort_by_key(|(i, _)| *i);
    let records: Vec<EpisodeRecord> = records.into_iter().map(|(_, r)| r).collect();
    let metrics = MetricsView {
        metrics: Metrics::from_records(&records),
        usage: Default::default(),
    };
    let id = running.row.evaluation_id.clone();
    match encode("metrics", &metrics) {
        Ok(json) => {
            if let Err(e) = inner.store.finish_evaluation(&id, &json, now_ms()).await {
                tracing::error!("evaluation {id}: its aggregate could not be stored: {e}");
            }
        }
        Err(e) => tracing::error!("evaluation {id}: {e}"),
    }
    let end = Message::EvaluationEnd(pb::EvaluationEnd {
        evaluation: Some(evaluation_view(&running, Some(&metrics))),
    });
    if !running.link.is_abandoned() {
        let _ = running
            .link
            .send(pb::ArenaMessage { message: Some(end) })
            .await;
    }
    running.link.close();
    lock(&inner.running).remove(&id);
    tracing::info!(
        "evaluation {id} ended: {} episodes, SR {:.3}",
        records.len(),
        metrics.metrics.sr
    );
}

/// Plays one episode, stores its record and sends its EpisodeEnd.
async fn play_episode(
    inner: &Inner,
    running: &Running,
    index: u32,
    episode: &Episode,
) -> EpisodeRecord {
    let mut agent = RemoteAgent::new(
        running.link.clone(),
        &running.row.agent_name,
        index,
        &running.sensors,
    );
    let record = match inner.evaluator.run_episode(&mut agent, episode, 0).await {
        Ok(r) => r,
        Err(e) => EpisodeRecord::failed(
            &episode.episode_id,
            Some(episode),
            &running.row.agent_name,
            0,
            inner.evaluator.settings().step_budget(episode),
            e.to_string(),
            e.kind(),
        ),
    };
    running.link.close_episode(&episode.episode_id);
    let id = &running.row.evaluation_id;
    let stored = encode("record", &record).map(|json| EvaluationEpisodeRow {
        index,
        episode_id: episode.episode_id.clone(),
        record_json: json,
    });
    let stored = match stored {
        Ok(row) => inner.store.record_evaluation_episode(id, &row).await,
        Err(e) => Err(e),
    };
    if let Err(e) = stored {
        tracing::error!(
            "evaluation {id}: episode {} could not be stored: {e}",
            episode.episode_id
        );
    }
    running.link.done.fetch_add(1, Ordering::SeqCst);
    let end = Message::End(pb::EpisodeEnd {
        episode_id: episode.episode_id.clone(),
        record: Some(record_to_wire(&EpisodeRecordView::without_cost(
            record.clone(),
        ))),
    });
    if !running.link.is_abandoned() {
        let _ = running
            .link
            .send(pb::ArenaMessage { message: Some(end) })
            .await;
    }
    record
}
