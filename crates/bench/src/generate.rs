//! Generating the dataset splits from the demand catalogue and the house generator.
//!
//! Every split draws its houses from its own generator seed range and ProcTHOR asset split, and
//! its sub-demands from its own demand pool (a deterministic partition of the demand ids, so
//! test sub-demands are unseen in train). An episode is a house, a random navigable start pose
//! (yaw a multiple of 30°), L distinct sub-demands satisfiable in the house, and the
//! instruction composed from them; it is kept only when the oracle completes it within 70% of
//! Len_max (otherwise it is redrawn). Everything is seeded: the same catalogue and settings
//! give the same files, byte for byte.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpmddn_core::AgentPose;
use tpmddn_core::scene::AgentConfig;
use tpmddn_simulator::Catalogue;
use tpmddn_simulator::catalogue::AssetSplit;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::generator::{GENERATOR_VERSION, GeneratorConfig, generate_house};
use tpmddn_simulator::scene::Scene;

use crate::compose::{DEFAULT_SUBTASKS, MAX_SUBTASKS, MIN_SUBTASKS, compose_instruction};
use crate::demands::{Demand, DemandCatalogue};
use crate::episode::{
    DemandSource, Episode, EpisodeHouse, SCHEMA_NAME, SCHEMA_VERSION, Split, SplitHeader,
    SplitSettings, SubtaskSpec, TargetObject,
};
use crate::error::{BenchError, fnv1a64};
use crate::goals::{Footprint, GoalField, goal_region};
use crate::measures::{DEFAULT_MAX_STEPS, DEFAULT_SUCCESS_DISTANCE_M};
use crate::plan::{PlanTarget, Planner};

/// The dataset's version tag, part of every generation seed.
pub const DATASET_TAG: &str = "tpmddn-v1";
/// The split names of the standard dataset, in file order.
pub const SPLIT_NAMES: [&str; 4] = ["train", "val", "test", "test-long"];

/// Which part of the demand catalogue a split draws its sub-demands from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DemandPool {
    /// About 60% of the demands.
    Train,
    /// About 15%.
    Val,
    /// About 25%; never used in train.
    Test,
}

impl DemandPool {
    /// The pool of demand `id`: FNV-1a 64 of `tpmddn-v1:<id>` modulo 100 below 60 is train,
    /// below 75 val, else test. Depends on the id alone, so adding demands moves none.
    pub fn of(id: &str) -> DemandPool {
        match fnv1a64(format!("{DATASET_TAG}:{id}").as_bytes()) % 100 {
            0..60 => DemandPool::Train,
            60..75 => DemandPool::Val,
            _ => DemandPool::Test,
        }
    }

    /// `train`, `val` or `test`.
    pub fn as_str(self) -> &'static str {
        match self {
            DemandPool::Train => "train",
            DemandPool::Val => "val",
            DemandPool::Test => "test",
        }
    }
}

/// How to generate one split.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitPlan {
    /// The split's name (also the file name, `<name>.jsonl`).
    pub name: String,
    /// ProcTHOR asset split of its houses.
    pub asset_split: AssetSplit,
    /// First generator seed of its houses.
    pub seed_start: u64,
    /// One past the last seed it may use.
    pub seed_end: u64,
    /// Episodes to make.
    pub episodes: usize,
    /// Most episodes per house.
    pub episodes_per_house: usize,
    /// Rooms per house, drawn uniformly from this inclusive range.
    pub rooms: (u32, u32),
    /// Step budget Len_max of its episodes.
    pub max_steps: u32,
    /// Sub-demands per instruction (L).
    pub subtasks: usize,
    /// Whether every subtask's objects must lie outside the start room (and out of ε_dis
    /// reach from any point of it).
    pub cross_room: bool,
    /// The demand pool.
    pub demand_pool: DemandPool,
}

/// The standard splits: `train` (1000 episodes over 250 houses), `val` (200 over 100),
/// `test` (200 over 100) and `test-long` (100 over 50, Len_max 150, cross-room), L = 3.
pub fn standard_splits() -> Vec<SplitPlan> {
    let plan = |name: &str, asset_split, seed_start, episodes, per_house| SplitPlan {
        name: name.to_string(),
        asset_split,
        seed_start,
        seed_end: seed_start + 100_000,
        episodes,
        episodes_per_house: per_house,
        rooms: (1, 6),
        max_steps: DEFAULT_MAX_STEPS,
        subtasks: DEFAULT_SUBTASKS,
        cross_room: false,
        demand_pool: DemandPool::Train,
    };
    vec![
        plan("train", AssetSplit::Train, 1_000_000, 1000, 4),
        SplitPlan {
            demand_pool: DemandPool::Val,
            ..plan("val", AssetSplit::Val, 2_000_000, 200, 2)
        },
        SplitPlan {
            demand_pool: DemandPool::Test,
            ..plan("test", AssetSplit::Test, 3_000_000, 200, 2)
        },
        SplitPlan {
            demand_pool: DemandPool::Test,
            rooms: (4, 8),
            max_steps: 150,
            cross_room: true,
            ..plan("test-long", AssetSplit::Test, 4_000_000, 100, 2)
        },
    ]
}

