//! [`SubmissionStore`] over the same SQL database as the memory banks (table `submissions`,
//! migration 3). Same SQL text on both dialects; every write is one statement (one
//! transaction). The ranking is done by the database: the chosen measure descending, then
//! ISPL descending, then the earlier submission (`submitted_ms`, then id), as
//! [`RankBy::compare`] defines it; page tokens are the offset of the next row.

use async_trait::async_trait;
use sqlx::any::AnyRow;
use sqlx::{FromRow, Row};
use tpmddn_core::leaderboard::{
    DEFAULT_LEADERBOARD_PAGE_SIZE, DeclaredColumns, EpisodeActions, LeaderboardEntry,
    LeaderboardPage, MAX_LEADERBOARD_PAGE_SIZE, NewSubmission, RankBy, Scores, SubmissionOutcome,
    SubmissionRow, SubmissionState, SubmissionStore,
};
use tpmddn_core::{CoreError, ErrorKind};

use crate::SqlMemoryBank;
use crate::error::{corrupt, db};
use crate::rows::{get_u32, now_ms};
use crate::runs::placeholders;

/// Longest submission id, participant, method or split accepted, bytes.
const MAX_NAME_BYTES: usize = 200;

/// Longest description accepted, bytes.
const MAX_DESCRIPTION_BYTES: usize = 4000;

const SUBMISSION_COLUMNS: &str = "submission_id, state, participant, method, description, split, \
     zero_shot, large_model_inference, explicit_history, episodes_submitted, sr, isr, ispl, stl, \
     metrics_json, error, error_kind, submitted_ms, scored_ms";

struct SubmissionRowSql(SubmissionRow);

fn get_flag(row: &AnyRow, col: &str) -> Result<bool, sqlx::Error> {
    let v: i64 = row.try_get(col)?;
    Ok(v != 0)
}

impl<'r> FromRow<'r, AnyRow> for SubmissionRowSql {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let state: String = row.try_get("state")?;
        let state: SubmissionState = state
            .parse()
            .map_err(|e: CoreError| sqlx::Error::Decode(e.message.into()))?;
        let sr: Option<f64> = row.try_get("sr")?;
        let isr: Option<f64> = row.try_get("isr")?;
        let ispl: Option<f64> = row.try_get("ispl")?;
        let scores = match (sr, isr, ispl) {
            (Some(sr), Some(isr), Some(ispl)) => Some(Scores {
                sr,
                isr,
                ispl,
                stl: row.try_get("stl")?,
            }),
            _ => None,
        };
        Ok(SubmissionRowSql(SubmissionRow {
            submission_id: row.try_get("submission_id")?,
            state,
            participant: row.try_get("participant")?,
            method: row.try_get("method")?,
            description: row.try_get("description")?,
            split: row.try_get("split")?,
            declared: DeclaredColumns {
                zero_shot: get_flag(row, "zero_shot")?,
                large_model_inference: get_flag(row, "large_model_inference")?,
                explicit_history: get_flag(row, "explicit_history")?,
            },
            episodes_submitted: get_u32(row, "episodes_submitted")?,
            scores,
            metrics_json: row.try_get("metrics_json")?,
            error: crate::rows::stored_error(row)?,
            submitted_ms: row.try_get("submitted_ms")?,
            scored_ms: row.try_get("scored_ms")?,
        }))
    }
}

fn check_len(what: &str, value: &str, min: usize, max: usize) -> Result<(), CoreError> {
    if value.len() < min || value.len() > max {
        return Err(CoreError::invalid_argument(format!(
            "{what} must be {min} to {max} bytes, got {}",
            value.len()
        )));
    }
    Ok(())
}

fn check_id(submission_id: &str) -> Result<(), CoreError> {
    check_len("submission id", submission_id, 1, MAX_NAME_BYTES)
}

fn no_submission(submission_id: &str) -> CoreError {
    CoreError::not_found(format!("no submission {submission_id:?}"))
}

fn flag(b: bool) -> i64 {
    i64::from(b)
}

/// The column a ranking sorts by (a literal chosen here, never input).
const fn rank_column(rank_by: RankBy) -> &'static str {
    match rank_by {
        RankBy::Sr => "sr",
        RankBy::Isr => "isr",
        RankBy::Ispl => "ispl",
    }
}

