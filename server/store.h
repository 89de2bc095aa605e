/*
 * store.h - hsusimd's job store: one interface, two backends (store_impl.h): SQLite (store.c,
 * the default, a file path) and PostgreSQL (a postgresql:// URI). Schema: schema/NNN_name.sql.
 *
 * Return codes (enum store_rc), the same for every backend and every store call returning int
 * (store_is_uri, store_batches and store_status_parse are no store calls: yes/no and an index):
 *   STORE_OK        done: found, claimed, written, woken;
 *   STORE_NOT_FOUND no such row: no such job or parameter set, nothing queued to claim,
 *                   nothing announced before a wait's timeout;
 *   STORE_BUSY      the database cannot take a write now, try again later (store_writable: SQLite
 *                   another process holds the write lock; PostgreSQL a standby or read-only);
 *   STORE_REFUSED   a fenced write refused: the caller no longer holds the job or case (dismissed,
 *                   finished, or claimed again after its lease expired), nothing written. Not
 *                   STORE_BUSY: a busy database is worth a retry, a refused write never is (the
 *                   work belongs to another claim now), so callers must tell the two apart;
 *   STORE_ERR       a database error (err filled when the function takes one).
 * STORE_ERR is negative and the others are not, so `rc < 0` tests for an error.
 *
 * Leases: a claim returns a token (struct store_claim.token: the job's attempts count, which
 * every claim increments). Every write about a running job (progress, outcome, requeue, case)
 * passes seq and token and is applied only while the job is running under that token, checked
 * in the same statement as the write, so a worker that was frozen or cut off and comes back
 * has its late write refused (STORE_REFUSED).
 *
 * SQLite: one write connection, used under a mutex for short BEGIN IMMEDIATE transactions (the only
 * writer of the file, so no thread ever waits on SQLite's busy timeout: writers queue on the
 * mutex for the few microseconds a transaction takes); a pool of read connections in WAL mode,
 * borrowed per call, so readers never wait for the writer. Every statement is prepared once per
 * connection and reset after use; values are always bound, never spliced into SQL.
 *
 * Times are milliseconds since the Unix epoch (UTC). Results are stored as gzip (RFC 1952) of
 * the JSON text, so a client that accepts gzip gets the stored bytes unchanged.
 *
 * Thread safety: every function may be called from any thread once store_open has returned.
 */
#ifndef STORE_H
#define STORE_H

#include <jansson.h>
#include <stddef.h>
#include <stdint.h>

#include "sim_err.h"

/* One embedded migration (generated from schema/NNN_name.sql by schema/embed_sql.cmake). */
struct store_migration {
  int version;      /* NNN of the file name */
  const char *name; /* file name */
  const char *sql;  /* the file's text */
};
extern const struct store_migration store_migrations[];
extern const int store_migration_count;

struct store;

enum store_rc {
  STORE_ERR = -1,
  STORE_OK = 0,
  STORE_NOT_FOUND = 1,
  STORE_BUSY = 2,
  STORE_REFUSED = 3
};

/* 1 if db is a PostgreSQL connection URI (postgresql:// or postgres://), 0 an SQLite path. */
int store_is_uri(const char *db);
/* 1 if the store writes a batch of outcomes in one transaction (store_job_outcomes; its claims
 * of many jobs are one statement too): worth batching, as each durable commit costs a round
 * trip and a WAL flush (PostgreSQL); 0 if it writes them one by one (SQLite). A yes/no, no
 * store call. */
int store_batches(struct store *st);

/* Job states, as stored and as published (OGC statusCode). */
enum store_status {
  STORE_ACCEPTED = 0,
  STORE_RUNNING,
  STORE_SUCCESSFUL,
  STORE_FAILED,
  STORE_DISMISSED,
  STORE_NSTATUS
};
const char *store_status_name(int status);
int store_status_parse(const char *name); /* -1 if unknown */

/* A job's status row (no inputs, no result). Strings are owned by the struct. */
struct store_job {
  int64_t seq;       /* submission order */
  char id[40];       /* jobID */
  char process[64];  /* process id */
  int status;        /* enum store_status */
  int64_t created;   /* ms since epoch */
  int64_t started;   /* ms since epoch, 0 = never */
  int64_t finished;  /* ms since epoch, 0 = not finished */
  int64_t updated;   /* ms since epoch */
  int progress;      /* percent 0..100 */
  int attempts;      /* starts so far */
  int priority;      /* higher first */
  char *message;     /* may be NULL */
  char *tags;        /* JSON array text */
  char etag[40];     /* "" unless a result is stored */
};
void store_job_clear(struct store_job *job);

