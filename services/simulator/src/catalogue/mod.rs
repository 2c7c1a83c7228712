//! The ProcTHOR asset catalogue: asset sizes and splits, placement rules, receptacle statistics,
//! door/window wall holes and the 120 iTHOR room layouts.
//!
//! The data lives in the repository under `data/procthor/` (produced from the ProcTHOR wheel by
//! `tpmddn data import-procthor <wheel-or-dir>`, see [`crate::procthor_import`]) and is compiled
//! into the binary; [`Catalogue::embedded`] parses it once. [`Catalogue::from_dir`] reads the same
//! files from another directory.
//!
//! Frames and units: all lengths are metres. Positions are in the AI2-THOR world frame (y up,
//! x/z horizontal, left-handed, as in AI2-THOR and ProcTHOR house files); asset sizes and wall
//! holes are in the asset's own frame before any rotation; angles are degrees.
//!
//! The records themselves (assets, placement rules, receptacle statistics, wall holes, iTHOR
//! rooms, and the names of splits and room types) are defined in `records` and re-exported here.

mod records;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde::Deserialize;

pub use records::{
    Asset, AssetSplit, IthorObject, IthorRoom, ParseNameError, PlacementRule, ReceptacleChild,
    RoomType, WallHole,
};
pub(crate) use records::{ReceptacleCount, ReceptaclesFile};

/// File name of the asset list inside the catalogue directory.
pub(crate) const ASSETS_FILE: &str = "assets.json";
/// File name of the per-object-type placement rules.
pub(crate) const PLACEMENT_FILE: &str = "placement.json";
/// File name of the receptacle → child statistics.
pub(crate) const RECEPTACLES_FILE: &str = "receptacles.json";
/// File name of the door/window wall holes.
pub(crate) const WALL_HOLES_FILE: &str = "wall_holes.json";
/// File name of the iTHOR room layouts.
pub(crate) const ITHOR_ROOMS_FILE: &str = "ithor_rooms.json";

/// A catalogue file that could not be read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum CatalogueError {
    /// The file could not be read.
    #[error("cannot read catalogue file {path}: {source}")]
    Io {
        /// The file's path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the expected shape.
    #[error("catalogue file {file} is malformed: {source}")]
    Json {
        /// The file (path or name).
        file: String,
        /// The parse error, with line and column.
        source: serde_json::Error,
    },
    /// The file parsed but its content is inconsistent (e.g. duplicate ids).
    #[error("catalogue file {file}: {what}")]
    Invalid {
        /// The file (path or name).
        file: String,
        /// What is wrong.
        what: String,
    },
}

/// The parsed ProcTHOR catalogue with lookup indices. See the module docs for frames and units.
#[derive(Debug, Clone, PartialEq)]
pub struct Catalogue {
    /// All assets sorted by id.
    assets: Vec<Asset>,
    /// Asset id → index into `assets`.
    by_id: HashMap<String, usize>,
    /// ASCII-lowercased asset id → index into `assets` (first id in sort order wins).
    by_lower_id: HashMap<String, usize>,
    /// Object type → indices into `assets`, in id order.
    by_type: HashMap<String, Vec<usize>>,
    /// Distinct object types of the assets, sorted.
    object_types: Vec<String>,
    /// Object type → placement rule.
    placement: HashMap<String, PlacementRule>,
    /// Receptacle type → children sorted by type.
    receptacles: HashMap<String, Vec<ReceptacleChild>>,
    /// Hole asset id → wall hole.
    wall_holes: BTreeMap<String, WallHole>,
    /// iTHOR rooms in scene-number order.
    ithor_rooms: Vec<IthorRoom>,
    /// Scene name → index into `ithor_rooms`.
    ithor_by_scene: HashMap<String, usize>,
}

/// Door hole ids start with one of these prefixes (ProcTHOR: `Doorway_*`, `Doorway_Double_*`;
/// `Doorframe_*` are the leafless frames of the same doorways).
const DOOR_PREFIXES: [&str; 2] = ["Doorway", "Doorframe"];
/// Window hole ids start with this prefix (`Window_Bay_*`, `Window_Fixed_*`, ...).
const WINDOW_PREFIX: &str = "Window";

