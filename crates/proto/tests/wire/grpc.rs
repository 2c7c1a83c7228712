//! A real gRPC server on 127.0.0.1:0 serving an in-test fake of the `Simulator` port, driven
//! by a real `SimulatorClient`; plus health, reflection and the error table across the wire.

use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use async_trait::async_trait;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use prost::Message;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{RoomInfo, SceneInfo, SceneObject, SessionInfo, SessionSpec, StepOutcome};
use tpmddn_core::{
    Action, ActionFeedback, AgentConfig, AgentPose, CoreError, ErrorKind, Frame, Intrinsics,
    SceneSource,
};
use tpmddn_proto::grpc_endpoint;
use tpmddn_proto::simulator::SESSION_TOKEN_METADATA;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::{SIMULATOR_SERVICE_NAME, ServeError, SimulatorClient, serve_simulator};

// ----------------------------------------------------------------------------------------------
// The fake simulator.

#[derive(Debug, Clone)]
struct FakeSession {
    agent: AgentConfig,
    start: AgentPose,
    pose: AgentPose,
    steps: u32,
    house_id: String,
}

/// A deterministic in-memory simulator: an empty 10 m × 10 m room with a wall at z = 5.
#[derive(Debug, Default)]
struct FakeSimulator {
    sessions: Mutex<HashMap<String, FakeSession>>,
    next_id: Mutex<u32>,
}

fn not_found(session_id: &str) -> CoreError {
    CoreError::not_found(format!("no session {session_id:?}"))
}

impl FakeSimulator {
    /// The session; a session on a house named `explode` fails as a server would.
    fn session(&self, session_id: &str) -> Result<FakeSession, CoreError> {
        let s = self
            .sessions
            .lock()
            .unwrap()
            .get(session_id)
            .cloned()
            .ok_or_else(|| not_found(session_id))?;
        if s.house_id == "explode" {
            return Err(CoreError::internal("the renderer fell over"));
        }
        Ok(s)
    }

    fn info(session_id: &str, s: &FakeSession) -> SessionInfo {
        SessionInfo {
            session_id: session_id.to_string(),
            house_id: s.house_id.clone(),
            pose: s.pose,
            rooms: 1,
            objects: 2,
            navigable_area_m2: 100.0,
        }
    }
}

/// The frame the fake renders for `pose` (the test recomputes it to compare).
fn render(agent: &AgentConfig, pose: AgentPose) -> Frame {
    let (w, h) = (agent.width, agent.height);
    let n = (w * h) as usize;
    let seed = (pose.yaw_deg as usize) + (pose.x * 100.0) as usize;
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pose.yaw_deg.to_radians())
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), pose.horizon_deg.to_radians());
    Frame {
        width: w,
        height: h,
        rgb: (0..n * 3).map(|i| ((i + seed) % 256) as u8).collect(),
        depth_m: (0..n)
            .map(|i| 0.5 + ((i + seed) % 1000) as f32 * 0.005)
            .collect(),
        instance: (0..n).map(|i| if i % 3 == 0 { 2 } else { 1 }).collect(),
        instance_types: BTreeMap::from([(1, "Floor".to_string()), (2, "Sofa".to_string())]),
        intrinsics: Intrinsics::from_hfov(w, h, agent.hfov_deg),
        world_from_camera: Isometry3::from_parts(
            Translation3::new(pose.x, agent.camera_height_m, pose.z),
            rotation,
        ),
        agent_pose: pose,
    }
}