/* A job claimed by a worker. */
struct store_claim {
  int64_t seq;
  char id[40];
  char process[64];
  char *inputs;   /* resolved inputs, JSON text, malloc'd (caller frees) */
  int attempts;   /* including this start */
  int64_t token;  /* lease token: pass it to every write about this job */
  int64_t units;  /* store_insert.units as stored: its cases (api_case_count), 1 runs whole */
};

/* Opens (creating if needed) the database at path, applies pending migrations, sets WAL.
 * sync_full: PRAGMA synchronous=FULL (else NORMAL, still safe against a process crash). */
int store_open(struct store **out, const char *path, int sync_full, struct sim_err *err);
/* Checkpoints the WAL (TRUNCATE) and closes every connection. NULL-safe. */
void store_close(struct store *st);
/* Keeps the backend's write-ahead log bounded; the server calls it every 0.25 s (srv_pool.c).
 * SQLite: a passive checkpoint from a separate connection (never blocks writers), then, when
 * the WAL is past its bound (STORE_WAL_BOUND in store.c, 16 MiB) or wholly copied with no frame
 * written since the last call, a TRUNCATE reset under the writer lock (a short pause of this
 * process's writes; a writer in another process on the same file finds it locked meanwhile, as
 * with any other writer there: its write fails with STORE_ERR).
 * truncate: TRUNCATE at once. A backend without a WAL of its own to manage (PostgreSQL, whose
 * server checkpoints and recycles its WAL itself) does nothing and returns STORE_OK.
 * STORE_OK, or STORE_ERR on a database error. */
int store_checkpoint(struct store *st, int truncate);
/* Retention (--retention, --max-results-bytes; the server calls it every 5 s): in one write
 * transaction, removes finished jobs (successful, failed, dismissed; never a queued or running
 * one, never one with a callback delivery still pending) that finished before `before` (ms
 * since epoch, `updated` when `finished` is unset; 0 = no age limit), then the oldest finished
 * ones beyond the newest whose stored results and problem documents (stored bytes, i.e. gzip)
 * add up to at most max_bytes (0 = no limit), with their tags, cases, subscribers and delivered
 * callbacks. cb (may be NULL) is told each removed job's id and why ("age" or "size") before
 * the commit. *removed counts them. Both limits 0: nothing to do, STORE_OK. STORE_OK or
 * STORE_ERR (err filled; nothing removed). Every backend implements it (a NULL op is refused
 * with an error naming the flags). */
typedef void (*store_removed_fn)(void *ud, const char *id, const char *why);
int store_retain(struct store *st, int64_t before, int64_t max_bytes, store_removed_fn cb,
                 void *ud, int *removed, struct sim_err *err);
/* SELECT 1 through a read connection: the readiness probe. STORE_OK or STORE_ERR. */
int store_ping(struct store *st);
/* The writer can commit now (readiness: no other process holds the write lock; after a failed
 * write, a real commit succeeds again, e.g. a full disk has space): STORE_OK; STORE_BUSY the
 * database takes no writes now (SQLite: another process holds the write lock; PostgreSQL: a
 * standby or read-only); STORE_ERR otherwise (a commit fails, no connection). */
int store_writable(struct store *st);
/* The schema's version (the last migration applied) in *version: STORE_OK or STORE_ERR. */
int store_schema_version(struct store *st, int *version);

/* Start-up recovery: jobs left `running` by a crash are re-queued, or failed when their
 * attempts reached max_attempts (with the reason in message and a problem document).
 * STORE_OK or STORE_ERR. */
int store_recover(struct store *st, int max_attempts, int *requeued, int *failed,
                  struct sim_err *err);

/* Inserts a queued job (committed when this returns STORE_OK; else STORE_ERR). tags: array of
 * strings (borrowed). inputs (here and in store_insert) is JSON text; a backend stores it
 * compactly (SQLite: gzip, RFC 1952, when that is smaller; PostgreSQL may rely on TOAST
 * compression), and every read (store_job_claim, store_job_inputs) returns the same plain JSON
 * text. */
