//! Conversions between `tpmddn_core` domain types and `tpmddn.v1` messages.
//!
//! Domain → wire is infallible (`From`). Wire → domain validates (`TryFrom`, or a `*_from_wire`
//! function taking the field path used in error messages): unknown or unspecified enum values,
//! missing required fields and byte buffers whose length disagrees with the frame shape give a
//! [`CoreError`] of kind [`ErrorKind::InvalidArgument`](tpmddn_core::ErrorKind) whose message
//! starts with the offending field (`frames[3].rgb: ...`).
//!
//! Bounds are checked here, before any work: a `CreateSessionRequest` converts only when every
//! field is within its documented bound ([`SessionSpec::validate`]: agent settings and the
//! pixels a frame and a panorama may have, text lengths of the scene source). Checks that need
//! the house (is the start pose navigable) are the simulator's.

use std::fmt::Display;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use tpmddn_core::scene::{RoomInfo, SceneInfo, SceneObject, SessionInfo, StepOutcome};
use tpmddn_core::{
    Action, ActionFeedback, AgentConfig, AgentPose, CoreError, Frame, Intrinsics, SceneSource,
    SessionSpec,
};

use bytes::Bytes;

use crate::run_length;
use crate::v1 as pb;

/// Tolerance on the orthonormality of a wire rotation and on the last row of a wire transform.
const RIGID_TOLERANCE: f64 = 1e-6;

/// An `InvalidArgument` error about `field`.
fn invalid(field: &str, what: impl Display) -> CoreError {
    CoreError::invalid_argument(format!("{field}: {what}"))
}

/// The value of a required message field, or an `InvalidArgument` naming it.
fn required<T>(value: Option<T>, field: &str) -> Result<T, CoreError> {
    value.ok_or_else(|| invalid(field, "is required but missing"))
}

