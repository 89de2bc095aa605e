/*
 * cli.h - the `hsusim` command line (cli/: logic in cli.c, job runs with threads and progress
 * in cli_run.c, rig-import in cli_rig.c; cli_main.c is the thin main). Only the CLI links it:
 * the server does not.
 */
#ifndef HSUSIM_CLI_H
#define HSUSIM_CLI_H

#include <stdio.h>

/* Runs the command line. Result documents and tables go to out, messages to err.
 * Returns the exit status: 0 ok, 1 failed run, 2 invalid input or usage. */
int hsusim_cli(int argc, char **argv, FILE *out, FILE *err);

/* The whole of file `path` ("-": stdin) in a new buffer (not NUL-terminated), *len its size;
 * NULL with one line "WHO: PATH: reason" on err (cannot open, over 256 MiB, read error). */
char *cli_read_file(const char *path, const char *who, size_t *len, FILE *err);

/* `hsusim rig-import FILE.csv [options]` (cli_rig.c): a rig's CSV export to a rig_data
 * parameter-set document on out; argv[0] is "rig-import". Returns the exit status (0, or 2
 * with a problem document naming the CSV lines). */
int cli_rig_import(int argc, char **argv, FILE *out, FILE *err);

#include <jansson.h>

#include "sim_err.h"

/* cli_run.c: runs a resolved job as api_execute does, its cases (if it is made of cases) on
 * `jobs` threads; a progress bar on tty when not NULL (pass stderr only when it is a
 * terminal). The result is byte for byte api_execute's; NULL with err on failure. */
json_t *cli_execute(const char *process, const json_t *resolved, int jobs, FILE *tty,
                    struct sim_err *err);
/* The online CPUs (1..256): the default of --jobs. */
int cli_default_jobs(void);

#endif
