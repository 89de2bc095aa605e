/*
 * ride_lti.c - exact discretisation of a linear vehicle (every station torsion_bar, contact
 * bilateral): the vehicle is then a linear time-invariant system driven by the road,
 *
 *   y' = A y + sum_i b_i u_i(t),   u_i = kw zr_i + cw dzr_i/dt  (N),   b_i = e_(wheel i)/mw,
 *
 * A the constant Jacobian of ride_model.c (MODEL 2.2), y the state of ride_impl.h. Over a step
 * [t_j, t_j + h] (h the output interval, or h/msub, see below)
 *
 *   y(t_j + h) = e^(A h) y(t_j) + sum_i int_0^h e^(A (h - s)) b_i u_i(t_j + s) ds,
 *
 * the first term exact (the matrix exponential, computed once per run), the input term exact
 * for an input that is a polynomial of degree S - 1 in s: u_i is replaced by the polynomial
 * through S equally spaced samples t_(j+o) .. t_(j+o+S-1) around the step (o = -(S/2 - 1)
 * centred, shifted to one side near a kink of u_i), and
 *
 *   int_0^1 e^(A h (1 - v)) b_i v^m/m! dv h = the top-right block of exp([[A h, h b_i e_0^T],
 *                                                                         [0,   J         ]])
 *
 * (J the S x S shift matrix with ones above the diagonal; its exponential is upper triangular
 * with e^(J v)_(0,m) = v^m/m!). So each step costs one matrix-vector product with e^(A h)
 * plus one with the S weight vectors of each wheel, and one road evaluation (the newest node).
 *
 * Road kinks (a wheel reaching the road start, bump edges, iso8608's fade-in end, profile
 * points and ends, half-round contact points, sine_time starts, and t = 0) are never inside a
 * stencil: near a kink the stencil shifts to the kink's side; a step that contains a kink is
 * cut there, and each piece takes S Chebyshev nodes inside it (the matrices of that piece's
 * length computed on the spot), so that the one-sided value of dzr at the kink never enters.
 *
 * Accuracy. Between kinks each form is smooth, and the interpolation error of a sinusoidal
 * component of angular frequency W is at most Pmax (W h)^S relative to its own amplitude,
 * Pmax = max over the stencils and v in [0, 1] of |prod_j (v - v_j)|/S!. S (4, 6, ..., 12) and
 * the substeps per output interval msub are the smallest with Pmax (W h/msub)^S <= rtol
 * (the run's relative tolerance, default RIDE_RTOL_LINEAR: rtol keeps its meaning, and the
 * accuracy check's 100x tighter run tightens the bound). W per form: sine 2 pi v/lambda;
 * sine_time 2 pi f; bump 2 pi v/L; iso8608 2 pi n_max v + pi v/fade_in (the fade-in window
 * multiplies every harmonic); profile 0 (piecewise linear: exact); half_round 2 v/rho with rho
 * = h + R - sqrt(2 R h + h^2) the distance from a contact point to the envelope's branch point
 * (a Cauchy estimate: the envelope is analytic in a disc of radius rho/2 around any point of
 * its support). The matrix exponential: Taylor series on the matrix scaled to norm <= 1/2
 * (terms until they fall below 1e-17 of the sum) and squared back.
 *
 * Pure numerics: no I/O; allocation only in ride_lti_integrate.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sim_cvode.h"
#include "ride_impl.h"

#define LTI_MAX_S 12                              /* stencil nodes (degree 11) */
#define LTI_NSHIFT (LTI_MAX_S - 1)                /* stencil offsets o = 2 - S .. 0 */
#define LTI_RING 32                               /* road samples kept (>= 2 S, power of 2) */
#define LTI_MAX_AUG (2 * RIDE_MAX_DOF + LTI_MAX_S) /* augmented matrix size */
/* substeps per output interval: beyond this the run is left to CVODE (a road far faster than
 * the output rate; CVODE bounds its steps by the output interval the same way) */
#define LTI_MAX_SUBSTEPS 64

/* ---- small dense linear algebra, row-major n x n */

static void matmul(int n, const double *a, const double *b, double *c)
{
  for (int i = 0; i < n; i++) {
    double *ci = c + (size_t)i * n;
    for (int j = 0; j < n; j++)
      ci[j] = 0.0;
    for (int k = 0; k < n; k++) {
      const double aik = a[(size_t)i * n + k];
      if (aik == 0.0)
        continue;
      const double *bk = b + (size_t)k * n;
      for (int j = 0; j < n; j++)
        ci[j] += aik * bk[j];
    }
  }
}

static double norm1(int n, const double *a)
{
  double best = 0.0;
  for (int j = 0; j < n; j++) {
    double s = 0.0;
    for (int i = 0; i < n; i++)
      s += fabs(a[(size_t)i * n + j]);
    if (s > best)
      best = s;
  }
  return best;
}

