//! `tpmddn serve ...`: run services as gRPC servers.
//!
//! Every server binds `--listen` first and prints `<service> listening on ADDR` on stdout (port
//! 0 picks a free port: tests and scripts read the address from that line), serves gRPC health
//! and reflection beside its services, sits behind the guards of `--request-timeout` and the
//! other flags of [`GuardArgs`], and on Ctrl-C or SIGTERM stops every server and worker of the
//! process together, drains open calls within `--shutdown-grace`, and exits 0.
//!
//! The services themselves are built by the composition root, `tpmddn_app::serve`, from the
//! settings these flags give; this module binds, serves and stops them.

use std::sync::Arc;

use anyhow::Context;
use clap::{Args, Subcommand};
use tpmddn_app::serve::{
    GrpcService, LeaderboardSettings, OrchestratorSettings, SimulatorSettings,
};
use tpmddn_app::{AgentPorts, LocalMapping, LocalReasoner, Port};
use tpmddn_proto::serving::{ServeSettings, Shutdown};

use crate::map_cmd::DetectorChoice;
use crate::reason_cmd::ReasonerArgs;
use crate::serve_guards::{GuardArgs, Serving};
use crate::serve_metrics::{Metrics, counted, metrics_app};

/// `tpmddn serve`: the guards of every server (flags that may come before or after the
/// service's name), and the service.
#[derive(Debug, Args)]
pub struct ServeCli {
    #[command(flatten)]
    pub guards: GuardArgs,
    #[command(subcommand)]
    pub command: ServeCommand,
}

/// The memory bank when none is given: a SQLite file in the working directory, created if
/// missing.
pub const DEFAULT_DATABASE_URL: &str = "sqlite://tpmddn-memory.db?mode=rwc";

/// Where a service's memory bank is.
#[derive(Debug, Clone, Args)]
pub struct BankArgs {
    /// Memory bank URL: `sqlite://FILE?mode=rwc` (created if missing) or
    /// `postgres://USER:PASSWORD@HOST:PORT/DB`.
    #[arg(long, env = "TPMDDN_DATABASE_URL", default_value = DEFAULT_DATABASE_URL)]
    database_url: String,
}

/// `serve mapping` arguments.
#[derive(Debug, Args)]
pub struct MappingArgs {
    /// Address to listen on (`host:port`; port 0 picks a free one, printed on stdout).
    #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50052")]
    listen: String,
    #[command(flatten)]
    bank: BankArgs,
    /// The detector used when a request names none (`gt`: the simulator's instance
    /// segmentation; `noisy`: the seeded noisy detector). Both are always available by name.
    #[arg(long, env = "TPMDDN_DETECTOR", value_enum, default_value = "gt")]
    detector: DetectorChoice,
    /// Seed of the noisy detector.
    #[arg(long, env = "TPMDDN_NOISE_SEED", default_value_t = 0)]
    noise_seed: u64,
    #[command(flatten)]
    metrics: MetricsArgs,
}

/// `serve decision` (and `reason serve`) arguments.
#[derive(Debug, Args)]
pub struct DecisionArgs {
    /// Address to listen on (`host:port`; port 0 picks a free one, printed on stdout).
    #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50054")]
    listen: String,
    #[command(flatten)]
    bank: BankArgs,
    #[command(flatten)]
    reasoner: ReasonerArgs,
    #[command(flatten)]
    metrics: MetricsArgs,
}

/// Where to expose Prometheus metrics (any service).
#[derive(Debug, Clone, Args)]
pub struct MetricsArgs {
    /// Also serve `GET /metrics` (Prometheus text: requests per service, method and gRPC code,
    /// and their latency) over HTTP on this address (`host:port`; port 0 picks a free one,
    /// printed on stdout as `<service> metrics listening on ADDR`). Off when unset.
    #[arg(long, env = "TPMDDN_METRICS_LISTEN")]
    metrics_listen: Option<String>,
}

