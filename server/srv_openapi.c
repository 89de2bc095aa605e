/*
 * srv_openapi.c - GET /api: the OpenAPI 3.0 document of the whole service, and GET /api.html,
 * a human-readable page generated from the same document.
 *
 * The document is generated, not written by hand: every process's execute request embeds the
 * JSON Schema of its inputs from api/'s field tables (api_input_schema, OGC dialect, which is
 * the OpenAPI 3.0 Schema Object: boolean exclusiveMinimum, no "$schema"), exactly as
 * GET /processes/{id} publishes them; the process ids, titles and descriptions come from
 * api_process_list; the parameter-set kinds from api_presets; the problem types from the table
 * below plus every error code of api/ (sim_err_name, api_err_status). The document is built
 * once (pthread_once) and served as the same bytes afterwards.
 *
 * Paths: one POST /processes/<id>/execution per process (concrete paths, so that each carries
 * its own request schema; OpenAPI matches concrete paths before templated ones), the other
 * resources with their path and query parameters, responses and media types.
 */
#include "srv_openapi.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define OAS_TYPE "application/vnd.oai.openapi+json;version=3.0"

/* Every problem type the server itself emits (srv_problem / srv_reply_problem / the store),
 * with its HTTP status. api/'s run and input errors are added from sim_err_name. A test
 * (tests/it_srv_openapi.py) checks that every type literal in server/ is listed here. */
static const struct {
  const char *type; /* slug of urn:hsusim:problem:<slug>, or a full URI */
  int status;
  const char *title;
} problem_types[] = {
    {OGC_EXC "no-such-process", 404, "No such process"},
    {OGC_EXC "no-such-job", 404, "No such job"},
    {OGC_EXC "result-not-ready", 404, "Result not ready"},
    {"invalid-json", 400, "Malformed JSON"},
    {"json-too-deep", 400, "JSON nested too deep"},
    {"invalid-body", 400, "Invalid request body"},
    {"invalid-parameter", 400, "Invalid query parameter"},
    {"unauthorized", 401, "Unauthorized"},
    {"path-escape", 403, "Forbidden"},
    {"preset-read-only", 403, "Forbidden"},
    {"not-found", 404, "Not found"},
    {"no-such-parameter-set", 404, "No such parameter set"},
    {"no-such-case", 404, "No such case"},
    {"method-not-allowed", 405, "Method not allowed"},
    {"no-table", 406, "Not acceptable"},
    {"payload-too-large", 413, "Payload too large"},
    {"unsupported-media-type", 415, "Unsupported media type"},
    {"run-failed", 422, "The run failed"},
    {"abandoned", 500, "Job abandoned"},
    {"queue-full", 503, "Service unavailable"},
    {"busy", 503, "Service unavailable"},
    {"shutting-down", 503, "Service unavailable"},
    {"store-unavailable", 503, "Service unavailable"},
    {"not-ready", 503, "Not ready"},
};
#define N_PROBLEMS (sizeof problem_types / sizeof problem_types[0])

/* api/'s error codes: SIM_E_INVALID .. SIM_E_INTERNAL (sim_err.h). */
#define FIRST_API_CODE SIM_E_INVALID
#define LAST_API_CODE SIM_E_INTERNAL

static json_t *ref(const char *where, const char *name)
{
  char r[160];
  api_fmt(r, sizeof r, "#/components/%s/%s", where, name);
  return json_pack("{s:s}", "$ref", r);
}

static json_t *content(const char *media, json_t *schema)
{
  return json_pack("{s:{s:o}}", media, "schema", schema);
}

/* A response with one JSON body. */
static json_t *resp(const char *desc, const char *media, json_t *schema)
{
  json_t *r = json_pack("{s:s}", "description", desc);
  if (media)
    json_object_set_new(r, "content", content(media, schema));
  else
    json_decref(schema);
  return r;
}

/* The problem types of one HTTP status, as a sentence for the response's description. */
static json_t *problem_response(int status)
{
  char desc[1600];
  int k = api_fmt(desc, sizeof desc, "RFC 9457 problem document. Types:");
  int any = 0;
  for (size_t i = 0; i < N_PROBLEMS; i++) {
    if (problem_types[i].status != status)
      continue;
    char u[200];
    api_problem_type(u, sizeof u, problem_types[i].type);
    k += api_fmt(desc + k, k < (int)sizeof desc ? sizeof desc - (size_t)k : 0, "%s %s",
                  any ? "," : "", u);
    any = 1;
  }
  for (int c = FIRST_API_CODE; c <= LAST_API_CODE; c++) {
    if (api_err_status(c) != status)
      continue;
    k += api_fmt(desc + k, k < (int)sizeof desc ? sizeof desc - (size_t)k : 0,
                  "%s " API_PROBLEM_URN "%s", any ? "," : "", sim_err_name(c));
    any = 1;
  }
  if (!any)
    api_fmt(desc, sizeof desc, "RFC 9457 problem document.");
  else if (k < (int)sizeof desc - 1)
    strcat(desc, ".");
  return resp(desc, "application/problem+json", ref("schemas", "exception"));
}

static const int problem_statuses[] = {400, 401, 403, 404, 405, 406, 413, 415, 422, 500, 503};

static json_t *problem_ref(int status)
{
  char name[32];
  api_fmt(name, sizeof name, "problem%d", status);
  return ref("responses", name);
}

/* ---- components.schemas (the OGC documents, the way this service fills them) */

static json_t *str(const char *desc)
{
  return json_pack("{s:s, s:s}", "type", "string", "description", desc);
}

