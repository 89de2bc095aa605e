/*
 * srv_pool.c - the worker pool, the registry of running jobs, and synchronous waiters.
 *
 * A worker loops over, in this order:
 *   1. a sweep whose taken cases are all done and that is complete, failed or cancelled:
 *      it merges the parts (api_merge_cases) and finishes the job;
 *   2. an untaken case of a running sweep (api_execute_case), so a sweep's cases spread over
 *      every idle worker;
 *   3. a new job claimed from the store (priority, then age). A splittable job (more than
 *      one case: api_case_count at submission, store_claim.units) becomes a sweep in the
 *      registry; another job runs here at once (api_execute);
 * Every finished case of a sweep is stored (store_case_put) as it finishes; a sweep claimed
 * again after a crash or a shutdown starts with the stored cases done (store_cases_get) and
 * hands out only the others, so no finished case runs twice. The unit of resumption is the
 * case (for ride-limit one curve point's whole speed search). Progress is the mean over the
 * cases of each case's own progress (a finished case counts 1; a running one reports through
 * api_control.progress, ride-limit per finished run).
 *   4. otherwise it sleeps on the pool's condition variable (woken by new jobs, by sweeps and by
 *      dismissals; also every second, as a safety net).
 * Each running job has an atomic cancel flag: 1 = dismissed (the store already says so),
 * 2 = shutdown (the job goes back to the queue without counting the attempt), 3 = lease lost
 * (the store refused the heartbeat: dismissed on another node, or re-queued by a reaper after
 * this process stopped renewing; nothing more is written about the job). The api checks it
 * within one solver step.
 *
 * Leases (store.h): the lease thread renews the lease of every job this process runs every
 * --lease/3 s, runs the reaper (expired leases back to the queue, on every node) at the same
 * period, and between them waits for new work announced by other processes (store_wait_work:
 * PostgreSQL NOTIFY), waking idle workers at once; without notifications they poll.
 *
 * Waiters: a synchronous execution registers a waiter before its job is stored, then suspends
 * its connection unless the job has already finished. Finishing a job (or a dismissal) resumes
 * its waiters; the waiter thread resumes those whose deadline passed, and runs a passive WAL
 * checkpoint every second.
 */
#include "srv.h"
#include "thread_stop.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

/* Progress is written to the store at most this often per job (s): enough for a dashboard
 * polling every second, cheap for the single writer. */
#define PROGRESS_INTERVAL 0.25
/* s between an owner's looks at its jobs of cases when nothing else pokes it: progress is
 * written at most every PROGRESS_INTERVAL anyway */
#define SWEEP_LOOK 0.5
#define WORKER_NICE 5
/* Batches on PostgreSQL (each durable commit is a WAL flush and most of a small job's cost
 * there): a worker thread claims up to CLAIM_BATCH queued jobs in one statement and writes
 * their outcomes in one transaction, but only while the jobs it runs are short (a mean run
 * under BATCH_RUN_MAX s of CPU; a long job is claimed alone, so idle workers elsewhere take the
 * rest) and the queue holds more than a batch per worker thread here; a batch's first outcome
 * waits at most OUTCOME_HOLD s for the others. */
#define CLAIM_BATCH 8
#define BATCH_RUN_MAX 0.005
#define OUTCOME_HOLD 0.02

struct task {
  int64_t seq;
  char id[40];
  char process[64];
  json_t *inputs;       /* resolved inputs */
  atomic_int cancel;    /* 0 run, 1 dismissed, 2 shutdown, 3 lease lost */
  atomic_int ending;    /* finish() has begun: a refused heartbeat is the finished job's */
  double deadline;      /* CLOCK_MONOTONIC s, 0 = none */
  double t0;            /* CLOCK_MONOTONIC s at claim */
  int attempts;
  int64_t units;        /* the claim's (store_claim.units): > 1 a job of cases, else runs whole */
  size_t ncases;        /* 0: one api_execute run; else a job of cases (the pool lock guards
                         * the fields below) */
  double *case_frac;    /* ncases: progress 0..1 of the cases running on this node */
  size_t done;          /* cases finished, as the store said at the last look */
  size_t local_done;    /* cases stored by this node's workers since that look */
  double look_t;        /* CLOCK_MONOTONIC s of the last progress write of a look */
  int dirty;            /* progress to write: look at it within PROGRESS_INTERVAL */
  int check;            /* the store is to be asked how far the job is (sweep_check) */
  int looked;           /* sweep_check has read the store once */
  int finalizing;       /* a worker is looking at (or finishing) the job */
  int pinned;           /* the claiming worker still reads the task: not to be finalized */
  char *problem;        /* a failed case's problem document (the job's outcome), or NULL */
  struct sim_err err;
  pthread_mutex_t prog_lock; /* guards prog_last, prog_t */
  int prog_last;        /* percent last written */
  double prog_t;        /* CLOCK_MONOTONIC s of the last write */
  struct srv *srv;
  struct task *next_task;
};

/* A case claimed from the store and running here (of a job this node or another one holds). */
struct crun {
  int64_t seq;          /* the job */
  size_t idx;           /* the case */
  int64_t token;        /* the case's lease token */
  char id[40];          /* jobID (dismissals are by id) */
  atomic_int cancel;    /* as struct task's */
  struct crun *next;
};

struct srv_pool {
  pthread_mutex_t lock; /* guards tasks, cruns, stop, the task fields marked for sweeps */
  pthread_cond_t cond;
  pthread_t *threads;
  int n, started;
  struct task *tasks;
  struct crun *cruns;
  int stop;
  atomic_int busy, alive;
  pthread_mutex_t wlock; /* guards waiters, wstop */
  pthread_cond_t wcond;
  struct srv_waiter *waiters;
  pthread_t wthread;
  int wthread_started, wstop;
  _Atomic double run_mean; /* CPU s, moving mean of single runs here (-1: none yet) */
  _Atomic double case_mean; /* CPU s, the same of the cases run here */
  int batch;             /* the store batches claims and outcomes (store_batches) */
  pthread_t lthread;     /* leases: heartbeat, reaper, notifications */
  int lthread_started;
  atomic_int lstop;
};

/* ---- finishing a job */

static void task_free(struct task *t)
{
  if (!t)
    return;
  json_decref(t->inputs);
  free(t->case_frac);
  free(t->problem);
  pthread_mutex_destroy(&t->prog_lock);
  free(t);
}

static void registry_remove(struct srv_pool *p, struct task *t)
{
  pthread_mutex_lock(&p->lock);
  for (struct task **pp = &p->tasks; *pp; pp = &(*pp)->next_task)
    if (*pp == t) {
      *pp = t->next_task;
      break;
    }
  pthread_mutex_unlock(&p->lock);
}

/* Writes percent unless it is no news or (force 0) the last write was under PROGRESS_INTERVAL
 * ago. Returns 1 written, 0 no news, -1 held back (too soon, or another thread is writing). */
static int write_progress(struct task *t, int percent, int force)
{
  /* Progress may be reported from several threads: whoever holds the lock writes, the others
   * skip (the next report carries a newer percentage anyway). */
  if (pthread_mutex_trylock(&t->prog_lock) != 0)
    return -1;
  double now = srv_mono();
  int rc = percent > t->prog_last ? -1 : 0;
  if (rc && (force || now - t->prog_t >= PROGRESS_INTERVAL)) {
    t->prog_last = percent;
    t->prog_t = now;
    store_job_progress(t->srv->st, t->seq, t->attempts, percent, srv_now_ms());
    rc = 1;
  }
  pthread_mutex_unlock(&t->prog_lock);
  return rc;
}

static void progress_cb(void *ud, double percent)
{
  struct task *t = ud;
  if (!(percent >= 0))
    percent = 0;
  if (percent > 99)
    percent = 99; /* 100 is written with the result */
  write_progress(t, (int)percent, 0);
}

/* A failed outcome write (another process holds the write lock, the disk is full) is retried,
 * backing off from 50 ms to 1 s, until it succeeds or the server drains; the job stays
 * `running` meanwhile (a restart re-queues it if the server stops first). Returns 1 to retry. */
static int retry_write(struct srv *s, int *delay_ms)
{
  if (atomic_load(&s->draining))
    return 0;
  usleep((useconds_t)*delay_ms * 1000);
  *delay_ms = *delay_ms < 500 ? 2 * *delay_ms : 1000;
  return 1;
}

/* Fault hook for the tests (environment HSUSIM_FAULT_REPLY_LOST=1, read at the pool's start):
 * the first try of every outcome write (a batch's transaction, or a single job's statement)
 * reports a lost reply (STORE_ERR) although its COMMIT landed, the way a database restart or a
 * broken link between a COMMIT and its reply does. The outcomes are then written again one by
 * one and must find themselves stored (the store's succeed and fail are idempotent for the
 * lease holder), each job counted once. Under the hook a batching store claims batches
 * whatever the runs' length (claim_size), so a batch's fallback is reached too. */
