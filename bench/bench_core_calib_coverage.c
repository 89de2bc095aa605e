/*
 * bench_core_calib_coverage.c - a measurement (not a test) of the calibration's standard
 * errors, issue 12 item 4 (b): 20 synthetic data sets from hsusim's own model (the issue's
 * unit, entrained air 0.003; three records of two cycles, 40, 60 and 50 mm at 1, 1.5 and 2 Hz,
 * 100 samples a cycle, the first cycle settling; Gaussian force noise of 0.5 % of each record's
 * force range, seeds 1..N), four free parameters (discharge_coefficient, bulk_modulus,
 * gas_volume, gas_precharge_pressure) started 5 % off. Prints, per set, (fit - truth) in
 * reported standard errors and in %, and at the end how many of the instances lie within 2
 * standard errors (95.4 % if the standard errors are right) and within 3 % (the issue's
 * criteria: at least 85 % and all), and the rms of (fit - truth)/se per parameter (1 if right).
 *
 * Usage: bench_core_calib_coverage [sets [force|range [linear]]]   (default 20 range)
 *   linear: also the linear analysis at the truth (below, lin_*); linear-only: that alone,
 *   without the fits (seconds: it shows what the data sets' noise alone implies)
 *   range: residuals weighted by 1/(force range of the record), the noise model of the data
 *   force: unweighted (the pooled sigma_hat then mixes 25, 95 and 112 N of noise)
 * About 10 s of CPU per set. Findings so far: docs/parts/rig.md, Limits.
 *
 * Why not the issue's own four (entrained_air instead of gas_volume): its standard error with
 * these records is 15-25 % of its value, so it cannot lie within 3 % in every set.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hsu.h"
#include "hsu_calib.h"

#include "../tests/calib_synth.h"


static const char *const *const names4 = synth_cov_names;


/* ---- the linear analysis (third argument "linear" or "linear-only"): where do the standard
 * errors go wrong? The reference is the linear least-squares estimate at the truth
 * (calib_synth.h, synth_lin): with J accurate (rtol 1e-8, the sensitivities' error control
 * on), d_lin/se_true is exactly standard normal for every data set. Per set it prints, in
 * se_true: the fit's error, d_lin and their difference (the part that is not linear least
 * squares at the truth: nonlinearity, the model's integration error, a stop short of the
 * minimum), the model's own bias at the truth at the calibration's rtol (its error against
 * the data's clean force, projected like the noise), the reported standard error over se_true
 * (sigma_hat and the Jacobian at the fit), and the Gauss-Newton step from the fit (with J at
 * the fit, rtol 1e-8): near 0 when the fit is at the minimum. linear-only skips the fits. */
struct lin {
  int on;
  struct synth_lin acc, cal; /* J at the truth: accurate; at the calibration's settings */
  double zfit2[4], zlin2[4], zdev2[4], ratio[4], zbias[4], gn2[4];
};

static void lin_set(struct lin *L, const struct synth_rec *R, const double fit_rel[4],
                    const double se_rep_rel[4])
{
  double w[3], Ninv[4][4], se[4], d[4], gb[4] = {0};
  synth_lin_estimate(&L->acc, R, 0.005, w, Ninv, se, d);
  for (int k = 0; k < 3; k++)
    for (size_t i = L->acc.first[k]; i < L->acc.end[k]; i++) {
      double b = w[k] * (L->cal.F[k][i] - R[k].clean[i]); /* the model's error at the truth */
      for (int a = 0; a < 4; a++)
        gb[a] -= w[k] * L->acc.J[k][a][i] * b;
    }
  printf("    linear:");
  for (int a = 0; a < 4; a++) {
    double db = 0;
    for (int b = 0; b < 4; b++)
      db += Ninv[a][b] * gb[b];
    double zl = d[a] / se[a];
    L->zlin2[a] += zl * zl;
    L->zbias[a] = db / se[a];
    if (!fit_rel) { /* linear-only */
      printf(" %+.2f", zl);
      continue;
    }
    double zf = fit_rel[a] / se[a];
    printf(" [fit %+.2f lin %+.2f dev %+.2f bias %+.3f se_rep/se %.2f]", zf, zl, zf - zl,
           db / se[a], se_rep_rel[a] / se[a]);
    L->zfit2[a] += zf * zf;
    L->zdev2[a] += (zf - zl) * (zf - zl);
    L->ratio[a] += se_rep_rel[a] / se[a];
  }
  printf("\n");
}

