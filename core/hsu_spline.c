/*
 * hsu_spline.c - natural cubic spline (MODEL 1.6 `samples` excitation; the ride road profile).
 *
 * Knots x_0 < ... < x_{n-1}, values y_i, second derivatives m_i with m_0 = m_{n-1} = 0 and, for
 * 0 < i < n-1 (h_i = x_{i+1} - x_i):
 *   h_{i-1}*m_{i-1} + 2*(h_{i-1} + h_i)*m_i + h_i*m_{i+1}
 *     = 6*((y_{i+1} - y_i)/h_i - (y_i - y_{i-1})/h_{i-1})
 * solved by the Thomas algorithm (the matrix is strictly diagonally dominant). On [x_i, x_{i+1}]
 * with u = (t - x_i)/h, w = 1 - u:
 *   S(t) = w*y_i + u*y_{i+1} + h^2/6*((w^3 - w)*m_i + (u^3 - u)*m_{i+1})
 * Outside the knots: the end value and slope continued linearly, curvature 0.
 */
#include "hsu.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int hsu_spline_init(struct hsu_spline *s, const double *x, const double *y, size_t n,
                    struct sim_err *err)
{
  double *c = NULL; /* Thomas scratch */
  if (!s)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_spline_init: no spline");
  memset(s, 0, sizeof *s);
  if (!x || !y)
    return sim_err_set(err, SIM_E_INVALID, "/t", "spline knots missing");
  if (n < 2)
    return sim_err_set(err, SIM_E_INVALID, "/t", "a spline needs at least 2 knots, got %zu", n);
  for (size_t i = 0; i < n; i++) {
    if (!isfinite(x[i]))
      return sim_err_set(err, SIM_E_INVALID, "/t", "knot %zu is not finite", i);
    if (!isfinite(y[i]))
      return sim_err_set(err, SIM_E_INVALID, "/z", "value %zu is not finite", i);
    if (i > 0 && !(x[i] > x[i - 1]))
      return sim_err_set(err, SIM_E_INVALID, "/t",
                         "knots must be strictly increasing: t[%zu] = %g <= t[%zu] = %g", i,
                         x[i], i - 1, x[i - 1]);
  }
  s->x = malloc(n * sizeof *s->x);
  s->y = malloc(n * sizeof *s->y);
  s->m = calloc(n, sizeof *s->m);
  c = malloc(n * sizeof *c);
  if (!s->x || !s->y || !s->m || !c)
    goto nomem;
  memcpy(s->x, x, n * sizeof *x);
  memcpy(s->y, y, n * sizeof *y);
  s->n = n;
  if (n > 2) {
    /* forward sweep on rows 1..n-2; c[i] the modified super-diagonal, m[i] the modified rhs */
    for (size_t i = 1; i + 1 < n; i++) {
      double h0 = x[i] - x[i - 1], h1 = x[i + 1] - x[i];
      double b = 2.0 * (h0 + h1);
      double d = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
      double a = (i > 1) ? h0 : 0.0;
      double den = b - a * (i > 1 ? c[i - 1] : 0.0);
      c[i] = h1 / den;
      s->m[i] = (d - a * (i > 1 ? s->m[i - 1] : 0.0)) / den;
    }
    /* back substitution; m[n-1] = 0 */
    for (size_t i = n - 2; i >= 1; i--) {
      if (i + 2 < n)
        s->m[i] -= c[i] * s->m[i + 1];
      if (i == 1)
        break;
    }
  }
  free(c);
  return 0;
nomem:
  free(c);
  hsu_spline_free(s);
  return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for a spline of %zu knots", n);
}

void hsu_spline_eval(const struct hsu_spline *s, double t, double *y, double *dy, double *d2y)
{
  size_t n = s->n;
  const double *x = s->x, *v = s->y, *m = s->m;
  double Y, D, C;
  if (t <= x[0] || t >= x[n - 1]) {
    size_t i = (t <= x[0]) ? 0 : n - 2; /* end interval */
    double h = x[i + 1] - x[i];
    double slope;
    double xe, ye;
    if (t <= x[0]) {
      /* S'(x_0) = (y1 - y0)/h - h/6*(2 m0 + m1) */
      slope = (v[1] - v[0]) / h - h / 6.0 * (2.0 * m[0] + m[1]);
      xe = x[0];
      ye = v[0];
    } else {
      /* S'(x_{n-1}) = (y_{n-1} - y_{n-2})/h + h/6*(m_{n-2} + 2 m_{n-1}) */
      slope = (v[n - 1] - v[n - 2]) / h + h / 6.0 * (m[n - 2] + 2.0 * m[n - 1]);
      xe = x[n - 1];
      ye = v[n - 1];
    }
    Y = ye + slope * (t - xe);
    D = slope;
    C = 0.0;
  } else {
    size_t lo = 0, hi = n - 1; /* x[lo] <= t < x[hi] */
    while (hi - lo > 1) {
      size_t mid = lo + (hi - lo) / 2;
      if (x[mid] <= t)
        lo = mid;
      else
        hi = mid;
    }
    double h = x[hi] - x[lo];
    double u = (t - x[lo]) / h, w = 1.0 - u;
    Y = w * v[lo] + u * v[hi] +
        h * h / 6.0 * ((w * w * w - w) * m[lo] + (u * u * u - u) * m[hi]);
    D = (v[hi] - v[lo]) / h + h / 6.0 * (-(3.0 * w * w - 1.0) * m[lo] + (3.0 * u * u - 1.0) * m[hi]);
    C = w * m[lo] + u * m[hi];
  }
  if (y)
    *y = Y;
  if (dy)
    *dy = D;
  if (d2y)
    *d2y = C;
}

void hsu_spline_free(struct hsu_spline *s)
{
  if (!s)
    return;
  free(s->x);
  free(s->y);
  free(s->m);
  memset(s, 0, sizeof *s);
}
