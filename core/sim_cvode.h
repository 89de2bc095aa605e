/*
 * sim_cvode.h - the one CVODE session of the core (issue 11 item 1) and the settings its
 * drivers share: core/hsu_run.c (the unit), core/ride_solve.c (the vehicle) and
 * core/hsu_sens.c (the unit with forward sensitivities, CVODES). Not part of the public
 * interface.
 *
 * A session owns the SUNDIALS context, the state vector, the dense matrix, the linear solver
 * and the CVODE memory, and does in one place what every driver needs around CVode():
 *   setup        sim_cv_open: method, order, step limits, the caller's RHS, Jacobian, error
 *                weights and root functions (each volume root counted only while it falls),
 *                the linear solver (SUNDIALS' dense LU, or the caller's);
 *   Jacobian     every entry the caller's Jacobian writes is checked: a non-finite one makes
 *                the evaluation fail recoverably (CVODE retries with a smaller step);
 *   messages     SUNDIALS' messages are kept in the session (never printed), an error never
 *                overwritten by a later warning;
 *   control      sim_cv_check: the cancel flag and the deadline of struct sim_control;
 *                sim_cv_progress: the progress callback, at most once per 1 % of the run;
 *   statistics   sim_cv_stats: CVODE's counters summed over the restarts (sim_cv_restart);
 *   errors       sim_cv_error: every run-time error of a driver (stroke_exceeded with its
 *                chamber and station, invalid_pressure, solver_failure, cancelled, timeout)
 *                filled by one function.
 * The drivers keep what differs: the unit steps one internal step at a time with its volume
 * guard, the vehicle runs to each output time and restarts at road breakpoints.
 */
#ifndef SIM_CVODE_H
#define SIM_CVODE_H

#include <cvode/cvode.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>

#include "hsu.h"
#include "sim.h"

/* The unit driver's settings, shared by hsu_run.c and the sensitivity driver hsu_sens.c
 * (the two must integrate alike: tests/test_core_calib_sens.c checks bit equality). */
/* Root threshold, fraction of the charge volume. Not smaller: as a chamber empties its oil
 * column stiffens (beta*Af^2/V) and the floating piston rings faster, ~1e8 rad/s at 1e-8 of
 * the charge for the paper's unit; at the converged default tolerances CVODE resolves that
 * ringing with 1e-12 s steps and did not reach a root at 1e-9 of the charge within
 * HSU_MAX_STEPS_PER_OUTPUT. The reported time is extrapolated to the zero (below), so the
 * threshold moves it by a second-order amount (< 1e-9 s in tests/test_core_hsu_run.c). */
#define HSU_VOL_EPS 1e-6
/* More steps than this between two output samples ends the run (solver_failure): about 0.15 s
 * of CPU per output interval, reached only by a solver that is stuck or by a unit with a
 * lightly damped fast mode (seen in random tests: a 11 kHz floating-piston mode with an almost
 * empty upper chamber). */
#define HSU_MAX_STEPS_PER_OUTPUT 100000
/* Default tolerances (MODEL 5), chosen on the validation matrix (tests/test_api_accuracy_slow.c:
 * the corners of the paper's sweep, samples records, entrained air, against the same runs at
 * rtol 1e-10 with the absolute tolerances scaled alike): rtol 1e-6 puts the worst member
 * (spring_force_mid, a difference of two forces 30x larger) 1.1e-4 off; rtol 1e-5 had
 * entrained air's rebound_force_min 9.8e-4 off, too close to the contract's 1e-3, and the
 * earlier default 1e-4 (absolute tolerances 100x these) the equivalent stiffness 3.7e-3 off.
 * The floating piston's velocity gets a loose absolute tolerance (against about 1e-2..0.3 m/s
 * of travel speed): its start-up and turning-point ringing (about 2 kHz, +-60 kPa in p2)
 * would otherwise be resolved far below what any metric feels; x and the pressures keep
 * tight ones. */
#define HSU_DEFAULT_RTOL 1e-6
#define HSU_ATOL_X 1e-12        /* m */
#define HSU_ATOL_V 1e-5         /* m/s */
#define HSU_ATOL_P 1e-2         /* Pa */

/* Adds CVODE's counters of the integrator `mem` (steps, RHS, Jacobian and root-function
 * evaluations, linear setups, error-test and nonlinear failures, nonlinear iterations) to *st.
 * Every counter that can be read is added; returns 0, or the first negative CVODE flag. */
int sim_cvode_add_stats(void *mem, struct sim_solver_stats *st);

/* The tolerances of a run (MODEL 5): rtol = ctl->rtol or rtol_default; absolute tolerances =
 * the driver's defaults times *ascale, ascale = ctl->atol_scale or, when that is 0, rtol over
 * rtol_default (the absolute tolerances follow rtol); both times ctl->tol_factor (0 = 1).
 * Returns 0, or -1 with SIM_E_INVALID naming "/solver/rtol", "/solver/atol_scale" or
 * "/solver" (the limits: rtol [1e-14, 0.1] as CVODE's arithmetic allows, atol_scale
 * (0, 1e6], a factor in (0, 1] that keeps rtol >= 1e-16). ctl may be NULL. */
