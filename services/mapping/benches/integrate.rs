//! Integrating one 12-view panorama (300×300, a generated val house) with MASMap, on one
//! thread: the perception alone (ground-truth detections, clouds, os*/ros* accumulation, 2D
//! objects, grid points), and the whole integration into a memory bank (fusion with the
//! episode's memory, grids, one transaction) on in-memory SQLite and on a SQLite file (WAL).
//!
//! `cargo bench -p tpmddn-mapping --bench integrate`

mod common;

use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use tpmddn_core::memory::{MemoryBank, NewEpisode};
use tpmddn_core::perception::{Mapper, MappingSettings};
use tpmddn_mapping::detectors::{GT_MIN_PIXELS, ground_truth_detections};
use tpmddn_mapping::{MappingEngine, observe};
use tpmddn_memory::SqlMemoryBank;

fn bench(c: &mut Criterion) {
    let frames = common::panorama();
    let settings = MappingSettings::default();
    let detections: Vec<_> = frames
        .iter()
        .map(|f| ground_truth_detections(f, GT_MIN_PIXELS))
        .collect();
    let mut group = c.benchmark_group("masmap_12_view_panorama");
    group.sample_size(30);
    group.bench_function("perception_given_detections", |b| {
        b.iter(|| observe(&frames, &detections, &settings))
    });
    group.bench_function("ground_truth_detector_and_perception", |b| {
        b.iter(|| {
            let d: Vec<_> = frames
                .iter()
                .map(|f| ground_truth_detections(f, GT_MIN_PIXELS))
                .collect();
            observe(&frames, &d, &settings)
        })
    });
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let dir = tempfile::tempdir().expect("temp dir");
    let file_url = format!("sqlite://{}", dir.path().join("bench.db").display());
    for (name, url) in [
        ("integrate_sqlite_memory", "sqlite::memory:"),
        ("integrate_sqlite_file_wal", file_url.as_str()),
    ] {
        let bank: Arc<dyn MemoryBank> =
            Arc::new(rt.block_on(SqlMemoryBank::connect(url)).expect("bank"));
        rt.block_on(bank.create_episode(NewEpisode {
            episode_id: "bench".into(),
            house_id: "gen".into(),
            instruction: String::new(),
        }))
        .expect("episode");
        let engine = MappingEngine::new(bank);
        let mut step = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                step += 1;
                rt.block_on(engine.integrate("bench", step, &frames, &settings))
                    .expect("integrate")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
