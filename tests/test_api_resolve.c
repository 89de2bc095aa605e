/*
 * test_api_resolve.c - input resolution against the contract: defaults and presets equal the
 * numbers of MODEL.md 1.5, 2.3, 2.4, 2.6 and API.md's tables (typed here from the documents,
 * and cross-checked with the core's own preset functions), overrides merge field by field, a
 * variant of another type replaces its base whole, resolution is idempotent, and every class
 * of bad input is reported at the right JSON Pointer, all errors at once. Also the problem
 * documents and the error -> HTTP status table.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"
#include "api_internal.h"
#include "ride.h"

#include "check.h"
#include "test_api_util.h"

/* Field by field, every field of hsu_params.h's list (the struct has padding after
 * orifice_count; the valves are compared where a test sets them). */
static int params_equal(const struct hsu_params *a, const struct hsu_params *b)
{
  int same = 1;
#define SAME_FIELD(f, ...) same &= a->f == b->f;
  HSU_UNIT_PARAMS(SAME_FIELD, SAME_FIELD, SAME_FIELD)
#undef SAME_FIELD
  return same;
}

/* Resolves (process, inputs text); returns resolved or NULL with *errors. */
static json_t *resolve(const char *process, const char *inputs, json_t **errors)
{
  json_t *in = t_parse(inputs);
  json_t *errs = NULL;
  json_t *r = api_inputs_resolve(process, in, NULL, &errs);
  json_decref(in);
  if (errors)
    *errors = errs;
  else
    json_decref(errs);
  return r;
}

/* 1 if some error has exactly this pointer (and, if sub is not NULL, a message containing
 * sub). */
static int has_error(const json_t *errors, const char *pointer, const char *sub)
{
  size_t i;
  const json_t *e;
  json_array_foreach(errors, i, e)
  {
    const char *p = json_string_value(json_object_get(e, "pointer"));
    const char *m = json_string_value(json_object_get(e, "message"));
    if (p && strcmp(p, pointer) == 0 && (!sub || (m && strstr(m, sub))))
      return 1;
  }
  return 0;
}

static void dump_errors(const json_t *errors)
{
  char *s = json_dumps(errors, JSON_INDENT(1));
  printf("   errors: %s\n", s ? s : "(null)");
  free(s);
}

/* Expects resolution to fail with an error at pointer (message containing sub). */
static void expect_error(const char *process, const char *inputs, const char *pointer,
                         const char *sub)
{
  json_t *errors = NULL;
  json_t *r = resolve(process, inputs, &errors);
  CHECK(!r, "%s %s: resolved, expected an error at %s", process, inputs, pointer);
  CHECK(errors && has_error(errors, pointer, sub), "%s %s: no error at %s containing \"%s\"",
        process, inputs, pointer, sub ? sub : "");
  if (errors && !has_error(errors, pointer, sub))
    dump_errors(errors);
  json_decref(r);
  json_decref(errors);
}

/* ---- defaults and presets against the documents */

/* MODEL 1.5's table, typed from the document. */
static const struct {
  const char *name;
  double value;
} model_1_5[] = {
    {"orifice_area", 2.009e-6},       {"orifice_count", 2},
    {"discharge_coefficient", 0.65},  {"oil_density", 850},
    {"bulk_modulus", 1.3e9},          {"piston_area", 1.0178e-3},
    {"rod_area", 9.5e-5},             {"floating_piston_area", 9.621e-4},
    {"piston_mass", 0.05},            {"floating_piston_mass", 0.055},
    {"piston_friction", 0.25},        {"floating_piston_friction", 0.3},
    {"gas_precharge_pressure", 2.0e6}, {"gas_volume", 20.4e-5},
    {"polytropic_index", 1.35},       {"upper_chamber_volume", 1.8e-4},
    {"lower_chamber_volume", 1.5e-4}, {"transition_pressure", 1.0e4},
    {"entrained_air", 0},             {"ambient_pressure", 0},
    {"gravity", 9.81},
    {"vapour_pressure", 2000},        {"rated_pressure", 4e7}, /* MODEL 6.1 defaults */
    {"heat_capacity_ratio", 1.4},     {"gas_temperature", 293.15}, /* MODEL 6.3 */
};

/* MODEL 2.3's station unit; mp, p_amb, g from 1.5. P0 is a placeholder (auto charge). */
static const struct {
  const char *name;
  double value;
} model_2_3_unit[] = {
    {"piston_area", 3.1416e-3},       {"floating_piston_area", 3.1416e-3},
    {"rod_area", 1.131e-3},           {"orifice_area", 1.0e-5},
    {"orifice_count", 2},             {"discharge_coefficient", 0.65},
    {"oil_density", 850},             {"bulk_modulus", 1.3e9},
    {"floating_piston_mass", 0.5},    {"floating_piston_friction", 20},
    {"piston_friction", 100},         {"gas_volume", 3.0e-4},
    {"lower_chamber_volume", 4.5e-4}, {"upper_chamber_volume", 6.0e-4},
    {"polytropic_index", 1.35},       {"transition_pressure", 1e4},
    {"piston_mass", 0.05},            {"ambient_pressure", 0},
    {"gravity", 9.81},                {"entrained_air", 0},
};

