//! What the Arena tests share: in-memory participant and evaluation stores, the server on
//! loopback, and raw streams.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use async_trait::async_trait;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::Channel;
use tonic::{Status, Streaming};
use tpmddn_arena::client::authorized;
use tpmddn_arena::{ArenaService, Phases, arena_router};
use tpmddn_bench::episode::{Dataset, Split};
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_core::arena::{
    EvaluationEpisodeRow, EvaluationRow, EvaluationStore, Participant, ParticipantStore, token_hash,
};
use tpmddn_core::{CoreError, ErrorKind};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::arena_client::ArenaClient;
use tpmddn_simulator::{Catalogue, SimulatorEngine};

/// The ids of `split`'s episodes, in order.
pub fn episode_ids(split: &Split) -> Vec<&str> {
    split
        .episodes
        .iter()
        .map(|e| e.episode_id.as_str())
        .collect()
}

/// The token of the participant `tester`.
pub const TOKEN: &str = "tp-test-token";

/// Participants and evaluations in memory.
#[derive(Default)]
pub struct MemoryStores {
    participants: Mutex<BTreeMap<String, (String, Option<i64>)>>,
    evaluations: Mutex<BTreeMap<String, EvaluationRow>>,
    pub episodes: Mutex<BTreeMap<String, Vec<EvaluationEpisodeRow>>>,
}

#[async_trait]
impl ParticipantStore for MemoryStores {
    async fn add_participant(
        &self,
        name: &str,
        hash: &str,
        now: i64,
    ) -> Result<Participant, CoreError> {
        self.participants
            .lock()
            .unwrap()
            .insert(name.into(), (hash.into(), None));
        Ok(Participant {
            name: name.into(),
            created_ms: now,
            revoked_ms: None,
        })
    }
    async fn revoke_participant(&self, name: &str, now: i64) -> Result<Participant, CoreError> {
        let mut p = self.participants.lock().unwrap();
        let entry = p
            .get_mut(name)
            .ok_or_else(|| CoreError::new(ErrorKind::NotFound, name))?;
        entry.1 = Some(now);
        Ok(Participant {
            name: name.into(),
            created_ms: 0,
            revoked_ms: Some(now),
        })
    }
    async fn list_participants(&self) -> Result<Vec<Participant>, CoreError> {
        Ok(Vec::new())
    }
    async fn participant_for_token(&self, hash: &str) -> Result<Option<String>, CoreError> {
        Ok(self
            .participants
            .lock()
            .unwrap()
            .iter()
            .find(|(_, (h, revoked))| h == hash && revoked.is_none())
            .map(|(n, _)| n.clone()))
    }
}

#[async_trait]
impl EvaluationStore for MemoryStores {
    async fn create_evaluation(&self, row: &EvaluationRow) -> Result<(), CoreError> {
        self.evaluations
            .lock()
            .unwrap()
            .insert(row.evaluation_id.clone(), row.clone());
        Ok(())
    }
    async fn record_evaluation_episode(
        &self,
        id: &str,
        e: &EvaluationEpisodeRow,
    ) -> Result<(), CoreError> {
        self.episodes
            .lock()
            .unwrap()
            .entry(id.into())
            .or_default()
            .push(e.clone());
        Ok(())
    }
    async fn finish_evaluation(&self, id: &str, metrics: &str, now: i64) -> Result<(), CoreError> {
        let mut evaluations = self.evaluations.lock().unwrap();
        let row = evaluations
            .get_mut(id)
            .ok_or_else(|| CoreError::new(ErrorKind::NotFound, id))?;
        row.metrics_json = Some(metrics.into());
        row.finished_ms = Some(now);
        Ok(())
    }
    async fn evaluation(&self, id: &str) -> Result<Option<EvaluationRow>, CoreError> {
        Ok(self.evaluations.lock().unwrap().get(id).cloned())
    }
    async fn evaluation_episodes(&self, id: &str) -> Result<Vec<EvaluationEpisodeRow>, CoreError> {
        Ok(self
            .episodes
            .lock()
            .unwrap()
            .get(id)
            .cloned()
            .unwrap_or_default())
    }
}