int store_job_insert(struct store *st, const char *id, const char *process, const char *inputs,
                     const json_t *tags, int priority, int64_t now, struct sim_err *err);
/* An insert for the group-commit thread (store_job_insert_async). The strings and tags are
 * borrowed and must stay valid until done() has been called; done() runs on the store's
 * thread after the commit (rc STORE_OK) or failure (rc STORE_ERR, err filled) and may free the
 * struct. */
struct store_insert {
  const char *id, *process, *inputs; /* jobID, process id, resolved inputs JSON */
  const json_t *tags;                /* array of strings, may be NULL */
  const char *tags_text;             /* tags as JSON text, NULL = "[]" */
  int priority;
  int64_t units;                     /* claimable units: the job's cases (api_case_count),
                                      * 0 or 1 runs whole; stored as at least 1 (the one
                                      * clamp, store_dispatch.c's insert_ready) */
  int64_t now;                       /* ms since epoch */
  /* callbacks (subscriber of the execute request): URLs or NULL; any set = a subscription row
   * written in the job's transaction */
  const char *sub_success, *sub_progress, *sub_failed;
  int rc;                            /* out */
  struct sim_err err;                /* out */
  void (*done)(struct store_insert *in, void *ud);
  void *ud;
  struct store_insert *next;         /* queue link (the store's) */
  void *be_buf;                      /* the backend's (SQLite: the packed inputs), freed by it */
  size_t be_len;                     /* before done() is called; the caller leaves them 0 */
};
/* Queues an insert: STORE_OK queued (done() will be called), STORE_ERR if the store is
 * closing (done() is not called). */
int store_job_insert_async(struct store *st, struct store_insert *in);
/* Group commits so far and the inserts they held (metrics). */
void store_batch_stats(struct store *st, unsigned long long *batches, unsigned long long *rows);
/* Waits until every queued insert is committed or failed. */
void store_flush(struct store *st);

/* STORE_OK found (out filled, clear it), STORE_NOT_FOUND, STORE_ERR. */
int store_job_get(struct store *st, const char *id, struct store_job *out, struct sim_err *err);

typedef int (*store_job_fn)(void *ud, const struct store_job *job);

/* The OGC job list (GET /jobs): every filter and the paging happen in one SQL statement
 * (indexes of schema/002_job_list.sql). Filters combine with AND; within processes and
 * statuses with OR. */
#define STORE_LIST_MAX_VALUES 32 /* processID values per query (every process id fits) */
struct store_job_filter {
  unsigned status_mask;       /* bit (1 << enum store_status) per wanted status; 0 = any */
  const char *process[STORE_LIST_MAX_VALUES]; /* wanted process ids (borrowed); for "any",
                                                 * every process id (so an index can serve) */
  int n_process;              /* >= 1 */
  int process_all;            /* process[] is every process id (no process filter given) */
  const char *tag;            /* NULL = any */
  int has_created_min, has_created_max;
  int64_t created_min, created_max; /* ms, inclusive bounds on `created` */
  int has_min_duration, has_max_duration;
  int64_t min_duration, max_duration; /* ms, inclusive, finished - started of finished jobs */
  int64_t before;             /* > 0: only seq < before (the next page), newest first */
  int64_t after;              /* > 0: only seq > after (the previous page), newest first */
  int limit;                  /* rows of this page, >= 1 */
};
/* Calls fn for the page's rows, newest first. *matched: rows matching the filters on every
 * page; *older / *newer: whether a matching row exists past the page's last / before its
 * first row (so a next / prev link is due); *first, *last: seq of the page's first and last
 * row (0 for an empty page). STORE_OK or STORE_ERR (fn's non-zero return is one, out of
 * memory). */
int store_job_query(struct store *st, const struct store_job_filter *f, store_job_fn fn,
                    void *ud, int64_t *matched, int *older, int *newer, int64_t *first,
                    int64_t *last, struct sim_err *err);

