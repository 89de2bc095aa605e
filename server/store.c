/*
 * store.c - the SQLite job store (see store.h for the concurrency design).
 *
 * Connections: one writer (mutex, BEGIN IMMEDIATE ... COMMIT, wal_autocheckpoint off so that
 * no request thread ever runs a checkpoint), a pool of readers (WAL snapshots, never blocked
 * by the writer) and a checkpoint connection used by store_checkpoint(). Statements are cached
 * per connection (prepared once with SQLITE_PREPARE_PERSISTENT, reset after each use).
 */
#include "gz.h"
#include "store_impl.h"

#include <pthread.h>
#include <sqlite3.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* WAL bound: past it the checkpointer resets the WAL under the writer lock (store_checkpoint,
 * every 0.25 s). 16 MiB is about 300 jobs' worth at 52 KB of WAL per job, so the reset costs
 * one short pause of the writer; the WAL then stays below this plus 0.25 s of writes. */
#define STORE_WAL_BOUND (16LL * 1024 * 1024)
/* ms a reset waits for readers still using old frames (readers never hold a snapshot long) */
#define STORE_CKPT_WAIT_MS 1000

/* ---- statements */

/* the job list's statements, per driving variant (jobq) */
enum { JOBQ_DESC, JOBQ_ASC, JOBQ_COUNT, JOBQ_OLDER, JOBQ_NEWER, JOBQ_N };
#define JOBQ_VARIANTS 4

enum {
  /* readers */
  Q_JOB_GET,
  /* the job list: JOBQ_VARIANTS driving variants x JOBQ_N statements (JOBQ_*, store_job_query),
   * statement k of variant v at Q_JOBQ + JOBQ_N * v + k */
  Q_JOBQ,
  Q_JOBQ_END = Q_JOBQ + JOBQ_VARIANTS * JOBQ_N - 1,
  Q_RESULT_GET,
  Q_RESULT_META,
  Q_INPUTS_GET,
  Q_COUNTS,
  Q_PSET_GET,
  Q_PSET_LIST,
  Q_PING,
  Q_CASES_GET,
  /* writer: its transactions (wbegin, wend), then the writes */
  W_BEGIN,
  W_COMMIT,
  W_ROLLBACK,
  W_JOB_INSERT,
  W_TAG_INSERT,
  W_CLAIM,
  W_PROGRESS,
  W_SUCCEED,
  W_FAIL,
  W_REQUEUE,
  W_STATUS_GET,
  W_DISMISS,
  W_PSET_INSERT,
  W_PSET_DELETE,
  W_CASE_PUT,
  W_HEARTBEAT,
  W_REAP,
  W_RETAIN_AGE,
  W_RETAIN_SIZE,
  W_RETAIN_SUBS,
  W_RETAIN_DELIVERIES,
  /* case claims (schema/006_case_claims.sql) */
  W_SUCCEED_LANDED,
  W_FAIL_LANDED,
  W_JOB_HELD,
  W_CASES_OPEN,
  W_CASE_CLAIM,
  W_CASE_JOB,
  W_CASE_DEL,
  W_CASE_PART,
  W_CASE_FAILED,
  W_CASE_BEAT,
  W_CASE_RELEASE,
  W_CASE_ABANDON,
  W_CASE_REQUEUE,
  Q_CASES_STATE,
  Q_CLAIMABLE,
  /* callbacks (schema/003_callbacks.sql) */
  Q_CB_WATCHING,
  Q_CB_COUNTS,
  W_SUB_INSERT,
  W_CB_SUBUPDATE,
  W_CB_DELIVERY,
  W_CB_DUE,
  W_CB_DONE,
  Q_COUNT
};

#define JOB_COLS                                                                               \
  "seq, id, process, status, created, coalesce(started, 0), coalesce(finished, 0), updated, "  \
  "progress, attempts, priority, message, tags, coalesce(etag, '')"

/* The job list's filter clause, one per driving variant: a unary + before status, process or
 * created keeps SQLite from driving the query with that column's index, so in each variant
 * exactly one index leads (JOBQ_W0 status, W1 process, W2 created, W3 none: the primary key). */
#define JOBQ_STATUS "status IN (SELECT value FROM json_each(?1))"
#define JOBQ_PROCESS "process IN (SELECT value FROM json_each(?2))"
#define JOBQ_TAG "(?3 IS NULL OR seq IN (SELECT seq FROM job_tags WHERE tag = ?3))"
#define JOBQ_CREATED "created BETWEEN ?4 AND ?5"
#define JOBQ_DURATION                                                                          \
  "(?6 IS NULL OR (finished IS NOT NULL AND started IS NOT NULL AND finished - started "       \
  "BETWEEN ?6 AND ?7))"
#define JOBQ_W0                                                                                \
  JOBQ_STATUS " AND +" JOBQ_PROCESS " AND " JOBQ_TAG " AND +" JOBQ_CREATED " AND " JOBQ_DURATION
#define JOBQ_W1                                                                                \
  "+" JOBQ_STATUS " AND " JOBQ_PROCESS " AND " JOBQ_TAG " AND +" JOBQ_CREATED " AND " JOBQ_DURATION
#define JOBQ_W2                                                                                \
  "+" JOBQ_STATUS " AND +" JOBQ_PROCESS " AND " JOBQ_TAG " AND " JOBQ_CREATED " AND " JOBQ_DURATION
#define JOBQ_W3                                                                                \
  "+" JOBQ_STATUS " AND +" JOBQ_PROCESS " AND " JOBQ_TAG " AND +" JOBQ_CREATED " AND "          \
  JOBQ_DURATION
/* The five statements of variant v (filter clause W) */
#define JOBQ_SQL(v, W)                                                                         \
  [Q_JOBQ + JOBQ_N * v + JOBQ_DESC] = "SELECT " JOB_COLS " FROM jobs WHERE " W                  \
                                      " AND seq < ?8 ORDER BY seq DESC LIMIT ?9",                \
  [Q_JOBQ + JOBQ_N * v + JOBQ_ASC] = "SELECT " JOB_COLS " FROM jobs WHERE " W                   \
                                     " AND seq > ?8 ORDER BY seq ASC LIMIT ?9",                  \
  [Q_JOBQ + JOBQ_N * v + JOBQ_COUNT] = "SELECT count(*) FROM jobs WHERE " W,                    \
  [Q_JOBQ + JOBQ_N * v + JOBQ_OLDER] = "SELECT EXISTS (SELECT 1 FROM jobs WHERE " W             \
                                       " AND seq < ?8)",                                         \
  [Q_JOBQ + JOBQ_N * v + JOBQ_NEWER] = "SELECT EXISTS (SELECT 1 FROM jobs WHERE " W             \
                                       " AND seq > ?8)"

