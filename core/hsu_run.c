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
 * CVODE runs in the core's one session (sim_cvode.h: setup, the Jacobian's finiteness check,
 * cancel, deadline, progress, statistics, the run-time errors); this file keeps the unit's
 * part. Reentrant: all state lives in struct run on the caller's stack and in the session's
 * CVODE objects of the run's own SUNContext.
 */
#include "sim_cvode.h"
#include "hsu_internal.h"

#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sunmatrix/sunmatrix_dense.h>

/* thermal gas temperature: 1e-6 K, far below the rtol part (1e-6 of ~300 K = 3e-4 K), so
 * that the relative tolerance governs T as it does the pressures (100x tighter with the
 * other absolute tolerances, MODEL 5) */
#define HSU_ATOL_T 1e-6         /* K */

static const double two_pi = 6.283185307179586476925286766559;

/* ---- prescribed rod motion */

/* The rod motion and its one-entry cache: struct hsu_motion, hsu_internal.h (shared with the
 * sensitivity driver, hsu_sens.c). */
void hsu_motion_eval(struct hsu_motion *m, double t, double *z, double *zd, double *zdd)
{
  if (!m->cached || t != m->ct) {
    if (m->type == HSU_EXC_SINE) {
      double s = sin(m->w * t), c = cos(m->w * t);
      m->cz = m->A * s;
      m->czd = m->A * m->w * c;
      m->czdd = -m->A * m->w * m->w * s;
    } else {
      hsu_spline_eval(m->sp, t, &m->cz, &m->czd, &m->czdd);
    }
    m->ct = t;
    m->cached = 1;
  }
  *z = m->cz;
  *zd = m->czd;
  if (zdd)
    *zdd = m->czdd;
}

/* The error weights of the mass form's first four states (hsu_internal.h). */
void hsu_mass_weights(const struct hsu_params *p, double z, const double *ym, const double *ypr,
                      double rtol, const double *atol, double *w)
{
  double yp[4];
  int bad = 0;
  if (ypr)
    memcpy(yp, ypr, sizeof yp);
  else
    bad = hsu_unit_from_mass(p, z, ym, yp);
  for (int i = 0; i < 2; i++)
    w[i] = 1.0 / (rtol * fabs(ym[i]) + atol[i]);
  for (int i = 2; i < 4; i++) {
    double be = p->bulk_modulus, pr = 0.0;
    if (!bad) {
      hsu_oil(p, yp[i], &be, NULL, NULL);
      pr = yp[i];
    }
    double tol = fabs(ym[i]) / be * (rtol * fabs(pr) + atol[i]);
    w[i] = (tol > 0.0 && isfinite(tol)) ? 1.0 / tol : 1.0 / (atol[i] * 1e-20);
  }
}

/* ---- the run's user data */

struct run {
  const struct hsu_params *p;
  struct hsu_motion mo;
  int why;         /* last domain verdict of the RHS (enum hsu_domain) */
  double why_t;    /* its time, s */
  double vmin[3];  /* root thresholds, m^3 */
  int nroots;      /* 3 volumes */
  int neq;         /* unit states: 4, or 5 with the thermal gas (hsu_unit_nstate) */
  double rtol, atol[HSU_MAX_NSTATE]; /* relative; absolute m, m/s, Pa, Pa (pressure terms), K */
  void *mem;       /* the CVODE memory (the error weights ask it for the time) */
  double tcur;     /* s, the time CVODE last returned */
  double t0, f;    /* s, start; Hz, the cycle frequency (0: a record without one) */
  int periodic;    /* cycle metrics: a sine, or a record with a frequency */
  int spc;         /* output samples per cycle */
};

static int cv_rhs(sunrealtype t, N_Vector y, N_Vector yd, void *ud)
{
  struct run *r = ud;
  double z, zd;
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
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
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
  if (hsu_model_jac_mass(r->p, z, zd, yv, J))
    return 1;
  for (int i = 0; i < r->neq; i++)
    for (int j = 0; j < r->neq; j++)
      SM_ELEMENT_D(Jm, i, j) = J[i][j]; /* the session refuses non-finite entries */
  return 0;
}

