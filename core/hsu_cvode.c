/* hsu_cvode.c - core-internal helpers shared by the CVODE drivers (see hsu_cvode.h). */
#include "hsu_cvode.h"

#include <cvode/cvode.h>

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
