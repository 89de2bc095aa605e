/*
 * api_limit.c - process ride-limit (MODEL 4, API.md revision of 2026-12-16): the speed at
 * which the driver's absorbed power reaches absorbed_power_limit over a course of each RMS
 * roughness, and the speed at which a half-round obstacle of each height gives
 * peak_acceleration_limit (g) at the seat. Core in core/ride_limit.h.
 *
 * Cases (api.h): one per curve point, the roughness points first (case i < nr: roughness[i]),
 * then the obstacles (case nr + j: obstacles[j]). A case is a point's whole speed search; its
 * partial result is the point's entry plus its "solver" counters and "simulated_time", which
 * the merge sums into the document's solver member. Each case depends only on the resolved
 * inputs and its index, so spreading the cases over workers gives the same bytes as running
 * them in order.
 *
 * Result: {"roughness": [{"rms", "rms_measured", "gd0" | "scale", "limit_speed",
 * "limited_by", "runs": [{"speed", "absorbed_power"[, "error"]}]}], "obstacles": [{"height",
 * "limit_speed", "limited_by", "runs": [{"speed", "peak_acceleration"[, "error"]}]}],
 * "solver": {counters summed over every run, "rtol", "atol_scale" (the tolerances used, MODEL 5),
 * "runs", "simulated_time"}, "units",
 * "conventions"}. A run that bottomed out (stroke_exceeded, invalid_pressure) counts as over the
 * limit: its figure is null and "error" holds its problem document.
 */
#include "api_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride_limit.h"

/* Listed speeds up to 1e4 m/s (far above any vehicle; the bisection bound in ride_limit.h
 * assumes it). */
#define LIMIT_MAX_SPEED 1e4
/* Curve points per curve: each is a whole search of up to ~30 runs. */
#define LIMIT_MAX_POINTS 100

static const struct api_field limit_fields[] = {
    {.name = "vehicle", .type = API_F_OBJECT, .obj = &api_obj_vehicle,
     .desc = "The vehicle (absent: preset bmp1)."},
    {.name = "road", .type = API_F_OBJECT, .obj = &api_obj_course,
     .desc = "The base course (iso8608 or profile), scaled to each RMS; its speed is replaced "
             "by each run's.",
     .def = "{\"type\": \"iso8608\", \"n_min\": 0.05, \"speed\": 1}"},
    {.name = "roughness", .type = API_F_ARRAY, .unit = "m",
     .desc = "RMS elevations sigma of the course (0.1 m samples, line removed); [] skips the "
             "curve.",
     .def = "[0.0127, 0.0254, 0.0381, 0.0508, 0.0762, 0.1016]", .flags = API_MINX, .min = 0,
     .max = 1, .min_items = 0, .max_items = LIMIT_MAX_POINTS},
    {.name = "obstacles", .type = API_F_ARRAY, .unit = "m",
     .desc = "Half-round obstacle heights h; [] skips the curve.",
     .def = "[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]", .flags = API_MINX, .min = 0, .max = 1,
     .min_items = 0, .max_items = LIMIT_MAX_POINTS},
    {.name = "speeds", .type = API_F_ARRAY, .unit = "m/s",
     .desc = "Listed speeds, strictly increasing: tried upward to the first over the limit.",
     .def = "[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]",
     .flags = API_MINX | API_INCR, .min = 0, .max = LIMIT_MAX_SPEED, .min_items = 1,
     .max_items = RIDE_LIMIT_MAX_SPEEDS},
    {.name = "speed_tolerance", .type = API_F_NUMBER, .unit = "m/s",
     .desc = "Bisection stops when the bracket is narrower than this.", .def = "0.05",
     .flags = API_MINX, .min = 0, .max = 100},
    {.name = "absorbed_power_limit", .type = API_F_NUMBER, .unit = "W",
     .desc = "Driver's absorbed power limit (NRMM: 6 W).", .def = "6", .flags = API_MINX,
     .min = 0, .max = 1e6},
    {.name = "peak_acceleration_limit", .type = API_F_NUMBER, .unit = "g",
     .desc = "Peak of the 30 Hz low-passed seat acceleration (NRMM: 2.5 g).", .def = "2.5",
     .flags = API_MINX, .min = 0, .max = 1000},
    {.name = "course_length", .type = API_F_NUMBER, .unit = "m",
     .desc = "Course length: the RMS is measured over [0, course_length]; a run lasts "
             "course_length/v.",
     .def = "300", .flags = API_MINX, .min = 0, .max = 1e5},
    {.name = "wheel_radius", .type = API_F_NUMBER, .unit = "m",
     .desc = "Road wheel radius R of the obstacle envelope (assumption: BMP-1 0.37 m).",
     .def = "0.37", .flags = API_MINX, .min = 0, .max = 10},
    {.name = "obstacle_x0", .type = API_F_NUMBER, .unit = "m",
     .desc = "Road position of the obstacle's front edge.", .def = "10", .min = 0,
     .max = 1e4},
    {.name = "output_rate", .type = API_F_NUMBER, .unit = "Hz",
     .desc = "Output sample rate of every run.", .def = "1000", .flags = API_MINX, .min = 200,
     .max = 1e5},
    API_SOLVER_FIELDS,
    {.name = NULL}};

