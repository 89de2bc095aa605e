/*
 * srv_http.c - libmicrohttpd daemon, the route table, request bodies, authentication, CORS
 * preflight, and the server's start and stop (the reply helpers: srv_reply.c).
 *
 * Request life: the access handler's first call creates the request state (struct srv_req),
 * matches the route and refuses an announced Content-Length over --max-body with 413 before a
 * byte of the body is read; later calls collect the body (a streamed body that passes the cap
 * is dropped and answered 413; one that keeps coming after 4 caps closes the connection); the
 * last call dispatches. A handler either queues a response or suspends the connection
 * (synchronous execution), in which case the access handler is called again once resumed. The
 * completion callback logs the request and frees its state.
 */
#include "srv.h"
#include "srv_callback.h"
#include "srv_openapi.h"

#include <arpa/inet.h>
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <unistd.h>

/* ---- the route table */

enum { R_READ = 0, R_WRITE = 1, R_OPEN = 2, R_BODY = 4 };

struct route {
  const char *method;
  const char *pattern; /* "/jobs/{}": {} matches one non-empty segment */
  srv_handler fn;
  const char *name;    /* metrics label */
  int flags;           /* R_WRITE: needs a token when tokens are on; R_OPEN: never does;
                          R_BODY: a JSON body */
};

static const struct route routes[] = {
    {"GET", "/", srv_h_landing, "landing", R_READ},
    {"GET", "/conformance", srv_h_conformance, "conformance", R_READ},
    {"GET", "/api", srv_h_api, "api", R_READ},
    {"GET", "/api.html", srv_h_api_html, "api_html", R_READ},
    {"GET", "/processes", srv_h_processes, "processes", R_READ},
    {"GET", "/processes/{}", srv_h_process, "process", R_READ},
    {"POST", "/processes/{}/execution", srv_h_execute, "execute", R_WRITE | R_BODY},
    {"GET", "/jobs", srv_h_jobs, "jobs", R_READ},
    {"GET", "/jobs/{}", srv_h_job, "job", R_READ},
    {"DELETE", "/jobs/{}", srv_h_dismiss, "dismiss", R_WRITE},
    {"GET", "/jobs/{}/results", srv_h_results, "results", R_READ},
    {"GET", "/jobs/{}/inputs", srv_h_inputs, "inputs", R_READ},
    {"GET", "/jobs/{}/cases/{}/inputs", srv_h_case_inputs, "case_inputs", R_READ},
    {"GET", "/parameter-sets", srv_h_psets, "parameter_sets", R_READ},
    {"POST", "/parameter-sets", srv_h_pset_create, "parameter_set_create", R_WRITE | R_BODY},
    {"GET", "/parameter-sets/{}", srv_h_pset, "parameter_set", R_READ},
    {"DELETE", "/parameter-sets/{}", srv_h_pset_delete, "parameter_set_delete", R_WRITE},
    {"GET", "/healthz", srv_h_healthz, "healthz", R_OPEN},
    {"GET", "/readyz", srv_h_readyz, "readyz", R_OPEN},
    {"GET", "/metrics", srv_h_metrics, "metrics", R_READ},
};
#define NROUTES ((int)(sizeof routes / sizeof routes[0]))
/* Pseudo routes (metrics labels) after the table. */
enum { ROUTE_STATIC = NROUTES, ROUTE_OPTIONS, ROUTE_NOT_FOUND, ROUTE_TOTAL };

/* The route's name (metrics label, log field), index = route. */
static const char *srv_route_name(int route)
{
  if (route >= 0 && route < NROUTES)
    return routes[route].name;
  switch (route) {
  case ROUTE_STATIC: return "static";
  case ROUTE_OPTIONS: return "options";
  default: return "not_found";
  }
}

/* Matches path against pattern, copying {} segments into params. */
static int match(const char *pattern, const char *path, char params[][128])
{
  int np = 0;
  const char *p = pattern, *u = path;
  while (*p && *u) {
    if (p[0] == '{' && p[1] == '}') {
      size_t n = strcspn(u, "/");
      if (n == 0 || n >= 128 || np >= SRV_MAX_PARAMS)
        return 0;
      memcpy(params[np], u, n);
      params[np][n] = 0;
      np++;
      u += n;
      p += 2;
      continue;
    }
    if (*p != *u)
      return 0;
    p++;
    u++;
  }
  return *p == 0 && *u == 0;
}

