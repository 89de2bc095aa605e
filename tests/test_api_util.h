/*
 * test_api_util.h - helpers the api tests share: a JSON text parsed, a process's inputs
 * resolved, a member or a number at a path. Either failing is a bug of the test itself (its literal is wrong): it says so
 * and exits 2, which ctest reports as a failure.
 */
#ifndef TEST_API_UTIL_H
#define TEST_API_UTIL_H

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"

/* The JSON text parsed (new reference). */
static inline json_t *t_parse(const char *text)
{
  json_error_t e;
  json_t *j = json_loads(text, 0, &e);
  if (!j) {
    printf("test bug: %s: %s\n", text, e.text);
    exit(2);
  }
  return j;
}

/* The resolved inputs (new reference) of process from the JSON text inputs. */
static inline json_t *t_resolve(const char *process, const char *inputs)
{
  json_t *in = t_parse(inputs);
  json_t *errs = NULL;
  json_t *r = api_inputs_resolve(process, in, NULL, &errs);
  if (!r) {
    char *s = errs ? json_dumps(errs, 0) : NULL;
    printf("test bug: %s %s does not resolve: %s\n", process, inputs, s ? s : "");
    free(s);
    exit(2);
  }
  json_decref(errs);
  json_decref(in);
  return r;
}

/* The member at path, "a/b/0" style (object members and array indices, no escapes), NULL if
 * there is none (borrowed reference). */
static inline const json_t *t_get(const json_t *o, const char *path)
{
  char buf[200];
  snprintf(buf, sizeof buf, "%s", path);
  const json_t *v = o;
  for (char *tok = strtok(buf, "/"); tok && v; tok = strtok(NULL, "/"))
    v = json_is_array(v) ? json_array_get(v, (size_t)atoi(tok)) : json_object_get(v, tok);
  return v;
}

/* The number at path (t_get), NaN if there is none or it is not a number. */
static inline double t_num(const json_t *o, const char *path)
{
  const json_t *v = t_get(o, path);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

/* The CSV text of process's result r (malloc'ed; NULL when r is NULL or has no CSV), its
 * number of lines (newlines) in *lines. */
static inline char *t_csv(const char *process, const json_t *r, size_t *lines)
{
  size_t len = 0;
  char *csv = r ? api_result_to_csv(process, r, &len) : NULL;
  *lines = 0;
  for (size_t i = 0; csv && i < len; i++)
    *lines += csv[i] == '\n';
  return csv;
}

#endif