/// `prefix.name`, or `name` alone when `prefix` is empty.
fn path(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

// ----------------------------------------------------------------------------------------------
// Actions and feedback.

impl From<Action> for pb::Action {
    fn from(action: Action) -> Self {
        match action {
            Action::MoveAhead => pb::Action::MoveAhead,
            Action::RotateLeft => pb::Action::RotateLeft,
            Action::RotateRight => pb::Action::RotateRight,
            Action::LookUp => pb::Action::LookUp,
            Action::LookDown => pb::Action::LookDown,
            Action::Done => pb::Action::Done,
        }
    }
}

impl TryFrom<pb::Action> for Action {
    type Error = CoreError;
    fn try_from(action: pb::Action) -> Result<Self, Self::Error> {
        action_from_enum(action, "action")
    }
}

fn action_from_enum(action: pb::Action, field: &str) -> Result<Action, CoreError> {
    Ok(match action {
        pb::Action::Unspecified => {
            return Err(invalid(
                field,
                "is ACTION_UNSPECIFIED; expected one of MoveAhead, RotateLeft, RotateRight, \
                 LookUp, LookDown, Done",
            ));
        }
        pb::Action::MoveAhead => Action::MoveAhead,
        pb::Action::RotateLeft => Action::RotateLeft,
        pb::Action::RotateRight => Action::RotateRight,
        pb::Action::LookUp => Action::LookUp,
        pb::Action::LookDown => Action::LookDown,
        pb::Action::Done => Action::Done,
    })
}

/// The action of a wire enum field (`i32` in prost messages); unknown values and
/// `ACTION_UNSPECIFIED` are `InvalidArgument` naming `field`.
pub fn action_from_wire(value: i32, field: &str) -> Result<Action, CoreError> {
    let action = pb::Action::try_from(value)
        .map_err(|_| invalid(field, format!("unknown action value {value}")))?;
    action_from_enum(action, field)
}

/// The wire enum value (`i32`) of an action.
pub fn action_to_wire(action: Action) -> i32 {
    pb::Action::from(action) as i32
}

impl From<ActionFeedback> for pb::ActionFeedback {
    fn from(feedback: ActionFeedback) -> Self {
        match feedback {
            ActionFeedback::Success => pb::ActionFeedback::Success,
            ActionFeedback::Obstructed => pb::ActionFeedback::Obstructed,
            ActionFeedback::OutOfBounds => pb::ActionFeedback::OutOfBounds,
        }
    }
}

impl TryFrom<pb::ActionFeedback> for ActionFeedback {
    type Error = CoreError;
    fn try_from(feedback: pb::ActionFeedback) -> Result<Self, Self::Error> {
        feedback_from_enum(feedback, "feedback")
    }
}

fn feedback_from_enum(
    feedback: pb::ActionFeedback,
    field: &str,
) -> Result<ActionFeedback, CoreError> {
    Ok(match feedback {
        pb::ActionFeedback::Unspecified => {
            return Err(invalid(
                field,
                "is ACTION_FEEDBACK_UNSPECIFIED; expected Success, Obstructed or OutOfBounds",
            ));
        }
        pb::ActionFeedback::Success => ActionFeedback::Success,
        pb::ActionFeedback::Obstructed => ActionFeedback::Obstructed,
        pb::ActionFeedback::OutOfBounds => ActionFeedback::OutOfBounds,
    })
}

/// The feedback of a wire enum field (`i32`); unknown values and `ACTION_FEEDBACK_UNSPECIFIED`
/// are `InvalidArgument` naming `field`.
pub fn feedback_from_wire(value: i32, field: &str) -> Result<ActionFeedback, CoreError> {
    let feedback = pb::ActionFeedback::try_from(value)
        .map_err(|_| invalid(field, format!("unknown action feedback value {value}")))?;
    feedback_from_enum(feedback, field)
}

/// The wire enum value (`i32`) of an action feedback.
pub fn feedback_to_wire(feedback: ActionFeedback) -> i32 {
    pb::ActionFeedback::from(feedback) as i32
}

// ----------------------------------------------------------------------------------------------
// Geometry.

impl From<AgentPose> for pb::AgentPose {
    fn from(pose: AgentPose) -> Self {
        pb::AgentPose {
            x: pose.x,
            z: pose.z,
            yaw_deg: pose.yaw_deg,
            horizon_deg: pose.horizon_deg,
        }
    }
}

/// Values are taken as given (no yaw normalisation): whether a pose is usable is the domain's
/// call.
impl From<pb::AgentPose> for AgentPose {
    fn from(pose: pb::AgentPose) -> Self {
        AgentPose {
            x: pose.x,
            z: pose.z,
            yaw_deg: pose.yaw_deg,
            horizon_deg: pose.horizon_deg,
        }
    }
}

impl From<[f64; 2]> for pb::PointXz {
    fn from([x, z]: [f64; 2]) -> Self {
        pb::PointXz { x, z }
    }
}

impl From<pb::PointXz> for [f64; 2] {
    fn from(p: pb::PointXz) -> Self {
        [p.x, p.z]
    }
}

impl From<[f64; 3]> for pb::Vec3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        pb::Vec3 { x, y, z }
    }
}

impl From<pb::Vec3> for [f64; 3] {
    fn from(v: pb::Vec3) -> Self {
        [v.x, v.y, v.z]
    }
}

/// From `(min x, min z, max x, max z)`, the layout of [`SceneInfo::bounds_xz`].
impl From<[f64; 4]> for pb::BoxXz {
    fn from([min_x, min_z, max_x, max_z]: [f64; 4]) -> Self {
        pb::BoxXz {
            min_x,
            min_z,
            max_x,
            max_z,
        }
    }
}

/// To `(min x, min z, max x, max z)`, the layout of [`SceneInfo::bounds_xz`].
impl From<pb::BoxXz> for [f64; 4] {
    fn from(b: pb::BoxXz) -> Self {
        [b.min_x, b.min_z, b.max_x, b.max_z]
    }
}

