/*
 * test_core_calib_coverage_slow.c - the calibration's standard errors are honest (issue 12
 * item 4, test (b)): 20 synthetic data sets from hsusim's own model (the unit, entrained
 * air 0.003; three records of 40, 60 and 50 mm at 1, 1.5 and 2 Hz; Gaussian force noise of
 * 0.5 % of each record's force range, seeds 1..20), four free parameters
 * (discharge_coefficient, bulk_modulus, gas_volume, gas_precharge_pressure). The true value
 * must lie within +-2 reported standard errors in at least 85 % of the 80 parameter instances
 * and within 3 % of the truth in all of them (the criteria).
 *
 * The reference is independent of the calibration: the truth that made the data. If the
 * standard errors sigma_hat*sqrt(diag((J^T J)^-1)) are right, (fit - truth)/se is standard
 * normal and 95.4 % of the instances lie within 2; 85 % leaves room for the sampling spread of
 * 80 instances (binomial standard deviation 2.3 %; the four of one set are correlated) and
 * for the linearisation. A Jacobian that is wrong, a fit that stops short of the minimum or
 * residuals that are not independent (a model bias) show up as a coverage well below 95 %.
 *
 * Why not the issue's own four (entrained_air instead of gas_volume): with these records and
 * 0.5 % noise the standard error of entrained_air is 15-25 % of its value (predicted from
 * J^T J at the truth and observed), so no estimator can lie within 3 % of it in all 20 sets,
 * and over +-2 standard errors (+-50 %) its effect on the force is far from linear, so the
 * linearised interval is not a 95 % interval: measured on seeds 1-5, 15 of 20 instances within
 * 2 standard errors, entrained_air off by -63 % (-3.2 se) and -41 % (-2.1 se), its correlated
 * partners bulk_modulus and discharge_coefficient pulled out with it. With gas_volume in its
 * place every parameter's predicted relative standard error is below 1 % (0.04 % Cd, 0.9 %
 * beta, 0.7 % V0, 0.2 % P0), the regime in which both criteria are meaningful.
 *
 * Weighting. The noise is 0.5 % of each record's own force range (25, 95 and 112 N for the
 * three records), so the residuals of an unweighted fit do not share one variance, and
 * sigma_hat^2 (J^T J)^-1 with the pooled sigma_hat (82 N) is not their covariance: the
 * parameters the noisy records determine get standard errors up to 1.4 times too small.
 * Measured unweighted on seeds 1-9: 29 of 36 instances within 2 standard errors (81 %),
 * bulk_modulus at +3.0 and -3.0 standard errors, while a Gauss-Newton step from the answer
 * moved no parameter by more than 0.23 standard errors (the fit is at the minimum; the
 * standard errors were what was wrong). The fit therefore weights each record by 1/range
 * (HSU_CALIB_WEIGHT_RANGE), which makes the weighted residuals' variance equal, the
 * assumption of the standard-error formula (MODEL 5), as a user with rig noise proportional to
 * the force range should. Measured weighted (this test): 72 of 80 within 2 standard errors
 * (90 %), all 80 within 3 %; the rms of (fit - truth)/se is 1.30, 1.59, 1.01, 1.02 for Cd,
 * beta, V0, P0 (1 if right).
 *
 * (2) Why bulk_modulus's rms is 1.6: these 20 noise draws, not the calibration. The test also
 * computes the linear least-squares estimate at the truth, d_lin = N^-1 Jw^T (w n) with the
 * data set's own noise n and J accurate (rtol 1e-8, the sensitivities' error control on), and
 * its exact standard error se_true (tests/calib_synth.h, synth_lin). d_lin/se_true is
 * standard normal for every data set whatever J is; over seeds 1-20 its rms is 1.28, 1.51,
 * 0.85, 0.88 for Cd, beta, V0, P0 (the same pattern as the fits), over seeds 1-400 1.01, 1.00,
 * 0.98, 0.91 (`build/bin/bench_core_calib_coverage 400 range linear-only`). So the first 20
 * data sets happen to push beta out by 1.5 standard errors rms (sum of squares 45 for 20
 * degrees of freedom: a 1-in-1000 draw for one parameter, 1 in 250 for the worst of four), and
 * the calibration follows them. Measured per instance (printed): the fit lies within 0.34
 * se_true of d_lin for Cd and beta, within 1.23 for V0 and P0 (seed 6; the pair is strongly
 * correlated and the one-standard-error stopping rule lets a fit stop a few tenths of a
 * standard error short along that valley: a Gauss-Newton step from seed 2's answer moves
 * both by 0.38); the reported standard error is se_true times 0.87-1.13 for Cd and beta,
 * 0.77-1.22 for V0 and P0 (sigma_hat's own spread over 296 degrees of freedom is 4 %, the rest
 * is the Jacobian taken at the fit rather than at the truth; the calibration's Jacobian
 * without the sensitivities' error control moves se by 1 %: bench, "se of the calibration's
 * Jacobian at the truth"). Both are checked per instance with limits of about 1.2 times the
 * worst measured (DEV_MAX, RATIO_LO, RATIO_HI): a standard error 1.6 times too small (ratio
 * 0.62), a wrong Jacobian, a model bias or a stop far from the minimum fail here whatever the
 * noise draws. The seeds stay 1-20: the coverage criteria are
 * the issue's, and changing seeds until they look better would be checking less.
 *
 * Record length and run time. Each record is two whole cycles, the first a settle cycle (the
 * shortest a record can be, hsu_calib.h), at 100 samples a cycle: 300 analysed samples for 4
 * parameters (the standard errors scale as 1/sqrt(m), which both criteria allow for: the
 * largest predicted relative standard error, 0.9 %, puts 3 % at 3.2 standard errors). The
 * starts are 5 % off the truth (the sign alternating with seed and parameter): coverage is a
 * property of the minimum, not of the way there (convergence from 30 % off is the benchmark's
 * and test (a)'s). 20 calibrations; skipped in the sanitizer pass.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hsu.h"
#include "hsu_calib.h"

#include "calib_synth.h"
#include "check.h"

/* (2)'s limits per instance, from the measurement (printed): see the header */
#define DEV_MAX 1.5
#define RATIO_LO 0.65
#define RATIO_HI 1.45

