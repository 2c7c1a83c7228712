//! [`RunStore`] over the same SQL database as the memory banks (tables `runs` and
//! `run_episodes`, migration 2). Same SQL text on both dialects; every write is one
//! transaction, and writes about a run start by touching its `runs` row (the write lock first,
//! as in the memory banks).

use async_trait::async_trait;
use sqlx::any::AnyRow;
use sqlx::{FromRow, Row};
use tpmddn_core::CoreError;
use tpmddn_core::runs::{
    DEFAULT_RUN_PAGE_SIZE, EpisodeResultRow, MAX_RUN_PAGE_SIZE, NewRun, RunPage, RunRow, RunState,
    RunStore,
};

use crate::{SqlMemoryBank, corrupt, db, get_u32, now_ms};

/// Longest run id, episode id or request id accepted, bytes.
const MAX_ID_BYTES: usize = 200;

const RUN_COLUMNS: &str = "seq, run_id, request_id, state, label, spec_json, request_json, \
     episodes_json, episodes_total, episodes_done, summary_json, error, error_kind, created_ms, \
     started_ms, finished_ms";

const RESULT_COLUMNS: &str = "run_id, episode_id, repeat_index, ordinal, result_json, finished_ms";

struct RunRowSql {
    seq: i64,
    row: RunRow,
}

impl<'r> FromRow<'r, AnyRow> for RunRowSql {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        let state: String = row.try_get("state")?;
        let state: RunState = state
            .parse()
            .map_err(|e: CoreError| sqlx::Error::Decode(e.message.into()))?;
        let request_id: Option<String> = row.try_get("request_id")?;
        Ok(RunRowSql {
            seq: row.try_get("seq")?,
            row: RunRow {
                run_id: row.try_get("run_id")?,
                request_id: request_id.unwrap_or_default(),
                state,
                label: row.try_get("label")?,
                spec_json: row.try_get("spec_json")?,
                request_json: row.try_get("request_json")?,
                episodes_json: row.try_get("episodes_json")?,
                episodes_total: get_u32(row, "episodes_total")?,
                episodes_done: get_u32(row, "episodes_done")?,
                summary_json: row.try_get("summary_json")?,
                error: crate::stored_error(row)?,
                created_ms: row.try_get("created_ms")?,
                started_ms: row.try_get("started_ms")?,
                finished_ms: row.try_get("finished_ms")?,
            },
        })
    }
}

struct ResultRowSql(EpisodeResultRow);

impl<'r> FromRow<'r, AnyRow> for ResultRowSql {
    fn from_row(row: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(ResultRowSql(EpisodeResultRow {
            run_id: row.try_get("run_id")?,
            episode_id: row.try_get("episode_id")?,
            repeat: get_u32(row, "repeat_index")?,
            ordinal: get_u32(row, "ordinal")?,
            result_json: row.try_get("result_json")?,
            finished_ms: row.try_get("finished_ms")?,
        }))
    }
}

fn check_id(what: &str, id: &str) -> Result<(), CoreError> {
    if id.is_empty() || id.len() > MAX_ID_BYTES {
        return Err(CoreError::invalid_argument(format!(
            "{what} must be 1 to {MAX_ID_BYTES} bytes, got {}",
            id.len()
        )));
    }
    Ok(())
}

fn no_run(run_id: &str) -> CoreError {
    CoreError::not_found(format!("no run {run_id:?}"))
}

/// `$first, $first+1, ...` for `n` placeholders.
pub(crate) fn placeholders(first: usize, n: usize) -> String {
    (first..first + n)
        .map(|i| format!("${i}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl SqlMemoryBank {
    async fn run_by(&self, column: &str, value: &str) -> Result<Option<RunRow>, CoreError> {
        // `column` is one of two literals chosen by this module, never input.
        let row: Option<RunRowSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {RUN_COLUMNS} FROM runs WHERE {column} = $1"
        )))
        .bind(value)
        .fetch_optional(&self.pool)
        .await
        .map_err(db("reading the run"))?;
        Ok(row.map(|r| r.row))
    }
}

