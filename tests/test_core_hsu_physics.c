/*
 * test_core_hsu_physics.c - the HSU core against physics (issue 2, "How it must be verified"):
 *  (a) 0.01 Hz: spring part = closed-form gas force (p - p_amb)*Ar, p = pg(Ar z/Af) + mf g/Af
 *  (b) 0.5 Hz: mid-stroke pressure drop = quasi-steady orifice law with q*s = (Ap - Ar) dz/dt;
 *      at 2-4 Hz the compressibility lag, measured
 *  (c) tightening rtol/atol tenfold changes no metric of the paper's matrix by more than 0.1 %
 *  (e) force-velocity curves of the matrix: spread at a common velocity, as a number
 *  (f) entrained air: no pressure <= 0 and |compression| < |rebound|; pure oil: p < 0
 * (d, mass conservation, is in test_core_hsu_mass.c.) Preset paper-test-unit throughout.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "test_core_hsu_util.h"

static const double amps[5] = {0.04, 0.06, 0.08, 0.10, 0.12};
static const double freqs[7] = {0.5, 1, 1.5, 2, 2.5, 3, 4};

/* (a) with tolerances ctl (NULL: the defaults); the worst deviations from the explicit closed
 * form and from the one with the oil's compressibility */
static void quasi_static(const struct hsu_params *p, const struct sim_control *ctl,
                         double *worst_out, double *worst_exact_out, double *zw_out, int *pairs_out)
{
  const double A = 0.10, f = 0.01;
  const int spc = 200;
  struct hsu_result r;
  *worst_out = *worst_exact_out = NAN;
  *pairs_out = 0;
  if (t_run_sine(p, A, f, 2, 1, spc, ctl, &r))
    return;
  const struct hsu_series *s = &r.series;
  size_t c0 = s->n - 1 - spc; /* last cycle: phase 2 pi (k - c0)/spc */
  double worst = 0.0, worst_exact = 0.0, zw = 0.0;
  int pairs = 0;
  double w = 2.0 * M_PI * f;
  for (int j = -spc / 4 + 1; j < spc / 4; j++) {
    /* compression sample at phase j, rebound sample at phase spc/2 - j: same z */
    size_t kc = c0 + (size_t)((j + spc) % spc), kr = c0 + (size_t)(spc / 2 - j);
    double z = s->z[kc];
    if (fabs(z) > 0.95 * A)
      continue;
    double Fs = 0.5 * (s->force[kc] + s->force[kr]);
    /* closed form: quasi-static, p1 = p2 = p; the inertia term mp*zdd is the same on both
     * branches (zdd = -w^2 z) and is part of the mean */
    double x = p->rod_area / p->floating_piston_area * z;
    double pr = hsu_gas_pressure(p, x) + p->floating_piston_mass * p->gravity /
                                             p->floating_piston_area;
    double Fc = (pr - p->ambient_pressure) * p->rod_area - p->piston_mass * w * w * z;
    /* the same with the oil's compressibility: oil mass exp(p/beta)*(V1 + V2 - Ar z + Af x)
     * is conserved, solved for x by Newton */
    double V12 = p->upper_chamber_volume + p->lower_chamber_volume, beta = p->bulk_modulus;
    double p0 = hsu_gas_pressure(p, 0.0) + p->floating_piston_mass * p->gravity /
                                               p->floating_piston_area;
    double xe = x;
    for (int it = 0; it < 50; it++) {
      double pe = hsu_gas_pressure(p, xe) + p->floating_piston_mass * p->gravity /
                                                p->floating_piston_area;
      double V = V12 - p->rod_area * z + p->floating_piston_area * xe;
      double g = exp((pe - p0) / beta) * V - V12;
      double dpg = p->polytropic_index * hsu_gas_pressure(p, xe) * p->floating_piston_area /
                   (p->gas_volume - p->floating_piston_area * xe);
      double dg = exp((pe - p0) / beta) * (dpg / beta * V + p->floating_piston_area);
      xe -= g / dg;
    }
    double pe = hsu_gas_pressure(p, xe) + p->floating_piston_mass * p->gravity /
                                              p->floating_piston_area;
    double Fe = (pe - p->ambient_pressure) * p->rod_area - p->piston_mass * w * w * z;
    double d = fabs(Fs - Fc) / fabs(Fc), de = fabs(Fs - Fe) / fabs(Fe);
    if (d > worst) {
      worst = d;
      zw = z;
    }
    if (de > worst_exact)
      worst_exact = de;
    pairs++;
  }
  *worst_out = worst;
  *worst_exact_out = worst_exact;
  *zw_out = zw;
  *pairs_out = pairs;
  hsu_result_free(&r);
}

