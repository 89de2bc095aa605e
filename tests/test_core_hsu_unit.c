/*
 * test_core_hsu_unit.c - the HSU component functions against independent references:
 *  - analytic Jacobians (pressure and mass form) against central finite differences
 *  - the two forms against each other (chain rule), mass <-> pressure round trip
 *  - initial state (MODEL 1.3), parameter check (every field: NaN, +-inf, negative, zero)
 *  - natural cubic spline: closed form on three knots, exact lines, convergence on a sine
 *  - polynomial fit: recovers known polynomials exactly (R^2 = 1), errors name the field
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "test_core_hsu_util.h"

/* ---- Jacobians (t_jac_check, test_core_hsu_util.h) */

static void test_jacobians(const struct hsu_params *p0)
{
  struct hsu_params p = *p0;
  /* states: near equilibrium, dp inside the regularisation (|dp| < pt), large dp both ways,
   * negative p1 (pure oil), moving floating piston */
  const double states[5][6] = {
      /* z, zd, x, v, p1, p2 */
      {0.0, 0.0, 0.0, 0.0, 2.0006e6, 2.0006e6},
      {0.01, 0.05, 0.001, 0.01, 2.0e6, 2.003e6},
      {0.05, 0.4, 0.004, 0.05, -4.0e6, 2.1e6},
      {-0.08, -1.5, -0.006, -0.2, 8.0e7, 1.8e6},
      {0.11, 2.0, 0.03, 0.5, -2.5e8, 3.0e6},
  };
  for (int a = 0; a < 2; a++) {
    p.entrained_air = a ? 0.005 : 0.0;
    double wp = 0.0, wm = 0.0;
    for (int k = 0; k < 5; k++) {
      double y[4] = {states[k][2], states[k][3], states[k][4], states[k][5]};
      if (a && (y[2] <= 0 || y[3] <= 0))
        y[2] = 3000.0; /* entrained air: an absolute pressure near vacuum instead */
      double ym[4];
      hsu_unit_to_mass(&p, states[k][0], y, ym);
      wp = fmax(wp, t_jac_check(&p, hsu_unit_rhs, 0, states[k][0], states[k][1], y));
      wm = fmax(wm, t_jac_check(&p, hsu_unit_rhs_mass, 1, states[k][0], states[k][1], ym));
    }
    CHECK(wp < 1e-6, "Jacobian (pressure form, alpha %g) vs central differences: worst scaled "
          "error %.2e", p.entrained_air, wp);
    CHECK(wm < 1e-6, "Jacobian (mass form, alpha %g) vs central differences: worst scaled "
          "error %.2e", p.entrained_air, wm);
  }
}

/* ---- the two forms, round trip, initial state */

