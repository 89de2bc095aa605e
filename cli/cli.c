/*
 * cli.c - the `hsusim` command line: run job documents, list presets and processes, print
 * schemas and field tables, and the two canned studies: `paper` (the paper's 35-run test
 * matrix, process hsu-sweep with its defaults) and `compare` (conventional versus hydro-gas
 * BMP-1 on a sine road and an ISO 8608 road, and their frequency responses).
 *
 * Exit status: 0 ok; 1 a run failed (problem document on stdout, one line on stderr);
 * 2 invalid input or usage (problem document on stdout for invalid jobs).
 * `run` writes exactly api_dumps(api_execute(resolved inputs)) and a newline, so its bytes are
 * the server's result document for the same job.
 */
#include "cli.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "api.h"
#include "api_internal.h" /* api_vehicle_to_core: the linearised vehicle of compare */

#ifndef HSUSIM_VERSION
#define HSUSIM_VERSION "0.1.0"
#endif

static const char usage[] =
    "usage: hsusim COMMAND [ARGS]\n"
    "  run [--csv] [--jobs N] JOB.json|-\n"
    "                           run a job {\"process\", \"inputs\"}; print the result document\n"
    "                           (or its table as CSV); exit 0 ok, 1 run failed, 2 invalid.\n"
    "                           A job made of cases (study, hsu-sweep, ...) runs them on N\n"
    "                           threads (default: every core); progress on a terminal\n"
    "  resolve JOB.json|-       print the job's fully resolved inputs\n"
    "  resolve-set SET.json|-   resolve a parameter set {\"kind\", \"name\", \"values\"} as the\n"
    "                           server stores it (values may start from a preset)\n"
    "  processes                list the processes (JSON)\n"
    "  describe PROCESS         the OGC process description (JSON)\n"
    "  schema [--ogc] PROCESS   JSON Schema of the process inputs (draft 2020-12; --ogc: OGC's\n"
    "                           schema dialect)\n"
    "  presets                  list the presets, resolved (JSON)\n"
    "  fields                   the field tables of every object and process (markdown)\n"
    "  paper [UNIT_PRESET]      the paper's 35-run test matrix (hsu-sweep defaults), as a table\n"
    "                           (UNIT_PRESET e.g. paper-test-unit-valved; default\n"
    "                           paper-test-unit)\n"
    "  compare                  conventional vs hydro-gas BMP-1: sine and ISO 8608 roads,\n"
    "                           frequency response, ride-limiting speeds\n"
    "  rig-import FILE.csv ...  a rig's CSV export as a rig_data parameter set (JSON);\n"
    "                           options: hsusim rig-import --help\n"
    "  --help, --version\n";

static void print_doc(FILE *out, const json_t *doc)
{
  char *s = api_dumps(doc);
  if (s) {
    fputs(s, out);
    fputc('\n', out);
    free(s);
  }
}

/* Invalid job: problem document on out, one line on err; returns 2. */
static int invalid(FILE *out, FILE *err, json_t *errors)
{
  json_t *p = api_problem_invalid(errors);
  if (p) {
    fprintf(err, "hsusim: invalid job: %s\n", json_string_value(json_object_get(p, "detail")));
    print_doc(out, p);
    json_decref(p);
  }
  return 2;
}

static int invalid1(FILE *out, FILE *err, const char *ptr, const char *msg)
{
  return invalid(out, err, json_pack("[{s:s, s:s}]", "pointer", ptr, "message", msg));
}

/* Failed run: problem document on out, one line on err; returns 1 (2 if the core found the
 * inputs invalid). */
static int failed(FILE *out, FILE *err, const struct sim_err *e)
{
  json_t *p = api_problem_from_err(e);
  fprintf(err, "hsusim: run failed (%s): %s%s%s\n", sim_err_name(e->code), e->field,
          e->field[0] ? ": " : "", e->text);
  if (p) {
    print_doc(out, p);
    json_decref(p);
  }
  return e->code == SIM_E_INVALID || e->code == SIM_E_LIMIT ? 2 : 1;
}

/* Parses and resolves a job file: returns the resolved inputs and *process, or NULL after
 * printing the problem (exit status in *rc). */
