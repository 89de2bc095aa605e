/* sim_err.c - the shared error type (see sim_err.h). */
#include "sim_err.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

int sim_err_set(struct sim_err *err, int code, const char *field, const char *fmt, ...)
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

void sim_err_prefix(struct sim_err *err, const char *prefix)
{
  if (!err || !prefix || !*prefix)
    return;
  char tmp[sizeof err->field];
  snprintf(tmp, sizeof tmp, "%s%s", prefix, err->field);
  memcpy(err->field, tmp, sizeof tmp);
}

int sim_ptr_append(char *ptr, size_t size, const char *key)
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

const char *sim_err_name(int code)
{
  switch (code) {
  case SIM_OK: return "ok";
  case SIM_E_INVALID: return "invalid_input";
  case SIM_E_LIMIT: return "limit_exceeded";
  case SIM_E_STROKE: return "stroke_exceeded";
  case SIM_E_PRESSURE: return "invalid_pressure";
  case SIM_E_SOLVER: return "solver_failure";
  case SIM_E_CANCELLED: return "cancelled";
  case SIM_E_TIMEOUT: return "timeout";
  case SIM_E_NOMEM: return "out_of_memory";
  default: return "internal";
  }
}
