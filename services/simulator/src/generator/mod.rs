//! A seeded ProcTHOR-style house generator.
//!
//! 1 to 10 rectangular rooms of the four AI2-THOR room types from a recursive split of the house
//! rectangle; walls split where neighbours meet; a door on every edge of a spanning tree of the
//! room adjacency graph (so every room is reachable), an optional exterior door and windows;
//! floor objects placed by ProcTHOR's placement annotations (room type weights; against a wall,
//! in a corner or in the middle) without overlapping each other, walls or door approaches and
//! without cutting a room in two; small objects on receptacles by ProcTHOR's receptacle
//! statistics; assets drawn from one asset split. The output is AI2-THOR house JSON.
//!
//! Frames and units: world metres, y up, floor x–z; rotations about +y in degrees (Unity's
//! sense: an object at rotation θ has its front, local +z, along (sin θ, cos θ)).
//!
//! The steps, each in its module: `layout` (room types, the floor plan, wall pieces), `doors`
//! (doors on a spanning tree, windows), `room_plan` (a room's free space and whether it stays
//! one walkable region), `objects` (floor objects and wall fixtures, room by room) and
//! `receptacles` (small objects on receptacles).

mod doors;
mod layout;
mod objects;
mod receptacles;
mod room_plan;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use tpmddn_core::scene::MAX_GENERATED_ROOMS;

use crate::catalogue::{AssetSplit, Catalogue, RoomType};
use crate::house::{House, Material, Room, Vec3, Wall};

use doors::{cut_doors, cut_windows, door_tree, hole_assets};
use layout::{boundary_pieces, floor_plan, room_id, room_types};
use objects::furnish;
use room_plan::RoomPlan;

/// Version of the generator; part of every house id so a changed generator never reuses ids.
pub const GENERATOR_VERSION: u32 = 1;

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GeneratorConfig {
    /// Number of rooms, 1 to 10; drawn from the seed when absent.
    pub rooms: Option<u32>,
    /// The asset split to draw assets from; every split when absent.
    pub asset_split: Option<AssetSplit>,
}

/// Why no house was generated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GeneratorError {
    /// The configuration is out of range.
    #[error("invalid generator setting: {0}")]
    InvalidConfig(String),
}

/// The id of the house made from `seed` and `config`: `procthor-gen-v<version>-s<seed>-r<rooms>-<split>`.
pub fn house_id(seed: u64, config: &GeneratorConfig) -> String {
    let rooms = config
        .rooms
        .map(|r| r.to_string())
        .unwrap_or_else(|| "any".into());
    let split = config
        .asset_split
        .map(|s| s.to_string())
        .unwrap_or_else(|| "all".into());
    format!("procthor-gen-v{GENERATOR_VERSION}-s{seed}-r{rooms}-{split}")
}

/// An axis-aligned rectangle on the floor: x in [x0, x1], z in [z0, z1], metres.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rect {
    x0: f64,
    z0: f64,
    x1: f64,
    z1: f64,
}

impl Rect {
    fn w(&self) -> f64 {
        self.x1 - self.x0
    }
    fn d(&self) -> f64 {
        self.z1 - self.z0
    }
    fn area(&self) -> f64 {
        self.w() * self.d()
    }
    fn overlaps(&self, o: &Rect, gap: f64) -> bool {
        self.x0 < o.x1 + gap && o.x0 < self.x1 + gap && self.z0 < o.z1 + gap && o.z0 < self.z1 + gap
    }
    fn inside(&self, o: &Rect, eps: f64) -> bool {
        self.x0 >= o.x0 - eps
            && self.x1 <= o.x1 + eps
            && self.z0 >= o.z0 - eps
            && self.z1 <= o.z1 + eps
    }
    fn distance_to_point(&self, x: f64, z: f64) -> f64 {
        let dx = (self.x0 - x).max(0.0).max(x - self.x1);
        let dz = (self.z0 - z).max(0.0).max(z - self.z1);
        (dx * dx + dz * dz).sqrt()
    }
}

/// A uniform draw from [lo, hi); `lo` when the interval is empty or inverted.
fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    if hi - lo > 1e-9 {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}

fn r2(v: f64) -> f64 {
    let r = (v * 100.0).round() / 100.0;
    if r == 0.0 { 0.0 } else { r }
}

fn r4(v: f64) -> f64 {
    let r = (v * 10_000.0).round() / 10_000.0;
    if r == 0.0 { 0.0 } else { r }
}

fn footprint(center: [f64; 2], size: [f64; 3], rotation_deg: f64) -> Rect {
    let quarter = ((rotation_deg / 90.0).round() as i64).rem_euclid(2) == 1;
    let (w, d) = if quarter {
        (size[2], size[0])
    } else {
        (size[0], size[2])
    };
    Rect {
        x0: center[0] - w / 2.0,
        x1: center[0] + w / 2.0,
        z0: center[1] - d / 2.0,
        z1: center[1] + d / 2.0,
    }
}

