//! The simulator's session guard over real gRPC servers on 127.0.0.1:0, in front of a tiny
//! in-test simulator: session tokens, callers and their cap, idle expiry, and the agent and
//! trusted listeners sharing one session table.

use std::collections::HashSet;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use async_trait::async_trait;
use tonic::service::Routes;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{SceneInfo, SessionInfo, SessionSpec, StepOutcome};
use tpmddn_core::{
    Action, ActionFeedback, AgentConfig, AgentPose, CoreError, ErrorKind, Frame, SceneSource,
    limits,
};
use tpmddn_proto::server::spawn_on_loopback;
use tpmddn_proto::simulator::{
    Listener, SESSION_TOKEN_METADATA, SessionLimits, SimulatorClient, SimulatorSessions,
};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::{SIMULATOR_SERVICE_NAME, grpc_endpoint, grpc_router};

/// A simulator that only keeps session ids: every session stands still at the origin.
#[derive(Debug, Default)]
struct Tiny {
    open: Mutex<HashSet<String>>,
    closed: Mutex<Vec<String>>,
}

impl Tiny {
    fn check(&self, session_id: &str) -> Result<(), CoreError> {
        if self.open.lock().unwrap().contains(session_id) {
            Ok(())
        } else {
            Err(CoreError::not_found(format!("tiny has no {session_id:?}")))
        }
    }

    fn info(session_id: &str) -> SessionInfo {
        SessionInfo {
            session_id: session_id.to_string(),
            house_id: "tiny".into(),
            pose: AgentPose::new(0.0, 0.0, 0.0),
            rooms: 1,
            objects: 0,
            navigable_area_m2: 1.0,
        }
    }

    fn is_open(&self, session_id: &str) -> bool {
        self.open.lock().unwrap().contains(session_id)
    }
}

#[async_trait]
impl Simulator for Tiny {
    async fn create_session(&self, _spec: SessionSpec) -> Result<SessionInfo, CoreError> {
        let id = limits::unguessable_id("s")?;
        self.open.lock().unwrap().insert(id.clone());
        Ok(Self::info(&id))
    }
    async fn reset(
        &self,
        session_id: &str,
        _: Option<AgentPose>,
    ) -> Result<SessionInfo, CoreError> {
        self.check(session_id)?;
        Ok(Self::info(session_id))
    }
    async fn step(&self, session_id: &str, action: Action) -> Result<StepOutcome, CoreError> {
        self.check(session_id)?;
        Ok(StepOutcome {
            action,
            feedback: ActionFeedback::Success,
            pose: AgentPose::new(0.0, 0.0, 0.0),
            steps_taken: 1,
        })
    }
    async fn observe(&self, session_id: &str) -> Result<Frame, CoreError> {
        self.check(session_id)?;
        Err(CoreError::internal("tiny renders nothing"))
    }
    async fn panorama(&self, session_id: &str) -> Result<Vec<Frame>, CoreError> {
        self.check(session_id)?;
        Ok(Vec::new())
    }
    async fn scene_info(&self, session_id: &str) -> Result<SceneInfo, CoreError> {
        self.check(session_id)?;
        Ok(SceneInfo {
            house_id: "tiny".into(),
            rooms: Vec::new(),
            objects: Vec::new(),
            navigable_area_m2: 1.0,
            bounds_xz: [0.0, 0.0, 1.0, 1.0],
        })
    }
    async fn geodesic_distance(
        &self,
        session_id: &str,
        _: [f64; 2],
        _: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        self.check(session_id)?;
        Ok(Some(1.0))
    }
    async fn close_session(&self, session_id: &str) -> Result<(), CoreError> {
        if !self.open.lock().unwrap().remove(session_id) {
            return Err(CoreError::not_found(format!("tiny has no {session_id:?}")));
        }
        self.closed.lock().unwrap().push(session_id.to_string());
        Ok(())
    }
}

/// Serves `sessions` on `listener` on a loopback port; returns its URL.
async fn serve(sessions: &SimulatorSessions<Tiny>, listener: Listener) -> String {
    let (router, _health) = grpc_router(
        Routes::new(sessions.service(listener)),
        &[SIMULATOR_SERVICE_NAME],
    )
    .await
    .unwrap();
    format!("http://{}", spawn_on_loopback(router).await.unwrap())
}

fn spec() -> SessionSpec {
    SessionSpec {
        scene: SceneSource::Ithor {
            scene: "FloorPlan1".into(),
        },
        agent: AgentConfig::default(),
        start_pose: None,
        start_seed: 0,
    }
}

fn limits(max_per_caller: usize) -> SessionLimits {
    SessionLimits {
        max_per_caller,
        ..SessionLimits::default()
    }
}

async fn client(url: &str, bearer: &str) -> SimulatorClient {
    SimulatorClient::connect(url)
        .await
        .unwrap()
        .with_bearer_token(bearer)
        .unwrap()
}

