-- TP-MDDN leaderboard: replayable submissions, Postgres dialect (see crates/memory and
-- tpmddn_core::leaderboard). Actions, metrics and per-episode records are JSON text written by
-- the leaderboard service; rates are fractions in [0, 1], STL steps; times are milliseconds
-- since the epoch.

CREATE TABLE submissions (
    -- insertion order
    seq                   BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    submission_id         TEXT NOT NULL UNIQUE,
    state                 TEXT NOT NULL
                          CHECK (state IN ('pending', 'scoring', 'scored', 'rejected')),
    participant           TEXT NOT NULL,
    method                TEXT NOT NULL,
    description           TEXT NOT NULL,
    split                 TEXT NOT NULL,
    -- the declared table columns, 0 or 1
    zero_shot             BIGINT NOT NULL CHECK (zero_shot IN (0, 1)),
    large_model_inference BIGINT NOT NULL CHECK (large_model_inference IN (0, 1)),
    explicit_history      BIGINT NOT NULL CHECK (explicit_history IN (0, 1)),
    episodes_submitted    BIGINT NOT NULL CHECK (episodes_submitted >= 0),
    -- the submitted actions (a JSON list of {episode_id, steps})
    actions_json          TEXT NOT NULL,
    -- the ranking measures, set when scored
    sr                    DOUBLE PRECISION,
    isr                   DOUBLE PRECISION,
    ispl                  DOUBLE PRECISION,
    stl                   DOUBLE PRECISION,
    -- the full aggregate measures and the per-episode records; '' until scored
    metrics_json          TEXT NOT NULL DEFAULT '',
    records_json          TEXT NOT NULL DEFAULT '',
    error                 TEXT,
    submitted_ms          BIGINT NOT NULL,
    scored_ms             BIGINT
);

CREATE INDEX submissions_by_state ON submissions (state, seq);
CREATE INDEX submissions_by_split ON submissions (split, state);
