/*
 * test_core_hsu_mass.c - (d) mass conservation, MODEL 1.2's fix.
 *
 * With the mass-conserving continuity (q/s out of the upstream chamber, q*s into the
 * downstream one) the oil mass is exact, so after the start-up cycle the floating piston
 * returns to the same x at the end of every cycle, and a 3-cycle and an 8-cycle run give the
 * same metrics. The paper's volumetric equations (s = 1: the same volume flow leaves one
 * chamber and enters the other) are integrated here with a test-only right-hand side: they
 * lose oil volume E/beta per cycle (E the orifice's dissipated energy), so x creeps by about
 * -E/(beta*Af) per cycle.
 */
#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <string.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "test_core_hsu_util.h"

struct variant {
  struct hsu_params p;
  double A, w;
};

/* The paper's eqs. 2-4 with the regularised orifice (MODEL 1.2 without the s factor). */
static int paper_rhs(sunrealtype t, N_Vector yv, N_Vector ydv, void *ud)
{
  const struct variant *v = ud;
  const struct hsu_params *p = &v->p;
  const double *y = N_VGetArrayPointer(yv);
  double *yd = N_VGetArrayPointer(ydv);
  double z = v->A * sin(v->w * t), zd = v->A * v->w * cos(v->w * t);
  double Ap = p->piston_area, Ar = p->rod_area, Af = p->floating_piston_area;
  double Vu = p->upper_chamber_volume - Ap * z + Af * y[0];
  double Vl = p->lower_chamber_volume + (Ap - Ar) * z;
  double Vg = p->gas_volume - Af * y[0];
  if (!(Vu > 0 && Vl > 0 && Vg > 0))
    return 1;
  double dp = y[3] - y[2];
  double K = p->orifice_count * p->discharge_coefficient * p->orifice_area *
             sqrt(2.0 / p->oil_density);
  double q = K * dp / sqrt(sqrt(dp * dp + p->transition_pressure * p->transition_pressure));
  double pg = p->gas_precharge_pressure * pow(p->gas_volume / Vg, p->polytropic_index);
  yd[0] = y[1];
  yd[1] = ((y[3] - pg) * Af - p->floating_piston_mass * p->gravity -
           p->floating_piston_friction * y[1]) / p->floating_piston_mass;
  yd[2] = p->bulk_modulus / Vl * (q - (Ap - Ar) * zd);
  yd[3] = p->bulk_modulus / Vu * (Ap * zd - q - Af * y[1]);
  return 0;
}

/* CVODE messages of the variant (it is expected to fail when a chamber runs out) */
static void quiet(int code, const char *module, const char *function, char *msg, void *ud)
{
  (void)code, (void)module, (void)function, (void)msg, (void)ud;
}

/* x at the end of each cycle c = 0..cycles of the paper's equations; 0 or -1. */
static int paper_run(const struct hsu_params *p, double A, double f, int cycles, double *xend)
{
  struct variant v = {*p, A, 2 * M_PI * f};
  SUNContext ctx = NULL;
  N_Vector y = NULL;
  SUNMatrix M = NULL;
  SUNLinearSolver LS = NULL;
  void *mem = NULL;
  int rc = -1;
  if (SUNContext_Create(NULL, &ctx))
    return -1;
  y = N_VNew_Serial(4, ctx);
  M = SUNDenseMatrix(4, 4, ctx);
  mem = CVodeCreate(CV_BDF, ctx);
  if (!y || !M || !mem)
    goto out;
  hsu_unit_initial_state(p, 0.0, N_VGetArrayPointer(y));
  LS = SUNLinSol_Dense(y, M, ctx);
  if (!LS || CVodeInit(mem, paper_rhs, 0.0, y) || CVodeSetUserData(mem, &v) ||
      CVodeSStolerances(mem, 1e-7, 1e-3) || CVodeSetLinearSolver(mem, LS, M) ||
      CVodeSetMaxOrd(mem, 2) || CVodeSetErrHandlerFn(mem, quiet, NULL) ||
      CVodeSetMaxNumSteps(mem, 1000000))
    goto out;
  xend[0] = 0.0;
  for (int c = 1; c <= cycles; c++) {
    double t;
    double tout = c / f;
    if (CVodeSetStopTime(mem, tout) || CVode(mem, tout, y, &t, CV_NORMAL) < 0)
      goto out;
    xend[c] = N_VGetArrayPointer(y)[0];
  }
  rc = 0;
out:
  CVodeFree(&mem);
  SUNLinSolFree(LS);
  SUNMatDestroy(M);
  N_VDestroy(y);
  SUNContext_Free(&ctx);
  return rc;
}

