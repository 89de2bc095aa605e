/*
 * ride_solve.c - time integration of the half-vehicle (ride_model.c) with CVODE.
 *
 * Newton iterations with the analytic Jacobian of ride_model_jac. hsu stations (stiff): BDF,
 * the Newton matrices factored by their block structure (ride_linsol.c); torsion_bar and
 * hsu_polynomial (not stiff): Adams-Moulton, SUNDIALS' dense LU. (Fixed-point iterations for
 * the non-stiff case took 13 % more steps and no less time.) Output
 * samples t_k = k/rate: CVODE runs in normal mode to each t_k and returns its solution there
 * (its own interpolating polynomial of the current order, accurate to the tolerances); the
 * step size is bounded by 10 sample intervals so that no road feature between samples is
 * stepped over. At every road breakpoint (a wheel reaching the road start, a bump edge, a
 * profile end, a sine_time wheel starting) the integration stops exactly there and restarts
 * (CVodeReInit), so the kink in the input does not pollute the multistep history.
 * For hsu stations the chamber and gas volumes are root functions (stroke_exceeded, MODEL 3),
 * placed at RIDE_VOL_EPS of each charge volume.
 * CVODE runs in the core's one session (sim_cvode.h: setup, the Jacobian's finiteness check,
 * cancel, deadline, progress, statistics over the restarts, the run-time errors); this file
 * keeps the vehicle's part: tolerances, breakpoints, the classification of a failure by the
 * state (a volume used up, a pressure at zero, the state CVODE's error test blames).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "sim_cvode.h"
#include "ride_impl.h"

#define RIDE_MAX_BREAKPOINTS (4 * RIDE_MAX_STATIONS)
/* stroke_exceeded roots sit at this fraction of each chamber's charge volume, not at zero:
 * the RHS refuses volumes <= 0, so no accepted step can cross zero itself, and CVODE spent
 * 200000 shrinking steps (2.5 s) creeping towards it; with the root just above zero the
 * crossing is an accepted step (1000 steps). The reported time is the root's; the volume
 * left, 1e-9 of the charge, empties within ~1e-9 s at the rates seen there. */
#define RIDE_VOL_EPS 1e-9
/* states of the largest vehicle: the mechanical ones and every station's unit states */
#define RIDE_MAX_NEQ (2 * RIDE_MAX_DOF + HSU_MAX_NSTATE * RIDE_MAX_STATIONS)
_Static_assert(3 * RIDE_MAX_STATIONS <= HSU_CV_MAX_ROOTS, "a root per volume of every station");

struct solve_ud {
  const struct ride_model *m;
  double rtol;       /* current relative tolerance */
  const double *atol;/* absolute tolerances, neq */
};

/* Error weights ewt_i = 1/(rtol |y_i| + atol_i), CVODE's own rule, with an rtol that may
 * change during the run (calling CVodeSVtolerances after the first step is not supported:
 * it drops the weight function's data pointer). */
static int f_ewt(N_Vector y, N_Vector ewt, void *ud)
{
  const struct solve_ud *u = ud;
  const double *yv = N_VGetArrayPointer(y);
  double *w = N_VGetArrayPointer(ewt);
  for (int j = 0; j < u->m->neq; j++) {
    double d = u->rtol * fabs(yv[j]) + u->atol[j];
    if (!(d > 0.0))
      return -1;
    w[j] = 1.0 / d;
  }
  return 0;
}

static int f_rhs(sunrealtype t, N_Vector y, N_Vector yd, void *ud)
{
  const struct solve_ud *u = ud;
  return ride_model_rhs(u->m, t, N_VGetArrayPointer(y), N_VGetArrayPointer(yd), NULL);
}

static int f_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *ud, N_Vector t1,
                 N_Vector t2, N_Vector t3)
{
  const struct solve_ud *u = ud; /* CVODE zeroes J before the call */
  ride_model_jac(u->m, t, N_VGetArrayPointer(y), SUNDenseMatrix_Data(J),
                 (int)SUNDenseMatrix_Rows(J));
  return 0;
}

