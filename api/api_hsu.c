/*
 * api_hsu.c - the HSU processes: hsu-sine (one unit under a rod motion, MODEL 1.6-1.7),
 * hsu-sweep (amplitudes x frequencies, MODEL 1.8, split into cases), hsu-fit (polynomial
 * force-displacement fit, MODEL 1.9). Input tables, conversion to the core, result documents
 * (API.md field names) and their CSV tables.
 *
 * Signs (MODEL 1.1): z positive = compression, velocity = dz/dt (positive in compression; the
 * paper's is the opposite), force positive when the unit resists compression. Each result
 * states them in "conventions" and its units in "units".
 */
#include "api_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define API_MAX_HSU_SERIES 200000 /* series samples in one document (8 arrays: ~40 MB JSON) */
#define API_MAX_SWEEP_CASES 2000

static const char *const summary_names[] = {
    "compression_force_max",       "rebound_force_min", "mid_stroke_force_compression",
    "mid_stroke_force_rebound",    "spring_force_mid",  "damping_force_mid",
    "dissipated_energy_per_cycle", "equivalent_damping", "equivalent_stiffness",
    "min_pressure",                "max_pressure",      "max_jet_velocity",
    "min_gas_volume_fraction",     "mean_dissipated_power", NULL};
static const char *const summary_units[] = {"N", "N", "N", "N", "N", "N", "J", "N s/m", "N/m",
                                            "Pa", "Pa", "m/s", "-", "W"};
static const char *const series_names[] = {"t", "z", "velocity", "force", "p1", "p2", "pg", "x",
                                           NULL};
static const char *const series_units[] = {"s", "m", "m/s", "N", "Pa", "Pa", "Pa", "m"};

/* The units of a unit run's result; thermal (MODEL 6.3) adds its two members, so polytropic
 * results stay as they were. */
static json_t *hsu_units(int thermal)
{
  json_t *u = json_object();
  for (int i = 0; summary_names[i]; i++)
    json_object_set_new(u, summary_names[i], json_string(summary_units[i]));
  for (int i = 0; series_names[i]; i++)
    json_object_set_new(u, series_names[i], json_string(series_units[i]));
  if (thermal) {
    json_object_set_new(u, "gas_hysteresis_energy", json_string("J"));
    json_object_set_new(u, "gas_temperature", json_string("K"));
  }
  return u;
}

static json_t *hsu_conventions(void)
{
  return json_pack(
      "{s:s, s:s, s:s, s:s, s:s}", "z",
      "rod displacement, positive = compression (rod pushed into the unit, gas compressed)",
      "velocity", "dz/dt, positive in compression (the paper's velocity sign is the opposite)",
      "force", "rod force, positive when the unit resists compression", "x",
      "floating-piston displacement, positive = gas compressed", "pressures",
      "p1 lower (annulus) chamber, p2 upper chamber, pg gas; gauge with entrained_air = 0, "
      "absolute otherwise; below zero the paper's pure-oil equations have left physics");
}

/* ---- excitation */

/* Core excitation from a resolved excitation object; samples arrays malloc'd into *tb, *zb. */
static int exc_to_core(const json_t *e, struct hsu_excitation *x, double **tb, double **zb,
                       struct sim_err *err)
{
  int bad = 0;
  memset(x, 0, sizeof *x);
  *tb = *zb = NULL;
  const char *type = api_str(e, "type", &bad);
  if (strcmp(type, "sine") == 0) {
    x->type = HSU_EXC_SINE;
    x->amplitude = api_num(e, "amplitude", &bad);
    x->frequency = api_num(e, "frequency", &bad);
    x->cycles = (int)api_int(e, "cycles", &bad);
    x->settle_cycles = (int)api_int(e, "settle_cycles", &bad);
  } else if (strcmp(type, "samples") == 0) {
    size_t nt = 0, nz = 0;
    x->type = HSU_EXC_SAMPLES;
    *tb = api_num_array(e, "t", &nt, &bad);
    *zb = api_num_array(e, "z", &nz, &bad);
    if (!bad && nt != nz)
      bad = 1;
    x->t = *tb;
    x->z = *zb;
    x->n = nt;
    x->settle_cycles = (int)api_int(e, "settle_cycles", &bad);
    const json_t *f = json_object_get(e, "frequency");
    if (f && !bad)
      x->frequency = json_number_value(f); /* cycles 0: the whole cycles the record holds */
  } else {
    bad = 1;
  }
  return api_arrays_end(bad, tb, zb, "/excitation", "excitation is not resolved", err);
}

