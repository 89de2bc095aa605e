/*
 * api_rig.c - rig records in the API: the rig_data object (inline `data`, `records`, stored
 * parameter sets of kind rig_data), the processes hsu-validate and hsu-calibrate (inputs,
 * conversion to the core of core/hsu_calib.h, result documents, CSV tables).
 *
 * Units and signs (docs/parts/rig.md): a record's arrays are in `data_units` (length m|mm,
 * force N|kN, time s|ms; velocity in length/time) and `velocity_sign` (`compression`: the
 * rig's positive displacement, velocity and force are this project's, MODEL 1.1; `rebound`:
 * the rig counts displacement and velocity positive in extension and force positive in
 * tension, as the paper's MTS rig does, so z, velocity and force all change sign):
 *   t = k_t t_rig,  z = s k_l z_rig,  F = s k_F F_rig,  v = s (k_l/k_t) v_rig,
 *   k_l in {1, 1/1000}, k_F in {1, 1000}, k_t in {1, 1/1000}, s = +1 (compression) | -1
 *   (rebound); the 1/1000 as a division (correctly rounded), never as a product with 1e-3.
 * A record without its own data_units / velocity_sign takes the process's; a stored rig_data
 * set without them is SI and compression. After conversion the record carries
 * data_units {m, N, s} and velocity_sign "compression", so resolution is idempotent; frequency
 * is always in Hz. The converted record must pass hsu_record_check (length, finite, increasing
 * time, no gaps, moving z, 2 whole cycles); a given velocity column must agree in sign with
 * dz/dt of z (correlation > 0), which catches a file whose columns use mixed conventions.
 */
#include "api_rig.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hsu_calib.h"

/* ---- tables */

static const char *const length_units[] = {"m", "mm", NULL};
static const char *const force_units[] = {"N", "kN", NULL};
static const char *const time_units[] = {"s", "ms", NULL};
static const char *const sign_values[] = {"compression", "rebound", NULL};
static const char *const weighting_values[] = {"force", "range", NULL};

static const struct api_field units_fields[] = {
    {.name = "length", .type = API_F_ENUM, .desc = "Unit of z (and of velocity's numerator).",
     .def = "\"m\"", .enums = length_units},
    {.name = "force", .type = API_F_ENUM, .desc = "Unit of force.", .def = "\"N\"",
     .enums = force_units},
    {.name = "time", .type = API_F_ENUM, .desc = "Unit of t (and of velocity's denominator).",
     .def = "\"s\"", .enums = time_units},
    {.name = NULL}};

static const struct api_object units_obj = {
    .name = "data_units",
    .desc = "Units of a rig record's arrays as the rig's data system wrote them.",
    .fields = units_fields,
};

#define RIG_COMMON_FIELDS                                                                     \
  {.name = "name", .type = API_F_STRING, .desc = "Record name (for the result).",            \
   .flags = API_OPT, .min_items = 1, .max_items = 200},                                       \
      {.name = "t", .type = API_F_ARRAY, .unit = "s (data_units.time)",                       \
       .desc = "Sample times, strictly increasing (non-uniform steps allowed, no gaps).",      \
       .flags = API_REQ, .min = -1e12, .max = 1e12, .min_items = 1,                           \
       .max_items = API_MAX_HSU_RECORD},                                                      \
      {.name = "z", .type = API_F_ARRAY, .unit = "m (data_units.length)",                     \
       .desc = "Measured rod displacement, in the sign convention of velocity_sign.",         \
       .flags = API_REQ, .min = -1e9, .max = 1e9, .min_items = 1,                             \
       .max_items = API_MAX_HSU_RECORD},                                                      \
      {.name = "force", .type = API_F_ARRAY, .unit = "N (data_units.force)",                  \
       .desc = "Measured rod force, in the sign convention of velocity_sign.",                \
       .flags = API_REQ, .min = -1e12, .max = 1e12, .min_items = 1,                           \
       .max_items = API_MAX_HSU_RECORD},                                                      \
      {.name = "velocity", .type = API_F_ARRAY, .unit = "m/s (data_units)",                   \
       .desc = "Measured rod velocity (optional; checked against dz/dt, not used to drive).", \
       .flags = API_OPT, .min = -1e12, .max = 1e12, .min_items = 1,                           \
       .max_items = API_MAX_HSU_RECORD},                                                      \
      {.name = "frequency", .type = API_F_NUMBER, .unit = "Hz",                               \
       .desc = "Excitation frequency: cycles of 1/frequency from t[0] (absent: cycles between " \
               "upward crossings of z through its mid-range).",                               \
       .flags = API_OPT | API_MINX, .min = 0, .max = 1e4},                                    \
  {                                                                                           \
    .name = "settle_cycles", .type = API_F_INTEGER, .unit = "-",                              \
    .desc = "Whole cycles at the start not analysed (the model starts from rest).",           \
    .def = "1", .min = 0, .max = 100000                                                       \
  }

static void rig_record_check(json_t *r, const char *ptr, struct api_ctx *ctx);
static void rig_data_check(json_t *r, const char *ptr, struct api_ctx *ctx);

static const struct api_field record_fields[] = {
    RIG_COMMON_FIELDS,
    {.name = "data_units", .type = API_F_OBJECT, .obj = &units_obj, .flags = API_OPT,
     .desc = "Units of this record's arrays (absent: the process's data_units)."},
    {.name = "velocity_sign", .type = API_F_ENUM, .flags = API_OPT, .enums = sign_values,
     .desc = "Which stroke this record counts positive (absent: the process's velocity_sign)."},
    {.name = NULL}};

static const struct api_field rig_data_fields[] = {
    RIG_COMMON_FIELDS,
    {.name = "data_units", .type = API_F_OBJECT, .obj = &units_obj, .def = "{}",
     .desc = "Units of the arrays."},
    {.name = "velocity_sign", .type = API_F_ENUM, .def = "\"compression\"", .enums = sign_values,
     .desc = "Which stroke the rig counts positive: compression (this project's signs) or "
             "rebound (the paper's rig: z, velocity and force all change sign)."},
    {.name = NULL}};

