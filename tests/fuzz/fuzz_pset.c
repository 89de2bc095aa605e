/*
 * fuzz_pset.c - libFuzzer harness: parameter sets ({"kind", "values"}, POST /parameter-sets)
 * through api_parameter_set_resolve, for every kind.
 *
 * Input: JSON text. A document {"kind": K, "values": {...}} goes to its kind; any other JSON
 * value goes to the kind picked by the input length, as values. Properties: refused -> a
 * non-empty errors array under /values (or /kind); accepted -> an object without "preset" or
 * "parameter_set", finite, that resolves again to itself under the same kind.
 */
#include <stdint.h>

#include "fuzz_common.h"

static const char *const kinds[] = {"hsu_unit", "vehicle", "road", "rig_data", "suspension"};
#define NKINDS (sizeof kinds / sizeof kinds[0])

static void resolve_kind(const char *kind, const json_t *values, const struct api_env *env)
{
  json_t *errors = NULL;
  json_t *r = api_parameter_set_resolve(kind, values, env, &errors);
  if (!r) {
    fuzz_check_errors(errors, "/values");
    json_decref(errors);
    return;
  }
  if (errors)
    fuzz_fail("%s: resolved AND errors", kind);
  if (!json_is_object(r) || fuzz_has_key(r, "preset") || fuzz_has_key(r, "parameter_set"))
    fuzz_fail("%s: resolved values are not a plain object", kind);
  if (fuzz_has_nonfinite(r))
    fuzz_fail("%s: non-finite number in resolved values", kind);
  char *text = api_dumps(r);
  if (!text)
    fuzz_fail("%s: api_dumps failed", kind);
  json_t *back = json_loads(text, JSON_REJECT_DUPLICATES, NULL);
  free(text);
  json_t *errors2 = NULL;
  json_t *r2 = back ? api_parameter_set_resolve(kind, back, env, &errors2) : NULL;
  if (!r2 || !json_equal(r, r2))
    fuzz_fail("%s: resolved values do not resolve again to themselves", kind);
  json_decref(r2);
  json_decref(back);
  json_decref(r);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static const struct api_env env = {fuzz_lookup, NULL};
  json_t *doc = json_loadb((const char *)data, size, JSON_REJECT_DUPLICATES, NULL);
  if (!doc)
    return 0;
  const char *kind = json_string_value(json_object_get(doc, "kind"));
  const json_t *values = json_object_get(doc, "values");
  if (kind && values)
    resolve_kind(kind, values, &env);
  else
    resolve_kind(kinds[size % NKINDS], doc, &env);
  json_decref(doc);
  return 0;
}
