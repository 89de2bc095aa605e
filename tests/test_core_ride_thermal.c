/*
 * test_core_ride_thermal.c - hsu vehicle stations with the thermal gas of MODEL.md 6.3:
 *
 *   dT/dt = -(gamma - 1) T (dVg/dt)/Vg + (T_w - T)/tau,  pg = P0 (V0/Vg)(T/T0)
 *
 * with T a fifth state of every station (ride_impl.h's layout, nu = 5).
 * (a) layout: neq = 2*ndof + 5*n, the static state carries T0 at every station, and on a flat
 *     road nothing moves (|dev| < 1e-9, T within 1e-9 K of T0);
 * (b) the analytic Jacobian of the whole vehicle (mechanical, unit and temperature rows and
 *     columns) against central differences of the right-hand side at a perturbed state;
 * (c) the block (Schur complement) solver with 5-state blocks against LAPACK's dense LU;
 * (d) tau = 1e9 s equals the polytropic vehicle with n = gamma (adiabatic), tau = 1e-6 s the
 *     one with n = 1 (isothermal), every summary and station number on a 2 Hz sine road.
 *     The model gap is far below the solver's: T - T_adiabatic ~ (t/tau) T ~ 1e-8 relative
 *     over 5 s, T - T_w ~ tau (gamma - 1) T Af v/Vg ~ 1e-6 K. The two runs integrate the same
 *     trajectory with different step sequences, each within MODEL 5's 1e-3*|x| + 1e-6*s of
 *     the converged answer; measured they agree to ~1e-6 (printed), and the test asks
 *     1e-4*|x| + 1e-6*s: 10x tighter than the contract allows two runs to differ, 100x above
 *     what rtol 1e-8 gives, so that a wrong factor in the energy equation (percent) fails;
 * (e) the oil mass of every station, exp(G(p1)) Vl + exp(G(p2)) Vu, stays constant over a
 *     rough-road run within the pressure form's tolerance drift (bound below), for the thermal
 *     and the polytropic vehicle alike;
 * (f) ride results report per station gas_hysteresis_energy and the gas temperature's
 *     extremes; the energy balance over the window: the gas's absorbed work equals the heat
 *     lost to the wall, m cv (integral of (T - T_w)/tau dt), plus m cv (T_end - T_start),
 *     m cv = P0 V0/(T0 (gamma - 1)), within 1e-3 (both are trapezoids of the same 1 kHz
 *     samples; their difference is the quadrature error, (dt f)^2 ~ 1e-5 at 2 Hz).
 */
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

#include "check.h"
#include "test_core_ride_road_util.h"
#include "test_core_ride_util.h"

#define NMAX 128

static void thermal_vehicle(struct ride_vehicle *v, double tau)
{
  ride_vehicle_bmp1(v);
  ride_suspension_bmp1_hsu(&v->suspension);
  v->suspension.unit.gas_model = HSU_GAS_THERMAL;
  v->suspension.unit.thermal_time_constant = tau;
  v->suspension.unit.heat_capacity_ratio = 1.4;
  v->suspension.unit.gas_temperature = 293.15;
}

struct still {
  const struct ride_model *m;
  double y0[NMAX];
  double worst, worst_T;
};

static int still_cb(void *ud, size_t k, double t, const double *y, const double *yd,
                    const struct ride_rhs_out *o)
{
  struct still *s = ud;
  for (int j = 0; j < s->m->neq; j++) {
    double dev = fabs(y[j] - s->y0[j]);
    if (j >= 2 * s->m->ndof && (j - 2 * s->m->ndof) % s->m->nu == 4)
      s->worst_T = fmax(s->worst_T, dev);
    else if (j >= 2 * s->m->ndof && (j - 2 * s->m->ndof) % s->m->nu >= 2)
      s->worst = fmax(s->worst, dev / s->y0[j]); /* pressures relative */
    else
      s->worst = fmax(s->worst, dev);
  }
  return 0;
}

