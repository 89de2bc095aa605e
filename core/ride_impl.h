/*
 * ride_impl.h - private interface between the ride core's files (not for the api layer).
 *
 * The model struct holds a validated vehicle in the form the right-hand side needs:
 * per-station arrays expanded, static loads, the automatic charge written into each
 * station's unit parameters. State layout (neq = 2*ndof + nu*n; nu = 0 for torsion_bar and
 * hsu_polynomial, hsu_unit_nstate = 4 for hsu, 5 with the thermal gas of MODEL 6.3):
 *   y[0..ndof-1]        positions  [zb, th, zw_1..zw_n]         (m, rad, m)
 *   y[ndof..2ndof-1]    velocities of the same                  (m/s, rad/s, m/s)
 *   y[2ndof + nu*i + j] hsu station i's unit state (x, dx/dt, p1, p2[, T]) (m, m/s, Pa, Pa, K)
 * ride_unit_offset(m, i) is the index of station i's first unit state.
 */
#ifndef RIDE_IMPL_H
#define RIDE_IMPL_H

#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>

#include "ride.h"

struct ride_model {
  int n;                               /* stations */
  int ndof;                            /* n + 2 */
  int neq;                             /* state length */
  int nu;                              /* unit states per station (0, 4, or 5 thermal) */
  int type;                            /* enum ride_suspension_type */
  int unilateral;                      /* contact clipping */
  double mb, jy, mw, kw, cw, g, seat;  /* kg, kg m^2, kg, N/m, N s/m, m/s^2, m */
  double l[RIDE_MAX_STATIONS];         /* m */
  double k[RIDE_MAX_STATIONS];         /* torsion_bar: N/m */
  double c[RIDE_MAX_STATIONS];         /* torsion_bar, hsu_polynomial: N s/m */
  double r[RIDE_MAX_STATIONS];         /* motion ratio */
  double W[RIDE_MAX_STATIONS];         /* static loads, N */
  double P0[RIDE_MAX_STATIONS];        /* hsu: automatic charge, Pa */
  int npoly;                           /* hsu_polynomial: coefficient count */
  double poly[RIDE_MAX_POLY_DEGREE + 1];
  int has_range;                       /* hsu_polynomial: tangent continuation outside */
  double range[2];                     /* [lo, hi], rod displacement, m */
  double prange[2], srange[2];         /* P and P' at lo and hi */
  struct hsu_params unit[RIDE_MAX_STATIONS]; /* hsu: per-station unit (charge applied) */
  double y_static[RIDE_MAX_STATIONS][HSU_MAX_NSTATE]; /* hsu: unit state (nu entries) at the
                                                         static equilibrium */
  const struct ride_road_eval *road;   /* borrowed; NULL = flat */
};

/* Index of hsu station i's first unit state in the state vector (ride_impl.h's layout). */
static inline int ride_unit_offset(const struct ride_model *m, int i)
{
  return 2 * m->ndof + m->nu * i;
}

/* Per-evaluation outputs of the right-hand side (any pointer may be NULL). */
struct ride_rhs_out {
  double d[RIDE_MAX_STATIONS];        /* deflection, m */
  double dF[RIDE_MAX_STATIONS];       /* suspension force change, N */
  double T[RIDE_MAX_STATIONS];        /* track force change, unclipped, N */
  double track[RIDE_MAX_STATIONS];    /* total track force as applied (clipped if unilateral), N */
  double track_raw[RIDE_MAX_STATIONS];/* total unclipped, N */
  double zr[RIDE_MAX_STATIONS];       /* road, m */
};

/* The eval of road, bound to v's wheels, and v's model on it (ride_run.c; ride_run and the
 * obstacle run of ride_limit.c). 0, or -1 (err: fields under /road or /vehicle, out of
 * memory); *re and *m (either may be NULL) are the caller's to free in both cases. */
int ride_model_on_road(const struct ride_vehicle *v, const struct ride_road *road,
                       struct ride_road_eval **re, struct ride_model **m, struct sim_err *err);
/* Validates v and fills m (road borrowed, may be NULL). Returns 0 or -1 (fields relative to
 * the vehicle). */
int ride_model_init(struct ride_model *m, const struct ride_vehicle *v,
                    const struct ride_road_eval *road, struct sim_err *err);

/* hsu_polynomial with a fit range (MODEL 6.4): sets m->range and the values and slopes of P
 * at its ends (ride_model.c). */
void ride_poly_range_init(struct ride_model *m, const double range[2]);

/* Initial (static equilibrium) state, y[neq]. */
void ride_model_initial(const struct ride_model *m, double *y);

/* ydot = f(t, y). Returns 0, or 1 (recoverable) for a unit state outside its domain. */
int ride_model_rhs(const struct ride_model *m, double t, const double *y, double *ydot,
                   struct ride_rhs_out *o);

