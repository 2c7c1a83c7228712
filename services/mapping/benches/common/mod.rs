//! What the mapping benches share: a 12-view panorama rendered in a generated val house.

use tpmddn_core::Frame;
use tpmddn_core::scene::{AgentConfig, SceneSource};
use tpmddn_simulator::SimulatorEngine;
use tpmddn_simulator::render::FrameBuffers;

/// A 12-view panorama (300×300, 30° apart) from a random pose of generated val house 21.
pub fn panorama() -> Vec<Frame> {
    let sim = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let house = sim
        .prepare(
            &SceneSource::Generated {
                seed: 21,
                rooms: None,
                asset_split: Some("val".into()),
            },
            &agent,
        )
        .expect("house");
    let pose = house.random_pose(100, 30.0, &agent).expect("pose");
    let mut buffers = FrameBuffers::new(agent.width, agent.height);
    (0..12)
        .map(|k| {
            let p = tpmddn_core::AgentPose::new(pose.x, pose.z, pose.yaw_deg + 30.0 * k as f64);
            house.frame(&p, &agent, &mut buffers)
        })
        .collect()
}
