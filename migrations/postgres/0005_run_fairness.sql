-- Runs: the 'degraded' state (every episode ended, some failed), who submitted a run (the
-- scheduler's key for round robin across submitters: a hash of a token, a peer address, or
-- 'anonymous'; never a credential), and which stored episode results are failures. Results
-- stored before this migration are marked failed when their record's stop reason is 'error'
-- (the orchestrator writes compact JSON, so the text test is exact).

ALTER TABLE runs DROP CONSTRAINT IF EXISTS runs_state_check;
ALTER TABLE runs ADD CONSTRAINT runs_state_check
    CHECK (state IN ('queued', 'running', 'succeeded', 'degraded', 'failed', 'cancelled'));

-- the scheduler's key of who submitted it; '' for runs stored before it was kept
ALTER TABLE runs ADD COLUMN submitter TEXT NOT NULL DEFAULT '';
-- of the stored results, those that failed
ALTER TABLE runs ADD COLUMN episodes_failed BIGINT NOT NULL DEFAULT 0;

-- 1: the episode failed (could not be run, or an error ended it)
ALTER TABLE run_episodes ADD COLUMN failed BIGINT NOT NULL DEFAULT 0 CHECK (failed IN (0, 1));

UPDATE run_episodes SET failed = 1 WHERE result_json LIKE '%"stop_reason":"error"%';
UPDATE runs SET episodes_failed =
    (SELECT COUNT(*) FROM run_episodes e WHERE e.run_id = runs.run_id AND e.failed = 1);
