/*
 * test_core_hsu_run.c - runs, errors and run control of the HSU core:
 *  - stroke_exceeded: the lower chamber's volume depends on z alone, so its zero time is
 *    closed form (z = -V1/(Ap - Ar) on the falling sine); the upper chamber against the
 *    quasi-static closed form (oil mass conserved, p1 = p2 = pg + mf g/Af)
 *  - every bad excitation field gives its JSON Pointer; size limits; NULL err
 *  - sweep with a failing case returns the others
 *  - samples excitation: a sampled sine reproduces the sine run; record times kept
 *  - cancel (from another thread) and deadline stop the run; progress is monotone up to 1
 *  - reentrancy: 4 threads at once give bit-for-bit the serial results
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "test_core_hsu_util.h"
#include "clock_s.h"

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

static void test_stroke(const struct hsu_params *p0)
{
  struct hsu_params p = *p0;
  struct hsu_result r;
  struct sim_err err;
  /* lower chamber: a large upper chamber so that the lower one runs out first */
  p.upper_chamber_volume = 1e-3;
  const double A = 0.2, f = 0.5, w = 2 * M_PI * f;
  double zs = -p.lower_chamber_volume / (p.piston_area - p.rod_area);
  double t_expect = (M_PI + asin(-zs / A)) / w;
  struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = A, .frequency = f, .cycles = 3,
                             .settle_cycles = 1};
  int rc = hsu_run(&p, &e, 200, NULL, &r, &err);
  CHECK(rc == -1 && err.code == SIM_E_STROKE && strcmp(err.chamber, "lower") == 0 &&
            fabs(err.time - t_expect) < 1e-6 && r.series.n == 0,
        "A 0.2 m: %s, chamber '%s' at t = %.9f s; closed form (z = %.5f m) %.9f s; '%s'",
        sim_err_name(err.code), err.chamber, err.time, zs, t_expect, err.text);
  /* upper chamber, default unit, slow: Vu = V2 - Ap z + Af x(z) with x from the conserved oil
   * mass exp(p/beta)*(V1 + V2 - Ar z + Af x) = (V1 + V2) and p = pg(x) + mf g/Af */
  p = *p0;
  const double fu = 0.02, wu = 2 * M_PI * fu;
  e.frequency = fu;
  rc = hsu_run(&p, &e, 200, NULL, &r, &err);
  double lo = 0.0, hi = A, V12 = p.upper_chamber_volume + p.lower_chamber_volume;
  double p0c = hsu_gas_pressure(&p, 0.0) + p.floating_piston_mass * p.gravity /
                                               p.floating_piston_area;
  for (int it = 0; it < 100; it++) { /* bisection on z for Vu = 0 */
    double z = 0.5 * (lo + hi), x = p.rod_area / p.floating_piston_area * z;
    for (int k = 0; k < 60; k++) { /* Newton on the oil mass for x */
      double pr = hsu_gas_pressure(&p, x) + p.floating_piston_mass * p.gravity /
                                                p.floating_piston_area;
      double V = V12 - p.rod_area * z + p.floating_piston_area * x;
      double g = exp((pr - p0c) / p.bulk_modulus) * V - V12;
      double dpg = p.polytropic_index * hsu_gas_pressure(&p, x) * p.floating_piston_area /
                   (p.gas_volume - p.floating_piston_area * x);
      x -= g / (exp((pr - p0c) / p.bulk_modulus) *
                (dpg / p.bulk_modulus * V + p.floating_piston_area));
    }
    double Vu = p.upper_chamber_volume - p.piston_area * z + p.floating_piston_area * x;
    if (Vu > 0)
      lo = z;
    else
      hi = z;
  }
  double tu = asin(lo / A) / wu;
  /* 0.02 Hz: the orifice's pressure drop compresses the upper chamber's oil a little more
   * than quasi-statically (measured 2e-5 of the time); 1e-4 allows for it */
  CHECK(rc == -1 && err.code == SIM_E_STROKE && strcmp(err.chamber, "upper") == 0 &&
            fabs(err.time - tu) < 1e-4 * tu,
        "A 0.2 m, 0.02 Hz: chamber '%s' at t = %.5f s; quasi-static closed form (z = %.5f m) "
        "%.5f s",
        err.chamber, err.time, lo, tu);
  /* the samples excitation starting where a chamber is already empty: a parameter error */
  double ts[5] = {0, 0.1, 0.2, 0.3, 0.4}, zsm[5] = {-0.17, -0.16, -0.15, -0.14, -0.13};
  struct hsu_excitation es = {.type = HSU_EXC_SAMPLES, .t = ts, .z = zsm, .n = 5};
  rc = hsu_run(p0, &es, 200, NULL, &r, &err);
  CHECK(rc == -1 && err.code == SIM_E_INVALID &&
            strcmp(err.field, "/unit/lower_chamber_volume") == 0,
        "record starting at z0 = -0.17 m: '%s' %s", err.field, err.text);
}

