/*
 * test_core_ride.c - the ride core's building blocks against independent references:
 * splitmix64 published outputs, ISO 2631-1's Wk table, the absorbed-power transfer function,
 * the ISO 8608 variance sum, force/moment balance of the static loads, closed-form modes of a
 * decoupled vehicle, the characteristic determinant of the damped modes, a sine road's steady
 * state against the exact frequency-domain solution, and bad input naming its field.
 */
#include <complex.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ride.h"

#include "check.h"
#include "test_core_ride_road_util.h"

static double rel(double a, double b) { return fabs(a - b) / fabs(b); }

static void test_splitmix(void)
{
  /* Reference outputs of Vigna's splitmix64.c for seed 0 */
  uint64_t s = 0;
  uint64_t a = ride_splitmix64(&s), b = ride_splitmix64(&s), c = ride_splitmix64(&s);
  CHECK(a == 0xE220A8397B1DCDAFULL, "splitmix64 seed 0 first output %016llx", (unsigned long long)a);
  CHECK(b == 0x6E789E6AA1B965F4ULL, "splitmix64 seed 0 second output %016llx", (unsigned long long)b);
  CHECK(c == 0x06C45D188009454FULL, "splitmix64 seed 0 third output %016llx", (unsigned long long)c);
}

static void test_filters(void)
{
  /* ISO 2631-1 Table 3 (Wk): frequency, weighting factor */
  static const double tab[][2] = {{1.0, 0.482}, {4.0, 0.967}, {6.3, 1.054}, {12.5, 0.902}};
  struct ride_filter f;
  struct sim_err e;
  CHECK(ride_filter_design(RIDE_WEIGHT_WK, 1000.0, &f, &e) == 0, "Wk design: %s", e.text);
  for (size_t j = 0; j < sizeof tab / sizeof *tab; j++) {
    double d = ride_filter_magnitude(&f, tab[j][0], 1000.0);
    double c = ride_weighting_magnitude(RIDE_WEIGHT_WK, tab[j][0]);
    printf("Wk %5.2f Hz: table %.3f, continuous %.4f, discrete (1 kHz) %.4f\n", tab[j][0],
           tab[j][1], c, d);
    CHECK(rel(d, tab[j][1]) < 0.01, "Wk discrete at %g Hz: %g vs %g", tab[j][0], d, tab[j][1]);
    CHECK(rel(c, tab[j][1]) < 0.01, "Wk continuous at %g Hz: %g vs %g", tab[j][0], c, tab[j][1]);
  }
  /* the cascade's time-domain step against its own magnitude: a 5 Hz sine in steady state */
  {
    double fs = 1000.0, fr = 5.0, peak = 0.0;
    ride_filter_reset(&f);
    for (int k = 0; k < 20000; k++) {
      double y = ride_filter_step(&f, sin(2 * M_PI * fr * k / fs));
      if (k >= 15000 && fabs(y) > peak)
        peak = fabs(y);
    }
    double mag = ride_filter_magnitude(&f, fr, fs);
    CHECK(rel(peak, mag) < 2e-3, "Wk time-domain peak %g vs magnitude %g", peak, mag);
  }
  /* We and the absorbed-power filter: discrete (bilinear, 1 kHz) against the continuous form */
  int ws[2] = {RIDE_WEIGHT_WE, RIDE_WEIGHT_ABSORBED_POWER};
  for (int w = 0; w < 2; w++) {
    CHECK(ride_filter_design(ws[w], 1000.0, &f, &e) == 0, "design %d", ws[w]);
    double worst = 0.0;
    for (double fr = 0.5; fr <= 30.0; fr *= 1.1) {
      double d = ride_filter_magnitude(&f, fr, 1000.0), c = ride_weighting_magnitude(ws[w], fr);
      if (rel(d, c) > worst)
        worst = rel(d, c);
    }
    printf("%s: worst |discrete/continuous - 1| over 0.5-30 Hz at 1 kHz = %.2e\n",
           w ? "absorbed power" : "We", worst);
    /* bilinear warping at 30 Hz is (pi*30/1000)^2/3 = 0.3 % in frequency */
    CHECK(worst < 0.01, "filter %d discrete vs continuous %g", ws[w], worst);
  }
  /* absorbed-power transfer function written out independently */
  for (double fr = 1.0; fr <= 20.0; fr += 3.0) {
    double complex s = I * 2 * M_PI * fr;
    double h = cabs(14.5 * s * (s + 44.0) / ((s + 63.0) * (s * s + 24.0 * s + 750.0)));
    CHECK(rel(ride_weighting_magnitude(RIDE_WEIGHT_ABSORBED_POWER, fr), h) < 1e-12,
          "AP transfer function at %g Hz", fr);
  }
  CHECK(ride_filter_design(RIDE_WEIGHT_WK, 100.0, &f, &e) == -1 && !strcmp(e.field, "/output_rate"),
        "low output rate refused: %s", e.field);
}

