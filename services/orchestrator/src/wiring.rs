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
