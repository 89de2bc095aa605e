/* hsu_cvode.c - core-internal helpers shared by the CVODE drivers (see hsu_cvode.h). */
#include "hsu_cvode.h"

#include <cvode/cvode.h>
#include <math.h>

#include "hsu_err.h"

int hsu_cvode_add_stats(void *mem, struct hsu_solver_stats *st)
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

int hsu_tolerances(const struct hsu_control *ctl, double rtol_default, double *rtol,
                   double *ascale, struct hsu_err *err)
{
  double r = (ctl && ctl->rtol != 0.0) ? ctl->rtol : rtol_default;
  double f = (ctl && ctl->tol_factor != 0.0) ? ctl->tol_factor : 1.0;
  if (!isfinite(r) || r < 1e-14 || r > 0.1)
    return hsu_err_set(err, HSU_E_INVALID, "/solver/rtol", "rtol = %g must be in [1e-14, 0.1]",
                       r);
  double a = (ctl && ctl->atol_scale != 0.0) ? ctl->atol_scale : r / rtol_default;
  if (!isfinite(a) || !(a > 0.0) || a > 1e6)
    return hsu_err_set(err, HSU_E_INVALID, "/solver/atol_scale",
                       "atol_scale = %g must be in (0, 1e6]", a);
  if (!isfinite(f) || !(f > 0.0) || f > 1.0 || r * f < 1e-16)
    return hsu_err_set(err, HSU_E_INVALID, "/solver",
                       "tolerance factor %g on rtol %g must be in (0, 1] and keep rtol >= 1e-16",
                       f, r);
  *rtol = r * f;
  *ascale = a * f;
  return 0;
}