static void test_unit_defaults(void)
{
  json_t *r = resolve("hsu-sine",
                      "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, "
                      "\"frequency\": 1}}",
                      NULL);
  CHECK(r, "hsu-sine with only an excitation resolves");
  if (!r)
    return;
  const json_t *u = json_object_get(r, "unit");
  for (size_t i = 0; i < sizeof model_1_5 / sizeof model_1_5[0]; i++)
    CHECK(t_num(u, model_1_5[i].name) == model_1_5[i].value, "paper-test-unit %s = %g, MODEL 1.5 %g",
          model_1_5[i].name, t_num(u, model_1_5[i].name), model_1_5[i].value);
  CHECK(strcmp(json_string_value(json_object_get(u, "gas_model")), "polytropic") == 0,
        "gas_model defaults to polytropic (MODEL 6.3)");
  CHECK(json_object_size(u) == sizeof model_1_5 / sizeof model_1_5[0] + 1, /* + gas_model */
        "unit has %zu fields, MODEL 1.5 and 6.1 have %zu", json_object_size(u),
        sizeof model_1_5 / sizeof model_1_5[0]);
  /* the core's own statement of the same preset */
  struct hsu_params a, b;
  struct sim_err err = {0};
  CHECK(api_unit_to_params(u, &a, &err) == 0, "unit converts");
  hsu_params_paper_test_unit(&b);
  CHECK(params_equal(&a, &b), "paper-test-unit equals hsu_params_paper_test_unit()");
  CHECK(t_num(r, "excitation/cycles") == 3 && t_num(r, "excitation/settle_cycles") == 1,
        "sine cycles 3, settle_cycles 1 (MODEL 1.6)");
  CHECK(t_num(r, "samples_per_cycle") == 200, "samples_per_cycle 200");
  CHECK(json_is_false(json_object_get(r, "series")), "series false");
  json_decref(r);

  /* bmp1-station-unit */
  json_t *pre = api_presets();
  CHECK(pre, "presets resolve");
  const json_t *su = t_get(pre, "hsu_unit/bmp1-station-unit");
  for (size_t i = 0; i < sizeof model_2_3_unit / sizeof model_2_3_unit[0]; i++)
    CHECK(t_num(su, model_2_3_unit[i].name) == model_2_3_unit[i].value,
          "bmp1-station-unit %s = %g, MODEL 2.3 %g", model_2_3_unit[i].name,
          t_num(su, model_2_3_unit[i].name), model_2_3_unit[i].value);
  ride_unit_bmp1_station(&b);
  CHECK(api_unit_to_params(su, &a, &err) == 0, "station unit converts");
  CHECK(params_equal(&a, &b), "bmp1-station-unit equals ride_unit_bmp1_station()");
  CHECK(t_get(pre, "road") && json_is_object(t_get(pre, "road")), "presets list has a road kind");
  CHECK(t_get(pre, "vehicle/bmp1") && t_get(pre, "vehicle/bmp1-torsion-bar") &&
            t_get(pre, "vehicle/bmp1-station-unit") && t_get(pre, "suspension/bmp1-torsion-bar"),
        "vehicle presets bmp1, bmp1-torsion-bar, bmp1-station-unit and the suspension preset");
  CHECK(json_equal(t_get(pre, "vehicle/bmp1"), t_get(pre, "vehicle/bmp1-torsion-bar")),
        "bmp1 is on bmp1-torsion-bar");
  json_decref(pre);
}

/* Defaults checked by one member each: the process, the inputs, the member and its value, the
 * check's name. */
static const struct {
  const char *process, *inputs, *path;
  double value;
  const char *what;
} one_default[] = {
    {"ride", "{\"road\": {\"type\": \"bump\", \"height\": 0.1, \"length\": 1, \"speed\": 5}}",
     "road/x0", 0, "bump x0 default 0"},
    {"hsu-fit", "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.05, \"frequency\": 1}}",
     "unit/bulk_modulus", 1.3e9, "hsu-fit on a run: unit paper-test-unit"},
};

