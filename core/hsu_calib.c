/*
 * hsu_calib.c - unit parameters fitted to rig records by bounded nonlinear least squares
 * (cminpack's Levenberg-Marquardt lmder) with the Jacobian from forward sensitivities
 * (CVODES, core/hsu_sens.c), standard errors, correlations and the stopping rule of MODEL 5.
 * Definitions: hsu_calib.h.
 *
 * Residuals: e_i = (Fm_i(p) - Fx_i) w_k over the analysed samples of every record k, Fm from
 * hsu_run with the record's z(t); w_k = 1 (N) or 1/(force range of record k) (options).
 * Cost S = sum e_i^2 (the sum of squared residuals, SSR). Bounds: p_j = P_j(w_j) with
 *   w in [0, 1]:  P(w) = exp(ln lo + w (ln hi - ln lo))   if lo > 0  (log scale: orifice areas
 *                 of 1e-6 m^2 and bulk moduli of 1e9 Pa get steps of the same size)
 *                 P(w) = lo + w (hi - lo)                 otherwise
 *   w = 1/(1 + exp(-u)), u unconstrained (lmder's variables; the logistic map has no fold,
 *   unlike the sine map, so a step across a bound cannot land back on an earlier point).
 * A start on a bound is moved inside by HSU_CALIB_BOUND_NUDGE of the bound interval (MODEL 5).
 * Jacobian: de_i/du_j = w_k dFm_i/dp_j * dP/dw * w (1 - w), the chain rule through both maps,
 * with dFm/dp from the sensitivity run at the same tolerances as the residuals. Trust region
 * in u itself (lmder mode 2, diag = 1; initial radius 0.5 |u0|).
 *
 * Model tolerances. Finite differences of solutions failed here (issue 12: entrained_air
 * stopped 25 standard errors off, the cost at the truth lower than at the answer): at hsu_run's
 * rtol 1e-4 the cost moves by 1.3e-3 of itself when a parameter moves by 1e-5 (measured: the
 * step sequence changes), as much as a one-standard-error step changes it (about 1/(m - p),
 * 1.1e-3 for 900 samples), so the differenced Jacobian was noise, lmder's steps failed and its
 * trust region shrank until xtol stopped it. The calibration's runs therefore use rtol
 * HSU_CALIB_RTOL = 1e-6 with the absolute tolerances following it, hsu_run's default since
 * MODEL 5 (cost noise 7e-5 of the cost, a sixteenth of a one-standard-error change; 1e-7
 * costs 1.7x the time for 1e-5), unless the caller gives its own tolerances.
 *
 * Stopping rule (MODEL 5: no step of one standard error in either direction lowers the cost).
 * For a step d = +-s_j e_j, S(p + d) - S(p) = +-2 g_j s_j + s_j^2 H_jj to second order
 * (g = J^T e, H = J^T J), so the rule holds when |g_j| < s_j H_jj / 2; with s_j^2 >= sigma^2/H_jj
 * that is implied by |g_j| / (|J_j| |e|) < 1/(2 sqrt(m - p)), the cosine lmder's gtol tests. lmder
 * runs with gtol = 0.2/sqrt(m - p) (a fifth of that bound), ftol = 1e-2/(m - p) (a hundredth of
 * a standard error's cost change) and xtol 1e-10. Then the rule itself is checked with the
 * model: the cost at p +- s_j e_j for every j (clipped to the bounds). If one of them is lower,
 * lmder starts again from the lowest (at most HSU_CALIB_RESTARTS times); `converged` is the
 * outcome of that check, not lmder's info.
 *
 * Uncertainty at the solution: J_p (the residuals' sensitivities in the original parameters);
 * with D = diag(column norms of J_p) and the SVD J_p D^-1 = U S V^T,
 *   C = sigma^2 D^-1 V S^-2 V^T D^-1,   sigma^2 = S / (m - p),
 * standard error sqrt(C_jj), correlation C_jk / sqrt(C_jj C_kk) (from the pseudo-inverse over
 * the singular values above 1e-10 * s_max when the Jacobian is rank deficient). A parameter
 * whose standard error exceeds HSU_CALIB_WARN_RSE of its value, or whose correlation with
 * another exceeds HSU_CALIB_WARN_CORR in magnitude, is flagged poorly determined.
 * A model run that fails at a trial point (stroke_exceeded, invalid_pressure, solver_failure,
 * an invalid parameter combination) returns residuals of 10 times the largest measured force,
 * so the trust region shrinks away from it; cancellation and deadlines stop the fit.
 */
#include "hsu_calib.h"