/* Inside hsu-validate / hsu-calibrate (units may come from the process). */
static const struct api_object rig_record_obj = {
    .name = "rig record",
    .kind = "rig_data",
    .desc = "A measured rig record: t, z, force (optionally velocity), inline or from a stored "
            "parameter set of kind rig_data.",
    .fields = record_fields,
    .check = rig_record_check,
};

const struct api_object api_obj_rig_data = {
    .name = "rig_data",
    .kind = "rig_data",
    .desc = "A measured rig record, stored in SI units and this project's signs.",
    .fields = rig_data_fields,
    .check = rig_data_check,
};

/* ---- conversion of a record to SI and project signs */

static void ptr_cat(char *out, size_t size, const char *ptr, const char *suffix)
{
  api_fmt(out, size, "%s%s", ptr, suffix);
}

/* Scale of a unit to SI as a ratio num/den (mm: 1/1000, kN: 1000/1, ms: 1/1000): dividing by
 * 1000 is correctly rounded, multiplying by the inexact 1e-3 is not, so a value written as
 * x*1000 by a rig comes back as x far more often. */
static void unit_ratio(const json_t *units, const char *key, double *num, double *den)
{
  const char *u = json_string_value(json_object_get(units, key));
  *num = 1.0;
  *den = 1.0;
  if (u && (strcmp(u, "mm") == 0 || strcmp(u, "ms") == 0))
    *den = 1000.0;
  else if (u && strcmp(u, "kN") == 0)
    *num = 1000.0;
}

/* Rebuilds r in the field order of `fields` (stamped members are appended otherwise). */
static void reorder(json_t *r, const struct api_field *fields)
{
  json_t *copy = json_copy(r);
  if (!copy)
    return;
  json_object_clear(r);
  for (const struct api_field *f = fields; f->name; f++) {
    json_t *v = json_object_get(copy, f->name);
    if (v)
      json_object_set(r, f->name, v);
  }
  json_decref(copy);
}

/* Converts record r (resolved, arrays validated) with units / sign, stamps it canonical and
 * checks it as a core record. Errors go under ptr. */
static void rig_finish(json_t *r, const json_t *units, const char *sign, const char *ptr,
                       const struct api_field *fields, struct api_ctx *ctx)
{
  char p[200];
  static const char *const arrays[] = {"t", "z", "force", "velocity"};
  size_t n = json_array_size(json_object_get(r, "t"));
  for (int a = 1; a < 4; a++) {
    const json_t *v = json_object_get(r, arrays[a]);
    if (v && json_array_size(v) != n) {
      ptr_cat(p, sizeof p, ptr, a == 1 ? "/z" : a == 2 ? "/force" : "/velocity");
      api_ctx_error(ctx, p, "%s has %zu values but t has %zu: one value per sample", arrays[a],
                    json_array_size(v), n);
      return;
    }
  }
  double ln, ld, fn, fd, tn, td;
  unit_ratio(units, "length", &ln, &ld);
  unit_ratio(units, "force", &fn, &fd);
  unit_ratio(units, "time", &tn, &td);
  double s = sign && strcmp(sign, "rebound") == 0 ? -1.0 : 1.0;
  /* value_SI = (sign * num * value) / den; velocity: length / time */
  double kn[4] = {tn, s * fn, 0, 0}, kd[4] = {td, 1.0, 0, 0};
  kn[1] = s * ln;
  kd[1] = ld;
  kn[2] = s * fn;
  kd[2] = fd;
  kn[3] = s * ln * td;
  kd[3] = ld * tn;
  double *buf[4] = {NULL, NULL, NULL, NULL};
  int nomem = 0;
  for (int a = 0; a < 4; a++) {
    const json_t *v = json_object_get(r, arrays[a]);
    if (!v)
      continue;
    buf[a] = malloc((n ? n : 1) * sizeof(double));
    if (!buf[a]) {
      nomem = 1;
      break;
    }
    for (size_t i = 0; i < n; i++)
      buf[a][i] = kn[a] * json_number_value(json_array_get(v, i)) / kd[a];
  }
  if (nomem) {
    api_ctx_error(ctx, ptr, "out of memory converting the record");
    goto cleanup;
  }
  /* the converted record must be a usable core record */
  struct hsu_record rec = {buf[0], buf[1], buf[2], n, 0.0, 1};
  const json_t *fq = json_object_get(r, "frequency");
  rec.frequency = fq ? json_number_value(fq) : 0.0;
  rec.settle_cycles = (int)json_integer_value(json_object_get(r, "settle_cycles"));
  struct sim_err e = {0};
  if (hsu_record_check(&rec, &e)) {
    ptr_cat(p, sizeof p, ptr, e.field);
    api_ctx_error(ctx, p, "%s", e.text);
    goto cleanup;
  }
  if (buf[3]) {
    /* sign agreement of the velocity column with dz/dt (central differences) */
    double sxy = 0, sxx = 0, syy = 0;
    for (size_t i = 1; i + 1 < n; i++) {
      double d = (buf[1][i + 1] - buf[1][i - 1]) / (buf[0][i + 1] - buf[0][i - 1]);
      sxy += d * buf[3][i];
      sxx += d * d;
      syy += buf[3][i] * buf[3][i];
    }
    double c = sxx > 0 && syy > 0 ? sxy / sqrt(sxx * syy) : 0.0;
    if (!(c > 0)) {
      ptr_cat(p, sizeof p, ptr, "/velocity");
      api_ctx_error(ctx, p,
                    "velocity does not agree in sign with dz/dt of z (correlation %.3f): z, "
                    "velocity and force must share one sign convention (velocity_sign)",
                    c);
      goto cleanup;
    }
  }
  for (int a = 0; a < 4; a++)
    if (buf[a])
      json_object_set_new(r, arrays[a], api_real_array(buf[a], n));
  json_object_set_new(r, "data_units", json_pack("{s:s, s:s, s:s}", "length", "m", "force", "N",
                                                 "time", "s"));
  json_object_set_new(r, "velocity_sign", json_string("compression"));
  reorder(r, fields);
cleanup:
  for (int a = 0; a < 4; a++)
    free(buf[a]);
}

