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

#endif
