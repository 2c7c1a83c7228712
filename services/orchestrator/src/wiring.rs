//! The in-process wiring of AWMSystem's services: one memory bank (SQLite by default), MASMap
//! with the ground-truth and the seeded noisy detector, the embedded reasoner, the affordance
//! planner and the detection policy. `tpmddn serve orchestrator` wires gRPC clients of the same
//! ports instead.

use std::path::PathBuf;
use std::sync::Arc;

use tpmddn_bench::episode::Dataset;
use tpmddn_core::CoreError;
use tpmddn_core::decision::{CallLog, Reasoner};
use tpmddn_core::memory::MemoryBank;
use tpmddn_core::perception::Mapper;
use tpmddn_decision::{
    DecisionService, EmbeddedBackend, EmbeddedConfig, MemoryBankStore, TypeOracle,
};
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
    /// Labels for the [`ORACLE_TYPES_BACKEND`] reasoner backend (a diagnostic ablation that
    /// reads the dataset's ground-truth types; see [`dataset_type_oracle`]); `None`, the
    /// default, offers only the embedded reasoner.
    pub type_oracle: Option<Arc<TypeOracle>>,
}

/// The reasoner backend that is the embedded one with the dataset's ground-truth types ranked
/// first for each subtask: a diagnostic ablation (how far the agents get when the reasoner
/// knows which types satisfy each demand), named as such in every report, never a result.
pub const ORACLE_TYPES_BACKEND: &str = "oracle-types";

/// The ground-truth labels of every subtask of `dataset`'s episodes (clause text and its
/// satisfying object types), for [`ORACLE_TYPES_BACKEND`].
pub fn dataset_type_oracle(dataset: &Dataset) -> TypeOracle {
    let subtasks: Vec<&tpmddn_bench::episode::SubtaskSpec> = dataset
        .split_names()
        .into_iter()
        .filter_map(|name| dataset.split(name))
        .flat_map(|s| s.episodes.iter())
        .flat_map(|e| e.subtasks.iter())
        .collect();
    TypeOracle::new(
        subtasks
            .iter()
            .map(|t| (t.text.as_str(), t.object_types.as_slice())),
    )
}

/// The reasoner backend names the local wiring offers under `config`.
pub fn local_reasoner_backends(config: &LocalConfig) -> Vec<String> {
    let mut names = vec![tpmddn_decision::embedded::BACKEND_NAME.to_string()];
    if config.type_oracle.is_some() {
        names.push(ORACLE_TYPES_BACKEND.to_string());
    }
    names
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

/// The embedded reasoner in process, its calls recorded in `bank`; with `type_oracle` also
/// the [`ORACLE_TYPES_BACKEND`] (sharing the model).
pub fn local_reasoner(
    bank: Arc<dyn MemoryBank>,
    model_dir: PathBuf,
    type_oracle: Option<Arc<TypeOracle>>,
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
    let oracle = type_oracle.map(|o| embedded.with_type_oracle(o));
    let mut service =
        DecisionService::new(tpmddn_decision::embedded::BACKEND_NAME, Arc::new(embedded));
    if let Some(oracle) = oracle {
        service = service.with_backend(ORACLE_TYPES_BACKEND, Arc::new(oracle));
    }
    Ok(Arc::new(service))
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
        reasoner: local_reasoner(
            bank.clone(),
            config.model_dir.clone(),
            config.type_oracle.clone(),
        )?,
        planner: Arc::new(AffordancePlanner),
        policy: Arc::new(DetectionPolicy::default()),
        bank,
    })
}

/// The services of [`local_services`], each served over gRPC on a loopback port of its own
/// (simulator, mapping, decision, planner), and clients of them: the distributed wiring on one
/// machine, to measure what the transport costs. Returns the services and the simulator
/// client; the servers run until the runtime stops.
pub async fn loopback_services(
    config: &LocalConfig,
) -> Result<(Services, Arc<dyn tpmddn_core::ports::Simulator>), CoreError> {
    use tpmddn_proto::decision::{DecisionClient, decision_router};
    use tpmddn_proto::mapping::{MappingClient, mapping_router};
    use tpmddn_proto::planner::{PlannerClient, PolicyClient, planner_router};
    use tpmddn_proto::server::{simulator_router, spawn_on_loopback};
    use tpmddn_proto::simulator::SimulatorClient;

    async fn serve(router: tonic::transport::server::Router) -> Result<String, CoreError> {
        let addr = spawn_on_loopback(router)
            .await
            .map_err(|e| CoreError::unavailable(format!("serving on a loopback port: {e}")))?;
        Ok(format!("http://{addr}"))
    }
    let serve_error = |e: tpmddn_proto::server::ServeError| CoreError::internal(e.to_string());

    let local = local_services(config).await?;
    let simulator = Arc::new(tpmddn_simulator::SimulatorEngine::default());
    let sim = serve(simulator_router(simulator).await.map_err(serve_error)?.0).await?;
    let map = serve(
        mapping_router(local.mapper.clone())
            .await
            .map_err(serve_error)?
            .0,
    )
    .await?;
    let dec = serve(
        decision_router(local.reasoner.clone())
            .await
            .map_err(serve_error)?
            .0,
    )
    .await?;
    let plan = serve(
        planner_router(local.planner.clone(), local.policy.clone())
            .await
            .map_err(serve_error)?
            .0,
    )
    .await?;
    let services = Services {
        mapper: Arc::new(MappingClient::connect(&map).await?),
        reasoner: Arc::new(DecisionClient::connect(&dec).await?),
        planner: Arc::new(PlannerClient::connect(&plan).await?),
        policy: Arc::new(PolicyClient::connect(&plan).await?),
        bank: local.bank,
    };
    let simulator: Arc<dyn tpmddn_core::ports::Simulator> =
        Arc::new(SimulatorClient::connect(&sim).await?);
    Ok((services, simulator))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tpmddn_bench::episode::Split;

    #[test]
    fn the_dataset_oracle_labels_every_subtask_with_its_ground_truth_types() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1/val.jsonl");
        let split = Split::load(
            &path,
            tpmddn_simulator::Catalogue::embedded().object_types(),
        )
        .expect("the val split loads");
        let subtasks: Vec<_> = split
            .episodes
            .iter()
            .flat_map(|e| e.subtasks.clone())
            .collect();
        let oracle = dataset_type_oracle(&Dataset::new([split]));
        assert_eq!(oracle.len(), subtasks.len());
        for t in &subtasks {
            assert_eq!(
                oracle.types_for(&t.text),
                Some(t.object_types.as_slice()),
                "{}",
                t.text
            );
        }
        let config = LocalConfig {
            database_url: "sqlite::memory:".into(),
            model_dir: PathBuf::new(),
            noise_seed: 0,
            type_oracle: Some(Arc::new(oracle)),
        };
        assert_eq!(
            local_reasoner_backends(&config),
            ["embedded", ORACLE_TYPES_BACKEND]
        );
    }
}