/* E = exp(M), n <= LTI_MAX_AUG: scaling to ||M/2^s||_1 <= 1/2, Taylor series, squaring. */
void ride_lti_expm(int n, const double *M, double *E)
{
  double X[LTI_MAX_AUG * LTI_MAX_AUG], T[LTI_MAX_AUG * LTI_MAX_AUG],
      U[LTI_MAX_AUG * LTI_MAX_AUG];
  const size_t nn = (size_t)n * (size_t)n;
  double nm = norm1(n, M);
  int s = 0;
  while (nm > 0.5 && s < 1000) {
    nm *= 0.5;
    s++;
  }
  const double sc = ldexp(1.0, -s);
  for (size_t k = 0; k < nn; k++) {
    X[k] = M[k] * sc;
    T[k] = X[k]; /* term 1 */
    E[k] = X[k];
  }
  for (int i = 0; i < n; i++)
    E[(size_t)i * n + i] += 1.0;
  /* term k = term (k-1) X / k; ||term k|| <= (1/2)^k/k!: 25 terms reach 1e-33 */
  for (int k = 2; k <= 30; k++) {
    matmul(n, T, X, U);
    double tn = 0.0, en = 0.0;
    for (size_t q = 0; q < nn; q++) {
      T[q] = U[q] / k;
      E[q] += T[q];
      tn += fabs(T[q]);
      en += fabs(E[q]);
    }
    if (tn <= 1e-17 * en)
      break;
  }
  for (int q = 0; q < s; q++) {
    matmul(n, E, E, U);
    memcpy(E, U, nn * sizeof *E);
  }
}

/* ---- the per-run plan */

struct lti_plan {
  const struct ride_model *m;
  int neq, n, S, msub;
  double h;                                   /* step, s */
  double A[4 * RIDE_MAX_DOF * RIDE_MAX_DOF];  /* row-major neq x neq */
  double Phi[4 * RIDE_MAX_DOF * RIDE_MAX_DOF];/* e^(A h) */
  /* weights of the stencil with offset o (index o - (2 - S)), wheel i, node j: neq values */
  double *G;
  /* weights of S Chebyshev nodes over a whole step (a step touching a kink), wheel i */
  double *Gc;
  double cheb[LTI_MAX_S];                     /* Chebyshev nodes in (0, 1) */
  /* kinks per wheel (time, s), sorted; profile: computed from the points */
  double kt[RIDE_MAX_STATIONS][8];
  int nk[RIDE_MAX_STATIONS];
  int kc[RIDE_MAX_STATIONS];                  /* cursor: first kink not before the step */
  const struct ride_road *road;               /* NULL = flat */
  size_t pk0;                                 /* profile: first point index with x >= 0 */
  int pzero;                                  /* profile: x = 0 is a kink (x_0 < 0 < x_(n-1)) */
  long road_evals;
  struct ride_road_grid *grid;                /* the road on the step grid t_j = j h */
  /* road cache over grid indices (tagged slots) */
  long tag[LTI_RING];
  double cu[LTI_RING][RIDE_MAX_STATIONS], cz[LTI_RING][RIDE_MAX_STATIONS];
  /* per wheel: no kink in (lo, hi) (lo may be a conservative stand-in), for the fast path */
  double lo[RIDE_MAX_STATIONS], hi[RIDE_MAX_STATIONS];
  double PhiT[4 * RIDE_MAX_DOF * RIDE_MAX_DOF]; /* e^(A h) column-major (axpy form) */
};

#define G_AT(P, o, i, j) ((P)->G + ((((size_t)((o) - (2 - (P)->S)) * (P)->n + (i)) * (P)->S + (j)) * (P)->neq))
#define GC_AT(P, i, j) ((P)->Gc + (((size_t)(i) * (P)->S + (j)) * (P)->neq))

/* Coefficients c[0..S-1] of the Lagrange polynomial of node j over nodes v[0..S-1]. */
static void lagrange(int S, const double *v, int j, double *c)
{
  double p[LTI_MAX_S + 1] = {1.0};
  int deg = 0;
  double den = 1.0;
  for (int q = 0; q < S; q++) {
    if (q == j)
      continue;
    /* p *= (x - v_q) */
    p[deg + 1] = 0.0;
    for (int d = deg + 1; d >= 1; d--)
      p[d] = p[d - 1] - v[q] * p[d];
    p[0] = -v[q] * p[0];
    deg++;
    den *= v[j] - v[q];
  }
  for (int d = 0; d < S; d++)
    c[d] = p[d] / den;
}

/* For a piece of length sigma (s) and wheel i: Phi_s = e^(A sigma) (if not NULL) and R, neq x S
 * row-major: column m is the response at the piece's end to the input v^m (v in units of
 * sigma from the piece's start), m! times column neq + m of the augmented exponential. */
