//! The agent's ports wired from settings, each in process or a gRPC client of a served one:
//! what `tpmddn serve orchestrator` runs on, the all-in-process wiring of `tpmddn bench`, and
//! the same services behind loopback gRPC servers (`tpmddn bench --wiring grpc`).

use std::path::PathBuf;
use std::sync::Arc;

use tpmddn_bench::episode::Dataset;
use tpmddn_core::decision::Reasoner;
use tpmddn_core::memory::MemoryBank;
use tpmddn_core::perception::Mapper;
use tpmddn_core::planning::{Planner, Policy};
use tpmddn_core::ports::Simulator;
use tpmddn_decision::TypeOracle;
use tpmddn_memory::SqlMemoryBank;
use tpmddn_orchestrator::agent::Services;
use tpmddn_orchestrator::runner::Executor;
use tpmddn_planner::{AffordancePlanner, DetectionPolicy};
use tpmddn_proto::bank::check_same_bank;
use tpmddn_proto::decision::{DecisionClient, decision_router};
use tpmddn_proto::mapping::{MappingClient, mapping_router};
use tpmddn_proto::planner::{PlannerClient, PolicyClient, planner_router};
use tpmddn_proto::server::{simulator_router, spawn_on_loopback};
use tpmddn_proto::simulator::SimulatorClient;
use tpmddn_simulator::SimulatorEngine;

use crate::AppError;
use crate::decision::{local_reasoner, local_reasoner_backends};
use crate::mapping::{local_mapper, local_segmenters};

/// Where a port's implementation runs.
#[derive(Debug, Clone, PartialEq)]
pub enum Port<L = ()> {
    /// In this process, built from what the local implementation needs.
    Local(L),
    /// A gRPC client of the service at this URL (`http://host:port`).
    Remote(String),
}

impl<L> Port<L> {
    /// The service at `url` when one is given, else the local one built from `local`.
    pub fn remote_or(url: Option<String>, local: L) -> Self {
        match url {
            Some(url) => Port::Remote(url),
            None => Port::Local(local),
        }
    }

    /// The URL of a remote port.
    pub fn url(&self) -> Option<&str> {
        match self {
            Port::Local(_) => None,
            Port::Remote(url) => Some(url),
        }
    }
}

/// What MASMap in process needs: the noisy detector's seed (the ground-truth detector is the
/// default; the noisy one is there by name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LocalMapping {
    /// Seed of the noisy detector.
    pub noise_seed: u64,
}

/// What the reasoner in process needs.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalReasoner {
    /// The embedded reasoner's model directory (installed by `tpmddn models install`).
    pub model_dir: PathBuf,
    /// Labels for the diagnostic [`crate::ORACLE_TYPES_BACKEND`]; `None` offers only the
    /// embedded reasoner.
    pub type_oracle: Option<Arc<TypeOracle>>,
}

/// Where each service of the agent runs. The memory bank is always this process's own
/// connection (a SQLite file, or a Postgres server the remote services share).
#[derive(Debug, Clone, PartialEq)]
pub struct AgentPorts {
    /// MASMap.
    pub mapping: Port<LocalMapping>,
    /// BreakLLM, LocateLLM and StatusMLLM.
    pub decision: Port<LocalReasoner>,
    /// The motion planner and the fast-tempo policy (one service).
    pub planner: Port,
}

/// The agent's services over `bank`, each port as `ports` says. A remote mapping or decision
/// service must work on the same bank (each episode's state would be split otherwise): that is
/// checked first. Loading an in-process reasoner runs off the async runtime.
pub async fn agent_services(
    ports: &AgentPorts,
    bank: Arc<SqlMemoryBank>,
) -> Result<Services, AppError> {
    for (what, url) in [
        ("mapping", ports.mapping.url()),
        ("decision", ports.decision.url()),
    ] {
        if let Some(url) = url {
            check_same_bank(what, url, bank.bank_id()).await?;
        }
    }
    let bank: Arc<dyn MemoryBank> = bank;
    let mapper: Arc<dyn Mapper> = match &ports.mapping {
        Port::Remote(url) => Arc::new(MappingClient::connect(url).await?),
        Port::Local(local) => local_mapper(bank.clone(), local.noise_seed),
    };
    let reasoner: Arc<dyn Reasoner> = match &ports.decision {
        Port::Remote(url) => Arc::new(DecisionClient::connect(url).await?),
        Port::Local(local) => {
            let (bank, local) = (bank.clone(), local.clone());
            tokio::task::spawn_blocking(move || {
                local_reasoner(bank, local.model_dir, local.type_oracle)
            })
            .await
            .map_err(|source| AppError::Task {
                task: "loading the embedded reasoner",
                source,
            })??
        }
    };
    let (planner, policy): (Arc<dyn Planner>, Arc<dyn Policy>) = match &ports.planner {
        Port::Remote(url) => (
            Arc::new(PlannerClient::connect(url).await?),
            Arc::new(PolicyClient::connect(url).await?),
        ),
        Port::Local(()) => (
            Arc::new(AffordancePlanner),
            Arc::new(DetectionPolicy::default()),
        ),
    };
    Ok(Services {
        mapper,
        reasoner,
        planner,
        policy,
        bank,
    })
}

