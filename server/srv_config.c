/*
 * srv_config.c - hsusimd's configuration: defaults, then HSUSIM_* environment variables, then
 * command-line flags (the last one wins). Every value is range-checked; a bad one is an error
 * naming the flag (or the variable) and its limit, never a silent clip.
 *
 * One table, `options` below, states each option once: its flag, its environment variable,
 * its default (as text its parser reads, so the default passes the same checks as a flag),
 * its help text, its parser and the member of struct srv_config it sets. --help and
 * --help-markdown (the table in docs/parts/server.md, checked by tests/it_docs_fields.sh) are
 * printed from it. A new option is one row here and one member in struct srv_config (srv.h).
 */
#include "srv.h"

#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MiB (1024UL * 1024UL)

struct srv_option;
/* A parser: reads the text v into the member of c that o names; 0, or -1 with err naming
 * o->flag and the limit. */
typedef int (*option_parser)(const struct srv_option *o, struct srv_config *c, const char *v,
                             struct sim_err *err);

struct srv_option {
  const char *flag;  /* "--name" */
  const char *arg;   /* what the value is, in --help ("N", "PATH"); NULL = a switch (no value) */
  const char *env;   /* environment variable of the same meaning */
  const char *def;   /* default, as a value the parser reads; NULL = none or `shown` */
  const char *shown; /* default as --help and the docs state it when def does not say it all
                        (computed ones: "number of cores"); NULL = def */
  const char *help;  /* one sentence or two (backticks allowed: the docs render them) */
  option_parser parse;
  size_t off, size;  /* member of struct srv_config the parser sets, and its size in bytes */
  double lo, hi;     /* limits of a number (parse_int, parse_long, parse_double) */
  const char *const *words; /* the values of an enumeration, NULL-terminated; index = value */
};

#define MEMBER(m) offsetof(struct srv_config, m), sizeof(((struct srv_config *)0)->m)
#define AT(c, o, type) ((type *)((char *)(c) + (o)->off))

/* Reads an integer in [lo, hi]; 0, or -1 with err naming flag and the limits. */
static int read_long(const char *flag, const char *v, long lo, long hi, long *out,
                     struct sim_err *err)
{
  char *end = NULL;
  errno = 0;
  long x = strtol(v, &end, 10);
  if (errno || !end || end == v || *end || x < lo || x > hi)
    return sim_err_set(err, SIM_E_INVALID, flag, "%s: \"%s\" is not an integer in [%ld, %ld]",
                       flag, v, lo, hi);
  *out = x;
  return 0;
}

static int parse_long(const struct srv_option *o, struct srv_config *c, const char *v,
                      struct sim_err *err)
{
  return read_long(o->flag, v, (long)o->lo, (long)o->hi, AT(c, o, long), err);
}

static int parse_int(const struct srv_option *o, struct srv_config *c, const char *v,
                     struct sim_err *err)
{
  assert(o->lo >= -2147483647.0 && o->hi <= 2147483647.0); /* the value fits an int */
  long x = 0;
  if (read_long(o->flag, v, (long)o->lo, (long)o->hi, &x, err) != 0)
    return -1;
  *AT(c, o, int) = (int)x;
  return 0;
}

static int parse_double(const struct srv_option *o, struct srv_config *c, const char *v,
                        struct sim_err *err)
{
  char *end = NULL;
  errno = 0;
  double x = strtod(v, &end);
  if (errno || !end || end == v || *end || !isfinite(x) || x < o->lo || x > o->hi)
    return sim_err_set(err, SIM_E_INVALID, o->flag, "%s: \"%s\" is not a number in [%g, %g]",
                       o->flag, v, o->lo, o->hi);
  *AT(c, o, double) = x;
  return 0;
}

/* Reads v as a whole number of bytes with an optional suffix among `suffixes` (k, M, G in
 * either case: 1024, 1024^2, 1024^3) into *bytes; -1 when it is not one, or over max. */
