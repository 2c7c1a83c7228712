//! A deterministic test double of the [`RunExecutor`] port for the episodes API's tests (it
//! stands in for the agents, which have their own tests), and what those tests set up the same
//! way: a [`RunManager`] on a real SQLite file, its gRPC and REST servers on 127.0.0.1:0, and
//! clients.

use std::collections::{HashMap, HashSet};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use async_trait::async_trait;
use tokio::sync::Semaphore;
use tokio::sync::mpsc::UnboundedSender;
use tpmddn_api::spawn_api_on_loopback;
use tpmddn_bench::record::{EpisodeRecord, StopReason, SubtaskResult};
use tpmddn_core::decision::{ReasonerUsage, Subtask};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError, ErrorKind};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_orchestrator::api::grpc::episodes_router;
use tpmddn_orchestrator::api::model::{AgentSpecBody, DatasetSelection, SubmitRun};
use tpmddn_orchestrator::api::rest::rest_router;
use tpmddn_orchestrator::api::{RunManager, RunSettings};
use tpmddn_orchestrator::executor::{
    Capabilities, EpisodeEvent, EpisodeRun, EpisodeSelection, NamedOption, RunExecutor, RunSpec,
    StatusJudgement, StepRecord, Tempo, TopDownPicture,
};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::episodes_client::EpisodesClient;

/// A deterministic stand-in for the agents: split `test` has `episodes` episodes `ep-0`...;
/// each episode takes 3 steps; even episodes succeed. It counts completed episode runs per
/// (episode, repeat) and attempts per episode, logs each attempt's start with the run's label,
/// and can: fail episodes (always, or on their first attempt only; as an error or as a record
/// that an error ended), delay each episode, hold each episode until the test hands out a
/// permit of `gate` (episodes that take a controllable time), or block forever after a number
/// of completed episodes (to kill a manager mid-run).
#[derive(Default)]
pub struct TestDoubleExecutor {
    pub episodes: usize,
    pub delay_ms: u64,
    /// `run_episode` is an error on every attempt of this episode.
    pub fail_episode: Option<String>,
    /// `run_episode` is an error on every attempt of these episodes.
    pub fail_always: HashSet<String>,
    /// `run_episode` is an error on the first attempt of these episodes only.
    pub fail_first_attempt: HashSet<String>,
    /// These episodes end in an error record (stop reason `error`) on every attempt.
    pub error_record_always: HashSet<String>,
    /// These episodes end in an error record on their first attempt only.
    pub error_record_first_attempt: HashSet<String>,
    /// Each episode waits for (and uses up) one permit before it ends.
    pub gate: Option<Arc<Semaphore>>,
    /// Block (forever) every episode once this many have completed.
    pub block_after: Option<usize>,
    pub completed: Arc<Mutex<HashMap<(String, u32), u32>>>,
    pub attempts: Arc<Mutex<HashMap<String, u32>>>,
    pub total_completed: Arc<AtomicUsize>,
    /// Every attempt's (run label, episode, repeat), in the order they started.
    pub started: Arc<Mutex<Vec<(String, String, u32)>>>,
}

impl TestDoubleExecutor {
    pub fn new(episodes: usize) -> Self {
        TestDoubleExecutor {
            episodes,
            ..Default::default()
        }
    }

