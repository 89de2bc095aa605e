/*
 * api_proc.c - the process table and the process-independent entry points of api.h:
 * listing and description (OGC API - Processes), input resolution, parameter sets, presets,
 * execution (unsplit, or by cases: api_execute is built on the case functions so that split
 * and unsplit runs give the same bytes), CSV dispatch and the documentation tables.
 *
 * To add a process (e.g. hsu-validate in api_rig.c): define
 * `const struct api_process api_proc_hsu_validate = {...}` there, declare it in
 * api_internal.h and add &api_proc_hsu_validate to `processes` below, in API.md's order.
 */
#include "api_internal.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const struct api_process *const processes[] = {
    &api_proc_hsu_sine,  &api_proc_hsu_sweep,   &api_proc_hsu_fit,
    &api_proc_ride,      &api_proc_ride_compare, &api_proc_ride_frequency_response,
    &api_proc_ride_modes, &api_proc_hsu_validate, &api_proc_hsu_calibrate,
    &api_proc_ride_limit, &api_proc_study, NULL};

#define API_PROCESS_VERSION "1.0.0"

static const struct api_catalogue catalogue = {api_process_find, api_process_ids, api_execute};

const struct api_process *api_process_find(const char *id)
{
  for (size_t i = 0; id && processes[i]; i++)
    if (strcmp(processes[i]->id, id) == 0)
      return processes[i];
  return NULL;
}

static const char *process_id_list[sizeof processes / sizeof processes[0]];
static pthread_once_t process_ids_once = PTHREAD_ONCE_INIT;

static void process_ids_init(void)
{
  for (size_t i = 0; processes[i]; i++)
    process_id_list[i] = processes[i]->id;
}

const char *const *api_process_ids(void)
{
  pthread_once(&process_ids_once, process_ids_init); /* thread-safe first fill */
  return process_id_list;
}

int api_process_known(const char *id)
{
  return api_process_find(id) != NULL;
}

static json_t *summary(const struct api_process *p)
{
  return json_pack("{s:s, s:s, s:s, s:s, s:[s,s,s], s:[s], s:[]}", "id", p->id, "title",
                   p->title, "description", p->description, "version", API_PROCESS_VERSION,
                   "jobControlOptions", "sync-execute", "async-execute", "dismiss",
                   "outputTransmission", "value", "links");
}

json_t *api_process_list(void)
{
  json_t *a = json_array();
  for (size_t i = 0; a && processes[i]; i++)
    json_array_append_new(a, summary(processes[i]));
  return a;
}

json_t *api_process_description(const char *id)
{
  const struct api_process *p = api_process_find(id);
  if (!p)
    return NULL;
  json_t *d = summary(p);
  json_t *inputs = json_object();
  /* each input's schema as the inputs object's schema has it */
  json_t *whole = api_schema_object(p->inputs, API_SCHEMA_OGC);
  for (const struct api_field *f = p->inputs->fields; f && f->name; f++) {
    json_t *schema = json_incref(json_object_get(json_object_get(whole, "properties"), f->name));
    char desc[400];
    if (f->type == API_F_OBJECT || f->type == API_F_OBJECT_ARRAY)
      api_fmt(desc, sizeof desc, "%s", f->desc);
    else if (f->unit && strcmp(f->unit, "-") != 0)
      api_fmt(desc, sizeof desc, "%s Unit: %s.", f->desc, f->unit);
    else
      api_fmt(desc, sizeof desc, "%s", f->desc);
    int required = (f->flags & API_REQ) && !f->def;
    json_object_set_new(inputs, f->name,
                        json_pack("{s:s, s:s, s:o, s:i, s:i}", "title", f->name, "description",
                                  desc, "schema", schema ? schema : json_object(), "minOccurs",
                                  required, "maxOccurs", 1));
  }
  json_decref(whole);
  json_object_set_new(d, "inputs", inputs);
  json_object_set_new(
      d, "outputs",
      json_pack("{s:{s:s, s:s, s:{s:s, s:s}}}", "result", "title", "result", "description",
                p->outputs_description, "schema", "type", "object", "contentMediaType",
                "application/json"));
  return d;
}

json_t *api_input_schema(const char *process, int dialect)
{
  const struct api_process *p = api_process_find(process);
  if (!p)
    return NULL;
  json_t *s = api_schema_object(p->inputs, dialect);
  if (s && dialect == API_SCHEMA_2020_12) {
    /* "$schema" first: rebuild the object in that order */
    json_t *t = json_pack("{s:s}", "$schema", "https://json-schema.org/draft/2020-12/schema");
    json_object_update(t, s);
    json_decref(s);
    s = t;
  }
  return s;
}

