//! Scoring MASMap against the simulator's ground truth (for tests and `tpmddn map eval`;
//! never for the agent): object-memory precision and recall, centre error, duplicates, and the
//! agreement of the obstacle grid with the simulator's navigability.
//!
//! Definitions:
//! * a memory entry *matches* a ground-truth object of the same class (case-insensitive) when
//!   its centre lies within [`EvalConfig::match_radius_m`] of the object's centre or inside the
//!   object's floor footprint grown by that radius; entries and objects are paired one to one,
//!   nearest first;
//! * *precision* = paired entries / entries, over entries whose class is not structural
//!   (`Window`, `Doorway`... are not scored);
//! * *recall* = paired eligible objects / eligible objects, where an object is *eligible* when
//!   its largest visible area in any frame was at least [`EvalConfig::min_visible_pixels`];
//! * *centre error* = mean floor-plane distance between paired entries and objects, metres;
//! * *duplicates* = unpaired entries that would have matched an object already paired;
//! * *grid agreement* = share of observed cells (explored layer) where the obstacle layer is 1
//!   exactly when the simulator says the agent cannot stand there.

use std::collections::BTreeMap;

use async_trait::async_trait;
use serde::Serialize;
use tpmddn_core::memory::ObjectMemoryEntry;
use tpmddn_core::perception::{Grid, GridCells, GridLayer, Mapper, MappingSettings};
use tpmddn_core::scene::SceneInfo;
use tpmddn_core::{AgentPose, CoreError, Frame};

use crate::detectors::NoisyDetector;

/// Classes that are part of the building and are not scored.
pub const STRUCTURAL: &[&str] = &["Wall", "Floor", "Ceiling", "Doorway", "Window", "Door"];

/// Scoring settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvalConfig {
    /// Least visible pixels (in some frame) for an object to count in recall.
    pub min_visible_pixels: usize,
    /// Match radius, metres.
    pub match_radius_m: f64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            min_visible_pixels: 500,
            match_radius_m: 0.5,
        }
    }
}

/// Counts from which the scores follow; they add up over houses.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct EvalCounts {
    /// Scored memory entries.
    pub entries: usize,
    /// Entries paired with an object.
    pub true_positives: usize,
    /// Eligible objects.
    pub eligible: usize,
    /// Eligible objects paired with an entry.
    pub recalled: usize,
    /// Sum of centre errors over pairs, metres.
    pub center_error_sum_m: f64,
    /// Largest centre error of a pair, metres.
    pub center_error_max_m: f64,
    /// Pairs.
    pub pairs: usize,
    /// Duplicate entries.
    pub duplicates: usize,
    /// Observed grid cells.
    pub observed_cells: usize,
    /// Observed cells where the obstacle layer agrees with the simulator.
    pub agreeing_cells: usize,
}

impl EvalCounts {
    /// Adds `other` to these counts.
    pub fn add(&mut self, other: &EvalCounts) {
        self.entries += other.entries;
        self.true_positives += other.true_positives;
        self.eligible += other.eligible;
        self.recalled += other.recalled;
        self.center_error_sum_m += other.center_error_sum_m;
        self.center_error_max_m = self.center_error_max_m.max(other.center_error_max_m);
        self.pairs += other.pairs;
        self.duplicates += other.duplicates;
        self.observed_cells += other.observed_cells;
        self.agreeing_cells += other.agreeing_cells;
    }

    /// The scores.
    pub fn scores(&self) -> EvalScores {
        let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
        EvalScores {
            precision: ratio(self.true_positives, self.entries),
            recall: ratio(self.recalled, self.eligible),
            center_error_m: if self.pairs == 0 {
                0.0
            } else {
                self.center_error_sum_m / self.pairs as f64
            },
            center_error_max_m: self.center_error_max_m,
            duplicates: self.duplicates,
            grid_agreement: ratio(self.agreeing_cells, self.observed_cells),
        }
    }
}

/// The scores (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvalScores {
    /// Object-memory precision.
    pub precision: f64,
    /// Object-memory recall over eligible objects.
    pub recall: f64,
    /// Mean centre error, metres.
    pub center_error_m: f64,
    /// Largest centre error, metres.
    pub center_error_max_m: f64,
    /// Duplicate entries.
    pub duplicates: usize,
    /// Obstacle-grid agreement over observed cells.
    pub grid_agreement: f64,
}

/// The largest pixel count of every instance id over `frames`.
pub fn visible_pixels(frames: &[Frame], into: &mut BTreeMap<u32, usize>) {
    for f in frames {
        let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
        for &id in &f.instance {
            if id != 0 {
                *counts.entry(id).or_default() += 1;
            }
        }
        for (id, n) in counts {
            let e = into.entry(id).or_default();
            *e = (*e).max(n);
        }
    }
}

fn is_structural(class: &str) -> bool {
    STRUCTURAL.iter().any(|s| s.eq_ignore_ascii_case(class))
}