static void rig_record_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  const json_t *u = json_object_get(r, "data_units");
  const json_t *sg = json_object_get(r, "velocity_sign");
  if (!u && !sg)
    return; /* the process converts it with its own data_units / velocity_sign */
  json_t *units = u ? json_incref((json_t *)u)
                    : json_pack("{s:s, s:s, s:s}", "length", "m", "force", "N", "time", "s");
  rig_finish(r, units, sg ? json_string_value(sg) : "compression", ptr, record_fields, ctx);
  json_decref(units);
}

static void rig_data_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  json_t *units = json_incref(json_object_get(r, "data_units"));
  rig_finish(r, units, json_string_value(json_object_get(r, "velocity_sign")), ptr,
             rig_data_fields, ctx);
  json_decref(units);
}

/* Process level: converts `data` and every record still without units with the process's
 * data_units / velocity_sign, then stamps the process's as SI / compression. */
static void process_records_check(json_t *r, const char *ptr, struct api_ctx *ctx,
                                  int records_required)
{
  char p[200];
  json_t *data = json_object_get(r, "data");
  json_t *records = json_object_get(r, "records");
  if (data && records) {
    ptr_cat(p, sizeof p, ptr, "/data");
    api_ctx_error(ctx, p, "give either data or records, not both");
    return;
  }
  if (!data && !records) {
    ptr_cat(p, sizeof p, ptr, records_required ? "/records" : "/data");
    api_ctx_error(ctx, p, "a rig record is required: data {t, z, force} or records [...]");
    return;
  }
  const json_t *units = json_object_get(r, "data_units");
  const char *sign = json_string_value(json_object_get(r, "velocity_sign"));
  if (data && !json_object_get(data, "data_units")) {
    ptr_cat(p, sizeof p, ptr, "/data");
    rig_finish(data, units, sign, p, record_fields, ctx);
  }
  size_t i;
  json_t *rec;
  json_array_foreach(records, i, rec)
  {
    if (json_object_get(rec, "data_units"))
      continue;
    api_fmt(p, sizeof p, "%s/records/%zu", ptr, i);
    rig_finish(rec, units, sign, p, record_fields, ctx);
  }
  json_object_set_new(r, "data_units", json_pack("{s:s, s:s, s:s}", "length", "m", "force", "N",
                                                 "time", "s"));
  json_object_set_new(r, "velocity_sign", json_string("compression"));
}

/* ---- records to the core */

struct core_records {
  size_t n;
  struct hsu_record *r;
  double **bufs; /* 3 per record */
  const json_t **src; /* the resolved record objects (borrowed) */
  int from_data;      /* 1: the inputs had `data` (errors under /inputs/data) */
};

static void core_records_free(struct core_records *c)
{
  for (size_t i = 0; c->bufs && i < 3 * c->n; i++)
    free(c->bufs[i]);
  free(c->bufs);
  free(c->r);
  free(c->src);
  memset(c, 0, sizeof *c);
}

static int core_records(const json_t *in, struct core_records *c, struct sim_err *err)
{
  memset(c, 0, sizeof *c);
  const json_t *data = json_object_get(in, "data");
  const json_t *records = json_object_get(in, "records");
  size_t n = data ? 1 : json_array_size(records);
  c->from_data = data != NULL;
  if (n == 0)
    return sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved (no records)");
  c->r = calloc(n, sizeof *c->r);
  c->bufs = calloc(3 * n, sizeof *c->bufs);
  c->src = calloc(n, sizeof *c->src);
  if (!c->r || !c->bufs || !c->src) {
    core_records_free(c);
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the records");
  }
  c->n = n;
  for (size_t k = 0; k < n; k++) {
    const json_t *o = data ? data : json_array_get(records, k);
    int bad = 0;
    size_t nt = 0, nz = 0, nf = 0;
    c->src[k] = o;
    c->bufs[3 * k] = api_num_array(o, "t", &nt, &bad);
    c->bufs[3 * k + 1] = api_num_array(o, "z", &nz, &bad);
    c->bufs[3 * k + 2] = api_num_array(o, "force", &nf, &bad);
    if (bad || nt != nz || nt != nf) {
      int code = bad == 2 ? SIM_E_NOMEM : SIM_E_INTERNAL;
      core_records_free(c);
      return sim_err_set(err, code, "/inputs", "record %zu is not resolved", k);
    }
    const json_t *fq = json_object_get(o, "frequency");
    c->r[k] = (struct hsu_record){c->bufs[3 * k], c->bufs[3 * k + 1], c->bufs[3 * k + 2], nt,
                                  fq ? json_number_value(fq) : 0.0,
                                  (int)json_integer_value(json_object_get(o, "settle_cycles"))};
  }
  return 0;
}

/* A core error naming "/k/..." (record k) becomes "/inputs/records/k/..." or
 * "/inputs/data/...". */
static void record_err_field(struct sim_err *err, const struct core_records *c)
{
  if (!err || err->field[0] != '/')
    return;
  char tmp[sizeof err->field];
  if (c->from_data) {
    const char *rest = strchr(err->field + 1, '/');
    api_fmt(tmp, sizeof tmp, "/inputs/data%.80s", rest ? rest : "");
  } else if (strncmp(err->field, "/records", 8) == 0) {
    api_fmt(tmp, sizeof tmp, "/inputs%.88s", err->field);
  } else {
    api_fmt(tmp, sizeof tmp, "/inputs/records%.80s", err->field);
  }
  memcpy(err->field, tmp, sizeof tmp);
}

/* ---- result pieces */

