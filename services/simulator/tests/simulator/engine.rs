//! The simulator's behaviour on hand-made houses whose answers are known: collision and
//! feedback, exact depth, segmentation, panoramas, geodesic distances and errors.

use serde_json::json;
use tpmddn_core::scene::{AgentConfig, SceneSource, SessionSpec};
use tpmddn_core::{Action, ActionFeedback, AgentPose, ErrorKind};
use tpmddn_simulator::SimulatorEngine;

/// A 4 m × 4 m room (x, z in [0, 4]) with walls 2.5 m high, optionally an exterior doorway in
/// the wall z = 0 from x = 1.5 to 2.5, and the given objects.
fn room_json(exterior_door: bool, objects: serde_json::Value) -> String {
    let wall = |id: &str, a: [f64; 2], b: [f64; 2]| {
        json!({
            "id": id, "roomId": "room|1", "material": {"name": "PureWhite"},
            "polygon": [
                {"x": a[0], "y": 0.0, "z": a[1]}, {"x": b[0], "y": 0.0, "z": b[1]},
                {"x": a[0], "y": 2.5, "z": a[1]}, {"x": b[0], "y": 2.5, "z": b[1]}
            ]
        })
    };
    let doors = if exterior_door {
        json!([{
            "id": "door|1|exterior", "assetId": "Doorway_1", "room0": "room|1", "room1": "room|1",
            "wall0": "wall|1|south", "wall1": "wall|exterior|south",
            "holePolygon": [{"x": 1.5, "y": 0.0, "z": 0.0}, {"x": 2.5, "y": 2.1, "z": 0.0}],
            "assetPosition": {"x": 2.0, "y": 1.05, "z": 0.0}
        }])
    } else {
        json!([])
    };
    json!({
        "rooms": [{
            "id": "room|1", "roomType": "LivingRoom",
            "floorPolygon": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.0, "y": 0.0, "z": 4.0},
                             {"x": 4.0, "y": 0.0, "z": 4.0}, {"x": 4.0, "y": 0.0, "z": 0.0}]
        }],
        "walls": [
            wall("wall|1|south", [0.0, 0.0], [4.0, 0.0]),
            wall("wall|1|north", [0.0, 4.0], [4.0, 4.0]),
            wall("wall|1|west", [0.0, 0.0], [0.0, 4.0]),
            wall("wall|1|east", [4.0, 0.0], [4.0, 4.0]),
        ],
        "doors": doors,
        "windows": [],
        "objects": objects,
        "metadata": {"schema": "1.0.0"}
    })
    .to_string()
}

fn open(engine: &SimulatorEngine, json: String, pose: AgentPose) -> String {
    engine
        .open(SessionSpec {
            scene: SceneSource::HouseJson {
                name: "hand-made".into(),
                json,
            },
            agent: AgentConfig::default(),
            start_pose: Some(pose),
            start_seed: 0,
        })
        .unwrap()
        .session_id
}

#[test]
fn depth_of_a_wall_at_known_distance_is_exact_to_a_millimetre() {
    let engine = SimulatorEngine::default();
    for (z, yaw, expected) in [(1.0, 0.0, 3.0), (2.75, 0.0, 1.25), (1.0, 180.0, 1.0)] {
        let id = open(
            &engine,
            room_json(false, json!([])),
            AgentPose::new(2.0, z, yaw),
        );
        let frame = engine.observe_session(&id).unwrap();
        assert_eq!((frame.width, frame.height), (300, 300));
        let info = engine.scene_info_of(&id).unwrap();
        let wall_name = if yaw == 0.0 {
            "wall|1|north"
        } else {
            "wall|1|south"
        };
        let wall = info.objects.iter().find(|o| o.name == wall_name).unwrap();
        let mut checked = 0;
        for (i, &inst) in frame.instance.iter().enumerate() {
            if inst == wall.id {
                let d = f64::from(frame.depth_m[i]);
                assert!(
                    (d - expected).abs() < 1e-3,
                    "pixel {i}: depth {d}, expected {expected}"
                );
                checked += 1;
            }
        }
        // The wall fills the middle band of the image.
        assert!(checked > 20_000, "only {checked} wall pixels");
        let centre = 150 * 300 + 150;
        assert_eq!(frame.instance[centre], wall.id);
    }
}

