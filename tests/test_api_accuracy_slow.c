/*
 * test_api_accuracy_slow.c - the validation matrix of MODEL 5: every number of every result
 * at the default solver settings agrees with the same job at rtol 1e-10 (absolute tolerances
 * scaled alike: `solver` {"rtol": 1e-10} without atol_scale) within
 *   |x - x_ref| <= 1e-3*|x_ref| + 1e-6*s,
 * s the largest magnitude of the same member across the result's siblings (stations,
 * frequencies, cases). The jobs are tests/accuracy/matrix.json, run through the API layer
 * (api_inputs_resolve, api_execute) and compared member by member (api_result_change, the
 * accuracy check's own comparison: change <= 1e-3 is the bound above), so every number of
 * every result is covered, not a chosen few; series, solver statistics, units and
 * conventions are left out.
 *
 * The matrix: the unit (the corners of the paper's sweep matrix, a samples record with and
 * without a frequency, entrained air), the torsion-bar (bmp1) and the full-hsu
 * (bmp1-station-unit) vehicle over a sine road, a bump, a pothole, ISO 8608 roads of class C
 * and D, a measured profile, a bump with unilateral contact (lift-off), the frequency
 * response in phase and with speed over 0.5-8 Hz, the modes; a ride-compare of both vehicles;
 * the full-hsu vehicle with thermal-gas stations (MODEL 6.3, tau 1 s and 0.5 s: the gas
 * temperature a state of each station) over a bump and ISO 8608 class C.
 * Durations are short (2.5-4 s; ride metrics over 1-4 s windows) so that the matrix runs in
 * about a minute in the release build: long enough for each road feature to pass every
 * station and for the body modes (1-2 Hz) to ring, which is where the hsu defaults used to
 * fail. The frequency responses keep the defaults (settle_time 10 s) since their error was
 * in the settling. ride-modes integrates nothing (an eigenproblem): its results must come out
 * identical, which the same comparison checks.
 *
 * A second part checks the accuracy check itself: on a job whose tolerances are loose on
 * purpose (rtol 1e-3) the reported max_relative_change must be the change measured here
 * against the 100x tighter run, at the reported member.
 *
 * Named _slow: the matrix at rtol 1e-10 takes minutes under ASan.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "api.h"

#include "check.h"
#include "clock_s.h"

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

/* Runs process on inputs (borrowed) with `solver` set to solver (borrowed, NULL: none). */
static json_t *run(const char *name, const char *process, const json_t *inputs,
                   const json_t *solver, double *secs)
{
  json_t *in = json_deep_copy(inputs);
  if (solver)
    json_object_set(in, "solver", (json_t *)solver);
  json_t *errs = NULL;
  json_t *r = api_inputs_resolve(process, in, NULL, &errs);
  json_decref(in);
  if (!r) {
    char *s = errs ? json_dumps(errs, 0) : NULL;
    printf("test bug: case %s does not resolve: %s\n", name, s ? s : "?");
    free(s);
    json_decref(errs);
    return NULL;
  }
  struct sim_err err = {0};
  double t0 = now();
  json_t *doc = api_execute(process, r, NULL, &err);
  *secs = now() - t0;
  json_decref(r);
  if (!doc)
    printf("case %s failed: %s (%s)\n", name, err.text, err.field);
  return doc;
}

/* Total solver steps in a document (every "steps" member below a "solver" object). */
static long steps(const json_t *v, int in_solver)
{
  long n = 0;
  if (json_is_object(v)) {
    const char *k;
    const json_t *c;
    json_object_foreach((json_t *)v, k, c)
    {
      if (in_solver && strcmp(k, "steps") == 0 && json_is_integer(c))
        n += (long)json_integer_value(c);
      else
        n += steps(c, in_solver || strcmp(k, "solver") == 0);
    }
  } else if (json_is_array(v)) {
    size_t i;
    const json_t *c;
    json_array_foreach(v, i, c) n += steps(c, in_solver);
  }
  return n;
}

/* 1 if the process takes `solver` (it integrates). */
static int integrates(const char *process)
{
  json_t *d = api_process_description(process);
  int r = json_object_get(json_object_get(d, "inputs"), "solver") != NULL;
  json_decref(d);
  return r;
}