/// The simulator the agents drive: `houses` itself in process, or a client of the simulator
/// service at the port's URL.
pub async fn simulator_port(
    port: &Port,
    houses: &Arc<SimulatorEngine>,
) -> Result<Arc<dyn Simulator>, AppError> {
    Ok(match port {
        Port::Remote(url) => Arc::new(SimulatorClient::connect(url).await?),
        Port::Local(()) => houses.clone(),
    })
}

/// What the in-process services need (`tpmddn bench`).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalConfig {
    /// The memory bank URL (`sqlite://FILE?mode=rwc`, `sqlite::memory:`, `postgres://...`).
    pub database_url: String,
    /// The embedded reasoner's model directory (installed by `tpmddn models install`).
    pub model_dir: PathBuf,
    /// Seed of the noisy detector.
    pub noise_seed: u64,
    /// Labels for the [`crate::ORACLE_TYPES_BACKEND`] reasoner backend (a diagnostic ablation
    /// that reads the dataset's ground-truth types; see [`crate::dataset_type_oracle`]);
    /// `None`, the default, offers only the embedded reasoner.
    pub type_oracle: Option<Arc<TypeOracle>>,
}

impl LocalConfig {
    /// Every port in process.
    pub fn ports(&self) -> AgentPorts {
        AgentPorts {
            mapping: Port::Local(LocalMapping {
                noise_seed: self.noise_seed,
            }),
            decision: Port::Local(LocalReasoner {
                model_dir: self.model_dir.clone(),
                type_oracle: self.type_oracle.clone(),
            }),
            planner: Port::Local(()),
        }
    }
}

/// Opens the memory bank and builds every service in process: MASMap with the ground-truth
/// and the seeded noisy detector, the embedded reasoner (its calls recorded in the memory
/// bank), the affordance planner and the detection policy.
pub async fn local_services(config: &LocalConfig) -> Result<Services, AppError> {
    let bank = Arc::new(SqlMemoryBank::connect(&config.database_url).await?);
    agent_services(&config.ports(), bank).await
}

/// The services of [`local_services`], each served over gRPC on a loopback port of its own
/// (simulator, mapping, decision, planner), and clients of them: the distributed wiring on one
/// machine, to measure what the transport costs. Returns the services and the simulator
/// client; the servers run until the runtime stops.
pub async fn loopback_services(
    config: &LocalConfig,
) -> Result<(Services, Arc<dyn Simulator>), AppError> {
    async fn serve(router: tonic::transport::server::Router) -> Result<String, AppError> {
        let addr = spawn_on_loopback(router)
            .await
            .map_err(AppError::Loopback)?;
        Ok(format!("http://{addr}"))
    }
    let local = local_services(config).await?;
    let simulator = Arc::new(SimulatorEngine::default());
    let sim = serve(simulator_router(simulator).await?.0).await?;
    let map = serve(mapping_router(local.mapper.clone()).await?.0).await?;
    let dec = serve(decision_router(local.reasoner.clone()).await?.0).await?;
    let plan = serve(
        planner_router(local.planner.clone(), local.policy.clone())
            .await?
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
    let simulator: Arc<dyn Simulator> = Arc::new(SimulatorClient::connect(&sim).await?);
    Ok((services, simulator))
}

/// How the agents of [`local_executor`] reach the in-process services.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// Direct calls ([`local_services`]).
    InProcess,
    /// gRPC over loopback, each service on its own port ([`loopback_services`]).
    LoopbackGrpc,
}

/// The executor of runs of `dataset` over the services of `config`, reached over `transport`,
/// its runs' ids starting with `run_prefix`, offering the local reasoner backends and
/// segmenters: `tpmddn bench`'s application.
pub async fn local_executor(
    config: &LocalConfig,
    transport: Transport,
    dataset: Arc<Dataset>,
    run_prefix: impl Into<String>,
) -> Result<Executor, AppError> {
    let houses = Arc::new(SimulatorEngine::default());
    let (services, simulator) = match transport {
        Transport::InProcess => (
            local_services(config).await?,
            simulator_port(&Port::Local(()), &houses).await?,
        ),
        Transport::LoopbackGrpc => loopback_services(config).await?,
    };
    Ok(
        Executor::new(dataset, simulator, houses, services, run_prefix)
            .with_options(local_reasoner_backends(config), local_segmenters()),
    )
}