static json_t *link_schema(void)
{
  return json_pack("{s:s, s:[s,s], s:{s:o, s:o, s:o, s:o, s:o}}", "type", "object", "required",
                   "href", "rel", "properties", "href", str("target URI"), "rel",
                   str("relation type"), "type", str("media type of the target"), "title",
                   str("title of the target"), "hreflang", str("language of the target"));
}

static json_t *links(void)
{
  return json_pack("{s:s, s:o}", "type", "array", "items", ref("schemas", "link"));
}

static json_t *status_info_schema(void)
{
  json_t *p = json_object();
  json_object_set_new(p, "jobID", str("job id (UUID)"));
  json_object_set_new(p, "processID", str("process id"));
  json_object_set_new(p, "type", json_pack("{s:s, s:[s]}", "type", "string", "enum", "process"));
  json_object_set_new(p, "status",
                      json_pack("{s:s, s:[s,s,s,s,s]}", "type", "string", "enum", "accepted",
                                "running", "successful", "failed", "dismissed"));
  json_object_set_new(p, "message", str("human-readable state, or the error of a failed job"));
  const char *times[] = {"created", "started", "finished", "updated"};
  for (int i = 0; i < 4; i++)
    json_object_set_new(p, times[i],
                        json_pack("{s:s, s:s}", "type", "string", "format", "date-time"));
  json_object_set_new(p, "progress", json_pack("{s:s, s:i, s:i}", "type", "integer", "minimum",
                                               0, "maximum", 100));
  json_object_set_new(p, "tags", json_pack("{s:s, s:{s:s}}", "type", "array", "items", "type",
                                           "string"));
  json_object_set_new(p, "priority", json_pack("{s:s}", "type", "integer"));
  json_object_set_new(p, "attempts",
                      json_pack("{s:s, s:s}", "type", "integer", "description",
                                "number of starts (restarts after a crash count)"));
  json_object_set_new(p, "links", links());
  return json_pack("{s:s, s:[s,s,s], s:o}", "type", "object", "required", "jobID", "status",
                   "type", "properties", p);
}

static json_t *exception_schema(void)
{
  json_t *p = json_object();
  json_object_set_new(p, "type", str("problem type URI (see the responses' descriptions)"));
  json_object_set_new(p, "title", str("short summary of the problem type"));
  json_object_set_new(p, "status", json_pack("{s:s}", "type", "integer"));
  json_object_set_new(p, "detail", str("explanation of this occurrence"));
  json_object_set_new(p, "instance", str("URI of this occurrence"));
  json_object_set_new(p, "error", str("machine-readable error of a failed run (stroke_exceeded, "
                                      "invalid_pressure, solver_failure, cancelled, timeout)"));
  json_object_set_new(p, "time", json_pack("{s:s, s:s}", "type", "number", "description",
                                           "simulated time of the failure, s"));
  json_object_set_new(p, "chamber", json_pack("{s:s, s:[s,s,s]}", "type", "string", "enum",
                                              "upper", "lower", "gas"));
  json_object_set_new(p, "station", json_pack("{s:s, s:i}", "type", "integer", "minimum", 1));
  json_object_set_new(p, "field", str("JSON Pointer of the offending input"));
  json_object_set_new(
      p, "errors",
      json_pack("{s:s, s:{s:s, s:{s:o, s:o, s:o}}}", "type", "array", "items", "type", "object",
                "properties", "pointer", str("JSON Pointer of an offending member of the body"),
                "parameter", str("name of an offending query parameter"), "message",
                str("what is wrong and the limit")));
  return json_pack("{s:s, s:[s], s:o}", "type", "object", "required", "type", "properties", p);
}

static json_t *process_summary_schema(void)
{
  json_t *p = json_object();
  json_object_set_new(p, "id", str("process id"));
  json_object_set_new(p, "title", str("title"));
  json_object_set_new(p, "description", str("description"));
  json_object_set_new(p, "version", str("version"));
  json_object_set_new(p, "jobControlOptions",
                      json_pack("{s:s, s:{s:s, s:[s,s,s]}}", "type", "array", "items", "type",
                                "string", "enum", "sync-execute", "async-execute", "dismiss"));
  json_object_set_new(p, "outputTransmission",
                      json_pack("{s:s, s:{s:s, s:[s,s]}}", "type", "array", "items", "type",
                                "string", "enum", "value", "reference"));
  json_object_set_new(p, "links", links());
  return json_pack("{s:s, s:[s,s], s:o}", "type", "object", "required", "id", "version",
                   "properties", p);
}

static json_t *process_schema(void)
{
  json_t *io = json_pack(
      "{s:s, s:{s:s, s:{s:o, s:o, s:{s:s}, s:{s:s}, s:{s:s}}}}", "type", "object",
      "additionalProperties", "type", "object", "properties", "title", str("title"),
      "description", str("description"), "schema", "type", "object", "minOccurs", "type",
      "integer", "maxOccurs", "type", "integer");
  json_t *outs = json_deep_copy(io);
  return json_pack("{s:[o, {s:s, s:{s:o, s:o}}]}", "allOf", ref("schemas", "processSummary"),
                   "type", "object", "properties", "inputs", io, "outputs", outs);
}

static json_t *tags_schema(void)
{
  return json_pack("{s:s, s:i, s:{s:s, s:i, s:i}, s:s}", "type", "array", "maxItems", 16,
                   "items", "type", "string", "minLength", 1, "maxLength", 64, "description",
                   "labels to find the job by (GET /jobs?tag=)");
}

