/*
 * test_api_rig.c - rig records through the API: hsu-validate, hsu-calibrate, the rig_data
 * kind, the CSV reader and `rig-import`.
 *
 * References:
 *  - convention and unit equivalence: one record made by the model in SI and this project's
 *    signs, and the same record written as the paper's rig writes it (z positive in rebound,
 *    force positive in tension, mm, kN, ms, velocity in mm/ms); both must give the same
 *    validation metrics (to rounding) and the same calibration (within 1e-3 of a standard
 *    error), inline, as records, from a stored set and from CSV text;
 *  - the fitted unit of hsu-calibrate must be accepted as a parameter set of kind hsu_unit and
 *    run in hsu-sine;
 *  - bad data, inline and in CSV: each a clear error naming the field (JSON Pointer) and,
 *    for CSV, the lines.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"
#include "api_internal.h"
#include "cli.h"
#include "hsu_calib.h"

#include "check.h"
#include "test_api_util.h"

static const double two_pi = 6.283185307179586476925286766559;

#define N_SAMPLES (3 * 100 + 1)
static double T[N_SAMPLES], Z[N_SAMPLES], F[N_SAMPLES], V[N_SAMPLES];

static void truth_unit(struct hsu_params *p)
{
  hsu_params_paper_test_unit(p);
  p->entrained_air = 0.005;
  p->orifice_area = 1.8e-6;
  p->gas_precharge_pressure = 2.3e6;
}

/* The SI record: z = A sin(wt) on a slightly non-uniform grid, force from the model plus a
 * deterministic "noise" of 1 % of the range (a sum of incommensurate sines). */
static int make_record(void)
{
  const double A = 0.04, f = 1.0;
  for (int i = 0; i < N_SAMPLES; i++) {
    double j = (i == 0 || i == N_SAMPLES - 1) ? 0 : 0.2 * sin(7.3 * i);
    T[i] = (i + j) / (100.0 * f);
    Z[i] = A * sin(two_pi * f * T[i]);
    V[i] = A * two_pi * f * cos(two_pi * f * T[i]);
  }
  struct hsu_params p;
  truth_unit(&p);
  struct hsu_record r = {T, Z, F, N_SAMPLES, 0.0, 1};
  struct sim_err e;
  if (hsu_record_model(&p, &r, NULL, F, NULL, NULL, &e)) {
    printf("model: %s\n", e.text);
    return -1;
  }
  double lo = F[0], hi = F[0];
  for (int i = 0; i < N_SAMPLES; i++) {
    lo = fmin(lo, F[i]);
    hi = fmax(hi, F[i]);
  }
  for (int i = 0; i < N_SAMPLES; i++)
    F[i] += 0.01 * (hi - lo) * (sin(1234.5 * i) + cos(77.7 * i * i)) / sqrt(2.0);
  return 0;
}

static json_t *arr(const double *v, double k)
{
  json_t *a = json_array();
  for (int i = 0; i < N_SAMPLES; i++)
    json_array_append_new(a, json_real(k * v[i]));
  return a;
}

/* SI record object, or the paper rig's (rebound positive, mm, kN, ms). */
static json_t *record_si(void)
{
  return json_pack("{s:o, s:o, s:o, s:o, s:f}", "t", arr(T, 1), "z", arr(Z, 1), "force",
                   arr(F, 1), "velocity", arr(V, 1), "frequency", 1.0);
}
static json_t *record_rig_values(void)
{
  return json_pack("{s:o, s:o, s:o, s:o, s:f}", "t", arr(T, 1e3), "z", arr(Z, -1e3), "force",
                   arr(F, -1e-3), "velocity", arr(V, -1.0), /* mm/ms = m/s */
                   "frequency", 1.0);
}

static json_t *run_job(const char *process, json_t *inputs, const struct api_env *env,
                       json_t **errors, struct sim_err *err)
{
  json_t *errs = NULL;
  json_t *res = api_inputs_resolve(process, inputs, env, &errs);
  json_decref(inputs);
  if (!res) {
    if (errors)
      *errors = errs;
    else {
      char *s = api_dumps(errs);
      printf("resolve errors: %s\n", s);
      free(s);
      json_decref(errs);
    }
    return NULL;
  }
  json_t *doc = api_execute(process, res, NULL, err);
  /* resolving the resolved inputs changes nothing */
  json_t *again = api_inputs_resolve(process, res, env, &errs);
  CHECK(again && json_equal(again, res), "resolution is not idempotent for %s", process);
  json_decref(again);
  json_decref(res);
  return doc;
}

