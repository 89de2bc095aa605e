/*
 * sim_presets.c - the presets as core structs (MODEL 1.5, 2.3, 2.6), for the tests and the
 * benchmarks. Their numbers are sim_presets.h's, the same that api/'s preset table resolves
 * (api_tables.c), so a core test and a job naming the preset run the same unit or vehicle.
 */
#include <string.h>

#include "ride.h"
#include "sim_presets.h"

#define SET_UNIT(name, value) p->name = value;

/* Members the preset lists leave to the API's defaults (hsu_params.h): the same values. */
static void unit_defaults(struct hsu_params *p)
{
  p->vapour_pressure = 2.0e3; /* MODEL 6.1 defaults */
  p->rated_pressure = 40.0e6;
  p->heat_capacity_ratio = 1.4; /* MODEL 6.3 defaults (used with gas_model thermal) */
  p->gas_temperature = 293.15;
}

void hsu_params_paper_test_unit(struct hsu_params *p)
{
  memset(p, 0, sizeof *p); /* no valves (MODEL 6.2) */
  SIM_PRESET_PAPER_TEST_UNIT(SET_UNIT, )
  unit_defaults(p);
}

void ride_unit_bmp1_station(struct hsu_params *p)
{
  hsu_params_paper_test_unit(p); /* P0 a placeholder: a vehicle uses the automatic charge */
  SIM_PRESET_BMP1_STATION_UNIT(SET_UNIT, )
}

void ride_suspension_bmp1_torsion_bar(struct ride_suspension *s)
{
  static const double c[6] = {SIM_PRESET_BMP1_TORSION_DAMPING};
  memset(s, 0, sizeof *s);
  s->type = RIDE_SUSP_TORSION_BAR;
  s->n_stiffness = 1;
  s->stiffness[0] = SIM_PRESET_BMP1_TORSION_STIFFNESS;
  s->n_damping = 6;
  memcpy(s->damping, c, sizeof c);
  s->n_motion_ratio = 1;
  s->motion_ratio[0] = 1.0;
  ride_unit_bmp1_station(&s->unit);
}

void ride_suspension_bmp1_hsu(struct ride_suspension *s)
{
  memset(s, 0, sizeof *s);
  s->type = RIDE_SUSP_HSU;
  s->n_motion_ratio = 1;
  s->motion_ratio[0] = 1.0;
  s->charge = RIDE_CHARGE_AUTO;
  ride_unit_bmp1_station(&s->unit);
}

#define SET_VEHICLE(name, value) v->name = value;

void ride_vehicle_bmp1(struct ride_vehicle *v)
{
  static const double l[6] = {SIM_PRESET_BMP1_STATIONS};
  memset(v, 0, sizeof *v);
  SIM_PRESET_BMP1_BODY(SET_VEHICLE, )
  v->n_stations = 6;
  memcpy(v->station_positions, l, sizeof l);
  SIM_PRESET_BMP1_SEAT(SET_VEHICLE, )
  v->contact = RIDE_CONTACT_BILATERAL;
  SIM_PRESET_BMP1_GRAVITY(SET_VEHICLE, )
  ride_suspension_bmp1_torsion_bar(&v->suspension);
}
