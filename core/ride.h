/*
 * ride.h - the 8-DOF half-vehicle ride model of MODEL.md sections 2 and 3.
 *
 * Coordinates (MODEL 2.1): x forward, z up; body bounce zb (up +), pitch th (nose up +),
 * station positions l_i forward of the CG, wheel displacements zw_i (up +), all deviations
 * from the static equilibrium on level ground. Suspension deflection (compression +):
 *   d_i = zw_i - (zb + l_i*th)
 * Equations (MODEL 2.2); dF_i (suspension force minus static W_i) pushes the body up and the
 * wheel down, T_i is the track/wheel spring force change:
 *   mb*zb''   = sum_i dF_i
 *   Jy*th''   = sum_i l_i*dF_i
 *   mw*zw_i'' = -dF_i + T_i,   T_i = kw*(zr_i - zw_i) + cw*(zr_i' - zw_i')
 * Unilateral contact: the total track force mw*g + W_i + T_i is clipped at zero.
 * Suspension types:
 *   torsion_bar     dF_i = k_i*d_i + c_i*d_i'
 *   hsu_polynomial  dF_i = r_i*(P(r_i*d_i) - P(0)) + c_i*d_i'   (P in rod coordinates)
 *   hsu             the unit of hsu.h at every station, rod z = r_i*d_i, dF_i = r_i*F_u - W_i
 *                   (F_u without the mp*z'' term), automatic charge
 *                   P0_i = W_i/(r_i*Ar) - mf*g/Af + p_amb; 4 unit states per station.
 * DOF order everywhere (modes, matrices): [zb, th, zw_1 .. zw_n].
 *
 * Error fields: the check functions name fields relative to the object they are given
 * (ride_vehicle_check: "/body_mass", "/suspension/stiffness"; ride_road_check: "/x").
 * The run functions prefix them with "/vehicle" and "/road" and name their own arguments
 * "/duration", "/output_rate", "/analysis_start", "/frequencies", "/amplitude", ... (the
 * input names of API.md); the API prefixes "/inputs". For ride-compare, call
 * ride_vehicle_check on each vehicle first and prefix "/vehicles/<k>" yourself.
 *
 * Reentrant: no globals; every run owns its SUNContext. No I/O. Arrays given to the core are
 * borrowed for the duration of the call; arrays in results are owned by the result and
 * released by its _free function.
 */
#ifndef RIDE_H
#define RIDE_H

#include <stddef.h>
#include <stdint.h>

#include "hsu.h"
#include "sim_err.h"

#define RIDE_MIN_STATIONS 2
#define RIDE_MAX_STATIONS 12
#define RIDE_MAX_DOF (RIDE_MAX_STATIONS + 2)
#define RIDE_MAX_POLY_DEGREE 8
/* Samples per run, k = 0..round(duration*output_rate): metrics are accumulated on the fly, so
 * the bound is run time (2e6 samples: 2000 s at 1 kHz, several seconds of CPU for torsion bars). */
#define RIDE_MAX_SAMPLES 2000000
/* With series requested: 28 doubles a sample for 6 stations, 200000 samples = 45 MB of series
 * (and ~100 MB of JSON); longer series are refused ("/duration"), not truncated. */
#define RIDE_MAX_SERIES_SAMPLES 200000
#define RIDE_MAX_HARMONICS 100000   /* iso8608 harmonics (cost per RHS is O(harmonics)) */
#define RIDE_MAX_PROFILE_POINTS 10000000
#define RIDE_MAX_FREQUENCIES 1000   /* frequency-response points per call */

enum ride_contact { RIDE_CONTACT_BILATERAL = 0, RIDE_CONTACT_UNILATERAL = 1 };

enum ride_suspension_type {
  RIDE_SUSP_TORSION_BAR = 0,
  RIDE_SUSP_HSU_POLYNOMIAL = 1,
  RIDE_SUSP_HSU = 2
};

/* Gas charge of `hsu` stations. Only automatic load levelling (MODEL 2.2) is defined. */
enum ride_charge { RIDE_CHARGE_AUTO = 0 };

