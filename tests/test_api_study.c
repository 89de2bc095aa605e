/*
 * test_api_study.c - process `study` against independent facts:
 *   - each case's outputs equal, bit for bit, those of the same job written by hand and
 *     submitted alone (the varied members put into the *unresolved* base, the way a user
 *     would: {"preset": "bmp1", "suspension": {"stiffness": k}}), on every case of two small
 *     full-factorial studies and a sample of a larger Latin hypercube; the case's job
 *     document (api_case_job) is that job's resolved inputs;
 *   - full factorial: the product of the level counts, every combination once, the last entry
 *     fastest, range levels at lo + (hi - lo) j/(n - 1);
 *   - one at a time: the sum of the level counts, each case one input off base;
 *   - Latin hypercube: every stratum of every input exactly once (log ranges in log space),
 *     inside the ranges, points at the strata centres without jitter, the design an
 *     independent implementation of the documented splitmix64 / Fisher-Yates draw gives, the
 *     same seed the same design and another seed another;
 *   - Spearman: textbook values (1 - 6 sum d^2 / (n (n^2 - 1)) = 0.8 without ties, 3/sqrt(10)
 *     with a tie), and rho = -1 for natural frequencies against body mass (Courant-Fischer:
 *     a heavier body lowers every eigenvalue of K v = w^2 M v), null for a constant output;
 *   - a case that fails carries its problem document, the others still return;
 *   - bad input names the field: unknown pointers, array indices out of range, a vary entry
 *     that makes every case invalid, more than max_cases, a study of a study, ...
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"
#include "api_internal.h"

#include "check.h"
#include "test_api_util.h"

static json_t *run(const char *process, const json_t *resolved)
{
  struct sim_err e = {0};
  json_t *d = api_execute(process, resolved, NULL, &e);
  if (!d) {
    printf("test bug: %s failed: %s %s\n", process, e.field, e.text);
    exit(2);
  }
  return d;
}

/* The result of the study whose inputs are text, its resolved inputs in *s (both new
 * references). */
static json_t *study(const char *text, json_t **s)
{
  *s = t_resolve("study", text);
  return run("study", *s);
}

/* The value at a pointer without escapes (the test's own reader). */
static const json_t *at(const json_t *doc, const char *ptr)
{
  char tok[200];
  while (doc && *ptr == '/') {
    const char *end = strchr(ptr + 1, '/');
    size_t n = end ? (size_t)(end - ptr - 1) : strlen(ptr + 1);
    memcpy(tok, ptr + 1, n);
    tok[n] = '\0';
    doc = json_is_array(doc) ? json_array_get(doc, strtoul(tok, NULL, 10))
                             : json_object_get(doc, tok);
    ptr += n + 1;
  }
  return doc;
}

static int same_bits(const json_t *a, const json_t *b)
{
  if (json_is_null(a) || json_is_null(b))
    return json_is_null(a) && json_is_null(b);
  if (json_typeof(a) != json_typeof(b))
    return 0;
  if (json_is_integer(a))
    return json_integer_value(a) == json_integer_value(b);
  double x = json_real_value(a), y = json_real_value(b);
  return memcmp(&x, &y, sizeof x) == 0;
}

static double num(const json_t *v)
{
  return json_is_number(v) ? json_number_value(v) : NAN;
}

/* Case c of a study result against the job alone (alone_inputs: that job's inputs as a user
 * would write them). */
static void check_alone(const json_t *study_in, const json_t *result, size_t c,
                        const char *process, const char *alone_inputs)
{
  const json_t *cs = json_array_get(json_object_get(result, "cases"), c);
  json_t *alone_r = t_resolve(process, alone_inputs);
  json_t *alone = run(process, alone_r);
  struct sim_err e = {0};
  json_t *job = api_case_job("study", study_in, c, &e);
  CHECK(job && strcmp(json_string_value(json_object_get(job, "process")), process) == 0 &&
            json_equal(json_object_get(job, "inputs"), alone_r),
        "case %zu: its job document is the resolved job alone (%s)", c, e.text);
  CHECK(json_is_null(json_object_get(cs, "error")), "case %zu ran", c);
  size_t i;
  const json_t *op;
  size_t n = 0;
  json_array_foreach(json_object_get(result, "outputs"), i, op)
  {
    const char *p = json_string_value(op);
    const json_t *mine = json_object_get(json_object_get(cs, "outputs"), p);
    const json_t *theirs = at(alone, p);
    CHECK(mine && theirs && same_bits(mine, theirs), "case %zu %s: %.17g vs alone %.17g", c, p,
          num(mine), num(theirs));
    n += json_is_number(theirs);
  }
  CHECK(n > 0, "case %zu: numbers compared", c);
  json_decref(job);
  json_decref(alone);
  json_decref(alone_r);
}