/* Station span l_1 - l_n of a resolved vehicle (m); 0 if unreadable (the vehicle check has
 * then reported it). */
static double vehicle_span(const json_t *veh)
{
  const json_t *pos = json_object_get(veh, "station_positions");
  size_t n = json_array_size(pos);
  if (n < 2)
    return 0.0;
  return json_number_value(json_array_get(pos, 0)) - json_number_value(json_array_get(pos, n - 1));
}

static void limit_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  char p[200];
  double span = vehicle_span(json_object_get(r, "vehicle"));
  double L = json_number_value(json_object_get(r, "course_length"));
  double rate = json_number_value(json_object_get(r, "output_rate"));
  double R = json_number_value(json_object_get(r, "wheel_radius"));
  double x0 = json_number_value(json_object_get(r, "obstacle_x0"));
  const json_t *road = json_object_get(r, "road");
  const json_t *speeds = json_object_get(r, "speeds");
  double v0 = json_number_value(json_array_get(speeds, 0));
  const char *type = json_string_value(json_object_get(road, "type"));
  double lead = type && strcmp(type, "iso8608") == 0
                    ? json_number_value(json_object_get(road, "fade_in"))
                    : 0.0;
  /* the metrics window (fade_in + l_1 - l_n)/v must start before the run ends, L/v */
  if (json_array_size(json_object_get(r, "roughness")) > 0) {
    if (!(L > lead + span)) {
      snprintf(p, sizeof p, "%s/course_length", ptr);
      api_ctx_error(ctx, p,
                    "course_length (%.9g m) must exceed fade_in + l_1 - l_n = %.9g m (the "
                    "analysis window starts when the last station has passed the fade-in)",
                    L, lead + span);
    }
    double n = round(L / v0 * rate) + 1;
    if (v0 > 0 && n > RIDE_MAX_SAMPLES) {
      snprintf(p, sizeof p, "%s/speeds/0", ptr);
      api_ctx_error(ctx, p,
                    "a course run at %.9g m/s lasts %.9g s: %.0f samples, over the limit of %d",
                    v0, L / v0, n, RIDE_MAX_SAMPLES);
    }
  }
  const json_t *obs = json_object_get(r, "obstacles");
  for (size_t j = 0; j < json_array_size(obs); j++) {
    double h = json_number_value(json_array_get(obs, j));
    double c = sqrt(2.0 * R * h + h * h);
    if (x0 + h - c < 0.0) {
      snprintf(p, sizeof p, "%s/obstacle_x0", ptr);
      api_ctx_error(ctx, p,
                    "obstacle_x0 (%.9g m) must be >= sqrt(2 R h + h^2) - h = %.9g m for the %.9g m "
                    "obstacle (its envelope must start on the road)",
                    x0, c - h, h);
      break;
    }
    double d = (x0 + h + c + span) / v0 + RIDE_LIMIT_SETTLE_TIME;
    if (v0 > 0 && round(d * rate) + 1 > RIDE_MAX_SAMPLES) {
      snprintf(p, sizeof p, "%s/speeds/0", ptr);
      api_ctx_error(ctx, p, "an obstacle run at %.9g m/s lasts %.9g s, over the limit of %d "
                    "samples", v0, d, RIDE_MAX_SAMPLES);
      break;
    }
  }
}

