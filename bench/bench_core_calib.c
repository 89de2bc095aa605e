/*
 * bench_core_calib.c - calibration speed (issues 7 and 12): 4 free parameters fitted to 3
 * synthetic rig records of 3 cycles each (150 samples per cycle, 1 % force noise), starting
 * 30 % off, with the Jacobian from forward sensitivities and the one-standard-error stopping
 * rule (core/hsu_calib.c). Target: under 5 s on one core (CPU time of the thread). Prints the time, LM iterations, residual evaluations, model
 * runs, time per run, and the recovered parameters against the truth (in standard errors).
 * Usage: bench_core_calib [repeats]   (default 1; the best time is reported)
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hsu.h"
#include "hsu_calib.h"
#include "../tests/calib_synth.h"
#include "../tests/clock_s.h"

static const double two_pi = 6.283185307179586476925286766559;

/* CPU time of this thread (the machine is shared: wall time measures the neighbours) */
static double cpu_now(void) { return clock_s(CLOCK_THREAD_CPUTIME_ID); }

static double wall_now(void) { return clock_s(CLOCK_MONOTONIC); }

static uint64_t rng = 42;
static double uniform01(void) { return synth_uniform01(&rng); } /* splitmix64, in (0, 1) */

int main(int argc, char **argv)
{
  int repeats = bench_repeats(argc, argv, 1);
  struct hsu_params truth;
  struct hsu_calib_free fp[4];
  synth_ident_problem(&truth, fp);
  const double *A = synth_amp, *fr = synth_freq;
  const int spc = 150, cycles = 3;
  const size_t n = (size_t)(cycles * spc + 1);
  double *buf = malloc(9 * n * sizeof *buf);
  if (!buf)
    return 1;
  struct hsu_record rec[3];
  for (int k = 0; k < 3; k++) {
    double *t = buf + (size_t)(3 * k) * n, *z = t + n, *f = z + n;
    for (size_t i = 0; i < n; i++) {
      t[i] = (double)i / (fr[k] * spc);
      z[i] = A[k] * sin(two_pi * fr[k] * t[i]);
    }
    rec[k] = (struct hsu_record){t, z, f, n, fr[k], 1};
    struct sim_err e;
    if (hsu_record_model(&truth, &rec[k], NULL, f, NULL, NULL, &e)) {
      fprintf(stderr, "model: %s\n", e.text);
      return 1;
    }
    double lo = f[0], hi = f[0];
    for (size_t i = 0; i < n; i++) {
      lo = fmin(lo, f[i]);
      hi = fmax(hi, f[i]);
    }
    for (size_t i = 0; i < n; i++)
      f[i] += 0.01 * (hi - lo) * sqrt(-2 * log(uniform01())) * cos(two_pi * uniform01());
  }
  const char *const *names = synth_ident_names;
  struct hsu_params start = truth;
  const double off[4] = {1.3, 0.7, 1.3, 0.7};
  for (int j = 0; j < 4; j++)
    *hsu_param_ref(&start, fp[j].param) *= off[j];
  double best = INFINITY, best_wall = INFINITY;
  struct hsu_calib_result res;
  for (int r = 0; r < repeats; r++) {
    struct sim_err e;
    double t0 = cpu_now(), w0 = wall_now();
    if (hsu_calibrate(&start, fp, 4, rec, 3, NULL, NULL, &res, &e)) {
      fprintf(stderr, "calibrate: %s %s\n", e.field, e.text);
      return 1;
    }
    double dt = cpu_now() - t0, dw = wall_now() - w0;
    if (r + 1 < repeats)
      hsu_calib_result_free(&res);
    best = fmin(best, dt);
    best_wall = fmin(best_wall, dw);
  }
  printf("bench_core_calib: 4 parameters, 3 records x %d cycles x %d samples/cycle\n", cycles,
         spc);
  printf("  CPU time %.3f s, wall %.3f s (best of %d; target < 5 s on one core)\n", best,
         best_wall, repeats);
  printf("  iterations %d, residual evaluations %d, model runs %ld, sensitivity runs %ld, "
         "restarts %d\n",
         res.iterations, res.evaluations, res.model_runs, res.sensitivity_runs, res.restarts);
  printf("  %s\n", res.termination);
  for (int j = 0; j < 4; j++) {
    double tv = *hsu_param_ref(&truth, fp[j].param);
    printf("  %-24s true %-10.6g start %-10.6g fit %-10.6g se %-9.3g (%+.2f se)\n", names[j], tv,
           res.start[j], res.value[j], res.standard_error[j],
           (res.value[j] - tv) / res.standard_error[j]);
  }
  printf("  rms error before %.4g N, after %.4g N, sigma %.4g N\n", res.before.rms_error,
         res.after.rms_error, res.sigma);
  hsu_calib_result_free(&res);
  free(buf);
  printf("  target %s\n", best < 5.0 ? "met" : "MISSED");
  return 0;
}
