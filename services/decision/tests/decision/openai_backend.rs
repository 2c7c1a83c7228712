//! The OpenAI-compatible backend against a local HTTP server speaking the chat-completions
//! protocol (axum on 127.0.0.1:0), scripted to answer garbage, 500s, slow answers, schema
//! violations and good answers.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use base64::Engine;
use nalgebra::Isometry3;
use serde_json::{Value, json};
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, EpisodeContext, LocateDecision, LocateLlm, LocateRequest, ReasonerSpec,
    StatusMllm, StatusRequest, Subtask,
};
use tpmddn_core::memory::{ObjectMemoryEntry, TargetFeedback, TargetMemoryEntry};
use tpmddn_core::{AgentPose, ErrorKind, Frame, Intrinsics};
use tpmddn_decision::{InMemoryCallLog, InMemoryResponseCache, OpenAiBackend, OpenAiConfig};

/// What the mock answers to one request.
#[derive(Clone)]
enum Reply {
    /// A chat completion whose message content is this.
    Content(String),
    /// This status and raw body.
    Raw(u16, String),
    /// Waits, then answers like `Content`.
    Slow(Duration, String),
}

#[derive(Default)]
struct Mock {
    script: Mutex<VecDeque<Reply>>,
    default: Mutex<Option<Reply>>,
    requests: Mutex<Vec<Value>>,
    in_flight: AtomicUsize,
    max_in_flight: AtomicUsize,
}

impl Mock {
    fn requests(&self) -> Vec<Value> {
        self.requests.lock().unwrap().clone()
    }
    fn prompt(&self, i: usize) -> String {
        self.requests()[i]["messages"].to_string()
    }
}

fn completion(content: &str) -> Value {
    json!({
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": 100, "completion_tokens": 20, "total_tokens": 120},
    })
}

async fn chat(State(mock): State<Arc<Mock>>, Json(body): Json<Value>) -> Response {
    mock.requests.lock().unwrap().push(body);
    let now = mock.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
    mock.max_in_flight.fetch_max(now, Ordering::SeqCst);
    let next = mock.script.lock().unwrap().pop_front();
    let reply = next
        .or_else(|| mock.default.lock().unwrap().clone())
        .unwrap_or(Reply::Raw(500, "script exhausted".into()));
    let response = match reply {
        Reply::Content(c) => Json(completion(&c)).into_response(),
        Reply::Raw(status, body) => (
            StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR),
            body,
        )
            .into_response(),
        Reply::Slow(wait, c) => {
            tokio::time::sleep(wait).await;
            Json(completion(&c)).into_response()
        }
    };
    mock.in_flight.fetch_sub(1, Ordering::SeqCst);
    response
}

/// Starts the mock; returns it and its base URL (`http://127.0.0.1:PORT/v1`).
async fn start(script: Vec<Reply>, default: Option<Reply>) -> (Arc<Mock>, String) {
    let mock = Arc::new(Mock::default());
    *mock.script.lock().unwrap() = script.into();
    *mock.default.lock().unwrap() = default;
    let app = axum::Router::new()
        .route("/v1/chat/completions", post(chat))
        .with_state(Arc::clone(&mock));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move {
        let _ = axum::serve(listener, app).await;
    });
    (mock, format!("http://{addr}/v1"))
}

struct Setup {
    backend: OpenAiBackend,
    log: Arc<InMemoryCallLog>,
    cache: Arc<InMemoryResponseCache>,
}

fn backend(base_url: &str, tweak: impl FnOnce(&mut OpenAiConfig)) -> Setup {
    let mut config = OpenAiConfig::new(base_url, "test-model");
    config.timeout = Duration::from_millis(400);
    config.backoff = Duration::from_millis(10);
    config.max_backoff = Duration::from_millis(40);
    config.max_retries = 3;
    tweak(&mut config);
    let log = Arc::new(InMemoryCallLog::default());
    let cache = Arc::new(InMemoryResponseCache::default());
    let backend = OpenAiBackend::new(config, cache.clone(), log.clone()).unwrap();
    Setup {
        backend,
        log,
        cache,
    }
}