static void expect_field(const struct hsu_params *p, const struct hsu_excitation *e, int spc,
                         int code, const char *field, const char *what)
{
  struct hsu_result r;
  struct sim_err err;
  memset(&err, 0, sizeof err);
  int rc = hsu_run(p, e, spc, NULL, &r, &err);
  CHECK(rc == -1 && err.code == code && strcmp(err.field, field) == 0 && r.series.n == 0,
        "%s: %s '%s' %s", what, sim_err_name(err.code), err.field, err.text);
}

static void test_bad_inputs(const struct hsu_params *p0)
{
  struct hsu_excitation base = {.type = HSU_EXC_SINE, .amplitude = 0.06, .frequency = 1.0,
                                .cycles = 3, .settle_cycles = 1};
  const double bad[4] = {NAN, INFINITY, 0.0, -0.1};
  for (int k = 0; k < 4; k++) {
    struct hsu_excitation e = base;
    e.amplitude = bad[k];
    expect_field(p0, &e, 200, SIM_E_INVALID, "/excitation/amplitude", "bad amplitude");
    e = base;
    e.frequency = bad[k];
    expect_field(p0, &e, 200, SIM_E_INVALID, "/excitation/frequency", "bad frequency");
  }
  struct hsu_excitation e = base;
  e.cycles = 0;
  expect_field(p0, &e, 200, SIM_E_INVALID, "/excitation/cycles", "cycles 0");
  e = base;
  e.settle_cycles = 3;
  expect_field(p0, &e, 200, SIM_E_INVALID, "/excitation/settle_cycles", "settle = cycles");
  e.settle_cycles = -1;
  expect_field(p0, &e, 200, SIM_E_INVALID, "/excitation/settle_cycles", "settle -1");
  expect_field(p0, &base, 7, SIM_E_INVALID, "/samples_per_cycle", "7 samples per cycle");
  e = base;
  e.cycles = 5001; /* 5001*200 + 1 > 1e6 output samples */
  expect_field(p0, &e, 200, SIM_E_LIMIT, "/excitation/cycles", "too many output samples");
  e.type = 7;
  expect_field(p0, &e, 200, SIM_E_INVALID, "/excitation/type", "unknown excitation type");
  struct hsu_params p = *p0;
  p.orifice_area = NAN;
  expect_field(&p, &base, 200, SIM_E_INVALID, "/unit/orifice_area", "NaN orifice_area");
  double t[6] = {0, 0.1, 0.2, 0.2, 0.4, 0.5}, z[6] = {0, 0.01, 0.02, 0.01, 0.0, -0.01};
  struct hsu_excitation es = {.type = HSU_EXC_SAMPLES, .t = t, .z = z, .n = 6};
  expect_field(p0, &es, 200, SIM_E_INVALID, "/excitation/t/3", "t not increasing");
  t[3] = 0.3;
  z[1] = NAN;
  expect_field(p0, &es, 200, SIM_E_INVALID, "/excitation/z/1", "NaN z");
  z[1] = 0.01;
  es.n = 3;
  expect_field(p0, &es, 200, SIM_E_INVALID, "/excitation/t", "3 samples");
  es.n = 6;
  es.frequency = 1.0; /* 0.5 s record: no whole cycle at 1 Hz */
  expect_field(p0, &es, 200, SIM_E_INVALID, "/excitation/cycles", "record shorter than a cycle");
  es.frequency = -1.0;
  expect_field(p0, &es, 200, SIM_E_INVALID, "/excitation/frequency", "negative frequency");
  struct hsu_result r;
  CHECK(hsu_run(p0, &e, 200, NULL, &r, NULL) == -1, "a failing run with err = NULL returns -1");
  CHECK(hsu_run(p0, NULL, 200, NULL, &r, NULL) == -1, "no excitation returns -1");
}

