/*
 * test_api_schema.c - the generated JSON Schemas against the field tables they come from:
 * every field of every object of every process appears with its description, type, default,
 * limits and enum (so the schema cannot drift from validation), variant objects list every
 * variant, unknown members are closed off (additionalProperties false), the OGC dialect uses
 * only the keywords of OGC API - Processes' schema.yaml (OpenAPI 3.0 style, boolean
 * exclusiveMinimum) and the 2020-12 dialect numeric exclusive bounds. The process
 * descriptions carry every input. (Validity against the draft 2020-12 metaschema and against
 * OGC's process.yaml is checked with python3-jsonschema in tests/it_cli.sh.)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"
#include "api_internal.h"

#include "check.h"

static int fields_checked = 0;

/* OGC API - Processes 1.0 schema.yaml's keywords (it has additionalProperties: false). */
static const char *const ogc_keywords[] = {
    "title",     "multipleOf",  "maximum",     "exclusiveMaximum", "minimum",
    "exclusiveMinimum", "maxLength", "minLength", "pattern",     "maxItems",
    "minItems",  "uniqueItems", "maxProperties", "minProperties", "required",
    "enum",      "type",        "not",         "allOf",       "oneOf",
    "anyOf",     "items",       "properties",  "additionalProperties", "description",
    "format",    "default",     "nullable",    "readOnly",    "writeOnly",
    "example",   "deprecated",  "contentMediaType", "contentEncoding", "contentSchema",
    NULL};

static int is_ogc_keyword(const char *k)
{
  for (const char *const *p = ogc_keywords; *p; p++)
    if (strcmp(*p, k) == 0)
      return 1;
  return 0;
}

/* Recursively: only OGC keywords, boolean exclusive bounds (OGC) / numeric (2020-12). */
static void check_dialect(const json_t *s, int dialect, const char *path)
{
  if (!json_is_object(s))
    return;
  const char *k;
  json_t *v;
  json_object_foreach((json_t *)s, k, v)
  {
    if (dialect == API_SCHEMA_OGC)
      CHECK(is_ogc_keyword(k), "%s: keyword \"%s\" is not in OGC's schema dialect", path, k);
    if (strcmp(k, "exclusiveMinimum") == 0 || strcmp(k, "exclusiveMaximum") == 0)
      CHECK(dialect == API_SCHEMA_OGC ? json_is_boolean(v) : json_is_number(v),
            "%s: %s has the %s form", path, k, dialect == API_SCHEMA_OGC ? "boolean" : "numeric");
    char p[300];
    if (strcmp(k, "properties") == 0) {
      const char *pk;
      json_t *pv;
      json_object_foreach(v, pk, pv)
      {
        snprintf(p, sizeof p, "%s/%s", path, pk);
        check_dialect(pv, dialect, p);
      }
    } else if (json_is_array(v) && (strcmp(k, "anyOf") == 0 || strcmp(k, "oneOf") == 0)) {
      for (size_t i = 0; i < json_array_size(v); i++) {
        snprintf(p, sizeof p, "%s/%s/%zu", path, k, i);
        check_dialect(json_array_get(v, i), dialect, p);
      }
    } else if (strcmp(k, "items") == 0) {
      snprintf(p, sizeof p, "%s/items", path);
      check_dialect(v, dialect, p);
    }
  }
}

static double lower_bound(const json_t *s, int dialect, int *exclusive)
{
  const json_t *em = json_object_get(s, "exclusiveMinimum");
  if (dialect == API_SCHEMA_2020_12 && em) {
    *exclusive = 1;
    return json_number_value(em);
  }
  *exclusive = json_is_true(em);
  return json_number_value(json_object_get(s, "minimum"));
}

static double upper_bound(const json_t *s, int dialect, int *exclusive)
{
  const json_t *em = json_object_get(s, "exclusiveMaximum");
  if (dialect == API_SCHEMA_2020_12 && em) {
    *exclusive = 1;
    return json_number_value(em);
  }
  *exclusive = json_is_true(em);
  return json_number_value(json_object_get(s, "maximum"));
}

