/*
 * ride_limit.c - ride-limiting speed (MODEL 4): course RMS and scaling, the half-round run,
 * the 30 Hz Butterworth low-pass and the speed search. Equations in ride_limit.h.
 *
 * The roughness run is ride_run itself (so that a plain `ride` job at the same speed on the
 * same scaled course gives the same absorbed power to the last bit). The obstacle run
 * integrates through ride_integrate with a sample hook that computes only what it needs:
 * a_s = zb'' + x_seat th'' (the same expression as ride_run) through the low-pass, max |.|.
 */
#include "ride_limit.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

/* ---- RMS of a course */

double ride_course_rms(const struct ride_road_eval *e, double course_length)
{
  const double dx = RIDE_LIMIT_SAMPLE_STEP;
  size_t M = (size_t)llround(course_length / dx);
  size_t N = M + 1;
  /* the heights once (ride_road_sample: iso8608 by rotating phasors), then three passes */
  double *z = malloc(N * sizeof *z);
  if (!z || ride_road_sample(e, dx, N, z)) {
    free(z);
    return NAN;
  }
  /* two passes: means, then centred sums (the residual of a nearly linear road is many orders
   * below its mean, so the one-pass formula would cancel) */
  double xm = 0.0, zm = 0.0;
  for (size_t j = 0; j < N; j++) {
    xm += dx * (double)j;
    zm += z[j];
  }
  xm /= (double)N;
  zm /= (double)N;
  double sxx = 0.0, sxz = 0.0;
  for (size_t j = 0; j < N; j++) {
    double u = dx * (double)j - xm, w = z[j] - zm;
    sxx += u * u;
    sxz += u * w;
  }
  double b = sxx > 0.0 ? sxz / sxx : 0.0;
  /* residual r_j = w_j - b u_j: sum r^2 = sum w^2 - 2 b sxz + b^2 sxx, summed directly instead
   * (the difference form loses the digits of a road that is almost a ramp) */
  double srr = 0.0;
  for (size_t j = 0; j < N; j++) {
    double r = (z[j] - zm) - b * (dx * (double)j - xm);
    srr += r * r;
  }
  free(z);
  return sqrt(srr / (double)N);
}

int ride_road_rms(const struct ride_road *r, double course_length, double *rms,
                  struct sim_err *err)
{
  if (!isfinite(course_length) || course_length < RIDE_LIMIT_SAMPLE_STEP)
    return sim_err_set(err, SIM_E_INVALID, "/course_length",
                       "course_length must be >= %g m (got %g)", RIDE_LIMIT_SAMPLE_STEP,
                       course_length);
  struct ride_road_eval *e = NULL;
  if (ride_road_eval_new(r, &e, err))
    return -1;
  *rms = ride_course_rms(e, course_length);
  ride_road_eval_free(e);
  if (isnan(*rms))
    return sim_err_set(err, SIM_E_NOMEM, "", "out of memory for the course's %.0f samples",
                       floor(course_length / RIDE_LIMIT_SAMPLE_STEP) + 1.0);
  return 0;
}

int ride_course_scale(const struct ride_road *base, double sigma_ref, double sigma,
                      double *zbuf, struct ride_road *out, double *param, struct sim_err *err)
{
  if (!isfinite(sigma) || sigma <= 0.0)
    return sim_err_set(err, SIM_E_INVALID, "/rms", "rms must be finite and > 0 (got %g)", sigma);
  if (!isfinite(sigma_ref) || sigma_ref <= 0.0)
    return sim_err_set(err, SIM_E_INVALID, "/rms",
                       "the base course has no roughness to scale (RMS %g m)", sigma_ref);
  *out = *base;
  double f = sigma / sigma_ref;
  if (base->type == RIDE_ROAD_ISO8608) {
    out->gd0 = base->gd0 * f * f;
    *param = out->gd0;
  } else if (base->type == RIDE_ROAD_PROFILE) {
    for (size_t j = 0; j < base->n; j++)
      zbuf[j] = base->z[j] * f;
    out->z = zbuf;
    *param = f;
  } else {
    return sim_err_set(err, SIM_E_INVALID, "/type",
                       "a ride-limit course must be an iso8608 or a profile road");
  }
  return 0;
}

/* ---- the obstacle */

void ride_road_half_round(struct ride_road *r, double h, double x0, double R, double v)
{
  ride_road_defaults(r, RIDE_ROAD_HALF_ROUND);
  r->height = h;
  r->x0 = x0;
  r->radius = R;
  r->speed = v;
}

double ride_limit_obstacle_duration(const struct ride_vehicle *veh, double h, double x0,
                                    double R, double v)
{
  int n = veh->n_stations;
  double c = sqrt(2.0 * R * h + h * h);
  double span = veh->station_positions[0] - veh->station_positions[n - 1];
  return (x0 + h + c + span) / v + RIDE_LIMIT_SETTLE_TIME;
}

