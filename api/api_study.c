/*
 * api_study.c - process `study` (API.md, revision of 2026-12-16): one job that runs many cases
 * of another process, each case the base inputs with some members replaced.
 *
 * Inputs: `process` (any process but study), `base` (its inputs: resolved and validated once,
 * and stored resolved), `vary` (entries {pointer, values} or {pointer, range [lo, hi], count,
 * scale}), `design`, `outputs`, `max_cases`.
 *
 * A case's inputs: the resolved base with every varied member replaced (RFC 6901 pointer,
 * RFC 6902 "replace" semantics: a value for an object replaces the object whole; a missing
 * object on the way is created empty, so that the resolver names an unknown member), then
 * resolved again as if submitted alone. That resolved document is what the case runs, what
 * GET /jobs/{id}/cases/{index}/inputs serves, and what the same job submitted alone runs: the
 * case runs through api_execute (handed down in the catalogue, api_internal.h) like any job,
 * so its outputs are those of the job alone, to the last bit.
 *
 * Levels of an entry: a values list as given; a range with count n: x_j = lo + (hi - lo) t_j
 * (linear) or x_j = exp(ln lo + (ln hi - ln lo) t_j) (log), t_j = j/(n - 1), the end points
 * exactly lo and hi.
 *
 * Designs (case order is part of the contract: the index of a case names it):
 *   full_factorial  every combination; case index in mixed radix, the last entry fastest
 *                   (n = product of the level counts)
 *   one_at_a_time   for entry k = 0, 1, ... in turn, each of its levels with every other
 *                   input at the base (n = sum of the level counts)
 *   latin_hypercube `samples` = n cases. splitmix64 (MODEL 3) seeded with `seed`, one stream
 *                   for the whole design, drawn entry by entry: first a Fisher-Yates
 *                   permutation p of 0..n-1 (for i = n-1 down to 1: j = floor(U (i + 1)),
 *                   swap p[i], p[j]), then, with jitter, n offsets o_i = U (without: o_i = 1/2),
 *                   U = (splitmix64 >> 11) 2^-53. Case i sits at u = (p[i] + o_i)/n in [0, 1):
 *                   a range maps u as t above (log ranges stratified in log space), a values
 *                   list of m entries takes entry floor(u m). Each of the n strata of every
 *                   entry holds exactly one case.
 *
 * Outputs of a case: the JSON numbers (or null) at the `outputs` pointers of its result; a
 * pointer that names nothing there, or not a number, gives null. Default: every number-or-null
 * member of the result's `summary`; for a result without `summary`, every number-or-null leaf
 * of the result reached through objects and arrays except under `series`, `solver`, `units`,
 * `conventions`, `error` and `warnings` (the entries of hsu-sweep's cases, ride-compare's results,
 * ride-modes' modes, ...). Then the study's `outputs` list is the union in order of first
 * appearance over the cases in index order.
 *
 * Sensitivity: for designs of more than 3 cases, the Spearman rank correlation of every output
 * with every numeric input (ranges, and values lists of numbers only): Pearson's correlation
 * of the ranks, ties at their average rank, over the cases without error whose output is a
 * number (one_at_a_time: over the cases that vary that input); null when fewer than 4 such
 * cases remain or either side is constant.
 */
#include "api_internal.h"

#include <assert.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ride.h"

/* Limits, each with its reason. */
#define STUDY_MAX_CASES 100000  /* max_cases' ceiling: every case is resolved at submission (12 us
                                   per ride case measured, bench_api_study: 1.2 s at the
                                   ceiling) and the result holds one entry per case */
#define STUDY_MAX_VARY 32       /* varied inputs: a design's dimension; 2^32 full-factorial
                                   cases are far beyond max_cases anyway */
#define STUDY_MAX_LEVELS 10000  /* entries of one values list, count of one range */
#define STUDY_MAX_OUTPUTS 1000  /* requested output pointers */
#define STUDY_MAX_POINTER 400   /* characters of a pointer (job pointers are short) */
#define STUDY_MAX_ERRORS 50     /* distinct case errors reported (a bad entry in a 10,000-case
                                   design must not produce 10,000 errors) */

enum study_design { DESIGN_FULL, DESIGN_OAT, DESIGN_LHS };

struct study_input {
  const char *pointer;      /* into base (borrowed from the resolved inputs) */
  const json_t *values;     /* the values list (borrowed), NULL for a range */
  double lo, hi;            /* range */
  int log;                  /* range on a log scale */
  size_t levels;            /* values: list length; range: count (0 when absent: LHS) */
  int integer;              /* base holds an integer there: integral range values stay integers */
  const json_t *base_value; /* base's value at the pointer (borrowed), NULL if none */
  int numeric;              /* every value is a number (ranges; values lists of numbers) */
};

struct study {
  const struct api_process *target;
  const json_t *base;       /* resolved base (borrowed) */
  enum study_design design;
  size_t ninputs;
  size_t ncases;            /* SIZE_MAX when the count overflows */
  struct study_input in[STUDY_MAX_VARY];
  double *u;                /* LHS: u[i * ninputs + k] in [0, 1), case i along input k */
};

/* ---- JSON Pointers (RFC 6901) */

/* The next reference token of pointer *p (at a '/'), unescaped into tok; advances *p.
 * Returns 0, or -1 for an escape other than ~0 / ~1 or a token longer than n - 1. */
static int next_token(const char **p, char *tok, size_t n)
{
  const char *s = *p;
  assert(*s == '/');
  s++;
  size_t k = 0;
  while (*s && *s != '/') {
    char c = *s++;
    if (c == '~') {
      if (*s != '0' && *s != '1')
        return -1;
      c = *s++ == '0' ? '~' : '/';
    }
    if (k + 1 >= n)
      return -1;
    tok[k++] = c;
  }
  tok[k] = '\0';
  *p = s;
  return 0;
}

/* An array index token: decimal digits, no leading zero. Returns 0 and *i, or -1. */
static int array_index(const char *tok, size_t *i)
{
  size_t v = 0;
  if (!*tok || (tok[0] == '0' && tok[1]))
    return -1;
  for (const char *c = tok; *c; c++) {
    if (*c < '0' || *c > '9' || v > (SIZE_MAX - 9) / 10)
      return -1;
    v = v * 10 + (size_t)(*c - '0');
  }
  *i = v;
  return 0;
}

