/*
 * hsu_sens.c - forward sensitivities of the unit's rod force along a rig record (CVODES), for
 * the Jacobian of the calibration's residuals (hsu_calib.c; contract in hsu_calib.h).
 *
 * The run integrates the same equations as hsu_run (core/hsu_run.c) for a samples excitation
 * without a frequency: the mass form ym = (x, dx/dt, m1, m2) of hsu_model.c, rod motion z(t)
 * from the natural cubic spline through the record, BDF of order <= 2, the dense solver with
 * the analytic Jacobian, the same error weights (pressure tolerances carried over to the
 * masses) and an output at every record time as the end of an accepted step (stop time at
 * each output). With s_j = d ym / d p_j CVODES integrates, beside the state,
 *
 *   ds_j/dt = J(t, ym) s_j + df/dp_j (t, ym),     s_j(0) = d ym0 / d p_j
 *   dF/dp_j = dF/dym . s_j + dF/dp_j|ym           (F = F_mass(ym) + mp*zdd)
 *
 * J and dF/dym are the analytic ones of hsu_unit_jac_mass (exact, not an approximation of the
 * Newton matrix). The explicit parameter derivatives at a fixed state (df/dp_j, dF/dp_j|ym and
 * d ym0/dp_j, all algebraic: no integration) are central differences in p_j with the step
 * h_j = 6e-6*pbar_j (about the cube root of the double epsilon: truncation O(h^2) and rounding
 * O(eps/h) both near 1e-10 relative) of functions that are smooth on p_j's own scale: the RHS
 * and force at fixed chamber pressures, and the masses that hold those pressures (partials()
 * below: df/dp|ym = df/dp|pressures - J dm/dp|pressures). Differencing at fixed masses instead
 * moves the recovered pressures by beta*h/V, near the orifice's transition pressure, and made
 * the chamber-volume sensitivities 15-24 times off. This is what makes any double field of
 * struct hsu_params a sensitivity parameter without code of its own (a new model field needs
 * a row in the parameter table of hsu_calib.c and nothing here); the part that matters for
 * accuracy and speed, J s_j, is analytic. CVODES's own difference quotient
 * (CVodeSetSensDQMethod) would difference the whole RHS in the direction of s_j with a step
 * of about sqrt(rtol) of the state, i.e. J s_j to only ~1e-3 relative at rtol 1e-6. The
 * staggered corrector evaluates the sensitivity RHS several times at one converged state: J
 * and the explicit derivatives are computed once per state (cached by t and ym). The rod
 * motion is hsu_run's, with its one-entry cache (struct hsu_motion, hsu_internal.h), and the
 * chamber pressures of the last state whose RHS succeeded are reused by the Jacobian, the
 * sensitivity RHS and the error weights at that state (struct sens_run: pc_*).
 *
 * Tolerances and error control. The sensitivities take part in the local error test
 * (CVodeSetSensErrCon true; HSU_SENS_NO_ERRCON turns it off, for the calibration's steering
 * Jacobians only, hsu_calib.c), with the state's relative
 * tolerance and the state's absolute tolerances divided by pbar_j (the meaning of CVODES's
 * "estimated" tolerances, CVodeSensEEtolerances, whose own implementation cannot be used here:
 * it calls the user's weight function on pbar_j*s_j as if that were a state, and ours
 * recovers pressures from the masses). So p_j*s_j, the state's response to a 100 % change of
 * the parameter, is held to the state's own accuracy. For the masses the absolute tolerance
 * is the pressure tolerance carried over at the charge state, V/beta*atol_p; the relative part
 * carries over by itself (ds_m ~ m/beta_eff*ds_p like dm = m/beta_eff*dp). Without error
 * control the step sequence is the state's alone and nothing bounds the sensitivities'
 * truncation error where they vary faster than the state. They do: the floating piston's
 * oil-column mode (about 1.8 kHz, lightly damped) rings after the start and at every flow
 * reversal, and a parameter that moves its frequency (upper_chamber_volume,
 * floating_piston_mass, floating_piston_area; through the pressure, every parameter a little)
 * gives the sensitivity a ringing term that grows like t*cos(w t) while the state's decays:
 * relative to its own scale the sensitivities ring 10-100 times harder than the state.
 * Measured against central differences at rtol 1e-10 (tests/test_core_calib_sens.c (c)):
 * without error control those three are 131-134 % off (rms) and the others 5-19 %; with it
 * every one of the 28 parameters is within 1.4 % (docs/parts/rig.md has the table). The price
 * is the steps: with error control 2-3 times the state's (at BDF order <= 5, below; 11 times at
 * order <= 2), without exactly the state's.
 *
 * Stroke: the three volume roots of hsu_run; a root ends the run with stroke_exceeded (the
 * calibration asks for sensitivities only at points where the plain run succeeded).
 * CVODES runs in the core's one session (sim_cvode.h) with hsu_run's settings; this file adds
 * the sensitivity problem on the session's memory.
 * Reentrant: every run owns its SUNContext and all state is on the caller's stack.
 */
