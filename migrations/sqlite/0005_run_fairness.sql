-- Runs: the 'degraded' state (every episode ended, some failed), who submitted a run (the
-- scheduler's key for round robin across submitters: a hash of a token, a peer address, or
-- 'anonymous'; never a credential), and which stored episode results are failures.
--
-- SQLite cannot change a CHECK constraint in place, so both tables are rebuilt. Renaming a
-- table carries the foreign key of run_episodes along (SQLite >= 3.26), and the old child
-- table is dropped before the old parent, so no ON DELETE CASCADE fires: every row is kept.
-- Results stored before this migration are marked failed when their record's stop reason is
-- 'error' (the orchestrator writes compact JSON, so the text test is exact).

ALTER TABLE run_episodes RENAME TO run_episodes_0004;
ALTER TABLE runs RENAME TO runs_0004;

CREATE TABLE runs (
    -- insertion order: listings are newest first by it, page tokens are its values
    seq             INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id          TEXT NOT NULL UNIQUE,
    -- idempotency key; NULL: none (NULLs never collide)
    request_id      TEXT UNIQUE,
    state           TEXT NOT NULL
                    CHECK (state IN ('queued', 'running', 'succeeded', 'degraded', 'failed',
                                     'cancelled')),
    -- the scheduler's key of who submitted it; '' for runs stored before it was kept
    submitter       TEXT NOT NULL DEFAULT '',
    label           TEXT NOT NULL,
    spec_json       TEXT NOT NULL,
    request_json    TEXT NOT NULL,
    -- the resolved work list (episode ids in run order)
    episodes_json   TEXT NOT NULL,
    episodes_total  INTEGER NOT NULL CHECK (episodes_total >= 0),
    episodes_done   INTEGER NOT NULL DEFAULT 0,
    -- of the stored results, those that failed
    episodes_failed INTEGER NOT NULL DEFAULT 0,
    -- aggregate measures over the stored results; '' when none yet
    summary_json    TEXT NOT NULL DEFAULT '',
    error           TEXT,
    error_kind      TEXT,
    created_ms      INTEGER NOT NULL,
    started_ms      INTEGER,
    finished_ms     INTEGER
);

INSERT INTO runs (seq, run_id, request_id, state, label, spec_json, request_json,
                  episodes_json, episodes_total, episodes_done, summary_json, error, error_kind,
                  created_ms, started_ms, finished_ms)
SELECT seq, run_id, request_id, state, label, spec_json, request_json, episodes_json,
       episodes_total, episodes_done, summary_json, error, error_kind, created_ms, started_ms,
       finished_ms
FROM runs_0004;

-- One row per episode run (episode x repeat) of a run.
CREATE TABLE run_episodes (
    run_id       TEXT NOT NULL REFERENCES runs (run_id) ON DELETE CASCADE,
    episode_id   TEXT NOT NULL,
    repeat_index INTEGER NOT NULL CHECK (repeat_index >= 0),
    -- position in the run's order
    ordinal      INTEGER NOT NULL CHECK (ordinal >= 0),
    result_json  TEXT NOT NULL,
    -- 1: the episode failed (could not be run, or an error ended it)
    failed       INTEGER NOT NULL DEFAULT 0 CHECK (failed IN (0, 1)),
    finished_ms  INTEGER NOT NULL,
    PRIMARY KEY (run_id, episode_id, repeat_index)
);

INSERT INTO run_episodes (run_id, episode_id, repeat_index, ordinal, result_json, failed,
                          finished_ms)
SELECT run_id, episode_id, repeat_index, ordinal, result_json,
       CASE WHEN result_json LIKE '%"stop_reason":"error"%' THEN 1 ELSE 0 END, finished_ms
FROM run_episodes_0004;

DROP TABLE run_episodes_0004;
DROP TABLE runs_0004;

CREATE INDEX runs_by_state ON runs (state, seq);
CREATE INDEX run_episodes_by_ordinal ON run_episodes (run_id, ordinal);

UPDATE runs SET episodes_failed =
    (SELECT COUNT(*) FROM run_episodes e WHERE e.run_id = runs.run_id AND e.failed = 1);