/// The 16 values, row-major, of the 4×4 homogeneous matrix of a rigid transform.
pub fn matrix_from_isometry(iso: &Isometry3<f64>) -> Vec<f64> {
    let m = iso.to_homogeneous();
    let mut out = Vec::with_capacity(16);
    for row in 0..4 {
        for col in 0..4 {
            out.push(m[(row, col)]);
        }
    }
    out
}

/// The rigid transform of a row-major 4×4 homogeneous matrix: exactly 16 finite values, the
/// last row (0, 0, 0, 1) and a proper rotation (orthonormal, determinant +1) in the upper-left
/// 3×3 block, each within 1e-6; otherwise `InvalidArgument` naming `field`.
pub fn isometry_from_matrix(values: &[f64], field: &str) -> Result<Isometry3<f64>, CoreError> {
    if values.len() != 16 {
        return Err(invalid(
            field,
            format!(
                "has {} values; a row-major 4x4 matrix needs 16",
                values.len()
            ),
        ));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(invalid(field, format!("value {i} is not finite")));
    }
    let at = |row: usize, col: usize| values[row * 4 + col];
    let last_row = [at(3, 0), at(3, 1), at(3, 2), at(3, 3)];
    let expected = [0.0, 0.0, 0.0, 1.0];
    if last_row
        .iter()
        .zip(expected)
        .any(|(v, e)| (v - e).abs() > RIGID_TOLERANCE)
    {
        return Err(invalid(
            field,
            format!("last row is {last_row:?}; a rigid transform has (0, 0, 0, 1)"),
        ));
    }
    let r = Matrix3::from_fn(at);
    let off_identity = (r.transpose() * r - Matrix3::identity()).abs().max();
    if off_identity > RIGID_TOLERANCE || r.determinant() <= 0.0 {
        return Err(invalid(
            field,
            "upper-left 3x3 block is not a rotation (orthonormal with determinant +1)",
        ));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let translation = Translation3::from(Vector3::new(at(0, 3), at(1, 3), at(2, 3)));
    Ok(Isometry3::from_parts(translation, rotation))
}

// ----------------------------------------------------------------------------------------------
// Frames.

impl From<Intrinsics> for pb::Intrinsics {
    fn from(k: Intrinsics) -> Self {
        pb::Intrinsics {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            width: k.width,
            height: k.height,
        }
    }
}

impl From<pb::Intrinsics> for Intrinsics {
    fn from(k: pb::Intrinsics) -> Self {
        Intrinsics {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            width: k.width,
            height: k.height,
        }
    }
}

/// Little-endian bytes of 4-byte plain values (f32, u32): one copy on a little-endian
/// machine.
fn to_le_bytes<T: bytemuck::Pod>(values: &[T], to_le: impl Fn(&T) -> [u8; 4]) -> Vec<u8> {
    if cfg!(target_endian = "little") {
        bytemuck::cast_slice(values).to_vec()
    } else {
        values.iter().flat_map(to_le).collect()
    }
}

/// Values of little-endian bytes (a trailing partial value is ignored; callers check the
/// length first): one copy on a little-endian machine.
fn from_le_bytes<T: bytemuck::Pod>(bytes: &[u8], from_le: impl Fn([u8; 4]) -> T) -> Vec<T> {
    let count = bytes.len() / 4;
    if cfg!(target_endian = "little") {
        if let Ok(values) = bytemuck::try_cast_slice::<u8, T>(&bytes[..count * 4]) {
            return values.to_vec();
        }
        let mut out = vec![T::zeroed(); count];
        bytemuck::cast_slice_mut::<T, u8>(&mut out).copy_from_slice(&bytes[..count * 4]);
        out
    } else {
        bytes
            .chunks_exact(4)
            .map(|c| from_le([c[0], c[1], c[2], c[3]]))
            .collect()
    }
}

/// Little-endian bytes of f32 values.
pub fn f32_to_le_bytes(values: &[f32]) -> Vec<u8> {
    to_le_bytes(values, |v| v.to_le_bytes())
}

/// Little-endian bytes of u32 values.
pub fn u32_to_le_bytes(values: &[u32]) -> Vec<u8> {
    to_le_bytes(values, |v| v.to_le_bytes())
}

/// f32 values of little-endian bytes (a trailing partial value is ignored; callers check the
/// length first).
pub fn f32_from_le_bytes(bytes: &[u8]) -> Vec<f32> {
    from_le_bytes(bytes, f32::from_le_bytes)
}

/// u32 values of little-endian bytes (a trailing partial value is ignored).
pub fn u32_from_le_bytes(bytes: &[u8]) -> Vec<u32> {
    from_le_bytes(bytes, u32::from_le_bytes)
}

impl From<&Frame> for pb::Frame {
    /// The wire frame, without cloning `frame`; `rgb`, `depth_m` and `instance` go run-length
    /// coded (`rgb_runs`, `depth_runs`, `instance_runs`) when that is smaller, raw otherwise.
    fn from(frame: &Frame) -> Self {
        let (mut wire, raw) = wire_frame_but_raw_buffers(frame);
        if raw.depth {
            wire.depth_m = Bytes::from(f32_to_le_bytes(&frame.depth_m));
        }
        if raw.rgb {
            wire.rgb = Bytes::copy_from_slice(&frame.rgb);
        }
        wire
    }
}

impl From<Frame> for pb::Frame {
    /// As `From<&Frame>`; a raw `rgb` buffer and, on a little-endian machine, a raw depth
    /// buffer move into the message instead of being copied.
    fn from(frame: Frame) -> Self {
        let (mut wire, raw) = wire_frame_but_raw_buffers(&frame);
        if raw.depth {
            wire.depth_m = if cfg!(target_endian = "little") {
                Bytes::from_owner(LeBytes(frame.depth_m))
            } else {
                Bytes::from(f32_to_le_bytes(&frame.depth_m))
            };
        }
        if raw.rgb {
            wire.rgb = Bytes::from(frame.rgb);
        }
        wire
    }
}

/// A buffer of 4-byte plain values seen as its bytes, which are little-endian on a
/// little-endian machine (the only place it is used).
struct LeBytes<T>(Vec<T>);

impl<T: bytemuck::Pod> AsRef<[u8]> for LeBytes<T> {
    fn as_ref(&self) -> &[u8] {
        bytemuck::cast_slice(&self.0)
    }
}

/// Which of a frame's buffers have to go raw because their runs would not be smaller.
struct RawBuffers {
    rgb: bool,
    depth: bool,
}

/// The wire frame of `frame` with every field set but the raw `rgb` and `depth_m` buffers,
/// and which of the two have to be sent raw (their runs would not be smaller).
fn wire_frame_but_raw_buffers(frame: &Frame) -> (pb::Frame, RawBuffers) {
    let (instance, instance_runs) = match run_length::encode_instance_runs(&frame.instance) {
        Some(r) => (Bytes::new(), Bytes::from(r)),
        None => (Bytes::from(u32_to_le_bytes(&frame.instance)), Bytes::new()),
    };
    let depth_runs = run_length::encode_depth_runs(&frame.depth_m);
    let rgb_runs = run_length::encode_rgb_runs(&frame.rgb);
    let raw = RawBuffers {
        rgb: rgb_runs.is_none(),
        depth: depth_runs.is_none(),
    };
    let wire = pb::Frame {
        width: frame.width,
        height: frame.height,
        rgb: Bytes::new(),
        rgb_runs: rgb_runs.map(Bytes::from).unwrap_or_default(),
        depth_m: Bytes::new(),
        depth_runs: depth_runs.map(Bytes::from).unwrap_or_default(),
        instance,
        instance_runs,
        instance_types: frame.instance_types.clone(),
        intrinsics: Some(frame.intrinsics.into()),
        world_from_camera: matrix_from_isometry(&frame.world_from_camera),
        agent_pose: Some(frame.agent_pose.into()),
    };
    (wire, raw)
}

impl TryFrom<pb::Frame> for Frame {
    type Error = CoreError;
    fn try_from(frame: pb::Frame) -> Result<Self, Self::Error> {
        frame_from_wire(frame, "frame")
    }
}

/// Checks that `bytes` holds `count` values of `size` bytes for a `width`×`height` frame.
fn check_len(
    field: &str,
    actual: usize,
    pixels: u64,
    size: u64,
    width: u32,
    height: u32,
) -> Result<(), CoreError> {
    let needed = pixels.saturating_mul(size);
    if actual as u64 != needed {
        return Err(invalid(
            field,
            format!("has {actual} bytes but a {width}x{height} frame needs {needed}"),
        ));
    }
    Ok(())
}

/// One of a frame's pixel buffers as it came over the wire: raw (`bytes_per_pixel` bytes a
/// pixel) or run-length coded, in the two fields named `raw_name` and `runs_name`.
struct PixelBuffer {
    raw: Bytes,
    runs: Bytes,
    raw_name: &'static str,
    runs_name: &'static str,
    bytes_per_pixel: u64,
}

/// A wire frame's shape and field path, for decoding its pixel buffers.
struct Shape<'a> {
    width: u32,
    height: u32,
    field: &'a str,
}