static void test_sweep(const struct hsu_params *p)
{
  const double amps[3] = {0.04, 0.25, 0.06}, freqs[2] = {1.0, 2.0};
  struct hsu_sweep_case cases[6];
  struct sim_err err;
  int rc = hsu_sweep(p, amps, 3, freqs, 2, 3, 1, 200, NULL, cases, &err);
  int ok_others = 1;
  for (int c = 0; c < 6; c++) {
    int failing = (c / 2 == 1);
    if (failing)
      ok_others &= cases[c].status == -1 && cases[c].err.code == SIM_E_STROKE &&
                   cases[c].result.series.n == 0;
    else
      ok_others &= cases[c].status == 0 && cases[c].result.series.n == 601 &&
                   cases[c].amplitude == amps[c / 2] && cases[c].frequency == freqs[c % 2];
  }
  CHECK(rc == 0 && ok_others,
        "sweep 3x2 with A = 0.25 m failing (%s, '%s' at %.4f s): the other 4 cases ran", 
        sim_err_name(cases[2].err.code), cases[2].err.chamber, cases[2].err.time);
  /* a case equals the stand-alone run */
  struct hsu_result r;
  if (t_run_sine(p, 0.06, 2.0, 3, 1, 200, NULL, &r) == 0) {
    CHECK(memcmp(r.series.force, cases[5].result.series.force, 601 * sizeof(double)) == 0,
          "sweep case (0.06 m, 2 Hz) is bit for bit the single run");
    hsu_result_free(&r);
  }
  for (int c = 0; c < 6; c++)
    hsu_result_free(&cases[c].result);
  const double badA[2] = {0.05, -1.0};
  rc = hsu_sweep(p, badA, 2, freqs, 2, 3, 1, 200, NULL, cases, &err);
  CHECK(rc == -1 && strcmp(err.field, "/amplitudes/1") == 0, "sweep amplitude -1: '%s' %s",
        err.field, err.text);
  rc = hsu_sweep(p, amps, 1, freqs, 2, 3, 3, 200, NULL, cases, &err);
  CHECK(rc == -1 && strcmp(err.field, "/settle_cycles") == 0, "sweep settle 3 of 3: '%s' %s",
        err.field, err.text);
}

static void test_samples(const struct hsu_params *p)
{
  /* a 1 Hz sine sampled at 2 kHz for 3 s, analysed with its frequency */
  enum { N = 6001 };
  static double t[N], z[N];
  const double A = 0.06, f = 1.0;
  for (int i = 0; i < N; i++) {
    t[i] = i / 2000.0;
    z[i] = A * sin(2 * M_PI * f * t[i]);
  }
  struct hsu_excitation es = {.type = HSU_EXC_SAMPLES, .t = t, .z = z, .n = N, .frequency = f,
                              .settle_cycles = 1};
  struct hsu_result rs, rr;
  struct sim_err err;
  int rc = hsu_run(p, &es, 200, NULL, &rs, &err);
  if (rc) {
    CHECK(0, "samples run: %s", err.text);
    return;
  }
  if (t_run_sine(p, A, f, 3, 1, 200, NULL, &rr))
    return;
  const struct hsu_summary *a = &rs.summary, *b = &rr.summary;
  double m[6][2] = {{a->compression_force_max, b->compression_force_max},
                    {a->rebound_force_min, b->rebound_force_min},
                    {a->mid_stroke_force_compression, b->mid_stroke_force_compression},
                    {a->mid_stroke_force_rebound, b->mid_stroke_force_rebound},
                    {a->dissipated_energy_per_cycle, b->dissipated_energy_per_cycle},
                    {a->min_pressure, b->min_pressure}};
  double worst = 0.0;
  for (int k = 0; k < 6; k++)
    worst = fmax(worst, t_rel(m[k][0], m[k][1]));
  /* the spline's velocity error at 2 kHz sampling is ~1e-9 relative; what remains is the
   * solver's path through slightly different right-hand sides (tolerance level) */
  CHECK(rs.series.n == 601 && a->has_cycle_metrics && worst < 1e-3,
        "sampled 1 Hz sine (2 kHz, spline) vs the sine run: %zu samples, worst metric "
        "difference %.4f %%", rs.series.n, 100 * worst);
  hsu_result_free(&rs);
  hsu_result_free(&rr);
  /* without a frequency: output at the record's own times, no cycle metrics */
  es.frequency = 0.0;
  es.n = 3001; /* 1.5 s: both mid-stroke crossings inside */
  rc = hsu_run(p, &es, 200, NULL, &rs, &err);
  CHECK(rc == 0 && rs.series.n == 3001 && rs.series.t[1234] == t[1234] &&
            !rs.summary.has_cycle_metrics && rs.summary.has_compression_branch &&
            rs.summary.has_rebound_branch && rs.summary.compression_force_max > 0,
        "record without frequency: %zu samples at its own times, compression max %.0f N, no "
        "cycle metrics", rs.series.n, rs.summary.compression_force_max);
  /* its crossing-based members are defined over the whole record (MODEL 3: the last upward
   * and downward mid-stroke crossings of the analysed samples, force interpolated linearly
   * in z), computed here from the series */
  if (rc == 0) {
    const struct hsu_series *S = &rs.series;
    double fu = NAN, fd = NAN;
    for (size_t j = S->analysed_first; j < S->analysed_last; j++) {
      double z0 = S->z[j], z1 = S->z[j + 1];
      double F = S->force[j] + (0.0 - z0) / (z1 - z0) * (S->force[j + 1] - S->force[j]);
      if (z0 < 0.0 && 0.0 <= z1)
        fu = F;
      if (z0 > 0.0 && 0.0 >= z1)
        fd = F;
    }
    const struct hsu_summary *ms = &rs.summary;
    CHECK(isfinite(fu) && isfinite(fd) && ms->has_mid_compression && ms->has_mid_rebound &&
              ms->mid_stroke_force_compression == fu && ms->mid_stroke_force_rebound == fd &&
              ms->spring_force_mid == 0.5 * (fu + fd) && ms->damping_force_mid == 0.5 * (fu - fd),
          "record without frequency: mid-stroke forces %.1f / %.1f N from the series' last "
          "crossings %.1f / %.1f N, spring %.1f N, damping %.1f N",
          ms->mid_stroke_force_compression, ms->mid_stroke_force_rebound, fu, fd,
          ms->spring_force_mid, ms->damping_force_mid);
  }
  hsu_result_free(&rs);
}