static void test_layout_flat(void)
{
  struct ride_vehicle v;
  thermal_vehicle(&v, 1.0);
  struct ride_road flat;
  ride_road_defaults(&flat, RIDE_ROAD_FLAT);
  flat.speed = 10.0;
  struct ride_road_eval *re;
  struct sim_err err;
  struct ride_model m;
  CHECK(ride_road_eval_new(&flat, &re, &err) == 0, "flat road");
  CHECK(ride_model_init(&m, &v, re, &err) == 0, "(a) thermal vehicle accepted: %s", err.text);
  CHECK(m.nu == 5 && m.neq == 2 * m.ndof + 5 * m.n, "(a) neq %d with nu %d", m.neq, m.nu);
  struct still s = {.m = &m};
  ride_model_initial(&m, s.y0);
  for (int i = 0; i < m.n; i++)
    CHECK(s.y0[ride_unit_offset(&m, i) + 4] == 293.15, "(a) station %d starts at T0", i + 1);
  struct sim_solver_stats st;
  CHECK(ride_integrate(&m, 1000.0, 3001, 0, 0.0, NULL, still_cb, &s, &st, &err) == 0,
        "(a) flat run: %s", err.text);
  printf("(a) flat road, thermal stations: max dev %.2e, |T - T0| %.2e K (%ld steps)\n",
         s.worst, s.worst_T, st.steps);
  CHECK(s.worst < 1e-9 && s.worst_T < 1e-9, "(a) thermal vehicle not motionless");
  ride_road_eval_free(re);
}

/* a state away from the static one: body and wheels moving, flow through every orifice,
 * gas warmer than the wall */
static void perturbed_state(const struct ride_model *m, double *y)
{
  uint64_t st = 7;
  t_perturbed_state(m, &st, y);
  for (int i = 0; i < m->n; i++) {
    double *u = y + ride_unit_offset(m, i);
    u[0] = 0.004 * (i - 2.5);
    u[1] = 0.05 + 0.01 * i;
    u[3] += 2e5 * (i % 2 ? 1 : -1);
    u[4] = 300.0 + 3.0 * i;
  }
}

static void test_jacobian(void)
{
  struct ride_vehicle v;
  thermal_vehicle(&v, 0.5);
  struct ride_road sine = t_sine_road(0.02, 5.0, 10.0);
  struct ride_road_eval *re;
  struct sim_err err;
  struct ride_model m;
  CHECK(ride_road_eval_new(&sine, &re, &err) == 0, "sine road");
  CHECK(ride_model_init(&m, &v, re, &err) == 0, "(b) model: %s", err.text);
  const int n = m.neq;
  double y[NMAX], yp[NMAX], yq[NMAX], fp[NMAX], fq[NMAX], sc[NMAX];
  perturbed_state(&m, y);
  double *J = calloc((size_t)n * n, sizeof *J);
  const double t = 1.3;
  ride_model_jac(&m, t, y, J, n);
  /* step scales: 1e-3 m (rad) and m/s for the vehicle, the unit's own sizes */
  for (int j = 0; j < n; j++) {
    sc[j] = 1e-3;
    if (j >= 2 * m.ndof) {
      int k = (j - 2 * m.ndof) % m.nu;
      sc[j] = k == 0 ? 1e-3 : k == 1 ? 1e-2 : k == 4 ? 10.0 : 1e-4 * fabs(y[j]);
    }
  }
  double worst = 0.0;
  int wi = 0, wj = 0, t_cols = 0;
  for (int j = 0; j < n; j++) {
    double h = 1e-5 * sc[j];
    memcpy(yp, y, sizeof(double) * n);
    memcpy(yq, y, sizeof(double) * n);
    yp[j] += h;
    yq[j] -= h;
    CHECK(ride_model_rhs(&m, t, yp, fp, NULL) == 0 && ride_model_rhs(&m, t, yq, fq, NULL) == 0,
          "(b) RHS at the perturbed state");
    if (j >= 2 * m.ndof && (j - 2 * m.ndof) % m.nu == 4)
      t_cols++;
    for (int i = 0; i < n; i++) {
      double rowmax = 0.0;
      for (int k = 0; k < n; k++)
        rowmax = fmax(rowmax, fabs(J[(size_t)k * n + i] * sc[k]));
      double fd = (fp[i] - fq[i]) / (2 * h);
      double e = fabs(fd - J[(size_t)j * n + i]) * sc[j] / (rowmax > 0 ? rowmax : 1.0);
      if (e > worst) {
        worst = e;
        wi = i;
        wj = j;
      }
    }
  }
  printf("(b) thermal vehicle Jacobian (%d x %d, %d temperature columns) vs central "
         "differences: worst scaled error %.2e at (%d, %d)\n", n, n, t_cols, worst, wi, wj);
  CHECK(t_cols == m.n && worst < 1e-6, "(b) analytic Jacobian: worst scaled error %.2e", worst);
  /* the temperature couples where MODEL 6.3 says: dv/dt and dT/dt, nothing else */
  for (int i = 0; i < m.n; i++) {
    int u = ride_unit_offset(&m, i);
    CHECK(J[(size_t)(u + 4) * n + u + 1] < 0.0 && J[(size_t)(u + 4) * n + u + 4] < 0.0,
          "(b) station %d: dT couples into dv/dt and dT/dt", i + 1);
  }
  /* (c) the block solver on I - gamma J */
  uint64_t st = 11;
  double scale;
  int setup_ok;
  double dmax = t_block_vs_dgesv(&m, J, 1e-3, &st, &scale, &setup_ok);
  CHECK(setup_ok, "(c) block setup");
  printf("(c) block solver, 5-state blocks, vs dgesv: max |diff| %.2e of %.2e\n", dmax, scale);
  CHECK(dmax < 1e-10 * scale, "(c) block solver differs from dgesv: %g", dmax);
  free(J);
  ride_road_eval_free(re);
}

