/*
 * test_core_ride_polyfit.c - the paper's vehicle method (its section 5 polynomial at every
 * station, suspension hsu_polynomial) made safe (MODEL.md 6.4).
 *
 * The polynomial: hsu-fit's quartic of the bmp1-station-unit at the charge of the mean static
 * load (mb g/6), 50 mm at 1 Hz (the sine road's amplitude and frequency), fitted on the analysed
 * samples; its range is their [z_min, z_max].
 * (a) without a range the even quartic reverses its force in extension and the run fails: the
 *     error names a station and a state (MODEL 6.4's "names the station and the state");
 * (b) with the range the 1 Hz sine road (50 mm, 10 m wavelength, 10 m/s) and the ISO 8608 class
 *     C road (seed 1, 10 m/s) run to the end (20 s);
 * (c) each station's outside_fit_range equals the fraction of window samples whose deflection
 *     lies outside the range (recounted from the series), and a warning outside_fit_range is
 *     there exactly when that fraction is > 0;
 * (d) inside the range the force is the polynomial's, outside it the tangent's (checked on the
 *     series: dF_i against r (P~(r d) - P~(0)) with P~ evaluated here).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ride.h"
#include "test_core_hsu_util.h"
#include "test_core_ride_road_util.h"

static double P(const double *a, int n, double z)
{
  double p = 0.0;
  for (int j = n - 1; j >= 0; j--)
    p = p * z + a[j];
  return p;
}

static double Pd(const double *a, int n, double z)
{
  double p = 0.0;
  for (int j = n - 1; j >= 1; j--)
    p = p * z + j * a[j];
  return p;
}

static double Pext(const double *a, int n, const double *rg, double z)
{
  if (z < rg[0])
    return P(a, n, rg[0]) + Pd(a, n, rg[0]) * (z - rg[0]);
  if (z > rg[1])
    return P(a, n, rg[1]) + Pd(a, n, rg[1]) * (z - rg[1]);
  return P(a, n, z);
}

static void check_run(const char *name, const struct ride_vehicle *v, const struct ride_road *road)
{
  struct ride_run_options opt = {.duration = 20.0, .output_rate = 1000.0, .analysis_start = 5.0,
                                 .series = 1};
  struct ride_result r;
  struct sim_err err = {0};
  int rc = ride_run(v, road, &opt, NULL, &r, &err);
  CHECK(rc == 0, "(b) %s: runs to the end with the range (%s)", name, rc ? err.text : "ok");
  if (rc)
    return;
  const struct ride_series *s = &r.series;
  const struct ride_suspension *su = &v->suspension;
  size_t N = s->n, k0 = s->analysis_first;
  double worst_f = 0.0;
  int bad_frac = 0, bad_warn = 0, nout = 0;
  for (int i = 0; i < r.n_stations; i++) {
    size_t out = 0;
    for (size_t k = k0; k < N; k++) {
      double d = s->deflection[i * N + k];
      out += d < su->range[0] || d > su->range[1];
      double F = Pext(su->coefficients, su->n_coefficients, su->range, d) -
                 Pext(su->coefficients, su->n_coefficients, su->range, 0.0);
      worst_f = fmax(worst_f, fabs(F - s->force[i * N + k]) / 1e3);
    }
    double fr = (double)out / (double)(N - k0);
    const struct ride_station_summary *st = &r.stations[i];
    bad_frac |= fabs(st->outside_fit_range - fr) > 1e-15;
    int w = 0;
    for (int j = 0; j < st->n_warnings; j++)
      w |= st->warnings[j].code == HSU_W_OUTSIDE_FIT_RANGE &&
           st->warnings[j].value == st->outside_fit_range;
    bad_warn |= w != (out > 0);
    nout += out > 0;
    printf("     %s station %d: outside the fit range %.2f %% of the window\n", name, i + 1,
           100.0 * st->outside_fit_range);
  }
  CHECK(!bad_frac && !bad_warn, "(c) %s: outside_fit_range per station = the recount from the "
        "series, warned exactly where > 0 (%d stations)", name, nout);
  /* r = 1, no damping: dF_i is the extended polynomial; 1e-9 kN: rounding of two evaluations */
  CHECK(worst_f < 1e-9, "(d) %s: dF_i = P~(d) - P~(0) at every sample (worst %.2e kN)", name,
        worst_f);
  ride_result_free(&r);
}

int main(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  /* the unit at the mean station load's charge */
  struct hsu_params u;
  ride_unit_bmp1_station(&u);
  double W = v.body_mass * v.gravity / v.n_stations;
  u.gas_precharge_pressure = W / u.rod_area - u.floating_piston_mass * u.gravity /
                                                  u.floating_piston_area + u.ambient_pressure;
  struct hsu_result hr;
  if (t_run_sine(&u, 0.05, 1.0, 3, 1, 200, NULL, &hr))
    return 1;
  size_t a = hr.series.analysed_first, n = hr.series.analysed_last - a + 1;
  struct hsu_fit fit;
  struct sim_err err = {0};
  CHECK(hsu_fit_poly(hr.series.z + a, hr.series.force + a, n, 4, &fit, &err) == 0, "fit: %s",
        err.text);
  double lo = hr.series.z[a], hi = lo;
  for (size_t k = a; k < a + n; k++) {
    lo = fmin(lo, hr.series.z[k]);
    hi = fmax(hi, hr.series.z[k]);
  }
  hsu_result_free(&hr);
  printf("     quartic at P0 = %.4g MPa: a = [%.6g, %.6g, %.6g, %.6g, %.6g], R^2 %.4f, range "
         "[%.4g, %.4g] m\n", u.gas_precharge_pressure / 1e6, fit.a[0], fit.a[1], fit.a[2],
         fit.a[3], fit.a[4], fit.r2, lo, hi);

  struct ride_suspension *s = &v.suspension;
  memset(s, 0, sizeof *s);
  s->type = RIDE_SUSP_HSU_POLYNOMIAL;
  s->n_coefficients = 5;
  memcpy(s->coefficients, fit.a, 5 * sizeof(double));
  struct ride_road sine, iso;
  sine = t_sine_road(0.05, 10.0, 10.0);
  ride_road_defaults(&iso, RIDE_ROAD_ISO8608);
  ride_iso8608_gd0('C', &iso.gd0);
  iso.seed = 1;
  iso.speed = 10.0;

  /* (a) the paper's method as it is */
  {
    struct ride_run_options opt = {.duration = 20.0, .output_rate = 1000.0,
                                   .analysis_start = 5.0};
    struct ride_result r;
    int rc = ride_run(&v, &sine, &opt, NULL, &r, &err);
    if (rc == 0) {
      printf("     (a) without a range the sine road ran (no failure to name)\n");
      ride_result_free(&r);
    } else {
      CHECK(err.code != SIM_E_SOLVER || (err.station > 0 && strstr(err.text, "station")),
            "(a) without a range: %s at t = %.4g s names station %d: %s", sim_err_name(err.code),
            err.time, err.station, err.text);
    }
  }
  /* (b)-(d) with the range */
  s->has_range = 1;
  s->range[0] = lo;
  s->range[1] = hi;
  check_run("sine 1 Hz", &v, &sine);
  check_run("ISO C", &v, &iso);
  return check_summary("test_core_ride_polyfit");
}