    pub fn record(spec: &RunSpec, episode_id: &str, repeat: u32, success: bool) -> EpisodeRecord {
        EpisodeRecord {
            episode_id: episode_id.to_string(),
            repeat,
            agent: spec.method.name().to_string(),
            house_id: format!("house-{episode_id}"),
            instruction: format!("instruction of {episode_id}"),
            stop_reason: if success {
                StopReason::AllDone
            } else {
                StopReason::MaxSteps
            },
            success,
            steps: 3,
            max_steps: spec.max_steps.unwrap_or(50),
            panoramas: 0,
            path_length_m: 0.5,
            subtasks: vec![SubtaskResult {
                index: 0,
                text: "find a seat".into(),
                demand_id: "seat".into(),
                found: success,
                found_step: success.then_some(3),
                found_object: if success {
                    "Sofa_1".into()
                } else {
                    String::new()
                },
                shortest_path_m: Some(0.5),
                path_length_m: 0.5,
                spl: if success { 1.0 } else { 0.0 },
            }],
            isr: if success { 1.0 } else { 0.0 },
            ispl: if success { 1.0 } else { 0.0 },
            wall_time_s: 0.01,
            start_pose: AgentPose::new(1.0, 2.0, 90.0),
            actions: vec![Action::MoveAhead, Action::MoveAhead, Action::Done],
            declared_subtasks: Vec::new(),
            error: None,
            error_kind: None,
        }
    }
}

#[async_trait]
impl RunExecutor for TestDoubleExecutor {
    fn capabilities(&self) -> Capabilities {
        Capabilities {
            methods: vec![NamedOption {
                name: "random".into(),
                description: "random actions".into(),
            }],
            reasoner_backends: vec!["embedded".into()],
            segmenters: vec!["ground-truth".into()],
        }
    }

    async fn resolve(&self, spec: &RunSpec) -> Result<Vec<String>, CoreError> {
        match &spec.selection {
            EpisodeSelection::Custom(_) => Ok(vec!["custom".into()]),
            EpisodeSelection::Dataset {
                split,
                episode_ids,
                limit,
            } => {
                if split != "test" {
                    return Err(CoreError::invalid_argument(format!(
                        "unknown split {split:?}"
                    )));
                }
                let all: Vec<String> = (0..self.episodes).map(|i| format!("ep-{i}")).collect();
                let mut out = if episode_ids.is_empty() {
                    all
                } else {
                    for id in episode_ids {
                        if !all.contains(id) {
                            return Err(CoreError::not_found(format!("no episode {id:?}")));
                        }
                    }
                    episode_ids.clone()
                };
                if *limit > 0 {
                    out.truncate(*limit as usize);
                }
                Ok(out)
            }
        }
    }

    async fn run_episode(
        &self,
        spec: &RunSpec,
        episode_id: &str,
        repeat: u32,
        events: Option<UnboundedSender<EpisodeEvent>>,
    ) -> Result<EpisodeRun, CoreError> {
        let attempt = {
            let mut attempts = self.attempts.lock().unwrap();
            let n = attempts.entry(episode_id.to_string()).or_default();
            *n += 1;
            *n
        };
        self.started
            .lock()
            .unwrap()
            .push((spec.label.clone(), episode_id.to_string(), repeat));
        if let Some(k) = self.block_after
            && self.total_completed.load(Ordering::SeqCst) >= k
        {
            std::future::pending::<()>().await;
        }
        if let Some(gate) = &self.gate {
            match gate.acquire().await {
                Ok(permit) => permit.forget(),
                Err(_) => std::future::pending::<()>().await,
            }
        }
        if self.fail_episode.as_deref() == Some(episode_id)
            || self.fail_always.contains(episode_id)
            || (attempt == 1 && self.fail_first_attempt.contains(episode_id))
        {
            return Err(CoreError::unavailable("the simulator is down"));
        }
        if self.delay_ms > 0 {
            tokio::time::sleep(Duration::from_millis(self.delay_ms)).await;
        }
        let index: usize = episode_id
            .strip_prefix("ep-")
            .and_then(|n| n.parse().ok())
            .unwrap_or(0);
        let success = index.is_multiple_of(2);
        let subtasks = vec![Subtask::new(0, "find a seat")];
        let mut pose = AgentPose::new(1.0, 2.0, 90.0);
        let mut steps = Vec::new();
        let send = |e: EpisodeEvent| {
            if let Some(tx) = &events {
                let _ = tx.send(e);
            }
        };
        send(EpisodeEvent::Started {
            episode_id: episode_id.into(),
            repeat,
            subtasks: subtasks.clone(),
        });
        for (i, action) in [Action::MoveAhead, Action::MoveAhead, Action::Done]
            .into_iter()
            .enumerate()
        {
            if action == Action::MoveAhead {
                pose.x += 0.25;
            }
            let step = StepRecord {
                step: i as u32 + 1,
                action,
                feedback: ActionFeedback::Success,
                pose,
                tempo: if i == 0 { Tempo::Slow } else { Tempo::Fast },
                subtask_index: 0,
            };
            steps.push(step);
            send(EpisodeEvent::Step {
                episode_id: episode_id.into(),
                repeat,
                step,
            });
        }
        let judgement = StatusJudgement {
            step: 3,
            completed_subtask: success.then_some(0),
            reason: "a sofa is in view".into(),
            status: vec![success],
        };
        send(EpisodeEvent::Status {
            episode_id: episode_id.into(),
            repeat,
            judgement: judgement.clone(),
        });
        let mut record = Self::record(spec, episode_id, repeat, success);
        if self.error_record_always.contains(episode_id)
            || (attempt == 1 && self.error_record_first_attempt.contains(episode_id))
        {
            record.stop_reason = StopReason::Error;
            record.success = false;
            record.error = Some("mapping: tcp connect error".into());
            record.error_kind = Some(ErrorKind::Unavailable);
        }
        *self
            .completed
            .lock()
            .unwrap()
            .entry((episode_id.to_string(), repeat))
            .or_default() += 1;
        self.total_completed.fetch_add(1, Ordering::SeqCst);
        Ok(EpisodeRun {
            record,
            subtasks,
            steps,
            status_events: vec![judgement],
            targets: Vec::new(),
            usage: ReasonerUsage {
                backend: "embedded".into(),
                calls: 2,
                prompt_tokens: 10,
                completion_tokens: 5,
                ..Default::default()
            },
            slow_tempo_s: 0.25,
            fast_tempo_s: 0.0,
        })
    }

