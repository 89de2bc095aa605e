-- 006_case_claims.sql - each case of a running job made of cases (hsu-sweep, ride-compare,
-- ride-frequency-response, ride-limit, study: api_case_count > 0) as a claimable unit, so that
-- workers on every host split one job's cases (server/srv_pool.c, API.md "Scale-out"). The
-- worker holding the job (its owner) opens one row per case not yet in job_cases; any worker
-- claims a queued row of a running job (PostgreSQL: FOR UPDATE SKIP LOCKED), holds it under a
-- lease renewed by its heartbeat, and on finishing moves the case's part to job_cases and
-- deletes the row in one statement fenced by the row's token, so a late write of a holder
-- whose lease expired is refused. A reaper returns expired rows to the queue, or marks them
-- abandoned once their attempts reached --max-attempts; the owner merges the parts (once: its
-- own write is fenced by the job's token) or fails the job for a failed or abandoned case.
CREATE TABLE case_claims (
  seq          INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,  -- the job
  idx          INTEGER NOT NULL CHECK (idx >= 0),    -- case index (api_execute_case's i)
  state        INTEGER NOT NULL DEFAULT 0,           -- 0 queued, 1 running, 2 abandoned, 3 failed
  token        INTEGER NOT NULL DEFAULT 0,           -- claims so far: the fencing token
  attempts     INTEGER NOT NULL DEFAULT 0,           -- claims not given back (shutdowns)
  leased_until INTEGER,                              -- ms since epoch; running only
  problem      TEXT,                                 -- failed: the problem document, JSON text
  message      TEXT,                                 -- failed: why, one sentence
  PRIMARY KEY (seq, idx)
) WITHOUT ROWID;
CREATE INDEX case_claims_queued ON case_claims (seq, idx) WHERE state = 0;
CREATE INDEX case_claims_leases ON case_claims (leased_until) WHERE state = 1;

CREATE TRIGGER case_claims_done AFTER UPDATE OF status ON jobs
  WHEN NEW.status IN ('successful', 'failed', 'dismissed')
BEGIN
  DELETE FROM case_claims WHERE seq = NEW.seq;
END;
