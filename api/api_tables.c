/*
 * api_tables.c - the field tables of the parameter objects (unit, excitation, vehicle,
 * suspension, road) and the presets (MODEL.md 1.5, 2.3, 2.6). The process input tables live
 * with their processes (api_hsu.c, api_ride.c).
 *
 * Limits: every number has a finite physical range, so that huge values (1e308) are refused
 * with the limit in the message instead of overflowing the solver; the ranges are wide (they
 * bound nonsense, not design choices). Per-station fields take 1 value or one per station.
 */
#include "api_internal.h"
#include "sim_presets.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ride.h"

#define NUM(n, u, d, dv, fl, lo, hi)                                                         \
  { .name = n, .type = API_F_NUMBER, .unit = u, .desc = d, .def = dv, .flags = fl, .min = lo,  \
    .max = hi }
#define INT(n, d, dv, fl, lo, hi)                                                            \
  { .name = n, .type = API_F_INTEGER, .unit = "-", .desc = d, .def = dv, .flags = fl,         \
    .min = lo, .max = hi }
#define BOOL(n, d, dv) { .name = n, .type = API_F_BOOLEAN, .desc = d, .def = dv }
#define ENUM(n, d, dv, fl, list)                                                             \
  { .name = n, .type = API_F_ENUM, .desc = d, .def = dv, .flags = fl, .enums = list }
#define ARR(n, u, d, dv, fl, lo, hi, nmin, nmax)                                             \
  { .name = n, .type = API_F_ARRAY, .unit = u, .desc = d, .def = dv, .flags = fl, .min = lo,   \
    .max = hi, .min_items = nmin, .max_items = nmax }
#define STA(n, u, d, dv, fl, lo, hi)                                                         \
  { .name = n, .type = API_F_STATION, .unit = u, .desc = d, .def = dv, .flags = fl,           \
    .min = lo, .max = hi, .min_items = 1, .max_items = RIDE_MAX_STATIONS }
#define OBJ(n, o, d, dv, fl)                                                                 \
  { .name = n, .type = API_F_OBJECT, .desc = d, .def = dv, .flags = fl, .obj = o }
#define END { .name = NULL }

/* ---- damper valves (MODEL 6.2) */

#define VALVE(n, u, lk, dv, fl, lo, hi, d) NUM(#n, u, d, dv, fl, lo, hi),
static const struct api_field valve_fields[] = {HSU_VALVE_PARAMS(VALVE) END}; /* hsu_params.h */
#undef VALVE

static const struct api_object api_obj_valve = {
    .name = "valve",
    .desc = "A spring-loaded blow-off valve in parallel with the orifices (MODEL 6.2): open "
            "area max_area*S(gradient*(dp - cracking_pressure)/max_area), S the smooth step "
            "3u^2 - 2u^3 on [0, 1].",
    .fields = valve_fields,
};

static const struct api_field valves_fields[] = {
    OBJ("compression", &api_obj_valve,
        "The valve that opens for upper-to-lower flow (dp = p2 - p1 > 0, rod going in); "
        "absent: none.", NULL, API_OPT),
    OBJ("rebound", &api_obj_valve,
        "The valve that opens for lower-to-upper flow (dp < 0, rod coming out); absent: none.",
        NULL, API_OPT),
    END};

static const struct api_object api_obj_valves = {
    .name = "valves",
    .desc = "Damper valves, one per direction (MODEL 6.2); absent = the paper's fixed orifices.",
    .fields = valves_fields,
};

/* ---- the HSU unit (MODEL 1.5) */

