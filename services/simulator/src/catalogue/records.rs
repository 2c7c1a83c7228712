//! The catalogue's records, as its files hold them: asset splits and room types by name,
//! assets, placement rules, receptacle statistics, wall holes and the iTHOR room layouts.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Which dataset split an asset belongs to (ProcTHOR's asset split, lowercase in files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AssetSplit {
    /// Training assets (`"train"`).
    Train,
    /// Validation assets (`"val"`).
    Val,
    /// Test assets (`"test"`).
    Test,
}

impl AssetSplit {
    /// All splits in declaration order.
    pub const ALL: [AssetSplit; 3] = [AssetSplit::Train, AssetSplit::Val, AssetSplit::Test];

    /// The lowercase name used in files and on the command line: `"train"`, `"val"`, `"test"`.
    pub fn as_str(self) -> &'static str {
        match self {
            AssetSplit::Train => "train",
            AssetSplit::Val => "val",
            AssetSplit::Test => "test",
        }
    }
}

impl fmt::Display for AssetSplit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for AssetSplit {
    type Err = ParseNameError;

    /// Parses `"train"`, `"val"` or `"test"` (exact, lowercase).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        AssetSplit::ALL
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| ParseNameError {
                kind: "asset split",
                value: s.to_owned(),
                expected: "train, val, test",
            })
    }
}

/// The room types of ProcTHOR houses and iTHOR scenes, named by AI2-THOR's `roomType` strings.
///
/// `RoomType as usize` indexes [`PlacementRule::room_weights`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum RoomType {
    /// `"Kitchen"` (iTHOR FloorPlan1–30).
    Kitchen,
    /// `"LivingRoom"` (iTHOR FloorPlan201–230).
    LivingRoom,
    /// `"Bedroom"` (iTHOR FloorPlan301–330).
    Bedroom,
    /// `"Bathroom"` (iTHOR FloorPlan401–430).
    Bathroom,
}

impl RoomType {
    /// All room types in declaration (and `room_weights` index) order.
    pub const ALL: [RoomType; 4] = [
        RoomType::Kitchen,
        RoomType::LivingRoom,
        RoomType::Bedroom,
        RoomType::Bathroom,
    ];

    /// The AI2-THOR `roomType` string: `"Kitchen"`, `"LivingRoom"`, `"Bedroom"`, `"Bathroom"`.
    pub fn as_str(self) -> &'static str {
        match self {
            RoomType::Kitchen => "Kitchen",
            RoomType::LivingRoom => "LivingRoom",
            RoomType::Bedroom => "Bedroom",
            RoomType::Bathroom => "Bathroom",
        }
    }
}

impl fmt::Display for RoomType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RoomType {
    type Err = ParseNameError;

    /// Parses the exact AI2-THOR `roomType` string (`"Kitchen"`, `"LivingRoom"`, ...).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RoomType::ALL
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| ParseNameError {
                kind: "room type",
                value: s.to_owned(),
                expected: "Kitchen, LivingRoom, Bedroom, Bathroom",
            })
    }
}

/// A name that is not one of an enum's known spellings ([`AssetSplit`], [`RoomType`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} {value:?} (expected one of: {expected})")]
pub struct ParseNameError {
    /// What was being parsed, e.g. `"room type"`.
    pub kind: &'static str,
    /// The rejected input.
    pub value: String,
    /// The accepted spellings, comma separated.
    pub expected: &'static str,
}

/// One ProcTHOR asset (a 3D model that can be placed in a house).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Asset {
    /// The AI2-THOR asset id, e.g. `"Alarm_Clock_1"`.
    pub id: String,
    /// The AI2-THOR object type, e.g. `"AlarmClock"`.
    pub object_type: String,
    /// Bounding-box extents `[x, y, z]` in metres, in the asset's own frame (before rotation;
    /// y up).
    pub size: [f64; 3],
    /// The asset's split; `None` for the assets ProcTHOR leaves unsplit (`"split": null` in the
    /// source), which ProcTHOR's generator makes available in every split (see
    /// [`Asset::in_split`]).
    pub split: Option<AssetSplit>,
}

impl Asset {
    /// Whether ProcTHOR's generator may use this asset when building a house of `split`: the
    /// asset's own split equals `split`, or the asset is unsplit (`split == None`), as in
    /// ProcTHOR's `assets["split"].isin([split, None])`.
    pub fn in_split(&self, split: AssetSplit) -> bool {
        self.split.is_none_or(|s| s == split)
    }
}

