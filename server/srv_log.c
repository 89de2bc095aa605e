/*
 * srv_log.c - JSON log lines on stderr: {"ts": RFC 3339, "level", "msg", ...members}, one
 * object per line, written with a single write(2) so lines from different threads never mix.
 * Callers never pass secrets (tokens are not logged anywhere).
 */
#include "srv.h"

#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static int log_level = SRV_INFO;
static const char *const level_names[] = {"debug", "info", "warn", "error"};

void srv_log_set_level(int level)
{
  log_level = level;
}

int srv_log_enabled(int level)
{
  return level >= log_level;
}

void srv_log(int level, const char *msg, const char *fmt, ...)
{
  if (level < log_level)
    return;
  json_t *o = NULL;
  if (fmt) {
    va_list ap;
    va_start(ap, fmt);
    o = json_vpack_ex(NULL, 0, fmt, ap);
    va_end(ap);
  }
  if (!json_is_object(o)) {
    json_decref(o);
    o = json_object();
  }
  char ts[32];
  srv_time_format(srv_now_ms(), ts);
  json_t *line = json_pack("{s:s, s:s, s:s}", "ts", ts, "level", level_names[level & 3], "msg",
                           msg ? msg : "");
  if (line && o)
    json_object_update(line, o);
  json_decref(o);
  char *text = line ? json_dumps(line, JSON_COMPACT | JSON_REAL_PRECISION(6)) : NULL;
  json_decref(line);
  if (!text)
    return;
  size_t n = strlen(text);
  char *buf = realloc(text, n + 2);
  if (!buf) {
    free(text);
    return;
  }
  buf[n] = '\n';
  ssize_t w = write(STDERR_FILENO, buf, n + 1);
  (void)w;
  free(buf);
}
