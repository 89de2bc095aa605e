/*
 * bench_core_ride.c - speed of the ride core (issue 3's targets, one core):
 *   20 s at 1 kHz output, torsion_bar (target < 20 ms) and full hsu vehicle (< 300 ms), on a
 *   sine road (lambda 5 m at 10 m/s, A 20 mm: 2 Hz) and an ISO 8608 class C road at 10 m/s
 *   (200 harmonics), and the hsu vehicle with thermal-gas stations (tau 1 s) on the sine road;
 *   the 35-frequency response (0.5..17.5 Hz by 0.5, speed 10 m/s, MODEL 2.7
 *   defaults) of the linear vehicle (< 0.5 s). Best of N repeats; steps and RHS evaluations
 *   beside each time. The linear vehicle runs twice, with CVODE (solver method "cvode", the
 *   integrator before core/ride_lti.c) and with the default exact discretisation, and the
 *   CPU ratio is printed (for the exact method rhs counts road evaluations).
 * Usage: bench_core_ride [repeats [only]]   (repeats default 5; only: run just the cases whose
 * name contains this text, e.g. "hsu (40" for the full-HSU sine road, for profiling). Times:
 * best CPU time of the process (CLOCK_PROCESS_CPUTIME_ID) and best wall time.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ride.h"
#include "../tests/clock_s.h"
#include "../tests/test_core_ride_road_util.h"

/* CPU time of this process: the machine is shared (2 cores, parallel builds), so wall time
 * measures the neighbours as much as the code; both are printed. */
static double now(void) { return clock_s(CLOCK_PROCESS_CPUTIME_ID); }

static double wall(void) { return clock_s(CLOCK_MONOTONIC); }

static int bench_run_ctl(const char *name, const struct ride_vehicle *v, const struct ride_road *r,
                         int reps, double target, const struct sim_control *ctl, double *cpu);

static const char *only; /* run only the cases whose name contains this; NULL: all */

static int selected(const char *name) { return !only || strstr(name, only); }

static int bench_run(const char *name, const struct ride_vehicle *v, const struct ride_road *r,
                     int reps, double target /* s of CPU, 0 = none */)
{
  return bench_run_ctl(name, v, r, reps, target, NULL, NULL);
}

/* A linear vehicle both ways: CVODE (the method before ride_lti.c) and the default exact
 * discretisation, in one run, with the ratio. */
static int bench_both(const char *name, const struct ride_vehicle *v, const struct ride_road *r,
                      int reps, double target)
{
  struct sim_control cv = {.integrator = SIM_INTEGRATOR_CVODE};
  char n1[64], n2[64];
  snprintf(n1, sizeof n1, "%s, cvode", name);
  snprintf(n2, sizeof n2, "%s, exact", name);
  double a = 0, b = 0;
  int bad = bench_run_ctl(n1, v, r, reps, target, &cv, &a);
  bad |= bench_run_ctl(n2, v, r, reps, target, NULL, &b);
  if (!bad && b > 0 && a > 0)
    printf("%-30s cvode/exact CPU ratio %.1f\n", name, a / b);
  return bad;
}

static int bench_run_ctl(const char *name, const struct ride_vehicle *v, const struct ride_road *r,
                         int reps, double target, const struct sim_control *ctl, double *cpu)
{
  struct ride_run_options o = {.duration = 20.0, .output_rate = 1000.0, .analysis_start = 2.0};
  double best = 1e300, bestw = 1e300;
  if (!selected(name))
    return 0;
  struct ride_result res = {0};
  struct sim_err err;
  for (int k = 0; k < reps; k++) {
    ride_result_free(&res);
    double t0 = now(), w0 = wall();
    if (ride_run(v, r, &o, ctl, &res, &err)) {
      printf("%-30s FAILED: %s\n", name, err.text);
      return 1;
    }
    double dt = now() - t0, dw = wall() - w0;
    best = fmin(best, dt);
    bestw = fmin(bestw, dw);
  }
  char tgt[24] = "(no target)";
  if (target > 0)
    snprintf(tgt, sizeof tgt, "(target %4.0f)", 1e3 * target);
  printf("%-30s cpu %7.1f ms  wall %7.1f ms %-13s  steps %6ld  rhs %6ld  jac %5ld  Wk rms %.10f\n",
         name, 1e3 * best, 1e3 * bestw, tgt, res.solver.steps, res.solver.rhs_evaluations,
         res.solver.jacobian_evaluations, res.summary.seat_acceleration_wk_rms);
  if (only) /* the solver's other counters, for tuning */
    printf("%-30s lsetups %ld  newton iterations %ld  newton failures %ld  error-test failures %ld  "
           "root evaluations %ld\n",
           "", res.solver.linear_setups, res.solver.nonlinear_iterations,
           res.solver.nonlinear_failures, res.solver.error_test_failures,
           res.solver.root_evaluations);
  if (cpu)
    *cpu = best;
  ride_result_free(&res);
  return 0;
}