/* ---- callbacks (schema/003_callbacks.sql; the sender is server/srv_callback.c) */
struct store_watch {           /* a subscription still watching its job */
  char job_id[40];
  int status, progress;        /* the job's */
  int last_decile;             /* progress/10 of the last in-progress delivery, -1 none */
  char *success_uri, *in_progress_uri, *failed_uri; /* malloc'd or NULL */
};
void store_watch_clear(struct store_watch *w);
/* At most max watching subscriptions, oldest first, into out[*n] (clear each). STORE_OK or
 * STORE_ERR. */
int store_cb_watching(struct store *st, struct store_watch *out, int max, int *n,
                      struct sim_err *err);
/* One durable transaction: queues a delivery when url is set (body: the document to POST),
 * sets last_decile when decile >= 0, and stops watching when finish; all of it only while the
 * subscription still watches (and, for decile >= 0, its last_decile is below decile), checked
 * under the subscription's row lock, so several api nodes scanning the same subscriptions
 * queue each event once (the others find it queued: STORE_OK, nothing written). STORE_OK or
 * STORE_ERR. */
int store_cb_queue(struct store *st, const char *job_id, const char *kind, const char *url,
                   const char *body, int64_t now, int64_t deadline, int finish, int decile,
                   struct sim_err *err);
struct store_delivery {
  int64_t seq;
  char job_id[40];
  char kind[16];
  char *url, *body;            /* malloc'd */
  int attempts;
  int64_t deadline;            /* ms */
  int64_t token;               /* the claim's lease end (ms): pass it to store_cb_done */
};
void store_delivery_clear(struct store_delivery *d);
/* Claims pending deliveries due at now (next_attempt <= now), earliest first, at most max: each
 * claimed one's next_attempt moves to now + lease_ms (its lease: no other sender sees it due
 * until then; a sender that dies holding it leaves it due again after the lease, so delivery
 * stays at least once), with PostgreSQL's FOR UPDATE SKIP LOCKED, so several api nodes never
 * claim the same delivery at once. STORE_OK or STORE_ERR. */
int store_cb_due(struct store *st, int64_t now, int64_t lease_ms, struct store_delivery *out,
                 int max, int *n, struct sim_err *err);
/* Records an attempt of the delivery claimed with token: outcome STORE_CB_DELIVERED,
 * STORE_CB_RETRY (at next_attempt) or STORE_CB_GAVE_UP; error: why the attempt failed (NULL
 * when delivered). STORE_OK, STORE_REFUSED (the claim's lease ended and another sender holds
 * it: nothing written), STORE_ERR. */
enum { STORE_CB_DELIVERED = 0, STORE_CB_RETRY, STORE_CB_GAVE_UP };
int store_cb_done(struct store *st, int64_t seq, int64_t token, int outcome, int64_t next_attempt,
                  const char *error, int64_t now, struct sim_err *err);
/* Deliveries by state: pending, delivered, failed. STORE_OK or STORE_ERR. */
int store_cb_counts(struct store *st, int64_t counts[3]);

/* ---- leases (schema/005_leases.sql). A claim sets the job's leased_until to now + the
 * store's lease (store_set_lease, default STORE_LEASE_DEFAULT_MS); the worker renews it with
 * store_job_heartbeat (every lease/3); store_reap, run by every node, returns running jobs
 * whose lease expired to the queue, or fails them once their attempts reached max_attempts.
 * Both backends keep leases; on SQLite start-up recovery (store_recover) also re-queues every
 * running job, as the only process on the file (role all) holds none after a restart. */
#define STORE_LEASE_DEFAULT_MS 30000 /* API.md: --lease defaults to 30 s */
void store_set_lease(struct store *st, int64_t lease_ms);
int64_t store_lease(struct store *st);
/* Renews the lease of job seq held under token until now + lease: STORE_OK, STORE_REFUSED (not
 * held under token any more: dismissed, finished, or re-queued by a reaper), STORE_ERR. */
int store_job_heartbeat(struct store *st, int64_t seq, int64_t token, int64_t now,
                        struct sim_err *err);
/* Expired leases at now: re-queued (*requeued) or failed as abandoned (*failed). STORE_OK or
 * STORE_ERR. */
int store_reap(struct store *st, int64_t now, int max_attempts, int *requeued, int *failed,
               struct sim_err *err);
/* Waits up to timeout_ms for new work announced by another process (PostgreSQL NOTIFY):
 * STORE_OK woken, STORE_NOT_FOUND nothing announced before the timeout, STORE_ERR no
 * notification channel (SQLite, or PostgreSQL unreachable: the caller polls instead). */
