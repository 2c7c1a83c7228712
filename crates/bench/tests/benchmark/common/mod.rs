//! Shared helpers: the small demand fixture and mini splits generated from it.
use std::path::PathBuf;

use tpmddn_bench::DemandCatalogue;
use tpmddn_bench::episode::Split;
use tpmddn_bench::generate::{
    DemandPool, GenerationSettings, SplitPlan, generate_split, standard_splits,
};
use tpmddn_simulator::Catalogue;

/// The fixture catalogue (60 demands).
pub fn fixture_demands() -> DemandCatalogue {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/demands.jsonl");
    DemandCatalogue::load(&path, Catalogue::embedded().object_types()).expect("fixture loads")
}

/// The standard split plans, shrunk to a few episodes each.
pub fn mini_plans() -> Vec<SplitPlan> {
    standard_splits()
        .into_iter()
        .map(|mut p| {
            p.episodes = match p.name.as_str() {
                "train" => 8,
                "test-long" => 3,
                _ => 5,
            };
            p
        })
        .collect()
}

/// Generates the mini splits from the fixture.
pub fn mini_splits() -> Vec<Split> {
    let demands = fixture_demands();
    mini_plans()
        .iter()
        .map(|p| {
            generate_split(
                p,
                &demands,
                Catalogue::embedded(),
                &GenerationSettings::default(),
                &mut |_| {},
            )
            .expect("mini split generates")
            .0
        })
        .collect()
}

/// The committed dataset folder.
pub fn committed_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1")
}

/// The committed demand catalogue.
pub fn committed_demands_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/demands/demands.jsonl")
}

/// Whether a pool name is the expected one for a split.
pub fn pool_of(split: &str) -> DemandPool {
    match split {
        "train" => DemandPool::Train,
        "val" => DemandPool::Val,
        _ => DemandPool::Test,
    }
}
