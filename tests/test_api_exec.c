/*
 * test_api_exec.c - job execution through api.h against independent facts: the result
 * documents carry API.md's names; the series' rod motion is z = A sin(2 pi f t) at
 * t_k = k/(f spc); the summary's derived fields obey MODEL 1.7's definitions; a stroke that
 * empties the lower chamber fails at the closed-form time V1 + (Ap - Ar) z(t) = 0 while the
 * other sweep cases are still reported; a fit of exact polynomial data recovers it; a flat
 * road leaves the vehicle at rest with static loads summing to the body weight; bmp1's
 * repeated wheel-hop modes sit at MODEL 2.7's 10.9728 Hz; the time-domain frequency response
 * agrees with the exact one within 1 % (MODEL 2.7); split and unsplit runs give the same
 * bytes; CSV tables have the documented shape; a thermal-gas vehicle's stations report the
 * gas members (MODEL 6.3); cancellation, deadline and progress pass through to the core.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "api.h"

#include "check.h"
#include "test_api_util.h"

static double num(const json_t *o, const char *k)
{
  const json_t *v = json_object_get(o, k);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

static double elem(const json_t *o, const char *k, size_t i)
{
  const json_t *v = json_array_get(json_object_get(o, k), i);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

/* Lines and comma-separated columns of a CSV text; -1 columns if rows differ. */
static void csv_shape(const char *text, size_t *lines, int *cols)
{
  *lines = 0;
  *cols = 0;
  int c = 1;
  for (const char *p = text; *p; p++) {
    if (*p == ',')
      c++;
    else if (*p == '\n') {
      if (*lines == 0)
        *cols = c;
      else if (c != *cols)
        *cols = -1;
      (*lines)++;
      c = 1;
    }
  }
}

/* Runs a split job case by case and merges; compares the bytes with api_execute. */
static void check_split(const char *process, const json_t *r, size_t expect_cases)
{
  struct sim_err e = {0};
  json_t *whole = api_execute(process, r, NULL, &e);
  CHECK(whole, "%s runs: %s", process, e.text);
  size_t n = api_case_count(process, r);
  CHECK(n == expect_cases, "%s: %zu cases, expected %zu", process, n, expect_cases);
  json_t *parts = json_array();
  /* run the cases in reverse order (as workers finishing out of order) */
  for (size_t k = 0; k < n; k++)
    json_array_append_new(parts, json_null());
  for (size_t k = n; k-- > 0;) {
    json_t *p = api_execute_case(process, r, k, NULL, &e);
    CHECK(p, "%s case %zu runs", process, k);
    json_array_set_new(parts, k, p ? p : json_null());
  }
  json_t *merged = api_merge_cases(process, r, parts, &e);
  char *a = whole ? api_dumps(whole) : NULL, *b = merged ? api_dumps(merged) : NULL;
  CHECK(a && b && strcmp(a, b) == 0, "%s: split and unsplit results are byte-identical",
        process);
  free(a);
  free(b);
  json_decref(whole);
  json_decref(merged);
}

static const char *const hsu_summary_names[] = {
    "compression_force_max",       "rebound_force_min", "mid_stroke_force_compression",
    "mid_stroke_force_rebound",    "spring_force_mid",  "damping_force_mid",
    "dissipated_energy_per_cycle", "equivalent_damping", "equivalent_stiffness",
    "min_pressure",                "max_pressure",      "max_jet_velocity",
    "min_gas_volume_fraction",     "mean_dissipated_power"}; /* MODEL 1.7 and 6.1 */

