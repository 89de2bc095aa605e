/*
 * api_doc.c - documents out: RFC 9457 problem documents, the one error-code -> HTTP status
 * table, and the JSON text both doors write (api_dumps).
 *
 * Problem type URIs are URNs "urn:hsusim:problem:<error>" with <error> the machine-readable
 * name of sim_err_name() (stroke_exceeded, invalid_pressure, solver_failure, cancelled,
 * timeout, invalid_input, limit_exceeded, out_of_memory, internal).
 */
#include "api_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The one table: error code -> HTTP status and problem title. */
static const struct {
  int code;
  int status;
  const char *title;
} err_table[] = {
    {SIM_E_INVALID, 400, "Invalid input"},
    {SIM_E_LIMIT, 400, "Input over a size limit"},
    {SIM_E_STROKE, 422, "Stroke exceeded"},
    {SIM_E_PRESSURE, 422, "Invalid pressure"},
    {SIM_E_SOLVER, 422, "Solver failure"},
    {SIM_E_CANCELLED, 422, "Run cancelled"},
    {SIM_E_TIMEOUT, 422, "Run timed out"},
    {SIM_E_NOMEM, 503, "Out of memory"},
    {SIM_E_INTERNAL, 500, "Internal error"},
};

int api_err_status(int code)
{
  for (size_t i = 0; i < sizeof err_table / sizeof err_table[0]; i++)
    if (err_table[i].code == code)
      return err_table[i].status;
  return 500;
}

static const char *err_title(int code)
{
  for (size_t i = 0; i < sizeof err_table / sizeof err_table[0]; i++)
    if (err_table[i].code == code)
      return err_table[i].title;
  return "Internal error";
}

void api_problem_type(char *out, size_t size, const char *slug)
{
  api_fmt(out, size, "%s%s", strchr(slug, ':') ? "" : API_PROBLEM_URN, slug);
}

static json_t *problem(int code, const char *detail)
{
  char type[80];
  api_problem_type(type, sizeof type, sim_err_name(code));
  return json_pack("{s:s, s:s, s:i, s:s, s:s}", "type", type, "title", err_title(code),
                   "status", api_err_status(code), "detail", detail, "error",
                   sim_err_name(code));
}

json_t *api_problem_from_err(const struct sim_err *err)
{
  struct sim_err none = {.code = SIM_E_INTERNAL};
  if (!err || err->code == SIM_OK) {
    api_fmt(none.text, sizeof none.text, "the run failed without an error description");
    err = &none;
  }
  char detail[360], field[sizeof err->field], chamber[sizeof err->chamber];
  api_fmt(field, sizeof field, "%s", err->field); /* cut copies: may end mid-character */
  api_fmt(chamber, sizeof chamber, "%s", err->chamber);
  if (field[0])
    api_fmt(detail, sizeof detail, "%s: %s", field, err->text);
  else
    api_fmt(detail, sizeof detail, "%s", err->text);
  json_t *p = problem(err->code, detail);
  if (!p)
    return NULL;
  if (err->code == SIM_E_STROKE || err->code == SIM_E_PRESSURE || err->code == SIM_E_SOLVER)
    json_object_set_new(p, "time", api_real(err->time));
  if (chamber[0])
    json_object_set_new(p, "chamber", json_string(chamber));
  if (err->station > 0)
    json_object_set_new(p, "station", json_integer(err->station));
  if (field[0])
    json_object_set_new(p, "field", json_string(field));
  return p;
}

json_t *api_problem_of_code(const char *name, const json_t *members)
{
  int code = SIM_E_INTERNAL;
  for (int c = SIM_E_INVALID; c <= SIM_E_INTERNAL; c++)
    if (name && !strcmp(sim_err_name(c), name))
      code = c;
  const char *detail = json_string_value(json_object_get(members, "detail"));
  json_t *p = problem(code, detail ? detail : "");
  static const char *const extra[] = {"time", "chamber", "station", "field"}; /* from_err's order */
  for (size_t i = 0; p && i < sizeof extra / sizeof extra[0]; i++) {
    json_t *v = json_object_get(members, extra[i]);
    if (v && i == 0 && json_is_integer(v)) /* a time stored as 2.0 read back as 2 */
      json_object_set_new(p, extra[i], json_real((double)json_integer_value(v)));
    else if (v)
      json_object_set(p, extra[i], v);
  }
  return p;
}

json_t *api_problem_invalid(json_t *errors)
{
  if (!json_is_array(errors)) {
    json_decref(errors);
    errors = json_array();
  }
  size_t n = json_array_size(errors);
  char detail[400];
  const json_t *e0 = json_array_get(errors, 0);
  if (n == 0)
    api_fmt(detail, sizeof detail, "the inputs are invalid");
  else
  {
    const char *ep = json_string_value(json_object_get(e0, "pointer"));
    const char *em = json_string_value(json_object_get(e0, "message"));
    api_fmt(detail, sizeof detail, "%zu invalid input%s; first: %s: %s", n, n == 1 ? "" : "s",
            ep ? ep : "", em ? em : "");
  }
  json_t *p = problem(SIM_E_INVALID, detail);
  if (!p) /* never lost: the fixed text still says invalid */
    p = problem(SIM_E_INVALID, "the inputs are invalid");
  if (!p) {
    json_decref(errors);
    return NULL;
  }
  json_object_set_new(p, "errors", errors);
  return p;
}

char *api_dumps(const json_t *doc)
{
  return json_dumps(doc, JSON_COMPACT | JSON_REAL_PRECISION(17) | JSON_ENCODE_ANY);
}
