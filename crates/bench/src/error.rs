//! The errors of the benchmark crate.

use tpmddn_core::CoreError;

/// What went wrong while loading, generating or evaluating.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A line of an input file (a demand catalogue or a dataset split) is wrong.
    #[error("{path}:{line}: {message}")]
    Line {
        /// The file (or the name given for an in-memory text).
        path: String,
        /// The line number, from 1.
        line: usize,
        /// What is wrong, naming the offending value.
        message: String,
    },
    /// A whole input file is wrong (no header, wrong episode count...).
    #[error("{path}: {message}")]
    File {
        /// The file (or the name given for an in-memory text).
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A setting is out of range.
    #[error("invalid setting: {0}")]
    Settings(String),
    /// A port (the simulator, or a service an agent calls) failed.
    #[error("{0}")]
    Simulator(#[from] CoreError),
    /// Generating a split failed.
    #[error("generating split {split}: {message}")]
    Generation {
        /// The split.
        split: String,
        /// What went wrong.
        message: String,
    },
    /// The agent did not answer in time (an outside agent past its step deadline, or gone
    /// past its grace period): the episode ends scored as it stands, as
    /// [`crate::record::StopReason::TimedOut`].
    #[error("episode {episode}: the agent did not answer in time: {message}")]
    AgentTimedOut {
        /// The episode id.
        episode: String,
        /// What was waited for, and how long.
        message: String,
    },
    /// An episode cannot be run or scored (its house does not match the dataset...).
    #[error("episode {episode}: {message}")]
    Episode {
        /// The episode id.
        episode: String,
        /// What went wrong.
        message: String,
    },
}

impl BenchError {
    /// The kind of failure: a port's own kind, `InvalidArgument` for a bad setting, `Internal`
    /// otherwise.
    pub fn kind(&self) -> tpmddn_core::ErrorKind {
        match self {
            BenchError::Simulator(e) => e.kind,
            BenchError::Settings(_) => tpmddn_core::ErrorKind::InvalidArgument,
            BenchError::AgentTimedOut { .. } => tpmddn_core::ErrorKind::DeadlineExceeded,
            _ => tpmddn_core::ErrorKind::Internal,
        }
    }

    /// A [`BenchError::Line`] error.
    pub fn line(path: impl Into<String>, line: usize, message: impl Into<String>) -> Self {
        BenchError::Line {
            path: path.into(),
            line,
            message: message.into(),
        }
    }

    /// A [`BenchError::Io`] error for `path`.
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        BenchError::Io {
            path: path.display().to_string(),
            source,
        }
    }

    /// A [`BenchError::Episode`] error.
    pub fn episode(episode: impl Into<String>, message: impl Into<String>) -> Self {
        BenchError::Episode {
            episode: episode.into(),
            message: message.into(),
        }
    }

    /// The line number for a [`BenchError::Line`] error.
    pub fn line_number(&self) -> Option<usize> {
        match self {
            BenchError::Line { line, .. } => Some(*line),
            _ => None,
        }
    }
}

/// FNV-1a, 64 bits: a stable fingerprint of a file's bytes (recorded in dataset headers so a
/// split can be traced to the demand catalogue it was made from).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
