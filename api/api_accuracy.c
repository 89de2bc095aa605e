/*
 * api_accuracy.c - solver control of every integrating process (MODEL 5, API.md "Solver
 * control"): the `solver` input object {rtol, atol_scale} and the `accuracy_check` input
 * (API_SOLVER_FIELDS), their reading into struct api_control, the `solver` member of every
 * result (the tolerances used) and the accuracy check.
 *
 * Accuracy check: the job runs a second time with every tolerance (rtol and the absolute
 * ones) times API_ACCURACY_FACTOR = 0.01, and the result reports
 *   solver.accuracy = {max_relative_change, member}
 * (max_relative_change null when the results differ in structure: a member, such as a
 * warning, that one has and the other has not; member names it)
 * with change = |x - x_tight| / (|x_tight| + 1e-3*s) over every number of the result (series,
 * solver, units, conventions, the text of warnings' messages and their times left out), s the largest |x_tight| of the same member across
 * its array siblings (stations, frequencies, cases). change <= 1e-3 is MODEL 5's contract
 * |x - x_ref| <= 1e-3*|x_ref| + 1e-6*s. Members named *_phase are angles: their difference is
 * taken modulo 2 pi (a phase of +pi and one of -pi are the same answer). A process made of cases gets the tight runs as extra
 * cases (n..2n-1), so the server spreads them over its workers like the others.
 */
#include "api_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const solver_methods[] = {"auto", "cvode", NULL};

static const struct api_field solver_fields[] = {
    {.name = "rtol", .type = API_F_NUMBER, .unit = "-",
     .desc = "Relative tolerance of the integrator; absent: the default, which meets MODEL 5's "
             "contract (every number within 1e-3 of the converged one). The limits are "
             "CVODE's arithmetic (1e-14) and a tolerance that still means something (0.1).",
     .flags = API_OPT, .min = 1e-14, .max = 0.1},
    {.name = "atol_scale", .type = API_F_NUMBER, .unit = "-",
     .desc = "Factor on the default absolute tolerances (per state); absent: they follow rtol "
             "(default absolute tolerances times rtol over the default rtol).",
     .flags = API_OPT | API_MINX, .min = 0, .max = 1e6},
    {.name = "method", .type = API_F_ENUM, .unit = "",
     .desc = "Integrator of ride processes: auto (absent): the exact discretisation of a linear "
             "vehicle (torsion_bar stations, bilateral contact; docs/parts/ride-core.md), CVODE "
             "otherwise; cvode: CVODE always (to check one against the other).",
     .flags = API_OPT, .enums = solver_methods},
    {.name = NULL}};

const struct api_object api_obj_solver = {
    .name = "solver",
    .kind = NULL,
    .desc = "Integrator tolerances (MODEL 5); absent: the defaults.",
    .fields = solver_fields,
};

int api_accuracy_requested(const json_t *resolved)
{
  return json_is_true(json_object_get(resolved, "accuracy_check"));
}

void api_solver_control(const json_t *resolved, const struct api_control *ctl, int tight,
                        struct api_control *out)
{
  if (ctl)
    *out = *ctl;
  else
    memset(out, 0, sizeof *out);
  const json_t *s = json_object_get(resolved, "solver");
  out->rtol = json_number_value(json_object_get(s, "rtol"));             /* 0 if absent */
  out->atol_scale = json_number_value(json_object_get(s, "atol_scale")); /* 0 if absent */
  out->tol_factor = tight ? API_ACCURACY_FACTOR : 0.0;
  const char *meth = json_string_value(json_object_get(s, "method"));
  out->integrator = meth && strcmp(meth, "cvode") == 0 ? SIM_INTEGRATOR_CVODE : SIM_INTEGRATOR_AUTO;
}

/* ---- the comparison */

/* Members not compared: the run's description, and "message", warnings' text, whose numbers
 * are its value and time members, rounded (warnings' values are compared). */
static int skipped(const char *key)
{
  return api_result_meta_member(key) || strcmp(key, "message") == 0;
}

