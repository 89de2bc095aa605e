/*
 * srv.h - hsusimd internals: configuration, the server object, HTTP request state, the worker
 * pool, synchronous waiters, metrics, logging and small utilities (all of hsusim_srv).
 *
 * Threads: libmicrohttpd's epoll thread pool runs the request handlers (never a simulation,
 * never a wait: synchronous execution suspends the connection, and the worker that finishes
 * the job, or the waiter thread at the wait's deadline, resumes it); `workers` threads claim
 * queued jobs from the store and run them through api_execute / api_execute_case; one waiter
 * thread handles wait deadlines and WAL checkpoints.
 */
#ifndef SRV_H
#define SRV_H

#include <jansson.h>
#include <limits.h>
#include <microhttpd.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "api.h"
#include "sim_err.h"
#include "store.h"

/* ---- configuration (flags, HSUSIM_* environment variables: the options table in
 * srv_config.c; a new option is a row there and a member here) */

#define SRV_MAX_CORS 16
/* --workers and --threads at most (more than any machine this runs on has cores) */
#define SRV_WORKERS_MAX 256
#define SRV_MAX_CB_ALLOW 16 /* --callback-allow prefixes */

struct srv_config {
  char listen_host[256];   /* address to bind, default 127.0.0.1 */
  int listen_port;         /* TCP port, 0 = any free one (printed in the "listening" log line) */
  char db_path[PATH_MAX];  /* SQLite file or PostgreSQL URI */
  int workers;             /* simulation threads, default the number of cores */
  int threads;             /* HTTP threads (MHD thread pool), default the number of cores */
  long queue_capacity;     /* queued jobs accepted at most; over it 503 + Retry-After */
  size_t max_body;         /* request body cap, bytes (413 above it) */
  size_t max_buffered;     /* bytes of request bodies buffered at once, all connections
                              together (503 above it): bounds the memory bodies take */
  char token_file[PATH_MAX];  /* bearer tokens, one a line; "" = no authentication */
  int token_reads;         /* with tokens: reads need one too */
  char static_dir[PATH_MAX];  /* dashboard files served at /, "" = none */
  char js_dir[PATH_MAX];   /* served read-only at /javascript/ (Debian's libjs-* files) */
  char cors[SRV_MAX_CORS][256]; /* allowed origins ("*" = any) */
  int n_cors;
  double job_timeout;      /* s per job, 0 = none; then the job fails with `timeout` */
  double grace;            /* s that SIGTERM waits for running jobs before re-queuing them */
  double retention;        /* s a finished job is kept, 0 = forever (--retention) */
  long long max_results_bytes; /* bytes of stored results and problem documents kept at
                                  most, the oldest finished jobs removed first; 0 = no limit */
  int max_attempts;        /* starts of a job (restarts after crashes) before it fails */
  double lease;            /* s a claim holds a job without a heartbeat (--lease) */
  double sync_wait;        /* s, server bound of a synchronous execution's wait */
  int conn_limit;          /* concurrent connections */
  int conn_timeout;        /* s of inactivity before a connection is closed */
  int sync_full;           /* SQLite synchronous=FULL (1) or NORMAL (0) */
  int log_level;           /* enum srv_log_level */
  int role;                /* enum srv_role (--role) */
  /* callbacks (srv_callback.c) */
  char cb_allow[SRV_MAX_CB_ALLOW][512]; /* allowed callback URL prefixes; none = no callbacks */
  int n_cb_allow;
  double cb_retry_for;     /* s a delivery is retried for, from the event (--callback-retry-for) */
  double cb_timeout;       /* s, whole request (--callback-timeout) */
  double cb_connect_timeout; /* s, TCP (and TLS) connect (--callback-connect-timeout) */
};

/* --role: all (HTTP and jobs, the default), api (HTTP, never runs a job), worker (runs jobs,
 * serves only /healthz, /readyz, /metrics). */
