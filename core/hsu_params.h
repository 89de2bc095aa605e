/*
 * hsu_params.h - the one list of the unit's parameters (MODEL.md 1.5, 6.1, 6.2, 6.3), as
 * X-macros: each parameter's name, unit, core limits and API entry are stated here once, and
 * expanded into struct hsu_params (hsu.h), the core's range checks (hsu_params_check,
 * hsu_model.c), the calibration's name-to-offset table (hsu_calib.c), the JSON-to-core
 * conversion (api_unit_to_params, api_util.c) and the API field tables of the unit, its valves
 * and hsu-calibrate's free parameters (api_tables.c, api_rig.c).
 *
 * HSU_UNIT_PARAMS(REAL, INT, ENUM) lists the unit's fields in the order of the struct and of
 * the API's unit object (the docs and schemas list them in that order):
 *   REAL(name, unit, use, lo, lo_kind, hi, hi_kind, def, flags, min, max, desc)   a double
 *   INT(name, unit, def, flags, min, max, desc)                                   an int
 *   ENUM(name, def, flags, list, desc)                          an int, an enum of the core
 * name: the C field, the API field and the JSON Pointer token (one spelling).
 * unit: SI, "-" for a ratio (the core's messages print it as nothing).
 * use: FREE   checked by the core's table and free-able in a calibration;
 *      CHECK  checked by the core's table, not free (the validity thresholds of MODEL 6.1);
 *      THERMAL used by the thermal gas only, checked by hand in hsu_params_check (its checks
 *             depend on gas_model), not free.
 * lo, lo_kind / hi, hi_kind: the core's limits, the physical domain the equations need:
 *      GT (> lo), GE (>= lo), LT (< hi), NONE (no bound; the value must still be finite).
 * def, flags, min, max, desc: the API entry (api_internal.h, struct api_field): the default
 *      as JSON text or NULL, API_REQ/API_OPT/API_MINX/API_MAXX, the API's range (wider than the
 *      physics needs only where it bounds nonsense, api_tables.c) and the description.
 * list: the API's NULL-terminated name list of the enum (api_tables.c), index = enum value.
 *
 * HSU_VALVE_PARAMS(VALVE) lists struct hsu_valve's doubles (MODEL 6.2), likewise:
 *   VALVE(name, unit, lo_kind, def, flags, min, max, desc)     core limit: lo_kind 0 (GT, GE)
 * Every valve double is free-able as "valves/<direction>/<name>".
 */
#ifndef HSU_PARAMS_H
#define HSU_PARAMS_H