#[test]
fn moving_into_a_wall_is_obstructed_and_leaves_the_pose_unchanged() {
    let engine = SimulatorEngine::default();
    // Facing +z from z = 3.25: 3.5 and 3.75 are free (disc of 0.2 m stays off the wall at 4),
    // 4.0 would cross it.
    let id = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(2.0, 3.25, 0.0),
    );
    let a = engine.step_session(&id, Action::MoveAhead).unwrap();
    assert_eq!(a.feedback, ActionFeedback::Success);
    assert!((a.pose.z - 3.5).abs() < 1e-9);
    let b = engine.step_session(&id, Action::MoveAhead).unwrap();
    assert_eq!(b.feedback, ActionFeedback::Success);
    assert!((b.pose.z - 3.75).abs() < 1e-9);
    let c = engine.step_session(&id, Action::MoveAhead).unwrap();
    assert_eq!(c.feedback, ActionFeedback::Obstructed);
    assert_eq!(c.pose, b.pose);
    assert_eq!(c.steps_taken, 3);
}

#[test]
fn moving_into_furniture_is_obstructed() {
    let engine = SimulatorEngine::default();
    // Bed_1 is 1.47 × 0.91 × 2.07 m; centred at (2, 2) it spans z in [0.965, 3.035].
    let bed = json!([{"id": "Bed|1|0", "assetId": "Bed_1", "kinematic": true,
        "position": {"x": 2.0, "y": 0.455, "z": 2.0}, "rotation": {"x": 0, "y": 0, "z": 0}}]);
    let id = open(
        &engine,
        room_json(false, bed),
        AgentPose::new(2.0, 0.55, 0.0),
    );
    // From z = 0.55 the disc's front is at 0.75; one step reaches 0.8, whose disc front (1.0)
    // would overlap the bed's foot at 0.965.
    let s = engine.step_session(&id, Action::MoveAhead).unwrap();
    assert_eq!(s.feedback, ActionFeedback::Obstructed);
    assert!((s.pose.z - 0.55).abs() < 1e-9);
    // Turning right (to +x) and moving is free.
    engine.step_session(&id, Action::RotateRight).unwrap();
    engine.step_session(&id, Action::RotateRight).unwrap();
    engine.step_session(&id, Action::RotateRight).unwrap();
    let s = engine.step_session(&id, Action::MoveAhead).unwrap();
    assert_eq!(s.pose.yaw_deg, 90.0);
    assert_eq!(s.feedback, ActionFeedback::Success);
    assert!((s.pose.x - 2.25).abs() < 1e-9);
}

#[test]
fn walking_out_of_an_exterior_door_is_out_of_bounds() {
    let engine = SimulatorEngine::default();
    let id = open(
        &engine,
        room_json(true, json!([])),
        AgentPose::new(2.0, 0.3, 180.0),
    );
    // Facing -z through the doorway (x in [1.5, 2.5]): 0.3 -> 0.05 is still on the floor,
    // the next step would leave the house.
    let a = engine.step_session(&id, Action::MoveAhead).unwrap();
    assert_eq!(a.feedback, ActionFeedback::Success);
    let b = engine.step_session(&id, Action::MoveAhead).unwrap();
    assert_eq!(b.feedback, ActionFeedback::OutOfBounds);
    assert_eq!(b.pose, a.pose);
    // Without the door the same move is obstructed by the wall.
    let id = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(2.0, 0.3, 180.0),
    );
    assert_eq!(
        engine
            .step_session(&id, Action::MoveAhead)
            .unwrap()
            .feedback,
        ActionFeedback::Obstructed
    );
}

#[test]
fn rotations_looks_and_done() {
    let engine = SimulatorEngine::default();
    let id = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(2.0, 2.0, 0.0),
    );
    assert_eq!(
        engine
            .step_session(&id, Action::RotateLeft)
            .unwrap()
            .pose
            .yaw_deg,
        330.0
    );
    assert_eq!(
        engine
            .step_session(&id, Action::RotateRight)
            .unwrap()
            .pose
            .yaw_deg,
        0.0
    );
    let horizons: Vec<(f64, ActionFeedback)> =
        [Action::LookDown, Action::LookDown, Action::LookDown]
            .into_iter()
            .map(|a| {
                let s = engine.step_session(&id, a).unwrap();
                (s.pose.horizon_deg, s.feedback)
            })
            .collect();
    assert_eq!(
        horizons,
        vec![
            (30.0, ActionFeedback::Success),
            (60.0, ActionFeedback::Success),
            (60.0, ActionFeedback::OutOfBounds)
        ]
    );
    for _ in 0..3 {
        engine.step_session(&id, Action::LookUp).unwrap();
    }
    let s = engine.step_session(&id, Action::LookUp).unwrap();
    assert_eq!(
        (s.pose.horizon_deg, s.feedback),
        (-30.0, ActionFeedback::OutOfBounds)
    );
    let before = s.pose;
    let d = engine.step_session(&id, Action::Done).unwrap();
    assert_eq!((d.feedback, d.pose), (ActionFeedback::Success, before));
    assert_eq!(d.steps_taken, 10);
    let reset = engine.reset_session(&id, None).unwrap();
    assert_eq!(reset.pose, AgentPose::new(2.0, 2.0, 0.0));
    assert_eq!(
        engine.step_session(&id, Action::Done).unwrap().steps_taken,
        1
    );
}