struct canceller {
  atomic_int *flag;
  double delay;
};

static void *cancel_later(void *arg)
{
  struct canceller *c = arg;
  struct timespec ts = {0, (long)(c->delay * 1e9)};
  nanosleep(&ts, NULL);
  atomic_store(c->flag, 1);
  return NULL;
}

struct prog {
  double last;
  int calls, monotone;
};

static void on_progress(void *ud, double fr)
{
  struct prog *p = ud;
  if (fr < p->last || fr < 0.0 || fr > 1.0)
    p->monotone = 0;
  p->last = fr;
  p->calls++;
}

static void test_control(const struct hsu_params *p)
{
  atomic_int flag = 0;
  struct sim_control ctl = {0};
  ctl.cancel = &flag;
  struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = 0.06, .frequency = 1.0,
                             .cycles = 400, .settle_cycles = 1}; /* ~1 s of work */
  struct hsu_result r;
  struct sim_err err;
  pthread_t th;
  struct canceller c = {&flag, 0.02};
  pthread_create(&th, NULL, cancel_later, &c);
  double t0 = now();
  int rc = hsu_run(p, &e, 200, &ctl, &r, &err);
  double dt = now() - t0;
  pthread_join(th, NULL);
  CHECK(rc == -1 && err.code == SIM_E_CANCELLED && r.series.n == 0,
        "cancel from another thread after 20 ms: %s after %.3f s wall, at t = %.3f s",
        sim_err_name(err.code), dt, err.time);
  /* raised before the start: stops after the first solver step */
  rc = hsu_run(p, &e, 200, &ctl, &r, &err);
  CHECK(rc == -1 && err.code == SIM_E_CANCELLED && err.time < 1e-3,
        "cancel raised before the run: stopped at t = %.2e s (one step)", err.time);
  atomic_store(&flag, 0);
  ctl.deadline = now() + 0.02;
  rc = hsu_run(p, &e, 200, &ctl, &r, &err);
  CHECK(rc == -1 && err.code == SIM_E_TIMEOUT, "deadline 20 ms ahead: %s at t = %.3f s",
        sim_err_name(err.code), err.time);
  ctl.deadline = 0.0;
  struct prog pr = {0.0, 0, 1};
  ctl.progress = on_progress;
  ctl.progress_ud = &pr;
  e.cycles = 3;
  rc = hsu_run(p, &e, 200, &ctl, &r, &err);
  CHECK(rc == 0 && pr.monotone && pr.last == 1.0 && pr.calls >= 50 && pr.calls <= 200,
        "progress: %d calls, monotone %d, last %.3f", pr.calls, pr.monotone, pr.last);
  if (rc == 0)
    hsu_result_free(&r);
  const double amps[2] = {0.04, 0.06}, freqs[2] = {1, 2};
  struct hsu_sweep_case cases[4];
  pr = (struct prog){0.0, 0, 1};
  rc = hsu_sweep(p, amps, 2, freqs, 2, 3, 1, 200, &ctl, cases, &err);
  CHECK(rc == 0 && pr.monotone && fabs(pr.last - 1.0) < 1e-12,
        "sweep progress over 4 cases: %d calls, monotone %d, last %.3f", pr.calls, pr.monotone,
        pr.last);
  for (int k = 0; k < 4; k++)
    hsu_result_free(&cases[k].result);
  atomic_store(&flag, 1);
  rc = hsu_sweep(p, amps, 2, freqs, 2, 3, 1, 200, &ctl, cases, &err);
  CHECK(rc == -1 && err.code == SIM_E_CANCELLED && cases[0].result.series.n == 0,
        "cancelled sweep returns -1 (%s), results freed", sim_err_name(err.code));
}

