/*
 * calib_synth.h - synthetic rig records for the calibration's tests and benchmarks
 * (tests/test_core_calib_sens.c, tests/test_core_calib_coverage_slow.c,
 * bench/bench_core_calib_coverage.c): one random stream, one Gaussian and one record maker, so
 * that the three measure the same data sets; and the calibration problems shared by a test
 * and a benchmark (also tests/test_core_calib.c and bench/bench_core_calib.c).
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
 * The problems (end of the file): the data, bounds and starts of the coverage and the
 * identifiability fits, each shared by a test and a benchmark.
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

/* ---- the calibration problems the tests and benchmarks share */

/* Three records, their rod amplitudes (m) and frequencies (Hz). */
static const double synth_amp[3] = {0.04, 0.06, 0.05}, synth_freq[3] = {1.0, 1.5, 2.0};

/* The coverage problem (test_core_calib_coverage_slow (b), bench_core_calib_coverage): the
 * paper's unit with entrained air 0.003 (synth_cov_truth), four free parameters within these
 * bounds, the noise-free records of synth_amp/synth_freq over 2 cycles of 100 samples. */
static const char *const synth_cov_names[4] = {"discharge_coefficient", "bulk_modulus",
                                               "gas_volume", "gas_precharge_pressure"};
static const double synth_cov_lo[4] = {0.3, 5e8, 5e-5, 5e5}, synth_cov_hi[4] = {1.0, 3e9, 1e-3,
                                                                                8e6};

static inline void synth_cov_truth(struct hsu_params *truth)
{
  hsu_params_paper_test_unit(truth);
  truth->entrained_air = 0.003;
}

/* Data set `seed` (1, 2, ...): the 0.5 % noise on the noise-free records R[3]. */
static inline void synth_cov_draw(struct synth_rec R[3], int seed)
{
  uint64_t rng = (uint64_t)seed * 1000003u;
  for (int k = 0; k < 3; k++)
    synth_noise(&R[k], 0.005, &rng);
}

/* The fit of the drawn data set `seed` from a start 5 % off the truth (up and down in turn
 * over the parameters and the seeds), with the given weighting (hsu_calib_options); fp[4]
 * receives the free parameters. Returns hsu_calibrate's result. */
static inline int synth_cov_fit(const struct hsu_params *truth, const struct synth_rec R[3],
                                int seed, int weighting, struct hsu_calib_free fp[4],
                                struct hsu_calib_result *res, struct sim_err *e)
{
  struct hsu_record r[3] = {R[0].r, R[1].r, R[2].r};
  struct hsu_params start = *truth;
  for (int j = 0; j < 4; j++) {
    fp[j] = (struct hsu_calib_free){hsu_param_index(synth_cov_names[j]), synth_cov_lo[j],
                                    synth_cov_hi[j]};
    *hsu_param_ref(&start, fp[j].param) *= ((seed + j) % 2) ? 1.05 : 0.95;
  }
  struct hsu_calib_options opt = {0};
  opt.weighting = weighting;
  return hsu_calibrate(&start, fp, 4, r, 3, &opt, NULL, res, e);
}

/* The identifiability problem (test_core_calib, bench_core_calib): the paper's unit with
 * entrained air 0.005 and four changed parameters (the truth), fitted in those four within
 * these bounds (fp[4]) to records of synth_amp/synth_freq. */
static const char *const synth_ident_names[4] = {"orifice_area", "gas_precharge_pressure",
                                                 "gas_volume", "piston_friction"};

static inline void synth_ident_problem(struct hsu_params *truth, struct hsu_calib_free fp[4])
{
  hsu_params_paper_test_unit(truth);
  truth->entrained_air = 0.005; /* a typical oil (MODEL 1.5): physical pressures */
  truth->orifice_area = 1.8e-6;
  truth->gas_precharge_pressure = 2.3e6;
  truth->gas_volume = 2.2e-4;
  truth->piston_friction = 150.0;
  const double lo[4] = {3e-7, 5e5, 5e-5, 0.0}, hi[4] = {1e-5, 8e6, 1e-3, 2000.0};
  for (int j = 0; j < 4; j++)
    fp[j] = (struct hsu_calib_free){hsu_param_index(synth_ident_names[j]), lo[j], hi[j]};
}

#endif
