/* cli_main.c - the `hsusim` binary: everything is in cli.c (hsusim_cli). */
#include <stdio.h>

#include "cli.h"

int main(int argc, char **argv)
{
  return hsusim_cli(argc, argv, stdout, stderr);
}
