//! `tpmddn serve ...`: run services as gRPC servers.

use std::sync::Arc;

use anyhow::Context;
use clap::Subcommand;
use tpmddn_simulator::SimulatorEngine;

/// Services that can be served.
#[derive(Debug, Subcommand)]
pub enum ServeCommand {
    /// The simulator service (gRPC, with health and reflection): many concurrent sessions.
    Simulator {
        /// Address to listen on (`host:port`; port 0 picks a free one, printed on stdout).
        #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50051")]
        listen: String,
        /// Most sessions open at once.
        #[arg(long, env = "TPMDDN_MAX_SESSIONS", default_value_t = 1024)]
        max_sessions: usize,
    },
    /// The motion planner (`tpmddn.v1.Planner`: plan, correct) and the fast-tempo policy
    /// (`tpmddn.v1.Policy`: act), gRPC with health and reflection. Grids come inline in each
    /// request until the memory bank serves them.
    Planner {
        /// Address to listen on (`host:port`; port 0 picks a free one, printed on stdout).
        #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50053")]
        listen: String,
    },
}

pub fn run(command: ServeCommand) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async move {
        match command {
            ServeCommand::Simulator {
                listen,
                max_sessions,
            } => {
                let listener = tokio::net::TcpListener::bind(&listen)
                    .await
                    .with_context(|| format!("binding {listen}"))?;
                let addr = listener.local_addr()?;
                println!("simulator listening on {addr}");
                tracing::info!(%addr, "simulator listening");
                let engine = Arc::new(SimulatorEngine::new(
                    tpmddn_simulator::Catalogue::embedded(),
                    max_sessions,
                ));
                tpmddn_proto::server::serve_simulator(engine, listener, shutdown_signal()).await?;
                Ok(())
            }
            ServeCommand::Planner { listen } => {
                let listener = tokio::net::TcpListener::bind(&listen)
                    .await
                    .with_context(|| format!("binding {listen}"))?;
                let addr = listener.local_addr()?;
                println!("planner listening on {addr}");
                tracing::info!(%addr, "planner listening");
                let (router, _health) = tpmddn_proto::planner::planner_router(
                    Arc::new(tpmddn_planner::AffordancePlanner),
                    Arc::new(tpmddn_planner::DetectionPolicy::default()),
                )
                .await?;
                tpmddn_proto::server::serve_router(router, listener, shutdown_signal()).await?;
                Ok(())
            }
        }
    })
}

/// Resolves on Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
