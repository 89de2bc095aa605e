/*
 * store_dispatch.c - store.h's functions, each passed on to the backend that opened the store
 * (store_impl.h). store_open picks the backend from the --db value: a postgresql:// or
 * postgres:// URI is PostgreSQL, anything else an SQLite file path.
 *
 * Group commit, the same for every backend: store_job_insert_async queues an insert; one
 * thread per store takes every insert queued meanwhile and writes them in one transaction
 * (ops->insert_batch), so one durable commit acknowledges many submissions. If the batch fails,
 * each insert is retried in a transaction of its own, so one bad row fails only its own
 * request.
 */
#include <stdlib.h>
#include <string.h>

#include "store_impl.h"
#include "thread_stop.h"

int store_is_uri(const char *db)
{
  return !strncmp(db, "postgresql://", 13) || !strncmp(db, "postgres://", 11);
}

int store_batches(struct store *st)
{
  return st->ops->job_outcomes != NULL; /* the ops table says so (store_impl.h) */
}

static void insert_done(struct store_insert *in)
{
  free(in->be_buf);
  in->be_buf = NULL;
  in->be_len = 0;
  in->done(in, in->ud);
}

static void *inserter_main(void *arg)
{
  struct store *st = arg;
  pthread_mutex_lock(&st->qlock);
  for (;;) {
    while (!st->queue && !st->qstop)
      pthread_cond_wait(&st->qcond, &st->qlock);
    if (!st->queue && st->qstop)
      break;
    struct store_insert *batch = NULL;
    int n = 0;
    while (st->queue) { /* reverse into arrival order */
      struct store_insert *x = st->queue;
      st->queue = x->next;
      x->next = batch;
      batch = x;
      n++;
    }
    st->qbusy = 1;
    pthread_mutex_unlock(&st->qlock);
    struct sim_err err = {0};
    int ok = st->ops->insert_batch(st, batch, n, &err) == STORE_OK;
    atomic_fetch_add(&st->batches, 1);
    atomic_fetch_add(&st->batched, (unsigned long long)n);
    for (struct store_insert *x = batch; x; x = x->next) {
      x->rc = STORE_OK;
      if (!ok) {
        memset(&x->err, 0, sizeof x->err);
        x->rc = st->ops->insert_batch(st, x, 1, &x->err);
      }
    }
    for (struct store_insert *x = batch; x;) {
      struct store_insert *next = x->next; /* x may be freed by its callback */
      insert_done(x);
      x = next;
    }
    pthread_mutex_lock(&st->qlock);
    st->qbusy = 0;
    pthread_cond_broadcast(&st->qcond);
  }
  pthread_mutex_unlock(&st->qlock);
  return NULL;
}

int store_open(struct store **out, const char *path, int sync_full, struct sim_err *err)
{
  *out = NULL;
  struct store *st = NULL;
  int rc = store_is_uri(path) ? store_pg_open(&st, path, sync_full, err)
                              : store_sqlite_open(&st, path, sync_full, err);
  if (rc != STORE_OK)
    return STORE_ERR;
  pthread_mutex_init(&st->qlock, NULL);
  pthread_cond_init(&st->qcond, NULL);
  if (pthread_create(&st->qthread, NULL, inserter_main, st) != 0) {
    store_close(st);
    sim_err_set(err, SIM_E_INTERNAL, NULL, "cannot start the store's insert thread");
    return STORE_ERR;
  }
  st->qthread_started = 1;
  *out = st;
  return STORE_OK;
}

void store_close(struct store *st)
{
  if (!st)
    return;
  if (st->qthread_started)
    thread_stop(&st->qlock, &st->qcond, &st->qstop, st->qthread);
  pthread_mutex_destroy(&st->qlock);
  pthread_cond_destroy(&st->qcond);
  st->ops->close(st);
}

int store_checkpoint(struct store *st, int truncate)
{
  return st->ops->checkpoint(st, truncate);
}

int store_ping(struct store *st)
{
  return st->ops->ping(st);
}

int store_writable(struct store *st)
{
  return st->ops->writable(st);
}

int store_schema_version(struct store *st, int *version)
{
  *version = -1;
  return st->ops->schema_version(st, version);
}

int store_recover(struct store *st, int max_attempts, int *requeued, int *failed,
                  struct sim_err *err)
{
  return st->ops->recover(st, max_attempts, requeued, failed, err);
}

/* Readies an insert in the submitting thread, before any lock: units clamped to at least 1
 * (a job that runs whole is one unit of work; every backend stores it as it is), then the
 * backend's insert_prepare. */
static void insert_ready(struct store *st, struct store_insert *in)
{
  if (in->units < 1)
    in->units = 1;
  if (st->ops->insert_prepare)
    st->ops->insert_prepare(st, in);
}

