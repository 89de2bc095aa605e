/*
 * srv_callback.c - callbacks (OGC API - Processes - Part 1, conformance class callback): an
 * execute request's "subscriber": {"successUri", "inProgressUri", "failedUri"}.
 *
 * Events to deliveries. A subscription is a row of `subscribers`, committed with its job. One
 * sender thread (this file) polls the store every POLL_MS: a watched job that has succeeded
 * queues a delivery of its results document (the bytes of GET /jobs/{id}/results) to
 * successUri, one that failed its problem document to failedUri, a dismissed one nothing; a
 * running job whose progress reached a new tenth (progress/10 above the last one sent) queues
 * its status document to inProgressUri, so at most one in-progress callback per 10 % of
 * progress. Queuing and the end of watching are one transaction, and deliveries are rows, so
 * a crash or restart loses none and the event is delivered at least once.
 *
 * Several api nodes on one database (scale-out): each runs this sender on the same rows. An
 * event is queued once (store_cb_queue takes it only while the subscription still watches,
 * under its row lock), and each delivery is claimed by one sender at a time (store_cb_due:
 * FOR UPDATE SKIP LOCKED, next_attempt moved past a lease, claim_lease_ms), its attempt
 * recorded only under that claim; a sender that dies holding claims leaves them due again after
 * the lease, so delivery stays at least once, and without faults each callback is sent once.
 * Only a job's oldest pending delivery is claimable, so a job's callbacks arrive in the order
 * of their events, and nothing after its final one (an in-progress one that is retrying holds
 * the final one back until it is delivered or given up).
 *
 * Sending. The same thread POSTs due deliveries with libcurl: connect timeout
 * --callback-connect-timeout, whole-request timeout --callback-timeout, no redirect followed
 * (CURLOPT_FOLLOWLOCATION off: a redirect could lead outside the allow list), http and https
 * only. 2xx: delivered. A connection error, a timeout, 408, 429 or 5xx: retried after
 * BACKOFF_MIN_S * 2^attempts seconds (at most BACKOFF_MAX_S) while that stays before the
 * delivery's deadline (the event time plus --callback-retry-for), else given up. Any other
 * status (3xx, 4xx) is final: given up at once. No worker or HTTP thread ever waits on it:
 * workers write jobs as before, and the sender takes the store's writer only for its short
 * transactions.
 *
 * Allowed targets. Only URLs starting with one of the --callback-allow prefixes, checked at
 * submission (400 naming the member) and again before every attempt (the list may be narrower
 * after a restart; a delivery no longer allowed is given up unsent). A prefix match must end
 * at a boundary (the prefix ends with '/', or the URL continues with '/', '?', '#' or ends):
 * "http://cb.example" must not admit "http://cb.example.evil.net/". With no prefix configured
 * callbacks are refused and the sender is not started.
 */
#include "srv_callback.h"
#include "thread_stop.h"

#include <curl/curl.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define POLL_MS 100      /* how often the store is polled for events and due deliveries */
#define WATCH_MAX 256    /* subscriptions looked at per poll */
#define DUE_MAX 16       /* deliveries attempted per poll (then events are looked at again) */
#define BACKOFF_MIN_S 1  /* first retry delay, s; doubles with each attempt */
#define BACKOFF_MAX_S 60 /* longest retry delay, s */
#define URL_MAX 2048     /* longest subscriber URL, bytes */

enum { K_SUCCESS, K_PROGRESS, K_FAILED, NKINDS };
static const char *const kind_names[NKINDS] = {"success", "in-progress", "failed"};

struct srv_callback {
  pthread_t thread;
  pthread_mutex_t lock;
  pthread_cond_t cond;
  int stop;
  atomic_int stopping; /* read by curl's progress callback to abort a transfer */
  atomic_ullong delivered[NKINDS], gave_up[NKINDS], attempts_ok, attempts_failed;
};

/* ---- allow list and URL checks */

int srv_callback_allowed(const struct srv_config *c, const char *url)
{
  for (int i = 0; i < c->n_cb_allow; i++) {
    size_t n = strlen(c->cb_allow[i]);
    if (strncmp(url, c->cb_allow[i], n) != 0)
      continue;
    char next = url[n];
    if (c->cb_allow[i][n - 1] == '/' || next == 0 || next == '/' || next == '?' || next == '#')
      return 1;
  }
  return 0;
}