fn fake_scene(house_id: &str) -> SceneInfo {
    SceneInfo {
        house_id: house_id.to_string(),
        rooms: vec![RoomInfo {
            id: "room|0".into(),
            room_type: "LivingRoom".into(),
            floor_polygon: vec![[0.0, 0.0], [0.0, 10.0], [10.0, 10.0], [10.0, 0.0]],
        }],
        objects: vec![
            SceneObject {
                id: 1,
                name: "Floor|0".into(),
                object_type: "Floor".into(),
                asset_id: String::new(),
                center: [5.0, 0.0, 5.0],
                aabb_size: [10.0, 0.01, 10.0],
                rotation_y_deg: 0.0,
                room_id: Some("room|0".into()),
                parent: None,
                structural: true,
            },
            SceneObject {
                id: 2,
                name: "Sofa|0|1".into(),
                object_type: "Sofa".into(),
                asset_id: "Sofa_2".into(),
                center: [8.0, 0.4, 8.0],
                aabb_size: [2.0, 0.8, 0.9],
                rotation_y_deg: 90.0,
                room_id: Some("room|0".into()),
                parent: None,
                structural: false,
            },
        ],
        navigable_area_m2: 100.0,
        bounds_xz: [0.0, 0.0, 10.0, 10.0],
    }
}

#[async_trait]
impl Simulator for FakeSimulator {
    async fn create_session(&self, spec: SessionSpec) -> Result<SessionInfo, CoreError> {
        spec.agent.validate()?;
        let house_id = match &spec.scene {
            SceneSource::Generated { seed, .. } => format!("fake-seed-{seed}"),
            SceneSource::HouseJson { name, .. } => name.clone(),
            SceneSource::Ithor { scene } => scene.clone(),
            SceneSource::Episode { split, episode_id } => format!("{split}/{episode_id}"),
        };
        let start = spec.start_pose.unwrap_or_else(|| {
            AgentPose::new(2.0, 2.0, f64::from((spec.start_seed % 12) as u32) * 30.0)
        });
        let id = {
            let mut next = self.next_id.lock().unwrap();
            *next += 1;
            format!("session-{next}")
        };
        let session = FakeSession {
            agent: spec.agent,
            start,
            pose: start,
            steps: 0,
            house_id,
        };
        let info = Self::info(&id, &session);
        self.sessions.lock().unwrap().insert(id, session);
        Ok(info)
    }

    async fn reset(
        &self,
        session_id: &str,
        start_pose: Option<AgentPose>,
    ) -> Result<SessionInfo, CoreError> {
        let mut sessions = self.sessions.lock().unwrap();
        let s = sessions
            .get_mut(session_id)
            .ok_or_else(|| not_found(session_id))?;
        s.pose = start_pose.unwrap_or(s.start);
        s.steps = 0;
        Ok(Self::info(session_id, s))
    }

    async fn step(&self, session_id: &str, action: Action) -> Result<StepOutcome, CoreError> {
        let mut sessions = self.sessions.lock().unwrap();
        let s = sessions
            .get_mut(session_id)
            .ok_or_else(|| not_found(session_id))?;
        let mut pose = s.pose;
        let mut feedback = ActionFeedback::Success;
        match action {
            Action::MoveAhead => {
                let [dx, dz] = pose.forward_xz();
                let (x, z) = (
                    pose.x + dx * s.agent.move_step_m,
                    pose.z + dz * s.agent.move_step_m,
                );
                if z >= 5.0 {
                    feedback = ActionFeedback::Obstructed;
                } else if !(0.0..=10.0).contains(&x) || z < 0.0 {
                    feedback = ActionFeedback::OutOfBounds;
                } else {
                    (pose.x, pose.z) = (x, z);
                }
            }
            Action::RotateLeft => {
                pose.yaw_deg =
                    tpmddn_core::pose::normalize_yaw_deg(pose.yaw_deg - s.agent.rotate_step_deg)
            }
            Action::RotateRight => {
                pose.yaw_deg =
                    tpmddn_core::pose::normalize_yaw_deg(pose.yaw_deg + s.agent.rotate_step_deg)
            }
            Action::LookUp | Action::LookDown => {
                let delta =
                    if action == Action::LookUp { -1.0 } else { 1.0 } * s.agent.look_step_deg;
                let h = pose.horizon_deg + delta;
                if h < s.agent.min_horizon_deg || h > s.agent.max_horizon_deg {
                    feedback = ActionFeedback::OutOfBounds;
                } else {
                    pose.horizon_deg = h;
                }
            }
            Action::Done => {}
        }
        s.pose = pose;
        s.steps += 1;
        Ok(StepOutcome {
            action,
            feedback,
            pose,
            steps_taken: s.steps,
        })
    }