/* Dense Jacobian df/dy, column-major with leading dimension ld (J[col*ld + row]),
 * zeroed by the caller. */
void ride_model_jac(const struct ride_model *m, double t, const double *y, double *J,
                    int ld);

/* Volumes of every hsu station (3 per station, hsu_unit_volumes order). */
void ride_model_volumes(const struct ride_model *m, const double *y, double *g);

/* Times in (0, t_end) where a wheel's road input has a kink or a jump (the road start,
 * bump edges, profile ends, sine_time start per wheel), sorted, unique; at most max.
 * The integrator restarts at each. Returns the count. */
int ride_road_breakpoints(const struct ride_road_eval *e, const double *positions, int n,
                          double t_end, double *bp, int max);

/* Called at every output sample with the state, its derivative (from the equations) and the
 * RHS outputs. Returns 0, or -1 to stop (out of memory). */
typedef int (*ride_sample_fn)(void *ud, size_t k, double t, const double *y, const double *ydot,
                              const struct ride_rhs_out *o);

/* Default tolerances of ride_integrate (MODEL 5; ctl->rtol, atol_scale override, and the
 * absolute tolerances follow rtol when only rtol is given). Chosen on the validation matrix
 * (tests/test_api_accuracy_slow.c): every number of every ride, ride-compare and
 * ride-frequency-response result within 1e-3*|x_ref| + 1e-6*s of the run at rtol 1e-10.
 * Linear / polynomial stations (not stiff, Adams): */
#define RIDE_RTOL_LINEAR 1e-8
#define RIDE_ATOL_LINEAR_X 1e-10 /* m, rad */
#define RIDE_ATOL_LINEAR_V 1e-8  /* m/s, rad/s */
/* hsu stations (stiff, BDF). rtol 1e-5 with absolute tolerances 1000x these (the defaults
 * before MODEL 5) put bump and pothole peaks 2-4 % off, the frequency response's weakly
 * excited pitch up to 7 %; at rtol 1e-7 (absolute ones alike) a bump's seat peak and the
 * in-phase pitch acceleration at 0.5 Hz were still 6e-4 and 1.2e-3 off; at 1e-8 the worst
 * member of the matrix is 2e-4 (2.9e-4 with BDF order <= 3, ride_solve.c). The cost is
 * small: the floating pistons' ~806 Hz mode, which the orifice's flow reversals keep
 * exciting, sets the step size at every tolerance (1e-5 to 1e-8: +40 % steps on a bump). */
#define RIDE_RTOL_HSU 1e-8
#define RIDE_ATOL_HSU_X 1e-11    /* m, rad */
#define RIDE_ATOL_HSU_V 1e-9     /* m/s, rad/s */
#define RIDE_ATOL_UNIT_X 1e-8    /* floating piston x, m */
#define RIDE_ATOL_UNIT_V 1e-5    /* floating piston dx/dt, m/s */
#define RIDE_ATOL_UNIT_P 1e-7    /* p1, p2, times the station's charge pressure P0 (Pa) */
/* thermal gas temperature (MODEL 6.3), K: 1/300 of the relative part at ~300 K (rtol 1e-8:
 * 3e-6 K), as HSU_ATOL_T is of the unit run's, so that rtol governs T as it does the
 * pressures, and the absolute tolerances scale alike with atol_scale (MODEL 5) */
#define RIDE_ATOL_UNIT_T 1e-8

/* Integrates from the static equilibrium over t_k = k/rate, k = 0..nsamples-1 (ride_solve.c),
 * calling sample() for k >= k_first only (the solver runs through the earlier ones without
 * stopping). If settle_rtol is larger than the run's rtol it is used before the output
 * starts (a start-up transient that is not analysed). Returns 0 or -1 with err (stroke,
 * pressure, solver, cancel, timeout, nomem). */
int ride_integrate(const struct ride_model *m, double rate, size_t nsamples, size_t k_first,
                   double settle_rtol, const struct sim_control *ctl, ride_sample_fn sample, void *ud,
                   struct sim_solver_stats *st, struct sim_err *err);
/* The same with CVODE whatever the vehicle (ride_integrate's choice for every vehicle that
 * is not linear, and for a linear one asked for with SIM_INTEGRATOR_CVODE). */
int ride_integrate_cvode(const struct ride_model *m, double rate, size_t nsamples, size_t k_first,
                         double settle_rtol, const struct sim_control *ctl, ride_sample_fn sample,
                         void *ud, struct sim_solver_stats *st, struct sim_err *err);

/* Exact discretisation of a linear vehicle (ride_lti.c): applicable to every torsion_bar
 * vehicle with bilateral contact unless ctl asks for CVODE. ride_lti_integrate has
 * ride_integrate's contract (settle_rtol is not needed: its error bound is uniform), and
 * returns 1 (nothing done) if the road is too fast for its substep bound. */