/* Tuning aids (not used by `make test`): HSUSIM_ACCURACY_CASES=prefix runs only the cases whose
 * name starts with it; HSUSIM_ACCURACY_SOLVER='{"rtol": ...}' replaces the defaults by those
 * tolerances (to measure a candidate default before changing it). */
static void matrix(const json_t *m)
{
  double rref = json_number_value(json_object_get(m, "reference_rtol"));
  /* the reference is CVODE's (solver.method "cvode"): the default of a linear vehicle is the
   * exact discretisation (ride_lti.c), checked here against the converged adaptive run */
  json_t *ref_solver = json_pack("{s:f, s:s}", "rtol", rref, "method", "cvode");
  const char *only = getenv("HSUSIM_ACCURACY_CASES");
  const char *cand = getenv("HSUSIM_ACCURACY_SOLVER");
  json_t *def_solver = cand ? json_loads(cand, 0, NULL) : NULL;
  const json_t *cases = json_object_get(m, "cases");
  double total = 0;
  printf("%-24s %12s  %-48s %9s %9s %9s\n", "case", "worst", "member", "steps", "s", "ref s");
  size_t i;
  const json_t *c;
  json_array_foreach(cases, i, c)
  {
    const char *name = json_string_value(json_object_get(c, "name"));
    const char *process = json_string_value(json_object_get(c, "process"));
    const json_t *inputs = json_object_get(c, "inputs");
    if (only && strncmp(name, only, strlen(only)) != 0)
      continue;
    int integ = integrates(process);
    double t_def = 0, t_ref = 0;
    json_t *def = run(name, process, inputs, integ ? def_solver : NULL, &t_def);
    json_t *ref = run(name, process, inputs, integ ? ref_solver : NULL, &t_ref);
    total += t_def + t_ref;
    CHECK(def && ref, "case %s: both runs must succeed", name);
    if (def && ref) {
      char member[256];
      double w = api_result_change(def, ref, member, sizeof member);
      const char *meth = json_string_value(
          json_object_get(json_object_get(def, "solver"), "method"));
      printf("%-24s %12.3e  %-48s %9ld %9.3f %9.3f %s\n", name, w, member[0] ? member : "-",
             steps(def, 0), t_def, t_ref, meth ? meth : "-");
      /* a linear vehicle's default is exact up to its input interpolation (bound: rtol 1e-8
       * per harmonic, ride_lti.c) and round-off. Against CVODE at rtol 1e-10 the profile's
       * track_force_min differed by 2.0e-6: CVODE's error at the profile's inner points
       * (it restarts only at the profile's ends), 1.6e-8 at rtol 1e-12, 5e-12 at 1e-13.
       * So the exact run is checked against CVODE at rtol 1e-12 within 1e-6 (the worst seen
       * is about 1e-7; an O(h^2) input rule at 1 kHz would be off by ~1e-5) */
      if (meth && !strcmp(meth, "exact")) {
        json_t *s12 = json_pack("{s:f, s:s}", "rtol", 1e-12, "method", "cvode");
        double t12 = 0;
        json_t *r12 = run(name, process, inputs, s12, &t12);
        CHECK(r12 != NULL, "case %s: the CVODE run at rtol 1e-12 must succeed", name);
        if (r12) {
          char m12[256];
          double w12 = api_result_change(def, r12, m12, sizeof m12);
          printf("%-24s %12.3e  %-48s (exact against CVODE at rtol 1e-12, %.3f s)\n", "",
                 w12, m12[0] ? m12 : "-", t12);
          CHECK(w12 <= 1e-6, "case %s: the exact discretisation's %s differs by %.3e (> 1e-6) "
                "from CVODE at rtol 1e-12", name, m12, w12);
        }
        json_decref(r12);
        json_decref(s12);
      }
      int tb_linear = !strncmp(name, "tb-", 3) && strcmp(name, "tb-unilateral") != 0 &&
                      strcmp(process, "ride-modes") != 0;
      CHECK(!tb_linear || (meth && !strcmp(meth, "exact")),
            "case %s: a linear vehicle runs the exact discretisation (solver.method %s)", name,
            meth ? meth : "absent");
      CHECK(w <= 1e-3, "case %s: %s changes by %.3e (> 1e-3) from the defaults to rtol %g", name,
            member, w, rref);
      /* the result says which tolerances it used */
      const json_t *s = json_object_get(def, "solver");
      CHECK(!strcmp(process, "ride-modes") || json_is_object(s),
            "case %s: no solver member", name);
    }
    json_decref(def);
    json_decref(ref);
    fflush(stdout);
  }
  printf("matrix: %zu cases, %.1f s\n", json_array_size(cases), total);
  json_decref(ref_solver);
  json_decref(def_solver);
}