/* ---- authentication */

/* 1 if the request carries one of the configured tokens. Every token is compared in
 * constant time, and all of them are compared, so timing tells nothing about any. */
static int token_ok(struct srv *s, struct srv_req *r)
{
  const char *h = srv_header(r, MHD_HTTP_HEADER_AUTHORIZATION);
  if (!h || strncasecmp(h, "Bearer ", 7) != 0)
    return 0;
  const char *tok = h + 7;
  while (*tok == ' ')
    tok++;
  size_t tl = strlen(tok);
  while (tl && tok[tl - 1] == ' ')
    tl--;
  int ok = 0;
  for (size_t i = 0; i < s->n_tokens; i++)
    ok |= srv_ct_equal(tok, tl, s->tokens[i], strlen(s->tokens[i]));
  return ok;
}

static int load_tokens(struct srv *s, const char *path, struct sim_err *err)
{
  FILE *f = fopen(path, "r");
  if (!f)
    return sim_err_set(err, SIM_E_INVALID, "--token-file", "--token-file %s: %s", path,
                       strerror(errno));
  char line[1024];
  while (fgets(line, sizeof line, f)) {
    char *b = line;
    while (isspace((unsigned char)*b))
      b++;
    size_t n = strlen(b);
    while (n && isspace((unsigned char)b[n - 1]))
      b[--n] = 0;
    if (!n || *b == '#')
      continue;
    char **t = realloc(s->tokens, (s->n_tokens + 1) * sizeof *t);
    if (!t || !(t[s->n_tokens] = strdup(b))) {
      if (t)
        s->tokens = t;
      fclose(f);
      return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory");
    }
    s->tokens = t;
    s->n_tokens++;
  }
  fclose(f);
  if (!s->n_tokens)
    return sim_err_set(err, SIM_E_INVALID, "--token-file",
                       "--token-file %s holds no token (one a line, # comments)", path);
  return 0;
}

/* ---- dispatch */

static const char *const methods[] = {"GET", "POST", "DELETE"};

/* Allow header of a path: the methods of every route whose pattern matches it. */
static int allowed_methods(const char *path, char *out, size_t n)
{
  char params[SRV_MAX_PARAMS][128];
  int any = 0;
  out[0] = 0;
  for (size_t m = 0; m < sizeof methods / sizeof methods[0]; m++)
    for (int i = 0; i < NROUTES; i++)
      if (!strcmp(routes[i].method, methods[m]) && match(routes[i].pattern, path, params)) {
        size_t k = strlen(out);
        snprintf(out + k, n - k, "%s%s%s", any ? ", " : "", methods[m],
                 !strcmp(methods[m], "GET") ? ", HEAD" : "");
        any = 1;
        break;
      }
  if (any) {
    size_t k = strlen(out);
    snprintf(out + k, n - k, ", OPTIONS");
  }
  return any;
}

static enum MHD_Result preflight(struct srv_req *r, const char *allow)
{
  struct MHD_Response *resp = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
  if (!resp)
    return MHD_NO;
  MHD_add_response_header(resp, MHD_HTTP_HEADER_ALLOW, allow);
  const char *origin = srv_header(r, "Origin");
  if (origin && srv_origin_allowed(r->srv, origin)) {
    MHD_add_response_header(resp, "Access-Control-Allow-Methods", allow);
    MHD_add_response_header(resp, "Access-Control-Allow-Headers",
                            "Authorization, Content-Type, Prefer, If-None-Match, Accept");
    MHD_add_response_header(resp, "Access-Control-Max-Age", "600");
  }
  return srv_queue(r, 204, resp);
}

/* The route of r's method and path (r->params filled), or NULL. Searched once per request:
 * request_start does it for a request with a body, dispatch then takes its answer. */
static const struct route *find_route(struct srv_req *r)
{
  if (r->routed)
    return r->route >= 0 && r->route < NROUTES ? &routes[r->route] : NULL;
  r->routed = 1;
  int head = !strcmp(r->method, "HEAD");
  for (int i = 0; i < NROUTES; i++)
    if (!strcmp(routes[i].method, head ? "GET" : r->method) &&
        match(routes[i].pattern, r->url, r->params)) {
      r->route = i;
      return &routes[i];
    }
  return NULL;
}