/* Reference volume of chamber c (0 upper, 1 lower, 2 gas) of station i: its charge volume. */
static double ref_volume(const struct ride_model *m, int i, int c)
{
  const struct hsu_params *p = &m->unit[i];
  return c == 0 ? p->upper_chamber_volume : c == 1 ? p->lower_chamber_volume : p->gas_volume;
}

static int f_root(sunrealtype t, N_Vector y, sunrealtype *g, void *ud)
{
  const struct solve_ud *u = ud;
  ride_model_volumes(u->m, N_VGetArrayPointer(y), g);
  for (int j = 0; j < 3 * u->m->n; j++)
    g[j] -= RIDE_VOL_EPS * ref_volume(u->m, j / 3, j % 3);
  return 0;
}

/* After a failure, names the volume that ran out (if one did) at state y. */
static int stroke_from_state(const struct ride_model *m, const double *y, double t,
                             struct sim_err *err)
{
  if (m->type != RIDE_SUSP_HSU)
    return 0;
  double g[3 * RIDE_MAX_STATIONS];
  ride_model_volumes(m, y, g);
  for (int i = 0; i < m->n; i++)
    for (int c = 0; c < 3; c++) {
      /* a volume below 0.1 % of its static value counts as used up */
      if (g[3 * i + c] <= 1e-3 * ref_volume(m, i, c))
        return sim_cv_error(err, SIM_E_STROKE, t, i + 1, c,
                            "stroke exceeded at station %d: %s volume used up at t = %g s", i + 1,
                            sim_cv_chamber[c], t);
    }
  return 0;
}

/* The state CVODE's error test blames at a failure (MODEL 6.4: a failure names the station
 * and the state): the component with the largest weighted local error estimate. Writes its
 * name ("zb", "station 3 wheel velocity", "station 2 p1", ...) and returns its station
 * (1-based, 0 for the body). */
static int blamed_state(const struct ride_model *m, void *mem, N_Vector like, char *buf,
                        size_t n)
{
  static const char *const unit_states[HSU_MAX_NSTATE] = {
      "floating-piston position x", "floating-piston velocity", "p1 (lower chamber)",
      "p2 (upper chamber)", "gas temperature"};
  snprintf(buf, n, "unknown state");
  N_Vector e = N_VClone(like), w = N_VClone(like);
  int station = 0;
  if (e && w && CVodeGetEstLocalErrors(mem, e) == CV_SUCCESS &&
      CVodeGetErrWeights(mem, w) == CV_SUCCESS) {
    const double *ev = N_VGetArrayPointer(e), *wv = N_VGetArrayPointer(w);
    int best = 0, nd = m->ndof;
    double bv = -1.0;
    for (int i = 0; i < m->neq; i++)
      if (fabs(ev[i] * wv[i]) > bv) {
        bv = fabs(ev[i] * wv[i]);
        best = i;
      }
    int j = best < 2 * nd ? best % nd : 0;
    const char *kind = best < nd ? "displacement" : "velocity";
    if (best >= 2 * nd) {
      station = (best - 2 * nd) / m->nu + 1;
      snprintf(buf, n, "station %d unit %s", station, unit_states[(best - 2 * nd) % m->nu]);
    } else if (j < 2) {
      snprintf(buf, n, "body %s %s", j ? "pitch" : "bounce", kind);
    } else {
      station = j - 1;
      snprintf(buf, n, "station %d wheel %s", station, kind);
    }
  }
  if (e)
    N_VDestroy(e);
  if (w)
    N_VDestroy(w);
  return station;
}

int ride_integrate(const struct ride_model *m, double rate, size_t nsamples, size_t k_first,
                   double settle_rtol, const struct sim_control *ctl, ride_sample_fn sample, void *ud,
                   struct sim_solver_stats *st, struct sim_err *err)
{
  /* linear vehicles: exact discretisation (ride_lti.c), unless the road is too fast for it */
  if (ride_lti_applicable(m, ctl)) {
    int lrc = ride_lti_integrate(m, rate, nsamples, k_first, ctl, sample, ud, st, err);
    if (lrc <= 0)
      return lrc;
  }
  int rc = ride_integrate_cvode(m, rate, nsamples, k_first, settle_rtol, ctl, sample, ud, st, err);
  st->method = "cvode";
  return rc;
}