/* Output samples of a run (what the series will hold). */
static double exc_samples(const json_t *e, long long spc)
{
  const char *type = json_string_value(json_object_get(e, "type"));
  if (type && strcmp(type, "sine") == 0)
    return (double)json_integer_value(json_object_get(e, "cycles")) * (double)spc + 1;
  const json_t *t = json_object_get(e, "t");
  const json_t *f = json_object_get(e, "frequency");
  size_t n = json_array_size(t);
  if (!f || n < 2)
    return (double)n;
  double span =
      json_number_value(json_array_get(t, n - 1)) - json_number_value(json_array_get(t, 0));
  return floor(span * json_number_value(f) * (1 + 1e-12)) * (double)spc + 1;
}

static void samples_limit(const json_t *exc, long long spc, int series, const char *ptr,
                          const char *field, struct api_ctx *ctx)
{
  if (!exc)
    return;
  double n = exc_samples(exc, spc);
  char p[API_PTR_MAX];
  api_fmt(p, sizeof p, "%s/%s", ptr, field);
  if (n > API_MAX_HSU_SAMPLES)
    api_ctx_error(ctx, p, "the run would have %.0f output samples, over the limit of %d "
                  "(cycles x samples_per_cycle + 1)", n, API_MAX_HSU_SAMPLES);
  else if (series && n > API_MAX_HSU_SERIES)
    api_ctx_error(ctx, p, "a series of %.0f samples is over the limit of %d per document; "
                  "ask for fewer cycles or samples_per_cycle, or series false", n,
                  API_MAX_HSU_SERIES);
}

/* ---- result pieces */

static json_t *summary_json(const struct hsu_summary *s)
{
  int cyc = s->has_cycle_metrics;
  /* crossing-based members: defined over any record (MODEL 3), per-cycle ones need cycles */
  int mc = s->has_mid_compression, mr = s->has_mid_rebound;
  json_t *o = json_object();
  int bad = !o;
  if (bad)
    return NULL;
  api_set(o, "compression_force_max",
          s->has_compression_branch ? api_real(s->compression_force_max) : json_null(), &bad);
  api_set(o, "rebound_force_min",
          s->has_rebound_branch ? api_real(s->rebound_force_min) : json_null(), &bad);
  api_set(o, "mid_stroke_force_compression",
          mc ? api_real(s->mid_stroke_force_compression) : json_null(), &bad);
  api_set(o, "mid_stroke_force_rebound", mr ? api_real(s->mid_stroke_force_rebound) : json_null(),
          &bad);
  api_set(o, "spring_force_mid", mc && mr ? api_real(s->spring_force_mid) : json_null(), &bad);
  api_set(o, "damping_force_mid", mc && mr ? api_real(s->damping_force_mid) : json_null(), &bad);
  api_set(o, "dissipated_energy_per_cycle",
          cyc ? api_real(s->dissipated_energy_per_cycle) : json_null(), &bad);
  api_set(o, "equivalent_damping", cyc ? api_real(s->equivalent_damping) : json_null(), &bad);
  api_set(o, "equivalent_stiffness", cyc ? api_real(s->equivalent_stiffness) : json_null(),
          &bad);
  api_set(o, "min_pressure", api_real(s->min_pressure), &bad);
  if (!bad && api_diag_members(o, &s->diag) < 0) /* MODEL 6.1 */
    bad = 1;
  if (s->has_gas_hysteresis) /* MODEL 6.3, thermal gas only */
    api_set(o, "gas_hysteresis_energy", api_real(s->gas_hysteresis_energy), &bad);
  return api_built(o, bad);
}

