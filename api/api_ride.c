/*
 * api_ride.c - the ride processes (MODEL 2): ride (one vehicle over one road), ride-compare
 * (several vehicles over the same road, one case per vehicle), ride-frequency-response (one
 * case per frequency; plus the exact frequency-domain response for an all-torsion_bar
 * vehicle), ride-modes. Input tables, conversion to core/ride.h, result documents (API.md
 * field names) and their CSV tables.
 *
 * Signs (MODEL 2.1): x forward, z up; zb body bounce (up +), th pitch (nose up +), station
 * positions l_i forward of the CG, deflection d_i = zw_i - (zb + l_i th) (compression +).
 */
#include "api_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const ride_summary_names[] = {
    "body_displacement_rms",   "body_displacement_peak",   "body_acceleration_rms",
    "body_acceleration_peak",  "pitch_angle_rms",          "pitch_angle_peak",
    "pitch_acceleration_rms",  "pitch_acceleration_peak",  "seat_acceleration_rms",
    "seat_acceleration_peak",  "seat_acceleration_wk_rms", "seat_vdv",
    "seat_absorbed_power",     "pitch_acceleration_we_rms", "liftoff_count",
    NULL};
static const char *const ride_summary_units[] = {
    "m", "m", "m/s^2", "m/s^2", "rad", "rad", "rad/s^2", "rad/s^2", "m/s^2", "m/s^2", "m/s^2",
    "m/s^1.75", "W", "rad/s^2", "-"};

static const char *const station_names[] = {"deflection_min", "deflection_max",
                                            "track_force_min", "liftoff_count", "static_load",
                                            "charge_pressure", "max_pressure",
                                            "min_pressure", "max_jet_velocity",
                                            "min_gas_volume_fraction", "mean_dissipated_power",
                                            "deflection_velocity_rms", NULL};
static const char *const station_units[] = {"m", "m", "N", "-", "N", "Pa",
                                            "Pa", "Pa", "m/s", "-", "W", "m/s"};
/* hsu stations only: the unit's chamber pressures (series "p1", "p2", station-major) */
static const char *const pressure_series[] = {"p1", "p2", NULL};
/* hsu stations with the thermal gas only (MODEL 6.3): station members and their units, and
 * the series "gas_temperature" (K, station-major) */
static const char *const thermal_names[] = {"gas_hysteresis_energy", "gas_temperature_min",
                                            "gas_temperature_max", NULL};
static const char *const thermal_units[] = {"J", "K", "K"};

/* series: body columns, then per-station columns (arrays of arrays, station-major) */
static const char *const body_series[] = {"t",
                                          "zb",
                                          "th",
                                          "zb_velocity",
                                          "th_velocity",
                                          "zb_acceleration",
                                          "th_acceleration",
                                          "seat_acceleration",
                                          "seat_acceleration_wk",
                                          NULL};
static const char *const body_series_units[] = {"s",       "m",       "rad",   "m/s",  "rad/s",
                                                "m/s^2",   "rad/s^2", "m/s^2", "m/s^2"};
static const char *const station_series[] = {"zw", "zr", "deflection", "force", "track_force",
                                             NULL};
static const char *const station_series_units[] = {"m", "m", "m", "N", "N"};

/* thermal: the result has thermal-gas stations (their members' units are added) */
static json_t *ride_units(int thermal)
{
  json_t *u = json_object();
  json_t *s = json_object(), *st = json_object(), *se = json_object();
  for (int i = 0; ride_summary_names[i]; i++)
    json_object_set_new(s, ride_summary_names[i], json_string(ride_summary_units[i]));
  for (int i = 0; station_names[i]; i++)
    json_object_set_new(st, station_names[i], json_string(station_units[i]));
  json_object_set_new(st, "track_force_min_unclipped", json_string("N"));
  for (int i = 0; body_series[i]; i++)
    json_object_set_new(se, body_series[i], json_string(body_series_units[i]));
  for (int i = 0; station_series[i]; i++)
    json_object_set_new(se, station_series[i], json_string(station_series_units[i]));
  for (int i = 0; pressure_series[i]; i++)
    json_object_set_new(se, pressure_series[i], json_string("Pa"));
  for (int i = 0; thermal && thermal_names[i]; i++)
    json_object_set_new(st, thermal_names[i], json_string(thermal_units[i]));
  if (thermal)
    json_object_set_new(se, "gas_temperature", json_string("K"));
  json_object_set_new(u, "summary", s);
  json_object_set_new(u, "stations", st);
  json_object_set_new(u, "series", se);
  return u;
}

static json_t *ride_conventions(void)
{
  return json_pack(
      "{s:s, s:s, s:s, s:s, s:s, s:s}", "axes", "x forward, z up; station 1 leads (front)",
      "zb", "body bounce at the CG, up +, from the static equilibrium", "th",
      "body pitch, nose up +", "deflection",
      "suspension deflection d_i = zw_i - (zb + l_i th), compression +", "force",
      "dF_i: suspension force minus its static value, pushing the body up and the wheel down",
      "track_force", "total track force mw g + W_i + T_i, below zero the wheel has lifted");
}

/* ---- checks shared by ride and ride-compare */

