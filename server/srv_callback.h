/*
 * srv_callback.h - callbacks of an execute request's "subscriber" (srv_callback.c): the
 * submission check, the sender thread, its metrics.
 */
#ifndef SRV_CALLBACK_H
#define SRV_CALLBACK_H

#include "srv.h"

/* 1 if url starts with one of --callback-allow's prefixes at a boundary. */
int srv_callback_allowed(const struct srv_config *c, const char *url);
/* Checks the execute body's "subscriber" member. 0: out[0..2] (successUri, inProgressUri,
 * failedUri) are malloc'd copies or NULL; -1: errors appended (JSON Pointers under
 * /subscriber), out all NULL. */
int srv_callback_check(const struct srv *s, const json_t *subscriber, json_t *errors,
                       char *out[3]);
/* Starts the sender when --callback-allow names a prefix (else nothing to do). */
int srv_callback_start(struct srv *s, struct sim_err *err);
/* Stops it (an attempt under way is aborted and stays pending). */
void srv_callback_stop(struct srv *s);
/* Prometheus text of the callback metrics (malloc'd). */
char *srv_callback_metrics(struct srv *s);

#endif