/* ---- Butterworth */

int ride_butterworth_lowpass(double fc, double fs, struct ride_filter *f, struct sim_err *err)
{
  memset(f, 0, sizeof *f);
  if (!isfinite(fs) || !isfinite(fc) || fc <= 0.0 || fc >= 0.5 * fs)
    return sim_err_set(err, SIM_E_INVALID, "/output_rate",
                       "output_rate must exceed twice the %g Hz low-pass cutoff (got %g)", fc, fs);
  const double K = 2.0 * fs;
  const double wa = K * tan(M_PI * fc / fs); /* pre-warped: the digital gain at fc is exact */
  for (int k = 1; k <= 2; k++) {
    /* wa^2/(s^2 + 2 zeta wa s + wa^2), zeta = sin((2k - 1) pi/8); bilinear s = K (z-1)/(z+1) */
    double zeta = sin((2.0 * k - 1.0) * M_PI / 8.0);
    double n0 = wa * wa, n1 = 2.0 * wa * wa, n2 = wa * wa;
    double d0 = K * K + 2.0 * zeta * wa * K + wa * wa;
    double d1 = 2.0 * wa * wa - 2.0 * K * K;
    double d2 = K * K - 2.0 * zeta * wa * K + wa * wa;
    struct ride_sos *s = &f->sec[k - 1];
    s->b0 = n0 / d0;
    s->b1 = n1 / d0;
    s->b2 = n2 / d0;
    s->a1 = d1 / d0;
    s->a2 = d2 / d0;
  }
  f->n_sections = 2;
  return 0;
}

/* ---- runs */

static void add_stats(struct sim_solver_stats *to, const struct sim_solver_stats *from)
{
  if (!to)
    return;
  to->steps += from->steps;
  to->rhs_evaluations += from->rhs_evaluations;
  to->jacobian_evaluations += from->jacobian_evaluations;
  to->linear_setups += from->linear_setups;
  to->error_test_failures += from->error_test_failures;
  to->nonlinear_iterations += from->nonlinear_iterations;
  to->nonlinear_failures += from->nonlinear_failures;
  to->root_evaluations += from->root_evaluations;
  to->rtol = from->rtol; /* the same for every run of one vehicle */
  to->atol_scale = from->atol_scale;
  if (from->method)
    to->method = from->method; /* the same for every run of one vehicle */
}

int ride_limit_course_run(const struct ride_vehicle *veh, const struct ride_road *course,
                          const struct ride_limit_options *o, double v,
                          const struct sim_control *ctl, double *power,
                          struct sim_solver_stats *stats, double *simulated,
                          struct sim_err *err)
{
  struct ride_road r = *course;
  r.speed = v;
  int n = veh->n_stations;
  double span = veh->station_positions[0] - veh->station_positions[n - 1];
  double lead = course->type == RIDE_ROAD_ISO8608 ? course->fade_in : 0.0;
  struct ride_run_options ro = {0};
  ro.duration = o->course_length / v;
  ro.output_rate = o->output_rate;
  ro.analysis_start = (lead + span) / v;
  ro.series = 0;
  struct ride_result res;
  if (ride_run(veh, &r, &ro, ctl, &res, err))
    return -1;
  *power = res.summary.seat_absorbed_power;
  add_stats(stats, &res.solver);
  if (simulated)
    *simulated += ro.duration;
  ride_result_free(&res);
  return 0;
}

struct peak_acc {
  const struct ride_model *m;
  struct ride_filter lp;
  double peak; /* m/s^2 */
};

static int peak_sample(void *ud, size_t k, double t, const double *y, const double *ydot,
                       const struct ride_rhs_out *o)
{
  (void)k, (void)t, (void)y, (void)o;
  struct peak_acc *a = ud;
  const int nd = a->m->ndof;
  double as = ydot[nd] + a->m->seat * ydot[nd + 1]; /* as ride_run.c */
  double yl = ride_filter_step(&a->lp, as);
  if (fabs(yl) > a->peak)
    a->peak = fabs(yl);
  return 0;
}

