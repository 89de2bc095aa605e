/*
 * test_core_calib_sens.c - forward sensitivities (core/hsu_sens.c) and the calibration's
 * stopping rule (core/hsu_calib.c), issue 12 item 4.
 *
 * Independent references:
 *  (c) the sensitivities dF(t_i)/dp_j (under error control, limit 3 %; and without, the
 *      calibration's steering mode, limit 25 % on six of them) of nine representative
 *      parameters (all 28 calibratable fields with -DSENS_ALL) against central differences of
 *      solutions integrated at rtol 1e-10 (absolute tolerances following it, 1e-4 of the
 *      defaults), over the analysed samples of a record with entrained air; and the
 *      sensitivity driver without parameters against hsu_run itself (the same model, the
 *      same steps: equal to the last bit);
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

#include "calib_synth.h"
#include "check.h"

#ifdef SENS_ALL
#define SENS_ALL_ON 1
#else
#define SENS_ALL_ON 0
#endif
#ifndef SENS_TEST_NAME
#define SENS_TEST_NAME "test_core_calib_sens"
#endif

/* a record of calib_synth.h; the data's force at rtol 1e-8 */
static void make_record(struct synth_rec *out, const struct hsu_params *p, double A, double f,
                        int cycles, int spc, double noise, uint64_t *rng)
{
  struct sim_err e;
  CHECK(synth_clean(out, p, A, f, cycles, spc, 1e-8, &e) == 0, "%s", e.text);
  if (noise > 0.0)
    synth_noise(out, noise, rng);
}

static void issue_unit(struct hsu_params *p)
{
  hsu_params_paper_test_unit(p);
  p->entrained_air = 0.003;
}

static const char *const names4[4] = {"discharge_coefficient", "bulk_modulus", "entrained_air",
                                      "gas_precharge_pressure"};

/* The units of (c): the issue's unit with an ambient pressure of one atmosphere, so that every
 * unit parameter is nonzero, for the 20 unit parameters; and the same with the valves of the
 * preset paper-test-unit-valved (MODEL 6.2: compression cracks at 0.8 MPa, rebound at 3 MPa)
 * for the 8 valve parameters (with the valves the pressures stay low and the floating piston,
 * chamber volume and friction sensitivities shrink to 0.1 N per 100 %: they are checked on
 * the unit without valves, where they are hundreds of N). */
static void sens_unit(struct hsu_params *p, int valved)
{
  issue_unit(p);
  p->ambient_pressure = 101325.0;
  const double pc[2] = {0.8e6, 3.0e6};
  for (int d = 0; valved && d < 2; d++)
    p->valves[d] = (struct hsu_valve){1, pc[d], 5e-11, 1e-4, 0.7};
}

/* (c) for the calibratable parameters (hsu_param_name) of one of the two units: all 28
 * (compiled with -DSENS_ALL: 56 reference runs, about 40 s of CPU; measured for the commit
 * that turned the error control on, figures in core/hsu_sens.c), or a representative nine
 * (this test, also in the sanitizer pass): the issue's four; the three that set the floating
 * piston's ringing frequency, whose sensitivities without error control were ~130 % off
 * (upper_chamber_volume, floating_piston_mass, floating_piston_area); the lower chamber
 * volume (its explicit part cancels J s to 1e-3); gravity, a sensitivity of 1.6 N (5e-4 of the
 * force), whose reference needs the larger difference step below */
static int in_subset(const char *name)
{
#ifdef SENS_ALL
  (void)name;
  return 1;
#else
  static const char *const sub[] = {"discharge_coefficient", "bulk_modulus", "entrained_air",
                                    "gas_precharge_pressure", "upper_chamber_volume",
                                    "floating_piston_mass", "floating_piston_area",
                                    "lower_chamber_volume", "gravity"};
  for (size_t i = 0; i < sizeof sub / sizeof sub[0]; i++)
    if (!strcmp(name, sub[i]))
      return 1;
  return 0;
#endif
}

/* The reference dF/dp_j: central differences of solutions at rtol 1e-10 (absolute tolerances
 * 1e-4 of the defaults), step h*|p_j|, into cd[n]. */
static void central_difference(const struct hsu_params *p, const struct hsu_record *r, int par,
                               double h, double *cd)
{
  static double Fp[1000], Fm[1000];
  struct sim_control ct = {0};
  ct.rtol = 1e-10; /* and the absolute tolerances 1e-4 of the defaults */
  struct sim_err e;
  struct hsu_params q = *p;
  double *v = hsu_param_ref(&q, par), v0 = *v, dv = h * fabs(v0);
  *v = v0 + dv;
  CHECK(hsu_record_sens(&q, r, NULL, NULL, 0, &ct, 0, Fp, NULL, NULL, &e) == 0, "%s", e.text);
  *v = v0 - dv;
  CHECK(hsu_record_sens(&q, r, NULL, NULL, 0, &ct, 0, Fm, NULL, NULL, &e) == 0, "%s", e.text);
  for (size_t i = 0; i < r->n; i++)
    cd[i] = (Fp[i] - Fm[i]) / (2 * dv);
}