/* Refusals decided from the headers alone (token, content type): 1 when refused, and then,
 * if ret is not NULL, answered with *ret set. */
static int refuse_by_headers(struct srv_req *r, const struct route *rt, enum MHD_Result *ret)
{
  struct srv *s = r->srv;
  if (s->n_tokens && !(rt->flags & R_OPEN) && ((rt->flags & R_WRITE) || s->cfg.token_reads) &&
      !token_ok(s, r)) {
    if (!ret)
      return 1;
    *ret = srv_reply_problem(r, 401, "unauthorized", "Unauthorized",
                             srv_header(r, MHD_HTTP_HEADER_AUTHORIZATION)
                                 ? "the bearer token is not valid"
                                 : "this request needs `Authorization: Bearer TOKEN`");
    return 1;
  }
  if (rt->flags & R_BODY) {
    const char *ct = srv_header(r, MHD_HTTP_HEADER_CONTENT_TYPE);
    /* POST /parameter-sets also takes a rig's CSV export (kind rig_data, issue 17) */
    if (!srv_is_type(ct, "application/json") &&
        !(rt->fn == srv_h_pset_create && srv_is_type(ct, "text/csv"))) {
      if (!ret)
        return 1;
      char detail[200], q[API_CLIP_MAX];
      api_fmt(detail, sizeof detail, "the body must be application/json, not %s",
              ct ? api_clip(q, sizeof q, ct) : "(no Content-Type)");
      *ret = srv_reply_problem(r, 415, "unsupported-media-type", "Unsupported media type",
                               detail);
      return 1;
    }
  }
  return 0;
}

static enum MHD_Result dispatch(struct srv_req *r)
{
  struct srv *s = r->srv;
  const char *m = r->method;
  int head = !strcmp(m, "HEAD");
  if (!strcmp(m, "OPTIONS")) {
    char allow[128];
    r->route = ROUTE_OPTIONS;
    if (!allowed_methods(r->url, allow, sizeof allow))
      snprintf(allow, sizeof allow, "GET, HEAD, OPTIONS");
    return preflight(r, allow);
  }
  const struct route *rt = find_route(r);
  /* a worker node serves only health, readiness and metrics */
  if (rt && s->cfg.role == SRV_ROLE_WORKER && rt->fn != srv_h_healthz &&
      rt->fn != srv_h_readyz && rt->fn != srv_h_metrics) {
    r->route = ROUTE_NOT_FOUND;
    return srv_reply_problem(r, 404, "not-found", "Not found",
                             "a worker node serves only /healthz, /readyz and /metrics");
  }
  if (!rt) {
    char allow[128];
    if (allowed_methods(r->url, allow, sizeof allow)) {
      r->route = ROUTE_NOT_FOUND;
      json_t *doc = srv_problem(405, "method-not-allowed", "Method not allowed", NULL);
      char detail[256];
      api_fmt(detail, sizeof detail, "%s is not allowed on %s; allowed: %s", r->method_log,
              r->path_log, allow);
      json_object_set_new(doc, "detail", json_string(detail));
      struct MHD_Response *resp = srv_json_response(doc, "application/problem+json");
      if (!resp)
        return MHD_NO;
      MHD_add_response_header(resp, MHD_HTTP_HEADER_ALLOW, allow);
      return srv_queue(r, 405, resp);
    }
    if (!strcmp(m, "GET") || head) {
      r->route = ROUTE_STATIC;
      if (s->js_real[0] && !strncmp(r->url, "/javascript/", 12))
        return srv_static(r, s->js_real, r->url + 11);
      if (s->static_real[0])
        return srv_static(r, s->static_real, r->url);
    }
    r->route = ROUTE_NOT_FOUND;
    return srv_reply_problem(r, 404, "not-found", "Not found", "no resource at this path");
  }
  enum MHD_Result ret;
  if (refuse_by_headers(r, rt, &ret))
    return ret;
  return rt->fn(r);
}