static void test_vehicle_defaults(void)
{
  json_t *r = resolve("ride", "{\"road\": {\"type\": \"flat\"}}", NULL);
  CHECK(r, "ride with a flat road resolves");
  if (!r)
    return;
  const json_t *v = json_object_get(r, "vehicle");
  CHECK(t_num(v, "body_mass") == 6400 && t_num(v, "body_pitch_inertia") == 58673.3 &&
            t_num(v, "wheel_mass") == 150 && t_num(v, "wheel_stiffness") == 613000 &&
            t_num(v, "wheel_damping") == 2000 && t_num(v, "seat_position") == 1.2 &&
            t_num(v, "gravity") == 9.81,
        "bmp1 = MODEL 2.3 / Table 1");
  static const double l[] = {1.65, 0.99, 0.33, -0.33, -1.07, -1.81};
  for (int i = 0; i < 6; i++) {
    char p[40];
    snprintf(p, sizeof p, "station_positions/%d", i);
    CHECK(t_num(v, p) == l[i], "l_%d = %g (MODEL 2.1 %g)", i + 1, t_num(v, p), l[i]);
  }
  CHECK(strcmp(json_string_value(t_get(v, "contact")), "bilateral") == 0, "contact bilateral");
  CHECK(strcmp(json_string_value(t_get(v, "suspension/type")), "torsion_bar") == 0 &&
            t_num(v, "suspension/stiffness") == 1e5 && t_num(v, "suspension/damping/0") == 1.5e4 &&
            t_num(v, "suspension/damping/5") == 1.5e4 && t_num(v, "suspension/damping/1") == 0 &&
            t_num(v, "suspension/damping/4") == 0,
        "bmp1-torsion-bar = MODEL 2.6");
  struct ride_vehicle a, b;
  struct sim_err err = {0};
  CHECK(api_vehicle_to_core(v, &a, &err) == 0, "vehicle converts: %s", err.text);
  ride_vehicle_bmp1(&b);
  /* per-station arrays may be given as one value: compare what the model sees */
  CHECK(a.body_mass == b.body_mass && a.body_pitch_inertia == b.body_pitch_inertia &&
            a.wheel_mass == b.wheel_mass && a.wheel_stiffness == b.wheel_stiffness &&
            a.wheel_damping == b.wheel_damping && a.n_stations == b.n_stations &&
            memcmp(a.station_positions, b.station_positions, sizeof a.station_positions) == 0 &&
            a.seat_position == b.seat_position && a.gravity == b.gravity,
        "bmp1 equals ride_vehicle_bmp1()");
  for (int i = 0; i < 6; i++) {
    double ka = a.suspension.stiffness[a.suspension.n_stiffness == 1 ? 0 : i];
    double kb = b.suspension.stiffness[b.suspension.n_stiffness == 1 ? 0 : i];
    double ca = a.suspension.damping[a.suspension.n_damping == 1 ? 0 : i];
    double cb = b.suspension.damping[b.suspension.n_damping == 1 ? 0 : i];
    CHECK(ka == kb && ca == cb, "station %d: k %g/%g c %g/%g", i + 1, ka, kb, ca, cb);
  }
  CHECK(t_num(r, "duration") == 10 && t_num(r, "output_rate") == 1000 && t_num(r, "analysis_start") == 0 &&
            json_is_false(t_get(r, "series")),
        "ride defaults duration 10, output_rate 1000, analysis_start 0, series false");
  CHECK(t_num(r, "road/speed") == 0, "flat road speed default 0");
  json_decref(r);

  r = resolve("ride", "{\"road\": {\"type\": \"iso8608\", \"class\": \"C\", \"speed\": 10}}",
              NULL);
  CHECK(r && t_num(r, "road/seed") == 0 && t_num(r, "road/harmonics") == 200 &&
            t_num(r, "road/n_min") == 0.011 && t_num(r, "road/n_max") == 2.83 &&
            t_num(r, "road/fade_in") == 5,
        "iso8608 defaults seed 0, harmonics 200, n 0.011..2.83, fade_in 5 (MODEL 2.4)");
  json_decref(r);
  r = resolve("ride", "{\"road\": {\"type\": \"sine_time\", \"amplitude\": 0.01, "
                      "\"frequency\": 1, \"in_phase\": true}}",
              NULL);
  CHECK(r && json_is_true(t_get(r, "road/in_phase")) && !t_get(r, "road/speed"),
        "sine_time in phase needs no speed");
  json_decref(r);

  r = resolve("ride-frequency-response", "{\"speed\": 10}", NULL);
  static const double fr[] = {0.5, 1, 1.5, 2, 3, 4, 6, 8, 10};
  CHECK(r && json_array_size(t_get(r, "frequencies")) == 9, "9 default frequencies");
  for (int i = 0; r && i < 9; i++) {
    char p[40];
    snprintf(p, sizeof p, "frequencies/%d", i);
    CHECK(t_num(r, p) == fr[i], "frequency %d = %g", i, t_num(r, p));
  }
  CHECK(r && t_num(r, "amplitude") == 0.01 && t_num(r, "cycles") == 20 && t_num(r, "settle_time") == 10 &&
            t_num(r, "analysis_cycles") == 5 && t_num(r, "samples_per_cycle") == 200,
        "frequency-response defaults (API.md)");
  json_decref(r);

  r = resolve("hsu-sweep", "{}", NULL);
  static const double amps[] = {0.04, 0.06, 0.08, 0.10, 0.12};
  static const double freqs[] = {0.5, 1, 1.5, 2, 2.5, 3, 4};
  CHECK(r && json_array_size(t_get(r, "amplitudes")) == 5 &&
            json_array_size(t_get(r, "frequencies")) == 7,
        "the paper's 5 x 7 matrix (MODEL 1.8)");
  for (int i = 0; r && i < 5; i++) {
    char p[40];
    snprintf(p, sizeof p, "amplitudes/%d", i);
    CHECK(t_num(r, p) == amps[i], "amplitude %d", i);
  }
  for (int i = 0; r && i < 7; i++) {
    char p[40];
    snprintf(p, sizeof p, "frequencies/%d", i);
    CHECK(t_num(r, p) == freqs[i], "frequency %d", i);
  }
  CHECK(r && api_case_count("hsu-sweep", r) == 35, "35 cases");
  json_decref(r);

  r = resolve("hsu-fit", "{\"data\": {\"z\": [0, 1, 2, 3, 4, 5], \"force\": [1, 2, 3, 4, 5, 7]}}",
              NULL);
  CHECK(r && t_num(r, "degree") == 4 && !t_get(r, "unit") && !t_get(r, "excitation"),
        "hsu-fit on data: degree 4, no unit");
  json_decref(r);
  for (size_t i = 0; i < sizeof one_default / sizeof one_default[0]; i++) {
    r = resolve(one_default[i].process, one_default[i].inputs, NULL);
    CHECK(r && t_num(r, one_default[i].path) == one_default[i].value, "%s", one_default[i].what);
    json_decref(r);
  }
}