static int cv_root(sunrealtype t, N_Vector y, sunrealtype *g, void *ud)
{
  struct run *r = ud;
  const double *yv = N_VGetArrayPointer(y);
  double z, zd, vol[3];
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
  hsu_unit_volumes(r->p, z, yv, vol);
  for (int i = 0; i < 3; i++)
    g[i] = vol[i] - r->vmin[i];
  return 0;
}

/* Error weights: hsu_mass_weights (hsu_internal.h) at the time CVODE is at; the thermal gas
 * temperature 1/(rtol*|T| + atol_T). */
static int cv_ewt(N_Vector y, N_Vector ewt, void *ud)
{
  struct run *r = ud;
  const double *ym = N_VGetArrayPointer(y);
  double *w = N_VGetArrayPointer(ewt);
  double z, zd, t = 0.0;
  if (CVodeGetCurrentTime(r->mem, &t) != CV_SUCCESS)
    return -1;
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
  hsu_mass_weights(r->p, z, ym, NULL, r->rtol, r->atol, w);
  if (r->neq == 5) /* thermal gas temperature, K */
    w[4] = 1.0 / (r->rtol * fabs(ym[4]) + r->atol[4]);
  return 0;
}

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

static int check_excitation(const struct hsu_excitation *e, int spc, struct sim_err *err)
{
  if (!e)
    return sim_err_set(err, SIM_E_INVALID, "/excitation", "excitation missing");
  if (e->type == HSU_EXC_SINE) {
    if (!isfinite(e->amplitude) || !(e->amplitude > 0.0))
      return sim_err_set(err, SIM_E_INVALID, "/excitation/amplitude",
                         "amplitude = %g m must be a finite number > 0", e->amplitude);
    if (!isfinite(e->frequency) || !(e->frequency > 0.0))
      return sim_err_set(err, SIM_E_INVALID, "/excitation/frequency",
                         "frequency = %g Hz must be a finite number > 0", e->frequency);
  } else if (e->type == HSU_EXC_SAMPLES) {
    if (!isfinite(e->frequency) || e->frequency < 0.0)
      return sim_err_set(err, SIM_E_INVALID, "/excitation/frequency",
                         "frequency = %g Hz must be a finite number >= 0 (0: none)",
                         e->frequency);
    if (!e->t || !e->z)
      return sim_err_set(err, SIM_E_INVALID, "/excitation/t", "samples t[] and z[] missing");
    if (e->n < 4)
      return sim_err_set(err, SIM_E_INVALID, "/excitation/t",
                         "a samples excitation needs at least 4 samples, got %zu", e->n);
    if (e->n > HSU_MAX_SAMPLES)
      return sim_err_set(err, SIM_E_LIMIT, "/excitation/t",
                         "at most %d samples, got %zu", HSU_MAX_SAMPLES, e->n);
    for (size_t i = 0; i < e->n; i++) {
      char ptr[64];
      if (!isfinite(e->t[i]) || (i > 0 && !(e->t[i] > e->t[i - 1]))) {
        snprintf(ptr, sizeof ptr, "/excitation/t/%zu", i);
        return sim_err_set(err, SIM_E_INVALID, ptr,
                           "t[%zu] = %g s must be finite and greater than the previous time", i,
                           e->t[i]);
      }
      if (!isfinite(e->z[i])) {
        snprintf(ptr, sizeof ptr, "/excitation/z/%zu", i);
        return sim_err_set(err, SIM_E_INVALID, ptr, "z[%zu] must be a finite number (m)", i);
      }
    }
  } else {
    return sim_err_set(err, SIM_E_INVALID, "/excitation/type",
                       "excitation type %d is neither sine nor samples", e->type);
  }
  int periodic = (e->type == HSU_EXC_SINE || e->frequency > 0.0);
  if (periodic) {
    if (spc < 8 || spc > HSU_MAX_SAMPLES)
      return sim_err_set(err, SIM_E_INVALID, "/samples_per_cycle",
                         "samples_per_cycle = %d must be in [8, %d]", spc, HSU_MAX_SAMPLES);
    if (e->type == HSU_EXC_SINE && e->cycles < 1)
      return sim_err_set(err, SIM_E_INVALID, "/excitation/cycles", "cycles = %d must be >= 1",
                         e->cycles);
    if (e->settle_cycles < 0)
      return sim_err_set(err, SIM_E_INVALID, "/excitation/settle_cycles",
                         "settle_cycles = %d must be >= 0", e->settle_cycles);
  }
  return 0;
}

