/*
 * hsu_cvode.h - core-internal helpers shared by the CVODE drivers (core/hsu_run.c for the unit,
 * core/ride_solve.c for the vehicle). Not part of the public interface.
 */
#ifndef HSU_CVODE_H
#define HSU_CVODE_H

#include "hsu.h"

/* Adds CVODE's counters of the integrator `mem` (steps, RHS, Jacobian and root-function
 * evaluations, linear setups, error-test and nonlinear failures, nonlinear iterations) to *st.
 * Every counter that can be read is added; returns 0, or the first negative CVODE flag. */
int hsu_cvode_add_stats(void *mem, struct hsu_solver_stats *st);

/* The tolerances of a run (MODEL 5): rtol = ctl->rtol or rtol_default; absolute tolerances =
 * the driver's defaults times *ascale, ascale = ctl->atol_scale or, when that is 0, rtol over
 * rtol_default (the absolute tolerances follow rtol); both times ctl->tol_factor (0 = 1).
 * Returns 0, or -1 with HSU_E_INVALID naming "/solver/rtol", "/solver/atol_scale" or
 * "/solver" (the limits: rtol [1e-14, 0.1] as CVODE's arithmetic allows, atol_scale
 * (0, 1e6], a factor in (0, 1] that keeps rtol >= 1e-16). ctl may be NULL. */
int hsu_tolerances(const struct hsu_control *ctl, double rtol_default, double *rtol,
                   double *ascale, struct hsu_err *err);

#endif
