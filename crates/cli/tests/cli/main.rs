//! The `tpmddn` binary's tests, one binary: each runs the built binary as a process (its
//! commands and their output, `serve` with its shutdown, restarts and injected faults, the
//! compose and Kubernetes files' commands); `common` starts and stops the processes. Cargo
//! gives the binary's path only to its own package's tests, so these stay here; the tests
//! across services are the workspace's `tests/end_to_end`.

mod arena_run;
mod bench_cli;
mod common;
mod deploy_files;
mod eval_cli;
mod fault_mapping;
mod orchestrator_restart;
mod participants;
mod serve_shutdown;
mod simulator_grpc;