static void test_hsu_sine(void)
{
  json_t *r = t_resolve("hsu-sine", "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, "
                                  "\"frequency\": 1.5}, \"samples_per_cycle\": 100, "
                                  "\"series\": true}");
  struct sim_err e = {0};
  json_t *d = api_execute("hsu-sine", r, NULL, &e);
  CHECK(d, "hsu-sine runs: %s", e.text);
  if (!d) {
    json_decref(r);
    return;
  }
  const json_t *s = json_object_get(d, "summary");
  CHECK(json_object_size(s) == 14, "summary has the 10 fields of API.md and the 4 of MODEL 6.1");
  const char *key;
  json_t *v;
  int i = 0;
  json_object_foreach((json_t *)s, key, v)
  {
    CHECK(i < 14 && strcmp(key, hsu_summary_names[i]) == 0 && json_is_real(v),
          "summary field %d is %s (a number)", i, key);
    i++;
  }
  double A = 0.06, f = 1.5, w = 2 * M_PI * f;
  double E = num(s, "dissipated_energy_per_cycle");
  CHECK(fabs(num(s, "equivalent_damping") - E / (M_PI * w * A * A)) <=
            1e-9 * num(s, "equivalent_damping"),
        "equivalent_damping = E/(pi w A^2) (MODEL 1.7)");
  double mc = num(s, "mid_stroke_force_compression"), mr = num(s, "mid_stroke_force_rebound");
  CHECK(fabs(num(s, "spring_force_mid") - (mc + mr) / 2) <= 1e-9 * fabs(mc) &&
            fabs(num(s, "damping_force_mid") - (mc - mr) / 2) <= 1e-9 * fabs(mc),
        "spring/damping split of the mid-stroke forces");
  CHECK(E > 0, "energy dissipated is positive");
  CHECK(num(s, "min_pressure") < 0, "paper unit, pure oil: the expanding chamber goes below 0");
  const json_t *se = json_object_get(d, "series");
  size_t n = json_array_size(json_object_get(se, "t"));
  CHECK(n == 3 * 100 + 1, "series has cycles*spc + 1 = 301 samples, got %zu", n);
  double zerr = 0, terr = 0;
  for (size_t k = 0; k < n; k++) {
    double t = (double)k / (f * 100);
    terr = fmax(terr, fabs(elem(se, "t", k) - t));
    zerr = fmax(zerr, fabs(elem(se, "z", k) - A * sin(w * t)));
  }
  CHECK(terr < 1e-12 && zerr < 1e-12, "t_k = k/(f spc), z = A sin(2 pi f t): %g %g", terr, zerr);
  static const char *const cols[] = {"t", "z", "velocity", "force", "p1", "p2", "pg", "x"};
  for (int c = 0; c < 8; c++)
    CHECK(json_array_size(json_object_get(se, cols[c])) == n, "series %s has n values", cols[c]);
  CHECK(json_object_get(d, "solver") && num(json_object_get(d, "solver"), "steps") > 0,
        "solver statistics");
  CHECK(json_is_object(json_object_get(d, "units")) &&
            strcmp(json_string_value(json_object_get(json_object_get(d, "units"), "p1")), "Pa") ==
                0,
        "units");
  CHECK(strstr(json_string_value(json_object_get(json_object_get(d, "conventions"), "z")),
               "positive = compression") != NULL,
        "the sign convention is stated");
  size_t len = 0, lines = 0;
  int ncol = 0;
  char *csv = api_result_to_csv("hsu-sine", d, &len);
  CHECK(csv && strlen(csv) == len, "hsu-sine CSV");
  if (csv) {
    csv_shape(csv, &lines, &ncol);
    CHECK(lines == n + 1 && ncol == 8, "CSV: header + %zu rows x 8 columns, got %zu x %d", n,
          lines, ncol);
    CHECK(strncmp(csv, "t,z,velocity,force,p1,p2,pg,x\n", 30) == 0, "CSV header");
    /* every number in the shortest form that reads back to the same double (API.md's
     * 2026-12-16 revision): 0.005, not 0.0050000000000000001; checked on the first 40 rows
     * against the JSON series: equal when read back, and one digit fewer would not be */
    const char *q = strchr(csv, '\n') + 1;
    int exact = 1, shortest = 1;
    char worst[64] = "";
    for (size_t k = 0; k < 40 && k < n; k++)
      for (int c = 0; c < 8; c++) {
        char cell[64];
        size_t l = strcspn(q, ",\n");
        snprintf(cell, sizeof cell, "%.*s", (int)l, q);
        q += l + 1;
        double x = json_number_value(json_array_get(json_object_get(se, cols[c]), k));
        if (strtod(cell, NULL) != x) {
          exact = 0;
          snprintf(worst, sizeof worst, "%s", cell);
        }
        int digits = 0, lead = 1; /* significant digits: leading zeros do not count */
        for (const char *p = cell; *p && *p != 'e'; p++) {
          if (*p >= '1' && *p <= '9')
            lead = 0;
          digits += !lead && *p >= '0' && *p <= '9';
        }
        char fewer[400];
        snprintf(fewer, sizeof fewer, "%.*g", digits > 1 ? digits - 1 : 1, x);
        if (digits > 1 && strtod(fewer, NULL) == x) {
          shortest = 0;
          snprintf(worst, sizeof worst, "%s", cell);
        }
      }
    CHECK(exact && shortest, "CSV numbers read back exactly in their shortest form (%s)",
          worst);
    const char *row1 = strchr(csv, '\n') + 1;
    CHECK(strncmp(row1, "0,", 2) == 0, "CSV t_0 is written 0");
  }
  free(csv);
  json_decref(d);
  json_decref(r);
}

