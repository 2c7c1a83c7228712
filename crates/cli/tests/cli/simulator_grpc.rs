//! The real simulator behind a real gRPC server on 127.0.0.1:0, driven by the real client —
//! in process, and as the `tpmddn serve simulator` command a container would run (its agent
//! and trusted listeners, its session flags). What one request may allocate is bounded.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::Arc;

use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{AgentConfig, SceneSource, SessionSpec};
use tpmddn_core::{Action, ActionFeedback, AgentPose, ErrorKind};
use tpmddn_proto::SimulatorClient;
use tpmddn_simulator::SimulatorEngine;

async fn start() -> (String, tokio::sync::oneshot::Sender<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let engine = Arc::new(SimulatorEngine::default());
    tokio::spawn(async move {
        tpmddn_proto::server::serve_simulator(engine, listener, async {
            let _ = rx.await;
        })
        .await
        .unwrap();
    });
    (format!("http://{addr}"), tx)
}

fn spec(seed: u64) -> SessionSpec {
    SessionSpec {
        scene: SceneSource::Generated {
            seed,
            rooms: Some(6),
            asset_split: Some("test".into()),
        },
        agent: AgentConfig::default(),
        start_pose: None,
        start_seed: 4,
    }
}

#[tokio::test]
async fn the_grpc_simulator_answers_like_the_in_process_one() {
    let (endpoint, _stop) = start().await;
    let remote = SimulatorClient::connect(&endpoint).await.unwrap();
    let local = SimulatorEngine::default();
    let r = remote.create_session(spec(31)).await.unwrap();
    let l = local.create_session(spec(31)).await.unwrap();
    assert_eq!(r.house_id, l.house_id);
    assert_eq!(r.pose, l.pose);
    assert_eq!(r.navigable_area_m2, l.navigable_area_m2);
    let actions = [
        Action::MoveAhead,
        Action::RotateRight,
        Action::MoveAhead,
        Action::LookDown,
        Action::MoveAhead,
        Action::Done,
    ];
    for a in actions {
        let ro = remote.step(&r.session_id, a).await.unwrap();
        let lo = local.step(&l.session_id, a).await.unwrap();
        assert_eq!(ro, lo);
    }
    let rf = remote.observe(&r.session_id).await.unwrap();
    let lf = local.observe(&l.session_id).await.unwrap();
    assert_eq!(rf.rgb, lf.rgb);
    assert_eq!(rf.depth_m, lf.depth_m);
    assert_eq!(rf.instance, lf.instance);
    assert_eq!(rf.instance_types, lf.instance_types);
    assert!(
        (rf.world_from_camera.translation.vector - lf.world_from_camera.translation.vector).norm()
            < 1e-9
    );
    // A 12-view panorama is ~12 MB on the wire: above tonic's default 4 MiB limit.
    let rp = remote.panorama(&r.session_id).await.unwrap();
    assert_eq!(rp.len(), 12);
    assert_eq!(
        rp[11].depth_m,
        local.panorama(&l.session_id).await.unwrap()[11].depth_m
    );
    let info = remote.scene_info(&r.session_id).await.unwrap();
    assert_eq!(info, local.scene_info(&l.session_id).await.unwrap());
    let a = info
        .objects
        .iter()
        .find(|o| o.object_type == "Sofa" || o.object_type == "Bed")
        .unwrap();
    let d = remote
        .geodesic_distance(
            &r.session_id,
            [r.pose.x, r.pose.z],
            [a.center[0], a.center[2]],
        )
        .await
        .unwrap();
    assert_eq!(
        d,
        local
            .geodesic_distance(
                &l.session_id,
                [l.pose.x, l.pose.z],
                [a.center[0], a.center[2]]
            )
            .await
            .unwrap()
    );
    remote.close_session(&r.session_id).await.unwrap();
    assert_eq!(
        remote.observe(&r.session_id).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
}

#[tokio::test]
async fn bad_requests_come_back_as_typed_errors() {
    let (endpoint, _stop) = start().await;
    let client = SimulatorClient::connect(&endpoint).await.unwrap();
    let e = client
        .step("no-such-session", Action::MoveAhead)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound);
    let mut bad_pose = spec(2);
    bad_pose.start_pose = Some(AgentPose::new(-50.0, -50.0, 0.0));
    let e = client.create_session(bad_pose).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("start pose"), "{}", e.message);
    let e = client
        .create_session(SessionSpec {
            scene: SceneSource::HouseJson {
                name: "broken.json".into(),
                json: "{\"rooms\": 3}".into(),
            },
            ..spec(1)
        })
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("broken.json"), "{}", e.message);
    // The server keeps serving after bad input.
    let s = client.create_session(spec(3)).await.unwrap();
    assert_eq!(
        client
            .step(&s.session_id, Action::Done)
            .await
            .unwrap()
            .feedback,
        ActionFeedback::Success
    );
}