int ride_lti_applicable(const struct ride_model *m, const struct sim_control *ctl);
int ride_lti_integrate(const struct ride_model *m, double rate, size_t nsamples, size_t k_first,
                       const struct sim_control *ctl, ride_sample_fn sample, void *ud,
                       struct sim_solver_stats *st, struct sim_err *err);
/* E = exp(M), M row-major n x n, n <= 2*RIDE_MAX_DOF + 8 (scaling and squaring, Taylor). */
void ride_lti_expm(int n, const double *M, double *E);
/* The road inputs on the time grid t_j = j*dt (s) (ride_road.c): the values of
 * ride_road_inputs(e, positions, n, j*dt) to round-off; iso8608 by rotating phasors shared
 * between the wheels, cheapest for consecutive j (any j may be asked). positions borrowed.
 * NULL if out of memory. */
struct ride_road_grid;
struct ride_road_grid *ride_road_grid_new(const struct ride_road_eval *e, const double *positions,
                                          int n, double dt);
void ride_road_grid_inputs(struct ride_road_grid *g, long j, double *zr, double *dzr_dt);
void ride_road_grid_free(struct ride_road_grid *g);
/* Heights z[j] (m) at x = dx*j (m), j < N: ride_road_height's values to round-off (iso8608 by
 * the same phasors). Returns 0, or -1 if out of memory. */
int ride_road_sample(const struct ride_road_eval *e, double dx, size_t N, double *z);
/* The tabulated sum of a bound iso8608 road (ride_road_eval_bind) for ride_road_inputs
 * (ride_road.c): on (1), the harmonic sum on a grid fine enough for a 10-point interpolant to
 * stay below the phasors' rounding, made in chunks as the wheels reach them, so that each
 * evaluation costs ~70 operations a wheel instead of one product per harmonic; off (0) frees
 * it. ride_integrate_cvode turns it on for its run: while on, ride_road_inputs updates the
 * eval's chunks, so the eval serves one integration at a time (ride_run makes one per run).
 * Other roads, an unbound eval: nothing done. Returns 0, or -1 if out of memory (then off). */
int ride_road_table_use(const struct ride_road_eval *e, int on);
/* The table's counters since the eval was bound (zero for an eval without a table). */
struct ride_road_table_stats {
  long chunks; /* chunks made */
  long reads;  /* wheel evaluations read from the table */
};
void ride_road_table_stats(const struct ride_road_eval *e, struct ride_road_table_stats *st);
/* The road's parameters (ride_road.c). */
const struct ride_road *ride_road_params(const struct ride_road_eval *e);

/* Linear(ised) mechanical matrices, row-major ndof x ndof (ride_modes.c): M diagonal;
 * K, C from the stations (torsion_bar k, c; hsu_polynomial r^2 P'(0), c; hsu the quasi-static
 * r^2 Ar dp/dz of MODEL 3 and r^2 Cv) and the track spring kw, cw. */
void ride_model_matrices(const struct ride_model *m, double *M, double *K, double *C);

/* Block (Schur complement) direct solver for the hsu vehicle's Newton matrices
 * (ride_linsol.c). A is the column-major neq x neq matrix. setup returns 0 or 1 (zero pivot);
 * solve overwrites b with the solution. */
struct ride_block_ls;
struct ride_block_ls *ride_block_ls_new(const struct ride_model *m);
int ride_block_ls_setup(struct ride_block_ls *L, const double *A);
void ride_block_ls_solve(const struct ride_block_ls *L, const double *A, double *b);
void ride_block_ls_free(struct ride_block_ls *L);
/* The same as a SUNDIALS linear solver over a dense SUNMatrix; NULL if out of memory. */
SUNLinearSolver ride_block_linsol_new(const struct ride_model *m, SUNContext ctx);
/* Makes the dense Newton matrix A's copy and scale-add (I - gamma J) work on the structural
 * nonzeros the block solver reads, bit-equal on those (ride_linsol.c); clones inherit it.
 * Returns 0, or -1 out of memory (A unchanged). */
int ride_block_matrix(SUNMatrix A, const struct ride_model *m);

/* An AVX clone beside the default build of a hot loop (GCC's target_clones, x86-64), chosen at
 * load time. Not under ThreadSanitizer: the clones' ifunc resolver runs while the dynamic
 * linker relocates the program, before the TSan runtime is up, and an instrumented resolver
 * made every TSan binary crash at start (SIGSEGV in the resolver). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_THREAD__)
#define RIDE_AVX_CLONES __attribute__((target_clones("avx", "default")))
#else
#define RIDE_AVX_CLONES
#endif

#endif
