/*
 * ride_road.c - road inputs (MODEL 2.4, 3).
 *
 * Wheel i is at x_i(t) = v*t + (l_i - l_1) (station 1 leads); zr(x) = 0 for x < 0.
 *   sine       zr = A sin(2 pi x/lambda)
 *   sine_time  zr_i = A sin(2 pi f (t - tau_i)) for t >= tau_i, tau_i = (l_1 - l_i)/v
 *              (in_phase: tau_i = 0)
 *   bump       zr = h/2 (1 - cos(2 pi (x - x0)/L)) for x0 <= x <= x0 + L
 *   iso8608    zr = w(x) sum_k a_k cos(2 pi n_k x + phi_k),  a_k = sqrt(2 Gd(n_k) dn),
 *              n_k = n_min + (k - 1/2) dn, dn = (n_max - n_min)/N, Gd(n) = gd0 (n/0.1)^-2,
 *              phi_k = 2 pi (u_k >> 11) 2^-53 with u_k the k-th splitmix64 output (k 1-based),
 *              w(x) = (1 - cos(pi x/fade_in))/2 for x < fade_in, 1 beyond
 *   profile    linear interpolation of (x_j, z_j), zero outside [x_0, x_{n-1}]
 *   flat       zr = 0
 *   half_round zr = sqrt((h + R)^2 - d^2) - R for |d| <= c = sqrt(2 R h + h^2), d = x - x0 - h
 *              (ride_limit.h: a wheel of radius R over a half cylinder of radius h)
 * Road velocities dzr/dt = v dzr/dx are analytic (needed by the track damping cw).
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

struct ride_road_eval {
  struct ride_road r;  /* copy; profile arrays borrowed */
  int nh;              /* iso8608 harmonics */
  double *amp;         /* a_k, m (the block of the seven arrays) */
  double *wn;          /* 2 pi n_k, rad/m */
  double *ph;          /* phi_k, rad */
  double *Ar, *Ai;     /* a_k e^{i phi_k}, m */
  double *Br, *Bi;     /* i w_k a_k e^{i phi_k}, m/m */
  double w1, dw;       /* w_1 = 2 pi n_1 and the spacing 2 pi dn, rad/m */
  /* ride_road_eval_bind: the wheels' phasor shifts for ride_road_inputs (NULL: unbound) */
  struct road_phasors *bound;
  double bpos[RIDE_MAX_STATIONS]; /* the positions bound, m */
  /* ride_road_table_use: the unwindowed sum and its slope on a fine grid, made as the wheels
   * reach it (allocated with bound; its grid only while on) */
  struct road_table *tab;
};

struct road_table;

struct road_phasors;
static void phasors_free(struct road_phasors *p);
static struct road_table *road_table_new(void);
static void road_table_free(struct road_table *t);

const struct ride_road *ride_road_params(const struct ride_road_eval *e)
{
  return &e->r;
}

