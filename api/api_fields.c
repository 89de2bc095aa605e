/*
 * api_fields.c - the field-table machinery: resolution (presets, parameter sets, overrides,
 * defaults), strict validation, JSON Schema and markdown generation, all from the tables of
 * api_tables.c (see api_internal.h).
 *
 * Resolution of an object `in` against table T with inherited base B (API.md "Parameters"):
 *   1. base := preset(in.preset) | lookup(in.parameter_set) | B   (one of the first two at most)
 *   2. variant objects: type := in.type | base.type; if in.type != base.type the base is
 *      dropped (a variant of another type replaces its base whole)
 *   3. every member of `in` must be a field of T (else "unknown field", with a suggestion)
 *   4. for each field of T, in table order: value := in.f (validated) | base.f | default |
 *      error if required; nested objects recurse with base.f as their base
 *   5. T's cross-field check runs on the result when step 4 produced no error
 * The result carries every field (no "preset"/"parameter_set"), so resolved inputs are
 * self-contained and re-resolving them is the identity.
 */
#include "api_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define API_MAX_DEPTH 8 /* presets starting from presets / parameter sets: guard against loops */

static void ptr_index(char *out, size_t size, const char *ptr, size_t i)
{
  char num[24];
  api_fmt(num, sizeof num, "%zu", i);
  api_ptr_member(out, size, ptr, num);
}

/* Levenshtein distance, capped (names are short). */
static size_t edit_distance(const char *a, const char *b)
{
  size_t la = strlen(a), lb = strlen(b);
  if (la > 63 || lb > 63)
    return 99;
  size_t d[64][64];
  for (size_t i = 0; i <= la; i++)
    d[i][0] = i;
  for (size_t j = 0; j <= lb; j++)
    d[0][j] = j;
  for (size_t i = 1; i <= la; i++)
    for (size_t j = 1; j <= lb; j++) {
      size_t c = d[i - 1][j - 1] + (a[i - 1] != b[j - 1]);
      if (d[i - 1][j] + 1 < c)
        c = d[i - 1][j] + 1;
      if (d[i][j - 1] + 1 < c)
        c = d[i][j - 1] + 1;
      d[i][j] = c;
    }
  return d[la][lb];
}

/* The closest field name within distance 3 (or sharing a long prefix), NULL if none. */
static const char *suggest(const struct api_field *fields, const char *name)
{
  const char *best = NULL;
  size_t bd = 4;
  for (const struct api_field *f = fields; f && f->name; f++) {
    size_t d = edit_distance(name, f->name);
    if (d < bd) {
      bd = d;
      best = f->name;
    }
  }
  return best;
}

/* "(0, 1] m^2" */
static void range_text(const struct api_field *f, char *out, size_t size)
{
  const char *u = f->unit && strcmp(f->unit, "-") != 0 ? f->unit : "";
  if (f->type == API_F_INTEGER)
    api_fmt(out, size, "%s%.0f, %.0f%s", (f->flags & API_MINX) ? "(" : "[", f->min, f->max,
             (f->flags & API_MAXX) ? ")" : "]");
  else
    api_fmt(out, size, "%s%.9g, %.9g%s%s%s", (f->flags & API_MINX) ? "(" : "[", f->min, f->max,
             (f->flags & API_MAXX) ? ")" : "]", *u ? " " : "", u);
}

static int in_range(const struct api_field *f, double x)
{
  if (!isfinite(x))
    return 0;
  if ((f->flags & API_MINX) ? !(x > f->min) : !(x >= f->min))
    return 0;
  if ((f->flags & API_MAXX) ? !(x < f->max) : !(x <= f->max))
    return 0;
  return 1;
}

/* A number element: returns 0 and *x, or -1 after appending an error. */
static int number_elem(const struct api_field *f, const json_t *v, const char *ptr,
                       struct api_ctx *ctx, double *x)
{
  if (!json_is_number(v)) {
    api_ctx_error(ctx, ptr, "must be a number, got %s", api_type_name(v, 1));
    return -1;
  }
  *x = json_number_value(v);
  if (!in_range(f, *x)) {
    char r[120];
    range_text(f, r, sizeof r);
    api_ctx_error(ctx, ptr, "%.9g is out of range: %s must be in %s", *x, f->name, r);
    return -1;
  }
  return 0;
}