/* solver.accuracy equals the comparison with the 100x tighter run done here. */
static void accuracy_check(void)
{
  const char *jobs[][2] = {
      {"ride", "{\"vehicle\": {\"preset\": \"bmp1-station-unit\"}, \"road\": {\"type\": \"bump\","
               " \"height\": 0.1, \"length\": 2, \"x0\": 2, \"speed\": 5}, \"duration\": 2,"
               " \"solver\": {\"rtol\": 1e-3}}"},
      /* CVODE: the exact discretisation of this linear vehicle is within 5e-7 even at rtol
       * 1e-3 (its error bound is per harmonic of a slow road), too close to show the check */
      {"ride-frequency-response", "{\"frequencies\": [1, 2], \"in_phase\": true, "
                                  "\"solver\": {\"rtol\": 1e-3, \"method\": \"cvode\"}}"},
  };
  for (size_t j = 0; j < sizeof jobs / sizeof jobs[0]; j++) {
    json_t *in = json_loads(jobs[j][1], 0, NULL);
    double t = 0;
    json_object_set_new(in, "accuracy_check", json_true());
    json_t *doc = run(jobs[j][0], jobs[j][0], in, NULL, &t);
    json_object_del(in, "accuracy_check");
    json_t *tsolver = json_pack("{s:f, s:s}", "rtol", 1e-5, "method", "cvode");
    json_t *tight = run(jobs[j][0], jobs[j][0], in, tsolver, &t);
    json_decref(tsolver);
    json_t *plain = run(jobs[j][0], jobs[j][0], in, NULL, &t);
    CHECK(doc && tight && plain, "%s: runs must succeed", jobs[j][0]);
    if (doc && tight && plain) {
      const json_t *acc = json_object_get(json_object_get(doc, "solver"), "accuracy");
      char member[256];
      double w = api_result_change(plain, tight, member, sizeof member);
      double rep = json_number_value(json_object_get(acc, "max_relative_change"));
      const char *rm = json_string_value(json_object_get(acc, "member"));
      printf("accuracy check %s: reported %.6e at %s, measured %.6e at %s\n", jobs[j][0], rep,
             rm ? rm : "?", w, member);
      /* a member in one result and not the other (a warning that only the loose run
       * raises) is an infinite change: reported as null at that member */
      const json_t *mrc = json_object_get(acc, "max_relative_change");
      CHECK(acc && rm && strcmp(rm, member) == 0 &&
                (isinf(w) ? json_is_null(mrc) : json_is_number(mrc) && fabs(rep - w) <= 1e-12 * w),
            "%s: solver.accuracy must be the change against the tighter run", jobs[j][0]);
      CHECK(w > 1e-6, "%s: rtol 1e-3 should be visibly off (%.3e)", jobs[j][0], w);
      CHECK(json_number_value(json_object_get(json_object_get(doc, "solver"), "rtol")) == 1e-3,
            "%s: solver.rtol reports the tolerance used", jobs[j][0]);
      CHECK(api_result_change(plain, doc, NULL, 0) == 0.0,
            "%s: the checked result is the unchecked one", jobs[j][0]);
    }
    json_decref(doc);
    json_decref(tight);
    json_decref(plain);
    json_decref(in);
  }
}

int main(int argc, char **argv)
{
  const char *path = argc > 1 ? argv[1] : "accuracy/matrix.json";
  json_error_t e;
  json_t *m = json_load_file(path, 0, &e);
  if (!m) {
    printf("test bug: %s: %s (line %d)\n", path, e.text, e.line);
    return 2;
  }
  if (!getenv("HSUSIM_ACCURACY_MATRIX_ONLY"))
    accuracy_check();
  matrix(m);
  json_decref(m);
  return check_summary("test_api_accuracy_slow");
}