/* The warnings array of one unit run (MODEL 6.1); new reference or NULL. */
static json_t *warnings_json(const struct hsu_summary *s)
{
  json_t *a = json_array();
  if (a && api_warnings_append(a, s->warnings, s->n_warnings, 0) < 0) {
    json_decref(a);
    return NULL;
  }
  return a;
}

static json_t *series_json(const struct hsu_series *s)
{
  const double *cols[] = {s->t, s->z, s->velocity, s->force, s->p1, s->p2, s->pg, s->x};
  json_t *o = json_object();
  int bad = !o;
  for (int i = 0; !bad && series_names[i]; i++)
    api_set(o, series_names[i], api_real_array(cols[i], s->n), &bad);
  if (!bad && s->gas_temperature) /* thermal gas only */
    api_set(o, "gas_temperature", api_real_array(s->gas_temperature, s->n), &bad);
  if (!bad) {
    api_set(o, "analysed_first", json_integer((json_int_t)s->analysed_first), &bad);
    api_set(o, "analysed_last", json_integer((json_int_t)s->analysed_last), &bad);
  }
  return api_built(o, bad);
}

/* Runs one unit under one excitation. */
static int run_unit(const json_t *unit, const struct hsu_excitation *x, int spc,
                    const struct api_control *ctl, struct hsu_result *res, struct sim_err *err)
{
  struct hsu_params hp;
  if (api_unit_to_params(unit, &hp, err) < 0)
    return -1;
  struct api_progress_map map = {0};
  struct sim_control hc;
  map.lo = 0;
  map.hi = 100;
  api_hsu_control(ctl, &map, &hc);
  memset(res, 0, sizeof *res);
  if (hsu_run(&hp, x, spc, &hc, res, err) < 0) {
    api_err_prefix(err, "/inputs"); /* the core names fields relative to the inputs */
    return -1;
  }
  return 0;
}

/* run_unit of the inputs r's unit under their excitation (hsu-sine, hsu-fit of a run). */
static int run_inputs(const json_t *r, int spc, const struct api_control *ctl,
                      struct hsu_result *res, struct sim_err *err)
{
  double *tb = NULL, *zb = NULL;
  struct hsu_excitation x;
  int rc = exc_to_core(json_object_get(r, "excitation"), &x, &tb, &zb, err);
  if (rc >= 0)
    rc = run_unit(json_object_get(r, "unit"), &x, spc, ctl, res, err);
  free(tb);
  free(zb);
  return rc;
}

/* ---- hsu-sine */

static void hsu_sine_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  samples_limit(json_object_get(r, "excitation"),
                json_integer_value(json_object_get(r, "samples_per_cycle")),
                json_is_true(json_object_get(r, "series")), ptr, "samples_per_cycle", ctx);
}

