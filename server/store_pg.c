/*
 * store_pg.c - the PostgreSQL job store (libpq), selected by a postgresql:// URI as --db. The
 * same operations and return codes as the SQLite store (store.h, store_impl.h); many processes
 * (api and worker nodes on any hosts) share one database.
 *
 * Connections: a pool of libpq connections, each borrowed by one call at a time. Two pools:
 * durable (synchronous_commit as the server says, on by default: every state a client or a
 * worker may have seen, i.e. new jobs, claims (the fencing token must never be handed out
 * twice), outcomes, dismissals, parameter sets, callbacks) and relaxed (progress, lease
 * renewals and the finished cases of a running job, synchronous_commit off: a database crash
 * may take back the last few hundred milliseconds of them, which only makes a percentage
 * older, a lease shorter, or a case run again; the SQLite store treats them the same way). A broken connection is dropped; new ones are opened with backoff (50 ms
 * doubling to 2 s) while the server is unreachable, so calls fail fast (STORE_ERR, /readyz 503)
 * instead of hanging, and the store is usable again as soon as PostgreSQL is back. TCP
 * keepalives and tcp_user_timeout bound how long a call waits on a cut link (~10 s).
 *
 * Work queue: a claim takes the queued job of highest priority, then oldest, with
 * `FOR UPDATE SKIP LOCKED` (concurrent claimers never wait on each other or take the same job),
 * and sets its lease: leased_until = the database's clock + lease (store_set_lease), renewed by
 * store_job_heartbeat; the reaper compares with the database's clock too (DB_NOW_MS), so the
 * nodes' clocks may disagree without a live lease being taken back. Every write about a running job is fenced by the token (the job's
 * attempts count at the claim) in the same statement. store_reap returns jobs whose lease
 * expired to the queue, or fails them once attempts reached --max-attempts. New and re-queued
 * jobs send NOTIFY hsusim_jobs in their transaction; store_wait_work LISTENs on a connection of
 * its own.
 *
 * Schema: the SQLite migrations of schema/ (one text for both backends), translated by
 * pg_translate() with the dialect table below: the one place where the dialects differ.
 * The version lives in the table hsusim_schema; concurrent openers serialise on an advisory
 * lock, so one applies the migrations and the others see them done.
 */
#include "store_impl.h"

#include <libpq-fe.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <time.h>
#include <unistd.h>

/* ---- the dialect: SQLite migration text -> PostgreSQL */

/* Whole words replaced in every migration, in this order. */
static const struct {
  const char *sqlite, *pg;
} pg_words[] = {
    {"INTEGER PRIMARY KEY AUTOINCREMENT", "BIGSERIAL PRIMARY KEY"}, /* rowid alias -> sequence */
    {"INTEGER", "BIGINT"},     /* SQLite integers are 64-bit (ms timestamps, seq) */
    {"BLOB", "BYTEA"},
    {"WITHOUT ROWID", ""},     /* a table layout hint PostgreSQL has no use for */
    /* 008_failure_codes.sql: a stored problem document's code and other members (jsonb) */
    {"json_extract(error, '$.error')", "(error::jsonb ->> 'error')"},
    {"json_remove(error, '$.type', '$.title', '$.status', '$.error')",
     "(error::jsonb - 'type' - 'title' - 'status' - 'error')::text"},
    {"json_extract(problem, '$.error')", "(problem::jsonb ->> 'error')"},
    {"json_remove(problem, '$.type', '$.title', '$.status', '$.error')",
     "(problem::jsonb - 'type' - 'title' - 'status' - 'error')::text"},
};

/* SQLite triggers (CREATE TRIGGER name ... END;) and their PostgreSQL equivalents, by name.
 * A migration's trigger missing here fails the migration (caught by test_srv_store). */
static const struct {
  const char *name, *pg;
} pg_triggers[] = {
    {"case_claims_done",
     "CREATE FUNCTION case_claims_done() RETURNS trigger LANGUAGE plpgsql AS $f$ BEGIN "
     "DELETE FROM case_claims WHERE seq = NEW.seq; RETURN NULL; END $f$;\n"
     "CREATE TRIGGER case_claims_done AFTER UPDATE OF status ON jobs FOR EACH ROW WHEN "
     "(NEW.status IN ('successful', 'failed', 'dismissed')) EXECUTE FUNCTION case_claims_done();"},
    {"job_cases_done",
     "CREATE FUNCTION job_cases_done() RETURNS trigger LANGUAGE plpgsql AS $f$ BEGIN "
     "DELETE FROM job_cases WHERE seq = NEW.seq; RETURN NULL; END $f$;\n"
     "CREATE TRIGGER job_cases_done AFTER UPDATE OF status ON jobs FOR EACH ROW WHEN "
     "(NEW.status IN ('successful', 'failed', 'dismissed')) EXECUTE FUNCTION job_cases_done();"},
};

/* Advisory lock key held while migrating ("hsusim" in ASCII). */
#define PG_MIGRATE_LOCK 0x68737573696dLL

static int is_word(char c)
{
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
}

/* The migration text sql in PostgreSQL's dialect (malloc'd), or NULL with err filled. */
static char *pg_translate(const char *name, const char *sql, struct sim_err *err)
{
  char *out = NULL;
  size_t out_len = 0;
  FILE *b = open_memstream(&out, &out_len); /* the translation, growing */
  if (!b) {
    sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory translating %s", name);
    return NULL;
  }
  const char *p = sql;
  while (*p) {
    if (!strncmp(p, "CREATE TRIGGER ", 15)) {
      const char *nm = p + 15, *ne = nm;
      while (is_word(*ne))
        ne++;
      const char *end = strstr(ne, "\nEND;");
      const char *rep = NULL;
      for (size_t i = 0; i < sizeof pg_triggers / sizeof pg_triggers[0]; i++)
        if (strlen(pg_triggers[i].name) == (size_t)(ne - nm) &&
            !strncmp(pg_triggers[i].name, nm, (size_t)(ne - nm)))
          rep = pg_triggers[i].pg;
      if (!end || !rep) {
        fclose(b);
        free(out);
        sim_err_set(err, SIM_E_INTERNAL, NULL,
                    "migration %s: trigger %.*s has no PostgreSQL form (store_pg.c pg_triggers)",
                    name, (int)(ne - nm), nm);
        return NULL;
      }
      fputs(rep, b);
      p = end + 5;
      continue;
    }
    if (!strncmp(p, "PRAGMA user_version=", 20)) { /* appended by schema/embed_sql.cmake */
      long v = strtol(p + 20, NULL, 10);
      fprintf(b, "UPDATE hsusim_schema SET version = %ld;", v);
      const char *semi = strchr(p, ';');
      p = semi ? semi + 1 : p + strlen(p);
      continue;
    }
    int matched = 0;
    if (!is_word(p[0]) || p == sql || !is_word(p[-1])) {
      for (size_t i = 0; i < sizeof pg_words / sizeof pg_words[0]; i++) {
        size_t n = strlen(pg_words[i].sqlite);
        if (!strncmp(p, pg_words[i].sqlite, n) && !is_word(p[n])) {
          fputs(pg_words[i].pg, b);
          p += n;
          matched = 1;
          break;
        }
      }
    }
    if (!matched)
      fputc(*p++, b);
  }
  int bad = ferror(b);
  bad |= fclose(b) != 0; /* closed either way: out is complete (or NULL) only now */
  if (bad || !out) {
    free(out);
    sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory translating %s", name);
    return NULL;
  }
  return out;
}

/* ---- statements (prepared once per connection, as q<N>) */

enum {
  Q_JOB_GET,
  Q_JOBQ_DESC,
  Q_JOBQ_ASC,
  Q_JOBQ_COUNT,
  Q_JOBQ_OLDER,
  Q_JOBQ_NEWER,
  Q_RESULT_GET,
  Q_RESULT_META,
  Q_INPUTS_GET,
  Q_COUNTS,
  Q_PSET_GET,
  Q_PSET_LIST,
  Q_PING,
  Q_CASES_GET,
  W_JOB_INSERT,
  W_TAG_INSERT,
  W_SUB_INSERT,
  W_CLAIM,
  W_PROGRESS,
  W_SUCCEED,
  W_FAIL,
  W_REQUEUE,
  W_STATUS_LOCK,
  W_DISMISS,
  W_PSET_INSERT,
  W_PSET_DELETE,
  W_CASE_PUT,
  W_HEARTBEAT,
  W_REAP,
  W_RECOVER,
  W_CB_WATCHING,
  W_CB_DELIVERY,
  W_CB_SUBUPDATE,
  W_CB_DUE,
  W_CB_DONE,
  W_CB_COUNTS,
  W_RETAIN_AGE,
  W_RETAIN_SIZE,
  W_RETAIN_SUBS,
  W_RETAIN_DELIVERIES,
  W_CASES_OPEN,
  W_CASE_CLAIM,
  W_CASE_DONE,
  W_CASE_FAILED,
  W_CASE_BEAT,
  W_CASE_RELEASE,
  W_CASE_REAP,
  Q_CASES_STATE,
  Q_CLAIMABLE,
  Q_COUNT
};

#define JOB_COLS                                                                               \
  "seq, id, process, status, created, coalesce(started, 0), coalesce(finished, 0), updated, "  \
  "progress, attempts, priority, message, tags, coalesce(etag, '')"

/* The job list's filters: statuses $1 and processes $2 as JSON arrays, tag $3 (NULL = any),
 * created in [$4, $5], finished - started in [$6, $7] ($6 NULL = no bound). */
#define JOBQ_W                                                                                 \
  "status = ANY (ARRAY(SELECT jsonb_array_elements_text($1::jsonb))) AND process = ANY "      \
  "(ARRAY(SELECT jsonb_array_elements_text($2::jsonb))) AND ($3::text IS NULL OR seq IN "     \
  "(SELECT seq FROM job_tags WHERE tag = $3::text)) AND created BETWEEN $4::bigint AND "      \
  "$5::bigint AND ($6::bigint IS NULL OR (finished IS NOT NULL AND started IS NOT NULL AND "  \
  "finished - started BETWEEN $6::bigint AND $7::bigint))"

/* The database's clock in ms since 1970: leases begin, are renewed and expire by this one clock
 * shared by every node, never by a node's own (a worker whose clock runs an hour slow would
 * otherwise write leases that ended an hour ago, and a reaper an hour fast would take back live
 * ones). clock_timestamp(), not now(): the time of the statement, not of the transaction. */
#define DB_NOW_MS "(extract(epoch from clock_timestamp()) * 1000)::bigint"

