/* sim_cvode.c - the core's one CVODE session and the helpers its drivers share (see
 * sim_cvode.h). */
#include "sim_cvode.h"

#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <time.h>

#include "sim_err.h"
#include "sim_nvec.h"

int sim_cvode_add_stats(void *mem, struct sim_solver_stats *st)
{
  int first = 0;
  long v;
#define ADD(get, field)                                                                       \
  do {                                                                                        \
    int f = get(mem, &v);                                                                     \
    if (f == CV_SUCCESS)                                                                      \
      st->field += v;                                                                         \
    else if (!first)                                                                          \
      first = f;                                                                              \
  } while (0)
  ADD(CVodeGetNumSteps, steps);
  ADD(CVodeGetNumRhsEvals, rhs_evaluations);
  ADD(CVodeGetNumJacEvals, jacobian_evaluations);
  ADD(CVodeGetNumLinSolvSetups, linear_setups);
  ADD(CVodeGetNumErrTestFails, error_test_failures);
  ADD(CVodeGetNumNonlinSolvIters, nonlinear_iterations);
  ADD(CVodeGetNumNonlinSolvConvFails, nonlinear_failures);
  ADD(CVodeGetNumGEvals, root_evaluations);
#undef ADD
  return first;
}

int sim_tolerances(const struct sim_control *ctl, double rtol_default, double *rtol,
                   double *ascale, struct sim_err *err)
{
  double r = (ctl && ctl->rtol != 0.0) ? ctl->rtol : rtol_default;
  double f = (ctl && ctl->tol_factor != 0.0) ? ctl->tol_factor : 1.0;
  if (!isfinite(r) || r < 1e-14 || r > 0.1)
    return sim_err_set(err, SIM_E_INVALID, "/solver/rtol", "rtol = %g must be in [1e-14, 0.1]",
                       r);
  double a = (ctl && ctl->atol_scale != 0.0) ? ctl->atol_scale : r / rtol_default;
  if (!isfinite(a) || !(a > 0.0) || a > 1e6)
    return sim_err_set(err, SIM_E_INVALID, "/solver/atol_scale",
                       "atol_scale = %g must be in (0, 1e6]", a);
  if (!isfinite(f) || !(f > 0.0) || f > 1.0 || r * f < 1e-16)
    return sim_err_set(err, SIM_E_INVALID, "/solver",
                       "tolerance factor %g on rtol %g must be in (0, 1] and keep rtol >= 1e-16",
                       f, r);
  *rtol = r * f;
  *ascale = a * f;
  return 0;
}

/* ---- the session */

const char *const sim_cv_chamber[3] = {"upper", "lower", "gas"};

/* CVODE calls these with the session as user data; they call the driver's with its own. */
static int s_rhs(sunrealtype t, N_Vector y, N_Vector yd, void *ud)
{
  struct sim_cv *s = ud;
  return s->o.rhs(t, y, yd, s->o.ud);
}

static int s_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *ud, N_Vector t1,
                 N_Vector t2, N_Vector t3)
{
  struct sim_cv *s = ud;
  int rc = s->o.jac(t, y, fy, J, s->o.ud, t1, t2, t3);
  if (rc)
    return rc;
  /* a non-finite entry (an overflow, a state at the domain's edge) would poison the Newton
   * matrix: recoverable, CVODE retries with a smaller step */
  const double *a = SUNDenseMatrix_Data(J);
  size_t n = (size_t)SUNDenseMatrix_Rows(J) * (size_t)SUNDenseMatrix_Columns(J);
  for (size_t k = 0; k < n; k++)
    if (!isfinite(a[k]))
      return 1;
  return 0;
}

static int s_ewt(N_Vector y, N_Vector ewt, void *ud)
{
  struct sim_cv *s = ud;
  return s->o.ewt(y, ewt, s->o.ud);
}

static int s_root(sunrealtype t, N_Vector y, sunrealtype *g, void *ud)
{
  struct sim_cv *s = ud;
  return s->o.root(t, y, g, s->o.ud);
}

static void s_errh(int code, const char *module, const char *function, char *msg, void *ud)
{
  struct sim_cv *s = ud;
  (void)module;
  if (code == CV_WARNING && s->sun_code < 0)
    return; /* keep the error, not a later warning */
  s->sun_code = code;
  snprintf(s->sun_msg, sizeof s->sun_msg, "%s: %s", function ? function : "cvode",
           msg ? msg : "");
}

static SUNLinearSolver dense_ls(struct sim_cv *s)
{
  return SUNLinSol_Dense(s->y, s->A, s->sctx);
}

int sim_cv_open(struct sim_cv *s, const struct sim_cv_setup *o, const struct sim_control *ctl,
                struct sim_err *err)
{
  memset(s, 0, sizeof *s);
  s->o = *o;
  s->ctl = ctl;
  s->last_progress = -1.0;
  if (SUNContext_Create(NULL, &s->sctx) != 0 || !s->sctx)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "cannot create the SUNDIALS context");
  s->y = N_VNew_Serial(o->neq, s->sctx);
  if (!s->y)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the solver state");
  sim_nvec_fast(s->y); /* CVODE's vectors are clones of y: compiled loops, the same bits */
  memcpy(N_VGetArrayPointer(s->y), o->y0, sizeof(double) * (size_t)o->neq);
  s->mem = CVodeCreate(o->lmm, s->sctx);
  s->A = SUNDenseMatrix(o->neq, o->neq, s->sctx);
  if (s->A)
    s->LS = o->linsol ? o->linsol(o->linsol_arg, s->A, s->sctx) : dense_ls(s);
  if (!s->mem || !s->A || !s->LS)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "cannot create the CVODE solver");
  int flag;
  const char *what = NULL;
