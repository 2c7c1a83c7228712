//! Conversions between core types and `tpmddn.v1` messages: round trips, defaults and
//! malformed wire data.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use prost::Message;
use tpmddn_core::scene::{RoomInfo, SceneInfo, SceneObject, SessionInfo, StepOutcome};
use tpmddn_core::{
    Action, ActionFeedback, AgentConfig, AgentPose, CoreError, ErrorKind, Frame, Intrinsics,
    SceneSource, SessionSpec,
};
use tpmddn_proto::convert::{
    action_from_wire, action_to_wire, feedback_from_wire, frame_from_wire, isometry_from_matrix,
    matrix_from_isometry,
};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::{FILE_DESCRIPTOR_SET, error_from_status, status_from_error};

fn camera_pose() -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 30f64.to_radians())
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 30f64.to_radians());
    Isometry3::from_parts(Translation3::new(1.25, 1.5, -3.75), rotation)
}

fn frame(width: u32, height: u32) -> Frame {
    let n = (width * height) as usize;
    Frame {
        width,
        height,
        rgb: (0..n * 3).map(|i| (i * 7 % 251) as u8).collect(),
        depth_m: (0..n).map(|i| i as f32 * 0.013 + 0.1).collect(),
        instance: (0..n).map(|i| (i % 5) as u32 * 1000 + 3).collect(),
        instance_types: BTreeMap::from([(3, "Floor".to_string()), (1003, "Sofa".to_string())]),
        intrinsics: Intrinsics::from_hfov(width, height, 90.0),
        world_from_camera: camera_pose(),
        agent_pose: AgentPose {
            x: 1.25,
            z: -3.75,
            yaw_deg: 30.0,
            horizon_deg: 30.0,
        },
    }
}

fn assert_isometry_close(a: &Isometry3<f64>, b: &Isometry3<f64>) {
    let diff = (a.to_homogeneous() - b.to_homogeneous()).abs().max();
    assert!(diff < 1e-12, "isometries differ by {diff}");
}

fn assert_invalid(result: Result<impl std::fmt::Debug, CoreError>, field: &str) -> String {
    let err = result.expect_err("conversion should fail");
    assert_eq!(err.kind, ErrorKind::InvalidArgument, "{}", err.message);
    assert!(
        err.message.starts_with(field),
        "message {:?} should start with {field:?}",
        err.message
    );
    err.message
}

#[test]
fn frame_round_trips_through_the_wire_bytes() {
    let original = frame(7, 5);
    let wire = pb::Frame::from(original.clone());
    assert_eq!(wire.rgb.len(), 7 * 5 * 3);
    assert_eq!(wire.depth_m.len(), 7 * 5 * 4);
    assert_eq!(wire.instance.len(), 7 * 5 * 4);
    assert_eq!(&wire.depth_m[4..8], &original.depth_m[1].to_le_bytes());
    assert_eq!(&wire.instance[4..8], &original.instance[1].to_le_bytes());
    assert_eq!(wire.world_from_camera.len(), 16);
    assert_eq!(
        wire.world_from_camera[3], 1.25,
        "row-major: translation x at [0][3]"
    );
    assert_eq!(&wire.world_from_camera[12..], &[0.0, 0.0, 0.0, 1.0]);

    let bytes = wire.encode_to_vec();
    let decoded = pb::Frame::decode(bytes.as_slice()).unwrap();
    let back = Frame::try_from(decoded).unwrap();
    assert_eq!(back.width, original.width);
    assert_eq!(back.height, original.height);
    assert_eq!(back.rgb, original.rgb);
    assert_eq!(back.depth_m, original.depth_m);
    assert_eq!(back.instance, original.instance);
    assert_eq!(back.instance_types, original.instance_types);
    assert_eq!(back.intrinsics, original.intrinsics);
    assert_eq!(back.agent_pose, original.agent_pose);
    assert_isometry_close(&back.world_from_camera, &original.world_from_camera);
}

