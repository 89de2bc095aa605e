/*
 * srv_handlers.c - the endpoints of API.md ("HTTP resources"): landing page, conformance,
 * processes, execution (sync and async), jobs, results, dismissal, parameter sets, probes and
 * metrics. Shapes follow OGC API - Processes - Part 1 (statusInfo, jobList, processList,
 * exception); every error is an RFC 9457 problem document.
 */
#include "srv.h"
#include "srv_callback.h"

#ifdef __GLIBC__
#include <malloc.h>
#endif
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <zlib.h>

#define OGC_CONF "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/"

/* Limits of the execution body's own members (the inputs have api/'s limits). */
#define MAX_TAGS 16    /* tags per job */
#define MAX_TAG_LEN 64 /* bytes per tag */
#define MAX_PRIORITY 100

/* ---- landing, conformance, processes */

enum MHD_Result srv_h_landing(struct srv_req *r)
{
  struct srv *s = r->srv;
  const char *f = srv_query(r, "f");
  int html = f ? !strcmp(f, "html") : srv_accepts(r, "text/html", 0);
  if (html && s->static_real[0])
    return srv_static(r, s->static_real, "/index.html");
  json_t *links = json_array();
  json_array_append_new(links, srv_link_new("/", "self", "application/json", "this document"));
  /* OpenAPI document and its HTML page: absolute hrefs (generic clients such as OWSLib fetch
   * the service-desc href as given), from the request's Host when it is a plain host[:port]. */
  char base[300] = "", href[340];
  const char *host = srv_header(r, "Host");
  if (host && *host && strlen(host) < 256 &&
      strspn(host, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789.-:[]") ==
          strlen(host))
    snprintf(base, sizeof base, "http://%s", host);
  snprintf(href, sizeof href, "%s/api", base);
  json_array_append_new(links, srv_link_new(href, "service-desc",
                                        "application/vnd.oai.openapi+json;version=3.0",
                                        "the API definition (OpenAPI 3.0)"));
  snprintf(href, sizeof href, "%s/api.html", base);
  json_array_append_new(links, srv_link_new(href, "service-doc", "text/html",
                                        "the API documentation (HTML)"));
  json_array_append_new(links, srv_link_new("/conformance", OGC_REL "conformance",
                                        "application/json", "conformance classes"));
  json_array_append_new(links, srv_link_new("/processes", OGC_REL "processes", "application/json",
                                        "processes"));
  json_array_append_new(links, srv_link_new("/jobs", OGC_REL "job-list", "application/json",
                                        "jobs"));
  json_array_append_new(links, srv_link_new("/parameter-sets", "parameter-sets",
                                        "application/json", "stored parameter sets and presets"));
  json_array_append_new(links, srv_link_new("/metrics", "metrics", "text/plain",
                                        "Prometheus metrics"));
  if (s->static_real[0])
    json_array_append_new(links, srv_link_new("/?f=html", "alternate", "text/html", "dashboard"));
  return srv_reply_json(r, 200,
                        json_pack("{s:s, s:s, s:o}", "title", "hsusim",
                                  "description",
                                  "Hydro-gas suspension unit and tracked-vehicle ride "
                                  "simulation (OGC API - Processes)",
                                  "links", links));
}

enum MHD_Result srv_h_conformance(struct srv_req *r)
{
  return srv_reply_json(
      r, 200,
      json_pack("{s:[s,s,s,s,s,s,s]}", "conformsTo", OGC_CONF "core", OGC_CONF "json",
                OGC_CONF "job-list", OGC_CONF "dismiss", OGC_CONF "ogc-process-description",
                OGC_CONF "oas30", OGC_CONF "callback"));
}

enum MHD_Result srv_h_processes(struct srv_req *r)
{
  json_t *list = api_process_list();
  if (!list)
    return srv_reply_problem(r, 500, "internal", "Internal error", "no process list");
  size_t i;
  json_t *p;
  json_array_foreach(list, i, p)
  {
    const char *id = json_string_value(json_object_get(p, "id"));
    json_t *links = json_object_get(p, "links");
    if (!json_is_array(links)) {
      links = json_array();
      json_object_set_new(p, "links", links);
    }
    if (id && json_array_size(links) == 0) {
      char href[160];
      api_fmt(href, sizeof href, "/processes/%s", id);
      json_array_append_new(links, srv_link_new(href, "self", "application/json",
                                            "process description"));
    }
  }
  return srv_reply_json(r, 200,
                        json_pack("{s:o, s:[o]}", "processes", list, "links",
                                  srv_link_new("/processes", "self", "application/json", NULL)));
}

static enum MHD_Result no_such_process(struct srv_req *r, const char *id)
{
  char detail[200];
  api_fmt(detail, sizeof detail, "there is no process \"%.120s\"", id);
  return srv_reply_problem(r, 404, OGC_EXC "no-such-process", "No such process", detail);
}

enum MHD_Result srv_h_process(struct srv_req *r)
{
  const char *id = r->params[0];
  json_t *d = api_process_known(id) ? api_process_description(id) : NULL;
  if (!d)
    return no_such_process(r, id);
  char href[160], exec[180];
  api_fmt(href, sizeof href, "/processes/%s", id);
  api_fmt(exec, sizeof exec, "/processes/%s/execution", id);
  json_t *links = json_object_get(d, "links");
  if (!json_is_array(links)) {
    links = json_array();
    json_object_set_new(d, "links", links);
  }
  json_array_append_new(links, srv_link_new(href, "self", "application/json", NULL));
  json_array_append_new(links, srv_link_new(exec, OGC_REL "execute", "application/json",
                                        "execute (POST)"));
  return srv_reply_json(r, 200, d);
}

static enum MHD_Result no_such_job(struct srv_req *r, const char *id)
{
  char detail[200];
  api_fmt(detail, sizeof detail, "there is no job \"%.120s\"", id);
  return srv_reply_problem(r, 404, OGC_EXC "no-such-job", "No such job", detail);
}

static enum MHD_Result db_problem(struct srv_req *r, const struct sim_err *e)
{
  srv_log(SRV_ERROR, "database error", "{s:s, s:s}", "rid", r->rid, "error", e->text);
  return srv_reply_problem(r, 503, "store-unavailable", "Service unavailable",
                           "the job store cannot be used right now");
}

/* Status reply with Location (201 for a new job, 200 otherwise). */
static enum MHD_Result status_reply(struct srv_req *r, int status, const struct store_job *j,
                                    const char *pref_applied)
{
  struct MHD_Response *resp = srv_json_response(srv_status_doc(j), "application/json");
  if (!resp)
    return MHD_NO;
  if (status == 201) {
    char loc[64];
    api_fmt(loc, sizeof loc, "/jobs/%s", j->id);
    MHD_add_response_header(resp, MHD_HTTP_HEADER_LOCATION, loc);
  }
  if (pref_applied)
    MHD_add_response_header(resp, "Preference-Applied", pref_applied);
  return srv_queue(r, status, resp);
}

/* ---- execution */

struct prefer {
  int async;    /* respond-async */
  double wait;  /* wait=N, s; -1 if absent */
};

static enum MHD_Result prefer_cb(void *cls, enum MHD_ValueKind kind, const char *key,
                                 const char *value)
{
  struct prefer *p = cls;
  if (!key || strcasecmp(key, "Prefer") != 0 || !value)
    return MHD_YES;
  const char *v = value;
  while (*v) {
    while (*v == ' ' || *v == ',' || *v == '\t')
      v++;
    size_t n = strcspn(v, ",;");
    if (n >= 13 && !strncasecmp(v, "respond-async", 13))
      p->async = 1;
    else if (n > 5 && !strncasecmp(v, "wait=", 5)) {
      char *end = NULL;
      double w = strtod(v + 5, &end);
      if (end != v + 5 && isfinite(w) && w >= 0)
        p->wait = w;
    }
    v += n;
    while (*v && *v != ',')
      v++; /* skip parameters of the preference */
  }
  return MHD_YES;
}

/* Appends {"pointer", "message"}; both are cut at code-point boundaries, and an error is never
 * dropped (a fixed one takes the place of one that cannot be built). */
static void add_error(json_t *errors, const char *pointer, const char *message)
{
  char p[API_PTR_MAX], m[400];
  api_fmt(p, sizeof p, "%s", pointer);
  api_fmt(m, sizeof m, "%s", message);
  json_t *e = json_pack("{s:s, s:s}", "pointer", p, "message", m);
  if (!e)
    e = json_pack("{s:s, s:s}", "pointer", "", "message", "invalid request body");
  json_array_append_new(errors, e);
}

/* JSON nesting (arrays and objects) of a request body at most this deep: the deepest valid
 * document (a ride-compare vehicle's hsu unit) is 6 levels; jansson alone would recurse 2048. */
#define MAX_JSON_DEPTH 32

/* Deepest nesting of [ and { in JSON text (strings skipped); stops counting past limit. */
static int json_depth(const char *t, size_t n, int limit)
{
  int depth = 0, max = 0, in_str = 0;
  for (size_t i = 0; i < n && max <= limit; i++) {
    char c = t[i];
    if (in_str) {
      if (c == '\\')
        i++;
      else if (c == '"')
        in_str = 0;
    } else if (c == '"') {
      in_str = 1;
    } else if (c == '[' || c == '{') {
      if (++depth > max)
        max = depth;
    } else if (c == ']' || c == '}') {
      depth--;
    }
  }
  return max;
}

/* Parses a JSON request body: 0 with *doc set, or replies 400 and returns -1. */
static int parse_body(struct srv_req *r, json_t **doc, enum MHD_Result *ret)
{
  json_error_t jerr;
  *doc = NULL;
  if (json_depth(r->body, r->body_len, MAX_JSON_DEPTH) > MAX_JSON_DEPTH) {
    char detail[160];
    api_fmt(detail, sizeof detail, "the JSON body is nested deeper than the limit of %d levels",
             MAX_JSON_DEPTH);
    json_t *p = srv_problem(400, "json-too-deep", "JSON nested too deep", detail);
    json_t *errors = json_array();
    add_error(errors, "", detail);
    json_object_set_new(p, "errors", errors);
    json_object_set_new(p, "limit", json_integer(MAX_JSON_DEPTH));
    *ret = srv_reply_problem_doc(r, 400, p);
    return -1;
  }
  int empty = r->body_len == 0;
  json_t *d = !empty ? json_loadb(r->body, r->body_len, JSON_REJECT_DUPLICATES, &jerr) : NULL;
  srv_body_release(r); /* the text is no longer needed: its bytes go back to --max-buffered */
  if (!d) {
    char detail[300];
    if (empty)
      api_fmt(detail, sizeof detail, "the request body is empty; a JSON object is expected");
    else
      api_fmt(detail, sizeof detail, "malformed JSON at line %d, column %d: %s", jerr.line,
               jerr.column, jerr.text);
    json_t *p = srv_problem(400, "invalid-json", "Malformed JSON", detail);
    json_t *errors = json_array();
    add_error(errors, "", detail);
    json_object_set_new(p, "errors", errors);
    *ret = srv_reply_problem_doc(r, 400, p);
    return -1;
  }
  if (!json_is_object(d)) {
    json_decref(d);
    json_t *p = srv_problem(400, "invalid-body", "Invalid request body",
                            "the request body must be a JSON object");
    json_t *errors = json_array();
    add_error(errors, "", "the request body must be a JSON object");
    json_object_set_new(p, "errors", errors);
    *ret = srv_reply_problem_doc(r, 400, p);
    return -1;
  }
  *doc = d;
  return 0;
}

static enum MHD_Result invalid(struct srv_req *r, json_t *errors)
{
  json_t *p = api_problem_invalid(errors);
  if (!p)
    return srv_reply_problem(r, 500, "internal", "Internal error", "cannot report the errors");
  json_int_t st = json_integer_value(json_object_get(p, "status"));
  return srv_reply_problem_doc(r, st >= 400 && st < 500 ? (int)st : 400, p);
}

/* Checks the execution body's own members; appends errors. */
static void check_exec_body(const struct srv *s, const json_t *body, json_t *errors,
                            const json_t **inputs, const json_t **tags, int *priority,
                            char *sub[3])
{
  const char *key;
  json_t *v;
  char ptr[128];
  *inputs = NULL;
  *tags = NULL;
  *priority = 0;
  json_object_foreach((json_t *)body, key, v)
  {
    if (!strcmp(key, "inputs")) {
      if (!json_is_object(v))
        add_error(errors, "/inputs", "inputs must be an object");
      else
        *inputs = v;
    } else if (!strcmp(key, "tags")) {
      if (!json_is_array(v) || json_array_size(v) > MAX_TAGS) {
        api_fmt(ptr, sizeof ptr, "tags must be an array of at most %d strings", MAX_TAGS);
        add_error(errors, "/tags", ptr);
        continue;
      }
      size_t i;
      json_t *t;
      json_array_foreach(v, i, t)
      {
        size_t n = json_is_string(t) ? json_string_length(t) : 0;
        if (n == 0 || n > MAX_TAG_LEN || memchr(json_string_value(t), 0, n)) {
          char p2[32], msg[96];
          api_fmt(p2, sizeof p2, "/tags/%zu", i);
          api_fmt(msg, sizeof msg, "a tag is a string of 1 to %d bytes", MAX_TAG_LEN);
          add_error(errors, p2, msg);
        }
      }
      *tags = v;
    } else if (!strcmp(key, "priority")) {
      json_int_t p = json_integer_value(v);
      if (!json_is_integer(v) || p < -MAX_PRIORITY || p > MAX_PRIORITY) {
        api_fmt(ptr, sizeof ptr, "priority must be an integer in [%d, %d]", -MAX_PRIORITY,
                 MAX_PRIORITY);
        add_error(errors, "/priority", ptr);
      } else {
        *priority = (int)p;
      }
    } else if (!strcmp(key, "subscriber")) {
      srv_callback_check(s, v, errors, sub); /* callbacks (srv_callback.c) */
    } else if (!strcmp(key, "outputs")) {
      /* OGC execute member: every output is returned. */
    } else if (!strcmp(key, "response")) {
      const char *m = json_string_value(v);
      if (!m || (strcmp(m, "raw") && strcmp(m, "document")))
        add_error(errors, "/response", "response must be \"raw\" or \"document\"");
    } else {
      char p2[API_PTR_MAX];
      api_ptr_member(p2, sizeof p2, "", key);
      add_error(errors, p2,
                "unknown member (allowed: inputs, tags, priority, outputs, response, subscriber)");
    }
  }
}

static void insert_done(struct store_insert *in, void *ud);

enum MHD_Result srv_h_execute(struct srv_req *r)
{
  struct srv *s = r->srv;
  const char *process = r->params[0];
  if (!api_process_known(process))
    return no_such_process(r, process);
  if (atomic_load(&s->draining))
    return srv_reply_draining(r);
  json_t *body = NULL;
  enum MHD_Result ret;
  if (parse_body(r, &body, &ret) != 0)
    return ret;
  json_t *errors = json_array();
  const json_t *inputs, *tags;
  int priority;
  check_exec_body(s, body, errors, &inputs, &tags, &priority, r->ins_sub);
  json_t *empty = json_object();
  json_t *resolved = NULL;
  json_t *given = json_object_get(body, "inputs");
  if (!given || json_is_object(given)) { /* report input errors with the body's own */
    json_t *ierr = NULL;
    resolved = api_inputs_resolve(process, inputs ? inputs : empty, &s->env, &ierr);
    if (!resolved) {
      if (json_is_array(ierr))
        json_array_extend(errors, ierr);
      if (json_array_size(errors) == 0)
        add_error(errors, "/inputs", "the inputs are invalid");
    }
    json_decref(ierr);
  }
  json_decref(empty);
  if (resolved && json_array_size(errors) > 0) {
    json_decref(resolved);
    resolved = NULL;
  }
  if (!resolved) {
    json_decref(body);
    return invalid(r, errors);
  }
  json_decref(errors);

