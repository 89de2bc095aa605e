/*
 * srv_jobs.c - a job's status document (statusInfo: srv_status_doc) and GET /jobs: the job
 * list of OGC API - Processes - Part 1 (job-list class) with every parameter of the standard,
 * plus this service's `process` and `tag` filters.
 *
 * Parameters (all optional; filters combine with AND, the values of one repeatable
 * parameter with OR; a repeatable parameter may be repeated or carry comma-separated values):
 *   type         "process" (the only job type here)
 *   processID    process id, repeatable (`process` is the older, single-valued name; both
 *                may be given and add up)
 *   status       accepted | running | successful | failed | dismissed, repeatable
 *   tag          jobs submitted with this tag
 *   datetime     on `created`: an RFC 3339 instant, or an interval "start/end" with either
 *                end open (".." or empty); closed ends are inclusive
 *   minDuration, maxDuration
 *                seconds (non-negative decimals) from `started` to `finished`; only finished
 *                jobs have a duration, so either one selects finished jobs only
 *   limit        jobs per page, 1..LIST_MAX (default LIST_DEFAULT)
 *   before, after
 *                keyset cursors of the `next` and `prev` links (opaque to clients)
 * The reply: {"jobs": [statusInfo, newest first], "numberMatched": rows matching the filters
 * over all pages, "links": self, next (older jobs) and prev (newer jobs) when they exist}.
 * Every invalid value is a 400 problem naming the parameter in `errors[].parameter`.
 * Filtering, counting and paging happen in SQL (store_job_query).
 */
#include "srv.h"

#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---- job status documents (statusInfo) */

json_t *srv_status_doc(const struct store_job *j)
{
  char t[32], href[64], res[80], csv[96];
  json_t *d = json_object();
  json_object_set_new(d, "jobID", json_string(j->id));
  json_object_set_new(d, "processID", json_string(j->process));
  json_object_set_new(d, "type", json_string("process"));
  json_object_set_new(d, "status", json_string(store_status_name(j->status)));
  json_object_set_new(d, "message", json_string(j->message ? j->message : ""));
  srv_time_format(j->created, t);
  json_object_set_new(d, "created", json_string(t));
  if (j->started) {
    srv_time_format(j->started, t);
    json_object_set_new(d, "started", json_string(t));
  }
  if (j->finished) {
    srv_time_format(j->finished, t);
    json_object_set_new(d, "finished", json_string(t));
  }
  srv_time_format(j->updated, t);
  json_object_set_new(d, "updated", json_string(t));
  json_object_set_new(d, "progress", json_integer(j->progress));
  json_t *tags = j->tags ? json_loads(j->tags, 0, NULL) : NULL;
  json_object_set_new(d, "tags", tags ? tags : json_array());
  json_object_set_new(d, "priority", json_integer(j->priority));
  json_object_set_new(d, "attempts", json_integer(j->attempts));
  api_fmt(href, sizeof href, "/jobs/%s", j->id);
  json_t *links = json_array();
  json_array_append_new(links, srv_link_new(href, "self", "application/json", "job status"));
  api_fmt(res, sizeof res, "/jobs/%s/inputs", j->id);
  json_array_append_new(links, srv_link_new(res, "describedby", "application/json",
                                        "inputs: the job document, resolved, for hsusim run"));
  if (j->status == STORE_SUCCESSFUL || j->status == STORE_FAILED) {
    api_fmt(res, sizeof res, "/jobs/%s/results", j->id);
    json_array_append_new(links, srv_link_new(res, OGC_REL "results", "application/json",
                                          j->status == STORE_FAILED ? "problem document"
                                                                    : "results"));
    if (j->status == STORE_SUCCESSFUL) {
      api_fmt(csv, sizeof csv, "/jobs/%s/results?format=csv", j->id);
      json_array_append_new(links, srv_link_new(csv, "alternate", "text/csv", "results as CSV"));
    }
  }
  json_object_set_new(d, "links", links);
  return d;
}

#define LIST_DEFAULT 50 /* jobs per page */
#define LIST_MAX 1000   /* a page's documents are built in memory: bounded */
/* Longest duration bound accepted, s: 100 years (a bound beyond is a typo, not a filter). */
#define MAX_DURATION_S 3.2e9

