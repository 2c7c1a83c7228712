-- TP-MDDN episodes API: runs and their episode results, SQLite dialect (see crates/memory and
-- tpmddn_core::runs). Specs, requests and results are JSON text written by the orchestrator;
-- times are milliseconds since the epoch.

CREATE TABLE runs (
    -- insertion order: listings are newest first by it, page tokens are its values
    seq            INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id         TEXT NOT NULL UNIQUE,
    -- idempotency key; NULL: none (NULLs never collide)
    request_id     TEXT UNIQUE,
    state          TEXT NOT NULL
                   CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    label          TEXT NOT NULL,
    spec_json      TEXT NOT NULL,
    request_json   TEXT NOT NULL,
    -- the resolved work list (episode ids in run order)
    episodes_json  TEXT NOT NULL,
    episodes_total INTEGER NOT NULL CHECK (episodes_total >= 0),
    episodes_done  INTEGER NOT NULL DEFAULT 0,
    -- aggregate measures over the stored results; '' when none yet
    summary_json   TEXT NOT NULL DEFAULT '',
    error          TEXT,
    created_ms     INTEGER NOT NULL,
    started_ms     INTEGER,
    finished_ms    INTEGER
);

CREATE INDEX runs_by_state ON runs (state, seq);

-- One row per episode run (episode x repeat) of a run.
CREATE TABLE run_episodes (
    run_id       TEXT NOT NULL REFERENCES runs (run_id) ON DELETE CASCADE,
    episode_id   TEXT NOT NULL,
    repeat_index INTEGER NOT NULL CHECK (repeat_index >= 0),
    -- position in the run's order
    ordinal      INTEGER NOT NULL CHECK (ordinal >= 0),
    result_json  TEXT NOT NULL,
    finished_ms  INTEGER NOT NULL,
    PRIMARY KEY (run_id, episode_id, repeat_index)
);

CREATE INDEX run_episodes_by_ordinal ON run_episodes (run_id, ordinal);