static void unit_check(json_t *u, const char *ptr, struct api_ctx *ctx)
{
  double ap = json_number_value(json_object_get(u, "piston_area"));
  double ar = json_number_value(json_object_get(u, "rod_area"));
  if (!(ar < ap)) {
    char p[API_PTR_MAX];
    api_fmt(p, sizeof p, "%s/rod_area", ptr);
    api_ctx_error(ctx, p, "rod_area (%.9g m^2) must be smaller than piston_area (%.9g m^2): "
                  "the annulus Ap - Ar must be positive", ar, ap);
    return;
  }
  const char *gm = json_string_value(json_object_get(u, "gas_model"));
  if (gm && strcmp(gm, "thermal") == 0 && !json_object_get(u, "thermal_time_constant")) {
    char p[160];
    api_fmt(p, sizeof p, "%s/thermal_time_constant", ptr);
    api_ctx_error(ctx, p, "gas_model thermal needs thermal_time_constant (s)");
    return;
  }
  struct hsu_params hp;
  struct sim_err err = {0};
  if (api_unit_to_params(u, &hp, &err) < 0 || hsu_params_check(&hp, &err) < 0) {
    char p[API_PTR_MAX];
    api_fmt(p, sizeof p, "%s%s", ptr, err.field);
    api_ctx_error(ctx, p, "%s", err.text);
  }
}

/* the fields of the list in hsu_params.h, then the valves */
#define REAL(n, u, use, clo, clk, chi, chk, dv, fl, lo, hi, d) NUM(#n, u, d, dv, fl, lo, hi),
#define INTEGER(n, u, dv, fl, lo, hi, d) INT(#n, d, dv, fl, lo, hi),
#define ENUMERATED(n, dv, fl, list, d) ENUM(#n, d, dv, fl, list),
static const struct api_field unit_fields[] = {
    HSU_UNIT_PARAMS(REAL, INTEGER, ENUMERATED)
    OBJ("valves", &api_obj_valves,
        "Compression and rebound blow-off valves (MODEL 6.2); absent: the paper's unit.", NULL,
        API_OPT),
    END};
#undef REAL
#undef INTEGER
#undef ENUMERATED

const struct api_object api_obj_unit = {
    .name = "unit",
    .kind = "hsu_unit",
    .desc = "A hydro-gas suspension unit (MODEL 1.5); SI units, pressures absolute when "
            "entrained_air > 0.",
    .fields = unit_fields,
    .default_preset = "paper-test-unit",
    .check = unit_check,
};

/* ---- rod excitations (MODEL 1.6) */

static void sine_check(json_t *e, const char *ptr, struct api_ctx *ctx)
{
  json_int_t c = json_integer_value(json_object_get(e, "cycles"));
  json_int_t s = json_integer_value(json_object_get(e, "settle_cycles"));
  if (s >= c) {
    char p[API_PTR_MAX];
    api_fmt(p, sizeof p, "%s/settle_cycles", ptr);
    api_ctx_error(ctx, p, "settle_cycles (%lld) must be below cycles (%lld): at least one "
                  "cycle must be analysed", (long long)s, (long long)c);
  }
}

static void samples_check(json_t *e, const char *ptr, struct api_ctx *ctx)
{
  const json_t *t = json_object_get(e, "t"), *z = json_object_get(e, "z");
  char p[API_PTR_MAX];
  if (json_array_size(t) != json_array_size(z)) {
    api_fmt(p, sizeof p, "%s/z", ptr);
    api_ctx_error(ctx, p, "z has %zu values but t has %zu: one displacement per time",
                  json_array_size(z), json_array_size(t));
    return;
  }
  const json_t *f = json_object_get(e, "frequency");
  if (f) {
    size_t n = json_array_size(t);
    double span = json_number_value(json_array_get(t, n - 1)) -
                  json_number_value(json_array_get(t, 0));
    double cycles = floor(span * json_number_value(f) * (1 + 1e-12));
    json_int_t s = json_integer_value(json_object_get(e, "settle_cycles"));
    if (!(cycles > (double)s)) {
      api_fmt(p, sizeof p, "%s/frequency", ptr);
      api_ctx_error(ctx, p, "the record holds %.0f whole cycles at %.9g Hz, not more than "
                    "settle_cycles (%lld): nothing to analyse", cycles, json_number_value(f),
                    (long long)s);
    }
  }
}