static void test_hsu_sweep(void)
{
  /* the lower chamber empties where V1 + (Ap - Ar) z = 0: z* = -1.5e-4/(1.0178e-3 - 9.5e-5) */
  const double zstar = -1.5e-4 / (1.0178e-3 - 9.5e-5), A = 0.17;
  json_t *r = t_resolve("hsu-sweep", "{\"amplitudes\": [0.04, 0.17], \"frequencies\": [1, 2], "
                                   "\"cycles\": 2, \"settle_cycles\": 1, "
                                   "\"samples_per_cycle\": 60}");
  check_split("hsu-sweep", r, 4);
  struct sim_err e = {0};
  json_t *d = api_execute("hsu-sweep", r, NULL, &e);
  const json_t *cases = json_object_get(d, "cases");
  CHECK(json_array_size(cases) == 4, "4 cases");
  for (size_t i = 0; i < json_array_size(cases); i++) {
    const json_t *c = json_array_get(cases, i);
    double a = num(c, "amplitude"), f = num(c, "frequency");
    CHECK(a == (i < 2 ? 0.04 : 0.17) && f == (i % 2 ? 2 : 1), "amplitude-major order");
    if (a < 0.1) {
      CHECK(json_object_get(c, "summary") && !json_object_get(c, "error"), "case %zu ok", i);
      continue;
    }
    const json_t *err = json_object_get(c, "error");
    CHECK(err && !json_object_get(c, "summary"), "case %zu carries its error", i);
    /* first time z = A sin(2 pi f t) reaches z*: in the second half period */
    double t = (M_PI + asin(-zstar / A)) / (2 * M_PI * f);
    CHECK(err && strcmp(json_string_value(json_object_get(err, "error")), "stroke_exceeded") == 0 &&
              strcmp(json_string_value(json_object_get(err, "chamber")), "lower") == 0 &&
              num(err, "status") == 422,
          "case %zu: stroke_exceeded in the lower chamber", i);
    /* CVODE locates roots to ~100 ulp of t; 1e-9 s leaves room for the root function scaling */
    CHECK(err && fabs(num(err, "time") - t) < 1e-9, "case %zu: at t = %.12f (closed form %.12f)",
          i, num(err, "time"), t);
  }
  CHECK(num(d, "failed_cases") == 2, "2 failed cases");
  size_t lines = 0;
  int ncol = 0;
  char *csv = api_result_to_csv("hsu-sweep", d, NULL);
  if (csv)
    csv_shape(csv, &lines, &ncol);
  CHECK(csv && lines == 5 && ncol == 18, "sweep CSV 5 lines x 18 columns, got %zu x %d", lines,
        ncol); /* amplitude, frequency, 14 summary members, warnings, error */
  CHECK(csv && strstr(csv, ",stroke_exceeded\n"), "sweep CSV names the failed cases' errors");
  free(csv);
  json_decref(d);
  json_decref(r);
}

