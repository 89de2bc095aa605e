/*
 * test_core_hsu_valves.c - the damper valves of MODEL.md 6.2 in the unit model.
 *
 * (a) a valve with cracking pressure 0 and a huge gradient in each direction is an extra
 *     orifice of area max_area: the unit equals one whose orifice area is Ao + max_area/n_o
 *     (same Cd), every metric within 1e-6;
 * (b) the quasi-steady force-velocity law at 0.05 Hz against the closed form of orifice plus
 *     valve: dp from n_o Cd Ao g(dp) + Cd_v A_v(dp) g(dp) = (Ap - Ar) dz/dt (bisection, the
 *     flow the incompressible annulus needs), F = (pg(Ar z/Af) + mf g/Af) Ar + (Ap - Ar) dp
 *     + Cv dz/dt + mp d2z/dt2;
 * (c) each valve acts only in its own direction: the right-hand side of a unit with one valve
 *     equals the plain unit's bit for bit for every drop in the other direction and below
 *     cracking, and differs above it; in a run, a compression valve lowers the compression
 *     forces and leaves the rebound branch as it was (and vice versa);
 * (d) the analytic Jacobians (pressure and mass form) with valves against central differences,
 *     at drops on the valve's ramp (0 < u < 1) and fully open, both directions;
 * (e) parameter checks name the valve field;
 * (g) in a vehicle: the hydro-gas BMP-1 whose station units carry the extra-orifice valves of
 *     (a) equals the one with the larger orifice area (metrics within 1e-6);
 * (f) calibration frees a valve field by its name ("valves/rebound/cracking_pressure"): from a
 *     start 30 % off it recovers the value a noise-free record was made with; a start outside
 *     its bounds is an error naming it by JSON Pointer, "/free/valves~1rebound~1cracking_pressure"
 *     (RFC 6901: the name's '/' escaped as ~1; sim_ptr_append, also checked on its own).
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "hsu_calib.h"
#include "ride.h"
#include "test_core_hsu_util.h"
#include "test_core_ride_road_util.h"



static void set_valve(struct hsu_params *p, int dir, double pc, double kv, double amax, double cd)
{
  p->valves[dir].present = 1;
  p->valves[dir].cracking_pressure = pc;
  p->valves[dir].gradient = kv;
  p->valves[dir].max_area = amax;
  p->valves[dir].discharge_coefficient = cd;
}

/* the metrics of a summary as an array (MODEL 1.7 and 6.1) */
static int metrics(const struct hsu_summary *s, double m[16])
{
  const double v[] = {s->compression_force_max,       s->rebound_force_min,
                      s->mid_stroke_force_compression, s->mid_stroke_force_rebound,
                      s->spring_force_mid,             s->damping_force_mid,
                      s->dissipated_energy_per_cycle,  s->equivalent_damping,
                      s->equivalent_stiffness,         s->min_pressure,
                      s->diag.max_pressure,            s->diag.max_jet_velocity,
                      s->diag.min_gas_volume_fraction, s->diag.mean_dissipated_power};
  int n = (int)(sizeof v / sizeof v[0]);
  memcpy(m, v, sizeof v);
  return n;
}