static int read_bytes(const char *v, const char *suffixes, unsigned long long max,
                      unsigned long long *bytes)
{
  char *end = NULL;
  errno = 0;
  unsigned long long x = strtoull(v, &end, 10);
  unsigned long long mul = 1;
  if (end && *end && end[1] == 0 && strchr(suffixes, *end)) {
    mul = (*end == 'k' || *end == 'K') ? 1024ULL : (*end == 'm' || *end == 'M') ? MiB : 1024ULL * MiB;
    end++;
  }
  if (errno || !end || end == v || *end || *v == '-' || x > max / mul)
    return -1;
  *bytes = x * mul;
  return 0;
}

/* A byte count with an optional k or M suffix. Limit 1 GiB: bodies are held in memory while
 * parsed. */
static int parse_size(const struct srv_option *o, struct srv_config *c, const char *v,
                      struct sim_err *err)
{
  unsigned long long x = 0;
  if (read_bytes(v, "kKmM", 1ULL << 30, &x) != 0 || x == 0)
    return sim_err_set(err, SIM_E_INVALID, o->flag,
                       "%s: \"%s\" is not a size in [1, 1G] bytes (suffix k or M)", o->flag, v);
  *AT(c, o, size_t) = (size_t)x;
  return 0;
}

/* A duration: seconds, or with a suffix s, m, h or d; 0 allowed (off); at most 100 years (a
 * bound that catches a unit mistake, ms for s, and keeps now - retention far from overflow). */
static int parse_duration(const struct srv_option *o, struct srv_config *c, const char *v,
                          struct sim_err *err)
{
  char *end = NULL;
  errno = 0;
  double x = strtod(v, &end);
  double mul = 1;
  if (end && *end && end[1] == 0 && strchr("smhd", *end)) {
    mul = *end == 'm' ? 60 : *end == 'h' ? 3600 : *end == 'd' ? 86400 : 1;
    end++;
  }
  if (errno || !end || end == v || *end || !isfinite(x) || x < 0 || x * mul > 100 * 365.25 * 86400)
    return sim_err_set(err, SIM_E_INVALID, o->flag,
                       "%s: \"%s\" is not a duration in [0, 100 years] (seconds, or suffix s, m, "
                       "h, d; 0 = off)",
                       o->flag, v);
  *AT(c, o, double) = x * mul;
  return 0;
}

/* A byte count with suffix k, M or G (powers of 1024); 0 allowed (off); at most 1 TiB (more
 * than any disk this runs on gives the store). */
static int parse_bytes(const struct srv_option *o, struct srv_config *c, const char *v,
                       struct sim_err *err)
{
  unsigned long long x = 0;
  if (read_bytes(v, "kKmMgG", 1ULL << 40, &x) != 0)
    return sim_err_set(err, SIM_E_INVALID, o->flag,
                       "%s: \"%s\" is not a size in [0, 1T] bytes (suffix k, M or G; 0 = off)",
                       o->flag, v);
  *AT(c, o, long long) = (long long)x;
  return 0;
}

static int parse_path(const struct srv_option *o, struct srv_config *c, const char *v,
                      struct sim_err *err)
{
  size_t n = strlen(v);
  if (n >= o->size)
    return sim_err_set(err, SIM_E_INVALID, o->flag, "%s: path longer than %zu bytes", o->flag,
                       o->size - 1);
  memcpy(AT(c, o, char), v, n + 1);
  return 0;
}

/* One of o->words; its index is the value (an int). */
static int parse_word(const struct srv_option *o, struct srv_config *c, const char *v,
                      struct sim_err *err)
{
  char list[128] = "";
  for (int i = 0; o->words[i]; i++) {
    if (!strcmp(v, o->words[i])) {
      *AT(c, o, int) = i;
      return 0;
    }
    api_list_add(list, sizeof list, o->words[i], "");
  }
  return sim_err_set(err, SIM_E_INVALID, o->flag, "%s: \"%s\" is not one of %s", o->flag, v,
                     list);
}