static const struct api_field hsu_sine_fields[] = {
    {.name = "unit", .type = API_F_OBJECT, .obj = &api_obj_unit,
     .desc = "The unit (absent: preset paper-test-unit)."},
    {.name = "excitation", .type = API_F_OBJECT, .obj = &api_obj_excitation,
     .desc = "The rod motion.", .flags = API_REQ},
    {.name = "samples_per_cycle", .type = API_F_INTEGER, .unit = "-",
     .desc = "Output samples per period (t_k = k/(f spc)).", .def = "200", .min = 8,
     .max = 100000},
    {.name = "series", .type = API_F_BOOLEAN, .desc = "Include the time series in the result.",
     .def = "false"},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(hsu_sine_inputs, "hsu-sine", hsu_sine_fields, hsu_sine_check);

static json_t *hsu_sine_run(const json_t *r, const struct api_control *ctl, struct sim_err *err)
{
  int bad = 0;
  struct hsu_result res = {0};
  json_t *doc = NULL;
  int spc = (int)api_int(r, "samples_per_cycle", &bad);
  int series = api_bool(r, "series", &bad);
  if (bad) {
    sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved");
    return NULL;
  }
  if (run_inputs(r, spc, ctl, &res, err) < 0)
    goto cleanup;
  doc = json_object();
  bad = !doc;
  if (!bad) {
    api_set(doc, "summary", summary_json(&res.summary), &bad);
    api_set(doc, "warnings", warnings_json(&res.summary), &bad);
    if (series)
      api_set(doc, "series", series_json(&res.series), &bad);
    api_set(doc, "solver", api_solver_json(&res.solver), &bad);
    api_set(doc, "units", hsu_units(res.summary.has_gas_hysteresis), &bad);
    api_set(doc, "conventions", hsu_conventions(), &bad);
  }
  doc = api_result_built(doc, bad, err);
cleanup:
  hsu_result_free(&res);
  return doc;
}

/* Series columns t,z,velocity,force,p1,p2,pg,x, or the summary as one row. */
static int hsu_sine_csv(const json_t *result, struct api_buf *b)
{
  const json_t *s = json_object_get(result, "series");
  if (!s)
    return api_csv_summary(result, summary_names, b);
  api_csv_columns(b, s, series_names, "t");
  return 0;
}

const struct api_process api_proc_hsu_sine = {
    .id = "hsu-sine",
    .title = "HSU under a rod motion",
    .description = "One hydro-gas unit driven by a prescribed rod motion (MODEL 1.6): force, "
                   "pressures and the steady-state metrics of MODEL 1.7.",
    .inputs = &hsu_sine_inputs,
    .outputs_description =
        "{\"summary\": {compression_force_max, rebound_force_min, mid_stroke_force_compression, "
        "mid_stroke_force_rebound, spring_force_mid, damping_force_mid, "
        "dissipated_energy_per_cycle, equivalent_damping, equivalent_stiffness, min_pressure, "
        "max_pressure, max_jet_velocity, min_gas_volume_fraction, mean_dissipated_power}, "
        "\"warnings\": [{code, message, value, limit, chamber, time}] (MODEL 6.1), "
        "\"series\": {t, z, velocity, force, p1, p2, pg, x} (with series: true), \"solver\", "
        "\"units\", \"conventions\"}",
    .run = hsu_sine_run,
    .csv = hsu_sine_csv,
};

/* ---- hsu-sweep */

static void hsu_sweep_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  json_int_t c = json_integer_value(json_object_get(r, "cycles"));
  json_int_t s = json_integer_value(json_object_get(r, "settle_cycles"));
  long long spc = json_integer_value(json_object_get(r, "samples_per_cycle"));
  int series = json_is_true(json_object_get(r, "series"));
  size_t na = json_array_size(json_object_get(r, "amplitudes"));
  size_t nf = json_array_size(json_object_get(r, "frequencies"));
  char p[API_PTR_MAX];
  if (s >= c) {
    api_fmt(p, sizeof p, "%s/settle_cycles", ptr);
    api_ctx_error(ctx, p, "settle_cycles (%lld) must be below cycles (%lld)", (long long)s,
                  (long long)c);
    return;
  }
  if (na * nf > API_MAX_SWEEP_CASES) {
    api_fmt(p, sizeof p, "%s/frequencies", ptr);
    api_ctx_error(ctx, p, "%zu x %zu = %zu cases, over the limit of %d", na, nf, na * nf,
                  API_MAX_SWEEP_CASES);
    return;
  }
  double per_case = (double)c * (double)spc + 1;
  api_fmt(p, sizeof p, "%s/samples_per_cycle", ptr);
  if (per_case > API_MAX_HSU_SAMPLES)
    api_ctx_error(ctx, p, "each run would have %.0f output samples, over the limit of %d",
                  per_case, API_MAX_HSU_SAMPLES);
  else if (series && per_case * (double)(na * nf) > API_MAX_HSU_SERIES)
    api_ctx_error(ctx, p, "series of %.0f samples in all (%zu cases) are over the limit of %d "
                  "per document", per_case * (double)(na * nf), na * nf, API_MAX_HSU_SERIES);
}

