//! The TP-MDDN memory banks over sqlx: SQLite (a file in WAL mode, the default) or Postgres,
//! chosen by a database URL. This is the only crate of the workspace that writes SQL.
//!
//! [`SqlMemoryBank`] implements every memory-bank port of [`tpmddn_core::memory`] and the run
//! store of the episodes API ([`tpmddn_core::runs::RunStore`], tables `runs` and
//! `run_episodes`) and the leaderboard's submission store
//! ([`tpmddn_core::leaderboard::SubmissionStore`], table `submissions`) and the Arena's
//! participant and evaluation stores ([`tpmddn_core::arena::ParticipantStore`], table
//! `participants`; [`tpmddn_core::arena::EvaluationStore`], tables `arena_evaluations` and
//! `arena_episodes`). Both backends run through sqlx's runtime-generic `Any` driver with the
//! same SQL text (`$n` placeholders, `ON CONFLICT`, `RETURNING` are common to both); only the
//! schema differs per dialect ([`migrations`]). Migrations are embedded and applied on open.
//!
//! Guarantees: every update is one transaction (a crash mid-update leaves the bank as it was
//! before it); every write transaction starts by writing the episode row, so on SQLite it takes
//! the write lock first (no lock upgrade can fail) and on Postgres writers of one episode are
//! serialised; an unknown episode id is [`ErrorKind::NotFound`] and changes nothing.
//!
//! [`ErrorKind::NotFound`]: tpmddn_core::ErrorKind::NotFound

#![warn(missing_docs)]

mod arena;
mod bank;
mod episodes;
mod error;
mod leaderboard;
pub mod migrations;
mod objects;
mod reasoner;
mod rows;
mod runs;
mod targets;
mod trajectory;

pub use bank::{SqlMemoryBank, redact_url};
pub use episodes::MAX_EPISODE_ID_BYTES;
pub use error::MemoryError;
pub use migrations::Dialect;