static void run_window_check(json_t *r, const char *ptr, struct api_ctx *ctx, int series)
{
  double d = json_number_value(json_object_get(r, "duration"));
  double rate = json_number_value(json_object_get(r, "output_rate"));
  double a = json_number_value(json_object_get(r, "analysis_start"));
  char p[API_PTR_MAX];
  if (!(a < d)) {
    api_fmt(p, sizeof p, "%s/analysis_start", ptr);
    api_ctx_error(ctx, p, "analysis_start (%.9g s) must be below duration (%.9g s)", a, d);
  }
  double n = round(d * rate) + 1;
  api_fmt(p, sizeof p, "%s/duration", ptr);
  if (n > RIDE_MAX_SAMPLES)
    api_ctx_error(ctx, p, "duration x output_rate gives %.0f samples, over the limit of %d",
                  n, RIDE_MAX_SAMPLES);
  else if (series && n > RIDE_MAX_SERIES_SAMPLES)
    api_ctx_error(ctx, p, "a series of %.0f samples is over the limit of %d per document; "
                  "shorten duration, lower output_rate, or series false", n,
                  RIDE_MAX_SERIES_SAMPLES);
}

static void road_core_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  struct ride_road rr;
  double *xb = NULL, *zb = NULL;
  struct sim_err err = {0};
  const json_t *road = json_object_get(r, "road");
  if (!road)
    return;
  if (api_road_to_core(road, &rr, &xb, &zb, &err) < 0 || ride_road_check(&rr, &err) < 0) {
    char p[200];
    api_fmt(p, sizeof p, "%s/road%s", ptr, err.field);
    api_ctx_error(ctx, p, "%s", err.text);
  }
  free(xb);
  free(zb);
}

#define RIDE_WINDOW_FIELDS                                                                    \
  {.name = "road", .type = API_F_OBJECT, .obj = &api_obj_road, .desc = "The road.",            \
   .flags = API_REQ},                                                                          \
      {.name = "duration", .type = API_F_NUMBER, .unit = "s", .desc = "Simulated time.",       \
       .def = "10", .flags = API_MINX, .min = 0, .max = 1e5},                                  \
      {.name = "output_rate", .type = API_F_NUMBER, .unit = "Hz",                              \
       .desc = "Output sample rate (the Wk/We filters need > 200 Hz).", .def = "1000",         \
       .flags = API_MINX, .min = 200, .max = 1e5},                                             \
      {.name = "analysis_start", .type = API_F_NUMBER, .unit = "s",                            \
       .desc = "Start of the metrics window.", .def = "0", .min = 0, .max = 1e5}

/* ---- ride */

static void ride_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  run_window_check(r, ptr, ctx, json_is_true(json_object_get(r, "series")));
  road_core_check(r, ptr, ctx);
}

