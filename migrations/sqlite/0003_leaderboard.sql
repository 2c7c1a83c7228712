-- TP-MDDN leaderboard: replayable submissions, SQLite dialect (see crates/memory and
-- tpmddn_core::leaderboard). Actions, metrics and per-episode records are JSON text written by
-- the leaderboard service; rates are fractions in [0, 1], STL steps; times are milliseconds
-- since the epoch.

CREATE TABLE submissions (
    -- insertion order
    seq                   INTEGER PRIMARY KEY AUTOINCREMENT,
    submission_id         TEXT NOT NULL UNIQUE,
    state                 TEXT NOT NULL
                          CHECK (state IN ('pending', 'scoring', 'scored', 'rejected')),
    participant           TEXT NOT NULL,
    method                TEXT NOT NULL,
    description           TEXT NOT NULL,
    split                 TEXT NOT NULL,
    -- the declared table columns, 0 or 1
    zero_shot             INTEGER NOT NULL CHECK (zero_shot IN (0, 1)),
    large_model_inference INTEGER NOT NULL CHECK (large_model_inference IN (0, 1)),
    explicit_history      INTEGER NOT NULL CHECK (explicit_history IN (0, 1)),
    episodes_submitted    INTEGER NOT NULL CHECK (episodes_submitted >= 0),
    -- the submitted actions (a JSON list of {episode_id, steps})
    actions_json          TEXT NOT NULL,
    -- the ranking measures, set when scored
    sr                    REAL,
    isr                   REAL,
    ispl                  REAL,
    stl                   REAL,
    -- the full aggregate measures and the per-episode records; '' until scored
    metrics_json          TEXT NOT NULL DEFAULT '',
    records_json          TEXT NOT NULL DEFAULT '',
    error                 TEXT,
    submitted_ms          INTEGER NOT NULL,
    scored_ms             INTEGER
);

CREATE INDEX submissions_by_state ON submissions (state, seq);
CREATE INDEX submissions_by_split ON submissions (split, state);
