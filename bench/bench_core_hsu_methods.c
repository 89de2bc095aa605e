/*
 * bench_core_hsu_methods.c - what limits the unit's step at the converged defaults, and what
 * other integrators would cost (issue 12 item 3; docs/parts/hsu-core.md "What sets the step
 * count"). The paper's unit (preset paper-test-unit) under z = A sin(2 pi f t), 3 cycles, the
 * first not analysed, 200 output samples per cycle, integrated as core/hsu_run.c does it: the
 * mass form (x, dx/dt, m1, m2) of hsu_model_eval_mass with its analytic Jacobian, the error
 * weights of the pressure form (dm = m/beta*dp), one step at a time with the stop time at
 * every output. Root finding and the volume guard are left out: no run here empties a chamber.
 *
 * Methods: CVODE BDF with maximum order q (1..5, q = 2 is hsu_run's), CVODE BDF 2 with other
 * absolute tolerances, ARKODE ARKStep with a DIRK/ESDIRK table (dense LU, the same Jacobian;
 * the stage predictor of ARKStepSetPredictorMethod), ARKStep with an explicit table.
 * Accuracy of each run against CVODE BDF 5 at rtol 1e-10 (absolute tolerances scaled alike,
 * as MODEL 5's reference): the largest force error over the analysed samples relative to the
 * largest |force| ("samples"), and the relative error of the analysed force maximum and
 * minimum ("peaks"). The contract is 1e-3 on every result member: these two are a quick
 * proxy, tests/test_api_accuracy_slow.c is the judge.
 *
 * Usage:
 *   bench_core_hsu_methods              every method over the paper's 35-run matrix, then
 *                                       over entrained air 0.003 (80 mm, 2 Hz)
 *   bench_core_hsu_methods phases A f [ff [q]]
 *                                       the default (BDF 2; q: maximum order q) run at A m,
 *                                       f Hz: its steps by
 *                                       phase (start-up t < 0.15 s, then the rest), which
 *                                       state dominates the local error estimate, and the
 *                                       Jacobian's eigenvalues (frequency and damping of the
 *                                       floating piston's mode) along the run; ff replaces
 *                                       floating_piston_friction (0.3 N s/m; 0: keep it) to
 *                                       see whether the steps follow that mode's damping
 * CPU times are the thread's, one pass each: on the shared machine expect +-15 %.
 */
#include <arkode/arkode_arkstep.h>
#include <cvode/cvode.h>
#include <lapacke.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <time.h>

#include "hsu.h"
#include "hsu_internal.h"

#define SPC 200    /* output samples per cycle, hsu_run's default */
#define CYCLES 3   /* the paper's matrix: 3 cycles, the first not analysed */
#define NOUT (CYCLES * SPC + 1)

static const double two_pi = 6.283185307179586476925286766559;

enum kind { BDF, ARK_DIRK, ARK_ERK };

struct method {
  const char *name;
  enum kind kind;
  int param;        /* BDF: maximum order; ARK: the table's id */
  int predictor;    /* ARK DIRK: ARKStepSetPredictorMethod */
  double atol[3];   /* x (m), dx/dt (m/s), pressures (Pa) at rtol 1e-6; 0: hsu_run's */
  int deduce;       /* ARK DIRK: ARKStepSetDeduceImplicitRhs (the stage's f from its solve) */
};

/* one run's user data */
struct job {
  struct hsu_params p;
  double A, w;        /* m, rad/s */
  double rtol, atol[4];
  int ark;            /* the integrator asks ARKStep (1) or CVODE (0) for the time */
  void *mem;
  long nrhs;          /* RHS calls made by the integrator */
};