/* The 4 cases of a 2 x 2 full factorial study (result r of study_in; the first vary entry's
 * values a, the second's b: case c has a[c / 2] and b[c % 2]), each against the job alone whose
 * inputs are fmt of (a[c / 2], b[c % 2]), or of (b[c % 2], a[c / 2]) when b_first. */
static void check_factorial(const json_t *study_in, const json_t *r, const char *process,
                            const char *fmt, const double a[2], const double b[2], int b_first)
{
  for (size_t c = 0; c < 4; c++) {
    char in[600];
    if (b_first)
      snprintf(in, sizeof in, fmt, b[c % 2], a[c / 2]);
    else
      snprintf(in, sizeof in, fmt, a[c / 2], b[c % 2]);
    check_alone(study_in, r, c, process, in);
  }
}

static void test_bit_for_bit(void)
{
  /* hsu-sine: 2 x 2, a range and a values list */
  json_t *s, *r = study("{\"process\": \"hsu-sine\", \"base\": {\"unit\": {\"preset\": "
                        "\"paper-test-unit\"}, \"excitation\": {\"type\": \"sine\", \"amplitude\": "
                        "0.05, \"frequency\": 1, \"cycles\": 2}, \"samples_per_cycle\": 40}, "
                        "\"vary\": [{\"pointer\": \"/excitation/amplitude\", \"values\": [0.03, "
                        "0.06]}, {\"pointer\": \"/unit/bulk_modulus\", \"range\": [1e9, 2e9], "
                        "\"count\": 2}]}",
                        &s);
  CHECK(json_array_size(json_object_get(r, "cases")) == 4, "2 x 2 cases");
  /* amplitudes 0.03, 0.06 (the first vary entry) by bulk moduli 1e9, 2e9 */
  check_factorial(s, r, "hsu-sine",
                  "{\"unit\": {\"preset\": \"paper-test-unit\", \"bulk_modulus\": %.17g}, "
                  "\"excitation\": {\"type\": \"sine\", \"amplitude\": %.17g, \"frequency\": "
                  "1, \"cycles\": 2}, \"samples_per_cycle\": 40}",
                  (const double[]){0.03, 0.06}, (const double[]){1e9, 2e9}, 1);
  {
    /* default outputs: the number-or-null members of the job alone's summary, in order */
    json_t *ar = t_resolve("hsu-sine", "{\"unit\": {\"preset\": \"paper-test-unit\", "
                                     "\"bulk_modulus\": 1e9}, \"excitation\": {\"type\": "
                                     "\"sine\", \"amplitude\": 0.03, \"frequency\": 1, "
                                     "\"cycles\": 2}, \"samples_per_cycle\": 40}");
    json_t *a = run("hsu-sine", ar);
    const char *key;
    const json_t *m;
    size_t q = 0;
    int same = 1;
    json_object_foreach(json_object_get(a, "summary"), key, m)
    {
      if (!json_is_number(m) && !json_is_null(m))
        continue;
      char p[200];
      snprintf(p, sizeof p, "/summary/%s", key);
      const char *o = json_string_value(json_array_get(json_object_get(r, "outputs"), q++));
      same &= o && strcmp(o, p) == 0;
    }
    CHECK(same && q >= 10 && q == json_array_size(json_object_get(r, "outputs")),
          "default outputs: the %zu number members of hsu-sine's summary", q);
    json_decref(a);
    json_decref(ar);
  }
  json_decref(r);
  json_decref(s);

  /* ride: a member base leaves to its preset (the suspension's stiffness of bmp1) */
  r = study("{\"process\": \"ride\", \"base\": {\"vehicle\": {\"preset\": \"bmp1\"}, \"road\": "
            "{\"type\": \"bump\", \"height\": 0.05, \"length\": 1, \"speed\": 5}, "
            "\"duration\": 1, \"output_rate\": 250}, \"vary\": [{\"pointer\": "
            "\"/vehicle/suspension/stiffness\", \"values\": [8e4, 1.2e5]}, {\"pointer\": "
            "\"/road/speed\", \"values\": [3, 6]}], \"outputs\": "
            "[\"/summary/seat_acceleration_peak\", \"/summary/liftoff_count\", "
            "\"/stations/0/deflection_max\"]}",
            &s);
  check_factorial(s, r, "ride",
                  "{\"vehicle\": {\"preset\": \"bmp1\", \"suspension\": {\"stiffness\": "
                  "%.17g}}, \"road\": {\"type\": \"bump\", \"height\": 0.05, \"length\": 1, "
                  "\"speed\": %.17g}, \"duration\": 1, \"output_rate\": 250}",
                  (const double[]){8e4, 1.2e5}, (const double[]){3, 6}, 0);
  json_decref(r);
  json_decref(s);

  /* a sample of a larger Latin hypercube: ISO 8608 road, stiffness, damping, speed */
  r = study("{\"process\": \"ride\", \"base\": {\"road\": {\"type\": \"iso8608\", \"class\": "
            "\"C\", \"speed\": 10, \"seed\": 3}, \"duration\": 2, \"output_rate\": 250}, "
            "\"vary\": [{\"pointer\": \"/vehicle/suspension/stiffness\", \"range\": [5e4, "
            "2e5]}, {\"pointer\": \"/vehicle/suspension/damping\", \"range\": [2e3, 2e4], "
            "\"scale\": \"log\"}, {\"pointer\": \"/road/speed\", \"range\": [5, 15]}], "
            "\"design\": {\"type\": \"latin_hypercube\", \"samples\": 24, \"seed\": 11, "
            "\"jitter\": true}, \"outputs\": [\"/summary/seat_absorbed_power\", "
            "\"/summary/body_acceleration_rms\"]}",
            &s);
  const size_t sample[] = {0, 9, 23};
  for (size_t q = 0; q < 3; q++) {
    const json_t *vals =
        json_object_get(json_array_get(json_object_get(r, "cases"), sample[q]), "values");
    char in[600];
    snprintf(in, sizeof in,
             "{\"vehicle\": {\"suspension\": {\"type\": \"torsion_bar\", \"stiffness\": %.17g, "
             "\"damping\": %.17g}, \"preset\": \"bmp1\"}, \"road\": {\"type\": \"iso8608\", "
             "\"class\": \"C\", \"speed\": %.17g, \"seed\": 3}, \"duration\": 2, "
             "\"output_rate\": 250}",
             num(json_object_get(vals, "/vehicle/suspension/stiffness")),
             num(json_object_get(vals, "/vehicle/suspension/damping")),
             num(json_object_get(vals, "/road/speed")));
    check_alone(s, r, sample[q], "ride", in);
  }
  json_decref(r);
  json_decref(s);
}

