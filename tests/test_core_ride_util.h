/*
 * test_core_ride_util.h - what the vehicle tests of the Newton matrix share
 * (test_core_ride_hsu.c, test_core_ride_thermal.c): the bmp1 vehicle on hsu units and its
 * model, a state away from the static one, and the block solver (ride_block_ls, Schur complement) against LAPACK's dense LU on I - gamma J.
 */
#ifndef TEST_CORE_RIDE_UTIL_H
#define TEST_CORE_RIDE_UTIL_H

#include <lapacke.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

#include "check.h"

/* In *v the bmp1 vehicle on hsu units (ride_suspension_bmp1_hsu: the station unit at each
 * station), thermal-gas stations with tau 1 s when thermal; in *m its model, a failure
 * counted (what: the check's name) when it cannot be built. */
static inline void t_hsu_model(struct ride_vehicle *v, struct ride_model *m, int thermal,
                               const char *what)
{
  struct sim_err err = {0};
  ride_vehicle_bmp1(v);
  ride_suspension_bmp1_hsu(&v->suspension);
  if (thermal) {
    v->suspension.unit.gas_model = HSU_GAS_THERMAL;
    v->suspension.unit.thermal_time_constant = 1.0;
  }
  CHECK(ride_model_init(m, v, NULL, &err) == 0, "%s: %s", what, err.text);
}

/* A uniform draw in [-0.5, 0.5): splitmix64's 53 high bits. */
static inline double t_centred(uint64_t *st)
{
  return (double)(ride_splitmix64(st) >> 11) * 0x1.0p-53 - 0.5;
}

/* In y, model m's static state with the body and the wheels moved (every displacement and
 * velocity uniform in +-5 mm, +-5 mm/s, drawn from *st) and each unit's second state 0.05. */
static inline void t_perturbed_state(const struct ride_model *m, uint64_t *st, double *y)
{
  ride_model_initial(m, y);
  for (int j = 0; j < 2 * m->ndof; j++)
    y[j] = 1e-2 * t_centred(st);
  for (int i = 0; i < m->n; i++)
    y[ride_unit_offset(m, i) + 1] = 0.05;
}

/* Solves (I - gamma J) x = b (J: model m's n x n Jacobian, column-major; b uniform in
 * [-0.5, 0.5), drawn from *st) with the block solver and with LAPACK's dgesv: the largest
 * |difference| of the two solutions, in *scale the largest |b-solution component|; *setup_ok
 * whether the block solver's setup succeeded. */
static inline double t_block_vs_dgesv(const struct ride_model *m, const double *J, double gamma,
                                      uint64_t *st, double *scale, int *setup_ok)
{
  int n = m->neq;
  double *A = malloc((size_t)n * n * sizeof *A), *Ad = malloc((size_t)n * n * sizeof *Ad);
  double *b = malloc((size_t)n * sizeof *b), *x = malloc((size_t)n * sizeof *x);
  lapack_int *ipiv = malloc((size_t)n * sizeof *ipiv);
  for (size_t k = 0; k < (size_t)n * n; k++)
    A[k] = -gamma * J[k];
  for (int k = 0; k < n; k++)
    A[(size_t)k * n + k] += 1.0;
  memcpy(Ad, A, sizeof(double) * (size_t)n * n);
  for (int k = 0; k < n; k++)
    b[k] = x[k] = t_centred(st);
  struct ride_block_ls *L = ride_block_ls_new(m);
  *setup_ok = L && ride_block_ls_setup(L, A) == 0;
  if (*setup_ok)
    ride_block_ls_solve(L, A, x);
  LAPACKE_dgesv(LAPACK_COL_MAJOR, n, 1, Ad, n, ipiv, b, n);
  double worst = 0.0;
  *scale = 0.0;
  for (int k = 0; k < n; k++) {
    worst = fmax(worst, fabs(x[k] - b[k]));
    *scale = fmax(*scale, fabs(b[k]));
  }
  ride_block_ls_free(L);
  free(A);
  free(Ad);
  free(b);
  free(x);
  free(ipiv);
  return worst;
}

#endif