static void test_quasi_static(const struct hsu_params *p)
{
  double w, we, zw;
  int pairs;
  quasi_static(p, NULL, &w, &we, &zw, &pairs);
  CHECK(pairs >= 70, "(a) %d branch pairs at equal z compared", pairs);
  CHECK(w < 1e-3,
        "(a) 0.01 Hz, A 0.1 m: spring part vs pg(Ar z/Af)*Ar + mf g Ar/Af: worst %.4f %% (z = "
        "%.4f m)",
        100 * w, zw);
  CHECK(we < 1e-3, "(a) same with the oil's compressibility in the closed form: worst %.4f %%",
        100 * we);
  /* What remains at the defaults is the solver's global error over the 200 s run; at rtol
   * 1e-7 (absolute tolerances alike, tenfold below the defaults of MODEL 5; this check was
   * made at rtol 1e-6 when the default was 1e-4) the compressible closed form is met to a
   * few ppm, which shows that the model's quasi-static limit is exactly the closed form. */
  struct sim_control tight = {0};
  tight.rtol = 1e-7;
  quasi_static(p, &tight, &w, &we, &zw, &pairs);
  CHECK(we < 2e-5, "(a) rtol 1e-7: spring part vs compressible closed form: worst %.5f %% "
        "(explicit form: %.4f %%)", 100 * we, 100 * w);
}

/* The orifices' quasi-steady flow q = K dp/(dp^2 + pt^2)^(1/4) (m^3/s) at the drop dp (Pa). */
static double orifice_flow(const struct hsu_params *p, double dp)
{
  double K = p->orifice_count * p->discharge_coefficient * p->orifice_area *
             sqrt(2.0 / p->oil_density);
  return K * dp / sqrt(sqrt(dp * dp + p->transition_pressure * p->transition_pressure));
}

/* Mid-stroke (last cycle's upward crossing, phase 0 exactly at sample c0) pressure drop
 * against the quasi-steady law; lag of the |dp| peak after the velocity peak (degrees). */
static void orifice_check(const struct hsu_params *p, double A, double f, double *rel,
                          double *lag_deg)
{
  const int spc = 400;
  struct hsu_result r;
  *rel = NAN;
  *lag_deg = NAN;
  if (t_run_sine(p, A, f, 3, 1, spc, NULL, &r))
    return;
  const struct hsu_series *s = &r.series;
  size_t c0 = s->n - 1 - spc;
  /* both mid-stroke samples: phase 0 (compression, c0) and phase 180 deg (rebound) */
  *rel = 0.0;
  for (int b = 0; b < 2; b++) {
    size_t k = c0 + (size_t)(b * spc / 2);
    double dp = s->p2[k] - s->p1[k];
    double sfac = exp((s->p2[k] - s->p1[k]) / (2.0 * p->bulk_modulus)); /* G = p/beta */
    double q = (p->piston_area - p->rod_area) * s->velocity[k] / sfac;
    double dq = t_drop_for_flow(orifice_flow, p, q, -1e10, 1e10);
    *rel = fmax(*rel, fabs(dp - dq) / fabs(dq));
  }
  /* peak of dp on the compression half cycle around c0 (phase -90..90 deg), parabolic */
  size_t kb = c0;
  for (size_t k = c0 - spc / 4; k <= c0 + spc / 4; k++)
    if (s->p2[k] - s->p1[k] > s->p2[kb] - s->p1[kb])
      kb = k;
  double ym = s->p2[kb - 1] - s->p1[kb - 1], y0 = s->p2[kb] - s->p1[kb],
         yp = s->p2[kb + 1] - s->p1[kb + 1];
  double off = 0.5 * (ym - yp) / (ym - 2 * y0 + yp);
  *lag_deg = ((double)kb - (double)c0 + off) * 360.0 / spc;
  hsu_result_free(&r);
}

