/*
 * hsu_calib.h - the unit model against rig records: record checks, cycle detection, validation
 * metrics (hsu_validate) and parameter calibration by bounded nonlinear least squares
 * (hsu_calibrate). See docs/parts/rig.md for the definitions in full.
 *
 * A record is a measured rod displacement z(t) and rod force F(t), in SI units and this
 * project's signs (MODEL 1.1: z positive = compression, F positive when the unit resists
 * compression); the API converts rig units and signs before it gets here. The model is driven
 * by the measured z(t) (MODEL 1.6 `samples`, hsu_run with HSU_EXC_SAMPLES and no frequency, so
 * the model force comes out at the record's own times) and compared sample by sample.
 *
 * Cycles. With a frequency f > 0 the boundaries are t[0] + k/f; without, they are the upward
 * crossings of z through its mid-range level zc = (max z + min z)/2 (with a hysteresis of 5 %
 * of the range, so that noise at the crossing does not split a cycle): crossing j when
 * z[j] < zc <= z[j+1] after z has been below zc - 0.05*(max z - min z), with a rounding
 * tolerance of 1e-9 of the range (a record that starts on zc going up, or ends on it, has a
 * boundary there); its time by linear interpolation. Cycle k holds the samples i with start[k] <= i < start[k+1]. A record needs
 * at least 2 whole cycles; the first `settle_cycles` whole cycles are not analysed (the model
 * starts from the rest state of MODEL 1.3); samples outside whole cycles are simulated but not
 * analysed.
 *
 * Metrics over a set of analysed samples i (Fx measured, Fm model, e = Fm - Fx):
 *   rms_error = sqrt(mean e^2)                                            N
 *   nrmse     = rms_error / (max Fx - min Fx)                             -
 *   r2        = 1 - sum e^2 / sum (Fx - mean Fx)^2                        -
 *   compression_force_max_* : max of F over samples with dz/dt > 0 (dz/dt from the spline of
 *                             the measured z, the same for both), error = model - measured, N
 *   rebound_force_min_*     : min of F over samples with dz/dt < 0, error = model - measured, N
 *   dissipated_energy_*     : loop area per cycle, trapezoid sum of F dz over the cycle's
 *                             intervals [start[k], start[k+1]], mean over the cycles, J;
 *                             error = model - measured, relative error = error / measured.
 *
 * Calibration: free parameters p_j in [lo_j, hi_j] are mapped to w_j in [0, 1] (logarithmic
 * when lo_j > 0, linear otherwise) and w_j = 1/(1 + exp(-u_j)) with u_j unconstrained, so
 * every trial point respects the bounds. cminpack's lmder minimises the cost S = sum e_i^2
 * (SSR) over the analysed samples of every record, with the Jacobian from forward
 * sensitivities (CVODES, hsu_record_sens) and the chain rule through the maps; it stops only
 * where no step of one standard error in any parameter lowers S (MODEL 5, hsu_calib.c).
 * At the solution the sensitivity Jacobian J (in the original parameters) gives
 *   C = sigma^2 (J^T J)^-1,  sigma^2 = S/(m - p)
 * (computed by SVD of the column-scaled Jacobian), standard errors sqrt(C_jj) and the
 * correlation C_jk/sqrt(C_jj C_kk).
 *
 * Lifetimes: record arrays are borrowed for the call; result arrays are owned by the result
 * and released by its _free function. Reentrant, no I/O.
 */
#ifndef HSU_CALIB_H
#define HSU_CALIB_H

#include <stddef.h>

#include "hsu.h"
#include "sim_err.h"

#define HSU_RECORD_MIN_SAMPLES 20          /* samples in a record: fewer cannot hold 2 cycles */
#define HSU_RECORD_MIN_CYCLE_SAMPLES 10    /* samples in each whole cycle (loop shape, energy) */
#define HSU_RECORD_MIN_CYCLES 2            /* whole cycles in a record */
#define HSU_RECORD_GAP_RATIO 5.0           /* a time step over 5x the median step is a gap */
#define HSU_RECORD_MAX_LIST 5              /* offending samples listed in one error text */
#define HSU_CALIB_MAX_FREE 16              /* free parameters in one calibration */
#define HSU_CALIB_DW 1e-3 /* a fit within this of a bound in w (bounds mapped to [0,1]) is at_bound */
#define HSU_CALIB_BOUND_NUDGE 1e-6 /* a start on a bound moves inside by this of the interval */
#define HSU_CALIB_RESTARTS 3       /* lmder restarts from a lower one-standard-error probe */
#define HSU_CALIB_WARN_RSE 0.5     /* poorly determined: standard error over 50 % of the value */
#define HSU_CALIB_WARN_CORR 0.99   /* poorly determined: |correlation| with another over 0.99 */
#define HSU_CALIB_POOR_RSE 1       /* poorly_determined bits */
#define HSU_CALIB_POOR_CORR 2

