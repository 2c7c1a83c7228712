-- TP-MDDN memory banks, SQLite dialect (see crates/memory). Every table is keyed by episode id;
-- deleting an episode deletes everything remembered about it. Lengths in metres, world frame
-- (y up, floor x-z); steps are episode step numbers; times are milliseconds since the epoch.

CREATE TABLE episodes (
    episode_id     TEXT PRIMARY KEY NOT NULL,
    house_id       TEXT NOT NULL,
    instruction    TEXT NOT NULL,
    created_ms     INTEGER NOT NULL,
    -- +1 per map commit (optimistic concurrency between mapping replicas)
    map_revision   INTEGER NOT NULL DEFAULT 0,
    -- the next object memory id to hand out in this episode
    next_object_id INTEGER NOT NULL DEFAULT 1
);

-- BreakLLM's subtask list and its status list.
CREATE TABLE subtasks (
    episode_id      TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    idx             INTEGER NOT NULL CHECK (idx >= 0),
    subtask_text    TEXT NOT NULL,
    requirement     TEXT NOT NULL,
    preference      TEXT NOT NULL,
    -- JSON array of AI2-THOR object types
    candidate_types TEXT NOT NULL,
    done            INTEGER NOT NULL DEFAULT 0 CHECK (done IN (0, 1)),
    status_step     INTEGER,
    PRIMARY KEY (episode_id, idx)
);

-- Object memory: the MASMap's 2D record of every detected object.
CREATE TABLE objects (
    episode_id      TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    object_id       INTEGER NOT NULL CHECK (object_id > 0),
    object_class    TEXT NOT NULL,
    center_x        REAL NOT NULL,
    center_z        REAL NOT NULL,
    center_y        REAL NOT NULL,
    min_x           REAL NOT NULL,
    min_z           REAL NOT NULL,
    max_x           REAL NOT NULL,
    max_z           REAL NOT NULL,
    score           REAL NOT NULL,
    observations    INTEGER NOT NULL,
    first_seen_step INTEGER NOT NULL,
    last_seen_step  INTEGER NOT NULL,
    PRIMARY KEY (episode_id, object_id)
);

-- Target memory: <target object, (x, z), feedback type>.
CREATE TABLE targets (
    seq           INTEGER PRIMARY KEY AUTOINCREMENT,
    episode_id    TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    target_object TEXT NOT NULL,
    object_id     INTEGER,
    x             REAL NOT NULL,
    z             REAL NOT NULL,
    feedback      TEXT NOT NULL
        CHECK (feedback IN ('success', 'obstructed', 'out_of_bounds', 'other_failure')),
    description   TEXT NOT NULL,
    subtask_index INTEGER NOT NULL,
    step          INTEGER NOT NULL
);
CREATE INDEX targets_by_episode ON targets (episode_id, seq);

-- The agent's trajectory, one row a primitive action.
CREATE TABLE trajectory (
    episode_id  TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    step        INTEGER NOT NULL,
    action_name TEXT NOT NULL,
    feedback    TEXT NOT NULL,
    x           REAL NOT NULL,
    z           REAL NOT NULL,
    yaw_deg     REAL NOT NULL,
    horizon_deg REAL NOT NULL,
    PRIMARY KEY (episode_id, step)
);

-- Map grids (layers owned by the mapping service), row-major cells.
CREATE TABLE map_layers (
    episode_id TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    name       TEXT NOT NULL,
    grid_cols  INTEGER NOT NULL CHECK (grid_cols >= 0),
    grid_rows  INTEGER NOT NULL CHECK (grid_rows >= 0),
    cell_m     REAL NOT NULL CHECK (cell_m > 0),
    origin_x   REAL NOT NULL,
    origin_z   REAL NOT NULL,
    cell_bytes INTEGER NOT NULL CHECK (cell_bytes IN (1, 2, 4)),
    data       BLOB NOT NULL,
    revision   INTEGER NOT NULL,
    CHECK (length(data) = grid_cols * grid_rows * cell_bytes),
    PRIMARY KEY (episode_id, name)
);

-- Reasoner calls (BreakLLM, LocateLLM, StatusMLLM) of an episode.
CREATE TABLE reasoner_calls (
    seq               INTEGER PRIMARY KEY AUTOINCREMENT,
    episode_id        TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
    module            TEXT NOT NULL,
    backend           TEXT NOT NULL,
    model             TEXT NOT NULL,
    prompt            TEXT NOT NULL,
    response          TEXT NOT NULL,
    prompt_tokens     INTEGER NOT NULL,
    completion_tokens INTEGER NOT NULL,
    latency_s         REAL NOT NULL,
    step              INTEGER NOT NULL,
    created_ms        INTEGER NOT NULL
);
CREATE INDEX reasoner_calls_by_episode ON reasoner_calls (episode_id, seq);

-- Answers of reasoner calls by a hash of backend, model and prompt, shared by all episodes.
CREATE TABLE reasoner_cache (
    cache_key  TEXT PRIMARY KEY NOT NULL,
    answer     TEXT NOT NULL,
    created_ms INTEGER NOT NULL
);