/* scales: wildcard pointer (array indices as "*") -> largest |x| of ref there */
static void collect_scales(const json_t *v, char *wp, size_t size, json_t *scales)
{
  size_t l = strlen(wp);
  if (json_is_object(v)) {
    const char *k;
    const json_t *c;
    json_object_foreach((json_t *)v, k, c)
    {
      if (skipped(k))
        continue;
      sim_ptr_append(wp, size, k);
      collect_scales(c, wp, size, scales);
      wp[l] = '\0';
    }
  } else if (json_is_array(v)) {
    size_t i;
    const json_t *c;
    json_array_foreach(v, i, c)
    {
      sim_ptr_append(wp, size, "*");
      collect_scales(c, wp, size, scales);
      wp[l] = '\0';
    }
  } else if (json_is_number(v)) {
    double x = fabs(json_number_value(v));
    const json_t *s = json_object_get(scales, wp);
    if (!s || json_real_value(s) < x)
      json_object_set_new(scales, wp, json_real(x));
  }
}

struct walk {
  const json_t *scales;
  int phase;           /* comparing a member named *_phase */
  int warnings;        /* inside a "warnings" array */
  double worst;
  char *member;
  size_t size;
};

static void note(struct walk *w, double change, const char *p)
{
  if (change > w->worst || (isnan(change) && !isinf(w->worst))) {
    w->worst = isnan(change) ? INFINITY : change;
    snprintf(w->member, w->size, "%s", p);
  }
}

static void compare(const json_t *a, const json_t *b, char *p, char *wp, size_t size,
                    struct walk *w)
{
  size_t l = strlen(p), wl = strlen(wp);
  if (json_is_number(a) && json_is_number(b)) {
    double x = json_number_value(a), r = json_number_value(b);
    const json_t *s = json_object_get(w->scales, wp);
    double sc = s ? json_real_value(s) : fabs(r);
    double d = fabs(x - r);
    if (w->phase) /* an angle: the change modulo 2 pi (+pi and -pi are one phase) */
      d = fabs(remainder(x - r, 2.0 * M_PI));
    note(w, d == 0.0 ? 0.0 : d / (fabs(r) + 1e-3 * sc), p);
  } else if (json_is_object(a) && json_is_object(b)) {
    const char *k;
    const json_t *c;
    json_object_foreach((json_t *)b, k, c)
    {
      /* a warning's time is where a periodic extreme was first reached: its repeats in later
       * cycles are equal to the tolerance, so which one comes first is not a converging
       * number (its value is compared) */
      if (skipped(k) || (w->warnings && strcmp(k, "time") == 0))
        continue;
      int was_w = w->warnings;
      if (strcmp(k, "warnings") == 0)
        w->warnings = 1;
      sim_ptr_append(p, size, k);
      sim_ptr_append(wp, size, k);
      const json_t *ca = json_object_get(a, k);
      int was = w->phase;
      size_t kl = strlen(k);
      w->phase = kl >= 6 && strcmp(k + kl - 6, "_phase") == 0;
      if (!ca)
        note(w, INFINITY, p);
      else
        compare(ca, c, p, wp, size, w);
      w->phase = was;
      w->warnings = was_w;
      p[l] = wp[wl] = '\0';
    }
    json_object_foreach((json_t *)a, k, c)
    {
      if (!skipped(k) && !(w->warnings && strcmp(k, "time") == 0) && !json_object_get(b, k)) {
        sim_ptr_append(p, size, k);
        note(w, INFINITY, p);
        p[l] = '\0';
      }
    }
  } else if (json_is_array(a) && json_is_array(b)) {
    if (json_array_size(a) != json_array_size(b)) {
      note(w, INFINITY, p);
      return;
    }
    size_t i;
    const json_t *c;
    json_array_foreach(b, i, c)
    {
      char idx[24];
      snprintf(idx, sizeof idx, "%zu", i);
      sim_ptr_append(p, size, idx);
      sim_ptr_append(wp, size, "*");
      compare(json_array_get(a, i), c, p, wp, size, w);
      p[l] = wp[wl] = '\0';
    }
  } else if (!json_equal((json_t *)a, (json_t *)b)) {
    note(w, INFINITY, p); /* null against a number, another string, another type */
  }
}

double api_result_change(const json_t *result, const json_t *ref, char *member, size_t size)
{
  char p[512] = "", wp[512] = "", dummy[8];
  if (!member || size == 0) {
    member = dummy;
    size = sizeof dummy;
  }
  member[0] = '\0';
  json_t *scales = json_object();
  if (!scales)
    return INFINITY;
  collect_scales(ref, wp, sizeof wp, scales);
  wp[0] = '\0';
  struct walk w = {scales, 0, 0, 0.0, member, size};
  compare(result, ref, p, wp, sizeof p, &w);
  json_decref(scales);
  return w.worst;
}