    async fn observe(&self, session_id: &str) -> Result<Frame, CoreError> {
        let s = self.session(session_id)?;
        Ok(render(&s.agent, s.pose))
    }

    async fn panorama(&self, session_id: &str) -> Result<Vec<Frame>, CoreError> {
        let s = self.session(session_id)?;
        let views = s.agent.panorama_views;
        Ok((0..views)
            .map(|i| {
                let mut pose = s.pose;
                pose.yaw_deg = tpmddn_core::pose::normalize_yaw_deg(
                    pose.yaw_deg + 360.0 * f64::from(i) / f64::from(views),
                );
                render(&s.agent, pose)
            })
            .collect())
    }

    async fn scene_info(&self, session_id: &str) -> Result<SceneInfo, CoreError> {
        let s = self.session(session_id)?;
        Ok(fake_scene(&s.house_id))
    }

    async fn geodesic_distance(
        &self,
        session_id: &str,
        from_xz: [f64; 2],
        to_xz: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        self.session(session_id)?;
        // The wall at z = 5 separates the two halves.
        if (from_xz[1] < 5.0) != (to_xz[1] < 5.0) {
            return Ok(None);
        }
        Ok(Some(
            ((from_xz[0] - to_xz[0]).powi(2) + (from_xz[1] - to_xz[1]).powi(2)).sqrt(),
        ))
    }

    async fn close_session(&self, session_id: &str) -> Result<(), CoreError> {
        self.sessions
            .lock()
            .unwrap()
            .remove(session_id)
            .map(|_| ())
            .ok_or_else(|| not_found(session_id))
    }
}

// ----------------------------------------------------------------------------------------------
// Test server.

struct TestServer {
    addr: SocketAddr,
    shutdown: Option<oneshot::Sender<()>>,
    task: JoinHandle<Result<(), ServeError>>,
}

impl TestServer {
    async fn start(simulator: Arc<dyn Simulator>) -> TestServer {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(serve_simulator(simulator, listener, async {
            let _ = rx.await;
        }));
        TestServer {
            addr,
            shutdown: Some(tx),
            task,
        }
    }

    fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    async fn client(&self) -> SimulatorClient {
        SimulatorClient::connect(&self.url()).await.unwrap()
    }

    async fn channel(&self) -> tonic::transport::Channel {
        grpc_endpoint(&self.url()).unwrap().connect().await.unwrap()
    }

    async fn stop(mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        self.task.await.unwrap().unwrap();
    }
}

/// `message` as a raw request carrying the session token `token`.
fn with_token<T>(message: T, token: &str) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    request
        .metadata_mut()
        .insert(SESSION_TOKEN_METADATA, token.parse().unwrap());
    request
}

/// A session on a house named `explode`, whose calls fail inside the simulator.
fn exploding() -> SessionSpec {
    SessionSpec {
        scene: SceneSource::HouseJson {
            name: "explode".into(),
            json: "{}".into(),
        },
        ..spec(0)
    }
}

fn spec(seed: u64) -> SessionSpec {
    SessionSpec {
        scene: SceneSource::Generated {
            seed,
            rooms: Some(1),
            asset_split: Some("test".into()),
        },
        agent: AgentConfig::default(),
        start_pose: Some(AgentPose::new(2.0, 4.0, 0.0)),
        start_seed: 0,
    }
}

