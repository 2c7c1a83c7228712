//! [`TargetMemory`] over SQL (table `targets`).

use async_trait::async_trait;
use tpmddn_core::CoreError;
use tpmddn_core::memory::{TargetMemory, TargetMemoryEntry};

use crate::SqlMemoryBank;
use crate::episodes::lock_episode;
use crate::error::{corrupt, db};
use crate::rows::{TargetRow, feedback_to_sql, to_i64};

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