/* The execute request of one process: OGC's execute document with this process's inputs. */
static json_t *execute_schema(const char *pid)
{
  char name[96];
  api_fmt(name, sizeof name, "inputs-%s", pid);
  json_t *p = json_object();
  json_object_set_new(p, "inputs", ref("schemas", name));
  json_object_set_new(p, "tags", tags_schema());
  json_object_set_new(p, "priority",
                      json_pack("{s:s, s:i, s:i, s:i, s:s}", "type", "integer", "minimum", -100,
                                "maximum", 100, "default", 0, "description",
                                "queued jobs run by priority, then age"));
  json_object_set_new(p, "outputs",
                      json_pack("{s:s, s:s}", "type", "object", "description",
                                "OGC output selection; accepted, every output is returned"));
  json_object_set_new(p, "response",
                      json_pack("{s:s, s:[s,s], s:s}", "type", "string", "enum", "document",
                                "raw", "default", "raw"));
  json_t *uri = json_pack("{s:s, s:s, s:i}", "type", "string", "format", "uri", "maxLength",
                          2048);
  json_object_set_new(
      p, "subscriber",
      json_pack("{s:s, s:s, s:{s:O, s:O, s:O}, s:b}", "type", "object", "description",
                "callbacks: URLs POSTed the results (successUri), the status at each tenth of "
                "progress (inProgressUri) or the problem document (failedUri); each must match "
                "a --callback-allow prefix of the server, else 400",
                "properties", "successUri", uri, "inProgressUri", uri, "failedUri", uri,
                "additionalProperties", 0));
  json_decref(uri);
  char title[128];
  api_fmt(title, sizeof title, "execute %s", pid);
  return json_pack("{s:s, s:s, s:o, s:b}", "title", title, "type", "object", "properties", p,
                   "additionalProperties", 0);
}

static json_t *schemas(void)
{
  json_t *s = json_object();
  json_object_set_new(s, "link", link_schema());
  json_object_set_new(s, "landingPage",
                      json_pack("{s:s, s:[s], s:{s:o, s:o, s:o}}", "type", "object", "required",
                                "links", "properties", "title", str("title"), "description",
                                str("description"), "links", links()));
  json_object_set_new(s, "confClasses",
                      json_pack("{s:s, s:[s], s:{s:{s:s, s:{s:s}}}}", "type", "object",
                                "required", "conformsTo", "properties", "conformsTo", "type",
                                "array", "items", "type", "string"));
  json_object_set_new(s, "processSummary", process_summary_schema());
  json_object_set_new(s, "processList",
                      json_pack("{s:s, s:[s,s], s:{s:{s:s, s:o}, s:o}}", "type", "object",
                                "required", "processes", "links", "properties", "processes",
                                "type", "array", "items", ref("schemas", "processSummary"),
                                "links", links()));
  json_object_set_new(s, "process", process_schema());
  json_object_set_new(s, "statusInfo", status_info_schema());
  json_object_set_new(s, "jobList",
                      json_pack("{s:s, s:[s,s], s:{s:{s:s, s:o}, s:o}}", "type", "object",
                                "required", "jobs", "links", "properties", "jobs", "type",
                                "array", "items", ref("schemas", "statusInfo"), "links",
                                links()));
  json_object_set_new(json_object_get(json_object_get(s, "jobList"), "properties"),
                      "numberMatched",
                      json_pack("{s:s, s:i, s:s}", "type", "integer", "minimum", 0,
                                "description", "jobs matching the filters, over all pages"));
  json_object_set_new(s, "exception", exception_schema());
  json_object_set_new(s, "jobDocument",
                      json_pack("{s:s, s:[s,s], s:{s:o, s:{s:s}}}", "type", "object",
                                "required", "process", "inputs", "properties", "process",
                                str("process id"), "inputs", "type", "object"));
  json_t *kinds = json_array(), *pr = api_presets();
  const char *k;
  json_t *v;
  json_object_foreach(pr, k, v)
  json_array_append_new(kinds, json_string(k));
  json_decref(pr);
  json_object_set_new(
      s, "parameterSetCreate",
      json_pack("{s:s, s:[s,s], s:{s:{s:s, s:o}, s:o, s:{s:s, s:s}}, s:b}", "type", "object",
                "required", "kind", "values", "properties", "kind", "type", "string", "enum",
                kinds, "name", str("label"), "values", "type", "object", "description",
                "the object's fields; may start from a preset", "additionalProperties", 0));
  json_object_set_new(
      s, "parameterSet",
      json_pack("{s:s, s:{s:o, s:o, s:o, s:{s:s}, s:{s:s}, s:{s:s, s:s}}}", "type", "object",
                "properties", "id", str("id (ps-... or a preset name)"), "kind", str("kind"),
                "name", str("label"), "values", "type", "object", "read_only", "type",
                "boolean", "created", "type", "string", "format", "date-time"));
  json_object_set_new(
      s, "parameterSetList",
      json_pack("{s:s, s:{s:{s:s, s:o}}}", "type", "object", "properties", "parameter_sets",
                "type", "array", "items", ref("schemas", "parameterSet")));

  json_t *list = api_process_list();
  size_t i;
  json_t *p;
  json_array_foreach(list, i, p)
  {
    const char *pid = json_string_value(json_object_get(p, "id"));
    char name[96];
    api_fmt(name, sizeof name, "inputs-%s", pid);
    json_object_set_new(s, name, api_input_schema(pid, API_SCHEMA_OGC));
    api_fmt(name, sizeof name, "execute-%s", pid);
    json_object_set_new(s, name, execute_schema(pid));
    json_t *d = api_process_description(pid);
    const char *od = json_string_value(json_object_get(
        json_object_get(json_object_get(d, "outputs"), "result"), "description"));
    api_fmt(name, sizeof name, "results-%s", pid);
    json_object_set_new(s, name,
                        json_pack("{s:s, s:s}", "type", "object", "description", od ? od : ""));
    json_decref(d);
  }
  json_decref(list);
  return s;
}

