/*
 * hsu_model.c - the hydro-gas suspension unit as a component: parameter check, initial state,
 * right-hand side, analytic Jacobian, volumes (MODEL.md 1.1-1.3, 1.2b).
 *
 * State y = (x, v = dx/dt, p1, p2); rod position z and velocity zd are prescribed.
 *
 *   Vu = V2 - Ap*z + Af*x                Vl = V1 + (Ap - Ar)*z           Vg = V0 - Af*x
 *   dp = p2 - p1,  q = K*dp/(dp^2 + pt^2)^(1/4),  K = n_o*Cd*Ao*sqrt(2/rho)
 *                  + the blow-off valves' flows (MODEL 6.2, see orifice())
 *   s  = exp((G(p2) - G(p1))/2)          (mass-conserving continuity, MODEL 1.2 fix)
 *   dx/dt  = v
 *   dv/dt  = ((p2 - pg)*Af - mf*g - ff*v)/mf,        pg = P0*(V0/Vg)^n
 *   dp1/dt = be(p1)/Vl*(q*s - (Ap - Ar)*zd)
 *   dp2/dt = be(p2)/Vu*(Ap*zd - q/s - Af*v)
 *   F      = p2*Ap - p1*(Ap - Ar) - p_amb*Ar + Cv*zd       (+ mp*d2z/dt2, added by the run)
 *
 * Oil (MODEL 1.2b), a = alpha*pa:
 *   alpha = 0:  be = beta,  G = p/beta
 *   alpha > 0:  be = beta*(1 + a/p)/(1 + a*beta/p^2) = beta*p*(p + a)/(p^2 + a*beta)
 *               G  = (p + beta*ln p - (a + beta)*ln(p + a))/beta,   dG/dp = 1/be
 *                  = p/beta - ln(1 + a/p) - (a/beta)*ln(p + a)   (the form computed: no
 *                    cancellation, see hsu_oil)
 *
 * Jacobian pieces: dq/d(dp) = K*(dp^2/2 + pt^2)/(dp^2 + pt^2)^(5/4);
 * ds/dp2 = s/(2 be2), ds/dp1 = -s/(2 be1);
 * d be/dp = beta*a*(2*beta*p - p^2 + a*beta)/(p^2 + a*beta)^2;  dpg/dx = n*pg*Af/Vg.
 *
 * Everything here is pure: no allocation, no globals.
 */
#include "hsu_calib.h"
#include "hsu_internal.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

/* ---- parameter table: one row per double field the list of hsu_params.h checks (use FREE or
 * CHECK), with its limits */

enum bound { B_NONE, B_GT, B_GE, B_LT };

struct field_rule {
  const char *name;  /* API field name == JSON Pointer token */
  size_t offset;     /* offsetof(struct hsu_params, ...) */
  int lo_kind;       /* B_GT (> lo), B_GE (>= lo) */
  double lo;
  int hi_kind;       /* B_NONE or B_LT (< hi) */
  double hi;
  const char *unit;  /* for the message ("-" is printed as nothing) */
};

