/*
 * test_core_ride_road.c - the road on a uniform grid (ride_road_grid_*, ride_road_sample:
 * iso8608 by rotating phasors shared between the wheels, ride_road.c) against the closed form
 *
 *   zr(x) = w(x) sum_k a_k cos(w_k x + phi_k),  dzr/dt = v (w'(x) S + w(x) dS/dx)   (MODEL 3)
 *
 * evaluated in long double (64-bit mantissa: its own error is ~2000x below a double's), at the
 * six BMP-1 wheels of a 10 m/s run on a 1 kHz grid up to x = 1,000 m. The bound is the
 * round-off of the direct double form plus the phasors' drift between direct settings:
 *
 *   |zr - exact| <= eps sum_k a_k (4 w_k |x| + 3 ANCHOR + 16),  ANCHOR = 128 products,
 *
 * the first term the rounding of the argument w_k x (w_k rounded to a double, times x), which
 * any double evaluation has; the slope the same with a_k w_k (times v). The worst error
 * relative to sum_k a_k (about 1e-13) must not exceed the direct form's (ride_road_height)
 * by more than the drift allowance 3 ANCHOR eps. Also: the grid gives ride_road_inputs' bits on the other road types, any access
 * order (backwards, jumps) gives the same values, the sine road (one phasor) equals A sin(w x), and ride_road_sample and ride_road_inputs
 * after ride_road_eval_bind (any t) equal the closed form within the same bound.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

#include "check.h"
#include "test_core_ride_road_util.h"

#define ANCHOR 128 /* RIDE_ROAD_GRID_ANCHOR in ride_road.c */
#define PI_L 3.141592653589793238462643383279502884L

struct ref {
  int N;
  long double a[200], n[200], phi[200];
  double suma, sumaw; /* sum a_k, sum a_k w_k */
};

static void ref_init(struct ref *R, const struct ride_road *r)
{
  R->N = r->harmonics;
  long double dn = ((long double)r->n_max - r->n_min) / R->N;
  uint64_t st = r->seed;
  R->suma = R->sumaw = 0.0;
  for (int k = 1; k <= R->N; k++) {
    long double nk = r->n_min + (k - 0.5L) * dn;
    R->n[k - 1] = nk;
    R->phi[k - 1] = 2.0L * PI_L * (long double)(ride_splitmix64(&st) >> 11) * 0x1.0p-53L;
    R->a[k - 1] = sqrtl(2.0L * r->gd0 * powl(nk / 0.1L, -2.0L) * dn);
    R->suma += (double)R->a[k - 1];
    R->sumaw += (double)(R->a[k - 1] * 2.0L * PI_L * nk);
  }
}

/* the closed form at x (long double): height and dz/dx */
static void ref_eval(const struct ref *R, const struct ride_road *r, long double x, double *h,
                     double *s)
{
  if (x < 0.0L) {
    *h = *s = 0.0;
    return;
  }
  long double S = 0.0L, dS = 0.0L;
  for (int k = 0; k < R->N; k++) {
    long double w = 2.0L * PI_L * R->n[k], arg = w * x + R->phi[k];
    S += R->a[k] * cosl(arg);
    dS -= R->a[k] * w * sinl(arg);
  }
  long double F = r->fade_in;
  if (x < F) {
    long double c = PI_L / F, wv = 0.5L * (1.0L - cosl(c * x)), dw = 0.5L * c * sinl(c * x);
    *h = (double)(wv * S);
    *s = (double)(dw * S + wv * dS);
  } else {
    *h = (double)S;
    *s = (double)dS;
  }
}

static double bound(const struct ref *R, double x, int slope)
{
  double sum = 0.0;
  for (int k = 0; k < R->N; k++) {
    double w = (double)(2.0L * PI_L * R->n[k]), a = (double)R->a[k] * (slope ? w : 1.0);
    sum += a * (4.0 * w * fabs(x) + 3.0 * ANCHOR + 16.0);
  }
  return sum * 0x1.0p-52;
}