/* ---- components.parameters */

static json_t *param(const char *name, const char *in, int required, const char *desc,
                     json_t *schema)
{
  return json_pack("{s:s, s:s, s:b, s:s, s:o}", "name", name, "in", in, "required", required,
                   "description", desc, "schema", schema);
}

static json_t *parameters(void)
{
  json_t *p = json_object();
  json_t *ids = json_array();
  for (const char *const *id = api_process_ids(); *id; id++)
    json_array_append_new(ids, json_string(*id));
  json_object_set_new(p, "processId",
                      param("processId", "path", 1, "process id",
                            json_pack("{s:s, s:o}", "type", "string", "enum", ids)));
  json_object_set_new(p, "jobId", param("jobId", "path", 1, "job id",
                                        json_pack("{s:s}", "type", "string")));
  json_object_set_new(p, "caseIndex",
                      param("caseIndex", "path", 1, "case index of a study (0-based)",
                            json_pack("{s:s, s:i}", "type", "integer", "minimum", 0)));
  json_object_set_new(p, "parameterSetId",
                      param("parameterSetId", "path", 1, "stored set id (ps-...) or preset name",
                            json_pack("{s:s}", "type", "string")));
  json_object_set_new(
      p, "prefer",
      param("Prefer", "header", 0,
            "respond-async: answer 201 at once; wait=N: wait at most N s for the result "
            "(bounded by --sync-wait)",
            json_pack("{s:s}", "type", "string")));
  json_object_set_new(p, "f", param("f", "query", 0, "html: the dashboard instead of JSON",
                                    json_pack("{s:s, s:[s,s]}", "type", "string", "enum",
                                              "json", "html")));
  json_object_set_new(p, "format", param("format", "query", 0,
                                         "csv: the result's table or series as CSV",
                                         json_pack("{s:s, s:[s,s]}", "type", "string", "enum",
                                                   "json", "csv")));
  /* GET /jobs (srv_jobs.c); repeatable ones: repeated or comma-separated */
  json_t *statuses = json_pack("[s,s,s,s,s]", "accepted", "running", "successful", "failed",
                               "dismissed");
  json_object_set_new(p, "type", param("type", "query", 0, "job type: process (the only one)",
                                       json_pack("{s:s, s:[s]}", "type", "string", "enum",
                                                 "process")));
  json_object_set_new(
      p, "status",
      param("status", "query", 0,
            "only jobs in one of these states (repeat it or separate with commas)",
            json_pack("{s:s, s:i, s:{s:s, s:o}}", "type", "array", "maxItems", 16, "items",
                      "type", "string", "enum", statuses)));
  json_object_set_new(
      p, "processID",
      param("processID", "query", 0, "only jobs of one of these processes (repeatable)",
            json_pack("{s:s, s:i, s:{s:s}}", "type", "array", "maxItems", 16, "items", "type",
                      "string")));
  json_object_set_new(p, "process",
                      param("process", "query", 0,
                            "only jobs of this process (older name; adds to processID)",
                            json_pack("{s:s}", "type", "string")));
  json_object_set_new(p, "tag", param("tag", "query", 0, "only jobs carrying this tag",
                                      json_pack("{s:s, s:i, s:i}", "type", "string",
                                                "minLength", 1, "maxLength", 64)));
  json_object_set_new(
      p, "datetime",
      param("datetime", "query", 0,
            "on `created`: an RFC 3339 instant, or an interval start/end with \"..\" or "
            "nothing for an open end (closed ends inclusive)",
            json_pack("{s:s}", "type", "string")));
  json_object_set_new(p, "minDuration",
                      param("minDuration", "query", 0,
                            "finished jobs that ran (started to finished) at least this many "
                            "seconds",
                            json_pack("{s:s, s:i}", "type", "number", "minimum", 0)));
  json_object_set_new(p, "maxDuration",
                      param("maxDuration", "query", 0,
                            "finished jobs that ran at most this many seconds",
                            json_pack("{s:s, s:i}", "type", "number", "minimum", 0)));
  json_object_set_new(p, "limit",
                      param("limit", "query", 0, "jobs per page",
                            json_pack("{s:s, s:i, s:i, s:i}", "type", "integer", "minimum", 1,
                                      "maximum", 1000, "default", 50)));
  json_object_set_new(p, "before",
                      param("before", "query", 0,
                            "paging cursor of the `next` link (older jobs): follow the link",
                            json_pack("{s:s, s:i}", "type", "integer", "minimum", 1)));
  json_object_set_new(p, "after",
                      param("after", "query", 0,
                            "paging cursor of the `prev` link (newer jobs): follow the link",
                            json_pack("{s:s, s:i}", "type", "integer", "minimum", 1)));
  return p;
}

static json_t *pref(const char *name)
{
  return ref("parameters", name);
}

/* ---- paths */

/* An operation with the common responses. statuses: 0-terminated list of problem statuses. */
static json_t *op(const char *id, const char *summary, const char *tag, json_t *params,
                  json_t *ok, const int *statuses, int secured)
{
  json_t *o = json_pack("{s:s, s:s, s:[s]}", "operationId", id, "summary", summary, "tags", tag);
  if (params && json_array_size(params))
    json_object_set_new(o, "parameters", params);
  else
    json_decref(params);
  for (const int *st = statuses; st && *st; st++) {
    char code[8];
    api_fmt(code, sizeof code, "%d", *st);
    json_object_set_new(ok, code, problem_ref(*st));
  }
  json_object_set_new(o, "responses", ok);
  if (secured)
    json_object_set_new(o, "security", json_pack("[{s:[]}]", "bearer"));
  return o;
}

