/*
 * test_core_ride_limit.c - ride-limit's building blocks (MODEL 4) against closed forms:
 *   - the course RMS (0.1 m samples, least-squares line removed): a cosine over whole
 *     wavelengths (the discrete closed form, and A/sqrt(2) to the sampling's 1/M), a ramp -> 0;
 *   - the base course scaled to a requested RMS: measured RMS = request within 1e-9 relative
 *     (iso8608 by Gd0, profile by a factor);
 *   - the half-round envelope: its closed form, zero outside |d| <= sqrt(2Rh + h^2), h at the
 *     top, continuous at the contact points, slope = derivative;
 *   - the pre-warped 4th-order Butterworth against |H| = 1/sqrt(1 + (f/fc)^8);
 *   - the speed search on figures with a known crossing (bisection bound, min/max speed,
 *     a bottomed-out run counted over the limit, a solver failure ending the search).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride.h"
#include "ride_limit.h"

#include "check.h"
#include "test_core_ride_road_util.h"

static double rel(double a, double b) { return fabs(a - b) / fabs(b); }

static void test_rms(void)
{
  /* A cos(2 pi x/lambda) over [0, L], L = n lambda, samples x_j = 0.1 j, j = 0..M: the cosine
   * is symmetric about L/2, x - L/2 antisymmetric, so the fitted slope is exactly 0; the sum of
   * the samples is 1 (the last sample, cos(2 pi n) = 1, beyond whole periods: sum over whole
   * periods of 100 samples is 0) and the sum of squares M/2 + 1. Hence
   *   RMS^2 = A^2 ((M/2 + 1)/(M + 1) - 1/(M + 1)^2)  ->  A^2/2. */
  const double A = 0.05, lambda = 10.0, L = 300.0;
  const double M = 3000.0;
  double xs[3001], zs[3001];
  for (int j = 0; j <= 3000; j++) {
    xs[j] = 0.1 * j;
    zs[j] = A * cos(2.0 * M_PI * xs[j] / lambda);
  }
  struct ride_road r = t_profile_road(xs, zs, 3001, 1.0);
  double rms = 0.0;
  struct sim_err e = {0};
  CHECK(ride_road_rms(&r, L, &rms, &e) == 0, "rms: %s", e.text);
  double exact = A * sqrt((M / 2.0 + 1.0) / (M + 1.0) - 1.0 / ((M + 1.0) * (M + 1.0)));
  CHECK(rel(rms, exact) < 1e-12, "cosine RMS %.17g, discrete closed form %.17g", rms, exact);
  /* against the continuous A/sqrt(2): the extra end sample makes a relative difference of
   * about 1/(2M) = 1.7e-4 */
  CHECK(rel(rms, A / sqrt(2.0)) < 1.0 / M, "cosine RMS %.9g vs A/sqrt(2) = %.9g", rms,
        A / sqrt(2.0));
  /* a ramp z = 0.3 + 0.02 x is all trend: RMS 0 to rounding (z up to 6 m, eps 2e-16) */
  for (int j = 0; j <= 3000; j++)
    zs[j] = 0.3 + 0.02 * xs[j];
  CHECK(ride_road_rms(&r, L, &rms, &e) == 0, "rms: %s", e.text);
  CHECK(rms < 1e-13, "ramp RMS after detrending %g", rms);
  /* a sine over whole wavelengths correlates with x: the line removes 12/(k L)^2 of A^2
   * (continuous form, cov(x, z) = -A/k, var(x) = L^2/12), RMS^2 = A^2 (1/2 - 3/(pi^2 n^2)) */
  for (int j = 0; j <= 3000; j++)
    zs[j] = A * sin(2.0 * M_PI * xs[j] / lambda);
  CHECK(ride_road_rms(&r, L, &rms, &e) == 0, "rms: %s", e.text);
  double n = L / lambda, sine = A * sqrt(0.5 - 3.0 / (M_PI * M_PI * n * n));
  CHECK(rel(rms, sine) < 1.0 / M, "sine RMS %.9g vs detrended closed form %.9g", rms, sine);
  CHECK(ride_road_rms(&r, 0.01, &rms, &e) != 0 && strcmp(e.field, "/course_length") == 0,
        "short course names /course_length (got %s)", e.field);
}

