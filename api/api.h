/*
 * api.h - job documents to core runs and back (API.md), shared by the CLI and the server.
 *
 * A job document is {"process": ID, "inputs": {...}}. Inputs are resolved (presets, stored
 * parameter sets, overrides, defaults) and validated against the field tables of api/, which
 * also generate the JSON Schemas the server publishes. A job stores its resolved inputs, so
 * executing resolved inputs again gives the same result byte for byte.
 *
 * Ownership: functions returning json_t * return a NEW reference unless said otherwise;
 * json_t * arguments are borrowed (never decref'd) unless the comment says "steals".
 */
#ifndef API_H
#define API_H

#include <jansson.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdio.h>

#include "sim_err.h"

/* ---- environment: how `{"parameter_set": "<id>"}` references are resolved */

/* Returns a new reference to the stored set {"kind": ..., "values": {...resolved...}} or NULL
 * with err filled (SIM_E_INVALID, "no such parameter set"). Provided by the server's store;
 * the CLI has none (then a parameter_set reference is an error naming the field). */
typedef json_t *(*api_lookup_fn)(void *ud, const char *id, struct sim_err *err);

struct api_env {
  api_lookup_fn lookup; /* may be NULL */
  void *lookup_ud;
};

/* ---- run control */

struct api_catalogue; /* api_internal.h */

struct api_control {
  atomic_int *cancel;                          /* nonzero: stop within one solver step */
  void (*progress)(void *ud, double percent);  /* 0..100; may be NULL */
  void *progress_ud;
  double deadline;                             /* CLOCK_MONOTONIC s; 0 = none */
  /* Tolerances (struct sim_control's): 0 = the defaults. api_execute and api_execute_case
   * set them from the inputs' `solver` object and `accuracy_check` (MODEL 5); callers leave
   * them 0. */
  double rtol, atol_scale, tol_factor;
  int integrator; /* struct sim_control's: SIM_INTEGRATOR_AUTO or _CVODE (solver.method) */
  /* The process table, for a process whose cases are other processes' jobs (the study): set
   * by api_execute_case; callers leave it NULL. */
  const struct api_catalogue *catalogue;
};

/* ---- processes
 *
 * Adding a process (e.g. hsu-validate, hsu-calibrate in api/api_rig*.c): in a file of its own
 * write the inputs as a field table (struct api_object with struct api_field entries,
 * api_internal.h; reuse api_obj_unit etc. for parameter objects) and define
 * `const struct api_process api_proc_<name>` (id, title, description, inputs, and either
 * `run` or the three case functions, plus `csv`); declare it in api_internal.h and add its
 * address to `processes` in api_proc.c in API.md's order. A new parameter-set kind (rig_data)
 * is one line in api_kind_table (api_kinds.c); presets are lines in api_preset_table.
 * Resolution, validation, defaults, schemas, descriptions, field docs and the CLI then cover
 * it with no other change. */

/* NULL-terminated list of process ids, in API.md's order. Static storage. */
const char *const *api_process_ids(void);
int api_process_known(const char *id);

/* OGC process summaries: [{"id","title","description","version","jobControlOptions",
 * "outputTransmission","links":[]}]. */
json_t *api_process_list(void);

/* OGC process description of one process, with "inputs" (each with its JSON Schema,
 * generated from the field tables) and "outputs". NULL if the process is unknown. */
json_t *api_process_description(const char *id);

/* JSON Schema of a process's whole inputs object, generated from the same field tables.
 * dialect API_SCHEMA_OGC: OGC API - Processes' schema dialect (OpenAPI 3.0 style, boolean
 * exclusiveMinimum; what api_process_description publishes per input); API_SCHEMA_2020_12:
 * JSON Schema draft 2020-12 (with "$schema"). NULL if the process is unknown. */
#define API_SCHEMA_OGC 0
#define API_SCHEMA_2020_12 1
json_t *api_input_schema(const char *process, int dialect);

/* Markdown tables of every parameter object's fields and every process's inputs (the
 * documentation's field tables). Caller frees. */
char *api_fields_markdown_all(void);

/* ---- inputs */

/* Validates and resolves a process's inputs. Returns the resolved inputs (every default and
 * preset applied, no "preset"/"parameter_set" left), or NULL with *errors set to a new array
 * of {"pointer": "/inputs/...", "message": "..."} (every offending field, not just the first). */
json_t *api_inputs_resolve(const char *process, const json_t *inputs, const struct api_env *env,
                           json_t **errors);

