/*
 * test_core_ride_fr.c - the time-domain frequency response (sine_time runs, DFT over the last
 * periods, MODEL 2.7's settling rule) against the exact frequency-domain solution
 * (K - w^2 M + i w C) X = F of the linear bmp1-torsion-bar vehicle, at every 0.5 Hz from
 * 0.5 to 15 Hz, with a travelling road (speed 10 m/s) and in phase. Also shows (printed, and
 * checked to be worse) what happens without the settling rule.
 */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>

#include "ride.h"

#include "check.h"

#define NF 30

/* Relative error, against a floor of 1e-3 of the curve's maximum: pitch has near-nodes
 * where |X| passes close to zero and a relative error there measures nothing physical. */
static double err_of(double td, double ex, double floor) { return fabs(td - ex) / fmax(fabs(ex), floor); }

static double worst_error(const struct ride_fr_point *td, const struct ride_fr_point *ex, int print)
{
  double mx[4] = {0};
  for (int j = 0; j < NF; j++) {
    mx[0] = fmax(mx[0], ex[j].body_bounce);
    mx[1] = fmax(mx[1], ex[j].pitch);
    mx[2] = fmax(mx[2], ex[j].body_acceleration);
    mx[3] = fmax(mx[3], ex[j].pitch_acceleration);
  }
  double worst = 0.0;
  for (int j = 0; j < NF; j++) {
    double e[4] = {err_of(td[j].body_bounce, ex[j].body_bounce, 1e-3 * mx[0]),
                   err_of(td[j].pitch, ex[j].pitch, 1e-3 * mx[1]),
                   err_of(td[j].body_acceleration, ex[j].body_acceleration, 1e-3 * mx[2]),
                   err_of(td[j].pitch_acceleration, ex[j].pitch_acceleration, 1e-3 * mx[3])};
    double w = fmax(fmax(e[0], e[1]), fmax(e[2], e[3]));
    worst = fmax(worst, w);
    if (print)
      printf("  %5.2f Hz  periods %4d  bounce %.5e (exact %.5e)  pitch %.5e (%.5e)  worst rel %.2e\n",
             td[j].frequency, td[j].periods, td[j].body_bounce, ex[j].body_bounce, td[j].pitch,
             ex[j].pitch, w);
  }
  return worst;
}

struct job {
  const struct ride_vehicle *v;
  const struct ride_fr_options *o;
  const double *f;
  int first, step;
  struct ride_fr_point *out;
  int rc;
};

static void *worker(void *arg)
{
  struct job *j = arg;
  struct sim_err err;
  for (int k = j->first; k < NF; k += j->step)
    if (ride_frequency_response_point(j->v, j->o, j->f[k], NULL, &j->out[k], &err))
      j->rc = -1;
  return NULL;
}

/* frequencies spread over 3 threads give the serial result bit for bit (reentrant core) */
static void test_threads(const struct ride_vehicle *v, const double *f)
{
  struct ride_fr_options o;
  ride_fr_defaults(&o);
  o.speed = 10.0;
  o.settle_time = 2.0; /* the comparison is bitwise: no need for settled values */
  struct ride_fr_point ser[NF], par[NF];
  struct sim_err err;
  CHECK(ride_frequency_response(v, &o, f, NF, NULL, ser, &err) == 0, "serial: %s", err.text);
  pthread_t th[3];
  struct job jobs[3];
  for (int t = 0; t < 3; t++) {
    jobs[t] = (struct job){.v = v, .o = &o, .f = f, .first = t, .step = 3, .out = par};
    pthread_create(&th[t], NULL, worker, &jobs[t]);
  }
  for (int t = 0; t < 3; t++) {
    pthread_join(th[t], NULL);
    CHECK(jobs[t].rc == 0, "thread %d failed", t);
  }
  int same = 1;
  for (int k = 0; k < NF; k++)
    same &= ser[k].body_bounce == par[k].body_bounce && ser[k].pitch == par[k].pitch &&
            ser[k].pitch_acceleration == par[k].pitch_acceleration;
  CHECK(same, "threaded frequency response differs from the serial one");
  printf("3 threads: %s\n", same ? "bit for bit equal to the serial result" : "DIFFERENT");
}

int main(void)
{
  struct ride_vehicle v;
  ride_vehicle_bmp1(&v);
  double f[NF];
  for (int j = 0; j < NF; j++)
    f[j] = 0.5 * (j + 1);
  struct ride_fr_point td[NF], ex[NF];
  struct sim_err err;
  for (int mode = 0; mode < 2; mode++) {
    struct ride_fr_options o;
    ride_fr_defaults(&o);
    if (mode == 0)
      o.speed = 10.0;
    else
      o.in_phase = 1;
    CHECK(ride_frequency_response_exact(&v, &o, f, NF, ex, &err) == 0, "exact: %s", err.text);
    CHECK(ride_frequency_response(&v, &o, f, NF, NULL, td, &err) == 0, "time domain: %s", err.text);
    printf("%s, settling rule (settle_time 10 s):\n", mode ? "in phase" : "speed 10 m/s");
    double w = worst_error(td, ex, 1);
    long steps = 0, rhs = 0;
    for (int j = 0; j < NF; j++) {
      steps += td[j].solver.steps;
      rhs += td[j].solver.rhs_evaluations;
    }
    printf("  worst relative error %.3e (%ld steps, %ld RHS evaluations)\n", w, steps, rhs);
    CHECK(w < 0.01, "time domain vs exact within 1 %%: %g", w);
    /* phases of the exact solution and the DFT agree as well (bounce, where it is not tiny) */
    for (int j = 0; j < NF; j++) {
      double dph = remainder(td[j].body_bounce_phase - ex[j].body_bounce_phase, 2 * M_PI);
      CHECK(fabs(dph) < 0.02, "bounce phase at %g Hz: %g vs %g", f[j], td[j].body_bounce_phase,
            ex[j].body_bounce_phase);
    }
    /* without the settling rule: 20 periods only, the body modes' start-up transient
     * (time constant ~1.8 s) is still in the analysed periods at low frequencies */
    o.settle_time = 0.0;
    CHECK(ride_frequency_response(&v, &o, f, NF, NULL, td, &err) == 0, "time domain: %s", err.text);
    printf("%s, without the settling rule (settle_time 0, 20 periods):\n", mode ? "in phase" : "speed 10 m/s");
    double w0 = worst_error(td, ex, 1);
    printf("  worst relative error %.3e\n", w0);
    CHECK(w0 > 0.01, "without settling the low frequencies are off by more than 1 %%: %g", w0);
  }
  test_threads(&v, f);
  return check_summary("test_core_ride_fr");
}