static const struct api_field hsu_sweep_fields[] = {
    {.name = "unit", .type = API_F_OBJECT, .obj = &api_obj_unit,
     .desc = "The unit (absent: preset paper-test-unit)."},
    {.name = "amplitudes", .type = API_F_ARRAY, .unit = "m", .desc = "Rod amplitudes A.",
     .def = "[0.04, 0.06, 0.08, 0.10, 0.12]", .flags = API_MINX, .min = 0, .max = 10,
     .min_items = 1, .max_items = API_MAX_SWEEP_VALUES},
    {.name = "frequencies", .type = API_F_ARRAY, .unit = "Hz", .desc = "Frequencies f.",
     .def = "[0.5, 1, 1.5, 2, 2.5, 3, 4]", .flags = API_MINX, .min = 0, .max = 1000,
     .min_items = 1, .max_items = API_MAX_SWEEP_VALUES},
    {.name = "cycles", .type = API_F_INTEGER, .unit = "-", .desc = "Cycles simulated per run.",
     .def = "3", .min = 1, .max = 100000},
    {.name = "settle_cycles", .type = API_F_INTEGER, .unit = "-",
     .desc = "Leading cycles not analysed.", .def = "1", .min = 0, .max = 100000},
    {.name = "samples_per_cycle", .type = API_F_INTEGER, .unit = "-",
     .desc = "Output samples per period.", .def = "200", .min = 8, .max = 100000},
    {.name = "series", .type = API_F_BOOLEAN, .desc = "Include each case's time series.",
     .def = "false"},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(hsu_sweep_inputs, "hsu-sweep", hsu_sweep_fields, hsu_sweep_check);

static size_t hsu_sweep_count(const json_t *r)
{
  return json_array_size(json_object_get(r, "amplitudes")) *
         json_array_size(json_object_get(r, "frequencies"));
}

static json_t *hsu_sweep_case(const json_t *r, size_t i, const struct api_control *ctl,
                              struct sim_err *err)
{
  int bad = 0;
  size_t nf = json_array_size(json_object_get(r, "frequencies"));
  const json_t *a = json_array_get(json_object_get(r, "amplitudes"), i / nf);
  const json_t *f = json_array_get(json_object_get(r, "frequencies"), i % nf);
  struct hsu_excitation x = {.type = HSU_EXC_SINE};
  x.amplitude = json_number_value(a);
  x.frequency = json_number_value(f);
  x.cycles = (int)api_int(r, "cycles", &bad);
  x.settle_cycles = (int)api_int(r, "settle_cycles", &bad);
  int spc = (int)api_int(r, "samples_per_cycle", &bad);
  int series = api_bool(r, "series", &bad);
  if (bad || !a || !f) {
    sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved");
    return NULL;
  }
  struct hsu_result res = {0};
  struct sim_err cerr = {0};
  json_t *part = json_object();
  if (!part) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    return NULL;
  }
  api_set(part, "amplitude", json_real(x.amplitude), &bad);
  api_set(part, "frequency", json_real(x.frequency), &bad);
  if (run_unit(json_object_get(r, "unit"), &x, spc, ctl, &res, &cerr) < 0) {
    if (cerr.code == SIM_E_CANCELLED || cerr.code == SIM_E_TIMEOUT ||
        cerr.code == SIM_E_NOMEM || cerr.code == SIM_E_INTERNAL) {
      /* not a property of the case: the whole job stops */
      *err = cerr;
      json_decref(part);
      return NULL;
    }
    /* the case's excitation was built from the sweep's inputs: name those */
    char p[128] = "";
    if (strcmp(cerr.field, "/inputs/excitation/amplitude") == 0)
      api_fmt(p, sizeof p, "/inputs/amplitudes/%zu", i / nf);
    else if (strcmp(cerr.field, "/inputs/excitation/frequency") == 0)
      api_fmt(p, sizeof p, "/inputs/frequencies/%zu", i % nf);
    else if (strncmp(cerr.field, "/inputs/excitation/", 19) == 0)
      api_fmt(p, sizeof p, "/inputs/%.80s", cerr.field + 19);
    if (p[0])
      api_fmt(cerr.field, sizeof cerr.field, "%.95s", p);
    api_set(part, "error", api_problem_from_err(&cerr), &bad);
  } else {
    api_set(part, "summary", summary_json(&res.summary), &bad);
    api_set(part, "warnings", warnings_json(&res.summary), &bad);
    if (series)
      api_set(part, "series", series_json(&res.series), &bad);
    api_set(part, "solver", api_solver_json(&res.solver), &bad);
  }
  hsu_result_free(&res);
  return api_result_built(part, bad, err);
}

