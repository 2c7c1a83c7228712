//! The memory banks (paper §4.1.1): what an episode remembers, keyed by episode id, and the
//! ports (traits) a storage backend implements.
//!
//! Services are stateless between calls; an episode's instruction, subtasks and their status,
//! object memory, target memory with feedback, map layers, trajectory and reasoner calls live
//! here, so any replica of any service can serve any call of the episode.
//!
//! Every update is atomic (one transaction); every call on an episode id that was never created
//! (or was deleted) fails with [`ErrorKind::NotFound`](crate::ErrorKind::NotFound) and changes
//! nothing. Coordinates are world-frame metres on the floor plane (x, z), AI2-THOR conventions.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use crate::{Action, ActionFeedback, AgentPose, CoreError};

/// An episode as the memory bank knows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The episode's id (any non-empty string of at most 200 bytes).
    pub episode_id: String,
    /// The house the episode runs in (a `SceneInfo::house_id`), for reports.
    pub house_id: String,
    /// The long-horizon instruction given to the agent.
    pub instruction: String,
    /// When the episode was created, milliseconds since the Unix epoch.
    pub created_ms: i64,
    /// The map revision: 0 before the first map commit, +1 per commit (see [`MapUpdate`]).
    pub map_revision: u64,
}

/// What is needed to create an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewEpisode {
    /// The episode's id (non-empty, at most 200 bytes); `AlreadyExists` if taken.
    pub episode_id: String,
    /// The house the episode runs in.
    pub house_id: String,
    /// The long-horizon instruction.
    pub instruction: String,
}

/// One subtask of the instruction (BreakLLM's `d_sub`) with its status (`Sub_Status`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubtaskRecord {
    /// Position in the subtask list, from 0.
    pub index: u32,
    /// The whole subtask as text.
    pub text: String,
    /// The basic requirement.
    pub requirement: String,
    /// The task preference; empty when none was given.
    pub preference: String,
    /// AI2-THOR object types expected to satisfy the subtask, best first.
    pub candidate_types: Vec<String>,
    /// Whether the subtask is done (initially false).
    pub done: bool,
    /// The episode step at which `done` was last set, if ever.
    pub status_step: Option<u32>,
}

/// One entry of an episode's object memory: the MASMap's 2D record of a detected object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectMemoryEntry {
    /// The memory's id for the object, > 0 and stable within the episode (assigned by the bank
    /// on insertion: 0 in a [`MapUpdate`] means "new object"). Not a scene object id.
    pub object_id: u64,
    /// The object class (an AI2-THOR type such as `Sofa`, or the detector's label).
    pub object_class: String,
    /// Centre of the object on the floor plane (x, z), world frame, metres.
    pub center_xz: [f64; 2],
    /// Extent on the floor plane: (min x, min z, max x, max z), world frame, metres.
    pub bbox_xz: [f64; 4],
    /// Height (world y) of the object's centre, metres.
    pub center_y: f64,
    /// Best detection confidence seen, in [0, 1] (1 for the ground-truth detector).
    pub score: f32,
    /// Number of views in which the object was detected ("times seen").
    pub observations: u32,
    /// Episode step of the first detection.
    pub first_seen_step: u32,
    /// Episode step of the latest detection.
    pub last_seen_step: u32,
}

impl ObjectMemoryEntry {
    /// An object of `object_class` detected once, at step 0 with confidence 1, whose floor
    /// box is `bbox_xz` (min x, min z, max x, max z; world frame, metres), centred in it at
    /// height `center_y` metres.
    pub fn seen_once(object_id: u64, object_class: &str, bbox_xz: [f64; 4], center_y: f64) -> Self {
        ObjectMemoryEntry {
            object_id,
            object_class: object_class.to_string(),
            center_xz: [
                (bbox_xz[0] + bbox_xz[2]) / 2.0,
                (bbox_xz[1] + bbox_xz[3]) / 2.0,
            ],
            bbox_xz,
            center_y,
            score: 1.0,
            observations: 1,
            first_seen_step: 0,
            last_seen_step: 0,
        }
    }

    /// Area of the floor-plane box, square metres (0 for a degenerate box).
    pub fn bbox_area_m2(&self) -> f64 {
        box_area(&self.bbox_xz)
    }