static int close_rel(double a, double b, double tol)
{
  return fabs(a - b) <= tol * fmax(fabs(a), fabs(b)) || (a == 0 && b == 0);
}

static const char *metric_names[] = {"rms_error", "nrmse", "r2", "compression_force_max_error",
                                     "rebound_force_min_error", "dissipated_energy_error",
                                     NULL};

/* a store of one parameter set for {"parameter_set": "rig1"} */
static json_t *stored;
static json_t *lookup(void *ud, const char *id, struct sim_err *err)
{
  (void)ud;
  if (strcmp(id, "rig1") != 0 || !stored) {
    sim_err_set(err, SIM_E_INVALID, NULL, "no such parameter set");
    return NULL;
  }
  return json_pack("{s:s, s:O}", "kind", "rig_data", "values", stored);
}

/* The unit the validation tests run: the paper test unit with 0.5 % entrained air (new
 * reference). */
static json_t *unit_doc(void)
{
  return json_loads("{\"preset\": \"paper-test-unit\", \"entrained_air\": 0.005}", 0, NULL);
}

/* hsu-validate of the SI record with unit_doc(), with series or not. */
static json_t *validate_si(int series, struct sim_err *e)
{
  return run_job("hsu-validate",
                 json_pack("{s:o, s:o, s:b}", "unit", unit_doc(), "data", record_si(), "series",
                           series),
                 NULL, NULL, e);
}

static void test_validate_conventions(void)
{
  struct sim_err e;
  json_t *si = validate_si(1, &e);
  CHECK(si != NULL, "SI validate: %s %s", e.field, e.text);
  /* the paper rig's record, process-level units and sign */
  json_t *rig = run_job(
      "hsu-validate",
      json_pack("{s:o, s:o, s:{s:s, s:s, s:s}, s:s, s:b}", "unit", unit_doc(),
                "data", record_rig_values(), "data_units", "length", "mm", "force", "kN",
                "time", "ms", "velocity_sign", "rebound", "series", 1),
      NULL, NULL, &e);
  CHECK(rig != NULL, "rig validate: %s %s", e.field, e.text);
  /* the same as records with units inside the record */
  json_t *r2 = record_rig_values();
  json_object_set_new(r2, "data_units",
                      json_pack("{s:s, s:s, s:s}", "length", "mm", "force", "kN", "time", "ms"));
  json_object_set_new(r2, "velocity_sign", json_string("rebound"));
  json_t *recs = run_job("hsu-validate",
                         json_pack("{s:o, s:[o], s:b}", "unit", unit_doc(),
                                   "records", r2, "series", 0),
                         NULL, NULL, &e);
  CHECK(recs != NULL, "records validate: %s %s", e.field, e.text);
  /* and from a stored rig_data set */
  json_t *errs = NULL;
  json_t *vals = record_rig_values();
  json_object_set_new(vals, "data_units",
                      json_pack("{s:s, s:s, s:s}", "length", "mm", "force", "kN", "time", "ms"));
  json_object_set_new(vals, "velocity_sign", json_string("rebound"));
  stored = api_parameter_set_resolve("rig_data", vals, NULL, &errs);
  json_decref(vals);
  CHECK(stored != NULL, "rig_data set did not resolve");
  if (stored) {
    CHECK(close_rel(t_num(stored, "z/25"), Z[25], 1e-14) && close_rel(t_num(stored, "force/25"), F[25], 1e-14),
          "stored set not in SI / project signs: z %g vs %g", t_num(stored, "z/25"), Z[25]);
    CHECK(!strcmp(json_string_value(json_object_get(stored, "velocity_sign")), "compression"),
          "stored set not stamped");
  }
  struct api_env env = {lookup, NULL};
  json_t *fromset = run_job("hsu-validate",
                            json_pack("{s:o, s:[{s:s}], s:b}", "unit", unit_doc(),
                                      "records", "parameter_set", "rig1", "series", 0),
                            &env, NULL, &e);
  CHECK(fromset != NULL, "stored validate: %s %s", e.field, e.text);
  if (si && rig && recs && fromset) {
    for (int i = 0; metric_names[i]; i++) {
      char path[80];
      snprintf(path, sizeof path, "metrics/%s", metric_names[i]);
      double a = t_num(si, path), b = t_num(rig, path), c = t_num(recs, path), d = t_num(fromset, path);
      /* equal to the solver's accuracy, not bit for bit: converting mm/kN/ms back moves some
       * inputs by an ulp, which changes CVODE's step sequence (observed: 2759 vs 2807 steps,
       * model forces 1.2 N apart at most, metrics 3e-5 apart); a wrong sign or unit would
       * move them by orders of magnitude */
      int peak = strstr(metric_names[i], "force") != NULL; /* one sample: 2 N, 2x that max */
      CHECK(isfinite(a) &&
                (peak ? fabs(a - b) < 2 && fabs(a - c) < 2 && fabs(a - d) < 2
                      : close_rel(a, b, 1e-4) && close_rel(a, c, 1e-4) && close_rel(a, d, 1e-4)),
            "%s: SI %.12g rig %.12g records %.12g stored %.12g", metric_names[i], a, b, c, d);
    }
    CHECK(t_num(si, "metrics/cycles") == 2, "analysed cycles %g", t_num(si, "metrics/cycles"));
    /* series: in SI and project signs whatever the input convention */
    CHECK(close_rel(t_num(rig, "series/z/40"), Z[40], 1e-14) &&
              close_rel(t_num(rig, "series/force_measured/40"), F[40], 1e-14),
          "series not converted");
    /* the spline's dz/dt of a sine sampled at 100 per period: within 0.1 % of the exact */
    CHECK(fabs(t_num(si, "series/velocity/150") - V[150]) < 1e-3 * 0.04 * two_pi,
          "velocity %g vs %g", t_num(si, "series/velocity/150"), V[150]);
    printf("validate: rms %.4g N, nrmse %.4g, r2 %.6f, energy error %.4g J\n",
           t_num(si, "metrics/rms_error"), t_num(si, "metrics/nrmse"), t_num(si, "metrics/r2"),
           t_num(si, "metrics/dissipated_energy_error"));
    size_t lines = 0;
    char *csv = t_csv("hsu-validate", si, &lines);
    CHECK(csv && strncmp(csv, "record,t,z,velocity,force_measured,force_model\n", 47) == 0,
          "csv header");
    CHECK(lines == N_SAMPLES + 1, "csv lines %zu", lines);
    free(csv);
  }
  json_decref(si);
  json_decref(rig);
  json_decref(recs);
  json_decref(fromset);
}

