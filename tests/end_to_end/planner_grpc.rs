//! The real planner and fast policy behind a real gRPC server on 127.0.0.1:0, driven by the
//! real clients: the same answers as in process, grids inline, errors with their kinds, health.

use std::sync::Arc;

use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tpmddn_bench::planner_eval::ground_truth_grid;
use tpmddn_core::planning::{
    ActRequest, CorrectOutcome, CorrectRequest, Correction, NoPathReason, PlanOutcome, PlanRequest,
    PlanTarget, Planner, PlannerSettings, Policy,
};
use tpmddn_core::scene::{AgentConfig, SceneSource};
use tpmddn_core::{Action, ActionFeedback, ErrorKind};
use tpmddn_planner::{AffordancePlanner, DetectionPolicy, POLICY_NAME};
use tpmddn_proto::planner::{
    PLANNER_SERVICE_NAME, POLICY_SERVICE_NAME, PlannerClient, PolicyClient, planner_router,
};
use tpmddn_simulator::SimulatorEngine;
use tpmddn_simulator::render::FrameBuffers;

async fn start() -> (String, tokio::sync::oneshot::Sender<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let (router, _health) = planner_router(
        Arc::new(AffordancePlanner),
        Arc::new(DetectionPolicy::default()),
    )
    .await
    .unwrap();
    tokio::spawn(async move {
        tpmddn_proto::server::serve_router(router, listener, async {
            let _ = rx.await;
        })
        .await
        .unwrap();
    });
    (format!("http://{addr}"), tx)
}

fn house_request() -> (PlanRequest, tpmddn_core::AgentPose) {
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let house = engine
        .prepare(
            &SceneSource::Generated {
                seed: 5,
                rooms: None,
                asset_split: Some("val".into()),
            },
            &agent,
        )
        .unwrap();
    let grid = ground_truth_grid(&house, agent.radius_m, 0.05, &[]);
    let start = house.random_pose(3, 30.0, &agent).unwrap();
    let object = house.scene.items().find(|o| o.parent.is_none()).unwrap();
    let request = PlanRequest {
        episode_id: "episode-1".into(),
        start,
        target: PlanTarget::point(
            [object.center[0], object.center[2]],
            object.object_type.clone(),
        ),
        settings: PlannerSettings::default(),
        grid: Some(grid),
        include_affordance: true,
    };
    (request, start)
}

#[tokio::test]
async fn the_grpc_planner_answers_like_the_in_process_one() {
    let (endpoint, _stop) = start().await;
    let remote = PlannerClient::connect(&endpoint).await.unwrap();
    let local = AffordancePlanner;
    let (request, start) = house_request();
    let r = remote.plan(request.clone()).await.unwrap();
    let l = local.plan(request.clone()).await.unwrap();
    assert_eq!(r, l);
    let PlanOutcome::Plan(plan) = &r else {
        panic!("no plan: {r:?}");
    };
    assert!(!plan.actions.is_empty());
    let affordance = plan.affordance.as_ref().expect("affordance asked for");
    assert_eq!(affordance.values.len(), affordance.geometry.len());

    // Correct after an obstruction straight ahead: the same corrected plan both ways.
    let correct = CorrectRequest {
        episode_id: "episode-1".into(),
        pose: start,
        failed_action: Action::MoveAhead,
        feedback: ActionFeedback::Obstructed,
        target: request.target.clone(),
        settings: PlannerSettings::default(),
        history: Vec::new(),
        grid: request.grid.clone(),
    };
    let rc = remote.correct(correct.clone()).await.unwrap();
    assert_eq!(rc, local.correct(correct.clone()).await.unwrap());
    assert_eq!(rc.correction, Correction::BlockCorrect);
    assert!(matches!(
        rc.outcome,
        Some(CorrectOutcome::Plan(_) | CorrectOutcome::NoPath(_))
    ));
    // Switched off: nothing done.
    let off = CorrectRequest {
        settings: PlannerSettings {
            block_correct: false,
            ..PlannerSettings::default()
        },
        ..correct.clone()
    };
    let r = remote.correct(off).await.unwrap();
    assert_eq!((r.correction, r.outcome), (Correction::Disabled, None));

    // Without grids (and without a memory bank): no map, a typed answer.
    let no_grid = PlanRequest {
        grid: None,
        ..request.clone()
    };
    match remote.plan(no_grid).await.unwrap() {
        PlanOutcome::NoPath(n) => assert_eq!(n.reason, NoPathReason::NoMap),
        other => panic!("{other:?}"),
    }
    // A target far outside the map.
    let far = PlanRequest {
        target: PlanTarget::point([500.0, 500.0], "Sofa"),
        ..request.clone()
    };
    match remote.plan(far).await.unwrap() {
        PlanOutcome::NoPath(n) => assert_eq!(n.reason, NoPathReason::TargetOutsideMap),
        other => panic!("{other:?}"),
    }
    // Malformed input: INVALID_ARGUMENT with the offending field.
    let bad = PlanRequest {
        settings: PlannerSettings {
            n_waypoint: 0,
            ..PlannerSettings::default()
        },
        ..request.clone()
    };
    let e = remote.plan(bad).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("n_waypoint"), "{}", e.message);
    let success = CorrectRequest {
        feedback: ActionFeedback::Success,
        ..correct
    };
    assert_eq!(
        remote.correct(success).await.unwrap_err().kind,
        ErrorKind::InvalidArgument
    );
}

#[tokio::test]
async fn the_grpc_policy_answers_like_the_in_process_one_and_reports_health() {
    let (endpoint, _stop) = start().await;
    let remote = PolicyClient::connect(&endpoint).await.unwrap();
    let local = DetectionPolicy::default();
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let house = engine
        .prepare(
            &SceneSource::Generated {
                seed: 2,
                rooms: None,
                asset_split: Some("val".into()),
            },
            &agent,
        )
        .unwrap();
    let mut buffers = FrameBuffers::new(agent.width, agent.height);
    for k in 0..4 {
        let pose = house.random_pose(k, 30.0, &agent).unwrap();
        let frame = house.frame(&pose, &agent, &mut buffers);
        let types: Vec<String> = frame.instance_types.values().take(3).cloned().collect();
        let request = ActRequest {
            episode_id: "episode-2".into(),
            frame,
            subtask_text: "find a seat".into(),
            candidate_types: types,
            step: k as u32,
            policy: String::new(),
            seed: Some(7),
            // A run's ε_dis crosses the wire: both sides answer alike with it.
            success_distance_m: (k % 2 == 1).then_some(2.0),
        };
        let r = remote.act(request.clone()).await.unwrap();
        assert_eq!(r, local.act(request).await.unwrap());
        assert_eq!(r.policy, POLICY_NAME);
    }
    let pose = house.random_pose(9, 30.0, &agent).unwrap();
    let request = ActRequest {
        episode_id: "episode-2".into(),
        frame: house.frame(&pose, &agent, &mut buffers),
        subtask_text: String::new(),
        candidate_types: vec!["Sofa".into()],
        step: 0,
        policy: "ddn".into(),
        seed: None,
        success_distance_m: None,
    };
    let e = remote.act(request).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);

    let channel = tpmddn_proto::grpc_endpoint(&endpoint)
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut health = HealthClient::new(channel);
    for service in ["", PLANNER_SERVICE_NAME, POLICY_SERVICE_NAME] {
        let status = health
            .check(HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap()
            .into_inner()
            .status;
        assert_eq!(status, ServingStatus::Serving as i32, "{service:?}");
    }
}
