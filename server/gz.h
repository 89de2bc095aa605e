/*
 * gz.h - gzip (RFC 1952) of a whole buffer and back, for the store (compact inputs) and the
 * server (results, CSV). A leaf: zlib only, no other file of server/.
 */
#ifndef GZ_H
#define GZ_H

#include <stddef.h>

/* gzip of data[0..len) at zlib level 1..9 (windowBits 15 + 16: the gzip wrapper, so the bytes
 * can go out as Content-Encoding: gzip unchanged). malloc'd, *out_len its size; NULL if zlib
 * or malloc fails. */
void *gz_deflate(const void *data, size_t len, int level, size_t *out_len);
/* The bytes of gzip stream gz[0..len), NUL-terminated (*out_len excludes the NUL). expect: the
 * inflated size if known (one allocation), else 0. NULL on a damaged or truncated stream or
 * when malloc fails. */
char *gz_inflate(const void *gz, size_t len, size_t expect, size_t *out_len);

#endif
