/*
 * clock_s.h - a clock's reading in seconds, for the benchmarks' timings (bench/) and the tests'
 * deadlines and time guards: clock_s(CLOCK_MONOTONIC) is wall time, CLOCK_THREAD_CPUTIME_ID the
 * work of this thread on its core (whatever else the machine runs), CLOCK_PROCESS_CPUTIME_ID
 * that of every thread of the process; and a benchmark's number of repeats from its command line.
 */
#ifndef HSUSIM_CLOCK_S_H
#define HSUSIM_CLOCK_S_H

#include <stdlib.h>
#include <time.h>

static inline double clock_s(clockid_t id)
{
  struct timespec ts;
  clock_gettime(id, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* A benchmark's repeats: its first argument when given, else dflt; at least 1. */
static inline int bench_repeats(int argc, char **argv, int dflt)
{
  int n = argc > 1 ? atoi(argv[1]) : dflt;
  return n < 1 ? 1 : n;
}

#endif