/// Services that can be served.
#[derive(Debug, Subcommand)]
pub enum ServeCommand {
    /// The simulator service (gRPC, with health and reflection): many concurrent sessions,
    /// each bound to its opener by a session token, closed when idle, at most
    /// `--max-sessions-per-caller` a caller. Ground truth (`GetSceneInfo`, `GeodesicDistance`)
    /// only on `--trusted-listen`.
    Simulator(SimulatorArgs),
    /// The motion planner (`tpmddn.v1.Planner`: plan, correct) and the fast-tempo policy
    /// (`tpmddn.v1.Policy`: act), gRPC with health and reflection. A request carries its grid,
    /// or, with `--mapping`, is planned on the episode's MASMap grids from the mapping service.
    Planner {
        /// Address to listen on (`host:port`; port 0 picks a free one, printed on stdout).
        #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50053")]
        listen: String,
        /// The mapping service (`http://host:port`) whose grids plan requests without one.
        #[arg(long, env = "TPMDDN_MAPPING_URL")]
        mapping: Option<String>,
        #[command(flatten)]
        metrics: MetricsArgs,
    },
    /// MASMap (`tpmddn.v1.Mapping`: integrate panoramas, read object memory and grids) over the
    /// memory bank, gRPC with health and reflection. Stateless between calls: replicas can share
    /// one Postgres bank.
    Mapping(MappingArgs),
    /// The decision modules (`tpmddn.v1.BreakLlm`, `LocateLlm`, `StatusMllm`) over the memory
    /// bank (call log, answer cache, episode contexts), gRPC with health and reflection.
    Decision(DecisionArgs),
    /// The episode orchestrator: the episodes API (`tpmddn.v1.Episodes` over gRPC, REST with
    /// server-sent events and `/openapi.json` over HTTP), runs persisted in the memory bank and
    /// resumed after a restart, AWMSystem and the baselines driving the services given by URL
    /// (gRPC clients) or, for any not given, in process.
    Orchestrator(OrchestratorArgs),
    /// The leaderboard: `tpmddn.v1.Leaderboard` over gRPC, REST, `/openapi.json` and the
    /// ranked web page over HTTP. Submissions are kept in the database and scored by replaying
    /// them in the simulator (in process, or the one given by URL); unfinished ones are scored
    /// again after a restart.
    Leaderboard(LeaderboardArgs),
    /// The Arena: `tpmddn.v1.Arena` over gRPC, where outside agents are evaluated live on what
    /// a robot sees (frames, pose relative to the start, each action's feedback), every call
    /// authenticated by a participant's token (`tpmddn participants add`), every evaluation's
    /// episodes stored with their actions.
    Arena(ArenaArgs),
}

/// `serve simulator` arguments.
#[derive(Debug, Args)]
pub struct SimulatorArgs {
    /// Address to listen on, for agents (`host:port`; port 0 picks a free one, printed on
    /// stdout as `simulator listening on ADDR`). Serves every call but the ground-truth ones,
    /// which answer PERMISSION_DENIED.
    #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50051")]
    listen: String,
    /// Also listen on this address for trusted in-cluster callers only (the orchestrator's
    /// evaluator, the leaderboard's replayer), serving every call, `GetSceneInfo` and
    /// `GeodesicDistance` included; printed as `simulator trusted listening on ADDR`. Both
    /// listeners share one session table. Unset: no listener serves ground truth.
    #[arg(long, env = "TPMDDN_TRUSTED_LISTEN")]
    trusted_listen: Option<String>,
    /// Most sessions open at once, all callers together.
    #[arg(long, env = "TPMDDN_MAX_SESSIONS", default_value_t = 1024)]
    max_sessions: usize,
    /// Most sessions one caller may hold open (the caller: its `authorization: Bearer TOKEN`
    /// metadata, else its IP address); beyond it CreateSession is RESOURCE_EXHAUSTED.
    #[arg(
        long,
        env = "TPMDDN_MAX_SESSIONS_PER_CALLER",
        default_value_t = tpmddn_proto::simulator::DEFAULT_MAX_SESSIONS_PER_CALLER,
        value_parser = parse_sessions_per_caller
    )]
    max_sessions_per_caller: usize,
    /// Close a session no call has used for this long: a number and a unit, `ms`, `s`, `m` or
    /// `h`, combined as in `1h30m` (a bare number is seconds). Later calls on it are NOT_FOUND.
    #[arg(
        long,
        env = "TPMDDN_SESSION_IDLE_TIMEOUT",
        default_value = "10m",
        value_parser = parse_duration
    )]
    session_idle_timeout: std::time::Duration,
    #[command(flatten)]
    metrics: MetricsArgs,
}