/* 1 when an array of n items (what: "values", "entries") is within f's item counts; else 0
 * with the error at ptr. */
static int items_ok(const struct api_field *f, size_t n, const char *what, const char *ptr,
                    struct api_ctx *ctx)
{
  if (n >= f->min_items && n <= f->max_items)
    return 1;
  api_ctx_error(ctx, ptr, "has %zu %s; %s takes %zu to %zu", n, what, f->name, f->min_items,
                f->max_items);
  return 0;
}

static json_t *number_array(const struct api_field *f, const json_t *v, const char *ptr,
                            struct api_ctx *ctx)
{
  size_t n = json_array_size(v);
  if (!items_ok(f, n, "values", ptr, ctx))
    return NULL;
  json_t *out = json_array();
  if (!out)
    return NULL;
  double prev = 0;
  for (size_t i = 0; i < n; i++) {
    char p[API_PTR_MAX];
    ptr_index(p, sizeof p, ptr, i);
    double x;
    if (number_elem(f, json_array_get(v, i), p, ctx, &x) < 0) {
      json_decref(out);
      return NULL;
    }
    if ((f->flags & API_INCR) && i > 0 && !(x > prev)) {
      api_ctx_error(ctx, p, "%s must be strictly increasing: value %zu (%.9g) is not above "
                    "value %zu (%.9g)", f->name, i, x, i - 1, prev);
      json_decref(out);
      return NULL;
    }
    prev = x;
    if (json_array_append_new(out, json_real(x)) < 0) {
      json_decref(out);
      return NULL;
    }
  }
  return out;
}

static json_t *resolve_object_array(const struct api_field *f, const json_t *v, const char *ptr,
                                    struct api_ctx *ctx)
{
  if (!json_is_array(v)) {
    api_ctx_error(ctx, ptr, "must be an array of objects, got %s", api_type_name(v, 1));
    return NULL;
  }
  size_t n = json_array_size(v);
  if (!items_ok(f, n, "entries", ptr, ctx))
    return NULL;
  json_t *out = json_array();
  int bad = !out;
  for (size_t i = 0; i < n && out; i++) {
    char p[API_PTR_MAX];
    ptr_index(p, sizeof p, ptr, i);
    const json_t *item = json_array_get(v, i);
    json_t *r = NULL;
    if (!json_is_object(item))
      api_ctx_error(ctx, p, "must be an object, got %s", api_type_name(item, 1));
    else
      r = api_resolve_object(f->obj, item, NULL, p, ctx);
    if (!r)
      bad = 1;
    else
      json_array_append_new(out, r);
  }
  return api_built(out, bad);
}

/* A free JSON value (API_F_JSON): the JSON type and array length its schema states; the
 * members are the object check's business. */
static json_t *resolve_json(const struct api_field *f, const json_t *v, const char *ptr,
                            struct api_ctx *ctx)
{
  json_t *schema = f->schema ? json_loads(f->schema, 0, NULL) : NULL;
  const char *type = json_string_value(json_object_get(schema, "type"));
  json_t *out = NULL;
  if (type && strcmp(type, "object") == 0 && !json_is_object(v)) {
    api_ctx_error(ctx, ptr, "must be an object, got %s", api_type_name(v, 1));
  } else if (type && strcmp(type, "array") == 0 && !json_is_array(v)) {
    api_ctx_error(ctx, ptr, "must be an array, got %s", api_type_name(v, 1));
  } else {
    size_t n = json_array_size(v);
    const json_t *lo = json_object_get(schema, "minItems"), *hi = json_object_get(schema, "maxItems");
    if (json_is_array(v) && ((lo && n < (size_t)json_integer_value(lo)) ||
                             (hi && n > (size_t)json_integer_value(hi))))
      api_ctx_error(ctx, ptr, "has %zu entries; %s takes %lld to %lld", n, f->name,
                    (long long)json_integer_value(lo), (long long)json_integer_value(hi));
    else
      out = json_deep_copy(v);
  }
  json_decref(schema);
  return out;
}

