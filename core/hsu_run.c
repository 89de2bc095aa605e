/*
 * hsu_run.c - stand-alone runs of the unit under a prescribed rod motion (MODEL 1.6, 3):
 * CVODE BDF with a dense direct solver and the analytic Jacobian of hsu_model.c, root finding
 * on the three volumes (stroke_exceeded), invalid_pressure when a chamber's state leaves the
 * domain (with entrained air the mass form cannot reach p <= 0: G(p) -> -inf as p -> 0), output at the sample times, the metrics of MODEL 1.7 and the sweep of 1.8.
 *
 * Integrated variables: the unit's mass form (hsu_unit_rhs_mass: x, dx/dt and the chambers'
 * oil masses m1, m2 over the charge density), whose total m1 + m2 BDF keeps to rounding: the
 * mass conservation of MODEL 1.2's fix holds to ~1e-12 mm of floating-piston travel instead of
 * the pressure tolerance times V/beta per step (0.02 mm over 8 cycles at rtol 1e-4 in the
 * pressure form). The error weights carry the pressure tolerances over to the masses
 * (dm = m/beta_eff*dp), so the step control is that of the pressure form.
 *
 * Rod motions:
 *   sine:     z = A sin(w t), zd = A w cos(w t), zdd = -A w^2 sin(w t), w = 2 pi f
 *   samples:  the natural cubic spline through (t_i, z_i) and its first two derivatives
 * Force written to the series: F = p2*Ap - p1*(Ap - Ar) - p_amb*Ar + Cv*zd + mp*zdd.
 *
 * Output: CVODE runs in CV_ONE_STEP mode with its stop time set to the next output time, so
 * every output value is the end point of an accepted step (the solver's own solution there,
 * never an interpolation), and the cancel flag and the deadline are looked at after every
 * internal step. Solution statistics are the solver's counters.
 *
 * stroke_exceeded: the roots are put at a volume of HSU_VOL_EPS times the chamber's charge
 * volume (not at exactly zero) so that an accepted step can land between the root and the
 * region where the right-hand side is undefined, and a volume guard (a stop time at half the
 * predicted time to empty, once that is within 4 steps) makes the steps shrink towards the
 * root, so that the RHS is not evaluated at a volume <= 0 (it would refuse it with a
 * recoverable error). The reported time is the root's time moved to the zero of the volume
 * with the volume's rate of change there (first order: the root lies HSU_VOL_EPS*V/|dV/dt|
 * before the zero, 1e-7 s for the paper's unit, and the extrapolation's error is of the
 * order of that squared times the volume's curvature).
 *
 * Reentrant: all state lives in struct run on the caller's stack and in the CVODE objects of
 * the run's own SUNContext.
 */
#include "hsu_cvode.h"
#include "hsu_internal.h"

#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <time.h>

/* thermal gas temperature: 1e-6 K, far below the rtol part (1e-6 of ~300 K = 3e-4 K), so
 * that the relative tolerance governs T as it does the pressures (100x tighter with the
 * other absolute tolerances, MODEL 5) */
#define HSU_ATOL_T 1e-6         /* K */

static const double two_pi = 6.283185307179586476925286766559;

/* ---- prescribed rod motion */

struct motion {
  int type;                   /* enum hsu_excitation_type */
  double A, w;                /* sine: m, rad/s */
  const struct hsu_spline *sp; /* samples */
};

static void motion_eval(const struct motion *m, double t, double *z, double *zd, double *zdd)
{
  if (m->type == HSU_EXC_SINE) {
    double s = sin(m->w * t), c = cos(m->w * t);
    *z = m->A * s;
    *zd = m->A * m->w * c;
    if (zdd)
      *zdd = -m->A * m->w * m->w * s;
  } else {
    hsu_spline_eval(m->sp, t, z, zd, zdd);
  }
}

/* ---- the run's user data */

struct run {
  const struct hsu_params *p;
  struct motion mo;
  int why;         /* last domain verdict of the RHS (enum hsu_domain) */
  double why_t;    /* its time, s */
  double vmin[3];  /* root thresholds, m^3 */
  int nroots;      /* 3 volumes */
  int neq;         /* unit states: 4, or 5 with the thermal gas (hsu_unit_nstate) */
  double rtol, atol[HSU_MAX_NSTATE]; /* relative; absolute m, m/s, Pa, Pa (pressure terms), K */
  void *mem;       /* the CVODE memory (the error weights ask it for the time) */
  int sun_code;    /* last SUNDIALS error code routed to the handler */
  char sun_msg[150];
};

static int cv_rhs(sunrealtype t, N_Vector y, N_Vector yd, void *ud)
{
  struct run *r = ud;
  double z, zd;
  motion_eval(&r->mo, t, &z, &zd, NULL);
  int why;
  if (hsu_model_eval_mass(r->p, z, zd, N_VGetArrayPointer(y), N_VGetArrayPointer(yd), NULL, NULL,
                          &why)) {
    r->why = why;
    r->why_t = t;
    return 1; /* recoverable: CVODE retries with a shorter step */
  }
  return 0;
}