/* One CVODE integration of the vehicle: the session, the absolute tolerances, the road
 * breakpoints still ahead. */
struct ride_cv {
  struct sim_cv s;
  struct solve_ud u;
  double atol[RIDE_MAX_NEQ];  /* absolute tolerances, the states' units */
  double bp[RIDE_MAX_BREAKPOINTS]; /* s */
  int nbp, ib;                /* breakpoints, the next one */
  double t_end;               /* s */
};

/* The hsu vehicle's linear solver: the block solver, the Newton matrix's copy and scale-add on
 * its structural nonzeros (ride_linsol.c). */
static SUNLinearSolver block_ls(const void *m, SUNMatrix A, SUNContext ctx)
{
  return ride_block_matrix(A, m) ? NULL : ride_block_linsol_new(m, ctx);
}

/* The absolute tolerances of every state at the scale ascale (RIDE_ATOL_*, ride_impl.h). */
static void ride_atol(const struct ride_model *m, double ascale, double *av)
{
  const int nd = m->ndof, hsu = m->type == RIDE_SUSP_HSU;
  for (int j = 0; j < nd; j++) {
    av[j] = (hsu ? RIDE_ATOL_HSU_X : RIDE_ATOL_LINEAR_X) * ascale;      /* m, rad */
    av[nd + j] = (hsu ? RIDE_ATOL_HSU_V : RIDE_ATOL_LINEAR_V) * ascale; /* m/s, rad/s */
  }
  for (int i = 0; i < (hsu ? m->n : 0); i++) {
    double *a = av + ride_unit_offset(m, i);
    a[0] = RIDE_ATOL_UNIT_X * ascale;                /* x, m */
    a[1] = RIDE_ATOL_UNIT_V * ascale;                /* dx/dt, m/s */
    a[2] = a[3] = RIDE_ATOL_UNIT_P * m->P0[i] * ascale; /* p1, p2, Pa */
    if (m->nu > 4)
      a[4] = RIDE_ATOL_UNIT_T * ascale;              /* thermal gas T, K */
  }
}

/* Opens the session from the static equilibrium: tolerances (into st), method, step bound,
 * linear solver, volume roots, the first stop time. Returns 0 or -1 (err). */