static void test_extra_orifice(const struct hsu_params *p0)
{
  /* Amax = 1.5 orifices' worth; kv = 1 m^2/Pa: fully open 1.5e-6 Pa above a drop of 0 */
  const double amax = 3.0e-6;
  struct hsu_params pv = *p0, pa = *p0;
  set_valve(&pv, HSU_VALVE_COMPRESSION, 0.0, 1.0, amax, p0->discharge_coefficient);
  set_valve(&pv, HSU_VALVE_REBOUND, 0.0, 1.0, amax, p0->discharge_coefficient);
  pa.orifice_area = p0->orifice_area + amax / p0->orifice_count;
  const double cases[3][2] = {{0.06, 1.0}, {0.12, 2.0}, {0.04, 0.5}};
  /* Both solved to convergence (rtol 1e-10, absolute tolerances 1e-4 of the defaults, which
   * MODEL 5 made 100x tighter: the same absolute values as the 1e-6 of the former defaults
   * this was written with; 1e-6 of the new ones is more than CVODE's arithmetic allows): the
   * two right-hand sides agree to rounding, but at the former default rtol 1e-4 rounding-level
   * differences steer the step control differently and the metrics differ by the solver's
   * error (measured 1.6e-4 at 40 mm, 0.5 Hz), which is not what this compares. */
  struct sim_control tight = {.rtol = 1e-10, .atol_scale = 1e-4};
  for (int c = 0; c < 3; c++) {
    struct hsu_result rv, ra;
    if (t_run_sine(&pv, cases[c][0], cases[c][1], 3, 1, 200, &tight, &rv))
      continue;
    if (t_run_sine(&pa, cases[c][0], cases[c][1], 3, 1, 200, &tight, &ra)) {
      hsu_result_free(&rv);
      continue;
    }
    double mv[16], ma[16], worst = 0.0;
    int n = metrics(&rv.summary, mv);
    metrics(&ra.summary, ma);
    /* a difference metric (spring force, stiffness) against the forces it is made of */
    double fscale = fmax(fabs(ma[0]), fabs(ma[1]));
    for (int i = 0; i < n; i++) {
      double s = fabs(ma[i]);
      if (i == 4 || i == 8)
        s = fmax(s, i == 4 ? fscale : fscale / cases[c][0]);
      worst = fmax(worst, fabs(mv[i] - ma[i]) / s);
    }
    CHECK(worst < 1e-6, "(a) %g m %g Hz: valves with pc 0, kv 1 m^2/Pa, max_area %.2g m^2 = "
          "orifice area Ao + %.2g m^2: worst metric difference %.2e", cases[c][0], cases[c][1],
          amax, amax / p0->orifice_count, worst);
    hsu_result_free(&rv);
    hsu_result_free(&ra);
  }
}

/* The closed form of 6.2: total flow of orifices plus valves at drop dp (m^3/s). */
static double flow(const struct hsu_params *p, double dp)
{
  double g = sqrt(2.0 / p->oil_density) * dp /
             pow(dp * dp + p->transition_pressure * p->transition_pressure, 0.25);
  double q = p->orifice_count * p->discharge_coefficient * p->orifice_area * g;
  for (int v = 0; v < 2; v++) {
    const struct hsu_valve *va = &p->valves[v];
    if (!va->present)
      continue;
    double u = va->gradient * ((v ? -dp : dp) - va->cracking_pressure) / va->max_area;
    double S = u <= 0.0 ? 0.0 : u >= 1.0 ? 1.0 : 3.0 * u * u - 2.0 * u * u * u;
    q += va->discharge_coefficient * va->max_area * S * g;
  }
  return q;
}

/* Worst |F - F_closed| over samples with |dz/dt| > 0.3 of its peak, relative to the peak
 * damping force, and the rebound/compression peak forces. */
static double quasi_steady(const struct hsu_params *p, double A, double f, double *fc,
                           double *fr)
{
  struct hsu_result r;
  if (t_run_sine(p, A, f, 2, 1, 400, NULL, &r))
    return INFINITY;
  const struct hsu_series *s = &r.series;
  double Ap = p->piston_area, Ar = p->rod_area, Af = p->floating_piston_area;
  double vmax = A * 2.0 * M_PI * f, worst = 0.0, dmax = 0.0;
  for (size_t k = s->analysed_first; k <= s->analysed_last; k++) {
    double zd = s->velocity[k];
    double dp = t_drop_for_flow(flow, p, (Ap - Ar) * zd, -1e9, 1e9);
    dmax = fmax(dmax, fabs((Ap - Ar) * dp));
  }
  for (size_t k = s->analysed_first; k <= s->analysed_last; k++) {
    double z = s->z[k], zd = s->velocity[k];
    double zdd = -(2.0 * M_PI * f) * (2.0 * M_PI * f) * z;
    if (fabs(zd) < 0.3 * vmax)
      continue;
    double dp = t_drop_for_flow(flow, p, (Ap - Ar) * zd, -1e9, 1e9);
    double x = Ar * z / Af;
    double pg = p->gas_precharge_pressure *
                pow(p->gas_volume / (p->gas_volume - Af * x), p->polytropic_index);
    double F = (pg + p->floating_piston_mass * p->gravity / Af) * Ar + (Ap - Ar) * dp +
               p->piston_friction * zd + p->piston_mass * zdd - p->ambient_pressure * Ar;
    worst = fmax(worst, fabs(s->force[k] - F) / dmax);
  }
  *fc = r.summary.compression_force_max;
  *fr = r.summary.rebound_force_min;
  hsu_result_free(&r);
  return worst;
}

