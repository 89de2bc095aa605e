/*
 * api_util.c - small helpers shared by the process files: typed reads of resolved inputs,
 * JSON numbers that never carry NaN, the unit converter, run control, CSV cells.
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

const char *const api_gas_models[] = {"polytropic", "thermal", NULL}; /* enum hsu_gas_model */

int api_unit_to_params(const json_t *u, struct hsu_params *p, struct hsu_err *err)
{
  int bad = 0;
  memset(p, 0, sizeof *p);
  /* every field of the list in hsu_params.h; an optional one (API_OPT: thermal_time_constant,
   * needed by the thermal gas only) only when present; the enum by its name's index */
#define REAL(f, unit, use, lo, lk, hi, hk, def, flags, ...)                                    \
  if (!((flags) & API_OPT) || json_object_get(u, #f))                                          \
    p->f = api_num(u, #f, &bad);
#define INT(f, ...) p->f = (int)api_int(u, #f, &bad);
#define ENUM(f, def, flags, list, ...) p->f = api_enum(u, #f, list, &bad);
  HSU_UNIT_PARAMS(REAL, INT, ENUM)
#undef REAL
#undef INT
#undef ENUM
  const json_t *vs = json_object_get(u, "valves");
  static const char *const dir[2] = {"compression", "rebound"}; /* enum hsu_valve_dir */
  for (int i = 0; i < 2 && vs; i++) {
    const json_t *v = json_object_get(vs, dir[i]);
    if (!v)
      continue;
    p->valves[i].present = 1;
#define VALVE(f, ...) p->valves[i].f = api_num(v, #f, &bad);
    HSU_VALVE_PARAMS(VALVE)
#undef VALVE
  }
  if (bad)
    return hsu_err_set(err, HSU_E_INTERNAL, "", "unit object is not resolved");
  return 0;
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
                     struct hsu_control *hc)
{
  memset(hc, 0, sizeof *hc);
  map->ctl = ctl;
  if (!ctl)
    return;
  hc->cancel = ctl->cancel;
  hc->deadline = ctl->deadline;
  hc->rtol = ctl->rtol;
  hc->atol_scale = ctl->atol_scale;
  hc->tol_factor = ctl->tol_factor;
  hc->integrator = ctl->integrator;
  if (ctl->progress) {
    hc->progress = progress_thunk;
    hc->progress_ud = map;
  }
}

void api_err_prefix(struct hsu_err *err, const char *prefix)
{
  if (err && err->field[0])
    hsu_err_prefix(err, prefix);
}

json_t *api_solver_json(const struct hsu_solver_stats *s)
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

/* The shortest %g form (up to 17 digits) that reads back to the same double: 0.04, not
 * 0.040000000000000001 (API.md's 2026-12-16 revision). */
void api_csv_number(struct api_buf *b, double x)
{
  char t[40];
  for (int prec = 1; prec <= 17; prec++) {
    snprintf(t, sizeof t, "%.*g", prec, x);
    if (prec == 17 || strtod(t, NULL) == x)
      break;
  }
  api_buf_printf(b, "%s", t);
}

void api_csv_value(struct api_buf *b, const json_t *v)
{
  if (json_is_real(v))
    api_csv_number(b, json_real_value(v));
  else if (json_is_integer(v))
    api_buf_printf(b, "%lld", (long long)json_integer_value(v));
  else if (json_is_true(v))
    api_buf_printf(b, "true");
  else if (json_is_false(v))
    api_buf_printf(b, "false");
  else if (json_is_string(v)) {
    /* RFC 4180 quoting */
    const char *s = json_string_value(v);
    if (strpbrk(s, ",\"\n\r")) {
      api_buf_printf(b, "\"");
      for (; *s; s++) {
        if (*s == '"')
          api_buf_printf(b, "\"\"");
        else
          api_buf_printf(b, "%c", *s);
      }
      api_buf_printf(b, "\"");
    } else {
      api_buf_printf(b, "%s", s);
    }
  }
}

/* ---- text cut at code-point boundaries */

/* Length of the valid UTF-8 sequence at s (RFC 3629: no overlong forms, no surrogates, at
 * most U+10FFFF), 0 if s does not start one. */
static size_t utf8_seq(const unsigned char *s)
{
  unsigned char c = s[0];
  if (c < 0x80)
    return 1;
  size_t n;
  unsigned char lo = 0x80, hi = 0xBF; /* range of the second byte */
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0)
      lo = 0xA0; /* overlong */
    else if (c == 0xED)
      hi = 0x9F; /* surrogates */
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0)
      lo = 0x90; /* overlong */
    else if (c == 0xF4)
      hi = 0x8F; /* above U+10FFFF */
  } else {
    return 0;
  }
  if (s[1] < lo || s[1] > hi)
    return 0; /* also stops at the terminating NUL */
  for (size_t i = 2; i < n; i++)
    if (s[i] < 0x80 || s[i] > 0xBF)
      return 0;
  return n;
}

size_t api_utf8_clean(char *s)
{
  if (!s)
    return 0;
  unsigned char *r = (unsigned char *)s, *w = r;
  while (*r) {
    size_t n = utf8_seq(r);
    if (n == 0) {
      r++; /* a byte of a cut character: dropped */
      continue;
    }
    if (w != r)
      memmove(w, r, n);
    w += n;
    r += n;
  }
  *w = '\0';
  return (size_t)(w - (unsigned char *)s);
}

int api_utf8_valid(const char *s)
{
  const unsigned char *p = (const unsigned char *)s;
  while (*p) {
    size_t n = utf8_seq(p);
    if (n == 0)
      return 0;
    p += n;
  }
  return 1;
}

int api_vfmt(char *out, size_t size, const char *fmt, va_list ap)
{
  if (size == 0)
    return 0;
  if (vsnprintf(out, size, fmt, ap) < 0)
    out[0] = '\0';
  return (int)api_utf8_clean(out);
}

int api_fmt(char *out, size_t size, const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  int n = api_vfmt(out, size, fmt, ap);
  va_end(ap);
  return n;
}

const char *api_clip(char *out, size_t size, const char *s)
{
  size_t n = strlen(s ? s : "");
  if (n < size) {
    memcpy(out, s ? s : "", n + 1);
    return out;
  }
  api_fmt(out, size - 3, "%s", s); /* size > 3 (API_CLIP_MAX) */
  strcat(out, "...");
  return out;
}

int api_result_meta_member(const char *key)
{
  static const char *const meta[] = {"series", "solver", "units", "conventions", NULL};
  for (int i = 0; meta[i]; i++)
    if (strcmp(key, meta[i]) == 0)
      return 1;
  return 0;
}