/* The value at ptr in doc (borrowed), or NULL. ptr "" is doc itself. */
static const json_t *pointer_get(const json_t *doc, const char *ptr)
{
  char tok[STUDY_MAX_POINTER + 1];
  const char *p = ptr;
  while (doc && *p) {
    size_t i;
    if (*p != '/' || next_token(&p, tok, sizeof tok) < 0)
      return NULL;
    if (json_is_object(doc))
      doc = json_object_get(doc, tok);
    else if (json_is_array(doc) && array_index(tok, &i) == 0)
      doc = json_array_get(doc, i);
    else
      return NULL;
  }
  return doc;
}

/* The pointer's last token: value (stolen; NULL: nothing to set) as member tok of the object
 * doc or entry i of the array doc. 0, or -1 with why (out of memory). */
static int set_last(json_t *doc, const char *tok, size_t i, json_t *value, char *why, size_t n)
{
  if (!value)
    return 0;
  if ((json_is_object(doc) ? json_object_set_new(doc, tok, value)
                           : json_array_set_new(doc, i, value)) < 0) {
    snprintf(why, n, "out of memory");
    return -1;
  }
  return 0;
}

/* Walks ptr through doc. With value (stolen, even on failure): replaces the member it names,
 * creating missing objects on the way (the resolver then names an unknown member). Without:
 * checks only what the structure decides (syntax, array indices, scalars on the way); a
 * missing member ends the check successfully. Returns 0, or -1 with why filled. */
static int pointer_walk(json_t *doc, const char *ptr, json_t *value, char *why, size_t n)
{
  char tok[STUDY_MAX_POINTER + 1];
  const char *p = ptr;
  if (*p != '/') {
    snprintf(why, n, "a pointer starts with \"/\" (RFC 6901)");
    goto fail;
  }
  while (*p) {
    const char *start = p;
    if (next_token(&p, tok, sizeof tok) < 0) {
      snprintf(why, n, "\"~\" must be followed by 0 or 1 (RFC 6901 escapes ~0, ~1)");
      goto fail;
    }
    int last = *p == '\0';
    int len = (int)(start - ptr);
    json_t *next = NULL;
    if (json_is_object(doc)) {
      if (last)
        return set_last(doc, tok, 0, value, why, n);
      next = json_object_get(doc, tok);
      if (!next) {
        if (!value)
          return 0; /* the case resolution names the member */
        next = json_object();
        if (!next || json_object_set_new(doc, tok, next) < 0) {
          snprintf(why, n, "out of memory");
          goto fail;
        }
      }
    } else if (json_is_array(doc)) {
      size_t i;
      if (array_index(tok, &i) < 0) {
        snprintf(why, n, "%.*s is an array: \"%.40s\" is not an index (0, 1, ...; \"-\" does not "
                 "name an entry)", len ? len : 1, len ? ptr : "/", tok);
        goto fail;
      }
      if (i >= json_array_size(doc)) {
        snprintf(why, n, "index %zu is out of range: %.*s has %zu entries", i, len, ptr,
                 json_array_size(doc));
        goto fail;
      }
      if (last)
        return set_last(doc, tok, i, value, why, n);
      next = json_array_get(doc, i);
    } else {
      snprintf(why, n, "%.*s is %s: the pointer cannot go below it", len, ptr,
               api_type_name(doc, 0));
      goto fail;
    }
    doc = next;
  }
  snprintf(why, n, "the pointer names the whole base: vary one of its members");
fail:
  json_decref(value);
  return -1;
}

/* ---- the plan of a resolved study */

static uint64_t splitmix64(uint64_t *state)
{
  return ride_splitmix64(state);
}

static double uniform(uint64_t *state)
{
  return (double)(splitmix64(state) >> 11) * 0x1.0p-53;
}

/* t in [0, 1] onto the range of input in (linear or log), clamped against rounding. */
static double range_map(const struct study_input *in, double t)
{
  double x = in->log ? exp(log(in->lo) + (log(in->hi) - log(in->lo)) * t)
                     : in->lo + (in->hi - in->lo) * t;
  return x < in->lo ? in->lo : x > in->hi ? in->hi : x;
}

static json_t *number_value(const struct study_input *in, double x)
{
  if (in->integer && x == nearbyint(x) && fabs(x) < 9007199254740992.0)
    return json_integer((json_int_t)x);
  return json_real(x);
}

/* Level j of input in (new reference). */
static json_t *level_value(const struct study_input *in, size_t j)
{
  if (in->values)
    return json_deep_copy(json_array_get(in->values, j));
  if (j == 0)
    return number_value(in, in->lo);
  if (j + 1 == in->levels)
    return number_value(in, in->hi);
  return number_value(in, range_map(in, (double)j / (double)(in->levels - 1)));
}

static void study_free(struct study *s)
{
  free(s->u);
  s->u = NULL;
}

/* The plan of resolved study inputs r (borrowed; r must outlive s). Latin-hypercube
 * coordinates are drawn only when the design has at most max_cases cases. cat: the process
 * table, to find the target (s->target); NULL where the cases are only counted or merged.
 * Returns 0, or -1 with err (inputs not resolved, out of memory). */