impl SqlMemoryBank {
    async fn submission_by_id(&self, submission_id: &str) -> Result<SubmissionRow, CoreError> {
        check_id(submission_id)?;
        let row: Option<SubmissionRowSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {SUBMISSION_COLUMNS} FROM submissions WHERE submission_id = $1"
        )))
        .bind(submission_id)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("reading the submission"))?;
        row.map(|r| r.0).ok_or_else(|| no_submission(submission_id))
    }

    /// One text column of a submission.
    async fn submission_text(
        &self,
        submission_id: &str,
        column: &str,
    ) -> Result<String, CoreError> {
        check_id(submission_id)?;
        // `column` is one of two literals chosen by this module, never input.
        let row: Option<(String,)> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {column} FROM submissions WHERE submission_id = $1"
        )))
        .bind(submission_id)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("reading the submission"))?;
        row.map(|r| r.0).ok_or_else(|| no_submission(submission_id))
    }
}

#[async_trait]
impl SubmissionStore for SqlMemoryBank {
    async fn create_submission(
        &self,
        submission: NewSubmission,
    ) -> Result<SubmissionRow, CoreError> {
        let id = &submission.submission_id;
        let s = &submission.request;
        check_id(id)?;
        check_len("participant", &s.participant, 1, MAX_NAME_BYTES)?;
        check_len("method", &s.method, 1, MAX_NAME_BYTES)?;
        check_len("split", &s.split, 1, MAX_NAME_BYTES)?;
        check_len("description", &s.description, 0, MAX_DESCRIPTION_BYTES)?;
        let episodes = i64::try_from(s.episodes.len())
            .map_err(|_| CoreError::invalid_argument("too many episodes"))?;
        let actions_json = serde_json::to_string(&s.episodes)
            .map_err(|e| CoreError::internal(format!("encoding the actions: {e}")))?;
        let done = sqlx::query(
            "INSERT INTO submissions (submission_id, state, participant, method, description, \
             split, zero_shot, large_model_inference, explicit_history, episodes_submitted, \
             actions_json, submitted_ms) \
             VALUES ($1, 'pending', $2, $3, $4, $5, $6, $7, $8, $9, $10, $11) \
             ON CONFLICT DO NOTHING",
        )
        .bind(id)
        .bind(&s.participant)
        .bind(&s.method)
        .bind(&s.description)
        .bind(&s.split)
        .bind(flag(s.declared.zero_shot))
        .bind(flag(s.declared.large_model_inference))
        .bind(flag(s.declared.explicit_history))
        .bind(episodes)
        .bind(&actions_json)
        .bind(now_ms())
        .execute(&self.pool)
        .await
        .map_err(db("creating the submission"))?;
        if done.rows_affected() == 0 {
            return Err(CoreError::new(
                ErrorKind::AlreadyExists,
                format!("submission {id:?} exists already"),
            ));
        }
        self.submission_by_id(id).await
    }

    async fn get_submission(&self, submission_id: &str) -> Result<SubmissionRow, CoreError> {
        self.submission_by_id(submission_id).await
    }

    async fn submission_actions(
        &self,
        submission_id: &str,
    ) -> Result<Vec<EpisodeActions>, CoreError> {
        let json = self.submission_text(submission_id, "actions_json").await?;
        serde_json::from_str(&json).map_err(|e| {
            CoreError::internal(format!(
                "memory bank: stored actions of submission {submission_id:?} cannot be read: {e}"
            ))
        })
    }

    async fn submission_records(&self, submission_id: &str) -> Result<String, CoreError> {
        self.submission_text(submission_id, "records_json").await
    }

