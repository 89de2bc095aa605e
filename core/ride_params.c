/*
 * ride_params.c - vehicle validation and static loads (MODEL 2.2, 3); the defaults (MODEL 2.3,
 * 2.6) are in sim_presets.c.
 *
 * Static loads (the suspension force at rest on level ground, no pitch moment):
 *   all torsion_bar: k'_i = k_i*kw/(k_i + kw) (torsion bar in series with the track spring),
 *                    W_i = k'_i*(a + b*l_i), sum W_i = mb*g, sum W_i*l_i = 0
 *   otherwise:       W_i = a + b*l_i with the same two conditions (least squares
 *                    distribution: level body, every unit at mid-stroke)
 * Automatic charge of hsu stations: P0_i = W_i/(r_i*Ar) - mf*g/Af + p_amb, which makes the
 * unit's rod force r_i*(p*Ar - p_amb*Ar) with p1 = p2 = P0_i + mf*g/Af equal W_i at z = 0.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ride_impl.h"

/* ---- validation helpers */

static int bad_num(struct sim_err *err, const char *field, const char *limit, double val)
{
  return sim_err_set(err, SIM_E_INVALID, field, "%s must be %s (got %g)", field + 1, limit, val);
}

static int check_pos(struct sim_err *err, const char *field, double x)
{
  if (!isfinite(x) || x <= 0.0)
    return bad_num(err, field, "finite and > 0", x);
  return 0;
}

static int check_nonneg(struct sim_err *err, const char *field, double x)
{
  if (!isfinite(x) || x < 0.0)
    return bad_num(err, field, "finite and >= 0", x);
  return 0;
}

/* A per-station array: count 1 or n (0 allowed if allow_missing); each value checked with
 * lower bound lo (strict if strict). */
static int check_station_array(struct sim_err *err, const char *field, const double *a,
                               int count, int n, int allow_missing, double lo, int strict)
{
  if (count == 0 && allow_missing)
    return 0;
  if (count != 1 && count != n)
    return sim_err_set(err, SIM_E_INVALID, field,
                       "%s needs 1 value or one per station (%d), got %d", field + 1, n, count);
  for (int i = 0; i < count; i++) {
    double x = a[i];
    if (!isfinite(x) || (strict ? x <= lo : x < lo)) {
      char f[96];
      snprintf(f, sizeof f, "%s/%d", field, i);
      return sim_err_set(err, SIM_E_INVALID, f, "%s[%d] must be finite and %s %g (got %g)",
                         field + 1, i, strict ? ">" : ">=", lo, x);
    }
  }
  return 0;
}

static void expand(double *dst, const double *src, int count, int n, double dflt)
{
  for (int i = 0; i < n; i++)
    dst[i] = count == 0 ? dflt : (count == 1 ? src[0] : src[i]);
}

/* Solves the 2x2 force/moment balance for (a, b) with weights w_i:
 * sum w_i (a + b l_i) = F, sum w_i l_i (a + b l_i) = 0. */
static int balance(const double *w, const double *l, int n, double F, double *a, double *b)
{
  double s0 = 0, s1 = 0, s2 = 0;
  for (int i = 0; i < n; i++) {
    s0 += w[i];
    s1 += w[i] * l[i];
    s2 += w[i] * l[i] * l[i];
  }
  double det = s0 * s2 - s1 * s1;
  if (!(fabs(det) > 1e-14 * s0 * s2))
    return -1;
  *a = F * s2 / det;
  *b = -F * s1 / det;
  return 0;
}

static int static_loads_raw(const struct ride_vehicle *v, const double *k, double *W)
{
  int n = v->n_stations;
  double w[RIDE_MAX_STATIONS];
  for (int i = 0; i < n; i++) {
    if (v->suspension.type == RIDE_SUSP_TORSION_BAR)
      w[i] = k[i] * v->wheel_stiffness / (k[i] + v->wheel_stiffness);
    else
      w[i] = 1.0;
  }
  double a, b;
  if (balance(w, v->station_positions, n, v->body_mass * v->gravity, &a, &b))
    return -1;
  for (int i = 0; i < n; i++)
    W[i] = w[i] * (a + b * v->station_positions[i]);
  return 0;
}