impl Catalogue {
    /// The catalogue committed in the repository (`data/procthor/`), compiled into the binary
    /// and parsed on first use.
    ///
    /// # Panics
    /// If the embedded data does not parse — a build-data bug (re-run
    /// `tpmddn data import-procthor`).
    pub fn embedded() -> &'static Catalogue {
        static EMBEDDED: OnceLock<Catalogue> = OnceLock::new();
        EMBEDDED.get_or_init(|| {
            let parsed = Catalogue::from_sources(
                include_str!("../../../../data/procthor/assets.json"),
                include_str!("../../../../data/procthor/placement.json"),
                include_str!("../../../../data/procthor/receptacles.json"),
                include_str!("../../../../data/procthor/wall_holes.json"),
                include_str!("../../../../data/procthor/ithor_rooms.json"),
                |name| format!("data/procthor/{name} (embedded)"),
            );
            match parsed {
                Ok(c) => c,
                Err(e) => panic!(
                    "embedded ProcTHOR catalogue is corrupt (re-run `tpmddn data import-procthor`): {e}"
                ),
            }
        })
    }

    /// Reads the catalogue files (`assets.json`, `placement.json`, `receptacles.json`,
    /// `wall_holes.json`, `ithor_rooms.json`) from `dir`, as written by
    /// [`crate::procthor_import::import_procthor`].
    pub fn from_dir(dir: &Path) -> Result<Catalogue, CatalogueError> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|source| CatalogueError::Io { path, source })
        };
        Catalogue::from_sources(
            &read(ASSETS_FILE)?,
            &read(PLACEMENT_FILE)?,
            &read(RECEPTACLES_FILE)?,
            &read(WALL_HOLES_FILE)?,
            &read(ITHOR_ROOMS_FILE)?,
            |name| dir.join(name).display().to_string(),
        )
    }

    /// Parses the five catalogue files' contents; `label` names a file in error messages.
    fn from_sources(
        assets: &str,
        placement: &str,
        receptacles: &str,
        wall_holes: &str,
        ithor_rooms: &str,
        label: impl Fn(&str) -> String,
    ) -> Result<Catalogue, CatalogueError> {
        fn parse<'a, T: Deserialize<'a>>(
            text: &'a str,
            file: impl FnOnce() -> String,
        ) -> Result<T, CatalogueError> {
            serde_json::from_str(text).map_err(|source| CatalogueError::Json {
                file: file(),
                source,
            })
        }
        let invalid = |name: &str, what: String| CatalogueError::Invalid {
            file: label(name),
            what,
        };

        let mut assets: Vec<Asset> = parse(assets, || label(ASSETS_FILE))?;
        let placement: BTreeMap<String, PlacementRule> =
            parse(placement, || label(PLACEMENT_FILE))?;
        let receptacles: ReceptaclesFile = parse(receptacles, || label(RECEPTACLES_FILE))?;
        let wall_holes: BTreeMap<String, WallHole> = parse(wall_holes, || label(WALL_HOLES_FILE))?;
        let mut ithor_rooms: Vec<IthorRoom> = parse(ithor_rooms, || label(ITHOR_ROOMS_FILE))?;

        assets.sort_by(|a, b| a.id.cmp(&b.id));
        let mut by_id = HashMap::with_capacity(assets.len());
        let mut by_lower_id = HashMap::with_capacity(assets.len());
        let mut by_type: HashMap<String, Vec<usize>> = HashMap::new();
        for (i, asset) in assets.iter().enumerate() {
            if by_id.insert(asset.id.clone(), i).is_some() {
                return Err(invalid(
                    ASSETS_FILE,
                    format!("duplicate asset id {:?}", asset.id),
                ));
            }
            by_lower_id
                .entry(asset.id.to_ascii_lowercase())
                .or_insert(i);
            by_type
                .entry(asset.object_type.clone())
                .or_default()
                .push(i);
        }
        let mut object_types: Vec<String> = by_type.keys().cloned().collect();
        object_types.sort();

        let receptacles = receptacles
            .into_iter()
            .map(|(receptacle, children)| {
                let children = children
                    .into_iter()
                    .map(|(object_type, c)| ReceptacleChild {
                        object_type,
                        count: c.count,
                        p: c.p,
                    })
                    .collect();
                (receptacle, children)
            })
            .collect();

        ithor_rooms.sort_by_key(|r| (scene_number(&r.scene), r.scene.clone()));
        let mut ithor_by_scene = HashMap::with_capacity(ithor_rooms.len());
        for (i, room) in ithor_rooms.iter().enumerate() {
            if ithor_by_scene.insert(room.scene.clone(), i).is_some() {
                return Err(invalid(
                    ITHOR_ROOMS_FILE,
                    format!("duplicate scene {:?}", room.scene),
                ));
            }
        }

        Ok(Catalogue {
            assets,
            by_id,
            by_lower_id,
            by_type,
            object_types,
            placement: placement.into_iter().collect(),
            receptacles,
            wall_holes,
            ithor_rooms,
            ithor_by_scene,
        })
    }

    /// All assets, sorted by id.
    pub fn assets(&self) -> &[Asset] {
        &self.assets
    }

    /// The asset with id `asset_id`: exact match first, then an ASCII-case-insensitive match.
    pub fn asset(&self, asset_id: &str) -> Option<&Asset> {
        self.by_id
            .get(asset_id)
            .or_else(|| self.by_lower_id.get(&asset_id.to_ascii_lowercase()))
            .map(|&i| &self.assets[i])
    }

    /// The assets of `object_type` (exact type name), sorted by id. With `Some(split)`, only the
    /// assets usable in that split ([`Asset::in_split`]: the split itself or unsplit assets).
    pub fn assets_of_type(&self, object_type: &str, split: Option<AssetSplit>) -> Vec<&Asset> {
        self.by_type
            .get(object_type)
            .map(|ids| {
                ids.iter()
                    .map(|&i| &self.assets[i])
                    .filter(|a| split.is_none_or(|s| a.in_split(s)))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The distinct object types of the assets, sorted.
    pub fn object_types(&self) -> &[String] {
        &self.object_types
    }

    /// The placement rule of `object_type` (exact type name), if annotated.
    pub fn placement(&self, object_type: &str) -> Option<&PlacementRule> {
        self.placement.get(object_type)
    }

    /// The child types observed in/on `receptacle_type`, sorted by type; empty when the type is
    /// not a receptacle.
    pub fn receptacle_children(&self, receptacle_type: &str) -> &[ReceptacleChild] {
        self.receptacles
            .get(receptacle_type)
            .map_or(&[], |c| c.as_slice())
    }

    /// The wall hole of door/window asset `asset_id`: exact match, then ASCII-case-insensitive,
    /// then — for `Doorframe*` ids, which have no entry of their own — the hole of the matching
    /// `Doorway*` asset (same frame; this is what ProcTHOR's `doors.py` does).
    pub fn wall_hole(&self, asset_id: &str) -> Option<&WallHole> {
        if let Some(h) = self.wall_holes.get(asset_id) {
            return Some(h);
        }
        let lookup_ci = |id: &str| {
            self.wall_holes
                .iter()
                .find(|(k, _)| k.eq_ignore_ascii_case(id))
                .map(|(_, h)| h)
        };
        if let Some(h) = lookup_ci(asset_id) {
            return Some(h);
        }
        let prefix = "doorframe";
        if asset_id.len() >= prefix.len()
            && asset_id.is_char_boundary(prefix.len())
            && asset_id[..prefix.len()].eq_ignore_ascii_case(prefix)
        {
            return lookup_ci(&format!("Doorway{}", &asset_id[prefix.len()..]));
        }
        None
    }

    /// Door asset ids usable with [`Catalogue::wall_hole`], sorted: the wall-hole ids starting
    /// with `Doorway` or `Doorframe` (this data: `Doorway_1`–`_10`, `Doorway_Double_1`–`_10`)
    /// plus the asset ids starting with `Doorframe` whose `Doorway` counterpart has a hole
    /// (`Doorframe_1`–`_10`, `Doorframe_Double_1`–`_10`).
    pub fn door_asset_ids(&self) -> Vec<&str> {
        let is_door = |id: &str| DOOR_PREFIXES.iter().any(|p| id.starts_with(p));
        let mut ids: Vec<&str> = self
            .wall_holes
            .keys()
            .map(String::as_str)
            .filter(|id| is_door(id))
            .chain(
                self.assets
                    .iter()
                    .map(|a| a.id.as_str())
                    .filter(|id| id.starts_with("Doorframe") && self.wall_hole(id).is_some()),
            )
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// Window asset ids (wall-hole ids starting with `Window`), sorted.
    pub fn window_asset_ids(&self) -> Vec<&str> {
        self.wall_holes
            .keys()
            .map(String::as_str)
            .filter(|id| id.starts_with(WINDOW_PREFIX))
            .collect()
    }

    /// The 120 iTHOR rooms in scene-number order (FloorPlan1–30, 201–230, 301–330, 401–430).
    pub fn ithor_rooms(&self) -> &[IthorRoom] {
        &self.ithor_rooms
    }

    /// The iTHOR room named `scene` (e.g. `"FloorPlan201"`), if present.
    pub fn ithor_room(&self, scene: &str) -> Option<&IthorRoom> {
        self.ithor_by_scene
            .get(scene)
            .map(|&i| &self.ithor_rooms[i])
    }
}

/// The number in `FloorPlanN`, or `u32::MAX` for other names (sorted last, then by name).
fn scene_number(scene: &str) -> u32 {
    scene
        .strip_prefix("FloorPlan")
        .and_then(|n| n.parse().ok())
        .unwrap_or(u32::MAX)
}

/// The repository's `data/procthor/`, found from this crate's manifest dir or from this
/// source file's path (for builds that include the file from elsewhere).
#[cfg(test)]
pub(crate) fn repo_data_dir() -> Option<PathBuf> {
    let from_manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/procthor");
    let from_source = Path::new(file!())
        .parent()
        .map(|src| src.join("../../../../data/procthor"));
    std::iter::once(from_manifest)
        .chain(from_source)
        .find(|d| d.join(ASSETS_FILE).is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_parses_with_expected_counts() {
        let c = Catalogue::embedded();
        assert_eq!(c.object_types().len(), 109);
        assert_eq!(c.assets().len(), 1653);
        assert!(c.object_types().windows(2).all(|w| w[0] < w[1]));
        assert!(c.assets().windows(2).all(|w| w[0].id < w[1].id));
        // Every type has a placement rule.
        for t in c.object_types() {
            assert!(c.placement(t).is_some(), "no placement rule for {t}");
        }
    }

    #[test]
    fn splits_are_known_or_unsplit() {
        let c = Catalogue::embedded();
        let mut counts = [0usize; 4];
        for a in c.assets() {
            match a.split {
                Some(AssetSplit::Train) => counts[0] += 1,
                Some(AssetSplit::Val) => counts[1] += 1,
                Some(AssetSplit::Test) => counts[2] += 1,
                None => counts[3] += 1,
            }
        }
        // The source (asset-database.json) has 108 assets with "split": null.
        assert_eq!(counts, [1014, 249, 282, 108]);
        for s in AssetSplit::ALL {
            assert_eq!(s.to_string().parse::<AssetSplit>(), Ok(s));
        }
        assert!("Train".parse::<AssetSplit>().is_err());
    }

    #[test]
    fn known_asset_matches_source() {
        let c = Catalogue::embedded();
        let a = c.asset("Alarm_Clock_1").unwrap();
        assert_eq!(a.object_type, "AlarmClock");
        assert_eq!(a.size, [0.1586, 0.2174, 0.0859]);
        assert_eq!(a.split, Some(AssetSplit::Test));
        // Case-insensitive fallback.
        assert_eq!(
            c.asset("alarm_clock_1").map(|a| a.id.as_str()),
            Some("Alarm_Clock_1")
        );
        assert!(c.asset("No_Such_Asset").is_none());
        let clocks = c.assets_of_type("AlarmClock", None);
        assert!(clocks.windows(2).all(|w| w[0].id < w[1].id));
        assert!(clocks.iter().any(|a| a.id == "Alarm_Clock_1"));
        let train = c.assets_of_type("AlarmClock", Some(AssetSplit::Train));
        assert!(train.iter().all(|a| a.in_split(AssetSplit::Train)));
        assert!(train.len() < clocks.len());
        assert!(c.assets_of_type("NoSuchType", None).is_empty());
    }

    #[test]
    fn placement_and_receptacles() {
        let c = Catalogue::embedded();
        let clock = c.placement("AlarmClock").unwrap();
        assert_eq!(clock.room_weight(RoomType::Bedroom), 2);
        assert_eq!(clock.room_weight(RoomType::Kitchen), 0);
        assert!(clock.pickupable);
        assert_eq!(clock.instances, 31);
        let chair = c.receptacle_children("ArmChair");
        assert!(!chair.is_empty());
        assert!(
            chair
                .windows(2)
                .all(|w| w[0].object_type < w[1].object_type)
        );
        let book = chair.iter().find(|ch| ch.object_type == "Book").unwrap();
        assert_eq!((book.count, book.p), (13, 0.0915));
        assert!(c.receptacle_children("Apple").is_empty());
        for r in RoomType::ALL {
            assert_eq!(r.to_string().parse::<RoomType>(), Ok(r));
        }
    }

    #[test]
    fn doors_and_windows() {
        let c = Catalogue::embedded();
        let doors = c.door_asset_ids();
        assert_eq!(doors.len(), 40);
        assert!(doors.contains(&"Doorway_1") && doors.contains(&"Doorframe_Double_5"));
        for id in &doors {
            assert!(c.wall_hole(id).is_some(), "{id}");
            assert!(c.asset(id).is_some(), "{id}");
        }
        let windows = c.window_asset_ids();
        assert_eq!(windows.len(), 21);
        let h = c.wall_hole("Doorway_1").unwrap();
        assert!(h.max[0] - h.min[0] > 0.9 && h.max[1] - h.min[1] > 2.0);
        assert_eq!(c.wall_hole("Doorframe_1"), c.wall_hole("Doorway_1"));
        assert!(c.wall_hole("Alarm_Clock_1").is_none());
    }

    #[test]
    fn ithor_rooms_are_complete() {
        let c = Catalogue::embedded();
        let rooms = c.ithor_rooms();
        assert_eq!(rooms.len(), 120);
        for (i, t) in RoomType::ALL.into_iter().enumerate() {
            let of_type: Vec<_> = rooms.iter().filter(|r| r.room_type == t).collect();
            assert_eq!(of_type.len(), 30, "{t}");
            for (j, r) in of_type.iter().enumerate() {
                let expected = if i == 0 { j + 1 } else { i * 100 + 100 + j + 1 };
                assert_eq!(r.scene, format!("FloorPlan{expected}"));
            }
        }
        for r in rooms {
            assert!(r.floor_min[0] < r.floor_max[0] && r.floor_min[1] < r.floor_max[1]);
            assert!(!r.objects.is_empty());
            assert!(r.objects.iter().all(|o| o.object_type != "Floor"));
            assert!(
                r.objects
                    .windows(2)
                    .all(|w| w[0].object_id < w[1].object_id)
            );
            assert!(
                r.objects
                    .iter()
                    .all(|o| (0.0..360.0).contains(&o.rotation_y_deg))
            );
            assert_eq!(c.ithor_room(&r.scene).map(|x| &x.scene), Some(&r.scene));
        }
        let k1 = c.ithor_room("FloorPlan1").unwrap();
        assert_eq!(k1.room_type, RoomType::Kitchen);
    }

    #[test]
    fn from_dir_matches_embedded() {
        let Some(data) = repo_data_dir() else {
            println!("skipping: data/procthor not found");
            return;
        };
        let c = Catalogue::from_dir(&data).unwrap();
        assert_eq!(&c, Catalogue::embedded());
    }

    #[test]
    fn from_dir_reports_missing_and_bad_files() {
        let tmp = tempfile::tempdir().unwrap();
        let err = Catalogue::from_dir(tmp.path()).unwrap_err();
        assert!(matches!(err, CatalogueError::Io { .. }), "{err}");
        for (name, text) in [
            (ASSETS_FILE, "[]"),
            (PLACEMENT_FILE, "{}"),
            (RECEPTACLES_FILE, "{}"),
            (WALL_HOLES_FILE, "{}"),
            (ITHOR_ROOMS_FILE, "[]"),
        ] {
            std::fs::write(tmp.path().join(name), text).unwrap();
        }
        let empty = Catalogue::from_dir(tmp.path()).unwrap();
        assert!(empty.assets().is_empty() && empty.door_asset_ids().is_empty());
        std::fs::write(
            tmp.path().join(ASSETS_FILE),
            r#"[{"id":"A","object_type":"T","size":[1,2,3],"split":"nope"}]"#,
        )
        .unwrap();
        let err = Catalogue::from_dir(tmp.path()).unwrap_err();
        assert!(matches!(err, CatalogueError::Json { .. }), "{err}");
        std::fs::write(
            tmp.path().join(ASSETS_FILE),
            r#"[{"id":"A","object_type":"T","size":[1,2,3],"split":null},
                {"id":"A","object_type":"T","size":[1,2,3],"split":"val"}]"#,
        )
        .unwrap();
        let err = Catalogue::from_dir(tmp.path()).unwrap_err();
        assert!(matches!(err, CatalogueError::Invalid { .. }), "{err}");
    }
}