/// A little episode written against the port only: what the orchestrator does, in one process
/// or across machines.
async fn drive(sim: &dyn Simulator) -> (Vec<StepOutcome>, Frame, Option<f64>, SceneInfo) {
    let info = sim.create_session(spec(5)).await.unwrap();
    let mut outcomes = Vec::new();
    for action in [
        Action::MoveAhead,
        Action::MoveAhead,
        Action::MoveAhead,
        Action::MoveAhead,
        Action::RotateRight,
        Action::LookDown,
        Action::LookDown,
        Action::LookDown,
        Action::Done,
    ] {
        outcomes.push(sim.step(&info.session_id, action).await.unwrap());
    }
    let frame = sim.observe(&info.session_id).await.unwrap();
    let distance = sim
        .geodesic_distance(&info.session_id, [1.0, 1.0], [4.0, 5.0])
        .await
        .unwrap();
    let scene = sim.scene_info(&info.session_id).await.unwrap();
    sim.close_session(&info.session_id).await.unwrap();
    (outcomes, frame, distance, scene)
}

// ----------------------------------------------------------------------------------------------
// Tests.

#[tokio::test]
async fn the_same_code_runs_in_process_and_over_grpc() {
    let server = TestServer::start(Arc::new(FakeSimulator::default())).await;
    let client = server.client().await;

    let local = drive(&FakeSimulator::default()).await;
    let remote = drive(&client).await;
    assert_eq!(remote.0, local.0);
    assert_eq!(remote.0[3].feedback, ActionFeedback::Obstructed);
    assert_eq!(remote.0[7].feedback, ActionFeedback::OutOfBounds);
    assert_eq!(remote.0[8].steps_taken, 9);
    assert_eq!(remote.1.rgb, local.1.rgb);
    assert_eq!(remote.1.depth_m, local.1.depth_m);
    assert_eq!(remote.1.instance, local.1.instance);
    assert_eq!(remote.1.agent_pose, local.1.agent_pose);
    assert_eq!(remote.2, None);
    assert_eq!(remote.3, local.3);
    server.stop().await;
}

#[tokio::test]
async fn sessions_reset_observe_and_measure_over_grpc() {
    let server = TestServer::start(Arc::new(FakeSimulator::default())).await;
    let client = server.client().await;

    let info = client.create_session(spec(9)).await.unwrap();
    assert_eq!(info.house_id, "fake-seed-9");
    assert_eq!(info.pose, AgentPose::new(2.0, 4.0, 0.0));

    let moved = client
        .step(&info.session_id, Action::MoveAhead)
        .await
        .unwrap();
    assert_eq!(moved.feedback, ActionFeedback::Success);
    assert!((moved.pose.z - 4.25).abs() < 1e-12);

    let frame = client.observe(&info.session_id).await.unwrap();
    assert_eq!(frame, {
        let mut expected = render(&AgentConfig::default(), moved.pose);
        // The camera transform crosses the wire as a matrix: compare it with a tolerance.
        let diff = (expected.world_from_camera.to_homogeneous()
            - frame.world_from_camera.to_homogeneous())
        .abs()
        .max();
        assert!(diff < 1e-12);
        expected.world_from_camera = frame.world_from_camera;
        expected
    });

    let back = client
        .reset(&info.session_id, Some(AgentPose::new(1.0, 1.0, 90.0)))
        .await
        .unwrap();
    assert_eq!(back.pose, AgentPose::new(1.0, 1.0, 90.0));
    let again = client.reset(&info.session_id, None).await.unwrap();
    assert_eq!(again.pose, info.pose);
    let step = client.step(&info.session_id, Action::Done).await.unwrap();
    assert_eq!(step.steps_taken, 1, "reset zeroes the step count");

    let d = client
        .geodesic_distance(&info.session_id, [1.0, 1.0], [4.0, 5.0 - 1.0])
        .await
        .unwrap();
    assert_eq!(d, Some(((3.0f64).powi(2) + (3.0f64).powi(2)).sqrt()));

    client.close_session(&info.session_id).await.unwrap();
    server.stop().await;
}