/// A positive duration written as numbers with units (`ms`, `s`, `m`, `h`: `10m`, `30s`,
/// `1h30m`, `250ms`) or a bare number of seconds (`600`), for clap.
pub(crate) fn parse_duration(text: &str) -> Result<std::time::Duration, String> {
    match tpmddn_proto::serving::parse_duration(text) {
        Ok(d) if d.is_zero() => Err("the duration must be positive".into()),
        Ok(d) => Ok(d),
        Err(e) => Err(e.message),
    }
}

#[cfg(test)]
mod duration_tests {
    use super::parse_duration;
    use std::time::Duration;

    #[test]
    fn durations_take_units_or_bare_seconds_and_are_positive() {
        assert_eq!(parse_duration("10m"), Ok(Duration::from_secs(600)));
        assert_eq!(parse_duration("1h30m"), Ok(Duration::from_secs(5400)));
        for bad in ["", "0", "0s", "m", "10 minutes", "5d", "-3s"] {
            assert!(parse_duration(bad).is_err(), "{bad:?} was accepted");
        }
    }
}

/// A per-caller session cap: a whole number, at least 1.
fn parse_sessions_per_caller(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("a caller must be allowed at least 1 session".into()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("{text:?} is not a whole number")),
    }
}

/// Serves the simulator: one engine and one session table behind the agent listener and, when
/// asked, the trusted one, until Ctrl-C or SIGTERM.
async fn serve_simulator(
    args: SimulatorArgs,
    settings: &ServeSettings,
    shutdown: &Shutdown,
) -> anyhow::Result<()> {
    let service_settings = SimulatorSettings {
        max_sessions: args.max_sessions,
        limits: tpmddn_proto::simulator::SessionLimits {
            idle_timeout: args.session_idle_timeout,
            max_per_caller: args.max_sessions_per_caller,
        },
    };
    let listeners = tpmddn_app::serve::simulator(&service_settings)?;
    let Some(trusted_listen) = &args.trusted_listen else {
        return serve(
            "simulator",
            &args.listen,
            &args.metrics,
            listeners.agent,
            settings,
            shutdown,
        )
        .await;
    };
    let no_metrics = MetricsArgs {
        metrics_listen: None,
    };
    tokio::try_join!(
        serve(
            "simulator",
            &args.listen,
            &args.metrics,
            listeners.agent,
            settings,
            shutdown
        ),
        serve(
            "simulator trusted",
            trusted_listen,
            &no_metrics,
            listeners.trusted,
            settings,
            shutdown
        ),
    )?;
    Ok(())
}

/// `serve leaderboard` arguments.
#[derive(Debug, Args)]
pub struct LeaderboardArgs {
    /// gRPC address to listen on (`host:port`; port 0 picks a free one, printed on stdout as
    /// `leaderboard listening on ADDR`).
    #[arg(
        long,
        alias = "grpc-addr",
        env = "TPMDDN_LISTEN",
        default_value = "127.0.0.1:50056"
    )]
    listen: String,
    /// HTTP address (REST and the web page) to listen on, printed as `leaderboard http
    /// listening on ADDR`.
    #[arg(
        long,
        alias = "http-addr",
        env = "TPMDDN_HTTP_LISTEN",
        default_value = "127.0.0.1:8081"
    )]
    http_listen: String,
    /// The simulator service that replays submissions (`http://host:port`); unset: a
    /// simulator in process.
    #[arg(long, env = "TPMDDN_SIMULATOR_URL")]
    simulator: Option<String>,
    #[command(flatten)]
    bank: BankArgs,
    /// The dataset folder (every `*.jsonl` split in it can be submitted to).
    #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
    data: std::path::PathBuf,
    #[command(flatten)]
    metrics: MetricsArgs,
}