/* Resolves a parameter set's values for storage. kind: "hsu_unit", "vehicle", "road",
 * "rig_data". Pointers in *errors are relative to "/values". */
json_t *api_parameter_set_resolve(const char *kind, const json_t *values,
                                  const struct api_env *env, json_t **errors);

/* Presets: {"hsu_unit": {"paper-test-unit": {...}, ...}, "vehicle": {...}, "road": {...}}. */
json_t *api_presets(void);

/* ---- execution */

/* Runs a job on resolved inputs. Returns the result document (API.md "Result documents"),
 * or NULL with err filled (stroke_exceeded with time/chamber/station, ...). */
json_t *api_execute(const char *process, const json_t *resolved, const struct api_control *ctl,
                    struct sim_err *err);

/* Processes made of independent cases (hsu-sweep, ride-frequency-response, ride-compare) can
 * be spread over workers. api_case_count returns the number of cases (0: not splittable).
 * api_execute_case runs case i and returns its partial result (or NULL with err; for a sweep a
 * failing case is NOT an error: its partial result carries the error). api_merge_cases steals
 * `parts` (an array of the partial results in case order) and returns the same document that
 * api_execute would have returned. api_execute itself is implemented on these three, so both
 * paths give identical results. */
size_t api_case_count(const char *process, const json_t *resolved);
json_t *api_execute_case(const char *process, const json_t *resolved, size_t i,
                         const struct api_control *ctl, struct sim_err *err);
json_t *api_merge_cases(const char *process, const json_t *resolved, json_t *parts,
                        struct sim_err *err);

/* The full job document {"process", "inputs": resolved} of case i of a process whose cases
 * are jobs of their own (study): what running case i runs, and what the same job submitted
 * alone runs. NULL with err for other processes or i out of range. New reference. */
json_t *api_case_job(const char *process, const json_t *resolved, size_t i,
                     struct sim_err *err);

/* The accuracy comparison of MODEL 5: the largest change of any number of `result` against
 * `ref` (the same job at tighter tolerances), change = |x - x_ref| / (|x_ref| + 1e-3*s), s the
 * largest magnitude of the same member across ref (array indices taken as one member: the
 * stations, frequencies, cases of one array); so change <= 1e-3 is MODEL 5's bound
 * |x - x_ref| <= 1e-3*|x_ref| + 1e-6*s. Members "series", "solver", "units", "conventions"
 * and "message" (text) are left out, and so are the times of warnings (the first of a
 * periodic extreme's equal repeats); *_phase members differ modulo 2 pi. A member present in one and not the
 * other, a type or a string that differs, or a number that is null in one gives change
 * infinity. Writes the worst member's JSON
 * Pointer to member (NUL-terminated, "" if nothing differs). */
double api_result_change(const json_t *result, const json_t *ref, char *member, size_t size);

/* ---- documents out */

/* HTTP status for an error code (the one table: invalid 400, limit 413/400, run failures 422,
 * internal 500, ...). */
int api_err_status(int code);

/* RFC 9457 problem document for a failed run: {"type","title","status","detail","error",
 * and where set "time","chamber","station","field"}. */
json_t *api_problem_from_err(const struct sim_err *err);

/* The same document from its code (a sim_err_name; an unknown name is "internal") and its
 * other members (detail, time, chamber, station, field: api_problem_from_err's document without
 * type, title, status and error), as the store keeps a failure: api_problem_from_err(err) and
 * api_problem_of_code(its "error", its members) dump to the same bytes. */
json_t *api_problem_of_code(const char *name, const json_t *members);

/* The prefix of every problem type URI (RFC 9457 "type"): "urn:hsusim:problem:<slug>", the
 * slug an error name (sim_err_name) or one of the server's (srv_openapi.c's list). The one
 * definition: api/, the server and the store build their URIs from it. */
#define API_PROBLEM_URN "urn:hsusim:problem:"
/* The type URI of a slug into out[size]: a slug with a ':' is taken as a full URI. */
void api_problem_type(char *out, size_t size, const char *slug);

/* Problem document for invalid inputs: status 400, "errors": steals `errors`. */
json_t *api_problem_invalid(json_t *errors);

/* The result's table as CSV (series, or the sweep/compare/frequency-response table). Returns
 * malloc'd NUL-terminated text (caller frees) and its length in *len, or NULL if the result has
 * no table. */
char *api_result_to_csv(const char *process, const json_t *result, size_t *len);

/* JSON text of a document as both doors write it: compact, sorted as built, 17 significant
 * digits for reals (JSON_REAL_PRECISION(17)). Caller frees. */
