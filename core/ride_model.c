/*
 * ride_model.c - the half-vehicle's right-hand side and its analytic Jacobian (MODEL 2.2).
 *
 *   d_i  = zw_i - (zb + l_i*th),  d_i' = zw_i' - (zb' + l_i*th')
 *   dF_i = k_i d_i + c_i d_i'                        torsion_bar
 *        = r_i (P(r_i d_i) - P(0)) + c_i d_i'        hsu_polynomial (P continued along
 *                                                    its tangent outside the fit range)
 *        = r_i F_u(r_i d_i, r_i d_i', y_u,i) - W_i   hsu (F_u without mp*z'')
 *   T_i  = kw (zr_i - zw_i) + cw (zr_i' - zw_i')
 *   T_i is replaced by -(mw g + W_i) when the total mw g + W_i + T_i < 0 (unilateral contact)
 *   mb zb'' = sum dF_i,  Jy th'' = sum l_i dF_i,  mw zw_i'' = -dF_i + T_i
 *   y_u,i' = unit RHS (hsu.h, pressure form, hsu_unit_rhs_n: 4 states, or 5 with the
 *            thermal gas's temperature) at z = r_i d_i, dz/dt = r_i d_i'
 *
 * Pure functions: no allocation, no I/O.
 */
#include <math.h>
#include <string.h>

#include "ride_impl.h"

static double poly_raw(const struct ride_model *m, double z)
{
  double p = 0.0;
  for (int j = m->npoly - 1; j >= 0; j--)
    p = p * z + m->poly[j];
  return p;
}

static double slope_raw(const struct ride_model *m, double z)
{
  double p = 0.0;
  for (int j = m->npoly - 1; j >= 1; j--)
    p = p * z + j * m->poly[j];
  return p;
}

void ride_poly_range_init(struct ride_model *m, const double range[2])
{
  for (int e = 0; e < 2; e++) {
    m->range[e] = range[e];
    m->prange[e] = poly_raw(m, range[e]);
    m->srange[e] = slope_raw(m, range[e]);
  }
}

/* P(z), continued along the tangent at the nearer end outside the fit range (MODEL 6.4) */
static double poly_value(const struct ride_model *m, double z)
{
  if (m->has_range && z < m->range[0])
    return m->prange[0] + m->srange[0] * (z - m->range[0]);
  if (m->has_range && z > m->range[1])
    return m->prange[1] + m->srange[1] * (z - m->range[1]);
  return poly_raw(m, z);
}

static double poly_slope(const struct ride_model *m, double z)
{
  if (m->has_range && z < m->range[0])
    return m->srange[0];
  if (m->has_range && z > m->range[1])
    return m->srange[1];
  return slope_raw(m, z);
}

void ride_model_initial(const struct ride_model *m, double *y)
{
  memset(y, 0, sizeof(double) * (size_t)m->neq);
  if (m->type == RIDE_SUSP_HSU)
    for (int i = 0; i < m->n; i++)
      memcpy(y + ride_unit_offset(m, i), m->y_static[i], sizeof(double) * (size_t)m->nu);
}

int ride_model_rhs(const struct ride_model *m, double t, const double *y, double *ydot,
                   struct ride_rhs_out *o)
{
  const int nd = m->ndof, n = m->n;
  const double *q = y, *qd = y + nd;
  double zr[RIDE_MAX_STATIONS] = {0}, dzr[RIDE_MAX_STATIONS] = {0};
  if (m->road)
    ride_road_inputs(m->road, m->l, n, t, zr, dzr);
  double sumF = 0.0, sumM = 0.0;
  for (int i = 0; i < n; i++) {
    double d = q[2 + i] - q[0] - m->l[i] * q[1];
    double dd = qd[2 + i] - qd[0] - m->l[i] * qd[1];
    double dF;
    switch (m->type) {
    case RIDE_SUSP_TORSION_BAR:
      dF = m->k[i] * d + m->c[i] * dd;
      break;
    case RIDE_SUSP_HSU_POLYNOMIAL:
      dF = m->r[i] * (poly_value(m, m->r[i] * d) - poly_value(m, 0.0)) + m->c[i] * dd;
      break;
    default: {
      double Fu;
      int u = ride_unit_offset(m, i);
      int rc = hsu_unit_rhs_n(&m->unit[i], m->r[i] * d, m->r[i] * dd, y + u, ydot + u, &Fu);
      if (rc)
        return 1;
      dF = m->r[i] * Fu - m->W[i];
    } break;
    }
    double T = m->kw * (zr[i] - q[2 + i]) + m->cw * (dzr[i] - qd[2 + i]);
    double raw = m->mw * m->g + m->W[i] + T;
    double Ta = T;
    if (m->unilateral && raw < 0.0)
      Ta = -(m->mw * m->g + m->W[i]);
    sumF += dF;
    sumM += m->l[i] * dF;
    ydot[nd + 2 + i] = (-dF + Ta) / m->mw;
    if (o) {
      o->d[i] = d;
      o->dF[i] = dF;
      o->T[i] = T;
      o->track_raw[i] = raw;
      o->track[i] = m->mw * m->g + m->W[i] + Ta;
      o->zr[i] = zr[i];
    }
  }
  for (int j = 0; j < nd; j++)
    ydot[j] = qd[j];
  ydot[nd] = sumF / m->mb;
  ydot[nd + 1] = sumM / m->jy;
  for (int j = nd; j < 2 * nd; j++)
    if (!isfinite(ydot[j]))
      return 1;
  return 0;
}