static void check_limits(const struct api_field *f, const json_t *s, int dialect,
                         const char *path)
{
  int ex_lo, ex_hi;
  double lo = lower_bound(s, dialect, &ex_lo), hi = upper_bound(s, dialect, &ex_hi);
  CHECK(lo == f->min && hi == f->max && ex_lo == !!(f->flags & API_MINX) &&
            ex_hi == !!(f->flags & API_MAXX),
        "%s: limits %g..%g (%d,%d) vs table %g..%g", path, lo, hi, ex_lo, ex_hi, f->min, f->max);
}

static void check_object(const struct api_object *o, const json_t *s, int dialect,
                         const char *path);

static void check_field(const struct api_field *f, const json_t *s, int dialect,
                        const char *path)
{
  fields_checked++;
  CHECK(json_is_object(s), "%s: no schema", path);
  if (!json_is_object(s))
    return;
  if (f->type != API_F_OBJECT)
    CHECK(json_is_string(json_object_get(s, "description")) &&
              strstr(json_string_value(json_object_get(s, "description")), f->desc),
          "%s: description", path);
  if (f->unit && strcmp(f->unit, "-") != 0)
    CHECK(strstr(json_string_value(json_object_get(s, "description")), f->unit),
          "%s: unit %s in the description", path, f->unit);
  if (f->def) {
    json_t *d = json_loads(f->def, JSON_DECODE_ANY, NULL);
    CHECK(d && json_equal(d, json_object_get(s, "default")), "%s: default %s", path, f->def);
    json_decref(d);
  }
  const char *type = json_string_value(json_object_get(s, "type"));
  switch (f->type) {
  case API_F_NUMBER:
  case API_F_INTEGER:
    CHECK(type && strcmp(type, f->type == API_F_NUMBER ? "number" : "integer") == 0, "%s: type",
          path);
    check_limits(f, s, dialect, path);
    break;
  case API_F_BOOLEAN: CHECK(type && strcmp(type, "boolean") == 0, "%s: boolean", path); break;
  case API_F_STRING: CHECK(type && strcmp(type, "string") == 0, "%s: string", path); break;
  case API_F_ENUM: {
    const json_t *e = json_object_get(s, "enum");
    size_t n = 0;
    for (const char *const *v = f->enums; *v; v++, n++)
      CHECK(strcmp(json_string_value(json_array_get(e, n)), *v) == 0, "%s: enum %s", path, *v);
    CHECK(json_array_size(e) == n, "%s: enum size", path);
    break;
  }
  case API_F_ARRAY:
    CHECK(type && strcmp(type, "array") == 0 &&
              json_integer_value(json_object_get(s, "maxItems")) == (json_int_t)f->max_items &&
              json_integer_value(json_object_get(s, "minItems")) == (json_int_t)f->min_items,
          "%s: array with its lengths", path);
    check_limits(f, json_object_get(s, "items"), dialect, path);
    break;
  case API_F_STATION: {
    const json_t *any = json_object_get(s, "anyOf");
    CHECK(json_array_size(any) == 2, "%s: number or per-station array", path);
    check_limits(f, json_array_get(any, 0), dialect, path);
    check_limits(f, json_object_get(json_array_get(any, 1), "items"), dialect, path);
    break;
  }
  case API_F_OBJECT: check_object(f->obj, s, dialect, path); break;
  case API_F_OBJECT_ARRAY:
    CHECK(type && strcmp(type, "array") == 0, "%s: array of objects", path);
    check_object(f->obj, json_object_get(s, "items"), dialect, path);
    break;
  case API_F_JSON: {
    /* the table's schema text, verbatim plus description and default */
    json_t *t = json_loads(f->schema, 0, NULL);
    const char *k;
    json_t *v;
    CHECK(t != NULL, "%s: the table's schema parses", path);
    json_object_foreach(t, k, v)
      CHECK(json_equal(v, json_object_get(s, k)), "%s: schema member %s as in the table", path, k);
    json_decref(t);
    break;
  }
  }
}