static int cv_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void *ud, N_Vector t1,
                  N_Vector t2, N_Vector t3)
{
  struct run *r = ud;
  double z, zd, J[HSU_MAX_NSTATE][HSU_MAX_NSTATE];
  const double *yv = N_VGetArrayPointer(y);
  motion_eval(&r->mo, t, &z, &zd, NULL);
  if (hsu_model_jac_mass(r->p, z, zd, yv, J))
    return 1;
  for (int i = 0; i < r->neq; i++)
    for (int j = 0; j < r->neq; j++) {
      if (!isfinite(J[i][j]))
        return 1;
      SM_ELEMENT_D(Jm, i, j) = J[i][j];
    }
  return 0;
}

static int cv_root(sunrealtype t, N_Vector y, sunrealtype *g, void *ud)
{
  struct run *r = ud;
  const double *yv = N_VGetArrayPointer(y);
  double z, zd, vol[3];
  motion_eval(&r->mo, t, &z, &zd, NULL);
  hsu_unit_volumes(r->p, z, yv, vol);
  for (int i = 0; i < 3; i++)
    g[i] = vol[i] - r->vmin[i];
  return 0;
}

/* Error weights. x, dx/dt: 1/(rtol*|y| + atol). Masses: the tolerance the pressure would have,
 * rtol*|p| + atol_p, carried over by dm = m/be*dp, so that the step control is that of the
 * pressure form. Outside the domain (an accepted step may end there; the root stops the run)
 * the weights fall back on be = beta, p = 0. */
static int cv_ewt(N_Vector y, N_Vector ewt, void *ud)
{
  struct run *r = ud;
  const double *ym = N_VGetArrayPointer(y);
  double *w = N_VGetArrayPointer(ewt);
  double yp[4], z, zd, t = 0.0;
  if (CVodeGetCurrentTime(r->mem, &t) != CV_SUCCESS)
    return -1;
  motion_eval(&r->mo, t, &z, &zd, NULL);
  int bad = hsu_unit_from_mass(r->p, z, ym, yp);
  for (int i = 0; i < 2; i++)
    w[i] = 1.0 / (r->rtol * fabs(ym[i]) + r->atol[i]);
  for (int i = 2; i < 4; i++) {
    double be = r->p->bulk_modulus, pr = 0.0;
    if (!bad) {
      hsu_oil(r->p, yp[i], &be, NULL, NULL);
      pr = yp[i];
    }
    double tol = fabs(ym[i]) / be * (r->rtol * fabs(pr) + r->atol[i]);
    w[i] = (tol > 0.0 && isfinite(tol)) ? 1.0 / tol : 1.0 / (r->atol[i] * 1e-20);
  }
  if (r->neq == 5) /* thermal gas temperature, K */
    w[4] = 1.0 / (r->rtol * fabs(ym[4]) + r->atol[4]);
  return 0;
}

static void cv_errh(int code, const char *module, const char *function, char *msg, void *ud)
{
  struct run *r = ud;
  if (code == CV_WARNING && r->sun_code < 0)
    return; /* keep the error, not a later warning */
  r->sun_code = code;
  snprintf(r->sun_msg, sizeof r->sun_msg, "%s: %s", function ? function : "?", msg ? msg : "");
}

