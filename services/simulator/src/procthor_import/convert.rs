//! The source shapes (only the fields the catalogue keeps; everything else is skipped) and
//! their conversion to the catalogue's records: checked, sorted and rounded to 4 decimals.

use std::collections::{BTreeMap, BTreeSet};

use serde::Deserialize;

use crate::catalogue::{
    Asset, AssetSplit, IthorObject, IthorRoom, PlacementRule, ReceptacleCount, ReceptaclesFile,
    RoomType, WallHole,
};

use super::ImportError;

/// The iTHOR room lists of `ai2thor-object-metadata.json`: key, room type, first FloorPlan number.
const ITHOR_GROUPS: [(&str, RoomType, u32); 4] = [
    ("kitchens", RoomType::Kitchen, 1),
    ("living_rooms", RoomType::LivingRoom, 201),
    ("bedrooms", RoomType::Bedroom, 301),
    ("bathrooms", RoomType::Bathroom, 401),
];
/// Scenes per iTHOR room type; the FloorPlan naming is only known to hold for exactly this many.
const ITHOR_SCENES_PER_TYPE: usize = 30;
/// Largest magnitude accepted for any imported number (metres, degrees, probabilities).
const MAX_ABS_VALUE: f64 = 1.0e6;

#[derive(Deserialize)]
struct SrcXyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
pub(super) struct SrcAsset {
    asset_id: String,
    bounding_box: SrcXyz,
    object_type: String,
    split: Option<String>,
}

/// `placement-annotations.json`: column → object type → value (null allowed).
#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
pub(super) struct SrcPlacement {
    instances: BTreeMap<String, Option<u32>>,
    in_kitchens: BTreeMap<String, Option<u32>>,
    in_living_rooms: BTreeMap<String, Option<u32>>,
    in_bedrooms: BTreeMap<String, Option<u32>>,
    in_bathrooms: BTreeMap<String, Option<u32>>,
    in_corner: BTreeMap<String, Option<bool>>,
    in_middle: BTreeMap<String, Option<bool>>,
    on_edge: BTreeMap<String, Option<bool>>,
    on_floor: BTreeMap<String, Option<bool>>,
    on_wall: BTreeMap<String, Option<bool>>,
    is_pickupable: BTreeMap<String, Option<bool>>,
    is_kinematic: BTreeMap<String, Option<bool>>,
    is_structure: BTreeMap<String, Option<bool>>,
    multiple_per_room: BTreeMap<String, Option<bool>>,
}

#[derive(Deserialize)]
pub(super) struct SrcCountP {
    count: u32,
    p: f64,
}

#[derive(Deserialize)]
pub(super) struct SrcHole {
    min: SrcXyz,
    max: SrcXyz,
    offset: SrcXyz,
}

/// `ai2thor-object-metadata.json` (the `robothor` list is skipped).
#[derive(Deserialize)]
pub(super) struct SrcMetadata {
    kitchens: Vec<Vec<SrcObject>>,
    living_rooms: Vec<Vec<SrcObject>>,
    bedrooms: Vec<Vec<SrcObject>>,
    bathrooms: Vec<Vec<SrcObject>>,
}

