/*
 * fuzz_common.h - helpers shared by the libFuzzer harnesses of tests/fuzz/.
 *
 * A harness reports a broken property with fuzz_fail (abort with a message), which libFuzzer
 * records as a crash like any sanitizer report. The properties checked are the contract's
 * (API.md "Bad input"): a document either resolves to a complete object or yields a non-empty
 * array of {"pointer", "message"} errors under the right root pointer; never a crash, a leak or
 * a non-finite number in a document.
 */
#ifndef FUZZ_COMMON_H
#define FUZZ_COMMON_H

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"

#define fuzz_fail(...)                                                                       \
  do {                                                                                       \
    fprintf(stderr, "fuzz property broken (%s:%d): ", __FILE__, __LINE__);                   \
    fprintf(stderr, __VA_ARGS__);                                                            \
    fputc('\n', stderr);                                                                     \
    abort();                                                                                 \
  } while (0)

/* 1 if v (recursively) holds a real that is not finite. jansson refuses NaN/inf in
 * json_real, so this would mean a bypass of its constructors. */
static inline int fuzz_has_nonfinite(const json_t *v)
{
  if (json_is_real(v))
    return !isfinite(json_real_value(v));
  if (json_is_array(v)) {
    size_t i;
    json_t *x;
    json_array_foreach(v, i, x) if (fuzz_has_nonfinite(x)) return 1;
  }
  if (json_is_object(v)) {
    const char *k;
    json_t *x;
    json_object_foreach((json_t *)v, k, x) if (fuzz_has_nonfinite(x)) return 1;
  }
  return 0;
}

/* 1 if v (recursively) still has a member named key. */
static inline int fuzz_has_key(const json_t *v, const char *key)
{
  if (json_is_array(v)) {
    size_t i;
    json_t *x;
    json_array_foreach(v, i, x) if (fuzz_has_key(x, key)) return 1;
  }
  if (json_is_object(v)) {
    const char *k;
    json_t *x;
    json_object_foreach((json_t *)v, k, x)
    {
      if (!strcmp(k, key) || fuzz_has_key(x, key))
        return 1;
    }
  }
  return 0;
}

/* The errors array of a failed resolution: non-empty, each {"pointer": root..., "message"}. */
static inline void fuzz_check_errors(const json_t *errors, const char *root)
{
  if (!json_is_array(errors) || json_array_size(errors) == 0)
    fuzz_fail("a refused document has no errors array");
  size_t i, rl = strlen(root);
  json_t *e;
  json_array_foreach(errors, i, e)
  {
    const char *p = json_string_value(json_object_get(e, "pointer"));
    const char *m = json_string_value(json_object_get(e, "message"));
    if (!p || !m || !*m)
      fuzz_fail("error %zu lacks a pointer or a message", i);
    if (strncmp(p, root, rl) != 0 && strcmp(p, "/process") != 0 && strcmp(p, "/kind") != 0)
      fuzz_fail("error pointer \"%s\" is not under %s", p, root);
  }
}

/* A stored parameter set for `{"parameter_set": id}` references: "ps-unit", "ps-vehicle",
 * "ps-road", "ps-loop" (a set that refers to itself: the nesting guard must stop it). */
static inline json_t *fuzz_lookup(void *ud, const char *id, struct sim_err *err)
{
  (void)ud;
  if (!strcmp(id, "ps-unit"))
    return json_loads("{\"kind\":\"hsu_unit\",\"values\":{\"preset\":\"paper-test-unit\","
                      "\"orifice_area\":3e-6}}", 0, NULL);
  if (!strcmp(id, "ps-vehicle"))
    return json_loads("{\"kind\":\"vehicle\",\"values\":{\"preset\":\"bmp1\"}}", 0, NULL);
  if (!strcmp(id, "ps-road"))
    return json_loads("{\"kind\":\"road\",\"values\":{\"type\":\"bump\",\"height\":0.1,"
                      "\"length\":2,\"speed\":5}}", 0, NULL);
  if (!strcmp(id, "ps-loop"))
    return json_loads("{\"kind\":\"hsu_unit\",\"values\":{\"parameter_set\":\"ps-loop\"}}", 0,
                      NULL);
  sim_err_set(err, SIM_E_INVALID, NULL, "no such parameter set \"%.60s\"", id);
  return NULL;
}

#endif