static const struct api_field exc_sine_fields[] = {
    NUM("amplitude", "m", "Rod displacement amplitude A (z = A sin(2 pi f t)).", NULL,
        API_REQ | API_MINX, 0, 10),
    NUM("frequency", "Hz", "Frequency f.", NULL, API_REQ | API_MINX, 0, 1000),
    INT("cycles", "Cycles simulated.", "3", 0, 1, 100000),
    INT("settle_cycles", "Leading cycles not analysed (start-up transient).", "1", 0, 0, 100000),
    END};

static const struct api_field exc_samples_fields[] = {
    ARR("t", "s", "Sample times, strictly increasing.", NULL, API_REQ | API_INCR, -1e9, 1e9, 4,
        API_MAX_HSU_RECORD),
    ARR("z", "m", "Rod displacement at each time (compression +).", NULL, API_REQ, -10, 10, 4,
        API_MAX_HSU_RECORD),
    NUM("frequency", "Hz",
        "Optional: the record's frequency; then it is analysed by whole cycles as a sine, "
        "else the whole record is analysed and per-cycle metrics are null.",
        NULL, API_OPT | API_MINX, 0, 1000),
    INT("settle_cycles", "With a frequency: leading cycles not analysed.", "1", 0, 0, 100000),
    END};

static const struct api_variant exc_variants[] = {
    {"sine", "Sinusoidal rod motion (MODEL 1.6).", exc_sine_fields, sine_check},
    {"samples", "A measured rod displacement record, through a natural cubic spline.",
     exc_samples_fields, samples_check},
    {NULL, NULL, NULL, NULL}};

const struct api_object api_obj_excitation = {
    .name = "excitation",
    .kind = NULL,
    .desc = "The prescribed rod motion.",
    .variants = exc_variants,
};

/* ---- suspension (MODEL 2.2, 2.6) */

static const char *const charge_enum[] = {"auto", NULL};

static const struct api_field susp_tb_fields[] = {
    STA("stiffness", "N/m", "Torsion-bar wheel rate k_i.", NULL, API_REQ, 0, 1e10),
    STA("damping", "N s/m", "Shock-absorber damping c_i at the wheel.", "0", 0, 0, 1e8),
    END};

static const struct api_field susp_poly_fields[] = {
    ARR("coefficients", "N/m^k",
        "Force polynomial in rod coordinates, ascending a0..aN (F = sum a_k z^k), e.g. from "
        "hsu-fit.",
        NULL, API_REQ, -1e30, 1e30, 2, RIDE_MAX_POLY_DEGREE + 1),
    STA("motion_ratio", "-", "Rod travel per wheel travel r.", "1", API_MINX, 0, 100),
    STA("damping", "N s/m", "Extra viscous damping c_i at the wheel.", "0", 0, 0, 1e8),
    ARR("range", "m",
        "The rod displacements [z_min, z_max] the polynomial was fitted on (hsu-fit's range; "
        "MODEL 6.4): outside it the force follows the tangent at the nearer end and the result "
        "warns outside_fit_range. Absent: the polynomial everywhere.",
        NULL, API_OPT, -10, 10, 2, 2),
    END};

static const struct api_field susp_hsu_fields[] = {
    OBJ("unit", &api_obj_unit, "The station unit (its P0 is replaced by the automatic charge).",
        "{\"preset\": \"bmp1-station-unit\"}", 0),
    STA("motion_ratio", "-", "Rod travel per wheel travel r.", "1", API_MINX, 0, 100),
    ENUM("charge", "Gas charge: auto = load levelling, each unit carries its static load at "
         "mid-stroke (MODEL 2.2).", "\"auto\"", 0, charge_enum),
    END};

static const struct api_variant susp_variants[] = {
    {"torsion_bar", "Conventional: dF = k d + c dd/dt.", susp_tb_fields, NULL},
    {"hsu_polynomial", "A fitted unit force polynomial: dF = r (P(r d) - P(0)) + c dd/dt.",
     susp_poly_fields, NULL},
    {"hsu", "The full unit model (MODEL 1) at every station.", susp_hsu_fields, NULL},
    {NULL, NULL, NULL, NULL}};

