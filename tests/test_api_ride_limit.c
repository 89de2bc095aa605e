/*
 * test_api_ride_limit.c - process ride-limit (MODEL 4) against second methods:
 *   - every roughness point limited by absorbed power: a plain `ride` job (process ride, the
 *     scaled course rebuilt from the reported gd0) at the limit speed gives at most the limit,
 *     and one speed_tolerance faster more;
 *   - every obstacle point limited by the peak: ride_run with the series over the same
 *     envelope, low-passed here sample by sample, gives at most the limit at the limit speed
 *     and more one tolerance faster (and the reported run's figure to 1e-12);
 *   - limited_by max_speed and min_speed from studies built for them (both curves);
 *   - the scaled course's measured RMS equals the request within 1e-9;
 *   - the split run (cases + merge) gives the same bytes as api_execute; the CSV has one row
 *     per curve point;
 *   - bad inputs name their field by JSON Pointer.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"
#include "ride.h"
#include "ride_limit.h"

#include "check.h"
#include "test_api_util.h"

static json_t *run(const char *process, const char *inputs)
{
  json_t *r = t_resolve(process, inputs);
  struct sim_err err = {0};
  json_t *doc = api_execute(process, r, NULL, &err);
  CHECK(doc != NULL, "%s failed: %s %s", process, err.field, err.text);
  json_decref(r);
  return doc;
}

static double num(const json_t *o, const char *k)
{
  const json_t *v = json_object_get(o, k);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

static const char *str(const json_t *o, const char *k)
{
  const char *s = json_string_value(json_object_get(o, k));
  return s ? s : "";
}

/* absorbed power of a plain ride job on the iso8608 course (n_min 0.05, gd0) at speed v */
static double ride_power(double gd0, double L, double v, double span)
{
  char in[600];
  snprintf(in, sizeof in,
           "{\"vehicle\": {\"preset\": \"bmp1\"}, \"road\": {\"type\": \"iso8608\", \"gd0\": "
           "%.17g, \"n_min\": 0.05, \"speed\": %.17g}, \"duration\": %.17g, "
           "\"analysis_start\": %.17g}",
           gd0, v, L / v, (5.0 + span) / v);
  json_t *doc = run("ride", in);
  double p = num(json_object_get(doc, "summary"), "seat_absorbed_power");
  json_decref(doc);
  return p;
}