static int study_init(struct study *s, const json_t *r, const struct api_catalogue *cat,
                      struct sim_err *err)
{
  memset(s, 0, sizeof *s);
  const char *proc = json_string_value(json_object_get(r, "process"));
  s->target = cat && proc ? cat->find(proc) : NULL;
  s->base = json_object_get(r, "base");
  const json_t *vary = json_object_get(r, "vary");
  const json_t *design = json_object_get(r, "design");
  const char *dt = json_string_value(json_object_get(design, "type"));
  if (!proc || (cat && !s->target) || !json_is_object(s->base) || !json_is_array(vary) || !dt ||
      json_array_size(vary) > STUDY_MAX_VARY)
    return sim_err_set(err, SIM_E_INTERNAL, "/inputs", "study inputs are not resolved");
  s->design = strcmp(dt, "one_at_a_time") == 0   ? DESIGN_OAT
              : strcmp(dt, "latin_hypercube") == 0 ? DESIGN_LHS
                                                    : DESIGN_FULL;
  s->ninputs = json_array_size(vary);
  for (size_t k = 0; k < s->ninputs; k++) {
    const json_t *e = json_array_get(vary, k);
    struct study_input *in = &s->in[k];
    in->pointer = json_string_value(json_object_get(e, "pointer"));
    in->values = json_object_get(e, "values");
    in->base_value = in->pointer ? pointer_get(s->base, in->pointer) : NULL;
    in->integer = json_is_integer(in->base_value);
    if (in->values) {
      in->levels = json_array_size(in->values);
      in->numeric = 1;
      for (size_t j = 0; j < in->levels; j++)
        in->numeric &= json_is_number(json_array_get(in->values, j));
    } else {
      const json_t *range = json_object_get(e, "range");
      in->lo = json_number_value(json_array_get(range, 0));
      in->hi = json_number_value(json_array_get(range, 1));
      const char *scale = json_string_value(json_object_get(e, "scale"));
      in->log = scale && strcmp(scale, "log") == 0;
      in->levels = (size_t)json_integer_value(json_object_get(e, "count"));
      in->numeric = 1;
    }
    if (!in->pointer)
      return sim_err_set(err, SIM_E_INTERNAL, "/inputs", "study inputs are not resolved");
  }
  if (s->design == DESIGN_LHS) {
    s->ncases = (size_t)json_integer_value(json_object_get(design, "samples"));
  } else {
    double n = s->design == DESIGN_FULL ? 1 : 0;
    for (size_t k = 0; k < s->ninputs; k++)
      n = s->design == DESIGN_FULL ? n * (double)s->in[k].levels : n + (double)s->in[k].levels;
    s->ncases = n > (double)STUDY_MAX_CASES * 10 ? SIZE_MAX : (size_t)n;
  }
  json_int_t max_cases = json_integer_value(json_object_get(r, "max_cases"));
  if (s->design != DESIGN_LHS || s->ncases == 0 || s->ncases > (size_t)max_cases)
    return 0;
  size_t n = s->ncases;
  s->u = malloc(n * s->ninputs * sizeof *s->u);
  size_t *perm = malloc(n * sizeof *perm);
  if (!s->u || !perm) {
    free(perm);
    study_free(s);
    return sim_err_set(err, SIM_E_NOMEM, "", "out of memory drawing the design");
  }
  uint64_t state = (uint64_t)json_integer_value(json_object_get(design, "seed"));
  int jitter = json_is_true(json_object_get(design, "jitter"));
  for (size_t k = 0; k < s->ninputs; k++) {
    for (size_t i = 0; i < n; i++)
      perm[i] = i;
    for (size_t i = n - 1; i >= 1; i--) {
      size_t j = (size_t)(uniform(&state) * (double)(i + 1));
      size_t t = perm[i];
      perm[i] = perm[j];
      perm[j] = t;
    }
    for (size_t i = 0; i < n; i++) {
      double o = jitter ? uniform(&state) : 0.5;
      s->u[i * s->ninputs + k] = ((double)perm[i] + o) / (double)n;
    }
  }
  free(perm);
  return 0;
}

/* Whether case i sets input k (one_at_a_time: only the entry of its block). */
static int case_active(const struct study *s, size_t i, size_t k)
{
  if (s->design != DESIGN_OAT)
    return 1;
  size_t start = 0;
  for (size_t q = 0; q < k; q++)
    start += s->in[q].levels;
  return i >= start && i < start + s->in[k].levels;
}

/* The value case i gives input k (new reference), or NULL when the case leaves it at base.
 * *level: the level index (full factorial, one at a time) or values-list entry (LHS), or
 * SIZE_MAX for an LHS range point. */
static json_t *case_value(const struct study *s, size_t i, size_t k, size_t *level)
{
  const struct study_input *in = &s->in[k];
  *level = SIZE_MAX;
  switch (s->design) {
  case DESIGN_FULL: {
    size_t rest = i;
    for (size_t q = s->ninputs - 1; q > k; q--)
      rest /= s->in[q].levels;
    *level = rest % in->levels;
    return level_value(in, *level);
  }
  case DESIGN_OAT: {
    size_t start = 0;
    for (size_t q = 0; q < k; q++)
      start += s->in[q].levels;
    if (i < start || i >= start + in->levels)
      return NULL;
    *level = i - start;
    return level_value(in, *level);
  }
  case DESIGN_LHS: {
    double u = s->u[i * s->ninputs + k];
    if (in->values) {
      size_t m = json_array_size(in->values);
      size_t j = (size_t)(u * (double)m);
      *level = j < m ? j : m - 1;
      return json_deep_copy(json_array_get(in->values, *level));
    }
    return number_value(in, range_map(in, u));
  }
  }
  return NULL;
}

/* Case i's unresolved document (new reference: base with the case's values put in) and, in
 * *values, {pointer: value} for every input (base's value, or null, where the case leaves it).
 * levels (may be NULL): ninputs entries, as case_value's *level. NULL with err on failure. */
static json_t *case_doc(const struct study *s, size_t i, json_t **values, size_t *levels,
                        struct sim_err *err)
{
  json_t *doc = json_deep_copy(s->base);
  json_t *vals = json_object();
  if (!doc || !vals)
    goto nomem;
  for (size_t k = 0; k < s->ninputs; k++) {
    size_t level;
    json_t *v = case_value(s, i, k, &level);
    if (levels)
      levels[k] = level;
    if (!v) {
      const json_t *b = s->in[k].base_value;
      if (json_object_set_new(vals, s->in[k].pointer, b ? json_deep_copy(b) : json_null()) < 0)
        goto nomem;
      continue;
    }
    if (json_object_set(vals, s->in[k].pointer, v) < 0) {
      json_decref(v);
      goto nomem;
    }
    char why[200];
    if (pointer_walk(doc, s->in[k].pointer, v, why, sizeof why) < 0) {
      char p[64];
      snprintf(p, sizeof p, "/inputs/vary/%zu/pointer", k);
      sim_err_set(err, SIM_E_INVALID, p, "%s", why);
      json_decref(doc);
      json_decref(vals);
      return NULL;
    }
  }
  *values = vals;
  return doc;
nomem:
  json_decref(doc);
  json_decref(vals);
  sim_err_set(err, SIM_E_NOMEM, "", "out of memory building case %zu", i);
  return NULL;
}

/* Cases resolve without a parameter-set store: a study stores resolved inputs so that each
 * case can be rebuilt from them alone, after the sets it used are gone. */
static json_t *no_store(void *ud, const char *id, struct sim_err *err)
{
  (void)ud;
  (void)id;
  sim_err_set(err, SIM_E_INVALID, NULL,
              "a varied value cannot name a stored parameter set (a study is rebuilt from its "
              "resolved inputs): name the set in base, or give the values");
  return NULL;
}

/* Resolves a case document as the job alone would be. Returns the resolved inputs, or NULL
 * with *errors (new array of {pointer, message}). */
static json_t *case_resolve(const struct study *s, const json_t *doc, json_t **errors)
{
  struct api_env env = {no_store, NULL};
  json_t *errs = json_array();
  *errors = NULL;
  if (!errs)
    return NULL;
  struct api_ctx c = {.env = &env, .errors = errs, .depth = 0};
  json_t *r = api_resolve_object(s->target->inputs, doc, NULL, "/inputs", &c);
  if (!r || json_array_size(errs)) {
    json_decref(r);
    if (!json_array_size(errs))
      api_ctx_error(&c, "/inputs", "out of memory resolving the case");
    *errors = errs;
    return NULL;
  }
  json_decref(errs);
  return r;
}