static int suspended_count(struct srv *s)
{
  pthread_mutex_lock(&s->susp_lock);
  int n = s->n_suspended;
  pthread_mutex_unlock(&s->susp_lock);
  return n;
}

/* ---- request bodies: bytes in flight bounded by --max-buffered over all connections */

/* Makes r hold at least `total` bytes of the global budget: 0, or -1 when it is spent. */
static int body_reserve(struct srv_req *r, size_t total)
{
  struct srv *s = r->srv;
  if (total <= r->reserved)
    return 0;
  long long add = (long long)(total - r->reserved);
  if (atomic_fetch_add(&s->buffered, add) + add > (long long)s->cfg.max_buffered) {
    atomic_fetch_sub(&s->buffered, add);
    return -1;
  }
  r->reserved = total;
  return 0;
}

/* ---- MHD callbacks */

static enum MHD_Result body_too_large(struct srv_req *r)
{
  char detail[160];
  snprintf(detail, sizeof detail, "the request body is over the limit of %zu bytes",
           r->srv->cfg.max_body);
  json_t *doc = srv_problem(413, "payload-too-large", "Payload too large", detail);
  json_object_set_new(doc, "limit", json_integer((json_int_t)r->srv->cfg.max_body));
  return srv_reply_problem_doc(r, 413, doc);
}

static enum MHD_Result buffers_full(struct srv_req *r)
{
  char detail[200];
  snprintf(detail, sizeof detail, "the server is buffering its limit of %zu bytes of request "
           "bodies (--max-buffered); retry later", r->srv->cfg.max_buffered);
  json_t *doc = srv_problem(503, "busy", "Service unavailable", detail);
  json_object_set_new(doc, "limit", json_integer((json_int_t)r->srv->cfg.max_buffered));
  return srv_reply_problem_doc(r, 503, doc);
}

/* Text for the log and for messages: bytes outside printable ASCII (and %) as %XX, so a
 * path or method of any bytes is logged whole up to the buffer (and is valid UTF-8). */
static void log_escape(char *out, size_t n, const char *in)
{
  static const char hex[] = "0123456789ABCDEF";
  size_t k = 0;
  for (const unsigned char *p = (const unsigned char *)(in ? in : ""); *p && k + 4 < n; p++) {
    if (*p > 0x20 && *p < 0x7f && *p != '%') {
      out[k++] = (char)*p;
    } else {
      out[k++] = '%';
      out[k++] = hex[*p >> 4];
      out[k++] = hex[*p & 15];
    }
  }
  out[k] = 0;
}

/* The path of a request target: an absolute-form target (RFC 9112 3.2.2, "http://host/p")
 * is served as its path. */
static const char *target_path(const char *url)
{
  size_t skip = !strncasecmp(url, "http://", 7) ? 7 : !strncasecmp(url, "https://", 8) ? 8 : 0;
  if (!skip)
    return url;
  const char *p = strchr(url + skip, '/');
  return p ? p : "/";
}

/* The request carries a body (announced length above 0, or chunked). */
static int has_body(struct MHD_Connection *c, unsigned long long *len, int *known)
{
  const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
  *known = 0;
  *len = 0;
  if (cl) {
    char *end = NULL;
    errno = 0;
    unsigned long long n = strtoull(cl, &end, 10);
    *len = errno == ERANGE ? ULLONG_MAX : n;
    *known = 1;
    return *len > 0;
  }
  return MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_TRANSFER_ENCODING) !=
         NULL;
}

/* The first call: everything decided from the request line and headers, before a byte of the
 * body is buffered. Returns MHD_YES to go on reading, or the result of an early answer. */
