/*
 * hsu_cvode.h - core-internal helpers shared by the CVODE drivers (core/hsu_run.c for the unit,
 * core/ride_solve.c for the vehicle). Not part of the public interface.
 */
#ifndef HSU_CVODE_H
#define HSU_CVODE_H

#include "hsu.h"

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
