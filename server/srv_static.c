/*
 * srv_static.c - static files (the dashboard) from one directory, never outside it.
 *
 * Refused (403): a path with a "." or ".." segment (libmicrohttpd has already decoded %2e, so
 * encoded forms are caught too), a backslash, or whose realpath(3) leaves the root (a symbolic
 * link pointing out). Missing files and directories without index.html are 404.
 */
#include "srv.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const struct {
  const char *ext, *type;
} types[] = {
    {".html", "text/html; charset=utf-8"}, {".js", "text/javascript; charset=utf-8"},
    {".mjs", "text/javascript; charset=utf-8"}, {".css", "text/css; charset=utf-8"},
    {".json", "application/json"}, {".svg", "image/svg+xml"}, {".png", "image/png"},
    {".ico", "image/x-icon"}, {".txt", "text/plain; charset=utf-8"},
    {".map", "application/json"}, {".woff2", "font/woff2"},
};

static const char *content_type(const char *path)
{
  size_t n = strlen(path);
  for (size_t i = 0; i < sizeof types / sizeof types[0]; i++) {
    size_t k = strlen(types[i].ext);
    if (n >= k && !strcmp(path + n - k, types[i].ext))
      return types[i].type;
  }
  return "application/octet-stream";
}

static int bad_segment(const char *path)
{
  if (strchr(path, '\\'))
    return 1;
  const char *p = path;
  while (*p) {
    while (*p == '/')
      p++;
    size_t n = strcspn(p, "/");
    if ((n == 1 && p[0] == '.') || (n == 2 && p[0] == '.' && p[1] == '.'))
      return 1;
    p += n;
  }
  return 0;
}

enum MHD_Result srv_static(struct srv_req *r, const char *root, const char *path)
{
  if (bad_segment(path) || bad_segment(r->url))
    return srv_reply_problem(r, 403, "path-escape", "Forbidden",
                             "the path has a . or .. segment");
  char full[PATH_MAX], real[PATH_MAX];
  size_t pl = strlen(path);
  int n = snprintf(full, sizeof full, "%s%s%s%s", root, path[0] == '/' ? "" : "/", path,
                   (pl == 0 || path[pl - 1] == '/') ? "index.html" : "");
  if (n < 0 || (size_t)n >= sizeof full)
    return srv_reply_problem(r, 404, "not-found", "Not found", "no such file");
  if (!realpath(full, real))
    return srv_reply_problem(r, 404, "not-found", "Not found", "no such file");
  size_t rl = strlen(root);
  if (strncmp(real, root, rl) != 0 || (real[rl] != '/' && real[rl] != 0))
    return srv_reply_problem(r, 403, "path-escape", "Forbidden", "the path leaves the root");
  struct stat sb;
  if (stat(real, &sb) == 0 && S_ISDIR(sb.st_mode)) {
    if (strlen(real) + 12 >= sizeof real)
      return srv_reply_problem(r, 404, "not-found", "Not found", "no such file");
    strcat(real, "/index.html");
  }
  int fd = open(real, O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    return srv_reply_problem(r, 404, "not-found", "Not found", "no such file");
  if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
    close(fd);
    return srv_reply_problem(r, 404, "not-found", "Not found", "no such file");
  }
  struct MHD_Response *resp = MHD_create_response_from_fd64((uint64_t)sb.st_size, fd);
  if (!resp) {
    close(fd);
    return MHD_NO;
  }
  MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, content_type(real));
  MHD_add_response_header(resp, MHD_HTTP_HEADER_CACHE_CONTROL, "no-cache");
  MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
  return srv_queue(r, 200, resp);
}