static enum MHD_Result request_start(struct srv_req *r)
{
  struct srv *s = r->srv;
  r->url = target_path(r->url);
  log_escape(r->path_log, sizeof r->path_log, r->url);
  log_escape(r->method_log, sizeof r->method_log, r->method);
  r->reading = 1;
  atomic_fetch_add(&s->reading, 1);
  atomic_fetch_add(&s->active, 1);
  r->counted = 1;
  atomic_store(&s->last_start_us, (long long)(1e6 * r->t0));
  if (!api_utf8_valid(r->url)) /* no resource has such a name (ids are ASCII) */
    return srv_reply_problem(r, 404, "not-found", "Not found",
                             "no resource at this path (it is not valid UTF-8)");
  unsigned long long len;
  int known;
  if (!has_body(r->conn, &len, &known))
    return MHD_YES;
  if (known && len > s->cfg.max_body) {
    r->body_over = 1;
    return body_too_large(r); /* before reading any of it */
  }
  /* A refusal is decided here and the body is never buffered. It is answered now when the
   * client waits for "100 Continue" before sending the body; otherwise the body is read and
   * dropped and the answer comes at its end: an answer sent while the client is still sending
   * is often lost (the close with unread data resets the connection). */
  const char *expect = MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND,
                                                   MHD_HTTP_HEADER_EXPECT);
  int now = expect && !strncasecmp(expect, "100-continue", 12);
  const struct route *rt = strcmp(r->method, "OPTIONS") ? find_route(r) : NULL;
  if (!rt || !(rt->flags & R_BODY)) {
    r->body_skip = 1; /* answered at the end as without a body: nothing to keep */
    return MHD_YES;
  }
  enum MHD_Result ret;
  if (refuse_by_headers(r, rt, now ? &ret : NULL)) {
    r->body_skip = 1; /* dispatch refuses it again at the end, from the same headers */
    return now ? ret : MHD_YES;
  }
  if (atomic_load(&s->draining)) {
    r->body_skip = 1;
    r->drain_refused = 1;
    return now ? srv_reply_draining(r) : MHD_YES;
  }
  if (known && body_reserve(r, (size_t)len + 1) != 0) {
    r->body_busy = 1;
    return now ? buffers_full(r) : MHD_YES;
  }
  return MHD_YES;
}

/* Appends n body bytes, within --max-body and --max-buffered. MHD_NO closes the connection. */
static enum MHD_Result body_append(struct srv_req *r, const char *data, size_t n)
{
  struct srv *s = r->srv;
  if (!r->body_skip && !r->body_over && !r->body_busy && r->body_len + n > s->cfg.max_body) {
    r->body_over = 1;
    srv_body_release(r);
  }
  if (r->body_skip || r->body_over || r->body_busy) {
    r->discarded += n;
    /* Someone streaming without end: stop reading and close. */
    return r->discarded > 4 * s->cfg.max_body ? MHD_NO : MHD_YES;
  }
  if (r->body_len + n + 1 > r->body_cap) {
    size_t cap = r->body_cap ? r->body_cap : 4096;
    while (cap < r->body_len + n + 1)
      cap *= 2;
    if (r->reserved >= r->body_len + n + 1)
      cap = r->reserved; /* the announced length, reserved at the start: allocated once */
    if (cap > s->cfg.max_body + 1)
      cap = s->cfg.max_body + 1;
    if (body_reserve(r, cap) != 0) {
      r->body_busy = 1;
      srv_body_release(r);
      r->discarded += n;
      return MHD_YES;
    }
    char *b = realloc(r->body, cap);
    if (!b)
      return MHD_NO;
    r->body = b;
    r->body_cap = cap;
  }
  memcpy(r->body + r->body_len, data, n);
  r->body_len += n;
  r->body[r->body_len] = 0;
  return MHD_YES;
}

static enum MHD_Result access_cb(void *cls, struct MHD_Connection *c, const char *url,
                                 const char *method, const char *version,
                                 const char *upload_data, size_t *upload_size, void **req_cls)
{
  struct srv *s = cls;
  struct srv_req *r = *req_cls;
  (void)version;
  if (!r) {
    r = calloc(1, sizeof *r);
    if (!r)
      return MHD_NO;
    r->srv = s;
    r->conn = c;
    r->method = method;
    r->url = url;
    r->t0 = srv_mono();
    r->route = ROUTE_NOT_FOUND;
    snprintf(r->rid, sizeof r->rid, "%s-%llu", s->boot_id,
             (unsigned long long)atomic_fetch_add(&s->req_counter, 1));
    *req_cls = r;
    return request_start(r);
  }
  if (r->stage == SRV_STAGE_STORING) { /* resumed by the store's group commit */
    srv_resumed(r);
    r->stage = SRV_STAGE_NONE;
    return srv_h_execute_stored(r);
  }
  if (r->stage == SRV_STAGE_WAITING) { /* resumed by a worker or by the wait deadline */
    srv_resumed(r);
    r->stage = SRV_STAGE_NONE;
    return srv_h_execute_resumed(r);
  }
  if (*upload_size) {
    size_t n = *upload_size;
    *upload_size = 0;
    if (r->status)
      return MHD_YES; /* already answered */
    return body_append(r, upload_data, n);
  }
  if (r->reading) { /* the whole request is in: from here on the drain's 503 applies */
    r->reading = 0;
    atomic_fetch_sub(&s->reading, 1);
  }
  if (r->status)
    return MHD_YES;
  if (r->body_over)
    return body_too_large(r);
  if (r->body_busy)
    return buffers_full(r);
  if (r->drain_refused)
    return srv_reply_draining(r);
  /* counted until the handler has answered or suspended: the stop waits for it */
  atomic_fetch_add(&s->handling, 1);
  enum MHD_Result ret = dispatch(r);
  atomic_fetch_sub(&s->handling, 1);
  return ret;
}