/* every summary and station number of two results: worst |a - b|/(|b| + 1e-2 s) with s
 * the member's largest magnitude across the stations (MODEL 5's form, 1e-6/1e-4 = 1e-2) */
static double result_diff(const struct ride_result *a, const struct ride_result *b,
                          const char **where)
{
  const double *sa = &a->summary.body_displacement_rms, *sb = &b->summary.body_displacement_rms;
  static const char *const names[14] = {
      "body_displacement_rms", "body_displacement_peak", "body_acceleration_rms",
      "body_acceleration_peak", "pitch_angle_rms", "pitch_angle_peak",
      "pitch_acceleration_rms", "pitch_acceleration_peak", "seat_acceleration_rms",
      "seat_acceleration_peak", "seat_acceleration_wk_rms", "seat_vdv",
      "seat_absorbed_power", "pitch_acceleration_we_rms"};
  double worst = 0.0;
  *where = "none";
  for (int j = 0; j < 14; j++) {
    double e = fabs(sa[j] - sb[j]) / fabs(sb[j]);
    if (e > worst) {
      worst = e;
      *where = names[j];
    }
  }
#define ST(f, nm)                                                                           \
  do {                                                                                     \
    double s_ = 0.0;                                                                       \
    for (int i = 0; i < b->n_stations; i++)                                                \
      s_ = fmax(s_, fabs(b->stations[i].f));                                               \
    for (int i = 0; i < b->n_stations; i++) {                                              \
      double e_ = fabs(a->stations[i].f - b->stations[i].f) /                              \
                  (fabs(b->stations[i].f) + 1e-2 * s_);                                    \
      if (e_ > worst) {                                                                    \
        worst = e_;                                                                        \
        *where = nm;                                                                       \
      }                                                                                    \
    }                                                                                      \
  } while (0)
  ST(deflection_min, "deflection_min");
  ST(deflection_max, "deflection_max");
  ST(track_force_min, "track_force_min");
  ST(deflection_velocity_rms, "deflection_velocity_rms");
  ST(diag.max_pressure, "max_pressure");
  ST(diag.min_pressure, "min_pressure");
  ST(diag.max_jet_velocity, "max_jet_velocity");
  ST(diag.min_gas_volume_fraction, "min_gas_volume_fraction");
  ST(diag.mean_dissipated_power, "mean_dissipated_power");
#undef ST
  return worst;
}

