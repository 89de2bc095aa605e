/*
 * store_common.c - what every store backend shares (store_impl.h) and the store's plain helpers
 * (store.h): the job states' names, clearing the structs the store fills, a backend's state,
 * the job list's filter as JSON. A leaf: it calls into no backend and not into store_dispatch.c,
 * so the backends and the dispatcher use it without a circle between them.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "api.h"
#include "store_impl.h"

static const char *const status_names[STORE_NSTATUS] = {"accepted", "running", "successful",
                                                        "failed", "dismissed"};

const char *store_status_name(int status)
{
  return status >= 0 && status < STORE_NSTATUS ? status_names[status] : "unknown";
}

int store_status_parse(const char *name)
{
  for (int i = 0; name && i < STORE_NSTATUS; i++)
    if (strcmp(name, status_names[i]) == 0)
      return i;
  return -1;
}

void store_job_clear(struct store_job *job)
{
  if (!job)
    return;
  free(job->message);
  free(job->tags);
  job->message = job->tags = NULL;
}

void store_claim_clear(struct store_claim *c)
{
  if (!c)
    return;
  free(c->inputs);
  c->inputs = NULL;
}

void store_case_claim_clear(struct store_case_claim *c)
{
  if (!c)
    return;
  free(c->inputs);
  c->inputs = NULL;
}

void store_result_clear(struct store_result *r)
{
  if (!r)
    return;
  free(r->gz);
  free(r->problem);
  free(r->fail_message);
  r->gz = NULL;
  r->problem = r->fail_message = NULL;
}

void store_watch_clear(struct store_watch *w)
{
  free(w->success_uri);
  free(w->in_progress_uri);
  free(w->failed_uri);
  memset(w, 0, sizeof *w);
}

void store_delivery_clear(struct store_delivery *d)
{
  free(d->url);
  free(d->body);
  memset(d, 0, sizeof *d);
}

void *store_backend_new(size_t size, const struct store_ops *ops)
{
  struct store *st = calloc(1, size);
  if (st) {
    st->ops = ops;
    st->be = st;
    st->lease_ms = STORE_LEASE_DEFAULT_MS;
  }
  return st;
}

int store_filter_json(const struct store_job_filter *f, char *js[2])
{
  json_t *st = json_array(), *pr = json_array();
  for (int i = 0; i < STORE_NSTATUS; i++)
    if (!f->status_mask || (f->status_mask & (1u << i)))
      json_array_append_new(st, json_string(store_status_name(i)));
  for (int i = 0; i < f->n_process; i++)
    json_array_append_new(pr, json_string(f->process[i]));
  js[0] = json_dumps(st, JSON_COMPACT);
  js[1] = json_dumps(pr, JSON_COMPACT);
  json_decref(st);
  json_decref(pr);
  return js[0] && js[1] ? 0 : -1;
}

/* ---- failures as codes (schema/008_failure_codes.sql) */

int store_fail_split(const char *doc, char **code, char **info)
{
  *code = *info = NULL;
  if (!doc)
    return 0;
  json_t *d = json_loads(doc, JSON_DECODE_ANY, NULL);
  const char *c = json_string_value(json_object_get(d, "error"));
  if (c) {
    *code = strdup(c);
    json_object_del(d, "type");
    json_object_del(d, "title");
    json_object_del(d, "status");
    json_object_del(d, "error");
    *info = api_dumps(d);
  } else { /* not a failure's document (none is written so): kept whole */
    *info = strdup(doc);
  }
  json_decref(d);
  return (c && !*code) || !*info ? -1 : 0;
}

/* The served detail of a job the reaper abandoned: the reason its message gives after
 * "attempts: " (the same statement writes both) and the attempts. */
static json_t *abandoned_doc(const json_t *members, int attempts, const char *message)
{
  char type[80], detail[300];
  api_problem_type(type, sizeof type, "abandoned");
  const char *d = json_string_value(json_object_get(members, "detail"));
  if (!d) { /* written by the reaper: code and attempts only */
    const char *why = message ? strstr(message, "attempts: ") : NULL;
    snprintf(detail, sizeof detail, "%s, %d times (the maximum of attempts)",
             why ? why + 10 : "its worker stopped", attempts);
    d = detail;
  }
  return json_pack("{s:s, s:s, s:i, s:s, s:s}", "type", type, "title", "Job abandoned", "status",
                   500, "error", "abandoned", "detail", d);
}

char *store_fail_doc(const char *code, const char *info, int attempts, const char *message)
{
  if (!code)
    return info ? strdup(info) : NULL;
  json_t *m = info ? json_loads(info, 0, NULL) : NULL;
  json_t *d = !strcmp(code, "abandoned") ? abandoned_doc(m, attempts, message)
                                          : api_problem_of_code(code, m);
  char *text = d ? api_dumps(d) : NULL;
  json_decref(d);
  json_decref(m);
  return text;
}