/* (b) */
static void test_orifice(const struct hsu_params *p)
{
  double rel05, lag05, rel3, lag3, rel4, lag4, rel2, lag2;
  orifice_check(p, 0.06, 0.5, &rel05, &lag05);
  CHECK(rel05 < 5e-3,
        "(b) 0.5 Hz, A 0.06 m: mid-stroke dp (compression and rebound) vs quasi-steady orifice "
        "law: worst %.4f %%",
        100 * rel05);
  orifice_check(p, 0.06, 2.0, &rel2, &lag2);
  orifice_check(p, 0.06, 3.0, &rel3, &lag3);
  orifice_check(p, 0.06, 4.0, &rel4, &lag4);
  printf("     compressibility lag of the pressure drop (A 0.06 m): peak of dp after the peak "
         "velocity by %.2f deg at 0.5 Hz, %.2f deg at 2 Hz, %.2f deg at 3 Hz, %.2f deg at 4 Hz; "
         "mid-stroke dp off the quasi-steady law by %.3f %%, %.3f %%, %.3f %%, %.3f %%\n",
         lag05, lag2, lag3, lag4, 100 * rel05, 100 * rel2, 100 * rel3, 100 * rel4);
  CHECK(lag3 > lag05 && lag4 > lag3, "(b) lag grows with frequency: %.2f < %.2f < %.2f deg",
        lag05, lag3, lag4);
  CHECK(rel3 > rel05, "(b) mid-stroke departure from quasi-steady at 3 Hz (%.3f %%) > at 0.5 Hz "
        "(%.3f %%)", 100 * rel3, 100 * rel05);
}

/* Force scale of the equivalent-stiffness difference: the loop's force range over 2A. The
 * two forces keq differences are taken at the turning points, where (at large amplitude and
 * frequency) the force flips from +100 kN to -100 kN within a few milliseconds as the oil's
 * compressibility releases: there F at a sample is set by the timing of that flip, and the
 * loop's force range is the scale its error is to be judged against. */
static double keq_scale(const struct hsu_result *r, double A, int spc)
{
  const struct hsu_series *s = &r->series;
  size_t c0 = s->n - 1 - spc;
  double fmx = -INFINITY, fmn = INFINITY;
  for (size_t k = c0; k < s->n; k++) {
    fmx = fmax(fmx, s->force[k]);
    fmn = fmin(fmn, s->force[k]);
  }
  return (fmx - fmn) / (2.0 * A);
}

/* (c) */
static void test_tolerance(const struct hsu_params *p)
{
  static struct hsu_sweep_case a[35], b[35];
  struct sim_err err;
  struct sim_control tight = {0};
  tight.rtol = 1e-7;      /* default 1e-6 (MODEL 5), tenfold */
  tight.atol_scale = 0.1; /* default absolute tolerances, tenfold */
  int ok = hsu_sweep(p, amps, 5, freqs, 7, 3, 1, 200, NULL, a, &err) == 0 &&
           hsu_sweep(p, amps, 5, freqs, 7, 3, 1, 200, &tight, b, &err) == 0;
  CHECK(ok, "(c) both matrix sweeps ran");
  if (!ok)
    return;
  const char *names[11] = {"compression_force_max", "rebound_force_min",
                           "mid_stroke_force_compression", "mid_stroke_force_rebound",
                           "damping_force_mid", "dissipated_energy_per_cycle",
                           "equivalent_damping", "min_pressure", "spring_force_mid",
                           "equivalent_stiffness", "-"};
  double worst[10] = {0};
  int wcase[10] = {0}, failed = 0;
  for (int c = 0; c < 35; c++) {
    if (a[c].status || b[c].status) {
      failed++;
      continue;
    }
    const struct hsu_summary *x = &a[c].result.summary, *y = &b[c].result.summary;
    double d[10];
    d[0] = t_rel(x->compression_force_max, y->compression_force_max);
    d[1] = t_rel(x->rebound_force_min, y->rebound_force_min);
    d[2] = t_rel(x->mid_stroke_force_compression, y->mid_stroke_force_compression);
    d[3] = t_rel(x->mid_stroke_force_rebound, y->mid_stroke_force_rebound);
    d[4] = t_rel(x->damping_force_mid, y->damping_force_mid);
    d[5] = t_rel(x->dissipated_energy_per_cycle, y->dissipated_energy_per_cycle);
    d[6] = t_rel(x->equivalent_damping, y->equivalent_damping);
    d[7] = t_rel(x->min_pressure, y->min_pressure);
    /* The two difference metrics are small differences of large forces (spring_force_mid
     * is 7..200 N from mid-stroke forces of 10-300 kN; F(+A) - F(-A) likewise): they are
     * held to 0.1 % of the forces they are the difference of, not of themselves. */
    double fs = 0.5 * (fabs(y->mid_stroke_force_compression) + fabs(y->mid_stroke_force_rebound));
    d[8] = fabs(x->spring_force_mid - y->spring_force_mid) / fs;
    d[9] = fabs(x->equivalent_stiffness - y->equivalent_stiffness) /
           keq_scale(&b[c].result, b[c].amplitude, 200);
    for (int k = 0; k < 10; k++)
      if (d[k] > worst[k]) {
        worst[k] = d[k];
        wcase[k] = c;
      }
  }
  CHECK(failed == 0, "(c) no case failed (%d failed)", failed);
  for (int k = 0; k < 10; k++)
    CHECK(worst[k] < 1e-3, "(c) %s: largest change %.4f %% (A %.2f m, f %.1f Hz)%s", names[k],
          100 * worst[k], a[wcase[k]].amplitude, a[wcase[k]].frequency,
          k >= 8 ? " (relative to the forces differenced)" : "");
  long sa = 0, sb = 0;
  for (int c = 0; c < 35; c++) {
    sa += a[c].result.solver.steps;
    sb += b[c].result.solver.steps;
    hsu_result_free(&a[c].result);
    hsu_result_free(&b[c].result);
  }
  printf("     steps: default %ld, tight %ld\n", sa, sb);
}