  struct prefer pref = {0, -1};
  MHD_get_connection_values(r->conn, MHD_HEADER_KIND, prefer_cb, &pref);

  if (atomic_load(&s->draining)) { /* the drain began while the body was read or parsed */
    json_decref(resolved);
    json_decref(body);
    return srv_reply_draining(r);
  }

  /* Reserve a place in the queue. */
  long q = atomic_fetch_add(&s->queued, 1) + 1;
  if (q > s->cfg.queue_capacity) {
    atomic_fetch_sub(&s->queued, 1);
    json_decref(resolved);
    json_decref(body);
    char detail[160];
    api_fmt(detail, sizeof detail, "the queue holds its capacity of %ld jobs; retry later",
             s->cfg.queue_capacity);
    return srv_reply_problem(r, 503, "queue-full", "Service unavailable", detail);
  }

  /* The job goes to the store's group commit; the connection waits suspended and is resumed
   * by insert_done (srv_h_execute_stored), so no HTTP thread waits for the disk. */
  struct store_insert *in = &r->ins;
  memset(in, 0, sizeof *in);
  srv_uuid(r->job_id);
  in->id = r->job_id;
  in->process = r->params[0];
  r->ins_inputs = api_dumps(resolved);
  in->units = (int64_t)api_case_count(in->process, resolved); /* the autoscaling metric's */
  json_decref(resolved);
  in->inputs = r->ins_inputs;
  r->ins_tagv = tags ? json_incref((json_t *)tags) : NULL;
  r->ins_tags = tags ? json_dumps(tags, JSON_COMPACT) : strdup("[]");
  in->tags = r->ins_tagv;
  in->tags_text = r->ins_tags;
  in->priority = priority;
  in->sub_success = r->ins_sub[0];
  in->sub_progress = r->ins_sub[1];
  in->sub_failed = r->ins_sub[2];
  in->now = srv_now_ms();
  in->done = insert_done;
  in->ud = r;
  json_decref(body);
  if (!r->ins_inputs || !r->ins_tags) {
    atomic_fetch_sub(&s->queued, 1);
    return srv_reply_problem(r, 500, "internal", "Internal error", "out of memory");
  }
  r->ins_sync = !pref.async;
  if (r->ins_sync) {
    double w = s->cfg.sync_wait;
    r->pref_wait = -1;
    if (pref.wait >= 0 && pref.wait <= w) {
      w = pref.wait;
      r->pref_wait = w;
    }
    memcpy(r->waiter.id, r->job_id, sizeof r->waiter.id);
    r->waiter.conn = r->conn;
    r->waiter.deadline = srv_mono() + w;
    srv_wait_add(s, &r->waiter);
  }
  r->stage = SRV_STAGE_STORING;
  if (srv_suspend(r) != 0) { /* the stop closed suspension while this body was read/parsed */
    r->stage = SRV_STAGE_NONE;
    atomic_fetch_sub(&s->queued, 1);
    if (r->ins_sync)
      srv_wait_remove(s, &r->waiter);
    return srv_reply_draining(r);
  }
  if (store_job_insert_async(s->st, in) != STORE_OK) {
    sim_err_set(&in->err, SIM_E_INTERNAL, NULL, "the store is closing");
    in->rc = STORE_ERR;
    MHD_resume_connection(r->conn);
  }
  return MHD_YES;
}

/* Runs on the store's thread once the job is committed (or failed). */
static void insert_done(struct store_insert *in, void *ud)
{
  struct srv_req *r = ud;
  (void)in;
  MHD_resume_connection(r->conn);
}

enum MHD_Result srv_h_execute_stored(struct srv_req *r)
{
  struct srv *s = r->srv;
  struct store_insert *in = &r->ins;
  if (in->rc != STORE_OK) {
    atomic_fetch_sub(&s->queued, 1);
    if (r->ins_sync)
      srv_wait_remove(s, &r->waiter);
    return db_problem(r, &in->err);
  }
  srv_pool_notify(s);
  srv_log(SRV_DEBUG, "job accepted", "{s:s, s:s, s:s, s:b}", "rid", r->rid, "job", r->job_id,
          "process", in->process, "sync", r->ins_sync);
  if (!r->ins_sync) {
    struct store_job j;
    memset(&j, 0, sizeof j);
    memcpy(j.id, r->job_id, sizeof j.id);
    api_fmt(j.process, sizeof j.process, "%.63s", in->process);
    j.status = STORE_ACCEPTED;
    j.created = j.updated = in->now;
    j.priority = in->priority;
    j.message = (char *)"queued";
    j.tags = r->ins_tags;
    return status_reply(r, 201, &j, "respond-async");
  }
  if (srv_wait_suspend(s, r)) {
    r->stage = SRV_STAGE_WAITING;
    return MHD_YES;
  }
  return srv_h_execute_resumed(r);
}

/* ---- result bodies, streamed
 *
 * A result is stored as gzip. Its bytes are loaded once per (job, ETag) and shared by every
 * connection reading that result (struct srv_gzres, counted references); each connection then
 * streams from the shared copy: as is to a gzip client, inflated 32 KiB at a time for the
 * others. A connection so holds a zlib state (about 44 KB) and libmicrohttpd's block, never a
 * whole inflated result (40 slow readers of a 31 MB result once held 1.38 GB). The CSV table
 * of a result is shared the same way: rendered once per (job, ETag) from the stored document,
 * one rendering at a time (csv_lock), kept as gzip of the table (level 6) while any
 * connection reads it (40 slow CSV readers of that result once held a table each). */

#define RESULT_BLOCK (32 * 1024) /* bytes handed to libmicrohttpd per read callback */
/* A shared copy at least this large is followed by malloc_trim when freed: glibc would keep
 * the memory of the copy (and of the loads that made it) in its per-thread arenas */
#define RESULT_TRIM (1024 * 1024)

struct srv_gzres {
  struct srv *srv;
  char key[96];            /* job id "/" ETag, "-csv" appended for the table */
  void *gz;                /* owned gzip bytes */
  size_t gz_len, raw_len;  /* bytes stored, bytes inflated */
  int refs;                /* guarded by srv.rlock */
  struct srv_gzres *next;
};

/* One CSV rendering at a time: readers arriving together wait for the first one's copy
 * instead of each parsing the document (several times its text) at once. */
static pthread_mutex_t csv_lock = PTHREAD_MUTEX_INITIALIZER;

static void trim_memory(size_t n)
{
#ifdef __GLIBC__
  if (n >= RESULT_TRIM)
    malloc_trim(0); /* what was freed goes back to the system now */
#else
  (void)n;
#endif
}

/* The shared copy named key with a reference taken, or NULL. Caller holds s->rlock. */
static struct srv_gzres *gzres_find(struct srv *s, const char *key)
{
  for (struct srv_gzres *g = s->gzres; g; g = g->next)
    if (!strcmp(g->key, key)) {
      g->refs++;
      return g;
    }
  return NULL;
}

static struct srv_gzres *gzres_lookup(struct srv *s, const char *key)
{
  pthread_mutex_lock(&s->rlock);
  struct srv_gzres *g = gzres_find(s, key);
  pthread_mutex_unlock(&s->rlock);
  return g;
}

/* Shares *gz (taking it, *gz set NULL) as copy key, or the copy another connection added
 * meanwhile (then *gz stays the caller's); a reference taken; NULL when out of memory. */
static struct srv_gzres *gzres_add(struct srv *s, const char *key, void **gz, size_t gz_len,
                                   size_t raw_len)
{
  pthread_mutex_lock(&s->rlock);
  struct srv_gzres *g = gzres_find(s, key);
  if (!g && (g = calloc(1, sizeof *g))) {
    g->srv = s;
    snprintf(g->key, sizeof g->key, "%s", key);
    g->gz = *gz;
    g->gz_len = gz_len;
    g->raw_len = raw_len;
    g->refs = 1;
    *gz = NULL;
    g->next = s->gzres;
    s->gzres = g;
  }
  pthread_mutex_unlock(&s->rlock);
  return g;
}

/* The shared copy of the bytes of job id's result res, or NULL. res comes without its bytes
 * (store_result_meta): they are loaded only when no connection shares them yet. */
static struct srv_gzres *gzres_get(struct srv *s, const char *id, struct store_result *res)
{
  char key[96];
  snprintf(key, sizeof key, "%s/%s", id, res->etag);
  struct srv_gzres *g = gzres_lookup(s, key);
  if (g)
    return g;
  if (!res->gz) {
    struct store_result full;
    struct sim_err e = {0};
    if (store_result_get(s->st, id, &full, &e) != STORE_OK || !full.gz ||
        strcmp(full.etag, res->etag) != 0) {
      store_result_clear(&full);
      return NULL;
    }
    res->gz = full.gz;
    res->gz_len = full.gz_len;
    full.gz = NULL;
    store_result_clear(&full);
  }
  return gzres_add(s, key, &res->gz, res->gz_len, res->raw_len);
}

/* The shared gzip of the CSV table of job id's result res (meta only), or NULL with *notable
 * set when the result has no table (0: a read or memory failure). */
static struct srv_gzres *csvres_get(struct srv *s, const char *id, struct store_result *res,
                                    int *notable)
{
  char key[96];
  snprintf(key, sizeof key, "%.40s/%.40s-csv", id, res->etag);
  *notable = 0;
  struct srv_gzres *g = gzres_lookup(s, key);
  if (g)
    return g;
  pthread_mutex_lock(&csv_lock);
  if ((g = gzres_lookup(s, key))) { /* rendered while this one waited */
    pthread_mutex_unlock(&csv_lock);
    return g;
  }
  struct store_result full;
  struct sim_err e = {0};
  size_t n = 0, clen = 0, gl = 0;
  char *text = NULL, *table = NULL;
  void *gz = NULL;
  if (store_result_get(s->st, id, &full, &e) == STORE_OK && full.gz &&
      !strcmp(full.etag, res->etag))
    text = srv_gunzip(full.gz, full.gz_len, full.raw_len, &n);
  store_result_clear(&full);
  json_t *doc = text ? json_loadb(text, n, 0, NULL) : NULL;
  free(text);
  if (doc) {
    table = api_result_to_csv(res->process, doc, &clen);
    *notable = !table;
  }
  json_decref(doc);
  if (table)
    gz = srv_gzip(table, clen, &gl); /* level 6, as the table was compressed before sharing */
  free(table);
  if (gz)
    g = gzres_add(s, key, &gz, gl, clen);
  pthread_mutex_unlock(&csv_lock);
  free(gz);
  trim_memory(n); /* the document's text, tree and table are gone */
  return g;
}

static void gzres_put(struct srv_gzres *g)
{
  struct srv *s = g->srv;
  pthread_mutex_lock(&s->rlock);
  int last = --g->refs == 0;
  if (last)
    for (struct srv_gzres **pp = &s->gzres; *pp; pp = &(*pp)->next)
      if (*pp == g) {
        *pp = g->next;
        break;
      }
  pthread_mutex_unlock(&s->rlock);
  if (last) {
    size_t n = g->gz_len;
    free(g->gz);
    free(g);
    trim_memory(n); /* the freed copy and the loads behind it */
  }
}

struct body_reader {
  struct srv_gzres *g;
  int inflating;           /* inflate (client without gzip) or copy the gzip bytes */
  int done;
  z_stream z;
};

static ssize_t body_read(void *cls, uint64_t pos, char *buf, size_t max)
{
  struct body_reader *b = cls;
  if (!b->inflating) {
    if (pos >= b->g->gz_len)
      return MHD_CONTENT_READER_END_OF_STREAM;
    size_t n = b->g->gz_len - (size_t)pos < max ? b->g->gz_len - (size_t)pos : max;
    memcpy(buf, (const char *)b->g->gz + pos, n);
    return (ssize_t)n;
  }
  if (b->done)
    return MHD_CONTENT_READER_END_OF_STREAM;
  b->z.next_out = (Bytef *)buf;
  b->z.avail_out = (uInt)max;
  int rc = inflate(&b->z, Z_NO_FLUSH);
  size_t n = max - b->z.avail_out;
  if (rc == Z_STREAM_END)
    b->done = 1;
  else if (rc != Z_OK && !(rc == Z_BUF_ERROR && n > 0))
    return MHD_CONTENT_READER_END_WITH_ERROR; /* a damaged stored result: the reply is cut */
  if (n == 0)
    return b->done ? MHD_CONTENT_READER_END_OF_STREAM : MHD_CONTENT_READER_END_WITH_ERROR;
  return (ssize_t)n;
}

static void body_free(void *cls)
{
  struct body_reader *b = cls;
  if (b->inflating)
    inflateEnd(&b->z);
  gzres_put(b->g);
  free(b);
}

/* A response streaming shared copy g (its reference passes to the response, also on
 * failure): the gzip bytes to a client that accepts gzip (ETag "tag-gz"), else inflated
 * (ETag "tag"). NULL when out of memory. */
static struct MHD_Response *gzres_response(struct srv_req *r, struct srv_gzres *g,
                                           const char *tag, const char *type)
{
  char etag[64];
  struct body_reader *b = calloc(1, sizeof *b);
  if (!b) {
    gzres_put(g);
    return NULL;
  }
  b->g = g;
  b->inflating = !srv_accepts_gzip(r);
  if (b->inflating && inflateInit2(&b->z, 15 + 16) != Z_OK) {
    gzres_put(g);
    free(b);
    return NULL;
  }
  b->z.next_in = (Bytef *)g->gz;
  b->z.avail_in = (uInt)g->gz_len;
  uint64_t size = b->inflating ? (g->raw_len ? g->raw_len : MHD_SIZE_UNKNOWN) : g->gz_len;
  int gz = !b->inflating;
  struct MHD_Response *resp =
      MHD_create_response_from_callback(size, RESULT_BLOCK, body_read, b, body_free);
  if (!resp) {
    body_free(b);
    return NULL;
  }
  if (gz) {
    MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_ENCODING, "gzip");
    api_fmt(etag, sizeof etag, "\"%s-gz\"", tag);
  } else {
    api_fmt(etag, sizeof etag, "\"%s\"", tag);
  }
  MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, type);
  MHD_add_response_header(resp, MHD_HTTP_HEADER_ETAG, etag);
  MHD_add_response_header(resp, MHD_HTTP_HEADER_VARY, "Accept, Accept-Encoding");
  return resp;
}

