/*
 * test_core_calib_sens.c - forward sensitivities (core/hsu_sens.c) and the calibration's
 * stopping rule (core/hsu_calib.c), issue 12 item 4.
 *
 * Independent references:
 *  (c) the sensitivities dF(t_i)/dp_j against central differences of solutions integrated at
 *      rtol 1e-10 (absolute tolerances following it, 1e-4 of the defaults), step 1e-4 of the parameter,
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

/* (c) */
static void test_sens_vs_central_differences(void)
{
  struct hsu_params p;
  issue_unit(&p);
  static struct rec R;
  make_record(&R, &p, 0.05, 1.5, 3, 100, 0.0);
  size_t n = R.r.n;
  const char *names[6] = {names4[0], names4[1], names4[2], names4[3], "gas_volume",
                          "piston_friction"};
  int par[6];
  for (int j = 0; j < 6; j++)
    par[j] = hsu_param_index(names[j]);
  static double F[1000], F0[1000], Fp[1000], Fm[1000], dF[6 * 1000];
  struct hsu_control c = {0};
  c.rtol = 1e-6; /* atol_scale 0: the absolute tolerances follow rtol (MODEL 5) */
  struct hsu_err e;
  /* the driver without parameters is hsu_run */
  CHECK(hsu_record_sens(&p, &R.r, NULL, NULL, 0, &c, 0, F0, NULL, NULL, &e) == 0, "%s", e.text);
  CHECK(hsu_record_model(&p, &R.r, &c, F, NULL, NULL, &e) == 0, "%s", e.text);
  double dmax = 0;
  for (size_t i = 0; i < n; i++)
    dmax = fmax(dmax, fabs(F0[i] - F[i]));
  printf("sensitivity driver without parameters vs hsu_run: max |dF| %.3g N\n", dmax);
  CHECK(dmax == 0.0, "the driver differs from hsu_run by %.3g N", dmax);

  size_t first, end;
  CHECK(hsu_record_window(&R.r, &first, &end, &e) == 0, "%s", e.text);
  struct hsu_control ct = {0};
  ct.rtol = 1e-10; /* and the absolute tolerances 1e-4 of the defaults */
  /* Both settings of the error control. Limits from the measurement (rms relative error over
   * the analysed samples, errcon on: 0.1-3 %, off: 5-24 %), each with a margin of 2: the
   * larger errors sit at the entrained-air chamber collapse, whose timing the solution at
   * rtol 1e-6 resolves less finely than the reference. */
  for (int mode = 0; mode < 2; mode++) {
    int flags = mode ? HSU_SENS_NO_ERRCON : 0;
    CHECK(hsu_record_sens(&p, &R.r, par, NULL, 6, &c, flags, F, dF, NULL, &e) == 0, "%s", e.text);
    for (int j = 0; j < 6; j++) {
      struct hsu_params q = p;
      double *v = hsu_param_ref(&q, par[j]), v0 = *v, h = 1e-4 * fabs(v0);
      *v = v0 + h;
      CHECK(hsu_record_sens(&q, &R.r, NULL, NULL, 0, &ct, 0, Fp, NULL, NULL, &e) == 0, "%s", e.text);
      *v = v0 - h;
      CHECK(hsu_record_sens(&q, &R.r, NULL, NULL, 0, &ct, 0, Fm, NULL, NULL, &e) == 0, "%s", e.text);
      double e2 = 0, c2 = 0;
      for (size_t i = first; i < end; i++) {
        double cd = (Fp[i] - Fm[i]) / (2 * h), d = cd - dF[(size_t)j * n + i];
        e2 += d * d;
        c2 += cd * cd;
      }
      double rel = sqrt(e2 / c2);
      printf("errcon %s: %-24s rms |dF/dp|*p %9.4g N, rms relative error %.3g\n",
             mode ? "off" : "on ", names[j], sqrt(c2 / (double)(end - first)) * fabs(v0), rel);
      CHECK(rel < (mode ? 0.5 : 0.06), "%s: rms relative error %.3g", names[j], rel);
    }
  }
}

