//! The TP-MDDN memory banks over sqlx: SQLite (a file in WAL mode, the default) or Postgres,
//! chosen by a database URL. This is the only crate of the workspace that writes SQL.
//!
//! [`SqlMemoryBank`] implements every memory-bank port of [`tpmddn_core::memory`] and the run
//! store of the episodes API ([`tpmddn_core::runs::RunStore`], tables `runs` and
//! `run_episodes`) and the leaderboard's submission store
//! ([`tpmddn_core::leaderboard::SubmissionStore`], table `submissions`). Both
//! backends run through sqlx's runtime-generic `Any` driver with the same SQL text (`$n`
//! placeholders, `ON CONFLICT`, `RETURNING` are common to both); only the schema differs per
//! dialect ([`migrations`]). Migrations are embedded and applied on open.
//!
//! Guarantees: every update is one transaction (a crash mid-update leaves the bank as it was
//! before it); every write transaction starts by writing the episode row, so on SQLite it takes
//! the write lock first (no lock upgrade can fail) and on Postgres writers of one episode are
//! serialised; an unknown episode id is [`ErrorKind::NotFound`] and changes nothing.

#![warn(missing_docs)]

mod leaderboard;
pub mod migrations;
mod runs;

use std::str::FromStr;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use async_trait::async_trait;
use sqlx::any::{AnyPoolOptions, AnyRow};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode};
use sqlx::{AnyPool, ConnectOptions, Connection, FromRow, Row};
use tpmddn_core::memory::{
    EpisodeMemory, EpisodeRecord, MapCommit, MapLayer, MapSnapshot, MapUpdate, NewEpisode,
    ObjectMemory, ObjectMemoryEntry, ReasonerCallRecord, ReasonerMemory, SubtaskRecord,
    TargetFeedback, TargetMemory, TargetMemoryEntry, TrajectoryMemory, TrajectoryStep,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError, ErrorKind};

pub use migrations::Dialect;

/// Longest episode id accepted, bytes.
pub const MAX_EPISODE_ID_BYTES: usize = 200;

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

/// A memory bank in a SQL database (SQLite or Postgres). Cheap to clone (a connection pool).
#[derive(Debug, Clone)]
pub struct SqlMemoryBank {
    pool: AnyPool,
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

// ---------------------------------------------------------------------------------------------
// Errors and conversions.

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

/// A stored error (columns `error`, its message, and `error_kind`, an [`ErrorKind`] name):
/// `None` without a message; a message stored without a kind (before migration 4) or with a
/// kind this build does not know reads as `Internal`.
pub(crate) fn stored_error(row: &AnyRow) -> Result<Option<CoreError>, sqlx::Error> {
    let message: Option<String> = row.try_get("error")?;
    let kind: Option<String> = row.try_get("error_kind")?;
    Ok(message.map(|m| {
        let kind = kind
            .as_deref()
            .and_then(ErrorKind::from_name)
            .unwrap_or(ErrorKind::Internal);
        CoreError::new(kind, m)
    }))
}

pub(crate) fn get_u32(row: &AnyRow, col: &str) -> Result<u32, sqlx::Error> {
    let v: i64 = row.try_get(col)?;
    u32::try_from(v).map_err(|e| sqlx::Error::Decode(format!("{col} = {v}: {e}").into()))
}

fn get_u64(row: &AnyRow, col: &str) -> Result<u64, sqlx::Error> {
    let v: i64 = row.try_get(col)?;
    u64::try_from(v).map_err(|e| sqlx::Error::Decode(format!("{col} = {v}: {e}").into()))
}

/// A u64 as the i64 SQL stores; values above `i64::MAX` are `InvalidArgument`.
fn to_i64(what: &str, v: u64) -> Result<i64, CoreError> {
    i64::try_from(v)
        .map_err(|_| CoreError::invalid_argument(format!("{what} {v} is too large to store")))
}

pub(crate) fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

fn no_episode(episode_id: &str) -> CoreError {
    CoreError::not_found(format!("no episode {episode_id:?} in the memory bank"))
}

fn check_episode_id(episode_id: &str) -> Result<(), CoreError> {
    if episode_id.is_empty() || episode_id.len() > MAX_EPISODE_ID_BYTES {
        return Err(CoreError::invalid_argument(format!(
            "episode id must be 1 to {MAX_EPISODE_ID_BYTES} bytes, got {}",
            episode_id.len()
        )));
    }
    Ok(())
}

fn feedback_to_sql(f: &TargetFeedback) -> (&'static str, &str) {
    match f {
        TargetFeedback::Success => ("success", ""),
        TargetFeedback::Obstructed => ("obstructed", ""),
        TargetFeedback::OutOfBounds => ("out_of_bounds", ""),
        TargetFeedback::OtherFailure(text) => ("other_failure", text),
    }
}

fn feedback_from_sql(kind: &str, description: String) -> Result<TargetFeedback, CoreError> {
    Ok(match kind {
        "success" => TargetFeedback::Success,
        "obstructed" => TargetFeedback::Obstructed,
        "out_of_bounds" => TargetFeedback::OutOfBounds,
        "other_failure" => TargetFeedback::OtherFailure(description),
        other => return Err(corrupt("target feedback", other)),
    })
}

fn action_feedback_from_sql(name: &str) -> Result<ActionFeedback, CoreError> {
    [
        ActionFeedback::Success,
        ActionFeedback::Obstructed,
        ActionFeedback::OutOfBounds,
    ]
    .into_iter()
    .find(|f| f.name() == name)
    .ok_or_else(|| corrupt("action feedback", name))
}

// ---------------------------------------------------------------------------------------------
// Rows.

struct EpisodeRow(EpisodeRecord);

impl<'r> FromRow<'r, AnyRow> for EpisodeRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(EpisodeRow(EpisodeRecord {
            episode_id: row.try_get("episode_id")?,
            house_id: row.try_get("house_id")?,
            instruction: row.try_get("instruction")?,
            created_ms: row.try_get("created_ms")?,
            map_revision: get_u64(row, "map_revision")?,
        }))
    }
}

