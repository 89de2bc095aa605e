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

/* Lines of one kind of fault: how many, the sample index of the first, the first
 * CSV_LIST_LINES line numbers as text. */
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

/* The reader's state while it walks the file. */
struct csv {
  json_t *errs;                /* the errors found, in order */
  double *col[NCOL];           /* the selected columns, n samples each (cap allocated) */
  size_t *line_of;             /* line number (1-based) of each sample */
  size_t n, cap;
  int map[NCOL];               /* cell index of each column, -1 = not selected */
  int have_map, header_done;   /* columns known; first non-comment line seen */
  int by_name, ncols_given;    /* --columns gave names (resolved by the header); how many */
  char names_given[NCOL][64];  /* --columns entries, trimmed */
  char sep;                    /* cell separator, detected on the first non-comment line */
  struct badlist bad[NCOL];    /* cells that are not numbers, per column */
  struct badlist shorts;       /* rows with too few cells */
};

/* --columns "t,z,force[,velocity]" (names or 1-based numbers) into cs. 0, or -1 with an
 * error added. */
static int csv_columns(struct csv *cs, const char *columns)
{
  const char *p = columns;
  while (*p && cs->ncols_given < NCOL) {
    char *name = cs->names_given[cs->ncols_given];
    const char *q = strchr(p, ',');
    size_t l = q ? (size_t)(q - p) : strlen(p);
    if (l >= sizeof cs->names_given[0])
      l = sizeof cs->names_given[0] - 1;
    memcpy(name, p, l);
    name[l] = '\0';
    char *nm = name;
    trim(&nm);
    memmove(name, nm, strlen(nm) + 1);
    char *end;
    long k = strtol(name, &end, 10);
    if (*end == '\0' && end != name) {
      if (k < 1 || k > CSV_MAX_CELLS) {
        err_add(cs->errs, "/columns", "column number %ld out of 1..%d", k, CSV_MAX_CELLS);
        return -1;
      }
      cs->map[cs->ncols_given] = (int)k - 1;
    } else {
      cs->by_name = 1;
    }
    cs->ncols_given++;
    if (!q)
      break;
    p = q + 1;
  }
  if (cs->ncols_given < 3) {
    err_add(cs->errs, "/columns", "columns lists %d entries; give t,z,force[,velocity]",
            cs->ncols_given);
    return -1;
  }
  cs->have_map = !cs->by_name;
  return 0;
}

/* The first non-comment line c (line number line): a header when a cell is not a number,
 * which then maps the columns. 1 = it was the header, 0 = it is data, -1 = error added. */
static int csv_first_line(struct csv *cs, const struct cells *c, size_t line)
{
  int numeric = 1;
  double dummy;
  for (int i = 0; i < c->n; i++)
    if (parse_number(c->c[i], &dummy) < 0 && strcasecmp(c->c[i], "nan") != 0)
      numeric = 0;
  if (!numeric) {
    if (cs->by_name) {
      for (int k = 0; k < cs->ncols_given; k++) {
        if (cs->map[k] >= 0)
          continue;
        for (int i = 0; i < c->n; i++)
          if (strcasecmp(c->c[i], cs->names_given[k]) == 0)
            cs->map[k] = i;
        if (cs->map[k] < 0)
          err_add(cs->errs, "/columns", "line %zu: no column named \"%s\" in the header", line,
                  cs->names_given[k]);
      }
    } else if (!cs->have_map) {
      for (int i = 0; i < c->n; i++) {
        int k = header_column(c->c[i]);
        if (k >= 0 && cs->map[k] < 0)
          cs->map[k] = i;
      }
      for (int k = 0; k < 3; k++)
        if (cs->map[k] < 0)
          err_add(cs->errs, "/columns",
                  "line %zu: no %s column recognised in the header; name it or give "
                  "--columns t,z,force",
                  line, col_names[k]);
    }
    if (json_array_size(cs->errs))
      return -1;
    cs->have_map = 1;
    return 1;
  }
  if (cs->by_name) {
    err_add(cs->errs, "/columns", "columns are given by name but the file has no header");
    return -1;
  }
  if (!cs->have_map)
    cs->map[COL_T] = 0, cs->map[COL_Z] = 1, cs->map[COL_F] = 2;
  cs->have_map = 1;
  return 0;
}

/* Room for one more sample (line number line). 0, or -1 with an error added. */
static int csv_grow(struct csv *cs, size_t line)
{
  if (cs->n < cs->cap)
    return 0;
  size_t nc = cs->cap ? 2 * cs->cap : 1024;
  if (nc > (size_t)API_MAX_HSU_RECORD + 1)
    nc = (size_t)API_MAX_HSU_RECORD + 1;
  if (cs->n >= nc) {
    err_add(cs->errs, "", "line %zu: more than %d samples", line, API_MAX_HSU_RECORD);
    return -1;
  }
  for (int k = 0; k < NCOL; k++) {
    double *q = realloc(cs->col[k], nc * sizeof *q);
    if (!q) {
      err_add(cs->errs, "", "out of memory reading the CSV");
      return -1;
    }
    cs->col[k] = q;
  }
  size_t *lq = realloc(cs->line_of, nc * sizeof *lq);
  if (!lq) {
    err_add(cs->errs, "", "out of memory reading the CSV");
    return -1;
  }
  cs->line_of = lq;
  cs->cap = nc;
  return 0;
}