/* One measured record (SI, project signs). */
struct hsu_record {
  const double *t;     /* s, strictly increasing, finite */
  const double *z;     /* m, positive = compression */
  const double *force; /* N, positive resisting compression */
  size_t n;            /* samples, >= HSU_RECORD_MIN_SAMPLES */
  double frequency;    /* Hz; > 0: cycles of 1/f from t[0]; 0: cycles from the up-crossings */
  int settle_cycles;   /* whole cycles not analysed, >= 0 */
};

/* Whole cycles of a record. */
struct hsu_cycles {
  size_t n;            /* whole cycles */
  size_t *start;       /* n + 1 sample indices: cycle k is [start[k], start[k+1]) */
  double *t_start;     /* n + 1 boundary times, s (interpolated crossing or t[0] + k/f) */
};

/* Metrics of one cycle, one record or several records pooled (definitions in the header). */
struct hsu_metrics {
  size_t samples;          /* samples compared */
  int cycles;              /* whole cycles compared */
  double t_start, t_end;   /* s, span of the compared samples (first record's, when pooled) */
  double rms_error;        /* N */
  double nrmse;            /* - */
  double r2;               /* - */
  double mean_error;       /* N, mean of Fm - Fx (bias) */
  double max_abs_error;    /* N */
  double force_range;      /* N, max Fx - min Fx */
  int has_compression;     /* a sample with dz/dt > 0 was compared */
  double compression_force_max_measured, compression_force_max_model,
      compression_force_max_error;           /* N */
  int has_rebound;         /* a sample with dz/dt < 0 was compared */
  double rebound_force_min_measured, rebound_force_min_model, rebound_force_min_error; /* N */
  double dissipated_energy_measured, dissipated_energy_model, dissipated_energy_error; /* J */
  int has_energy_relative; /* measured energy nonzero */
  double dissipated_energy_relative_error;   /* - */
};

/* The validation of one record. */
struct hsu_record_fit {
  size_t n;                   /* samples of the record */
  double *force_model;        /* N, at the record's times */
  double *velocity;           /* m/s, dz/dt of the spline through the measured z */
  struct hsu_cycles cycles;
  int *analysed;              /* cycles.n flags: 1 analysed, 0 settle cycle */
  struct hsu_metrics *cycle_metrics; /* cycles.n entries */
  struct hsu_metrics metrics; /* over the analysed cycles */
  size_t first, end;          /* analysed samples [first, end) */
  struct sim_solver_stats solver;
};

struct hsu_validation {
  size_t nrec;
  struct hsu_record_fit *rec; /* nrec entries */
  struct hsu_metrics overall; /* every analysed sample and cycle of every record */
};

/* Checks a record: length, finite values, strictly increasing time, gaps (a step over
 * HSU_RECORD_GAP_RATIO times the median), z and force not constant, frequency, settle_cycles,
 * whole cycles (>= 2, each >= HSU_RECORD_MIN_CYCLE_SAMPLES samples, >= 1 analysed).
 * Returns 0, or -1 with err (SIM_E_INVALID, field "/t/17", "/z", "/force/3", "/frequency",
 * "/settle_cycles" relative to the record, text listing the offending samples). */
int hsu_record_check(const struct hsu_record *r, struct sim_err *err);

/* Whole cycles of a (checked) record; returns 0 or -1 with err. Free with hsu_cycles_free. */
int hsu_record_cycles(const struct hsu_record *r, struct hsu_cycles *out, struct sim_err *err);
void hsu_cycles_free(struct hsu_cycles *c);

/* Runs the model on one record's z(t) (hsu_run, samples excitation without a frequency):
 * force_model[n] (N) and velocity[n] (m/s, the spline's dz/dt) at the record's times, both
 * caller-allocated; st may be NULL. The record is not checked here. Returns 0 or -1 with err. */
