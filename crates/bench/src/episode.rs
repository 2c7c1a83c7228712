//! Episodes and dataset split files.
//!
//! A split file is JSONL: a header line ([`SplitHeader`], with the schema name and version) then
//! one [`Episode`] a line. Poses are in the world frame (metres, yaw in degrees about +y,
//! AI2-THOR conventions). Loading validates every line; errors name the file and the line.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};
use tpmddn_core::ports::EpisodeResolver;
use tpmddn_core::scene::{MAX_GENERATED_ROOMS, SceneObject, SceneSource};
use tpmddn_core::{AgentPose, CoreError};
use tpmddn_simulator::catalogue::AssetSplit;
use tpmddn_simulator::generator::{GENERATOR_VERSION, GeneratorConfig, house_id};

use crate::compose::{MAX_SUBTASKS, MIN_SUBTASKS};
use crate::error::BenchError;

/// The `schema` field of every split header.
pub const SCHEMA_NAME: &str = "tpmddn-episodes";
/// The schema version this build writes and reads.
pub const SCHEMA_VERSION: u32 = 1;

/// The first line of a split file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitHeader {
    /// Always [`SCHEMA_NAME`].
    pub schema: String,
    /// The schema version ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// The split's name (`train`, `val`, `test`, `test-long`).
    pub split: String,
    /// Number of episode lines that follow.
    pub episodes: usize,
    /// Number of distinct houses.
    pub houses: usize,
    /// The house generator version the houses were made with.
    pub generator_version: u32,
    /// The demand catalogue the split was made from.
    pub demands: DemandSource,
    /// The rules the split was generated under.
    pub settings: SplitSettings,
}

/// Which demand catalogue a split came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DemandSource {
    /// Demands in the catalogue.
    pub count: usize,
    /// FNV-1a 64 of the catalogue file, 16 hex digits.
    pub fnv1a64: String,
}

/// The rules a split was generated under.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitSettings {
    /// ProcTHOR asset split of every house (`train`, `val`, `test`).
    pub asset_split: String,
    /// First generator seed of the split's seed range.
    pub seed_start: u64,
    /// One past the last generator seed of the split's seed range.
    pub seed_end: u64,
    /// Sub-demands per instruction (L).
    pub subtasks: usize,
    /// The step budget of every episode (Len_max).
    pub max_steps: u32,
    /// Success distance used to check the oracle, metres (ε_dis).
    pub success_distance_m: f64,
    /// Most steps the oracle may need (70% of Len_max, rounded down).
    pub oracle_budget: u32,
    /// Whether every subtask's objects lie outside the start room (and cannot be reached
    /// within ε_dis from inside it).
    pub cross_room: bool,
    /// The demand pool the sub-demands came from (`train`, `val`, `test`).
    pub demand_pool: String,
}

/// Which house an episode is in: a generated house (every dataset episode), or for a custom
/// episode any other scene the simulator opens (a house JSON, an iTHOR room) in `scene`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodeHouse {
    /// The house id (`procthor-gen-v1-s300001-r3-test`; for a `scene`, the simulator's house
    /// id: the house JSON's name, the iTHOR scene name).
    pub house_id: String,
    /// The generator version (0 for a `scene`).
    pub generator_version: u32,
    /// The generator seed (0 for a `scene`).
    pub seed: u64,
    /// Number of rooms.
    pub rooms: u32,
    /// ProcTHOR asset split (`train`, `val`, `test`; empty for a `scene`).
    pub asset_split: String,
    /// The scene of a house that is not generated from `seed`, `rooms` and `asset_split`
    /// (never [`SceneSource::Generated`] nor [`SceneSource::Episode`]). Absent for generated
    /// houses, and then not written, so split files keep their format; split files hold
    /// generated houses only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<SceneSource>,
}

impl EpisodeHouse {
    /// The house for `seed`, `rooms` and `asset_split` with this build's generator.
    pub fn new(seed: u64, rooms: u32, asset_split: AssetSplit) -> Self {
        EpisodeHouse {
            house_id: house_id(seed, &Self::config(rooms, asset_split)),
            generator_version: GENERATOR_VERSION,
            seed,
            rooms,
            asset_split: asset_split.to_string(),
            scene: None,
        }
    }

