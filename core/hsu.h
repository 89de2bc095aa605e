/*
 * hsu.h - the hydro-gas suspension unit (HSU) model of MODEL.md sections 1 and 3.
 *
 * Signs: z (rod) positive = compression; x (floating piston) positive = gas compressed;
 * F positive when the unit resists compression. State y = (x, dx/dt, p1, p2).
 *
 *   dp = p2 - p1,  q = n_o*Cd*Ao*sqrt(2/rho)*dp/(dp^2 + pt^2)^(1/4)  (+ valves, MODEL 6.2)
 *   dp2/dt = beta_eff(p2)/Vu*(Ap*dz/dt - q/s - Af*dx/dt),  Vu = V2 - Ap*z + Af*x
 *   dp1/dt = beta_eff(p1)/Vl*(q*s - (Ap - Ar)*dz/dt),       Vl = V1 + (Ap - Ar)*z
 *   s = exp((G(p2) - G(p1))/2)
 *   mf*d2x/dt2 = (p2 - pg)*Af - mf*g - ff*dx/dt,  pg = P0*(V0/(V0 - Af*x))^n
 *   F = p2*Ap - p1*(Ap - Ar) - p_amb*Ar + Cv*dz/dt + mp*d2z/dt2
 *
 * hsu_run integrates the same equations in mass form (hsu_unit_rhs_mass: chamber oil masses
 * instead of pressures), which keeps the oil mass exactly.
 * Reentrant: no globals; every run owns its SUNContext. No I/O: errors come back in a
 * struct sim_err (SUNDIALS messages are routed there, never to stderr).
 * Lifetimes: arrays given to the core are borrowed for the duration of the call; arrays in
 * results are owned by the result and released by its _free function.
 */
#ifndef HSU_H
#define HSU_H

#include <stddef.h>

#include "hsu_params.h"
#include "sim.h"
#include "sim_err.h"

/* A spring-loaded blow-off valve in parallel with the orifices (MODEL 6.2): open area
 * A_v = max_area*S(kv*(dp_dir - pc)/max_area), S(u) = 0 (u <= 0), 3u^2 - 2u^3 (0 < u < 1),
 * 1 (u >= 1); flow Cd_v*A_v*sqrt(2/rho)*dp/(dp^2 + pt^2)^(1/4), dp_dir the drop in its own
 * direction (compression: p2 - p1, rebound: p1 - p2). */
#define HSU_P_VALVE_FIELD(name, ...) double name;
struct hsu_valve {
  int present; /* 0 = no valve in this direction (the paper's unit) */
  HSU_VALVE_PARAMS(HSU_P_VALVE_FIELD) /* unit and limits: hsu_params.h */
};
#undef HSU_P_VALVE_FIELD
enum hsu_valve_dir { HSU_VALVE_COMPRESSION = 0, HSU_VALVE_REBOUND = 1 };

/* Unit parameters: MODEL.md 1.5, 6.1, 6.3; each field's unit and limits are in the list of
 * hsu_params.h. Field names are the API's field names. */
#define HSU_P_REAL_FIELD(name, ...) double name;
#define HSU_P_INT_FIELD(name, ...) int name;
struct hsu_params {
  /* the doubles, orifice_count (int) and gas_model (int, enum hsu_gas_model) */
  HSU_UNIT_PARAMS(HSU_P_REAL_FIELD, HSU_P_INT_FIELD, HSU_P_INT_FIELD)
  struct hsu_valve valves[2]; /* MODEL 6.2, enum hsu_valve_dir; absent: present = 0 */
};
#undef HSU_P_REAL_FIELD
#undef HSU_P_INT_FIELD
enum hsu_gas_model { HSU_GAS_POLYTROPIC = 0, HSU_GAS_THERMAL = 1 };
#define HSU_MAX_NSTATE 5 /* unit states: (x, dx/dt, p1|m1, p2|m2) and, thermal, T */

/* Number of unit states: 4, or 5 with the thermal gas. The 4-state functions below
 * (hsu_unit_rhs, _jac, _rhs_mass, _jac_mass) are the polytropic unit: for a thermal unit the
 * mass-form ones return 1 (refused) and the pressure-form ones ignore gas_model. Either gas
 * model: hsu_unit_initial_state, hsu_unit_rhs_n, hsu_unit_jac_n (pressure form, the
 * vehicle's stations) and the stand-alone runs (hsu_run, mass form). */
int hsu_unit_nstate(const struct hsu_params *p);

