/*
 * api_ctx.c - what the field tables' checks need besides the resolver: the error list of a
 * resolution (api_ctx_error, api_ctx_nerr), JSON Pointers of members (RFC 6901) and the
 * lookup of a field or a variant in a table. Depends only on api_text.c (and core's
 * sim_ptr_append), so the tables and the resolver both build on it.
 */
#include "api_internal.h"

#include <stdarg.h>
#include <string.h>

void api_ctx_error(struct api_ctx *ctx, const char *ptr, const char *fmt, ...)
{
  char msg[400], where[API_PTR_MAX];
  va_list ap;
  va_start(ap, fmt);
  api_vfmt(msg, sizeof msg, fmt, ap);
  va_end(ap);
  api_fmt(where, sizeof where, "%s", ptr ? ptr : "");
  json_t *e = json_pack("{s:s, s:s}", "pointer", where, "message", msg);
  if (!e) /* never drop an error: a fixed one in its place */
    e = json_pack("{s:s, s:s}", "pointer", "", "message",
                  "invalid input (the error message could not be built)");
  if (!e || json_array_append_new(ctx->errors, e) < 0)
    ctx->lost++; /* out of memory: still counted, so the resolution fails */
}

size_t api_ctx_nerr(const struct api_ctx *ctx)
{
  return json_array_size(ctx->errors) + ctx->lost;
}

/* JSON Pointer of member `key` under `ptr` (RFC 6901 escaping), cut at a code-point boundary
 * when it does not fit. */
void api_ptr_member(char *out, size_t size, const char *ptr, const char *key)
{
  if (size == 0)
    return;
  api_fmt(out, size, "%s", ptr);
  sim_ptr_append(out, size, key);
  api_utf8_clean(out);
}

const struct api_field *api_field_find(const struct api_field *fields, const char *name)
{
  if (!name)
    return NULL;
  for (const struct api_field *f = fields; f && f->name; f++)
    if (strcmp(f->name, name) == 0)
      return f;
  return NULL;
}

const struct api_variant *api_variant_find(const struct api_object *o, const char *type)
{
  if (!type)
    return NULL;
  for (const struct api_variant *v = o->variants; v && v->type; v++)
    if (strcmp(v->type, type) == 0)
      return v;
  return NULL;
}

const char *api_type_name(const json_t *v, int integers)
{
  switch (json_typeof(v)) {
  case JSON_OBJECT: return "an object";
  case JSON_ARRAY: return "an array";
  case JSON_STRING: return "a string";
  case JSON_INTEGER: return integers ? "an integer" : "a number";
  case JSON_REAL: return "a number";
  case JSON_TRUE:
  case JSON_FALSE: return "a boolean";
  default: return "null";
  }
}
