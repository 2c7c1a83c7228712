//! MASMap against the simulator's ground truth in generated houses (val assets): panoramas at
//! several random navigable poses per house.

mod support;

use std::sync::Arc;

use tpmddn_core::memory::MemoryBank;
use tpmddn_core::perception::MappingSettings;
use tpmddn_mapping::eval::{EvalConfig, EvalCounts, eval_poses, evaluate_house};
use tpmddn_mapping::{MappingEngine, NOISY, NoiseConfig, NoisyDetector};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_simulator::SimulatorEngine;

use support::{EngineMapper, SimHouse};

const HOUSES: [u64; 3] = [11, 12, 13];
const POSES: usize = 4;

async fn run(noisy: bool) -> EvalCounts {
    let bank: Arc<dyn MemoryBank> =
        Arc::new(SqlMemoryBank::connect("sqlite::memory:").await.unwrap());
    let noise = NoisyDetector::new(NoiseConfig {
        seed: 5,
        ..NoiseConfig::default()
    });
    let engine = MappingEngine::new(bank.clone()).with_detector(NOISY, Arc::new(noise));
    let mapper = EngineMapper { engine, bank };
    let settings = MappingSettings {
        segmenter: if noisy { NOISY.into() } else { String::new() },
        ..MappingSettings::default()
    };
    let sim = SimulatorEngine::default();
    let config = EvalConfig::default();
    let mut total = EvalCounts::default();
    for seed in HOUSES {
        let house = SimHouse::generated(&sim, seed);
        let poses = eval_poses(&house, None, POSES, seed);
        let e = evaluate_house(
            &house,
            &mapper,
            &poses,
            &settings,
            noisy.then_some(&noise),
            &config,
        )
        .await
        .unwrap();
        println!(
            "{} ({}): {:?}",
            e.house_id,
            if noisy { "noisy" } else { "ground-truth" },
            e.scores
        );
        total.add(&e.counts);
    }
    println!(
        "{}: {:?} {:?}",
        if noisy { "noisy" } else { "ground-truth" },
        total.scores(),
        total
    );
    total
}

#[tokio::test]
async fn ground_truth_detector_builds_an_accurate_object_memory_and_grid() {
    let s = run(false).await.scores();
    assert!(s.precision >= 0.95, "{s:?}");
    assert!(s.recall >= 0.90, "{s:?}");
    assert!(s.center_error_m <= 0.3, "{s:?}");
    assert_eq!(s.duplicates, 0, "{s:?}");
    assert!(s.grid_agreement >= 0.95, "{s:?}");
}

#[tokio::test]
async fn noisy_detector_figures_are_reported() {
    let s = run(true).await.scores();
    println!(
        "noisy detector: precision {:.3} recall {:.3} centre error {:.3} m duplicates {} grid agreement {:.3}",
        s.precision, s.recall, s.center_error_m, s.duplicates, s.grid_agreement
    );
}
