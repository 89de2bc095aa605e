-- 008_failure_codes.sql - a failure stored as its code and members, not as an RFC 9457
-- document (issue 11 item 5; server/store_common.c builds the document when it is served).
-- fail_code: the sim_err code name (sim_err_name: "stroke_exceeded", "internal", ...) or the
-- server's own "abandoned" (the reaper: a job out of attempts). fail_info: the document's other
-- members (detail, time, chamber, station, field) as a compact JSON object, without type, title,
-- status and error, which the code determines. fail_attempts: "abandoned" written by the reaper:
-- the attempts its detail names. The old columns (jobs.error, case_claims.problem) are converted
-- here and left unused (NULL): dropping a column would rebuild the table in SQLite.
ALTER TABLE jobs ADD COLUMN fail_code TEXT;          -- failed: the code, NULL otherwise
ALTER TABLE jobs ADD COLUMN fail_info TEXT;          -- failed: members, compact JSON object
ALTER TABLE jobs ADD COLUMN fail_attempts INTEGER;   -- abandoned by the reaper: attempts
ALTER TABLE case_claims ADD COLUMN fail_code TEXT;   -- state 3 (failed): the code
ALTER TABLE case_claims ADD COLUMN fail_info TEXT;   -- state 3: members, compact JSON object
-- The stored documents of the previous schema: the code from "error", the members without the
-- four the code determines. A document without "error" (none is written so) keeps its text
-- whole in fail_info with fail_code NULL, served as it is. PostgreSQL: store_pg.c pg_words.
UPDATE jobs SET fail_code = json_extract(error, '$.error'),
  fail_info = json_remove(error, '$.type', '$.title', '$.status', '$.error') WHERE error IS NOT NULL
  AND json_extract(error, '$.error') IS NOT NULL;
UPDATE jobs SET fail_info = error WHERE error IS NOT NULL AND fail_code IS NULL;
UPDATE jobs SET error = NULL;
UPDATE case_claims SET fail_code = json_extract(problem, '$.error'),
  fail_info = json_remove(problem, '$.type', '$.title', '$.status', '$.error') WHERE problem IS
  NOT NULL AND json_extract(problem, '$.error') IS NOT NULL;
UPDATE case_claims SET fail_info = problem WHERE problem IS NOT NULL AND fail_code IS NULL;
UPDATE case_claims SET problem = NULL;
