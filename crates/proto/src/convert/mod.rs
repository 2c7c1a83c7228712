//! Conversions between `tpmddn_core` domain types and `tpmddn.v1` messages.
//!
//! Domain → wire is infallible (`From`). Wire → domain validates (`TryFrom`, or a `*_from_wire`
//! function taking the field path used in error messages): unknown or unspecified enum values,
//! missing required fields and byte buffers whose length disagrees with the frame shape give a
//! [`CoreError`] of kind [`ErrorKind::InvalidArgument`](tpmddn_core::ErrorKind) whose message
//! starts with the offending field (`frames[3].rgb: ...`).
//!
//! Bounds are checked here, before any work: a `CreateSessionRequest` converts only when every
//! field is within its documented bound
//! ([`SessionSpec::validate`](tpmddn_core::SessionSpec::validate): agent settings and the
//! pixels a frame and a panorama may have, text lengths of the scene source). Checks that need
//! the house (is the start pose navigable) are the simulator's.
//!
//! One file a message family: actions and feedback, geometry, frames (with their run-length
//! coded buffers), sessions, and the scene's ground truth.

mod actions;
mod frames;
mod geometry;
mod scene;
mod sessions;

use std::fmt::Display;

use tpmddn_core::CoreError;

pub use actions::{action_from_wire, action_to_wire, feedback_from_wire, feedback_to_wire};
pub use frames::{
    f32_from_le_bytes, f32_into_le_bytes, f32_to_le_bytes, frame_from_wire, frames_from_wire,
    u32_from_le_bytes, u32_into_le_bytes, u32_to_le_bytes,
};
pub use geometry::{isometry_from_matrix, matrix_from_isometry};
pub use sessions::scene_source_from_wire;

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