/// Settings shared by every split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerationSettings {
    /// Success distance ε_dis the oracle is checked with, metres.
    pub success_distance_m: f64,
    /// Share of Len_max the oracle may use (0.7).
    pub oracle_fraction: f64,
    /// The agent's body (radius, steps, grid).
    pub agent: AgentConfig,
    /// Start poses tried per wanted episode before a house is given up.
    pub attempts_per_episode: usize,
}

impl Default for GenerationSettings {
    fn default() -> Self {
        GenerationSettings {
            success_distance_m: DEFAULT_SUCCESS_DISTANCE_M,
            oracle_fraction: 0.7,
            agent: AgentConfig::default(),
            attempts_per_episode: 40,
        }
    }
}

/// What generating a split took.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationReport {
    /// The split.
    pub split: String,
    /// Houses generated.
    pub houses_tried: usize,
    /// Houses with at least one episode.
    pub houses_used: usize,
    /// Candidate episodes given to the oracle.
    pub oracle_calls: usize,
    /// Candidates the oracle could not finish within the budget.
    pub oracle_rejections: usize,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// The file of split `name` in dataset folder `dir`.
pub fn split_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}.jsonl"))
}

struct Candidate<'d> {
    demand: &'d Demand,
    usage_key: usize,
    objects: Vec<TargetObject>,
    footprints: Vec<Footprint>,
    region: Vec<usize>,
    region_rooms: BTreeSet<String>,
    field: Option<GoalField>,
}

/// Generates split `plan` from `demands`; `progress` is told the number of episodes made so
/// far after each house.
pub fn generate_split(
    plan: &SplitPlan,
    demands: &DemandCatalogue,
    catalogue: &Catalogue,
    settings: &GenerationSettings,
    progress: &mut dyn FnMut(usize),
) -> Result<(Split, GenerationReport), BenchError> {
    let started = Instant::now();
    let fail = |m: String| BenchError::Generation {
        split: plan.name.clone(),
        message: m,
    };
    if !(MIN_SUBTASKS..=MAX_SUBTASKS).contains(&plan.subtasks) {
        return Err(fail(format!(
            "subtasks must be {MIN_SUBTASKS} to {MAX_SUBTASKS}, got {}",
            plan.subtasks
        )));
    }
    if plan.episodes_per_house == 0 || plan.rooms.0 == 0 || plan.rooms.0 > plan.rooms.1 {
        return Err(fail(
            "episodes per house and the room range must be positive".into(),
        ));
    }
    let pool: Vec<&Demand> = demands
        .demands()
        .iter()
        .filter(|d| DemandPool::of(&d.id) == plan.demand_pool)
        .collect();
    if pool.len() < plan.subtasks {
        return Err(fail(format!(
            "the {} demand pool has {} demands, fewer than {} sub-demands an instruction",
            plan.demand_pool.as_str(),
            pool.len(),
            plan.subtasks
        )));
    }
    let budget = (f64::from(plan.max_steps) * settings.oracle_fraction).floor() as u32;
    let mut usage = vec![0u32; pool.len()];
    let mut episodes: Vec<Episode> = Vec::with_capacity(plan.episodes);
    let mut report = GenerationReport {
        split: plan.name.clone(),
        houses_tried: 0,
        houses_used: 0,
        oracle_calls: 0,
        oracle_rejections: 0,
        seconds: 0.0,
    };
    let mut seed = plan.seed_start;
    while episodes.len() < plan.episodes {
        if seed >= plan.seed_end {
            return Err(fail(format!(
                "seed range {}..{} exhausted with {} of {} episodes",
                plan.seed_start,
                plan.seed_end,
                episodes.len(),
                plan.episodes
            )));
        }
        let want = plan.episodes_per_house.min(plan.episodes - episodes.len());
        let made = house_episodes(
            plan,
            seed,
            &pool,
            &mut usage,
            catalogue,
            settings,
            budget,
            want,
            &mut report,
        )
        .map_err(fail)?;
        report.houses_tried += 1;
        if !made.is_empty() {
            report.houses_used += 1;
        }
        for mut ep in made {
            ep.episode_id = format!("{}-{:04}", plan.name, episodes.len());
            episodes.push(ep);
        }
        progress(episodes.len());
        seed += 1;
    }
    let houses = episodes
        .iter()
        .map(|e| e.house.house_id.as_str())
        .collect::<BTreeSet<_>>()
        .len();
    let header = SplitHeader {
        schema: SCHEMA_NAME.into(),
        schema_version: SCHEMA_VERSION,
        split: plan.name.clone(),
        episodes: episodes.len(),
        houses,
        generator_version: GENERATOR_VERSION,
        demands: DemandSource {
            count: demands.len(),
            fnv1a64: demands.fingerprint(),
        },
        settings: SplitSettings {
            asset_split: plan.asset_split.to_string(),
            seed_start: plan.seed_start,
            seed_end: seed,
            subtasks: plan.subtasks,
            max_steps: plan.max_steps,
            success_distance_m: settings.success_distance_m,
            oracle_budget: budget,
            cross_room: plan.cross_room,
            demand_pool: plan.demand_pool.as_str().into(),
        },
    };
    report.seconds = started.elapsed().as_secs_f64();
    Ok((Split { header, episodes }, report))
}

fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

#[allow(clippy::too_many_arguments)]
fn house_episodes(
    plan: &SplitPlan,
    seed: u64,
    pool: &[&Demand],
    usage: &mut [u32],
    catalogue: &Catalogue,
    settings: &GenerationSettings,
    budget: u32,
    want: usize,
    report: &mut GenerationReport,
) -> Result<Vec<Episode>, String> {
    let agent = &settings.agent;
    let eps = settings.success_distance_m;
    let mut rng = ChaCha8Rng::seed_from_u64(fnv1a64(
        format!("{DATASET_TAG}:{}:{seed}", plan.name).as_bytes(),
    ));
    let rooms = rng.random_range(plan.rooms.0..=plan.rooms.1);
    let house = EpisodeHouse::new(seed, rooms, plan.asset_split);
    let config = GeneratorConfig {
        rooms: Some(rooms),
        asset_split: Some(plan.asset_split),
    };
    let generated = generate_house(seed, &config, catalogue).map_err(|e| e.to_string())?;
    let scene = Scene::from_house(&house.house_id, &generated, catalogue)
        .map_err(|e| format!("house {}: {e}", house.house_id))?;
    let prepared = PreparedHouse::new(scene, agent.radius_m, agent.grid_cell_m);
    let grid = &prepared.grid;

    let mut candidates: Vec<Candidate<'_>> = Vec::new();
    for (k, d) in pool.iter().enumerate() {
        let present: Vec<_> = prepared
            .scene
            .objects
            .iter()
            .filter(|o| d.objects.contains(&o.object_type))
            .collect();
        if present.is_empty() {
            continue;
        }
        let footprints: Vec<Footprint> = present.iter().map(|o| Footprint::of(o)).collect();
        let region = goal_region(grid, &footprints, eps);
        if region.is_empty() {
            continue;
        }
        let region_rooms = rooms_near(&prepared, &footprints, eps + grid.cell_m);
        candidates.push(Candidate {
            demand: d,
            usage_key: k,
            objects: present.iter().map(|&o| TargetObject::from(o)).collect(),
            footprints,
            region,
            region_rooms,
            field: None,
        });
    }
    if candidates.len() < plan.subtasks {
        return Ok(Vec::new());
    }

    let planner = Planner::new(&prepared, agent, eps);
    let mut out: Vec<Episode> = Vec::new();
    let mut used_sets: BTreeSet<Vec<usize>> = BTreeSet::new();
    let max_reach_m =
        f64::from(budget.saturating_sub(plan.subtasks as u32)) * agent.move_step_m + grid.cell_m;
    for _ in 0..want {
        let mut accepted = None;
        for _ in 0..settings.attempts_per_episode {
            let Some(p) = prepared.random_pose(rng.random(), agent.rotate_step_deg, agent) else {
                return Ok(out);
            };
            let start = AgentPose::new(round_mm(p.x), round_mm(p.z), p.yaw_deg);
            if prepared.pose_error(&start, agent).is_some() {
                continue;
            }
            let Some(start_room) = prepared
                .scene
                .room_at(start.x, start.z)
                .map(|r| r.id.clone())
            else {
                continue;
            };
            let Some(from_start) = grid.distance_field([start.x, start.z]) else {
                continue;
            };
            let eligible: Vec<usize> = (0..candidates.len())
                .filter(|&c| {
                    let cand = &candidates[c];
                    let reach = cand
                        .region
                        .iter()
                        .map(|&i| from_start[i])
                        .fold(f64::INFINITY, f64::min);
                    if reach > max_reach_m {
                        return false;
                    }
                    // No subtask is already done at the start: every one needs a move.
                    if cand
                        .footprints
                        .iter()
                        .any(|f| f.distance(start.x, start.z) <= eps)
                    {
                        return false;
                    }
                    !plan.cross_room
                        || (!cand.region_rooms.contains(&start_room)
                            && cand
                                .objects
                                .iter()
                                .all(|o| o.room_id.as_ref().is_some_and(|r| *r != start_room)))
                })
                .collect();
            if eligible.len() < plan.subtasks {
                continue;
            }
            let Ok(chosen) = eligible.choose_multiple_weighted(&mut rng, plan.subtasks, |&c| {
                1.0 / (1.0 + f64::from(usage[candidates[c].usage_key]))
            }) else {
                continue;
            };
            let mut chosen: Vec<usize> = chosen.copied().collect();
            chosen.shuffle(&mut rng);
            let requirements: BTreeSet<&str> = chosen
                .iter()
                .map(|&c| candidates[c].demand.requirement.as_str())
                .collect();
            let mut set = chosen.clone();
            set.sort_unstable();
            if requirements.len() < chosen.len() || used_sets.contains(&set) {
                continue;
            }
            for &c in &chosen {
                if candidates[c].field.is_none() {
                    candidates[c].field =
                        Some(GoalField::from_region(grid, candidates[c].region.clone()));
                }
            }
            let targets: Vec<PlanTarget> = chosen
                .iter()
                .map(|&c| PlanTarget {
                    footprints: candidates[c].footprints.clone(),
                    field: candidates[c].field.clone().unwrap_or_else(|| {
                        GoalField::from_region(grid, candidates[c].region.clone())
                    }),
                })
                .collect();
            report.oracle_calls += 1;
            let Some(oracle) = planner.best_plan(start, &targets, budget) else {
                report.oracle_rejections += 1;
                continue;
            };
            used_sets.insert(set);
            accepted = Some((start, start_room, chosen, oracle.actions.len() as u32));
            break;
        }
        let Some((start, start_room, chosen, oracle_steps)) = accepted else {
            break;
        };
        let demands: Vec<&Demand> = chosen.iter().map(|&c| candidates[c].demand).collect();
        let instruction = compose_instruction(&demands, &mut rng).map_err(|e| e.to_string())?;
        for &c in &chosen {
            usage[candidates[c].usage_key] += 1;
        }
        out.push(Episode {
            episode_id: String::new(),
            split: plan.name.clone(),
            house: house.clone(),
            start_pose: start,
            start_room,
            max_steps: plan.max_steps,
            instruction,
            subtasks: chosen
                .iter()
                .map(|&c| SubtaskSpec {
                    text: candidates[c].demand.text.clone(),
                    demand_id: candidates[c].demand.id.clone(),
                    object_types: candidates[c].demand.objects.clone(),
                    objects: candidates[c].objects.clone(),
                })
                .collect(),
            oracle_steps,
        });
    }
    Ok(out)
}