static void test_iso_grid(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  const int n = v.n_stations;
  struct ride_road r;
  ride_road_defaults(&r, RIDE_ROAD_ISO8608);
  r.gd0 = 256e-6;
  r.speed = 10.0;
  r.seed = 7;
  struct ref R;
  ref_init(&R, &r);
  struct ride_road_eval *e;
  struct sim_err err;
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "iso: %s", err.text);
  const double dt = 1e-3;
  struct ride_road_grid *g = ride_road_grid_new(e, v.station_positions, n, dt);
  CHECK(g != NULL, "grid");
  double worst_h = 0.0, worst_s = 0.0, worst_dh = 0.0, worst_ds = 0.0;
  long checked = 0;
  /* consecutive steps from 0 to 100 s (x to 1,000 m), the closed form every 97th and in the
   * last 400 */
  for (long j = 0; j <= 100000; j++) {
    double zr[RIDE_MAX_STATIONS], dz[RIDE_MAX_STATIONS];
    ride_road_grid_inputs(g, j, zr, dz);
    if (j % 97 != 0 && j < 100000 - 400)
      continue;
    for (int i = 0; i < n; i++) {
      long double x = r.speed * ((long double)j * dt) + (v.station_positions[i] - v.station_positions[0]);
      double h, s, hd, sd;
      ref_eval(&R, &r, x, &h, &s);
      ride_road_height(e, (double)x, &hd, &sd);
      double eh = fabs(zr[i] - h), es = fabs(dz[i] - r.speed * s);
      CHECK(eh <= bound(&R, (double)x, 0), "grid height, wheel %d at x %.3f m: %.17g vs %.17g (bound %.3g)",
            i + 1, (double)x, zr[i], h, bound(&R, (double)x, 0));
      CHECK(es <= r.speed * bound(&R, (double)x, 1), "grid slope, wheel %d at x %.3f m: %.17g vs %.17g",
            i + 1, (double)x, dz[i], r.speed * s);
      worst_h = fmax(worst_h, eh / R.suma);
      worst_s = fmax(worst_s, es / (r.speed * R.sumaw));
      worst_dh = fmax(worst_dh, fabs(hd - h) / R.suma);
      worst_ds = fmax(worst_ds, fabs(sd - s) / R.sumaw);
      checked++;
    }
  }
  printf("iso8608 grid (6 wheels, 10 m/s, 1 kHz, x to 1000 m, %ld points): worst error / sum a_k "
         "%.2e (height), %.2e (slope); direct form %.2e, %.2e\n",
         checked, worst_h, worst_s, worst_dh, worst_ds);
  /* no worse than the direct form plus the drift allowance 3 ANCHOR eps (a grid that never
   * re-set its phasors drifts to 6e-13 and 4.8e-13 here over the 100,000 products) */
  const double drift = 3.0 * ANCHOR * 0x1.0p-52;
  CHECK(worst_h <= worst_dh + drift && worst_s <= worst_ds + drift,
        "grid error %.3g %.3g of sum a_k (direct %.3g %.3g, drift allowance %.3g)", worst_h, worst_s,
        worst_dh, worst_ds, drift);
  /* any order: backwards and jumps give the direct setting's values, within the bound of the
   * consecutive ones */
  static const long js[] = {54321, 54320, 3, 99999, 100, 101, 229, 5000};
  for (size_t q = 0; q < sizeof js / sizeof *js; q++) {
    double zr[RIDE_MAX_STATIONS], dz[RIDE_MAX_STATIONS];
    ride_road_grid_inputs(g, js[q], zr, dz);
    for (int i = 0; i < n; i++) {
      long double x = r.speed * ((long double)js[q] * dt) + (v.station_positions[i] - v.station_positions[0]);
      double h, s;
      ref_eval(&R, &r, x, &h, &s);
      CHECK(fabs(zr[i] - h) <= bound(&R, (double)x, 0) && fabs(dz[i] - r.speed * s) <= r.speed * bound(&R, (double)x, 1),
            "grid out of order at j %ld wheel %d: %.17g vs %.17g", js[q], i + 1, zr[i], h);
    }
  }
  ride_road_grid_free(g);
  /* ride_road_inputs at any t after ride_road_eval_bind (the CVODE path): shared phasors made
   * by products along k, within the same bound; unbound positions fall back to Horner */
  CHECK(ride_road_eval_bind(e, v.station_positions, n) == 0, "bind");
  double worst_b = 0.0;
  for (int q = 0; q < 400; q++) {
    const double t = 0.2513 * q + 1e-3 * (q % 7);
    double zr[RIDE_MAX_STATIONS], dz[RIDE_MAX_STATIONS];
    ride_road_inputs(e, v.station_positions, n, t, zr, dz);
    for (int i = 0; i < n; i++) {
      long double x = r.speed * (long double)t + (v.station_positions[i] - v.station_positions[0]);
      double h, s;
      ref_eval(&R, &r, x, &h, &s);
      CHECK(fabs(zr[i] - h) <= bound(&R, (double)x, 0) && fabs(dz[i] - r.speed * s) <= r.speed * bound(&R, (double)x, 1),
            "bound inputs at t %g wheel %d: %.17g vs %.17g", t, i + 1, zr[i], h);
      worst_b = fmax(worst_b, fabs(zr[i] - h) / R.suma);
    }
  }
  printf("iso8608 bound ride_road_inputs (t to 100 s): worst height error / sum a_k %.2e\n", worst_b);
  CHECK(worst_b <= worst_dh + drift, "bound error %.3g (direct %.3g)", worst_b, worst_dh);
  /* the tabulated sum (ride_road_table_use, CVODE's path): the same bound at any t, heights
   * and slopes, including the fade-in and the road start, on values that come from the table
   * (its read counter counts the wheels it gave at a checked call): every 0.2 ms for 70 s
   * (the chunks are made as the wheels reach them), the closed form every 263rd call, then
   * backwards in 6.9 m jumps (chunks overwritten: the phasors, then the chunk again) */
  CHECK(ride_road_table_use(e, 1) == 0, "table on");
  double worst_th = 0.0, worst_ts = 0.0;
  long tchecked = 0, from_table = 0, on_road = 0; /* wheel evaluations */
  struct ride_road_table_stats ts0, ts1;
  ride_road_table_stats(e, &ts0);
  for (long q = 0; q < 360000; q++) {
    const double t = q < 350000 ? 2e-4 * (double)q : 6.9e-3 * (double)(360000 - q);
    double zr[RIDE_MAX_STATIONS], dz[RIDE_MAX_STATIONS];
    struct ride_road_table_stats before;
    ride_road_table_stats(e, &before);
    ride_road_inputs(e, v.station_positions, n, t, zr, dz);
    int wheels = 0;
    for (int i = 0; i < n; i++)
      wheels += r.speed * t + (v.station_positions[i] - v.station_positions[0]) >= 0.0;
    on_road += wheels;
    if (q % 263 != 0)
      continue;
    ride_road_table_stats(e, &ts1);
    from_table += ts1.reads - before.reads;
    tchecked += wheels;
    for (int i = 0; i < n; i++) {
      long double x = r.speed * (long double)t + (v.station_positions[i] - v.station_positions[0]);
      double h, s;
      ref_eval(&R, &r, x, &h, &s);
      CHECK(fabs(zr[i] - h) <= bound(&R, (double)x, 0) &&
                fabs(dz[i] - r.speed * s) <= r.speed * bound(&R, (double)x, 1),
            "tabulated inputs at t %g wheel %d: %.17g vs %.17g, %.17g vs %.17g", t, i + 1, zr[i],
            h, dz[i], r.speed * s);
      worst_th = fmax(worst_th, fabs(zr[i] - h) / R.suma);
      worst_ts = fmax(worst_ts, fabs(dz[i] - r.speed * s) / (r.speed * R.sumaw));
    }
  }
  ride_road_table_stats(e, &ts1);
  const long reads = ts1.reads - ts0.reads, chunks = ts1.chunks - ts0.chunks;
  printf("iso8608 tabulated ride_road_inputs (t to 70 s by 0.2 ms, then back): worst error / sum a_k "
         "%.2e (height), %.2e (slope); checked %ld wheel evaluations, %ld from the table; all: "
         "%ld of %ld from the table, %ld chunks made\n",
         worst_th, worst_ts, tchecked, from_table, reads, on_road, chunks);
  CHECK(worst_th <= worst_dh + drift && worst_ts <= worst_ds + drift,
        "tabulated error %.3g %.3g (direct %.3g %.3g)", worst_th, worst_ts, worst_dh, worst_ds);
  /* the table is read: 700 m of road in 5.2 m chunks, each made after 1024 phasor
   * evaluations in it (each wheel is in a chunk for ~2600 calls) */
  CHECK(from_table >= tchecked * 3 / 4 && reads >= on_road * 3 / 4 && chunks >= 135,
        "the table is not read: %ld of %ld checked evaluations, %ld of %ld in all, %ld chunks",
        from_table, tchecked, reads, on_road, chunks);
  CHECK(ride_road_table_use(e, 0) == 0, "table off");
  {
    double zr[RIDE_MAX_STATIONS], dz[RIDE_MAX_STATIONS];
    for (int q = 0; q < 2000; q++)
      ride_road_inputs(e, v.station_positions, n, 20.0 + 1e-3 * q, zr, dz);
    struct ride_road_table_stats ts2;
    ride_road_table_stats(e, &ts2);
    CHECK(ts2.reads == ts1.reads && ts2.chunks == ts1.chunks, "table off: %ld reads", ts2.reads - ts1.reads);
  }
  {
    double other[6], zr[6], dz[6], z2[6], d2[6];
    for (int i = 0; i < 6; i++)
      other[i] = v.station_positions[i] + 0.01;
    ride_road_inputs(e, other, n, 3.3, zr, dz);
    for (int i = 0; i < 6; i++)
      ride_road_height(e, 33.0 + other[i] - other[0], &z2[i], &d2[i]);
    CHECK(fabs(zr[3] - z2[3]) < 1e-15, "unbound positions: %.17g vs %.17g", zr[3], z2[3]);
  }
  /* ride_road_sample (the course RMS) along 0..1000 m by 0.1 m */
  const size_t N = 10001;
  double *z = malloc(N * sizeof *z);
  CHECK(z && ride_road_sample(e, 0.1, N, z) == 0, "sample");
  double worst = 0.0;
  for (size_t j = 0; j < N; j += 37) {
    double h, s;
    ref_eval(&R, &r, 0.1L * (long double)j, &h, &s);
    CHECK(fabs(z[j] - h) <= bound(&R, 0.1 * (double)j, 0), "sample at %zu: %.17g vs %.17g", j, z[j], h);
    worst = fmax(worst, fabs(z[j] - h) / R.suma);
  }
  printf("iso8608 sample (0.1 m to 1000 m): worst error / sum a_k %.2e\n", worst);
  free(z);
  ride_road_eval_free(e);
}

