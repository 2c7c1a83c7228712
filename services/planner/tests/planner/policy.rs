//! The fast-tempo policy (ground-truth detections standing in for the DDN network) in
//! generated houses: from a start that faces a visible candidate object with a clear way to
//! it, it turns, approaches and answers Done within ε_dis (in >= 80% of the cases).

use tpmddn_bench::measures::DEFAULT_SUCCESS_DISTANCE_M as EPSILON_DIS_M;
use tpmddn_core::planning::{ActRequest, Policy};
use tpmddn_core::scene::{AgentConfig, SceneSource, SessionSpec};
use tpmddn_core::{Action, AgentPose, ErrorKind};
use tpmddn_planner::policy::Reason;
use tpmddn_planner::{DetectionPolicy, POLICY_NAME};
use tpmddn_simulator::SimulatorEngine;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::render::FrameBuffers;

fn source(seed: u64) -> SceneSource {
    SceneSource::Generated {
        seed,
        rooms: None,
        asset_split: Some("val".into()),
    }
}

/// Starts 2.5 to 4.5 m from a floor object, facing it (yaw rounded to 30°), with the object
/// visible (>= 150 pixels) and a nearly straight free way to it.
fn facing_starts(house: &PreparedHouse, agent: &AgentConfig) -> Vec<(AgentPose, u32, String)> {
    let mut out = Vec::new();
    let mut buffers = FrameBuffers::new(agent.width, agent.height);
    let grid = &house.grid;
    // Objects standing on the floor (not on a receptacle, not hung on a wall).
    for o in house
        .scene
        .items()
        .filter(|o| o.parent.is_none() && o.center[1] - o.aabb_size[1] / 2.0 < 0.1)
    {
        let (ox, oz) = (o.center[0], o.center[2]);
        let Some(goal) = grid.nearest_free(ox, oz, EPSILON_DIS_M - 0.3) else {
            continue;
        };
        let goal_xz = grid.center_of(goal.0, goal.1);
        let mut found = None;
        'cells: for r in (0..grid.rows).step_by(3) {
            for c in (0..grid.cols).step_by(3) {
                if !grid.is_free(c, r) {
                    continue;
                }
                let [x, z] = grid.center_of(c, r);
                let d = ((x - ox).powi(2) + (z - oz).powi(2)).sqrt();
                if !(2.5..=4.5).contains(&d) {
                    continue;
                }
                let straight = ((x - goal_xz[0]).powi(2) + (z - goal_xz[1]).powi(2)).sqrt();
                let Some(geo) = grid.geodesic_distance([x, z], goal_xz) else {
                    continue;
                };
                if geo > straight * 1.1 + 0.2 {
                    continue;
                }
                let yaw = ((ox - x).atan2(oz - z).to_degrees() / 30.0).round() * 30.0;
                let pose = AgentPose::new(x, z, yaw);
                if house.pose_error(&pose, agent).is_some() {
                    continue;
                }
                let frame = house.frame(&pose, agent, &mut buffers);
                let pixels = frame.instance.iter().filter(|id| **id == o.id).count();
                if pixels >= 150 {
                    found = Some(pose);
                    break 'cells;
                }
            }
        }
        if let Some(pose) = found {
            out.push((pose, o.id, o.object_type.clone()));
        }
    }
    out
}

#[test]
fn the_policy_reaches_visible_targets_it_faces() {
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let policy = DetectionPolicy::default();
    let (mut cases, mut reached) = (0, 0);
    let mut failures = Vec::new();
    for seed in 1..=6u64 {
        let house = engine.prepare(&source(seed), &agent).unwrap();
        for (start, id, kind) in facing_starts(&house, &agent).into_iter().take(6) {
            cases += 1;
            let session = engine
                .open(SessionSpec {
                    scene: source(seed),
                    agent,
                    start_pose: Some(start),
                    start_seed: 0,
                })
                .unwrap()
                .session_id;
            let object = house.scene.object(id).unwrap();
            let mut done = false;
            let mut pose = start;
            for step in 0..40 {
                let frame = engine.observe_session(&session).unwrap();
                let d = policy
                    .decide(&frame, std::slice::from_ref(&kind), step, Some(seed))
                    .unwrap();
                if d.action == Action::Done {
                    assert_eq!(d.reason, Reason::Arrived);
                    done = true;
                    break;
                }
                pose = engine.step_session(&session, d.action).unwrap().pose;
            }
            let dist = pose.distance_xz(object.center[0], object.center[2]);
            if done && dist <= EPSILON_DIS_M {
                reached += 1;
            } else {
                failures.push(format!(
                    "house {seed} {kind} from {start:?}: done {done}, {dist:.2} m"
                ));
            }
            engine.close(&session).unwrap();
        }
    }
    let rate = f64::from(reached) / f64::from(cases);
    eprintln!("policy reached {reached}/{cases} ({:.1}%)", rate * 100.0);
    for f in &failures {
        eprintln!("  {f}");
    }
    assert!(cases >= 20, "too few facing starts: {cases}");
    // A rule-based stand-in for the DDN network: its misses are long objects seen end-on
    // (Done a little early) and furniture between it and the target.
    assert!(
        rate >= 0.8,
        "the policy reached {rate:.3} of the visible targets it faced"
    );
}

#[test]
fn the_policy_explores_without_candidates_and_rejects_bad_requests() {
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let house = engine.prepare(&source(3), &agent).unwrap();
    let pose = house.random_pose(5, 30.0, &agent).unwrap();
    let frame = house.frame(
        &pose,
        &agent,
        &mut FrameBuffers::new(agent.width, agent.height),
    );
    let policy = DetectionPolicy::default();
    for step in 0..12 {
        let d = policy
            .decide(&frame, &["NoSuchThing".to_string()], step, Some(1))
            .unwrap();
        assert_eq!(d.reason, Reason::Explore);
        assert!(matches!(
            d.action,
            Action::MoveAhead | Action::RotateLeft | Action::RotateRight
        ));
        assert!(d.sighting.is_none());
    }
    // Deterministic for a seed.
    let a = policy.decide(&frame, &[], 7, Some(42)).unwrap();
    assert_eq!(a, policy.decide(&frame, &[], 7, Some(42)).unwrap());
    let block = |f| futures_lite_block(f);
    let request = ActRequest {
        episode_id: "e".into(),
        frame: frame.clone(),
        subtask_text: String::new(),
        candidate_types: vec!["Sofa".into()],
        step: 0,
        policy: "ddn".into(),
        seed: None,
        success_distance_m: None,
    };
    let e = block(policy.act(request.clone())).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains(POLICY_NAME));
    let mut broken = request.clone();
    broken.policy = String::new();
    broken.frame.depth_m.pop();
    assert_eq!(
        block(policy.act(broken)).unwrap_err().kind,
        ErrorKind::InvalidArgument
    );
    let ok = block(policy.act(ActRequest {
        policy: POLICY_NAME.into(),
        ..request
    }))
    .unwrap();
    assert_eq!(ok.policy, POLICY_NAME);
}

/// Polls a future that never waits (the policy's port does not await anything).
fn futures_lite_block<F: std::future::Future>(f: F) -> F::Output {
    let mut f = std::pin::pin!(f);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    loop {
        if let std::task::Poll::Ready(v) = f.as_mut().poll(&mut cx) {
            return v;
        }
    }
}
