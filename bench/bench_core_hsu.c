/*
 * bench_core_hsu.c - speed of the HSU core: the paper's 35-run matrix (MODEL 1.8; cycles 3,
 * settle 1, 200 samples per cycle, preset paper-test-unit) and a single 3-cycle run, on one
 * thread. Prints CPU time of the thread (the work on one core; wall time too, which on a
 * shared machine includes waiting), runs/s, solver steps and RHS evaluations.
 * Usage: bench_core_hsu [repeats]   (default 5; the best repeat is reported)
 * Target (issue 2): the matrix in under 0.3 s.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "hsu.h"
#include "../tests/clock_s.h"

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

/* CPU time of this thread: the work on one core, whatever else the machine runs */
static double cpu(void) { return clock_s(CLOCK_THREAD_CPUTIME_ID); }

int main(int argc, char **argv)
{
  int reps = bench_repeats(argc, argv, 5);
  struct hsu_params p;
  hsu_params_paper_test_unit(&p);
  const double amps[5] = {0.04, 0.06, 0.08, 0.10, 0.12};
  const double freqs[7] = {0.5, 1, 1.5, 2, 2.5, 3, 4};
  struct hsu_sweep_case cases[35];
  struct sim_err err;
  double best = 1e30, best_cpu = 1e30;
  long steps = 0, rhs = 0, jac = 0, failed = 0;
  for (int r = 0; r < reps; r++) {
    double t0 = now(), c0 = cpu();
    if (hsu_sweep(&p, amps, 5, freqs, 7, 3, 1, 200, NULL, cases, &err)) {
      fprintf(stderr, "sweep failed: %s\n", err.text);
      return 1;
    }
    double dt = now() - t0, dc = cpu() - c0;
    best = fmin(best, dt);
    best_cpu = fmin(best_cpu, dc);
    steps = rhs = jac = failed = 0;
    for (int c = 0; c < 35; c++) {
      if (cases[c].status) {
        failed++;
        fprintf(stderr, "case A=%g f=%g failed: %s\n", cases[c].amplitude, cases[c].frequency,
                cases[c].err.text);
      }
      steps += cases[c].result.solver.steps;
      rhs += cases[c].result.solver.rhs_evaluations;
      jac += cases[c].result.solver.jacobian_evaluations;
      hsu_result_free(&cases[c].result);
    }
  }
  printf("paper matrix (35 runs, 3 cycles, settle 1, 200 samples/cycle): best of %d: CPU %.4f s "
         "(%.1f runs/s, %.3f ms/run), wall %.4f s\n",
         reps, best_cpu, 35.0 / best_cpu, 1e3 * best_cpu / 35.0, best);
  printf("  solver steps %ld (%.0f/run), RHS evaluations %ld (%.0f/run), Jacobians %ld, "
         "failed cases %ld\n",
         steps, steps / 35.0, rhs, rhs / 35.0, jac, failed);
  printf("  target < 0.3 s on one core (CPU time): %s\n", best_cpu < 0.3 ? "met" : "NOT met");

  struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = 0.06, .frequency = 1.0,
                             .cycles = 3, .settle_cycles = 1};
  struct hsu_result res;
  double b1 = 1e30;
  for (int r = 0; r < reps * 5; r++) {
    double c0 = cpu();
    if (hsu_run(&p, &e, 200, NULL, &res, &err)) {
      fprintf(stderr, "run failed: %s\n", err.text);
      return 1;
    }
    double dc = cpu() - c0;
    b1 = fmin(b1, dc);
    if (r + 1 < reps * 5)
      hsu_result_free(&res);
  }
  printf("single run (A 0.06 m, f 1 Hz, 3 cycles): best of %d: CPU %.3f ms, steps %ld, RHS "
         "evaluations %ld, Jacobians %ld, error test failures %ld, nonlinear failures %ld\n",
         reps * 5, 1e3 * b1, res.solver.steps, res.solver.rhs_evaluations,
         res.solver.jacobian_evaluations, res.solver.error_test_failures,
         res.solver.nonlinear_failures);
  printf("  summary: Fc_max %.1f N, Fr_min %.1f N, E %.2f J, min_pressure %.3g Pa\n",
         res.summary.compression_force_max, res.summary.rebound_force_min,
         res.summary.dissipated_energy_per_cycle, res.summary.min_pressure);
  hsu_result_free(&res);
  return 0;
}