static const char *const sql_text[Q_COUNT] = {
    [Q_JOB_GET] = "SELECT " JOB_COLS " FROM jobs WHERE id = $1",
    [Q_JOBQ_DESC] = "SELECT " JOB_COLS " FROM jobs WHERE " JOBQ_W
                    " AND seq < $8::bigint ORDER BY seq DESC LIMIT $9::bigint",
    [Q_JOBQ_ASC] = "SELECT " JOB_COLS " FROM jobs WHERE " JOBQ_W
                   " AND seq > $8::bigint ORDER BY seq ASC LIMIT $9::bigint",
    [Q_JOBQ_COUNT] = "SELECT count(*) FROM jobs WHERE " JOBQ_W,
    [Q_JOBQ_OLDER] = "SELECT EXISTS (SELECT 1 FROM jobs WHERE " JOBQ_W " AND seq < $8::bigint)::int",
    [Q_JOBQ_NEWER] = "SELECT EXISTS (SELECT 1 FROM jobs WHERE " JOBQ_W " AND seq > $8::bigint)::int",
    [Q_RESULT_GET] = "SELECT status, result, coalesce(result_len, 0), coalesce(etag, ''), "
                     "fail_info, process, fail_code, coalesce(fail_attempts, 0), message FROM "
                     "jobs WHERE id = $1",
    /* Q_RESULT_GET's columns without the bytes (store_result_meta) */
    [Q_RESULT_META] = "SELECT status, NULL::bytea, coalesce(result_len, 0), coalesce(etag, ''), "
                      "fail_info, process, fail_code, coalesce(fail_attempts, 0), message FROM "
                      "jobs WHERE id = $1",
    [Q_INPUTS_GET] = "SELECT process, inputs FROM jobs WHERE id = $1",
    [Q_COUNTS] = "SELECT status, count(*) FROM jobs GROUP BY status",
    [Q_PSET_GET] = "SELECT id, kind, name, vals, created FROM parameter_sets WHERE id = $1",
    [Q_PSET_LIST] = "SELECT id, kind, name, vals, created FROM parameter_sets ORDER BY seq",
    [Q_PING] = "SELECT 1",
    [Q_CASES_GET] = "SELECT idx, part FROM job_cases WHERE seq = $1 ORDER BY idx",
    [W_JOB_INSERT] = "INSERT INTO jobs (id, process, inputs, tags, priority, status, created, "
                     "updated, message, units) VALUES ($1, $2, $3, $4, $5, 'accepted', $6, $6, "
                     "'queued', $7) RETURNING seq",
    [W_TAG_INSERT] = "INSERT INTO job_tags (tag, seq) VALUES ($1, $2) ON CONFLICT DO NOTHING",
    [W_SUB_INSERT] = "INSERT INTO subscribers (job_id, success_uri, in_progress_uri, failed_uri) "
                     "VALUES ($1, $2, $3, $4)",
    /* now $1 (the node's clock, for the record), lease ms $2, up to $3 jobs: one statement, one
     * commit; in claim order. The lease ends by the database's clock (DB_NOW_MS), so a node's
     * clock skew never shortens or stretches a lease. The candidates in a MATERIALIZED CTE: as
     * `seq IN (SELECT ... LIMIT $3 ...)` the planner may run the locking subquery more than
     * once and claim more than $3 jobs (test_srv_store saw 5 of 5 claimed when 3 were asked
     * for) */
    [W_CLAIM] = "WITH k AS MATERIALIZED (SELECT seq FROM jobs WHERE status = 'accepted' "
                     "ORDER BY priority DESC, seq LIMIT $3 FOR UPDATE SKIP LOCKED), c AS (UPDATE "
                     "jobs j SET status = 'running', started = $1, updated = $1, progress = 0, "
                     "attempts = j.attempts + 1, message = 'running', leased_until = " DB_NOW_MS
                     " + $2::bigint FROM k WHERE j.seq = k.seq AND j.status = 'accepted' "
                     "RETURNING j.seq, j.id, j.process, j.inputs, j.attempts, j.priority, j.units) "
                     "SELECT seq, id, process, inputs, attempts, units FROM c ORDER BY priority "
                     "DESC, seq",
    [W_PROGRESS] = "UPDATE jobs SET progress = $2, updated = $3 WHERE seq = $1 AND status = "
                   "'running' AND attempts = $4 AND progress <> $2",
    /* outcomes, idempotent for the lease holder: 1 written now, or already stored by this
     * holder under the same token (the same etag, the same message: an earlier try whose
     * COMMIT landed but whose reply was lost), else 0 (refused). The reaper's `abandoned`
     * failure keeps the token but has a message of its own, so it is not taken as landed. */
    [W_SUCCEED] = "WITH u AS (UPDATE jobs SET status = 'successful', progress = 100, finished = "
                  "$2, updated = $2, result = $3, result_len = $4, etag = $5, fail_code = NULL, "
                  "fail_info = NULL, fail_attempts = NULL, "
                  "message = 'done', leased_until = NULL WHERE seq = $1 AND status = 'running' "
                  "AND attempts = $6 RETURNING seq) SELECT (SELECT count(*) FROM u) + (SELECT "
                  "count(*) FROM jobs WHERE seq = $1 AND status = 'successful' AND attempts = "
                  "$6 AND etag = $5)",
    [W_FAIL] = "WITH u AS (UPDATE jobs SET status = 'failed', finished = $2, updated = $2, "
               "fail_code = $3, fail_info = $6, fail_attempts = NULL, message = $4, result = "
               "NULL, leased_until = NULL WHERE seq = $1 AND "
               "status = 'running' AND attempts = $5 RETURNING seq) SELECT (SELECT count(*) "
               "FROM u) + (SELECT count(*) FROM jobs WHERE seq = $1 AND status = 'failed' AND "
               "attempts = $5 AND message = $4)",
    [W_REQUEUE] = "WITH r AS (UPDATE jobs SET status = 'accepted', updated = $2, progress = 0, "
                  "attempts = greatest(attempts - 1, 0), message = 'queued', leased_until = NULL "
                  "WHERE seq = $1 AND status = 'running' AND attempts = $3 RETURNING seq) "
                  "SELECT seq, pg_notify('hsusim_jobs', '') FROM r",
    [W_STATUS_LOCK] = "SELECT status FROM jobs WHERE id = $1 FOR UPDATE",
    [W_DISMISS] = "UPDATE jobs SET status = 'dismissed', updated = $2, "
                  "finished = coalesce(finished, $2), result = NULL, result_len = NULL, "
                  "etag = NULL, fail_code = NULL, fail_info = NULL, fail_attempts = NULL, "
                  "message = 'dismissed', leased_until = NULL "
                  "WHERE id = $1",
    [W_PSET_INSERT] = "INSERT INTO parameter_sets (id, kind, name, vals, created) "
                      "VALUES ($1, $2, $3, $4, $5)",
    [W_PSET_DELETE] = "DELETE FROM parameter_sets WHERE id = $1",
    /* fenced: the job row is share-locked while the case is written, so a reaper or a
     * dismissal cannot slip between the check and the write */
    [W_CASE_PUT] = "INSERT INTO job_cases (seq, idx, part, finished) SELECT $1, $2, $3, $4 "
                   "WHERE EXISTS (SELECT 1 FROM jobs WHERE seq = $1 AND status = 'running' AND "
                   "attempts = $5 FOR SHARE) ON CONFLICT (seq, idx) DO UPDATE SET part = "
                   "EXCLUDED.part, finished = EXCLUDED.finished",
    /* seq $1, token $2, lease ms $3: the lease ends $3 after the database's clock */
    [W_HEARTBEAT] = "UPDATE jobs SET leased_until = " DB_NOW_MS " + $3::bigint WHERE seq = $1 AND status = 'running' "
                    "AND attempts = $2",
    /* now $1 (the node's clock, for the record), max attempts $2; expiry by the database's clock */
    /* One statement each: the running jobs taken back fail once their attempts reached $2,
     * the others go back to the queue (now $1, the node's clock, for the record; expiry by the
     * database's clock). NOTIFY only when a job went back to the queue: the reaper runs every
     * --lease/3 on every node, and an empty notification would wake every idle worker. */
#define REAP_SET(why, requeued)                                                                \
  "UPDATE jobs SET status = CASE WHEN attempts >= $2 THEN 'failed' ELSE 'accepted' END, "       \
  "finished = CASE WHEN attempts >= $2 THEN $1 ELSE finished END, updated = $1, "               \
  "progress = CASE WHEN attempts >= $2 THEN progress ELSE 0 END, leased_until = NULL, "         \
  "fail_code = CASE WHEN attempts >= $2 THEN 'abandoned' ELSE fail_code END, "                  \
  "fail_attempts = CASE WHEN attempts >= $2 THEN attempts ELSE fail_attempts END, "              \
  "fail_info = CASE WHEN attempts >= $2 THEN NULL ELSE fail_info END, "                          \
  "message = CASE WHEN attempts >= $2 THEN 'abandoned after ' || attempts || ' attempts: "      \
  why "' ELSE '" requeued "' END "
#define REAP_COUNT                                                                             \
  " RETURNING status) SELECT count(*) FILTER (WHERE status = 'failed'), count(*) FILTER "      \
  "(WHERE status = 'accepted'), CASE WHEN count(*) FILTER (WHERE status = 'accepted') > 0 "     \
  "THEN pg_notify('hsusim_jobs', '') END FROM r"
    [W_REAP] = "WITH r AS (" REAP_SET("its worker stopped renewing the lease",
                                      "queued again: the lease of its worker expired")
               "WHERE status = 'running' AND leased_until < " DB_NOW_MS REAP_COUNT,
    /* start-up recovery keeps leases: only expired ones are taken back (other nodes may be
     * running the others) */
    [W_RECOVER] = "WITH r AS (" REAP_SET("the server stopped while the job was running",
                                         "queued again after a server restart")
                  "WHERE status = 'running' AND coalesce(leased_until, 0) < " DB_NOW_MS REAP_COUNT,
    [W_CB_WATCHING] = "SELECT s.job_id, j.status, j.progress, s.last_decile, s.success_uri, "
                      "s.in_progress_uri, s.failed_uri FROM subscribers s JOIN jobs j ON "
                      "j.id = s.job_id WHERE s.watching = 1 ORDER BY j.seq LIMIT $1",
    [W_CB_DELIVERY] = "INSERT INTO deliveries (job_id, kind, url, body, created, deadline, "
                      "next_attempt) VALUES ($1, $2, $3, $4, $5, $6, $5)",
    /* first in the transaction: only a subscription still watching (and below the decile)
     * takes the event; the row lock makes a second api node wait, then find it taken */
    [W_CB_SUBUPDATE] = "UPDATE subscribers SET watching = CASE WHEN $2::int <> 0 THEN 0 ELSE "
                       "watching END, last_decile = CASE WHEN $3::int >= 0 THEN $3::int ELSE "
                       "last_decile END WHERE job_id = $1 AND watching = 1 AND ($3::int < 0 OR "
                       "last_decile < $3::int)",
    /* claims: now $1, at most $2, lease ms $3; the new next_attempt is the claim's token;
     * only a job's oldest pending delivery (a claimed one stays pending until its outcome is
     * recorded), so one job's callbacks go out in order, one at a time, on any node */
    [W_CB_DUE] = "UPDATE deliveries SET next_attempt = $1::bigint + $3::bigint WHERE seq IN "
                 "(SELECT seq FROM deliveries d WHERE state = 'pending' AND next_attempt <= "
                 "$1::bigint AND NOT EXISTS (SELECT 1 FROM deliveries o WHERE o.job_id = "
                 "d.job_id AND o.state = 'pending' AND o.seq < d.seq) ORDER BY next_attempt, "
                 "seq LIMIT $2 FOR UPDATE SKIP LOCKED) "
                 "RETURNING seq, job_id, kind, url, body, attempts, deadline, next_attempt",
    /* fenced by the claim's token $6 (its lease end) */
    [W_CB_DONE] = "UPDATE deliveries SET attempts = attempts + 1, last_error = $3, "
                  "state = CASE $2::int WHEN 0 THEN 'delivered' WHEN 1 THEN 'pending' ELSE "
                  "'failed' END, next_attempt = CASE WHEN $2::int = 1 THEN $4::bigint ELSE "
                  "next_attempt END, finished = CASE WHEN $2::int = 1 THEN NULL ELSE "
                  "$5::bigint END, body = CASE WHEN $2::int = 0 THEN NULL ELSE body END WHERE "
                  "seq = $1 AND state = 'pending' AND next_attempt = $6::bigint",
    [W_CB_COUNTS] = "SELECT state, count(*) FROM deliveries GROUP BY state",
    /* retention (store.h): the same statements as SQLite's; job_tags and job_cases go by
     * ON DELETE CASCADE, subscribers and delivered callbacks by the last two */
    [W_RETAIN_AGE] = "DELETE FROM jobs WHERE status IN ('successful', 'failed', 'dismissed') "
                     "AND coalesce(finished, updated) < $1::bigint AND id NOT IN (SELECT job_id "
                     "FROM deliveries WHERE state = 'pending') RETURNING id",
    [W_RETAIN_SIZE] = "DELETE FROM jobs WHERE seq IN (SELECT seq FROM (SELECT seq, sum("
                      "coalesce(length(result), 0) + coalesce(length(fail_code), 0) + "
                      "coalesce(length(fail_info), 0)) OVER (ORDER BY "
                      "coalesce(finished, updated) DESC, seq DESC) AS kept FROM jobs WHERE "
                      "status IN ('successful', 'failed', 'dismissed')) k WHERE kept > "
                      "$1::bigint) AND id NOT IN (SELECT job_id FROM deliveries WHERE state = "
                      "'pending') RETURNING id",
    [W_RETAIN_SUBS] = "DELETE FROM subscribers WHERE job_id NOT IN (SELECT id FROM jobs)",
    [W_RETAIN_DELIVERIES] = "DELETE FROM deliveries WHERE state != 'pending' AND job_id NOT IN "
                            "(SELECT id FROM jobs)",
    /* case claims (schema/006_case_claims.sql). Open: job seq $1, cases $2, job token $3; the
     * job row is share-locked so a dismissal or a reaper cannot slip between check and insert */
    [W_CASES_OPEN] = "WITH i AS (INSERT INTO case_claims (seq, idx) SELECT $1::bigint, g FROM "
                     "generate_series(0, $2::bigint - 1) g WHERE EXISTS (SELECT 1 FROM jobs "
                     "WHERE seq = $1::bigint AND status = 'running' AND attempts = $3::bigint "
                     "FOR SHARE) AND NOT EXISTS (SELECT 1 FROM job_cases c WHERE c.seq = "
                     "$1::bigint AND c.idx = g) ON CONFLICT DO NOTHING RETURNING idx) SELECT "
                     "count(*), CASE WHEN count(*) > 0 THEN pg_notify('hsusim_jobs', '') END, "
                     "(SELECT count(*) FROM jobs WHERE seq = $1::bigint AND status = 'running' "
                     "AND attempts = $3::bigint) FROM i",
    /* lease ms $1 (by the database's clock), at most $2 cases: the oldest running jobs'
     * lowest queued cases (candidates locked in a MATERIALIZED CTE, as W_CLAIM_MANY) */
    [W_CASE_CLAIM] = "WITH k AS MATERIALIZED (SELECT k.seq, k.idx FROM case_claims k JOIN jobs j "
                     "ON j.seq = k.seq WHERE k.state = 0 AND j.status = 'running' ORDER BY k.seq, "
                     "k.idx LIMIT $2 FOR UPDATE OF k SKIP LOCKED), c AS (UPDATE case_claims u SET "
                     "state = 1, token = u.token + 1, attempts = u.attempts + 1, leased_until = "
                     DB_NOW_MS " + $1::bigint FROM k WHERE u.seq = k.seq AND u.idx = k.idx AND "
                     "u.state = 0 RETURNING u.seq, u.idx, u.token) SELECT c.seq, c.idx, c.token, "
                     "j.id, j.process, j.inputs, coalesce(j.started, 0) FROM c JOIN jobs j ON "
                     "j.seq = c.seq ORDER BY c.seq, c.idx",
    /* finished cases $1 (a JSON array of {"s": seq, "i": idx, "t": token, "p": part}; the
     * json type keeps each part's text as sent), now $2: each row goes and its part lands in
     * one statement, fenced by its own token, the job row share-locked as in W_CASE_PUT;
     * returns the cases stored. One NOTIFY, only when no other case of the job is open (its
     * owner merges; a case end frees nothing claimable): two last cases ending at once may
     * both miss it, and the owner's next look (SWEEP_LOOK) finds them. */
    [W_CASE_DONE] = "WITH v AS (SELECT (e->>'s')::bigint AS seq, (e->>'i')::bigint AS idx, (e->>"
                    "'t')::bigint AS token, (e->'p')::text AS part FROM json_array_elements("
                    "$1::json) e), d AS (DELETE FROM case_claims k USING v WHERE k.seq = v.seq "
                    "AND k.idx = v.idx AND k.token = v.token AND k.state = 1 AND EXISTS (SELECT 1 "
                    "FROM jobs j WHERE j.seq = v.seq AND j.status IN ('accepted', 'running') FOR "
                    "SHARE) RETURNING k.seq, k.idx, v.part), i AS (INSERT INTO job_cases (seq, "
                    "idx, part, finished) SELECT seq, idx, part, $2::bigint FROM d ON CONFLICT "
                    "(seq, idx) DO UPDATE SET part = EXCLUDED.part, finished = EXCLUDED.finished "
                    "RETURNING seq, idx), n AS (SELECT pg_notify('hsusim_jobs', '') FROM (SELECT "
                    "DISTINCT seq FROM d) s WHERE NOT EXISTS (SELECT 1 FROM case_claims o WHERE "
                    "o.seq = s.seq AND o.state IN (0, 1) AND NOT EXISTS (SELECT 1 FROM d WHERE "
                    "d.seq = o.seq AND d.idx = o.idx))) SELECT seq, idx, (SELECT count(*) FROM n) "
                    "FROM i",
    [W_CASE_FAILED] = "WITH u AS (UPDATE case_claims SET state = 3, leased_until = NULL, "
                      "fail_code = $4::text, fail_info = $5::text, message = $6::text WHERE seq = "
                      "$1::bigint AND idx = "
                      "$2::bigint AND token = $3::bigint AND state = 1 RETURNING seq) SELECT "
                      "count(*), CASE WHEN count(*) > 0 THEN pg_notify('hsusim_jobs', '') END "
                      "FROM u",
    [W_CASE_BEAT] = "UPDATE case_claims SET leased_until = " DB_NOW_MS " + $4::bigint WHERE seq "
                    "= $1::bigint AND idx = $2::bigint AND token = $3::bigint AND state = 1",
    [W_CASE_RELEASE] = "WITH u AS (UPDATE case_claims SET state = 0, attempts = greatest("
                       "attempts - 1, 0), leased_until = NULL WHERE seq = $1::bigint AND idx = "
                       "$2::bigint AND token = $3::bigint AND state = 1 RETURNING seq) SELECT "
                       "count(*), CASE WHEN count(*) > 0 THEN pg_notify('hsusim_jobs', '') END "
                       "FROM u",
    /* max attempts $1; expiry by the database's clock */
    [W_CASE_REAP] = "WITH u AS (UPDATE case_claims SET state = CASE WHEN attempts >= $1::bigint "
                    "THEN 2 ELSE 0 END, leased_until = NULL WHERE state = 1 AND leased_until < "
                    DB_NOW_MS " RETURNING state) SELECT count(*) FILTER (WHERE state = 0), "
                    "count(*) FILTER (WHERE state = 2), CASE WHEN count(*) > 0 THEN "
                    "pg_notify('hsusim_jobs', '') END FROM u",
    /* job seq $1, job token $2: one statement, one snapshot */
    [Q_CASES_STATE] = "SELECT (SELECT count(*) FROM jobs WHERE seq = $1::bigint AND status = "
                      "'running' AND attempts = $2::bigint), (SELECT count(*) FROM job_cases "
                      "WHERE seq = $1::bigint), (SELECT count(*) FROM case_claims WHERE seq = "
                      "$1::bigint AND state IN (0, 1)), b.idx, b.state, b.attempts, b.fail_info, "
                      "b.message, (SELECT count(*) FROM case_claims WHERE seq = $1::bigint AND "
                      "state = 0), b.fail_code FROM (SELECT 1) one LEFT JOIN LATERAL (SELECT idx, "
                      "state, attempts, fail_info, message, fail_code FROM case_claims WHERE seq "
                      "= $1::bigint AND "
                      "state IN (2, 3) ORDER BY idx LIMIT 1) b ON true",
    /* as store.c's: queued jobs, queued cases of running jobs, units of the queued jobs */
    [Q_CLAIMABLE] = "SELECT count(*), (SELECT count(*) FROM case_claims k JOIN jobs j ON j.seq = "
                    "k.seq WHERE k.state = 0 AND j.status = 'running'), coalesce(sum(units), 0) "
                    "FROM jobs WHERE status = 'accepted'",
};