static void test_roughness(void)
{
  struct ride_vehicle veh;
  ride_vehicle_bmp1(&veh);
  const double span = veh.station_positions[0] - veh.station_positions[veh.n_stations - 1];
  const double L = 100.0, tol = 0.1;
  /* 0.0508 m is limited by power inside 4..16 m/s (about 10 m/s for bmp1); 0.0127 m stays
   * under 6 W at 4 m/s (max_speed with speeds [4]) */
  json_t *doc = run("ride-limit",
                    "{\"vehicle\": {\"preset\": \"bmp1\"}, \"roughness\": [0.0508], "
                    "\"obstacles\": [], \"course_length\": 100, \"speeds\": [4, 8, 12, 16], "
                    "\"speed_tolerance\": 0.1}");
  const json_t *pts = json_object_get(doc, "roughness");
  CHECK(json_array_size(pts) == 1 && json_array_size(json_object_get(doc, "obstacles")) == 0,
        "one roughness point, no obstacle point");
  size_t i;
  const json_t *p;
  int limited = 0;
  json_array_foreach(pts, i, p)
  {
    CHECK(fabs(num(p, "rms_measured") - num(p, "rms")) < 1e-9 * num(p, "rms"),
          "measured RMS %.17g vs %.17g", num(p, "rms_measured"), num(p, "rms"));
    if (strcmp(str(p, "limited_by"), "absorbed_power") != 0)
      continue;
    limited++;
    double v = num(p, "limit_speed"), gd0 = num(p, "gd0");
    double at = ride_power(gd0, L, v, span), above = ride_power(gd0, L, v + tol, span);
    CHECK(at <= 6.0, "ride at the limit speed %g m/s: %g W > 6 W", v, at);
    CHECK(above > 6.0, "ride at %g m/s (one tolerance faster): %g W <= 6 W", v + tol, above);
    /* the study's own run at the limit speed is the plain ride run, to the bit */
    const json_t *r;
    size_t k;
    int found = 0;
    json_array_foreach(json_object_get(p, "runs"), k, r) if (num(r, "speed") == v)
    {
      found = 1;
      CHECK(num(r, "absorbed_power") == at, "run %.17g vs ride %.17g", num(r, "absorbed_power"),
            at);
    }
    CHECK(found, "the limit speed is one of the runs");
    printf("roughness %g m: limit %g m/s (%zu runs), ride there %.4f W, +%g m/s %.4f W\n",
           num(p, "rms"), v, json_array_size(json_object_get(p, "runs")), at, tol, above);
  }
  CHECK(limited == 1, "the 0.0508 m point is limited by absorbed power (got %s)",
        str(json_array_get(pts, 0), "limited_by"));
  json_decref(doc);
  /* max_speed and min_speed */
  doc = run("ride-limit", "{\"roughness\": [0.0127, 0.1016], \"obstacles\": [], "
                          "\"course_length\": 60, \"speeds\": [4], \"absorbed_power_limit\": 1}");
  const json_t *a = json_array_get(json_object_get(doc, "roughness"), 0);
  const json_t *b = json_array_get(json_object_get(doc, "roughness"), 1);
  CHECK(strcmp(str(a, "limited_by"), "max_speed") == 0 && num(a, "limit_speed") == 4.0,
        "0.0127 m at 4 m/s under 1 W: max_speed (%s)", str(a, "limited_by"));
  CHECK(strcmp(str(b, "limited_by"), "min_speed") == 0 &&
            json_is_null(json_object_get(b, "limit_speed")) &&
            json_array_size(json_object_get(b, "runs")) == 1,
        "0.1016 m at 4 m/s over 1 W: min_speed (%s)", str(b, "limited_by"));
  CHECK(num(json_array_get(json_object_get(a, "runs"), 0), "absorbed_power") < 1.0 &&
            num(json_array_get(json_object_get(b, "runs"), 0), "absorbed_power") > 1.0,
        "the runs say why");
  json_decref(doc);
}

/* peak (g) of the 30 Hz low-passed seat acceleration of ride_run's series over the envelope */
static double series_peak(const struct ride_vehicle *veh, double h, double v)
{
  struct ride_road r;
  ride_road_half_round(&r, h, 10.0, 0.37, v);
  struct ride_run_options o = {0};
  o.duration = ride_limit_obstacle_duration(veh, h, 10.0, 0.37, v);
  o.output_rate = 1000.0;
  o.series = 1;
  struct ride_result res;
  struct sim_err err = {0};
  if (ride_run(veh, &r, &o, NULL, &res, &err)) {
    CHECK(0, "ride_run over the envelope: %s", err.text);
    return NAN;
  }
  struct ride_filter f;
  ride_butterworth_lowpass(30.0, 1000.0, &f, &err);
  double pk = 0.0;
  for (size_t k = 0; k < res.series.n; k++)
    pk = fmax(pk, fabs(ride_filter_step(&f, res.series.seat_acceleration[k])));
  ride_result_free(&res);
  return pk / veh->gravity;
}