int sim_tolerances(const struct sim_control *ctl, double rtol_default, double *rtol,
                   double *ascale, struct sim_err *err);

/* ---- the session */

/* Root functions of a session: room for 3 volumes on each of 16 stations (ride.h allows 12,
 * ride_solve.c asserts that they fit). */
#define HSU_CV_MAX_ROOTS (3 * 16)

/* What a session integrates and how. Callbacks get `ud`; the Jacobian writes a dense
 * neq x neq SUNMatrix, which CVODE zeroes before every call (its nonzeros suffice). */
struct sim_cv_setup {
  int neq;                  /* states */
  int lmm;                  /* CV_BDF or CV_ADAMS */
  int max_order;            /* > 0: CVodeSetMaxOrd (the drivers say why theirs) */
  long max_steps;           /* internal steps per CVode call before it fails */
  double max_step;          /* s; 0: unbounded */
  double t0;                /* s */
  const double *y0;         /* neq initial values (copied) */
  CVRhsFn rhs;
  CVLsJacFn jac;
  CVEwtFn ewt;              /* error weights */
  int nroots;               /* root functions, each counted only while it falls (volumes) */
  CVRootFn root;
  /* the linear solver of the Newton iterations for the dense Newton matrix A (it may give A
   * other operations); NULL: SUNDIALS' dense LU */
  SUNLinearSolver (*linsol)(const void *arg, SUNMatrix A, SUNContext ctx);
  const void *linsol_arg;
  void *ud;
};

struct sim_cv {
  void *mem;                /* the CVODE memory (callers may read it, set stop times) */
  N_Vector y;               /* the solution at CVode's last return */
  /* private */
  SUNContext sctx;
  SUNMatrix A;
  SUNLinearSolver LS;
  struct sim_cv_setup o;
  const struct sim_control *ctl;
  struct sim_solver_stats before; /* counters of the integrations before the last restart */
  double last_progress;     /* fraction last reported, -1 before the first */
  int sun_code;             /* last SUNDIALS error or warning code */
  char sun_msg[160];        /* its message, "function: text" */
};

/* Opens a session for o (copied) under ctl (may be NULL; borrowed for the session's life).
 * Returns 0, or -1 with err filled (SIM_E_NOMEM, SIM_E_INTERNAL); s is closable either way. */
int sim_cv_open(struct sim_cv *s, const struct sim_cv_setup *o, const struct sim_control *ctl,
                struct sim_err *err);

/* Frees everything a session holds; NULL-safe, idempotent. */
void sim_cv_close(struct sim_cv *s);

/* Restarts the multistep method at t from the state in s->y (CVodeReInit), keeping the
 * counters for sim_cv_stats. Returns the CVODE flag. */
int sim_cv_restart(struct sim_cv *s, double t);

/* Adds the session's counters (all integrations since the open) to *st. Returns 0, or the
 * first negative CVODE flag (the counters that could be read are added). */
int sim_cv_stats(const struct sim_cv *s, struct sim_solver_stats *st);

/* A CVODE call that fails only on a bug: 0 for flag >= 0, else -1 with SIM_E_INTERNAL naming
 * what was called and SUNDIALS' message. */
int sim_cv_ok(const struct sim_cv *s, int flag, const char *what, struct sim_err *err);

/* The driver's user data (setup's ud) inside a callback the driver registered on s->mem
 * itself (CVODES's sensitivity right-hand side), which CVODE calls with the session's. */
void *sim_cv_ud(void *cvode_user_data);

/* The last SUNDIALS message ("" if none). */
const char *sim_cv_message(const struct sim_cv *s);

/* The run's control at simulated time t, s: the cancel flag, then (clock nonzero) the
 * deadline. Returns 0, or -1 with SIM_E_CANCELLED / SIM_E_TIMEOUT in err. */
int sim_cv_check(struct sim_cv *s, double t, int clock, struct sim_err *err);

/* Reports the fraction fr (0..1) of the run done to the progress callback, if any, when it
 * moved at least 1 % since the last report or force is set. */
void sim_cv_progress(struct sim_cv *s, double fr, int force);

/* Volumes of a unit in the order of its root functions (MODEL 3): 0 upper, 1 lower, 2 gas. */
extern const char *const sim_cv_chamber[3];

/* Fills a run-time error: code, text (printf), time t (s), station (1-based in a vehicle, 0
 * for the unit alone) and chamber (0..2 of sim_cv_chamber for SIM_E_STROKE, -1 none); no
 * field. Returns -1. err may be NULL. */
int sim_cv_error(struct sim_err *err, int code, double t, int station, int chamber,
                 const char *fmt, ...) __attribute__((format(printf, 6, 7)));

#endif
