//! The AI2-THOR house JSON schema (version 1.0.0), as ProcTHOR writes it and AI2-THOR loads it.
//!
//! Only the fields the simulator uses are typed; what the generator writes is a valid house for
//! AI2-THOR (`Controller(scene=house)`). Coordinates are world metres (y up, floor x–z).

use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// A point or vector in the world frame (metres) or, for hole polygons, in a wall's own frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vec3 {
    /// x, metres.
    pub x: f64,
    /// y (up), metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

impl Vec3 {
    /// The point (`x`, `y`, `z`).
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Vec3 { x, y, z }
    }
}

/// A material reference by name.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Material {
    /// Unity material name.
    pub name: String,
}

/// A whole house.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct House {
    /// Rooms with their floor polygons.
    pub rooms: Vec<Room>,
    /// Walls: vertical quads, one per room side segment.
    pub walls: Vec<Wall>,
    /// Doors and doorways cut into walls.
    #[serde(default)]
    pub doors: Vec<WallHoleObject>,
    /// Windows cut into walls.
    #[serde(default)]
    pub windows: Vec<WallHoleObject>,
    /// Top-level objects; small ones rest on them as `children`.
    #[serde(default)]
    pub objects: Vec<HouseObject>,
    /// Lighting and ceiling parameters (kept as given).
    #[serde(default, rename = "proceduralParameters")]
    pub procedural_parameters: serde_json::Value,
    /// Schema version, agent start pose and generator notes.
    #[serde(default)]
    pub metadata: serde_json::Value,
}

/// A room.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// Room id (`room|3`).
    pub id: String,
    /// `Kitchen`, `LivingRoom`, `Bedroom` or `Bathroom`.
    #[serde(rename = "roomType")]
    pub room_type: String,
    /// Floor polygon, world metres, y = 0.
    #[serde(rename = "floorPolygon")]
    pub floor_polygon: Vec<Vec3>,
    /// Floor material.
    #[serde(default, rename = "floorMaterial")]
    pub floor_material: Material,
    /// AI2-THOR's per-room children (unused, kept empty).
    #[serde(default)]
    pub children: Vec<serde_json::Value>,
    /// AI2-THOR's per-room ceilings (unused, kept empty).
    #[serde(default)]
    pub ceilings: Vec<serde_json::Value>,
}

/// A wall: a vertical quad whose polygon lists two bottom points then the two top points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Wall id (`wall|<room>|x0|z0|x1|z1`).
    pub id: String,
    /// The room the wall belongs to.
    #[serde(rename = "roomId")]
    pub room_id: String,
    /// Corner points, world metres.
    pub polygon: Vec<Vec3>,
    /// Wall material.
    #[serde(default)]
    pub material: Material,
}

/// A door, doorway or window: an asset filling a hole cut in a wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WallHoleObject {
    /// Id (`door|1|2`).
    pub id: String,
    /// Asset id (`Doorway_Double_6`).
    #[serde(rename = "assetId")]
    pub asset_id: String,
    /// Room on one side.
    pub room0: String,
    /// Room on the other side (the same room for exterior doors).
    pub room1: String,
    /// The wall of `room0` holding the hole; the hole polygon is in its frame.
    pub wall0: String,
    /// The matching wall of `room1` (or `wall|exterior|...`).
    pub wall1: String,
    /// Two corners (min, max) of the hole in the frame of `wall0`: x along the wall from its
    /// first point, y up, metres.
    #[serde(rename = "holePolygon")]
    pub hole_polygon: Vec<Vec3>,
    /// Position of the asset in the wall frame, metres.
    #[serde(default, rename = "assetPosition")]
    pub asset_position: Vec3,
    /// Whether the door can open (absent for doorways).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub openable: Option<bool>,
    /// How open the door is, 0 to 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub openness: Option<f64>,
}

/// An object placed in the house.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HouseObject {
    /// Object id; typed ids start with the object type (`Sofa|2|3`).
    pub id: String,
    /// ProcTHOR asset id; gives the object type and the bounding box.
    #[serde(rename = "assetId")]
    pub asset_id: String,
    /// Centre of the object's bounding box, world metres.
    pub position: Vec3,
    /// Rotation, degrees; only y (about +y) is used.
    pub rotation: Vec3,
    /// Whether physics leaves it in place.
    #[serde(default)]
    pub kinematic: bool,
    /// Small objects resting on this one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub children: Vec<HouseObject>,
    /// AI2-THOR layer name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
}

/// Why a house file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum HouseFileError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// The JSON is malformed or a field has the wrong shape.
    #[error("{path}{line}: {message}", line = line.map(|l| format!(", house on line {l}")).unwrap_or_default())]
    Json {
        /// The file.
        path: String,
        /// For `.jsonl.gz` collections, the line holding the house (1-based).
        line: Option<usize>,
        /// serde's message, naming the field path, line and column.
        message: String,
    },
}

/// Parses one house from JSON text; the error names `name`, the field and what was wrong.
pub fn parse_house(name: &str, json: &str) -> Result<House, HouseFileError> {
    let de = &mut serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize(de).map_err(|e| HouseFileError::Json {
        path: name.to_string(),
        line: None,
        message: format!("field `{}`: {}", e.path(), e.inner()),
    })
}

/// Reads a house file: a `.json` house, or a `.jsonl.gz` / `.jsonl` collection with one house a
/// line. Returns the houses in file order.
pub fn read_house_file(path: &Path) -> Result<Vec<House>, HouseFileError> {
    let shown = path.display().to_string();
    let io = |source| HouseFileError::Io {
        path: shown.clone(),
        source,
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let bytes = std::fs::read(path).map_err(io)?;
    let text = if name.ends_with(".gz") {
        let mut out = String::new();
        flate2::read::GzDecoder::new(bytes.as_slice())
            .read_to_string(&mut out)
            .map_err(io)?;
        out
    } else {
        String::from_utf8(bytes).map_err(|e| HouseFileError::Json {
            path: shown.clone(),
            line: None,
            message: format!("not UTF-8: {e}"),
        })?
    };
    if name.ends_with(".jsonl") || name.ends_with(".jsonl.gz") {
        let mut houses = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let house = parse_house(&shown, line).map_err(|e| match e {
                HouseFileError::Json { path, message, .. } => HouseFileError::Json {
                    path,
                    line: Some(i + 1),
                    message,
                },
                other => other,
            })?;
            houses.push(house);
        }
        Ok(houses)
    } else {
        Ok(vec![parse_house(&shown, &text)?])
    }
}
