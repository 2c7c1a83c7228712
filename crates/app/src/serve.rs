//! The services of `tpmddn serve <service>`, built from their settings: the service objects,
//! their gRPC routes (with the names gRPC health reports SERVING for) and, for the API
//! services, their REST routers. Binding, the guards, metrics and the shutdown are the
//! binary's.

use std::path::Path;
use std::sync::Arc;

use tonic::service::Routes;
use tpmddn_bench::episode::{Dataset, Split};
use tpmddn_core::memory::MemoryBank;
use tpmddn_core::planning::Planner;
use tpmddn_leaderboard::grpc::{LEADERBOARD_SERVICE_NAME, leaderboard_service};
use tpmddn_leaderboard::{LeaderboardService, Replayer};
use tpmddn_orchestrator::api::grpc::{EPISODES_SERVICE_NAME, episodes_service};
use tpmddn_orchestrator::api::{RunManager, RunSettings};
use tpmddn_orchestrator::runner::Executor;
use tpmddn_planner::{AffordancePlanner, DetectionPolicy, MappedPlanner};
use tpmddn_proto::bank::{BANK_INFO_SERVICE_NAME, bank_info_service};
use tpmddn_proto::decision::{
    BREAK_LLM_SERVICE_NAME, LOCATE_LLM_SERVICE_NAME, STATUS_MLLM_SERVICE_NAME, break_llm_service,
    locate_llm_service, status_mllm_service,
};
use tpmddn_proto::mapping::{MAPPING_SERVICE_NAME, MappingClient, mapping_service};
use tpmddn_proto::planner::{
    PLANNER_SERVICE_NAME, POLICY_SERVICE_NAME, planner_service, policy_service,
};
use tpmddn_proto::simulator::{Listener, SessionLimits, SimulatorSessions};
use tpmddn_simulator::{Catalogue, SimulatorEngine};

use crate::AppError;
use crate::bank::{bank_identity, open_bank};
use crate::decision::{ReasonerSettings, decision_service};
use crate::mapping::{Detector, mapping_engine};
use crate::ports::{AgentPorts, Port, agent_services, simulator_port};

/// A gRPC service ready to serve: its routes and the service names gRPC health reports
/// SERVING for.
pub struct GrpcService {
    /// The application services.
    pub routes: Routes,
    /// Their names (`tpmddn.v1.Mapping`, ...).
    pub names: Vec<&'static str>,
}

/// What the simulator service is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatorSettings {
    /// Most sessions open at once, all callers together.
    pub max_sessions: usize,
    /// When sessions close and how many one caller may hold.
    pub limits: SessionLimits,
}

/// The simulator service for each of its listeners: one engine and one session table behind
/// both.
pub struct SimulatorListeners {
    /// For agents: every call but the ground-truth ones, which answer PERMISSION_DENIED.
    pub agent: GrpcService,
    /// For trusted in-cluster callers only: every call, ground truth included.
    pub trusted: GrpcService,
}

/// The simulator service of `settings` (limits out of range are `InvalidArgument`).
pub fn simulator(settings: &SimulatorSettings) -> Result<SimulatorListeners, AppError> {
    let engine = Arc::new(SimulatorEngine::new(
        Catalogue::embedded(),
        settings.max_sessions,
    ));
    settings.limits.validate()?;
    let sessions = SimulatorSessions::new(engine, settings.limits);
    let listener = |listener| GrpcService {
        routes: Routes::new(sessions.service(listener)),
        names: vec![tpmddn_proto::SIMULATOR_SERVICE_NAME],
    };
    Ok(SimulatorListeners {
        agent: listener(Listener::Agent),
        trusted: listener(Listener::Trusted),
    })
}

/// The planner and the fast-tempo policy. A plan request carries its grid, or, with the
/// mapping service at `mapping`, is planned on the episode's MASMap grids from it.
pub async fn planner(mapping: Option<&str>) -> Result<GrpcService, AppError> {
    let planner: Arc<dyn Planner> = match mapping {
        Some(url) => Arc::new(MappedPlanner::new(Arc::new(
            MappingClient::connect(url).await?,
        ))),
        None => Arc::new(AffordancePlanner),
    };
    let routes = Routes::new(planner_service(planner))
        .add_service(policy_service(Arc::new(DetectionPolicy::default())));
    Ok(GrpcService {
        routes,
        names: vec![PLANNER_SERVICE_NAME, POLICY_SERVICE_NAME],
    })
}

/// MASMap over the memory bank at `database_url`, `detector` the default of requests naming
/// none (the noisy one seeded `noise_seed`), with the bank's identity.
pub async fn mapping(
    database_url: &str,
    detector: Detector,
    noise_seed: u64,
) -> Result<GrpcService, AppError> {
    let sql = open_bank(database_url).await?;
    let identity = bank_identity(&sql);
    let bank: Arc<dyn MemoryBank> = sql;
    let (engine, _noise) = mapping_engine(bank, detector, noise_seed)?;
    let routes =
        Routes::new(mapping_service(Arc::new(engine))).add_service(bank_info_service(identity));
    Ok(GrpcService {
        routes,
        names: vec![MAPPING_SERVICE_NAME, BANK_INFO_SERVICE_NAME],
    })
}

