//! Criterion benchmarks of the simulator on a generated 8-room house: one 300×300 RGB + depth +
//! segmentation frame, one step, one 12-view panorama, one house generation.
//!
//! Run: `cargo bench -p tpmddn-simulator --bench simulator`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tpmddn_core::Action;
use tpmddn_core::scene::{AgentConfig, SceneSource, SessionSpec};
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::generator::{GeneratorConfig, generate_house};
use tpmddn_simulator::render::FrameBuffers;
use tpmddn_simulator::{Catalogue, SimulatorEngine};

const SEED: u64 = 2024;

fn eight_rooms() -> SceneSource {
    SceneSource::Generated {
        seed: SEED,
        rooms: Some(8),
        asset_split: None,
    }
}

fn bench(c: &mut Criterion) {
    let agent = AgentConfig::default();
    let engine = SimulatorEngine::default();
    let house = engine.prepare(&eight_rooms(), &agent).expect("house");
    eprintln!(
        "house: {} rooms, {} objects, {} triangles, {:.1} m² navigable",
        house.scene.rooms.len(),
        house.scene.items().count(),
        house.renderer.triangle_count(),
        house.grid.free_area_m2()
    );
    // Frames from 24 navigable poses spread over the house, cycling.
    let poses: Vec<_> = (0..24)
        .filter_map(|s| house.random_pose(s, 30.0, &agent))
        .collect();
    let mut buffers = FrameBuffers::new(agent.width, agent.height);
    let mut k = 0;
    c.bench_function("frame_300x300_rgb_depth_seg", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            black_box(house.frame(&poses[k], &agent, &mut buffers))
        })
    });
    let camera_only = |house: &PreparedHouse, k: usize, buffers: &mut FrameBuffers| {
        house
            .renderer
            .render(&PreparedHouse::camera(&poses[k], &agent), buffers);
    };
    c.bench_function("render_only_300x300", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            camera_only(&house, k, &mut buffers);
            black_box(buffers.depth_m[0])
        })
    });
    let session = engine
        .open(SessionSpec {
            scene: eight_rooms(),
            agent,
            start_pose: None,
            start_seed: 1,
        })
        .expect("session");
    let id = session.session_id;
    let actions = [
        Action::MoveAhead,
        Action::RotateRight,
        Action::MoveAhead,
        Action::RotateLeft,
    ];
    let mut a = 0;
    c.bench_function("step", |b| {
        b.iter(|| {
            a = (a + 1) % actions.len();
            black_box(engine.step_session(&id, actions[a]).expect("step"))
        })
    });
    c.bench_function("panorama_12_views", |b| {
        b.iter(|| black_box(engine.panorama_session(&id).expect("panorama")))
    });
    let config = GeneratorConfig {
        rooms: Some(8),
        asset_split: None,
    };
    let mut seed = 0;
    c.bench_function("generate_house_8_rooms", |b| {
        b.iter(|| {
            seed += 1;
            black_box(generate_house(seed, &config, Catalogue::embedded()).expect("house"))
        })
    });
    c.bench_function("prepare_house_8_rooms", |b| {
        b.iter(|| {
            seed += 1;
            let h = generate_house(seed, &config, Catalogue::embedded()).expect("house");
            let s = tpmddn_simulator::scene::Scene::from_house("bench", &h, Catalogue::embedded())
                .expect("scene");
            black_box(PreparedHouse::new(s, agent.radius_m, agent.grid_cell_m))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(4)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