/* Validates an input value of a non-object field; returns the canonical value (new ref). */
static json_t *resolve_value(const struct api_field *f, const json_t *v, const char *ptr,
                             struct api_ctx *ctx)
{
  double x;
  switch (f->type) {
  case API_F_NUMBER:
    if (number_elem(f, v, ptr, ctx, &x) < 0)
      return NULL;
    return json_real(x);
  case API_F_INTEGER: {
    if (!json_is_integer(v)) {
      api_ctx_error(ctx, ptr, "must be an integer, got %s", api_type_name(v, 1));
      return NULL;
    }
    json_int_t i = json_integer_value(v);
    if (!in_range(f, (double)i)) {
      char r[120];
      range_text(f, r, sizeof r);
      api_ctx_error(ctx, ptr, "%lld is out of range: %s must be in %s", (long long)i, f->name,
                    r);
      return NULL;
    }
    return json_integer(i);
  }
  case API_F_BOOLEAN:
    if (!json_is_boolean(v)) {
      api_ctx_error(ctx, ptr, "must be true or false, got %s", api_type_name(v, 1));
      return NULL;
    }
    return json_boolean(json_is_true(v));
  case API_F_ENUM:
  case API_F_STRING: {
    if (!json_is_string(v)) {
      api_ctx_error(ctx, ptr, "must be a string, got %s", api_type_name(v, 1));
      return NULL;
    }
    const char *s = json_string_value(v);
    if (f->type == API_F_STRING) {
      size_t n = strlen(s);
      if (n < 1 || n > f->max_items) {
        api_ctx_error(ctx, ptr, "must have 1 to %zu characters", f->max_items);
        return NULL;
      }
      return json_string(s);
    }
    for (const char *const *e = f->enums; *e; e++)
      if (strcmp(*e, s) == 0)
        return json_string(s);
    char list[300] = "";
    for (const char *const *e = f->enums; *e; e++)
      api_list_add(list, sizeof list, *e, "\"");
    char q[API_CLIP_MAX];
    api_ctx_error(ctx, ptr, "\"%s\" is not one of %s", api_clip(q, sizeof q, s), list);
    return NULL;
  }
  case API_F_ARRAY:
    if (!json_is_array(v)) {
      api_ctx_error(ctx, ptr, "must be an array of numbers, got %s", api_type_name(v, 1));
      return NULL;
    }
    return number_array(f, v, ptr, ctx);
  case API_F_STATION:
    if (json_is_number(v)) {
      if (number_elem(f, v, ptr, ctx, &x) < 0)
        return NULL;
      return json_real(x);
    }
    if (!json_is_array(v)) {
      api_ctx_error(ctx, ptr, "must be a number or an array of numbers (one per station), got %s",
                    api_type_name(v, 1));
      return NULL;
    }
    return number_array(f, v, ptr, ctx);
  case API_F_OBJECT_ARRAY:
    return resolve_object_array(f, v, ptr, ctx);
  case API_F_JSON:
    return resolve_json(f, v, ptr, ctx);
  case API_F_OBJECT:
    break;
  }
  return NULL;
}

/* The table that presets / parameter sets of a kind are resolved with (a named compare
 * vehicle starts from a plain vehicle preset). */
static const struct api_object *kind_object(const struct api_object *o)
{
  for (const struct api_kind *k = api_kind_table; k->kind; k++)
    if (strcmp(k->kind, o->kind) == 0)
      return k->obj;
  return o;
}

/* p = ptr/member; 1 when v (the member's value) is a string, else 0 with the error at p
 * (naming: what the string names). */
static int base_name_ok(const json_t *v, const char *member, const char *naming, char *p,
                        size_t cap, const char *ptr, struct api_ctx *ctx)
{
  api_ptr_member(p, cap, ptr, member);
  if (json_is_string(v))
    return 1;
  api_ctx_error(ctx, p, "must be a string naming %s, got %s", naming, api_type_name(v, 1));
  return 0;
}