static int url_shape_ok(const char *u, size_t n)
{
  if (n == 0 || n > URL_MAX)
    return 0;
  size_t sch = !strncmp(u, "http://", 7) ? 7 : !strncmp(u, "https://", 8) ? 8 : 0;
  if (!sch || n == sch)
    return 0;
  for (size_t i = 0; i < n; i++)
    if ((unsigned char)u[i] <= 0x20 || (unsigned char)u[i] >= 0x7f)
      return 0; /* printable ASCII only: no spaces, controls or raw non-ASCII */
  return 1;
}

int srv_callback_check(const struct srv *s, const json_t *sub, json_t *errors, char *out[3])
{
  static const char *const names[3] = {"successUri", "inProgressUri", "failedUri"};
  char ptr[160], msg[300];
  int bad = 0;
  out[0] = out[1] = out[2] = NULL;
  if (!json_is_object(sub)) {
    json_array_append_new(errors, json_pack("{s:s, s:s}", "pointer", "/subscriber", "message",
                                            "subscriber must be an object"));
    return -1;
  }
  if (s->cfg.n_cb_allow == 0) {
    json_array_append_new(
        errors, json_pack("{s:s, s:s}", "pointer", "/subscriber", "message",
                          "callbacks are not enabled on this server (it allows no callback "
                          "URL: --callback-allow)"));
    return -1;
  }
  const char *key;
  json_t *v;
  json_object_foreach((json_t *)sub, key, v)
  {
    int k = -1;
    for (int i = 0; i < 3; i++)
      if (!strcmp(key, names[i]))
        k = i;
    api_fmt(ptr, sizeof ptr, "/subscriber/%.120s", key);
    if (k < 0) {
      json_array_append_new(errors,
                            json_pack("{s:s, s:s}", "pointer", ptr, "message",
                                      "unknown member (allowed: successUri, inProgressUri, "
                                      "failedUri)"));
      bad = 1;
      continue;
    }
    const char *u = json_string_value(v);
    size_t n = u ? json_string_length(v) : 0;
    if (!u || strlen(u) != n || !url_shape_ok(u, n)) {
      api_fmt(msg, sizeof msg,
              "%s must be an http:// or https:// URL of at most %d printable ASCII bytes",
              names[k], URL_MAX);
      json_array_append_new(errors, json_pack("{s:s, s:s}", "pointer", ptr, "message", msg));
      bad = 1;
      continue;
    }
    if (!srv_callback_allowed(&s->cfg, u)) {
      api_fmt(msg, sizeof msg,
              "%s is not an allowed callback target (it matches no --callback-allow prefix)",
              names[k]);
      json_array_append_new(errors, json_pack("{s:s, s:s}", "pointer", ptr, "message", msg));
      bad = 1;
      continue;
    }
    out[k] = strdup(u);
  }
  if (bad || (!out[0] && !out[1] && !out[2])) {
    if (!bad)
      json_array_append_new(errors,
                            json_pack("{s:s, s:s}", "pointer", "/subscriber", "message",
                                      "subscriber names no URL (successUri, inProgressUri or "
                                      "failedUri)"));
    for (int i = 0; i < 3; i++) {
      free(out[i]);
      out[i] = NULL;
    }
    return -1;
  }
  return 0;
}

/* ---- events -> deliveries */

static char *result_text(struct srv *s, const char *id, int want_problem)
{
  struct store_result res = {0};
  struct sim_err e = {0};
  char *text = NULL;
  size_t len = 0;
  if (store_result_get(s->st, id, &res, &e) == STORE_OK) {
    if (want_problem && res.problem)
      text = strdup(res.problem);
    else if (!want_problem && res.gz)
      text = srv_gunzip(res.gz, res.gz_len, res.raw_len, &len);
  }
  store_result_clear(&res);
  return text;
}

