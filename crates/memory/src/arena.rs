//! The Arena's stores over the same SQL database as the memory banks (migration 7):
//! [`ParticipantStore`] (table `participants`: a name, the SHA-256 of its token, when it was
//! added and revoked) and [`EvaluationStore`] (tables `arena_evaluations` and
//! `arena_episodes`: an evaluation and each of its scored episodes' records). Same SQL text on
//! both dialects; every write is one statement except recording an episode, one transaction
//! that starts by touching its evaluation's row (the write lock first, as in the memory banks).
//!
//! Beyond the ports' documentation: names are checked with [`check_display_name`] and ids,
//! phases and splits against [`tpmddn_core::limits`] (`InvalidArgument`, nothing stored); a
//! token hash that is not 64 lower-case hex digits authenticates nobody; finishing an
//! evaluation twice keeps the first aggregate and time (as revoking twice keeps the first
//! time); participants are listed in the order of their names' code points on both backends.

use async_trait::async_trait;
use sqlx::any::AnyRow;
use sqlx::{FromRow, Row};
use tpmddn_core::arena::{
    EvaluationEpisodeRow, EvaluationRow, EvaluationStore, Participant, ParticipantStore,
    check_display_name,
};
use tpmddn_core::limits::{MAX_EPISODE_IDS, MAX_ID_BYTES, MAX_LABEL_BYTES, check_strings};
use tpmddn_core::{CoreError, ErrorKind};

use crate::SqlMemoryBank;
use crate::error::db;
use crate::rows::get_u32;

const PARTICIPANT_COLUMNS: &str = "name, created_ms, revoked_ms";

const EVALUATION_COLUMNS: &str = "evaluation_id, participant, agent_name, phase, split, \
     episode_ids, created_ms, metrics_json, finished_ms";

/// Length of a token hash: SHA-256 in hex.
const TOKEN_HASH_CHARS: usize = 64;

struct ParticipantSql(Participant);

impl<'r> FromRow<'r, AnyRow> for ParticipantSql {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(ParticipantSql(Participant {
            name: row.try_get("name")?,
            created_ms: row.try_get("created_ms")?,
            revoked_ms: row.try_get("revoked_ms")?,
        }))
    }
}

struct EvaluationSql(EvaluationRow);

impl<'r> FromRow<'r, AnyRow> for EvaluationSql {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let ids: String = row.try_get("episode_ids")?;
        let episode_ids: Vec<String> = serde_json::from_str(&ids)
            .map_err(|e| sqlx::Error::Decode(format!("episode_ids: {e}").into()))?;
        Ok(EvaluationSql(EvaluationRow {
            evaluation_id: row.try_get("evaluation_id")?,
            participant: row.try_get("participant")?,
            agent_name: row.try_get("agent_name")?,
            phase: row.try_get("phase")?,
            split: row.try_get("split")?,
            episode_ids,
            created_ms: row.try_get("created_ms")?,
            metrics_json: row.try_get("metrics_json")?,
            finished_ms: row.try_get("finished_ms")?,
        }))
    }
}

struct EpisodeSql(EvaluationEpisodeRow);

impl<'r> FromRow<'r, AnyRow> for EpisodeSql {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(EpisodeSql(EvaluationEpisodeRow {
            index: get_u32(row, "idx")?,
            episode_id: row.try_get("episode_id")?,
            record_json: row.try_get("record_json")?,
        }))
    }
}

/// Checks a text field: 1 to `max` bytes.
fn check_text(field: &str, value: &str, max: usize) -> Result<(), CoreError> {
    if value.is_empty() || value.len() > max {
        return Err(CoreError::invalid_argument(format!(
            "{field}: 1 to {max} bytes, got {}",
            value.len()
        )));
    }
    Ok(())
}

/// Whether `hash` looks like what [`tpmddn_core::arena::token_hash`] makes.
fn is_token_hash(hash: &str) -> bool {
    hash.len() == TOKEN_HASH_CHARS
        && hash
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

fn no_participant(name: &str) -> CoreError {
    CoreError::not_found(format!("no participant {name:?}"))
}

fn no_evaluation(evaluation_id: &str) -> CoreError {
    CoreError::not_found(format!("no evaluation {evaluation_id:?}"))
}

impl SqlMemoryBank {
    async fn participant_named(&self, name: &str) -> Result<Option<Participant>, CoreError> {
        let row: Option<ParticipantSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {PARTICIPANT_COLUMNS} FROM participants WHERE name = $1"
        )))
        .bind(name)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("reading the participant"))?;
        Ok(row.map(|r| r.0))
    }

    async fn evaluation_exists(&self, evaluation_id: &str) -> Result<bool, CoreError> {
        let row: Option<(String,)> =
            sqlx::query_as("SELECT evaluation_id FROM arena_evaluations WHERE evaluation_id = $1")
                .bind(evaluation_id)
                .fetch_optional(&self.pool)
                .await
                .map_err(db("reading the evaluation"))?;
        Ok(row.is_some())
    }
}