static json_t *metrics_json(const struct hsu_metrics *m)
{
  json_t *o = json_object();
  int bad = !o;
  if (bad)
    return NULL;
  api_set(o, "rms_error", api_real(m->rms_error), &bad);
  api_set(o, "nrmse", api_real(m->nrmse), &bad);
  api_set(o, "r2", api_real(m->r2), &bad);
  api_set(o, "mean_error", api_real(m->mean_error), &bad);
  api_set(o, "max_abs_error", api_real(m->max_abs_error), &bad);
  api_set(o, "force_range", api_real(m->force_range), &bad);
  api_set(o, "compression_force_max_error", api_real(m->compression_force_max_error), &bad);
  api_set(o, "compression_force_max_measured", api_real(m->compression_force_max_measured),
          &bad);
  api_set(o, "compression_force_max_model", api_real(m->compression_force_max_model), &bad);
  api_set(o, "rebound_force_min_error", api_real(m->rebound_force_min_error), &bad);
  api_set(o, "rebound_force_min_measured", api_real(m->rebound_force_min_measured), &bad);
  api_set(o, "rebound_force_min_model", api_real(m->rebound_force_min_model), &bad);
  api_set(o, "dissipated_energy_error", api_real(m->dissipated_energy_error), &bad);
  api_set(o, "dissipated_energy_relative_error", api_real(m->dissipated_energy_relative_error),
          &bad);
  api_set(o, "dissipated_energy_measured", api_real(m->dissipated_energy_measured), &bad);
  api_set(o, "dissipated_energy_model", api_real(m->dissipated_energy_model), &bad);
  api_set(o, "samples", json_integer((json_int_t)m->samples), &bad);
  api_set(o, "cycles", json_integer(m->cycles), &bad);
  api_set(o, "t_start", api_real(m->t_start), &bad);
  api_set(o, "t_end", api_real(m->t_end), &bad);
  return api_built(o, bad);
}

static json_t *rig_units(void)
{
  return json_pack("{s:s, s:s, s:s, s:s, s:s, s:s, s:s, s:s, s:s, s:s, s:s}", "t", "s", "z", "m",
                   "velocity", "m/s", "force", "N", "rms_error", "N", "nrmse", "-", "r2", "-",
                   "force_errors", "N (model minus measured)", "dissipated_energy", "J per cycle",
                   "dissipated_energy_relative_error", "- (error / measured)", "cycles",
                   "whole cycles compared");
}

static json_t *rig_conventions(void)
{
  return json_pack(
      "{s:s, s:s, s:s, s:s, s:s}", "z",
      "rod displacement, positive = compression (rig data converted with data_units and "
      "velocity_sign)",
      "force", "rod force, positive when the unit resists compression", "velocity",
      "dz/dt of the natural cubic spline through the measured z, positive in compression",
      "errors", "model minus measured; nrmse = rms_error / (max - min measured force)",
      "cycles",
      "whole cycles of 1/frequency from t[0], or between upward crossings of z through its "
      "mid-range; the first settle_cycles are not analysed");
}

/* {"record", "cycle", "analysed", ...metrics} for every whole cycle of every record. */
static json_t *cycles_json(const struct hsu_validation *v)
{
  json_t *a = json_array();
  for (size_t k = 0; a && k < v->nrec; k++) {
    const struct hsu_record_fit *f = &v->rec[k];
    for (size_t c = 0; c < f->cycles.n; c++) {
      json_t *m = metrics_json(&f->cycle_metrics[c]);
      if (!m) {
        json_decref(a);
        return NULL;
      }
      json_t *o = json_pack("{s:I, s:I, s:b}", "record", (json_int_t)k, "cycle", (json_int_t)c,
                            "analysed", f->analysed[c]);
      if (!o || json_object_update(o, m) < 0 || json_array_append_new(a, o) < 0) {
        json_decref(m);
        json_decref(a);
        return NULL;
      }
      json_decref(m);
    }
  }
  return a;
}

/* {"record", "t", "z", "velocity", "force_measured", "force_model"} over all records. */
static json_t *series_json(const struct core_records *c, const struct hsu_validation *v)
{
  json_t *rec = json_array(), *t = json_array(), *z = json_array(), *vel = json_array(),
         *fx = json_array(), *fm = json_array();
  int bad = !rec || !t || !z || !vel || !fx || !fm;
  for (size_t k = 0; !bad && k < c->n; k++)
    for (size_t i = 0; !bad && i < c->r[k].n; i++) {
      bad |= json_array_append_new(rec, json_integer((json_int_t)k)) < 0;
      bad |= json_array_append_new(t, api_real(c->r[k].t[i])) < 0;
      bad |= json_array_append_new(z, api_real(c->r[k].z[i])) < 0;
      bad |= json_array_append_new(vel, api_real(v->rec[k].velocity[i])) < 0;
      bad |= json_array_append_new(fx, api_real(c->r[k].force[i])) < 0;
      bad |= json_array_append_new(fm, api_real(v->rec[k].force_model[i])) < 0;
    }
  json_t *o = bad ? NULL
                  : json_pack("{s:o, s:o, s:o, s:o, s:o, s:o}", "record", rec, "t", t, "z", z,
                              "velocity", vel, "force_measured", fx, "force_model", fm);
  if (!o) {
    if (bad) {
      json_decref(rec);
      json_decref(t);
      json_decref(z);
      json_decref(vel);
      json_decref(fx);
      json_decref(fm);
    }
  }
  return o;
}

static json_t *records_json(const struct core_records *c, const struct hsu_validation *v)
{
  json_t *a = json_array();
  for (size_t k = 0; a && k < v->nrec; k++) {
    json_t *o = json_object();
    int bad = !o;
    const json_t *name = json_object_get(c->src[k], "name");
    if (!bad && name)
      api_set(o, "name", json_incref((json_t *)name), &bad);
    if (!bad) {
      api_set(o, "samples", json_integer((json_int_t)c->r[k].n), &bad);
      api_set(o, "whole_cycles", json_integer((json_int_t)v->rec[k].cycles.n), &bad);
      api_set(o, "metrics", metrics_json(&v->rec[k].metrics), &bad);
      api_set(o, "solver", api_solver_json(&v->rec[k].solver), &bad);
    }
    if (bad || json_array_append_new(a, o) < 0) {
      json_decref(a);
      return NULL;
    }
  }
  return a;
}