#define JA(row, col) J[(size_t)(col) * (size_t)ld + (size_t)(row)]

void ride_model_jac(const struct ride_model *m, double t, const double *y, double *J, int ld)
{
  const int nd = m->ndof, n = m->n;
  const double *q = y, *qd = y + nd;
  double zr[RIDE_MAX_STATIONS] = {0}, dzr[RIDE_MAX_STATIONS] = {0};
  if (m->road && m->unilateral)
    ride_road_inputs(m->road, m->l, n, t, zr, dzr);
  for (int j = 0; j < nd; j++)
    JA(j, nd + j) += 1.0;
  for (int i = 0; i < n; i++) {
    const double l = m->l[i];
    /* gradient of d_i over the positions (and of d_i' over the velocities) */
    int col[3] = {0, 1, 2 + i};
    double e[3] = {-1.0, -l, 1.0};
    double kd, cd;
    double dFu[HSU_MAX_NSTATE] = {0};
    const int urow = ride_unit_offset(m, i), nu = m->nu;
    switch (m->type) {
    case RIDE_SUSP_TORSION_BAR:
      kd = m->k[i];
      cd = m->c[i];
      break;
    case RIDE_SUSP_HSU_POLYNOMIAL: {
      double d = q[2 + i] - q[0] - l * q[1];
      kd = m->r[i] * m->r[i] * poly_slope(m, m->r[i] * d);
      cd = m->c[i];
    } break;
    default: {
      double d = q[2 + i] - q[0] - l * q[1];
      double dd = qd[2 + i] - qd[0] - l * qd[1];
      double Ju[HSU_MAX_NSTATE][HSU_MAX_NSTATE], dz[HSU_MAX_NSTATE], dzd[HSU_MAX_NSTATE];
      double dFdz, dFdzd;
      const double r = m->r[i];
      hsu_unit_jac_n(&m->unit[i], r * d, r * dd, y + urow, Ju, dz, dzd, dFu, &dFdz, &dFdzd);
      kd = r * r * dFdz;
      cd = r * r * dFdzd;
      for (int a = 0; a < nu; a++) {
        for (int b = 0; b < nu; b++)
          JA(urow + a, urow + b) += Ju[a][b];
        for (int c = 0; c < 3; c++) {
          JA(urow + a, col[c]) += dz[a] * r * e[c];
          JA(urow + a, nd + col[c]) += dzd[a] * r * e[c];
        }
        dFu[a] *= r; /* d dF_i / d y_u */
      }
    } break;
    }
    /* dF_i enters zb'' (+1/mb), th'' (+l/Jy), zw_i'' (-1/mw) */
    const int arow[3] = {nd, nd + 1, nd + 2 + i};
    const double w[3] = {1.0 / m->mb, l / m->jy, -1.0 / m->mw};
    for (int a = 0; a < 3; a++) {
      for (int c = 0; c < 3; c++) {
        JA(arow[a], col[c]) += w[a] * kd * e[c];
        JA(arow[a], nd + col[c]) += w[a] * cd * e[c];
      }
      if (m->type == RIDE_SUSP_HSU)
        for (int b = 0; b < nu; b++)
          JA(arow[a], urow + b) += w[a] * dFu[b];
    }
    /* track spring, unless the wheel has lifted with unilateral contact */
    int clipped = 0;
    if (m->unilateral) {
      double T = m->kw * (zr[i] - q[2 + i]) + m->cw * (dzr[i] - qd[2 + i]);
      clipped = m->mw * m->g + m->W[i] + T < 0.0;
    }
    if (!clipped) {
      JA(nd + 2 + i, 2 + i) += -m->kw / m->mw;
      JA(nd + 2 + i, nd + 2 + i) += -m->cw / m->mw;
    }
  }
}

void ride_model_volumes(const struct ride_model *m, const double *y, double *g)
{
  for (int i = 0; i < m->n; i++) {
    double d = y[2 + i] - y[0] - m->l[i] * y[1];
    hsu_unit_volumes(&m->unit[i], m->r[i] * d, y + ride_unit_offset(m, i), g + 3 * i);
  }
}
