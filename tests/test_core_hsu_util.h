/*
 * test_core_hsu_util.h - tiny helpers shared by the HSU core tests (their CHECKs, from
 * check.h, also print what was measured when it holds).
 */
#ifndef TEST_CORE_HSU_UTIL_H
#define TEST_CORE_HSU_UTIL_H

#include <math.h>
#include <stdio.h>

#include "hsu.h"

#define CHECK_PRINT_OK
#include "check.h"

static inline double t_rel(double a, double b)
{
  double d = fabs(a - b), s = fmax(fabs(a), fabs(b));
  return s > 0.0 ? d / s : 0.0;
}

static inline int t_run_sine(const struct hsu_params *p, double A, double f, int cycles,
                             int settle, int spc, const struct hsu_control *ctl,
                             struct hsu_result *r)
{
  struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = A, .frequency = f,
                             .cycles = cycles, .settle_cycles = settle};
  struct hsu_err err;
  if (hsu_run(p, &e, spc, ctl, r, &err)) {
    printf("run A=%g f=%g failed: %s: %s\n", A, f, hsu_err_name(err.code), err.text);
    failures++;
    return -1;
  }
  return 0;
}

#endif
