/*
 * ride_run.c - one ride run and its metrics (MODEL 2.5, 3).
 *
 * Samples t_k = k/output_rate, k = 0..round(duration*output_rate); the metrics window is
 * t_k >= analysis_start. Over the window: RMS = sqrt(mean of squares), peak = max |.| of
 * zb, zb'', th, th'', a_s = zb'' + x_seat th''; the seat acceleration through Wk (RMS, and
 * VDV = (sum a_w^4 / output_rate)^(1/4)); th'' through We (RMS); absorbed power = mean of
 * (AP filter of a_s/0.3048)^2. Filters run over the whole series from t = 0 with a zero state.
 * Per station: min/max of d_i, min of the unclipped total track force mw g + W_i + T_i, and
 * lift-offs (transitions from >= 0 to < 0 inside the window; a window that starts lifted
 * counts 1). Accelerations come from the equations of motion at the sample.
 * hsu stations, over the window's samples: the validity diagnostics of MODEL 6.1 (hsu_diag.c)
 * and the mean dissipated power, the mean of the rod force times the rod velocity,
 * r*F_u*d_i' = (dF_i + W_i)*d_i'; with the thermal gas (MODEL 6.3) the gas temperature's
 * extremes and the gas's absorbed work -(integral of pg dVg) = sum of (pg_k + pg_k+1)/2 *
 * Af*(x_k+1 - x_k) over the window's sample intervals. hsu_polynomial stations with a fit range: the fraction of
 * the window's samples whose rod displacement r*d_i lies outside it (outside_fit_range).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hsu_internal.h"
#include "ride_impl.h"

#define FT 0.3048 /* m per ft */

struct run_acc {
  const struct ride_model *m;
  double rate, t0;
  size_t first;                /* first window sample (set when reached) */
  int in_window;
  size_t nw;
  double s_zb, s_azb, s_th, s_ath, s_as, s_wk, s_we, s_wk4, s_ap;
  double p_zb, p_azb, p_th, p_ath, p_as;
  struct ride_filter wk, we, ap, wk_series;
  double dmin[RIDE_MAX_STATIONS], dmax[RIDE_MAX_STATIONS], tmin[RIDE_MAX_STATIONS];
  double tmin_raw[RIDE_MAX_STATIONS]; /* unclipped (equal to tmin with bilateral contact) */
  int lifted[RIDE_MAX_STATIONS], liftoffs[RIDE_MAX_STATIONS];
  struct hsu_diag diag[RIDE_MAX_STATIONS]; /* hsu stations (MODEL 6.1) */
  double power[RIDE_MAX_STATIONS];         /* sum of F_u*dz/dt over the window, W */
  double dd2[RIDE_MAX_STATIONS];           /* sum of d_i'^2 over the window, m^2/s^2 */
  double gas_work[RIDE_MAX_STATIONS];      /* thermal gas: -(sum pg dVg) so far, J */
  double pg_prev[RIDE_MAX_STATIONS], x_prev[RIDE_MAX_STATIONS]; /* the previous sample's */
  double tg_min[RIDE_MAX_STATIONS], tg_max[RIDE_MAX_STATIONS];  /* gas temperature, K */
  size_t outside[RIDE_MAX_STATIONS];       /* hsu_polynomial: window samples outside the fit */
  double t_outside[RIDE_MAX_STATIONS];     /* the first of them, s */
  struct ride_series *ser;     /* NULL if no series */
};

static void peak(double *p, double x)
{
  if (fabs(x) > *p)
    *p = fabs(x);
}

