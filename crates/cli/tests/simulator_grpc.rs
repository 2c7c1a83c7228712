//! The real simulator behind a real gRPC server on 127.0.0.1:0, driven by the real client —
//! in process, and as the `tpmddn serve simulator` command a container would run.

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
        (status, s.rooms)
    });
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(
        result.0,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );
    assert_eq!(result.1, 6);
}
