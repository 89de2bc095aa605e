/*
 * test_core_hsu_thermal.c - the gas heat exchange of MODEL.md 6.3 (gas_model thermal).
 *
 *   dT/dt = -(gamma - 1) T (dVg/dt)/Vg + (T_w - T)/tau,  pg = P0 (V0/Vg)(T/T0)
 *
 * (a) tau = 1e9 s over a quasi-static stroke: the adiabatic closed form pg Vg^gamma = P0 V0^gamma
 *     within 1e-4 at every sample;
 * (b) tau = 1e-6 s: the isothermal pg Vg = P0 V0 within 1e-4;
 * (c) energy over a steady cycle: the gas's p-V loop, -(loop integral of pg dVg) (reported as
 *     gas_hysteresis_energy), equals the heat lost to the wall, m cv (integral of (T - T_w)/tau
 *     dt) with m cv = P0 V0/(T0 (gamma - 1)), within 1e-3; and it is positive;
 * (d) the oil's mass m1 + m2 = exp(p1/beta) Vl + exp(p2/beta) Vu stays constant (1e-10);
 * (e) the 5-state analytic Jacobian against central differences;
 * (f) the polytropic default gives no hysteresis member and 4 states; a vehicle with a thermal
 *     station unit is accepted (its stations: test_core_ride_thermal.c).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hsu_internal.h"
#include "ride.h"
#include "test_core_hsu_util.h"

static void thermal(struct hsu_params *p, double tau)
{
  hsu_params_paper_test_unit(p);
  p->gas_model = HSU_GAS_THERMAL;
  p->thermal_time_constant = tau;
  p->heat_capacity_ratio = 1.4;
  p->gas_temperature = 293.15;
}

/* worst |pg Vg^k/(P0 V0^k) - 1| over the run's samples */
static double invariant(const struct hsu_params *p, const struct hsu_result *r, double k)
{
  double w = 0.0, c = p->gas_precharge_pressure * pow(p->gas_volume, k);
  for (size_t i = 0; i < r->series.n; i++) {
    double vg = p->gas_volume - p->floating_piston_area * r->series.x[i];
    w = fmax(w, fabs(r->series.pg[i] * pow(vg, k) / c - 1.0));
  }
  return w;
}

static void test_limits(void)
{
  struct hsu_params p;
  struct hsu_result r;
  /* 100 mm at 0.05 Hz: the gas volume changes by 4.7 % (Ar z), the pressure by ~7 % */
  thermal(&p, 1e9);
  if (t_run_sine(&p, 0.1, 0.05, 2, 1, 400, NULL, &r) == 0) {
    double w = invariant(&p, &r, p.heat_capacity_ratio);
    double tmax = 0.0;
    for (size_t i = 0; i < r.series.n; i++)
      tmax = fmax(tmax, r.series.gas_temperature[i]);
    CHECK(w < 1e-4, "(a) tau 1e9 s: pg Vg^1.4 constant within %.2e (T up to %.2f K)", w, tmax);
    hsu_result_free(&r);
  }
  thermal(&p, 1e-6);
  if (t_run_sine(&p, 0.1, 0.05, 2, 1, 400, NULL, &r) == 0) {
    double w = invariant(&p, &r, 1.0);
    double dt = 0.0;
    for (size_t i = 0; i < r.series.n; i++)
      dt = fmax(dt, fabs(r.series.gas_temperature[i] - 293.15));
    CHECK(w < 1e-4, "(b) tau 1e-6 s: pg Vg constant within %.2e (|T - T_w| <= %.2e K)", w, dt);
    hsu_result_free(&r);
  }
}

