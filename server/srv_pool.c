/*
 * srv_pool.c - the worker pool, the registry of running jobs, and synchronous waiters.
 *
 * A worker loops over, in this order:
 *   1. a sweep whose taken cases are all done and that is complete, failed or cancelled:
 *      it merges the parts (api_merge_cases) and finishes the job;
 *   2. an untaken case of a running sweep (api_execute_case), so a sweep's cases spread over
 *      every idle worker;
 *   3. a new job claimed from the store (priority, then age). A splittable job
 *      (api_case_count > 0) becomes a sweep in the registry; another job runs here at once
 *      (api_execute);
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
#define WORKER_NICE 5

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
  size_t ncases;        /* 0: one api_execute run */
  size_t next;          /* next case to hand out */
  size_t ndone;         /* cases finished */
  json_t *parts;        /* ncases partial results (null until done) */
  double *case_frac;    /* ncases: each case's progress 0..1 (guarded by the pool lock) */
  int failed;           /* a case failed: err holds why */
  int finalizing;       /* a worker is finishing the job */
  int pinned;           /* the claiming worker still reads the task: not to be finalized */
  struct hsu_err err;
  pthread_mutex_t prog_lock; /* guards prog_last, prog_t */
  int prog_last;        /* percent last written */
  double prog_t;        /* CLOCK_MONOTONIC s of the last write */
  struct srv *srv;
  struct task *next_task;
};

