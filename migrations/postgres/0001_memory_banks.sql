-- TP-MDDN memory banks, Postgres dialect (see crates/memory). Every table is keyed by episode id;
-- deleting an episode deletes everything remembered about it. Lengths in metres, world frame
-- (y up, floor x-z); steps are episode step numbers; times are milliseconds since the epoch.

CREATE TABLE episodes (
    episode_id     TEXT PRIMARY KEY NOT NULL,
    house_id       TEXT NOT NULL,
    instruction    TEXT NOT NULL,
    created_ms     BIGINT NOT NULL,
    -- +1 per map commit (optimistic concurrency between mapping replicas)
    map_revision   BIGINT NOT NULL DEFAULT 0,
    -- the next object memory id to hand out in this episode
    next_object_id BIGINT NOT NULL DEFAULT 1
);

-- BreakLLM's subtask list and its status list.
CREATE TABLE subtasks (
    episode_id      TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    idx             BIGINT NOT NULL CHECK (idx >= 0),
    subtask_text    TEXT NOT NULL,
    requirement     TEXT NOT NULL,
    preference      TEXT NOT NULL,
    -- JSON array of AI2-THOR object types
    candidate_types TEXT NOT NULL,
    done            BIGINT NOT NULL DEFAULT 0 CHECK (done IN (0, 1)),
    status_step     BIGINT,
    PRIMARY KEY (episode_id, idx)
);

-- Object memory: the MASMap's 2D record of every detected object.
CREATE TABLE objects (
    episode_id      TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    object_id       BIGINT NOT NULL CHECK (object_id > 0),
    object_class    TEXT NOT NULL,
    center_x        DOUBLE PRECISION NOT NULL,
    center_z        DOUBLE PRECISION NOT NULL,
    center_y        DOUBLE PRECISION NOT NULL,
    min_x           DOUBLE PRECISION NOT NULL,
    min_z           DOUBLE PRECISION NOT NULL,
    max_x           DOUBLE PRECISION NOT NULL,
    max_z           DOUBLE PRECISION NOT NULL,
    score           DOUBLE PRECISION NOT NULL,
    observations    BIGINT NOT NULL,
    first_seen_step BIGINT NOT NULL,
    last_seen_step  BIGINT NOT NULL,
    PRIMARY KEY (episode_id, object_id)
);

-- Target memory: <target object, (x, z), feedback type>.
CREATE TABLE targets (
    seq           BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    episode_id    TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    target_object TEXT NOT NULL,
    object_id     BIGINT,
    x             DOUBLE PRECISION NOT NULL,
    z             DOUBLE PRECISION NOT NULL,
    feedback      TEXT NOT NULL
        CHECK (feedback IN ('success', 'obstructed', 'out_of_bounds', 'other_failure')),
    description   TEXT NOT NULL,
    subtask_index BIGINT NOT NULL,
    step          BIGINT NOT NULL
);
CREATE INDEX targets_by_episode ON targets (episode_id, seq);

-- The agent's trajectory, one row a primitive action.
CREATE TABLE trajectory (
    episode_id  TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    step        BIGINT NOT NULL,
    action_name TEXT NOT NULL,
    feedback    TEXT NOT NULL,
    x           DOUBLE PRECISION NOT NULL,
    z           DOUBLE PRECISION NOT NULL,
    yaw_deg     DOUBLE PRECISION NOT NULL,
    horizon_deg DOUBLE PRECISION NOT NULL,
    PRIMARY KEY (episode_id, step)
);

-- Map grids (layers owned by the mapping service), row-major cells.
CREATE TABLE map_layers (
    episode_id TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    name       TEXT NOT NULL,
    grid_cols  BIGINT NOT NULL CHECK (grid_cols >= 0),
    grid_rows  BIGINT NOT NULL CHECK (grid_rows >= 0),
    cell_m     DOUBLE PRECISION NOT NULL CHECK (cell_m > 0),
    origin_x   DOUBLE PRECISION NOT NULL,
    origin_z   DOUBLE PRECISION NOT NULL,
    cell_bytes BIGINT NOT NULL CHECK (cell_bytes IN (1, 2, 4)),
    data       BYTEA NOT NULL,
    revision   BIGINT NOT NULL,
    CHECK (octet_length(data) = grid_cols * grid_rows * cell_bytes),
    PRIMARY KEY (episode_id, name)
);

-- Reasoner calls (BreakLLM, LocateLLM, StatusMLLM) of an episode.
CREATE TABLE reasoner_calls (
    seq               BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    episode_id        TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    module            TEXT NOT NULL,
    backend           TEXT NOT NULL,
    model             TEXT NOT NULL,
    prompt            TEXT NOT NULL,
    response          TEXT NOT NULL,
    prompt_tokens     BIGINT NOT NULL,
    completion_tokens BIGINT NOT NULL,
    latency_s         DOUBLE PRECISION NOT NULL,
    step              BIGINT NOT NULL,
    created_ms        BIGINT NOT NULL
);
CREATE INDEX reasoner_calls_by_episode ON reasoner_calls (episode_id, seq);

-- Answers of reasoner calls by a hash of backend, model and prompt, shared by all episodes.
CREATE TABLE reasoner_cache (
    cache_key  TEXT PRIMARY KEY NOT NULL,
    answer     TEXT NOT NULL,
    created_ms BIGINT NOT NULL
);