static void piece_R(const struct lti_plan *P, double sigma, int i, double *Phi_s, double *R)
{
  const int neq = P->neq, S = P->S, na = neq + S;
  double M[LTI_MAX_AUG * LTI_MAX_AUG] = {0}, E[LTI_MAX_AUG * LTI_MAX_AUG];
  for (int r = 0; r < neq; r++)
    for (int c = 0; c < neq; c++)
      M[r * na + c] = P->A[r * neq + c] * sigma;
  const int row = P->m->ndof + 2 + i;
  M[row * na + neq] = sigma / P->m->mw; /* h b_i e_0^T */
  for (int q = 0; q + 1 < S; q++)
    M[(neq + q) * na + neq + q + 1] = 1.0; /* J */
  ride_lti_expm(na, M, E);
  if (Phi_s)
    for (int r = 0; r < neq; r++)
      for (int c = 0; c < neq; c++)
        Phi_s[r * neq + c] = E[r * na + c];
  double fact = 1.0;
  for (int q = 0; q < S; q++) {
    if (q > 0)
      fact *= q;
    for (int r = 0; r < neq; r++)
      R[r * S + q] = E[r * na + neq + q] * fact;
  }
}

/* The weights w[j*neq ..] of the input values at nodes v[0..S-1]: the piece's input
 * contribution is sum_j w_j u_i(v_j) (Lagrange basis expanded in monomials). */
static void weights_from_R(const struct lti_plan *P, const double *R, const double *v, double *w)
{
  const int neq = P->neq, S = P->S;
  for (int j = 0; j < S; j++) {
    double c[LTI_MAX_S];
    lagrange(S, v, j, c);
    for (int r = 0; r < neq; r++) {
      double acc = 0.0;
      for (int q = 0; q < S; q++)
        acc += R[r * S + q] * c[q];
      w[(size_t)j * neq + r] = acc;
    }
  }
}

/* Largest |prod_j (v - v_j)| over v in [0, 1], nodes v_j = o + j (j < S). */
static double stencil_bound(int S, int o)
{
  double best = 0.0;
  for (int k = 0; k <= 1000; k++) {
    double v = k / 1000.0, p = 1.0;
    for (int j = 0; j < S; j++)
      p *= v - (o + j);
    if (fabs(p) > best)
      best = fabs(p);
  }
  return best;
}

/* W (rad/s): the road's fastest angular frequency (half_round: its Cauchy rate); also returns
 * in *cauchy whether the bound carries S! (1: no, a Cauchy estimate). */
static double road_rate(const struct ride_road *r, int *cauchy)
{
  *cauchy = 0;
  if (!r)
    return 0.0;
  const double v = r->speed;
  switch (r->type) {
  case RIDE_ROAD_SINE:
    return 2.0 * M_PI * v / r->wavelength;
  case RIDE_ROAD_SINE_TIME:
    return 2.0 * M_PI * r->frequency;
  case RIDE_ROAD_BUMP:
    return 2.0 * M_PI * v / r->length;
  case RIDE_ROAD_ISO8608:
    return 2.0 * M_PI * r->n_max * v + (r->fade_in > 0.0 ? M_PI * v / r->fade_in : 0.0);
  case RIDE_ROAD_HALF_ROUND: {
    const double hh = r->height, R = r->radius;
    const double rho = hh + R - sqrt(2.0 * R * hh + hh * hh);
    *cauchy = 1;
    return 2.0 * v / rho;
  }
  default: /* profile (piecewise linear), flat */
    return 0.0;
  }
}

/* The kinks of each wheel (times); profile points are found from the points directly. */
static void plan_kinks(struct lti_plan *P)
{
  const struct ride_road *r = P->road;
  const struct ride_model *m = P->m;
  for (int i = 0; i < P->n; i++) {
    int nk = 0;
    P->kt[i][nk++] = 0.0;
    if (r && r->type != RIDE_ROAD_FLAT && r->type != RIDE_ROAD_PROFILE) {
      const double s = m->l[i] - m->l[0]; /* x_i = v t + s */
      double xs[3];
      int nx = 0;
      switch (r->type) {
      case RIDE_ROAD_SINE:
        xs[nx++] = 0.0;
        break;
      case RIDE_ROAD_ISO8608:
        xs[nx++] = 0.0;
        if (r->fade_in > 0.0)
          xs[nx++] = r->fade_in;
        break;
      case RIDE_ROAD_BUMP:
        xs[nx++] = r->x0;
        xs[nx++] = r->x0 + r->length;
        break;
      case RIDE_ROAD_HALF_ROUND: {
        double c = sqrt(2.0 * r->radius * r->height + r->height * r->height);
        xs[nx++] = r->x0 + r->height - c;
        xs[nx++] = r->x0 + r->height + c;
      } break;
      case RIDE_ROAD_SINE_TIME:
        if (!r->in_phase && -s / r->speed > 0.0)
          P->kt[i][nk++] = -s / r->speed;
        break;
      default:
        break;
      }
      for (int q = 0; q < nx; q++) {
        double t = (xs[q] - s) / r->speed;
        if (t > 0.0)
          P->kt[i][nk++] = t;
      }
    }
    /* sort (at most 4) */
    for (int a = 1; a < nk; a++)
      for (int b = a; b > 0 && P->kt[i][b] < P->kt[i][b - 1]; b--) {
        double t = P->kt[i][b];
        P->kt[i][b] = P->kt[i][b - 1];
        P->kt[i][b - 1] = t;
      }
    P->nk[i] = nk;
    P->kc[i] = 0;
  }
  if (r && r->type == RIDE_ROAD_PROFILE) {
    size_t k = 0;
    while (k < r->n && r->x[k] < 0.0)
      k++;
    P->pk0 = k;
    P->pzero = r->x[0] < 0.0 && r->x[r->n - 1] > 0.0 && (k >= r->n || r->x[k] > 0.0);
  }
}