static void add(json_t *paths, const char *path, const char *method, json_t *o)
{
  json_t *item = json_object_get(paths, path);
  if (!item) {
    item = json_object();
    json_object_set_new(paths, path, item);
  }
  json_object_set_new(item, method, o);
}

static json_t *ok_json(const char *code, const char *desc, json_t *schema)
{
  return json_pack("{s:o}", code, resp(desc, "application/json", schema));
}

/* The capabilities: landing page, this document, conformance, the processes. */
static void paths_meta(json_t *P)
{
  static const int read[] = {401, 0}, read404[] = {401, 404, 0};
  json_t *landing = ok_json("200", "landing page (JSON), or the dashboard (HTML)",
                            ref("schemas", "landingPage"));
  json_object_set_new(json_object_get(json_object_get(landing, "200"), "content"), "text/html",
                      json_pack("{s:{s:s}}", "schema", "type", "string"));
  add(P, "/", "get", op("getLandingPage", "landing page", "Capabilities",
                        json_pack("[o]", pref("f")), landing, read, 0));
  add(P, "/api", "get",
      op("getOpenAPI", "this OpenAPI 3.0 document", "Capabilities", NULL,
         json_pack("{s:{s:s, s:{s:{s:{s:s}}}}}", "200", "description", "the OpenAPI document",
                   "content", OAS_TYPE, "schema", "type", "object"),
         read, 0));
  add(P, "/api.html", "get",
      op("getOpenAPIPage", "this API described for people (HTML, from the same document)",
         "Capabilities", NULL,
         json_pack("{s:{s:s, s:{s:{s:{s:s}}}}}", "200", "description", "HTML page", "content",
                   "text/html", "schema", "type", "string"),
         read, 0));
  add(P, "/conformance", "get",
      op("getConformanceClasses", "conformance classes implemented", "ConformanceDeclaration",
         NULL, ok_json("200", "conformance classes", ref("schemas", "confClasses")), read, 0));
  add(P, "/processes", "get",
      op("getProcesses", "process list", "Processes", NULL,
         ok_json("200", "process summaries", ref("schemas", "processList")), read, 0));
  add(P, "/processes/{processId}", "get",
      op("getProcessDescription", "process description, inputs with their JSON Schemas",
         "Processes", json_pack("[o]", pref("processId")),
         ok_json("200", "process description", ref("schemas", "process")), read404, 0));
}

/* The callbacks of process pid's execution (srv_callback.c): what the service POSTs to the
 * subscriber's URLs. New reference. */
static json_t *execute_callbacks(const char *pid)
{
  json_t *cbs = json_object();
  const char *ev[3][4] = {{"jobSucceeded", "successUri", "application/json", NULL},
                          {"jobInProgress", "inProgressUri", "application/json", NULL},
                          {"jobFailed", "failedUri", "application/problem+json", NULL}};
  char rname[96];
  api_fmt(rname, sizeof rname, "results-%s", pid);
  for (int k = 0; k < 3; k++) {
    char expr[96];
    api_fmt(expr, sizeof expr, "{$request.body#/subscriber/%s}", ev[k][1]);
    json_t *schema = k == 0 ? ref("schemas", rname) : ref("schemas", k == 1 ? "statusInfo"
                                                                           : "exception");
    json_object_set_new(
        cbs, ev[k][0],
        json_pack("{s:{s:{s:{s:b, s:o}, s:{s:{s:s}}}}}", expr, "post", "requestBody",
                  "required", 1, "content", content(ev[k][2], schema), "responses", "2XX",
                  "description", "received; any other answer is retried (5xx, 408, 429, "
                                 "no connection) or given up"));
  }
  return cbs;
}

/* POST /processes/{id}/execution of the process summary p. New reference. */
static json_t *execute_op(const json_t *p)
{
  static const int exec[] = {400, 401, 404, 413, 415, 422, 503, 0};
  const char *pid = json_string_value(json_object_get(p, "id"));
  char opid[96], name[96], sum[300];
  api_fmt(opid, sizeof opid, "execute_%s", pid);
  for (char *c = opid; *c; c++)
    if (*c == '-')
      *c = '_';
  api_fmt(sum, sizeof sum, "execute %s: %s", pid,
           json_string_value(json_object_get(p, "title")));
  api_fmt(name, sizeof name, "results-%s", pid);
  json_t *ok = json_object();
  json_object_set_new(ok, "200",
                      resp("synchronous execution: the result document", "application/json",
                           ref("schemas", name)));
  json_t *r201 = resp("job created (asynchronous, or the wait ended first): its status",
                      "application/json", ref("schemas", "statusInfo"));
  json_object_set_new(r201, "headers",
                      json_pack("{s:{s:s, s:{s:s}}, s:{s:s, s:{s:s}}}", "Location",
                                "description", "/jobs/{jobId}", "schema", "type", "string",
                                "Preference-Applied", "description",
                                "the Prefer preference honoured", "schema", "type", "string"));
  json_object_set_new(ok, "201", r201);
  json_t *o = op(opid, sum, "Execute", json_pack("[o]", pref("prefer")), ok, exec, 1);
  api_fmt(name, sizeof name, "execute-%s", pid);
  json_object_set_new(o, "requestBody",
                      json_pack("{s:b, s:o}", "required", 1, "content",
                                content("application/json", ref("schemas", name))));
  json_object_set_new(o, "description",
                      json_object_get(p, "description")
                          ? json_incref(json_object_get(p, "description"))
                          : json_string(""));
  json_object_set_new(o, "callbacks", execute_callbacks(pid));
  return o;
}