/* ---- overrides and variants */

/* Overrides that merge into their base, field by field: the process, the inputs, two members
 * of the resolved inputs with the values they must have, the check's name. */
static const struct {
  const char *process, *inputs, *path[2];
  double value[2];
  const char *what;
} merges[] = {
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": {\"damping\": 0}}, \"road\": "
     "{\"type\": \"flat\"}}",
     {"vehicle/suspension/stiffness", "vehicle/suspension/damping"},
     {1e5, 0},
     "nested override merges field by field"},
    /* deep override inside a preset's nested preset */
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1-station-unit\", \"suspension\": {\"unit\": "
     "{\"entrained_air\": 0.005}}}, \"road\": {\"type\": \"flat\"}}",
     {"vehicle/suspension/unit/entrained_air", "vehicle/suspension/unit/gas_volume"},
     {0.005, 3.0e-4},
     "override a field of the station unit of a vehicle preset"},
    /* same type given again: still a merge */
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": {\"type\": \"torsion_bar\", "
     "\"stiffness\": 2e5}}, \"road\": {\"type\": \"flat\"}}",
     {"vehicle/suspension/stiffness", "vehicle/suspension/damping/0"},
     {2e5, 1.5e4},
     "same variant type merges (damping kept from bmp1-torsion-bar)"},
};

