//! The end-to-end tests across services, one binary: AWMSystem wired in process and over
//! gRPC with the same results (`wiring`), the planner service over gRPC (`planner_grpc`), the
//! episodes API over real servers (`episodes_api`, `run_limits`, `run_outcomes`,
//! `run_scheduling`, on a test double of the executor: `run_double`), and the agents against
//! real services (`bench_failures`, `unplannable_targets`). `support` starts the stack.

mod arena_entry;
mod bench_failures;
mod episodes_api;
mod planner_grpc;
mod run_double;
mod run_limits;
mod run_outcomes;
mod run_scheduling;
mod support;
mod unplannable_targets;
mod wiring;