fn break_request(instruction: &str) -> BreakRequest {
    BreakRequest {
        episode_id: "ep-1".into(),
        instruction: instruction.into(),
        reasoner: ReasonerSpec::default(),
    }
}

const GOOD_BREAK: &str = r#"{"subtasks":[{"text":"watch a movie","requirement":"watch a movie","preference":"","candidate_types":["Television"]},{"text":"have a snack","candidate_types":["Apple","Bread"]}]}"#;

/// Guards every call: a backend must answer (or fail) well within this.
const NO_HANG: Duration = Duration::from_secs(30);

#[tokio::test]
async fn retries_bad_json_500s_and_timeouts_then_answers() {
    let (mock, url) = start(
        vec![
            Reply::Content("Sure! Here are the subtasks: watch a movie, then eat.".into()),
            Reply::Raw(500, "upstream overloaded".into()),
            Reply::Raw(503, "try later".into()),
            Reply::Slow(Duration::from_secs(3), GOOD_BREAK.into()),
            Reply::Content(GOOD_BREAK.into()),
        ],
        None,
    )
    .await;
    let s = backend(&url, |c| c.max_retries = 4);
    let d = tokio::time::timeout(
        NO_HANG,
        s.backend
            .decompose(break_request("watch a movie and have a snack")),
    )
    .await
    .expect("no hang")
    .expect("answer after retries");
    assert_eq!(d.subtasks.len(), 2);
    assert_eq!(d.status, vec![false, false]);
    assert_eq!(d.subtasks[0].candidate_types, vec!["Television"]);
    assert_eq!(d.usage.calls, 5);
    assert_eq!(d.usage.failed_calls, 4);
    assert_eq!(
        d.usage.prompt_tokens,
        100 * 2,
        "tokens of the two answered calls"
    );
    assert_eq!(d.usage.backend, "openai");
    assert_eq!(d.usage.model, "test-model");

    let requests = mock.requests();
    assert_eq!(requests.len(), 5);
    assert_eq!(requests[0]["model"], "test-model");
    assert_eq!(requests[0]["response_format"]["type"], "json_object");
    // The garbage answer is sent back with the reason it was rejected.
    assert!(
        mock.prompt(1).contains("Your answer was rejected"),
        "{}",
        mock.prompt(1)
    );

    let calls = s.log.calls();
    assert_eq!(calls.len(), 5);
    assert_eq!(
        calls.iter().map(|c| c.attempt).collect::<Vec<_>>(),
        vec![1, 2, 3, 4, 5]
    );
    assert_eq!(calls[0].error_kind.as_deref(), Some("Internal"));
    assert_eq!(calls[1].error_kind.as_deref(), Some("Unavailable"));
    assert_eq!(calls[3].error_kind.as_deref(), Some("DeadlineExceeded"));
    assert!(calls[4].error.is_none());
    assert_eq!(calls[4].prompt_version, "break.v1");
    assert_eq!(calls[4].episode_id, "ep-1");
    let totals = s.backend.totals();
    assert_eq!(totals.calls, 5);
    assert_eq!(totals.failed_calls, 4);
    assert_eq!(totals.completion_tokens, 40);
}