static void completed_cb(void *cls, struct MHD_Connection *c, void **req_cls,
                         enum MHD_RequestTerminationCode toe)
{
  struct srv *s = cls;
  struct srv_req *r = *req_cls;
  (void)c;
  (void)toe;
  if (!r)
    return;
  srv_wait_remove(s, &r->waiter);
  srv_resumed(r);
  if (r->reading)
    atomic_fetch_sub(&s->reading, 1);
  if (r->counted)
    atomic_fetch_sub(&s->active, 1);
  if (srv_log_enabled(SRV_INFO)) {
    double ms = 1000.0 * (srv_mono() - r->t0);
    /* every member is ASCII (the path and method escaped), so the line is never lost */
    if (r->job_id[0])
      srv_log(SRV_INFO, "request", "{s:s, s:s, s:s, s:i, s:f, s:s, s:s}", "rid", r->rid,
              "method", r->method_log, "path", r->path_log, "status", r->status, "ms", ms,
              "route", srv_route_name(r->route), "job", r->job_id);
    else
      srv_log(SRV_INFO, "request", "{s:s, s:s, s:s, s:i, s:f, s:s}", "rid", r->rid, "method",
              r->method_log, "path", r->path_log, "status", r->status, "ms", ms, "route",
              srv_route_name(r->route));
  }
  srv_body_release(r);
  free(r->ins_inputs);
  free(r->ins_tags);
  for (int i = 0; i < 3; i++)
    free(r->ins_sub[i]);
  json_decref(r->ins_tagv);
  free(r);
  *req_cls = NULL;
}

static void mhd_logger(void *cls, const char *fmt, va_list ap)
{
  char text[512];
  vsnprintf(text, sizeof text, fmt, ap);
  size_t n = strlen(text);
  while (n && (text[n - 1] == '\n' || text[n - 1] == '\r'))
    text[--n] = 0;
  srv_log(SRV_WARN, "libmicrohttpd", "{s:s}", "detail", text);
}

/* ---- listening socket */

static int listen_socket(struct srv *s, struct sim_err *err)
{
  struct addrinfo hints, *res = NULL;
  memset(&hints, 0, sizeof hints);
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  char port[16];
  snprintf(port, sizeof port, "%d", s->cfg.listen_port);
  int rc = getaddrinfo(s->cfg.listen_host, port, &hints, &res);
  if (rc != 0)
    return sim_err_set(err, SIM_E_INVALID, "--listen", "--listen %s: %s", s->cfg.listen_host,
                       gai_strerror(rc));
  int fd = -1;
  char why[128] = "no address";
  for (struct addrinfo *a = res; a; a = a->ai_next) {
    fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0)
      continue;
    int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (bind(fd, a->ai_addr, a->ai_addrlen) == 0 && listen(fd, 1024) == 0)
      break;
    snprintf(why, sizeof why, "%s", strerror(errno));
    close(fd);
    fd = -1;
  }
  freeaddrinfo(res);
  if (fd < 0)
    return sim_err_set(err, SIM_E_INVALID, "--listen", "--listen %s:%d: %s", s->cfg.listen_host,
                       s->cfg.listen_port, why);
  fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
  struct sockaddr_storage ss;
  socklen_t sl = sizeof ss;
  getsockname(fd, (struct sockaddr *)&ss, &sl);
  s->port = ss.ss_family == AF_INET6 ? ntohs(((struct sockaddr_in6 *)&ss)->sin6_port)
                                     : ntohs(((struct sockaddr_in *)&ss)->sin_port);
  s->listen_fd = fd;
  return 0;
}