static void check_case(const struct hsu_params *p, double A, double f, int paper_cycles)
{
  const int spc = 200;
  struct hsu_result r8, r3;
  if (t_run_sine(p, A, f, 8, 1, spc, NULL, &r8) || t_run_sine(p, A, f, 3, 1, spc, NULL, &r3))
    return;
  double x1 = r8.series.x[spc], worst = 0.0;
  printf("     A %.2f m, f %.1f Hz: x at the cycle ends (mm):", A, f);
  for (int c = 1; c <= 8; c++) {
    double xc = r8.series.x[(size_t)c * spc];
    printf(" %.5f", 1e3 * xc);
    worst = fmax(worst, fabs(xc - x1));
  }
  printf("\n");
  CHECK(worst < 1e-5, "(d) A %.2f m, f %.1f Hz: x at the end of cycles 1..8 stays within %.2e mm "
        "(< 0.01 mm)", A, f, 1e3 * worst);
  const struct hsu_summary *a = &r3.summary, *b = &r8.summary;
  double m3[6] = {a->compression_force_max, a->rebound_force_min,
                  a->mid_stroke_force_compression, a->mid_stroke_force_rebound,
                  a->dissipated_energy_per_cycle, a->min_pressure};
  double m8[6] = {b->compression_force_max, b->rebound_force_min,
                  b->mid_stroke_force_compression, b->mid_stroke_force_rebound,
                  b->dissipated_energy_per_cycle, b->min_pressure};
  double dm = 0.0;
  for (int k = 0; k < 6; k++)
    dm = fmax(dm, t_rel(m3[k], m8[k]));
  CHECK(dm < 1e-3, "(d) A %.2f m, f %.1f Hz: metrics of a 3-cycle and an 8-cycle run agree "
        "within %.4f %% (< 0.1 %%)", A, f, 100 * dm);

  double xp[9];
  if (paper_run(p, A, f, paper_cycles, xp)) {
    CHECK(0, "(d) paper-equation variant ran");
  } else {
    double creep = (xp[paper_cycles] - xp[1]) / (paper_cycles - 1);
    double expect = -b->dissipated_energy_per_cycle / (p->bulk_modulus * p->floating_piston_area);
    printf("     paper's volumetric equations: x at the cycle ends (mm):");
    for (int c = 1; c <= paper_cycles; c++)
      printf(" %.3f", 1e3 * xp[c]);
    printf("\n");
    /* E/(beta*Af) is a first-order estimate (E includes the friction terms, beta_eff = beta):
     * 15 % covers that */
    CHECK(creep < 0 && fabs(creep - expect) < 0.15 * fabs(expect),
          "(d) paper's equations creep %.3f mm/cycle, E/(beta*Af) predicts %.3f mm/cycle",
          1e3 * creep, 1e3 * expect);
  }
  hsu_result_free(&r8);
  hsu_result_free(&r3);
}

int main(void)
{
  struct hsu_params p;
  hsu_params_paper_test_unit(&p);
  check_case(&p, 0.06, 1.0, 8);
  /* -16 mm a cycle: the paper's equations empty the upper chamber in the 7th cycle */
  check_case(&p, 0.10, 2.0, 5);
  return check_summary("test_core_hsu_mass");
}
