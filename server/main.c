/*
 * main.c - hsusimd: configuration, signals, start, drain on SIGTERM/SIGINT, exit.
 *
 * Exit status: 0 after a clean drain (or --help), 2 for a bad option, 1 when the server cannot
 * start (database, address in use, ...).
 */
#include "srv.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv)
{
  struct srv_config cfg;
  struct sim_err err = {0};
  int rc = srv_config_parse(&cfg, argc, argv, &err);
  if (rc == 1)
    return 0;
  if (rc != 0) {
    fprintf(stderr, "hsusimd: %s\n", err.text);
    return 2;
  }
  /* Signals are handled by this thread only (sigwait); every thread started later inherits
   * the mask. SIGPIPE is ignored: a client closing early is an ordinary event. */
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, NULL);
  signal(SIGPIPE, SIG_IGN);

  static struct srv s;
  if (srv_start(&s, &cfg, &err) != 0) {
    srv_log(SRV_ERROR, "cannot start", "{s:s}", "error", err.text);
    fprintf(stderr, "hsusimd: %s\n", err.text);
    srv_stop(&s);
    return 1;
  }
  printf("hsusimd listening on http://%s%s%s:%d\n", strchr(cfg.listen_host, ':') ? "[" : "",
         cfg.listen_host, strchr(cfg.listen_host, ':') ? "]" : "", s.port);
  fflush(stdout);
  int sig = 0;
  sigwait(&set, &sig);
  srv_log(SRV_INFO, "signal", "{s:i}", "signal", sig);
  srv_stop(&s);
  return 0;
}
