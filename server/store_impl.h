/*
 * store_impl.h - what a job store backend provides behind store.h: one table of operations
 * (struct store_ops), each with the meaning and the return codes (enum store_rc) that store.h
 * states for the function of the same name. A backend allocates its state with a
 * struct store as the first member, sets ops and be (its own state), and is reached only
 * through store_dispatch.c; what they share is in store_common.c. Backends: store.c (SQLite, a
 * file path), store_pg.c (PostgreSQL, a postgresql:// URI).
 */
#ifndef STORE_IMPL_H
#define STORE_IMPL_H

#include <pthread.h>
#include <stdatomic.h>

#include "store.h"

struct store_ops {
  void (*close)(struct store *st);
  int (*checkpoint)(struct store *st, int truncate);
  int (*ping)(struct store *st);
  int (*writable)(struct store *st);
  int (*schema_version)(struct store *st, int *version);
  int (*recover)(struct store *st, int max_attempts, int *requeued, int *failed,
                 struct sim_err *err);
  /* Inserts: store_dispatch.c runs the group commit (store_job_insert_async's thread) and the
   * single insert (store_job_insert) through these two. insert_prepare (optional) readies one
   * insert in the submitting thread, before any lock (SQLite: packs the inputs into be_buf,
   * malloc'd; store_dispatch.c frees it after done()). insert_batch writes n inserts (from
   * `in`, linked by next) in one transaction: STORE_OK committed, STORE_ERR rolled back (err
   * filled). */
  void (*insert_prepare)(struct store *st, struct store_insert *in);
  int (*insert_batch)(struct store *st, struct store_insert *in, int n, struct sim_err *err);
  int (*job_get)(struct store *st, const char *id, struct store_job *out, struct sim_err *err);
  int (*job_query)(struct store *st, const struct store_job_filter *f, store_job_fn fn, void *ud,
                   int64_t *matched, int *older, int *newer, int64_t *first, int64_t *last,
                   struct sim_err *err);
  int (*cb_watching)(struct store *st, struct store_watch *out, int max, int *n,
                     struct sim_err *err);
  int (*cb_queue)(struct store *st, const char *job_id, const char *kind, const char *url,
                  const char *body, int64_t now, int64_t deadline, int finish, int decile,
                  struct sim_err *err);
  int (*cb_due)(struct store *st, int64_t now, int64_t lease_ms, struct store_delivery *out,
                int max, int *n, struct sim_err *err);
  int (*cb_done)(struct store *st, int64_t seq, int64_t token, int outcome, int64_t next_attempt,
                 const char *error, int64_t now, struct sim_err *err);
  int (*cb_counts)(struct store *st, int64_t counts[3]);
  /* store_job_claim_many (max >= 1, *n = 0 on entry); store_job_claim is it with max 1 */
  int (*job_claim)(struct store *st, int64_t now, struct store_claim *out, int max, int *n,
                   struct sim_err *err);
  /* optional (NULL: store_dispatch.c loops over job_succeed, job_fail) */
  int (*job_outcomes)(struct store *st, struct store_outcome *o, int n, struct sim_err *err);
  /* optional (NULL: store_dispatch.c loops over case_claim, case_finish) */
  int (*case_claim_many)(struct store *st, int64_t now, struct store_case_claim *out, int max,
                         int *n, struct sim_err *err);
  int (*case_done_many)(struct store *st, struct store_case_end *e, int n, int64_t now,
                        struct sim_err *err);
  int (*job_progress)(struct store *st, int64_t seq, int64_t token, int percent, int64_t now);
  int (*job_succeed)(struct store *st, int64_t seq, int64_t token, const void *gz, size_t gz_len,
                     size_t raw_len, const char *etag, int64_t now, struct sim_err *err);
  int (*job_fail)(struct store *st, int64_t seq, int64_t token, const char *code,
                  const char *info, const char *message, int64_t now, struct sim_err *err);
  int (*job_requeue)(struct store *st, int64_t seq, int64_t token, int64_t now,
                     struct sim_err *err);
  int (*job_dismiss)(struct store *st, const char *id, int64_t now, int *prev, struct sim_err *err);
  int (*result_get)(struct store *st, const char *id, struct store_result *out,
                    struct sim_err *err);
  int (*result_meta)(struct store *st, const char *id, struct store_result *out,
                     struct sim_err *err);
  int (*job_inputs)(struct store *st, const char *id, char **process, char **inputs,
                    struct sim_err *err);
  int (*counts)(struct store *st, int64_t counts[STORE_NSTATUS]);
  int (*case_put)(struct store *st, int64_t seq, int64_t token, size_t idx, const char *part,
                  int64_t now, struct sim_err *err);
  int (*cases_get)(struct store *st, int64_t seq, json_t *parts, size_t *loaded,
                   struct sim_err *err);
  int (*pset_insert)(struct store *st, const char *id, const char *kind, const char *name,
                     const char *values, int64_t now, struct sim_err *err);
  int (*pset_get)(struct store *st, const char *id, json_t **out, struct sim_err *err);
  int (*pset_list)(struct store *st, json_t **out, struct sim_err *err);
  int (*pset_delete)(struct store *st, const char *id, struct sim_err *err);
  int (*job_heartbeat)(struct store *st, int64_t seq, int64_t token, int64_t now,
                       struct sim_err *err);
  int (*reap)(struct store *st, int64_t now, int max_attempts, int *requeued, int *failed,
              struct sim_err *err);
  int (*wait_work)(struct store *st, int timeout_ms);
  int (*retain)(struct store *st, int64_t before, int64_t max_bytes, store_removed_fn cb, void *ud,
                int *removed, struct sim_err *err);
  /* case claims (store.h) */
  int (*cases_open)(struct store *st, int64_t seq, int64_t job_token, size_t n, int64_t now,
                    int *opened, struct sim_err *err);
  int (*case_claim)(struct store *st, int64_t now, struct store_case_claim *out,
                    struct sim_err *err);
  int (*case_finish)(struct store *st, int64_t seq, size_t idx, int64_t token, const char *part,
                     const char *code, const char *info, const char *message, int64_t now,
                     struct sim_err *err);
  int (*case_heartbeat)(struct store *st, int64_t seq, size_t idx, int64_t token, int64_t now,
                        struct sim_err *err);
  int (*case_release)(struct store *st, int64_t seq, size_t idx, int64_t token, int64_t now,
                      struct sim_err *err);
  int (*cases_state)(struct store *st, int64_t seq, int64_t job_token,
                     struct store_cases_state *out, struct sim_err *err);
  int (*case_reap)(struct store *st, int64_t now, int max_attempts, int *requeued, int *abandoned,
                   struct sim_err *err);
  /* v: queued jobs, queued cases of running jobs, units of the queued jobs (one snapshot) */
  int (*claimable)(struct store *st, int64_t v[3]);
};