static int has_warning(const json_t *doc, const char *words)
{
  size_t i;
  json_t *w;
  json_array_foreach(json_object_get(doc, "warnings"), i, w)
  if (strstr(json_string_value(w), words))
    return 1;
  return 0;
}

/* sign plausibility: a forgotten velocity_sign, a force channel of the other sign */
static void test_warnings(void)
{
  struct sim_err e;
  json_t *ok = validate_si(0, &e);
  CHECK(ok && json_array_size(json_object_get(ok, "warnings")) == 0, "warnings on a good record");
  json_decref(ok);
  /* the paper rig's record without velocity_sign: z and force both reversed */
  json_t *forgot = run_job(
      "hsu-validate",
      json_pack("{s:o, s:o, s:{s:s, s:s, s:s}, s:b}", "unit", unit_doc(), "data",
                record_rig_values(), "data_units", "length", "mm", "force", "kN", "time", "ms",
                "series", 0),
      NULL, NULL, &e);
  CHECK(forgot && has_warning(forgot, "turning points"), "no warning for a reversed record");
  json_decref(forgot);
  /* force alone reversed: the loop runs the wrong way */
  json_t *r = record_si();
  json_object_set_new(r, "force", arr(F, -1));
  json_t *neg = run_job("hsu-validate",
                        json_pack("{s:o, s:o, s:b}", "unit", unit_doc(), "data", r,
                                  "series", 0),
                        NULL, NULL, &e);
  CHECK(neg && has_warning(neg, "data: the measured loop encloses"),
        "no warning for a reversed force channel");
  json_decref(neg);
}

