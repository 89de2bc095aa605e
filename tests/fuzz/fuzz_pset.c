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
  fuzz_check_resolved(api_parameter_set_resolve, kind, r, errors, env);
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