#[tokio::test]
async fn a_twelve_view_panorama_larger_than_four_mib_arrives_whole() {
    let fake = Arc::new(FakeSimulator::default());
    let server = TestServer::start(fake.clone()).await;
    let client = server.client().await;

    let info = client.create_session(spec(1)).await.unwrap();
    let frames = client.panorama(&info.session_id).await.unwrap();
    assert_eq!(frames.len(), 12);
    let expected = fake.panorama(&info.session_id).await.unwrap();
    for (got, want) in frames.iter().zip(&expected) {
        assert_eq!((got.width, got.height), (300, 300));
        assert_eq!(got.rgb, want.rgb);
        assert_eq!(got.depth_m, want.depth_m);
        assert_eq!(got.instance, want.instance);
        assert_eq!(got.agent_pose, want.agent_pose);
    }
    assert_eq!(frames[1].agent_pose.yaw_deg, 30.0);
    let wire_size = pb::PanoramaResponse::from(expected).encoded_len();
    assert!(
        wire_size > 4 * 1024 * 1024,
        "the panorama is {wire_size} bytes on the wire: more than tonic's default 4 MiB limit"
    );

    // Control: a generated client left at tonic's default decode limit refuses it.
    let mut default_limits = pb::simulator_client::SimulatorClient::new(server.channel().await);
    let token = client.session_token(&info.session_id).unwrap();
    let status = default_limits
        .panorama(with_token(
            pb::PanoramaRequest {
                session_id: info.session_id.clone(),
            },
            &token,
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::OutOfRange, "{status:?}");
    server.stop().await;
}

#[tokio::test]
async fn a_panorama_to_relay_keeps_the_wire_form_and_decodes_on_demand_to_the_same_frames() {
    let fake = Arc::new(FakeSimulator::default());
    let server = TestServer::start(fake.clone()).await;
    let client = server.client().await;

    let info = client.create_session(spec(1)).await.unwrap();
    let panorama = client.panorama_to_relay(&info.session_id).await.unwrap();
    assert!(
        !panorama.is_decoded(),
        "nothing decoded before the frames are asked for"
    );
    let wire = panorama
        .wire::<Vec<pb::Frame>>()
        .expect("the frames as they came over the wire");
    assert_eq!(wire.len(), 12);
    // The wire form is what the server sent: the frames coded as the conversions code them.
    let expected = fake.panorama(&info.session_id).await.unwrap();
    let sent: Vec<pb::Frame> = expected.iter().map(pb::Frame::from).collect();
    assert_eq!(wire, &sent);
    let frames = panorama.frames().unwrap();
    assert!(panorama.is_decoded());
    assert_eq!(frames.len(), expected.len());
    for (got, want) in frames.iter().zip(&expected) {
        assert!(
            got.rgb == want.rgb && got.depth_m == want.depth_m,
            "pixels differ"
        );
        assert!(got.instance == want.instance, "segmentation differs");
        assert_eq!(got.agent_pose, want.agent_pose);
    }

    // A malformed frame in the wire form is an error when the frames are asked for, naming it.
    let mut broken = sent.clone();
    broken[3].rgb_runs = bytes::Bytes::from_static(&[1, 2, 3]);
    let bad = tpmddn_core::Panorama::from_wire(broken, |f: &Vec<pb::Frame>| {
        tpmddn_proto::convert::frames_from_wire(f.clone(), "frames")
    });
    let err = bad.frames().unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidArgument);
    assert!(err.message.contains("frames[3]"), "{}", err.message);
    server.stop().await;
}

#[tokio::test]
async fn port_errors_arrive_with_their_kind_and_message() {
    let server = TestServer::start(Arc::new(FakeSimulator::default())).await;
    let client = server.client().await;

    // An unknown session is refused by the session guard, before the simulator.
    let err = client.step("nope", Action::MoveAhead).await.unwrap_err();
    assert_eq!(err.kind, ErrorKind::NotFound);
    assert!(
        err.message.starts_with("no session \"nope\": it expired"),
        "{}",
        err.message
    );

    // The simulator's own errors arrive as it raised them.
    let boom = client.create_session(exploding()).await.unwrap();
    let err = client.observe(&boom.session_id).await.unwrap_err();
    assert_eq!(err, CoreError::internal("the renderer fell over"));

    let bad = SessionSpec {
        agent: AgentConfig {
            width: 0,
            ..AgentConfig::default()
        },
        ..spec(3)
    };
    let err = client.create_session(bad).await.unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidArgument);
    assert!(err.message.contains("width"), "{}", err.message);

    let info = client.create_session(spec(3)).await.unwrap();
    client.close_session(&info.session_id).await.unwrap();
    let err = client.close_session(&info.session_id).await.unwrap_err();
    assert_eq!(err.kind, ErrorKind::NotFound);
    server.stop().await;
}