static int fault_reply_lost;
/* Fault hook (HSUSIM_FAULT_CLAIM_PAUSE_MS=n): a worker sleeps n ms between a claim and the
 * jobs' registration, so a test can dismiss a claimed job that no task here knows of yet. */
static long fault_claim_pause_ms;

static int reply_lost(int rc, struct store_outcome *o, int n, struct sim_err *serr)
{
  if (!fault_reply_lost || rc != STORE_OK)
    return rc;
  srv_log(SRV_WARN, "fault hook: the outcome's commit landed, its reply is dropped", "{s:i}",
          "jobs", n);
  sim_err_set(serr, SIM_E_INTERNAL, NULL, "database: the reply was lost (fault hook)");
  for (int i = 0; i < n; i++)
    o[i].rc = STORE_ERR;
  return STORE_ERR;
}

/* The end of every job here: the log line, out of the registry, its waiters woken, freed. */
static void finish_end(struct srv *s, struct task *t, const char *what, double dur,
                       const char *errname, const struct sim_err *serr)
{
  if (serr->code)
    srv_log(SRV_ERROR, "job store write failed", "{s:s, s:s}", "job", t->id, "error", serr->text);
  srv_log(SRV_INFO, "job finished", "{s:s, s:s, s:s, s:f, s:i, s:s}", "job", t->id, "process",
          t->process, "outcome", what, "seconds", dur, "attempts", t->attempts, "error",
          errname);
  registry_remove(s->pool, t);
  srv_wait_notify(s, t->id);
  task_free(t);
}

/* A job stopped before its outcome (t->cancel set): given back to the queue (shutdown), or
 * nothing written (dismissed: the store says so already; lease lost: the job is another
 * claim's). */
static void finish_cancelled(struct srv *s, struct task *t, int cancel, double dur)
{
  struct sim_err serr = {0};
  const char *what = "requeued";
  if (cancel == 2) {
    if (store_job_requeue(s->st, t->seq, t->attempts, srv_now_ms(), &serr) == STORE_OK)
      atomic_fetch_add(&s->queued, 1);
  } else {
    if (cancel == 3)
      srv_log(SRV_WARN, "lease lost: the outcome is dropped (the job is another claim's now)",
              "{s:s, s:i}", "job", t->id, "token", t->attempts);
    srv_metrics_job(s, t->process, SRV_OUT_DISMISSED, dur);
    what = cancel == 3 ? "lease-lost" : "dismissed";
  }
  finish_end(s, t, what, dur, "", &serr);
}

/* The bytes of one outcome, owned until it is written. */
struct outcome_bytes {
  char *text;  /* the result's JSON text */
  void *gz;    /* its gzip (RFC 1952) */
  char *ptext; /* a failure's problem document */
  char etag[17];
};

/* Encodes task t's outcome into w: a result (steals nothing: result stays the caller's) as its
 * JSON text's gzip and hash, or a failure as its problem document (a failed case's, as its
 * worker wrote it, or err's) and message. 0, or -1 out of memory (serr filled). */
static int outcome_encode(struct task *t, const json_t *result, const struct sim_err *err,
                          int64_t now, struct store_outcome *w, struct outcome_bytes *b,
                          struct sim_err *serr)
{
  memset(w, 0, sizeof *w);
  memset(b, 0, sizeof *b);
  w->seq = t->seq;
  w->token = t->attempts;
  w->now = now;
  if (result) {
    b->text = api_dumps(result);
    size_t len = b->text ? strlen(b->text) : 0;
    b->gz = b->text ? srv_gzip(b->text, len, &w->gz_len) : NULL;
    if (!b->gz)
      return sim_err_set(serr, SIM_E_NOMEM, NULL, "out of memory encoding the result");
    srv_hash_hex(b->text, len, b->etag);
    w->gz = b->gz;
    w->raw_len = len;
    w->etag = b->etag;
    return 0;
  }
  json_t *prob = t->problem ? NULL : api_problem_from_err(err);
  b->ptext = t->problem ? t->problem : prob ? api_dumps(prob) : NULL;
  t->problem = NULL;
  json_decref(prob);
  w->problem = b->ptext ? b->ptext : "{}";
  w->message = err->text;
  return 0;
}

static void outcome_bytes_free(struct outcome_bytes *b)
{
  free(b->text);
  free(b->gz);
  free(b->ptext);
}

/* Stores the outcomes of n jobs that ended here (tasks[i] with results[i], or errs[i] when that
 * is NULL) in one store_job_outcomes call (one transaction on a batching store), wakes their
 * waiters and frees the tasks; a cancelled task is given back or dropped on its own. When the
 * write fails (STORE_ERR: the transaction, or a lost reply), each outcome not known to be
 * written is written again on its own, backing off (retry_write) until it is written or the
 * server drains: the store's idempotence makes a repeated write safe. Steals the results. */
static void finish_many(struct srv *s, struct task **tasks, json_t **results,
                        const struct sim_err *errs, int n)
{
  struct store_outcome o[CLAIM_BATCH];
  struct outcome_bytes b[CLAIM_BATCH];
  struct sim_err serr[CLAIM_BATCH];
  int idx[CLAIM_BATCH], k = 0;
  int64_t now = srv_now_ms();
  for (int i = 0; i < n; i++) {
    struct task *t = tasks[i];
    atomic_store(&t->ending, 1);
    int cancel = atomic_load(&t->cancel);
    double dur = srv_mono() - t->t0;
    memset(&serr[k], 0, sizeof serr[k]);
    if (cancel) {
      finish_cancelled(s, t, cancel, dur);
    } else if (outcome_encode(t, results[i], &errs[i], now, &o[k], &b[k], &serr[k]) != 0) {
      srv_metrics_job(s, t->process, SRV_OUT_DISMISSED, dur);
      finish_end(s, t, "store-error", dur, "", &serr[k]);
      outcome_bytes_free(&b[k]);
    } else {
      idx[k++] = i;
      continue;
    }
    json_decref(results[i]);
  }
  if (k == 0)
    return;
  struct sim_err berr = {0};
  int rc = reply_lost(store_job_outcomes(s->st, o, k, &berr), o, k, &berr);
  if (rc == STORE_ERR && k > 1)
    srv_log(SRV_WARN, "outcomes' transaction failed: each outcome is written again on its own",
            "{s:i, s:s}", "jobs", k, "error", berr.text);
  for (int j = 0; j < k; j++) {
    serr[j] = o[j].rc == STORE_ERR ? berr : (struct sim_err){0};
    for (int d = 50; o[j].rc == STORE_ERR && retry_write(s, &d);) {
      memset(&serr[j], 0, sizeof serr[j]);
      o[j].now = srv_now_ms();
      store_job_outcomes(s->st, &o[j], 1, &serr[j]);
    }
  }
  for (int j = 0; j < k; j++) {
    int i = idx[j], rcj = o[j].rc, success = results[i] != NULL;
    struct task *t = tasks[i];
    double dur = srv_mono() - t->t0;
    srv_metrics_job(s, t->process, rcj != STORE_OK ? SRV_OUT_DISMISSED
                                   : success        ? SRV_OUT_SUCCESSFUL
                                                    : SRV_OUT_FAILED, dur);
    if (rcj == STORE_REFUSED) /* fenced: dismissed, or the lease expired and the job moved on */
      srv_log(SRV_WARN, "outcome refused: the job is no longer held under this claim; outcome "
              "dropped", "{s:s, s:i}", "job", t->id, "token", t->attempts);
    const char *what = rcj == STORE_OK ? (success ? "successful" : "failed")
                       : rcj == STORE_REFUSED ? "refused" : "store-error";
    finish_end(s, t, what, dur, success ? "" : sim_err_name(errs[i].code), &serr[j]);
    outcome_bytes_free(&b[j]);
    json_decref(results[i]);
  }
}

/* Stores one job's outcome (finish_many of one), wakes its waiters, frees the task. Steals
 * result. */
static void finish(struct srv *s, struct task *t, json_t *result, const struct sim_err *err)
{
  finish_many(s, &t, &result, err, 1);
}

/* Adds a run of d s to a moving mean (-1: none yet; weight 0.2 for the new run). Every worker
 * thread updates the pool's means: a compare-and-swap loop, so that no update is lost. */
static void mean_add(_Atomic double *mean, double d)
{
  double m = atomic_load(mean), next;
  do
    next = m < 0 ? d : 0.8 * m + 0.2 * d;
  while (!atomic_compare_exchange_weak(mean, &m, next));
}