static void scan(struct srv *s)
{
  static struct store_watch w[WATCH_MAX]; /* the sender thread's alone */
  int n = 0;
  struct sim_err e = {0};
  if (store_cb_watching(s->st, w, WATCH_MAX, &n, &e) != STORE_OK) {
    srv_log(SRV_WARN, "callbacks: cannot read subscriptions", "{s:s}", "error", e.text);
    return;
  }
  for (int i = 0; i < n; i++) {
    int64_t now = srv_now_ms();
    int64_t deadline = now + (int64_t)(s->cfg.cb_retry_for * 1000.0);
    const char *id = w[i].job_id;
    char *body = NULL;
    int rc = STORE_OK;
    if (w[i].status == STORE_SUCCESSFUL) {
      body = w[i].success_uri ? result_text(s, id, 0) : NULL;
      if (w[i].success_uri && !body)
        continue; /* the result could not be read now: try again at the next poll */
      rc = store_cb_queue(s->st, id, "success", w[i].success_uri, body, now, deadline, 1, -1,
                          &e);
    } else if (w[i].status == STORE_FAILED) {
      body = w[i].failed_uri ? result_text(s, id, 1) : NULL;
      if (w[i].failed_uri && !body)
        continue;
      rc = store_cb_queue(s->st, id, "failed", w[i].failed_uri, body, now, deadline, 1, -1, &e);
    } else if (w[i].status == STORE_DISMISSED) {
      rc = store_cb_queue(s->st, id, "", NULL, NULL, now, deadline, 1, -1, &e);
    } else if (w[i].status == STORE_RUNNING && w[i].in_progress_uri &&
               w[i].progress / 10 > w[i].last_decile) {
      struct store_job j;
      if (store_job_get(s->st, id, &j, &e) == STORE_OK) {
        if (j.status == STORE_RUNNING) {
          json_t *doc = srv_status_doc(&j);
          body = doc ? api_dumps(doc) : NULL;
          json_decref(doc);
          if (body)
            rc = store_cb_queue(s->st, id, "in-progress", w[i].in_progress_uri, body, now,
                                deadline, 0, j.progress / 10, &e);
        }
        store_job_clear(&j);
      }
    }
    if (rc != STORE_OK)
      srv_log(SRV_WARN, "callbacks: cannot queue a delivery", "{s:s, s:s}", "job", id, "error",
              e.text);
    free(body);
  }
  for (int i = 0; i < n; i++)
    store_watch_clear(&w[i]);
}

/* ---- sending */

static size_t discard(char *p, size_t size, size_t n, void *ud)
{
  (void)p;
  (void)ud;
  return size * n;
}

static int abort_cb(void *ud, curl_off_t a, curl_off_t b, curl_off_t c, curl_off_t d)
{
  (void)a;
  (void)b;
  (void)c;
  (void)d;
  return atomic_load(&((struct srv_callback *)ud)->stopping) != 0;
}

static int kind_index(const char *kind)
{
  for (int k = 0; k < NKINDS; k++)
    if (!strcmp(kind, kind_names[k]))
      return k;
  return K_SUCCESS;
}