/* The jobs: list, status, dismiss, results, inputs. */
static void paths_jobs(json_t *P)
{
  static const int jobs[] = {400, 401, 503, 0};
  add(P, "/jobs", "get",
      op("getJobs", "job list, newest first, filtered and paged", "Jobs",
         json_pack("[o,o,o,o,o,o,o,o,o,o,o]", pref("type"), pref("processID"), pref("status"),
                   pref("datetime"), pref("minDuration"), pref("maxDuration"), pref("limit"),
                   pref("process"), pref("tag"), pref("before"), pref("after")),
         ok_json("200", "jobs", ref("schemas", "jobList")), jobs, 0));
  static const int job[] = {401, 404, 503, 0};
  add(P, "/jobs/{jobId}", "get",
      op("getStatus", "job status", "Jobs", json_pack("[o]", pref("jobId")),
         ok_json("200", "status", ref("schemas", "statusInfo")), job, 0));
  add(P, "/jobs/{jobId}", "delete",
      op("dismiss", "dismiss: cancel a queued or running job, delete a finished one's result",
         "Jobs", json_pack("[o]", pref("jobId")),
         ok_json("200", "status, dismissed", ref("schemas", "statusInfo")), job, 1));
  static const int results[] = {401, 404, 406, 422, 500, 503, 0};
  json_t *rok = ok_json("200", "the result document (JSON), or its table (CSV)",
                        json_pack("{s:s}", "type", "object"));
  json_object_set_new(json_object_get(json_object_get(rok, "200"), "content"), "text/csv",
                      json_pack("{s:{s:s}}", "schema", "type", "string"));
  json_object_set_new(rok, "304", json_pack("{s:s}", "description",
                                            "not modified (If-None-Match matched the ETag)"));
  add(P, "/jobs/{jobId}/results", "get",
      op("getResult", "results of a job (a failed job: its problem document)", "Jobs",
         json_pack("[o,o]", pref("jobId"), pref("format")), rok, results, 0));
  add(P, "/jobs/{jobId}/inputs", "get",
      op("getJobInputs", "the job document with its fully resolved inputs (for hsusim run)",
         "Jobs", json_pack("[o]", pref("jobId")),
         ok_json("200", "job document", ref("schemas", "jobDocument")), job, 0));

  add(P, "/jobs/{jobId}/cases/{caseIndex}/inputs", "get",
      op("getCaseInputs", "a study case's full job document (submitted alone: the same outputs)",
         "Jobs", json_pack("[o,o]", pref("jobId"), pref("caseIndex")),
         ok_json("200", "job document", ref("schemas", "jobDocument")), job, 0));
}

/* The query parameters of a text/csv parameter set: a rig's CSV export read as
 * `hsusim rig-import` reads it (kind rig_data). New reference. */
static json_t *csv_query_params(void)
{
  json_t *str = json_pack("{s:s}", "type", "string");
  json_t *csvq = json_pack(
      "[o,o,o,o,o,o,o,o]",
      param("length", "query", 0, "text/csv only: length unit of the file",
            json_pack("{s:s, s:[s,s]}", "type", "string", "enum", "m", "mm")),
      param("force", "query", 0, "text/csv only: force unit of the file",
            json_pack("{s:s, s:[s,s]}", "type", "string", "enum", "N", "kN")),
      param("time", "query", 0, "text/csv only: time unit of the file",
            json_pack("{s:s, s:[s,s]}", "type", "string", "enum", "s", "ms")),
      param("velocity_sign", "query", 0, "text/csv only: which stroke the rig counts positive",
            json_pack("{s:s, s:[s,s]}", "type", "string", "enum", "compression", "rebound")),
      param("columns", "query", 0, "text/csv only: t,z,force[,velocity] as header names or "
            "1-based column numbers", json_deep_copy(str)),
      param("name", "query", 0, "text/csv only: the set's and the record's name",
            json_deep_copy(str)),
      param("frequency", "query", 0, "text/csv only: excitation frequency in Hz",
            json_pack("{s:s, s:i, s:b}", "type", "number", "minimum", 0, "exclusiveMinimum", 1)),
      param("settle_cycles", "query", 0, "text/csv only: leading cycles not analysed",
            json_pack("{s:s, s:i, s:i}", "type", "integer", "minimum", 0, "maximum", 100000)));
  json_decref(str);
  return csvq;
}

/* The parameter sets: list, create (JSON or a rig's CSV), get, delete. */
static void paths_parameter_sets(json_t *P)
{
  static const int list[] = {400, 401, 503, 0}, one[] = {401, 404, 503, 0};
  add(P, "/parameter-sets", "get",
      op("getParameterSets", "stored parameter sets and presets", "ParameterSets", NULL,
         ok_json("200", "parameter sets", ref("schemas", "parameterSetList")), list, 0));
  static const int pcreate[] = {400, 401, 413, 415, 503, 0};
  json_t *pc = op("createParameterSet",
                  "store a parameter set (immutable); text/csv: a rig record (kind rig_data)",
                  "ParameterSets", csv_query_params(),
                  ok_json("201", "created", ref("schemas", "parameterSet")), pcreate, 1);
  json_t *pcc = content("application/json", ref("schemas", "parameterSetCreate"));
  json_object_set_new(pcc, "text/csv", json_pack("{s:{s:s}}", "schema", "type", "string"));
  json_object_set_new(pc, "requestBody", json_pack("{s:b, s:o}", "required", 1, "content", pcc));
  add(P, "/parameter-sets", "post", pc);
  add(P, "/parameter-sets/{parameterSetId}", "get",
      op("getParameterSet", "one parameter set or preset", "ParameterSets",
         json_pack("[o]", pref("parameterSetId")),
         ok_json("200", "parameter set", ref("schemas", "parameterSet")), one, 0));
  static const int pdel[] = {401, 403, 404, 503, 0};
  add(P, "/parameter-sets/{parameterSetId}", "delete",
      op("deleteParameterSet", "delete a stored parameter set (presets: 403)", "ParameterSets",
         json_pack("[o]", pref("parameterSetId")),
         json_pack("{s:{s:s}}", "204", "description", "deleted"), pdel, 1));
}