static const struct api_field ride_fields[] = {
    {.name = "vehicle", .type = API_F_OBJECT, .obj = &api_obj_vehicle,
     .desc = "The vehicle (absent: preset bmp1)."},
    RIDE_WINDOW_FIELDS,
    {.name = "series", .type = API_F_BOOLEAN, .desc = "Include the time series.",
     .def = "false"},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(ride_inputs, "ride", ride_fields, ride_check);

static json_t *ride_summary_json(const struct ride_summary *s)
{
  const double v[] = {s->body_displacement_rms,   s->body_displacement_peak,
                      s->body_acceleration_rms,   s->body_acceleration_peak,
                      s->pitch_angle_rms,         s->pitch_angle_peak,
                      s->pitch_acceleration_rms,  s->pitch_acceleration_peak,
                      s->seat_acceleration_rms,   s->seat_acceleration_peak,
                      s->seat_acceleration_wk_rms, s->seat_vdv,
                      s->seat_absorbed_power,     s->pitch_acceleration_we_rms};
  json_t *o = json_object();
  int bad = !o;
  for (int i = 0; !bad && i < 14; i++)
    api_set(o, ride_summary_names[i], api_real(v[i]), &bad);
  api_set(o, "liftoff_count", json_integer(s->liftoff_count), &bad);
  return api_built(o, bad);
}

static json_t *stations_json(const struct ride_result *res)
{
  json_t *a = json_array();
  for (int i = 0; a && i < res->n_stations; i++) {
    const struct ride_station_summary *s = &res->stations[i];
    json_t *o = json_pack("{s:o, s:o, s:o, s:i, s:o, s:o}", "deflection_min",
                          api_real(s->deflection_min), "deflection_max",
                          api_real(s->deflection_max), "track_force_min",
                          api_real(s->track_force_min), "liftoff_count", s->liftoff_count,
                          "static_load", api_real(s->static_load), "charge_pressure",
                          api_real(s->charge_pressure));
    /* unilateral contact: track_force_min is the applied (clipped) force, >= 0; the
     * unclipped minimum beside it (API.md's 2026-12-16 revision) */
    if (o && res->unilateral &&
        json_object_set_new(o, "track_force_min_unclipped",
                            api_real(s->track_force_min_unclipped)) < 0) {
      json_decref(o);
      o = NULL;
    }
    if (o && s->has_diag &&
        (api_diag_members(o, &s->diag) < 0 || /* MODEL 6.1 */
         json_object_set_new(o, "deflection_velocity_rms",
                             api_real(s->deflection_velocity_rms)) < 0)) {
      json_decref(o);
      o = NULL;
    }
    if (o && s->has_gas_thermal && /* MODEL 6.3 */
        (json_object_set_new(o, "gas_hysteresis_energy", api_real(s->gas_hysteresis_energy)) < 0 ||
         json_object_set_new(o, "gas_temperature_min", api_real(s->gas_temperature_min)) < 0 ||
         json_object_set_new(o, "gas_temperature_max", api_real(s->gas_temperature_max)) < 0)) {
      json_decref(o);
      o = NULL;
    }
    if (o && res->has_fit_range &&
        json_object_set_new(o, "outside_fit_range", api_real(s->outside_fit_range)) < 0) {
      json_decref(o);
      o = NULL;
    }
    if (!o || json_array_append_new(a, o) < 0) {
      json_decref(a);
      return NULL;
    }
  }
  return a;
}

/* The warnings of every hsu station (MODEL 6.1), station order; new reference or NULL. */
static json_t *ride_warnings_json(const struct ride_result *res)
{
  json_t *a = json_array();
  for (int i = 0; a && i < res->n_stations; i++)
    if (api_warnings_append(a, res->stations[i].warnings, res->stations[i].n_warnings,
                            i + 1) < 0) {
      json_decref(a);
      return NULL;
    }
  return a;
}

static json_t *ride_series_json(const struct ride_series *s)
{
  const double *body[] = {s->t,
                          s->zb,
                          s->th,
                          s->zb_velocity,
                          s->th_velocity,
                          s->zb_acceleration,
                          s->th_acceleration,
                          s->seat_acceleration,
                          s->seat_acceleration_wk};
  const double *sta[] = {s->zw, s->zr, s->deflection, s->force, s->track_force};
  json_t *o = json_object();
  int bad = !o;
  for (int i = 0; !bad && body_series[i]; i++)
    api_set(o, body_series[i], api_real_array(body[i], s->n), &bad);
  for (int j = 0; !bad && station_series[j]; j++) {
    json_t *a = json_array();
    for (int i = 0; a && i < s->n_stations; i++)
      if (json_array_append_new(a, api_real_array(sta[j] + (size_t)i * s->n, s->n)) < 0)
        bad = 1;
    api_set(o, station_series[j], a, &bad);
  }
  const double *pres[] = {s->p1, s->p2};
  for (int j = 0; !bad && s->p1 && pressure_series[j]; j++) {
    json_t *a = json_array();
    for (int i = 0; a && i < s->n_stations; i++)
      if (json_array_append_new(a, api_real_array(pres[j] + (size_t)i * s->n, s->n)) < 0)
        bad = 1;
    api_set(o, pressure_series[j], a, &bad);
  }
  if (!bad && s->gas_temperature) { /* thermal gas stations */
    json_t *a = json_array();
    for (int i = 0; a && i < s->n_stations; i++)
      if (json_array_append_new(a, api_real_array(s->gas_temperature + (size_t)i * s->n,
                                                  s->n)) < 0)
        bad = 1;
    api_set(o, "gas_temperature", a, &bad);
  }
  api_set(o, "analysis_first", json_integer((json_int_t)s->analysis_first), &bad);
  return api_built(o, bad);
}

/* Runs one vehicle (resolved) over the road of r. ptr: the vehicle's input pointer. */
static int ride_one(const json_t *r, const json_t *vehicle, const char *vptr, int series,
                    const struct api_control *ctl, struct ride_result *res, struct sim_err *err)
{
  struct ride_vehicle rv;
  struct ride_road rr;
  double *xb = NULL, *zb = NULL;
  int bad = 0, rc = -1;
  struct ride_run_options opt = {0};
  opt.duration = api_num(r, "duration", &bad);
  opt.output_rate = api_num(r, "output_rate", &bad);
  opt.analysis_start = api_num(r, "analysis_start", &bad);
  opt.series = series;
  if (bad)
    return sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved");
  if (api_vehicle_to_core(vehicle, &rv, err) < 0)
    return -1;
  if (api_road_to_core(json_object_get(r, "road"), &rr, &xb, &zb, err) < 0)
    return -1;
  struct api_progress_map map = {.lo = 0, .hi = 100};
  struct sim_control hc;
  api_hsu_control(ctl, &map, &hc);
  memset(res, 0, sizeof *res);
  if (ride_run(&rv, &rr, &opt, &hc, res, err) < 0) {
    /* the core names "/vehicle/...", "/road/...", "/duration"...; a compare vehicle sits at
     * "/vehicles/<k>" */
    if (strcmp(vptr, "/vehicle") != 0 && strncmp(err->field, "/vehicle", 8) == 0 &&
        (err->field[8] == '/' || err->field[8] == '\0')) {
      char rest[96];
      api_fmt(rest, sizeof rest, "%s", err->field + 8);
      api_fmt(err->field, sizeof err->field, "%s%s", vptr, rest);
    }
    api_err_prefix(err, "/inputs");
    goto cleanup;
  }
  rc = 0;
cleanup:
  free(xb);
  free(zb);
  return rc;
}

static json_t *ride_run_doc(const json_t *r, const struct api_control *ctl, struct sim_err *err)
{
  int bad = 0;
  int series = api_bool(r, "series", &bad);
  struct ride_result res = {0};
  if (bad) {
    sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved");
    return NULL;
  }
  if (ride_one(r, json_object_get(r, "vehicle"), "/vehicle", series, ctl, &res, err) < 0)
    return NULL;
  json_t *doc = json_object();
  bad = !doc;
  if (!bad) {
    api_set(doc, "summary", ride_summary_json(&res.summary), &bad);
    api_set(doc, "stations", stations_json(&res), &bad);
    api_set(doc, "warnings", ride_warnings_json(&res), &bad);
    if (series)
      api_set(doc, "series", ride_series_json(&res.series), &bad);
    api_set(doc, "solver", api_solver_json(&res.solver), &bad);
    api_set(doc, "units", ride_units(res.n_stations > 0 && res.stations[0].has_gas_thermal),
            &bad);
    api_set(doc, "conventions", ride_conventions(), &bad);
  }
  ride_result_free(&res);
  return api_result_built(doc, bad, err);
}

static int ride_csv(const json_t *result, struct api_buf *b)
{
  const json_t *s = json_object_get(result, "series");
  if (!s)
    return api_csv_summary(result, ride_summary_names, b);
  size_t ns = json_array_size(json_object_get(s, "zw"));
  api_csv_names(b, body_series, 0);
  for (int j = 0; station_series[j]; j++)
    for (size_t i = 0; i < ns; i++)
      api_buf_printf(b, ",%s_%zu", station_series[j], i + 1);
  int pressures = json_object_get(s, "p1") != NULL; /* hsu stations */
  for (int j = 0; pressures && pressure_series[j]; j++)
    for (size_t i = 0; i < ns; i++)
      api_buf_printf(b, ",%s_%zu", pressure_series[j], i + 1);
  const json_t *gt = json_object_get(s, "gas_temperature"); /* thermal gas stations */
  for (size_t i = 0; gt && i < ns; i++)
    api_buf_printf(b, ",gas_temperature_%zu", i + 1);
  api_buf_printf(b, "\n");
  size_t n = json_array_size(json_object_get(s, "t"));
  for (size_t k = 0; k < n; k++) {
    api_csv_elements(b, s, body_series, k, 0);
    for (int j = 0; station_series[j]; j++)
      for (size_t i = 0; i < ns; i++) {
        api_buf_printf(b, ",");
        api_csv_value(b, json_array_get(json_array_get(json_object_get(s, station_series[j]), i),
                                        k));
      }
    for (int j = 0; pressures && pressure_series[j]; j++)
      for (size_t i = 0; i < ns; i++) {
        api_buf_printf(b, ",");
        api_csv_value(b, json_array_get(
                             json_array_get(json_object_get(s, pressure_series[j]), i), k));
      }
    for (size_t i = 0; gt && i < ns; i++) {
      api_buf_printf(b, ",");
      api_csv_value(b, json_array_get(json_array_get(gt, i), k));
    }
    api_buf_printf(b, "\n");
  }
  return 0;
}

const struct api_process api_proc_ride = {
    .id = "ride",
    .title = "Half-vehicle ride",
    .description = "One 8-DOF half vehicle over one road (MODEL 2): ride metrics (ISO 2631-1 "
                   "Wk/We, VDV, absorbed power), per-station deflection and track force.",
    .inputs = &ride_inputs,
    .outputs_description =
        "{\"summary\": {body_displacement_rms, body_displacement_peak, body_acceleration_rms, "
        "body_acceleration_peak, pitch_angle_rms, pitch_angle_peak, pitch_acceleration_rms, "
        "pitch_acceleration_peak, seat_acceleration_rms, seat_acceleration_peak, "
        "seat_acceleration_wk_rms, seat_vdv, seat_absorbed_power, pitch_acceleration_we_rms, "
        "liftoff_count}, \"stations\": [{deflection_min, deflection_max, track_force_min, "
        "track_force_min_unclipped (unilateral contact), "
        "liftoff_count, static_load, charge_pressure, and for hsu stations max_pressure, "
        "min_pressure, max_jet_velocity, min_gas_volume_fraction, mean_dissipated_power, "
        "deflection_velocity_rms, and with gas_model thermal gas_hysteresis_energy (J, the "
        "gas's absorbed work over the window), gas_temperature_min, gas_temperature_max}], "
        "\"warnings\": [{code, message, value, limit, station, chamber, time}] (MODEL 6.1), "
        "\"series\" (with series: true; hsu stations add p1, p2, thermal ones "
        "gas_temperature), "
        "\"solver\", \"units\", \"conventions\"}",
    .run = ride_run_doc,
    .csv = ride_csv,
};

/* ---- ride-compare */

static void compare_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  const json_t *vs = json_object_get(r, "vehicles");
  run_window_check(r, ptr, ctx, json_is_true(json_object_get(r, "series")));
  /* one document holds every vehicle's series: the per-document sample limit counts them all */
  double n = round(json_number_value(json_object_get(r, "duration")) *
                   json_number_value(json_object_get(r, "output_rate"))) + 1;
  if (json_is_true(json_object_get(r, "series")) && n <= RIDE_MAX_SERIES_SAMPLES &&
      n * (double)json_array_size(vs) > RIDE_MAX_SERIES_SAMPLES) {
    char p[API_PTR_MAX];
    api_fmt(p, sizeof p, "%s/series", ptr);
    api_ctx_error(ctx, p, "%zu vehicles x %.0f samples is over the limit of %d samples per "
                  "document; shorten duration, lower output_rate, or series false",
                  json_array_size(vs), n, RIDE_MAX_SERIES_SAMPLES);
  }
  road_core_check(r, ptr, ctx);
  for (size_t i = 0; i < json_array_size(vs); i++) {
    const char *ni = json_string_value(json_object_get(json_array_get(vs, i), "name"));
    for (size_t j = 0; ni && j < i; j++) {
      const char *nj = json_string_value(json_object_get(json_array_get(vs, j), "name"));
      if (nj && strcmp(ni, nj) == 0) {
        char p[API_PTR_MAX];
        api_fmt(p, sizeof p, "%s/vehicles/%zu/name", ptr, i);
        api_ctx_error(ctx, p, "name \"%s\" is also vehicle %zu's: names must be unique", ni, j);
      }
    }
  }
}