/* The end of a resolution: r when no error was found; else NULL, r freed and the errors
 * handed to *errors (or freed), an out-of-memory error named at ptr (what: "inputs") when
 * there is none. */
static json_t *resolve_end(struct api_ctx *ctx, json_t *r, const char *ptr, const char *what,
                           json_t **errors)
{
  json_t *errs = ctx->errors;
  if (api_ctx_nerr(ctx) == 0 && r) {
    json_decref(errs);
    return r;
  }
  json_decref(r);
  if (json_array_size(errs) == 0)
    api_ctx_error(ctx, ptr, "out of memory while resolving the %s", what);
  if (errors)
    *errors = errs;
  else
    json_decref(errs);
  return NULL;
}

/* ---- inputs */

json_t *api_inputs_resolve(const char *process, const json_t *inputs, const struct api_env *env,
                           json_t **errors)
{
  json_t *errs = json_array();
  json_t *r = NULL;
  const struct api_process *p = api_process_find(process);
  if (errors)
    *errors = NULL;
  if (!errs)
    return NULL;
  struct api_ctx ctx = {.env = env, .errors = errs, .depth = 0, .catalogue = &catalogue};
  if (!p) {
    api_ctx_error(&ctx, "/process", "unknown process \"%s\"", process ? process : "(none)");
  } else if (inputs && !json_is_object(inputs)) {
    api_ctx_error(&ctx, "/inputs", "inputs must be an object");
  } else {
    json_t *empty = inputs ? NULL : json_object();
    r = api_resolve_object(p->inputs, inputs ? inputs : empty, NULL, "/inputs", &ctx);
    json_decref(empty);
  }
  return resolve_end(&ctx, r, "/inputs", "inputs", errors);
}

json_t *api_parameter_set_resolve(const char *kind, const json_t *values,
                                  const struct api_env *env, json_t **errors)
{
  json_t *errs = json_array();
  json_t *r = NULL;
  if (errors)
    *errors = NULL;
  if (!errs)
    return NULL;
  struct api_ctx ctx = {.env = env, .errors = errs, .depth = 0, .catalogue = &catalogue};
  const struct api_kind *k = api_kind_table;
  while (k->kind && (!kind || strcmp(k->kind, kind) != 0))
    k++;
  if (!k->kind) {
    char list[200] = "";
    for (const struct api_kind *q = api_kind_table; q->kind; q++)
      api_list_add(list, sizeof list, q->kind, "\"");
    api_ctx_error(&ctx, "/kind", "unknown parameter-set kind \"%s\" (one of %s)",
                  kind ? kind : "(none)", list);
  } else if (!json_is_object(values)) {
    api_ctx_error(&ctx, "/values", "values must be an object");
  } else {
    r = api_resolve_object(k->obj, values, NULL, "/values", &ctx);
  }
  return resolve_end(&ctx, r, "/values", "values", errors);
}

json_t *api_presets(void)
{
  json_t *out = json_object();
  if (!out)
    return NULL;
  for (const struct api_kind *k = api_kind_table; k->kind; k++)
    json_object_set_new(out, k->kind, json_object());
  for (const struct api_preset *p = api_preset_table; p->kind; p++) {
    json_t *doc = json_pack("{s:s}", "preset", p->name);
    const struct api_kind *k = api_kind_table;
    while (k->kind && strcmp(k->kind, p->kind) != 0)
      k++;
    if (!k->kind) {
      json_decref(doc);
      continue;
    }
    json_t *errs = json_array();
    struct api_ctx ctx = {.env = NULL, .errors = errs, .depth = 0};
    json_t *r = api_resolve_object(k->obj, doc, NULL, "", &ctx);
    json_decref(doc);
    json_decref(errs);
    if (!r) {
      json_decref(out);
      return NULL; /* a preset that does not resolve is a bug the tests catch */
    }
    json_object_set_new(json_object_get(out, p->kind), p->name, r);
  }
  return out;
}

/* ---- execution */

struct case_progress {
  const struct api_control *outer;
  double lo, hi;
};

static void case_progress_cb(void *ud, double percent)
{
  const struct case_progress *c = ud;
  c->outer->progress(c->outer->progress_ud, c->lo + (c->hi - c->lo) * percent / 100.0);
}

/* ctl with its progress mapped onto cp's span (sub holds the copy), or ctl itself when it
 * reports no progress. */