/* ---- connections */

struct pgc {
  PGconn *c;
  unsigned char prepared[Q_COUNT];
  struct pgc *next;
};

struct pg {
  struct store base; /* first: what store_dispatch.c sees (base.be = this struct) */
  char *uri;
  pthread_mutex_t plock;          /* guards pool[] */
  struct pgc *pool[2];            /* idle connections: [0] relaxed, [1] durable */
  atomic_llong next_try;          /* ms (monotonic): no connection attempt before this */
  atomic_int backoff;             /* ms of the next wait after a failed connection attempt */
  pthread_mutex_t llock;          /* guards listen */
  PGconn *listen;                 /* LISTEN hsusim_jobs (store_wait_work) */
};

static int64_t mono_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

static int64_t wall_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

static int pg_err(struct sim_err *err, PGconn *c, const char *what)
{
  const char *m = c ? PQerrorMessage(c) : "no connection";
  size_t n = strlen(m);
  while (n && (m[n - 1] == '\n' || m[n - 1] == ' '))
    n--;
  return sim_err_set(err, SIM_E_INTERNAL, NULL, "database: %s: %.*s", what, (int)n, m);
}

static void noop_notice(void *arg, const char *msg)
{
  (void)arg;
  (void)msg;
}

/* A new connection (keepalives and a TCP user timeout, so a cut link shows as an error within
 * ~10 s rather than a hang), or NULL. */