#include "hsu_calib.h"
#include "sim_cvode.h"
#include "hsu_internal.h"

#include <cvodes/cvodes.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdlib.h>
#include <string.h>
#include <sunmatrix/sunmatrix_dense.h>

/* relative step of the parameter differences, ~ cbrt(2.2e-16) */
#define SENS_DP_REL 6e-6

struct sens_run {
  const struct hsu_params *p;  /* the parameters of the run */
  struct hsu_params pw;        /* scratch copy for the parameter differences */
  struct hsu_motion mo;        /* z(t): the record's spline, cached per time (hsu_internal.h) */
  size_t np;
  double *ref[HSU_CALIB_MAX_FREE]; /* the free fields inside pw */
  double h[HSU_CALIB_MAX_FREE];    /* difference steps, in the parameters' units */
  double rtol, atol[4];
  /* the explicit derivatives at the last (t, ym) of cv_sens_rhs: CVODES's staggered corrector
   * evaluates the sensitivity RHS several times at the same converged state, and only s_j
   * changes between those calls */
  int cache_ok;
  double cache_t, cache_y[4], cache_J[4][4], cache_b[HSU_CALIB_MAX_FREE][4];
  long partial_evals; /* evaluations of the explicit derivatives (cache misses) */
  /* the chamber pressures (pressure form pc_y) of the last state (rod position pc_z, state
   * pc_ym) whose RHS succeeded. The inversion p = G^-1(ln(m/V)) of entrained air is the
   * largest single cost of the calibration (oil_g_inverse with its exp/log: about 40 % of
   * bench_core_calib's profile), and CVODES asks for one state's pressures several times:
   * the staggered corrector evaluates the RHS at the converged state, then the sensitivity
   * RHS and the next step's error weights come at that same state, and the Jacobian at the
   * predicted state after its RHS. Reused, the pressures are the same numbers, so the results
   * are the same to the last bit. */
  int pc_ok;
  double pc_z, pc_ym[4], pc_y[4];
  void *mem;        /* the session's CVODE memory (the error weights ask it for the time) */
  int why;          /* last domain verdict of a RHS call (enum hsu_domain) */
};

/* The pressures of the state ym at rod position z when they are those of the last RHS, else
 * NULL. */
static const double *cached_pressures(const struct sens_run *r, double z, const double *ym)
{
  return r->pc_ok && z == r->pc_z && !memcmp(ym, r->pc_ym, sizeof r->pc_ym) ? r->pc_y : NULL;
}

static int cv_rhs(sunrealtype t, N_Vector y, N_Vector yd, void *ud)
{
  struct sens_run *r = ud;
  const double *ym = N_VGetArrayPointer(y);
  double z, zd;
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
  const double *pc = cached_pressures(r, z, ym);
  if (pc) { /* the same arithmetic after the inversion (hsu_model_eval_mass_at) */
    if (hsu_model_eval_mass_at(r->p, z, zd, ym, pc, N_VGetArrayPointer(yd), NULL)) {
      r->why = HSU_DOM_NONFINITE;
      return 1;
    }
    return 0;
  }
  int why;
  r->pc_ok = 0;
  if (hsu_model_eval_mass(r->p, z, zd, ym, N_VGetArrayPointer(yd), NULL, r->pc_y, &why)) {
    r->why = why;
    return 1;
  }
  r->pc_ok = 1;
  r->pc_z = z;
  memcpy(r->pc_ym, ym, sizeof r->pc_ym);
  return 0;
}