/* The stored result of successful job `id` as JSON: gzip bytes as stored, or inflated, both
 * streamed from the shared copy. */
static struct MHD_Response *result_response(struct srv_req *r, const char *id,
                                            struct store_result *res, int *ok)
{
  struct srv_gzres *g = gzres_get(r->srv, id, res);
  struct MHD_Response *resp = g ? gzres_response(r, g, res->etag, "application/json") : NULL;
  *ok = resp != NULL;
  return resp;
}

static enum MHD_Result problem_text_reply(struct srv_req *r, const char *text, int fallback)
{
  json_t *doc = text ? json_loads(text, 0, NULL) : NULL;
  if (!doc)
    return srv_reply_problem(r, fallback, "run-failed", "The run failed", "the job failed");
  json_int_t st = json_integer_value(json_object_get(doc, "status"));
  return srv_reply_problem_doc(r, st >= 400 && st < 600 ? (int)st : fallback, doc);
}

enum MHD_Result srv_h_execute_resumed(struct srv_req *r)
{
  struct srv *s = r->srv;
  struct store_job j;
  struct sim_err e = {0};
  int rc = store_job_get(s->st, r->waiter.id, &j, &e);
  if (rc == STORE_ERR)
    return db_problem(r, &e);
  if (rc == STORE_NOT_FOUND)
    return no_such_job(r, r->waiter.id);
  enum MHD_Result ret;
  if (j.status == STORE_SUCCESSFUL || j.status == STORE_FAILED) {
    struct store_result res;
    rc = store_result_meta(s->st, j.id, &res, &e); /* bytes shared: see gzres_get */
    if (rc != STORE_OK) {
      store_job_clear(&j);
      return rc == STORE_ERR ? db_problem(r, &e) : no_such_job(r, r->waiter.id);
    }
    if (res.status == STORE_SUCCESSFUL && res.etag[0]) {
      int ok;
      struct MHD_Response *resp = result_response(r, j.id, &res, &ok);
      if (resp) {
        char loc[64];
        api_fmt(loc, sizeof loc, "/jobs/%s", j.id);
        MHD_add_response_header(resp, MHD_HTTP_HEADER_LOCATION, loc);
        if (r->pref_wait >= 0) {
          char pa[48];
          api_fmt(pa, sizeof pa, "wait=%g", r->pref_wait);
          MHD_add_response_header(resp, "Preference-Applied", pa);
        }
        ret = srv_queue(r, 200, resp);
      } else {
        ret = srv_reply_problem(r, 500, "internal", "Internal error", "cannot read the result");
      }
    } else if (res.status == STORE_FAILED) {
      /* A failed synchronous run answers with its problem document (422 for run failures). */
      ret = problem_text_reply(r, res.problem, 422);
    } else {
      ret = status_reply(r, 201, &j, NULL);
    }
    store_result_clear(&res);
  } else {
    ret = status_reply(r, 201, &j, NULL); /* still running, or dismissed: as if async */
  }
  store_job_clear(&j);
  return ret;
}

