//! Rows: the mappers from SQL rows to domain records, and the conversions of values to and from
//! their SQL columns.

use std::str::FromStr;
use std::time::{SystemTime, UNIX_EPOCH};

use sqlx::any::AnyRow;
use sqlx::{FromRow, Row};
use tpmddn_core::memory::{
    EpisodeRecord, MapLayer, ObjectMemoryEntry, ReasonerCallRecord, SubtaskRecord, TargetFeedback,
    TargetMemoryEntry, TrajectoryStep,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError, ErrorKind};

use crate::error::corrupt;

/// A stored error (columns `error`, its message, and `error_kind`, an [`ErrorKind`] name):
/// `None` without a message; a message stored without a kind (before migration 4) or with a
/// kind this build does not know reads as `Internal`.
pub(crate) fn stored_error(row: &AnyRow) -> Result<Option<CoreError>, sqlx::Error> {
    let message: Option<String> = row.try_get("error")?;
    let kind: Option<String> = row.try_get("error_kind")?;
    Ok(message.map(|m| {
        let kind = kind
            .as_deref()
            .and_then(ErrorKind::from_name)
            .unwrap_or(ErrorKind::Internal);
        CoreError::new(kind, m)
    }))
}

pub(crate) fn get_u32(row: &AnyRow, col: &str) -> Result<u32, sqlx::Error> {
    let v: i64 = row.try_get(col)?;
    u32::try_from(v).map_err(|e| sqlx::Error::Decode(format!("{col} = {v}: {e}").into()))
}

fn get_u64(row: &AnyRow, col: &str) -> Result<u64, sqlx::Error> {
    let v: i64 = row.try_get(col)?;
    u64::try_from(v).map_err(|e| sqlx::Error::Decode(format!("{col} = {v}: {e}").into()))
}

/// A u64 as the i64 SQL stores; values above `i64::MAX` are `InvalidArgument`.
pub(crate) fn to_i64(what: &str, v: u64) -> Result<i64, CoreError> {
    i64::try_from(v)
        .map_err(|_| CoreError::invalid_argument(format!("{what} {v} is too large to store")))
}

pub(crate) fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

pub(crate) fn feedback_to_sql(f: &TargetFeedback) -> (&'static str, &str) {
    match f {
        TargetFeedback::Success => ("success", ""),
        TargetFeedback::Obstructed => ("obstructed", ""),
        TargetFeedback::OutOfBounds => ("out_of_bounds", ""),
        TargetFeedback::OtherFailure(text) => ("other_failure", text),
    }
}

fn feedback_from_sql(kind: &str, description: String) -> Result<TargetFeedback, CoreError> {
    Ok(match kind {
        "success" => TargetFeedback::Success,
        "obstructed" => TargetFeedback::Obstructed,
        "out_of_bounds" => TargetFeedback::OutOfBounds,
        "other_failure" => TargetFeedback::OtherFailure(description),
        other => return Err(corrupt("target feedback", other)),
    })
}

fn action_feedback_from_sql(name: &str) -> Result<ActionFeedback, CoreError> {
    [
        ActionFeedback::Success,
        ActionFeedback::Obstructed,
        ActionFeedback::OutOfBounds,
    ]
    .into_iter()
    .find(|f| f.name() == name)
    .ok_or_else(|| corrupt("action feedback", name))
}

pub(crate) struct EpisodeRow(pub(crate) EpisodeRecord);

impl<'r> FromRow<'r, AnyRow> for EpisodeRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(EpisodeRow(EpisodeRecord {
            episode_id: row.try_get("episode_id")?,
            house_id: row.try_get("house_id")?,
            instruction: row.try_get("instruction")?,
            created_ms: row.try_get("created_ms")?,
            map_revision: get_u64(row, "map_revision")?,
        }))
    }
}

pub(crate) const EPISODE_COLUMNS: &str =
    "episode_id, house_id, instruction, created_ms, map_revision";

pub(crate) struct SubtaskRow(pub(crate) SubtaskRecord);

impl<'r> FromRow<'r, AnyRow> for SubtaskRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let types: String = row.try_get("candidate_types")?;
        let candidate_types: Vec<String> = serde_json::from_str(&types)
            .map_err(|e| sqlx::Error::Decode(format!("candidate_types: {e}").into()))?;
        let status_step: Option<i64> = row.try_get("status_step")?;
        Ok(SubtaskRow(SubtaskRecord {
            index: get_u32(row, "idx")?,
            text: row.try_get("subtask_text")?,
            requirement: row.try_get("requirement")?,
            preference: row.try_get("preference")?,
            candidate_types,
            done: row.try_get::<i64, _>("done")? != 0,
            status_step: status_step
                .map(u32::try_from)
                .transpose()
                .map_err(|e| sqlx::Error::Decode(format!("status_step: {e}").into()))?,
        }))
    }
}