static int cv_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void *ud, N_Vector t1,
                  N_Vector t2, N_Vector t3)
{
  struct sens_run *r = ud;
  const double *ym = N_VGetArrayPointer(y);
  double z, zd, J[4][4];
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
  const double *pc = cached_pressures(r, z, ym);
  if (pc ? hsu_unit_jac_mass_at(r->p, z, zd, ym, pc, J, NULL)
         : hsu_unit_jac_mass(r->p, z, zd, ym, J, NULL, NULL, NULL, NULL, NULL))
    return 1;
  for (int i = 0; i < 4; i++)
    for (int j = 0; j < 4; j++)
      SM_ELEMENT_D(Jm, i, j) = J[i][j]; /* the session refuses non-finite entries */
  return 0;
}

/* The partial derivatives at the state ym (time t, rod motion z, zd, zdd): the analytic
 * Jacobian J = df/dym and dF/dym, and for every parameter j the explicit derivatives at fixed
 * ym, b_j = df/dp_j and dFp_j = dF/dp_j (either output may be NULL). With y = (x, v, p1, p2)
 * the pressures of ym, f(ym; p) = fhat(y(ym; p); p), and M(y; p) = hsu_unit_to_mass the
 * inverse map (the masses that hold the pressures y),
 *
 *   df/dp_j|ym = dfhat/dp_j|y - J dM/dp_j|y          (and alike for F)
 *
 * Both terms on the right are central differences of smooth algebraic functions in p_j on
 * p_j's own scale: fhat at fixed pressures (hsu_model_eval_mass_at) and the masses that hold
 * the pressures (a chamber volume enters fhat only through them). Differencing f at fixed ym
 * instead moves the recovered pressures by beta*h/V: 6e-6 of a chamber volume shifts p2 by
 * 7.8 kPa, the orifice's transition pressure pt is 10 kPa, and the secant of the regularised
 * orifice law over +-0.8 pt is not its slope. That made the chamber-volume sensitivities 15-24
 * times off (their explicit part cancels J s_j to 1e-3), and areas, which move the volumes
 * with z and x, alike; tests/test_core_calib_sens.c (c) now covers every parameter.
 * Returns 0, or 1 outside the domain or where a perturbed parameter is refused. */
static int partials(struct sens_run *r, double z, double zd, double zdd, const double *ym,
                    const double *ypre, double J[4][4], double dFdy[4], double (*b)[4],
                    double *dFp)
{
  double y[4];
  r->partial_evals++;
  if (ypre) /* the pressures of ym, already recovered by the caller */
    memcpy(y, ypre, sizeof y);
  else if (hsu_unit_from_mass(r->p, z, ym, y))
    return 1;
  if (hsu_unit_jac_mass_at(r->p, z, zd, ym, y, J, dFdy))
    return 1;
  for (size_t j = 0; j < r->np; j++) {
    double v = *r->ref[j], h = r->h[j], fp[4], fm[4], Fp, Fm, mp[4], mm[4];
    *r->ref[j] = v + h;
    hsu_unit_to_mass(&r->pw, z, y, mp);
    int bad = hsu_model_eval_mass_at(&r->pw, z, zd, ym, y, fp, &Fp);
    Fp += r->pw.piston_mass * zdd;
    *r->ref[j] = v - h;
    hsu_unit_to_mass(&r->pw, z, y, mm);
    bad |= hsu_model_eval_mass_at(&r->pw, z, zd, ym, y, fm, &Fm);
    Fm += r->pw.piston_mass * zdd;
    *r->ref[j] = v;
    if (bad)
      return 1;
    double dm[4];
    for (int k = 0; k < 4; k++)
      dm[k] = (mp[k] - mm[k]) / (2.0 * h);
    if (b)
      for (int i = 0; i < 4; i++) {
        double acc = (fp[i] - fm[i]) / (2.0 * h);
        for (int k = 0; k < 4; k++)
          acc -= J[i][k] * dm[k];
        b[j][i] = acc;
      }
    if (dFp) {
      double acc = (Fp - Fm) / (2.0 * h);
      for (int k = 0; k < 4; k++)
        acc -= dFdy[k] * dm[k];
      dFp[j] = acc;
    }
  }
  return 0;
}