static void deliver(struct srv *s, CURL *h, struct store_delivery *d)
{
  struct srv_callback *cb = s->cb;
  int k = kind_index(d->kind);
  int64_t now = srv_now_ms();
  struct sim_err e = {0};
  char why[300];
  if (!srv_callback_allowed(&s->cfg, d->url)) {
    store_cb_done(s->st, d->seq, d->token, STORE_CB_GAVE_UP, 0,
                  "the URL is not allowed by --callback-allow (not sent)", now, &e);
    atomic_fetch_add(&cb->gave_up[k], 1);
    srv_log(SRV_WARN, "callback refused: target not allowed", "{s:s, s:s}", "job", d->job_id,
            "kind", d->kind);
    return;
  }
  struct curl_slist *hd = NULL;
  hd = curl_slist_append(hd, k == K_FAILED ? "Content-Type: application/problem+json"
                                           : "Content-Type: application/json");
  char jh[80];
  api_fmt(jh, sizeof jh, "X-Hsusim-Job: %s", d->job_id);
  hd = curl_slist_append(hd, jh);
  api_fmt(jh, sizeof jh, "X-Hsusim-Callback: %s", d->kind);
  hd = curl_slist_append(hd, jh);
  hd = curl_slist_append(hd, "Expect:"); /* no 100-continue round trip */
  curl_easy_reset(h);
  curl_easy_setopt(h, CURLOPT_URL, d->url);
  curl_easy_setopt(h, CURLOPT_POST, 1L);
  curl_easy_setopt(h, CURLOPT_POSTFIELDS, d->body ? d->body : "");
  curl_easy_setopt(h, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)(d->body ? strlen(d->body) : 0));
  curl_easy_setopt(h, CURLOPT_HTTPHEADER, hd);
  curl_easy_setopt(h, CURLOPT_FOLLOWLOCATION, 0L);
  curl_easy_setopt(h, CURLOPT_PROTOCOLS_STR, "http,https");
  curl_easy_setopt(h, CURLOPT_REDIR_PROTOCOLS_STR, "http,https");
  curl_easy_setopt(h, CURLOPT_CONNECTTIMEOUT_MS, (long)(s->cfg.cb_connect_timeout * 1000.0));
  curl_easy_setopt(h, CURLOPT_TIMEOUT_MS, (long)(s->cfg.cb_timeout * 1000.0));
  curl_easy_setopt(h, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(h, CURLOPT_USERAGENT, "hsusimd-callback/1");
  curl_easy_setopt(h, CURLOPT_WRITEFUNCTION, discard);
  curl_easy_setopt(h, CURLOPT_NOPROGRESS, 0L);
  curl_easy_setopt(h, CURLOPT_XFERINFOFUNCTION, abort_cb);
  curl_easy_setopt(h, CURLOPT_XFERINFODATA, cb);
  CURLcode rc = curl_easy_perform(h);
  long code = 0;
  curl_easy_getinfo(h, CURLINFO_RESPONSE_CODE, &code);
  curl_slist_free_all(hd);
  now = srv_now_ms();
  if (rc == CURLE_ABORTED_BY_CALLBACK)
    return; /* shutting down: the delivery stays pending, due again once its lease ends */
  int outcome;
  if (rc == CURLE_OK && code >= 200 && code < 300) {
    outcome = STORE_CB_DELIVERED;
    why[0] = 0;
  } else {
    int retry = rc != CURLE_OK || code == 408 || code == 429 || code >= 500;
    if (rc != CURLE_OK)
      api_fmt(why, sizeof why, "%s", curl_easy_strerror(rc));
    else if (code >= 300 && code < 400)
      api_fmt(why, sizeof why, "HTTP %ld: redirect not followed", code);
    else
      api_fmt(why, sizeof why, "HTTP %ld", code);
    int shift = d->attempts < 6 ? d->attempts : 6;
    int64_t delay = (int64_t)BACKOFF_MIN_S * 1000 << shift;
    if (delay > BACKOFF_MAX_S * 1000)
      delay = BACKOFF_MAX_S * 1000;
    outcome = retry && now + delay <= d->deadline ? STORE_CB_RETRY : STORE_CB_GAVE_UP;
    if (outcome == STORE_CB_RETRY)
      d->deadline = now + delay; /* reused below as the next attempt's time */
  }
  atomic_fetch_add(outcome == STORE_CB_DELIVERED ? &cb->attempts_ok : &cb->attempts_failed, 1);
  if (outcome == STORE_CB_DELIVERED)
    atomic_fetch_add(&cb->delivered[k], 1);
  else if (outcome == STORE_CB_GAVE_UP)
    atomic_fetch_add(&cb->gave_up[k], 1);
  int done = store_cb_done(s->st, d->seq, d->token, outcome,
                           outcome == STORE_CB_RETRY ? d->deadline : 0,
                           outcome == STORE_CB_DELIVERED ? NULL : why, now, &e);
  if (done == STORE_ERR)
    srv_log(SRV_WARN, "callbacks: cannot record an attempt", "{s:s}", "error", e.text);
  else if (done == STORE_REFUSED) /* sent after the claim's lease ended: another node has it */
    srv_log(SRV_WARN, "callbacks: the attempt's claim had expired; not recorded", "{s:s, s:s}",
            "job", d->job_id, "kind", d->kind);
  srv_log(outcome == STORE_CB_DELIVERED ? SRV_INFO : SRV_WARN,
          outcome == STORE_CB_DELIVERED ? "callback delivered"
          : outcome == STORE_CB_RETRY   ? "callback failed, will retry"
                                        : "callback given up",
          "{s:s, s:s, s:i, s:s}", "job", d->job_id, "kind", d->kind, "attempt", d->attempts + 1,
          "error", why);
}

/* A claim's lease (ms): the batch's deliveries are sent one after the other, each within
 * --callback-timeout, so the last one is still held when it goes out; plus LEASE_MARGIN_MS for
 * the store's round trips. A sender that dies leaves its claims due again after this. */
#define LEASE_MARGIN_MS 5000
static int64_t claim_lease_ms(const struct srv *s)
{
  return (int64_t)(DUE_MAX * s->cfg.cb_timeout * 1000.0) + LEASE_MARGIN_MS;
}