static void test_iso8608(void)
{
  struct ride_road r;
  ride_road_defaults(&r, RIDE_ROAD_ISO8608);
  r.speed = 10.0;
  CHECK(ride_iso8608_gd0('C', &r.gd0) == 0 && rel(r.gd0, 256e-6) < 1e-12, "class C gd0 %g", r.gd0);
  double g;
  CHECK(ride_iso8608_gd0('h', &g) == 0 && rel(g, 262144e-6) < 1e-12, "class H gd0 %g", g);
  CHECK(ride_iso8608_gd0('I', &g) == -1, "class I refused");
  struct ride_road_eval *e;
  struct sim_err err;
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "iso road: %s", err.text);
  /* spatial variance over 20 km (beyond the fade-in) against sum Gd(n_k) dn */
  /* 0.037 m: about 10 samples per shortest wavelength (0.35 m) and incommensurate with it */
  double sum2 = 0.0, dx = 0.037;
  long n = 0;
  for (double x = 10.0; x < 20010.0; x += dx, n++) {
    double z;
    ride_road_height(e, x, &z, NULL);
    sum2 += z * z;
  }
  double var = sum2 / (double)n;
  double dn = (r.n_max - r.n_min) / r.harmonics, ref = 0.0;
  for (int k = 1; k <= r.harmonics; k++) {
    double nk = r.n_min + (k - 0.5) * dn;
    ref += r.gd0 * pow(nk / 0.1, -2.0) * dn;
  }
  double integral = r.gd0 * 0.01 * (1.0 / r.n_min - 1.0 / r.n_max);
  printf("iso8608 C: variance %.4e m^2, sum Gd dn %.4e, integral %.4e (sum/integral - 1 = %.1f %%)\n",
         var, ref, integral, 100 * (ref / integral - 1));
  CHECK(rel(var, ref) < 0.01, "iso variance %g vs %g", var, ref);
  CHECK(fabs(ref / integral - (1 - 0.096)) < 0.005, "MODEL 2.4's 9.6 %% deficit: %g", ref / integral);
  /* the road height written out from MODEL 2.4 (direct sum of cosines), and its analytic
   * slope against central differences, inside and beyond the fade-in */
  static const double xs[3] = {2.5, 77.7, 1234.5};
  for (int p = 0; p < 3; p++) {
    double x = xs[p], S = 0.0, dS = 0.0;
    uint64_t st = r.seed;
    for (int k = 1; k <= r.harmonics; k++) {
      double nk = r.n_min + (k - 0.5) * dn;
      double phi = 2 * M_PI * (double)(ride_splitmix64(&st) >> 11) * ldexp(1.0, -53);
      double a = sqrt(2 * r.gd0 * pow(nk / 0.1, -2.0) * dn);
      S += a * cos(2 * M_PI * nk * x + phi);
      dS -= a * 2 * M_PI * nk * sin(2 * M_PI * nk * x + phi);
    }
    double w = x < r.fade_in ? 0.5 * (1 - cos(M_PI * x / r.fade_in)) : 1.0;
    double z, s, zp, zm;
    ride_road_height(e, x, &z, &s);
    CHECK(fabs(z - w * S) < 1e-13, "iso height at %g m: %.17g vs %.17g", x, z, w * S);
    if (x > r.fade_in)
      CHECK(fabs(s - dS) < 1e-12 * fabs(dS) + 1e-13, "iso slope at %g m: %g vs %g", x, s, dS);
    ride_road_height(e, x + 1e-6, &zp, NULL);
    ride_road_height(e, x - 1e-6, &zm, NULL);
    CHECK(fabs(s - (zp - zm) / 2e-6) < 1e-5 * fabs(s) + 1e-8, "iso slope vs difference at %g: %g vs %g", x,
          s, (zp - zm) / 2e-6);
  }
  {
    double z, s;
    ride_road_height(e, -1.0, &z, &s);
    CHECK(z == 0.0 && s == 0.0, "road zero before x = 0");
  }
  ride_road_eval_free(e);
}

