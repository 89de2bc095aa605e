-- 005_leases.sql - leases of running jobs (server/store.c, server/store_pg.c; API.md
-- "Scale-out"). A claim sets leased_until = now + --lease; the worker holding the job renews
-- it (heartbeat every --lease/3); a reaper on any node returns a running job whose lease
-- expired to the queue (or fails it at --max-attempts). The fencing token is the job's
-- attempts count, so a late write of the previous holder is refused.
ALTER TABLE jobs ADD COLUMN leased_until INTEGER;  -- ms since epoch; NULL unless running
CREATE INDEX jobs_leases ON jobs (leased_until) WHERE status = 'running';
