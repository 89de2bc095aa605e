/*
 * test_srv_store.c - hsusimd's job store, utilities (server/srv_util.c) and configuration
 * (server/srv_config.c), without HTTP. One suite, two backends: the store's checks run on an
 * SQLite file (server/store.c) and, when HSUSIM_TEST_PG_URI names a fresh PostgreSQL database,
 * on it too (server/store_pg.c; tests/it_srv_store_pg.py starts a PostgreSQL server and runs
 * this program with the URI set).
 *
 * References: the claim order is the documented one (priority descending, then submission
 * order); a result read back inflates to the bytes stored and starts with the gzip magic of
 * RFC 1952 (1f 8b 08); recovery follows --max-attempts; RFC 3339 times are checked against
 * `date -u -d @1700000000` (2023-11-14T22:13:20); UUIDs against RFC 4122's version/variant bits.
 * Leases: a claim's lease ends --lease after it, a heartbeat moves the end, the reaper takes back
 * only leases that ended (on PostgreSQL by the database's clock, whatever `now` the node passes), the previous holder's writes are refused (fencing); concurrent
 * claimers (threads on their own connections) never take the same job twice.
 */
#include <libpq-fe.h>
#include <pthread.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "api.h"
#include "srv.h"
#include "store.h"

#include "check.h"

static char dbpath[256];

static void rm_db(void)
{
  char p[300];
  unlink(dbpath);
  snprintf(p, sizeof p, "%s-wal", dbpath);
  unlink(p);
  snprintf(p, sizeof p, "%s-shm", dbpath);
  unlink(p);
}

static int count_cb(void *ud, const struct store_job *j)
{
  int64_t *last = ud;
  CHECK(last[0] == 0 || j->seq < last[0]); /* newest first */
  last[0] = j->seq;
  last[1]++;
  return 0;
}

/* One page of the job list (store_job_query, newest first, rows counted by count_cb in acc):
 * statuses mask (0 any), one process or NULL (any of the processes this file stores), a tag
 * or NULL, seq < before (0 from the newest). *older: a matching row follows the page. */
static int list_page(struct store *st, unsigned mask, const char *process, const char *tag,
                     int64_t before, int limit, int64_t acc[2], int *older, struct sim_err *err)
{
  struct store_job_filter f = {.status_mask = mask, .tag = tag, .before = before,
                               .limit = limit};
  static const char *const any[] = {"hsu-sine", "hsu-sweep", "ride"};
  f.process_all = !process;
  for (int i = 0; i < (process ? 1 : 3); i++)
    f.process[f.n_process++] = process ? process : any[i];
  int64_t matched = 0, first = 0, last = 0;
  int newer = 0;
  return store_job_query(st, &f, count_cb, acc, &matched, older, &newer, &first, &last, err);
}

/* The document the reaper's SQL wrote as text before schema/008 (store.c W_REAP, store_pg.c
 * REAP_SET), byte for byte: the store now keeps the code "abandoned" and the attempts and builds
 * the document when it is read (store_fail_doc), which must give these bytes. */
#define ABANDONED_LEASE_2                                                                      \
  "{\"type\":\"urn:hsusim:problem:abandoned\",\"title\":\"Job abandoned\",\"status\":500,"       \
  "\"error\":\"abandoned\",\"detail\":\"its worker stopped renewing the lease, 2 times (the "    \
  "maximum of attempts)\"}"

/* Leases (schema/005_leases.sql): claimed at t, lease 1 s. */
static void test_leases(struct store *st)
{
  struct sim_err err = {0};
  const int64_t t = 10000;
  store_set_lease(st, 1000);
  CHECK(store_job_insert(st, "lease-1", "hsu-sine", "{}", NULL, 99, t, &err) == 0);
  struct store_claim c;
  CHECK(store_job_claim(st, t, &c, &err) == STORE_OK && !strcmp(c.id, "lease-1"));
  int64_t seq = c.seq, tok = c.token;
  store_claim_clear(&c);
  int rq = -1, fl = -1;
  CHECK(store_reap(st, t + 999, 3, &rq, &fl, &err) == 0 && rq == 0 && fl == 0); /* still held */
  CHECK(store_job_heartbeat(st, seq, tok, t + 900, &err) == STORE_OK); /* now ends t + 1900 */
  CHECK(store_reap(st, t + 1500, 3, &rq, &fl, &err) == 0 && rq == 0 && fl == 0);
  CHECK(store_reap(st, t + 1901, 3, &rq, &fl, &err) == 0 && rq == 1 && fl == 0);
  struct store_job j;
  CHECK(store_job_get(st, "lease-1", &j, &err) == 0 && j.status == STORE_ACCEPTED &&
        j.attempts == 1);
  store_job_clear(&j);
  /* the frozen holder comes back: every write refused, its heartbeat too */
  CHECK(store_job_heartbeat(st, seq, tok, t + 2000, &err) == STORE_REFUSED);
  CHECK(store_job_succeed(st, seq, tok, "x", 1, 1, "e", t + 2000, &err) == STORE_REFUSED);
  CHECK(store_job_claim(st, t + 2000, &c, &err) == STORE_OK && c.seq == seq && c.token == 2);
  int64_t tok2 = c.token;
  store_claim_clear(&c);
  CHECK(store_job_heartbeat(st, seq, tok, t + 2100, &err) == STORE_REFUSED);
  CHECK(store_job_fail(st, seq, tok, "{}", "late", t + 2100, &err) == STORE_REFUSED);
  CHECK(store_job_heartbeat(st, seq, tok2, t + 2100, &err) == STORE_OK);
  /* second expiry with --max-attempts 2: failed as abandoned, not queued again */
  CHECK(store_reap(st, t + 3101, 2, &rq, &fl, &err) == 0 && rq == 0 && fl == 1);
  struct store_result res;
  CHECK(store_result_get(st, "lease-1", &res, &err) == 0 && res.status == STORE_FAILED &&
        res.problem && !strcmp(res.problem, ABANDONED_LEASE_2), "%s", res.problem);
  store_result_clear(&res);
  CHECK(store_job_succeed(st, seq, tok2, "x", 1, 1, "e", t + 3200, &err) == STORE_REFUSED);
  store_set_lease(st, STORE_LEASE_DEFAULT_MS);
}

/* Leases on PostgreSQL run on the database's clock: the `now` a node passes (here 1970 and 2100,
 * as a node whose clock is decades off would) is only recorded, never compared. Expiry is shown
 * with a 1 ms lease and a 50 ms sleep (a slower machine only makes it more expired); liveness
 * with a 60 s lease, which no check here comes near. */