#[tokio::test]
async fn schema_violations_are_retried_with_the_reason() {
    let (mock, url) = start(
        vec![
            Reply::Content(r#"{"subtasks": []}"#.into()),
            Reply::Content(r#"{"tasks": ["a"]}"#.into()),
            Reply::Content(GOOD_BREAK.into()),
        ],
        None,
    )
    .await;
    let s = backend(&url, |_| {});
    let d = s
        .backend
        .decompose(break_request("watch a movie"))
        .await
        .unwrap();
    assert_eq!(d.subtasks.len(), 2);
    assert_eq!(d.usage.failed_calls, 2);
    assert!(
        mock.prompt(1).contains("subtasks is empty"),
        "{}",
        mock.prompt(1)
    );
    assert!(
        mock.prompt(2).contains("does not match the schema"),
        "{}",
        mock.prompt(2)
    );
}

#[tokio::test]
async fn a_cache_hit_makes_no_second_call() {
    let (mock, url) = start(vec![], Some(Reply::Content(GOOD_BREAK.into()))).await;
    let s = backend(&url, |_| {});
    let first = s
        .backend
        .decompose(break_request("watch a movie and have a snack"))
        .await
        .unwrap();
    let second = s
        .backend
        .decompose(break_request("watch a movie and have a snack"))
        .await
        .unwrap();
    assert_eq!(first.subtasks, second.subtasks);
    assert_eq!(
        mock.requests().len(),
        1,
        "the second call is served from the cache"
    );
    assert_eq!(first.usage.calls, 1);
    assert_eq!(second.usage.calls, 0);
    assert_eq!(s.cache.len(), 1);
    assert_eq!(s.backend.totals().cache_hits, 1);
    assert!(s.log.calls()[1].cached);
    // Another instruction, or another model, is another prompt.
    s.backend.decompose(break_request("tidy up")).await.unwrap();
    let mut other = break_request("tidy up");
    other.reasoner.model = "other-model".into();
    s.backend.decompose(other).await.unwrap();
    assert_eq!(mock.requests().len(), 3);
    assert_eq!(mock.requests()[2]["model"], "other-model");
}

fn object(id: u64, class: &str, x: f64, z: f64) -> ObjectMemoryEntry {
    ObjectMemoryEntry {
        object_id: id,
        object_class: class.into(),
        center_xz: [x, z],
        bbox_xz: [x - 0.4, z - 0.4, x + 0.4, z + 0.4],
        center_y: 0.4,
        score: 1.0,
        observations: 2,
        first_seen_step: 1,
        last_seen_step: 3,
    }
}

fn failure(class: &str, id: u64, x: f64, z: f64, step: u32) -> TargetMemoryEntry {
    TargetMemoryEntry {
        target_object: class.into(),
        object_id: Some(id),
        position_xz: [x, z],
        feedback: TargetFeedback::Obstructed,
        subtask_index: 0,
        step,
    }
}

fn locate_context(targets: Vec<TargetMemoryEntry>) -> EpisodeContext {
    EpisodeContext {
        instruction: "relax on something soft".into(),
        subtasks: vec![Subtask::new(0, "relax on something soft")],
        status: vec![false],
        target_memory: targets,
        object_memory: vec![
            object(3, "Sofa", 2.0, 1.0),
            object(4, "ArmChair", -1.0, 2.0),
        ],
        pose: Some(AgentPose::new(0.0, 0.0, 0.0)),
        step: 10,
        max_steps: 50,
    }
}

fn locate_request(context: EpisodeContext) -> LocateRequest {
    LocateRequest {
        episode_id: "ep-2".into(),
        reasoner: ReasonerSpec::default(),
        context: Some(context),
        do_not_select: vec![],
    }
}

const CHOOSE_SOFA: &str = r#"{"subtask_index":0,"decision":"target","object_id":3,"object_class":"Sofa","reason":"soft seat"}"#;
const CHOOSE_CHAIR: &str = r#"{"subtask_index":0,"decision":"target","object_id":4,"object_class":"ArmChair","reason":"also soft"}"#;

#[tokio::test]
async fn the_loop_avoidance_prompt_appears_exactly_after_n_tolerance_failures() {
    let (mock, url) = start(vec![], Some(Reply::Content(CHOOSE_SOFA.into()))).await;
    let s = backend(&url, |_| {});

    // No failure, then one failure: no Extra_info.
    for targets in [vec![], vec![failure("Sofa", 3, 2.0, 1.0, 5)]] {
        let a = s
            .backend
            .locate(locate_request(locate_context(targets)))
            .await
            .unwrap();
        assert!(
            matches!(a.decision, LocateDecision::Target(ref t) if t.object_id == Some(3) && t.position == [2.0, 1.0])
        );
    }
    assert!(!mock.prompt(0).contains("Do not select"));
    assert!(!mock.prompt(1).contains("Do not select"));

    // Two failures on other targets in a row: still none.
    let mixed = vec![
        failure("ArmChair", 4, -1.0, 2.0, 4),
        failure("Sofa", 3, 2.0, 1.0, 5),
    ];
    s.backend
        .locate(locate_request(locate_context(mixed)))
        .await
        .unwrap();
    assert!(!mock.prompt(2).contains("Do not select"));

    // n_tolerance = 2 consecutive failures on the Sofa: the prompt says not to select it, and
    // an answer choosing it anyway is rejected and retried.
    *mock.script.lock().unwrap() = vec![
        Reply::Content(CHOOSE_SOFA.into()),
        Reply::Content(CHOOSE_CHAIR.into()),
    ]
    .into();
    let twice = vec![
        failure("Sofa", 3, 2.0, 1.0, 4),
        failure("Sofa", 3, 2.0, 1.0, 5),
    ];
    let a = s
        .backend
        .locate(locate_request(locate_context(twice)))
        .await
        .unwrap();
    let p = mock.prompt(3);
    assert!(
        p.contains("Do not select Sofa (object 3) or position (2.00, 1.00) in the next step"),
        "{p}"
    );
    assert!(mock.prompt(4).contains("is excluded"), "{}", mock.prompt(4));
    match a.decision {
        LocateDecision::Target(t) => assert_eq!(t.object_class, "ArmChair"),
        other => panic!("{other:?}"),
    }
    assert_eq!(a.usage.failed_calls, 1);
}

#[tokio::test]
async fn garbage_forever_is_a_typed_error_after_bounded_retries() {
    let (mock, url) = start(
        vec![],
        Some(Reply::Content("I cannot help with that.".into())),
    )
    .await;
    let s = backend(&url, |c| c.max_retries = 2);
    let err = tokio::time::timeout(NO_HANG, s.backend.decompose(break_request("watch a movie")))
        .await
        .expect("no hang")
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::Internal);
    assert!(
        err.message.contains("no valid answer in 3 attempt"),
        "{}",
        err.message
    );
    assert_eq!(mock.requests().len(), 3);
    assert_eq!(s.cache.len(), 0, "invalid answers are never cached");
}

#[tokio::test]
async fn a_server_that_never_answers_in_time_is_deadline_exceeded() {
    let (mock, url) = start(
        vec![],
        Some(Reply::Slow(Duration::from_secs(5), GOOD_BREAK.into())),
    )
    .await;
    let s = backend(&url, |c| {
        c.max_retries = 1;
        c.timeout = Duration::from_millis(200);
    });
    let started = Instant::now();
    let err = tokio::time::timeout(NO_HANG, s.backend.decompose(break_request("watch a movie")))
        .await
        .expect("no hang")
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::DeadlineExceeded, "{}", err.message);
    assert!(err.message.contains("2 attempt"), "{}", err.message);
    assert_eq!(mock.requests().len(), 2);
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "bounded by the per-call timeout"
    );
}

