//! What a simulator session is made of: the scene source, the agent settings and the scene's
//! ground truth (for the evaluator, the oracle and tests — never for the agent).

use serde::{Deserialize, Serialize};

use crate::AgentPose;
use crate::body;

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

/// The agent's body, camera and action sizes. Defaults are the paper's (AI2-THOR's) values; the
/// body's and the actions' are [`crate::body`]'s.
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
            radius_m: body::AGENT_RADIUS_M,
            camera_height_m: body::AGENT_EYE_HEIGHT_M,
            move_step_m: body::MOVE_STEP_M,
            rotate_step_deg: body::ROTATE_STEP_DEG,
            look_step_deg: body::LOOK_STEP_DEG,
            min_horizon_deg: body::MIN_HORIZON_DEG,
            max_horizon_deg: body::MAX_HORIZON_DEG,
            width: 300,
            height: 300,
            hfov_deg: 90.0,
            panorama_views: 12,
            grid_cell_m: 0.1,
        }
    }
}

/// Longest side of a camera image, pixels.
pub const MAX_IMAGE_SIDE: u32 = 4096;

/// Most pixels of one camera frame (`width × height`): 1024 × 1024 (the paper's frames are
/// 300 × 300). A frame costs 11 bytes a pixel in memory (RGB, f32 depth, u32 instance id), so
/// one frame at the cap is about 11.5 MB.
pub const MAX_FRAME_PIXELS: u64 = 1024 * 1024;

/// Most pixels of one panorama (`width × height × panorama_views`): the pixels of 12 views of
/// 640 × 480 (3,686,400; the paper's 12 × 300 × 300 is 1,080,000). At 11 bytes a pixel a
/// panorama at the cap is about 40.6 MB, so it fits a 64 MiB gRPC message even when none of
/// its buffers compresses.
pub const MAX_PANORAMA_PIXELS: u64 = 12 * 640 * 480;

/// Most views of one panorama.
pub const MAX_PANORAMA_VIEWS: u32 = 360;

/// Most rooms a generated house may ask for; the simulator's generator enforces it and draws
/// 1 to this many when a request names no count.
pub const MAX_GENERATED_ROOMS: u32 = 10;

impl AgentConfig {
    /// Checks that every setting is in its range and that what a frame and a panorama allocate
    /// is bounded ([`MAX_FRAME_PIXELS`], [`MAX_PANORAMA_PIXELS`]). The message starts with the
    /// field's path on the wire (`agent.width: ...`), and names every field of a product that is
    /// too large.
    pub fn validate(&self) -> Result<(), crate::CoreError> {
        fn bad<T: std::fmt::Display>(
            field: &str,
            range: &str,
            got: T,
        ) -> Result<(), crate::CoreError> {
            Err(crate::CoreError::invalid_argument(format!(
                "agent.{field}: must be in {range}, got {got}"
            )))
        }
        if !(self.radius_m > 0.0 && self.radius_m < 2.0) {
            return bad("radius_m", "(0, 2) metres", self.radius_m);
        }
        if !(self.camera_height_m > 0.0 && self.camera_height_m < 3.0) {
            return bad("camera_height_m", "(0, 3) metres", self.camera_height_m);
        }
        if !(self.move_step_m > 0.0 && self.move_step_m <= 2.0) {
            return bad("move_step_m", "(0, 2] metres", self.move_step_m);
        }
        if !(self.rotate_step_deg > 0.0 && self.rotate_step_deg <= 180.0) {
            return bad("rotate_step_deg", "(0, 180] degrees", self.rotate_step_deg);
        }
        if !(self.look_step_deg > 0.0 && self.look_step_deg <= 90.0) {
            return bad("look_step_deg", "(0, 90] degrees", self.look_step_deg);
        }
        if !(self.min_horizon_deg >= -89.0 && self.min_horizon_deg <= 89.0) {
            return bad("min_horizon_deg", "[-89, 89] degrees", self.min_horizon_deg);
        }
        if !(self.max_horizon_deg >= self.min_horizon_deg && self.max_horizon_deg <= 89.0) {
            return bad(
                "max_horizon_deg",
                &format!("[min_horizon_deg ({}), 89] degrees", self.min_horizon_deg),
                self.max_horizon_deg,
            );
        }
        let side = format!("1..={MAX_IMAGE_SIDE} pixels");
        if self.width == 0 || self.width > MAX_IMAGE_SIDE {
            return bad("width", &side, self.width);
        }
        if self.height == 0 || self.height > MAX_IMAGE_SIDE {
            return bad("height", &side, self.height);
        }
        if !(self.hfov_deg > 1.0 && self.hfov_deg < 179.0) {
            return bad("hfov_deg", "(1, 179) degrees", self.hfov_deg);
        }
        if self.panorama_views == 0 || self.panorama_views > MAX_PANORAMA_VIEWS {
            return bad(
                "panorama_views",
                &format!("1..={MAX_PANORAMA_VIEWS}"),
                self.panorama_views,
            );
        }
        if !(self.grid_cell_m >= 0.02 && self.grid_cell_m <= 1.0) {
            return bad("grid_cell_m", "[0.02, 1] metres", self.grid_cell_m);
        }
        let frame = u64::from(self.width) * u64::from(self.height);
        if frame > MAX_FRAME_PIXELS {
            return Err(crate::CoreError::invalid_argument(format!(
                "agent.width × agent.height: at most {MAX_FRAME_PIXELS} pixels a frame, got \
                 {} × {} = {frame}",
                self.width, self.height
            )));
        }
        let panorama = frame * u64::from(self.panorama_views);
        if panorama > MAX_PANORAMA_PIXELS {
            return Err(crate::CoreError::invalid_argument(format!(
                "agent.width × agent.height × agent.panorama_views: at most \
                 {MAX_PANORAMA_PIXELS} pixels a panorama, got {} × {} × {} = {panorama}",
                self.width, self.height, self.panorama_views
            )));
        }
        Ok(())
    }
}