static void test_leases_dbclock(struct store *st)
{
  struct sim_err err = {0};
  const int64_t t1970 = 10000, t2100 = 4102444800000LL; /* date -u -d 2100-01-01 +%s000 */
  store_set_lease(st, 60000);
  CHECK(store_job_insert(st, "lease-1", "hsu-sine", "{}", NULL, 99, t1970, &err) == 0);
  struct store_claim c;
  CHECK(store_job_claim(st, t1970, &c, &err) == STORE_OK && !strcmp(c.id, "lease-1"));
  int64_t seq = c.seq, tok = c.token;
  store_claim_clear(&c);
  int rq = -1, fl = -1;
  while (store_wait_work(st, 50) == STORE_OK) /* the insert's and earlier notifications */
    ;
  /* a claimer whose clock is 1970 and a reaper whose clock is 2100: the lease is still live */
  CHECK(store_reap(st, t2100, 3, &rq, &fl, &err) == 0 && rq == 0 && fl == 0);
  /* a reap that moved nothing notifies nobody */
  CHECK(store_wait_work(st, 200) == STORE_NOT_FOUND);
  /* start-up recovery on another node keeps a live lease */
  CHECK(store_recover(st, 3, &rq, &fl, &err) == 0 && rq == 0 && fl == 0);
  CHECK(store_job_heartbeat(st, seq, tok, t1970, &err) == STORE_OK);
  CHECK(store_reap(st, t2100, 3, &rq, &fl, &err) == 0 && rq == 0 && fl == 0);
  struct store_job j;
  CHECK(store_job_get(st, "lease-1", &j, &err) == 0 && j.status == STORE_RUNNING);
  store_job_clear(&j);
  /* a 1 ms lease renewed by a node whose clock is 2100 still ends 1 ms later; a reaper whose
   * clock is 1970 sees it ended */
  store_set_lease(st, 1);
  CHECK(store_job_heartbeat(st, seq, tok, t2100, &err) == STORE_OK);
  usleep(50000);
  CHECK(store_reap(st, t1970, 3, &rq, &fl, &err) == 0 && rq == 1 && fl == 0);
  CHECK(store_job_get(st, "lease-1", &j, &err) == 0 && j.status == STORE_ACCEPTED &&
        j.attempts == 1);
  store_job_clear(&j);
  /* fencing as in test_leases */
  CHECK(store_job_heartbeat(st, seq, tok, t1970, &err) == STORE_REFUSED);
  CHECK(store_job_succeed(st, seq, tok, "x", 1, 1, "e", t1970, &err) == STORE_REFUSED);
  store_set_lease(st, 60000);
  CHECK(store_job_claim(st, t2100, &c, &err) == STORE_OK && c.seq == seq && c.token == 2);
  int64_t tok2 = c.token;
  store_claim_clear(&c);
  CHECK(store_reap(st, t2100, 2, &rq, &fl, &err) == 0 && rq == 0 && fl == 0);
  CHECK(store_job_heartbeat(st, seq, tok, t1970, &err) == STORE_REFUSED);
  CHECK(store_job_fail(st, seq, tok, "{}", "late", t1970, &err) == STORE_REFUSED);
  /* second expiry with --max-attempts 2: failed as abandoned */
  store_set_lease(st, 1);
  CHECK(store_job_heartbeat(st, seq, tok2, t1970, &err) == STORE_OK);
  usleep(50000);
  CHECK(store_reap(st, t1970, 2, &rq, &fl, &err) == 0 && rq == 0 && fl == 1);
  struct store_result res;
  CHECK(store_result_get(st, "lease-1", &res, &err) == 0 && res.status == STORE_FAILED &&
        res.problem && !strcmp(res.problem, ABANDONED_LEASE_2), "%s", res.problem);
  store_result_clear(&res);
  CHECK(store_job_succeed(st, seq, tok2, "x", 1, 1, "e", t1970, &err) == STORE_REFUSED);
  store_set_lease(st, STORE_LEASE_DEFAULT_MS);
}

/* Concurrent claims: NCLAIMERS threads drain NCLAIM jobs; each job is taken exactly once. */
#define NCLAIM 200
#define NCLAIMERS 4

/* Runs NCLAIMERS threads of fn(arg) at once and waits for all of them. */
static void run_claimers(void *(*fn)(void *), void *arg)
{
  pthread_t th[NCLAIMERS];
  for (int k = 0; k < NCLAIMERS; k++)
    pthread_create(&th[k], NULL, fn, arg);
  for (int k = 0; k < NCLAIMERS; k++)
    pthread_join(th[k], NULL);
}
struct claimer {
  struct store *st;
  int taken[NCLAIM + 64]; /* per job index (seq offsets) */
  int64_t seq0;
  int n, errors;
};
static pthread_mutex_t claim_lock = PTHREAD_MUTEX_INITIALIZER;

static void *claimer_main(void *arg)
{
  struct claimer *cl = arg;
  for (;;) {
    struct store_claim c;
    struct sim_err err = {0};
    int rc = store_job_claim(cl->st, 20000, &c, &err);
    if (rc == STORE_NOT_FOUND)
      break;
    if (rc != STORE_OK) {
      pthread_mutex_lock(&claim_lock);
      cl->errors++;
      pthread_mutex_unlock(&claim_lock);
      break;
    }
    int i = !strncmp(c.id, "cc-", 3) ? atoi(c.id + 3) : -1;
    pthread_mutex_lock(&claim_lock);
    if (i >= 0 && i < NCLAIM)
      cl->taken[i]++;
    cl->n++;
    pthread_mutex_unlock(&claim_lock);
    store_job_succeed(cl->st, c.seq, c.token, "x", 1, 1, "e", 20001, &err);
    store_claim_clear(&c);
  }
  return NULL;
}

static void test_concurrent_claims(struct store *st)
{
  struct sim_err err = {0};
  int64_t before[STORE_NSTATUS], after[STORE_NSTATUS];
  CHECK(store_counts(st, before) == 0);
  /* the 25 page jobs (queued) are drained with them: NCLAIM + 25 claims in all */
  for (int i = 0; i < NCLAIM; i++) {
    char id[24];
    snprintf(id, sizeof id, "cc-%d", i);
    CHECK(store_job_insert(st, id, "hsu-sine", "{}", NULL, 50, 20000 + i, &err) == 0);
  }
  static struct claimer cl;
  memset(&cl, 0, sizeof cl);
  cl.st = st;
  run_claimers(claimer_main, &cl);
  int once = 0;
  for (int i = 0; i < NCLAIM; i++)
    once += cl.taken[i] == 1;
  CHECK(cl.errors == 0 && once == NCLAIM, "%d errors, %d of %d jobs claimed exactly once",
        cl.errors, once, NCLAIM);
  CHECK(cl.n == NCLAIM + before[STORE_ACCEPTED], "%d claims", cl.n);
  CHECK(store_counts(st, after) == 0 && after[STORE_ACCEPTED] == 0 &&
        after[STORE_SUCCESSFUL] - before[STORE_SUCCESSFUL] == cl.n);
}

/* Case claims (schema/006_case_claims.sql): NCASES cases of one job drained by NCLAIMERS
 * threads, each case claimed and finished exactly once; a reaped case holder's writes refused;
 * a failed and an abandoned case reported to the owner; a dismissal removes the rest. */
#define NCASES 40
struct case_claimer {
  struct store *st;
  int taken[NCASES];
  int n, errors, refused;
};

static void *case_claimer_main(void *arg)
{
  struct case_claimer *cl = arg;
  for (;;) {
    struct store_case_claim c;
    struct sim_err err = {0};
    int rc = store_case_claim(cl->st, 30000, &c, &err);
    if (rc == STORE_NOT_FOUND)
      break;
    char part[32];
    snprintf(part, sizeof part, "{\"i\":%zu}", c.idx);
    int fin = rc == STORE_OK ? store_case_finish(cl->st, c.seq, c.idx, c.token, part, NULL, NULL,
                                                 30001, &err)
                             : STORE_ERR;
    pthread_mutex_lock(&claim_lock);
    if (rc != STORE_OK || fin == STORE_ERR)
      cl->errors++;
    else if (c.idx < NCASES)
      cl->taken[c.idx]++;
    cl->refused += fin == STORE_REFUSED;
    cl->n++;
    pthread_mutex_unlock(&claim_lock);
    store_case_claim_clear(&c);
    if (rc != STORE_OK)
      break;
  }
  return NULL;
}