#[test]
fn looking_down_sees_the_floor_at_the_analytic_depth() {
    let engine = SimulatorEngine::default();
    let id = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(2.0, 1.0, 0.0),
    );
    engine.step_session(&id, Action::LookDown).unwrap();
    engine.step_session(&id, Action::LookDown).unwrap();
    let frame = engine.observe_session(&id).unwrap();
    let info = engine.scene_info_of(&id).unwrap();
    let floor = info
        .objects
        .iter()
        .find(|o| o.object_type == "Floor")
        .unwrap();
    let k = frame.intrinsics;
    let (hs, hc) = 60f64.to_radians().sin_cos();
    let mut n = 0;
    for row in 0..300u32 {
        for col in 0..300u32 {
            let i = (row * 300 + col) as usize;
            if frame.instance[i] != floor.id {
                continue;
            }
            // Camera ray (x, y, 1) in camera frame; world y component = y*cos(h) - sin(h).
            let y = -(f64::from(row) + 0.5 - k.cy) / k.fy;
            let down = y * hc - hs;
            let expected = 1.5 / -down;
            assert!(
                (f64::from(frame.depth_m[i]) - expected).abs() < 1e-3,
                "row {row}: {} vs {expected}",
                frame.depth_m[i]
            );
            n += 1;
        }
    }
    assert!(n > 10_000, "only {n} floor pixels");
}

#[test]
fn panorama_has_twelve_views_and_costs_no_step() {
    let engine = SimulatorEngine::default();
    let id = engine
        .open(SessionSpec {
            scene: SceneSource::Generated {
                seed: 5,
                rooms: Some(4),
                asset_split: None,
            },
            agent: AgentConfig::default(),
            start_pose: None,
            start_seed: 9,
        })
        .unwrap();
    let frames = engine.panorama_session(&id.session_id).unwrap();
    assert_eq!(frames.len(), 12);
    for (k, f) in frames.iter().enumerate() {
        let expected = (id.pose.yaw_deg + 30.0 * k as f64).rem_euclid(360.0);
        assert!((f.agent_pose.yaw_deg - expected).abs() < 1e-9);
        f.validate().unwrap();
    }
    let s = engine.step_session(&id.session_id, Action::Done).unwrap();
    assert_eq!(s.steps_taken, 1);
    assert_eq!(s.pose, id.pose);
}

#[test]
fn every_segmentation_id_is_an_object_of_the_scene() {
    let engine = SimulatorEngine::default();
    for seed in 0..6u64 {
        let s = engine
            .open(SessionSpec {
                scene: SceneSource::Generated {
                    seed,
                    rooms: Some([1, 3, 5, 7, 9, 10][seed as usize]),
                    asset_split: None,
                },
                agent: AgentConfig::default(),
                start_pose: None,
                start_seed: seed,
            })
            .unwrap();
        let info = engine.scene_info_of(&s.session_id).unwrap();
        let ids: std::collections::BTreeSet<u32> = info.objects.iter().map(|o| o.id).collect();
        for f in engine.panorama_session(&s.session_id).unwrap() {
            for &i in &f.instance {
                assert!(
                    i == 0 || ids.contains(&i),
                    "seed {seed}: id {i} is not an object of the scene"
                );
            }
            for (id, ty) in &f.instance_types {
                let o = info.objects.iter().find(|o| o.id == *id).unwrap();
                assert_eq!(&o.object_type, ty);
            }
            // Depth and segmentation agree: a pixel hits something exactly when its id is set.
            for (d, i) in f.depth_m.iter().zip(&f.instance) {
                assert_eq!(*d > 0.0, *i != 0);
            }
        }
    }
}