/* CVSensRhsFn: ds_j/dt = J s_j + df/dp_j for every j. */
static int cv_sens_rhs(int ns, sunrealtype t, N_Vector y, N_Vector ydot, N_Vector *yS,
                       N_Vector *ySdot, void *ud, N_Vector tmp1, N_Vector tmp2)
{
  struct sens_run *r = sim_cv_ud(ud); /* CVODES passes the session's user data */
  const double *ym = N_VGetArrayPointer(y);
  (void)ydot;
  (void)tmp1;
  (void)tmp2;
  if (!(r->cache_ok && t == r->cache_t && !memcmp(ym, r->cache_y, sizeof r->cache_y))) {
    double z, zd, dFdy[4];
    hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
    r->cache_ok = 0;
    if (partials(r, z, zd, 0.0, ym, cached_pressures(r, z, ym), r->cache_J, dFdy, r->cache_b,
                 NULL))
      return 1;
    r->cache_ok = 1;
    r->cache_t = t;
    memcpy(r->cache_y, ym, sizeof r->cache_y);
  }
  for (int j = 0; j < ns; j++) {
    const double *s = N_VGetArrayPointer(yS[j]);
    double *sd = N_VGetArrayPointer(ySdot[j]);
    for (int i = 0; i < 4; i++) {
      double acc = r->cache_b[j][i];
      for (int k = 0; k < 4; k++)
        acc += r->cache_J[i][k] * s[k];
      if (!isfinite(acc))
        return 1;
      sd[i] = acc;
    }
  }
  return 0;
}

static int cv_root(sunrealtype t, N_Vector y, sunrealtype *g, void *ud)
{
  struct sens_run *r = ud;
  double z, zd, vol[3];
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
  hsu_unit_volumes(r->p, z, N_VGetArrayPointer(y), vol);
  g[0] = vol[0] - HSU_VOL_EPS * r->p->upper_chamber_volume;
  g[1] = vol[1] - HSU_VOL_EPS * r->p->lower_chamber_volume;
  g[2] = vol[2] - HSU_VOL_EPS * r->p->gas_volume;
  return 0;
}

/* The error weights of hsu_run.c (hsu_mass_weights) at the time CVODES is at. */
static int cv_ewt(N_Vector y, N_Vector ewt, void *ud)
{
  struct sens_run *r = ud;
  double z, zd, t = 0.0;
  if (CVodeGetCurrentTime(r->mem, &t) != CV_SUCCESS)
    return -1;
  hsu_motion_eval(&r->mo, t, &z, &zd, NULL);
  const double *ym = N_VGetArrayPointer(y);
  hsu_mass_weights(r->p, z, ym, cached_pressures(r, z, ym), r->rtol, r->atol,
                   N_VGetArrayPointer(ewt));
  return 0;
}

/* The initial mass-form state at z0 for the parameters *q. */
static void initial_mass(const struct hsu_params *q, double z0, double ym[4])
{
  double y0[HSU_MAX_NSTATE]; /* hsu_unit_initial_state writes hsu_unit_nstate(q) */
  hsu_unit_initial_state(q, z0, y0);
  hsu_unit_to_mass(q, z0, y0, ym);
}

/* Rod force with the piston's inertia, and (dFdy not NULL) its partial derivatives dF/dym and
 * dF/dp_j at the fixed state (partials). Returns 0, or 1 outside the domain. */
