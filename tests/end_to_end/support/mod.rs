//! What the end-to-end tests set up the same way: the val split, in-process services over an
//! in-memory SQLite memory bank, loopback servers, and the whole stack over gRPC
//! ([`spawn_stack`]).

use std::path::PathBuf;
use std::sync::Arc;

use async_trait::async_trait;
use tpmddn_app::{local_mapper, local_reasoner};
use tpmddn_bench::Split;
use tpmddn_bench::episode::Dataset;
use tpmddn_core::CoreError;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, LocateAnswer, LocateLlm, LocateRequest, Reasoner,
    StatusAnswer, StatusMllm, StatusRequest,
};
use tpmddn_core::memory::MemoryBank;
use tpmddn_core::planning::Planner;
use tpmddn_core::ports::Simulator;
use tpmddn_decision::ModelFiles;
use tpmddn_mapping::MappingEngine;
use tpmddn_memory::SqlMemoryBank;
use tpmddn_orchestrator::agent::Services;
use tpmddn_planner::{AffordancePlanner, DetectionPolicy};
use tpmddn_proto::decision::{DecisionClient, decision_router};
use tpmddn_proto::mapping::{MappingClient, mapping_router};
use tpmddn_proto::planner::{PlannerClient, PolicyClient, planner_router};
use tpmddn_proto::server::{simulator_router, spawn_on_loopback};
use tpmddn_proto::simulator::SimulatorClient;
use tpmddn_simulator::Catalogue;
use tpmddn_simulator::SimulatorEngine;

/// The repository's val split.
pub fn val_split() -> Split {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/tpmddn-v1/val.jsonl");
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

/// The embedded reasoner's model folder; `None` (the test prints SKIPPED) when it is not
/// installed, a panic under `CI`, which must install it.
pub fn model_dir() -> Option<PathBuf> {
    let dir = tpmddn_decision::default_model_dir();
    match ModelFiles::in_dir(&dir) {
        Ok(_) => Some(dir),
        Err(e) if std::env::var_os("CI").is_some() => {
            panic!("CI must install the embedding model (tpmddn models install): {e}")
        }
        Err(e) => {
            eprintln!("SKIPPED: the embedding model is not installed ({e})");
            None
        }
    }
}

/// The repository's val split as a dataset.
pub fn val_dataset() -> Arc<Dataset> {
    Arc::new(Dataset::new([val_split()]))
}

/// The URL of a SQLite file `name` in `dir`, created when missing.
pub fn sqlite_url(dir: &tempfile::TempDir, name: &str) -> String {
    format!("sqlite://{}?mode=rwc", dir.path().join(name).display())
}

/// Serves `router` on a loopback port; its URL.
pub async fn serve(router: tonic::transport::server::Router) -> String {
    let addr = spawn_on_loopback(router).await.expect("a loopback port");
    format!("http://{addr}")
}

/// A simulator served as a real gRPC server on port 0, and a client to it.
pub async fn served_simulator() -> Arc<dyn Simulator> {
    let addr = serve(
        simulator_router(Arc::new(SimulatorEngine::default()))
            .await
            .expect("simulator router")
            .0,
    )
    .await;
    Arc::new(
        SimulatorClient::connect(&addr)
            .await
            .expect("simulator client"),
    )
}

/// AWMSystem's services served as a cluster runs them, each over gRPC on a loopback port of
/// its own, and clients of every one: what [`spawn_stack`] starts.
pub struct Stack {
    /// Clients of the mapping, decision and planner servers, and a connection to the bank.
    pub services: Services,
    /// A client of the simulator server.
    pub simulator: Arc<dyn Simulator>,
}

/// Starts the simulator, mapping, decision and planner servers on loopback ports: the mapping
/// and decision servers each open their own connection to the memory bank at `bank_url`, so
/// what one service writes another reads from the bank; the decision server runs the embedded
/// reasoner from `model_dir`. The servers run until the test's runtime stops.
pub async fn spawn_stack(bank_url: &str, model_dir: PathBuf) -> Stack {
    let mapping_bank: Arc<dyn MemoryBank> =
        Arc::new(SqlMemoryBank::connect(bank_url).await.expect("bank"));
    let mapper = local_mapper(mapping_bank, 0);
    let map_addr = serve(mapping_router(mapper).await.expect("mapping router").0).await;
    let decision_bank: Arc<dyn MemoryBank> =
        Arc::new(SqlMemoryBank::connect(bank_url).await.expect("bank"));
    let decision =
        local_reasoner(decision_bank, model_dir, None).expect("the embedded reasoner loads");
    let dec_addr = serve(decision_router(decision).await.expect("decision router").0).await;
    let plan_addr = serve(
        planner_router(
            Arc::new(AffordancePlanner),
            Arc::new(DetectionPolicy::default()),
        )
        .await
        .expect("planner router")
        .0,
    )
    .await;
    let reasoner: Arc<dyn Reasoner> = Arc::new(
        DecisionClient::connect(&dec_addr)
            .await
            .expect("decision client"),
    );
    let services = Services {
        mapper: Arc::new(
            MappingClient::connect(&map_addr)
                .await
                .expect("mapping client"),
        ),
        reasoner,
        planner: Arc::new(
            PlannerClient::connect(&plan_addr)
                .await
                .expect("planner client"),
        ),
        policy: Arc::new(
            PolicyClient::connect(&plan_addr)
                .await
                .expect("policy client"),
        ),
        bank: Arc::new(SqlMemoryBank::connect(bank_url).await.expect("bank")),
    };
    Stack {
        services,
        simulator: served_simulator().await,
    }
}

/// A reasoner test double for runs that never reach the reasoner: every call is `Unavailable`.
pub struct NoReasoner;

#[async_trait]
impl BreakLlm for NoReasoner {
    async fn decompose(&self, _: BreakRequest) -> Result<Decomposition, CoreError> {
        Err(CoreError::unavailable("no reasoner in this test"))
    }
}
#[async_trait]
impl LocateLlm for NoReasoner {
    async fn locate(&self, _: LocateRequest) -> Result<LocateAnswer, CoreError> {
        Err(CoreError::unavailable("no reasoner in this test"))
    }
}
#[async_trait]
impl StatusMllm for NoReasoner {
    async fn update_status(&self, _: StatusRequest) -> Result<StatusAnswer, CoreError> {
        Err(CoreError::unavailable("no reasoner in this test"))
    }
}
