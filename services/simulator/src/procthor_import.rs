//! Imports the ProcTHOR asset databases (PyPI package `procthor`, Apache-2.0, Allen Institute
//! for AI) into the trimmed, reproducible catalogue files under `data/procthor/` that
//! [`crate::catalogue`] reads.
//!
//! The source is the wheel (`procthor-<version>-py3-none-any.whl`), the unpacked wheel (or a
//! `site-packages` directory holding `procthor/` and `procthor-<version>.dist-info/`), or the
//! `procthor/databases` directory itself. The output is byte-for-byte reproducible: maps and
//! lists are sorted, floats are rounded to 4 decimals, and every file has one record per line.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::catalogue::{
    ASSETS_FILE, Asset, AssetSplit, ITHOR_ROOMS_FILE, IthorObject, IthorRoom, PLACEMENT_FILE,
    PlacementRule, RECEPTACLES_FILE, ReceptacleCount, ReceptaclesFile, RoomType, WALL_HOLES_FILE,
    WallHole,
};

/// Path of the databases inside the wheel / unpacked wheel.
const DATABASES_DIR: &str = "procthor/databases";
const SRC_ASSETS: &str = "asset-database.json";
const SRC_PLACEMENT: &str = "placement-annotations.json";
const SRC_RECEPTACLES: &str = "receptacles.json";
const SRC_WALL_HOLES: &str = "wall-holes.json";
const SRC_METADATA: &str = "ai2thor-object-metadata.json";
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

/// What an import produced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImportSummary {
    /// The ProcTHOR package version, from the `.dist-info` directory name (e.g. `0.0.1.dev2`).
    pub procthor_version: String,
    /// Number of assets written to `assets.json`.
    pub assets: usize,
    /// Of those, assets with no split (`"split": null`).
    pub unsplit_assets: usize,
    /// Number of distinct asset object types.
    pub object_types: usize,
    /// Number of object types with a placement rule.
    pub placement_types: usize,
    /// Number of receptacle types.
    pub receptacle_types: usize,
    /// Number of receptacle → child type pairs.
    pub receptacle_pairs: usize,
    /// Number of wall holes (doors and windows).
    pub wall_holes: usize,
    /// Number of iTHOR rooms.
    pub ithor_rooms: usize,
    /// Number of iTHOR objects over all rooms (Floor objects excluded).
    pub ithor_objects: usize,
    /// Each written file's name and size in bytes, in writing order.
    pub files: Vec<(String, u64)>,
}

impl fmt::Display for ImportSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "ProcTHOR {} catalogue:", self.procthor_version)?;
        writeln!(
            f,
            "  {} assets ({} unsplit) of {} object types",
            self.assets, self.unsplit_assets, self.object_types
        )?;
        writeln!(f, "  {} placement rules", self.placement_types)?;
        writeln!(
            f,
            "  {} receptacle types, {} receptacle/child pairs",
            self.receptacle_types, self.receptacle_pairs
        )?;
        writeln!(f, "  {} wall holes", self.wall_holes)?;
        write!(
            f,
            "  {} iTHOR rooms with {} objects",
            self.ithor_rooms, self.ithor_objects
        )?;
        for (name, bytes) in &self.files {
            write!(f, "\n  {name}: {bytes} bytes")?;
        }
        Ok(())
    }
}