/* ---- the run */

/* Rates of change of the three volumes (upper, lower, gas; m^3/s) at rod velocity zd and
 * floating-piston velocity yv[1] (MODEL 1.1). */
static void volume_rates(const struct hsu_params *p, double zd, const double *yv, double rate[3])
{
  rate[0] = -p->piston_area * zd + p->floating_piston_area * yv[1];
  rate[1] = (p->piston_area - p->rod_area) * zd;
  rate[2] = -p->floating_piston_area * yv[1];
}

/* The error of an output state outside the model's domain (verdict why at time t). */
static int domain_error(int why, double t, struct sim_err *err)
{
  if (why == HSU_DOM_PRESSURE)
    return sim_cv_error(err, SIM_E_PRESSURE, t, 0, -1,
                        "invalid pressure: a chamber pressure reached 0 at t = %.9g s", t);
  if (why == HSU_DOM_NONFINITE)
    return sim_cv_error(err, SIM_E_SOLVER, t, 0, -1,
                        "solver failure: non-finite state at t = %.9g s", t);
  int i = why - HSU_DOM_UPPER;
  return sim_cv_error(err, SIM_E_STROKE, t, 0, i,
                      "stroke exceeded: the %s volume ran out at t = %.9g s", sim_cv_chamber[i],
                      t);
}

/* The error of a failed CVode call at time t: after the RHS refused states, the domain it
 * left (r->why); otherwise CVODE's own message. */
static int solver_error(const struct run *r, const struct sim_cv *s, int flag, double t,
                        struct sim_err *err)
{
  if (r->why == HSU_DOM_UPPER || r->why == HSU_DOM_LOWER || r->why == HSU_DOM_GAS) {
    int i = r->why - HSU_DOM_UPPER;
    return sim_cv_error(err, SIM_E_STROKE, t, 0, i,
                        "stroke exceeded: the %s volume ran out near t = %.9g s (solver: %s)",
                        sim_cv_chamber[i], t, sim_cv_message(s));
  }
  if (r->why == HSU_DOM_PRESSURE)
    return sim_cv_error(err, SIM_E_PRESSURE, t, 0, -1,
                        "invalid pressure: a chamber pressure reached 0 near t = %.9g s", t);
  return sim_cv_error(err, SIM_E_SOLVER, t, 0, -1, "solver failure at t = %.9g s: CVODE %d: %s",
                      t, flag, sim_cv_message(s));
}

/* Writes output sample k at time t from the mass-form state ym. Returns 0, or -1 (err) for a
 * state outside the domain. */
static int record(struct run *r, struct hsu_series *S, size_t k, double t,
                  const double *ym, struct sim_err *err)
{
  const struct hsu_params *p = r->p;
  double z, zd, zdd, yd[HSU_MAX_NSTATE], F, ypr[HSU_MAX_NSTATE];
  int why;
  hsu_motion_eval(&r->mo, t, &z, &zd, &zdd);
  if (hsu_model_eval_mass(p, z, zd, ym, yd, &F, ypr, &why))
    return domain_error(why, t, err);
  S->t[k] = t;
  S->z[k] = z;
  S->velocity[k] = zd;
  S->force[k] = F + p->piston_mass * zdd;
  S->p1[k] = ypr[2];
  S->p2[k] = ypr[3];
  S->pg[k] = hsu_gas_pressure_state(p, ypr);
  if (S->gas_temperature)
    S->gas_temperature[k] = ypr[4];
  S->x[k] = ypr[0];
  return 0;
}

/* After a root: the stroke_exceeded error of the volume found, its time moved to the zero of
 * the volume (file header). Returns 0 when no root is flagged, else -1. */
static int root_error(struct run *r, const struct sim_cv *s, struct sim_err *err)
{
  int found[3] = {0};
  if (sim_cv_ok(s, CVodeGetRootInfo(s->mem, found), "CVodeGetRootInfo", err))
    return -1;
  const double *yv = N_VGetArrayPointer(s->y);
  double zr, zdr, vol[3], rate[3];
  hsu_motion_eval(&r->mo, r->tcur, &zr, &zdr, NULL);
  hsu_unit_volumes(r->p, zr, yv, vol);
  volume_rates(r->p, zdr, yv, rate);
  for (int i = 0; i < 3; i++)
    if (found[i]) {
      double tz = r->tcur;
      if (rate[i] < 0.0 && vol[i] > 0.0)
        tz = r->tcur + vol[i] / -rate[i];
      return sim_cv_error(err, SIM_E_STROKE, tz, 0, i,
                          "stroke exceeded: the %s volume ran out at t = %.9g s (z = %.6g m)",
                          sim_cv_chamber[i], tz, zr);
    }
  return 0;
}

