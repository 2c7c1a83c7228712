//! Frames as the Arena sends them ([`pb::View`]): the camera's images with its pose relative to
//! the episode's start, and the instance segmentation only when the phase's semantic sensor is
//! on; and back, for a client that drives a Rust agent.

use std::collections::BTreeMap;

use tpmddn_core::scene::AgentConfig;
use tpmddn_core::{AgentPose, CoreError, Frame, Intrinsics};
use tpmddn_proto::convert::{
    f32_from_le_bytes, f32_into_le_bytes, isometry_from_matrix, matrix_from_isometry,
    u32_from_le_bytes, u32_into_le_bytes,
};
use tpmddn_proto::v1 as pb;

/// The wire pose of `pose` (already relative to the start).
pub fn pose_to_wire(pose: AgentPose) -> pb::ArenaPose {
    pb::ArenaPose {
        x: pose.x,
        z: pose.z,
        yaw_deg: pose.yaw_deg,
        horizon_deg: pose.horizon_deg,
    }
}

/// The pose of a wire pose (relative to the start); `InvalidArgument` naming `field` when a
/// value is not finite.
pub fn pose_from_wire(pose: Option<&pb::ArenaPose>, field: &str) -> Result<AgentPose, CoreError> {
    let p = pose.ok_or_else(|| CoreError::invalid_argument(format!("{field}: missing")))?;
    if ![p.x, p.z, p.yaw_deg, p.horizon_deg]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(CoreError::invalid_argument(format!(
            "{field}: every value must be finite"
        )));
    }
    Ok(AgentPose {
        x: p.x,
        z: p.z,
        yaw_deg: p.yaw_deg,
        horizon_deg: p.horizon_deg,
    })
}

/// The view of `frame` (already in the start frame: [`Frame::relative_to`]); the segmentation
/// is left out unless `semantic`. The image buffers move into the view (no copy on a
/// little-endian machine).
pub fn view_of(frame: Frame, semantic: bool) -> pb::View {
    pb::View {
        depth_m: f32_into_le_bytes(frame.depth_m),
        instance: if semantic {
            u32_into_le_bytes(frame.instance)
        } else {
            Default::default()
        },
        instance_types: if semantic {
            frame.instance_types
        } else {
            BTreeMap::new()
        },
        rgb: frame.rgb.into(),
        start_from_camera: matrix_from_isometry(&frame.world_from_camera),
        pose: Some(pose_to_wire(frame.agent_pose)),
    }
}

/// The frame of a view received under `sensors` (its images' shape and intrinsics): the frame
/// is in the start frame, as the view. A view without segmentation gives an all-zero instance
/// buffer. A buffer of the wrong length is `InvalidArgument` naming `field`.
pub fn frame_of(
    view: &pb::View,
    sensors: &pb::SensorSpec,
    field: &str,
) -> Result<Frame, CoreError> {
    let (width, height) = (sensors.width, sensors.height);
    let pixels = width as usize * height as usize;
    let check = |name: &str, got: usize, want: usize| {
        if got == want {
            Ok(())
        } else {
            Err(CoreError::invalid_argument(format!(
                "{field}.{name}: {got} bytes, a {width}x{height} view needs {want}"
            )))
        }
    };
    check("rgb", view.rgb.len(), pixels * 3)?;
    check("depth_m", view.depth_m.len(), pixels * 4)?;
    let instance = if view.instance.is_empty() {
        vec![0; pixels]
    } else {
        check("instance", view.instance.len(), pixels * 4)?;
        u32_from_le_bytes(&view.instance)
    };
    let intrinsics: Intrinsics = sensors
        .intrinsics
        .map(Into::into)
        .ok_or_else(|| CoreError::invalid_argument("sensors.intrinsics: missing"))?;
    let frame = Frame {
        width,
        height,
        rgb: view.rgb.to_vec(),
        depth_m: f32_from_le_bytes(&view.depth_m),
        instance,
        instance_types: view.instance_types.clone(),
        intrinsics,
        world_from_camera: isometry_from_matrix(
            &view.start_from_camera,
            &format!("{field}.start_from_camera"),
        )?,
        agent_pose: pose_from_wire(view.pose.as_ref(), &format!("{field}.pose"))?,
    };
    frame.validate()?;
    Ok(frame)
}

/// The sensor description of an agent with body and camera `agent` under a phase's switches.
pub fn sensor_spec(agent: &AgentConfig, switches: &SensorSwitches) -> pb::SensorSpec {
    pb::SensorSpec {
        width: agent.width,
        height: agent.height,
        intrinsics: Some(Intrinsics::from_hfov(agent.width, agent.height, agent.hfov_deg).into()),
        camera_height_m: agent.camera_height_m,
        radius_m: agent.radius_m,
        move_step_m: agent.move_step_m,
        rotate_step_deg: agent.rotate_step_deg,
        look_step_deg: agent.look_step_deg,
        min_horizon_deg: agent.min_horizon_deg,
        max_horizon_deg: agent.max_horizon_deg,
        panorama_views: if switches.look_around {
            agent.panorama_views
        } else {
            0
        },
        semantic: switches.semantic,
        step_deadline_ms: switches.step_deadline_ms,
        resume_grace_ms: switches.resume_grace_ms,
        success_distance_m: switches.success_distance_m,
        max_message_bytes: switches.max_message_bytes,
        hfov_deg: agent.hfov_deg,
    }
}

/// The body and camera described by `sensors` (the rest at their defaults), for a client's
/// agent.
pub fn agent_config_of(sensors: &pb::SensorSpec) -> AgentConfig {
    AgentConfig {
        width: sensors.width,
        height: sensors.height,
        hfov_deg: sensors.hfov_deg,
        camera_height_m: sensors.camera_height_m,
        radius_m: sensors.radius_m,
        move_step_m: sensors.move_step_m,
        rotate_step_deg: sensors.rotate_step_deg,
        look_step_deg: sensors.look_step_deg,
        min_horizon_deg: sensors.min_horizon_deg,
        max_horizon_deg: sensors.max_horizon_deg,
        panorama_views: sensors.panorama_views.max(1),
        ..AgentConfig::default()
    }
}

/// What a phase lets the agent sense, and its clocks.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSwitches {
    /// Instance segmentation with type labels in every view.
    pub semantic: bool,
    /// LookAround (a free panorama) offered.
    pub look_around: bool,
    /// Time to answer an observation, milliseconds.
    pub step_deadline_ms: u32,
    /// Time a dropped stream may stay away, milliseconds.
    pub resume_grace_ms: u32,
    /// Success distance ε_dis, metres.
    pub success_distance_m: f64,
    /// Largest agent message accepted, bytes.
    pub max_message_bytes: u32,
}