static void test_forms(const struct hsu_params *p0)
{
  struct hsu_params p = *p0;
  double worst_rt = 0.0, worst_chain = 0.0;
  for (int a = 0; a < 2; a++) {
    p.entrained_air = a ? 0.005 : 0.0;
    const double pr[6] = {1.0, 300.0, 1e5, 2e6, 5e7, 4e8};
    for (int i = 0; i < 6; i++)
      for (int j = 0; j < 6; j++) {
        double z = 0.03, zd = 0.7, y[4] = {0.002, 0.04, pr[i], pr[j]}, ym[4], yb[4];
        if (!a) {
          y[2] -= 3e6; /* pure oil: negative pressures too */
        }
        hsu_unit_to_mass(&p, z, y, ym);
        if (hsu_unit_from_mass(&p, z, ym, yb)) {
          worst_rt = INFINITY;
          continue;
        }
        /* the mass form resolves pressure to beta*2^-52 = 3e-7 Pa absolute */
        worst_rt = fmax(worst_rt, fmax(fabs(yb[2] - y[2]) / (fabs(y[2]) * 1e-12 + 1e-6),
                                       fabs(yb[3] - y[3]) / (fabs(y[3]) * 1e-12 + 1e-6)));
        /* chain rule: dm1/dt = exp(G1)*(dVl/dt + Vl/be1*dp1/dt), dm2 likewise */
        double fp[4], fm[4], Fp, Fm;
        if (hsu_unit_rhs(&p, z, zd, y, fp, &Fp) || hsu_unit_rhs_mass(&p, z, zd, ym, fm, &Fm)) {
          worst_chain = INFINITY;
          continue;
        }
        double vol[3];
        hsu_unit_volumes(&p, z, y, vol);
        double dVl = (p.piston_area - p.rod_area) * zd;
        double dVu = -p.piston_area * zd + p.floating_piston_area * y[1];
        /* be written here from MODEL 1.2b as printed: beta*(1 + a/p)/(1 + a*beta/p^2) */
        double be[2], aa = p.entrained_air * 101325.0;
        for (int c = 0; c < 2; c++) {
          double q = y[2 + c];
          be[c] = aa > 0 ? p.bulk_modulus * (1 + aa / q) / (1 + aa * p.bulk_modulus / (q * q))
                         : p.bulk_modulus;
        }
        double m1 = ym[2] / vol[1] * (dVl + vol[1] / be[0] * fp[2]);
        double m2 = ym[3] / vol[0] * (dVu + vol[0] / be[1] * fp[3]);
        /* dm/dt is the small difference of the volume change and the compression term */
        double sc = fmax(fabs(fm[2]), ym[2] / vol[1] * fabs(dVl));
        worst_chain = fmax(worst_chain, fmax(fabs(m1 - fm[2]), fabs(m2 - fm[3])) / sc);
        worst_chain = fmax(worst_chain, fabs(Fp - Fm) / fmax(fabs(Fp), 1.0));
        worst_chain = fmax(worst_chain, fabs(fp[1] - fm[1]) / fmax(fabs(fp[1]), 1.0) * 1e-3);
      }
  }
  CHECK(worst_rt < 1.0, "mass <-> pressure round trip (1 Pa..400 MPa, alpha 0 and 0.005) within "
        "1e-12 relative + 1e-6 Pa: worst %.2f of that", worst_rt);
  CHECK(worst_chain < 1e-9, "mass form = pressure form by the chain rule: worst %.2e",
        worst_chain);
  double y[4];
  hsu_unit_initial_state(p0, 0.05, y);
  double x0 = p0->rod_area / p0->floating_piston_area * 0.05;
  double pe = p0->gas_precharge_pressure *
                  pow(p0->gas_volume / (p0->gas_volume - p0->floating_piston_area * x0),
                      p0->polytropic_index) +
              p0->floating_piston_mass * p0->gravity / p0->floating_piston_area;
  CHECK(fabs(y[0] - x0) < 1e-15 && y[1] == 0.0 && fabs(y[2] - pe) < 1e-6 && y[2] == y[3],
        "initial state at z0 = 0.05 m: x %.6e m, p1 = p2 = %.3f Pa (closed form %.3f)", y[0],
        y[2], pe);
  double ydot[4];
  int rc = hsu_unit_rhs(p0, 0.05, 0.0, y, ydot, NULL);
  CHECK(rc == 0 && fabs(ydot[1]) < 1e-6 && fabs(ydot[2]) < 1e-3 && fabs(ydot[3]) < 1e-3,
        "initial state is at rest: dv/dt %.2e, dp1/dt %.2e, dp2/dt %.2e", ydot[1], ydot[2],
        ydot[3]);
  double yb[4] = {0.3, 0.0, 2e6, 2e6};
  rc = hsu_unit_rhs(p0, 0.0, 0.0, yb, ydot, NULL);
  CHECK(rc == 1, "rhs refuses x = 0.3 m (gas volume < 0): returns %d", rc);
}

/* ---- parameter check */

/* 1 if 0 is a valid value of the free parameter name (MODEL 1.5: masses, frictions, the air
 * fraction, the ambient pressure and gravity may vanish; areas, volumes, pressures, the
 * density, the bulk modulus and the indices may not). A parameter added to hsu_params.h that
 * accepts 0 fails test_params until it is named here. */
