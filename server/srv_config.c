/*
 * srv_config.c - hsusimd's configuration: defaults, then HSUSIM_* environment variables, then
 * command-line flags (the last one wins). Every value is range-checked; a bad one is an error
 * naming the flag and its limit, never a silent clip.
 */
#include "srv.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MiB (1024UL * 1024UL)

void srv_config_usage(FILE *out)
{
  fputs(
      "Usage: hsusimd [OPTIONS]\n"
      "hsusim's HTTP/JSON job server (OGC API - Processes shapes, see API.md).\n"
      "\n"
      "Every option can also be set by the environment variable in brackets; a flag wins over\n"
      "the environment.\n"
      "\n"
      "  --listen HOST:PORT      address to listen on [HSUSIM_LISTEN] (127.0.0.1:8080);\n"
      "                          port 0 picks a free port, printed in the \"listening\" log line\n"
      "  --db PATH               SQLite job store, created if missing [HSUSIM_DB]\n"
      "                          (var/hsusim.db)\n"
      "  --role ROLE             all (HTTP and jobs), api (HTTP only, runs no job) or worker\n"
      "                          (runs jobs; only /healthz, /readyz, /metrics) [HSUSIM_ROLE] (all)\n"
      "  --workers N             simulation worker threads [HSUSIM_WORKERS] (number of cores)\n"
      "  --threads N             HTTP threads [HSUSIM_THREADS] (number of cores)\n"
      "  --queue-capacity N      queued jobs at most; beyond, 503 + Retry-After\n"
      "                          [HSUSIM_QUEUE_CAPACITY] (10000)\n"
      "  --max-body BYTES        request body cap (suffix k or M allowed); beyond, 413\n"
      "                          [HSUSIM_MAX_BODY] (8M)\n"
      "  --max-buffered BYTES    request bodies buffered at once, all connections together\n"
      "                          (at least --max-body); beyond, 503 + Retry-After\n"
      "                          [HSUSIM_MAX_BUFFERED] (64M)\n"
      "  --token-file PATH       bearer tokens, one a line; writes (POST, DELETE) then need\n"
      "                          `Authorization: Bearer TOKEN` [HSUSIM_TOKEN_FILE] (none)\n"
      "  --token-reads           with --token-file, reads need a token too\n"
      "                          [HSUSIM_TOKEN_READS=1] (off)\n"
      "  --static-dir DIR        dashboard files served at / [HSUSIM_STATIC_DIR] (none)\n"
      "  --javascript-dir DIR    files served at /javascript/ [HSUSIM_JAVASCRIPT_DIR]\n"
      "                          (/usr/share/javascript when it exists)\n"
      "  --cors-origin ORIGIN    allow cross-origin requests from ORIGIN (repeatable; * = any)\n"
      "                          [HSUSIM_CORS_ORIGIN, comma-separated] (none)\n"
      "  --job-timeout SECONDS   a job running longer fails with `timeout`; 0 = no limit\n"
      "                          [HSUSIM_JOB_TIMEOUT] (3600)\n"
      "  --grace SECONDS         on SIGTERM, time running jobs get to finish before they are\n"
      "                          re-queued [HSUSIM_GRACE] (30)\n"
      "  --max-attempts N        starts of a job interrupted by crashes before it fails\n"
      "                          [HSUSIM_MAX_ATTEMPTS] (3)\n"
      "  --sync-wait SECONDS     longest wait of a synchronous execution (Prefer: wait=N asks\n"
      "                          for less) [HSUSIM_SYNC_WAIT] (30)\n"
      "  --connection-limit N    concurrent connections [HSUSIM_CONNECTION_LIMIT] (1024)\n"
      "  --connection-timeout S  idle connection timeout [HSUSIM_CONNECTION_TIMEOUT] (60)\n"
      "  --synchronous full|normal  SQLite durability: full survives power loss, normal a\n"
      "                          process crash [HSUSIM_SYNCHRONOUS] (full)\n"
      "  --callback-allow PREFIX allow execute requests' subscriber URLs (callbacks) that\n"
      "                          start with PREFIX (http:// or https://; repeatable)\n"
      "                          [HSUSIM_CALLBACK_ALLOW, comma-separated] (none: a subscriber\n"
      "                          is refused with 400)\n"
      "  --callback-retry-for S  retry a failed delivery with exponential backoff for this\n"
      "                          long after its event [HSUSIM_CALLBACK_RETRY_FOR] (600)\n"
      "  --callback-timeout S    longest callback request [HSUSIM_CALLBACK_TIMEOUT] (10)\n"
      "  --callback-connect-timeout S  longest connect of a callback request\n"
      "                          [HSUSIM_CALLBACK_CONNECT_TIMEOUT] (5)\n"
      "  --log-level LEVEL       debug, info (one line per request), warn, error\n"
      "                          [HSUSIM_LOG_LEVEL] (info)\n"
      "  --help, --version\n"
      "\n"
      "Logs: JSON, one object a line on stderr, with request ids (rid) and job ids (job).\n"
      "Signals: SIGTERM or SIGINT stop accepting, let running jobs finish within --grace,\n"
      "re-queue the rest, checkpoint the database and exit 0. Jobs left running by a crash\n"
      "are re-queued at the next start.\n",
      out);
}