static json_t *load_job(const char *path, const char **process, json_t **job_out, FILE *out,
                        FILE *err, int *rc)
{
  size_t len = 0;
  char *text = cli_read_file(path, "hsusim", &len, err);
  *job_out = NULL;
  if (!text) {
    *rc = 2;
    return NULL;
  }
  json_error_t je;
  json_t *job = json_loadb(text, len, JSON_REJECT_DUPLICATES, &je);
  free(text);
  if (!job) {
    char msg[300];
    api_fmt(msg, sizeof msg, "malformed JSON at line %d, column %d: %s", je.line, je.column,
             je.text);
    *rc = invalid1(out, err, "", msg);
    return NULL;
  }
  if (!json_is_object(job)) {
    json_decref(job);
    *rc = invalid1(out, err, "", "a job is an object {\"process\": ID, \"inputs\": {...}}");
    return NULL;
  }
  json_t *errors = json_array();
  const char *key;
  json_t *val;
  json_object_foreach(job, key, val)
  {
    if (strcmp(key, "process") == 0 || strcmp(key, "inputs") == 0 || strcmp(key, "tags") == 0)
      continue;
    char p[200], m[240];
    api_ptr_member(p, sizeof p, "", key);
    api_fmt(m, sizeof m, "unknown job member \"%s\" (a job has process, inputs, tags)", key);
    json_array_append_new(errors, json_pack("{s:s, s:s}", "pointer", p, "message", m));
  }
  const char *proc = json_string_value(json_object_get(job, "process"));
  if (!proc)
    json_array_append_new(errors, json_pack("{s:s, s:s}", "pointer", "/process", "message",
                                            "process is required (a process id string)"));
  if (json_array_size(errors)) {
    json_decref(job);
    *rc = invalid(out, err, errors);
    return NULL;
  }
  json_decref(errors);
  json_t *perr = NULL;
  json_t *resolved = api_inputs_resolve(proc, json_object_get(job, "inputs"), NULL, &perr);
  if (!resolved) {
    json_decref(job);
    *rc = invalid(out, err, perr);
    return NULL;
  }
  *process = proc; /* borrowed from job */
  *job_out = job;
  return resolved;
}

static int cmd_run(int argc, char **argv, FILE *out, FILE *err, int resolve_only)
{
  int csv = 0;
  int jobs = cli_default_jobs();
  const char *path = NULL;
  for (int i = 0; i < argc; i++) {
    if (strcmp(argv[i], "--csv") == 0 && !resolve_only) {
      csv = 1;
    } else if (strcmp(argv[i], "--jobs") == 0 && !resolve_only) {
      char *end = NULL;
      long n = i + 1 < argc ? strtol(argv[i + 1], &end, 10) : 0;
      if (!end || *end || n < 1 || n > 256) {
        fprintf(err, "hsusim: --jobs takes a thread count from 1 to 256\n");
        return 2;
      }
      jobs = (int)n;
      i++;
    } else if (!path)
      path = argv[i];
    else {
      fputs(usage, err);
      return 2;
    }
  }
  if (!path) {
    fputs(usage, err);
    return 2;
  }
  int rc = 0;
  const char *process = NULL;
  json_t *job = NULL;
  json_t *resolved = load_job(path, &process, &job, out, err, &rc);
  if (!resolved)
    return rc;
  if (resolve_only) {
    print_doc(out, resolved);
    json_decref(resolved);
    json_decref(job);
    return 0;
  }
  struct sim_err e = {0};
  FILE *tty = isatty(fileno(err)) ? err : NULL;
  json_t *result = cli_execute(process, resolved, jobs, tty, &e);
  if (!result) {
    rc = failed(out, err, &e);
  } else if (csv) {
    size_t len = 0;
    char *text = api_result_to_csv(process, result, &len);
    if (!text) {
      fprintf(err, "hsusim: the %s result has no table\n", process);
      rc = 1;
    } else {
      fwrite(text, 1, len, out);
      free(text);
    }
  } else {
    print_doc(out, result);
  }
  json_decref(result);
  json_decref(resolved);
  json_decref(job);
  return rc;
}