static json_t *preset_base(const struct api_object *o, const json_t *pv, const char *ptr,
                           struct api_ctx *ctx)
{
  char p[API_PTR_MAX];
  if (!base_name_ok(pv, "preset", "a preset", p, sizeof p, ptr, ctx))
    return NULL;
  const struct api_preset *pr = api_preset_find(o->kind, json_string_value(pv));
  if (!pr) {
    char list[300] = "";
    for (const struct api_preset *q = api_preset_table; q->kind; q++) {
      if (strcmp(q->kind, o->kind) == 0)
        api_list_add(list, sizeof list, q->name, "\"");
    }
    char q[API_CLIP_MAX];
    api_ctx_error(ctx, p, "no %s preset \"%s\" (presets: %s)", o->kind,
                  api_clip(q, sizeof q, json_string_value(pv)),
                  list);
    return NULL;
  }
  json_error_t je;
  json_t *doc = json_loads(pr->json, 0, &je);
  if (!doc) {
    api_ctx_error(ctx, p, "preset \"%s\" does not parse (internal): %s", pr->name, je.text);
    return NULL;
  }
  json_t *r = api_resolve_object(kind_object(o), doc, NULL, p, ctx);
  json_decref(doc);
  return r;
}

static json_t *parameter_set_base(const struct api_object *o, const json_t *sv, const char *ptr,
                                  struct api_ctx *ctx)
{
  char p[API_PTR_MAX];
  if (!base_name_ok(sv, "parameter_set", "a stored parameter set", p, sizeof p, ptr, ctx))
    return NULL;
  char q[API_CLIP_MAX];
  api_clip(q, sizeof q, json_string_value(sv));
  if (!ctx->env || !ctx->env->lookup) {
    api_ctx_error(ctx, p, "parameter set \"%s\": no parameter-set store here (stored sets are "
                  "resolved by the server; use a preset or give the values)",
                  q);
    return NULL;
  }
  struct sim_err err = {0};
  json_t *set = ctx->env->lookup(ctx->env->lookup_ud, json_string_value(sv), &err);
  if (!set) {
    api_ctx_error(ctx, p, "parameter set \"%s\": %s", q,
                  err.text[0] ? err.text : "no such parameter set");
    return NULL;
  }
  json_t *r = NULL;
  const char *kind = json_string_value(json_object_get(set, "kind"));
  const json_t *values = json_object_get(set, "values");
  if (!kind || strcmp(kind, o->kind) != 0)
    api_ctx_error(ctx, p, "parameter set \"%s\" is of kind \"%s\", not \"%s\"",
                  q, kind ? kind : "?", o->kind);
  else if (!json_is_object(values))
    api_ctx_error(ctx, p, "parameter set \"%s\" has no values object", q);
  else
    r = api_resolve_object(kind_object(o), values, NULL, p, ctx);
  json_decref(set);
  return r;
}

/* Resolves one field of a plain or variant object into out. */
static void resolve_field(const struct api_field *f, const json_t *in, const json_t *base,
                          json_t *out, const char *ptr, struct api_ctx *ctx, int has_base)
{
  char p[API_PTR_MAX];
  api_ptr_member(p, sizeof p, ptr, f->name);
  const json_t *iv = in ? json_object_get(in, f->name) : NULL;
  const json_t *bv = base ? json_object_get(base, f->name) : NULL;
  json_t *val = NULL;
  size_t nerr0 = api_ctx_nerr(ctx);
  if (f->type == API_F_OBJECT) {
    if (iv && !json_is_object(iv)) {
      api_ctx_error(ctx, p, "must be an object, got %s", api_type_name(iv, 1));
      return;
    }
    if (iv || bv) {
      val = api_resolve_object(f->obj, iv, bv, p, ctx);
    } else if (f->def) {
      json_t *d = json_loads(f->def, 0, NULL);
      val = d ? api_resolve_object(f->obj, d, NULL, p, ctx) : NULL;
      json_decref(d);
    } else if (f->obj->default_preset && !(f->flags & API_OPT)) {
      val = api_resolve_object(f->obj, NULL, NULL, p, ctx);
    } else if (f->flags & API_REQ) {
      api_ctx_error(ctx, p, "%s is required", f->name);
    }
  } else if (iv) {
    val = resolve_value(f, iv, p, ctx);
  } else if (bv) {
    val = json_deep_copy(bv);
  } else if (f->def) {
    /* the default goes through the same validation, so it comes out canonical (reals as
     * reals) and a table whose default breaks its own limits fails loudly */
    json_t *d = json_loads(f->def, JSON_DECODE_ANY, NULL);
    if (!d)
      api_ctx_error(ctx, p, "default of %s does not parse (internal)", f->name);
    else
      val = resolve_value(f, d, p, ctx);
    json_decref(d);
  } else if (f->flags & API_REQ) {
    api_ctx_error(ctx, p, "%s is required%s", f->name, has_base ? " (its base has none)" : "");
  }
  /* a value that was given, inherited or defaulted but did not come out is an error even when
   * nothing was recorded (out of memory), so no check ever sees a silently missing field */
  int expected = iv || bv || f->def ||
                 (f->type == API_F_OBJECT && f->obj->default_preset && !(f->flags & API_OPT));
  if (!val && expected && api_ctx_nerr(ctx) == nerr0)
    api_ctx_error(ctx, p, "%s could not be resolved (out of memory?)", f->name);
  if (val && json_object_set_new(out, f->name, val) < 0)
    api_ctx_error(ctx, p, "%s could not be stored (out of memory)", f->name);
}