/* Kink times of wheel i within [ta, tb] (fuzz: eps either side), written to out (at most
 * max); returns the count, or max + 1 if there are more. */
static int kinks_in(struct lti_plan *P, int i, double ta, double tb, double eps, double *out,
                    int max)
{
  int c = 0;
  for (int q = P->kc[i]; q < P->nk[i]; q++) {
    double t = P->kt[i][q];
    if (t < ta - eps)
      continue;
    if (t > tb + eps)
      break;
    if (c >= max)
      return max + 1;
    out[c++] = t;
  }
  const struct ride_road *r = P->road;
  if (r && r->type == RIDE_ROAD_PROFILE) {
    const double s = P->m->l[i] - P->m->l[0], v = r->speed;
    const double xa = v * (ta - eps) + s, xb = v * (tb + eps) + s;
    if (P->pzero && xa <= 0.0 && xb >= 0.0) {
      if (c >= max)
        return max + 1;
      out[c++] = -s / v;
    }
    /* first point with x >= xa */
    size_t lo = P->pk0, hi = r->n;
    while (lo < hi) {
      size_t mid = lo + (hi - lo) / 2;
      if (r->x[mid] < xa)
        lo = mid + 1;
      else
        hi = mid;
    }
    for (size_t k = lo; k < r->n && r->x[k] <= xb; k++) {
      if (c >= max)
        return max + 1;
      out[c++] = (r->x[k] - s) / v;
    }
    /* merge order: the extra x = 0 kink comes before every point at x >= 0 */
  }
  return c;
}

/* Advances wheel i's cursor past kinks before t (they no longer matter). */
static void kinks_drop(struct lti_plan *P, int i, double t)
{
  while (P->kc[i] < P->nk[i] && P->kt[i][P->kc[i]] < t)
    P->kc[i]++;
}

/* The earliest kink of wheel i after t + eps (1e300 if none). */
static double next_kink(const struct lti_plan *P, int i, double t, double eps)
{
  double best = 1e300;
  for (int q = 0; q < P->nk[i]; q++)
    if (P->kt[i][q] > t + eps) {
      best = P->kt[i][q];
      break;
    }
  const struct ride_road *r = P->road;
  if (r && r->type == RIDE_ROAD_PROFILE) {
    const double s = P->m->l[i] - P->m->l[0], v = r->speed;
    if (P->pzero && -s / v > t + eps && -s / v < best)
      best = -s / v;
    const double xa = v * (t + eps) + s;
    size_t lo = P->pk0, hi = r->n; /* first point with x > xa */
    while (lo < hi) {
      size_t mid = lo + (hi - lo) / 2;
      if (r->x[mid] <= xa)
        lo = mid + 1;
      else
        hi = mid;
    }
    if (lo < r->n && (r->x[lo] - s) / v < best)
      best = (r->x[lo] - s) / v;
  }
  return best;
}