/* `resolve-set`: a parameter-set body resolved offline (what POST /parameter-sets stores). */
static int cmd_resolve_set(int argc, char **argv, FILE *out, FILE *err)
{
  if (argc != 1) {
    fputs(usage, err);
    return 2;
  }
  size_t len = 0;
  char *text = cli_read_file(argv[0], "hsusim", &len, err);
  if (!text)
    return 2;
  json_error_t je;
  json_t *body = json_loadb(text, len, JSON_REJECT_DUPLICATES, &je);
  free(text);
  if (!json_is_object(body)) {
    char msg[300];
    api_fmt(msg, sizeof msg, "a parameter set is an object {\"kind\", \"name\", \"values\"}%s%s",
             body ? "" : ": ", body ? "" : je.text);
    json_decref(body);
    return invalid1(out, err, "", msg);
  }
  json_t *errors = NULL;
  json_t *r = api_parameter_set_resolve(json_string_value(json_object_get(body, "kind")),
                                        json_object_get(body, "values"), NULL, &errors);
  int rc = 0;
  if (!r) {
    rc = invalid(out, err, errors);
  } else {
    json_t *doc = json_pack("{s:O, s:O, s:o}", "kind", json_object_get(body, "kind"), "name",
                            json_object_get(body, "name") ? json_object_get(body, "name")
                                                          : json_null(),
                            "values", r);
    print_doc(out, doc);
    json_decref(doc);
  }
  json_decref(body);
  return rc;
}

/* Resolves and runs a built-in job (inputs as JSON text) with its cases on every core
 * (cli_execute: the bytes of api_execute); NULL after printing the failure. */
static json_t *run_builtin(const char *process, const char *inputs_json, FILE *out, FILE *err,
                           int *rc)
{
  json_t *in = json_loads(inputs_json, 0, NULL);
  json_t *perr = NULL;
  json_t *resolved = in ? api_inputs_resolve(process, in, NULL, &perr) : NULL;
  json_decref(in);
  if (!resolved) {
    *rc = invalid(out, err, perr ? perr : json_array());
    return NULL;
  }
  struct sim_err e = {0};
  json_t *r = cli_execute(process, resolved, cli_default_jobs(), NULL, &e);
  json_decref(resolved);
  if (!r)
    *rc = failed(out, err, &e);
  return r;
}