static PGconn *pg_connect(struct pg *pg, int durable, struct sim_err *err)
{
  if (mono_ms() < atomic_load(&pg->next_try)) {
    sim_err_set(err, SIM_E_INTERNAL, NULL, "database unreachable (retrying with backoff)");
    return NULL;
  }
  const char *keys[] = {"dbname", "connect_timeout", "keepalives", "keepalives_idle",
                        "keepalives_interval", "keepalives_count", "tcp_user_timeout",
                        "options", "application_name", NULL};
  const char *vals[] = {pg->uri, "5", "1", "5", "2", "3", "10000",
                        durable ? "" : "-c synchronous_commit=off", "hsusimd", NULL};
  PGconn *c = PQconnectdbParams(keys, vals, 1);
  if (!c || PQstatus(c) != CONNECTION_OK) {
    pg_err(err, c, "connect");
    PQfinish(c);
    int b = atomic_load(&pg->backoff);
    atomic_store(&pg->next_try, mono_ms() + b);
    atomic_store(&pg->backoff, b < 1000 ? 2 * b : 2000);
    return NULL;
  }
  atomic_store(&pg->backoff, 50);
  /* notices (e.g. "relation already exists, skipping") are not errors: not on stderr */
  PQsetNoticeProcessor(c, noop_notice, NULL);
  return c;
}

static struct pgc *conn_get(struct pg *pg, int durable, struct sim_err *err)
{
  pthread_mutex_lock(&pg->plock);
  struct pgc *c = pg->pool[durable];
  if (c)
    pg->pool[durable] = c->next;
  pthread_mutex_unlock(&pg->plock);
  if (c)
    return c;
  c = calloc(1, sizeof *c);
  if (!c) {
    sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
    return NULL;
  }
  c->c = pg_connect(pg, durable, err);
  if (!c->c) {
    free(c);
    return NULL;
  }
  return c;
}

/* Returns c to its pool, or closes it when broken (the next call opens a new one). A broken
 * connection usually means the server restarted or the link dropped: the idle ones are as
 * dead, so they are closed too, and only this one call fails rather than one per connection. */
static void conn_put(struct pg *pg, struct pgc *c, int durable)
{
  if (!c)
    return;
  if (PQstatus(c->c) != CONNECTION_OK || PQtransactionStatus(c->c) != PQTRANS_IDLE) {
    int broken = PQstatus(c->c) != CONNECTION_OK;
    PQfinish(c->c);
    free(c);
    struct pgc *idle[2] = {NULL, NULL};
    if (broken) {
      pthread_mutex_lock(&pg->plock);
      idle[0] = pg->pool[0];
      idle[1] = pg->pool[1];
      pg->pool[0] = pg->pool[1] = NULL;
      pthread_mutex_unlock(&pg->plock);
    }
    for (int k = 0; k < 2; k++)
      while (idle[k]) {
        struct pgc *x = idle[k];
        idle[k] = x->next;
        PQfinish(x->c);
        free(x);
      }
    return;
  }
  pthread_mutex_lock(&pg->plock);
  c->next = pg->pool[durable];
  pg->pool[durable] = c;
  pthread_mutex_unlock(&pg->plock);
}

/* Parameters of one statement: text values (NULL = SQL NULL) or one binary bytea. */
#define PRM_MAX 10
struct prm {
  int n;
  const char *v[PRM_MAX];
  int len[PRM_MAX], fmt[PRM_MAX];
  char buf[PRM_MAX][24];
};

static void p_i(struct prm *p, int64_t x)
{
  snprintf(p->buf[p->n], sizeof p->buf[0], "%lld", (long long)x);
  p->v[p->n] = p->buf[p->n];
  p->n++;
}

static void p_s(struct prm *p, const char *s)
{
  p->v[p->n++] = s;
}

static void p_b(struct prm *p, const void *b, size_t n)
{
  p->v[p->n] = b;
  p->len[p->n] = (int)n;
  p->fmt[p->n] = 1;
  p->n++;
}

/* Runs statement q on c. Returns the result (PQclear it) or NULL with err filled. */
static PGresult *run(struct pgc *c, int q, const struct prm *p, struct sim_err *err)
{
  if (!c->prepared[q]) {
    char name[16];
    snprintf(name, sizeof name, "q%d", q);
    PGresult *r = PQprepare(c->c, name, sql_text[q], 0, NULL);
    int ok = PQresultStatus(r) == PGRES_COMMAND_OK;
    if (!ok)
      pg_err(err, c->c, "prepare");
    PQclear(r);
    if (!ok)
      return NULL;
    c->prepared[q] = 1;
  }
  char name[16];
  snprintf(name, sizeof name, "q%d", q);
  static const struct prm none = {0};
  if (!p)
    p = &none;
  PGresult *r = PQexecPrepared(c->c, name, p->n, p->v, p->len, p->fmt, 0);
  ExecStatusType s = PQresultStatus(r);
  if (s != PGRES_TUPLES_OK && s != PGRES_COMMAND_OK) {
    pg_err(err, c->c, "statement");
    PQclear(r);
    return NULL;
  }
  return r;
}

/* A one-off command (BEGIN, COMMIT, ...): 0 or -1. */
static int cmd(struct pgc *c, const char *sql, struct sim_err *err)
{
  PGresult *r = PQexec(c->c, sql);
  int ok = PQresultStatus(r) == PGRES_COMMAND_OK || PQresultStatus(r) == PGRES_TUPLES_OK;
  if (!ok)
    pg_err(err, c->c, sql);
  PQclear(r);
  return ok ? 0 : -1;
}

/* Runs q on a connection borrowed for it (durable or relaxed pool): the result (PQclear it), or
 * NULL with err filled. */
static PGresult *run_once(struct pg *pg, int durable, int q, const struct prm *p,
                          struct sim_err *err)
{
  struct pgc *c = conn_get(pg, durable, err);
  if (!c)
    return NULL;
  PGresult *r = run(c, q, p, err);
  conn_put(pg, c, durable);
  return r;
}

/* Runs q in its own (autocommit) transaction; returns the rows changed or -1. */
static int exec1(struct pg *pg, int durable, int q, const struct prm *p, struct sim_err *err)
{
  PGresult *r = run_once(pg, durable, q, p, err);
  if (!r)
    return -1;
  const char *t = PQcmdTuples(r);
  int n = t && *t ? atoi(t) : PQntuples(r);
  PQclear(r);
  return n;
}

static int fenced(int changes)
{
  return changes < 0 ? STORE_ERR : changes > 0 ? STORE_OK : STORE_REFUSED;
}

static int64_t col_i(const PGresult *r, int row, int col)
{
  return PQgetisnull(r, row, col) ? 0 : strtoll(PQgetvalue(r, row, col), NULL, 10);
}

static char *col_dup(const PGresult *r, int row, int col)
{
  return PQgetisnull(r, row, col) ? NULL : strdup(PQgetvalue(r, row, col));
}

static void col_copy(char *dst, size_t n, const PGresult *r, int row, int col)
{
  snprintf(dst, n, "%s", PQgetisnull(r, row, col) ? "" : PQgetvalue(r, row, col));
}

/* ---- open / close / health */

static const struct store_ops pg_ops;
static void pg_close(struct store *base);

static int migrate(struct pgc *c, struct sim_err *err)
{
  if (cmd(c, "BEGIN", err) != 0)
    return -1;
  char lock[80];
  snprintf(lock, sizeof lock, "SELECT pg_advisory_xact_lock(%lld)", (long long)PG_MIGRATE_LOCK);
  int have = -1;
  if (cmd(c, lock, err) == 0 &&
      cmd(c, "CREATE TABLE IF NOT EXISTS hsusim_schema (version BIGINT NOT NULL)", err) == 0) {
    PGresult *r = PQexec(c->c, "SELECT version FROM hsusim_schema");
    if (PQresultStatus(r) == PGRES_TUPLES_OK)
      have = PQntuples(r) ? (int)col_i(r, 0, 0) : 0;
    else
      pg_err(err, c->c, "schema version");
    PQclear(r);
    if (have == 0 && cmd(c, "INSERT INTO hsusim_schema SELECT 0 WHERE NOT EXISTS "
                            "(SELECT 1 FROM hsusim_schema)", err) != 0)
      have = -1;
  }
  for (int i = 0; have >= 0 && i < store_migration_count; i++) {
    const struct store_migration *m = &store_migrations[i];
    if (m->version <= have)
      continue;
    char *sql = pg_translate(m->name, m->sql, err);
    if (!sql) {
      have = -1;
      break;
    }
    PGresult *r = PQexec(c->c, sql);
    if (PQresultStatus(r) != PGRES_COMMAND_OK && PQresultStatus(r) != PGRES_TUPLES_OK) {
      pg_err(err, c->c, m->name);
      have = -1;
    }
    PQclear(r);
    free(sql);
  }
  if (have < 0) {
    cmd(c, "ROLLBACK", NULL);
    return -1;
  }
  return cmd(c, "COMMIT", err);
}

int store_pg_open(struct store **out, const char *uri, int sync_full, struct sim_err *err)
{
  (void)sync_full; /* durability of commits is the server's synchronous_commit */
  *out = NULL;
  struct pg *pg = store_backend_new(sizeof *pg, &pg_ops);
  if (!pg)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  pg->uri = strdup(uri);
  atomic_store(&pg->backoff, 50);
  pthread_mutex_init(&pg->plock, NULL);
  pthread_mutex_init(&pg->llock, NULL);
  struct pgc *c = pg->uri ? conn_get(pg, 1, err) : NULL;
  if (!c)
    goto fail;
  int rc = migrate(c, err);
  conn_put(pg, c, 1);
  if (rc != 0)
    goto fail;
  *out = &pg->base;
  return STORE_OK;
fail:
  pg_close(&pg->base);
  return STORE_ERR;
}

static void pg_close(struct store *base)
{
  struct pg *pg = base->be;
  for (int k = 0; k < 2; k++)
    while (pg->pool[k]) {
      struct pgc *c = pg->pool[k];
      pg->pool[k] = c->next;
      PQfinish(c->c);
      free(c);
    }
  PQfinish(pg->listen);
  pthread_mutex_destroy(&pg->plock);
  pthread_mutex_destroy(&pg->llock);
  free(pg->uri);
  free(pg);
}

/* A WAL checkpoint is PostgreSQL's own business (checkpointer, max_wal_size): nothing to do. */
static int pg_checkpoint(struct store *base, int truncate)
{
  (void)base;
  (void)truncate;
  return STORE_OK;
}