static void test_roads(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_road r;
  struct ride_road_eval *e;
  struct sim_err err;
  /* bump under wheel 3 at the time it reaches x0 + L/2 */
  r = t_bump_road(0.1, 2.0, 1.0, 5.0);
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "bump: %s", err.text);
  double t = (2.0 - (v.station_positions[2] - v.station_positions[0])) / r.speed;
  double zr[6], dz[6];
  ride_road_inputs(e, v.station_positions, 6, t, zr, dz);
  CHECK(fabs(zr[2] - 0.1) < 1e-12 && fabs(dz[2]) < 1e-9, "bump crest %g %g", zr[2], dz[2]);
  ride_road_eval_free(e);
  /* iso8608: all wheels at once (interleaved evaluation) equal one at a time, v dz/dx */
  ride_road_defaults(&r, RIDE_ROAD_ISO8608);
  r.gd0 = 64e-6;
  r.speed = 7.0;
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "iso: %s", err.text);
  for (double tt = 0.0; tt < 3.0; tt += 0.37) {
    ride_road_inputs(e, v.station_positions, 6, tt, zr, dz);
    for (int i = 0; i < 6; i++) {
      double x = 7.0 * tt + v.station_positions[i] - v.station_positions[0], z1, s1;
      ride_road_height(e, x, &z1, &s1);
      CHECK(fabs(zr[i] - z1) <= 1e-15 && fabs(dz[i] - 7.0 * s1) <= 1e-14, "iso wheel %d at t %g", i + 1, tt);
    }
  }
  ride_road_eval_free(e);
  /* profile: linear interpolation, zero outside */
  static const double px[4] = {0.0, 1.0, 2.0, 4.0}, pz[4] = {0.0, 0.02, 0.02, 0.0};
  r = t_profile_road(px, pz, 4, 2.0);
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "profile: %s", err.text);
  double z, s;
  ride_road_height(e, 0.5, &z, &s);
  CHECK(fabs(z - 0.01) < 1e-15 && fabs(s - 0.02) < 1e-15, "profile at 0.5: %g %g", z, s);
  ride_road_height(e, 3.0, &z, &s);
  CHECK(fabs(z - 0.01) < 1e-15 && fabs(s + 0.01) < 1e-15, "profile at 3: %g %g", z, s);
  ride_road_height(e, 5.0, &z, &s);
  CHECK(z == 0.0 && s == 0.0, "profile beyond its end");
  ride_road_eval_free(e);
  /* sine_time delays tau_i = (l_1 - l_i)/v */
  ride_road_defaults(&r, RIDE_ROAD_SINE_TIME);
  r.amplitude = 0.01;
  r.frequency = 2.0;
  r.speed = 4.0;
  CHECK(ride_road_eval_new(&r, &e, &err) == 0, "sine_time: %s", err.text);
  t = 0.3;
  ride_road_inputs(e, v.station_positions, 6, t, zr, dz);
  for (int i = 0; i < 6; i++) {
    double tau = (v.station_positions[0] - v.station_positions[i]) / 4.0;
    double ref = t >= tau ? 0.01 * sin(4 * M_PI * (t - tau)) : 0.0;
    CHECK(fabs(zr[i] - ref) < 1e-15, "sine_time wheel %d: %g vs %g", i + 1, zr[i], ref);
  }
  ride_road_eval_free(e);
}

static void test_static_loads(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  double W[RIDE_MAX_STATIONS], P0[RIDE_MAX_STATIONS];
  struct sim_err err;
  for (int type = 0; type < 3; type++) {
    if (type == RIDE_SUSP_HSU)
      ride_suspension_bmp1_hsu(&v.suspension);
    if (type == RIDE_SUSP_HSU_POLYNOMIAL) {
      v.suspension.type = RIDE_SUSP_HSU_POLYNOMIAL;
      v.suspension.n_coefficients = 2;
      v.suspension.coefficients[0] = 3e4;
      v.suspension.coefficients[1] = 1e5;
      v.suspension.n_damping = 1;
      v.suspension.damping[0] = 3000.0;
    }
    CHECK(ride_static_loads(&v, W, P0, &err) == 0, "static loads type %d: %s", type, err.text);
    double sf = 0.0, sm = 0.0;
    for (int i = 0; i < 6; i++) {
      sf += W[i];
      sm += W[i] * v.station_positions[i];
    }
    CHECK(rel(sf, 6400 * 9.81) < 1e-12, "force balance type %d: %g", type, sf);
    CHECK(fabs(sm) < 1e-9 * sf, "moment balance type %d: %g", type, sm);
    printf("static loads type %d:", type);
    for (int i = 0; i < 6; i++)
      printf(" %.1f", W[i]);
    printf(" N\n");
    if (type == RIDE_SUSP_HSU) {
      struct hsu_params p;
      ride_unit_bmp1_station(&p);
      for (int i = 0; i < 6; i++) {
        /* the unit's rod force at mid-stroke with p1 = p2 = P0 + mf g/Af carries W_i */
        double pr = P0[i] + p.floating_piston_mass * p.gravity / p.floating_piston_area;
        double F = pr * p.piston_area - pr * (p.piston_area - p.rod_area) - p.ambient_pressure * p.rod_area;
        CHECK(rel(F, W[i]) < 1e-12, "hsu charge station %d: %g vs %g", i + 1, F, W[i]);
      }
      printf("automatic charge: %.4g .. %.4g MPa\n", P0[5] / 1e6, P0[0] / 1e6);
    }
  }
  /* torsion bars: the deflection W_i/k'_i of a level-loaded spring row is linear in l */
  ride_vehicle_bmp1(&v);
  v.suspension.n_stiffness = 6;
  double ks[6] = {1e5, 1.2e5, 0.9e5, 1.1e5, 1e5, 1.3e5};
  memcpy(v.suspension.stiffness, ks, sizeof ks);
  CHECK(ride_static_loads(&v, W, NULL, &err) == 0, "static loads: %s", err.text);
  double dl[6];
  for (int i = 0; i < 6; i++)
    dl[i] = W[i] * (ks[i] + 613000.0) / (ks[i] * 613000.0);
  for (int i = 1; i < 5; i++) {
    double slope1 = (dl[i] - dl[0]) / (v.station_positions[i] - v.station_positions[0]);
    double slope2 = (dl[5] - dl[0]) / (v.station_positions[5] - v.station_positions[0]);
    CHECK(fabs(slope1 - slope2) < 1e-9 * fabs(dl[0]), "rigid-body deflection line at %d", i);
  }
}