static void test_hsu_fit(void)
{
  /* exact quartic data: the fit must return it, R^2 = 1 */
  const double a[5] = {100, 2e4, 3e5, -4e6, 5e7};
  json_t *z = json_array(), *F = json_array();
  for (int k = 0; k <= 40; k++) {
    double x = -0.1 + 0.005 * k;
    json_array_append_new(z, json_real(x));
    json_array_append_new(F, json_real(a[0] + x * (a[1] + x * (a[2] + x * (a[3] + x * a[4])))));
  }
  json_t *in = json_pack("{s:{s:o, s:o}}", "data", "z", z, "force", F);
  json_t *r = api_inputs_resolve("hsu-fit", in, NULL, NULL);
  struct sim_err e = {0};
  json_t *d = r ? api_execute("hsu-fit", r, NULL, &e) : NULL;
  CHECK(d, "hsu-fit on data runs: %s", e.text);
  for (int k = 0; d && k < 5; k++)
    CHECK(fabs(elem(d, "coefficients", (size_t)k) - a[k]) < 1e-6 * fabs(a[k]), "a%d = %.9g", k,
          elem(d, "coefficients", (size_t)k));
  const json_t *pf = json_object_get(d, "paper_form");
  CHECK(pf && fabs(num(pf, "c1") - 5e7) < 1 && fabs(num(pf, "c2") - 4e6) < 1e-1 &&
            fabs(num(pf, "c3") - 3e5) < 1e-2 && fabs(num(pf, "c4") + 2e4) < 1e-3 &&
            fabs(num(pf, "c5") - 100) < 1e-6,
        "paper form c1 = a4, c2 = -a3, c3 = a2, c4 = -a1, c5 = a0");
  CHECK(d && fabs(num(d, "r2") - 1) < 1e-12 && num(d, "rms_residual") < 1e-6 &&
            num(d, "points") == 41,
        "R^2 = 1, no residual, 41 points");
  json_decref(d);
  json_decref(r);
  json_decref(in);

  /* a fit of a run publishes the points it was fitted to: recomputing R^2 and the RMS
   * residual from those points and the coefficients gives the reported values */
  r = t_resolve("hsu-fit", "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, "
                         "\"frequency\": 0.5}, \"samples_per_cycle\": 100, \"degree\": 3}");
  d = r ? api_execute("hsu-fit", r, NULL, &e) : NULL;
  CHECK(d, "hsu-fit of a run: %s", e.text);
  const json_t *pts = json_object_get(d, "data");
  const json_t *pz = json_object_get(pts, "z"), *pF = json_object_get(pts, "force");
  size_t np = json_array_size(pz);
  /* cycles 3, settle 1: samples settle*spc .. cycles*spc, both ends (MODEL 3) */
  CHECK(np == 201 && json_array_size(pF) == np && num(d, "points") == 201,
        "the 201 analysed samples are published (%zu)", np);
  double mean = 0, ss_res = 0, ss_tot = 0;
  for (size_t k = 0; k < np; k++)
    mean += json_real_value(json_array_get(pF, k)) / (double)np;
  for (size_t k = 0; k < np; k++) {
    double x = json_real_value(json_array_get(pz, k)), f = json_real_value(json_array_get(pF, k));
    double p = 0;
    for (int j = 3; j >= 0; j--)
      p = p * x + elem(d, "coefficients", (size_t)j);
    ss_res += (f - p) * (f - p);
    ss_tot += (f - mean) * (f - mean);
  }
  CHECK(np && fabs((1 - ss_res / ss_tot) - num(d, "r2")) < 1e-9 &&
            fabs(sqrt(ss_res / (double)np) - num(d, "rms_residual")) <
                1e-9 * num(d, "rms_residual"),
        "R^2 %.12g and RMS %.12g recomputed from the published points", 1 - ss_res / ss_tot,
        sqrt(ss_res / (double)(np ? np : 1)));
  json_decref(d);
  json_decref(r);
}