static int force_and_partials(struct sens_run *r, double z, double zd, double zdd,
                              const double *ym, double *F, double dFdy[4], double *dFdp)
{
  double yd[4], f0, J[4][4], ypr[4];
  if (hsu_model_eval_mass(r->p, z, zd, ym, yd, &f0, ypr, NULL))
    return 1;
  *F = f0 + r->p->piston_mass * zdd;
  if (!dFdy)
    return 0;
  return partials(r, z, zd, zdd, ym, ypr, J, dFdy, NULL, dFdp);
}

/* The free parameters' fields in r->pw and their difference steps (SENS_DP_REL of pbar_j or
 * of |p_j|). Returns 0 or -1 (err). */
static int sens_steps(struct sens_run *r, const int *param, const double *pbar,
                      struct sim_err *err)
{
  for (size_t j = 0; j < r->np; j++) {
    r->ref[j] = hsu_param_ref(&r->pw, param[j]);
    if (!r->ref[j])
      return sim_err_set(err, SIM_E_INVALID, "/free", "parameter %d is not a unit parameter",
                         param[j]);
    double v = *r->ref[j];
    double scale = (pbar && pbar[j] > 0.0 && isfinite(pbar[j])) ? pbar[j] : fabs(v);
    if (!(scale > 0.0))
      return sim_err_set(err, SIM_E_INVALID, "/free",
                         "%s = 0 needs a typical magnitude for its sensitivity",
                         hsu_param_name(param[j]));
    r->h[j] = SENS_DP_REL * scale;
    /* a step that would cross zero of a parameter that is 0 < v < h: stay on its side */
    if (v > 0.0 && r->h[j] > 0.5 * v)
      r->h[j] = 0.5 * v;
  }
  return 0;
}

/* The sensitivities s_j(0) = d ym0/dp_j (central differences of the algebraic initial state),
 * their tolerances (the state's over pbar_j, file header) and CVODES's sensitivity problem on
 * the session. *yS (np vectors) is the caller's to destroy. Returns 0 or -1 (err). */
static int sens_start(struct sens_run *r, struct sim_cv *s, double z0, double rtol, int flags,
                      N_Vector **yS, struct sim_err *err)
{
  const struct hsu_params *p = r->p;
  size_t np = r->np;
  *yS = N_VCloneVectorArray((int)np, s->y);
  if (!*yS)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "sensitivity vectors: out of memory");
  double atolS[HSU_CALIB_MAX_FREE * 4];
  N_Vector aS[HSU_CALIB_MAX_FREE];
  size_t made = 0;
  for (size_t j = 0; j < np; j++) {
    double v = *r->ref[j], yp[4], ymn[4];
    *r->ref[j] = v + r->h[j];
    initial_mass(&r->pw, z0, yp);
    *r->ref[j] = v - r->h[j];
    initial_mass(&r->pw, z0, ymn);
    *r->ref[j] = v;
    double *s0 = N_VGetArrayPointer((*yS)[j]);
    for (int i = 0; i < 4; i++)
      s0[i] = (yp[i] - ymn[i]) / (2.0 * r->h[j]);
    double pb = r->h[j] / SENS_DP_REL;
    atolS[4 * j + 0] = r->atol[0] / pb;
    atolS[4 * j + 1] = r->atol[1] / pb;
    atolS[4 * j + 2] = p->lower_chamber_volume / p->bulk_modulus * r->atol[2] / pb;
    atolS[4 * j + 3] = p->upper_chamber_volume / p->bulk_modulus * r->atol[3] / pb;
    aS[j] = N_VMake_Serial(4, &atolS[4 * j], s->sctx);
    if (!aS[j])
      break;
    made++;
  }
  int flag = CV_MEM_FAIL;
  if (made == np) {
    flag = CVodeSensInit(s->mem, (int)np, CV_STAGGERED, cv_sens_rhs, *yS);
    if (flag >= 0)
      flag = CVodeSensSVtolerances(s->mem, rtol, aS);
    if (flag >= 0)
      flag = CVodeSetSensErrCon(s->mem, (flags & HSU_SENS_NO_ERRCON) ? SUNFALSE : SUNTRUE);
  }
  for (size_t j = 0; j < made; j++)
    N_VDestroy(aS[j]);
  if (made < np)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "sensitivity tolerances: out of memory");
  return sim_cv_ok(s, flag, "CVodeSensInit", err);
}