/// Generates the house for `seed` and `config` from `catalogue`. The same inputs give the same
/// house, byte for byte once serialized.
pub fn generate_house(
    seed: u64,
    config: &GeneratorConfig,
    catalogue: &Catalogue,
) -> Result<House, GeneratorError> {
    if let Some(k) = config.rooms
        && !(1..=MAX_GENERATED_ROOMS).contains(&k)
    {
        return Err(GeneratorError::InvalidConfig(format!(
            "rooms must be 1 to {MAX_GENERATED_ROOMS}, got {k}"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (u64::from(GENERATOR_VERSION) << 56));
    let k = config
        .rooms
        .unwrap_or_else(|| rng.random_range(1..=MAX_GENERATED_ROOMS));
    let types = room_types(k, &mut rng);

    let rects = floor_plan(&types, &mut rng);
    let wall_height = r2(rng.random_range(2.5..3.0));
    let pieces = boundary_pieces(&rects);

    let door_assets = hole_assets(catalogue, catalogue.door_asset_ids());
    let window_assets = hole_assets(catalogue, catalogue.window_asset_ids());
    let door_pieces = door_tree(&rects, &types, &pieces, &mut rng);

    let mut plans: Vec<RoomPlan> = rects
        .iter()
        .zip(&types)
        .map(|(r, t)| RoomPlan {
            rect: *r,
            room_type: *t,
            keep_clear: Vec::new(),
            door_points: Vec::new(),
            placed: Vec::new(),
        })
        .collect();
    // Openings already cut into each wall line, to keep windows and paintings off doors:
    // (the line's end points, s0, s1). Both rooms' pieces of a shared wall have the same ends.
    let mut taken: Vec<([f64; 4], f64, f64)> = Vec::new();
    let doors = cut_doors(
        &door_assets,
        &pieces,
        &door_pieces,
        &mut plans,
        &mut taken,
        &mut rng,
    );
    let windows = cut_windows(&window_assets, &pieces, wall_height, &mut taken, &mut rng);

    let split = config.asset_split;
    let objects = furnish(catalogue, split, &mut plans, &pieces, &mut taken, &mut rng);

    let rooms: Vec<Room> = rects
        .iter()
        .zip(&types)
        .enumerate()
        .map(|(i, (r, t))| Room {
            id: room_id(i),
            room_type: t.to_string(),
            floor_polygon: vec![
                Vec3::new(r.x0, 0.0, r.z0),
                Vec3::new(r.x0, 0.0, r.z1),
                Vec3::new(r.x1, 0.0, r.z1),
                Vec3::new(r.x1, 0.0, r.z0),
            ],
            floor_material: Material {
                name: floor_material(*t).into(),
            },
            children: Vec::new(),
            ceilings: Vec::new(),
        })
        .collect();
    let walls: Vec<Wall> = pieces
        .iter()
        .map(|p| Wall {
            id: p.wall_id.clone(),
            room_id: room_id(p.room),
            polygon: vec![
                Vec3::new(p.a[0], 0.0, p.a[1]),
                Vec3::new(p.b[0], 0.0, p.b[1]),
                Vec3::new(p.a[0], wall_height, p.a[1]),
                Vec3::new(p.b[0], wall_height, p.b[1]),
            ],
            material: Material {
                name: "PureWhite".into(),
            },
        })
        .collect();
    let start = plans
        .first()
        .and_then(|p| p.door_points.first().copied())
        .unwrap_or([
            rects[0].x0 + rects[0].w() / 2.0,
            rects[0].z0 + rects[0].d() / 2.0,
        ]);
    let white = json!({"r": 1.0, "g": 1.0, "b": 1.0});
    let total_w = rects.iter().map(|r| r.x1).fold(0.0, f64::max);
    let total_d = rects.iter().map(|r| r.z1).fold(0.0, f64::max);
    Ok(House {
        rooms,
        walls,
        doors,
        windows,
        objects,
        procedural_parameters: json!({
            "ceilingColor": white,
            "ceilingMaterial": {"name": "PureWhite", "color": white},
            "floorColliderThickness": 1.0,
            "lights": [{
                "id": "DirectionalLight",
                "indirectMultiplier": 1.0,
                "intensity": 1,
                "position": {"x": r4(total_w / 2.0), "y": r4(wall_height - 0.2), "z": r4(total_d / 2.0)},
                "rgb": white,
                "rotation": {"x": 66, "y": 75, "z": 0},
                "shadow": {"type": "Soft", "strength": 1, "normalBias": 0, "bias": 0, "nearPlane": 0.2, "resolution": "FromQualitySettings"},
                "type": "directional"
            }],
            "receptacleHeight": 0.7,
            "reflections": [],
            "skyboxId": "SkyOakland"
        }),
        metadata: json!({
            "agent": {
                "horizon": 30,
                "position": {"x": r4(start[0]), "y": 0.95, "z": r4(start[1])},
                "rotation": {"x": 0, "y": 0, "z": 0},
                "standing": true
            },
            "roomSpecId": format!("tpmddn-{k}-rooms"),
            "schema": "1.0.0",
            "warnings": {},
            "generator": {
                "name": "tpmddn",
                "version": GENERATOR_VERSION,
                "seed": seed,
                "rooms": k,
                "assetSplit": split.map(|s| s.to_string()),
            }
        }),
    })
}

fn floor_material(t: RoomType) -> &'static str {
    match t {
        RoomType::Kitchen => "WhiteWoodClean",
        RoomType::LivingRoom => "OrangeWood",
        RoomType::Bedroom => "BedroomFloor1",
        RoomType::Bathroom => "CeramicTiles3",
    }
}

/// Serializes a house the way every command writes it: pretty JSON with a final newline.
pub fn house_to_json(house: &House) -> String {
    let mut s = serde_json::to_string_pretty(house).unwrap_or_default();
    s.push('\n');
    s
}