static json_t *hsu_sweep_merge(const json_t *r, json_t *parts, struct sim_err *err)
{
  (void)r;
  size_t i;
  json_t *p;
  int thermal = 0;
  json_array_foreach(parts, i, p) thermal |=
      json_object_get(json_object_get(p, "summary"), "gas_hysteresis_energy") != NULL;
  return api_cases_doc("cases", parts, 1, hsu_units(thermal), hsu_conventions(), err);
}

static void sweep_csv_header(struct api_buf *b)
{
  api_buf_printf(b, "amplitude,frequency");
  api_csv_names(b, summary_names, 1);
}

static void sweep_csv_row(struct api_buf *b, const json_t *c)
{
  static const char *const point[] = {"amplitude", "frequency", NULL};
  api_csv_members(b, c, point, 0);
  api_csv_members(b, json_object_get(c, "summary"), summary_names, 1);
}

static int hsu_sweep_csv(const json_t *result, struct api_buf *b)
{
  return api_cases_csv(result, "cases", sweep_csv_header, sweep_csv_row, b);
}

const struct api_process api_proc_hsu_sweep = {
    .id = "hsu-sweep",
    .title = "HSU amplitude x frequency sweep",
    .description = "The unit over amplitudes x frequencies (MODEL 1.8); the default is the "
                   "paper's 35-run test matrix. A failing case carries its problem document "
                   "instead of a summary; the others are still reported.",
    .inputs = &hsu_sweep_inputs,
    .outputs_description = "{\"cases\": [{\"amplitude\", \"frequency\", \"summary\" | \"error\", "
                           "\"warnings\", \"series\" (with series: true), \"solver\"}], \"failed_cases\", "
                           "\"warned_cases\", "
                           "\"units\", \"conventions\"} in amplitude-major order",
    .case_count = hsu_sweep_count,
    .run_case = hsu_sweep_case,
    .merge = hsu_sweep_merge,
    .csv = hsu_sweep_csv,
};

/* ---- hsu-fit */

static void fit_data_check(json_t *d, const char *ptr, struct api_ctx *ctx)
{
  size_t nz = json_array_size(json_object_get(d, "z"));
  size_t nf = json_array_size(json_object_get(d, "force"));
  if (nz != nf) {
    char p[API_PTR_MAX];
    api_fmt(p, sizeof p, "%s/force", ptr);
    api_ctx_error(ctx, p, "force has %zu values but z has %zu: one force per displacement", nf,
                  nz);
  }
}

static const struct api_field fit_data_fields[] = {
    {.name = "z", .type = API_F_ARRAY, .unit = "m",
     .desc = "Rod displacements (compression +).", .flags = API_REQ, .min = -10, .max = 10,
     .min_items = 2, .max_items = API_MAX_HSU_RECORD},
    {.name = "force", .type = API_F_ARRAY, .unit = "N",
     .desc = "Forces at those displacements (positive resisting compression).",
     .flags = API_REQ, .min = -1e9, .max = 1e9, .min_items = 2,
     .max_items = API_MAX_HSU_RECORD},
    {.name = NULL}};

static const struct api_object fit_data = {
    .name = "data",
    .desc = "Force-displacement points to fit (e.g. a rig record).",
    .fields = fit_data_fields,
    .check = fit_data_check,
};

