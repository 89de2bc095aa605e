/*
 * srv_metrics.c - Prometheus text exposition (format 0.0.4) of hsusimd's counters:
 *   hsusim_http_requests_total{route,code}      counter
 *   hsusim_jobs_total{process,outcome}          counter (jobs finished since start)
 *   hsusim_cases_total                          counter (cases of jobs made of cases run here)
 *   hsusim_job_duration_seconds{process}        histogram (claim to finish, s)
 *   hsusim_jobs{state}                          gauge (jobs in the store per state)
 *   hsusim_queue_depth                          gauge (queued jobs), hsusim_queue_capacity
 *   hsusim_queue_units                          gauge (the autoscaling metric: claimable units
 *                                               waiting, in the store shared by every node)
 *   hsusim_workers, hsusim_workers_busy         gauges
 */
#include "srv.h"

#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

static const int codes[SRV_NCODES] = {200, 201, 204, 304, 400, 401, 403, 404, 405, 406,
                                      413, 415, 422, 500, 503, 0,   0,   0,   0,   0};
#define CODE_OTHER (SRV_NCODES - 1)
/* Upper bounds of the duration buckets, s (a small hsu-sine takes milliseconds, a full
 * sweep or a long ride run seconds to minutes). */
static const double buckets[SRV_NBUCKETS] = {0.005, 0.01, 0.025, 0.05, 0.1, 0.25,
                                             0.5,   1,    2.5,   10,   60,  600};
static const char *const outcome_names[SRV_NOUTCOMES] = {"successful", "failed", "dismissed"};

void srv_metrics_init(struct srv_metrics *m, const char *const *routes, int nroutes)
{
  memset(m, 0, sizeof *m);
  pthread_mutex_init(&m->lock, NULL);
  for (int i = 0; i < nroutes && i < SRV_MAX_ROUTES; i++)
    m->routes[m->nroutes++] = routes[i];
  /* Copied once, before any thread starts: api_process_ids() refills a static array on every
   * call, which is a data race when two threads call it. */
  const char *const *ids = api_process_ids();
  while (ids[m->nprocs] && m->nprocs < SRV_MAX_PROCS - 1) {
    m->procs[m->nprocs] = ids[m->nprocs];
    m->nprocs++;
  }
}

void srv_metrics_free(struct srv_metrics *m)
{
  pthread_mutex_destroy(&m->lock);
}

static int code_index(int status)
{
  for (int i = 0; i < SRV_NCODES; i++)
    if (codes[i] == status)
      return i;
  return CODE_OTHER;
}

void srv_metrics_http(struct srv *s, int route, int status)
{
  if (route < 0 || route >= SRV_MAX_ROUTES)
    return;
  atomic_fetch_add_explicit(&s->metrics.http[route][code_index(status)], 1,
                            memory_order_relaxed);
}

static int proc_index(const struct srv_metrics *m, const char *process)
{
  for (int i = 0; i < m->nprocs; i++)
    if (!strcmp(m->procs[i], process))
      return i;
  return SRV_MAX_PROCS - 1;
}

void srv_metrics_job(struct srv *s, const char *process, int outcome, double seconds)
{
  struct srv_metrics *m = &s->metrics;
  int p = proc_index(m, process);
  pthread_mutex_lock(&m->lock);
  m->jobs[p][outcome]++;
  int b = 0;
  while (b < SRV_NBUCKETS && seconds > buckets[b])
    b++;
  m->hist[p][b]++;
  m->hist_sum[p] += seconds;
  m->hist_count[p]++;
  pthread_mutex_unlock(&m->lock);
}

struct buf {
  char *p;
  size_t n, cap;
  int fail;
};