json_t *api_resolve_object(const struct api_object *o, const json_t *in, const json_t *base,
                           const char *ptr, struct api_ctx *ctx)
{
  if (ctx->depth > API_MAX_DEPTH) {
    api_ctx_error(ctx, ptr, "presets / parameter sets nested more than %d deep", API_MAX_DEPTH);
    return NULL;
  }
  if (!in) {
    if (base)
      return json_deep_copy(base);
    if (!o->default_preset)
      return NULL;
    json_t *d = json_pack("{s:s}", "preset", o->default_preset);
    json_t *r = d ? api_resolve_object(o, d, NULL, ptr, ctx) : NULL;
    json_decref(d);
    return r;
  }
  if (!json_is_object(in)) {
    api_ctx_error(ctx, ptr, "must be an object, got %s", api_type_name(in, 1));
    return NULL;
  }
  size_t nerr0 = api_ctx_nerr(ctx);
  json_t *own_base = NULL;
  const json_t *pv = json_object_get(in, "preset");
  const json_t *sv = json_object_get(in, "parameter_set");
  ctx->depth++;
  if (o->kind && pv && sv) {
    char p[API_PTR_MAX];
    api_ptr_member(p, sizeof p, ptr, "parameter_set");
    api_ctx_error(ctx, p, "give either preset or parameter_set, not both");
  } else if (o->kind && pv) {
    own_base = preset_base(o, pv, ptr, ctx);
    base = own_base;
  } else if (o->kind && sv) {
    own_base = parameter_set_base(o, sv, ptr, ctx);
    base = own_base;
  }
  ctx->depth--;
  if (api_ctx_nerr(ctx) > nerr0) {
    json_decref(own_base);
    return NULL;
  }
  int has_base = base != NULL;

  /* the field list: the variant's, or the plain object's */
  const struct api_field *fields = o->fields;
  const struct api_variant *var = NULL;
  json_t *out = json_object();
  if (!out) {
    json_decref(own_base);
    return NULL;
  }
  if (o->variants) {
    char p[API_PTR_MAX];
    api_ptr_member(p, sizeof p, ptr, "type");
    const json_t *tv = json_object_get(in, "type");
    const char *t = NULL;
    if (tv && !json_is_string(tv)) {
      api_ctx_error(ctx, p, "must be a string, got %s", api_type_name(tv, 1));
    } else if (tv) {
      t = json_string_value(tv);
      const char *bt = base ? json_string_value(json_object_get(base, "type")) : NULL;
      if (bt && strcmp(bt, t) != 0) {
        base = NULL; /* a variant of another type replaces its base whole */
        has_base = 0;
      }
    } else if (base) {
      t = json_string_value(json_object_get(base, "type"));
    } else {
      char list[200] = "";
      for (const struct api_variant *v = o->variants; v->type; v++)
        api_list_add(list, sizeof list, v->type, "\"");
      api_ctx_error(ctx, p, "type is required (one of %s)", list);
    }
    if (t) {
      var = api_variant_find(o, t);
      if (!var) {
        char list[200] = "";
        for (const struct api_variant *v = o->variants; v->type; v++)
          api_list_add(list, sizeof list, v->type, "\"");
        char q[API_CLIP_MAX];
        api_ctx_error(ctx, p, "\"%s\" is not a %s type (one of %s)", api_clip(q, sizeof q, t),
                      o->name, list);
      } else {
        fields = var->fields;
        json_object_set_new(out, "type", json_string(var->type));
      }
    }
    if (!var) {
      json_decref(out);
      json_decref(own_base);
      return NULL;
    }
  }

  /* unknown members */
  const char *key;
  const json_t *val;
  json_object_foreach((json_t *)in, key, val)
  {
    if ((o->kind && (strcmp(key, "preset") == 0 || strcmp(key, "parameter_set") == 0)) ||
        (var && strcmp(key, "type") == 0))
      continue;
    if (api_field_find(fields, key))
      continue;
    char p[API_PTR_MAX];
    api_ptr_member(p, sizeof p, ptr, key);
    const char *s = suggest(fields, key);
    char q[API_CLIP_MAX];
    api_clip(q, sizeof q, key);
    if (s)
      api_ctx_error(ctx, p, "unknown field \"%s\" in %s%s%s (did you mean \"%s\"?)", q, o->name,
                    var ? " " : "", var ? var->type : "", s);
    else
      api_ctx_error(ctx, p, "unknown field \"%s\" in %s%s%s", q, o->name, var ? " " : "",
                    var ? var->type : "");
  }

  for (const struct api_field *f = fields; f && f->name; f++)
    resolve_field(f, in, base, out, ptr, ctx, has_base);

  if (api_ctx_nerr(ctx) == nerr0) {
    if (var && var->check)
      var->check(out, ptr, ctx);
    if (o->check)
      o->check(out, ptr, ctx);
  }
  json_decref(own_base);
  if (api_ctx_nerr(ctx) > nerr0) {
    json_decref(out);
    return NULL;
  }
  return out;
}

