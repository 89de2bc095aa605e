-- 007_queue_units.sql - the units of work a queued job holds, for the autoscaling metric
-- hsusim_queue_units (server/srv_metrics.c, API.md "Scale-out"): 1 for a job that runs whole,
-- its case count (api_case_count) for a job made of cases (hsu-sweep, ride-compare,
-- ride-frequency-response, ride-limit, study), whose cases workers claim one by one. Written
-- once at submission; jobs stored before this migration count 1.
ALTER TABLE jobs ADD COLUMN units INTEGER NOT NULL DEFAULT 1;  -- claimable units, >= 1