/* Operations: liveness, readiness, metrics. */
static void paths_operations(json_t *P)
{
  static const int read[] = {401, 0}, ready[] = {503, 0};
  add(P, "/healthz", "get",
      op("getHealth", "liveness", "Operations", NULL,
         json_pack("{s:{s:s}}", "200", "description", "alive"), NULL, 0));
  add(P, "/readyz", "get",
      op("getReady", "readiness: database answers, workers alive, not draining", "Operations",
         NULL, json_pack("{s:{s:s}}", "200", "description", "ready"), ready, 0));
  add(P, "/metrics", "get",
      op("getMetrics", "Prometheus text metrics", "Operations", NULL,
         json_pack("{s:{s:s, s:{s:{s:{s:s}}}}}", "200", "description", "metrics", "content",
                   "text/plain", "schema", "type", "string"),
         read, 0));
}

/* The paths object, in the order of the route table. New reference. */
static json_t *paths(void)
{
  json_t *P = json_object();
  paths_meta(P);
  json_t *list = api_process_list();
  size_t i;
  json_t *p;
  json_array_foreach(list, i, p)
  {
    char path[128];
    api_fmt(path, sizeof path, "/processes/%s/execution",
            json_string_value(json_object_get(p, "id")));
    add(P, path, "post", execute_op(p));
  }
  json_decref(list);
  paths_jobs(P);
  paths_parameter_sets(P);
  paths_operations(P);
  return P;
}

static json_t *build(void)
{
  json_t *comp = json_object();
  json_object_set_new(comp, "schemas", schemas());
  json_object_set_new(comp, "parameters", parameters());
  json_t *rs = json_object();
  for (size_t i = 0; i < sizeof problem_statuses / sizeof problem_statuses[0]; i++) {
    char name[32];
    api_fmt(name, sizeof name, "problem%d", problem_statuses[i]);
    json_object_set_new(rs, name, problem_response(problem_statuses[i]));
  }
  json_object_set_new(comp, "responses", rs);
  json_object_set_new(comp, "securitySchemes",
                      json_pack("{s:{s:s, s:s, s:s}}", "bearer", "type", "http", "scheme",
                                "bearer", "description",
                                "a token of --token-file; writes need one when tokens are "
                                "configured, reads too with --token-reads"));
  json_t *pt = json_array();
  for (size_t i = 0; i < N_PROBLEMS; i++) {
    char u[200];
    api_problem_type(u, sizeof u, problem_types[i].type);
    json_array_append_new(pt, json_pack("{s:s, s:i, s:s}", "type", u, "status",
                                        problem_types[i].status, "title",
                                        problem_types[i].title));
  }
  for (int c = FIRST_API_CODE; c <= LAST_API_CODE; c++) {
    char u[200];
    api_problem_type(u, sizeof u, sim_err_name(c));
    json_array_append_new(pt, json_pack("{s:s, s:i, s:s}", "type", u, "status",
                                        api_err_status(c), "title", sim_err_name(c)));
  }
  json_object_set_new(comp, "x-problem-types", pt);

  json_t *doc = json_object();
  json_object_set_new(doc, "openapi", json_string("3.0.3"));
  json_object_set_new(
      doc, "info",
      json_pack("{s:s, s:s, s:s}", "title", "hsusim", "version", SRV_OPENAPI_VERSION,
                "description",
                "Hydro-gas suspension unit and tracked-vehicle ride simulation: OGC API - "
                "Processes - Part 1 (core, json, job-list, dismiss, ogc-process-description, "
                "oas30, callback); errors are RFC 9457 problem documents."));
  json_object_set_new(doc, "servers", json_pack("[{s:s}]", "url", "/"));
  json_object_set_new(
      doc, "tags",
      json_pack("[{s:s},{s:s},{s:s},{s:s},{s:s},{s:s},{s:s}]", "name", "Capabilities", "name",
                "ConformanceDeclaration", "name", "Processes", "name", "Execute", "name",
                "Jobs", "name", "ParameterSets", "name", "Operations"));
  json_object_set_new(doc, "paths", paths());
  json_object_set_new(doc, "components", comp);
  return doc;
}

static char *doc_text;
static char *html_text;
static pthread_once_t once = PTHREAD_ONCE_INIT;

/* Writes text to f, HTML-escaped when esc. */
static void put(FILE *f, const char *s, int esc)
{
  for (; s && *s; s++) {
    if (esc && *s == '<')
      fputs("&lt;", f);
    else if (esc && *s == '>')
      fputs("&gt;", f);
    else if (esc && *s == '&')
      fputs("&amp;", f);
    else if (esc && *s == '"')
      fputs("&quot;", f);
    else
      fputc(*s, f);
  }
}