impl Shape<'_> {
    /// The pixel buffer sent either raw or as runs (not both): the runs decoded by
    /// `from_runs`, else the raw buffer, its length checked, converted by `from_raw`.
    fn decode<T>(
        &self,
        buffer: PixelBuffer,
        from_raw: impl FnOnce(Bytes) -> T,
        from_runs: impl FnOnce(&[u8], usize, &str) -> Result<T, CoreError>,
    ) -> Result<T, CoreError> {
        let (width, height) = (self.width, self.height);
        let pixels = u64::from(width) * u64::from(height);
        match (buffer.raw.is_empty(), buffer.runs.is_empty()) {
            (false, false) => Err(invalid(
                &path(self.field, buffer.runs_name),
                format!(
                    "is set together with {} (send one of them)",
                    buffer.raw_name
                ),
            )),
            (true, false) => {
                let pixels = usize::try_from(pixels).map_err(|_| {
                    invalid(self.field, format!("shape {width}x{height} is too large"))
                })?;
                from_runs(&buffer.runs, pixels, &path(self.field, buffer.runs_name))
            }
            _ => {
                check_len(
                    &path(self.field, buffer.raw_name),
                    buffer.raw.len(),
                    pixels,
                    buffer.bytes_per_pixel,
                    width,
                    height,
                )?;
                Ok(from_raw(buffer.raw))
            }
        }
    }
}