static const struct api_field compare_fields[] = {
    {.name = "vehicles", .type = API_F_OBJECT_ARRAY, .obj = &api_obj_compare_vehicle,
     .desc = "The vehicles, each {name, ...vehicle fields or preset}.", .flags = API_REQ,
     .min_items = 1, .max_items = API_MAX_COMPARE_VEHICLES},
    RIDE_WINDOW_FIELDS,
    {.name = "series", .type = API_F_BOOLEAN,
     .desc = "Include each vehicle's time series (as ride's), for overlaid plots.",
     .def = "false"},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(compare_inputs, "ride-compare", compare_fields, compare_check);

static size_t compare_count(const json_t *r)
{
  return json_array_size(json_object_get(r, "vehicles"));
}

static json_t *compare_case(const json_t *r, size_t i, const struct api_control *ctl,
                            struct sim_err *err)
{
  const json_t *v = json_array_get(json_object_get(r, "vehicles"), i);
  const char *name = json_string_value(json_object_get(v, "name"));
  if (!v || !name) {
    sim_err_set(err, SIM_E_INTERNAL, "/inputs/vehicles", "inputs are not resolved");
    return NULL;
  }
  char vptr[64];
  api_fmt(vptr, sizeof vptr, "/vehicles/%zu", i);
  struct ride_result res = {0};
  struct sim_err cerr = {0};
  int bad = 0;
  json_t *part = json_object();
  if (!part) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    return NULL;
  }
  api_set(part, "name", json_string(name), &bad);
  int series = json_is_true(json_object_get(r, "series"));
  if (ride_one(r, v, vptr, series, ctl, &res, &cerr) < 0) {
    if (cerr.code == SIM_E_CANCELLED || cerr.code == SIM_E_TIMEOUT ||
        cerr.code == SIM_E_NOMEM || cerr.code == SIM_E_INTERNAL) {
      *err = cerr;
      json_decref(part);
      return NULL;
    }
    api_set(part, "error", api_problem_from_err(&cerr), &bad);
  } else {
    api_set(part, "summary", ride_summary_json(&res.summary), &bad);
    api_set(part, "stations", stations_json(&res), &bad);
    api_set(part, "warnings", ride_warnings_json(&res), &bad);
    api_set(part, "solver", api_solver_json(&res.solver), &bad);
    if (series)
      api_set(part, "series", ride_series_json(&res.series), &bad);
  }
  ride_result_free(&res);
  return api_result_built(part, bad, err);
}