static int parse_long(const char *flag, const char *v, long lo, long hi, long *out,
                      struct hsu_err *err)
{
  char *end = NULL;
  errno = 0;
  long x = strtol(v, &end, 10);
  if (errno || !end || end == v || *end || x < lo || x > hi)
    return hsu_err_set(err, HSU_E_INVALID, flag, "%s: \"%s\" is not an integer in [%ld, %ld]",
                       flag, v, lo, hi);
  *out = x;
  return 0;
}

static int parse_double(const char *flag, const char *v, double lo, double hi, double *out,
                        struct hsu_err *err)
{
  char *end = NULL;
  errno = 0;
  double x = strtod(v, &end);
  if (errno || !end || end == v || *end || !isfinite(x) || x < lo || x > hi)
    return hsu_err_set(err, HSU_E_INVALID, flag, "%s: \"%s\" is not a number in [%g, %g]", flag,
                       v, lo, hi);
  *out = x;
  return 0;
}

static int parse_size(const char *flag, const char *v, size_t *out, struct hsu_err *err)
{
  char *end = NULL;
  errno = 0;
  unsigned long long x = strtoull(v, &end, 10);
  unsigned long long mul = 1;
  if (end && (*end == 'k' || *end == 'K'))
    mul = 1024, end++;
  else if (end && (*end == 'm' || *end == 'M'))
    mul = MiB, end++;
  /* Limit 1 GiB: bodies are held in memory while parsed. */
  if (errno || !end || end == v || *end || x == 0 || x > (1ULL << 30) / mul)
    return hsu_err_set(err, HSU_E_INVALID, flag,
                       "%s: \"%s\" is not a size in [1, 1G] bytes (suffix k or M)", flag, v);
  *out = (size_t)(x * mul);
  return 0;
}

static int parse_listen(const char *v, struct srv_config *c, struct hsu_err *err)
{
  const char *colon = strrchr(v, ':');
  if (!colon || colon == v)
    return hsu_err_set(err, HSU_E_INVALID, "--listen", "--listen: \"%s\" is not HOST:PORT", v);
  size_t hl = (size_t)(colon - v);
  const char *h = v;
  if (hl >= 2 && h[0] == '[' && h[hl - 1] == ']') { /* [::1]:8080 */
    h++;
    hl -= 2;
  }
  if (hl == 0 || hl >= sizeof c->listen_host)
    return hsu_err_set(err, HSU_E_INVALID, "--listen", "--listen: bad host in \"%s\"", v);
  long port = 0;
  if (parse_long("--listen", colon + 1, 0, 65535, &port, err) != 0)
    return -1;
  memcpy(c->listen_host, h, hl);
  c->listen_host[hl] = 0;
  c->listen_port = (int)port;
  return 0;
}

static int copy_path(const char *flag, const char *v, char *dst, size_t n, struct hsu_err *err)
{
  if (strlen(v) >= n)
    return hsu_err_set(err, HSU_E_INVALID, flag, "%s: path longer than %zu bytes", flag, n - 1);
  memcpy(dst, v, strlen(v) + 1);
  return 0;
}