static int pg_ping(struct store *base)
{
  struct pg *pg = base->be;
  return exec1(pg, 0, Q_PING, NULL, NULL) == 1 ? STORE_OK : STORE_ERR;
}

/* Writable: the server accepts writes (not a standby in recovery, not read-only). */
static int pg_writable(struct store *base)
{
  struct pg *pg = base->be;
  struct pgc *c = conn_get(pg, 0, NULL);
  if (!c)
    return STORE_ERR;
  PGresult *r = PQexec(c->c, "SELECT (NOT pg_is_in_recovery() AND "
                             "current_setting('transaction_read_only') = 'off')::int");
  int rc = PQresultStatus(r) != PGRES_TUPLES_OK || PQntuples(r) != 1 ? STORE_ERR
           : col_i(r, 0, 0) == 1                                     ? STORE_OK
                                                                     : STORE_BUSY;
  PQclear(r);
  conn_put(pg, c, 0);
  return rc;
}

static int pg_schema_version(struct store *base, int *version)
{
  struct pg *pg = base->be;
  struct pgc *c = conn_get(pg, 0, NULL);
  if (!c)
    return STORE_ERR;
  PGresult *r = PQexec(c->c, "SELECT version FROM hsusim_schema");
  int ok = PQresultStatus(r) == PGRES_TUPLES_OK && PQntuples(r) == 1;
  if (ok)
    *version = (int)col_i(r, 0, 0);
  PQclear(r);
  conn_put(pg, c, 0);
  return ok ? STORE_OK : STORE_ERR;
}

/* Runs reap statement q (W_REAP or W_RECOVER: now $1, max attempts $2). */
static int reap_run(struct pg *pg, int q, int64_t now, int max_attempts, int *requeued,
                    int *failed, struct sim_err *err)
{
  *requeued = *failed = 0;
  struct prm p = {0};
  p_i(&p, now);
  p_i(&p, max_attempts);
  PGresult *r = run_once(pg, 1, q, &p, err);
  if (!r)
    return STORE_ERR;
  *failed = (int)col_i(r, 0, 0);
  *requeued = (int)col_i(r, 0, 1);
  PQclear(r);
  return STORE_OK;
}

static int pg_recover(struct store *base, int max_attempts, int *requeued, int *failed,
                      struct sim_err *err)
{
  return reap_run(base->be, W_RECOVER, wall_ms(), max_attempts, requeued, failed, err);
}

static int pg_reap(struct store *base, int64_t now, int max_attempts, int *requeued, int *failed,
                   struct sim_err *err)
{
  return reap_run(base->be, W_REAP, now, max_attempts, requeued, failed, err);
}

static int pg_job_heartbeat(struct store *base, int64_t seq, int64_t token, int64_t now,
                            struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, seq);
  p_i(&p, token);
  p_i(&p, base->lease_ms); /* the end is the database's clock plus the lease (W_HEARTBEAT) */
  (void)now;
  return fenced(exec1(base->be, 0, W_HEARTBEAT, &p, err));
}

/* Waits up to timeout_ms for a NOTIFY on hsusim_jobs: STORE_OK notified, STORE_NOT_FOUND timed
 * out, STORE_ERR no listening connection (the caller polls; a new one is tried on the next
 * call, with the backoff). */
static int pg_wait_work(struct store *base, int timeout_ms)
{
  struct pg *pg = base->be;
  pthread_mutex_lock(&pg->llock);
  if (pg->listen && PQstatus(pg->listen) != CONNECTION_OK) {
    PQfinish(pg->listen);
    pg->listen = NULL;
  }
  if (!pg->listen) {
    pg->listen = pg_connect(pg, 0, NULL);
    if (pg->listen) {
      PGresult *r = PQexec(pg->listen, "LISTEN hsusim_jobs");
      if (PQresultStatus(r) != PGRES_COMMAND_OK) {
        PQfinish(pg->listen);
        pg->listen = NULL;
      }
      PQclear(r);
    }
  }
  PGconn *c = pg->listen;
  int got = -1; /* -1 no connection, 0 nothing, 1 notified */
  if (c) {
    got = 0;
    PQconsumeInput(c);
    PGnotify *n;
    while ((n = PQnotifies(c))) {
      got = 1;
      PQfreemem(n);
    }
    if (!got) {
      int fd = PQsocket(c);
      fd_set fds;
      FD_ZERO(&fds);
      if (fd >= 0 && fd < FD_SETSIZE) {
        FD_SET(fd, &fds);
        struct timeval tv = {timeout_ms / 1000, (timeout_ms % 1000) * 1000};
        if (select(fd + 1, &fds, NULL, NULL, &tv) > 0 && PQconsumeInput(c))
          while ((n = PQnotifies(c))) {
            got = 1;
            PQfreemem(n);
          }
      }
      if (PQstatus(c) != CONNECTION_OK)
        got = -1;
    }
  }
  pthread_mutex_unlock(&pg->llock);
  return got < 0 ? STORE_ERR : got ? STORE_OK : STORE_NOT_FOUND;
}

/* ---- jobs */

static void job_from_row(const PGresult *r, int i, struct store_job *j)
{
  memset(j, 0, sizeof *j);
  j->seq = col_i(r, i, 0);
  col_copy(j->id, sizeof j->id, r, i, 1);
  col_copy(j->process, sizeof j->process, r, i, 2);
  j->status = store_status_parse(PQgetvalue(r, i, 3));
  j->created = col_i(r, i, 4);
  j->started = col_i(r, i, 5);
  j->finished = col_i(r, i, 6);
  j->updated = col_i(r, i, 7);
  j->progress = (int)col_i(r, i, 8);
  j->attempts = (int)col_i(r, i, 9);
  j->priority = (int)col_i(r, i, 10);
  j->message = col_dup(r, i, 11);
  j->tags = col_dup(r, i, 12);
  col_copy(j->etag, sizeof j->etag, r, i, 13);
}

/* Inserts one job, its tags and its subscription inside c's open transaction. */
static int insert_one(struct pgc *c, const struct store_insert *in, struct sim_err *err)
{
  struct prm p = {0};
  p_s(&p, in->id);
  p_s(&p, in->process);
  p_s(&p, in->inputs);
  p_s(&p, in->tags_text ? in->tags_text : "[]");
  p_i(&p, in->priority);
  p_i(&p, in->now);
  p_i(&p, in->units); /* >= 1 (store_dispatch.c) */
  PGresult *r = run(c, W_JOB_INSERT, &p, err);
  if (!r)
    return -1;
  int64_t seq = col_i(r, 0, 0);
  PQclear(r);
  size_t i;
  json_t *t;
  json_array_foreach(in->tags, i, t)
  {
    struct prm q = {0};
    p_s(&q, json_string_value(t));
    p_i(&q, seq);
    if (!(r = run(c, W_TAG_INSERT, &q, err)))
      return -1;
    PQclear(r);
  }
  if (in->sub_success || in->sub_progress || in->sub_failed) {
    struct prm q = {0};
    p_s(&q, in->id);
    p_s(&q, in->sub_success);
    p_s(&q, in->sub_progress);
    p_s(&q, in->sub_failed);
    if (!(r = run(c, W_SUB_INSERT, &q, err)))
      return -1;
    PQclear(r);
  }
  return 0;
}

/* Runs read statement q and hands back its rows (PQclear them), or NULL with err filled. */
static PGresult *read_q(struct pg *pg, int q, const struct prm *p, struct sim_err *err)
{
  return run_once(pg, 0, q, p, err);
}

/* Runs q (run_once) for at most one row: STORE_OK with it in *r (PQclear it), STORE_NOT_FOUND
 * (no row, *r NULL), STORE_ERR (err filled, *r NULL). */
static int run_row(struct pg *pg, int durable, int q, const struct prm *p, PGresult **r,
                   struct sim_err *err)
{
  *r = run_once(pg, durable, q, p, err);
  if (!*r)
    return STORE_ERR;
  if (PQntuples(*r) == 1)
    return STORE_OK;
  PQclear(*r);
  *r = NULL;
  return STORE_NOT_FOUND;
}

/* run_row of read statement q with id as $1. */
static int read_id(struct pg *pg, int q, const char *id, PGresult **r, struct sim_err *err)
{
  struct prm p = {0};
  p_s(&p, id);
  return run_row(pg, 0, q, &p, r, err);
}

/* Read statement q with the integer v as $1 (read_q). */
static PGresult *read_int(struct pg *pg, int q, int64_t v, struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, v);
  return read_q(pg, q, &p, err);
}

/* Whether the job in is stored already with the same process and inputs: an insert whose COMMIT
 * landed but whose reply was lost (the link broke after it) is retried and hits the unique id;
 * that retry has succeeded, not failed (the job, its tags and its subscription were committed
 * in the one transaction). jobIDs are the server's UUIDs, so the same id with the same inputs is
 * this submission, never another one. */
static int insert_landed(struct pg *pg, const struct store_insert *in)
{
  PGresult *r;
  if (read_id(pg, Q_INPUTS_GET, in->id, &r, NULL) != STORE_OK)
    return 0;
  int same = !PQgetisnull(r, 0, 0) && !PQgetisnull(r, 0, 1) &&
             !strcmp(PQgetvalue(r, 0, 0), in->process) && !strcmp(PQgetvalue(r, 0, 1), in->inputs);
  PQclear(r);
  return same;
}

/* A durable connection in a transaction just begun, or NULL with err filled. */
static struct pgc *tx_begin(struct pg *pg, struct sim_err *err)
{
  struct pgc *c = conn_get(pg, 1, err);
  if (c && cmd(c, "BEGIN", err) != 0) {
    conn_put(pg, c, 1);
    return NULL;
  }
  return c;
}

/* Ends tx_begin's transaction: COMMIT when ok, else ROLLBACK (when the connection still holds
 * the transaction); c goes back to its pool. 1 committed, 0 not. */
static int tx_end(struct pg *pg, struct pgc *c, int ok, struct sim_err *err)
{
  ok = ok && cmd(c, "COMMIT", err) == 0;
  if (!ok && PQstatus(c->c) == CONNECTION_OK && PQtransactionStatus(c->c) != PQTRANS_IDLE)
    cmd(c, "ROLLBACK", NULL);
  conn_put(pg, c, 1);
  return ok;
}

/* One transaction of inserts (n of them from in, linked by next): 0 committed, -1 rolled back. */
static int pg_insert_batch(struct store *base, struct store_insert *in, int n,
                           struct sim_err *err)
{
  struct pg *pg = base->be;
  const struct store_insert *first = in;
  struct pgc *c = tx_begin(pg, err);
  int ok = c != NULL;
  for (int k = 0; ok && in && k < n; k++, in = in->next) {
    ok = insert_one(c, in, err) == 0;
  }
  /* one notification per transaction, delivered at the commit */
  ok = ok && cmd(c, "SELECT pg_notify('hsusim_jobs', '')", err) == 0;
  if (c)
    ok = tx_end(pg, c, ok, err);
  if (!ok && n == 1 && insert_landed(pg, first)) {
    memset(err, 0, sizeof *err);
    return STORE_OK; /* committed by an earlier try whose reply was lost */
  }
  return ok ? STORE_OK : STORE_ERR;
}