static void insert_done(struct store_insert *in, void *ud)
{
  (void)ud;
  CHECK(in->rc == 0, "async insert of %s: %s", in->id, in->err.text);
}

/* The autoscaling metric (store_queue_units): a queued job made of cases counts its cases
 * (store_insert.units), a plain job 1; once the job runs, its queued case rows count, and a
 * claimed case no more. Run on an empty queue; leaves none. */
static void test_queue_units(struct store *st)
{
  struct sim_err err = {0};
  int64_t units = -1;
  CHECK(store_queue_units(st, &units) == 0 && units == 0, "empty queue: %lld", (long long)units);
  struct store_insert in[2] = {
      {.id = "qu-1", .process = "study", .inputs = "{}", .priority = 400, .units = 17,
       .now = 50000, .done = insert_done},
      {.id = "qu-2", .process = "hsu-sine", .inputs = "{}", .priority = 0, .units = 0,
       .now = 50001, .done = insert_done}};
  for (int i = 0; i < 2; i++)
    CHECK(store_job_insert_async(st, &in[i]) == 0);
  store_flush(st);
  CHECK(store_queue_units(st, &units) == 0 && units == 18,
        "a queued 17-case study and a plain job: %lld units", (long long)units);
  struct store_claim c;
  CHECK(store_job_claim(st, 50010, &c, &err) == STORE_OK && !strcmp(c.id, "qu-1") &&
            c.units == 17,
        "the claim returns the stored units (17): %lld", (long long)c.units);
  int opened = 0;
  CHECK(store_cases_open(st, c.seq, c.token, 17, 50010, &opened, &err) == STORE_OK &&
        opened == 17);
  CHECK(store_queue_units(st, &units) == 0 && units == 18, "its 17 cases open: %lld",
        (long long)units);
  struct store_case_claim k;
  CHECK(store_case_claim(st, 50020, &k, &err) == STORE_OK && k.seq == c.seq);
  store_case_claim_clear(&k);
  CHECK(store_queue_units(st, &units) == 0 && units == 17, "one case claimed: %lld",
        (long long)units);
  store_claim_clear(&c);
  int prev = -1;
  CHECK(store_job_dismiss(st, "qu-1", 50030, &prev, &err) == 0 && prev == STORE_RUNNING);
  struct store_claim c2;
  CHECK(store_job_claim(st, 50040, &c2, &err) == STORE_OK && !strcmp(c2.id, "qu-2") &&
            c2.units == 1,
        "a plain job inserted with units 0 is stored as 1 unit: %lld", (long long)c2.units);
  store_claim_clear(&c2);
  CHECK(store_job_dismiss(st, "qu-2", 50030, &prev, &err) == 0 && prev == STORE_RUNNING);
  CHECK(store_queue_units(st, &units) == 0 && units == 0, "dismissed: %lld", (long long)units);
}

/* Batches (store_job_claim_many, store_job_outcomes; one statement and one commit on
 * PostgreSQL, one by one on SQLite): the claim order is store_job_claim's, each job its own
 * token; each outcome of a batch is fenced on its own (a dismissed job's refused, the others
 * stored) and a repeated batch is a no-op that succeeds. Run on an empty queue; leaves none. */
static void test_batches(struct store *st)
{
  struct sim_err err = {0};
  static const char *const ids[] = {"b-1", "b-2", "b-3", "b-4", "b-5"};
  static const int prio[] = {1, 5, 5, 0, 0};
  for (int i = 0; i < 5; i++)
    CHECK(store_job_insert(st, ids[i], "hsu-sine", "{}", NULL, prio[i], 60000 + i, &err) == 0);
  struct store_claim c[8];
  int n = -1;
  CHECK(store_job_claim_many(st, 60010, c, 3, &n, &err) == STORE_OK && n == 3, "3 of 5: %d", n);
  CHECK(n == 3 && !strcmp(c[0].id, "b-2") && !strcmp(c[1].id, "b-3") && !strcmp(c[2].id, "b-1"),
        "priority descending, then age");
  for (int i = 0; i < n; i++)
    CHECK(c[i].token == 1 && c[i].inputs && !strcmp(c[i].inputs, "{}"));
  struct store_claim d[8];
  int m = -1;
  CHECK(store_job_claim_many(st, 60020, d, 8, &m, &err) == STORE_OK && m == 2 &&
        !strcmp(d[0].id, "b-4") && !strcmp(d[1].id, "b-5"), "the rest: %d", m);
  int z = -1;
  struct store_claim e[2];
  CHECK(store_job_claim_many(st, 60030, e, 2, &z, &err) == STORE_NOT_FOUND && z == 0);
  int prev = -1;
  CHECK(store_job_dismiss(st, "b-3", 60040, &prev, &err) == 0 && prev == STORE_RUNNING);
  struct store_outcome o[5] = {
      {.seq = c[0].seq, .token = c[0].token, .now = 60050, .gz = "z", .gz_len = 1, .raw_len = 1,
       .etag = "e-2"},
      {.seq = c[1].seq, .token = c[1].token, .now = 60050, .gz = "z", .gz_len = 1, .raw_len = 1,
       .etag = "e-3"},
      {.seq = c[2].seq, .token = c[2].token, .now = 60050, .problem = "{}", .message = "m-1"},
      {.seq = d[0].seq, .token = d[0].token, .now = 60050, .gz = "z", .gz_len = 1, .raw_len = 1,
       .etag = "e-4"},
      {.seq = d[1].seq, .token = d[1].token + 1, .now = 60050, .gz = "z", .gz_len = 1,
       .raw_len = 1, .etag = "e-5"}};
  for (int round = 0; round < 2; round++) {
    CHECK(store_job_outcomes(st, o, 5, &err) == STORE_OK, "round %d: %s", round, err.text);
    CHECK(o[0].rc == STORE_OK && o[1].rc == STORE_REFUSED && o[2].rc == STORE_OK &&
              o[3].rc == STORE_OK && o[4].rc == STORE_REFUSED,
          "round %d: stored, refused (dismissed), stored, stored, refused (wrong token): %d %d "
          "%d %d %d", round, o[0].rc, o[1].rc, o[2].rc, o[3].rc, o[4].rc);
  }
  static const int want[] = {STORE_FAILED, STORE_SUCCESSFUL, STORE_DISMISSED, STORE_SUCCESSFUL,
                             STORE_RUNNING};
  for (int i = 0; i < 5; i++) {
    struct store_job j;
    CHECK(store_job_get(st, ids[i], &j, &err) == 0 && j.status == want[i], "%s: %s", ids[i],
          store_status_name(j.status));
    store_job_clear(&j);
  }
  o[4].token = d[1].token;
  CHECK(store_job_outcomes(st, o + 4, 1, &err) == STORE_OK && o[4].rc == STORE_OK);
  for (int i = 0; i < 3; i++)
    store_claim_clear(&c[i]);
  for (int i = 0; i < 2; i++)
    store_claim_clear(&d[i]);
}

