/*
 * api_warn.c - the validity diagnostics of MODEL.md 6.1 as result members: the five summary /
 * station members and the `warnings` array, one entry per condition met,
 *   {"code", "message", "value", "limit", "chamber" | "station", "time"}.
 * Each code has one sentence that explains it (api_warning_explain); a warning's message is
 * a sentence with its numbers followed by that explanation, so that a client (the dashboard,
 * a CSV reader) can show it without a table of its own.
 */
#include "api_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* The one-sentence explanation of each code (also in docs/parts/hsu-core.md). */
static const char *const explain[HSU_W_COUNT] = {
    /* cavitation */
    "A chamber pressure below the oil's vapour pressure: real oil would boil or release air "
    "there, so the pure-oil equations (entrained_air 0) have left physics; use entrained_air "
    "or a larger orifice or valve.",
    /* pressure_over_rating */
    "A chamber pressure above the unit's rated pressure: seals and tube would not survive it; "
    "the orifice or valve is too small for this motion.",
    /* jet_velocity */
    "The jet through the orifice or valve is faster than 0.3 of the oil's speed of sound: the "
    "incompressible orifice law no longer holds, so force and pressure are not reliable.",
    /* gas_overcompression */
    "The gas was compressed below 10 % of its charge volume: the polytropic law is far outside "
    "its range and the floating piston is near its stop.",
    /* heating */
    "The dissipated power would heat the unit's oil faster than 1 K/s without cooling: the "
    "unit could not sustain this motion thermally.",
    /* outside_fit_range */
    "The station's rod travel left the range its force polynomial was fitted on: there the "
    "force follows the polynomial's tangent, an extrapolation, not the unit.",
};

const char *api_warning_explain(int code)
{
  return (code >= 0 && code < HSU_W_COUNT) ? explain[code] : "";
}

/* The sentence with the numbers (without the explanation). */
static void warning_fact(const struct hsu_warning *w, int station, char *buf, size_t n)
{
  char where[40] = "";
  if (station > 0)
    snprintf(where, sizeof where, " at station %d", station);
  const char *ch = hsu_chamber_name(w->chamber);
  switch (w->code) {
  case HSU_W_CAVITATION:
    snprintf(buf, n, "The %s chamber's pressure%s fell to %.4g MPa at t = %.6g s, below the "
             "vapour pressure %.4g kPa.", ch ? ch : "?", where, w->value / 1e6, w->time,
             w->limit / 1e3);
    break;
  case HSU_W_PRESSURE_OVER_RATING:
    snprintf(buf, n, "The %s chamber's pressure%s reached %.4g MPa at t = %.6g s, above the "
             "rated pressure %.4g MPa.", ch ? ch : "?", where, w->value / 1e6, w->time,
             w->limit / 1e6);
    break;
  case HSU_W_JET_VELOCITY:
    snprintf(buf, n, "The orifice jet%s reached %.4g m/s at t = %.6g s, above %.4g m/s (0.3 of "
             "the oil's speed of sound).", where, w->value, w->time, w->limit);
    break;
  case HSU_W_GAS_OVERCOMPRESSION:
    snprintf(buf, n, "The gas volume%s fell to %.3g %% of its charge volume at t = %.6g s "
             "(limit %.3g %%).", where, 100.0 * w->value, w->time, 100.0 * w->limit);
    break;
  case HSU_W_OUTSIDE_FIT_RANGE:
    snprintf(buf, n, "The rod displacement%s was outside the fit range %.3g %% of the time "
             "(first at t = %.6g s).", where, 100.0 * w->value, w->time);
    break;
  default:
    snprintf(buf, n, "The mean dissipated power%s would heat the oil at %.4g K/s (limit %.3g "
             "K/s).", where, w->value, w->limit);
    break;
  }
}

int api_warnings_append(json_t *arr, const struct hsu_warning *w, int n, int station)
{
  for (int i = 0; i < n; i++) {
    char fact[220], msg[600];
    warning_fact(&w[i], station, fact, sizeof fact);
    snprintf(msg, sizeof msg, "%s %s", fact, explain[w[i].code]);
    json_t *o = json_object();
    int bad = !o;
    if (bad)
      return -1;
    api_set(o, "code", json_string(hsu_warning_name(w[i].code)), &bad);
    api_set(o, "message", json_string(msg), &bad);
    api_set(o, "value", api_real(w[i].value), &bad);
    api_set(o, "limit", api_real(w[i].limit), &bad);
    if (station > 0)
      api_set(o, "station", json_integer(station), &bad);
    const char *ch = hsu_chamber_name(w[i].chamber);
    api_set(o, "chamber", ch ? json_string(ch) : json_null(), &bad);
    api_set(o, "time", api_real(w[i].time), &bad); /* heating: a mean, null */
    if (bad || json_array_append_new(arr, o) < 0) {
      if (!bad)
        return -1;
      json_decref(o);
      return -1;
    }
  }
  return 0;
}

int api_diag_members(json_t *o, const struct hsu_diag *d)
{
  int bad = 0;
  int ok = d->samples > 0;
  api_set(o, "max_pressure", ok ? api_real(d->max_pressure) : json_null(), &bad);
  api_set(o, "min_pressure", ok ? api_real(d->min_pressure) : json_null(), &bad);
  api_set(o, "max_jet_velocity", ok ? api_real(d->max_jet_velocity) : json_null(), &bad);
  api_set(o, "min_gas_volume_fraction", ok ? api_real(d->min_gas_volume_fraction) : json_null(),
          &bad);
  api_set(o, "mean_dissipated_power", ok ? api_real(d->mean_dissipated_power) : json_null(),
          &bad);
  return bad ? -1 : 0;
}

void api_warning_codes_csv(struct api_buf *b, const json_t *warnings)
{
  int first = 1;
  for (int code = 0; code < HSU_W_COUNT; code++) {
    size_t i;
    const json_t *w;
    json_array_foreach(warnings, i, w)
    {
      const char *c = json_string_value(json_object_get(w, "code"));
      if (c && strcmp(c, hsu_warning_name(code)) == 0) {
        api_buf_printf(b, "%s%s", first ? "" : ";", c);
        first = 0;
        break;
      }
    }
  }
}

void api_csv_case_end(struct api_buf *b, const json_t *c)
{
  api_buf_printf(b, ",");
  api_warning_codes_csv(b, json_object_get(c, "warnings"));
  api_buf_printf(b, ",");
  const json_t *e = json_object_get(c, "error");
  if (e)
    api_csv_value(b, json_object_get(e, "error"));
  api_buf_printf(b, "\n");
}

int api_csv_summary(const json_t *result, const char *const *names, struct api_buf *b)
{
  const json_t *sum = json_object_get(result, "summary");
  if (!sum)
    return -1;
  api_csv_names(b, names, 0);
  api_buf_printf(b, ",warnings\n");
  api_csv_members(b, sum, names, 0);
  api_buf_printf(b, ",");
  api_warning_codes_csv(b, json_object_get(result, "warnings"));
  api_buf_printf(b, "\n");
  return 0;
}

int api_cases_csv(const json_t *result, const char *key, void (*header)(struct api_buf *b),
                  void (*row)(struct api_buf *b, const json_t *c), struct api_buf *b)
{
  const json_t *cases = json_object_get(result, key);
  if (!json_is_array(cases))
    return -1;
  header(b);
  api_buf_printf(b, ",warnings,error\n");
  size_t i;
  const json_t *c;
  json_array_foreach(cases, i, c)
  {
    row(b, c);
    api_csv_case_end(b, c);
  }
  return 0;
}