static void test_merging(void)
{
  for (size_t i = 0; i < sizeof merges / sizeof merges[0]; i++) {
    json_t *m = resolve(merges[i].process, merges[i].inputs, NULL);
    CHECK(m && t_num(m, merges[i].path[0]) == merges[i].value[0] &&
              t_num(m, merges[i].path[1]) == merges[i].value[1],
          "%s", merges[i].what);
    json_decref(m);
  }
  json_t *r = resolve("hsu-sine",
                      "{\"unit\": {\"preset\": \"paper-test-unit\", \"bulk_modulus\": 1.5e9}, "
                      "\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, "
                      "\"frequency\": 1}}",
                      NULL);
  CHECK(r && t_num(r, "unit/bulk_modulus") == 1.5e9 && t_num(r, "unit/orifice_area") == 2.009e-6,
        "override one unit field, keep the rest");
  CHECK(r && !t_get(r, "unit/preset"), "no preset member left");
  json_decref(r);

  /* API.md's example: a variant of another type replaces its base whole */
  r = resolve("ride", "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": {\"type\": \"hsu\"}}, "
                      "\"road\": {\"type\": \"flat\"}}",
              NULL);
  const json_t *s = r ? t_get(r, "vehicle/suspension") : NULL;
  CHECK(s && strcmp(json_string_value(json_object_get(s, "type")), "hsu") == 0 &&
            !json_object_get(s, "stiffness") && !json_object_get(s, "damping") &&
            json_object_size(s) == 4,
        "suspension {type: hsu} replaces the torsion bars: type, unit, motion_ratio, charge");
  CHECK(s && t_num(s, "unit/piston_area") == 3.1416e-3 && t_num(s, "motion_ratio") == 1 &&
            strcmp(json_string_value(json_object_get(s, "charge")), "auto") == 0,
        "hsu defaults: bmp1-station-unit, r = 1, charge auto");
  CHECK(r && t_num(r, "vehicle/body_mass") == 6400, "the rest of bmp1 kept");
  json_t *r2 = resolve("ride", "{\"vehicle\": {\"preset\": \"bmp1-station-unit\"}, "
                               "\"road\": {\"type\": \"flat\"}}",
                       NULL);
  CHECK(r && r2 && json_equal(t_get(r, "vehicle"), t_get(r2, "vehicle")),
        "vehicle preset bmp1-station-unit = bmp1 with suspension {type: hsu}");
  json_decref(r);
  json_decref(r2);

  /* a road variant change replaces it whole is not applicable (no road presets); an
   * excitation change of type without base is plain */
  r = resolve("ride-compare",
              "{\"vehicles\": [{\"name\": \"a\", \"preset\": \"bmp1\"}, {\"name\": \"b\", "
              "\"preset\": \"bmp1\", \"wheel_damping\": 0}], \"road\": {\"type\": \"flat\"}}",
              NULL);
  CHECK(r && t_num(r, "vehicles/1/wheel_damping") == 0 && t_num(r, "vehicles/0/wheel_damping") == 2000 &&
            strcmp(json_string_value(t_get(r, "vehicles/1/name")), "b") == 0,
        "compare vehicles start from presets and keep their names");
  json_decref(r);
}

/* resolve(resolve(x)) == resolve(x) for a job of every process */
static void test_idempotent(void)
{
  static const char *const jobs[][2] = {
      {"hsu-sine", "{\"excitation\": {\"type\": \"samples\", \"t\": [0, 0.1, 0.2, 0.3, 0.4], "
                   "\"z\": [0, 0.01, 0, -0.01, 0]}}"},
      {"hsu-sweep", "{\"unit\": {\"preset\": \"bmp1-station-unit\"}}"},
      {"hsu-fit", "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.05, \"frequency\": 1}}"},
      {"ride", "{\"vehicle\": {\"preset\": \"bmp1-station-unit\"}, \"road\": {\"type\": "
               "\"iso8608\", \"gd0\": 2e-5, \"speed\": 5}}"},
      {"ride-compare", "{\"vehicles\": [{\"name\": \"x\", \"preset\": \"bmp1\"}], \"road\": {\"type\": \"profile\", "
                       "\"x\": [0, 1, 2], \"z\": [0, 0.01, 0], \"speed\": 3}}"},
      {"ride-frequency-response", "{\"in_phase\": true}"},
      {"ride-modes", "{}"},
  };
  for (size_t i = 0; i < sizeof jobs / sizeof jobs[0]; i++) {
    json_t *errs = NULL;
    json_t *r = resolve(jobs[i][0], jobs[i][1], &errs);
    CHECK(r, "%s resolves", jobs[i][0]);
    if (!r) {
      dump_errors(errs);
      json_decref(errs);
      continue;
    }
    json_t *r2 = api_inputs_resolve(jobs[i][0], r, NULL, NULL);
    CHECK(r2 && json_equal(r, r2), "%s: resolving resolved inputs is the identity", jobs[i][0]);
    json_decref(r);
    json_decref(r2);
  }
}

/* ---- bad input */

#define SINE_OK "\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1}"

/* Inputs that resolution refuses: the process, the inputs, the error's pointer and a part of
 * its message (NULL: any message). */
static const struct {
  const char *process, *inputs, *pointer, *sub;
} bad_inputs[] = {
    /* unknown field, misspelt with a suggestion */
    {"hsu-sine",
     "{\"unit\": {\"preset\": \"paper-test-unit\", \"orfice_area\": 1e-6}, " SINE_OK "}",
     "/inputs/unit/orfice_area", "did you mean \"orifice_area\""},
    {"hsu-sine", "{" SINE_OK ", \"sample_per_cycle\": 100}", "/inputs/sample_per_cycle",
     "unknown field"},
    /* wrong type */
    {"hsu-sine", "{" SINE_OK ", \"series\": \"yes\"}", "/inputs/series", "true or false"},
    {"hsu-sine", "{\"excitation\": {\"type\": \"sine\", \"amplitude\": \"big\", \"frequency\": 1}}",
     "/inputs/excitation/amplitude", "must be a number"},
    {"hsu-sine",
     "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1, \"cycles\": "
     "2.5}}",
     "/inputs/excitation/cycles", "integer"},
    {"hsu-sine",
     "{\"unit\": 3, \"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1}}",
     "/inputs/unit", "must be an object"},
    /* out of range, with the limit */
    {"hsu-sine",
     "{\"unit\": {\"preset\": \"paper-test-unit\", \"piston_area\": -1e-3}, " SINE_OK "}",
     "/inputs/unit/piston_area", "(0, 1] m^2"},
    {"hsu-sine",
     "{\"unit\": {\"preset\": \"paper-test-unit\", \"bulk_modulus\": 1e308}, " SINE_OK "}",
     "/inputs/unit/bulk_modulus", "1e+12"},
    {"hsu-sine",
     "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1e308}}",
     "/inputs/excitation/frequency", "out of range"},
    {"hsu-sine",
     "{\"unit\": {\"preset\": \"paper-test-unit\", \"entrained_air\": 0.5}, " SINE_OK "}",
     "/inputs/unit/entrained_air", "[0, 0.5)"},
    /* geometry consistency */
    {"hsu-sine", "{\"unit\": {\"preset\": \"paper-test-unit\", \"rod_area\": 2e-3}, " SINE_OK "}",
     "/inputs/unit/rod_area", "piston_area"},
    /* required, enum, variant type */
    {"hsu-sine", "{}", "/inputs/excitation", "required"},
    {"hsu-sine", "{\"excitation\": {\"amplitude\": 0.06, \"frequency\": 1}}",
     "/inputs/excitation/type", "required"},
    {"hsu-sine", "{\"excitation\": {\"type\": \"square\"}}", "/inputs/excitation/type",
     "\"sine\", \"samples\""},
    {"hsu-sine",
     "{\"unit\": {\"orifice_area\": 1e-6}, \"excitation\": {\"type\": \"sine\", \"amplitude\": "
     "0.06, \"frequency\": 1}}",
     "/inputs/unit/bulk_modulus", "required"},
    {"hsu-sine",
     "{\"unit\": {\"preset\": \"paper-unit\"}, \"excitation\": {\"type\": \"sine\", \"amplitude\": "
     "0.06, \"frequency\": 1}}",
     "/inputs/unit/preset", "paper-test-unit"},
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"contact\": \"sticky\"}, \"road\": {\"type\": "
     "\"flat\"}}",
     "/inputs/vehicle/contact", "\"bilateral\", \"unilateral\""},
    {"hsu-sine",
     "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1, \"cycles\": 2, "
     "\"settle_cycles\": 2}}",
     "/inputs/excitation/settle_cycles", "below cycles"},
    /* parameter sets: none in the CLI; a lookup in the server */
    {"hsu-sine", "{\"unit\": {\"parameter_set\": \"abc\"}, " SINE_OK "}",
     "/inputs/unit/parameter_set", "abc"},
    {"hsu-sine",
     "{\"unit\": {\"parameter_set\": \"abc\", \"preset\": \"paper-test-unit\"}, " SINE_OK "}",
     "/inputs/unit/parameter_set", "not both"},
    /* samples record */
    {"hsu-sine",
     "{\"excitation\": {\"type\": \"samples\", \"t\": [0, 0.1, 0.1, 0.3], \"z\": [0, 0.01, 0, 0]}}",
     "/inputs/excitation/t/2", "strictly increasing"},
    {"hsu-sine",
     "{\"excitation\": {\"type\": \"samples\", \"t\": [0, 0.1, 0.2, 0.3], \"z\": [0, 0.01, 0]}}",
     "/inputs/excitation/z", NULL},
    /* sample limit */
    {"hsu-sine",
     "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1, \"cycles\": "
     "10000}, \"samples_per_cycle\": 1000}",
     "/inputs/samples_per_cycle", "limit of 1000000"},
    {"ride", "{\"road\": {\"type\": \"flat\"}, \"duration\": 3000}", "/inputs/duration",
     "limit of 2000000"},
    {"ride", "{\"road\": {\"type\": \"flat\"}, \"duration\": 300, \"series\": true}",
     "/inputs/duration", "limit of 200000"},
    {"ride", "{\"road\": {\"type\": \"flat\"}, \"output_rate\": 100}", "/inputs/output_rate",
     "(200, 100000] Hz"},
    {"ride", "{\"road\": {\"type\": \"flat\"}, \"analysis_start\": 10}", "/inputs/analysis_start",
     "below duration"},
    /* vehicle */
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": {\"stiffness\": [1e5, 1e5, 1e5, 1e5, "
     "1e5]}}, \"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicle/suspension/stiffness", "6 stations"},
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"body_mass\": -5}, \"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicle/body_mass", "out of range"},
    /* an object given without a base is given in full: the missing fields are named */
    {"ride", "{\"vehicle\": {\"body_mass\": 5000}, \"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicle/station_positions", "required"},
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"station_positions\": [1, 2, 0, -1, -2, -3]}, "
     "\"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicle/station_positions/1", "decreasing"},
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": {\"type\": \"hsu\", \"unit\": "
     "{\"preset\": \"bmp1-station-unit\", \"gas_volume\": -1}}}, \"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicle/suspension/unit/gas_volume", "out of range"},
    {"ride",
     "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": {\"type\": \"torsion_bar\", "
     "\"stiffnes\": 1e5}}, \"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicle/suspension/stiffnes", "did you mean \"stiffness\""},
    /* roads */
    {"ride",
     "{\"road\": {\"type\": \"profile\", \"x\": [0, 1, 1, 2], \"z\": [0, 0, 0, 0], \"speed\": 5}}",
     "/inputs/road/x/2", "strictly increasing"},
    {"ride", "{\"road\": {\"type\": \"profile\", \"x\": [0, 1, 2], \"z\": [0, 0], \"speed\": 5}}",
     "/inputs/road/z", "x has 3"},
    {"ride", "{\"road\": {\"type\": \"iso8608\", \"class\": \"C\", \"gd0\": 1e-4, \"speed\": 5}}",
     "/inputs/road/gd0", "not both"},
    {"ride", "{\"road\": {\"type\": \"iso8608\", \"class\": \"Z\", \"speed\": 5}}",
     "/inputs/road/class", "\"A\""},
    {"ride", "{\"road\": {\"type\": \"sine_time\", \"amplitude\": 0.01, \"frequency\": 1}}",
     "/inputs/road/speed", "in_phase"},
    {"ride",
     "{\"road\": {\"type\": \"sine\", \"amplitude\": 0.01, \"wavelength\": 5, \"speed\": 0}}",
     "/inputs/road/speed", "out of range"},
    /* processes */
    {"ride-compare",
     "{\"vehicles\": [{\"name\": \"a\", \"preset\": \"bmp1\"}, {\"name\": \"a\", \"preset\": "
     "\"bmp1\"}], \"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicles/1/name", "unique"},
    {"ride-compare", "{\"vehicles\": [{\"preset\": \"bmp1\"}], \"road\": {\"type\": \"flat\"}}",
     "/inputs/vehicles/0/name", "required"},
    {"ride-frequency-response", "{}", "/inputs/speed", "in_phase"},
    {"ride-frequency-response", "{\"speed\": 5, \"frequencies\": []}", "/inputs/frequencies",
     "1 to 1000"},
    {"hsu-fit",
     "{\"data\": {\"z\": [0, 1, 2], \"force\": [0, 1, 2]}, \"unit\": {\"preset\": "
     "\"paper-test-unit\"}}",
     "/inputs/unit", "either data"},
    {"hsu-fit", "{\"data\": {\"z\": [0, 1, 2], \"force\": [0, 1, 2]}}", "/inputs/data/z",
     "degree-4"},
    {"hsu-fit", "{}", "/inputs/excitation", "required"},
    {"hsu-sweep", "{\"amplitudes\": [0.05, -0.01]}", "/inputs/amplitudes/1", "out of range"},
    {"nope", "{}", "/process", "unknown process"},
    /* solver */
    {"hsu-sine", "{" SINE_OK ", \"solver\": {\"rtol\": 1}}", "/inputs/solver/rtol", "0.1"},
    {"hsu-sine", "{" SINE_OK ", \"solver\": {\"rtol\": 1e-15}}", "/inputs/solver/rtol", "1e-14"},
    {"ride", "{\"road\": {\"type\": \"flat\"}, \"solver\": {\"atol_scale\": 0}}",
     "/inputs/solver/atol_scale", NULL},
    {"ride", "{\"road\": {\"type\": \"flat\"}, \"solver\": {\"atol\": 1e-9}}",
     "/inputs/solver/atol", "unknown field"},
    {"ride-frequency-response", "{\"in_phase\": true, \"accuracy_check\": 1}",
     "/inputs/accuracy_check", "true or false"},
};

