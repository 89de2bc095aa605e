/* hsu_err.c - the shared error type (see hsu_err.h). */
#include "hsu_err.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

int hsu_err_set(struct hsu_err *err, int code, const char *field, const char *fmt, ...)
{
  if (!err)
    return -1;
  memset(err, 0, sizeof *err);
  err->code = code;
  if (field)
    snprintf(err->field, sizeof err->field, "%s", field);
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(err->text, sizeof err->text, fmt, ap);
  va_end(ap);
  return -1;
}

void hsu_err_prefix(struct hsu_err *err, const char *prefix)
{
  if (!err || !prefix || !*prefix)
    return;
  char tmp[sizeof err->field];
  snprintf(tmp, sizeof tmp, "%s%s", prefix, err->field);
  memcpy(err->field, tmp, sizeof tmp);
}

int hsu_ptr_append(char *ptr, size_t size, const char *key)
{
  size_t n = strlen(ptr);
  if (n + 1 >= size)
    return -1;
  ptr[n++] = '/';
  const char *c = key;
  for (; *c && n + 3 < size; c++) { /* room for an escape and the NUL */
    if (*c == '~' || *c == '/') {
      ptr[n++] = '~';
      ptr[n++] = *c == '~' ? '0' : '1';
    } else {
      ptr[n++] = *c;
    }
  }
  ptr[n] = '\0';
  return *c ? -1 : 0;
}

const char *hsu_err_name(int code)
{
  switch (code) {
  case HSU_OK: return "ok";
  case HSU_E_INVALID: return "invalid_input";
  case HSU_E_LIMIT: return "limit_exceeded";
  case HSU_E_STROKE: return "stroke_exceeded";
  case HSU_E_PRESSURE: return "invalid_pressure";
  case HSU_E_SOLVER: return "solver_failure";
  case HSU_E_CANCELLED: return "cancelled";
  case HSU_E_TIMEOUT: return "timeout";
  case HSU_E_NOMEM: return "out_of_memory";
  default: return "internal";
  }
}