/* ride-modes is cheap (eigenvalues): the design tests run it. */
static const char modes_vary[] =
    "[{\"pointer\": \"/vehicle/body_mass\", \"values\": [5000, 7000]}, {\"pointer\": "
    "\"/vehicle/wheel_mass\", \"range\": [100, 200], \"count\": 3}, {\"pointer\": "
    "\"/vehicle/suspension/stiffness\", \"values\": [6e4, 8e4, 1.2e5, 1.4e5]}]";

static void test_full_factorial(void)
{
  char in[1000];
  snprintf(in, sizeof in,
           "{\"process\": \"ride-modes\", \"vary\": %s, \"outputs\": [\"/modes/0/frequency\"]}",
           modes_vary);
  json_t *s, *r = study(in, &s);
  const json_t *cases = json_object_get(r, "cases");
  CHECK(json_array_size(cases) == 2 * 3 * 4, "2 x 3 x 4 cases, got %zu", json_array_size(cases));
  const double mb[] = {5000, 7000}, mw[] = {100, 150, 200}, k[] = {6e4, 8e4, 1.2e5, 1.4e5};
  int seen[2][3][4] = {{{0}}};
  for (size_t c = 0; c < json_array_size(cases); c++) {
    const json_t *cs = json_array_get(cases, c);
    const json_t *vals = json_object_get(cs, "values");
    CHECK((size_t)json_integer_value(json_object_get(cs, "index")) == c, "index %zu", c);
    int a = -1, b = -1, d = -1;
    for (int i = 0; i < 2; i++)
      a = num(json_object_get(vals, "/vehicle/body_mass")) == mb[i] ? i : a;
    for (int i = 0; i < 3; i++)
      b = num(json_object_get(vals, "/vehicle/wheel_mass")) == mw[i] ? i : b;
    for (int i = 0; i < 4; i++)
      d = num(json_object_get(vals, "/vehicle/suspension/stiffness")) == k[i] ? i : d;
    CHECK(a >= 0 && b >= 0 && d >= 0, "case %zu: values on the grid", c);
    if (a < 0 || b < 0 || d < 0)
      continue;
    seen[a][b][d]++;
    CHECK((size_t)(a * 12 + b * 4 + d) == c, "case %zu is combination (%d, %d, %d): the last "
          "entry fastest", c, a, b, d);
  }
  for (int a = 0; a < 2; a++)
    for (int b = 0; b < 3; b++)
      for (int d = 0; d < 4; d++)
        CHECK(seen[a][b][d] == 1, "combination (%d, %d, %d) once, seen %d", a, b, d,
              seen[a][b][d]);
  CHECK(json_array_size(json_object_get(r, "sensitivity")) == 3,
        "3 numeric inputs x 1 output correlated");
  json_decref(r);
  json_decref(s);
}

