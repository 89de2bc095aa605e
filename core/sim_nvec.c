/*
 * sim_nvec.c - the serial N_Vector's element loops, compiled with the core (see sim_nvec.h).
 *
 * Each function computes what SUNDIALS 6.4.1's nvector_serial.c computes, element by element
 * with the same expression (z = a*x + b*y, z = c*(x + y), ...), the same special cases where
 * they round differently, and every reduction (dot product, weighted sums of squares, norms,
 * minimum) summed in index order. Results are therefore the same to the bit; only the
 * instruction count changes (the element loops vectorise, the reductions keep their order).
 * Multiply-adds must not be fused into FMA (that rounds once instead of twice): the pragmas
 * below forbid the contraction on compilers and targets that would do it.
 *
 * z = a*x + b*y (N_VLinearSum): SUNDIALS' special cases are
 *   y <- a*x + y (z == y, b == 1), x <- b*y + x (z == x, a == 1), x + y, x - y, a*x + y,
 *   a*x - y: the same value as a*x + b*y, since a product with +-1 and a sum with a negated
 *   operand are exact;
 *   a == b: c*(x + y), a == -b: c*(x - y): rounded differently, kept as they are.
 */
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off", "tree-vectorize", "vect-cost-model=dynamic")
#endif

#include "sim_nvec.h"

#include <math.h>
#include <nvector/nvector_serial.h>

#define LEN(v) ((size_t)NV_LENGTH_S(v))
#define DAT(v) NV_DATA_S(v)

static void v_linearsum(sunrealtype a, N_Vector x, sunrealtype b, N_Vector y, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x), *yd = DAT(y);
  double *zd = DAT(z);
  /* the order of SUNDIALS' tests: with a or b = +-1 (axpy, sum, difference, a*x +- y) it
   * never reaches c*(x +- y), whose zero can have the other sign (a = -1, b = 1, x = y:
   * -x + y = +0, -(x - y) = -0) */
  int general = 1;
  if (fabs(a) != 1.0 && fabs(b) != 1.0)
    general = a == b ? 0 : a == -b ? -1 : 1;
  if (general == 1) {
    for (size_t i = 0; i < n; i++)
      zd[i] = (a * xd[i]) + (b * yd[i]);
  } else if (general == 0) {
    for (size_t i = 0; i < n; i++)
      zd[i] = a * (xd[i] + yd[i]);
  } else {
    for (size_t i = 0; i < n; i++)
      zd[i] = a * (xd[i] - yd[i]);
  }
}

static void v_const(sunrealtype c, N_Vector z)
{
  const size_t n = LEN(z);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = c;
}

static void v_prod(N_Vector x, N_Vector y, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x), *yd = DAT(y);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = xd[i] * yd[i];
}

static void v_div(N_Vector x, N_Vector y, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x), *yd = DAT(y);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = xd[i] / yd[i];
}

/* c*x (copy for c = 1 and negation for c = -1 give the same values) */
static void v_scale(sunrealtype c, N_Vector x, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = c * xd[i];
}

static void v_abs(N_Vector x, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = fabs(xd[i]);
}

static void v_inv(N_Vector x, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = 1.0 / xd[i];
}

static void v_addconst(N_Vector x, sunrealtype b, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = xd[i] + b;
}

static sunrealtype v_dotprod(N_Vector x, N_Vector y)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x), *yd = DAT(y);
  double s = 0.0;
  for (size_t i = 0; i < n; i++)
    s += xd[i] * yd[i];
  return s;
}

static sunrealtype v_maxnorm(N_Vector x)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double m = 0.0;
  for (size_t i = 0; i < n; i++)
    if (fabs(xd[i]) > m)
      m = fabs(xd[i]);
  return m;
}

static sunrealtype v_wsqrsum(N_Vector x, N_Vector w)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x), *wd = DAT(w);
  double s = 0.0;
  for (size_t i = 0; i < n; i++) {
    double p = xd[i] * wd[i];
    s += p * p;
  }
  return s;
}

static sunrealtype v_wrmsnorm(N_Vector x, N_Vector w)
{
  return sqrt(v_wsqrsum(x, w) / (sunrealtype)NV_LENGTH_S(x));
}

static sunrealtype v_wsqrsummask(N_Vector x, N_Vector w, N_Vector id)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x), *wd = DAT(w), *idd = DAT(id);
  double s = 0.0;
  for (size_t i = 0; i < n; i++)
    if (idd[i] > 0.0) {
      double p = xd[i] * wd[i];
      s += p * p;
    }
  return s;
}

static sunrealtype v_wrmsnormmask(N_Vector x, N_Vector w, N_Vector id)
{
  return sqrt(v_wsqrsummask(x, w, id) / (sunrealtype)NV_LENGTH_S(x));
}

static sunrealtype v_min(N_Vector x)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double m = xd[0];
  for (size_t i = 1; i < n; i++)
    if (xd[i] < m)
      m = xd[i];
  return m;
}

static sunrealtype v_wl2norm(N_Vector x, N_Vector w) { return sqrt(v_wsqrsum(x, w)); }

static sunrealtype v_l1norm(N_Vector x)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double s = 0.0;
  for (size_t i = 0; i < n; i++)
    s += fabs(xd[i]);
  return s;
}

static void v_compare(sunrealtype c, N_Vector x, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double *zd = DAT(z);
  for (size_t i = 0; i < n; i++)
    zd[i] = fabs(xd[i]) >= c ? 1.0 : 0.0;
}

static sunbooleantype v_invtest(N_Vector x, N_Vector z)
{
  const size_t n = LEN(x);
  const double *xd = DAT(x);
  double *zd = DAT(z);
  sunbooleantype ok = SUNTRUE;
  for (size_t i = 0; i < n; i++) {
    if (xd[i] == 0.0)
      ok = SUNFALSE;
    else
      zd[i] = 1.0 / xd[i];
  }
  return ok;
}

void sim_nvec_fast(N_Vector v)
{
  N_Vector_Ops o = v->ops;
  o->nvlinearsum = v_linearsum;
  o->nvconst = v_const;
  o->nvprod = v_prod;
  o->nvdiv = v_div;
  o->nvscale = v_scale;
  o->nvabs = v_abs;
  o->nvinv = v_inv;
  o->nvaddconst = v_addconst;
  o->nvdotprod = v_dotprod;
  o->nvmaxnorm = v_maxnorm;
  o->nvwrmsnorm = v_wrmsnorm;
  o->nvwrmsnormmask = v_wrmsnormmask;
  o->nvmin = v_min;
  o->nvwl2norm = v_wl2norm;
  o->nvl1norm = v_l1norm;
  o->nvcompare = v_compare;
  o->nvinvtest = v_invtest;
  /* the local reductions (for a serial vector the same as the global ones) */
  o->nvdotprodlocal = v_dotprod;
  o->nvmaxnormlocal = v_maxnorm;
  o->nvminlocal = v_min;
  o->nvl1normlocal = v_l1norm;
  o->nvinvtestlocal = v_invtest;
  o->nvwsqrsumlocal = v_wsqrsum;
  o->nvwsqrsummasklocal = v_wsqrsummask;
}