int ride_model_init(struct ride_model *m, const struct ride_vehicle *v,
                    const struct ride_road_eval *road, struct sim_err *err)
{
  memset(m, 0, sizeof *m);
  if (!v)
    return sim_err_set(err, SIM_E_INVALID, "", "no vehicle");
  if (check_pos(err, "/body_mass", v->body_mass) ||
      check_pos(err, "/body_pitch_inertia", v->body_pitch_inertia) ||
      check_pos(err, "/wheel_mass", v->wheel_mass) ||
      check_pos(err, "/wheel_stiffness", v->wheel_stiffness) ||
      check_nonneg(err, "/wheel_damping", v->wheel_damping) ||
      check_pos(err, "/gravity", v->gravity))
    return -1;
  if (v->gravity > 100.0)
    return bad_num(err, "/gravity", "<= 100", v->gravity);
  if (!isfinite(v->seat_position))
    return bad_num(err, "/seat_position", "finite", v->seat_position);
  if (v->contact != RIDE_CONTACT_BILATERAL && v->contact != RIDE_CONTACT_UNILATERAL)
    return sim_err_set(err, SIM_E_INVALID, "/contact", "contact must be bilateral or unilateral");
  int n = v->n_stations;
  if (n < RIDE_MIN_STATIONS || n > RIDE_MAX_STATIONS)
    return sim_err_set(err, SIM_E_INVALID, "/station_positions",
                       "station_positions needs %d to %d stations, got %d", RIDE_MIN_STATIONS,
                       RIDE_MAX_STATIONS, n);
  for (int i = 0; i < n; i++) {
    double x = v->station_positions[i];
    char f[64];
    snprintf(f, sizeof f, "/station_positions/%d", i);
    if (!isfinite(x) || fabs(x) > 100.0)
      return sim_err_set(err, SIM_E_INVALID, f, "station position %d must be finite, |l| <= 100 m (got %g)", i, x);
    if (i > 0 && !(x < v->station_positions[i - 1]))
      return sim_err_set(err, SIM_E_INVALID, f,
                         "station_positions must decrease strictly (station 1 leads): "
                         "[%d] = %g is not below [%d] = %g", i, x, i - 1,
                         v->station_positions[i - 1]);
  }
  const struct ride_suspension *s = &v->suspension;
  m->type = s->type;
  switch (s->type) {
  case RIDE_SUSP_TORSION_BAR:
    if (check_station_array(err, "/suspension/stiffness", s->stiffness, s->n_stiffness, n, 0,
                            0.0, 1) ||
        check_station_array(err, "/suspension/damping", s->damping, s->n_damping, n, 1, 0.0, 0))
      return -1;
    expand(m->k, s->stiffness, s->n_stiffness, n, 0.0);
    expand(m->c, s->damping, s->n_damping, n, 0.0);
    for (int i = 0; i < n; i++)
      m->r[i] = 1.0;
    break;
  case RIDE_SUSP_HSU_POLYNOMIAL:
    if (s->n_coefficients < 2 || s->n_coefficients > RIDE_MAX_POLY_DEGREE + 1)
      return sim_err_set(err, SIM_E_INVALID, "/suspension/coefficients",
                         "coefficients needs 2 to %d values (degree 1..%d), got %d",
                         RIDE_MAX_POLY_DEGREE + 1, RIDE_MAX_POLY_DEGREE, s->n_coefficients);
    for (int j = 0; j < s->n_coefficients; j++)
      if (!isfinite(s->coefficients[j])) {
        char f[64];
        snprintf(f, sizeof f, "/suspension/coefficients/%d", j);
        return sim_err_set(err, SIM_E_INVALID, f, "coefficient a%d must be finite", j);
      }
    if (check_station_array(err, "/suspension/damping", s->damping, s->n_damping, n, 1, 0.0, 0) ||
        check_station_array(err, "/suspension/motion_ratio", s->motion_ratio, s->n_motion_ratio,
                            n, 1, 0.0, 1))
      return -1;
    expand(m->c, s->damping, s->n_damping, n, 0.0);
    expand(m->r, s->motion_ratio, s->n_motion_ratio, n, 1.0);
    m->npoly = s->n_coefficients;
    memcpy(m->poly, s->coefficients, sizeof m->poly);
    m->has_range = s->has_range;
    if (s->has_range) {
      if (!isfinite(s->range[0]) || !isfinite(s->range[1]) || !(s->range[0] < s->range[1]))
        return sim_err_set(err, SIM_E_INVALID, "/suspension/range",
                           "range [%g, %g] m needs two finite values, lower < upper",
                           s->range[0], s->range[1]);
      ride_poly_range_init(m, s->range);
    }
    break;
  case RIDE_SUSP_HSU:
    if (check_station_array(err, "/suspension/motion_ratio", s->motion_ratio, s->n_motion_ratio,
                            n, 1, 0.0, 1))
      return -1;
    if (s->charge != RIDE_CHARGE_AUTO)
      return sim_err_set(err, SIM_E_INVALID, "/suspension/charge", "charge must be auto");
    if (hsu_params_check(&s->unit, err)) {
      sim_err_prefix(err, "/suspension/unit");
      return -1;
    }
    expand(m->r, s->motion_ratio, s->n_motion_ratio, n, 1.0);
    break;
  default:
    return sim_err_set(err, SIM_E_INVALID, "/suspension/type",
                       "suspension type must be torsion_bar, hsu_polynomial or hsu");
  }
  if (static_loads_raw(v, m->k, m->W))
    return sim_err_set(err, SIM_E_INVALID, "/station_positions",
                       "static loads undefined: the stations do not resist pitch");
  for (int i = 0; i < n; i++)
    if (!(m->W[i] > 0.0)) {
      char f[64];
      snprintf(f, sizeof f, "/station_positions/%d", i);
      return sim_err_set(err, SIM_E_INVALID, f,
                         "static load at station %d is %g N (<= 0): the CG lies outside the "
                         "stations' support", i + 1, m->W[i]);
    }
  m->n = n;
  m->ndof = n + 2;
  /* unit states per hsu station: 4, 5 with the thermal gas's temperature (MODEL 6.3) */
  m->nu = s->type == RIDE_SUSP_HSU ? hsu_unit_nstate(&s->unit) : 0;
  m->neq = 2 * m->ndof + m->nu * n;
  m->unilateral = v->contact == RIDE_CONTACT_UNILATERAL;
  m->mb = v->body_mass;
  m->jy = v->body_pitch_inertia;
  m->mw = v->wheel_mass;
  m->kw = v->wheel_stiffness;
  m->cw = v->wheel_damping;
  m->g = v->gravity;
  m->seat = v->seat_position;
  memcpy(m->l, v->station_positions, sizeof m->l);
  if (s->type == RIDE_SUSP_HSU) {
    for (int i = 0; i < n; i++) {
      struct hsu_params p = s->unit;
      double P0 = m->W[i] / (m->r[i] * p.rod_area) -
                  p.floating_piston_mass * p.gravity / p.floating_piston_area +
                  p.ambient_pressure;
      if (!(P0 > 0.0) || !isfinite(P0))
        return sim_err_set(err, SIM_E_INVALID, "/suspension/unit/rod_area",
                           "automatic charge at station %d is %g Pa (<= 0)", i + 1, P0);
      p.gas_precharge_pressure = P0;
      p.piston_mass = 0.0; /* lumped into the wheel */
      if (hsu_params_check(&p, err)) {
        sim_err_prefix(err, "/suspension/unit");
        return -1;
      }
      m->P0[i] = P0;
      m->unit[i] = p;
      hsu_unit_initial_state(&p, 0.0, m->y_static[i]);
    }
  }
  m->road = road;
  return 0;
}

int ride_vehicle_check(const struct ride_vehicle *v, struct sim_err *err)
{
  struct ride_model m;
  return ride_model_init(&m, v, NULL, err);
}

int ride_static_loads(const struct ride_vehicle *v, double W[RIDE_MAX_STATIONS],
                      double p0[RIDE_MAX_STATIONS], struct sim_err *err)
{
  struct ride_model m;
  if (ride_model_init(&m, v, NULL, err))
    return -1;
  for (int i = 0; i < RIDE_MAX_STATIONS; i++) {
    W[i] = i < m.n ? m.W[i] : 0.0;
    if (p0)
      p0[i] = i < m.n ? m.P0[i] : 0.0;
  }
  return 0;
}

int ride_vehicle_is_linear(const struct ride_vehicle *v)
{
  return v && v->suspension.type == RIDE_SUSP_TORSION_BAR &&
         v->contact == RIDE_CONTACT_BILATERAL;
}