static void test_scale(void)
{
  struct ride_road base;
  ride_road_defaults(&base, RIDE_ROAD_ISO8608);
  base.speed = 1.0;
  base.n_min = 0.05;
  base.gd0 = 1.0; /* any: the scaling takes it out */
  double ref = 0.0;
  struct sim_err e = {0};
  CHECK(ride_road_rms(&base, 300.0, &ref, &e) == 0, "base rms: %s", e.text);
  const double sig[] = {0.0127, 0.0254, 0.0381, 0.0508, 0.0762, 0.1016};
  for (size_t j = 0; j < sizeof sig / sizeof *sig; j++) {
    struct ride_road sc;
    double gd0 = 0.0, m = 0.0;
    CHECK(ride_course_scale(&base, ref, sig[j], NULL, &sc, &gd0, &e) == 0, "scale: %s", e.text);
    CHECK(ride_road_rms(&sc, 300.0, &m, &e) == 0, "scaled rms: %s", e.text);
    CHECK(rel(m, sig[j]) < 1e-9, "iso8608 scaled RMS %.17g, requested %.17g", m, sig[j]);
    CHECK(rel(gd0, ref > 0 ? sig[j] * sig[j] / (ref * ref) : 0) < 1e-12,
          "Gd0 = Gd0_ref (sigma/sigma_ref)^2: %g", gd0);
  }
  /* a profile: a sum of two cosines and an offset */
  static double xs[601], zs[601], zb[601];
  for (int j = 0; j <= 600; j++) {
    xs[j] = 0.5 * j;
    zs[j] = 0.02 + 0.01 * cos(0.7 * xs[j]) + 0.004 * sin(2.3 * xs[j] + 0.4);
  }
  base = t_profile_road(xs, zs, 601, 1.0);
  CHECK(ride_road_rms(&base, 300.0, &ref, &e) == 0, "profile rms: %s", e.text);
  struct ride_road sc;
  double f = 0.0, m = 0.0;
  CHECK(ride_course_scale(&base, ref, 0.0508, zb, &sc, &f, &e) == 0, "scale: %s", e.text);
  CHECK(ride_road_rms(&sc, 300.0, &m, &e) == 0, "rms: %s", e.text);
  CHECK(rel(m, 0.0508) < 1e-9, "profile scaled RMS %.17g", m);
  CHECK(rel(f, 0.0508 / ref) < 1e-15 && zb[7] == zs[7] * f, "profile factor %g", f);
  struct ride_road bump;
  ride_road_defaults(&bump, RIDE_ROAD_BUMP);
  CHECK(ride_course_scale(&bump, 1.0, 0.01, NULL, &sc, &f, &e) != 0 &&
            strcmp(e.field, "/type") == 0,
        "a bump is not a course (%s)", e.field);
}

static void test_envelope(void)
{
  const double hs[] = {0.1, 0.3, 0.6};
  const double R = 0.37, x0 = 10.0;
  for (size_t j = 0; j < 3; j++) {
    double h = hs[j], c = sqrt(2.0 * R * h + h * h);
    struct ride_road r;
    ride_road_half_round(&r, h, x0, R, 2.0);
    struct ride_road_eval *e = NULL;
    struct sim_err err = {0};
    CHECK(ride_road_eval_new(&r, &e, &err) == 0, "eval: %s", err.text);
    if (!e)
      continue;
    double z, s;
    /* zero outside |d| <= c (d = x - x0 - h) */
    double out[] = {0.0, x0 - 1.0, x0 + h - c - 1e-9, x0 + h + c + 1e-9, x0 + 5.0};
    for (size_t k = 0; k < 5; k++) {
      ride_road_height(e, out[k], &z, &s);
      CHECK(z == 0.0 && s == 0.0, "h %g: zr(%g) = %g outside the envelope", h, out[k], z);
    }
    /* h at the top, zero slope */
    /* positions near x0 = 10 m carry 1.8e-15 m of rounding (d = x - x0 - h), times a slope of
     * at most c/R < 3: 1e-14 */
    ride_road_height(e, x0 + h, &z, &s);
    CHECK(fabs(z - h) < 1e-14 && fabs(s) < 1e-14, "h %g: top %.17g slope %g", h, z, s);
    /* continuous at the contact points: zr -> 0 from inside */
    ride_road_height(e, x0 + h - c + 1e-9, &z, &s);
    CHECK(fabs(z) < 1e-8, "h %g: front contact zr %g", h, z);
    CHECK(rel(s, c / R) < 1e-6, "front contact slope %g vs c/R = %g", s, c / R);
    ride_road_height(e, x0 + h + c - 1e-9, &z, &s);
    CHECK(fabs(z) < 1e-8, "h %g: rear contact zr %g", h, z);
    /* the closed form and its derivative inside */
    for (double d = -0.9 * c; d <= 0.9 * c; d += 0.3 * c) {
      double want = sqrt((h + R) * (h + R) - d * d) - R;
      ride_road_height(e, x0 + h + d, &z, &s);
      CHECK(fabs(z - want) < 1e-14, "h %g d %g: zr %.17g vs %.17g", h, d, z, want);
      double zp, zm, dx = 1e-6;
      ride_road_height(e, x0 + h + d + dx, &zp, NULL);
      ride_road_height(e, x0 + h + d - dx, &zm, NULL);
      CHECK(fabs(s - (zp - zm) / (2 * dx)) < 1e-6, "h %g d %g: slope %g vs difference %g", h, d,
            s, (zp - zm) / (2 * dx));
    }
    ride_road_eval_free(e);
  }
  /* an envelope that would start before x = 0 is refused naming x0 */
  struct ride_road r;
  ride_road_half_round(&r, 0.6, 0.1, 0.37, 2.0);
  struct sim_err err = {0};
  CHECK(ride_road_check(&r, &err) != 0 && strcmp(err.field, "/x0") == 0, "x0 check: %s",
        err.field);
}