#[tokio::test]
async fn malformed_requests_are_invalid_arguments() {
    let server = TestServer::start(Arc::new(FakeSimulator::default())).await;
    let client = SimulatorClient::connect(&server.url()).await.unwrap();
    let info = client.create_session(spec(2)).await.unwrap();

    let token = client.session_token(&info.session_id).unwrap();
    let mut raw = pb::simulator_client::SimulatorClient::new(server.channel().await);
    let status = raw
        .step(with_token(
            pb::StepRequest {
                session_id: info.session_id.clone(),
                action: 42,
            },
            &token,
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    assert!(status.message().starts_with("action:") && status.message().contains("42"));

    let status = raw
        .step(with_token(
            pb::StepRequest {
                session_id: info.session_id.clone(),
                action: pb::Action::Unspecified as i32,
            },
            &token,
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);

    let status = raw
        .create_session(pb::CreateSessionRequest::default())
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    assert!(
        status.message().starts_with("scene:"),
        "{}",
        status.message()
    );

    let status = raw
        .geodesic_distance(with_token(
            pb::GeodesicDistanceRequest {
                session_id: info.session_id.clone(),
                from: None,
                to: Some(pb::PointXz { x: 1.0, z: 1.0 }),
            },
            &token,
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    assert!(status.message().starts_with("from:"));

    // An agent config with nothing set is the default config.
    let created = raw
        .create_session(pb::CreateSessionRequest {
            scene: Some(pb::SceneSource {
                source: Some(pb::scene_source::Source::Ithor(pb::IthorScene {
                    scene: "FloorPlan1".into(),
                })),
            }),
            agent: Some(pb::AgentConfig::default()),
            start_pose: None,
            start_seed: 4,
        })
        .await
        .unwrap()
        .into_inner();
    // A session opened by another client is used with its token.
    assert!(created.session_token.starts_with("t-"));
    let err = client.panorama(&created.session_id).await.unwrap_err();
    assert_eq!(err.kind, ErrorKind::PermissionDenied, "{}", err.message);
    client
        .adopt_session(&created.session_id, &created.session_token)
        .unwrap();
    let frames = client.panorama(&created.session_id).await.unwrap();
    assert_eq!(frames.len(), AgentConfig::default().panorama_views as usize);
    assert_eq!(frames[0].width, AgentConfig::default().width);
    assert_eq!(created.pose.map(|p| p.yaw_deg), Some(120.0));
    server.stop().await;
}

#[tokio::test]
async fn health_reports_serving_for_the_simulator() {
    let server = TestServer::start(Arc::new(FakeSimulator::default())).await;
    let mut health = HealthClient::new(server.channel().await);
    for service in ["", SIMULATOR_SERVICE_NAME] {
        let response = health
            .check(HealthCheckRequest {
                service: service.to_string(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(
            response.status(),
            ServingStatus::Serving,
            "service {service:?}"
        );
    }
    assert_eq!(SIMULATOR_SERVICE_NAME, "tpmddn.v1.Simulator");
    let unknown = health
        .check(HealthCheckRequest {
            service: "tpmddn.v1.Nope".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), tonic::Code::NotFound);
    server.stop().await;
}

#[tokio::test]
async fn reflection_lists_and_describes_the_services() {
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;

    let server = TestServer::start(Arc::new(FakeSimulator::default())).await;
    let mut reflection = ServerReflectionClient::new(server.channel().await);
    let requests = vec![
        ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::ListServices(String::new())),
        },
        ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::FileContainingSymbol(
                "tpmddn.v1.Simulator".into(),
            )),
        },
    ];
    let mut stream = reflection
        .server_reflection_info(tokio_stream::iter(requests))
        .await
        .unwrap()
        .into_inner();

    let first = stream.message().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = first.message_response else {
        panic!("expected a service list, got {first:?}");
    };
    let names: Vec<&str> = list.service.iter().map(|s| s.name.as_str()).collect();
    for name in [
        "tpmddn.v1.Simulator",
        "tpmddn.v1.Episodes",
        "grpc.health.v1.Health",
        "grpc.reflection.v1.ServerReflection",
    ] {
        assert!(names.contains(&name), "{name} missing from {names:?}");
    }

    let second = stream.message().await.unwrap().unwrap();
    let Some(MessageResponse::FileDescriptorResponse(files)) = second.message_response else {
        panic!("expected file descriptors, got {second:?}");
    };
    let described: Vec<String> = files
        .file_descriptor_proto
        .iter()
        .map(|bytes| {
            prost_types::FileDescriptorProto::decode(bytes.as_slice())
                .unwrap()
                .name()
                .to_string()
        })
        .collect();
    assert!(
        described.iter().any(|n| n == "tpmddn/v1/simulator.proto"),
        "{described:?}"
    );

    // v1alpha too, for older grpcurl versions.
    use tonic_reflection::pb::v1alpha as alpha;
    let mut old =
        alpha::server_reflection_client::ServerReflectionClient::new(server.channel().await);
    let mut stream = old
        .server_reflection_info(tokio_stream::iter(vec![alpha::ServerReflectionRequest {
            host: String::new(),
            message_request: Some(
                alpha::server_reflection_request::MessageRequest::ListServices(String::new()),
            ),
        }]))
        .await
        .unwrap()
        .into_inner();
    let reply = stream.message().await.unwrap().unwrap();
    assert!(format!("{reply:?}").contains("tpmddn.v1.Simulator"));
    server.stop().await;
}

#[tokio::test]
async fn connecting_to_nothing_is_unavailable() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    drop(listener);
    let err = SimulatorClient::connect(&addr.to_string())
        .await
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::Unavailable, "{}", err.message);

    let err = SimulatorClient::connect("http://[not a uri")
        .await
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidArgument, "{}", err.message);
}

/// A `MakeWriter` collecting formatted log lines.
#[derive(Clone, Default)]
struct LogBuffer(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for LogBuffer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LogBuffer {
    type Writer = LogBuffer;
    fn make_writer(&'a self) -> Self::Writer {
        self.clone()
    }
}

// Current-thread runtime: the server task runs on this thread, under the test's subscriber.
#[tokio::test(flavor = "current_thread")]
async fn servers_log_internal_errors_once_and_client_errors_not_at_all() {
    let logs = LogBuffer::default();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(logs.clone())
        .with_ansi(false)
        .with_max_level(tracing::Level::INFO)
        .finish();
    let _guard = tracing::subscriber::set_default(subscriber);

    let server = TestServer::start(Arc::new(FakeSimulator::default())).await;
    let client = server.client().await;
    assert_eq!(
        client.step("nope", Action::Done).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    let boom = client.create_session(exploding()).await.unwrap();
    assert_eq!(
        client.observe(&boom.session_id).await.unwrap_err().kind,
        ErrorKind::Internal
    );
    server.stop().await;

    let text = String::from_utf8(logs.0.lock().unwrap().clone()).unwrap();
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("request failed"))
        .collect();
    assert_eq!(lines.len(), 1, "{text}");
    assert!(lines[0].contains("ERROR"), "{}", lines[0]);
    assert!(lines[0].contains("the renderer fell over"), "{}", lines[0]);
    // The RPC span's fields (rpc, session_id) are not asserted: tracing's per-callsite interest
    // cache is global, so with other tests' threads running without this subscriber the span can
    // be filtered out for this thread, and the check was flaky.
    assert!(
        !text.contains("nope"),
        "client errors are not logged: {text}"
    );
}