async fn serve_leaderboard(args: LeaderboardArgs, ctx: &Serving) -> anyhow::Result<()> {
    let leaderboard = tpmddn_app::serve::leaderboard(LeaderboardSettings {
        database_url: args.bank.database_url,
        data: args.data,
        simulator: Port::remote_or(args.simulator, ()),
    })
    .await?;
    let http = bind("leaderboard http", &args.http_listen).await?;
    spawn_rest(leaderboard.rest, http, &ctx.api_settings, &ctx.shutdown);
    let result = serve(
        "leaderboard",
        &args.listen,
        &args.metrics,
        leaderboard.grpc,
        &ctx.api_settings,
        &ctx.shutdown,
    )
    .await;
    leaderboard.service.shutdown().await;
    result
}

/// `serve arena` arguments.
#[derive(Debug, Args)]
pub struct ArenaArgs {
    /// gRPC address to listen on (`host:port`; port 0 picks a free one, printed on stdout as
    /// `arena listening on ADDR`).
    #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50058")]
    listen: String,
    /// The simulator service episodes are played in (`http://host:port`, its trusted
    /// listener); unset: a simulator in process.
    #[arg(long, env = "TPMDDN_SIMULATOR_URL")]
    simulator: Option<String>,
    #[command(flatten)]
    bank: BankArgs,
    /// The dataset folder: each `*.jsonl` split in it is a phase of its name.
    #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
    data: std::path::PathBuf,
    /// Time an agent has to answer an observation (`10s`, `500ms`); past it the episode ends
    /// timed out.
    #[arg(long, default_value = "10s", value_parser = crate::serve_cmd::parse_duration)]
    step_deadline: std::time::Duration,
    /// Time a dropped stream has to come back (`5m`); past it the evaluation's remaining
    /// episodes score as failures.
    #[arg(long, default_value = "5m", value_parser = crate::serve_cmd::parse_duration)]
    resume_grace: std::time::Duration,
    #[command(flatten)]
    metrics: MetricsArgs,
}

async fn serve_arena(args: ArenaArgs, ctx: &Serving) -> anyhow::Result<()> {
    let arena = tpmddn_app::arena::arena(tpmddn_app::arena::ArenaSettings {
        database_url: args.bank.database_url,
        data: args.data,
        simulator: Port::remote_or(args.simulator, ()),
        step_deadline: args.step_deadline,
        resume_grace: args.resume_grace,
    })
    .await?;
    serve(
        "arena",
        &args.listen,
        &args.metrics,
        arena.grpc,
        &ctx.api_settings,
        &ctx.shutdown,
    )
    .await
}

