//! What several integration tests set up the same way: the val split and in-process services
//! over an in-memory SQLite memory bank.

// Each test binary compiles this module and uses a part of it.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Arc;

use tpmddn_bench::Split;
use tpmddn_core::decision::Reasoner;
use tpmddn_core::memory::MemoryBank;
use tpmddn_core::planning::Planner;
use tpmddn_mapping::MappingEngine;
use tpmddn_memory::SqlMemoryBank;
use tpmddn_orchestrator::agent::Services;
use tpmddn_planner::DetectionPolicy;
use tpmddn_simulator::Catalogue;

/// The repository's val split.
pub fn val_split() -> Split {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1/val.jsonl");
    Split::load(&path, Catalogue::embedded().object_types()).expect("the val split loads")
}

/// MASMap, the fast policy and a fresh in-memory SQLite memory bank, with `reasoner` and
/// `planner` (real ones or test doubles).
pub async fn in_memory_services(
    reasoner: Arc<dyn Reasoner>,
    planner: Arc<dyn Planner>,
) -> Services {
    let bank: Arc<dyn MemoryBank> = Arc::new(
        SqlMemoryBank::connect("sqlite::memory:")
            .await
            .expect("bank"),
    );
    Services {
        mapper: Arc::new(MappingEngine::new(bank.clone())),
        reasoner,
        planner,
        policy: Arc::new(DetectionPolicy::default()),
        bank,
    }
}