#include <cminpack.h>
#include <lapacke.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Which Jacobians are error-controlled (hsu_sens.c, its header for the measurements). The
 * Jacobian of the answer gives the standard errors, correlations, warnings and the probes'
 * steps: it is always computed with the sensitivities in CVODES's local error test (every
 * parameter's sensitivity within 1.4 % of central differences; without error control the
 * floating piston's three parameters are 130 % off and the others 5-19 %). The Jacobians of
 * the iterations only steer lmder, whose answer is certified by model runs (the probes), and
 * are computed without error control (the state's steps: 2-3 times cheaper), except where the
 * fit has stopped moving: when the cost fell by less than one standard error's change
 * (cost/(m - p)) since the previous Jacobian, this point is likely the answer, and its
 * Jacobian is computed with error control, so that the covariance reuses it (bench_core_calib:
 * the last of 8 Jacobians) and lmder's last gtol test sees accurate sensitivities. */

/* ---- the fit context */

struct fit {
  struct hsu_params cur;               /* parameters of the current evaluation */
  const struct hsu_calib_free *fr;
  size_t p;
  int logscale[HSU_CALIB_MAX_FREE];
  double a[HSU_CALIB_MAX_FREE], b[HSU_CALIB_MAX_FREE]; /* P(w) = a + w*b (or exp of it) */
  const struct hsu_record *recs;
  size_t nrec;
  size_t *first, *end;                 /* analysed window per record */
  size_t m;                            /* residuals */
  double *fbuf;                        /* model force scratch, longest record */
  double *w, *wt;                      /* current and trial w (p each) */
  double *rt;                          /* trial residuals (m) */
  double penalty;                      /* residual of a failed trial run (weighted) */
  double *weight;                      /* per record: 1 or 1/(force range) */
  const struct sim_control *ctl;
  struct sim_control sub;              /* ctl without progress */
  int evaluations;
  long runs;
  double expected;                     /* evaluations expected, for the progress fraction */
  int njev, max_iter, hit_limit;
  int fatal;                           /* a cancel / timeout / allocation failure stopped it */
  double *cache_w, *cache_r;           /* residuals at the start (from the `before` run), used
                                          once for lmder's first evaluation at the same point */
  int have_cache;
  struct sim_err ferr;                 /* its error, or the last failed run's */
  int param[HSU_CALIB_MAX_FREE];       /* hsu_param_index of each free parameter */
  double *dbuf;                        /* sensitivity scratch: p x longest record */
  long sens_runs;                      /* sensitivity runs (one per record per Jacobian) */
  double jac_cost;                     /* cost at the previous Jacobian (-1: none yet) */
  double *jlast;                       /* the last sensitivity Jacobian (m x p, in p) ... */
  double jlast_w[HSU_CALIB_MAX_FREE];  /* ... and its point: lmder stopping on gtol stops
                                          where it has just asked for J, and the covariance
                                          there needs no second run */
  int jlast_ok;
  int jlast_errcon;                    /* jlast was computed with error control */
  double *block;                       /* the memory of every double array (setup_work) */
};

static double w_to_p(const struct fit *f, size_t j, double w)
{
  if (w < 0)
    w = 0;
  if (w > 1)
    w = 1;
  double v = f->a[j] + w * f->b[j];
  return f->logscale[j] ? exp(v) : v;
}

static double p_to_w(const struct fit *f, size_t j, double p)
{
  double v = f->logscale[j] ? log(p) : p;
  return (v - f->a[j]) / f->b[j];
}

/* dP/dw at w. */
static double dp_dw(const struct fit *f, size_t j, double w)
{
  return f->logscale[j] ? w_to_p(f, j, w) * f->b[j] : f->b[j];
}

static int is_run_failure(int code)
{
  return code == SIM_E_STROKE || code == SIM_E_PRESSURE || code == SIM_E_SOLVER ||
         code == SIM_E_INVALID;
}

/* After a failed run of record k (error e): f->ferr, and 1 for a failure of the model at this
 * point (is_run_failure), or -1 with f->fatal set for one that stops the fit. */
static int run_failed(struct fit *f, const struct sim_err *e, size_t k)
{
  f->ferr = *e;
  hsu_record_err(&f->ferr, k, f->nrec);
  if (is_run_failure(e->code))
    return 1;
  f->fatal = 1;
  return -1;
}

/* Residuals at w into r (m values). Returns 0, 1 if a model run failed (r untouched), -1 if
 * the fit must stop (f->fatal set). */
static int residuals(struct fit *f, const double *w, double *r)
{
  if (f->ctl && f->ctl->cancel && atomic_load(f->ctl->cancel)) {
    sim_err_set(&f->ferr, SIM_E_CANCELLED, NULL, "the calibration was cancelled");
    f->fatal = 1;
    return -1;
  }
  if (f->have_cache) {
    int same = 1;
    for (size_t j = 0; j < f->p; j++)
      if (fabs(w[j] - f->cache_w[j]) > 1e-12)
        same = 0;
    if (same) {
      f->have_cache = 0;
      memcpy(r, f->cache_r, f->m * sizeof *r);
      return 0;
    }
  }
  for (size_t j = 0; j < f->p; j++)
    *hsu_param_ref(&f->cur, f->fr[j].param) = w_to_p(f, j, w[j]);
  f->evaluations++;
  size_t off = 0;
  for (size_t k = 0; k < f->nrec; k++) {
    const struct hsu_record *rec = &f->recs[k];
    struct sim_err e;
    f->runs++;
    if (hsu_record_model(&f->cur, rec, &f->sub, f->fbuf, NULL, NULL, &e))
      return run_failed(f, &e, k);
    for (size_t i = f->first[k]; i < f->end[k]; i++)
      r[off++] = (f->fbuf[i] - rec->force[i]) * f->weight[k];
  }
  if (f->ctl && f->ctl->progress) {
    double fr = (double)f->evaluations / f->expected;
    f->ctl->progress(f->ctl->progress_ud, fr < 0.99 ? fr : 0.99);
  }
  return 0;
}

/* The Jacobian of the residuals in the original parameters at w, column-major m x p (J[j*m +
 * i] = de_i/dp_j), from one sensitivity run per record, with the sensitivities under error
 * control or not (errcon). Returns 0, 1 if a run failed at this point (f->ferr set), -1 if the
 * fit must stop. */
static int jacobian_p(struct fit *f, const double *w, int errcon, double *J)
{
  if (f->ctl && f->ctl->cancel && atomic_load(f->ctl->cancel)) {
    sim_err_set(&f->ferr, SIM_E_CANCELLED, NULL, "the calibration was cancelled");
    f->fatal = 1;
    return -1;
  }
  double pbar[HSU_CALIB_MAX_FREE];
  for (size_t j = 0; j < f->p; j++) {
    double v = w_to_p(f, j, w[j]);
    *hsu_param_ref(&f->cur, f->fr[j].param) = v;
    /* typical magnitude: the value, or a millionth of the bound interval near zero */
    pbar[j] = fmax(fabs(v), 1e-6 * (f->fr[j].upper - f->fr[j].lower));
  }
  size_t off = 0;
  for (size_t k = 0; k < f->nrec; k++) {
    const struct hsu_record *rec = &f->recs[k];
    struct sim_err e;
    f->sens_runs++;
    if (hsu_record_sens(&f->cur, rec, f->param, pbar, f->p, &f->sub,
                        errcon ? 0 : HSU_SENS_NO_ERRCON, f->fbuf,
                        f->dbuf, NULL, &e))
      return run_failed(f, &e, k);
    size_t nk = f->end[k] - f->first[k];
    for (size_t j = 0; j < f->p; j++)
      for (size_t i = 0; i < nk; i++)
        J[j * f->m + off + i] = f->dbuf[j * rec->n + f->first[k] + i] * f->weight[k];
    off += nk;
  }
  if (f->jlast) {
    memcpy(f->jlast, J, f->m * f->p * sizeof *J);
    memcpy(f->jlast_w, w, f->p * sizeof *w);
    f->jlast_ok = 1;
    f->jlast_errcon = errcon;
  }
  return 0;
}

/* lmder's callback: x = u. */
static int lm_fcn(void *pv, int m, int n, const double *x, double *fvec, double *fjac,
                  int ldfjac, int iflag)
{
  struct fit *f = pv;
  (void)m;
  for (int j = 0; j < n; j++)
    f->w[j] = 1.0 / (1.0 + exp(-x[j]));
  if (iflag == 1) {
    int rc = residuals(f, f->w, fvec);
    if (rc < 0)
      return -1;
    if (rc > 0)
      for (size_t i = 0; i < f->m; i++)
        fvec[i] = f->penalty;
    return 0;
  }
  if (iflag == 2) {
    if (f->njev >= f->max_iter) {
      f->hit_limit = 1;
      return -2;
    }
    f->njev++;
    /* error control where the fit has stopped moving ("Which Jacobians", above) */
    double cost = 0;
    for (size_t i = 0; i < f->m; i++)
      cost += fvec[i] * fvec[i];
    int errcon = f->jac_cost >= 0 && f->jac_cost - cost < cost / (double)(f->m - f->p);
    f->jac_cost = cost;
    int rc = jacobian_p(f, f->w, errcon, fjac);
    if (rc < 0)
      return -1;
    if (rc > 0) {
      /* the plain run succeeded at this point (lmder only asks for the Jacobian of a point
       * whose residuals it has): a failing sensitivity run is a solver problem */
      f->fatal = 1;
      return -1;
    }
    for (int j = 0; j < n; j++) {
      double *col = fjac + (size_t)j * (size_t)ldfjac;
      double s = dp_dw(f, (size_t)j, f->w[j]) * f->w[j] * (1.0 - f->w[j]);
      for (size_t i = 0; i < f->m; i++)
        col[i] *= s;
    }
  }
  return 0;
}

static const char *lm_info_text(int info)
{
  switch (info) {
  case 1: return "converged: relative reduction of the sum of squares below ftol";
  case 2: return "converged: relative change of the parameters below xtol";
  case 3: return "converged: sum of squares and parameters within ftol and xtol";
  case 4: return "converged: residuals orthogonal to the Jacobian columns";
  case 5: return "stopped: function evaluation limit reached";
  case 6: return "stopped: ftol too small, no further reduction possible";
  case 7: return "stopped: xtol too small, no further improvement possible";
  case 8: return "stopped: gtol too small";
  default: return "stopped";
  }
}

/* Covariance from the sensitivity Jacobian at w; ssr the cost there. */
static int covariance(struct fit *f, const double *w, double ssr, struct hsu_calib_result *out,
                      struct sim_err *err)
{
  size_t m = f->m, p = f->p;
  int rc = -1;
  double *J = malloc(m * p * sizeof *J); /* column-major m x p */
  double *A = malloc(m * p * sizeof *A); /* row-major copy for LAPACKE */
  double s[HSU_CALIB_MAX_FREE], c[HSU_CALIB_MAX_FREE];
  double vt[HSU_CALIB_MAX_FREE * HSU_CALIB_MAX_FREE], superb[HSU_CALIB_MAX_FREE];
  double cs[HSU_CALIB_MAX_FREE * HSU_CALIB_MAX_FREE];
  if (!J || !A) {
    sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the covariance");
    goto cleanup;
  }
  if (f->jlast_ok && f->jlast_errcon && !memcmp(w, f->jlast_w, p * sizeof *w))
    memcpy(J, f->jlast, m * p * sizeof *J);
  else if (jacobian_p(f, w, 1, J)) {
    if (err)
      *err = f->ferr;
    goto cleanup;
  }
  for (size_t j = 0; j < p; j++) {
    const double *col = J + j * m;
    double norm = 0;
    for (size_t i = 0; i < m; i++)
      norm += col[i] * col[i];
    c[j] = sqrt(norm);
  }
  int zero_col = 0;
  for (size_t j = 0; j < p; j++)
    if (!(c[j] > 0))
      zero_col = 1;
  for (size_t i = 0; i < m; i++)
    for (size_t j = 0; j < p; j++)
      A[i * p + j] = c[j] > 0 ? J[j * m + i] / c[j] : 0.0;
  lapack_int info = LAPACKE_dgesvd(LAPACK_ROW_MAJOR, 'N', 'A', (lapack_int)m, (lapack_int)p, A,
                                   (lapack_int)p, s, NULL, 1, vt, (lapack_int)p, superb);
  if (info != 0) {
    sim_err_set(err, SIM_E_INTERNAL, NULL, "SVD of the Jacobian failed (LAPACK info %d)",
                (int)info);
    goto cleanup;
  }
  int rank = 0;
  for (size_t k = 0; k < p; k++)
    if (s[k] > 1e-10 * s[0])
      rank++;
  out->rank = rank;
  out->condition = rank == (int)p ? s[0] / s[p - 1] : INFINITY;
  /* cs = V S^-2 V^T (scaled coordinates), rows of vt are the right singular vectors */
  for (size_t j = 0; j < p; j++)
    for (size_t k = 0; k < p; k++) {
      double sum = 0;
      for (int q = 0; q < rank; q++)
        sum += vt[(size_t)q * p + j] * vt[(size_t)q * p + k] / (s[q] * s[q]);
      cs[j * p + k] = sum;
    }
  double sigma2 = ssr / (double)(m - p);
  out->sigma = sqrt(sigma2);
  out->has_errors = rank == (int)p && !zero_col;
  for (size_t j = 0; j < p; j++) {
    out->standard_error[j] = out->has_errors ? sqrt(sigma2 * cs[j * p + j]) / c[j] : NAN;
    for (size_t k = 0; k < p; k++) {
      double d = sqrt(cs[j * p + j] * cs[k * p + k]);
      out->correlation[j * p + k] = d > 0 ? cs[j * p + k] / d : (j == k ? 1.0 : 0.0);
    }
  }
  rc = 0;
cleanup:
  free(J);
  free(A);
  return rc;
}

void hsu_calib_result_free(struct hsu_calib_result *r)
{
  if (!r)
    return;
  free(r->record_before);
  free(r->record_after);
  r->record_before = r->record_after = NULL;
  r->nrec = 0;
}

/* ---- hsu_calibrate, in its steps */

/* The free parameters: checks, the start moved inside its bounds (MODEL 5), the maps' a and b,
 * out->start. Returns 0 or -1 (err). */
static int setup_free(struct fit *f, const struct hsu_params *start,
                      const struct hsu_calib_free *free_params, size_t nfree,
                      struct hsu_calib_result *out, struct sim_err *err)
{
  for (size_t j = 0; j < nfree; j++) {
    const struct hsu_calib_free *q = &free_params[j];
    const char *name = hsu_param_name(q->param);
    char field[64] = "/free"; /* a valve's name holds '/': escaped (RFC 6901) */
    sim_ptr_append(field, sizeof field, name ? name : "?");
    if (!name)
      return sim_err_set(err, SIM_E_INVALID, "/free",
                         "free parameter %zu is not a real-valued unit parameter", j);
    for (size_t k = 0; k < j; k++)
      if (free_params[k].param == q->param)
        return sim_err_set(err, SIM_E_INVALID, field, "%s is listed twice", name);
    if (!isfinite(q->lower) || !isfinite(q->upper) || !(q->lower < q->upper))
      return sim_err_set(err, SIM_E_INVALID, field,
                         "bounds [%.6g, %.6g] must be finite with lower < upper", q->lower,
                         q->upper);
    double v = *hsu_param_ref(&f->cur, q->param);
    if (!(v >= q->lower && v <= q->upper))
      return sim_err_set(err, SIM_E_INVALID, field,
                         "the starting value %.6g of %s must lie within its bounds "
                         "[%.6g, %.6g]",
                         v, name, q->lower, q->upper);
    /* a start on a bound is moved inside (MODEL 5): the logistic map reaches a bound only at
     * u = -+infinity */
    double nudge = HSU_CALIB_BOUND_NUDGE * (q->upper - q->lower);
    if (v <= q->lower)
      v = q->lower + nudge;
    else if (v >= q->upper)
      v = q->upper - nudge;
    *hsu_param_ref(&f->cur, q->param) = v;
    f->param[j] = q->param;
    for (int side = 0; side < 2; side++) {
      struct hsu_params t = *start;
      *hsu_param_ref(&t, q->param) = side ? q->upper : q->lower;
      struct sim_err e;
      if (hsu_params_check(&t, &e))
        return sim_err_set(err, SIM_E_INVALID, field, "%s bound %.6g is not a valid value: %s",
                           side ? "upper" : "lower", side ? q->upper : q->lower, e.text);
    }
    f->logscale[j] = q->lower > 0;
    f->a[j] = f->logscale[j] ? log(q->lower) : q->lower;
    f->b[j] = (f->logscale[j] ? log(q->upper) : q->upper) - f->a[j];
    out->start[j] = v;
  }
  out->nfree = nfree;
  return 0;
}

/* The records: analysed windows, weights, the residual count f->m and the failed run's
 * penalty; *nmax the longest record. Returns 0 or -1 (err). */
static int setup_records(struct fit *f, const struct hsu_calib_options *opt, size_t *nmax,
                         struct sim_err *err)
{
  const struct hsu_record *recs = f->recs;
  size_t nrec = f->nrec;
  f->first = calloc(nrec, sizeof *f->first);
  f->end = calloc(nrec, sizeof *f->end);
  f->weight = calloc(nrec, sizeof *f->weight);
  if (!f->first || !f->end || !f->weight)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the calibration");
  int weighting = opt ? opt->weighting : HSU_CALIB_WEIGHT_FORCE;
  if (weighting != HSU_CALIB_WEIGHT_FORCE && weighting != HSU_CALIB_WEIGHT_RANGE)
    return sim_err_set(err, SIM_E_INVALID, "/weighting", "unknown weighting %d", weighting);
  double fabsmax = 0;
  *nmax = 0;
  for (size_t k = 0; k < nrec; k++) {
    if (hsu_record_window(&recs[k], &f->first[k], &f->end[k], err)) {
      char pre[32];
      snprintf(pre, sizeof pre, "/records/%zu", k);
      sim_err_prefix(err, pre);
      return -1;
    }
    f->m += f->end[k] - f->first[k];
    if (recs[k].n > *nmax)
      *nmax = recs[k].n;
    double lo = INFINITY, hi = -INFINITY;
    for (size_t i = f->first[k]; i < f->end[k]; i++) {
      lo = fmin(lo, recs[k].force[i]);
      hi = fmax(hi, recs[k].force[i]);
    }
    if (!(hi > lo)) {
      char pre[48];
      snprintf(pre, sizeof pre, "/records/%zu/force", k);
      return sim_err_set(err, SIM_E_INVALID, pre,
                         "the force is constant over the analysed cycles");
    }
    f->weight[k] = weighting == HSU_CALIB_WEIGHT_RANGE ? 1.0 / (hi - lo) : 1.0;
    fabsmax = fmax(fabsmax, fmax(fabs(lo), fabs(hi)) * f->weight[k]);
  }
  if (f->m <= f->p)
    return sim_err_set(err, SIM_E_INVALID, "/records",
                       "%zu analysed samples cannot determine %zu free parameters", f->m, f->p);
  if (f->m > (size_t)0x7fffffff)
    return sim_err_set(err, SIM_E_LIMIT, "/records", "too many analysed samples (%zu)", f->m);
  f->penalty = 10.0 * fabsmax;
  return 0;
}

/* The model at the start (`before`, per record into out->record_before). Returns 0 or -1. */
static int validate_before(struct fit *f, struct hsu_validation *v0,
                           struct hsu_calib_result *out, struct sim_err *err)
{
  if (hsu_validate(&f->cur, f->recs, f->nrec, &f->sub, v0, err)) {
    if (err && err->field[0] == '/' && err->field[1] >= '0' && err->field[1] <= '9') {
      char tmp[sizeof err->field];
      snprintf(tmp, sizeof tmp, "/records%.80s", err->field);
      memcpy(err->field, tmp, sizeof tmp);
    }
    return -1;
  }
  out->before = v0->overall;
  f->runs += (long)f->nrec;
  out->record_before = malloc(f->nrec * sizeof *out->record_before);
  out->record_after = malloc(f->nrec * sizeof *out->record_after);
  if (!out->record_before || !out->record_after)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the calibration");
  out->nrec = f->nrec;
  for (size_t k = 0; k < f->nrec; k++)
    out->record_before[k] = v0->rec[k].metrics;
  return 0;
}

/* lmder's arrays (the doubles carved from the fit's block, setup_work) */
struct lm_work {
  double *u, *fvec, *fjac, *qtf, *wa1, *wa2, *wa3, *wa4, *diag;
  int ipvt[HSU_CALIB_MAX_FREE];
};

/* The fit's scratch (longest record nmax) and lmder's arrays, the start's residuals (from the
 * `before` run v0) as the cache of lmder's first evaluation, u at the start. Returns 0 or -1. */
static int setup_work(struct fit *f, struct lm_work *L, size_t nmax,
                      const struct hsu_validation *v0, const struct hsu_calib_result *out,
                      struct sim_err *err)
{
  size_t m = f->m, n = f->p;
  /* every double array of the fit and of lmder in one block, in this order and size */
  double **arr[] = {&f->fbuf,    &f->dbuf, &f->w,   &f->wt,  &f->rt,  &f->jlast,
                    &f->cache_w, &f->cache_r, &L->u, &L->diag, &L->qtf, &L->wa1,
                    &L->wa2,     &L->wa3,  &L->fvec, &L->wa4, &L->fjac};
  const size_t len[] = {nmax, nmax * n, n, n, m, m * n, n, m, n, n, n, n, n, n, m, m, m * n};
  size_t total = 0;
  for (size_t a = 0; a < sizeof len / sizeof len[0]; a++)
    total += len[a];
  f->block = malloc(total * sizeof *f->block);
  if (!f->block)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the calibration");
  for (size_t a = 0, off = 0; a < sizeof len / sizeof len[0]; off += len[a], a++)
    *arr[a] = f->block + off;
  for (size_t k = 0, off = 0; k < f->nrec; k++)
    for (size_t i = f->first[k]; i < f->end[k]; i++)
      f->cache_r[off++] = (v0->rec[k].force_model[i] - f->recs[k].force[i]) * f->weight[k];
  f->have_cache = 1;
  f->evaluations = 1;
  /* the start, as lmder will see it after the round trip through u (for the cache) */
  for (size_t j = 0; j < n; j++) {
    double w0 = p_to_w(f, j, out->start[j]);
    f->cache_w[j] = w0;
    L->u[j] = log(w0 / (1.0 - w0));
    L->diag[j] = 1.0;
  }
  return 0;
}

/* MODEL 5's test with the model itself: the cost at p +- one standard error, parameter by
 * parameter (clipped to the bounds), around the answer wsol of cost ssr. Returns 1 with the
 * lowest such point in wbest if one is lower than ssr, 0 if none is, -1 if the fit must stop
 * (err). */
static int probes(struct fit *f, const double *wsol, double ssr, struct hsu_calib_result *out,
                  double *wbest, struct sim_err *err)
{
  double best = ssr;
  int lower = 0;
  for (size_t j = 0; j < f->p; j++)
    for (int side = -1; side <= 1; side += 2) {
      double pv = out->value[j] + side * out->standard_error[j];
      pv = fmin(fmax(pv, f->fr[j].lower), f->fr[j].upper);
      if (pv == out->value[j])
        continue;
      memcpy(f->wt, wsol, f->p * sizeof *wsol);
      f->wt[j] = fmin(fmax(p_to_w(f, j, pv), 0.0), 1.0);
      out->probes++;
      int prc = residuals(f, f->wt, f->rt);
      if (prc < 0) {
        if (err)
          *err = f->ferr;
        return -1;
      }
      if (prc > 0)
        continue; /* the model fails there: not a lower cost */
      double sp = 0;
      for (size_t i = 0; i < f->m; i++)
        sp += f->rt[i] * f->rt[i];
      if (sp < best) {
        best = sp;
        memcpy(wbest, f->wt, f->p * sizeof *wbest);
        lower = 1;
      }
    }
  return lower;
}

/* lmder from L->u, the covariance at its answer and the probes, restarting from a lower probe
 * (at most HSU_CALIB_RESTARTS times); fills out's values, errors, termination, *ssr and
 * *info. Returns 0 or -1 (err). */
static int solve(struct fit *f, struct lm_work *L, double ftol, double xtol, double gtol,
                 struct hsu_calib_result *out, double *ssr, int *info, struct sim_err *err)
{
  int m = (int)f->m, n = (int)f->p, nfev = 0, njev = 0;
  for (;;) {
    *info = lmder(lm_fcn, f, m, n, L->u, L->fvec, L->fjac, m, ftol, xtol, gtol,
                  10 * f->max_iter + 10, L->diag, 2, 0.5, 0, &nfev, &njev, L->ipvt, L->qtf,
                  L->wa1, L->wa2, L->wa3, L->wa4);
    if (f->fatal) {
      if (err)
        *err = f->ferr;
      return -1;
    }
    if (*info == 0)
      return sim_err_set(err, SIM_E_INTERNAL, NULL, "lmder rejected its arguments");
    /* the solution: lmder returns x and fvec of the best point (MINPACK's contract) */
    *ssr = 0;
    for (size_t j = 0; j < f->p; j++) {
      f->w[j] = 1.0 / (1.0 + exp(-L->u[j]));
      out->value[j] = w_to_p(f, j, f->w[j]);
    }
    for (size_t i = 0; i < f->m; i++)
      *ssr += L->fvec[i] * L->fvec[i];
    double wsol[HSU_CALIB_MAX_FREE], wbest[HSU_CALIB_MAX_FREE];
    memcpy(wsol, f->w, f->p * sizeof *wsol);
    if (covariance(f, wsol, *ssr, out, err))
      return -1;
    out->lm_termination = f->hit_limit ? "max_iterations reached" : lm_info_text(*info);
    if (!out->has_errors) {
      out->converged = 0;
      out->termination = "stopped: the Jacobian is rank deficient, so the one-standard-error "
                         "test of the minimum is not defined";
      return 0;
    }
    int lower = probes(f, wsol, *ssr, out, wbest, err);
    if (lower < 0)
      return -1;
    if (!lower) {
      out->converged = 1;
      out->termination = "converged: no step of one standard error in any parameter lowers "
                         "the cost";
      return 0;
    }
    if (f->hit_limit || out->restarts >= HSU_CALIB_RESTARTS) {
      out->converged = 0;
      out->termination = f->hit_limit ? "stopped: max_iterations reached, and a step of one "
                                        "standard error still lowers the cost"
                                      : "stopped: a step of one standard error still lowers "
                                        "the cost after the restarts";
      return 0;
    }
    out->restarts++;
    for (size_t j = 0; j < f->p; j++) {
      double wj = fmin(fmax(wbest[j], 1e-9), 1.0 - 1e-9); /* u finite */
      L->u[j] = log(wj / (1.0 - wj));
    }
  }
}

/* at_bound, relative standard errors, the largest correlations and the poorly determined
 * flags (HSU_CALIB_WARN_RSE, HSU_CALIB_WARN_CORR) of the answer. */
static void flag_parameters(const struct fit *f, struct hsu_calib_result *out)
{
  size_t nfree = f->p;
  for (size_t j = 0; j < nfree; j++) {
    out->at_bound[j] = f->w[j] < HSU_CALIB_DW || f->w[j] > 1.0 - HSU_CALIB_DW;
    out->poorly_determined[j] = 0;
    out->corr_partner[j] = -1;
    out->max_correlation[j] = 0.0;
    if (!out->has_errors)
      continue;
    double rse = out->standard_error[j] / fabs(out->value[j]);
    out->relative_standard_error[j] = rse;
    if (!(rse <= HSU_CALIB_WARN_RSE))
      out->poorly_determined[j] |= HSU_CALIB_POOR_RSE;
    for (size_t k = 0; k < nfree; k++) {
      double c = fabs(out->correlation[j * nfree + k]);
      if (k != j && c > out->max_correlation[j]) {
        out->max_correlation[j] = c;
        out->corr_partner[j] = (int)k;
      }
    }
    if (out->max_correlation[j] > HSU_CALIB_WARN_CORR)
      out->poorly_determined[j] |= HSU_CALIB_POOR_CORR;
  }
}

static void fit_free(struct fit *f)
{
  free(f->first);
  free(f->end);
  free(f->weight);
  free(f->block);
}

int hsu_calibrate(const struct hsu_params *start, const struct hsu_calib_free *free_params,
                  size_t nfree, const struct hsu_record *recs, size_t nrec,
                  const struct hsu_calib_options *opt, const struct sim_control *ctl,
                  struct hsu_calib_result *out, struct sim_err *err)
{
  if (!out)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_calibrate: no output");
  memset(out, 0, sizeof *out);
  if (!start || !recs || nrec == 0)
    return sim_err_set(err, SIM_E_INVALID, "/records", "at least one record is needed");
  if (nfree == 0 || !free_params)
    return sim_err_set(err, SIM_E_INVALID, "/free", "at least one free parameter is needed");
  if (hsu_calib_check_unit(start, nfree, err))
    return -1;
  struct fit f;
  memset(&f, 0, sizeof f);
  f.cur = *start;
  f.fr = free_params;
  f.p = nfree;
  f.recs = recs;
  f.nrec = nrec;
  f.ctl = ctl;
  if (ctl)
    f.sub = *ctl;
  f.sub.progress = NULL;
  f.sub.progress_ud = NULL;
  /* the calibration's tolerances (header): the caller's, else HSU_CALIB_RTOL with the absolute
   * tolerances following it (atol_scale 0), the same for hsu_run and the sensitivity driver */
  if (f.sub.rtol == 0.0)
    f.sub.rtol = HSU_CALIB_RTOL;
  f.jac_cost = -1.0;
  f.max_iter = opt && opt->max_iterations > 0 ? opt->max_iterations : 50;
  double ftol = opt && opt->ftol > 0 ? opt->ftol : 1e-8;
  double xtol = opt && opt->xtol > 0 ? opt->xtol : 1e-10;
  if (setup_free(&f, start, free_params, nfree, out, err))
    return -1;

  int rc = -1, info = 0;
  size_t nmax = 0;
  double ssr = 0;
  struct lm_work L;
  struct hsu_validation v0, v1;
  memset(&L, 0, sizeof L);
  memset(&v0, 0, sizeof v0);
  memset(&v1, 0, sizeof v1);
  if (setup_records(&f, opt, &nmax, err))
    goto cleanup;
  out->residuals = f.m;
  if (validate_before(&f, &v0, out, err) || setup_work(&f, &L, nmax, &v0, out, err))
    goto cleanup;
  f.expected = (double)(f.max_iter < 15 ? f.max_iter : 15) * (double)(nfree + 1) + 2.0 * nfree;
  /* the stopping rule's bounds (header): gtol a fifth of the one-standard-error cosine,
   * ftol a hundredth of a standard error's cost change */
  double dof = (double)(f.m - nfree);
  double gtol = 0.2 / sqrt(dof);
  if (!(opt && opt->ftol > 0))
    ftol = 1e-2 / dof;
  if (solve(&f, &L, ftol, xtol, gtol, out, &ssr, &info, err))
    goto cleanup;
  out->info = info;
  out->iteration_limit = f.hit_limit;
  out->iterations = f.njev;
  out->sensitivity_runs = f.sens_runs;
  flag_parameters(&f, out);
  out->cost = ssr;
  out->fitted = *start;
  for (size_t j = 0; j < nfree; j++)
    *hsu_param_ref(&out->fitted, free_params[j].param) = out->value[j];
  if (hsu_validate(&out->fitted, recs, nrec, &f.sub, &v1, err))
    goto cleanup;
  f.runs += (long)nrec;
  out->after = v1.overall;
  for (size_t k = 0; k < nrec; k++)
    out->record_after[k] = v1.rec[k].metrics;
  out->evaluations = f.evaluations;
  out->model_runs = f.runs;
  if (ctl && ctl->progress)
    ctl->progress(ctl->progress_ud, 1.0);
  rc = 0;
cleanup:
  if (rc != 0)
    hsu_calib_result_free(out);
  hsu_validation_free(&v0);
  hsu_validation_free(&v1);
  fit_free(&f);
  return rc;
}
