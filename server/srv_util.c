/*
 * srv_util.c - clocks, identifiers, RFC 3339 times, gzip (level 6, through gz.c), hashing
 * and constant-time comparison for hsusimd.
 *
 * ETag hash: 64-bit FNV-1a, h = (h ^ byte) * 1099511628211 from h0 = 14695981039346656037;
 * it only has to change whenever the result's bytes change, not resist an attacker.
 */
#include "srv.h"
#include "gz.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>
#include <unistd.h>

int64_t srv_now_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

double srv_mono(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void rand_bytes(unsigned char *buf, size_t n)
{
  size_t got = 0;
  while (got < n) {
    ssize_t k = getrandom(buf + got, n - got, 0);
    if (k < 0) {
      if (errno == EINTR)
        continue;
      /* No entropy source at all: fall back to time and address bits (ids stay unique
       * through the database's UNIQUE constraint, which makes the insert fail loudly). */
      uint64_t x = (uint64_t)srv_now_ms() ^ ((uint64_t)(uintptr_t)buf << 17) ^ (uint64_t)got;
      for (; got < n; got++) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        buf[got] = (unsigned char)x;
      }
      return;
    }
    got += (size_t)k;
  }
}

void srv_rand_hex(char *out, size_t ndigits)
{
  static const char hex[] = "0123456789abcdef";
  unsigned char b[64];
  if (ndigits > 2 * sizeof b)
    ndigits = 2 * sizeof b;
  rand_bytes(b, (ndigits + 1) / 2);
  for (size_t i = 0; i < ndigits; i++)
    out[i] = hex[(b[i / 2] >> ((i & 1) ? 0 : 4)) & 15];
  out[ndigits] = 0;
}

void srv_uuid(char out[37])
{
  unsigned char b[16];
  rand_bytes(b, sizeof b);
  b[6] = (unsigned char)((b[6] & 0x0f) | 0x40); /* version 4 */
  b[8] = (unsigned char)((b[8] & 0x3f) | 0x80); /* variant 10 */
  snprintf(out, 37,
           "%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x", b[0], b[1],
           b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12], b[13], b[14],
           b[15]);
}

void srv_time_format(int64_t ms, char out[32])
{
  time_t sec = (time_t)(ms / 1000);
  struct tm tm;
  gmtime_r(&sec, &tm);
  /* The year is kept to four digits (times come from this machine's clock). */
  snprintf(out, 32, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", (tm.tm_year + 1900) % 10000,
           (tm.tm_mon + 1) % 100, tm.tm_mday % 100, tm.tm_hour % 100, tm.tm_min % 100,
           tm.tm_sec % 100, (int)(ms % 1000));
}

void *srv_gzip(const void *data, size_t len, size_t *out_len)
{
  return gz_deflate(data, len, 6, out_len); /* level 6: zlib's default speed/size balance */
}

char *srv_gunzip(const void *gz, size_t len, size_t expect, size_t *out_len)
{
  return gz_inflate(gz, len, expect, out_len);
}

void srv_hash_hex(const void *data, size_t len, char out[17])
{
  const unsigned char *p = data;
  uint64_t h = 14695981039346656037ULL;
  for (size_t i = 0; i < len; i++) {
    h ^= p[i];
    h *= 1099511628211ULL;
  }
  snprintf(out, 17, "%016llx", (unsigned long long)h);
}

int srv_ct_equal(const char *a, size_t alen, const char *b, size_t blen)
{
  /* Walks the longer string entirely; the difference accumulates without branches. */
  size_t n = alen > blen ? alen : blen;
  unsigned diff = (unsigned)(alen ^ blen);
  for (size_t i = 0; i < n; i++) {
    unsigned char x = i < alen ? (unsigned char)a[i] : 0;
    unsigned char y = i < blen ? (unsigned char)b[i] : 0;
    diff |= (unsigned)(x ^ y);
  }
  return diff == 0;
}

void srv_db_shown(const char *db, char *out, size_t n)
{
  if (!store_is_uri(db)) {
    snprintf(out, n, "%.250s", db);
    return;
  }
  const char *rest = strstr(db, "//") + 2;
  size_t auth = strcspn(rest, "/?"); /* [user[:password]@]host[:port] */
  const char *host = rest;
  for (size_t i = 0; i < auth; i++)
    if (rest[i] == '@')
      host = rest + i + 1;
  size_t path = strcspn(host, "?"); /* host, port and /dbname, without the parameters */
  snprintf(out, n, "%.*s%s%.*s%s", (int)(rest - db), db, host != rest ? "...@" : "",
           (int)(path > 200 ? 200 : path), host, host[path] == '?' ? "?..." : "");
}