static void test_case_claims(struct store *st)
{
  struct sim_err err = {0};
  struct store_claim c;
  int opened = -1;
  int64_t jobs = -1, cases = -1;
  CHECK(store_job_insert(st, "cs-1", "study", "{\"k\":1}", NULL, 300, 30000, &err) == 0);
  CHECK(store_job_claim(st, 30000, &c, &err) == STORE_OK && !strcmp(c.id, "cs-1"));
  int64_t seq = c.seq, tok = c.token;
  store_claim_clear(&c);
  CHECK(store_cases_open(st, seq, tok + 1, NCASES, 30000, &opened, &err) == STORE_REFUSED &&
        opened == 0, "a job not held under the token opens no case");
  CHECK(store_cases_open(st, seq, tok, NCASES, 30000, &opened, &err) == STORE_OK &&
        opened == NCASES, "opened %d", opened);
  CHECK(store_cases_open(st, seq, tok, NCASES, 30000, &opened, &err) == STORE_OK && opened == 0,
        "opening again adds nothing (%d)", opened);
  CHECK(store_claimable(st, &jobs, &cases) == 0 && jobs == 0 && cases == NCASES);

  /* a holder whose case lease expired: reaped, its writes refused, the case claimable again */
  struct store_case_claim k;
  store_set_lease(st, 1);
  CHECK(store_case_claim(st, 30000, &k, &err) == STORE_OK && k.seq == seq && k.idx == 0 &&
        !strcmp(k.id, "cs-1") && k.inputs && !strcmp(k.inputs, "{\"k\":1}"));
  store_set_lease(st, 30000);
  usleep(20000); /* PostgreSQL: past the 1 ms lease by the database's clock */
  int rq = -1, ab = -1;
  CHECK(store_case_reap(st, 40000, 3, &rq, &ab, &err) == 0 && rq == 1 && ab == 0, "%d %d", rq, ab);
  CHECK(store_case_heartbeat(st, seq, 0, k.token, 40001, &err) == STORE_REFUSED);
  CHECK(store_case_finish(st, seq, 0, k.token, "{\"late\":1}", NULL, NULL, 40001, &err) ==
        STORE_REFUSED, "the reaped holder's part refused");
  store_case_claim_clear(&k);

  static struct case_claimer cl;
  memset(&cl, 0, sizeof cl);
  cl.st = st;
  run_claimers(case_claimer_main, &cl);
  int once = 0;
  for (int i = 0; i < NCASES; i++)
    once += cl.taken[i] == 1;
  CHECK(cl.errors == 0 && cl.refused == 0 && once == NCASES && cl.n == NCASES,
        "%d errors, %d refused, %d of %d cases claimed and finished exactly once", cl.errors,
        cl.refused, once, NCASES);
  struct store_cases_state cs;
  CHECK(store_cases_state(st, seq, tok, &cs, &err) == 0 && cs.held && cs.done == NCASES &&
        cs.open == 0 && cs.queued == 0 && cs.bad == -1);
  json_t *parts = json_array();
  for (int i = 0; i < NCASES; i++)
    json_array_append_new(parts, json_null());
  size_t loaded = 0;
  CHECK(store_cases_get(st, seq, parts, &loaded, &err) == 0 && loaded == NCASES &&
        json_integer_value(json_object_get(json_array_get(parts, 7), "i")) == 7,
        "the part of case 0 is the second holder's, not the late one's");
  CHECK(!json_object_get(json_array_get(parts, 0), "late"));
  json_decref(parts);
  /* the owner's outcome: a repeated write by the holder (a lost reply) is a no-op that
   * succeeds; another etag is refused */
  CHECK(store_job_succeed(st, seq, tok, "x", 1, 1, "e1", 30100, &err) == STORE_OK);
  CHECK(store_job_succeed(st, seq, tok, "x", 1, 1, "e1", 30200, &err) == STORE_OK,
        "a repeated success under the same token and etag reports success");
  CHECK(store_job_succeed(st, seq, tok, "x", 1, 1, "e2", 30200, &err) == STORE_REFUSED);
  CHECK(store_job_fail(st, seq, tok, "{}", "m", 30200, &err) == STORE_REFUSED);
  struct store_job j;
  CHECK(store_job_get(st, "cs-1", &j, &err) == 0 && j.status == STORE_SUCCESSFUL &&
        j.finished == 30100 && !strcmp(j.etag, "e1"));
  store_job_clear(&j);

  /* a failed case and an abandoned one are reported to the owner; a dismissal removes the
   * rest */
  CHECK(store_job_insert(st, "cs-2", "study", "{}", NULL, 300, 30000, &err) == 0);
  CHECK(store_job_claim(st, 30000, &c, &err) == STORE_OK && !strcmp(c.id, "cs-2"));
  seq = c.seq;
  tok = c.token;
  store_claim_clear(&c);
  CHECK(store_cases_open(st, seq, tok, 3, 30000, &opened, &err) == STORE_OK && opened == 3);
  CHECK(store_case_claim(st, 30000, &k, &err) == STORE_OK && k.idx == 0);
  CHECK(store_case_finish(st, seq, 0, k.token, NULL, "{\"p\":1}", "boom", 30001, &err) ==
        STORE_OK);
  store_case_claim_clear(&k);
  store_set_lease(st, 1);
  CHECK(store_case_claim(st, 30000, &k, &err) == STORE_OK && k.idx == 1);
  store_set_lease(st, 30000);
  usleep(20000);
  CHECK(store_case_reap(st, 40000, 1, &rq, &ab, &err) == 0 && rq == 0 && ab == 1, "%d %d", rq, ab);
  store_case_claim_clear(&k);
  CHECK(store_cases_state(st, seq, tok, &cs, &err) == 0 && cs.held && cs.done == 0 &&
        cs.open == 1 && cs.queued == 1 && cs.bad == 0 && !cs.abandoned && cs.problem &&
        !strcmp(cs.problem, "{\"p\":1}") && cs.message && !strcmp(cs.message, "boom"));
  free(cs.problem);
  free(cs.message);
  CHECK(store_job_fail(st, seq, tok, "{\"p\":1}", "boom", 30300, &err) == STORE_OK);
  CHECK(store_job_fail(st, seq, tok, "{\"p\":1}", "boom", 30400, &err) == STORE_OK,
        "a repeated failure under the same token and message reports success");
  CHECK(store_job_fail(st, seq, tok, "{}", "other", 30400, &err) == STORE_REFUSED);
  CHECK(store_claimable(st, &jobs, &cases) == 0 && cases == 0, "the failed job's cases gone");
  CHECK(store_case_claim(st, 30000, &k, &err) == STORE_NOT_FOUND);
  /* dismissal of a running job with open cases */
  CHECK(store_job_insert(st, "cs-3", "study", "{}", NULL, 300, 30000, &err) == 0);
  CHECK(store_job_claim(st, 30000, &c, &err) == STORE_OK && !strcmp(c.id, "cs-3"));
  CHECK(store_cases_open(st, c.seq, c.token, 4, 30000, &opened, &err) == STORE_OK && opened == 4);
  CHECK(store_case_claim(st, 30000, &k, &err) == STORE_OK && k.seq == c.seq);
  int prev = -1;
  CHECK(store_job_dismiss(st, "cs-3", 30500, &prev, &err) == 0 && prev == STORE_RUNNING);
  CHECK(store_case_heartbeat(st, k.seq, k.idx, k.token, 30501, &err) == STORE_REFUSED,
        "a dismissed job's case holder is told to stop");
  CHECK(store_claimable(st, &jobs, &cases) == 0 && cases == 0);
  store_case_claim_clear(&k);
  store_claim_clear(&c);
}

struct removed_log {
  int n, age, size;
  char last[32];
};

static void removed_cb(void *ud, const char *id, const char *why)
{
  struct removed_log *l = ud;
  l->n++;
  l->age += !strcmp(why, "age");
  l->size += !strcmp(why, "size");
  snprintf(l->last, sizeof l->last, "%s", id);
}