static void test_limits(void)
{
  struct ride_road sine = t_sine_road(0.02, 5.0, 10.0);
  struct ride_run_options o = {.duration = 5.0, .output_rate = 1000.0, .analysis_start = 1.0};
  static const double taus[2] = {1e9, 1e-6}, ns[2] = {1.4, 1.0};
  static const char *const what[2] = {"adiabatic", "isothermal"};
  for (int c = 0; c < 2; c++) {
    struct ride_vehicle vt, vp;
    thermal_vehicle(&vt, taus[c]);
    ride_vehicle_bmp1(&vp);
    ride_suspension_bmp1_hsu(&vp.suspension);
    vp.suspension.unit.polytropic_index = ns[c];
    struct ride_result rt, rp;
    struct sim_err err;
    int ok = ride_run(&vt, &sine, &o, NULL, &rt, &err) == 0;
    CHECK(ok, "(d) thermal tau %g: %s", taus[c], err.text);
    int okp = ride_run(&vp, &sine, &o, NULL, &rp, &err) == 0;
    CHECK(okp, "(d) polytropic n %g: %s", ns[c], err.text);
    if (!ok || !okp)
      continue;
    const char *where;
    double d = result_diff(&rt, &rp, &where);
    printf("(d) tau = %g s vs polytropic n = %g (%s): worst relative difference %.2e (%s); "
           "seat Wk %.6f vs %.6f m/s^2; steps %ld vs %ld; T in [%.4f, %.4f] K\n", taus[c],
           ns[c], what[c], d, where, rt.summary.seat_acceleration_wk_rms,
           rp.summary.seat_acceleration_wk_rms, rt.solver.steps, rp.solver.steps,
           rt.stations[0].gas_temperature_min, rt.stations[0].gas_temperature_max);
    CHECK(d < 1e-4, "(d) %s limit: worst %.2e at %s", what[c], d, where);
    /* the isothermal gas stays at the wall; the adiabatic one heats and cools */
    if (c == 1)
      CHECK(rt.stations[0].gas_temperature_max - rt.stations[0].gas_temperature_min < 1e-3,
            "(d) isothermal: T range %.2e K", rt.stations[0].gas_temperature_max -
                                                  rt.stations[0].gas_temperature_min);
    else
      CHECK(rt.stations[0].gas_temperature_max - rt.stations[0].gas_temperature_min > 1.0,
            "(d) adiabatic: T range %.3f K", rt.stations[0].gas_temperature_max -
                                                rt.stations[0].gas_temperature_min);
    ride_result_free(&rt);
    ride_result_free(&rp);
  }
}

struct mass_acc {
  const struct ride_model *m;
  double m0[RIDE_MAX_STATIONS], worst;
};

static int mass_cb(void *ud, size_t k, double t, const double *y, const double *yd,
                   const struct ride_rhs_out *o)
{
  struct mass_acc *a = ud;
  const struct ride_model *m = a->m;
  for (int i = 0; i < m->n; i++) {
    const struct hsu_params *p = &m->unit[i];
    const double *u = y + ride_unit_offset(m, i);
    double vol[3], G1, G2;
    hsu_unit_volumes(p, m->r[i] * o->d[i], u, vol);
    G1 = u[2] / p->bulk_modulus; /* entrained_air 0: G = p/beta */
    G2 = u[3] / p->bulk_modulus;
    double mass = exp(G1) * vol[1] + exp(G2) * vol[0];
    if (k == 0)
      a->m0[i] = mass;
    a->worst = fmax(a->worst, fabs(mass / a->m0[i] - 1.0));
  }
  return 0;
}