static void bprintf(struct buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void bprintf(struct buf *b, const char *fmt, ...)
{
  if (b->fail)
    return;
  for (;;) {
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(b->p + b->n, b->cap - b->n, fmt, ap);
    va_end(ap);
    if (k < 0) {
      b->fail = 1;
      return;
    }
    if ((size_t)k < b->cap - b->n) {
      b->n += (size_t)k;
      return;
    }
    char *q = realloc(b->p, 2 * b->cap + (size_t)k);
    if (!q) {
      b->fail = 1;
      return;
    }
    b->p = q;
    b->cap = 2 * b->cap + (size_t)k;
  }
}

char *srv_metrics_render(struct srv *s, const struct srv_gauges *g, size_t *len)
{
  struct buf b = {malloc(8192), 0, 8192, 0};
  if (!b.p)
    return NULL;
  b.p[0] = 0;
  struct srv_metrics *m = &s->metrics;
  const char *const *ids = m->procs;
  int nproc = m->nprocs;

  bprintf(&b, "# HELP hsusim_http_requests_total HTTP requests by route and status code.\n"
              "# TYPE hsusim_http_requests_total counter\n");
  for (int r = 0; r < m->nroutes; r++)
    for (int c = 0; c < SRV_NCODES; c++) {
      unsigned long long v = atomic_load_explicit(&m->http[r][c], memory_order_relaxed);
      if (!v)
        continue;
      if (c == CODE_OTHER || !codes[c])
        bprintf(&b, "hsusim_http_requests_total{route=\"%s\",code=\"other\"} %llu\n",
                m->routes[r], v);
      else
        bprintf(&b, "hsusim_http_requests_total{route=\"%s\",code=\"%d\"} %llu\n",
                m->routes[r], codes[c], v);
    }

  pthread_mutex_lock(&m->lock);
  bprintf(&b, "# HELP hsusim_jobs_total Jobs finished since start, by process and outcome.\n"
              "# TYPE hsusim_jobs_total counter\n");
  for (int p = 0; p < nproc; p++)
    for (int o = 0; o < SRV_NOUTCOMES; o++)
      bprintf(&b, "hsusim_jobs_total{process=\"%s\",outcome=\"%s\"} %llu\n", ids[p],
              outcome_names[o], m->jobs[p][o]);
  bprintf(&b, "# HELP hsusim_job_duration_seconds Time from a job's start to its end.\n"
              "# TYPE hsusim_job_duration_seconds histogram\n");
  for (int p = 0; p < nproc; p++) {
    unsigned long long cum = 0;
    for (int k = 0; k < SRV_NBUCKETS; k++) {
      cum += m->hist[p][k];
      bprintf(&b, "hsusim_job_duration_seconds_bucket{process=\"%s\",le=\"%g\"} %llu\n", ids[p],
              buckets[k], cum);
    }
    cum += m->hist[p][SRV_NBUCKETS];
    bprintf(&b, "hsusim_job_duration_seconds_bucket{process=\"%s\",le=\"+Inf\"} %llu\n", ids[p],
            cum);
    bprintf(&b, "hsusim_job_duration_seconds_sum{process=\"%s\"} %.6f\n", ids[p],
            m->hist_sum[p]);
    bprintf(&b, "hsusim_job_duration_seconds_count{process=\"%s\"} %llu\n", ids[p],
            m->hist_count[p]);
  }
  pthread_mutex_unlock(&m->lock);

  int64_t counts[STORE_NSTATUS];
  if (store_counts(s->st, counts) == STORE_OK) {
    bprintf(&b, "# HELP hsusim_jobs Jobs in the store by state.\n# TYPE hsusim_jobs gauge\n");
    for (int k = 0; k < STORE_NSTATUS; k++)
      bprintf(&b, "hsusim_jobs{state=\"%s\"} %lld\n", store_status_name(k),
              (long long)counts[k]);
  }
  bprintf(&b,
          "# HELP hsusim_queue_depth Jobs waiting for a worker.\n# TYPE hsusim_queue_depth gauge\n"
          "hsusim_queue_depth %ld\n"
          "# HELP hsusim_queue_capacity Queued jobs accepted at most.\n"
          "# TYPE hsusim_queue_capacity gauge\nhsusim_queue_capacity %ld\n"
          "# HELP hsusim_workers Worker threads alive.\n# TYPE hsusim_workers gauge\n"
          "hsusim_workers %d\n"
          "# HELP hsusim_workers_busy Workers running a job or a case.\n"
          "# TYPE hsusim_workers_busy gauge\nhsusim_workers_busy %d\n"
          "# HELP hsusim_cases_total Cases of jobs made of cases this node ran and stored.\n"
          "# TYPE hsusim_cases_total counter\nhsusim_cases_total %llu\n",
          atomic_load(&s->queued), s->cfg.queue_capacity, g->workers, g->workers_busy,
          (unsigned long long)atomic_load(&s->cases_run));
  /* What a worker consumes is a job or a case: a queued 1,000-case study is 1,000 units of
   * work, not one job (each case is claimed on its own), so this, not hsusim_queue_depth, is
   * what worker autoscaling scales on (deploy/k8s/scale-out/worker-hpa.yaml). The same on
   * every node of one database. */
  int64_t units;
  if (store_queue_units(s->st, &units) == STORE_OK)
    bprintf(&b,
            "# HELP hsusim_queue_units Units of work waiting for a worker: queued jobs, each job "
            "made of cases (sweep, ride-limit, study, ...) counted as its cases, plus the queued "
            "cases of running jobs.\n# TYPE hsusim_queue_units gauge\nhsusim_queue_units %lld\n",
            (long long)units);
  unsigned long long batches = 0, rows = 0;
  store_batch_stats(s->st, &batches, &rows);
  bprintf(&b,
          "# HELP hsusim_store_commits_total Group commits of submitted jobs.\n"
          "# TYPE hsusim_store_commits_total counter\nhsusim_store_commits_total %llu\n"
          "# HELP hsusim_store_committed_jobs_total Jobs those commits stored.\n"
          "# TYPE hsusim_store_committed_jobs_total counter\n"
          "hsusim_store_committed_jobs_total %llu\n",
          batches, rows);
  if (g->callbacks)
    bprintf(&b, "%s", g->callbacks);
  if (b.fail) {
    free(b.p);
    return NULL;
  }
  *len = b.n;
  return b.p;
}