/// A frame from the wire, fully validated (shape, buffer lengths, intrinsics shape, rigid
/// camera transform, finite non-negative depth); errors name fields under `field`
/// (`frames[2].depth_m: ...`).
pub fn frame_from_wire(frame: pb::Frame, field: &str) -> Result<Frame, CoreError> {
    let (width, height) = (frame.width, frame.height);
    if width == 0 || height == 0 {
        return Err(invalid(
            field,
            format!("shape {width}x{height} is empty (width and height must be > 0)"),
        ));
    }
    let shape = Shape {
        width,
        height,
        field,
    };
    let rgb = shape.decode(
        PixelBuffer {
            raw: frame.rgb,
            runs: frame.rgb_runs,
            raw_name: "rgb",
            runs_name: "rgb_runs",
            bytes_per_pixel: 3,
        },
        Vec::from,
        run_length::decode_rgb_runs,
    )?;
    let depth_m = shape.decode(
        PixelBuffer {
            raw: frame.depth_m,
            runs: frame.depth_runs,
            raw_name: "depth_m",
            runs_name: "depth_runs",
            bytes_per_pixel: 4,
        },
        |raw| f32_from_le_bytes(&raw),
        run_length::decode_depth_runs,
    )?;
    let instance = shape.decode(
        PixelBuffer {
            raw: frame.instance,
            runs: frame.instance_runs,
            raw_name: "instance",
            runs_name: "instance_runs",
            bytes_per_pixel: 4,
        },
        |raw| u32_from_le_bytes(&raw),
        run_length::decode_instance_runs,
    )?;
    let intrinsics_field = path(field, "intrinsics");
    let intrinsics: Intrinsics = required(frame.intrinsics, &intrinsics_field)?.into();
    if intrinsics.width != width || intrinsics.height != height {
        return Err(invalid(
            &intrinsics_field,
            format!(
                "are for {}x{} but the frame is {width}x{height}",
                intrinsics.width, intrinsics.height
            ),
        ));
    }
    let world_from_camera =
        isometry_from_matrix(&frame.world_from_camera, &path(field, "world_from_camera"))?;
    let agent_pose = required(frame.agent_pose, &path(field, "agent_pose"))?.into();
    let out = Frame {
        width,
        height,
        rgb,
        depth_m,
        instance,
        instance_types: frame.instance_types,
        intrinsics,
        world_from_camera,
        agent_pose,
    };
    out.validate()
        .map_err(|e| invalid(field, e.message.as_str()))?;
    Ok(out)
}