/* Volume guard: a volume heading for zero within a few steps gets a stop time at half its
 * linearly predicted time of reaching zero, so that the steps shrink geometrically towards the
 * empty chamber, the root (at HSU_VOL_EPS of the charge volume) is found on an accepted step
 * and the RHS is not asked for a state with a volume <= 0. *guarded: such a stop time is set
 * instead of tout. Returns 0, or -1 (err) when CVODE refuses a call. */
static int volume_guard(struct run *r, const struct sim_cv *s, double tout, int *guarded,
                        struct sim_err *err)
{
  const double *yv = N_VGetArrayPointer(s->y);
  double zg, zdg, vol[3], rate[3], hnext = 0.0;
  hsu_motion_eval(&r->mo, r->tcur, &zg, &zdg, NULL);
  hsu_unit_volumes(r->p, zg, yv, vol);
  volume_rates(r->p, zdg, yv, rate);
  if (sim_cv_ok(s, CVodeGetCurrentStep(s->mem, &hnext), "CVodeGetCurrentStep", err))
    return -1;
  double tguard = INFINITY;
  for (int i = 0; i < 3; i++)
    if (rate[i] < 0.0 && vol[i] > 0.0) {
      double dt = vol[i] / -rate[i];
      if (dt < 4.0 * fabs(hnext) && r->tcur + 0.5 * dt < tguard)
        tguard = r->tcur + 0.5 * dt;
    }
  if (tguard < tout) {
    *guarded = 1;
    return sim_cv_ok(s, CVodeSetStopTime(s->mem, tguard), "CVodeSetStopTime", err);
  }
  if (*guarded) {
    *guarded = 0;
    return sim_cv_ok(s, CVodeSetStopTime(s->mem, tout), "CVodeSetStopTime", err);
  }
  return 0;
}

/* Integrates to the output time tout one internal step at a time (CV_ONE_STEP with the stop
 * time there), looking at the cancel flag and the deadline after every step. Returns 0 with
 * the state at tout in s->y, or -1 with err filled. */
static int step_to(struct run *r, struct sim_cv *s, double tout, struct sim_err *err)
{
  if (sim_cv_ok(s, CVodeSetStopTime(s->mem, tout), "CVodeSetStopTime", err))
    return -1;
  int guarded = 0;
  for (long nsteps = 1;; nsteps++) {
    int flag = CVode(s->mem, tout, s->y, &r->tcur, CV_ONE_STEP);
    if (flag < 0)
      return solver_error(r, s, flag, r->tcur, err);
    if (flag == CV_ROOT_RETURN && root_error(r, s, err))
      return -1;
    if (sim_cv_check(s, r->tcur, 1, err))
      return -1;
    if (flag == CV_TSTOP_RETURN && r->tcur >= tout)
      return 0;
    if (volume_guard(r, s, tout, &guarded, err))
      return -1;
    if (nsteps > HSU_MAX_STEPS_PER_OUTPUT)
      return sim_cv_error(err, SIM_E_SOLVER, r->tcur, 0, -1,
                          "solver failure: more than %d steps between two output samples at "
                          "t = %g s (a fast lightly damped mode, or a nearly singular state)",
                          HSU_MAX_STEPS_PER_OUTPUT, r->tcur);
  }
}

/* The motion (a spline for samples, into *sp) and the output times: fills r->mo, t0, f,
 * periodic, spc and allocates S with its times and analysed window. Returns 0 or -1 (err). */
