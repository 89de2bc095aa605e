/*
 * cli_file.c - the CLI's one way of reading a whole file (job documents, parameter sets, rig
 * CSV exports): "-" is stdin; files over CLI_MAX_JOB are refused.
 */
#include "cli.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

/* Job files and rig CSV files over 256 MiB are refused (the server caps a body at 8 MiB;
 * 1e6 rig rows of 4 long numbers fit). */
#define CLI_MAX_JOB (256u << 20)

char *cli_read_file(const char *path, const char *who, size_t *len, FILE *err)
{
  FILE *f = strcmp(path, "-") == 0 ? stdin : fopen(path, "rb");
  if (!f) {
    fprintf(err, "%s: %s: %s\n", who, path, strerror(errno));
    return NULL;
  }
  size_t cap = 1 << 16, n = 0;
  char *buf = malloc(cap);
  while (buf) {
    if (n == cap) {
      if (cap >= CLI_MAX_JOB) {
        fprintf(err, "%s: %s: over the %u MiB limit\n", who, path, CLI_MAX_JOB >> 20);
        free(buf);
        buf = NULL;
        break;
      }
      char *nb = realloc(buf, cap * 2);
      if (!nb) {
        free(buf);
        buf = NULL;
        break;
      }
      buf = nb;
      cap *= 2;
    }
    size_t r = fread(buf + n, 1, cap - n, f);
    n += r;
    if (r == 0) {
      if (ferror(f)) {
        fprintf(err, "%s: %s: read error\n", who, path);
        free(buf);
        buf = NULL;
      }
      break;
    }
  }
  if (f != stdin)
    fclose(f);
  *len = n;
  return buf;
}