#[async_trait]
impl RunStore for SqlMemoryBank {
    async fn create_run(&self, run: NewRun) -> Result<(RunRow, bool), CoreError> {
        check_id("run id", &run.run_id)?;
        if run.request_id.len() > MAX_ID_BYTES {
            return Err(CoreError::invalid_argument(format!(
                "request_id must be at most {MAX_ID_BYTES} bytes, got {}",
                run.request_id.len()
            )));
        }
        let total = i64::from(run.episodes_total);
        let request_id = (!run.request_id.is_empty()).then_some(run.request_id.as_str());
        let created_ms = now_ms();
        let done = sqlx::query(
            "INSERT INTO runs (run_id, request_id, state, label, spec_json, request_json, \
             episodes_json, episodes_total, created_ms) \
             VALUES ($1, $2, 'queued', $3, $4, $5, $6, $7, $8) ON CONFLICT DO NOTHING",
        )
        .bind(&run.run_id)
        .bind(request_id)
        .bind(&run.label)
        .bind(&run.spec_json)
        .bind(&run.request_json)
        .bind(&run.episodes_json)
        .bind(total)
        .bind(created_ms)
        .execute(&self.pool)
        .await
        .map_err(db("creating the run"))?;
        if done.rows_affected() == 1 {
            let row = self
                .run_by("run_id", &run.run_id)
                .await?
                .ok_or_else(|| no_run(&run.run_id))?;
            return Ok((row, true));
        }
        if let Some(key) = request_id
            && let Some(existing) = self.run_by("request_id", key).await?
        {
            return Ok((existing, false));
        }
        Err(CoreError::new(
            tpmddn_core::ErrorKind::AlreadyExists,
            format!("run {:?} exists already", run.run_id),
        ))
    }

