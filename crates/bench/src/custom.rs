//! Houses for episodes a caller makes up (the episodes API's custom runs): the house prepared
//! for the agent, a start pose checked or drawn among its navigable cells, the objects that
//! satisfy a goal and the room a point lies in.
//!
//! Frames and units: the AI2-THOR world frame (floor x–z, metres; yaw in degrees about +y,
//! 0 faces +z).

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use tpmddn_core::AgentPose;
use tpmddn_core::scene::{AgentConfig, SceneSource};
use tpmddn_simulator::catalogue::AssetSplit;
use tpmddn_simulator::engine::PreparedHouse;

use crate::agents::HouseSource;
use crate::episode::{EpisodeHouse, TargetObject};
use crate::error::BenchError;

impl EpisodeHouse {
    /// The generated house for `seed` and `rooms` with assets of the split named
    /// `asset_split` (`train`, `val`, `test`); an unknown name is an error saying which names
    /// there are.
    pub fn generated(seed: u64, rooms: u32, asset_split: &str) -> Result<Self, String> {
        let split = asset_split
            .parse::<AssetSplit>()
            .map_err(|e| e.to_string())?;
        Ok(EpisodeHouse::new(seed, rooms, split))
    }
}

/// An episode's house with the simulator's preparation of it for one agent (scene, collision
/// world, navigable grid).
pub struct PreparedEpisodeHouse {
    /// The house as an episode records it.
    pub house: EpisodeHouse,
    prepared: Arc<PreparedHouse>,
}

impl PreparedEpisodeHouse {
    /// `house` as `houses` prepares it for `agent`.
    pub fn prepare(
        houses: &dyn HouseSource,
        house: EpisodeHouse,
        agent: &AgentConfig,
    ) -> Result<Self, BenchError> {
        let prepared = houses.house(&house, agent)?;
        Ok(PreparedEpisodeHouse { house, prepared })
    }

    /// The house of a `scene` that is not generated (a house JSON, an iTHOR room) as `houses`
    /// prepares it for `agent`, its house id and room count the simulator's.
    pub fn prepare_scene(
        houses: &dyn HouseSource,
        scene: SceneSource,
        agent: &AgentConfig,
    ) -> Result<Self, BenchError> {
        let mut house = EpisodeHouse::of_scene(scene, String::new(), 0);
        let prepared = houses.house(&house, agent)?;
        house.house_id = prepared.scene.house_id.clone();
        house.rooms = prepared.scene.rooms.len() as u32;
        Ok(PreparedEpisodeHouse { house, prepared })
    }

    /// Why an agent of `agent`'s body cannot stand at `pose` (world frame) in the house, if it
    /// cannot.
    pub fn pose_error(&self, pose: &AgentPose, agent: &AgentConfig) -> Option<String> {
        self.prepared.pose_error(pose, agent)
    }

    /// A navigable cell centre of the house's navigable grid drawn with `seed`, facing a
    /// multiple of 30° (world frame); `None` when no cell is navigable.
    pub fn random_start(&self, seed: u64) -> Option<AgentPose> {
        let grid = &self.prepared.grid;
        let free: Vec<(usize, usize)> = (0..grid.rows)
            .flat_map(|r| (0..grid.cols).map(move |c| (c, r)))
            .filter(|&(c, r)| grid.is_free(c, r))
            .collect();
        if free.is_empty() {
            return None;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (c, r) = free[rng.random_range(0..free.len())];
        let [x, z] = grid.center_of(c, r);
        Some(AgentPose::new(
            x,
            z,
            f64::from(rng.random_range(0..12u32)) * 30.0,
        ))
    }

    /// The house's objects of any of the AI2-THOR `object_types`, in the scene's order.
    pub fn objects_of_types(&self, object_types: &[String]) -> Vec<TargetObject> {
        self.prepared
            .scene
            .objects
            .iter()
            .filter(|o| object_types.contains(&o.object_type))
            .map(TargetObject::from)
            .collect()
    }

    /// The id of the room holding the floor point (`x`, `z`), metres, if one does.
    pub fn room_at(&self, x: f64, z: f64) -> Option<String> {
        self.prepared.scene.room_at(x, z).map(|r| r.id.clone())
    }
}