#[tokio::test]
async fn an_unreachable_server_is_unavailable() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    drop(listener);
    let s = backend(&format!("http://{addr}/v1"), |c| c.max_retries = 2);
    let err = tokio::time::timeout(NO_HANG, s.backend.decompose(break_request("watch a movie")))
        .await
        .expect("no hang")
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::Unavailable, "{}", err.message);
    assert!(
        err.message.contains("unreachable after 3 attempt"),
        "{}",
        err.message
    );
    assert_eq!(s.log.len(), 3);
}

#[tokio::test]
async fn client_errors_are_not_retried() {
    let (mock, url) = start(
        vec![],
        Some(Reply::Raw(401, "{\"error\":\"bad key\"}".into())),
    )
    .await;
    let s = backend(&url, |_| {});
    let err = s
        .backend
        .decompose(break_request("watch a movie"))
        .await
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::FailedPrecondition, "{}", err.message);
    assert!(err.message.contains("HTTP 401"), "{}", err.message);
    assert_eq!(mock.requests().len(), 1);
}

#[tokio::test]
async fn the_concurrency_limit_holds() {
    let (mock, url) = start(
        vec![],
        Some(Reply::Slow(Duration::from_millis(150), GOOD_BREAK.into())),
    )
    .await;
    let s = Arc::new(backend(&url, |c| {
        c.max_concurrency = 2;
        c.timeout = Duration::from_secs(5);
    }));
    let mut tasks = Vec::new();
    for i in 0..6 {
        let s = Arc::clone(&s);
        tasks.push(tokio::spawn(async move {
            s.backend
                .decompose(break_request(&format!("task {i}")))
                .await
        }));
    }
    for t in tasks {
        t.await.unwrap().unwrap();
    }
    assert_eq!(mock.requests().len(), 6);
    assert_eq!(mock.max_in_flight.load(Ordering::SeqCst), 2);
}

