//! The in-process wiring of AWMSystem's services: one memory bank (SQLite by default), MASMap
//! with the ground-truth and the seeded noisy detector, the embedded reasoner, the affordance
//! planner and the detection policy. `tpmddn serve orchestrator` wires gRPC clients of the same
//! ports instead.

use std::path::PathBuf;
use std::sync::Arc;

use tpmddn_core::CoreError;
use tpmddn_core::decision::{CallLog, Reasoner};
use tpmddn_core::memory::MemoryBank;
use tpmddn_core::perception::Mapper;
use tpmddn_decision::{DecisionService, EmbeddedBackend, EmbeddedConfig, MemoryBankStore};
use tpmddn_mapping::{MappingEngine, NOISY, NoiseConfig, NoisyDetector};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_planner::{AffordancePlanner, DetectionPolicy};

use crate::agent::Services;

/// What the in-process services need.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalConfig {
    /// The memory bank URL (`sqlite://FILE?mode=rwc`, `sqlite::memory:`, `postgres://...`).
    pub database_url: String,
    /// The embedded reasoner's model directory (installed by `tpmddn models install`).
    pub model_dir: PathBuf,
    /// Seed of the noisy detector.
    pub noise_seed: u64,
}

/// The reasoner backend names the local wiring offers.
pub fn local_reasoner_backends() -> Vec<String> {
    vec![tpmddn_decision::embedded::BACKEND_NAME.to_string()]
}

/// The segmenters the local wiring offers.
pub fn local_segmenters() -> Vec<String> {
    vec![tpmddn_mapping::GROUND_TRUTH.to_string(), NOISY.to_string()]
}

/// MASMap in process over `bank`: the ground-truth detector by default, the seeded noisy one
/// by name.
pub fn local_mapper(bank: Arc<dyn MemoryBank>, noise_seed: u64) -> Arc<dyn Mapper> {
    let noise = NoisyDetector::new(NoiseConfig {
        seed: noise_seed,
        ..NoiseConfig::default()
    });
    Arc::new(MappingEngine::new(bank).with_detector(NOISY, Arc::new(noise)))
}

/// The embedded reasoner in process, its calls recorded in `bank`.
pub fn local_reasoner(
    bank: Arc<dyn MemoryBank>,
    model_dir: PathBuf,
) -> Result<Arc<dyn Reasoner>, CoreError> {
    let log: Arc<dyn CallLog> = Arc::new(MemoryBankStore::new(bank));
    let embedded = EmbeddedBackend::load(
        EmbeddedConfig {
            model_dir,
            ..EmbeddedConfig::default()
        },
        log,
    )
    .map_err(|e| CoreError::unavailable(format!("loading the embedded reasoner: {e}")))?;
    Ok(Arc::new(DecisionService::new(
        tpmddn_decision::embedded::BACKEND_NAME,
        Arc::new(embedded),
    )))
}

/// Opens the memory bank and builds every service in process. The reasoner's calls are
/// recorded in the memory bank.
pub async fn local_services(config: &LocalConfig) -> Result<Services, CoreError> {
    let bank: Arc<dyn MemoryBank> = Arc::new(
        SqlMemoryBank::connect(&config.database_url)
            .await
            .map_err(CoreError::from)?,
    );
    Ok(Services {
        mapper: local_mapper(bank.clone(), config.noise_seed),
        reasoner: local_reasoner(bank.clone(), config.model_dir.clone())?,
        planner: Arc::new(AffordancePlanner),
        policy: Arc::new(DetectionPolicy::default()),
        bank,
    })
}