static void test_errors(void)
{
  for (size_t i = 0; i < sizeof bad_inputs / sizeof bad_inputs[0]; i++)
    expect_error(bad_inputs[i].process, bad_inputs[i].inputs, bad_inputs[i].pointer,
                 bad_inputs[i].sub);

  /* every error at once */
  json_t *errors = NULL;
  json_t *r = resolve("hsu-sine",
                      "{\"unit\": {\"preset\": \"paper-test-unit\", \"orfice_area\": 1, "
                      "\"bulk_modulus\": -1}, \"excitation\": {\"type\": \"sine\", "
                      "\"amplitude\": \"x\", \"frequency\": 1e308}, \"series\": 3}",
                      &errors);
  CHECK(!r && json_array_size(errors) == 5, "5 errors collected, got %zu",
        json_array_size(errors));
  json_decref(r);
  json_decref(errors);
}

/* A fake store for parameter_set references. */
static json_t *fake_lookup(void *ud, const char *id, struct sim_err *err)
{
  (void)ud;
  if (strcmp(id, "stiff-unit") == 0)
    return json_pack("{s:s, s:{s:s, s:f}}", "kind", "hsu_unit", "values", "preset",
                     "paper-test-unit", "bulk_modulus", 2.0e9);
  if (strcmp(id, "a-road") == 0)
    return json_pack("{s:s, s:{s:s, s:f}}", "kind", "road", "values", "type", "flat", "speed",
                     1.0);
  sim_err_set(err, SIM_E_INVALID, NULL, "no such parameter set");
  return NULL;
}