/* The Gauss-Newton step from the fit, in se_true: d = -(J^T J)^-1 J^T r with J and the
 * weighted residuals r at the fitted parameters. */
static int lin_gn(struct lin *L, const struct hsu_params *fitted, const struct synth_rec *R,
                  const int *param, const double *truthv, double gn[4])
{
  static struct synth_lin at;
  double w[3], Ninv0[4][4], se[4], N[4][4] = {{0}}, g[4] = {0}, Ninv[4][4];
  struct sim_err e;
  synth_lin_estimate(&L->acc, R, 0.005, w, Ninv0, se, NULL);
  if (synth_lin_init(&at, fitted, R, 3, param, 4, 1e-8, 0, &e)) {
    fprintf(stderr, "sens: %s\n", e.text);
    return 1;
  }
  for (int k = 0; k < 3; k++)
    for (size_t i = at.first[k]; i < at.end[k]; i++) {
      double r = w[k] * (at.F[k][i] - R[k].f[i]), Jr[4];
      for (int a = 0; a < 4; a++) /* relative to the truth, as se */
        Jr[a] = w[k] * at.J[k][a][i] / *hsu_param_ref((struct hsu_params *)fitted, param[a]) *
                truthv[a];
      for (int a = 0; a < 4; a++) {
        g[a] += Jr[a] * r;
        for (int b = 0; b < 4; b++)
          N[a][b] += Jr[a] * Jr[b];
      }
    }
  synth_inv(4, N, Ninv);
  for (int a = 0; a < 4; a++) {
    double dd = 0;
    for (int b = 0; b < 4; b++)
      dd -= Ninv[a][b] * g[b];
    gn[a] = dd / se[a];
  }
  return 0;
}

static void lin_report(const struct lin *L, const struct synth_rec *R, int sets, int fits)
{
  double w[3], Ninv[4][4], se[4], sec[4];
  synth_lin_estimate(&L->acc, R, 0.005, w, Ninv, se, NULL);
  synth_lin_estimate(&L->cal, R, 0.005, w, Ninv, sec, NULL);
  printf("linear analysis over %d sets (se_true: the exact standard error of linear least "
         "squares at the truth with the data's noise):\n",
         sets);
  for (int a = 0; a < 4; a++) {
    printf("  %-24s rms d_lin/se_true %.2f (1 expected), se_true %.3g %%, se of the "
           "calibration's Jacobian at the truth / se_true %.3f, bias of the model at the truth "
           "%+.3f se",
           names4[a], sqrt(L->zlin2[a] / sets), 100 * se[a], sec[a] / se[a], L->zbias[a]);
    if (fits)
      printf("; rms fit/se_true %.2f, rms (fit - d_lin)/se_true %.2f, mean se_rep/se_true "
             "%.2f, rms Gauss-Newton step from the fit %.3f",
             sqrt(L->zfit2[a] / sets), sqrt(L->zdev2[a] / sets), L->ratio[a] / sets,
             sqrt(L->gn2[a] / sets));
    printf("\n");
  }
}