static int add_cors(struct srv_config *c, const char *v, struct hsu_err *err)
{
  /* A comma-separated list is accepted (the environment variable's form). */
  const char *p = v;
  while (*p) {
    size_t n = strcspn(p, ",");
    while (n && (*p == ' ')) {
      p++;
      n--;
    }
    if (n) {
      if (c->n_cors >= SRV_MAX_CORS || n >= sizeof c->cors[0])
        return hsu_err_set(err, HSU_E_INVALID, "--cors-origin",
                           "--cors-origin: at most %d origins of %zu bytes", SRV_MAX_CORS,
                           sizeof c->cors[0] - 1);
      memcpy(c->cors[c->n_cors], p, n);
      c->cors[c->n_cors][n] = 0;
      c->n_cors++;
    }
    p += n;
    if (*p == ',')
      p++;
  }
  return 0;
}

/* Callback URL prefixes: http:// or https:// followed by a host; comma-separated allowed. */
static int add_cb_allow(struct srv_config *c, const char *v, struct hsu_err *err)
{
  const char *p = v;
  while (*p) {
    size_t n = strcspn(p, ",");
    while (n && *p == ' ') {
      p++;
      n--;
    }
    if (n) {
      if (c->n_cb_allow >= SRV_MAX_CB_ALLOW || n >= sizeof c->cb_allow[0])
        return hsu_err_set(err, HSU_E_INVALID, "--callback-allow",
                           "--callback-allow: at most %d prefixes of %zu bytes",
                           SRV_MAX_CB_ALLOW, sizeof c->cb_allow[0] - 1);
      size_t sch = !strncmp(p, "http://", 7) ? 7 : !strncmp(p, "https://", 8) ? 8 : 0;
      if (!sch || n <= sch)
        return hsu_err_set(err, HSU_E_INVALID, "--callback-allow",
                           "--callback-allow: \"%.*s\" is not an http:// or https:// URL prefix "
                           "with a host",
                           (int)(n < 200 ? n : 200), p);
      memcpy(c->cb_allow[c->n_cb_allow], p, n);
      c->cb_allow[c->n_cb_allow][n] = 0;
      c->n_cb_allow++;
    }
    p += n;
    if (*p == ',')
      p++;
  }
  return 0;
}