#define CVSET(call)                                                                          \
  do {                                                                                       \
    if (!what && (flag = (call)) < 0)                                                        \
      what = #call;                                                                          \
  } while (0)
  CVSET(CVodeSetErrHandlerFn(s->mem, s_errh, s));
  CVSET(CVodeInit(s->mem, s_rhs, o->t0, s->y));
  CVSET(CVodeSetUserData(s->mem, s));
  CVSET(CVodeWFtolerances(s->mem, s_ewt));
  CVSET(CVodeSetLinearSolver(s->mem, s->LS, s->A));
  CVSET(CVodeSetJacFn(s->mem, s_jac));
  if (o->nroots > 0) {
    int dir[HSU_CV_MAX_ROOTS];
    for (int i = 0; i < o->nroots && i < HSU_CV_MAX_ROOTS; i++)
      dir[i] = -1; /* only a volume that falls */
    if (o->nroots > HSU_CV_MAX_ROOTS)
      return sim_err_set(err, SIM_E_INTERNAL, NULL, "%d root functions, at most %d",
                         o->nroots, HSU_CV_MAX_ROOTS);
    CVSET(CVodeRootInit(s->mem, o->nroots, s_root));
    CVSET(CVodeSetRootDirection(s->mem, dir));
    CVSET(CVodeSetNoInactiveRootWarn(s->mem));
  }
  CVSET(CVodeSetMaxNumSteps(s->mem, o->max_steps));
  if (o->max_step > 0.0)
    CVSET(CVodeSetMaxStep(s->mem, o->max_step));
  if (o->max_order > 0)
    CVSET(CVodeSetMaxOrd(s->mem, o->max_order));

#undef CVSET
  if (what)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "CVODE setup: %s failed (%d): %s", what, flag,
                       s->sun_msg);
  return 0;
}

void sim_cv_close(struct sim_cv *s)
{
  /* reverse order of creation; the destructors' int returns report only a NULL argument
   * (excluded here): nothing to recover from in cleanup */
  if (s->mem)
    CVodeFree(&s->mem);
  if (s->LS)
    (void)SUNLinSolFree(s->LS);
  if (s->A)
    SUNMatDestroy(s->A);
  if (s->y)
    N_VDestroy(s->y);
  if (s->sctx)
    (void)SUNContext_Free(&s->sctx);
  s->LS = NULL;
  s->A = NULL;
  s->y = NULL;
}

int sim_cv_restart(struct sim_cv *s, double t)
{
  (void)sim_cvode_add_stats(s->mem, &s->before); /* a counter CVODE cannot report is left out */
  return CVodeReInit(s->mem, t, s->y);
}

int sim_cv_stats(const struct sim_cv *s, struct sim_solver_stats *st)
{
  st->steps += s->before.steps;
  st->rhs_evaluations += s->before.rhs_evaluations;
  st->jacobian_evaluations += s->before.jacobian_evaluations;
  st->linear_setups += s->before.linear_setups;
  st->error_test_failures += s->before.error_test_failures;
  st->nonlinear_iterations += s->before.nonlinear_iterations;
  st->nonlinear_failures += s->before.nonlinear_failures;
  st->root_evaluations += s->before.root_evaluations;
  return s->mem ? sim_cvode_add_stats(s->mem, st) : 0;
}

int sim_cv_ok(const struct sim_cv *s, int flag, const char *what, struct sim_err *err)
{
  if (flag >= 0)
    return 0;
  return sim_err_set(err, SIM_E_INTERNAL, NULL, "%s failed (%d): %s", what, flag, s->sun_msg);
}

void *sim_cv_ud(void *cvode_user_data) { return ((struct sim_cv *)cvode_user_data)->o.ud; }

const char *sim_cv_message(const struct sim_cv *s) { return s->sun_msg; }

static double mono_now(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int sim_cv_check(struct sim_cv *s, double t, int clock, struct sim_err *err)
{
  const struct sim_control *c = s->ctl;
  if (!c)
    return 0;
  if (c->cancel && atomic_load(c->cancel))
    return sim_cv_error(err, SIM_E_CANCELLED, t, 0, -1, "run cancelled at t = %g s", t);
  if (clock && c->deadline > 0.0 && mono_now() > c->deadline)
    return sim_cv_error(err, SIM_E_TIMEOUT, t, 0, -1, "run passed its deadline at t = %g s", t);
  return 0;
}

void sim_cv_progress(struct sim_cv *s, double fr, int force)
{
  const struct sim_control *c = s->ctl;
  if (c && c->progress && (fr - s->last_progress >= 0.01 || force)) {
    c->progress(c->progress_ud, fr);
    s->last_progress = fr;
  }
}

int sim_cv_error(struct sim_err *err, int code, double t, int station, int chamber,
                 const char *fmt, ...)
{
  if (!err)
    return -1;
  memset(err, 0, sizeof *err);
  err->code = code;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(err->text, sizeof err->text, fmt, ap);
  va_end(ap);
  err->time = t;
  err->station = station;
  if (chamber >= 0 && chamber < 3)
    snprintf(err->chamber, sizeof err->chamber, "%s", sim_cv_chamber[chamber]);
  return -1;
}