/* Plausibility of each record's signs (not errors: a rig may tare its load cell):
 *  - closed-loop energy sum F dz over the whole cycles < 0: a passive unit dissipates, so z and
 *    force are in opposite conventions;
 *  - mean force at the turning points of z (where dz/dt, and so the damping force, vanishes)
 *    < 0: the gas spring pushes the rod out, so that force is positive in this project's
 *    convention unless the load cell was tared or velocity_sign is wrong. (The mean over the
 *    whole cycle is no test: a unit whose rebound damping dominates has a negative mean.)
 * Returns a new array of strings (possibly empty), NULL on allocation failure. */
static json_t *record_warnings(const struct core_records *c)
{
  json_t *a = json_array();
  for (size_t k = 0; a && k < c->n; k++) {
    const struct hsu_record *r = &c->r[k];
    size_t first, end;
    if (hsu_record_window(r, &first, &end, NULL) < 0 || end <= first + 1)
      continue;
    double e = 0, fturn = 0;
    size_t nturn = 0;
    for (size_t i = first; i < end; i++) {
      e += 0.5 * (r->force[i] + r->force[i + 1]) * (r->z[i + 1] - r->z[i]);
      if (i > first && (r->z[i] - r->z[i - 1]) * (r->z[i + 1] - r->z[i]) <= 0) {
        fturn += r->force[i];
        nturn++;
      }
    }
    char msg[400], where[32];
    if (c->from_data)
      api_fmt(where, sizeof where, "data");
    else
      api_fmt(where, sizeof where, "records/%zu", k);
    if (e < 0) {
      api_fmt(msg, sizeof msg,
               "%s: the measured loop encloses %.6g J (negative): a passive unit dissipates "
               "energy, so z and force seem to use opposite sign conventions",
               where, e);
      json_array_append_new(a, json_string(msg));
    }
    if (nturn > 0 && fturn < 0) {
      api_fmt(msg, sizeof msg,
               "%s: the measured force at the turning points of z averages %.6g N (negative): "
               "the gas spring pushes the rod out (positive force in this project's "
               "convention); check velocity_sign, or the load cell was tared",
               where, fturn / (double)nturn);
      json_array_append_new(a, json_string(msg));
    }
  }
  return a;
}

/* ---- hsu-validate */

static void hsu_validate_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  process_records_check(r, ptr, ctx, 0);
}