enum srv_role { SRV_ROLE_ALL = 0, SRV_ROLE_API, SRV_ROLE_WORKER };

/* Fills cfg from the environment, then argv. Returns 0, 1 when --help/--version was printed
 * (exit 0), -1 with err filled (exit 2). */
int srv_config_parse(struct srv_config *cfg, int argc, char **argv, struct sim_err *err);
void srv_config_usage(FILE *out);
/* The options as a Markdown table (flag, env, default, meaning): `hsusimd --help-markdown`. */
void srv_config_markdown(FILE *out);

/* ---- logging: one JSON object per line on stderr */

enum srv_log_level { SRV_DEBUG, SRV_INFO, SRV_WARN, SRV_ERROR };
void srv_log_set_level(int level);
int srv_log_enabled(int level);
/* msg plus the members packed by fmt (jansson json_pack format of an object, or NULL). */
void srv_log(int level, const char *msg, const char *fmt, ...);

/* ---- utilities (srv_util.c) */

int64_t srv_now_ms(void);           /* CLOCK_REALTIME, ms since epoch */
double srv_mono(void);              /* CLOCK_MONOTONIC, s */
void srv_uuid(char out[37]);        /* random UUID v4 text */
void srv_rand_hex(char *out, size_t ndigits); /* ndigits random hex digits + NUL */
void srv_time_format(int64_t ms, char out[32]); /* RFC 3339, UTC, milliseconds */
/* gzip (RFC 1952) of data. Returns malloc'd bytes, or NULL. */
void *srv_gzip(const void *data, size_t len, size_t *out_len);
/* Inflates gzip bytes; expect = expected size (0 unknown). malloc'd + NUL-terminated, or NULL. */
char *srv_gunzip(const void *gz, size_t len, size_t expect, size_t *out_len);
/* 64-bit FNV-1a of data as 16 hex digits. */
void srv_hash_hex(const void *data, size_t len, char out[17]);
/* Constant-time equality of two strings (time depends on their lengths only). */
int srv_ct_equal(const char *a, size_t alen, const char *b, size_t blen);
/* --db as logged: an SQLite path as it is; a postgresql:// URI without its user information
 * (user:password@ becomes ...@) and without its parameters (?password=... becomes ?...), which
 * may hold a password. */
void srv_db_shown(const char *db, char *out, size_t n);

/* ---- metrics (srv_metrics.c) */

enum srv_outcome { SRV_OUT_SUCCESSFUL, SRV_OUT_FAILED, SRV_OUT_DISMISSED, SRV_NOUTCOMES };
#define SRV_MAX_ROUTES 32
#define SRV_NCODES 20
#define SRV_MAX_PROCS 16
#define SRV_NBUCKETS 12

struct srv_metrics {
  const char *procs[SRV_MAX_PROCS]; /* process ids, copied once at init (label order) */
  int nprocs;
  const char *routes[SRV_MAX_ROUTES]; /* route names (metrics labels), given at init */
  int nroutes;
  atomic_ullong http[SRV_MAX_ROUTES][SRV_NCODES]; /* requests by route and code index */
  pthread_mutex_t lock;                          /* guards the job counters below */
  unsigned long long jobs[SRV_MAX_PROCS][SRV_NOUTCOMES];
  unsigned long long hist[SRV_MAX_PROCS][SRV_NBUCKETS + 1]; /* job duration, s; last = +Inf */
  double hist_sum[SRV_MAX_PROCS];                /* s */
  unsigned long long hist_count[SRV_MAX_PROCS];
};

/* ---- the server */

struct srv_pool;