/* CPU s of the calling thread. The batch decisions (claim_size, case_claim_size) weigh a run
 * by its own computing: on a machine whose cores are all busy a 1 ms job takes 5-20 ms of wall
 * time, and measured by that the batches of 4 worker processes switched off (1.03 claims per
 * job in bench_pg.py at load 20) just when their round trips cost the most. */
static double thread_cpu(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One run of a job that runs whole; its CPU time goes into the pool's mean (claim_size). */
static json_t *run_whole(struct srv *s, struct task *t, struct sim_err *err)
{
  struct api_control ctl = {.cancel = &t->cancel, .progress = progress_cb, .progress_ud = t,
                            .deadline = t->deadline};
  double t1 = srv_mono();
  if (t1 - t->t0 > 0.001) { /* it waited in a batch: --job-timeout runs from its start */
    t->t0 = t1;
    t->deadline = s->cfg.job_timeout > 0 ? t1 + s->cfg.job_timeout : 0;
    ctl.deadline = t->deadline;
  }
  double c1 = thread_cpu();
  json_t *res = api_execute(t->process, t->inputs, &ctl, err);
  if (!res && !err->code)
    sim_err_set(err, SIM_E_INTERNAL, NULL, "the run returned no result and no error");
  mean_add(&s->pool->run_mean, thread_cpu() - c1);
  return res;
}

static void run_single(struct srv *s, struct task *t)
{
  struct sim_err err = {0};
  json_t *res = atomic_load(&t->cancel) ? NULL : run_whole(s, t, &err);
  finish(s, t, res, &err);
}

/* Runs a batch of claimed jobs that run whole, registered already (their leases are renewed
 * and a dismissal finds them while they wait), one after the other; the outcomes go to the
 * store together (finish_many), at the latest OUTCOME_HOLD s after the first of them. A drain
 * that begins meanwhile gives the jobs not yet started back at once. */
static void run_batch(struct srv *s, struct task **tasks, int n)
{
  json_t *res[CLAIM_BATCH];
  struct sim_err errs[CLAIM_BATCH];
  int k = 0;
  double first = 0;
  for (int i = 0; i < n; i++) {
    struct task *t = tasks[i];
    memset(&errs[i], 0, sizeof errs[i]);
    res[i] = NULL;
    int zero = 0;
    if (atomic_load(&s->draining))
      atomic_compare_exchange_strong(&t->cancel, &zero, 2);
    if (!atomic_load(&t->cancel))
      res[i] = run_whole(s, t, &errs[i]);
    if (first == 0)
      first = srv_mono();
    if (i == n - 1 || srv_mono() - first >= OUTCOME_HOLD) {
      finish_many(s, tasks + k, res + k, errs + k, i + 1 - k);
      k = i + 1;
      first = 0;
    }
  }
}

/* ---- jobs made of cases */

/* This node's task of job seq (caller holds the pool lock), or NULL. */
static struct task *task_of(struct srv_pool *p, int64_t seq)
{
  for (struct task *t = p->tasks; t; t = t->next_task)
    if (t->seq == seq)
      return t;
  return NULL;
}

/* Takes new queued cases into the hint and wakes the workers. */
static void cases_added(struct srv *s, int n)
{
  if (n <= 0)
    return;
  atomic_fetch_add(&s->cases_queued, n);
  pthread_mutex_lock(&s->pool->lock);
  pthread_cond_broadcast(&s->pool->cond);
  pthread_mutex_unlock(&s->pool->lock);
}

/* The merged result of a job whose cases are all stored: read them, merge, finish. */
static void sweep_merge(struct srv *s, struct task *t)
{
  struct sim_err err = {0};
  json_t *parts = json_array(), *res = NULL;
  size_t loaded = 0;
  for (size_t i = 0; parts && i < t->ncases; i++)
    json_array_append_new(parts, json_null());
  if (!parts)
    sim_err_set(&err, SIM_E_NOMEM, NULL, "out of memory");
  else if (store_cases_get(s->st, t->seq, parts, &loaded, &err) != STORE_OK)
    ; /* err filled; the job stays running and is looked at again */
  else if (loaded < t->ncases)
    sim_err_set(&err, SIM_E_INTERNAL, NULL, "%zu of %zu stored cases unreadable", t->ncases - loaded,
                t->ncases);
  if (parts && !err.code) {
    res = api_merge_cases(t->process, t->inputs, parts, &err); /* steals parts */
    parts = NULL;
    if (!res && !err.code)
      sim_err_set(&err, SIM_E_INTERNAL, NULL, "merging the cases failed");
  }
  json_decref(parts);
  finish(s, t, res, &err);
}

/* The owner's look at job t (pool lock not held, t->finalizing set): opens the cases not open
 * yet, writes progress (finished cases from the store plus the fractions of those running
 * here), and finishes the job when every case is stored, a case failed or was abandoned, the
 * job was cancelled, or it is no longer held here. Returns 1 if t was finished (and freed). */
static int sweep_check(struct srv *s, struct task *t)
{
  struct srv_pool *p = s->pool;
  if (atomic_load(&t->cancel)) {
    finish(s, t, NULL, &t->err);
    return 1;
  }
  pthread_mutex_lock(&p->lock);
  size_t before = t->local_done; /* in the store before the read below */
  t->dirty = 0;
  pthread_mutex_unlock(&p->lock);
  struct store_cases_state cs;
  struct sim_err e = {0};
  if (store_cases_state(s->st, t->seq, t->attempts, &cs, &e) != STORE_OK) {
    srv_log(SRV_WARN, "cases' state not read (asked again shortly)", "{s:s, s:s}", "job", t->id,
            "error", e.text);
    return 0;
  }
  int gone = 1;
  if (!cs.held) { /* dismissed elsewhere, or reaped: the job is not this claim's any more */
    int zero = 0;
    atomic_compare_exchange_strong(&t->cancel, &zero, 3);
    finish(s, t, NULL, &t->err);
  } else if (cs.bad >= 0) {
    struct sim_err fe = {0};
    if (cs.abandoned) {
      sim_err_set(&fe, SIM_E_INTERNAL, NULL, "case %lld abandoned: its workers stopped renewing "
                  "the lease, %d times (the maximum of attempts)", (long long)cs.bad, cs.attempts);
    } else {
      sim_err_set(&fe, SIM_E_INTERNAL, NULL, "%s", cs.message ? cs.message : "a case failed");
      t->problem = cs.problem; /* the case's own problem document is the job's */
      cs.problem = NULL;
    }
    finish(s, t, NULL, &fe);
  } else if (cs.done >= t->ncases) {
    write_progress(t, 99, 1); /* every case shows while the parts are merged */
    sweep_merge(s, t);
  } else if (t->deadline > 0 && srv_mono() > t->deadline + SWEEP_LOOK) {
    /* past --job-timeout: the cases fail on their own deadline (run_case); this catches a
     * job whose cases are not running anywhere */
    struct sim_err te = {0};
    sim_err_set(&te, SIM_E_TIMEOUT, NULL, "the job ran past --job-timeout (%g s)",
                s->cfg.job_timeout);
    finish(s, t, NULL, &te);
  } else {
    gone = 0;
    if (!t->looked && cs.done)
      srv_log(SRV_INFO, "job resumed", "{s:s, s:I, s:I}", "job", t->id, "cases_done",
              (json_int_t)cs.done, "cases", (json_int_t)t->ncases);
    t->looked = 1;
    if (cs.done + cs.open < t->ncases) {
      int opened = 0;
      int rc = store_cases_open(s->st, t->seq, t->attempts, t->ncases, srv_now_ms(), &opened, &e);
      if (rc == STORE_OK)
        cases_added(s, opened);
      else if (rc == STORE_ERR)
        srv_log(SRV_WARN, "cases not opened (tried again shortly)", "{s:s, s:s}", "job", t->id,
                "error", e.text);
    }
    long hint = atomic_load(&s->cases_queued);
    if ((size_t)hint < cs.queued) /* e.g. given back by a shutdown, or after a restart */
      cases_added(s, (int)(cs.queued - (size_t)hint));
    pthread_mutex_lock(&p->lock);
    double sum = (double)cs.done;
    for (size_t k = 0; t->case_frac && k < t->ncases; k++)
      sum += t->case_frac[k];
    t->done = cs.done;
    t->local_done -= before < t->local_done ? before : t->local_done;
    pthread_mutex_unlock(&p->lock);
    int w = write_progress(t, (int)(99.0 * (sum < (double)t->ncases ? sum : (double)t->ncases) /
                                    (double)t->ncases), 0);
    pthread_mutex_lock(&p->lock);
    if (w > 0)
      t->look_t = srv_mono(); /* cases_ended asks for the next look PROGRESS_INTERVAL later */
    else if (w < 0)
      t->dirty = 1;         /* the lease thread asks again within PROGRESS_INTERVAL */
    pthread_mutex_unlock(&p->lock);
  }
  free(cs.problem);
  free(cs.message);
  return gone;
}

struct case_ctx {
  struct srv *s;
  struct crun *r;
};

/* A case's own progress, into its owner's fractions when the owner runs here. */
static void case_progress_cb(void *ud, double percent)
{
  struct case_ctx *c = ud;
  struct srv_pool *p = c->s->pool;
  if (!(percent >= 0))
    percent = 0;
  if (percent > 100)
    percent = 100;
  pthread_mutex_lock(&p->lock);
  struct task *t = task_of(p, c->r->seq);
  if (t && t->case_frac && c->r->idx < t->ncases)
    t->case_frac[c->r->idx] = percent / 100.0;
  pthread_mutex_unlock(&p->lock);
}

static void crun_unlink(struct srv_pool *p, struct crun *r)
{
  for (struct crun **pp = &p->cruns; *pp; pp = &(*pp)->next)
    if (*pp == r) {
      *pp = r->next;
      break;
    }
}

/* What became of the write of a case's end (rc of store_case_finish or of its batch's
 * store_case_done_many; part: a finished case's): counted, or logged. */
static void case_written(struct srv *s, const struct store_case_claim *c, int rc, int part,
                         const struct sim_err *serr)
{
  if (rc == STORE_OK && part)
    atomic_fetch_add(&s->cases_run, 1);
  else if (rc == STORE_REFUSED)
    srv_log(SRV_WARN, "case refused: no longer held under this claim (reaped, or the job ended); "
            "dropped", "{s:s, s:I, s:I}", "job", c->id, "case", (json_int_t)c->idx, "token",
            (json_int_t)c->token);
  else if (rc == STORE_ERR)
    srv_log(SRV_WARN, "case not stored (its lease expires and it runs again)", "{s:s, s:I, s:s}",
            "job", c->id, "case", (json_int_t)c->idx, "error", serr->text);
}

/* Stores a failed case's problem for its owner to report; a failed write is retried as an
 * outcome is. */
static void case_fail_store(struct srv *s, const struct store_case_claim *cc,
                            const struct sim_err *err)
{
  json_t *prob = api_problem_from_err(err);
  char *ptext = prob ? api_dumps(prob) : NULL;
  struct sim_err serr = {0};
  int rc;
  for (int d = 50;;) {
    serr.code = SIM_OK;
    rc = store_case_finish(s->st, cc->seq, cc->idx, cc->token, NULL, ptext ? ptext : "{}",
                           err->text, srv_now_ms(), &serr);
    if (rc != STORE_ERR || !retry_write(s, &d))
      break;
  }
  case_written(s, cc, rc, 0, &serr);
  free(ptext);
  json_decref(prob);
}

/* After cases of job seq ended here (stored: how many were stored; failed: one failed or
 * went back), tells its owner when it runs here (caller holds the pool lock): a failure, or
 * the last case by the owner's count, makes it look at once; stored cases otherwise at most
 * every PROGRESS_INTERVAL (the lease thread looks at a dirty owner within as long), so the
 * progress shows each finished case within 2 x PROGRESS_INTERVAL without a store read per
 * case. */
static void cases_ended(struct srv_pool *p, int64_t seq, size_t stored, int failed)
{
  struct task *t = task_of(p, seq);
  if (!t || !t->ncases)
    return;
  t->local_done += stored;
  if (failed || t->done + t->local_done >= t->ncases ||
      srv_mono() - t->look_t >= PROGRESS_INTERVAL)
    t->check = 1;
  else if (stored)
    t->dirty = 1;
}

/* A case of a batch: its claim, its registration here, its part once run. */
struct cslot {
  struct crun r;
  struct case_ctx ctx;
  char *part;           /* the finished case's part, JSON text, until stored */
};

/* Stores the finished cases of slots w[0..n-1] in one write (store_case_done_many; a failed
 * write is retried as an outcome is), unregisters them and tells their owners. */
static void cases_flush(struct srv *s, struct store_case_claim *cc, struct cslot *w, int *idx,
                        int n)
{
  struct srv_pool *p = s->pool;
  struct store_case_end e[CLAIM_BATCH];
  for (int j = 0; j < n; j++)
    e[j] = (struct store_case_end){.seq = cc[idx[j]].seq, .idx = cc[idx[j]].idx,
                                   .token = cc[idx[j]].token, .part = w[idx[j]].part};
  struct sim_err serr = {0};
  for (int d = 50; n > 0;) {
    serr.code = SIM_OK;
    if (store_case_done_many(s->st, e, n, srv_now_ms(), &serr) == STORE_OK || !retry_write(s, &d))
      break;
  }
  pthread_mutex_lock(&p->lock);
  for (int j = 0; j < n; j++) {
    struct store_case_claim *c = &cc[idx[j]];
    crun_unlink(p, &w[idx[j]].r);
    case_written(s, c, e[j].rc, 1, &serr);
    struct task *own = task_of(p, c->seq);
    if (own && own->case_frac && c->idx < own->ncases)
      own->case_frac[c->idx] = 0.0; /* counted among the finished cases from now on */
    cases_ended(p, c->seq, e[j].rc == STORE_OK, e[j].rc != STORE_OK);
    free(w[idx[j]].part);
    w[idx[j]].part = NULL;
  }
  pthread_cond_broadcast(&p->cond);
  pthread_mutex_unlock(&p->lock);
}

/* Runs claimed cases cc[0..n-1] (of jobs held here or elsewhere) one after the other, all
 * registered first (their leases are renewed and a dismissal finds them while they wait), and
 * stores the finished ones together (cases_flush), at the latest OUTCOME_HOLD s after the
 * first of them; a failed case is stored alone at once (its owner fails the job). */
static void run_cases(struct srv *s, struct store_case_claim *cc, int n)
{
  struct srv_pool *p = s->pool;
  struct cslot w[CLAIM_BATCH];
  int pend[CLAIM_BATCH], k = 0;
  pthread_mutex_lock(&p->lock);
  for (int i = 0; i < n; i++) {
    memset(&w[i], 0, sizeof w[i]);
    w[i].r = (struct crun){.seq = cc[i].seq, .idx = cc[i].idx, .token = cc[i].token};
    memcpy(w[i].r.id, cc[i].id, sizeof w[i].r.id);
    w[i].ctx = (struct case_ctx){s, &w[i].r};
    struct task *own = task_of(p, cc[i].seq);
    if (own && atomic_load(&own->cancel))
      atomic_store(&w[i].r.cancel, atomic_load(&own->cancel));
    w[i].r.next = p->cruns;
    p->cruns = &w[i].r;
  }
  pthread_mutex_unlock(&p->lock);
  json_t *inputs = NULL;
  int64_t inputs_of = -1;
  double first = 0;
  for (int i = 0; i < n; i++) {
    struct crun *r = &w[i].r;
    struct sim_err err = {0};
    json_t *res = NULL;
    if (!atomic_load(&r->cancel)) {
      if (inputs_of != cc[i].seq) { /* a batch's cases are mostly of one job: parsed once */
        json_decref(inputs);
        inputs = json_loads(cc[i].inputs, JSON_REJECT_DUPLICATES, NULL);
        inputs_of = cc[i].seq;
      }
      /* --job-timeout runs from the job's start (its holder's clock; a node whose clock is
       * off shifts the deadline of the cases it runs by as much) */
      double deadline = 0;
      if (s->cfg.job_timeout > 0) {
        double left = s->cfg.job_timeout - (double)(srv_now_ms() - cc[i].started) / 1000.0;
        deadline = srv_mono() + (left < s->cfg.job_timeout ? left : s->cfg.job_timeout);
        if (deadline <= 0)
          deadline = 1e-9; /* past already (0 would mean none) */
      }
      struct api_control ctl = {.cancel = &r->cancel, .progress = case_progress_cb,
                                .progress_ud = &w[i].ctx, .deadline = deadline};
      double t1 = thread_cpu();
      if (!inputs)
        sim_err_set(&err, SIM_E_INTERNAL, NULL, "stored inputs are not valid JSON");
      else
        res = api_execute_case(cc[i].process, inputs, cc[i].idx, &ctl, &err);
      if (inputs && !res && !err.code)
        sim_err_set(&err, SIM_E_INTERNAL, NULL, "case %zu returned no result", cc[i].idx);
      mean_add(&p->case_mean, thread_cpu() - t1);
    }
    int cancel = atomic_load(&r->cancel);
    if (cancel == 0 && res && !(w[i].part = api_dumps(res)))
      sim_err_set(&err, SIM_E_NOMEM, NULL, "out of memory encoding the case");
    json_decref(res);
    if (w[i].part) {
      pend[k++] = i;
      if (first == 0)
        first = srv_mono();
    } else {
      if (cancel == 2) { /* shutdown: back to the queue, for another worker */
        if (store_case_release(s->st, cc[i].seq, cc[i].idx, cc[i].token, srv_now_ms(),
                               NULL) == STORE_OK)
          atomic_fetch_add(&s->cases_queued, 1);
      } else if (cancel == 3) {
        srv_log(SRV_WARN, "case lease lost: the case is dropped (another claim's now)",
                "{s:s, s:I, s:I}", "job", cc[i].id, "case", (json_int_t)cc[i].idx, "token",
                (json_int_t)cc[i].token);
      } else if (cancel == 0) {
        case_fail_store(s, &cc[i], &err);
      }
      pthread_mutex_lock(&p->lock);
      crun_unlink(p, r);
      struct task *own = task_of(p, cc[i].seq);
      if (own && own->case_frac && cc[i].idx < own->ncases)
        own->case_frac[cc[i].idx] = 0.0;
      cases_ended(p, cc[i].seq, 0, 1);
      pthread_cond_broadcast(&p->cond);
      pthread_mutex_unlock(&p->lock);
    }
    if (k && (i == n - 1 || srv_mono() - first >= OUTCOME_HOLD)) {
      cases_flush(s, cc, w, pend, k);
      k = 0;
      first = 0;
    }
  }
  json_decref(inputs);
}

/* ---- the worker */

static struct task *task_from_claim(struct srv *s, struct store_claim *c)
{
  struct task *t = calloc(1, sizeof *t);
  if (!t)
    return NULL;
  t->srv = s;
  pthread_mutex_init(&t->prog_lock, NULL);
  t->seq = c->seq;
  memcpy(t->id, c->id, sizeof t->id);
  memcpy(t->process, c->process, sizeof t->process);
  t->attempts = c->attempts;
  t->units = c->units;
  t->t0 = srv_mono();
  t->deadline = s->cfg.job_timeout > 0 ? t->t0 + s->cfg.job_timeout : 0;
  t->prog_last = 0;
  t->prog_t = t->t0;
  json_error_t jerr;
  t->inputs = json_loads(c->inputs, JSON_REJECT_DUPLICATES, &jerr);
  return t;
}

/* Puts a claimed job into the registry (its lease renewed from now on, a dismissal finds it),
 * with its log line; pinned: no other worker looks at (and frees) it while the caller still
 * reads it. Caller holds no lock. */
static void job_register(struct srv_pool *p, struct task *t, int pinned)
{
  srv_log(SRV_DEBUG, "job started", "{s:s, s:s, s:i, s:I}", "job", t->id, "process", t->process,
          "attempt", t->attempts, "cases", (json_int_t)t->ncases);
  pthread_mutex_lock(&p->lock);
  t->next_task = p->tasks;
  p->tasks = t;
  t->pinned = pinned;
  pthread_mutex_unlock(&p->lock);
}

/* Registers a claimed job and runs it (one run) or makes it a job of cases, whose cases any
 * worker on any node then claims (the first sweep_check opens them). Caller holds no lock. */
static void job_start(struct srv *s, struct task *t)
{
  struct srv_pool *p = s->pool;
  if (!t->inputs) {
    struct sim_err e;
    sim_err_set(&e, SIM_E_INTERNAL, NULL, "stored inputs are not valid JSON");
    job_register(p, t, 0);
    finish(s, t, NULL, &e);
    return;
  }
  /* the cases as counted at submission (api_case_count, stored in jobs.units); a job of one
   * case runs whole: api_execute is made of the same case and merge, the same bytes */
  size_t n = t->units > 1 ? (size_t)t->units : 0;
  if (n > 0) {
    t->ncases = n;
    t->case_frac = calloc(n, sizeof *t->case_frac); /* NULL: finished cases only */
    t->check = 1;
  }
  job_register(p, t, 1);
  /* A dismissal between the claim and the registration found no task to cancel: the job's
   * status is read once now. Not for a job that runs whole on a batching store (PostgreSQL: a
   * round trip per job, ~10 % of a small job's cost there): its outcome write is fenced and
   * refused then, and its next heartbeat (within --lease/3 s) stops a long run; on SQLite the
   * read is local (microseconds) and spares the run. */
  struct store_job cur;
  if ((n > 0 || !p->batch) && store_job_get(s->st, t->id, &cur, NULL) == STORE_OK) {
    if (cur.status == STORE_DISMISSED)
      atomic_store(&t->cancel, 1);
    store_job_clear(&cur);
  }
  pthread_mutex_lock(&p->lock);
  t->pinned = 0;
  if (n) {
    pthread_cond_broadcast(&p->cond);
    pthread_mutex_unlock(&p->lock);
    return;
  }
  pthread_mutex_unlock(&p->lock);
  run_single(s, t);
}

/* How many jobs to claim at once: 1, or on a batching store while the runs here are short,
 * CLAIM_BATCH (the claim takes what is queued, up to that). Not the queue's share per worker:
 * a worker node's count of queued jobs is stale between notifications (other nodes' claims
 * are not announced), and a batch of short runs holds its jobs CLAIM_BATCH x BATCH_RUN_MAX
 * = 40 ms at most (but a long job among short ones delays the rest of its batch: README). */
static int claim_size(struct srv *s)
{
  struct srv_pool *p = s->pool;
  double m = atomic_load(&p->run_mean);
  return p->batch && (fault_reply_lost || (m >= 0 && m <= BATCH_RUN_MAX)) ? CLAIM_BATCH : 1;
}

/* Claims new jobs (claim_size: one, or a batch in one statement): STORE_OK (claimed and run
 * or registered), STORE_NOT_FOUND, STORE_ERR. */
static int job_claim_one(struct srv *s)
{
  struct srv_pool *p = s->pool;
  struct store_claim c[CLAIM_BATCH];
  struct sim_err err = {0};
  int n = 0, max = claim_size(s);
  int rc = store_job_claim_many(s->st, srv_now_ms(), c, max, &n, &err);
  if (rc == STORE_ERR)
    srv_log(SRV_ERROR, "claim failed", "{s:s}", "error", err.text);
  if (rc != STORE_OK)
    return rc;
  if (fault_claim_pause_ms > 0) /* the fault hook: a dismissal may come before the registration */
    usleep((useconds_t)fault_claim_pause_ms * 1000);
  atomic_fetch_sub(&s->queued, n);
  struct task *whole[CLAIM_BATCH];
  int nw = 0;
  for (int i = 0; i < n; i++) {
    struct task *t = task_from_claim(s, &c[i]);
    if (!t && store_job_requeue(s->st, c[i].seq, c[i].token, srv_now_ms(), NULL) == STORE_OK)
      atomic_fetch_add(&s->queued, 1); /* out of memory: give the job back */
    store_claim_clear(&c[i]);
    if (!t)
      continue;
    if (n == 1 || !t->inputs || t->units > 1) {
      job_start(s, t); /* runs it now, or registers a job of cases, or fails it */
      continue;
    }
    job_register(p, t, 0);
    whole[nw++] = t;
  }
  run_batch(s, whole, nw);
  return STORE_OK;
}

/* How many cases to claim at once: as claim_size, from the cases run here. */
static int case_claim_size(struct srv *s)
{
  struct srv_pool *p = s->pool;
  double m = atomic_load(&p->case_mean);
  return p->batch && m >= 0 && m <= BATCH_RUN_MAX ? CLAIM_BATCH : 1;
}

/* Claims and runs cases of running jobs (case_claim_size: one, or a batch in one statement):
 * STORE_OK, STORE_NOT_FOUND (the hint is cleared unless cases were added meanwhile),
 * STORE_ERR. */
static int case_claim_one(struct srv *s)
{
  long hint = atomic_load(&s->cases_queued);
  struct store_case_claim cc[CLAIM_BATCH];
  struct sim_err err = {0};
  int n = 0;
  int rc = store_case_claim_many(s->st, srv_now_ms(), cc, case_claim_size(s), &n, &err);
  if (rc == STORE_OK) {
    if (atomic_fetch_sub(&s->cases_queued, n) - n < 0)
      atomic_store(&s->cases_queued, 1); /* a hint, never below 0 while a case was found */
    run_cases(s, cc, n);
  } else if (rc == STORE_NOT_FOUND) {
    atomic_compare_exchange_strong(&s->cases_queued, &hint, 0);
  } else {
    srv_log(SRV_ERROR, "case claim failed", "{s:s}", "error", err.text);
  }
  for (int i = 0; i < n; i++)
    store_case_claim_clear(&cc[i]);
  return rc;
}

/* Whether this node holds a job of cases (caller holds the pool lock). */
static int holds_sweep(struct srv_pool *p)
{
  for (struct task *t = p->tasks; t; t = t->next_task)
    if (t->ncases)
      return 1;
  return 0;
}

/* A job of cases of this node's to look at (caller holds the lock), marked finalizing. */
static struct task *sweep_due(struct srv_pool *p)
{
  for (struct task *t = p->tasks; t; t = t->next_task)
    if (t->ncases && !t->finalizing && !t->pinned && (t->check || atomic_load(&t->cancel))) {
      t->finalizing = 1;
      t->check = 0;
      return t;
    }
  return NULL;
}

/* Sleeps until woken, or the poll interval: a worker node learns of work submitted through
 * other processes from notifications (the lease thread) and by polling the store's claimable
 * work (queued jobs, queued cases of running jobs) with backoff from 50 ms to 1 s while there
 * is none. Called and returns with the pool lock held. */
static void worker_sleep(struct srv *s, struct srv_pool *p, long *poll_ms)
{
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  if (s->cfg.role == SRV_ROLE_WORKER) {
    ts.tv_nsec += *poll_ms * 1000000L;
    ts.tv_sec += ts.tv_nsec / 1000000000L;
    ts.tv_nsec %= 1000000000L;
  } else {
    ts.tv_sec += 1;
  }
  pthread_cond_timedwait(&p->cond, &p->lock, &ts);
  if (s->cfg.role == SRV_ROLE_WORKER && !atomic_load(&s->draining)) {
    pthread_mutex_unlock(&p->lock);
    int64_t jobs, cases;
    if (store_claimable(s->st, &jobs, &cases) == STORE_OK) {
      atomic_store(&s->queued, (long)jobs);
      atomic_store(&s->cases_queued, (long)cases);
    }
    *poll_ms = atomic_load(&s->queued) > 0 || atomic_load(&s->cases_queued) > 0 ? 50
               : *poll_ms < 500                                                  ? 2 * *poll_ms
                                                                                 : 1000;
    pthread_mutex_lock(&p->lock);
  }
}

/* A short wait when a claim found nothing although the counter says a job is queued: a
 * submission reserved its place but has not committed yet (its srv_pool_notify wakes us).
 * Caller holds the lock. */
static void worker_wait_commit(struct srv_pool *p)
{
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  ts.tv_nsec += 2000000;
  if (ts.tv_nsec >= 1000000000L) {
    ts.tv_sec++;
    ts.tv_nsec -= 1000000000L;
  }
  pthread_cond_timedwait(&p->cond, &p->lock, &ts);
}

/* Runs fn(s) outside the pool lock, counted busy. */
static int busy_call(struct srv *s, int (*fn)(struct srv *))
{
  struct srv_pool *p = s->pool;
  atomic_fetch_add(&p->busy, 1);
  pthread_mutex_unlock(&p->lock);
  int rc = fn(s);
  if (rc == STORE_ERR)
    usleep(100000); /* store trouble: back off a little instead of spinning */
  atomic_fetch_sub(&p->busy, 1);
  pthread_mutex_lock(&p->lock);
  return rc;
}

static void *worker_main(void *arg)
{
  struct srv *s = arg;
  struct srv_pool *p = s->pool;
  /* Workers run at a lower CPU priority (nice +WORKER_NICE, per thread on Linux) than the
   * HTTP threads: with every core busy simulating, requests are still answered promptly. */
  setpriority(PRIO_PROCESS, (id_t)syscall(SYS_gettid), WORKER_NICE);
  int empty_claims = 0; /* claims in a row that found nothing although queued > 0 */
  long poll_ms = 50;    /* worker role: the store's poll interval (backoff) */
  atomic_fetch_add(&p->alive, 1);
  pthread_mutex_lock(&p->lock);
  while (!p->stop) {
    /* 1: a job of cases held here that is to be looked at (finished, failed, cancelled) */
    struct task *due = sweep_due(p);
    if (due) {
      atomic_fetch_add(&p->busy, 1);
      pthread_mutex_unlock(&p->lock);
      int gone = sweep_check(s, due);
      atomic_fetch_sub(&p->busy, 1);
      pthread_mutex_lock(&p->lock);
      if (!gone)
        due->finalizing = 0;
      continue;
    }
    /* 2: a case of any running job; while draining only as long as this node holds a job of
     * cases (its grace period is for finishing those) */
    int draining = atomic_load(&s->draining);
    if (atomic_load(&s->cases_queued) > 0 && (!draining || holds_sweep(p))) {
      busy_call(s, case_claim_one);
      continue;
    }
    /* 3: a new job */
    if (!draining && atomic_load(&s->queued) > 0) {
      int rc = busy_call(s, job_claim_one);
      if (rc != STORE_NOT_FOUND) {
        empty_claims = rc == STORE_OK ? 0 : empty_claims;
        continue;
      }
      /* The counter is exact once submissions commit; the bound on short waits only keeps a
       * counting mistake from turning into a busy loop. */
      if (atomic_load(&s->queued) > 0 && !atomic_load(&s->draining) && ++empty_claims < 500) {
        worker_wait_commit(p);
        continue;
      }
    }
    /* 4: sleep */
    worker_sleep(s, p, &poll_ms);
  }
  pthread_mutex_unlock(&p->lock);
  atomic_fetch_sub(&p->alive, 1);
  return NULL;
}

/* ---- leases */

/* Renews the lease of every job this process runs; a refused renewal (STORE_REFUSED) stops the
 * job (cancel 3): its outcome would be refused anyway. */
#define LEASE_BATCH (SRV_WORKERS_MAX * CLAIM_BATCH)

/* The same for the cases running here (up to CLAIM_BATCH per worker thread: run_cases
 * registers a claimed batch at once, so LEASE_BATCH covers the most a node can hold). */
static void heartbeat_cases(struct srv *s, struct srv_pool *p, int *lost)
{
  int64_t seq[LEASE_BATCH], tok[LEASE_BATCH]; /* 48 KiB on the lease thread's stack */
  size_t idx[LEASE_BATCH];
  int n = 0;
  pthread_mutex_lock(&p->lock);
  for (struct crun *r = p->cruns; r && n < LEASE_BATCH; r = r->next, n++) {
    seq[n] = r->seq;
    idx[n] = r->idx;
    tok[n] = r->token;
  }
  pthread_mutex_unlock(&p->lock);
  for (int i = 0; i < n; i++) {
    struct sim_err err = {0};
    int rc = store_case_heartbeat(s->st, seq[i], idx[i], tok[i], srv_now_ms(), &err);
    if (rc == STORE_ERR)
      srv_log(SRV_WARN, "case lease not renewed (store unreachable); the case keeps running",
              "{s:I, s:I, s:s}", "seq", (json_int_t)seq[i], "case", (json_int_t)idx[i], "error",
              err.text);
    if (rc != STORE_REFUSED)
      continue;
    pthread_mutex_lock(&p->lock);
    for (struct crun *r = p->cruns; r; r = r->next) {
      int zero = 0;
      if (r->seq == seq[i] && r->idx == idx[i] && r->token == tok[i] &&
          atomic_compare_exchange_strong(&r->cancel, &zero, 3))
        *lost = 1;
    }
    pthread_mutex_unlock(&p->lock);
  }
}
static void heartbeat_all(struct srv *s, struct srv_pool *p)
{
  int64_t seq[LEASE_BATCH]; /* 24 KiB on the lease thread's stack */
  int tok[LEASE_BATCH], n = 0;
  pthread_mutex_lock(&p->lock);
  for (struct task *t = p->tasks; t && n < LEASE_BATCH; t = t->next_task) {
    seq[n] = t->seq;
    tok[n++] = t->attempts;
  }
  pthread_mutex_unlock(&p->lock);
  int lost = 0;
  for (int i = 0; i < n; i++) {
    struct sim_err err = {0};
    int rc = store_job_heartbeat(s->st, seq[i], tok[i], srv_now_ms(), &err);
    if (rc == STORE_ERR) {
      srv_log(SRV_WARN, "lease not renewed (store unreachable); the job keeps running",
              "{s:I, s:s}", "seq", (json_int_t)seq[i], "error", err.text);
      continue;
    }
    if (rc != STORE_REFUSED)
      continue;
    pthread_mutex_lock(&p->lock);
    for (struct task *t = p->tasks; t; t = t->next_task)
      if (t->seq == seq[i] && t->attempts == tok[i] && !atomic_load(&t->ending)) {
        int zero = 0;
        if (atomic_compare_exchange_strong(&t->cancel, &zero, 3)) {
          srv_log(SRV_WARN, "lease lost: the job is stopped here", "{s:s, s:i}", "job", t->id,
                  "token", t->attempts);
          lost = 1;
        }
      }
    pthread_mutex_unlock(&p->lock);
  }
  heartbeat_cases(s, p, &lost);
  if (lost)
    pthread_cond_broadcast(&p->cond);
}

/* Learns the claimable work from the store (queued jobs, queued cases of running jobs), asks
 * the owners of jobs of cases held here to look at the store, and wakes the idle workers. */
static void wake_workers(struct srv *s, struct srv_pool *p)
{
  int64_t jobs, cases;
  if (store_claimable(s->st, &jobs, &cases) == STORE_OK) {
    atomic_store(&s->queued, (long)jobs);
    atomic_store(&s->cases_queued, (long)cases);
  }
  pthread_mutex_lock(&p->lock);
  for (struct task *t = p->tasks; t; t = t->next_task)
    if (t->ncases)
      t->check = 1;
  pthread_cond_broadcast(&p->cond);
  pthread_mutex_unlock(&p->lock);
}

static void *lease_main(void *arg)
{
  struct srv *s = arg;
  struct srv_pool *p = s->pool;
  double period = s->cfg.lease / 3.0, now = srv_mono();
  double next_beat = now + period, next_reap = now + period, next_sweep = now + PROGRESS_INTERVAL;
  double next_look = now + SWEEP_LOOK;
  while (!atomic_load(&p->lstop)) {
    now = srv_mono();
    if (now >= next_beat) {
      heartbeat_all(s, p);
      next_beat = now + period;
    }
    if (now >= next_reap) {
      int rq = 0, fl = 0;
      struct sim_err err = {0};
      if (store_reap(s->st, srv_now_ms(), s->cfg.max_attempts, &rq, &fl, &err) != STORE_OK)
        srv_log(SRV_WARN, "reaper: store unreachable", "{s:s}", "error", err.text);
      else if (rq || fl)
        srv_log(SRV_INFO, "reaper: expired leases", "{s:i, s:i}", "requeued", rq,
                "failed_abandoned", fl);
      int crq = 0, cab = 0;
      if (store_case_reap(s->st, srv_now_ms(), s->cfg.max_attempts, &crq, &cab, &err) != STORE_OK)
        srv_log(SRV_WARN, "case reaper: store unreachable", "{s:s}", "error", err.text);
      else if (crq || cab)
        srv_log(SRV_INFO, "case reaper: expired case leases", "{s:i, s:i}", "requeued", crq,
                "abandoned", cab);
      if ((rq || crq || cab) && p->n > 0)
        wake_workers(s, p);
      next_reap = now + period;
    }
    if (now >= next_sweep) {
      /* owners of jobs of cases look at the store twice a second (progress, and cases that
       * finished on other nodes without a notification: SQLite, a lost NOTIFY), and every
       * PROGRESS_INTERVAL when cases finished here since their last look (cases_ended) */
      int all = now >= next_look;
      pthread_mutex_lock(&p->lock);
      int any = 0;
      for (struct task *t = p->tasks; t; t = t->next_task)
        if (t->ncases && (all || t->dirty))
          any = t->check = 1;
      if (any)
        pthread_cond_broadcast(&p->cond);
      pthread_mutex_unlock(&p->lock);
      next_sweep = now + PROGRESS_INTERVAL;
      if (all)
        next_look = now + SWEEP_LOOK;
    }
    double until = next_beat < next_reap ? next_beat : next_reap;
    until = until < next_sweep ? until : next_sweep;
    /* at most 250 ms per wait: the stop flag is seen that fast */
    int ms = (int)((until - srv_mono()) * 1000.0);
    ms = ms < 1 ? 1 : ms > 250 ? 250 : ms;
    int w = p->n > 0 ? store_wait_work(s->st, ms) : STORE_ERR;
    if (w == STORE_OK)
      wake_workers(s, p);
    else if (w == STORE_ERR)
      usleep((useconds_t)ms * 1000);
  }
  return NULL;
}

/* ---- waiters */

/* An api node's waiters: their jobs finish in other processes, so the store is asked. Called
 * with p->wlock held; releases it meanwhile. At most API_POLL_MAX jobs per round (synchronous
 * requests beyond that are seen in the next rounds, 50 ms apart). */
#define API_POLL_MAX 64
static void api_poll_waiters(struct srv *s, struct srv_pool *p)
{
  char ids[API_POLL_MAX][40];
  int n = 0;
  for (struct srv_waiter *w = p->waiters; w && n < API_POLL_MAX; w = w->next)
    memcpy(ids[n++], w->id, sizeof ids[0]);
  pthread_mutex_unlock(&p->wlock);
  for (int i = 0; i < n; i++) {
    struct store_job j;
    if (store_job_get(s->st, ids[i], &j, NULL) != STORE_OK)
      continue;
    int end = j.status == STORE_SUCCESSFUL || j.status == STORE_FAILED ||
              j.status == STORE_DISMISSED;
    store_job_clear(&j);
    if (end)
      srv_wait_notify(s, ids[i]);
  }
  pthread_mutex_lock(&p->wlock);
}

/* s between WAL checkpoints (store_checkpoint): the WAL passes its bound by at most this long
 * of writes before it is reset. A passive checkpoint with nothing new to copy costs a few us. */
#define CKPT_PERIOD 0.25
/* s between retention sweeps (--retention, --max-results-bytes): a job may outlive its limit
 * by this long */
#define RETAIN_PERIOD 5.0

static void removed_log(void *ud, const char *id, const char *why)
{
  (void)ud;
  srv_log(SRV_INFO, "job removed", "{s:s, s:s}", "job", id ? id : "", "reason", why);
}

/* One retention sweep on the waiter thread (the store's writer serialises it with the rest). */
static void retain(struct srv *s)
{
  int64_t before = s->cfg.retention > 0 ? srv_now_ms() - (int64_t)(1000.0 * s->cfg.retention) : 0;
  int removed = 0;
  struct sim_err e = {0};
  if (store_retain(s->st, before, s->cfg.max_results_bytes, removed_log, NULL, &removed, &e) !=
      STORE_OK)
    srv_log(SRV_WARN, "retention failed", "{s:s}", "error", e.text);
  else if (removed)
    srv_log(SRV_INFO, "retention", "{s:i, s:f, s:I}", "removed", removed, "retention_s",
            s->cfg.retention, "max_results_bytes", (json_int_t)s->cfg.max_results_bytes);
}

static void *waiter_main(void *arg)
{
  struct srv *s = arg;
  struct srv_pool *p = s->pool;
  double last_ckpt = srv_mono(), last_counts = 0, last_retain = 0;
  pthread_mutex_lock(&p->wlock);
  while (!p->wstop) {
    double now = srv_mono(), next = now + CKPT_PERIOD;
    for (struct srv_waiter **pp = &p->waiters; *pp;) {
      struct srv_waiter *w = *pp;
      if (w->deadline <= now) {
        *pp = w->next;
        w->next = NULL;
        w->done = 2;
        if (w->suspended)
          MHD_resume_connection(w->conn);
        continue;
      }
      if (w->deadline < next)
        next = w->deadline;
      pp = &w->next;
    }
    if (s->cfg.role == SRV_ROLE_API && p->waiters) {
      api_poll_waiters(s, p);
      if (next > srv_mono() + 0.05)
        next = srv_mono() + 0.05;
    }
    if (now - last_ckpt >= CKPT_PERIOD) {
      pthread_mutex_unlock(&p->wlock);
      store_checkpoint(s->st, 0);
      if (s->cfg.role == SRV_ROLE_API && now - last_counts >= 1.0) {
        /* jobs are claimed by other processes: the queue depth (capacity, metrics) is the
         * store's, read once a second */
        int64_t counts[STORE_NSTATUS];
        if (store_counts(s->st, counts) == STORE_OK)
          atomic_store(&s->queued, (long)counts[STORE_ACCEPTED]);
        last_counts = now;
      }
      if ((s->cfg.retention > 0 || s->cfg.max_results_bytes > 0) &&
          now - last_retain >= RETAIN_PERIOD) {
        retain(s);
        last_retain = srv_mono();
      }
      last_ckpt = srv_mono();
      pthread_mutex_lock(&p->wlock);
      continue;
    }
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    double d = next - now;
    if (d < 0.001)
      d = 0.001;
    long long ns = ts.tv_nsec + (long long)(d * 1e9);
    ts.tv_sec += (time_t)(ns / 1000000000LL);
    ts.tv_nsec = (long)(ns % 1000000000LL);
    pthread_cond_timedwait(&p->wcond, &p->wlock, &ts);
  }
  pthread_mutex_unlock(&p->wlock);
  return NULL;
}

void srv_wait_add(struct srv *s, struct srv_waiter *w)
{
  struct srv_pool *p = s->pool;
  pthread_mutex_lock(&p->wlock);
  w->done = 0;
  w->suspended = 0;
  w->next = p->waiters;
  p->waiters = w;
  pthread_cond_signal(&p->wcond);
  pthread_mutex_unlock(&p->wlock);
}

int srv_wait_suspend(struct srv *s, struct srv_req *r)
{
  struct srv_pool *p = s->pool;
  struct srv_waiter *w = &r->waiter;
  pthread_mutex_lock(&p->wlock);
  int ok = 0;
  if (!w->done && srv_suspend(r) == 0) {
    w->suspended = 1;
    ok = 1;
  }
  pthread_mutex_unlock(&p->wlock);
  return ok;
}

void srv_wait_remove(struct srv *s, struct srv_waiter *w)
{
  struct srv_pool *p = s->pool;
  if (!p)
    return;
  pthread_mutex_lock(&p->wlock);
  for (struct srv_waiter **pp = &p->waiters; *pp; pp = &(*pp)->next)
    if (*pp == w) {
      *pp = w->next;
      break;
    }
  pthread_mutex_unlock(&p->wlock);
}

void srv_wait_notify(struct srv *s, const char *id)
{
  struct srv_pool *p = s->pool;
  pthread_mutex_lock(&p->wlock);
  for (struct srv_waiter **pp = &p->waiters; *pp;) {
    struct srv_waiter *w = *pp;
    if (strcmp(w->id, id) == 0) {
      *pp = w->next;
      w->next = NULL;
      w->done = 1;
      if (w->suspended)
        MHD_resume_connection(w->conn);
      continue;
    }
    pp = &w->next;
  }
  pthread_mutex_unlock(&p->wlock);
}

/* Resumes every waiter (shutdown): they answer with the job's current status. */
static void wait_release_all(struct srv_pool *p)
{
  pthread_mutex_lock(&p->wlock);
  while (p->waiters) {
    struct srv_waiter *w = p->waiters;
    p->waiters = w->next;
    w->next = NULL;
    w->done = 2;
    if (w->suspended)
      MHD_resume_connection(w->conn);
  }
  pthread_mutex_unlock(&p->wlock);
}

void srv_pool_release_waiters(struct srv *s)
{
  if (s->pool)
    wait_release_all(s->pool);
}

/* ---- lifecycle */

int srv_pool_start(struct srv *s, struct sim_err *err)
{
  struct srv_pool *p = calloc(1, sizeof *p);
  if (!p)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  pthread_mutex_init(&p->lock, NULL);
  pthread_cond_init(&p->cond, NULL);
  pthread_mutex_init(&p->wlock, NULL);
  pthread_cond_init(&p->wcond, NULL);
  s->pool = p;
  const char *fault = getenv("HSUSIM_FAULT_REPLY_LOST");
  fault_reply_lost = fault && !strcmp(fault, "1");
  const char *pause = getenv("HSUSIM_FAULT_CLAIM_PAUSE_MS");
  fault_claim_pause_ms = pause ? strtol(pause, NULL, 10) : 0;
  p->batch = store_batches(s->st);
  atomic_store(&p->run_mean, -1.0);
  atomic_store(&p->case_mean, -1.0);
  p->n = s->cfg.role == SRV_ROLE_API ? 0 : s->cfg.workers; /* an api node runs no job */
  p->threads = calloc((size_t)p->n + 1, sizeof *p->threads);
  if (!p->threads)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  if (pthread_create(&p->wthread, NULL, waiter_main, s) != 0)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "cannot start the waiter thread");
  p->wthread_started = 1;
  if (pthread_create(&p->lthread, NULL, lease_main, s) != 0)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "cannot start the lease thread");
  p->lthread_started = 1;
  for (int i = 0; i < p->n; i++) {
    if (pthread_create(&p->threads[i], NULL, worker_main, s) != 0)
      return sim_err_set(err, SIM_E_INTERNAL, NULL, "cannot start worker %d", i);
    p->started++;
  }
  return 0;
}