const struct api_object api_obj_suspension = {
    .name = "suspension",
    .kind = "suspension",
    .desc = "The station suspension of a vehicle.",
    .variants = susp_variants,
};

/* ---- vehicle (MODEL 2.3) */

/* Station arrays: 1 value or one per station, for every API_F_STATION field of the
 * suspension's variant. */
static void vehicle_check(json_t *v, const char *ptr, struct api_ctx *ctx)
{
  const json_t *pos = json_object_get(v, "station_positions");
  size_t n = json_array_size(pos);
  char p[API_PTR_MAX];
  for (size_t i = 1; i < n; i++) {
    double a = json_number_value(json_array_get(pos, i - 1));
    double b = json_number_value(json_array_get(pos, i));
    if (!(b < a)) {
      api_fmt(p, sizeof p, "%s/station_positions/%zu", ptr, i);
      api_ctx_error(ctx, p, "station_positions must be strictly decreasing (station 1 leads): "
                    "%.9g m is not behind %.9g m", b, a);
      return;
    }
  }
  const json_t *s = json_object_get(v, "suspension");
  const struct api_variant *var =
      api_variant_find(&api_obj_suspension, json_string_value(json_object_get(s, "type")));
  if (!var) { /* resolution leaves none only after an error; never assumed */
    api_fmt(p, sizeof p, "%s/suspension/type", ptr);
    api_ctx_error(ctx, p, "the suspension has no known type");
    return;
  }
  int bad = 0;
  for (const struct api_field *f = var->fields; f && f->name; f++) {
    const json_t *a = json_object_get(s, f->name);
    if (f->type != API_F_STATION || !json_is_array(a))
      continue;
    size_t m = json_array_size(a);
    if (m != 1 && m != n) {
      api_fmt(p, sizeof p, "%s/suspension/%s", ptr, f->name);
      api_ctx_error(ctx, p, "has %zu values; give one value or one per station (%zu stations "
                    "in station_positions)", m, n);
      bad = 1;
    }
  }
  if (bad)
    return;
  struct ride_vehicle rv;
  struct sim_err err = {0};
  if (api_vehicle_to_core(v, &rv, &err) < 0 || ride_vehicle_check(&rv, &err) < 0) {
    api_fmt(p, sizeof p, "%s%s", ptr, err.field);
    api_ctx_error(ctx, p, "%s", err.text);
  }
}

static const char *const contact_enum[] = {"bilateral", "unilateral", NULL};

#define VEHICLE_FIELDS                                                                        \
  NUM("body_mass", "kg", "Body (hull) mass mb, half vehicle.", NULL, API_REQ | API_MINX, 0,    \
      1e6),                                                                                    \
      NUM("body_pitch_inertia", "kg m^2", "Body pitch inertia Jy, half vehicle.", NULL,        \
          API_REQ | API_MINX, 0, 1e8),                                                         \
      NUM("wheel_mass", "kg", "Road wheel mass mw (each station).", NULL, API_REQ | API_MINX,  \
          0, 1e5),                                                                             \
      NUM("wheel_stiffness", "N/m", "Track/wheel spring kw (each station).", NULL,             \
          API_REQ | API_MINX, 0, 1e10),                                                        \
      NUM("wheel_damping", "N s/m", "Track/wheel damping cw (each station).", "2000", 0, 0,    \
          1e8),                                                                                \
      ARR("station_positions", "m",                                                            \
          "Station positions l_i forward of the CG, station 1 first (strictly decreasing).",   \
          NULL, API_REQ, -50, 50, RIDE_MIN_STATIONS, RIDE_MAX_STATIONS),                       \
      NUM("seat_position", "m", "Seat (driver) position forward of the CG.", "1.2", 0, -50,    \
          50),                                                                                 \
      ENUM("contact", "Track contact: bilateral, or unilateral (track force clipped at 0).",   \
           "\"bilateral\"", 0, contact_enum),                                                  \
      NUM("gravity", "m/s^2", "Gravitational acceleration g.", "9.81", API_MINX, 0, 100),      \
      OBJ("suspension", &api_obj_suspension, "The station suspension.", NULL, API_REQ)

