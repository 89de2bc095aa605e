/*
 * api_rig_import.c - a rig's CSV export to a rig_data parameter-set document
 * {"kind": "rig_data", "name", "values"} (the body of POST /parameter-sets), with the values
 * resolved: converted to SI and this project's signs and checked as a record (api_rig.c).
 * Error messages name CSV lines. api_rig_import_doc() is `hsusim rig-import` (cli/cli_rig.c);
 * api_rig_import_csv() is the same import for hsusimd's POST /parameter-sets with a text/csv
 * body (options from the query string).
 */
#include "api_rig.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int one_of(const char *v, const char *a, const char *b)
{
  return v && (strcmp(v, a) == 0 || strcmp(v, b) == 0);
}

/* "(CSV line N)" appended to errors pointing at a sample "/values/<array>/<k>". */
static void annotate_lines(json_t *errors, const size_t *lines, size_t n)
{
  size_t i;
  json_t *e;
  json_array_foreach(errors, i, e)
  {
    const char *ptr = json_string_value(json_object_get(e, "pointer"));
    const char *msg = json_string_value(json_object_get(e, "message"));
    if (!ptr || !msg)
      continue;
    const char *slash = strrchr(ptr, '/');
    char *endp;
    unsigned long k = slash ? strtoul(slash + 1, &endp, 10) : 0;
    if (!slash || endp == slash + 1 || *endp || k >= n)
      continue;
    char buf[600];
    api_fmt(buf, sizeof buf, "%s (sample %lu is CSV line %zu)", msg, k, lines[k]);
    json_object_set_new(e, "message", json_string(buf));
  }
}

json_t *api_rig_import_doc(const char *text, size_t len, const struct api_rig_csv_opts *o,
                           const char *name, json_t **errors)
{
  size_t *lines = NULL;
  json_t *doc = NULL;
  *errors = NULL;
  json_t *vals = api_rig_csv_parse(text, len, o, &lines, errors);
  if (vals) {
    size_t n = json_array_size(json_object_get(vals, "t"));
    json_t *res = api_parameter_set_resolve("rig_data", vals, NULL, errors);
    if (res)
      doc = json_pack("{s:s, s:s, s:o}", "kind", "rig_data", "name", name, "values", res);
    else if (*errors)
      annotate_lines(*errors, lines, n);
    json_decref(vals);
  }
  free(lines);
  if (!doc && *errors) {
    /* pointers relative to the values, as the server's /parameter-sets would name them */
    size_t i;
    json_t *e;
    json_array_foreach(*errors, i, e)
    {
      const char *ptr = json_string_value(json_object_get(e, "pointer"));
      if (ptr && strncmp(ptr, "/values", 7) != 0) {
        char buf[200];
        api_fmt(buf, sizeof buf, "/values%s", ptr);
        json_object_set_new(e, "pointer", json_string(buf));
      }
    }
  }
  if (!doc && !*errors)
    *errors = json_pack("[{s:s, s:s}]", "pointer", "", "message", "out of memory");
  return doc;
}

static void opt_error(json_t *errors, const char *name, const char *msg)
{
  char p[64];
  api_fmt(p, sizeof p, "/query/%s", name);
  json_array_append_new(errors, json_pack("{s:s, s:s}", "pointer", p, "message", msg));
}

json_t *api_rig_import_csv(const char *text, size_t len,
                           const char *(*opt)(void *ud, const char *name), void *ud,
                           json_t **errors)
{
  struct api_rig_csv_opts o = {.settle_cycles = -1};
  json_t *bad = json_array();
  const char *v;
  /* the options of two values each: the units and the sign convention */
  const struct {
    const char *name, *a, *b;
    const char **to;
  } words[] = {{"length", "m", "mm", &o.length},
               {"force", "N", "kN", &o.force},
               {"time", "s", "ms", &o.time},
               {"velocity_sign", "compression", "rebound", &o.velocity_sign}};
  for (size_t k = 0; k < sizeof words / sizeof words[0]; k++) {
    if ((v = opt(ud, words[k].name)) && !one_of(v, words[k].a, words[k].b)) {
      char msg[64];
      api_fmt(msg, sizeof msg, "%s must be %s or %s", words[k].name, words[k].a, words[k].b);
      opt_error(bad, words[k].name, msg);
    } else {
      *words[k].to = v;
    }
  }
  o.columns = opt(ud, "columns");
  o.name = opt(ud, "name");
  if ((v = opt(ud, "frequency"))) {
    char *e;
    o.frequency = strtod(v, &e);
    if (*e || !(o.frequency > 0) || !(o.frequency <= 1e4))
      opt_error(bad, "frequency", "frequency must be a number in (0, 10000] (Hz)");
  }
  if ((v = opt(ud, "settle_cycles"))) {
    char *e;
    long sc = strtol(v, &e, 10);
    if (*e || !*v || sc < 0 || sc > 100000)
      opt_error(bad, "settle_cycles", "settle_cycles must be an integer in [0, 100000]");
    o.settle_cycles = (int)sc;
  }
  if (o.name && (!*o.name || strlen(o.name) > 128))
    opt_error(bad, "name", "name must be 1 to 128 bytes");
  if (!bad || json_array_size(bad)) {
    *errors = bad ? bad : json_pack("[{s:s, s:s}]", "pointer", "", "message", "out of memory");
    return NULL;
  }
  json_decref(bad);
  return api_rig_import_doc(text, len, &o, o.name ? o.name : "rig record", errors);
}
