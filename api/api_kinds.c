/*
 * api_kinds.c - the kinds of parameter objects (presets and stored parameter sets name one):
 * each kind's field table. Apart from the tables so that the resolver (api_fields.c) can look
 * kinds up while the tables (api_tables.c, api_rig.c) do not depend on it.
 */
#include "api_internal.h"

const struct api_kind api_kind_table[] = {
    {"hsu_unit", &api_obj_unit},
    {"vehicle", &api_obj_vehicle},
    {"suspension", &api_obj_suspension},
    {"road", &api_obj_road},
    {"rig_data", &api_obj_rig_data},
    {NULL, NULL}};