/* The HTML page: every operation with its summary, parameters and responses, and for each
 * execute request the inputs with their descriptions; the full schemas are in /api. */
static char *render_html(const json_t *doc)
{
  char *text = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&text, &len); /* grows as the page is written */
  if (!f)
    return NULL;
  put(f,
      "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>hsusim API"
      "</title><style>body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em}"
      "code{background:#eee;padding:0 .2em}td,th{border-bottom:1px solid #ddd;padding:.2em .5em;"
      "text-align:left;vertical-align:top}</style></head><body>\n<h1>hsusim API</h1>\n<p>",
      0);
  put(f, json_string_value(json_object_get(json_object_get(doc, "info"), "description")), 1);
  put(f,
      "</p>\n<p>The machine-readable description: <a href=\"/api\">/api</a> (OpenAPI 3.0, "
      "JSON).</p>\n",
      0);
  const json_t *P = json_object_get(doc, "paths");
  const json_t *params = json_object_get(json_object_get(doc, "components"), "parameters");
  const json_t *schemas = json_object_get(json_object_get(doc, "components"), "schemas");
  const char *path;
  const json_t *item;
  json_object_foreach((json_t *)P, path, item)
  {
    const char *method;
    const json_t *o;
    json_object_foreach((json_t *)item, method, o)
    {
      put(f, "<h2><code>", 0);
      for (const char *m = method; *m; m++) {
        char u[2] = {(char)(*m - 'a' + 'A'), 0};
        put(f, u, 0);
      }
      put(f, " ", 0);
      put(f, path, 1);
      put(f, "</code></h2>\n<p>", 0);
      put(f, json_string_value(json_object_get(o, "summary")), 1);
      put(f, "</p>\n", 0);
      const json_t *ps = json_object_get(o, "parameters");
      if (json_array_size(ps)) {
        put(f, "<table><tr><th>parameter</th><th>in</th><th>meaning</th></tr>\n", 0);
        size_t i;
        const json_t *pr;
        json_array_foreach(ps, i, pr)
        {
          const char *r = json_string_value(json_object_get(pr, "$ref"));
          const json_t *def = r ? json_object_get(params, strrchr(r, '/') + 1) : pr;
          put(f, "<tr><td><code>", 0);
          put(f, json_string_value(json_object_get(def, "name")), 1);
          put(f, "</code></td><td>", 0);
          put(f, json_string_value(json_object_get(def, "in")), 1);
          put(f, "</td><td>", 0);
          put(f, json_string_value(json_object_get(def, "description")), 1);
          put(f, "</td></tr>\n", 0);
        }
        put(f, "</table>\n", 0);
      }
      if (!strcmp(method, "post") && !strncmp(path, "/processes/", 11)) {
        char name[128];
        api_fmt(name, sizeof name, "inputs-%.*s", (int)(strlen(path) - 11 - 10), path + 11);
        const json_t *props = json_object_get(json_object_get(schemas, name), "properties");
        put(f, "<table><tr><th>input</th><th>meaning</th></tr>\n", 0);
        const char *k;
        const json_t *v;
        json_object_foreach((json_t *)props, k, v)
        {
          put(f, "<tr><td><code>", 0);
          put(f, k, 1);
          put(f, "</code></td><td>", 0);
          put(f, json_string_value(json_object_get(v, "description")), 1);
          put(f, "</td></tr>\n", 0);
        }
        put(f, "</table>\n", 0);
      }
      put(f, "<p>Responses:", 0);
      const char *code;
      const json_t *r;
      json_object_foreach(json_object_get(o, "responses"), code, r)
      {
        put(f, " <code>", 0);
        put(f, code, 1);
        put(f, "</code>", 0);
      }
      put(f, "</p>\n", 0);
    }
  }
  put(f, "<h2>Problem types</h2>\n<table><tr><th>type</th><th>status</th></tr>\n", 0);
  size_t i;
  const json_t *t;
  json_array_foreach(json_object_get(json_object_get(doc, "components"), "x-problem-types"), i,
                     t)
  {
    char st[16];
    api_fmt(st, sizeof st, "%d", (int)json_integer_value(json_object_get(t, "status")));
    put(f, "<tr><td><code>", 0);
    put(f, json_string_value(json_object_get(t, "type")), 1);
    put(f, "</code></td><td>", 0);
    put(f, st, 0);
    put(f, "</td></tr>\n", 0);
  }
  put(f, "</table>\n</body></html>\n", 0);
  if (fclose(f) != 0) { /* out of memory: no page rather than a cut one */
    free(text);
    return NULL;
  }
  return text;
}

static void init(void)
{
  json_t *doc = build();
  if (!doc)
    return;
  doc_text = api_dumps(doc);
  html_text = render_html(doc);
  json_decref(doc);
}

json_t *srv_openapi_doc(void)
{
  return build();
}

static enum MHD_Result reply_text(struct srv_req *r, const char *text, const char *ctype)
{
  if (!text)
    return srv_reply_problem(r, 500, "internal", "Internal error",
                             "cannot build the OpenAPI document");
  struct MHD_Response *resp =
      MHD_create_response_from_buffer(strlen(text), (void *)text, MHD_RESPMEM_PERSISTENT);
  if (!resp)
    return MHD_NO;
  MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, ctype);
  return srv_queue(r, 200, resp);
}

enum MHD_Result srv_h_api(struct srv_req *r)
{
  pthread_once(&once, init);
  return reply_text(r, doc_text, OAS_TYPE);
}

enum MHD_Result srv_h_api_html(struct srv_req *r)
{
  pthread_once(&once, init);
  return reply_text(r, html_text, "text/html; charset=utf-8");
}
