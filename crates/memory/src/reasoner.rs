//! [`ReasonerMemory`] over SQL: the reasoner calls of an episode (table `reasoner_calls`) and the
//! answer cache (table `reasoner_cache`).

use async_trait::async_trait;
use tpmddn_core::CoreError;
use tpmddn_core::memory::{ReasonerCallRecord, ReasonerMemory};

use crate::SqlMemoryBank;
use crate::episodes::lock_episode;
use crate::error::{corrupt, db};
use crate::rows::{CallRow, now_ms, to_i64};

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