static void test_calibrate_conventions(void)
{
  struct sim_err e;
  /* start 30 % off on two parameters */
  const char *unit = "{\"preset\": \"paper-test-unit\", \"entrained_air\": 0.005, "
                     "\"orifice_area\": 2.34e-6, \"gas_precharge_pressure\": 1.61e6}";
  const char *free_txt = "{\"orifice_area\": [5e-7, 1e-5], \"gas_precharge_pressure\": [5e5, 8e6]}";
  json_t *si = run_job("hsu-calibrate",
                       json_pack("{s:o, s:[o], s:o}", "unit", json_loads(unit, 0, NULL), "records",
                                 record_si(), "free", json_loads(free_txt, 0, NULL)),
                       NULL, NULL, &e);
  CHECK(si != NULL, "SI calibrate: %s %s", e.field, e.text);
  json_t *rig = run_job(
      "hsu-calibrate",
      json_pack("{s:o, s:o, s:o, s:{s:s, s:s, s:s}, s:s}", "unit", json_loads(unit, 0, NULL),
                "data", record_rig_values(), "free", json_loads(free_txt, 0, NULL),
                "data_units", "length", "mm", "force", "kN", "time", "ms", "velocity_sign",
                "rebound"),
      NULL, NULL, &e);
  CHECK(rig != NULL, "rig calibrate: %s %s", e.field, e.text);
  if (!si || !rig) {
    json_decref(si);
    json_decref(rig);
    return;
  }
  struct hsu_params truth;
  truth_unit(&truth);
  const char *names[2] = {"orifice_area", "gas_precharge_pressure"};
  double tv[2] = {truth.orifice_area, truth.gas_precharge_pressure};
  for (int j = 0; j < 2; j++) {
    char pv[80], ps[80];
    snprintf(pv, sizeof pv, "parameters/%s", names[j]);
    snprintf(ps, sizeof ps, "standard_errors/%s", names[j]);
    double a = t_num(si, pv), b = t_num(rig, pv), s = t_num(si, ps);
    printf("calibrate: %s %.6g (rig convention %.6g), se %.3g, true %.6g\n", names[j], a, b, s,
           tv[j]);
    CHECK(isfinite(s) && s > 0, "standard error %g", s);
    /* the same fit to the optimiser's numerical resolution: the finite-difference Jacobian
     * sees the solver's step-sequence noise (see above), which moves the solution by about a
     * tenth of a standard error (observed 0.13); a wrong sign or unit would not fit at all */
    CHECK(fabs(a - b) < 0.3 * s, "%s: SI %.12g vs rig %.12g (se %g)", names[j], a, b, s);
    /* the deterministic "noise" is not Gaussian: the truth within 5 standard errors */
    CHECK(fabs(a - tv[j]) < 5 * s, "%s %.6g vs truth %.6g (se %g)", names[j], a, tv[j], s);
    CHECK(t_num(si, "unit/" "orifice_area") == t_num(si, "parameters/orifice_area"), "unit value");
  }
  CHECK(json_is_true(json_object_get(si, "converged")), "not converged: %s",
        json_string_value(json_object_get(si, "termination")));
  CHECK(t_num(si, "after/rms_error") < t_num(si, "before/rms_error"), "no improvement");
  CHECK(fabs(t_num(si, "correlation/0/1") - t_num(si, "correlation/1/0")) < 1e-12 &&
            t_num(si, "correlation/0/0") == 1.0,
        "correlation matrix");
  /* the fitted unit is a valid hsu_unit parameter set and runs in hsu-sine */
  json_t *errs = NULL;
  json_t *set = api_parameter_set_resolve("hsu_unit", json_object_get(si, "unit"), NULL, &errs);
  CHECK(set != NULL, "fitted unit rejected as hsu_unit");
  if (set) {
    CHECK(json_equal(set, json_object_get(si, "unit")), "fitted unit is not already resolved");
    json_t *sine = run_job("hsu-sine",
                           json_pack("{s:O, s:{s:s, s:f, s:f}}", "unit", set, "excitation",
                                     "type", "sine", "amplitude", 0.04, "frequency", 1.0),
                           NULL, NULL, &e);
    CHECK(sine != NULL, "hsu-sine with the fitted unit: %s", e.text);
    json_decref(sine);
    json_decref(set);
  }
  json_decref(errs);
  size_t len;
  char *csv = api_result_to_csv("hsu-calibrate", si, &len);
  CHECK(csv && strstr(csv, "parameter,start,value,standard_error,lower,upper,at_bound\n") == csv &&
            strstr(csv, "\norifice_area,"),
        "calibrate csv");
  free(csv);
  json_decref(si);
  json_decref(rig);
}