static void test_mass(void)
{
  struct ride_road iso;
  ride_road_defaults(&iso, RIDE_ROAD_ISO8608);
  ride_iso8608_gd0('C', &iso.gd0);
  iso.speed = 10.0;
  struct ride_road_eval *re;
  struct sim_err err;
  CHECK(ride_road_eval_new(&iso, &re, &err) == 0, "iso road");
  for (int c = 0; c < 2; c++) {
    struct ride_vehicle v;
    if (c == 0) {
      thermal_vehicle(&v, 0.5);
    } else {
      ride_vehicle_bmp1(&v);
      ride_suspension_bmp1_hsu(&v.suspension);
    }
    struct ride_model m;
    CHECK(ride_model_init(&m, &v, re, &err) == 0, "(e) model: %s", err.text);
    struct mass_acc a = {.m = &m};
    struct sim_solver_stats st;
    CHECK(ride_integrate(&m, 1000.0, 5001, 0, 0.0, NULL, mass_cb, &a, &st, &err) == 0,
          "(e) run: %s", err.text);
    /* The pressure form keeps the mass only to its tolerance: each step's local error in p
     * (rtol 1e-8 of ~1e7 Pa plus 1e-7 P0) changes exp(p/beta) V by ~1e-1 Pa/1.3e9 Pa ~ 1e-10
     * of the mass; over 5 s (~1.5e4 steps, errors of either sign) the drift measured is about
     * 1e-10; the bound 1e-8 is 100x that and far below what a missing s factor (MODEL 1.2's
     * fix: dp/beta ~ 1e-3 per stroke) would do. */
    printf("(e) %s vehicle, 5 s of ISO class C at 10 m/s: oil mass drift %.2e (%ld steps)\n",
           c == 0 ? "thermal" : "polytropic", a.worst, st.steps);
    CHECK(a.worst < 1e-8, "(e) oil mass conserved: %.2e", a.worst);
  }
  ride_road_eval_free(re);
}

static void test_energy(void)
{
  struct ride_vehicle v;
  const double tau = 0.3;
  thermal_vehicle(&v, tau);
  struct ride_road sine = t_sine_road(0.03, 5.0, 10.0);
  struct ride_run_options o = {.duration = 6.0, .output_rate = 1000.0, .analysis_start = 2.0,
                               .series = 1};
  struct ride_result r;
  struct sim_err err;
  if (ride_run(&v, &sine, &o, NULL, &r, &err)) {
    CHECK(0, "(f) run: %s", err.text);
    return;
  }
  const struct ride_series *s = &r.series;
  CHECK(s->gas_temperature != NULL, "(f) gas temperature series");
  double W[RIDE_MAX_STATIONS];
  ride_static_loads(&v, W, NULL, &err);
  double worst = 0.0;
  for (int i = 0; i < r.n_stations && s->gas_temperature; i++) {
    const struct ride_station_summary *st = &r.stations[i];
    const struct hsu_params *p = &v.suspension.unit;
    double P0 = st->charge_pressure;
    double mcv = P0 * p->gas_volume / (p->gas_temperature * (p->heat_capacity_ratio - 1.0));
    const double *T = s->gas_temperature + (size_t)i * s->n;
    double Q = 0.0, tmin = INFINITY, tmax = -INFINITY;
    size_t k0 = s->analysis_first;
    for (size_t k = k0; k < s->n; k++) {
      if (k > k0)
        Q += 0.5 * ((T[k] - p->gas_temperature) + (T[k - 1] - p->gas_temperature)) / tau /
             o.output_rate;
      tmin = fmin(tmin, T[k]);
      tmax = fmax(tmax, T[k]);
    }
    Q *= mcv;
    double dU = mcv * (T[s->n - 1] - T[k0]);
    double e = fabs(st->gas_hysteresis_energy - (Q + dU)) / fabs(Q);
    worst = fmax(worst, e);
    if (i == 0 || i == 5)
      printf("(f) station %d: gas work %.4f J = heat lost %.4f J + dU %.4f J (rel %.2e); "
             "T %.3f..%.3f K\n", i + 1, st->gas_hysteresis_energy, Q, dU, e,
             st->gas_temperature_min, st->gas_temperature_max);
    CHECK(st->has_gas_thermal && st->gas_temperature_min == tmin &&
              st->gas_temperature_max == tmax && st->gas_hysteresis_energy > 0.0,
          "(f) station %d reports its gas members", i + 1);
  }
  CHECK(worst < 1e-3, "(f) energy balance over the window: worst %.2e", worst);
  ride_result_free(&r);
}

int main(void)
{
  test_layout_flat();
  test_jacobian();
  test_limits();
  test_mass();
  test_energy();
  return check_summary("test_core_ride_thermal");
}