static const char *const sql_text[Q_COUNT] = {
    [Q_JOB_GET] = "SELECT " JOB_COLS " FROM jobs WHERE id = ?1",
    /* The OGC job list (store_job_query). Filters JOBQ_WHERE: statuses ?1 and processes ?2 as
     * JSON arrays of names (every name when not filtered, so that each is an IN constraint an
     * index can serve), tag ?3 (NULL = any), created in [?4, ?5] (the int64 range when open),
     * finished - started in [?6, ?7] (?6 NULL = no duration bound); seq bound ?8, limit ?9. */
    JOBQ_SQL(0, JOBQ_W0),
    JOBQ_SQL(1, JOBQ_W1),
    JOBQ_SQL(2, JOBQ_W2),
    JOBQ_SQL(3, JOBQ_W3),
    [Q_RESULT_GET] = "SELECT status, result, coalesce(result_len, 0), coalesce(etag, ''), "
                     "fail_info, process, fail_code, coalesce(fail_attempts, 0), message FROM "
                     "jobs WHERE id = ?1",
    [Q_RESULT_META] = "SELECT status, NULL, coalesce(result_len, 0), coalesce(etag, ''), "
                      "fail_info, process, fail_code, coalesce(fail_attempts, 0), message FROM "
                      "jobs WHERE id = ?1",
    [Q_INPUTS_GET] = "SELECT process, inputs FROM jobs WHERE id = ?1",
    [Q_COUNTS] = "SELECT status, count(*) FROM jobs GROUP BY status",
    [Q_PSET_GET] = "SELECT id, kind, name, vals, created FROM parameter_sets WHERE id = ?1",
    [Q_PSET_LIST] = "SELECT id, kind, name, vals, created FROM parameter_sets ORDER BY seq",
    [Q_PING] = "SELECT 1",
    [Q_CASES_GET] = "SELECT idx, part FROM job_cases WHERE seq = ?1 ORDER BY idx",
    [W_BEGIN] = "BEGIN IMMEDIATE", [W_COMMIT] = "COMMIT", [W_ROLLBACK] = "ROLLBACK",
    [W_JOB_INSERT] = "INSERT INTO jobs (id, process, inputs, tags, priority, status, created, "
                     "updated, message, units) VALUES (?1, ?2, ?3, ?4, ?5, 'accepted', ?6, ?6, "
                     "'queued', ?7)",
    [W_TAG_INSERT] = "INSERT OR IGNORE INTO job_tags (tag, seq) VALUES (?1, ?2)",
    [W_CLAIM] = "UPDATE jobs SET status = 'running', started = ?1, updated = ?1, progress = 0, "
                "attempts = attempts + 1, message = 'running', leased_until = ?1 + ?2 WHERE seq = "
                "(SELECT seq FROM jobs "
                "WHERE status = 'accepted' ORDER BY priority DESC, seq LIMIT 1) "
                "RETURNING seq, id, process, inputs, attempts, units",
    [W_PROGRESS] = "UPDATE jobs SET progress = ?2, updated = ?3 WHERE seq = ?1 AND status = "
                   "'running' AND attempts = ?4 AND progress <> ?2",
    [W_SUCCEED] = "UPDATE jobs SET status = 'successful', progress = 100, finished = ?2, "
                  "updated = ?2, result = ?3, result_len = ?4, etag = ?5, fail_code = NULL, "
                  "fail_info = NULL, fail_attempts = NULL, "
                  "message = 'done' WHERE seq = ?1 AND status = 'running' AND attempts = ?6",
    [W_FAIL] =
        "UPDATE jobs SET status = 'failed', finished = ?2, updated = ?2, fail_code = ?3, "
        "fail_info = ?6, fail_attempts = NULL, message = ?4, result = NULL WHERE seq = ?1 AND "
        "status = 'running' AND attempts = ?5",
    [W_REQUEUE] = "UPDATE jobs SET status = 'accepted', updated = ?2, progress = 0, "
                  "attempts = max(attempts - 1, 0), message = 'queued' "
                  "WHERE seq = ?1 AND status = 'running' AND attempts = ?3",
    [W_STATUS_GET] = "SELECT status FROM jobs WHERE id = ?1",
    [W_DISMISS] = "UPDATE jobs SET status = 'dismissed', updated = ?2, "
                  "finished = coalesce(finished, ?2), result = NULL, result_len = NULL, "
                  "etag = NULL, fail_code = NULL, fail_info = NULL, fail_attempts = NULL, "
                  "message = 'dismissed' WHERE id = ?1",
    [W_PSET_INSERT] = "INSERT INTO parameter_sets (id, kind, name, vals, created) "
                      "VALUES (?1, ?2, ?3, ?4, ?5)",
    [W_PSET_DELETE] = "DELETE FROM parameter_sets WHERE id = ?1",
    /* fenced: only while the job is running under this claim (?5 = its attempts, the lease
     * token; a dismissed, finished or re-claimed job takes no case) */
    [W_CASE_PUT] = "INSERT OR REPLACE INTO job_cases (seq, idx, part, finished) SELECT ?1, ?2, "
                   "?3, ?4 WHERE EXISTS (SELECT 1 FROM jobs WHERE seq = ?1 AND status = "
                   "'running' AND attempts = ?5)",
    /* leases (schema/005_leases.sql): seq ?1, token ?2, new lease end ?3 */
    [W_HEARTBEAT] = "UPDATE jobs SET leased_until = ?3 WHERE seq = ?1 AND status = 'running' "
                    "AND attempts = ?2",
    /* now ?1, max attempts ?2 */
    /* one statement: the running jobs whose lease expired before ?1 fail once their attempts
     * reached ?2, the others go back to the queue; RETURNING tells which was which */
    [W_REAP] = "UPDATE jobs SET status = CASE WHEN attempts >= ?2 THEN 'failed' ELSE 'accepted' "
               "END, finished = CASE WHEN attempts >= ?2 THEN ?1 ELSE finished END, updated = ?1, "
               "progress = CASE WHEN attempts >= ?2 THEN progress ELSE 0 END, "
               "fail_code = CASE WHEN attempts >= ?2 THEN 'abandoned' ELSE fail_code END, "
               "fail_attempts = CASE WHEN attempts >= ?2 THEN attempts ELSE fail_attempts END, "
               "fail_info = CASE WHEN attempts >= ?2 THEN NULL ELSE fail_info END, "
               "message = CASE WHEN attempts >= ?2 THEN 'abandoned "
               "after ' || attempts || ' attempts: its worker stopped renewing the lease' ELSE "
               "'queued again: the lease of its worker expired' END WHERE status = 'running' AND "
               "leased_until < ?1 RETURNING status",
    /* retention: finished jobs (never queued or running ones, never with a callback still to
     * deliver), by age, then the oldest beyond the newest that fit in the byte budget */
    [W_RETAIN_AGE] = "DELETE FROM jobs WHERE status IN ('successful', 'failed', 'dismissed') "
                     "AND coalesce(finished, updated) < ?1 AND id NOT IN (SELECT job_id FROM "
                     "deliveries WHERE state = 'pending') RETURNING id",
    [W_RETAIN_SIZE] = "DELETE FROM jobs WHERE seq IN (SELECT seq FROM (SELECT seq, sum("
                      "coalesce(length(result), 0) + coalesce(length(fail_code), 0) + "
                      "coalesce(length(fail_info), 0)) OVER (ORDER BY "
                      "coalesce(finished, updated) DESC, seq DESC) AS kept FROM jobs WHERE "
                      "status IN ('successful', 'failed', 'dismissed')) WHERE kept > ?1) AND id "
                      "NOT IN (SELECT job_id FROM deliveries WHERE state = 'pending') RETURNING id",
    [W_RETAIN_SUBS] = "DELETE FROM subscribers WHERE job_id NOT IN (SELECT id FROM jobs)",
    [W_RETAIN_DELIVERIES] = "DELETE FROM deliveries WHERE state != 'pending' AND job_id NOT IN "
                            "(SELECT id FROM jobs)",
    /* the same outcome already stored under the same token (W_SUCCEED's and W_FAIL's
     * parameters): a repeated write of the holder, a no-op that succeeds */
    [W_SUCCEED_LANDED] = "SELECT count(*) FROM jobs WHERE seq = ?1 AND status = 'successful' "
                         "AND attempts = ?6 AND etag = ?5",
    [W_FAIL_LANDED] = "SELECT count(*) FROM jobs WHERE seq = ?1 AND status = 'failed' AND "
                      "attempts = ?5 AND message = ?4",
    /* case claims: job seq ?1 held under token ?2 */
    [W_JOB_HELD] = "SELECT count(*) FROM jobs WHERE seq = ?1 AND status = 'running' AND "
                   "attempts = ?2",
    /* job seq ?1, cases ?2: every case not finished and not open yet */
    [W_CASES_OPEN] = "WITH RECURSIVE g(i) AS (SELECT 0 WHERE ?2 > 0 UNION ALL SELECT i + 1 FROM "
                     "g WHERE i + 1 < ?2) INSERT OR IGNORE INTO case_claims (seq, idx) SELECT "
                     "?1, i FROM g WHERE NOT EXISTS (SELECT 1 FROM job_cases c WHERE c.seq = ?1 "
                     "AND c.idx = g.i)",
    /* now ?1, lease ?2 ms: the oldest job's lowest queued case */
    [W_CASE_CLAIM] = "UPDATE case_claims SET state = 1, token = token + 1, attempts = attempts "
                     "+ 1, leased_until = ?1 + ?2 WHERE (seq, idx) = (SELECT k.seq, k.idx FROM "
                     "case_claims k JOIN jobs j ON j.seq = k.seq WHERE k.state = 0 AND "
                     "j.status = 'running' ORDER BY k.seq, k.idx LIMIT 1) RETURNING seq, idx, "
                     "token",
    [W_CASE_JOB] = "SELECT id, process, inputs, coalesce(started, 0) FROM jobs WHERE seq = ?1",
    /* seq ?1, idx ?2, token ?3 (then the part ?4 at ?5 in the same transaction) */
    [W_CASE_DEL] = "DELETE FROM case_claims WHERE seq = ?1 AND idx = ?2 AND token = ?3 AND "
                   "state = 1 AND EXISTS (SELECT 1 FROM jobs WHERE seq = ?1 AND status IN "
                   "('accepted', 'running'))",
    [W_CASE_PART] = "INSERT OR REPLACE INTO job_cases (seq, idx, part, finished) VALUES (?1, ?2, "
                    "?4, ?5)",
    [W_CASE_FAILED] = "UPDATE case_claims SET state = 3, leased_until = NULL, fail_info = ?4, "
                      "fail_code = ?7, message = ?6 WHERE seq = ?1 AND idx = ?2 AND token = ?3 AND state = 1",
    [W_CASE_BEAT] = "UPDATE case_claims SET leased_until = ?5 WHERE seq = ?1 AND idx = ?2 AND "
                    "token = ?3 AND state = 1",
    [W_CASE_RELEASE] = "UPDATE case_claims SET state = 0, attempts = max(attempts - 1, 0), "
                       "leased_until = NULL WHERE seq = ?1 AND idx = ?2 AND token = ?3 AND "
                       "state = 1",
    /* now ?1, max attempts ?2 */
    [W_CASE_ABANDON] = "UPDATE case_claims SET state = 2, leased_until = NULL WHERE state = 1 "
                       "AND leased_until < ?1 AND attempts >= ?2",
    [W_CASE_REQUEUE] = "UPDATE case_claims SET state = 0, leased_until = NULL WHERE state = 1 "
                       "AND leased_until < ?1",
    /* job seq ?1, job token ?2: one statement, one snapshot */
    [Q_CASES_STATE] = "SELECT (SELECT count(*) FROM jobs WHERE seq = ?1 AND status = 'running' "
                      "AND attempts = ?2), (SELECT count(*) FROM job_cases WHERE seq = ?1), "
                      "(SELECT count(*) FROM case_claims WHERE seq = ?1 AND state IN (0, 1)), "
                      "b.idx, b.state, b.attempts, b.fail_info, b.message, (SELECT count(*) FROM "
                      "case_claims WHERE seq = ?1 AND state = 0), b.fail_code FROM (SELECT 1) "
                      "LEFT JOIN (SELECT idx, state, attempts, fail_info, message, fail_code FROM "
                      "case_claims "
                      "WHERE seq = ?1 AND state IN (2, 3) ORDER BY idx LIMIT 1) b ON 1",
    /* claimable work, one snapshot: queued jobs, queued cases of running jobs, and the units
     * of the queued jobs (store_insert.units: the autoscaling metric adds the cases to them) */
    [Q_CLAIMABLE] = "SELECT count(*), (SELECT count(*) FROM case_claims k JOIN jobs j ON j.seq = "
                    "k.seq WHERE k.state = 0 AND j.status = 'running'), coalesce(sum(units), 0) "
                    "FROM jobs WHERE status = 'accepted'",
    /* callbacks: the subscriptions still watching (at most ?1), by the jobs' age */
    [Q_CB_WATCHING] = "SELECT s.job_id, j.status, j.progress, s.last_decile, s.success_uri, "
                      "s.in_progress_uri, s.failed_uri FROM subscribers s JOIN jobs j ON "
                      "j.id = s.job_id WHERE s.watching = 1 ORDER BY j.seq LIMIT ?1",
    [Q_CB_COUNTS] = "SELECT state, count(*) FROM deliveries GROUP BY state",
    [W_SUB_INSERT] = "INSERT INTO subscribers (job_id, success_uri, in_progress_uri, failed_uri) "
                     "VALUES (?1, ?2, ?3, ?4)",
    /* job ?1, finish ?2, decile ?3: the event is this process's only while the subscription
     * still watches (another process on the same file may have queued it) */
    [W_CB_SUBUPDATE] = "UPDATE subscribers SET watching = CASE WHEN ?2 THEN 0 ELSE watching "
                       "END, last_decile = CASE WHEN ?3 >= 0 THEN ?3 ELSE last_decile END "
                       "WHERE job_id = ?1 AND watching = 1 AND (?3 < 0 OR last_decile < ?3)",
    [W_CB_DELIVERY] = "INSERT INTO deliveries (job_id, kind, url, body, created, deadline, "
                      "next_attempt) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?5)",
    /* claims: now ?1, at most ?2, lease ms ?3; the new next_attempt is the claim's token;
     * only a job's oldest pending delivery: one job's callbacks go out in order */
    [W_CB_DUE] = "UPDATE deliveries SET next_attempt = ?1 + ?3 WHERE seq IN (SELECT seq FROM "
                 "deliveries d WHERE state = 'pending' AND next_attempt <= ?1 AND NOT EXISTS "
                 "(SELECT 1 FROM deliveries o WHERE o.job_id = d.job_id AND o.state = 'pending' "
                 "AND o.seq < d.seq) ORDER BY next_attempt, seq LIMIT ?2) RETURNING seq, job_id, "
                 "kind, url, body, attempts, deadline, next_attempt",
    /* seq ?1, outcome ?2, error ?3, next attempt ?4, now ?5; fenced by the token ?6 */
    [W_CB_DONE] = "UPDATE deliveries SET attempts = attempts + 1, last_error = ?3, state = CASE "
                  "?2 WHEN 0 THEN 'delivered' WHEN 1 THEN 'pending' ELSE 'failed' END, "
                  "next_attempt = CASE WHEN ?2 = 1 THEN ?4 ELSE next_attempt END, finished = "
                  "CASE WHEN ?2 = 1 THEN NULL ELSE ?5 END, body = CASE WHEN ?2 = 0 THEN NULL "
                  "ELSE body END WHERE seq = ?1 AND state = 'pending' AND next_attempt = ?6",
};