API_PROCESS_INPUTS(limit_inputs, "ride-limit", limit_fields, limit_check);

/* ---- cases */

static size_t limit_count(const json_t *r)
{
  return json_array_size(json_object_get(r, "roughness")) +
         json_array_size(json_object_get(r, "obstacles"));
}

struct eval_ud {
  const struct ride_vehicle *veh;
  const struct ride_road *course; /* roughness: the scaled course */
  double h, x0, R;                /* obstacle */
  struct ride_limit_options o;
  struct sim_control hc;
  struct sim_solver_stats stats;
  double simulated;               /* s */
};

static int eval_course(void *ud, double v, double *value, struct sim_err *err)
{
  struct eval_ud *u = ud;
  return ride_limit_course_run(u->veh, u->course, &u->o, v, &u->hc, value, &u->stats,
                               &u->simulated, err);
}

static int eval_obstacle(void *ud, double v, double *value, struct sim_err *err)
{
  struct eval_ud *u = ud;
  return ride_limit_obstacle_run(u->veh, u->h, u->x0, u->R, &u->o, v, &u->hc, value,
                                 &u->stats, &u->simulated, err);
}

static const char *limited_by_name(int lb, int obstacle)
{
  if (lb == RIDE_LIMITED_BY_MAX_SPEED)
    return "max_speed";
  if (lb == RIDE_LIMITED_BY_MIN_SPEED)
    return "min_speed";
  return obstacle ? "peak_acceleration" : "absorbed_power";
}

static json_t *runs_json(const struct ride_limit_point *pt, const char *figure, int *bad)
{
  json_t *a = json_array();
  if (!a)
    *bad = 1;
  for (size_t k = 0; a && k < pt->n_runs; k++) {
    const struct ride_limit_run *run = &pt->runs[k];
    json_t *o = json_object();
    api_set(o, "speed", api_real(run->speed), bad);
    api_set(o, figure, api_real(run->value), bad);
    if (run->err.code)
      api_set(o, "error", api_problem_from_err(&run->err), bad);
    if (!o || json_array_append_new(a, o) < 0)
      *bad = 1;
  }
  return a;
}

/* Progress of one case: runs made over an upper bound of the runs a search can make (every
 * listed speed, then the halvings of the widest listed gap down to the tolerance), so the
 * percentage counts finished runs and jumps to 100 when the search stops early. */
struct run_progress {
  const struct api_control *ctl;
  double bound;
};

static void run_progress_cb(void *ud, size_t runs)
{
  const struct run_progress *rp = ud;
  if (rp->ctl && rp->ctl->progress)
    rp->ctl->progress(rp->ctl->progress_ud, fmin(99.0, 100.0 * (double)runs / rp->bound));
}

static double runs_bound(const double *speeds, size_t ns, double tol)
{
  double gap = speeds[0];
  for (size_t j = 1; j < ns; j++)
    gap = fmax(gap, speeds[j] - speeds[j - 1]);
  return (double)ns + fmax(0.0, ceil(log2(gap / tol)) + 1.0);
}