/* A switch: set (1) by the bare flag or by a true-ish environment value (1, true, yes, on). */
static int parse_switch(const struct srv_option *o, struct srv_config *c, const char *v,
                        struct sim_err *err)
{
  (void)err;
  *AT(c, o, int) = !strcmp(v, "1") || !strcmp(v, "true") || !strcmp(v, "yes") || !strcmp(v, "on");
  return 0;
}

static int parse_listen(const struct srv_option *o, struct srv_config *c, const char *v,
                        struct sim_err *err)
{
  (void)o;
  const char *colon = strrchr(v, ':');
  if (!colon || colon == v)
    return sim_err_set(err, SIM_E_INVALID, "--listen", "--listen: \"%s\" is not HOST:PORT", v);
  size_t hl = (size_t)(colon - v);
  const char *h = v;
  if (hl >= 2 && h[0] == '[' && h[hl - 1] == ']') { /* [::1]:8080 */
    h++;
    hl -= 2;
  }
  if (hl == 0 || hl >= sizeof c->listen_host)
    return sim_err_set(err, SIM_E_INVALID, "--listen", "--listen: bad host in \"%s\"", v);
  long port = 0;
  if (read_long("--listen", colon + 1, 0, 65535, &port, err) != 0)
    return -1;
  memcpy(c->listen_host, h, hl);
  c->listen_host[hl] = 0;
  c->listen_port = (int)port;
  return 0;
}

/* Appends a comma-separated list (the environment variable's form; a flag may also repeat)
 * to items, an array of max strings of len bytes holding *count; with url, each must be an
 * http:// or https:// prefix with a host. 0, or -1 with err naming o->flag and the limit. */
static int add_items(const struct srv_option *o, const char *v, char *items, size_t len, int max,
                     int *count, int url, struct sim_err *err)
{
  const char *p = v;
  while (*p) {
    size_t n = strcspn(p, ",");
    while (n && *p == ' ') {
      p++;
      n--;
    }
    if (n) {
      if (*count >= max || n >= len)
        return sim_err_set(err, SIM_E_INVALID, o->flag, "%s: at most %d %s of %zu bytes",
                           o->flag, max, url ? "prefixes" : "origins", len - 1);
      size_t sch = !strncmp(p, "http://", 7) ? 7 : !strncmp(p, "https://", 8) ? 8 : 0;
      if (url && (!sch || n <= sch))
        return sim_err_set(err, SIM_E_INVALID, o->flag,
                           "%s: \"%.*s\" is not an http:// or https:// URL prefix with a host",
                           o->flag, (int)(n < 200 ? n : 200), p);
      memcpy(items + (size_t)*count * len, p, n);
      items[(size_t)*count * len + n] = 0;
      (*count)++;
    }
    p += n;
    if (*p == ',')
      p++;
  }
  return 0;
}

/* The two lists; their option's member is the count (see clear_list). */
static int parse_cors(const struct srv_option *o, struct srv_config *c, const char *v,
                      struct sim_err *err)
{
  return add_items(o, v, c->cors[0], sizeof c->cors[0], SRV_MAX_CORS, &c->n_cors, 0, err);
}

static int parse_cb_allow(const struct srv_option *o, struct srv_config *c, const char *v,
                          struct sim_err *err)
{
  return add_items(o, v, c->cb_allow[0], sizeof c->cb_allow[0], SRV_MAX_CB_ALLOW,
                   &c->n_cb_allow, 1, err);
}

static int is_list(const struct srv_option *o)
{
  return o->parse == parse_cors || o->parse == parse_cb_allow;
}

static const char *const roles[] = {"all", "api", "worker", NULL};         /* enum srv_role */
static const char *const levels[] = {"debug", "info", "warn", "error", NULL}; /* srv_log_level */
static const char *const syncs[] = {"normal", "full", NULL};               /* sync_full 0, 1 */