/* (e) The paper (3.3) finds that the force-velocity curves of different amplitudes and
 * frequencies nearly coincide. The matrix holds groups of runs with the same peak velocity
 * A*2*pi*f (e.g. 0.04 m x 3 Hz, 0.06 m x 2 Hz, 0.08 m x 1.5 Hz, 0.12 m x 1 Hz): within a group
 * the mid-stroke forces are forces at the same velocity and the same z (0), so their spread
 * is the spread of the force-velocity curves at that velocity. */
static void test_force_velocity(const struct hsu_params *p)
{
  static struct hsu_sweep_case a[35];
  struct sim_err err;
  if (hsu_sweep(p, amps, 5, freqs, 7, 3, 1, 200, NULL, a, &err)) {
    CHECK(0, "(e) sweep: %s", err.text);
    return;
  }
  int used[35] = {0}, groups = 0;
  double worst_c = 0.0, worst_r = 0.0, wv_c = 0.0, wv_r = 0.0, sum_c = 0.0, sum_r = 0.0;
  double low = 0.0; /* worst spread of the groups with peak velocity <= 0.4 m/s */
  for (int c = 0; c < 35; c++) {
    if (used[c] || a[c].status)
      continue;
    double af = a[c].amplitude * a[c].frequency;
    double cmin = INFINITY, cmax = -INFINITY, rmin = INFINITY, rmax = -INFINITY;
    int n = 0;
    for (int d = c; d < 35; d++) {
      if (a[d].status || fabs(a[d].amplitude * a[d].frequency - af) > 1e-9 * af)
        continue;
      used[d] = 1;
      const struct hsu_summary *s = &a[d].result.summary;
      cmin = fmin(cmin, s->mid_stroke_force_compression);
      cmax = fmax(cmax, s->mid_stroke_force_compression);
      rmin = fmin(rmin, s->mid_stroke_force_rebound);
      rmax = fmax(rmax, s->mid_stroke_force_rebound);
      n++;
    }
    if (n < 2)
      continue;
    double v = 2 * M_PI * af;
    double sc = (cmax - cmin) / (0.5 * fabs(cmax + cmin)),
           sr = (rmax - rmin) / (0.5 * fabs(rmax + rmin));
    printf("     peak velocity %.3f m/s, %d runs: mid-stroke compression %.0f..%.0f N "
           "(%.2f %%), rebound %.0f..%.0f N (%.2f %%)\n",
           v, n, cmin, cmax, 100 * sc, rmin, rmax, 100 * sr);
    groups++;
    if (v <= 0.4)
      low = fmax(low, fmax(sc, sr));
    sum_c += sc;
    sum_r += sr;
    if (sc > worst_c) {
      worst_c = sc;
      wv_c = v;
    }
    if (sr > worst_r) {
      worst_r = sr;
      wv_r = v;
    }
  }
  for (int c = 0; c < 35; c++)
    hsu_result_free(&a[c].result);
  CHECK(groups >= 8, "(e) %d groups of runs with equal peak velocity", groups);
  printf("     (e) force-velocity spread over the matrix: mean %.2f %% / %.2f %%, worst %.2f %% "
         "(compression, %.3f m/s) and %.2f %% (rebound, %.3f m/s)\n",
         100 * sum_c / groups, 100 * sum_r / groups, 100 * worst_c, wv_c, 100 * worst_r, wv_r);
  /* What the model gives: the mid-stroke force is a function of velocity alone up to the
   * compressibility lag of (b), which at the same velocity is larger for the run with the
   * higher frequency. Below 0.4 m/s the curves coincide (measured 0.42 %); at 1.5 m/s they
   * spread by 11 % (compression) and 17 % (rebound). Both statements are asserted, so that a
   * change of the model that hides or exaggerates the spread fails here. */
  CHECK(low < 0.01, "(e) peak velocity <= 0.4 m/s: the curves coincide within %.2f %% (< 1 %%)",
        100 * low);
  CHECK(worst_c > 0.05 && worst_r > 0.05 && worst_c < 0.20 && worst_r < 0.20,
        "(e) at high velocity the model's curves spread by %.1f %% / %.1f %% (between 5 and 20 "
        "%%): the paper's 'nearly coincide' holds only at low velocity",
        100 * worst_c, 100 * worst_r);
}