/// Frames from the wire, each validated by [`frame_from_wire`] as `field[i]`.
pub fn frames_from_wire(frames: Vec<pb::Frame>, field: &str) -> Result<Vec<Frame>, CoreError> {
    frames
        .into_iter()
        .enumerate()
        .map(|(i, f)| frame_from_wire(f, &format!("{field}[{i}]")))
        .collect()
}

impl From<Vec<Frame>> for pb::PanoramaResponse {
    fn from(frames: Vec<Frame>) -> Self {
        pb::PanoramaResponse {
            frames: frames.into_iter().map(Into::into).collect(),
        }
    }
}

impl TryFrom<pb::PanoramaResponse> for Vec<Frame> {
    type Error = CoreError;
    fn try_from(panorama: pb::PanoramaResponse) -> Result<Self, Self::Error> {
        frames_from_wire(panorama.frames, "frames")
    }
}

// ----------------------------------------------------------------------------------------------
// Sessions.

impl From<AgentConfig> for pb::AgentConfig {
    fn from(c: AgentConfig) -> Self {
        pb::AgentConfig {
            radius_m: Some(c.radius_m),
            camera_height_m: Some(c.camera_height_m),
            move_step_m: Some(c.move_step_m),
            rotate_step_deg: Some(c.rotate_step_deg),
            look_step_deg: Some(c.look_step_deg),
            min_horizon_deg: Some(c.min_horizon_deg),
            max_horizon_deg: Some(c.max_horizon_deg),
            width: Some(c.width),
            height: Some(c.height),
            hfov_deg: Some(c.hfov_deg),
            panorama_views: Some(c.panorama_views),
            grid_cell_m: Some(c.grid_cell_m),
        }
    }
}

/// Unset fields take [`AgentConfig::default`] values.
impl From<pb::AgentConfig> for AgentConfig {
    fn from(c: pb::AgentConfig) -> Self {
        let d = AgentConfig::default();
        AgentConfig {
            radius_m: c.radius_m.unwrap_or(d.radius_m),
            camera_height_m: c.camera_height_m.unwrap_or(d.camera_height_m),
            move_step_m: c.move_step_m.unwrap_or(d.move_step_m),
            rotate_step_deg: c.rotate_step_deg.unwrap_or(d.rotate_step_deg),
            look_step_deg: c.look_step_deg.unwrap_or(d.look_step_deg),
            min_horizon_deg: c.min_horizon_deg.unwrap_or(d.min_horizon_deg),
            max_horizon_deg: c.max_horizon_deg.unwrap_or(d.max_horizon_deg),
            width: c.width.unwrap_or(d.width),
            height: c.height.unwrap_or(d.height),
            hfov_deg: c.hfov_deg.unwrap_or(d.hfov_deg),
            panorama_views: c.panorama_views.unwrap_or(d.panorama_views),
            grid_cell_m: c.grid_cell_m.unwrap_or(d.grid_cell_m),
        }
    }
}