#[async_trait]
impl ParticipantStore for SqlMemoryBank {
    async fn add_participant(
        &self,
        name: &str,
        token_hash: &str,
        now_ms: i64,
    ) -> Result<Participant, CoreError> {
        check_display_name("name", name)?;
        if !is_token_hash(token_hash) {
            return Err(CoreError::invalid_argument(format!(
                "token_hash: {TOKEN_HASH_CHARS} lower-case hex digits expected"
            )));
        }
        // No conflict target: a taken name and a taken hash both insert nothing.
        let row: Option<ParticipantSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "INSERT INTO participants (name, token_hash, created_ms) VALUES ($1, $2, $3) \
             ON CONFLICT DO NOTHING RETURNING {PARTICIPANT_COLUMNS}"
        )))
        .bind(name)
        .bind(token_hash)
        .bind(now_ms)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("adding the participant"))?;
        match row {
            Some(row) => Ok(row.0),
            None if self.participant_named(name).await?.is_some() => Err(CoreError::new(
                ErrorKind::AlreadyExists,
                format!("participant {name:?} exists already"),
            )),
            None => Err(CoreError::new(
                ErrorKind::AlreadyExists,
                "that token hash belongs to another participant already",
            )),
        }
    }

    async fn revoke_participant(&self, name: &str, now_ms: i64) -> Result<Participant, CoreError> {
        check_text("name", name, MAX_LABEL_BYTES)?;
        let row: Option<ParticipantSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "UPDATE participants SET revoked_ms = COALESCE(revoked_ms, $2) WHERE name = $1 \
             RETURNING {PARTICIPANT_COLUMNS}"
        )))
        .bind(name)
        .bind(now_ms)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("revoking the participant"))?;
        row.map(|r| r.0).ok_or_else(|| no_participant(name))
    }

    async fn list_participants(&self) -> Result<Vec<Participant>, CoreError> {
        let rows: Vec<ParticipantSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {PARTICIPANT_COLUMNS} FROM participants"
        )))
        .fetch_all(&self.pool)
        .await
        .map_err(db("listing participants"))?;
        // Sorted here: Postgres would order by its collation, SQLite by bytes.
        let mut participants: Vec<Participant> = rows.into_iter().map(|r| r.0).collect();
        participants.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(participants)
    }

    async fn participant_for_token(&self, token_hash: &str) -> Result<Option<String>, CoreError> {
        if !is_token_hash(token_hash) {
            return Ok(None);
        }
        let row: Option<(String,)> = sqlx::query_as(
            "SELECT name FROM participants WHERE token_hash = $1 AND revoked_ms IS NULL",
        )
        .bind(token_hash)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("authenticating a token"))?;
        Ok(row.map(|r| r.0))
    }
}

#[async_trait]
impl EvaluationStore for SqlMemoryBank {
    async fn create_evaluation(&self, row: &EvaluationRow) -> Result<(), CoreError> {
        let id = &row.evaluation_id;
        check_text("evaluation_id", id, MAX_ID_BYTES)?;
        check_display_name("participant", &row.participant)?;
        check_display_name("agent_name", &row.agent_name)?;
        check_text("phase", &row.phase, MAX_LABEL_BYTES)?;
        check_text("split", &row.split, MAX_LABEL_BYTES)?;
        check_strings(
            "episode_ids",
            &row.episode_ids,
            MAX_EPISODE_IDS,
            MAX_ID_BYTES,
        )?;
        let episode_ids = serde_json::to_string(&row.episode_ids)
            .map_err(|e| CoreError::internal(format!("encoding the episode ids: {e}")))?;
        let done = sqlx::query(
            "INSERT INTO arena_evaluations (evaluation_id, participant, agent_name, phase, split, \
             episode_ids, created_ms, metrics_json, finished_ms) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9) ON CONFLICT DO NOTHING",
        )
        .bind(id)
        .bind(&row.participant)
        .bind(&row.agent_name)
        .bind(&row.phase)
        .bind(&row.split)
        .bind(&episode_ids)
        .bind(row.created_ms)
        .bind(row.metrics_json.as_deref())
        .bind(row.finished_ms)
        .execute(&self.pool)
        .await
        .map_err(db("creating the evaluation"))?;
        if done.rows_affected() == 0 {
            return Err(CoreError::new(
                ErrorKind::AlreadyExists,
                format!("evaluation {id:?} exists already"),
            ));
        }
        Ok(())
    }

