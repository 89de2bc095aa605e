/*
 * api_rig.h - rig records in the API (api_rig.c: the rig_data object, hsu-validate,
 * hsu-calibrate; api_rig_csv.c: the CSV reader; api_rig_import.c: a CSV file or body to a
 * rig_data parameter set, for `hsusim rig-import` and POST /parameter-sets).
 * Private to api/ (included at the end of api_internal.h).
 *
 * Rig data arrive in the units and the sign convention of the rig (`data_units`,
 * `velocity_sign`); resolution converts them once to SI and this project's signs (MODEL 1.1:
 * z positive = compression, force positive resisting compression) and stamps the record
 * `data_units` {m, N, s}, `velocity_sign` "compression", so resolved inputs and stored sets are
 * canonical and resolving them again changes nothing.
 */
#ifndef API_RIG_H
#define API_RIG_H

#include <jansson.h>
#include <stdio.h>

#include "api_internal.h"

#define API_RIG_MAX_RECORDS 16 /* records in one validation / calibration */

/* The parameter-set kind "rig_data" (absent data_units / velocity_sign: SI, compression). */
extern const struct api_object api_obj_rig_data;

extern const struct api_process api_proc_hsu_validate, api_proc_hsu_calibrate;

/* ---- CSV (api_rig_csv.c) */

/* struct api_rig_csv_opts (the options of the import) is in api.h. */

/* Parses a rig's CSV export into rig_data values {name?, t, z, force, velocity?, frequency?,
 * settle_cycles?, data_units, velocity_sign} in the file's units (not yet converted).
 * Delimiter ',', ';' or tab (detected from the first data line); '#' comment lines and blank
 * lines skipped; a first line with a non-numeric cell is the header. Returns a new object, or
 * NULL with *errors a new array of {"pointer", "message"} naming CSV lines (a cell that is
 * empty, NaN or not a number; a short row; an unknown column). If lines is not NULL, *lines
 * receives a malloc'd array: the 1-based CSV line of each sample (caller frees). */
json_t *api_rig_csv_parse(const char *text, size_t len, const struct api_rig_csv_opts *o,
                          size_t **lines, json_t **errors);

/* `hsusim rig-import FILE.csv [--length m|mm] [--force N|kN] [--time s|ms]
 * [--velocity-sign compression|rebound] [--columns LIST] [--name NAME] [--frequency HZ]
 * [--settle-cycles N]` prints {"kind": "rig_data", "name", "values": {...resolved...}} (a
 * POST /parameter-sets body): cli/cli_rig.c, on api_rig_import_doc() of api.h. */

#endif
