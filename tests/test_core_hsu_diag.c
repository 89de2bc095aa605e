/*
 * test_core_hsu_diag.c - the validity diagnostics of MODEL.md 6.1 on unit runs and on the
 * hsu stations of a vehicle.
 *
 * (a) a benign case (paper unit, 40 mm at 0.5 Hz) carries no warning;
 * (b) each of the five warnings is triggered by a unit built for it, and that unit meets no
 *     other condition (so the case shows the one mechanism);
 * (c) the jet velocity against q/(n_o*Cd*Ao) with q from the lower chamber's continuity
 *     equation and finite differences of the series (not the orifice law): q*s =
 *     Vl/beta*dp1/dt + (Ap - Ar)*dz/dt;
 * (d) the heating rate by hand: the trapezoid of F dz over the last cycle of the series, times
 *     f, over rho*c_oil*(V1 + V2);
 * (e) a vehicle: every hsu station's members against the series (min and max of p1, p2 over
 *     the window) and the mean dissipated power against (dF_i + W_i)*d_i' with d_i' by
 *     central differences of the deflection series; a station that cavitates is named.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ride.h"
#include "test_core_hsu_util.h"
#include "test_core_ride_road_util.h"

static int has(const struct hsu_summary *s, int code)
{
  for (int i = 0; i < s->n_warnings; i++)
    if (s->warnings[i].code == code)
      return 1;
  return 0;
}

static void codes(const struct hsu_summary *s, char *buf, size_t n)
{
  buf[0] = '\0';
  for (int i = 0; i < s->n_warnings; i++) {
    size_t l = strlen(buf);
    snprintf(buf + l, n - l, "%s%s", i ? "," : "", hsu_warning_name(s->warnings[i].code));
  }
}

/* Runs p at (A, f), 3 cycles, settle 1; expects exactly the warning `want` (-1: none). */
static void one_case(const char *name, const struct hsu_params *p, double A, double f, int want,
                     struct hsu_result *keep)
{
  struct hsu_result r;
  char c[200];
  int rc = t_run_sine(p, A, f, 3, 1, 400, NULL, &r);
  CHECK(rc == 0, "%s: run ok", name);
  if (rc)
    return;
  codes(&r.summary, c, sizeof c);
  if (want < 0)
    CHECK(r.summary.n_warnings == 0, "%s: no warning (got [%s]; pmin %.4g pmax %.4g Pa, jet %.4g "
          "m/s, gas %.3g, P %.4g W)", name, c, r.summary.diag.min_pressure,
          r.summary.diag.max_pressure, r.summary.diag.max_jet_velocity,
          r.summary.diag.min_gas_volume_fraction, r.summary.diag.mean_dissipated_power);
  else
    CHECK(r.summary.n_warnings == 1 && has(&r.summary, want),
          "%s: exactly %s (got [%s]; pmin %.4g pmax %.4g Pa, jet %.4g m/s, gas %.3g, P %.4g W)",
          name, hsu_warning_name(want), c, r.summary.diag.min_pressure,
          r.summary.diag.max_pressure, r.summary.diag.max_jet_velocity,
          r.summary.diag.min_gas_volume_fraction, r.summary.diag.mean_dissipated_power);
  CHECK(r.summary.diag.min_pressure == r.summary.min_pressure,
        "%s: diag.min_pressure is the summary's min_pressure", name);
  /* where and when: the warning's value is the series' value at its time and chamber */
  for (int i = 0; i < r.summary.n_warnings; i++) {
    const struct hsu_warning *w = &r.summary.warnings[i];
    if (w->code != HSU_W_CAVITATION && w->code != HSU_W_PRESSURE_OVER_RATING)
      continue;
    const struct hsu_series *s = &r.series;
    size_t k = s->analysed_first;
    while (k < s->analysed_last && s->t[k] != w->time)
      k++;
    double v = w->chamber == HSU_CHAMBER_LOWER ? s->p1[k] : s->p2[k];
    CHECK(s->t[k] == w->time && v == w->value,
          "%s: %s %.6g Pa at t = %.6g s in the %s chamber is the series' sample", name,
          hsu_warning_name(w->code), w->value, w->time, hsu_chamber_name(w->chamber));
  }
  if (keep)
    *keep = r;
  else
    hsu_result_free(&r);
}