pub(crate) struct ObjectRow(pub(crate) ObjectMemoryEntry);

impl<'r> FromRow<'r, AnyRow> for ObjectRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(ObjectRow(ObjectMemoryEntry {
            object_id: get_u64(row, "object_id")?,
            object_class: row.try_get("object_class")?,
            center_xz: [row.try_get("center_x")?, row.try_get("center_z")?],
            bbox_xz: [
                row.try_get("min_x")?,
                row.try_get("min_z")?,
                row.try_get("max_x")?,
                row.try_get("max_z")?,
            ],
            center_y: row.try_get("center_y")?,
            score: row.try_get::<f64, _>("score")? as f32,
            observations: get_u32(row, "observations")?,
            first_seen_step: get_u32(row, "first_seen_step")?,
            last_seen_step: get_u32(row, "last_seen_step")?,
        }))
    }
}

pub(crate) const OBJECT_COLUMNS: &str = "object_id, object_class, center_x, center_z, center_y, min_x, \
     min_z, max_x, max_z, score, observations, first_seen_step, last_seen_step";

pub(crate) struct LayerRow(pub(crate) MapLayer);

impl<'r> FromRow<'r, AnyRow> for LayerRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(LayerRow(MapLayer {
            name: row.try_get("name")?,
            cols: get_u32(row, "grid_cols")?,
            rows: get_u32(row, "grid_rows")?,
            cell_m: row.try_get("cell_m")?,
            origin_xz: [row.try_get("origin_x")?, row.try_get("origin_z")?],
            cell_bytes: get_u32(row, "cell_bytes")?,
            data: row.try_get("data")?,
        }))
    }
}

pub(crate) struct TargetRow {
    pub(crate) entry: TargetMemoryEntry,
}

impl<'r> FromRow<'r, AnyRow> for TargetRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let kind: String = row.try_get("feedback")?;
        let description: String = row.try_get("description")?;
        let feedback = feedback_from_sql(&kind, description)
            .map_err(|e| sqlx::Error::Decode(e.message.into()))?;
        let object_id: Option<i64> = row.try_get("object_id")?;
        Ok(TargetRow {
            entry: TargetMemoryEntry {
                target_object: row.try_get("target_object")?,
                object_id: object_id
                    .map(u64::try_from)
                    .transpose()
                    .map_err(|e| sqlx::Error::Decode(format!("object_id: {e}").into()))?,
                position_xz: [row.try_get("x")?, row.try_get("z")?],
                feedback,
                subtask_index: get_u32(row, "subtask_index")?,
                step: get_u32(row, "step")?,
            },
        })
    }
}

pub(crate) struct StepRow(pub(crate) TrajectoryStep);

impl<'r> FromRow<'r, AnyRow> for StepRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let action: String = row.try_get("action_name")?;
        let feedback: String = row.try_get("feedback")?;
        let decode = |e: CoreError| sqlx::Error::Decode(e.message.into());
        Ok(StepRow(TrajectoryStep {
            step: get_u32(row, "step")?,
            action: Action::from_str(&action).map_err(decode)?,
            feedback: action_feedback_from_sql(&feedback).map_err(decode)?,
            pose: AgentPose {
                x: row.try_get("x")?,
                z: row.try_get("z")?,
                yaw_deg: row.try_get("yaw_deg")?,
                horizon_deg: row.try_get("horizon_deg")?,
            },
        }))
    }
}

pub(crate) struct CallRow(pub(crate) ReasonerCallRecord);

impl<'r> FromRow<'r, AnyRow> for CallRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(CallRow(ReasonerCallRecord {
            module: row.try_get("module")?,
            backend: row.try_get("backend")?,
            model: row.try_get("model")?,
            prompt: row.try_get("prompt")?,
            response: row.try_get("response")?,
            prompt_tokens: get_u64(row, "prompt_tokens")?,
            completion_tokens: get_u64(row, "completion_tokens")?,
            latency_s: row.try_get("latency_s")?,
            step: get_u32(row, "step")?,
        }))
    }
}