/* ---- jobs */

/* GET /jobs: srv_jobs.c */

enum MHD_Result srv_h_job(struct srv_req *r)
{
  struct store_job j;
  struct sim_err e = {0};
  int rc = store_job_get(r->srv->st, r->params[0], &j, &e);
  if (rc == STORE_ERR)
    return db_problem(r, &e);
  if (rc == STORE_NOT_FOUND)
    return no_such_job(r, r->params[0]);
  memcpy(r->job_id, j.id, sizeof r->job_id);
  enum MHD_Result ret = srv_reply_json(r, 200, srv_status_doc(&j));
  store_job_clear(&j);
  return ret;
}

/* The stored inputs of job params[0] as a job document: the whole job's when idx is NULL, else
 * those of its case number idx (text as the path has it). */
static enum MHD_Result reply_inputs(struct srv_req *r, const char *idx)
{
  char *process = NULL, *text = NULL, *end = NULL;
  struct sim_err e = {0};
  unsigned long long i = idx ? strtoull(idx, &end, 10) : 0;
  int digits = !idx || (idx[0] >= '0' && idx[0] <= '9' && !*end && (idx[0] != '0' || !idx[1]));
  int rc = store_job_inputs(r->srv->st, r->params[0], &process, &text, &e);
  if (rc == STORE_ERR)
    return db_problem(r, &e);
  if (rc == STORE_NOT_FOUND)
    return no_such_job(r, r->params[0]);
  api_fmt(r->job_id, sizeof r->job_id, "%.39s", r->params[0]);
  json_t *inputs = json_loads(text, 0, NULL);
  json_t *job = NULL;
  enum MHD_Result ret;
  if (!inputs) {
    ret = srv_reply_problem(r, 500, "internal", "Internal error", "cannot read the job's inputs");
  } else if (!idx) {
    ret = srv_reply_json(r, 200, json_pack("{s:s, s:O}", "process", process, "inputs", inputs));
  } else if (!digits || !(job = api_case_job(process, inputs, (size_t)i, &e))) {
    char detail[300];
    if (!digits)
      api_fmt(detail, sizeof detail, "\"%.40s\" is not a case index (0, 1, ...)", idx);
    else
      api_fmt(detail, sizeof detail, "job \"%.40s\" (%.40s) has no case %.40s: %s",
              r->params[0], process, idx, e.text);
    ret = srv_reply_problem(r, 404, "no-such-case", "No such case", detail);
  } else {
    ret = srv_reply_json(r, 200, job);
  }
  json_decref(inputs);
  free(process);
  free(text);
  return ret;
}