static const struct api_field hsu_validate_fields[] = {
    {.name = "unit", .type = API_F_OBJECT, .obj = &api_obj_unit,
     .desc = "The unit model to compare (absent: paper-test-unit)."},
    {.name = "data", .type = API_F_OBJECT, .obj = &rig_record_obj, .flags = API_OPT,
     .desc = "One rig record {t, z, force} (or give records)."},
    {.name = "records", .type = API_F_OBJECT_ARRAY, .obj = &rig_record_obj, .flags = API_OPT,
     .min_items = 1, .max_items = API_RIG_MAX_RECORDS,
     .desc = "Several rig records, each inline or {\"parameter_set\": id}."},
    {.name = "data_units", .type = API_F_OBJECT, .obj = &units_obj, .def = "{}",
     .desc = "Units of the records' arrays (records may give their own)."},
    {.name = "velocity_sign", .type = API_F_ENUM, .def = "\"compression\"", .enums = sign_values,
     .desc = "Which stroke the rig counts positive: compression (this project's signs) or "
             "rebound (the paper's rig: z, velocity and force all change sign)."},
    {.name = "series", .type = API_F_BOOLEAN, .def = "true",
     .desc = "Include the overlaid series {record, t, z, velocity, force_measured, force_model}."},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(hsu_validate_inputs, "hsu-validate", hsu_validate_fields,
                   hsu_validate_check);

static json_t *hsu_validate_run(const json_t *r, const struct api_control *ctl,
                                struct sim_err *err)
{
  struct core_records c;
  struct hsu_validation v = {0};
  struct hsu_params p;
  json_t *doc = NULL;
  int bad = 0;
  if (api_unit_to_params(json_object_get(r, "unit"), &p, err) < 0)
    return NULL;
  int want_series = api_bool(r, "series", &bad);
  if (core_records(r, &c, err) < 0)
    return NULL;
  struct api_progress_map map = {ctl, 0, 99};
  struct sim_control hc;
  api_hsu_control(ctl, &map, &hc);
  if (hsu_validate(&p, c.r, c.n, &hc, &v, err) < 0) {
    record_err_field(err, &c);
    goto cleanup;
  }
  doc = json_object();
  bad = !doc;
  if (!bad) {
    api_set(doc, "metrics", metrics_json(&v.overall), &bad);
    api_set(doc, "cycles", cycles_json(&v), &bad);
    api_set(doc, "records", records_json(&c, &v), &bad);
    if (want_series)
      api_set(doc, "series", series_json(&c, &v), &bad);
    api_set(doc, "warnings", record_warnings(&c), &bad);
    api_set(doc, "units", rig_units(), &bad);
    api_set(doc, "conventions", rig_conventions(), &bad);
  }
  doc = api_result_built(doc, bad, err);
cleanup:
  hsu_validation_free(&v);
  core_records_free(&c);
  return doc;
}

static int rig_series_csv(const json_t *result, struct api_buf *b)
{
  const json_t *s = json_object_get(result, "series");
  if (!json_is_object(s))
    return -1;
  static const char *const cols[] = {"record", "t", "z", "velocity", "force_measured",
                                     "force_model", NULL};
  api_csv_columns(b, s, cols, "t");
  return 0;
}

const struct api_process api_proc_hsu_validate = {
    .id = "hsu-validate",
    .title = "HSU model against rig records",
    .description = "Drives the unit model with measured rod displacements (MODEL 1.6 samples) "
                   "and compares its force with the measured force: RMS error, normalised RMS "
                   "error, R^2, peak compression and rebound force errors, dissipated-energy "
                   "error, per whole cycle and overall, with the overlaid series.",
    .inputs = &hsu_validate_inputs,
    .outputs_description =
        "{\"metrics\": {rms_error, nrmse, r2, compression_force_max_error, "
        "rebound_force_min_error, dissipated_energy_error, ... measured and model values}, "
        "\"cycles\": [{record, cycle, analysed, ...metrics}], \"records\": [{name, metrics, "
        "solver}], \"series\": {record, t, z, velocity, force_measured, force_model}, "
        "\"warnings\": [sign plausibility], \"units\", \"conventions\"}",
    .run = hsu_validate_run,
    .csv = rig_series_csv,
};

/* ---- hsu-calibrate */

/* every real-valued unit field; each free entry is [lower, upper] in the field's SI unit */
#define FREE(n)                                                                               \
  {                                                                                           \
    .name = n, .type = API_F_ARRAY, .unit = "unit of the field",                              \
    .desc = "[lower, upper] bounds of this free parameter.", .flags = API_OPT, .min = -1e30,  \
    .max = 1e30, .min_items = 2, .max_items = 2                                               \
  }
static const struct api_field free_fields[] = {
#define FREE_UNIT(n, u, use, ...) HSU_P_IF_FREE(use, FREE(#n), )
#define FREE_COMPRESSION(n, ...) FREE("valves/compression/" #n),
#define FREE_REBOUND(n, ...) FREE("valves/rebound/" #n),
    HSU_UNIT_PARAMS(FREE_UNIT, HSU_P_SKIP, HSU_P_SKIP) /* the rows of hsu_params.h used FREE */
    /* MODEL 6.2: a valve the unit has (its name is the path of the field in the unit) */
    HSU_VALVE_PARAMS(FREE_COMPRESSION) HSU_VALVE_PARAMS(FREE_REBOUND)
    {.name = NULL}};

static const struct api_object free_obj = {
    .name = "free",
    .desc = "The unit parameters to fit, each with its bounds [lower, upper]; the others stay "
            "as in unit.",
    .fields = free_fields,
};

static void hsu_calibrate_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  char p[200];
  process_records_check(r, ptr, ctx, 1);
  const json_t *fr = json_object_get(r, "free");
  if (!json_is_object(fr) || json_object_size(fr) == 0) {
    ptr_cat(p, sizeof p, ptr, "/free");
    api_ctx_error(ctx, p, "at least one free parameter {name: [lower, upper]} is needed");
    return;
  }
  struct hsu_params u;
  struct sim_err e = {0};
  if (api_unit_to_params(json_object_get(r, "unit"), &u, &e) < 0)
    return;
  const char *key;
  const json_t *b;
  json_object_foreach((json_t *)fr, key, b)
  {
    /* the member's JSON Pointer: a valve name's '/' is escaped as ~1 (RFC 6901) */
    char fp[200];
    ptr_cat(fp, sizeof fp, ptr, "/free");
    api_ptr_member(p, sizeof p, fp, key);
    int idx = hsu_param_index(key);
    if (idx < 0) {
      api_ctx_error(ctx, p, "%s is not a real-valued unit parameter", key);
      continue;
    }
    if (strncmp(key, "valves/", 7) == 0) {
      int dir = strncmp(key + 7, "compression/", 12) == 0 ? HSU_VALVE_COMPRESSION
                                                          : HSU_VALVE_REBOUND;
      const char *dn = dir == HSU_VALVE_COMPRESSION ? "compression" : "rebound";
      if (!u.valves[dir].present) {
        api_ctx_error(ctx, p, "the unit has no %s valve to fit (give unit/valves/%s)", dn, dn);
        continue;
      }
    }
    double lo = json_number_value(json_array_get(b, 0)),
           hi = json_number_value(json_array_get(b, 1)), v = *hsu_param_ref(&u, idx);
    if (!(lo < hi)) {
      api_ctx_error(ctx, p, "bounds [%.6g, %.6g] need lower < upper", lo, hi);
      continue;
    }
    if (!(v >= lo && v <= hi)) {
      api_ctx_error(ctx, p,
                    "the starting value %.6g (unit/%s) must lie within the bounds "
                    "[%.6g, %.6g] (on a bound it is moved inside by 1e-6 of the interval)",
                    v, key, lo, hi);
      continue;
    }
    for (int side = 0; side < 2; side++) {
      struct hsu_params t = u;
      *hsu_param_ref(&t, idx) = side ? hi : lo;
      if (hsu_params_check(&t, &e) < 0) {
        api_ctx_error(ctx, p, "%s bound %.6g is not a valid %s: %s", side ? "upper" : "lower",
                      side ? hi : lo, key, e.text);
        break;
      }
    }
  }
}