static void test_parameter_sets(void)
{
  struct api_env env = {fake_lookup, NULL};
  json_t *in = t_parse("{\"unit\": {\"parameter_set\": \"stiff-unit\", \"orifice_area\": 3e-6}, "
                     "\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1}}");
  json_t *errs = NULL;
  json_t *r = api_inputs_resolve("hsu-sine", in, &env, &errs);
  CHECK(r && t_num(r, "unit/bulk_modulus") == 2.0e9 && t_num(r, "unit/orifice_area") == 3e-6 &&
            !t_get(r, "unit/parameter_set"),
        "parameter set + override");
  json_decref(r);
  json_decref(errs);
  json_decref(in);
  /* refused sets: the id, a part of the error's message, the check's name */
  static const char *const refused[][3] = {
      {"a-road", "kind \"road\"", "a road set is not a unit"},
      {"gone", "no such parameter set", "missing set named"},
  };
  for (size_t k = 0; k < sizeof refused / sizeof refused[0]; k++) {
    char text[300];
    snprintf(text, sizeof text, "{\"unit\": {\"parameter_set\": \"%s\"}, " SINE_OK "}",
             refused[k][0]);
    in = t_parse(text);
    r = api_inputs_resolve("hsu-sine", in, &env, &errs);
    CHECK(!r && has_error(errs, "/inputs/unit/parameter_set", refused[k][1]), "%s",
          refused[k][2]);
    json_decref(errs);
    json_decref(in);
  }

  /* storing sets */
  in = t_parse("{\"preset\": \"bmp1-station-unit\", \"entrained_air\": 0.005}");
  r = api_parameter_set_resolve("hsu_unit", in, NULL, &errs);
  CHECK(r && t_num(r, "entrained_air") == 0.005 && t_num(r, "piston_area") == 3.1416e-3 &&
            !t_get(r, "preset"),
        "a unit set resolves from a preset");
  json_decref(r);
  json_decref(in);
  in = t_parse("{\"type\": \"sine\", \"amplitude\": 0.01, \"wavelength\": -1, \"speed\": 5}");
  r = api_parameter_set_resolve("road", in, NULL, &errs);
  CHECK(!r && has_error(errs, "/values/wavelength", "out of range"), "set errors under /values");
  json_decref(errs);
  r = api_parameter_set_resolve("gearbox", in, NULL, &errs);
  CHECK(!r && has_error(errs, "/kind", "hsu_unit"), "unknown kind named");
  json_decref(errs);
  json_decref(in);
}