static void test_obstacles(void)
{
  struct ride_vehicle veh;
  ride_vehicle_bmp1(&veh);
  const double tol = 0.1;
  json_t *doc = run("ride-limit", "{\"roughness\": [], \"obstacles\": [0.3, 0.5], "
                                  "\"speeds\": [2, 5, 8, 11, 14], \"speed_tolerance\": 0.1}");
  size_t i;
  const json_t *p;
  int limited = 0;
  json_array_foreach(json_object_get(doc, "obstacles"), i, p)
  {
    if (strcmp(str(p, "limited_by"), "peak_acceleration") != 0)
      continue;
    limited++;
    double h = num(p, "height"), v = num(p, "limit_speed");
    double at = series_peak(&veh, h, v), above = series_peak(&veh, h, v + tol);
    CHECK(at <= 2.5, "h %g: peak at the limit speed %g m/s: %g g > 2.5 g", h, v, at);
    CHECK(above > 2.5, "h %g: peak at %g m/s (one tolerance faster): %g g <= 2.5 g", h, v + tol,
          above);
    const json_t *r;
    size_t k;
    json_array_foreach(json_object_get(p, "runs"), k, r) if (num(r, "speed") == v)
        CHECK(fabs(num(r, "peak_acceleration") - at) <= 1e-12 * at,
              "reported %.17g vs series %.17g", num(r, "peak_acceleration"), at);
    printf("obstacle %g m: limit %g m/s (%zu runs), series peak there %.4f g, +%g m/s %.4f g\n", h,
           v, json_array_size(json_object_get(p, "runs")), at, tol, above);
  }
  CHECK(limited >= 1, "at least one obstacle point limited by the peak");
  json_decref(doc);
  doc = run("ride-limit", "{\"roughness\": [], \"obstacles\": [0.05, 0.3], "
                          "\"speeds\": [1, 2], \"peak_acceleration_limit\": 0.3}");
  const json_t *a = json_array_get(json_object_get(doc, "obstacles"), 0);
  const json_t *b = json_array_get(json_object_get(doc, "obstacles"), 1);
  CHECK(strcmp(str(a, "limited_by"), "max_speed") == 0 && num(a, "limit_speed") == 2.0 &&
            json_array_size(json_object_get(a, "runs")) == 2,
        "0.05 m under 0.3 g at 1 and 2 m/s: max_speed (%s %g)", str(a, "limited_by"),
        num(a, "limit_speed"));
  CHECK(strcmp(str(b, "limited_by"), "min_speed") == 0 &&
            json_is_null(json_object_get(b, "limit_speed")),
        "0.3 m over 0.3 g at 1 m/s: min_speed (%s, first run %g g)", str(b, "limited_by"),
        num(json_array_get(json_object_get(b, "runs"), 0), "peak_acceleration"));
  json_decref(doc);
}

static void test_split_csv(void)
{
  json_t *r = t_resolve("ride-limit", "{\"roughness\": [0.0254], \"obstacles\": [0.2], "
                                    "\"course_length\": 60, \"speeds\": [3, 6]}");
  struct sim_err err = {0};
  json_t *whole = api_execute("ride-limit", r, NULL, &err);
  size_t n = api_case_count("ride-limit", r);
  CHECK(n == 2, "two cases (one per curve point), got %zu", n);
  json_t *parts = json_array();
  for (size_t i = n; i-- > 0;) /* out of order, as workers finish */
    json_array_insert_new(parts, 0, api_execute_case("ride-limit", r, i, NULL, &err));
  json_t *merged = api_merge_cases("ride-limit", r, parts, &err);
  char *a = whole ? api_dumps(whole) : NULL, *b = merged ? api_dumps(merged) : NULL;
  CHECK(a && b && strcmp(a, b) == 0, "split and whole runs give the same bytes");
  size_t lines = 0;
  char *csv = t_csv("ride-limit", whole, &lines);
  CHECK(csv && strncmp(csv, "curve,rms,height,limit_speed,limited_by\nroughness,", 50) == 0,
        "CSV header and first row: %.80s", csv ? csv : "(none)");
  CHECK(lines == 3, "CSV: header + 2 rows, got %zu lines", lines);
  const json_t *s = json_object_get(whole, "solver");
  CHECK(json_integer_value(json_object_get(s, "runs")) == 4 &&
            num(s, "simulated_time") > 60.0 / 3.0,
        "solver member counts 4 runs");
  free(csv);
  free(a);
  free(b);
  json_decref(whole);
  json_decref(merged);
  json_decref(r);
}

