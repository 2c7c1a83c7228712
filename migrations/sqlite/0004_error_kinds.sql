-- The kind of a failed run's or a rejected submission's error (an ErrorKind name such as
-- 'NotFound' or 'Internal'), kept beside its message so that callers see the right code.
-- Rows written before this migration have none and read as 'Internal'.

ALTER TABLE runs ADD COLUMN error_kind TEXT;
ALTER TABLE submissions ADD COLUMN error_kind TEXT;
