/*
 * sim_err.h - the error type shared by every layer of hsusim.
 *
 * Functions return 0 on success and -1 on failure (or a pointer / NULL) and, on failure,
 * fill an optional caller-owned struct sim_err (it may be NULL). `field` is a JSON Pointer
 * relative to the object the function was given (for example "/orifice_area"); callers
 * that know where that object sits in a job document prefix it with sim_err_prefix()
 * ("/inputs/unit/orifice_area"). The code maps to an HTTP status and to the machine-readable
 * `error` member of a problem document in one table, in api/ (api_err_status()).
 */
#ifndef SIM_ERR_H
#define SIM_ERR_H

#include <stddef.h>

enum sim_err_code {
  SIM_OK = 0,
  SIM_E_INVALID,   /* invalid input or parameter: `field` names it            -> 400 */
  SIM_E_LIMIT,     /* input over a size limit (series length, array length)  -> 400/413 */
  SIM_E_STROKE,    /* stroke_exceeded: a chamber or gas volume ran out; time, chamber, station */
  SIM_E_PRESSURE,  /* invalid_pressure: a pressure reached <= 0 with entrained air */
  SIM_E_SOLVER,    /* solver_failure: CVODE (or another solver) gave up      */
  SIM_E_CANCELLED, /* cancelled: the run's cancel flag was raised            */
  SIM_E_TIMEOUT,   /* timeout: the run passed its deadline                   */
  SIM_E_NOMEM,     /* out of memory                                          */
  SIM_E_INTERNAL   /* a bug or an unexpected library failure                 */
};

struct sim_err {
  int code;          /* enum sim_err_code */
  char field[96];    /* JSON Pointer of the offending input, "" if none */
  char text[200];    /* human-readable message, one sentence */
  double time;       /* SIM_E_STROKE / SIM_E_PRESSURE / SIM_E_SOLVER: simulated time, s */
  char chamber[8];   /* SIM_E_STROKE: "upper", "lower" or "gas"; "" otherwise */
  int station;       /* in a vehicle: 1-based station, 0 if none */
};

/* Fills err (if not NULL): code, field (may be NULL), printf-style text. Returns -1 so that
 * callers can write `return sim_err_set(err, ...);`. time/chamber/station are cleared. */
int sim_err_set(struct sim_err *err, int code, const char *field, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* Prepends prefix (a JSON Pointer such as "/inputs/unit") to err->field. NULL-safe. */
void sim_err_prefix(struct sim_err *err, const char *prefix);

/* Appends "/" and key as one JSON Pointer reference token (RFC 6901: '~' as "~0", '/' as
 * "~1") to the pointer in ptr, a buffer of size bytes. The one escaping of pointers in
 * hsusim (api_ptr_member builds on it). Returns 0, or -1 when it does not fit: ptr then holds
 * as much as fits (an escape is never split; api_ptr_member also cuts at a code point). */
int sim_ptr_append(char *ptr, size_t size, const char *key);

/* The machine-readable name of a code: "invalid_input", "limit_exceeded", "stroke_exceeded",
 * "invalid_pressure", "solver_failure", "cancelled", "timeout", "out_of_memory", "internal". */
const char *sim_err_name(int code);

#endif