const EPISODE_COLUMNS: &str = "episode_id, house_id, instruction, created_ms, map_revision";

struct SubtaskRow(SubtaskRecord);

impl<'r> FromRow<'r, AnyRow> for SubtaskRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let types: String = row.try_get("candidate_types")?;
        let candidate_types: Vec<String> = serde_json::from_str(&types)
            .map_err(|e| sqlx::Error::Decode(format!("candidate_types: {e}").into()))?;
        let status_step: Option<i64> = row.try_get("status_step")?;
        Ok(SubtaskRow(SubtaskRecord {
            index: get_u32(row, "idx")?,
            text: row.try_get("subtask_text")?,
            requirement: row.try_get("requirement")?,
            preference: row.try_get("preference")?,
            candidate_types,
            done: row.try_get::<i64, _>("done")? != 0,
            status_step: status_step
                .map(u32::try_from)
                .transpose()
                .map_err(|e| sqlx::Error::Decode(format!("status_step: {e}").into()))?,
        }))
    }
}

struct ObjectRow(ObjectMemoryEntry);

impl<'r> FromRow<'r, AnyRow> for ObjectRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(ObjectRow(ObjectMemoryEntry {
            object_id: get_u64(row, "object_id")?,
            object_class: row.try_get("object_class")?,
            center_xz: [row.try_get("center_x")?, row.try_get("center_z")?],
            bbox_xz: [
                row.try_get("min_x")?,
                row.try_get("min_z")?,
                row.try_get("max_x")?,
                row.try_get("max_z")?,
            ],
            center_y: row.try_get("center_y")?,
            score: row.try_get::<f64, _>("score")? as f32,
            observations: get_u32(row, "observations")?,
            first_seen_step: get_u32(row, "first_seen_step")?,
            last_seen_step: get_u32(row, "last_seen_step")?,
        }))
    }
}

const OBJECT_COLUMNS: &str = "object_id, object_class, center_x, center_z, center_y, min_x, \
     min_z, max_x, max_z, score, observations, first_seen_step, last_seen_step";

struct LayerRow(MapLayer);

impl<'r> FromRow<'r, AnyRow> for LayerRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(LayerRow(MapLayer {
            name: row.try_get("name")?,
            cols: get_u32(row, "grid_cols")?,
            rows: get_u32(row, "grid_rows")?,
            cell_m: row.try_get("cell_m")?,
            origin_xz: [row.try_get("origin_x")?, row.try_get("origin_z")?],
            cell_bytes: get_u32(row, "cell_bytes")?,
            data: row.try_get("data")?,
        }))
    }
}

struct TargetRow {
    entry: TargetMemoryEntry,
}

