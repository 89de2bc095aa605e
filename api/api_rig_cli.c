/*
 * api_rig_cli.c - `hsusim rig-import FILE.csv ...`: a rig's CSV export to a rig_data
 * parameter-set document {"kind": "rig_data", "name", "values"} (the body of
 * POST /parameter-sets), with the values resolved: converted to SI and this project's signs
 * and checked as a record (api_rig.c). Errors are printed as a problem document (status 400)
 * whose messages name CSV lines. api_rig_import_csv() is the same import for hsusimd's
 * POST /parameter-sets with a text/csv body (options from the query string).
 */
#include "api_rig.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RIG_MAX_FILE (256u << 20) /* bytes of one CSV file: 1e6 rows of 4 long numbers fit */

static int usage(FILE *err)
{
  fprintf(err,
          "usage: hsusim rig-import FILE.csv|- [--length m|mm] [--force N|kN] [--time s|ms]\n"
          "         [--velocity-sign compression|rebound] [--columns t,z,force[,velocity]]\n"
          "         [--name NAME] [--frequency HZ] [--settle-cycles N]\n"
          "Prints a rig_data parameter set (SI units, z and force positive in compression).\n");
  return 2;
}

static char *read_all(const char *path, size_t *len, FILE *err)
{
  FILE *f = strcmp(path, "-") == 0 ? stdin : fopen(path, "rb");
  if (!f) {
    fprintf(err, "hsusim rig-import: cannot open %s\n", path);
    return NULL;
  }
  size_t cap = 1 << 16, n = 0;
  char *buf = malloc(cap);
  while (buf) {
    if (n == cap) {
      if (cap >= RIG_MAX_FILE) {
        fprintf(err, "hsusim rig-import: %s is larger than %u bytes\n", path, RIG_MAX_FILE);
        free(buf);
        buf = NULL;
        break;
      }
      char *b2 = realloc(buf, cap * 2);
      if (!b2) {
        free(buf);
        buf = NULL;
        break;
      }
      buf = b2;
      cap *= 2;
    }
    size_t r = fread(buf + n, 1, cap - n, f);
    n += r;
    if (r == 0)
      break;
  }
  if (f != stdin)
    fclose(f);
  *len = n;
  return buf;
}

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

/* The document {"kind": "rig_data", "name", "values"} of a CSV text, values resolved; or NULL
 * with *errors (pointers "/values/...", sample pointers annotated with their CSV line). */
static json_t *import_doc(const char *text, size_t len, const struct api_rig_csv_opts *o,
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
  if ((v = opt(ud, "length")) && !one_of(v, "m", "mm"))
    opt_error(bad, "length", "length must be m or mm");
  else
    o.length = v;
  if ((v = opt(ud, "force")) && !one_of(v, "N", "kN"))
    opt_error(bad, "force", "force must be N or kN");
  else
    o.force = v;
  if ((v = opt(ud, "time")) && !one_of(v, "s", "ms"))
    opt_error(bad, "time", "time must be s or ms");
  else
    o.time = v;
  if ((v = opt(ud, "velocity_sign")) && !one_of(v, "compression", "rebound"))
    opt_error(bad, "velocity_sign", "velocity_sign must be compression or rebound");
  else
    o.velocity_sign = v;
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
  return import_doc(text, len, &o, o.name ? o.name : "rig record", errors);
}

int api_rig_import_main(int argc, char **argv, FILE *out, FILE *err)
{
  struct api_rig_csv_opts o = {.settle_cycles = -1};
  const char *path = NULL;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    const char *v = i + 1 < argc ? argv[i + 1] : NULL;
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      usage(out);
      return 0;
    }
    if (a[0] == '-' && a[1] == '-') {
      if (!v)
        return usage(err);
      i++;
      if (strcmp(a, "--length") == 0 && one_of(v, "m", "mm"))
        o.length = v;
      else if (strcmp(a, "--force") == 0 && one_of(v, "N", "kN"))
        o.force = v;
      else if (strcmp(a, "--time") == 0 && one_of(v, "s", "ms"))
        o.time = v;
      else if (strcmp(a, "--velocity-sign") == 0 && one_of(v, "compression", "rebound"))
        o.velocity_sign = v;
      else if (strcmp(a, "--columns") == 0)
        o.columns = v;
      else if (strcmp(a, "--name") == 0)
        o.name = v;
      else if (strcmp(a, "--frequency") == 0) {
        char *e;
        o.frequency = strtod(v, &e);
        if (*e || !(o.frequency > 0)) {
          fprintf(err, "hsusim rig-import: --frequency needs a number > 0 (Hz)\n");
          return 2;
        }
      } else if (strcmp(a, "--settle-cycles") == 0) {
        char *e;
        long s = strtol(v, &e, 10);
        if (*e || s < 0 || s > 100000) {
          fprintf(err, "hsusim rig-import: --settle-cycles needs an integer >= 0\n");
          return 2;
        }
        o.settle_cycles = (int)s;
      } else {
        fprintf(err, "hsusim rig-import: bad option %s %s\n", a, v);
        return usage(err);
      }
    } else if (!path) {
      path = a;
    } else {
      return usage(err);
    }
  }
  if (!path)
    return usage(err);
  size_t len = 0;
  char *text = read_all(path, &len, err);
  if (!text)
    return 2;
  json_t *errors = NULL;
  const char *slash = strrchr(path, '/');
  const char *name = o.name ? o.name : slash ? slash + 1 : path;
  json_t *doc = import_doc(text, len, &o, name, &errors);
  free(text);
  int rc = 0;
  if (!doc) {
    size_t ne = json_array_size(errors);
    doc = api_problem_invalid(errors);
    errors = NULL;
    rc = 2;
    fprintf(err, "hsusim rig-import: %s: %zu error%s in the rig data\n", path, ne,
            ne == 1 ? "" : "s");
  }
  if (doc) {
    char *s = api_dumps(doc);
    if (s) {
      fprintf(out, "%s\n", s);
      free(s);
    }
    json_decref(doc);
  } else {
    rc = 1;
  }
  json_decref(errors);
  return rc;
}