/// Why an import failed. `file` fields name the source file (as a path inside the wheel or
/// source directory) or the output file.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// `source` is neither a wheel nor a directory holding the ProcTHOR databases.
    #[error(
        "{path}: not a ProcTHOR source (expected a .whl file, a directory containing \
         procthor/databases/, or the procthor/databases directory itself)"
    )]
    NotASource {
        /// The given source path.
        path: PathBuf,
    },
    /// A source file or directory could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// What was being read.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The wheel is not a readable zip archive.
    #[error("cannot read wheel {path}: {source}")]
    Zip {
        /// The wheel's path.
        path: PathBuf,
        /// The zip error.
        source: zip::result::ZipError,
    },
    /// A required file is missing from the source.
    #[error("{file} is missing from {origin}")]
    MissingFile {
        /// The missing file.
        file: String,
        /// The wheel or directory searched.
        origin: PathBuf,
    },
    /// A source file is not valid JSON or not of the expected shape.
    #[error("{file}: bad JSON or unexpected shape: {source}")]
    Json {
        /// The source file.
        file: String,
        /// The parse error, with line and column.
        source: serde_json::Error,
    },
    /// A source file parsed but holds unexpected content.
    #[error("{file}: {what}")]
    Invalid {
        /// The source file.
        file: String,
        /// What is wrong.
        what: String,
    },
    /// An output record could not be encoded (should not happen).
    #[error("cannot encode {file}: {source}")]
    Encode {
        /// The output file.
        file: String,
        /// The serialisation error.
        source: serde_json::Error,
    },
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The output path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Reads the ProcTHOR databases from `source` (the `.whl`, the unpacked wheel root, or the
/// `procthor/databases` directory) and writes the catalogue files into `out_dir` (created if
/// needed): `assets.json`, `placement.json`, `receptacles.json`, `wall_holes.json`,
/// `ithor_rooms.json`, `LICENSE` (the package's license, verbatim) and `README.md`.
///
/// Everything is parsed and rendered before the first file is written, so a bad source leaves
/// `out_dir` untouched.
pub fn import_procthor(source: &Path, out_dir: &Path) -> Result<ImportSummary, ImportError> {
    let mut src = Source::open(source)?;

    let assets_src: BTreeMap<String, Vec<SrcAsset>> = src.json(SRC_ASSETS)?;
    let placement_src: SrcPlacement = src.json(SRC_PLACEMENT)?;
    let receptacles_src: BTreeMap<String, BTreeMap<String, SrcCountP>> =
        src.json(SRC_RECEPTACLES)?;
    let holes_src: BTreeMap<String, SrcHole> = src.json(SRC_WALL_HOLES)?;
    let metadata_src: SrcMetadata = src.json(SRC_METADATA)?;
    let (license, version) = src.license()?;

    let assets = convert_assets(assets_src, &src.label(SRC_ASSETS))?;
    let placement = convert_placement(placement_src, &src.label(SRC_PLACEMENT))?;
    let receptacles = convert_receptacles(receptacles_src, &src.label(SRC_RECEPTACLES))?;
    let holes = convert_holes(holes_src, &src.label(SRC_WALL_HOLES))?;
    let rooms = convert_rooms(metadata_src, &src.label(SRC_METADATA))?;

    let object_types: BTreeSet<&str> = assets.iter().map(|a| a.object_type.as_str()).collect();
    let mut summary = ImportSummary {
        procthor_version: version,
        assets: assets.len(),
        unsplit_assets: assets.iter().filter(|a| a.split.is_none()).count(),
        object_types: object_types.len(),
        placement_types: placement.len(),
        receptacle_types: receptacles.len(),
        receptacle_pairs: receptacles.values().map(BTreeMap::len).sum(),
        wall_holes: holes.len(),
        ithor_rooms: rooms.len(),
        ithor_objects: rooms.iter().map(|r| r.objects.len()).sum(),
        files: Vec::new(),
    };

    let outputs: Vec<(&str, Vec<u8>)> = vec![
        (
            ASSETS_FILE,
            render_array(ASSETS_FILE, &assets)?.into_bytes(),
        ),
        (
            PLACEMENT_FILE,
            render_map(PLACEMENT_FILE, &placement)?.into_bytes(),
        ),
        (
            RECEPTACLES_FILE,
            render_nested_map(RECEPTACLES_FILE, &receptacles)?.into_bytes(),
        ),
        (
            WALL_HOLES_FILE,
            render_map(WALL_HOLES_FILE, &holes)?.into_bytes(),
        ),
        (ITHOR_ROOMS_FILE, render_rooms(&rooms)?.into_bytes()),
        ("LICENSE", license),
        ("README.md", render_readme(&summary).into_bytes()),
    ];

    std::fs::create_dir_all(out_dir).map_err(|source| ImportError::Write {
        path: out_dir.to_path_buf(),
        source,
    })?;
    for (name, bytes) in outputs {
        let path = out_dir.join(name);
        let tmp = out_dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, &bytes)
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|source| ImportError::Write { path, source })?;
        summary.files.push((name.to_owned(), bytes.len() as u64));
    }
    Ok(summary)
}