/* Eigenvalues of the 2x2 system [[a, -a], [-b, b + c]] (the decoupled body-wheel pair). */
static void two_mass(double a, double b, double c, double w2[2])
{
  double tr = a + b + c, det = a * (b + c) - a * b;
  double disc = sqrt(tr * tr / 4 - det);
  w2[0] = tr / 2 - disc;
  w2[1] = tr / 2 + disc;
}

/* Smallest pivot of the LU of lambda^2 M + lambda C + K over its largest row norm: ~0 when
 * lambda is an eigenvalue of the quadratic problem. */
static double min_pivot(const struct ride_modes *md, double complex lam)
{
  int n = md->n_dof;
  lapack_complex_double Z[RIDE_MAX_DOF * RIDE_MAX_DOF];
  lapack_int ipiv[RIDE_MAX_DOF];
  double scale = 0.0;
  for (int r = 0; r < n; r++) {
    double rn = 0.0;
    for (int c = 0; c < n; c++) {
      Z[r * n + c] = lam * lam * md->M[r * n + c] + lam * md->C[r * n + c] + md->K[r * n + c];
      rn += cabs(Z[r * n + c]);
    }
    scale = fmax(scale, rn);
  }
  LAPACKE_zgetrf(LAPACK_ROW_MAJOR, n, n, Z, n, ipiv);
  double minp = INFINITY;
  for (int r = 0; r < n; r++)
    minp = fmin(minp, cabs(Z[r * n + r]) / scale);
  return minp;
}