static int plan_init(struct lti_plan *P, const struct ride_model *m, double rate, double rtol,
                     double t_end)
{
  memset(P, 0, sizeof *P);
  P->m = m;
  P->neq = m->neq;
  P->n = m->n;
  P->road = m->road ? ride_road_params(m->road) : NULL;
  const int neq = m->neq;
  double J[4 * RIDE_MAX_DOF * RIDE_MAX_DOF] = {0}, y0[2 * RIDE_MAX_DOF] = {0};
  ride_model_jac(m, 0.0, y0, J, neq); /* column-major */
  for (int r = 0; r < neq; r++)
    for (int c = 0; c < neq; c++)
      P->A[r * neq + c] = J[c * neq + r];
  /* stencil size and substeps from the error bound */
  int cauchy;
  const double W = road_rate(P->road, &cauchy);
  const double h0 = 1.0 / rate;
  int S = 0, msub = 1;
  for (int s = 4; s <= LTI_MAX_S; s += 2) {
    double pm = 0.0, f = 1.0;
    for (int o = 2 - s; o <= 0; o++) {
      double b = stencil_bound(s, o);
      if (b > pm)
        pm = b;
    }
    for (int q = 2; q <= s && !cauchy; q++)
      f *= q;
    pm /= f;
    /* smallest msub with pm (W h0/msub)^s <= rtol */
    double need = W * h0 / pow(rtol / pm, 1.0 / s);
    int ms = need <= 1.0 ? 1 : (int)ceil(need);
    if (s == LTI_MAX_S || ms == 1) {
      S = s;
      msub = ms;
      break;
    }
  }
  if (msub > LTI_MAX_SUBSTEPS)
    return -1;
  /* a profile whose points are dense against the output grid makes most steps kink steps
   * (two matrix exponentials each): more than one point crossing per 16 output intervals
   * and wheel over the run is left to CVODE */
  if (P->road && P->road->type == RIDE_ROAD_PROFILE && t_end > 0.0) {
    const struct ride_road *r = P->road;
    const double xa = m->l[m->n - 1] - m->l[0], xb = r->speed * t_end;
    size_t cnt = 0;
    for (size_t k = 0; k < r->n; k++)
      cnt += r->x[k] >= xa && r->x[k] <= xb;
    if ((double)cnt * 16.0 > t_end * rate)
      return -1;
  }
  P->S = S;
  P->msub = msub;
  P->h = h0 / msub;
  for (int j = 0; j < S; j++)
    P->cheb[j] = 0.5 * (1.0 - cos((2.0 * j + 1.0) * M_PI / (2.0 * S)));
  P->G = malloc(sizeof(double) * (size_t)(S - 1) * (size_t)P->n * (size_t)S * (size_t)neq);
  P->Gc = malloc(sizeof(double) * (size_t)P->n * (size_t)S * (size_t)neq);
  if (!P->G || !P->Gc)
    return -2;
  for (int i = 0; i < P->n; i++) {
    double R[2 * RIDE_MAX_DOF * LTI_MAX_S];
    piece_R(P, P->h, i, i == 0 ? P->Phi : NULL, R);
    weights_from_R(P, R, P->cheb, GC_AT(P, i, 0));
    for (int o = 2 - S; o <= 0; o++) {
      double v[LTI_MAX_S];
      for (int j = 0; j < S; j++)
        v[j] = o + j;
      weights_from_R(P, R, v, G_AT(P, o, i, 0));
    }
  }
  plan_kinks(P);
  for (int r = 0; r < neq; r++)
    for (int c = 0; c < neq; c++)
      P->PhiT[c * neq + r] = P->Phi[r * neq + c];
  for (int q = 0; q < LTI_RING; q++)
    P->tag[q] = -1;
  if (m->road && !(P->grid = ride_road_grid_new(m->road, m->l, P->n, P->h)))
    return -2;
  return 0;
}

static void road_u(struct lti_plan *P, double t, double *u, double *zr, double *dzr);

/* The road's u and zr at grid index j (cached; ride_road_grid_inputs, the values of road_u at
 * t = j h to round-off). */
static const double *cache_u(struct lti_plan *P, long j, const double **zr)
{
  const int slot = (int)(j & (LTI_RING - 1));
  if (P->tag[slot] != j) {
    double *z = P->cz[slot], *u = P->cu[slot];
    if (P->grid) {
      double dz[RIDE_MAX_STATIONS];
      ride_road_grid_inputs(P->grid, j, z, dz);
      P->road_evals++;
      for (int i = 0; i < P->n; i++)
        u[i] = P->m->kw * z[i] + P->m->cw * dz[i];
    } else {
      road_u(P, (double)j * P->h, u, z, NULL);
    }
    P->tag[slot] = j;
  }
  if (zr)
    *zr = P->cz[slot];
  return P->cu[slot];
}

/* unaligned 2- and 4-wide vectors of doubles (GCC/Clang vector extensions: the plain loops
 * were not vectorised at -O2) */
typedef double lti_v2 __attribute__((vector_size(16), aligned(8), may_alias));
typedef double lti_v4 __attribute__((vector_size(32), aligned(8), may_alias));

#define LTI_CLONES RIDE_AVX_CLONES /* ride_impl.h */

static void kink_step(struct lti_plan *P, int i, double ta, const double *kk, int nkk, double *y);

/* Starts stepping at grid index j0: the fast path's kink bounds from there. */
static void plan_start(struct lti_plan *P, long j0)
{
  const double t0 = (double)j0 * P->h, eps = 1e-9 * P->h;
  for (int i = 0; i < P->n; i++) {
    P->lo[i] = t0; /* a stand-in: the slow path sees the true kinks before t0 */
    P->hi[i] = next_kink(P, i, t0, eps);
  }
}

/* y[r] = sum_p a[p] x[p][r] (r < neq, m terms): four rows at a time (then two) in registers,
 * the terms alternating between two partial sums (the chain of dependent adds halved); every
 * row's arithmetic is the same at either vector width, so the AVX clone and the SSE2 default
 * give the same bits. (Accumulating term by term into y in memory, the former form, was bound
 * by the store-to-load latency of y: about 10 cycles per term.) */