#define HSU_UNIT_PARAMS(REAL, INT, ENUM)                                                       \
  REAL(orifice_area, "m^2", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 1,          \
       "Orifice area Ao (each orifice).")                                                      \
  INT(orifice_count, "-", NULL, API_REQ, 1, 100, "Number of orifices in parallel n_o.")        \
  REAL(discharge_coefficient, "-", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 1,   \
       "Orifice discharge coefficient Cd.")                                                    \
  REAL(oil_density, "kg/m^3", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 2e4,      \
       "Oil density rho.")                                                                     \
  REAL(bulk_modulus, "Pa", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 1e12,        \
       "Oil bulk modulus beta.")                                                               \
  REAL(piston_area, "m^2", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 1,           \
       "Piston area Ap (> rod_area).")                                                         \
  REAL(rod_area, "m^2", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 1,              \
       "Piston rod area Ar.")                                                                  \
  REAL(floating_piston_area, "m^2", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 1,  \
       "Floating (separator) piston area Af.")                                                 \
  REAL(piston_mass, "kg", FREE, 0.0, GE, 0.0, NONE, NULL, API_REQ, 0, 1e4,                     \
       "Piston and rod mass mp.")                                                              \
  REAL(floating_piston_mass, "kg", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 1e4, \
       "Floating piston mass mf.")                                                             \
  REAL(piston_friction, "N s/m", FREE, 0.0, GE, 0.0, NONE, NULL, API_REQ, 0, 1e9,              \
       "Piston viscous friction Cv.")                                                          \
  REAL(floating_piston_friction, "N s/m", FREE, 0.0, GE, 0.0, NONE, NULL, API_REQ, 0, 1e9,     \
       "Floating piston viscous friction ff.")                                                 \
  REAL(gas_precharge_pressure, "Pa", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0,    \
       1e9, "Gas precharge pressure P0 at z = 0, x = 0.")                                      \
  REAL(gas_volume, "m^3", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 10,           \
       "Gas volume V0 at the precharge.")                                                      \
  REAL(polytropic_index, "-", FREE, 1.0, GE, 0.0, NONE, NULL, API_REQ, 1, 2,                   \
       "Polytropic index n of the gas (1 isothermal .. 1.67).")                                \
  REAL(upper_chamber_volume, "m^3", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 10, \
       "Upper chamber volume V2 at z = 0, x = 0.")                                             \
  REAL(lower_chamber_volume, "m^3", FREE, 0.0, GT, 0.0, NONE, NULL, API_REQ | API_MINX, 0, 10, \
       "Lower (annulus) chamber volume V1 at z = 0.")                                          \
  REAL(transition_pressure, "Pa", FREE, 0.0, GT, 0.0, NONE, "1e4", API_MINX, 0, 1e8,           \
       "Orifice-law regularisation pressure pt (MODEL 1.2: laminar below, sqrt law above).")   \
  /* alpha < 0.5: beyond half the volume as free air the oil model is meaningless */           \
  REAL(entrained_air, "-", FREE, 0.0, GE, 0.5, LT, "0", API_MAXX, 0, 0.5,                      \
       "Volume fraction alpha of free air at atmospheric pressure (MODEL 1.2b); 0 = the "      \
       "paper's constant bulk modulus.")                                                       \
  REAL(ambient_pressure, "Pa", FREE, 0.0, GE, 0.0, NONE, "0", 0, 0, 1e8,                       \
       "Ambient pressure p_amb on the rod's outer end.")                                       \
  REAL(gravity, "m/s^2", FREE, 0.0, GE, 0.0, NONE, "9.81", 0, 0, 100,                          \
       "Gravitational acceleration g.")                                                        \
  /* validity limits (MODEL 6.1): they do not change the equations, only the warnings; the   \
   * vapour pressure is a threshold only (finite; gauge or absolute like the run's pressures, \
   * below rated_pressure) */                                                                 \
  REAL(vapour_pressure, "Pa", CHECK, 0.0, NONE, 0.0, NONE, "2000", 0, -1e6, 1e8,               \
       "Validity limit (MODEL 6.1): a chamber pressure below it is reported as cavitation "    \
       "(same gauge/absolute convention as the run's pressures).")                             \
  REAL(rated_pressure, "Pa", CHECK, 0.0, GT, 0.0, NONE, "4e7", API_MINX, 0, 1e10,              \
       "Validity limit (MODEL 6.1): a chamber pressure above it is reported as "               \
       "pressure_over_rating.")                                                                \
  /* gas heat exchange (MODEL 6.3): with HSU_GAS_THERMAL the gas temperature T is a fifth     \
   * state, dT/dt = -(gamma - 1)*T*(dVg/dt)/Vg + (T_w - T)/tau, pg = P0*(V0/Vg)*(T/T0) */     \
  ENUM(gas_model, "\"polytropic\"", 0, api_gas_models,                                         \
       "Gas law (MODEL 6.3): polytropic (the paper's pg Vg^n constant) or thermal (ideal gas " \
       "with an energy equation and a thermal time constant; in unit runs and in every hsu "   \
       "vehicle station, where the gas temperature is a state of each).")                      \
  REAL(thermal_time_constant, "s", THERMAL, 0.0, GT, 0.0, NONE, NULL, API_OPT | API_MINX, 0,   \
       1e12, "Thermal gas: time constant tau of the heat exchange with the wall (required "    \
       "with gas_model thermal).")                                                             \
  /* gamma <= 1 has no adiabatic compression; above 5/3 no real gas */                        \
  REAL(heat_capacity_ratio, "-", THERMAL, 1.0, GT, 5.0 / 3.0, NONE, "1.4", API_MINX, 1,        \
       5.0 / 3.0, "Thermal gas: heat capacity ratio gamma (1.4 nitrogen).")                    \
  REAL(gas_temperature, "K", THERMAL, 0.0, GT, 0.0, NONE, "293.15", API_MINX, 0, 2000,         \
       "Thermal gas: charge and wall temperature T0 = T_w.")

#define HSU_VALVE_PARAMS(VALVE)                                                                \
  VALVE(cracking_pressure, "Pa", GE, NULL, API_REQ, 0, 1e9,                                    \
        "Pressure drop pc (in the valve's own direction) at which the valve starts to open.")  \
  VALVE(gradient, "m^2/Pa", GT, NULL, API_REQ | API_MINX, 0, 1e3,                              \
        "Opening area per Pa of drop above cracking, kv (spring rate and port geometry).")     \
  VALVE(max_area, "m^2", GT, NULL, API_REQ | API_MINX, 0, 1, "Fully open area of the valve.")  \
  VALVE(discharge_coefficient, "-", GT, "0.7", API_MINX, 0, 1,                                 \
        "The valve's discharge coefficient Cd_v.")

/* Helpers for the expansions: HSU_P_IF_FREE(use, ...) gives its tail for the FREE rows only,
 * HSU_P_IF_CHECKED(use, ...) for the FREE and CHECK rows (the core's table); HSU_P_SKIP
 * expands a row to nothing. */
#define HSU_P_IF_FREE(use, ...) HSU_P_IF_FREE_##use(__VA_ARGS__)
#define HSU_P_IF_FREE_FREE(...) __VA_ARGS__
#define HSU_P_IF_FREE_CHECK(...)
#define HSU_P_IF_FREE_THERMAL(...)
#define HSU_P_IF_CHECKED(use, ...) HSU_P_IF_CHECKED_##use(__VA_ARGS__)
#define HSU_P_IF_CHECKED_FREE(...) __VA_ARGS__
#define HSU_P_IF_CHECKED_CHECK(...) __VA_ARGS__
#define HSU_P_IF_CHECKED_THERMAL(...)
#define HSU_P_SKIP(...)

#endif
