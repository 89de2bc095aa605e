/*
 * sim.h - what every integrating part of the core shares: run control (cancellation,
 * progress, tolerances, deadline) and solver statistics. The unit (hsu.h), the vehicle
 * (ride.h) and the CVODE session (sim_cvode.h) use them; errors are in sim_err.h.
 */
#ifndef SIM_H
#define SIM_H

#include <stdatomic.h>

/* ---- run control: cancellation, progress, tolerances */

struct sim_control {
  atomic_int *cancel;  /* if not NULL and nonzero: stop within one solver step (SIM_E_CANCELLED) */
  void (*progress)(void *ud, double fraction); /* called with 0..1 as the run advances; may be NULL */
  void *progress_ud;
  double rtol;         /* relative tolerance in [1e-14, 0.1]; 0 = the driver's default (MODEL 5:
                          chosen so that every result number is within 1e-3 of the converged
                          one; hsu_run.c, ride_solve.c say how) */
  double atol_scale;   /* multiplies the driver's default absolute tolerances, in (0, 1e6];
                          0 = follow rtol: scale rtol/default rtol, so that tightening rtol
                          tightens every tolerance alike (MODEL 5) */
  double tol_factor;   /* multiplies the tolerances that would otherwise be used (rtol and
                          absolute ones; the accuracy check runs with 0.01); 0 = 1 */
  double deadline;     /* CLOCK_MONOTONIC seconds after which the run stops (SIM_E_TIMEOUT); 0 = none */
  int integrator;      /* ride vehicles: SIM_INTEGRATOR_AUTO (0: the exact discretisation for
                          linear vehicles, ride_lti.c; CVODE otherwise) or SIM_INTEGRATOR_CVODE */
};
enum { SIM_INTEGRATOR_AUTO = 0, SIM_INTEGRATOR_CVODE = 1 };

struct sim_solver_stats {
  long steps, rhs_evaluations, jacobian_evaluations, linear_setups, error_test_failures,
      nonlinear_iterations, nonlinear_failures, root_evaluations;
  double rtol;       /* the relative tolerance used (of the analysed part of the run) */
  double atol_scale; /* the factor applied to the driver's default absolute tolerances */
  const char *method;/* static text: "exact" (ride_lti.c: steps are its steps, rhs_evaluations
                        its road evaluations), "cvode" (ride vehicles); NULL: not said */
};

#endif