int hsu_record_model(const struct hsu_params *p, const struct hsu_record *r,
                     const struct sim_control *ctl, double *force_model, double *velocity,
                     struct sim_solver_stats *st, struct sim_err *err);

/* Default relative tolerance of the calibration's model runs (residuals and sensitivities,
 * absolute tolerances following it): see hsu_calib.c for the measurement behind it. */
#define HSU_CALIB_RTOL 1e-6
#define HSU_SENS_NO_ERRCON 1 /* hsu_record_sens flag: sensitivities out of the error test */

/* Forward sensitivities (CVODES, core/hsu_sens.c) of the model force along a record: the
 * model as hsu_record_model (samples excitation, no frequency), and beside it
 * dforce[j*n + i] = dF(t_i)/dp_j (N per unit of the parameter) for the np unit parameters
 * param[j] (hsu_param_index). pbar[j] (may be NULL: |p_j|) is the parameter's typical
 * magnitude: the sensitivity tolerances are the state's divided by it, and the parameter
 * differences of the explicit derivatives step by 6e-6 of it. np = 0 (param, pbar, dforce
 * may be NULL) integrates the state alone. Tolerances exactly as hsu_run's (ctl->rtol,
 * atol_scale, tol_factor; defaults rtol 1e-6, absolute tolerances following rtol).
 * flags: HSU_SENS_NO_ERRCON or 0. force[n] and dforce[np*n] are caller-allocated; st may
 * be NULL. Returns 0, or -1 with err (stroke_exceeded, invalid_pressure, solver_failure,
 * cancelled, timeout, ...). */
int hsu_record_sens(const struct hsu_params *p, const struct hsu_record *rec, const int *param,
                    const double *pbar, size_t np, const struct sim_control *ctl, int flags,
                    double *force, double *dforce, struct sim_solver_stats *st,
                    struct sim_err *err);
/* The checks hsu_calibrate and hsu_record_sens share: at most HSU_CALIB_MAX_FREE parameters
 * (SIM_E_LIMIT, "/free") and a valid unit (hsu_params_check, field under "/unit"). Returns 0
 * or -1 with err. */
int hsu_calib_check_unit(const struct hsu_params *p, size_t np, struct sim_err *err);

/* The analysed samples [*first, *end) of a checked record: from the start of cycle
 * settle_cycles to the end of the last whole cycle. Returns 0 or -1 with err. */
int hsu_record_window(const struct hsu_record *r, size_t *first, size_t *end,
                      struct sim_err *err);

/* Names record k of nrec in an error: prefixes a non-empty field with "/k", else (a run
 * error of one of several records) starts the text with "record k: ". NULL-safe. */
void hsu_record_err(struct sim_err *err, size_t k, size_t nrec);

/* Drives the model with each record's z(t) and compares the forces. Records are checked
 * first (errors prefixed "/<index>"). Run errors (stroke_exceeded ...) come back as from
 * hsu_run. ctl may be NULL. Returns 0 and fills *out (free with hsu_validation_free) or -1. */
int hsu_validate(const struct hsu_params *p, const struct hsu_record *recs, size_t nrec,
                 const struct sim_control *ctl, struct hsu_validation *out, struct sim_err *err);
void hsu_validation_free(struct hsu_validation *v);

/* ---- calibration */

/* The unit parameters that can be free (every double field of struct hsu_params). */
int hsu_param_index(const char *name);       /* -1 if not a free-able parameter */
const char *hsu_param_name(int index);       /* NULL out of range */
double *hsu_param_ref(struct hsu_params *p, int index);

struct hsu_calib_free {
  int param;           /* hsu_param_index() */
  double lower, upper; /* bounds in the parameter's SI unit, lower < upper, start within (a
                          start on a bound is moved inside by HSU_CALIB_BOUND_NUDGE of it) */
};

/* Residual weights: HSU_CALIB_WEIGHT_FORCE e_i = Fm - Fx (N, the default: large-force records
 * dominate); HSU_CALIB_WEIGHT_RANGE e_i = (Fm - Fx) / R_k with R_k the measured force range of
 * record k over its analysed samples (-: every record counts by its shape, not its size). */