    /// The house of a scene that is not generated (a house JSON, an iTHOR room), with the
    /// simulator's house id and room count for it.
    pub fn of_scene(scene: SceneSource, house_id: impl Into<String>, rooms: u32) -> Self {
        EpisodeHouse {
            house_id: house_id.into(),
            generator_version: 0,
            seed: 0,
            rooms,
            asset_split: String::new(),
            scene: Some(scene),
        }
    }

    fn config(rooms: u32, asset_split: AssetSplit) -> GeneratorConfig {
        GeneratorConfig {
            rooms: Some(rooms),
            asset_split: Some(asset_split),
        }
    }

    /// The asset split, parsed.
    pub fn split(&self) -> Result<AssetSplit, BenchError> {
        self.asset_split
            .parse()
            .map_err(|e| BenchError::Settings(format!("house {}: {e}", self.house_id)))
    }

    /// The simulator scene source that makes this house: `scene` when set, else the generated
    /// house of `seed`, `rooms` and `asset_split`.
    pub fn scene_source(&self) -> SceneSource {
        if let Some(scene) = &self.scene {
            return scene.clone();
        }
        SceneSource::Generated {
            seed: self.seed,
            rooms: Some(self.rooms),
            asset_split: Some(self.asset_split.clone()),
        }
    }
}

/// A scene object that satisfies a subtask.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TargetObject {
    /// Instance id (`SceneObject::id`).
    pub id: u32,
    /// The object's id in the house (`SceneObject::name`, `Sofa|2|3`).
    pub name: String,
    /// Its AI2-THOR object type.
    pub object_type: String,
    /// The room holding its centre.
    pub room_id: Option<String>,
}

impl From<&SceneObject> for TargetObject {
    fn from(o: &SceneObject) -> Self {
        TargetObject {
            id: o.id,
            name: o.name.clone(),
            object_type: o.object_type.clone(),
            room_id: o.room_id.clone(),
        }
    }
}

/// One subtask of an episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SubtaskSpec {
    /// The sub-demand clause.
    pub text: String,
    /// The demand catalogue id.
    pub demand_id: String,
    /// Object types any of which satisfies it (the ground truth G).
    pub object_types: Vec<String>,
    /// The satisfying objects present in the house, by instance id.
    pub objects: Vec<TargetObject>,
}

/// One episode: a house, a start pose, an instruction and its subtasks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Unique within the split (`test-0042`).
    pub episode_id: String,
    /// The split.
    pub split: String,
    /// The house.
    pub house: EpisodeHouse,
    /// Where the agent starts, world frame; yaw a multiple of 30°, level camera.
    pub start_pose: AgentPose,
    /// The room the agent starts in.
    pub start_room: String,
    /// The step budget (Len_max): primitive actions, Done included.
    pub max_steps: u32,
    /// The long-horizon instruction.
    pub instruction: String,
    /// The subtasks, in instruction order.
    pub subtasks: Vec<SubtaskSpec>,
    /// Steps the reference oracle needs (Done included), at most 70% of `max_steps`.
    pub oracle_steps: u32,
}

/// A loaded, validated split.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// The header.
    pub header: SplitHeader,
    /// The episodes, in file order.
    pub episodes: Vec<Episode>,
}

impl Split {
    /// Reads and validates the split file at `path`; `known_types` are the simulator's object
    /// types.
    pub fn load(path: &Path, known_types: &[String]) -> Result<Split, BenchError> {
        let text = std::fs::read_to_string(path).map_err(|e| BenchError::io(path, e))?;
        Self::parse(&text, &path.display().to_string(), known_types)
    }

