/*
 * test_core_ride_hsu.c - the nonlinear station types of the ride core:
 *  - static equilibrium: on a flat road every state of the torsion_bar, hsu_polynomial and
 *    full hsu vehicle (automatic charge) stays at its static value (|dev| < 1e-9);
 *  - hsu_polynomial with P(z) = a1 z and motion ratio r is the torsion-bar vehicle with
 *    k = r^2 a1 (a second code path, same answer);
 *  - the full hsu vehicle at a small road amplitude (orifice in its linear range) against
 *    the exact steady state of its linearisation (i w I - J) X = B u, J the analytic
 *    Jacobian, solved in the frequency domain;
 *  - hsu modes: the quasi-static stiffness's undamped body modes against the natural
 *    frequencies |lambda| of the full linearisation's body modes;
 *  - stroke_exceeded on a bump too high for the unit, with station, chamber and time.
 */
#include <complex.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sundials/sundials_context.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "ride_impl.h"

#include "check.h"
#include "test_core_ride_road_util.h"
#include "test_core_ride_util.h"

struct still {
  const struct ride_model *m;
  double y0[128];
  double worst_mech, worst_unit_xv, worst_p, worst_acc;
};

static int still_cb(void *ud, size_t k, double t, const double *y, const double *yd,
                    const struct ride_rhs_out *o)
{
  struct still *s = ud;
  const int nd = s->m->ndof;
  for (int j = 0; j < 2 * nd; j++)
    s->worst_mech = fmax(s->worst_mech, fabs(y[j] - s->y0[j]));
  for (int j = nd; j < 2 * nd; j++)
    s->worst_acc = fmax(s->worst_acc, fabs(yd[j]));
  for (int i = 0; i < (s->m->type == RIDE_SUSP_HSU ? s->m->n : 0); i++) {
    const double *u = y + 2 * nd + 4 * i, *u0 = s->y0 + 2 * nd + 4 * i;
    s->worst_unit_xv = fmax(s->worst_unit_xv, fmax(fabs(u[0] - u0[0]), fabs(u[1] - u0[1])));
    s->worst_p = fmax(s->worst_p, fmax(fabs(u[2] - u0[2]), fabs(u[3] - u0[3])) / u0[2]);
  }
  return 0;
}