/// `serve orchestrator` arguments.
#[derive(Debug, Args)]
pub struct OrchestratorArgs {
    /// gRPC address to listen on (`host:port`; port 0 picks a free one, printed on stdout as
    /// `orchestrator listening on ADDR`).
    #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50055")]
    listen: String,
    /// HTTP (REST) address to listen on, printed as `orchestrator http listening on ADDR`.
    #[arg(long, env = "TPMDDN_HTTP_LISTEN", default_value = "127.0.0.1:8080")]
    http_listen: String,
    /// The simulator service (`http://host:port`); unset: a simulator in process.
    #[arg(long, env = "TPMDDN_SIMULATOR_URL")]
    simulator: Option<String>,
    /// The mapping service; unset: MASMap in process over the memory bank.
    #[arg(long, env = "TPMDDN_MAPPING_URL")]
    mapping: Option<String>,
    /// The decision service; unset: the embedded reasoner in process.
    #[arg(long, env = "TPMDDN_DECISION_URL")]
    decision: Option<String>,
    /// The planner service (planner and policy); unset: both in process.
    #[arg(long, env = "TPMDDN_PLANNER_URL")]
    planner: Option<String>,
    #[command(flatten)]
    bank: BankArgs,
    /// The dataset folder (every `*.jsonl` split in it is offered).
    #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
    data: std::path::PathBuf,
    /// The embedded reasoner's model directory, for an in-process reasoner.
    #[arg(long, env = "TPMDDN_MODEL_DIR")]
    model_dir: Option<std::path::PathBuf>,
    /// Seed of the in-process noisy detector.
    #[arg(long, env = "TPMDDN_NOISE_SEED", default_value_t = 0)]
    noise_seed: u64,
    /// Run workers: episodes of the episodes API run at once (1 to 256). Each takes the next
    /// episode round robin across submitters (a submitter's oldest run first), so a large run
    /// does not hold back the runs of others.
    #[arg(long, env = "TPMDDN_RUN_WORKERS", default_value_t = tpmddn_orchestrator::api::manager::DEFAULT_RUN_WORKERS)]
    run_workers: usize,
    /// A run with more than this share of its episodes failed (after their retry) ends
    /// `failed`; with fewer, but some, `degraded` (a fraction in [0, 1]).
    #[arg(long, env = "TPMDDN_FAILED_EPISODE_THRESHOLD", default_value_t = tpmddn_orchestrator::api::manager::DEFAULT_FAILED_EPISODE_THRESHOLD)]
    failed_episode_threshold: f64,
    #[command(flatten)]
    metrics: MetricsArgs,
}

async fn serve_orchestrator(args: OrchestratorArgs, ctx: &Serving) -> anyhow::Result<()> {
    let decision = match args.decision {
        Some(url) => Port::Remote(url),
        None => {
            let model_dir = args
                .model_dir
                .unwrap_or_else(tpmddn_decision::default_model_dir);
            crate::reason_cmd::ensure_model(&model_dir)?;
            Port::Local(LocalReasoner {
                model_dir,
                type_oracle: None,
            })
        }
    };
    let ports = AgentPorts {
        mapping: Port::remote_or(
            args.mapping,
            LocalMapping {
                noise_seed: args.noise_seed,
            },
        ),
        decision,
        planner: Port::remote_or(args.planner, ()),
    };
    let orchestrator = tpmddn_app::serve::orchestrator(OrchestratorSettings {
        database_url: args.bank.database_url,
        data: args.data,
        simulator: Port::remote_or(args.simulator, ()),
        ports,
        run: tpmddn_orchestrator::api::RunSettings {
            workers: args.run_workers,
            failed_episode_threshold: args.failed_episode_threshold,
            ..Default::default()
        },
    })
    .await?;
    let manager = orchestrator.manager;
    // On the signal the workers stop taking episodes and those in progress get the grace to
    // finish, while the servers drain their calls.
    let draining = {
        let (manager, stop, grace) = (
            manager.clone(),
            ctx.shutdown.wait(),
            ctx.api_settings.shutdown_grace,
        );
        tokio::spawn(async move {
            stop.await;
            manager.drain(grace).await
        })
    };
    let http = bind("orchestrator http", &args.http_listen).await?;
    spawn_rest(orchestrator.rest, http, &ctx.api_settings, &ctx.shutdown);
    let result = serve(
        "orchestrator",
        &args.listen,
        &args.metrics,
        orchestrator.grpc,
        &ctx.api_settings,
        &ctx.shutdown,
    )
    .await;
    if ctx.shutdown.is_triggered() {
        let _ = draining.await;
    } else {
        draining.abort();
        manager.shutdown().await;
    }
    result
}

/// Binds `listen` and announces the bound address on stdout as `<name> listening on ADDR`.
async fn bind(name: &str, listen: &str) -> anyhow::Result<tokio::net::TcpListener> {
    let listener = tokio::net::TcpListener::bind(listen)
        .await
        .with_context(|| format!("binding {listen}"))?;
    let addr = listener.local_addr()?;
    println!("{name} listening on {addr}");
    tracing::info!(%addr, "{name} listening");
    Ok(listener)
}