    /// Planar distance in metres from (`x`, `z`) to the floor-plane box (0 inside it).
    pub fn distance_xz(&self, x: f64, z: f64) -> f64 {
        box_distance_xz(&self.bbox_xz, x, z)
    }
}

/// Planar distance in metres from (`x`, `z`) to a floor-plane box (min x, min z, max x, max z),
/// world frame; 0 inside it.
pub fn box_distance_xz(b: &[f64; 4], x: f64, z: f64) -> f64 {
    let dx = (b[0] - x).max(0.0).max(x - b[2]);
    let dz = (b[1] - z).max(0.0).max(z - b[3]);
    dx.hypot(dz)
}

/// Area of a floor-plane box (min x, min z, max x, max z), square metres; 0 when degenerate.
pub fn box_area(b: &[f64; 4]) -> f64 {
    (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
}

/// Intersection over union of two floor-plane boxes (min x, min z, max x, max z), in [0, 1].
pub fn box_iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = box_area(a) + box_area(b) - inter;
    if union <= 0.0 { 0.0 } else { inter / union }
}

/// The outcome recorded for a target the agent went for (the paper's Feedback Type).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum TargetFeedback {
    /// The agent reached the target.
    Success,
    /// The way was blocked (a collision the corrector could not get round).
    Obstructed,
    /// The way left the house or the allowed range.
    OutOfBounds,
    /// Another failure, described for a person (no path, loop detected, budget spent...).
    OtherFailure(String),
}

impl TargetFeedback {
    /// The paper's name: `Success`, `Obstructed`, `Out-of-Bounds`, or the failure's text.
    pub fn label(&self) -> &str {
        match self {
            TargetFeedback::Success => "Success",
            TargetFeedback::Obstructed => "Obstructed",
            TargetFeedback::OutOfBounds => "Out-of-Bounds",
            TargetFeedback::OtherFailure(text) => text,
        }
    }
}

impl From<ActionFeedback> for TargetFeedback {
    fn from(f: ActionFeedback) -> Self {
        match f {
            ActionFeedback::Success => TargetFeedback::Success,
            ActionFeedback::Obstructed => TargetFeedback::Obstructed,
            ActionFeedback::OutOfBounds => TargetFeedback::OutOfBounds,
        }
    }
}

/// One entry of an episode's target memory: `<Target Object, (x, z), Feedback Type>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetMemoryEntry {
    /// The target object class chosen (`Sofa`), or `explore` for an exploration target.
    pub target_object: String,
    /// The object memory id of the chosen object, when it came from object memory.
    pub object_id: Option<u64>,
    /// The target location on the floor plane (x, z), world frame, metres.
    pub position_xz: [f64; 2],
    /// What happened.
    pub feedback: TargetFeedback,
    /// The subtask (index) the target was chosen for.
    pub subtask_index: u32,
    /// Episode step at which the outcome was recorded.
    pub step: u32,
}

/// One primitive step of the agent's trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryStep {
    /// Episode step number (1 for the first action); unique within the episode.
    pub step: u32,
    /// The action executed.
    pub action: Action,
    /// What the simulator answered.
    pub feedback: ActionFeedback,
    /// The agent's pose after the action, world frame.
    pub pose: AgentPose,
}

/// A named raster layer of an episode's map, stored opaquely by the bank: the mapping service
/// owns the layer names and the cell encoding. Cell (col, row) covers world
/// x in [origin_x + col·cell_m, origin_x + (col+1)·cell_m) and likewise z along rows; `data` is
/// row-major, `rows · cols · cell_bytes` bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapLayer {
    /// Layer name (`floor_hits`, `obstacle_hits`...), at most 64 bytes.
    pub name: String,
    /// Cells along +x.
    pub cols: u32,
    /// Cells along +z.
    pub rows: u32,
    /// Side of a square cell, metres (> 0).
    pub cell_m: f64,
    /// World (x, z) of the min corner of cell (0, 0), metres.
    pub origin_xz: [f64; 2],
    /// Bytes a cell (1, 2 or 4).
    pub cell_bytes: u32,
    /// The cells, row-major.
    pub data: Vec<u8>,
}

