/*
 * ride_fr.c - frequency response of the half vehicle (MODEL 2.7, 3).
 *
 * Time domain, per frequency f (w = 2 pi f): a sine_time road of amplitude A from the static
 * equilibrium, sampled at t_k = k/(f*spc), for P = max(cycles, ceil(settle_time*f) +
 * analysis_cycles) periods; over the last analysis_cycles periods (half-open, N = ac*spc)
 *   S = sum_k y_k exp(-i w t_k),  amplitude = 2/N |S| / A
 * and, since y = |X| sin(w t + phi) = Im(X e^{iwt}) gives 2/N S = -i X, phase = arg(i S).
 * Exact (linear vehicles): (K - w^2 M + i w C) X = F, F_wheel_i = (kw + i w cw) e^{-i w tau_i}
 * per unit amplitude, tau_i = (l_1 - l_i)/v (0 in phase); solved by LAPACKE_zgesv;
 * accelerations w^2 |X|.
 */
#include <complex.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

/* Default relative tolerance of the time-domain response of a vehicle without hsu stations
 * (ctl->rtol overrides): rtol 1e-6 instead of ride_run's 1e-8 moves the bmp1 amplitudes and
 * phases by < 1e-4 relative (the validation matrix, MODEL 5) and takes half the steps. hsu
 * vehicles keep ride_integrate's default (RIDE_RTOL_HSU). */
#define RIDE_FR_DEFAULT_RTOL_LINEAR 1e-6
#define RIDE_FR_DEFAULT_ATOL_SCALE_LINEAR 1.0 /* times ride_integrate's linear defaults */
#define RIDE_FR_SETTLE_RTOL 1e-4

void ride_fr_defaults(struct ride_fr_options *o)
{
  memset(o, 0, sizeof *o);
  o->amplitude = 0.01;
  o->cycles = 20;
  o->settle_time = 10.0;
  o->analysis_cycles = 5;
  o->samples_per_cycle = 200;
}

static int check_options(const struct ride_fr_options *o, struct sim_err *err)
{
  if (!o)
    return sim_err_set(err, SIM_E_INVALID, "", "no options");
  if (!isfinite(o->amplitude) || o->amplitude <= 0.0)
    return sim_err_set(err, SIM_E_INVALID, "/amplitude", "amplitude must be finite and > 0 m (got %g)",
                       o->amplitude);
  if (!o->in_phase && (!isfinite(o->speed) || o->speed <= 0.0))
    return sim_err_set(err, SIM_E_INVALID, "/speed",
                       "speed must be finite and > 0 m/s unless in_phase (got %g)", o->speed);
  if (o->analysis_cycles < 1 || o->analysis_cycles > 1000)
    return sim_err_set(err, SIM_E_INVALID, "/analysis_cycles", "analysis_cycles must be 1..1000 (got %d)",
                       o->analysis_cycles);
  if (o->cycles < o->analysis_cycles + 1 || o->cycles > 100000)
    return sim_err_set(err, SIM_E_INVALID, "/cycles",
                       "cycles must be analysis_cycles + 1 = %d .. 100000 (got %d)",
                       o->analysis_cycles + 1, o->cycles);
  if (!isfinite(o->settle_time) || o->settle_time < 0.0 || o->settle_time > 1e4)
    return sim_err_set(err, SIM_E_INVALID, "/settle_time", "settle_time must be 0..1e4 s (got %g)",
                       o->settle_time);
  if (o->samples_per_cycle < 8 || o->samples_per_cycle > 100000)
    return sim_err_set(err, SIM_E_INVALID, "/samples_per_cycle",
                       "samples_per_cycle must be 8..100000 (got %d)", o->samples_per_cycle);
  return 0;
}

static int check_frequency(double f, struct sim_err *err)
{
  if (!isfinite(f) || f <= 0.0 || f > 1000.0)
    return sim_err_set(err, SIM_E_INVALID, "/frequencies",
                       "a frequency must be > 0 and <= 1000 Hz (got %g)", f);
  return 0;
}

struct fr_acc {
  const struct ride_model *m;
  size_t k0;      /* first DFT sample */
  int spc;
  double *c;      /* e^{-i 2 pi j/spc}, j = 0..spc-1, as (re, im) pairs */
  double complex S[4];
};

static int fr_sample(void *ud, size_t k, double t, const double *y, const double *ydot,
                     const struct ride_rhs_out *o)
{
  struct fr_acc *a = ud;
  if (k < a->k0)
    return 0;
  int nd = a->m->ndof;
  /* w t_k = 2 pi k/spc exactly, reduced modulo one period */
  size_t j = k % (size_t)a->spc;
  double complex e = a->c[2 * j] + I * a->c[2 * j + 1];
  a->S[0] += y[0] * e;
  a->S[1] += y[1] * e;
  a->S[2] += ydot[nd] * e;
  a->S[3] += ydot[nd + 1] * e;
  return 0;
}

