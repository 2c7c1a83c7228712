//! What a simulator session is made of: the scene source, the agent settings and the scene's
//! ground truth (for the evaluator, the oracle and tests — never for the agent).

use serde::{Deserialize, Serialize};

use crate::AgentPose;

/// Where a session's house comes from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum SceneSource {
    /// A house made by the built-in ProcTHOR-style generator.
    Generated {
        /// Generator seed; the same seed gives the same house.
        seed: u64,
        /// Number of rooms (1 to 10); the generator chooses when absent.
        rooms: Option<u32>,
        /// ProcTHOR asset split to draw assets from (`train`, `val`, `test`); all when absent.
        asset_split: Option<String>,
    },
    /// A house in the AI2-THOR house JSON schema, given as its text.
    HouseJson {
        /// A name for errors and reports (a file name, say).
        name: String,
        /// The house JSON.
        json: String,
    },
    /// One of the 120 iTHOR rooms, by scene name (`FloorPlan1`, `FloorPlan201`, ...).
    Ithor {
        /// The iTHOR scene name.
        scene: String,
    },
    /// A dataset episode's house; its start pose is used when the spec gives none.
    Episode {
        /// Dataset split (`train`, `val`, `test`, `test-long`).
        split: String,
        /// Episode id within the split.
        episode_id: String,
    },
}

/// The agent's body, camera and action sizes. Defaults are the paper's (AI2-THOR's) values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    /// Radius of the agent's body on the floor plane, metres.
    pub radius_m: f64,
    /// Height of the camera above the floor, metres.
    pub camera_height_m: f64,
    /// Distance of one MoveAhead, metres.
    pub move_step_m: f64,
    /// Angle of one RotateLeft/RotateRight, degrees.
    pub rotate_step_deg: f64,
    /// Angle of one LookUp/LookDown, degrees.
    pub look_step_deg: f64,
    /// Lowest allowed horizon (looking up), degrees.
    pub min_horizon_deg: f64,
    /// Highest allowed horizon (looking down), degrees.
    pub max_horizon_deg: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Views in a panorama, evenly spaced in yaw.
    pub panorama_views: u32,
    /// Cell size of the navigable grid, metres.
    pub grid_cell_m: f64,
}

impl Default for AgentConfig {
    fn default() -> Self {
        AgentConfig {
            radius_m: 0.2,
            camera_height_m: 1.5,
            move_step_m: 0.25,
            rotate_step_deg: 30.0,
            look_step_deg: 30.0,
            min_horizon_deg: -30.0,
            max_horizon_deg: 60.0,
            width: 300,
            height: 300,
            hfov_deg: 90.0,
            panorama_views: 12,
            grid_cell_m: 0.1,
        }
    }
}

impl AgentConfig {
    /// Checks that every setting is in a usable range; the message names the setting.
    pub fn validate(&self) -> Result<(), crate::CoreError> {
        let bad = |what: &str| Err(crate::CoreError::invalid_argument(what.to_string()));
        if !(self.radius_m > 0.0 && self.radius_m < 2.0) {
            return bad("agent radius_m must be in (0, 2)");
        }
        if !(self.camera_height_m > 0.0 && self.camera_height_m < 3.0) {
            return bad("camera_height_m must be in (0, 3)");
        }
        if !(self.move_step_m > 0.0 && self.move_step_m <= 2.0) {
            return bad("move_step_m must be in (0, 2]");
        }
        if !(self.rotate_step_deg > 0.0 && self.rotate_step_deg <= 180.0) {
            return bad("rotate_step_deg must be in (0, 180]");
        }
        if !(self.look_step_deg > 0.0 && self.look_step_deg <= 90.0) {
            return bad("look_step_deg must be in (0, 90]");
        }
        if !(self.min_horizon_deg >= -89.0
            && self.max_horizon_deg <= 89.0
            && self.min_horizon_deg <= self.max_horizon_deg)
        {
            return bad("horizon range must lie within [-89, 89] with min <= max");
        }
        if self.width == 0 || self.height == 0 || self.width > 4096 || self.height > 4096 {
            return bad("image width and height must be in 1..=4096");
        }
        if !(self.hfov_deg > 1.0 && self.hfov_deg < 179.0) {
            return bad("hfov_deg must be in (1, 179)");
        }
        if self.panorama_views == 0 || self.panorama_views > 360 {
            return bad("panorama_views must be in 1..=360");
        }
        if !(self.grid_cell_m >= 0.02 && self.grid_cell_m <= 1.0) {
            return bad("grid_cell_m must be in [0.02, 1]");
        }
        Ok(())
    }
}