/* Retention (store_retain): by age every finished job and no queued one; by size the oldest
 * finished job beyond the byte budget and not the newest that fits. Called with the 25 queued
 * "p-" jobs and only finished jobs besides. */
static void test_retention(struct store *st)
{
  struct sim_err err = {0};
  struct removed_log l = {0};
  int removed = -1;
  int64_t counts[STORE_NSTATUS];
  CHECK(store_counts(st, counts) == 0);
  int64_t finished = counts[STORE_SUCCESSFUL] + counts[STORE_FAILED] + counts[STORE_DISMISSED];
  CHECK(finished > 0);
  CHECK(store_retain(st, 0, 0, removed_cb, &l, &removed, &err) == 0 && removed == 0);
  CHECK(store_retain(st, INT64_MAX / 4, 0, removed_cb, &l, &removed, &err) == 0, "%s", err.text);
  CHECK(removed == finished && l.n == removed && l.age == removed && l.size == 0);
  CHECK(store_counts(st, counts) == 0 && counts[STORE_ACCEPTED] == 25 &&
        counts[STORE_SUCCESSFUL] + counts[STORE_FAILED] + counts[STORE_DISMISSED] == 0);
  CHECK(store_retain(st, INT64_MAX / 4, 0, NULL, NULL, &removed, &err) == 0 && removed == 0);

  /* two results of the same size, the older finished first: a budget of 1.5 of them keeps
   * the newer */
  const char *text = "{\"summary\":{\"kept\":true}}";
  size_t gzlen = 0;
  unsigned char *gz = srv_gzip(text, strlen(text), &gzlen);
  CHECK(gz != NULL);
  const char *ids[2] = {"r-old", "r-new"};
  for (int i = 0; i < 2 && gz; i++) {
    struct store_claim c;
    CHECK(store_job_insert(st, ids[i], "hsu-sine", "{}", NULL, 9, 6000 + i, &err) == 0);
    CHECK(store_job_claim(st, 6010 + i, &c, &err) == STORE_OK && !strcmp(c.id, ids[i]));
    CHECK(store_job_succeed(st, c.seq, c.token, gz, gzlen, strlen(text), "e", 6020 + i, &err) ==
          STORE_OK);
    store_claim_clear(&c);
  }
  memset(&l, 0, sizeof l);
  CHECK(store_retain(st, 0, (int64_t)(gzlen + gzlen / 2), removed_cb, &l, &removed, &err) == 0,
        "%s", err.text);
  CHECK(removed == 1 && l.size == 1 && !strcmp(l.last, "r-old"));
  struct store_job j;
  CHECK(store_job_get(st, "r-old", &j, &err) == 1);
  CHECK(store_job_get(st, "r-new", &j, &err) == 0 && j.status == STORE_SUCCESSFUL);
  store_job_clear(&j);
  CHECK(store_retain(st, 6022, 0, NULL, NULL, &removed, &err) == 0 && removed == 1);
  CHECK(store_counts(st, counts) == 0 && counts[STORE_ACCEPTED] == 25 &&
        counts[STORE_SUCCESSFUL] == 0);
  free(gz);
}

/* SQLite: a second process holding the file's write lock (here a connection of this one, to the
 * store a writer it does not own) makes the store not writable now (STORE_BUSY, worth a retry,
 * unlike a write refused by fencing, STORE_REFUSED); once the lock is gone, STORE_OK. */
static void test_writable_busy(struct store *st)
{
  sqlite3 *other = NULL;
  CHECK(sqlite3_open(dbpath, &other) == SQLITE_OK);
  CHECK(sqlite3_exec(other, "BEGIN IMMEDIATE", NULL, NULL, NULL) == SQLITE_OK);
  CHECK(store_writable(st) == STORE_BUSY);
  CHECK(sqlite3_exec(other, "ROLLBACK", NULL, NULL, NULL) == SQLITE_OK);
  sqlite3_close(other);
  CHECK(store_writable(st) == STORE_OK);
}

/* One SQL statement on db (a SQLite path or a PostgreSQL URI) outside the store, for what the
 * store's interface hides: the stored columns, and rows of the previous schema. The first
 * column of the first row (malloc'd; NULL for SQL NULL, no row or an error: *ok 0). */
static char *raw_sql(const char *db, const char *sql, int *ok)
{
  char *out = NULL;
  *ok = 0;
  if (store_is_uri(db)) {
    PGconn *c = PQconnectdb(db);
    PGresult *r = PQstatus(c) == CONNECTION_OK ? PQexec(c, sql) : NULL;
    int st = r ? PQresultStatus(r) : PGRES_FATAL_ERROR;
    *ok = st == PGRES_COMMAND_OK || st == PGRES_TUPLES_OK;
    if (!*ok)
      printf("raw_sql: %s: %s\n", sql, PQerrorMessage(c));
    if (*ok && st == PGRES_TUPLES_OK && PQntuples(r) > 0 && !PQgetisnull(r, 0, 0))
      out = strdup(PQgetvalue(r, 0, 0));
    PQclear(r);
    PQfinish(c);
    return out;
  }
  sqlite3 *s = NULL;
  sqlite3_stmt *q = NULL;
  if (sqlite3_open(db, &s) == SQLITE_OK && sqlite3_prepare_v2(s, sql, -1, &q, NULL) == SQLITE_OK) {
    int r = sqlite3_step(q);
    *ok = r == SQLITE_ROW || r == SQLITE_DONE;
    if (r == SQLITE_ROW && sqlite3_column_text(q, 0))
      out = strdup((const char *)sqlite3_column_text(q, 0));
  }
  if (!*ok)
    printf("raw_sql: %s: %s\n", sql, sqlite3_errmsg(s));
  sqlite3_finalize(q);
  sqlite3_close(s);
  return out;
}

/* Claims job id (inserted with the highest priority, so it is the one claimed) and fails it
 * with the problem document doc. */
static void fail_one(struct store *st, const char *id, const char *doc)
{
  struct sim_err err = {0};
  struct store_claim c;
  CHECK(store_job_insert(st, id, "hsu-sine", "{}", NULL, 1000, 5000, &err) == 0, "%s", err.text);
  CHECK(store_job_claim(st, 5000, &c, &err) == STORE_OK && !strcmp(c.id, id), "%s", err.text);
  CHECK(store_job_fail(st, c.seq, c.token, doc, "it failed", 5001, &err) == STORE_OK, "%s",
        err.text);
  store_claim_clear(&c);
}

/* Failures stored as codes (schema/008_failure_codes.sql): a failure reads back from the
 * columns as its code and members, and is served as the document written, byte for byte; rows
 * of the previous schema (the document as JSON text in jobs.error) convert, on migrating, to
 * the same served document. Independent reference: the document api_problem_from_err builds
 * (what the store kept as text before) and the reaper's old SQL literal. */