/* Per-station arrays come with a count: 1 = the one value applies to every station,
 * n_stations = one value per station; any other count is an error naming the field
 * (SIM_E_INVALID, "/suspension/stiffness": "needs 1 or 6 values"). A count of 0 means
 * "not given": allowed only where the field has a default (motion_ratio -> 1,
 * damping of hsu_polynomial -> 0) or the type does not use it. */
struct ride_suspension {
  int type;                                  /* enum ride_suspension_type */
  /* torsion_bar */
  double stiffness[RIDE_MAX_STATIONS];       /* k_i, wheel rate, N/m, >= 0 */
  int n_stiffness;
  /* torsion_bar and hsu_polynomial */
  double damping[RIDE_MAX_STATIONS];         /* c_i, N s/m, >= 0 */
  int n_damping;
  /* hsu_polynomial and hsu */
  double motion_ratio[RIDE_MAX_STATIONS];    /* r_i, rod travel per wheel travel, -, > 0 */
  int n_motion_ratio;
  /* hsu_polynomial: F = sum_k a_k z^k in rod coordinates (z m, F N), ascending a0..aN */
  double coefficients[RIDE_MAX_POLY_DEGREE + 1]; /* a_k, N/m^k */
  int n_coefficients;                        /* N + 1, 2..RIDE_MAX_POLY_DEGREE + 1 */
  /* hsu_polynomial (MODEL 6.4): the rod displacements the fit was made on, [lo, hi] m
   * (lo < hi, finite); outside it the force follows P's tangent at the nearer end. has_range
   * 0: P everywhere (the paper's method as it is) */
  double range[2];
  int has_range;
  /* hsu */
  struct hsu_params unit;                    /* the station unit; its P0 is replaced by the
                                                automatic charge, its mp is lumped into the
                                                wheel (ignored) */
  int charge;                                /* enum ride_charge */
};

struct ride_vehicle {
  double body_mass;                          /* mb, kg, > 0 (half vehicle) */
  double body_pitch_inertia;                 /* Jy, kg m^2, > 0 */
  double wheel_mass;                         /* mw, kg, > 0 (per station) */
  double wheel_stiffness;                    /* kw, track/wheel spring, N/m, > 0 */
  double wheel_damping;                      /* cw, N s/m, >= 0 */
  int n_stations;                            /* RIDE_MIN_STATIONS..RIDE_MAX_STATIONS */
  double station_positions[RIDE_MAX_STATIONS]; /* l_i, m forward of the CG, station 1 first,
                                                  strictly decreasing (station 1 leads) */
  double seat_position;                      /* x_seat, m forward of the CG */
  int contact;                               /* enum ride_contact */
  double gravity;                            /* g, m/s^2, > 0 */
  struct ride_suspension suspension;
};

/* ---- defaults (MODEL 2.3, 2.6; sim_presets.c): the presets of the API as core structs, for
 * tests; their numbers are stated once, in sim_presets.h, which api/'s preset table expands. */

/* `bmp1` with the `bmp1-torsion-bar` suspension (MODEL 2.3, 2.6). */
void ride_vehicle_bmp1(struct ride_vehicle *v);
/* `bmp1-torsion-bar`: k = 1e5 N/m at every station, c = 1.5e4 N s/m at stations 1 and 6. */
void ride_suspension_bmp1_torsion_bar(struct ride_suspension *s);
/* `hsu` suspension with the `bmp1-station-unit` unit, r = 1, charge auto. */
void ride_suspension_bmp1_hsu(struct ride_suspension *s);
/* The `bmp1-station-unit` unit parameters (MODEL 2.3; mp, p_amb, g from 1.5; P0 = 2e6 as a
 * placeholder, replaced by the automatic charge in a vehicle). */
void ride_unit_bmp1_station(struct hsu_params *p);

/* Checks every field (finite, in range, array counts, station order). Fields relative to the
 * vehicle ("/body_mass"). Returns 0 or -1 with err (SIM_E_INVALID). For `hsu` stations also
 * checks the unit (hsu_params_check, "/suspension/unit/<name>") and that the automatic charge
 * is positive and the static state has positive volumes. */
int ride_vehicle_check(const struct ride_vehicle *v, struct sim_err *err);

