/*
 * check.h - the one assertion macro of hsusim's plain-main unit tests.
 *
 * CHECK(cond, fmt, ...) counts a failure and prints "FAIL file:line: cond: message" when cond is
 * false, and lets the test go on so that one run reports every failing check. A test's main()
 * returns nonzero when `failures` is nonzero.
 */
#ifndef HSUSIM_TEST_CHECK_H
#define HSUSIM_TEST_CHECK_H

#include <stdio.h>

static int failures = 0;

#define CHECK(cond, ...)                                                                      \
  do {                                                                                        \
    if (!(cond)) {                                                                            \
      failures++;                                                                             \
      printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);                                  \
      printf(__VA_ARGS__);                                                                    \
      printf("\n");                                                                           \
    }                                                                                         \
  } while (0)

#endif
