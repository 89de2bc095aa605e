/*
 * test_core_calib.c - rig records, validation metrics and calibration (core/hsu_calib.h).
 *
 * Independent references:
 *  - metrics: a "measurement" made of the model force plus a known offset c or a known gain,
 *    so that rms_error = |c|, mean_error = -c, r2 = 1 - c^2/var(Fx), peak errors = -c and the
 *    energy error is -c times the closed-loop integral of dz (zero over whole sine periods);
 *  - energy: the loop area per cycle against the HSU core's own MODEL 1.7
 *    dissipated_energy_per_cycle of a sine run (a second implementation);
 *  - cycle detection: closed-form crossing times of a sine with a non-uniform time grid;
 *  - identifiability: synthetic records from known parameters plus Gaussian noise; the fit
 *    from starting points 30 % off must land within 3 reported standard errors of the truth,
 *    and the reported sigma must match the noise level that was added;
 *  - degeneracy: only the product Cd*Ao enters the orifice law (MODEL 1.2), so fitting both
 *    must show a correlation of magnitude ~1 (or a rank-deficient Jacobian);
 *  - bad data: each case a clear error naming the field.
 */
#include <math.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hsu.h"
#include "hsu_calib.h"

#include "calib_synth.h"
#include "check.h"

static const double two_pi = 6.283185307179586476925286766559;