fn is_unguessable(id: &str, prefix: &str) -> bool {
    id.len() == prefix.len() + 1 + 32
        && id.starts_with(&format!("{prefix}-"))
        && id[prefix.len() + 1..]
            .chars()
            .all(|c| c.is_ascii_hexdigit())
}

#[tokio::test]
async fn a_session_answers_only_with_its_token() {
    let tiny = Arc::new(Tiny::default());
    let sessions = SimulatorSessions::new(tiny.clone(), limits(8));
    let url = serve(&sessions, Listener::Trusted).await;
    let alice = client(&url, "alice").await;
    let bob = client(&url, "bob").await;

    let a = alice.create_session(spec()).await.unwrap();
    let a_token = alice.session_token(&a.session_id).unwrap();
    assert!(is_unguessable(&a.session_id, "s"), "{}", a.session_id);
    assert!(is_unguessable(&a_token, "t"), "{a_token}");
    assert_eq!(
        alice
            .step(&a.session_id, Action::Done)
            .await
            .unwrap()
            .action,
        Action::Done
    );

    // Without a token, or with another session's token, the session is not reachable.
    let mut raw = pb::simulator_client::SimulatorClient::new(
        grpc_endpoint(&url).unwrap().connect().await.unwrap(),
    );
    let status = raw
        .step(pb::StepRequest {
            session_id: a.session_id.clone(),
            action: pb::Action::Done as i32,
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::PermissionDenied);
    assert!(
        status
            .message()
            .starts_with("x-tpmddn-session-token metadata: missing"),
        "{}",
        status.message()
    );
    let b = bob.create_session(spec()).await.unwrap();
    let b_token = bob.session_token(&b.session_id).unwrap();
    // Bob knows Alice's session id and tries it with his own token.
    bob.adopt_session(&a.session_id, &b_token).unwrap();
    for result in [
        bob.step(&a.session_id, Action::MoveAhead).await.map(|_| ()),
        bob.reset(&a.session_id, None).await.map(|_| ()),
        bob.scene_info(&a.session_id).await.map(|_| ()),
        bob.panorama(&a.session_id).await.map(|_| ()),
    ] {
        let e = result.unwrap_err();
        assert_eq!(e.kind, ErrorKind::PermissionDenied, "{}", e.message);
        assert!(e.message.contains("not the token"), "{}", e.message);
    }
    // And Alice cannot reach Bob's with hers.
    let mut request = tonic::Request::new(pb::GetSceneInfoRequest {
        session_id: b.session_id.clone(),
    });
    request
        .metadata_mut()
        .insert(SESSION_TOKEN_METADATA, a_token.parse().unwrap());
    let status = raw.get_scene_info(request).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::PermissionDenied);
    // Both still work for their owners.
    assert!(alice.scene_info(&a.session_id).await.is_ok());
    assert!(bob.scene_info(&b.session_id).await.is_ok());

    // An over-long session id is refused naming the field.
    let e = alice
        .step(&"s".repeat(200), Action::Done)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message.starts_with("session_id: at most 128 bytes"),
        "{}",
        e.message
    );
}

#[tokio::test]
async fn closing_with_a_wrong_token_is_refused_and_leaves_the_session_open() {
    let tiny = Arc::new(Tiny::default());
    let sessions = SimulatorSessions::new(tiny.clone(), limits(8));
    let url = serve(&sessions, Listener::Agent).await;
    let alice = client(&url, "alice").await;
    let mallory = client(&url, "mallory").await;
    let a = alice.create_session(spec()).await.unwrap();

    mallory
        .adopt_session(&a.session_id, "t-00000000000000000000000000000000")
        .unwrap();
    let e = mallory.close_session(&a.session_id).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::PermissionDenied, "{}", e.message);
    // Without any token too.
    let e = client(&url, "mallory")
        .await
        .close_session(&a.session_id)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::PermissionDenied, "{}", e.message);

    assert!(tiny.is_open(&a.session_id), "the simulator still has it");
    assert_eq!(sessions.open_sessions(), 1);
    alice.step(&a.session_id, Action::Done).await.unwrap();
    alice.close_session(&a.session_id).await.unwrap();
    assert!(!tiny.is_open(&a.session_id));
    assert_eq!(alice.session_token(&a.session_id), None, "forgotten");
    let e = alice.step(&a.session_id, Action::Done).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound);
}