/* Fills *p with the preset `paper-test-unit` of MODEL 1.5 (entrained_air 0). */
void hsu_params_paper_test_unit(struct hsu_params *p);

/* Checks every parameter (finite, in range, geometry consistent). On failure fills err with
 * SIM_E_INVALID, field "/<name>" and the limit, and returns -1. */
int hsu_params_check(const struct hsu_params *p, struct sim_err *err);

/* ---- the unit as a component (used by the stand-alone runs and the vehicle's `hsu` stations) */

/* Initial state for a rod starting at z0 (MODEL 1.3): x = Ar/Af*z0, v = 0,
 * p1 = p2 = pg(x) + mf*g/Af; thermal gas (MODEL 6.3) charged at T0 and at rest with the
 * wall: T = T0, pg = P0*V0/Vg(x). Writes hsu_unit_nstate(p) entries of y (the one initial
 * state of the unit runs, the vehicle's stations and the calibration's sensitivities). */
void hsu_unit_initial_state(const struct hsu_params *p, double z0, double *y);

/* Right-hand side at rod position z, velocity zd: fills ydot[4] and, if force is not NULL,
 * the rod force WITHOUT the mp*d2z/dt2 term. Pure: no allocation.
 * Returns 0; 1 (recoverable: CVODE may retry with a smaller step) for a state outside the
 * model's domain (a volume <= 0, with entrained air a pressure <= 0, a non-finite value). */
int hsu_unit_rhs(const struct hsu_params *p, double z, double zd, const double y[4],
                 double ydot[4], double *force);

/* Analytic Jacobian at the same point: J[i][j] = d ydot_i / d y_j; dz[i] = d ydot_i / dz;
 * dzd[i] = d ydot_i / d zd; dF[j] = d force / d y_j; dF_dz, dF_dzd likewise (any output
 * pointer may be NULL). Outside the domain (where hsu_unit_rhs returns 1) the values are
 * not meaningful. */
void hsu_unit_jac(const struct hsu_params *p, double z, double zd, const double y[4],
                  double J[4][4], double dz[4], double dzd[4], double dF[4], double *dF_dz,
                  double *dF_dzd);

/* Either gas model in pressure form, y = (x, dx/dt, p1, p2[, T]) and ydot of
 * hsu_unit_nstate(p) entries (thermal: T in K, dT/dt of MODEL 6.3); otherwise as
 * hsu_unit_rhs and hsu_unit_jac (with J, dz, dzd, dF over the n states; dT/dt depends on
 * x, dx/dt and T only, and T enters only dv/dt). A polytropic unit gives hsu_unit_rhs's and
 * hsu_unit_jac's values bit for bit. */
int hsu_unit_rhs_n(const struct hsu_params *p, double z, double zd, const double *y,
                   double *ydot, double *force);
void hsu_unit_jac_n(const struct hsu_params *p, double z, double zd, const double *y,
                    double J[HSU_MAX_NSTATE][HSU_MAX_NSTATE], double *dz, double *dzd,
                    double *dF, double *dF_dz, double *dF_dzd);

/* The same unit in mass form, state ym = (x, dx/dt, m1, m2) with m_i = exp(G(p_i))*V_i the
 * chamber's oil mass over the charge density (m^3): dm1/dt = -dm2/dt = exp((G1 + G2)/2)*q.
 * m1 + m2 is a linear invariant, which BDF keeps to rounding, so long runs do not creep
 * numerically (in pressure form the oil mass drifts by the pressure tolerance times V/beta
 * every step). hsu_run integrates this form. The pressures are recovered by G^-1. */
void hsu_unit_to_mass(const struct hsu_params *p, double z, const double y[4], double ym[4]);
/* Pressure form from mass form: 0, or 1 if a volume or mass is <= 0 (y[2], y[3] then NaN). */
int hsu_unit_from_mass(const struct hsu_params *p, double z, const double ym[4], double y[4]);
/* RHS in mass form (same return convention as hsu_unit_rhs; force without mp*d2z/dt2). */
int hsu_unit_rhs_mass(const struct hsu_params *p, double z, double zd, const double ym[4],
                      double ydot[4], double *force);
/* Analytic Jacobian in mass form, outputs as hsu_unit_jac (dzd is 0: the rod's velocity
 * enters only through the volumes). Returns 0, or 1 outside the domain. */
int hsu_unit_jac_mass(const struct hsu_params *p, double z, double zd, const double ym[4],
                      double J[4][4], double dz[4], double dzd[4], double dF[4], double *dF_dz,
                      double *dF_dzd);

