/*
 * fuzz_rig_csv.c - libFuzzer harness: the rig CSV reader (api_rig_csv_parse, `hsusim
 * rig-import`), then the rig_data resolution of what it read (unit and sign conversion,
 * record checks).
 *
 * Input: byte 0 picks the options (column selection: by header names, by position, an explicit
 * list of names or numbers; units m|mm, N|kN, s|ms; velocity sign), the rest is the CSV text.
 * Properties: refused -> a non-empty errors array of {"pointer", "message"}; accepted -> an
 * object whose t, z, force (and velocity) are arrays of one length of finite numbers, whose
 * line numbers (one per sample) are increasing and inside the file, and which resolves as a
 * rig_data parameter set (or is refused with errors under /values), never a crash.
 */
#include <stdint.h>

#include "api_rig.h"
#include "fuzz_common.h"

static size_t count_lines(const uint8_t *p, size_t n)
{
  size_t k = 1;
  for (size_t i = 0; i < n; i++)
    k += p[i] == '\n' || (p[i] == '\r' && (i + 1 == n || p[i + 1] != '\n'));
  return k;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static const char *const cols[] = {NULL, "t,z,force", "1,2,3", "3,2,1,4", "time,disp,load,vel",
                                     "2,1,3"};
  if (size < 1)
    return 0;
  unsigned o = data[0];
  struct api_rig_csv_opts opt = {
      .columns = cols[o % 6],
      .length = (o & 8) ? "mm" : "m",
      .force = (o & 16) ? "kN" : "N",
      .time = (o & 32) ? "ms" : "s",
      .velocity_sign = (o & 64) ? "rebound" : "compression",
      .name = (o & 128) ? "fuzz" : NULL,
      .frequency = (o & 4) ? 1.0 : 0,
      .settle_cycles = -1,
  };
  const char *text = (const char *)data + 1;
  size_t len = size - 1;
  size_t *lines = NULL;
  json_t *errors = NULL;
  json_t *v = api_rig_csv_parse(text, len, &opt, &lines, &errors);
  if (!v) {
    fuzz_check_errors(errors, "");
    json_decref(errors);
    free(lines);
    return 0;
  }
  if (errors)
    fuzz_fail("values AND errors");
  const json_t *t = json_object_get(v, "t"), *z = json_object_get(v, "z"),
               *f = json_object_get(v, "force"), *vel = json_object_get(v, "velocity");
  size_t n = json_array_size(t);
  if (!json_is_array(t) || json_array_size(z) != n || json_array_size(f) != n ||
      (vel && json_array_size(vel) != n))
    fuzz_fail("columns of different lengths (%zu)", n);
  if (fuzz_has_nonfinite(v))
    fuzz_fail("non-finite number read");
  size_t nl = count_lines(data + 1, len);
  for (size_t i = 0; lines && i < n; i++)
    if (lines[i] < 1 || lines[i] > nl || (i && lines[i] <= lines[i - 1]))
      fuzz_fail("sample %zu has line %zu (file of %zu lines)", i, lines[i], nl);
  free(lines);
  json_t *rerr = NULL;
  json_t *r = api_parameter_set_resolve("rig_data", v, NULL, &rerr);
  if (!r)
    fuzz_check_errors(rerr, "/values");
  else if (fuzz_has_nonfinite(r))
    fuzz_fail("non-finite number after unit conversion");
  json_decref(rerr);
  json_decref(r);
  json_decref(v);
  return 0;
}