static json_t *compare_merge(const json_t *r, json_t *parts, struct sim_err *err)
{
  (void)r;
  size_t i;
  json_t *p;
  int thermal = 0; /* a vehicle with thermal-gas stations */
  json_array_foreach(parts, i, p) thermal |= json_object_get(json_array_get(
      json_object_get(p, "stations"), 0), "gas_hysteresis_energy") != NULL;
  return api_cases_doc("results", parts, 0, ride_units(thermal), ride_conventions(), err);
}

static void compare_csv_header(struct api_buf *b)
{
  api_buf_printf(b, "name,");
  api_csv_names(b, ride_summary_names, 0);
}

static void compare_csv_row(struct api_buf *b, const json_t *c)
{
  api_csv_value(b, json_object_get(c, "name"));
  api_csv_members(b, json_object_get(c, "summary"), ride_summary_names, 1);
}

static int compare_csv(const json_t *result, struct api_buf *b)
{
  return api_cases_csv(result, "results", compare_csv_header, compare_csv_row, b);
}

const struct api_process api_proc_ride_compare = {
    .id = "ride-compare",
    .title = "Vehicles compared over one road",
    .description = "Several vehicles over the same road, side by side (one case per vehicle; "
                   "a vehicle whose run fails carries its problem document).",
    .inputs = &compare_inputs,
    .outputs_description = "{\"results\": [{\"name\", \"summary\" | \"error\", \"stations\", "
                           "\"warnings\", \"solver\", \"series\" (with series: true, as "
                           "ride's)}], \"failed_cases\", \"units\", \"conventions\"}",
    .case_count = compare_count,
    .run_case = compare_case,
    .merge = compare_merge,
    .csv = compare_csv,
};

/* ---- ride-frequency-response */

static void fr_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  char p[API_PTR_MAX];
  if (!json_is_true(json_object_get(r, "in_phase")) && !json_object_get(r, "speed")) {
    api_fmt(p, sizeof p, "%s/speed", ptr);
    api_ctx_error(ctx, p, "speed is required unless in_phase is true");
  }
  json_int_t c = json_integer_value(json_object_get(r, "cycles"));
  json_int_t ac = json_integer_value(json_object_get(r, "analysis_cycles"));
  if (c < ac + 1) {
    api_fmt(p, sizeof p, "%s/cycles", ptr);
    api_ctx_error(ctx, p, "cycles (%lld) must be at least analysis_cycles + 1 (%lld)",
                  (long long)c, (long long)(ac + 1));
  }
  double st = json_number_value(json_object_get(r, "settle_time"));
  double spc = (double)json_integer_value(json_object_get(r, "samples_per_cycle"));
  const json_t *fs = json_object_get(r, "frequencies");
  for (size_t i = 0; i < json_array_size(fs); i++) {
    double f = json_number_value(json_array_get(fs, i));
    double periods = fmax((double)c, ceil(st * f) + (double)ac);
    if (periods * spc + 1 > RIDE_MAX_SAMPLES) {
      api_fmt(p, sizeof p, "%s/frequencies/%zu", ptr, i);
      api_ctx_error(ctx, p, "at %.9g Hz the run needs %.0f periods x %.0f samples, over the "
                    "limit of %d samples", f, periods, spc, RIDE_MAX_SAMPLES);
      break;
    }
  }
}