static void hsu_fit_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  char p[API_PTR_MAX];
  const json_t *data = json_object_get(r, "data");
  json_int_t degree = json_integer_value(json_object_get(r, "degree"));
  if (data) {
    const char *other = json_object_get(r, "unit") ? "unit"
                        : json_object_get(r, "excitation") ? "excitation"
                                                           : NULL;
    if (other) {
      api_fmt(p, sizeof p, "%s/%s", ptr, other);
      api_ctx_error(ctx, p, "give either data or unit + excitation, not both");
      return;
    }
    size_t n = json_array_size(json_object_get(data, "z"));
    if ((json_int_t)n <= degree) {
      api_fmt(p, sizeof p, "%s/data/z", ptr);
      api_ctx_error(ctx, p, "%zu points cannot determine a degree-%lld polynomial (need more "
                    "than %lld)", n, (long long)degree, (long long)degree);
    }
    return;
  }
  const json_t *exc = json_object_get(r, "excitation");
  if (!exc) {
    api_fmt(p, sizeof p, "%s/excitation", ptr);
    api_ctx_error(ctx, p, "excitation is required (or give data)");
    return;
  }
  if (!json_object_get(r, "unit")) {
    api_fmt(p, sizeof p, "%s/unit", ptr);
    json_t *u = api_resolve_object(&api_obj_unit, NULL, NULL, p, ctx);
    if (u)
      json_object_set_new(r, "unit", u);
    /* keep the documented order unit, excitation, ...: rebuild */
    json_t *copy = json_deep_copy(r);
    json_object_clear(r);
    json_object_set(r, "unit", json_object_get(copy, "unit"));
    const char *key;
    json_t *val;
    json_object_foreach(copy, key, val) if (strcmp(key, "unit") != 0)
        json_object_set(r, key, val);
    json_decref(copy);
  }
  samples_limit(exc, json_integer_value(json_object_get(r, "samples_per_cycle")), 0, ptr,
                "samples_per_cycle", ctx);
}