    /// Parses and validates split `text`; `source` names it in errors.
    ///
    /// Checks the header (schema name, a known schema version, this build's generator version)
    /// and every episode: valid JSON, an id not used before, the header's split, a consistent
    /// house id, a finite start pose with yaw a multiple of 30°, 2 to 5 subtasks each with
    /// known object types and at least one present object of those types (else the subtask is
    /// unsatisfiable), and the episode count.
    pub fn parse(text: &str, source: &str, known_types: &[String]) -> Result<Split, BenchError> {
        let known: BTreeSet<&str> = known_types.iter().map(String::as_str).collect();
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l))
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((hline, hraw)) = lines.next() else {
            return Err(BenchError::File {
                path: source.into(),
                message: "empty split file (no header line)".into(),
            });
        };
        let header = parse_header(hraw).map_err(|m| BenchError::line(source, hline, m))?;
        let mut episodes = Vec::new();
        let mut ids: BTreeMap<String, usize> = BTreeMap::new();
        for (line, raw) in lines {
            let err = |m: String| BenchError::line(source, line, m);
            let mut de = serde_json::Deserializer::from_str(raw);
            let ep: Episode = serde_path_to_error::deserialize(&mut de)
                .map_err(|e| err(format!("not an episode: {e}")))?;
            if let Some(prev) = ids.get(&ep.episode_id) {
                return Err(err(format!(
                    "duplicate episode id {:?} (first on line {prev})",
                    ep.episode_id
                )));
            }
            if ep.split != header.split {
                return Err(err(format!(
                    "episode {} is in split {:?} but the file is split {:?}",
                    ep.episode_id, ep.split, header.split
                )));
            }
            validate_episode(&ep, &known)
                .map_err(|m| err(format!("episode {}: {m}", ep.episode_id)))?;
            ids.insert(ep.episode_id.clone(), line);
            episodes.push(ep);
        }
        if episodes.len() != header.episodes {
            return Err(BenchError::File {
                path: source.into(),
                message: format!(
                    "the header announces {} episodes but the file has {}",
                    header.episodes,
                    episodes.len()
                ),
            });
        }
        Ok(Split { header, episodes })
    }

    /// The split as file text: the header line then one episode a line, each ending in `\n`.
    pub fn to_jsonl(&self) -> Result<String, BenchError> {
        let ser = |e: serde_json::Error| BenchError::Settings(format!("serializing: {e}"));
        let mut out = serde_json::to_string(&self.header).map_err(ser)?;
        out.push('\n');
        for ep in &self.episodes {
            out.push_str(&serde_json::to_string(ep).map_err(ser)?);
            out.push('\n');
        }
        Ok(out)
    }

    /// Distinct house ids.
    pub fn house_ids(&self) -> BTreeSet<&str> {
        self.episodes
            .iter()
            .map(|e| e.house.house_id.as_str())
            .collect()
    }

    /// Distinct demand ids over every subtask.
    pub fn demand_ids(&self) -> BTreeSet<&str> {
        self.episodes
            .iter()
            .flat_map(|e| e.subtasks.iter().map(|s| s.demand_id.as_str()))
            .collect()
    }
}

fn parse_header(raw: &str) -> Result<SplitHeader, String> {
    let value: serde_json::Value =
        serde_json::from_str(raw).map_err(|e| format!("header is not JSON: {e}"))?;
    let schema = value.get("schema").and_then(|v| v.as_str());
    if schema != Some(SCHEMA_NAME) {
        return Err(format!(
            "header schema is {schema:?}, expected {SCHEMA_NAME:?} (is this a split file?)"
        ));
    }
    let version = value.get("schema_version").and_then(|v| v.as_u64());
    if version != Some(u64::from(SCHEMA_VERSION)) {
        return Err(format!(
            "unknown schema version {}; this build reads version {SCHEMA_VERSION}",
            version.map_or_else(|| "(missing)".to_string(), |v| v.to_string())
        ));
    }
    let header: SplitHeader =
        serde_path_to_error::deserialize(value).map_err(|e| format!("header: {e}"))?;
    if header.generator_version != GENERATOR_VERSION {
        return Err(format!(
            "houses were made by generator version {} but this build's generator is version \
             {GENERATOR_VERSION}; regenerate the dataset",
            header.generator_version
        ));
    }
    Ok(header)
}