/* GET /jobs/{id}/inputs: the job document {"process", "inputs"} with the fully resolved
 * inputs the job stored; `hsusim run` on it reproduces the job's result byte for byte. */
enum MHD_Result srv_h_inputs(struct srv_req *r)
{
  return reply_inputs(r, NULL);
}

/* GET /jobs/{id}/cases/{index}/inputs: the job document of one case of a study (api_case_job
 * on the stored resolved inputs), what the case runs and what the same job submitted alone
 * runs. 404 no-such-job, or no-such-case for an index out of range or a job whose cases are
 * not jobs (any process but study). */
enum MHD_Result srv_h_case_inputs(struct srv_req *r)
{
  return reply_inputs(r, r->params[1]);
}

enum MHD_Result srv_h_dismiss(struct srv_req *r)
{
  struct srv *s = r->srv;
  const char *id = r->params[0];
  int prev = -1;
  struct sim_err e = {0};
  int rc = store_job_dismiss(s->st, id, srv_now_ms(), &prev, &e);
  if (rc == STORE_ERR)
    return db_problem(r, &e);
  if (rc == STORE_NOT_FOUND)
    return no_such_job(r, id);
  api_fmt(r->job_id, sizeof r->job_id, "%.39s", id);
  if (prev == STORE_ACCEPTED)
    atomic_fetch_sub(&s->queued, 1);
  if (prev == STORE_RUNNING)
    srv_pool_cancel(s, id);
  if (prev != STORE_DISMISSED)
    srv_wait_notify(s, id);
  srv_log(SRV_INFO, "job dismissed", "{s:s, s:s, s:s}", "rid", r->rid, "job", id, "was",
          store_status_name(prev));
  struct store_job j;
  rc = store_job_get(s->st, id, &j, &e);
  if (rc != STORE_OK)
    return rc == STORE_ERR ? db_problem(r, &e) : no_such_job(r, id);
  enum MHD_Result ret = srv_reply_json(r, 200, srv_status_doc(&j));
  store_job_clear(&j);
  return ret;
}