/* ---- problem documents */

static void test_problems(void)
{
  struct sim_err e;
  sim_err_set(&e, SIM_E_STROKE, "/inputs/vehicle", "lower chamber volume reached zero");
  e.time = 0.25;
  snprintf(e.chamber, sizeof e.chamber, "lower");
  e.station = 3;
  json_t *p = api_problem_from_err(&e);
  CHECK(p && t_num(p, "status") == 422 && t_num(p, "time") == 0.25 && t_num(p, "station") == 3 &&
            strcmp(json_string_value(t_get(p, "chamber")), "lower") == 0 &&
            strcmp(json_string_value(t_get(p, "error")), "stroke_exceeded") == 0 &&
            strcmp(json_string_value(t_get(p, "type")), "urn:hsusim:problem:stroke_exceeded") == 0 &&
            json_is_string(t_get(p, "title")) && json_is_string(t_get(p, "detail")) &&
            strcmp(json_string_value(t_get(p, "field")), "/inputs/vehicle") == 0,
        "stroke_exceeded problem document");
  json_decref(p);
  json_t *errs = json_pack("[{s:s, s:s}]", "pointer", "/inputs/x", "message", "bad");
  p = api_problem_invalid(errs);
  CHECK(p && t_num(p, "status") == 400 && json_array_size(t_get(p, "errors")) == 1 &&
            strstr(json_string_value(t_get(p, "detail")), "/inputs/x"),
        "invalid-input problem document");
  json_decref(p);
  CHECK(api_err_status(SIM_E_INVALID) == 400 && api_err_status(SIM_E_LIMIT) == 400 &&
            api_err_status(SIM_E_STROKE) == 422 && api_err_status(SIM_E_PRESSURE) == 422 &&
            api_err_status(SIM_E_SOLVER) == 422 && api_err_status(SIM_E_CANCELLED) == 422 &&
            api_err_status(SIM_E_TIMEOUT) == 422 && api_err_status(SIM_E_NOMEM) == 503 &&
            api_err_status(SIM_E_INTERNAL) == 500,
        "status table");
  /* deterministic text: reals with 17 digits, compact */
  json_t *d = json_pack("{s:f, s:i}", "a", 0.1, "b", 2);
  char *s = api_dumps(d);
  CHECK(s && strcmp(s, "{\"a\":0.10000000000000001,\"b\":2}") == 0, "api_dumps: %s", s);
  free(s);
  json_decref(d);
}

/* solver (MODEL 5) on every integrating process, validated by pointer with its limits */
static void test_solver(void)
{
  static const char *const integrating[] = {"hsu-sine", "hsu-sweep", "hsu-fit", "ride",
                                            "ride-compare", "ride-frequency-response",
                                            "hsu-validate", "hsu-calibrate", NULL};
  for (int i = 0; integrating[i]; i++) {
    json_t *d = api_process_description(integrating[i]);
    const json_t *in = json_object_get(d, "inputs");
    CHECK(json_object_get(in, "solver") && json_object_get(in, "accuracy_check"),
          "%s takes solver and accuracy_check", integrating[i]);
    json_decref(d);
  }
  json_t *d = api_process_description("ride-modes");
  CHECK(!json_object_get(json_object_get(d, "inputs"), "solver"),
        "ride-modes integrates nothing: no solver input");
  json_decref(d);
  /* the refused solver inputs are rows of bad_inputs (test_errors) */
  /* resolved: given members only (absent ones stay absent: the defaults), the check false */
  json_t *errs = NULL;
  json_t *r = resolve("hsu-sine", "{" SINE_OK ", \"solver\": {\"rtol\": 1e-9}}", &errs);
  CHECK(r && t_num(r, "solver/rtol") == 1e-9 && !t_get(r, "solver/atol_scale") &&
            json_is_false(t_get(r, "accuracy_check")),
        "solver resolves to the given members, accuracy_check defaults to false");
  json_decref(r);
  json_decref(errs);
}

int main(void)
{
  test_solver();
  test_unit_defaults();
  test_vehicle_defaults();
  test_merging();
  test_idempotent();
  test_errors();
  test_parameter_sets();
  test_problems();
  return check_summary("test_api_resolve");
}