static void test_quasi_steady(const struct hsu_params *p0)
{
  /* a fifth of the orifice area, so that 100 mm at 0.05 Hz (31 mm/s) needs 1.3 MPa without
   * valves; valves cracking at 0.3 MPa (compression) and 0.6 MPa (rebound), fully open 0.5 MPa
   * above */
  struct hsu_params p = *p0, pn = *p0;
  p.orifice_area = pn.orifice_area = p0->orifice_area / 5.0;
  set_valve(&p, HSU_VALVE_COMPRESSION, 0.3e6, 4e-6 / 0.5e6, 4e-6, 0.7);
  set_valve(&p, HSU_VALVE_REBOUND, 0.6e6, 4e-6 / 0.5e6, 4e-6, 0.7);
  double fc, fr, fcn, frn;
  double w = quasi_steady(&p, 0.1, 0.05, &fc, &fr);
  double wn = quasi_steady(&pn, 0.1, 0.05, &fcn, &frn);
  /* 1e-2: the oil's compressibility lags the pressures by (V/beta) dp/dt, 1-2 % of the flow
   * at 0.05 Hz (measured 0.3 % without, 0.4 % with valves) */
  CHECK(w < 1e-2, "(b) valved, 100 mm 0.05 Hz: force against orifice + valve closed form, worst "
        "%.2e of the peak damping force", w);
  CHECK(wn < 1e-2, "(b) orifice only (same run): worst %.2e", wn);
  /* and the valves do limit the force: the closed form says by how much */
  CHECK(fc < fcn && fr > frn, "(b) valves lower the peaks: compression %.0f N (no valve %.0f N), "
        "rebound %.0f N (no valve %.0f N)", fc, fcn, fr, frn);
}

static void test_direction(const struct hsu_params *p0)
{
  const double pc = 1e6, kv = 1e-11, amax = 1e-5;
  for (int dir = 0; dir < 2; dir++) {
    struct hsu_params pv = *p0;
    set_valve(&pv, dir, pc, kv, amax, 0.7);
    int same_off = 1, differs_on = 1;
    /* drops from -3 MPa to +3 MPa around 2 MPa */
    for (int k = -30; k <= 30; k++) {
      double dp = 1e5 * k + 1.0;
      double y[4] = {0.001, 0.02, 2e6 - 0.5 * dp, 2e6 + 0.5 * dp}, f0[4], f1[4], F0, F1;
      hsu_unit_rhs(p0, 0.01, 0.1, y, f0, &F0);
      hsu_unit_rhs(&pv, 0.01, 0.1, y, f1, &F1);
      double ddir = dir == HSU_VALVE_COMPRESSION ? dp : -dp;
      int same = memcmp(f0, f1, sizeof f0) == 0;
      if (ddir <= pc && !same)
        same_off = 0;
      if (ddir > pc + 1e4 && same)
        differs_on = 0;
    }
    CHECK(same_off && differs_on, "(c) %s valve: the RHS equals the plain unit's bit for bit for "
          "drops below cracking and in the other direction, and differs above cracking",
          dir ? "rebound" : "compression");
    /* in a run: quasi-steady (0.05 Hz), the other branch unchanged */
    struct hsu_params p = *p0, pn = *p0;
    p.orifice_area = pn.orifice_area = p0->orifice_area / 5.0;
    set_valve(&p, dir, 0.3e6, 4e-6 / 0.5e6, 4e-6, 0.7);
    struct hsu_result r, rn;
    if (t_run_sine(&p, 0.1, 0.05, 2, 1, 400, NULL, &r))
      continue;
    if (t_run_sine(&pn, 0.1, 0.05, 2, 1, 400, NULL, &rn)) {
      hsu_result_free(&r);
      continue;
    }
    double own = dir ? r.summary.rebound_force_min : r.summary.compression_force_max;
    double ownn = dir ? rn.summary.rebound_force_min : rn.summary.compression_force_max;
    double oth = dir ? r.summary.compression_force_max : r.summary.rebound_force_min;
    double othn = dir ? rn.summary.compression_force_max : rn.summary.rebound_force_min;
    /* 2e-3: the branch starts from a state the other branch left (the floating piston and
     * the chambers' oil carry a little of it over) */
    CHECK(fabs(own) < 0.8 * fabs(ownn) && t_rel(oth, othn) < 2e-3,
          "(c) %s valve in a run: its branch %.0f N (plain %.0f N), the other %.1f N (plain "
          "%.1f N, rel %.1e)", dir ? "rebound" : "compression", own, ownn, oth, othn,
          t_rel(oth, othn));
    hsu_result_free(&r);
    hsu_result_free(&rn);
  }
}