static const struct api_control *span_control(const struct api_control *ctl,
                                              struct case_progress *cp, struct api_control *sub)
{
  if (!ctl || !ctl->progress)
    return ctl;
  *sub = *ctl;
  sub->progress = case_progress_cb;
  sub->progress_ud = cp;
  return sub;
}

/* 1 if the process integrates (takes API_SOLVER_FIELDS): its results report the tolerances. */
static int integrates(const struct api_process *p)
{
  return api_field_find(p->inputs->fields, "solver") != NULL;
}

/* One unsplit run with the inputs' tolerances (tight: the accuracy check's). */
static json_t *run_once(const struct api_process *p, const json_t *resolved,
                        const struct api_control *ctl, int tight, struct sim_err *err)
{
  struct api_control c;
  api_solver_control(resolved, ctl, tight, &c);
  json_t *doc = p->run(resolved, &c, err);
  if (doc && integrates(p) && api_result_solver(doc) < 0) {
    json_decref(doc);
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    return NULL;
  }
  return doc;
}

json_t *api_execute(const char *process, const json_t *resolved, const struct api_control *ctl,
                    struct sim_err *err)
{
  const struct api_process *p = api_process_find(process);
  if (!p) {
    sim_err_set(err, SIM_E_INVALID, "/process", "unknown process \"%s\"",
                process ? process : "(none)");
    return NULL;
  }
  if (!json_is_object(resolved)) {
    sim_err_set(err, SIM_E_INVALID, "/inputs", "inputs must be a resolved object");
    return NULL;
  }
  if (p->run) {
    if (!api_accuracy_requested(resolved))
      return run_once(p, resolved, ctl, 0, err);
    /* the accuracy check: the same job 100x tighter, progress 0-50 % and 50-100 % */
    json_t *doc = NULL, *tight = NULL;
    for (int k = 0; k < 2; k++) {
      struct case_progress cp = {ctl, 50.0 * k, 50.0 * (k + 1)};
      struct api_control sub = {0};
      json_t *d = run_once(p, resolved, span_control(ctl, &cp, &sub), k, err);
      if (!d) {
        json_decref(doc);
        return NULL;
      }
      *(k ? &tight : &doc) = d;
    }
    int bad = api_result_accuracy(doc, tight) < 0;
    json_decref(tight);
    if (bad) {
      json_decref(doc);
      sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
      return NULL;
    }
    return doc;
  }
  size_t n = api_case_count(process, resolved);
  json_t *parts = json_array();
  if (!parts) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    return NULL;
  }
  for (size_t i = 0; i < n; i++) {
    struct case_progress cp = {ctl, 100.0 * (double)i / (double)n,
                               100.0 * (double)(i + 1) / (double)n};
    struct api_control sub = {0};
    json_t *part = api_execute_case(process, resolved, i, span_control(ctl, &cp, &sub), err);
    if (!part || json_array_append_new(parts, part) < 0) {
      if (part)
        sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
      json_decref(parts);
      return NULL;
    }
  }
  return api_merge_cases(process, resolved, parts, err);
}

/* With accuracy_check a case-split process has twice its cases: 0..n-1 at the job's
 * tolerances, n..2n-1 the same cases 100x tighter. */
size_t api_case_count(const char *process, const json_t *resolved)
{
  const struct api_process *p = api_process_find(process);
  if (!p || !p->case_count || !json_is_object(resolved))
    return 0;
  size_t n = p->case_count(resolved);
  return api_accuracy_requested(resolved) ? 2 * n : n;
}

json_t *api_execute_case(const char *process, const json_t *resolved, size_t i,
                         const struct api_control *ctl, struct sim_err *err)
{
  const struct api_process *p = api_process_find(process);
  if (!p || !p->run_case || !json_is_object(resolved)) {
    sim_err_set(err, SIM_E_INVALID, "/process", "process \"%s\" is not made of cases",
                process ? process : "(none)");
    return NULL;
  }
  size_t n = p->case_count(resolved);
  size_t nc = api_case_count(process, resolved);
  if (i >= nc) {
    sim_err_set(err, SIM_E_INVALID, "", "case %zu out of range (%zu cases)", i, nc);
    return NULL;
  }
  struct api_control c;
  api_solver_control(resolved, ctl, i >= n, &c);
  c.catalogue = &catalogue;
  return p->run_case(resolved, i >= n ? i - n : i, &c, err);
}

