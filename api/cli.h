/*
 * cli.h - the `hsusim` command line (logic in cli.c; cli_main.c is the thin main).
 */
#ifndef HSUSIM_CLI_H
#define HSUSIM_CLI_H

#include <stdio.h>

/* Runs the command line. Result documents and tables go to out, messages to err.
 * Returns the exit status: 0 ok, 1 failed run, 2 invalid input or usage. */
int hsusim_cli(int argc, char **argv, FILE *out, FILE *err);

#endif
