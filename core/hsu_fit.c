/*
 * hsu_fit.c - least-squares polynomial force-displacement fit (MODEL 1.9).
 *
 * F ~ sum_{k=0..N} a_k z^k. To keep the normal matrix out of it and the Vandermonde matrix well
 * conditioned, z is mapped to u = (z - c)/h in [-1, 1] (c = (zmax + zmin)/2, h = (zmax - zmin)/2)
 * and min ||V b - F||_2 with V[i][k] = u_i^k is solved by Householder QR (LAPACKE_dgels). The
 * ascending coefficients in z follow from the binomial expansion
 *   a_j = sum_{k>=j} b_k * h^-k * C(k, j) * (-c)^(k-j).
 * R^2 = 1 - SS_res/SS_tot (SS_tot = sum (F - mean F)^2; a constant F has R^2 = 1 if it is
 * reproduced exactly); rms_residual = sqrt(SS_res/n). Residuals are evaluated with the
 * u-polynomial (the better-conditioned form).
 */
#include "hsu.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int cmp_double(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

int hsu_fit_poly(const double *z, const double *f, size_t n, int degree, struct hsu_fit *out,
                 struct sim_err *err)
{
  double *V = NULL, *rhs = NULL, *sorted = NULL;
  int rc = -1;
  if (!out)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_fit_poly: no output");
  memset(out, 0, sizeof *out);
  if (degree < 1 || degree > HSU_FIT_MAX_DEGREE)
    return sim_err_set(err, SIM_E_INVALID, "/degree", "degree = %d must be in [1, %d]", degree,
                       HSU_FIT_MAX_DEGREE);
  if (!z || !f)
    return sim_err_set(err, SIM_E_INVALID, "/data/z", "no data to fit");
  if (n <= (size_t)degree)
    return sim_err_set(err, SIM_E_INVALID, "/data/z",
                       "a degree-%d fit needs more than %d points, got %zu", degree, degree, n);
  /* LAPACK indexes with int: a larger fit would overflow lapack_int */
  if (n > 100000000)
    return sim_err_set(err, SIM_E_LIMIT, "/data/z", "at most 100000000 points can be fitted");
  double zmin = INFINITY, zmax = -INFINITY, fmean = 0.0;
  for (size_t i = 0; i < n; i++) {
    if (!isfinite(z[i])) {
      char ptr[48];
      snprintf(ptr, sizeof ptr, "/data/z/%zu", i);
      return sim_err_set(err, SIM_E_INVALID, ptr, "z[%zu] is not a finite number", i);
    }
    if (!isfinite(f[i])) {
      char ptr[48];
      snprintf(ptr, sizeof ptr, "/data/force/%zu", i);
      return sim_err_set(err, SIM_E_INVALID, ptr, "force[%zu] is not a finite number", i);
    }
    if (z[i] < zmin)
      zmin = z[i];
    if (z[i] > zmax)
      zmax = z[i];
    fmean += f[i];
  }
  fmean /= (double)n;
  sorted = malloc(n * sizeof *sorted);
  if (!sorted)
    goto nomem;
  memcpy(sorted, z, n * sizeof *z);
  qsort(sorted, n, sizeof *sorted, cmp_double);
  size_t distinct = 1;
  for (size_t i = 1; i < n; i++)
    if (sorted[i] != sorted[i - 1])
      distinct++;
  if (distinct <= (size_t)degree) {
    sim_err_set(err, SIM_E_INVALID, "/data/z",
                "a degree-%d fit needs at least %d distinct z values, got %zu", degree,
                degree + 1, distinct);
    goto cleanup;
  }
  double c = 0.5 * (zmax + zmin), h = 0.5 * (zmax - zmin);
  size_t m = (size_t)degree + 1;
  V = malloc(n * m * sizeof *V);
  rhs = malloc(n * sizeof *rhs);
  if (!V || !rhs)
    goto nomem;
  for (size_t i = 0; i < n; i++) {
    double u = (z[i] - c) / h, pw = 1.0;
    for (size_t k = 0; k < m; k++) {
      V[k * n + i] = pw; /* column-major */
      pw *= u;
    }
    rhs[i] = f[i];
  }
  lapack_int info = LAPACKE_dgels(LAPACK_COL_MAJOR, 'N', (lapack_int)n, (lapack_int)m, 1, V,
                                  (lapack_int)n, rhs, (lapack_int)n);
  if (info < 0) {
    sim_err_set(err, SIM_E_INTERNAL, NULL, "LAPACKE_dgels: argument %d invalid", (int)-info);
    goto cleanup;
  }
  if (info > 0) {
    sim_err_set(err, SIM_E_INVALID, "/data/z",
                "the fit matrix is rank deficient (z has too few distinct values)");
    goto cleanup;
  }
  double b[HSU_FIT_MAX_DEGREE + 1];
  for (size_t k = 0; k < m; k++)
    b[k] = rhs[k];
  /* residuals with the u-form */
  double ssr = 0.0, sst = 0.0;
  for (size_t i = 0; i < n; i++) {
    double u = (z[i] - c) / h, acc = 0.0;
    for (size_t k = m; k-- > 0;)
      acc = acc * u + b[k];
    double r = f[i] - acc, d = f[i] - fmean;
    ssr += r * r;
    sst += d * d;
  }
  /* back to ascending coefficients in z */
  double binom[HSU_FIT_MAX_DEGREE + 1][HSU_FIT_MAX_DEGREE + 1];
  for (size_t k = 0; k < m; k++) {
    binom[k][0] = 1.0;
    binom[k][k] = 1.0;
    for (size_t j = 1; j < k; j++)
      binom[k][j] = binom[k - 1][j - 1] + binom[k - 1][j];
  }
  for (size_t j = 0; j < m; j++) {
    double acc = 0.0;
    for (size_t k = j; k < m; k++)
      acc += b[k] * pow(h, -(double)k) * binom[k][j] * pow(-c, (double)(k - j));
    out->a[j] = acc;
  }
  out->degree = degree;
  out->r2 = (sst > 0.0) ? 1.0 - ssr / sst : (ssr == 0.0 ? 1.0 : 0.0);
  out->rms_residual = sqrt(ssr / (double)n);
  rc = 0;
  goto cleanup;
nomem:
  sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for a fit of %zu points", n);
cleanup:
  free(V);
  free(rhs);
  free(sorted);
  if (rc != 0)
    memset(out, 0, sizeof *out);
  return rc;
}
