//! [`RunStore`] over the same SQL database as the memory banks (tables `runs` and
//! `run_episodes`, migrations 2, 4 and 5). Same SQL text on both dialects; every write is one
//! transaction, and writes about a run start by touching its `runs` row (the write lock first,
//! as in the memory banks).

use async_trait::async_trait;
use sqlx::any::AnyRow;
use sqlx::{FromRow, Row};
use tpmddn_core::CoreError;
use tpmddn_core::limits::{MAX_ID_BYTES, MAX_LABEL_BYTES};
use tpmddn_core::runs::{
    DEFAULT_RUN_PAGE_SIZE, EpisodeResultRow, MAX_RUN_PAGE_BYTES, MAX_RUN_PAGE_SIZE, NewRun,
    RunPage, RunRow, RunState, RunStore,
};

use crate::SqlMemoryBank;
use crate::error::{corrupt, db};
use crate::rows::{get_u32, now_ms};

const RUN_COLUMNS: &str = "seq, run_id, request_id, state, submitter, label, spec_json, \
     request_json, episodes_json, episodes_total, episodes_done, episodes_failed, summary_json, \
     error, error_kind, created_ms, started_ms, finished_ms";

const RESULT_COLUMNS: &str =
    "run_id, episode_id, repeat_index, ordinal, result_json, failed, finished_ms";

/// The stored JSON of a run, bytes (characters on SQLite), the measure of a page's size.
const RUN_BYTES: &str = "LENGTH(spec_json) + LENGTH(request_json) + LENGTH(episodes_json) + \
     LENGTH(summary_json) + LENGTH(label)";

struct RunRowSql {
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
            row: RunRow {
                run_id: row.try_get("run_id")?,
                request_id: request_id.unwrap_or_default(),
                state,
                submitter: row.try_get("submitter")?,
                label: row.try_get("label")?,
                spec_json: row.try_get("spec_json")?,
                request_json: row.try_get("request_json")?,
                episodes_json: row.try_get("episodes_json")?,
                episodes_total: get_u32(row, "episodes_total")?,
                episodes_done: get_u32(row, "episodes_done")?,
                episodes_failed: get_u32(row, "episodes_failed")?,
                summary_json: row.try_get("summary_json")?,
                error: crate::rows::stored_error(row)?,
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
            failed: row.try_get::<i64, _>("failed")? != 0,
            finished_ms: row.try_get("finished_ms")?,
        }))
    }
}

/// Checks a run or episode id named `what` (`run_id`): 1 to [`MAX_ID_BYTES`] bytes.
fn check_id(what: &str, id: &str) -> Result<(), CoreError> {
    if id.is_empty() || id.len() > MAX_ID_BYTES {
        return Err(CoreError::invalid_argument(format!(
            "{what}: 1 to {MAX_ID_BYTES} bytes, got {}",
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
        check_id("run_id", &run.run_id)?;
        tpmddn_core::limits::check_len("request_id", &run.request_id, MAX_ID_BYTES)?;
        tpmddn_core::limits::check_len("submitter", &run.submitter, MAX_LABEL_BYTES)?;
        let total = i64::from(run.episodes_total);
        let request_id = (!run.request_id.is_empty()).then_some(run.request_id.as_str());
        let created_ms = now_ms();
        let done = sqlx::query(
            "INSERT INTO runs (run_id, request_id, state, label, spec_json, request_json, \
             episodes_json, episodes_total, created_ms, submitter) \
             VALUES ($1, $2, 'queued', $3, $4, $5, $6, $7, $8, $9) ON CONFLICT DO NOTHING",
        )
        .bind(&run.run_id)
        .bind(request_id)
        .bind(&run.label)
        .bind(&run.spec_json)
        .bind(&run.request_json)
        .bind(&run.episodes_json)
        .bind(total)
        .bind(created_ms)
        .bind(&run.submitter)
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
        check_id("run_id", run_id)?;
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
        check_id("run_id", run_id)?;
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
        // First the candidates' sizes only (never their JSON): the page ends at `size` runs or
        // before the run that would take it past MAX_RUN_PAGE_BYTES, whichever comes first.
        let mut sizes = sqlx::query_as::<_, (i64, i64)>(sqlx::AssertSqlSafe(format!(
            "SELECT seq, {RUN_BYTES} FROM runs WHERE seq < $1{filter} ORDER BY seq DESC LIMIT $2"
        )))
        .bind(before)
        .bind(i64::from(size) + 1);
        for s in states {
            sizes = sizes.bind(s.as_str());
        }
        let sizes = sizes
            .fetch_all(&self.pool)
            .await
            .map_err(db("listing runs"))?;
        let mut taken = 0usize;
        let mut bytes: u64 = 0;
        for &(_, len) in sizes.iter().take(size as usize) {
            bytes = bytes.saturating_add(u64::try_from(len).unwrap_or(0));
            if taken > 0 && bytes > MAX_RUN_PAGE_BYTES {
                break;
            }
            taken += 1;
        }
        let Some(&(oldest, _)) = sizes[..taken].last() else {
            return Ok(RunPage {
                runs: Vec::new(),
                next_page_token: String::new(),
            });
        };
        let more = sizes.len() > taken;
        let mut query = sqlx::query_as::<_, RunRowSql>(sqlx::AssertSqlSafe(format!(
            "SELECT {RUN_COLUMNS} FROM runs WHERE seq < $1 AND seq >= $2{filter} \
             ORDER BY seq DESC"
        )))
        .bind(before)
        .bind(oldest);
        for s in states {
            query = query.bind(s.as_str());
        }
        let rows = query
            .fetch_all(&self.pool)
            .await
            .map_err(db("listing runs"))?;
        let next_page_token = if more {
            oldest.to_string()
        } else {
            String::new()
        };
        Ok(RunPage {
            runs: rows.into_iter().map(|r| r.row).collect(),
            next_page_token,
        })
    }

    async fn get_run(&self, run_id: &str) -> Result<RunRow, CoreError> {
        check_id("run_id", run_id)?;
        self.run_by("run_id", run_id)
            .await?
            .ok_or_else(|| no_run(run_id))
    }

    async fn run_by_request_id(&self, request_id: &str) -> Result<Option<RunRow>, CoreError> {
        check_id("request_id", request_id)?;
        self.run_by("request_id", request_id).await
    }

    async fn put_episode_result(&self, result: EpisodeResultRow) -> Result<u32, CoreError> {
        check_id("run_id", &result.run_id)?;
        check_id("episode_id", &result.episode_id)?;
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
             finished_ms, failed) VALUES ($1, $2, $3, $4, $5, $6, $7) \
             ON CONFLICT (run_id, episode_id, repeat_index) DO UPDATE SET \
             ordinal = excluded.ordinal, result_json = excluded.result_json, \
             finished_ms = excluded.finished_ms, failed = excluded.failed",
        )
        .bind(&result.run_id)
        .bind(&result.episode_id)
        .bind(i64::from(result.repeat))
        .bind(i64::from(result.ordinal))
        .bind(&result.result_json)
        .bind(now_ms())
        .bind(i64::from(result.failed))
        .execute(&mut *tx)
        .await
        .map_err(db("writing the episode result"))?;
        let (done,): (i64,) = sqlx::query_as(
            "UPDATE runs SET episodes_done = \
             (SELECT COUNT(*) FROM run_episodes WHERE run_id = $1), episodes_failed = \
             (SELECT COUNT(*) FROM run_episodes WHERE run_id = $1 AND failed = 1) \
             WHERE run_id = $1 RETURNING episodes_done",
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
        check_id("episode_id", episode_id)?;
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