#[tokio::test]
async fn a_caller_holds_at_most_its_cap_of_sessions() {
    let tiny = Arc::new(Tiny::default());
    let sessions = SimulatorSessions::new(tiny.clone(), limits(3));
    let url = serve(&sessions, Listener::Agent).await;
    let alice = client(&url, "alice").await;
    let mut held = Vec::new();
    for _ in 0..3 {
        held.push(alice.create_session(spec()).await.unwrap().session_id);
    }
    let e = alice.create_session(spec()).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::ResourceExhausted);
    assert!(
        e.message.starts_with(
            "this caller (its bearer token) holds 3 open sessions, at most 3 per caller"
        ),
        "{}",
        e.message
    );
    assert!(
        !e.message.contains("alice"),
        "the token stays out: {}",
        e.message
    );
    // Other callers are not held back: another bearer token, and a caller known by its address.
    let bob = client(&url, "bob").await;
    bob.create_session(spec()).await.unwrap();
    let anonymous = SimulatorClient::connect(&url).await.unwrap();
    for _ in 0..3 {
        anonymous.create_session(spec()).await.unwrap();
    }
    let e = anonymous.create_session(spec()).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::ResourceExhausted);
    assert!(
        e.message
            .starts_with("this caller (peer 127.0.0.1) holds 3"),
        "{}",
        e.message
    );
    // Closing one frees a slot.
    alice.close_session(&held[0]).await.unwrap();
    alice.create_session(spec()).await.unwrap();
    assert_eq!(sessions.open_sessions(), 3 + 1 + 3);

    // An authorization that is not a bearer token is refused.
    let mut raw = pb::simulator_client::SimulatorClient::new(
        grpc_endpoint(&url).unwrap().connect().await.unwrap(),
    );
    let mut request = tonic::Request::new(pb::CreateSessionRequest::from(spec()));
    request
        .metadata_mut()
        .insert("authorization", "Basic YWxpY2U6".parse().unwrap());
    let status = raw.create_session(request).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::Unauthenticated);
}

#[tokio::test]
async fn an_idle_session_expires_and_is_closed_in_the_simulator() {
    let tiny = Arc::new(Tiny::default());
    let sessions = SimulatorSessions::new(
        tiny.clone(),
        SessionLimits {
            idle_timeout: Duration::from_millis(200),
            max_per_caller: 8,
        },
    );
    let url = serve(&sessions, Listener::Agent).await;
    let alice = client(&url, "alice").await;
    let a = alice.create_session(spec()).await.unwrap();
    // The sweeper closes it in the simulator without any call on it.
    let deadline = Instant::now() + Duration::from_secs(30);
    while tiny.is_open(&a.session_id) {
        assert!(
            Instant::now() < deadline,
            "the idle session was never closed"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(*tiny.closed.lock().unwrap(), vec![a.session_id.clone()]);
    assert_eq!(sessions.open_sessions(), 0);
    let e = alice.step(&a.session_id, Action::Done).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound);
    assert!(
        e.message
            .contains("it expired (no call for 200ms), was closed, or never existed"),
        "{}",
        e.message
    );
    // The expired session no longer counts against the caller's cap, and its token is gone.
    assert_eq!(alice.session_token(&a.session_id), None);
}

#[tokio::test]
async fn ground_truth_is_served_only_on_the_trusted_listener_over_one_session_table() {
    let tiny = Arc::new(Tiny::default());
    let sessions = SimulatorSessions::new(tiny.clone(), limits(8));
    let agent_url = serve(&sessions, Listener::Agent).await;
    let trusted_url = serve(&sessions, Listener::Trusted).await;
    let agent = client(&agent_url, "agent").await;
    let s = agent.create_session(spec()).await.unwrap();
    agent.step(&s.session_id, Action::MoveAhead).await.unwrap();
    for (rpc, result) in [
        (
            "GetSceneInfo",
            agent.scene_info(&s.session_id).await.map(|_| ()),
        ),
        (
            "GeodesicDistance",
            agent
                .geodesic_distance(&s.session_id, [0.0, 0.0], [1.0, 1.0])
                .await
                .map(|_| ()),
        ),
    ] {
        let e = result.unwrap_err();
        assert_eq!(e.kind, ErrorKind::PermissionDenied, "{rpc}: {}", e.message);
        assert!(
            e.message
                .starts_with(&format!("{rpc} exposes the scene's ground truth"))
                && e.message.contains("trusted listener"),
            "{}",
            e.message
        );
    }
    // Refused before the session is even looked up: an unknown id gets the same answer.
    let e = agent.scene_info("s-unknown").await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::PermissionDenied);

    // The trusted listener answers, on the session opened on the agent listener, with its token.
    let evaluator = SimulatorClient::connect(&trusted_url).await.unwrap();
    let token = agent.session_token(&s.session_id).unwrap();
    evaluator.adopt_session(&s.session_id, &token).unwrap();
    assert_eq!(
        evaluator.scene_info(&s.session_id).await.unwrap().house_id,
        "tiny"
    );
    assert_eq!(
        evaluator
            .geodesic_distance(&s.session_id, [0.0, 0.0], [1.0, 1.0])
            .await
            .unwrap(),
        Some(1.0)
    );
    // Still the token is required there.
    let e = SimulatorClient::connect(&trusted_url)
        .await
        .unwrap()
        .scene_info(&s.session_id)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::PermissionDenied);
    // A session closed on one listener is gone on the other.
    evaluator.close_session(&s.session_id).await.unwrap();
    let e = agent.step(&s.session_id, Action::Done).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound);
}