impl From<SceneSource> for pb::SceneSource {
    fn from(source: SceneSource) -> Self {
        use pb::scene_source::Source;
        let source = match source {
            SceneSource::Generated {
                seed,
                rooms,
                asset_split,
            } => Source::Generated(pb::GeneratedScene {
                seed,
                rooms,
                asset_split,
            }),
            SceneSource::HouseJson { name, json } => {
                Source::HouseJson(pb::HouseJson { name, json })
            }
            SceneSource::Ithor { scene } => Source::Ithor(pb::IthorScene { scene }),
            SceneSource::Episode { split, episode_id } => {
                Source::Episode(pb::EpisodeScene { split, episode_id })
            }
        };
        pb::SceneSource {
            source: Some(source),
        }
    }
}

impl TryFrom<pb::SceneSource> for SceneSource {
    type Error = CoreError;
    fn try_from(source: pb::SceneSource) -> Result<Self, Self::Error> {
        scene_source_from_wire(source, "scene")
    }
}

/// A scene source from the wire; a missing `source` is `InvalidArgument` naming
/// `field.source`.
pub fn scene_source_from_wire(
    source: pb::SceneSource,
    field: &str,
) -> Result<SceneSource, CoreError> {
    use pb::scene_source::Source;
    let source = source.source.ok_or_else(|| {
        invalid(
            &path(field, "source"),
            "is required: one of generated, house_json, ithor, episode",
        )
    })?;
    Ok(match source {
        Source::Generated(g) => SceneSource::Generated {
            seed: g.seed,
            rooms: g.rooms,
            asset_split: g.asset_split,
        },
        Source::HouseJson(h) => SceneSource::HouseJson {
            name: h.name,
            json: h.json,
        },
        Source::Ithor(i) => SceneSource::Ithor { scene: i.scene },
        Source::Episode(e) => SceneSource::Episode {
            split: e.split,
            episode_id: e.episode_id,
        },
    })
}

impl From<SessionSpec> for pb::CreateSessionRequest {
    fn from(spec: SessionSpec) -> Self {
        pb::CreateSessionRequest {
            scene: Some(spec.scene.into()),
            agent: Some(spec.agent.into()),
            start_pose: spec.start_pose.map(Into::into),
            start_seed: spec.start_seed,
        }
    }
}

/// `scene` is required; an unset `agent` (or any unset field of it) takes
/// [`AgentConfig::default`] values. Every bound is checked ([`SessionSpec::validate`]): a
/// field out of range, a text too long, or a frame or panorama with too many pixels is
/// `InvalidArgument` naming the field or fields (`agent.width × agent.height × ...`).
impl TryFrom<pb::CreateSessionRequest> for SessionSpec {
    type Error = CoreError;
    fn try_from(request: pb::CreateSessionRequest) -> Result<Self, Self::Error> {
        let scene = scene_source_from_wire(required(request.scene, "scene")?, "scene")?;
        let spec = SessionSpec {
            scene,
            agent: request.agent.map(AgentConfig::from).unwrap_or_default(),
            start_pose: request.start_pose.map(Into::into),
            start_seed: request.start_seed,
        };
        spec.validate()?;
        Ok(spec)
    }
}

impl From<SessionInfo> for pb::SessionInfo {
    fn from(info: SessionInfo) -> Self {
        pb::SessionInfo {
            session_id: info.session_id,
            house_id: info.house_id,
            pose: Some(info.pose.into()),
            rooms: info.rooms,
            objects: info.objects,
            navigable_area_m2: info.navigable_area_m2,
            // The gRPC adapter sets it in its answer to CreateSession.
            session_token: String::new(),
        }
    }
}

/// The session token (`session_token`) is not part of the domain's session: the
/// [`crate::SimulatorClient`] keeps it.
impl TryFrom<pb::SessionInfo> for SessionInfo {
    type Error = CoreError;
    fn try_from(info: pb::SessionInfo) -> Result<Self, Self::Error> {
        Ok(SessionInfo {
            session_id: info.session_id,
            house_id: info.house_id,
            pose: required(info.pose, "session_info.pose")?.into(),
            rooms: info.rooms,
            objects: info.objects,
            navigable_area_m2: info.navigable_area_m2,
        })
    }
}

