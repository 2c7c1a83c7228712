//! Why the application could not be wired.

use std::path::PathBuf;

use tpmddn_bench::BenchError;
use tpmddn_core::CoreError;
use tpmddn_decision::DecisionError;
use tpmddn_memory::MemoryError;
use tpmddn_proto::server::ServeError;

/// What went wrong while turning settings into wired services. Each variant's message says
/// what was being built and includes its cause.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// A port (a client's connection, a service's start, a bank check) failed.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The memory bank of the in-process services could not be opened.
    #[error(transparent)]
    Memory(#[from] MemoryError),
    /// The memory bank of a served service could not be opened.
    #[error("opening the memory bank {url}: {source}")]
    OpenBank {
        /// The bank's URL without credentials.
        url: String,
        /// Why.
        source: MemoryError,
    },
    /// The embedded reasoner's model could not be loaded.
    #[error("loading the embedded reasoner: {source}")]
    LoadReasoner {
        /// Why.
        source: DecisionError,
    },
    /// A reasoner backend was refused (an OpenAI-compatible endpoint's configuration).
    #[error(transparent)]
    Decision(#[from] DecisionError),
    /// A gRPC router could not be built.
    #[error(transparent)]
    Serve(#[from] ServeError),
    /// No loopback port could be served on.
    #[error("serving on a loopback port: {0}")]
    Loopback(std::io::Error),
    /// The dataset folder could not be read.
    #[error("reading {}: {source}", dir.display())]
    ReadDataset {
        /// The folder.
        dir: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A split of the dataset folder could not be loaded.
    #[error("loading {}: {source}", path.display())]
    LoadSplit {
        /// The split's file.
        path: PathBuf,
        /// Why.
        source: BenchError,
    },
    /// The dataset folder holds no split.
    #[error("no dataset splits (*.jsonl) in {}", .0.display())]
    NoSplits(PathBuf),
    /// A task building a service off the async runtime panicked or was cancelled.
    #[error("{task}: {source}")]
    Task {
        /// What the task was building.
        task: &'static str,
        /// Why it did not finish.
        source: tokio::task::JoinError,
    },
}