/* the other road types: the grid is ride_road_inputs at t = j dt, bit for bit */
static void test_other_grid(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_road r = t_bump_road(0.1, 2.0, 1.0, 5.0);
  struct ride_road_eval *e;
  struct sim_err err;
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "bump: %s", err.text);
  struct ride_road_grid *g = ride_road_grid_new(e, v.station_positions, v.n_stations, 1e-3);
  CHECK(g != NULL, "grid");
  for (long j = 0; j < 3000; j += 7) {
    double a[RIDE_MAX_STATIONS], b[RIDE_MAX_STATIONS], c[RIDE_MAX_STATIONS], d[RIDE_MAX_STATIONS];
    ride_road_grid_inputs(g, j, a, b);
    ride_road_inputs(e, v.station_positions, v.n_stations, (double)j * 1e-3, c, d);
    CHECK(memcmp(a, c, sizeof(double) * (size_t)v.n_stations) == 0 &&
              memcmp(b, d, sizeof(double) * (size_t)v.n_stations) == 0,
          "bump grid at j %ld", j);
  }
  ride_road_grid_free(g);
  ride_road_eval_free(e);
}

/* the sine road on the grid (one phasor) against A sin(w x) in long double */
static void test_sine_grid(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_road r = t_sine_road(0.02, 5.0, 10.0);
  struct ride_road_eval *e;
  struct sim_err err;
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "sine: %s", err.text);
  struct ride_road_grid *g = ride_road_grid_new(e, v.station_positions, v.n_stations, 1e-3);
  CHECK(g != NULL, "grid");
  const long double w = 2.0L * PI_L / 5.0L;
  double worst = 0.0;
  for (long j = 0; j <= 100000; j++) {
    double zr[RIDE_MAX_STATIONS], dz[RIDE_MAX_STATIONS];
    ride_road_grid_inputs(g, j, zr, dz);
    for (int i = 0; i < v.n_stations; i++) {
      long double x = 10.0L * ((long double)j * 1e-3L) + (v.station_positions[i] - v.station_positions[0]);
      double h = x < 0.0L ? 0.0 : (double)(0.02L * sinl(w * x));
      double s = x < 0.0L ? 0.0 : (double)(10.0L * 0.02L * w * cosl(w * x));
      double b = 0.02 * 0x1.0p-52 * (4.0 * (double)w * fabs((double)x) + 3.0 * ANCHOR + 16.0);
      if (j % 101 == 0)
        CHECK(fabs(zr[i] - h) <= b && fabs(dz[i] - s) <= 10.0 * (double)w * b,
              "sine grid at j %ld wheel %d: %.17g vs %.17g", j, i + 1, zr[i], h);
      worst = fmax(worst, fabs(zr[i] - h) / 0.02);
    }
  }
  printf("sine grid (6 wheels, x to 1000 m): worst error / A %.2e\n", worst);
  ride_road_grid_free(g);
  ride_road_eval_free(e);
}