#[test]
fn world_from_camera_maps_pixels_back_onto_the_wall() {
    let engine = SimulatorEngine::default();
    let id = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(1.0, 1.5, 30.0),
    );
    let f = engine.observe_session(&id).unwrap();
    let info = engine.scene_info_of(&id).unwrap();
    for (col, row) in [(10u32, 150u32), (150, 150), (290, 40), (200, 260)] {
        let i = (row * 300 + col) as usize;
        let p = f.intrinsics.unproject(col, row, f64::from(f.depth_m[i]));
        let w = f.world_from_camera * nalgebra::Point3::new(p[0], p[1], p[2]);
        let o = info.objects.iter().find(|o| o.id == f.instance[i]).unwrap();
        match o.name.as_str() {
            "wall|1|north" => assert!((w.z - 4.0).abs() < 2e-3, "{w:?}"),
            "wall|1|east" => assert!((w.x - 4.0).abs() < 2e-3, "{w:?}"),
            _ if o.object_type == "Floor" => assert!(w.y.abs() < 2e-3, "{w:?}"),
            _ if o.object_type == "Ceiling" => assert!((w.y - 2.5).abs() < 2e-3, "{w:?}"),
            other => panic!("unexpected surface {other} at pixel ({col}, {row})"),
        }
    }
}

#[test]
fn geodesic_distance_follows_the_floor() {
    let engine = SimulatorEngine::default();
    let id = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(2.0, 2.0, 0.0),
    );
    let straight = engine
        .geodesic(&id, [0.5, 0.5], [3.5, 0.5])
        .unwrap()
        .unwrap();
    assert!((straight - 3.0).abs() < 0.11, "{straight}");
    let diagonal = engine
        .geodesic(&id, [0.5, 0.5], [3.5, 3.5])
        .unwrap()
        .unwrap();
    assert!((diagonal - 3.0 * 2f64.sqrt()).abs() < 0.15, "{diagonal}");
    // A bed across the middle makes the path go around it.
    let bed = json!([{"id": "Bed|1|0", "assetId": "Bed_1", "kinematic": true,
        "position": {"x": 2.0, "y": 0.455, "z": 2.0}, "rotation": {"x": 0, "y": 90, "z": 0}}]);
    let id = open(
        &engine,
        room_json(false, bed),
        AgentPose::new(0.5, 0.5, 0.0),
    );
    let around = engine
        .geodesic(&id, [2.0, 0.5], [2.0, 3.5])
        .unwrap()
        .unwrap();
    assert!(around > 3.3, "{around}");
    assert!(engine.geodesic(&id, [f64::NAN, 0.0], [1.0, 1.0]).is_err());
}

#[test]
fn bad_requests_get_the_right_error_kinds() {
    let engine = SimulatorEngine::default();
    assert_eq!(
        engine.step_session("nope", Action::Done).unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert_eq!(engine.close("nope").unwrap_err().kind, ErrorKind::NotFound);
    let spec = |json: String, pose: AgentPose| SessionSpec {
        scene: SceneSource::HouseJson {
            name: "bad.json".into(),
            json,
        },
        agent: AgentConfig::default(),
        start_pose: Some(pose),
        start_seed: 0,
    };
    // A start pose inside a wall, outside the house, or looking too far down.
    for pose in [
        AgentPose::new(0.1, 2.0, 0.0),
        AgentPose::new(9.0, 9.0, 0.0),
        AgentPose {
            horizon_deg: 75.0,
            ..AgentPose::new(2.0, 2.0, 0.0)
        },
    ] {
        let e = engine
            .open(spec(room_json(false, json!([])), pose))
            .unwrap_err();
        assert_eq!(
            e.kind,
            ErrorKind::InvalidArgument,
            "{pose:?}: {}",
            e.message
        );
    }
    // Malformed house: the message names the house and the field.
    let e = engine
        .open(spec(
            r#"{"rooms": [{"id": 3}], "walls": []}"#.into(),
            AgentPose::new(1.0, 1.0, 0.0),
        ))
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message.contains("bad.json") && e.message.contains("rooms[0]"),
        "{}",
        e.message
    );
    // Unknown asset: named.
    let ghost = json!([{"id": "Ghost|1|0", "assetId": "Ghost_42", "kinematic": true,
        "position": {"x": 2.0, "y": 0.5, "z": 2.0}, "rotation": {"x": 0, "y": 0, "z": 0}}]);
    let e = engine
        .open(spec(room_json(false, ghost), AgentPose::new(1.0, 1.0, 0.0)))
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message.contains("Ghost_42") && e.message.contains("objects[0]"),
        "{}",
        e.message
    );
    // Unknown iTHOR scene and bad settings.
    let e = engine
        .open(SessionSpec {
            scene: SceneSource::Ithor {
                scene: "FloorPlan999".into(),
            },
            agent: AgentConfig::default(),
            start_pose: None,
            start_seed: 0,
        })
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound);
    let e = engine
        .open(SessionSpec {
            scene: SceneSource::Generated {
                seed: 1,
                rooms: Some(2),
                asset_split: Some("holdout".into()),
            },
            agent: AgentConfig::default(),
            start_pose: None,
            start_seed: 0,
        })
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    let e = engine
        .open(SessionSpec {
            scene: SceneSource::Generated {
                seed: 1,
                rooms: Some(2),
                asset_split: None,
            },
            agent: AgentConfig {
                radius_m: -1.0,
                ..AgentConfig::default()
            },
            start_pose: None,
            start_seed: 0,
        })
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
}