/// The first `n` episodes of the `val` split.
pub fn val_split(n: usize) -> Split {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1/val.jsonl");
    let mut split = Split::load(&path, Catalogue::embedded().object_types()).unwrap();
    split.episodes.truncate(n);
    split
}

/// A running Arena.
pub struct Served {
    pub client: ArenaClient<Channel>,
    pub stores: Arc<MemoryStores>,
    pub engine: Arc<SimulatorEngine>,
    pub split: Split,
}

/// An Arena over the first `episodes` of `val`, with `deadline` to answer and `grace` to
/// come back; participant `tester` holds [`TOKEN`], `revoked` a revoked token `tp-revoked`.
pub async fn serve(episodes: usize, deadline: Duration, grace: Duration) -> Served {
    let engine = Arc::new(SimulatorEngine::default());
    let split = val_split(episodes);
    let dataset = Arc::new(Dataset::new([split.clone()]));
    let evaluator =
        Evaluator::new(engine.clone(), engine.clone(), EvalSettings::default()).unwrap();
    let stores = Arc::new(MemoryStores::default());
    stores
        .add_participant("tester", &token_hash(TOKEN), 0)
        .await
        .unwrap();
    stores
        .add_participant("revoked", &token_hash("tp-revoked"), 0)
        .await
        .unwrap();
    stores.revoke_participant("revoked", 1).await.unwrap();
    let phases = Phases::public(&["val"], deadline, grace, 1.5);
    let service = ArenaService::new(
        dataset,
        Arc::new(evaluator),
        phases,
        stores.clone(),
        stores.clone(),
    );
    let (router, _health) = arena_router(service).await.unwrap();
    let addr = tpmddn_proto::server::spawn_on_loopback(router)
        .await
        .unwrap();
    let client = ArenaClient::connect(format!("http://{addr}"))
        .await
        .unwrap();
    Served {
        client,
        stores,
        engine,
        split,
    }
}

/// Starts an evaluation of `episodes` (ids) as `tester`.
pub async fn start(
    client: &mut ArenaClient<Channel>,
    episodes: &[&str],
    concurrency: u32,
) -> pb::Evaluation {
    client
        .start_evaluation(
            authorized(
                pb::StartEvaluationRequest {
                    split: "val".into(),
                    episode_ids: episodes.iter().map(|s| s.to_string()).collect(),
                    agent_name: "test agent".into(),
                    concurrency,
                    ..Default::default()
                },
                TOKEN,
            )
            .unwrap(),
        )
        .await
        .unwrap()
        .into_inner()
}

/// A raw stream attached to an evaluation.
pub struct RawStream {
    pub to_server: mpsc::Sender<pb::AgentMessage>,
    pub from_server: Streaming<pb::ArenaMessage>,
}

impl RawStream {
    /// The next message, or the stream's error; `None` at its end.
    pub async fn next(&mut self) -> Result<Option<pb::arena_message::Message>, Status> {
        Ok(self.from_server.message().await?.and_then(|m| m.message))
    }

    /// Sends `message`.
    pub async fn send(&self, message: pb::agent_message::Message) {
        self.to_server
            .send(pb::AgentMessage {
                message: Some(message),
            })
            .await
            .unwrap();
    }

    /// Answers with `action` (a wire value) to `episode_id`'s step `step`.
    pub async fn act(&self, episode_id: &str, step: u32, action: i32, give_up: bool) {
        self.send(pb::agent_message::Message::Action(pb::AgentAction {
            episode_id: episode_id.into(),
            step,
            action,
            subtask_index: None,
            give_up,
        }))
        .await;
    }
}

/// Attaches a raw stream to `evaluation_id` with `token`.
pub async fn attach(
    client: &mut ArenaClient<Channel>,
    evaluation_id: &str,
    token: &str,
) -> Result<RawStream, Status> {
    let (tx, rx) = mpsc::channel(8);
    tx.send(pb::AgentMessage {
        message: Some(pb::agent_message::Message::Attach(pb::Attach {
            evaluation_id: evaluation_id.into(),
        })),
    })
    .await
    .unwrap();
    let from_server = client
        .play(authorized(ReceiverStream::new(rx), token).unwrap())
        .await?
        .into_inner();
    Ok(RawStream {
        to_server: tx,
        from_server,
    })
}