/* The options, in the order --help lists them. Limits: threads and workers at most
 * SRV_WORKERS_MAX (256: more than any machine this runs on has cores); timeouts at most a day or so, enough for any job
 * and small enough to catch a unit mistake (ms for s). */
static const struct srv_option options[] = {
    {"--listen", "HOST:PORT", "HSUSIM_LISTEN", "127.0.0.1:8080", NULL,
     "address to listen on; port 0 picks a free port, printed on stdout (`hsusimd listening on "
     "http://127.0.0.1:PORT`)",
     parse_listen, MEMBER(listen_host), 0, 0, NULL},
    {"--db", "PATH|URI", "HSUSIM_DB", "var/hsusim.db", NULL,
     "SQLite job store (WAL), created if missing; its directory must exist. Or a PostgreSQL "
     "URI `postgresql://user@host/db` that many api and worker nodes share "
     "(docs/parts/scale-out.md)",
     parse_path, MEMBER(db_path), 0, 0, NULL},
    {"--role", "ROLE", "HSUSIM_ROLE", "all", NULL,
     "`all`: HTTP and jobs; `api`: HTTP only, runs no job; `worker`: runs jobs, serves only "
     "`/healthz`, `/readyz`, `/metrics` (404 elsewhere)",
     parse_word, MEMBER(role), 0, 0, roles},
    {"--workers", "N", "HSUSIM_WORKERS", NULL, "number of cores",
     "simulation worker threads (nice +5, so HTTP stays responsive)", parse_int, MEMBER(workers),
     1, SRV_WORKERS_MAX, NULL},
    {"--threads", "N", "HSUSIM_THREADS", NULL, "number of cores",
     "HTTP threads (libmicrohttpd epoll thread pool)", parse_int, MEMBER(threads), 1, SRV_WORKERS_MAX,
     NULL},
    {"--queue-capacity", "N", "HSUSIM_QUEUE_CAPACITY", "10000", NULL,
     "queued jobs at most; beyond, `503` + `Retry-After`", parse_long, MEMBER(queue_capacity), 1,
     100000000, NULL},
    {"--max-body", "BYTES", "HSUSIM_MAX_BODY", "8M", NULL,
     "request body cap (suffix `k` or `M`); beyond, `413`, before reading when Content-Length "
     "is over it",
     parse_size, MEMBER(max_body), 0, 0, NULL},
    /* 8 bodies at the cap: with their parse trees (a few times the text) this keeps bodies in
     * flight to a few hundred MB at most */
    {"--max-buffered", "BYTES", "HSUSIM_MAX_BUFFERED", "64M", NULL,
     "request bodies buffered at once, all connections together (at least `--max-body`); "
     "beyond, `503` `busy` + `Retry-After`",
     parse_size, MEMBER(max_buffered), 0, 0, NULL},
    {"--token-file", "PATH", "HSUSIM_TOKEN_FILE", NULL, "none",
     "bearer tokens, one a line (`#` comments); writes (POST, DELETE) then need "
     "`Authorization: Bearer TOKEN`",
     parse_path, MEMBER(token_file), 0, 0, NULL},
    {"--token-reads", NULL, "HSUSIM_TOKEN_READS", NULL, "off",
     "with `--token-file`, reads (GET) need a token too (`/healthz`, `/readyz` and static files "
     "stay open)",
     parse_switch, MEMBER(token_reads), 0, 0, NULL},
    {"--static-dir", "DIR", "HSUSIM_STATIC_DIR", NULL, "none",
     "dashboard files served at `/` (no escapes: `.` and `..` segments, encoded or not, and "
     "symlinks out are refused with 403)",
     parse_path, MEMBER(static_dir), 0, 0, NULL},
    {"--javascript-dir", "DIR", "HSUSIM_JAVASCRIPT_DIR", NULL,
     "/usr/share/javascript when it exists",
     "files served read-only at `/javascript/` (Debian's `libjs-*` packages, e.g. "
     "`/javascript/chart.js/...`)",
     parse_path, MEMBER(js_dir), 0, 0, NULL},
    {"--cors-origin", "ORIGIN", "HSUSIM_CORS_ORIGIN", NULL, "none",
     "allow cross-origin requests from ORIGIN (repeatable, at most 16; `*` = any); preflight "
     "`OPTIONS` answered",
     parse_cors, MEMBER(n_cors), 0, 0, NULL},
    {"--job-timeout", "SECONDS", "HSUSIM_JOB_TIMEOUT", "3600", NULL,
     "a job running longer fails with error `timeout`; 0 = no limit", parse_double,
     MEMBER(job_timeout), 0, 86400.0 * 30, NULL},
    {"--grace", "SECONDS", "HSUSIM_GRACE", "30", NULL,
     "on SIGTERM, time running jobs get to finish before they are re-queued", parse_double,
     MEMBER(grace), 0, 3600, NULL},
    {"--retention", "DURATION", "HSUSIM_RETENTION", "0", NULL,
     "finished jobs (successful, failed, dismissed) and their results are removed this long "
     "after they finished (seconds, or suffix `s`, `m`, `h`, `d`); each removal logged; 0 = "
     "kept forever",
     parse_duration, MEMBER(retention), 0, 0, NULL},
    {"--max-results-bytes", "BYTES", "HSUSIM_MAX_RESULTS_BYTES", "0", NULL,
     "stored results and problem documents kept at most (suffix `k`, `M`, `G`); beyond, the "
     "oldest finished jobs are removed first, each removal logged; 0 = no limit",
     parse_bytes, MEMBER(max_results_bytes), 0, 0, NULL},
    {"--max-attempts", "N", "HSUSIM_MAX_ATTEMPTS", "3", NULL,
     "starts of a job interrupted by crashes before it fails (`abandoned`)", parse_int,
     MEMBER(max_attempts), 1, 100, NULL},
    /* >= 1 s: the heartbeat runs every lease/3; <= 1 h: a dead worker's job waits that long */
    {"--lease", "SECONDS", "HSUSIM_LEASE", "30", NULL,
     "a claimed job's lease, renewed every SECONDS/3 while it runs; once it expires, any node's "
     "reaper puts the job back in the queue (or fails it at `--max-attempts`)", parse_double,
     MEMBER(lease), 1, 3600, NULL},
    {"--sync-wait", "SECONDS", "HSUSIM_SYNC_WAIT", "30", NULL,
     "longest wait of a synchronous execution (`Prefer: wait=N` asks for less)", parse_double,
     MEMBER(sync_wait), 0, 3600, NULL},
    {"--connection-limit", "N", "HSUSIM_CONNECTION_LIMIT", "1024", NULL, "concurrent connections",
     parse_int, MEMBER(conn_limit), 1, 65536, NULL},
    {"--connection-timeout", "SECONDS", "HSUSIM_CONNECTION_TIMEOUT", "60", NULL,
     "idle connection timeout", parse_int, MEMBER(conn_timeout), 1, 86400, NULL},
    {"--synchronous", "full|normal", "HSUSIM_SYNCHRONOUS", "full", NULL,
     "SQLite durability of acknowledged writes: `full` survives power loss, `normal` a process "
     "crash",
     parse_word, MEMBER(sync_full), 0, 0, syncs},
    {"--callback-allow", "PREFIX", "HSUSIM_CALLBACK_ALLOW", NULL, "none",
     "allow execute requests' subscriber URLs (callbacks) that start with PREFIX (http:// or "
     "https://; repeatable, at most 16); none: a `subscriber` is refused with 400 and the "
     "sender is not started",
     parse_cb_allow, MEMBER(n_cb_allow), 0, 0, NULL},
    {"--callback-retry-for", "SECONDS", "HSUSIM_CALLBACK_RETRY_FOR", "600", NULL,
     "retry a failed delivery with exponential backoff for this long after its event, then give "
     "up",
     parse_double, MEMBER(cb_retry_for), 0, 86400.0 * 7, NULL},
    {"--callback-timeout", "SECONDS", "HSUSIM_CALLBACK_TIMEOUT", "10", NULL,
     "longest callback request", parse_double, MEMBER(cb_timeout), 0.1, 600, NULL},
    {"--callback-connect-timeout", "SECONDS", "HSUSIM_CALLBACK_CONNECT_TIMEOUT", "5", NULL,
     "longest connect of a callback request", parse_double, MEMBER(cb_connect_timeout), 0.1, 600,
     NULL},
    {"--log-level", "LEVEL", "HSUSIM_LOG_LEVEL", "info", NULL,
     "`debug`, `info` (one line per request), `warn`, `error`", parse_word, MEMBER(log_level), 0,
     0, levels},
};
#define N_OPTIONS (sizeof options / sizeof options[0])

