-- 002_job_list.sql - indexes for the OGC job list (GET /jobs, server/store.c store_job_query):
-- filters and keyset paging run in SQL. The statements always constrain status and process
-- with IN lists (every value when not filtered), so one of these indexes can serve each.
-- status (repeatable), newest first from the paging cursor: one range per status.
CREATE INDEX jobs_status_seq ON jobs (status, seq);
-- datetime (an instant or interval on `created`).
CREATE INDEX jobs_created ON jobs (created);
-- processID uses jobs_process (process, seq) of 001; tag uses job_tags' primary key.