/* ---- validation of every case (at resolution) */

struct case_error {
  char pointer[96];  /* where the study is at fault: /inputs/vary/K/... */
  char inner[200];   /* the case document's pointer */
  char message[420];
  size_t others;     /* further cases with the same fault */
};

struct error_set {
  struct case_error e[STUDY_MAX_ERRORS];
  size_t n;
  size_t dropped;    /* errors beyond STUDY_MAX_ERRORS */
};

static int starts_with_ptr(const char *p, const char *prefix)
{
  size_t n = strlen(prefix);
  return strncmp(p, prefix, n) == 0 && p[n] == '/';
}

/* Length of p's parent pointer (up to its last '/'). */
static size_t parent_len(const char *p)
{
  const char *s = strrchr(p, '/');
  return s ? (size_t)(s - p) : 0;
}

/* Maps one error of case i (pointer e_ptr under /inputs) onto the vary entry to blame. */
static void add_case_error(struct error_set *es, const struct study *s, size_t i,
                           const json_t *vals, const size_t *levels, const char *e_ptr,
                           const char *msg)
{
  const char *rel = strncmp(e_ptr, "/inputs", 7) == 0 ? e_ptr + 7 : e_ptr;
  size_t blame = SIZE_MAX;
  int on_pointer = 0;
  for (size_t k = 0; k < s->ninputs && blame == SIZE_MAX; k++) {
    const char *vp = s->in[k].pointer;
    if (!case_active(s, i, k))
      continue;
    if (strcmp(rel, vp) == 0 || starts_with_ptr(rel, vp) || starts_with_ptr(vp, rel)) {
      blame = k;
      on_pointer = strncmp(msg, "unknown field", 13) == 0 &&
                   (strcmp(rel, vp) == 0 || starts_with_ptr(vp, rel));
    }
  }
  for (size_t k = 0; k < s->ninputs && blame == SIZE_MAX; k++) {
    const char *vp = s->in[k].pointer;
    size_t a = parent_len(rel), b = parent_len(vp);
    if (case_active(s, i, k) && a == b && strncmp(rel, vp, a) == 0)
      blame = k; /* a cross-field check of the object the entry varies */
  }
  char ptr[96];
  if (blame == SIZE_MAX)
    snprintf(ptr, sizeof ptr, "/inputs/vary");
  else if (on_pointer)
    snprintf(ptr, sizeof ptr, "/inputs/vary/%zu/pointer", blame);
  else if (s->in[blame].values && levels[blame] != SIZE_MAX)
    snprintf(ptr, sizeof ptr, "/inputs/vary/%zu/values/%zu", blame, levels[blame]);
  else
    snprintf(ptr, sizeof ptr, "/inputs/vary/%zu/range", blame);
  for (size_t q = 0; q < es->n; q++)
    if (strcmp(es->e[q].pointer, ptr) == 0 && strcmp(es->e[q].inner, rel) == 0) {
      es->e[q].others++;
      return;
    }
  if (es->n == STUDY_MAX_ERRORS) {
    es->dropped++;
    return;
  }
  struct case_error *ce = &es->e[es->n++];
  snprintf(ce->pointer, sizeof ce->pointer, "%s", ptr);
  snprintf(ce->inner, sizeof ce->inner, "%s", rel);
  ce->others = 0;
  /* "case 7 (/vehicle/body_mass = -1): /inputs/vehicle/body_mass: ..." */
  char what[200] = "";
  if (blame != SIZE_MAX) {
    char *v = api_dumps(json_object_get(vals, s->in[blame].pointer));
    snprintf(what, sizeof what, " (%s = %.60s%s)", s->in[blame].pointer, v ? v : "?",
             v && strlen(v) > 60 ? "..." : "");
    free(v);
  }
  snprintf(ce->message, sizeof ce->message, "case %zu%s: %s: %s", i, what, e_ptr, msg);
}

/* Resolves every case; appends the faults to ctx. */
static void validate_cases(const struct study *s, struct api_ctx *ctx)
{
  struct error_set *es = calloc(1, sizeof *es);
  size_t *levels = malloc((s->ninputs ? s->ninputs : 1) * sizeof *levels);
  size_t invalid = 0;
  if (!es || !levels) {
    api_ctx_error(ctx, "/inputs/vary", "out of memory validating the cases");
    goto done;
  }
  for (size_t i = 0; i < s->ncases; i++) {
    struct sim_err err = {0};
    json_t *vals = NULL, *errs = NULL;
    json_t *doc = case_doc(s, i, &vals, levels, &err);
    if (!doc) {
      api_ctx_error(ctx, err.field[0] ? err.field : "/inputs/vary", "case %zu: %s", i, err.text);
      goto done;
    }
    json_t *r = case_resolve(s, doc, &errs);
    if (!r) {
      invalid++;
      size_t q;
      const json_t *e;
      json_array_foreach(errs, q, e)
        add_case_error(es, s, i, vals, levels,
                       json_string_value(json_object_get(e, "pointer")),
                       json_string_value(json_object_get(e, "message")));
    }
    json_decref(r);
    json_decref(errs);
    json_decref(doc);
    json_decref(vals);
  }
  for (size_t q = 0; q < es->n; q++) {
    if (es->e[q].others)
      api_ctx_error(ctx, es->e[q].pointer, "%s (and %zu other case%s)", es->e[q].message,
                    es->e[q].others, es->e[q].others == 1 ? "" : "s");
    else
      api_ctx_error(ctx, es->e[q].pointer, "%s", es->e[q].message);
  }
  if (es->dropped)
    api_ctx_error(ctx, "/inputs/vary", "%zu further case errors not listed", es->dropped);
  if (invalid == s->ncases && s->ncases > 1)
    api_ctx_error(ctx, "/inputs/vary", "all %zu cases are invalid", s->ncases);
done:
  free(levels);
  free(es);
}

/* ---- the inputs */

static int is_keyword_token(const char *ptr)
{
  const char *last = strrchr(ptr, '/');
  return last && (strcmp(last, "/preset") == 0 || strcmp(last, "/parameter_set") == 0 ||
                  strcmp(last, "/type") == 0);
}