static const struct srv_option *find_option(const char *flag)
{
  for (size_t i = 0; i < N_OPTIONS; i++)
    if (!strcmp(flag, options[i].flag))
      return &options[i];
  return NULL;
}

/* Prints text's words from column col on (the current one), wrapped at 96 columns with
 * continuation lines indented to column 26. */
static void put_wrapped(FILE *out, const char *text, int col)
{
  for (const char *p = text; *p;) {
    size_t n = strcspn(p, " ");
    if (p != text && col + 1 + (int)n > 96) {
      fprintf(out, "\n%26s", "");
      col = 26;
    } else if (p != text) {
      fputc(' ', out);
      col++;
    }
    fwrite(p, 1, n, out);
    col += (int)n;
    p += n;
    while (*p == ' ')
      p++;
  }
  fputc('\n', out);
}

void srv_config_usage(FILE *out)
{
  fputs("Usage: hsusimd [OPTIONS]\n"
        "hsusim's HTTP/JSON job server (OGC API - Processes shapes, see API.md).\n"
        "\n"
        "Every option can also be set by the environment variable in brackets; a flag wins over\n"
        "the environment. The default is in parentheses.\n"
        "\n",
        out);
  for (size_t i = 0; i < N_OPTIONS; i++) {
    const struct srv_option *o = &options[i];
    char text[1024];
    int col = fprintf(out, "  %s%s%s", o->flag, o->arg ? " " : "", o->arg ? o->arg : "");
    col = col < 25 ? col + fprintf(out, "%*s", 26 - col, "") : fprintf(out, "\n%26s", "") - 1;
    snprintf(text, sizeof text, "%s [%s%s%s] (%s)", o->help, o->env, o->arg ? "" : "=1",
             is_list(o) ? ", comma-separated" : "", o->shown ? o->shown : o->def);
    put_wrapped(out, text, col);
  }
  fputs("  --help, --version\n"
        "  --help-markdown         the table of options in Markdown (docs/parts/server.md)\n"
        "\n"
        "Logs: JSON, one object a line on stderr, with request ids (rid) and job ids (job).\n"
        "Signals: SIGTERM or SIGINT stop accepting, let running jobs finish within --grace,\n"
        "re-queue the rest, checkpoint the database and exit 0. Jobs left running by a crash\n"
        "are re-queued at the next start.\n",
        out);
}