static double cpu_now(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void motion(const struct job *j, double t, double *z, double *zd, double *zdd)
{
  *z = j->A * sin(j->w * t);
  *zd = j->A * j->w * cos(j->w * t);
  if (zdd)
    *zdd = -j->A * j->w * j->w * sin(j->w * t);
}

static int rhs(sunrealtype t, N_Vector y, N_Vector yd, void *ud)
{
  struct job *j = ud;
  double z, zd;
  int why;
  j->nrhs++;
  motion(j, t, &z, &zd, NULL);
  return hsu_model_eval_mass(&j->p, z, zd, N_VGetArrayPointer(y), N_VGetArrayPointer(yd), NULL,
                             NULL, &why)
             ? 1
             : 0;
}

static int jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void *ud, N_Vector t1,
               N_Vector t2, N_Vector t3)
{
  struct job *j = ud;
  double z, zd, J[HSU_MAX_NSTATE][HSU_MAX_NSTATE];
  (void)fy;
  (void)t1;
  (void)t2;
  (void)t3;
  motion(j, t, &z, &zd, NULL);
  if (hsu_model_jac_mass(&j->p, z, zd, N_VGetArrayPointer(y), J))
    return 1;
  for (int r = 0; r < 4; r++)
    for (int c = 0; c < 4; c++)
      SM_ELEMENT_D(Jm, r, c) = J[r][c];
  return 0;
}

/* hsu_run.c's error weights: x and dx/dt 1/(rtol|y| + atol); the masses the pressure's
 * tolerance carried over by dm = m/beta_eff*dp */
static int ewt(N_Vector y, N_Vector ew, void *ud)
{
  struct job *j = ud;
  const double *ym = N_VGetArrayPointer(y);
  double *w = N_VGetArrayPointer(ew), yp[4], z, zd, t = 0.0;
  if ((j->ark ? ARKStepGetCurrentTime(j->mem, &t) : CVodeGetCurrentTime(j->mem, &t)) < 0)
    return -1;
  motion(j, t, &z, &zd, NULL);
  int bad = hsu_unit_from_mass(&j->p, z, ym, yp);
  for (int i = 0; i < 2; i++)
    w[i] = 1.0 / (j->rtol * fabs(ym[i]) + j->atol[i]);
  for (int i = 2; i < 4; i++) {
    double be = j->p.bulk_modulus, pr = 0.0;
    if (!bad) {
      hsu_oil(&j->p, yp[i], &be, NULL, NULL);
      pr = yp[i];
    }
    w[i] = 1.0 / (fabs(ym[i]) / be * (j->rtol * fabs(pr) + j->atol[i]));
  }
  return 0;
}

struct outcome {
  double cpu;                    /* s */
  long steps, rhs, jacs, etf, ncf;
  double F[NOUT];                /* force at the output samples, N */
  int ok;
};

/* Phase statistics of a traced run (phases mode). */
struct trace {
  long steps[2];                 /* start-up (t < 0.15 s), the rest */
  long dominant[2][4];           /* which state's weighted local error estimate is largest */
  double fmin, fmax;             /* the fast pair's frequency range, Hz */
  double zmin, zmax;             /* its damping ratio range */
  double hmed[2];                /* median step of each phase, s (from a sample of steps) */
};

static void trace_step(struct job *j, double t, N_Vector y, struct trace *tr, double *hs[2],
                       long *nh)
{
  int ph = t >= 0.15;
  double h = 0.0, z, zd, J[HSU_MAX_NSTATE][HSU_MAX_NSTATE], a[16], wr[4], wi[4];
  tr->steps[ph]++;
  CVodeGetLastStep(j->mem, &h);
  hs[ph][nh[ph]++ % 100000] = h;
  N_Vector ele = N_VClone(y), ew = N_VClone(y);
  if (ele && ew && CVodeGetEstLocalErrors(j->mem, ele) == CV_SUCCESS &&
      CVodeGetErrWeights(j->mem, ew) == CV_SUCCESS) {
    int d = 0;
    double m = -1.0;
    for (int i = 0; i < 4; i++) {
      double e = fabs(N_VGetArrayPointer(ele)[i] * N_VGetArrayPointer(ew)[i]);
      if (e > m) {
        m = e;
        d = i;
      }
    }
    tr->dominant[ph][d]++;
  }
  N_VDestroy(ele);
  N_VDestroy(ew);
  motion(j, t, &z, &zd, NULL);
  if (hsu_model_jac_mass(&j->p, z, zd, N_VGetArrayPointer(y), J))
    return;
  for (int r = 0; r < 4; r++)
    for (int c = 0; c < 4; c++)
      a[r * 4 + c] = J[r][c];
  double vl, vr;
  if (LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'N', 'N', 4, a, 4, wr, wi, &vl, 1, &vr, 1) != 0)
    return;
  for (int i = 0; i < 4; i++)
    if (wi[i] > 0.0) {
      double f = wi[i] / two_pi, zeta = -wr[i] / hypot(wr[i], wi[i]);
      tr->fmin = fmin(tr->fmin, f);
      tr->fmax = fmax(tr->fmax, f);
      tr->zmin = fmin(tr->zmin, zeta);
      tr->zmax = fmax(tr->zmax, zeta);
    }
}

