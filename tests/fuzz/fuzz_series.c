/*
 * fuzz_series.c - libFuzzer harness: the readers of measured series inside job documents
 * (API.md): an `excitation` of type `samples` {t[], z[]} (hsu-sine), a road `profile`
 * {x[], z[], speed} (ride), uploaded fit data {z[], force[]} (hsu-fit), and a rig record
 * {t[], z[], force[]} with its data_units and velocity_sign conversion (hsu-validate; the rig
 * data arrive as JSON, there is no CSV reader in api/).
 *
 * Input: byte 0 picks the reader, byte 1 splits (and picks the units and sign of a rig record) the values between the two arrays; the rest
 * is read three bytes a value, v = int16 * 10^(e - 10) with e = byte % 16, so that the
 * arrays hold ordinary, tiny, huge, repeated and unordered numbers alike. The document built
 * from them is resolved (validation: lengths, ordering, ranges) and, when accepted, run with
 * a 0.3 s deadline (the readers' consumers: the natural spline of the samples, the profile
 * interpolation, the LAPACK fit). Properties: as fuzz_job.c (errors under /inputs, a finite
 * result or a problem document with an error code).
 */
#include <stdint.h>
#include <time.h>

#include "fuzz_common.h"

static double mono(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static json_t *values(const uint8_t *p, size_t n)
{
  static const double p10[16] = {1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3,
                                 1e-2,  1e-1, 1,    10,   100,  1e3,  1e4,  1e5};
  json_t *a = json_array();
  for (size_t i = 0; i + 3 <= n; i += 3) {
    int16_t m = (int16_t)(p[i] | (p[i + 1] << 8));
    json_array_append_new(a, json_real((double)m * p10[p[i + 2] & 15]));
  }
  return a;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static const struct api_env env = {fuzz_lookup, NULL};
  if (size < 2)
    return 0;
  int which = data[0] % 4;
  size_t body = size - 2;
  size_t split = body ? (size_t)data[1] * body / 255 : 0;
  split -= split % 3;
  json_t *a = values(data + 2, split), *b = values(data + 2 + split, body - split);
  const char *process;
  json_t *inputs;
  switch (which) {
  case 0:
    process = "hsu-sine";
    inputs = json_pack("{s:{s:s, s:o, s:o}, s:i}", "excitation", "type", "samples", "t", a,
                       "z", b, "samples_per_cycle", 20);
    break;
  case 1:
    process = "ride";
    inputs = json_pack("{s:{s:s, s:o, s:o, s:f}, s:f, s:f}", "road", "type", "profile", "x", a,
                       "z", b, "speed", 5.0, "duration", 0.5, "output_rate", 100.0);
    break;
  case 3: {
    static const char *const lu[] = {"m", "mm"}, *const fu[] = {"N", "kN"},
                              *const tu[] = {"s", "ms"}, *const sg[] = {"compression", "rebound"};
    process = "hsu-validate";
    json_t *force = values(data + 2 + split / 3, body - split / 3);
    inputs = json_pack("{s:{s:o, s:o, s:o}, s:{s:s, s:s, s:s}, s:s}", "data", "t", a, "z", b,
                       "force", force, "data_units", "length", lu[data[1] & 1], "force",
                       fu[(data[1] >> 1) & 1], "time", tu[(data[1] >> 2) & 1], "velocity_sign",
                       sg[(data[1] >> 3) & 1]);
    break;
  }
  default:
    process = "hsu-fit";
    inputs = json_pack("{s:{s:o, s:o}, s:i}", "data", "z", a, "force", b, "degree",
                       1 + data[1] % 6);
    break;
  }
  if (!inputs)
    fuzz_fail("cannot build the document");
  json_t *errors = NULL;
  json_t *r = api_inputs_resolve(process, inputs, &env, &errors);
  json_decref(inputs);
  if (!r) {
    fuzz_check_errors(errors, "/inputs");
    json_decref(errors);
    return 0;
  }
  if (fuzz_has_nonfinite(r))
    fuzz_fail("%s: non-finite number in resolved inputs", process);
  atomic_int cancel = 0;
  struct api_control ctl = {.cancel = &cancel, .deadline = mono() + 0.3};
  struct sim_err err = {0};
  json_t *res = api_execute(process, r, &ctl, &err);
  if (res) {
    if (fuzz_has_nonfinite(res))
      fuzz_fail("%s: non-finite number in the result", process);
    size_t n = 0;
    free(api_result_to_csv(process, res, &n));
    json_decref(res);
  } else {
    if (err.code == SIM_OK)
      fuzz_fail("%s: run failed without an error code", process);
    if (err.code == SIM_E_INTERNAL)
      fuzz_fail("%s: internal error on accepted inputs: %s", process, err.text);
    json_decref(api_problem_from_err(&err));
  }
  json_decref(r);
  return 0;
}