static void vary_check(json_t *e, const char *ptr, struct api_ctx *ctx)
{
  char p[160];
  const json_t *values = json_object_get(e, "values");
  const json_t *range = json_object_get(e, "range");
  if (!values == !range) {
    snprintf(p, sizeof p, "%s/%s", ptr, values ? "range" : "values");
    api_ctx_error(ctx, p, values ? "give either values or range, not both"
                                 : "values (a list) or range ([lo, hi]) is required");
    return;
  }
  if (values) {
    const char *extra = json_object_get(e, "count") ? "count" : json_object_get(e, "scale") ? "scale" : NULL;
    if (extra) {
      snprintf(p, sizeof p, "%s/%s", ptr, extra);
      api_ctx_error(ctx, p, "%s applies to a range, not to a values list", extra);
    }
    return;
  }
  double lo = json_number_value(json_array_get(range, 0));
  double hi = json_number_value(json_array_get(range, 1));
  snprintf(p, sizeof p, "%s/range/1", ptr);
  if (!(lo < hi))
    api_ctx_error(ctx, p, "a range [lo, hi] needs lo < hi (got %.9g, %.9g); one value: values",
                  lo, hi);
  const char *scale = json_string_value(json_object_get(e, "scale"));
  if (scale && strcmp(scale, "log") == 0 && !(lo > 0)) {
    snprintf(p, sizeof p, "%s/range/0", ptr);
    api_ctx_error(ctx, p, "a log range needs lo > 0 (got %.9g)", lo);
  }
}

static const char *const scale_enum[] = {"linear", "log", NULL};

static const struct api_field vary_fields[] = {
    {.name = "pointer", .type = API_F_STRING,
     .desc = "JSON Pointer (RFC 6901) of the varied member of base, e.g. "
             "/vehicle/suspension/stiffness; it may name a member base leaves to its preset, "
             "or an array entry (/vehicle/station_positions/0).",
     .flags = API_REQ, .max_items = STUDY_MAX_POINTER},
    {.name = "values", .type = API_F_JSON,
     .desc = "The values it takes (any JSON; a value for an object replaces the object whole).",
     .flags = API_OPT, .schema = "{\"type\": \"array\", \"minItems\": 1, \"maxItems\": 10000}"},
    {.name = "range", .type = API_F_ARRAY,
     .desc = "Instead of values: [lo, hi], in the unit of the member it names.", .flags = API_OPT,
     .min = -1e300, .max = 1e300, .min_items = 2, .max_items = 2},
    {.name = "count", .type = API_F_INTEGER, .unit = "-",
     .desc = "Levels of a range in full_factorial and one_at_a_time designs (lo and hi "
             "included); not used by latin_hypercube.",
     .flags = API_OPT, .min = 2, .max = STUDY_MAX_LEVELS},
    {.name = "scale", .type = API_F_ENUM,
     .desc = "Spacing of a range: linear (absent), or log (evenly spaced logarithms, lo > 0).",
     .flags = API_OPT, .enums = scale_enum},
    {.name = NULL}};

static const struct api_object vary_obj = {
    .name = "vary entry",
    .desc = "One varied input of a study: {pointer, values} or {pointer, range, count, scale}.",
    .fields = vary_fields,
    .check = vary_check,
};

static const struct api_field no_fields[] = {{.name = NULL}};

static const struct api_field lhs_fields[] = {
    {.name = "samples", .type = API_F_INTEGER, .unit = "-",
     .desc = "Cases n: each input cut into n equal strata, one case in each.", .flags = API_REQ,
     .min = 1, .max = STUDY_MAX_CASES},
    {.name = "seed", .type = API_F_INTEGER, .unit = "-",
     .desc = "splitmix64 seed of the permutations (and offsets) (MODEL 3).", .def = "0",
     .min = 0, .max = 9007199254740991.0},
    {.name = "jitter", .type = API_F_BOOLEAN,
     .desc = "false: each point at its stratum's centre; true: uniformly inside it.",
     .def = "false"},
    {.name = NULL}};

static const struct api_variant design_variants[] = {
    {"full_factorial", "Every combination of the levels (the last vary entry varies fastest).",
     no_fields, NULL},
    {"one_at_a_time", "Each vary entry's levels in turn, every other input at base.", no_fields,
     NULL},
    {"latin_hypercube", "n cases, one in every stratum of every input, strata paired at random.",
     lhs_fields, NULL},
    {NULL, NULL, NULL, NULL}};

static const struct api_object design_obj = {
    .name = "design",
    .desc = "How the cases are chosen.",
    .variants = design_variants,
};

/* The study's own faults first (process, base, pointers, outputs, case count); the cases only
 * when those pass. Replaces base by its resolution. */