static const struct api_field fr_fields[] = {
    {.name = "vehicle", .type = API_F_OBJECT, .obj = &api_obj_vehicle,
     .desc = "The vehicle (absent: preset bmp1)."},
    {.name = "frequencies", .type = API_F_ARRAY, .unit = "Hz", .desc = "Frequencies.",
     .def = "[0.5, 1, 1.5, 2, 3, 4, 6, 8, 10]", .flags = API_MINX, .min = 0, .max = 1000,
     .min_items = 1, .max_items = RIDE_MAX_FREQUENCIES},
    {.name = "amplitude", .type = API_F_NUMBER, .unit = "m", .desc = "Road amplitude A.",
     .def = "0.01", .flags = API_MINX, .min = 0, .max = 1},
    {.name = "speed", .type = API_F_NUMBER, .unit = "m/s",
     .desc = "Vehicle speed (station delays tau_i = (l_1 - l_i)/v); required unless in_phase.",
     .flags = API_OPT | API_MINX, .min = 0, .max = 1000},
    {.name = "in_phase", .type = API_F_BOOLEAN, .desc = "true: pure heave input (tau_i = 0).",
     .def = "false"},
    {.name = "cycles", .type = API_F_INTEGER, .unit = "-", .desc = "Minimum periods simulated.",
     .def = "20", .min = 2, .max = 100000},
    {.name = "settle_time", .type = API_F_NUMBER, .unit = "s",
     .desc = "Start-up transient to outlast: periods = max(cycles, ceil(settle_time f) + "
             "analysis_cycles).",
     .def = "10", .min = 0, .max = 1e4},
    {.name = "analysis_cycles", .type = API_F_INTEGER, .unit = "-",
     .desc = "Last periods reduced by the DFT.", .def = "5", .min = 1, .max = 10000},
    {.name = "samples_per_cycle", .type = API_F_INTEGER, .unit = "-",
     .desc = "Samples per period.", .def = "200", .min = 8, .max = 100000},
    API_SOLVER_FIELDS,
    {.name = NULL}};

API_PROCESS_INPUTS(fr_inputs, "ride-frequency-response", fr_fields, fr_check);

static int fr_options(const json_t *r, struct ride_fr_options *o)
{
  int bad = 0;
  ride_fr_defaults(o);
  o->amplitude = api_num(r, "amplitude", &bad);
  const json_t *sp = json_object_get(r, "speed");
  o->speed = sp ? json_number_value(sp) : 0;
  o->in_phase = api_bool(r, "in_phase", &bad);
  o->cycles = (int)api_int(r, "cycles", &bad);
  o->settle_time = api_num(r, "settle_time", &bad);
  o->analysis_cycles = (int)api_int(r, "analysis_cycles", &bad);
  o->samples_per_cycle = (int)api_int(r, "samples_per_cycle", &bad);
  return bad ? -1 : 0;
}

static size_t fr_count(const json_t *r)
{
  return json_array_size(json_object_get(r, "frequencies"));
}

static json_t *fr_point_json(const struct ride_fr_point *p, int with_solver)
{
  json_t *o = json_pack("{s:o, s:o, s:o, s:o, s:o, s:o, s:o}", "frequency", api_real(p->frequency),
                        "body_bounce", api_real(p->body_bounce), "pitch", api_real(p->pitch),
                        "body_acceleration", api_real(p->body_acceleration), "pitch_acceleration",
                        api_real(p->pitch_acceleration), "body_bounce_phase",
                        api_real(p->body_bounce_phase), "pitch_phase", api_real(p->pitch_phase));
  if (o && with_solver) {
    json_object_set_new(o, "periods", json_integer(p->periods));
    json_object_set_new(o, "solver", api_solver_json(&p->solver));
  }
  return o;
}

static json_t *fr_case(const json_t *r, size_t i, const struct api_control *ctl,
                       struct sim_err *err)
{
  struct ride_vehicle rv;
  struct ride_fr_options o;
  struct ride_fr_point pt;
  const json_t *f = json_array_get(json_object_get(r, "frequencies"), i);
  if (!f || fr_options(r, &o) < 0) {
    sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved");
    return NULL;
  }
  if (api_vehicle_to_core(json_object_get(r, "vehicle"), &rv, err) < 0)
    return NULL;
  struct api_progress_map map = {.lo = 0, .hi = 100};
  struct sim_control hc;
  api_hsu_control(ctl, &map, &hc);
  memset(&pt, 0, sizeof pt);
  if (ride_frequency_response_point(&rv, &o, json_number_value(f), &hc, &pt, err) < 0) {
    if (strcmp(err->field, "/frequencies") == 0) {
      char p[96];
      api_fmt(p, sizeof p, "/frequencies/%zu", i);
      api_fmt(err->field, sizeof err->field, "%s", p);
    }
    api_err_prefix(err, "/inputs");
    return NULL;
  }
  json_t *part = fr_point_json(&pt, 1);
  if (!part)
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
  return part;
}