LTI_CLONES static void lti_combine(int neq, int m, const double *a, const double *const *x,
                                   double *y)
{
  int r = 0;
  for (; r + 3 < neq; r += 4) {
    lti_v4 s0 = {0, 0, 0, 0}, s1 = s0;
    int p = 0;
    for (; p + 1 < m; p += 2) {
      s0 += (lti_v4){a[p], a[p], a[p], a[p]} * *(const lti_v4 *)(x[p] + r);
      s1 += (lti_v4){a[p + 1], a[p + 1], a[p + 1], a[p + 1]} * *(const lti_v4 *)(x[p + 1] + r);
    }
    if (p < m)
      s0 += (lti_v4){a[p], a[p], a[p], a[p]} * *(const lti_v4 *)(x[p] + r);
    *(lti_v4 *)(y + r) = s0 + s1;
  }
  for (; r + 1 < neq; r += 2) {
    lti_v2 s0 = {0, 0}, s1 = s0;
    int p = 0;
    for (; p + 1 < m; p += 2) {
      s0 += (lti_v2){a[p], a[p]} * *(const lti_v2 *)(x[p] + r);
      s1 += (lti_v2){a[p + 1], a[p + 1]} * *(const lti_v2 *)(x[p + 1] + r);
    }
    if (p < m)
      s0 += (lti_v2){a[p], a[p]} * *(const lti_v2 *)(x[p] + r);
    *(lti_v2 *)(y + r) = s0 + s1;
  }
}

/* y(t_(j+1)) from y(t_j) (in place): e^(A h) y plus each wheel's stencil terms, combined in
 * one pass (lti_combine; exact zeros skipped), then the kink steps' contributions. */
static void plan_step(struct lti_plan *P, long j, double *y)
{
  const int neq = P->neq, n = P->n, S = P->S, oc = -(S / 2 - 1);
  const double h = P->h, eps = 1e-9 * h, tj = (double)j * h;
  double yn[2 * RIDE_MAX_DOF] = {0};
  double ca[2 * RIDE_MAX_DOF + RIDE_MAX_STATIONS * LTI_MAX_S];
  const double *cx[2 * RIDE_MAX_DOF + RIDE_MAX_STATIONS * LTI_MAX_S];
  int m = 0, kinked[RIDE_MAX_STATIONS], nkinked = 0;
  double kks[RIDE_MAX_STATIONS][LTI_MAX_S + 1];
  int nkks[RIDE_MAX_STATIONS];
  for (int c = 0; c < neq; c++)
    if (y[c] != 0.0) {
      ca[m] = y[c];
      cx[m++] = P->PhiT + (size_t)c * neq;
    }
  for (int i = 0; i < n; i++) {
    while (P->hi[i] < tj + 0.5 * h) { /* passed a kink */
      P->lo[i] = P->hi[i];
      P->hi[i] = next_kink(P, i, P->hi[i], eps);
    }
    int o = 1; /* 1: no stencil */
    if ((double)(j + oc) * h > P->lo[i] + eps && (double)(j + oc + S - 1) * h < P->hi[i] - eps) {
      o = oc; /* the fast path: centred, no kink near */
    } else {
      kinks_drop(P, i, tj - (double)S * h);
    }
    double kk[LTI_MAX_S + 1];
    int nkk = 0;
    if (o == 1) {
      nkk = kinks_in(P, i, tj, tj + h, eps, kk, LTI_MAX_S);
      if (nkk == 0) {
        /* the kinks nearest before and after the step bound the stencil */
        double before[LTI_MAX_S + 1], after[LTI_MAX_S + 1];
        int nb = kinks_in(P, i, tj - (double)(S - 1) * h, tj - eps * 2.0, eps, before, LTI_MAX_S);
        int na = kinks_in(P, i, tj + h + eps * 2.0, tj + (double)S * h, eps, after, LTI_MAX_S);
        double lo = -1e300, hi = 1e300; /* the latest kink before, the earliest after */
        for (int q = 0; q < nb && q < LTI_MAX_S; q++)
          lo = before[q] > lo ? before[q] : lo;
        for (int q = 0; q < na && q < LTI_MAX_S; q++)
          hi = after[q] < hi ? after[q] : hi;
        if (nb > LTI_MAX_S || na > LTI_MAX_S)
          lo = 1e300; /* more kinks than kept: no stencil */
        /* nodes t_(j+o) > lo + eps and t_(j+o+S-1) < hi - eps; prefer the centred oc */
        for (int oo = 2 - S; oo <= 0; oo++) {
          double t0 = (double)(j + oo) * h, t1 = (double)(j + oo + S - 1) * h;
          if (t0 > lo + eps && t1 < hi - eps && t0 >= -eps && (o == 1 || abs(oo - oc) < abs(o - oc)))
            o = oo;
        }
      }
    }
    if (o <= 0) {
      for (int q = 0; q < S; q++) {
        const double uq = cache_u(P, j + o + q, NULL)[i];
        if (uq != 0.0) {
          ca[m] = uq;
          cx[m++] = G_AT(P, o, i, q);
        }
      }
    } else {
      nkks[nkinked] = nkk > LTI_MAX_S ? LTI_MAX_S : nkk;
      memcpy(kks[nkinked], kk, sizeof(double) * (size_t)nkks[nkinked]);
      kinked[nkinked++] = i;
    }
  }
  lti_combine(neq, m, ca, cx, yn);
  for (int q = 0; q < nkinked; q++)
    kink_step(P, kinked[q], tj, kks[q], nkks[q], yn);
  memcpy(y, yn, sizeof(double) * (size_t)neq);
}

