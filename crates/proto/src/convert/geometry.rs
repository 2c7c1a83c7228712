//! Geometry: poses, points, vectors, boxes and rigid transforms as row-major 4×4 matrices.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use tpmddn_core::{AgentPose, CoreError};

use super::invalid;
use crate::v1 as pb;

/// Tolerance on the orthonormality of a wire rotation and on the last row of a wire transform.
const RIGID_TOLERANCE: f64 = 1e-6;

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

/// From `(min x, min z, max x, max z)`, the layout of
/// [`SceneInfo::bounds_xz`](tpmddn_core::scene::SceneInfo::bounds_xz).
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

/// To `(min x, min z, max x, max z)`, the layout of
/// [`SceneInfo::bounds_xz`](tpmddn_core::scene::SceneInfo::bounds_xz).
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