static void test_ride(void)
{
  static const char *const vehicles[] = {"bmp1-torsion-bar", "bmp1-station-unit"};
  for (int v = 0; v < 2; v++) {
    char buf[300];
    snprintf(buf, sizeof buf, "{\"vehicle\": {\"preset\": \"%s\"}, \"road\": {\"type\": \"flat\"}, "
                              "\"duration\": 1, \"output_rate\": 400, \"series\": true}",
             vehicles[v]);
    json_t *r = t_resolve("ride", buf);
    struct sim_err e = {0};
    json_t *d = api_execute("ride", r, NULL, &e);
    CHECK(d, "ride %s on a flat road runs: %s", vehicles[v], e.text);
    if (!d) {
      json_decref(r);
      continue;
    }
    const json_t *s = json_object_get(d, "summary");
    CHECK(json_object_size(s) == 15, "ride summary has API.md's 15 fields");
    CHECK(num(s, "body_displacement_peak") < 1e-9 && num(s, "pitch_angle_peak") < 1e-9 &&
              num(s, "liftoff_count") == 0,
          "%s: a flat road leaves the vehicle at rest (%g m, %g rad)", vehicles[v],
          num(s, "body_displacement_peak"), num(s, "pitch_angle_peak"));
    const json_t *st = json_object_get(d, "stations");
    double W = 0;
    for (size_t i = 0; i < json_array_size(st); i++)
      W += num(json_array_get(st, i), "static_load");
    CHECK(json_array_size(st) == 6 && fabs(W - 6400 * 9.81) < 1e-6 * 6400 * 9.81,
          "%s: static loads sum to mb g = 62784 N (%.6f)", vehicles[v], W);
    size_t lines = 0;
    int ncol = 0;
    char *csv = api_result_to_csv("ride", d, NULL);
    if (csv)
      csv_shape(csv, &lines, &ncol);
    /* 9 body columns, 5 per station, and p1, p2 per station for hsu stations */
    int want = 9 + 5 * 6 + (v == 1 ? 2 * 6 : 0);
    CHECK(csv && lines == 402 && ncol == want, "ride CSV 402 x %d, got %zu x %d", want, lines,
          ncol);
    free(csv);
    json_decref(d);
    json_decref(r);
  }
}