int ride_limit_obstacle_run(const struct ride_vehicle *veh, double h, double x0, double R,
                            const struct ride_limit_options *o, double v,
                            const struct sim_control *ctl, double *peak_g,
                            struct sim_solver_stats *stats, double *simulated,
                            struct sim_err *err)
{
  int ret = -1;
  struct ride_road r;
  struct ride_road_eval *re = NULL;
  struct ride_model *m = NULL;
  struct peak_acc *a = NULL;
  struct sim_solver_stats st = {0};
  ride_road_half_round(&r, h, x0, R, v);
  if (!isfinite(o->output_rate) || o->output_rate < 200.0 || o->output_rate > 1e6)
    return sim_err_set(err, SIM_E_INVALID, "/output_rate",
                       "output_rate must be 200..1e6 Hz (got %g)", o->output_rate);
  double duration = ride_limit_obstacle_duration(veh, h, x0, R, v);
  double ns_d = round(duration * o->output_rate);
  if (!(ns_d <= RIDE_MAX_SAMPLES))
    return sim_err_set(err, SIM_E_LIMIT, "/speeds",
                       "an obstacle run at %g m/s lasts %g s: %.0f samples exceed the limit of %d",
                       v, duration, ns_d, RIDE_MAX_SAMPLES);
  if (ride_model_on_road(veh, &r, &re, &m, err))
    goto cleanup;
  if (!(a = calloc(1, sizeof *a))) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  a->m = m;
  if (ride_butterworth_lowpass(RIDE_LIMIT_LOWPASS_HZ, o->output_rate, &a->lp, err))
    goto cleanup;
  if (ride_integrate(m, o->output_rate, (size_t)ns_d + 1, 0, 0.0, ctl, peak_sample, a, &st, err))
    goto cleanup;
  *peak_g = a->peak / veh->gravity;
  add_stats(stats, &st);
  if (simulated)
    *simulated += (double)(size_t)ns_d / o->output_rate;
  ret = 0;
cleanup:
  ride_road_eval_free(re);
  free(m);
  free(a);
  return ret;
}

/* ---- search */

static int run_one(ride_limit_eval_fn eval, void *ud, double v, double limit,
                   struct ride_limit_point *out, int *over, struct sim_err *err)
{
  if (out->n_runs >= RIDE_LIMIT_MAX_RUNS)
    return sim_err_set(err, SIM_E_INTERNAL, "", "speed search made more than %d runs",
                       RIDE_LIMIT_MAX_RUNS);
  struct ride_limit_run *r = &out->runs[out->n_runs];
  memset(r, 0, sizeof *r);
  r->speed = v;
  double val = NAN;
  struct sim_err e = {0};
  if (eval(ud, v, &val, &e)) {
    if (e.code != SIM_E_STROKE && e.code != SIM_E_PRESSURE) {
      if (err)
        *err = e;
      return -1;
    }
    r->value = NAN;
    r->err = e;
    *over = 1;
  } else {
    r->value = val;
    *over = val > limit;
  }
  out->n_runs++;
  return 0;
}

int ride_limit_search(const double *speeds, size_t ns, double tol, double limit,
                      ride_limit_eval_fn eval, void *ud, void (*progress)(void *pud, size_t runs),
                      void *pud, struct ride_limit_point *out, struct sim_err *err)
{
  memset(out, 0, sizeof *out);
  out->limit_speed = NAN;
  if (ns < 1 || ns > RIDE_LIMIT_MAX_SPEEDS)
    return sim_err_set(err, SIM_E_INVALID, "/speeds", "speeds needs 1..%d values (got %zu)",
                       RIDE_LIMIT_MAX_SPEEDS, ns);
  for (size_t j = 0; j < ns; j++)
    if (!isfinite(speeds[j]) || speeds[j] <= 0.0 || (j > 0 && !(speeds[j] > speeds[j - 1])))
      return sim_err_set(err, SIM_E_INVALID, "/speeds",
                         "speeds must be finite, > 0 and strictly increasing (index %zu)", j);
  if (!isfinite(tol) || tol <= 0.0)
    return sim_err_set(err, SIM_E_INVALID, "/speed_tolerance",
                       "speed_tolerance must be finite and > 0 (got %g)", tol);
  if (!isfinite(limit) || limit <= 0.0)
    return sim_err_set(err, SIM_E_INVALID, "", "the limit must be finite and > 0 (got %g)", limit);
  size_t j = 0;
  int over = 0;
  for (; j < ns; j++) {
    if (run_one(eval, ud, speeds[j], limit, out, &over, err))
      return -1;
    if (progress)
      progress(pud, out->n_runs);
    if (over)
      break;
  }
  if (j == ns) {
    out->limited_by = RIDE_LIMITED_BY_MAX_SPEED;
    out->limit_speed = speeds[ns - 1];
    return 0;
  }
  if (j == 0) {
    out->limited_by = RIDE_LIMITED_BY_MIN_SPEED;
    return 0;
  }
  double lo = speeds[j - 1], hi = speeds[j];
  while (hi - lo >= tol) {
    double mid = 0.5 * (lo + hi);
    if (!(mid > lo && mid < hi))
      break; /* the bracket is at the resolution of doubles */
    if (run_one(eval, ud, mid, limit, out, &over, err))
      return -1;
    if (progress)
      progress(pud, out->n_runs);
    if (over)
      hi = mid;
    else
      lo = mid;
  }
  out->limited_by = RIDE_LIMITED_BY_FIGURE;
  out->limit_speed = lo;
  return 0;
}