/* Prints s with | escaped (a Markdown table cell). */
static void put_cell(FILE *out, const char *s)
{
  for (; *s; s++) {
    if (*s == '|')
      fputc('\\', out);
    fputc(*s, out);
  }
}

void srv_config_markdown(FILE *out)
{
  fputs("| flag | env | default | meaning |\n|---|---|---|---|\n", out);
  for (size_t i = 0; i < N_OPTIONS; i++) {
    const struct srv_option *o = &options[i];
    fprintf(out, "| `%s%s", o->flag, o->arg ? " " : "");
    put_cell(out, o->arg ? o->arg : "");
    fprintf(out, "` | `%s%s`%s | ", o->env, o->arg ? "" : "=1",
            is_list(o) ? " (comma list)" : "");
    if (o->shown)
      fputs(o->shown, out);
    else
      fprintf(out, "`%s`", o->def);
    fputs(" | ", out);
    put_cell(out, o->help);
    fputs(" |\n", out);
  }
}

/* Sets defaults: every option's def through its parser, then the computed ones. */
static void set_defaults(struct srv_config *c)
{
  memset(c, 0, sizeof *c);
  for (size_t i = 0; i < N_OPTIONS; i++)
    if (options[i].def) {
      int rc = options[i].parse(&options[i], c, options[i].def, NULL);
      assert(rc == 0); /* a default passes its own checks */
      (void)rc;
    }
  long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
  if (ncpu < 1)
    ncpu = 1;
  c->workers = (int)(ncpu < SRV_WORKERS_MAX ? ncpu : SRV_WORKERS_MAX);
  c->threads = c->workers;
  if (access("/usr/share/javascript", R_OK | X_OK) == 0)
    snprintf(c->js_dir, sizeof c->js_dir, "/usr/share/javascript");
}