/* rms over the analysed samples [first, end) of x*v0 */
static double rms_scaled(const double *x, size_t first, size_t end, double v0)
{
  double s = 0;
  for (size_t i = first; i < end; i++)
    s += x[i] * x[i] * v0 * v0;
  return sqrt(s / (double)(end - first));
}

/* The steering Jacobians' mode (HSU_SENS_NO_ERRCON: the sensitivities out of CVODES's error
 * test, BDF order <= 2, the state's steps; every iteration's Jacobian of the calibration but
 * the answer's, hsu_calib.c) against the same reference. Measured on (c)'s record at rtol 1e-6
 * (commit of this bound): discharge_coefficient 6.5 %, gas_precharge_pressure 7.7 %, gravity
 * 7.8 %, lower_chamber_volume 10 %, bulk_modulus 17.7 %, entrained_air 21.3 %; the three
 * fields that set the floating piston's ringing frequency 131-134 % (upper_chamber_volume,
 * floating_piston_mass, floating_piston_area: the ringing term of the file header of
 * core/hsu_sens.c; not bounded, the steering tolerates it and the answer's Jacobian is under
 * error control). Limit 25 % on the others, 1.17 times the worst; it fails when the mode is
 * broken (mutation tried: BDF order <= 5 without error control, as the error-controlled runs:
 * bulk_modulus 280 %, entrained_air 239 %, the three ringing fields 1700-2200 %). */
#define LIMIT_NO_ERRCON 0.25
static void sens_compare(const struct hsu_params *pp, const struct hsu_record *rec,
                         const int *par, int np, double (*cd)[1000], size_t first, size_t end,
                         double frms, int flags, double LIMIT);
static int steering_bounded(const char *name)
{
  return strcmp(name, "upper_chamber_volume") && strcmp(name, "floating_piston_mass") &&
         strcmp(name, "floating_piston_area");
}

static void sens_check(int valved)
{
  struct hsu_params p;
  sens_unit(&p, valved);
  static struct synth_rec R;
  /* 2 cycles (1 settle, 1 analysed) of 50 mm at 1.5 Hz, 60 samples a cycle: the test runs
   * every parameter twice at rtol 1e-10, so the record is as short as a record can be (two
   * whole cycles) */
  make_record(&R, &p, 0.05, 1.5, 2, 60, 0.0, NULL);
  size_t n = R.r.n;
  int par[HSU_CALIB_MAX_FREE * 2], np = 0;
  for (int i = 0; hsu_param_name(i); i++)
    if (!strncmp(hsu_param_name(i), "valves/", 7) == !!valved && in_subset(hsu_param_name(i)))
      par[np++] = i;
#ifdef SENS_ALL
  CHECK(np == (valved ? 8 : 20), "%d parameters", np);
#else
  CHECK(np == (valved ? 0 : 9), "%d parameters", np);
  if (np == 0)
    return;
#endif
  static double F[1000], F0[1000];
  struct sim_control c = {0};
  c.rtol = 1e-6; /* atol_scale 0: the absolute tolerances follow rtol (MODEL 5) */
  struct sim_err e;
  /* the driver without parameters is hsu_run */
  CHECK(hsu_record_sens(&p, &R.r, NULL, NULL, 0, &c, 0, F0, NULL, NULL, &e) == 0, "%s", e.text);
  CHECK(hsu_record_model(&p, &R.r, &c, F, NULL, NULL, &e) == 0, "%s", e.text);
  double dmax = 0, frms = 0;
  for (size_t i = 0; i < n; i++) {
    dmax = fmax(dmax, fabs(F0[i] - F[i]));
    frms += F[i] * F[i];
  }
  frms = sqrt(frms / (double)n);
  printf("%s: sensitivity driver without parameters vs hsu_run: max |dF| %.3g N\n",
         valved ? "valved unit" : "unit", dmax);
  CHECK(dmax == 0.0, "the driver differs from hsu_run by %.3g N", dmax);

  size_t first, end;
  CHECK(hsu_record_window(&R.r, &first, &end, &e) == 0, "%s", e.text);
  /* The reference: step 1e-4 of the parameter; where the force moves by less than 1e-3 of
   * itself per 100 % change (gravity, floating_piston_friction, transition_pressure), step
   * 1e-2: at 1e-4 the force difference (1e-8 of the force) is below the reference solutions'
   * own error, and the reference came out 50-560 % off the sensitivities, falling as 1/h
   * (gravity 0.48, 0.030, 0.0032 at steps 1e-4, 1e-3, 1e-2, against the sensitivities at rtol
   * 1e-8); these parameters enter smoothly, and their difference at 1e-2 is exact to O(1e-4). */
  static double cd[HSU_CALIB_MAX_FREE * 2][1000];
  for (int j = 0; j < np; j++) {
    central_difference(&p, &R.r, par[j], 1e-4, cd[j]);
    if (rms_scaled(cd[j], first, end, fabs(*hsu_param_ref(&p, par[j]))) < 1e-3 * frms)
      central_difference(&p, &R.r, par[j], 1e-2, cd[j]);
  }
  /* The error measure: the rms over the analysed samples of (dF/dp - cd)*p, relative to the
   * larger of rms(cd*p) and a floor of 1e-4 of the rms force. The floor: a parameter whose
   * 100 % change moves the force by less than 1e-4 of itself is far below any rig's noise
   * (0.5 % in test (b)). Limit: 3 %, about twice the worst measured (upper_chamber_volume,
   * 1.3 %; a volume adds oil mass and its pressure removes it again, terms that cancel to
   * 1e-3). The sensitivities are under error control (the calibration's answer uses that),
   * and then without (its steering Jacobians, hsu_calib.c: LIMIT_NO_ERRCON above; with
   * -DSENS_ALL measured, not bounded). */
  for (int mode = 0; mode < 2; mode++) { /* under error control; without (LIMIT_NO_ERRCON) */
    const int flags = mode ? HSU_SENS_NO_ERRCON : 0;
    const double LIMIT = mode ? LIMIT_NO_ERRCON : 0.03;
    sens_compare(&p, &R.r, par, np, cd, first, end, frms, flags, LIMIT);
  }
}

