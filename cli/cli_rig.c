/*
 * cli_rig.c - `hsusim rig-import FILE.csv ...`: a rig's CSV export to a rig_data
 * parameter-set document {"kind": "rig_data", "name", "values"} (the body of
 * POST /parameter-sets), with the values resolved (api_rig_import_doc, api/api_rig_import.c).
 * Errors are printed as a problem document (status 400) whose messages name CSV lines.
 */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

#include "api.h"

static int usage(FILE *err)
{
  fprintf(err,
          "usage: hsusim rig-import FILE.csv|- [--length m|mm] [--force N|kN] [--time s|ms]\n"
          "         [--velocity-sign compression|rebound] [--columns t,z,force[,velocity]]\n"
          "         [--name NAME] [--frequency HZ] [--settle-cycles N]\n"
          "Prints a rig_data parameter set (SI units, z and force positive in compression).\n");
  return 2;
}

static int one_of(const char *v, const char *a, const char *b)
{
  return v && (strcmp(v, a) == 0 || strcmp(v, b) == 0);
}

int cli_rig_import(int argc, char **argv, FILE *out, FILE *err)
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
  char *text = cli_read_file(path, "hsusim rig-import", &len, err);
  if (!text)
    return 2;
  json_t *errors = NULL;
  const char *slash = strrchr(path, '/');
  const char *name = o.name ? o.name : slash ? slash + 1 : path;
  json_t *doc = api_rig_import_doc(text, len, &o, name, &errors);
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