/// The rooms holding a floor point (a grid cell centre, free or not) within `reach_m` of one
/// of `footprints`: where an agent could stand, or nearly, and be credited.
fn rooms_near(house: &PreparedHouse, footprints: &[Footprint], reach_m: f64) -> BTreeSet<String> {
    let grid = &house.grid;
    let [ox, oz] = grid.origin_xz;
    let mut rooms = BTreeSet::new();
    for f in footprints {
        let c0 = ((f.min_x - reach_m - ox) / grid.cell_m).floor().max(0.0) as usize;
        let r0 = ((f.min_z - reach_m - oz) / grid.cell_m).floor().max(0.0) as usize;
        let c1 = (((f.max_x + reach_m - ox) / grid.cell_m).ceil().max(0.0) as usize).min(grid.cols);
        let r1 = (((f.max_z + reach_m - oz) / grid.cell_m).ceil().max(0.0) as usize).min(grid.rows);
        for r in r0..r1 {
            for c in c0..c1 {
                let [x, z] = grid.center_of(c, r);
                if f.distance(x, z) <= reach_m
                    && let Some(room) = house.scene.room_at(x, z)
                {
                    rooms.insert(room.id.clone());
                }
            }
        }
    }
    rooms
}

/// Writes `split` to `<dir>/<name>.jsonl`, creating `dir` if needed.
pub fn write_split(dir: &Path, split: &Split) -> Result<PathBuf, BenchError> {
    std::fs::create_dir_all(dir).map_err(|e| BenchError::io(dir, e))?;
    let path = split_path(dir, &split.header.split);
    std::fs::write(&path, split.to_jsonl()?).map_err(|e| BenchError::io(&path, e))?;
    Ok(path)
}

/// Loads the splits `names` from dataset folder `dir`.
pub fn load_splits(
    dir: &Path,
    names: &[&str],
    known_types: &[String],
) -> Result<BTreeMap<String, Split>, BenchError> {
    names
        .iter()
        .map(|n| {
            Ok((
                n.to_string(),
                Split::load(&split_path(dir, n), known_types)?,
            ))
        })
        .collect()
}
