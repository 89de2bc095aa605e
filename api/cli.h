/*
 * cli.h - the `hsusim` command line (logic in cli.c; cli_main.c is the thin main).
 */
#ifndef HSUSIM_CLI_H
#define HSUSIM_CLI_H

#include <stdio.h>

/* Runs the command line. Result documents and tables go to out, messages to err.
 * Returns the exit status: 0 ok, 1 failed run, 2 invalid input or usage. */
int hsusim_cli(int argc, char **argv, FILE *out, FILE *err);

#include <jansson.h>

#include "hsu_err.h"

/* cli_run.c: runs a resolved job as api_execute does, its cases (if it is made of cases) on
 * `jobs` threads; a progress bar on tty when not NULL (pass stderr only when it is a
 * terminal). The result is byte for byte api_execute's; NULL with err on failure. */
json_t *cli_execute(const char *process, const json_t *resolved, int jobs, FILE *tty,
                    struct hsu_err *err);
/* The online CPUs (1..256): the default of --jobs. */
int cli_default_jobs(void);

#endif
