/*
 * cli_run.c - `hsusim run` on every core: a job made of independent cases (study, hsu-sweep,
 * ride-compare, ride-frequency-response) runs its cases on N threads (`--jobs N`, default
 * the online CPUs), each thread taking the next case index from a shared counter; the parts
 * are merged in case order by api_merge_cases, so the result is byte for byte that of the
 * serial api_execute (which is built on the same case functions). Other jobs run as they are.
 *
 * Progress: on a terminal only (the caller passes the terminal's stream, or NULL), a one-line
 * bar on stderr, "\r[#####.....]  37/100 cases  12.3 s", redrawn at most every 0.1 s and
 * cleared at the end, so that stdout (the result) and a redirected stderr stay clean.
 *
 * The first case that fails (cancelled, timeout, out of memory: a sweep's or study's run
 * failures are results, not failures) raises the shared cancel flag: the other threads stop
 * within one solver step and take no further case; its error is the job's.
 */
#include "cli.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "api.h"

#define CLI_MAX_JOBS 256 /* threads: more than any machine's cores; each holds one case */

struct runner {
  const char *process;
  const json_t *resolved;
  size_t ncases;
  atomic_size_t next;       /* next case index to take */
  atomic_int cancel;        /* raised by the first failure */
  pthread_mutex_t lock;     /* guards everything below */
  json_t **parts;           /* ncases partial results, NULL until done */
  size_t done;              /* cases finished */
  int failed;               /* err holds the first failure */
  struct sim_err err;
  FILE *tty;                /* progress stream, NULL: none */
  double t0, last_draw;     /* CLOCK_MONOTONIC s */
  double single_percent;    /* progress of an unsplit run */
};

static double mono(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Draws the bar (lock held). force: draw even within 0.1 s of the last one. */
static void draw(struct runner *r, double fraction, const char *what, int force)
{
  double now = mono();
  if (!r->tty || (!force && now - r->last_draw < 0.1))
    return;
  r->last_draw = now;
  char bar[31];
  int filled = (int)(fraction * 30 + 0.5);
  for (int i = 0; i < 30; i++)
    bar[i] = i < filled ? '#' : '.';
  bar[30] = '\0';
  fprintf(r->tty, "\r[%s] %s %6.1f s ", bar, what, now - r->t0);
  fflush(r->tty);
}

static void *worker(void *arg)
{
  struct runner *r = arg;
  struct api_control ctl = {.cancel = &r->cancel};
  for (;;) {
    size_t i = atomic_fetch_add(&r->next, 1);
    if (i >= r->ncases || atomic_load(&r->cancel))
      break;
    struct sim_err e = {0};
    json_t *part = api_execute_case(r->process, r->resolved, i, &ctl, &e);
    pthread_mutex_lock(&r->lock);
    if (part) {
      r->parts[i] = part;
    } else if (!r->failed) {
      r->failed = 1;
      r->err = e;
      if (!r->err.code)
        sim_err_set(&r->err, SIM_E_INTERNAL, NULL, "case %zu returned no result", i);
      atomic_store(&r->cancel, 1);
    }
    r->done++;
    char what[64];
    snprintf(what, sizeof what, "%zu/%zu cases", r->done, r->ncases);
    draw(r, (double)r->done / (double)r->ncases, what, r->done == r->ncases);
    pthread_mutex_unlock(&r->lock);
  }
  return NULL;
}

static void single_progress(void *ud, double percent)
{
  struct runner *r = ud;
  pthread_mutex_lock(&r->lock);
  char what[32];
  snprintf(what, sizeof what, "%5.1f %%", percent);
  draw(r, percent / 100.0, what, 0);
  pthread_mutex_unlock(&r->lock);
}

static void clear_line(FILE *tty)
{
  if (tty) {
    fprintf(tty, "\r%60s\r", "");
    fflush(tty);
  }
}

int cli_default_jobs(void)
{
  long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : n > CLI_MAX_JOBS ? CLI_MAX_JOBS : (int)n;
}

json_t *cli_execute(const char *process, const json_t *resolved, int jobs, FILE *tty,
                    struct sim_err *err)
{
  struct runner r = {.process = process, .resolved = resolved, .tty = tty, .t0 = mono()};
  json_t *result = NULL;
  pthread_mutex_init(&r.lock, NULL);
  atomic_init(&r.next, 0);
  atomic_init(&r.cancel, 0);
  r.ncases = api_case_count(process, resolved);
  if (jobs < 1)
    jobs = 1;
  if (jobs > CLI_MAX_JOBS)
    jobs = CLI_MAX_JOBS;
  if (r.ncases == 0) {
    struct api_control ctl = {.progress = tty ? single_progress : NULL, .progress_ud = &r};
    result = api_execute(process, resolved, &ctl, err);
    clear_line(tty);
    pthread_mutex_destroy(&r.lock);
    return result;
  }
  r.parts = calloc(r.ncases, sizeof *r.parts);
  size_t nthreads = (size_t)jobs < r.ncases ? (size_t)jobs : r.ncases;
  pthread_t *th = calloc(nthreads, sizeof *th);
  size_t started = 0;
  if (!r.parts || !th) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  /* the calling thread is one of the workers */
  for (; started + 1 < nthreads; started++)
    if (pthread_create(&th[started], NULL, worker, &r) != 0)
      break;
  worker(&r);
  for (size_t t = 0; t < started; t++)
    pthread_join(th[t], NULL);
  clear_line(tty);
  if (r.failed) {
    *err = r.err;
    goto cleanup;
  }
  json_t *parts = json_array();
  for (size_t i = 0; parts && i < r.ncases; i++) {
    if (json_array_append_new(parts, r.parts[i]) < 0) {
      json_decref(parts);
      parts = NULL;
    }
    r.parts[i] = NULL; /* stolen (or freed) by the append */
  }
  if (!parts)
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory merging the cases");
  else
    result = api_merge_cases(process, resolved, parts, err); /* steals parts */
cleanup:
  for (size_t i = 0; r.parts && i < r.ncases; i++)
    json_decref(r.parts[i]);
  free(r.parts);
  free(th);
  pthread_mutex_destroy(&r.lock);
  return result;
}