/* The three volumes whose zero is stroke_exceeded: g[0] = Vu (upper), g[1] = Vl (lower),
 * g[2] = V0 - Af*x (gas). */
void hsu_unit_volumes(const struct hsu_params *p, double z, const double y[4], double g[3]);

/* Gas pressure pg(x). */
double hsu_gas_pressure(const struct hsu_params *p, double x);

/* ---- rod excitations (MODEL 1.6) */

enum hsu_excitation_type { HSU_EXC_SINE, HSU_EXC_SAMPLES };

struct hsu_excitation {
  int type;            /* enum hsu_excitation_type */
  double amplitude;    /* sine: A, m, > 0 */
  double frequency;    /* sine: f, Hz, > 0; samples: optional (0 = analyse the whole record) */
  int cycles;          /* sine (and samples with a frequency): cycles simulated / analysed;
                          samples with a frequency: 0 = the whole cycles the record holds */
  int settle_cycles;   /* cycles not analysed (start-up transient), 0 <= settle < cycles */
  const double *t;     /* samples: times, s, strictly increasing, borrowed */
  const double *z;     /* samples: rod displacement, m, borrowed */
  size_t n;            /* samples: count, >= 4 */
};


/* ---- validity diagnostics (MODEL 6.1)
 *
 * Accumulated over samples of the solver's solution (the unit: its analysed output samples;
 * a vehicle station: its output samples in the metrics window). Output samples, not internal
 * steps: every diagnostic is then a function of the solution at fixed times, which converges
 * with the tolerance as MODEL 5 asks (a maximum over internal steps moves with the step
 * control), and it can be found again in the series. A peak between two samples is missed:
 * for a smooth peak the relative miss is about (pi/spc)^2/2 (1.2e-4 at 200 samples a cycle). */
enum hsu_chamber { HSU_CHAMBER_LOWER = 0, HSU_CHAMBER_UPPER = 1, HSU_CHAMBER_GAS = 2,
                   HSU_CHAMBER_NONE = -1 };

struct hsu_diag {
  double max_pressure;             /* Pa, largest of p1, p2 */
  double min_pressure;             /* Pa, smallest of p1, p2 */
  double max_jet_velocity;         /* m/s, largest sqrt(2/rho)*|dp|/(dp^2 + pt^2)^(1/4) */
  double min_gas_volume_fraction;  /* -, smallest (V0 - Af*x)/V0 */
  double mean_dissipated_power;    /* W: unit E*f (a record without frequency: the trapezoid
                                      of F dz over the analysed time); station: mean F_u*dz/dt */
  double t_max_pressure, t_min_pressure, t_max_jet_velocity, t_min_gas_volume; /* s */
  int chamber_max_pressure, chamber_min_pressure; /* enum hsu_chamber */
  size_t samples;                  /* samples accumulated (0: the values are not defined) */
};

/* Resets d before the first hsu_diag_add (extremes at +-infinity, samples 0). */
void hsu_diag_reset(struct hsu_diag *d);
/* Adds the sample y = (x, dx/dt, p1, p2) (pressure form) at time t (s). Pure. */
void hsu_diag_add(const struct hsu_params *p, double t, const double y[4], struct hsu_diag *d);
/* The jet speed through an orifice or valve at pressure drop dp (Pa): q/(Cd*A) of the
 * regularised law, sqrt(2/rho)*|dp|/(dp^2 + pt^2)^(1/4), m/s. */
double hsu_jet_velocity(const struct hsu_params *p, double dp);

/* The five conditions of MODEL 6.1 (one warning each at most per unit or station). */
enum hsu_warning_code {
  HSU_W_CAVITATION = 0,        /* min_pressure < vapour_pressure */
  HSU_W_PRESSURE_OVER_RATING,  /* max_pressure > rated_pressure */
  HSU_W_JET_VELOCITY,          /* max_jet_velocity > 0.3*sqrt(beta/rho) */
  HSU_W_GAS_OVERCOMPRESSION,   /* min_gas_volume_fraction < 0.1 */
  HSU_W_HEATING,               /* mean_dissipated_power/(rho*c_oil*(V1 + V2)) > 1 K/s */
  HSU_W_OUTSIDE_FIT_RANGE,     /* a vehicle's hsu_polynomial station outside its fit range
                                  (MODEL 6.4; value: fraction of the time, time: first) */
  HSU_W_COUNT
};
#define HSU_JET_SOUND_FRACTION 0.3 /* of sqrt(beta/rho): beyond it the oil's compressibility
                                      in the jet matters (Mach 0.3, the usual limit of the
                                      incompressible orifice law) */