/// Scores `memory` against the objects of `scene` given what was visible.
pub fn score_objects(
    memory: &[ObjectMemoryEntry],
    scene: &SceneInfo,
    visible: &BTreeMap<u32, usize>,
    config: &EvalConfig,
) -> EvalCounts {
    let r = config.match_radius_m;
    let objects: Vec<_> = scene
        .objects
        .iter()
        .filter(|o| !o.structural && visible.get(&o.id).copied().unwrap_or(0) > 0)
        .collect();
    let entries: Vec<&ObjectMemoryEntry> = memory
        .iter()
        .filter(|e| !is_structural(&e.object_class))
        .collect();
    let matches = |e: &ObjectMemoryEntry, o: &tpmddn_core::scene::SceneObject| -> Option<f64> {
        if !e.object_class.eq_ignore_ascii_case(&o.object_type) {
            return None;
        }
        let d = ((e.center_xz[0] - o.center[0]).powi(2) + (e.center_xz[1] - o.center[2]).powi(2))
            .sqrt();
        let (hx, hz) = (o.aabb_size[0] / 2.0 + r, o.aabb_size[2] / 2.0 + r);
        let inside = (e.center_xz[0] - o.center[0]).abs() <= hx
            && (e.center_xz[1] - o.center[2]).abs() <= hz;
        (d <= r || inside).then_some(d)
    };
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, e) in entries.iter().enumerate() {
        for (j, o) in objects.iter().enumerate() {
            if let Some(d) = matches(e, o) {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut entry_paired = vec![false; entries.len()];
    let mut object_paired = vec![false; objects.len()];
    let mut counts = EvalCounts {
        entries: entries.len(),
        ..EvalCounts::default()
    };
    for &(d, i, j) in &pairs {
        if entry_paired[i] || object_paired[j] {
            continue;
        }
        entry_paired[i] = true;
        object_paired[j] = true;
        counts.true_positives += 1;
        counts.pairs += 1;
        counts.center_error_sum_m += d;
        counts.center_error_max_m = counts.center_error_max_m.max(d);
    }
    for (i, _) in entries.iter().enumerate() {
        if !entry_paired[i]
            && pairs
                .iter()
                .any(|&(_, pi, pj)| pi == i && object_paired[pj])
        {
            counts.duplicates += 1;
        }
    }
    for (j, o) in objects.iter().enumerate() {
        if visible.get(&o.id).copied().unwrap_or(0) >= config.min_visible_pixels {
            counts.eligible += 1;
            if object_paired[j] {
                counts.recalled += 1;
            }
        }
    }
    counts
}

/// Counts observed cells (`explored` = 1) and those where `obstacle` agrees with `navigable`
/// (true where the simulator lets the agent stand at a floor point).
pub fn score_grid(
    obstacle: &Grid,
    explored: &Grid,
    navigable: &dyn Fn(f64, f64) -> bool,
    counts: &mut EvalCounts,
) {
    let (GridCells::U8(o), GridCells::U8(e)) = (&obstacle.cells, &explored.cells) else {
        return;
    };
    for row in 0..obstacle.rows {
        for col in 0..obstacle.cols {
            let i = (row * obstacle.cols + col) as usize;
            if e.get(i).copied().unwrap_or(0) == 0 {
                continue;
            }
            let [x, z] = obstacle.center_of(col, row);
            counts.observed_cells += 1;
            if (o[i] != 0) != navigable(x, z) {
                counts.agreeing_cells += 1;
            }
        }
    }
}

/// A house with its ground truth, as the evaluation needs it.
pub trait EvalHouse: Send + Sync {
    /// The house's ground truth.
    fn scene_info(&self) -> SceneInfo;
    /// The panorama an agent at `pose` takes.
    fn panorama(&self, pose: &AgentPose) -> Vec<Frame>;
    /// Whether the agent can stand at floor point (`x`, `z`).
    fn navigable(&self, x: f64, z: f64) -> bool;
    /// A random navigable pose drawn with `seed`.
    fn random_pose(&self, seed: u64) -> Option<AgentPose>;
}

/// What evaluating one house gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HouseEval {
    /// The house.
    pub house_id: String,
    /// Poses (panoramas) integrated.
    pub poses: usize,
    /// Counts.
    pub counts: EvalCounts,
    /// Scores of this house alone.
    pub scores: EvalScores,
}

/// Something to integrate with: a mapper, and how to name episodes on it.
#[async_trait]
pub trait EvalMapper: Send + Sync {
    /// The mapper.
    fn mapper(&self) -> &dyn Mapper;
    /// Creates a fresh episode for `house_id` and returns its id.
    async fn new_episode(&self, house_id: &str) -> Result<String, CoreError>;
}

/// The poses of an evaluation of `house`: `first` (an episode's start pose) if given, then
/// random navigable poses drawn with seeds from `seed`, `count` in all.
pub fn eval_poses(
    house: &dyn EvalHouse,
    first: Option<AgentPose>,
    count: usize,
    seed: u64,
) -> Vec<AgentPose> {
    let mut poses: Vec<AgentPose> = first.into_iter().collect();
    let mut k = 0u64;
    while poses.len() < count && k < 10 * count as u64 + 10 {
        if let Some(p) = house.random_pose(seed.wrapping_mul(1000).wrapping_add(k)) {
            poses.push(p);
        }
        k += 1;
    }
    poses
}

/// Integrates a panorama at each of `poses` of `house` through `mapper` into a fresh episode
/// (steps 0, 10, 20...) and scores the result. The frames are moved to the first pose's frame
/// (relative to its floor point), as an agent starting there senses them, and what the mapper
/// gives is moved back to the house's frame for scoring. With `noise`, frames get its depth
/// noise before integration (set `settings.segmenter` to the noisy detector's name too).
pub async fn evaluate_house(
    house: &dyn EvalHouse,
    mapper: &dyn EvalMapper,
    poses: &[AgentPose],
    settings: &MappingSettings,
    noise: Option<&NoisyDetector>,
    config: &EvalConfig,
) -> Result<HouseEval, CoreError> {
    let info = house.scene_info();
    let episode = mapper.new_episode(&info.house_id).await?;
    let origin = poses.first().map_or([0.0, 0.0], |p| [p.x, p.z]);
    let mut visible = BTreeMap::new();
    for (k, pose) in poses.iter().enumerate() {
        let mut frames: Vec<Frame> = house
            .panorama(pose)
            .into_iter()
            .map(|f| f.relative_to(origin))
            .collect();
        visible_pixels(&frames, &mut visible);
        if let Some(n) = noise {
            n.apply_depth_noise(&mut frames);
        }
        mapper
            .mapper()
            .integrate(&episode, (k as u32) * 10, &frames, settings)
            .await?;
    }
    let mut memory = mapper.mapper().objects(&episode, &[]).await?;
    for entry in &mut memory {
        entry.center_xz = [
            entry.center_xz[0] + origin[0],
            entry.center_xz[1] + origin[1],
        ];
    }
    let mut counts = score_objects(&memory, &info, &visible, config);
    let grids = mapper
        .mapper()
        .grids(&episode, &[GridLayer::Obstacle, GridLayer::Explored])
        .await?;
    if let [obstacle, explored] = &grids[..] {
        score_grid(
            obstacle,
            explored,
            &|x, z| house.navigable(x + origin[0], z + origin[1]),
            &mut counts,
        );
    }
    Ok(HouseEval {
        house_id: info.house_id,
        poses: poses.len(),
        scores: counts.scores(),
        counts,
    })
}

#[cfg(test)]
mod tests {
    use tpmddn_core::scene::SceneObject;

    use super::*;

    fn gt(id: u32, t: &str, x: f64, z: f64) -> SceneObject {
        SceneObject {
            id,
            name: format!("{t}|{id}"),
            object_type: t.into(),
            asset_id: String::new(),
            center: [x, 0.5, z],
            aabb_size: [1.0, 1.0, 0.6],
            rotation_y_deg: 0.0,
            room_id: None,
            parent: None,
            structural: false,
        }
    }

    fn entry(id: u64, t: &str, x: f64, z: f64) -> ObjectMemoryEntry {
        ObjectMemoryEntry::seen_once(id, t, [x - 0.4, z - 0.3, x + 0.4, z + 0.3], 0.5)
    }

    #[test]
    fn scores_follow_the_definitions() {
        let scene = SceneInfo {
            house_id: "h".into(),
            rooms: vec![],
            objects: vec![
                gt(1, "Sofa", 0.0, 0.0),
                gt(2, "Chair", 3.0, 0.0),
                gt(3, "Cup", 6.0, 0.0),
            ],
            navigable_area_m2: 0.0,
            bounds_xz: [0.0, 0.0, 1.0, 1.0],
        };
        let visible = BTreeMap::from([(1, 5000), (2, 900), (3, 30)]);
        let memory = vec![
            entry(1, "Sofa", 0.1, 0.0),
            entry(2, "Sofa", 0.3, 0.1),   // a duplicate of the sofa
            entry(3, "Table", 9.0, 9.0),  // a false positive
            entry(4, "Cup", 6.05, 0.0),   // a small object, found
            entry(5, "Window", 2.0, 2.0), // structural: not scored
        ];
        let c = score_objects(&memory, &scene, &visible, &EvalConfig::default());
        assert_eq!((c.entries, c.true_positives, c.duplicates), (4, 2, 1));
        assert_eq!(
            (c.eligible, c.recalled),
            (2, 1),
            "the chair was missed; the cup is small"
        );
        let s = c.scores();
        assert!((s.precision - 0.5).abs() < 1e-12);
        assert!((s.recall - 0.5).abs() < 1e-12);
        assert!((s.center_error_m - 0.075).abs() < 1e-9);
    }
}