    async fn set_run_state(
        &self,
        run_id: &str,
        state: RunState,
        error: Option<&CoreError>,
        from: &[RunState],
    ) -> Result<(RunRow, bool), CoreError> {
        check_id("run id", run_id)?;
        let now = now_ms();
        let started = (state == RunState::Running).then_some(now);
        let finished = state.is_terminal().then_some(now);
        let filter = if from.is_empty() {
            String::new()
        } else {
            format!(" AND state IN ({})", placeholders(7, from.len()))
        };
        let mut query = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE runs SET state = $2, error = $3, error_kind = $6, started_ms = COALESCE(started_ms, $4), \
             finished_ms = COALESCE($5, finished_ms) WHERE run_id = $1{filter}"
        )))
        .bind(run_id)
        .bind(state.as_str())
        .bind(error.map(|e| e.message.as_str()))
        .bind(started)
        .bind(finished)
        .bind(error.map(|e| e.kind.to_string()));
        for s in from {
            query = query.bind(s.as_str());
        }
        let done = query
            .execute(&self.pool)
            .await
            .map_err(db("setting the run state"))?;
        let row = self
            .run_by("run_id", run_id)
            .await?
            .ok_or_else(|| no_run(run_id))?;
        Ok((row, done.rows_affected() == 1))
    }

    async fn set_run_summary(&self, run_id: &str, summary_json: &str) -> Result<(), CoreError> {
        check_id("run id", run_id)?;
        let done = sqlx::query("UPDATE runs SET summary_json = $2 WHERE run_id = $1")
            .bind(run_id)
            .bind(summary_json)
            .execute(&self.pool)
            .await
            .map_err(db("setting the run summary"))?;
        if done.rows_affected() == 0 {
            return Err(no_run(run_id));
        }
        Ok(())
    }

    async fn list_runs(
        &self,
        states: &[RunState],
        page_size: u32,
        page_token: &str,
    ) -> Result<RunPage, CoreError> {
        let size = match page_size {
            0 => DEFAULT_RUN_PAGE_SIZE,
            n => n.min(MAX_RUN_PAGE_SIZE),
        };
        let before: i64 = if page_token.is_empty() {
            i64::MAX
        } else {
            page_token
                .parse()
                .ok()
                .filter(|v: &i64| *v > 0)
                .ok_or_else(|| {
                    CoreError::invalid_argument(format!("page_token {page_token:?} is malformed"))
                })?
        };
        let filter = if states.is_empty() {
            String::new()
        } else {
            format!(" AND state IN ({})", placeholders(3, states.len()))
        };
        let mut query = sqlx::query_as::<_, RunRowSql>(sqlx::AssertSqlSafe(format!(
            "SELECT {RUN_COLUMNS} FROM runs WHERE seq < $1{filter} ORDER BY seq DESC LIMIT $2"
        )))
        .bind(before)
        .bind(i64::from(size) + 1);
        for s in states {
            query = query.bind(s.as_str());
        }
        let mut rows = query
            .fetch_all(&self.pool)
            .await
            .map_err(db("listing runs"))?;
        let more = rows.len() > size as usize;
        rows.truncate(size as usize);
        let next_page_token = match (more, rows.last()) {
            (true, Some(last)) => last.seq.to_string(),
            _ => String::new(),
        };
        Ok(RunPage {
            runs: rows.into_iter().map(|r| r.row).collect(),
            next_page_token,
        })
    }

    async fn get_run(&self, run_id: &str) -> Result<RunRow, CoreError> {
        check_id("run id", run_id)?;
        self.run_by("run_id", run_id)
            .await?
            .ok_or_else(|| no_run(run_id))
    }

    async fn put_episode_result(&self, result: EpisodeResultRow) -> Result<u32, CoreError> {
        check_id("run id", &result.run_id)?;
        check_id("episode id", &result.episode_id)?;
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        let touched =
            sqlx::query("UPDATE runs SET episodes_done = episodes_done WHERE run_id = $1")
                .bind(&result.run_id)
                .execute(&mut *tx)
                .await
                .map_err(db("locking the run"))?;
        if touched.rows_affected() == 0 {
            return Err(no_run(&result.run_id));
        }
        sqlx::query(
            "INSERT INTO run_episodes (run_id, episode_id, repeat_index, ordinal, result_json, \
             finished_ms) VALUES ($1, $2, $3, $4, $5, $6) \
             ON CONFLICT (run_id, episode_id, repeat_index) DO UPDATE SET \
             ordinal = excluded.ordinal, result_json = excluded.result_json, \
             finished_ms = excluded.finished_ms",
        )
        .bind(&result.run_id)
        .bind(&result.episode_id)
        .bind(i64::from(result.repeat))
        .bind(i64::from(result.ordinal))
        .bind(&result.result_json)
        .bind(now_ms())
        .execute(&mut *tx)
        .await
        .map_err(db("writing the episode result"))?;
        let (done,): (i64,) = sqlx::query_as(
            "UPDATE runs SET episodes_done = \
             (SELECT COUNT(*) FROM run_episodes WHERE run_id = $1) WHERE run_id = $1 \
             RETURNING episodes_done",
        )
        .bind(&result.run_id)
        .fetch_one(&mut *tx)
        .await
        .map_err(db("counting episode results"))?;
        tx.commit().await.map_err(db("committing"))?;
        u32::try_from(done).map_err(|_| corrupt("episodes_done", done))
    }

    async fn episode_results(&self, run_id: &str) -> Result<Vec<EpisodeResultRow>, CoreError> {
        self.get_run(run_id).await?;
        let rows: Vec<ResultRowSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {RESULT_COLUMNS} FROM run_episodes WHERE run_id = $1 \
             ORDER BY ordinal, episode_id, repeat_index"
        )))
        .bind(run_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading episode results"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }

    async fn episode_result(
        &self,
        run_id: &str,
        episode_id: &str,
        repeat: u32,
    ) -> Result<EpisodeResultRow, CoreError> {
        self.get_run(run_id).await?;
        check_id("episode id", episode_id)?;
        let row: Option<ResultRowSql> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {RESULT_COLUMNS} FROM run_episodes \
             WHERE run_id = $1 AND episode_id = $2 AND repeat_index = $3"
        )))
        .bind(run_id)
        .bind(episode_id)
        .bind(i64::from(repeat))
        .fetch_optional(&self.pool)
        .await
        .map_err(db("reading the episode result"))?;
        row.map(|r| r.0).ok_or_else(|| {
            CoreError::not_found(format!(
                "run {run_id:?} has no result for episode {episode_id:?} repeat {repeat}"
            ))
        })
    }
}