static void check_fields(const struct api_object *o, const struct api_field *fields,
                         const json_t *s, int dialect, const char *path)
{
  const json_t *props = json_object_get(s, "properties");
  CHECK(json_is_false(json_object_get(s, "additionalProperties")),
        "%s: unknown members refused", path);
  size_t n = 0;
  for (const struct api_field *f = fields; f->name; f++, n++) {
    char p[300];
    snprintf(p, sizeof p, "%s/%s", path, f->name);
    check_field(f, json_object_get(props, f->name), dialect, p);
  }
  size_t extra = (o->kind ? 2 : 0) + (o->variants ? 1 : 0);
  CHECK(json_object_size(props) == n + extra, "%s: %zu properties, table has %zu + %zu", path,
        json_object_size(props), n, extra);
  if (o->kind)
    CHECK(json_object_get(props, "preset") && json_object_get(props, "parameter_set"),
          "%s: preset and parameter_set", path);
}

static void check_object(const struct api_object *o, const json_t *s, int dialect,
                         const char *path)
{
  CHECK(json_is_object(s), "%s: object schema", path);
  if (!s)
    return;
  if (!o->variants) {
    check_fields(o, o->fields, s, dialect, path);
    return;
  }
  const json_t *any = json_object_get(s, "anyOf");
  size_t i = 0;
  for (const struct api_variant *v = o->variants; v->type; v++, i++) {
    const json_t *vs = json_array_get(any, i);
    const json_t *t = json_object_get(json_object_get(vs, "properties"), "type");
    CHECK(t && strcmp(json_string_value(json_array_get(json_object_get(t, "enum"), 0)), v->type) == 0,
          "%s: variant %zu is %s", path, i, v->type);
    char p[300];
    snprintf(p, sizeof p, "%s(%s)", path, v->type);
    check_fields(o, v->fields, vs, dialect, p);
  }
  CHECK(json_array_size(any) == i, "%s: %zu variants", path, i);
}

int main(void)
{
  const char *const *ids = api_process_ids();
  size_t np = 0;
  for (; ids[np]; np++) {
    const struct api_process *p = api_process_find(ids[np]);
    for (int dialect = 0; dialect < 2; dialect++) {
      json_t *s = api_input_schema(ids[np], dialect);
      CHECK(s, "%s: schema", ids[np]);
      if (!s)
        continue;
      if (dialect == API_SCHEMA_2020_12)
        CHECK(strcmp(json_string_value(json_object_get(s, "$schema")),
                     "https://json-schema.org/draft/2020-12/schema") == 0,
              "%s: $schema", ids[np]);
      else
        check_dialect(s, dialect, ids[np]);
      check_object(p->inputs, s, dialect, ids[np]);
      json_decref(s);
    }
    json_t *d = api_process_description(ids[np]);
    const json_t *in = json_object_get(d, "inputs");
    size_t n = 0;
    for (const struct api_field *f = p->inputs->fields; f->name; f++, n++) {
      const json_t *i = json_object_get(in, f->name);
      CHECK(i && json_object_get(i, "schema") && json_is_string(json_object_get(i, "description")),
            "%s: description input %s", ids[np], f->name);
      if (i)
        check_dialect(json_object_get(i, "schema"), API_SCHEMA_OGC, f->name);
    }
    CHECK(json_object_size(in) == n, "%s: every input described", ids[np]);
    CHECK(json_object_get(d, "outputs") && strcmp(json_string_value(json_object_get(d, "id")),
                                                  ids[np]) == 0,
          "%s: outputs, id", ids[np]);
    json_decref(d);
  }
  CHECK(np == 11, "the 11 processes of API.md implemented here, got %zu", np);
  CHECK(!api_input_schema("nope", 0) && !api_process_description("nope"), "unknown process");
  json_t *list = api_process_list();
  CHECK(json_array_size(list) == np, "process list");
  json_decref(list);
  char *md = api_fields_markdown_all();
  CHECK(md && strstr(md, "| `orifice_area` | number | m^2 | required | (0, 1] m^2 |") &&
            strstr(md, "#### process `ride-frequency-response`"),
        "markdown field tables");
  free(md);
  if (failures) {
    printf("%d check(s) failed (%d fields checked)\n", failures, fields_checked);
    return 1;
  }
  printf("test_api_schema: all checks passed (%d field schemas checked)\n", fields_checked);
  return 0;
}