/* ---- JSON Schema */

static json_t *default_json(const struct api_field *f)
{
  return f->def ? json_loads(f->def, JSON_DECODE_ANY, NULL) : NULL;
}

static void describe(json_t *s, const struct api_field *f)
{
  char d[400];
  if (f->unit && strcmp(f->unit, "-") != 0)
    api_fmt(d, sizeof d, "%s Unit: %s.", f->desc, f->unit);
  else
    api_fmt(d, sizeof d, "%s", f->desc);
  json_object_set_new(s, "description", json_string(d));
}

static void limits(json_t *s, const struct api_field *f, int dialect)
{
  json_t *mn = f->type == API_F_INTEGER ? json_integer((json_int_t)f->min) : json_real(f->min);
  json_t *mx = f->type == API_F_INTEGER ? json_integer((json_int_t)f->max) : json_real(f->max);
  if (dialect == API_SCHEMA_OGC) {
    json_object_set_new(s, "minimum", mn);
    if (f->flags & API_MINX)
      json_object_set_new(s, "exclusiveMinimum", json_true());
    json_object_set_new(s, "maximum", mx);
    if (f->flags & API_MAXX)
      json_object_set_new(s, "exclusiveMaximum", json_true());
  } else {
    json_object_set_new(s, (f->flags & API_MINX) ? "exclusiveMinimum" : "minimum", mn);
    json_object_set_new(s, (f->flags & API_MAXX) ? "exclusiveMaximum" : "maximum", mx);
  }
}

static json_t *number_schema(const struct api_field *f, int dialect, int integer)
{
  json_t *s = json_pack("{s:s}", "type", integer ? "integer" : "number");
  limits(s, f, dialect);
  return s;
}

static json_t *array_schema(const struct api_field *f, int dialect)
{
  json_t *s = json_pack("{s:s}", "type", "array");
  json_object_set_new(s, "items", number_schema(f, dialect, 0));
  json_object_set_new(s, "minItems", json_integer((json_int_t)f->min_items));
  json_object_set_new(s, "maxItems", json_integer((json_int_t)f->max_items));
  return s;
}

static json_t *schema_obj(const struct api_object *o, int dialect, int inherit);

/* inherit: the field sits inside a parameter object that may start from a preset, so its
 * own required fields may come from that base and cannot be required by the schema. */
