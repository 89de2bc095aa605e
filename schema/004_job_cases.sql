-- 004_job_cases.sql - the stored outcome of each finished case of a job made of cases (the
-- processes with api_case_count > 0: hsu-sweep, ride-compare, ride-frequency-response,
-- ride-limit, later study). A worker writes a case's partial result (api_execute_case) when
-- the case finishes, only while the job is running; a job re-queued after a crash resumes
-- with these cases done and runs only the others. The rows go when the job leaves the running
-- and queued states (the trigger): the merged result is then in jobs.result.
CREATE TABLE job_cases (
  seq      INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,  -- the job
  idx      INTEGER NOT NULL CHECK (idx >= 0),  -- case index (api_execute_case's i)
  part     TEXT    NOT NULL,                   -- the case's partial result, JSON text
  finished INTEGER NOT NULL,                   -- ms since epoch
  PRIMARY KEY (seq, idx)
) WITHOUT ROWID;

CREATE TRIGGER job_cases_done AFTER UPDATE OF status ON jobs
  WHEN NEW.status IN ('successful', 'failed', 'dismissed')
BEGIN
  DELETE FROM job_cases WHERE seq = NEW.seq;
END;