struct conn {
  sqlite3 *db;
  sqlite3_stmt *stmt[Q_COUNT]; /* prepared on first use */
  struct conn *next;           /* free list of the reader pool */
};

struct sq {
  struct store base; /* first: what store_dispatch.c sees (base.be = this struct) */
  char *path;
  int sync_full;         /* durable commits use synchronous=FULL */
  int cur_full;          /* the writer's current setting (guarded by wlock) */
  pthread_mutex_t wlock; /* guards writer, cur_full */
  struct conn writer;
  pthread_mutex_t plock; /* guards pool and ckpt */
  struct conn *pool;     /* idle readers */
  sqlite3 *ckpt;         /* checkpoint connection */
  atomic_int write_failed; /* the last write transaction failed (readiness: store_writable) */
  int page_size;         /* bytes (PRAGMA page_size), for the WAL's size in frames */
  int last_nlog;         /* WAL frames at the previous store_checkpoint (idle detection) */
};

static int db_err(struct sim_err *err, sqlite3 *db, const char *what)
{
  return sim_err_set(err, SIM_E_INTERNAL, NULL, "database: %s: %s", what,
                     db ? sqlite3_errmsg(db) : "no connection");
}

/* Opens one connection with the pragmas every connection needs. */
static int conn_open(sqlite3 **out, const char *path, int sync_full, struct sim_err *err)
{
  sqlite3 *db = NULL;
  int rc = sqlite3_open_v2(path, &db,
                           SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, NULL);
  if (rc != SQLITE_OK) {
    db_err(err, db, "open");
    sqlite3_close(db);
    return -1;
  }
  /* The writer is this process's only writer: a busy timeout would only matter against another
   * process holding the file, and then failing fast (503) beats blocking a request thread. */
  sqlite3_busy_timeout(db, 0);
  /* Constant texts (no SQL is ever built from values, not even pragmas). */
  const char *pragmas =
      sync_full ? "PRAGMA foreign_keys=ON; PRAGMA synchronous=FULL; PRAGMA wal_autocheckpoint=0;"
                  " PRAGMA cache_size=-2000; PRAGMA journal_size_limit=16777216;"
                : "PRAGMA foreign_keys=ON; PRAGMA synchronous=NORMAL; PRAGMA wal_autocheckpoint=0;"
                  " PRAGMA cache_size=-2000; PRAGMA journal_size_limit=16777216;";
  /* journal_size_limit (= STORE_WAL_BOUND): a WAL that a writer restarts from its beginning is
   * cut back to this size instead of keeping its largest length on disk */
  if (sqlite3_exec(db, pragmas, NULL, NULL, NULL) != SQLITE_OK) {
    db_err(err, db, "pragmas");
    sqlite3_close(db);
    return -1;
  }
  *out = db;
  return 0;
}

static void conn_close(struct conn *c)
{
  for (int i = 0; i < Q_COUNT; i++)
    sqlite3_finalize(c->stmt[i]);
  sqlite3_close(c->db);
  memset(c, 0, sizeof *c);
}

/* The cached statement q of c, reset and unbound; NULL (err filled) if it cannot be prepared. */
static sqlite3_stmt *stmt(struct conn *c, int q, struct sim_err *err)
{
  if (!c->stmt[q]) {
    if (sqlite3_prepare_v3(c->db, sql_text[q], -1, SQLITE_PREPARE_PERSISTENT, &c->stmt[q],
                           NULL) != SQLITE_OK) {
      db_err(err, c->db, "prepare");
      return NULL;
    }
  }
  return c->stmt[q];
}

static void done(sqlite3_stmt *s)
{
  if (s) {
    sqlite3_reset(s);
    sqlite3_clear_bindings(s);
  }
}

static struct conn *reader_get(struct sq *st)
{
  pthread_mutex_lock(&st->plock);
  struct conn *c = st->pool;
  if (c)
    st->pool = c->next;
  pthread_mutex_unlock(&st->plock);
  if (c)
    return c;
  c = calloc(1, sizeof *c);
  if (!c)
    return NULL;
  if (conn_open(&c->db, st->path, st->sync_full, NULL) != 0) {
    free(c);
    return NULL;
  }
  sqlite3_exec(c->db, "PRAGMA query_only=ON", NULL, NULL, NULL);
  return c;
}

static void reader_put(struct sq *st, struct conn *c)
{
  if (!c)
    return;
  pthread_mutex_lock(&st->plock);
  c->next = st->pool;
  st->pool = c;
  pthread_mutex_unlock(&st->plock);
}

/* A reader and its cached statement q, bound to id as ?1 when id is set: the statement, or NULL
 * with err filled. Either way rend(st, *c, s) gives both back. */
static sqlite3_stmt *rbegin(struct sq *st, struct conn **c, int q, const char *id,
                            struct sim_err *err)
{
  *c = reader_get(st);
  if (!*c) {
    sim_err_set(err, SIM_E_INTERNAL, NULL, "database: no read connection");
    return NULL;
  }
  sqlite3_stmt *s = stmt(*c, q, err);
  if (s && id)
    sqlite3_bind_text(s, 1, id, -1, SQLITE_STATIC);
  return s;
}

static void rend(struct sq *st, struct conn *c, sqlite3_stmt *s)
{
  done(s);
  reader_put(st, c);
}

/* The first step of a one-row lookup s (NULL: prepared nowhere, err filled): STORE_OK a row,
 * STORE_NOT_FOUND none, STORE_ERR (err filled, what the lookup). */
static int row1(sqlite3_stmt *s, sqlite3 *db, const char *what, struct sim_err *err)
{
  if (!s)
    return STORE_ERR;
  int r = sqlite3_step(s);
  return r == SQLITE_ROW ? STORE_OK : r == SQLITE_DONE ? STORE_NOT_FOUND : db_err(err, db, what);
}

/* ---- writer transactions */

/* Takes the writer and begins a transaction. durable: the commit must survive a power loss
 * (an acknowledgement to a client: a new job, a dismissal, a parameter set) and gets
 * synchronous=FULL when so configured; worker bookkeeping (claims, progress, results) is
 * NORMAL: WAL keeps it across a process crash, and what a power loss takes back is a job
 * that runs again. */
static int wbegin(struct sq *st, int durable, struct sim_err *err)
{
  pthread_mutex_lock(&st->wlock);
  int want = durable && st->sync_full;
  if (want != st->cur_full) {
    sqlite3_exec(st->writer.db, want ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL",
                 NULL, NULL, NULL);
    st->cur_full = want;
  }
  sqlite3_stmt *s = stmt(&st->writer, W_BEGIN, err);
  int r = s ? sqlite3_step(s) : SQLITE_ERROR;
  if (r != SQLITE_DONE) {
    if (s)
      db_err(err, st->writer.db, "begin");
    done(s);
    atomic_store(&st->write_failed, 1);
    pthread_mutex_unlock(&st->wlock);
    return r == SQLITE_BUSY ? STORE_BUSY : STORE_ERR; /* busy: another process writes */
  }
  done(s);
  return STORE_OK;
}

/* Commits (ok) or rolls back, and releases the writer. STORE_OK if committed, else STORE_ERR. */
static int wend(struct sq *st, int ok, struct sim_err *err)
{
  int rc = STORE_ERR;
  sqlite3_stmt *s = stmt(&st->writer, ok ? W_COMMIT : W_ROLLBACK, err);
  if (s && sqlite3_step(s) == SQLITE_DONE)
    rc = ok ? STORE_OK : STORE_ERR;
  else if (ok)
    db_err(err, st->writer.db, "commit");
  done(s);
  if (rc != 0 && ok && sqlite3_get_autocommit(st->writer.db) == 0)
    sqlite3_exec(st->writer.db, "ROLLBACK", NULL, NULL, NULL);
  if (ok)
    atomic_store(&st->write_failed, rc != 0);
  pthread_mutex_unlock(&st->wlock);
  return rc;
}

/* ---- open / close */


static int migrate(sqlite3 *db, struct sim_err *err)
{
  sqlite3_stmt *s = NULL;
  int have = 0;
  if (sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &s, NULL) != SQLITE_OK)
    return db_err(err, db, "user_version");
  if (sqlite3_step(s) == SQLITE_ROW)
    have = sqlite3_column_int(s, 0);
  sqlite3_finalize(s);
  for (int i = 0; i < store_migration_count; i++) {
    const struct store_migration *m = &store_migrations[i];
    if (m->version <= have)
      continue;
    /* m->sql ends with its own "PRAGMA user_version=N;" (schema/embed_sql.cmake). */
    if (sqlite3_exec(db, "BEGIN IMMEDIATE", NULL, NULL, NULL) != SQLITE_OK)
      return db_err(err, db, m->name);
    if (sqlite3_exec(db, m->sql, NULL, NULL, NULL) != SQLITE_OK) {
      db_err(err, db, m->name);
      sqlite3_exec(db, "ROLLBACK", NULL, NULL, NULL);
      return -1;
    }
    if (sqlite3_exec(db, "COMMIT", NULL, NULL, NULL) != SQLITE_OK)
      return db_err(err, db, m->name);
    have = m->version;
  }
  return 0;
}