/// Serves `service` with gRPC health (SERVING for its names) and reflection on `listen` behind
/// the guards of `settings` until `shutdown`, plus `/metrics` when asked.
async fn serve(
    name: &str,
    listen: &str,
    metrics: &MetricsArgs,
    service: GrpcService,
    settings: &ServeSettings,
    shutdown: &Shutdown,
) -> anyhow::Result<()> {
    let GrpcService {
        routes,
        names: serving,
    } = service;
    let listener = bind(name, listen).await?;
    let routes = match &metrics.metrics_listen {
        Some(addr) => {
            let metrics = Arc::new(Metrics::default());
            let http = bind(&format!("{name} metrics"), addr).await?;
            spawn_rest(metrics_app(&metrics), http, settings, shutdown);
            counted(routes, metrics)
        }
        None => routes,
    };
    let (router, health) =
        tpmddn_proto::server::grpc_router_with(routes, &serving, settings).await?;
    let reporter = health.clone();
    let names: Vec<String> = serving.iter().map(|s| s.to_string()).collect();
    let stopping = shutdown.wait();
    tokio::spawn(async move {
        stopping.await;
        // Callers that look see the server going before its listener closes.
        for name in names {
            reporter
                .set_service_status(&name, tonic_health::ServingStatus::NotServing)
                .await;
        }
    });
    tpmddn_proto::server::serve_router_with(router, listener, settings, shutdown).await?;
    drop(health);
    Ok(())
}

/// Runs a `serve` command until Ctrl-C or SIGTERM.
pub fn run(cli: ServeCli) -> anyhow::Result<()> {
    let runtime = crate::multi_thread_runtime(None)?;
    let ServeCli { guards, command } = cli;
    runtime.block_on(async move {
        let ctx = Serving::new(&guards)?;
        let (settings, shutdown) = (&ctx.settings, &ctx.shutdown);
        match command {
            ServeCommand::Simulator(args) => serve_simulator(args, settings, shutdown).await,
            ServeCommand::Planner {
                listen,
                mapping,
                metrics,
            } => {
                let service = tpmddn_app::serve::planner(mapping.as_deref()).await?;
                serve("planner", &listen, &metrics, service, settings, shutdown).await
            }
            ServeCommand::Mapping(args) => {
                let service = tpmddn_app::serve::mapping(
                    &args.bank.database_url,
                    args.detector.into(),
                    args.noise_seed,
                )
                .await?;
                serve(
                    "mapping",
                    &args.listen,
                    &args.metrics,
                    service,
                    settings,
                    shutdown,
                )
                .await
            }
            ServeCommand::Orchestrator(args) => serve_orchestrator(args, &ctx).await,
            ServeCommand::Leaderboard(args) => serve_leaderboard(args, &ctx).await,
            ServeCommand::Arena(args) => serve_arena(args, &ctx).await,
            ServeCommand::Decision(args) => {
                // Installing the model (when missing) and loading it take a while: both run
                // off the runtime.
                let reasoner = args.reasoner.clone();
                let reasoner = tokio::task::spawn_blocking(move || reasoner.settings_with_model())
                    .await
                    .context("building the decision service")??;
                let service =
                    tpmddn_app::serve::decision(&args.bank.database_url, reasoner).await?;
                serve(
                    "decision",
                    &args.listen,
                    &args.metrics,
                    service,
                    settings,
                    shutdown,
                )
                .await
            }
        }
    })
}

/// Serves `app` on `http` behind the guards of `settings` in the background until `shutdown`
/// (a failure is logged).
fn spawn_rest(
    app: axum::Router,
    http: tokio::net::TcpListener,
    settings: &ServeSettings,
    shutdown: &Shutdown,
) {
    let (settings, shutdown) = (settings.clone(), shutdown.clone());
    tokio::spawn(async move {
        if let Err(e) = tpmddn_api::serve_rest_with(app, http, &settings, &shutdown).await {
            tracing::error!(error = %e, "the REST server failed");
        }
    });
}