json_t *api_merge_cases(const char *process, const json_t *resolved, json_t *parts,
                        struct sim_err *err)
{
  const struct api_process *p = api_process_find(process);
  json_t *r = NULL, *tight_parts = NULL;
  if (!p || !p->merge || !json_is_object(resolved)) {
    sim_err_set(err, SIM_E_INVALID, "/process", "process \"%s\" is not made of cases",
                process ? process : "(none)");
  } else if (!json_is_array(parts) ||
             json_array_size(parts) != api_case_count(process, resolved)) {
    sim_err_set(err, SIM_E_INVALID, "", "merge needs one partial result per case (%zu)",
                api_case_count(process, resolved));
  } else if (!api_accuracy_requested(resolved)) {
    r = p->merge(resolved, parts, err);
    if (r && integrates(p) && api_result_solver(r) < 0) {
      json_decref(r);
      r = NULL;
      sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    }
  } else {
    size_t n = p->case_count(resolved);
    json_t *own = json_array();
    tight_parts = json_array();
    for (size_t i = 0; own && tight_parts && i < 2 * n; i++)
      json_array_append(i < n ? own : tight_parts, json_array_get(parts, i));
    json_t *tight = NULL;
    if (own && tight_parts && json_array_size(tight_parts) == n) {
      r = p->merge(resolved, own, err);
      tight = r ? p->merge(resolved, tight_parts, err) : NULL;
    } else {
      sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    }
    if (r && (!tight || api_result_accuracy(r, tight) < 0)) {
      json_decref(r);
      r = NULL;
      if (tight)
        sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    }
    json_decref(tight);
    json_decref(own);
  }
  json_decref(tight_parts);
  json_decref(parts);
  return r;
}

json_t *api_case_job(const char *process, const json_t *resolved, size_t i,
                     struct sim_err *err)
{
  const struct api_process *p = api_process_find(process);
  if (!p || !p->case_job || !json_is_object(resolved)) {
    sim_err_set(err, SIM_E_INVALID, "/process", "the cases of process \"%s\" are not jobs",
                process ? process : "(none)");
    return NULL;
  }
  return p->case_job(resolved, i, &catalogue, err);
}

char *api_result_to_csv(const char *process, const json_t *result, size_t *len)
{
  const struct api_process *p = api_process_find(process);
  if (len)
    *len = 0;
  if (!p || !p->csv || !result)
    return NULL;
  struct api_buf b = {0};
  if (p->csv(result, &b) < 0 || b.failed || !b.p) {
    free(b.p);
    return NULL;
  }
  if (len)
    *len = b.len;
  return b.p;
}

/* ---- documentation */

static int shared_object(const struct api_object *o)
{
  static const struct api_object *const shared[] = {&api_obj_unit, &api_obj_excitation,
                                                    &api_obj_vehicle, &api_obj_suspension,
                                                    &api_obj_road, &api_obj_compare_vehicle,
                                                    &api_obj_solver};
  for (size_t i = 0; i < sizeof shared / sizeof shared[0]; i++)
    if (shared[i] == o)
      return 1;
  return 0;
}

char *api_fields_markdown_all(void)
{
  struct api_buf b = {0};
  api_buf_printf(&b, "### Parameter objects\n\n");
  api_fields_markdown(&api_obj_unit, &b);
  api_fields_markdown(&api_obj_excitation, &b);
  api_fields_markdown(&api_obj_vehicle, &b);
  api_fields_markdown(&api_obj_suspension, &b);
  api_fields_markdown(&api_obj_road, &b);
  api_fields_markdown(&api_obj_solver, &b);
  api_buf_printf(&b, "### Process inputs\n\n");
  for (size_t i = 0; processes[i]; i++) {
    const struct api_process *p = processes[i];
    api_buf_printf(&b, "#### process `%s`\n\n%s\n\n", p->id, p->description);
    struct api_object copy = *p->inputs;
    copy.name = p->id;
    copy.desc = p->title;
    api_buf_printf(&b, "| field | type | unit | default | limits | description |\n");
    /* the table itself (api_fields_markdown prints a heading; print the rows only) */
    struct api_buf t = {0};
    api_fields_markdown(&copy, &t);
    if (t.p) {
      const char *rows = strstr(t.p, "|---");
      if (rows)
        api_buf_printf(&b, "%s", rows);
    }
    free(t.p);
    for (const struct api_field *f = p->inputs->fields; f->name; f++)
      if ((f->type == API_F_OBJECT || f->type == API_F_OBJECT_ARRAY) && !shared_object(f->obj))
        api_fields_markdown(f->obj, &b);
  }
  if (b.failed) {
    free(b.p);
    return NULL;
  }
  return b.p;
}