static const struct api_field vehicle_fields[] = {VEHICLE_FIELDS, END};

const struct api_object api_obj_vehicle = {
    .name = "vehicle",
    .kind = "vehicle",
    .desc = "The half vehicle (MODEL 2.3); per-station fields take one number or one per "
            "station.",
    .fields = vehicle_fields,
    .default_preset = "bmp1",
    .check = vehicle_check,
};

static const struct api_field compare_vehicle_fields[] = {
    {.name = "name", .type = API_F_STRING, .desc = "The vehicle's name in the results.",
     .flags = API_REQ | API_ALWAYS, .max_items = 64},
    VEHICLE_FIELDS,
    END};

const struct api_object api_obj_compare_vehicle = {
    .name = "named vehicle",
    .kind = "vehicle",
    .desc = "A vehicle with a name (ride-compare).",
    .fields = compare_vehicle_fields,
    .check = vehicle_check,
};

/* ---- roads (MODEL 2.4) */

static void road_error(const char *ptr, const char *field, struct api_ctx *ctx, const char *msg)
{
  char p[API_PTR_MAX];
  api_fmt(p, sizeof p, "%s/%s", ptr, field);
  api_ctx_error(ctx, p, "%s", msg);
}

static void sine_time_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  if (!json_is_true(json_object_get(r, "in_phase")) && !json_object_get(r, "speed"))
    road_error(ptr, "speed", ctx, "speed is required unless in_phase is true (the delay "
               "between stations is their spacing over the speed)");
}

static void bump_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  if (json_number_value(json_object_get(r, "height")) == 0)
    road_error(ptr, "height", ctx, "height must not be 0 (negative: a pothole)");
}

static void iso_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  int c = json_object_get(r, "class") != NULL, g = json_object_get(r, "gd0") != NULL;
  if (c == g)
    road_error(ptr, c ? "gd0" : "class", ctx,
               c ? "give either class or gd0, not both"
                 : "class (A-H) or gd0 is required");
  if (!(json_number_value(json_object_get(r, "n_min")) <
        json_number_value(json_object_get(r, "n_max"))))
    road_error(ptr, "n_max", ctx, "n_max must be above n_min");
}

static void profile_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  size_t nx = json_array_size(json_object_get(r, "x"));
  size_t nz = json_array_size(json_object_get(r, "z"));
  if (nx != nz) {
    char m[120];
    api_fmt(m, sizeof m, "z has %zu values but x has %zu: one height per position", nz, nx);
    road_error(ptr, "z", ctx, m);
  }
}

static const char *const class_enum[] = {"A", "B", "C", "D", "E", "F", "G", "H", NULL};

#define SPEED(dv, fl, lo)                                                                    \
  NUM("speed", "m/s", "Vehicle speed v (wheel i at x = v t + l_i - l_1).", dv, fl, lo, 1000)

static const struct api_field road_sine_fields[] = {
    NUM("amplitude", "m", "Road amplitude A (zr = A sin(2 pi x/lambda), x >= 0).", NULL,
        API_REQ | API_MINX, 0, 10),
    NUM("wavelength", "m", "Wavelength lambda.", NULL, API_REQ | API_MINX, 0, 1e4),
    SPEED(NULL, API_REQ | API_MINX, 0),
    END};

static const struct api_field road_sine_time_fields[] = {
    NUM("amplitude", "m", "Road amplitude A (zr_i = A sin(2 pi f (t - tau_i)), t >= tau_i).",
        NULL, API_REQ | API_MINX, 0, 10),
    NUM("frequency", "Hz", "Frequency f.", NULL, API_REQ | API_MINX, 0, 1000),
    SPEED(NULL, API_OPT | API_MINX, 0),
    BOOL("in_phase", "true: every station in phase (pure heave), no speed needed.", "false"),
    END};

static const struct api_field road_bump_fields[] = {
    NUM("height", "m", "Haversine bump height h (negative: pothole).", NULL, API_REQ, -10, 10),
    NUM("length", "m", "Bump length L.", NULL, API_REQ | API_MINX, 0, 1e4),
    NUM("x0", "m", "Road position where the bump starts.", "0", 0, 0, 1e6),
    SPEED(NULL, API_REQ | API_MINX, 0),
    END};