static void study_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  char p[160];
  size_t nerr0 = json_array_size(ctx->errors);
  const char *proc = json_string_value(json_object_get(r, "process"));
  const struct api_catalogue *cat = ctx->catalogue;
  assert(cat); /* api_proc.c's resolutions set it */
  const struct api_process *target = cat->find(proc);
  if (!target || target == &api_proc_study) {
    char list[400] = "";
    const char *const *ids = cat->ids();
    for (size_t i = 0; ids[i]; i++)
      if (strcmp(ids[i], api_proc_study.id) != 0)
        api_list_add(list, sizeof list, ids[i], "\"");
    snprintf(p, sizeof p, "%s/process", ptr);
    if (target)
      api_ctx_error(ctx, p, "a study cannot run a study (put both vary lists in one study); "
                    "one of %s", list);
    else
      api_ctx_error(ctx, p, "unknown process \"%s\" (one of %s)", proc, list);
    return;
  }
  snprintf(p, sizeof p, "%s/base", ptr);
  json_t *base = api_resolve_object(target->inputs, json_object_get(r, "base"), NULL, p, ctx);
  if (!base) {
    if (json_array_size(ctx->errors) == nerr0)
      api_ctx_error(ctx, p, "out of memory resolving base");
    return;
  }
  json_object_set_new(r, "base", base);

  const json_t *vary = json_object_get(r, "vary");
  const char *design = json_string_value(json_object_get(json_object_get(r, "design"), "type"));
  int lhs = design && strcmp(design, "latin_hypercube") == 0;
  size_t k;
  const json_t *e;
  json_array_foreach(vary, k, e)
  {
    const char *vp = json_string_value(json_object_get(e, "pointer"));
    char why[200];
    snprintf(p, sizeof p, "%s/vary/%zu/pointer", ptr, k);
    if (!*vp) {
      api_ctx_error(ctx, p, "the pointer \"\" names the whole base: vary one of its members");
      continue;
    }
    if (pointer_walk(base, vp, NULL, why, sizeof why) < 0) {
      api_ctx_error(ctx, p, "%s", why);
      continue;
    }
    if (is_keyword_token(vp)) {
      api_ctx_error(ctx, p, "%s is resolved away in base: vary the object it belongs to whole "
                    "(pointer %.*s, values [{\"preset\": ...}, ...])", strrchr(vp, '/') + 1,
                    (int)parent_len(vp), vp);
      continue;
    }
    for (size_t q = 0; q < k; q++) {
      const char *op = json_string_value(json_object_get(json_array_get(vary, q), "pointer"));
      if (strcmp(op, vp) == 0 || starts_with_ptr(op, vp) || starts_with_ptr(vp, op)) {
        api_ctx_error(ctx, p, "%s overlaps vary entry %zu (%s): each member is varied by one "
                      "entry", vp, q, op);
        break;
      }
    }
    const json_t *count = json_object_get(e, "count");
    if (json_object_get(e, "range") && !lhs && !count) {
      snprintf(p, sizeof p, "%s/vary/%zu/count", ptr, k);
      api_ctx_error(ctx, p, "count (levels of the range) is required in a %s design",
                    design ? design : "full_factorial");
    } else if (lhs && count) {
      snprintf(p, sizeof p, "%s/vary/%zu/count", ptr, k);
      api_ctx_error(ctx, p, "count is not used by latin_hypercube (design/samples sets the "
                    "strata): remove it");
    }
  }
  const json_t *outputs = json_object_get(r, "outputs");
  json_array_foreach(outputs, k, e)
  {
    const char *op = json_string_value(e);
    char tok[STUDY_MAX_POINTER + 1];
    const char *q = op;
    int ok = op && *op == '/' && strlen(op) <= STUDY_MAX_POINTER;
    while (ok && *q)
      ok = next_token(&q, tok, sizeof tok) == 0;
    if (!ok) {
      snprintf(p, sizeof p, "%s/outputs/%zu", ptr, k);
      api_ctx_error(ctx, p, "must be a JSON Pointer into the case's result (RFC 6901, up to %d "
                    "characters), e.g. /summary/seat_absorbed_power", STUDY_MAX_POINTER);
    }
    for (size_t j = 0; ok && j < k; j++) {
      const char *oj = json_string_value(json_array_get(outputs, j)); /* NULL: not a string */
      if (oj && strcmp(oj, op) == 0) {
        snprintf(p, sizeof p, "%s/outputs/%zu", ptr, k);
        api_ctx_error(ctx, p, "%s is listed twice (also outputs/%zu)", op, j);
        break;
      }
    }
  }
  if (json_array_size(ctx->errors) > nerr0)
    return;

  struct study s;
  struct sim_err err = {0};
  if (study_init(&s, r, cat, &err) < 0) {
    api_ctx_error(ctx, ptr, "%s", err.text);
    return;
  }
  json_int_t max_cases = json_integer_value(json_object_get(r, "max_cases"));
  if (s.ncases > (size_t)max_cases) {
    char n[32];
    if (s.ncases == SIZE_MAX)
      snprintf(n, sizeof n, "over %d", STUDY_MAX_CASES * 10);
    else
      snprintf(n, sizeof n, "%zu", s.ncases);
    snprintf(p, sizeof p, "%s/%s", ptr, lhs ? "design/samples" : "max_cases");
    api_ctx_error(ctx, p, "the %s design has %s cases, more than max_cases (%lld; at most %d): "
                  "%s", design, n, (long long)max_cases, STUDY_MAX_CASES,
                  lhs ? "take fewer samples or raise max_cases"
                      : "vary fewer values or raise max_cases");
  } else {
    validate_cases(&s, ctx);
  }
  study_free(&s);
}

static const struct api_field study_fields[] = {
    {.name = "process", .type = API_F_STRING,
     .desc = "The process every case runs: any process id but study.", .flags = API_REQ,
     .max_items = 64},
    {.name = "base", .type = API_F_JSON,
     .desc = "That process's inputs, resolved and validated as if submitted alone; every case "
             "starts from them.",
     .def = "{}", .schema = "{\"type\": \"object\"}"},
    {.name = "vary", .type = API_F_OBJECT_ARRAY, .obj = &vary_obj,
     .desc = "The varied inputs.", .flags = API_REQ, .min_items = 1, .max_items = STUDY_MAX_VARY},
    {.name = "design", .type = API_F_OBJECT, .obj = &design_obj,
     .desc = "How the cases are chosen (full_factorial, one_at_a_time, latin_hypercube).",
     .def = "{\"type\": \"full_factorial\"}"},
    {.name = "outputs", .type = API_F_JSON,
     .desc = "JSON Pointers into each case's result, each a number or null per case (absent: "
             "every number of the result's summary, or of its entries; docs/parts/study.md).",
     .flags = API_OPT,
     .schema = "{\"type\": \"array\", \"items\": {\"type\": \"string\"}, \"minItems\": 1, "
               "\"maxItems\": 1000}"},
    {.name = "max_cases", .type = API_F_INTEGER, .unit = "-",
     .desc = "Most cases the design may have (refused beyond, before anything runs).",
     .def = "10000", .min = 1, .max = STUDY_MAX_CASES},
    {.name = NULL}};

API_PROCESS_INPUTS(study_inputs, "study", study_fields, study_check);

/* ---- running a case */

/* Members that are no default output: the run's description, and a case's error and
 * warnings (their numbers describe the warning, they are not results of the case). */
static int skipped_member(const char *key)
{
  return api_result_meta_member(key) || strcmp(key, "error") == 0 ||
         strcmp(key, "warnings") == 0;
}

/* Default outputs: every number-or-null leaf under v (pointer ptr) into out. */
static void collect_leaves(const json_t *v, char *ptr, size_t n, json_t *out, int *bad)
{
  size_t l = strlen(ptr);
  if (json_is_number(v) || json_is_null(v)) {
    if (json_object_set_new(out, ptr, json_deep_copy(v)) < 0)
      *bad = 1;
  } else if (json_is_object(v)) {
    const char *key;
    const json_t *m;
    json_object_foreach((json_t *)v, key, m)
    {
      if (skipped_member(key) || sim_ptr_append(ptr, n, key) < 0) {
        ptr[l] = '\0';
        continue;
      }
      collect_leaves(m, ptr, n, out, bad);
      ptr[l] = '\0';
    }
  } else if (json_is_array(v)) {
    for (size_t i = 0; i < json_array_size(v); i++) {
      char idx[24];
      snprintf(idx, sizeof idx, "%zu", i);
      if (sim_ptr_append(ptr, n, idx) == 0)
        collect_leaves(json_array_get(v, i), ptr, n, out, bad);
      ptr[l] = '\0';
    }
  }
}