static void test_one_at_a_time(void)
{
  char in[1000];
  snprintf(in, sizeof in,
           "{\"process\": \"ride-modes\", \"vary\": %s, \"design\": {\"type\": "
           "\"one_at_a_time\"}, \"outputs\": [\"/modes/0/frequency\"]}",
           modes_vary);
  json_t *s, *r = study(in, &s);
  const json_t *cases = json_object_get(r, "cases");
  CHECK(json_array_size(cases) == 2 + 3 + 4, "2 + 3 + 4 cases, got %zu", json_array_size(cases));
  /* bmp1's base: body_mass 6400, wheel_mass 150 is ALSO a level: compare by block */
  const char *ptrs[] = {"/vehicle/body_mass", "/vehicle/wheel_mass",
                        "/vehicle/suspension/stiffness"};
  const double base[] = {6400, 150, 1e5};
  const size_t start[] = {0, 2, 5, 9};
  for (size_t c = 0; c < json_array_size(cases); c++) {
    const json_t *vals = json_object_get(json_array_get(cases, c), "values");
    size_t block = c < 2 ? 0 : c < 5 ? 1 : 2;
    for (size_t k = 0; k < 3; k++) {
      double x = num(json_object_get(vals, ptrs[k]));
      if (k != block)
        CHECK(x == base[k], "case %zu: %s at base (%g), got %g", c, ptrs[k], base[k], x);
    }
    (void)start;
  }
  CHECK(num(json_object_get(json_object_get(json_array_get(cases, 3), "values"),
                            "/vehicle/wheel_mass")) == 150,
        "the range's middle level 150");
  /* sensitivity per block: stiffness (4 cases) -> rho = +1 (a stiffer spring raises every
   * eigenvalue); body mass (2 cases) and wheel mass (3) -> null (more than 3 cases needed) */
  size_t i;
  const json_t *e;
  json_array_foreach(json_object_get(r, "sensitivity"), i, e)
  {
    const char *input = json_string_value(json_object_get(e, "input"));
    const json_t *rho = json_object_get(e, "spearman");
    if (strcmp(input, "/vehicle/suspension/stiffness") == 0)
      CHECK(num(rho) == 1.0, "OAT stiffness block: rho = 1, got %.17g", num(rho));
    else
      CHECK(json_is_null(rho), "OAT %s block of <= 3 cases: rho null", input);
  }
  json_decref(r);
  json_decref(s);
}