static const struct api_field road_iso_fields[] = {
    ENUM("class", "ISO 8608 road class A-H (Gd0 = 16e-6 * 4^k m^3); or give gd0.", NULL,
         API_OPT, class_enum),
    NUM("gd0", "m^3", "Displacement PSD Gd(0.1 cycles/m); instead of class.", NULL,
        API_OPT | API_MINX, 0, 1),
    SPEED(NULL, API_REQ | API_MINX, 0),
    INT("seed", "splitmix64 seed of the phases (a seed names one road everywhere).", "0", 0, 0,
        9007199254740991.0),
    INT("harmonics", "Number of harmonics N.", "200", 0, 1, RIDE_MAX_HARMONICS),
    NUM("n_min", "cycles/m", "Lowest spatial frequency.", "0.011", API_MINX, 0, 100),
    NUM("n_max", "cycles/m", "Highest spatial frequency.", "2.83", API_MINX, 0, 100),
    NUM("fade_in", "m", "Fade-in length (1 - cos(pi x/fade_in))/2.", "5", 0, 0, 1e4),
    END};

static const struct api_field road_profile_fields[] = {
    ARR("x", "m", "Road positions, strictly increasing.", NULL, API_REQ | API_INCR, -1e7, 1e7,
        2, RIDE_MAX_PROFILE_POINTS),
    ARR("z", "m", "Road height at each position (linear interpolation, 0 outside).", NULL,
        API_REQ, -10, 10, 2, RIDE_MAX_PROFILE_POINTS),
    SPEED(NULL, API_REQ | API_MINX, 0),
    END};

static const struct api_field road_flat_fields[] = {SPEED("0", 0, 0), END};

static const struct api_variant road_variants[] = {
    {"sine", "Sinusoidal road in space.", road_sine_fields, NULL},
    {"sine_time", "Sinusoidal input in time at every wheel, delayed by the spacing.",
     road_sine_time_fields, sine_time_check},
    {"bump", "A haversine bump.", road_bump_fields, bump_check},
    {"iso8608", "Random road: ISO 8608 harmonic superposition with seeded phases.",
     road_iso_fields, iso_check},
    {"profile", "A measured profile x, z.", road_profile_fields, profile_check},
    {"flat", "Level road (static checks).", road_flat_fields, NULL},
    {NULL, NULL, NULL, NULL}};

const struct api_object api_obj_road = {
    .name = "road",
    .kind = "road",
    .desc = "The road (MODEL 2.4); road height 0 for x < 0.",
    .variants = road_variants,
};

/* ride-limit's base course (MODEL 4.1): an iso8608 or a profile road that is scaled to each
 * requested RMS, so an iso8608 course needs neither class nor gd0 (both at once are still an
 * error); its speed is replaced by each run's. */
static void course_iso_check(json_t *r, const char *ptr, struct api_ctx *ctx)
{
  if (json_object_get(r, "class") && json_object_get(r, "gd0"))
    road_error(ptr, "gd0", ctx, "give either class or gd0, not both");
  if (!(json_number_value(json_object_get(r, "n_min")) <
        json_number_value(json_object_get(r, "n_max"))))
    road_error(ptr, "n_max", ctx, "n_max must be above n_min");
}

static const struct api_variant course_variants[] = {
    {"iso8608", "Random course: ISO 8608 harmonics, scaled by Gd0 to each RMS (class and gd0 "
                "optional).", road_iso_fields, course_iso_check},
    {"profile", "A measured profile x, z, scaled by a factor to each RMS.", road_profile_fields,
     profile_check},
    {NULL, NULL, NULL, NULL}};

const struct api_object api_obj_course = {
    .name = "course",
    .kind = "road",
    .desc = "ride-limit's base course (MODEL 4.1): iso8608 or profile, scaled to each RMS.",
    .variants = course_variants,
};