static json_t *limit_case(const json_t *r, size_t i, const struct api_control *ctl,
                          struct sim_err *err)
{
  int bad = 0;
  const json_t *rough = json_object_get(r, "roughness");
  const json_t *obs = json_object_get(r, "obstacles");
  size_t nr = json_array_size(rough);
  size_t ns = 0;
  double *speeds = api_num_array(r, "speeds", &ns, &bad);
  struct eval_ud u = {0};
  struct ride_vehicle veh;
  struct ride_road base, course;
  double *xb = NULL, *zb = NULL, *zs = NULL;
  struct ride_limit_point *pt = malloc(sizeof *pt);
  json_t *part = NULL, *road = NULL;
  double tol = api_num(r, "speed_tolerance", &bad);
  double plimit = api_num(r, "absorbed_power_limit", &bad);
  double alimit = api_num(r, "peak_acceleration_limit", &bad);
  u.o.course_length = api_num(r, "course_length", &bad);
  u.o.output_rate = api_num(r, "output_rate", &bad);
  u.R = api_num(r, "wheel_radius", &bad);
  u.x0 = api_num(r, "obstacle_x0", &bad);
  if (bad || !pt) {
    sim_err_set(err, bad == 2 || !pt ? SIM_E_NOMEM : SIM_E_INTERNAL, "/inputs",
                bad == 2 || !pt ? "out of memory" : "inputs are not resolved");
    goto cleanup;
  }
  if (api_vehicle_to_core(json_object_get(r, "vehicle"), &veh, err) < 0)
    goto cleanup;
  u.veh = &veh;
  struct api_progress_map map = {.lo = 0, .hi = 100};
  api_hsu_control(ctl, &map, &u.hc);
  u.hc.progress = NULL; /* progress is per run, below */
  part = json_object();
  if (!part) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  struct run_progress rp = {ctl, runs_bound(speeds, ns, tol)};
  int rc;
  if (i < nr) {
    double sigma = json_number_value(json_array_get(rough, i));
    /* an iso8608 course without class or gd0 takes Gd0 = 1e-6 m^3 as its reference (any value
     * would do: the scaling replaces it) */
    road = json_deep_copy(json_object_get(r, "road"));
    if (!road) {
      sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
      goto cleanup;
    }
    if (strcmp(json_string_value(json_object_get(road, "type")), "iso8608") == 0 &&
        !json_object_get(road, "class") && !json_object_get(road, "gd0"))
      json_object_set_new(road, "gd0", json_real(1e-6));
    if (api_road_to_core(road, &base, &xb, &zb, err) < 0)
      goto cleanup;
    double ref = 0.0, gd_or_f = 0.0, measured = 0.0;
    if (base.type == RIDE_ROAD_PROFILE && !(zs = malloc(base.n * sizeof *zs))) {
      sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
      goto cleanup;
    }
    if (ride_road_rms(&base, u.o.course_length, &ref, err) < 0 ||
        ride_course_scale(&base, ref, sigma, zs, &course, &gd_or_f, err) < 0 ||
        ride_road_rms(&course, u.o.course_length, &measured, err) < 0) {
      if (strcmp(err->field, "/rms") == 0)
        snprintf(err->field, sizeof err->field, "/inputs/road");
      else
        api_err_prefix(err, "/inputs/road");
      goto cleanup;
    }
    u.course = &course;
    rc = ride_limit_search(speeds, ns, tol, plimit, eval_course, &u, run_progress_cb, &rp, pt,
                           err);
    api_set(part, "rms", api_real(sigma), &bad);
    api_set(part, "rms_measured", api_real(measured), &bad);
    api_set(part, base.type == RIDE_ROAD_ISO8608 ? "gd0" : "scale", api_real(gd_or_f), &bad);
  } else {
    u.h = json_number_value(json_array_get(obs, i - nr));
    rc = ride_limit_search(speeds, ns, tol, alimit, eval_obstacle, &u, run_progress_cb, &rp, pt,
                           err);
    api_set(part, "height", api_real(u.h), &bad);
  }
  if (rc < 0) {
    api_err_prefix(err, "/inputs");
    json_decref(part);
    part = NULL;
    goto cleanup;
  }
  int obstacle = i >= nr;
  api_set(part, "limit_speed", api_real(pt->limit_speed), &bad);
  api_set(part, "limited_by", json_string(limited_by_name(pt->limited_by, obstacle)), &bad);
  api_set(part, "runs", runs_json(pt, obstacle ? "peak_acceleration" : "absorbed_power", &bad),
          &bad);
  api_set(part, "solver", api_solver_json(&u.stats), &bad);
  api_set(part, "simulated_time", api_real(u.simulated), &bad);
  part = api_result_built(part, bad, err);
cleanup:
  json_decref(road);
  free(speeds);
  free(xb);
  free(zb);
  free(zs);
  free(pt);
  return part;
}