static const struct api_field hsu_fit_fields[] = {
    {.name = "unit", .type = API_F_OBJECT, .obj = &api_obj_unit, .flags = API_OPT,
     .desc = "The unit to run (with excitation; absent: paper-test-unit)."},
    {.name = "excitation", .type = API_F_OBJECT, .obj = &api_obj_excitation, .flags = API_OPT,
     .desc = "The rod motion of the run to fit (required unless data is given)."},
    {.name = "data", .type = API_F_OBJECT, .obj = &fit_data, .flags = API_OPT,
     .desc = "Points to fit instead of a run."},
    {.name = "degree", .type = API_F_INTEGER, .unit = "-", .desc = "Polynomial degree N.",
     .def = "4", .min = 1, .max = HSU_FIT_MAX_DEGREE},
    {.name = "samples_per_cycle", .type = API_F_INTEGER, .unit = "-",
     .desc = "Output samples per period of the run.", .def = "200", .min = 8, .max = 100000},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(hsu_fit_inputs, "hsu-fit", hsu_fit_fields, hsu_fit_check);

static json_t *hsu_fit_run(const json_t *r, const struct api_control *ctl, struct sim_err *err)
{
  int bad = 0;
  double *z = NULL, *f = NULL;
  size_t n = 0, nf = 0;
  struct hsu_result res = {0};
  struct hsu_fit fit;
  json_t *doc = NULL;
  int have_run = 0;
  int degree = (int)api_int(r, "degree", &bad);
  const json_t *data = json_object_get(r, "data");
  if (bad) {
    sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved");
    return NULL;
  }
  if (data) {
    z = api_num_array(data, "z", &n, &bad);
    f = api_num_array(data, "force", &nf, &bad);
    if (bad || n != nf) {
      sim_err_set(err, bad == 2 ? SIM_E_NOMEM : SIM_E_INTERNAL, "/inputs/data", "bad data");
      goto cleanup;
    }
    if (hsu_fit_poly(z, f, n, degree, &fit, err) < 0) {
      api_err_prefix(err, "/inputs");
      goto cleanup;
    }
  } else {
    int spc = (int)api_int(r, "samples_per_cycle", &bad);
    if (run_inputs(r, spc, ctl, &res, err) < 0)
      goto cleanup;
    have_run = 1;
    size_t a = res.series.analysed_first, b = res.series.analysed_last;
    if (b >= res.series.n || a > b) {
      sim_err_set(err, SIM_E_INTERNAL, "", "run has no analysed window");
      goto cleanup;
    }
    n = b - a + 1;
    if (hsu_fit_poly(res.series.z + a, res.series.force + a, n, degree, &fit, err) < 0) {
      /* the points came from the run, not from a data member */
      api_fmt(err->field, sizeof err->field, "/inputs/excitation");
      goto cleanup;
    }
  }
  doc = json_object();
  bad = !doc;
  if (!bad) {
    api_set(doc, "coefficients", api_real_array(fit.a, (size_t)fit.degree + 1), &bad);
    if (fit.degree == 4)
      api_set(doc, "paper_form",
              json_pack("{s:o, s:o, s:o, s:o, s:o}", "c1", api_real(fit.a[4]), "c2",
                        api_real(-fit.a[3]), "c3", api_real(fit.a[2]), "c4", api_real(-fit.a[1]),
                        "c5", api_real(fit.a[0])),
              &bad);
    api_set(doc, "r2", api_real(fit.r2), &bad);
    api_set(doc, "rms_residual", api_real(fit.rms_residual), &bad);
    api_set(doc, "points", json_integer((json_int_t)n), &bad);
    {
      /* MODEL 6.4: the displacements fitted on, for an hsu_polynomial suspension's range */
      const double *zz = have_run ? res.series.z + res.series.analysed_first : z;
      double lo = zz[0], hi = zz[0];
      for (size_t k = 1; k < n; k++) {
        lo = fmin(lo, zz[k]);
        hi = fmax(hi, zz[k]);
      }
      api_set(doc, "range", json_pack("[o, o]", api_real(lo), api_real(hi)), &bad);
    }
    api_set(doc, "source", json_string(have_run ? "run" : "data"), &bad);
    if (have_run) {
      /* the points the fit was made on (the run's analysed samples), to plot the curve over
       * them; a fit of given data has its points in the inputs already */
      size_t a0 = res.series.analysed_first;
      api_set(doc, "data",
              json_pack("{s:o, s:o}", "z", api_real_array(res.series.z + a0, n), "force",
                        api_real_array(res.series.force + a0, n)),
              &bad);
      api_set(doc, "solver", api_solver_json(&res.solver), &bad);
      api_set(doc, "warnings", warnings_json(&res.summary), &bad);
    }
    api_set(doc, "units",
            json_pack("{s:s, s:s, s:s, s:s, s:s}", "coefficients",
                      "a_k in N/m^k (F in N, z in m)", "paper_form",
                      "F = c1 d^4 - c2 d^3 + c3 d^2 - c4 d + c5, d in m, F in N", "rms_residual",
                      "N", "r2", "-", "data", "z in m, force in N"),
            &bad);
    api_set(doc, "conventions", hsu_conventions(), &bad);
  }
  doc = api_result_built(doc, bad, err);
cleanup:
  hsu_result_free(&res);
  free(z);
  free(f);
  return doc;
}

static int hsu_fit_csv(const json_t *result, struct api_buf *b)
{
  const json_t *c = json_object_get(result, "coefficients");
  if (!json_is_array(c))
    return -1;
  api_buf_printf(b, "k,coefficient\n");
  size_t i;
  const json_t *v;
  json_array_foreach(c, i, v)
  {
    api_buf_printf(b, "%zu,", i);
    api_csv_value(b, v);
    api_buf_printf(b, "\n");
  }
  return 0;
}

const struct api_process api_proc_hsu_fit = {
    .id = "hsu-fit",
    .title = "HSU force-displacement polynomial fit",
    .description = "Least-squares polynomial of the force against the rod displacement "
                   "(MODEL 1.9), of a run (unit + excitation, analysed samples) or of given "
                   "data {z, force}.",
    .inputs = &hsu_fit_inputs,
    .outputs_description = "{\"coefficients\": [a0..aN], \"paper_form\": {c1..c5} (degree 4), "
                           "\"r2\", \"rms_residual\", \"points\", \"range\": [z_min, z_max] "
                           "(m, the displacements fitted on: an hsu_polynomial's range), "
                           "\"source\", \"units\"}",
    .run = hsu_fit_run,
    .csv = hsu_fit_csv,
};