int main(void)
{
  struct hsu_params paper, p;
  hsu_params_paper_test_unit(&paper);

  /* (a) benign: the paper's table row 40 mm, 0.5 Hz (pmin 1.2 MPa, pmax 2.8 MPa, 44 m/s) */
  one_case("(a) paper unit 40 mm 0.5 Hz", &paper, 0.04, 0.5, -1, NULL);

  /* (b1) cavitation: 60 mm at 0.5 Hz: the annulus chamber falls near zero gauge pressure
   * (0.12 MPa) ... 80 mm at 0.5 Hz goes to -1.3 MPa */
  one_case("(b1) cavitation: paper unit 80 mm 0.5 Hz", &paper, 0.08, 0.5, HSU_W_CAVITATION,
           NULL);
  /* (b2) over rating: the benign motion with a 45 MPa charge (every pressure above 40 MPa) */
  p = paper;
  p.gas_precharge_pressure = 45e6;
  one_case("(b2) over rating: 45 MPa charge", &p, 0.04, 0.5, HSU_W_PRESSURE_OVER_RATING, NULL);
  /* (b3) jet: a 100 times smaller orifice at a slow stroke: a drop of ~70 MPa (a jet near
   * 400 m/s against 0.3*1237 = 371 m/s) with little flow, so little power; an 90 MPa charge
   * keeps the low chamber above vapour pressure and a 300 MPa rating keeps quiet */
  p = paper;
  p.orifice_area = paper.orifice_area / 100.0;
  p.gas_precharge_pressure = 90e6;
  p.rated_pressure = 300e6;
  one_case("(b3) jet: Ao/100, 90 MPa charge, 300 MPa rating", &p, 0.01, 0.5,
           HSU_W_JET_VELOCITY, NULL);
  /* (b4) gas: an 8 mL gas volume, 95 mm stroke (Ar*z = 9.0 mL, less the oil's compression
   * at a few MPa: 7.5 % left), low charge, slow */
  p = paper;
  p.gas_volume = 8.0e-6;
  p.gas_precharge_pressure = 2e5;
  p.orifice_area = paper.orifice_area * 10.0;
  one_case("(b4) gas: V0 8 mL, 95 mm at 0.05 Hz", &p, 0.095, 0.05, HSU_W_GAS_OVERCOMPRESSION,
           NULL);
  /* (b5) heating: 20 times the orifice area at 120 mm, 4 Hz: 3 L/s at a ~1.5 MPa drop, kW of
   * power into 0.33 L of oil without a pressure, jet or gas condition */
  p = paper;
  p.orifice_area = paper.orifice_area * 20.0;
  p.gas_precharge_pressure = 4e6;
  struct hsu_result rh;
  memset(&rh, 0, sizeof rh);
  one_case("(b5) heating: 20 Ao, 4 MPa, 120 mm 4 Hz", &p, 0.12, 4.0, HSU_W_HEATING, &rh);

  /* (d) the heating rate by hand */
  if (rh.series.n) {
    const struct hsu_series *s = &rh.series;
    double E = 0.0;
    for (size_t k = s->analysed_last - 400; k < s->analysed_last; k++)
      E += 0.5 * (s->force[k] + s->force[k + 1]) * (s->z[k + 1] - s->z[k]);
    double rate = E * 4.0 / (p.oil_density * 1900.0 *
                             (p.lower_chamber_volume + p.upper_chamber_volume));
    const struct hsu_warning *w = &rh.summary.warnings[0];
    CHECK(t_rel(rh.summary.diag.mean_dissipated_power, E * 4.0) < 1e-12,
          "(d) mean_dissipated_power %.6g W = E*f = %.6g W", rh.summary.diag.mean_dissipated_power,
          E * 4.0);
    CHECK(w->code == HSU_W_HEATING && t_rel(w->value, rate) < 1e-12 && w->limit == 1.0 &&
              isnan(w->time),
          "(d) heating %.6g K/s by hand %.6g K/s, limit %g, time NaN (a mean)", w->value, rate,
          w->limit);
    hsu_result_free(&rh);
  }

  /* (c) jet velocity against continuity: paper unit 60 mm 1 Hz, 4000 samples a cycle */
  {
    struct hsu_result r;
    int rc = t_run_sine(&paper, 0.06, 1.0, 3, 1, 4000, NULL, &r);
    CHECK(rc == 0, "(c) run");
    if (!rc) {
      const struct hsu_series *s = &r.series;
      double ujmax = 0.0, wq = 0.0;
      double beta = paper.bulk_modulus, Aa = paper.piston_area - paper.rod_area;
      for (size_t k = s->analysed_first + 1; k < s->analysed_last; k++) {
        double dt = s->t[k + 1] - s->t[k - 1];
        double dp1 = (s->p1[k + 1] - s->p1[k - 1]) / dt;
        double Vl = paper.lower_chamber_volume + Aa * s->z[k];
        double sr = exp(0.5 * (s->p2[k] - s->p1[k]) / beta);
        double q = (Vl / beta * dp1 + Aa * s->velocity[k]) / sr;
        double u = fabs(q) / (paper.orifice_count * paper.discharge_coefficient *
                              paper.orifice_area);
        if (u > ujmax)
          ujmax = u;
        /* and sample by sample against the formula from the pressures */
        double uf = hsu_jet_velocity(&paper, s->p2[k] - s->p1[k]);
        if (uf > 10.0 && t_rel(u, uf) > wq)
          wq = t_rel(u, uf);
      }
      CHECK(t_rel(ujmax, r.summary.diag.max_jet_velocity) < 2e-3,
            "(c) max jet %.6g m/s from continuity vs %.6g m/s reported (rel %.2g)", ujmax,
            r.summary.diag.max_jet_velocity, t_rel(ujmax, r.summary.diag.max_jet_velocity));
      /* 2e-2: the central difference of p1 at the floating piston's ringing (2 kHz, resolved
       * by 4000 samples a second only roughly) near the turning points; the peak above is
       * at mid-stroke where p1 is smooth */
      CHECK(wq < 2e-2, "(c) sample by sample, jets above 10 m/s: worst relative difference %.3g",
            wq);
      /* the sampled maximum against 200 samples a cycle: the miss between samples */
      struct hsu_result r2;
      if (t_run_sine(&paper, 0.06, 1.0, 3, 1, 200, NULL, &r2) == 0) {
        double m = t_rel(r2.summary.diag.max_jet_velocity, r.summary.diag.max_jet_velocity);
        double mp = t_rel(r2.summary.diag.max_pressure, r.summary.diag.max_pressure);
        CHECK(m < 1e-3 && mp < 1e-3,
              "(c) 200 vs 4000 samples a cycle: max jet differs by %.2g, max pressure by %.2g "
              "(relative)", m, mp);
        hsu_result_free(&r2);
      }
      hsu_result_free(&r);
    }
  }

  /* (e) a vehicle: the hydro-gas BMP-1 on the 1 Hz sine road (benign) and with orifices 4
   * times smaller (stations that cavitate) */
  for (int variant = 0; variant < 2; variant++) {
    struct ride_vehicle v;
    struct ride_road road;
    struct ride_run_options opt = {.duration = 6.0, .output_rate = 1000.0,
                                   .analysis_start = 3.0, .series = 1};
    struct ride_result rr;
    struct sim_err err = {0};
    ride_vehicle_bmp1(&v);
    ride_suspension_bmp1_hsu(&v.suspension);
    if (variant)
      v.suspension.unit.orifice_area /= 4.0;
    road = t_sine_road(0.05, 10.0, 10.0);
    int rc = ride_run(&v, &road, &opt, NULL, &rr, &err);
    CHECK(rc == 0, "(e%d) ride run: %s", variant, err.text);
    if (rc)
      continue;
    const struct ride_series *s = &rr.series;
    size_t N = s->n, k0 = s->analysis_first;
    int nwarn = 0, ncav = 0;
    for (int i = 0; i < rr.n_stations; i++) {
      const struct ride_station_summary *st = &rr.stations[i];
      double pmin = INFINITY, pmax = -INFINITY, P = 0.0;
      for (size_t k = k0; k < N; k++) {
        pmin = fmin(pmin, fmin(s->p1[i * N + k], s->p2[i * N + k]));
        pmax = fmax(pmax, fmax(s->p1[i * N + k], s->p2[i * N + k]));
        if (k + 1 < N && k > 0) {
          double dd = (s->deflection[i * N + k + 1] - s->deflection[i * N + k - 1]) /
                      (s->t[k + 1] - s->t[k - 1]);
          P += (s->force[i * N + k] + st->static_load) * dd;
        }
      }
      P /= (double)(N - 1 - k0);
      CHECK(st->has_diag && st->diag.min_pressure == pmin && st->diag.max_pressure == pmax,
            "(e%d) station %d: pressures %.4g..%.4g MPa are the series' extremes", variant, i + 1,
            st->diag.min_pressure / 1e6, st->diag.max_pressure / 1e6);
      /* 2e-2: central differences of the 1 kHz deflection series against the solver's d' */
      CHECK(t_rel(st->diag.mean_dissipated_power, P) < 2e-2,
            "(e%d) station %d: mean power %.5g W vs %.5g W by differences", variant, i + 1,
            st->diag.mean_dissipated_power, P);
      nwarn += st->n_warnings;
      for (int j = 0; j < st->n_warnings; j++)
        ncav += st->warnings[j].code == HSU_W_CAVITATION;
    }
    if (variant == 0)
      CHECK(nwarn == 0, "(e0) hydro-gas BMP-1, 1 Hz sine road: no warning (%d)", nwarn);
    else
      CHECK(ncav > 0, "(e1) orifices / 4: %d station(s) cavitate (%d warnings)", ncav, nwarn);
    ride_result_free(&rr);
  }
  return check_summary("test_core_hsu_diag");
}