/* the rows of hsu_params.h whose use is FREE or CHECK (THERMAL ones: by hand below) */
#define RULE(f, u, use, lo, lk, hi, hk, ...)                                                   \
  HSU_P_IF_CHECKED(use, {#f, offsetof(struct hsu_params, f), B_##lk, lo, B_##hk, hi, u}, )

static const struct field_rule rules[] = {HSU_UNIT_PARAMS(RULE, HSU_P_SKIP, HSU_P_SKIP)};

/* orifice_count: an integer; 1e6 orifices is far beyond any unit and keeps K finite */
#define HSU_MAX_ORIFICES 1000000

int hsu_params_check(const struct hsu_params *p, struct sim_err *err)
{
  if (!p)
    return sim_err_set(err, SIM_E_INVALID, "", "unit parameters missing");
  for (size_t i = 0; i < sizeof rules / sizeof rules[0]; i++) {
    const struct field_rule *r = &rules[i];
    const char *unit = strcmp(r->unit, "-") ? r->unit : "";
    double v = *(const double *)((const char *)p + r->offset);
    char ptr[64];
    ptr[0] = '/';
    size_t k = 0;
    while (r->name[k] && k + 2 < sizeof ptr) {
      ptr[k + 1] = r->name[k];
      k++;
    }
    ptr[k + 1] = '\0';
    if (!isfinite(v))
      return sim_err_set(err, SIM_E_INVALID, ptr, "%s must be a finite number", r->name);
    if (r->lo_kind == B_GT && !(v > r->lo))
      return sim_err_set(err, SIM_E_INVALID, ptr, "%s = %g %s must be > %g", r->name, v, unit,
                         r->lo);
    if (r->lo_kind == B_GE && !(v >= r->lo))
      return sim_err_set(err, SIM_E_INVALID, ptr, "%s = %g %s must be >= %g", r->name, v,
                         unit, r->lo);
    if (r->hi_kind == B_LT && !(v < r->hi))
      return sim_err_set(err, SIM_E_INVALID, ptr, "%s = %g %s must be < %g", r->name, v, unit,
                         r->hi);
  }
  if (p->orifice_count < 1 || p->orifice_count > HSU_MAX_ORIFICES)
    return sim_err_set(err, SIM_E_INVALID, "/orifice_count",
                       "orifice_count = %d must be in [1, %d]", p->orifice_count,
                       HSU_MAX_ORIFICES);
  static const char *const vname[2] = {"compression", "rebound"};
  for (int v = 0; v < 2; v++) {
    const struct hsu_valve *va = &p->valves[v];
    if (!va->present)
      continue;
#define VALVE_RULE(f, u, lk, ...) {#f, va->f, B_##lk == B_GT, u},
    const struct {
      const char *name;
      double value;
      int strict; /* 1: > 0, 0: >= 0 */
      const char *unit;
    } vr[] = {HSU_VALVE_PARAMS(VALVE_RULE)};
#undef VALVE_RULE
    for (size_t j = 0; j < sizeof vr / sizeof vr[0]; j++) {
      const char *unit = strcmp(vr[j].unit, "-") ? vr[j].unit : "";
      char ptr[64];
      snprintf(ptr, sizeof ptr, "/valves/%s/%s", vname[v], vr[j].name);
      double x = vr[j].value;
      if (!isfinite(x) || (vr[j].strict ? !(x > 0.0) : !(x >= 0.0)))
        return sim_err_set(err, SIM_E_INVALID, ptr, "valves/%s/%s = %g %s must be a finite "
                           "number %s 0", vname[v], vr[j].name, x, unit,
                           vr[j].strict ? ">" : ">=");
    }
    /* the valve flow coefficient must be representable, as K is */
    if (!isfinite(va->discharge_coefficient * va->max_area * sqrt(2.0 / p->oil_density)))
      return sim_err_set(err, SIM_E_INVALID, "/valves", "valve flow coefficient is not finite");
  }
  if (p->gas_model != HSU_GAS_POLYTROPIC && p->gas_model != HSU_GAS_THERMAL)
    return sim_err_set(err, SIM_E_INVALID, "/gas_model", "gas_model %d is neither polytropic "
                       "nor thermal", p->gas_model);
  if (p->gas_model == HSU_GAS_THERMAL) {
    if (!isfinite(p->thermal_time_constant) || !(p->thermal_time_constant > 0.0))
      return sim_err_set(err, SIM_E_INVALID, "/thermal_time_constant",
                         "thermal_time_constant = %g s must be a finite number > 0 (thermal gas)",
                         p->thermal_time_constant);
    /* gamma <= 1 has no adiabatic compression; above 5/3 no real gas */
    if (!isfinite(p->heat_capacity_ratio) || !(p->heat_capacity_ratio > 1.0) ||
        p->heat_capacity_ratio > 5.0 / 3.0 + 1e-12)
      return sim_err_set(err, SIM_E_INVALID, "/heat_capacity_ratio",
                         "heat_capacity_ratio = %g must be in (1, 5/3]", p->heat_capacity_ratio);
    if (!isfinite(p->gas_temperature) || !(p->gas_temperature > 0.0))
      return sim_err_set(err, SIM_E_INVALID, "/gas_temperature",
                         "gas_temperature = %g K must be a finite number > 0", p->gas_temperature);
  }
  if (!(p->vapour_pressure < p->rated_pressure))
    return sim_err_set(err, SIM_E_INVALID, "/vapour_pressure",
                       "vapour_pressure = %g Pa must be < rated_pressure = %g Pa",
                       p->vapour_pressure, p->rated_pressure);
  if (!(p->piston_area > p->rod_area))
    return sim_err_set(err, SIM_E_INVALID, "/rod_area",
                       "rod_area = %g m^2 must be < piston_area = %g m^2", p->rod_area,
                       p->piston_area);
  /* The derived quantities must be representable: K, the charge pressure plus the floating
   * piston's weight, and the gas stiffness. */
  double K = p->orifice_count * p->discharge_coefficient * p->orifice_area *
             sqrt(2.0 / p->oil_density);
  if (!isfinite(K) || !(K > 0.0))
    return sim_err_set(err, SIM_E_INVALID, "/orifice_area",
                       "orifice flow coefficient n_o*Cd*Ao*sqrt(2/rho) = %g is not a positive "
                       "finite number",
                       K);
  double p0 = p->gas_precharge_pressure + p->floating_piston_mass * p->gravity /
                                              p->floating_piston_area;
  if (!isfinite(p0))
    return sim_err_set(err, SIM_E_INVALID, "/floating_piston_mass",
                       "initial pressure P0 + mf*g/Af = %g Pa is not finite", p0);
  return 0;
}

/* ---- the free-able parameters (hsu_calib.h): the rows of hsu_params.h whose use is FREE, and
 * the valves' doubles (index 0 = HSU_VALVE_COMPRESSION, 1 = HSU_VALVE_REBOUND). Here, beside
 * the core's table of limits, because both the calibration (hsu_calib.c) and the sensitivity
 * driver (hsu_sens.c) name parameters by index: in either of them the two files called each
 * other in a circle (issue 11). */

static const struct {
  const char *name;
  size_t offset;
} param_table[] = {
#define FREE_ROW(f, u, use, ...) HSU_P_IF_FREE(use, {#f, offsetof(struct hsu_params, f)}, )
    HSU_UNIT_PARAMS(FREE_ROW, HSU_P_SKIP, HSU_P_SKIP)
    /* the valves of MODEL 6.2 (free only if the unit has that valve: the API checks) */
#define VALVE_ROW_C(f, ...) {"valves/compression/" #f, offsetof(struct hsu_params, valves[0].f)},
#define VALVE_ROW_R(f, ...) {"valves/rebound/" #f, offsetof(struct hsu_params, valves[1].f)},
    HSU_VALVE_PARAMS(VALVE_ROW_C) HSU_VALVE_PARAMS(VALVE_ROW_R)
};
#define N_PARAMS ((int)(sizeof param_table / sizeof param_table[0]))

int hsu_param_index(const char *name)
{
  if (!name)
    return -1;
  for (int i = 0; i < N_PARAMS; i++)
    if (!strcmp(param_table[i].name, name))
      return i;
  return -1;
}

const char *hsu_param_name(int index)
{
  return index >= 0 && index < N_PARAMS ? param_table[index].name : NULL;
}

double *hsu_param_ref(struct hsu_params *p, int index)
{
  if (!p || index < 0 || index >= N_PARAMS)
    return NULL;
  return (double *)((char *)p + param_table[index].offset);
}

/* ---- oil and gas */

void hsu_oil(const struct hsu_params *p, double pr, double *beta_eff, double *dbeta_dp,
             double *G)
{
  double beta = p->bulk_modulus;
  double alpha = p->entrained_air;
  if (alpha == 0.0) {
    if (beta_eff)
      *beta_eff = beta;
    if (dbeta_dp)
      *dbeta_dp = 0.0;
    if (G)
      *G = pr / beta;
    return;
  }
  double a = alpha * HSU_PA_ATM;
  double den = pr * pr + a * beta;
  if (beta_eff)
    *beta_eff = beta * pr * (pr + a) / den;
  if (dbeta_dp)
    *dbeta_dp = beta * a * (2.0 * beta * pr - pr * pr + a * beta) / (den * den);
  /* G = p/beta - ln(1 + a/p) - (a/beta) ln(p + a), the same function as
   * (p + beta ln p - (a + beta) ln(p + a))/beta without its cancellation: there beta ln p and
   * (a + beta) ln(p + a) are 1e4 times G at working pressures, which left G 2e-12 relative
   * (the Newton steps of oil_g_inverse wandered at that noise until bisection stopped them). */
  if (G)
    *G = pr > 0.0 ? pr / beta - log1p(a / pr) - a / beta * log(pr + a)
                  : (pr == 0.0 ? -INFINITY : NAN);
}

double hsu_gas_pressure(const struct hsu_params *p, double x)
{
  double vg = p->gas_volume - p->floating_piston_area * x;
  return p->gas_precharge_pressure * pow(p->gas_volume / vg, p->polytropic_index);
}

void hsu_unit_initial_state(const struct hsu_params *p, double z0, double *y)
{
  double x0 = p->rod_area / p->floating_piston_area * z0;
  double pg;
  if (p->gas_model == HSU_GAS_THERMAL) /* charged at T0, at rest with the wall: T = T0 */
    pg = p->gas_precharge_pressure * p->gas_volume /
         (p->gas_volume - p->floating_piston_area * x0);
  else
    pg = hsu_gas_pressure(p, x0);
  double pr = pg + p->floating_piston_mass * p->gravity / p->floating_piston_area;
  y[0] = x0;
  y[1] = 0.0;
  y[2] = pr;
  y[3] = pr;
  if (p->gas_model == HSU_GAS_THERMAL)
    y[4] = p->gas_temperature;
}

void hsu_unit_volumes(const struct hsu_params *p, double z, const double y[4], double g[3])
{
  g[0] = p->upper_chamber_volume - p->piston_area * z + p->floating_piston_area * y[0];
  g[1] = p->lower_chamber_volume + (p->piston_area - p->rod_area) * z;
  g[2] = p->gas_volume - p->floating_piston_area * y[0];
}

/* Orifice law with the valves (MODEL 6.2): q and dq/d(dp).
 *   g(dp) = sqrt(2/rho)*dp/(dp^2 + pt^2)^(1/4),  g' = sqrt(2/rho)*(dp^2/2 + pt^2)/D^(5/4)
 *   q = n_o*Cd*Ao*g + sum_v Cd_v*A_v(dp)*g
 *   A_v = Amax*S(u), u = kv*(dir*dp - pc)/Amax (dir +1 compression, -1 rebound),
 *   dA_v/d(dp) = kv*dir*S'(u), S'(u) = 6u(1 - u) on (0, 1), 0 elsewhere. */
static void orifice(const struct hsu_params *p, double dp, double *q, double *dqd)
{
  double c = sqrt(2.0 / p->oil_density);
  double K = p->orifice_count * p->discharge_coefficient * p->orifice_area * c;
  double pt = p->transition_pressure;
  double D = dp * dp + pt * pt;
  double r4 = sqrt(sqrt(D)); /* D^(1/4) */
  /* the orifices exactly as without valves (same operations, same rounding: a unit without
   * valves gives the paper unit's results bit for bit) */
  double Q = K * dp / r4, Qd = K * (0.5 * dp * dp + pt * pt) / (D * r4);
  double g = c * dp / r4, gd = c * (0.5 * dp * dp + pt * pt) / (D * r4);
  for (int v = 0; v < 2; v++) {
    const struct hsu_valve *va = &p->valves[v];
    if (!va->present)
      continue;
    double dir = v == HSU_VALVE_COMPRESSION ? 1.0 : -1.0;
    double u = va->gradient * (dir * dp - va->cracking_pressure) / va->max_area;
    if (!(u > 0.0))
      continue; /* closed: no flow, no slope (S and S' are 0 at u = 0) */
    double S = 1.0, Sd = 0.0;
    if (u < 1.0) {
      S = u * u * (3.0 - 2.0 * u);
      Sd = 6.0 * u * (1.0 - u);
    }
    double Cv = va->discharge_coefficient;
    Q += Cv * va->max_area * S * g;
    Qd += Cv * (va->max_area * S * gd + g * va->gradient * dir * Sd);
  }
  *q = Q;
  if (dqd)
    *dqd = Qd;
}

/* The chamber and gas volumes' domain (MODEL 1.4): HSU_DOM_OK, or the first volume that has
 * run out, in the order upper, lower, gas. */
static int volume_domain(const double vol[3])
{
  if (!(vol[0] > 0.0))
    return HSU_DOM_UPPER;
  if (!(vol[1] > 0.0))
    return HSU_DOM_LOWER;
  if (!(vol[2] > 0.0))
    return HSU_DOM_GAS;
  return HSU_DOM_OK;
}

/* The state's domain before any evaluation: HSU_DOM_NONFINITE when one of y[0..nfinite-1], z,
 * zd or (thermal) the gas temperature y[4] is not finite (or T <= 0), else the volumes' domain;
 * vol gets the volumes. Inlined, so that a constant nfinite and thermal cost nothing. */
static inline __attribute__((always_inline)) int state_domain(const struct hsu_params *p,
                                                              double z, double zd,
                                                              const double *y, int nfinite,
                                                              int thermal, double vol[3])
{
  for (int i = 0; i < nfinite; i++)
    if (!isfinite(y[i]))
      return HSU_DOM_NONFINITE;
  if (!isfinite(z) || !isfinite(zd) || (thermal && !(isfinite(y[4]) && y[4] > 0.0)))
    return HSU_DOM_NONFINITE;
  hsu_unit_volumes(p, z, y, vol);
  return volume_domain(vol);
}

/* Gas pressure at gas volume Vg (and temperature T for the thermal gas). */
static double gas_p(const struct hsu_params *p, double Vg, double T)
{
  if (p->gas_model == HSU_GAS_THERMAL)
    return p->gas_precharge_pressure * (p->gas_volume / Vg) * (T / p->gas_temperature);
  return p->gas_precharge_pressure * pow(p->gas_volume / Vg, p->polytropic_index);
}

/* The pressure-form RHS; thermal: the state has T as y[4] and ydot[4] is dT/dt (MODEL 6.3).
 * With thermal = 0 the operations are those of the polytropic unit whatever gas_model says
 * (hsu_unit_rhs's contract). Always inlined with a constant thermal, so that the polytropic
 * stations pay nothing for the thermal branches (measured: a variable flag cost the 20 s
 * hsu ride 0.8 % more instructions). */
static inline __attribute__((always_inline)) int eval_pressure(const struct hsu_params *p, double z, double zd, const double *y,
                         double *ydot, double *force, int *why, int thermal)
{
  int w = HSU_DOM_OK;
  double v = y[1], p1 = y[2], p2 = y[3];
  double Ap = p->piston_area, Ar = p->rod_area, Af = p->floating_piston_area;
  double vol[3];
  w = state_domain(p, z, zd, y, 4, thermal, vol);
  if (w != HSU_DOM_OK)
    goto bad;
  if (p->entrained_air > 0.0 && (!(p1 > 0.0) || !(p2 > 0.0))) {
    w = HSU_DOM_PRESSURE;
    goto bad;
  }
  double be1, be2, G1, G2, q;
  hsu_oil(p, p1, &be1, NULL, &G1);
  hsu_oil(p, p2, &be2, NULL, &G2);
  double s = exp(0.5 * (G2 - G1));
  orifice(p, p2 - p1, &q, NULL);
  double pg = thermal ? gas_p(p, vol[2], y[4])
                      : p->gas_precharge_pressure * pow(p->gas_volume / vol[2],
                                                        p->polytropic_index);
  double mf = p->floating_piston_mass;
  ydot[0] = v;
  ydot[1] = ((p2 - pg) * Af - mf * p->gravity - p->floating_piston_friction * v) / mf;
  ydot[2] = be1 / vol[1] * (q * s - (Ap - Ar) * zd);
  ydot[3] = be2 / vol[0] * (Ap * zd - q / s - Af * v);
  if (thermal) /* dVg/dt = -Af*v */
    ydot[4] = (p->heat_capacity_ratio - 1.0) * y[4] * Af * v / vol[2] +
              (p->gas_temperature - y[4]) / p->thermal_time_constant;
  double F = p2 * Ap - p1 * (Ap - Ar) - p->ambient_pressure * Ar + p->piston_friction * zd;
  if (force)
    *force = F;
  for (int i = 0; i < 4 + thermal; i++)
    if (!isfinite(ydot[i])) {
      w = HSU_DOM_NONFINITE;
      goto bad;
    }
  if (!isfinite(F)) {
    w = HSU_DOM_NONFINITE;
    goto bad;
  }
  if (why)
    *why = HSU_DOM_OK;
  return 0;
bad:
  if (why)
    *why = w;
  return 1;
}

int hsu_model_eval(const struct hsu_params *p, double z, double zd, const double y[4],
                   double ydot[4], double *force, int *why)
{
  return eval_pressure(p, z, zd, y, ydot, force, why, 0);
}

int hsu_unit_rhs(const struct hsu_params *p, double z, double zd, const double y[4],
                 double ydot[4], double *force)
{
  return eval_pressure(p, z, zd, y, ydot, force, NULL, 0);
}

int hsu_unit_rhs_n(const struct hsu_params *p, double z, double zd, const double *y,
                   double *ydot, double *force)
{
  return p->gas_model == HSU_GAS_THERMAL ? eval_pressure(p, z, zd, y, ydot, force, NULL, 1)
                                          : eval_pressure(p, z, zd, y, ydot, force, NULL, 0);
}

/* The pressure-form Jacobian over n = 4 (polytropic law) or 5 (thermal) states. Thermal adds
 *   pg = P0 V0 T/(T0 Vg):  dpg/dx = pg Af/Vg,  dpg/dT = pg/T
 *   dT/dt = (gamma - 1) T Af v/Vg + (T_w - T)/tau:
 *     d/dx = (gamma - 1) T Af^2 v/Vg^2, d/dv = (gamma - 1) T Af/Vg,
 *     d/dT = (gamma - 1) Af v/Vg - 1/tau
 * and T enters no other row (the chambers and the rod force do not see the gas). */
static void jac_pressure(const struct hsu_params *p, double z, double zd, const double *y,
                         int thermal, double J[HSU_MAX_NSTATE][HSU_MAX_NSTATE], double *dz,
                         double *dzd, double *dF, double *dF_dz, double *dF_dzd)
{
  double p1 = y[2], p2 = y[3];
  double Ap = p->piston_area, Ar = p->rod_area, Af = p->floating_piston_area;
  double mf = p->floating_piston_mass;
  double vol[3];
  hsu_unit_volumes(p, z, y, vol);
  double Vu = vol[0], Vl = vol[1], Vg = vol[2];
  double be1, be2, dbe1, dbe2, G1, G2, q, qd;
  hsu_oil(p, p1, &be1, &dbe1, &G1);
  hsu_oil(p, p2, &be2, &dbe2, &G2);
  double s = exp(0.5 * (G2 - G1));
  orifice(p, p2 - p1, &q, &qd);
  double pg, dpg_dx;
  if (thermal) {
    pg = gas_p(p, Vg, y[4]);
    dpg_dx = pg * Af / Vg;
  } else {
    pg = p->gas_precharge_pressure * pow(p->gas_volume / Vg, p->polytropic_index);
    dpg_dx = p->polytropic_index * pg * Af / Vg;
  }
  double M1 = q * s - (Ap - Ar) * zd;      /* lower chamber net inflow */
  double M2 = Ap * zd - q / s - Af * y[1]; /* upper chamber net inflow */
  int n = 4 + thermal;
  if (J) {
    for (int i = 0; i < n; i++)
      for (int j = 0; j < n; j++)
        J[i][j] = 0.0;
    J[0][1] = 1.0;
    J[1][0] = -Af * dpg_dx / mf;
    J[1][1] = -p->floating_piston_friction / mf;
    J[1][3] = Af / mf;
    /* dp1/dt = be1/Vl*M1; dM1/dp1 = -qd*s - q*s/(2 be1); dM1/dp2 = qd*s + q*s/(2 be2) */
    J[2][2] = dbe1 / Vl * M1 + be1 / Vl * (-qd * s - q * s / (2.0 * be1));
    J[2][3] = be1 / Vl * (qd * s + q * s / (2.0 * be2));
    /* dp2/dt = be2/Vu*M2; dM2/dp1 = qd/s - q/(2 s be1); dM2/dp2 = -qd/s + q/(2 s be2) */
    J[3][0] = -be2 / (Vu * Vu) * Af * M2;
    J[3][1] = -be2 / Vu * Af;
    J[3][2] = be2 / Vu * (qd / s - q / (2.0 * s * be1));
    J[3][3] = dbe2 / Vu * M2 + be2 / Vu * (-qd / s + q / (2.0 * s * be2));
    if (thermal) {
      double gm1 = p->heat_capacity_ratio - 1.0, T = y[4], v = y[1];
      J[1][4] = -Af / mf * pg / T;
      J[4][0] = gm1 * T * Af * Af * v / (Vg * Vg);
      J[4][1] = gm1 * T * Af / Vg;
      J[4][4] = gm1 * Af * v / Vg - 1.0 / p->thermal_time_constant;
    }
  }
  if (dz) {
    dz[0] = 0.0;
    dz[1] = 0.0;
    dz[2] = -be1 / (Vl * Vl) * (Ap - Ar) * M1;
    dz[3] = be2 / (Vu * Vu) * Ap * M2;
    if (thermal)
      dz[4] = 0.0;
  }
  if (dzd) {
    dzd[0] = 0.0;
    dzd[1] = 0.0;
    dzd[2] = -be1 / Vl * (Ap - Ar);
    dzd[3] = be2 / Vu * Ap;
    if (thermal)
      dzd[4] = 0.0;
  }
  if (dF) {
    dF[0] = 0.0;
    dF[1] = 0.0;
    dF[2] = -(Ap - Ar);
    dF[3] = Ap;
    if (thermal)
      dF[4] = 0.0;
  }
  if (dF_dz)
    *dF_dz = 0.0;
  if (dF_dzd)
    *dF_dzd = p->piston_friction;
}

void hsu_unit_jac(const struct hsu_params *p, double z, double zd, const double y[4],
                  double J[4][4], double dz[4], double dzd[4], double dF[4], double *dF_dz,
                  double *dF_dzd)
{
  double Jn[HSU_MAX_NSTATE][HSU_MAX_NSTATE];
  jac_pressure(p, z, zd, y, 0, J ? Jn : NULL, dz, dzd, dF, dF_dz, dF_dzd);
  if (J)
    for (int i = 0; i < 4; i++)
      for (int j = 0; j < 4; j++)
        J[i][j] = Jn[i][j];
}

void hsu_unit_jac_n(const struct hsu_params *p, double z, double zd, const double *y,
                    double J[HSU_MAX_NSTATE][HSU_MAX_NSTATE], double *dz, double *dzd,
                    double *dF, double *dF_dz, double *dF_dzd)
{
  jac_pressure(p, z, zd, y, p->gas_model == HSU_GAS_THERMAL, J, dz, dzd, dF, dF_dz, dF_dzd);
}

/* ---- the mass form: state (x, v, m1, m2), m_i = exp(G(p_i))*V_i (m^3 at the charge density)
 *
 *   dm1/dt = -dm2/dt = Phi = exp((G1 + G2)/2)*q(p2 - p1)
 *   p_i = G^-1(ln(m_i/V_i))
 * The total m1 + m2 is a linear invariant, which BDF (and its Newton iteration with this
 * Jacobian, whose m1 and m2 rows are exact negatives) keeps to rounding: no numerical oil
 * creep. Derivatives of the recovered pressures: dp_i/dm_i = be_i/m_i,
 * dp2/dx = -be2*Af/Vu, dp2/dz = be2*Ap/Vu, dp1/dz = -be1*(Ap - Ar)/Vl. */

/* G^-1 by bracketing and safeguarded Newton in u = ln p: the robust fallback of
 * oil_g_inverse below, from the start u. G is increasing from -inf (p -> 0) to +inf. */
static double oil_g_inverse_bracketed(const struct hsu_params *p, double g, double u)
{
  double lo = u, hi = u, G;
  hsu_oil(p, exp(u), NULL, NULL, &G);
  double step = 1.0;
  if (G > g) {
    for (int i = 0; i < 200; i++) {
      lo -= step;
      step *= 2.0;
      hsu_oil(p, exp(lo), NULL, NULL, &G);
      if (G <= g)
        break;
    }
  } else {
    for (int i = 0; i < 200; i++) {
      hi += step;
      step *= 2.0;
      if (hi > 709.0) {
        hi = 709.0;
        break;
      }
      hsu_oil(p, exp(hi), NULL, NULL, &G);
      if (G >= g)
        break;
    }
  }
  for (int it = 0; it < 100; it++) {
    double pr = exp(u), be;
    hsu_oil(p, pr, &be, NULL, &G);
    double h = G - g;
    if (h > 0.0)
      hi = u;
    else
      lo = u;
    double du = -h / (pr / be); /* dG/du = p/be */
    double un = u + du;
    if (!(un > lo && un < hi))
      un = 0.5 * (lo + hi);
    if (fabs(un - u) < 1e-15 * fmax(1.0, fabs(u)) || hi - lo < 1e-15 * fmax(1.0, fabs(u)))
      return exp(un);
    u = un;
  }
  return exp(u);
}

/* G^-1: the pressure whose density function is g. alpha = 0: beta*g. alpha > 0, a = alpha*pa:
 * the start solves the leading terms exactly, G ~ p/beta - a/p - (a/beta) ln p (ln(1 + a/p)
 * ~ a/p for p >> a), i.e. the root of p^2 - beta*g'*p - a*beta = 0 with g' = g + (a/beta) ln p
 * taken at the quadratic's first root; that is within (a/p)^2 of the answer at working
 * pressures (1e-8 at 3 MPa with 0.3 % air), where the plain beta*g is 10 % off. Newton in
 * u = ln p then converges quadratically (error after a step du ~ du^2/2, as G'' ~ G' in u):
 * one or two evaluations of G instead of the 15 the bracketed search took; a step under
 * 1e-10 leaves an error far below one ulp. A start in the low-pressure region (p ~ a, where
 * ln(1 + a/p) is not a/p) or a large step falls back on the bracketed search. */
/* The positive root of p^2 - b p - c = 0 (c > 0), without cancellation for b < 0. */
static double quad_root(double b, double c)
{
  double d = sqrt(b * b + 4.0 * c);
  return b >= 0.0 ? 0.5 * (b + d) : 2.0 * c / (d - b);
}

static double oil_g_inverse(const struct hsu_params *p, double g)
{
  double beta = p->bulk_modulus;
  if (p->entrained_air == 0.0)
    return beta * g;
  double a = p->entrained_air * HSU_PA_ATM;
  double pq = quad_root(beta * g, a * beta), u0;
  if (pq > 10.0 * a) {
    u0 = log(quad_root(beta * g + a * log(pq + a), a * beta));
  } else {
    /* p < 10 a, where p/beta < 1e-5 ln(1 + a/p): G ~ -ln(1 + a/p) - (a/beta) ln(p + a) */
    double e = expm1(-(g + a / beta * log(a)));
    double pl = e > 0.0 ? a / e : 0.0;
    if (pl > 0.0 && isfinite(pl))
      u0 = log(a / expm1(-(g + a / beta * log(pl + a))));
    else /* p << a: G ~ ln p - (1 + a/beta) ln a */
      u0 = g + (1.0 + a / beta) * log(a);
  }
  double u = u0;
  for (int it = 0; it < 8 && u < 709.0; it++) {
    double pr = exp(u), be, G;
    hsu_oil(p, pr, &be, NULL, &G);
    double du = -(G - g) * be / pr; /* dG/du = p/be */
    if (!isfinite(du) || fabs(du) > 0.5)
      break;
    u += du;
    if (fabs(du) <= 1e-10 * fmax(1.0, fabs(u)))
      return exp(u);
  }
  return oil_g_inverse_bracketed(p, g, u0);
}

void hsu_unit_to_mass(const struct hsu_params *p, double z, const double y[4], double ym[4])
{
  double vol[3], G1, G2;
  hsu_unit_volumes(p, z, y, vol);
  hsu_oil(p, y[2], NULL, NULL, &G1);
  hsu_oil(p, y[3], NULL, NULL, &G2);
  ym[0] = y[0];
  ym[1] = y[1];
  ym[2] = exp(G1) * vol[1];
  ym[3] = exp(G2) * vol[0];
}

int hsu_unit_from_mass(const struct hsu_params *p, double z, const double ym[4], double y[4])
{
  double vol[3];
  hsu_unit_volumes(p, z, ym, vol);
  y[0] = ym[0];
  y[1] = ym[1];
  if (!(vol[0] > 0.0) || !(vol[1] > 0.0) || !(ym[2] > 0.0) || !(ym[3] > 0.0) ||
      !isfinite(ym[2]) || !isfinite(ym[3])) {
    y[2] = y[3] = NAN;
    return 1;
  }
  y[2] = oil_g_inverse(p, log(ym[2] / vol[1]));
  y[3] = oil_g_inverse(p, log(ym[3] / vol[0]));
  return (isfinite(y[2]) && isfinite(y[3])) ? 0 : 1;
}

int hsu_unit_nstate(const struct hsu_params *p)
{
  return p->gas_model == HSU_GAS_THERMAL ? 5 : 4;
}


double hsu_gas_pressure_state(const struct hsu_params *p, const double *y)
{
  double Vg = p->gas_volume - p->floating_piston_area * y[0];
  return gas_p(p, Vg, p->gas_model == HSU_GAS_THERMAL ? y[4] : 0.0);
}

/* The mass-form RHS and force at the state ym with its chamber pressures y[2], y[3] already
 * recovered (y[0], y[1] = x, v): everything after the inversion p_i = G^-1(ln(m_i/V_i)).
 * Returns 0, or 1 with *w (not NULL) the domain verdict. */
static int eval_mass_at(const struct hsu_params *p, double zd, const double *ym, const double *y,
                        const double vol[3], double *ydot, double *force, int *w)
{
  int thermal = p->gas_model == HSU_GAS_THERMAL;
  double G1, G2, q;
  hsu_oil(p, y[2], NULL, NULL, &G1);
  hsu_oil(p, y[3], NULL, NULL, &G2);
  orifice(p, y[3] - y[2], &q, NULL);
  double Phi = exp(0.5 * (G1 + G2)) * q;
  double Af = p->floating_piston_area, mf = p->floating_piston_mass;
  double pg = gas_p(p, vol[2], thermal ? ym[4] : 0.0);
  ydot[0] = ym[1];
  ydot[1] = ((y[3] - pg) * Af - mf * p->gravity - p->floating_piston_friction * ym[1]) / mf;
  ydot[2] = Phi;
  ydot[3] = -Phi;
  if (thermal) /* dVg/dt = -Af*v */
    ydot[4] = (p->heat_capacity_ratio - 1.0) * ym[4] * Af * ym[1] / vol[2] +
              (p->gas_temperature - ym[4]) / p->thermal_time_constant;
  double F = y[3] * p->piston_area - y[2] * (p->piston_area - p->rod_area) -
             p->ambient_pressure * p->rod_area + p->piston_friction * zd;
  if (!isfinite(Phi) || !isfinite(ydot[1]) || !isfinite(F)) {
    *w = HSU_DOM_NONFINITE;
    return 1;
  }
  if (force)
    *force = F;
  return 0;
}

int hsu_model_eval_mass(const struct hsu_params *p, double z, double zd, const double *ym,
                        double *ydot, double *force, double *ypr, int *why)
{
  double y[4], vol[3];
  int w = HSU_DOM_OK;
  int thermal = p->gas_model == HSU_GAS_THERMAL;
  w = state_domain(p, z, zd, ym, 2, thermal, vol);
  if (w != HSU_DOM_OK)
    goto bad;
  if (hsu_unit_from_mass(p, z, ym, y)) {
    w = HSU_DOM_PRESSURE;
    goto bad;
  }
  if (eval_mass_at(p, zd, ym, y, vol, ydot, force, &w))
    goto bad;
  if (ypr) {
    for (int i = 0; i < 4; i++)
      ypr[i] = y[i];
    if (thermal)
      ypr[4] = ym[4];
  }
  if (why)
    *why = HSU_DOM_OK;
  return 0;
bad:
  if (why)
    *why = w;
  return 1;
}

int hsu_model_eval_mass_at(const struct hsu_params *p, double z, double zd, const double *ym,
                           const double *ypr, double *ydot, double *force)
{
  double vol[3];
  int w = HSU_DOM_OK;
  if (!isfinite(ym[0]) || !isfinite(ym[1]) || !isfinite(ypr[2]) || !isfinite(ypr[3]) ||
      !isfinite(z) || !isfinite(zd) ||
      (p->gas_model == HSU_GAS_THERMAL && !(isfinite(ym[4]) && ym[4] > 0.0)))
    return 1;
  if (p->entrained_air > 0.0 && (!(ypr[2] > 0.0) || !(ypr[3] > 0.0)))
    return 1;
  hsu_unit_volumes(p, z, ym, vol);
  if (volume_domain(vol) != HSU_DOM_OK)
    return 1;
  return eval_mass_at(p, zd, ym, ypr, vol, ydot, force, &w);
}

int hsu_unit_rhs_mass(const struct hsu_params *p, double z, double zd, const double ym[4],
                      double ydot[4], double *force)
{
  if (p->gas_model == HSU_GAS_THERMAL)
    return 1; /* 5 states: hsu_model_eval_mass */
  return hsu_model_eval_mass(p, z, zd, ym, ydot, force, NULL, NULL);
}

/* The mass-form Jacobian of either gas model (n = 4 or 5 states); thermal adds
 *   pg = P0 V0 T/(T0 Vg):  dpg/dx = pg Af/Vg,  dpg/dT = pg/T
 *   dT/dt = (gamma - 1) T Af v/Vg + (T_w - T)/tau:
 *     d/dx = (gamma - 1) T Af^2 v/Vg^2, d/dv = (gamma - 1) T Af/Vg,
 *     d/dT = (gamma - 1) Af v/Vg - 1/tau */
static int jac_mass_at(const struct hsu_params *p, double z, double zd, const double *ym,
                       const double *y, double J[HSU_MAX_NSTATE][HSU_MAX_NSTATE], double dz[4],
                       double dzd[4], double dF[4], double *dF_dz, double *dF_dzd)
{
  double vol[3];
  int thermal = p->gas_model == HSU_GAS_THERMAL;
  hsu_unit_volumes(p, z, ym, vol);
  double Vu = vol[0], Vl = vol[1], Vg = vol[2];
  if (!(Vg > 0.0))
    return 1;
  double Ap = p->piston_area, Ar = p->rod_area, Af = p->floating_piston_area;
  double mf = p->floating_piston_mass;
  double be1, be2, G1, G2, q, qd;
  hsu_oil(p, y[2], &be1, NULL, &G1);
  hsu_oil(p, y[3], &be2, NULL, &G2);
  orifice(p, y[3] - y[2], &q, &qd);
  double E = exp(0.5 * (G1 + G2));
  double dPhi_dp1 = E * (q / (2.0 * be1) - qd), dPhi_dp2 = E * (q / (2.0 * be2) + qd);
  double dp1_dm1 = be1 / ym[2], dp2_dm2 = be2 / ym[3];
  double dp2_dx = -be2 * Af / Vu, dp2_dz = be2 * Ap / Vu, dp1_dz = -be1 * (Ap - Ar) / Vl;
  double T = thermal ? ym[4] : 0.0;
  double pg = gas_p(p, Vg, T);
  double dpg_dx = (thermal ? 1.0 : p->polytropic_index) * pg * Af / Vg;
  if (J) {
    for (int i = 0; i < HSU_MAX_NSTATE; i++)
      for (int j = 0; j < HSU_MAX_NSTATE; j++)
        J[i][j] = 0.0;
    if (thermal) {
      double gm1 = p->heat_capacity_ratio - 1.0, v = ym[1];
      J[1][4] = -Af / mf * pg / T;
      J[4][0] = gm1 * T * Af * Af * v / (Vg * Vg);
      J[4][1] = gm1 * T * Af / Vg;
      J[4][4] = gm1 * Af * v / Vg - 1.0 / p->thermal_time_constant;
    }
    J[0][1] = 1.0;
    J[1][0] = Af / mf * (dp2_dx - dpg_dx);
    J[1][1] = -p->floating_piston_friction / mf;
    J[1][3] = Af / mf * dp2_dm2;
    J[2][0] = dPhi_dp2 * dp2_dx;
    J[2][2] = dPhi_dp1 * dp1_dm1;
    J[2][3] = dPhi_dp2 * dp2_dm2;
    for (int j = 0; j < 4; j++)
      J[3][j] = -J[2][j];
  }
  if (dz) {
    dz[0] = 0.0;
    dz[1] = Af / mf * dp2_dz;
    dz[2] = dPhi_dp1 * dp1_dz + dPhi_dp2 * dp2_dz;
    dz[3] = -dz[2];
  }
  if (dzd)
    for (int i = 0; i < 4; i++)
      dzd[i] = 0.0;
  if (dF) {
    dF[0] = Ap * dp2_dx;
    dF[1] = 0.0;
    dF[2] = -(Ap - Ar) * dp1_dm1;
    dF[3] = Ap * dp2_dm2;
  }
  if (dF_dz)
    *dF_dz = Ap * dp2_dz - (Ap - Ar) * dp1_dz;
  if (dF_dzd)
    *dF_dzd = p->piston_friction;
  return 0;
}

/* The 4-state Jacobian of the polytropic unit at the mass state ym and its pressures y (J may
 * be NULL; dz, dzd, dF, dF_dz, dF_dzd as jac_mass_at takes them); 1 for the thermal gas (5
 * states: hsu_model_jac_mass) or outside the domain. */
static int jac4_at(const struct hsu_params *p, double z, double zd, const double ym[4],
                   const double y[4], double J[4][4], double dz[4], double dzd[4], double dF[4],
                   double *dF_dz, double *dF_dzd)
{
  double Jn[HSU_MAX_NSTATE][HSU_MAX_NSTATE];
  if (p->gas_model == HSU_GAS_THERMAL)
    return 1;
  if (jac_mass_at(p, z, zd, ym, y, J ? Jn : NULL, dz, dzd, dF, dF_dz, dF_dzd))
    return 1;
  if (J)
    for (int i = 0; i < 4; i++)
      for (int j = 0; j < 4; j++)
        J[i][j] = Jn[i][j];
  return 0;
}

int hsu_unit_jac_mass_at(const struct hsu_params *p, double z, double zd, const double ym[4],
                         const double y[4], double J[4][4], double dF[4])
{
  return jac4_at(p, z, zd, ym, y, J, NULL, NULL, dF, NULL, NULL);
}

int hsu_model_jac_mass(const struct hsu_params *p, double z, double zd, const double *ym,
                       double J[HSU_MAX_NSTATE][HSU_MAX_NSTATE])
{
  double y[4];
  if (hsu_unit_from_mass(p, z, ym, y))
    return 1;
  return jac_mass_at(p, z, zd, ym, y, J, NULL, NULL, NULL, NULL, NULL);
}

int hsu_unit_jac_mass(const struct hsu_params *p, double z, double zd, const double ym[4],
                      double J[4][4], double dz[4], double dzd[4], double dF[4], double *dF_dz,
                      double *dF_dzd)
{
  double y[4];
  if (p->gas_model == HSU_GAS_THERMAL || hsu_unit_from_mass(p, z, ym, y))
    return 1;
  return jac4_at(p, z, zd, ym, y, J, dz, dzd, dF, dF_dz, dF_dzd);
}
