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

use std::collections::BTreeMap;

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use tpmddn_core::scene::MAX_GENERATED_ROOMS;

use crate::catalogue::{Asset, AssetSplit, Catalogue, RoomType};
use crate::house::{House, HouseObject, Material, Room, Vec3, Wall, WallHoleObject};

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

/// Target floor area range of a room type, square metres.
fn area_range(t: RoomType) -> (f64, f64) {
    match t {
        RoomType::Kitchen => (9.0, 16.0),
        RoomType::LivingRoom => (14.0, 28.0),
        RoomType::Bedroom => (10.0, 18.0),
        RoomType::Bathroom => (4.5, 8.0),
    }
}

fn room_types(k: u32, rng: &mut ChaCha8Rng) -> Vec<RoomType> {
    if k == 1 {
        return vec![
            *[
                RoomType::Kitchen,
                RoomType::LivingRoom,
                RoomType::Bedroom,
                RoomType::Bathroom,
            ]
            .choose(rng)
            .unwrap_or(&RoomType::LivingRoom),
        ];
    }
    let mut types = vec![RoomType::LivingRoom, RoomType::Kitchen];
    for i in 2..k {
        let t = if k >= 7 && i == 6 && rng.random_bool(0.5) {
            RoomType::LivingRoom
        } else if i % 2 == 0 {
            RoomType::Bedroom
        } else {
            RoomType::Bathroom
        };
        types.push(t);
    }
    types
}

/// Splits `rect` among `rooms` (index, area) by recursive guillotine cuts.
fn partition(
    rect: Rect,
    rooms: &[(usize, f64)],
    rng: &mut ChaCha8Rng,
    out: &mut Vec<(usize, Rect)>,
) {
    if rooms.len() == 1 {
        out.push((rooms[0].0, rect));
        return;
    }
    let total: f64 = rooms.iter().map(|r| r.1).sum();
    let mut best = 1;
    let mut best_err = f64::INFINITY;
    let mut acc = 0.0;
    for i in 1..rooms.len() {
        acc += rooms[i - 1].1;
        let err = (acc - total / 2.0).abs();
        if err < best_err {
            best_err = err;
            best = i;
        }
    }
    let (left, right) = rooms.split_at(best);
    let ratio = left.iter().map(|r| r.1).sum::<f64>() / total;
    let along_x = if (rect.w() - rect.d()).abs() < 0.5 {
        rng.random_bool(0.5)
    } else {
        rect.w() > rect.d()
    };
    let (a, b) = if along_x {
        let cut = r2(rect.x0 + rect.w() * ratio);
        (Rect { x1: cut, ..rect }, Rect { x0: cut, ..rect })
    } else {
        let cut = r2(rect.z0 + rect.d() * ratio);
        (Rect { z1: cut, ..rect }, Rect { z0: cut, ..rect })
    };
    partition(a, left, rng, out);
    partition(b, right, rng, out);
}

/// One straight piece of a room's boundary, from `a` to `b` (sorted: a < b along the axis).
#[derive(Debug, Clone)]
struct Piece {
    room: usize,
    a: [f64; 2],
    b: [f64; 2],
    /// The room across the piece, or None for an exterior wall.
    across: Option<usize>,
    /// Direction into `room` (unit, axis-aligned).
    inward: [f64; 2],
    wall_id: String,
}

impl Piece {
    fn len(&self) -> f64 {
        (self.b[0] - self.a[0]).abs() + (self.b[1] - self.a[1]).abs()
    }
    fn at(&self, s: f64) -> [f64; 2] {
        let l = self.len().max(1e-12);
        [
            self.a[0] + (self.b[0] - self.a[0]) * s / l,
            self.a[1] + (self.b[1] - self.a[1]) * s / l,
        ]
    }
}

fn room_id(i: usize) -> String {
    format!("room|{}", i + 2)
}

fn wall_id(room: Option<usize>, a: [f64; 2], b: [f64; 2]) -> String {
    let who = room
        .map(|r| (r + 2).to_string())
        .unwrap_or_else(|| "exterior".into());
    format!("wall|{who}|{:.2}|{:.2}|{:.2}|{:.2}", a[0], a[1], b[0], b[1])
}