impl From<StepOutcome> for pb::StepOutcome {
    fn from(outcome: StepOutcome) -> Self {
        pb::StepOutcome {
            action: action_to_wire(outcome.action),
            feedback: feedback_to_wire(outcome.feedback),
            pose: Some(outcome.pose.into()),
            steps_taken: outcome.steps_taken,
        }
    }
}

impl TryFrom<pb::StepOutcome> for StepOutcome {
    type Error = CoreError;
    fn try_from(outcome: pb::StepOutcome) -> Result<Self, Self::Error> {
        Ok(StepOutcome {
            action: action_from_wire(outcome.action, "step_outcome.action")?,
            feedback: feedback_from_wire(outcome.feedback, "step_outcome.feedback")?,
            pose: required(outcome.pose, "step_outcome.pose")?.into(),
            steps_taken: outcome.steps_taken,
        })
    }
}

// ----------------------------------------------------------------------------------------------
// Scene ground truth.

impl From<RoomInfo> for pb::RoomInfo {
    fn from(room: RoomInfo) -> Self {
        pb::RoomInfo {
            id: room.id,
            room_type: room.room_type,
            floor_polygon: room.floor_polygon.into_iter().map(Into::into).collect(),
        }
    }
}

impl From<pb::RoomInfo> for RoomInfo {
    fn from(room: pb::RoomInfo) -> Self {
        RoomInfo {
            id: room.id,
            room_type: room.room_type,
            floor_polygon: room.floor_polygon.into_iter().map(Into::into).collect(),
        }
    }
}

impl From<SceneObject> for pb::SceneObject {
    fn from(o: SceneObject) -> Self {
        pb::SceneObject {
            id: o.id,
            name: o.name,
            object_type: o.object_type,
            asset_id: o.asset_id,
            center: Some(o.center.into()),
            aabb_size: Some(o.aabb_size.into()),
            rotation_y_deg: o.rotation_y_deg,
            room_id: o.room_id,
            parent: o.parent,
            structural: o.structural,
        }
    }
}

impl TryFrom<pb::SceneObject> for SceneObject {
    type Error = CoreError;
    fn try_from(o: pb::SceneObject) -> Result<Self, Self::Error> {
        scene_object_from_wire(o, "object")
    }
}

fn scene_object_from_wire(o: pb::SceneObject, field: &str) -> Result<SceneObject, CoreError> {
    Ok(SceneObject {
        id: o.id,
        name: o.name,
        object_type: o.object_type,
        asset_id: o.asset_id,
        center: required(o.center, &path(field, "center"))?.into(),
        aabb_size: required(o.aabb_size, &path(field, "aabb_size"))?.into(),
        rotation_y_deg: o.rotation_y_deg,
        room_id: o.room_id,
        parent: o.parent,
        structural: o.structural,
    })
}

impl From<SceneInfo> for pb::SceneInfo {
    fn from(info: SceneInfo) -> Self {
        pb::SceneInfo {
            house_id: info.house_id,
            rooms: info.rooms.into_iter().map(Into::into).collect(),
            objects: info.objects.into_iter().map(Into::into).collect(),
            navigable_area_m2: info.navigable_area_m2,
            bounds: Some(info.bounds_xz.into()),
        }
    }
}

impl TryFrom<pb::SceneInfo> for SceneInfo {
    type Error = CoreError;
    fn try_from(info: pb::SceneInfo) -> Result<Self, Self::Error> {
        let objects = info
            .objects
            .into_iter()
            .enumerate()
            .map(|(i, o)| scene_object_from_wire(o, &format!("scene_info.objects[{i}]")))
            .collect::<Result<_, _>>()?;
        Ok(SceneInfo {
            house_id: info.house_id,
            rooms: info.rooms.into_iter().map(Into::into).collect(),
            objects,
            navigable_area_m2: info.navigable_area_m2,
            bounds_xz: required(info.bounds, "scene_info.bounds")?.into(),
        })
    }
}