fn validate_episode(ep: &Episode, known: &BTreeSet<&str>) -> Result<(), String> {
    if ep.episode_id.trim().is_empty() {
        return Err("empty episode id".into());
    }
    let h = &ep.house;
    if h.scene.is_some() {
        return Err(format!(
            "house {:?} has a `scene`: split files hold generated houses only",
            h.house_id
        ));
    }
    if h.generator_version != GENERATOR_VERSION {
        return Err(format!(
            "house generator version {} (this build: {GENERATOR_VERSION})",
            h.generator_version
        ));
    }
    let split: AssetSplit = h
        .asset_split
        .parse()
        .map_err(|e| format!("house asset split: {e}"))?;
    if !(1..=MAX_GENERATED_ROOMS).contains(&h.rooms) {
        return Err(format!(
            "house rooms {} not in 1..={MAX_GENERATED_ROOMS}",
            h.rooms
        ));
    }
    let expected = EpisodeHouse::new(h.seed, h.rooms, split).house_id;
    if h.house_id != expected {
        return Err(format!(
            "house id {:?} does not match seed, rooms and split (expected {expected:?})",
            h.house_id
        ));
    }
    let p = &ep.start_pose;
    if !p.is_finite() {
        return Err("start pose has a non-finite field".into());
    }
    let turns = p.yaw_deg / 30.0;
    if (turns - turns.round()).abs() > 1e-6 || !(0.0..360.0).contains(&p.yaw_deg) {
        return Err(format!(
            "start yaw {} is not a multiple of 30 in [0, 360)",
            p.yaw_deg
        ));
    }
    if ep.max_steps == 0 {
        return Err("max_steps is 0".into());
    }
    if ep.instruction.trim().is_empty() {
        return Err("empty instruction".into());
    }
    let n = ep.subtasks.len();
    if !(MIN_SUBTASKS..=MAX_SUBTASKS).contains(&n) {
        return Err(format!(
            "{n} subtasks (an instruction has {MIN_SUBTASKS} to {MAX_SUBTASKS})"
        ));
    }
    for (i, s) in ep.subtasks.iter().enumerate() {
        if s.object_types.is_empty() {
            return Err(format!("subtask {i} has no object types"));
        }
        if let Some(t) = s.object_types.iter().find(|t| !known.contains(t.as_str())) {
            return Err(format!("subtask {i}: unknown object type {t:?}"));
        }
        if s.objects.is_empty() {
            return Err(format!(
                "subtask {i} ({:?}) is unsatisfiable: no object of its types is in the house",
                s.demand_id
            ));
        }
        if let Some(o) = s
            .objects
            .iter()
            .find(|o| !s.object_types.contains(&o.object_type))
        {
            return Err(format!(
                "subtask {i}: object {} is a {} which does not satisfy it",
                o.name, o.object_type
            ));
        }
    }
    Ok(())
}

/// A short human-readable description of an episode (for logs and errors).
pub fn describe(ep: &Episode) -> String {
    let mut s = format!("{} in {}:", ep.episode_id, ep.house.house_id);
    for (i, t) in ep.subtasks.iter().enumerate() {
        let _ = write!(s, " [{i}] {} ({})", t.demand_id, t.object_types.join("/"));
    }
    s
}

/// Loaded splits by name, for looking episodes up (implements the simulator's
/// [`EpisodeResolver`] port, so a simulator can open sessions from `(split, episode id)`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    splits: BTreeMap<String, Split>,
    index: BTreeMap<(String, String), usize>,
}

impl Dataset {
    /// A dataset of `splits` (each under its header's name).
    pub fn new(splits: impl IntoIterator<Item = Split>) -> Self {
        let mut d = Dataset::default();
        for s in splits {
            let name = s.header.split.clone();
            for (i, e) in s.episodes.iter().enumerate() {
                d.index.insert((name.clone(), e.episode_id.clone()), i);
            }
            d.splits.insert(name, s);
        }
        d
    }

    /// The split `name`.
    pub fn split(&self, name: &str) -> Option<&Split> {
        self.splits.get(name)
    }

    /// The split names.
    pub fn split_names(&self) -> Vec<&str> {
        self.splits.keys().map(String::as_str).collect()
    }

    /// Episode `episode_id` of split `split`.
    pub fn episode(&self, split: &str, episode_id: &str) -> Option<&Episode> {
        let i = *self
            .index
            .get(&(split.to_string(), episode_id.to_string()))?;
        self.splits.get(split)?.episodes.get(i)
    }
}

impl EpisodeResolver for Dataset {
    fn resolve(
        &self,
        split: &str,
        episode_id: &str,
    ) -> Result<(SceneSource, AgentPose), CoreError> {
        if !self.splits.contains_key(split) {
            return Err(CoreError::not_found(format!(
                "no dataset split {split:?} (loaded: {})",
                self.split_names().join(", ")
            )));
        }
        let ep = self.episode(split, episode_id).ok_or_else(|| {
            CoreError::not_found(format!("no episode {episode_id:?} in split {split:?}"))
        })?;
        Ok((ep.house.scene_source(), ep.start_pose))
    }
}