static double num(const json_t *o, const char *k)
{
  const json_t *v = json_object_get(o, k);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

static int cmd_paper(const char *preset, FILE *out, FILE *err)
{
  int rc = 0;
  char inputs[200] = "{}";
  if (preset) {
    /* the preset name goes into a JSON string: build it with jansson, never by hand */
    json_t *in = json_pack("{s:{s:s}}", "unit", "preset", preset);
    char *txt = in ? json_dumps(in, JSON_COMPACT) : NULL;
    json_decref(in);
    if (!txt || strlen(txt) >= sizeof inputs) {
      free(txt);
      fprintf(err, "hsusim paper: bad unit preset name\n");
      return 2;
    }
    snprintf(inputs, sizeof inputs, "%s", txt);
    free(txt);
  }
  json_t *r = run_builtin("hsu-sweep", inputs, out, err, &rc);
  if (!r)
    return rc;
  fprintf(out, "hsusim paper: the paper's 35-run test matrix, unit %s%s, "
               "3 cycles, the last 2 analysed\n", preset ? preset : "paper-test-unit",
          preset ? "" : " (MODEL 1.5)");
  fprintf(out, "(z positive = compression; forces positive resisting compression; "
               "min pressure below 0: the pure-oil equations have left physics)\n"
               "warnings (MODEL 6.1): C cavitation, P pressure over rating, J jet velocity, "
               "G gas overcompression, H heating; a row with a letter is outside what the "
               "unit's oil and steel do\n\n");
  fprintf(out, "%7s %6s %12s %12s %10s %12s %12s %10s %10s %8s  %s\n", "A [mm]", "f [Hz]",
          "Fc,max [kN]", "Fr,min [kN]", "E [J]", "c_eq [kNs/m]", "k_eq [kN/m]", "pmin [MPa]",
          "pmax [MPa]", "jet [m/s]", "warnings");
  size_t warned = 0;
  size_t i;
  const json_t *c;
  json_array_foreach(json_object_get(r, "cases"), i, c)
  {
    const json_t *s = json_object_get(c, "summary");
    double a = num(c, "amplitude"), f = num(c, "frequency");
    if (!s) {
      const json_t *e = json_object_get(c, "error");
      fprintf(out, "%7.0f %6.2f  failed: %s: %s\n", a * 1e3, f,
              json_string_value(json_object_get(e, "error")),
              json_string_value(json_object_get(e, "detail")));
      continue;
    }
    /* one letter per warning code, in the order of MODEL 6.1 */
    static const char *const codes[] = {"cavitation", "pressure_over_rating", "jet_velocity",
                                        "gas_overcompression", "heating"};
    char flags[8] = "";
    size_t nfl = 0, k;
    const json_t *w;
    for (int q = 0; q < 5; q++) {
      json_array_foreach(json_object_get(c, "warnings"), k, w)
      {
        const char *code = json_string_value(json_object_get(w, "code"));
        if (code && strcmp(code, codes[q]) == 0) {
          flags[nfl++] = "CPJGH"[q];
          break;
        }
      }
    }
    flags[nfl] = '\0';
    warned += nfl > 0;
    fprintf(out, "%7.0f %6.2f %12.3f %12.3f %10.2f %12.3f %12.3f %10.3f %10.3f %8.1f  %s\n",
            a * 1e3, f, num(s, "compression_force_max") / 1e3,
            num(s, "rebound_force_min") / 1e3, num(s, "dissipated_energy_per_cycle"),
            num(s, "equivalent_damping") / 1e3, num(s, "equivalent_stiffness") / 1e3,
            num(s, "min_pressure") / 1e6, num(s, "max_pressure") / 1e6,
            num(s, "max_jet_velocity"), nfl ? flags : "-");
  }
  fprintf(out, "\n%lld of %zu runs failed; %zu carry a warning (hsusim run --csv on an "
               "hsu-sweep job lists them, the JSON result explains each)\n",
          (long long)json_integer_value(json_object_get(r, "failed_cases")),
          json_array_size(json_object_get(r, "cases")), warned);
  json_decref(r);
  return 0;
}

/* The compare study's roads (documented in docs/parts/api-cli.md). */
static const char compare_sine[] =
    "{\"vehicles\": [{\"name\": \"conventional\", \"preset\": \"bmp1-torsion-bar\"},"
    " {\"name\": \"hydro-gas\", \"preset\": \"bmp1-station-unit\"}],"
    " \"road\": {\"type\": \"sine\", \"amplitude\": 0.05, \"wavelength\": 10, \"speed\": 10},"
    " \"duration\": 20, \"analysis_start\": 10}";
static const char compare_iso[] =
    "{\"vehicles\": [{\"name\": \"conventional\", \"preset\": \"bmp1-torsion-bar\"},"
    " {\"name\": \"hydro-gas\", \"preset\": \"bmp1-station-unit\"}],"
    " \"road\": {\"type\": \"iso8608\", \"class\": \"C\", \"speed\": 10, \"seed\": 1},"
    " \"duration\": 20, \"analysis_start\": 5}";
static const char fr_conv[] = "{\"vehicle\": {\"preset\": \"bmp1-torsion-bar\"}, \"speed\": 10}";
static const char fr_hg[] = "{\"vehicle\": {\"preset\": \"bmp1-station-unit\"}, \"speed\": 10}";

static const struct {
  const char *name, *unit;
  double scale;
} compare_metrics[] = {
    {"body_displacement_rms", "mm", 1e3},     {"body_displacement_peak", "mm", 1e3},
    {"body_acceleration_rms", "m/s^2", 1},    {"body_acceleration_peak", "m/s^2", 1},
    {"pitch_angle_rms", "mrad", 1e3},         {"pitch_angle_peak", "mrad", 1e3},
    {"pitch_acceleration_rms", "rad/s^2", 1}, {"seat_acceleration_rms", "m/s^2", 1},
    {"seat_acceleration_wk_rms", "m/s^2", 1}, {"seat_vdv", "m/s^1.75", 1},
    {"seat_absorbed_power", "W", 1},          {"pitch_acceleration_we_rms", "rad/s^2", 1},
    {"liftoff_count", "-", 1},
};

/* The third vehicle of compare (issue 13): torsion bars with each hsu station's linearised
 * rate k_i (MODEL 3's quasi-static stiffness at its automatic charge) and a linear damper per
 * station, c_i = P_i/v_i^2, the damper that dissipates the unit's mean power P_i of the same
 * run at that run's RMS deflection velocity v_i (equal energy per unit time, hence per cycle,
 * at the RMS deflection velocity). Returns the ride job's inputs (new reference) for the road
 * and window of the compare inputs `cmp_inputs` and the compare result `r` (hydro-gas =
 * results[1]), with k and c written to *k, *c; NULL after printing a failure. */
static json_t *linearised_inputs(const char *cmp_inputs, const json_t *r, double *k, double *c,
                                 FILE *err)
{
  json_t *ci = json_loads(cmp_inputs, 0, NULL), *perr = NULL, *res = NULL, *job = NULL;
  json_t *vin = json_pack("{s:{s:s}, s:{s:s}}", "vehicle", "preset", "bmp1-station-unit", "road",
                          "type", "flat");
  json_t *rv = vin ? api_inputs_resolve("ride", vin, NULL, &perr) : NULL;
  struct ride_vehicle v;
  struct sim_err e = {0};
  const json_t *st = json_object_get(json_array_get(json_object_get(r, "results"), 1), "stations");
  size_t n = json_array_size(st);
  if (!ci || !rv || api_vehicle_to_core(json_object_get(rv, "vehicle"), &v, &e) < 0 ||
      ride_hsu_linear_rates(&v, k, &e) < 0 || n != (size_t)v.n_stations) {
    fprintf(err, "hsusim compare: the linearised vehicle: %s\n", e.text[0] ? e.text : "failed");
    goto cleanup;
  }
  json_t *ka = json_array(), *cda = json_array();
  for (size_t i = 0; i < n; i++) {
    const json_t *s = json_array_get(st, i);
    double P = json_number_value(json_object_get(s, "mean_dissipated_power"));
    double vr = json_number_value(json_object_get(s, "deflection_velocity_rms"));
    c[i] = vr > 0 ? P / (vr * vr) : 0.0;
    json_array_append_new(ka, json_real(k[i]));
    json_array_append_new(cda, json_real(c[i] > 0 ? c[i] : 0.0));
  }
  job = json_pack("{s:{s:s, s:{s:s, s:o, s:o}}, s:O, s:O, s:O}", "vehicle", "preset", "bmp1",
                  "suspension", "type", "torsion_bar", "stiffness", ka, "damping", cda, "road",
                  json_object_get(ci, "road"), "duration", json_object_get(ci, "duration"),
                  "analysis_start", json_object_get(ci, "analysis_start"));
  res = job;
cleanup:
  json_decref(ci);
  json_decref(vin);
  json_decref(rv);
  json_decref(perr);
  return res;
}

static void compare_table(FILE *out, const char *title, const json_t *r, const json_t *lin)
{
  const json_t *a = json_array_get(json_object_get(r, "results"), 0);
  const json_t *b = json_array_get(json_object_get(r, "results"), 1);
  fprintf(out, "%s\n", title);
  for (int k = 0; k < 2; k++) {
    const json_t *x = k ? b : a;
    const json_t *e = json_object_get(x, "error");
    if (e)
      fprintf(out, "  %s: run failed: %s\n", json_string_value(json_object_get(x, "name")),
              json_string_value(json_object_get(e, "detail")));
  }
  const json_t *sa = json_object_get(a, "summary"), *sb = json_object_get(b, "summary");
  const json_t *sl = json_object_get(lin, "summary");
  fprintf(out, "  %-28s %-9s %14s %14s %10s %14s %10s\n", "metric", "unit", "conventional",
          "hydro-gas", "ratio h/c", "linearised", "ratio l/c");
  for (size_t i = 0; i < sizeof compare_metrics / sizeof compare_metrics[0]; i++) {
    double va = num(sa, compare_metrics[i].name) * compare_metrics[i].scale;
    double vb = num(sb, compare_metrics[i].name) * compare_metrics[i].scale;
    double vl = num(sl, compare_metrics[i].name) * compare_metrics[i].scale;
    if (va != 0)
      fprintf(out, "  %-28s %-9s %14.5g %14.5g %10.3f %14.5g %10.3f\n", compare_metrics[i].name,
              compare_metrics[i].unit, va, vb, vb / va, vl, vl / va);
    else
      fprintf(out, "  %-28s %-9s %14.5g %14.5g %10s %14.5g %10s\n", compare_metrics[i].name,
              compare_metrics[i].unit, va, vb, "-", vl, "-");
  }
  fprintf(out, "\n");
}

/* Runs the linearised vehicle for one compare road (k, c: its rates and dampers). */
static json_t *run_linearised(const char *cmp_inputs, const json_t *r, double *k, double *c,
                              FILE *out, FILE *err, int *rc)
{
  json_t *in = linearised_inputs(cmp_inputs, r, k, c, err);
  char *txt = in ? json_dumps(in, JSON_COMPACT) : NULL;
  json_decref(in);
  if (!txt) {
    *rc = 1;
    return NULL;
  }
  json_t *res = run_builtin("ride", txt, out, err, rc);
  free(txt);
  return res;
}

static void print_linearised(FILE *out, const double *k, const double *c)
{
  fprintf(out, "  linearised vehicle: torsion bars k_i = each hydro-gas unit's quasi-static rate "
               "(MODEL 3), dampers c_i = P_i/v_i^2 (the unit's mean dissipated power in this "
               "run over its RMS deflection velocity squared)\n  %-10s", "k [kN/m]");
  for (int i = 0; i < 6; i++)
    fprintf(out, " %9.2f", k[i] / 1e3);
  fprintf(out, "\n  %-10s", "c [kNs/m]");
  for (int i = 0; i < 6; i++)
    fprintf(out, " %9.2f", c[i] / 1e3);
  fprintf(out, "\n\n");
}

/* The compare study's ride limits: ride-limit's default curve points (MODEL 4) for each
 * vehicle, on a 150 m course (the RMS measured over it) and a coarser speed grid than the
 * process default (2..20 m/s in steps of 2, bisection to 0.25 m/s): the full default study of
 * the hydro-gas vehicle costs minutes of CPU at MODEL 5's converged tolerances, this one a
 * fraction (docs/parts/ride-limit.md). */
#define LIMIT_COMPARE_STUDY \
  "\"course_length\": 150, \"speeds\": [2, 4, 6, 8, 10, 12, 14, 16, 18, 20], " \
  "\"speed_tolerance\": 0.25}"
#define LIMIT_COMPARE_TOL 0.25
static const char limit_conv[] =
    "{\"vehicle\": {\"preset\": \"bmp1-torsion-bar\"}, " LIMIT_COMPARE_STUDY;
static const char limit_hg[] =
    "{\"vehicle\": {\"preset\": \"bmp1-station-unit\"}, " LIMIT_COMPARE_STUDY;

/* A limit speed for the table: the number, or "-" (min_speed: none); max_speed marked "+"
 * (the limit is the largest listed speed, the vehicle may ride faster still). */
static void limit_cell(char *buf, size_t n, const json_t *pt)
{
  const json_t *v = json_object_get(pt, "limit_speed");
  const char *lb = json_string_value(json_object_get(pt, "limited_by"));
  if (!json_is_number(v))
    snprintf(buf, n, "-");
  else
    snprintf(buf, n, "%.2f%s", json_number_value(v), lb && strcmp(lb, "max_speed") == 0 ? "+" : "");
}

/* Prints one curve of both vehicles and the one-line verdict: which rides faster where. A
 * point counts as a tie when both limit speeds are within one speed_tolerance (the search's
 * resolution) or both reach max_speed. */
static void limit_curve(FILE *out, const char *curve, const char *xname, const char *xunit /* " m" */,
                        const json_t *lc, const json_t *lh, double tol)
{
  const json_t *a = json_object_get(lc, curve), *b = json_object_get(lh, curve);
  fprintf(out, "  %-12s %16s %16s\n", xname, "conventional", "hydro-gas");
  char faster_h[256] = "", faster_c[256] = "", tie[256] = "";
  for (size_t i = 0; i < json_array_size(a) && i < json_array_size(b); i++) {
    const json_t *pa = json_array_get(a, i), *pb = json_array_get(b, i);
    double x = json_number_value(json_object_get(pa, xname));
    char ca[32], cb[32];
    limit_cell(ca, sizeof ca, pa);
    limit_cell(cb, sizeof cb, pb);
    fprintf(out, "  %-12.4g %16s %16s\n", x, ca, cb);
    const json_t *va = json_object_get(pa, "limit_speed"), *vb = json_object_get(pb, "limit_speed");
    double sa = json_is_number(va) ? json_number_value(va) : 0.0;
    double sb = json_is_number(vb) ? json_number_value(vb) : 0.0;
    char *dst = fabs(sa - sb) < tol ? tie : (sb > sa ? faster_h : faster_c);
    size_t len = strlen(dst);
    snprintf(dst + len, 256 - len, "%s%.4g", len ? ", " : "", x);
  }
  fprintf(out, "  %s: hydro-gas rides faster at %s%s%s%s; conventional at %s%s%s%s; "
               "equal (within %.3g m/s) at %s%s%s%s\n\n",
          curve, faster_h[0] ? xname : "no point", faster_h[0] ? " " : "", faster_h,
          faster_h[0] ? xunit : "", faster_c[0] ? xname : "no point", faster_c[0] ? " " : "",
          faster_c, faster_c[0] ? xunit : "", tol, tie[0] ? xname : "no point",
          tie[0] ? " " : "", tie, tie[0] ? xunit : "");
}

/* One road of the comparison: the two vehicles (ride-compare) and the linearised third, their
 * table and the linearised rates. 0, or -1 with *rc set (the error printed on err). */
static int compare_road(FILE *out, FILE *err, const char *inputs, const char *title, int *rc)
{
  double k[RIDE_MAX_STATIONS] = {0}, c[RIDE_MAX_STATIONS] = {0};
  json_t *r = run_builtin("ride-compare", inputs, out, err, rc);
  json_t *l = r ? run_linearised(inputs, r, k, c, out, err, rc) : NULL;
  int ok = l != NULL;
  if (ok) {
    compare_table(out, title, r, l);
    print_linearised(out, k, c);
  }
  json_decref(l);
  json_decref(r);
  return ok ? 0 : -1;
}

static int cmd_compare(FILE *out, FILE *err)
{
  int rc = 0;
  json_t *fc = NULL, *fh = NULL, *lc = NULL, *lh = NULL;
  fprintf(out, "hsusim compare: BMP-1 half vehicle, conventional (preset bmp1-torsion-bar) vs "
               "hydro-gas (preset bmp1-station-unit: full hsu units, automatic charge)\n\n");
  if (compare_road(out, err, compare_sine,
                   "Sine road: A = 0.05 m, wavelength 10 m, 10 m/s (1 Hz), 20 s, metrics over "
                   "10-20 s",
                   &rc) < 0 ||
      compare_road(out, err, compare_iso,
                   "ISO 8608 class C road, seed 1, 10 m/s (36 km/h), 20 s, metrics over 5-20 s",
                   &rc) < 0)
    goto cleanup;
  if (!(fc = run_builtin("ride-frequency-response", fr_conv, out, err, &rc)) ||
      !(fh = run_builtin("ride-frequency-response", fr_hg, out, err, &rc)))
    goto cleanup;
  fprintf(out, "Frequency response per unit road amplitude (sine_time, A = 0.01 m, 10 m/s "
               "station delays)\n");
  fprintf(out, "  %6s %13s %13s %8s %13s %13s %8s\n", "f [Hz]", "bounce conv", "bounce hg",
          "ratio", "pitch conv", "pitch hg", "ratio");
  fprintf(out, "  %6s %13s %13s %8s %13s %13s %8s\n", "", "[m/m]", "[m/m]", "h/c", "[rad/m]",
          "[rad/m]", "h/c");
  const json_t *f = json_object_get(fc, "frequencies");
  for (size_t i = 0; i < json_array_size(f); i++) {
    double bc = json_number_value(json_array_get(json_object_get(fc, "body_bounce"), i));
    double bh = json_number_value(json_array_get(json_object_get(fh, "body_bounce"), i));
    double pc = json_number_value(json_array_get(json_object_get(fc, "pitch"), i));
    double ph = json_number_value(json_array_get(json_object_get(fh, "pitch"), i));
    fprintf(out, "  %6.2f %13.5g %13.5g %8.3f %13.5g %13.5g %8.3f\n",
            json_number_value(json_array_get(f, i)), bc, bh, bh / bc, pc, ph, ph / pc);
  }
  fprintf(out, "\n");
  if (!(lc = run_builtin("ride-limit", limit_conv, out, err, &rc)) ||
      !(lh = run_builtin("ride-limit", limit_hg, out, err, &rc)))
    goto cleanup;
  fprintf(out, "Ride-limiting speed [m/s] (ride-limit, MODEL 4: 6 W absorbed power over 150 m "
               "iso8608 courses of each RMS, 2.5 g peak over half-round obstacles; speeds 2..20 "
               "m/s by 2, bisection to 0.25 m/s; '+' = no listed speed reaches the limit, "
               "'-' = already the lowest does)\n");
  limit_curve(out, "roughness", "rms", " m", lc, lh, LIMIT_COMPARE_TOL);
  limit_curve(out, "obstacles", "height", " m", lc, lh, LIMIT_COMPARE_TOL);
  rc = 0;
cleanup:
  json_decref(lc);
  json_decref(lh);
  json_decref(fc);
  json_decref(fh);
  return rc;
}

int hsusim_cli(int argc, char **argv, FILE *out, FILE *err)
{
  if (argc < 2) {
    fputs(usage, err);
    return 2;
  }
  const char *cmd = argv[1];
  if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
    fputs(usage, out);
    return 0;
  }
  if (strcmp(cmd, "--version") == 0) {
    fprintf(out, "hsusim %s\n", HSUSIM_VERSION);
    return 0;
  }
  if (strcmp(cmd, "run") == 0)
    return cmd_run(argc - 2, argv + 2, out, err, 0);
  if (strcmp(cmd, "resolve") == 0)
    return cmd_run(argc - 2, argv + 2, out, err, 1);
  if (strcmp(cmd, "resolve-set") == 0)
    return cmd_resolve_set(argc - 2, argv + 2, out, err);
  if (strcmp(cmd, "paper") == 0 && (argc == 2 || argc == 3))
    return cmd_paper(argc == 3 ? argv[2] : NULL, out, err);
  if (strcmp(cmd, "compare") == 0 && argc == 2)
    return cmd_compare(out, err);
  if (strcmp(cmd, "rig-import") == 0)
    return cli_rig_import(argc - 1, argv + 1, out, err);
  if (strcmp(cmd, "presets") == 0 && argc == 2) {
    json_t *p = api_presets();
    if (!p) {
      fprintf(err, "hsusim: presets do not resolve\n");
      return 1;
    }
    print_doc(out, p);
    json_decref(p);
    return 0;
  }
  if (strcmp(cmd, "processes") == 0 && argc == 2) {
    json_t *p = api_process_list();
    print_doc(out, p);
    json_decref(p);
    return 0;
  }
  if (strcmp(cmd, "fields") == 0 && argc == 2) {
    char *md = api_fields_markdown_all();
    if (!md)
      return 1;
    fputs(md, out);
    free(md);
    return 0;
  }
  if (strcmp(cmd, "schema") == 0 || strcmp(cmd, "describe") == 0) {
    int ogc = 0;
    const char *proc = NULL;
    for (int i = 2; i < argc; i++) {
      if (strcmp(argv[i], "--ogc") == 0)
        ogc = 1;
      else
        proc = argv[i];
    }
    if (!proc) {
      fputs(usage, err);
      return 2;
    }
    json_t *s = strcmp(cmd, "schema") == 0
                    ? api_input_schema(proc, ogc ? API_SCHEMA_OGC : API_SCHEMA_2020_12)
                    : api_process_description(proc);
    if (!s) {
      fprintf(err, "hsusim: unknown process \"%s\"\n", proc);
      return 2;
    }
    print_doc(out, s);
    json_decref(s);
    return 0;
  }
  fputs(usage, err);
  return 2;
}