static int zero_ok(const char *name)
{
  static const char *const zero_valid[] = {"piston_mass", "piston_friction",
                                           "floating_piston_friction", "entrained_air",
                                           "ambient_pressure", "gravity"};
  for (size_t i = 0; i < sizeof zero_valid / sizeof zero_valid[0]; i++)
    if (strcmp(name, zero_valid[i]) == 0)
      return 1;
  return 0;
}

static void test_params(const struct hsu_params *p0)
{
  /* every free double of the unit (hsu_params.h, through t_n_unit_params) */
  const int nf = t_n_unit_params();
  struct sim_err err;
  CHECK(hsu_params_check(p0, &err) == 0, "preset paper-test-unit passes the check");
  const double bad[4] = {NAN, INFINITY, -INFINITY, -1.0};
  int nbad = 0, nok = 0;
  CHECK(nf == 20, "20 free doubles: MODEL 1.5's table and entrained_air (1.2b): %d", nf);
  for (int i = 0; i < nf; i++) {
    const char *name = hsu_param_name(i);
    char want[64];
    snprintf(want, sizeof want, "/%s", name);
    for (int k = 0; k < 5; k++) {
      struct hsu_params p = *p0;
      double v = k < 4 ? bad[k] : 0.0;
      *hsu_param_ref(&p, i) = v;
      memset(&err, 0, sizeof err);
      int rc = hsu_params_check(&p, &err);
      int expect_fail = k < 4 || !zero_ok(name);
      if (expect_fail) {
        int good = rc == -1 && err.code == SIM_E_INVALID && strcmp(err.field, want) == 0 &&
                   strstr(err.text, name) != NULL;
        if (!good)
          printf("     %s = %g: rc %d field '%s' text '%s'\n", name, v, rc,
                 err.field, err.text);
        nbad += good ? 0 : 1;
        nok += good;
      } else if (rc != 0) {
        printf("     %s = 0 rejected: %s\n", name, err.text);
        nbad++;
      }
    }
  }
  CHECK(nbad == 0, "every field: NaN, +inf, -inf, -1 (and 0 where > 0 is required) rejected "
        "naming the field (%d rejections checked, %d wrong)", nok, nbad);
  struct hsu_params p = *p0;
  p.rod_area = p.piston_area;
  int rc = hsu_params_check(&p, &err);
  CHECK(rc == -1 && strcmp(err.field, "/rod_area") == 0, "rod_area = piston_area: '%s' %s",
        err.field, err.text);
  p = *p0;
  p.orifice_count = 0;
  rc = hsu_params_check(&p, &err);
  CHECK(rc == -1 && strcmp(err.field, "/orifice_count") == 0, "orifice_count 0: '%s' %s",
        err.field, err.text);
  p = *p0;
  p.entrained_air = 0.5;
  rc = hsu_params_check(&p, &err);
  CHECK(rc == -1 && strcmp(err.field, "/entrained_air") == 0 && strstr(err.text, "0.5"),
        "entrained_air 0.5: '%s' %s", err.field, err.text);
  p = *p0;
  p.polytropic_index = 0.9;
  rc = hsu_params_check(&p, &err);
  CHECK(rc == -1 && strcmp(err.field, "/polytropic_index") == 0 && strstr(err.text, ">= 1"),
        "polytropic_index 0.9: '%s' %s", err.field, err.text);
  CHECK(hsu_params_check(NULL, &err) == -1 && hsu_params_check(&p, NULL) == -1,
        "NULL parameters and NULL err handled");
}

/* ---- spline */