/* The case's outputs {pointer: number or null} from its result (new reference). */
static json_t *case_outputs(const json_t *requested, const json_t *result)
{
  json_t *out = json_object();
  int bad = !out;
  if (json_is_array(requested)) {
    size_t i;
    const json_t *p;
    json_array_foreach(requested, i, p)
    {
      const json_t *v = result ? pointer_get(result, json_string_value(p)) : NULL;
      api_set(out, json_string_value(p), json_is_number(v) ? json_deep_copy(v) : json_null(),
              &bad);
    }
  } else if (result) {
    char ptr[STUDY_MAX_POINTER + 1] = "";
    const json_t *summary = json_object_get(result, "summary");
    if (json_is_object(summary)) {
      const char *key;
      const json_t *m;
      json_object_foreach((json_t *)summary, key, m)
      {
        snprintf(ptr, sizeof ptr, "/summary");
        if ((json_is_number(m) || json_is_null(m)) && sim_ptr_append(ptr, sizeof ptr, key) == 0)
          api_set(out, ptr, json_deep_copy(m), &bad);
      }
    } else {
      collect_leaves(result, ptr, sizeof ptr, out, &bad);
    }
  }
  return api_built(out, bad);
}

static size_t study_count(const json_t *r)
{
  struct study s;
  if (study_init(&s, r, NULL, NULL) < 0)
    return 0;
  size_t n = s.ncases;
  study_free(&s);
  return n;
}

/* Case i's resolved job document {"process", "inputs"}, or NULL with err. */
static json_t *study_case_job(const json_t *r, size_t i, const struct api_catalogue *cat,
                              struct sim_err *err)
{
  struct study s;
  json_t *vals = NULL, *errs = NULL, *job = NULL;
  if (!cat) {
    sim_err_set(err, SIM_E_INTERNAL, "", "a study case job without the process table");
    return NULL;
  }
  if (study_init(&s, r, cat, err) < 0)
    return NULL;
  if (i >= s.ncases) {
    sim_err_set(err, SIM_E_INVALID, "", "case %zu out of range (%zu cases)", i, s.ncases);
    study_free(&s);
    return NULL;
  }
  json_t *doc = case_doc(&s, i, &vals, NULL, err);
  json_t *in = doc ? case_resolve(&s, doc, &errs) : NULL;
  if (doc && !in)
    sim_err_set(err, SIM_E_INVALID, json_string_value(json_object_get(json_array_get(errs, 0),
                                                                      "pointer")),
                "case %zu: %s", i,
                json_string_value(json_object_get(json_array_get(errs, 0), "message")));
  if (in)
    job = json_pack("{s:s, s:o}", "process", s.target->id, "inputs", in);
  if (in && !job)
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
  json_decref(errs);
  json_decref(doc);
  json_decref(vals);
  study_free(&s);
  return job;
}

/* A case: {"index", "values", "outputs", "error"}. A run failure of the case is not an error
 * of the study (the case carries its problem document); cancellation, timeout and faults of
 * the service stop the whole job. */
static json_t *study_case(const json_t *r, size_t i, const struct api_control *ctl,
                          struct sim_err *err)
{
  struct study s;
  json_t *vals = NULL, *errs = NULL, *in = NULL, *res = NULL, *part = NULL, *problem = NULL;
  if (!ctl || !ctl->catalogue) { /* api_execute_case sets it */
    sim_err_set(err, SIM_E_INTERNAL, "", "a study case runs without the process table");
    return NULL;
  }
  if (study_init(&s, r, ctl->catalogue, err) < 0)
    return NULL;
  if (i >= s.ncases) {
    sim_err_set(err, SIM_E_INVALID, "", "case %zu out of range (%zu cases)", i, s.ncases);
    goto done;
  }
  json_t *doc = case_doc(&s, i, &vals, NULL, err);
  if (!doc)
    goto done;
  in = case_resolve(&s, doc, &errs);
  json_decref(doc);
  struct sim_err cerr = {0};
  if (!in) {
    problem = api_problem_invalid(errs); /* validated at submission: a changed build */
    errs = NULL;
  } else if (!(res = ctl->catalogue->execute(s.target->id, in, ctl, &cerr))) {
    if (cerr.code == SIM_E_CANCELLED || cerr.code == SIM_E_TIMEOUT ||
        cerr.code == SIM_E_NOMEM || cerr.code == SIM_E_INTERNAL) {
      *err = cerr;
      goto done;
    }
    problem = api_problem_from_err(&cerr);
  }
  json_t *outs = case_outputs(json_object_get(r, "outputs"), res);
  part = json_pack("{s:I, s:O, s:o, s:o}", "index", (json_int_t)i, "values", vals, "outputs",
                   outs, "error", problem ? problem : json_null());
  problem = NULL;
  if (!part)
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory building case %zu", i);
done:
  json_decref(problem);
  json_decref(res);
  json_decref(in);
  json_decref(errs);
  json_decref(vals);
  study_free(&s);
  return part;
}

/* ---- merging: the cases table and the rank correlations */

struct ranked {
  double v;
  size_t i;
};

static int ranked_cmp(const void *a, const void *b)
{
  double x = ((const struct ranked *)a)->v, y = ((const struct ranked *)b)->v;
  return (x > y) - (x < y);
}

/* Average ranks (1-based) of v into rank. Returns -1 on allocation failure. */
static int ranks(const double *v, size_t n, double *rank)
{
  struct ranked *r = malloc(n * sizeof *r);
  if (!r)
    return -1;
  for (size_t i = 0; i < n; i++)
    r[i] = (struct ranked){v[i], i};
  qsort(r, n, sizeof *r, ranked_cmp);
  for (size_t a = 0; a < n;) {
    size_t b = a + 1;
    while (b < n && r[b].v == r[a].v)
      b++;
    double avg = 0.5 * (double)(a + 1 + b); /* mean of ranks a+1 .. b */
    for (size_t q = a; q < b; q++)
      rank[r[q].i] = avg;
    a = b;
  }
  free(r);
  return 0;
}

double api_spearman(const double *x, const double *y, size_t n)
{
  if (n < 2)
    return NAN;
  double *rx = malloc(2 * n * sizeof *rx);
  if (!rx || ranks(x, n, rx) < 0 || ranks(y, n, rx + n) < 0) {
    free(rx);
    return NAN;
  }
  double *ry = rx + n;
  double mean = 0.5 * (double)(n + 1); /* the mean of any set of average ranks */
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < n; i++) {
    double a = rx[i] - mean, b = ry[i] - mean;
    sxy += a * b;
    sxx += a * a;
    syy += b * b;
  }
  free(rx);
  if (sxx == 0 || syy == 0)
    return NAN;
  return sxy / sqrt(sxx * syy);
}

