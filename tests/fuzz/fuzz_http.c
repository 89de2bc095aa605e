/*
 * fuzz_http.c - libFuzzer harness: hsusimd's whole request path (libmicrohttpd parsing, the
 * route table, headers, authentication, body collection and cap, the handlers, the store)
 * driven in-process.
 *
 * The server has no dispatch seam below libmicrohttpd, so the harness starts the real server
 * (srv_start: the daemon, its store on a temporary database, one worker) once, and hands every
 * input to it as the bytes a client sends on a fresh connection: one end of a socketpair given
 * to the daemon with MHD_add_connection (no TCP, no port), the input written, the write side
 * shut, and the reply read until the server closes. Configuration: a token (writes need
 * `Authorization: Bearer fuzz-token`), a static directory, a CORS origin, a queue of 4 jobs,
 * --job-timeout 0.2 s and --sync-wait 0 so that no accepted job can hold the fuzzer.
 *
 * Input: by default structured (line 1 the method, line 2 the target, header lines, an empty
 * line, the body; the harness adds Host, "Connection: close" and Content-Length), so that the
 * handlers, not HTTP framing, take the fuzzer's time; an input starting "RAW\n" is sent as
 * it is (libmicrohttpd's parser in front).
 * Properties: no crash, leak or sanitizer report in the server; whatever the server answers
 * starts with a status line "HTTP/1.x NNN"; every 500 inputs /healthz still answers 200 within
 * 10 s (a deadlock or a starved daemon is reported).
 */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <strings.h>
#include <unistd.h>

#include "srv.h"
#include "fuzz_common.h"

static struct srv server;
static int started;

static void write_file(const char *path, const char *text)
{
  FILE *f = fopen(path, "w");
  if (!f)
    fuzz_fail("cannot write %s", path);
  fputs(text, f);
  fclose(f);
}

static void start_server(void)
{
  char dir[] = "/tmp/hsusim-fuzz-http-XXXXXX";
  if (!mkdtemp(dir))
    fuzz_fail("mkdtemp: %s", strerror(errno));
  char db[256], tok[256], stat_dir[256], idx[300], secret[300];
  snprintf(db, sizeof db, "%s/jobs.db", dir);
  snprintf(tok, sizeof tok, "%s/tokens", dir);
  snprintf(stat_dir, sizeof stat_dir, "%s/static", dir);
  snprintf(idx, sizeof idx, "%s/index.html", stat_dir);
  snprintf(secret, sizeof secret, "%s/secret", dir);
  mkdir(stat_dir, 0755);
  write_file(idx, "<!doctype html><title>fuzz</title>\n");
  write_file(secret, "outside the static root\n");
  write_file(tok, "fuzz-token\n");
  char *argv[] = {"hsusimd", "--listen", "127.0.0.1:0", "--db", db, "--workers", "1",
                  "--threads", "1", "--queue-capacity", "4", "--job-timeout", "0.2",
                  "--sync-wait", "0", "--token-file", tok, "--static-dir", stat_dir,
                  "--cors-origin", "http://fuzz.example", "--log-level", "error",
                  "--connection-timeout", "5", "--max-body", "64k", "--synchronous", "normal",
                  NULL};
  int argc = (int)(sizeof argv / sizeof argv[0]) - 1;
  struct srv_config cfg;
  struct sim_err err = {0};
  if (srv_config_parse(&cfg, argc, argv, &err) != 0)
    fuzz_fail("config: %s", err.text);
  if (srv_start(&server, &cfg, &err) != 0)
    fuzz_fail("srv_start: %s", err.text);
  started = 1;
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
  (void)argc;
  (void)argv;
  signal(SIGPIPE, SIG_IGN);
  start_server();
  return 0;
}

/* Sends req (len bytes) on a fresh connection and reads the reply until the server closes
 * or has been quiet for quiet_ms after the last byte either way. Returns the number of reply
 * bytes (the first sizeof reply kept in reply). */
