/*
 * calib_synth.h - synthetic rig records for the calibration's tests and benchmarks
 * (tests/test_core_calib_sens.c, tests/test_core_calib_coverage_slow.c,
 * bench/bench_core_calib_coverage.c): one random stream, one Gaussian and one record maker, so
 * that the three measure the same data sets.
 *
 * Record: rod motion z = A sin(2 pi f t) (m), `cycles` periods at `spc` samples a cycle
 * (t_i = i/(f spc), s), 1 settle cycle; force (N) from hsusim's own model (hsu_record_model)
 * at relative tolerance `rtol` (1e-8 in the tests: the data's integration error far below the
 * calibration's, whose rtol is HSU_CALIB_RTOL = 1e-6), plus Gaussian noise
 *   F_i = Fclean_i + noise * (max Fclean - min Fclean) * N(0, 1)
 * (noise is the standard deviation as a fraction of the noise-free record's force range; 0.005
 * is the 0.5 %).
 *
 * The noise-free force depends on the truth only, not on the seed: synth_clean computes it
 * once, synth_noise draws a data set from it (tests that fit 20 seeds of one truth integrate
 * each record once, not 20 times; the data are the same to the last bit as when every seed
 * integrated its own).
 *
 * Random numbers: splitmix64 (uniform in (0, 1), the 53-bit mantissa plus a half) and
 * Box-Muller with u1 drawn before u2, the order in which the earlier copies of this code
 * evaluated sqrt(-2 ln u1) cos(2 pi u2) (GCC, left to right), so their data sets are kept.
 * Header-only (static functions): each program includes it once.
 */
#ifndef CALIB_SYNTH_H
#define CALIB_SYNTH_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "hsu.h"
#include "hsu_calib.h"

/* the longest record: 1000 samples (test_core_calib_sens's 3 cycles of 300) */
#define SYNTH_MAX_SAMPLES 1000

static const double synth_two_pi = 6.283185307179586476925286766559;

/* splitmix64: a uniform double in (0, 1) */
static inline double synth_uniform01(uint64_t *state)
{
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return ((double)(z >> 11) + 0.5) / 9007199254740992.0;
}

/* Box-Muller: a standard normal deviate */
static inline double synth_gauss(uint64_t *state)
{
  double u1 = synth_uniform01(state);
  double u2 = synth_uniform01(state);
  return sqrt(-2.0 * log(u1)) * cos(synth_two_pi * u2);
}

struct synth_rec {
  double t[SYNTH_MAX_SAMPLES], z[SYNTH_MAX_SAMPLES]; /* s, m */
  double f[SYNTH_MAX_SAMPLES];                        /* the data set's force, N */
  double clean[SYNTH_MAX_SAMPLES];                    /* the noise-free force, N */
  double range;                                       /* max - min of clean, N */
  struct hsu_record r;                                /* t, z, f of this struct */
};

/* The motion and the noise-free force of the unit p (f = clean until synth_noise). Returns
 * 0, or 1 with *err set (a record longer than SYNTH_MAX_SAMPLES, or a failed run). */
static inline int synth_clean(struct synth_rec *out, const struct hsu_params *p, double A,
                              double f, int cycles, int spc, double rtol, struct hsu_err *err)
{
  size_t n = (size_t)cycles * (size_t)spc + 1;
  if (cycles < 1 || spc < 1 || n > SYNTH_MAX_SAMPLES) {
    hsu_err_set(err, HSU_E_LIMIT, NULL, "synthetic record of %zu samples; at most %d", n,
                SYNTH_MAX_SAMPLES);
    return 1;
  }
  for (size_t i = 0; i < n; i++) {
    out->t[i] = (double)i / (f * spc);
    out->z[i] = A * sin(synth_two_pi * f * out->t[i]);
  }
  out->r = (struct hsu_record){out->t, out->z, out->clean, n, f, 1};
  struct hsu_control c = {0};
  c.rtol = rtol;
  if (hsu_record_model(p, &out->r, &c, out->clean, NULL, NULL, err))
    return 1;
  double lo = out->clean[0], hi = out->clean[0];
  for (size_t i = 0; i < n; i++) {
    lo = fmin(lo, out->clean[i]);
    hi = fmax(hi, out->clean[i]);
    out->f[i] = out->clean[i];
  }
  out->range = hi - lo;
  out->r.force = out->f;
  return 0;
}

/* A data set: f = clean + noise * range * N(0, 1), n deviates from *state in sample order. */
static inline void synth_noise(struct synth_rec *out, double noise, uint64_t *state)
{
  for (size_t i = 0; i < out->r.n; i++)
    out->f[i] = out->clean[i] + noise * out->range * synth_gauss(state);
}

#endif
