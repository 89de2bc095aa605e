/*
 * hsu_internal.h - helpers shared by the core's hsu_*.c files (not a public interface).
 *
 * hsu_model_eval() is hsu_unit_rhs() with the reason a state is outside the model's domain,
 * so that the run can name the error (stroke_exceeded / invalid_pressure / solver_failure).
 */
#ifndef HSU_INTERNAL_H
#define HSU_INTERNAL_H

#include "hsu.h"

/* Why a state is outside the model's domain (hsu_model_eval's *why). */
enum hsu_domain {
  HSU_DOM_OK = 0,
  HSU_DOM_UPPER,    /* Vu <= 0 */
  HSU_DOM_LOWER,    /* Vl <= 0 */
  HSU_DOM_GAS,      /* V0 - Af*x <= 0 */
  HSU_DOM_PRESSURE, /* entrained air: p1 or p2 <= 0 */
  HSU_DOM_NONFINITE /* a non-finite state or derivative */
};

#define HSU_PA_ATM 101325.0 /* Pa, the atmospheric pressure of MODEL 1.2b */

/* Same as hsu_unit_rhs(); *why (not NULL) receives the domain verdict. */
int hsu_model_eval(const struct hsu_params *p, double z, double zd, const double y[4],
                   double ydot[4], double *force, int *why);

/* The mass-form RHS of either gas model over hsu_unit_nstate(p) states (x, v, m1, m2[, T]),
 * with the domain verdict and (ypr, may be NULL) the state in pressure form (x, v, p1, p2[,
 * T]). */
int hsu_model_eval_mass(const struct hsu_params *p, double z, double zd, const double *ym,
                        double *ydot, double *force, double *ypr, int *why);
/* The same RHS and force with the chamber pressures given instead of recovered from the
 * masses: ypr = (x, v, p1, p2[, T]) with x, v (and T) equal to ym's. Where p1, p2 are the
 * pressures of ym (hsu_unit_from_mass) the result is hsu_model_eval_mass's to the last bit; the
 * sensitivity driver (hsu_sens.c) differences it in a parameter at fixed pressures. Returns
 * 0, or 1 outside the domain. */
int hsu_model_eval_mass_at(const struct hsu_params *p, double z, double zd, const double *ym,
                           const double *ypr, double *ydot, double *force);
/* Its analytic Jacobian, J[i][j] = d ydot_i/d ym_j for i, j < hsu_unit_nstate(p). Returns 0,
 * or 1 outside the domain. */
int hsu_model_jac_mass(const struct hsu_params *p, double z, double zd, const double *ym,
                       double J[HSU_MAX_NSTATE][HSU_MAX_NSTATE]);
/* hsu_unit_jac_mass (J and dF, either may be NULL) with the chamber pressures y = (x, v, p1,
 * p2) of ym already recovered (hsu_unit_from_mass succeeded): the same result to the last
 * bit without a second inversion. Returns 0, or 1 outside the domain. */
int hsu_unit_jac_mass_at(const struct hsu_params *p, double z, double zd, const double ym[4],
                         const double y[4], double J[4][4], double dF[4]);
/* Gas pressure of a state (x, ..., [T]) in either gas model, Pa. */
double hsu_gas_pressure_state(const struct hsu_params *p, const double *y);

/* Effective bulk modulus beta_eff(p) (Pa), its derivative d beta_eff/dp (-) and the density
 * function G(p) (-) of MODEL 1.2b; with alpha = 0: beta, 0, p/beta. */
void hsu_oil(const struct hsu_params *p, double pr, double *beta_eff, double *dbeta_dp,
             double *G);

/* A prescribed rod motion (MODEL 1.6) with its last evaluation kept, for the unit's drivers
 * (hsu_run.c, hsu_sens.c): sine z = A sin(w t), zd = A w cos(w t), zdd = -A w^2 sin(w t), or
 * samples (the natural cubic spline sp and its first two derivatives). One CVODE step asks for
 * the motion at the step's end time in the RHS, the Jacobian, the error weights, the root
 * functions (and in hsu_run the volume guard; in hsu_sens the sensitivity RHS): the cache
 * computes it once per time with the same expressions, so the values are the same to the last
 * bit (hsu_run: sin/cos 7.5 % -> 1.8 % of the profile on the paper's matrix). Zero-initialise,
 * then set type and A, w or sp. */
struct hsu_motion {
  int type;                    /* enum hsu_excitation_type */
  double A, w;                 /* sine: m, rad/s */
  const struct hsu_spline *sp; /* samples */
  int cached;                  /* 1: (ct, cz, czd, czdd) hold the motion at ct */
  double ct, cz, czd, czdd;    /* s; m, m/s, m/s^2 */
};
/* z, zd (m, m/s) and, zdd not NULL, zdd (m/s^2) at t (s). */
void hsu_motion_eval(struct hsu_motion *m, double t, double *z, double *zd, double *zdd);

/* CVODE's error weights of the mass form's states x, dx/dt, m1, m2 at rod position z (m), in
 * w[0..3]: x, dx/dt 1/(rtol*|y| + atol); masses the pressure's tolerance rtol*|p| + atol_p
 * carried over by dm = m/beta_eff*dp, so that the step control is that of the pressure form.
 * Outside the domain (an accepted step may end there; a root stops the run) the weights fall
 * back on beta_eff = beta, p = 0. atol: m, m/s, Pa, Pa. ypr: the pressure form of ym when the
 * caller has it (hsu_unit_from_mass succeeded), else NULL (recovered here). */
void hsu_mass_weights(const struct hsu_params *p, double z, const double *ym, const double *ypr,
                      double rtol, const double *atol, double *w);

/* Steady-state metrics of MODEL 1.7 over the analysed window of a series.
 * amp: amplitude A (m) for the cycle metrics; omega: 2 pi f (rad/s); spc: samples per cycle;
 * with_cycles: 0 for a record analysed without a frequency (then only the branch extremes and
 * min_pressure are set); vel_scale: the |dz/dt| scale (m/s) of the branch threshold. */
void hsu_metrics(const struct hsu_series *s, double amp, double omega, int spc, int with_cycles,
                 double vel_scale, struct hsu_summary *out);

#endif
