/*
 * srv_reply.c - what a handler needs to read a request and answer it: headers and query
 * parameters, content types, Accept and Accept-Encoding (one list walker), JSON and RFC 9457 problem replies (with X-Request-Id,
 * CORS and the metrics of every reply), links, the counted suspension of a connection and the
 * release of a request body. The handlers, the pool and the static files build on it; it
 * depends on no other server file but the metrics and the utilities.
 */
#include "srv.h"

#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* ---- reply helpers */

int srv_origin_allowed(struct srv *s, const char *origin)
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
  if (origin && srv_origin_allowed(s, origin)) {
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
  api_problem_type(uri, sizeof uri, type);
  char d[600]; /* client text (ids, paths) cut at a code-point boundary */
  api_fmt(d, sizeof d, "%s", detail ? detail : title);
  json_t *p = json_pack("{s:s, s:s, s:i, s:s}", "type", uri, "title", title, "status", status,
                        "detail", d);
  if (!p) /* never an error without its document: the fixed title as detail */
    p = json_pack("{s:s, s:s, s:i, s:s}", "type", uri, "title", title, "status", status,
                  "detail", title);
  return p;
}

enum MHD_Result srv_bad_param(struct srv_req *r, const char *name, const char *msg)
{
  json_t *p = srv_problem(400, "invalid-parameter", "Invalid query parameter", msg);
  json_object_set_new(p, "errors",
                      json_pack("[{s:s, s:s}]", "parameter", name, "message", msg));
  return srv_reply_problem_doc(r, 400, p);
}

json_t *srv_link_new(const char *href, const char *rel, const char *type, const char *title)
{
  json_t *l = json_pack("{s:s, s:s}", "href", href, "rel", rel);
  if (type)
    json_object_set_new(l, "type", json_string(type));
  if (title)
    json_object_set_new(l, "title", json_string(title));
  return l;
}

enum MHD_Result srv_reply_problem_doc(struct srv_req *r, int status, json_t *doc)
{
  struct MHD_Response *resp = srv_json_response(doc, "application/problem+json");
  if (!resp) {
    /* Last resort: a fixed document, so that an error reply never fails for lack of memory. */
    static const char fixed[] = "{\"type\":\"" API_PROBLEM_URN "internal\",\"title\":\"Internal "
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

enum MHD_Result srv_reply_draining(struct srv_req *r)
{
  return srv_reply_problem(r, 503, "shutting-down", "Service unavailable",
                           "the server is shutting down");
}

/* The next item of a list header with q-values (Accept, Accept-Encoding: RFC 9110 12.4.2,
 * "a/b;q=0.5, c"): *p moves past it; *item and *len are its token (trailing spaces cut), *q
 * its weight (1 without one). Returns 0 at the end of the header. */
static int list_next(const char **p, const char **item, size_t *len, double *q)
{
  while (**p == ' ' || **p == ',')
    (*p)++;
  if (!**p)
    return 0;
  size_t n = strcspn(*p, ",;");
  *item = *p;
  *len = n;
  while (*len && (*item)[*len - 1] == ' ')
    (*len)--;
  *p += n;
  *q = 1;
  while (**p == ';') {
    (*p)++;
    while (**p == ' ')
      (*p)++;
    if (((*p)[0] == 'q' || (*p)[0] == 'Q') && (*p)[1] == '=')
      *q = strtod(*p + 2, NULL);
    *p += strcspn(*p, ",;");
  }
  return 1;
}

int srv_accepts_gzip(struct srv_req *r)
{
  const char *p = srv_header(r, MHD_HTTP_HEADER_ACCEPT_ENCODING), *item;
  size_t il;
  double q;
  while (p && list_next(&p, &item, &il, &q))
    if ((il == 4 && !strncasecmp(item, "gzip", 4)) || (il == 6 && !strncasecmp(item, "x-gzip", 6)))
      return q > 0;
  return 0;
}

int srv_accepts(struct srv_req *r, const char *type, int allow_wildcard)
{
  const char *p = srv_header(r, MHD_HTTP_HEADER_ACCEPT), *item;
  if (!p)
    return allow_wildcard;
  size_t tl = strlen(type), il;
  const char *slash = strchr(type, '/');
  size_t major = slash ? (size_t)(slash - type) : tl;
  double q;
  while (list_next(&p, &item, &il, &q)) {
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

/* ---- content types */

int srv_is_type(const char *ct, const char *type)
{
  if (!ct)
    return 0;
  while (*ct == ' ')
    ct++;
  size_t n = strcspn(ct, "; ");
  return n == strlen(type) && !strncasecmp(ct, type, n);
}

/* ---- suspension, counted: the stop waits until no connection is left suspended */

int srv_suspend(struct srv_req *r)
{
  struct srv *s = r->srv;
  pthread_mutex_lock(&s->susp_lock);
  int ok = !s->closing;
  if (ok) {
    s->n_suspended++;
    r->suspended = 1;
    MHD_suspend_connection(r->conn);
  }
  pthread_mutex_unlock(&s->susp_lock);
  return ok ? 0 : -1;
}

void srv_resumed(struct srv_req *r)
{
  struct srv *s = r->srv;
  pthread_mutex_lock(&s->susp_lock);
  if (r->suspended) {
    r->suspended = 0;
    s->n_suspended--;
  }
  pthread_mutex_unlock(&s->susp_lock);
}

/* ---- request bodies */

void srv_body_release(struct srv_req *r)
{
  free(r->body);
  r->body = NULL;
  r->body_len = r->body_cap = 0;
  if (r->reserved) {
    atomic_fetch_sub(&r->srv->buffered, (long long)r->reserved);
    r->reserved = 0;
  }
}