static int set_option(struct srv_config *c, const char *flag, const char *v, struct hsu_err *err)
{
  long l = 0;
  if (!strcmp(flag, "--listen"))
    return parse_listen(v, c, err);
  if (!strcmp(flag, "--db"))
    return copy_path(flag, v, c->db_path, sizeof c->db_path, err);
  if (!strcmp(flag, "--role")) {
    static const char *const names[] = {"all", "api", "worker"};
    for (int i = 0; i < 3; i++)
      if (!strcmp(v, names[i])) {
        c->role = i;
        return 0;
      }
    return hsu_err_set(err, HSU_E_INVALID, flag, "--role %s: one of all, api, worker", v);
  }
  if (!strcmp(flag, "--workers")) {
    if (parse_long(flag, v, 1, 256, &l, err))
      return -1;
    c->workers = (int)l;
    return 0;
  }
  if (!strcmp(flag, "--threads")) {
    if (parse_long(flag, v, 1, 256, &l, err))
      return -1;
    c->threads = (int)l;
    return 0;
  }
  if (!strcmp(flag, "--queue-capacity"))
    return parse_long(flag, v, 1, 100000000L, &c->queue_capacity, err);
  if (!strcmp(flag, "--max-body"))
    return parse_size(flag, v, &c->max_body, err);
  if (!strcmp(flag, "--max-buffered"))
    return parse_size(flag, v, &c->max_buffered, err);
  if (!strcmp(flag, "--token-file"))
    return copy_path(flag, v, c->token_file, sizeof c->token_file, err);
  if (!strcmp(flag, "--static-dir"))
    return copy_path(flag, v, c->static_dir, sizeof c->static_dir, err);
  if (!strcmp(flag, "--javascript-dir"))
    return copy_path(flag, v, c->js_dir, sizeof c->js_dir, err);
  if (!strcmp(flag, "--cors-origin"))
    return add_cors(c, v, err);
  if (!strcmp(flag, "--job-timeout"))
    return parse_double(flag, v, 0, 86400.0 * 30, &c->job_timeout, err);
  if (!strcmp(flag, "--grace"))
    return parse_double(flag, v, 0, 3600, &c->grace, err);
  if (!strcmp(flag, "--sync-wait"))
    return parse_double(flag, v, 0, 3600, &c->sync_wait, err);
  if (!strcmp(flag, "--max-attempts")) {
    if (parse_long(flag, v, 1, 100, &l, err))
      return -1;
    c->max_attempts = (int)l;
    return 0;
  }
  if (!strcmp(flag, "--connection-limit")) {
    if (parse_long(flag, v, 1, 65536, &l, err))
      return -1;
    c->conn_limit = (int)l;
    return 0;
  }
  if (!strcmp(flag, "--connection-timeout")) {
    if (parse_long(flag, v, 1, 86400, &l, err))
      return -1;
    c->conn_timeout = (int)l;
    return 0;
  }
  if (!strcmp(flag, "--synchronous")) {
    if (!strcmp(v, "full"))
      c->sync_full = 1;
    else if (!strcmp(v, "normal"))
      c->sync_full = 0;
    else
      return hsu_err_set(err, HSU_E_INVALID, flag, "%s: \"%s\" is not full or normal", flag, v);
    return 0;
  }
  if (!strcmp(flag, "--callback-allow"))
    return add_cb_allow(c, v, err);
  if (!strcmp(flag, "--callback-retry-for"))
    return parse_double(flag, v, 0, 86400.0 * 7, &c->cb_retry_for, err);
  if (!strcmp(flag, "--callback-timeout"))
    return parse_double(flag, v, 0.1, 600, &c->cb_timeout, err);
  if (!strcmp(flag, "--callback-connect-timeout"))
    return parse_double(flag, v, 0.1, 600, &c->cb_connect_timeout, err);
  if (!strcmp(flag, "--log-level")) {
    static const char *const names[] = {"debug", "info", "warn", "error"};
    for (int i = 0; i < 4; i++)
      if (!strcmp(v, names[i])) {
        c->log_level = i;
        return 0;
      }
    return hsu_err_set(err, HSU_E_INVALID, flag, "%s: \"%s\" is not debug, info, warn or error",
                       flag, v);
  }
  return hsu_err_set(err, HSU_E_INVALID, flag, "unknown option %s (see --help)", flag);
}

static int truthy(const char *v)
{
  return v && (!strcmp(v, "1") || !strcmp(v, "true") || !strcmp(v, "yes") || !strcmp(v, "on"));
}