#[test]
fn transforms_round_trip_and_reject_non_rigid_matrices() {
    let iso = camera_pose();
    let m = matrix_from_isometry(&iso);
    assert_isometry_close(&isometry_from_matrix(&m, "m").unwrap(), &iso);
    let identity = matrix_from_isometry(&Isometry3::identity());
    assert_eq!(
        identity,
        vec![
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0
        ]
    );

    assert_invalid(isometry_from_matrix(&m[..15], "m"), "m:");
    let mut scaled = m.clone();
    scaled[0] *= 2.0;
    assert_invalid(isometry_from_matrix(&scaled, "m"), "m:");
    let mut mirrored = identity.clone();
    mirrored[0] = -1.0;
    assert_invalid(isometry_from_matrix(&mirrored, "m"), "m:");
    let mut projective = identity.clone();
    projective[12] = 0.5;
    assert_invalid(isometry_from_matrix(&projective, "m"), "m:");
    let mut nan = identity;
    nan[5] = f64::NAN;
    assert_invalid(isometry_from_matrix(&nan, "m"), "m:");
}

#[test]
fn malformed_frames_are_invalid_arguments_naming_the_field() {
    let good = pb::Frame::from(frame(4, 3));

    let mut f = good.clone();
    f.rgb = f.rgb.slice(..f.rgb.len() - 1);
    let msg = assert_invalid(frame_from_wire(f, "frames[2]"), "frames[2].rgb:");
    assert!(
        msg.contains("35 bytes") && msg.contains("4x3") && msg.contains("36"),
        "{msg}"
    );

    let mut f = good.clone();
    f.depth_m = [f.depth_m.as_ref(), &[0, 0, 0, 0]].concat().into();
    assert_invalid(Frame::try_from(f), "frame.depth_m:");

    let mut f = good.clone();
    f.instance.truncate(3);
    assert_invalid(Frame::try_from(f), "frame.instance:");

    let mut f = good.clone();
    f.width = 0;
    assert_invalid(Frame::try_from(f), "frame:");

    let mut f = good.clone();
    f.intrinsics = None;
    assert_invalid(Frame::try_from(f), "frame.intrinsics:");

    let mut f = good.clone();
    if let Some(k) = f.intrinsics.as_mut() {
        k.width = 5;
    }
    assert_invalid(Frame::try_from(f), "frame.intrinsics:");

    let mut f = good.clone();
    f.world_from_camera.clear();
    assert_invalid(Frame::try_from(f), "frame.world_from_camera:");

    let mut f = good.clone();
    f.agent_pose = None;
    assert_invalid(Frame::try_from(f), "frame.agent_pose:");

    let mut f = good.clone();
    let mut depth = f.depth_m.to_vec();
    depth[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
    f.depth_m = depth.into();
    let msg = assert_invalid(Frame::try_from(f), "frame:");
    assert!(msg.contains("col 1, row 0"), "{msg}");

    // A huge claimed shape with tiny buffers is rejected without allocating for the shape.
    let mut f = good;
    f.width = u32::MAX;
    f.height = u32::MAX;
    assert_invalid(Frame::try_from(f), "frame.rgb:");
}

#[test]
fn actions_and_feedback_map_to_the_wire_enum() {
    for (i, action) in Action::ALL.into_iter().enumerate() {
        let wire = action_to_wire(action);
        assert_eq!(wire, i as i32 + 1, "wire order follows Action::ALL");
        assert_eq!(action_from_wire(wire, "action").unwrap(), action);
        assert_eq!(
            pb::Action::try_from(wire).unwrap().as_str_name(),
            format!(
                "ACTION_{}",
                match action {
                    Action::MoveAhead => "MOVE_AHEAD",
                    Action::RotateLeft => "ROTATE_LEFT",
                    Action::RotateRight => "ROTATE_RIGHT",
                    Action::LookUp => "LOOK_UP",
                    Action::LookDown => "LOOK_DOWN",
                    Action::Done => "DONE",
                }
            )
        );
    }
    for feedback in [
        ActionFeedback::Success,
        ActionFeedback::Obstructed,
        ActionFeedback::OutOfBounds,
    ] {
        let wire = pb::ActionFeedback::from(feedback) as i32;
        assert_eq!(feedback_from_wire(wire, "feedback").unwrap(), feedback);
    }
}

#[test]
fn unknown_and_unspecified_enums_are_invalid_arguments() {
    let msg = assert_invalid(action_from_wire(42, "action"), "action:");
    assert!(msg.contains("42"), "{msg}");
    assert_invalid(action_from_wire(0, "action"), "action:");
    assert_invalid(Action::try_from(pb::Action::Unspecified), "action:");
    assert_invalid(feedback_from_wire(-1, "feedback"), "feedback:");

    // Straight off the wire: prost keeps the unknown value, the conversion rejects it.
    let bytes = pb::StepOutcome {
        action: 42,
        feedback: 1,
        pose: Some(pb::AgentPose::default()),
        steps_taken: 1,
    }
    .encode_to_vec();
    let decoded = pb::StepOutcome::decode(bytes.as_slice()).unwrap();
    assert_eq!(decoded.action, 42);
    assert_invalid(StepOutcome::try_from(decoded), "step_outcome.action:");

    let outcome = pb::StepOutcome {
        action: 1,
        feedback: 9,
        pose: Some(pb::AgentPose::default()),
        steps_taken: 1,
    };
    assert_invalid(StepOutcome::try_from(outcome), "step_outcome.feedback:");
}

#[test]
fn poses_and_step_outcomes_round_trip() {
    let pose = AgentPose {
        x: -2.5,
        z: 7.125,
        yaw_deg: 330.0,
        horizon_deg: -30.0,
    };
    assert_eq!(AgentPose::from(pb::AgentPose::from(pose)), pose);

    let outcome = StepOutcome {
        action: Action::RotateRight,
        feedback: ActionFeedback::Obstructed,
        pose,
        steps_taken: 17,
    };
    assert_eq!(
        StepOutcome::try_from(pb::StepOutcome::from(outcome)).unwrap(),
        outcome
    );
    let mut wire = pb::StepOutcome::from(outcome);
    wire.pose = None;
    assert_invalid(StepOutcome::try_from(wire), "step_outcome.pose:");
}

#[test]
fn unset_agent_config_fields_take_the_defaults() {
    let spec = SessionSpec::try_from(pb::CreateSessionRequest {
        scene: Some(pb::SceneSource {
            source: Some(pb::scene_source::Source::Generated(pb::GeneratedScene {
                seed: 7,
                rooms: None,
                asset_split: None,
            })),
        }),
        agent: None,
        start_pose: None,
        start_seed: 3,
    })
    .unwrap();
    assert_eq!(spec.agent, AgentConfig::default());
    assert_eq!(spec.start_pose, None);
    assert_eq!(spec.start_seed, 3);

    let partial = AgentConfig::from(pb::AgentConfig {
        width: Some(640),
        hfov_deg: Some(79.0),
        ..Default::default()
    });
    assert_eq!(
        partial,
        AgentConfig {
            width: 640,
            hfov_deg: 79.0,
            ..AgentConfig::default()
        }
    );
    assert_eq!(
        AgentConfig::from(pb::AgentConfig::default()),
        AgentConfig::default()
    );

    // Domain -> wire sets every field, so the receiver never falls back to its own defaults.
    let custom = AgentConfig {
        radius_m: 0.18,
        panorama_views: 8,
        grid_cell_m: 0.05,
        ..AgentConfig::default()
    };
    let wire = pb::AgentConfig::from(custom);
    assert_eq!(wire.radius_m, Some(0.18));
    assert_eq!(wire.min_horizon_deg, Some(-30.0));
    assert_eq!(AgentConfig::from(wire), custom);
}

#[test]
fn session_specs_round_trip_for_every_scene_source() {
    let sources = [
        SceneSource::Generated {
            seed: 42,
            rooms: Some(4),
            asset_split: Some("test".into()),
        },
        SceneSource::Generated {
            seed: 0,
            rooms: None,
            asset_split: None,
        },
        SceneSource::HouseJson {
            name: "house.json".into(),
            json: "{\"rooms\": []}".into(),
        },
        SceneSource::Ithor {
            scene: "FloorPlan201".into(),
        },
        SceneSource::Episode {
            split: "test".into(),
            episode_id: "test-0007".into(),
        },
    ];
    for scene in sources {
        let spec = SessionSpec {
            scene,
            agent: AgentConfig {
                move_step_m: 0.5,
                ..AgentConfig::default()
            },
            start_pose: Some(AgentPose::new(1.0, 2.0, 90.0)),
            start_seed: 11,
        };
        let wire = pb::CreateSessionRequest::from(spec.clone());
        let decoded = pb::CreateSessionRequest::decode(wire.encode_to_vec().as_slice()).unwrap();
        assert_eq!(SessionSpec::try_from(decoded).unwrap(), spec);
    }

    assert_invalid(
        SessionSpec::try_from(pb::CreateSessionRequest::default()),
        "scene:",
    );
    let no_source = pb::CreateSessionRequest {
        scene: Some(pb::SceneSource { source: None }),
        ..Default::default()
    };
    assert_invalid(SessionSpec::try_from(no_source), "scene.source:");
}

#[test]
fn session_info_round_trips() {
    let info = SessionInfo {
        session_id: "s-1".into(),
        house_id: "procthor-gen-v1-seed-42".into(),
        pose: AgentPose::new(3.0, 4.0, 180.0),
        rooms: 3,
        objects: 57,
        navigable_area_m2: 41.5,
    };
    assert_eq!(
        SessionInfo::try_from(pb::SessionInfo::from(info.clone())).unwrap(),
        info
    );
    let mut wire = pb::SessionInfo::from(info);
    wire.pose = None;
    assert_invalid(SessionInfo::try_from(wire), "session_info.pose:");
}

fn scene_info() -> SceneInfo {
    SceneInfo {
        house_id: "FloorPlan1".into(),
        rooms: vec![RoomInfo {
            id: "room|2".into(),
            room_type: "Kitchen".into(),
            floor_polygon: vec![[0.0, 0.0], [0.0, 4.5], [3.25, 4.5], [3.25, 0.0]],
        }],
        objects: vec![
            SceneObject {
                id: 1,
                name: "Wall|0".into(),
                object_type: "Wall".into(),
                asset_id: String::new(),
                center: [1.6, 1.25, 0.0],
                aabb_size: [3.25, 2.5, 0.1],
                rotation_y_deg: 0.0,
                room_id: None,
                parent: None,
                structural: true,
            },
            SceneObject {
                id: 7,
                name: "Apple|1|2".into(),
                object_type: "Apple".into(),
                asset_id: "Apple_3".into(),
                center: [1.0, 0.95, 2.0],
                aabb_size: [0.08, 0.09, 0.08],
                rotation_y_deg: 45.0,
                room_id: Some("room|2".into()),
                parent: Some(5),
                structural: false,
            },
        ],
        navigable_area_m2: 9.75,
        bounds_xz: [0.0, 0.0, 3.25, 4.5],
    }
}

#[test]
fn scene_info_round_trips_and_requires_geometry() {
    let info = scene_info();
    let wire = pb::SceneInfo::from(info.clone());
    let decoded = pb::SceneInfo::decode(wire.encode_to_vec().as_slice()).unwrap();
    assert_eq!(SceneInfo::try_from(decoded).unwrap(), info);

    let mut wire = pb::SceneInfo::from(info.clone());
    wire.objects[1].center = None;
    assert_invalid(SceneInfo::try_from(wire), "scene_info.objects[1].center:");
    let mut wire = pb::SceneInfo::from(info);
    wire.bounds = None;
    assert_invalid(SceneInfo::try_from(wire), "scene_info.bounds:");
}

#[test]
fn error_table_maps_every_kind_both_ways() {
    for kind in ErrorKind::ALL {
        let err = CoreError::new(kind, format!("boom: {kind} — ünïcode"));
        let status = status_from_error(&err);
        assert_eq!(i32::from(status.code()), kind.mapping().grpc_code);
        assert_eq!(status.message(), err.message);
        assert_eq!(error_from_status(&status), err);
    }
    assert_eq!(
        status_from_error(&CoreError::not_found("x")).code(),
        tonic::Code::NotFound
    );
    let unknown = tonic::Status::unknown("what");
    assert_eq!(error_from_status(&unknown).kind, ErrorKind::Internal);
    let out_of_range = tonic::Status::out_of_range("far");
    assert_eq!(
        error_from_status(&out_of_range).kind,
        ErrorKind::InvalidArgument
    );
}

#[test]
fn descriptor_set_holds_every_file_and_service() {
    let fds = prost_types::FileDescriptorSet::decode(FILE_DESCRIPTOR_SET).unwrap();
    let files: Vec<&str> = fds.file.iter().map(|f| f.name()).collect();
    for name in [
        "common",
        "simulator",
        "detector",
        "mapping",
        "decision",
        "planner",
        "episodes",
        "leaderboard",
    ] {
        let path = format!("tpmddn/v1/{name}.proto");
        assert!(
            files.contains(&path.as_str()),
            "{path} missing from {files:?}"
        );
    }
    let services: Vec<String> = fds
        .file
        .iter()
        .filter(|f| f.package() == "tpmddn.v1")
        .flat_map(|f| f.service.iter().map(|s| s.name().to_string()))
        .collect();
    for service in [
        "Simulator",
        "Detector",
        "Mapping",
        "BreakLlm",
        "LocateLlm",
        "StatusMllm",
        "Planner",
        "Policy",
        "Episodes",
        "Leaderboard",
    ] {
        assert!(
            services.iter().any(|s| s == service),
            "{service} missing from {services:?}"
        );
    }
    // Source comments are kept, so reflection clients see the documentation.
    let common = fds
        .file
        .iter()
        .find(|f| f.name() == "tpmddn/v1/common.proto")
        .unwrap();
    assert!(
        common
            .source_code_info
            .as_ref()
            .is_some_and(|info| info.location.iter().any(|l| l.leading_comments.is_some()))
    );
}

/// A frame like a render: a few flat regions, so its RGB and segmentation go as runs, and a
/// depth whose first half is one value (a floor row) and second half changes every pixel.
fn flat_frame(width: u32, height: u32) -> Frame {
    let mut f = frame(width, height);
    let n = (width * height) as usize;
    f.depth_m = (0..n)
        .map(|i| if i < n / 2 { 1.5 } else { i as f32 * 0.013 })
        .collect();
    f.instance = (0..n).map(|i| if i < n / 2 { 3 } else { 1003 }).collect();
    f.rgb = (0..n)
        .flat_map(|i| {
            if i < n / 3 {
                [10, 20, 30]
            } else {
                [200, 100, 0]
            }
        })
        .collect();
    f
}

#[test]
fn flat_buffers_go_as_runs_and_come_back_exactly() {
    let original = flat_frame(30, 20);
    let wire = pb::Frame::from(&original);
    assert!(wire.rgb.is_empty() && wire.instance.is_empty());
    assert_eq!(wire.instance_runs.len(), 2 * 8);
    assert_eq!(wire.rgb_runs.len(), 2 * 7);
    // The repeat (header and value), then a literal header and its 300 values.
    assert!(wire.depth_m.is_empty());
    assert_eq!(wire.depth_runs.len(), 8 + 4 + 300 * 4);
    let owned = pb::Frame::from(original.clone());
    assert_eq!(
        owned, wire,
        "by value and by reference give the same message"
    );
    let decoded = pb::Frame::decode(wire.encode_to_vec().as_slice()).unwrap();
    let back = Frame::try_from(decoded).unwrap();
    assert_eq!(back.rgb, original.rgb);
    assert_eq!(back.instance, original.instance);
    assert_eq!(back.depth_m, original.depth_m);

    // A frame with noisy buffers goes raw.
    let noisy = pb::Frame::from(&frame(7, 5));
    assert!(
        noisy.rgb_runs.is_empty() && noisy.instance_runs.is_empty() && noisy.depth_runs.is_empty()
    );
    assert_eq!(noisy.depth_m.len(), 7 * 5 * 4);
    assert_eq!(noisy.rgb.len(), 7 * 5 * 3);
}

#[test]
fn malformed_runs_are_invalid_arguments_naming_the_field() {
    let good = pb::Frame::from(&flat_frame(6, 4));

    let mut f = good.clone();
    f.instance = vec![0u8; 6 * 4 * 4].into();
    assert_invalid(Frame::try_from(f), "frame.instance_runs:");

    let mut f = good.clone();
    f.rgb = vec![0u8; 6 * 4 * 3].into();
    assert_invalid(Frame::try_from(f), "frame.rgb_runs:");

    // Runs that cover one pixel too few.
    let mut f = good.clone();
    let mut runs = f.instance_runs.to_vec();
    let last = runs.len() - 8;
    let len = u32::from_le_bytes([runs[last], runs[last + 1], runs[last + 2], runs[last + 3]]);
    runs[last..last + 4].copy_from_slice(&(len - 1).to_le_bytes());
    f.instance_runs = runs.into();
    let msg = assert_invalid(Frame::try_from(f), "frame.instance_runs:");
    assert!(
        msg.contains("cover 23 pixels but the frame has 24"),
        "{msg}"
    );

    let mut f = good.clone();
    f.rgb_runs = f.rgb_runs.slice(..f.rgb_runs.len() - 1);
    assert_invalid(Frame::try_from(f), "frame.rgb_runs:");

    let mut f = good.clone();
    f.depth_m = vec![0u8; 6 * 4 * 4].into();
    let msg = assert_invalid(Frame::try_from(f), "frame.depth_runs:");
    assert!(msg.contains("together with depth_m"), "{msg}");

    // A literal cut one value short.
    let mut f = good;
    f.depth_runs = f.depth_runs.slice(..f.depth_runs.len() - 4);
    let msg = assert_invalid(Frame::try_from(f), "frame.depth_runs:");
    assert!(msg.contains("announces 12 values but 44 bytes"), "{msg}");
}

#[test]
fn a_nan_in_run_coded_depth_is_rejected_like_a_raw_one() {
    let mut original = flat_frame(6, 4);
    original.depth_m[20] = f32::NAN;
    let wire = pb::Frame::from(&original);
    assert!(!wire.depth_runs.is_empty());
    let msg = assert_invalid(Frame::try_from(wire), "frame:");
    assert!(msg.contains("(col 2, row 3)"), "{msg}");
}

#[test]
fn planner_settings_round_trip_with_the_goal_radius() {
    use tpmddn_core::planning::PlannerSettings;
    use tpmddn_proto::planner::{settings_from_wire, settings_to_wire};
    let s = PlannerSettings {
        n_waypoint: 3,
        goal_radius_m: 1.85,
        block_correct: false,
        ..PlannerSettings::default()
    };
    assert_eq!(
        settings_from_wire(Some(settings_to_wire(&s)), "s").unwrap(),
        s
    );
    assert_eq!(
        settings_from_wire(None, "s").unwrap(),
        PlannerSettings::default()
    );
    let mut wire = settings_to_wire(&s);
    wire.goal_radius_m = Some(-1.0);
    let e = settings_from_wire(Some(wire), "settings").unwrap_err();
    assert!(e.message.contains("goal_radius_m"), "{}", e.message);
}

#[test]
fn act_requests_carry_the_run_s_success_distance() {
    use tpmddn_core::planning::ActRequest;
    use tpmddn_proto::planner::{act_request_from_wire, act_request_to_wire};
    let request = ActRequest {
        episode_id: "e".into(),
        frame: frame(4, 4),
        subtask_text: "sit".into(),
        candidate_types: vec!["Sofa".into()],
        step: 2,
        policy: String::new(),
        seed: Some(3),
        success_distance_m: Some(2.0),
    };
    let back = act_request_from_wire(act_request_to_wire(&request)).unwrap();
    assert_eq!(back.success_distance_m, Some(2.0));
    assert_eq!(back.candidate_types, request.candidate_types);
    let unset = ActRequest {
        success_distance_m: None,
        ..request
    };
    let back = act_request_from_wire(act_request_to_wire(&unset)).unwrap();
    assert_eq!(back.success_distance_m, None);
}

#[test]
fn create_session_requests_are_bounded_and_refused_naming_the_fields() {
    let request =
        |agent: pb::AgentConfig, source: pb::scene_source::Source| pb::CreateSessionRequest {
            scene: Some(pb::SceneSource {
                source: Some(source),
            }),
            agent: Some(agent),
            start_pose: None,
            start_seed: 0,
        };
    let ithor = || {
        pb::scene_source::Source::Ithor(pb::IthorScene {
            scene: "FloorPlan1".into(),
        })
    };
    // The request that took the simulator down: 4096 × 4096, 360 views.
    let huge = pb::AgentConfig {
        width: Some(4096),
        height: Some(4096),
        panorama_views: Some(360),
        ..Default::default()
    };
    let message = assert_invalid(
        SessionSpec::try_from(request(huge, ithor())),
        "agent.width × agent.height: at most 1048576 pixels a frame",
    );
    assert!(message.contains("4096 × 4096 = 16777216"), "{message}");
    let panorama = pb::AgentConfig {
        width: Some(1024),
        height: Some(1024),
        panorama_views: Some(4),
        ..Default::default()
    };
    assert_invalid(
        SessionSpec::try_from(request(panorama, ithor())),
        "agent.width × agent.height × agent.panorama_views: at most 3686400 pixels",
    );
    // At both caps it converts.
    for (w, h, views) in [(1024, 1024, 3), (640, 480, 12)] {
        let at_cap = pb::AgentConfig {
            width: Some(w),
            height: Some(h),
            panorama_views: Some(views),
            ..Default::default()
        };
        assert!(SessionSpec::try_from(request(at_cap, ithor())).is_ok());
    }
    // Ranges and texts.
    let views = pb::AgentConfig {
        panorama_views: Some(361),
        ..Default::default()
    };
    assert_invalid(
        SessionSpec::try_from(request(views, ithor())),
        "agent.panorama_views: must be in 1..=360",
    );
    let long_json = pb::scene_source::Source::HouseJson(pb::HouseJson {
        name: "h.json".into(),
        json: "x".repeat(tpmddn_core::limits::MAX_HOUSE_JSON_BYTES + 1),
    });
    assert_invalid(
        SessionSpec::try_from(request(pb::AgentConfig::default(), long_json)),
        "scene.house_json.json: at most 8388608 bytes",
    );
    let long_episode = pb::scene_source::Source::Episode(pb::EpisodeScene {
        split: "val".into(),
        episode_id: "e".repeat(129),
    });
    assert_invalid(
        SessionSpec::try_from(request(pb::AgentConfig::default(), long_episode)),
        "scene.episode.episode_id: at most 128 bytes",
    );
    let nan_pose = pb::CreateSessionRequest {
        start_pose: Some(pb::AgentPose {
            x: f64::NAN,
            ..Default::default()
        }),
        ..request(pb::AgentConfig::default(), ithor())
    };
    assert_invalid(SessionSpec::try_from(nan_pose), "start_pose:");
}