static void test_modes(void)
{
  struct sim_err err;
  struct ride_modes md;
  struct ride_vehicle v;
  /* decoupled vehicle: equal rates, CG at the stations' centroid */
  ride_vehicle_bmp1(&v);
  static const double l[6] = {1.8, 1.1, 0.4, -0.3, -1.2, -1.8};
  double mean = 0.0;
  for (int i = 0; i < 6; i++)
    mean += l[i] / 6.0;
  double S2 = 0.0;
  for (int i = 0; i < 6; i++) {
    v.station_positions[i] = l[i] - mean;
    S2 += v.station_positions[i] * v.station_positions[i];
  }
  v.suspension.n_damping = 1;
  v.suspension.damping[0] = 0.0;
  CHECK(ride_modes(&v, &md, &err) == 0, "modes: %s", err.text);
  double k = 1e5, kw = 613000.0, mb = 6400.0, jy = 58673.3, mw = 150.0;
  /* bounce: zb with all wheels equal (u); pitch: th with zw_i = l_i u. Both reduce to
   * [[n k/mb, -n k/mb], [-k/mw, (k + kw)/mw]] and [[k S2/Jy, -k S2/Jy], [-k/mw, (k + kw)/mw]] */
  double wb[2], wp[2];
  two_mass(6 * k / mb, k / mw, kw / mw, wb);
  two_mass(k * S2 / jy, k / mw, kw / mw, wp);
  double fb = sqrt(wb[0]) / (2 * M_PI), fp = sqrt(wp[0]) / (2 * M_PI);
  double fbh = sqrt(wb[1]) / (2 * M_PI), fph = sqrt(wp[1]) / (2 * M_PI);
  int ib = fabs(md.modes[0].shape[1]) < 1e-9 ? 0 : 1, ip = 1 - ib;
  printf("decoupled: bounce %.9f Hz (closed form %.9f), pitch %.9f Hz (closed form %.9f)\n",
         md.modes[ib].frequency, fb, md.modes[ip].frequency, fp);
  CHECK(rel(md.modes[ib].frequency, fb) < 1e-10, "bounce %g vs %g", md.modes[ib].frequency, fb);
  CHECK(rel(md.modes[ip].frequency, fp) < 1e-10, "pitch %g vs %g", md.modes[ip].frequency, fp);
  CHECK(fabs(md.modes[ib].shape[1]) < 1e-9, "bounce shape has no pitch: %g", md.modes[ib].shape[1]);
  CHECK(fabs(md.modes[ip].shape[0]) < 1e-9, "pitch shape has no bounce: %g", md.modes[ip].shape[0]);
  int found_bh = 0, found_ph = 0;
  for (int j = 0; j < md.n_dof; j++) {
    found_bh |= rel(md.modes[j].frequency, fbh) < 1e-10;
    found_ph |= rel(md.modes[j].frequency, fph) < 1e-10;
  }
  CHECK(found_bh && found_ph, "wheel-hop partners %g %g", fbh, fph);

  /* bmp1 torsion bars: four repeated wheel-hop modes at sqrt((k + kw)/mw)/(2 pi) */
  ride_vehicle_bmp1(&v);
  CHECK(ride_modes(&v, &md, &err) == 0, "bmp1 modes: %s", err.text);
  double fw = sqrt((k + kw) / mw) / (2 * M_PI);
  int nrep = 0;
  printf("bmp1-torsion-bar modes (Hz, damped Hz, zeta, repeated, MAC):\n");
  for (int j = 0; j < md.n_dof; j++) {
    printf("  %9.5f %9.5f %7.4f %d %.4f\n", md.modes[j].frequency, md.modes[j].damped_frequency,
           md.modes[j].damping_ratio, md.modes[j].repeated, md.modes[j].mac);
    if (rel(md.modes[j].frequency, fw) < 1e-9) {
      nrep++;
      CHECK(md.modes[j].repeated, "wheel-hop mode %d marked repeated", j);
    }
    /* every shape (the repeated ones rebuilt from the damped modes too) solves K phi = w^2 M phi */
    {
      int n = md.n_dof;
      double w2 = pow(2 * M_PI * md.modes[j].frequency, 2), res = 0.0, ref = 0.0;
      for (int r = 0; r < n; r++) {
        double kp = 0.0, mp = 0.0;
        for (int c = 0; c < n; c++) {
          kp += md.K[r * n + c] * md.modes[j].shape[c];
          mp += md.M[r * n + c] * md.modes[j].shape[c];
        }
        res = fmax(res, fabs(kp - w2 * mp));
        ref = fmax(ref, fabs(kp));
      }
      CHECK(res < 1e-9 * ref, "mode %d shape residual %g of %g", j, res, ref);
    }
    double big = 0.0;
    for (int r = 0; r < md.n_dof; r++)
      big = fmax(big, fabs(md.modes[j].shape[r]));
    int has_one = 0;
    for (int r = 0; r < md.n_dof; r++)
      has_one |= md.modes[j].shape[r] == 1.0;
    CHECK(big == 1.0 && has_one, "mode %d scaled with largest entry +1", j);
  }
  CHECK(nrep == 4, "four wheel-hop modes at %.4f Hz, found %d", fw, nrep);
  /* the repeated modes' shapes are a basis of their eigenspace: M-orthogonal */
  for (int j = 0; j < md.n_dof; j++)
    for (int k2 = j + 1; k2 < md.n_dof; k2++) {
      if (!md.modes[j].repeated || !md.modes[k2].repeated)
        continue;
      double mjk = 0.0, mjj = 0.0, mkk = 0.0;
      for (int r = 0; r < md.n_dof; r++) {
        double mr = md.M[r * md.n_dof + r];
        mjk += md.modes[j].shape[r] * mr * md.modes[k2].shape[r];
        mjj += md.modes[j].shape[r] * mr * md.modes[j].shape[r];
        mkk += md.modes[k2].shape[r] * mr * md.modes[k2].shape[r];
      }
      CHECK(fabs(mjk) < 1e-9 * sqrt(mjj * mkk), "repeated shapes %d, %d not M-orthogonal: %g", j, k2,
            mjk / sqrt(mjj * mkk));
    }
  CHECK(fabs(fw - 10.9728) < 5e-5, "MODEL 2.7's 10.9728 Hz: %.6f", fw);
  /* MODEL 2.3/2.7's statements about bmp1: cw = 2000 gives the undamped stations' wheel hop
   * about 10 % of critical; the body modes' start-up transient has a time constant of about
   * 1.8 s; the torsion-bar bounce is near 1.4 Hz */
  {
    double tau_max = 0.0, zeta_hop = 0.0;
    for (int j = 0; j < md.n_dof; j++) {
      const struct ride_mode *o = &md.modes[j];
      double wn = 2 * M_PI * o->damped_frequency / sqrt(1 - o->damping_ratio * o->damping_ratio);
      if (j < 2)
        tau_max = fmax(tau_max, 1.0 / (o->damping_ratio * wn));
      else if (o->damping_ratio < 0.5)
        zeta_hop = fmax(zeta_hop, o->damping_ratio);
    }
    printf("bmp1: body-mode time constant %.2f s, lightly damped wheel hop zeta %.4f\n", tau_max, zeta_hop);
    CHECK(tau_max > 1.6 && tau_max < 2.0, "time constant %g s (MODEL: about 1.8 s)", tau_max);
    CHECK(zeta_hop > 0.09 && zeta_hop < 0.11, "wheel-hop damping %g (MODEL: about 10 %%)", zeta_hop);
    CHECK(fabs(md.modes[1].frequency - 1.4) < 0.05, "bounce %g Hz (MODEL: near 1.4 Hz)",
          md.modes[1].frequency);
  }

  /* damped modes: lambda must be a root of det(lambda^2 M + lambda C + K), a second method */
  for (int j = 0; j < md.n_dof; j++) {
    const struct ride_mode *o = &md.modes[j];
    if (o->damped_frequency <= 0.0)
      continue;
    double wd = 2 * M_PI * o->damped_frequency;
    double wn = wd / sqrt(1 - o->damping_ratio * o->damping_ratio);
    double complex lam = -o->damping_ratio * wn + I * wd;
    double p0 = min_pivot(&md, lam), p1 = min_pivot(&md, lam * 1.01);
    CHECK(p0 < 1e-9 && p1 > 1e3 * p0, "damped mode %d (%.4f Hz, zeta %.4f): scaled pivot %g "
          "at lambda, %g at 1.01 lambda", j, o->damped_frequency, o->damping_ratio, p0, p1);
  }
}