static int ride_open(struct ride_cv *c, const struct ride_model *m, double rate, size_t nsamples,
                     size_t k_first, double settle_rtol, const struct sim_control *ctl,
                     struct sim_solver_stats *st, struct sim_err *err)
{
  const int hsu = m->type == RIDE_SUSP_HSU;
  /* Default tolerances (RIDE_RTOL_*, RIDE_ATOL_*: ride_impl.h says how they were chosen);
   * ctl->rtol, atol_scale and tol_factor override (sim_tolerances). */
  double rtol, ascale, y0[RIDE_MAX_NEQ];
  if (sim_tolerances(ctl, hsu ? RIDE_RTOL_HSU : RIDE_RTOL_LINEAR, &rtol, &ascale, err))
    return -1;
  if (ctl && ctl->tol_factor > 0.0)
    settle_rtol *= ctl->tol_factor;
  st->rtol = rtol;
  st->atol_scale = ascale;
  c->t_end = (double)(nsamples - 1) / rate;
  c->nbp = m->road ? ride_road_breakpoints(m->road, m->l, m->n, c->t_end, c->bp,
                                           RIDE_MAX_BREAKPOINTS)
                   : 0;
  c->u.m = m;
  c->u.atol = c->atol;
  c->u.rtol = (k_first > 0 && settle_rtol > rtol) ? settle_rtol : rtol;
  ride_atol(m, ascale, c->atol);
  ride_model_initial(m, y0);
  /* the mechanical vehicle is not stiff (fastest mode ~ 11 Hz, damping rates ~ 100 1/s):
   * Adams (orders up to 12) takes about half the steps of BDF at the same tolerance; the
   * hsu units' oil compressibility and orifice make their vehicle stiff: BDF of order <= 3.
   * The floating pistons' ~806 Hz mode (damping ratio 0.06) sits where BDF4-5 are barely
   * stable, and at the tolerances of MODEL 5 CVODE kept cutting the step there: on
   * bench_core_ride's 20 s sine road order <= 5 took 142,350 steps, order <= 3 62,611
   * (order <= 2: 178,808; stability-limit detection with order 5: 101,982); the validation
   * matrix's hsu frequency responses 891k -> 312k steps, worst member 2.9e-4.
   * Newton iterations with the analytic Jacobian; hsu: the block-structured direct solver.
   * The step is bounded by 10 sample intervals (file header). */
  struct sim_cv_setup o = {.neq = m->neq, .lmm = hsu ? CV_BDF : CV_ADAMS,
                           .max_order = hsu ? 3 : 0, .max_steps = 200000,
                           .max_step = 10.0 / rate, .y0 = y0, .rhs = f_rhs, .jac = f_jac,
                           .ewt = f_ewt, .nroots = hsu ? 3 * m->n : 0,
                           .root = f_root, .linsol = hsu ? block_ls : NULL, .linsol_arg = m,
                           .ud = &c->u};
  if (sim_cv_open(&c->s, &o, ctl, err))
    return -1;
  return sim_cv_ok(&c->s, CVodeSetStopTime(c->s.mem, c->nbp > 0 ? c->bp[0] : c->t_end),
                   "CVodeSetStopTime", err);
}

/* The error of a failed CVode call at the state s->y: a volume that ran out is a stroke
 * error, a chamber pressure at zero (entrained air) invalid_pressure, anything else a solver
 * failure naming the state CVODE's error test blames. */
static int ride_fail(const struct ride_cv *c, int flag, double tk, struct sim_err *err)
{
  const struct ride_model *m = c->u.m;
  const double *yv = N_VGetArrayPointer(c->s.y);
  sunrealtype tc = tk;
  if (CVodeGetCurrentTime(c->s.mem, &tc) != CV_SUCCESS)
    tc = tk;
  if (stroke_from_state(m, yv, tc, err))
    return -1;
  int any_p = 0;
  for (int i = 0; m->type == RIDE_SUSP_HSU && i < m->n; i++)
    if (m->unit[i].entrained_air > 0.0 &&
        (yv[ride_unit_offset(m, i) + 2] <= 0.0 || yv[ride_unit_offset(m, i) + 3] <= 0.0))
      any_p = i + 1;
  if (any_p)
    return sim_cv_error(err, SIM_E_PRESSURE, tc, any_p, -1,
                        "a chamber pressure of station %d reached zero at t = %g s", any_p, tc);
  char what[80];
  int bst = blamed_state(m, c->s.mem, c->s.y, what, sizeof what);
  return sim_cv_error(err, SIM_E_SOLVER, tc, bst, -1, "CVODE failed at t = %g s (%d) on the %s: %s",
                      tc, flag, what, sim_cv_message(&c->s));
}

/* Integrates to the sample time tk (CV_NORMAL: CVODE's interpolant there), restarting the
 * multistep method at every road breakpoint passed. Returns 0 with the state at tk in s.y, or
 * -1 (err): a volume root (stroke_exceeded), a failure (ride_fail). */