/* ---- presets: their numbers are core/sim_presets.h's, which the core's preset functions
 * (the tests' inputs) expand too */

const struct api_preset api_preset_table[] = {
    {"hsu_unit", "paper-test-unit", "The paper's test unit (MODEL 1.5; V1, V2 assumed).",
     "{" SIM_PRESET_JSON(SIM_PRESET_PAPER_TEST_UNIT) "}"},
    {"hsu_unit", "paper-test-unit-valved",
     "The paper's test unit with blow-off valves (MODEL 6.2, assumption): compression cracks "
     "at 0.8 MPa, rebound at 3 MPa, each fully open (1e-4 m^2, Cd 0.7) 2 MPa above cracking; "
     "its forces vary little with amplitude and frequency and compression stays below "
     "rebound, the paper's two findings.",
     "{\"preset\": \"paper-test-unit\", \"valves\": {"
     "\"compression\": {\"cracking_pressure\": 0.8e6, \"gradient\": 5e-11,"
     " \"max_area\": 1e-4, \"discharge_coefficient\": 0.7},"
     " \"rebound\": {\"cracking_pressure\": 3.0e6, \"gradient\": 5e-11,"
     " \"max_area\": 1e-4, \"discharge_coefficient\": 0.7}}}"},
    {"hsu_unit", "bmp1-station-unit",
     "Full-scale station unit for the BMP-1 (MODEL 2.3, assumption); mp, p_amb, g from "
     "paper-test-unit; P0 is replaced by the automatic charge in a vehicle.",
     "{\"preset\": \"paper-test-unit\", " SIM_PRESET_JSON(SIM_PRESET_BMP1_STATION_UNIT) "}"},
    {"suspension", "bmp1-torsion-bar",
     "BMP-1 torsion bars (MODEL 2.6, assumption): k = 1e5 N/m, dampers 1.5e4 N s/m at "
     "stations 1 and 6.",
     "{\"type\": \"torsion_bar\", \"stiffness\": " SIM_PRESET_TEXT(SIM_PRESET_BMP1_TORSION_STIFFNESS)
     ", \"damping\": [" SIM_PRESET_TEXT(SIM_PRESET_BMP1_TORSION_DAMPING) "]}"},
    {"suspension", "bmp1-station-unit",
     "Full hsu units (bmp1-station-unit) at every station, r = 1, automatic charge.",
     "{\"type\": \"hsu\", \"unit\": {\"preset\": \"bmp1-station-unit\"}, \"motion_ratio\": 1,"
     " \"charge\": \"auto\"}"},
    {"vehicle", "bmp1", "BMP-1 half vehicle (MODEL 2.3) on bmp1-torsion-bar.",
     "{" SIM_PRESET_JSON(SIM_PRESET_BMP1_BODY) ", \"station_positions\": ["
     SIM_PRESET_TEXT(SIM_PRESET_BMP1_STATIONS) "], " SIM_PRESET_JSON(SIM_PRESET_BMP1_SEAT)
     ", \"contact\": \"bilateral\", " SIM_PRESET_JSON(SIM_PRESET_BMP1_GRAVITY)
     ", \"suspension\": {\"preset\": \"bmp1-torsion-bar\"}}"},
    {"vehicle", "bmp1-torsion-bar", "The conventional BMP-1: the same as bmp1.",
     "{\"preset\": \"bmp1\"}"},
    {"vehicle", "bmp1-station-unit",
     "The hydro-gas BMP-1: bmp1 with full hsu units (bmp1-station-unit) at every station, "
     "automatic charge.",
     "{\"preset\": \"bmp1\", \"suspension\": {\"preset\": \"bmp1-station-unit\"}}"},
    {NULL, NULL, NULL, NULL}};

const struct api_preset *api_preset_find(const char *kind, const char *name)
{
  if (!kind || !name)
    return NULL;
  for (const struct api_preset *p = api_preset_table; p->kind; p++)
    if (strcmp(p->kind, kind) == 0 && strcmp(p->name, name) == 0)
      return p;
  return NULL;
}

