/*
 * bench_api_study.c - the cost of a study's machinery per case, in process (issue 18 "Speed").
 * Not a test: it prints measurements.
 *
 * usage: bench_api_study STUDY.json [--sample K]
 *
 * Resolves the study (every case validated: the cost of a submission) and then, for every
 * K-th case (default every case), measures on this thread's CPU clock
 * (CLOCK_THREAD_CPUTIME_ID, so that other processes on a shared machine do not count):
 *   doc   api_case_job: rebuilding the case's document and resolving it
 *   alone api_execute of that document: the job submitted alone (the simulation and its
 *         result document)
 *   case  api_execute_case of the study: what a worker runs for the case
 * and prints one JSON line: cases, sampled, validate_s, and the means in ms
 * (doc_ms, alone_ms, case_ms, overhead_ms = case_ms - alone_ms).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "api.h"
#include "../tests/clock_s.h"

static double cpu(void) { return clock_s(CLOCK_THREAD_CPUTIME_ID); }

int main(int argc, char **argv)
{
  if (argc < 2) {
    fprintf(stderr, "usage: bench_api_study STUDY.json [--sample K]\n");
    return 2;
  }
  size_t every = 1;
  if (argc == 4 && strcmp(argv[2], "--sample") == 0)
    every = (size_t)strtoul(argv[3], NULL, 10);
  if (every < 1)
    every = 1;
  json_error_t je;
  json_t *job = json_load_file(argv[1], 0, &je);
  if (!job) {
    fprintf(stderr, "bench_api_study: %s: %s\n", argv[1], je.text);
    return 2;
  }
  json_t *errs = NULL;
  double t0 = cpu();
  json_t *r = api_inputs_resolve("study", json_object_get(job, "inputs"), NULL, &errs);
  double validate = cpu() - t0;
  if (!r) {
    char *s = json_dumps(errs, 0);
    fprintf(stderr, "bench_api_study: invalid: %s\n", s);
    free(s);
    return 2;
  }
  size_t n = api_case_count("study", r), m = 0;
  double doc = 0, alone = 0, cs = 0;
  for (size_t i = 0; i < n; i += every) {
    struct sim_err e = {0};
    t0 = cpu();
    json_t *cj = api_case_job("study", r, i, &e);
    double t1 = cpu();
    const char *proc = json_string_value(json_object_get(cj, "process"));
    json_t *a = cj ? api_execute(proc, json_object_get(cj, "inputs"), NULL, &e) : NULL;
    double t2 = cpu();
    json_t *c = api_execute_case("study", r, i, NULL, &e);
    double t3 = cpu();
    if (!cj || !c) {
      fprintf(stderr, "bench_api_study: case %zu: %s\n", i, e.text);
      return 1;
    }
    doc += t1 - t0;
    alone += t2 - t1;
    cs += t3 - t2;
    m++;
    json_decref(a);
    json_decref(c);
    json_decref(cj);
  }
  printf("{\"cases\": %zu, \"sampled\": %zu, \"validate_s\": %.4f, \"doc_ms\": %.4f, "
         "\"alone_ms\": %.4f, \"case_ms\": %.4f, \"overhead_ms\": %.4f}\n",
         n, m, validate, 1e3 * doc / (double)m, 1e3 * alone / (double)m, 1e3 * cs / (double)m,
         1e3 * (cs - alone) / (double)m);
  json_decref(r);
  json_decref(job);
  return 0;
}
