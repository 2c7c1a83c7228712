//! [`MemoryError`], why a bank could not be opened, and the domain errors of database failures
//! and corrupt rows.

use tpmddn_core::{CoreError, ErrorKind};

/// Why a memory bank could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum MemoryError {
    /// The URL names no supported backend.
    #[error(
        "database URL {0:?}: expected sqlite://PATH, sqlite::memory:, postgres://... or a file path"
    )]
    UnsupportedUrl(String),
    /// Connecting failed.
    #[error("connecting to {url}: {source}")]
    Connect {
        /// The URL, without credentials.
        url: String,
        /// What sqlx said.
        source: sqlx::Error,
    },
    /// Applying the embedded migrations failed.
    #[error("migrating {url}: {source}")]
    Migrate {
        /// The URL, without credentials.
        url: String,
        /// What sqlx said.
        source: sqlx::migrate::MigrateError,
    },
    /// The bank's identity could not be read or written.
    #[error("the identity of {url}: {source}")]
    Identity {
        /// The URL, without credentials.
        url: String,
        /// What went wrong.
        source: CoreError,
    },
}

impl From<MemoryError> for CoreError {
    fn from(e: MemoryError) -> Self {
        let kind = match &e {
            MemoryError::UnsupportedUrl(_) => ErrorKind::InvalidArgument,
            MemoryError::Connect { .. } => ErrorKind::Unavailable,
            MemoryError::Migrate { .. } | MemoryError::Identity { .. } => ErrorKind::Internal,
        };
        CoreError::new(kind, e.to_string())
    }
}

/// The domain error of a database failure during `what`.
pub(crate) fn db(what: &str) -> impl FnOnce(sqlx::Error) -> CoreError + '_ {
    move |e| {
        let kind = match &e {
            sqlx::Error::PoolTimedOut | sqlx::Error::PoolClosed | sqlx::Error::Io(_) => {
                ErrorKind::Unavailable
            }
            sqlx::Error::Database(d) if d.is_unique_violation() => ErrorKind::AlreadyExists,
            sqlx::Error::Database(d) if d.is_check_violation() => ErrorKind::InvalidArgument,
            _ => ErrorKind::Internal,
        };
        CoreError::new(kind, format!("memory bank: {what}: {e}"))
    }
}

/// A stored value out of its domain range (a corrupt row).
pub(crate) fn corrupt(what: &str, value: impl std::fmt::Display) -> CoreError {
    CoreError::internal(format!(
        "memory bank: stored {what} {value} is out of range"
    ))
}