static void test_spline(void)
{
  struct hsu_spline s;
  struct sim_err err;
  /* three knots 0, 1, 2: natural spline's middle curvature m1 = 6*(y2 - 2 y1 + y0)/(4h^2)
   * and, on [0, 1], S = y0 + (y1 - y0 - m1/6) t + m1/6 t^3 */
  const double x3[3] = {0, 1, 2}, y3[3] = {1.0, 3.0, 2.0};
  int rc = hsu_spline_init(&s, x3, y3, 3, &err);
  double m1 = 1.5 * (y3[2] - 2 * y3[1] + y3[0]), worst = 0.0;
  for (int i = 0; rc == 0 && i <= 20; i++) {
    double t = 0.05 * i, v, d, c;
    hsu_spline_eval(&s, t, &v, &d, &c);
    double ve = y3[0] + (y3[1] - y3[0] - m1 / 6) * t + m1 / 6 * t * t * t;
    double de = (y3[1] - y3[0] - m1 / 6) + m1 / 2 * t * t, ce = m1 * t;
    worst = fmax(worst, fmax(fabs(v - ve), fmax(fabs(d - de), fabs(c - ce))));
  }
  CHECK(rc == 0 && worst < 1e-13, "spline on 3 knots vs closed form: worst %.2e", worst);
  /* outside the knots: linear continuation with the end slope */
  double v, d, c, ve, de;
  hsu_spline_eval(&s, 2.0, &ve, &de, NULL);
  hsu_spline_eval(&s, 2.5, &v, &d, &c);
  CHECK(fabs(v - (ve + 0.5 * de)) < 1e-14 && fabs(d - de) < 1e-14 && c == 0.0,
        "spline beyond the last knot: value %.6f slope %.6f curvature %g", v, d, c);
  hsu_spline_free(&s);
  /* a straight line on uneven knots is reproduced exactly */
  double xl[7] = {0, 0.1, 0.35, 0.4, 1.0, 1.7, 2.0}, yl[7];
  for (int i = 0; i < 7; i++)
    yl[i] = 2.0 - 3.0 * xl[i];
  rc = hsu_spline_init(&s, xl, yl, 7, &err);
  worst = 0.0;
  for (int i = 0; rc == 0 && i <= 40; i++) {
    double t = -0.2 + 0.06 * i;
    hsu_spline_eval(&s, t, &v, &d, &c);
    worst = fmax(worst, fmax(fabs(v - (2.0 - 3.0 * t)), fmax(fabs(d + 3.0), fabs(c))));
  }
  CHECK(rc == 0 && worst < 1e-13, "spline reproduces a line on uneven knots: worst %.2e", worst);
  hsu_spline_free(&s);
  /* sin on [0, 2 pi] (its curvature is 0 at both ends): errors O(h^4), O(h^3), O(h^2) */
  enum { N = 41 };
  double xs[N], ys[N];
  for (int i = 0; i < N; i++) {
    xs[i] = 2 * M_PI * i / (N - 1);
    ys[i] = sin(xs[i]);
  }
  rc = hsu_spline_init(&s, xs, ys, N, &err);
  double e0 = 0, e1 = 0, e2 = 0;
  for (int i = 0; rc == 0 && i <= 1000; i++) {
    double t = 2 * M_PI * i / 1000;
    hsu_spline_eval(&s, t, &v, &d, &c);
    e0 = fmax(e0, fabs(v - sin(t)));
    e1 = fmax(e1, fabs(d - cos(t)));
    e2 = fmax(e2, fabs(c + sin(t)));
  }
  /* h = 0.157: 5/384 h^4 = 8e-6, h^3/24 = 1.6e-4, h^2/8 = 3e-3 (the classic bounds) */
  CHECK(e0 < 1e-5 && e1 < 2e-4 && e2 < 4e-3,
        "spline through sin, 41 knots: errors %.2e (value), %.2e (slope), %.2e (curvature)", e0,
        e1, e2);
  hsu_spline_free(&s);
  const double xb[3] = {0, 1, 1};
  rc = hsu_spline_init(&s, xb, y3, 3, &err);
  CHECK(rc == -1 && err.code == SIM_E_INVALID, "repeated knot rejected: %s", err.text);
}

/* ---- fit */