/* Splits argv[*i] (--flag=value or --flag value) into the option and its value; advances *i
 * past a separate value. 0, or -1 with err filled. */
static int next_flag(int argc, char **argv, int *i, const struct srv_option **o, const char **v,
                     struct sim_err *err)
{
  const char *a = argv[*i];
  if (strncmp(a, "--", 2) != 0)
    return sim_err_set(err, SIM_E_INVALID, a, "unexpected argument \"%s\" (see --help)", a);
  char flag[64];
  const char *eq = strchr(a, '=');
  size_t n = eq ? (size_t)(eq - a) : strlen(a);
  if (n >= sizeof flag)
    return sim_err_set(err, SIM_E_INVALID, a, "unknown option %s (see --help)", a);
  memcpy(flag, a, n);
  flag[n] = 0;
  *o = find_option(flag);
  if (!*o)
    return sim_err_set(err, SIM_E_INVALID, flag, "unknown option %s (see --help)", flag);
  if (!(*o)->arg) {
    if (eq)
      return sim_err_set(err, SIM_E_INVALID, flag, "%s takes no value", flag);
    *v = "1";
  } else if (eq) {
    *v = eq + 1;
  } else {
    if (*i + 1 >= argc)
      return sim_err_set(err, SIM_E_INVALID, a, "%s needs a value (see --help)", a);
    *v = argv[++*i];
  }
  return 0;
}

int srv_config_parse(struct srv_config *c, int argc, char **argv, struct sim_err *err)
{
  set_defaults(c);
  for (size_t i = 0; i < N_OPTIONS; i++) {
    const char *v = getenv(options[i].env);
    if (v && *v && options[i].parse(&options[i], c, v, err) != 0) {
      sim_err_set(err, SIM_E_INVALID, options[i].env, "%s: %s", options[i].env,
                  err ? err->text : "");
      return -1;
    }
  }
  int lists_from_flags[N_OPTIONS] = {0};
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      srv_config_usage(stdout);
      return 1;
    }
    if (!strcmp(a, "--help-markdown")) {
      srv_config_markdown(stdout);
      return 1;
    }
    if (!strcmp(a, "--version")) {
      printf("hsusimd 0.1.0\n");
      return 1;
    }
    const struct srv_option *o = NULL;
    const char *v = NULL;
    if (next_flag(argc, argv, &i, &o, &v, err) != 0)
      return -1;
    if (is_list(o) && !lists_from_flags[o - options]) {
      *AT(c, o, int) = 0; /* flags replace the environment's list */
      lists_from_flags[o - options] = 1;
    }
    if (o->parse(o, c, v, err) != 0)
      return -1;
  }
  if (c->token_reads && !c->token_file[0])
    return sim_err_set(err, SIM_E_INVALID, "--token-reads", "--token-reads needs --token-file");
  return 0;
}