static const struct store_ops sq_ops;
static void sq_close(struct store *base);

int store_sqlite_open(struct store **out, const char *path, int sync_full, struct sim_err *err)
{
  *out = NULL;
  struct sq *st = store_backend_new(sizeof *st, &sq_ops);
  if (!st)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  st->path = strdup(path);
  st->sync_full = sync_full;
  pthread_mutex_init(&st->wlock, NULL);
  pthread_mutex_init(&st->plock, NULL);
  st->cur_full = sync_full;
  if (!st->path || conn_open(&st->writer.db, path, sync_full, err) != 0)
    goto fail;
  char *mode = NULL;
  sqlite3_stmt *s = NULL;
  if (sqlite3_prepare_v2(st->writer.db, "PRAGMA journal_mode=WAL", -1, &s, NULL) == SQLITE_OK &&
      sqlite3_step(s) == SQLITE_ROW)
    mode = strdup((const char *)sqlite3_column_text(s, 0));
  sqlite3_finalize(s);
  if (!mode || strcmp(mode, "wal") != 0) {
    free(mode);
    sim_err_set(err, SIM_E_INTERNAL, NULL, "database %s: cannot switch to WAL mode", path);
    goto fail;
  }
  free(mode);
  if (migrate(st->writer.db, err) != 0)
    goto fail;
  if (conn_open(&st->ckpt, path, sync_full, err) != 0)
    goto fail;
  st->page_size = 4096;
  if (sqlite3_prepare_v2(st->writer.db, "PRAGMA page_size", -1, &s, NULL) == SQLITE_OK &&
      sqlite3_step(s) == SQLITE_ROW)
    st->page_size = sqlite3_column_int(s, 0);
  sqlite3_finalize(s);
  *out = &st->base;
  return STORE_OK;
fail:
  sq_close(&st->base);
  return STORE_ERR;
}

static void sq_close(struct store *base)
{
  struct sq *st = base->be;
  while (st->pool) {
    struct conn *c = st->pool;
    st->pool = c->next;
    conn_close(c);
    free(c);
  }
  if (st->ckpt)
    sqlite3_close(st->ckpt);
  if (st->writer.db) {
    sqlite3_wal_checkpoint_v2(st->writer.db, NULL, SQLITE_CHECKPOINT_TRUNCATE, NULL, NULL);
    conn_close(&st->writer);
  }
  pthread_mutex_destroy(&st->wlock);
  pthread_mutex_destroy(&st->plock);
  free(st->path);
  free(st);
}

static int sq_checkpoint(struct store *base, int truncate)
{
  struct sq *st = base->be;
  int nlog = 0, nckpt = 0;
  pthread_mutex_lock(&st->plock);
  int rc = sqlite3_wal_checkpoint_v2(st->ckpt, NULL,
                                     truncate ? SQLITE_CHECKPOINT_TRUNCATE
                                              : SQLITE_CHECKPOINT_PASSIVE,
                                     &nlog, &nckpt);
  pthread_mutex_unlock(&st->plock);
  if (truncate || rc != SQLITE_OK)
    return rc == SQLITE_OK ? STORE_OK : STORE_ERR;
  /* A passive checkpoint copies frames but never resets the WAL: under continuous writes it
   * grows without end (664 MB after 30 s at saturation). Past STORE_WAL_BOUND, or once the
   * store is idle (no frame written since the last pass, and every frame copied: the file then
   * shrinks to nothing), the WAL is reset with TRUNCATE while the writer lock is held, so no
   * write can slip in; readers get STORE_CKPT_WAIT_MS to finish with the frames they use.
   * Resetting only when idle or large keeps the writer pauses rare under steady writes. */
  long long bytes = (long long)nlog * (st->page_size + 24); /* frame: header + page */
  int all_copied = nlog > 0 && nckpt == nlog && nlog == st->last_nlog;
  st->last_nlog = nlog; /* only this thread checkpoints */
  if (bytes < STORE_WAL_BOUND && !all_copied)
    return STORE_OK;
  pthread_mutex_lock(&st->wlock);
  pthread_mutex_lock(&st->plock);
  if (!all_copied)
    sqlite3_busy_timeout(st->ckpt, STORE_CKPT_WAIT_MS);
  rc = sqlite3_wal_checkpoint_v2(st->ckpt, NULL, SQLITE_CHECKPOINT_TRUNCATE, NULL, NULL);
  sqlite3_busy_timeout(st->ckpt, 0);
  pthread_mutex_unlock(&st->plock);
  pthread_mutex_unlock(&st->wlock);
  return rc == SQLITE_OK || rc == SQLITE_BUSY ? STORE_OK : STORE_ERR;
}

static int sq_ping(struct store *base)
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_PING, NULL, NULL);
  int rc = row1(s, NULL, "ping", NULL) == STORE_OK ? STORE_OK : STORE_ERR;
  rend(base->be, c, s);
  return rc;
}

static int sq_schema_version(struct store *base, int *version)
{
  struct sq *st = base->be;
  int rc = STORE_ERR;
  pthread_mutex_lock(&st->wlock);
  sqlite3_stmt *s = NULL;
  if (sqlite3_prepare_v2(st->writer.db, "PRAGMA user_version", -1, &s, NULL) == SQLITE_OK &&
      sqlite3_step(s) == SQLITE_ROW) {
    *version = sqlite3_column_int(s, 0);
    rc = STORE_OK;
  }
  sqlite3_finalize(s);
  pthread_mutex_unlock(&st->wlock);
  return rc;
}

/* Readiness of the writer: a write transaction can begin now (no other process holds the
 * write lock, busy timeout 0) and, once a write has failed, a real commit succeeds again (the
 * header's application_id, never set by the schema, rewritten with its value 0: one page
 * written), since a full disk only shows when a commit needs space. store.h's codes. */
static int sq_writable(struct store *base)
{
  struct sq *st = base->be;
  int failed = atomic_load(&st->write_failed);
  int rc = wbegin(st, 0, NULL); /* STORE_BUSY: another process holds the write lock */
  if (rc != STORE_OK)
    return rc;
  if (!failed) {
    wend(st, 0, NULL); /* nothing written: roll back */
    return STORE_OK;
  }
  int ok = sqlite3_exec(st->writer.db, "PRAGMA application_id=0", NULL, NULL, NULL) == SQLITE_OK;
  return wend(st, ok, NULL);
}

/* ---- jobs */

static char *dup_col(sqlite3_stmt *s, int i)
{
  const unsigned char *t = sqlite3_column_text(s, i);
  return t ? strdup((const char *)t) : NULL;
}

/* ---- inputs stored compactly: gzip (RFC 1952) of the JSON text when that is smaller. The
 * column keeps TEXT affinity; a gzip value is a BLOB starting 1f 8b (JSON text never does), so
 * rows written before this are read as they are. Resolved inputs carry every field with 17
 * significant digits per real: stored as text they took 2.3 times the request body. Level 1:
 * on a 3,000-point upload (88 KB of resolved inputs) it gives 0.47 of the text in ~5 ms where
 * level 6 gives 0.43 in ~24 ms (2-core test machine under load); and the packing happens in
 * the submitting thread (store_insert.be_buf), never while the writer lock is held. */

static void *inputs_pack(const char *text, size_t *n)
{
  size_t len = strlen(text);
  *n = 0;
  if (len < 128)
    return NULL; /* gzip's 18 bytes of framing would not pay */
  void *out = gz_deflate(text, len, 1, n);
  if (out && *n >= len) {
    free(out);
    *n = 0;
    return NULL;
  }
  return out;
}

/* Column i as inputs text (inflated when stored as gzip); malloc'd, NULL on failure. */
static char *inputs_col(sqlite3_stmt *s, int i)
{
  const unsigned char *b = sqlite3_column_blob(s, i);
  int n = sqlite3_column_bytes(s, i);
  if (sqlite3_column_type(s, i) != SQLITE_BLOB || n < 2 || b[0] != 0x1f || b[1] != 0x8b)
    return dup_col(s, i);
  size_t len;
  return gz_inflate(b, (size_t)n, 0, &len);
}

static void copy_col(char *dst, size_t n, sqlite3_stmt *s, int i)
{
  const unsigned char *t = sqlite3_column_text(s, i);
  snprintf(dst, n, "%s", t ? (const char *)t : "");
}

static void job_from_row(sqlite3_stmt *s, struct store_job *j)
{
  memset(j, 0, sizeof *j);
  j->seq = sqlite3_column_int64(s, 0);
  copy_col(j->id, sizeof j->id, s, 1);
  copy_col(j->process, sizeof j->process, s, 2);
  j->status = store_status_parse((const char *)sqlite3_column_text(s, 3));
  j->created = sqlite3_column_int64(s, 4);
  j->started = sqlite3_column_int64(s, 5);
  j->finished = sqlite3_column_int64(s, 6);
  j->updated = sqlite3_column_int64(s, 7);
  j->progress = sqlite3_column_int(s, 8);
  j->attempts = sqlite3_column_int(s, 9);
  j->priority = sqlite3_column_int(s, 10);
  j->message = dup_col(s, 11);
  j->tags = dup_col(s, 12);
  copy_col(j->etag, sizeof j->etag, s, 13);
}