/* a sine road's steady state against the exact frequency-domain response */
static void test_sine_road(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_road r = t_sine_road(0.02, 5.0, 10.0); /* 2 Hz */
  struct ride_run_options o = {.duration = 20.0, .output_rate = 1000.0, .analysis_start = 15.0};
  struct ride_result res;
  struct sim_err err;
  CHECK(ride_run(&v, &r, &o, NULL, &res, &err) == 0, "sine road run: %s", err.text);
  struct ride_fr_options fo;
  ride_fr_defaults(&fo);
  fo.speed = r.speed;
  double f = 2.0;
  struct ride_fr_point ex;
  CHECK(ride_frequency_response_exact(&v, &fo, &f, 1, &ex, &err) == 0, "exact: %s", err.text);
  /* RMS of a sine over whole periods = amplitude/sqrt(2); 5 s = 10 periods (+1 sample) */
  double zb = ex.body_bounce * r.amplitude / sqrt(2);
  double th = ex.pitch * r.amplitude / sqrt(2);
  double w = 2 * M_PI * f;
  /* seat: zb'' + x_s th'' = -w^2 (Xzb + x_s Xth), complex sum */
  double complex Xz = ex.body_bounce * cexp(I * ex.body_bounce_phase);
  double complex Xt = ex.pitch * cexp(I * ex.pitch_phase);
  double seat = w * w * cabs(Xz + v.seat_position * Xt) * r.amplitude / sqrt(2);
  double wk = seat * ride_weighting_magnitude(RIDE_WEIGHT_WK, f);
  printf("sine road 2 Hz: zb rms %.6e (exact %.6e), th rms %.6e (%.6e), seat rms %.6e (%.6e), "
         "Wk rms %.6e (%.6e)\n", res.summary.body_displacement_rms, zb, res.summary.pitch_angle_rms,
         th, res.summary.seat_acceleration_rms, seat, res.summary.seat_acceleration_wk_rms, wk);
  printf("  solver: %ld steps, %ld RHS, %ld Jacobians\n", res.solver.steps,
         res.solver.rhs_evaluations, res.solver.jacobian_evaluations);
  CHECK(rel(res.summary.body_displacement_rms, zb) < 2e-3, "zb rms");
  CHECK(rel(res.summary.pitch_angle_rms, th) < 2e-3, "th rms");
  CHECK(rel(res.summary.seat_acceleration_rms, seat) < 2e-3, "seat rms");
  CHECK(rel(res.summary.seat_acceleration_wk_rms, wk) < 5e-3, "Wk rms");
  CHECK(rel(res.summary.body_displacement_peak, zb * sqrt(2)) < 2e-3, "zb peak");
  CHECK(rel(res.summary.seat_vdv, pow(pow(wk * sqrt(2), 4) * 3.0 / 8.0 * 5.0, 0.25)) < 5e-3,
        "VDV of a sine: (3/8 A^4 T)^(1/4)");
  double ap = pow(seat * sqrt(2) / 0.3048 * ride_weighting_magnitude(RIDE_WEIGHT_ABSORBED_POWER, f), 2) / 2;
  CHECK(rel(res.summary.seat_absorbed_power, ap) < 5e-3, "absorbed power %g vs %g",
        res.summary.seat_absorbed_power, ap);
  CHECK(res.summary.liftoff_count == 0, "no lift-off on a gentle road");
  ride_result_free(&res);
}