/// ProcTHOR's placement annotation for one object type (from `placement-annotations.json`;
/// nulls in the source are read as 0 / false, as ProcTHOR's `fillna` does).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementRule {
    /// Relative weight (0 = never; ProcTHOR uses 0–2) of spawning this type in each room type,
    /// indexed by `RoomType as usize` (Kitchen, LivingRoom, Bedroom, Bathroom). Stored in the
    /// file as an object keyed by room type name.
    #[serde(with = "room_weights_serde")]
    pub room_weights: [u32; 4],
    /// May stand in a room corner.
    pub in_corner: bool,
    /// May stand in the middle of a room (away from walls).
    pub in_middle: bool,
    /// May stand along a wall edge.
    pub on_edge: bool,
    /// Is placed on the floor (rather than on a receptacle).
    pub on_floor: bool,
    /// Is mounted on a wall.
    pub on_wall: bool,
    /// Can be picked up by the agent.
    pub pickupable: bool,
    /// Is kinematic (not moved by physics).
    pub kinematic: bool,
    /// Is part of the room structure (walls, floors, ...).
    pub structure: bool,
    /// Several instances may appear in one room.
    pub multiple_per_room: bool,
    /// How many instances of this type ProcTHOR's annotators counted across the iTHOR scenes.
    pub instances: u32,
}

impl PlacementRule {
    /// The spawn weight of this type in `room` (0 = never).
    pub fn room_weight(&self, room: RoomType) -> u32 {
        self.room_weights[room as usize]
    }
}

/// Serde representation of [`PlacementRule::room_weights`] as `{"Kitchen": k, ...}`.
mod room_weights_serde {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Weights {
        #[serde(rename = "Kitchen")]
        kitchen: u32,
        #[serde(rename = "LivingRoom")]
        living_room: u32,
        #[serde(rename = "Bedroom")]
        bedroom: u32,
        #[serde(rename = "Bathroom")]
        bathroom: u32,
    }

    pub fn serialize<S: Serializer>(w: &[u32; 4], s: S) -> Result<S::Ok, S::Error> {
        Weights {
            kitchen: w[0],
            living_room: w[1],
            bedroom: w[2],
            bathroom: w[3],
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[u32; 4], D::Error> {
        let w = Weights::deserialize(d)?;
        Ok([w.kitchen, w.living_room, w.bedroom, w.bathroom])
    }
}

/// One child object type observed inside/on a receptacle type in the iTHOR scenes.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceptacleChild {
    /// The child's AI2-THOR object type.
    pub object_type: String,
    /// How many times this child type was observed in the receptacle type.
    pub count: u32,
    /// Empirical probability of this child type given the receptacle type (count / total count
    /// for the receptacle, rounded to 4 decimals).
    pub p: f64,
}

/// Count and probability of one receptacle → child pair, as stored in `receptacles.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ReceptacleCount {
    pub(crate) count: u32,
    pub(crate) p: f64,
}

/// `receptacles.json`: receptacle type → child type → count and probability.
pub(crate) type ReceptaclesFile = BTreeMap<String, BTreeMap<String, ReceptacleCount>>;

/// The hole a door or window asset cuts into a wall: an axis-aligned box in metres in the hole
/// asset's own frame (x along the wall, y up, z through the wall). Width = `max[0] - min[0]`,
/// height = `max[1] - min[1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallHole {
    /// Minimum corner `[x, y, z]`, metres.
    pub min: [f64; 3],
    /// Maximum corner `[x, y, z]`, metres.
    pub max: [f64; 3],
    /// Offset `[x, y, z]` in metres of the asset's pivot relative to the hole box; ProcTHOR
    /// subtracts `offset.x` from the hole's x bounds and `offset.y` from its max y.
    pub offset: [f64; 3],
}

/// One object of an iTHOR scene (from ProcTHOR's `ai2thor-object-metadata.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IthorObject {
    /// The AI2-THOR object id, e.g. `"Apple|-01.65|+00.81|+00.07"`, unique within its scene.
    pub object_id: String,
    /// The AI2-THOR object type, e.g. `"Apple"`.
    pub object_type: String,
    /// The asset id, or `""` for scene-built parts without an asset (drawers, cabinets,
    /// counter tops, windows, ...).
    pub asset_id: String,
    /// Centre `[x, y, z]` of the world-axis-aligned bounding box, metres, AI2-THOR world frame.
    pub center: [f64; 3],
    /// Extents `[x, y, z]` of the world-axis-aligned bounding box, metres.
    pub size: [f64; 3],
    /// Rotation about the world y axis, degrees, normalised to `[0, 360)`.
    pub rotation_y_deg: f64,
    /// Object ids of the receptacles this object rests in/on (AI2-THOR `parentReceptacles`,
    /// source order; empty when none).
    pub parents: Vec<String>,
}

/// One iTHOR single-room scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IthorRoom {
    /// The AI2-THOR scene name, e.g. `"FloorPlan1"` (kitchens 1–30, living rooms 201–230,
    /// bedrooms 301–330, bathrooms 401–430).
    pub scene: String,
    /// The room's type.
    pub room_type: RoomType,
    /// Minimum `[x, z]` of the floor rectangle (the Floor object's world AABB), metres.
    pub floor_min: [f64; 2],
    /// Maximum `[x, z]` of the floor rectangle, metres.
    pub floor_max: [f64; 2],
    /// World y of the floor's top surface (top of the Floor object's AABB), metres.
    pub floor_y: f64,
    /// The scene's objects except the Floor itself, sorted by object id.
    pub objects: Vec<IthorObject>,
}