/* Static loads W_i (N, the suspension force at rest) and, for `hsu` stations, the automatic
 * charge P0_i (Pa; p0 may be NULL; set to 0 for other types). MODEL 2.2 and 3:
 * all-torsion_bar: k'_i = k_i*kw/(k_i + kw), W_i = k'_i*(a + b*l_i) with sum W_i = mb*g and
 * sum W_i*l_i = 0; otherwise W_i = a + b*l_i with the same two conditions.
 * Returns 0 or -1 with err (also when a torsion-bar W_i comes out <= 0). */
int ride_static_loads(const struct ride_vehicle *v, double W[RIDE_MAX_STATIONS],
                      double p0[RIDE_MAX_STATIONS], struct sim_err *err);

/* ---- roads (MODEL 2.4) */

enum ride_road_type {
  RIDE_ROAD_SINE = 0,
  RIDE_ROAD_SINE_TIME = 1,
  RIDE_ROAD_BUMP = 2,
  RIDE_ROAD_ISO8608 = 3,
  RIDE_ROAD_PROFILE = 4,
  RIDE_ROAD_FLAT = 5,
  RIDE_ROAD_HALF_ROUND = 6 /* ride-limit's obstacle envelope (ride_limit.h); not an API road */
};

struct ride_road {
  int type;              /* enum ride_road_type */
  double speed;          /* v, m/s; > 0, except flat (>= 0) and sine_time with in_phase (>= 0,
                            unused) */
  /* sine: zr = A sin(2 pi x/lambda), x >= 0; sine_time: zr_i = A sin(2 pi f (t - tau_i)),
   * t >= tau_i, tau_i = (l_1 - l_i)/v (0 with in_phase) */
  double amplitude;      /* A, m, > 0 */
  double wavelength;     /* sine: lambda, m, > 0 */
  double frequency;      /* sine_time: f, Hz, > 0 */
  int in_phase;          /* sine_time: 1 = every tau_i = 0 (pure heave) */
  /* bump (haversine): zr = h/2 (1 - cos(2 pi (x - x0)/L)), x0 <= x <= x0 + L */
  double height;         /* h, m, finite, != 0 (negative = a pothole) */
  double length;         /* L, m, > 0 */
  double x0;             /* m, >= 0 */
  /* half_round: wheel-centre envelope over a half cylinder of radius `height` whose front edge
   * is at x0: zr = sqrt((h + R)^2 - d^2) - R for |d| <= sqrt(2 R h + h^2), d = x - x0 - h */
  double radius;         /* R, road wheel radius, m, > 0 */
  /* iso8608: zr = w(x) sum_k sqrt(2 Gd(n_k) dn) cos(2 pi n_k x + phi_k), Gd = gd0 (n/0.1)^-2 */
  double gd0;            /* Gd(0.1 cycles/m), m^3, > 0 (ride_iso8608_gd0 maps a class) */
  uint64_t seed;         /* splitmix64 seed */
  int harmonics;         /* N, 1..RIDE_MAX_HARMONICS */
  double n_min, n_max;   /* cycles/m, 0 < n_min < n_max */
  double fade_in;        /* m, >= 0; w(x) = (1 - cos(pi x/fade_in))/2 for x < fade_in */
  /* profile: linear interpolation, zero outside [x_0, x_{n-1}] */
  const double *x;       /* m, strictly increasing, borrowed */
  const double *z;       /* m, borrowed */
  size_t n;              /* points, 2..RIDE_MAX_PROFILE_POINTS */
};

/* Fills a road with the API's defaults for its type (seed 0, harmonics 200, n_min 0.011,
 * n_max 2.83, fade_in 5, x0 0, in_phase 0); the type's required fields are left 0. */
void ride_road_defaults(struct ride_road *r, int type);

/* ISO 8608 class 'A'..'H' (either case) -> Gd0 in m^3 (16e-6 * 4^k). Returns 0 or -1. */
int ride_iso8608_gd0(char road_class, double *gd0);

/* Checks every field for its type; fields relative to the road ("/amplitude", "/x").
 * Profile: n matching arrays are the caller's job; x strictly increasing ("/x" with the
 * first offending index), all finite. */
