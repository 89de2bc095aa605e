/*
 * test_core_hsu_util.h - tiny helpers shared by the HSU core tests (their CHECKs, from
 * check.h, also print what was measured when it holds), and the Jacobian check of the unit
 * tests (test_core_hsu_unit.c, test_core_hsu_valves.c), the inversion of a flow law for its
 * pressure drop (test_core_hsu_physics.c, test_core_hsu_valves.c), and the count of the unit's free
 * parameters (the X-macro of core/hsu_params.h, through the calibration's table).
 */
#ifndef TEST_CORE_HSU_UTIL_H
#define TEST_CORE_HSU_UTIL_H

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hsu.h"
#include "hsu_calib.h"

#define CHECK_PRINT_OK
#include "check.h"

/* The number of the unit's free doubles: the first rows of the calibration's parameter table
 * (hsu_calib.h, made from the FREE rows of hsu_params.h, in its order), before the valves'
 * ("valves/..."). hsu_param_name(i) and hsu_param_ref(p, i) give each one's name and place;
 * tests that set every parameter in turn iterate over them. */
static inline int t_n_unit_params(void)
{
  int n = 0;
  const char *name;
  while ((name = hsu_param_name(n)) && !strchr(name, '/'))
    n++;
  return n;
}

static inline double t_rel(double a, double b)
{
  double d = fabs(a - b), s = fmax(fabs(a), fabs(b));
  return s > 0.0 ? d / s : 0.0;
}

static inline int t_run_sine(const struct hsu_params *p, double A, double f, int cycles,
                             int settle, int spc, const struct sim_control *ctl,
                             struct hsu_result *r)
{
  struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = A, .frequency = f,
                             .cycles = cycles, .settle_cycles = settle};
  struct sim_err err;
  if (hsu_run(p, &e, spc, ctl, r, &err)) {
    printf("run A=%g f=%g failed: %s: %s\n", A, f, sim_err_name(err.code), err.text);
    failures++;
    return -1;
  }
  return 0;
}

/* The pressure drop dp in [lo, hi] at which flow(p, dp), increasing in dp, is q: 200
 * bisections (to the last bit of a double for any bracket). */
static inline double t_drop_for_flow(double (*flow)(const struct hsu_params *, double),
                                     const struct hsu_params *p, double q, double lo, double hi)
{
  for (int i = 0; i < 200; i++) {
    double mid = 0.5 * (lo + hi);
    if (flow(p, mid) < q)
      lo = mid;
    else
      hi = mid;
  }
  return 0.5 * (lo + hi);
}

/* A unit right-hand side: pressure form (hsu_unit_rhs) or mass form (hsu_unit_rhs_mass). */
typedef int (*t_rhs_fn)(const struct hsu_params *, double, double, const double *, double *,
                        double *);

/* Worst scaled mismatch of J (and dz, dzd, dF) against central differences. Entry (i, j) is
 * compared as J_ij*s_j against the row's largest |J_ik*s_k| (s = typical magnitudes). */
static inline double t_jac_check(const struct hsu_params *p, t_rhs_fn f, int mass, double z,
                                 double zd, const double y[4])
{
  double J[4][4], dz[4], dzd[4], dF[4], dFdz, dFdzd;
  if (mass) {
    if (hsu_unit_jac_mass(p, z, zd, y, J, dz, dzd, dF, &dFdz, &dFdzd))
      return INFINITY;
  } else {
    hsu_unit_jac(p, z, zd, y, J, dz, dzd, dF, &dFdz, &dFdzd);
  }
  /* x, v, p1|m1, p2|m2, z, zd. A mass scale of 1e-4 m is 1.3e5 Pa: the difference step
   * (1e-5 of it) stays well above the pressure resolution of the mass form, beta*2^-52 */
  double s[6] = {1e-3, 1e-2, mass ? 1e-4 * fabs(y[2]) : 1e5, mass ? 1e-4 * fabs(y[3]) : 1e5,
                 1e-3, 1e-2};
  double A[5][6]; /* rows f0..f3, F; columns y0..y3, z, zd */
  for (int i = 0; i < 4; i++) {
    for (int j = 0; j < 4; j++)
      A[i][j] = J[i][j];
    A[i][4] = dz[i];
    A[i][5] = dzd[i];
  }
  for (int j = 0; j < 4; j++)
    A[4][j] = dF[j];
  A[4][4] = dFdz;
  A[4][5] = dFdzd;
  double worst = 0.0;
  for (int j = 0; j < 6; j++) {
    /* central differences at h and h/2, Richardson-extrapolated (error O(h^4)): the orifice
     * law bends on the scale pt = 1e4 Pa, and a step of 1e-5 of the scales moves p2 by ~70 Pa */
    double d[2][5];
    for (int r = 0; r < 2; r++) {
      double h = (r ? 0.5e-5 : 1e-5) * s[j];
      double yp[4], ym[4], fp[4], fm[4], Fp, Fm, zp = z, zm = z, zdp = zd, zdm = zd;
      memcpy(yp, y, sizeof yp);
      memcpy(ym, y, sizeof ym);
      if (j < 4) {
        yp[j] += h;
        ym[j] -= h;
      } else if (j == 4) {
        zp += h;
        zm -= h;
      } else {
        zdp += h;
        zdm -= h;
      }
      if (f(p, zp, zdp, yp, fp, &Fp) || f(p, zm, zdm, ym, fm, &Fm))
        return INFINITY;
      for (int i = 0; i < 5; i++)
        d[r][i] = (i < 4 ? fp[i] - fm[i] : Fp - Fm) / (2 * h);
    }
    for (int i = 0; i < 5; i++) {
      double fd = (4.0 * d[1][i] - d[0][i]) / 3.0;
      double rowmax = 0.0;
      for (int k = 0; k < 6; k++)
        rowmax = fmax(rowmax, fabs(A[i][k] * s[k]));
      if (rowmax == 0.0)
        rowmax = 1.0;
      double e = fabs(fd - A[i][j]) * s[j] / rowmax;
      if (e > worst)
        worst = e;
      if (e > 1e-6)
        printf("     entry (%d, %d): analytic %.6e, differences %.6e\n", i, j, A[i][j], fd);
    }
  }
  return worst;
}

#endif
