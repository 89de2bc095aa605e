/*
 * api_util.c - small helpers shared by the process files: typed reads of resolved inputs,
 * JSON numbers that never carry NaN, run control, solver statistics. (Text and CSV cells:
 * api_text.c; the converters to the core: api_convert.c.)
 */
#include "api_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

double api_num(const json_t *o, const char *name, int *bad)
{
  const json_t *v = json_object_get(o, name);
  if (!json_is_number(v)) {
    *bad = 1;
    return 0;
  }
  return json_number_value(v);
}

long long api_int(const json_t *o, const char *name, int *bad)
{
  const json_t *v = json_object_get(o, name);
  if (!json_is_integer(v)) {
    *bad = 1;
    return 0;
  }
  return (long long)json_integer_value(v);
}

int api_bool(const json_t *o, const char *name, int *bad)
{
  const json_t *v = json_object_get(o, name);
  if (!json_is_boolean(v)) {
    *bad = 1;
    return 0;
  }
  return json_is_true(v);
}

const char *api_str(const json_t *o, const char *name, int *bad)
{
  const char *s = json_string_value(json_object_get(o, name));
  if (!s) {
    *bad = 1;
    return "";
  }
  return s;
}

int api_enum(const json_t *o, const char *name, const char *const *names, int *bad)
{
  const char *s = api_str(o, name, bad);
  for (int i = 0; names[i]; i++)
    if (!strcmp(names[i], s))
      return i;
  *bad = 1;
  return -1;
}

double *api_num_array(const json_t *o, const char *name, size_t *n, int *bad)
{
  const json_t *a = json_object_get(o, name);
  *n = 0;
  if (!json_is_array(a) || json_array_size(a) == 0) {
    *bad = 1;
    return NULL;
  }
  size_t m = json_array_size(a);
  double *v = malloc(m * sizeof *v);
  if (!v) {
    *bad = 2;
    return NULL;
  }
  for (size_t i = 0; i < m; i++) {
    const json_t *x = json_array_get(a, i);
    if (!json_is_number(x)) {
      free(v);
      *bad = 1;
      return NULL;
    }
    v[i] = json_number_value(x);
  }
  *n = m;
  return v;
}

json_t *api_real(double v)
{
  return isfinite(v) ? json_real(v) : json_null();
}

json_t *api_real_array(const double *v, size_t n)
{
  json_t *a = json_array();
  for (size_t i = 0; a && i < n; i++)
    if (json_array_append_new(a, api_real(v[i])) < 0) {
      json_decref(a);
      return NULL;
    }
  return a;
}

void api_set(json_t *o, const char *key, json_t *v, int *bad)
{
  if (!v || json_object_set_new(o, key, v) < 0)
    *bad = 1;
}

json_t *api_built(json_t *o, int bad)
{
  if (!bad)
    return o;
  json_decref(o);
  return NULL;
}

json_t *api_result_built(json_t *o, int bad, struct sim_err *err)
{
  if (!bad)
    return o;
  json_decref(o);
  sim_err_set(err, SIM_E_NOMEM, "", "out of memory building the result");
  return NULL;
}

json_t *api_cases_doc(const char *key, const json_t *parts, int warned, json_t *units,
                      json_t *conventions, struct sim_err *err)
{
  json_t *doc = json_object();
  if (!doc) {
    json_decref(units);
    json_decref(conventions);
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    return NULL;
  }
  size_t failed = 0, nwarned = 0, i;
  const json_t *p;
  json_array_foreach(parts, i, p)
  {
    failed += json_object_get(p, "error") != NULL;
    nwarned += json_array_size(json_object_get(p, "warnings")) > 0;
  }
  int bad = 0;
  api_set(doc, key, json_deep_copy(parts), &bad);
  api_set(doc, "failed_cases", json_integer((json_int_t)failed), &bad);
  if (warned)
    api_set(doc, "warned_cases", json_integer((json_int_t)nwarned), &bad);
  api_set(doc, "units", units, &bad);
  api_set(doc, "conventions", conventions, &bad);
  return api_result_built(doc, bad, err);
}

static void progress_thunk(void *ud, double fraction)
{
  const struct api_progress_map *m = ud;
  if (m->ctl && m->ctl->progress) {
    double f = fraction < 0 ? 0 : fraction > 1 ? 1 : fraction;
    m->ctl->progress(m->ctl->progress_ud, m->lo + (m->hi - m->lo) * f);
  }
}

void api_hsu_control(const struct api_control *ctl, struct api_progress_map *map,
                     struct sim_control *hc)
{
  memset(hc, 0, sizeof *hc);
  map->ctl = ctl;
  if (!ctl)
    return;
  *hc = (struct sim_control){.cancel = ctl->cancel,
                             .deadline = ctl->deadline,
                             .rtol = ctl->rtol,
                             .atol_scale = ctl->atol_scale,
                             .tol_factor = ctl->tol_factor,
                             .integrator = ctl->integrator,
                             .progress = ctl->progress ? progress_thunk : NULL,
                             .progress_ud = ctl->progress ? map : NULL};
}

void api_err_prefix(struct sim_err *err, const char *prefix)
{
  if (err && err->field[0])
    sim_err_prefix(err, prefix);
}

json_t *api_solver_json(const struct sim_solver_stats *s)
{
  json_t *o = json_pack("{s:I, s:I, s:I, s:I, s:I, s:I, s:I, s:I}", "steps",
                        (json_int_t)s->steps, "rhs_evaluations", (json_int_t)s->rhs_evaluations,
                        "jacobian_evaluations", (json_int_t)s->jacobian_evaluations,
                        "linear_setups", (json_int_t)s->linear_setups, "error_test_failures",
                        (json_int_t)s->error_test_failures, "nonlinear_iterations",
                        (json_int_t)s->nonlinear_iterations, "nonlinear_failures",
                        (json_int_t)s->nonlinear_failures, "root_evaluations",
                        (json_int_t)s->root_evaluations);
  /* the tolerances used (MODEL 5); a core path that integrates always fills them */
  if (o && s->rtol > 0.0) {
    json_object_set_new(o, "rtol", json_real(s->rtol));
    json_object_set_new(o, "atol_scale", json_real(s->atol_scale));
  }
  if (o && s->method) /* which integrator (ride: "exact" or "cvode") */
    json_object_set_new(o, "method", json_string(s->method));
  return o;
}

int api_result_meta_member(const char *key)
{
  static const char *const meta[] = {"series", "solver", "units", "conventions", NULL};
  for (int i = 0; meta[i]; i++)
    if (strcmp(key, meta[i]) == 0)
      return 1;
  return 0;
}

int api_arrays_end(int bad, double **a, double **b, const char *field, const char *unresolved,
                   struct sim_err *err)
{
  if (!bad)
    return 0;
  free(*a);
  free(*b);
  *a = *b = NULL;
  return sim_err_set(err, bad == 2 ? SIM_E_NOMEM : SIM_E_INTERNAL, field, "%s",
                     bad == 2 ? "out of memory" : unresolved);
}