/* Integrates to the record time tout (stop time there) and fetches the sensitivities (yS,
 * NULL: none). Returns 0, or -1 (err): a volume root, a failure named by the RHS's last
 * domain verdict, cancel, deadline. */
static int sens_step(const struct sens_run *r, struct sim_cv *s, double tout, N_Vector *yS,
                     struct sim_err *err)
{
  double tcur = tout;
  if (sim_cv_ok(s, CVodeSetStopTime(s->mem, tout), "CVodeSetStopTime", err))
    return -1;
  int flag = CVode(s->mem, tout, s->y, &tcur, CV_NORMAL);
  if (flag == CV_ROOT_RETURN)
    return sim_cv_error(err, SIM_E_STROKE, tcur, 0, -1,
                        "stroke exceeded: a chamber or gas volume ran out at t = %.9g s", tcur);
  if (flag < 0 && r->why == HSU_DOM_PRESSURE)
    return sim_cv_error(err, SIM_E_PRESSURE, tcur, 0, -1,
                        "invalid pressure: a chamber pressure reached 0 near t = %.9g s", tcur);
  if (flag < 0)
    return sim_cv_error(err,
                        r->why >= HSU_DOM_UPPER && r->why <= HSU_DOM_GAS ? SIM_E_STROKE
                                                                         : SIM_E_SOLVER,
                        tcur, 0, -1, "solver failure at t = %.9g s: CVODES %d: %s", tcur, flag,
                        sim_cv_message(s));
  if (sim_cv_check(s, tcur, 1, err))
    return -1;
  return yS ? sim_cv_ok(s, CVodeGetSens(s->mem, &tcur, yS), "CVodeGetSens", err) : 0;
}

int hsu_calib_check_unit(const struct hsu_params *p, size_t np, struct sim_err *err)
{
  if (np > HSU_CALIB_MAX_FREE)
    return sim_err_set(err, SIM_E_LIMIT, "/free", "%zu free parameters; at most %d", np,
                       HSU_CALIB_MAX_FREE);
  if (hsu_params_check(p, err)) {
    sim_err_prefix(err, "/unit");
    return -1;
  }
  return 0;
}