static const char *const solver_counters[] = {
    "steps", "rhs_evaluations", "jacobian_evaluations", "linear_setups", "error_test_failures",
    "nonlinear_iterations", "nonlinear_failures", "root_evaluations", NULL};

static json_t *limit_units(void)
{
  return json_pack("{s:s, s:s, s:s, s:s, s:s, s:s, s:s, s:s, s:s, s:s}", "rms", "m",
                   "rms_measured", "m", "gd0", "m^3", "scale", "-", "height", "m",
                   "limit_speed", "m/s", "speed", "m/s", "absorbed_power", "W",
                   "peak_acceleration", "g", "simulated_time", "s");
}

static json_t *limit_conventions(void)
{
  return json_pack(
      "{s:s, s:s, s:s, s:s, s:s, s:s}", "rms",
      "RMS elevation of the course sampled every 0.1 m over [0, course_length], least-squares "
      "line removed",
      "absorbed_power",
      "seat_absorbed_power of a ride run of course_length/v over the scaled course, window from "
      "(fade_in + l_1 - l_n)/v (profile: (l_1 - l_n)/v)",
      "peak_acceleration",
      "peak |seat acceleration| after a 4th-order 30 Hz Butterworth low-pass (pre-warped "
      "bilinear, causal, zero state), in units of the vehicle's gravity, over a run until the "
      "last station is 3 s past the obstacle's envelope",
      "obstacle",
      "half cylinder of radius h, front edge at obstacle_x0; the wheel centre follows "
      "zr = sqrt((h + R)^2 - d^2) - R for |d| <= sqrt(2 R h + h^2), d = x - obstacle_x0 - h",
      "limit_speed",
      "listed speeds upward to the first over the limit, then bisection while the bracket is at "
      "least speed_tolerance wide; the bracket's lower end (null for min_speed)",
      "limited_by",
      "absorbed_power / peak_acceleration: a speed over the limit was found; max_speed: every "
      "listed speed stays under it; min_speed: the lowest listed speed is over it. A run that "
      "bottoms out (stroke_exceeded, invalid_pressure) counts as over the limit and carries its "
      "error");
}