int ride_frequency_response_point(const struct ride_vehicle *v, const struct ride_fr_options *o,
                                  double frequency, const struct sim_control *ctl,
                                  struct ride_fr_point *out, struct sim_err *err)
{
  int ret = -1;
  struct ride_road_eval *re = NULL;
  struct ride_model *m = NULL;
  struct fr_acc a = {0};
  memset(out, 0, sizeof *out);
  if (check_options(o, err) || check_frequency(frequency, err))
    return -1;
  const struct sim_control *ctl_in = ctl;
  struct sim_control cdef = {0};
  if (ctl)
    cdef = *ctl;
  if (cdef.rtol == 0.0 && v && v->suspension.type != RIDE_SUSP_HSU) {
    cdef.rtol = RIDE_FR_DEFAULT_RTOL_LINEAR;
    if (cdef.atol_scale == 0.0)
      cdef.atol_scale = RIDE_FR_DEFAULT_ATOL_SCALE_LINEAR;
  }
  ctl = &cdef;
  /* ceil of the product, not of its rounding error: 10 s * 0.3 Hz is 3.0000000000000004 in
   * floating point and must give 3 periods */
  double st = o->settle_time * frequency;
  double need = ceil(st - 1e-9 * st) + o->analysis_cycles;
  double P = o->cycles > need ? o->cycles : need;
  double ns = P * o->samples_per_cycle;
  if (ns > RIDE_MAX_SAMPLES)
    return sim_err_set(err, SIM_E_LIMIT, "/samples_per_cycle",
                       "%.0f periods of %d samples at %g Hz exceed the limit of %d samples", P,
                       o->samples_per_cycle, frequency, RIDE_MAX_SAMPLES);
  struct ride_road road;
  ride_road_defaults(&road, RIDE_ROAD_SINE_TIME);
  road.amplitude = o->amplitude;
  road.frequency = frequency;
  road.speed = o->speed;
  road.in_phase = o->in_phase;
  if (ride_road_eval_new(&road, &re, err))
    return -1; /* options were checked: cannot happen short of memory */
  m = malloc(sizeof *m);
  if (!m) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  if (ride_model_init(m, v, re, err)) {
    sim_err_prefix(err, "/vehicle");
    goto cleanup;
  }
  a.m = m;
  a.spc = o->samples_per_cycle;
  size_t nsamp = (size_t)ns; /* k = 0 .. P*spc - 1: the DFT window is half-open */
  a.k0 = nsamp - (size_t)o->analysis_cycles * (size_t)o->samples_per_cycle;
  a.c = malloc(2 * (size_t)a.spc * sizeof(double));
  if (!a.c) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  for (int j = 0; j < a.spc; j++) {
    a.c[2 * j] = cos(2.0 * M_PI * j / a.spc);
    a.c[2 * j + 1] = -sin(2.0 * M_PI * j / a.spc);
  }
  /* before the DFT window only the start-up transient is computed, and what is left of it
   * decays: for a linear vehicle rtol 1e-4 there (unless the caller chose a tolerance) moves
   * the bmp1 amplitudes by < 2e-5 relative and saves a third of the steps. Not for hsu
   * vehicles: there it put the pitch phase 2.4e-3 off in phase and 1e-2 off at 3 Hz with
   * speed 5 m/s (settle rtol 1e-6: 3e-3, 1e-7: 1.1e-3, against the run at rtol 1e-10), and
   * it saves < 5 % of the steps, which the floating pistons' ~806 Hz mode sets at any
   * tolerance. */
  int hsu = v && v->suspension.type == RIDE_SUSP_HSU;
  double settle_rtol = ((ctl_in && ctl_in->rtol != 0.0) || hsu) ? 0.0 : RIDE_FR_SETTLE_RTOL;
  if (ride_integrate(m, frequency * o->samples_per_cycle, nsamp, a.k0, settle_rtol, ctl, fr_sample, &a,
                     &out->solver, err))
    goto cleanup;
  double scale = 2.0 / ((double)o->analysis_cycles * o->samples_per_cycle) / o->amplitude;
  out->frequency = frequency;
  out->body_bounce = scale * cabs(a.S[0]);
  out->pitch = scale * cabs(a.S[1]);
  out->body_acceleration = scale * cabs(a.S[2]);
  out->pitch_acceleration = scale * cabs(a.S[3]);
  out->body_bounce_phase = carg(I * a.S[0]);
  out->pitch_phase = carg(I * a.S[1]);
  out->periods = (int)P;
  ret = 0;
cleanup:
  ride_road_eval_free(re);
  free(m);
  free(a.c);
  return ret;
}