static int sq_recover(struct store *base, int max_attempts, int *requeued, int *failed,
                  struct sim_err *err)
{
  struct sq *st = base->be;
  *requeued = *failed = 0;
  if (wbegin(st, 1, err) != 0)
    return STORE_ERR;
  sqlite3 *db = st->writer.db;
  int ok = 1;
  sqlite3_stmt *f = NULL, *r = NULL;
  if (sqlite3_prepare_v2(db,
                         "UPDATE jobs SET status = 'failed', finished = ?2, updated = ?2, "
                         "fail_code = 'abandoned', fail_info = NULL, fail_attempts = ?1, "
                         "message = 'abandoned after ' || attempts || ' attempts: "
                         "the server stopped while the job was running' "
                         "WHERE status = 'running' AND attempts >= ?1",
                         -1, &f, NULL) != SQLITE_OK ||
      sqlite3_prepare_v2(db,
                         "UPDATE jobs SET status = 'accepted', progress = 0, updated = ?1, "
                         "message = 'queued again after a server restart' "
                         "WHERE status = 'running'",
                         -1, &r, NULL) != SQLITE_OK) {
    db_err(err, db, "recover");
    ok = 0;
    goto out;
  }
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  int64_t now = (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
  sqlite3_bind_int(f, 1, max_attempts);
  sqlite3_bind_int64(f, 2, now);
  if (sqlite3_step(f) != SQLITE_DONE) {
    db_err(err, db, "recover");
    ok = 0;
    goto out;
  }
  *failed = sqlite3_changes(db);
  sqlite3_bind_int64(r, 1, now);
  if (sqlite3_step(r) != SQLITE_DONE) {
    db_err(err, db, "recover");
    ok = 0;
    goto out;
  }
  *requeued = sqlite3_changes(db);
  /* the cases this process was running when it stopped (the only one on the file) */
  if (sqlite3_exec(db, "UPDATE case_claims SET state = 0, leased_until = NULL WHERE state = 1",
                   NULL, NULL, NULL) != SQLITE_OK) {
    db_err(err, db, "recover cases");
    ok = 0;
  }
out:
  sqlite3_finalize(f);
  sqlite3_finalize(r);
  return wend(st, ok, err);
}

/* Inserts one job and its tags inside the caller's transaction. */
static int insert_one(struct sq *st, const struct store_insert *in, struct sim_err *err)
{
  sqlite3_stmt *s = stmt(&st->writer, W_JOB_INSERT, err);
  if (!s)
    return -1;
  sqlite3_bind_text(s, 1, in->id, -1, SQLITE_STATIC);
  sqlite3_bind_text(s, 2, in->process, -1, SQLITE_STATIC);
  if (in->be_buf)
    sqlite3_bind_blob(s, 3, in->be_buf, (int)in->be_len, SQLITE_STATIC);
  else
    sqlite3_bind_text(s, 3, in->inputs, -1, SQLITE_STATIC);
  sqlite3_bind_text(s, 4, in->tags_text ? in->tags_text : "[]", -1, SQLITE_STATIC);
  sqlite3_bind_int(s, 5, in->priority);
  sqlite3_bind_int64(s, 6, in->now);
  sqlite3_bind_int64(s, 7, in->units); /* >= 1 (store_dispatch.c) */
  int r = sqlite3_step(s);
  done(s);
  if (r != SQLITE_DONE)
    return db_err(err, st->writer.db, "insert job");
  int64_t seq = sqlite3_last_insert_rowid(st->writer.db);
  size_t i;
  json_t *t;
  json_array_foreach(in->tags, i, t)
  {
    s = stmt(&st->writer, W_TAG_INSERT, err);
    if (!s)
      return -1;
    sqlite3_bind_text(s, 1, json_string_value(t), -1, SQLITE_STATIC);
    sqlite3_bind_int64(s, 2, seq);
    r = sqlite3_step(s);
    done(s);
    if (r != SQLITE_DONE)
      return db_err(err, st->writer.db, "insert tag");
  }
  if (in->sub_success || in->sub_progress || in->sub_failed) {
    if (!(s = stmt(&st->writer, W_SUB_INSERT, err)))
      return -1;
    sqlite3_bind_text(s, 1, in->id, -1, SQLITE_STATIC);
    sqlite3_bind_text(s, 2, in->sub_success, -1, SQLITE_STATIC);
    sqlite3_bind_text(s, 3, in->sub_progress, -1, SQLITE_STATIC);
    sqlite3_bind_text(s, 4, in->sub_failed, -1, SQLITE_STATIC);
    r = sqlite3_step(s);
    done(s);
    if (r != SQLITE_DONE)
      return db_err(err, st->writer.db, "insert subscriber");
  }
  return 0;
}

/* Packs the inputs (store_impl.h: insert_prepare), outside the writer lock. */
static void sq_insert_prepare(struct store *base, struct store_insert *in)
{
  (void)base;
  in->be_buf = inputs_pack(in->inputs, &in->be_len);
}

/* n inserts in one transaction (store_impl.h: insert_batch; the group commit is
 * store_dispatch.c's). */
static int sq_insert_batch(struct store *base, struct store_insert *in, int n,
                           struct sim_err *err)
{
  struct sq *st = base->be;
  if (wbegin(st, 1, err) != 0)
    return STORE_ERR;
  int ok = 1;
  for (int k = 0; ok && in && k < n; k++, in = in->next)
    ok = insert_one(st, in, err) == 0;
  return wend(st, ok, err);
}

static int sq_job_get(struct store *base, const char *id, struct store_job *out,
                      struct sim_err *err)
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_JOB_GET, id, err);
  int rc = row1(s, c ? c->db : NULL, "get job", err);
  if (rc == STORE_OK)
    job_from_row(s, out);
  rend(base->be, c, s);
  return rc;
}

/* A claim on the writer in a transaction of its own: out (size bytes) zeroed, q (now ?1, lease
 * ?2 ms) takes at most one row, read into out by take(st, s, out, err) (STORE_OK, or STORE_ERR
 * with err filled); STORE_NOT_FOUND when q took none; STORE_ERR (err filled, what the claim),
 * and then take(st, NULL, out, NULL) frees what it had read. */
typedef int (*take_fn)(struct sq *st, sqlite3_stmt *s, void *out, struct sim_err *err);
static int wclaim(struct sq *st, int q, int64_t now, take_fn take, void *out, size_t size,
                  const char *what, struct sim_err *err)
{
  memset(out, 0, size);
  if (wbegin(st, 0, err) != STORE_OK)
    return STORE_ERR;
  int rc = STORE_ERR, took = 0;
  sqlite3_stmt *s = stmt(&st->writer, q, err);
  if (s) {
    sqlite3_bind_int64(s, 1, now);
    sqlite3_bind_int64(s, 2, st->base.lease_ms);
    int r = sqlite3_step(s);
    if (r == SQLITE_ROW) {
      rc = take(st, s, out, err);
      took = 1;
      r = sqlite3_step(s); /* runs the statement to completion */
    } else if (r == SQLITE_DONE) {
      rc = STORE_NOT_FOUND;
    }
    if (r != SQLITE_DONE)
      rc = db_err(err, st->writer.db, what);
  }
  done(s);
  if (wend(st, rc >= 0, err) != STORE_OK)
    rc = STORE_ERR;
  if (rc != STORE_OK && took)
    take(st, NULL, out, NULL);
  return rc;
}

static int take_job(struct sq *st, sqlite3_stmt *s, void *p, struct sim_err *err)
{
  struct store_claim *out = p;
  (void)st;
  if (!s) {
    store_claim_clear(out);
    return STORE_ERR;
  }
  out->seq = sqlite3_column_int64(s, 0);
  copy_col(out->id, sizeof out->id, s, 1);
  copy_col(out->process, sizeof out->process, s, 2);
  out->inputs = inputs_col(s, 3);
  out->attempts = sqlite3_column_int(s, 4);
  out->token = out->attempts;
  out->units = sqlite3_column_int64(s, 5);
  return out->inputs ? STORE_OK : sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
}

/* One claim per transaction (SQLite's commits are cheap: the single writer, no network). */
static int sq_job_claim(struct store *base, int64_t now, struct store_claim *out, int max, int *n,
                        struct sim_err *err)
{
  int rc = STORE_OK;
  while (*n < max &&
         (rc = wclaim(base->be, W_CLAIM, now, take_job, &out[*n], sizeof *out, "claim", err)) ==
             STORE_OK)
    (*n)++;
  return *n > 0 ? STORE_OK : rc;
}

/* A fenced write's changes as a store_rc: STORE_OK written, STORE_REFUSED refused. */
static int fenced(int changes)
{
  return changes < 0 ? STORE_ERR : changes > 0 ? STORE_OK : STORE_REFUSED;
}

/* ---- typed statement parameters: PRM(PI(seq), PS(text), PB(bytes, n), ...) binds ?1, ?2, ...
 * in that order (an integer, a text or NULL, a blob); a statement ignores those it does not name */
struct pv {
  char t;        /* 'i', 's', 'b'; 0 ends the list */
  int64_t i;     /* 'i' */
  const void *p; /* 's' (NUL-terminated, NULL = SQL NULL), 'b' */
  size_t len;    /* 'b' */
};
#define PI(x) {.t = 'i', .i = (int64_t)(x)}
#define PS(x) {.t = 's', .p = (x)}
#define PB(x, n) {.t = 'b', .p = (x), .len = (n)}
#define PRM(...) ((const struct pv[]){__VA_ARGS__, {0}})

static void bind_pv(sqlite3_stmt *s, const struct pv *v)
{
  for (int k = 1; v->t; v++, k++) {
    if (v->t == 'i')
      sqlite3_bind_int64(s, k, v->i);
    else if (v->t == 's')
      sqlite3_bind_text(s, k, v->p, -1, SQLITE_STATIC);
    else
      sqlite3_bind_blob64(s, k, v->p, v->len, SQLITE_STATIC);
  }
}

/* Runs q on the writer, bound to v, inside the open transaction: the rows it changed (a write)
 * or its first column (a SELECT count(*)), or -1 with err filled. */
static int wrun(struct sq *st, int q, const struct pv *v, struct sim_err *err)
{
  sqlite3_stmt *s = stmt(&st->writer, q, err);
  if (!s)
    return -1;
  bind_pv(s, v);
  int r = sqlite3_step(s), n = -1;
  if (r == SQLITE_DONE)
    n = sqlite3_changes(st->writer.db);
  else if (r == SQLITE_ROW)
    n = sqlite3_column_int(s, 0);
  else
    db_err(err, st->writer.db, "write");
  done(s);
  return n;
}

/* One-statement write (bound to v) in its own transaction. Returns changes or -1. */
static int wexec(struct sq *st, int durable, int q, const struct pv *v, struct sim_err *err)
{
  if (wbegin(st, durable, err) != STORE_OK)
    return -1;
  int n = wrun(st, q, v, err);
  return wend(st, n >= 0, err) != STORE_OK ? -1 : n;
}

static int sq_job_progress(struct store *base, int64_t seq, int64_t token, int percent, int64_t now)
{
  int n = wexec(base->be, 0, W_PROGRESS, PRM(PI(seq), PI(percent), PI(now), PI(token)), NULL);
  return n < 0 ? STORE_ERR : STORE_OK;
}

