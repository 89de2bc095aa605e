/*
 * hsu_diag.c - validity diagnostics of a unit's solution (MODEL.md 6.1): where the paper's
 * equations leave what oil, gas and steel do.
 *
 * Per sample (x, dx/dt, p1, p2) at time t:
 *   pressures     p1 (lower), p2 (upper): max and min, with the chamber and the time
 *   jet velocity  u = sqrt(2/rho)*|dp|/(dp^2 + pt^2)^(1/4),  dp = p2 - p1
 *                 (= q/(n_o*Cd*Ao) of the regularised orifice law, and the same for a valve:
 *                 the speed does not depend on the area)
 *   gas volume    (V0 - Af*x)/V0
 * The mean dissipated power is set by the caller (it needs the rod motion).
 * Conditions (one warning each):
 *   cavitation            min_pressure < vapour_pressure
 *   pressure_over_rating  max_pressure > rated_pressure
 *   jet_velocity          max_jet_velocity > 0.3*sqrt(beta/rho)
 *   gas_overcompression   min_gas_volume_fraction < 0.1
 *   heating               mean_dissipated_power/(rho*c_oil*(V1 + V2)) > 1 K/s,
 *                         c_oil = 1900 J/(kg K): the oil's temperature rise rate if no heat
 *                         left the unit
 * Pure functions: no allocation, no I/O.
 */
#include <math.h>

#include "hsu.h"

void hsu_diag_reset(struct hsu_diag *d)
{
  d->max_pressure = -INFINITY;
  d->min_pressure = INFINITY;
  d->max_jet_velocity = 0.0;
  d->min_gas_volume_fraction = INFINITY;
  d->mean_dissipated_power = 0.0;
  d->t_max_pressure = d->t_min_pressure = d->t_max_jet_velocity = d->t_min_gas_volume = 0.0;
  d->chamber_max_pressure = d->chamber_min_pressure = HSU_CHAMBER_NONE;
  d->samples = 0;
}

double hsu_jet_velocity(const struct hsu_params *p, double dp)
{
  double pt = p->transition_pressure;
  return sqrt(2.0 / p->oil_density) * fabs(dp) / sqrt(sqrt(dp * dp + pt * pt));
}

void hsu_diag_add(const struct hsu_params *p, double t, const double y[4], struct hsu_diag *d)
{
  const double pr[2] = {y[2], y[3]}; /* indexed by enum hsu_chamber: lower, upper */
  for (int c = 0; c < 2; c++) {
    if (pr[c] > d->max_pressure) {
      d->max_pressure = pr[c];
      d->chamber_max_pressure = c;
      d->t_max_pressure = t;
    }
    if (pr[c] < d->min_pressure) {
      d->min_pressure = pr[c];
      d->chamber_min_pressure = c;
      d->t_min_pressure = t;
    }
  }
  double u = hsu_jet_velocity(p, y[3] - y[2]);
  if (u > d->max_jet_velocity || d->samples == 0) {
    d->max_jet_velocity = u;
    d->t_max_jet_velocity = t;
  }
  double fg = (p->gas_volume - p->floating_piston_area * y[0]) / p->gas_volume;
  if (fg < d->min_gas_volume_fraction) {
    d->min_gas_volume_fraction = fg;
    d->t_min_gas_volume = t;
  }
  d->samples++;
}

int hsu_diag_warnings(const struct hsu_params *p, const struct hsu_diag *d,
                      struct hsu_warning w[HSU_W_COUNT])
{
  int n = 0;
  if (!d->samples)
    return 0;
  if (d->min_pressure < p->vapour_pressure)
    w[n++] = (struct hsu_warning){HSU_W_CAVITATION, d->min_pressure, p->vapour_pressure,
                                  d->t_min_pressure, d->chamber_min_pressure};
  if (d->max_pressure > p->rated_pressure)
    w[n++] = (struct hsu_warning){HSU_W_PRESSURE_OVER_RATING, d->max_pressure,
                                  p->rated_pressure, d->t_max_pressure, d->chamber_max_pressure};
  double ujet = HSU_JET_SOUND_FRACTION * sqrt(p->bulk_modulus / p->oil_density);
  if (d->max_jet_velocity > ujet)
    w[n++] = (struct hsu_warning){HSU_W_JET_VELOCITY, d->max_jet_velocity, ujet,
                                  d->t_max_jet_velocity, HSU_CHAMBER_NONE};
  if (d->min_gas_volume_fraction < HSU_GAS_MIN_FRACTION)
    w[n++] = (struct hsu_warning){HSU_W_GAS_OVERCOMPRESSION, d->min_gas_volume_fraction,
                                  HSU_GAS_MIN_FRACTION, d->t_min_gas_volume, HSU_CHAMBER_GAS};
  double rate = d->mean_dissipated_power /
                (p->oil_density * HSU_OIL_HEAT_CAPACITY *
                 (p->lower_chamber_volume + p->upper_chamber_volume));
  if (rate > HSU_HEATING_LIMIT)
    w[n++] = (struct hsu_warning){HSU_W_HEATING, rate, HSU_HEATING_LIMIT, NAN, HSU_CHAMBER_NONE};
  return n;
}

const char *hsu_warning_name(int code)
{
  static const char *const names[HSU_W_COUNT] = {"cavitation", "pressure_over_rating",
                                                 "jet_velocity", "gas_overcompression",
                                                 "heating", "outside_fit_range"};
  return (code >= 0 && code < HSU_W_COUNT) ? names[code] : "unknown";
}

const char *hsu_chamber_name(int chamber)
{
  switch (chamber) {
  case HSU_CHAMBER_LOWER:
    return "lower";
  case HSU_CHAMBER_UPPER:
    return "upper";
  case HSU_CHAMBER_GAS:
    return "gas";
  default:
    return NULL;
  }
}
