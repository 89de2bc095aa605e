-- 001_init.sql - hsusimd's job store (server/store.c). Applied once, in one transaction, when
-- PRAGMA user_version < 1. Times are milliseconds since the Unix epoch (UTC); NULL = not yet.
CREATE TABLE jobs (
  seq        INTEGER PRIMARY KEY AUTOINCREMENT,  -- submission order: queue age and list paging key
  id         TEXT    NOT NULL UNIQUE,            -- jobID (UUID v4 text)
  process    TEXT    NOT NULL,                   -- process id (API.md)
  inputs     TEXT    NOT NULL,                   -- fully resolved inputs, JSON text
  tags       TEXT    NOT NULL DEFAULT '[]',      -- JSON array of strings, as submitted
  priority   INTEGER NOT NULL DEFAULT 0,         -- higher runs first
  status     TEXT    NOT NULL DEFAULT 'accepted'
             CHECK (status IN ('accepted', 'running', 'successful', 'failed', 'dismissed')),
  created    INTEGER NOT NULL,                   -- ms since epoch
  started    INTEGER,                            -- ms since epoch, last start
  finished   INTEGER,                            -- ms since epoch
  updated    INTEGER NOT NULL,                   -- ms since epoch, last change of any field
  progress   INTEGER NOT NULL DEFAULT 0 CHECK (progress BETWEEN 0 AND 100),  -- percent
  attempts   INTEGER NOT NULL DEFAULT 0,         -- number of starts
  message    TEXT,                               -- human-readable state or error
  error      TEXT,                               -- failed: RFC 9457 problem document, JSON text
  result     BLOB,                               -- successful: gzip (RFC 1952) of the result JSON
  result_len INTEGER,                            -- bytes of the uncompressed result JSON
  etag       TEXT                                -- hash of the uncompressed result JSON (hex)
);
-- Claiming: queued jobs by priority, then age.
CREATE INDEX jobs_queue ON jobs (status, priority DESC, seq);
CREATE INDEX jobs_process ON jobs (process, seq);

-- One row per (tag, job) for the ?tag= filter.
CREATE TABLE job_tags (
  tag TEXT    NOT NULL,
  seq INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
  PRIMARY KEY (tag, seq)
) WITHOUT ROWID;

-- Stored parameter sets (immutable once created).
CREATE TABLE parameter_sets (
  seq     INTEGER PRIMARY KEY AUTOINCREMENT,     -- creation order
  id      TEXT    NOT NULL UNIQUE,               -- "ps-" + 16 hex digits
  kind    TEXT    NOT NULL,                      -- hsu_unit, vehicle, road, rig_data
  name    TEXT    NOT NULL,                      -- caller's label
  vals    TEXT    NOT NULL,                      -- resolved values, JSON text
  created INTEGER NOT NULL                       -- ms since epoch
);
