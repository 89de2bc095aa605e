/*
 * test_api_threads.c - the api layer is reentrant, as the server's workers need: the same jobs
 * resolved and executed on four threads at once give byte for byte the documents of a serial
 * run (no shared mutable state in the tables, presets or converters; run under
 * HSUSIM_TSAN=ON to have data races reported).
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"

#define NTHREADS 4
#define ROUNDS 3

static const char *const jobs[][2] = {
    {"hsu-sine", "{\"excitation\": {\"type\": \"sine\", \"amplitude\": 0.06, \"frequency\": 1}, "
                 "\"samples_per_cycle\": 60}"},
    {"hsu-sweep", "{\"amplitudes\": [0.04, 0.17], \"frequencies\": [1], \"cycles\": 2, "
                  "\"samples_per_cycle\": 40}"},
    {"ride", "{\"vehicle\": {\"preset\": \"bmp1-station-unit\"}, \"road\": {\"type\": \"bump\", "
             "\"height\": 0.05, \"length\": 1, \"speed\": 5}, \"duration\": 1, "
             "\"output_rate\": 250}"},
    {"ride-modes", "{}"},
    {"study", "{\"process\": \"ride-modes\", \"vary\": [{\"pointer\": \"/vehicle/body_mass\", "
              "\"range\": [5000, 7000], \"count\": 3}], \"design\": {\"type\": "
              "\"one_at_a_time\"}}"},
};
#define NJOBS (sizeof jobs / sizeof jobs[0])

static char *run_job(size_t j)
{
  json_t *in = json_loads(jobs[j][1], 0, NULL);
  json_t *r = in ? api_inputs_resolve(jobs[j][0], in, NULL, NULL) : NULL;
  struct sim_err e = {0};
  json_t *d = r ? api_execute(jobs[j][0], r, NULL, &e) : NULL;
  char *s = d ? api_dumps(d) : NULL;
  json_t *pre = api_presets(); /* exercised concurrently too */
  json_decref(pre);
  json_decref(d);
  json_decref(r);
  json_decref(in);
  return s;
}

static char *serial[NJOBS];
static int mismatches = 0;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

static void *worker(void *arg)
{
  size_t id = (size_t)arg;
  for (int round = 0; round < ROUNDS; round++)
    for (size_t k = 0; k < NJOBS; k++) {
      size_t j = (k + id) % NJOBS; /* threads run different jobs at the same moment */
      char *s = run_job(j);
      if (!s || strcmp(s, serial[j]) != 0) {
        pthread_mutex_lock(&lock);
        mismatches++;
        printf("FAIL: thread %zu round %d: %s differs from the serial run\n", id, round,
               jobs[j][0]);
        pthread_mutex_unlock(&lock);
      }
      free(s);
    }
  return NULL;
}

int main(void)
{
  for (size_t j = 0; j < NJOBS; j++) {
    serial[j] = run_job(j);
    if (!serial[j]) {
      printf("FAIL: %s does not run\n", jobs[j][0]);
      return 1;
    }
  }
  pthread_t t[NTHREADS];
  for (size_t i = 0; i < NTHREADS; i++)
    if (pthread_create(&t[i], NULL, worker, (void *)i) != 0) {
      printf("FAIL: pthread_create\n");
      return 1;
    }
  for (size_t i = 0; i < NTHREADS; i++)
    pthread_join(t[i], NULL);
  for (size_t j = 0; j < NJOBS; j++)
    free(serial[j]);
  if (mismatches) {
    printf("%d mismatches\n", mismatches);
    return 1;
  }
  printf("test_api_threads: %d threads x %d rounds x %zu jobs identical to the serial run\n",
         NTHREADS, ROUNDS, NJOBS);
  return 0;
}