int store_wait_work(struct store *st, int timeout_ms);

/* Claims the queued job of highest priority, then oldest: STORE_OK claimed, STORE_NOT_FOUND
 * nothing queued, STORE_ERR. */
int store_job_claim(struct store *st, int64_t now, struct store_claim *out, struct sim_err *err);
void store_claim_clear(struct store_claim *c);
/* Progress of a running job held under token: STORE_OK (written, or nothing to write: the same
 * percentage, or the job no longer held, which its next heartbeat reports), STORE_ERR. */
int store_job_progress(struct store *st, int64_t seq, int64_t token, int percent, int64_t now);
/* Finishing a running job: STORE_OK written, STORE_REFUSED refused (dismissed meanwhile, or no
 * longer held under token: nothing written), STORE_ERR. gz: gzip bytes of the JSON text.
 * Idempotent for the holder: the same outcome already stored under token (a success with the
 * same etag, a failure with the same message: an earlier try whose COMMIT landed but whose
 * reply was lost) is a no-op that returns STORE_OK. */
int store_job_succeed(struct store *st, int64_t seq, int64_t token, const void *gz, size_t gz_len,
                      size_t raw_len, const char *etag, int64_t now, struct sim_err *err);
int store_job_fail(struct store *st, int64_t seq, int64_t token, const char *problem,
                   const char *message, int64_t now, struct sim_err *err);
/* Claims up to max queued jobs at once, in claim order (priority descending, then age), each
 * as store_job_claim claims one (its own lease and token). PostgreSQL: one statement and one
 * commit for all of them; other backends claim one by one. STORE_OK (*n >= 1 filled: clear
 * each), STORE_NOT_FOUND (*n = 0), STORE_ERR. */
int store_job_claim_many(struct store *st, int64_t now, struct store_claim *out, int max, int *n,
                         struct sim_err *err);
/* One outcome of a batch (store_job_outcomes): a success (gz set: as store_job_succeed's
 * arguments) or a failure (gz NULL: problem, message). rc is set by the call. */
struct store_outcome {
  int64_t seq, token, now;
  const void *gz;
  size_t gz_len, raw_len;
  const char *etag;
  const char *problem, *message;
  int rc; /* out: STORE_OK (stored, or stored already by this holder), STORE_REFUSED */
  const char *fail_code, *fail_info; /* for the backend: problem split by store_dispatch.c */
};
/* Writes n outcomes, each fenced and idempotent as store_job_succeed / store_job_fail.
 * PostgreSQL: in one transaction, one durable commit for all. STORE_OK: every o[i].rc is
 * STORE_OK or STORE_REFUSED; STORE_ERR: the transaction failed (nothing of it may be relied on:
 * the caller writes each outcome again on its own, which the idempotence makes safe). */
int store_job_outcomes(struct store *st, struct store_outcome *o, int n, struct sim_err *err);
/* Puts a running job back in the queue without counting this start (graceful shutdown):
 * STORE_OK, STORE_REFUSED (not held under token), STORE_ERR. */
int store_job_requeue(struct store *st, int64_t seq, int64_t token, int64_t now,
                      struct sim_err *err);
/* Dismisses a job: STORE_OK done (*prev = its status before), STORE_NOT_FOUND, STORE_ERR. A
 * finished job's result and error are deleted. */
int store_job_dismiss(struct store *st, const char *id, int64_t now, int *prev,
                      struct sim_err *err);

/* A stored result or error. The strings / bytes are malloc'd (caller frees). */
struct store_result {
  int status;       /* enum store_status */
  void *gz;         /* successful: gzip bytes */
  size_t gz_len;
  size_t raw_len;   /* bytes once inflated */
  char etag[40];
  char *problem;    /* failed: problem document JSON text */
  char process[64];
  /* the backend's row, turned into problem by store_dispatch.c (store_fail_doc): problem then
   * holds the members (jobs.fail_info) */
  char fail_code[32];
  int fail_attempts;
  char *fail_message;
};
void store_result_clear(struct store_result *r);
/* STORE_OK (out filled, clear it), STORE_NOT_FOUND, STORE_ERR. */
int store_result_get(struct store *st, const char *id, struct store_result *out,
                     struct sim_err *err);
