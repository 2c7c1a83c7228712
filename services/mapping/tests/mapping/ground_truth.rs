//! MASMap against the simulator's ground truth in generated houses (val assets): panoramas at
//! several random navigable poses per house.

use std::sync::Arc;

use tpmddn_core::memory::MemoryBank;
use tpmddn_core::perception::MappingSettings;
use tpmddn_mapping::eval::{EvalConfig, EvalCounts, eval_poses, evaluate_house};
use tpmddn_mapping::{MappingEngine, NOISY, NoiseConfig, NoisyDetector};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_simulator::SimulatorEngine;

use crate::support::{EngineMapper, SimHouse};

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

/// The min-sightings filter: objects seen in one view, below the confirmed score, stay in the
/// memory bank but are not served; certain ones (score 1) and ones seen twice are.
#[tokio::test]
async fn objects_seen_once_are_held_back_unless_certain() {
    use tpmddn_core::memory::{MapUpdate, NewEpisode, ObjectMemoryEntry};
    use tpmddn_core::perception::Mapper;

    let bank: Arc<dyn MemoryBank> =
        Arc::new(SqlMemoryBank::connect("sqlite::memory:").await.unwrap());
    bank.create_episode(NewEpisode {
        episode_id: "e".into(),
        house_id: "gen".into(),
        instruction: String::new(),
    })
    .await
    .unwrap();
    let entry = |class: &str, x: f64, score: f32, observations: u32| ObjectMemoryEntry {
        object_id: 0,
        object_class: class.into(),
        center_xz: [x, 0.0],
        bbox_xz: [x - 0.2, -0.2, x + 0.2, 0.2],
        center_y: 0.5,
        score,
        observations,
        first_seen_step: 0,
        last_seen_step: 0,
    };
    let snap = bank.map_snapshot("e").await.unwrap();
    bank.commit_map(
        "e",
        MapUpdate {
            expected_revision: snap.revision,
            objects: vec![
                entry("Chair", 0.0, 0.6, 1),
                entry("Sofa", 2.0, 0.6, 2),
                entry("Cup", 4.0, 1.0, 1),
            ],
            layers: Vec::new(),
            removed: Vec::new(),
        },
    )
    .await
    .unwrap();
    let classes = |objects: Vec<ObjectMemoryEntry>| -> Vec<String> {
        let mut c: Vec<String> = objects.into_iter().map(|o| o.object_class).collect();
        c.sort();
        c
    };
    let engine = MappingEngine::new(bank.clone());
    assert_eq!(
        engine.min_sightings(),
        tpmddn_mapping::DEFAULT_MIN_SIGHTINGS
    );
    assert_eq!(
        classes(engine.objects("e", &[]).await.unwrap()),
        ["Cup", "Sofa"]
    );
    let everything = MappingEngine::new(bank.clone()).with_min_sightings(1);
    assert_eq!(
        classes(everything.objects("e", &[]).await.unwrap()),
        ["Chair", "Cup", "Sofa"]
    );
    let strict = MappingEngine::new(bank.clone())
        .with_min_sightings(2)
        .with_confirmed_score(1.5);
    assert_eq!(classes(strict.objects("e", &[]).await.unwrap()), ["Sofa"]);
    assert_eq!(bank.objects("e", &[]).await.unwrap().len(), 3);
}