static void test_flat(void)
{
  struct ride_vehicle v[4];
  ride_vehicle_bmp1(&v[0]);
  ride_vehicle_bmp1(&v[1]);
  v[1].suspension.type = RIDE_SUSP_HSU_POLYNOMIAL;
  v[1].suspension.n_coefficients = 5; /* a fitted-looking quartic in rod coordinates */
  double a[5] = {3.0e4, 2.0e5, 1.5e6, -4.0e6, 9.0e7};
  memcpy(v[1].suspension.coefficients, a, sizeof a);
  v[1].suspension.n_damping = 1;
  v[1].suspension.damping[0] = 4000.0;
  ride_vehicle_bmp1(&v[2]);
  ride_suspension_bmp1_hsu(&v[2].suspension);
  ride_vehicle_bmp1(&v[3]);
  ride_suspension_bmp1_hsu(&v[3].suspension);
  v[3].suspension.unit.entrained_air = 0.005;
  v[3].suspension.unit.ambient_pressure = 101325.0;
  static const char *names[4] = {"torsion_bar", "hsu_polynomial", "hsu (auto charge)",
                                 "hsu, air, p_amb"};
  struct ride_road flat;
  ride_road_defaults(&flat, RIDE_ROAD_FLAT);
  flat.speed = 10.0;
  for (int c = 0; c < 4; c++) {
    struct ride_road_eval *re;
    struct sim_err err;
    struct ride_model m;
    CHECK(ride_road_eval_new(&flat, &re, &err) == 0, "flat road");
    CHECK(ride_model_init(&m, &v[c], re, &err) == 0, "%s: %s", names[c], err.text);
    struct still s = {.m = &m};
    ride_model_initial(&m, s.y0);
    struct sim_solver_stats st;
    CHECK(ride_integrate(&m, 1000.0, 5001, 0, 0.0, NULL, still_cb, &s, &st, &err) == 0, "%s run: %s",
          names[c], err.text);
    printf("flat road, %-18s: max |mech dev| %.2e, |unit x,v dev| %.2e, |p dev|/p %.2e, "
           "max |acc| %.2e (%ld steps)\n", names[c], s.worst_mech, s.worst_unit_xv, s.worst_p,
           s.worst_acc, st.steps);
    CHECK(s.worst_mech < 1e-9 && s.worst_unit_xv < 1e-9 && s.worst_p < 1e-9 && s.worst_acc < 1e-9,
          "%s not motionless", names[c]);
    ride_road_eval_free(re);
    /* the same through ride_run: summary all zero to 1e-9 */
    struct ride_run_options o = {.duration = 2.0, .output_rate = 1000.0};
    struct ride_result res;
    CHECK(ride_run(&v[c], &flat, &o, NULL, &res, &err) == 0, "%s ride_run: %s", names[c], err.text);
    CHECK(res.summary.body_displacement_peak < 1e-9 && res.summary.seat_acceleration_peak < 1e-9 &&
              res.summary.pitch_angle_peak < 1e-9 && res.summary.liftoff_count == 0,
          "%s summary not zero", names[c]);
    for (int i = 0; i < 6; i++) {
      double tr = v[c].wheel_mass * v[c].gravity + res.stations[i].static_load;
      CHECK(fabs(res.stations[i].track_force_min - tr) < 1e-6 * tr, "%s station %d track force %g vs %g",
            names[c], i + 1, res.stations[i].track_force_min, tr);
    }
    ride_result_free(&res);
  }
}

static void test_polynomial_equals_torsion_bar(void)
{
  struct ride_vehicle tb, pl;
  ride_vehicle_bmp1(&tb);
  ride_vehicle_bmp1(&pl);
  double r = 1.5, a1 = 1e5 / (r * r);
  pl.suspension.type = RIDE_SUSP_HSU_POLYNOMIAL;
  pl.suspension.n_coefficients = 2;
  pl.suspension.coefficients[0] = 5e4; /* P(0) drops out of dF */
  pl.suspension.coefficients[1] = a1;
  pl.suspension.n_motion_ratio = 1;
  pl.suspension.motion_ratio[0] = r;
  /* damping as bmp1-torsion-bar: stations 1 and 6 */
  struct ride_road road = t_bump_road(0.08, 1.5, 1.0, 8.0);
  struct ride_run_options o = {.duration = 4.0, .output_rate = 1000.0};
  struct ride_result A, B;
  struct sim_err err;
  CHECK(ride_run(&tb, &road, &o, NULL, &A, &err) == 0, "tb: %s", err.text);
  CHECK(ride_run(&pl, &road, &o, NULL, &B, &err) == 0, "poly: %s", err.text);
  double d1 = fabs(A.summary.seat_acceleration_rms - B.summary.seat_acceleration_rms) /
              A.summary.seat_acceleration_rms;
  double d2 = fabs(A.summary.pitch_angle_peak - B.summary.pitch_angle_peak) / A.summary.pitch_angle_peak;
  printf("hsu_polynomial (r = 1.5, a1 = k/r^2) vs torsion_bar on a bump: seat rms rel diff %.2e, "
         "pitch peak %.2e\n", d1, d2);
  CHECK(d1 < 1e-6 && d2 < 1e-6, "polynomial and torsion bar differ: %g %g", d1, d2);
  ride_result_free(&A);
  ride_result_free(&B);
}

/* Exact steady state of the linearised vehicle (all states) under zr_i = A e^{i w t}
 * (in phase): (i w I - J) X = B, B = (kw + i w cw)/mw on the wheel acceleration rows. */
