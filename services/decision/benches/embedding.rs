//! Embedding latency of the embedded backend (all-MiniLM-L6-v2 on the CPU with candle):
//! one short sentence, one long subtask, a batch of 8, and a full type ranking (embedding plus
//! scoring the 109 types). Prints a note and measures nothing when the model is absent.
//!
//! `cargo bench -p tpmddn-decision --bench embedding`

use std::sync::Arc;

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use tpmddn_decision::{EmbeddedBackend, EmbeddedConfig, InMemoryCallLog, ModelFiles};

fn embedding(c: &mut Criterion) {
    let config = EmbeddedConfig::default();
    if let Err(e) = ModelFiles::in_dir(&config.model_dir) {
        eprintln!("SKIPPED embedding benchmarks: {e}");
        return;
    }
    let backend = match EmbeddedBackend::load(config, Arc::new(InMemoryCallLog::default())) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("SKIPPED embedding benchmarks: the model does not load: {e}");
            return;
        }
    };
    let embedder = backend.embedder();
    let short = "I am thirsty";
    let long = "Set up a cozy entertainment corner with comfortable seating and media devices for a family movie night";
    let batch: Vec<String> = (0..8)
        .map(|i| format!("subtask number {i}: prepare something warm to eat in the kitchen"))
        .collect();
    let batch_refs: Vec<&str> = batch.iter().map(String::as_str).collect();

    let mut group = c.benchmark_group("embedding");
    group.sample_size(30);
    group.bench_function("embed_short_sentence", |b| {
        b.iter(|| embedder.embed_one(black_box(short)))
    });
    group.bench_function("embed_long_subtask", |b| {
        b.iter(|| embedder.embed_one(black_box(long)))
    });
    group.bench_function("embed_batch_of_8", |b| {
        b.iter(|| embedder.embed(black_box(&batch_refs)))
    });
    let query = embedder.embed_one(long).unwrap_or_default();
    group.bench_function("score_109_types", |b| {
        b.iter(|| backend.index().rank(black_box(&query)))
    });
    group.finish();
}

criterion_group!(benches, embedding);
criterion_main!(benches);