fn sofa_frame() -> Frame {
    let (w, h) = (16u32, 12u32);
    let n = (w * h) as usize;
    let mut instance = vec![1u32; n];
    let mut depth_m = vec![4.0f32; n];
    let mut rgb = vec![200u8; n * 3];
    for row in 4..h as usize {
        for col in 4..12usize {
            let i = row * w as usize + col;
            instance[i] = 9;
            depth_m[i] = 1.0;
            rgb[i * 3] = 150;
        }
    }
    Frame {
        width: w,
        height: h,
        rgb,
        depth_m,
        instance,
        instance_types: BTreeMap::from([(1, "Wall".to_string()), (9, "Sofa".to_string())]),
        intrinsics: Intrinsics::from_hfov(w, h, 90.0),
        world_from_camera: Isometry3::identity(),
        agent_pose: AgentPose::new(0.0, 0.0, 0.0),
    }
}

#[tokio::test]
async fn status_sends_the_frame_as_png_with_its_detections() {
    let (mock, url) = start(
        vec![
            Reply::Content(r#"{"completed_subtask": 0, "reason": "a sofa is right there", "status": [false, false]}"#.into()),
            Reply::Content(r#"{"completed_subtask": 0, "reason": "a sofa is right there", "status": [true, false]}"#.into()),
        ],
        None,
    )
    .await;
    let s = backend(&url, |_| {});
    let mut context = locate_context(vec![]);
    context.subtasks.push(Subtask::new(1, "make coffee"));
    context.status.push(false);
    let answer = s
        .backend
        .update_status(StatusRequest {
            episode_id: "ep-3".into(),
            reasoner: ReasonerSpec::default(),
            context: Some(context),
            frame: sofa_frame(),
            success_distance_m: Some(2.0),
        })
        .await
        .unwrap();
    assert_eq!(answer.completed_subtask, Some(0));
    assert_eq!(answer.status, vec![true, false]);
    assert_eq!(
        answer.usage.failed_calls, 1,
        "the inconsistent first answer was rejected"
    );

    let request = &mock.requests()[0];
    let content = &request["messages"][1]["content"];
    let text = content[0]["text"].as_str().unwrap();
    assert!(text.contains("Sofa (instance 9)"), "{text}");
    // The request's ε_dis, not the backend's 1.5 m.
    assert!(text.contains("within 2.00 m"), "{text}");
    let url = content[1]["image_url"]["url"].as_str().unwrap();
    let b64 = url
        .strip_prefix("data:image/png;base64,")
        .expect("a PNG data URL");
    let png = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let reader = decoder.read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (16, 12));
    // The call log holds the request without the image bytes.
    let logged = &s.log.calls()[0].request;
    assert!(!logged.contains(b64), "image redacted in the log");
    assert!(logged.contains("base64 bytes"), "{logged}");
}

#[tokio::test]
async fn text_only_models_get_no_image() {
    let (mock, url) = start(
        vec![Reply::Content(
            r#"{"completed_subtask": null, "reason": "nothing", "status": [false]}"#.into(),
        )],
        None,
    )
    .await;
    let s = backend(&url, |c| c.send_images = false);
    let a = s
        .backend
        .update_status(StatusRequest {
            episode_id: String::new(),
            reasoner: ReasonerSpec::default(),
            context: Some(locate_context(vec![])),
            frame: sofa_frame(),
            success_distance_m: None,
        })
        .await
        .unwrap();
    assert_eq!(a.completed_subtask, None);
    assert!(mock.requests()[0]["messages"][1]["content"].is_string());
}

// ---------------------------------------------------------------------------------------
// The decision service: backends by name, contexts and records in a real memory bank
// (SQLite in memory), and a fallback.

use async_trait::async_trait;
use tpmddn_core::CoreError;
use tpmddn_core::decision::{Decomposition, LocateAnswer, StatusAnswer};
use tpmddn_core::memory::{
    EpisodeMemory, MapUpdate, NewEpisode, ObjectMemory, ReasonerMemory, SubtaskRecord, TargetMemory,
};
use tpmddn_decision::{DecisionService, MemoryBankStore};

/// Answers everything with fixed values (stands in for the embedded backend).
struct Fixed;

#[async_trait]
impl tpmddn_core::decision::BreakLlm for Fixed {
    async fn decompose(&self, _r: BreakRequest) -> Result<Decomposition, CoreError> {
        Ok(Decomposition {
            subtasks: vec![Subtask::new(0, "fixed")],
            status: vec![false],
            usage: Default::default(),
        })
    }
}

#[async_trait]
impl tpmddn_core::decision::LocateLlm for Fixed {
    async fn locate(&self, r: LocateRequest) -> Result<LocateAnswer, CoreError> {
        assert!(r.context.is_some(), "the service passes the context on");
        Ok(LocateAnswer {
            subtask_index: 0,
            decision: LocateDecision::Explore(tpmddn_core::decision::ExploreDirection {
                yaw_deg: 45.0,
                position: None,
            }),
            reason: "fixed".into(),
            usage: Default::default(),
        })
    }
}

#[async_trait]
impl tpmddn_core::decision::StatusMllm for Fixed {
    async fn update_status(&self, _r: StatusRequest) -> Result<StatusAnswer, CoreError> {
        Ok(StatusAnswer {
            completed_subtask: Some(0),
            reason: "fixed".into(),
            status: vec![true],
            usage: Default::default(),
        })
    }
}

#[tokio::test]
async fn the_service_reads_contexts_and_records_calls_in_the_memory_bank() {
    let bank = Arc::new(
        tpmddn_memory::SqlMemoryBank::connect("sqlite::memory:")
            .await
            .unwrap(),
    );
    bank.create_episode(NewEpisode {
        episode_id: "ep-9".into(),
        house_id: "h".into(),
        instruction: "relax on something soft".into(),
    })
    .await
    .unwrap();
    bank.set_subtasks(
        "ep-9",
        vec![SubtaskRecord {
            index: 0,
            text: "relax on something soft".into(),
            requirement: "relax".into(),
            preference: "on something soft".into(),
            candidate_types: vec!["Sofa".into()],
            done: false,
            status_step: None,
        }],
    )
    .await
    .unwrap();
    let mut sofa = object(0, "Sofa", 2.0, 1.0);
    sofa.object_id = 0;
    bank.commit_map(
        "ep-9",
        MapUpdate {
            expected_revision: 0,
            objects: vec![sofa],
            ..MapUpdate::default()
        },
    )
    .await
    .unwrap();
    let sofa_id = bank.objects("ep-9", &[]).await.unwrap()[0].object_id;
    for step in [3, 4] {
        bank.record_target("ep-9", failure("Sofa", sofa_id, 2.0, 1.0, step))
            .await
            .unwrap();
    }

    let answer = format!(
        r#"{{"subtask_index":0,"decision":"explore","yaw_deg":90,"reason":"the sofa failed twice (#{sofa_id})"}}"#
    );
    let (mock, url) = start(vec![], Some(Reply::Content(answer))).await;
    let store = Arc::new(MemoryBankStore::new(Arc::clone(&bank)));
    let mut config = OpenAiConfig::new(&url, "test-model");
    config.timeout = Duration::from_secs(5);
    let openai = OpenAiBackend::new(config, store.clone(), store.clone()).unwrap();
    let service =
        DecisionService::new("openai", Arc::new(openai)).with_context_source(store.clone());

    let request = LocateRequest {
        episode_id: "ep-9".into(),
        reasoner: ReasonerSpec::default(),
        context: None,
        do_not_select: vec![],
    };
    let a = service.locate(request.clone()).await.unwrap();
    assert!(matches!(a.decision, LocateDecision::Explore(e) if e.yaw_deg == 90.0));
    // The context came from the bank: its object, its failures and the loop-avoidance line.
    let prompt = mock.prompt(0);
    assert!(
        prompt.contains(&format!("#{sofa_id} Sofa (2.00, 1.00)")),
        "{prompt}"
    );
    assert!(
        prompt.contains(&format!("Do not select Sofa (object {sofa_id})")),
        "{prompt}"
    );
    // Every call is in the bank, and the same prompt is answered from the bank's cache.
    let again = service.locate(request).await.unwrap();
    assert_eq!(again.usage.calls, 0);
    assert_eq!(mock.requests().len(), 1);
    let calls = bank.reasoner_calls("ep-9").await.unwrap();
    assert_eq!(calls.len(), 2);
    assert_eq!(calls[0].module, "LocateLLM");
    assert!(
        calls[0].prompt.starts_with("# locate.v1 attempt 1"),
        "{}",
        calls[0].prompt
    );
    assert!(calls[1].prompt.contains("(cached)"), "{}", calls[1].prompt);
    assert!(calls[0].response.contains("explore"));
}

#[tokio::test]
async fn the_service_routes_by_name_and_falls_back() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    drop(listener);
    let s = backend(&format!("http://{addr}/v1"), |c| c.max_retries = 1);
    let service = DecisionService::new("openai", Arc::new(s.backend))
        .with_backend("embedded", Arc::new(Fixed))
        .with_fallback("heuristic")
        .unwrap();
    // The OpenAI backend is unreachable: the fallback answers, and says so.
    let d = service
        .decompose(break_request("watch a movie"))
        .await
        .unwrap();
    assert!(d.usage.fallback_used);
    assert_eq!(d.subtasks[0].text, "fixed");
    // So do LocateLLM and StatusMLLM.
    let a = service
        .locate(locate_request(locate_context(Vec::new())))
        .await
        .unwrap();
    assert!(a.usage.fallback_used);
    assert!(matches!(a.decision, LocateDecision::Explore(e) if e.yaw_deg == 45.0));
    let st = service
        .update_status(StatusRequest {
            episode_id: "ep-2".into(),
            reasoner: ReasonerSpec::default(),
            context: Some(locate_context(Vec::new())),
            frame: sofa_frame(),
            success_distance_m: None,
        })
        .await
        .unwrap();
    assert!(st.usage.fallback_used);
    assert_eq!(st.status, vec![true]);
    // Client errors are not the backend's fault: no fallback.
    let err = service.decompose(break_request("  ")).await.unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidArgument);
    let mut unknown = break_request("x");
    unknown.reasoner.backend = "gpt-9000".into();
    let err = service.decompose(unknown).await.unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidArgument);
    assert!(err.message.contains("embedded, openai"), "{}", err.message);
    // No context and no memory bank: a precondition, not a crash.
    let err = service
        .locate(LocateRequest {
            episode_id: "ep".into(),
            ..LocateRequest::default()
        })
        .await
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::FailedPrecondition);
    // By name, the fallback backend answers directly.
    let mut named = break_request("x");
    named.reasoner.backend = "embedded".into();
    let d = service.decompose(named).await.unwrap();
    assert!(!d.usage.fallback_used);
}