static double mono_now(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static const char *const chamber_name[3] = {"upper", "lower", "gas"};

/* ---- results */

void hsu_result_free(struct hsu_result *r)
{
  if (!r)
    return;
  free(r->series.t);
  free(r->series.z);
  free(r->series.velocity);
  free(r->series.force);
  free(r->series.p1);
  free(r->series.p2);
  free(r->series.pg);
  free(r->series.x);
  free(r->series.gas_temperature);
  memset(r, 0, sizeof *r);
}

static int series_alloc(struct hsu_series *s, size_t n, int thermal)
{
  memset(s, 0, sizeof *s);
  s->t = malloc(n * sizeof(double));
  s->z = malloc(n * sizeof(double));
  s->velocity = malloc(n * sizeof(double));
  s->force = malloc(n * sizeof(double));
  s->p1 = malloc(n * sizeof(double));
  s->p2 = malloc(n * sizeof(double));
  s->pg = malloc(n * sizeof(double));
  s->x = malloc(n * sizeof(double));
  s->gas_temperature = thermal ? malloc(n * sizeof(double)) : NULL;
  s->n = n;
  return (s->t && s->z && s->velocity && s->force && s->p1 && s->p2 && s->pg && s->x &&
          (!thermal || s->gas_temperature))
             ? 0
             : -1;
}

/* ---- metrics (MODEL 1.7 with the windows of section 3) */

void hsu_metrics(const struct hsu_series *s, double amp, double omega, int spc, int with_cycles,
                 double vel_scale, struct hsu_summary *out)
{
  memset(out, 0, sizeof *out);
  size_t a = s->analysed_first, b = s->analysed_last;
  double thr = 1e-12 * vel_scale;
  double fmax = -INFINITY, fmin = INFINITY, pmin = INFINITY;
  for (size_t k = a; k <= b; k++) {
    if (s->velocity[k] > thr && s->force[k] > fmax)
      fmax = s->force[k];
    if (s->velocity[k] < -thr && s->force[k] < fmin)
      fmin = s->force[k];
    if (s->p1[k] < pmin)
      pmin = s->p1[k];
    if (s->p2[k] < pmin)
      pmin = s->p2[k];
  }
  out->has_compression_branch = isfinite(fmax);
  out->has_rebound_branch = isfinite(fmin);
  out->compression_force_max = out->has_compression_branch ? fmax : 0.0;
  out->rebound_force_min = out->has_rebound_branch ? fmin : 0.0;
  out->min_pressure = pmin;
  /* mid-stroke crossings: the last of each direction in the analysed samples (MODEL 3),
   * defined for any record, with or without a frequency */
  for (size_t j = a; j < b; j++) {
    double z0 = s->z[j], z1 = s->z[j + 1];
    if ((z0 < 0.0 && 0.0 <= z1) || (z0 > 0.0 && 0.0 >= z1)) {
      double fr = (0.0 - z0) / (z1 - z0);
      double F = s->force[j] + fr * (s->force[j + 1] - s->force[j]);
      if (z0 < 0.0) {
        out->mid_stroke_force_compression = F;
        out->has_mid_compression = 1;
      } else {
        out->mid_stroke_force_rebound = F;
        out->has_mid_rebound = 1;
      }
    }
  }
  if (out->has_mid_compression && out->has_mid_rebound) {
    out->spring_force_mid = 0.5 * (out->mid_stroke_force_compression +
                                   out->mid_stroke_force_rebound);
    out->damping_force_mid = 0.5 * (out->mid_stroke_force_compression -
                                    out->mid_stroke_force_rebound);
  }
  if (!with_cycles)
    return; /* the per-cycle metrics need whole cycles */
  out->has_cycle_metrics = 1;
  size_t c0 = b - (size_t)spc; /* the last whole cycle: samples c0..b */
  double E = 0.0;
  size_t imax = c0, imin = c0;
  for (size_t k = c0; k < b; k++)
    E += 0.5 * (s->force[k] + s->force[k + 1]) * (s->z[k + 1] - s->z[k]);
  for (size_t k = c0; k <= b; k++) {
    if (s->z[k] > s->z[imax])
      imax = k;
    if (s->z[k] < s->z[imin])
      imin = k;
  }
  out->dissipated_energy_per_cycle = E;
  out->equivalent_damping = E / (M_PI * omega * amp * amp);
  out->equivalent_stiffness = (s->force[imax] - s->force[imin]) / (2.0 * amp);
}

/* Validity diagnostics (MODEL 6.1) over the analysed output samples. f: the frequency of the
 * cycle metrics (Hz), 0 for a record without one. Mean dissipated power: E*f with cycles,
 * else the trapezoid of F dz over the analysed samples divided by their time span. */
static void hsu_run_diag(const struct hsu_params *p, const struct hsu_series *s, double f,
                         struct hsu_summary *out)
{
  struct hsu_diag *d = &out->diag;
  hsu_diag_reset(d);
  for (size_t k = s->analysed_first; k <= s->analysed_last; k++) {
    double y[4] = {s->x[k], 0.0, s->p1[k], s->p2[k]};
    hsu_diag_add(p, s->t[k], y, d);
  }
  if (out->has_cycle_metrics && f > 0.0) {
    d->mean_dissipated_power = out->dissipated_energy_per_cycle * f;
  } else {
    double E = 0.0, span = s->t[s->analysed_last] - s->t[s->analysed_first];
    for (size_t k = s->analysed_first; k < s->analysed_last; k++)
      E += 0.5 * (s->force[k] + s->force[k + 1]) * (s->z[k + 1] - s->z[k]);
    d->mean_dissipated_power = span > 0.0 ? E / span : 0.0;
  }
  out->n_warnings = hsu_diag_warnings(p, d, out->warnings);
  /* MODEL 6.3: the gas's p-V loop over the last cycle, -(sum of pg dVg) with dVg = -Af dx */
  if (p->gas_model == HSU_GAS_THERMAL && out->has_cycle_metrics && f > 0.0) {
    size_t spc = (size_t)llround((s->t[s->analysed_last] - s->t[s->analysed_first]) * f);
    spc = spc ? (s->analysed_last - s->analysed_first) / spc : 0;
    double W = 0.0;
    for (size_t k = s->analysed_last - spc; k < s->analysed_last; k++)
      W += 0.5 * (s->pg[k] + s->pg[k + 1]) * p->floating_piston_area * (s->x[k + 1] - s->x[k]);
    out->gas_hysteresis_energy = W;
    out->has_gas_hysteresis = 1;
  }
}

/* ---- input checks */

static int check_excitation(const struct hsu_excitation *e, int spc, struct hsu_err *err)
{
  if (!e)
    return hsu_err_set(err, HSU_E_INVALID, "/excitation", "excitation missing");
  if (e->type == HSU_EXC_SINE) {
    if (!isfinite(e->amplitude) || !(e->amplitude > 0.0))
      return hsu_err_set(err, HSU_E_INVALID, "/excitation/amplitude",
                         "amplitude = %g m must be a finite number > 0", e->amplitude);
    if (!isfinite(e->frequency) || !(e->frequency > 0.0))
      return hsu_err_set(err, HSU_E_INVALID, "/excitation/frequency",
                         "frequency = %g Hz must be a finite number > 0", e->frequency);
  } else if (e->type == HSU_EXC_SAMPLES) {
    if (!isfinite(e->frequency) || e->frequency < 0.0)
      return hsu_err_set(err, HSU_E_INVALID, "/excitation/frequency",
                         "frequency = %g Hz must be a finite number >= 0 (0: none)",
                         e->frequency);
    if (!e->t || !e->z)
      return hsu_err_set(err, HSU_E_INVALID, "/excitation/t", "samples t[] and z[] missing");
    if (e->n < 4)
      return hsu_err_set(err, HSU_E_INVALID, "/excitation/t",
                         "a samples excitation needs at least 4 samples, got %zu", e->n);
    if (e->n > HSU_MAX_SAMPLES)
      return hsu_err_set(err, HSU_E_LIMIT, "/excitation/t",
                         "at most %d samples, got %zu", HSU_MAX_SAMPLES, e->n);
    for (size_t i = 0; i < e->n; i++) {
      char ptr[64];
      if (!isfinite(e->t[i]) || (i > 0 && !(e->t[i] > e->t[i - 1]))) {
        snprintf(ptr, sizeof ptr, "/excitation/t/%zu", i);
        return hsu_err_set(err, HSU_E_INVALID, ptr,
                           "t[%zu] = %g s must be finite and greater than the previous time", i,
                           e->t[i]);
      }
      if (!isfinite(e->z[i])) {
        snprintf(ptr, sizeof ptr, "/excitation/z/%zu", i);
        return hsu_err_set(err, HSU_E_INVALID, ptr, "z[%zu] must be a finite number (m)", i);
      }
    }
  } else {
    return hsu_err_set(err, HSU_E_INVALID, "/excitation/type",
                       "excitation type %d is neither sine nor samples", e->type);
  }
  int periodic = (e->type == HSU_EXC_SINE || e->frequency > 0.0);
  if (periodic) {
    if (spc < 8 || spc > HSU_MAX_SAMPLES)
      return hsu_err_set(err, HSU_E_INVALID, "/samples_per_cycle",
                         "samples_per_cycle = %d must be in [8, %d]", spc, HSU_MAX_SAMPLES);
    if (e->type == HSU_EXC_SINE && e->cycles < 1)
      return hsu_err_set(err, HSU_E_INVALID, "/excitation/cycles", "cycles = %d must be >= 1",
                         e->cycles);
    if (e->settle_cycles < 0)
      return hsu_err_set(err, HSU_E_INVALID, "/excitation/settle_cycles",
                         "settle_cycles = %d must be >= 0", e->settle_cycles);
  }
  return 0;
}

/* ---- the run */

int hsu_run(const struct hsu_params *p, const struct hsu_excitation *exc, int samples_per_cycle,
            const struct hsu_control *ctl, struct hsu_result *out, struct hsu_err *err)
{
  SUNContext sctx = NULL;
  N_Vector y = NULL;
  SUNMatrix A = NULL;
  SUNLinearSolver LS = NULL;
  void *mem = NULL;
  struct hsu_spline sp = {0};
  struct hsu_result res;
  int rc = -1, flag;
  struct run r;
  struct hsu_err lerr;
  if (!err)
    err = &lerr; /* the caller may pass NULL; err->time etc. are written below */
  memset(&res, 0, sizeof res);
  memset(&r, 0, sizeof r);
  if (!out)
    return hsu_err_set(err, HSU_E_INTERNAL, NULL, "hsu_run: no result");
  memset(out, 0, sizeof *out);
  if (hsu_params_check(p, err)) {
    hsu_err_prefix(err, "/unit");
    return -1;
  }
  if (check_excitation(exc, samples_per_cycle, err))
    return -1;

  /* ---- the motion and the output times */
  int spc = samples_per_cycle;
  int periodic = (exc->type == HSU_EXC_SINE || exc->frequency > 0.0);
  int cycles = exc->cycles, settle = exc->settle_cycles;
  double t0 = 0.0, f = exc->frequency;
  size_t nout;
  r.p = p;
  r.mo.type = exc->type;
  if (exc->type == HSU_EXC_SINE) {
    r.mo.A = exc->amplitude;
    r.mo.w = two_pi * f;
  } else {
    if (hsu_spline_init(&sp, exc->t, exc->z, exc->n, err)) {
      hsu_err_prefix(err, "/excitation");
      goto cleanup;
    }
    r.mo.sp = &sp;
    t0 = exc->t[0];
    if (periodic) {
      double span = exc->t[exc->n - 1] - t0;
      /* whole cycles the record holds; 1e-9 forgives a record that ends a rounding early */
      double whole = floor(span * f * (1.0 + 1e-9));
      if (cycles <= 0) {
        if (whole > (double)HSU_MAX_SAMPLES)
          whole = (double)HSU_MAX_SAMPLES;
        cycles = (int)whole;
      }
      if (cycles < 1 || (double)cycles > whole) {
        hsu_err_set(err, HSU_E_INVALID, "/excitation/cycles",
                    "the record (%g s) holds %g whole cycles at %g Hz; %d requested (>= 1)",
                    span, whole, f, cycles);
        goto cleanup;
      }
    }
  }
  if (periodic) {
    if (settle >= cycles) {
      hsu_err_set(err, HSU_E_INVALID, "/excitation/settle_cycles",
                  "settle_cycles = %d must be < cycles = %d", settle, cycles);
      goto cleanup;
    }
    if ((double)cycles * spc + 1.0 > (double)HSU_MAX_SAMPLES) {
      hsu_err_set(err, HSU_E_LIMIT,
                  exc->type == HSU_EXC_SINE ? "/excitation/cycles" : "/samples_per_cycle",
                  "cycles*samples_per_cycle + 1 = %.0f output samples exceeds the limit %d",
                  (double)cycles * spc + 1.0, HSU_MAX_SAMPLES);
      goto cleanup;
    }
    nout = (size_t)cycles * (size_t)spc + 1;
  } else {
    nout = exc->n;
  }

  if (series_alloc(&res.series, nout, p->gas_model == HSU_GAS_THERMAL)) {
    hsu_err_set(err, HSU_E_NOMEM, NULL, "out of memory for %zu output samples", nout);
    goto cleanup;
  }
  struct hsu_series *S = &res.series;
  for (size_t k = 0; k < nout; k++)
    S->t[k] = periodic ? t0 + (double)k / (f * spc) : exc->t[k];
  if (periodic) {
    S->analysed_first = (size_t)settle * (size_t)spc;
    S->analysed_last = nout - 1;
  } else {
    S->analysed_first = 0;
    S->analysed_last = nout - 1;
  }

  /* ---- initial state (MODEL 1.3) and its domain */
  double y0[HSU_MAX_NSTATE], z0, zd0, zdd0, vol0[3];
  motion_eval(&r.mo, t0, &z0, &zd0, &zdd0);
  hsu_unit_initial_state(p, z0, y0); /* thermal gas: T0, pg = P0 V0/Vg(x0) */
  r.neq = hsu_unit_nstate(p);
  hsu_unit_volumes(p, z0, y0, vol0);
  {
    static const char *const vname[3] = {"/unit/upper_chamber_volume",
                                         "/unit/lower_chamber_volume", "/unit/gas_volume"};
    static const char *const vform[3] = {"V2 - Ap*z0 + Af*x0", "V1 + (Ap - Ar)*z0",
                                         "V0 - Af*x0"};
    for (int i = 0; i < 3; i++)
      if (!(vol0[i] > 0.0)) {
        hsu_err_set(err, HSU_E_INVALID, vname[i],
                    "the %s volume %s = %g m^3 must be > 0 at the initial rod position z0 = %g m",
                    chamber_name[i], vform[i], vol0[i], z0);
        goto cleanup;
      }
    r.vmin[0] = HSU_VOL_EPS * p->upper_chamber_volume;
    r.vmin[1] = HSU_VOL_EPS * p->lower_chamber_volume;
    r.vmin[2] = HSU_VOL_EPS * p->gas_volume;
    for (int i = 0; i < 3; i++)
      if (!(vol0[i] > r.vmin[i])) {
        hsu_err_set(err, HSU_E_STROKE, NULL, "the %s volume is empty at the start (%g m^3)",
                    chamber_name[i], vol0[i]);
        err->time = t0;
        snprintf(err->chamber, sizeof err->chamber, "%s", chamber_name[i]);
        goto cleanup;
      }
  }
  r.nroots = 3;

  /* ---- CVODE */
  double rtol, ascale;
  if (hsu_tolerances(ctl, HSU_DEFAULT_RTOL, &rtol, &ascale, err))
    goto cleanup;
  res.solver.rtol = rtol;
  res.solver.atol_scale = ascale;
  if (SUNContext_Create(NULL, &sctx) != 0 || !sctx) {
    hsu_err_set(err, HSU_E_NOMEM, NULL, "SUNContext_Create failed");
    goto cleanup;
  }
  y = N_VNew_Serial(r.neq, sctx);
  if (!y) {
    hsu_err_set(err, HSU_E_NOMEM, NULL, "N_VNew_Serial failed");
    goto cleanup;
  }
  {
    hsu_unit_to_mass(p, z0, y0, N_VGetArrayPointer(y));
    r.rtol = rtol;
    r.atol[0] = HSU_ATOL_X * ascale;
    r.atol[1] = HSU_ATOL_V * ascale;
    r.atol[2] = HSU_ATOL_P * ascale;
    r.atol[3] = HSU_ATOL_P * ascale;
    if (r.neq == 5) {
      N_VGetArrayPointer(y)[4] = y0[4];
      r.atol[4] = HSU_ATOL_T * ascale;
    }
  }
  mem = CVodeCreate(CV_BDF, sctx);
  if (!mem) {
    hsu_err_set(err, HSU_E_NOMEM, NULL, "CVodeCreate failed");
    goto cleanup;
  }
#define CVCHECK(call)                                                                       \
  do {                                                                                     \
    flag = (call);                                                                         \
    if (flag < 0) {                                                                        \
      hsu_err_set(err, HSU_E_INTERNAL, NULL, "%s failed (%d): %s", #call, flag, r.sun_msg); \
      goto cleanup;                                                                        \
    }                                                                                      \
  } while (0)
  CVCHECK(CVodeSetErrHandlerFn(mem, cv_errh, &r));
  CVCHECK(CVodeInit(mem, cv_rhs, t0, y));
  CVCHECK(CVodeSetUserData(mem, &r));
  r.mem = mem;
  CVCHECK(CVodeWFtolerances(mem, cv_ewt));
  A = SUNDenseMatrix(r.neq, r.neq, sctx);
  if (!A) {
    hsu_err_set(err, HSU_E_NOMEM, NULL, "SUNDenseMatrix failed");
    goto cleanup;
  }
  LS = SUNLinSol_Dense(y, A, sctx);
  if (!LS) {
    hsu_err_set(err, HSU_E_NOMEM, NULL, "SUNLinSol_Dense failed");
    goto cleanup;
  }
  CVCHECK(CVodeSetLinearSolver(mem, LS, A));
  CVCHECK(CVodeSetJacFn(mem, cv_jac));
  CVCHECK(CVodeRootInit(mem, r.nroots, cv_root));
  {
    int dir[3] = {-1, -1, -1}; /* only a volume that falls */
    CVCHECK(CVodeSetRootDirection(mem, dir));
  }
  CVCHECK(CVodeSetNoInactiveRootWarn(mem));
  CVCHECK(CVodeSetMaxNumSteps(mem, HSU_MAX_STEPS_PER_OUTPUT));
  /* BDF order <= 2 (A-stable): the floating piston on the upper chamber's oil is a lightly
   * damped oscillator (about 1.7 kHz, damping ratio ~3e-4 from ff with the paper's unit),
   * eigenvalues next to the imaginary axis, where BDF3-5 are unstable. On the paper's matrix
   * with the default tolerances order 2 takes 171k steps, order 3 or 5 with stability-limit
   * detection 749k and 729k (measured with bench_core_hsu). */
  CVCHECK(CVodeSetMaxOrd(mem, 2));

  /* ---- record one output sample */
#define RECORD(k, tt, yv)                                                                   \
  do {                                                                                     \
    double zz, zzd, zzdd, yd_[HSU_MAX_NSTATE], F_, ypr_[HSU_MAX_NSTATE];                   \
    int why_;                                                                              \
    motion_eval(&r.mo, (tt), &zz, &zzd, &zzdd);                                            \
    if (hsu_model_eval_mass(p, zz, zzd, (yv), yd_, &F_, ypr_, &why_)) {                    \
      r.why = why_;                                                                        \
      r.why_t = (tt);                                                                      \
      goto domain_fail;                                                                    \
    }                                                                                      \
    S->t[k] = (tt);                                                                        \
    S->z[k] = zz;                                                                          \
    S->velocity[k] = zzd;                                                                  \
    S->force[k] = F_ + p->piston_mass * zzdd;                                              \
    S->p1[k] = ypr_[2];                                                                    \
    S->p2[k] = ypr_[3];                                                                    \
    S->pg[k] = hsu_gas_pressure_state(p, ypr_);                                            \
    if (S->gas_temperature)                                                                \
      S->gas_temperature[k] = ypr_[4];                                                     \
    S->x[k] = ypr_[0];                                                                     \
  } while (0)

  {
    double ym0[HSU_MAX_NSTATE];
    hsu_unit_to_mass(p, z0, y0, ym0);
    if (r.neq == 5)
      ym0[4] = y0[4];
    RECORD(0, t0, ym0);
  }
  double last_prog = 0.0;
  if (ctl && ctl->progress)
    ctl->progress(ctl->progress_ud, 0.0);
  double tcur = t0;
  long nsteps_out = 0;
  int guarded = 0; /* a volume guard's stop time is set instead of tout */
  for (size_t k = 1; k < nout; k++) {
    double tout = S->t[k];
    CVCHECK(CVodeSetStopTime(mem, tout));
    guarded = 0;
    nsteps_out = 0;
    for (;;) {
      flag = CVode(mem, tout, y, &tcur, CV_ONE_STEP);
      if (flag < 0)
        goto solver_fail;
      nsteps_out++;
      if (flag == CV_ROOT_RETURN) {
        int found[3] = {0};
        CVCHECK(CVodeGetRootInfo(mem, found));
        const double *yv = N_VGetArrayPointer(y);
        double zr, zdr;
        motion_eval(&r.mo, tcur, &zr, &zdr, NULL);
        for (int i = 0; i < 3; i++)
          if (found[i]) {
            double vol[3], rate[3];
            hsu_unit_volumes(p, zr, yv, vol);
            rate[0] = -p->piston_area * zdr + p->floating_piston_area * yv[1];
            rate[1] = (p->piston_area - p->rod_area) * zdr;
            rate[2] = -p->floating_piston_area * yv[1];
            double tz = tcur;
            if (rate[i] < 0.0 && vol[i] > 0.0)
              tz = tcur + vol[i] / -rate[i];
            hsu_err_set(err, HSU_E_STROKE, NULL,
                        "stroke exceeded: the %s volume ran out at t = %.9g s (z = %.6g m)",
                        chamber_name[i], tz, zr);
            err->time = tz;
            snprintf(err->chamber, sizeof err->chamber, "%s", chamber_name[i]);
            goto cleanup;
          }
      }
      if (ctl && ctl->cancel && atomic_load(ctl->cancel)) {
        hsu_err_set(err, HSU_E_CANCELLED, NULL, "run cancelled at t = %g s", tcur);
        err->time = tcur;
        goto cleanup;
      }
      if (ctl && ctl->deadline > 0.0 && mono_now() > ctl->deadline) {
        hsu_err_set(err, HSU_E_TIMEOUT, NULL, "run passed its deadline at t = %g s", tcur);
        err->time = tcur;
        goto cleanup;
      }
      if (flag == CV_TSTOP_RETURN && tcur >= tout)
        break;
      /* Volume guard: a volume heading for zero within a few steps gets a stop time at half
       * its linearly predicted time of reaching zero, so that the steps shrink geometrically
       * towards the empty chamber, the root (at HSU_VOL_EPS of the charge volume) is found on
       * an accepted step and the RHS is not asked for a state with a volume <= 0. */
      {
        const double *yv = N_VGetArrayPointer(y);
        double zg, zdg, vol[3], rate[3], hnext = 0.0;
        motion_eval(&r.mo, tcur, &zg, &zdg, NULL);
        hsu_unit_volumes(p, zg, yv, vol);
        rate[0] = -p->piston_area * zdg + p->floating_piston_area * yv[1];
        rate[1] = (p->piston_area - p->rod_area) * zdg;
        rate[2] = -p->floating_piston_area * yv[1];
        CVCHECK(CVodeGetCurrentStep(mem, &hnext));
        double tguard = INFINITY;
        for (int i = 0; i < 3; i++)
          if (rate[i] < 0.0 && vol[i] > 0.0) {
            double dt = vol[i] / -rate[i];
            if (dt < 4.0 * fabs(hnext) && tcur + 0.5 * dt < tguard)
              tguard = tcur + 0.5 * dt;
          }
        if (tguard < tout) {
          CVCHECK(CVodeSetStopTime(mem, tguard));
          guarded = 1;
        } else if (guarded) {
          CVCHECK(CVodeSetStopTime(mem, tout));
          guarded = 0;
        }
      }
      if (nsteps_out > HSU_MAX_STEPS_PER_OUTPUT) {
        hsu_err_set(err, HSU_E_SOLVER, NULL,
                    "solver failure: more than %d steps between two output samples at t = %g s "
                    "(a fast lightly damped mode, or a nearly singular state)",
                    HSU_MAX_STEPS_PER_OUTPUT, tcur);
        err->time = tcur;
        goto cleanup;
      }
    }
    RECORD(k, tout, N_VGetArrayPointer(y));
    if (ctl && ctl->progress) {
      double fr = (double)k / (double)(nout - 1);
      if (fr - last_prog >= 0.01 || k + 1 == nout) {
        ctl->progress(ctl->progress_ud, fr);
        last_prog = fr;
      }
    }
  }

  /* ---- metrics and statistics */
  {
    double amp, omega = two_pi * f, vscale = 0.0;
    if (exc->type == HSU_EXC_SINE) {
      amp = exc->amplitude;
      vscale = amp * omega;
    } else {
      double zmin = INFINITY, zmax = -INFINITY;
      for (size_t k = S->analysed_first; k <= S->analysed_last; k++) {
        if (S->z[k] < zmin)
          zmin = S->z[k];
        if (S->z[k] > zmax)
          zmax = S->z[k];
        if (fabs(S->velocity[k]) > vscale)
          vscale = fabs(S->velocity[k]);
      }
      amp = 0.5 * (zmax - zmin);
      if (periodic && !(amp > 0.0)) {
        hsu_err_set(err, HSU_E_INVALID, "/excitation/z",
                    "the analysed samples do not move the rod (z constant)");
        goto cleanup;
      }
    }
    hsu_metrics(S, amp, omega, spc, periodic, vscale, &res.summary);
    hsu_run_diag(p, S, periodic ? f : 0.0, &res.summary);
  }
  CVCHECK(hsu_cvode_add_stats(mem, &res.solver)); /* the counters are zero until here */
  if (ctl && ctl->progress && last_prog < 1.0)
    ctl->progress(ctl->progress_ud, 1.0);
  *out = res;
  memset(&res, 0, sizeof res);
  rc = 0;
  goto cleanup;

solver_fail:
  /* A failure after the RHS refused states: name the domain it left. */
  if (r.why == HSU_DOM_UPPER || r.why == HSU_DOM_LOWER || r.why == HSU_DOM_GAS) {
    int i = r.why - HSU_DOM_UPPER;
    hsu_err_set(err, HSU_E_STROKE, NULL,
                "stroke exceeded: the %s volume ran out near t = %.9g s (solver: %s)",
                chamber_name[i], tcur, r.sun_msg);
    err->time = tcur;
    snprintf(err->chamber, sizeof err->chamber, "%s", chamber_name[i]);
  } else if (r.why == HSU_DOM_PRESSURE) {
    hsu_err_set(err, HSU_E_PRESSURE, NULL,
                "invalid pressure: a chamber pressure reached 0 near t = %.9g s", tcur);
    err->time = tcur;
  } else {
    hsu_err_set(err, HSU_E_SOLVER, NULL, "solver failure at t = %.9g s: CVODE %d: %s", tcur,
                flag, r.sun_msg);
    err->time = tcur;
  }
  goto cleanup;

domain_fail:
  if (r.why == HSU_DOM_PRESSURE) {
    hsu_err_set(err, HSU_E_PRESSURE, NULL,
                "invalid pressure: a chamber pressure reached 0 at t = %.9g s", r.why_t);
  } else if (r.why == HSU_DOM_NONFINITE) {
    hsu_err_set(err, HSU_E_SOLVER, NULL, "solver failure: non-finite state at t = %.9g s",
                r.why_t);
  } else {
    int i = r.why - HSU_DOM_UPPER;
    hsu_err_set(err, HSU_E_STROKE, NULL, "stroke exceeded: the %s volume ran out at t = %.9g s",
                chamber_name[i], r.why_t);
    snprintf(err->chamber, sizeof err->chamber, "%s", chamber_name[i]);
  }
  err->time = r.why_t;

cleanup:
#undef CVCHECK
#undef RECORD
  /* reverse order of creation; the two int returns of the destructors report only a NULL
   * argument (excluded here): nothing to recover from in cleanup */
  if (mem)
    CVodeFree(&mem);
  if (LS)
    (void)SUNLinSolFree(LS);
  if (A)
    SUNMatDestroy(A);
  if (y)
    N_VDestroy(y);
  if (sctx)
    (void)SUNContext_Free(&sctx);
  hsu_spline_free(&sp);
  hsu_result_free(&res);
  return rc;
}

/* ---- sweep (MODEL 1.8) */

struct sweep_prog {
  const struct hsu_control *ctl;
  double base, weight; /* fraction of the whole sweep before this case, and the case's share */
};

static void sweep_progress(void *ud, double fr)
{
  struct sweep_prog *sp = ud;
  sp->ctl->progress(sp->ctl->progress_ud, sp->base + sp->weight * fr);
}

int hsu_sweep(const struct hsu_params *p, const double *amplitudes, size_t na,
              const double *frequencies, size_t nf, int cycles, int settle_cycles,
              int samples_per_cycle, const struct hsu_control *ctl,
              struct hsu_sweep_case *cases, struct hsu_err *err)
{
  if (!cases)
    return hsu_err_set(err, HSU_E_INTERNAL, NULL, "hsu_sweep: no cases array");
  if (hsu_params_check(p, err)) {
    hsu_err_prefix(err, "/unit");
    return -1;
  }
  if (!amplitudes || na < 1)
    return hsu_err_set(err, HSU_E_INVALID, "/amplitudes", "at least one amplitude is needed");
  if (!frequencies || nf < 1)
    return hsu_err_set(err, HSU_E_INVALID, "/frequencies", "at least one frequency is needed");
  if (na > HSU_MAX_SWEEP_CASES || nf > HSU_MAX_SWEEP_CASES || na * nf > HSU_MAX_SWEEP_CASES)
    return hsu_err_set(err, HSU_E_LIMIT, na > nf ? "/amplitudes" : "/frequencies",
                       "a sweep has at most %d cases, got %zu x %zu", HSU_MAX_SWEEP_CASES, na,
                       nf);
  for (size_t i = 0; i < na; i++)
    if (!isfinite(amplitudes[i]) || !(amplitudes[i] > 0.0)) {
      char ptr[48];
      snprintf(ptr, sizeof ptr, "/amplitudes/%zu", i);
      return hsu_err_set(err, HSU_E_INVALID, ptr, "amplitude %g m must be finite and > 0",
                         amplitudes[i]);
    }
  for (size_t j = 0; j < nf; j++)
    if (!isfinite(frequencies[j]) || !(frequencies[j] > 0.0)) {
      char ptr[48];
      snprintf(ptr, sizeof ptr, "/frequencies/%zu", j);
      return hsu_err_set(err, HSU_E_INVALID, ptr, "frequency %g Hz must be finite and > 0",
                         frequencies[j]);
    }
  /* the excitation template is checked once, with the first case, so that a bad cycles or
   * samples_per_cycle is the sweep's error (named without /excitation), not every case's */
  {
    struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = amplitudes[0],
                               .frequency = frequencies[0], .cycles = cycles,
                               .settle_cycles = settle_cycles};
    if (check_excitation(&e, samples_per_cycle, err)) {
      if (err && strncmp(err->field, "/excitation", 11) == 0)
        memmove(err->field, err->field + 11, strlen(err->field + 11) + 1);
      return -1;
    }
    if (settle_cycles >= cycles)
      return hsu_err_set(err, HSU_E_INVALID, "/settle_cycles",
                         "settle_cycles = %d must be < cycles = %d", settle_cycles, cycles);
    if ((double)cycles * samples_per_cycle + 1.0 > (double)HSU_MAX_SAMPLES)
      return hsu_err_set(err, HSU_E_LIMIT, "/cycles",
                         "cycles*samples_per_cycle + 1 = %.0f output samples exceeds the limit %d",
                         (double)cycles * samples_per_cycle + 1.0, HSU_MAX_SAMPLES);
  }
  size_t nc = na * nf;
  memset(cases, 0, nc * sizeof *cases);
  struct sweep_prog sp = {ctl, 0.0, 1.0 / (double)nc};
  struct hsu_control cc;
  if (ctl)
    cc = *ctl;
  else
    memset(&cc, 0, sizeof cc);
  if (ctl && ctl->progress) {
    cc.progress = sweep_progress;
    cc.progress_ud = &sp;
  }
  for (size_t i = 0; i < na; i++)
    for (size_t j = 0; j < nf; j++) {
      size_t c = i * nf + j;
      struct hsu_sweep_case *k = &cases[c];
      k->amplitude = amplitudes[i];
      k->frequency = frequencies[j];
      sp.base = (double)c / (double)nc;
      struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = amplitudes[i],
                                 .frequency = frequencies[j], .cycles = cycles,
                                 .settle_cycles = settle_cycles};
      k->status = hsu_run(p, &e, samples_per_cycle, &cc, &k->result, &k->err);
      if (k->status != 0 &&
          (k->err.code == HSU_E_CANCELLED || k->err.code == HSU_E_TIMEOUT)) {
        if (err)
          *err = k->err;
        for (size_t m = 0; m <= c; m++)
          hsu_result_free(&cases[m].result);
        return -1;
      }
    }
  return 0;
}
