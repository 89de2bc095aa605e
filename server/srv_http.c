/*
 * srv_http.c - libmicrohttpd daemon, the route table, request bodies, authentication, CORS,
 * reply helpers, and the server's start and stop.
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

int srv_route_count(void)
{
  return ROUTE_TOTAL;
}

const char *srv_route_name(int route)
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

/* ---- reply helpers */

static int origin_allowed(struct srv *s, const char *origin)
{
  for (int i = 0; origin && i < s->cfg.n_cors; i++)
    if (!strcmp(s->cfg.cors[i], "*") || !strcasecmp(s->cfg.cors[i], origin))
      return 1;
  return 0;
}

const char *srv_header(struct srv_req *r, const char *name)
{
  return MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, name);
}

const char *srv_query(struct srv_req *r, const char *name)
{
  return MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, name);
}

enum MHD_Result srv_queue(struct srv_req *r, int status, struct MHD_Response *resp)
{
  if (!resp)
    return MHD_NO;
  struct srv *s = r->srv;
  MHD_add_response_header(resp, "X-Request-Id", r->rid);
  const char *origin = s->cfg.n_cors ? srv_header(r, "Origin") : NULL;
  if (origin && origin_allowed(s, origin)) {
    MHD_add_response_header(resp, "Access-Control-Allow-Origin", origin);
    MHD_add_response_header(resp, "Access-Control-Expose-Headers",
                            "Location, Preference-Applied, ETag, Retry-After, X-Request-Id, "
                            "Link, Content-Encoding");
    MHD_add_response_header(resp, "Vary", "Origin");
  }
  enum MHD_Result ret = MHD_queue_response(r->conn, (unsigned)status, resp);
  MHD_destroy_response(resp);
  r->status = status;
  srv_metrics_http(s, r->route, status);
  return ret;
}

struct MHD_Response *srv_json_response(json_t *doc, const char *ctype)
{
  char *text = doc ? api_dumps(doc) : NULL;
  json_decref(doc);
  if (!text)
    return NULL;
  struct MHD_Response *resp =
      MHD_create_response_from_buffer_with_free_callback(strlen(text), text, free);
  if (!resp) {
    free(text);
    return NULL;
  }
  MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, ctype);
  return resp;
}

enum MHD_Result srv_reply_json(struct srv_req *r, int status, json_t *doc)
{
  struct MHD_Response *resp = srv_json_response(doc, "application/json");
  if (!resp)
    return srv_reply_problem(r, 500, "internal", "Internal error", "cannot encode the reply");
  return srv_queue(r, status, resp);
}

json_t *srv_problem(int status, const char *type, const char *title, const char *detail)
{
  char uri[256];
  if (strchr(type, ':'))
    snprintf(uri, sizeof uri, "%s", type);
  else
    snprintf(uri, sizeof uri, "urn:hsusim:problem:%s", type);
  char d[600]; /* client text (ids, paths) cut at a code-point boundary */
  api_fmt(d, sizeof d, "%s", detail ? detail : title);
  json_t *p = json_pack("{s:s, s:s, s:i, s:s}", "type", uri, "title", title, "status", status,
                        "detail", d);
  if (!p) /* never an error without its document: the fixed title as detail */
    p = json_pack("{s:s, s:s, s:i, s:s}", "type", uri, "title", title, "status", status,
                  "detail", title);
  return p;
}

enum MHD_Result srv_reply_problem_doc(struct srv_req *r, int status, json_t *doc)
{
  struct MHD_Response *resp = srv_json_response(doc, "application/problem+json");
  if (!resp) {
    /* Last resort: a fixed document, so that an error reply never fails for lack of memory. */
    static const char fixed[] = "{\"type\":\"urn:hsusim:problem:internal\",\"title\":\"Internal "
                                "error\",\"status\":500}";
    resp = MHD_create_response_from_buffer(sizeof fixed - 1, (void *)fixed,
                                           MHD_RESPMEM_PERSISTENT);
    if (!resp)
      return MHD_NO;
    MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, "application/problem+json");
    status = 500;
  }
  if (status == 401)
    MHD_add_response_header(resp, MHD_HTTP_HEADER_WWW_AUTHENTICATE, "Bearer realm=\"hsusim\"");
  if (status == 503)
    MHD_add_response_header(resp, MHD_HTTP_HEADER_RETRY_AFTER, "5");
  return srv_queue(r, status, resp);
}

enum MHD_Result srv_reply_problem(struct srv_req *r, int status, const char *type,
                                  const char *title, const char *detail)
{
  return srv_reply_problem_doc(r, status, srv_problem(status, type, title, detail));
}