fn boundary_pieces(rects: &[Rect]) -> Vec<Piece> {
    let mut pieces = Vec::new();
    for (i, r) in rects.iter().enumerate() {
        // (fixed coordinate, is the side along x, range lo, range hi, inward)
        let sides = [
            (r.z0, true, r.x0, r.x1, [0.0, 1.0]),
            (r.z1, true, r.x0, r.x1, [0.0, -1.0]),
            (r.x0, false, r.z0, r.z1, [1.0, 0.0]),
            (r.x1, false, r.z0, r.z1, [-1.0, 0.0]),
        ];
        for (fixed, along_x, lo, hi, inward) in sides {
            let mut cuts = vec![lo, hi];
            for (j, o) in rects.iter().enumerate() {
                if j == i {
                    continue;
                }
                for (px, pz) in [(o.x0, o.z0), (o.x0, o.z1), (o.x1, o.z0), (o.x1, o.z1)] {
                    let (f, t) = if along_x { (pz, px) } else { (px, pz) };
                    if (f - fixed).abs() < 1e-6 && t > lo + 1e-6 && t < hi - 1e-6 {
                        cuts.push(t);
                    }
                }
            }
            cuts.sort_by(f64::total_cmp);
            cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
            for w in cuts.windows(2) {
                let (a, b) = if along_x {
                    ([w[0], fixed], [w[1], fixed])
                } else {
                    ([fixed, w[0]], [fixed, w[1]])
                };
                let mid = [
                    (a[0] + b[0]) / 2.0 - inward[0] * 0.01,
                    (a[1] + b[1]) / 2.0 - inward[1] * 0.01,
                ];
                let across = rects.iter().enumerate().position(|(j, o)| {
                    j != i && mid[0] > o.x0 && mid[0] < o.x1 && mid[1] > o.z0 && mid[1] < o.z1
                });
                pieces.push(Piece {
                    room: i,
                    a,
                    b,
                    across,
                    inward,
                    wall_id: wall_id(Some(i), a, b),
                });
            }
        }
    }
    pieces
}

fn hole_assets<'a>(catalogue: &'a Catalogue, ids: Vec<&'a str>) -> Vec<(&'a str, f64, f64)> {
    ids.into_iter()
        .filter_map(|id| {
            catalogue
                .wall_hole(id)
                .map(|h| (id, h.max[0] - h.min[0], h.max[1] - h.min[1]))
        })
        .filter(|(_, w, h)| *w > 0.3 && *h > 0.2)
        .collect()
}

/// A footprint reserved in a room, with whether it must keep walking space around it.
#[derive(Debug, Clone, Copy)]
struct Placed {
    rect: Rect,
}

struct RoomPlan {
    rect: Rect,
    room_type: RoomType,
    /// Rectangles that must stay empty (door approaches).
    keep_clear: Vec<Rect>,
    /// Points just inside each door that must stay reachable.
    door_points: Vec<[f64; 2]>,
    placed: Vec<Placed>,
}

const CHECK_CELL: f64 = 0.1;
/// The radius of the disc that must fit where the room stays walkable: the agent's body.
const AGENT_RADIUS: f64 = tpmddn_core::body::AGENT_RADIUS_M;