/* store_result_get without the bytes: status, raw_len, etag, problem, process; gz NULL and
 * gz_len 0 (so a request can decide on its ETag, or share a copy already loaded, without
 * reading megabytes). Same return codes. */
int store_result_meta(struct store *st, const char *id, struct store_result *out,
                      struct sim_err *err);
/* A job's document: its process id and resolved inputs (JSON text), both malloc'd and owned by
 * the caller. STORE_OK, STORE_NOT_FOUND, STORE_ERR (err filled). */
int store_job_inputs(struct store *st, const char *id, char **process, char **inputs,
                     struct sim_err *err);

/* Number of jobs per status (counts[STORE_NSTATUS]) for metrics: STORE_OK or STORE_ERR. */
int store_counts(struct store *st, int64_t counts[STORE_NSTATUS]);

/* Cases of a job made of cases (api_case_count > 0), so that a job re-queued after a crash
 * or a restart resumes without redoing the cases that had finished. store_case_put stores case
 * idx's partial result (JSON text, borrowed) while the job is running under token: STORE_OK
 * stored, STORE_REFUSED refused (no longer running under token: nothing written), STORE_ERR.
 * store_cases_get puts every stored case of job seq whose idx is below json_array_size(parts) into
 * parts[idx] (a new value; a row that does not parse is skipped and runs again) and counts them in
 * *loaded: STORE_OK or STORE_ERR. The rows are deleted when the job becomes successful, failed or
 * dismissed. */
int store_case_put(struct store *st, int64_t seq, int64_t token, size_t idx, const char *part,
                   int64_t now, struct sim_err *err);
int store_cases_get(struct store *st, int64_t seq, json_t *parts, size_t *loaded,
                    struct sim_err *err);

/* ---- case claims (schema/006_case_claims.sql): each case of a running job made of cases is a
 * claimable unit, so workers on every host (every process on the store) split one job's cases.
 * The worker holding the job (the owner, under the job's token) opens the cases not yet
 * finished (store_cases_open); any worker claims one (store_case_claim: the oldest job's lowest
 * queued case of a running job; PostgreSQL FOR UPDATE SKIP LOCKED), holds it under a lease of
 * store_lease() renewed by store_case_heartbeat, and ends it with store_case_finish (the part
 * into job_cases, or the failure recorded for the owner) or gives it back
 * (store_case_release: shutdown). Every write about a case is fenced by the case's token, the
 * way job writes are by the job's. store_case_reap returns expired case leases to the queue, or
 * marks the case abandoned once its attempts reached max_attempts. The owner reads how far the
 * job is (store_cases_state) and alone merges the parts and writes the outcome. The rows go
 * when the job becomes successful, failed or dismissed (so a dismissal stops the rest: a
 * holder's next heartbeat is refused). */
struct store_case_claim {
  int64_t seq;        /* the job */
  size_t idx;         /* case index (api_execute_case's i) */
  int64_t token;      /* the case's lease token: pass it to every write about this case */
  char id[40];        /* jobID */
  char process[64];
  char *inputs;       /* the job's resolved inputs, JSON text, malloc'd (caller frees) */
  int64_t started;    /* the job's start (ms since epoch, its holder's clock): --job-timeout
                       * runs from it */
};
void store_case_claim_clear(struct store_case_claim *c);
/* Opens cases 0..n-1 of job seq held under job_token, except those finished already
 * (job_cases) or open already (from an earlier attempt: kept, a live holder goes on).
 * *opened counts the new rows. STORE_OK, STORE_REFUSED (the job is not held under job_token:
 * nothing opened), STORE_ERR. */
int store_cases_open(struct store *st, int64_t seq, int64_t job_token, size_t n, int64_t now,
                     int *opened, struct sim_err *err);
/* STORE_OK claimed (out filled, clear it), STORE_NOT_FOUND no queued case, STORE_ERR. */
int store_case_claim(struct store *st, int64_t now, struct store_case_claim *out,
                     struct sim_err *err);
/* Claims up to max queued cases (the oldest running jobs' lowest) in one statement, into
 * out[0..*n-1] (clear each), every one under its own lease and token as store_case_claim's
 * (a store without the statement, SQLite, claims one): STORE_OK (*n >= 1), STORE_NOT_FOUND,
 * STORE_ERR. */