static int pg_job_get(struct store *base, const char *id, struct store_job *out,
                      struct sim_err *err)
{
  PGresult *r;
  int rc = read_id(base->be, Q_JOB_GET, id, &r, err);
  if (rc == STORE_OK)
    job_from_row(r, 0, out);
  PQclear(r);
  return rc;
}

/* The job list filter's parameters $1..$7 (status and process JSON texts kept in js). */
static int filter_prm(struct prm *p, const struct store_job_filter *f, char **js)
{
  if (store_filter_json(f, js) != 0)
    return -1;
  p->n = 0;
  p_s(p, js[0]);
  p_s(p, js[1]);
  p_s(p, f->tag);
  p_i(p, f->has_created_min ? f->created_min : INT64_MIN);
  p_i(p, f->has_created_max ? f->created_max : INT64_MAX);
  if (f->has_min_duration || f->has_max_duration) {
    p_i(p, f->has_min_duration ? f->min_duration : 0);
    p_i(p, f->has_max_duration ? f->max_duration : INT64_MAX);
  } else {
    p_s(p, NULL);
    p_s(p, NULL);
  }
  return 0;
}

static int query_int(struct pgc *c, int q, struct prm *p, int64_t v, int64_t *out,
                     struct sim_err *err)
{
  p->n = 7;
  if (q != Q_JOBQ_COUNT)
    p_i(p, v);
  PGresult *r = run(c, q, p, err);
  if (!r)
    return -1;
  *out = col_i(r, 0, 0);
  PQclear(r);
  return 0;
}

static int pg_job_query(struct store *base, const struct store_job_filter *f, store_job_fn fn,
                        void *ud, int64_t *matched, int *older, int *newer, int64_t *first,
                        int64_t *last, struct sim_err *err)
{
  struct pg *pg = base->be;
  *matched = 0;
  *older = *newer = 0;
  *first = *last = 0;
  char *js[2] = {NULL, NULL};
  struct prm p = {0};
  if (filter_prm(&p, f, js) != 0) {
    free(js[0]);
    free(js[1]);
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  }
  struct pgc *c = conn_get(pg, 0, err);
  if (!c) {
    free(js[0]);
    free(js[1]);
    return STORE_ERR;
  }
  int rc = STORE_ERR;
  PGresult *rows = NULL;
  /* one snapshot: the page, the count and the neighbours agree */
  if (cmd(c, "BEGIN ISOLATION LEVEL REPEATABLE READ READ ONLY", err) != 0)
    goto out;
  int asc = f->after > 0 && f->before <= 0;
  p_i(&p, asc ? f->after : (f->before > 0 ? f->before : INT64_MAX));
  p_i(&p, f->limit);
  rows = run(c, asc ? Q_JOBQ_ASC : Q_JOBQ_DESC, &p, err);
  if (!rows)
    goto end;
  int n = PQntuples(rows);
  if (query_int(c, Q_JOBQ_COUNT, &p, 0, matched, err) != 0)
    goto end;
  int64_t e = 0;
  if (n > 0) {
    int64_t a = col_i(rows, 0, 0), b = col_i(rows, n - 1, 0);
    *first = asc ? b : a;
    *last = asc ? a : b;
    if (query_int(c, Q_JOBQ_OLDER, &p, *last, &e, err) != 0)
      goto end;
    *older = e != 0;
    if (query_int(c, Q_JOBQ_NEWER, &p, *first, &e, err) != 0)
      goto end;
    *newer = e != 0;
  } else if (f->before > 0) {
    if (query_int(c, Q_JOBQ_NEWER, &p, f->before - 1, &e, err) != 0)
      goto end;
    *newer = e != 0;
  } else if (f->after > 0) {
    if (query_int(c, Q_JOBQ_OLDER, &p, f->after + 1, &e, err) != 0)
      goto end;
    *older = e != 0;
  }
  rc = STORE_OK;
end:
  cmd(c, rc == 0 ? "COMMIT" : "ROLLBACK", NULL);
  if (rc == 0) {
    int nr = PQntuples(rows);
    for (int k = 0; k < nr; k++) { /* newest first */
      struct store_job j;
      job_from_row(rows, asc ? nr - 1 - k : k, &j);
      if (rc == 0 && fn(ud, &j) != 0)
        rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
      store_job_clear(&j);
    }
  }
out:
  PQclear(rows);
  conn_put(pg, c, 0);
  free(js[0]);
  free(js[1]);
  return rc;
}

static int pg_job_claim(struct store *base, int64_t now, struct store_claim *out, int max,
                        int *n, struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, now);
  p_i(&p, base->lease_ms);
  p_i(&p, max);
  PGresult *r = run_once(base->be, 1, W_CLAIM, &p, err);
  if (!r)
    return STORE_ERR;
  int rows = PQntuples(r), rc = rows > 0 ? STORE_OK : STORE_NOT_FOUND;
  for (int i = 0; i < rows && i < max; i++) {
    struct store_claim *o = &out[i];
    memset(o, 0, sizeof *o);
    o->seq = col_i(r, i, 0);
    col_copy(o->id, sizeof o->id, r, i, 1);
    col_copy(o->process, sizeof o->process, r, i, 2);
    o->inputs = col_dup(r, i, 3);
    o->attempts = (int)col_i(r, i, 4);
    o->token = o->attempts;
    o->units = col_i(r, i, 5);
    if (!o->inputs) { /* the rest of the claims stand: their leases expire, the reaper
                       * re-queues them */
      rc = *n > 0 ? STORE_OK : sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
      break;
    }
    *n = i + 1;
  }
  PQclear(r);
  return rc;
}

static int pg_job_progress(struct store *base, int64_t seq, int64_t token, int percent,
                           int64_t now)
{
  struct prm p = {0};
  p_i(&p, seq);
  p_i(&p, percent);
  p_i(&p, now);
  p_i(&p, token);
  return exec1(base->be, 0, W_PROGRESS, &p, NULL) < 0 ? STORE_ERR : STORE_OK;
}

static int64_t exec_count(struct pg *pg, int durable, int q, const struct prm *p, int col,
                          int64_t *second, struct sim_err *err);

/* W_SUCCEED's (o->gz set) or W_FAIL's parameters for outcome o. */
static void outcome_prm(struct prm *p, const struct store_outcome *o)
{
  p_i(p, o->seq);
  p_i(p, o->now);
  if (o->gz) {
    p_b(p, o->gz, o->gz_len);
    p_i(p, (int64_t)o->raw_len);
    p_s(p, o->etag);
  } else {
    p_s(p, o->fail_code);
    p_s(p, o->message);
  }
  p_i(p, o->token);
  if (!o->gz)
    p_s(p, o->fail_info); /* $6 */
}

/* One outcome in its own (autocommit, durable) statement. */
static int outcome_one(struct store *base, const struct store_outcome *o, struct sim_err *err)
{
  struct prm p = {0};
  outcome_prm(&p, o);
  int64_t n = exec_count(base->be, 1, o->gz ? W_SUCCEED : W_FAIL, &p, 0, NULL, err);
  return n < 0 ? STORE_ERR : n > 0 ? STORE_OK : STORE_REFUSED;
}

static int pg_job_succeed(struct store *base, int64_t seq, int64_t token, const void *gz,
                          size_t gz_len, size_t raw_len, const char *etag, int64_t now,
                          struct sim_err *err)
{
  const struct store_outcome o = {.seq = seq, .token = token, .now = now, .gz = gz,
                                  .gz_len = gz_len, .raw_len = raw_len, .etag = etag};
  return outcome_one(base, &o, err);
}

static int pg_job_fail(struct store *base, int64_t seq, int64_t token, const char *code,
                       const char *info, const char *message, int64_t now, struct sim_err *err)
{
  const struct store_outcome o = {.seq = seq, .token = token, .now = now, .fail_code = code,
                                  .fail_info = info, .message = message};
  return outcome_one(base, &o, err);
}

/* n outcomes in one transaction: one durable commit (the cost a job's outcome is made of on a
 * loaded server) instead of n. */
static int pg_job_outcomes(struct store *base, struct store_outcome *o, int n,
                           struct sim_err *err)
{
  struct pg *pg = base->be;
  struct pgc *c = tx_begin(pg, err);
  int ok = c != NULL;
  for (int i = 0; ok && i < n; i++) {
    struct prm p = {0};
    outcome_prm(&p, &o[i]);
    PGresult *r = run(c, o[i].gz ? W_SUCCEED : W_FAIL, &p, err);
    ok = r && PQntuples(r) == 1;
    if (ok)
      o[i].rc = col_i(r, 0, 0) > 0 ? STORE_OK : STORE_REFUSED;
    PQclear(r);
  }
  if (c)
    ok = tx_end(pg, c, ok, err);
  if (!ok)
    for (int i = 0; i < n; i++)
      o[i].rc = STORE_ERR;
  return ok ? STORE_OK : STORE_ERR;
}

static int pg_job_requeue(struct store *base, int64_t seq, int64_t token, int64_t now,
                          struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, seq);
  p_i(&p, now);
  p_i(&p, token);
  return fenced(exec1(base->be, 1, W_REQUEUE, &p, err));
}

static int pg_job_dismiss(struct store *base, const char *id, int64_t now, int *prev,
                          struct sim_err *err)
{
  struct pg *pg = base->be;
  struct pgc *c = conn_get(pg, 1, err);
  if (!c)
    return STORE_ERR;
  int rc = STORE_ERR;
  if (cmd(c, "BEGIN", err) != 0)
    goto out;
  struct prm p = {0};
  p_s(&p, id);
  PGresult *r = run(c, W_STATUS_LOCK, &p, err);
  if (!r)
    goto end;
  if (PQntuples(r) == 0) {
    PQclear(r);
    rc = STORE_NOT_FOUND;
    goto end;
  }
  *prev = store_status_parse(PQgetvalue(r, 0, 0));
  PQclear(r);
  if (*prev != STORE_DISMISSED) {
    p_i(&p, now);
    if (!(r = run(c, W_DISMISS, &p, err)))
      goto end;
    PQclear(r);
  }
  rc = STORE_OK;
end:
  if (cmd(c, rc >= 0 ? "COMMIT" : "ROLLBACK", rc >= 0 ? err : NULL) != 0)
    rc = STORE_ERR;
out:
  conn_put(pg, c, 1);
  return rc;
}