#define HSU_GAS_MIN_FRACTION 0.1   /* of V0: the polytropic law far outside its range below */
#define HSU_OIL_HEAT_CAPACITY 1900.0 /* c_oil, J/(kg K), mineral hydraulic oil */
#define HSU_HEATING_LIMIT 1.0      /* K/s of adiabatic oil temperature rise */

struct hsu_warning {
  int code;      /* enum hsu_warning_code */
  double value;  /* the diagnostic that met the condition (Pa, m/s, -, K/s) */
  double limit;  /* the limit it passed, same unit */
  double time;   /* s, when the extreme value was seen; NAN for heating (a mean) */
  int chamber;   /* enum hsu_chamber (NONE for jet_velocity and heating) */
};

/* The warnings the diagnostics meet, in code order, into w[HSU_W_COUNT]. Returns the count
 * (0 when d has no samples). */
int hsu_diag_warnings(const struct hsu_params *p, const struct hsu_diag *d,
                      struct hsu_warning w[HSU_W_COUNT]);
/* "cavitation", "pressure_over_rating", "jet_velocity", "gas_overcompression", "heating",
 * "outside_fit_range". */
const char *hsu_warning_name(int code);
/* "lower", "upper", "gas", or NULL for HSU_CHAMBER_NONE. */
const char *hsu_chamber_name(int chamber);

/* ---- results */

/* MODEL 1.7. gas_hysteresis_energy (MODEL 6.3, thermal gas; has_gas_hysteresis): the work
 * absorbed by the gas over the last cycle, -(loop integral of pg dVg), J: the heat it lost to
 * the wall. For a samples run without a frequency the per-cycle metrics (energy, equivalent
 * damping and stiffness) are not defined: has_cycle_metrics is 0 and those fields are 0 (the
 * API writes them as null). The crossing-based members (mid-stroke forces, spring/damping
 * split) are defined for every record: the last crossings of the analysed samples (MODEL 3;
 * API.md's 2026-12-16 revision), null only when the record has no crossing of that
 * direction. */
struct hsu_summary {
  double compression_force_max;        /* N */
  double rebound_force_min;            /* N */
  double mid_stroke_force_compression; /* N */
  double mid_stroke_force_rebound;     /* N */
  double spring_force_mid;             /* N */
  double damping_force_mid;            /* N */
  double dissipated_energy_per_cycle;  /* J */
  double equivalent_damping;           /* N s/m */
  double equivalent_stiffness;         /* N/m */
  double min_pressure;                 /* Pa, lowest of p1, p2 over the analysed samples */
  int has_cycle_metrics;               /* 1 if energy, equivalent damping and stiffness (whole
                                          cycles) are set */
  int has_mid_compression;             /* 1 if an upward zero crossing was found */
  int has_mid_rebound;                 /* 1 if a downward zero crossing was found */
  int has_compression_branch;          /* 1 if some analysed sample has dz/dt > 0 (else
                                          compression_force_max is 0) */
  int has_rebound_branch;              /* 1 if some analysed sample has dz/dt < 0 (else
                                          rebound_force_min is 0) */
  double gas_hysteresis_energy;        /* J per cycle (thermal gas with cycles), else 0 */
  int has_gas_hysteresis;
  struct hsu_diag diag;                /* MODEL 6.1 over the analysed samples
                                          (diag.min_pressure == min_pressure) */
  int n_warnings;                      /* the conditions diag meets (hsu_diag_warnings) */
  struct hsu_warning warnings[HSU_W_COUNT];
};

/* Output series: one value per output sample (MODEL 1.6), solver solution at that time. */
struct hsu_series {
  size_t n;
  double *t, *z, *velocity, *force, *p1, *p2, *pg, *x; /* s, m, m/s, N, Pa, Pa, Pa, m */
  double *gas_temperature;    /* K, thermal gas only (NULL otherwise) */
  size_t analysed_first, analysed_last; /* indices of the analysed window, both included */
};


struct hsu_result {
  struct hsu_summary summary;
  struct hsu_series series;   /* always filled (the API decides whether to publish it) */
  struct sim_solver_stats solver;
};

/* Size limits (a run's memory is 8 doubles per output sample: 64 MB at the limit). */
#define HSU_MAX_SAMPLES 1000000    /* output samples of a run, and samples of a record */
#define HSU_MAX_SWEEP_CASES 10000  /* cases of a sweep */

