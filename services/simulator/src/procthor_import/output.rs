//! The catalogue files as written: compact JSON, one record per line, and the README.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::catalogue::{ITHOR_ROOMS_FILE, IthorRoom};

use super::convert::invalid;
use super::{ImportError, ImportSummary};

fn encode<T: Serialize + ?Sized>(file: &str, value: &T) -> Result<String, ImportError> {
    serde_json::to_string(value).map_err(|source| ImportError::Encode {
        file: file.to_owned(),
        source,
    })
}

/// Joins `lines` into a JSON container: `open`, one line per item, `close`.
fn container(open: char, close: char, lines: &[String]) -> String {
    if lines.is_empty() {
        return format!("{open}{close}\n");
    }
    format!("{open}\n{}\n{close}\n", lines.join(",\n"))
}

/// `[` / one item per line / `]`.
pub(super) fn render_array<T: Serialize>(file: &str, items: &[T]) -> Result<String, ImportError> {
    let lines = items
        .iter()
        .map(|i| encode(file, i))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(container('[', ']', &lines))
}

/// `{` / one `"key":value` per line (key order) / `}`.
pub(super) fn render_map<V: Serialize>(
    file: &str,
    map: &BTreeMap<String, V>,
) -> Result<String, ImportError> {
    let lines = map
        .iter()
        .map(|(k, v)| Ok(format!("{}:{}", encode(file, k)?, encode(file, v)?)))
        .collect::<Result<Vec<_>, ImportError>>()?;
    Ok(container('{', '}', &lines))
}

/// Two-level map: `"outer":{` / one `"inner":value` per line / `}`.
pub(super) fn render_nested_map<V: Serialize>(
    file: &str,
    map: &BTreeMap<String, BTreeMap<String, V>>,
) -> Result<String, ImportError> {
    let lines = map
        .iter()
        .map(|(k, inner)| {
            let inner_lines = inner
                .iter()
                .map(|(ik, v)| Ok(format!("{}:{}", encode(file, ik)?, encode(file, v)?)))
                .collect::<Result<Vec<_>, ImportError>>()?;
            let body = container('{', '}', &inner_lines);
            Ok(format!("{}:{}", encode(file, k)?, body.trim_end()))
        })
        .collect::<Result<Vec<_>, ImportError>>()?;
    Ok(container('{', '}', &lines))
}

/// Rooms: one line with the room's fields opening its `objects` array, one object per line.
pub(super) fn render_rooms(rooms: &[IthorRoom]) -> Result<String, ImportError> {
    let file = ITHOR_ROOMS_FILE;
    let lines = rooms
        .iter()
        .map(|room| {
            let header = encode(
                file,
                &IthorRoom {
                    objects: Vec::new(),
                    ..room.clone()
                },
            )?;
            let head = header.strip_suffix("\"objects\":[]}").ok_or_else(|| {
                invalid(file, "room record does not end with its objects".to_owned())
            })?;
            let objects = render_array(file, &room.objects)?;
            Ok(format!("{head}\"objects\":{}}}", objects.trim_end()))
        })
        .collect::<Result<Vec<_>, ImportError>>()?;
    Ok(container('[', ']', &lines))
}

pub(super) fn render_readme(s: &ImportSummary) -> String {
    let v = &s.procthor_version;
    format!(
        "# ProcTHOR asset catalogue

Derived from the PyPI package `procthor` {v} (ProcTHOR, by the Allen Institute for AI),
licensed under the Apache License 2.0 — see `LICENSE` (copied verbatim from the package).
The files were trimmed and reformatted from the package's `procthor/databases/`; the data
itself is unchanged apart from rounding.

Do not edit by hand: regenerate with

    tpmddn data import-procthor <procthor-{v}-py3-none-any.whl | unpacked wheel | procthor/databases>

The output is byte-for-byte reproducible: keys and ids are sorted, every float is rounded to
4 decimals, and each file holds one record per line.

Units and frames: lengths in metres; positions in the AI2-THOR world frame (y up, x/z
horizontal); asset sizes and wall holes in the asset's own frame before rotation; angles in
degrees.

## Files

- `assets.json` — {assets} assets of {types} object types (from `asset-database.json`), an array
  sorted by `id`, one per line: `id` (AI2-THOR asset id), `object_type`, `size` ([x, y, z]
  bounding-box extents, metres), `split` (`\"train\"`, `\"val\"`, `\"test\"`, or `null` for the
  {unsplit} assets ProcTHOR leaves unsplit and uses in every split).
- `placement.json` — {placement} placement rules (from `placement-annotations.json`), an object
  keyed by object type, one per line: `room_weights` (spawn weight per room type `Kitchen`,
  `LivingRoom`, `Bedroom`, `Bathroom`; 0 = never), booleans `in_corner`, `in_middle`,
  `on_edge`, `on_floor`, `on_wall`, `pickupable`, `kinematic`, `structure`,
  `multiple_per_room`, and `instances` (count). Source nulls are written as 0 / false.
- `receptacles.json` — {receptacles} receptacle types with {pairs} child types (from
  `receptacles.json`): receptacle type → child type → `count` (observations) and `p`
  (probability of the child given the receptacle), one child per line.
- `wall_holes.json` — {holes} door and window assets (from `wall-holes.json`), keyed by asset id:
  `min`, `max` ([x, y, z] corners of the hole box, metres, asset frame; width = max.x − min.x)
  and `offset` ([x, y, z], metres, the asset pivot relative to the hole). `Doorframe_*` assets
  share the hole of the matching `Doorway_*` entry.
- `ithor_rooms.json` — the {rooms} iTHOR single-room scenes (from `ai2thor-object-metadata.json`;
  RoboTHOR scenes are omitted): `scene` (`FloorPlan1`–`30` kitchens, `201`–`230` living rooms,
  `301`–`330` bedrooms, `401`–`430` bathrooms, matched to the source's list order), `room_type`,
  `floor_min` / `floor_max` ([x, z] of the Floor object's axis-aligned bounding box, metres),
  `floor_y` (top of that box, metres), and `objects` ({objects} in all, the Floor excluded),
  sorted by `object_id`, one per line: `object_id`, `object_type`, `asset_id` (`\"\"` for
  scene-built parts such as drawers and cabinets), `center` and `size` ([x, y, z] of the
  world-axis-aligned bounding box, metres), `rotation_y_deg` (degrees in [0, 360)) and
  `parents` (object ids of the parent receptacles).
- `LICENSE` — the Apache-2.0 license of the `procthor` package.
",
        assets = s.assets,
        types = s.object_types,
        unsplit = s.unsplit_assets,
        placement = s.placement_types,
        receptacles = s.receptacle_types,
        pairs = s.receptacle_pairs,
        holes = s.wall_holes,
        rooms = s.ithor_rooms,
        objects = s.ithor_objects,
    )
}
