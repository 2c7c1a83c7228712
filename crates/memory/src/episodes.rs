//! [`EpisodeMemory`] over SQL (tables `episodes` and `subtasks`), and the episode checks every
//! port shares: the id's bounds, the episode lock of a write, the episode's existence for a read.

use async_trait::async_trait;
use tpmddn_core::memory::{EpisodeMemory, EpisodeRecord, NewEpisode, SubtaskRecord};
use tpmddn_core::{CoreError, ErrorKind};

use crate::SqlMemoryBank;
use crate::error::db;
use crate::rows::{EPISODE_COLUMNS, EpisodeRow, SubtaskRow, now_ms};

/// Longest episode id accepted, bytes.
pub const MAX_EPISODE_ID_BYTES: usize = 200;

pub(crate) fn no_episode(episode_id: &str) -> CoreError {
    CoreError::not_found(format!("no episode {episode_id:?} in the memory bank"))
}

pub(crate) fn check_episode_id(episode_id: &str) -> Result<(), CoreError> {
    if episode_id.is_empty() || episode_id.len() > MAX_EPISODE_ID_BYTES {
        return Err(CoreError::invalid_argument(format!(
            "episode id must be 1 to {MAX_EPISODE_ID_BYTES} bytes, got {}",
            episode_id.len()
        )));
    }
    Ok(())
}

/// Touches the episode row inside `tx` (taking the write lock first, see the crate docs);
/// `NotFound` when the episode does not exist.
pub(crate) async fn lock_episode(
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
    pub(crate) async fn require_episode(&self, episode_id: &str) -> Result<(), CoreError> {
        check_episode_id(episode_id)?;
        let found = sqlx::query("SELECT 1 FROM episodes WHERE episode_id = $1")
            .bind(episode_id)
            .fetch_optional(&self.pool)
            .await
            .map_err(db("reading the episode"))?;
        found.map(|_| ()).ok_or_else(|| no_episode(episode_id))
    }
}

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