static int run_outputs(struct run *r, const struct hsu_excitation *exc, int spc,
                       struct hsu_spline *sp, struct hsu_series *S, struct sim_err *err)
{
  int cycles = exc->cycles, settle = exc->settle_cycles;
  size_t nout;
  r->spc = spc;
  r->periodic = (exc->type == HSU_EXC_SINE || exc->frequency > 0.0);
  r->t0 = 0.0;
  r->f = exc->frequency;
  r->mo.type = exc->type;
  if (exc->type == HSU_EXC_SINE) {
    r->mo.A = exc->amplitude;
    r->mo.w = two_pi * r->f;
  } else {
    if (hsu_spline_init(sp, exc->t, exc->z, exc->n, err)) {
      sim_err_prefix(err, "/excitation");
      return -1;
    }
    r->mo.sp = sp;
    r->t0 = exc->t[0];
    if (r->periodic) {
      double span = exc->t[exc->n - 1] - r->t0;
      /* whole cycles the record holds; 1e-9 forgives a record that ends a rounding early */
      double whole = floor(span * r->f * (1.0 + 1e-9));
      if (cycles <= 0)
        cycles = (int)(whole > (double)HSU_MAX_SAMPLES ? (double)HSU_MAX_SAMPLES : whole);
      if (cycles < 1 || (double)cycles > whole)
        return sim_err_set(err, SIM_E_INVALID, "/excitation/cycles",
                           "the record (%g s) holds %g whole cycles at %g Hz; %d requested (>= 1)",
                           span, whole, r->f, cycles);
    }
  }
  if (r->periodic) {
    if (settle >= cycles)
      return sim_err_set(err, SIM_E_INVALID, "/excitation/settle_cycles",
                         "settle_cycles = %d must be < cycles = %d", settle, cycles);
    if ((double)cycles * spc + 1.0 > (double)HSU_MAX_SAMPLES)
      return sim_err_set(err, SIM_E_LIMIT,
                         exc->type == HSU_EXC_SINE ? "/excitation/cycles" : "/samples_per_cycle",
                         "cycles*samples_per_cycle + 1 = %.0f output samples exceeds the limit %d",
                         (double)cycles * spc + 1.0, HSU_MAX_SAMPLES);
    nout = (size_t)cycles * (size_t)spc + 1;
  } else {
    nout = exc->n;
  }
  if (series_alloc(S, nout, r->p->gas_model == HSU_GAS_THERMAL))
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for %zu output samples", nout);
  for (size_t k = 0; k < nout; k++)
    S->t[k] = r->periodic ? r->t0 + (double)k / (r->f * spc) : exc->t[k];
  S->analysed_first = r->periodic ? (size_t)settle * (size_t)spc : 0;
  S->analysed_last = nout - 1;
  return 0;
}

/* The initial state (MODEL 1.3) in the mass form, ym0 (r->neq values), after checking its
 * volumes; sets the root thresholds r->vmin. Returns 0 or -1 (err). */
static int run_initial(struct run *r, double *ym0, struct sim_err *err)
{
  static const char *const vname[3] = {"/unit/upper_chamber_volume",
                                       "/unit/lower_chamber_volume", "/unit/gas_volume"};
  static const char *const vform[3] = {"V2 - Ap*z0 + Af*x0", "V1 + (Ap - Ar)*z0",
                                       "V0 - Af*x0"};
  const struct hsu_params *p = r->p;
  double y0[HSU_MAX_NSTATE], z0, zd0, zdd0, vol0[3];
  hsu_motion_eval(&r->mo, r->t0, &z0, &zd0, &zdd0);
  hsu_unit_initial_state(p, z0, y0); /* thermal gas: T0, pg = P0 V0/Vg(x0) */
  r->neq = hsu_unit_nstate(p);
  hsu_unit_volumes(p, z0, y0, vol0);
  for (int i = 0; i < 3; i++)
    if (!(vol0[i] > 0.0))
      return sim_err_set(err, SIM_E_INVALID, vname[i],
                         "the %s volume %s = %g m^3 must be > 0 at the initial rod position "
                         "z0 = %g m",
                         sim_cv_chamber[i], vform[i], vol0[i], z0);
  r->vmin[0] = HSU_VOL_EPS * p->upper_chamber_volume;
  r->vmin[1] = HSU_VOL_EPS * p->lower_chamber_volume;
  r->vmin[2] = HSU_VOL_EPS * p->gas_volume;
  for (int i = 0; i < 3; i++)
    if (!(vol0[i] > r->vmin[i]))
      return sim_cv_error(err, SIM_E_STROKE, r->t0, 0, i,
                          "the %s volume is empty at the start (%g m^3)", sim_cv_chamber[i],
                          vol0[i]);
  hsu_unit_to_mass(p, z0, y0, ym0);
  if (r->neq == 5)
    ym0[4] = y0[4];
  return 0;
}

