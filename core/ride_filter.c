/*
 * ride_filter.c - ISO 2631-1 frequency weightings Wk and We and the absorbed-power filter
 * (MODEL 2.5), as cascaded second-order sections by the bilinear transform without
 * pre-warping, s = 2 fs (1 - z^-1)/(1 + z^-1).
 *
 *   H = Hh Hl Ht Hs,  w = 2 pi f,  Q1 = 1/sqrt(2)
 *   Hh = s^2/(s^2 + w1 s/Q1 + w1^2)                 band limit, high pass
 *   Hl = w2^2/(s^2 + w2 s/Q1 + w2^2)                band limit, low pass
 *   Ht = (1 + s/w3)/(1 + s/(Q4 w4) + s^2/w4^2)     acceleration-velocity transition
 *   Hs = (s^2 + w5 s/Q5 + w5^2)/(s^2 + w6 s/Q6 + w6^2)  upward step (Wk only)
 *   Wk: f1 0.4, f2 100, f3 12.5, f4 12.5, Q4 0.63, f5 2.37, Q5 0.91, f6 3.35, Q6 0.91
 *   We: f1 0.4, f2 100, f3 1.0,  f4 1.0,  Q4 0.63
 *   absorbed power (input ft/s^2): H = 14.5 s (s + 44)/((s + 63)(s^2 + 24 s + 750))
 *
 * A continuous section (B0 + B1 s + B2 s^2)/(A0 + A1 s + A2 s^2) becomes, with K = 2 fs,
 *   b = [B0 + B1 K + B2 K^2, 2 B0 - 2 B2 K^2, B0 - B1 K + B2 K^2] / a0, likewise a.
 */
#include <complex.h>
#include <math.h>
#include <string.h>

#include "ride_impl.h"

/* Continuous sections of a weighting: rows of {B0, B1, B2, A0, A1, A2}. */
static int analog_sections(int weighting, double S[RIDE_FILTER_MAX_SECTIONS][6])
{
  const double q1 = 1.0 / sqrt(2.0);
  double f1 = 0.4, f2 = 100.0, f3, f4, q4 = 0.63;
  int ns = 0;
  if (weighting == RIDE_WEIGHT_ABSORBED_POWER) {
    double a[6] = {0.0, 14.5 * 44.0, 14.5, 750.0, 24.0, 1.0};
    double b[6] = {1.0, 0.0, 0.0, 63.0, 1.0, 0.0};
    memcpy(S[0], a, sizeof a);
    memcpy(S[1], b, sizeof b);
    return 2;
  }
  if (weighting == RIDE_WEIGHT_WK) {
    f3 = 12.5;
    f4 = 12.5;
  } else if (weighting == RIDE_WEIGHT_WE) {
    f3 = 1.0;
    f4 = 1.0;
  } else {
    return -1;
  }
  double w1 = 2 * M_PI * f1, w2 = 2 * M_PI * f2, w3 = 2 * M_PI * f3, w4 = 2 * M_PI * f4;
  double hh[6] = {0.0, 0.0, 1.0, w1 * w1, w1 / q1, 1.0};
  double hl[6] = {w2 * w2, 0.0, 0.0, w2 * w2, w2 / q1, 1.0};
  double ht[6] = {1.0, 1.0 / w3, 0.0, 1.0, 1.0 / (q4 * w4), 1.0 / (w4 * w4)};
  memcpy(S[ns++], hh, sizeof hh);
  memcpy(S[ns++], hl, sizeof hl);
  memcpy(S[ns++], ht, sizeof ht);
  if (weighting == RIDE_WEIGHT_WK) {
    double w5 = 2 * M_PI * 2.37, q5 = 0.91, w6 = 2 * M_PI * 3.35, q6 = 0.91;
    double hs[6] = {w5 * w5, w5 / q5, 1.0, w6 * w6, w6 / q6, 1.0};
    memcpy(S[ns++], hs, sizeof hs);
  }
  return ns;
}

int ride_filter_design(int weighting, double fs, struct ride_filter *f, struct sim_err *err)
{
  memset(f, 0, sizeof *f);
  if (!isfinite(fs) || fs < 200.0)
    return sim_err_set(err, SIM_E_INVALID, "/output_rate",
                       "output_rate must be >= 200 Hz for the ISO 2631 weightings (got %g)", fs);
  double S[RIDE_FILTER_MAX_SECTIONS][6];
  int ns = analog_sections(weighting, S);
  if (ns < 0)
    return sim_err_set(err, SIM_E_INVALID, "", "unknown weighting %d", weighting);
  const double K = 2.0 * fs;
  for (int j = 0; j < ns; j++) {
    const double *c = S[j];
    double n0 = c[0] + c[1] * K + c[2] * K * K;
    double n1 = 2.0 * c[0] - 2.0 * c[2] * K * K;
    double n2 = c[0] - c[1] * K + c[2] * K * K;
    double d0 = c[3] + c[4] * K + c[5] * K * K;
    double d1 = 2.0 * c[3] - 2.0 * c[5] * K * K;
    double d2 = c[3] - c[4] * K + c[5] * K * K;
    struct ride_sos *s = &f->sec[j];
    s->b0 = n0 / d0;
    s->b1 = n1 / d0;
    s->b2 = n2 / d0;
    s->a1 = d1 / d0;
    s->a2 = d2 / d0;
  }
  f->n_sections = ns;
  return 0;
}

void ride_filter_reset(struct ride_filter *f)
{
  for (int j = 0; j < f->n_sections; j++)
    f->sec[j].s1 = f->sec[j].s2 = 0.0;
}

double ride_filter_step(struct ride_filter *f, double x)
{
  for (int j = 0; j < f->n_sections; j++) {
    struct ride_sos *s = &f->sec[j];
    double y = s->b0 * x + s->s1;
    s->s1 = s->b1 * x - s->a1 * y + s->s2;
    s->s2 = s->b2 * x - s->a2 * y;
    x = y;
  }
  return x;
}

double ride_filter_magnitude(const struct ride_filter *f, double freq, double fs)
{
  double complex zi = cexp(-I * 2.0 * M_PI * freq / fs); /* z^-1 */
  double complex H = 1.0;
  for (int j = 0; j < f->n_sections; j++) {
    const struct ride_sos *s = &f->sec[j];
    H *= (s->b0 + s->b1 * zi + s->b2 * zi * zi) / (1.0 + s->a1 * zi + s->a2 * zi * zi);
  }
  return cabs(H);
}

double ride_weighting_magnitude(int weighting, double freq)
{
  double S[RIDE_FILTER_MAX_SECTIONS][6];
  int ns = analog_sections(weighting, S);
  if (ns < 0)
    return NAN;
  double complex s = I * 2.0 * M_PI * freq;
  double complex H = 1.0;
  for (int j = 0; j < ns; j++) {
    const double *c = S[j];
    H *= (c[0] + c[1] * s + c[2] * s * s) / (c[3] + c[4] * s + c[5] * s * s);
  }
  return cabs(H);
}