/* ---- the result's solver member */

/* A run's solver statistics (api_solver_json): an object with "steps" and "rtol". */
static int is_stats(const json_t *v)
{
  return json_is_object(v) && json_object_get(v, "steps") && json_object_get(v, "rtol");
}

/* First run statistics object below v (depth first, in document order). */
static const json_t *find_tolerances(const json_t *v, int depth)
{
  if (depth > 8)
    return NULL;
  if (is_stats(v))
    return v;
  const json_t *c;
  if (json_is_object(v)) {
    const char *k;
    json_object_foreach((json_t *)v, k, c)
    {
      const json_t *f = find_tolerances(c, depth + 1);
      if (f)
        return f;
    }
  } else if (json_is_array(v)) {
    size_t i;
    json_array_foreach(v, i, c)
    {
      const json_t *f = find_tolerances(c, depth + 1);
      if (f)
        return f;
    }
  }
  return NULL;
}

/* The run statistics object v has the tolerances of ref. */
static int same_tolerances(const json_t *v, const json_t *ref)
{
  return json_equal(json_object_get(v, "rtol"), json_object_get(ref, "rtol")) &&
         json_equal(json_object_get(v, "atol_scale"), json_object_get(ref, "atol_scale"));
}

/* The run statistics object v names the same method as ref (or neither does). */
static int same_method(const json_t *v, const json_t *ref)
{
  const json_t *a = json_object_get(v, "method"), *b = json_object_get(ref, "method");
  return (!a && !b) || (a && b && json_equal(a, b));
}

/* 1 if every run statistics object below v agrees with ref by same (8 levels deep at most). */
static int all_stats(const json_t *v, const json_t *ref, int depth,
                     int (*same)(const json_t *v, const json_t *ref))
{
  if (depth > 8)
    return 1;
  if (is_stats(v))
    return same(v, ref);
  const json_t *c;
  if (json_is_object(v)) {
    const char *k;
    json_object_foreach((json_t *)v, k, c) if (!all_stats(c, ref, depth + 1, same)) return 0;
  } else if (json_is_array(v)) {
    size_t i;
    json_array_foreach(v, i, c) if (!all_stats(c, ref, depth + 1, same)) return 0;
  }
  return 1;
}

int api_result_solver(json_t *doc)
{
  if (!json_is_object(doc))
    return 0;
  json_t *s = json_object_get(doc, "solver");
  if (json_is_object(s) && json_object_get(s, "rtol"))
    return 0; /* an unsplit run's statistics already carry them */
  if (!json_is_object(s)) {
    s = json_object();
    if (!s || json_object_set_new(doc, "solver", s) < 0)
      return -1;
  }
  const json_t *t = find_tolerances(doc, 0);
  if (!t)
    return 0; /* nothing was integrated (every case failed before its run) */
  if (all_stats(doc, t, 0, same_tolerances)) {
    json_object_set(s, "rtol", json_object_get(t, "rtol"));
    json_object_set(s, "atol_scale", json_object_get(t, "atol_scale"));
  } else {
    /* ride-compare of vehicles with different defaults (torsion bar, hsu): each case's
     * solver member says its own */
    json_object_set_new(s, "rtol", json_null());
    json_object_set_new(s, "atol_scale", json_null());
  }
  /* the integrator, if every run used the same (ride-compare of a torsion-bar and an hsu
   * vehicle: each case's solver member says its own) */
  if (json_object_get(t, "method") && all_stats(doc, t, 0, same_method))
    json_object_set(s, "method", json_object_get(t, "method"));
  return 0;
}

int api_result_accuracy(json_t *doc, const json_t *tight)
{
  char member[256];
  double c = api_result_change(doc, tight, member, sizeof member);
  if (api_result_solver(doc) < 0)
    return -1;
  json_t *s = json_object_get(doc, "solver");
  json_t *a = json_pack("{s:o, s:s}", "max_relative_change", api_real(c), "member", member);
  if (!s || !a || json_object_set_new(s, "accuracy", a) < 0)
    return -1;
  return 0;
}