/* An outcome write, idempotent for the lease holder: q (fenced by the token) in a write
 * transaction; when it changed nothing, q_landed (the same parameters) says whether the same
 * outcome is stored under the same token already (an earlier try whose reply was lost: 1,
 * success) or not (0: refused). Returns that, or -1. */
static int wexec_landed(struct sq *st, int q, int q_landed, const struct pv *v,
                        struct sim_err *err)
{
  if (wbegin(st, 0, err) != STORE_OK)
    return -1;
  int n = wrun(st, q, v, err);
  if (n == 0 && (n = wrun(st, q_landed, v, err)) > 0)
    n = 1;
  return wend(st, n >= 0, err) != STORE_OK ? -1 : n;
}

static int sq_job_succeed(struct store *base, int64_t seq, int64_t token, const void *gz,
                          size_t gz_len, size_t raw_len, const char *etag, int64_t now,
                          struct sim_err *err)
{
  return fenced(wexec_landed(base->be, W_SUCCEED, W_SUCCEED_LANDED,
                             PRM(PI(seq), PI(now), PB(gz, gz_len), PI(raw_len), PS(etag),
                                 PI(token)),
                             err));
}

static int sq_job_fail(struct store *base, int64_t seq, int64_t token, const char *code,
                       const char *info, const char *message, int64_t now, struct sim_err *err)
{
  return fenced(wexec_landed(base->be, W_FAIL, W_FAIL_LANDED,
                             PRM(PI(seq), PI(now), PS(code), PS(message), PI(token), PS(info)),
                             err));
}

static int sq_job_requeue(struct store *base, int64_t seq, int64_t token, int64_t now,
                          struct sim_err *err)
{
  return fenced(wexec(base->be, 0, W_REQUEUE, PRM(PI(seq), PI(now), PI(token)), err));
}

static int sq_job_dismiss(struct store *base, const char *id, int64_t now, int *prev,
                      struct sim_err *err)
{
  struct sq *st = base->be;
  if (wbegin(st, 1, err) != 0)
    return STORE_ERR;
  int rc = STORE_ERR;
  sqlite3_stmt *s = stmt(&st->writer, W_STATUS_GET, err);
  if (!s)
    goto out;
  sqlite3_bind_text(s, 1, id, -1, SQLITE_STATIC);
  int r = sqlite3_step(s);
  if (r == SQLITE_DONE) {
    rc = STORE_NOT_FOUND;
    goto out;
  }
  if (r != SQLITE_ROW) {
    db_err(err, st->writer.db, "dismiss");
    goto out;
  }
  *prev = store_status_parse((const char *)sqlite3_column_text(s, 0));
  done(s);
  s = NULL;
  if (*prev == STORE_DISMISSED) {
    rc = STORE_OK;
    goto out;
  }
  s = stmt(&st->writer, W_DISMISS, err);
  if (!s)
    goto out;
  sqlite3_bind_text(s, 1, id, -1, SQLITE_STATIC);
  sqlite3_bind_int64(s, 2, now);
  if (sqlite3_step(s) != SQLITE_DONE) {
    db_err(err, st->writer.db, "dismiss");
    goto out;
  }
  rc = STORE_OK;
out:
  done(s);
  if (wend(st, rc >= 0, err) != 0)
    return STORE_ERR;
  return rc;
}

/* bytes 0: everything but the gzip bytes (store_result_meta) */
static int result_read(struct sq *st, const char *id, int bytes, struct store_result *out,
                       struct sim_err *err)
{
  memset(out, 0, sizeof *out);
  struct conn *c;
  sqlite3_stmt *s = rbegin(st, &c, bytes ? Q_RESULT_GET : Q_RESULT_META, id, err);
  int rc = row1(s, c ? c->db : NULL, "get result", err);
  if (rc != STORE_OK)
    goto out;
  out->status = store_status_parse((const char *)sqlite3_column_text(s, 0));
  const void *blob = sqlite3_column_blob(s, 1);
  int n = sqlite3_column_bytes(s, 1);
  if (blob && n > 0) {
    out->gz = malloc((size_t)n);
    if (!out->gz) {
      rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
      goto out;
    }
    memcpy(out->gz, blob, (size_t)n);
    out->gz_len = (size_t)n;
  }
  out->raw_len = (size_t)sqlite3_column_int64(s, 2);
  copy_col(out->etag, sizeof out->etag, s, 3);
  out->problem = dup_col(s, 4); /* the members: store_dispatch.c builds the document */
  copy_col(out->process, sizeof out->process, s, 5);
  copy_col(out->fail_code, sizeof out->fail_code, s, 6);
  out->fail_attempts = sqlite3_column_int(s, 7);
  out->fail_message = dup_col(s, 8);
out:
  rend(st, c, s);
  if (rc < 0)
    store_result_clear(out);
  return rc;
}

static int sq_result_get(struct store *base, const char *id, struct store_result *out,
                         struct sim_err *err)
{
  return result_read(base->be, id, 1, out, err);
}

static int sq_result_meta(struct store *base, const char *id, struct store_result *out,
                          struct sim_err *err)
{
  return result_read(base->be, id, 0, out, err);
}

static int sq_job_inputs(struct store *base, const char *id, char **process, char **inputs,
                         struct sim_err *err)
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_INPUTS_GET, id, err);
  int rc = row1(s, c ? c->db : NULL, "get inputs", err);
  if (rc == STORE_OK) {
    *process = dup_col(s, 0);
    *inputs = inputs_col(s, 1);
    if (!*process || !*inputs)
      rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  }
  rend(base->be, c, s);
  return rc; /* store_dispatch.c frees both on failure */
}

static int sq_counts(struct store *base, int64_t counts[STORE_NSTATUS])
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_COUNTS, NULL, NULL);
  int r = SQLITE_ERROR;
  while (s && (r = sqlite3_step(s)) == SQLITE_ROW) {
    int k = store_status_parse((const char *)sqlite3_column_text(s, 0));
    if (k >= 0)
      counts[k] = sqlite3_column_int64(s, 1);
  }
  rend(base->be, c, s);
  return r == SQLITE_DONE ? STORE_OK : STORE_ERR;
}

/* ---- parameter sets */

static int sq_pset_insert(struct store *base, const char *id, const char *kind, const char *name,
                      const char *values, int64_t now, struct sim_err *err)
{
  int n = wexec(base->be, 1, W_PSET_INSERT, PRM(PS(id), PS(kind), PS(name), PS(values), PI(now)),
                err);
  return n == 1 ? STORE_OK : STORE_ERR;
}

static json_t *pset_from_row(sqlite3_stmt *s)
{
  json_t *vals = json_loads((const char *)sqlite3_column_text(s, 3), 0, NULL);
  return json_pack("{s:s, s:s, s:s, s:o, s:I}", "id", sqlite3_column_text(s, 0), "kind",
                   sqlite3_column_text(s, 1), "name", sqlite3_column_text(s, 2), "values",
                   vals ? vals : json_null(), "created",
                   (json_int_t)sqlite3_column_int64(s, 4));
}

static int sq_pset_get(struct store *base, const char *id, json_t **out, struct sim_err *err)
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_PSET_GET, id, err);
  int rc = row1(s, c ? c->db : NULL, "get parameter set", err);
  if (rc == STORE_OK && !(*out = pset_from_row(s)))
    rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  rend(base->be, c, s);
  return rc;
}

static int sq_pset_list(struct store *base, json_t **out, struct sim_err *err)
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_PSET_LIST, NULL, err);
  json_t *arr = s ? json_array() : NULL;
  int r = SQLITE_ERROR;
  while (arr && (r = sqlite3_step(s)) == SQLITE_ROW)
    json_array_append_new(arr, pset_from_row(s));
  if (r != SQLITE_DONE) {
    if (arr)
      db_err(err, c->db, "list parameter sets");
    json_decref(arr);
    arr = NULL;
  }
  rend(base->be, c, s);
  *out = arr;
  return arr ? STORE_OK : STORE_ERR;
}

static int sq_pset_delete(struct store *base, const char *id, struct sim_err *err)
{
  int n = wexec(base->be, 1, W_PSET_DELETE, PRM(PS(id)), err);
  return n < 0 ? -1 : n == 0 ? 1 : 0;
}

/* ---- the OGC job list: filters and paging in SQL (store_job_query)
 *
 * Fixed statements (Q_JOBQ.., JOBQ_VARIANTS variants of JOBQ_N: JOBQ_SQL) share the filter
 * clause JOBQ_WHERE; every value is bound; jobq() picks the variant whose index leads.
 * Indexes (schema/002_job_list.sql): jobs_status_seq (status), jobs_process (process),
 * jobs_created (datetime), job_tags' primary key (tag); the page itself walks seq, the primary
 * key, from the cursor. */

/* Binds the filter (?1..?7) and the statuses / processes as JSON arrays (their text in js). */
static int bind_filter(sqlite3_stmt *s, const struct store_job_filter *f, char **js)
{
  if (store_filter_json(f, js) != 0)
    return -1;
  sqlite3_bind_text(s, 1, js[0], -1, SQLITE_STATIC);
  sqlite3_bind_text(s, 2, js[1], -1, SQLITE_STATIC);
  if (f->tag)
    sqlite3_bind_text(s, 3, f->tag, -1, SQLITE_STATIC);
  sqlite3_bind_int64(s, 4, f->has_created_min ? f->created_min : INT64_MIN);
  sqlite3_bind_int64(s, 5, f->has_created_max ? f->created_max : INT64_MAX);
  if (f->has_min_duration || f->has_max_duration) {
    sqlite3_bind_int64(s, 6, f->has_min_duration ? f->min_duration : 0);
    sqlite3_bind_int64(s, 7, f->has_max_duration ? f->max_duration : INT64_MAX);
  }
  return 0;
}

/* The statement k (JOBQ_*) of the variant that lets the most selective filter's index lead:
 * statuses without `successful` (most jobs end successful, so such a filter is narrow), then
 * chosen processes, then a datetime bound, then any status filter; otherwise none (the page
 * walks the primary key). */
static int jobq(const struct store_job_filter *f, int k)
{
  unsigned ok_bit = 1u << STORE_SUCCESSFUL, all = (1u << STORE_NSTATUS) - 1;
  int status = f->status_mask && f->status_mask != all;
  int v = status && !(f->status_mask & ok_bit)           ? 0
          : !f->process_all                              ? 1
          : f->has_created_min || f->has_created_max     ? 2
          : status                                       ? 0
                                                         : 3;
  return Q_JOBQ + JOBQ_N * v + k;
}

