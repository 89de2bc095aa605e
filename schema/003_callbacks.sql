-- 003_callbacks.sql - callbacks (OGC API - Processes, class callback; server/srv_callback.c).
-- A job submitted with a "subscriber" has one row here, written in the same transaction as
-- the job; the sender thread watches these rows and turns job events into deliveries.
CREATE TABLE subscribers (
  job_id          TEXT    PRIMARY KEY,             -- jobs.id
  success_uri     TEXT,                            -- NULL: no callback of this kind
  in_progress_uri TEXT,
  failed_uri      TEXT,
  watching        INTEGER NOT NULL DEFAULT 1,      -- 1 until the job's final event is queued
  last_decile     INTEGER NOT NULL DEFAULT -1      -- progress/10 of the last in-progress event
);
CREATE INDEX subscribers_watching ON subscribers (job_id) WHERE watching = 1;

-- One row per callback to deliver; it outlives a restart (delivery is at least once).
CREATE TABLE deliveries (
  seq          INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id       TEXT    NOT NULL,
  kind         TEXT    NOT NULL CHECK (kind IN ('success', 'in-progress', 'failed')),
  url          TEXT    NOT NULL,
  body         TEXT,                               -- the document to POST; NULL once delivered
  created      INTEGER NOT NULL,                   -- ms since epoch
  deadline     INTEGER NOT NULL,                   -- ms: no attempt after this (--callback-retry-for)
  next_attempt INTEGER NOT NULL,                   -- ms
  attempts     INTEGER NOT NULL DEFAULT 0,
  state        TEXT    NOT NULL DEFAULT 'pending'
               CHECK (state IN ('pending', 'delivered', 'failed')),
  last_error   TEXT,                               -- why the last attempt failed
  finished     INTEGER                             -- ms: delivered or given up
);
CREATE INDEX deliveries_due ON deliveries (next_attempt) WHERE state = 'pending';
CREATE INDEX deliveries_job ON deliveries (job_id, seq);