int main(int argc, char **argv)
{
  int nsets = argc > 1 ? atoi(argv[1]) : 20;
  int weighting = (argc > 2 && !strcmp(argv[2], "force")) ? HSU_CALIB_WEIGHT_FORCE
                                                           : HSU_CALIB_WEIGHT_RANGE;
  int inside2 = 0, total = 0, within3 = 0, sets = 0;
  double z2[4] = {0};
  static struct synth_rec R[3];
  struct hsu_params truth;
  synth_cov_truth(&truth);
  for (int k = 0; k < 3; k++) { /* noise-free, once for all seeds (calib_synth.h) */
    struct sim_err e;
    if (synth_clean(&R[k], &truth, synth_amp[k], synth_freq[k], 2, 100, 1e-8, &e)) {
      fprintf(stderr, "model: %s\n", e.text);
      return 1;
    }
  }
  static struct lin L;
  int lin_only = argc > 3 && !strcmp(argv[3], "linear-only");
  if (argc > 3 && (!strcmp(argv[3], "linear") || lin_only)) {
    int param[4];
    struct sim_err e;
    for (int j = 0; j < 4; j++)
      param[j] = hsu_param_index(names4[j]);
    if (synth_lin_init(&L.acc, &truth, R, 3, param, 4, 1e-8, 0, &e) ||
        synth_lin_init(&L.cal, &truth, R, 3, param, 4, HSU_CALIB_RTOL, HSU_SENS_NO_ERRCON,
                       &e)) {
      fprintf(stderr, "sens: %s\n", e.text);
      return 1;
    }
    L.on = 1;
  }
  for (int seed = 1; seed <= nsets; seed++) {
    synth_cov_draw(R, seed);
    if (lin_only) { /* the linear estimate alone: no fit (fit columns 0) */
      printf("seed %2d", seed);
      lin_set(&L, R, NULL, NULL);
      sets++;
      continue;
    }
    struct hsu_calib_free fp[4];
    struct hsu_calib_result res;
    struct sim_err e;
    if (synth_cov_fit(&truth, R, seed, weighting, fp, &res, &e)) {
      printf("seed %d: %s\n", seed, e.text);
      continue;
    }
    sets++;
    printf("seed %2d (%d it, %s):", seed, res.iterations,
           res.converged ? "converged" : "NOT converged");
    for (int j = 0; j < 4; j++) {
      double tv = *hsu_param_ref(&truth, fp[j].param);
      double z = (res.value[j] - tv) / res.standard_error[j], rel = res.value[j] / tv - 1.0;
      printf(" %+.2f se (%+.3f %%)", z, 100 * rel);
      total++;
      z2[j] += z * z;
      inside2 += fabs(z) <= 2.0;
      within3 += fabs(rel) <= 0.03;
    }
    printf("\n");
    if (L.on) {
      double fit_rel[4], se_rel[4];
      for (int j = 0; j < 4; j++) {
        double tv = *hsu_param_ref(&truth, fp[j].param);
        fit_rel[j] = res.value[j] / tv - 1.0;
        se_rel[j] = res.standard_error[j] / tv;
      }
      lin_set(&L, R, fit_rel, se_rel);
      double gn[4], tv[4];
      int param[4];
      for (int j = 0; j < 4; j++) {
        param[j] = fp[j].param;
        tv[j] = *hsu_param_ref(&truth, fp[j].param);
      }
      if (lin_gn(&L, &res.fitted, R, param, tv, gn) == 0) {
        printf("    Gauss-Newton step from the fit (se_true):");
        for (int j = 0; j < 4; j++) {
          printf(" %+.3f", gn[j]);
          L.gn2[j] += gn[j] * gn[j];
        }
        printf("\n");
      }
    }
    fflush(stdout);
    hsu_calib_result_free(&res);
  }
  printf("%d sets, weighting %s: within 2 standard errors %d of %d (%.1f %%; 95.4 %% if right, "
         "issue: >= 85 %%), within 3 %% %d of %d (issue: all)\n",
         sets, weighting == HSU_CALIB_WEIGHT_RANGE ? "range" : "force", inside2, total,
         100.0 * inside2 / (total ? total : 1), within3, total);
  for (int j = 0; j < 4; j++)
    printf("  rms (fit - truth)/se %-24s %.2f (1 if right)\n", names4[j],
           sqrt(z2[j] / (sets ? sets : 1)));
  if (L.on && sets > 0)
    lin_report(&L, R, sets, !lin_only);
  return 0;
}