struct srv {
  struct srv_config cfg;
  struct store *st;
  struct api_env env;          /* parameter_set lookups through the store */
  struct MHD_Daemon *mhd;
  int listen_fd;
  int port;                    /* bound port */
  char **tokens;               /* NULL when authentication is off */
  size_t n_tokens;
  char static_real[PATH_MAX];  /* realpath of cfg.static_dir, "" if none */
  char js_real[PATH_MAX];      /* realpath of cfg.js_dir, "" if none */
  struct srv_pool *pool;
  struct srv_callback *cb;     /* the callback sender (srv_callback.c); NULL when not started */
  struct srv_metrics metrics;
  atomic_long queued;          /* jobs in state accepted */
  atomic_long cases_queued;    /* queued cases of running jobs (a hint: srv_pool.c) */
  atomic_ullong cases_run;     /* cases this node ran and stored (metrics) */
  atomic_int draining;         /* SIGTERM received: no new work */
  pthread_mutex_t susp_lock;   /* guards n_suspended and closing */
  int n_suspended;             /* connections suspended and not yet running again */
  int closing;                 /* the stop is draining connections: no new suspension */
  atomic_int reading;          /* requests whose headers arrived and that are not dispatched */
  atomic_int handling;         /* requests inside a handler (not yet answered or suspended) */
  atomic_int active;           /* requests from their headers to their completion */
  atomic_llong last_start_us;  /* CLOCK_MONOTONIC us of the last request's headers */
  atomic_llong buffered;       /* bytes reserved for request bodies (cfg.max_buffered) */
  pthread_mutex_t rlock;       /* guards gzres */
  struct srv_gzres *gzres;     /* stored results being sent, shared (srv_handlers.c) */
  atomic_ullong req_counter;   /* request ids */
  char boot_id[9];             /* random prefix of request ids */
};

/* Creates everything and starts listening and working. */
int srv_start(struct srv *s, const struct srv_config *cfg, struct sim_err *err);
/* SIGTERM: stop accepting, drain within cfg.grace, re-queue the rest, checkpoint, free. */
void srv_stop(struct srv *s);

/* routes[0..nroutes-1]: the route names, index = route (borrowed: static strings). */
void srv_metrics_init(struct srv_metrics *m, const char *const *routes, int nroutes);
void srv_metrics_free(struct srv_metrics *m);
void srv_metrics_http(struct srv *s, int route, int status);
void srv_metrics_job(struct srv *s, const char *process, int outcome, double seconds);
/* What the metrics show of the other parts, read by the caller (the metrics depend on no
 * other server part but the store). */
struct srv_gauges {
  int workers;          /* worker threads alive */
  int workers_busy;     /* workers running a job or a case */
  const char *callbacks; /* the callback sender's exposition text, or NULL */
};
/* Prometheus text exposition; malloc'd. */
char *srv_metrics_render(struct srv *s, const struct srv_gauges *g, size_t *len);

/* ---- worker pool and synchronous waiters (srv_pool.c) */

int srv_pool_start(struct srv *s, struct sim_err *err);
void srv_pool_notify(struct srv *s);   /* a job was queued */
/* Raises the cancel flag of a job running here; returns 1 if it was running. */
int srv_pool_cancel(struct srv *s, const char *id);
/* Drains (stop claiming, wait up to grace s, cancel and re-queue the rest) and joins. */
void srv_pool_stop(struct srv *s, double grace);
void srv_pool_free(struct srv *s);
int srv_pool_alive(struct srv *s);     /* workers running */
int srv_pool_busy(struct srv *s);      /* workers inside a job or a case */
int srv_pool_size(struct srv *s);

/* A connection waiting for a job (synchronous execution). Lives in the request state. */
struct srv_waiter {
  char id[40];                /* jobID */
  struct MHD_Connection *conn;
  double deadline;            /* CLOCK_MONOTONIC s */
  int suspended;              /* the connection is suspended (resume it) */
  int done;                   /* the job finished (1) or the wait timed out (2) */
  struct srv_waiter *next;
};
void srv_wait_add(struct srv *s, struct srv_waiter *w);
struct srv_req;
/* Suspends r's connection unless its job already finished or the server is closing: returns 1
 * suspended, 0 not (answer now). */