static void test_series_and_contact(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_road r = t_bump_road(0.25, 0.8, 2.0, 12.0);
  struct ride_run_options o = {.duration = 3.0, .output_rate = 1000.0, .analysis_start = 0.4, .series = 1};
  struct ride_result res;
  struct sim_err err;
  CHECK(ride_run(&v, &r, &o, NULL, &res, &err) == 0, "bump run: %s", err.text);
  const struct ride_series *s = &res.series;
  CHECK(s->n == 3001 && s->t[3000] == 3.0, "series length %zu", s->n);
  /* accelerations from the equations against central differences of the velocities */
  double worst = 0.0, amax = 0.0;
  for (size_t k = 1; k + 1 < s->n; k++) {
    double fd = (s->zb_velocity[k + 1] - s->zb_velocity[k - 1]) / 2e-3;
    worst = fmax(worst, fabs(fd - s->zb_acceleration[k]));
    amax = fmax(amax, fabs(s->zb_acceleration[k]));
  }
  CHECK(worst < 0.01 * amax, "zb'' vs differenced zb': %g of %g", worst, amax);
  /* the summary against the same metrics recomputed from the series (MODEL 3's rules) */
  {
    size_t k0 = s->analysis_first, n = s->n;
    double szb = 0, pzb = 0, sas = 0, swk = 0, swk4 = 0;
    for (size_t k = k0; k < n; k++) {
      szb += s->zb[k] * s->zb[k];
      pzb = fmax(pzb, fabs(s->zb[k]));
      sas += s->seat_acceleration[k] * s->seat_acceleration[k];
      swk += s->seat_acceleration_wk[k] * s->seat_acceleration_wk[k];
      swk4 += pow(s->seat_acceleration_wk[k], 4);
    }
    double nw = (double)(n - k0);
    CHECK(rel(res.summary.body_displacement_rms, sqrt(szb / nw)) < 1e-12, "zb rms from series");
    CHECK(res.summary.body_displacement_peak == pzb, "zb peak from series");
    CHECK(rel(res.summary.seat_acceleration_rms, sqrt(sas / nw)) < 1e-12, "seat rms from series");
    CHECK(rel(res.summary.seat_acceleration_wk_rms, sqrt(swk / nw)) < 1e-12, "Wk rms from series");
    CHECK(rel(res.summary.seat_vdv, pow(swk4 / 1000.0, 0.25)) < 1e-12, "VDV from series");
    int lifts = 0;
    for (int i = 0; i < 6; i++) {
      const double *tf = s->track_force + (size_t)i * n, *d = s->deflection + (size_t)i * n;
      double dmin = INFINITY, dmax = -INFINITY, tmin = INFINITY;
      for (size_t k = k0; k < n; k++) {
        dmin = fmin(dmin, d[k]);
        dmax = fmax(dmax, d[k]);
        tmin = fmin(tmin, tf[k]);
        if (tf[k] < 0.0 && (k == k0 || tf[k - 1] >= 0.0))
          lifts++;
      }
      CHECK(res.stations[i].deflection_min == dmin && res.stations[i].deflection_max == dmax &&
                rel(res.stations[i].track_force_min, tmin) < 1e-12,
            "station %d extremes from series", i + 1);
    }
    CHECK(lifts == res.summary.liftoff_count, "lift-offs from series %d vs %d", lifts,
          res.summary.liftoff_count);
  }
  int bil_lift = res.summary.liftoff_count;
  double bil_min = 1e300;
  for (int i = 0; i < 6; i++)
    bil_min = fmin(bil_min, res.stations[i].track_force_min);
  printf("bump 0.25 m at 12 m/s, bilateral: lift-offs %d, min track force %.0f N\n", bil_lift, bil_min);
  CHECK(bil_lift > 0 && bil_min < 0.0, "a hard bump lifts a wheel");
  ride_result_free(&res);
  v.contact = RIDE_CONTACT_UNILATERAL;
  CHECK(ride_run(&v, &r, &o, NULL, &res, &err) == 0, "unilateral run: %s", err.text);
  double tmin = 1e300;
  for (size_t j = 0; j < 6 * res.series.n; j++)
    tmin = fmin(tmin, res.series.track_force[j]);
  printf("  unilateral: lift-offs %d, min applied track force %.3g N\n", res.summary.liftoff_count, tmin);
  CHECK(tmin >= 0.0, "unilateral track force clipped at zero: %g", tmin);
  CHECK(res.summary.liftoff_count > 0, "unilateral lift-off counted");
  /* the reported minimum is the applied (clipped) force, the unclipped one beside it
   * (API.md, revision of 2026-12-16); both from the series over the window */
  int below = 0;
  for (int i = 0; i < 6; i++) {
    const double *tf = res.series.track_force + (size_t)i * res.series.n;
    double smin = INFINITY;
    for (size_t k = res.series.analysis_first; k < res.series.n; k++)
      smin = fmin(smin, tf[k]);
    CHECK(res.stations[i].track_force_min >= 0.0 && res.stations[i].track_force_min == smin,
          "unilateral station %d: track_force_min %g is the clipped series' minimum %g", i + 1,
          res.stations[i].track_force_min, smin);
    CHECK(res.stations[i].track_force_min_unclipped <= res.stations[i].track_force_min,
          "station %d: unclipped minimum %g <= clipped %g", i + 1,
          res.stations[i].track_force_min_unclipped, res.stations[i].track_force_min);
    below += res.stations[i].track_force_min_unclipped < 0.0;
  }
  CHECK(below > 0, "a lifted wheel's unclipped minimum is negative (%d stations)", below);
  ride_result_free(&res);
}

static void expect_field(int rc, const struct sim_err *e, int code, const char *field)
{
  CHECK(rc == -1 && e->code == code && !strcmp(e->field, field), "expected %s (code %d), got rc %d code %d field '%s': %s",
        field, code, rc, e->code, e->field, e->text);
}

static void test_bad_input(void)
{
  struct ride_vehicle v;
  struct ride_road r;
  struct ride_result res;
  struct sim_err e;
  struct ride_run_options o = {.duration = 1.0, .output_rate = 1000.0};
  ride_road_defaults(&r, RIDE_ROAD_FLAT);
  ride_vehicle_bmp1(&v);
  v.suspension.n_stiffness = 4;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/vehicle/suspension/stiffness");
  printf("bad input: %s -> %s\n", e.field, e.text);
  ride_vehicle_bmp1(&v);
  v.body_mass = -1.0;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/vehicle/body_mass");
  printf("bad input: %s -> %s\n", e.field, e.text);
  ride_vehicle_bmp1(&v);
  v.wheel_mass = NAN;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/vehicle/wheel_mass");
  ride_vehicle_bmp1(&v);
  v.station_positions[3] = 0.5;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/vehicle/station_positions/3");
  ride_vehicle_bmp1(&v);
  v.suspension.damping[2] = -5.0;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/vehicle/suspension/damping/2");
  ride_vehicle_bmp1(&v);
  ride_suspension_bmp1_hsu(&v.suspension);
  v.suspension.unit.bulk_modulus = -1.0;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID,
               "/vehicle/suspension/unit/bulk_modulus");
  printf("bad input: %s -> %s\n", e.field, e.text);
  ride_vehicle_bmp1(&v);
  static const double px[4] = {0.0, 1.0, 1.0, 2.0}, pz[4] = {0, 0.01, 0.02, 0};
  r = t_profile_road(px, pz, 4, 5.0);
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/road/x/2");
  printf("bad input: %s -> %s\n", e.field, e.text);
  r = t_sine_road(0.01, 0.0, 5.0);
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/road/wavelength");
  ride_road_defaults(&r, RIDE_ROAD_FLAT);
  o.duration = 2001.0;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_LIMIT, "/duration");
  printf("bad input: %s -> %s\n", e.field, e.text);
  o.duration = 201.0;
  o.series = 1;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_LIMIT, "/duration");
  o.duration = 1.0;
  o.series = 0;
  o.output_rate = 50.0;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/output_rate");
  o.output_rate = 1000.0;
  o.analysis_start = 1.0;
  expect_field(ride_run(&v, &r, &o, NULL, &res, &e), &e, SIM_E_INVALID, "/analysis_start");
  struct ride_fr_options fo;
  ride_fr_defaults(&fo);
  struct ride_fr_point pt;
  expect_field(ride_frequency_response_point(&v, &fo, 2.0, NULL, &pt, &e), &e, SIM_E_INVALID, "/speed");
  fo.speed = 10.0;
  expect_field(ride_frequency_response_point(&v, &fo, -2.0, NULL, &pt, &e), &e, SIM_E_INVALID,
               "/frequencies");
  ride_suspension_bmp1_hsu(&v.suspension);
  double f = 1.0;
  expect_field(ride_frequency_response_exact(&v, &fo, &f, 1, &pt, &e), &e, SIM_E_INVALID,
               "/vehicle/suspension/type");
}