    async fn record_evaluation_episode(
        &self,
        evaluation_id: &str,
        episode: &EvaluationEpisodeRow,
    ) -> Result<(), CoreError> {
        check_text("evaluation_id", evaluation_id, MAX_ID_BYTES)?;
        check_text("episode_id", &episode.episode_id, MAX_ID_BYTES)?;
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        // The evaluation's row first: the write lock on SQLite, and the writers of one
        // evaluation serialised on Postgres.
        let touched = sqlx::query(
            "UPDATE arena_evaluations SET evaluation_id = evaluation_id WHERE evaluation_id = $1",
        )
        .bind(evaluation_id)
        .execute(&mut *tx)
        .await
        .map_err(db("recording the episode"))?;
        if touched.rows_affected() == 0 {
            return Err(no_evaluation(evaluation_id));
        }
        let done = sqlx::query(
            "INSERT INTO arena_episodes (evaluation_id, idx, episode_id, record_json) \
             VALUES ($1, $2, $3, $4) ON CONFLICT DO NOTHING",
        )
        .bind(evaluation_id)
        .bind(i64::from(episode.index))
        .bind(&episode.episode_id)
        .bind(&episode.record_json)
        .execute(&mut *tx)
        .await
        .map_err(db("recording the episode"))?;
        if done.rows_affected() == 0 {
            return Err(CoreError::new(
                ErrorKind::AlreadyExists,
                format!(
                    "episode {} of evaluation {evaluation_id:?} is recorded already",
                    episode.index
                ),
            ));
        }
        tx.commit().await.map_err(db("committing"))
    }

    async fn finish_evaluation(
        &self,
        evaluation_id: &str,
        metrics_json: &str,
        now_ms: i64,
    ) -> Result<(), CoreError> {
        check_text("evaluation_id", evaluation_id, MAX_ID_BYTES)?;
        let done = sqlx::query(
            "UPDATE arena_evaluations SET metrics_json = $2, finished_ms = $3 \
             WHERE evaluation_id = $1 AND finished_ms IS NULL",
        )
        .bind(evaluation_id)
        .bind(metrics_json)
        .bind(now_ms)
        .execute(&self.pool)
        .await
        .map_err(db("finishing the evaluation"))?;
        if done.rows_affected() == 0 && !self.evaluation_exists(evaluation_id).await? {
            return Err(no_evaluation(evaluation_id));
        }
        Ok(())
    }

    async fn evaluation(&self, evaluation_id: &str) -> Result<Option<EvaluationRow>, CoreError> {
        check_text("evaluation_id", evaluation_id, MAX_ID_BYTES)?;
        let row: Option<EvaluationSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {EVALUATION_COLUMNS} FROM arena_evaluations WHERE evaluation_id = $1"
        )))
        .bind(evaluation_id)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("reading the evaluation"))?;
        Ok(row.map(|r| r.0))
    }

    async fn evaluation_episodes(
        &self,
        evaluation_id: &str,
    ) -> Result<Vec<EvaluationEpisodeRow>, CoreError> {
        check_text("evaluation_id", evaluation_id, MAX_ID_BYTES)?;
        let rows: Vec<EpisodeSql> = sqlx::query_as(
            "SELECT idx, episode_id, record_json FROM arena_episodes \
             WHERE evaluation_id = $1 ORDER BY idx",
        )
        .bind(evaluation_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading the evaluation's episodes"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_sha256_hex_is_a_token_hash() {
        assert!(is_token_hash(&tpmddn_core::arena::token_hash("tp-x")));
        assert!(!is_token_hash(&"A".repeat(64)));
        assert!(!is_token_hash(&"a".repeat(63)));
        assert!(!is_token_hash("tp-0123"));
    }
}