enum hsu_calib_weighting { HSU_CALIB_WEIGHT_FORCE = 0, HSU_CALIB_WEIGHT_RANGE = 1 };

struct hsu_calib_options {
  int max_iterations;  /* Levenberg-Marquardt iterations (Jacobian evaluations); 0 = 50 */
  double ftol;         /* lmder's relative reduction of the sum of squares; 0 = 0.01/(m - p) */
  double xtol;         /* lmder's relative change of the parameters u; 0 = 1e-10 */
  int weighting;       /* enum hsu_calib_weighting */
};

struct hsu_calib_result {
  struct hsu_params fitted;            /* the start with the fitted values set */
  size_t nfree;
  double start[HSU_CALIB_MAX_FREE];    /* starting values (moved inside when on a bound) */
  double value[HSU_CALIB_MAX_FREE];    /* fitted values */
  int at_bound[HSU_CALIB_MAX_FREE];    /* 1 if the fit ended within HSU_CALIB_DW (in w) of a bound */
  int has_errors;                      /* 1 if the Jacobian has full rank: errors below set */
  double standard_error[HSU_CALIB_MAX_FREE];
  double correlation[HSU_CALIB_MAX_FREE * HSU_CALIB_MAX_FREE]; /* row-major nfree x nfree;
                                          from the pseudo-inverse when rank < nfree */
  int rank;                            /* numerical rank of the Jacobian */
  double condition;                    /* condition number of the column-scaled Jacobian */
  size_t residuals;                    /* m, analysed samples of all records */
  double sigma;                        /* sqrt(SSR/(m - p)) of the weighted residuals at the
                                          solution: N, or - with HSU_CALIB_WEIGHT_RANGE */
  struct hsu_metrics before, after;    /* pooled metrics at the start and at the solution */
  size_t nrec;                         /* records */
  struct hsu_metrics *record_before, *record_after; /* nrec each, per record (owned) */
  int iterations;                      /* Jacobian evaluations of lmder */
  int evaluations;                     /* residual vectors computed (incl. finite differences) */
  long model_runs;                     /* hsu_run calls */
  int info;                            /* lmder's info of its last run */
  const char *lm_termination;          /* static text for it */
  int converged;                       /* 1: no step of one standard error in any parameter
                                          lowers the cost (MODEL 5), checked with the model */
  int restarts;                        /* lmder runs restarted from a lower probe */
  int probes;                          /* model evaluations of that check */
  long sensitivity_runs;               /* CVODES sensitivity runs (one per record per Jacobian) */
  double cost;                         /* S = sum of squared (weighted) residuals at the fit */
  double relative_standard_error[HSU_CALIB_MAX_FREE]; /* standard error / |value| */
  double max_correlation[HSU_CALIB_MAX_FREE]; /* largest |correlation| with another parameter */
  int corr_partner[HSU_CALIB_MAX_FREE];       /* that parameter's index, -1 if none */
  int poorly_determined[HSU_CALIB_MAX_FREE];  /* HSU_CALIB_POOR_RSE | HSU_CALIB_POOR_CORR */
  int iteration_limit;                 /* 1 if max_iterations stopped the fit */
  const char *termination;             /* static text for info */
};

/* Fits the free parameters to the records. The start must satisfy hsu_params_check and lie
 * within the bounds (on a bound: moved inside by HSU_CALIB_BOUND_NUDGE of the interval). Progress (0..1) is reported per residual evaluation; the cancel
 * flag and deadline of ctl stop the fit (SIM_E_CANCELLED / SIM_E_TIMEOUT). A run that fails at
 * a trial point (stroke_exceeded, ...) makes that point unacceptable to the optimiser; a
 * failure at the start is the error. Fields of errors: "/free/<name>", "/records/<i>/...",
 * "/unit/<name>". Returns 0 and fills *out (release with hsu_calib_result_free), or -1 with
 * err and *out empty. */
/* Releases the per-record arrays of a result; NULL-safe. */
void hsu_calib_result_free(struct hsu_calib_result *r);

int hsu_calibrate(const struct hsu_params *start, const struct hsu_calib_free *free_params,
                  size_t nfree, const struct hsu_record *recs, size_t nrec,
                  const struct hsu_calib_options *opt, const struct sim_control *ctl,
                  struct hsu_calib_result *out, struct sim_err *err);

#endif