static void test_modes_and_fr(void)
{
  json_t *r = t_resolve("ride-modes", "{}");
  struct sim_err e = {0};
  json_t *d = api_execute("ride-modes", r, NULL, &e);
  const json_t *m = json_object_get(d, "modes");
  CHECK(json_array_size(m) == 8, "8 modes of the 8-DOF bmp1");
  int repeated = 0;
  for (size_t i = 0; i < json_array_size(m); i++) {
    const json_t *x = json_array_get(m, i);
    CHECK(json_array_size(json_object_get(x, "shape")) == 8, "shape has 8 entries");
    if (json_is_true(json_object_get(x, "repeated"))) {
      repeated++;
      CHECK(fabs(num(x, "frequency") - 10.9728) < 1e-4 * 10.9728,
            "repeated wheel-hop mode at %.6f Hz (MODEL 2.7: 10.9728)", num(x, "frequency"));
    }
  }
  CHECK(repeated == 4, "four repeated wheel-hop modes, got %d", repeated);
  char *csv = api_result_to_csv("ride-modes", d, NULL);
  size_t lines = 0;
  int ncol = 0;
  if (csv)
    csv_shape(csv, &lines, &ncol);
  CHECK(csv && lines == 9 && ncol == 5 + 8, "modes CSV 9 x 13, got %zu x %d", lines, ncol);
  free(csv);
  json_decref(d);
  json_decref(r);

  r = t_resolve("ride-frequency-response", "{\"frequencies\": [1, 4], \"speed\": 10, "
                                         "\"samples_per_cycle\": 100}");
  check_split("ride-frequency-response", r, 2);
  d = api_execute("ride-frequency-response", r, NULL, &e);
  const json_t *ex = json_object_get(d, "exact");
  CHECK(ex, "an all-torsion_bar vehicle has the exact response");
  static const char *const k[] = {"body_bounce", "pitch", "body_acceleration",
                                  "pitch_acceleration"};
  for (int j = 0; ex && j < 4; j++)
    for (size_t i = 0; i < 2; i++) {
      double a = elem(d, k[j], i), b = elem(ex, k[j], i);
      CHECK(fabs(a - b) <= 0.01 * fabs(b), "%s at %g Hz: time domain %g, exact %g (1 %%)", k[j],
            elem(d, "frequencies", i), a, b);
    }
  csv = api_result_to_csv("ride-frequency-response", d, NULL);
  if (csv)
    csv_shape(csv, &lines, &ncol);
  CHECK(csv && lines == 3 && ncol == 13, "frequency-response CSV 3 x 13, got %zu x %d", lines,
        ncol);
  free(csv);
  json_decref(d);
  json_decref(r);

  r = t_resolve("ride-compare",
              "{\"vehicles\": [{\"name\": \"conventional\", \"preset\": \"bmp1\"}, {\"name\": "
              "\"soft\", \"preset\": \"bmp1\", \"suspension\": {\"stiffness\": 6e4}}], "
              "\"road\": {\"type\": \"bump\", \"height\": 0.05, \"length\": 2, \"speed\": 5}, "
              "\"duration\": 2, \"output_rate\": 400}");
  check_split("ride-compare", r, 2);
  d = api_execute("ride-compare", r, NULL, &e);
  const json_t *res = json_object_get(d, "results");
  CHECK(json_array_size(res) == 2 &&
            strcmp(json_string_value(json_object_get(json_array_get(res, 1), "name")), "soft") == 0 &&
            json_object_get(json_array_get(res, 0), "summary"),
        "compare results [{name, summary}]");
  csv = api_result_to_csv("ride-compare", d, NULL);
  if (csv)
    csv_shape(csv, &lines, &ncol);
  CHECK(csv && lines == 3 && ncol == 18, "compare CSV 3 x 18 (name, 15 metrics, warnings, "
        "error), got %zu x %d", lines, ncol);
  free(csv);
  json_decref(d);
  json_decref(r);

  /* ride-compare with series (issue 17, overlaid plots): each vehicle's series is the series
   * of that vehicle run alone through `ride` (the same resolved inputs), sample for sample. */
  static const char *const road = "\"road\": {\"type\": \"bump\", \"height\": 0.05, "
                                  "\"length\": 2, \"speed\": 5}, \"duration\": 1, "
                                  "\"output_rate\": 400";
  char in[600];
  snprintf(in, sizeof in, "{\"vehicles\": [{\"name\": \"tb\", \"preset\": \"bmp1\"}, "
           "{\"name\": \"soft\", \"preset\": \"bmp1\", \"suspension\": {\"stiffness\": 6e4}}], "
           "%s, \"series\": true}", road);
  r = t_resolve("ride-compare", in);
  d = api_execute("ride-compare", r, NULL, &e);
  res = json_object_get(d, "results");
  snprintf(in, sizeof in, "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": "
           "{\"stiffness\": 6e4}}, %s, \"series\": true}", road);
  json_t *r1 = t_resolve("ride", in);
  json_t *d1 = api_execute("ride", r1, NULL, &e);
  const json_t *s0 = json_object_get(json_array_get(res, 0), "series");
  const json_t *s1 = json_object_get(json_array_get(res, 1), "series");
  const json_t *alone = json_object_get(d1, "series");
  CHECK(s0 && s1 && alone && json_array_size(json_object_get(s1, "t")) == 401,
        "compare with series: each vehicle has a series of 401 samples");
  CHECK(s1 && alone && json_equal(json_object_get(s1, "seat_acceleration"),
                                  json_object_get(alone, "seat_acceleration")) &&
            json_equal(json_object_get(s1, "zb"), json_object_get(alone, "zb")),
        "compare's series of vehicle \"soft\" = ride of that vehicle alone");
  CHECK(s0 && s1 && !json_equal(json_object_get(s0, "zb"), json_object_get(s1, "zb")),
        "the two vehicles' series differ");
  json_decref(d1);
  json_decref(r1);
  json_decref(d);
  json_decref(r);
  /* the per-document series limit counts every vehicle's samples: 3 x 100001 > 200000 */
  {
    json_error_t je;
    json_t *job = json_loads("{\"vehicles\": [{\"name\": \"a\", \"preset\": \"bmp1\"}, "
                             "{\"name\": \"b\", \"preset\": \"bmp1\"}, {\"name\": \"c\", "
                             "\"preset\": \"bmp1\"}], \"road\": {\"type\": \"flat\"}, "
                             "\"duration\": 100, \"output_rate\": 1000, \"series\": true}",
                             0, &je);
    json_t *errs = NULL;
    json_t *bad = job ? api_inputs_resolve("ride-compare", job, NULL, &errs) : NULL;
    char *es = errs ? json_dumps(errs, 0) : NULL;
    CHECK(!bad && es && strstr(es, "\"/inputs/series\"") != NULL,
          "3 vehicles x 100001 samples with series: an error at /inputs/series (%s)",
          es ? es : "none");
    free(es);
    json_decref(bad);
    json_decref(errs);
    json_decref(job);
  }
}

