/*
 * api_internal.h - the field-table machinery and the process table behind api.h (private to
 * api/; the CLI and the server use api.h only).
 *
 * One table per parameter object (struct api_object: its fields, or its variants, each a
 * NULL-terminated array of struct api_field) is the single statement of every input fact:
 * name, type, unit, description, default, limits. From it come
 *   - resolution: presets / parameter sets / overrides / defaults (api_resolve_object),
 *   - strict validation: unknown field, wrong type, out of range, array length (same walk),
 *   - the preset listing (presets are input documents resolved through the same tables),
 *   - the JSON Schemas of the process descriptions (api_schema_object),
 *   - the markdown field tables of docs/parts/api-cli.md (`hsusim fields`).
 *
 * Adding a process: write its input table (a struct api_object whose fields are the process
 * inputs) and a `const struct api_process api_proc_<name>` (run functions) in a file of its
 * own, declare it below and add it to the list in api_proc.c (API.md's order). Nothing else.
 */
#ifndef API_INTERNAL_H
#define API_INTERNAL_H

#include <jansson.h>
#include <stddef.h>

#include "api.h"
#include "hsu.h"
#include "sim_err.h"
#include "ride.h"

/* ---- field tables */

enum api_ftype {
  API_F_NUMBER,       /* JSON number, stored as a real */
  API_F_INTEGER,      /* JSON integer */
  API_F_BOOLEAN,
  API_F_ENUM,         /* string, one of `enums` */
  API_F_STRING,       /* free string (names), 1..max_items characters */
  API_F_ARRAY,        /* array of numbers, min_items..max_items, each in [min, max] */
  API_F_STATION,      /* one number for every station or one per station (same limits) */
  API_F_OBJECT,       /* nested parameter object described by `obj` */
  API_F_OBJECT_ARRAY, /* array of objects described by `obj` (ride-compare's vehicles) */
  API_F_JSON          /* a JSON value no table describes (study's base, vary values, outputs):
                         its JSON type and length come from `schema`, the rest is checked by the
                         object's check function */
};

/* flags */
#define API_REQ 0x01u      /* required (when the object has no preset / parameter set base) */
#define API_OPT 0x02u      /* optional without a default: absent stays absent */
#define API_MINX 0x04u     /* min is exclusive */
#define API_MAXX 0x08u     /* max is exclusive */
#define API_INCR 0x10u     /* ARRAY: strictly increasing */
#define API_ALWAYS 0x20u   /* with API_REQ: required even when the object starts from a base
                              (the schema lists it in "required" unconditionally) */

struct api_object;

struct api_field {
  const char *name;            /* the API name (MODEL.md's table names) */
  enum api_ftype type;
  const char *unit;            /* SI unit ("m^2", "N s/m", "-" for dimensionless); NULL: none */
  const char *desc;            /* one sentence */
  const char *def;             /* default as JSON text (numbers, arrays, strings, objects) */
  unsigned flags;              /* API_REQ, API_OPT, API_MINX, API_MAXX, API_INCR */
  double min, max;             /* NUMBER/INTEGER/ARRAY/STATION element limits */
  size_t min_items, max_items; /* ARRAY/STATION/OBJECT_ARRAY lengths; STRING length */
  const char *const *enums;    /* ENUM: NULL-terminated */
  const struct api_object *obj;/* OBJECT, OBJECT_ARRAY */
  const char *schema;          /* JSON: its JSON Schema as JSON text ("type" object or array,
                                  "minItems"/"maxItems" are enforced by the resolver) */
};

struct api_ctx;

/* Cross-field check of a resolved object: appends errors (pointers under ptr) with
 * api_ctx_error. Called only when the object's own fields resolved without error. */
typedef void (*api_check_fn)(json_t *resolved, const char *ptr, struct api_ctx *ctx);

struct api_variant {
  const char *type;               /* value of the "type" member */
  const char *desc;
  const struct api_field *fields; /* NULL-terminated (name == NULL) */
  api_check_fn check;             /* may be NULL */
};

struct api_object {
  const char *name;               /* "unit", "excitation", ... (documentation, schema title) */
  const char *kind;               /* preset / parameter-set kind ("hsu_unit", "vehicle", ...);
                                     NULL: neither `preset` nor `parameter_set` is accepted */
  const char *desc;
  const struct api_field *fields; /* plain object: NULL-terminated; NULL for a variant object */
  const struct api_variant *variants; /* variant object: NULL-terminated (type == NULL) */
  const char *default_preset;     /* used when the object is absent; NULL: none */
  api_check_fn check;             /* may be NULL */
};