static json_t *field_schema(const struct api_field *f, int dialect, int inherit)
{
  json_t *s = NULL;
  switch (f->type) {
  case API_F_NUMBER: s = number_schema(f, dialect, 0); break;
  case API_F_INTEGER: s = number_schema(f, dialect, 1); break;
  case API_F_BOOLEAN: s = json_pack("{s:s}", "type", "boolean"); break;
  case API_F_STRING:
    s = json_pack("{s:s, s:i, s:I}", "type", "string", "minLength", 1, "maxLength",
                  (json_int_t)f->max_items);
    break;
  case API_F_ENUM: {
    s = json_pack("{s:s}", "type", "string");
    json_t *e = json_array();
    for (const char *const *v = f->enums; *v; v++)
      json_array_append_new(e, json_string(*v));
    json_object_set_new(s, "enum", e);
    break;
  }
  case API_F_ARRAY: s = array_schema(f, dialect); break;
  case API_F_STATION:
    s = json_pack("{s:[o,o]}", "anyOf", number_schema(f, dialect, 0), array_schema(f, dialect));
    break;
  case API_F_OBJECT: s = schema_obj(f->obj, dialect, inherit); break;
  case API_F_OBJECT_ARRAY:
    s = json_pack("{s:s, s:o, s:I, s:I}", "type", "array", "items",
                  schema_obj(f->obj, dialect, inherit), "minItems", (json_int_t)f->min_items,
                  "maxItems", (json_int_t)f->max_items);
    break;
  case API_F_JSON: s = f->schema ? json_loads(f->schema, 0, NULL) : json_object(); break;
  }
  if (!s)
    return json_object();
  if (f->type != API_F_OBJECT)
    describe(s, f);
  json_t *d = default_json(f);
  if (d)
    json_object_set_new(s, "default", d);
  return s;
}

/* properties + required logic of one field list into s. */
static void fields_schema(json_t *s, const struct api_object *o, const struct api_field *fields,
                          const char *variant_type, int dialect, int inherit)
{
  json_t *props = json_object();
  json_t *req = json_array();    /* required without a base */
  json_t *always = json_array(); /* required even with a base: none so far but `name` */
  if (variant_type) {
    json_object_set_new(props, "type",
                        json_pack("{s:s, s:[s], s:s}", "type", "string", "enum", variant_type,
                                  "description", "The variant."));
    json_array_append_new(req, json_string("type"));
  }
  if (o->kind) {
    json_t *names = json_array();
    for (const struct api_preset *p = api_preset_table; p->kind; p++)
      if (strcmp(p->kind, o->kind) == 0)
        json_array_append_new(names, json_string(p->name));
    json_t *ps = json_pack("{s:s, s:s}", "type", "string", "description",
                           "Start from this preset; the other members override its fields.");
    if (json_array_size(names))
      json_object_set_new(ps, "enum", names);
    else
      json_decref(names);
    json_object_set_new(props, "preset", ps);
    json_object_set_new(props, "parameter_set",
                        json_pack("{s:s, s:s}", "type", "string", "description",
                                  "Start from this stored parameter set (its id)."));
  }
  for (const struct api_field *f = fields; f && f->name; f++) {
    json_object_set_new(props, f->name, field_schema(f, dialect, inherit || o->kind != NULL));
    if ((f->flags & API_REQ) && !f->def)
      json_array_append_new((f->flags & API_ALWAYS) ? always : req, json_string(f->name));
  }
  json_object_set_new(s, "properties", props);
  json_object_set_new(s, "additionalProperties", json_false());
  if (json_array_size(always))
    json_object_set_new(s, "required", always);
  else
    json_decref(always);
  if (json_array_size(req) && !inherit) {
    if (o->kind)
      json_object_set_new(s, "anyOf",
                          json_pack("[{s:[s]}, {s:[s]}, {s:o}]", "required", "preset", "required",
                                    "parameter_set", "required", req));
    else
      json_object_set_new(s, "required", req);
  } else {
    json_decref(req);
  }
}

json_t *api_schema_object(const struct api_object *o, int dialect)
{
  return schema_obj(o, dialect, 0);
}