/* The documented draw, written again from the text (MODEL 3's splitmix64). */
static uint64_t sm64(uint64_t *s)
{
  uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

static void lhs_expected(uint64_t seed, size_t n, size_t k, int jitter, double *u)
{
  uint64_t st = seed;
  size_t perm[64];
  for (size_t q = 0; q < k; q++) {
    for (size_t i = 0; i < n; i++)
      perm[i] = i;
    for (size_t i = n - 1; i >= 1; i--) {
      size_t j = (size_t)((double)(sm64(&st) >> 11) * 0x1.0p-53 * (double)(i + 1));
      size_t t = perm[i];
      perm[i] = perm[j];
      perm[j] = t;
    }
    for (size_t i = 0; i < n; i++)
      u[i * k + q] = ((double)perm[i] + (jitter ? (double)(sm64(&st) >> 11) * 0x1.0p-53 : 0.5)) /
                     (double)n;
  }
}

static json_t *lhs_run(int seed, int jitter, json_t **inputs)
{
  char in[1000];
  snprintf(in, sizeof in,
           "{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
           "\"range\": [4000, 8000]}, {\"pointer\": \"/vehicle/wheel_stiffness\", \"range\": "
           "[1e5, 1e7], \"scale\": \"log\"}, {\"pointer\": \"/vehicle/suspension/stiffness\", "
           "\"values\": [5e4, 1e5, 2e5, 4e5]}], \"design\": {\"type\": \"latin_hypercube\", "
           "\"samples\": 20, \"seed\": %d, \"jitter\": %s}, \"outputs\": "
           "[\"/modes/0/frequency\"]}",
           seed, jitter ? "true" : "false");
  json_t *s, *r = study(in, &s);
  if (inputs)
    *inputs = s;
  else
    json_decref(s);
  return r;
}

static void test_latin_hypercube(void)
{
  const size_t n = 20;
  for (int jitter = 0; jitter < 2; jitter++) {
    json_t *r = lhs_run(7, jitter, NULL);
    const json_t *cases = json_object_get(r, "cases");
    CHECK(json_array_size(cases) == n, "samples cases");
    double u[20 * 3];
    lhs_expected(7, n, 3, jitter, u);
    int hit_lin[20] = {0}, hit_log[20] = {0}, hit_val[4] = {0};
    const double vals4[] = {5e4, 1e5, 2e5, 4e5};
    for (size_t c = 0; c < json_array_size(cases); c++) {
      const json_t *v = json_object_get(json_array_get(cases, c), "values");
      double mb = num(json_object_get(v, "/vehicle/body_mass"));
      double kw = num(json_object_get(v, "/vehicle/wheel_stiffness"));
      double ks = num(json_object_get(v, "/vehicle/suspension/stiffness"));
      CHECK(mb >= 4000 && mb <= 8000 && kw >= 1e5 && kw <= 1e7, "case %zu inside the ranges", c);
      int sl = (int)floor((mb - 4000) / 4000 * (double)n);
      int sg = (int)floor((log(kw) - log(1e5)) / (log(1e7) - log(1e5)) * (double)n);
      if (sl >= 0 && sl < 20)
        hit_lin[sl]++;
      if (sg >= 0 && sg < 20)
        hit_log[sg]++;
      for (int j = 0; j < 4; j++)
        hit_val[j] += ks == vals4[j];
      /* the documented draw */
      double x0 = 4000 + 4000 * u[c * 3];
      double x1 = exp(log(1e5) + (log(1e7) - log(1e5)) * u[c * 3 + 1]);
      size_t j2 = (size_t)(u[c * 3 + 2] * 4);
      CHECK(mb == x0 && fabs(kw - x1) <= 1e-12 * x1 && ks == vals4[j2],
            "case %zu is the documented draw (%.17g %.17g %.17g)", c, mb, kw, ks);
      if (!jitter) {
        double centre = 4000 + 4000 * ((double)sl + 0.5) / (double)n;
        CHECK(fabs(mb - centre) <= 1e-9, "case %zu: at its stratum's centre", c);
        double lc = log(1e5) + (log(1e7) - log(1e5)) * ((double)sg + 0.5) / (double)n;
        CHECK(fabs(log(kw) - lc) <= 1e-12, "case %zu: at its log stratum's centre", c);
      }
    }
    for (size_t s = 0; s < n; s++)
      CHECK(hit_lin[s] == 1 && hit_log[s] == 1, "jitter %d: stratum %zu hit once (%d, %d)",
            jitter, s, hit_lin[s], hit_log[s]);
    for (int j = 0; j < 4; j++)
      CHECK(hit_val[j] == 5, "jitter %d: value %d taken by 5 of 20 cases, got %d", jitter, j,
            hit_val[j]);
    json_decref(r);
  }
  json_t *a = lhs_run(7, 1, NULL), *b = lhs_run(7, 1, NULL), *c = lhs_run(8, 1, NULL);
  CHECK(json_equal(a, b), "same seed, same design and result");
  CHECK(!json_equal(json_object_get(a, "cases"), json_object_get(c, "cases")),
        "another seed, another design");
  json_decref(a);
  json_decref(b);
  json_decref(c);
}

static void test_spearman(void)
{
  const double x[] = {1, 2, 3, 4, 5}, y[] = {2, 1, 4, 3, 5};
  CHECK(fabs(api_spearman(x, y, 5) - 0.8) < 1e-15, "no ties: 1 - 6*4/(5*24) = 0.8, got %.17g",
        api_spearman(x, y, 5));
  const double xt[] = {1, 2, 2, 3}, yt[] = {1, 2, 3, 4};
  CHECK(fabs(api_spearman(xt, yt, 4) - 3 / sqrt(10)) < 1e-15,
        "a tie at average rank 2.5: 3/sqrt(10), got %.17g", api_spearman(xt, yt, 4));
  const double yc[] = {5, 5, 5, 5};
  CHECK(isnan(api_spearman(xt, yc, 4)), "constant: undefined");

  /* natural frequencies fall with body mass: rho = -1; the seat position moves no mode */
  json_t *s, *r = study("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": "
                        "\"/vehicle/body_mass\", \"range\": [4000, 9000], \"count\": 6}, "
                        "{\"pointer\": \"/vehicle/seat_position\", \"values\": [0.5, "
                        "1.5]}], \"outputs\": [\"/modes/0/frequency\", "
                        "\"/modes/1/frequency\"]}",
                        &s);
  size_t i;
  const json_t *e;
  int n = 0;
  json_array_foreach(json_object_get(r, "sensitivity"), i, e)
  {
    const char *input = json_string_value(json_object_get(e, "input"));
    const json_t *rho = json_object_get(e, "spearman");
    n++;
    if (strcmp(input, "/vehicle/body_mass") == 0) {
      /* 12 cases, each body mass twice (ties): x ranks 1.5, 3.5, ..., y tied the same way */
      CHECK(num(rho) == -1.0, "body mass -> %s: rho = -1, got %.17g",
            json_string_value(json_object_get(e, "output")), num(rho));
    } else {
      CHECK(fabs(num(rho)) < 1e-12 || json_is_null(rho), "seat position: no correlation");
    }
  }
  CHECK(n == 4, "2 inputs x 2 outputs");
  json_decref(r);
  json_decref(s);

  /* 3 cases: no sensitivity */
  r = study("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": "
            "\"/vehicle/body_mass\", \"values\": [5000, 6000, 7000]}]}",
            &s);
  CHECK(json_array_size(json_object_get(r, "sensitivity")) == 0, "3 cases: sensitivity []");
  json_decref(r);
  json_decref(s);
}

static void test_failed_case_and_csv(void)
{
  /* 0.17 m empties the paper unit's lower chamber (test_api_exec's closed form) */
  json_t *s, *r = study("{\"process\": \"hsu-sine\", \"base\": {\"excitation\": "
                        "{\"type\": \"sine\", \"amplitude\": 0.05, \"frequency\": 1, "
                        "\"cycles\": 2}, \"samples_per_cycle\": 40}, \"vary\": "
                        "[{\"pointer\": \"/excitation/amplitude\", \"values\": [0.04, "
                        "0.17, 0.06]}]}",
                        &s);
  const json_t *cases = json_object_get(r, "cases");
  const json_t *bad = json_array_get(cases, 1);
  const char *code = json_string_value(at(bad, "/error/error"));
  CHECK(code && strcmp(code, "stroke_exceeded") == 0, "case 1 failed with stroke_exceeded");
  CHECK(json_is_null(
            json_object_get(json_object_get(bad, "outputs"), "/summary/compression_force_max")),
        "a failed case's outputs are null");
  CHECK(json_is_null(json_object_get(json_array_get(cases, 0), "error")) &&
            json_is_null(json_object_get(json_array_get(cases, 2), "error")),
        "the other cases still return");
  size_t lines = 0;
  char *csv = t_csv("study", r, &lines);
  CHECK(csv && strncmp(csv, "index,/excitation/amplitude,/summary/compression_force_max,", 59) == 0,
        "CSV header: index, inputs, outputs");
  CHECK(lines == 4, "CSV: header + one row per case, got %zu lines", lines);
  CHECK(csv && strstr(csv, ",stroke_exceeded\n"), "CSV: the failed case's error");
  free(csv);
  /* resolving resolved inputs is the identity */
  json_t *errs = NULL;
  json_t *again = api_inputs_resolve("study", s, NULL, &errs);
  CHECK(again && json_equal(again, s), "re-resolution is the identity");
  json_decref(again);
  json_decref(errs);
  struct sim_err e = {0};
  CHECK(!api_case_job("study", s, 3, &e) && e.code == SIM_E_INVALID, "case 3 of 3: none");
  CHECK(!api_case_job("hsu-sweep", s, 0, &e), "hsu-sweep's cases are not jobs");
  json_decref(r);
  json_decref(s);

  /* defaults for a result without summary: each sweep case's summary, nothing of solver */
  r = study("{\"process\": \"hsu-sweep\", \"base\": {\"amplitudes\": [0.05], "
            "\"frequencies\": [1], \"cycles\": 2, \"samples_per_cycle\": 40}, "
            "\"vary\": [{\"pointer\": \"/unit/orifice_area\", \"values\": [2e-6, "
            "3e-6]}]}",
            &s);
  const json_t *outs = json_object_get(r, "outputs");
  int has_summary = 0, has_solver = 0;
  size_t i;
  const json_t *o;
  json_array_foreach(outs, i, o)
  {
    has_summary |= strcmp(json_string_value(o), "/cases/0/summary/equivalent_damping") == 0;
    has_solver |= strstr(json_string_value(o), "solver") != NULL;
  }
  CHECK(has_summary && !has_solver, "sweep defaults: entries' summaries, no solver");
  json_decref(r);
  json_decref(s);
}

/* The errors of an invalid study; the first whose pointer is ptr must contain text. */
static void expect_error(const char *inputs, const char *ptr, const char *text)
{
  json_t *in = t_parse(inputs);
  json_t *errs = NULL;
  json_t *r = api_inputs_resolve("study", in, NULL, &errs);
  int found = 0;
  size_t i;
  const json_t *e;
  json_array_foreach(errs, i, e)
  {
    const char *p = json_string_value(json_object_get(e, "pointer"));
    const char *m = json_string_value(json_object_get(e, "message"));
    if (strcmp(p, ptr) == 0 && strstr(m, text))
      found = 1;
  }
  if (!found) {
    char *s = errs ? json_dumps(errs, 0) : NULL;
    CHECK(found, "%s: expected %s \"%s\", got %s", inputs, ptr, text, s ? s : "(valid)");
    free(s);
  }
  CHECK(api_err_status(SIM_E_INVALID) == 400, "invalid is 400");
  json_decref(r);
  json_decref(errs);
  json_decref(in);
}

static void test_bad_input(void)
{
  expect_error("{\"process\": \"study\", \"vary\": [{\"pointer\": \"/x\", \"values\": [1]}]}",
               "/inputs/process", "a study cannot run a study");
  expect_error("{\"process\": \"nope\", \"vary\": [{\"pointer\": \"/x\", \"values\": [1]}]}",
               "/inputs/process", "unknown process");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": "
               "\"/vehicle/suspension/stifness\", \"values\": [1, 2]}]}",
               "/inputs/vary/0/pointer", "did you mean \"stiffness\"");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicel/body_mass\", "
               "\"values\": [1, 2]}]}",
               "/inputs/vary/0/pointer", "unknown field \"vehicel\"");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": "
               "\"/vehicle/station_positions/6\", \"values\": [1]}]}",
               "/inputs/vary/0/pointer", "index 6 is out of range: /vehicle/station_positions "
               "has 6 entries");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": "
               "\"/vehicle/station_positions/-\", \"values\": [1]}]}",
               "/inputs/vary/0/pointer", "is not an index");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass/0\", "
               "\"values\": [1]}]}",
               "/inputs/vary/0/pointer", "is a number");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"vehicle\", "
               "\"values\": [1]}]}",
               "/inputs/vary/0/pointer", "starts with \"/\"");
  /* every case invalid: each offending value named, and the count */
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": "
               "\"/vehicle/suspension/stiffness\", \"values\": [-1, -2]}, {\"pointer\": "
               "\"/vehicle/body_mass\", \"values\": [5000, 6000]}]}",
               "/inputs/vary/0/values/1", "case 2 (/vehicle/suspension/stiffness = -2)");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": "
               "\"/vehicle/suspension/stiffness\", \"values\": [-1, -2]}]}",
               "/inputs/vary", "all 2 cases are invalid");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"range\": [-10, 10], \"count\": 3}]}",
               "/inputs/vary/0/range", "out of range");
  expect_error("{\"process\": \"ride-modes\", \"max_cases\": 100, \"vary\": [{\"pointer\": "
               "\"/vehicle/body_mass\", \"range\": [1000, 2000], \"count\": 11}, {\"pointer\": "
               "\"/vehicle/wheel_mass\", \"range\": [100, 200], \"count\": 10}]}",
               "/inputs/max_cases", "110 cases, more than max_cases (100");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"range\": [1000, 2000], \"count\": 10000}, {\"pointer\": "
               "\"/vehicle/wheel_mass\", \"range\": [100, 200], \"count\": 10000}]}",
               "/inputs/max_cases", "more than max_cases (10000");
  expect_error("{\"process\": \"ride-modes\", \"design\": {\"type\": \"latin_hypercube\", "
               "\"samples\": 20001}, \"max_cases\": 20000, \"vary\": [{\"pointer\": "
               "\"/vehicle/body_mass\", \"range\": [1000, 2000]}]}",
               "/inputs/design/samples", "more than max_cases (20000");
  expect_error("{\"process\": \"ride-modes\", \"max_cases\": 100001, \"vary\": [{\"pointer\": "
               "\"/vehicle/body_mass\", \"values\": [1000]}]}",
               "/inputs/max_cases", "out of range");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/preset\", "
               "\"values\": [\"bmp1\"]}]}",
               "/inputs/vary/0/pointer", "vary the object it belongs to whole");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"values\": [1]}, {\"pointer\": \"/vehicle\", \"values\": [{}]}]}",
               "/inputs/vary/1/pointer", "overlaps vary entry 0");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"range\": [1000, 2000]}]}",
               "/inputs/vary/0/count", "required");
  expect_error("{\"process\": \"ride-modes\", \"design\": {\"type\": \"latin_hypercube\", "
               "\"samples\": 5}, \"vary\": [{\"pointer\": \"/vehicle/body_mass\", \"range\": "
               "[1000, 2000], \"count\": 4}]}",
               "/inputs/vary/0/count", "not used by latin_hypercube");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"range\": [2000, 1000], \"count\": 4}]}",
               "/inputs/vary/0/range/1", "lo < hi");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"range\": [0, 1000], \"count\": 4, \"scale\": \"log\"}]}",
               "/inputs/vary/0/range/0", "lo > 0");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"values\": [1], \"range\": [1, 2]}]}",
               "/inputs/vary/0/range", "not both");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"values\": []}]}",
               "/inputs/vary/0/values", "has 0 entries");
  expect_error("{\"process\": \"ride-modes\", \"vary\": []}", "/inputs/vary", "1 to 32");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
               "\"values\": [1000]}], \"outputs\": [\"summary\"]}",
               "/inputs/outputs/0", "JSON Pointer");
  expect_error("{\"process\": \"ride-modes\", \"base\": {\"vehicle\": {\"preset\": \"nope\"}}, "
               "\"vary\": [{\"pointer\": \"/vehicle/body_mass\", \"values\": [1000]}]}",
               "/inputs/base/vehicle/preset", "no vehicle preset");
  expect_error("{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/suspension\", "
               "\"values\": [{\"parameter_set\": \"x\"}]}]}",
               "/inputs/vary/0/values/0", "cannot name a stored parameter set");
  /* a cross-field check of the varied object names the entry */
  expect_error("{\"process\": \"ride\", \"base\": {\"road\": {\"type\": \"iso8608\", \"class\": "
               "\"C\", \"speed\": 5}}, \"vary\": [{\"pointer\": \"/road/n_min\", \"values\": "
               "[0.05, 5]}]}",
               "/inputs/vary/0/values/1", "n_max must be above n_min");
}

int main(void)
{
  test_bit_for_bit();
  test_full_factorial();
  test_one_at_a_time();
  test_latin_hypercube();
  test_spearman();
  test_failed_case_and_csv();
  test_bad_input();
  return check_summary("test_api_study");
}