static int run_sample(void *ud, size_t k, double t, const double *y, const double *ydot,
                      const struct ride_rhs_out *o)
{
  struct run_acc *a = ud;
  const struct ride_model *m = a->m;
  const int nd = m->ndof, n = m->n;
  double azb = ydot[nd], ath = ydot[nd + 1];
  double as = azb + m->seat * ath;
  double wk = ride_filter_step(&a->wk, as);
  double we = ride_filter_step(&a->we, ath);
  double ap = ride_filter_step(&a->ap, as / FT);
  if (t >= a->t0) {
    int first = !a->in_window;
    if (first) {
      a->in_window = 1;
      a->first = k;
    }
    a->nw++;
    a->s_zb += y[0] * y[0];
    a->s_th += y[1] * y[1];
    a->s_azb += azb * azb;
    a->s_ath += ath * ath;
    a->s_as += as * as;
    a->s_wk += wk * wk;
    a->s_wk4 += wk * wk * wk * wk;
    a->s_we += we * we;
    a->s_ap += ap * ap;
    peak(&a->p_zb, y[0]);
    peak(&a->p_th, y[1]);
    peak(&a->p_azb, azb);
    peak(&a->p_ath, ath);
    peak(&a->p_as, as);
    for (int i = 0; i < n; i++) {
      double d = o->d[i], tr = o->track_raw[i], tc = o->track[i];
      if (first || d < a->dmin[i])
        a->dmin[i] = d;
      if (first || d > a->dmax[i])
        a->dmax[i] = d;
      if (first || tc < a->tmin[i])
        a->tmin[i] = tc;
      if (first || tr < a->tmin_raw[i])
        a->tmin_raw[i] = tr;
      int lifted = tr < 0.0;
      if (lifted && (first || !a->lifted[i]))
        a->liftoffs[i]++;
      a->lifted[i] = lifted;
      if (m->has_range) { /* hsu_polynomial outside its fit range (MODEL 6.4) */
        double zr = m->r[i] * d;
        if (zr < m->range[0] || zr > m->range[1]) {
          if (!a->outside[i])
            a->t_outside[i] = t;
          a->outside[i]++;
        }
      }
      if (m->type == RIDE_SUSP_HSU) {
        /* the unit's rod force times its rod velocity: r*F_u*d' = (dF_i + W_i)*d' */
        double dd = y[nd + 2 + i] - y[nd] - m->l[i] * y[nd + 1];
        const double *yu = y + ride_unit_offset(m, i);
        hsu_diag_add(&m->unit[i], t, yu, &a->diag[i]);
        a->power[i] += (o->dF[i] + m->W[i]) * dd;
        a->dd2[i] += dd * dd;
        if (m->nu > 4) { /* thermal gas */
          double pg = hsu_gas_pressure_state(&m->unit[i], yu);
          if (!first)
            a->gas_work[i] += 0.5 * (a->pg_prev[i] + pg) * m->unit[i].floating_piston_area *
                              (yu[0] - a->x_prev[i]);
          a->pg_prev[i] = pg;
          a->x_prev[i] = yu[0];
          if (first || yu[4] < a->tg_min[i])
            a->tg_min[i] = yu[4];
          if (first || yu[4] > a->tg_max[i])
            a->tg_max[i] = yu[4];
        }
      }
    }
  }
  struct ride_series *s = a->ser;
  if (s) {
    size_t N = s->n;
    s->t[k] = t;
    s->zb[k] = y[0];
    s->th[k] = y[1];
    s->zb_velocity[k] = y[nd];
    s->th_velocity[k] = y[nd + 1];
    s->zb_acceleration[k] = azb;
    s->th_acceleration[k] = ath;
    s->seat_acceleration[k] = as;
    s->seat_acceleration_wk[k] = wk;
    for (int i = 0; i < n; i++) {
      size_t j = (size_t)i * N + k;
      s->zw[j] = y[2 + i];
      s->zr[j] = o->zr[i];
      s->deflection[j] = o->d[i];
      s->force[j] = o->dF[i];
      s->track_force[j] = o->track[i];
      if (s->p1) {
        s->p1[j] = y[ride_unit_offset(m, i) + 2];
        s->p2[j] = y[ride_unit_offset(m, i) + 3];
      }
      if (s->gas_temperature)
        s->gas_temperature[j] = y[ride_unit_offset(m, i) + 4];
    }
  }
  return 0;
}

static void series_free(struct ride_series *s)
{
  free(s->t);
  free(s->zb);
  free(s->th);
  free(s->zb_velocity);
  free(s->th_velocity);
  free(s->zb_acceleration);
  free(s->th_acceleration);
  free(s->seat_acceleration);
  free(s->seat_acceleration_wk);
  free(s->zw);
  free(s->zr);
  free(s->deflection);
  free(s->force);
  free(s->track_force);
  free(s->p1);
  free(s->p2);
  free(s->gas_temperature);
  memset(s, 0, sizeof *s);
}