static int cmp_double(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* One run of method m (rtol) at A, f with entrained air alpha; trace (may be NULL) only for
 * BDF. Returns 0, or -1 when the integrator fails. */
static double ff_override; /* phases mode: floating_piston_friction, N s/m (0: the preset's) */
static int phases_order = 2; /* phases mode: BDF's maximum order */

static int run(const struct method *m, double rtol, double A, double f, double alpha,
               struct outcome *o, struct trace *tr)
{
  static const double atol_default[3] = {1e-12, 1e-5, 1e-2}; /* sim_cvode.h's HSU_ATOL_* */
  struct job j;
  memset(&j, 0, sizeof j);
  memset(o, 0, sizeof *o);
  hsu_params_paper_test_unit(&j.p);
  j.p.entrained_air = alpha;
  if (ff_override > 0.0)
    j.p.floating_piston_friction = ff_override;
  j.A = A;
  j.w = two_pi * f;
  j.rtol = rtol;
  for (int i = 0; i < 3; i++) {
    double a = m->atol[i] > 0.0 ? m->atol[i] : atol_default[i];
    j.atol[i < 2 ? i : 2] = a * rtol / 1e-6; /* absolute tolerances follow rtol (MODEL 5) */
  }
  j.atol[3] = j.atol[2];
  j.ark = m->kind != BDF;
  SUNContext ctx = NULL;
  N_Vector y = NULL;
  SUNMatrix Am = NULL;
  SUNLinearSolver LS = NULL;
  double *hs[2] = {NULL, NULL};
  long nh[2] = {0, 0};
  int rc = -1;
  if (SUNContext_Create(NULL, &ctx) || !(y = N_VNew_Serial(4, ctx)))
    goto cleanup;
  double y0[4], t = 0.0;
  hsu_unit_initial_state(&j.p, 0.0, y0);
  hsu_unit_to_mass(&j.p, 0.0, y0, N_VGetArrayPointer(y));
  double c0 = cpu_now();
  if (m->kind != ARK_ERK) {
    Am = SUNDenseMatrix(4, 4, ctx);
    LS = Am ? SUNLinSol_Dense(y, Am, ctx) : NULL;
    if (!LS)
      goto cleanup;
  }
  if (m->kind == BDF) {
    j.mem = CVodeCreate(CV_BDF, ctx);
    if (!j.mem || CVodeInit(j.mem, rhs, 0.0, y) || CVodeSetUserData(j.mem, &j) ||
        CVodeWFtolerances(j.mem, ewt) || CVodeSetLinearSolver(j.mem, LS, Am) ||
        CVodeSetJacFn(j.mem, jac) || CVodeSetMaxNumSteps(j.mem, 1000000) ||
        CVodeSetMaxOrd(j.mem, m->param))
      goto cleanup;
  } else {
    j.mem = m->kind == ARK_ERK ? ARKStepCreate(rhs, NULL, 0.0, y, ctx)
                               : ARKStepCreate(NULL, rhs, 0.0, y, ctx);
    if (!j.mem || ARKStepSetUserData(j.mem, &j) || ARKStepWFtolerances(j.mem, ewt) ||
        ARKStepSetMaxNumSteps(j.mem, 1000000))
      goto cleanup;
    if (m->kind == ARK_ERK) {
      if (ARKStepSetTableNum(j.mem, ARKODE_DIRK_NONE, m->param))
        goto cleanup;
    } else if (ARKStepSetTableNum(j.mem, m->param, ARKODE_ERK_NONE) ||
               ARKStepSetLinearSolver(j.mem, LS, Am) || ARKStepSetJacFn(j.mem, jac) ||
               ARKStepSetPredictorMethod(j.mem, m->predictor) ||
               ARKStepSetDeduceImplicitRhs(j.mem, m->deduce)) {
      goto cleanup;
    }
  }
  if (tr) {
    memset(tr, 0, sizeof *tr);
    tr->fmin = tr->zmin = INFINITY;
    tr->fmax = tr->zmax = -INFINITY;
    hs[0] = malloc(100000 * sizeof(double));
    hs[1] = malloc(100000 * sizeof(double));
    if (!hs[0] || !hs[1])
      goto cleanup;
  }
  for (int k = 0; k < NOUT; k++) {
    double tout = k / (f * SPC);
    if (k > 0) {
      if ((j.ark ? ARKStepSetStopTime(j.mem, tout) : CVodeSetStopTime(j.mem, tout)) < 0)
        goto cleanup;
      while (t < tout) {
        int fl = j.ark ? ARKStepEvolve(j.mem, tout, y, &t, ARK_ONE_STEP)
                       : CVode(j.mem, tout, y, &t, CV_ONE_STEP);
        if (fl < 0)
          goto cleanup;
        if (tr)
          trace_step(&j, t, y, tr, hs, nh);
      }
    }
    double z, zd, zdd, yd[4], F;
    int why;
    motion(&j, tout, &z, &zd, &zdd);
    if (hsu_model_eval_mass(&j.p, z, zd, N_VGetArrayPointer(y), yd, &F, NULL, &why))
      goto cleanup;
    o->F[k] = F + j.p.piston_mass * zdd;
  }
  o->cpu = cpu_now() - c0;
  if (m->kind == BDF) {
    CVodeGetNumSteps(j.mem, &o->steps);
    CVodeGetNumJacEvals(j.mem, &o->jacs);
    CVodeGetNumErrTestFails(j.mem, &o->etf);
    CVodeGetNumNonlinSolvConvFails(j.mem, &o->ncf);
  } else {
    ARKStepGetNumSteps(j.mem, &o->steps);
    ARKStepGetNumErrTestFails(j.mem, &o->etf);
    if (m->kind == ARK_DIRK) {
      ARKStepGetNumJacEvals(j.mem, &o->jacs);
      ARKStepGetNumNonlinSolvConvFails(j.mem, &o->ncf);
    }
  }
  o->rhs = j.nrhs;
  if (tr)
    for (int ph = 0; ph < 2; ph++) {
      long n = nh[ph] < 100000 ? nh[ph] : 100000;
      qsort(hs[ph], (size_t)n, sizeof(double), cmp_double);
      tr->hmed[ph] = n ? hs[ph][n / 2] : 0.0;
    }
  o->ok = 1;
  rc = 0;
cleanup:
  free(hs[0]);
  free(hs[1]);
  if (j.mem) {
    if (m->kind == BDF)
      CVodeFree(&j.mem);
    else
      ARKStepFree(&j.mem);
  }
  if (LS)
    SUNLinSolFree(LS);
  if (Am)
    SUNMatDestroy(Am);
  if (y)
    N_VDestroy(y);
  if (ctx)
    SUNContext_Free(&ctx);
  return rc;
}

/* errors of o against the reference r over the analysed samples */
static void errors(const struct outcome *o, const struct outcome *r, double *samples,
                   double *peaks)
{
  double fm = 0.0, e = 0.0, omax = -INFINITY, omin = INFINITY, rmax = -INFINITY,
         rmin = INFINITY;
  for (int k = SPC; k < NOUT; k++)
    fm = fmax(fm, fabs(r->F[k]));
  for (int k = SPC; k < NOUT; k++) {
    e = fmax(e, fabs(o->F[k] - r->F[k]) / fm);
    omax = fmax(omax, o->F[k]);
    omin = fmin(omin, o->F[k]);
    rmax = fmax(rmax, r->F[k]);
    rmin = fmin(rmin, r->F[k]);
  }
  *samples = e;
  *peaks = fmax(fabs(omax - rmax) / fabs(rmax), fabs(omin - rmin) / fabs(rmin));
}

static const struct method methods[] = {
    {"CVODE BDF q<=2 (hsu_run's)", BDF, 2, 0, {0, 0, 0}, 0},
    {"CVODE BDF q<=1", BDF, 1, 0, {0, 0, 0}, 0},
    {"CVODE BDF q<=3", BDF, 3, 0, {0, 0, 0}, 0},
    {"CVODE BDF q<=5", BDF, 5, 0, {0, 0, 0}, 0},
    {"BDF2 atol x 1e-8 m, p 10 Pa", BDF, 2, 0, {1e-8, 0, 10.0}, 0},
    {"BDF2 atol x 1e-8, v 1e-3, p 10", BDF, 2, 0, {1e-8, 1e-3, 10.0}, 0},
    {"ARK437L2SA ESDIRK 4(3), pred 0", ARK_DIRK, ARKODE_ARK437L2SA_DIRK_7_3_4, 0, {0, 0, 0}, 0},
    {"ARK437L2SA ESDIRK 4(3), pred 1", ARK_DIRK, ARKODE_ARK437L2SA_DIRK_7_3_4, 1, {0, 0, 0}, 0},
    {"ARK437L2SA, pred 1, deduced stage f", ARK_DIRK, ARKODE_ARK437L2SA_DIRK_7_3_4, 1, {0, 0, 0},
     1},
    {"ARK548L2SAb ESDIRK 5(4), pred 1", ARK_DIRK, ARKODE_ARK548L2SAb_DIRK_8_4_5, 1, {0, 0, 0}, 0},
    {"ESDIRK436L2SA 4(3), pred 1", ARK_DIRK, ARKODE_ESDIRK436L2SA_6_3_4, 1, {0, 0, 0}, 0},
    {"ARK324L2SA ESDIRK 3(2), pred 1", ARK_DIRK, ARKODE_ARK324L2SA_DIRK_4_2_3, 1, {0, 0, 0}, 0},
    {"SDIRK_5_3_4 4(3), pred 1", ARK_DIRK, ARKODE_SDIRK_5_3_4, 1, {0, 0, 0}, 0},
    {"ARK437L2SA, atol x 1e-8, v 1e-3, p 10", ARK_DIRK, ARKODE_ARK437L2SA_DIRK_7_3_4, 1,
     {1e-8, 1e-3, 10.0}, 0},
    {"ERK Dormand-Prince 5(4)", ARK_ERK, ARKODE_DORMAND_PRINCE_7_4_5, 0, {0, 0, 0}, 0},
    {"ERK Verner 6(5)", ARK_ERK, ARKODE_VERNER_8_5_6, 0, {0, 0, 0}, 0},
};
#define NMETHODS (sizeof methods / sizeof methods[0])

static int compare(void)
{
  static const double amps[5] = {0.04, 0.06, 0.08, 0.10, 0.12};
  static const double freqs[7] = {0.5, 1, 1.5, 2, 2.5, 3, 4};
  static struct outcome ref[35], o;
  const struct method refm = {"reference", BDF, 5, 0, {0, 0, 0}, 0};
  for (int c = 0; c < 35; c++)
    if (run(&refm, 1e-10, amps[c / 7], freqs[c % 7], 0.0, &ref[c], NULL)) {
      fprintf(stderr, "reference run A %g f %g failed\n", amps[c / 7], freqs[c % 7]);
      return 1;
    }
  struct outcome ref_air;
  if (run(&refm, 1e-10, 0.08, 2.0, 0.003, &ref_air, NULL)) {
    fprintf(stderr, "reference run with entrained air failed\n");
    return 1;
  }
  printf("paper's 35-run matrix at rtol 1e-6 (errors against BDF 5 at rtol 1e-10), then "
         "entrained air 0.003 at 80 mm, 2 Hz\n");
  printf("%-40s %9s %9s %10s %7s %7s %7s %9s %9s | %8s %9s %9s\n", "method", "CPU s", "steps",
         "RHS", "Jac", "etf", "ncf", "samples", "peaks", "air stp", "samples", "peaks");
  for (size_t m = 0; m < NMETHODS; m++) {
    double cpu = 0.0, es = 0.0, ep = 0.0;
    long steps = 0, rhs_n = 0, jacs = 0, etf = 0, ncf = 0, failed = 0;
    for (int c = 0; c < 35; c++) {
      if (run(&methods[m], 1e-6, amps[c / 7], freqs[c % 7], 0.0, &o, NULL)) {
        failed++;
        continue;
      }
      double s, p;
      errors(&o, &ref[c], &s, &p);
      cpu += o.cpu;
      steps += o.steps;
      rhs_n += o.rhs;
      jacs += o.jacs;
      etf += o.etf;
      ncf += o.ncf;
      es = fmax(es, s);
      ep = fmax(ep, p);
    }
    double as = NAN, ap = NAN;
    long asteps = -1;
    if (run(&methods[m], 1e-6, 0.08, 2.0, 0.003, &o, NULL) == 0) {
      errors(&o, &ref_air, &as, &ap);
      asteps = o.steps;
    }
    printf("%-40s %9.3f %9ld %10ld %7ld %7ld %7ld %9.2e %9.2e | %8ld %9.2e %9.2e%s\n",
           methods[m].name, cpu, steps, rhs_n, jacs, etf, ncf, es, ep, asteps, as, ap,
           failed ? " (failed cases)" : "");
    fflush(stdout);
  }
  return 0;
}

static int phases(double A, double f)
{
  static struct outcome o;
  struct trace tr;
  static const char *const st[4] = {"x", "dx/dt", "m1", "m2"};
  struct method m = methods[0];
  m.param = phases_order;
  if (run(&m, 1e-6, A, f, 0.0, &o, &tr)) {
    fprintf(stderr, "run failed\n");
    return 1;
  }
  double T = CYCLES / f;
  printf("BDF q<=%d at rtol 1e-6, A %g m, f %g Hz, %g s, floating_piston_friction %g N s/m: %ld "
         "steps, %ld RHS, CPU %.1f ms\n",
         phases_order, A, f, T, ff_override > 0.0 ? ff_override : 0.3, o.steps, o.rhs,
         1e3 * o.cpu);
  for (int ph = 0; ph < 2; ph++) {
    double span = ph ? T - 0.15 : 0.15;
    printf("  %-22s %7ld steps (%6.0f/s), median step %.2e s, largest weighted error:",
           ph ? "rest (t >= 0.15 s)" : "start-up (t < 0.15 s)", tr.steps[ph],
           (double)tr.steps[ph] / span, tr.hmed[ph]);
    for (int i = 0; i < 4; i++)
      printf(" %s %ld", st[i], tr.dominant[ph][i]);
    printf("\n");
  }
  printf("  floating piston's mode along the run: %.0f-%.0f Hz, damping ratio %.1e-%.1e\n",
         tr.fmin, tr.fmax, tr.zmin, tr.zmax);
  return 0;
}

int main(int argc, char **argv)
{
  if (argc >= 4 && argc <= 6 && !strcmp(argv[1], "phases")) {
    if (argc >= 5)
      ff_override = atof(argv[4]);
    if (argc == 6)
      phases_order = atoi(argv[5]);
    if (phases_order < 1 || phases_order > 5) {
      fprintf(stderr, "the maximum order must be 1..5\n");
      return 2;
    }
    return phases(atof(argv[2]), atof(argv[3]));
  }
  if (argc != 1) {
    fprintf(stderr, "usage: bench_core_hsu_methods [phases A f [ff [q]]]\n");
    return 2;
  }
  return compare();
}