static double complex linearised_bounce(const struct ride_model *m, double f)
{
  int n = m->neq, nd = m->ndof;
  double *J = calloc((size_t)n * n, sizeof *J), y0[128];
  lapack_complex_double *Z = malloc((size_t)n * n * sizeof *Z), X[128];
  lapack_int ipiv[128];
  ride_model_initial(m, y0);
  ride_model_jac(m, 0.0, y0, J, n); /* column-major */
  double w = 2 * M_PI * f;
  for (int c = 0; c < n; c++)
    for (int r = 0; r < n; r++)
      Z[(size_t)c * n + r] = (r == c ? I * w : 0.0) - J[(size_t)c * n + r];
  for (int r = 0; r < n; r++)
    X[r] = 0.0;
  for (int i = 0; i < m->n; i++)
    X[nd + 2 + i] = (m->kw + I * w * m->cw) / m->mw;
  LAPACKE_zgesv(LAPACK_COL_MAJOR, n, 1, Z, n, ipiv, X, n);
  double complex zb = X[0];
  free(J);
  free(Z);
  return zb;
}

static void test_hsu_linearised_response(void)
{
  struct ride_vehicle v;
  struct ride_model m;
  t_hsu_model(&v, &m, 0, "hsu model");
  struct sim_err err;
  struct ride_fr_options o;
  ride_fr_defaults(&o);
  o.in_phase = 1;
  /* 0.1 mm: rod speeds give pressure drops of a few hundred Pa, well inside the orifice's
   * linear range |dp| << pt = 1e4 Pa, so the linearisation is the small-signal model */
  o.amplitude = 1e-4;
  o.settle_time = 40.0; /* bounce mode time constant ~3 s; 40 s leaves e^-13 */
  static const double fs[3] = {1.0, 2.5, 8.0};
  for (int j = 0; j < 3; j++) {
    struct ride_fr_point p;
    CHECK(ride_frequency_response_point(&v, &o, fs[j], NULL, &p, &err) == 0, "hsu fr: %s", err.text);
    double complex X = linearised_bounce(&m, fs[j]);
    double rel = fabs(p.body_bounce - cabs(X)) / cabs(X);
    printf("hsu vehicle, 0.1 mm in phase at %4.1f Hz: bounce %.6f m/m, linearised exact %.6f "
           "(rel %.2e), %ld steps\n", fs[j], p.body_bounce, cabs(X), rel, p.solver.steps);
    CHECK(rel < 0.01, "hsu time domain vs linearisation at %g Hz: %g", fs[j], rel);
  }
}

static void test_hsu_modes(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  ride_suspension_bmp1_hsu(&v.suspension);
  struct ride_modes md;
  struct sim_err err;
  CHECK(ride_modes(&v, &md, &err) == 0, "hsu modes: %s", err.text);
  printf("bmp1 on hsu units: modes (Hz, damped Hz, zeta, MAC)\n");
  for (int j = 0; j < md.n_dof; j++)
    printf("  %9.5f %9.5f %7.4f %.4f\n", md.modes[j].frequency, md.modes[j].damped_frequency,
           md.modes[j].damping_ratio, md.modes[j].mac);
  /* the two body modes: the full linearisation's natural frequency |lambda| (orifice at zero
   * flow nearly locks p1 = p2, i.e. the quasi-static unit) within 2 % of the undamped ones */
  for (int j = 0; j < 2; j++) {
    const struct ride_mode *o = &md.modes[j];
    double wn = o->damped_frequency / sqrt(1 - o->damping_ratio * o->damping_ratio);
    CHECK(fabs(wn - o->frequency) < 0.02 * o->frequency && o->mac > 0.9,
          "body mode %d: |lambda|/2pi %g vs quasi-static %g (MAC %g)", j, wn, o->frequency, o->mac);
  }
  /* the wheel-hop modes pair with the 10 Hz damped wheel modes, not with the units' 800 Hz
   * floating-piston modes whose displacement pattern is alike */
  for (int j = 2; j < md.n_dof; j++)
    CHECK(fabs(md.modes[j].damped_frequency - md.modes[j].frequency) < 0.1 * md.modes[j].frequency,
          "wheel mode %d paired with %g Hz", j, md.modes[j].damped_frequency);
  /* quasi-static stiffness of MODEL 3 written out for station 1 */
  double W[RIDE_MAX_STATIONS], P0[RIDE_MAX_STATIONS];
  ride_static_loads(&v, W, P0, &err);
  const struct hsu_params *p = &v.suspension.unit;
  double kg = p->polytropic_index * P0[0] * p->floating_piston_area / p->gas_volume;
  double k1 = p->rod_area * kg * p->rod_area /
              (p->floating_piston_area + kg * (p->lower_chamber_volume + p->upper_chamber_volume) / p->bulk_modulus);
  /* K[zw_1][zw_1] = k_1 + kw */
  int nd = md.n_dof;
  CHECK(fabs(md.K[2 * nd + 2] - (k1 + v.wheel_stiffness)) < 1e-9 * k1, "quasi-static k_1 %g vs %g",
        md.K[2 * nd + 2] - v.wheel_stiffness, k1);
  printf("quasi-static station stiffness k_1 = %.1f N/m (P0_1 = %.4g MPa)\n", k1, P0[0] / 1e6);
}