static void plan_free(struct lti_plan *P)
{
  if (P) {
    free(P->G);
    free(P->Gc);
    ride_road_grid_free(P->grid);
  }
  free(P);
}

/* u_i = kw zr_i + cw dzr_i at time t for every wheel (zr, dzr may be NULL). */
static void road_u(struct lti_plan *P, double t, double *u, double *zr, double *dzr)
{
  double z[RIDE_MAX_STATIONS] = {0}, dz[RIDE_MAX_STATIONS] = {0};
  if (P->m->road) {
    ride_road_inputs(P->m->road, P->m->l, P->n, t, z, dz);
    P->road_evals++;
  }
  for (int i = 0; i < P->n; i++) {
    u[i] = P->m->kw * z[i] + P->m->cw * dz[i];
    if (zr)
      zr[i] = z[i];
    if (dzr)
      dzr[i] = dz[i];
  }
}

/* Adds wheel i's input contribution over the step [ta, ta + h] to y, when the step touches a
 * kink (or no stencil fits): pieces between the kinks inside, S Chebyshev nodes each. */
static void kink_step(struct lti_plan *P, int i, double ta, const double *kk, int nkk, double *y)
{
  const int neq = P->neq, S = P->S;
  const double h = P->h, eps = 1e-9 * h;
  double cuts[LTI_MAX_S + 2];
  int nc = 0;
  cuts[nc++] = ta;
  for (int q = 0; q < nkk; q++)
    if (kk[q] > ta + eps && kk[q] < ta + h - eps && nc < LTI_MAX_S + 1)
      cuts[nc++] = kk[q];
  cuts[nc++] = ta + h;
  for (int a = 2; a + 1 < nc; a++) /* sort the inner cuts */
    for (int b = a; b > 1 && cuts[b] < cuts[b - 1]; b--) {
      double t = cuts[b];
      cuts[b] = cuts[b - 1];
      cuts[b - 1] = t;
    }
  /* coincident cuts (a profile point at x = 0 and the road start) leave a zero piece */
  double acc[2 * RIDE_MAX_DOF] = {0}, tmp[2 * RIDE_MAX_DOF];
  double w[LTI_MAX_S * 2 * RIDE_MAX_DOF], Ph[4 * RIDE_MAX_DOF * RIDE_MAX_DOF];
  for (int p = 0; p + 1 < nc; p++) {
    const double a = cuts[p], sig = cuts[p + 1] - a;
    if (!(sig > eps))
      continue;
    const double *wp;
    if (nc == 2) {
      wp = GC_AT(P, i, 0); /* the whole step: precomputed */
    } else {
      double R[2 * RIDE_MAX_DOF * LTI_MAX_S];
      piece_R(P, sig, i, Ph, R);
      weights_from_R(P, R, P->cheb, w);
      wp = w;
      /* acc = e^(A sig) acc */
      for (int r = 0; r < neq; r++) {
        double s = 0.0;
        for (int c = 0; c < neq; c++)
          s += Ph[r * neq + c] * acc[c];
        tmp[r] = s;
      }
      memcpy(acc, tmp, sizeof(double) * (size_t)neq);
    }
    for (int j = 0; j < S; j++) {
      double u[RIDE_MAX_STATIONS];
      road_u(P, a + sig * P->cheb[j], u, NULL, NULL);
      const double *wj = wp + (size_t)j * neq;
      for (int r = 0; r < neq; r++)
        acc[r] += wj[r] * u[i];
    }
  }
  for (int r = 0; r < neq; r++)
    y[r] += acc[r];
}

int ride_lti_applicable(const struct ride_model *m, const struct sim_control *ctl)
{
  if (ctl && ctl->integrator == SIM_INTEGRATOR_CVODE)
    return 0;
  return m->type == RIDE_SUSP_TORSION_BAR && !m->unilateral && m->neq <= 2 * RIDE_MAX_DOF;
}