int ride_frequency_response(const struct ride_vehicle *v, const struct ride_fr_options *o,
                            const double *frequencies, size_t nf, const struct sim_control *ctl,
                            struct ride_fr_point *out, struct sim_err *err)
{
  if (nf < 1 || nf > RIDE_MAX_FREQUENCIES || !frequencies)
    return sim_err_set(err, SIM_E_INVALID, "/frequencies", "frequencies needs 1..%d values (got %zu)",
                       RIDE_MAX_FREQUENCIES, nf);
  for (size_t j = 0; j < nf; j++)
    if (check_frequency(frequencies[j], err))
      return -1;
  for (size_t j = 0; j < nf; j++) {
    struct sim_control c = {0};
    if (ctl)
      c = *ctl;
    c.progress = NULL; /* reported below, per frequency */
    if (ride_frequency_response_point(v, o, frequencies[j], &c, &out[j], err)) {
      if (err && err->code != SIM_E_INVALID) {
        char t[sizeof err->text];
        memcpy(t, err->text, sizeof t);
        snprintf(err->text, sizeof err->text, "at %g Hz: %.170s", frequencies[j], t);
      }
      return -1;
    }
    if (ctl && ctl->progress)
      ctl->progress(ctl->progress_ud, (double)(j + 1) / (double)nf);
  }
  return 0;
}

int ride_frequency_response_exact(const struct ride_vehicle *v, const struct ride_fr_options *o,
                                  const double *frequencies, size_t nf,
                                  struct ride_fr_point *out, struct sim_err *err)
{
  if (!ride_vehicle_is_linear(v))
    return sim_err_set(err, SIM_E_INVALID, "/vehicle/suspension/type",
                       "the exact response needs torsion_bar stations and bilateral contact");
  if (check_options(o, err))
    return -1;
  if (nf < 1 || nf > RIDE_MAX_FREQUENCIES || !frequencies)
    return sim_err_set(err, SIM_E_INVALID, "/frequencies", "frequencies needs 1..%d values (got %zu)",
                       RIDE_MAX_FREQUENCIES, nf);
  struct ride_model m;
  if (ride_model_init(&m, v, NULL, err)) {
    sim_err_prefix(err, "/vehicle");
    return -1;
  }
  const int nd = m.ndof;
  double M[RIDE_MAX_DOF * RIDE_MAX_DOF], K[RIDE_MAX_DOF * RIDE_MAX_DOF],
      C[RIDE_MAX_DOF * RIDE_MAX_DOF];
  ride_model_matrices(&m, M, K, C);
  for (size_t j = 0; j < nf; j++) {
    double f = frequencies[j];
    if (check_frequency(f, err))
      return -1;
    double w = 2.0 * M_PI * f;
    lapack_complex_double Z[RIDE_MAX_DOF * RIDE_MAX_DOF], X[RIDE_MAX_DOF];
    lapack_int ipiv[RIDE_MAX_DOF];
    for (int r = 0; r < nd; r++) {
      for (int c = 0; c < nd; c++)
        Z[r * nd + c] = K[r * nd + c] - w * w * M[r * nd + c] + I * w * C[r * nd + c];
      X[r] = 0.0;
    }
    for (int i = 0; i < m.n; i++) {
      double tau = o->in_phase ? 0.0 : (m.l[0] - m.l[i]) / o->speed;
      X[2 + i] = (m.kw + I * w * m.cw) * cexp(-I * w * tau);
    }
    lapack_int info = LAPACKE_zgesv(LAPACK_ROW_MAJOR, nd, 1, Z, nd, ipiv, X, 1);
    if (info != 0)
      return sim_err_set(err, SIM_E_SOLVER, "/frequencies",
                         "the dynamic stiffness matrix is singular at %g Hz (zgesv info %d)", f,
                         (int)info);
    memset(&out[j], 0, sizeof out[j]);
    out[j].frequency = f;
    out[j].body_bounce = cabs(X[0]);
    out[j].pitch = cabs(X[1]);
    out[j].body_acceleration = w * w * cabs(X[0]);
    out[j].pitch_acceleration = w * w * cabs(X[1]);
    out[j].body_bounce_phase = carg(X[0]);
    out[j].pitch_phase = carg(X[1]);
  }
  return 0;
}