static void test_stroke(void)
{
  /* (a) a small upper chamber and a 0.3 m bump: the rod runs the upper chamber empty;
   * (b) the preset unit and a 1 m bump at 20 m/s: the rebound empties the lower chamber */
  static const double V2[2] = {1e-4, 6e-4}, h[2] = {0.3, 1.0}, vel[2] = {10.0, 20.0};
  static const char *chamber[2] = {"upper", "lower"};
  for (int c = 0; c < 2; c++) {
    struct ride_vehicle v;
    ride_vehicle_bmp1(&v);
    ride_suspension_bmp1_hsu(&v.suspension);
    v.suspension.unit.upper_chamber_volume = V2[c];
    struct ride_road road = t_bump_road(h[c], 1.0, 1.0, vel[c]);
    struct ride_run_options o = {.duration = 2.0, .output_rate = 1000.0};
    struct ride_result res;
    struct sim_err err;
    int rc = ride_run(&v, &road, &o, NULL, &res, &err);
    printf("%.1f m bump at %.0f m/s, V2 %.0e: rc %d, %s (station %d, chamber '%s', t = %.4f s)\n",
           h[c], vel[c], V2[c], rc, err.text, err.station, err.chamber, err.time);
    /* the bump reaches station 1 at t = x0/v: the stroke ends after it */
    CHECK(rc == -1 && err.code == SIM_E_STROKE && err.station == 1 &&
              !strcmp(err.chamber, chamber[c]) && err.time > road.x0 / road.speed,
          "stroke_exceeded (%s) expected at station 1", chamber[c]);
    if (rc == 0)
      ride_result_free(&res);
  }
}

/* the block (Schur complement) solver against LAPACK's dense LU on a Newton matrix
 * I - gamma J at a perturbed (non-static) state */
static void test_block_solver(void)
{
  struct ride_vehicle v;
  struct ride_model m;
  t_hsu_model(&v, &m, 0, "model");
  int n = m.neq;
  double y[128];
  uint64_t st = 42;
  t_perturbed_state(&m, &st, y);
  for (int i = 0; i < m.n; i++)
    y[ride_unit_offset(&m, i) + 3] += 2e5; /* flow through the orifice */
  double *J = calloc((size_t)n * n, sizeof *J), scale;
  ride_model_jac(&m, 0.0, y, J, n);
  int setup_ok;
  double worst = t_block_vs_dgesv(&m, J, 1e-3, &st, &scale, &setup_ok);
  CHECK(setup_ok, "block setup");
  printf("block solver vs dgesv on I - gamma J (n = %d): max |diff| %.2e of %.2e\n", n, worst, scale);
  CHECK(worst < 1e-10 * scale, "block solver differs from dgesv: %g", worst);
  free(J);
}

