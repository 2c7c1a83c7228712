//! Frames: intrinsics, little-endian buffers, frames with their run-length coded pixel buffers,
//! and panoramas.

use bytes::Bytes;
use tpmddn_core::{CoreError, Frame, Intrinsics};

use super::{invalid, isometry_from_matrix, matrix_from_isometry, path, required};
use crate::run_length;
use crate::v1 as pb;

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

/// Values that own their buffer, seen as its bytes (little-endian machines only).
struct OwnedLe<T>(Vec<T>);

impl<T: bytemuck::Pod> AsRef<[u8]> for OwnedLe<T> {
    fn as_ref(&self) -> &[u8] {
        bytemuck::cast_slice(&self.0)
    }
}

/// Little-endian bytes of `values`, taking their buffer: no copy on a little-endian machine.
fn into_le_bytes<T: bytemuck::Pod + Send + 'static>(
    values: Vec<T>,
    to_le: impl Fn(&T) -> [u8; 4],
) -> bytes::Bytes {
    if cfg!(target_endian = "little") {
        bytes::Bytes::from_owner(OwnedLe(values))
    } else {
        values.iter().flat_map(to_le).collect::<Vec<u8>>().into()
    }
}

/// Little-endian bytes of f32 values, taking their buffer (no copy on a little-endian machine).
pub fn f32_into_le_bytes(values: Vec<f32>) -> bytes::Bytes {
    into_le_bytes(values, |v| v.to_le_bytes())
}

/// Little-endian bytes of u32 values, taking their buffer (no copy on a little-endian machine).
pub fn u32_into_le_bytes(values: Vec<u32>) -> bytes::Bytes {
    into_le_bytes(values, |v| v.to_le_bytes())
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