void srv_pool_notify(struct srv *s)
{
  /* Signalled under the lock: a worker between its check and its wait cannot miss it. */
  if (s->pool) {
    pthread_mutex_lock(&s->pool->lock);
    pthread_cond_signal(&s->pool->cond);
    pthread_mutex_unlock(&s->pool->lock);
  }
}

int srv_pool_cancel(struct srv *s, const char *id)
{
  struct srv_pool *p = s->pool;
  int found = 0;
  pthread_mutex_lock(&p->lock);
  for (struct task *t = p->tasks; t; t = t->next_task)
    if (strcmp(t->id, id) == 0) {
      int zero = 0;
      atomic_compare_exchange_strong(&t->cancel, &zero, 1);
      found = 1;
    }
  for (struct crun *r = p->cruns; r; r = r->next)
    if (strcmp(r->id, id) == 0) {
      int zero = 0;
      atomic_compare_exchange_strong(&r->cancel, &zero, 1);
      found = 1;
    }
  pthread_mutex_unlock(&p->lock);
  if (found)
    pthread_cond_broadcast(&p->cond);
  return found;
}

int srv_pool_alive(struct srv *s)
{
  return s->pool ? atomic_load(&s->pool->alive) : 0;
}

int srv_pool_busy(struct srv *s)
{
  return s->pool ? atomic_load(&s->pool->busy) : 0;
}