static int no_sample(void *ud, size_t k, double t, const double *y, const double *ydot,
                     const struct ride_rhs_out *o)
{
  (void)ud, (void)k, (void)t, (void)y, (void)ydot, (void)o;
  return 0;
}

/* CVODE's runs read the table (ride_integrate_cvode turns it on, whichever way the integrator
 * was chosen), the exact discretisation's do not (its grid has its own phasors) */
static void test_cvode_table(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_road r = t_road(RIDE_ROAD_ISO8608, 10.0);
  r.gd0 = 256e-6;
  struct ride_road_eval *e;
  struct sim_err err;
  CHECK(ride_road_eval_new(&r, &e, &err) == 0 &&
            ride_road_eval_bind(e, v.station_positions, v.n_stations) == 0,
        "iso: %s", err.text);
  struct ride_model *m = malloc(sizeof *m);
  CHECK(m && ride_model_init(m, &v, e, &err) == 0, "model: %s", err.text);
  struct sim_solver_stats st;
  struct ride_road_table_stats t0, t1, t2;
  ride_road_table_stats(e, &t0);
  CHECK(ride_integrate(m, 1000.0, 3001, 0, 0.0, NULL, no_sample, NULL, &st, &err) == 0,
        "exact: %s", err.text);
  ride_road_table_stats(e, &t1);
  CHECK(t1.reads == t0.reads && t1.chunks == t0.chunks, "the exact discretisation read the table");
  CHECK(ride_integrate_cvode(m, 1000.0, 3001, 0, 0.0, NULL, no_sample, NULL, &st, &err) == 0,
        "cvode: %s", err.text);
  ride_road_table_stats(e, &t2);
  printf("CVODE over 30 m of iso8608 road: %ld right-hand sides, %ld wheel evaluations from the "
         "table, %ld chunks made\n", st.rhs_evaluations, t2.reads - t1.reads, t2.chunks - t1.chunks);
  /* 30 m + the wheel span past the road start: 5 to 7 chunks of 5.2 m */
  CHECK(t2.reads - t1.reads > 3 * st.rhs_evaluations && t2.chunks - t1.chunks >= 5,
        "CVODE did not read the table: %ld reads, %ld chunks", t2.reads - t1.reads,
        t2.chunks - t1.chunks);
  free(m);
  ride_road_eval_free(e);
}

int main(void)
{
  test_sine_grid();
  test_iso_grid();
  test_cvode_table();
  test_other_grid();
  return check_summary("test_core_ride_road");
}
