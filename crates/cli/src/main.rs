//! `tpmddn`: the TP-MDDN benchmark and AWMSystem in one binary.
//!
//! Every setting can be given as a flag or as a `TPMDDN_*` environment variable (flags win).

mod api_cmd;
mod arena_cmd;
mod bench_cmd;
mod data_cmd;
mod dataset_cmd;
mod eval_cmd;
mod health_cmd;
mod leaderboard_cmd;
mod map_cmd;
mod participants_cmd;
mod plan_cmd;
mod reason_cmd;
mod scene_cmd;
mod serve_cmd;
mod serve_guards;
mod serve_metrics;

use anyhow::Context;
use clap::{Parser, Subcommand};
use tracing_subscriber::EnvFilter;

/// TP-MDDN: task-preferenced multi-demand-driven navigation benchmark and the AWMSystem agent.
#[derive(Debug, Parser)]
#[command(name = "tpmddn", version, about)]
struct Cli {
    /// Log filter (tracing's env-filter syntax), e.g. `info` or `tpmddn=debug`.
    #[arg(long, global = true, env = "TPMDDN_LOG", default_value = "warn")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Houses: generate, check and render them.
    #[command(subcommand)]
    Scene(scene_cmd::SceneCommand),
    /// Derived data: import ProcTHOR's asset database.
    #[command(subcommand)]
    Data(data_cmd::DataCommand),
    /// Run a service as a gRPC server.
    Serve(serve_cmd::ServeCli),
    /// Ask a server's gRPC health service whether it is serving (exit 0 when it is).
    Health(health_cmd::HealthArgs),
    /// The TP-MDDN dataset: generate the splits, print their statistics.
    #[command(subcommand)]
    Dataset(dataset_cmd::DatasetCommand),
    /// Evaluate a reference agent (oracle, random) on a split: STL, ISR, SR, ISPL.
    Eval(eval_cmd::EvalArgs),
    /// The benchmark: AWMSystem, its ablations and the baselines on a split (Table 1).
    Bench(bench_cmd::BenchArgs),
    /// Motion planning alone: plan, execute in the simulator, report reach rate and collisions.
    #[command(subcommand)]
    Plan(plan_cmd::PlanCommand),
    /// MASMap against the simulator's ground truth: score it, render the semantic map.
    #[command(subcommand)]
    Map(map_cmd::MapCommand),
    /// The decision modules (BreakLLM, LocateLLM, StatusMLLM): decompose, locate, score, serve.
    #[command(subcommand)]
    Reason(reason_cmd::ReasonCommand),
    /// The leaderboard's client: make a submission from a bench run, submit it, show a split.
    #[command(subcommand)]
    Leaderboard(leaderboard_cmd::LeaderboardCommand),
    /// The Arena's participants: add one (prints its token once), revoke one, list them.
    #[command(subcommand)]
    Participants(participants_cmd::ParticipantsCommand),
    /// The API's reference: write `docs/api/` from the protos' comments (`api reference`).
    #[command(subcommand)]
    Api(api_cmd::ApiCommand),
    /// The Arena's client: evaluate a built-in method as an outside agent (`arena run`).
    #[command(subcommand)]
    Arena(arena_cmd::ArenaCommand),
    /// Model files: install the embedded reasoner's all-MiniLM-L6-v2.
    #[command(subcommand)]
    Models(reason_cmd::ModelsCommand),
}

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    let filter = EnvFilter::try_new(&cli.log).unwrap_or_else(|_| EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.command {
        Command::Scene(c) => scene_cmd::run(c),
        Command::Data(c) => data_cmd::run(c),
        Command::Serve(c) => serve_cmd::run(c),
        Command::Health(a) => health_cmd::run(a),
        Command::Dataset(c) => dataset_cmd::run(c),
        Command::Eval(a) => eval_cmd::run(a),
        Command::Bench(a) => bench_cmd::run(a),
        Command::Plan(c) => plan_cmd::run(c),
        Command::Map(c) => map_cmd::run(c),
        Command::Reason(c) => reason_cmd::run(c),
        Command::Models(c) => reason_cmd::run_models(c),
        Command::Leaderboard(c) => leaderboard_cmd::run(c),
        Command::Participants(c) => participants_cmd::run(c),
        Command::Arena(c) => arena_cmd::run(c),
        Command::Api(c) => api_cmd::run(c),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// Makes glibc's malloc keep freed memory in the process. A process that moves frames
/// allocates and frees buffers of 0.3 to 1 MB all the time (a dozen a panorama, on every
/// conversion to and from the wire), and by default glibc gives each a fresh mmap whose pages
/// fault in zeroed, which costs more than the copies themselves (`tpmddn bench` is about 12%
/// faster in process and 20% faster over gRPC with this). A setting of the whole process, so
/// the binary's: first thing in `main` (the mapping crate's wire benchmark sets the same).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only sets malloc parameters (glibc takes its own lock to do so); it
    // has no memory-safety precondition.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// Makes glibc's malloc keep freed memory in the process; nothing on this platform.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

/// The async runtime of a command that serves or runs work at once: on `workers` threads, by
/// default one a core.
pub(crate) fn multi_thread_runtime(
    workers: Option<usize>,
) -> anyhow::Result<tokio::runtime::Runtime> {
    let mut builder = tokio::runtime::Builder::new_multi_thread();
    if let Some(n) = workers {
        builder.worker_threads(n);
    }
    builder
        .enable_all()
        .build()
        .context("starting the async runtime")
}

/// The async runtime of a command that waits on one thing at a time (a client, an evaluation
/// loop): on the calling thread.
pub(crate) fn current_thread_runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")
}

/// The error and its causes joined by ": ", leaving out a cause whose text the message before it
/// already shows (library errors often print their source inline).
pub(crate) fn error_chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// Prints `value` as pretty JSON on stdout.
/// A fraction in [0, 1] as a percentage with two decimals, as the `--json` outputs give SR, ISR
/// and ISPL.
pub(crate) fn percent(fraction: f64) -> f64 {
    (fraction * 10_000.0).round() / 100.0
}

pub(crate) fn print_json(value: &serde_json::Value) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}
