//! TP-MDDN's composition root: the one place where settings become the wired application,
//! each port (simulator, mapping, decision, planner and policy) either in this process or a
//! gRPC client of a served one, over one memory bank. The `tpmddn` binary parses its flags
//! into these settings, calls in here, and keeps what is the process's: telemetry, the async
//! runtime, the malloc setting, binding listeners, the guards and the shutdown.
//!
//! * [`ports`]: where each port runs ([`Port`], [`AgentPorts`]) and the agent's
//!   [`Services`](tpmddn_orchestrator::agent::Services) wired from it: all in process
//!   ([`local_services`], `tpmddn bench`), behind loopback gRPC servers
//!   ([`loopback_services`], `tpmddn bench --wiring grpc`), or as `tpmddn serve orchestrator`
//!   is told ([`agent_services`]); and `tpmddn bench`'s executor ([`local_executor`]).
//! * [`serve`]: each service of `tpmddn serve <service>` built from its settings, as gRPC
//!   routes and REST routers ready to bind.
//! * [`mapping`]: MASMap in process with its detectors.
//! * [`decision`]: the decision modules in process: the embedded reasoner, an
//!   OpenAI-compatible endpoint, the diagnostic `oracle-types` backend.
//! * [`bank`]: opening the memory bank (and the Arena's participant and evaluation stores in
//!   it), and the identity a service tells its callers.
//! * [`entrant`]: a built-in method played through the Arena as an outside agent
//!   (`tpmddn arena run`).
//! * [`error`]: [`AppError`], why the application could not be wired.

#![warn(missing_docs)]

pub mod arena;
pub mod bank;
pub mod decision;
pub mod entrant;
pub mod error;
pub mod mapping;
pub mod ports;
pub mod serve;

pub use bank::{open_bank, open_participants};
pub use decision::{
    ORACLE_TYPES_BACKEND, ReasonerSettings, dataset_type_oracle, decision_service, local_reasoner,
    local_reasoner_backends,
};
pub use error::AppError;
pub use mapping::{Detector, local_mapper, local_segmenters, mapping_engine};
pub use ports::{
    AgentPorts, LocalConfig, LocalMapping, LocalReasoner, Port, Transport, agent_services,
    local_executor, local_services, loopback_services, simulator_port,
};