#[test]
fn sessions_are_independent_and_closable() {
    let engine = SimulatorEngine::default();
    let a = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(2.0, 2.0, 0.0),
    );
    let b = open(
        &engine,
        room_json(false, json!([])),
        AgentPose::new(2.0, 2.0, 0.0),
    );
    assert_ne!(a, b);
    engine.step_session(&a, Action::MoveAhead).unwrap();
    assert_eq!(
        engine.step_session(&b, Action::Done).unwrap().pose,
        AgentPose::new(2.0, 2.0, 0.0)
    );
    engine.close(&a).unwrap();
    assert_eq!(
        engine.observe_session(&a).unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert!(engine.observe_session(&b).is_ok());
    assert_eq!(engine.session_count(), 1);
}

#[test]
fn random_start_poses_are_navigable_and_seeded() {
    let engine = SimulatorEngine::default();
    let spec = |start_seed| SessionSpec {
        scene: SceneSource::Generated {
            seed: 11,
            rooms: Some(5),
            asset_split: None,
        },
        agent: AgentConfig::default(),
        start_pose: None,
        start_seed,
    };
    let a = engine.open(spec(3)).unwrap();
    let b = engine.open(spec(3)).unwrap();
    assert_eq!(a.pose, b.pose);
    for seed in 0..30 {
        let s = engine.open(spec(seed)).unwrap();
        assert_eq!(s.pose.yaw_deg % 30.0, 0.0);
        // Re-opening at that pose explicitly is accepted: it is navigable.
        let mut explicit = spec(0);
        explicit.start_pose = Some(s.pose);
        engine.open(explicit).unwrap();
    }
}

struct OneEpisode;

impl tpmddn_core::ports::EpisodeResolver for OneEpisode {
    fn resolve(
        &self,
        split: &str,
        episode_id: &str,
    ) -> Result<(SceneSource, AgentPose), tpmddn_core::CoreError> {
        if split == "test" && episode_id == "ep-1" {
            Ok((
                SceneSource::HouseJson {
                    name: "ep-1 house".into(),
                    json: room_json(false, json!([])),
                },
                AgentPose::new(1.0, 3.0, 90.0),
            ))
        } else {
            Err(tpmddn_core::CoreError::not_found(format!(
                "no episode {episode_id} in {split}"
            )))
        }
    }
}

#[test]
fn sessions_open_from_dataset_episodes_with_their_start_pose() {
    let episode = |id: &str| SessionSpec {
        scene: SceneSource::Episode {
            split: "test".into(),
            episode_id: id.into(),
        },
        agent: AgentConfig::default(),
        start_pose: None,
        start_seed: 0,
    };
    let plain = SimulatorEngine::default();
    assert_eq!(
        plain.open(episode("ep-1")).unwrap_err().kind,
        ErrorKind::FailedPrecondition
    );
    let engine = SimulatorEngine::default().with_episodes(std::sync::Arc::new(OneEpisode));
    let s = engine.open(episode("ep-1")).unwrap();
    assert_eq!(s.pose, AgentPose::new(1.0, 3.0, 90.0));
    assert_eq!(s.house_id, "ep-1 house");
    // An explicit start pose wins over the episode's.
    let mut spec = episode("ep-1");
    spec.start_pose = Some(AgentPose::new(2.0, 2.0, 0.0));
    assert_eq!(
        engine.open(spec).unwrap().pose,
        AgentPose::new(2.0, 2.0, 0.0)
    );
    assert_eq!(
        engine.open(episode("ep-9")).unwrap_err().kind,
        ErrorKind::NotFound
    );
}