/* Resolution context: the environment and the growing error array. */
struct api_ctx {
  const struct api_env *env;
  json_t *errors;                 /* array of {"pointer", "message"} */
  int depth;                      /* preset / parameter-set nesting guard */
  size_t lost;                    /* errors that could not be recorded (out of memory) */
  const struct api_catalogue *catalogue; /* the process table (the study's check); may be NULL */
};

/* Appends {"pointer", "message"} (api_ctx.c) to ctx->errors; message and pointer are cut at code-point
 * boundaries. Never drops an error: if the document cannot be built a fixed one is appended,
 * and if even that fails (out of memory) ctx->lost counts it. */
void api_ctx_error(struct api_ctx *ctx, const char *ptr, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/* Errors recorded so far (appended or lost): what "did resolution fail" is decided by. */
size_t api_ctx_nerr(const struct api_ctx *ctx);
/* The JSON type of v for a message ("an object", "a string", "null", ...); integers: 1 to
 * call an integer "an integer", 0 "a number". Static storage. */
const char *api_type_name(const json_t *v, int integers);

/* Resolves `in` (borrowed, may be NULL: absent) against table o, starting from `base`
 * (borrowed resolved value inherited from an enclosing preset, may be NULL). Returns a new
 * resolved object, or NULL with errors appended to ctx (pointers under ptr). An absent object
 * without base or default preset returns NULL without an error (the caller decides). */
json_t *api_resolve_object(const struct api_object *o, const json_t *in, const json_t *base,
                           const char *ptr, struct api_ctx *ctx);

/* JSON Schema of an object. dialect: API_SCHEMA_OGC or API_SCHEMA_2020_12 (api.h). */
json_t *api_schema_object(const struct api_object *o, int dialect);

/* Markdown table(s) of an object's fields (one per variant), appended to a growing buffer
 * (api_buf_printf: api_text.c). */
struct api_buf {
  char *p;
  size_t len, cap;
  int failed; /* allocation failure */
};
void api_buf_printf(struct api_buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void api_fields_markdown(const struct api_object *o, struct api_buf *b);

/* Field lookup in a table (NULL if unknown; api_ctx.c). */
const struct api_field *api_field_find(const struct api_field *fields, const char *name);
const struct api_variant *api_variant_find(const struct api_object *o, const char *type);

/* ---- presets (api_tables.c) */

struct api_preset {
  const char *kind;   /* "hsu_unit", "vehicle", "suspension" */
  const char *name;
  const char *desc;
  const char *json;   /* the preset as an input document (may itself start from a preset) */
};
extern const struct api_preset api_preset_table[]; /* terminated by kind == NULL */
const struct api_preset *api_preset_find(const char *kind, const char *name);

/* The parameter-set kinds: kind -> table (terminated by kind == NULL; api_kinds.c). */
struct api_kind {
  const char *kind;
  const struct api_object *obj;
};
extern const struct api_kind api_kind_table[];

/* Shared object tables (api_tables.c). */
extern const struct api_object api_obj_unit, api_obj_excitation, api_obj_vehicle,
    api_obj_suspension, api_obj_road, api_obj_compare_vehicle;
extern const struct api_object api_obj_course; /* ride-limit's base course (api_limit.c) */

/* Limits not owned by the core headers. */
#define API_MAX_HSU_SAMPLES 1000000   /* output samples of one HSU run (cycles*spc + 1) */
#define API_MAX_HSU_RECORD 1000000    /* samples excitation / fit data points */
#define API_MAX_SWEEP_VALUES 100      /* amplitudes, frequencies of a sweep */
#define API_MAX_COMPARE_VEHICLES 16

/* ---- solver control (api_accuracy.c, MODEL 5) */

extern const struct api_object api_obj_solver;
#define API_ACCURACY_FACTOR 0.01 /* the accuracy check's tolerances, times the job's */
/* The two inputs of every process that integrates: put them in its field table. */
#define API_SOLVER_FIELDS                                                                     \
  {.name = "solver", .type = API_F_OBJECT, .obj = &api_obj_solver,                            \
   .desc = "Integrator tolerances {rtol, atol_scale} (MODEL 5); absent: the defaults."},      \
  {.name = "accuracy_check", .type = API_F_BOOLEAN, .def = "false",                           \
   .desc = "Run the job again with tolerances 100 times tighter and report "                 \
           "solver.accuracy {max_relative_change, member}."}
/* 1 if the resolved inputs ask for the accuracy check. */
int api_accuracy_requested(const json_t *resolved);
/* *out = *ctl (or zeros) with the tolerances of the resolved inputs; tight: times
 * API_ACCURACY_FACTOR. */
void api_solver_control(const json_t *resolved, const struct api_control *ctl, int tight,
                        struct api_control *out);
/* Gives a result a top-level "solver" object with the tolerances used (taken from its runs'
 * solver members; null when its cases differ). Returns 0 or -1 (memory). */
int api_result_solver(json_t *doc);
/* Adds solver.accuracy from the tight run's result. Returns 0 or -1 (memory). */
int api_result_accuracy(json_t *doc, const json_t *tight);

/* ---- processes */

/* The inputs object of process `id`: "<id> inputs", its field table and its cross-field check
 * (NULL: none). */
#define API_PROCESS_INPUTS(var, id, fields_, check_)                                           \
  static const struct api_object var = {                                                      \
      .name = id " inputs", .desc = "Inputs of " id ".", .fields = fields_, .check = check_}

struct api_process {
  const char *id;
  const char *title;
  const char *description;
  const struct api_object *inputs;      /* the process inputs as one object table */
  const char *outputs_description;      /* the result document, one paragraph */
  /* Unsplit run (NULL when the process is made of cases). */
  json_t *(*run)(const json_t *resolved, const struct api_control *ctl, struct sim_err *err);
  /* Case-split run (all three NULL when `run` is set). */
  size_t (*case_count)(const json_t *resolved);
  json_t *(*run_case)(const json_t *resolved, size_t i, const struct api_control *ctl,
                      struct sim_err *err);
  json_t *(*merge)(const json_t *resolved, json_t *parts, struct sim_err *err); /* borrows parts */
  /* CSV of a result: fills b; returns 0, or -1 if the result has no table. May be NULL. */
  int (*csv)(const json_t *result, struct api_buf *b);
  /* Case i as a job of its own {"process", "inputs"} (study); NULL: cases are not jobs. */
  json_t *(*case_job)(const json_t *resolved, size_t i, const struct api_catalogue *cat,
                      struct sim_err *err);
};

/* The process table as a process that runs other processes (the study) sees it. api_proc.c
 * hands it down (struct api_ctx, struct api_control, case_job) instead of the study calling
 * back into the table, so that the two files are not in a circle. */
struct api_catalogue {
  const struct api_process *(*find)(const char *id);
  const char *const *(*ids)(void); /* NULL-terminated, in API.md's order */
  json_t *(*execute)(const char *process, const json_t *resolved, const struct api_control *ctl,
                     struct sim_err *err); /* api_execute */
};

extern const struct api_process api_proc_hsu_sine, api_proc_hsu_sweep, api_proc_hsu_fit,
    api_proc_ride, api_proc_ride_compare, api_proc_ride_frequency_response, api_proc_ride_modes;
extern const struct api_process api_proc_ride_limit; /* api_limit.c */
extern const struct api_process api_proc_study; /* api_study.c */

const struct api_process *api_process_find(const char *id);

/* The names of enum hsu_gas_model, in its order (api_convert.c; hsu_params.h names it). */
extern const char *const api_gas_models[];

/* ---- helpers shared by the process files (api_util.c) */

/* Number / integer / boolean / string member of a resolved object. A missing member is a
 * bug in the tables (the resolver always fills it): these then return 0 / "" and set *bad. */
double api_num(const json_t *o, const char *name, int *bad);
long long api_int(const json_t *o, const char *name, int *bad);
int api_bool(const json_t *o, const char *name, int *bad);
const char *api_str(const json_t *o, const char *name, int *bad);
/* Index of a string member in the NULL-terminated list `names` (an enum's value); -1 and *bad
 * if it is missing or not in the list. */
int api_enum(const json_t *o, const char *name, const char *const *names, int *bad);
/* Number array member copied into a new malloc'd array (*n its length); NULL + *bad if absent
 * or on allocation failure (then *bad = 2). */
double *api_num_array(const json_t *o, const char *name, size_t *n, int *bad);

/* The end of a converter that malloc'd two arrays *a and *b (api_road_to_core, the
 * excitation): 0 when bad is 0; else both freed and set to NULL, and -1 with err at field
 * (bad 2: out of memory; otherwise internal, with the message unresolved). */
int api_arrays_end(int bad, double **a, double **b, const char *field, const char *unresolved,
                   struct sim_err *err);

/* json_real that never produces NaN/inf in a document: non-finite -> null. New reference. */
json_t *api_real(double v);
/* Array of reals from a C array (new reference). */
json_t *api_real_array(const double *v, size_t n);
/* json_object_set_new that records failures in *bad. */
void api_set(json_t *o, const char *key, json_t *v, int *bad);
/* The end of building o with api_set: o, or NULL (o freed) when bad says a member failed. */
json_t *api_built(json_t *o, int bad);
/* Likewise for a process's result document: when bad, also err = out of memory. */
json_t *api_result_built(json_t *o, int bad, struct sim_err *err);
/* The merged document of a swept process's cases: {key: a copy of parts, "failed_cases",
 * "warned_cases" (when warned is set), "units": units, "conventions": conventions} (both
 * taken over); NULL with err when out of memory. */
json_t *api_cases_doc(const char *key, const json_t *parts, int warned, json_t *units,
                      json_t *conventions, struct sim_err *err);

/* HSU unit parameters from a resolved unit object (api_convert.c). Returns 0 or -1 with err
 * (internal). */
int api_unit_to_params(const json_t *unit, struct hsu_params *p, struct sim_err *err);

/* Core vehicle / road from resolved objects (api_convert.c). Profile arrays of the road are
 * malloc'd into *xbuf, *zbuf (caller frees; NULL for other roads). Return 0 or -1 (err). */
int api_vehicle_to_core(const json_t *v, struct ride_vehicle *rv, struct sim_err *err);
int api_road_to_core(const json_t *r, struct ride_road *rr, double **xbuf, double **zbuf,
                     struct sim_err *err);

/* sim_control from api_control; progress is mapped onto [lo, hi] percent. */
struct api_progress_map {
  const struct api_control *ctl;
  double lo, hi;
};
void api_hsu_control(const struct api_control *ctl, struct api_progress_map *map,
                     struct sim_control *hc);

/* sim_err_prefix for a named field only: a run failure without a field keeps field "". */
void api_err_prefix(struct sim_err *err, const char *prefix);

/* The solver statistics object. */
json_t *api_solver_json(const struct sim_solver_stats *s);

/* ---- validity diagnostics (MODEL 6.1, api_warn.c) */
/* Appends one warning object per core warning w[0..n-1] ({code, message, value, limit,
 * chamber, station (if > 0), time}) to the array arr. Returns 0 or -1 (out of memory). */
int api_warnings_append(json_t *arr, const struct hsu_warning *w, int n, int station);
/* Sets the five diagnostic members (max_pressure, min_pressure, max_jet_velocity,
 * min_gas_volume_fraction, mean_dissipated_power) on o. Returns 0 or -1. */
int api_diag_members(json_t *o, const struct hsu_diag *d);
/* The one-sentence explanation of a warning code (enum hsu_warning_code); "" if unknown. */
const char *api_warning_explain(int code);
/* One CSV cell: the distinct codes of a warnings array in code order, joined by ';'. */
void api_warning_codes_csv(struct api_buf *b, const json_t *warnings);
/* The end of a case's CSV row: ",WARNING-CODES,ERROR-CODE\n" of case c (its "warnings" and
 * its problem document's "error"; empty cells where it has none). */
void api_csv_case_end(struct api_buf *b, const json_t *c);
/* A single run's result without series as CSV: the header line of names and "warnings", then
 * the members of result's "summary" and its warning codes. -1 when it has no summary. */
int api_csv_summary(const json_t *result, const char *const *names, struct api_buf *b);
/* The CSV of a result whose array `key` holds the cases (hsu-sweep's "cases", ride-compare's
 * "results"): header(b) and ",warnings,error\n", then a row per case, row(b, case) and
 * api_csv_case_end. -1 when the result has no such array. */
int api_cases_csv(const json_t *result, const char *key, void (*header)(struct api_buf *b),
                  void (*row)(struct api_buf *b, const json_t *c), struct api_buf *b);

/* Spearman rank correlation of x and y (n pairs; ties get their average rank), or NaN when it
 * is undefined (n < 2, or x or y constant) or on allocation failure (api_study.c). */
double api_spearman(const double *x, const double *y, size_t n);

/* CSV helpers (api_text.c): a number in the shortest form that reads back to the same double (%g with
 * 1..17 digits), a JSON value cell (empty for null / missing). */
void api_csv_number(struct api_buf *b, double x);
void api_csv_value(struct api_buf *b, const json_t *v);
/* Cells over a NULL-terminated name list, comma-separated, with a comma before the first too
 * when lead is set: the names themselves (a header), the members of o of those names, or the
 * k-th elements of o's arrays of those names (a row of series columns). */
void api_csv_names(struct api_buf *b, const char *const *names, int lead);
void api_csv_members(struct api_buf *b, const json_t *o, const char *const *names, int lead);
void api_csv_elements(struct api_buf *b, const json_t *o, const char *const *names, size_t k,
                      int lead);
/* Series columns as a table: the header line of names, then one line per element of the
 * array o[length] (k = 0, 1, ...) with the k-th elements of o's arrays. */
void api_csv_columns(struct api_buf *b, const json_t *o, const char *const *names,
                     const char *length);

#include "api_rig.h" /* hsu-validate, hsu-calibrate, kind rig_data (api_rig.c) */

#endif
