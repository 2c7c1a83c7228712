//! `tpmddn serve ...`: run services as gRPC servers.

use clap::Subcommand;

/// Services that can be served.
#[derive(Debug, Subcommand)]
pub enum ServeCommand {
    /// The simulator service (gRPC, with health and reflection).
    Simulator {
        /// Address to listen on.
        #[arg(long, env = "TPMDDN_LISTEN", default_value = "127.0.0.1:50051")]
        listen: String,
    },
}

pub fn run(command: ServeCommand) -> anyhow::Result<()> {
    match command {
        ServeCommand::Simulator { listen } => {
            anyhow::bail!("serving on {listen} needs the proto crate (in progress)")
        }
    }
}