#[test]
fn house_json_houses_are_prepared_once_per_exact_text() {
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let source = |name: &str, json: String| SceneSource::HouseJson {
        name: name.into(),
        json,
    };
    let a = engine
        .prepare(&source("a.json", room_json(false, json!([]))), &agent)
        .unwrap();
    let again = engine
        .prepare(&source("a.json", room_json(false, json!([]))), &agent)
        .unwrap();
    assert!(
        std::sync::Arc::ptr_eq(&a, &again),
        "the same text is reused"
    );
    // Another text, or another name (the house id), is another house.
    let door = engine
        .prepare(&source("a.json", room_json(true, json!([]))), &agent)
        .unwrap();
    assert!(!std::sync::Arc::ptr_eq(&a, &door));
    let renamed = engine
        .prepare(&source("b.json", room_json(false, json!([]))), &agent)
        .unwrap();
    assert!(!std::sync::Arc::ptr_eq(&a, &renamed));
    assert_eq!(renamed.scene.house_id, "b.json");
    // Bad text is not cached: it fails every time.
    for _ in 0..2 {
        let Err(e) = engine.prepare(&source("bad.json", "{".into()), &agent) else {
            panic!("bad house JSON was prepared");
        };
        assert_eq!(e.kind, ErrorKind::InvalidArgument);
        assert!(e.message.contains("bad.json"), "{}", e.message);
    }
}

/// A square room `side` metres wide (x, z in [0, side]) with four walls and nothing in it.
fn square_room_json(side: f64) -> String {
    let wall = |id: &str, a: [f64; 2], b: [f64; 2]| {
        json!({
            "id": id, "roomId": "room|1", "material": {"name": "PureWhite"},
            "polygon": [
                {"x": a[0], "y": 0.0, "z": a[1]}, {"x": b[0], "y": 0.0, "z": b[1]},
                {"x": a[0], "y": 2.5, "z": a[1]}, {"x": b[0], "y": 2.5, "z": b[1]}
            ]
        })
    };
    json!({
        "rooms": [{
            "id": "room|1", "roomType": "LivingRoom",
            "floorPolygon": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.0, "y": 0.0, "z": side},
                             {"x": side, "y": 0.0, "z": side}, {"x": side, "y": 0.0, "z": 0.0}]
        }],
        "walls": [
            wall("wall|1|south", [0.0, 0.0], [side, 0.0]),
            wall("wall|1|north", [0.0, side], [side, side]),
            wall("wall|1|west", [0.0, 0.0], [0.0, side]),
            wall("wall|1|east", [side, 0.0], [side, side]),
        ],
        "doors": [], "windows": [], "objects": [],
        "metadata": {"schema": "1.0.0"}
    })
    .to_string()
}

#[test]
fn session_ids_are_unguessable() {
    let engine = SimulatorEngine::default();
    let ids: std::collections::BTreeSet<String> = (0..20)
        .map(|_| {
            open(
                &engine,
                room_json(false, json!([])),
                AgentPose::new(2.0, 2.0, 0.0),
            )
        })
        .collect();
    assert_eq!(ids.len(), 20);
    for id in &ids {
        assert_eq!(id.len(), 2 + 32, "{id}");
        assert!(id.starts_with("s-"), "{id}");
        assert!(id[2..].chars().all(|c| c.is_ascii_hexdigit()), "{id}");
    }
}

#[test]
fn a_house_too_large_for_its_navigable_grid_is_refused_before_it_is_built() {
    let engine = SimulatorEngine::default();
    let spec = |side: f64, grid_cell_m: f64| SessionSpec {
        scene: SceneSource::HouseJson {
            name: format!("{side}m.json"),
            json: square_room_json(side),
        },
        agent: AgentConfig {
            grid_cell_m,
            ..AgentConfig::default()
        },
        start_pose: Some(AgentPose::new(1.0, 1.0, 0.0)),
        start_seed: 0,
    };
    // A floor a kilometre wide: 10^8 cells at 0.1 m.
    let e = engine.open(spec(1000.0, 0.1)).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message
            .starts_with("scene: house \"1000m.json\" spans 1000.0 m × 1000.0 m")
            && e.message.contains("agent.grid_cell_m 0.1")
            && e.message.contains("at most 4194304"),
        "{}",
        e.message
    );
    // 60 m across is fine at 0.1 m (360,000 cells) but not at 0.02 m (9,000,000).
    assert!(engine.open(spec(60.0, 0.1)).is_ok());
    let e = engine.open(spec(60.0, 0.02)).unwrap_err();
    assert!(e.message.contains("9000000 cells"), "{}", e.message);
}