impl MapLayer {
    /// Checks that the data length agrees with the shape and the geometry is finite.
    pub fn validate(&self) -> Result<(), CoreError> {
        let expected = u64::from(self.cols) * u64::from(self.rows) * u64::from(self.cell_bytes);
        if !matches!(self.cell_bytes, 1 | 2 | 4) {
            return Err(CoreError::invalid_argument(format!(
                "map layer {:?}: cell_bytes {} must be 1, 2 or 4",
                self.name, self.cell_bytes
            )));
        }
        if self.data.len() as u64 != expected {
            return Err(CoreError::invalid_argument(format!(
                "map layer {:?}: {} bytes of data but {}x{} cells of {} bytes need {expected}",
                self.name,
                self.data.len(),
                self.cols,
                self.rows,
                self.cell_bytes
            )));
        }
        let finite = self.cell_m.is_finite() && self.origin_xz.iter().all(|v| v.is_finite());
        if !finite || self.cell_m <= 0.0 {
            return Err(CoreError::invalid_argument(format!(
                "map layer {:?}: cell_m and origin must be finite, cell_m > 0",
                self.name
            )));
        }
        Ok(())
    }
}

/// An episode's map as of one revision: object memory and stored layers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapSnapshot {
    /// The map revision the snapshot was read at (0: nothing committed yet).
    pub revision: u64,
    /// Object memory, by object id.
    pub objects: Vec<ObjectMemoryEntry>,
    /// The stored layers, by name.
    pub layers: Vec<MapLayer>,
}

/// One atomic change of an episode's map: upserted objects and replaced layers, applied only
/// if the map is still at `expected_revision` (optimistic concurrency between replicas).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapUpdate {
    /// The revision the update was computed from (a [`MapSnapshot::revision`]).
    pub expected_revision: u64,
    /// Objects to write: `object_id` 0 inserts a new object (the bank assigns the id), any
    /// other id replaces that object (`NotFound` if the episode has no such object).
    pub objects: Vec<ObjectMemoryEntry>,
    /// Layers to write, replacing any stored layer of the same name.
    pub layers: Vec<MapLayer>,
    /// Objects to remove (merged into others); `NotFound` if the episode has no such object.
    pub removed: Vec<u64>,
}

/// The result of [`ObjectMemory::commit_map`].
#[derive(Debug, Clone, PartialEq)]
pub enum MapCommit {
    /// The update was applied.
    Committed {
        /// The new map revision.
        revision: u64,
        /// The objects written, in update order, with their ids.
        objects: Vec<ObjectMemoryEntry>,
    },
    /// Another writer committed first: nothing was written; recompute from a fresh snapshot.
    Conflict {
        /// The map revision found.
        current_revision: u64,
    },
}

/// One call of a reasoning model (for issue 6: BreakLLM, LocateLLM, StatusMLLM).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReasonerCallRecord {
    /// The calling module (`BreakLLM`, `LocateLLM`, `StatusMLLM`).
    pub module: String,
    /// The backend that answered.
    pub backend: String,
    /// The model that answered.
    pub model: String,
    /// The prompt sent.
    pub prompt: String,
    /// The raw answer.
    pub response: String,
    /// Prompt tokens (0 when not counted).
    pub prompt_tokens: u64,
    /// Completion tokens (0 when not counted).
    pub completion_tokens: u64,
    /// Wall time of the call, seconds.
    pub latency_s: f64,
    /// Episode step of the call.
    pub step: u32,
}

/// Episodes, their subtasks and subtask status.
#[async_trait]
pub trait EpisodeMemory: Send + Sync {
    /// Creates an episode; `AlreadyExists` if the id is taken, `InvalidArgument` for a bad id.
    async fn create_episode(&self, episode: NewEpisode) -> Result<EpisodeRecord, CoreError>;
    /// The episode; `NotFound` if unknown.
    async fn episode(&self, episode_id: &str) -> Result<EpisodeRecord, CoreError>;
    /// Deletes the episode and everything remembered about it; `NotFound` if unknown.
    async fn delete_episode(&self, episode_id: &str) -> Result<(), CoreError>;
    /// Replaces the subtask list (statuses as given); indexes must be 0..n in order.
    async fn set_subtasks(
        &self,
        episode_id: &str,
        subtasks: Vec<SubtaskRecord>,
    ) -> Result<(), CoreError>;
    /// The subtasks with their status, by index.
    async fn subtasks(&self, episode_id: &str) -> Result<Vec<SubtaskRecord>, CoreError>;
    /// Sets one subtask's status at `step`; `NotFound` for an unknown index.
    async fn set_subtask_status(
        &self,
        episode_id: &str,
        index: u32,
        done: bool,
        step: u32,
    ) -> Result<SubtaskRecord, CoreError>;
}