int ride_road_check(const struct ride_road *r, struct sim_err *err);

/* A road prepared for evaluation (iso8608 harmonics precomputed; profile borrowed). */
struct ride_road_eval;

/* Returns 0 and a new *out (release with ride_road_eval_free), or -1 with err. */
int ride_road_eval_new(const struct ride_road *r, struct ride_road_eval **out,
                       struct sim_err *err);
void ride_road_eval_free(struct ride_road_eval *e);

/* Height zr (m) and slope dzr/dx (-) at road position x (m); for sine_time, which is a
 * function of time, not of x, both are 0. Any output may be NULL. The slope is analytic;
 * a profile's is the slope of the segment that starts at x (at a knot, the one to its right). */
void ride_road_height(const struct ride_road_eval *e, double x, double *zr, double *dzr_dx);

/* Road inputs under every wheel at time t (s): zr[i] (m) and dzr_dt[i] (m/s), wheel i at
 * x_i = v*t + (l_i - l_1). positions = l_i (m), n stations. Outputs may be NULL. */
void ride_road_inputs(const struct ride_road_eval *e, const double *positions, int n, double t,
                      double *zr, double *dzr_dt);

/* Prepares ride_road_inputs for these positions (n stations, copied): iso8608 then shares one
 * set of harmonic phasors between the wheels (the same values to round-off, ~3x cheaper);
 * other positions and other roads are evaluated as before. Returns 0, or -1 if out of memory
 * (e unchanged). */
int ride_road_eval_bind(struct ride_road_eval *e, const double *positions, int n);

/* splitmix64 (MODEL 3): advances *state and returns the next output. */
uint64_t ride_splitmix64(uint64_t *state);

/* ---- ISO 2631-1 weighting and absorbed power (MODEL 2.5): second-order sections by the
 * bilinear transform s = 2 fs (z - 1)/(z + 1), no pre-warping. */

enum ride_weighting {
  RIDE_WEIGHT_WK = 0,             /* vertical seat acceleration, ISO 2631-1 Wk */
  RIDE_WEIGHT_WE = 1,             /* rotational (pitch) acceleration, ISO 2631-1 We */
  RIDE_WEIGHT_ABSORBED_POWER = 2  /* Pradko-Lee: input ft/s^2, output squared = W */
};

#define RIDE_FILTER_MAX_SECTIONS 4

/* One section: y[k] = b0 x[k] + b1 x[k-1] + b2 x[k-2] - a1 y[k-1] - a2 y[k-2]
 * (transposed direct form II state s1, s2). */
struct ride_sos {
  double b0, b1, b2, a1, a2;
  double s1, s2;                  /* state */
};

struct ride_filter {
  int n_sections;
  struct ride_sos sec[RIDE_FILTER_MAX_SECTIONS];
};

/* Designs the weighting as cascaded sections at sample rate fs (Hz, > 0 and above twice the
 * highest corner: the Wk/We band edge f2 = 100 Hz needs fs > 200 Hz; absorbed power's poles
 * need fs > 20 Hz). State zeroed. Returns 0 or -1 with err ("/output_rate"). */
int ride_filter_design(int weighting, double fs, struct ride_filter *f, struct sim_err *err);
void ride_filter_reset(struct ride_filter *f);
/* One sample through the cascade. */
double ride_filter_step(struct ride_filter *f, double x);
/* |H(e^{j 2 pi f/fs})| of the discrete cascade. */
double ride_filter_magnitude(const struct ride_filter *f, double freq, double fs);
/* |H(j 2 pi f)| of the continuous weighting (MODEL 2.5's formulas). */
double ride_weighting_magnitude(int weighting, double freq);

/* ---- ride run (MODEL 2.5, 3) */

struct ride_run_options {
  double duration;        /* s, > 0 */
  double output_rate;     /* Hz, 200..1e6 (the Wk/We band edge is 100 Hz), default 1000 */
  double analysis_start;  /* s, 0 <= analysis_start < duration */
  int series;             /* 1 = fill result->series (bounded by RIDE_MAX_SERIES_SAMPLES) */
};