static int etag_matches(struct srv_req *r, const char *etag)
{
  const char *h = srv_header(r, MHD_HTTP_HEADER_IF_NONE_MATCH);
  if (!h)
    return 0;
  if (!strcmp(h, "*"))
    return 1;
  /* Weak comparison (RFC 9110 13.1.2): W/ prefixes and the -gz coding suffix are ignored. */
  size_t el = strlen(etag);
  for (const char *p = strstr(h, etag); p; p = strstr(p + 1, etag)) {
    char after = p[el];
    if (p > h && p[-1] == '"' && (after == '"' || !strncmp(p + el, "-gz\"", 4)))
      return 1;
  }
  return 0;
}

enum MHD_Result srv_h_results(struct srv_req *r)
{
  struct srv *s = r->srv;
  const char *id = r->params[0];
  struct store_result res;
  struct sim_err e = {0};
  int rc = store_result_meta(s->st, id, &res, &e); /* bytes shared: see gzres_get */
  if (rc == STORE_ERR)
    return db_problem(r, &e);
  if (rc == STORE_NOT_FOUND)
    return no_such_job(r, id);
  api_fmt(r->job_id, sizeof r->job_id, "%.39s", id);
  enum MHD_Result ret;
  if (res.status == STORE_FAILED) {
    ret = problem_text_reply(r, res.problem, 422);
    goto out;
  }
  if (res.status != STORE_SUCCESSFUL || !res.etag[0]) {
    char detail[160];
    api_fmt(detail, sizeof detail, "the job is %s: %s", store_status_name(res.status),
             res.status == STORE_DISMISSED ? "it was dismissed and has no result"
                                           : "its result is not ready yet");
    ret = srv_reply_problem(r, 404, OGC_EXC "result-not-ready", "Result not ready", detail);
    goto out;
  }
  const char *fmt = srv_query(r, "format");
  if (!fmt)
    fmt = srv_query(r, "f");
  int csv = 0;
  if (fmt) {
    if (!strcmp(fmt, "csv"))
      csv = 1;
    else if (strcmp(fmt, "json")) {
      ret = srv_bad_param(r, "format", "format must be json or csv");
      goto out;
    }
  } else {
    csv = srv_accepts(r, "text/csv", 0) && !srv_accepts(r, "application/json", 0);
  }
  char tag[48];
  api_fmt(tag, sizeof tag, csv ? "%s-csv" : "%s", res.etag);
  if (etag_matches(r, tag)) {
    struct MHD_Response *resp =
        MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
    char quoted[56];
    api_fmt(quoted, sizeof quoted, "\"%s\"", tag);
    MHD_add_response_header(resp, MHD_HTTP_HEADER_ETAG, quoted);
    MHD_add_response_header(resp, MHD_HTTP_HEADER_VARY, "Accept, Accept-Encoding");
    ret = srv_queue(r, 304, resp);
    goto out;
  }
  if (!csv) {
    int ok;
    struct MHD_Response *resp = result_response(r, id, &res, &ok);
    ret = resp ? srv_queue(r, 200, resp)
               : srv_reply_problem(r, 500, "internal", "Internal error", "cannot read the result");
    goto out;
  }
  int notable;
  struct srv_gzres *g = csvres_get(s, id, &res, &notable);
  if (!g) {
    ret = notable ? srv_reply_problem(r, 406, "no-table", "Not acceptable",
                                      "this result has no table to give as CSV; ask for JSON")
                  : srv_reply_problem(r, 500, "internal", "Internal error",
                                      "cannot read the result");
    goto out;
  }
  struct MHD_Response *resp = gzres_response(r, g, tag, "text/csv; charset=utf-8");
  ret = resp ? srv_queue(r, 200, resp)
             : srv_reply_problem(r, 500, "internal", "Internal error", "cannot read the result");
out:
  store_result_clear(&res);
  return ret;
}