/* One integer from a JOBQ_COUNT / _OLDER / _NEWER statement (seq bound v for the last two). */
static int query_int(struct conn *c, int k, const struct store_job_filter *f, int64_t v,
                     int64_t *out, struct sim_err *err)
{
  sqlite3_stmt *s = stmt(c, jobq(f, k), err);
  if (!s)
    return -1;
  char *js[2] = {NULL, NULL};
  int rc = -1;
  if (bind_filter(s, f, js) != 0) {
    sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
    goto out;
  }
  if (k != JOBQ_COUNT)
    sqlite3_bind_int64(s, 8, v);
  if (sqlite3_step(s) == SQLITE_ROW) {
    *out = sqlite3_column_int64(s, 0);
    rc = 0;
  } else {
    db_err(err, c->db, "job list count");
  }
out:
  done(s);
  free(js[0]);
  free(js[1]);
  return rc;
}

static int sq_job_query(struct store *base, const struct store_job_filter *f, store_job_fn fn,
                    void *ud, int64_t *matched, int *older, int *newer, int64_t *first,
                    int64_t *last, struct sim_err *err)
{
  struct sq *st = base->be;
  *matched = 0;
  *older = *newer = 0;
  *first = *last = 0;
  struct conn *c = reader_get(st);
  if (!c)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "database: no read connection");
  int rc = STORE_ERR, n = 0;
  sqlite3_stmt *s = NULL;
  char *js[2] = {NULL, NULL};
  struct store_job *rows = calloc((size_t)f->limit, sizeof *rows);
  if (!rows) {
    sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
    goto out;
  }
  /* one read transaction: the page, the count and the neighbours see the same snapshot */
  if (sqlite3_exec(c->db, "BEGIN", NULL, NULL, NULL) != SQLITE_OK) {
    db_err(err, c->db, "begin job list");
    goto out;
  }
  int asc = f->after > 0 && f->before <= 0; /* the previous page: the rows just above `after` */
  s = stmt(c, jobq(f, asc ? JOBQ_ASC : JOBQ_DESC), err);
  if (!s)
    goto end;
  if (bind_filter(s, f, js) != 0) {
    sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
    goto end;
  }
  sqlite3_bind_int64(s, 8, asc ? f->after : (f->before > 0 ? f->before : INT64_MAX));
  sqlite3_bind_int(s, 9, f->limit);
  int r = SQLITE_DONE;
  while (n < f->limit && (r = sqlite3_step(s)) == SQLITE_ROW)
    job_from_row(s, &rows[n++]);
  if (n < f->limit && r != SQLITE_DONE) {
    db_err(err, c->db, "list jobs");
    goto end;
  }
  done(s);
  s = NULL;
  if (asc) /* newest first */
    for (int i = 0; i < n / 2; i++) {
      struct store_job t = rows[i];
      rows[i] = rows[n - 1 - i];
      rows[n - 1 - i] = t;
    }
  if (query_int(c, JOBQ_COUNT, f, 0, matched, err) != 0)
    goto end;
  int64_t e = 0;
  if (n > 0) {
    *first = rows[0].seq;
    *last = rows[n - 1].seq;
    if (query_int(c, JOBQ_OLDER, f, *last, &e, err) != 0)
      goto end;
    *older = e != 0;
    if (query_int(c, JOBQ_NEWER, f, *first, &e, err) != 0)
      goto end;
    *newer = e != 0;
  } else if (f->before > 0) { /* an empty page past the end: a way back if rows lie above */
    if (query_int(c, JOBQ_NEWER, f, f->before - 1, &e, err) != 0)
      goto end;
    *newer = e != 0;
  } else if (f->after > 0) {
    if (query_int(c, JOBQ_OLDER, f, f->after + 1, &e, err) != 0)
      goto end;
    *older = e != 0;
  }
  rc = STORE_OK;
end:
  done(s);
  sqlite3_exec(c->db, "COMMIT", NULL, NULL, NULL);
  for (int i = 0; i < n; i++) {
    if (rc == 0 && fn(ud, &rows[i]) != 0) {
      sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
      rc = STORE_ERR;
    }
    store_job_clear(&rows[i]);
  }
out:
  free(js[0]);
  free(js[1]);
  free(rows);
  reader_put(st, c);
  return rc;
}

/* ---- callbacks: subscriptions and deliveries (schema/003_callbacks.sql), read and written by
 * the sender thread only (server/srv_callback.c) */

static int sq_cb_watching(struct store *base, struct store_watch *out, int max, int *n,
                          struct sim_err *err)
{
  *n = 0;
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_CB_WATCHING, NULL, err);
  if (s)
    sqlite3_bind_int(s, 1, max);
  while (s && *n < max && sqlite3_step(s) == SQLITE_ROW) {
    struct store_watch *w = &out[(*n)++];
    *w = (struct store_watch){
        .status = store_status_parse((const char *)sqlite3_column_text(s, 1)),
        .progress = sqlite3_column_int(s, 2), .last_decile = sqlite3_column_int(s, 3),
        .success_uri = dup_col(s, 4), .in_progress_uri = dup_col(s, 5),
        .failed_uri = dup_col(s, 6)};
    copy_col(w->job_id, sizeof w->job_id, s, 0);
  }
  rend(base->be, c, s);
  return s ? STORE_OK : STORE_ERR;
}

static int sq_cb_queue(struct store *base, const char *job_id, const char *kind, const char *url,
                       const char *body, int64_t now, int64_t deadline, int finish, int decile,
                       struct sim_err *err)
{
  struct sq *st = base->be;
  if (wbegin(st, 1, err) != STORE_OK)
    return STORE_ERR;
  /* the subscription first: the event is this process's only if it still watches */
  int taken = wrun(st, W_CB_SUBUPDATE, PRM(PS(job_id), PI(finish), PI(decile)), err);
  int ok = taken >= 0 && (taken == 0 || !url ||
                          wrun(st, W_CB_DELIVERY,
                               PRM(PS(job_id), PS(kind), PS(url), PS(body ? body : "{}"),
                                   PI(now), PI(deadline)),
                               err) >= 0);
  return wend(st, ok, err) != STORE_OK || !ok ? STORE_ERR : STORE_OK;
}

/* Claims due deliveries under the writer (store.h): next_attempt moves to now + lease_ms, the
 * claim's token. */
static int sq_cb_due(struct store *base, int64_t now, int64_t lease_ms,
                     struct store_delivery *out, int max, int *n, struct sim_err *err)
{
  struct sq *st = base->be;
  *n = 0;
  if (wbegin(st, 0, err) != STORE_OK)
    return STORE_ERR;
  int r = SQLITE_ERROR;
  sqlite3_stmt *s = stmt(&st->writer, W_CB_DUE, err);
  if (s) {
    sqlite3_bind_int64(s, 1, now);
    sqlite3_bind_int(s, 2, max);
    sqlite3_bind_int64(s, 3, lease_ms);
  }
  while (s && (r = sqlite3_step(s)) == SQLITE_ROW) {
    if (*n >= max)
      continue;
    struct store_delivery *d = &out[(*n)++];
    memset(d, 0, sizeof *d);
    d->seq = sqlite3_column_int64(s, 0);
    copy_col(d->job_id, sizeof d->job_id, s, 1);
    copy_col(d->kind, sizeof d->kind, s, 2);
    d->url = dup_col(s, 3);
    d->body = dup_col(s, 4);
    d->attempts = sqlite3_column_int(s, 5);
    d->deadline = sqlite3_column_int64(s, 6);
    d->token = sqlite3_column_int64(s, 7);
  }
  if (s && r != SQLITE_DONE)
    db_err(err, st->writer.db, "claim due deliveries");
  done(s);
  int ok = r == SQLITE_DONE;
  if (wend(st, ok, err) != STORE_OK || !ok) {
    for (int i = 0; i < *n; i++)
      store_delivery_clear(&out[i]);
    *n = 0;
    return STORE_ERR;
  }
  return STORE_OK;
}

static int sq_cb_done(struct store *base, int64_t seq, int64_t token, int outcome,
                      int64_t next_attempt, const char *error, int64_t now, struct sim_err *err)
{
  /* an attempt lost in a crash is only made again: not a durable write */
  return fenced(wexec(base->be, 0, W_CB_DONE,
                      PRM(PI(seq), PI(outcome), PS(error), PI(next_attempt), PI(now), PI(token)),
                      err));
}

static int sq_cb_counts(struct store *base, int64_t counts[3])
{
  counts[0] = counts[1] = counts[2] = 0;
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_CB_COUNTS, NULL, NULL);
  while (s && sqlite3_step(s) == SQLITE_ROW) {
    const char *k = (const char *)sqlite3_column_text(s, 0);
    int i = !strcmp(k, "pending") ? 0 : !strcmp(k, "delivered") ? 1 : 2;
    counts[i] = sqlite3_column_int64(s, 1);
  }
  rend(base->be, c, s);
  return s ? STORE_OK : STORE_ERR;
}

/* ---- cases of a job (schema/004_job_cases.sql) */

static int sq_case_put(struct store *base, int64_t seq, int64_t token, size_t idx, const char *part,
                       int64_t now, struct sim_err *err)
{
  return fenced(
      wexec(base->be, 0, W_CASE_PUT, PRM(PI(seq), PI(idx), PS(part), PI(now), PI(token)), err));
}

static int sq_cases_get(struct store *base, int64_t seq, json_t *parts, size_t *loaded,
                        struct sim_err *err)
{
  *loaded = 0;
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_CASES_GET, NULL, err);
  int r = SQLITE_ERROR;
  if (s)
    sqlite3_bind_int64(s, 1, seq);
  while (s && (r = sqlite3_step(s)) == SQLITE_ROW) {
    sqlite3_int64 idx = sqlite3_column_int64(s, 0);
    const char *text = (const char *)sqlite3_column_text(s, 1);
    if (idx < 0 || (size_t)idx >= json_array_size(parts) || !text)
      continue; /* not a case of these inputs: ignored, the case runs again */
    json_t *part = json_loads(text, JSON_REJECT_DUPLICATES, NULL);
    if (part && json_array_set_new(parts, (size_t)idx, part) == 0)
      (*loaded)++;
  }
  if (s && r != SQLITE_DONE)
    db_err(err, c->db, "get cases");
  rend(base->be, c, s);
  return r == SQLITE_DONE ? STORE_OK : STORE_ERR;
}

/* ---- leases (schema/005_leases.sql) */

