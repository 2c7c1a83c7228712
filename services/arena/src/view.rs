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
use tpmddn_proto::run_length::{
    decode_depth_runs, decode_instance_runs, decode_rgb_runs, encode_depth_runs,
    encode_instance_runs, encode_rgb_runs,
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
/// is left out unless `semantic`. With `run_length`, each buffer goes as runs when they are
/// smaller than it (`View.rgb_runs`, `depth_runs`, `instance_runs`); otherwise the buffers
/// move into the view (no copy on a little-endian machine).
pub fn view_of(frame: Frame, semantic: bool, run_length: bool) -> pb::View {
    let mut view = pb::View {
        instance_types: if semantic {
            frame.instance_types
        } else {
            BTreeMap::new()
        },
        start_from_camera: matrix_from_isometry(&frame.world_from_camera),
        pose: Some(pose_to_wire(frame.agent_pose)),
        ..Default::default()
    };
    match run_length.then(|| encode_rgb_runs(&frame.rgb)).flatten() {
        Some(runs) => view.rgb_runs = runs.into(),
        None => view.rgb = frame.rgb.into(),
    }
    match run_length
        .then(|| encode_depth_runs(&frame.depth_m))
        .flatten()
    {
        Some(runs) => view.depth_runs = runs.into(),
        None => view.depth_m = f32_into_le_bytes(frame.depth_m),
    }
    if semantic {
        match run_length
            .then(|| encode_instance_runs(&frame.instance))
            .flatten()
        {
            Some(runs) => view.instance_runs = runs.into(),
            None => view.instance = u32_into_le_bytes(frame.instance),
        }
    }
    view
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
    let rgb = if view.rgb_runs.is_empty() {
        check("rgb", view.rgb.len(), pixels * 3)?;
        view.rgb.to_vec()
    } else {
        decode_rgb_runs(&view.rgb_runs, pixels, &format!("{field}.rgb_runs"))?
    };
    let depth_m = if view.depth_runs.is_empty() {
        check("depth_m", view.depth_m.len(), pixels * 4)?;
        f32_from_le_bytes(&view.depth_m)
    } else {
        decode_depth_runs(&view.depth_runs, pixels, &format!("{field}.depth_runs"))?
    };
    let instance = if !view.instance_runs.is_empty() {
        decode_instance_runs(
            &view.instance_runs,
            pixels,
            &format!("{field}.instance_runs"),
        )?
    } else if view.instance.is_empty() {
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
        rgb,
        depth_m,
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
        // Asked for per evaluation (StartEvaluationRequest.run_length).
        run_length: false,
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

#[cfg(test)]
mod tests {
    use prost::Message;

    use super::*;

    /// A 20 × 10 view: two flat halves, as a flat-shaded render and its mask are.
    fn frame() -> Frame {
        let (w, h) = (20u32, 10u32);
        let n = (w * h) as usize;
        let half = |i: usize| (i % w as usize) < 10;
        let identity = [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        Frame {
            width: w,
            height: h,
            rgb: (0..n)
                .flat_map(|i| if half(i) { [200, 10, 10] } else { [5, 5, 90] })
                .collect(),
            depth_m: (0..n).map(|i| if half(i) { 1.5 } else { 2.25 }).collect(),
            instance: (0..n).map(|i| if half(i) { 3 } else { 0 }).collect(),
            instance_types: BTreeMap::from([(3, "Sofa".to_string())]),
            intrinsics: Intrinsics::from_hfov(w, h, 90.0),
            world_from_camera: isometry_from_matrix(&identity, "test").unwrap(),
            agent_pose: AgentPose::new(0.5, -1.0, 90.0),
        }
    }

    fn spec(run_length: bool) -> pb::SensorSpec {
        pb::SensorSpec {
            width: 20,
            height: 10,
            intrinsics: Some(Intrinsics::from_hfov(20, 10, 90.0).into()),
            semantic: true,
            run_length,
            ..Default::default()
        }
    }

    #[test]
    fn run_length_views_are_smaller_and_decode_to_the_same_frame() {
        let raw = view_of(frame(), true, false);
        assert!(raw.rgb_runs.is_empty() && raw.depth_runs.is_empty());
        assert_eq!(raw.rgb.len(), 20 * 10 * 3);
        let runs = view_of(frame(), true, true);
        assert!(runs.rgb.is_empty() && runs.depth_m.is_empty() && runs.instance.is_empty());
        let buffers = |v: &pb::View| {
            v.rgb.len()
                + v.depth_m.len()
                + v.instance.len()
                + v.rgb_runs.len()
                + v.depth_runs.len()
                + v.instance_runs.len()
        };
        assert!(buffers(&runs) * 3 < buffers(&raw), "runs are much smaller");
        assert!(runs.encoded_len() < raw.encoded_len());
        let (a, b) = (
            frame_of(&raw, &spec(false), "raw").unwrap(),
            frame_of(&runs, &spec(true), "runs").unwrap(),
        );
        assert_eq!(a, b);
        assert_eq!(b, frame());
    }

    #[test]
    fn runs_that_do_not_cover_the_view_are_refused_naming_the_field() {
        let mut view = view_of(frame(), true, true);
        view.rgb_runs.truncate(7);
        let e = frame_of(&view, &spec(true), "observation.view").unwrap_err();
        assert!(e.message.contains("observation.view.rgb_runs"), "{e}");
    }
}