/* Opens the run's CVODE session from ym0: BDF, the dense solver with the analytic Jacobian,
 * the pressure-form error weights, the three volume roots. Tolerances go to *st. */
static int run_open(struct run *r, struct sim_cv *s, const struct sim_control *ctl,
                    const double *ym0, struct sim_solver_stats *st, struct sim_err *err)
{
  double ascale;
  if (sim_tolerances(ctl, HSU_DEFAULT_RTOL, &r->rtol, &ascale, err))
    return -1;
  st->rtol = r->rtol;
  st->atol_scale = ascale;
  r->atol[0] = HSU_ATOL_X * ascale;
  r->atol[1] = HSU_ATOL_V * ascale;
  r->atol[2] = HSU_ATOL_P * ascale;
  r->atol[3] = HSU_ATOL_P * ascale;
  r->atol[4] = HSU_ATOL_T * ascale; /* thermal gas only (neq 5) */
  /* BDF order <= 2 (A-stable): the floating piston on the upper chamber's oil and the gas is
   * a lightly damped oscillator (1.3-2.7 kHz, damping ratio down to 1e-3 along a run of the
   * paper's unit), eigenvalues next to the imaginary axis, where BDF3-5 are unstable. On the
   * paper's matrix at the default tolerances order 2 takes 991k steps, order 3 1.15M and
   * order 5 1.22M with 10-17 times the force error; ARKODE's L-stable ESDIRKs take 7-9 times
   * fewer steps but more CPU time (bench_core_hsu_methods; docs/parts/hsu-core.md). */
  struct sim_cv_setup o = {.neq = r->neq, .lmm = CV_BDF, .max_order = 2,
                           .max_steps = HSU_MAX_STEPS_PER_OUTPUT, .t0 = r->t0, .y0 = ym0,
                           .rhs = cv_rhs, .jac = cv_jac, .ewt = cv_ewt, .nroots = 3,
                           .root = cv_root, .ud = r};
  if (sim_cv_open(s, &o, ctl, err))
    return -1;
  r->mem = s->mem; /* the error weights ask it for the time */
  r->tcur = r->t0;
  return 0;
}

/* The metrics of MODEL 1.7 and the diagnostics of 6.1 over the analysed samples. */
static int run_metrics(const struct run *r, const struct hsu_excitation *exc,
                       const struct hsu_series *S, struct hsu_summary *sum, struct sim_err *err)
{
  double amp, omega = two_pi * r->f, vscale = 0.0;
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
    if (r->periodic && !(amp > 0.0))
      return sim_err_set(err, SIM_E_INVALID, "/excitation/z",
                         "the analysed samples do not move the rod (z constant)");
  }
  hsu_metrics(S, amp, omega, r->spc, r->periodic, vscale, sum);
  hsu_run_diag(r->p, S, r->periodic ? r->f : 0.0, sum);
  return 0;
}

int hsu_run(const struct hsu_params *p, const struct hsu_excitation *exc, int samples_per_cycle,
            const struct sim_control *ctl, struct hsu_result *out, struct sim_err *err)
{
  struct hsu_spline sp = {0};
  struct hsu_result res;
  struct sim_cv s;
  struct run r;
  struct sim_err lerr;
  int rc = -1;
  if (!err)
    err = &lerr; /* the caller may pass NULL; err->time etc. are written below */
  memset(&res, 0, sizeof res);
  memset(&r, 0, sizeof r);
  memset(&s, 0, sizeof s);
  if (!out)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_run: no result");
  memset(out, 0, sizeof *out);
  if (hsu_params_check(p, err)) {
    sim_err_prefix(err, "/unit");
    return -1;
  }
  if (check_excitation(exc, samples_per_cycle, err))
    return -1;
  r.p = p;
  double ym0[HSU_MAX_NSTATE];
  struct hsu_series *S = &res.series;
  if (run_outputs(&r, exc, samples_per_cycle, &sp, S, err) || run_initial(&r, ym0, err) ||
      run_open(&r, &s, ctl, ym0, &res.solver, err) || record(&r, S, 0, r.t0, ym0, err))
    goto cleanup;
  sim_cv_progress(&s, 0.0, 1);
  for (size_t k = 1; k < S->n; k++) {
    if (step_to(&r, &s, S->t[k], err) || record(&r, S, k, S->t[k], N_VGetArrayPointer(s.y), err))
      goto cleanup;
    sim_cv_progress(&s, (double)k / (double)(S->n - 1), k + 1 == S->n);
  }
  if (run_metrics(&r, exc, S, &res.summary, err) ||
      sim_cv_ok(&s, sim_cv_stats(&s, &res.solver), "CVODE's counters", err))
    goto cleanup;
  sim_cv_progress(&s, 1.0, 0);
  *out = res;
  memset(&res, 0, sizeof res);
  rc = 0;
cleanup:
  sim_cv_close(&s);
  hsu_spline_free(&sp);
  hsu_result_free(&res);
  return rc;
}