impl<'r> FromRow<'r, AnyRow> for TargetRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let kind: String = row.try_get("feedback")?;
        let description: String = row.try_get("description")?;
        let feedback = feedback_from_sql(&kind, description)
            .map_err(|e| sqlx::Error::Decode(e.message.into()))?;
        let object_id: Option<i64> = row.try_get("object_id")?;
        Ok(TargetRow {
            entry: TargetMemoryEntry {
                target_object: row.try_get("target_object")?,
                object_id: object_id
                    .map(u64::try_from)
                    .transpose()
                    .map_err(|e| sqlx::Error::Decode(format!("object_id: {e}").into()))?,
                position_xz: [row.try_get("x")?, row.try_get("z")?],
                feedback,
                subtask_index: get_u32(row, "subtask_index")?,
                step: get_u32(row, "step")?,
            },
        })
    }
}

struct StepRow(TrajectoryStep);

impl<'r> FromRow<'r, AnyRow> for StepRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let action: String = row.try_get("action_name")?;
        let feedback: String = row.try_get("feedback")?;
        let decode = |e: CoreError| sqlx::Error::Decode(e.message.into());
        Ok(StepRow(TrajectoryStep {
            step: get_u32(row, "step")?,
            action: Action::from_str(&action).map_err(decode)?,
            feedback: action_feedback_from_sql(&feedback).map_err(decode)?,
            pose: AgentPose {
                x: row.try_get("x")?,
                z: row.try_get("z")?,
                yaw_deg: row.try_get("yaw_deg")?,
                horizon_deg: row.try_get("horizon_deg")?,
            },
        }))
    }
}

struct CallRow(ReasonerCallRecord);

impl<'r> FromRow<'r, AnyRow> for CallRow {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(CallRow(ReasonerCallRecord {
            module: row.try_get("module")?,
            backend: row.try_get("backend")?,
            model: row.try_get("model")?,
            prompt: row.try_get("prompt")?,
            response: row.try_get("response")?,
            prompt_tokens: get_u64(row, "prompt_tokens")?,
            completion_tokens: get_u64(row, "completion_tokens")?,
            latency_s: row.try_get("latency_s")?,
            step: get_u32(row, "step")?,
        }))
    }
}

// ---------------------------------------------------------------------------------------------
// Shared statements.

/// Touches the episode row inside `tx` (taking the write lock first, see the crate docs);
/// `NotFound` when the episode does not exist.
async fn lock_episode(
    tx: &mut sqlx::Transaction<'_, sqlx::Any>,
    episode_id: &str,
) -> Result<(), CoreError> {
    check_episode_id(episode_id)?;
    let done = sqlx::query("UPDATE episodes SET map_revision = map_revision WHERE episode_id = $1")
        .bind(episode_id)
        .execute(&mut **tx)
        .await
        .map_err(db("locking the episode"))?;
    if done.rows_affected() == 0 {
        return Err(no_episode(episode_id));
    }
    Ok(())
}

impl SqlMemoryBank {
    /// `NotFound` unless the episode exists (for reads).
    async fn require_episode(&self, episode_id: &str) -> Result<(), CoreError> {
        check_episode_id(episode_id)?;
        let found = sqlx::query("SELECT 1 FROM episodes WHERE episode_id = $1")
            .bind(episode_id)
            .fetch_optional(&self.pool)
            .await
            .map_err(db("reading the episode"))?;
        found.map(|_| ()).ok_or_else(|| no_episode(episode_id))
    }

    async fn objects_of(
        &self,
        executor: impl sqlx::Executor<'_, Database = sqlx::Any>,
        episode_id: &str,
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError> {
        let rows: Vec<ObjectRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {OBJECT_COLUMNS} FROM objects WHERE episode_id = $1 ORDER BY object_id"
        )))
        .bind(episode_id)
        .fetch_all(executor)
        .await
        .map_err(db("reading object memory"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }
}

/// Objects written by one statement (14 parameters each; SQLite allows 32,766 a statement).
const OBJECTS_PER_STATEMENT: usize = 500;