/* Runs the unit under an excitation. samples_per_cycle: output samples per period for a sine
 * (and a samples record with a frequency); a samples record without a frequency is output at
 * its own times. On success returns 0 and fills *out (release with hsu_result_free).
 * On failure returns -1, fills err (SIM_E_INVALID for bad params/excitation, SIM_E_STROKE with
 * time and chamber, SIM_E_PRESSURE, SIM_E_SOLVER, SIM_E_CANCELLED, SIM_E_TIMEOUT, SIM_E_NOMEM)
 * and leaves *out empty.
 * Error fields are JSON Pointers relative to the job's `inputs` object: "/unit/<name>" (as
 * hsu_params_check, prefixed), "/excitation/amplitude", "/excitation/frequency",
 * "/excitation/cycles", "/excitation/settle_cycles", "/excitation/t/<i>", "/excitation/z/<i>",
 * "/samples_per_cycle" (SIM_E_LIMIT: more than HSU_MAX_SAMPLES output samples).
 * Sine: output at t_k = k/(f*spc), k = 0..cycles*spc; analysed k = settle*spc..cycles*spc.
 * Samples with a frequency f: output at t_k = t[0] + k/(f*spc) (the spline resampled), cycles
 * = exc->cycles if > 0, else the whole cycles the record holds; analysed as a sine with A =
 * half the range of z over the analysed samples. Samples without a frequency: output at the
 * record's own times, everything analysed, no cycle metrics.
 * The initial volumes at z(t0) must be positive: else SIM_E_INVALID naming the chamber's
 * volume parameter ("/unit/lower_chamber_volume" ...). */
int hsu_run(const struct hsu_params *p, const struct hsu_excitation *exc, int samples_per_cycle,
            const struct sim_control *ctl, struct hsu_result *out, struct sim_err *err);

/* Releases the arrays of a result; NULL-safe; leaves *r zeroed. */
void hsu_result_free(struct hsu_result *r);

/* ---- sweep (MODEL 1.8): amplitudes x frequencies, amplitude-major order
 * (case i = ia*nf + jf). One failing case does not stop the others: its err is filled. */
struct hsu_sweep_case {
  double amplitude, frequency;
  int status;                 /* 0 ok, -1 failed (see err) */
  struct sim_err err;
  struct hsu_result result;
};

/* Runs the sweep; cases[] (na*nf entries, caller-allocated) is filled. The excitation
 * template supplies cycles and settle_cycles. Progress is reported over the whole sweep.
 * Returns 0 if it ran (even when some cases failed), -1 for invalid arguments or
 * cancellation (err filled). Free each case's result with hsu_result_free (on -1 the results
 * are already freed). Error fields: "/unit/<name>", "/amplitudes/<i>", "/frequencies/<j>",
 * "/cycles", "/settle_cycles", "/samples_per_cycle". */
int hsu_sweep(const struct hsu_params *p, const double *amplitudes, size_t na,
              const double *frequencies, size_t nf, int cycles, int settle_cycles,
              int samples_per_cycle, const struct sim_control *ctl,
              struct hsu_sweep_case *cases, struct sim_err *err);

/* ---- force-displacement fit (MODEL 1.9) */

#define HSU_FIT_MAX_DEGREE 8

struct hsu_fit {
  int degree;
  double a[HSU_FIT_MAX_DEGREE + 1];   /* ascending coefficients, F = sum a_k z^k */
  double r2;                          /* coefficient of determination */
  double rms_residual;                /* N */
};

/* Least squares polynomial of degree 1..HSU_FIT_MAX_DEGREE of f against z (n points,
 * n > degree, z not constant, all finite). Solved by LAPACK (QR) on scaled z.
 * Returns 0, or -1 with err (field "/data/z" etc.). */
int hsu_fit_poly(const double *z, const double *f, size_t n, int degree, struct hsu_fit *out,
                 struct sim_err *err);

/* ---- natural cubic spline (samples excitation; also used by the ride road profile) */

struct hsu_spline {
  size_t n;
  double *x, *y, *m; /* knots, values, second derivatives (owned) */
};

/* Builds a natural cubic spline through (x[i], y[i]); x strictly increasing, n >= 2.
 * Returns 0 or -1 with err. Release with hsu_spline_free. */
int hsu_spline_init(struct hsu_spline *s, const double *x, const double *y, size_t n,
                    struct sim_err *err);
/* Value, first and second derivative at t (any of the outputs may be NULL); outside the
 * knots the end cubic is extended linearly (value and slope), curvature 0. */
void hsu_spline_eval(const struct hsu_spline *s, double t, double *y, double *dy, double *d2y);
void hsu_spline_free(struct hsu_spline *s);

#endif