/* ---- sweep (MODEL 1.8) */

struct sweep_prog {
  const struct sim_control *ctl;
  double base, weight; /* fraction of the whole sweep before this case, and the case's share */
};

/* Every x[0..n-1] finite and > 0, or -1 with err at "/<name>/<i>" ("<noun> <x> <unit> must
 * be ..."). */
static int check_positive(const double *x, size_t n, const char *name, const char *noun,
                          const char *unit, struct sim_err *err)
{
  for (size_t i = 0; i < n; i++)
    if (!isfinite(x[i]) || !(x[i] > 0.0)) {
      char ptr[48];
      snprintf(ptr, sizeof ptr, "/%s/%zu", name, i);
      return sim_err_set(err, SIM_E_INVALID, ptr, "%s %g %s must be finite and > 0", noun, x[i],
                         unit);
    }
  return 0;
}

static void sweep_progress(void *ud, double fr)
{
  struct sweep_prog *sp = ud;
  sp->ctl->progress(sp->ctl->progress_ud, sp->base + sp->weight * fr);
}

int hsu_sweep(const struct hsu_params *p, const double *amplitudes, size_t na,
              const double *frequencies, size_t nf, int cycles, int settle_cycles,
              int samples_per_cycle, const struct sim_control *ctl,
              struct hsu_sweep_case *cases, struct sim_err *err)
{
  if (!cases)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_sweep: no cases array");
  if (hsu_params_check(p, err)) {
    sim_err_prefix(err, "/unit");
    return -1;
  }
  if (!amplitudes || na < 1)
    return sim_err_set(err, SIM_E_INVALID, "/amplitudes", "at least one amplitude is needed");
  if (!frequencies || nf < 1)
    return sim_err_set(err, SIM_E_INVALID, "/frequencies", "at least one frequency is needed");
  if (na > HSU_MAX_SWEEP_CASES || nf > HSU_MAX_SWEEP_CASES || na * nf > HSU_MAX_SWEEP_CASES)
    return sim_err_set(err, SIM_E_LIMIT, na > nf ? "/amplitudes" : "/frequencies",
                       "a sweep has at most %d cases, got %zu x %zu", HSU_MAX_SWEEP_CASES, na,
                       nf);
  if (check_positive(amplitudes, na, "amplitudes", "amplitude", "m", err) < 0 ||
      check_positive(frequencies, nf, "frequencies", "frequency", "Hz", err) < 0)
    return -1;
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
      return sim_err_set(err, SIM_E_INVALID, "/settle_cycles",
                         "settle_cycles = %d must be < cycles = %d", settle_cycles, cycles);
    if ((double)cycles * samples_per_cycle + 1.0 > (double)HSU_MAX_SAMPLES)
      return sim_err_set(err, SIM_E_LIMIT, "/cycles",
                         "cycles*samples_per_cycle + 1 = %.0f output samples exceeds the limit %d",
                         (double)cycles * samples_per_cycle + 1.0, HSU_MAX_SAMPLES);
  }
  size_t nc = na * nf;
  memset(cases, 0, nc * sizeof *cases);
  struct sweep_prog sp = {ctl, 0.0, 1.0 / (double)nc};
  struct sim_control cc;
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
          (k->err.code == SIM_E_CANCELLED || k->err.code == SIM_E_TIMEOUT)) {
        if (err)
          *err = k->err;
        for (size_t m = 0; m <= c; m++)
          hsu_result_free(&cases[m].result);
        return -1;
      }
    }
  return 0;
}
