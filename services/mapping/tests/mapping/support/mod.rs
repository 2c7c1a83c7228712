//! Test support: simulator houses as evaluation houses, a mapper over a memory bank.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use async_trait::async_trait;
use tpmddn_core::memory::{MemoryBank, NewEpisode};
use tpmddn_core::perception::Mapper;
use tpmddn_core::scene::{AgentConfig, SceneInfo, SceneSource};
use tpmddn_core::{AgentPose, CoreError, Frame};
use tpmddn_mapping::MappingEngine;
use tpmddn_mapping::eval::{EvalHouse, EvalMapper};
use tpmddn_simulator::SimulatorEngine;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::render::FrameBuffers;

/// A generated house of the simulator with its ground truth.
pub struct SimHouse {
    pub house: Arc<PreparedHouse>,
    pub agent: AgentConfig,
}

impl SimHouse {
    /// The generated house of `seed` (val assets).
    pub fn generated(sim: &SimulatorEngine, seed: u64) -> SimHouse {
        let agent = AgentConfig::default();
        let house = sim
            .prepare(
                &SceneSource::Generated {
                    seed,
                    rooms: None,
                    asset_split: Some("val".into()),
                },
                &agent,
            )
            .unwrap();
        SimHouse { house, agent }
    }
}

impl EvalHouse for SimHouse {
    fn scene_info(&self) -> SceneInfo {
        self.house.scene.info(self.house.grid.free_area_m2())
    }
    fn panorama(&self, pose: &AgentPose) -> Vec<Frame> {
        let mut buffers = FrameBuffers::new(self.agent.width, self.agent.height);
        let n = self.agent.panorama_views;
        (0..n)
            .map(|k| {
                let p = AgentPose::new(
                    pose.x,
                    pose.z,
                    pose.yaw_deg + 360.0 * f64::from(k) / f64::from(n),
                );
                self.house.frame(&p, &self.agent, &mut buffers)
            })
            .collect()
    }
    fn navigable(&self, x: f64, z: f64) -> bool {
        let g = &self.house.grid;
        g.cell_of(x, z).is_some_and(|(c, r)| g.is_free(c, r))
    }
    fn random_pose(&self, seed: u64) -> Option<AgentPose> {
        self.house
            .random_pose(seed, self.agent.rotate_step_deg, &self.agent)
    }
}

/// A mapping engine and its bank, making fresh episodes.
pub struct EngineMapper {
    pub engine: MappingEngine,
    pub bank: Arc<dyn MemoryBank>,
}

static EPISODES: AtomicU64 = AtomicU64::new(1);

#[async_trait]
impl EvalMapper for EngineMapper {
    fn mapper(&self) -> &dyn Mapper {
        &self.engine
    }
    async fn new_episode(&self, house_id: &str) -> Result<String, CoreError> {
        let id = format!(
            "eval-{}-{}-{}",
            std::process::id(),
            EPISODES.fetch_add(1, Ordering::Relaxed),
            house_id
        );
        self.bank
            .create_episode(NewEpisode {
                episode_id: id.clone(),
                house_id: house_id.into(),
                instruction: String::new(),
            })
            .await?;
        Ok(id)
    }
}