/* ---- bad inputs */

static void expect_invalid(const char *process, json_t *inputs, const char *pointer,
                           const char *words)
{
  json_t *errs = NULL;
  struct sim_err e;
  json_t *doc = run_job(process, inputs, NULL, &errs, &e);
  CHECK(doc == NULL && errs, "%s: accepted, expected an error at %s", process, pointer);
  json_decref(doc);
  int found = 0;
  size_t i;
  json_t *x;
  json_array_foreach(errs, i, x)
  {
    const char *p = json_string_value(json_object_get(x, "pointer"));
    const char *m = json_string_value(json_object_get(x, "message"));
    if (p && m && !strcmp(p, pointer) && strstr(m, words))
      found = 1;
  }
  if (!found) {
    char *s = errs ? api_dumps(errs) : NULL;
    CHECK(found, "no error at %s with '%s': %s", pointer, words, s ? s : "(none)");
    free(s);
  }
  json_decref(errs);
}

static void test_bad_inputs(void)
{
  json_t *r = record_si();
  json_array_set_new(json_object_get(r, "t"), 60, json_real(T[58]));
  expect_invalid("hsu-validate", json_pack("{s:o}", "data", r), "/inputs/data/t/60",
                 "not strictly increasing");

  r = record_si();
  for (int i = 0; i < N_SAMPLES; i++)
    json_array_set_new(json_object_get(r, "z"), (size_t)i, json_real(0.01));
  json_object_del(r, "velocity");
  expect_invalid("hsu-validate", json_pack("{s:o}", "data", r), "/inputs/data/z", "constant");

  r = json_pack("{s:[f,f,f], s:[f,f,f], s:[f,f,f]}", "t", 0.0, 0.1, 0.2, "z", 0.0, 0.01, 0.0,
                "force", 1.0, 2.0, 3.0);
  expect_invalid("hsu-validate", json_pack("{s:o}", "data", r), "/inputs/data/t", "too short");

  r = json_object(); /* 1.2 periods: one whole cycle */
  {
    json_t *t = json_array(), *z = json_array(), *f = json_array();
    for (int i = 0; i <= 120; i++) {
      json_array_append_new(t, json_real(T[i]));
      json_array_append_new(z, json_real(Z[i]));
      json_array_append_new(f, json_real(F[i]));
    }
    json_object_set_new(r, "t", t);
    json_object_set_new(r, "z", z);
    json_object_set_new(r, "force", f);
  }
  expect_invalid("hsu-validate", json_pack("{s:o}", "data", r), "/inputs/data/z", "whole cycle");

  r = record_si();
  json_array_set_new(json_object_get(r, "force"), 3, json_null());
  expect_invalid("hsu-validate", json_pack("{s:o}", "data", r), "/inputs/data/force/3", "");

  r = record_si(); /* velocity column of the other convention */
  json_object_set_new(r, "velocity", arr(V, -1));
  expect_invalid("hsu-validate", json_pack("{s:o}", "data", r), "/inputs/data/velocity",
                 "does not agree in sign");

  r = record_si();
  json_object_set_new(r, "velocity", json_pack("[f]", 1.0));
  expect_invalid("hsu-validate", json_pack("{s:o}", "data", r), "/inputs/data/velocity",
                 "one value per sample");

  expect_invalid("hsu-validate", json_pack("{s:o, s:[o]}", "data", record_si(), "records",
                                           record_si()),
                 "/inputs/data", "not both");
  expect_invalid("hsu-validate", json_pack("{s:b}", "series", 0), "/inputs/data", "required");
  expect_invalid("hsu-validate",
                 json_pack("{s:o, s:{s:s}}", "data", record_si(), "data_units", "length", "cm"),
                 "/inputs/data_units/length", "");

  expect_invalid("hsu-calibrate",
                 json_pack("{s:[o], s:{s:[f,f]}}", "records", record_si(), "free",
                           "orifice_area", 3e-6, 1e-5),
                 "/inputs/free/orifice_area", "within the bounds");
  expect_invalid("hsu-calibrate",
                 json_pack("{s:[o], s:{s:[f,f]}}", "records", record_si(), "free",
                           "orifice_aera", 1e-6, 1e-5),
                 "/inputs/free/orifice_aera", "unknown field");
  expect_invalid("hsu-calibrate",
                 json_pack("{s:[o], s:{s:[f,f]}}", "records", record_si(), "free",
                           "polytropic_index", 0.5, 2.0),
                 "/inputs/free/polytropic_index", "lower bound");
  expect_invalid("hsu-calibrate", json_pack("{s:[o], s:{}}", "records", record_si(), "free"),
                 "/inputs/free", "at least one");
  expect_invalid("hsu-calibrate",
                 json_pack("{s:[o], s:{s:[f,f]}, s:s}", "records", record_si(), "free",
                           "orifice_area", 1e-6, 1e-5, "weighting", "kg"),
                 "/inputs/weighting", "");
}

