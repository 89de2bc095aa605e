/*
 * api_rig_csv.c - a rig's CSV export to rig_data values (api_rig.h).
 *
 * Format (docs/parts/rig.md): one sample per line; cells separated by ',', ';', tab or runs of
 * spaces (the separator most frequent in the first non-comment line); '.' as the decimal
 * point; lines starting with '#' and blank lines ignored. The first non-comment line is a
 * header when one of its cells is not a number. Columns: by --columns (header names or 1-based
 * numbers, in the order t,z,force[,velocity]), else by header names
 *   t: t, time;  z: z, x, s, disp, displacement, position, pos, stroke, travel;
 *   force: f, force, load;  velocity: v, vel, velocity, speed
 * (case-insensitive, after cutting the cell at its first character that is not a letter, digit
 * or '_' and dropping a unit suffix such as _mm or _kn), else by position 1, 2, 3.
 * A selected cell that is empty, NaN, infinite or not a number is an error naming its line;
 * nothing is interpolated. Values stay in the file's units: the rig_data resolution converts.
 */
#include "api_rig.h"

#include <ctype.h>
#include <stdarg.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#define CSV_MAX_CELLS 256   /* cells per line */
#define CSV_LIST_LINES 10   /* offending lines listed per column in one message */

enum { COL_T, COL_Z, COL_F, COL_V, NCOL };
static const char *const col_names[NCOL] = {"t", "z", "force", "velocity"};

/* A line split into cells (pointers into a private copy of the line). */
struct cells {
  char *buf;
  char *c[CSV_MAX_CELLS];
  int n;
};