/* ---- reentrancy */

struct job {
  const struct hsu_params *p;
  double A, f, alpha;
  struct hsu_result r;
  int rc;
};

static void *run_job(void *arg)
{
  struct job *j = arg;
  struct hsu_params p = *j->p;
  p.entrained_air = j->alpha;
  struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = j->A, .frequency = j->f,
                             .cycles = 3, .settle_cycles = 1};
  struct sim_err err;
  j->rc = hsu_run(&p, &e, 200, NULL, &j->r, &err);
  return NULL;
}

static int same_result(const struct hsu_result *a, const struct hsu_result *b)
{
  if (a->series.n != b->series.n || memcmp(&a->summary, &b->summary, sizeof a->summary) != 0 ||
      memcmp(&a->solver, &b->solver, sizeof a->solver) != 0)
    return 0;
  size_t n = a->series.n * sizeof(double);
  return !memcmp(a->series.t, b->series.t, n) && !memcmp(a->series.z, b->series.z, n) &&
         !memcmp(a->series.force, b->series.force, n) && !memcmp(a->series.p1, b->series.p1, n) &&
         !memcmp(a->series.p2, b->series.p2, n) && !memcmp(a->series.pg, b->series.pg, n) &&
         !memcmp(a->series.x, b->series.x, n) &&
         !memcmp(a->series.velocity, b->series.velocity, n);
}

static void test_threads(const struct hsu_params *p)
{
  struct job ser[4], par[4];
  const double cfg[4][3] = {{0.04, 0.5, 0.0}, {0.12, 4.0, 0.0}, {0.06, 1.0, 0.005},
                            {0.08, 2.0, 0.0}};
  memset(ser, 0, sizeof ser);
  for (int k = 0; k < 4; k++) {
    ser[k].p = p;
    ser[k].A = cfg[k][0];
    ser[k].f = cfg[k][1];
    ser[k].alpha = cfg[k][2];
  }
  memcpy(par, ser, sizeof par);
  for (int k = 0; k < 4; k++)
    run_job(&ser[k]);
  pthread_t th[4];
  for (int k = 0; k < 4; k++)
    pthread_create(&th[k], NULL, run_job, &par[k]);
  for (int k = 0; k < 4; k++)
    pthread_join(th[k], NULL);
  int same = 1;
  for (int k = 0; k < 4; k++) {
    same &= ser[k].rc == 0 && par[k].rc == 0 && same_result(&ser[k].r, &par[k].r);
    hsu_result_free(&ser[k].r);
    hsu_result_free(&par[k].r);
  }
  CHECK(same, "4 runs on 4 threads at once equal the serial runs bit for bit");
}

int main(void)
{
  struct hsu_params p;
  hsu_params_paper_test_unit(&p);
  test_stroke(&p);
  test_bad_inputs(&p);
  test_sweep(&p);
  test_samples(&p);
  test_control(&p);
  test_threads(&p);
  return check_summary("test_core_hsu_run");
}