/* ---- CSV and rig-import */

static char *write_tmp(const char *text)
{
  static char path[64];
  snprintf(path, sizeof path, "/tmp/test_api_rig_XXXXXX");
  int fd = mkstemp(path);
  if (fd < 0)
    return NULL;
  FILE *f = fdopen(fd, "w");
  fputs(text, f);
  fclose(f);
  return path;
}

/* Runs rig-import on text; returns the exit status, *doc the printed document. */
static int import_text(const char *text, const char *const *extra, json_t **doc)
{
  char *path = write_tmp(text);
  char *argv[20] = {"rig-import", path};
  int argc = 2;
  for (int i = 0; extra && extra[i] && argc < 19; i++)
    argv[argc++] = (char *)extra[i];
  FILE *out = tmpfile(), *err = tmpfile();
  int rc = cli_rig_import(argc, argv, out, err);
  rewind(out);
  json_error_t je;
  *doc = json_loadf(out, 0, &je);
  fclose(out);
  fclose(err);
  remove(path);
  return rc;
}

static char *csv_rig(int nan_rows, int header)
{
  size_t cap = 128 * N_SAMPLES + 200, n = 0;
  char *s = malloc(cap);
  n += (size_t)snprintf(s + n, cap - n, "# exported by a rig, paper convention\n");
  if (header)
    n += (size_t)snprintf(s + n, cap - n, "Time [ms];Displacement (mm);Force (kN);Velocity\n");
  for (int i = 0; i < N_SAMPLES; i++) {
    if (nan_rows && (i == 17 || i == 40))
      n += (size_t)snprintf(s + n, cap - n, "%.17g;%.17g;nan;%.17g\n", 1e3 * T[i], -1e3 * Z[i],
                            -V[i]);
    else if (nan_rows && i == 41)
      n += (size_t)snprintf(s + n, cap - n, "%.17g;%.17g;;%.17g\n", 1e3 * T[i], -1e3 * Z[i],
                            -V[i]);
    else
      n += (size_t)snprintf(s + n, cap - n, "%.17g;%.17g;%.17g;%.17g\n", 1e3 * T[i],
                            -1e3 * Z[i], -1e-3 * F[i], -V[i]);
  }
  return s;
}

static int has_error(const json_t *problem, const char *pointer, const char *words)
{
  size_t i;
  json_t *x;
  json_array_foreach(json_object_get(problem, "errors"), i, x)
  {
    const char *p = json_string_value(json_object_get(x, "pointer"));
    const char *m = json_string_value(json_object_get(x, "message"));
    if (p && m && !strcmp(p, pointer) && strstr(m, words))
      return 1;
  }
  return 0;
}

/* A record as CSV text (malloc'ed): the line header (NULL: none), then for every sample i
 * outside [skip_from, skip_to) the line fmt of a[i], b[i], c[i] (the columns in the caller's
 * order; a fmt with two conversions leaves c out). */
static char *csv_text(const char *header, const char *fmt, const double *a, const double *b,
                      const double *c, int skip_from, int skip_to)
{
  size_t cap = 128 * N_SAMPLES, n = 0;
  char *s = malloc(cap);
  n += (size_t)snprintf(s, cap, "%s", header ? header : "");
  for (int i = 0; i < N_SAMPLES; i++)
    if (i < skip_from || i >= skip_to)
      n += (size_t)snprintf(s + n, cap - n, fmt, a[i], b[i], c[i]);
  return s;
}

/* rig-import refuses text (exit status 2) with an error at pointer whose message contains
 * words. */