static double now_monotonic(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int ride_lti_integrate(const struct ride_model *m, double rate, size_t nsamples, size_t k_first,
                       const struct sim_control *ctl, ride_sample_fn sample, void *ud,
                       struct sim_solver_stats *st, struct sim_err *err)
{
  memset(st, 0, sizeof *st);
  double rtol, ascale;
  if (sim_tolerances(ctl, RIDE_RTOL_LINEAR, &rtol, &ascale, err))
    return -1;
  struct lti_plan *P = calloc(1, sizeof *P), *Pc = NULL;
  struct ride_model *m0 = malloc(sizeof *m0);
  int ret = -1;
  long steps = 0;
  if (!P || !m0) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto done;
  }
  int rc = plan_init(P, m, rate, rtol, (double)(nsamples - 1) / rate);
  if (rc) {
    if (rc == -2)
      sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    ret = rc == -2 ? -1 : 1; /* 1: not applicable (the caller integrates with CVODE) */
    goto done;
  }
  st->rtol = rtol;
  st->atol_scale = ascale;
  st->method = "exact";
  /* the model without the road: its RHS gives the outputs at zero road input, to which the
   * road's (known) part is added */
  *m0 = *m;
  m0->road = NULL;
  const int n = P->n, nd = m->ndof, msub = P->msub;
  double y[2 * RIDE_MAX_DOF], ydot[2 * RIDE_MAX_DOF];
  ride_model_initial(m, y);
  /* A start-up phase without output (k_first > 0: the frequency response's settling) runs on
   * a coarser grid of c output intervals per step, c as large as the same error bound allows
   * with S = LTI_MAX_S (the plan of rate/c then needs no substeps), and the output grid takes over at
   * a multiple of c at least 8 intervals before k_first. */
  long j_fine0 = 0;
  double t_last_progress = -1.0;
  if (k_first > 16) {
    int cauchy;
    const double W = road_rate(P->road, &cauchy);
    double pm = 0.0;
    for (int o = 2 - LTI_MAX_S; o <= 0; o++) {
      double b = stencil_bound(LTI_MAX_S, o);
      pm = b > pm ? b : pm;
    }
    for (int q = 2; q <= LTI_MAX_S && !cauchy; q++)
      pm /= q;
    double hmax = W > 0.0 ? pow(rtol / pm, 1.0 / LTI_MAX_S) / W : 1e300;
    double cd = floor(hmax * rate);
    long c = cd > (double)(k_first / 4) ? (long)(k_first / 4) : (long)cd;
    if (c >= 2) {
      Pc = calloc(1, sizeof *Pc);
      if (!Pc) {
        sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
        goto done;
      }
      rc = plan_init(Pc, m, rate / (double)c, rtol, (double)(nsamples - 1) / rate);
      if (rc == 0 && Pc->msub == 1) {
        const long kc = (long)(k_first - 8) / c; /* coarse steps */
        plan_start(Pc, 0);
        for (long j = 0; j < kc; j++) {
          if (ctl && (j & 63) == 0) {
            if (ctl->cancel && atomic_load(ctl->cancel)) {
              sim_err_set(err, SIM_E_CANCELLED, "", "run cancelled at t = %g s", (double)j * Pc->h);
              goto done;
            }
            if (ctl->deadline > 0.0 && now_monotonic() > ctl->deadline) {
              sim_err_set(err, SIM_E_TIMEOUT, "", "run passed its deadline at t = %g s",
                          (double)j * Pc->h);
              goto done;
            }
          }
          if (ctl && ctl->progress && nsamples > 1) {
            double fr = (double)(j * c) / (double)(nsamples - 1);
            if (fr - t_last_progress >= 0.01) {
              ctl->progress(ctl->progress_ud, fr);
              t_last_progress = fr;
            }
          }
          plan_step(Pc, j, y);
          steps++;
        }
        j_fine0 = kc * c * msub;
      } else if (rc == -2) {
        sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
        goto done;
      }
    }
  }
  const long nsteps = (long)(nsamples - 1) * msub;
  plan_start(P, j_fine0);
  for (long j = j_fine0; j <= nsteps; j++) {
    const double tj = (double)j * P->h;
    if (j % msub == 0) {
      const size_t k = (size_t)(j / msub);
      if (k >= k_first) {
        /* outputs at t_k: the road-free model plus the road's part */
        const double *zr, *u = cache_u(P, j, &zr);
        struct ride_rhs_out o;
        (void)ride_model_rhs(m0, tj, y, ydot, &o); /* linear: cannot fail */
        for (int i = 0; i < n; i++) {
          ydot[nd + 2 + i] += u[i] / m->mw;
          o.T[i] += u[i];
          o.track_raw[i] += u[i];
          o.track[i] += u[i];
          o.zr[i] = zr[i];
        }
        if (sample(ud, k, tj, y, ydot, &o)) {
          sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
          goto done;
        }
      }
      if (ctl && (k & 63) == 0) {
        if (ctl->cancel && atomic_load(ctl->cancel)) {
          sim_err_set(err, SIM_E_CANCELLED, "", "run cancelled at t = %g s", tj);
          goto done;
        }
        if (ctl->deadline > 0.0 && now_monotonic() > ctl->deadline) {
          sim_err_set(err, SIM_E_TIMEOUT, "", "run passed its deadline at t = %g s", tj);
          goto done;
        }
        if (ctl->progress && nsamples > 1) {
          double fr = (double)k / (double)(nsamples - 1);
          if (fr - t_last_progress >= 0.01) {
            ctl->progress(ctl->progress_ud, fr);
            t_last_progress = fr;
          }
        }
      }
    }
    if (j == nsteps)
      break;
    plan_step(P, j, y);
    steps++;
  }
  if (ctl && ctl->progress && nsamples > 1 && t_last_progress < 1.0)
    ctl->progress(ctl->progress_ud, 1.0);
  ret = 0;
done:
  st->steps = steps;
  st->rhs_evaluations = (P ? P->road_evals : 0) + (Pc ? Pc->road_evals : 0);
  st->jacobian_evaluations = 1;
  plan_free(P);
  plan_free(Pc);
  free(m0);
  return ret;
}