static const struct api_field hsu_calibrate_fields[] = {
    {.name = "unit", .type = API_F_OBJECT, .obj = &api_obj_unit,
     .desc = "The unit to start from; its free parameters are the starting point."},
    {.name = "records", .type = API_F_OBJECT_ARRAY, .obj = &rig_record_obj, .flags = API_OPT,
     .min_items = 1, .max_items = API_RIG_MAX_RECORDS,
     .desc = "The rig records fitted together, each inline or {\"parameter_set\": id}."},
    {.name = "data", .type = API_F_OBJECT, .obj = &rig_record_obj, .flags = API_OPT,
     .desc = "One rig record (instead of records)."},
    {.name = "free", .type = API_F_OBJECT, .obj = &free_obj, .flags = API_REQ,
     .desc = "Free parameters and their bounds {name: [lower, upper]}."},
    {.name = "weighting", .type = API_F_ENUM, .def = "\"force\"", .enums = weighting_values,
     .desc = "Residuals in N (force: large-force records dominate) or divided by each "
             "record's measured force range (range: every record counts by its shape)."},
    {.name = "max_iterations", .type = API_F_INTEGER, .unit = "-",
     .desc = "Levenberg-Marquardt iterations (Jacobian evaluations) at most.", .def = "50",
     .min = 1, .max = 1000},
    {.name = "data_units", .type = API_F_OBJECT, .obj = &units_obj, .def = "{}",
     .desc = "Units of the records' arrays (records may give their own)."},
    {.name = "velocity_sign", .type = API_F_ENUM, .def = "\"compression\"", .enums = sign_values,
     .desc = "Which stroke the rig counts positive: compression (this project's signs) or "
             "rebound (the paper's rig: z, velocity and force all change sign)."},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(hsu_calibrate_inputs, "hsu-calibrate", hsu_calibrate_fields,
                   hsu_calibrate_check);

/* The parameters res found poorly determined: their names appended to poor, a warning each
 * (standard error or correlation over its limit) to warn; *bad set when out of memory. */
static void poorly_determined(const struct hsu_calib_result *res, const char *const *names,
                              size_t nfree, json_t *warn, json_t *poor, int *bad)
{
  for (size_t j = 0; !*bad && j < nfree; j++) {
    if (!res->poorly_determined[j])
      continue;
    char msg[300];
    int k = res->corr_partner[j];
    if (res->poorly_determined[j] & HSU_CALIB_POOR_RSE)
      snprintf(msg, sizeof msg,
               "%s is poorly determined: its standard error is %.3g %% of its value (over "
               "%.0f %%)",
               names[j], 100.0 * res->relative_standard_error[j], 100.0 * HSU_CALIB_WARN_RSE);
    else
      snprintf(msg, sizeof msg,
               "%s is poorly determined: its correlation with %s is %.4f (|r| over %.2f)",
               names[j], k >= 0 ? names[k] : "?",
               k >= 0 ? res->correlation[j * nfree + (size_t)k] : 0.0, HSU_CALIB_WARN_CORR);
    *bad |= json_array_append_new(warn, json_string(msg)) < 0;
    *bad |= json_array_append_new(poor, json_string(names[j])) < 0;
  }
}

static json_t *hsu_calibrate_run(const json_t *r, const struct api_control *ctl,
                                 struct sim_err *err)
{
  struct core_records c;
  struct hsu_params p;
  struct hsu_calib_free fp[HSU_CALIB_MAX_FREE];
  const char *names[HSU_CALIB_MAX_FREE];
  struct hsu_calib_result res;
  json_t *doc = NULL;
  int bad = 0;
  const json_t *unit = json_object_get(r, "unit");
  if (api_unit_to_params(unit, &p, err) < 0)
    return NULL;
  const json_t *fr = json_object_get(r, "free");
  size_t nfree = 0;
  const char *key;
  const json_t *b;
  json_object_foreach((json_t *)fr, key, b)
  {
    if (nfree == HSU_CALIB_MAX_FREE) {
      sim_err_set(err, SIM_E_LIMIT, "/inputs/free", "at most %d free parameters",
                  HSU_CALIB_MAX_FREE);
      return NULL;
    }
    fp[nfree] = (struct hsu_calib_free){hsu_param_index(key),
                                        json_number_value(json_array_get(b, 0)),
                                        json_number_value(json_array_get(b, 1))};
    names[nfree++] = key;
  }
  struct hsu_calib_options opt = {.max_iterations = (int)api_int(r, "max_iterations", &bad)};
  int by_range = strcmp(api_str(r, "weighting", &bad), "range") == 0;
  opt.weighting = by_range ? HSU_CALIB_WEIGHT_RANGE : HSU_CALIB_WEIGHT_FORCE;
  if (core_records(r, &c, err) < 0)
    return NULL;
  struct api_progress_map map = {ctl, 0, 99};
  struct sim_control hc;
  api_hsu_control(ctl, &map, &hc);
  if (hsu_calibrate(&p, fp, nfree, c.r, c.n, &opt, &hc, &res, err) < 0) {
    if (err && strncmp(err->field, "/records", 8) == 0)
      record_err_field(err, &c);
    else
      api_err_prefix(err, "/inputs");
    goto cleanup;
  }
  doc = json_object();
  bad = !doc;
  json_t *pars = json_object(), *se = json_object(), *st = json_object(), *bounds = json_object(),
         *atb = json_object(), *order = json_array(), *corr = json_array();
  bad |= !pars || !se || !st || !bounds || !atb || !order || !corr;
  for (size_t j = 0; !bad && j < nfree; j++) {
    api_set(pars, names[j], api_real(res.value[j]), &bad);
    api_set(se, names[j], api_real(res.standard_error[j]), &bad);
    api_set(st, names[j], api_real(res.start[j]), &bad);
    api_set(bounds, names[j], json_pack("[f, f]", fp[j].lower, fp[j].upper), &bad);
    api_set(atb, names[j], json_boolean(res.at_bound[j]), &bad);
    bad |= json_array_append_new(order, json_string(names[j])) < 0;
    json_t *row = api_real_array(res.correlation + j * nfree, nfree);
    bad |= !row || json_array_append_new(corr, row) < 0;
  }
  /* the fitted unit: the resolved starting unit with the fitted values */
  json_t *fitted = json_deep_copy(unit);
  bad |= !fitted;
  for (size_t j = 0; !bad && j < nfree; j++)
    api_set(fitted, names[j], json_real(res.value[j]), &bad);
  if (!bad) {
    api_set(doc, "parameters", pars, &bad);
    api_set(doc, "standard_errors", se, &bad);
    api_set(doc, "correlation", corr, &bad);
    api_set(doc, "parameter_order", order, &bad);
    api_set(doc, "start", st, &bad);
    api_set(doc, "bounds", bounds, &bad);
    api_set(doc, "at_bound", atb, &bad);
    api_set(doc, "before", metrics_json(&res.before), &bad);
    api_set(doc, "after", metrics_json(&res.after), &bad);
    json_t *per = json_array();
    for (size_t k = 0; per && k < res.nrec; k++) {
      json_t *o = json_object();
      const json_t *name = json_object_get(c.src[k], "name");
      if (o && name)
        api_set(o, "name", json_incref((json_t *)name), &bad);
      if (o) {
        api_set(o, "before", metrics_json(&res.record_before[k]), &bad);
        api_set(o, "after", metrics_json(&res.record_after[k]), &bad);
      }
      bad |= !o || json_array_append_new(per, o) < 0;
    }
    api_set(doc, "records", per, &bad);
    api_set(doc, "iterations", json_integer(res.iterations), &bad);
    api_set(doc, "evaluations", json_integer(res.evaluations), &bad);
    api_set(doc, "model_runs", json_integer(res.model_runs), &bad);
    api_set(doc, "converged", json_boolean(res.converged), &bad);
    api_set(doc, "termination", json_string(res.termination), &bad);
    api_set(doc, "lm_termination", json_string(res.lm_termination), &bad);
    api_set(doc, "restarts", json_integer(res.restarts), &bad);
    api_set(doc, "sensitivity_runs", json_integer(res.sensitivity_runs), &bad);
    api_set(doc, "cost", api_real(res.cost), &bad);
    api_set(doc, "rank", json_integer(res.rank), &bad);
    api_set(doc, "condition", api_real(res.condition), &bad);
    api_set(doc, "residuals", json_integer((json_int_t)res.residuals), &bad);
    api_set(doc, "degrees_of_freedom", json_integer((json_int_t)(res.residuals - nfree)), &bad);
    api_set(doc, "sigma", api_real(res.sigma), &bad);
    api_set(doc, "unit", fitted, &bad);
    json_t *warn = record_warnings(&c), *poor = json_array();
    bad |= !warn || !poor;
    if (!bad)
      poorly_determined(&res, names, nfree, warn, poor, &bad);
    api_set(doc, "poorly_determined", poor, &bad);
    api_set(doc, "warnings", warn, &bad);
    api_set(doc, "units",
            json_pack("{s:s, s:s, s:s, s:s}", "parameters", "SI unit of each unit field",
                      "standard_errors", "same as the parameter (linearised, sigma^2 (J^T J)^-1)",
                      "sigma",
                      by_range ? "- (residual standard deviation in units of each record's "
                                 "force range, sqrt(SSR/(m - p)))"
                               : "N (residual standard deviation, sqrt(SSR/(m - p)))",
                      "metrics",
                      "as hsu-validate"),
            &bad);
    api_set(doc, "conventions", rig_conventions(), &bad);
  } else {
    json_decref(pars);
    json_decref(se);
    json_decref(st);
    json_decref(bounds);
    json_decref(atb);
    json_decref(order);
    json_decref(corr);
    json_decref(fitted);
  }
  doc = api_result_built(doc, bad, err);
  hsu_calib_result_free(&res);
cleanup:
  core_records_free(&c);
  return doc;
}

static int calibrate_csv(const json_t *result, struct api_buf *b)
{
  const json_t *order = json_object_get(result, "parameter_order");
  if (!json_is_array(order))
    return -1;
  api_buf_printf(b, "parameter,start,value,standard_error,lower,upper,at_bound\n");
  size_t i;
  const json_t *nm;
  json_array_foreach(order, i, nm)
  {
    const char *n = json_string_value(nm);
    const json_t *bd = json_object_get(json_object_get(result, "bounds"), n);
    api_buf_printf(b, "%s,", n);
    api_csv_value(b, json_object_get(json_object_get(result, "start"), n));
    api_buf_printf(b, ",");
    api_csv_value(b, json_object_get(json_object_get(result, "parameters"), n));
    api_buf_printf(b, ",");
    api_csv_value(b, json_object_get(json_object_get(result, "standard_errors"), n));
    api_buf_printf(b, ",");
    api_csv_value(b, json_array_get(bd, 0));
    api_buf_printf(b, ",");
    api_csv_value(b, json_array_get(bd, 1));
    api_buf_printf(b, ",%s\n",
                   json_is_true(json_object_get(json_object_get(result, "at_bound"), n))
                       ? "true"
                       : "false");
  }
  return 0;
}

const struct api_process api_proc_hsu_calibrate = {
    .id = "hsu-calibrate",
    .title = "HSU parameters fitted to rig records",
    .description = "Bounded nonlinear least squares (cminpack Levenberg-Marquardt on a "
                   "bound-respecting map of log or linear coordinates, Jacobian from CVODES "
                   "forward sensitivities) of the force residuals "
                   "of one or several rig records over the chosen unit parameters, stopped "
                   "where no step of one standard error lowers the cost; fitted "
                   "values with standard errors and correlations from the Jacobian, metrics "
                   "before and after, and the fitted unit ready to store as a parameter set "
                   "of kind hsu_unit.",
    .inputs = &hsu_calibrate_inputs,
    .outputs_description =
        "{\"parameters\": {name: value}, \"standard_errors\": {name: value}, \"correlation\": "
        "[[...]] (rows in parameter_order), \"parameter_order\", \"start\", \"bounds\", "
        "\"at_bound\", \"before\": {metrics}, \"after\": {metrics}, \"records\": [{name, before, "
        "after}], \"iterations\", "
        "\"evaluations\", \"model_runs\", \"converged\", \"termination\", "
        "\"lm_termination\", \"restarts\", \"sensitivity_runs\", \"cost\", "
        "\"poorly_determined\", \"rank\", "
        "\"condition\", \"residuals\", \"degrees_of_freedom\", \"sigma\", \"unit\": {the fitted "
        "unit}, \"warnings\", \"units\", \"conventions\"}",
    .run = hsu_calibrate_run,
    .csv = calibrate_csv,
};