static const char *const *const names4 = synth_cov_names;

int main(void)
{
  int inside2 = 0, total = 0, within3 = 0, sets = 0;
  double zsum2 = 0;
  static struct synth_rec R[3];
  struct hsu_params truth;
  synth_cov_truth(&truth);
  /* the noise-free records of the truth, once for all seeds (calib_synth.h) */
  for (int k = 0; k < 3; k++) {
    struct sim_err e;
    CHECK(synth_clean(&R[k], &truth, synth_amp[k], synth_freq[k], 2, 100, 1e-8, &e) == 0, "%s", e.text);
  }
  /* the linear reference (header, (2)): sensitivities at the truth, rtol 1e-8, error control */
  static struct synth_lin L;
  {
    int param[4];
    struct sim_err e;
    for (int j = 0; j < 4; j++)
      param[j] = hsu_param_index(names4[j]);
    CHECK(synth_lin_init(&L, &truth, R, 3, param, 4, 1e-8, 0, &e) == 0, "%s", e.text);
  }
  double zlin2[4] = {0}, zfit2[4] = {0}, devmax = 0, ratio_lo = INFINITY, ratio_hi = 0;
  for (int seed = 1; seed <= 20; seed++) {
    synth_cov_draw(R, seed);
    struct hsu_calib_free fp[4];
    struct hsu_calib_result res;
    struct sim_err e;
    /* weighted by range: the noise model of the data (header) */
    if (synth_cov_fit(&truth, R, seed, HSU_CALIB_WEIGHT_RANGE, fp, &res, &e)) {
      CHECK(0, "seed %d: %s", seed, e.text);
      continue;
    }
    sets++;
    CHECK(res.converged, "seed %d: %s", seed, res.termination);
    printf("seed %2d (%d it, %d restarts):", seed, res.iterations, res.restarts);
    double w[3], Ninv[4][4], se_true[4], d_lin[4];
    synth_lin_estimate(&L, R, 0.005, w, Ninv, se_true, d_lin);
    for (int j = 0; j < 4; j++) {
      double tv = *hsu_param_ref(&truth, fp[j].param);
      double z = (res.value[j] - tv) / res.standard_error[j], rel = res.value[j] / tv - 1.0;
      double zf = rel / se_true[j], zl = d_lin[j] / se_true[j];
      double ratio = res.standard_error[j] / tv / se_true[j];
      printf(" %+.2f se (%+.3f %%; lin %+.2f, se/se_true %.2f)", z, 100 * rel, zl, ratio);
      total++;
      zsum2 += z * z;
      inside2 += fabs(z) <= 2.0;
      within3 += fabs(rel) <= 0.03;
      zlin2[j] += zl * zl;
      zfit2[j] += zf * zf;
      devmax = fmax(devmax, fabs(zf - zl));
      ratio_lo = fmin(ratio_lo, ratio);
      ratio_hi = fmax(ratio_hi, ratio);
      CHECK(fabs(zf - zl) <= DEV_MAX, "seed %d %s: the fit is %.2f se_true from the linear "
            "estimate", seed, names4[j], zf - zl);
      CHECK(ratio >= RATIO_LO && ratio <= RATIO_HI, "seed %d %s: se/se_true %.3f", seed,
            names4[j], ratio);
    }
    printf("\n");
    fflush(stdout);
    hsu_calib_result_free(&res);
  }
  printf("within 2 standard errors: %d of %d (%.1f %%; 95.4 %% expected); rms of "
         "(fit - truth)/se %.2f (1 expected); within 3 %%: %d of %d\n",
         inside2, total, 100.0 * inside2 / (total ? total : 1), sqrt(zsum2 / (total ? total : 1)),
         within3, total);
  for (int j = 0; j < 4; j++)
    printf("  %-24s rms over the sets: (fit - truth)/se_true %.2f, linear estimate at the "
           "truth d_lin/se_true %.2f (standard normal for any data set: what these 20 noise "
           "draws alone imply)\n",
           names4[j], sqrt(zfit2[j] / (sets ? sets : 1)), sqrt(zlin2[j] / (sets ? sets : 1)));
  printf("largest |fit - d_lin| %.2f se_true (limit %.2f); se/se_true in [%.3f, %.3f] "
         "(limits %.2f, %.2f)\n",
         devmax, DEV_MAX, ratio_lo, ratio_hi, RATIO_LO, RATIO_HI);
  CHECK(sets == 20, "%d of 20 calibrations ran", sets);
  CHECK(inside2 >= 0.85 * total, "%d of %d within 2 se", inside2, total);
  CHECK(within3 == total, "%d of %d within 3 %%", within3, total);
  printf("test_core_calib_coverage_slow: %d failures\n", failures);
  return failures != 0;
}
