/*
 * ride_limit.h - ride-limiting speed (MODEL.md section 4): the NATO Reference Mobility Model's
 * two curves, built from ordinary ride runs (ride.h).
 *
 * Roughness (MODEL 4.1). The course's RMS elevation sigma: the road sampled every 0.1 m over
 * [0, L] (x_j = 0.1 j, j = 0..M, M = round(L/0.1), both ends included), its least-squares
 * line z = a + b x removed, sqrt(mean of the residual squared). The base course is scaled to a
 * requested sigma: iso8608 by Gd0 = Gd0_ref (sigma/sigma_ref)^2 (every harmonic's amplitude is
 * proportional to sqrt(Gd0), so sigma is proportional to sqrt(Gd0)); profile by z *
 * sigma/sigma_ref. A run at speed v lasts L/v and its metrics window starts at
 * (fade_in + l_1 - l_n)/v (iso8608; profile: (l_1 - l_n)/v); the figure is the run's
 * seat_absorbed_power (W).
 *
 * Obstacle (MODEL 4.2). A half cylinder of radius h with its front edge at x0; the road wheel
 * (radius R) centre follows the envelope
 *   zr(x) = sqrt((h + R)^2 - d^2) - R  for |d| <= c = sqrt(2 R h + h^2),  d = x - x0 - h,
 *   zr = 0 elsewhere
 * (road type RIDE_ROAD_HALF_ROUND of ride.h; kinks at d = -c and d = +c are solver
 * breakpoints). A run at speed v lasts until the last station is 3 s past x0 + h + c:
 * duration = (x0 + h + c + l_1 - l_n)/v + 3. The figure is max |y| of the seat acceleration
 * a_s = zb'' + x_seat th'' through a 4th-order Butterworth low-pass at 30 Hz over the whole run,
 * in g (the vehicle's gravity).
 *
 * Butterworth low-pass of order 4 (two second-order sections) by the bilinear transform
 * s = 2 fs (1 - z^-1)/(1 + z^-1) with the cutoff pre-warped, wa = 2 fs tan(pi fc/fs):
 *   H(s) = prod_{k=1,2} wa^2/(s^2 + 2 sin((2k - 1) pi/8) wa s + wa^2),
 * so that |H(e^{j 2 pi f/fs})| = 1/sqrt(1 + (tan(pi f/fs)/tan(pi fc/fs))^8) exactly.
 *
 * Speed search (MODEL 4.1, 4.2), per curve point: the listed speeds in increasing order up to
 * the first whose figure exceeds the limit; then bisection of [speed below, that speed]
 * (midpoint over the limit: new upper end, else new lower end) while the bracket is at least
 * speed_tolerance wide; the limit speed is the bracket's lower end. limited_by: the figure
 * (absorbed_power / peak_acceleration); max_speed when no listed speed exceeds (limit = the
 * largest listed speed); min_speed when the lowest does (no limit speed). A run that ends in
 * stroke_exceeded or invalid_pressure counts as over the limit (the unit bottomed out: no
 * crew rides that) and is reported with its error; any other run failure (solver, cancel,
 * timeout, memory) ends the search with that error.
 *
 * Reentrant, no I/O, no globals (as ride.h).
 */
#ifndef RIDE_LIMIT_H
#define RIDE_LIMIT_H

#include <stddef.h>

#include "ride.h"

#define RIDE_LIMIT_SAMPLE_STEP 0.1   /* m, MODEL 4.1's sampling of the course for its RMS */
#define RIDE_LIMIT_MAX_SPEEDS 200    /* listed speeds per search (each a whole ride run) */
/* Bisection halvings: from a bracket of at most 1e4 m/s (the listed speeds' bound in the API)
 * to a tolerance of at least 1e-6 m/s is 34 halvings; 64 is a safe bound on the run array. */
#define RIDE_LIMIT_MAX_BISECTIONS 64
#define RIDE_LIMIT_MAX_RUNS (RIDE_LIMIT_MAX_SPEEDS + RIDE_LIMIT_MAX_BISECTIONS)
#define RIDE_LIMIT_SETTLE_TIME 3.0   /* s past the obstacle's far envelope edge (MODEL 4.2) */
#define RIDE_LIMIT_LOWPASS_HZ 30.0   /* Butterworth cutoff of the obstacle peak (MODEL 4.2) */

/* RMS (m) of the road height over [0, course_length] (m, >= 2 samples' span, i.e. >= 0.1 m)
 * sampled every RIDE_LIMIT_SAMPLE_STEP with the least-squares line removed (each sample
 * evaluated once, ride_road_sample). e borrowed. NAN if out of memory. */
double ride_course_rms(const struct ride_road_eval *e, double course_length);

/* The same for a road description: builds its evaluator, measures. Returns 0 and *rms, or -1
 * with err (road fields relative to the road, "/course_length"). */