static size_t exchange(const char *req, size_t len, char *reply, size_t cap, int quiet_ms)
{
  int sv[2];
  if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
    fuzz_fail("socketpair: %s", strerror(errno));
  struct sockaddr_un sa;
  memset(&sa, 0, sizeof sa);
  sa.sun_family = AF_UNIX;
  if (MHD_add_connection(server.mhd, sv[1], (const struct sockaddr *)&sa, sizeof sa) != MHD_YES)
    fuzz_fail("MHD_add_connection refused the connection");
  fcntl(sv[0], F_SETFL, O_NONBLOCK);
  size_t off = 0, got = 0;
  if (len == 0)
    shutdown(sv[0], SHUT_WR);
  int idle = 0;
  for (;;) {
    struct pollfd p = {sv[0], POLLIN | (off < len ? POLLOUT : 0), 0};
    int n = poll(&p, 1, 1);
    if (n == 0) {
      if (++idle >= quiet_ms)
        break; /* quiet: an incomplete request the server still waits on */
      continue;
    }
    if (n < 0) {
      if (errno == EINTR)
        continue;
      fuzz_fail("poll: %s", strerror(errno));
    }
    idle = 0;
    if (p.revents & POLLOUT) {
      ssize_t w = write(sv[0], req + off, len - off);
      if (w > 0)
        off += (size_t)w;
      else if (w < 0 && errno != EAGAIN)
        off = len; /* the server closed: stop writing */
      if (off >= len)
        shutdown(sv[0], SHUT_WR);
    }
    if (p.revents & (POLLIN | POLLHUP | POLLERR)) {
      char buf[4096];
      ssize_t r = read(sv[0], buf, sizeof buf);
      if (r > 0) {
        size_t k = got < cap ? ((size_t)r < cap - got ? (size_t)r : cap - got) : 0;
        memcpy(reply + got, buf, k);
        got += (size_t)r;
      } else if (r == 0 || (errno != EAGAIN && errno != EINTR)) {
        break; /* the server closed */
      }
    }
  }
  close(sv[0]);
  return got;
}

static void check_status_line(const char *reply, size_t got)
{
  if (got >= 12 && (memcmp(reply, "HTTP/1.", 7) != 0 || reply[8] != ' ' || reply[9] < '1' ||
                    reply[9] > '5'))
    fuzz_fail("the reply does not start with a status line: %.40s", reply);
}

/* Builds a well-formed request from the structured input: line 1 the method, line 2 the
 * target, then header lines up to an empty line, then the body. "Connection: close" and, unless
 * the input gives one, Content-Length are added, so that the server answers and closes. */
static char *build(const uint8_t *data, size_t size, size_t *out_len)
{
  size_t cap = 2 * size + 256, n = 0;
  char *out = malloc(cap);
  if (!out)
    fuzz_fail("out of memory");
  const char *p = (const char *)data, *end = p + size;
  const char *lines[2] = {"GET", "/"};
  size_t lens[2] = {3, 1};
  for (int i = 0; i < 2 && p < end; i++) {
    const char *nl = memchr(p, '\n', (size_t)(end - p));
    lines[i] = p;
    lens[i] = nl ? (size_t)(nl - p) : (size_t)(end - p);
    p = nl ? nl + 1 : end;
  }
  for (int i = 0; i < 2; i++) {
    for (size_t k = 0; k < lens[i]; k++)
      out[n++] = (lines[i][k] == '\r') ? ' ' : lines[i][k];
    out[n++] = ' ';
  }
  n--;
  memcpy(out + n, " HTTP/1.1\r\nHost: fuzz\r\nConnection: close\r\n", 42);
  n += 42;
  int has_cl = 0;
  while (p < end) {
    const char *nl = memchr(p, '\n', (size_t)(end - p));
    size_t l = nl ? (size_t)(nl - p) : (size_t)(end - p);
    if (l == 0 || (l == 1 && p[0] == '\r')) {
      p = nl ? nl + 1 : end;
      break;
    }
    if (l >= 15 && !strncasecmp(p, "content-length:", 15))
      has_cl = 1;
    for (size_t k = 0; k < l; k++)
      out[n++] = p[k] == '\r' ? ' ' : p[k];
    out[n++] = '\r';
    out[n++] = '\n';
    p = nl ? nl + 1 : end;
  }
  size_t body = (size_t)(end - p);
  if (!has_cl)
    n += (size_t)snprintf(out + n, cap - n, "Content-Length: %zu\r\n", body);
  out[n++] = '\r';
  out[n++] = '\n';
  memcpy(out + n, p, body);
  n += body;
  *out_len = n;
  return out;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static unsigned long count;
  char reply[4096];
  size_t got;
  if (size >= 4 && !memcmp(data, "RAW\n", 4)) {
    /* Raw bytes: libmicrohttpd's own parser in front of ours. */
    got = exchange((const char *)data + 4, size - 4, reply, sizeof reply, 30);
  } else {
    size_t len = 0;
    char *req = build(data, size, &len);
    got = exchange(req, len, reply, sizeof reply, 300);
    free(req);
  }
  check_status_line(reply, got);
  /* Liveness: every 500 inputs the server must still answer a probe. */
  if (++count % 500 == 0) {
    static const char probe[] = "GET /healthz HTTP/1.1\r\nHost: f\r\nConnection: close\r\n\r\n";
    got = exchange(probe, sizeof probe - 1, reply, sizeof reply, 10000);
    if (got < 12 || memcmp(reply + 9, "200", 3) != 0)
      fuzz_fail("the server stopped answering /healthz after %lu inputs", count);
  }
  return 0;
}