struct ride_summary {
  double body_displacement_rms, body_displacement_peak;     /* m */
  double body_acceleration_rms, body_acceleration_peak;     /* m/s^2 */
  double pitch_angle_rms, pitch_angle_peak;                 /* rad */
  double pitch_acceleration_rms, pitch_acceleration_peak;   /* rad/s^2 */
  double seat_acceleration_rms, seat_acceleration_peak;     /* m/s^2 */
  double seat_acceleration_wk_rms;                          /* m/s^2, ISO 2631-1 Wk */
  double seat_vdv;                                          /* m/s^1.75 */
  double seat_absorbed_power;                               /* W */
  double pitch_acceleration_we_rms;                         /* rad/s^2, ISO 2631-1 We */
  int liftoff_count;                                        /* MODEL 3, summed over stations */
};

struct ride_station_summary {
  double deflection_min, deflection_max;  /* d_i over the window, m (compression +) */
  double track_force_min;                 /* track force mw*g + W_i + T_i over the window as
                                             applied (clipped at 0 with unilateral contact;
                                             API.md's 2026-12-16 revision), N */
  double track_force_min_unclipped;       /* the same without the clipping (lift-offs count
                                             its sign changes, MODEL 3), N */
  int liftoff_count;                      /* this station's share of the summary's count */
  double static_load;                     /* W_i, N */
  double charge_pressure;                 /* hsu: automatic P0_i, Pa; 0 otherwise */
  int has_diag;                           /* hsu: 1 (diag is set); 0 for other types */
  struct hsu_diag diag;                   /* hsu: MODEL 6.1 over the window's samples; mean
                                             dissipated power = mean of F_u*dz/dt (rod) */
  double deflection_velocity_rms;         /* hsu: RMS of d_i' over the window, m/s */
  int has_gas_thermal;                    /* hsu with gas_model thermal (MODEL 6.3): the
                                             three members below are set */
  double gas_hysteresis_energy;           /* J: the work the gas absorbed over the window,
                                             -(integral of pg dVg), trapezoid over the
                                             window's samples; the heat it lost to the wall
                                             plus its internal energy's change
                                             P0 V0/((gamma - 1) T0)*(T_end - T_start) */
  double gas_temperature_min, gas_temperature_max; /* K, over the window's samples */
  double outside_fit_range;               /* hsu_polynomial with a range: fraction of the
                                             window's samples with r*d_i outside it, - */
  int n_warnings;                         /* hsu: the conditions diag meets; hsu_polynomial:
                                             outside_fit_range when the fraction is > 0 */
  struct hsu_warning warnings[HSU_W_COUNT];
};

/* Series at t_k = k/output_rate, k = 0..n-1 (n = round(duration*output_rate) + 1). Every
 * value is the solver's solution at t_k; accelerations from the equations of motion.
 * Per-station arrays are station-major: deflection[i*n + k] is station i (0-based) at t_k. */
struct ride_series {
  size_t n;
  int n_stations;
  double *t;                  /* s */
  double *zb, *th;            /* m, rad */
  double *zb_velocity;        /* m/s */
  double *th_velocity;        /* rad/s */
  double *zb_acceleration;    /* m/s^2 */
  double *th_acceleration;    /* rad/s^2 */
  double *seat_acceleration;  /* m/s^2, zb'' + x_seat*th'' */
  double *seat_acceleration_wk; /* m/s^2, Wk-weighted (filter from t = 0, zero state) */
  double *zw;                 /* n_stations*n: wheel displacement, m */
  double *zr;                 /* n_stations*n: road height under the wheel, m */
  double *deflection;         /* n_stations*n: d_i, m */
  double *force;              /* n_stations*n: dF_i, N */
  double *track_force;        /* n_stations*n: total track force mw*g + W_i + T_i (clipped at 0
                                 with unilateral contact), N */
  double *p1, *p2;            /* hsu: n_stations*n: the unit's lower and upper chamber
                                 pressures, Pa; NULL for other types */
  double *gas_temperature;    /* hsu with the thermal gas: n_stations*n, K; NULL otherwise */
  size_t analysis_first;      /* first sample index with t_k >= analysis_start */
};