int srv_wait_suspend(struct srv *s, struct srv_req *r);
/* Resumes every waiter now (the stop, after it closed suspension). */
void srv_pool_release_waiters(struct srv *s);
void srv_wait_remove(struct srv *s, struct srv_waiter *w);
void srv_wait_notify(struct srv *s, const char *id);

/* ---- HTTP (srv_http.c, srv_reply.c, srv_handlers.c, srv_jobs.c, srv_static.c) */

/* OGC API - Processes - Part 1: exception types and link relations. */
#define OGC_EXC "http://www.opengis.net/def/exceptions/ogcapi-processes-1/1.0/"
#define OGC_REL "http://www.opengis.net/def/rel/ogc/1.0/"

#define SRV_MAX_PARAMS 2

/* Per-request state: created on the first call of the access handler, freed in the
 * completion callback. */
struct srv_req {
  struct srv *srv;
  struct MHD_Connection *conn;
  const char *method;        /* MHD's, valid for the request */
  const char *url;           /* MHD's decoded path (the path part of an absolute-form
                                target), valid for the request */
  char path_log[256];        /* url escaped for the log (%XX outside printable ASCII) */
  char method_log[24];       /* method, escaped the same way */
  int suspended;             /* counted in srv.n_suspended (srv_suspend) */
  int reading;               /* counted in srv.reading */
  int counted;               /* counted in srv.active */
  size_t reserved;           /* bytes of srv.buffered this request holds */
  int body_skip;             /* body bytes are dropped unread (a route without a body) */
  int body_busy;             /* srv.buffered was full: answered 503 at the end */
  int drain_refused;         /* arrived during the drain: answered 503 at the end */
  char rid[32];              /* request id (X-Request-Id) */
  double t0;                 /* CLOCK_MONOTONIC s at arrival */
  int route;                 /* index in the route table, or a SRV_ROUTE_* pseudo route */
  int routed;                /* the table was searched (route, params hold its answer): once */
  char params[SRV_MAX_PARAMS][128]; /* path parameters */
  char *body;                /* request body (NUL-terminated) */
  size_t body_len, body_cap;
  int body_over;             /* the body passed max_body */
  size_t discarded;          /* bytes dropped after body_over */
  int status;                /* status of the queued response */
  int stage;                 /* enum srv_stage: why the connection is suspended */
  struct srv_waiter waiter;  /* synchronous execution */
  struct store_insert ins;   /* the job being committed (SRV_STAGE_STORING) */
  char *ins_inputs;          /* owned: resolved inputs JSON text */
  char *ins_tags;            /* owned: tags JSON text */
  json_t *ins_tagv;          /* owned: tags array */
  char *ins_sub[3];          /* owned: subscriber URLs (success, in progress, failed) or NULL */
  int ins_sync;              /* synchronous execution */
  double pref_wait;          /* Prefer: wait=N honoured (s), -1 if none */
  char job_id[40];           /* for logs */
};

enum srv_stage {
  SRV_STAGE_NONE = 0,
  SRV_STAGE_STORING, /* suspended until the store's group commit has the job */
  SRV_STAGE_WAITING  /* suspended until the job finishes or the wait ends */
};

typedef enum MHD_Result (*srv_handler)(struct srv_req *r);

/* Suspends r's connection, counted, unless the stop has closed suspension: 0 suspended, -1
 * not (the caller answers instead). srv_resumed uncounts it once it runs again. */
int srv_suspend(struct srv_req *r);
void srv_resumed(struct srv_req *r);
/* Frees r's body and gives its reservation back (after parsing, and at completion). */
void srv_body_release(struct srv_req *r);

/* Reply helpers (srv_reply.c): they queue the response (adding X-Request-Id and CORS headers), record
 * metrics, and return MHD_YES/MHD_NO for the access handler. */