    fn top_down(
        &self,
        _spec: &RunSpec,
        run: &EpisodeRun,
        max_side_px: u32,
    ) -> Result<TopDownPicture, CoreError> {
        let side = max_side_px.clamp(1, 16);
        let mut png = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut png, side, side);
            encoder.set_color(png::ColorType::Grayscale);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder
                .write_header()
                .map_err(|e| CoreError::internal(e.to_string()))?;
            let pixels = vec![(run.steps.len() * 40) as u8; (side * side) as usize];
            writer
                .write_image_data(&pixels)
                .map_err(|e| CoreError::internal(e.to_string()))?;
        }
        Ok(TopDownPicture {
            png,
            width: side,
            height: side,
            metres_per_pixel: 0.1,
            left_x: 0.0,
            top_z: 1.6,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Servers and clients.

/// Settings for tests: the defaults with a short retry pause.
pub fn test_settings() -> RunSettings {
    RunSettings {
        retry_pause: Duration::from_millis(5),
        ..RunSettings::default()
    }
}

pub struct Servers {
    pub grpc: SocketAddr,
    pub rest: SocketAddr,
    pub manager: RunManager,
    pub store: Arc<SqlMemoryBank>,
    pub _dir: tempfile::TempDir,
}

pub async fn store_at(path: &std::path::Path) -> Arc<SqlMemoryBank> {
    Arc::new(
        SqlMemoryBank::connect(&format!("sqlite://{}", path.display()))
            .await
            .unwrap(),
    )
}

/// A manager over `executor` on a fresh SQLite file with [`test_settings`], served on
/// loopback.
pub async fn servers(executor: TestDoubleExecutor) -> Servers {
    servers_with(Arc::new(executor), test_settings()).await
}

/// A manager over `executor` with `settings`, served on loopback.
pub async fn servers_with(executor: Arc<dyn RunExecutor>, settings: RunSettings) -> Servers {
    let dir = tempfile::tempdir().unwrap();
    let store = store_at(&dir.path().join("runs.db")).await;
    let manager = RunManager::start_with(store.clone(), executor, settings)
        .await
        .unwrap();
    let (router, _health) = episodes_router(manager.clone()).await.unwrap();
    let (grpc, rest) = spawn_api_on_loopback(router, rest_router(manager.clone()))
        .await
        .unwrap();
    Servers {
        grpc,
        rest,
        manager,
        store,
        _dir: dir,
    }
}

pub async fn grpc_client(addr: SocketAddr) -> EpisodesClient<tonic::transport::Channel> {
    EpisodesClient::connect(format!("http://{addr}"))
        .await
        .unwrap()
}

#[allow(deprecated)] // ring without post-quantum key exchange is fine for plain-HTTP tests
pub fn http() -> reqwest::Client {
    let _ = rustls::crypto::ring::default_provider().install_default();
    reqwest::Client::new()
}

/// A gRPC submission of the `random` method on split `test`: `limit` episodes (0: all), each
/// `repeats` times.
pub fn dataset_request(limit: u32, repeats: u32, request_id: &str) -> pb::SubmitRunRequest {
    pb::SubmitRunRequest {
        episodes: Some(pb::submit_run_request::Episodes::Dataset(
            pb::DatasetSelection {
                split: "test".into(),
                episode_ids: vec![],
                limit,
            },
        )),
        agent: Some(pb::AgentSpec {
            method: "random".into(),
            ..Default::default()
        }),
        repeats,
        seed: 7,
        label: "grpc run".into(),
        request_id: request_id.into(),
        ..Default::default()
    }
}

/// The REST body of the same.
pub fn rest_body(limit: u32, repeats: u32, request_id: &str) -> serde_json::Value {
    serde_json::json!({
        "dataset": {"split": "test", "limit": limit},
        "agent": {"method": "random", "planner": {"tau_obs_m": 0.3}},
        "repeats": repeats,
        "label": "rest run",
        "request_id": request_id,
    })
}

/// A REST-model submission of the `random` method on split `test`: the given episodes (all
/// when empty), each `repeats` times (0: the default, once).
pub fn random_run(episode_ids: Vec<String>, repeats: u32) -> SubmitRun {
    SubmitRun {
        dataset: Some(DatasetSelection {
            split: "test".into(),
            episode_ids,
            limit: 0,
        }),
        agent: AgentSpecBody {
            method: "random".into(),
            ..Default::default()
        },
        repeats,
        ..Default::default()
    }
}

/// Whether a wire state is terminal.
pub fn is_terminal(state: i32) -> bool {
    matches!(
        pb::RunState::try_from(state),
        Ok(pb::RunState::Succeeded
            | pb::RunState::Degraded
            | pb::RunState::Failed
            | pb::RunState::Cancelled)
    )
}

/// Polls GetRun until the run is in a terminal state (10 s at most).
pub async fn wait_terminal(
    client: &mut EpisodesClient<tonic::transport::Channel>,
    run_id: &str,
) -> pb::Run {
    for _ in 0..1000 {
        let run = client
            .get_run(pb::GetRunRequest {
                run_id: run_id.into(),
                include_episodes: true,
            })
            .await
            .unwrap()
            .into_inner();
        if is_terminal(run.state) {
            return run;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("run {run_id} did not end");
}

/// Polls the manager until `check` holds for the run (10 s at most).
pub async fn wait_for(
    manager: &RunManager,
    run_id: &str,
    what: &str,
    check: impl Fn(&tpmddn_orchestrator::api::model::RunView) -> bool,
) -> tpmddn_orchestrator::api::model::RunView {
    for _ in 0..1000 {
        let run = manager.get(run_id, true).await.unwrap();
        if check(&run) {
            return run;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("run {run_id}: {what} did not happen");
}

/// Polls until `n` attempts have started in `executor`'s log (10 s at most).
pub async fn wait_started(started: &Mutex<Vec<(String, String, u32)>>, n: usize) {
    for _ in 0..1000 {
        if started.lock().unwrap().len() >= n {
            return;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    panic!("{n} episodes did not start");
}