static void test_energy(void)
{
  struct hsu_params p;
  struct hsu_result r;
  /* tau 0.3 s at 1 Hz (the strongest hysteresis is near omega tau = 1); 8 cycles, the last
   * analysed: the temperature's start-up transient has decayed by exp(-7/0.3) */
  thermal(&p, 0.3);
  const int spc = 2000;
  if (t_run_sine(&p, 0.06, 1.0, 8, 7, spc, NULL, &r))
    return;
  const struct hsu_series *s = &r.series;
  double mcv = p.gas_precharge_pressure * p.gas_volume /
               (p.gas_temperature * (p.heat_capacity_ratio - 1.0));
  double Q = 0.0, W = 0.0;
  size_t b = s->analysed_last, a = b - (size_t)spc;
  for (size_t k = a; k < b; k++) {
    double dt = s->t[k + 1] - s->t[k];
    Q += mcv * 0.5 * ((s->gas_temperature[k] - p.gas_temperature) +
                      (s->gas_temperature[k + 1] - p.gas_temperature)) / p.thermal_time_constant *
         dt;
    W += 0.5 * (s->pg[k] + s->pg[k + 1]) * p.floating_piston_area * (s->x[k + 1] - s->x[k]);
  }
  double dU = mcv * (s->gas_temperature[b] - s->gas_temperature[a]);
  CHECK(r.summary.has_gas_hysteresis && t_rel(r.summary.gas_hysteresis_energy, W) < 1e-12,
        "(c) gas_hysteresis_energy %.6g J is the loop -(sum pg dVg) %.6g J",
        r.summary.gas_hysteresis_energy, W);
  CHECK(W > 0.0 && t_rel(W, Q) < 1e-3,
        "(c) steady cycle: p-V loop %.6g J = heat lost %.6g J (rel %.2e; dU over the cycle "
        "%.2e J)", W, Q, t_rel(W, Q), dU);
  /* (d) oil mass */
  double Ap = p.piston_area, Ar = p.rod_area, Af = p.floating_piston_area, beta = p.bulk_modulus;
  double m0 = 0.0, worst = 0.0;
  for (size_t k = 0; k < s->n; k++) {
    double Vl = p.lower_chamber_volume + (Ap - Ar) * s->z[k];
    double Vu = p.upper_chamber_volume - Ap * s->z[k] + Af * s->x[k];
    double m = exp(s->p1[k] / beta) * Vl + exp(s->p2[k] / beta) * Vu;
    if (k == 0)
      m0 = m;
    worst = fmax(worst, fabs(m / m0 - 1.0));
  }
  CHECK(worst < 1e-10, "(d) oil mass m1 + m2 constant within %.2e over 8 cycles", worst);
  hsu_result_free(&r);
}

static void test_jacobian(void)
{
  struct hsu_params p;
  thermal(&p, 0.3);
  const double z = 0.03, zd = 0.5;
  double y[5] = {0.002, 0.04, 2.1e6, 2.4e6, 320.0}, ym[5];
  hsu_unit_to_mass(&p, z, y, ym);
  ym[4] = y[4];
  double J[HSU_MAX_NSTATE][HSU_MAX_NSTATE];
  CHECK(hsu_model_jac_mass(&p, z, zd, ym, J) == 0, "(e) Jacobian at a valid state");
  const double sc[5] = {1e-3, 1e-2, 1e-4 * ym[2], 1e-4 * ym[3], 10.0};
  double worst = 0.0;
  for (int j = 0; j < 5; j++) {
    double h = 1e-5 * sc[j], yp[5], yq[5], fp[5], fq[5];
    memcpy(yp, ym, sizeof yp);
    memcpy(yq, ym, sizeof yq);
    yp[j] += h;
    yq[j] -= h;
    if (hsu_model_eval_mass(&p, z, zd, yp, fp, NULL, NULL, NULL) ||
        hsu_model_eval_mass(&p, z, zd, yq, fq, NULL, NULL, NULL)) {
      worst = INFINITY;
      continue;
    }
    for (int i = 0; i < 5; i++) {
      double rowmax = 0.0;
      for (int k = 0; k < 5; k++)
        rowmax = fmax(rowmax, fabs(J[i][k] * sc[k]));
      double fd = (fp[i] - fq[i]) / (2 * h);
      double e = fabs(fd - J[i][j]) * sc[j] / (rowmax > 0 ? rowmax : 1.0);
      if (e > 1e-6)
        printf("     entry (%d, %d): analytic %.6e, differences %.6e\n", i, j, J[i][j], fd);
      worst = fmax(worst, e);
    }
  }
  CHECK(worst < 1e-6, "(e) 5-state Jacobian vs central differences: worst scaled error %.2e",
        worst);
}

static void test_defaults(void)
{
  struct hsu_params p;
  struct hsu_result r;
  hsu_params_paper_test_unit(&p);
  CHECK(hsu_unit_nstate(&p) == 4, "(f) polytropic: 4 states");
  if (t_run_sine(&p, 0.06, 1.0, 3, 1, 200, NULL, &r) == 0) {
    CHECK(!r.summary.has_gas_hysteresis && !r.series.gas_temperature,
          "(f) polytropic: no hysteresis member, no temperature series");
    hsu_result_free(&r);
  }
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  ride_suspension_bmp1_hsu(&v.suspension);
  v.suspension.unit.gas_model = HSU_GAS_THERMAL;
  v.suspension.unit.thermal_time_constant = 1.0;
  struct sim_err err = {0};
  /* vehicle stations carry the temperature too (tests/test_core_ride_thermal.c) */
  CHECK(ride_vehicle_check(&v, &err) == 0, "(f) a thermal station unit is accepted: %s",
        err.text);
  thermal(&p, 0.0);
  CHECK(hsu_params_check(&p, &err) == -1 && strcmp(err.field, "/thermal_time_constant") == 0,
        "(f) thermal with tau 0 refused naming %s", err.field);
}

int main(void)
{
  test_limits();
  test_energy();
  test_jacobian();
  test_defaults();
  return check_summary("test_core_hsu_thermal");
}