static json_t *sensitivity(const struct study *s, const json_t *cases, const json_t *outputs)
{
  json_t *out = json_array();
  size_t n = json_array_size(cases);
  if (!out || n <= 3)
    return out;
  double *x = malloc(2 * n * sizeof *x);
  if (!x) {
    json_decref(out);
    return NULL;
  }
  double *y = x + n;
  int bad = 0;
  for (size_t k = 0; k < s->ninputs && !bad; k++) {
    if (!s->in[k].numeric)
      continue;
    size_t q;
    const json_t *op;
    json_array_foreach(outputs, q, op)
    {
      size_t m = 0;
      for (size_t i = 0; i < n; i++) {
        const json_t *c = json_array_get(cases, i);
        const json_t *xv = json_object_get(json_object_get(c, "values"), s->in[k].pointer);
        const json_t *yv = json_object_get(json_object_get(c, "outputs"), json_string_value(op));
        if (!case_active(s, i, k) || !json_is_null(json_object_get(c, "error")) ||
            !json_is_number(xv) || !json_is_number(yv))
          continue;
        x[m] = json_number_value(xv);
        y[m] = json_number_value(yv);
        m++;
      }
      double rho = m > 3 ? api_spearman(x, y, m) : NAN;
      json_t *e = json_pack("{s:s, s:O, s:o}", "input", s->in[k].pointer, "output", op,
                            "spearman", api_real(rho));
      if (!e || json_array_append_new(out, e) < 0)
        bad = 1;
    }
  }
  free(x);
  return api_built(out, bad);
}

static json_t *study_merge(const json_t *r, json_t *parts, struct sim_err *err)
{
  struct study s;
  json_t *outputs = NULL, *cases = NULL, *inputs = NULL, *doc = NULL;
  int bad = 0;
  if (study_init(&s, r, NULL, err) < 0)
    return NULL;
  const json_t *requested = json_object_get(r, "outputs");
  outputs = requested ? json_deep_copy(requested) : json_array();
  json_t *seen = json_object();
  cases = json_array();
  inputs = json_array();
  bad = !outputs || !seen || !cases || !inputs;
  size_t i;
  const json_t *part;
  if (!requested)
    json_array_foreach(parts, i, part)
    {
      const char *key;
      const json_t *v;
      json_object_foreach(json_object_get(part, "outputs"), key, v)
      if (!json_object_get(seen, key)) {
        api_set(seen, key, json_true(), &bad);
        if (json_array_append_new(outputs, json_string(key)) < 0)
          bad = 1;
      }
    }
  json_decref(seen);
  for (size_t k = 0; k < s.ninputs && !bad; k++)
    if (json_array_append_new(inputs, json_string(s.in[k].pointer)) < 0)
      bad = 1;
  json_array_foreach(parts, i, part)
  {
    if (bad)
      break;
    const json_t *po = json_object_get(part, "outputs");
    json_t *o = json_object();
    size_t q;
    const json_t *op;
    json_array_foreach(outputs, q, op)
    {
      const json_t *v = json_object_get(po, json_string_value(op));
      api_set(o, json_string_value(op), v ? json_deep_copy(v) : json_null(), &bad);
    }
    const json_t *e = json_object_get(part, "error");
    json_t *c = json_pack("{s:O, s:O, s:o, s:O}", "index", json_object_get(part, "index"),
                          "values", json_object_get(part, "values"), "outputs", o, "error",
                          e ? e : json_null());
    if (!c || json_array_append_new(cases, c) < 0)
      bad = 1;
  }
  json_t *sens = bad ? NULL : sensitivity(&s, cases, outputs);
  if (!bad && sens)
    doc = json_pack("{s:O, s:O, s:O, s:O, s:o}", "design", json_object_get(r, "design"),
                    "inputs", inputs, "outputs", outputs, "cases", cases, "sensitivity", sens);
  else
    json_decref(sens);
  if (!doc)
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory building the study result");
  json_decref(outputs);
  json_decref(cases);
  json_decref(inputs);
  study_free(&s);
  return doc;
}

/* CSV: index, the varied inputs, the outputs, error (one row per case). */
static void csv_cell(struct api_buf *b, const json_t *v)
{
  if (json_is_object(v) || json_is_array(v)) {
    char *t = api_dumps(v);
    json_t *s = t ? json_string(t) : NULL;
    api_csv_value(b, s);
    json_decref(s);
    free(t);
  } else {
    api_csv_value(b, v);
  }
}

static int study_csv(const json_t *result, struct api_buf *b)
{
  const json_t *cases = json_object_get(result, "cases");
  const json_t *inputs = json_object_get(result, "inputs");
  const json_t *outputs = json_object_get(result, "outputs");
  if (!json_is_array(cases) || !json_is_array(inputs) || !json_is_array(outputs))
    return -1;
  size_t i, q;
  const json_t *c, *p;
  api_buf_printf(b, "index");
  json_array_foreach(inputs, q, p)
  {
    api_buf_printf(b, ",");
    api_csv_value(b, p);
  }
  json_array_foreach(outputs, q, p)
  {
    api_buf_printf(b, ",");
    api_csv_value(b, p);
  }
  api_buf_printf(b, ",error\n");
  json_array_foreach(cases, i, c)
  {
    api_csv_value(b, json_object_get(c, "index"));
    json_array_foreach(inputs, q, p)
    {
      api_buf_printf(b, ",");
      csv_cell(b, json_object_get(json_object_get(c, "values"), json_string_value(p)));
    }
    json_array_foreach(outputs, q, p)
    {
      api_buf_printf(b, ",");
      csv_cell(b, json_object_get(json_object_get(c, "outputs"), json_string_value(p)));
    }
    api_buf_printf(b, ",");
    api_csv_value(b, json_object_get(json_object_get(c, "error"), "error"));
    api_buf_printf(b, "\n");
  }
  return 0;
}

const struct api_process api_proc_study = {
    .id = "study",
    .title = "Parameter study of any process",
    .description = "Many cases of another process: its base inputs with members varied by a "
                   "design (full factorial, one at a time, Latin hypercube); each case's "
                   "requested outputs, and their Spearman rank correlations with the inputs. "
                   "Each case's outputs are those of the same inputs submitted alone; a failed "
                   "case carries its problem document and the others still return.",
    .inputs = &study_inputs,
    .outputs_description = "{\"design\", \"inputs\": [pointers], \"outputs\": [pointers], "
                           "\"cases\": [{\"index\", \"values\": {pointer: value}, \"outputs\": "
                           "{pointer: number or null}, \"error\": null or problem}], "
                           "\"sensitivity\": [{\"input\", \"output\", \"spearman\"}]}",
    .case_count = study_count,
    .run_case = study_case,
    .merge = study_merge,
    .csv = study_csv,
    .case_job = study_case_job,
};