static void test_fail_codes(const char *db)
{
  struct store *st = NULL;
  struct sim_err err = {0};
  CHECK(store_open(&st, db, 1, &err) == 0, "%s", err.text);
  if (!st)
    return;
  struct sim_err e = {0};
  sim_err_set(&e, SIM_E_STROKE, "/inputs/unit/stroke", "the upper chamber ran out \"here\"");
  e.time = 0.123456789012345678;
  snprintf(e.chamber, sizeof e.chamber, "upper");
  e.station = 3;
  json_t *pd = api_problem_from_err(&e);
  char *doc = api_dumps(pd);
  json_decref(pd);
  fail_one(st, "fc-1", doc);
  /* the columns: the code, the members without the four the code determines, no document */
  int ok = 0;
  char *code = raw_sql(db, "SELECT fail_code FROM jobs WHERE id = 'fc-1'", &ok);
  CHECK(ok && code && !strcmp(code, "stroke_exceeded"), "%s", code ? code : "NULL");
  char *info = raw_sql(db, "SELECT fail_info FROM jobs WHERE id = 'fc-1'", &ok);
  json_t *m = info ? json_loads(info, 0, NULL) : NULL;
  CHECK(ok && json_object_size(m) == 5 && !json_object_get(m, "type") &&
            !json_object_get(m, "error") && !json_object_get(m, "status") &&
            !strcmp(json_string_value(json_object_get(m, "detail")),
                    "/inputs/unit/stroke: the upper chamber ran out \"here\"") &&
            json_real_value(json_object_get(m, "time")) == e.time &&
            !strcmp(json_string_value(json_object_get(m, "chamber")), "upper") &&
            json_integer_value(json_object_get(m, "station")) == 3 &&
            !strcmp(json_string_value(json_object_get(m, "field")), "/inputs/unit/stroke"),
        "%s", info ? info : "NULL");
  json_decref(m);
  free(code);
  free(info);
  char *old = raw_sql(db, "SELECT error FROM jobs WHERE id = 'fc-1'", &ok);
  CHECK(ok && !old); /* the old column is no longer written */
  free(old);
  struct store_result res;
  CHECK(store_result_get(st, "fc-1", &res, &err) == STORE_OK && res.problem &&
        !strcmp(res.problem, doc), "%s", res.problem ? res.problem : "NULL");
  store_result_clear(&res);
  /* the previous schema's rows: the document as text in jobs.error (and case_claims.problem),
   * written by the server of migration 007 (the reaper's literal for an abandoned job) */
  fail_one(st, "fc-2", "{}");
  fail_one(st, "fc-3", "{}");
  struct store_claim k; /* fc-4 runs, with a failed case of schema 7 */
  CHECK(store_job_insert(st, "fc-4", "hsu-sweep", "{}", NULL, 1000, 5000, &err) == 0);
  CHECK(store_job_claim(st, 5000, &k, &err) == STORE_OK && !strcmp(k.id, "fc-4"));
  int64_t seq4 = k.seq, tok4 = k.token;
  store_claim_clear(&k);
  store_close(st);
  st = NULL;
  const char *to7[] = {
      "ALTER TABLE jobs DROP COLUMN fail_code", "ALTER TABLE jobs DROP COLUMN fail_info",
      "ALTER TABLE jobs DROP COLUMN fail_attempts",
      "ALTER TABLE case_claims DROP COLUMN fail_code",
      "ALTER TABLE case_claims DROP COLUMN fail_info",
      store_is_uri(db) ? "UPDATE hsusim_schema SET version = 7" : "PRAGMA user_version = 7"};
  for (size_t i = 0; i < sizeof to7 / sizeof to7[0]; i++) {
    free(raw_sql(db, to7[i], &ok));
    CHECK(ok, "%s", to7[i]);
  }
  char sql[1024];
  snprintf(sql, sizeof sql, "UPDATE jobs SET error = '%s' WHERE id = 'fc-2'", doc);
  free(raw_sql(db, sql, &ok));
  CHECK(ok);
  snprintf(sql, sizeof sql, "UPDATE jobs SET error = '%s' WHERE id = 'fc-3'", ABANDONED_LEASE_2);
  free(raw_sql(db, sql, &ok));
  CHECK(ok);
  snprintf(sql, sizeof sql, "INSERT INTO case_claims (seq, idx, state, token, attempts, problem, "
           "message) VALUES (%lld, 0, 3, 1, 1, '%s', 'boom')", (long long)seq4, doc);
  free(raw_sql(db, sql, &ok));
  CHECK(ok);
  CHECK(store_open(&st, db, 1, &err) == 0, "%s", err.text); /* migrates 007 -> 008 */
  if (!st) {
    free(doc);
    return;
  }
  code = raw_sql(db, "SELECT fail_code FROM jobs WHERE id = 'fc-3'", &ok);
  CHECK(ok && code && !strcmp(code, "abandoned"), "%s", code ? code : "NULL");
  free(code);
  CHECK(store_result_get(st, "fc-2", &res, &err) == STORE_OK && res.problem &&
        !strcmp(res.problem, doc), "%s", res.problem ? res.problem : "NULL");
  store_result_clear(&res);
  CHECK(store_result_get(st, "fc-3", &res, &err) == STORE_OK && res.problem &&
        !strcmp(res.problem, ABANDONED_LEASE_2), "%s", res.problem ? res.problem : "NULL");
  store_result_clear(&res);
  struct store_cases_state cs;
  CHECK(store_cases_state(st, seq4, tok4, &cs, &err) == STORE_OK && cs.bad == 0 &&
            !cs.abandoned && cs.problem && !strcmp(cs.problem, doc) && cs.message &&
            !strcmp(cs.message, "boom"),
        "%s", cs.problem ? cs.problem : "NULL");
  free(cs.problem);
  free(cs.message);
  store_close(st);
  free(doc);
  if (!store_is_uri(db))
    rm_db();
}