/* the cost (sum of squared residuals) of the calibration's records at p, by hsu_validate */
static double cost_at(const struct hsu_params *p, const struct rec *R, int nr,
                      const struct hsu_control *c)
{
  struct hsu_record r[3];
  for (int k = 0; k < nr; k++)
    r[k] = R[k].r;
  struct hsu_validation v;
  struct hsu_err e;
  if (hsu_validate(p, r, (size_t)nr, c, &v, &e)) {
    printf("validate: %s\n", e.text);
    return NAN;
  }
  double s = v.overall.rms_error * v.overall.rms_error * (double)v.overall.samples;
  hsu_validation_free(&v);
  return s;
}

/* (a) */
static void test_true_minimum(void)
{
  struct hsu_params truth;
  issue_unit(&truth);
  static struct rec R[3];
  const double A[3] = {0.04, 0.06, 0.05}, fr[3] = {1.0, 1.5, 2.0};
  rng_state = 7;
  for (int k = 0; k < 3; k++)
    make_record(&R[k], &truth, A[k], fr[k], 3, 100, 0.005);
  struct hsu_record r[3] = {R[0].r, R[1].r, R[2].r};
  struct hsu_calib_free fp[4] = {{hsu_param_index(names4[0]), 0.3, 1.0},
                                 {hsu_param_index(names4[1]), 5e8, 3e9},
                                 {hsu_param_index(names4[2]), 0.0, 0.02},
                                 {hsu_param_index(names4[3]), 5e5, 8e6}};
  struct hsu_params start = truth;
  start.discharge_coefficient = 0.6;
  start.bulk_modulus = 1.5e9;
  start.entrained_air = 0.0; /* on its lower bound: the paper's value */
  start.gas_precharge_pressure = 2.5e6;
  struct hsu_calib_result res;
  struct hsu_err e;
  CHECK(hsu_calibrate(&start, fp, 4, r, 3, NULL, NULL, &res, &e) == 0, "%s", e.text);
  printf("calibration: %s (lmder: %s), %d iterations, %d restarts, %ld sensitivity runs\n",
         res.termination, res.lm_termination, res.iterations, res.restarts,
         res.sensitivity_runs);
  CHECK(res.converged, "%s", res.termination);
  CHECK(res.start[2] > 0.0 && res.start[2] <= 1e-6 * 0.02 * 1.0000001, "start on the bound moved to %.3g", res.start[2]);
  struct hsu_control c = {0};
  c.rtol = HSU_CALIB_RTOL;
  double s0 = cost_at(&res.fitted, R, 3, &c);
  CHECK(fabs(s0 - res.cost) <= 1e-9 * s0, "validate cost %.9g, calibration %.9g", s0, res.cost); /* the same model as the calibration's */
  for (int j = 0; j < 4; j++) {
    double tv = *hsu_param_ref(&truth, fp[j].param);
    printf("  %-24s true %-10.6g fit %-10.6g se %-9.3g (%+.2f se)\n", names4[j], tv,
           res.value[j], res.standard_error[j], (res.value[j] - tv) / res.standard_error[j]);
    for (int side = -1; side <= 1; side += 2) {
      struct hsu_params q = res.fitted;
      double *v = hsu_param_ref(&q, fp[j].param);
      *v = fmin(fmax(*v + side * res.standard_error[j], fp[j].lower), fp[j].upper);
      double s = cost_at(&q, R, 3, &c);
      printf("    %+d se: cost %+.4g of %.6g\n", side, s - s0, s0);
      CHECK(s >= s0, "a step of %+d se in %s lowers the cost", side, names4[j]);
    }
  }
  double st = cost_at(&truth, R, 3, &c);
  printf("  cost at the truth %.6g, at the answer %.6g\n", st, s0);
  CHECK(st >= s0, "the cost at the truth is lower than at the answer");
  hsu_calib_result_free(&res);
}

int main(void)
{
  test_sens_vs_central_differences();
  test_true_minimum();
  printf("test_core_calib_sens: %d failures\n", failures);
  return failures != 0;
}