impl RoomPlan {
    /// Whether, with `extra` added, the room stays one walkable region: every door point is
    /// free, and at least 97% of the cells where a 0.2 m disc fits lie next to a cell reached
    /// from the first door by a 0.26 m disc (4-connected). The wider disc keeps passages
    /// comfortably wider than the agent, whatever the alignment of the simulator's grid.
    fn stays_connected(&self, extra: &Rect) -> bool {
        let cols = (self.rect.w() / CHECK_CELL).floor() as usize;
        let rows = (self.rect.d() / CHECK_CELL).floor() as usize;
        if cols == 0 || rows == 0 {
            return false;
        }
        let clearance_at = |x: f64, z: f64| {
            let walls = (x - self.rect.x0)
                .min(self.rect.x1 - x)
                .min(z - self.rect.z0)
                .min(self.rect.z1 - z);
            self.placed
                .iter()
                .map(|p| p.rect.distance_to_point(x, z))
                .fold(walls.min(extra.distance_to_point(x, z)), f64::min)
        };
        let n = cols * rows;
        let mut loose = vec![false; n];
        let mut strict = vec![false; n];
        let mut total = 0usize;
        for r in 0..rows {
            for c in 0..cols {
                let x = self.rect.x0 + (c as f64 + 0.5) * CHECK_CELL;
                let z = self.rect.z0 + (r as f64 + 0.5) * CHECK_CELL;
                let clear = clearance_at(x, z);
                loose[r * cols + c] = clear >= AGENT_RADIUS;
                strict[r * cols + c] = clear >= AGENT_RADIUS + 0.06;
                total += usize::from(loose[r * cols + c]);
            }
        }
        let cell_of = |p: [f64; 2]| {
            let c = ((p[0] - self.rect.x0) / CHECK_CELL)
                .floor()
                .clamp(0.0, (cols - 1) as f64) as usize;
            let r = ((p[1] - self.rect.z0) / CHECK_CELL)
                .floor()
                .clamp(0.0, (rows - 1) as f64) as usize;
            r * cols + c
        };
        let seed = match self.door_points.first() {
            Some(p) => cell_of(*p),
            None => match strict.iter().position(|f| *f) {
                Some(i) => i,
                None => return false,
            },
        };
        if !strict[seed] {
            return false;
        }
        let mut seen = vec![false; n];
        let mut stack = vec![seed];
        seen[seed] = true;
        while let Some(i) = stack.pop() {
            let (c, r) = (i % cols, i / cols);
            let mut next = Vec::with_capacity(4);
            if c > 0 {
                next.push(i - 1);
            }
            if c + 1 < cols {
                next.push(i + 1);
            }
            if r > 0 {
                next.push(i - cols);
            }
            if r + 1 < rows {
                next.push(i + cols);
            }
            for j in next {
                if strict[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if !self.door_points.iter().all(|p| seen[cell_of(*p)]) {
            return false;
        }
        let near_seen = |i: usize| {
            let (c, r) = ((i % cols) as i64, (i / cols) as i64);
            (-1..=1).any(|dr| {
                (-1..=1).any(|dc| {
                    let (cc, rr) = (c + dc, r + dr);
                    cc >= 0
                        && rr >= 0
                        && cc < cols as i64
                        && rr < rows as i64
                        && seen[rr as usize * cols + cc as usize]
                })
            })
        };
        let reached = (0..n).filter(|&i| loose[i] && near_seen(i)).count();
        reached * 100 >= total * 97
    }

    fn fits(&self, rect: &Rect, gap: f64) -> bool {
        rect.inside(&self.rect, 1e-6)
            && self.placed.iter().all(|p| !p.rect.overlaps(rect, gap))
            && self.keep_clear.iter().all(|k| !k.overlaps(rect, 0.0))
    }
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

/// Types ProcTHOR's annotations leave off the floor that still stand on it in real homes.
const FLOOR_EXTRAS: [&str; 2] = ["Footstool", "Dumbbell"];

fn is_floor_type(catalogue: &Catalogue, t: &str) -> bool {
    catalogue.placement(t).is_some_and(|p| {
        !p.structure
            && !p.on_wall
            && (p.on_floor || (p.in_corner && !p.pickupable) || FLOOR_EXTRAS.contains(&t))
    })
}

/// Types every room of a type gets first, when it has assets and space.
fn anchors(t: RoomType) -> &'static [&'static str] {
    match t {
        RoomType::Kitchen => &["Fridge", "CounterTop", "DiningTable"],
        RoomType::LivingRoom => &["Sofa", "TVStand", "CoffeeTable"],
        RoomType::Bedroom => &["Bed", "Dresser"],
        RoomType::Bathroom => &["Toilet", "Sink"],
    }
}

fn pick_asset<'a>(
    catalogue: &'a Catalogue,
    t: &str,
    split: Option<AssetSplit>,
    room: &Rect,
    rng: &mut ChaCha8Rng,
) -> Option<&'a Asset> {
    let room_area = room.area();
    let fitting: Vec<&Asset> = catalogue
        .assets_of_type(t, split)
        .into_iter()
        .filter(|a| {
            let (w, d) = (a.size[0], a.size[2]);
            w * d <= room_area * 0.22
                && w.max(d) <= room.w().max(room.d()) - 0.5
                && w.min(d) <= room.w().min(room.d()) - 0.9
        })
        .collect();
    fitting.choose(rng).copied()
}

struct ObjectIds {
    next: BTreeMap<usize, u32>,
}

impl ObjectIds {
    fn take(&mut self, room: usize) -> u32 {
        let n = self.next.entry(room).or_insert(0);
        *n += 1;
        *n - 1
    }
}

/// Tries to place one floor object of `asset` in `plan`: against a wall (or in a corner) when
/// its annotations allow, else in the middle. Returns its centre and rotation.
fn place_floor_object(
    plan: &RoomPlan,
    asset: &Asset,
    edge: bool,
    corner: bool,
    middle: bool,
    rng: &mut ChaCha8Rng,
) -> Option<([f64; 2], f64, Rect)> {
    let r = plan.rect;
    for _ in 0..24 {
        let use_edge = (edge || corner) && (!middle || rng.random_bool(0.75));
        let (center, rot) = if use_edge {
            let side = rng.random_range(0..4u32);
            let rot = f64::from(side) * 90.0;
            // side 0: wall z0, faces +z; 1: wall x0, faces +x; 2: wall z1, faces -z; 3: wall x1.
            // The object's width runs along the wall and its depth away from it.
            let (along_len, depth) = (asset.size[0], asset.size[2]);
            let (lo, hi) = if side % 2 == 0 {
                (r.x0, r.x1)
            } else {
                (r.z0, r.z1)
            };
            let half = along_len / 2.0;
            if hi - lo < along_len + 0.02 {
                continue;
            }
            let t = if corner && (!edge || rng.random_bool(0.5)) {
                if rng.random_bool(0.5) {
                    lo + half + 0.01
                } else {
                    hi - half - 0.01
                }
            } else {
                rng.random_range((lo + half + 0.01)..=(hi - half - 0.01))
            };
            let off = depth / 2.0 + 0.01;
            let c = match side {
                0 => [t, r.z0 + off],
                1 => [r.x0 + off, t],
                2 => [t, r.z1 - off],
                _ => [r.x1 - off, t],
            };
            (c, rot)
        } else {
            let rot = f64::from(rng.random_range(0..4u32)) * 90.0;
            let fp = footprint([0.0, 0.0], asset.size, rot);
            let margin_x = fp.w() / 2.0 + 0.55;
            let margin_z = fp.d() / 2.0 + 0.55;
            if r.w() <= 2.0 * margin_x || r.d() <= 2.0 * margin_z {
                continue;
            }
            (
                [
                    uniform(rng, r.x0 + margin_x, r.x1 - margin_x),
                    uniform(rng, r.z0 + margin_z, r.z1 - margin_z),
                ],
                rot,
            )
        };
        let center = [r4(center[0]), r4(center[1])];
        let fp = footprint(center, asset.size, rot);
        let gap = if use_edge { 0.02 } else { 0.5 };
        if plan.fits(&fp, gap) && plan.stays_connected(&fp) {
            return Some((center, rot, fp));
        }
    }
    None
}

/// A receptacle about to receive small objects on its top.
struct Receptacle<'a> {
    object_type: &'a str,
    footprint: Rect,
    /// Height of its top surface, metres.
    top: f64,
    rotation_deg: f64,
    room_index: usize,
}