static void *sender_main(void *arg)
{
  struct srv *s = arg;
  struct srv_callback *cb = s->cb;
  CURL *h = curl_easy_init();
  static struct store_delivery due[DUE_MAX];
  pthread_mutex_lock(&cb->lock);
  while (!cb->stop) {
    pthread_mutex_unlock(&cb->lock);
    scan(s);
    int n = 0;
    struct sim_err e = {0};
    if (h &&
        store_cb_due(s->st, srv_now_ms(), claim_lease_ms(s), due, DUE_MAX, &n, &e) == STORE_OK) {
      for (int i = 0; i < n; i++) {
        if (!atomic_load(&cb->stopping))
          deliver(s, h, &due[i]);
        store_delivery_clear(&due[i]);
      }
    }
    pthread_mutex_lock(&cb->lock);
    if (cb->stop || n == DUE_MAX)
      continue; /* more may be due at once */
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    t.tv_nsec += POLL_MS * 1000000L;
    if (t.tv_nsec >= 1000000000L) {
      t.tv_sec++;
      t.tv_nsec -= 1000000000L;
    }
    pthread_cond_timedwait(&cb->cond, &cb->lock, &t);
  }
  pthread_mutex_unlock(&cb->lock);
  if (h)
    curl_easy_cleanup(h);
  return NULL;
}

int srv_callback_start(struct srv *s, struct sim_err *err)
{
  if (s->cfg.n_cb_allow == 0)
    return 0; /* callbacks refused at submission: nothing to send */
  if (curl_global_init(CURL_GLOBAL_DEFAULT) != CURLE_OK)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "libcurl did not initialise");
  struct srv_callback *cb = calloc(1, sizeof *cb);
  if (!cb)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
  pthread_mutex_init(&cb->lock, NULL);
  pthread_cond_init(&cb->cond, NULL);
  s->cb = cb;
  if (pthread_create(&cb->thread, NULL, sender_main, s) != 0) {
    s->cb = NULL;
    pthread_cond_destroy(&cb->cond);
    pthread_mutex_destroy(&cb->lock);
    free(cb);
    curl_global_cleanup();
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "cannot start the callback sender");
  }
  srv_log(SRV_INFO, "callbacks on", "{s:i, s:f}", "prefixes", s->cfg.n_cb_allow, "retry_for",
          s->cfg.cb_retry_for);
  return 0;
}

void srv_callback_stop(struct srv *s)
{
  struct srv_callback *cb = s->cb;
  if (!cb)
    return;
  atomic_store(&cb->stopping, 1);
  thread_stop(&cb->lock, &cb->cond, &cb->stop, cb->thread);
  pthread_cond_destroy(&cb->cond);
  pthread_mutex_destroy(&cb->lock);
  free(cb);
  s->cb = NULL;
  curl_global_cleanup();
}

char *srv_callback_metrics(struct srv *s)
{
  struct srv_callback *cb = s->cb;
  int64_t counts[3] = {0, 0, 0};
  store_cb_counts(s->st, counts);
  char *out = malloc(2048);
  if (!out)
    return NULL;
  size_t k = 0;
  k += (size_t)api_fmt(out + k, 2048 - k,
                       "# HELP hsusim_callback_deliveries_total Callbacks delivered or given "
                       "up since start, by kind.\n"
                       "# TYPE hsusim_callback_deliveries_total counter\n");
  for (int i = 0; i < NKINDS; i++)
    k += (size_t)api_fmt(out + k, 2048 - k,
                         "hsusim_callback_deliveries_total{kind=\"%s\",outcome=\"delivered\"} "
                         "%llu\n"
                         "hsusim_callback_deliveries_total{kind=\"%s\",outcome=\"failed\"} "
                         "%llu\n",
                         kind_names[i], cb ? atomic_load(&cb->delivered[i]) : 0ULL,
                         kind_names[i], cb ? atomic_load(&cb->gave_up[i]) : 0ULL);
  k += (size_t)api_fmt(
      out + k, 2048 - k,
      "# HELP hsusim_callback_attempts_total Callback requests since start, by result.\n"
      "# TYPE hsusim_callback_attempts_total counter\n"
      "hsusim_callback_attempts_total{result=\"ok\"} %llu\n"
      "hsusim_callback_attempts_total{result=\"error\"} %llu\n"
      "# HELP hsusim_callbacks Deliveries in the store by state.\n"
      "# TYPE hsusim_callbacks gauge\n"
      "hsusim_callbacks{state=\"pending\"} %lld\nhsusim_callbacks{state=\"delivered\"} %lld\n"
      "hsusim_callbacks{state=\"failed\"} %lld\n",
      cb ? atomic_load(&cb->attempts_ok) : 0ULL, cb ? atomic_load(&cb->attempts_failed) : 0ULL,
      (long long)counts[0], (long long)counts[1], (long long)counts[2]);
  return out;
}