/* q: Q_RESULT_GET, or Q_RESULT_META (everything but the gzip bytes) */
static int result_read(struct pg *pg, int q, const char *id, struct store_result *out,
                       struct sim_err *err)
{
  memset(out, 0, sizeof *out);
  PGresult *r;
  int rc = read_id(pg, q, id, &r, err);
  if (rc == STORE_OK) {
    out->status = store_status_parse(PQgetvalue(r, 0, 0));
    if (!PQgetisnull(r, 0, 1)) {
      size_t n = 0;
      unsigned char *b = PQunescapeBytea((const unsigned char *)PQgetvalue(r, 0, 1), &n);
      if (!b) {
        rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
      } else if (n > 0) {
        out->gz = malloc(n);
        if (out->gz) {
          memcpy(out->gz, b, n);
          out->gz_len = n;
        } else {
          rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
        }
      }
      PQfreemem(b);
    }
    out->raw_len = (size_t)col_i(r, 0, 2);
    col_copy(out->etag, sizeof out->etag, r, 0, 3);
    out->problem = col_dup(r, 0, 4); /* the members: store_dispatch.c builds the document */
    col_copy(out->process, sizeof out->process, r, 0, 5);
    col_copy(out->fail_code, sizeof out->fail_code, r, 0, 6);
    out->fail_attempts = (int)col_i(r, 0, 7);
    out->fail_message = col_dup(r, 0, 8);
  }
  PQclear(r);
  if (rc < 0)
    store_result_clear(out);
  return rc;
}

static int pg_result_get(struct store *base, const char *id, struct store_result *out,
                         struct sim_err *err)
{
  return result_read(base->be, Q_RESULT_GET, id, out, err);
}

static int pg_result_meta(struct store *base, const char *id, struct store_result *out,
                          struct sim_err *err)
{
  return result_read(base->be, Q_RESULT_META, id, out, err);
}

static int pg_job_inputs(struct store *base, const char *id, char **process, char **inputs,
                         struct sim_err *err)
{
  PGresult *r;
  int rc = read_id(base->be, Q_INPUTS_GET, id, &r, err);
  if (rc == STORE_OK) {
    *process = col_dup(r, 0, 0);
    *inputs = col_dup(r, 0, 1);
    if (!*process || !*inputs)
      rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  }
  PQclear(r);
  return rc; /* store_dispatch.c frees both on failure */
}

static int pg_counts(struct store *base, int64_t counts[STORE_NSTATUS])
{
  PGresult *r = read_q(base->be, Q_COUNTS, NULL, NULL);
  if (!r)
    return STORE_ERR;
  for (int i = 0; i < PQntuples(r); i++) {
    int k = store_status_parse(PQgetvalue(r, i, 0));
    if (k >= 0)
      counts[k] = col_i(r, i, 1);
  }
  PQclear(r);
  return STORE_OK;
}

/* ---- callbacks (schema/003_callbacks.sql) */

static int pg_cb_watching(struct store *base, struct store_watch *out, int max, int *n,
                          struct sim_err *err)
{
  *n = 0;
  PGresult *r = read_int(base->be, W_CB_WATCHING, max, err);
  if (!r)
    return STORE_ERR;
  for (int i = 0; i < PQntuples(r) && *n < max; i++) {
    struct store_watch *w = &out[(*n)++];
    memset(w, 0, sizeof *w);
    col_copy(w->job_id, sizeof w->job_id, r, i, 0);
    w->status = store_status_parse(PQgetvalue(r, i, 1));
    w->progress = (int)col_i(r, i, 2);
    w->last_decile = (int)col_i(r, i, 3);
    w->success_uri = col_dup(r, i, 4);
    w->in_progress_uri = col_dup(r, i, 5);
    w->failed_uri = col_dup(r, i, 6);
  }
  PQclear(r);
  return STORE_OK;
}

static int pg_cb_queue(struct store *base, const char *job_id, const char *kind, const char *url,
                       const char *body, int64_t now, int64_t deadline, int finish, int decile,
                       struct sim_err *err)
{
  struct pg *pg = base->be;
  struct pgc *c = conn_get(pg, 1, err);
  if (!c)
    return STORE_ERR;
  int ok = cmd(c, "BEGIN", err) == 0, taken = 0;
  PGresult *r;
  if (ok) { /* the subscription first: the event is this node's only if it still watches */
    struct prm p = {0};
    p_s(&p, job_id);
    p_i(&p, finish);
    p_i(&p, decile);
    ok = (r = run(c, W_CB_SUBUPDATE, &p, err)) != NULL;
    if (ok)
      taken = atoi(PQcmdTuples(r)) > 0;
    PQclear(r);
  }
  if (ok && taken && url) {
    struct prm p = {0};
    p_s(&p, job_id);
    p_s(&p, kind);
    p_s(&p, url);
    p_s(&p, body ? body : "{}");
    p_i(&p, now);
    p_i(&p, deadline);
    ok = (r = run(c, W_CB_DELIVERY, &p, err)) != NULL;
    PQclear(r);
  }
  ok = ok && cmd(c, "COMMIT", err) == 0;
  if (!ok && PQstatus(c->c) == CONNECTION_OK && PQtransactionStatus(c->c) != PQTRANS_IDLE)
    cmd(c, "ROLLBACK", NULL);
  conn_put(pg, c, 1);
  return ok ? STORE_OK : STORE_ERR;
}

static int pg_cb_due(struct store *base, int64_t now, int64_t lease_ms,
                     struct store_delivery *out, int max, int *n, struct sim_err *err)
{
  *n = 0;
  struct prm p = {0};
  p_i(&p, now);
  p_i(&p, max);
  p_i(&p, lease_ms);
  PGresult *r = run_once(base->be, 1, W_CB_DUE, &p, err);
  if (!r)
    return STORE_ERR;
  for (int i = 0; i < PQntuples(r) && *n < max; i++) {
    struct store_delivery *d = &out[(*n)++];
    memset(d, 0, sizeof *d);
    d->seq = col_i(r, i, 0);
    col_copy(d->job_id, sizeof d->job_id, r, i, 1);
    col_copy(d->kind, sizeof d->kind, r, i, 2);
    d->url = col_dup(r, i, 3);
    d->body = col_dup(r, i, 4);
    d->attempts = (int)col_i(r, i, 5);
    d->deadline = col_i(r, i, 6);
    d->token = col_i(r, i, 7);
  }
  PQclear(r);
  return STORE_OK;
}

static int pg_cb_done(struct store *base, int64_t seq, int64_t token, int outcome,
                      int64_t next_attempt, const char *error, int64_t now, struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, seq);
  p_i(&p, outcome);
  p_s(&p, error);
  p_i(&p, next_attempt);
  p_i(&p, now);
  p_i(&p, token);
  return fenced(exec1(base->be, 0, W_CB_DONE, &p, err));
}

static int pg_cb_counts(struct store *base, int64_t counts[3])
{
  counts[0] = counts[1] = counts[2] = 0;
  PGresult *r = read_q(base->be, W_CB_COUNTS, NULL, NULL);
  if (!r)
    return STORE_ERR;
  for (int i = 0; i < PQntuples(r); i++) {
    const char *k = PQgetvalue(r, i, 0);
    int j = !strcmp(k, "pending") ? 0 : !strcmp(k, "delivered") ? 1 : 2;
    counts[j] = col_i(r, i, 1);
  }
  PQclear(r);
  return STORE_OK;
}

/* ---- cases of a job (schema/004_job_cases.sql) */

static int pg_case_put(struct store *base, int64_t seq, int64_t token, size_t idx,
                       const char *part, int64_t now, struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, seq);
  p_i(&p, (int64_t)idx);
  p_s(&p, part);
  p_i(&p, now);
  p_i(&p, token);
  return fenced(exec1(base->be, 0, W_CASE_PUT, &p, err));
}

static int pg_cases_get(struct store *base, int64_t seq, json_t *parts, size_t *loaded,
                        struct sim_err *err)
{
  *loaded = 0;
  PGresult *r = read_int(base->be, Q_CASES_GET, seq, err);
  if (!r)
    return STORE_ERR;
  for (int i = 0; i < PQntuples(r); i++) {
    int64_t idx = col_i(r, i, 0);
    if (idx < 0 || (size_t)idx >= json_array_size(parts) || PQgetisnull(r, i, 1))
      continue; /* not a case of these inputs: ignored, the case runs again */
    json_t *part = json_loads(PQgetvalue(r, i, 1), JSON_REJECT_DUPLICATES, NULL);
    if (part && json_array_set_new(parts, (size_t)idx, part) == 0)
      (*loaded)++;
  }
  PQclear(r);
  return STORE_OK;
}

/* ---- case claims (schema/006_case_claims.sql; store.h) */

/* Runs a `WITH ... SELECT count(*), ...` write: its first column (rows changed), or -1. */
static int64_t exec_count(struct pg *pg, int durable, int q, const struct prm *p, int col,
                          int64_t *second, struct sim_err *err)
{
  struct pgc *c = conn_get(pg, durable, err);
  if (!c)
    return -1;
  PGresult *r = run(c, q, p, err);
  int64_t n = -1;
  if (r && PQntuples(r) == 1) {
    n = col_i(r, 0, 0);
    if (second)
      *second = col_i(r, 0, col);
  }
  PQclear(r);
  conn_put(pg, c, durable);
  return n;
}

static int pg_cases_open(struct store *base, int64_t seq, int64_t job_token, size_t n,
                         int64_t now, int *opened, struct sim_err *err)
{
  (void)now;
  struct prm p = {0};
  p_i(&p, seq);
  p_i(&p, (int64_t)n);
  p_i(&p, job_token);
  int64_t held = 0, k = exec_count(base->be, 1, W_CASES_OPEN, &p, 2, &held, err);
  if (k < 0)
    return STORE_ERR;
  *opened = (int)k;
  return held ? STORE_OK : STORE_REFUSED;
}

/* Row i of a case claim (W_CASE_CLAIM) into o: 0, or -1 out of memory. */
static int case_from_row(PGresult *r, int i, struct store_case_claim *o)
{
  memset(o, 0, sizeof *o);
  o->seq = col_i(r, i, 0);
  o->idx = (size_t)col_i(r, i, 1);
  o->token = col_i(r, i, 2);
  col_copy(o->id, sizeof o->id, r, i, 3);
  col_copy(o->process, sizeof o->process, r, i, 4);
  o->started = col_i(r, i, 6);
  return (o->inputs = col_dup(r, i, 5)) ? 0 : -1;
}

static int pg_case_claim_many(struct store *base, int64_t now, struct store_case_claim *out,
                              int max, int *n, struct sim_err *err)
{
  (void)now;
  struct prm p = {0};
  p_i(&p, base->lease_ms);
  p_i(&p, max);
  PGresult *r = run_once(base->be, 1, W_CASE_CLAIM, &p, err);
  if (!r)
    return STORE_ERR;
  int rows = PQntuples(r);
  /* out of memory: the rest stand claimed, their leases expire and the reaper re-queues */
  while (*n < rows && *n < max && case_from_row(r, *n, &out[*n]) == 0)
    (*n)++;
  PQclear(r);
  if (*n == 0 && rows > 0)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  return *n > 0 ? STORE_OK : STORE_NOT_FOUND;
}