static void test_butterworth(void)
{
  /* Analogue prototype |H| = 1/sqrt(1 + (f/fc)^8). The bilinear transform maps the analogue
   * frequency wa = 2 fs tan(pi f/fs) to f; with the cutoff pre-warped the digital gain is
   * exactly the prototype's at f_a = fc tan(pi f/fs)/tan(pi fc/fs): at fc itself f_a = fc
   * (gain 1/sqrt(2) to rounding); below fc f_a < f (10 Hz -> 9.974 Hz at 1 kHz): the
   * prototype's (f/fc)^8 = 1.52e-4 drops by 8*0.26 % and the gain rises by about 1.6e-6, so
   * 3e-6 there; above fc the warping raises f_a (60 Hz ->
   * 60.55 Hz at 1 kHz) and the gain in the steep skirt (8th power) falls by 3.6 %: a relative
   * tolerance of 5 % there. The exact warped form is checked to 1e-12 at every frequency. */
  const double fs = 1000.0, fc = 30.0;
  struct ride_filter f;
  struct sim_err e = {0};
  CHECK(ride_butterworth_lowpass(fc, fs, &f, &e) == 0, "design: %s", e.text);
  const double fr[] = {10.0, 30.0, 60.0};
  const double tol[] = {3e-6, 1e-12, 0.05}; /* relative */
  for (int j = 0; j < 3; j++) {
    double g = ride_filter_magnitude(&f, fr[j], fs);
    double proto = 1.0 / sqrt(1.0 + pow(fr[j] / fc, 8));
    double warped = 1.0 / sqrt(1.0 + pow(tan(M_PI * fr[j] / fs) / tan(M_PI * fc / fs), 8));
    CHECK(rel(g, proto) < tol[j], "gain at %g Hz %.12g vs prototype %.12g", fr[j], g, proto);
    CHECK(rel(g, warped) < 1e-12, "gain at %g Hz %.15g vs warped closed form %.15g", fr[j], g,
          warped);
  }
  CHECK(rel(ride_filter_magnitude(&f, 30.0, fs), 1.0 / sqrt(2.0)) < 1e-12, "30 Hz 1/sqrt(2)");
  /* unit DC gain in the time domain: a step settles to 1 */
  double y = 0.0;
  for (int k = 0; k < 2000; k++)
    y = ride_filter_step(&f, 1.0);
  CHECK(fabs(y - 1.0) < 1e-12, "step response settles at %g", y);
  CHECK(ride_butterworth_lowpass(fc, 50.0, &f, &e) != 0 && strcmp(e.field, "/output_rate") == 0,
        "fs below 2 fc refused");
}

/* figure v^2 (no run failures) or bottoming out above `fail_above` */
struct fig {
  int calls;
  double fail_above;
  int fail_code;
};

static int fig_eval(void *ud, double v, double *value, struct sim_err *err)
{
  struct fig *f = ud;
  f->calls++;
  if (f->fail_above > 0 && v > f->fail_above)
    return sim_err_set(err, f->fail_code, "", "failed at %g", v);
  *value = v * v;
  return 0;
}