struct ride_result {
  struct ride_summary summary;
  int n_stations;
  struct ride_station_summary stations[RIDE_MAX_STATIONS];
  int has_fit_range;             /* hsu_polynomial with a range: stations carry
                                    outside_fit_range (MODEL 6.4) */
  struct ride_series series;     /* empty (n = 0, NULL arrays) unless options.series */
  struct sim_solver_stats solver;
  int unilateral;                /* the vehicle's contact was unilateral */
};

/* Runs the vehicle over the road from the static equilibrium (all states 0 at t = 0).
 * Returns 0 and fills *out (release with ride_result_free), or -1 with err:
 * SIM_E_INVALID ("/vehicle/...", "/road/...", "/duration", "/output_rate", "/analysis_start"),
 * SIM_E_LIMIT ("/duration": more than RIDE_MAX_SAMPLES samples, or RIDE_MAX_SERIES_SAMPLES
 * with series), SIM_E_STROKE (time, chamber, station 1-based), SIM_E_PRESSURE, SIM_E_SOLVER,
 * SIM_E_CANCELLED, SIM_E_TIMEOUT, SIM_E_NOMEM; *out left empty. ctl may be NULL.
 * Default tolerances (MODEL 5; ctl->rtol, atol_scale, tol_factor override, sim_tolerances):
 * torsion_bar/hsu_polynomial rtol 1e-8, atol 1e-10 m (rad) and 1e-8 m/s (rad/s); hsu rtol
 * 1e-8, atol 1e-11 m, 1e-9 m/s, floating piston 1e-8 m and 1e-5 m/s, pressures 1e-7*P0_i
 * (ride_impl.h says how they were chosen). The result's solver member reports them. */
int ride_run(const struct ride_vehicle *v, const struct ride_road *road,
             const struct ride_run_options *opt, const struct sim_control *ctl,
             struct ride_result *out, struct sim_err *err);

/* Releases the series of a result; NULL-safe; leaves *r zeroed. */
void ride_result_free(struct ride_result *r);

/* ---- frequency response (MODEL 2.7, 3) */

struct ride_fr_options {
  double amplitude;        /* road amplitude A, m, > 0 (default 0.01) */
  double speed;            /* v, m/s, > 0 unless in_phase (sets tau_i = (l_1 - l_i)/v) */
  int in_phase;            /* 1 = pure heave */
  int cycles;              /* minimum periods, >= analysis_cycles + 1 (default 20) */
  double settle_time;      /* s, >= 0 (default 10); periods = max(cycles,
                              ceil(settle_time*f) + analysis_cycles) */
  int analysis_cycles;     /* >= 1 (default 5): the last ones go into the DFT */
  int samples_per_cycle;   /* >= 8 (default 200) */
};

/* Fills the API's defaults (amplitude 0.01, speed 0, in_phase 0, cycles 20, settle_time 10,
 * analysis_cycles 5, samples_per_cycle 200). speed must then be set unless in_phase. */
void ride_fr_defaults(struct ride_fr_options *o);

/* One frequency. Amplitudes per unit road amplitude: |X|/A from
 * 2/N |sum_k y_k exp(-i w t_k)| over the last analysis_cycles periods (half-open).
 * phase_* = arg of the same sum relative to the road at station 1 (rad, of sin(w t)),
 * for information. */
struct ride_fr_point {
  double frequency;           /* Hz */
  double body_bounce;         /* m/m */
  double pitch;               /* rad/m */
  double body_acceleration;   /* (m/s^2)/m */
  double pitch_acceleration;  /* (rad/s^2)/m */
  double body_bounce_phase;   /* rad */
  double pitch_phase;         /* rad */
  int periods;                /* periods simulated (the settling rule) */
  struct sim_solver_stats solver;
};

/* Time-domain response at one frequency (Hz, > 0): a sine_time run from the static
 * equilibrium. Independent per frequency, so the API may spread frequencies over workers.
 * Tolerances as ride_run, except (when ctl->rtol is 0) rtol 1e-6 for non-hsu vehicles, and
 * 1e-4 for them before the DFT window (the transient that is not analysed; ride_fr.c).
 * Progress runs 0..1 over this frequency. Returns 0 or -1 with err ("/frequencies" for a bad
 * frequency, "/amplitude", "/speed", "/cycles", ... for bad options, run errors as
 * ride_run). */