int hsu_record_sens(const struct hsu_params *p, const struct hsu_record *rec, const int *param,
                    const double *pbar, size_t np, const struct sim_control *ctl, int flags,
                    double *force, double *dforce, struct sim_solver_stats *st,
                    struct sim_err *err)
{
  N_Vector *yS = NULL;
  struct sim_cv s;
  struct hsu_spline sp = {0};
  struct sens_run r;
  int rc = -1;
  struct sim_err lerr;
  if (!err)
    err = &lerr;
  memset(&r, 0, sizeof r);
  memset(&s, 0, sizeof s);
  if (!p || !rec || !force || (np > 0 && (!param || !dforce)))
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_record_sens: missing argument");
  if (hsu_calib_check_unit(p, np, err))
    return -1;
  /* the mass form with sensitivities is written for the 4-state (polytropic) unit */
  if (hsu_unit_nstate(p) != 4)
    return sim_err_set(err, SIM_E_INVALID, "/unit/gas_model",
                       "calibration (forward sensitivities) supports the polytropic gas model "
                       "only; the thermal gas state is not in the sensitivity driver yet");
  if (rec->n < 4 || !rec->t || !rec->z)
    return sim_err_set(err, SIM_E_INVALID, "/t", "a record needs at least 4 samples");
  r.p = p;
  r.pw = *p;
  r.np = np;
  if (sens_steps(&r, param, pbar, err))
    return -1;
  /* the tolerances exactly as hsu_run takes them (MODEL 5: atol_scale 0 follows rtol) */
  double rtol, ascale;
  if (sim_tolerances(ctl, HSU_DEFAULT_RTOL, &rtol, &ascale, err))
    return -1;
  r.rtol = rtol;
  r.atol[0] = HSU_ATOL_X * ascale;
  r.atol[1] = HSU_ATOL_V * ascale;
  r.atol[2] = r.atol[3] = HSU_ATOL_P * ascale;
  if (hsu_spline_init(&sp, rec->t, rec->z, rec->n, err)) {
    sim_err_prefix(err, "/z");
    goto cleanup;
  }
  r.mo.type = HSU_EXC_SAMPLES;
  r.mo.sp = &sp;
  double t0 = rec->t[0], z0, zd0, zdd0, ym0[4], vol0[3], y0p[HSU_MAX_NSTATE];
  hsu_motion_eval(&r.mo, t0, &z0, &zd0, &zdd0);
  hsu_unit_initial_state(p, z0, y0p);
  hsu_unit_volumes(p, z0, y0p, vol0);
  if (!(vol0[0] > 0.0 && vol0[1] > 0.0 && vol0[2] > 0.0)) {
    sim_err_set(err, SIM_E_INVALID, "/unit", "a chamber or gas volume is <= 0 at z0 = %g m", z0);
    goto cleanup;
  }
  hsu_unit_to_mass(p, z0, y0p, ym0);
  /* as hsu_run: the three volume roots, and BDF order <= 2 for the lightly damped floating
   * piston, except with sensitivities under error control: there the steps resolve the
   * sensitivities' ringing (file header), where orders up to 5 are stable and take 7.6 times
   * fewer steps for the same error (measured on test (c)'s record, 16 parameters: 366766 steps
   * at order <= 2, 48020 at <= 5, every parameter's error as large or smaller) */
  int errcon = np > 0 && !(flags & HSU_SENS_NO_ERRCON);
  struct sim_cv_setup o = {.neq = 4, .lmm = CV_BDF, .max_order = errcon ? 5 : 2,
                           .max_steps = HSU_MAX_STEPS_PER_OUTPUT, .t0 = t0, .y0 = ym0,
                           .rhs = cv_rhs, .jac = cv_jac, .ewt = cv_ewt, .nroots = 3,
                           .root = cv_root, .ud = &r};
  if (sim_cv_open(&s, &o, ctl, err))
    goto cleanup;
  r.mem = s.mem;
  if (np > 0 && sens_start(&r, &s, z0, rtol, flags, &yS, err))
    goto cleanup;
  for (size_t k = 0; k < rec->n; k++) {
    if (k > 0 && sens_step(&r, &s, rec->t[k], yS, err))
      goto cleanup;
    double zk, zdk, zddk, F, dFdy[4], dFdp[HSU_CALIB_MAX_FREE];
    hsu_motion_eval(&r.mo, rec->t[k], &zk, &zdk, &zddk);
    const double *ym = N_VGetArrayPointer(s.y);
    if (force_and_partials(&r, zk, zdk, zddk, ym, &F, np ? dFdy : NULL, dFdp)) {
      sim_cv_error(err, SIM_E_SOLVER, rec->t[k], 0, -1,
                   "the state left the model's domain at t = %.9g s", rec->t[k]);
      goto cleanup;
    }
    force[k] = F;
    for (size_t j = 0; j < np; j++) {
      const double *sj = N_VGetArrayPointer(yS[j]);
      double d = dFdp[j];
      for (int i = 0; i < 4; i++)
        d += dFdy[i] * sj[i];
      dforce[j * rec->n + k] = d;
    }
  }
  if (st) {
    memset(st, 0, sizeof *st);
    if (sim_cv_ok(&s, sim_cv_stats(&s, st), "CVODE's counters", err))
      goto cleanup;
  }
  rc = 0;
cleanup:
  if (yS)
    N_VDestroyVectorArray(yS, (int)np); /* CVODES keeps copies of its own */
  sim_cv_close(&s); /* also frees the sensitivity memory */
  hsu_spline_free(&sp);
  return rc;
}
