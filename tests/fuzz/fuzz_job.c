/*
 * fuzz_job.c - libFuzzer harness: job documents {"process", "inputs"} through the parser and
 * the validator of every process (api_inputs_resolve), as the CLI and the server call them.
 *
 * Input: JSON text. It is parsed as both doors parse it (json_loadb, JSON_REJECT_DUPLICATES).
 * When "process" names a known process the inputs go to that one; otherwise (and for one more
 * process picked from the input length, so every process sees every input shape) to the
 * process table in turn. Properties checked on each resolution:
 *   - refused: a non-empty errors array, each {"pointer" under /inputs, "message"}; the problem
 *     document is built from it;
 *   - accepted: an object without "preset" or "parameter_set" left, without a non-finite real,
 *     that resolves again to itself (resolution is idempotent, API.md "a job stores its fully
 *     resolved inputs"), and whose JSON text (api_dumps) is produced.
 * The cheap processes (ride-modes, hsu-fit of uploaded data) are also executed, with a
 * deadline so that no input can hold the fuzzer; their result must be finite and its CSV built.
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

static void run_cheap(const char *process, const json_t *resolved)
{
  int cheap = !strcmp(process, "ride-modes") ||
              (!strcmp(process, "hsu-fit") && json_object_get(resolved, "data"));
  if (!cheap)
    return;
  atomic_int cancel = 0;
  struct api_control ctl = {.cancel = &cancel, .progress = NULL, .progress_ud = NULL,
                            .deadline = mono() + 0.5};
  struct sim_err err = {0};
  json_t *res = api_execute(process, resolved, &ctl, &err);
  if (!res) {
    if (err.code == SIM_OK)
      fuzz_fail("%s: api_execute failed without an error code", process);
    json_t *p = api_problem_from_err(&err);
    if (!p)
      fuzz_fail("%s: no problem document for error %d", process, err.code);
    json_decref(p);
    return;
  }
  if (fuzz_has_nonfinite(res))
    fuzz_fail("%s: non-finite number in the result", process);
  size_t n = 0;
  char *csv = api_result_to_csv(process, res, &n);
  free(csv);
  char *text = api_dumps(res);
  if (!text)
    fuzz_fail("%s: api_dumps failed on a result", process);
  free(text);
  json_decref(res);
}

static void resolve_one(const char *process, const json_t *inputs, const struct api_env *env)
{
  json_t *errors = NULL;
  json_t *r = api_inputs_resolve(process, inputs, env, &errors);
  if (!r) {
    fuzz_check_errors(errors, "/inputs");
    json_t *p = api_problem_invalid(errors); /* steals errors */
    if (!p)
      fuzz_fail("no problem document for invalid inputs");
    json_decref(p);
    return;
  }
  fuzz_check_resolved(api_inputs_resolve, process, r, errors, env);
  run_cheap(process, r);
  json_decref(r);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static const struct api_env env = {fuzz_lookup, NULL};
  json_error_t je;
  json_t *job = json_loadb((const char *)data, size, JSON_REJECT_DUPLICATES, &je);
  if (!job)
    return 0;
  const char *const *ids = api_process_ids();
  size_t nids = 0;
  while (ids[nids])
    nids++;
  const json_t *inputs = json_is_object(job) ? json_object_get(job, "inputs") : NULL;
  const char *proc = json_is_object(job) ? json_string_value(json_object_get(job, "process"))
                                         : NULL;
  if (proc && api_process_known(proc)) {
    resolve_one(proc, inputs, &env);
    /* The same inputs under another process (shapes shared between processes). */
    resolve_one(ids[size % nids], inputs, &env);
  } else {
    /* Unknown process: the refusal is an error at /process ... */
    json_t *errors = NULL;
    json_t *r = api_inputs_resolve(proc ? proc : "no-such-process", inputs, &env, &errors);
    if (r)
      fuzz_fail("an unknown process resolved");
    fuzz_check_errors(errors, "/process");
    json_decref(errors);
    /* ... and a bare inputs object (or the whole document) goes to one process. */
    resolve_one(ids[size % nids], inputs ? inputs : job, &env);
  }
  json_decref(job);
  return 0;
}