static void test_search(void)
{
  double speeds[20];
  for (int j = 0; j < 20; j++)
    speeds[j] = j + 1.0;
  struct ride_limit_point *p = malloc(sizeof *p);
  struct fig f = {0};
  struct sim_err e = {0};
  /* v^2 = 30 at v = 5.477: listed 1..6 (6 runs), then [5, 6] halved while >= 0.05 wide:
   * widths 1, .5, .25, .125, .0625 -> 5 bisections, final width 0.03125 */
  CHECK(ride_limit_search(speeds, 20, 0.05, 30.0, fig_eval, &f, NULL, NULL, p, &e) == 0, "%s",
        e.text);
  CHECK(p->limited_by == RIDE_LIMITED_BY_FIGURE, "limited_by %d", p->limited_by);
  CHECK(p->n_runs == 11 && f.calls == 11, "runs %zu", p->n_runs);
  CHECK(p->limit_speed <= sqrt(30.0) && p->limit_speed + 0.05 > sqrt(30.0),
        "limit %g vs sqrt(30) = %g", p->limit_speed, sqrt(30.0));
  CHECK(p->runs[5].speed == 6.0 && p->runs[5].value == 36.0, "the first over the limit");
  /* max_speed: 20^2 = 400 < 1000 */
  CHECK(ride_limit_search(speeds, 20, 0.05, 1000.0, fig_eval, &f, NULL, NULL, p, &e) == 0, "%s", e.text);
  CHECK(p->limited_by == RIDE_LIMITED_BY_MAX_SPEED && p->limit_speed == 20.0 && p->n_runs == 20,
        "max_speed %d %g %zu", p->limited_by, p->limit_speed, p->n_runs);
  /* min_speed: 1 > 0.5 */
  CHECK(ride_limit_search(speeds, 20, 0.05, 0.5, fig_eval, &f, NULL, NULL, p, &e) == 0, "%s", e.text);
  CHECK(p->limited_by == RIDE_LIMITED_BY_MIN_SPEED && isnan(p->limit_speed) && p->n_runs == 1,
        "min_speed %d %g %zu", p->limited_by, p->limit_speed, p->n_runs);
  /* a run that bottoms out above 7.3 m/s counts as over the limit and is reported */
  struct fig g = {0, 7.3, SIM_E_STROKE};
  CHECK(ride_limit_search(speeds, 20, 0.05, 1000.0, fig_eval, &g, NULL, NULL, p, &e) == 0, "%s", e.text);
  CHECK(p->limited_by == RIDE_LIMITED_BY_FIGURE && p->limit_speed <= 7.3 &&
            p->limit_speed + 0.05 > 7.3 && p->runs[7].err.code == SIM_E_STROKE &&
            isnan(p->runs[7].value),
        "stroke: %d %g", p->limited_by, p->limit_speed);
  /* a solver failure ends the search with its error */
  struct fig s = {0, 3.5, SIM_E_SOLVER};
  CHECK(ride_limit_search(speeds, 20, 0.05, 1000.0, fig_eval, &s, NULL, NULL, p, &e) != 0 &&
            e.code == SIM_E_SOLVER && p->n_runs == 3,
        "solver failure: code %d, runs %zu", e.code, p->n_runs);
  /* bad speeds */
  double bad[] = {1.0, 3.0, 2.0};
  CHECK(ride_limit_search(bad, 3, 0.05, 1.0, fig_eval, &f, NULL, NULL, p, &e) != 0 &&
            strcmp(e.field, "/speeds") == 0,
        "not increasing");
  free(p);
}

/* One obstacle run of the torsion-bar BMP-1: the peak is finite, positive and grows from a
 * 0.1 m to a 0.3 m obstacle at 3 m/s; the duration follows MODEL 4.2. */
static void test_obstacle_run(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_limit_options o = {300.0, 1000.0};
  double p1 = 0, p3 = 0, sim = 0;
  struct sim_err e = {0};
  CHECK(ride_limit_obstacle_run(&v, 0.1, 10.0, 0.37, &o, 3.0, NULL, &p1, NULL, &sim, &e) == 0,
        "%s", e.text);
  CHECK(ride_limit_obstacle_run(&v, 0.3, 10.0, 0.37, &o, 3.0, NULL, &p3, NULL, &sim, &e) == 0,
        "%s", e.text);
  CHECK(p1 > 0 && isfinite(p1) && p3 > p1, "peaks %g g, %g g", p1, p3);
  int n = v.n_stations;
  double d = (10.0 + 0.1 + sqrt(2 * 0.37 * 0.1 + 0.01) + v.station_positions[0] -
              v.station_positions[n - 1]) / 3.0 + 3.0;
  CHECK(rel(ride_limit_obstacle_duration(&v, 0.1, 10.0, 0.37, 3.0), d) < 1e-15, "duration");
  printf("obstacle peaks at 3 m/s: 0.1 m %.4f g, 0.3 m %.4f g\n", p1, p3);
}

int main(void)
{
  test_rms();
  test_scale();
  test_envelope();
  test_butterworth();
  test_search();
  test_obstacle_run();
  return check_summary("test_core_ride_limit");
}