/* ---- parameter sets */

#define MAX_PSET_NAME 128 /* bytes */

json_t *srv_pset_lookup(void *ud, const char *id, struct sim_err *err)
{
  struct srv *s = ud;
  json_t *p = NULL;
  struct sim_err dberr = {0};
  int found = store_pset_get(s->st, id, &p, &dberr);
  if (found == STORE_ERR)
    srv_log(SRV_ERROR, "database error", "{s:s, s:s}", "parameter_set", id, "error", dberr.text);
  if (found != STORE_OK) {
    sim_err_set(err, found == STORE_ERR ? SIM_E_INTERNAL : SIM_E_INVALID, NULL,
                found == STORE_ERR ? "the parameter set store is unavailable"
                          : "no such parameter set \"%.60s\"",
                id);
    return NULL;
  }
  json_t *out = json_pack("{s:O, s:O}", "kind", json_object_get(p, "kind"), "values",
                          json_object_get(p, "values"));
  json_decref(p);
  return out;
}

/* Publishes a stored set: created as RFC 3339, a self link. Steals p. */
static json_t *pset_doc(json_t *p, int read_only)
{
  char t[32], href[200];
  json_int_t ms = json_integer_value(json_object_get(p, "created"));
  if (!read_only) {
    srv_time_format(ms, t);
    json_object_set_new(p, "created", json_string(t));
  }
  json_object_set_new(p, "read_only", json_boolean(read_only));
  api_fmt(href, sizeof href, "/parameter-sets/%s",
           json_string_value(json_object_get(p, "id")));
  json_object_set_new(p, "links", json_pack("[o]", srv_link_new(href, "self", "application/json",
                                                            NULL)));
  return p;
}

/* A preset published as a read-only parameter set, or NULL. */
static json_t *preset_doc(const char *want_id, const char *want_kind, json_t *out_list)
{
  json_t *presets = api_presets();
  json_t *found = NULL;
  const char *kind;
  json_t *byname;
  json_object_foreach(presets, kind, byname)
  {
    if (want_kind && strcmp(kind, want_kind))
      continue;
    const char *name;
    json_t *vals;
    json_object_foreach(byname, name, vals)
    {
      if (want_id && strcmp(name, want_id))
        continue;
      json_t *d = pset_doc(json_pack("{s:s, s:s, s:s, s:O}", "id", name, "kind", kind, "name",
                                     name, "values", vals),
                           1);
      if (out_list)
        json_array_append_new(out_list, d);
      else if (!found)
        found = d;
      else
        json_decref(d);
    }
  }
  json_decref(presets);
  return found;
}

enum MHD_Result srv_h_psets(struct srv_req *r)
{
  const char *kind = srv_query(r, "kind");
  json_t *stored = NULL;
  struct sim_err e = {0};
  if (store_pset_list(r->srv->st, &stored, &e) != STORE_OK)
    return db_problem(r, &e); /* logs the database's message */
  json_t *list = json_array();
  size_t i;
  json_t *p;
  json_array_foreach(stored, i, p)
  {
    if (kind && strcmp(json_string_value(json_object_get(p, "kind")), kind))
      continue;
    json_array_append_new(list, pset_doc(json_incref(p), 0));
  }
  json_decref(stored);
  preset_doc(NULL, kind, list);
  return srv_reply_json(r, 200,
                        json_pack("{s:o, s:[o]}", "parameter_sets", list, "links",
                                  srv_link_new("/parameter-sets", "self", "application/json",
                                           NULL)));
}

static const char *query_opt(void *ud, const char *name)
{
  return srv_query(ud, name);
}

