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
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "hsu_cvode.h"
#include "ride_impl.h"

#define RIDE_MAX_BREAKPOINTS (4 * RIDE_MAX_STATIONS)
/* stroke_exceeded roots sit at this fraction of each chamber's charge volume, not at zero:
 * the RHS refuses volumes <= 0, so no accepted step can cross zero itself, and CVODE spent
 * 200000 shrinking steps (2.5 s) creeping towards it; with the root just above zero the
 * crossing is an accepted step (1000 steps). The reported time is the root's; the volume
 * left, 1e-9 of the charge, empties within ~1e-9 s at the rates seen there. */
#define RIDE_VOL_EPS 1e-9

struct solve_ud {
  const struct ride_model *m;
  double rtol;       /* current relative tolerance */
  const double *atol;/* absolute tolerances, neq */
  char msg[160];     /* last SUNDIALS message */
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
  const struct solve_ud *u = ud;
  SUNMatZero(J);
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

static void f_err(int code, const char *module, const char *function, char *msg, void *ud)
{
  struct solve_ud *u = ud;
  snprintf(u->msg, sizeof u->msg, "%s: %s", function ? function : "cvode", msg ? msg : "");
}

static double now_monotonic(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}


static const char *const chamber_names[3] = {"upper", "lower", "gas"};

/* After a failure, names the volume that ran out (if one did) at state y. */
static int stroke_from_state(const struct ride_model *m, const double *y, double t,
                             struct hsu_err *err)
{
  if (m->type != RIDE_SUSP_HSU)
    return 0;
  double g[3 * RIDE_MAX_STATIONS];
  ride_model_volumes(m, y, g);
  for (int i = 0; i < m->n; i++)
    for (int c = 0; c < 3; c++) {
      /* a volume below 0.1 % of its static value counts as used up */
      double ref = c == 0 ? m->unit[i].upper_chamber_volume
                 : c == 1 ? m->unit[i].lower_chamber_volume
                          : m->unit[i].gas_volume;
      if (g[3 * i + c] <= 1e-3 * ref) {
        hsu_err_set(err, HSU_E_STROKE, "", "stroke exceeded at station %d: %s volume used up at t = %g s",
                    i + 1, chamber_names[c], t);
        if (err) {
          err->time = t;
          err->station = i + 1;
          snprintf(err->chamber, sizeof err->chamber, "%s", chamber_names[c]);
        }
        return -1;
      }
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
                   double settle_rtol, const struct hsu_control *ctl, ride_sample_fn sample, void *ud,
                   struct hsu_solver_stats *st, struct hsu_err *err)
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

int ride_integrate_cvode(const struct ride_model *m, double rate, size_t nsamples, size_t k_first,
                         double settle_rtol, const struct hsu_control *ctl, ride_sample_fn sample,
                         void *ud, struct hsu_solver_stats *st, struct hsu_err *err)
{
  int ret = -1, flag;
  SUNContext sctx = NULL;
  N_Vector y = NULL, atol = NULL;
  SUNMatrix A = NULL;
  SUNLinearSolver LS = NULL;
  void *mem = NULL;
  double *ydot = NULL;
  struct solve_ud u = {.m = m};
  memset(st, 0, sizeof *st);
  const int neq = m->neq, nd = m->ndof;
  const int hsu = m->type == RIDE_SUSP_HSU;
  /* Default tolerances (RIDE_RTOL_*, RIDE_ATOL_*: ride_impl.h says how they were chosen);
   * ctl->rtol, atol_scale and tol_factor override (hsu_tolerances). */
  double rtol, ascale;
  if (hsu_tolerances(ctl, hsu ? RIDE_RTOL_HSU : RIDE_RTOL_LINEAR, &rtol, &ascale, err))
    return -1;
  if (ctl && ctl->tol_factor > 0.0)
    settle_rtol *= ctl->tol_factor;
  st->rtol = rtol;
  st->atol_scale = ascale;
  double t_end = (double)(nsamples - 1) / rate;
  double bp[RIDE_MAX_BREAKPOINTS];
  int nbp = m->road ? ride_road_breakpoints(m->road, m->l, m->n, t_end, bp, RIDE_MAX_BREAKPOINTS)
                    : 0;
  int ib = 0;
  double t_last_progress = -1.0;

  if (SUNContext_Create(NULL, &sctx)) {
    hsu_err_set(err, HSU_E_NOMEM, "", "cannot create the SUNDIALS context");
    goto cleanup;
  }
  y = N_VNew_Serial(neq, sctx);
  atol = N_VNew_Serial(neq, sctx);
  ydot = malloc(sizeof(double) * (size_t)neq);
  if (!y || !atol || !ydot) {
    hsu_err_set(err, HSU_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  double *yv = N_VGetArrayPointer(y), *av = N_VGetArrayPointer(atol);
  u.atol = av;
  u.rtol = (k_first > 0 && settle_rtol > rtol) ? settle_rtol : rtol;
  ride_model_initial(m, yv);
  for (int j = 0; j < nd; j++) {
    av[j] = (hsu ? RIDE_ATOL_HSU_X : RIDE_ATOL_LINEAR_X) * ascale;      /* m, rad */
    av[nd + j] = (hsu ? RIDE_ATOL_HSU_V : RIDE_ATOL_LINEAR_V) * ascale; /* m/s, rad/s */
  }
  for (int i = 0; i < (m->type == RIDE_SUSP_HSU ? m->n : 0); i++) {
    double *a = av + ride_unit_offset(m, i);
    a[0] = RIDE_ATOL_UNIT_X * ascale;                /* x, m */
    a[1] = RIDE_ATOL_UNIT_V * ascale;                /* dx/dt, m/s */
    a[2] = a[3] = RIDE_ATOL_UNIT_P * m->P0[i] * ascale; /* p1, p2, Pa */
    if (m->nu > 4)
      a[4] = RIDE_ATOL_UNIT_T * ascale;              /* thermal gas T, K */
  }
  /* the mechanical vehicle is not stiff (fastest mode ~ 11 Hz, damping rates ~ 100 1/s):
   * Adams (orders up to 12) takes about half the steps of BDF at the same tolerance; the
   * hsu units' oil compressibility and orifice make their vehicle stiff: BDF */
  mem = CVodeCreate(m->type == RIDE_SUSP_HSU ? CV_BDF : CV_ADAMS, sctx);
  if (!mem) {
    hsu_err_set(err, HSU_E_NOMEM, "", "cannot create the CVODE solver");
    goto cleanup;
  }
  if ((flag = CVodeSetErrHandlerFn(mem, f_err, &u)) != CV_SUCCESS ||
      (flag = CVodeInit(mem, f_rhs, 0.0, y)) != CV_SUCCESS ||
      (flag = CVodeWFtolerances(mem, f_ewt)) != CV_SUCCESS ||
      (flag = CVodeSetUserData(mem, &u)) != CV_SUCCESS ||
      (flag = CVodeSetMaxNumSteps(mem, 200000)) != CV_SUCCESS ||
      (flag = CVodeSetMaxStep(mem, 10.0 / rate)) != CV_SUCCESS ||
      (flag = CVodeSetStopTime(mem, nbp > 0 ? bp[0] : t_end)) != CV_SUCCESS) {
    hsu_err_set(err, HSU_E_INTERNAL, "", "CVODE setup failed (%d): %s", flag, u.msg);
    goto cleanup;
  }
  /* hsu: BDF order <= 3. The floating pistons' ~806 Hz mode (damping ratio 0.06) sits where
   * BDF4-5 are barely stable, and at the tolerances of MODEL 5 CVODE kept cutting the step
   * there: on bench_core_ride's 20 s sine road order <= 5 took 142,350 steps, order <= 3
   * 62,611 (order <= 2: 178,808; stability-limit detection with order 5: 101,982); the
   * validation matrix's hsu frequency responses 891k -> 312k steps, worst member 2.9e-4. */
  if (hsu && (flag = CVodeSetMaxOrd(mem, 3)) != CV_SUCCESS) {
    hsu_err_set(err, HSU_E_INTERNAL, "", "CVODE setup failed (%d): %s", flag, u.msg);
    goto cleanup;
  }
  /* Newton iterations with the analytic Jacobian; hsu: block-structured direct solver */
  A = SUNDenseMatrix(neq, neq, sctx);
  LS = !A ? NULL : hsu ? ride_block_linsol_new(m, sctx) : SUNLinSol_Dense(y, A, sctx);
  if (!A || !LS) {
    hsu_err_set(err, HSU_E_NOMEM, "", "cannot create the linear solver");
    goto cleanup;
  }
  if ((flag = CVodeSetLinearSolver(mem, LS, A)) != CV_SUCCESS ||
      (flag = CVodeSetJacFn(mem, f_jac)) != CV_SUCCESS) {
    hsu_err_set(err, HSU_E_INTERNAL, "", "CVODE linear solver setup failed (%d): %s", flag, u.msg);
    goto cleanup;
  }
  if (m->type == RIDE_SUSP_HSU) {
    int dir[3 * RIDE_MAX_STATIONS];
    for (int j = 0; j < 3 * m->n; j++)
      dir[j] = -1;
    if ((flag = CVodeRootInit(mem, 3 * m->n, f_root)) != CV_SUCCESS ||
        (flag = CVodeSetRootDirection(mem, dir)) != CV_SUCCESS) {
      hsu_err_set(err, HSU_E_INTERNAL, "", "CVODE root setup failed (%d): %s", flag, u.msg);
      goto cleanup;
    }
  }

  for (size_t k = 0; k < nsamples; k++) {
    double tk = (double)k / rate;
    /* before k_first: no output; the solver is still stopped every 64 samples so that cancel
     * and deadline are checked */
    if (k < k_first && (k & 63) != 0)
      continue;
    if (k > 0) {
      for (;;) {
        sunrealtype tret;
        flag = CVode(mem, tk, y, &tret, CV_NORMAL);
        if (flag == CV_SUCCESS)
          break;
        if (flag == CV_TSTOP_RETURN) {
          if (ib < nbp && tret >= bp[ib] * (1.0 - 1e-15)) {
            /* at a breakpoint: restart the multistep method there */
            (void)hsu_cvode_add_stats(mem, st); /* a counter CVODE cannot report is left out */
            if ((flag = CVodeReInit(mem, tret, y)) != CV_SUCCESS ||
                (flag = CVodeSetStopTime(mem, ib + 1 < nbp ? bp[ib + 1] : t_end)) != CV_SUCCESS) {
              hsu_err_set(err, HSU_E_INTERNAL, "", "CVODE restart failed (%d): %s", flag, u.msg);
              goto cleanup_stats;
            }
            ib++;
            if (tret >= tk * (1.0 - 1e-15))
              break;
            continue;
          }
          break; /* t_end */
        }
        if (flag == CV_ROOT_RETURN) {
          int rf[3 * RIDE_MAX_STATIONS] = {0};
          if (CVodeGetRootInfo(mem, rf) != CV_SUCCESS) {
            hsu_err_set(err, HSU_E_INTERNAL, "", "CVODE root info failed");
            goto cleanup_stats;
          }
          for (int j = 0; j < 3 * m->n; j++)
            if (rf[j]) {
              hsu_err_set(err, HSU_E_STROKE, "",
                          "stroke exceeded at station %d: %s volume used up at t = %g s",
                          j / 3 + 1, chamber_names[j % 3], tret);
              if (err) {
                err->time = tret;
                err->station = j / 3 + 1;
                snprintf(err->chamber, sizeof err->chamber, "%s", chamber_names[j % 3]);
              }
              goto cleanup_stats;
            }
          continue; /* a root of no interest (cannot happen with direction -1) */
        }
        /* failure: a volume that ran out is a stroke error, anything else a solver error */
        {
          sunrealtype tc = tk;
          if (CVodeGetCurrentTime(mem, &tc) != CV_SUCCESS)
            tc = tk;
          if (stroke_from_state(m, yv, tc, err))
            goto cleanup_stats;
          int any_p = 0;
          for (int i = 0; m->type == RIDE_SUSP_HSU && i < m->n; i++)
            if (m->unit[i].entrained_air > 0.0 &&
                (yv[ride_unit_offset(m, i) + 2] <= 0.0 || yv[ride_unit_offset(m, i) + 3] <= 0.0))
              any_p = i + 1;
          if (any_p) {
            hsu_err_set(err, HSU_E_PRESSURE, "",
                        "a chamber pressure of station %d reached zero at t = %g s", any_p, tc);
            if (err) {
              err->time = tc;
              err->station = any_p;
            }
          } else {
            char what[80];
            int bst = blamed_state(m, mem, y, what, sizeof what);
            hsu_err_set(err, HSU_E_SOLVER, "", "CVODE failed at t = %g s (%d) on the %s: %s", tc,
                        flag, what, u.msg);
            if (err) {
              err->time = tc;
              err->station = bst;
            }
          }
          goto cleanup_stats;
        }
      }
    }
    if (k + 64 >= k_first && k < k_first && settle_rtol > rtol) {
      /* the last stop before the output starts: full accuracy from here on */
      u.rtol = rtol;
    }
    if (k < k_first) {
      if (ctl && ctl->cancel && atomic_load(ctl->cancel)) {
        hsu_err_set(err, HSU_E_CANCELLED, "", "run cancelled at t = %g s", tk);
        goto cleanup_stats;
      }
      if (ctl && ctl->deadline > 0.0 && now_monotonic() > ctl->deadline) {
        hsu_err_set(err, HSU_E_TIMEOUT, "", "run passed its deadline at t = %g s", tk);
        goto cleanup_stats;
      }
      if (ctl && ctl->progress && nsamples > 1) {
        double fr = (double)k / (double)(nsamples - 1);
        if (fr - t_last_progress >= 0.01) {
          ctl->progress(ctl->progress_ud, fr);
          t_last_progress = fr;
        }
      }
      continue;
    }
    struct ride_rhs_out o;
    if (ride_model_rhs(m, tk, yv, ydot, &o) != 0) {
      if (!stroke_from_state(m, yv, tk, err)) {
        hsu_err_set(err, HSU_E_SOLVER, "", "state outside the model's domain at t = %g s", tk);
        if (err)
          err->time = tk;
      }
      goto cleanup_stats;
    }
    if (sample(ud, k, tk, yv, ydot, &o)) {
      hsu_err_set(err, HSU_E_NOMEM, "", "out of memory");
      goto cleanup_stats;
    }
    if (ctl) {
      if (ctl->cancel && atomic_load(ctl->cancel)) {
        hsu_err_set(err, HSU_E_CANCELLED, "", "run cancelled at t = %g s", tk);
        goto cleanup_stats;
      }
      if ((k & 63) == 0 && ctl->deadline > 0.0 && now_monotonic() > ctl->deadline) {
        hsu_err_set(err, HSU_E_TIMEOUT, "", "run passed its deadline at t = %g s", tk);
        goto cleanup_stats;
      }
      if (ctl->progress && nsamples > 1) {
        double fr = (double)k / (double)(nsamples - 1);
        if (fr - t_last_progress >= 0.01 || k + 1 == nsamples) {
          ctl->progress(ctl->progress_ud, fr);
          t_last_progress = fr;
        }
      }
    }
  }
  ret = 0;
cleanup_stats:
  (void)hsu_cvode_add_stats(mem, st); /* a counter CVODE cannot report is left out */
cleanup:
  CVodeFree(&mem);
  if (LS)
    SUNLinSolFree(LS);
  if (A)
    SUNMatDestroy(A);
  N_VDestroy(y);
  N_VDestroy(atol);
  free(ydot);
  if (sctx)
    SUNContext_Free(&sctx);
  return ret;
}