/// What a client asks for when it opens a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionSpec {
    /// The house.
    pub scene: SceneSource,
    /// Agent settings.
    pub agent: AgentConfig,
    /// The start pose; when absent a random navigable pose drawn with `start_seed`.
    pub start_pose: Option<AgentPose>,
    /// Seed for the random start pose (yaw a multiple of the rotation step).
    pub start_seed: u64,
}

/// A room of the house.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoomInfo {
    /// The room's id in the house (`room|3`).
    pub id: String,
    /// AI2-THOR room type (`Kitchen`, `LivingRoom`, `Bedroom`, `Bathroom`).
    pub room_type: String,
    /// Floor polygon vertices (x, z), metres, in order.
    pub floor_polygon: Vec<[f64; 2]>,
}

/// An object of the scene, with its ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneObject {
    /// Instance id as it appears in segmentation frames (> 0).
    pub id: u32,
    /// The object's id in the house (`Sofa|2|3`).
    pub name: String,
    /// AI2-THOR object type (`Sofa`); structure uses `Wall`, `Floor`, `Ceiling`, `Doorway`,
    /// `Window`.
    pub object_type: String,
    /// ProcTHOR asset id, empty for structure and iTHOR fixtures.
    pub asset_id: String,
    /// Centre of the bounding box, world frame, metres.
    pub center: [f64; 3],
    /// Extents of the axis-aligned world bounding box (x, y, z), metres.
    pub aabb_size: [f64; 3],
    /// Rotation about +y, degrees.
    pub rotation_y_deg: f64,
    /// The room whose floor holds the object's centre, if any.
    pub room_id: Option<String>,
    /// Instance id of the receptacle it rests on, for small objects.
    pub parent: Option<u32>,
    /// Whether this is part of the building (walls, floors, ceilings, door frames, windows).
    pub structural: bool,
}

/// The ground truth of a session's house.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneInfo {
    /// An identifier of the house (generator seed and version, file name or iTHOR scene).
    pub house_id: String,
    /// Rooms.
    pub rooms: Vec<RoomInfo>,
    /// Objects, structure included, sorted by id.
    pub objects: Vec<SceneObject>,
    /// Navigable floor area for the agent's radius, square metres.
    pub navigable_area_m2: f64,
    /// Bounds of the house on the floor plane: (min x, min z, max x, max z), metres.
    pub bounds_xz: [f64; 4],
}

/// A session as opened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionInfo {
    /// The session's id, for every later call.
    pub session_id: String,
    /// An identifier of the house.
    pub house_id: String,
    /// The agent's pose after the open or reset.
    pub pose: AgentPose,
    /// Number of rooms.
    pub rooms: u32,
    /// Number of non-structural objects.
    pub objects: u32,
    /// Navigable floor area, square metres.
    pub navigable_area_m2: f64,
}

/// The result of one action.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepOutcome {
    /// The action executed.
    pub action: crate::Action,
    /// What happened.
    pub feedback: crate::ActionFeedback,
    /// The pose after the action.
    pub pose: AgentPose,
    /// Primitive actions taken in this session since the last reset (this one included).
    pub steps_taken: u32,
}