/// A one-room generated house with `agent` (cheap to build and render).
fn small(agent: AgentConfig) -> SessionSpec {
    SessionSpec {
        scene: SceneSource::Generated {
            seed: 3,
            rooms: Some(1),
            asset_split: Some("test".into()),
        },
        agent,
        start_pose: None,
        start_seed: 1,
    }
}

#[tokio::test]
async fn oversized_cameras_are_refused_naming_the_fields_and_the_caps_still_render() {
    let (endpoint, _stop) = start().await;
    let client = SimulatorClient::connect(&endpoint).await.unwrap();
    // The request that once took the process down: 4096 × 4096 pixels, 360 views.
    let huge = AgentConfig {
        width: 4096,
        height: 4096,
        panorama_views: 360,
        ..AgentConfig::default()
    };
    let e = client.create_session(small(huge)).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message.starts_with(
            "agent.width × agent.height: at most 1048576 pixels a frame, got 4096 × 4096"
        ),
        "{}",
        e.message
    );
    // Frames within the per-frame cap but too many of them.
    let many = AgentConfig {
        width: 640,
        height: 480,
        panorama_views: 13,
        ..AgentConfig::default()
    };
    let e = client.create_session(small(many)).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message.starts_with(
            "agent.width × agent.height × agent.panorama_views: at most 3686400 pixels a \
             panorama, got 640 × 480 × 13"
        ),
        "{}",
        e.message
    );
    // A house JSON over 8 MiB is refused before it is parsed.
    let e = client
        .create_session(SessionSpec {
            scene: SceneSource::HouseJson {
                name: "big.json".into(),
                json: " ".repeat(tpmddn_core::limits::MAX_HOUSE_JSON_BYTES + 1),
            },
            ..small(AgentConfig::default())
        })
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message
            .starts_with("scene.house_json.json: at most 8388608 bytes"),
        "{}",
        e.message
    );

    // At the panorama cap (12 views of 640 × 480) the panorama renders and crosses the wire.
    let at_cap = AgentConfig {
        width: 640,
        height: 480,
        panorama_views: 12,
        ..AgentConfig::default()
    };
    let s = client.create_session(small(at_cap)).await.unwrap();
    let frames = client.panorama(&s.session_id).await.unwrap();
    assert_eq!(frames.len(), 12);
    assert!(frames.iter().all(|f| (f.width, f.height) == (640, 480)));
    assert!(
        frames[0].instance.iter().any(|&id| id > 0),
        "it sees the room"
    );
    client.close_session(&s.session_id).await.unwrap();
    // At the frame cap (1024 × 1024) one observation renders.
    let big_frame = AgentConfig {
        width: 1024,
        height: 1024,
        panorama_views: 1,
        ..AgentConfig::default()
    };
    let s = client.create_session(small(big_frame)).await.unwrap();
    let frame = client.observe(&s.session_id).await.unwrap();
    assert_eq!(frame.depth_m.len(), 1024 * 1024);
}

/// The `simulator listening on` and `simulator trusted listening on` addresses a `serve
/// simulator` process prints (in either order).
fn listen_lines(child: &mut std::process::Child) -> (String, String) {
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let (mut agent, mut trusted) = (None, None);
    while agent.is_none() || trusted.is_none() {
        let line = lines
            .next()
            .expect("the server printed its addresses")
            .unwrap();
        if let Some(a) = line.strip_prefix("simulator listening on ") {
            agent = Some(a.trim().to_string());
        } else if let Some(a) = line.strip_prefix("simulator trusted listening on ") {
            trusted = Some(a.trim().to_string());
        }
    }
    (agent.unwrap(), trusted.unwrap())
}

