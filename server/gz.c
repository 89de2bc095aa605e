/*
 * gz.c - gzip (RFC 1952) of a whole buffer and back (gz.h). The compressor sizes its output
 * with deflateBound, so one deflate(Z_FINISH) call always completes; the inflater doubles its
 * buffer until the stream ends.
 */
#include "gz.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

void *gz_deflate(const void *data, size_t len, int level, size_t *out_len)
{
  z_stream z;
  memset(&z, 0, sizeof z);
  *out_len = 0;
  if (deflateInit2(&z, level, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)
    return NULL;
  uLong cap = deflateBound(&z, (uLong)len);
  unsigned char *out = malloc(cap);
  if (!out) {
    deflateEnd(&z);
    return NULL;
  }
  z.next_in = (Bytef *)(uintptr_t)data;
  z.avail_in = (uInt)len;
  z.next_out = out;
  z.avail_out = (uInt)cap;
  int rc = deflate(&z, Z_FINISH);
  *out_len = z.total_out;
  deflateEnd(&z);
  if (rc != Z_STREAM_END) {
    free(out);
    *out_len = 0;
    return NULL;
  }
  return out;
}

char *gz_inflate(const void *gz, size_t len, size_t expect, size_t *out_len)
{
  z_stream z;
  memset(&z, 0, sizeof z);
  if (inflateInit2(&z, 15 + 16) != Z_OK)
    return NULL;
  size_t cap = expect ? expect + 1 : 4 * len + 64;
  char *out = malloc(cap);
  if (!out) {
    inflateEnd(&z);
    return NULL;
  }
  z.next_in = (Bytef *)(uintptr_t)gz;
  z.avail_in = (uInt)len;
  for (;;) {
    z.next_out = (Bytef *)out + z.total_out;
    z.avail_out = (uInt)(cap - 1 - z.total_out);
    int rc = inflate(&z, Z_NO_FLUSH);
    if (rc == Z_STREAM_END)
      break;
    if (rc != Z_OK && rc != Z_BUF_ERROR)
      goto fail;
    if (z.avail_out == 0) {
      char *bigger = realloc(out, 2 * cap);
      if (!bigger)
        goto fail;
      out = bigger;
      cap *= 2;
    } else if (z.avail_in == 0) {
      goto fail; /* truncated stream */
    }
  }
  *out_len = z.total_out;
  out[z.total_out] = 0;
  inflateEnd(&z);
  return out;
fail:
  inflateEnd(&z);
  free(out);
  return NULL;
}