impl SceneSource {
    /// Checks the lengths of the source's texts (names and ids at most
    /// [`limits::MAX_ID_BYTES`](crate::limits::MAX_ID_BYTES) or
    /// [`MAX_LABEL_BYTES`](crate::limits::MAX_LABEL_BYTES), the house JSON at most
    /// [`MAX_HOUSE_JSON_BYTES`](crate::limits::MAX_HOUSE_JSON_BYTES)) and a generated house's
    /// room count (1 to [`MAX_GENERATED_ROOMS`]); the message starts with the field's path on
    /// the wire (`scene.house_json.json: ...`).
    pub fn validate(&self) -> Result<(), crate::CoreError> {
        use crate::limits::{
            MAX_HOUSE_JSON_BYTES, MAX_ID_BYTES, MAX_LABEL_BYTES, check_at_most, check_len,
        };
        match self {
            SceneSource::Generated {
                rooms, asset_split, ..
            } => {
                if let Some(rooms) = rooms {
                    if *rooms == 0 {
                        return Err(crate::CoreError::invalid_argument(
                            "scene.generated.rooms: must be at least 1, got 0",
                        ));
                    }
                    check_at_most(
                        "scene.generated.rooms",
                        u64::from(*rooms),
                        u64::from(MAX_GENERATED_ROOMS),
                    )?;
                }
                if let Some(split) = asset_split {
                    check_len("scene.generated.asset_split", split, MAX_LABEL_BYTES)?;
                }
            }
            SceneSource::HouseJson { name, json } => {
                check_len("scene.house_json.name", name, MAX_LABEL_BYTES)?;
                check_len("scene.house_json.json", json, MAX_HOUSE_JSON_BYTES)?;
            }
            SceneSource::Ithor { scene } => check_len("scene.ithor.scene", scene, MAX_LABEL_BYTES)?,
            SceneSource::Episode { split, episode_id } => {
                check_len("scene.episode.split", split, MAX_LABEL_BYTES)?;
                check_len("scene.episode.episode_id", episode_id, MAX_ID_BYTES)?;
            }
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

impl SessionSpec {
    /// Checks every field of the spec before any work is done: the scene source
    /// ([`SceneSource::validate`]), the agent settings and what they allocate
    /// ([`AgentConfig::validate`]) and that a start pose, if given, is finite. Whether the pose
    /// is navigable is the simulator's to say, once the house is built.
    pub fn validate(&self) -> Result<(), crate::CoreError> {
        self.scene.validate()?;
        self.agent.validate()?;
        if self.start_pose.as_ref().is_some_and(|p| !p.is_finite()) {
            return Err(crate::CoreError::invalid_argument(
                "start_pose: every field must be finite",
            ));
        }
        Ok(())
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorKind;

    #[test]
    fn the_defaults_and_a_config_at_both_pixel_caps_are_valid() {
        assert!(AgentConfig::default().validate().is_ok());
        // 1024 × 1024 is one frame at the cap; three of them fit the panorama cap.
        let frame_cap = AgentConfig {
            width: 1024,
            height: 1024,
            panorama_views: 3,
            ..AgentConfig::default()
        };
        assert!(frame_cap.validate().is_ok());
        // 12 views of 640 × 480 is the panorama cap exactly.
        let panorama_cap = AgentConfig {
            width: 640,
            height: 480,
            panorama_views: 12,
            ..AgentConfig::default()
        };
        assert!(panorama_cap.validate().is_ok());
        assert_eq!(640 * 480 * 12, MAX_PANORAMA_PIXELS);
    }

    #[test]
    fn oversized_images_and_panoramas_are_refused_naming_the_fields() {
        let huge = AgentConfig {
            width: 4096,
            height: 4096,
            panorama_views: 360,
            ..AgentConfig::default()
        };
        let e = huge.validate().unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument);
        assert!(
            e.message.starts_with("agent.width × agent.height:"),
            "{}",
            e.message
        );
        assert!(
            e.message.contains("4096 × 4096 = 16777216"),
            "{}",
            e.message
        );
        let wide = AgentConfig {
            width: 640,
            height: 480,
            panorama_views: 13,
            ..AgentConfig::default()
        };
        let e = wide.validate().unwrap_err();
        assert!(
            e.message
                .starts_with("agent.width × agent.height × agent.panorama_views: at most 3686400"),
            "{}",
            e.message
        );
        let e = AgentConfig {
            width: 4097,
            height: 1,
            ..AgentConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(
            e.message.starts_with("agent.width: must be in"),
            "{}",
            e.message
        );
        let e = AgentConfig {
            panorama_views: 0,
            ..AgentConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(
            e.message.starts_with("agent.panorama_views:"),
            "{}",
            e.message
        );
        let e = AgentConfig {
            radius_m: f64::NAN,
            ..AgentConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.message.starts_with("agent.radius_m:"), "{}", e.message);
    }

    #[test]
    fn scene_texts_and_rooms_are_bounded() {
        use crate::limits::{MAX_HOUSE_JSON_BYTES, MAX_ID_BYTES, MAX_LABEL_BYTES};
        let json = SceneSource::HouseJson {
            name: "h.json".into(),
            json: " ".repeat(MAX_HOUSE_JSON_BYTES + 1),
        };
        let e = json.validate().unwrap_err();
        assert!(
            e.message
                .starts_with("scene.house_json.json: at most 8388608 bytes"),
            "{}",
            e.message
        );
        let name = SceneSource::HouseJson {
            name: "n".repeat(MAX_LABEL_BYTES + 1),
            json: "{}".into(),
        };
        assert!(
            name.validate()
                .unwrap_err()
                .message
                .starts_with("scene.house_json.name:")
        );
        let episode = SceneSource::Episode {
            split: "val".into(),
            episode_id: "e".repeat(MAX_ID_BYTES + 1),
        };
        assert!(
            episode
                .validate()
                .unwrap_err()
                .message
                .starts_with("scene.episode.episode_id:")
        );
        let ithor = SceneSource::Ithor {
            scene: "F".repeat(MAX_LABEL_BYTES + 1),
        };
        assert!(
            ithor
                .validate()
                .unwrap_err()
                .message
                .starts_with("scene.ithor.scene:")
        );
        for rooms in [0, 11] {
            let generated = SceneSource::Generated {
                seed: 1,
                rooms: Some(rooms),
                asset_split: None,
            };
            let e = generated.validate().unwrap_err();
            assert!(
                e.message.starts_with("scene.generated.rooms:"),
                "{}",
                e.message
            );
        }
        let spec = SessionSpec {
            scene: SceneSource::Ithor {
                scene: "FloorPlan1".into(),
            },
            agent: AgentConfig::default(),
            start_pose: Some(crate::AgentPose::new(f64::INFINITY, 0.0, 0.0)),
            start_seed: 0,
        };
        assert!(
            spec.validate()
                .unwrap_err()
                .message
                .starts_with("start_pose:")
        );
    }
}