static int ride_advance(struct ride_cv *c, double tk, struct sim_err *err)
{
  for (;;) {
    sunrealtype tret;
    int flag = CVode(c->s.mem, tk, c->s.y, &tret, CV_NORMAL);
    if (flag == CV_SUCCESS)
      return 0;
    if (flag == CV_TSTOP_RETURN) {
      if (!(c->ib < c->nbp && tret >= c->bp[c->ib] * (1.0 - 1e-15)))
        return 0; /* t_end */
      /* at a breakpoint: restart the multistep method there */
      if (sim_cv_ok(&c->s, sim_cv_restart(&c->s, tret), "CVodeReInit", err) ||
          sim_cv_ok(&c->s,
                    CVodeSetStopTime(c->s.mem, c->ib + 1 < c->nbp ? c->bp[c->ib + 1] : c->t_end),
                    "CVodeSetStopTime", err))
        return -1;
      c->ib++;
      if (tret >= tk * (1.0 - 1e-15))
        return 0;
      continue;
    }
    if (flag == CV_ROOT_RETURN) {
      int rf[HSU_CV_MAX_ROOTS] = {0};
      if (sim_cv_ok(&c->s, CVodeGetRootInfo(c->s.mem, rf), "CVodeGetRootInfo", err))
        return -1;
      for (int j = 0; j < 3 * c->u.m->n; j++)
        if (rf[j])
          return sim_cv_error(err, SIM_E_STROKE, tret, j / 3 + 1, j % 3,
                              "stroke exceeded at station %d: %s volume used up at t = %g s",
                              j / 3 + 1, sim_cv_chamber[j % 3], tret);
      continue; /* a root of no interest (cannot happen with direction -1) */
    }
    return ride_fail(c, flag, tk, err);
  }
}

/* Output sample k at tk: the RHS outputs at the solution there, handed to sample(). */
static int ride_output(const struct ride_cv *c, size_t k, double tk, double *ydot,
                       ride_sample_fn sample, void *ud, struct sim_err *err)
{
  const struct ride_model *m = c->u.m;
  const double *yv = N_VGetArrayPointer(c->s.y);
  struct ride_rhs_out o;
  if (ride_model_rhs(m, tk, yv, ydot, &o) != 0) {
    if (!stroke_from_state(m, yv, tk, err))
      sim_cv_error(err, SIM_E_SOLVER, tk, 0, -1, "state outside the model's domain at t = %g s",
                   tk);
    return -1;
  }
  if (sample(ud, k, tk, yv, ydot, &o))
    return sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
  return 0;
}

int ride_integrate_cvode(const struct ride_model *m, double rate, size_t nsamples, size_t k_first,
                         double settle_rtol, const struct sim_control *ctl, ride_sample_fn sample,
                         void *ud, struct sim_solver_stats *st, struct sim_err *err)
{
  int ret = -1;
  double ydot[RIDE_MAX_NEQ];
  struct ride_cv *c = calloc(1, sizeof *c);
  memset(st, 0, sizeof *st);
  if (!c)
    return sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
  /* CVODE evaluates the road at every right-hand side: tabulated (ride_road.c) */
  if (m->road && ride_road_table_use(m->road, 1)) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory for the road's table");
    goto cleanup;
  }
  if (ride_open(c, m, rate, nsamples, k_first, settle_rtol, ctl, st, err))
    goto cleanup;
  double rtol = st->rtol;
  for (size_t k = 0; k < nsamples; k++) {
    double tk = (double)k / rate;
    /* before k_first: no output; the solver is still stopped every 64 samples so that cancel
     * and deadline are checked */
    if (k < k_first && (k & 63) != 0)
      continue;
    if (k > 0 && ride_advance(c, tk, err))
      goto cleanup;
    if (k + 64 >= k_first && k < k_first && c->u.rtol > rtol)
      c->u.rtol = rtol; /* the last stop before the output starts: full accuracy from here on */
    if (k >= k_first && ride_output(c, k, tk, ydot, sample, ud, err))
      goto cleanup;
    /* the clock every 64 samples of output (a system call's cost at 1 kHz) */
    if (sim_cv_check(&c->s, tk, k < k_first || (k & 63) == 0, err))
      goto cleanup;
    if (nsamples > 1)
      sim_cv_progress(&c->s, (double)k / (double)(nsamples - 1), k >= k_first && k + 1 == nsamples);
  }
  ret = 0;
cleanup:
  (void)sim_cv_stats(&c->s, st); /* a counter CVODE cannot report is left out */
  sim_cv_close(&c->s);
  free(c);
  if (m->road)
    ride_road_table_use(m->road, 0);
  return ret;
}