/// BreakLLM, LocateLLM and StatusMLLM with the backends of `settings` over the memory bank at
/// `database_url` (call log, answer cache, episode contexts), with the bank's identity. The
/// model files must be in place: loading them runs off the async runtime.
pub async fn decision(
    database_url: &str,
    settings: ReasonerSettings,
) -> Result<GrpcService, AppError> {
    let bank = open_bank(database_url).await?;
    let identity = bank_identity(&bank);
    let service = tokio::task::spawn_blocking(move || decision_service(&settings, Some(bank)))
        .await
        .map_err(|source| AppError::Task {
            task: "building the decision service",
            source,
        })??;
    tracing::info!(backends = ?service.backend_names(), "decision backends");
    let service = Arc::new(service);
    let routes = Routes::new(break_llm_service(Arc::clone(&service)))
        .add_service(locate_llm_service(Arc::clone(&service)))
        .add_service(status_mllm_service(service))
        .add_service(bank_info_service(identity));
    Ok(GrpcService {
        routes,
        names: vec![
            BREAK_LLM_SERVICE_NAME,
            LOCATE_LLM_SERVICE_NAME,
            STATUS_MLLM_SERVICE_NAME,
            BANK_INFO_SERVICE_NAME,
        ],
    })
}

/// What the episode orchestrator is made of.
#[derive(Debug, Clone)]
pub struct OrchestratorSettings {
    /// The memory bank (runs, episodes' state) URL.
    pub database_url: String,
    /// The dataset folder (every `*.jsonl` split in it is offered).
    pub data: std::path::PathBuf,
    /// The simulator the agents drive.
    pub simulator: Port,
    /// The agent's other services.
    pub ports: AgentPorts,
    /// How runs are executed.
    pub run: RunSettings,
}

/// The episode orchestrator: its run manager (whose workers have started, resuming the runs a
/// previous process left), the episodes API over gRPC (with the bank's identity) and REST.
pub struct Orchestrator {
    /// The runs.
    pub manager: RunManager,
    /// `tpmddn.v1.Episodes` and the bank's identity.
    pub grpc: GrpcService,
    /// The REST API (with server-sent events and `/openapi.json`).
    pub rest: axum::Router,
}

/// The episode orchestrator of `settings`, AWMSystem and the baselines driving each port as
/// the settings say.
pub async fn orchestrator(settings: OrchestratorSettings) -> Result<Orchestrator, AppError> {
    let dataset = Arc::new(load_dataset(&settings.data)?);
    let sql = open_bank(&settings.database_url).await?;
    let identity = bank_identity(&sql);
    let services = agent_services(&settings.ports, sql.clone()).await?;
    let houses = Arc::new(SimulatorEngine::default());
    let simulator = simulator_port(&settings.simulator, &houses).await?;
    let executor = Arc::new(Executor::new(
        dataset,
        simulator,
        houses,
        services,
        "orchestrator/",
    ));
    let manager = RunManager::start_with(sql, executor, settings.run).await?;
    let rest = tpmddn_orchestrator::api::rest::rest_router(manager.clone());
    let routes =
        Routes::new(episodes_service(manager.clone())).add_service(bank_info_service(identity));
    Ok(Orchestrator {
        manager,
        grpc: GrpcService {
            routes,
            names: vec![EPISODES_SERVICE_NAME, BANK_INFO_SERVICE_NAME],
        },
        rest,
    })
}

/// What the leaderboard is made of.
#[derive(Debug, Clone)]
pub struct LeaderboardSettings {
    /// The memory bank (submissions) URL.
    pub database_url: String,
    /// The dataset folder (every `*.jsonl` split in it can be submitted to).
    pub data: std::path::PathBuf,
    /// The simulator that replays submissions.
    pub simulator: Port,
}

/// The leaderboard: its service (whose worker has started, scoring again what a previous
/// process left unfinished), over gRPC and over REST with the ranked web page.
pub struct Leaderboard {
    /// The submissions and their scoring.
    pub service: LeaderboardService,
    /// `tpmddn.v1.Leaderboard`.
    pub grpc: GrpcService,
    /// The REST API, `/openapi.json` and the web page.
    pub rest: axum::Router,
}

/// The leaderboard of `settings`, scoring submissions by replaying them.
pub async fn leaderboard(settings: LeaderboardSettings) -> Result<Leaderboard, AppError> {
    let dataset = Arc::new(load_dataset(&settings.data)?);
    let store = open_bank(&settings.database_url).await?;
    let houses = Arc::new(SimulatorEngine::default());
    let simulator = simulator_port(&settings.simulator, &houses).await?;
    let replayer = Replayer::new(dataset, simulator, houses, Default::default())?;
    let service = LeaderboardService::start(store, Arc::new(replayer)).await?;
    let rest = tpmddn_leaderboard::rest::rest_router(service.clone());
    let routes = Routes::new(leaderboard_service(service.clone()));
    Ok(Leaderboard {
        service,
        grpc: GrpcService {
            routes,
            names: vec![LEADERBOARD_SERVICE_NAME],
        },
        rest,
    })
}

/// Loads every split (`*.jsonl`) of the dataset folder `dir`.
pub fn load_dataset(dir: &Path) -> Result<Dataset, AppError> {
    let types = Catalogue::embedded().object_types();
    let read_error = |source| AppError::ReadDataset {
        dir: dir.to_path_buf(),
        source,
    };
    let mut splits = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(read_error)? {
        let path = entry.map_err(read_error)?.path();
        if path.extension().is_some_and(|e| e == "jsonl") {
            let split =
                Split::load(&path, types).map_err(|source| AppError::LoadSplit { path, source })?;
            splits.push(split);
        }
    }
    if splits.is_empty() {
        return Err(AppError::NoSplits(dir.to_path_buf()));
    }
    Ok(Dataset::new(splits))
}