int srv_config_parse(struct srv_config *c, int argc, char **argv, struct hsu_err *err)
{
  static const struct {
    const char *env, *flag;
  } envs[] = {
      {"HSUSIM_LISTEN", "--listen"},
      {"HSUSIM_DB", "--db"},
      {"HSUSIM_ROLE", "--role"},
      {"HSUSIM_WORKERS", "--workers"},
      {"HSUSIM_THREADS", "--threads"},
      {"HSUSIM_QUEUE_CAPACITY", "--queue-capacity"},
      {"HSUSIM_MAX_BODY", "--max-body"},
      {"HSUSIM_MAX_BUFFERED", "--max-buffered"},
      {"HSUSIM_TOKEN_FILE", "--token-file"},
      {"HSUSIM_STATIC_DIR", "--static-dir"},
      {"HSUSIM_JAVASCRIPT_DIR", "--javascript-dir"},
      {"HSUSIM_CORS_ORIGIN", "--cors-origin"},
      {"HSUSIM_JOB_TIMEOUT", "--job-timeout"},
      {"HSUSIM_GRACE", "--grace"},
      {"HSUSIM_MAX_ATTEMPTS", "--max-attempts"},
      {"HSUSIM_SYNC_WAIT", "--sync-wait"},
      {"HSUSIM_CONNECTION_LIMIT", "--connection-limit"},
      {"HSUSIM_CONNECTION_TIMEOUT", "--connection-timeout"},
      {"HSUSIM_SYNCHRONOUS", "--synchronous"},
      {"HSUSIM_LOG_LEVEL", "--log-level"},
      {"HSUSIM_CALLBACK_ALLOW", "--callback-allow"},
      {"HSUSIM_CALLBACK_RETRY_FOR", "--callback-retry-for"},
      {"HSUSIM_CALLBACK_TIMEOUT", "--callback-timeout"},
      {"HSUSIM_CALLBACK_CONNECT_TIMEOUT", "--callback-connect-timeout"},
  };
  memset(c, 0, sizeof *c);
  long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
  if (ncpu < 1)
    ncpu = 1;
  snprintf(c->listen_host, sizeof c->listen_host, "127.0.0.1");
  c->listen_port = 8080;
  snprintf(c->db_path, sizeof c->db_path, "var/hsusim.db");
  c->workers = (int)(ncpu < 256 ? ncpu : 256);
  c->threads = c->workers;
  c->queue_capacity = 10000;
  c->max_body = 8 * MiB;
  c->max_buffered = 64 * MiB; /* 8 bodies at the cap: with their parse trees (a few times the
                                 text) this keeps bodies in flight to a few hundred MB at most */
  if (access("/usr/share/javascript", R_OK | X_OK) == 0)
    snprintf(c->js_dir, sizeof c->js_dir, "/usr/share/javascript");
  c->job_timeout = 3600;
  c->grace = 30;
  c->max_attempts = 3;
  c->sync_wait = 30;
  c->conn_limit = 1024;
  c->conn_timeout = 60;
  c->sync_full = 1;
  c->log_level = SRV_INFO;
  c->cb_retry_for = 600;
  c->cb_timeout = 10;
  c->cb_connect_timeout = 5;

  for (size_t i = 0; i < sizeof envs / sizeof envs[0]; i++) {
    const char *v = getenv(envs[i].env);
    if (v && *v && set_option(c, envs[i].flag, v, err) != 0) {
      hsu_err_set(err, HSU_E_INVALID, envs[i].env, "%s: %s", envs[i].env, err ? err->text : "");
      return -1;
    }
  }
  if (truthy(getenv("HSUSIM_TOKEN_READS")))
    c->token_reads = 1;

  int cors_from_flags = 0, cb_from_flags = 0;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      srv_config_usage(stdout);
      return 1;
    }
    if (!strcmp(a, "--version")) {
      printf("hsusimd 0.1.0\n");
      return 1;
    }
    if (!strcmp(a, "--token-reads")) {
      c->token_reads = 1;
      continue;
    }
    char flag[64];
    const char *v = NULL;
    const char *eq = strchr(a, '=');
    if (strncmp(a, "--", 2) != 0)
      return hsu_err_set(err, HSU_E_INVALID, a, "unexpected argument \"%s\" (see --help)", a);
    if (eq) {
      size_t n = (size_t)(eq - a);
      if (n >= sizeof flag)
        return hsu_err_set(err, HSU_E_INVALID, a, "unknown option %s (see --help)", a);
      memcpy(flag, a, n);
      flag[n] = 0;
      v = eq + 1;
    } else {
      snprintf(flag, sizeof flag, "%s", a);
      if (i + 1 >= argc)
        return hsu_err_set(err, HSU_E_INVALID, a, "%s needs a value (see --help)", a);
      v = argv[++i];
    }
    if (!strcmp(flag, "--callback-allow") && !cb_from_flags) {
      c->n_cb_allow = 0; /* flags replace the environment's list */
      cb_from_flags = 1;
    }
    if (!strcmp(flag, "--cors-origin") && !cors_from_flags) {
      c->n_cors = 0; /* flags replace the environment's list */
      cors_from_flags = 1;
    }
    if (set_option(c, flag, v, err) != 0)
      return -1;
  }
  if (c->token_reads && !c->token_file[0])
    return hsu_err_set(err, HSU_E_INVALID, "--token-reads", "--token-reads needs --token-file");
  return 0;
}