// ---------------------------------------------------------------------------------------------
// Source access

/// Where the databases are read from.
enum Source {
    /// A wheel (zip archive).
    Wheel {
        path: PathBuf,
        archive: zip::ZipArchive<File>,
    },
    /// A directory tree: `databases` holds the JSON files, `root` the `.dist-info` directory.
    Dir { databases: PathBuf, root: PathBuf },
}

impl Source {
    fn open(path: &Path) -> Result<Source, ImportError> {
        let read_err = |source| ImportError::Read {
            path: path.to_path_buf(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read_err)?;
        if meta.is_file() {
            let file = File::open(path).map_err(read_err)?;
            let archive = zip::ZipArchive::new(file).map_err(|source| ImportError::Zip {
                path: path.to_path_buf(),
                source,
            })?;
            return Ok(Source::Wheel {
                path: path.to_path_buf(),
                archive,
            });
        }
        let nested = path.join(DATABASES_DIR);
        if nested.join(SRC_ASSETS).is_file() {
            return Ok(Source::Dir {
                databases: nested,
                root: path.to_path_buf(),
            });
        }
        if path.join(SRC_ASSETS).is_file() {
            // `<root>/procthor/databases` given directly.
            let root = path.join("..").join("..");
            return Ok(Source::Dir {
                databases: path.to_path_buf(),
                root,
            });
        }
        Err(ImportError::NotASource {
            path: path.to_path_buf(),
        })
    }

    /// The wheel or source directory, for error messages.
    fn origin(&self) -> PathBuf {
        match self {
            Source::Wheel { path, .. } => path.clone(),
            Source::Dir { databases, .. } => databases.clone(),
        }
    }

    /// A database file's name as shown in errors: `procthor/databases/<name>`.
    fn label(&self, name: &str) -> String {
        format!("{DATABASES_DIR}/{name}")
    }

    /// The raw bytes of database file `name`.
    fn read(&mut self, name: &str) -> Result<Vec<u8>, ImportError> {
        let entry = self.label(name);
        match self {
            Source::Wheel { path, archive } => read_zip_entry(path, archive, &entry),
            Source::Dir { databases, .. } => {
                let file = databases.join(name);
                if !file.is_file() {
                    return Err(ImportError::MissingFile {
                        file: entry,
                        origin: databases.clone(),
                    });
                }
                std::fs::read(&file).map_err(|source| ImportError::Read { path: file, source })
            }
        }
    }

    /// Database file `name`, parsed as `T`.
    fn json<T: for<'de> Deserialize<'de>>(&mut self, name: &str) -> Result<T, ImportError> {
        let bytes = self.read(name)?;
        serde_json::from_slice(&bytes).map_err(|source| ImportError::Json {
            file: self.label(name),
            source,
        })
    }

    /// The package's license text and version, from `procthor-<version>.dist-info/LICENSE`
    /// (the first such directory in name order).
    fn license(&mut self) -> Result<(Vec<u8>, String), ImportError> {
        let origin = self.origin();
        let missing = || ImportError::MissingFile {
            file: "procthor-<version>.dist-info/LICENSE".to_owned(),
            origin: origin.clone(),
        };
        let dist_info = match self {
            Source::Wheel { archive, .. } => archive
                .file_names()
                .filter_map(|n| n.strip_suffix("/LICENSE"))
                .filter(|d| is_procthor_dist_info(d))
                .min()
                .map(str::to_owned),
            Source::Dir { root, .. } => match std::fs::read_dir(&*root) {
                Ok(entries) => entries
                    .filter_map(Result::ok)
                    .filter_map(|e| e.file_name().into_string().ok())
                    .filter(|d| is_procthor_dist_info(d) && root.join(d).join("LICENSE").is_file())
                    .min(),
                Err(_) => None,
            },
        };
        let dist_info = dist_info.ok_or_else(missing)?;
        let version = dist_info
            .strip_prefix("procthor-")
            .and_then(|d| d.strip_suffix(".dist-info"))
            .unwrap_or_default()
            .to_owned();
        let entry = format!("{dist_info}/LICENSE");
        let bytes = match self {
            Source::Wheel { path, archive } => read_zip_entry(path, archive, &entry)?,
            Source::Dir { root, .. } => {
                let file = root.join(&entry);
                std::fs::read(&file).map_err(|source| ImportError::Read { path: file, source })?
            }
        };
        Ok((bytes, version))
    }
}

/// `procthor-<version>.dist-info` (a single path component).
fn is_procthor_dist_info(name: &str) -> bool {
    !name.contains('/') && name.starts_with("procthor-") && name.ends_with(".dist-info")
}

fn read_zip_entry(
    path: &Path,
    archive: &mut zip::ZipArchive<File>,
    entry: &str,
) -> Result<Vec<u8>, ImportError> {
    let mut file = match archive.by_name(entry) {
        Ok(f) => f,
        Err(zip::result::ZipError::FileNotFound) => {
            return Err(ImportError::MissingFile {
                file: entry.to_owned(),
                origin: path.to_path_buf(),
            });
        }
        Err(source) => {
            return Err(ImportError::Zip {
                path: path.to_path_buf(),
                source,
            });
        }
    };
    let mut bytes = Vec::with_capacity(usize::try_from(file.size()).unwrap_or(0));
    file.read_to_end(&mut bytes)
        .map_err(|source| ImportError::Read {
            path: path.join(entry),
            source,
        })?;
    Ok(bytes)
}

// ---------------------------------------------------------------------------------------------
// Source shapes (only the fields the catalogue keeps; everything else is skipped)

#[derive(Deserialize)]
struct SrcXyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct SrcAsset {
    asset_id: String,
    bounding_box: SrcXyz,
    object_type: String,
    split: Option<String>,
}

/// `placement-annotations.json`: column → object type → value (null allowed).
#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct SrcPlacement {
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
struct SrcCountP {
    count: u32,
    p: f64,
}

#[derive(Deserialize)]
struct SrcHole {
    min: SrcXyz,
    max: SrcXyz,
    offset: SrcXyz,
}

/// `ai2thor-object-metadata.json` (the `robothor` list is skipped).
#[derive(Deserialize)]
struct SrcMetadata {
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

// ---------------------------------------------------------------------------------------------
// Conversion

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

fn invalid(file: &str, what: String) -> ImportError {
    ImportError::Invalid {
        file: file.to_owned(),
        what,
    }
}

fn convert_assets(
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

fn convert_placement(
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

fn convert_receptacles(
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

fn convert_holes(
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

fn convert_rooms(mut src: SrcMetadata, file: &str) -> Result<Vec<IthorRoom>, ImportError> {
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

// ---------------------------------------------------------------------------------------------
// Rendering: compact JSON, one record per line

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
fn render_array<T: Serialize>(file: &str, items: &[T]) -> Result<String, ImportError> {
    let lines = items
        .iter()
        .map(|i| encode(file, i))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(container('[', ']', &lines))
}

/// `{` / one `"key":value` per line (key order) / `}`.
fn render_map<V: Serialize>(file: &str, map: &BTreeMap<String, V>) -> Result<String, ImportError> {
    let lines = map
        .iter()
        .map(|(k, v)| Ok(format!("{}:{}", encode(file, k)?, encode(file, v)?)))
        .collect::<Result<Vec<_>, ImportError>>()?;
    Ok(container('{', '}', &lines))
}

/// Two-level map: `"outer":{` / one `"inner":value` per line / `}`.
fn render_nested_map<V: Serialize>(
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
fn render_rooms(rooms: &[IthorRoom]) -> Result<String, ImportError> {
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

fn render_readme(s: &ImportSummary) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;

    const WHEEL: &str = "/tmp/procthor/procthor-0.0.1.dev2-py3-none-any.whl";
    const UNPACKED: &str = "/tmp/procthor/w";

    const OUTPUTS: [&str; 7] = [
        ASSETS_FILE,
        PLACEMENT_FILE,
        RECEPTACLES_FILE,
        WALL_HOLES_FILE,
        ITHOR_ROOMS_FILE,
        "LICENSE",
        "README.md",
    ];

    fn read_all(dir: &Path) -> Vec<(&'static str, Vec<u8>)> {
        OUTPUTS
            .iter()
            .map(|n| (*n, std::fs::read(dir.join(n)).unwrap()))
            .collect()
    }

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

    #[test]
    fn wheel_and_dir_imports_are_identical() {
        if !Path::new(WHEEL).is_file() || !Path::new(UNPACKED).is_dir() {
            println!("skipping: {WHEEL} or {UNPACKED} not present");
            return;
        }
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let c = tempfile::tempdir().unwrap();
        let sa = import_procthor(Path::new(WHEEL), a.path()).unwrap();
        let sb = import_procthor(Path::new(UNPACKED), b.path()).unwrap();
        let sc = import_procthor(&Path::new(UNPACKED).join(DATABASES_DIR), c.path()).unwrap();
        assert_eq!(sa, sb);
        assert_eq!(sa, sc);
        assert_eq!(sa.procthor_version, "0.0.1.dev2");
        assert_eq!(
            (sa.assets, sa.object_types, sa.ithor_rooms),
            (1653, 109, 120)
        );
        let files = read_all(a.path());
        assert_eq!(files, read_all(b.path()));
        assert_eq!(files, read_all(c.path()));
        // Re-importing over existing output is idempotent.
        import_procthor(Path::new(WHEEL), a.path()).unwrap();
        assert_eq!(files, read_all(a.path()));
        // The imported files parse and match the committed, embedded catalogue.
        let parsed = crate::catalogue::Catalogue::from_dir(a.path()).unwrap();
        assert_eq!(&parsed, crate::catalogue::Catalogue::embedded());
        if let Some(repo) = crate::catalogue::repo_data_dir() {
            assert_eq!(
                files,
                read_all(&repo),
                "data/procthor is stale; re-run the import"
            );
        }
    }

    #[test]
    fn bad_sources_are_reported() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let err = import_procthor(tmp.path(), &out).unwrap_err();
        assert!(matches!(err, ImportError::NotASource { .. }), "{err}");
        let err = import_procthor(&tmp.path().join("nope.whl"), &out).unwrap_err();
        assert!(matches!(err, ImportError::Read { .. }), "{err}");
        let not_zip = tmp.path().join("x.whl");
        std::fs::write(&not_zip, b"not a zip").unwrap();
        let err = import_procthor(&not_zip, &out).unwrap_err();
        assert!(matches!(err, ImportError::Zip { .. }), "{err}");

        let db = tmp.path().join(DATABASES_DIR);
        std::fs::create_dir_all(&db).unwrap();
        std::fs::write(db.join(SRC_ASSETS), "{\"Apple\": [{\"assetId\": 3}]}").unwrap();
        let err = import_procthor(tmp.path(), &out).unwrap_err();
        assert!(
            matches!(&err, ImportError::Json { file, .. } if file.ends_with(SRC_ASSETS)),
            "{err}"
        );
        std::fs::write(db.join(SRC_ASSETS), "{}").unwrap();
        let err = import_procthor(tmp.path(), &out).unwrap_err();
        assert!(
            matches!(&err, ImportError::MissingFile { file, .. } if file.ends_with(SRC_PLACEMENT)),
            "{err}"
        );
        assert!(!out.exists(), "a failed import must not write output");
    }
}