uint64_t ride_splitmix64(uint64_t *state)
{
  uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

int ride_iso8608_gd0(char road_class, double *gd0)
{
  char c = road_class;
  if (c >= 'a' && c <= 'h')
    c = (char)(c - 'a' + 'A');
  if (c < 'A' || c > 'H')
    return -1;
  *gd0 = 16e-6 * pow(4.0, c - 'A');
  return 0;
}

void ride_road_defaults(struct ride_road *r, int type)
{
  memset(r, 0, sizeof *r);
  r->type = type;
  r->seed = 0;
  r->harmonics = 200;
  r->n_min = 0.011;
  r->n_max = 2.83;
  r->fade_in = 5.0;
  r->x0 = 0.0;
  r->in_phase = 0;
}

static int bad(struct sim_err *err, const char *field, const char *limit, double x)
{
  return sim_err_set(err, SIM_E_INVALID, field, "%s must be %s (got %g)", field + 1, limit, x);
}

#define POS(f, x) \
  if (!isfinite(x) || (x) <= 0.0) \
  return bad(err, f, "finite and > 0", x)
#define NONNEG(f, x) \
  if (!isfinite(x) || (x) < 0.0) \
  return bad(err, f, "finite and >= 0", x)

int ride_road_check(const struct ride_road *r, struct sim_err *err)
{
  if (!r)
    return sim_err_set(err, SIM_E_INVALID, "", "no road");
  switch (r->type) {
  case RIDE_ROAD_SINE:
    POS("/speed", r->speed);
    POS("/amplitude", r->amplitude);
    POS("/wavelength", r->wavelength);
    break;
  case RIDE_ROAD_SINE_TIME:
    if (r->in_phase) {
      NONNEG("/speed", r->speed);
    } else {
      POS("/speed", r->speed);
    }
    POS("/amplitude", r->amplitude);
    POS("/frequency", r->frequency);
    break;
  case RIDE_ROAD_BUMP:
    POS("/speed", r->speed);
    if (!isfinite(r->height) || r->height == 0.0)
      return bad(err, "/height", "finite and nonzero", r->height);
    POS("/length", r->length);
    NONNEG("/x0", r->x0);
    break;
  case RIDE_ROAD_ISO8608:
    POS("/speed", r->speed);
    POS("/gd0", r->gd0);
    if (r->harmonics < 1 || r->harmonics > RIDE_MAX_HARMONICS)
      return sim_err_set(err, SIM_E_INVALID, "/harmonics", "harmonics must be 1..%d (got %d)",
                         RIDE_MAX_HARMONICS, r->harmonics);
    POS("/n_min", r->n_min);
    if (!isfinite(r->n_max) || !(r->n_max > r->n_min))
      return sim_err_set(err, SIM_E_INVALID, "/n_max", "n_max must be finite and > n_min = %g (got %g)",
                         r->n_min, r->n_max);
    NONNEG("/fade_in", r->fade_in);
    break;
  case RIDE_ROAD_PROFILE:
    POS("/speed", r->speed);
    if (r->n < 2 || r->n > RIDE_MAX_PROFILE_POINTS)
      return sim_err_set(err, SIM_E_INVALID, "/x", "a profile needs 2 to %d points (got %zu)",
                         RIDE_MAX_PROFILE_POINTS, r->n);
    if (!r->x || !r->z)
      return sim_err_set(err, SIM_E_INVALID, r->x ? "/z" : "/x", "profile arrays missing");
    for (size_t j = 0; j < r->n; j++) {
      char f[48];
      if (!isfinite(r->x[j])) {
        snprintf(f, sizeof f, "/x/%zu", j);
        return sim_err_set(err, SIM_E_INVALID, f, "x[%zu] must be finite", j);
      }
      if (!isfinite(r->z[j])) {
        snprintf(f, sizeof f, "/z/%zu", j);
        return sim_err_set(err, SIM_E_INVALID, f, "z[%zu] must be finite", j);
      }
      if (j > 0 && !(r->x[j] > r->x[j - 1])) {
        snprintf(f, sizeof f, "/x/%zu", j);
        return sim_err_set(err, SIM_E_INVALID, f,
                           "profile x must increase strictly: x[%zu] = %g <= x[%zu] = %g", j,
                           r->x[j], j - 1, r->x[j - 1]);
      }
    }
    break;
  case RIDE_ROAD_FLAT:
    NONNEG("/speed", r->speed);
    break;
  case RIDE_ROAD_HALF_ROUND: {
    POS("/speed", r->speed);
    POS("/height", r->height);
    POS("/radius", r->radius);
    NONNEG("/x0", r->x0);
    /* the envelope's front contact must lie on the road (zr = 0 for x < 0 otherwise cuts it) */
    double c = sqrt(2.0 * r->radius * r->height + r->height * r->height);
    if (r->x0 + r->height - c < 0.0)
      return sim_err_set(err, SIM_E_INVALID, "/x0",
                         "x0 must be >= sqrt(2 R h + h^2) - h = %g m for the envelope to start "
                         "on the road (got %g)", c - r->height, r->x0);
  } break;
  default:
    return sim_err_set(err, SIM_E_INVALID, "/type",
                       "road type must be sine, sine_time, bump, iso8608, profile or flat");
  }
  return 0;
}

/* Points *dst[i] at the i-th block of n doubles of mem (i < k; the last may run on). */
static void carve(double *mem, size_t n, double **const dst[], int k)
{
  for (int i = 0; i < k; i++)
    *dst[i] = mem + (size_t)i * n;
}

void ride_road_eval_free(struct ride_road_eval *e)
{
  if (!e)
    return;
  free(e->amp);
  phasors_free(e->bound);
  free(e->bound);
  road_table_free(e->tab);
  free(e);
}

int ride_road_eval_new(const struct ride_road *r, struct ride_road_eval **out,
                       struct sim_err *err)
{
  *out = NULL;
  if (ride_road_check(r, err))
    return -1;
  struct ride_road_eval *e = calloc(1, sizeof *e);
  if (!e)
    return sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
  e->r = *r;
  if (r->type == RIDE_ROAD_ISO8608) {
    size_t N = (size_t)r->harmonics;
    e->nh = r->harmonics;
    if (!(e->amp = malloc(7 * N * sizeof(double)))) {
      ride_road_eval_free(e);
      return sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    }
    carve(e->amp, N, (double **const[]){&e->amp, &e->wn, &e->ph, &e->Ar, &e->Ai, &e->Br, &e->Bi},
          7);
    double dn = (r->n_max - r->n_min) / (double)N;
    uint64_t state = r->seed;
    for (size_t k = 1; k <= N; k++) {
      double nk = r->n_min + ((double)k - 0.5) * dn;
      double gd = r->gd0 * pow(nk / 0.1, -2.0);
      uint64_t u = ride_splitmix64(&state);
      e->amp[k - 1] = sqrt(2.0 * gd * dn);
      e->wn[k - 1] = 2.0 * M_PI * nk;
      e->ph[k - 1] = 2.0 * M_PI * (double)(u >> 11) * 0x1.0p-53;
      double complex A = e->amp[k - 1] * cexp(I * e->ph[k - 1]);
      double complex B = I * e->wn[k - 1] * A;
      e->Ar[k - 1] = creal(A);
      e->Ai[k - 1] = cimag(A);
      e->Br[k - 1] = creal(B);
      e->Bi[k - 1] = cimag(B);
    }
    e->w1 = e->wn[0];
    e->dw = 2.0 * M_PI * dn;
  }
  *out = e;
  return 0;
}

/* iso8608 heights and slopes at n <= RIDE_MAX_STATIONS positions (x >= 0).
 * The harmonics are evenly spaced, w_k = w_1 + (k - 1) dw, so
 *   sum_k A_k e^{i w_k x} = e^{i w_1 x} sum_k A_k rho^(k-1),  rho = e^{i dw x},
 * a polynomial in rho (|rho| = 1) evaluated by Horner's rule: two sine/cosine pairs and 2N
 * complex multiply-adds instead of 2N sines and cosines, the same sum. The positions'
 * Horner chains run interleaved (the loop over harmonics outside), so that the processor
 * overlaps them; each chain's arithmetic is unchanged. Complex arithmetic is written out
 * (C's complex multiply checks for NaN/inf in a library call per product). */
/* z <- z rho + a (complex, written out) */
static inline void horner_step(double *zr, double *zi, double rr, double ri, double ar,
                               double ai)
{
  const double t = *zr * rr - *zi * ri + ar;
  *zi = *zr * ri + *zi * rr + ai;
  *zr = t;
}

static void iso_heights(const struct ride_road_eval *e, const double *x, int n, double *h,
                        double *s)
{
  double pr[RIDE_MAX_STATIONS], pim[RIDE_MAX_STATIONS];
  double qr[RIDE_MAX_STATIONS], qim[RIDE_MAX_STATIONS];
  /* two positions at a time with the chains in local variables (registers) */
  for (int j0 = 0; j0 < n; j0 += 2) {
    const int j1 = j0 + 1 < n ? j0 + 1 : j0; /* an odd count repeats the last position */
    const double rr0 = cos(e->dw * x[j0]), ri0 = sin(e->dw * x[j0]);
    const double rr1 = cos(e->dw * x[j1]), ri1 = sin(e->dw * x[j1]);
    double p0r = 0.0, p0i = 0.0, q0r = 0.0, q0i = 0.0;
    double p1r = 0.0, p1i = 0.0, q1r = 0.0, q1i = 0.0;
    for (int k = e->nh - 1; k >= 0; k--) {
      const double ar = e->Ar[k], ai = e->Ai[k], br = e->Br[k], bi = e->Bi[k];
      horner_step(&p0r, &p0i, rr0, ri0, ar, ai);
      horner_step(&q0r, &q0i, rr0, ri0, br, bi);
      horner_step(&p1r, &p1i, rr1, ri1, ar, ai);
      horner_step(&q1r, &q1i, rr1, ri1, br, bi);
    }
    pr[j0] = p0r;
    pim[j0] = p0i;
    qr[j0] = q0r;
    qim[j0] = q0i;
    pr[j1] = p1r;
    pim[j1] = p1i;
    qr[j1] = q1r;
    qim[j1] = q1i;
  }
  const double F = e->r.fade_in;
  for (int j = 0; j < n; j++) {
    const double er = cos(e->w1 * x[j]), ei = sin(e->w1 * x[j]);
    double S = er * pr[j] - ei * pim[j], dS = er * qr[j] - ei * qim[j];
    if (x[j] < F) {
      double a = M_PI / F;
      double w = 0.5 * (1.0 - cos(a * x[j]));
      double dw = 0.5 * a * sin(a * x[j]);
      h[j] = w * S;
      s[j] = dw * S + w * dS;
    } else {
      h[j] = S;
      s[j] = dS;
    }
  }
}

void ride_road_height(const struct ride_road_eval *e, double x, double *zr, double *dzr_dx)
{
  double h = 0.0, s = 0.0;
  const struct ride_road *r = &e->r;
  if (x >= 0.0) {
    switch (r->type) {
    case RIDE_ROAD_SINE: {
      double w = 2.0 * M_PI / r->wavelength;
      h = r->amplitude * sin(w * x);
      s = r->amplitude * w * cos(w * x);
    } break;
    case RIDE_ROAD_BUMP:
      if (x >= r->x0 && x <= r->x0 + r->length) {
        double w = 2.0 * M_PI / r->length;
        h = 0.5 * r->height * (1.0 - cos(w * (x - r->x0)));
        s = 0.5 * r->height * w * sin(w * (x - r->x0));
      }
      break;
    case RIDE_ROAD_ISO8608:
      iso_heights(e, &x, 1, &h, &s);
      break;
    case RIDE_ROAD_HALF_ROUND: {
      const double hh = r->height, R = r->radius;
      const double c = sqrt(2.0 * R * hh + hh * hh), d = x - r->x0 - hh;
      if (fabs(d) <= c) {
        const double q = sqrt((hh + R) * (hh + R) - d * d); /* >= R > 0 */
        h = q - R;
        s = -d / q;
      }
    } break;
    case RIDE_ROAD_PROFILE: {
      const double *X = r->x, *Z = r->z;
      size_t n = r->n;
      if (x >= X[0] && x <= X[n - 1]) {
        size_t lo = 0, hi = n - 1; /* X[lo] <= x < X[hi] or x == X[n-1] */
        while (hi - lo > 1) {
          size_t mid = lo + (hi - lo) / 2;
          if (X[mid] <= x)
            lo = mid;
          else
            hi = mid;
        }
        s = (Z[hi] - Z[lo]) / (X[hi] - X[lo]);
        h = Z[lo] + s * (x - X[lo]);
      }
    } break;
    default:
      break;
    }
  }
  if (zr)
    *zr = h;
  if (dzr_dx)
    *dzr_dx = s;
}

/* ---- iso8608 (and sine) on a uniform grid: rotating phasors (ride_road_grid_*,
 * ride_road_sample)
 *
 * Along a grid x_j = j dx (the lead position; wheel i at x_j + s_i, s_i = l_i - l_1) harmonic
 * k is the phasor Z_k(j) = A_k e^{i w_k x_j}, A_k = a_k e^{i phi_k}, and
 *   Z_k(j + 1) = Z_k(j) R_k,  R_k = e^{i w_k dx}        (one complex product, no sine)
 *   zr_i = w(x) Re sum_k Z_k C_ik,  C_ik = e^{i w_k s_i}
 *   dzr_i/dx = w'(x) Re sum_k Z_k C_ik - w(x) sum_k w_k Im(Z_k C_ik)
 * so every wheel shares the lead's phasors and costs 4 products per harmonic (the direct
 * Horner form costs 2 complex multiply-adds per harmonic and wheel, plus 4 sines).
 * Round-off: each product adds at most ~3 eps to |Z_k - exact|/a_k; the phasors are set
 * directly (Z_k = A_k e^{i w_k x}, sincos of the rounded argument w_k x, the direct form's own
 * error of eps w_k x) at the first index and again after RIDE_ROAD_GRID_ANCHOR products, so the
 * drift stays below ~3 RIDE_ROAD_GRID_ANCHOR eps sum_k a_k (1e-13 of sum_k a_k at 128;
 * tests/test_core_ride.c checks it against the closed form in long double). The sums run in
 * 4-wide vectors (an AVX clone where the processor has it, two SSE2 halves otherwise: the same
 * operations in the same order, so the same bits either way). The sine road on the grid is the
 * one harmonic A_1 = -i A at w_1 = 2 pi/lambda (A sin(w x) = Re(-i A e^{i w x})). */
#define RIDE_ROAD_GRID_ANCHOR 128

typedef double road_v4 __attribute__((vector_size(32)));

struct road_phasors {
  int nh4;          /* harmonics rounded up to a multiple of 4 (the padding has A_k = 0) */
  int n;            /* wheels */
  double dx;        /* lead advance per grid step, m */
  double *Zr, *Zi;  /* Z_k(j), m */
  double *Rr, *Ri;  /* R_k */
  double *Ar, *Ai;  /* A_k, m (padded) */
  double *wk;       /* w_k, rad/m (padded) */
  double *C;        /* per wheel 4 nh4: Re C, Im C, -w_k Im C, -w_k Re C */
  long j, janchor;  /* grid index of Z (-1: none), of the last direct setting */
  double *mem;
};

static void phasors_free(struct road_phasors *p)
{
  if (p)
    free(p->mem);
}

/* nh harmonics A_k = Ar_k + i Ai_k at w_k (rad/m); wheel shifts s[i] (m); dx per grid step */
static int phasors_init(struct road_phasors *p, int nh, const double *Ar, const double *Ai,
                        const double *wn, const double *s, int n, double dx)
{
  memset(p, 0, sizeof *p);
  const int nh4 = (nh + 3) & ~3;
  p->nh4 = nh4;
  p->n = n;
  p->dx = dx;
  p->j = -1;
  p->mem = calloc((size_t)nh4 * (size_t)(7 + 4 * n), sizeof(double));
  if (!p->mem)
    return -1;
  carve(p->mem, (size_t)nh4,
        (double **const[]){&p->Zr, &p->Zi, &p->Rr, &p->Ri, &p->Ar, &p->Ai, &p->wk, &p->C}, 8);
  for (int k = 0; k < nh; k++) {
    p->Ar[k] = Ar[k];
    p->Ai[k] = Ai[k];
    p->wk[k] = wn[k];
    p->Rr[k] = cos(wn[k] * dx);
    p->Ri[k] = sin(wn[k] * dx);
    for (int i = 0; i < n; i++) {
      double *c = p->C + (size_t)i * 4 * nh4;
      const double cr = cos(wn[k] * s[i]), ci = sin(wn[k] * s[i]);
      c[k] = cr;
      c[nh4 + k] = ci;
      c[2 * nh4 + k] = -wn[k] * ci;
      c[3 * nh4 + k] = -wn[k] * cr;
    }
  }
  return 0;
}

/* Z_k = A_k e^{i w_k x} directly (x: the lead position at grid index j) */
static void phasors_anchor(struct road_phasors *p, long j, double x)
{
  for (int k = 0; k < p->nh4; k++) {
    const double c = cos(p->wk[k] * x), s = sin(p->wk[k] * x);
    p->Zr[k] = p->Ar[k] * c - p->Ai[k] * s;
    p->Zi[k] = p->Ar[k] * s + p->Ai[k] * c;
  }
  p->j = p->janchor = j;
}

#define ROAD_CLONES RIDE_AVX_CLONES /* ride_impl.h */

/* unaligned 4-wide loads and stores (macros: a function passing a 32-byte vector by value
 * would have an ABI that depends on AVX) */
typedef double road_v4u __attribute__((vector_size(32), aligned(8), may_alias));
#define ld4(a) (*(const road_v4u *)(a))
#define st4(a, v) (*(road_v4u *)(a) = (v))
#define hsum4(v) (((v)[0] + (v)[1]) + ((v)[2] + (v)[3]))

/* Z_k *= R_k, steps times */
ROAD_CLONES static void phasors_rotate(struct road_phasors *p, long steps)
{
  for (long q = 0; q < steps; q++)
    for (int k = 0; k < p->nh4; k += 4) {
      const road_v4 zr = ld4(p->Zr + k), zi = ld4(p->Zi + k);
      const road_v4 rr = ld4(p->Rr + k), ri = ld4(p->Ri + k);
      st4(p->Zr + k, zr * rr - zi * ri);
      st4(p->Zi + k, zr * ri + zi * rr);
    }
}

/* S[i] = Re sum_k Z_k C_ik, dS[i] = -sum_k w_k Im(Z_k C_ik), wheels two at a time */
ROAD_CLONES static void phasors_sums(const struct road_phasors *p, double *S, double *dS)
{
  const int nh4 = p->nh4;
  for (int i0 = 0; i0 < p->n; i0 += 2) {
    const int i1 = i0 + 1 < p->n ? i0 + 1 : i0;
    const double *c0 = p->C + (size_t)i0 * 4 * nh4, *c1 = p->C + (size_t)i1 * 4 * nh4;
    road_v4 h0 = {0, 0, 0, 0}, s0 = h0, h1 = h0, s1 = h0;
    for (int k = 0; k < nh4; k += 4) {
      const road_v4 zr = ld4(p->Zr + k), zi = ld4(p->Zi + k);
      h0 += zr * ld4(c0 + k) - zi * ld4(c0 + nh4 + k);
      s0 += zr * ld4(c0 + 2 * nh4 + k) + zi * ld4(c0 + 3 * nh4 + k);
      h1 += zr * ld4(c1 + k) - zi * ld4(c1 + nh4 + k);
      s1 += zr * ld4(c1 + 2 * nh4 + k) + zi * ld4(c1 + 3 * nh4 + k);
    }
    S[i0] = hsum4(h0);
    dS[i0] = hsum4(s0);
    S[i1] = hsum4(h1);
    dS[i1] = hsum4(s1);
  }
}

/* Moves the phasors to grid index j (x: the lead position there): rotation forward while the
 * last direct setting is fewer than RIDE_ROAD_GRID_ANCHOR steps back, else directly. */
static void phasors_at(struct road_phasors *p, long j, double x)
{
  if (j == p->j)
    return;
  if (p->j >= 0 && j > p->j && j - p->janchor <= RIDE_ROAD_GRID_ANCHOR) {
    phasors_rotate(p, j - p->j);
    p->j = j;
  } else {
    phasors_anchor(p, j, x);
  }
}

/* The road start and (iso8608) the fade-in window applied to the sums at x: height and
 * dz/dx. */
static void iso_window(const struct ride_road_eval *e, double x, double S, double dS, double *h,
                       double *s)
{
  const double F = e->r.type == RIDE_ROAD_ISO8608 ? e->r.fade_in : 0.0;
  if (x < 0.0) {
    *h = 0.0;
    *s = 0.0;
  } else if (x < F) {
    double a = M_PI / F;
    double w = 0.5 * (1.0 - cos(a * x));
    double dw = 0.5 * a * sin(a * x);
    *h = w * S;
    *s = dw * S + w * dS;
  } else {
    *h = S;
    *s = dS;
  }
}

/* iso_window at every wheel (lead at xl): heights zr and road velocities dzr_dt (either may
 * be NULL) from the wheels' sums */
static void wheels_window(const struct ride_road_eval *e, const double *positions, int n,
                          double xl, const double *S, const double *dS, double *zr,
                          double *dzr_dt)
{
  for (int i = 0; i < n; i++) {
    double h, s;
    iso_window(e, xl + (positions[i] - positions[0]), S[i], dS[i], &h, &s);
    if (zr)
      zr[i] = h;
    if (dzr_dt)
      dzr_dt[i] = e->r.speed * s;
  }
}

struct ride_road_grid {
  const struct ride_road_eval *e;
  const double *positions;
  int n;
  double dt;           /* s */
  int iso;             /* 1: phasors (iso8608 or sine, n <= RIDE_MAX_STATIONS) */
  struct road_phasors p;
};

struct ride_road_grid *ride_road_grid_new(const struct ride_road_eval *e, const double *positions,
                                          int n, double dt)
{
  struct ride_road_grid *g = calloc(1, sizeof *g);
  if (!g)
    return NULL;
  g->e = e;
  g->positions = positions;
  g->n = n;
  g->dt = dt;
  const int t = e->r.type;
  if ((t == RIDE_ROAD_ISO8608 || t == RIDE_ROAD_SINE) && n >= 1 && n <= RIDE_MAX_STATIONS) {
    double s[RIDE_MAX_STATIONS];
    for (int i = 0; i < n; i++)
      s[i] = positions[i] - positions[0];
    /* sine: A sin(w x) = Re(-i A e^{i w x}), one harmonic */
    const double sr = 0.0, si = -e->r.amplitude, sw = 2.0 * M_PI / e->r.wavelength;
    const int iso = t == RIDE_ROAD_ISO8608;
    if (phasors_init(&g->p, iso ? e->nh : 1, iso ? e->Ar : &sr, iso ? e->Ai : &si,
                     iso ? e->wn : &sw, s, n, e->r.speed * dt)) {
      free(g);
      return NULL;
    }
    g->iso = 1;
  }
  return g;
}

void ride_road_grid_free(struct ride_road_grid *g)
{
  if (!g)
    return;
  phasors_free(&g->p);
  free(g);
}

void ride_road_grid_inputs(struct ride_road_grid *g, long j, double *zr, double *dzr_dt)
{
  const double t = (double)j * g->dt;
  if (!g->iso) {
    ride_road_inputs(g->e, g->positions, g->n, t, zr, dzr_dt);
    return;
  }
  const struct ride_road *r = &g->e->r;
  const double xl = r->speed * t; /* the lead's position, as ride_road_inputs */
  phasors_at(&g->p, j, xl);
  double S[RIDE_MAX_STATIONS], dS[RIDE_MAX_STATIONS];
  phasors_sums(&g->p, S, dS);
  wheels_window(g->e, g->positions, g->n, xl, S, dS, zr, dzr_dt);
}

int ride_road_sample(const struct ride_road_eval *e, double dx, size_t N, double *z)
{
  if (e->r.type != RIDE_ROAD_ISO8608) {
    for (size_t j = 0; j < N; j++)
      ride_road_height(e, dx * (double)j, &z[j], NULL);
    return 0;
  }
  struct road_phasors p;
  const double s0 = 0.0;
  if (phasors_init(&p, e->nh, e->Ar, e->Ai, e->wn, &s0, 1, dx))
    return -1;
  for (size_t j = 0; j < N; j++) {
    const double x = dx * (double)j;
    double S, dS, sl;
    phasors_at(&p, (long)j, x);
    phasors_sums(&p, &S, &dS);
    iso_window(e, x, S, dS, &z[j], &sl);
  }
  phasors_free(&p);
  return 0;
}

/* Sums S[i], dS[i] of the bound wheels i = w[0..n-1] at lead position x (any x, no state):
 * the lead's phasors Z_k = A_k e^{i w_1 x} rho^(k-1), rho = e^{i dw x}, made four lanes at a
 * time (E_(k+4) = E_k rho^4: the same argument rounding as the direct form, plus ~3 eps per
 * product over N/4 products), each wheel's shift C_ik applied as in phasors_sums. */
ROAD_CLONES static void bound_sums(const struct ride_road_eval *e, double x, const int *w, int n,
                                   double *S, double *dS)
{
  const struct road_phasors *p = e->bound;
  const int nh4 = p->nh4;
  const double c1 = cos(e->w1 * x), s1 = sin(e->w1 * x);
  const double rr = cos(e->dw * x), ri = sin(e->dw * x);
  double er[4], ei[4];
  er[0] = c1, ei[0] = s1;
  for (int l = 1; l < 4; l++) {
    er[l] = er[l - 1] * rr - ei[l - 1] * ri;
    ei[l] = er[l - 1] * ri + ei[l - 1] * rr;
  }
  const double r2r = rr * rr - ri * ri, r2i = 2.0 * rr * ri;
  const double r4r = r2r * r2r - r2i * r2i, r4i = 2.0 * r2r * r2i;
  const road_v4 q4r = {r4r, r4r, r4r, r4r}, q4i = {r4i, r4i, r4i, r4i};
  road_v4 Er = ld4(er), Ei = ld4(ei);
  road_v4 h[RIDE_MAX_STATIONS], d[RIDE_MAX_STATIONS];
  for (int i = 0; i < n; i++)
    h[i] = d[i] = (road_v4){0, 0, 0, 0};
  for (int k = 0; k < nh4; k += 4) {
    const road_v4 ar = ld4(p->Ar + k), ai = ld4(p->Ai + k);
    const road_v4 zr = ar * Er - ai * Ei, zi = ar * Ei + ai * Er;
    for (int i = 0; i < n; i++) {
      const double *c = p->C + (size_t)w[i] * 4 * nh4;
      h[i] += zr * ld4(c + k) - zi * ld4(c + nh4 + k);
      d[i] += zr * ld4(c + 2 * nh4 + k) + zi * ld4(c + 3 * nh4 + k);
    }
    const road_v4 t = Er * q4r - Ei * q4i;
    Ei = Er * q4i + Ei * q4r;
    Er = t;
  }
  for (int i = 0; i < n; i++) {
    S[w[i]] = hsum4(h[i]);
    dS[w[i]] = hsum4(d[i]);
  }
}

int ride_road_eval_bind(struct ride_road_eval *e, const double *positions, int n)
{
  if (e->r.type != RIDE_ROAD_ISO8608 || n < 1 || n > RIDE_MAX_STATIONS)
    return 0;
  struct road_phasors *p = malloc(sizeof *p);
  double s[RIDE_MAX_STATIONS];
  for (int i = 0; i < n; i++)
    s[i] = positions[i] - positions[0];
  if (!p || phasors_init(p, e->nh, e->Ar, e->Ai, e->wn, s, n, 0.0)) {
    free(p);
    return -1;
  }
  if (!e->tab && !(e->tab = road_table_new())) {
    phasors_free(p);
    free(p);
    return -1;
  }
  phasors_free(e->bound);
  free(e->bound);
  e->bound = p;
  memcpy(e->bpos, positions, sizeof(double) * (size_t)n);
  return 0;
}

/* ---- the tabulated sum (ride_road_table_use)
 *
 * S(x) = Re sum_k A_k e^{i w_k x} and S'(x) (the iso8608 sum before the fade-in window, a
 * smooth function of x alone) on the grid x_q = q dx, made by the rotating phasors of
 * ride_road_sample (one wheel, no shift); a wheel at x in [x_q, x_q+1) reads it through the
 * 10-point Lagrange interpolant of its central interval (nodes q-4 .. q+5), and the window, the
 * road start and the speed are applied as before. The interpolation error of a harmonic of
 * amplitude a at w is at most
 *   a (w dx)^10 max_{s in [0,1]} prod_{m=-4..5} |s - m| / 10! = 2.40e-4 a (w dx)^10,
 * and dx = RIDE_ROAD_TAB_WDX/w_N (w_N the highest harmonic) makes it 2.40e-4 * 0.09^10 =
 * 8.4e-15 a for the highest and less for every other (the slope's the same with a w), below
 * the phasors' own rounding bound (tests/test_core_ride_road.c checks both against the
 * closed form in long double). Per evaluation ~70 operations a wheel instead of one product
 * per harmonic a wheel: on the hsu vehicle's CVODE runs the road was ~25 % of the
 * instructions with the shared phasors.
 *
 * The grid is made in chunks of RIDE_ROAD_TAB_CHUNK intervals as the wheels reach them, kept
 * in RIDE_ROAD_TAB_SLOTS slots (chunk c in slot c mod SLOTS, so a chunk the wheels have left is
 * overwritten by one ahead): memory and work follow the road driven, not the course. A node
 * costs a rotation and a one-wheel sum, a wheel evaluation by the shared phasors a sum and a
 * share of one rotation, so a chunk costs one to two RIDE_ROAD_TAB_CHUNK evaluations; it is
 * made only after RIDE_ROAD_TAB_CHUNK evaluations inside it went to the phasors (the
 * ski-rental rule: a run with few right-hand sides pays at most about three times the cheaper
 * of the two ways, a run with many only that start per chunk).
 * Until then, and for a wheel outside every slot, that wheel alone is evaluated by the shared
 * phasors; the wheels the table has keep its values. */
#define RIDE_ROAD_TAB_WDX 0.09
#define RIDE_ROAD_TAB_CHUNK 1024 /* intervals: 5.2 m at the default n_max */
#define RIDE_ROAD_TAB_SLOTS 8    /* 41 m of road held: beyond any tracked vehicle's length */
#define RIDE_ROAD_TAB_PTS (RIDE_ROAD_TAB_CHUNK + 10) /* a chunk's nodes: 4 before, 6 after */

/* 1/prod_{p != m} (m - p), m = -4..5: (-1)^(5-m) / ((m + 4)! (5 - m)!) */
static const double lagrange_den[10] = {
    -1.0 / 362880.0, 1.0 / 40320.0, -1.0 / 10080.0, 1.0 / 4320.0, -1.0 / 2880.0,
    1.0 / 2880.0,    -1.0 / 4320.0, 1.0 / 10080.0,  -1.0 / 40320.0, 1.0 / 362880.0};

struct road_table {
  int on;                      /* ride_road_table_use */
  double dx, inv_dx;           /* m, 1/m */
  struct road_phasors p;       /* one wheel, step dx: makes the chunks */
  long tag[RIDE_ROAD_TAB_SLOTS];  /* the chunk a slot holds (-1: none) */
  long pend[RIDE_ROAD_TAB_SLOTS]; /* the chunk whose phasor evaluations are counted */
  long miss[RIDE_ROAD_TAB_SLOTS]; /* ... and their number */
  double *S, *dS;              /* per slot RIDE_ROAD_TAB_PTS nodes, m and m/m */
  struct ride_road_table_stats st;
};

/* The table's memory (the counters stay). */
static void road_table_release(struct road_table *t)
{
  phasors_free(&t->p);
  memset(&t->p, 0, sizeof t->p);
  free(t->S);
  free(t->dS);
  t->S = t->dS = NULL;
  t->on = 0;
}

static struct road_table *road_table_new(void)
{
  return calloc(1, sizeof(struct road_table));
}

static void road_table_free(struct road_table *t)
{
  if (!t)
    return;
  road_table_release(t);
  free(t);
}

int ride_road_table_use(const struct ride_road_eval *e, int on)
{
  struct road_table *t = e->tab;
  if (!t)
    return 0;
  road_table_release(t);
  if (!on)
    return 0;
  const double s0 = 0.0;
  t->dx = RIDE_ROAD_TAB_WDX / e->wn[e->nh - 1];
  t->inv_dx = 1.0 / t->dx;
  const size_t n = (size_t)RIDE_ROAD_TAB_SLOTS * RIDE_ROAD_TAB_PTS;
  t->S = malloc(n * sizeof(double));
  t->dS = malloc(n * sizeof(double));
  if (!t->S || !t->dS || phasors_init(&t->p, e->nh, e->Ar, e->Ai, e->wn, &s0, 1, t->dx)) {
    road_table_release(t);
    return -1;
  }
  for (int k = 0; k < RIDE_ROAD_TAB_SLOTS; k++)
    t->tag[k] = t->pend[k] = -1;
  t->on = 1;
  return 0;
}

void ride_road_table_stats(const struct ride_road_eval *e, struct ride_road_table_stats *st)
{
  static const struct ride_road_table_stats none;
  *st = e->tab ? e->tab->st : none;
}

/* Makes chunk c (nodes q = c CHUNK - 4 .. c CHUNK + CHUNK + 5) in its slot. */
static void table_make(struct road_table *t, long c)
{
  const int k = (int)(c % RIDE_ROAD_TAB_SLOTS);
  double *S = t->S + (size_t)k * RIDE_ROAD_TAB_PTS, *dS = t->dS + (size_t)k * RIDE_ROAD_TAB_PTS;
  const long q0 = c * RIDE_ROAD_TAB_CHUNK - 4;
  for (int j = 0; j < RIDE_ROAD_TAB_PTS; j++) {
    phasors_at(&t->p, q0 + j, t->dx * (double)(q0 + j));
    phasors_sums(&t->p, &S[j], &dS[j]);
  }
  t->tag[k] = c;
  t->st.chunks++;
}

/* S and S' at x >= 0 from the table: 1, or 0 if the chunk of x is not (yet) made */
static int table_sums(struct road_table *t, double x, double *S, double *dS)
{
  const double u = x * t->inv_dx;
  if (!(u < 0x1.0p52))
    return 0;
  const long q = (long)u, c = q / RIDE_ROAD_TAB_CHUNK;
  const int k = (int)(c % RIDE_ROAD_TAB_SLOTS);
  if (t->tag[k] != c) {
    if (t->pend[k] != c) {
      t->pend[k] = c;
      t->miss[k] = 0;
    }
    if (++t->miss[k] < RIDE_ROAD_TAB_CHUNK)
      return 0;
    table_make(t, c);
  }
  const double s = u - (double)q;
  /* L_m(s) = prod_{p != m} (s - p) / prod_{p != m} (m - p): prefix and suffix products */
  double d[10], pre[10], L[10];
  for (int m = 0; m < 10; m++)
    d[m] = s - (double)(m - 4);
  pre[0] = 1.0;
  for (int m = 1; m < 10; m++)
    pre[m] = pre[m - 1] * d[m - 1];
  double suf = 1.0;
  for (int m = 9; m >= 0; m--) {
    L[m] = pre[m] * suf * lagrange_den[m];
    suf *= d[m];
  }
  /* node q - 4 is the chunk's node q - c CHUNK */
  const size_t o = (size_t)k * RIDE_ROAD_TAB_PTS + (size_t)(q - c * RIDE_ROAD_TAB_CHUNK);
  const double *a = t->S + o, *b = t->dS + o;
  double hs = 0.0, ds = 0.0;
  for (int m = 0; m < 10; m++) {
    hs += L[m] * a[m];
    ds += L[m] * b[m];
  }
  *S = hs;
  *dS = ds;
  t->st.reads++;
  return 1;
}

void ride_road_inputs(const struct ride_road_eval *e, const double *positions, int n, double t,
                      double *zr, double *dzr_dt)
{
  const struct ride_road *r = &e->r;
  if (r->type == RIDE_ROAD_ISO8608 && e->bound && n == e->bound->n &&
      memcmp(positions, e->bpos, sizeof(double) * (size_t)n) == 0) {
    const double xl = r->speed * t;
    double S[RIDE_MAX_STATIONS], dS[RIDE_MAX_STATIONS];
    int miss[RIDE_MAX_STATIONS], nm = 0; /* the wheels the table does not have */
    for (int i = 0; i < n; i++) {
      const double x = xl + (positions[i] - positions[0]);
      if (x < 0.0)
        S[i] = dS[i] = 0.0; /* off the road: iso_window gives 0 */
      else if (!e->tab->on || !table_sums(e->tab, x, &S[i], &dS[i]))
        miss[nm++] = i;
    }
    if (nm > 0)
      bound_sums(e, xl, miss, nm, S, dS);
    wheels_window(e, positions, n, xl, S, dS, zr, dzr_dt);
    return;
  }
  if (r->type == RIDE_ROAD_ISO8608 && n <= RIDE_MAX_STATIONS) {
    /* every wheel on the road at once (interleaved Horner chains) */
    double x[RIDE_MAX_STATIONS] = {0}, h[RIDE_MAX_STATIONS], s[RIDE_MAX_STATIONS];
    int idx[RIDE_MAX_STATIONS], m = 0;
    for (int i = 0; i < n; i++) {
      double xi = r->speed * t + (positions[i] - positions[0]);
      if (zr)
        zr[i] = 0.0;
      if (dzr_dt)
        dzr_dt[i] = 0.0;
      if (xi >= 0.0) {
        idx[m] = i;
        x[m++] = xi;
      }
    }
    iso_heights(e, x, m, h, s);
    for (int j = 0; j < m; j++) {
      if (zr)
        zr[idx[j]] = h[j];
      if (dzr_dt)
        dzr_dt[idx[j]] = r->speed * s[j];
    }
    return;
  }
  for (int i = 0; i < n; i++) {
    double h = 0.0, hd = 0.0;
    if (r->type == RIDE_ROAD_SINE_TIME) {
      double tau = r->in_phase ? 0.0 : (positions[0] - positions[i]) / r->speed;
      if (t >= tau) {
        double w = 2.0 * M_PI * r->frequency;
        h = r->amplitude * sin(w * (t - tau));
        hd = r->amplitude * w * cos(w * (t - tau));
      }
    } else if (r->type != RIDE_ROAD_FLAT) {
      double s;
      ride_road_height(e, r->speed * t + (positions[i] - positions[0]), &h, &s);
      hd = r->speed * s;
    }
    if (zr)
      zr[i] = h;
    if (dzr_dt)
      dzr_dt[i] = hd;
  }
}

static int cmp_double(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

int ride_road_breakpoints(const struct ride_road_eval *e, const double *positions, int n,
                          double t_end, double *bp, int max)
{
  const struct ride_road *r = &e->r;
  int nb = 0;
  double xs[2];
  int nx = 0;
  switch (r->type) {
  case RIDE_ROAD_SINE:
  case RIDE_ROAD_ISO8608:
    xs[nx++] = 0.0;
    break;
  case RIDE_ROAD_BUMP:
    xs[nx++] = r->x0;
    xs[nx++] = r->x0 + r->length;
    break;
  case RIDE_ROAD_PROFILE:
    xs[nx++] = r->x[0] > 0.0 ? r->x[0] : 0.0;
    xs[nx++] = r->x[r->n - 1];
    break;
  case RIDE_ROAD_HALF_ROUND: { /* the two contact kinks */
    double c = sqrt(2.0 * r->radius * r->height + r->height * r->height);
    xs[nx++] = r->x0 + r->height - c;
    xs[nx++] = r->x0 + r->height + c;
  } break;
  case RIDE_ROAD_SINE_TIME:
    if (!r->in_phase)
      for (int i = 0; i < n && nb < max; i++) {
        double tau = (positions[0] - positions[i]) / r->speed;
        if (tau > 0.0 && tau < t_end)
          bp[nb++] = tau;
      }
    break;
  default:
    break;
  }
  for (int j = 0; j < nx; j++)
    for (int i = 0; i < n && nb < max; i++) {
      if (r->speed <= 0.0)
        break;
      double t = (xs[j] - (positions[i] - positions[0])) / r->speed;
      if (t > 0.0 && t < t_end)
        bp[nb++] = t;
    }
  qsort(bp, (size_t)nb, sizeof *bp, cmp_double);
  int m = 0;
  for (int j = 0; j < nb; j++)
    if (m == 0 || bp[j] > bp[m - 1] * (1.0 + 1e-12) + 1e-12)
      bp[m++] = bp[j];
  return m;
}