int store_job_insert(struct store *st, const char *id, const char *process, const char *inputs,
                     const json_t *tags, int priority, int64_t now, struct sim_err *err)
{
  char *tags_text = tags ? json_dumps(tags, JSON_COMPACT) : NULL;
  struct store_insert in = {.id = id, .process = process, .inputs = inputs, .tags = tags,
                            .tags_text = tags_text, .priority = priority, .now = now};
  insert_ready(st, &in);
  int rc = st->ops->insert_batch(st, &in, 1, err);
  free(in.be_buf);
  free(tags_text);
  return rc;
}

int store_job_insert_async(struct store *st, struct store_insert *in)
{
  insert_ready(st, in);
  pthread_mutex_lock(&st->qlock);
  if (st->qstop || !st->qthread_started) {
    pthread_mutex_unlock(&st->qlock);
    free(in->be_buf);
    in->be_buf = NULL;
    in->be_len = 0;
    return STORE_ERR;
  }
  in->next = st->queue;
  st->queue = in;
  pthread_cond_signal(&st->qcond);
  pthread_mutex_unlock(&st->qlock);
  return STORE_OK;
}

void store_batch_stats(struct store *st, unsigned long long *batches, unsigned long long *rows)
{
  *batches = atomic_load(&st->batches);
  *rows = atomic_load(&st->batched);
}

void store_flush(struct store *st)
{
  pthread_mutex_lock(&st->qlock);
  while (st->queue || st->qbusy)
    pthread_cond_wait(&st->qcond, &st->qlock);
  pthread_mutex_unlock(&st->qlock);
}

int store_job_get(struct store *st, const char *id, struct store_job *out, struct sim_err *err)
{
  return st->ops->job_get(st, id, out, err);
}

int store_job_query(struct store *st, const struct store_job_filter *f, store_job_fn fn, void *ud,
                    int64_t *matched, int *older, int *newer, int64_t *first, int64_t *last,
                    struct sim_err *err)
{
  return st->ops->job_query(st, f, fn, ud, matched, older, newer, first, last, err);
}

int store_cb_watching(struct store *st, struct store_watch *out, int max, int *n,
                      struct sim_err *err)
{
  return st->ops->cb_watching(st, out, max, n, err);
}

int store_cb_queue(struct store *st, const char *job_id, const char *kind, const char *url,
                   const char *body, int64_t now, int64_t deadline, int finish, int decile,
                   struct sim_err *err)
{
  return st->ops->cb_queue(st, job_id, kind, url, body, now, deadline, finish, decile, err);
}

int store_cb_due(struct store *st, int64_t now, int64_t lease_ms, struct store_delivery *out,
                 int max, int *n, struct sim_err *err)
{
  return st->ops->cb_due(st, now, lease_ms, out, max, n, err);
}

int store_cb_done(struct store *st, int64_t seq, int64_t token, int outcome, int64_t next_attempt,
                  const char *error, int64_t now, struct sim_err *err)
{
  return st->ops->cb_done(st, seq, token, outcome, next_attempt, error, now, err);
}

int store_cb_counts(struct store *st, int64_t counts[3])
{
  return st->ops->cb_counts(st, counts);
}

int store_job_claim(struct store *st, int64_t now, struct store_claim *out, struct sim_err *err)
{
  int n = 0;
  return store_job_claim_many(st, now, out, 1, &n, err);
}

int store_job_claim_many(struct store *st, int64_t now, struct store_claim *out, int max, int *n,
                         struct sim_err *err)
{
  *n = 0;
  if (max < 1)
    return STORE_NOT_FOUND;
  memset(out, 0, (size_t)max * sizeof *out);
  return st->ops->job_claim(st, now, out, max, n, err);
}

int store_job_outcomes(struct store *st, struct store_outcome *o, int n, struct sim_err *err)
{
  int rc = STORE_OK;
  for (int i = 0; i < n; i++) /* each failure's code and members (store_fail_split) */
    if (!o[i].gz && store_fail_split(o[i].problem, (char **)&o[i].fail_code,
                                     (char **)&o[i].fail_info) != 0)
      rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory splitting a failure");
  if (rc == STORE_OK && st->ops->job_outcomes && n > 1) { /* one: its own statement */
    rc = st->ops->job_outcomes(st, o, n, err);
  } else if (rc == STORE_OK) {
    for (int i = 0; i < n; i++) {
      o[i].rc = o[i].gz ? st->ops->job_succeed(st, o[i].seq, o[i].token, o[i].gz, o[i].gz_len,
                                               o[i].raw_len, o[i].etag, o[i].now, err)
                        : st->ops->job_fail(st, o[i].seq, o[i].token, o[i].fail_code,
                                            o[i].fail_info, o[i].message, o[i].now, err);
      if (o[i].rc == STORE_ERR)
        rc = STORE_ERR;
    }
  } else {
    for (int i = 0; i < n; i++)
      o[i].rc = STORE_ERR;
  }
  for (int i = 0; i < n; i++) {
    free((char *)o[i].fail_code);
    free((char *)o[i].fail_info);
    o[i].fail_code = o[i].fail_info = NULL;
  }
  return rc;
}