static int series_alloc(struct ride_series *s, size_t n, int ns, int pressures, int thermal)
{
  memset(s, 0, sizeof *s);
  s->n = n;
  s->n_stations = ns;
  double **one[] = {&s->t, &s->zb, &s->th, &s->zb_velocity, &s->th_velocity,
                    &s->zb_acceleration, &s->th_acceleration, &s->seat_acceleration,
                    &s->seat_acceleration_wk};
  double **per[] = {&s->zw, &s->zr, &s->deflection, &s->force, &s->track_force};
  for (size_t j = 0; j < sizeof one / sizeof *one; j++)
    if (!(*one[j] = malloc(n * sizeof(double))))
      goto fail;
  for (size_t j = 0; j < sizeof per / sizeof *per; j++)
    if (!(*per[j] = malloc(n * (size_t)ns * sizeof(double))))
      goto fail;
  if (pressures && (!(s->p1 = malloc(n * (size_t)ns * sizeof(double))) ||
                    !(s->p2 = malloc(n * (size_t)ns * sizeof(double)))))
    goto fail;
  if (thermal && !(s->gas_temperature = malloc(n * (size_t)ns * sizeof(double))))
    goto fail;
  return 0;
fail:
  series_free(s);
  return -1;
}

void ride_result_free(struct ride_result *r)
{
  if (!r)
    return;
  series_free(&r->series);
  memset(r, 0, sizeof *r);
}

int ride_model_on_road(const struct ride_vehicle *v, const struct ride_road *road,
                       struct ride_road_eval **re, struct ride_model **m, struct sim_err *err)
{
  *m = NULL;
  if (ride_road_eval_new(road, re, err)) {
    sim_err_prefix(err, "/road");
    return -1;
  }
  if (ride_road_eval_bind(*re, v->station_positions, v->n_stations) ||
      !(*m = malloc(sizeof **m)))
    return sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
  if (ride_model_init(*m, v, *re, err)) {
    sim_err_prefix(err, "/vehicle");
    return -1;
  }
  return 0;
}

