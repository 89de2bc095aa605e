/*
 * check.h - the one assertion macro of hsusim's unit tests (every test_*.c uses it).
 *
 * CHECK(cond) or CHECK(cond, fmt, ...) counts a failure and prints
 * "FAIL file:line: cond[: message]" when cond is false, and lets the test go on so that one run
 * reports every failing check. A test's main() returns nonzero when `failures` is nonzero.
 * A test that defines CHECK_PRINT_OK before including this header also prints "ok   message"
 * for every check that holds (the HSU core tests do: their messages are the measured values).
 * A test's main ends with `return check_summary("test_name");`.
 */
#ifndef HSUSIM_TEST_CHECK_H
#define HSUSIM_TEST_CHECK_H

#include <stdio.h>

static int failures = 0;

#ifdef CHECK_PRINT_OK
#define CHECK_OK_(...) __VA_OPT__(printf("ok   "); printf(__VA_ARGS__); printf("\n");)
#else
#define CHECK_OK_(...)
#endif

#define CHECK(cond, ...)                                                                      \
  do {                                                                                        \
    if (!(cond)) {                                                                            \
      failures++;                                                                             \
      printf("FAIL %s:%d: %s", __FILE__, __LINE__, #cond);                                    \
      __VA_OPT__(printf(": "); printf(__VA_ARGS__);)                                          \
      printf("\n");                                                                           \
    } else {                                                                                  \
      CHECK_OK_(__VA_ARGS__)                                                                  \
    }                                                                                         \
  } while (0)

/* Prints "NAME: N check(s) failed" or "NAME: all checks passed" and returns the exit status
 * of a test's main: 1 if a CHECK failed, else 0. */
static inline int check_summary(const char *name)
{
  if (failures)
    printf("%s: %d check(s) failed\n", name, failures);
  else
    printf("%s: all checks passed\n", name);
  return failures != 0;
}

#endif