static const char *const fr_names[] = {"body_bounce", "pitch", "body_acceleration",
                                       "pitch_acceleration", "body_bounce_phase", "pitch_phase",
                                       NULL};

/* {"frequencies": [...], "body_bounce": [...], ...} from an array of point objects. */
static json_t *fr_columns(const json_t *points, int with_solver, int *bad)
{
  json_t *doc = json_object();
  if (!doc) {
    *bad = 1;
    return NULL;
  }
  json_t *fq = json_array();
  api_set(doc, "frequencies", fq, bad);
  for (int k = 0; fr_names[k]; k++)
    api_set(doc, fr_names[k], json_array(), bad);
  json_t *periods = with_solver ? json_array() : NULL;
  json_t *solver = with_solver ? json_array() : NULL;
  if (with_solver) {
    api_set(doc, "periods", periods, bad);
    api_set(doc, "solver", solver, bad);
  }
  if (*bad)
    return doc;
  size_t i;
  const json_t *p;
  json_array_foreach(points, i, p)
  {
    json_array_append(fq, json_object_get(p, "frequency"));
    for (int k = 0; fr_names[k]; k++)
      json_array_append(json_object_get(doc, fr_names[k]), json_object_get(p, fr_names[k]));
    if (with_solver) {
      json_array_append(periods, json_object_get(p, "periods"));
      json_array_append(solver, json_object_get(p, "solver"));
    }
  }
  return doc;
}

static json_t *fr_merge(const json_t *r, json_t *parts, struct sim_err *err)
{
  int bad = 0;
  struct ride_vehicle rv;
  struct ride_fr_options o;
  double *fs = NULL;
  struct ride_fr_point *ex = NULL;
  json_t *doc = NULL;
  if (fr_options(r, &o) < 0 || api_vehicle_to_core(json_object_get(r, "vehicle"), &rv, err) < 0) {
    if (err->code == SIM_OK)
      sim_err_set(err, SIM_E_INTERNAL, "/inputs", "inputs are not resolved");
    return NULL;
  }
  doc = fr_columns(parts, 1, &bad);
  if (!bad) {
    /* the per-frequency solver statistics go under solver.per_frequency: the top-level
     * solver object reports the tolerances (MODEL 5) */
    json_t *per = json_incref(json_object_get(doc, "solver"));
    api_set(doc, "solver", json_pack("{s:o}", "per_frequency", per), &bad);
  }
  if (!bad && ride_vehicle_is_linear(&rv)) {
    size_t nf = 0;
    fs = api_num_array(r, "frequencies", &nf, &bad);
    ex = fs ? calloc(nf, sizeof *ex) : NULL;
    if (!ex)
      bad = 1;
    else if (ride_frequency_response_exact(&rv, &o, fs, nf, ex, err) < 0) {
      api_err_prefix(err, "/inputs");
      json_decref(doc);
      doc = NULL;
      goto cleanup;
    } else {
      json_t *pts = json_array();
      for (size_t i = 0; pts && i < nf; i++)
        json_array_append_new(pts, fr_point_json(&ex[i], 0));
      api_set(doc, "exact", fr_columns(pts, 0, &bad), &bad);
      json_decref(pts);
    }
  }
  if (!bad) {
    api_set(doc, "units",
            json_pack("{s:s, s:s, s:s, s:s, s:s, s:s, s:s}", "frequencies", "Hz", "body_bounce",
                      "m/m", "pitch", "rad/m", "body_acceleration", "(m/s^2)/m",
                      "pitch_acceleration", "(rad/s^2)/m", "body_bounce_phase", "rad",
                      "pitch_phase", "rad"),
            &bad);
    api_set(doc, "conventions",
            json_pack("{s:s, s:s}", "amplitudes",
                      "steady-state amplitude per unit road amplitude (single-frequency DFT over "
                      "the last analysis_cycles periods)",
                      "phases", "relative to the road at station 1, sin(omega t)"),
            &bad);
  }
  doc = api_result_built(doc, bad, err);
cleanup:
  free(fs);
  free(ex);
  return doc;
}

static int fr_csv(const json_t *result, struct api_buf *b)
{
  const json_t *fq = json_object_get(result, "frequencies");
  if (!json_is_array(fq))
    return -1;
  const json_t *ex = json_object_get(result, "exact");
  api_buf_printf(b, "frequency");
  api_csv_names(b, fr_names, 1);
  if (ex)
    for (int k = 0; fr_names[k]; k++)
      api_buf_printf(b, ",exact_%s", fr_names[k]);
  api_buf_printf(b, "\n");
  for (size_t i = 0; i < json_array_size(fq); i++) {
    api_csv_value(b, json_array_get(fq, i));
    api_csv_elements(b, result, fr_names, i, 1);
    if (ex)
      api_csv_elements(b, ex, fr_names, i, 1);
    api_buf_printf(b, "\n");
  }
  return 0;
}