struct srv_pool {
  pthread_mutex_t lock; /* guards tasks, stop, the task fields marked for sweeps */
  pthread_cond_t cond;
  pthread_t *threads;
  int n, started;
  struct task *tasks;
  int stop;
  atomic_int busy, alive;
  pthread_mutex_t wlock; /* guards waiters, wstop */
  pthread_cond_t wcond;
  struct srv_waiter *waiters;
  pthread_t wthread;
  int wthread_started, wstop;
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
  json_decref(t->parts);
  free(t->case_frac);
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

static void write_progress(struct task *t, int percent, int force)
{
  /* A sweep's cases report from several workers: whoever holds the lock writes, the others
   * skip (the next report carries a newer percentage anyway). */
  if (pthread_mutex_trylock(&t->prog_lock) != 0)
    return;
  double now = srv_mono();
  if (percent > t->prog_last && (force || now - t->prog_t >= PROGRESS_INTERVAL)) {
    t->prog_last = percent;
    t->prog_t = now;
    store_job_progress(t->srv->st, t->seq, t->attempts, percent, srv_now_ms());
  }
  pthread_mutex_unlock(&t->prog_lock);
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

/* Whether an outcome refused after a retried write had landed all the same: the first try's
 * COMMIT made it but its reply was lost (the database restarted, the link broke), so the retry
 * finds the job final under this very claim. A success is recognised by its status, token and
 * etag (only this claim's write sets that etag); a failure by status, token and message (the
 * reaper's `abandoned` failure keeps the token but writes a message of its own). Anything else
 * (dismissed, re-claimed, reaped) stays refused. */
static int outcome_landed(struct srv *s, const struct task *t, int status, const char *etag,
                          const char *message)
{
  struct store_job j;
  struct hsu_err e = {0};
  if (store_job_get(s->st, t->id, &j, &e) != 0)
    return 0;
  int same = j.status == status && j.attempts == t->attempts &&
             (!etag || !strcmp(j.etag, etag)) &&
             (!message || (j.message && !strcmp(j.message, message)));
  store_job_clear(&j);
  return same;
}

/* Stores the outcome, wakes the job's waiters, frees the task. Steals result. */
static void finish(struct srv *s, struct task *t, json_t *result, const struct hsu_err *err)
{
  atomic_store(&t->ending, 1);
  int cancel = atomic_load(&t->cancel);
  double dur = srv_mono() - t->t0;
  int64_t now = srv_now_ms();
  struct hsu_err serr = {0};
  const char *what = "";
  if (cancel == 2) {
    if (store_job_requeue(s->st, t->seq, t->attempts, now, &serr) == STORE_OK)
      atomic_fetch_add(&s->queued, 1);
    what = "requeued";
  } else if (cancel == 1) {
    srv_metrics_job(s, t->process, SRV_OUT_DISMISSED, dur);
    what = "dismissed";
  } else if (cancel == 3) {
    srv_log(SRV_WARN, "lease lost: the outcome is dropped (the job is another claim's now)",
            "{s:s, s:i}", "job", t->id, "token", t->attempts);
    srv_metrics_job(s, t->process, SRV_OUT_DISMISSED, dur);
    what = "lease-lost";
  } else if (result) {
    char *text = api_dumps(result);
    size_t len = text ? strlen(text) : 0, gzlen = 0;
    void *gz = text ? srv_gzip(text, len, &gzlen) : NULL;
    char etag[17] = "";
    if (text)
      srv_hash_hex(text, len, etag);
    int rc = gz ? store_job_succeed(s->st, t->seq, t->attempts, gz, gzlen, len, etag, now, &serr)
                : STORE_ERR;
    int retried = 0;
    for (int d = 50; gz && rc < 0 && retry_write(s, &d); retried = 1) {
      serr.code = HSU_OK;
      rc = store_job_succeed(s->st, t->seq, t->attempts, gz, gzlen, len, etag, srv_now_ms(), &serr);
    }
    if (rc == STORE_BUSY && retried && outcome_landed(s, t, STORE_SUCCESSFUL, etag, NULL))
      rc = STORE_OK; /* an earlier try landed; its reply was lost */
    if (!gz)
      hsu_err_set(&serr, HSU_E_NOMEM, NULL, "out of memory encoding the result");
    srv_metrics_job(s, t->process, rc == STORE_OK ? SRV_OUT_SUCCESSFUL : SRV_OUT_DISMISSED, dur);
    what = rc == STORE_OK ? "successful" : rc == STORE_BUSY ? "refused" : "store-error";
    if (rc == STORE_BUSY) /* fenced: dismissed, or the lease expired and the job moved on */
      srv_log(SRV_WARN, "outcome refused: the job is no longer held under this claim; result "
              "dropped", "{s:s, s:i}", "job", t->id, "token", t->attempts);
    free(text);
    free(gz);
  } else {
    json_t *prob = api_problem_from_err(err);
    char *ptext = prob ? api_dumps(prob) : NULL;
    int rc =
        store_job_fail(s->st, t->seq, t->attempts, ptext ? ptext : "{}", err->text, now, &serr);
    int retried = 0;
    for (int d = 50; rc < 0 && retry_write(s, &d); retried = 1) {
      serr.code = HSU_OK;
      rc = store_job_fail(s->st, t->seq, t->attempts, ptext ? ptext : "{}", err->text, srv_now_ms(),
                          &serr);
    }
    if (rc == STORE_BUSY && retried && outcome_landed(s, t, STORE_FAILED, NULL, err->text))
      rc = STORE_OK; /* an earlier try landed; its reply was lost */
    srv_metrics_job(s, t->process, rc == STORE_OK ? SRV_OUT_FAILED : SRV_OUT_DISMISSED, dur);
    what = rc == STORE_OK ? "failed" : rc == STORE_BUSY ? "refused" : "store-error";
    if (rc == STORE_BUSY)
      srv_log(SRV_WARN, "outcome refused: the job is no longer held under this claim; error "
              "dropped", "{s:s, s:i}", "job", t->id, "token", t->attempts);
    free(ptext);
    json_decref(prob);
  }
  json_decref(result);
  if (serr.code)
    srv_log(SRV_ERROR, "job store write failed", "{s:s, s:s}", "job", t->id, "error", serr.text);
  srv_log(SRV_INFO, "job finished", "{s:s, s:s, s:s, s:f, s:i, s:s}", "job", t->id, "process",
          t->process, "outcome", what, "seconds", dur, "attempts", t->attempts, "error",
          result || cancel ? "" : hsu_err_name(err->code));
  registry_remove(s->pool, t);
  srv_wait_notify(s, t->id);
  task_free(t);
}

static void run_single(struct srv *s, struct task *t)
{
  struct api_control ctl = {.cancel = &t->cancel, .progress = progress_cb, .progress_ud = t,
                            .deadline = t->deadline};
  struct hsu_err err = {0};
  json_t *res = api_execute(t->process, t->inputs, &ctl, &err);
  if (!res && !err.code)
    hsu_err_set(&err, HSU_E_INTERNAL, NULL, "the run returned no result and no error");
  finish(s, t, res, &err);
}

/* Percent of a sweep: the mean of its cases' progress (caller holds the pool lock). */
static int sweep_percent(const struct task *t)
{
  double sum = 0.0;
  if (!t->case_frac) /* out of memory at the claim: finished cases only */
    return (int)(99.0 * (double)t->ndone / (double)t->ncases);
  for (size_t k = 0; k < t->ncases; k++)
    sum += t->case_frac[k];
  return (int)(99.0 * sum / (double)t->ncases);
}

struct case_ctx {
  struct task *t;
  size_t i;
};

static void case_progress_cb(void *ud, double percent)
{
  struct case_ctx *c = ud;
  struct srv_pool *p = c->t->srv->pool;
  if (!(percent >= 0))
    percent = 0;
  if (percent > 100)
    percent = 100;
  pthread_mutex_lock(&p->lock);
  if (c->t->case_frac)
    c->t->case_frac[c->i] = percent / 100.0;
  int pc = sweep_percent(c->t);
  pthread_mutex_unlock(&p->lock);
  write_progress(c->t, pc, 0);
}

static void run_case(struct srv *s, struct task *t, size_t i)
{
  struct case_ctx cc = {t, i};
  struct api_control ctl = {.cancel = &t->cancel, .progress = case_progress_cb,
                            .progress_ud = &cc, .deadline = t->deadline};
  struct hsu_err err = {0};
  json_t *res = api_execute_case(t->process, t->inputs, i, &ctl, &err);
  struct srv_pool *p = s->pool;
  if (res) {
    /* stored before it counts as done: a crash from here on does not lose it */
    char *text = api_dumps(res);
    struct hsu_err serr = {0};
    if (!text || store_case_put(s->st, t->seq, t->attempts, i, text, srv_now_ms(), &serr) < 0)
      srv_log(SRV_WARN, "case not stored (it runs again after a restart)", "{s:s, s:I, s:s}",
              "job", t->id, "case", (json_int_t)i, "error", text ? serr.text : "out of memory");
    free(text);
  }
  /* Progress first: until this case counts as done, no other worker can finish and free t. */
  pthread_mutex_lock(&p->lock);
  if (t->case_frac)
    t->case_frac[i] = 1.0;
  int pc = sweep_percent(t);
  pthread_mutex_unlock(&p->lock);
  write_progress(t, pc, 0);
  pthread_mutex_lock(&p->lock);
  if (res) {
    json_array_set_new(t->parts, i, res);
  } else if (!t->failed) {
    t->failed = 1;
    t->err = err;
    if (!t->err.code)
      hsu_err_set(&t->err, HSU_E_INTERNAL, NULL, "case %zu returned no result", i);
  }
  t->ndone++;
  int wake = t->ndone == t->next;
  pthread_mutex_unlock(&p->lock);
  if (wake)
    pthread_cond_broadcast(&p->cond);
}

static void finalize_sweep(struct srv *s, struct task *t)
{
  json_t *res = NULL;
  struct hsu_err err = t->err;
  if (!t->failed && !atomic_load(&t->cancel)) {
    json_t *parts = t->parts;
    t->parts = NULL;
    res = api_merge_cases(t->process, t->inputs, parts, &err);
    if (!res && !err.code)
      hsu_err_set(&err, HSU_E_INTERNAL, NULL, "merging the cases failed");
  }
  finish(s, t, res, &err);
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
  t->t0 = srv_mono();
  t->deadline = s->cfg.job_timeout > 0 ? t->t0 + s->cfg.job_timeout : 0;
  t->prog_last = 0;
  t->prog_t = t->t0;
  json_error_t jerr;
  t->inputs = json_loads(c->inputs, JSON_REJECT_DUPLICATES, &jerr);
  return t;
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
    /* 1 and 2: sweeps */
    struct task *fin = NULL, *take = NULL;
    size_t ci = 0;
    for (struct task *t = p->tasks; t; t = t->next_task) {
      if (!t->ncases || t->finalizing || t->pinned)
        continue;
      int stopped = t->failed || atomic_load(&t->cancel);
      if (t->ndone == t->next && (t->next == t->ncases || stopped)) {
        fin = t;
        break;
      }
      /* cases stored by an earlier attempt are done already */
      while (!stopped && t->next < t->ncases && !json_is_null(json_array_get(t->parts, t->next))) {
        t->next++;
        t->ndone++;
      }
      if (t->ndone == t->next && t->next == t->ncases) {
        fin = t;
        break;
      }
      if (!take && !stopped && t->next < t->ncases)
        take = t;
    }
    if (fin) {
      fin->finalizing = 1;
      atomic_fetch_add(&p->busy, 1);
      pthread_mutex_unlock(&p->lock);
      finalize_sweep(s, fin);
      atomic_fetch_sub(&p->busy, 1);
      pthread_mutex_lock(&p->lock);
      continue;
    }
    if (take) {
      ci = take->next++;
      atomic_fetch_add(&p->busy, 1);
      pthread_mutex_unlock(&p->lock);
      run_case(s, take, ci);
      atomic_fetch_sub(&p->busy, 1);
      pthread_mutex_lock(&p->lock);
      continue;
    }
    /* 3: a new job */
    if (!atomic_load(&s->draining) && atomic_load(&s->queued) > 0) {
      atomic_fetch_add(&p->busy, 1);
      pthread_mutex_unlock(&p->lock);
      struct store_claim c;
      struct hsu_err err = {0};
      int rc = store_job_claim(s->st, srv_now_ms(), &c, &err);
      struct task *t = NULL;
      if (rc == STORE_OK) {
        empty_claims = 0;
        atomic_fetch_sub(&s->queued, 1);
        t = task_from_claim(s, &c);
        if (!t && store_job_requeue(s->st, c.seq, c.token, srv_now_ms(), NULL) == STORE_OK)
          atomic_fetch_add(&s->queued, 1); /* out of memory: give the job back */
        if (t && !t->inputs) {
          struct hsu_err e;
          hsu_err_set(&e, HSU_E_INTERNAL, NULL, "stored inputs are not valid JSON");
          pthread_mutex_lock(&p->lock);
          t->next_task = p->tasks;
          p->tasks = t;
          pthread_mutex_unlock(&p->lock);
          finish(s, t, NULL, &e);
          t = NULL;
        } else if (t) {
          size_t n = api_case_count(t->process, t->inputs);
          if (n > 0) {
            t->ncases = n;
            t->parts = json_array();
            t->case_frac = calloc(n, sizeof *t->case_frac);
            for (size_t i = 0; t->parts && i < n; i++)
              json_array_append_new(t->parts, json_null());
            size_t loaded = 0;
            struct hsu_err cerr = {0};
            if (!t->parts || !t->case_frac ||
                store_cases_get(s->st, t->seq, t->parts, &loaded, &cerr) < 0)
              srv_log(SRV_WARN, "stored cases not read (they run again)", "{s:s, s:s}", "job",
                      t->id, "error", t->case_frac ? cerr.text : "out of memory");
            for (size_t i = 0; t->case_frac && i < n; i++)
              if (!json_is_null(json_array_get(t->parts, i)))
                t->case_frac[i] = 1.0;
            if (loaded)
              srv_log(SRV_INFO, "job resumed", "{s:s, s:I, s:I}", "job", t->id, "cases_done",
                      (json_int_t)loaded, "cases", (json_int_t)n);
          }
          srv_log(SRV_DEBUG, "job started", "{s:s, s:s, s:i, s:I}", "job", t->id, "process",
                  t->process, "attempt", t->attempts, "cases", (json_int_t)n);
        }
      } else if (rc < 0) {
        srv_log(SRV_ERROR, "claim failed", "{s:s}", "error", err.text);
      }
      store_claim_clear(&c);
      pthread_mutex_lock(&p->lock);
      if (t) {
        t->next_task = p->tasks;
        p->tasks = t;
        /* Registered, other workers may run a sweep's cases now; pinned, no one finalizes
         * (frees) it while this worker still reads it below. */
        t->pinned = 1;
        pthread_mutex_unlock(&p->lock);
        /* A dismissal between the claim and the registration found no task to cancel. */
        struct store_job cur;
        if (store_job_get(s->st, t->id, &cur, NULL) == 0) {
          if (cur.status == STORE_DISMISSED)
            atomic_store(&t->cancel, 1);
          store_job_clear(&cur);
        }
        pthread_mutex_lock(&p->lock);
        t->pinned = 0;
        if (t->ncases) {
          atomic_fetch_sub(&p->busy, 1);
          pthread_cond_broadcast(&p->cond);
          continue;
        }
        pthread_mutex_unlock(&p->lock);
        run_single(s, t);
        atomic_fetch_sub(&p->busy, 1);
        pthread_mutex_lock(&p->lock);
        continue;
      }
      atomic_fetch_sub(&p->busy, 1);
      /* STORE_NOT_FOUND with queued > 0: a submission reserved its place but has not committed yet;
       * its srv_pool_notify wakes us. */
      if (rc < 0) {
        /* store trouble: back off a little instead of spinning */
        pthread_mutex_unlock(&p->lock);
        usleep(100000);
        pthread_mutex_lock(&p->lock);
      }
      if (rc != STORE_NOT_FOUND)
        continue;
      /* The counter is exact once submissions commit; the bound on short waits only keeps a
       * counting mistake from turning into a busy loop. */
      if (atomic_load(&s->queued) > 0 && !atomic_load(&s->draining) && ++empty_claims < 500) {
        /* still reserved but uncommitted: wait briefly rather than a whole second */
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        ts.tv_nsec += 2000000;
        if (ts.tv_nsec >= 1000000000L) {
          ts.tv_sec++;
          ts.tv_nsec -= 1000000000L;
        }
        pthread_cond_timedwait(&p->cond, &p->lock, &ts);
        continue;
      }
    }
    /* 4: sleep. A worker node learns of jobs submitted through other processes by polling
     * the store's queue depth, with backoff from 50 ms to 1 s while nothing is queued. */
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    if (s->cfg.role == SRV_ROLE_WORKER) {
      ts.tv_nsec += poll_ms * 1000000L;
      ts.tv_sec += ts.tv_nsec / 1000000000L;
      ts.tv_nsec %= 1000000000L;
    } else {
      ts.tv_sec += 1;
    }
    pthread_cond_timedwait(&p->cond, &p->lock, &ts);
    if (s->cfg.role == SRV_ROLE_WORKER && !atomic_load(&s->draining)) {
      pthread_mutex_unlock(&p->lock);
      int64_t counts[STORE_NSTATUS];
      if (store_counts(s->st, counts) == 0)
        atomic_store(&s->queued, (long)counts[STORE_ACCEPTED]);
      poll_ms = atomic_load(&s->queued) > 0 ? 50 : poll_ms < 500 ? 2 * poll_ms : 1000;
      pthread_mutex_lock(&p->lock);
    }
  }
  pthread_mutex_unlock(&p->lock);
  atomic_fetch_sub(&p->alive, 1);
  return NULL;
}

/* ---- leases */

/* Renews the lease of every job this process runs; a refused renewal (STORE_BUSY) stops the
 * job (cancel 3): its outcome would be refused anyway. */
#define LEASE_BATCH 512
static void heartbeat_all(struct srv *s, struct srv_pool *p)
{
  int64_t seq[LEASE_BATCH];
  int tok[LEASE_BATCH], n = 0;
  pthread_mutex_lock(&p->lock);
  for (struct task *t = p->tasks; t && n < LEASE_BATCH; t = t->next_task) {
    seq[n] = t->seq;
    tok[n++] = t->attempts;
  }
  pthread_mutex_unlock(&p->lock);
  int lost = 0;
  for (int i = 0; i < n; i++) {
    struct hsu_err err = {0};
    int rc = store_job_heartbeat(s->st, seq[i], tok[i], srv_now_ms(), &err);
    if (rc == STORE_ERR) {
      srv_log(SRV_WARN, "lease not renewed (store unreachable); the job keeps running",
              "{s:I, s:s}", "seq", (json_int_t)seq[i], "error", err.text);
      continue;
    }
    if (rc != STORE_BUSY)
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
  if (lost)
    pthread_cond_broadcast(&p->cond);
}

/* Learns the queue depth from the store and wakes the idle workers. */
static void wake_workers(struct srv *s, struct srv_pool *p)
{
  int64_t counts[STORE_NSTATUS];
  if (store_counts(s->st, counts) == 0)
    atomic_store(&s->queued, (long)counts[STORE_ACCEPTED]);
  pthread_mutex_lock(&p->lock);
  pthread_cond_broadcast(&p->cond);
  pthread_mutex_unlock(&p->lock);
}

static void *lease_main(void *arg)
{
  struct srv *s = arg;
  struct srv_pool *p = s->pool;
  double period = s->cfg.lease / 3.0, now = srv_mono();
  double next_beat = now + period, next_reap = now + period;
  while (!atomic_load(&p->lstop)) {
    now = srv_mono();
    if (now >= next_beat) {
      heartbeat_all(s, p);
      next_beat = now + period;
    }
    if (now >= next_reap) {
      int rq = 0, fl = 0;
      struct hsu_err err = {0};
      if (store_reap(s->st, srv_now_ms(), s->cfg.max_attempts, &rq, &fl, &err) != 0)
        srv_log(SRV_WARN, "reaper: store unreachable", "{s:s}", "error", err.text);
      else if (rq || fl)
        srv_log(SRV_INFO, "reaper: expired leases", "{s:i, s:i}", "requeued", rq,
                "failed_abandoned", fl);
      if (rq && p->n > 0)
        wake_workers(s, p);
      next_reap = now + period;
    }
    double until = next_beat < next_reap ? next_beat : next_reap;
    /* at most 250 ms per wait: the stop flag is seen that fast */
    int ms = (int)((until - srv_mono()) * 1000.0);
    ms = ms < 1 ? 1 : ms > 250 ? 250 : ms;
    int w = p->n > 0 ? store_wait_work(s->st, ms) : -1;
    if (w == 1)
      wake_workers(s, p);
    else if (w < 0)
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
  struct hsu_err e = {0};
  if (store_retain(s->st, before, s->cfg.max_results_bytes, removed_log, NULL, &removed, &e) != 0)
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
        if (store_counts(s->st, counts) == 0)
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

int srv_pool_start(struct srv *s, struct hsu_err *err)
{
  struct srv_pool *p = calloc(1, sizeof *p);
  if (!p)
    return hsu_err_set(err, HSU_E_NOMEM, NULL, "out of memory");
  pthread_mutex_init(&p->lock, NULL);
  pthread_cond_init(&p->cond, NULL);
  pthread_mutex_init(&p->wlock, NULL);
  pthread_cond_init(&p->wcond, NULL);
  s->pool = p;
  p->n = s->cfg.role == SRV_ROLE_API ? 0 : s->cfg.workers; /* an api node runs no job */
  p->threads = calloc((size_t)p->n + 1, sizeof *p->threads);
  if (!p->threads)
    return hsu_err_set(err, HSU_E_NOMEM, NULL, "out of memory");
  if (pthread_create(&p->wthread, NULL, waiter_main, s) != 0)
    return hsu_err_set(err, HSU_E_INTERNAL, NULL, "cannot start the waiter thread");
  p->wthread_started = 1;
  if (pthread_create(&p->lthread, NULL, lease_main, s) != 0)
    return hsu_err_set(err, HSU_E_INTERNAL, NULL, "cannot start the lease thread");
  p->lthread_started = 1;
  for (int i = 0; i < p->n; i++) {
    if (pthread_create(&p->threads[i], NULL, worker_main, s) != 0)
      return hsu_err_set(err, HSU_E_INTERNAL, NULL, "cannot start worker %d", i);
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
  if (p->wthread_started) {
    pthread_mutex_lock(&p->wlock);
    p->wstop = 1;
    pthread_cond_signal(&p->wcond);
    pthread_mutex_unlock(&p->wlock);
    pthread_join(p->wthread, NULL);
  }
  wait_release_all(p);
  pthread_mutex_destroy(&p->lock);
  pthread_cond_destroy(&p->cond);
  pthread_mutex_destroy(&p->wlock);
  pthread_cond_destroy(&p->wcond);
  free(p->threads);
  free(p);
  s->pool = NULL;
}