/* (f) */
static void test_entrained_air(const struct hsu_params *p0)
{
  struct hsu_params p = *p0;
  struct hsu_result r;
  const double A = 0.06, f = 1.0;
  p.entrained_air = 0.005;
  if (t_run_sine(&p, A, f, 3, 1, 200, NULL, &r) == 0) {
    double minp = INFINITY;
    for (size_t k = 0; k < r.series.n; k++)
      minp = fmin(minp, fmin(r.series.p1[k], r.series.p2[k]));
    CHECK(minp > 0.0 && r.summary.min_pressure > 0.0,
          "(f) alpha 0.005, A 0.06 m, 1 Hz: lowest pressure of the whole run %.0f Pa > 0", minp);
    CHECK(fabs(r.summary.compression_force_max) < fabs(r.summary.rebound_force_min),
          "(f) alpha 0.005: compression force max %.0f N smaller than |rebound min| %.0f N",
          r.summary.compression_force_max, fabs(r.summary.rebound_force_min));
    printf("     alpha 0.005: mid-stroke forces %.0f N / %.0f N, E %.1f J\n",
           r.summary.mid_stroke_force_compression, r.summary.mid_stroke_force_rebound,
           r.summary.dissipated_energy_per_cycle);
    hsu_result_free(&r);
  }
  p.entrained_air = 0.0;
  if (t_run_sine(&p, A, f, 3, 1, 200, NULL, &r) == 0) {
    double p1min = INFINITY, p2min = INFINITY;
    for (size_t k = r.series.analysed_first; k <= r.series.analysed_last; k++) {
      p1min = fmin(p1min, r.series.p1[k]);
      p2min = fmin(p2min, r.series.p2[k]);
    }
    CHECK(p1min < 0.0 && p2min > 0.0 && p1min == r.summary.min_pressure,
          "(f) alpha 0: the lower chamber goes negative (p1 min %.3g Pa, p2 min %.3g Pa)", p1min,
          p2min);
    CHECK(r.summary.min_pressure < 0.0,
          "(f) alpha 0 (paper's pure oil): min_pressure %.3g Pa < 0, compression %.0f N vs "
          "rebound %.0f N",
          r.summary.min_pressure, r.summary.compression_force_max, r.summary.rebound_force_min);
    hsu_result_free(&r);
  }
}

int main(void)
{
  struct hsu_params p;
  hsu_params_paper_test_unit(&p);
  test_quasi_static(&p);
  test_orifice(&p);
  test_tolerance(&p);
  test_force_velocity(&p);
  test_entrained_air(&p);
  return check_summary("test_core_hsu_physics");
}
