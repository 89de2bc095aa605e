/*
 * api_text.c - the leaves of api/: the growing text buffer (api_buf_printf), snprintf that cuts
 * only at code-point boundaries (api_fmt, api_vfmt, api_clip), UTF-8 checks (RFC 3629) and CSV
 * cells (RFC 4180 quoting, shortest round-trip numbers). Depends on nothing else in api/.
 */
#include "api_internal.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void api_buf_printf(struct api_buf *b, const char *fmt, ...)
{
  if (b->failed)
    return;
  va_list ap;
  va_start(ap, fmt);
  va_list ap2;
  va_copy(ap2, ap);
  int n = vsnprintf(NULL, 0, fmt, ap);
  va_end(ap);
  if (n < 0) {
    b->failed = 1;
    va_end(ap2);
    return;
  }
  if (b->len + (size_t)n + 1 > b->cap) {
    size_t cap = b->cap ? b->cap : 1024;
    while (cap < b->len + (size_t)n + 1)
      cap *= 2;
    char *p = realloc(b->p, cap);
    if (!p) {
      b->failed = 1;
      va_end(ap2);
      return;
    }
    b->p = p;
    b->cap = cap;
  }
  vsnprintf(b->p + b->len, b->cap - b->len, fmt, ap2);
  va_end(ap2);
  b->len += (size_t)n;
}

/* The shortest %g form (up to 17 digits) that reads back to the same double: 0.04, not
 * 0.040000000000000001 (API.md's 2026-12-16 revision). */
void api_csv_number(struct api_buf *b, double x)
{
  char t[40];
  for (int prec = 1; prec <= 17; prec++) {
    snprintf(t, sizeof t, "%.*g", prec, x);
    if (prec == 17 || strtod(t, NULL) == x)
      break;
  }
  api_buf_printf(b, "%s", t);
}

void api_csv_value(struct api_buf *b, const json_t *v)
{
  if (json_is_real(v))
    api_csv_number(b, json_real_value(v));
  else if (json_is_integer(v))
    api_buf_printf(b, "%lld", (long long)json_integer_value(v));
  else if (json_is_true(v))
    api_buf_printf(b, "true");
  else if (json_is_false(v))
    api_buf_printf(b, "false");
  else if (json_is_string(v)) {
    /* RFC 4180 quoting */
    const char *s = json_string_value(v);
    if (strpbrk(s, ",\"\n\r")) {
      api_buf_printf(b, "\"");
      for (; *s; s++) {
        if (*s == '"')
          api_buf_printf(b, "\"\"");
        else
          api_buf_printf(b, "%c", *s);
      }
      api_buf_printf(b, "\"");
    } else {
      api_buf_printf(b, "%s", s);
    }
  }
}

void api_csv_names(struct api_buf *b, const char *const *names, int lead)
{
  for (int i = 0; names[i]; i++)
    api_buf_printf(b, "%s%s", i || lead ? "," : "", names[i]);
}

void api_csv_members(struct api_buf *b, const json_t *o, const char *const *names, int lead)
{
  for (int i = 0; names[i]; i++) {
    if (i || lead)
      api_buf_printf(b, ",");
    api_csv_value(b, json_object_get(o, names[i]));
  }
}

void api_csv_elements(struct api_buf *b, const json_t *o, const char *const *names, size_t k,
                      int lead)
{
  for (int i = 0; names[i]; i++) {
    if (i || lead)
      api_buf_printf(b, ",");
    api_csv_value(b, json_array_get(json_object_get(o, names[i]), k));
  }
}

void api_csv_columns(struct api_buf *b, const json_t *o, const char *const *names,
                     const char *length)
{
  api_csv_names(b, names, 0);
  api_buf_printf(b, "\n");
  size_t n = json_array_size(json_object_get(o, length));
  for (size_t k = 0; k < n; k++) {
    api_csv_elements(b, o, names, k, 0);
    api_buf_printf(b, "\n");
  }
}

/* ---- text cut at code-point boundaries */

/* Length of the valid UTF-8 sequence at s (RFC 3629: no overlong forms, no surrogates, at
 * most U+10FFFF), 0 if s does not start one. */
static size_t utf8_seq(const unsigned char *s)
{
  unsigned char c = s[0];
  if (c < 0x80)
    return 1;
  size_t n;
  unsigned char lo = 0x80, hi = 0xBF; /* range of the second byte */
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0)
      lo = 0xA0; /* overlong */
    else if (c == 0xED)
      hi = 0x9F; /* surrogates */
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0)
      lo = 0x90; /* overlong */
    else if (c == 0xF4)
      hi = 0x8F; /* above U+10FFFF */
  } else {
    return 0;
  }
  if (s[1] < lo || s[1] > hi)
    return 0; /* also stops at the terminating NUL */
  for (size_t i = 2; i < n; i++)
    if (s[i] < 0x80 || s[i] > 0xBF)
      return 0;
  return n;
}

size_t api_utf8_clean(char *s)
{
  if (!s)
    return 0;
  unsigned char *r = (unsigned char *)s, *w = r;
  while (*r) {
    size_t n = utf8_seq(r);
    if (n == 0) {
      r++; /* a byte of a cut character: dropped */
      continue;
    }
    if (w != r)
      memmove(w, r, n);
    w += n;
    r += n;
  }
  *w = '\0';
  return (size_t)(w - (unsigned char *)s);
}

int api_utf8_valid(const char *s)
{
  const unsigned char *p = (const unsigned char *)s;
  while (*p) {
    size_t n = utf8_seq(p);
    if (n == 0)
      return 0;
    p += n;
  }
  return 1;
}

int api_vfmt(char *out, size_t size, const char *fmt, va_list ap)
{
  if (size == 0)
    return 0;
  if (vsnprintf(out, size, fmt, ap) < 0)
    out[0] = '\0';
  return (int)api_utf8_clean(out);
}

int api_fmt(char *out, size_t size, const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  int n = api_vfmt(out, size, fmt, ap);
  va_end(ap);
  return n;
}

void api_list_add(char *list, size_t size, const char *name, const char *quote)
{
  size_t l = strlen(list);
  api_fmt(list + l, size - l, "%s%s%s%s", l ? ", " : "", quote, name, quote);
}

const char *api_clip(char *out, size_t size, const char *s)
{
  size_t n = strlen(s ? s : "");
  if (n < size) {
    memcpy(out, s ? s : "", n + 1);
    return out;
  }
  api_fmt(out, size - 3, "%s", s); /* size > 3 (API_CLIP_MAX) */
  strcat(out, "...");
  return out;
}