/* The Newton matrix's pattern operations (ride_block_matrix): CVODE's linear setup, a saved
 * Jacobian copied into a matrix holding stale values and scaled to I - gamma J, gives on every
 * nonzero of the dense result exactly (bit for bit) what SUNDIALS' dense operations give, so
 * the pattern covers every Jacobian nonzero; and the block solver's solutions from the two are
 * bit-equal. For the polytropic (4 unit states) and the thermal-gas (5) stations. */
static void test_block_matrix(void)
{
  for (int thermal = 0; thermal < 2; thermal++) {
    struct ride_vehicle v;
    struct ride_model m;
    t_hsu_model(&v, &m, thermal, "model");
    int n = m.neq;
    double y[128], x1[128], x2[128];
    uint64_t st = 7;
    t_perturbed_state(&m, &st, y);
    SUNContext ctx = NULL;
    CHECK(SUNContext_Create(NULL, &ctx) == 0, "context");
    SUNMatrix A = SUNDenseMatrix(n, n, ctx), R = SUNDenseMatrix(n, n, ctx);
    CHECK(A && R && ride_block_matrix(A, &m) == 0, "pattern matrix");
    SUNMatrix As = SUNMatClone(A), Rs = SUNMatClone(R); /* CVODE's saved Jacobians */
    CHECK(As && Rs, "clones");
    SUNMatZero(A);
    SUNMatZero(R);
    ride_model_jac(&m, 0.0, y, SUNDenseMatrix_Data(A), n);
    ride_model_jac(&m, 0.0, y, SUNDenseMatrix_Data(R), n);
    CHECK(SUNMatCopy(A, As) == 0 && SUNMatCopy(R, Rs) == 0, "save");
    double *a = SUNDenseMatrix_Data(A), *r = SUNDenseMatrix_Data(R);
    for (int k = 0; k < n * n; k++)
      a[k] = r[k] = 7.0; /* the previous Newton matrix */
    double gamma = 1.3e-4;
    CHECK(SUNMatCopy(As, A) == 0 && SUNMatScaleAddI(-gamma, A) == 0, "pattern I - gamma J");
    CHECK(SUNMatCopy(Rs, R) == 0 && SUNMatScaleAddI(-gamma, R) == 0, "dense I - gamma J");
    int nnz = 0, differ = 0;
    for (int k = 0; k < n * n; k++)
      if (r[k] != 0.0) {
        nnz++;
        differ += memcmp(&a[k], &r[k], sizeof a[k]) != 0;
      }
    printf("pattern I - gamma J (n = %d): %d nonzeros, %d differ from the dense operations\n", n,
           nnz, differ);
    CHECK(differ == 0, "%d nonzeros of I - gamma J differ (or lie outside the pattern)", differ);
    for (int k = 0; k < n; k++)
      x1[k] = x2[k] = t_centred(&st);
    struct ride_block_ls *L = ride_block_ls_new(&m);
    CHECK(L && ride_block_ls_setup(L, a) == 0, "block setup (pattern)");
    ride_block_ls_solve(L, a, x1);
    CHECK(ride_block_ls_setup(L, r) == 0, "block setup (dense)");
    ride_block_ls_solve(L, r, x2);
    CHECK(memcmp(x1, x2, sizeof(double) * (size_t)n) == 0, "block solutions differ");
    ride_block_ls_free(L);
    SUNMatDestroy(As);
    SUNMatDestroy(Rs);
    SUNMatDestroy(A);
    SUNMatDestroy(R);
    SUNContext_Free(&ctx);
  }
}

int main(void)
{
  test_block_solver();
  test_block_matrix();
  test_flat();
  test_polynomial_equals_torsion_bar();
  test_hsu_modes();
  test_stroke();
  test_hsu_linearised_response();
  return check_summary("test_core_ride_hsu");
}