int srv_pool_size(struct srv *s)
{
  return s->pool ? s->pool->n : 0;
}

static int tasks_left(struct srv_pool *p)
{
  pthread_mutex_lock(&p->lock);
  int n = 0;
  for (struct task *t = p->tasks; t; t = t->next_task)
    n++;
  pthread_mutex_unlock(&p->lock);
  return n;
}

void srv_pool_stop(struct srv *s, double grace)
{
  struct srv_pool *p = s->pool;
  if (!p)
    return;
  double end = srv_mono() + grace;
  pthread_cond_broadcast(&p->cond);
  while ((tasks_left(p) > 0 || atomic_load(&p->busy) > 0) && srv_mono() < end)
    usleep(20000);
  int left = tasks_left(p);
  if (left) {
    srv_log(SRV_WARN, "grace period over: re-queuing running jobs", "{s:i}", "jobs", left);
    pthread_mutex_lock(&p->lock);
    for (struct task *t = p->tasks; t; t = t->next_task) {
      int zero = 0;
      atomic_compare_exchange_strong(&t->cancel, &zero, 2);
    }
    pthread_mutex_unlock(&p->lock);
    pthread_cond_broadcast(&p->cond);
  }
  pthread_mutex_lock(&p->lock);
  /* cases still running here (of jobs held here or elsewhere) go back to the queue */
  for (struct crun *r = p->cruns; r; r = r->next) {
    int zero = 0;
    atomic_compare_exchange_strong(&r->cancel, &zero, 2);
  }
  p->stop = 1;
  pthread_cond_broadcast(&p->cond);
  pthread_mutex_unlock(&p->lock);
  for (int i = 0; i < p->started; i++)
    pthread_join(p->threads[i], NULL);
  p->started = 0;
  /* Sweeps cancelled with no case running were not finished by any worker: requeue them. */
  for (;;) {
    pthread_mutex_lock(&p->lock);
    struct task *t = p->tasks;
    pthread_mutex_unlock(&p->lock);
    if (!t)
      break;
    atomic_store(&t->cancel, 2);
    finish(s, t, NULL, &t->err);
  }
  /* no job left here: no lease to renew */
  if (p->lthread_started) {
    atomic_store(&p->lstop, 1);
    pthread_join(p->lthread, NULL);
    p->lthread_started = 0;
  }
  wait_release_all(p);
}

void srv_pool_free(struct srv *s)
{
  struct srv_pool *p = s->pool;
  if (!p)
    return;
  if (p->started || p->lthread_started)
    srv_pool_stop(s, 0);
  if (p->wthread_started)
    thread_stop(&p->wlock, &p->wcond, &p->wstop, p->wthread);
  wait_release_all(p);
  pthread_mutex_destroy(&p->lock);
  pthread_cond_destroy(&p->cond);
  pthread_mutex_destroy(&p->wlock);
  pthread_cond_destroy(&p->wcond);
  free(p->threads);
  free(p);
  s->pool = NULL;
}