enum MHD_Result srv_queue(struct srv_req *r, int status, struct MHD_Response *resp);
/* Builds a response from doc (steals it) as api_dumps text with the given content type. */
struct MHD_Response *srv_json_response(json_t *doc, const char *ctype);
enum MHD_Result srv_reply_json(struct srv_req *r, int status, json_t *doc);
/* RFC 9457 problem document: type slug (URN) or full URI when it contains ':'. extra (stolen,
 * may be NULL) is merged in. */
json_t *srv_problem(int status, const char *type, const char *title, const char *detail);
enum MHD_Result srv_reply_problem(struct srv_req *r, int status, const char *type,
                                  const char *title, const char *detail);
enum MHD_Result srv_reply_problem_doc(struct srv_req *r, int status, json_t *doc);
/* The drain's refusal: 503 shutting-down (with Retry-After). */
enum MHD_Result srv_reply_draining(struct srv_req *r);
/* A 400 invalid-parameter problem naming the query parameter `name` in its errors array. */
enum MHD_Result srv_bad_param(struct srv_req *r, const char *name, const char *msg);
/* A new link object {href, rel, type, title}; type and title may be NULL (then left out). */
json_t *srv_link_new(const char *href, const char *rel, const char *type, const char *title);
const char *srv_header(struct srv_req *r, const char *name);
/* 1 if origin is one of --cors's origins (or --cors has "*"). */
int srv_origin_allowed(struct srv *s, const char *origin);
const char *srv_query(struct srv_req *r, const char *name);
/* 1 if the Content-Type ct (may be NULL) is type ("text/csv"), with any parameters. */
int srv_is_type(const char *ct, const char *type);
/* 1 if the client accepts type in its Accept header (q > 0), explicitly or via a wildcard. */
int srv_accepts(struct srv_req *r, const char *type, int allow_wildcard);
/* 1 if the client's Accept-Encoding takes gzip (or x-gzip) with q > 0. */
int srv_accepts_gzip(struct srv_req *r);

/* Endpoint handlers (srv_handlers.c). */
enum MHD_Result srv_h_landing(struct srv_req *r);
enum MHD_Result srv_h_conformance(struct srv_req *r);
enum MHD_Result srv_h_processes(struct srv_req *r);
enum MHD_Result srv_h_process(struct srv_req *r);
enum MHD_Result srv_h_execute(struct srv_req *r);
enum MHD_Result srv_h_execute_stored(struct srv_req *r);
enum MHD_Result srv_h_execute_resumed(struct srv_req *r);
enum MHD_Result srv_h_jobs(struct srv_req *r);
enum MHD_Result srv_h_job(struct srv_req *r);
enum MHD_Result srv_h_dismiss(struct srv_req *r);
enum MHD_Result srv_h_results(struct srv_req *r);
enum MHD_Result srv_h_inputs(struct srv_req *r);
enum MHD_Result srv_h_case_inputs(struct srv_req *r);
enum MHD_Result srv_h_psets(struct srv_req *r);
enum MHD_Result srv_h_pset_create(struct srv_req *r);
enum MHD_Result srv_h_pset(struct srv_req *r);
enum MHD_Result srv_h_pset_delete(struct srv_req *r);
enum MHD_Result srv_h_healthz(struct srv_req *r);
enum MHD_Result srv_h_readyz(struct srv_req *r);
enum MHD_Result srv_h_metrics(struct srv_req *r);

/* Static files: serves path under root (a realpath), 404 if absent, 403 on an escape. */
enum MHD_Result srv_static(struct srv_req *r, const char *root, const char *path);

/* Job status document (OGC statusInfo) of a stored job: new reference (srv_jobs.c). */
json_t *srv_status_doc(const struct store_job *j);

/* The api_env lookup: parameter sets from the store. */
json_t *srv_pset_lookup(void *ud, const char *id, struct sim_err *err);

#endif