const struct api_process api_proc_ride_frequency_response = {
    .id = "ride-frequency-response",
    .title = "Vehicle frequency response",
    .description = "Body response per unit road amplitude at each frequency (MODEL 2.7), from "
                   "time-domain runs (one case per frequency); plus the exact frequency-domain "
                   "response (\"exact\") for an all-torsion_bar, bilateral vehicle.",
    .inputs = &fr_inputs,
    .outputs_description = "{\"frequencies\": [], \"body_bounce\": [], \"pitch\": [], "
                           "\"body_acceleration\": [], \"pitch_acceleration\": [], phases, "
                           "\"periods\", \"solver\": {rtol, atol_scale, per_frequency: []}, \"exact\" "
                           "(linear vehicles), \"units\"}",
    .case_count = fr_count,
    .run_case = fr_case,
    .merge = fr_merge,
    .csv = fr_csv,
};

/* ---- ride-modes */

static const struct api_field modes_fields[] = {
    {.name = "vehicle", .type = API_F_OBJECT, .obj = &api_obj_vehicle,
     .desc = "The vehicle (absent: preset bmp1)."},
    {.name = NULL}};

API_PROCESS_INPUTS(modes_inputs, "ride-modes", modes_fields, NULL);

static json_t *modes_run(const json_t *r, const struct api_control *ctl, struct sim_err *err)
{
  struct ride_vehicle rv;
  struct ride_modes *m = calloc(1, sizeof *m);
  json_t *doc = NULL;
  int bad = 0;
  if (!m) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    return NULL;
  }
  if (api_vehicle_to_core(json_object_get(r, "vehicle"), &rv, err) < 0)
    goto cleanup;
  if (ride_modes(&rv, m, err) < 0) {
    if (strncmp(err->field, "/vehicle", 8) != 0 && err->field[0])
      api_err_prefix(err, "/vehicle");
    api_err_prefix(err, "/inputs");
    goto cleanup;
  }
  doc = json_object();
  bad = !doc;
  json_t *modes = json_array();
  api_set(doc, "modes", modes, &bad);
  for (int i = 0; !bad && i < m->n_dof; i++) {
    const struct ride_mode *md = &m->modes[i];
    json_t *o = json_pack("{s:o, s:o, s:o, s:o, s:b, s:o}", "frequency", api_real(md->frequency),
                          "damped_frequency", api_real(md->damped_frequency), "damping_ratio",
                          api_real(md->damping_ratio), "shape",
                          api_real_array(md->shape, (size_t)m->n_dof), "repeated", md->repeated,
                          "mac", api_real(md->mac));
    if (!o || json_array_append_new(modes, o) < 0)
      bad = 1;
  }
  json_t *dof = json_pack("[s,s]", "zb", "th");
  for (int i = 0; dof && i < m->n_dof - 2; i++) {
    char n[16];
    api_fmt(n, sizeof n, "zw_%d", i + 1);
    json_array_append_new(dof, json_string(n));
  }
  api_set(doc, "dof", dof, &bad);
  api_set(doc, "units",
          json_pack("{s:s, s:s, s:s, s:s}", "frequency", "Hz", "damped_frequency", "Hz",
                    "damping_ratio", "-", "shape", "m for zb and zw_i, rad for th; largest-"
                    "magnitude entry +1"),
          &bad);
  api_set(doc, "conventions",
          json_pack("{s:s, s:s}", "repeated",
                    "true: another undamped frequency within 1e-9 relative; the shape is one "
                    "basis vector of the eigenspace",
                    "damping", "hsu vehicles: linearised at the static state; the orifice "
                    "damping then depends on transition_pressure (MODEL 2.7)"),
          &bad);
  doc = api_result_built(doc, bad, err);
cleanup:
  free(m);
  return doc;
}

static int modes_csv(const json_t *result, struct api_buf *b)
{
  const json_t *modes = json_object_get(result, "modes");
  const json_t *dof = json_object_get(result, "dof");
  if (!json_is_array(modes))
    return -1;
  api_buf_printf(b, "mode,frequency,damped_frequency,damping_ratio,repeated");
  for (size_t i = 0; i < json_array_size(dof); i++)
    api_buf_printf(b, ",shape_%s", json_string_value(json_array_get(dof, i)));
  api_buf_printf(b, "\n");
  size_t i;
  const json_t *m;
  json_array_foreach(modes, i, m)
  {
    api_buf_printf(b, "%zu,", i + 1);
    api_csv_value(b, json_object_get(m, "frequency"));
    api_buf_printf(b, ",");
    api_csv_value(b, json_object_get(m, "damped_frequency"));
    api_buf_printf(b, ",");
    api_csv_value(b, json_object_get(m, "damping_ratio"));
    api_buf_printf(b, ",");
    api_csv_value(b, json_object_get(m, "repeated"));
    const json_t *s = json_object_get(m, "shape");
    for (size_t k = 0; k < json_array_size(s); k++) {
      api_buf_printf(b, ",");
      api_csv_value(b, json_array_get(s, k));
    }
    api_buf_printf(b, "\n");
  }
  return 0;
}

const struct api_process api_proc_ride_modes = {
    .id = "ride-modes",
    .title = "Vehicle natural modes",
    .description = "Undamped natural frequencies and mode shapes of the (linearised) 8-DOF "
                   "system, and damped frequencies and damping ratios (MODEL 2.7).",
    .inputs = &modes_inputs,
    .outputs_description = "{\"modes\": [{\"frequency\", \"damped_frequency\", \"damping_ratio\", "
                           "\"shape\", \"repeated\", \"mac\"}], \"dof\", \"units\"}",
    .run = modes_run,
    .csv = modes_csv,
};
