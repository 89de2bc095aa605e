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
/* A resolver of the api: api_inputs_resolve (name: a process) or api_parameter_set_resolve
 * (name: a kind). */
typedef json_t *(*fuzz_resolver)(const char *name, const json_t *doc, const struct api_env *env,
                                 json_t **errors);

/* What every successful resolution must satisfy (r: the document resolve returned for name,
 * errors: what it returned beside it): no errors, an object without preset or parameter_set,
 * only finite numbers, and its text (as the server stores and re-reads it) resolving again to
 * the same document (idempotence). */
static inline void fuzz_check_resolved(fuzz_resolver resolve, const char *name, const json_t *r,
                                       const json_t *errors, const struct api_env *env)
{
  if (errors)
    fuzz_fail("%s: resolved AND errors", name);
  if (!json_is_object(r))
    fuzz_fail("%s: the resolved document is not an object", name);
  if (fuzz_has_key(r, "preset") || fuzz_has_key(r, "parameter_set"))
    fuzz_fail("%s: the resolved document still holds a preset or parameter_set", name);
  if (fuzz_has_nonfinite(r))
    fuzz_fail("%s: non-finite number in the resolved document", name);
  char *text = api_dumps(r);
  if (!text)
    fuzz_fail("%s: api_dumps failed", name);
  json_t *back = json_loads(text, JSON_REJECT_DUPLICATES, NULL);
  free(text);
  if (!back)
    fuzz_fail("%s: the resolved text does not parse back", name);
  json_t *errors2 = NULL;
  json_t *r2 = resolve(name, back, env, &errors2);
  if (!r2) {
    char *et = json_dumps(errors2, JSON_COMPACT);
    fprintf(stderr, "errors: %s\n", et ? et : "?");
    free(et);
    fuzz_fail("%s: the resolved document does not resolve again", name);
  }
  if (!json_equal(r, r2))
    fuzz_fail("%s: resolution is not idempotent", name);
  json_decref(r2);
  json_decref(back);
}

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