int ride_frequency_response_point(const struct ride_vehicle *v, const struct ride_fr_options *o,
                                  double frequency, const struct sim_control *ctl,
                                  struct ride_fr_point *out, struct sim_err *err);

/* All frequencies in order (nf <= RIDE_MAX_FREQUENCIES), progress over the whole set;
 * out[nf] caller-allocated. Fails on the first failing frequency (err names it in text). */
int ride_frequency_response(const struct ride_vehicle *v, const struct ride_fr_options *o,
                            const double *frequencies, size_t nf, const struct sim_control *ctl,
                            struct ride_fr_point *out, struct sim_err *err);

/* 1 if every station is torsion_bar with bilateral contact (the exact response applies). */
int ride_vehicle_is_linear(const struct ride_vehicle *v);

/* Exact steady-state response of a linear vehicle: (K - w^2 M + i w C) X = F (LAPACKE zgesv)
 * with F from the road inputs A exp(i w (t - tau_i)). Same fields as the time-domain points
 * (periods = 0, solver zeroed). Returns -1 with SIM_E_INVALID ("/vehicle/suspension/type")
 * for a vehicle that is not linear. */
int ride_frequency_response_exact(const struct ride_vehicle *v, const struct ride_fr_options *o,
                                  const double *frequencies, size_t nf,
                                  struct ride_fr_point *out, struct sim_err *err);

/* MODEL 3's quasi-static wheel rate k_i = r^2 Ar dp/dz of each station of an hsu vehicle at
 * its automatic charge (N/m; the rate the modes use). Returns 0, or -1 with err (not hsu,
 * invalid vehicle). */
int ride_hsu_linear_rates(const struct ride_vehicle *v, double k[RIDE_MAX_STATIONS],
                          struct sim_err *err);

/* ---- modes (MODEL 2.7, 3) */

struct ride_mode {
  double frequency;          /* undamped natural frequency, Hz (ascending over modes) */
  double damped_frequency;   /* Hz, |Im lambda|/(2 pi) of the paired damped mode; 0 if that
                                mode is overdamped (a pair of real eigenvalues) */
  double damping_ratio;      /* -Re lambda/|lambda|; overdamped: -(l1 + l2)/(2 sqrt(l1 l2)) */
  double shape[RIDE_MAX_DOF];/* undamped shape, [zb (m), th (rad), zw_1..zw_n (m)], largest-
                                magnitude entry +1 */
  double mac;                /* modal assurance criterion of the pairing, 0..1: the damped
                                eigenvector's [positions; velocities/w] against the undamped
                                [shape; i shape] */
  int repeated;              /* 1 if another undamped frequency is within 1e-9 relative */
};

struct ride_modes {
  int n_dof;                              /* n_stations + 2 */
  struct ride_mode modes[RIDE_MAX_DOF];   /* ascending undamped frequency */
  double M[RIDE_MAX_DOF * RIDE_MAX_DOF];  /* mass matrix, row-major n_dof x n_dof */
  double K[RIDE_MAX_DOF * RIDE_MAX_DOF];  /* stiffness (hsu: quasi-static k_i), N/m etc. */
  double C[RIDE_MAX_DOF * RIDE_MAX_DOF];  /* damping of the mechanical DOFs (hsu: Cv only; the
                                             orifice damping lives in the unit states) */
};

/* Undamped modes from K v = w^2 M v (LAPACKE_dsygv); damped modes from the eigenvalues of
 * the state matrix (LAPACKE_dgeev): [0 I; -M^-1 K, -M^-1 C] for linear stations, the
 * Jacobian of the full RHS (unit states included) at the static state for `hsu` ones; damped
 * modes are paired one to one with the undamped ones by MAC (see ride_mode.mac).
 * hsu_polynomial stations: k_i = r^2 P'(0), c_i as given. Contact is taken as bilateral.
 * Returns 0 or -1 with err. */
int ride_modes(const struct ride_vehicle *v, struct ride_modes *out, struct sim_err *err);

#endif