/* (c)'s comparison of one mode (hsu_record_sens flags) against the reference cd of the np
 * parameters par over the analysed samples [first, end). */
static void sens_compare(const struct hsu_params *pp, const struct hsu_record *rec,
                         const int *par, int np, double (*cd)[1000], size_t first, size_t end,
                         double frms, int flags, double LIMIT)
{
  static double F[1000], dF[HSU_CALIB_MAX_FREE * 1000];
  struct sim_control c = {0};
  c.rtol = 1e-6; /* as sens_check's */
  struct sim_err e;
  struct hsu_params p = *pp;
  size_t n = rec->n;
  int mode = flags & HSU_SENS_NO_ERRCON;
  for (int g0 = 0; g0 < np; g0 += HSU_CALIB_MAX_FREE) {
    int ng = np - g0 < HSU_CALIB_MAX_FREE ? np - g0 : HSU_CALIB_MAX_FREE;
    struct sim_solver_stats st;
    CHECK(hsu_record_sens(&p, rec, par + g0, NULL, (size_t)ng, &c, flags, F, dF, &st, &e) == 0,
          "%s", e.text);
    printf("%d sensitivities%s: %ld steps\n", ng, mode ? " without error control" : "",
           st.steps);
    for (int jj = 0; jj < ng; jj++) {
      int j = g0 + jj;
      const char *name = hsu_param_name(par[j]);
      double v0 = fabs(*hsu_param_ref(&p, par[j]));
      double e2 = 0, m = (double)(end - first);
      for (size_t i = first; i < end; i++) {
        double d = (cd[j][i] - dF[(size_t)jj * n + i]) * v0;
        e2 += d * d;
      }
      double cref = rms_scaled(cd[j], first, end, v0);
      double ref = fmax(cref, 1e-4 * frms);
      double rel = sqrt(e2 / m) / ref;
      printf("  %-40s rms |dF/dp|*p %9.4g N, rms error %.3g of %.4g N\n", name, cref, rel, ref);
      if (!mode || (!SENS_ALL_ON && steering_bounded(name)))
        CHECK(rel < LIMIT, "%s%s: rms relative error %.3g", name,
              mode ? " without error control" : "", rel);
    }
  }
}

static void test_sens_vs_central_differences(void)
{
  sens_check(0);
#ifdef SENS_ALL
  sens_check(1);
#endif
}

/* the cost (sum of squared residuals) of the calibration's records at p, by hsu_validate */
static double cost_at(const struct hsu_params *p, const struct synth_rec *R, int nr,
                      const struct sim_control *c)
{
  struct hsu_record r[3];
  for (int k = 0; k < nr; k++)
    r[k] = R[k].r;
  struct hsu_validation v;
  struct sim_err e;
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
  static struct synth_rec R[3];
  const double A[3] = {0.04, 0.06, 0.05}, fr[3] = {1.0, 1.5, 2.0};
  uint64_t rng = 7;
  for (int k = 0; k < 3; k++)
    make_record(&R[k], &truth, A[k], fr[k], 3, 100, 0.005, &rng);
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
  struct sim_err e;
  CHECK(hsu_calibrate(&start, fp, 4, r, 3, NULL, NULL, &res, &e) == 0, "%s", e.text);
  printf("calibration: %s (lmder: %s), %d iterations, %d restarts, %ld sensitivity runs\n",
         res.termination, res.lm_termination, res.iterations, res.restarts,
         res.sensitivity_runs);
  CHECK(res.converged, "%s", res.termination);
  CHECK(res.start[2] > 0.0 && res.start[2] <= 1e-6 * 0.02 * 1.0000001, "start on the bound moved to %.3g", res.start[2]);
  struct sim_control c = {0};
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
  if (!SENS_ALL_ON)
    test_true_minimum();
  printf("%s: %d failures\n", SENS_TEST_NAME, failures);
  return failures != 0;
}