static int pg_case_claim(struct store *base, int64_t now, struct store_case_claim *out,
                         struct sim_err *err)
{
  int n = 0;
  memset(out, 0, sizeof *out);
  return pg_case_claim_many(base, now, out, 1, &n, err);
}

/* The finished cases e[0..n-1] in one statement (W_CASE_DONE): e[i].rc STORE_OK stored,
 * STORE_REFUSED no longer held under its token; all STORE_ERR when the statement failed. */
static int pg_case_done_many(struct store *base, struct store_case_end *e, int n, int64_t now,
                             struct sim_err *err)
{
  size_t len = 3;
  /* per entry at most 22 bytes of framing (,{"s": ,"i": ,"t": ,"p": }) and three numbers of
   * at most 20 characters each */
  for (int i = 0; i < n; i++)
    len += strlen(e[i].part) + 96;
  char *json = malloc(len), *w = json;
  if (!json)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  *w++ = '[';
  for (int i = 0; i < n; i++) {
    w += sprintf(w, "%s{\"s\":%lld,\"i\":%zu,\"t\":%lld,\"p\":", i ? "," : "",
                 (long long)e[i].seq, e[i].idx, (long long)e[i].token);
    size_t k = strlen(e[i].part);
    memcpy(w, e[i].part, k);
    w += k;
    *w++ = '}';
    e[i].rc = STORE_REFUSED;
  }
  *w++ = ']';
  *w = 0;
  struct prm p = {0};
  p_s(&p, json);
  p_i(&p, now);
  PGresult *r = run_once(base->be, 0, W_CASE_DONE, &p, err);
  free(json);
  for (int j = 0; r && j < PQntuples(r); j++)
    for (int i = 0; i < n; i++)
      if (e[i].seq == col_i(r, j, 0) && (int64_t)e[i].idx == col_i(r, j, 1))
        e[i].rc = STORE_OK;
  for (int i = 0; !r && i < n; i++)
    e[i].rc = STORE_ERR;
  PQclear(r);
  return r ? STORE_OK : STORE_ERR;
}

/* A case's key, seq $1, idx $2, token $3, the first parameters of every write about it. */
static void case_key(struct prm *p, int64_t seq, size_t idx, int64_t token)
{
  p_i(p, seq);
  p_i(p, (int64_t)idx);
  p_i(p, token);
}

/* A write about the case under its key: W_CASE_BEAT with the lease $4 (an UPDATE: rows changed)
 * or W_CASE_RELEASE (its SELECT count(*) of the rows given back). */
static int case_write(struct pg *pg, int q, int64_t seq, size_t idx, int64_t token,
                      int64_t lease, struct sim_err *err)
{
  struct prm p = {0};
  case_key(&p, seq, idx, token);
  if (q == W_CASE_BEAT) {
    p_i(&p, lease);
    return fenced(exec1(pg, 0, q, &p, err));
  }
  int64_t n = exec_count(pg, 0, q, &p, 0, NULL, err);
  return n < 0 ? STORE_ERR : n > 0 ? STORE_OK : STORE_REFUSED;
}

static int pg_case_finish(struct store *base, int64_t seq, size_t idx, int64_t token,
                          const char *part, const char *code, const char *info,
                          const char *message, int64_t now, struct sim_err *err)
{
  if (part) {
    struct store_case_end e = {.seq = seq, .idx = idx, .token = token, .part = part};
    return pg_case_done_many(base, &e, 1, now, err) == STORE_OK ? e.rc : STORE_ERR;
  }
  struct prm p = {0};
  case_key(&p, seq, idx, token);
  p_s(&p, code);
  p_s(&p, info ? info : "{}");
  p_s(&p, message ? message : "");
  int64_t n = exec_count(base->be, 0, W_CASE_FAILED, &p, 0, NULL, err);
  return n < 0 ? STORE_ERR : n > 0 ? STORE_OK : STORE_REFUSED;
}

static int pg_case_heartbeat(struct store *base, int64_t seq, size_t idx, int64_t token,
                             int64_t now, struct sim_err *err)
{
  (void)now; /* the lease ends by the database's clock (W_CASE_BEAT) */
  return case_write(base->be, W_CASE_BEAT, seq, idx, token, base->lease_ms, err);
}

static int pg_case_release(struct store *base, int64_t seq, size_t idx, int64_t token,
                           int64_t now, struct sim_err *err)
{
  (void)now;
  return case_write(base->be, W_CASE_RELEASE, seq, idx, token, 0, err);
}

static int pg_cases_state(struct store *base, int64_t seq, int64_t job_token,
                          struct store_cases_state *out, struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, seq);
  p_i(&p, job_token);
  PGresult *r = read_q(base->be, Q_CASES_STATE, &p, err);
  if (!r)
    return STORE_ERR;
  int rc = STORE_ERR;
  if (PQntuples(r) == 1) {
    out->held = col_i(r, 0, 0) > 0;
    out->done = (size_t)col_i(r, 0, 1);
    out->open = (size_t)col_i(r, 0, 2);
    out->queued = (size_t)col_i(r, 0, 8);
    if (!PQgetisnull(r, 0, 3)) {
      out->bad = col_i(r, 0, 3);
      out->abandoned = col_i(r, 0, 4) == 2;
      out->attempts = (int)col_i(r, 0, 5);
      out->problem = col_dup(r, 0, 6); /* the members: store_dispatch.c builds the document */
      out->message = col_dup(r, 0, 7);
      col_copy(out->fail_code, sizeof out->fail_code, r, 0, 9);
    }
    rc = STORE_OK;
  } else {
    sim_err_set(err, SIM_E_INTERNAL, NULL, "database: the cases' state returned no row");
  }
  PQclear(r);
  return rc;
}

static int pg_case_reap(struct store *base, int64_t now, int max_attempts, int *requeued,
                        int *abandoned, struct sim_err *err)
{
  (void)now;
  struct prm p = {0};
  p_i(&p, max_attempts);
  int64_t ab = 0, rq = exec_count(base->be, 0, W_CASE_REAP, &p, 1, &ab, err);
  if (rq < 0)
    return STORE_ERR;
  *requeued = (int)rq;
  *abandoned = (int)ab;
  return STORE_OK;
}

/* The n integers of the one row of read statement q (no parameters) into v: STORE_OK or
 * STORE_ERR. */
static int read_ints(struct pg *pg, int q, int64_t *v, int n)
{
  PGresult *r = read_q(pg, q, NULL, NULL);
  int ok = r && PQntuples(r) == 1;
  for (int i = 0; ok && i < n; i++)
    v[i] = col_i(r, 0, i);
  PQclear(r);
  return ok ? STORE_OK : STORE_ERR;
}

static int pg_claimable(struct store *base, int64_t v[3])
{
  return read_ints(base->be, Q_CLAIMABLE, v, 3);
}

/* ---- parameter sets */

static int pg_pset_insert(struct store *base, const char *id, const char *kind, const char *name,
                          const char *values, int64_t now, struct sim_err *err)
{
  struct prm p = {0};
  p_s(&p, id);
  p_s(&p, kind);
  p_s(&p, name);
  p_s(&p, values);
  p_i(&p, now);
  return exec1(base->be, 1, W_PSET_INSERT, &p, err) == 1 ? STORE_OK : STORE_ERR;
}

static json_t *pset_from_row(const PGresult *r, int i)
{
  json_t *vals = json_loads(PQgetvalue(r, i, 3), 0, NULL);
  return json_pack("{s:s, s:s, s:s, s:o, s:I}", "id", PQgetvalue(r, i, 0), "kind",
                   PQgetvalue(r, i, 1), "name", PQgetvalue(r, i, 2), "values",
                   vals ? vals : json_null(), "created", (json_int_t)col_i(r, i, 4));
}

static int pg_pset_get(struct store *base, const char *id, json_t **out, struct sim_err *err)
{
  PGresult *r;
  int rc = read_id(base->be, Q_PSET_GET, id, &r, err);
  if (rc == STORE_OK && !(*out = pset_from_row(r, 0)))
    rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  PQclear(r);
  return rc;
}

static int pg_pset_list(struct store *base, json_t **out, struct sim_err *err)
{
  PGresult *r = read_q(base->be, Q_PSET_LIST, NULL, err);
  if (!r)
    return STORE_ERR;
  json_t *arr = json_array();
  for (int i = 0; arr && i < PQntuples(r); i++)
    json_array_append_new(arr, pset_from_row(r, i));
  PQclear(r);
  *out = arr;
  return arr ? STORE_OK : sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
}

static int pg_pset_delete(struct store *base, const char *id, struct sim_err *err)
{
  struct prm p = {0};
  p_s(&p, id);
  int n = exec1(base->be, 1, W_PSET_DELETE, &p, err);
  return n < 0 ? -1 : n == 0 ? 1 : 0;
}

/* ---- retention (store.h): one transaction on a durable connection */

static int retain_run(struct pgc *c, int q, int64_t v, const char *why, store_removed_fn cb,
                      void *ud, int *removed, struct sim_err *err)
{
  struct prm p = {0};
  p_i(&p, v);
  PGresult *r = run(c, q, &p, err);
  if (!r)
    return -1;
  for (int i = 0; i < PQntuples(r); i++) {
    (*removed)++;
    if (cb)
      cb(ud, PQgetvalue(r, i, 0), why);
  }
  PQclear(r);
  return 0;
}

static int pg_retain(struct store *base, int64_t before, int64_t max_bytes, store_removed_fn cb,
                     void *ud, int *removed, struct sim_err *err)
{
  struct pg *pg = base->be;
  *removed = 0;
  if (before <= 0 && max_bytes <= 0)
    return STORE_OK;
  struct pgc *c = conn_get(pg, 1, err);
  if (!c)
    return STORE_ERR;
  int rc = cmd(c, "BEGIN", err);
  if (rc == 0 && before > 0)
    rc = retain_run(c, W_RETAIN_AGE, before, "age", cb, ud, removed, err);
  if (rc == 0 && max_bytes > 0)
    rc = retain_run(c, W_RETAIN_SIZE, max_bytes, "size", cb, ud, removed, err);
  for (int q = W_RETAIN_SUBS; rc == 0 && *removed > 0 && q <= W_RETAIN_DELIVERIES; q++) {
    PGresult *r = run(c, q, NULL, err);
    rc = r ? STORE_OK : STORE_ERR;
    PQclear(r);
  }
  if (cmd(c, rc == 0 ? "COMMIT" : "ROLLBACK", rc == 0 ? err : NULL) != 0)
    rc = STORE_ERR;
  if (rc != 0)
    *removed = 0;
  conn_put(pg, c, 1);
  return rc;
}

static const struct store_ops pg_ops = {STORE_OPS_OF(pg), .job_outcomes = pg_job_outcomes,
                                        .case_claim_many = pg_case_claim_many,
                                        .case_done_many = pg_case_done_many};