/* One data row: its selected cells into the columns, faults into the bad lists. */
static void csv_row(struct csv *cs, const struct cells *c, size_t line)
{
  int need = 0;
  for (int k = 0; k < NCOL; k++)
    if (cs->map[k] + 1 > need)
      need = cs->map[k] + 1;
  if (c->n < need) {
    bad_add(&cs->shorts, line, cs->n);
  } else {
    for (int k = 0; k < NCOL; k++) {
      if (cs->map[k] < 0)
        continue;
      if (parse_number(c->c[cs->map[k]], &cs->col[k][cs->n]) < 0)
        bad_add(&cs->bad[k], line, cs->n);
    }
  }
  cs->line_of[cs->n] = line;
  cs->n++;
}

/* Walks the lines of text. 0, or -1 with an error added (a fault that stops the reading). */
static int csv_read(struct csv *cs, const char *text, size_t len)
{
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
    if (!cs->sep)
      cs->sep = detect_sep(s, l);
    struct cells c;
    int rc = split(s, l, cs->sep, &c);
    if (rc < 0)
      err_add(cs->errs, "", "line %zu: more than %d cells, or out of memory", line,
              CSV_MAX_CELLS);
    else if (!cs->header_done) {
      cs->header_done = 1;
      rc = csv_first_line(cs, &c, line);
    }
    if (rc == 0 && (rc = csv_grow(cs, line)) == 0)
      csv_row(cs, &c, line);
    free(c.buf);
    if (rc < 0)
      return -1;
  }
  return 0;
}

/* The faults of the rows, one error per kind and column. */
static void csv_report(struct csv *cs)
{
  const struct badlist *sh = &cs->shorts;
  if (sh->count) {
    char ptr[48];
    api_fmt(ptr, sizeof ptr, "/t/%zu", sh->first_sample);
    err_add(cs->errs, ptr, "line%s %s%s: too few cells (%zu row%s)", sh->count > 1 ? "s" : "",
            sh->lines, sh->count > CSV_LIST_LINES ? ", ..." : "", sh->count,
            sh->count > 1 ? "s" : "");
  }
  for (int k = 0; k < NCOL; k++) {
    const struct badlist *b = &cs->bad[k];
    if (!b->count)
      continue;
    char ptr[48];
    api_fmt(ptr, sizeof ptr, "/%s/%zu", col_names[k], b->first_sample);
    if (b->count == cs->n)
      err_add(cs->errs, ptr, "%s has no number at all: every one of the %zu rows is empty, NaN "
              "or not a number", col_names[k], cs->n);
    else
      err_add(cs->errs, ptr,
              "%s is empty, NaN or not a number at line%s %s%s (%zu row%s); rows are not "
              "interpolated: repair or cut the record",
              col_names[k], b->count > 1 ? "s" : "", b->lines,
              b->count > CSV_LIST_LINES ? ", ..." : "", b->count, b->count > 1 ? "s" : "");
  }
  if (cs->n == 0)
    err_add(cs->errs, "/t", "the file holds no data rows");
}

/* The rig_data values of the columns read and the options o (may be NULL). New reference,
 * or NULL when out of memory. */
static json_t *csv_values(const struct csv *cs, const struct api_rig_csv_opts *o)
{
  json_t *vals = json_object();
  if (!vals)
    return NULL;
  if (o && o->name)
    json_object_set_new(vals, "name", json_string(o->name));
  for (int k = 0; k < NCOL; k++)
    if (cs->map[k] >= 0)
      json_object_set_new(vals, col_names[k], api_real_array(cs->col[k], cs->n));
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
  return vals;
}

json_t *api_rig_csv_parse(const char *text, size_t len, const struct api_rig_csv_opts *o,
                          size_t **lines_out, json_t **errors)
{
  struct csv cs;
  memset(&cs, 0, sizeof cs);
  for (int k = 0; k < NCOL; k++)
    cs.map[k] = -1;
  json_t *vals = NULL;
  if (lines_out)
    *lines_out = NULL;
  if (errors)
    *errors = NULL;
  cs.errs = json_array();
  if (!cs.errs)
    return NULL;
  if (o && o->columns && csv_columns(&cs, o->columns) != 0)
    goto out;
  if (csv_read(&cs, text, len) != 0)
    goto out;
  csv_report(&cs);
  if (json_array_size(cs.errs))
    goto out;
  vals = csv_values(&cs, o);
out:
  for (int k = 0; k < NCOL; k++)
    free(cs.col[k]);
  if (vals) {
    json_decref(cs.errs);
    if (lines_out)
      *lines_out = cs.line_of;
    else
      free(cs.line_of);
    return vals;
  }
  free(cs.line_of);
  if (errors)
    *errors = cs.errs;
  else
    json_decref(cs.errs);
  return NULL;
}