static void trim(char **s)
{
  char *a = *s;
  while (*a == ' ' || *a == '\t')
    a++;
  char *e = a + strlen(a);
  while (e > a && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r'))
    *--e = '\0';
  *s = a;
}

/* sep: ',', ';', '\t' or ' ' (runs of blanks). Returns 0 or -1 (too many cells / memory). */
static int split(const char *line, size_t len, char sep, struct cells *out)
{
  out->buf = malloc(len + 1);
  out->n = 0;
  if (!out->buf)
    return -1;
  memcpy(out->buf, line, len);
  out->buf[len] = '\0';
  char *p = out->buf;
  if (sep == ' ') {
    for (;;) {
      while (*p == ' ' || *p == '\t' || *p == '\r')
        p++;
      if (!*p)
        break;
      if (out->n == CSV_MAX_CELLS)
        return -1;
      out->c[out->n++] = p;
      while (*p && *p != ' ' && *p != '\t' && *p != '\r')
        p++;
      if (*p)
        *p++ = '\0';
    }
    return 0;
  }
  for (;;) {
    if (out->n == CSV_MAX_CELLS)
      return -1;
    char *q = strchr(p, sep);
    if (q)
      *q = '\0';
    char *cell = p;
    trim(&cell);
    /* a quoted header cell: drop the quotes */
    size_t l = strlen(cell);
    if (l >= 2 && cell[0] == '"' && cell[l - 1] == '"') {
      cell[l - 1] = '\0';
      cell++;
    }
    out->c[out->n++] = cell;
    if (!q)
      break;
    p = q + 1;
  }
  return 0;
}

/* A finite number filling the whole cell. */
static int parse_number(const char *s, double *v)
{
  if (!*s)
    return -1;
  char *end;
  errno = 0;
  double x = strtod(s, &end);
  while (*end == ' ')
    end++;
  if (*end || end == s || errno == ERANGE || !isfinite(x))
    return -1;
  *v = x;
  return 0;
}

static char detect_sep(const char *line, size_t len)
{
  size_t n[3] = {0, 0, 0};
  for (size_t i = 0; i < len; i++)
    n[0] += line[i] == ',', n[1] += line[i] == ';', n[2] += line[i] == '\t';
  if (!n[0] && !n[1] && !n[2])
    return ' ';
  if (n[2] >= n[0] && n[2] >= n[1])
    return '\t';
  return n[1] > n[0] ? ';' : ',';
}

/* Header cell to a column (COL_*), or -1. */
static int header_column(const char *cell)
{
  char w[64];
  size_t k = 0;
  for (const char *c = cell; *c && k + 1 < sizeof w; c++) {
    if (!(isalnum((unsigned char)*c) || *c == '_'))
      break;
    w[k++] = (char)tolower((unsigned char)*c);
  }
  w[k] = '\0';
  static const char *const suffixes[] = {"_mm", "_m", "_ms", "_s", "_kn", "_n", "_mps", NULL};
  for (int i = 0; suffixes[i]; i++) {
    size_t ls = strlen(suffixes[i]);
    if (k > ls && strcmp(w + k - ls, suffixes[i]) == 0) {
      w[k - ls] = '\0';
      break;
    }
  }
  static const char *const names_t[] = {"t", "time", NULL};
  static const char *const names_z[] = {"z", "x", "s", "disp", "displacement", "position",
                                        "pos", "stroke", "travel", NULL};
  static const char *const names_f[] = {"f", "force", "load", NULL};
  static const char *const names_v[] = {"v", "vel", "velocity", "speed", NULL};
  static const char *const *const lists[NCOL] = {names_t, names_z, names_f, names_v};
  for (int c = 0; c < NCOL; c++)
    for (int i = 0; lists[c][i]; i++)
      if (strcmp(w, lists[c][i]) == 0)
        return c;
  return -1;
}

struct badlist {
  size_t count, first_sample;
  char lines[160];
};

static void bad_add(struct badlist *b, size_t line, size_t sample)
{
  if (b->count == 0)
    b->first_sample = sample;
  if (b->count < CSV_LIST_LINES) {
    size_t l = strlen(b->lines);
    api_fmt(b->lines + l, sizeof b->lines - l, "%s%zu", b->count ? ", " : "", line);
  }
  b->count++;
}

static void err_add(json_t *errs, const char *ptr, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void err_add(json_t *errs, const char *ptr, const char *fmt, ...)
{
  char msg[400];
  va_list ap;
  va_start(ap, fmt);
  api_vfmt(msg, sizeof msg, fmt, ap); /* CSV text is not checked UTF-8: cleaned here */
  va_end(ap);
  json_t *e = json_pack("{s:s, s:s}", "pointer", ptr, "message", msg);
  if (!e) /* never drop an error */
    e = json_pack("{s:s, s:s}", "pointer", "", "message", "invalid CSV (the message could not be built)");
  json_array_append_new(errs, e);
}

json_t *api_rig_csv_parse(const char *text, size_t len, const struct api_rig_csv_opts *o,
                          size_t **lines_out, json_t **errors)
{
  json_t *errs = json_array();
  json_t *vals = NULL;
  double *col[NCOL] = {NULL, NULL, NULL, NULL};
  size_t *line_of = NULL;
  size_t n = 0, cap = 0;
  int map[NCOL] = {-1, -1, -1, -1};
  int have_map = 0, header_done = 0;
  char sep = 0;
  struct badlist bad[NCOL];
  memset(bad, 0, sizeof bad);
  size_t short_count = 0, short_first = 0;
  char short_lines[160] = "";
  if (lines_out)
    *lines_out = NULL;
  if (errors)
    *errors = NULL;
  if (!errs)
    return NULL;

  /* explicit columns */
  char names_given[NCOL][64];
  int by_name = 0, ncols_given = 0;
  if (o && o->columns) {
    const char *p = o->columns;
    while (*p && ncols_given < NCOL) {
      const char *q = strchr(p, ',');
      size_t l = q ? (size_t)(q - p) : strlen(p);
      if (l >= sizeof names_given[0])
        l = sizeof names_given[0] - 1;
      memcpy(names_given[ncols_given], p, l);
      names_given[ncols_given][l] = '\0';
      char *nm = names_given[ncols_given];
      trim(&nm);
      memmove(names_given[ncols_given], nm, strlen(nm) + 1);
      char *end;
      long k = strtol(names_given[ncols_given], &end, 10);
      if (*end == '\0' && end != names_given[ncols_given]) {
        if (k < 1 || k > CSV_MAX_CELLS) {
          err_add(errs, "/columns", "column number %ld out of 1..%d", k, CSV_MAX_CELLS);
          goto fail;
        }
        map[ncols_given] = (int)k - 1;
      } else {
        by_name = 1;
      }
      ncols_given++;
      if (!q)
        break;
      p = q + 1;
    }
    if (ncols_given < 3) {
      err_add(errs, "/columns", "columns lists %d entries; give t,z,force[,velocity]",
              ncols_given);
      goto fail;
    }
    have_map = !by_name;
  }

  size_t line = 0;
  const char *p = text, *end = text + len;
  while (p < end) {
    const char *nl = memchr(p, '\n', (size_t)(end - p));
    const char *le = nl ? nl : end;
    line++;
    const char *s = p;
    p = nl ? nl + 1 : end;
    while (s < le && (*s == ' ' || *s == '\t' || *s == '\r'))
      s++;
    if (s == le || *s == '#')
      continue;
    size_t l = (size_t)(le - s);
    if (!sep)
      sep = detect_sep(s, l);
    struct cells c;
    if (split(s, l, sep, &c) < 0) {
      free(c.buf);
      err_add(errs, "", "line %zu: more than %d cells, or out of memory", line, CSV_MAX_CELLS);
      goto fail;
    }
    if (!header_done) {
      header_done = 1;
      int numeric = 1;
      double dummy;
      for (int i = 0; i < c.n; i++)
        if (parse_number(c.c[i], &dummy) < 0 && strcasecmp(c.c[i], "nan") != 0)
          numeric = 0;
      if (!numeric) {
        /* header line */
        if (by_name) {
          for (int k = 0; k < ncols_given; k++) {
            if (map[k] >= 0)
              continue;
            for (int i = 0; i < c.n; i++)
              if (strcasecmp(c.c[i], names_given[k]) == 0)
                map[k] = i;
            if (map[k] < 0)
              err_add(errs, "/columns", "line %zu: no column named \"%s\" in the header",
                      line, names_given[k]);
          }
        } else if (!have_map) {
          for (int i = 0; i < c.n; i++) {
            int k = header_column(c.c[i]);
            if (k >= 0 && map[k] < 0)
              map[k] = i;
          }
          for (int k = 0; k < 3; k++)
            if (map[k] < 0)
              err_add(errs, "/columns",
                      "line %zu: no %s column recognised in the header; name it or give "
                      "--columns t,z,force",
                      line, col_names[k]);
        }
        free(c.buf);
        if (json_array_size(errs))
          goto fail;
        have_map = 1;
        continue;
      }
      if (by_name) {
        free(c.buf);
        err_add(errs, "/columns", "columns are given by name but the file has no header");
        goto fail;
      }
      if (!have_map)
        map[COL_T] = 0, map[COL_Z] = 1, map[COL_F] = 2;
      have_map = 1;
    }
    if (n == cap) {
      size_t nc = cap ? 2 * cap : 1024;
      if (nc > (size_t)API_MAX_HSU_RECORD + 1)
        nc = (size_t)API_MAX_HSU_RECORD + 1;
      if (n >= nc) {
        free(c.buf);
        err_add(errs, "", "line %zu: more than %d samples", line, API_MAX_HSU_RECORD);
        goto fail;
      }
      for (int k = 0; k < NCOL; k++) {
        double *q = realloc(col[k], nc * sizeof *q);
        if (!q) {
          free(c.buf);
          err_add(errs, "", "out of memory reading the CSV");
          goto fail;
        }
        col[k] = q;
      }
      size_t *lq = realloc(line_of, nc * sizeof *lq);
      if (!lq) {
        free(c.buf);
        err_add(errs, "", "out of memory reading the CSV");
        goto fail;
      }
      line_of = lq;
      cap = nc;
    }
    int need = 0;
    for (int k = 0; k < NCOL; k++)
      if (map[k] + 1 > need)
        need = map[k] + 1;
    if (c.n < need) {
      if (!short_count)
        short_first = n;
      if (short_count < CSV_LIST_LINES) {
        size_t sl = strlen(short_lines);
        api_fmt(short_lines + sl, sizeof short_lines - sl, "%s%zu", short_count ? ", " : "",
                 line);
      }
      short_count++;
    } else {
      for (int k = 0; k < NCOL; k++) {
        if (map[k] < 0)
          continue;
        if (parse_number(c.c[map[k]], &col[k][n]) < 0)
          bad_add(&bad[k], line, n);
      }
    }
    line_of[n] = line;
    n++;
    free(c.buf);
  }
  if (short_count) {
    char ptr[48];
    api_fmt(ptr, sizeof ptr, "/t/%zu", short_first);
    err_add(errs, ptr, "line%s %s%s: too few cells (%zu row%s)", short_count > 1 ? "s" : "",
            short_lines, short_count > CSV_LIST_LINES ? ", ..." : "", short_count,
            short_count > 1 ? "s" : "");
  }
  for (int k = 0; k < NCOL; k++)
    if (bad[k].count) {
      char ptr[48];
      api_fmt(ptr, sizeof ptr, "/%s/%zu", col_names[k], bad[k].first_sample);
      if (bad[k].count == n)
        err_add(errs, ptr, "%s has no number at all: every one of the %zu rows is empty, NaN "
                "or not a number", col_names[k], n);
      else
        err_add(errs, ptr,
                "%s is empty, NaN or not a number at line%s %s%s (%zu row%s); rows are not "
                "interpolated: repair or cut the record",
                col_names[k], bad[k].count > 1 ? "s" : "", bad[k].lines,
                bad[k].count > CSV_LIST_LINES ? ", ..." : "", bad[k].count,
                bad[k].count > 1 ? "s" : "");
    }
  if (n == 0)
    err_add(errs, "/t", "the file holds no data rows");
  if (json_array_size(errs))
    goto fail;

  vals = json_object();
  if (!vals)
    goto fail;
  if (o && o->name)
    json_object_set_new(vals, "name", json_string(o->name));
  for (int k = 0; k < NCOL; k++)
    if (map[k] >= 0)
      json_object_set_new(vals, col_names[k], api_real_array(col[k], n));
  if (o && o->frequency > 0)
    json_object_set_new(vals, "frequency", json_real(o->frequency));
  if (o && o->settle_cycles >= 0)
    json_object_set_new(vals, "settle_cycles", json_integer(o->settle_cycles));
  json_object_set_new(vals, "data_units",
                      json_pack("{s:s, s:s, s:s}", "length", o && o->length ? o->length : "m",
                                "force", o && o->force ? o->force : "N", "time",
                                o && o->time ? o->time : "s"));
  json_object_set_new(vals, "velocity_sign",
                      json_string(o && o->velocity_sign ? o->velocity_sign : "compression"));
  for (int k = 0; k < NCOL; k++)
    free(col[k]);
  json_decref(errs);
  if (lines_out)
    *lines_out = line_of;
  else
    free(line_of);
  return vals;
fail:
  for (int k = 0; k < NCOL; k++)
    free(col[k]);
  free(line_of);
  json_decref(vals);
  if (errors)
    *errors = errs;
  else
    json_decref(errs);
  return NULL;
}
