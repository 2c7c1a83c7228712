-- TP-MDDN Arena, SQLite dialect (see crates/memory and tpmddn_core::arena): participants with
-- the SHA-256 of their bearer token (never the token), and the evaluations of outside agents
-- with every scored episode's record (its actions included, so the leaderboard can
-- replay-verify it). Records and aggregates are JSON text written by the Arena service; times
-- are milliseconds since the epoch.

CREATE TABLE participants (
    name          TEXT NOT NULL PRIMARY KEY,
    -- 64 lower-case hex digits
    token_hash    TEXT NOT NULL UNIQUE,
    created_ms    BIGINT NOT NULL,
    -- set once, when the token is revoked; a revoked name stays taken
    revoked_ms    BIGINT
);

CREATE TABLE arena_evaluations (
    evaluation_id TEXT NOT NULL PRIMARY KEY,
    participant   TEXT NOT NULL,
    agent_name    TEXT NOT NULL,
    phase         TEXT NOT NULL,
    split         TEXT NOT NULL,
    -- a JSON list of the episode ids, in order
    episode_ids   TEXT NOT NULL,
    created_ms    BIGINT NOT NULL,
    -- the aggregate measures (JSON) and the end, set together when it ends
    metrics_json  TEXT,
    finished_ms   BIGINT
);

CREATE INDEX arena_evaluations_by_participant ON arena_evaluations (participant, created_ms);

CREATE TABLE arena_episodes (
    evaluation_id TEXT NOT NULL REFERENCES arena_evaluations (evaluation_id),
    -- the episode's position in the evaluation, from 0
    idx           BIGINT NOT NULL CHECK (idx >= 0),
    episode_id    TEXT NOT NULL,
    record_json   TEXT NOT NULL,
    PRIMARY KEY (evaluation_id, idx)
);