/* Appends "&name=value" (percent-encoded) to a link. */
static void qs_add(char *buf, size_t n, const char *name, const char *value)
{
  static const char hex[] = "0123456789ABCDEF";
  size_t k = strlen(buf);
  k += (size_t)api_fmt(buf + k, k < n ? n - k : 0, "%s%s=", strchr(buf, '?') ? "&" : "?", name);
  for (const unsigned char *p = (const unsigned char *)value; *p && k + 4 < n; p++) {
    if ((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') ||
        *p == '-' || *p == '_' || *p == '.' || *p == '~') {
      buf[k++] = (char)*p;
    } else {
      buf[k++] = '%';
      buf[k++] = hex[*p >> 4];
      buf[k++] = hex[*p & 15];
    }
  }
  if (k < n)
    buf[k] = 0;
}

/* ---- query arguments, repeated ones included */

#define MAX_ARGS 64 /* query arguments looked at; more is a 400 (no filter needs that many) */
struct args {
  const char *key[MAX_ARGS], *val[MAX_ARGS];
  int n, over;
};

static enum MHD_Result arg_cb(void *cls, enum MHD_ValueKind kind, const char *key,
                              const char *value)
{
  struct args *a = cls;
  (void)kind;
  if (a->n == MAX_ARGS) {
    a->over = 1;
    return MHD_NO;
  }
  a->key[a->n] = key;
  a->val[a->n] = value ? value : "";
  a->n++;
  return MHD_YES;
}

/* Splits every value of parameter `name` at commas into out (at most max items, each <= 127
 * bytes). Returns the count, or -1 (too many) / -2 (an empty or over-long item). */
static int values_of(const struct args *a, const char *name, char out[][128], int max)
{
  int n = 0;
  for (int i = 0; i < a->n; i++) {
    if (strcmp(a->key[i], name) != 0)
      continue;
    const char *v = a->val[i];
    for (;;) {
      size_t l = strcspn(v, ",");
      if (l == 0 || l > 127)
        return -2;
      if (n == max)
        return -1;
      memcpy(out[n], v, l);
      out[n][l] = 0;
      n++;
      if (!v[l])
        break;
      v += l + 1;
    }
  }
  return n;
}

static const char *single(const struct args *a, const char *name, int *count)
{
  const char *v = NULL;
  *count = 0;
  for (int i = 0; i < a->n; i++)
    if (!strcmp(a->key[i], name)) {
      v = a->val[i];
      (*count)++;
    }
  return v;
}

/* ---- RFC 3339 date-time -> ms since the epoch (UTC) */

static int digits(const char *s, int n, int *out)
{
  int v = 0;
  for (int i = 0; i < n; i++) {
    if (s[i] < '0' || s[i] > '9')
      return -1;
    v = v * 10 + (s[i] - '0');
  }
  *out = v;
  return 0;
}

/* Parses exactly [s, s+len): YYYY-MM-DDTHH:MM:SS[.frac](Z|+HH:MM|-HH:MM). 0 ok, -1 not. */
static int parse_time(const char *s, size_t len, int64_t *ms)
{
  int Y, M, D, h, m, sec, oh = 0, om = 0;
  if (len < 20 || digits(s, 4, &Y) || s[4] != '-' || digits(s + 5, 2, &M) || s[7] != '-' ||
      digits(s + 8, 2, &D) || (s[10] != 'T' && s[10] != 't' && s[10] != ' ') ||
      digits(s + 11, 2, &h) || s[13] != ':' || digits(s + 14, 2, &m) || s[16] != ':' ||
      digits(s + 17, 2, &sec))
    return -1;
  static const int mdays[] = {31, 29, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  if (M < 1 || M > 12 || D < 1 || D > mdays[M - 1] || h > 23 || m > 59 || sec > 60)
    return -1;
  if (M == 2 && D == 29 && !((Y % 4 == 0 && Y % 100 != 0) || Y % 400 == 0))
    return -1;
  size_t i = 19;
  int frac_ms = 0;
  if (i < len && s[i] == '.') {
    i++;
    size_t f0 = i;
    int scale = 100;
    while (i < len && s[i] >= '0' && s[i] <= '9') {
      frac_ms += scale * (s[i] - '0'); /* digits past the millisecond are cut (floor) */
      scale /= 10;
      i++;
    }
    if (i == f0)
      return -1;
  }
  int sign = 0;
  if (i < len && (s[i] == 'Z' || s[i] == 'z')) {
    i++;
  } else if (i + 6 == len && (s[i] == '+' || s[i] == '-') && !digits(s + i + 1, 2, &oh) &&
             s[i + 3] == ':' && !digits(s + i + 4, 2, &om) && oh <= 23 && om <= 59) {
    sign = s[i] == '+' ? 1 : -1;
    i += 6;
  } else {
    return -1;
  }
  if (i != len)
    return -1;
  struct tm t = {.tm_year = Y - 1900, .tm_mon = M - 1, .tm_mday = D, .tm_hour = h,
                 .tm_min = m, .tm_sec = sec > 59 ? 59 : sec};
  time_t e = timegm(&t);
  *ms = ((int64_t)e - (int64_t)sign * (oh * 3600 + om * 60)) * 1000 + frac_ms;
  return 0;
}

/* datetime: instant, or "a/b" with ".." or "" for an open end. */
static int parse_datetime(const char *v, struct store_job_filter *f)
{
  const char *slash = strchr(v, '/');
  if (!slash) {
    if (parse_time(v, strlen(v), &f->created_min))
      return -1;
    f->created_max = f->created_min;
    f->has_created_min = f->has_created_max = 1;
    return 0;
  }
  if (strchr(slash + 1, '/'))
    return -1;
  size_t la = (size_t)(slash - v);
  const char *b = slash + 1;
  size_t lb = strlen(b);
  if (la && !(la == 2 && !strncmp(v, "..", 2))) {
    if (parse_time(v, la, &f->created_min))
      return -1;
    f->has_created_min = 1;
  }
  if (lb && strcmp(b, "..")) {
    if (parse_time(b, lb, &f->created_max))
      return -1;
    f->has_created_max = 1;
  }
  if (!la && !lb)
    return -1; /* "/" alone names nothing */
  if (f->has_created_min && f->has_created_max && f->created_min > f->created_max)
    return -2;
  return 0;
}

/* Seconds as a non-negative decimal -> ms (rounded to the nearest ms). */
static int parse_seconds(const char *v, int64_t *ms)
{
  char *end = NULL;
  if (!*v || strspn(v, "0123456789.") != strlen(v))
    return -1; /* no sign, exponent, hex, inf or nan */
  double x = strtod(v, &end);
  if (*end || !isfinite(x) || x < 0 || x > MAX_DURATION_S)
    return -1;
  *ms = (int64_t)llround(x * 1000.0);
  return 0;
}

struct list_ctx {
  json_t *jobs;
};

static int list_cb(void *ud, const struct store_job *j)
{
  struct list_ctx *c = ud;
  return json_array_append_new(c->jobs, srv_status_doc(j));
}

/* The list request being read: its arguments, the filter they make, the self link, and the
 * first invalid parameter (its name and message) once one is found. */
struct job_query {
  struct args a;
  struct store_job_filter f;
  char process[STORE_LIST_MAX_VALUES][128]; /* f.process points here */
  char self[2048];                          /* the self link, every argument read so far */
  char base[2048];                          /* the link without the cursors */
  const char *bad;                          /* invalid parameter, NULL while all are valid */
  char msg[200];                            /* its message */
};

/* Records the first invalid parameter; returns -1. */
static int bad(struct job_query *q, const char *param, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static int bad(struct job_query *q, const char *param, const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  api_vfmt(q->msg, sizeof q->msg, fmt, ap);
  va_end(ap);
  q->bad = param;
  return -1;
}

/* type: "process" only. */
static int q_type(struct job_query *q)
{
  char types[STORE_LIST_MAX_VALUES][128];
  static const char msg[] = "type must be \"process\" (the only job type of this service)";
  int nt = values_of(&q->a, "type", types, STORE_LIST_MAX_VALUES);
  if (nt < 0)
    return bad(q, "type", "%s", msg);
  for (int i = 0; i < nt; i++) {
    if (strcmp(types[i], "process"))
      return bad(q, "type", "%s", msg);
    qs_add(q->self, sizeof q->self, "type", types[i]);
  }
  return 0;
}

/* processID (repeatable) and process; none = every process. */
static int q_process(struct job_query *q)
{
  char (*pv)[128] = q->process;
  int np = 0;
  static const char *const pnames[] = {"processID", "process"};
  for (int k = 0; k < 2; k++) {
    int n = values_of(&q->a, pnames[k], pv + np, STORE_LIST_MAX_VALUES - np);
    if (n == -1)
      return bad(q, pnames[k], "at most %d process ids", STORE_LIST_MAX_VALUES);
    if (n == -2)
      return bad(q, pnames[k], "a process id is a non-empty name of at most 127 bytes");
    for (int i = np; i < np + n; i++) {
      if (!api_process_known(pv[i]))
        return bad(q, pnames[k], "no such process \"%.100s\"", pv[i]);
      qs_add(q->self, sizeof q->self, pnames[k], pv[i]);
    }
    np += n;
  }
  struct store_job_filter *f = &q->f;
  for (int i = 0; i < np; i++)
    f->process[i] = pv[i];
  f->n_process = np;
  f->process_all = np == 0;
  if (np == 0) /* any process: every id, so that the statement keeps its IN constraint */
    for (const char *const *id = api_process_ids(); *id && f->n_process < STORE_LIST_MAX_VALUES;
         id++)
      f->process[f->n_process++] = *id;
  return 0;
}

/* status (repeatable). */
static int q_status(struct job_query *q)
{
  char sv[STORE_LIST_MAX_VALUES][128];
  int ns = values_of(&q->a, "status", sv, STORE_LIST_MAX_VALUES);
  if (ns < 0)
    return bad(q, "status", "status must be accepted, running, successful, failed or dismissed");
  for (int i = 0; i < ns; i++) {
    int st = store_status_parse(sv[i]);
    if (st < 0)
      return bad(q, "status",
                 "status \"%.60s\" is not accepted, running, successful, failed or dismissed",
                 sv[i]);
    q->f.status_mask |= 1u << st;
    qs_add(q->self, sizeof q->self, "status", sv[i]);
  }
  return 0;
}

/* tag and datetime, each at most once. */
static int q_tag_datetime(struct job_query *q)
{
  int cnt;
  const char *tag = single(&q->a, "tag", &cnt);
  if (cnt > 1)
    return bad(q, "tag", "tag may be given once");
  if (tag && (!*tag || strlen(tag) > 64))
    return bad(q, "tag", "a tag is a string of 1 to 64 bytes");
  if (tag) {
    q->f.tag = tag;
    qs_add(q->self, sizeof q->self, "tag", tag);
  }
  const char *dt = single(&q->a, "datetime", &cnt);
  if (cnt > 1)
    return bad(q, "datetime", "datetime may be given once");
  if (dt) {
    int rc = parse_datetime(dt, &q->f);
    if (rc == -1)
      return bad(q, "datetime",
                 "datetime must be an RFC 3339 date-time (2026-12-16T10:00:00Z) or an interval "
                 "start/end with \"..\" or nothing for an open end");
    if (rc == -2)
      return bad(q, "datetime", "the interval's start is after its end");
    qs_add(q->self, sizeof q->self, "datetime", dt);
  }
  return 0;
}

/* minDuration, maxDuration. */
static int q_durations(struct job_query *q)
{
  static const char *const dn[] = {"minDuration", "maxDuration"};
  struct store_job_filter *f = &q->f;
  for (int k = 0; k < 2; k++) {
    int cnt;
    const char *v = single(&q->a, dn[k], &cnt);
    if (cnt > 1)
      return bad(q, dn[k], "%s may be given once", dn[k]);
    if (!v)
      continue;
    int64_t ms;
    if (parse_seconds(v, &ms))
      return bad(q, dn[k], "%s must be a number of seconds in [0, %.3g]", dn[k], MAX_DURATION_S);
    if (k == 0) {
      f->min_duration = ms;
      f->has_min_duration = 1;
    } else {
      f->max_duration = ms;
      f->has_max_duration = 1;
    }
    qs_add(q->self, sizeof q->self, dn[k], v);
  }
  if (f->has_min_duration && f->has_max_duration && f->min_duration > f->max_duration)
    return bad(q, "maxDuration", "maxDuration is below minDuration");
  return 0;
}

/* limit, then the cursors before and after (q->base is the link without them). */
static int q_page(struct job_query *q)
{
  int cnt;
  const char *lim = single(&q->a, "limit", &cnt);
  long limit = LIST_DEFAULT;
  if (lim || cnt) {
    char *end = NULL;
    limit = strtol(lim, &end, 10);
    if (cnt > 1 || !*lim || *end || limit < 1 || limit > LIST_MAX)
      return bad(q, "limit", "limit must be an integer in [1, %d]", LIST_MAX);
  }
  q->f.limit = (int)limit;
  char lbuf[24];
  api_fmt(lbuf, sizeof lbuf, "%ld", limit);
  qs_add(q->self, sizeof q->self, "limit", lbuf);
  memcpy(q->base, q->self, sizeof q->base);

  static const char *const cn[] = {"before", "after"};
  for (int k = 0; k < 2; k++) {
    const char *v = single(&q->a, cn[k], &cnt);
    if (!v && !cnt)
      continue;
    char *end = NULL;
    long long x = strtoll(v, &end, 10);
    if (cnt > 1 || !*v || *end || x < 1)
      return bad(q, cn[k], "%s must be the cursor of a `%s` link", cn[k], k ? "prev" : "next");
    if (k == 0)
      q->f.before = x;
    else
      q->f.after = x;
    qs_add(q->self, sizeof q->self, cn[k], v);
  }
  if (q->f.before && q->f.after)
    return bad(q, "after", "before and after exclude each other");
  return 0;
}

/* The page's links: self, next (older jobs) and prev (newer jobs) where there are more.
 * first and last are the cursors of the page's first and last job (0 = empty page). New
 * reference. */
static json_t *page_links(const struct job_query *q, int older, int newer, int64_t first,
                          int64_t last)
{
  json_t *links = json_array();
  json_array_append_new(links, srv_link_new(q->self, "self", "application/json", NULL));
  char l[2100], cur[24];
  if (older) {
    memcpy(l, q->base, sizeof q->base);
    api_fmt(cur, sizeof cur, "%lld", (long long)(last ? last : q->f.after + 1));
    qs_add(l, sizeof l, "before", cur);
    json_array_append_new(links, srv_link_new(l, "next", "application/json", "next page (older jobs)"));
  }
  if (newer) {
    memcpy(l, q->base, sizeof q->base);
    api_fmt(cur, sizeof cur, "%lld", (long long)(first ? first : q->f.before - 1));
    qs_add(l, sizeof l, "after", cur);
    json_array_append_new(links, srv_link_new(l, "prev", "application/json", "previous page (newer jobs)"));
  }
  return links;
}

enum MHD_Result srv_h_jobs(struct srv_req *r)
{
  struct srv *s = r->srv;
  struct job_query q;
  memset(&q, 0, sizeof q);
  snprintf(q.self, sizeof q.self, "/jobs");
  MHD_get_connection_values(r->conn, MHD_GET_ARGUMENT_KIND, arg_cb, &q.a);
  /* the parameters in the order their errors are reported: the first invalid one answers */
  int rc = q.a.over ? bad(&q, "query", "at most %d query arguments", MAX_ARGS)
           : (q_type(&q) || q_process(&q) || q_status(&q) || q_tag_datetime(&q) ||
              q_durations(&q) || q_page(&q)) ? -1 : 0;
  if (rc != 0)
    return srv_bad_param(r, q.bad, q.msg);

  struct list_ctx c = {json_array()};
  int64_t matched = 0, first = 0, last = 0;
  int older = 0, newer = 0;
  struct sim_err e = {0};
  if (store_job_query(s->st, &q.f, list_cb, &c, &matched, &older, &newer, &first, &last, &e)) {
    json_decref(c.jobs);
    srv_log(SRV_ERROR, "database error", "{s:s, s:s}", "rid", r->rid, "error", e.text);
    return srv_reply_problem(r, 503, "store-unavailable", "Service unavailable",
                             "the job store cannot be used right now");
  }
  return srv_reply_json(r, 200,
                        json_pack("{s:o, s:I, s:o}", "jobs", c.jobs, "numberMatched",
                                  (json_int_t)matched, "links", page_links(&q, older, newer,
                                                                           first, last)));
}