int ride_run(const struct ride_vehicle *v, const struct ride_road *road,
             const struct ride_run_options *opt, const struct sim_control *ctl,
             struct ride_result *out, struct sim_err *err)
{
  int ret = -1;
  struct ride_road_eval *re = NULL;
  struct ride_model *m = NULL;
  struct run_acc *a = NULL;
  memset(out, 0, sizeof *out);
  if (!opt)
    return sim_err_set(err, SIM_E_INVALID, "", "no run options");
  if (!isfinite(opt->duration) || opt->duration <= 0.0)
    return sim_err_set(err, SIM_E_INVALID, "/duration", "duration must be finite and > 0 s (got %g)",
                       opt->duration);
  if (!isfinite(opt->output_rate) || opt->output_rate < 200.0 || opt->output_rate > 1e6)
    return sim_err_set(err, SIM_E_INVALID, "/output_rate",
                       "output_rate must be 200..1e6 Hz (got %g)", opt->output_rate);
  if (!isfinite(opt->analysis_start) || opt->analysis_start < 0.0 ||
      opt->analysis_start >= opt->duration)
    return sim_err_set(err, SIM_E_INVALID, "/analysis_start",
                       "analysis_start must be >= 0 and < duration = %g s (got %g)",
                       opt->duration, opt->analysis_start);
  double ns_d = round(opt->duration * opt->output_rate);
  if (ns_d > RIDE_MAX_SAMPLES)
    return sim_err_set(err, SIM_E_LIMIT, "/duration",
                       "duration*output_rate = %.0f samples exceeds the limit of %d", ns_d,
                       RIDE_MAX_SAMPLES);
  if (opt->series && ns_d > RIDE_MAX_SERIES_SAMPLES)
    return sim_err_set(err, SIM_E_LIMIT, "/duration",
                       "duration*output_rate = %.0f samples exceeds the series limit of %d "
                       "(run without series for longer runs)", ns_d, RIDE_MAX_SERIES_SAMPLES);
  size_t nsamp = (size_t)ns_d + 1;
  if (ride_model_on_road(v, road, &re, &m, err))
    goto cleanup;
  if (!(a = calloc(1, sizeof *a))) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  a->m = m;
  for (int i = 0; i < m->n; i++)
    hsu_diag_reset(&a->diag[i]);
  a->rate = opt->output_rate;
  a->t0 = opt->analysis_start;
  if (ride_filter_design(RIDE_WEIGHT_WK, opt->output_rate, &a->wk, err) ||
      ride_filter_design(RIDE_WEIGHT_WE, opt->output_rate, &a->we, err) ||
      ride_filter_design(RIDE_WEIGHT_ABSORBED_POWER, opt->output_rate, &a->ap, err))
    goto cleanup;
  if (opt->series) {
    if (series_alloc(&out->series, nsamp, m->n, m->type == RIDE_SUSP_HSU, m->nu > 4)) {
      sim_err_set(err, SIM_E_NOMEM, "", "out of memory for %zu series samples", nsamp);
      goto cleanup;
    }
    a->ser = &out->series;
  }
  if (ride_integrate(m, opt->output_rate, nsamp, 0, 0.0, ctl, run_sample, a, &out->solver, err))
    goto cleanup;
  if (a->nw == 0) {
    sim_err_set(err, SIM_E_INVALID, "/analysis_start", "no sample in the analysis window");
    goto cleanup;
  }
  double nw = (double)a->nw;
  struct ride_summary *s = &out->summary;
  s->body_displacement_rms = sqrt(a->s_zb / nw);
  s->body_displacement_peak = a->p_zb;
  s->body_acceleration_rms = sqrt(a->s_azb / nw);
  s->body_acceleration_peak = a->p_azb;
  s->pitch_angle_rms = sqrt(a->s_th / nw);
  s->pitch_angle_peak = a->p_th;
  s->pitch_acceleration_rms = sqrt(a->s_ath / nw);
  s->pitch_acceleration_peak = a->p_ath;
  s->seat_acceleration_rms = sqrt(a->s_as / nw);
  s->seat_acceleration_peak = a->p_as;
  s->seat_acceleration_wk_rms = sqrt(a->s_wk / nw);
  s->seat_vdv = pow(a->s_wk4 / opt->output_rate, 0.25);
  s->seat_absorbed_power = a->s_ap / nw;
  s->pitch_acceleration_we_rms = sqrt(a->s_we / nw);
  out->n_stations = m->n;
  out->unilateral = m->unilateral;
  for (int i = 0; i < m->n; i++) {
    struct ride_station_summary *st = &out->stations[i];
    st->deflection_min = a->dmin[i];
    st->deflection_max = a->dmax[i];
    st->track_force_min = a->tmin[i];
    st->track_force_min_unclipped = a->tmin_raw[i];
    st->liftoff_count = a->liftoffs[i];
    st->static_load = m->W[i];
    st->charge_pressure = m->P0[i];
    if (m->type == RIDE_SUSP_HSU) {
      st->has_diag = 1;
      st->diag = a->diag[i];
      st->diag.mean_dissipated_power = a->power[i] / nw;
      st->deflection_velocity_rms = sqrt(a->dd2[i] / nw);
      st->n_warnings = hsu_diag_warnings(&m->unit[i], &st->diag, st->warnings);
      if (m->nu > 4) {
        st->has_gas_thermal = 1;
        st->gas_hysteresis_energy = a->gas_work[i];
        st->gas_temperature_min = a->tg_min[i];
        st->gas_temperature_max = a->tg_max[i];
      }
    }
    if (m->has_range) {
      st->outside_fit_range = (double)a->outside[i] / nw;
      if (a->outside[i])
        st->warnings[st->n_warnings++] =
            (struct hsu_warning){HSU_W_OUTSIDE_FIT_RANGE, st->outside_fit_range, 0.0,
                                 a->t_outside[i], HSU_CHAMBER_NONE};
    }
    s->liftoff_count += a->liftoffs[i];
  }
  out->has_fit_range = m->has_range;
  out->series.analysis_first = a->first;
  ret = 0;
cleanup:
  if (ret)
    ride_result_free(out);
  ride_road_eval_free(re);
  free(m);
  free(a);
  return ret;
}
