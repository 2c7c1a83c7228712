//! The memory bank every stateful service works on, what a service tells callers of it, and
//! the Arena's stores in it (participants and their token hashes, evaluations).

use std::sync::Arc;

use tpmddn_core::arena::ParticipantStore;
use tpmddn_memory::{Dialect, SqlMemoryBank, redact_url};
use tpmddn_proto::bank::BankIdentity;

use crate::AppError;

/// Opens (and migrates) the memory bank at `url` (`sqlite://FILE?mode=rwc`, `sqlite::memory:`,
/// `postgres://...`); an error names the URL without its credentials.
pub async fn open_bank(url: &str) -> Result<Arc<SqlMemoryBank>, AppError> {
    let bank = SqlMemoryBank::connect(url)
        .await
        .map_err(|source| AppError::OpenBank {
            url: redact_url(url),
            source,
        })?;
    Ok(Arc::new(bank))
}

/// Opens (and migrates) the memory bank at `url`, as [`open_bank`] does, as the participant
/// store (`tpmddn participants`; the Arena and the leaderboard read the same table). A service
/// that needs both Arena stores opens the bank once with [`open_bank`]: it implements both.
pub async fn open_participants(url: &str) -> Result<Arc<dyn ParticipantStore>, AppError> {
    let bank: Arc<dyn ParticipantStore> = open_bank(url).await?;
    Ok(bank)
}

/// What a service tells callers of its memory bank (`tpmddn.v1.MemoryBankInfo`), so that a
/// client can refuse a service working on another bank.
pub fn bank_identity(bank: &SqlMemoryBank) -> BankIdentity {
    BankIdentity {
        bank_id: bank.bank_id().to_string(),
        dialect: match bank.dialect() {
            Dialect::Sqlite => "sqlite",
            Dialect::Postgres => "postgres",
        }
        .to_string(),
    }
}