static json_t *limit_merge(const json_t *r, json_t *parts, struct sim_err *err)
{
  int bad = 0;
  size_t nr = json_array_size(json_object_get(r, "roughness"));
  json_t *doc = json_object(), *rough = json_array(), *obs = json_array();
  json_int_t sums[8] = {0};
  json_int_t runs = 0;
  json_t *rtol = NULL, *ascale = NULL; /* the tolerances used (every run has the same) */
  json_t *method = NULL;               /* the integrator (every run of one vehicle has the same) */
  double simulated = 0.0;
  size_t i;
  json_t *p;
  if (!doc || !rough || !obs)
    bad = 1;
  json_array_foreach(parts, i, p)
  {
    json_t *e = json_deep_copy(p);
    if (!e) {
      bad = 1;
      break;
    }
    const json_t *s = json_object_get(e, "solver");
    if (!rtol && json_object_get(s, "rtol")) {
      rtol = json_deep_copy(json_object_get(s, "rtol"));
      ascale = json_deep_copy(json_object_get(s, "atol_scale"));
    }
    if (!method && json_is_string(json_object_get(s, "method")))
      method = json_deep_copy(json_object_get(s, "method"));
    for (int k = 0; solver_counters[k]; k++)
      sums[k] += json_integer_value(json_object_get(s, solver_counters[k]));
    runs += (json_int_t)json_array_size(json_object_get(e, "runs"));
    simulated += json_number_value(json_object_get(e, "simulated_time"));
    json_object_del(e, "solver");
    json_object_del(e, "simulated_time");
    if (json_array_append_new(i < nr ? rough : obs, e) < 0)
      bad = 1;
  }
  json_t *solver = json_object();
  for (int k = 0; solver && solver_counters[k]; k++)
    api_set(solver, solver_counters[k], json_integer(sums[k]), &bad);
  if (rtol) {
    api_set(solver, "rtol", rtol, &bad);
    api_set(solver, "atol_scale", ascale ? ascale : json_null(), &bad);
  }
  if (method)
    api_set(solver, "method", method, &bad);
  api_set(solver, "runs", json_integer(runs), &bad);
  api_set(solver, "simulated_time", api_real(simulated), &bad);
  api_set(doc, "roughness", rough, &bad);
  api_set(doc, "obstacles", obs, &bad);
  api_set(doc, "solver", solver, &bad);
  api_set(doc, "units", limit_units(), &bad);
  api_set(doc, "conventions", limit_conventions(), &bad);
  return api_result_built(doc, bad, err);
}

/* CSV: one row per curve point: curve,rms,height,limit_speed,limited_by (the column that does
 * not apply to the row's curve is empty). */
static int limit_csv(const json_t *result, struct api_buf *b)
{
  const json_t *rough = json_object_get(result, "roughness");
  const json_t *obs = json_object_get(result, "obstacles");
  if (!json_is_array(rough) || !json_is_array(obs))
    return -1;
  api_buf_printf(b, "curve,rms,height,limit_speed,limited_by\n");
  size_t i;
  const json_t *e;
  for (int c = 0; c < 2; c++) /* the roughness curve's rms column, the obstacles' height */
    json_array_foreach(c ? obs : rough, i, e)
    {
      api_buf_printf(b, c ? "obstacle,," : "roughness,");
      api_csv_value(b, json_object_get(e, c ? "height" : "rms"));
      api_buf_printf(b, c ? "," : ",,");
      api_csv_value(b, json_object_get(e, "limit_speed"));
      api_buf_printf(b, ",%s\n", json_string_value(json_object_get(e, "limited_by")));
    }
  return 0;
}

const struct api_process api_proc_ride_limit = {
    .id = "ride-limit",
    .title = "Ride-limiting speed (NRMM style)",
    .description =
        "The speed at which the driver's absorbed power reaches the limit (6 W) over terrain of "
        "each RMS roughness, and at which a half-round obstacle of each height gives the peak "
        "seat acceleration limit (2.5 g); one case per curve point (MODEL 4).",
    .inputs = &limit_inputs,
    .outputs_description =
        "{\"roughness\": [{\"rms\", \"rms_measured\", \"gd0\" | \"scale\", \"limit_speed\", "
        "\"limited_by\", \"runs\": [{\"speed\", \"absorbed_power\"}]}], \"obstacles\": "
        "[{\"height\", \"limit_speed\", \"limited_by\", \"runs\": [{\"speed\", "
        "\"peak_acceleration\"}]}], \"solver\", \"units\", \"conventions\"}",
    .case_count = limit_count,
    .run_case = limit_case,
    .merge = limit_merge,
    .csv = limit_csv,
};