static void test_jacobians(const struct hsu_params *p0)
{
  struct hsu_params p = *p0;
  /* cracking 1 MPa, fully open 1 MPa above (kv = max_area/1 MPa) */
  set_valve(&p, HSU_VALVE_COMPRESSION, 1e6, 1e-5 / 1e6, 1e-5, 0.7);
  set_valve(&p, HSU_VALVE_REBOUND, 2e6, 1e-5 / 1e6, 1e-5, 0.6);
  /* drops: compression ramp (1.4 MPa, u = 0.4), compression open (3 MPa), rebound ramp
   * (-2.7 MPa, u = 0.7), rebound open (-5 MPa), closed (0.5 MPa) */
  const double drops[5] = {1.4e6, 3e6, -2.7e6, -5e6, 0.5e6};
  for (int a = 0; a < 2; a++) {
    p.entrained_air = a ? 0.005 : 0.0;
    double wp = 0.0, wm = 0.0;
    for (int k = 0; k < 5; k++) {
      double y[4] = {0.002, 0.03, 6e6 - 0.5 * drops[k], 6e6 + 0.5 * drops[k]}, ym[4];
      hsu_unit_to_mass(&p, 0.02, y, ym);
      wp = fmax(wp, t_jac_check(&p, hsu_unit_rhs, 0, 0.02, 0.3, y));
      wm = fmax(wm, t_jac_check(&p, hsu_unit_rhs_mass, 1, 0.02, 0.3, ym));
    }
    CHECK(wp < 1e-6, "(d) Jacobian with valves (pressure form, alpha %g) vs central "
          "differences: worst scaled error %.2e", p.entrained_air, wp);
    CHECK(wm < 1e-6, "(d) Jacobian with valves (mass form, alpha %g): worst %.2e",
          p.entrained_air, wm);
  }
}

static void test_checks(const struct hsu_params *p0)
{
  struct hsu_params p = *p0;
  struct sim_err err = {0};
  set_valve(&p, HSU_VALVE_REBOUND, 1e6, -1.0, 1e-5, 0.7);
  CHECK(hsu_params_check(&p, &err) == -1 && strcmp(err.field, "/valves/rebound/gradient") == 0,
        "(e) a negative gradient is refused naming %s", err.field);
  p = *p0;
  set_valve(&p, HSU_VALVE_COMPRESSION, NAN, 1e-11, 1e-5, 0.7);
  CHECK(hsu_params_check(&p, &err) == -1 &&
            strcmp(err.field, "/valves/compression/cracking_pressure") == 0,
        "(e) a NaN cracking pressure is refused naming %s", err.field);
  p = *p0;
  set_valve(&p, HSU_VALVE_COMPRESSION, 0.0, 1e-11, 1e-5, 0.7);
  CHECK(hsu_params_check(&p, &err) == 0, "(e) cracking pressure 0 is allowed");
}