char *api_dumps(const json_t *doc);

/* ---- text into fixed buffers
 *
 * Messages and JSON Pointers are built in fixed buffers and may hold client text (member
 * names, ids, preset names) of any length. Cutting such text at a byte count can split a
 * multibyte UTF-8 character; jansson then refuses the string (json_pack returns NULL), so a
 * cut text must never reach it. These are the one way to cut: only at code-point boundaries.
 * Client text is valid UTF-8 (jansson checks it when parsing), so every invalid byte in the
 * buffer comes from a cut (the end of a buffer, a "%.Ns", or a suffix taken at a byte offset). */

/* Removes from s, in place, every byte that is not part of a complete, valid UTF-8 sequence
 * (a character cut by a limit, at either end); valid text is unchanged. Returns the new
 * length. s may be NULL (returns 0). */
size_t api_utf8_clean(char *s);

/* 1 if s is valid UTF-8 (RFC 3629) throughout, else 0. */
int api_utf8_valid(const char *s);

/* vsnprintf/snprintf into out[size] followed by api_utf8_clean: the text is cut only at a
 * code-point boundary. Returns the length written (never more than size - 1); size > 0. */
int api_vfmt(char *out, size_t size, const char *fmt, va_list ap)
    __attribute__((format(printf, 3, 0)));
int api_fmt(char *out, size_t size, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
/* Appends name, between two `quote`s ("" for none), to the comma-separated list in
 * list[size] (", " before it unless the list is empty), cut like api_fmt when full. */
void api_list_add(char *list, size_t size, const char *name, const char *quote);

/* Client text quoted in a message, cut to fit out[size] (size > 3; API_CLIP_MAX is the usual
 * one) at a code-point boundary and marked "..." when cut. Returns out. */
#define API_CLIP_MAX 68
const char *api_clip(char *out, size_t size, const char *s);

/* Size of a JSON Pointer buffer (bytes with the NUL): pointers to long client member names are
 * cut beyond it, at a code-point boundary; what is left still names the member's path. */
#define API_PTR_MAX 160

/* JSON Pointer of member `key` under pointer `ptr` ("" for the document) into out[size]:
 * RFC 6901 escaping (~0, ~1), cut at a code-point boundary when it does not fit. */
void api_ptr_member(char *out, size_t size, const char *ptr, const char *key);

/* 1 if key names a member of a result document that describes the run instead of holding a
 * result: series (sampled curves), solver (statistics), units, conventions. The accuracy
 * comparison (api_accuracy.c) and a study's default outputs (api_study.c) both pass over
 * them, and each over a few members of its own (said there). */
int api_result_meta_member(const char *key);

/* ---- rig CSV imports (api_rig_import.c) */

/* Options of a rig CSV import (`hsusim rig-import` flags, or POST /parameter-sets query). */
struct api_rig_csv_opts {
  const char *columns;     /* NULL: header names, else positions 1,2,3; or "t,z,force[,velocity]"
                              as header names or 1-based column numbers */
  const char *length;      /* "m" | "mm" (NULL: m) */
  const char *force;       /* "N" | "kN" (NULL: N) */
  const char *time;        /* "s" | "ms" (NULL: s) */
  const char *velocity_sign; /* "compression" | "rebound" (NULL: compression) */
  const char *name;        /* record name (NULL: none) */
  double frequency;        /* Hz, 0: none (cycles from the z crossings) */
  int settle_cycles;       /* < 0: default */
};

/* The document {"kind": "rig_data", "name", "values"} of a CSV text (`hsusim rig-import`),
 * values resolved; or NULL with *errors (pointers "/values/...", sample pointers annotated
 * with their CSV line). */
json_t *api_rig_import_doc(const char *text, size_t len, const struct api_rig_csv_opts *o,
                           const char *name, json_t **errors);

/* The same import for a CSV text in memory (hsusimd: POST /parameter-sets with Content-Type
 * text/csv): opt(ud, name) gives each option as text or NULL: length (m|mm), force (N|kN),
 * time (s|ms), velocity_sign (compression|rebound), columns, name (default "rig record"),
 * frequency (Hz), settle_cycles. Returns the document {"kind": "rig_data", "name", "values"}
 * as rig-import prints it, or NULL with *errors a new array of {pointer, message}: "/query/NAME"
 * for a bad option, "/values/..." (naming CSV lines) for the data. */
json_t *api_rig_import_csv(const char *text, size_t len,
                           const char *(*opt)(void *ud, const char *name), void *ud,
                           json_t **errors);

#endif