static void test_store(const char *db)
{
  struct store *st = NULL;
  struct sim_err err = {0};
  int pg = store_is_uri(db);
  printf("backend: %s\n", pg ? "PostgreSQL" : "SQLite");
  if (!pg)
    rm_db();
  CHECK(store_open(&st, db, 1, &err) == 0, "%s", err.text);
  if (!st)
    return;
  if (pg)
    CHECK(store_wait_work(st, 0) == STORE_NOT_FOUND); /* listening now, nothing announced yet */
  else
    CHECK(store_wait_work(st, 0) == STORE_ERR); /* SQLite: no notifications, the caller polls */
  int version = -1;
  CHECK(store_schema_version(st, &version) == STORE_OK &&
        version == store_migrations[store_migration_count - 1].version);
  json_t *tags = json_pack("[s,s]", "a", "b");
  CHECK(store_job_insert(st, "job-1", "hsu-sine", "{\"x\":1}", tags, 0, 1000, &err) == 0);
  CHECK(store_job_insert(st, "job-2", "hsu-sine", "{\"x\":2}", NULL, 5, 1001, &err) == 0);
  CHECK(store_job_insert(st, "job-3", "hsu-sweep", "{\"x\":3}", tags, 0, 1002, &err) == 0);
  CHECK(store_job_insert(st, "job-1", "hsu-sine", "{}", NULL, 0, 1003, &err) == -1); /* unique */
  /* PostgreSQL: an insert retried after its COMMIT landed (its reply lost) finds the same id
   * with the same inputs: that is its success, not a conflict (the row is not doubled) */
  if (pg)
    CHECK(store_job_insert(st, "job-1", "hsu-sine", "{\"x\":1}", NULL, 0, 1003, &err) == 0,
          "%s", err.text);
  json_decref(tags);
  if (pg) /* the inserts' NOTIFY wakes a listener */
    CHECK(store_wait_work(st, 2000) == STORE_OK && store_wait_work(st, 0) == STORE_NOT_FOUND);

  /* claim order: priority first, then age */
  struct store_claim c;
  CHECK(store_job_claim(st, 2000, &c, &err) == STORE_OK && !strcmp(c.id, "job-2") &&
        c.attempts == 1 && c.token == 1);
  CHECK(!strcmp(c.inputs, "{\"x\":2}"));
  int64_t seq2 = c.seq, tok2 = c.token;
  store_claim_clear(&c);
  CHECK(store_job_claim(st, 2001, &c, &err) == STORE_OK && !strcmp(c.id, "job-1"));
  int64_t seq1 = c.seq, tok1 = c.token;
  store_claim_clear(&c);

  /* progress and result */
  CHECK(store_job_progress(st, seq1, tok1, 40, 2002) == STORE_OK);
  struct store_job j;
  CHECK(store_job_get(st, "job-1", &j, &err) == 0 && j.status == STORE_RUNNING &&
        j.progress == 40 && j.started == 2001 && !strcmp(j.tags, "[\"a\",\"b\"]"));
  store_job_clear(&j);
  const char *text = "{\"summary\":{\"f\":1.5}}";
  size_t gzlen = 0;
  unsigned char *gz = srv_gzip(text, strlen(text), &gzlen);
  CHECK(gz && gzlen > 10 && gz[0] == 0x1f && gz[1] == 0x8b && gz[2] == 8);
  char etag[17];
  srv_hash_hex(text, strlen(text), etag);
  CHECK(store_job_succeed(st, seq1, tok1, gz, gzlen, strlen(text), etag, 2003, &err) == STORE_OK);
  struct store_result res;
  CHECK(store_result_get(st, "job-1", &res, &err) == 0 && res.status == STORE_SUCCESSFUL);
  size_t n = 0;
  char *back = srv_gunzip(res.gz, res.gz_len, res.raw_len, &n);
  CHECK(back && n == strlen(text) && !strcmp(back, text) && !strcmp(res.etag, etag));
  CHECK(srv_gunzip(res.gz, res.gz_len - 4, 0, &n) == NULL); /* truncated stream refused */
  free(back);
  store_result_clear(&res);
  free(gz);
  /* the same row without its bytes (what a result request reads first, on every backend) */
  CHECK(store_result_meta(st, "job-1", &res, &err) == STORE_OK && res.status == STORE_SUCCESSFUL &&
        !res.gz && res.gz_len == 0 && res.raw_len == strlen(text) && !strcmp(res.etag, etag) &&
        !res.problem && !strcmp(res.process, "hsu-sine"));
  store_result_clear(&res);
  CHECK(store_result_meta(st, "no-such-job", &res, &err) == STORE_NOT_FOUND);
  store_result_clear(&res);

  /* dismissing a running job: the worker's result is not written afterwards */
  int prev = -1;
  CHECK(store_job_dismiss(st, "job-2", 2004, &prev, &err) == 0 && prev == STORE_RUNNING);
  CHECK(store_job_succeed(st, seq2, tok2, "x", 1, 1, "e", 2005, &err) == STORE_REFUSED);
  CHECK(store_job_fail(st, seq2, tok2, "{}", "m", 2005, &err) == STORE_REFUSED);
  CHECK(store_job_get(st, "job-2", &j, &err) == 0 && j.status == STORE_DISMISSED);
  store_job_clear(&j);
  CHECK(store_job_dismiss(st, "nope", 2006, &prev, &err) == 1);
  CHECK(store_job_dismiss(st, "job-1", 2006, &prev, &err) == 0 && prev == STORE_SUCCESSFUL);
  CHECK(store_result_get(st, "job-1", &res, &err) == 0 && res.gz == NULL); /* result deleted */
  store_result_clear(&res);

  /* recovery: job-3 left running by a "crash". SQLite (one host) takes back every running job;
   * PostgreSQL only those whose lease ended by the database's clock (other nodes may run the
   * rest; test_leases_dbclock checks that a live one is kept), so there the leases last 1 ms and
   * have ended 50 ms later. */
  if (pg)
    store_set_lease(st, 1);
  CHECK(store_job_claim(st, 3000, &c, &err) == STORE_OK && !strcmp(c.id, "job-3"));
  int64_t seq3 = c.seq, stale = c.token;
  store_claim_clear(&c);
  int requeued = -1, failed = -1;
  if (pg)
    usleep(50000);
  CHECK(store_recover(st, 3, &requeued, &failed, &err) == 0 && requeued == 1 && failed == 0);
  /* fencing: the first claim's holder comes back while the job is queued, then re-claimed */
  CHECK(store_job_succeed(st, seq3, stale, "x", 1, 1, "e", 3000, &err) == STORE_REFUSED);
  CHECK(store_job_claim(st, 3001, &c, &err) == STORE_OK && c.attempts == 2 && c.token != stale);
  store_claim_clear(&c);
  CHECK(store_job_progress(st, seq3, stale, 50, 3001) == STORE_OK); /* refused: no row moved */
  CHECK(store_job_fail(st, seq3, stale, "{}", "late", 3001, &err) == STORE_REFUSED);
  CHECK(store_job_requeue(st, seq3, stale, 3001, &err) == STORE_REFUSED);
  CHECK(store_case_put(st, seq3, stale, 0, "{}", 3001, &err) == STORE_REFUSED);
  CHECK(store_job_get(st, "job-3", &j, &err) == 0 && j.status == STORE_RUNNING &&
        j.progress == 0 && j.attempts == 2);
  store_job_clear(&j);
  CHECK(store_job_claim(st, 3002, &c, &err) == STORE_NOT_FOUND); /* nothing else queued */
  if (pg) {
    usleep(50000);
    store_set_lease(st, STORE_LEASE_DEFAULT_MS);
  }
  CHECK(store_recover(st, 2, &requeued, &failed, &err) == 0 && requeued == 0 && failed == 1);
  CHECK(store_result_get(st, "job-3", &res, &err) == 0 && res.status == STORE_FAILED &&
        res.problem && strstr(res.problem, "\"abandoned\""));
  store_result_clear(&res);
  CHECK(store_result_meta(st, "job-3", &res, &err) == STORE_OK && res.status == STORE_FAILED &&
        !res.gz && res.problem && strstr(res.problem, "\"abandoned\"") && !res.etag[0]);
  store_result_clear(&res);

  /* listing: 25 more jobs, pages of 10, tag filter */
  json_t *t2 = json_pack("[s]", "page");
  for (int i = 0; i < 25; i++) {
    char id[16];
    snprintf(id, sizeof id, "p-%02d", i);
    CHECK(store_job_insert(st, id, "ride", "{}", t2, 0, 4000 + i, &err) == 0);
  }
  json_decref(t2);
  int64_t acc[2] = {0, 0};
  int more = 0, pages = 0;
  do {
    CHECK(list_page(st, 0, NULL, "page", acc[0], 10, acc, &more, &err) == 0);
    pages++;
  } while (more && pages < 10);
  CHECK(acc[1] == 25 && pages == 3);
  int64_t acc2[2] = {0, 0};
  CHECK(list_page(st, 1u << STORE_DISMISSED, NULL, NULL, 0, 100, acc2, &more, &err) == 0);
  CHECK(acc2[1] == 2 && !more);
  int64_t acc3[2] = {0, 0};
  CHECK(list_page(st, 0, "hsu-sweep", NULL, 0, 100, acc3, &more, &err) == 0);
  CHECK(acc3[1] == 1);
  int64_t counts[STORE_NSTATUS];
  CHECK(store_counts(st, counts) == 0 && counts[STORE_ACCEPTED] == 25 &&
        counts[STORE_DISMISSED] == 2 && counts[STORE_FAILED] == 1);
  if (pg)
    test_leases_dbclock(st);
  else
    test_leases(st);
  CHECK(store_counts(st, counts) == 0 && counts[STORE_ACCEPTED] == 25 &&
        counts[STORE_FAILED] == 2);
  test_retention(st);

  /* parameter sets */
  CHECK(store_pset_insert(st, "ps-1", "hsu_unit", "mine", "{\"a\":1}", 5000, &err) == 0);
  json_t *p = NULL;
  CHECK(store_pset_get(st, "ps-1", &p, &err) == STORE_OK && p &&
        json_integer_value(json_object_get(json_object_get(p, "values"), "a")) == 1);
  json_decref(p);
  json_t *list = NULL;
  CHECK(store_pset_list(st, &list, &err) == STORE_OK && json_array_size(list) == 1);
  json_decref(list);
  CHECK(store_pset_delete(st, "ps-1", &err) == STORE_OK &&
        store_pset_delete(st, "ps-1", &err) == STORE_NOT_FOUND);
  CHECK(store_pset_get(st, "ps-1", &p, &err) == STORE_NOT_FOUND && !p);
  CHECK(store_ping(st) == STORE_OK && store_writable(st) == STORE_OK);
  if (!pg)
    test_writable_busy(st);
  store_close(st);

  /* reopening applies no migration twice and keeps the data */
  CHECK(store_open(&st, db, 0, &err) == 0);
  if (st) {
    CHECK(store_schema_version(st, &version) == STORE_OK &&
          version == store_migrations[store_migration_count - 1].version);
    CHECK(store_counts(st, counts) == 0 && counts[STORE_ACCEPTED] == 25);
    test_concurrent_claims(st);
    test_case_claims(st);
    test_queue_units(st);
    test_batches(st);
    store_close(st);
  }
  if (!pg)
    rm_db();
}