struct prog {
  int calls;
  double last;
  int monotonic;
  atomic_int *cancel;
  double cancel_at;
};

static void on_progress(void *ud, double f)
{
  struct prog *p = ud;
  if (f < p->last)
    p->monotonic = 0;
  p->last = f;
  p->calls++;
  if (p->cancel && f >= p->cancel_at)
    atomic_store(p->cancel, 1);
}

/* progress (monotonic, ends at 1), cancellation from the progress callback, a deadline in
 * the past; and the frequency response's cancellation */
static void test_control(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  struct ride_road r = t_sine_road(0.01, 4.0, 8.0);
  struct ride_run_options o = {.duration = 5.0, .output_rate = 1000.0};
  struct ride_result res;
  struct sim_err err;
  struct prog p = {.monotonic = 1};
  struct sim_control c = {.progress = on_progress, .progress_ud = &p};
  CHECK(ride_run(&v, &r, &o, &c, &res, &err) == 0, "run with progress: %s", err.text);
  CHECK(p.calls >= 50 && p.monotonic && p.last == 1.0, "progress: %d calls, last %g", p.calls, p.last);
  ride_result_free(&res);
  atomic_int flag = 0;
  struct prog p2 = {.monotonic = 1, .cancel = &flag, .cancel_at = 0.5};
  c.progress_ud = &p2;
  c.cancel = &flag;
  int rc = ride_run(&v, &r, &o, &c, &res, &err);
  CHECK(rc == -1 && err.code == SIM_E_CANCELLED && p2.last < 0.52, "cancel: rc %d code %d at %g", rc,
        err.code, p2.last);
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  struct sim_control d = {.deadline = (double)ts.tv_sec - 1.0};
  rc = ride_run(&v, &r, &o, &d, &res, &err);
  CHECK(rc == -1 && err.code == SIM_E_TIMEOUT, "deadline: rc %d code %d", rc, err.code);
  struct ride_fr_options fo;
  ride_fr_defaults(&fo);
  fo.speed = 10.0;
  struct ride_fr_point pt;
  struct prog p3 = {.monotonic = 1};
  struct sim_control pc = {.progress = on_progress, .progress_ud = &p3};
  CHECK(ride_frequency_response_point(&v, &fo, 3.0, &pc, &pt, &err) == 0, "fr: %s", err.text);
  CHECK(p3.calls >= 50 && p3.monotonic && p3.last == 1.0, "fr progress: %d calls, last %g", p3.calls,
        p3.last);
  /* the settling rule: max(cycles, ceil(settle_time f) + analysis_cycles) periods; 10 s at
   * 0.3 Hz is 3 periods exactly (the floating-point product is 3.0000000000000004) */
  fo.cycles = 6;
  CHECK(ride_frequency_response_point(&v, &fo, 0.3, NULL, &pt, &err) == 0 && pt.periods == 8,
        "periods at 0.3 Hz: %d (expected 3 + 5)", pt.periods);
  CHECK(ride_frequency_response_point(&v, &fo, 0.25, NULL, &pt, &err) == 0 && pt.periods == 8,
        "periods at 0.25 Hz: %d (expected ceil(2.5) + 5)", pt.periods);
  fo.cycles = 20;
  atomic_int now = 1;
  struct sim_control cc = {.cancel = &now};
  rc = ride_frequency_response_point(&v, &fo, 3.0, &cc, &pt, &err);
  CHECK(rc == -1 && err.code == SIM_E_CANCELLED, "fr cancel: rc %d code %d", rc, err.code);
}

int main(void)
{
  test_control();
  test_splitmix();
  test_filters();
  test_iso8608();
  test_roads();
  test_static_loads();
  test_modes();
  test_sine_road();
  test_series_and_contact();
  test_bad_input();
  return check_summary("test_core_ride");
}