/// `INSERT ... ON CONFLICT DO UPDATE` of `rows` objects (placeholders only: no input in it).
fn upsert_objects_sql(rows: usize) -> String {
    let mut sql = String::from(
        "INSERT INTO objects (episode_id, object_id, object_class, center_x, center_z, center_y, \
         min_x, min_z, max_x, max_z, score, observations, first_seen_step, last_seen_step) VALUES ",
    );
    for r in 0..rows {
        if r > 0 {
            sql.push_str(", ");
        }
        sql.push('(');
        for c in 0..14 {
            if c > 0 {
                sql.push_str(", ");
            }
            sql.push_str(&format!("${}", r * 14 + c + 1));
        }
        sql.push(')');
    }
    sql.push_str(
        " ON CONFLICT (episode_id, object_id) DO UPDATE SET object_class = excluded.object_class, \
         center_x = excluded.center_x, center_z = excluded.center_z, \
         center_y = excluded.center_y, min_x = excluded.min_x, min_z = excluded.min_z, \
         max_x = excluded.max_x, max_z = excluded.max_z, score = excluded.score, \
         observations = excluded.observations, first_seen_step = excluded.first_seen_step, \
         last_seen_step = excluded.last_seen_step",
    );
    sql
}

fn check_object(o: &ObjectMemoryEntry) -> Result<(), CoreError> {
    let finite = o
        .center_xz
        .iter()
        .chain(o.bbox_xz.iter())
        .all(|v| v.is_finite())
        && o.center_y.is_finite()
        && o.score.is_finite();
    if !finite || o.object_class.is_empty() {
        return Err(CoreError::invalid_argument(format!(
            "object {} ({:?}): class must be non-empty and every coordinate finite",
            o.object_id, o.object_class
        )));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Ports.

#[async_trait]
impl EpisodeMemory for SqlMemoryBank {
    async fn create_episode(&self, episode: NewEpisode) -> Result<EpisodeRecord, CoreError> {
        check_episode_id(&episode.episode_id)?;
        let created_ms = now_ms();
        let done = sqlx::query(
            "INSERT INTO episodes (episode_id, house_id, instruction, created_ms) \
             VALUES ($1, $2, $3, $4) ON CONFLICT (episode_id) DO NOTHING",
        )
        .bind(&episode.episode_id)
        .bind(&episode.house_id)
        .bind(&episode.instruction)
        .bind(created_ms)
        .execute(&self.pool)
        .await
        .map_err(db("creating the episode"))?;
        if done.rows_affected() == 0 {
            return Err(CoreError::new(
                ErrorKind::AlreadyExists,
                format!("episode {:?} exists already", episode.episode_id),
            ));
        }
        Ok(EpisodeRecord {
            episode_id: episode.episode_id,
            house_id: episode.house_id,
            instruction: episode.instruction,
            created_ms,
            map_revision: 0,
        })
    }

    async fn episode(&self, episode_id: &str) -> Result<EpisodeRecord, CoreError> {
        check_episode_id(episode_id)?;
        let row: Option<EpisodeRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {EPISODE_COLUMNS} FROM episodes WHERE episode_id = $1"
        )))
        .bind(episode_id)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("reading the episode"))?;
        row.map(|r| r.0).ok_or_else(|| no_episode(episode_id))
    }

    async fn delete_episode(&self, episode_id: &str) -> Result<(), CoreError> {
        check_episode_id(episode_id)?;
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        // Children first: no reliance on the connection's foreign-key setting.
        for sql in [
            "DELETE FROM subtasks WHERE episode_id = $1",
            "DELETE FROM objects WHERE episode_id = $1",
            "DELETE FROM targets WHERE episode_id = $1",
            "DELETE FROM trajectory WHERE episode_id = $1",
            "DELETE FROM map_layers WHERE episode_id = $1",
            "DELETE FROM reasoner_calls WHERE episode_id = $1",
            "DELETE FROM episodes WHERE episode_id = $1",
        ] {
            sqlx::query(sql)
                .bind(episode_id)
                .execute(&mut *tx)
                .await
                .map_err(db("deleting the episode"))?;
        }
        tx.commit().await.map_err(db("committing"))
    }

    async fn set_subtasks(
        &self,
        episode_id: &str,
        subtasks: Vec<SubtaskRecord>,
    ) -> Result<(), CoreError> {
        for (i, s) in subtasks.iter().enumerate() {
            if s.index as usize != i {
                return Err(CoreError::invalid_argument(format!(
                    "subtask {i} has index {}: indexes must be 0..n in order",
                    s.index
                )));
            }
        }
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        sqlx::query("DELETE FROM subtasks WHERE episode_id = $1")
            .bind(episode_id)
            .execute(&mut *tx)
            .await
            .map_err(db("replacing subtasks"))?;
        for s in &subtasks {
            let types = serde_json::to_string(&s.candidate_types)
                .map_err(|e| CoreError::internal(format!("encoding candidate types: {e}")))?;
            sqlx::query(
                "INSERT INTO subtasks (episode_id, idx, subtask_text, requirement, preference, \
                 candidate_types, done, status_step) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            )
            .bind(episode_id)
            .bind(i64::from(s.index))
            .bind(&s.text)
            .bind(&s.requirement)
            .bind(&s.preference)
            .bind(types)
            .bind(i64::from(s.done))
            .bind(s.status_step.map(i64::from))
            .execute(&mut *tx)
            .await
            .map_err(db("writing subtasks"))?;
        }
        tx.commit().await.map_err(db("committing"))
    }

    async fn subtasks(&self, episode_id: &str) -> Result<Vec<SubtaskRecord>, CoreError> {
        self.require_episode(episode_id).await?;
        let rows: Vec<SubtaskRow> = sqlx::query_as(
            "SELECT idx, subtask_text, requirement, preference, candidate_types, done, status_step \
             FROM subtasks WHERE episode_id = $1 ORDER BY idx",
        )
        .bind(episode_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading subtasks"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }

    async fn set_subtask_status(
        &self,
        episode_id: &str,
        index: u32,
        done: bool,
        step: u32,
    ) -> Result<SubtaskRecord, CoreError> {
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        let row: Option<SubtaskRow> = sqlx::query_as(
            "UPDATE subtasks SET done = $3, status_step = $4 WHERE episode_id = $1 AND idx = $2 \
             RETURNING idx, subtask_text, requirement, preference, candidate_types, done, status_step",
        )
        .bind(episode_id)
        .bind(i64::from(index))
        .bind(i64::from(done))
        .bind(i64::from(step))
        .fetch_optional(&mut *tx)
        .await
        .map_err(db("setting subtask status"))?;
        let Some(row) = row else {
            return Err(CoreError::not_found(format!(
                "episode {episode_id:?} has no subtask {index}"
            )));
        };
        tx.commit().await.map_err(db("committing"))?;
        Ok(row.0)
    }
}

#[async_trait]
impl ObjectMemory for SqlMemoryBank {
    async fn objects(
        &self,
        episode_id: &str,
        classes: &[String],
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError> {
        self.require_episode(episode_id).await?;
        let mut objects = self.objects_of(&self.pool, episode_id).await?;
        if !classes.is_empty() {
            objects.retain(|o| {
                classes
                    .iter()
                    .any(|c| c.eq_ignore_ascii_case(&o.object_class))
            });
        }
        Ok(objects)
    }

    async fn map_snapshot(&self, episode_id: &str) -> Result<MapSnapshot, CoreError> {
        // The revision is read first: a commit landing between the reads makes the snapshot
        // newer than its revision, and a commit computed from it fails its revision check.
        let episode = self.episode(episode_id).await?;
        let objects = self.objects_of(&self.pool, episode_id).await?;
        let layers = self.map_layers(episode_id, &[]).await?;
        Ok(MapSnapshot {
            revision: episode.map_revision,
            objects,
            layers,
        })
    }

    async fn map_layers(
        &self,
        episode_id: &str,
        names: &[String],
    ) -> Result<Vec<MapLayer>, CoreError> {
        self.require_episode(episode_id).await?;
        let rows: Vec<LayerRow> = sqlx::query_as(
            "SELECT name, grid_cols, grid_rows, cell_m, origin_x, origin_z, cell_bytes, data \
             FROM map_layers WHERE episode_id = $1 ORDER BY name",
        )
        .bind(episode_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading map layers"))?;
        let mut layers: Vec<MapLayer> = rows.into_iter().map(|r| r.0).collect();
        if !names.is_empty() {
            layers.retain(|l| names.contains(&l.name));
        }
        Ok(layers)
    }

    async fn commit_map(
        &self,
        episode_id: &str,
        update: MapUpdate,
    ) -> Result<MapCommit, CoreError> {
        check_episode_id(episode_id)?;
        for o in &update.objects {
            check_object(o)?;
        }
        for l in &update.layers {
            l.validate()?;
            if l.name.is_empty() || l.name.len() > 64 {
                return Err(CoreError::invalid_argument(format!(
                    "map layer name {:?} must be 1 to 64 bytes",
                    l.name
                )));
            }
        }
        let expected = to_i64("map revision", update.expected_revision)?;
        let new_objects = update.objects.iter().filter(|o| o.object_id == 0).count() as i64;
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        // Compare-and-swap on the revision; the first statement writes (see the crate docs).
        let bumped = sqlx::query(
            "UPDATE episodes SET map_revision = map_revision + 1, \
             next_object_id = next_object_id + $3 \
             WHERE episode_id = $1 AND map_revision = $2 RETURNING map_revision, next_object_id",
        )
        .bind(episode_id)
        .bind(expected)
        .bind(new_objects)
        .fetch_optional(&mut *tx)
        .await
        .map_err(db("advancing the map revision"))?;
        let Some(bumped) = bumped else {
            let current: Option<(i64,)> =
                sqlx::query_as("SELECT map_revision FROM episodes WHERE episode_id = $1")
                    .bind(episode_id)
                    .fetch_optional(&mut *tx)
                    .await
                    .map_err(db("reading the map revision"))?;
            return match current {
                None => Err(no_episode(episode_id)),
                Some((rev,)) => Ok(MapCommit::Conflict {
                    current_revision: u64::try_from(rev)
                        .map_err(|_| corrupt("map revision", rev))?,
                }),
            };
        };
        let revision: i64 = bumped.try_get("map_revision").map_err(db("decoding"))?;
        let next_id: i64 = bumped.try_get("next_object_id").map_err(db("decoding"))?;
        let mut fresh_id = next_id - new_objects;
        // Objects to update must exist: one read of the episode's ids, then one batched upsert.
        if update.objects.iter().any(|o| o.object_id != 0) {
            let existing: Vec<(i64,)> =
                sqlx::query_as("SELECT object_id FROM objects WHERE episode_id = $1")
                    .bind(episode_id)
                    .fetch_all(&mut *tx)
                    .await
                    .map_err(db("reading object ids"))?;
            let existing: std::collections::HashSet<i64> =
                existing.into_iter().map(|(id,)| id).collect();
            if let Some(o) = update
                .objects
                .iter()
                .find(|o| o.object_id != 0 && !existing.contains(&(o.object_id as i64)))
            {
                // Dropping `tx` rolls everything back.
                return Err(CoreError::not_found(format!(
                    "episode {episode_id:?} has no object {} to update",
                    o.object_id
                )));
            }
        }
        let mut written = Vec::with_capacity(update.objects.len());
        for mut o in update.objects {
            if o.object_id == 0 {
                o.object_id =
                    u64::try_from(fresh_id).map_err(|_| corrupt("object id", fresh_id))?;
                fresh_id += 1;
            }
            written.push(o);
        }
        for chunk in written.chunks(OBJECTS_PER_STATEMENT) {
            let mut query = sqlx::query(sqlx::AssertSqlSafe(upsert_objects_sql(chunk.len())));
            for o in chunk {
                query = query
                    .bind(episode_id)
                    .bind(to_i64("object id", o.object_id)?)
                    .bind(&o.object_class)
                    .bind(o.center_xz[0])
                    .bind(o.center_xz[1])
                    .bind(o.center_y)
                    .bind(o.bbox_xz[0])
                    .bind(o.bbox_xz[1])
                    .bind(o.bbox_xz[2])
                    .bind(o.bbox_xz[3])
                    .bind(f64::from(o.score))
                    .bind(i64::from(o.observations))
                    .bind(i64::from(o.first_seen_step))
                    .bind(i64::from(o.last_seen_step));
            }
            query
                .execute(&mut *tx)
                .await
                .map_err(db("writing object memory"))?;
        }
        for &id in &update.removed {
            let done = sqlx::query("DELETE FROM objects WHERE episode_id = $1 AND object_id = $2")
                .bind(episode_id)
                .bind(to_i64("object id", id)?)
                .execute(&mut *tx)
                .await
                .map_err(db("removing merged objects"))?;
            if done.rows_affected() != 1 {
                return Err(CoreError::not_found(format!(
                    "episode {episode_id:?} has no object {id} to remove"
                )));
            }
        }
        for l in &update.layers {
            sqlx::query(
                "INSERT INTO map_layers (episode_id, name, grid_cols, grid_rows, cell_m, origin_x, \
                 origin_z, cell_bytes, data, revision) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10) \
                 ON CONFLICT (episode_id, name) DO UPDATE SET grid_cols = excluded.grid_cols, \
                 grid_rows = excluded.grid_rows, cell_m = excluded.cell_m, origin_x = excluded.origin_x, \
                 origin_z = excluded.origin_z, cell_bytes = excluded.cell_bytes, \
                 data = excluded.data, revision = excluded.revision",
            )
            .bind(episode_id)
            .bind(&l.name)
            .bind(i64::from(l.cols))
            .bind(i64::from(l.rows))
            .bind(l.cell_m)
            .bind(l.origin_xz[0])
            .bind(l.origin_xz[1])
            .bind(i64::from(l.cell_bytes))
            .bind(l.data.clone())
            .bind(revision)
            .execute(&mut *tx)
            .await
            .map_err(db("writing map layers"))?;
        }
        tx.commit().await.map_err(db("committing"))?;
        Ok(MapCommit::Committed {
            revision: u64::try_from(revision).map_err(|_| corrupt("map revision", revision))?,
            objects: written,
        })
    }

    async fn reset_map(&self, episode_id: &str) -> Result<u32, CoreError> {
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        sqlx::query("UPDATE episodes SET map_revision = map_revision + 1 WHERE episode_id = $1")
            .bind(episode_id)
            .execute(&mut *tx)
            .await
            .map_err(db("advancing the map revision"))?;
        let removed = sqlx::query("DELETE FROM objects WHERE episode_id = $1")
            .bind(episode_id)
            .execute(&mut *tx)
            .await
            .map_err(db("clearing object memory"))?
            .rows_affected();
        sqlx::query("DELETE FROM map_layers WHERE episode_id = $1")
            .bind(episode_id)
            .execute(&mut *tx)
            .await
            .map_err(db("clearing map layers"))?;
        tx.commit().await.map_err(db("committing"))?;
        Ok(u32::try_from(removed).unwrap_or(u32::MAX))
    }
}

#[async_trait]
impl TargetMemory for SqlMemoryBank {
    async fn record_target(
        &self,
        episode_id: &str,
        entry: TargetMemoryEntry,
    ) -> Result<u64, CoreError> {
        if !entry.position_xz.iter().all(|v| v.is_finite()) || entry.target_object.is_empty() {
            return Err(CoreError::invalid_argument(
                "target memory entry: target_object must be non-empty and the position finite",
            ));
        }
        let (kind, description) = feedback_to_sql(&entry.feedback);
        let object_id = entry
            .object_id
            .map(|id| to_i64("object id", id))
            .transpose()?;
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        let (seq,): (i64,) = sqlx::query_as(
            "INSERT INTO targets (episode_id, target_object, object_id, x, z, feedback, \
             description, subtask_index, step) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9) \
             RETURNING seq",
        )
        .bind(episode_id)
        .bind(&entry.target_object)
        .bind(object_id)
        .bind(entry.position_xz[0])
        .bind(entry.position_xz[1])
        .bind(kind)
        .bind(description)
        .bind(i64::from(entry.subtask_index))
        .bind(i64::from(entry.step))
        .fetch_one(&mut *tx)
        .await
        .map_err(db("recording the target"))?;
        tx.commit().await.map_err(db("committing"))?;
        u64::try_from(seq).map_err(|_| corrupt("target seq", seq))
    }

    async fn targets(&self, episode_id: &str) -> Result<Vec<TargetMemoryEntry>, CoreError> {
        self.require_episode(episode_id).await?;
        let rows: Vec<TargetRow> = sqlx::query_as(
            "SELECT target_object, object_id, x, z, feedback, description, subtask_index, step \
             FROM targets WHERE episode_id = $1 ORDER BY seq",
        )
        .bind(episode_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading target memory"))?;
        Ok(rows.into_iter().map(|r| r.entry).collect())
    }
}

#[async_trait]
impl TrajectoryMemory for SqlMemoryBank {
    async fn record_step(&self, episode_id: &str, step: TrajectoryStep) -> Result<(), CoreError> {
        if !step.pose.is_finite() {
            return Err(CoreError::invalid_argument(
                "trajectory step: pose must be finite",
            ));
        }
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        let done = sqlx::query(
            "INSERT INTO trajectory (episode_id, step, action_name, feedback, x, z, yaw_deg, \
             horizon_deg) VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
             ON CONFLICT (episode_id, step) DO NOTHING",
        )
        .bind(episode_id)
        .bind(i64::from(step.step))
        .bind(step.action.name())
        .bind(step.feedback.name())
        .bind(step.pose.x)
        .bind(step.pose.z)
        .bind(step.pose.yaw_deg)
        .bind(step.pose.horizon_deg)
        .execute(&mut *tx)
        .await
        .map_err(db("recording the step"))?;
        if done.rows_affected() == 0 {
            return Err(CoreError::new(
                ErrorKind::AlreadyExists,
                format!("episode {episode_id:?} has a step {} already", step.step),
            ));
        }
        tx.commit().await.map_err(db("committing"))
    }

    async fn trajectory(&self, episode_id: &str) -> Result<Vec<TrajectoryStep>, CoreError> {
        self.require_episode(episode_id).await?;
        let rows: Vec<StepRow> = sqlx::query_as(
            "SELECT step, action_name, feedback, x, z, yaw_deg, horizon_deg FROM trajectory \
             WHERE episode_id = $1 ORDER BY step",
        )
        .bind(episode_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading the trajectory"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }
}

#[async_trait]
impl ReasonerMemory for SqlMemoryBank {
    async fn record_reasoner_call(
        &self,
        episode_id: &str,
        call: ReasonerCallRecord,
    ) -> Result<u64, CoreError> {
        if !call.latency_s.is_finite() {
            return Err(CoreError::invalid_argument(
                "reasoner call: latency_s must be finite",
            ));
        }
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        let (seq,): (i64,) = sqlx::query_as(
            "INSERT INTO reasoner_calls (episode_id, module, backend, model, prompt, response, \
             prompt_tokens, completion_tokens, latency_s, step, created_ms) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11) RETURNING seq",
        )
        .bind(episode_id)
        .bind(&call.module)
        .bind(&call.backend)
        .bind(&call.model)
        .bind(&call.prompt)
        .bind(&call.response)
        .bind(to_i64("prompt tokens", call.prompt_tokens)?)
        .bind(to_i64("completion tokens", call.completion_tokens)?)
        .bind(call.latency_s)
        .bind(i64::from(call.step))
        .bind(now_ms())
        .fetch_one(&mut *tx)
        .await
        .map_err(db("recording the reasoner call"))?;
        tx.commit().await.map_err(db("committing"))?;
        u64::try_from(seq).map_err(|_| corrupt("reasoner call seq", seq))
    }

    async fn reasoner_calls(&self, episode_id: &str) -> Result<Vec<ReasonerCallRecord>, CoreError> {
        self.require_episode(episode_id).await?;
        let rows: Vec<CallRow> = sqlx::query_as(
            "SELECT module, backend, model, prompt, response, prompt_tokens, completion_tokens, \
             latency_s, step FROM reasoner_calls WHERE episode_id = $1 ORDER BY seq",
        )
        .bind(episode_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading reasoner calls"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }

    async fn cached_answer(&self, key: &str) -> Result<Option<String>, CoreError> {
        let row: Option<(String,)> =
            sqlx::query_as("SELECT answer FROM reasoner_cache WHERE cache_key = $1")
                .bind(key)
                .fetch_optional(&self.pool)
                .await
                .map_err(db("reading the reasoner cache"))?;
        Ok(row.map(|(a,)| a))
    }

    async fn cache_answer(&self, key: &str, answer: &str) -> Result<(), CoreError> {
        if key.is_empty() {
            return Err(CoreError::invalid_argument(
                "reasoner cache key must be non-empty",
            ));
        }
        sqlx::query(
            "INSERT INTO reasoner_cache (cache_key, answer, created_ms) VALUES ($1, $2, $3) \
             ON CONFLICT (cache_key) DO UPDATE SET answer = excluded.answer, \
             created_ms = excluded.created_ms",
        )
        .bind(key)
        .bind(answer)
        .bind(now_ms())
        .execute(&self.pool)
        .await
        .map_err(db("writing the reasoner cache"))?;
        Ok(())
    }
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

    #[test]
    fn every_migration_file_is_embedded() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../migrations");
        for (dir, embedded) in [
            ("sqlite", migrations::SQLITE),
            ("postgres", migrations::POSTGRES),
        ] {
            let mut files: Vec<String> = std::fs::read_dir(root.join(dir))
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".sql"))
                .collect();
            files.sort();
            assert_eq!(files.len(), embedded.len(), "{dir}: {files:?}");
            for (file, (version, _, sql)) in files.iter().zip(embedded) {
                let v: i64 = file.split('_').next().unwrap().parse().unwrap();
                assert_eq!(v, *version, "{dir}/{file}");
                let on_disk = std::fs::read_to_string(root.join(dir).join(file)).unwrap();
                assert_eq!(&on_disk, sql, "{dir}/{file}");
            }
        }
    }
}