int main(int argc, char **argv)
{
  int reps = bench_repeats(argc, argv, 5);
  only = argc > 2 ? argv[2] : NULL;
  struct ride_vehicle tb, hsu;
  ride_vehicle_bmp1(&tb);
  ride_vehicle_bmp1(&hsu);
  ride_suspension_bmp1_hsu(&hsu.suspension);
  struct ride_road sine, iso;
  sine = t_sine_road(0.02, 5.0, 10.0);
  ride_road_defaults(&iso, RIDE_ROAD_ISO8608);
  ride_iso8608_gd0('C', &iso.gd0);
  iso.speed = 10.0;
  int bad = 0;
  printf("ride core benchmark: 20 s at 1 kHz (20001 samples), best of %d\n", reps);
  bad |= bench_both("torsion_bar, sine road", &tb, &sine, reps, 0.020);
  bad |= bench_both("torsion_bar, iso8608 C", &tb, &iso, reps, 0); /* issue 3 sets no target */
  bad |= bench_run("hsu (40 states), sine road", &hsu, &sine, reps, 0.300);
  bad |= bench_run("hsu (40 states), iso8608 C", &hsu, &iso, reps, 0); /* no target */
  /* the same vehicle with thermal-gas stations (MODEL 6.3, tau 1 s): 46 states */
  struct ride_vehicle th = hsu;
  th.suspension.unit.gas_model = HSU_GAS_THERMAL;
  th.suspension.unit.thermal_time_constant = 1.0;
  bad |= bench_run("hsu thermal (46), sine road", &th, &sine, reps, 0); /* no target */

  if (!selected("freq. response 35 f"))
    return bad;
  enum { NF = 35 };
  double f[NF];
  for (int j = 0; j < NF; j++)
    f[j] = 0.5 * (j + 1);
  struct ride_fr_options fo;
  ride_fr_defaults(&fo);
  fo.speed = 10.0;
  struct ride_fr_point pts[NF];
  struct sim_err err;
  double best = 1e300, best_ex = 1e300, bestw = 1e300, best_cv = 1e300;
  long steps = 0, rhs = 0, samples = 0, steps_cv = 0, rhs_cv = 0;
  struct sim_control cv = {.integrator = SIM_INTEGRATOR_CVODE};
  for (int k = 0; k < reps; k++) {
    double t0 = now();
    if (ride_frequency_response(&tb, &fo, f, NF, &cv, pts, &err)) {
      printf("frequency response (cvode) FAILED: %s\n", err.text);
      return 1;
    }
    if (now() - t0 < best_cv)
      best_cv = now() - t0;
  }
  for (int j = 0; j < NF; j++) {
    steps_cv += pts[j].solver.steps;
    rhs_cv += pts[j].solver.rhs_evaluations;
  }
  printf("%-30s cpu %7.1f ms (target  500)  steps %6ld  rhs %6ld\n",
         "freq. response 35 f, cvode", 1e3 * best_cv, steps_cv, rhs_cv);
  for (int k = 0; k < reps; k++) {
    double t0 = now(), w0 = wall();
    if (ride_frequency_response(&tb, &fo, f, NF, NULL, pts, &err)) {
      printf("frequency response FAILED: %s\n", err.text);
      return 1;
    }
    double dt = now() - t0, dw = wall() - w0;
    best = fmin(best, dt);
    bestw = fmin(bestw, dw);
    t0 = now();
    if (ride_frequency_response_exact(&tb, &fo, f, NF, pts + 0, &err) == 0) {
      dt = now() - t0;
      best_ex = fmin(best_ex, dt);
    }
  }
  /* statistics of one time-domain pass (the exact call above overwrote pts) */
  ride_frequency_response(&tb, &fo, f, NF, NULL, pts, &err);
  for (int j = 0; j < NF; j++) {
    steps += pts[j].solver.steps;
    rhs += pts[j].solver.rhs_evaluations;
    samples += (long)pts[j].periods * fo.samples_per_cycle;
  }
  printf("%-30s cpu %7.1f ms  wall %7.1f ms (target  500)  steps %6ld  rhs %6ld  samples %ld\n",
         "freq. response 35 f, exact", 1e3 * best, 1e3 * bestw, steps, rhs, samples);
  printf("%-30s cvode/exact CPU ratio %.1f\n", "freq. response 35 f", best_cv / best);
  printf("%-30s cpu %7.3f ms\n", "exact freq. response, 35 f", 1e3 * best_ex);
  return bad;
}