static double last_progress = -1;
static int progress_ok = 1, progress_calls = 0;
static void on_progress(void *ud, double pct)
{
  (void)ud;
  progress_calls++;
  if (pct < last_progress - 1e-9 || pct < 0 || pct > 100 + 1e-9)
    progress_ok = 0;
  last_progress = pct;
}

static void test_control(void)
{
  json_t *r = t_resolve("hsu-sweep", "{\"amplitudes\": [0.04, 0.06], \"frequencies\": [1], "
                                   "\"cycles\": 2, \"samples_per_cycle\": 40}");
  struct api_control ctl = {0};
  ctl.progress = on_progress;
  struct sim_err e = {0};
  json_t *d = api_execute("hsu-sweep", r, &ctl, &e);
  CHECK(d && progress_calls > 0 && progress_ok && last_progress > 99 && last_progress <= 100,
        "progress reported 0..100, increasing (%d calls, last %g)", progress_calls,
        last_progress);
  json_decref(d);
  atomic_int cancel = 1;
  ctl.cancel = &cancel;
  d = api_execute("hsu-sweep", r, &ctl, &e);
  CHECK(!d && e.code == SIM_E_CANCELLED, "a raised cancel flag stops the sweep (code %d)", e.code);
  json_t *p = api_problem_from_err(&e);
  CHECK(p && strcmp(json_string_value(json_object_get(p, "error")), "cancelled") == 0,
        "cancelled problem document");
  json_decref(p);
  json_decref(r);
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  struct api_control late = {0};
  late.deadline = (double)ts.tv_sec + ts.tv_nsec * 1e-9 - 1;
  r = t_resolve("ride", "{\"road\": {\"type\": \"flat\"}, \"duration\": 1}");
  d = api_execute("ride", r, &late, &e);
  CHECK(!d && e.code == SIM_E_TIMEOUT, "a past deadline stops the ride run (code %d)", e.code);
  json_decref(r);
}

/* A thermal-gas station unit through the API (MODEL 6.3): required thermal_time_constant
 * named by its pointer when missing; the result's stations carry gas_hysteresis_energy and
 * the gas temperature's extremes with units, the series gas_temperature (at T0 on a flat
 * road), the CSV a gas_temperature column per station. */
