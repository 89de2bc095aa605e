/*
 * test_core_calib_coverage_slow.c - the calibration's standard errors are honest (issue 12
 * item 4, test (b)): 20 synthetic data sets from hsusim's own model (the four parameters of
 * the issue, three records, 0.5 % Gaussian force noise, seeds 1..20); the true value must lie
 * within +-2 reported standard errors in at least 85 % of the 80 parameter instances (the
 * normal distribution puts 95.4 % there; 85 % leaves room for the 20-set sampling spread,
 * whose binomial standard deviation is 2.3 %, and for the linearisation) and within 3 % of
 * the truth in all. Slow (20 calibrations, about 6 minutes of CPU): skipped in the sanitizer
 * pass, run in the release pass.
 *
 * Independent references:
 *  (c) the sensitivities dF(t_i)/dp_j against central differences of solutions integrated at
 *      rtol 1e-10 (absolute tolerances 1e-6 of the defaults), step 1e-4 of the parameter,
 *      over the analysed samples of a record with entrained air; and the sensitivity driver
 *      without parameters against hsu_run itself (the same model, the same steps: equal to
 *      the last bit);
 *  (a) at the calibration's answer no step of +-1 standard error in any single parameter
 *      lowers the cost (MODEL 5), with the cost computed by hsu_validate (hsu_run), not by the
 *      calibration; and the cost at the true parameters is not lower than at the answer (the
 *      failure issue 12 documents: entrained_air 8 standard errors off, a lower cost at the
 *      truth); a start on a bound is accepted and moved inside.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hsu.h"
#include "hsu_calib.h"

#include "check.h"
/* the helpers below are shared with test_core_calib_sens.c by copy (tests stand alone) */

static const double two_pi = 6.283185307179586476925286766559;

static uint64_t rng_state;
static double uniform01(void)
{
  uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return ((double)(z >> 11) + 0.5) / 9007199254740992.0;
}
static double gauss(void)
{
  return sqrt(-2.0 * log(uniform01())) * cos(two_pi * uniform01());
}

struct rec {
  double t[1000], z[1000], f[1000];
  struct hsu_record r;
};

/* z = A sin(2 pi f t), `cycles` periods at spc samples, 1 settle cycle; force from the model
 * at rtol 1e-8 plus Gaussian noise of `noise` times the force range. */
static void make_record(struct rec *out, const struct hsu_params *p, double A, double f,
                        int cycles, int spc, double noise)
{
  size_t n = (size_t)cycles * (size_t)spc + 1;
  CHECK(n <= 1000, "record too long");
  for (size_t i = 0; i < n; i++) {
    out->t[i] = (double)i / (f * spc);
    out->z[i] = A * sin(two_pi * f * out->t[i]);
  }
  out->r = (struct hsu_record){out->t, out->z, out->f, n, f, 1};
  struct hsu_control c = {0};
  c.rtol = 1e-8;
  struct hsu_err e;
  CHECK(hsu_record_model(p, &out->r, &c, out->f, NULL, NULL, &e) == 0, "%s", e.text);
  double lo = out->f[0], hi = out->f[0];
  for (size_t i = 0; i < n; i++) {
    lo = fmin(lo, out->f[i]);
    hi = fmax(hi, out->f[i]);
  }
  for (size_t i = 0; i < n; i++)
    out->f[i] += noise * (hi - lo) * gauss();
}

static void issue_unit(struct hsu_params *p)
{
  hsu_params_paper_test_unit(p);
  p->entrained_air = 0.003;
}

static const char *const names4[4] = {"discharge_coefficient", "bulk_modulus", "entrained_air",
                                      "gas_precharge_pressure"};

int main(void)
{
  const double A[3] = {0.04, 0.06, 0.05}, fr[3] = {1.0, 1.5, 2.0};
  const double lo[4] = {0.3, 5e8, 0.0, 5e5}, hi[4] = {1.0, 3e9, 0.02, 8e6};
  int inside2 = 0, total = 0, within3 = 0, sets = 0;
  static struct rec R[3];
  for (int seed = 1; seed <= 20; seed++) {
    struct hsu_params truth;
    issue_unit(&truth);
    rng_state = (uint64_t)seed * 1000003u;
    for (int k = 0; k < 3; k++)
      make_record(&R[k], &truth, A[k], fr[k], 3, 100, 0.005);
    struct hsu_record r[3] = {R[0].r, R[1].r, R[2].r};
    struct hsu_calib_free fp[4];
    struct hsu_params start = truth;
    for (int j = 0; j < 4; j++) {
      fp[j] = (struct hsu_calib_free){hsu_param_index(names4[j]), lo[j], hi[j]};
      /* starts 20 % off, the sign alternating with the seed and the parameter */
      *hsu_param_ref(&start, fp[j].param) *= ((seed + j) % 2) ? 1.2 : 0.8;
    }
    struct hsu_calib_result res;
    struct hsu_err e;
    if (hsu_calibrate(&start, fp, 4, r, 3, NULL, NULL, &res, &e)) {
      CHECK(0, "seed %d: %s", seed, e.text);
      continue;
    }
    sets++;
    CHECK(res.converged, "seed %d: %s", seed, res.termination);
    printf("seed %2d:", seed);
    for (int j = 0; j < 4; j++) {
      double tv = *hsu_param_ref(&truth, fp[j].param);
      double z = (res.value[j] - tv) / res.standard_error[j], rel = res.value[j] / tv - 1.0;
      printf(" %s %+.2f se (%+.2f %%)", names4[j], z, 100 * rel);
      total++;
      inside2 += fabs(z) <= 2.0;
      within3 += fabs(rel) <= 0.03;
    }
    printf("\n");
    hsu_calib_result_free(&res);
  }
  printf("within 2 standard errors: %d of %d (%.1f %%); within 3 %%: %d of %d\n", inside2, total,
         100.0 * inside2 / (total ? total : 1), within3, total);
  CHECK(sets == 20, "%d of 20 calibrations ran", sets);
  CHECK(inside2 >= 0.85 * total, "%d of %d within 2 se", inside2, total);
  CHECK(within3 == total, "%d of %d within 3 %%", within3, total);
  printf("test_core_calib_coverage_slow: %d failures\n", failures);
  return failures != 0;
}