struct store {
  const struct store_ops *ops; /* the backend's operations */
  void *be;                    /* the backend's state */
  int64_t lease_ms;            /* length of a claim's lease (store_set_lease), ms */
  /* group commit of inserts (store_dispatch.c) */
  pthread_mutex_t qlock;       /* guards queue, qstop, qbusy */
  pthread_cond_t qcond;
  struct store_insert *queue;  /* pending inserts, newest first */
  int qstop, qthread_started, qbusy;
  pthread_t qthread;
  atomic_ullong batches, batched; /* group commits and the inserts they held */
};

/* Every operation but the optional insert_prepare, bound to the backend's functions named
 * P_<operation> (P: sq, pg), so that each backend's table lists none of them again. */
#define STORE_OPS_OF(P)                                                                        \
  .close = P##_close, .checkpoint = P##_checkpoint, .ping = P##_ping, .writable = P##_writable, \
  .schema_version = P##_schema_version, .recover = P##_recover,                               \
  .insert_batch = P##_insert_batch, .job_get = P##_job_get, .job_query = P##_job_query,        \
  .cb_watching = P##_cb_watching, .cb_queue = P##_cb_queue, .cb_due = P##_cb_due,              \
  .cb_done = P##_cb_done, .cb_counts = P##_cb_counts, .job_claim = P##_job_claim,              \
  .job_progress = P##_job_progress, .job_succeed = P##_job_succeed, .job_fail = P##_job_fail,  \
  .job_requeue = P##_job_requeue, .job_dismiss = P##_job_dismiss,                              \
  .result_get = P##_result_get, .result_meta = P##_result_meta, .job_inputs = P##_job_inputs,  \
  .counts = P##_counts, .case_put = P##_case_put, .cases_get = P##_cases_get,                  \
  .pset_insert = P##_pset_insert, .pset_get = P##_pset_get, .pset_list = P##_pset_list,        \
  .pset_delete = P##_pset_delete, .job_heartbeat = P##_job_heartbeat, .reap = P##_reap,        \
  .wait_work = P##_wait_work, .retain = P##_retain, .cases_open = P##_cases_open,              \
  .case_claim = P##_case_claim, .case_finish = P##_case_finish,                                \
  .case_heartbeat = P##_case_heartbeat, .case_release = P##_case_release,                      \
  .cases_state = P##_cases_state, .case_reap = P##_case_reap, .claimable = P##_claimable

/* What both backends share (store_common.c). A new backend state of size bytes (a struct
 * store first) with ops, be and the default lease set, zeroed otherwise; NULL if out of
 * memory. */
void *store_backend_new(size_t size, const struct store_ops *ops);
/* The job list's statuses and process ids as JSON arrays of names (js[0], js[1], malloc'd;
 * every status when none is asked for): 0, or -1 out of memory (free both either way). */
int store_filter_json(const struct store_job_filter *f, char *js[2]);

/* Failures as codes (schema/008_failure_codes.sql): the store keeps a failure's code (a
 * sim_err_name, or "abandoned" written by the reapers) and its other members, and builds the
 * RFC 9457 document here when one is read, so every backend serves the same bytes.
 * store_fail_split: a problem document -> *code (malloc'd; NULL for a document without "error",
 * kept whole in *info) and *info, the members as compact JSON (malloc'd). 0, or -1 out of memory.
 * store_fail_doc: the document (malloc'd JSON text, api_dumps) of code and info; for
 * "abandoned" without a stored detail, attempts and the reason in message ("abandoned after N
 * attempts: <reason>"). code NULL: info itself. */
int store_fail_split(const char *doc, char **code, char **info);
char *store_fail_doc(const char *code, const char *info, int attempts, const char *message);

/* Backends' constructors (same contract as store_open). */
int store_sqlite_open(struct store **out, const char *path, int sync_full, struct sim_err *err);
int store_pg_open(struct store **out, const char *uri, int sync_full, struct sim_err *err);

#endif
