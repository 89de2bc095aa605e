/*
 * test_core_ride_lti.c - the exact discretisation of linear vehicles (core/ride_lti.c)
 * against closed forms and a second method:
 *   1. the matrix exponential against e^(A t) of a damped oscillator in closed form
 *      (A = [[0, 1], [-wn^2, -2 z wn]]) over short and long t (many squarings), and of a
 *      nilpotent matrix (a finite series);
 *   2. a single-DOF mass-spring-damper: a vehicle whose body is 1e12 times heavier than
 *      bmp1's leaves each wheel a mass mw on its spring k + kw and damper c + cw, driven by
 *      kw zr + cw zr'. Under an in-phase sine_time road from rest its wheel motion is the
 *      steady-state response plus the free oscillation that cancels it at t = 0, in closed
 *      form; the series' zw must match within 1e-9 of the amplitude at every sample;
 *   3. the time-domain frequency response of bmp1 (settle_time 80 s, so that the start-up
 *      transient, time constant about 1.8 s, is below 1e-15) against the transfer function
 *      (K - w^2 M + i w C) X = F (ride_frequency_response_exact) within 1e-6 relative;
 *   4. solver.method: "exact" for a torsion-bar vehicle, "cvode" with unilateral contact or
 *      when SIM_INTEGRATOR_CVODE is asked for; both agree on a profile road within 1e-6
 *      (CVODE at rtol 1e-12).
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

#define CHECK_PRINT_OK
#include "check.h"
#include "test_core_ride_road_util.h"

static void expm_oscillator(void)
{
  const double wn = 2.0 * M_PI * 11.0, z = 0.1, wd = wn * sqrt(1.0 - z * z);
  const double ts[] = {1e-4, 1e-3, 0.05, 0.7};
  for (int k = 0; k < 4; k++) {
    double t = ts[k], M[4] = {0.0, t, -wn * wn * t, -2.0 * z * wn * t}, E[4];
    ride_lti_expm(2, M, E);
    /* e^(A t) = e^(-z wn t) [cos + z wn/wd sin, sin/wd; -wn^2 sin/wd, cos - z wn/wd sin] */
    double e = exp(-z * wn * t), c = cos(wd * t), s = sin(wd * t);
    double X[4] = {e * (c + z * wn / wd * s), e * s / wd, -e * wn * wn * s / wd,
                   e * (c - z * wn / wd * s)};
    double err = 0.0, scale = 0.0;
    for (int q = 0; q < 4; q++) {
      err = fmax(err, fabs(E[q] - X[q]));
      scale = fmax(scale, fabs(X[q]));
    }
    /* rounding grows with the squarings (about ||A t||_1 eps): 13 of them at t = 0.7 s
     * (||A t|| ~ 3300) gave 2.9e-13; the runs use steps of <= 1 output interval (3 squarings
     * at 1 kHz) */
    double tol = t <= 0.05 ? 1e-13 : 1e-12;
    CHECK(err <= tol * scale, "expm of the oscillator at t = %g: error %.3e of %.3e", t, err,
          scale);
  }
  /* nilpotent: exp([[0, a, b], [0, 0, c], [0, 0, 0]]) = [[1, a, b + a c/2], [0, 1, c], [0, 0, 1]] */
  double a = 3.0, b = -2.0, c = 5.0, N[9] = {0, a, b, 0, 0, c, 0, 0, 0}, E[9];
  ride_lti_expm(3, N, E);
  double X[9] = {1, a, b + a * c / 2.0, 0, 1, c, 0, 0, 1}, err = 0.0;
  for (int q = 0; q < 9; q++)
    err = fmax(err, fabs(E[q] - X[q]));
  CHECK(err <= 1e-14 * 10.0, "expm of a nilpotent matrix: error %.3e", err);
}

static void single_dof(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  v.body_mass *= 1e12;
  v.body_pitch_inertia *= 1e12;
  struct ride_road r;
  ride_road_defaults(&r, RIDE_ROAD_SINE_TIME);
  r.in_phase = 1;
  r.amplitude = 0.01;
  r.frequency = 7.0;
  struct ride_run_options o = {.duration = 2.0, .output_rate = 1000.0, .analysis_start = 0.0,
                               .series = 1};
  struct ride_result res = {0};
  struct sim_err err = {0};
  CHECK(ride_run(&v, &r, &o, NULL, &res, &err) == 0, "single-DOF run: %s", err.text);
  CHECK(res.solver.method && !strcmp(res.solver.method, "exact"), "method %s",
        res.solver.method ? res.solver.method : "NULL");
  const int n = res.series.n_stations;
  double worst = 0.0;
  for (int i = 0; i < n && res.series.n > 0; i++) {
    const double k = v.suspension.stiffness[i < v.suspension.n_stiffness ? i : 0];
    const double cc = v.suspension.damping[i < v.suspension.n_damping ? i : 0];
    const double M = v.wheel_mass, K = k + v.wheel_stiffness, C = cc + v.wheel_damping;
    const double w = 2.0 * M_PI * r.frequency, A = r.amplitude;
    /* steady state zp = Re(Z e^(i w t)) for the input A sin(w t) = Re(-i A e^(i w t)) */
    double complex Z = (v.wheel_stiffness + I * w * v.wheel_damping) * (-I * A) /
                       (K - M * w * w + I * w * C);
    const double wn = sqrt(K / M), zeta = C / (2.0 * sqrt(K * M)), wd = wn * sqrt(1.0 - zeta * zeta);
    const double a0 = -creal(Z), v0 = -creal(I * w * Z); /* free part cancels zp, zp' at 0 */
    const double b0 = (v0 + zeta * wn * a0) / wd;
    for (size_t q = 0; q < res.series.n; q++) {
      double t = res.series.t[q];
      double zp = creal(Z * cexp(I * w * t));
      double zh = exp(-zeta * wn * t) * (a0 * cos(wd * t) + b0 * sin(wd * t));
      double e = fabs(res.series.zw[(size_t)i * res.series.n + q] - (zp + zh));
      worst = fmax(worst, e / A);
    }
  }
  CHECK(worst <= 1e-9, "single-DOF wheels under a 7 Hz sine from rest: worst error %.3e of the "
        "road amplitude", worst);
  ride_result_free(&res);
}