impl SrcMetadata {
    fn take(&mut self, key: &str) -> Vec<Vec<SrcObject>> {
        std::mem::take(match key {
            "kitchens" => &mut self.kitchens,
            "living_rooms" => &mut self.living_rooms,
            "bedrooms" => &mut self.bedrooms,
            _ => &mut self.bathrooms,
        })
    }
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct SrcObject {
    object_id: String,
    object_type: String,
    #[serde(default)]
    asset_id: Option<String>,
    axis_aligned_bounding_box: SrcAabb,
    rotation: SrcXyz,
    #[serde(default)]
    parent_receptacles: Option<Vec<String>>,
}

#[derive(Deserialize)]
struct SrcAabb {
    center: SrcXyz,
    size: SrcXyz,
}

/// Rounds to 4 decimals; the result prints without float noise and never as `-0.0`.
fn round4(x: f64) -> f64 {
    let r = (x * 1.0e4).round() / 1.0e4;
    if r == 0.0 { 0.0 } else { r }
}

/// `x` rounded to 4 decimals, or an error naming `what` when it is not a plausible number.
fn num(x: f64, file: &str, what: impl FnOnce() -> String) -> Result<f64, ImportError> {
    if x.is_finite() && x.abs() <= MAX_ABS_VALUE {
        Ok(round4(x))
    } else {
        Err(ImportError::Invalid {
            file: file.to_owned(),
            what: format!("{}: value {x} out of range", what()),
        })
    }
}

fn xyz(v: &SrcXyz, file: &str, what: &dyn Fn() -> String) -> Result<[f64; 3], ImportError> {
    Ok([
        num(v.x, file, || format!("{}.x", what()))?,
        num(v.y, file, || format!("{}.y", what()))?,
        num(v.z, file, || format!("{}.z", what()))?,
    ])
}

pub(super) fn invalid(file: &str, what: String) -> ImportError {
    ImportError::Invalid {
        file: file.to_owned(),
        what,
    }
}

pub(super) fn convert_assets(
    src: BTreeMap<String, Vec<SrcAsset>>,
    file: &str,
) -> Result<Vec<Asset>, ImportError> {
    let mut out = Vec::new();
    for (group, assets) in src {
        for a in assets {
            if a.object_type != group {
                return Err(invalid(
                    file,
                    format!(
                        "asset {:?} has objectType {:?} but is listed under {group:?}",
                        a.asset_id, a.object_type
                    ),
                ));
            }
            let split =
                match a.split.as_deref() {
                    None => None,
                    Some(s) => Some(s.parse::<AssetSplit>().map_err(|e| {
                        invalid(file, format!("asset {:?}: split: {e}", a.asset_id))
                    })?),
                };
            let size = xyz(&a.bounding_box, file, &|| {
                format!("asset {:?} boundingBox", a.asset_id)
            })?;
            out.push(Asset {
                id: a.asset_id,
                object_type: a.object_type,
                size,
                split,
            });
        }
    }
    out.sort_by(|a, b| a.id.cmp(&b.id));
    if let Some(w) = out.windows(2).find(|w| w[0].id == w[1].id) {
        return Err(invalid(file, format!("duplicate assetId {:?}", w[0].id)));
    }
    Ok(out)
}

pub(super) fn convert_placement(
    src: SrcPlacement,
    file: &str,
) -> Result<BTreeMap<String, PlacementRule>, ImportError> {
    let weight_cols = [
        &src.in_kitchens,
        &src.in_living_rooms,
        &src.in_bedrooms,
        &src.in_bathrooms,
    ];
    let bool_cols = [
        &src.in_corner,
        &src.in_middle,
        &src.on_edge,
        &src.on_floor,
        &src.on_wall,
        &src.is_pickupable,
        &src.is_kinematic,
        &src.is_structure,
        &src.multiple_per_room,
    ];
    let types: BTreeSet<&String> = weight_cols
        .iter()
        .flat_map(|c| c.keys())
        .chain(bool_cols.iter().flat_map(|c| c.keys()))
        .chain(src.instances.keys())
        .collect();
    if types.is_empty() {
        return Err(invalid(file, "no object types".to_owned()));
    }
    // Missing entries and nulls read as 0 / false (ProcTHOR's `fillna(0)`).
    let int = |col: &BTreeMap<String, Option<u32>>, t: &str| col.get(t).copied().flatten();
    let flag = |i: usize, t: &str| bool_cols[i].get(t).copied().flatten().unwrap_or(false);
    let rules = types
        .into_iter()
        .map(|t| {
            let rule = PlacementRule {
                room_weights: weight_cols.map(|c| int(c, t).unwrap_or(0)),
                in_corner: flag(0, t),
                in_middle: flag(1, t),
                on_edge: flag(2, t),
                on_floor: flag(3, t),
                on_wall: flag(4, t),
                pickupable: flag(5, t),
                kinematic: flag(6, t),
                structure: flag(7, t),
                multiple_per_room: flag(8, t),
                instances: int(&src.instances, t).unwrap_or(0),
            };
            (t.clone(), rule)
        })
        .collect();
    Ok(rules)
}

pub(super) fn convert_receptacles(
    src: BTreeMap<String, BTreeMap<String, SrcCountP>>,
    file: &str,
) -> Result<ReceptaclesFile, ImportError> {
    src.into_iter()
        .map(|(receptacle, children)| {
            let children = children
                .into_iter()
                .map(|(child, c)| {
                    let p = num(c.p, file, || format!("{receptacle}.{child}.p"))?;
                    if !(0.0..=1.0).contains(&p) {
                        return Err(invalid(
                            file,
                            format!("{receptacle}.{child}.p = {p} is not a probability"),
                        ));
                    }
                    Ok((child, ReceptacleCount { count: c.count, p }))
                })
                .collect::<Result<BTreeMap<_, _>, _>>()?;
            Ok((receptacle, children))
        })
        .collect()
}

pub(super) fn convert_holes(
    src: BTreeMap<String, SrcHole>,
    file: &str,
) -> Result<BTreeMap<String, WallHole>, ImportError> {
    src.into_iter()
        .map(|(id, h)| {
            let hole = WallHole {
                min: xyz(&h.min, file, &|| format!("{id}.min"))?,
                max: xyz(&h.max, file, &|| format!("{id}.max"))?,
                offset: xyz(&h.offset, file, &|| format!("{id}.offset"))?,
            };
            if (0..3).any(|i| hole.max[i] < hole.min[i]) {
                return Err(invalid(file, format!("{id}: max < min")));
            }
            Ok((id, hole))
        })
        .collect()
}

pub(super) fn convert_rooms(
    mut src: SrcMetadata,
    file: &str,
) -> Result<Vec<IthorRoom>, ImportError> {
    let mut rooms = Vec::new();
    for (key, room_type, first) in ITHOR_GROUPS {
        let scenes = src.take(key);
        if scenes.len() != ITHOR_SCENES_PER_TYPE {
            return Err(invalid(
                file,
                format!(
                    "{key}: expected {ITHOR_SCENES_PER_TYPE} scenes (FloorPlan{first}..), found {}",
                    scenes.len()
                ),
            ));
        }
        for (number, objects) in (first..).zip(scenes) {
            rooms.push(convert_room(
                format!("FloorPlan{number}"),
                room_type,
                objects,
                file,
            )?);
        }
    }
    Ok(rooms)
}

fn convert_room(
    scene: String,
    room_type: RoomType,
    objects: Vec<SrcObject>,
    file: &str,
) -> Result<IthorRoom, ImportError> {
    let (floors, objects): (Vec<SrcObject>, Vec<SrcObject>) =
        objects.into_iter().partition(|o| o.object_type == "Floor");
    let [floor] = <[SrcObject; 1]>::try_from(floors).map_err(|f| {
        invalid(
            file,
            format!(
                "{scene}: expected exactly one Floor object, found {}",
                f.len()
            ),
        )
    })?;
    let what = |part: &str| format!("{scene} Floor axisAlignedBoundingBox.{part}");
    let s = xyz(&floor.axis_aligned_bounding_box.size, file, &|| {
        what("size")
    })?;
    let b = &floor.axis_aligned_bounding_box;
    let floor_min = [
        num(b.center.x - b.size.x / 2.0, file, || what("min x"))?,
        num(b.center.z - b.size.z / 2.0, file, || what("min z"))?,
    ];
    let floor_max = [
        num(b.center.x + b.size.x / 2.0, file, || what("max x"))?,
        num(b.center.z + b.size.z / 2.0, file, || what("max z"))?,
    ];
    let floor_y = num(b.center.y + b.size.y / 2.0, file, || what("top y"))?;
    if s[0] <= 0.0 || s[2] <= 0.0 {
        return Err(invalid(
            file,
            format!("{scene}: Floor has an empty footprint"),
        ));
    }

    let mut out = objects
        .into_iter()
        .map(|o| {
            let label = |part: &str| format!("{scene} {} {part}", o.object_id);
            let aabb = &o.axis_aligned_bounding_box;
            let rotation = num(o.rotation.y, file, || label("rotation.y"))?;
            let mut rotation_y_deg = round4(rotation.rem_euclid(360.0));
            if rotation_y_deg >= 360.0 {
                rotation_y_deg = 0.0;
            }
            Ok(IthorObject {
                center: xyz(&aabb.center, file, &|| {
                    label("axisAlignedBoundingBox.center")
                })?,
                size: xyz(&aabb.size, file, &|| label("axisAlignedBoundingBox.size"))?,
                rotation_y_deg,
                object_id: o.object_id,
                object_type: o.object_type,
                asset_id: o.asset_id.unwrap_or_default(),
                parents: o.parent_receptacles.unwrap_or_default(),
            })
        })
        .collect::<Result<Vec<_>, ImportError>>()?;
    out.sort_by(|a, b| a.object_id.cmp(&b.object_id));
    if let Some(w) = out.windows(2).find(|w| w[0].object_id == w[1].object_id) {
        return Err(invalid(
            file,
            format!("{scene}: duplicate objectId {:?}", w[0].object_id),
        ));
    }
    Ok(IthorRoom {
        scene,
        room_type,
        floor_min,
        floor_max,
        floor_y,
        objects: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round4_has_no_noise() {
        assert_eq!(round4(-0.0).to_string(), "0");
        assert_eq!(serde_json::to_string(&round4(-0.00001)).unwrap(), "0.0");
        assert_eq!(serde_json::to_string(&round4(0.1 + 0.2)).unwrap(), "0.3");
        assert_eq!(
            serde_json::to_string(&round4(0.15864983201026917)).unwrap(),
            "0.1586"
        );
        assert_eq!(serde_json::to_string(&round4(-2.37225)).unwrap(), "-2.3723");
        // Every 4-decimal value in a broad range prints with at most 4 decimals.
        for n in -200_000i32..200_000 {
            let s = serde_json::to_string(&round4(f64::from(n) * 1.7e-4)).unwrap();
            let decimals = s.split_once('.').map_or(0, |(_, d)| d.len());
            assert!(decimals <= 4 && !s.contains('e'), "{s}");
        }
    }
}