enum MHD_Result srv_h_pset_create(struct srv_req *r)
{
  struct srv *s = r->srv;
  json_t *body = NULL;
  enum MHD_Result ret;
  if (srv_is_type(srv_header(r, MHD_HTTP_HEADER_CONTENT_TYPE), "text/csv")) {
    /* A rig's CSV export: read by the code of `hsusim rig-import` (options from the query:
     * length, force, time, velocity_sign, columns, name, frequency, settle_cycles) into the
     * body {"kind": "rig_data", "name", "values"} that is then stored as any other. */
    json_t *cerr = NULL;
    body = api_rig_import_csv(r->body ? r->body : "", r->body_len, query_opt, r, &cerr);
    if (!body)
      return invalid(r, cerr);
  } else if (parse_body(r, &body, &ret) != 0)
    return ret;
  json_t *errors = json_array();
  const char *key;
  json_t *v;
  const char *kind = NULL, *name = NULL;
  const json_t *values = NULL;
  json_object_foreach(body, key, v)
  {
    if (!strcmp(key, "kind")) {
      if (!(kind = json_string_value(v)))
        add_error(errors, "/kind", "kind must be a string: hsu_unit, vehicle, road or rig_data");
    } else if (!strcmp(key, "name")) {
      name = json_string_value(v);
      if (!name || !*name || json_string_length(v) > MAX_PSET_NAME) {
        add_error(errors, "/name", "name must be a string of 1 to 128 bytes");
        name = NULL;
      }
    } else if (!strcmp(key, "values")) {
      if (!json_is_object(v))
        add_error(errors, "/values", "values must be an object");
      else
        values = v;
    } else {
      char p2[API_PTR_MAX];
      api_ptr_member(p2, sizeof p2, "", key);
      add_error(errors, p2, "unknown member (allowed: kind, name, values)");
    }
  }
  if (!json_object_get(body, "kind"))
    add_error(errors, "/kind", "kind is required: hsu_unit, vehicle, road or rig_data");
  if (!json_object_get(body, "name"))
    add_error(errors, "/name", "name is required");
  if (!json_object_get(body, "values"))
    add_error(errors, "/values", "values is required");
  json_t *resolved = NULL;
  if (json_array_size(errors) == 0) {
    json_t *verr = NULL;
    resolved = api_parameter_set_resolve(kind, values, &s->env, &verr);
    if (!resolved) {
      size_t i;
      json_t *e;
      json_array_foreach(verr, i, e)
      {
        const char *ptr = json_string_value(json_object_get(e, "pointer"));
        /* api.h: pointers are relative to the body's "/values"; the api already writes them
         * with that prefix, so it is added only where missing. */
        if (!ptr || (strncmp(ptr, "/values/", 8) != 0 && strcmp(ptr, "/values") != 0)) {
          char full[256];
          api_fmt(full, sizeof full, "/values%s", ptr ? ptr : "");
          if (json_object_set_new(e, "pointer", json_string(full)) < 0)
            json_object_set_new(e, "pointer", json_string("/values"));
        }
        json_array_append(errors, e);
      }
      if (json_array_size(errors) == 0)
        add_error(errors, "/values", "the values are invalid");
    }
    json_decref(verr);
  }
  if (!resolved) {
    json_decref(body);
    return invalid(r, errors);
  }
  json_decref(errors);
  char id[24] = "ps-";
  srv_rand_hex(id + 3, 16);
  char *vtext = api_dumps(resolved);
  int64_t now = srv_now_ms();
  struct sim_err e = {0};
  int rc = vtext ? store_pset_insert(s->st, id, kind, name, vtext, now, &e)
                 : sim_err_set(&e, SIM_E_NOMEM, NULL, "out of memory");
  free(vtext);
  if (rc != STORE_OK) {
    json_decref(resolved);
    json_decref(body);
    return db_problem(r, &e);
  }
  json_t *doc = pset_doc(json_pack("{s:s, s:s, s:s, s:o, s:I}", "id", id, "kind", kind, "name",
                                   name, "values", resolved, "created", (json_int_t)now),
                         0);
  json_decref(body);
  struct MHD_Response *resp = srv_json_response(doc, "application/json");
  if (!resp)
    return MHD_NO;
  char loc[64];
  api_fmt(loc, sizeof loc, "/parameter-sets/%s", id);
  MHD_add_response_header(resp, MHD_HTTP_HEADER_LOCATION, loc);
  return srv_queue(r, 201, resp);
}

static enum MHD_Result no_such_pset(struct srv_req *r, const char *id)
{
  char detail[200];
  api_fmt(detail, sizeof detail, "there is no parameter set \"%.120s\"", id);
  return srv_reply_problem(r, 404, "no-such-parameter-set", "No such parameter set", detail);
}

enum MHD_Result srv_h_pset(struct srv_req *r)
{
  json_t *p = NULL;
  struct sim_err e = {0};
  int found = store_pset_get(r->srv->st, r->params[0], &p, &e);
  if (found == STORE_OK)
    return srv_reply_json(r, 200, pset_doc(p, 0));
  if (found == STORE_ERR)
    return db_problem(r, &e); /* logs the database's message */
  json_t *pre = preset_doc(r->params[0], NULL, NULL);
  if (pre)
    return srv_reply_json(r, 200, pre);
  return no_such_pset(r, r->params[0]);
}

enum MHD_Result srv_h_pset_delete(struct srv_req *r)
{
  json_t *pre = preset_doc(r->params[0], NULL, NULL);
  if (pre) {
    json_decref(pre);
    return srv_reply_problem(r, 403, "preset-read-only", "Forbidden",
                             "presets are read-only and cannot be deleted");
  }
  struct sim_err e = {0};
  int rc = store_pset_delete(r->srv->st, r->params[0], &e);
  if (rc == STORE_ERR)
    return db_problem(r, &e);
  if (rc == STORE_NOT_FOUND)
    return no_such_pset(r, r->params[0]);
  struct MHD_Response *resp = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
  if (!resp)
    return MHD_NO;
  return srv_queue(r, 204, resp);
}

/* ---- probes and metrics */

enum MHD_Result srv_h_healthz(struct srv_req *r)
{
  return srv_reply_json(r, 200, json_pack("{s:s}", "status", "ok"));
}

enum MHD_Result srv_h_readyz(struct srv_req *r)
{
  struct srv *s = r->srv;
  int db = store_ping(s->st) == STORE_OK;
  int writable = db && store_writable(s->st) == STORE_OK;
  int alive = srv_pool_alive(s), want = srv_pool_size(s);
  int draining = atomic_load(&s->draining);
  if (db && writable && alive == want && !draining)
    return srv_reply_json(r, 200,
                          json_pack("{s:s, s:i, s:i, s:I}", "status", "ready", "workers", alive,
                                    "busy", srv_pool_busy(s), "queued",
                                    (json_int_t)atomic_load(&s->queued)));
  char detail[160];
  api_fmt(detail, sizeof detail, "database %s, %d of %d workers alive%s",
           !db ? "unreachable" : writable ? "reachable" : "reachable but not writable (locked "
           "by another process, full or read-only)", alive, want,
           draining ? ", shutting down" : "");
  return srv_reply_problem(r, 503, "not-ready", "Not ready", detail);
}

enum MHD_Result srv_h_metrics(struct srv_req *r)
{
  size_t n = 0;
  char *cb = srv_callback_metrics(r->srv);
  struct srv_gauges g = {srv_pool_alive(r->srv), srv_pool_busy(r->srv), cb};
  char *text = srv_metrics_render(r->srv, &g, &n);
  free(cb);
  if (!text)
    return srv_reply_problem(r, 500, "internal", "Internal error", "cannot render metrics");
  struct MHD_Response *resp = MHD_create_response_from_buffer_with_free_callback(n, text, free);
  if (!resp) {
    free(text);
    return MHD_NO;
  }
  MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE,
                          "text/plain; version=0.0.4; charset=utf-8");
  return srv_queue(r, 200, resp);
}
