//! Objects, room by room: floor objects placed by ProcTHOR's placement annotations (room type
//! weights; against a wall, in a corner or in the middle) without overlapping each other, walls
//! or door approaches and without cutting the room in two, then wall fixtures.

use std::collections::BTreeMap;

use rand::Rng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;

use crate::catalogue::{Asset, AssetSplit, Catalogue, RoomType};
use crate::house::{HouseObject, Vec3};

use super::layout::{Piece, line};
use super::receptacles::{Receptacle, place_children};
use super::room_plan::{Placed, RoomPlan};
use super::{Rect, footprint, r4, uniform};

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

pub(super) struct ObjectIds {
    pub(super) next: BTreeMap<usize, u32>,
}

impl ObjectIds {
    pub(super) fn take(&mut self, room: usize) -> u32 {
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

/// The objects of every room: floor objects by the placement annotations (each with the small
/// objects on its top), then wall fixtures clear of the openings in `taken`.
pub(super) fn furnish(
    catalogue: &Catalogue,
    split: Option<AssetSplit>,
    plans: &mut [RoomPlan],
    pieces: &[Piece],
    taken: &mut Vec<([f64; 4], f64, f64)>,
    rng: &mut ChaCha8Rng,
) -> Vec<HouseObject> {
    // Objects, room by room: anchors first, then the room type's other floor types, largest first.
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
            if let Some(a) = pick_asset(catalogue, t, split, &plan.rect, rng) {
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
                rng,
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
                rng,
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
                let Some(asset) = assets.choose(rng) else {
                    break;
                };
                let own: Vec<&Piece> = pieces
                    .iter()
                    .filter(|q| q.room == ri && q.len() > asset.size[0] + 0.6)
                    .collect();
                let Some(&piece) = own.choose(rng) else {
                    break;
                };
                let half = asset.size[0] / 2.0;
                let s = uniform(rng, half + 0.3, piece.len() - half - 0.3);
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
                    && let Some(ca) = catalogue.assets_of_type(ct, split).choose(rng)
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
    objects
}
