/*
 * test_core_hsu_random.c - 300 random units and sine excitations (deterministic splitmix64):
 * parameters spread by factors of 10 to 100 around the paper's unit, entrained air in 40 % of
 * the cases, amplitudes 0.1 mm..300 mm, frequencies 0.02..20 Hz. Every run must either give a
 * result without a NaN or an infinity anywhere (series and summary), or fail with a named
 * runtime error (stroke_exceeded with a chamber and a time inside the run, invalid_pressure,
 * solver_failure, timeout) and a message. In every fifth case one parameter is replaced by an
 * invalid value: the run must fail with invalid_input naming "/unit/<that field>".
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "test_core_hsu_util.h"
#include "clock_s.h"
#include "ride.h"

static uint64_t rng_state = 20261213;

/* uniform in [0, 1): the top 53 bits of the core's splitmix64 (MODEL 3) */
static double u01(void) { return (double)(ride_splitmix64(&rng_state) >> 11) * 0x1.0p-53; }

/* log-uniform in [a, b] */
static double lr(double a, double b) { return a * pow(b / a, u01()); }

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

int main(void)
{
  /* every free double of the unit (hsu_params.h), in the list's order */
  const int nf = t_n_unit_params();
  int n_ok = 0, n_err[16] = {0}, bad_result = 0, bad_error = 0, bad_invalid = 0, n_inv = 0;
  double worst_time = 0.0;
  for (int i = 0; i < 300; i++) {
    struct hsu_params p;
    hsu_params_paper_test_unit(&p);
    p.orifice_area *= lr(0.1, 10);
    p.bulk_modulus *= lr(0.3, 3);
    p.floating_piston_mass *= lr(0.1, 10);
    p.floating_piston_friction *= lr(0.1, 100);
    p.gas_precharge_pressure *= lr(0.2, 5);
    p.transition_pressure *= lr(0.01, 10);
    p.upper_chamber_volume *= lr(0.5, 2);
    p.lower_chamber_volume *= lr(0.5, 2);
    p.gas_volume *= lr(0.3, 3);
    if (u01() < 0.4)
      p.entrained_air = lr(1e-5, 0.1);
    if (u01() < 0.3)
      p.ambient_pressure = 101325.0;
    double A = lr(1e-4, 0.3), f = lr(0.02, 20);
    int inject = (i % 5 == 4);
    int fi = 0;
    if (inject) {
      fi = (int)(u01() * nf) % nf;
      const double badv[4] = {NAN, INFINITY, -INFINITY, -1.0};
      *hsu_param_ref(&p, fi) = badv[(int)(u01() * 4) % 4];
    }
    struct hsu_excitation e = {.type = HSU_EXC_SINE, .amplitude = A, .frequency = f,
                               .cycles = 2, .settle_cycles = 1};
    struct sim_control c = {0};
    /* a guard against a hang, not a speed assertion: the slowest run takes about 1.9 s on an
     * idle core (release) and several times that under ASan or a loaded machine, where a 5 s
     * guard turned load into "timeouts" counted against the limit below */
    c.deadline = now() + 60.0;
    struct hsu_result r;
    struct sim_err err;
    memset(&err, 0, sizeof err);
    double t0 = now();
    int rc = hsu_run(&p, &e, 100, &c, &r, &err);
    worst_time = fmax(worst_time, now() - t0);
    if (inject) {
      char want[64];
      snprintf(want, sizeof want, "/unit/%s", hsu_param_name(fi));
      n_inv++;
      if (!(rc == -1 && err.code == SIM_E_INVALID && strcmp(err.field, want) == 0)) {
        bad_invalid++;
        printf("     case %d: %s invalid, got rc %d %s '%s'\n", i, hsu_param_name(fi), rc,
               sim_err_name(err.code), err.field);
      }
      if (rc == 0)
        hsu_result_free(&r);
      continue;
    }
    if (rc == 0) {
      n_ok++;
      int bad = 0;
      const struct hsu_series *s = &r.series;
      for (size_t k = 0; k < s->n; k++) {
        double v[8] = {s->t[k], s->z[k], s->velocity[k], s->force[k],
                       s->p1[k], s->p2[k], s->pg[k], s->x[k]};
        for (int m = 0; m < 8; m++)
          bad |= !isfinite(v[m]);
      }
      const struct hsu_summary *m = &r.summary;
      double sv[10] = {m->compression_force_max, m->rebound_force_min,
                       m->mid_stroke_force_compression, m->mid_stroke_force_rebound,
                       m->spring_force_mid, m->damping_force_mid,
                       m->dissipated_energy_per_cycle, m->equivalent_damping,
                       m->equivalent_stiffness, m->min_pressure};
      for (int k = 0; k < 10; k++)
        bad |= !isfinite(sv[k]);
      bad |= !m->has_cycle_metrics || !m->has_mid_compression || !m->has_mid_rebound;
      if (p.entrained_air > 0.0)
        bad |= !(m->min_pressure > 0.0);
      if (bad) {
        bad_result++;
        printf("     case %d (A %g m, f %g Hz): result with a non-finite value or flag\n", i,
               A, f);
      }
      hsu_result_free(&r);
    } else {
      n_err[err.code & 15]++;
      int named = err.text[0] != '\0' &&
                  (err.code == SIM_E_PRESSURE || err.code == SIM_E_SOLVER ||
                   err.code == SIM_E_TIMEOUT ||
                   (err.code == SIM_E_STROKE && err.chamber[0] != '\0' && err.time > 0.0 &&
                    err.time <= 2.0 / f));
      if (!named) {
        bad_error++;
        printf("     case %d (A %g m, f %g Hz): unexpected error %s '%s' %s\n", i, A, f,
               sim_err_name(err.code), err.field, err.text);
      } else if (err.code != SIM_E_STROKE) {
        printf("     case %d (A %g m, f %g Hz, pt %g Pa, mf %g kg, ff %g N s/m): %s: %s\n", i,
               A, f, p.transition_pressure, p.floating_piston_mass,
               p.floating_piston_friction, sim_err_name(err.code), err.text);
      }
    }
  }
  printf("     %d ran, %d stroke_exceeded, %d invalid_pressure, %d solver_failure, %d timeout; "
         "slowest run %.2f s\n",
         n_ok, n_err[SIM_E_STROKE], n_err[SIM_E_PRESSURE], n_err[SIM_E_SOLVER],
         n_err[SIM_E_TIMEOUT], worst_time);
  CHECK(bad_result == 0, "random units: every result finite (%d results, %d bad)", n_ok,
        bad_result);
  CHECK(bad_error == 0, "random units: every failure a named runtime error (%d bad)",
        bad_error);
  CHECK(bad_invalid == 0, "random invalid parameter: invalid_input naming it (%d cases, %d bad)",
        n_inv, bad_invalid);
  /* the ranges are wide; a few solver failures are allowed (seen: a 11 kHz floating-piston
   * mode with an almost empty upper chamber), a majority of failures would be a regression */
  CHECK(n_err[SIM_E_SOLVER] + n_err[SIM_E_TIMEOUT] <= 3,
        "random units: at most 3 solver failures or timeouts in 240 runs (%d)",
        n_err[SIM_E_SOLVER] + n_err[SIM_E_TIMEOUT]);
  return check_summary("test_core_hsu_random");
}