static void test_fit(void)
{
  struct hsu_fit fit;
  struct sim_err err;
  enum { N = 401 };
  static double z[N], f[N];
  const double a[5] = {500.0, 2e4, 3e5, -1e6, 5e7};
  const double offs[2] = {0.0, 0.6}; /* around 0 and an offset window [0.5, 0.7] */
  for (int o = 0; o < 2; o++) {
    for (int i = 0; i < N; i++) {
      z[i] = offs[o] - 0.1 + 0.2 * i / (N - 1);
      f[i] = a[0] + z[i] * (a[1] + z[i] * (a[2] + z[i] * (a[3] + z[i] * a[4])));
    }
    int rc = hsu_fit_poly(z, f, N, 4, &fit, &err);
    double worst = 0.0;
    for (int k = 0; k <= 4; k++)
      worst = fmax(worst, fabs(fit.a[k] - a[k]) / fabs(a[k]));
    /* the offset window converts coefficients through powers of 6: cond ~ 1e5 */
    CHECK(rc == 0 && worst < (o ? 1e-6 : 1e-10) && fabs(fit.r2 - 1.0) < 1e-12,
          "fit recovers a degree-4 polynomial (z in [%.1f, %.1f]): worst coefficient error "
          "%.2e, R^2 - 1 = %.1e, rms %.2e N",
          offs[o] - 0.1, offs[o] + 0.1, worst, fit.r2 - 1.0, fit.rms_residual);
  }
  /* least squares, not interpolation: a line through symmetric +-1 residuals */
  for (int i = 0; i < N; i++) {
    z[i] = -1.0 + 2.0 * i / (N - 1);
    f[i] = 3.0 + 2.0 * z[i] + ((i % 2) ? 1.0 : -1.0) * (i == N - 1 ? 0.0 : 1.0);
  }
  int rc = hsu_fit_poly(z, f, N - 1, 1, &fit, &err); /* N-1 points: 200 pairs of +-1 */
  CHECK(rc == 0 && fabs(fit.rms_residual - 1.0) < 1e-2 && fit.r2 < 1.0 && fit.r2 > 0.5,
        "fit of a line with +-1 N alternating residuals: a0 %.4f a1 %.4f rms %.4f R^2 %.4f",
        fit.a[0], fit.a[1], fit.rms_residual, fit.r2);
  rc = hsu_fit_poly(z, f, N, 0, &fit, &err);
  CHECK(rc == -1 && strcmp(err.field, "/degree") == 0, "degree 0: %s", err.text);
  rc = hsu_fit_poly(z, f, N, 9, &fit, &err);
  CHECK(rc == -1 && strcmp(err.field, "/degree") == 0, "degree 9: %s", err.text);
  rc = hsu_fit_poly(z, f, 4, 4, &fit, &err);
  CHECK(rc == -1 && strcmp(err.field, "/data/z") == 0, "4 points for degree 4: %s", err.text);
  double zn[6] = {0, 1, 2, NAN, 4, 5}, fn[6] = {0, 1, 2, 3, 4, 5};
  rc = hsu_fit_poly(zn, fn, 6, 2, &fit, &err);
  CHECK(rc == -1 && strcmp(err.field, "/data/z/3") == 0, "NaN z[3]: '%s' %s", err.field,
        err.text);
  double zc[6] = {1, 1, 1, 2, 2, 2};
  rc = hsu_fit_poly(zc, fn, 6, 2, &fit, &err);
  CHECK(rc == -1 && strcmp(err.field, "/data/z") == 0, "two distinct z for degree 2: %s",
        err.text);
  fn[2] = INFINITY;
  rc = hsu_fit_poly(fn, fn, 6, 2, &fit, &err);
  CHECK(rc == -1 && strncmp(err.field, "/data/", 6) == 0, "inf in data: '%s' %s", err.field,
        err.text);
}

int main(void)
{
  struct hsu_params p;
  hsu_params_paper_test_unit(&p);
  test_jacobians(&p);
  test_forms(&p);
  test_params(&p);
  test_spline();
  test_fit();
  return check_summary("test_core_hsu_unit");
}
