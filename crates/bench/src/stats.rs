//! Statistics of dataset splits (`tpmddn dataset stats`).

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

use crate::episode::Split;

/// The statistics of one split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitStats {
    /// The split's name.
    pub split: String,
    /// Episodes.
    pub episodes: usize,
    /// Distinct houses.
    pub houses: usize,
    /// Subtasks over all episodes.
    pub subtasks: usize,
    /// Distinct demand ids.
    pub demands: usize,
    /// Distinct object types satisfying some subtask (the union of the subtasks' G).
    pub object_types: usize,
    /// Distinct object types of the satisfying objects actually present.
    pub present_object_types: usize,
    /// ProcTHOR asset split of the houses.
    pub asset_split: String,
    /// Generator seed range of the houses, `[start, end)`.
    pub seed_range: [u64; 2],
    /// Step budget Len_max.
    pub max_steps: u32,
    /// Mean rooms per house.
    pub mean_rooms: f64,
    /// Mean oracle steps per episode.
    pub mean_oracle_steps: f64,
    /// Most oracle steps of an episode.
    pub max_oracle_steps: u32,
    /// Mean words per instruction.
    pub mean_instruction_words: f64,
    /// Demands this split shares with `train` (0 for `val`, `test`, `test-long`).
    pub demands_shared_with_train: usize,
}

/// The statistics of `split`; `train` is the train split to compare demand ids with.
pub fn split_stats(split: &Split, train: Option<&Split>) -> SplitStats {
    let eps = &split.episodes;
    let n = eps.len().max(1) as f64;
    let demands = split.demand_ids();
    let object_types: BTreeSet<&str> = eps
        .iter()
        .flat_map(|e| {
            e.subtasks
                .iter()
                .flat_map(|s| s.object_types.iter().map(String::as_str))
        })
        .collect();
    let present: BTreeSet<&str> = eps
        .iter()
        .flat_map(|e| {
            e.subtasks
                .iter()
                .flat_map(|s| s.objects.iter().map(|o| o.object_type.as_str()))
        })
        .collect();
    let houses: BTreeSet<(&str, u32)> = eps
        .iter()
        .map(|e| (e.house.house_id.as_str(), e.house.rooms))
        .collect();
    let shared = match train {
        Some(t) if t.header.split != split.header.split => {
            let td = t.demand_ids();
            demands.intersection(&td).count()
        }
        _ => 0,
    };
    SplitStats {
        split: split.header.split.clone(),
        episodes: eps.len(),
        houses: houses.len(),
        subtasks: eps.iter().map(|e| e.subtasks.len()).sum(),
        demands: demands.len(),
        object_types: object_types.len(),
        present_object_types: present.len(),
        asset_split: split.header.settings.asset_split.clone(),
        seed_range: [
            split.header.settings.seed_start,
            split.header.settings.seed_end,
        ],
        max_steps: split.header.settings.max_steps,
        mean_rooms: houses.iter().map(|h| f64::from(h.1)).sum::<f64>() / houses.len().max(1) as f64,
        mean_oracle_steps: eps.iter().map(|e| f64::from(e.oracle_steps)).sum::<f64>() / n,
        max_oracle_steps: eps.iter().map(|e| e.oracle_steps).max().unwrap_or(0),
        mean_instruction_words: eps
            .iter()
            .map(|e| e.instruction.split_whitespace().count() as f64)
            .sum::<f64>()
            / n,
        demands_shared_with_train: shared,
    }
}