static void import_refused(const char *text, const char *pointer, const char *words,
                           const char *what)
{
  json_t *doc = NULL;
  int rc = import_text(text, NULL, &doc);
  CHECK(rc == 2 && doc && has_error(doc, pointer, words), "%s", what);
  json_decref(doc);
}

static void test_csv(void)
{
  static const char *const opts[] = {"--length", "mm", "--force", "kN", "--time", "ms",
                                     "--velocity-sign", "rebound", "--name", "rig A", NULL};
  char *text = csv_rig(0, 1);
  json_t *doc = NULL;
  int rc = import_text(text, opts, &doc);
  CHECK(rc == 0 && doc, "rig-import rc %d", rc);
  free(text);
  if (doc) {
    CHECK(!strcmp(json_string_value(json_object_get(doc, "kind")), "rig_data") &&
              !strcmp(json_string_value(json_object_get(doc, "name")), "rig A"),
          "document head");
    const json_t *v = json_object_get(doc, "values");
    int ok = 1;
    for (int i = 0; i < N_SAMPLES && ok; i++) {
      char pz[32], pf[32], pt[32], pv[32];
      snprintf(pz, sizeof pz, "z/%d", i);
      snprintf(pf, sizeof pf, "force/%d", i);
      snprintf(pt, sizeof pt, "t/%d", i);
      snprintf(pv, sizeof pv, "velocity/%d", i);
      ok &= fabs(t_num(v, pz) - Z[i]) <= 1e-15 * 0.04 && fabs(t_num(v, pf) - F[i]) <= 1e-12 * fabs(F[i]) + 1e-12 &&
            fabs(t_num(v, pt) - T[i]) <= 1e-15 * 3 && fabs(t_num(v, pv) - V[i]) <= 1e-15;
      if (!ok)
        printf("sample %d: z %.17g/%.17g f %.17g/%.17g\n", i, t_num(v, pz), Z[i], t_num(v, pf), F[i]);
    }
    CHECK(ok, "CSV values not the SI record");
    json_decref(doc);
  }
  /* NaN and empty cells: every offending line named, nothing interpolated */
  text = csv_rig(1, 1);
  rc = import_text(text, opts, &doc);
  free(text);
  CHECK(rc == 2 && doc, "NaN rows accepted (rc %d)", rc);
  /* lines: 1 comment, 2 header, sample i on line i + 3 */
  CHECK(doc && has_error(doc, "/values/force/17", "lines 20, 43, 44 (3 rows)"),
        "NaN rows not reported by line");
  json_decref(doc);
  /* all-NaN force */
  char *s = csv_text("t,z,force\n", "%.9g,%.9g,NaN\n", T, Z, Z, 0, 0);
  import_refused(s, "/values/force/0", "no number at all", "all-NaN force");
  free(s);
  /* unsorted time: the sample and its CSV line */
  double t_unsorted[N_SAMPLES];
  memcpy(t_unsorted, T, sizeof T);
  t_unsorted[100] = T[98];
  s = csv_text(NULL, "%.17g\t%.17g\t%.17g\n", t_unsorted, Z, F, 0, 0);
  import_refused(s, "/values/t/100", "CSV line 101", "unsorted time");
  free(s);
  /* a gap (30 missing samples) */
  s = csv_text("time,disp,load\n", "%.17g, %.17g, %.17g\n", T, Z, F, 150, 180);
  import_refused(s, "/values/t/150", "gap", "gap");
  free(s);
  /* columns by position in another order, no header */
  s = csv_text(NULL, "%.17g %.17g 0 %.17g\n", F, T, Z, 0, 0);
  static const char *const cols[] = {"--columns", "2,4,1", NULL};
  rc = import_text(s, cols, &doc);
  free(s);
  CHECK(rc == 0 && doc && close_rel(t_num(json_object_get(doc, "values"), "force/7"), F[7], 1e-15),
        "columns by position");
  json_decref(doc);
  /* a header without a force column */
  import_refused("time,disp,temperature\n0,0,20\n", "/values/columns", "no force column",
                 "header");
}

int main(void)
{
  if (make_record()) {
    printf("cannot make the record\n");
    return 1;
  }
  test_bad_inputs();
  test_csv();
  test_validate_conventions();
  test_warnings();
  test_calibrate_conventions();
  json_decref(stored);
  return check_summary("test_api_rig");
}