static void test_ride_thermal(void)
{
  const char *in = "{\"vehicle\": {\"preset\": \"bmp1-station-unit\", \"suspension\": "
                   "{\"type\": \"hsu\", \"unit\": {\"preset\": \"bmp1-station-unit\", "
                   "\"gas_model\": \"thermal\"%s}}}, \"road\": {\"type\": \"%s\"%s}, "
                   "\"duration\": 1, \"output_rate\": 400, \"series\": true}";
  char buf[600];
  snprintf(buf, sizeof buf, in, "", "flat", "");
  json_error_t je;
  json_t *raw = json_loads(buf, 0, &je), *errs = NULL;
  json_t *bad = raw ? api_inputs_resolve("ride", raw, NULL, &errs) : NULL;
  char *es = errs ? json_dumps(errs, 0) : NULL;
  CHECK(!bad && es && strstr(es, "/vehicle/suspension/unit/thermal_time_constant"),
        "thermal station unit without tau refused naming its pointer: %s", es ? es : "-");
  free(es);
  json_decref(errs);
  json_decref(bad);
  json_decref(raw);
  snprintf(buf, sizeof buf, in, ", \"thermal_time_constant\": 0.5", "flat", "");
  json_t *r = t_resolve("ride", buf);
  struct sim_err e = {0};
  json_t *d = api_execute("ride", r, NULL, &e);
  CHECK(d, "thermal vehicle on a flat road runs: %s", e.text);
  if (d) {
    const json_t *st = json_array_get(json_object_get(d, "stations"), 0);
    const json_t *u = json_object_get(json_object_get(d, "units"), "stations");
    CHECK(fabs(num(st, "gas_temperature_min") - 293.15) < 1e-9 &&
              fabs(num(st, "gas_temperature_max") - 293.15) < 1e-9 &&
              fabs(num(st, "gas_hysteresis_energy")) < 1e-9,
          "flat road: gas at T0 (%.9g..%.9g K), no gas work (%g J)",
          num(st, "gas_temperature_min"), num(st, "gas_temperature_max"),
          num(st, "gas_hysteresis_energy"));
    CHECK(!strcmp(json_string_value(json_object_get(u, "gas_hysteresis_energy")), "J") &&
              !strcmp(json_string_value(json_object_get(u, "gas_temperature_max")), "K"),
          "thermal station members have units");
    const json_t *gt = json_object_get(json_object_get(d, "series"), "gas_temperature");
    CHECK(json_array_size(gt) == 6 && json_array_size(json_array_get(gt, 5)) == 401,
          "series gas_temperature: 6 stations x 401 samples");
    size_t lines = 0;
    int ncol = 0;
    char *csv = api_result_to_csv("ride", d, NULL);
    if (csv)
      csv_shape(csv, &lines, &ncol);
    CHECK(csv && lines == 402 && ncol == 9 + 5 * 6 + 3 * 6 && strstr(csv, ",gas_temperature_6"),
          "thermal ride CSV 402 x %d, got %zu x %d", 9 + 5 * 6 + 3 * 6, lines, ncol);
    free(csv);
    json_decref(d);
  }
  json_decref(r);
  /* a polytropic vehicle's result has none of the thermal members */
  r = t_resolve("ride", "{\"vehicle\": {\"preset\": \"bmp1-station-unit\"}, \"road\": "
                      "{\"type\": \"flat\"}, \"duration\": 0.5}");
  d = api_execute("ride", r, NULL, &e);
  CHECK(d && !json_object_get(json_array_get(json_object_get(d, "stations"), 0),
                              "gas_hysteresis_energy") &&
            !json_object_get(json_object_get(json_object_get(d, "units"), "stations"),
                             "gas_temperature_min"),
        "polytropic stations carry no thermal members");
  json_decref(d);
  json_decref(r);
}

/* The unit process with thermal gas (MODEL 6.3): its result's units name the two thermal
 * members (the dashboard takes every unit from them), a polytropic run's units neither. */
static void test_hsu_sine_thermal_units(void)
{
  const char *in[] = {"{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.02, "
                      "\"frequency\": 1, \"cycles\": 2}, \"series\": true, \"unit\": "
                      "{\"preset\": \"paper-test-unit\", \"gas_model\": \"thermal\", "
                      "\"thermal_time_constant\": 1}}",
                      "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.02, "
                      "\"frequency\": 1, \"cycles\": 2}, \"series\": true}"};
  for (int k = 0; k < 2; k++) {
    json_t *r = t_resolve("hsu-sine", in[k]);
    struct sim_err e = {0};
    json_t *d = r ? api_execute("hsu-sine", r, NULL, &e) : NULL;
    const json_t *u = json_object_get(d, "units");
    const char *ue = json_string_value(json_object_get(u, "gas_hysteresis_energy"));
    const char *ut = json_string_value(json_object_get(u, "gas_temperature"));
    int has = json_object_get(json_object_get(d, "summary"), "gas_hysteresis_energy") &&
              json_object_get(json_object_get(d, "series"), "gas_temperature");
    if (k == 0)
      CHECK(d && has && ue && !strcmp(ue, "J") && ut && !strcmp(ut, "K"),
            "thermal hsu-sine: gas_hysteresis_energy in J, gas_temperature in K (%s, %s): %s",
            ue ? ue : "-", ut ? ut : "-", e.text);
    else
      CHECK(d && !has && !ue && !ut, "polytropic hsu-sine: no thermal members or units: %s",
            e.text);
    json_decref(d);
    json_decref(r);
  }
}

int main(void)
{
  test_hsu_sine();
  test_hsu_sine_thermal_units();
  test_hsu_sweep();
  test_hsu_fit();
  test_ride();
  test_ride_thermal();
  test_modes_and_fr();
  test_control();
  return check_summary("test_api_exec");
}