int store_job_progress(struct store *st, int64_t seq, int64_t token, int percent, int64_t now)
{
  return st->ops->job_progress(st, seq, token, percent, now);
}

int store_job_succeed(struct store *st, int64_t seq, int64_t token, const void *gz, size_t gz_len,
                      size_t raw_len, const char *etag, int64_t now, struct sim_err *err)
{
  return st->ops->job_succeed(st, seq, token, gz, gz_len, raw_len, etag, now, err);
}

int store_job_fail(struct store *st, int64_t seq, int64_t token, const char *problem,
                   const char *message, int64_t now, struct sim_err *err)
{
  struct store_outcome o = {.seq = seq, .token = token, .now = now, .problem = problem,
                            .message = message};
  int rc = store_job_outcomes(st, &o, 1, err);
  return rc == STORE_OK ? o.rc : rc;
}

int store_job_requeue(struct store *st, int64_t seq, int64_t token, int64_t now,
                      struct sim_err *err)
{
  return st->ops->job_requeue(st, seq, token, now, err);
}

int store_job_dismiss(struct store *st, const char *id, int64_t now, int *prev, struct sim_err *err)
{
  return st->ops->job_dismiss(st, id, now, prev, err);
}

/* A read result's problem document from the row's code and members (store_fail_doc). */
static int result_doc(int rc, struct store_result *out, struct sim_err *err)
{
  if (rc == STORE_OK && (out->fail_code[0] || out->problem)) {
    char *doc = store_fail_doc(out->fail_code[0] ? out->fail_code : NULL, out->problem,
                               out->fail_attempts, out->fail_message);
    free(out->problem);
    out->problem = doc;
    if (!doc) {
      store_result_clear(out);
      rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory building a problem document");
    }
  }
  if (rc == STORE_OK) {
    free(out->fail_message);
    out->fail_message = NULL;
  }
  return rc;
}

int store_result_get(struct store *st, const char *id, struct store_result *out,
                     struct sim_err *err)
{
  return result_doc(st->ops->result_get(st, id, out, err), out, err);
}

int store_result_meta(struct store *st, const char *id, struct store_result *out,
                      struct sim_err *err)
{
  return result_doc(st->ops->result_meta(st, id, out, err), out, err);
}

int store_job_inputs(struct store *st, const char *id, char **process, char **inputs,
                     struct sim_err *err)
{
  *process = *inputs = NULL;
  int rc = st->ops->job_inputs(st, id, process, inputs, err);
  if (rc != STORE_OK) { /* whatever the backend had read of them */
    free(*process);
    free(*inputs);
    *process = *inputs = NULL;
  }
  return rc;
}

int store_counts(struct store *st, int64_t counts[STORE_NSTATUS])
{
  memset(counts, 0, sizeof(int64_t) * STORE_NSTATUS);
  return st->ops->counts(st, counts);
}

int store_case_put(struct store *st, int64_t seq, int64_t token, size_t idx, const char *part,
                   int64_t now, struct sim_err *err)
{
  return st->ops->case_put(st, seq, token, idx, part, now, err);
}

int store_cases_get(struct store *st, int64_t seq, json_t *parts, size_t *loaded,
                    struct sim_err *err)
{
  return st->ops->cases_get(st, seq, parts, loaded, err);
}

int store_pset_insert(struct store *st, const char *id, const char *kind, const char *name,
                      const char *values, int64_t now, struct sim_err *err)
{
  return st->ops->pset_insert(st, id, kind, name, values, now, err);
}

int store_pset_get(struct store *st, const char *id, json_t **out, struct sim_err *err)
{
  *out = NULL;
  return st->ops->pset_get(st, id, out, err);
}

int store_pset_list(struct store *st, json_t **out, struct sim_err *err)
{
  *out = NULL;
  return st->ops->pset_list(st, out, err);
}

int store_pset_delete(struct store *st, const char *id, struct sim_err *err)
{
  return st->ops->pset_delete(st, id, err);
}

void store_set_lease(struct store *st, int64_t lease_ms)
{
  st->lease_ms = lease_ms;
}

int64_t store_lease(struct store *st)
{
  return st->lease_ms;
}

int store_job_heartbeat(struct store *st, int64_t seq, int64_t token, int64_t now,
                        struct sim_err *err)
{
  return st->ops->job_heartbeat(st, seq, token, now, err);
}