static json_t *schema_obj(const struct api_object *o, int dialect, int inherit)
{
  json_t *s = json_pack("{s:s, s:s, s:s}", "title", o->name, "type", "object", "description",
                        o->desc);
  if (!s)
    return NULL;
  if (!o->variants) {
    fields_schema(s, o, o->fields, NULL, dialect, inherit);
    return s;
  }
  json_t *any = json_array();
  for (const struct api_variant *v = o->variants; v->type; v++) {
    json_t *vs = json_pack("{s:s, s:s, s:s}", "title", v->type, "type", "object", "description",
                           v->desc);
    fields_schema(vs, o, v->fields, v->type, dialect, inherit);
    json_array_append_new(any, vs);
  }
  json_object_set_new(s, "anyOf", any);
  return s;
}

/* ---- markdown */

static const char *type_label(const struct api_field *f)
{
  switch (f->type) {
  case API_F_NUMBER: return "number";
  case API_F_INTEGER: return "integer";
  case API_F_BOOLEAN: return "boolean";
  case API_F_ENUM: return "string enum";
  case API_F_STRING: return "string";
  case API_F_ARRAY: return "number array";
  case API_F_STATION: return "number or per-station array";
  case API_F_OBJECT: return "object";
  case API_F_OBJECT_ARRAY: return "object array";
  case API_F_JSON: return "JSON";
  }
  return "?";
}

static void md_fields(const struct api_field *fields, struct api_buf *b)
{
  api_buf_printf(b, "| field | type | unit | default | limits | description |\n"
                    "|---|---|---|---|---|---|\n");
  for (const struct api_field *f = fields; f && f->name; f++) {
    char lim[200] = "";
    if (f->type == API_F_NUMBER || f->type == API_F_INTEGER || f->type == API_F_STATION ||
        f->type == API_F_ARRAY)
      range_text(f, lim, sizeof lim);
    if (f->type == API_F_ARRAY || f->type == API_F_STATION || f->type == API_F_OBJECT_ARRAY ||
        f->type == API_F_STRING) {
      size_t l = strlen(lim);
      api_fmt(lim + l, sizeof lim - l, "%s%zu..%zu %s", l ? "; " : "", f->min_items,
               f->max_items, f->type == API_F_STRING ? "characters" : "items");
    }
    if (f->flags & API_INCR) {
      size_t l = strlen(lim);
      api_fmt(lim + l, sizeof lim - l, "; strictly increasing");
    }
    if (f->type == API_F_JSON && f->schema)
      snprintf(lim, sizeof lim, "JSON Schema `%s`", f->schema);
    if (f->type == API_F_ENUM) {
      for (const char *const *e = f->enums; *e; e++)
        api_list_add(lim, sizeof lim, *e, "`");
    }
    const char *def = f->def ? f->def
                      : (f->flags & API_REQ) ? "required"
                      : f->type == API_F_OBJECT && f->obj->default_preset &&
                                !(f->flags & API_OPT)
                            ? f->obj->default_preset
                                                                          : "(optional)";
    char typ[80];
    if (f->type == API_F_OBJECT || f->type == API_F_OBJECT_ARRAY)
      api_fmt(typ, sizeof typ, "%s (`%s`)", type_label(f), f->obj->name);
    else
      api_fmt(typ, sizeof typ, "%s", type_label(f));
    api_buf_printf(b, "| `%s` | %s | %s | %s | %s | %s |\n", f->name, typ,
                   f->unit ? f->unit : "", def, lim, f->desc);
  }
}

void api_fields_markdown(const struct api_object *o, struct api_buf *b)
{
  if (!o->variants) {
    api_buf_printf(b, "#### `%s`\n\n%s", o->name, o->desc);
    if (o->kind)
      api_buf_printf(b, " May start from `preset` or `parameter_set` (kind `%s`).", o->kind);
    if (o->default_preset)
      api_buf_printf(b, " Absent: preset `%s`.", o->default_preset);
    api_buf_printf(b, "\n\n");
    md_fields(o->fields, b);
    api_buf_printf(b, "\n");
    return;
  }
  for (const struct api_variant *v = o->variants; v->type; v++) {
    api_buf_printf(b, "#### `%s` `%s`\n\n%s", o->name, v->type, v->desc);
    if (o->kind)
      api_buf_printf(b, " May start from `preset` or `parameter_set` (kind `%s`).", o->kind);
    api_buf_printf(b, "\n\n");
    md_fields(v->fields, b);
    api_buf_printf(b, "\n");
  }
}