/* splitmix64 and Box-Muller: reproducible Gaussian noise */
static uint64_t rng_state;
static uint64_t splitmix64(void)
{
  uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
static double uniform01(void)
{
  return ((double)(splitmix64() >> 11) + 0.5) / 9007199254740992.0;
}
static double gauss(void)
{
  return sqrt(-2.0 * log(uniform01())) * cos(two_pi * uniform01());
}

struct rec {
  double *t, *z, *f;
  size_t n;
  struct hsu_record r;
};

static void rec_free(struct rec *r)
{
  free(r->t);
  free(r->z);
  free(r->f);
  memset(r, 0, sizeof *r);
}

/* A record z = A sin(2 pi f t + phase) over `cycles` periods, spc samples per period, times
 * jittered by +-jitter of a step (non-uniform sampling); force from the model with params p
 * plus Gaussian noise of noise_frac times the noiseless force range. */
static int make_record(struct rec *out, const struct hsu_params *p, double A, double f,
                       int cycles, int spc, double phase, double jitter, double noise_frac,
                       uint64_t seed)
{
  memset(out, 0, sizeof *out);
  size_t n = (size_t)cycles * (size_t)spc + 1;
  out->t = malloc(n * sizeof(double));
  out->z = malloc(n * sizeof(double));
  out->f = malloc(n * sizeof(double));
  out->n = n;
  rng_state = seed;
  double dt = 1.0 / (f * spc);
  for (size_t i = 0; i < n; i++) {
    double j = (i == 0 || i == n - 1) ? 0 : jitter * (2 * uniform01() - 1);
    out->t[i] = ((double)i + j) * dt;
    out->z[i] = A * sin(two_pi * f * out->t[i] + phase);
  }
  out->r = (struct hsu_record){out->t, out->z, out->f, n, f, 1};
  struct sim_err e;
  if (hsu_record_model(p, &out->r, NULL, out->f, NULL, NULL, &e)) {
    printf("model run failed: %s %s\n", e.field, e.text);
    failures++; /* counted here: the callers only return */
    return -1;
  }
  double lo = out->f[0], hi = out->f[0];
  for (size_t i = 0; i < n; i++) {
    lo = fmin(lo, out->f[i]);
    hi = fmax(hi, out->f[i]);
  }
  for (size_t i = 0; i < n; i++)
    out->f[i] += noise_frac * (hi - lo) * gauss();
  return 0;
}

static void synthetic_unit(struct hsu_params *p)
{
  hsu_params_paper_test_unit(p);
  p->entrained_air = 0.005; /* a typical oil (MODEL 1.5): physical pressures */
}

/* synthetic_unit into *p and a record of it (make_record's arguments) */
static int synthetic_record(struct hsu_params *p, struct rec *r, double A, double f, int cycles,
                            int spc, double noise_frac, uint64_t seed)
{
  synthetic_unit(p);
  return make_record(r, p, A, f, cycles, spc, 0.0, 0.0, noise_frac, seed);
}

/* ---- metrics against closed forms */

static void test_metrics_offset(void)
{
  struct hsu_params p;
  struct rec r;
  if (synthetic_record(&p, &r, 0.04, 1.0, 3, 160, 0.0, 1))
    return;
  /* measured = model + c: model minus measured is -c everywhere */
  const double c = 150.0;
  for (size_t i = 0; i < r.n; i++)
    r.f[i] += c;
  struct hsu_validation v;
  struct sim_err e;
  CHECK(hsu_validate(&p, &r.r, 1, NULL, &v, &e) == 0, "%s", e.text);
  if (!v.rec) {
    rec_free(&r);
    return;
  }
  const struct hsu_metrics *m = &v.overall;
  CHECK(v.rec[0].cycles.n == 3, "cycles %zu", v.rec[0].cycles.n);
  CHECK(m->cycles == 2, "analysed cycles %d", m->cycles);
  CHECK(m->samples == 320, "samples %zu", m->samples);
  CHECK(fabs(m->rms_error - c) < 1e-9 * c, "rms %.17g", m->rms_error);
  CHECK(fabs(m->mean_error + c) < 1e-9 * c, "mean %.17g", m->mean_error);
  CHECK(fabs(m->compression_force_max_error + c) < 1e-9 * c, "%g", m->compression_force_max_error);
  CHECK(fabs(m->rebound_force_min_error + c) < 1e-9 * c, "%g", m->rebound_force_min_error);
  /* variance of Fx over the analysed samples, two-pass */
  size_t i0 = v.rec[0].first, i1 = v.rec[0].end;
  double mean = 0, var = 0, lo = INFINITY, hi = -INFINITY;
  for (size_t i = i0; i < i1; i++)
    mean += r.f[i];
  mean /= (double)(i1 - i0);
  for (size_t i = i0; i < i1; i++) {
    var += (r.f[i] - mean) * (r.f[i] - mean);
    lo = fmin(lo, r.f[i]);
    hi = fmax(hi, r.f[i]);
  }
  double r2 = 1.0 - c * c * (double)(i1 - i0) / var;
  CHECK(fabs(m->r2 - r2) < 1e-12, "r2 %.17g vs %.17g", m->r2, r2);
  CHECK(fabs(m->nrmse - c / (hi - lo)) < 1e-12, "nrmse %.17g", m->nrmse);
  /* closed loop: sum of dz over a whole period of a sine sampled at both ends is 0 up to
   * rounding, so the constant offset adds no energy */
  CHECK(fabs(m->dissipated_energy_error) < 1e-9 * fabs(m->dissipated_energy_measured),
        "energy error %g of %g", m->dissipated_energy_error, m->dissipated_energy_measured);
  /* per-cycle entries agree with the overall ones for a constant offset */
  for (size_t k = 0; k < v.rec[0].cycles.n; k++)
    CHECK(fabs(v.rec[0].cycle_metrics[k].rms_error - c) < 1e-9 * c, "cycle %zu", k);
  CHECK(v.rec[0].analysed[0] == 0 && v.rec[0].analysed[1] == 1 && v.rec[0].analysed[2] == 1,
        "analysed flags");
  hsu_validation_free(&v);

  /* measured = 1.25 * model: e = -0.2 Fx, energy error = -0.2 E_measured exactly */
  for (size_t i = 0; i < r.n; i++)
    r.f[i] = 1.25 * (r.f[i] - c);
  CHECK(hsu_validate(&p, &r.r, 1, NULL, &v, &e) == 0, "%s", e.text);
  if (v.rec) {
    CHECK(fabs(v.overall.dissipated_energy_relative_error + 0.2) < 1e-12, "rel %.17g",
          v.overall.dissipated_energy_relative_error);
    CHECK(fabs(v.overall.compression_force_max_error + 0.2 * v.overall.compression_force_max_measured) <
              1e-9 * fabs(v.overall.compression_force_max_measured),
          "peak %g", v.overall.compression_force_max_error);
    hsu_validation_free(&v);
  }
  rec_free(&r);
}

/* Loop energy of a noiseless record vs the core's MODEL 1.7 energy of the same sine run. */
static void test_energy_vs_core(void)
{
  struct hsu_params p;
  synthetic_unit(&p);
  const double A = 0.05, f = 1.5;
  const int spc = 200;
  struct hsu_excitation ex = {.type = HSU_EXC_SINE, .amplitude = A, .frequency = f,
                              .cycles = 3, .settle_cycles = 1};
  struct hsu_result res;
  struct sim_err e;
  memset(&res, 0, sizeof res);
  CHECK(hsu_run(&p, &ex, spc, NULL, &res, &e) == 0, "%s", e.text);
  if (!res.series.n)
    return;
  /* the record: the sine run's own samples as the measurement */
  struct hsu_record r = {res.series.t, res.series.z, res.series.force, res.series.n, f, 1};
  struct hsu_validation v;
  CHECK(hsu_validate(&p, &r, 1, NULL, &v, &e) == 0, "%s", e.text);
  if (v.rec) {
    double Ecore = res.summary.dissipated_energy_per_cycle;
    double Elast = v.rec[0].cycle_metrics[2].dissipated_energy_measured;
    CHECK(fabs(Elast - Ecore) < 1e-9 * fabs(Ecore), "energy last cycle %.12g vs core %.12g",
          Elast, Ecore);
    /* the model driven by the spline through the samples reproduces the sine run within the
     * interpolation error of the spline (velocity error O(h^3) relative): 1 % of the range */
    CHECK(v.overall.nrmse < 0.01, "nrmse of spline-driven vs sine run %g", v.overall.nrmse);
    CHECK(v.overall.r2 > 0.999, "r2 %g", v.overall.r2);
    printf("energy per cycle %.6g J (core %.6g J); spline vs sine nrmse %.3g\n", Elast, Ecore,
           v.overall.nrmse);
    hsu_validation_free(&v);
  }
  hsu_result_free(&res);
}

/* Up-crossing cycles on a non-uniform grid: boundary times of a sine are closed-form. */
static void test_cycles_crossings(void)
{
  const double A = 0.03, f = 0.8, phase = -1.0, zc = 0.002;
  size_t n = 4 * 120 + 1;
  double *t = malloc(n * sizeof *t), *z = malloc(n * sizeof *z), *F = malloc(n * sizeof *F);
  rng_state = 7;
  for (size_t i = 0; i < n; i++) {
    double j = (i == 0 || i == n - 1) ? 0 : 0.4 * (2 * uniform01() - 1);
    t[i] = ((double)i + j) / (f * 120);
    z[i] = zc + A * sin(two_pi * f * t[i] + phase);
    F[i] = 1000 * z[i];
  }
  struct hsu_record r = {t, z, F, n, 0.0, 0};
  struct hsu_cycles c;
  struct sim_err e;
  CHECK(hsu_record_cycles(&r, &c, &e) == 0, "%s", e.text);
  /* upward crossings of the mid-range zc (the record covers 4 periods, so max/min are zc+-A
   * within the sampling): 2 pi f t + phase = 2 pi k */
  CHECK(c.n == 3, "whole cycles %zu", c.n);
  for (size_t k = 0; k <= c.n && c.t_start; k++) {
    double exact = ((double)k * two_pi - phase) / (two_pi * f);
    /* linear interpolation of a sine between samples 1/(f*120) apart: error below
     * A w^2 h^2/8 / (A w) = w h^2 / 8 in time */
    double h = 1.4 / (f * 120), tol = two_pi * f * h * h / 8 + 1e-3 * h;
    CHECK(fabs(c.t_start[k] - exact) < tol, "crossing %zu at %.9g, exact %.9g", k, c.t_start[k],
          exact);
  }
  hsu_cycles_free(&c);
  free(t);
  free(z);
  free(F);
}

/* ---- bad data */

static void expect_err(const struct hsu_record *r, const char *field, const char *words)
{
  struct sim_err e;
  memset(&e, 0, sizeof e);
  int rc = hsu_record_check(r, &e);
  CHECK(rc == -1, "expected an error for %s", field);
  CHECK(e.code == SIM_E_INVALID, "code %d", e.code);
  CHECK(!strcmp(e.field, field), "field '%s', expected '%s' (%s)", e.field, field, e.text);
  CHECK(strstr(e.text, words) != NULL, "text '%s' lacks '%s'", e.text, words);
}

static void test_bad_data(void)
{
  const size_t n = 301;
  double t[301], z[301], F[301];
  for (size_t i = 0; i < n; i++) {
    t[i] = i * 0.01;
    z[i] = 0.05 * sin(two_pi * t[i]);
    F[i] = 2e4 * z[i] + 100 * cos(two_pi * t[i]);
  }
  struct hsu_record good = {t, z, F, n, 0.0, 0};
  struct sim_err e;
  CHECK(hsu_record_check(&good, &e) == 0, "good record rejected: %s %s", e.field, e.text);

  struct hsu_record r = good;
  r.n = 10;
  expect_err(&r, "/t", "too short");

  r = good; /* one cycle only: the first 1.2 periods */
  r.n = 121;
  expect_err(&r, "/z", "whole cycle");
  r.frequency = 1.0;
  expect_err(&r, "/t", "whole cycle");

  double zc[301];
  for (size_t i = 0; i < n; i++)
    zc[i] = 0.01;
  r = good;
  r.z = zc;
  expect_err(&r, "/z", "constant");

  double Fn[301];
  for (size_t i = 0; i < n; i++)
    Fn[i] = NAN;
  r = good;
  r.force = Fn;
  expect_err(&r, "/force/0", "no finite value");
  memcpy(Fn, F, sizeof F);
  Fn[17] = NAN;
  Fn[40] = INFINITY;
  r.force = Fn;
  expect_err(&r, "/force/17", "17, 40");

  double tu[301];
  memcpy(tu, t, sizeof t);
  tu[50] = t[52];
  r = good;
  r.t = tu;
  expect_err(&r, "/t/51", "not strictly increasing");

  double tg[301];
  for (size_t i = 0; i < n; i++)
    tg[i] = t[i] + (i >= 200 ? 0.2 : 0.0);
  r = good;
  r.t = tg;
  expect_err(&r, "/t/200", "gap");

  r = good; /* 3 whole periods from a start on the mid-range: 3 whole cycles */
  struct hsu_cycles cy;
  CHECK(hsu_record_cycles(&r, &cy, &e) == 0 && cy.n == 3, "cycles of 3 periods: %zu", cy.n);
  hsu_cycles_free(&cy);
  r.settle_cycles = 3;
  expect_err(&r, "/settle_cycles", "leaves none");

  r = good;
  r.frequency = -1;
  expect_err(&r, "/frequency", ">= 0");

  /* errors of a record inside hsu_validate name the record */
  struct hsu_params p;
  synthetic_unit(&p);
  struct hsu_record two[2] = {good, good};
  two[1].force = Fn;
  struct hsu_validation v;
  CHECK(hsu_validate(&p, two, 2, NULL, &v, &e) == -1, "validate accepted bad data");
  CHECK(!strcmp(e.field, "/1/force/17"), "field %s", e.field);
}

/* ---- calibration */

struct prog {
  int calls, monotone;
  double last;
};
static void on_progress(void *ud, double fr)
{
  struct prog *pg = ud;
  if (fr < pg->last || fr < 0 || fr > 1)
    pg->monotone = 0;
  pg->last = fr;
  pg->calls++;
}

static void test_identifiability(int flip)
{
  struct hsu_params truth;
  struct hsu_calib_free fp[4];
  synth_ident_problem(&truth, fp);
  const char *const *names = synth_ident_names;
  struct rec recs[3];
  struct hsu_record rr[3];
  const double noise = 0.01; /* 1 % of the force range */
  for (int k = 0; k < 3; k++) {
    if (make_record(&recs[k], &truth, synth_amp[k], synth_freq[k], 3, 150, 0.3 * k, 0.25, noise, 100 + k))
      return;
    rr[k] = recs[k].r;
  }
  struct hsu_params start = truth;
  const double off[4] = {1.3, 0.7, 1.3, 0.7}; /* 30 % off, both ways (flip) */
  for (int j = 0; j < 4; j++)
    *hsu_param_ref(&start, fp[j].param) *= flip ? 2.0 - off[j] : off[j];
  struct hsu_calib_result res;
  struct sim_err e;
  struct prog pg = {0, 1, 0};
  struct sim_control ctl = {.progress = on_progress, .progress_ud = &pg};
  int rc = hsu_calibrate(&start, fp, 4, rr, 3, NULL, &ctl, &res, &e);
  CHECK(rc == 0, "calibrate: %s %s", e.field, e.text);
  if (rc == 0) {
    printf("calibration: %s; %d iterations, %d evaluations, %ld runs, rank %d, cond %.3g\n",
           res.termination, res.iterations, res.evaluations, res.model_runs, res.rank,
           res.condition);
    CHECK(res.has_errors, "no standard errors (rank %d)", res.rank);
    for (int j = 0; j < 4; j++) {
      double tv = *hsu_param_ref(&truth, fp[j].param);
      double dev = (res.value[j] - tv) / res.standard_error[j];
      printf("  %-24s true %.6g start %.6g fit %.6g se %.3g (%.2f sigma)\n", names[j], tv,
             res.start[j], res.value[j], res.standard_error[j], dev);
      CHECK(fabs(dev) < 3.0, "%s off by %.2f standard errors", names[j], dev);
      CHECK(res.standard_error[j] > 0 && res.standard_error[j] < 0.2 * fabs(tv),
            "%s standard error %g not informative", names[j], res.standard_error[j]);
      CHECK(!res.at_bound[j], "%s at a bound", names[j]);
      CHECK(fabs(*hsu_param_ref(&res.fitted, fp[j].param) - res.value[j]) == 0, "fitted unit");
    }
    /* correlation matrix: unit diagonal, symmetric, entries in [-1, 1] */
    for (int j = 0; j < 4; j++)
      for (int k = 0; k < 4; k++) {
        double cjk = res.correlation[j * 4 + k];
        CHECK(fabs(cjk - res.correlation[k * 4 + j]) < 1e-12, "symmetry");
        CHECK(j != k || fabs(cjk - 1) < 1e-12, "diagonal %g", cjk);
        CHECK(fabs(cjk) <= 1 + 1e-12, "entry %g", cjk);
      }
    /* residual level: sigma estimates the added noise (pooled over records of different
     * ranges: the noise sd per record is noise*range_k; compare with the rms of those) */
    double s2 = 0;
    size_t mtot = 0;
    for (int k = 0; k < 3; k++) {
      size_t first, end;
      hsu_record_window(&rr[k], &first, &end, NULL);
      double lo = INFINITY, hi = -INFINITY;
      for (size_t i = 0; i < rr[k].n; i++) {
        lo = fmin(lo, rr[k].force[i]);
        hi = fmax(hi, rr[k].force[i]);
      }
      s2 += (double)(end - first) * pow(noise * (hi - lo), 2);
      mtot += end - first;
    }
    double sig_expect = sqrt(s2 / (double)mtot);
    CHECK(fabs(res.sigma / sig_expect - 1) < 0.1, "sigma %g vs noise %g", res.sigma, sig_expect);
    CHECK(res.after.rms_error < 0.5 * res.before.rms_error, "rms before %g after %g",
          res.before.rms_error, res.after.rms_error);
    CHECK(res.residuals == mtot, "residuals %zu vs %zu", res.residuals, mtot);
    CHECK(pg.calls > 0 && pg.monotone && fabs(pg.last - 1) < 1e-12, "progress calls %d", pg.calls);
    printf("  rms before %.4g N after %.4g N, sigma %.4g N (noise %.4g N), r2 after %.6f\n",
           res.before.rms_error, res.after.rms_error, res.sigma, sig_expect, res.after.r2);
    /* per record: each improves, and the pooled rms is the sample-weighted mean square */
    CHECK(res.nrec == 3, "nrec %zu", res.nrec);
    double ss = 0;
    size_t mm = 0;
    for (size_t k = 0; k < res.nrec; k++) {
      CHECK(res.record_after[k].rms_error < res.record_before[k].rms_error, "record %zu", k);
      ss += pow(res.record_after[k].rms_error, 2) * (double)res.record_after[k].samples;
      mm += res.record_after[k].samples;
    }
    CHECK(fabs(sqrt(ss / (double)mm) / res.after.rms_error - 1) < 1e-12, "pooled rms");
    hsu_calib_result_free(&res);
  }
  for (int k = 0; k < 3; k++)
    rec_free(&recs[k]);
}

/* Cd and Ao enter only as their product: the fit cannot tell them apart. */
static void test_degenerate_pair(void)
{
  struct hsu_params truth;
  struct rec r;
  if (synthetic_record(&truth, &r, 0.05, 1.0, 3, 120, 0.01, 5))
    return;
  struct hsu_calib_free fp[2] = {{hsu_param_index("orifice_area"), 5e-7, 1e-5},
                                 {hsu_param_index("discharge_coefficient"), 0.2, 1.0}};
  struct hsu_params start = truth;
  start.orifice_area *= 1.2;
  struct hsu_calib_result res;
  struct sim_err e;
  struct hsu_calib_options opt = {.max_iterations = 10};
  int rc = hsu_calibrate(&start, fp, 2, &r.r, 1, &opt, NULL, &res, &e);
  CHECK(rc == 0, "%s %s", e.field, e.text);
  if (rc == 0) {
    double prod = res.value[0] * res.value[1], tp = truth.orifice_area * truth.discharge_coefficient;
    printf("degenerate pair: rank %d, cond %.3g, corr %.6f, Cd*Ao %.6g (true %.6g)\n", res.rank,
           res.condition, res.correlation[1], prod, tp);
    CHECK(res.rank < 2 || fabs(res.correlation[1]) > 0.99, "corr %g", res.correlation[1]);
    CHECK(fabs(prod / tp - 1) < 0.01, "product %g vs %g", prod, tp);
    hsu_calib_result_free(&res);
  }
  rec_free(&r);
}

/* Range weighting: residuals in units of each record's force range, so sigma estimates the
 * added noise fraction (1 %) whatever the records' sizes (here 20 mm at 0.5 Hz and 80 mm at
 * 2 Hz: forces an order of magnitude apart). */
static void test_weighting(void)
{
  struct hsu_params truth;
  synthetic_unit(&truth);
  struct rec r[2];
  if (make_record(&r[0], &truth, 0.02, 0.5, 3, 100, 0.0, 0.1, 0.01, 31) ||
      make_record(&r[1], &truth, 0.08, 2.0, 3, 100, 0.0, 0.1, 0.01, 32))
    return;
  struct hsu_record rr[2] = {r[0].r, r[1].r};
  struct hsu_calib_free fp = {hsu_param_index("orifice_area"), 5e-7, 1e-5};
  struct hsu_params start = truth;
  start.orifice_area *= 1.3;
  struct hsu_calib_options opt = {.weighting = HSU_CALIB_WEIGHT_RANGE};
  struct hsu_calib_result res;
  struct sim_err e;
  int rc = hsu_calibrate(&start, &fp, 1, rr, 2, &opt, NULL, &res, &e);
  CHECK(rc == 0, "%s %s", e.field, e.text);
  if (rc == 0) {
    printf("range weighting: orifice_area %.6g (se %.3g, true %.6g), sigma %.4g (noise 0.01)\n",
           res.value[0], res.standard_error[0], truth.orifice_area, res.sigma);
    CHECK(fabs(res.sigma / 0.01 - 1) < 0.1, "sigma %g vs the noise fraction 0.01", res.sigma);
    CHECK(fabs(res.value[0] - truth.orifice_area) < 3 * res.standard_error[0], "fit %g",
          res.value[0]);
    hsu_calib_result_free(&res);
  }
  opt.weighting = 7;
  CHECK(hsu_calibrate(&start, &fp, 1, rr, 2, &opt, NULL, &res, &e) == -1 &&
            !strcmp(e.field, "/weighting"),
        "unknown weighting accepted");
  rec_free(&r[0]);
  rec_free(&r[1]);
}

static void test_calib_errors(void)
{
  struct hsu_params p;
  struct rec r;
  if (synthetic_record(&p, &r, 0.04, 1.0, 3, 60, 0.0, 9))
    return;
  struct hsu_calib_result res;
  struct sim_err e;
  struct hsu_calib_free bad = {hsu_param_index("orifice_area"), 3e-6, 1e-5}; /* start outside */
  CHECK(hsu_calibrate(&p, &bad, 1, &r.r, 1, NULL, NULL, &res, &e) == -1, "accepted");
  CHECK(!strcmp(e.field, "/free/orifice_area"), "field %s", e.field);
  bad = (struct hsu_calib_free){hsu_param_index("orifice_area"), 1e-5, 1e-6};
  CHECK(hsu_calibrate(&p, &bad, 1, &r.r, 1, NULL, NULL, &res, &e) == -1, "accepted");
  CHECK(strstr(e.text, "lower < upper") != NULL, "%s", e.text);
  bad = (struct hsu_calib_free){hsu_param_index("polytropic_index"), 0.5, 1.6};
  CHECK(hsu_calibrate(&p, &bad, 1, &r.r, 1, NULL, NULL, &res, &e) == -1, "accepted");
  CHECK(!strcmp(e.field, "/free/polytropic_index"), "field %s (%s)", e.field, e.text);
  CHECK(hsu_param_index("orifice_count") == -1, "integer parameter free-able");
  /* a record error is named under /records */
  struct hsu_record rb = r.r;
  rb.n = 5;
  struct hsu_calib_free ok = {hsu_param_index("orifice_area"), 1e-6, 1e-5};
  CHECK(hsu_calibrate(&p, &ok, 1, &rb, 1, NULL, NULL, &res, &e) == -1, "accepted");
  CHECK(!strcmp(e.field, "/records/0/t"), "field %s", e.field);
  /* cancellation */
  atomic_int cancel = 1;
  struct sim_control ctl = {.cancel = &cancel};
  CHECK(hsu_calibrate(&p, &ok, 1, &r.r, 1, NULL, &ctl, &res, &e) == -1, "not cancelled");
  CHECK(e.code == SIM_E_CANCELLED, "code %d %s", e.code, e.text);
  /* iteration limit: a result that says so */
  struct hsu_params st = p;
  st.orifice_area *= 1.5;
  for (size_t i = 0; i < r.n; i++)
    r.f[i] += 5.0 * sin(37.0 * r.t[i]);
  struct hsu_calib_options opt = {.max_iterations = 1};
  CHECK(hsu_calibrate(&st, &ok, 1, &r.r, 1, &opt, NULL, &res, &e) == 0, "%s", e.text);
  CHECK(res.iterations == 1 && res.iteration_limit == 1, "iterations %d limit %d",
        res.iterations, res.iteration_limit);
  hsu_calib_result_free(&res);
  rec_free(&r);
}

int main(void)
{
  test_metrics_offset();
  test_energy_vs_core();
  test_cycles_crossings();
  test_bad_data();
  test_calib_errors();
  test_weighting();
  test_degenerate_pair();
  test_identifiability(0);
  test_identifiability(1);
  if (failures) {
    printf("%d check(s) failed\n", failures);
    return 1;
  }
  printf("all checks passed\n");
  return 0;
}