static int has_pointer(const json_t *errs, const char *ptr)
{
  size_t i;
  const json_t *e;
  json_array_foreach(errs, i, e) if (strcmp(str(e, "pointer"), ptr) == 0) return 1;
  return 0;
}

static void test_invalid(void)
{
  static const struct {
    const char *inputs, *pointer;
  } bad[] = {
      {"{\"roughness\": [0]}", "/inputs/roughness/0"},
      {"{\"roughness\": [0.01, 1.5]}", "/inputs/roughness/1"},
      {"{\"obstacles\": [-0.1]}", "/inputs/obstacles/0"},
      {"{\"obstacles\": [1.01]}", "/inputs/obstacles/0"},
      {"{\"speeds\": [1, 3, 2]}", "/inputs/speeds/2"},
      {"{\"speeds\": [0, 3]}", "/inputs/speeds/0"},
      {"{\"speeds\": [-1, 3]}", "/inputs/speeds/0"},
      {"{\"speeds\": []}", "/inputs/speeds"},
      {"{\"absorbed_power_limit\": 0}", "/inputs/absorbed_power_limit"},
      {"{\"peak_acceleration_limit\": -2}", "/inputs/peak_acceleration_limit"},
      {"{\"speed_tolerance\": 0}", "/inputs/speed_tolerance"},
      {"{\"course_length\": 5}", "/inputs/course_length"},
      {"{\"obstacle_x0\": 0}", "/inputs/obstacle_x0"},
      {"{\"road\": {\"type\": \"sine\", \"amplitude\": 0.01, \"wavelength\": 5, \"speed\": 1}}",
       "/inputs/road/type"},
      {"{\"road\": {\"type\": \"iso8608\", \"class\": \"C\", \"gd0\": 1e-4, \"speed\": 1}}",
       "/inputs/road/gd0"},
      {"{\"rougness\": [0.01]}", "/inputs/rougness"},
  };
  for (size_t j = 0; j < sizeof bad / sizeof *bad; j++) {
    json_t *in = json_loads(bad[j].inputs, 0, NULL), *errs = NULL;
    json_t *r = api_inputs_resolve("ride-limit", in, NULL, &errs);
    char *s = errs ? json_dumps(errs, 0) : NULL;
    CHECK(!r && has_pointer(errs, bad[j].pointer), "%s: expected an error at %s, got %s",
          bad[j].inputs, bad[j].pointer, s ? s : "(resolved)");
    free(s);
    json_decref(r);
    json_decref(errs);
    json_decref(in);
  }
  /* the defaults resolve as API.md states them */
  json_t *r = t_resolve("ride-limit", "{}");
  CHECK(json_array_size(json_object_get(r, "roughness")) == 6 &&
            json_array_size(json_object_get(r, "obstacles")) == 6 &&
            json_array_size(json_object_get(r, "speeds")) == 20 &&
            num(r, "speed_tolerance") == 0.05 && num(r, "absorbed_power_limit") == 6 &&
            num(r, "peak_acceleration_limit") == 2.5 && num(r, "course_length") == 300 &&
            num(r, "wheel_radius") == 0.37 && num(r, "obstacle_x0") == 10 &&
            num(json_object_get(r, "road"), "n_min") == 0.05 &&
            strcmp(str(json_object_get(r, "road"), "type"), "iso8608") == 0,
        "defaults");
  CHECK(api_case_count("ride-limit", r) == 12, "12 cases by default");
  json_decref(r);
}

int main(void)
{
  test_invalid();
  test_split_csv();
  test_roughness();
  test_obstacles();
  return check_summary("test_api_ride_limit");
}