int ride_road_rms(const struct ride_road *r, double course_length, double *rms,
                  struct sim_err *err);

/* Scales a base course (iso8608 or profile) to RMS sigma (m, > 0) over course_length.
 * sigma_ref: the base's RMS (ride_road_rms), > 0. *out is a copy of base with gd0 replaced
 * (iso8608) or z pointing at zbuf (profile; zbuf has base->n elements, caller-owned, filled
 * with z*sigma/sigma_ref). *param: the Gd0 used (m^3) or the factor (-). Returns 0, or -1 with
 * err (SIM_E_INVALID "/type" for other road types, "/rms" for a bad sigma or a flat base). */
int ride_course_scale(const struct ride_road *base, double sigma_ref, double sigma,
                      double *zbuf, struct ride_road *out, double *param, struct sim_err *err);

/* The half-round road of height h (m, > 0), front edge x0 (m, >= 0), wheel radius R (m, > 0)
 * at speed v (m/s). The envelope must start on the road: x0 + h - sqrt(2 R h + h^2) >= 0,
 * checked by ride_road_check ("/x0"). */
void ride_road_half_round(struct ride_road *r, double h, double x0, double R, double v);

/* Designs the 4th-order Butterworth low-pass at cutoff fc (Hz) for sample rate fs (Hz),
 * 0 < fc < fs/2, as two sections of struct ride_filter (state zeroed). Returns 0 or -1 with
 * err ("/output_rate"). */
int ride_butterworth_lowpass(double fc, double fs, struct ride_filter *f, struct sim_err *err);

/* ---- one run of each kind */

/* Common inputs of a study. */
struct ride_limit_options {
  double course_length;   /* m, roughness runs; > fade_in + l_1 - l_n */
  double output_rate;     /* Hz, as ride_run (200..1e6) */
};

/* Absorbed power (W) of one run over a (scaled) course at speed v: ride_run with
 * duration = course_length/v, analysis_start as above; course->speed is replaced by v.
 * stats accumulates the run's solver counters and its simulated time (may be NULL).
 * Returns 0, or -1 with err (run errors as ride_run). */
int ride_limit_course_run(const struct ride_vehicle *veh, const struct ride_road *course,
                          const struct ride_limit_options *o, double v,
                          const struct sim_control *ctl, double *power,
                          struct sim_solver_stats *stats, double *simulated,
                          struct sim_err *err);

/* Peak (g) of the 30 Hz low-passed seat acceleration over a half-round obstacle (h, x0, R)
 * at speed v, over the whole run of duration (x0 + h + c + l_1 - l_n)/v + 3 s.
 * Returns 0, or -1 with err. stats/simulated as above. */
int ride_limit_obstacle_run(const struct ride_vehicle *veh, double h, double x0, double R,
                            const struct ride_limit_options *o, double v,
                            const struct sim_control *ctl, double *peak_g,
                            struct sim_solver_stats *stats, double *simulated,
                            struct sim_err *err);

/* Duration (s) of an obstacle run (the formula above), for callers and tests. */
double ride_limit_obstacle_duration(const struct ride_vehicle *veh, double h, double x0,
                                    double R, double v);

/* ---- the speed search */

enum ride_limited_by {
  RIDE_LIMITED_BY_FIGURE = 0,  /* absorbed_power or peak_acceleration */
  RIDE_LIMITED_BY_MAX_SPEED = 1,
  RIDE_LIMITED_BY_MIN_SPEED = 2
};

struct ride_limit_run {
  double speed;           /* m/s */
  double value;           /* the figure (W or g); NaN when the run failed (err.code set) */
  struct sim_err err;     /* code 0, or SIM_E_STROKE / SIM_E_PRESSURE (counted over the limit) */
};

struct ride_limit_point {
  int limited_by;                 /* enum ride_limited_by */
  double limit_speed;             /* m/s; NaN for min_speed */
  size_t n_runs;
  struct ride_limit_run runs[RIDE_LIMIT_MAX_RUNS]; /* in the order made */
};

/* Evaluates the figure at speed v. Returns 0 and *value, or -1 with err. */
typedef int (*ride_limit_eval_fn)(void *ud, double v, double *value, struct sim_err *err);

/* The search above over speeds[ns] (strictly increasing, > 0, 1..RIDE_LIMIT_MAX_SPEEDS),
 * tolerance tol (m/s, > 0), limit (> 0). progress (may be NULL) is called after every run
 * with the runs made so far. Returns 0 and fills *out, or -1 with err (a run failure that is
 * not a stroke or pressure failure; out->runs then holds the runs made before it). */
int ride_limit_search(const double *speeds, size_t ns, double tol, double limit,
                      ride_limit_eval_fn eval, void *ud, void (*progress)(void *pud, size_t runs),
                      void *pud, struct ride_limit_point *out, struct sim_err *err);

#endif