int srv_accepts(struct srv_req *r, const char *type, int allow_wildcard)
{
  const char *h = srv_header(r, MHD_HTTP_HEADER_ACCEPT);
  if (!h)
    return allow_wildcard;
  size_t tl = strlen(type);
  const char *slash = strchr(type, '/');
  size_t major = slash ? (size_t)(slash - type) : tl;
  const char *p = h;
  while (*p) {
    while (*p == ' ' || *p == ',')
      p++;
    size_t n = strcspn(p, ",;");
    const char *item = p;
    size_t il = n;
    while (il && item[il - 1] == ' ')
      il--;
    p += n;
    double q = 1;
    while (*p == ';') {
      p++;
      while (*p == ' ')
        p++;
      if ((p[0] == 'q' || p[0] == 'Q') && p[1] == '=')
        q = strtod(p + 2, NULL);
      p += strcspn(p, ",;");
    }
    if (q <= 0)
      continue;
    if (il == tl && !strncasecmp(item, type, tl))
      return 1;
    if (allow_wildcard && il == 3 && !strncmp(item, "*/*", 3))
      return 1;
    if (allow_wildcard && il == major + 2 && !strncasecmp(item, type, major) &&
        !strncmp(item + major, "/*", 2))
      return 1;
  }
  return 0;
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

static int load_tokens(struct srv *s, const char *path, struct hsu_err *err)
{
  FILE *f = fopen(path, "r");
  if (!f)
    return hsu_err_set(err, HSU_E_INVALID, "--token-file", "--token-file %s: %s", path,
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
      return hsu_err_set(err, HSU_E_NOMEM, NULL, "out of memory");
    }
    s->tokens = t;
    s->n_tokens++;
  }
  fclose(f);
  if (!s->n_tokens)
    return hsu_err_set(err, HSU_E_INVALID, "--token-file",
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

static int is_json_type(const char *ct)
{
  if (!ct)
    return 0;
  while (*ct == ' ')
    ct++;
  size_t n = strcspn(ct, "; ");
  return n == 16 && !strncasecmp(ct, "application/json", 16);
}

int srv_is_csv_type(const char *ct)
{
  if (!ct)
    return 0;
  while (*ct == ' ')
    ct++;
  size_t n = strcspn(ct, "; ");
  return n == 8 && !strncasecmp(ct, "text/csv", 8);
}

static enum MHD_Result preflight(struct srv_req *r, const char *allow)
{
  struct MHD_Response *resp = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
  if (!resp)
    return MHD_NO;
  MHD_add_response_header(resp, MHD_HTTP_HEADER_ALLOW, allow);
  const char *origin = srv_header(r, "Origin");
  if (origin && origin_allowed(r->srv, origin)) {
    MHD_add_response_header(resp, "Access-Control-Allow-Methods", allow);
    MHD_add_response_header(resp, "Access-Control-Allow-Headers",
                            "Authorization, Content-Type, Prefer, If-None-Match, Accept");
    MHD_add_response_header(resp, "Access-Control-Max-Age", "600");
  }
  return srv_queue(r, 204, resp);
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
  const struct route *rt = NULL;
  for (int i = 0; i < NROUTES; i++)
    if (!strcmp(routes[i].method, head ? "GET" : m) &&
        match(routes[i].pattern, r->url, r->params)) {
      rt = &routes[i];
      r->route = i;
      break;
    }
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
      snprintf(detail, sizeof detail, "%s is not allowed on %s; allowed: %s", m, r->url, allow);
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
  if (s->n_tokens && !(rt->flags & R_OPEN) && ((rt->flags & R_WRITE) || s->cfg.token_reads) &&
      !token_ok(s, r)) {
    return srv_reply_problem(r, 401, "unauthorized", "Unauthorized",
                             srv_header(r, MHD_HTTP_HEADER_AUTHORIZATION)
                                 ? "the bearer token is not valid"
                                 : "this request needs `Authorization: Bearer TOKEN`");
  }
  if (rt->flags & R_BODY) {
    const char *ct = srv_header(r, MHD_HTTP_HEADER_CONTENT_TYPE);
    /* POST /parameter-sets also takes a rig's CSV export (kind rig_data, issue 17) */
    if (!is_json_type(ct) && !(rt->fn == srv_h_pset_create && srv_is_csv_type(ct))) {
      char detail[200];
      snprintf(detail, sizeof detail, "the body must be application/json, not %.120s",
               ct ? ct : "(no Content-Type)");
      return srv_reply_problem(r, 415, "unsupported-media-type", "Unsupported media type",
                               detail);
    }
  }
  return rt->fn(r);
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

static enum MHD_Result access_cb(void *cls, struct MHD_Connection *c, const char *url,
                                 const char *method, const char *version,
                                 const char *upload_data, size_t *upload_size, void **req_cls)
{
  struct srv *s = cls;
  struct srv_req *r = *req_cls;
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
    const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND,
                                                 MHD_HTTP_HEADER_CONTENT_LENGTH);
    if (cl) {
      char *end = NULL;
      errno = 0;
      unsigned long long n = strtoull(cl, &end, 10);
      if (errno == ERANGE || n > s->cfg.max_body) {
        r->body_over = 1;
        return body_too_large(r); /* before reading any of it */
      }
    }
    return MHD_YES;
  }
  if (r->stage == SRV_STAGE_STORING) { /* resumed by the store's group commit */
    r->stage = SRV_STAGE_NONE;
    return srv_h_execute_stored(r);
  }
  if (r->stage == SRV_STAGE_WAITING) { /* resumed by a worker or by the wait deadline */
    r->stage = SRV_STAGE_NONE;
    return srv_h_execute_resumed(r);
  }
  if (*upload_size) {
    size_t n = *upload_size;
    *upload_size = 0;
    if (r->status)
      return MHD_YES; /* already answered */
    if (!r->body_over && r->body_len + n <= s->cfg.max_body) {
      if (r->body_len + n + 1 > r->body_cap) {
        size_t cap = r->body_cap ? r->body_cap : 4096;
        while (cap < r->body_len + n + 1)
          cap *= 2;
        if (cap > s->cfg.max_body + 1)
          cap = s->cfg.max_body + 1;
        char *b = realloc(r->body, cap);
        if (!b)
          return MHD_NO;
        r->body = b;
        r->body_cap = cap;
      }
      memcpy(r->body + r->body_len, upload_data, n);
      r->body_len += n;
      r->body[r->body_len] = 0;
    } else {
      r->body_over = 1;
      r->discarded += n;
      free(r->body);
      r->body = NULL;
      r->body_len = r->body_cap = 0;
      /* Someone streaming without end: stop reading and close. */
      if (r->discarded > 4 * s->cfg.max_body)
        return MHD_NO;
    }
    return MHD_YES;
  }
  if (r->status)
    return MHD_YES;
  if (r->body_over)
    return body_too_large(r);
  return dispatch(r);
}

static void completed_cb(void *cls, struct MHD_Connection *c, void **req_cls,
                         enum MHD_RequestTerminationCode toe)
{
  struct srv *s = cls;
  struct srv_req *r = *req_cls;
  if (!r)
    return;
  srv_wait_remove(s, &r->waiter);
  if (srv_log_enabled(SRV_INFO)) {
    double ms = 1000.0 * (srv_mono() - r->t0);
    if (r->job_id[0])
      srv_log(SRV_INFO, "request", "{s:s, s:s, s:s, s:i, s:f, s:s, s:s}", "rid", r->rid,
              "method", r->method, "path", r->url, "status", r->status, "ms", ms, "route",
              srv_route_name(r->route), "job", r->job_id);
    else
      srv_log(SRV_INFO, "request", "{s:s, s:s, s:s, s:i, s:f, s:s}", "rid", r->rid, "method",
              r->method, "path", r->url, "status", r->status, "ms", ms, "route",
              srv_route_name(r->route));
  }
  free(r->body);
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

static int listen_socket(struct srv *s, struct hsu_err *err)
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
    return hsu_err_set(err, HSU_E_INVALID, "--listen", "--listen %s: %s", s->cfg.listen_host,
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
    return hsu_err_set(err, HSU_E_INVALID, "--listen", "--listen %s:%d: %s", s->cfg.listen_host,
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

int srv_start(struct srv *s, const struct srv_config *cfg, struct hsu_err *err)
{
  memset(s, 0, sizeof *s);
  s->cfg = *cfg;
  s->listen_fd = -1;
  srv_log_set_level(cfg->log_level);
  srv_metrics_init(&s->metrics);
  srv_rand_hex(s->boot_id, 8);
  if (cfg->token_file[0] && load_tokens(s, cfg->token_file, err) != 0)
    return -1;
  if (cfg->static_dir[0] && !realpath(cfg->static_dir, s->static_real))
    return hsu_err_set(err, HSU_E_INVALID, "--static-dir", "--static-dir %s: %s",
                       cfg->static_dir, strerror(errno));
  if (cfg->js_dir[0] && !realpath(cfg->js_dir, s->js_real))
    s->js_real[0] = 0;
  if (store_open(&s->st, cfg->db_path, cfg->sync_full, err) != 0)
    return -1;
  int requeued = 0, failed = 0;
  /* an api node runs no job, so it has none left running by a crash of its own to recover */
  if (cfg->role != SRV_ROLE_API &&
      store_recover(s->st, cfg->max_attempts, &requeued, &failed, err) != 0)
    return -1;
  int64_t counts[STORE_NSTATUS];
  if (store_counts(s->st, counts) != 0)
    return hsu_err_set(err, HSU_E_INTERNAL, NULL, "database: cannot count jobs");
  atomic_store(&s->queued, (long)counts[STORE_ACCEPTED]);
  srv_log(SRV_INFO, "store open", "{s:s, s:i, s:I, s:i, s:i}", "db", cfg->db_path,
          "schema_version", store_schema_version(s->st), "queued",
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
    return hsu_err_set(err, HSU_E_INTERNAL, NULL, "libmicrohttpd did not start");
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
  srv_pool_stop(s, s->cfg.grace);
  if (s->st)
    store_flush(s->st); /* no suspended request may outlive the daemon with an insert queued */
  if (s->mhd) {
    usleep(100000); /* lets resumed synchronous requests send their replies */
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
  srv_log(SRV_INFO, "stopped", NULL);
}