/* ---- start / stop */

/* s a request still being read at SIGTERM gets at least, to come in and be answered 503: a
 * multi-megabyte body takes about a second on a loaded 2-core machine. */
#define SRV_READ_DRAIN 5.0
/* s without a new request before the daemon stops (see srv_stop) */
#define SRV_DRAIN_QUIET 0.25

int srv_start(struct srv *s, const struct srv_config *cfg, struct sim_err *err)
{
  memset(s, 0, sizeof *s);
  s->cfg = *cfg;
  s->listen_fd = -1;
  pthread_mutex_init(&s->susp_lock, NULL);
  pthread_mutex_init(&s->rlock, NULL);
  if (cfg->max_buffered < cfg->max_body)
    return sim_err_set(err, SIM_E_INVALID, "--max-buffered",
                       "--max-buffered %zu is below --max-body %zu: no body could be read",
                       cfg->max_buffered, cfg->max_body);
  srv_log_set_level(cfg->log_level);
  const char *names[ROUTE_TOTAL];
  for (int i = 0; i < ROUTE_TOTAL; i++)
    names[i] = srv_route_name(i);
  srv_metrics_init(&s->metrics, names, ROUTE_TOTAL);
  srv_rand_hex(s->boot_id, 8);
  if (cfg->token_file[0] && load_tokens(s, cfg->token_file, err) != 0)
    return -1;
  if (cfg->static_dir[0] && !realpath(cfg->static_dir, s->static_real))
    return sim_err_set(err, SIM_E_INVALID, "--static-dir", "--static-dir %s: %s",
                       cfg->static_dir, strerror(errno));
  if (cfg->js_dir[0] && !realpath(cfg->js_dir, s->js_real))
    s->js_real[0] = 0;
  if (store_open(&s->st, cfg->db_path, cfg->sync_full, err) != STORE_OK)
    return -1;
  store_set_lease(s->st, (int64_t)(cfg->lease * 1000.0));
  int requeued = 0, failed = 0;
  /* an api node runs no job, so it has none left running by a crash of its own to recover */
  if (cfg->role != SRV_ROLE_API &&
      store_recover(s->st, cfg->max_attempts, &requeued, &failed, err) != STORE_OK)
    return -1;
  int64_t counts[STORE_NSTATUS];
  if (store_counts(s->st, counts) != STORE_OK)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "database: cannot count jobs");
  atomic_store(&s->queued, (long)counts[STORE_ACCEPTED]);
  char dbshown[300];
  srv_db_shown(cfg->db_path, dbshown, sizeof dbshown);
  int version = -1;
  store_schema_version(s->st, &version);
  srv_log(SRV_INFO, "store open", "{s:s, s:i, s:I, s:i, s:i}", "db", dbshown,
          "schema_version", version, "queued",
          (json_int_t)counts[STORE_ACCEPTED], "requeued", requeued, "failed_abandoned", failed);
  s->env.lookup = srv_pset_lookup;
  s->env.lookup_ud = s;
  if (srv_pool_start(s, err) != 0)
    return -1;
  /* callbacks are sent by the nodes that answer HTTP (a worker node has no sender) */
  if (cfg->role != SRV_ROLE_WORKER && srv_callback_start(s, err) != 0)
    return -1;
  if (listen_socket(s, err) != 0)
    return -1;
  unsigned flags = MHD_USE_EPOLL_INTERNAL_THREAD | MHD_ALLOW_SUSPEND_RESUME | MHD_USE_ERROR_LOG |
                   MHD_USE_TURBO;
  s->mhd = MHD_start_daemon(
      flags, 0, NULL, NULL, access_cb, s, MHD_OPTION_EXTERNAL_LOGGER, mhd_logger, s,
      MHD_OPTION_LISTEN_SOCKET, s->listen_fd,
      MHD_OPTION_THREAD_POOL_SIZE, (unsigned)cfg->threads, MHD_OPTION_CONNECTION_TIMEOUT,
      (unsigned)cfg->conn_timeout, MHD_OPTION_CONNECTION_LIMIT, (unsigned)cfg->conn_limit,
      MHD_OPTION_NOTIFY_COMPLETED, completed_cb, s, MHD_OPTION_END);
  if (!s->mhd)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "libmicrohttpd did not start");
  srv_log(SRV_INFO, "listening", "{s:s, s:i, s:i, s:i, s:b}", "host", cfg->listen_host, "port",
          s->port, "workers", cfg->workers, "threads", cfg->threads, "auth",
          s->n_tokens > 0);
  return 0;
}