static void test_util(void)
{
  /* a password in a URI's user information or parameters is never shown */
  static const char *const dbs[][2] = {
      {"var/hsusim.db", "var/hsusim.db"},
      {"postgresql://h:5432/db", "postgresql://h:5432/db"},
      {"postgresql://u:secret@h:5432/db", "postgresql://...@h:5432/db"},
      {"postgres://u:s@cr@t@h/db?sslmode=require", "postgres://...@h/db?..."},
      {"postgresql://h/db?user=u&password=secret", "postgresql://h/db?..."},
      {"postgresql:///db?host=/run/pg&password=secret", "postgresql:///db?..."},
      {"postgresql://u:secret@h?password=x", "postgresql://...@h?..."},
  };
  for (size_t i = 0; i < sizeof dbs / sizeof dbs[0]; i++) {
    char shown[300];
    srv_db_shown(dbs[i][0], shown, sizeof shown);
    CHECK(!strcmp(shown, dbs[i][1]) && !strstr(shown, "secret"), "%s -> %s", dbs[i][0], shown);
  }
  char t[32];
  srv_time_format(1700000000123LL, t);
  CHECK(!strcmp(t, "2023-11-14T22:13:20.123Z"));
  srv_time_format(0, t);
  CHECK(!strcmp(t, "1970-01-01T00:00:00.000Z"));
  char u[37], v[37];
  srv_uuid(u);
  srv_uuid(v);
  CHECK(strlen(u) == 36 && u[8] == '-' && u[13] == '-' && u[14] == '4' && u[18] == '-' &&
        strchr("89ab", u[19]) && u[23] == '-' && strcmp(u, v) != 0);
  CHECK(srv_ct_equal("secret", 6, "secret", 6));
  CHECK(!srv_ct_equal("secret", 6, "secreT", 6));
  CHECK(!srv_ct_equal("secret", 6, "secret2", 7));
  CHECK(!srv_ct_equal("", 0, "a", 1));
  CHECK(srv_ct_equal("", 0, "", 0));
  char h1[17], h2[17];
  srv_hash_hex("", 0, h1);
  CHECK(!strcmp(h1, "cbf29ce484222325")); /* FNV-1a 64 offset basis: empty input */
  srv_hash_hex("a", 1, h2);
  CHECK(!strcmp(h2, "af63dc4c8601ec8c")); /* published FNV-1a 64 of "a" */
  /* a 1 MB compressible text round-trips with a wrong size hint */
  size_t big = 1 << 20, gl = 0, n = 0;
  char *txt = malloc(big);
  for (size_t i = 0; i < big; i++)
    txt[i] = (char)('a' + (i * 7 % 26));
  void *gz = srv_gzip(txt, big, &gl);
  char *back = gz ? srv_gunzip(gz, gl, 10, &n) : NULL;
  CHECK(back && n == big && memcmp(back, txt, big) == 0 && gl < big / 10);
  free(back);
  free(gz);
  free(txt);
}

static void test_config(void)
{
  struct srv_config c;
  struct sim_err err = {0};
  setenv("HSUSIM_WORKERS", "3", 1);
  setenv("HSUSIM_CORS_ORIGIN", "http://a.example, http://b.example", 1);
  char *argv1[] = {"hsusimd", NULL};
  CHECK(srv_config_parse(&c, 1, argv1, &err) == 0 && c.workers == 3 && c.n_cors == 2 &&
        !strcmp(c.cors[1], "http://b.example") && c.max_body == 8u * 1024 * 1024 &&
        c.listen_port == 8080 && !strcmp(c.listen_host, "127.0.0.1"));
  char *argv2[] = {"hsusimd", "--workers", "5", "--listen", "[::1]:0", "--max-body=64k",
                   "--cors-origin", "*", NULL};
  CHECK(srv_config_parse(&c, 8, argv2, &err) == 0 && c.workers == 5 && c.listen_port == 0 &&
        !strcmp(c.listen_host, "::1") && c.max_body == 65536 && c.n_cors == 1);
  char *argv3[] = {"hsusimd", "--workers", "0", NULL};
  CHECK(srv_config_parse(&c, 3, argv3, &err) == -1 && !strcmp(err.field, "--workers") &&
        strstr(err.text, "[1, 256]"));
  char *argv4[] = {"hsusimd", "--max-body", "2G", NULL};
  CHECK(srv_config_parse(&c, 3, argv4, &err) == -1 && !strcmp(err.field, "--max-body"));
  char *argv5[] = {"hsusimd", "--token-reads", NULL};
  CHECK(srv_config_parse(&c, 2, argv5, &err) == -1); /* needs --token-file */
  char *argv6[] = {"hsusimd", "--bogus", "1", NULL};
  CHECK(srv_config_parse(&c, 3, argv6, &err) == -1 && strstr(err.text, "unknown option"));
  setenv("HSUSIM_GRACE", "-1", 1);
  CHECK(srv_config_parse(&c, 1, argv1, &err) == -1 && !strcmp(err.field, "HSUSIM_GRACE"));
  unsetenv("HSUSIM_GRACE");
  unsetenv("HSUSIM_WORKERS");
  unsetenv("HSUSIM_CORS_ORIGIN");
}

int main(void)
{
  snprintf(dbpath, sizeof dbpath, "/tmp/test_srv_store_%d.db", (int)getpid());
  test_store(dbpath);
  test_fail_codes(dbpath);
  const char *uri = getenv("HSUSIM_TEST_PG_URI");
  if (uri && *uri) {
    test_store(uri);
    test_fail_codes(uri);
  }
  test_util();
  test_config();
  return check_summary("test_srv_store");
}
