//! The bank itself: [`SqlMemoryBank`], its connection pool, opening a database by URL (WAL on
//! SQLite files), the embedded migrations applied on open, and the bank's identity.

use std::str::FromStr;
use std::time::Duration;

use sqlx::any::AnyPoolOptions;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode};
use sqlx::{AnyPool, ConnectOptions, Connection, Row};
use tpmddn_core::CoreError;

use crate::error::MemoryError;
use crate::migrations::{self, Dialect};
use crate::rows::now_ms;

/// A memory bank in a SQL database (SQLite or Postgres). Cheap to clone (a connection pool).
#[derive(Debug, Clone)]
pub struct SqlMemoryBank {
    pub(crate) pool: AnyPool,
    dialect: Dialect,
    url: String,
    bank_id: String,
}

/// `url` with any password replaced by `***`, for messages and logs.
pub fn redact_url(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let userinfo = &url[s + 3..at];
            match userinfo.find(':') {
                Some(c) => format!("{}{}:***{}", &url[..s + 3], &userinfo[..c], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

impl SqlMemoryBank {
    /// Opens the bank at `url` and applies the embedded migrations:
    ///
    /// * `sqlite://PATH` or `sqlite:PATH` or a bare file path: a SQLite file, created if
    ///   missing, switched to WAL mode;
    /// * `sqlite::memory:`: a private in-memory SQLite database (tests);
    /// * `postgres://USER@HOST:PORT/DB` (or `postgresql://`): Postgres.
    pub async fn connect(url: &str) -> Result<Self, MemoryError> {
        sqlx::any::install_default_drivers();
        let shown = redact_url(url);
        if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            // One direct attempt first: an unreachable server fails at once, where the pool
            // would retry until its acquire timeout.
            let probe =
                sqlx::AnyConnection::connect(url)
                    .await
                    .map_err(|source| MemoryError::Connect {
                        url: shown.clone(),
                        source,
                    })?;
            probe.close().await.map_err(|source| MemoryError::Connect {
                url: shown.clone(),
                source,
            })?;
            let pool = AnyPoolOptions::new()
                .max_connections(8)
                .acquire_timeout(Duration::from_secs(10))
                .connect(url)
                .await
                .map_err(|source| MemoryError::Connect {
                    url: shown.clone(),
                    source,
                })?;
            return Self::migrated(pool, Dialect::Postgres, shown).await;
        }
        let (sqlite_url, in_memory) = sqlite_url(url)?;
        if !in_memory {
            // WAL is a property of the file: set it once with a dedicated connection (it needs
            // an exclusive lock that a busy pool could not give), then open the pool.
            let options = SqliteConnectOptions::from_str(&sqlite_url)
                .map_err(|source| MemoryError::Connect {
                    url: shown.clone(),
                    source,
                })?
                .create_if_missing(true)
                .journal_mode(SqliteJournalMode::Wal);
            let conn = options
                .connect()
                .await
                .map_err(|source| MemoryError::Connect {
                    url: shown.clone(),
                    source,
                })?;
            conn.close().await.map_err(|source| MemoryError::Connect {
                url: shown.clone(),
                source,
            })?;
        }
        // One connection for an in-memory database (each connection would be its own).
        let max = if in_memory { 1 } else { 4 };
        let pool = AnyPoolOptions::new()
            .max_connections(max)
            .min_connections(if in_memory { 1 } else { 0 })
            .idle_timeout(if in_memory {
                None
            } else {
                Some(Duration::from_secs(600))
            })
            .max_lifetime(if in_memory {
                None
            } else {
                Some(Duration::from_secs(1800))
            })
            .acquire_timeout(Duration::from_secs(10))
            .after_connect(move |conn, _meta| {
                Box::pin(async move {
                    if !in_memory {
                        // In WAL mode NORMAL loses no commit when the process dies (only on
                        // power loss, and then the file stays consistent) and saves an fsync
                        // on every commit, several a slow-tempo round.
                        sqlx::query("PRAGMA synchronous = NORMAL")
                            .execute(&mut *conn)
                            .await?;
                    }
                    Ok(())
                })
            })
            .connect(&sqlite_url)
            .await
            .map_err(|source| MemoryError::Connect {
                url: shown.clone(),
                source,
            })?;
        Self::migrated(pool, Dialect::Sqlite, shown).await
    }

    async fn migrated(pool: AnyPool, dialect: Dialect, url: String) -> Result<Self, MemoryError> {
        migrations::migrator(dialect)
            .run(&pool)
            .await
            .map_err(|source| MemoryError::Migrate {
                url: url.clone(),
                source,
            })?;
        let bank_id = identity(&pool)
            .await
            .map_err(|source| MemoryError::Identity {
                url: url.clone(),
                source,
            })?;
        tracing::debug!(%url, ?dialect, %bank_id, "memory bank open");
        Ok(SqlMemoryBank {
            pool,
            dialect,
            url,
            bank_id,
        })
    }

    /// The bank's identity: a random id (`bank-` and 32 hex digits) written when the bank
    /// was first opened, the same for every process that opens it.
    pub fn bank_id(&self) -> &str {
        &self.bank_id
    }

    /// The dialect of the database.
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// The URL the bank was opened with, password redacted.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Closes every connection (waits for checked-out ones).
    pub async fn close(&self) {
        self.pool.close().await;
    }
}

/// The bank's identity, written first if it has none (by whichever process gets there
/// first: the others read the winner's).
async fn identity(pool: &AnyPool) -> Result<String, CoreError> {
    let fresh = tpmddn_core::limits::unguessable_id("bank")?;
    sqlx::query(
        "INSERT INTO bank_identity (singleton, bank_id, created_ms) VALUES (1, $1, $2) \
         ON CONFLICT (singleton) DO NOTHING",
    )
    .bind(&fresh)
    .bind(now_ms())
    .execute(pool)
    .await
    .map_err(|e| CoreError::internal(format!("writing the bank's identity: {e}")))?;
    let row = sqlx::query("SELECT bank_id FROM bank_identity WHERE singleton = 1")
        .fetch_one(pool)
        .await
        .map_err(|e| CoreError::internal(format!("reading the bank's identity: {e}")))?;
    row.try_get::<String, _>("bank_id")
        .map_err(|e| CoreError::internal(format!("reading the bank's identity: {e}")))
}

/// The sqlx SQLite URL for `url` and whether it is in memory.
fn sqlite_url(url: &str) -> Result<(String, bool), MemoryError> {
    if url == "sqlite::memory:" || url == "sqlite://:memory:" {
        return Ok(("sqlite::memory:".to_string(), true));
    }
    let path = if let Some(rest) = url.strip_prefix("sqlite://") {
        rest
    } else if let Some(rest) = url.strip_prefix("sqlite:") {
        rest
    } else if url.contains("://") || url.is_empty() {
        return Err(MemoryError::UnsupportedUrl(url.to_string()));
    } else {
        url
    };
    if path.is_empty() {
        return Err(MemoryError::UnsupportedUrl(url.to_string()));
    }
    // Query parameters (`?mode=...`) pass through; `mode=rwc` creates the file when missing.
    let sep = if path.contains('?') { '&' } else { '?' };
    let url = if path.contains("mode=") {
        format!("sqlite://{path}")
    } else {
        format!("sqlite://{path}{sep}mode=rwc")
    };
    Ok((url, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_sqlite_file_bank_commits_in_wal_mode_without_an_fsync_each() {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("memory.db").display());
        let bank = SqlMemoryBank::connect(&url).await.unwrap();
        // Every pooled connection, not only the first: hold two at once.
        let mut a = bank.pool.acquire().await.unwrap();
        let mut b = bank.pool.acquire().await.unwrap();
        for conn in [&mut a, &mut b] {
            let (mode,): (String,) = sqlx::query_as("PRAGMA journal_mode")
                .fetch_one(&mut **conn)
                .await
                .unwrap();
            assert_eq!(mode, "wal");
            // 1 is NORMAL (2 would be FULL, an fsync on every commit).
            let (sync,): (i64,) = sqlx::query_as("PRAGMA synchronous")
                .fetch_one(&mut **conn)
                .await
                .unwrap();
            assert_eq!(sync, 1);
        }
    }

    #[test]
    fn urls_pick_the_backend() {
        assert_eq!(
            sqlite_url("sqlite:///tmp/a.db").unwrap(),
            ("sqlite:///tmp/a.db?mode=rwc".to_string(), false)
        );
        assert_eq!(
            sqlite_url("memory.db").unwrap(),
            ("sqlite://memory.db?mode=rwc".to_string(), false)
        );
        assert!(sqlite_url("sqlite::memory:").unwrap().1);
        assert!(sqlite_url("mysql://x").is_err());
        assert!(sqlite_url("").is_err());
    }

    #[test]
    fn passwords_are_redacted() {
        assert_eq!(
            redact_url("postgres://me:secret@db:5432/x"),
            "postgres://me:***@db:5432/x"
        );
        assert_eq!(redact_url("postgres://me@db/x"), "postgres://me@db/x");
        assert_eq!(redact_url("sqlite://a.db"), "sqlite://a.db");
    }
}
