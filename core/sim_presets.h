/*
 * sim_presets.h - the numbers of the named parameter sets (presets: MODEL 1.5, 2.3, 2.6),
 * stated once. The core expands them into C assignments (hsu_params_paper_test_unit,
 * ride_unit_bmp1_station, ride_suspension_bmp1_torsion_bar, ride_vehicle_bmp1 in
 * sim_presets.c: the tests' and benchmarks' inputs), api/ into the JSON text of its preset
 * table (api_tables.c), which is what jobs, the CLI and the server resolve. A value written
 * here is the same double on both sides: the same decimal token, read by the C compiler and by
 * strtod, both correctly rounded.
 *
 * A list LIST(X, S) names each member once as X(name, value) (name: the C member, the API
 * field), S between two members (C: nothing; JSON: ", "), in the JSON's order. An array is a
 * plain comma list of values.
 */
#ifndef SIM_PRESETS_H
#define SIM_PRESETS_H

/* `paper-test-unit` (MODEL 1.5; V1, V2 assumed): every parameter the API requires, and
 * entrained_air, ambient_pressure, gravity. The validity and thermal ones take the API's
 * defaults (MODEL 6.1, 6.3; hsu_params.h). */
#define SIM_PRESET_PAPER_TEST_UNIT(X, S)                                                       \
  X(orifice_area, 2.009e-6) S X(orifice_count, 2) S X(discharge_coefficient, 0.65)            \
  S X(oil_density, 850) S X(bulk_modulus, 1.3e9) S X(piston_area, 1.0178e-3)                  \
  S X(rod_area, 9.5e-5) S X(floating_piston_area, 9.621e-4) S X(piston_mass, 0.05)            \
  S X(floating_piston_mass, 0.055) S X(piston_friction, 0.25)                                 \
  S X(floating_piston_friction, 0.3) S X(gas_precharge_pressure, 2.0e6)                       \
  S X(gas_volume, 20.4e-5) S X(polytropic_index, 1.35) S X(upper_chamber_volume, 1.8e-4)      \
  S X(lower_chamber_volume, 1.5e-4) S X(transition_pressure, 1.0e4) S X(entrained_air, 0)     \
  S X(ambient_pressure, 0) S X(gravity, 9.81)

/* `bmp1-station-unit` (MODEL 2.3, assumption): paper-test-unit with these members; its mp,
 * p_amb, g are the paper's, and its P0 is replaced by the automatic charge in a vehicle. */
#define SIM_PRESET_BMP1_STATION_UNIT(X, S)                                                     \
  X(piston_area, 3.1416e-3) S X(floating_piston_area, 3.1416e-3) S X(rod_area, 1.131e-3)      \
  S X(orifice_area, 1.0e-5) S X(orifice_count, 2) S X(discharge_coefficient, 0.65)            \
  S X(oil_density, 850) S X(bulk_modulus, 1.3e9) S X(floating_piston_mass, 0.5)               \
  S X(floating_piston_friction, 20) S X(piston_friction, 100) S X(gas_volume, 3.0e-4)         \
  S X(lower_chamber_volume, 4.5e-4) S X(upper_chamber_volume, 6.0e-4)                         \
  S X(polytropic_index, 1.35) S X(transition_pressure, 1e4)

/* `bmp1-torsion-bar` (MODEL 2.6, assumption): one stiffness for every station (N/m), dampers
 * at stations 1 and 6 (N s/m). */
#define SIM_PRESET_BMP1_TORSION_STIFFNESS 1.0e5
#define SIM_PRESET_BMP1_TORSION_DAMPING 1.5e4, 0, 0, 0, 0, 1.5e4

/* `bmp1` half vehicle (MODEL 2.3): the scalars before the stations, the station positions
 * (m, front to rear), the seat and gravity after them; contact bilateral, on
 * bmp1-torsion-bar. */
#define SIM_PRESET_BMP1_BODY(X, S)                                                             \
  X(body_mass, 6400) S X(body_pitch_inertia, 58673.3) S X(wheel_mass, 150)                    \
  S X(wheel_stiffness, 613000) S X(wheel_damping, 2000)
#define SIM_PRESET_BMP1_STATIONS 1.65, 0.99, 0.33, -0.33, -1.07, -1.81
#define SIM_PRESET_BMP1_SEAT(X, S) X(seat_position, 1.2)
#define SIM_PRESET_BMP1_GRAVITY(X, S) X(gravity, 9.81)

/* The JSON text of a list or an array (api/): "\"name\": value, ..." and "v, v, ...". */
#define SIM_PRESET_JSON_MEMBER(name, value) "\"" #name "\": " #value
#define SIM_PRESET_JSON_SEP ", "
#define SIM_PRESET_JSON(LIST) LIST(SIM_PRESET_JSON_MEMBER, SIM_PRESET_JSON_SEP)
#define SIM_PRESET_TEXT_(...) #__VA_ARGS__
#define SIM_PRESET_TEXT(...) SIM_PRESET_TEXT_(__VA_ARGS__)

#endif