    async fn set_submission_state(
        &self,
        submission_id: &str,
        state: SubmissionState,
        from: &[SubmissionState],
    ) -> Result<(SubmissionRow, bool), CoreError> {
        check_id(submission_id)?;
        let filter = if from.is_empty() {
            String::new()
        } else {
            format!(" AND state IN ({})", placeholders(3, from.len()))
        };
        let mut query = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE submissions SET state = $2 WHERE submission_id = $1{filter}"
        )))
        .bind(submission_id)
        .bind(state.as_str());
        for s in from {
            query = query.bind(s.as_str());
        }
        let done = query
            .execute(&self.pool)
            .await
            .map_err(db("setting the submission state"))?;
        let row = self.submission_by_id(submission_id).await?;
        Ok((row, done.rows_affected() == 1))
    }

    async fn finish_submission(
        &self,
        submission_id: &str,
        outcome: SubmissionOutcome,
    ) -> Result<(SubmissionRow, bool), CoreError> {
        check_id(submission_id)?;
        let (state, scores, metrics_json, records_json, error) = match &outcome {
            SubmissionOutcome::Scored {
                scores,
                metrics_json,
                records_json,
            } => {
                for (name, v) in [
                    ("sr", scores.sr),
                    ("isr", scores.isr),
                    ("ispl", scores.ispl),
                ] {
                    if !(0.0..=1.0).contains(&v) {
                        return Err(CoreError::invalid_argument(format!(
                            "{name} must be in [0, 1], got {v}"
                        )));
                    }
                }
                (
                    SubmissionState::Scored,
                    Some(*scores),
                    metrics_json.as_str(),
                    records_json.as_str(),
                    None,
                )
            }
            SubmissionOutcome::Rejected { error } => {
                (SubmissionState::Rejected, None, "", "", Some(error))
            }
        };
        let done = sqlx::query(
            "UPDATE submissions SET state = $2, sr = $3, isr = $4, ispl = $5, stl = $6, \
             metrics_json = $7, records_json = $8, error = $9, scored_ms = $10, error_kind = $11 \
             WHERE submission_id = $1 AND state IN ('pending', 'scoring')",
        )
        .bind(submission_id)
        .bind(state.as_str())
        .bind(scores.map(|s| s.sr))
        .bind(scores.map(|s| s.isr))
        .bind(scores.map(|s| s.ispl))
        .bind(scores.and_then(|s| s.stl))
        .bind(metrics_json)
        .bind(records_json)
        .bind(error.map(|e| e.message.as_str()))
        .bind(now_ms())
        .bind(error.map(|e| e.kind.to_string()))
        .execute(&self.pool)
        .await
        .map_err(db("finishing the submission"))?;
        let row = self.submission_by_id(submission_id).await?;
        Ok((row, done.rows_affected() == 1))
    }

    async fn submissions_in(
        &self,
        states: &[SubmissionState],
    ) -> Result<Vec<SubmissionRow>, CoreError> {
        let filter = if states.is_empty() {
            String::new()
        } else {
            format!(" WHERE state IN ({})", placeholders(1, states.len()))
        };
        let mut query = sqlx::query_as::<_, SubmissionRowSql>(sqlx::AssertSqlSafe(format!(
            "SELECT {SUBMISSION_COLUMNS} FROM submissions{filter} ORDER BY seq"
        )));
        for s in states {
            query = query.bind(s.as_str());
        }
        let rows = query
            .fetch_all(&self.pool)
            .await
            .map_err(db("listing submissions"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }

    async fn leaderboard(
        &self,
        split: &str,
        rank_by: RankBy,
        page_size: u32,
        page_token: &str,
    ) -> Result<LeaderboardPage, CoreError> {
        let size = match page_size {
            0 => DEFAULT_LEADERBOARD_PAGE_SIZE,
            n => n.min(MAX_LEADERBOARD_PAGE_SIZE),
        };
        let offset: u32 = if page_token.is_empty() {
            0
        } else {
            page_token.parse().map_err(|_| {
                CoreError::invalid_argument(format!("page_token {page_token:?} is malformed"))
            })?
        };
        let column = rank_column(rank_by);
        let mut rows = sqlx::query_as::<_, SubmissionRowSql>(sqlx::AssertSqlSafe(format!(
            "SELECT {SUBMISSION_COLUMNS} FROM submissions WHERE split = $1 AND state = 'scored' \
             ORDER BY {column} DESC, ispl DESC, submitted_ms ASC, submission_id ASC \
             LIMIT $2 OFFSET $3"
        )))
        .bind(split)
        .bind(i64::from(size) + 1)
        .bind(i64::from(offset))
        .fetch_all(&self.pool)
        .await
        .map_err(db("ranking submissions"))?;
        let more = rows.len() > size as usize;
        rows.truncate(size as usize);
        let entries = rows
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                let rank = u32::try_from(i)
                    .ok()
                    .and_then(|i| offset.checked_add(i))
                    .and_then(|r| r.checked_add(1))
                    .ok_or_else(|| corrupt("rank", i))?;
                Ok(LeaderboardEntry {
                    rank,
                    submission: r.0,
                })
            })
            .collect::<Result<Vec<_>, CoreError>>()?;
        let next_page_token = if more {
            offset.saturating_add(size).to_string()
        } else {
            String::new()
        };
        Ok(LeaderboardPage {
            entries,
            next_page_token,
        })
    }
}