int store_case_claim_many(struct store *st, int64_t now, struct store_case_claim *out, int max,
                          int *n, struct sim_err *err);
/* One finished case of a batch (store_case_done_many): rc is set to what store_case_finish with
 * this part would have returned. */
struct store_case_end {
  int64_t seq;
  size_t idx;
  int64_t token;
  const char *part;   /* the case's part, JSON text */
  int rc;
};
/* Stores n finished cases, each fenced by its own token as store_case_finish (one statement on
 * PostgreSQL; one at a time on SQLite): STORE_OK (each e[i].rc set) or STORE_ERR (the write
 * failed: every e[i].rc STORE_ERR, nothing stored on PostgreSQL; retry them). */
int store_case_done_many(struct store *st, struct store_case_end *e, int n, int64_t now,
                         struct sim_err *err);
/* Ends case idx of job seq held under token: part (JSON text) set = finished (stored in
 * job_cases), NULL = failed (problem: the problem document, message: why; kept for the owner).
 * STORE_OK, STORE_REFUSED (not held under token: reaped, or the job finished or was dismissed;
 * nothing written), STORE_ERR. */
int store_case_finish(struct store *st, int64_t seq, size_t idx, int64_t token, const char *part,
                      const char *problem, const char *message, int64_t now, struct sim_err *err);
/* Renews the case's lease (STORE_OK, STORE_REFUSED: no longer held, stop it; STORE_ERR), or gives
 * the case back to the queue without counting the attempt (same codes). */
int store_case_heartbeat(struct store *st, int64_t seq, size_t idx, int64_t token, int64_t now,
                         struct sim_err *err);
int store_case_release(struct store *st, int64_t seq, size_t idx, int64_t token, int64_t now,
                       struct sim_err *err);
/* How far job seq is, for its owner: *held 1 while the job runs under job_token; *done cases in
 * job_cases; *open rows not finished (queued or running; *queued of them unclaimed); *bad the lowest failed or abandoned
 * case's index (-1 none) with *abandoned 1 for an abandoned one, else its problem and message
 * (malloc'd, caller frees; NULL when none). STORE_OK, or STORE_ERR on a database error. */
struct store_cases_state {
  int held;
  size_t done, open, queued; /* queued: open rows no worker holds */
  int64_t bad;
  int abandoned, attempts;
  char *problem, *message;
  char fail_code[32]; /* the backend's row: problem holds its members until store_dispatch.c */
};
int store_cases_state(struct store *st, int64_t seq, int64_t job_token,
                      struct store_cases_state *out, struct sim_err *err);
/* Expired case leases at now: back to the queue (*requeued) or abandoned (*abandoned) once
 * their attempts reached max_attempts. STORE_OK or STORE_ERR. */
int store_case_reap(struct store *st, int64_t now, int max_attempts, int *requeued, int *abandoned,
                    struct sim_err *err);
/* Claimable work: queued jobs (*jobs) and queued cases of running jobs (*cases). STORE_OK
 * or STORE_ERR. */
int store_claimable(struct store *st, int64_t *jobs, int64_t *cases);
/* The queue depth in the units workers consume (the autoscaling metric): queued jobs, each
 * job made of cases counted as its cases (store_insert.units), plus the queued cases of
 * running jobs. STORE_OK or STORE_ERR. */
int store_queue_units(struct store *st, int64_t *units);

/* Parameter sets. Inserting: STORE_OK or STORE_ERR (an id taken already is one). */
int store_pset_insert(struct store *st, const char *id, const char *kind, const char *name,
                      const char *values, int64_t now, struct sim_err *err);
/* *out: a new {"id","kind","name","values","created"(ms)} (STORE_OK; NULL otherwise),
 * STORE_NOT_FOUND, STORE_ERR. */
int store_pset_get(struct store *st, const char *id, json_t **out, struct sim_err *err);
/* *out: a new array of the same objects, oldest first: STORE_OK or STORE_ERR (*out NULL). */
int store_pset_list(struct store *st, json_t **out, struct sim_err *err);
/* STORE_OK deleted, STORE_NOT_FOUND, STORE_ERR. */
int store_pset_delete(struct store *st, const char *id, struct sim_err *err);

#endif