static void test_calibration(const struct hsu_params *p0)
{
  struct hsu_params truth = *p0;
  set_valve(&truth, HSU_VALVE_COMPRESSION, 0.8e6, 5e-11, 1e-4, 0.7);
  set_valve(&truth, HSU_VALVE_REBOUND, 3.0e6, 5e-11, 1e-4, 0.7);
  int k = hsu_param_index("valves/rebound/cracking_pressure");
  CHECK(k >= 0 && hsu_param_ref(&truth, k) == &truth.valves[HSU_VALVE_REBOUND].cracking_pressure,
        "(f) valves/rebound/cracking_pressure names the rebound valve's cracking pressure");
  CHECK(hsu_param_index("valves/compression/max_area") >= 0 &&
            hsu_param_index("valves/sideways/max_area") < 0,
        "(f) valve names: the four fields of each direction, nothing else");
  struct hsu_result r;
  if (k < 0 || t_run_sine(&truth, 0.06, 1.0, 3, 0, 200, NULL, &r))
    return;
  struct hsu_record rec = {r.series.t, r.series.z, r.series.force, r.series.n, 1.0, 1};
  struct hsu_params start = truth;
  start.valves[HSU_VALVE_REBOUND].cracking_pressure = 2.1e6;
  struct hsu_calib_free fp = {k, 1e5, 1e7};
  struct hsu_calib_result res;
  struct sim_err e = {0};
  struct hsu_calib_free outside = {k, 1e5, 1e6}; /* the start, 2.1 MPa, lies above */
  CHECK(hsu_calibrate(&start, &outside, 1, &rec, 1, NULL, NULL, &res, &e) == -1 &&
            !strcmp(e.field, "/free/valves~1rebound~1cracking_pressure"),
        "(f) a valve field outside its bounds is named by JSON Pointer: %s", e.field);
  char ptr[16] = "/a";
  CHECK(sim_ptr_append(ptr, sizeof ptr, "b/c~d") == 0 && !strcmp(ptr, "/a/b~1c~0d") &&
            sim_ptr_append(ptr, sizeof ptr, "~~") == -1 && !strcmp(ptr, "/a/b~1c~0d/~0"),
        "(f) sim_ptr_append escapes ~ and / (RFC 6901) and cuts only between escapes: %s", ptr);
  int rc = hsu_calibrate(&start, &fp, 1, &rec, 1, NULL, NULL, &res, &e);
  CHECK(rc == 0, "(f) calibration runs: %s %s", e.field, e.text);
  if (rc == 0) {
    CHECK(t_rel(res.value[0], 3.0e6) < 1e-2, "(f) rebound cracking pressure from 2.1 MPa: "
          "fitted %.6g Pa (true 3e6, rel %.2e)", res.value[0], t_rel(res.value[0], 3.0e6));
    hsu_calib_result_free(&res);
  }
  hsu_result_free(&r);
}

static void test_vehicle(void)
{
  struct ride_vehicle va, vb;
  ride_vehicle_bmp1(&va);
  ride_suspension_bmp1_hsu(&va.suspension);
  vb = va;
  struct hsu_params *u = &va.suspension.unit;
  const double amax = 1e-5;
  set_valve(u, HSU_VALVE_COMPRESSION, 0.0, 1.0, amax, u->discharge_coefficient);
  set_valve(u, HSU_VALVE_REBOUND, 0.0, 1.0, amax, u->discharge_coefficient);
  vb.suspension.unit.orifice_area += amax / vb.suspension.unit.orifice_count;
  struct ride_road road = t_sine_road(0.05, 10.0, 10.0);
  struct ride_run_options opt = {.duration = 3.0, .output_rate = 1000.0, .analysis_start = 1.0};
  struct sim_control tight = {.rtol = 1e-10, .atol_scale = 1e-4}; /* as (a): converged runs */
  struct ride_result ra, rb;
  struct sim_err e = {0};
  if (ride_run(&va, &road, &opt, &tight, &ra, &e) || ride_run(&vb, &road, &opt, &tight, &rb, &e)) {
    CHECK(0, "(g) vehicle runs: %s", e.text);
    return;
  }
#define RM(s)                                                                                \
  {s.body_displacement_rms, s.body_displacement_peak, s.body_acceleration_rms,              \
   s.body_acceleration_peak, s.pitch_angle_rms, s.pitch_angle_peak, s.pitch_acceleration_rms, \
   s.pitch_acceleration_peak, s.seat_acceleration_rms, s.seat_acceleration_peak,             \
   s.seat_acceleration_wk_rms, s.seat_vdv, s.seat_absorbed_power, s.pitch_acceleration_we_rms}
  const double a[14] = RM(ra.summary), b[14] = RM(rb.summary);
#undef RM
  double worst = 0.0;
  for (int i = 0; i < 14; i++)
    worst = fmax(worst, t_rel(a[i], b[i]));
  for (int i = 0; i < ra.n_stations; i++)
    worst = fmax(worst, fmax(t_rel(ra.stations[i].diag.max_pressure,
                                   rb.stations[i].diag.max_pressure),
                             t_rel(ra.stations[i].diag.mean_dissipated_power,
                                   rb.stations[i].diag.mean_dissipated_power)));
  CHECK(worst < 1e-6, "(g) hydro-gas BMP-1, valves pc 0 = larger orifices: worst metric "
        "difference %.2e", worst);
  ride_result_free(&ra);
  ride_result_free(&rb);
}

int main(void)
{
  struct hsu_params p;
  hsu_params_paper_test_unit(&p);
  test_extra_orifice(&p);
  test_quasi_steady(&p);
  test_direction(&p);
  test_jacobians(&p);
  test_checks(&p);
  test_calibration(&p);
  test_vehicle();
  return check_summary("test_core_hsu_valves");
}
