/*
 * api_convert.c - resolved JSON objects to the core's inputs: the unit (struct hsu_params, from
 * the list of hsu_params.h), the vehicle (struct ride_vehicle) and the road (struct
 * ride_road). The objects are resolved (every field present and in range), so a missing
 * member is a bug in the tables: SIM_E_INTERNAL.
 */
#include "api_internal.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "ride.h"

/* ---- the unit (MODEL 1.5, 6.2, 6.3) */

const char *const api_gas_models[] = {"polytropic", "thermal", NULL}; /* enum hsu_gas_model */

int api_unit_to_params(const json_t *u, struct hsu_params *p, struct sim_err *err)
{
  int bad = 0;
  memset(p, 0, sizeof *p);
  /* every field of the list in hsu_params.h; an optional one (API_OPT: thermal_time_constant,
   * needed by the thermal gas only) only when present; the enum by its name's index */
#define REAL(f, unit, use, lo, lk, hi, hk, def, flags, ...)                                    \
  if (!((flags) & API_OPT) || json_object_get(u, #f))                                          \
    p->f = api_num(u, #f, &bad);
#define INT(f, ...) p->f = (int)api_int(u, #f, &bad);
#define ENUM(f, def, flags, list, ...) p->f = api_enum(u, #f, list, &bad);
  HSU_UNIT_PARAMS(REAL, INT, ENUM)
#undef REAL
#undef INT
#undef ENUM
  const json_t *vs = json_object_get(u, "valves");
  static const char *const dir[2] = {"compression", "rebound"}; /* enum hsu_valve_dir */
  for (int i = 0; i < 2 && vs; i++) {
    const json_t *v = json_object_get(vs, dir[i]);
    if (!v)
      continue;
    p->valves[i].present = 1;
#define VALVE(f, ...) p->valves[i].f = api_num(v, #f, &bad);
    HSU_VALVE_PARAMS(VALVE)
#undef VALVE
  }
  if (bad)
    return sim_err_set(err, SIM_E_INTERNAL, "", "unit object is not resolved");
  return 0;
}

/* ---- the vehicle and the road (MODEL 2, 4.1) */

static int station_values(const json_t *o, const char *name, double *dst, int *count, int *bad)
{
  const json_t *v = json_object_get(o, name);
  *count = 0;
  if (!v)
    return 0;
  if (json_is_number(v)) {
    dst[0] = json_number_value(v);
    *count = 1;
    return 0;
  }
  if (!json_is_array(v) || json_array_size(v) > RIDE_MAX_STATIONS) {
    *bad = 1;
    return -1;
  }
  for (size_t i = 0; i < json_array_size(v); i++)
    dst[i] = json_number_value(json_array_get(v, i));
  *count = (int)json_array_size(v);
  return 0;
}

int api_vehicle_to_core(const json_t *v, struct ride_vehicle *rv, struct sim_err *err)
{
  int bad = 0;
  memset(rv, 0, sizeof *rv);
  rv->body_mass = api_num(v, "body_mass", &bad);
  rv->body_pitch_inertia = api_num(v, "body_pitch_inertia", &bad);
  rv->wheel_mass = api_num(v, "wheel_mass", &bad);
  rv->wheel_stiffness = api_num(v, "wheel_stiffness", &bad);
  rv->wheel_damping = api_num(v, "wheel_damping", &bad);
  rv->seat_position = api_num(v, "seat_position", &bad);
  rv->gravity = api_num(v, "gravity", &bad);
  rv->contact = strcmp(api_str(v, "contact", &bad), "unilateral") == 0
                    ? RIDE_CONTACT_UNILATERAL
                    : RIDE_CONTACT_BILATERAL;
  const json_t *pos = json_object_get(v, "station_positions");
  if (!json_is_array(pos) || json_array_size(pos) < RIDE_MIN_STATIONS ||
      json_array_size(pos) > RIDE_MAX_STATIONS)
    bad = 1;
  else {
    rv->n_stations = (int)json_array_size(pos);
    for (int i = 0; i < rv->n_stations; i++)
      rv->station_positions[i] = json_number_value(json_array_get(pos, (size_t)i));
  }
  const json_t *s = json_object_get(v, "suspension");
  struct ride_suspension *rs = &rv->suspension;
  const char *type = api_str(s, "type", &bad);
  if (strcmp(type, "torsion_bar") == 0) {
    rs->type = RIDE_SUSP_TORSION_BAR;
    station_values(s, "stiffness", rs->stiffness, &rs->n_stiffness, &bad);
    station_values(s, "damping", rs->damping, &rs->n_damping, &bad);
  } else if (strcmp(type, "hsu_polynomial") == 0) {
    rs->type = RIDE_SUSP_HSU_POLYNOMIAL;
    const json_t *c = json_object_get(s, "coefficients");
    if (!json_is_array(c) || json_array_size(c) > RIDE_MAX_POLY_DEGREE + 1)
      bad = 1;
    else {
      rs->n_coefficients = (int)json_array_size(c);
      for (int i = 0; i < rs->n_coefficients; i++)
        rs->coefficients[i] = json_number_value(json_array_get(c, (size_t)i));
    }
    station_values(s, "motion_ratio", rs->motion_ratio, &rs->n_motion_ratio, &bad);
    station_values(s, "damping", rs->damping, &rs->n_damping, &bad);
    const json_t *rg = json_object_get(s, "range"); /* MODEL 6.4 */
    if (json_array_size(rg) == 2) {
      rs->has_range = 1;
      rs->range[0] = json_number_value(json_array_get(rg, 0));
      rs->range[1] = json_number_value(json_array_get(rg, 1));
    }
  } else if (strcmp(type, "hsu") == 0) {
    rs->type = RIDE_SUSP_HSU;
    station_values(s, "motion_ratio", rs->motion_ratio, &rs->n_motion_ratio, &bad);
    rs->charge = RIDE_CHARGE_AUTO;
    if (!bad && api_unit_to_params(json_object_get(s, "unit"), &rs->unit, err) < 0)
      return -1;
  } else {
    bad = 1;
  }
  if (bad)
    return sim_err_set(err, SIM_E_INTERNAL, "", "vehicle object is not resolved");
  return 0;
}

int api_road_to_core(const json_t *r, struct ride_road *rr, double **xbuf, double **zbuf,
                     struct sim_err *err)
{
  int bad = 0;
  *xbuf = *zbuf = NULL;
  const char *type = api_str(r, "type", &bad);
  static const char *const types[] = {"sine", "sine_time", "bump", "iso8608", "profile", "flat"};
  int t = -1;
  for (int i = 0; i < 6; i++)
    if (strcmp(type, types[i]) == 0)
      t = i;
  if (t < 0)
    return sim_err_set(err, SIM_E_INTERNAL, "/road", "road object is not resolved");
  ride_road_defaults(rr, t);
  const json_t *speed = json_object_get(r, "speed");
  rr->speed = speed ? json_number_value(speed) : 0;
  switch (t) {
  case RIDE_ROAD_SINE:
    rr->amplitude = api_num(r, "amplitude", &bad);
    rr->wavelength = api_num(r, "wavelength", &bad);
    break;
  case RIDE_ROAD_SINE_TIME:
    rr->amplitude = api_num(r, "amplitude", &bad);
    rr->frequency = api_num(r, "frequency", &bad);
    rr->in_phase = api_bool(r, "in_phase", &bad);
    break;
  case RIDE_ROAD_BUMP:
    rr->height = api_num(r, "height", &bad);
    rr->length = api_num(r, "length", &bad);
    rr->x0 = api_num(r, "x0", &bad);
    break;
  case RIDE_ROAD_ISO8608: {
    const json_t *c = json_object_get(r, "class");
    if (c) {
      if (ride_iso8608_gd0(json_string_value(c)[0], &rr->gd0) < 0)
        bad = 1;
    } else {
      rr->gd0 = api_num(r, "gd0", &bad);
    }
    rr->seed = (uint64_t)api_int(r, "seed", &bad);
    rr->harmonics = (int)api_int(r, "harmonics", &bad);
    rr->n_min = api_num(r, "n_min", &bad);
    rr->n_max = api_num(r, "n_max", &bad);
    rr->fade_in = api_num(r, "fade_in", &bad);
    break;
  }
  case RIDE_ROAD_PROFILE: {
    size_t nx = 0, nz = 0;
    *xbuf = api_num_array(r, "x", &nx, &bad);
    *zbuf = api_num_array(r, "z", &nz, &bad);
    if (nx != nz)
      bad = 1;
    rr->x = *xbuf;
    rr->z = *zbuf;
    rr->n = nx;
    break;
  }
  default: break;
  }
  return api_arrays_end(bad, xbuf, zbuf, "/road", "road object is not resolved", err);
}