int store_reap(struct store *st, int64_t now, int max_attempts, int *requeued, int *failed,
               struct sim_err *err)
{
  return st->ops->reap(st, now, max_attempts, requeued, failed, err);
}

int store_wait_work(struct store *st, int timeout_ms)
{
  return st->ops->wait_work(st, timeout_ms);
}

int store_retain(struct store *st, int64_t before, int64_t max_bytes, store_removed_fn cb,
                 void *ud, int *removed, struct sim_err *err)
{
  *removed = 0;
  if (before <= 0 && max_bytes <= 0)
    return STORE_OK;
  if (!st->ops->retain)
    return sim_err_set(err, SIM_E_INVALID, NULL,
                       "this store backend has no retention (--retention, --max-results-bytes)");
  return st->ops->retain(st, before, max_bytes, cb, ud, removed, err);
}

/* ---- case claims */

int store_cases_open(struct store *st, int64_t seq, int64_t job_token, size_t n, int64_t now,
                     int *opened, struct sim_err *err)
{
  *opened = 0;
  return st->ops->cases_open(st, seq, job_token, n, now, opened, err);
}

int store_case_claim(struct store *st, int64_t now, struct store_case_claim *out,
                     struct sim_err *err)
{
  return st->ops->case_claim(st, now, out, err);
}

int store_case_claim_many(struct store *st, int64_t now, struct store_case_claim *out, int max,
                          int *n, struct sim_err *err)
{
  *n = 0;
  if (max < 1)
    return STORE_NOT_FOUND;
  if (st->ops->case_claim_many)
    return st->ops->case_claim_many(st, now, out, max, n, err);
  int rc = st->ops->case_claim(st, now, out, err); /* one: no batch statement (SQLite) */
  *n = rc == STORE_OK;
  return rc;
}

int store_case_done_many(struct store *st, struct store_case_end *e, int n, int64_t now,
                         struct sim_err *err)
{
  if (st->ops->case_done_many)
    return st->ops->case_done_many(st, e, n, now, err);
  int rc = STORE_OK;
  for (int i = 0; i < n; i++)
    if ((e[i].rc = st->ops->case_finish(st, e[i].seq, e[i].idx, e[i].token, e[i].part, NULL,
                                        NULL, NULL, now, err)) == STORE_ERR)
      rc = STORE_ERR;
  return rc;
}

int store_case_finish(struct store *st, int64_t seq, size_t idx, int64_t token, const char *part,
                      const char *problem, const char *message, int64_t now, struct sim_err *err)
{
  char *code = NULL, *info = NULL;
  if (!part && store_fail_split(problem ? problem : "{}", &code, &info) != 0) {
    free(code);
    free(info);
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory splitting a failure");
  }
  int rc = st->ops->case_finish(st, seq, idx, token, part, code, info, message, now, err);
  free(code);
  free(info);
  return rc;
}

int store_case_heartbeat(struct store *st, int64_t seq, size_t idx, int64_t token, int64_t now,
                         struct sim_err *err)
{
  return st->ops->case_heartbeat(st, seq, idx, token, now, err);
}

int store_case_release(struct store *st, int64_t seq, size_t idx, int64_t token, int64_t now,
                       struct sim_err *err)
{
  return st->ops->case_release(st, seq, idx, token, now, err);
}

int store_cases_state(struct store *st, int64_t seq, int64_t job_token,
                      struct store_cases_state *out, struct sim_err *err)
{
  memset(out, 0, sizeof *out);
  out->bad = -1;
  int rc = st->ops->cases_state(st, seq, job_token, out, err);
  if (rc == STORE_OK && out->problem) { /* the failed case's document (store_fail_doc) */
    char *doc = store_fail_doc(out->fail_code[0] ? out->fail_code : NULL, out->problem, 0, NULL);
    free(out->problem);
    out->problem = doc;
    if (!doc) {
      free(out->message);
      out->message = NULL;
      rc = sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory building a problem document");
    }
  }
  return rc;
}

int store_case_reap(struct store *st, int64_t now, int max_attempts, int *requeued, int *abandoned,
                    struct sim_err *err)
{
  *requeued = *abandoned = 0;
  return st->ops->case_reap(st, now, max_attempts, requeued, abandoned, err);
}

int store_claimable(struct store *st, int64_t *jobs, int64_t *cases)
{
  int64_t v[3] = {0, 0, 0};
  int rc = st->ops->claimable(st, v);
  *jobs = rc == STORE_OK ? v[0] : 0;
  *cases = rc == STORE_OK ? v[1] : 0;
  return rc;
}

int store_queue_units(struct store *st, int64_t *units)
{
  int64_t v[3] = {0, 0, 0};
  int rc = st->ops->claimable(st, v); /* the same read as store_claimable's */
  *units = rc == STORE_OK ? v[2] + v[1] : 0;
  return rc;
}
