-- The bank's identity: one random id, written when the bank is first opened, so that services
-- can tell whether they share a memory bank (the orchestrator refuses a mapping or decision
-- service that works on another one).
CREATE TABLE bank_identity (
    singleton   INTEGER PRIMARY KEY CHECK (singleton = 1),
    bank_id     TEXT NOT NULL,
    created_ms  BIGINT NOT NULL
);