static void against_transfer_function(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  const double f[] = {0.5, 1.3, 3.0, 10.9, 17.5};
  enum { NF = 5 };
  for (int ph = 0; ph < 2; ph++) {
    struct ride_fr_options o;
    ride_fr_defaults(&o);
    o.settle_time = 80.0;
    o.in_phase = ph;
    o.speed = ph ? 0.0 : 5.0;
    struct ride_fr_point td[NF], ex[NF];
    struct sim_err err = {0};
    CHECK(ride_frequency_response(&v, &o, f, NF, NULL, td, &err) == 0, "fr: %s", err.text);
    CHECK(ride_frequency_response_exact(&v, &o, f, NF, ex, &err) == 0, "exact fr: %s", err.text);
    double worst = 0.0;
    const char *what = "";
    for (int j = 0; j < NF; j++) {
      double a[4] = {td[j].body_bounce, td[j].pitch, td[j].body_acceleration,
                     td[j].pitch_acceleration};
      double b[4] = {ex[j].body_bounce, ex[j].pitch, ex[j].body_acceleration,
                     ex[j].pitch_acceleration};
      static const char *const names[4] = {"body_bounce", "pitch", "body_acceleration",
                                           "pitch_acceleration"};
      for (int q = 0; q < 4; q++) {
        if (ph && q % 2 == 1)
          continue; /* in phase: no pitch to speak of (both ~0) */
        double e = fabs(a[q] - b[q]) / fabs(b[q]);
        if (e > worst) {
          worst = e;
          what = names[q];
        }
      }
      CHECK(td[j].solver.method && !strcmp(td[j].solver.method, "exact"), "fr method");
    }
    CHECK(worst <= 1e-6, "%s: time-domain response against the transfer function: worst %.3e "
          "(%s)", ph ? "in phase" : "speed 5 m/s", worst, what);
  }
}

static void methods(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  static const double px[] = {0, 2, 2.5, 3, 3.5, 4, 6, 6.3, 6.6, 9};
  static const double pz[] = {0, 0, 0.04, 0.06, 0.03, 0, 0, -0.05, 0, 0};
  struct ride_road r = t_profile_road(px, pz, 10, 6.0);
  struct ride_run_options o = {.duration = 3.0, .output_rate = 1000.0, .analysis_start = 0.0};
  struct ride_result a = {0}, b = {0};
  struct sim_err err = {0};
  struct sim_control cv = {.integrator = SIM_INTEGRATOR_CVODE, .rtol = 1e-12};
  CHECK(ride_run(&v, &r, &o, NULL, &a, &err) == 0, "profile exact: %s", err.text);
  CHECK(ride_run(&v, &r, &o, &cv, &b, &err) == 0, "profile cvode: %s", err.text);
  CHECK(a.solver.method && !strcmp(a.solver.method, "exact"), "default method exact");
  CHECK(b.solver.method && !strcmp(b.solver.method, "cvode"), "asked-for method cvode");
  double e = fabs(a.summary.seat_acceleration_peak - b.summary.seat_acceleration_peak) /
             fabs(b.summary.seat_acceleration_peak);
  double e2 = fabs(a.summary.seat_absorbed_power - b.summary.seat_absorbed_power) /
              fabs(b.summary.seat_absorbed_power);
  CHECK(e <= 1e-6 && e2 <= 1e-6, "profile: exact against CVODE rtol 1e-12: seat peak %.3e, "
        "absorbed power %.3e", e, e2);
  ride_result_free(&a);
  ride_result_free(&b);
  v.contact = RIDE_CONTACT_UNILATERAL;
  CHECK(ride_run(&v, &r, &o, NULL, &a, &err) == 0, "unilateral: %s", err.text);
  CHECK(a.solver.method && !strcmp(a.solver.method, "cvode"), "unilateral contact runs CVODE");
  ride_result_free(&a);
}

int main(void)
{
  expm_oscillator();
  single_dof();
  against_transfer_function();
  methods();
  return check_summary("test_core_ride_lti");
}
