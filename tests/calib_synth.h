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
 * synth_lin (below): the linear least-squares estimate at the truth and its exact standard
 * error, the reference of test_core_calib_coverage_slow's (2) and the benchmark's analysis.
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
                              double f, int cycles, int spc, double rtol, struct sim_err *err)
{
  size_t n = (size_t)cycles * (size_t)spc + 1;
  if (cycles < 1 || spc < 1 || n > SYNTH_MAX_SAMPLES) {
    sim_err_set(err, SIM_E_LIMIT, NULL, "synthetic record of %zu samples; at most %d", n,
                SYNTH_MAX_SAMPLES);
    return 1;
  }
  for (size_t i = 0; i < n; i++) {
    out->t[i] = (double)i / (f * spc);
    out->z[i] = A * sin(synth_two_pi * f * out->t[i]);
  }
  out->r = (struct hsu_record){out->t, out->z, out->clean, n, f, 1};
  struct sim_control c = {0};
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

/* ---- the linear least-squares estimate at the truth: the reference for the standard errors
 *
 * With J the sensitivities dF_i/dp_j at the truth (hsu_record_sens), the fit's weights w_k
 * (1/(max - min) of record k's noisy force over its analysed window: HSU_CALIB_WEIGHT_RANGE)
 * and the data set's own noise n_i = f_i - clean_i (known for synthetic data), linear least
 * squares estimates the parameters' deviation from the truth as
 *   d = N^-1 Jw^T (w n),   N = Jw^T Jw   (Jw = w J)
 * with the exact covariance C = N^-1 Jw^T S Jw N^-1, S = diag of the weighted noise variances
 * (w_k noise range_k)^2. d_j/sqrt(C_jj) is exactly standard normal for every data set whatever
 * J is (a linear combination of independent Gaussians): what a data set's noise alone makes of
 * the parameters. Parameters are relative (dp/p). At most 4 parameters and 3 records. */
#define SYNTH_LIN_MAX_P 4
#define SYNTH_LIN_MAX_REC 3

struct synth_lin {
  int np, nrec;
  size_t first[SYNTH_LIN_MAX_REC], end[SYNTH_LIN_MAX_REC]; /* analysed window per record */
  double J[SYNTH_LIN_MAX_REC][SYNTH_LIN_MAX_P][SYNTH_MAX_SAMPLES]; /* dF/dp_j * p_j, N */
  double F[SYNTH_LIN_MAX_REC][SYNTH_MAX_SAMPLES]; /* the model force of that run, N */
};

/* J (and F) at the parameters p with the control's rtol and hsu_record_sens flags. */
static inline int synth_lin_init(struct synth_lin *L, const struct hsu_params *p,
                                 const struct synth_rec *R, int nrec, const int *param, int np,
                                 double rtol, int flags, struct sim_err *err)
{
  static double dF[SYNTH_LIN_MAX_P * SYNTH_MAX_SAMPLES];
  if (np < 1 || np > SYNTH_LIN_MAX_P || nrec < 1 || nrec > SYNTH_LIN_MAX_REC) {
    sim_err_set(err, SIM_E_LIMIT, NULL, "synth_lin: %d parameters, %d records", np, nrec);
    return 1;
  }
  L->np = np;
  L->nrec = nrec;
  struct hsu_params q = *p;
  for (int k = 0; k < nrec; k++) {
    struct sim_control c = {0};
    c.rtol = rtol;
    if (hsu_record_window(&R[k].r, &L->first[k], &L->end[k], err) ||
        hsu_record_sens(p, &R[k].r, param, NULL, (size_t)np, &c, flags, L->F[k], dF, NULL, err))
      return 1;
    size_t n = R[k].r.n;
    for (int j = 0; j < np; j++) {
      double pj = *hsu_param_ref(&q, param[j]);
      for (size_t i = 0; i < n; i++)
        L->J[k][j][i] = dF[(size_t)j * n + i] * pj;
    }
  }
  return 0;
}

/* Gauss-Jordan inverse of the np x np matrix a (symmetric positive definite here). */
static inline void synth_inv(int np, const double a[SYNTH_LIN_MAX_P][SYNTH_LIN_MAX_P],
                             double out[SYNTH_LIN_MAX_P][SYNTH_LIN_MAX_P])
{
  double m[SYNTH_LIN_MAX_P][2 * SYNTH_LIN_MAX_P];
  for (int i = 0; i < np; i++)
    for (int j = 0; j < 2 * np; j++)
      m[i][j] = j < np ? a[i][j] : (j - np == i);
  for (int c = 0; c < np; c++) {
    int piv = c;
    for (int i = c + 1; i < np; i++)
      if (fabs(m[i][c]) > fabs(m[piv][c]))
        piv = i;
    for (int j = 0; j < 2 * np; j++) {
      double t = m[c][j];
      m[c][j] = m[piv][j];
      m[piv][j] = t;
    }
    double d = m[c][c];
    for (int j = 0; j < 2 * np; j++)
      m[c][j] /= d;
    for (int i = 0; i < np; i++)
      if (i != c) {
        double f = m[i][c];
        for (int j = 0; j < 2 * np; j++)
          m[i][j] -= f * m[c][j];
      }
  }
  for (int i = 0; i < np; i++)
    for (int j = 0; j < np; j++)
      out[i][j] = m[i][j + np];
}

/* For the current data sets R (f drawn with this noise fraction): the weights w[k], N^-1, the
 * exact standard errors se[j] (relative) and the linear estimate d[j] (relative; d may be
 * NULL). */
static inline void synth_lin_estimate(const struct synth_lin *L, const struct synth_rec *R,
                                      double noise, double w[SYNTH_LIN_MAX_REC],
                                      double Ninv[SYNTH_LIN_MAX_P][SYNTH_LIN_MAX_P], double *se,
                                      double *d)
{
  int np = L->np;
  double N[SYNTH_LIN_MAX_P][SYNTH_LIN_MAX_P] = {{0}}, M[SYNTH_LIN_MAX_P][SYNTH_LIN_MAX_P] = {{0}};
  double g[SYNTH_LIN_MAX_P] = {0};
  for (int k = 0; k < L->nrec; k++) {
    double lo = INFINITY, hi = -INFINITY;
    for (size_t i = L->first[k]; i < L->end[k]; i++) {
      lo = fmin(lo, R[k].f[i]);
      hi = fmax(hi, R[k].f[i]);
    }
    w[k] = 1.0 / (hi - lo);
    double s2 = pow(w[k] * noise * R[k].range, 2);
    for (size_t i = L->first[k]; i < L->end[k]; i++) {
      double nz = w[k] * (R[k].f[i] - R[k].clean[i]);
      for (int a = 0; a < np; a++) {
        g[a] += w[k] * L->J[k][a][i] * nz;
        for (int b = 0; b < np; b++) {
          double t = w[k] * w[k] * L->J[k][a][i] * L->J[k][b][i];
          N[a][b] += t;
          M[a][b] += t * s2;
        }
      }
    }
  }
  synth_inv(np, N, Ninv);
  for (int a = 0; a < np; a++) {
    double c = 0, da = 0;
    for (int b = 0; b < np; b++) {
      da += Ninv[a][b] * g[b];
      for (int e = 0; e < np; e++)
        c += Ninv[a][b] * M[b][e] * Ninv[e][a];
    }
    se[a] = sqrt(c);
    if (d)
      d[a] = da;
  }
}

#endif