/// Object memory and the map layers (the MASMap's state).
#[async_trait]
pub trait ObjectMemory: Send + Sync {
    /// The episode's object memory, by object id; only `classes` (case-insensitive) unless empty.
    async fn objects(
        &self,
        episode_id: &str,
        classes: &[String],
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError>;
    /// The episode's whole map at one revision (object memory and every layer).
    async fn map_snapshot(&self, episode_id: &str) -> Result<MapSnapshot, CoreError>;
    /// The named layers (all when `names` is empty) that exist, by name.
    async fn map_layers(
        &self,
        episode_id: &str,
        names: &[String],
    ) -> Result<Vec<MapLayer>, CoreError>;
    /// Applies `update` in one transaction if the map is at `update.expected_revision`.
    async fn commit_map(&self, episode_id: &str, update: MapUpdate)
    -> Result<MapCommit, CoreError>;
    /// Forgets the episode's object memory and layers (the revision still advances); returns
    /// the number of objects removed.
    async fn reset_map(&self, episode_id: &str) -> Result<u32, CoreError>;
}

/// Target memory: the targets chosen and what happened.
#[async_trait]
pub trait TargetMemory: Send + Sync {
    /// Appends an entry; returns its sequence number (increasing within the bank).
    async fn record_target(
        &self,
        episode_id: &str,
        entry: TargetMemoryEntry,
    ) -> Result<u64, CoreError>;
    /// The entries in the order recorded.
    async fn targets(&self, episode_id: &str) -> Result<Vec<TargetMemoryEntry>, CoreError>;
}

/// The agent's trajectory.
#[async_trait]
pub trait TrajectoryMemory: Send + Sync {
    /// Appends a step; `AlreadyExists` if the step number was recorded already.
    async fn record_step(&self, episode_id: &str, step: TrajectoryStep) -> Result<(), CoreError>;
    /// The steps by step number.
    async fn trajectory(&self, episode_id: &str) -> Result<Vec<TrajectoryStep>, CoreError>;
}

/// Reasoner calls of an episode and an answer cache shared by all episodes.
#[async_trait]
pub trait ReasonerMemory: Send + Sync {
    /// Records one call of the episode; returns its sequence number.
    async fn record_reasoner_call(
        &self,
        episode_id: &str,
        call: ReasonerCallRecord,
    ) -> Result<u64, CoreError>;
    /// The episode's calls in the order recorded.
    async fn reasoner_calls(&self, episode_id: &str) -> Result<Vec<ReasonerCallRecord>, CoreError>;
    /// The cached answer under `key` (a hash of backend, model and prompt), if any.
    async fn cached_answer(&self, key: &str) -> Result<Option<String>, CoreError>;
    /// Stores `answer` under `key`, replacing an older one.
    async fn cache_answer(&self, key: &str, answer: &str) -> Result<(), CoreError>;
}

/// Every memory bank port at once: what services hold as `Arc<dyn MemoryBank>`.
pub trait MemoryBank:
    EpisodeMemory + ObjectMemory + TargetMemory + TrajectoryMemory + ReasonerMemory
{
}

impl<T> MemoryBank for T where
    T: EpisodeMemory + ObjectMemory + TargetMemory + TrajectoryMemory + ReasonerMemory
{
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_of_boxes() {
        let a = [0.0, 0.0, 2.0, 2.0];
        assert!((box_iou(&a, &a) - 1.0).abs() < 1e-12);
        assert!((box_iou(&a, &[1.0, 0.0, 3.0, 2.0]) - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(box_iou(&a, &[5.0, 5.0, 6.0, 6.0]), 0.0);
        assert_eq!(box_iou(&[0.0, 0.0, 0.0, 0.0], &[0.0, 0.0, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn map_layer_sizes_are_checked() {
        let mut layer = MapLayer {
            name: "floor_hits".into(),
            cols: 3,
            rows: 2,
            cell_m: 0.1,
            origin_xz: [0.0, 0.0],
            cell_bytes: 1,
            data: vec![0; 6],
        };
        assert!(layer.validate().is_ok());
        layer.data.pop();
        assert!(layer.validate().unwrap_err().message.contains("5 bytes"));
    }
}