fn place_children(
    catalogue: &Catalogue,
    parent: &Receptacle<'_>,
    split: Option<AssetSplit>,
    ids: &mut ObjectIds,
    rng: &mut ChaCha8Rng,
) -> Vec<HouseObject> {
    let (parent_type, parent_fp, parent_top, parent_rot, room_index) = (
        parent.object_type,
        &parent.footprint,
        parent.top,
        parent.rotation_deg,
        parent.room_index,
    );
    let mut children = Vec::new();
    let mut used: Vec<Rect> = Vec::new();
    // A TV stand carries a television (ProcTHOR's TV-stand group), the largest that fits.
    if parent_type == "TVStand" {
        let tvs = catalogue.assets_of_type("Television", split);
        let fits = |a: &&Asset| {
            let fp = footprint([0.0, 0.0], a.size, parent_rot);
            fp.w() <= parent_fp.w() - 0.02 && fp.d() <= parent_fp.d() - 0.02
        };
        let fitting: Vec<&Asset> = tvs.into_iter().filter(fits).collect();
        if let Some(tv) = fitting.choose(rng) {
            let c = [
                r4((parent_fp.x0 + parent_fp.x1) / 2.0),
                r4((parent_fp.z0 + parent_fp.z1) / 2.0),
            ];
            used.push(footprint(c, tv.size, parent_rot));
            let k = ids.take(room_index);
            children.push(HouseObject {
                id: format!("Television|surface|{}|{}", room_index + 2, k),
                asset_id: tv.id.clone(),
                position: Vec3::new(c[0], r4(parent_top + tv.size[1] / 2.0), c[1]),
                rotation: Vec3::new(0.0, parent_rot, 0.0),
                kinematic: false,
                children: Vec::new(),
                layer: Some("Procedural0".into()),
            });
        }
    }
    let stats = catalogue.receptacle_children(parent_type);
    if stats.is_empty() {
        return children;
    }
    let capacity = ((parent_fp.area() / 0.12).floor() as u32).min(5);
    if capacity == 0 {
        return children;
    }
    let count = rng.random_range(0..=capacity);
    let total_p: f64 = stats.iter().map(|c| c.p).sum();
    for _ in 0..count {
        let mut pick = rng.random_range(0.0..total_p.max(1e-9));
        let Some(kind) = stats.iter().find(|c| {
            pick -= c.p;
            pick <= 0.0
        }) else {
            continue;
        };
        let assets = catalogue.assets_of_type(&kind.object_type, split);
        let Some(asset) = assets.choose(rng) else {
            continue;
        };
        let rot = parent_rot;
        let fp0 = footprint([0.0, 0.0], asset.size, rot);
        let inner = Rect {
            x0: parent_fp.x0 + 0.03,
            x1: parent_fp.x1 - 0.03,
            z0: parent_fp.z0 + 0.03,
            z1: parent_fp.z1 - 0.03,
        };
        if inner.w() <= fp0.w() || inner.d() <= fp0.d() {
            continue;
        }
        for _ in 0..8 {
            let c = [
                r4(uniform(
                    rng,
                    inner.x0 + fp0.w() / 2.0,
                    inner.x1 - fp0.w() / 2.0,
                )),
                r4(uniform(
                    rng,
                    inner.z0 + fp0.d() / 2.0,
                    inner.z1 - fp0.d() / 2.0,
                )),
            ];
            let fp = footprint(c, asset.size, rot);
            if used.iter().any(|u| u.overlaps(&fp, 0.02)) {
                continue;
            }
            used.push(fp);
            let k = ids.take(room_index);
            children.push(HouseObject {
                id: format!("{}|surface|{}|{}", kind.object_type, room_index + 2, k),
                asset_id: asset.id.clone(),
                position: Vec3::new(c[0], r4(parent_top + asset.size[1] / 2.0), c[1]),
                rotation: Vec3::new(0.0, rot, 0.0),
                kinematic: false,
                children: Vec::new(),
                layer: Some("Procedural0".into()),
            });
            break;
        }
    }
    children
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

    // Floor plan: retry the split until every room is at least 2.2 m (bathrooms 1.8 m) wide.
    let mut rects = Vec::new();
    for attempt in 0..40 {
        let mut rooms: Vec<(usize, f64)> = types
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let (lo, hi) = area_range(*t);
                (i, rng.random_range(lo..hi))
            })
            .collect();
        // Shuffle the order so the living room is not always in the same corner.
        for i in (1..rooms.len()).rev() {
            let j = rng.random_range(0..=i);
            rooms.swap(i, j);
        }
        let total: f64 = rooms.iter().map(|r| r.1).sum();
        let aspect = rng.random_range(1.0..1.6);
        let w = r2((total * aspect).sqrt());
        let d = r2(total / w);
        let mut out = Vec::new();
        partition(
            Rect {
                x0: 0.0,
                z0: 0.0,
                x1: w,
                z1: d,
            },
            &rooms,
            &mut rng,
            &mut out,
        );
        out.sort_by_key(|(i, _)| *i);
        let ok = out.iter().all(|(i, r)| {
            let min = if types[*i] == RoomType::Bathroom {
                1.8
            } else {
                2.2
            };
            r.w().min(r.d()) >= min - if attempt > 30 { 0.4 } else { 0.0 }
        });
        rects = out.into_iter().map(|(_, r)| r).collect();
        if ok {
            break;
        }
    }
    let wall_height = r2(rng.random_range(2.5..3.0));
    let pieces = boundary_pieces(&rects);

    // Doors: a spanning tree grown from the first living room (room 0), preferring not to pass
    // through bathrooms, then maybe one exterior door.
    let door_assets = hole_assets(catalogue, catalogue.door_asset_ids());
    let window_assets = hole_assets(catalogue, catalogue.window_asset_ids());
    let single_doors: Vec<(&str, f64, f64)> = door_assets
        .iter()
        .copied()
        .filter(|(id, w, _)| id.starts_with("Doorway") && !id.contains("Double") && *w <= 1.2)
        .collect();
    let n = rects.len();
    let mut in_tree = vec![false; n];
    in_tree[0] = true;
    let mut door_pieces: Vec<usize> = Vec::new();
    while in_tree.iter().any(|t| !t) {
        let mut best: Option<(f64, usize)> = None;
        for (pi, p) in pieces.iter().enumerate() {
            let Some(other) = p.across else { continue };
            if !in_tree[p.room] || in_tree[other] || p.len() < 1.5 {
                continue;
            }
            let mut cost = rng.random_range(0.0..1.0);
            if types[p.room] == RoomType::Bathroom {
                cost += 10.0;
            }
            if types[p.room] == RoomType::Bedroom {
                cost += 2.0;
            }
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, pi));
            }
        }
        match best {
            Some((_, pi)) => {
                if let Some(o) = pieces[pi].across {
                    in_tree[o] = true;
                }
                door_pieces.push(pi);
            }
            None => {
                // No wide enough shared wall: take the longest one to any room outside the tree.
                let fallback = pieces
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| {
                        p.across.is_some_and(|o| in_tree[p.room] && !in_tree[o]) && p.len() >= 1.0
                    })
                    .max_by(|a, b| a.1.len().total_cmp(&b.1.len()));
                match fallback {
                    Some((pi, p)) => {
                        if let Some(o) = p.across {
                            in_tree[o] = true;
                        }
                        door_pieces.push(pi);
                    }
                    None => break,
                }
            }
        }
    }
    let exterior_door = if rng.random_bool(0.5) {
        let candidates: Vec<usize> = pieces
            .iter()
            .enumerate()
            .filter(|(_, p)| p.across.is_none() && p.room == 0 && p.len() >= 1.6)
            .map(|(i, _)| i)
            .collect();
        candidates.choose(&mut rng).copied()
    } else {
        None
    };
    if let Some(e) = exterior_door {
        door_pieces.push(e);
    }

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
    let mut doors = Vec::new();
    // Openings already cut into each wall line, to keep windows and paintings off doors:
    // (the line's end points, s0, s1). Both rooms' pieces of a shared wall have the same ends.
    let mut taken: Vec<([f64; 4], f64, f64)> = Vec::new();
    let line = |p: &Piece| [p.a[0], p.a[1], p.b[0], p.b[1]];
    for &pi in &door_pieces {
        let p = &pieces[pi];
        let Some(&(asset_id, width, height)) = single_doors
            .iter()
            .filter(|(_, w, _)| *w <= p.len() - 0.4)
            .collect::<Vec<_>>()
            .choose(&mut rng)
            .copied()
            .or_else(|| {
                door_assets
                    .iter()
                    .filter(|(_, w, _)| *w <= p.len() - 0.2)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
            })
        else {
            continue;
        };
        let s0 = r4(rng.random_range(0.2..=(p.len() - width - 0.2).max(0.2)));
        let s1 = r4(s0 + width);
        taken.push((line(p), s0, s1));
        let (wall1, room1) = match p.across {
            Some(o) => {
                let twin = pieces
                    .iter()
                    .position(|q| q.room == o && (q.a == p.a && q.b == p.b));
                match twin {
                    Some(t) => (pieces[t].wall_id.clone(), room_id(o)),
                    // The neighbour's wall piece is cut differently; name its wall by our span.
                    None => (wall_id(Some(o), p.a, p.b), room_id(o)),
                }
            }
            None => (wall_id(None, p.a, p.b), room_id(p.room)),
        };
        let id = match p.across {
            Some(o) => format!("door|{}|{}", p.room + 2, o + 2),
            None => format!("door|{}|exterior", p.room + 2),
        };
        doors.push(WallHoleObject {
            id,
            asset_id: asset_id.to_string(),
            room0: room_id(p.room),
            room1,
            wall0: p.wall_id.clone(),
            wall1,
            hole_polygon: vec![Vec3::new(s0, 0.0, 0.0), Vec3::new(s1, r4(height), 0.0)],
            asset_position: Vec3::new(r4((s0 + s1) / 2.0), r4(height / 2.0), 0.0),
            openable: Some(false),
            openness: Some(0.0),
        });
        // Keep the approach clear on both sides and remember the points that must stay reachable.
        let a = p.at(s0 - 0.1);
        let b = p.at(s1 + 0.1);
        let mid = p.at((s0 + s1) / 2.0);
        let mut sides = vec![(p.room, p.inward)];
        if let Some(o) = p.across {
            sides.push((o, [-p.inward[0], -p.inward[1]]));
        }
        for (room, inward) in sides {
            let depth = 0.9;
            let c = [a[0] + inward[0] * depth, a[1] + inward[1] * depth];
            let d = [b[0], b[1]];
            plans[room].keep_clear.push(Rect {
                x0: c[0].min(d[0]),
                x1: c[0].max(d[0]),
                z0: c[1].min(d[1]),
                z1: c[1].max(d[1]),
            });
            plans[room]
                .door_points
                .push([mid[0] + inward[0] * 0.45, mid[1] + inward[1] * 0.45]);
        }
    }

    let mut windows = Vec::new();
    for p in &pieces {
        if p.across.is_some() || p.len() < 1.6 || !rng.random_bool(0.45) {
            continue;
        }
        let fitting: Vec<&(&str, f64, f64)> = window_assets
            .iter()
            .filter(|(_, w, h)| *w <= p.len() - 0.4 && 0.8 + h <= wall_height - 0.15)
            .collect();
        let Some(&&(asset_id, width, height)) = fitting.choose(&mut rng) else {
            continue;
        };
        let s0 = r4(rng.random_range(0.2..=(p.len() - width - 0.2).max(0.2)));
        let s1 = r4(s0 + width);
        if taken
            .iter()
            .any(|(q, a, b)| *q == line(p) && s0 < *b + 0.1 && *a < s1 + 0.1)
        {
            continue;
        }
        taken.push((line(p), s0, s1));
        let y0 = r4(uniform(&mut rng, 0.8, wall_height - 0.15 - height));
        windows.push(WallHoleObject {
            id: format!("window|{}|{}", p.room + 2, windows.len()),
            asset_id: asset_id.to_string(),
            room0: room_id(p.room),
            room1: room_id(p.room),
            wall0: p.wall_id.clone(),
            wall1: wall_id(None, p.a, p.b),
            hole_polygon: vec![Vec3::new(s0, y0, 0.0), Vec3::new(s1, r4(y0 + height), 0.0)],
            asset_position: Vec3::new(r4((s0 + s1) / 2.0), r4(y0 + height / 2.0), 0.0),
            openable: None,
            openness: None,
        });
    }

    // Objects, room by room: anchors first, then the room type's other floor types, largest first.
    let split = config.asset_split;
    let mut ids = ObjectIds {
        next: BTreeMap::new(),
    };
    let mut objects = Vec::new();
    for (ri, plan) in plans.iter_mut().enumerate() {
        let rt = plan.room_type;
        let mut wanted: Vec<(&str, bool)> = Vec::new();
        for a in anchors(rt) {
            if is_floor_type(catalogue, a) {
                wanted.push((a, true));
            }
        }
        for t in catalogue.object_types() {
            if !is_floor_type(catalogue, t) || anchors(rt).contains(&t.as_str()) {
                continue;
            }
            let Some(p) = catalogue.placement(t) else {
                continue;
            };
            let weight = p.room_weight(rt);
            let chance = match weight {
                0 => 0.0,
                1 => 0.3,
                _ => 0.75,
            };
            if chance > 0.0 && rng.random_bool(chance) {
                wanted.push((t, false));
                if p.multiple_per_room && rng.random_bool(0.3) {
                    wanted.push((t, false));
                }
            }
        }
        let mut budget = plan.rect.area() * 0.3;
        let mut chosen: Vec<(&str, &Asset)> = Vec::new();
        for (t, _) in &wanted {
            if let Some(a) = pick_asset(catalogue, t, split, &plan.rect, &mut rng) {
                chosen.push((t, a));
            }
        }
        // Anchors keep their place at the front; the rest go largest first.
        let n_anchor = wanted.iter().filter(|(_, a)| *a).count().min(chosen.len());
        chosen[n_anchor..]
            .sort_by(|a, b| (b.1.size[0] * b.1.size[2]).total_cmp(&(a.1.size[0] * a.1.size[2])));
        for (t, asset) in chosen {
            let area = asset.size[0] * asset.size[2];
            if area > budget {
                continue;
            }
            let Some(p) = catalogue.placement(t) else {
                continue;
            };
            let Some((center, rot, fp)) = place_floor_object(
                plan,
                asset,
                p.on_edge,
                p.in_corner,
                p.in_middle || (!p.on_edge && !p.in_corner),
                &mut rng,
            ) else {
                continue;
            };
            budget -= area;
            plan.placed.push(Placed { rect: fp });
            let k = ids.take(ri);
            let top = asset.size[1];
            let children = place_children(
                catalogue,
                &Receptacle {
                    object_type: t,
                    footprint: fp,
                    top,
                    rotation_deg: rot,
                    room_index: ri,
                },
                split,
                &mut ids,
                &mut rng,
            );
            objects.push(HouseObject {
                id: format!("{t}|{}|{k}", ri + 2),
                asset_id: asset.id.clone(),
                position: Vec3::new(center[0], r4(asset.size[1] / 2.0), center[1]),
                rotation: Vec3::new(0.0, rot, 0.0),
                kinematic: true,
                children,
                layer: Some("Procedural0".into()),
            });
        }
        // Wall fixtures away from doors and windows: paintings, a light switch, and the
        // bathroom's holders with their towels and paper.
        let fixtures: &[(&str, u32, f64, Option<&str>)] = match rt {
            RoomType::Bathroom => &[
                ("LightSwitch", 1, 1.25, None),
                ("ToiletPaperHanger", 1, 0.75, Some("ToiletPaper")),
                ("TowelHolder", 1, 1.2, Some("Towel")),
                ("HandTowelHolder", 1, 1.3, Some("HandTowel")),
            ],
            _ => &[("LightSwitch", 1, 1.25, None), ("Painting", 2, 1.6, None)],
        };
        for &(fixture, most, height, child_type) in fixtures {
            let assets = catalogue.assets_of_type(fixture, split);
            let count = if fixture == "Painting" {
                rng.random_range(0..=most)
            } else {
                most
            };
            for _ in 0..count {
                let Some(asset) = assets.choose(&mut rng) else {
                    break;
                };
                let own: Vec<&Piece> = pieces
                    .iter()
                    .filter(|q| q.room == ri && q.len() > asset.size[0] + 0.6)
                    .collect();
                let Some(&piece) = own.choose(&mut rng) else {
                    break;
                };
                let half = asset.size[0] / 2.0;
                let s = uniform(&mut rng, half + 0.3, piece.len() - half - 0.3);
                if taken.iter().any(|(q, a, b)| {
                    *q == line(piece) && s - half < *b + 0.1 && *a < s + half + 0.1
                }) {
                    continue;
                }
                let at = piece.at(s);
                let off = asset.size[2] / 2.0 + 0.01;
                let center = [
                    r4(at[0] + piece.inward[0] * off),
                    r4(at[1] + piece.inward[1] * off),
                ];
                // Fixtures stand out from the wall a little: they must not narrow a passage.
                let fp = footprint(
                    center,
                    asset.size,
                    if piece.inward[0] == 0.0 { 0.0 } else { 90.0 },
                );
                if !plan.stays_connected(&fp) {
                    continue;
                }
                taken.push((line(piece), s - half, s + half));
                plan.placed.push(Placed { rect: fp });
                // Face into the room: local +z along `inward`.
                let rot = match (piece.inward[0] as i64, piece.inward[1] as i64) {
                    (0, 1) => 0.0,
                    (1, 0) => 90.0,
                    (0, -1) => 180.0,
                    _ => 270.0,
                };
                let y = r4(height.max(asset.size[1] / 2.0 + 0.05));
                let mut children = Vec::new();
                if let Some(ct) = child_type
                    && let Some(ca) = catalogue.assets_of_type(ct, split).choose(&mut rng)
                {
                    let k = ids.take(ri);
                    children.push(HouseObject {
                        id: format!("{ct}|surface|{}|{k}", ri + 2),
                        asset_id: ca.id.clone(),
                        position: Vec3::new(
                            center[0],
                            r4(y - asset.size[1] / 2.0 + ca.size[1] / 2.0),
                            center[1],
                        ),
                        rotation: Vec3::new(0.0, rot, 0.0),
                        kinematic: false,
                        children: Vec::new(),
                        layer: Some("Procedural0".into()),
                    });
                }
                let k = ids.take(ri);
                objects.push(HouseObject {
                    id: format!("{fixture}|{}|{k}", ri + 2),
                    asset_id: asset.id.clone(),
                    position: Vec3::new(center[0], y, center[1]),
                    rotation: Vec3::new(0.0, rot, 0.0),
                    kinematic: true,
                    children,
                    layer: Some("Procedural0".into()),
                });
            }
        }
    }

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