void srv_stop(struct srv *s)
{
  /* From here on submissions are answered 503 shutting-down and /readyz 503, while status and
   * result reads are still served; the daemon keeps its listening socket until
   * MHD_stop_daemon, which closes it. MHD_quiesce_daemon is not used: in libmicrohttpd 0.9.75
   * with an epoll thread pool it races with the worker threads' own removal of the listening
   * socket from their epoll sets, and the loser aborts the process ("Failed to remove listen
   * FD from epoll set", seen in the TSan run of it_fault.py's write-lock drain). */
  atomic_store(&s->draining, 1);
  srv_log(SRV_INFO, "draining", "{s:f, s:i}", "grace", s->cfg.grace, "busy", srv_pool_busy(s));
  double t0 = srv_mono();
  srv_pool_stop(s, s->cfg.grace);
  /* MHD_stop_daemon aborts the process on a connection still suspended. From here no request
   * suspends (srv_suspend refuses: a submission answers 503, a synchronous one that is stored
   * answers with the job's status); the store's queued inserts and every waiter are released
   * until none is left suspended or inside a handler; requests still being read, or whose
   * answer is still being sent, get until the grace ends (at least SRV_READ_DRAIN s) to come in
   * and be answered (a submission 503 shutting-down). */
  pthread_mutex_lock(&s->susp_lock);
  s->closing = 1;
  pthread_mutex_unlock(&s->susp_lock);
  double t_close = srv_mono();
  double reads_end = t0 + s->cfg.grace > t_close + SRV_READ_DRAIN ? t0 + s->cfg.grace
                                                                  : t_close + SRV_READ_DRAIN;
  for (int logged = 0;;) {
    if (s->st)
      store_flush(s->st);
    srv_pool_release_waiters(s);
    double now = srv_mono();
    int susp = suspended_count(s), reading = atomic_load(&s->reading);
    int active = atomic_load(&s->active);
    /* quiet: no request began in the last SRV_DRAIN_QUIET s, so a client that connected just
     * before the signal has had its headers read and is counted */
    int quiet = now - t_close >= SRV_DRAIN_QUIET &&
                now - 1e-6 * (double)atomic_load(&s->last_start_us) >= SRV_DRAIN_QUIET;
    if (susp == 0 && atomic_load(&s->handling) == 0 &&
        ((reading == 0 && active == 0 && quiet) || now > reads_end))
      break;
    if (!logged && now > reads_end + 5) {
      srv_log(SRV_WARN, "drain waits for suspended connections", "{s:i, s:i}", "suspended",
              susp, "reading", reading);
      logged = 1;
    }
    usleep(10000);
  }
  if (s->mhd) {
    usleep(20000); /* the last completion callback runs as the last byte is queued */
    MHD_stop_daemon(s->mhd); /* closes the listening socket it was given */
    s->mhd = NULL;
    s->listen_fd = -1;
  }
  if (s->listen_fd >= 0)
    close(s->listen_fd); /* the daemon never started */
  srv_pool_free(s);
  srv_callback_stop(s); /* pending deliveries stay rows of the store for the next start */
  store_close(s->st);
  s->st = NULL;
  for (size_t i = 0; i < s->n_tokens; i++)
    free(s->tokens[i]);
  free(s->tokens);
  s->tokens = NULL;
  srv_metrics_free(&s->metrics);
  pthread_mutex_destroy(&s->susp_lock);
  pthread_mutex_destroy(&s->rlock);
  srv_log(SRV_INFO, "stopped", NULL);
}