static int sq_job_heartbeat(struct store *base, int64_t seq, int64_t token, int64_t now,
                            struct sim_err *err)
{
  return fenced(
      wexec(base->be, 0, W_HEARTBEAT, PRM(PI(seq), PI(token), PI(now + base->lease_ms)), err));
}

static int sq_reap(struct store *base, int64_t now, int max_attempts, int *requeued, int *failed,
                   struct sim_err *err)
{
  struct sq *st = base->be;
  *requeued = *failed = 0;
  if (wbegin(st, 0, err) != 0)
    return STORE_ERR;
  int n[2] = {0, 0}, ok = 0; /* failed, re-queued */
  sqlite3_stmt *s = stmt(&st->writer, W_REAP, err);
  if (s) {
    sqlite3_bind_int64(s, 1, now);
    sqlite3_bind_int64(s, 2, max_attempts);
    int r;
    while ((r = sqlite3_step(s)) == SQLITE_ROW)
      n[strcmp((const char *)sqlite3_column_text(s, 0), "failed") != 0]++;
    if (!(ok = r == SQLITE_DONE))
      db_err(err, st->writer.db, "reap");
  }
  done(s);
  if (wend(st, ok, err) != 0)
    return STORE_ERR;
  *failed = n[0];
  *requeued = n[1];
  return STORE_OK;
}

/* SQLite has no notifications: the caller polls. */
static int sq_wait_work(struct store *base, int timeout_ms)
{
  (void)base;
  (void)timeout_ms;
  return STORE_ERR;
}

/* ---- case claims (schema/006_case_claims.sql; store.h) */

/* Runs q (bound by bind_caseclaim from a) on the writer inside an open transaction: changes,
 * or -1 with err filled. */
/* A case statement's parameters: seq ?1, idx ?2, token ?3, text ?4, now ?5, text ?6 (each
 * statement uses the ones it names) */
#define CASE_PRM(seq, idx, token, t4, now, t6)                                                 \
  PRM(PI(seq), PI(idx), PI(token), PS(t4), PI(now), PS(t6))

static int sq_cases_open(struct store *base, int64_t seq, int64_t job_token, size_t n,
                         int64_t now, int *opened, struct sim_err *err)
{
  struct sq *st = base->be;
  if (wbegin(st, 0, err) != 0)
    return STORE_ERR;
  int h = wrun(st, W_JOB_HELD, PRM(PI(seq), PI(job_token)), err);
  int k = h > 0 ? wrun(st, W_CASES_OPEN, PRM(PI(seq), PI(n)), err) : 0;
  if (wend(st, h >= 0 && k >= 0, err) != 0 || h < 0 || k < 0)
    return STORE_ERR;
  *opened = k;
  return h > 0 ? STORE_OK : STORE_REFUSED;
}

/* The claimed case (seq, idx, token) and its job's id, process, inputs and start. */
static int take_case(struct sq *st, sqlite3_stmt *s, void *p, struct sim_err *err)
{
  struct store_case_claim *out = p;
  if (!s) {
    store_case_claim_clear(out);
    return STORE_ERR;
  }
  out->seq = sqlite3_column_int64(s, 0);
  out->idx = (size_t)sqlite3_column_int64(s, 1);
  out->token = sqlite3_column_int64(s, 2);
  sqlite3_stmt *j = stmt(&st->writer, W_CASE_JOB, err);
  if (!j)
    return STORE_ERR;
  int rc = STORE_ERR;
  sqlite3_bind_int64(j, 1, out->seq);
  if (sqlite3_step(j) == SQLITE_ROW) {
    copy_col(out->id, sizeof out->id, j, 0);
    copy_col(out->process, sizeof out->process, j, 1);
    out->inputs = inputs_col(j, 2);
    out->started = sqlite3_column_int64(j, 3);
    rc = out->inputs ? STORE_OK : STORE_ERR;
  }
  done(j);
  if (rc != STORE_OK)
    sim_err_set(err, SIM_E_INTERNAL, NULL, "database: the claimed case's job unreadable");
  return rc;
}

static int sq_case_claim(struct store *base, int64_t now, struct store_case_claim *out,
                         struct sim_err *err)
{
  return wclaim(base->be, W_CASE_CLAIM, now, take_case, out, sizeof *out, "claim a case", err);
}

static int sq_case_finish(struct store *base, int64_t seq, size_t idx, int64_t token,
                          const char *part, const char *code, const char *info,
                          const char *message, int64_t now, struct sim_err *err)
{
  struct sq *st = base->be;
  const struct pv *v = PRM(PI(seq), PI(idx), PI(token), PS(part ? part : info ? info : "{}"),
                           PI(now), PS(message ? message : ""), PS(code));
  if (wbegin(st, 0, err) != 0)
    return STORE_ERR;
  int n;
  if (part) {
    n = wrun(st, W_CASE_DEL, v, err);
    if (n > 0 && wrun(st, W_CASE_PART, v, err) < 0)
      n = -1;
  } else {
    n = wrun(st, W_CASE_FAILED, v, err);
  }
  if (wend(st, n >= 0, err) != 0 || n < 0)
    return STORE_ERR;
  return n > 0 ? STORE_OK : STORE_REFUSED;
}

static int sq_case_heartbeat(struct store *base, int64_t seq, size_t idx, int64_t token,
                             int64_t now, struct sim_err *err)
{
  return fenced(wexec(base->be, 0, W_CASE_BEAT,
                      CASE_PRM(seq, idx, token, NULL, now + base->lease_ms, NULL), err));
}

static int sq_case_release(struct store *base, int64_t seq, size_t idx, int64_t token,
                           int64_t now, struct sim_err *err)
{
  return fenced(wexec(base->be, 0, W_CASE_RELEASE, CASE_PRM(seq, idx, token, NULL, now, NULL),
                      err));
}

static int sq_cases_state(struct store *base, int64_t seq, int64_t job_token,
                          struct store_cases_state *out, struct sim_err *err)
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(base->be, &c, Q_CASES_STATE, NULL, err);
  if (s) {
    sqlite3_bind_int64(s, 1, seq);
    sqlite3_bind_int64(s, 2, job_token);
  }
  int rc = row1(s, c ? c->db : NULL, "cases' state", err);
  if (rc == STORE_NOT_FOUND) /* one row always */
    rc = sim_err_set(err, SIM_E_INTERNAL, NULL, "database: cases' state: no row");
  if (rc == STORE_OK) {
    out->held = sqlite3_column_int64(s, 0) > 0;
    out->done = (size_t)sqlite3_column_int64(s, 1);
    out->open = (size_t)sqlite3_column_int64(s, 2);
    out->queued = (size_t)sqlite3_column_int64(s, 8);
    if (sqlite3_column_type(s, 3) != SQLITE_NULL) {
      out->bad = sqlite3_column_int64(s, 3);
      out->abandoned = sqlite3_column_int(s, 4) == 2;
      out->attempts = sqlite3_column_int(s, 5);
      out->problem = dup_col(s, 6); /* the members: store_dispatch.c builds the document */
      out->message = dup_col(s, 7);
      copy_col(out->fail_code, sizeof out->fail_code, s, 9);
    }
  }
  rend(base->be, c, s);
  return rc;
}

static int sq_case_reap(struct store *base, int64_t now, int max_attempts, int *requeued,
                        int *abandoned, struct sim_err *err)
{
  const struct pv *v = PRM(PI(now), PI(max_attempts)); /* now ?1, max attempts ?2 */
  int ab = wexec(base->be, 0, W_CASE_ABANDON, v, err);
  int rq = ab < 0 ? -1 : wexec(base->be, 0, W_CASE_REQUEUE, v, err);
  if (rq < 0)
    return STORE_ERR;
  *requeued = rq;
  *abandoned = ab;
  return STORE_OK;
}

/* The n integers of the one row of read statement q (no parameters) into v: STORE_OK or
 * STORE_ERR. */
static int read_ints(struct sq *st, int q, int64_t *v, int n)
{
  struct conn *c;
  sqlite3_stmt *s = rbegin(st, &c, q, NULL, NULL);
  int rc = row1(s, NULL, "read", NULL) == STORE_OK ? STORE_OK : STORE_ERR;
  for (int i = 0; rc == STORE_OK && i < n; i++)
    v[i] = sqlite3_column_int64(s, i);
  rend(st, c, s);
  return rc;
}

static int sq_claimable(struct store *base, int64_t v[3])
{
  return read_ints(base->be, Q_CLAIMABLE, v, 3);
}

/* ---- retention */

/* Runs one retention statement (bound to v), reporting every removed job. -1 on error. */
static int retain_run(struct sq *st, int q, int64_t v, const char *why, store_removed_fn cb,
                      void *ud, int *removed, struct sim_err *err)
{
  sqlite3_stmt *s = stmt(&st->writer, q, err);
  if (!s)
    return -1;
  sqlite3_bind_int64(s, 1, v);
  int r;
  while ((r = sqlite3_step(s)) == SQLITE_ROW) {
    (*removed)++;
    if (cb)
      cb(ud, (const char *)sqlite3_column_text(s, 0), why);
  }
  done(s);
  if (r != SQLITE_DONE)
    return db_err(err, st->writer.db, "retention");
  return 0;
}

static int sq_retain(struct store *base, int64_t before, int64_t max_bytes, store_removed_fn cb,
                     void *ud, int *removed, struct sim_err *err)
{
  struct sq *st = base->be;
  *removed = 0;
  if (before <= 0 && max_bytes <= 0)
    return STORE_OK;
  if (wbegin(st, 0, err) != 0)
    return STORE_ERR;
  int rc = STORE_OK;
  if (before > 0)
    rc = retain_run(st, W_RETAIN_AGE, before, "age", cb, ud, removed, err);
  if (rc == 0 && max_bytes > 0)
    rc = retain_run(st, W_RETAIN_SIZE, max_bytes, "size", cb, ud, removed, err);
  for (int q = W_RETAIN_SUBS; rc == 0 && *removed > 0 && q <= W_RETAIN_DELIVERIES; q++) {
    sqlite3_stmt *s = stmt(&st->writer, q, err);
    if (!s || sqlite3_step(s) != SQLITE_DONE)
      rc = s ? db_err(err, st->writer.db, "retention") : -1;
    done(s);
  }
  if (wend(st, rc == 0, err) != 0)
    return STORE_ERR;
  return rc;
}

static const struct store_ops sq_ops = {STORE_OPS_OF(sq), .insert_prepare = sq_insert_prepare};