#[test]
fn the_serve_command_listens_answers_health_and_stops() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .args(["serve", "simulator", "--listen", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line.trim().rsplit(' ').next().unwrap().to_string();
    assert!(line.starts_with("simulator listening on"), "{line}");
    let rt = tokio::runtime::Runtime::new().unwrap();
    let result = rt.block_on(async {
        let channel = tonic::transport::Endpoint::from_shared(format!("http://{addr}"))
            .unwrap()
            .connect()
            .await
            .unwrap();
        let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
        let status = health
            .check(tonic_health::pb::HealthCheckRequest {
                service: "tpmddn.v1.Simulator".into(),
            })
            .await
            .unwrap()
            .into_inner()
            .status;
        let client = SimulatorClient::connect(&addr).await.unwrap();
        let s = client.create_session(spec(8)).await.unwrap();
        // Without --trusted-listen no listener serves ground truth.
        let refused = client.scene_info(&s.session_id).await.unwrap_err().kind;
        (status, s.rooms, refused)
    });
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(
        result.0,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );
    assert_eq!(result.1, 6);
    assert_eq!(result.2, ErrorKind::PermissionDenied);
}

#[test]
fn the_serve_command_serves_ground_truth_only_on_its_trusted_listener() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .args([
            "serve",
            "simulator",
            "--listen",
            "127.0.0.1:0",
            "--trusted-listen",
            "127.0.0.1:0",
            "--max-sessions-per-caller",
            "2",
            "--session-idle-timeout",
            "1h",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let (agent_addr, trusted_addr) = listen_lines(&mut child);
    assert_ne!(agent_addr, trusted_addr);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let outcome = rt.block_on(async {
        let agent = SimulatorClient::connect(&agent_addr).await.unwrap();
        let s = agent.create_session(spec(8)).await.unwrap();
        let on_agent = agent.scene_info(&s.session_id).await.unwrap_err();
        let geodesic = agent
            .geodesic_distance(&s.session_id, [0.0, 0.0], [1.0, 1.0])
            .await
            .unwrap_err();
        // The same session, with its token, on the trusted listener.
        let evaluator = SimulatorClient::connect(&trusted_addr).await.unwrap();
        let token = agent.session_token(&s.session_id).unwrap();
        evaluator.adopt_session(&s.session_id, &token).unwrap();
        let info = evaluator.scene_info(&s.session_id).await.unwrap();
        // --max-sessions-per-caller 2: this caller (127.0.0.1) holds one; a second, then no more
        // on either listener.
        evaluator.create_session(spec(9)).await.unwrap();
        let third = agent.create_session(spec(10)).await.unwrap_err();
        (on_agent, geodesic, info.rooms.len(), third)
    });
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    let (on_agent, geodesic, rooms, third) = outcome;
    assert_eq!(
        on_agent.kind,
        ErrorKind::PermissionDenied,
        "{}",
        on_agent.message
    );
    assert!(
        on_agent.message.contains("trusted listener"),
        "{}",
        on_agent.message
    );
    assert_eq!(geodesic.kind, ErrorKind::PermissionDenied);
    assert_eq!(rooms, 6);
    assert_eq!(
        third.kind,
        ErrorKind::ResourceExhausted,
        "{}",
        third.message
    );
    assert!(
        third
            .message
            .contains("holds 2 open sessions, at most 2 per caller"),
        "{}",
        third.message
    );
    assert!(status.success(), "SIGTERM stops both listeners: {status}");
}

#[test]
fn the_serve_command_refuses_bad_session_settings() {
    for (flag, value) in [
        ("--session-idle-timeout", "0"),
        ("--session-idle-timeout", "ten minutes"),
        ("--max-sessions-per-caller", "0"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
            .args(["serve", "simulator", "--listen", "127.0.0.1:0", flag, value])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{flag} {value} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{flag} {value}: {err}");
    }
}
