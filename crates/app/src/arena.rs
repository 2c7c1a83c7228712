//! The Arena of `tpmddn serve arena`: the dataset's public splits as phases, evaluations played
//! in a simulator (in process, or a simulator service) and scored by the bench evaluator,
//! participants and evaluations kept in the memory bank.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use tonic::service::Routes;
use tpmddn_arena::{ARENA_SERVICE_NAME, ArenaService, Phases, arena_service};
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_simulator::SimulatorEngine;

use crate::AppError;
use crate::bank::open_bank;
use crate::ports::{Port, simulator_port};
use crate::serve::{GrpcService, load_dataset};

/// What the Arena is made of.
#[derive(Debug, Clone)]
pub struct ArenaSettings {
    /// The memory bank (participants, evaluations) URL.
    pub database_url: String,
    /// The dataset folder: each `*.jsonl` split in it is a phase of its name.
    pub data: PathBuf,
    /// The simulator episodes are played in.
    pub simulator: Port,
    /// Time an agent has to answer an observation.
    pub step_deadline: Duration,
    /// Time a dropped stream has to come back.
    pub resume_grace: Duration,
}

/// The Arena: its service and `tpmddn.v1.Arena`.
pub struct Arena {
    /// The evaluations.
    pub service: ArenaService,
    /// `tpmddn.v1.Arena`.
    pub grpc: GrpcService,
}

/// The Arena of `settings`.
pub async fn arena(settings: ArenaSettings) -> Result<Arena, AppError> {
    let dataset = Arc::new(load_dataset(&settings.data)?);
    let bank = open_bank(&settings.database_url).await?;
    let houses = Arc::new(SimulatorEngine::default());
    let simulator = simulator_port(&settings.simulator, &houses).await?;
    let eval = EvalSettings::default();
    let evaluator = Evaluator::new(simulator, houses, eval)
        .map_err(|e| tpmddn_core::CoreError::invalid_argument(e.to_string()))?;
    let phases = Phases::public(
        &dataset.split_names(),
        settings.step_deadline,
        settings.resume_grace,
        eval.success_distance_m,
    );
    let service = ArenaService::new(dataset, Arc::new(evaluator), phases, bank.clone(), bank);
    Ok(Arena {
        grpc: GrpcService {
            routes: Routes::new(arena_service(service.clone())),
            names: vec![ARENA_SERVICE_NAME],
        },
        service,
    })
}
