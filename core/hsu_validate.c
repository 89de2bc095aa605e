/*
 * hsu_validate.c - rig records against the unit model: record checks, whole cycles, and the
 * validation metrics of hsu_calib.h.
 *
 * For a record (t_i, z_i, Fx_i) the model is run with the samples excitation (MODEL 1.6,
 * without a frequency: the model force Fm_i comes out at the record's own times). With
 * e_i = Fm_i - Fx_i over the analysed samples:
 *   rms_error = sqrt(sum e^2 / N),  nrmse = rms_error / (max Fx - min Fx),
 *   r2 = 1 - sum e^2 / sum (Fx - mean Fx)^2,
 *   peak errors: max F over dz/dt > 0 and min F over dz/dt < 0, model minus measured,
 *   energy per cycle E = sum_{i=s}^{e-1} (F_i + F_{i+1})/2 * (z_{i+1} - z_i) (positive when
 *   dissipated: z positive in compression, F positive resisting it).
 * Pooled metrics (a record's analysed cycles, or all records) use the pooled samples for the
 * sample-wise metrics and the mean over the pooled cycles for the energy. The sample mean and
 * sum of squares of Fx are accumulated by Welford's update and merged by Chan's formula, so
 * that r2 does not suffer from cancellation at large force offsets.
 */
#include "hsu_calib.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- helpers */

static int cmp_double(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* The samples a check found at fault: the first one, how many, and a text listing at most
 * HSU_RECORD_MAX_LIST of them ("3, 7, 12"). */
struct sample_list {
  char text[96];
  size_t count, first;
};

static void list_add(struct sample_list *l, size_t i)
{
  if (!l->count)
    l->first = i;
  if (l->count < HSU_RECORD_MAX_LIST) {
    size_t len = strlen(l->text);
    snprintf(l->text + len, sizeof l->text - len, "%s%zu", l->count ? ", " : "", i);
  }
  l->count++;
}

/* The error for the samples of l, at /name/first: "WHAT sample(s) LIST (N in all)AFTER". */
static int samples_error(struct sim_err *err, const char *name, const struct sample_list *l,
                         const char *what, const char *after)
{
  char field[32];
  snprintf(field, sizeof field, "/%s/%zu", name, l->first);
  return sim_err_set(err, SIM_E_INVALID, field, "%s sample%s %s%s (%zu in all)%s", what,
                     l->count > 1 ? "s" : "", l->text,
                     l->count > HSU_RECORD_MAX_LIST ? ", ..." : "", l->count, after);
}

static int check_finite(const double *v, size_t n, const char *name, struct sim_err *err)
{
  struct sample_list l = {"", 0, 0};
  for (size_t i = 0; i < n; i++)
    if (!isfinite(v[i]))
      list_add(&l, i);
  if (!l.count)
    return 0;
  if (l.count == n) {
    char field[32];
    snprintf(field, sizeof field, "/%s/%zu", name, l.first);
    return sim_err_set(err, SIM_E_INVALID, field,
                       "%s has no finite value: all %zu samples are NaN or infinite", name, n);
  }
  char what[64];
  snprintf(what, sizeof what, "%s is not a finite number at", name);
  return samples_error(err, name, &l, what, "");
}

/* ---- cycles */

void hsu_cycles_free(struct hsu_cycles *c)
{
  if (!c)
    return;
  free(c->start);
  free(c->t_start);
  memset(c, 0, sizeof *c);
}

/* Doubles the capacity *cap of the boundary arrays *start and *tb: 0, or -1 (out of memory;
 * the arrays stay valid, for the caller to free). */
static int grow(size_t **start, double **tb, size_t *cap)
{
  size_t *s2 = realloc(*start, 2 * *cap * sizeof *s2);
  if (!s2)
    return -1;
  *start = s2;
  double *t2 = realloc(*tb, 2 * *cap * sizeof *t2);
  if (!t2)
    return -1;
  *tb = t2;
  *cap *= 2;
  return 0;
}

/* Boundaries of whole cycles; does not check the per-cycle sample counts. */
static int find_cycles(const struct hsu_record *r, struct hsu_cycles *out, struct sim_err *err)
{
  memset(out, 0, sizeof *out);
  size_t n = r->n, cap = 16, nb = 0;
  size_t *start = malloc(cap * sizeof *start);
  double *tb = malloc(cap * sizeof *tb);
  if (!start || !tb)
    goto nomem;
  if (r->frequency > 0) {
    double period = 1.0 / r->frequency, t0 = r->t[0];
    double span = (r->t[n - 1] - t0) * r->frequency;
    size_t k_max = (size_t)floor(span + 1e-6);
    size_t i = 0;
    for (size_t k = 0; k <= k_max; k++) {
      double b = t0 + (double)k * period;
      while (i < n && r->t[i] < b - 1e-9 * period)
        i++;
      if (nb == cap && grow(&start, &tb, &cap) < 0)
        goto nomem;
      start[nb] = i < n ? i : n - 1;
      tb[nb] = b;
      nb++;
    }
  } else {
    double zmin = r->z[0], zmax = r->z[0];
    for (size_t i = 1; i < n; i++) {
      if (r->z[i] < zmin)
        zmin = r->z[i];
      if (r->z[i] > zmax)
        zmax = r->z[i];
    }
    double zc = 0.5 * (zmin + zmax), h = 0.05 * (zmax - zmin), tol = 1e-9 * (zmax - zmin);
    int armed = 0;
    /* a record that starts on the mid-range going up starts a cycle at t[0] */
    if (fabs(r->z[0] - zc) <= tol && r->z[1] > r->z[0]) {
      start[nb] = 0;
      tb[nb] = r->t[0];
      nb++;
    }
    for (size_t j = 0; j + 1 < n; j++) {
      if (r->z[j] < zc - h)
        armed = 1;
      /* z[j+1] within tol below zc counts: a record of whole periods ends on the mid-range
       * up to rounding */
      if (armed && r->z[j] < zc - tol && r->z[j + 1] >= zc - tol) {
        if (nb == cap && grow(&start, &tb, &cap) < 0)
          goto nomem;
        double a = (zc - r->z[j]) / (r->z[j + 1] - r->z[j]);
        if (a > 1)
          a = 1;
        start[nb] = j + 1;
        tb[nb] = r->t[j] + a * (r->t[j + 1] - r->t[j]);
        nb++;
        armed = 0;
      }
    }
  }
  out->n = nb > 0 ? nb - 1 : 0;
  out->start = start;
  out->t_start = tb;
  return 0;
nomem:
  free(start);
  free(tb);
  return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory finding the cycles of a record");
}

int hsu_record_cycles(const struct hsu_record *r, struct hsu_cycles *out, struct sim_err *err)
{
  if (!out)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_record_cycles: no output");
  if (hsu_record_check(r, err))
    return -1;
  return find_cycles(r, out, err);
}

/* ---- the record check */

int hsu_record_check(const struct hsu_record *r, struct sim_err *err)
{
  if (!r || !r->t || !r->z || !r->force)
    return sim_err_set(err, SIM_E_INVALID, "", "a record needs t, z and force");
  size_t n = r->n;
  if (n < HSU_RECORD_MIN_SAMPLES)
    return sim_err_set(err, SIM_E_INVALID, "/t",
                       "record too short: %zu samples, at least %d are needed", n,
                       HSU_RECORD_MIN_SAMPLES);
  if (check_finite(r->t, n, "t", err) || check_finite(r->z, n, "z", err) ||
      check_finite(r->force, n, "force", err))
    return -1;
  if (!isfinite(r->frequency) || r->frequency < 0)
    return sim_err_set(err, SIM_E_INVALID, "/frequency",
                       "frequency must be a finite number >= 0 (0: cycles from the z crossings)");
  if (r->settle_cycles < 0)
    return sim_err_set(err, SIM_E_INVALID, "/settle_cycles", "settle_cycles must be >= 0");

  /* strictly increasing time */
  {
    struct sample_list l = {"", 0, 0};
    for (size_t i = 1; i < n; i++)
      if (!(r->t[i] > r->t[i - 1]))
        list_add(&l, i);
    if (l.count)
      return samples_error(err, "t", &l, "time is not strictly increasing at",
                           ": sort the record and remove repeated times");
  }

  /* gaps: a step over HSU_RECORD_GAP_RATIO times the median step */
  {
    double *dt = malloc((n - 1) * sizeof *dt);
    if (!dt)
      return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory checking a record");
    for (size_t i = 1; i < n; i++)
      dt[i - 1] = r->t[i] - r->t[i - 1];
    qsort(dt, n - 1, sizeof *dt, cmp_double);
    double med = dt[(n - 1) / 2];
    free(dt);
    struct sample_list l = {"", 0, 0};
    double worst = 0;
    for (size_t i = 1; i < n; i++) {
      double d = r->t[i] - r->t[i - 1];
      if (d > HSU_RECORD_GAP_RATIO * med) {
        if (d > worst)
          worst = d;
        list_add(&l, i);
      }
    }
    if (l.count) {
      char after[128];
      snprintf(after, sizeof after, ": step up to %.6g s, over %g times the median step %.6g s",
               worst, HSU_RECORD_GAP_RATIO, med);
      return samples_error(err, "t", &l, "gap in the record before", after);
    }
  }

  /* z and force must vary */
  double zmin = r->z[0], zmax = r->z[0], flo = r->force[0], fhi = r->force[0];
  for (size_t i = 1; i < n; i++) {
    zmin = fmin(zmin, r->z[i]);
    zmax = fmax(zmax, r->z[i]);
    flo = fmin(flo, r->force[i]);
    fhi = fmax(fhi, r->force[i]);
  }
  if (!(zmax > zmin))
    return sim_err_set(err, SIM_E_INVALID, "/z",
                       "z is constant (%.6g m): the record has no rod motion to drive the model",
                       zmin);
  if (!(fhi > flo))
    return sim_err_set(err, SIM_E_INVALID, "/force",
                       "force is constant (%.6g N): nothing to compare the model with", flo);

  /* whole cycles */
  struct hsu_cycles c;
  if (find_cycles(r, &c, err))
    return -1;
  int rc = 0;
  if (c.n < HSU_RECORD_MIN_CYCLES) {
    if (r->frequency > 0)
      rc = sim_err_set(err, SIM_E_INVALID, "/t",
                       "the record spans %zu whole cycle%s of 1/frequency (%.6g s to %.6g s at "
                       "%g Hz); at least %d are needed",
                       c.n, c.n == 1 ? "" : "s", r->t[0], r->t[n - 1], r->frequency,
                       HSU_RECORD_MIN_CYCLES);
    else
      rc = sim_err_set(err, SIM_E_INVALID, "/z",
                       "the record holds %zu whole cycle%s of z (between upward crossings of its "
                       "mid-range %.6g m); at least %d are needed",
                       c.n, c.n == 1 ? "" : "s", 0.5 * (zmin + zmax), HSU_RECORD_MIN_CYCLES);
    goto done;
  }
  for (size_t k = 0; k < c.n; k++) {
    size_t m = c.start[k + 1] - c.start[k];
    if (m < HSU_RECORD_MIN_CYCLE_SAMPLES) {
      char field[32];
      snprintf(field, sizeof field, "/t/%zu", c.start[k]);
      rc = sim_err_set(err, SIM_E_INVALID, field,
                       "cycle %zu (from %.6g s) has %zu samples; at least %d per cycle are needed",
                       k, c.t_start[k], m, HSU_RECORD_MIN_CYCLE_SAMPLES);
      goto done;
    }
  }
  if ((size_t)r->settle_cycles >= c.n)
    rc = sim_err_set(err, SIM_E_INVALID, "/settle_cycles",
                     "settle_cycles = %d leaves none of the %zu whole cycles to analyse",
                     r->settle_cycles, c.n);
done:
  hsu_cycles_free(&c);
  return rc;
}

int hsu_record_window(const struct hsu_record *r, size_t *first, size_t *end,
                      struct sim_err *err)
{
  struct hsu_cycles c;
  if (hsu_record_cycles(r, &c, err))
    return -1;
  *first = c.start[r->settle_cycles];
  *end = c.start[c.n];
  hsu_cycles_free(&c);
  return 0;
}

/* ---- the model on a record */

int hsu_record_model(const struct hsu_params *p, const struct hsu_record *r,
                     const struct sim_control *ctl, double *force_model, double *velocity,
                     struct sim_solver_stats *st, struct sim_err *err)
{
  struct hsu_excitation e;
  memset(&e, 0, sizeof e);
  e.type = HSU_EXC_SAMPLES;
  e.t = r->t;
  e.z = r->z;
  e.n = r->n;
  struct hsu_result res;
  memset(&res, 0, sizeof res);
  if (hsu_run(p, &e, 200, ctl, &res, err))
    return -1;
  if (res.series.n != r->n || !res.series.force || !res.series.velocity) {
    hsu_result_free(&res);
    return sim_err_set(err, SIM_E_INTERNAL, NULL,
                       "the samples run gave %zu output samples for a record of %zu",
                       res.series.n, r->n);
  }
  memcpy(force_model, res.series.force, r->n * sizeof *force_model);
  if (velocity)
    memcpy(velocity, res.series.velocity, r->n * sizeof *velocity);
  if (st)
    *st = res.solver;
  hsu_result_free(&res);
  return 0;
}

/* ---- metrics accumulation */

struct acc {
  size_t n;
  double mean, m2;        /* Welford: mean of Fx, sum of squared deviations */
  double sse, se, maxabs; /* sum e^2, sum e, max |e| */
  double fmin, fmax;
  int hc, hr;
  double cx, cm, rx, rm;  /* branch extremes, measured / model */
  int ncyc;
  double ex, em;          /* summed cycle energies, measured / model */
  double t0, t1;
  int has_t;
};

static void acc_init(struct acc *a)
{
  memset(a, 0, sizeof *a);
}

static void acc_sample(struct acc *a, double t, double v, double vthr, double fx, double fm)
{
  a->n++;
  double d = fx - a->mean;
  a->mean += d / (double)a->n;
  a->m2 += d * (fx - a->mean);
  double e = fm - fx;
  a->sse += e * e;
  a->se += e;
  if (fabs(e) > a->maxabs)
    a->maxabs = fabs(e);
  if (a->n == 1 || fx < a->fmin)
    a->fmin = fx;
  if (a->n == 1 || fx > a->fmax)
    a->fmax = fx;
  if (v > vthr) {
    if (!a->hc || fx > a->cx)
      a->cx = fx;
    if (!a->hc || fm > a->cm)
      a->cm = fm;
    a->hc = 1;
  } else if (v < -vthr) {
    if (!a->hr || fx < a->rx)
      a->rx = fx;
    if (!a->hr || fm < a->rm)
      a->rm = fm;
    a->hr = 1;
  }
  if (!a->has_t) {
    a->t0 = t;
    a->has_t = 1;
  }
  a->t1 = t;
}

static void acc_merge(struct acc *a, const struct acc *b)
{
  if (!b->n)
    return;
  if (!a->n) {
    *a = *b;
    return;
  }
  double na = (double)a->n, nb = (double)b->n, nt = na + nb, d = b->mean - a->mean;
  a->m2 += b->m2 + d * d * na * nb / nt;
  a->mean += d * nb / nt;
  a->n += b->n;
  a->sse += b->sse;
  a->se += b->se;
  a->maxabs = fmax(a->maxabs, b->maxabs);
  a->fmin = fmin(a->fmin, b->fmin);
  a->fmax = fmax(a->fmax, b->fmax);
  if (b->hc) {
    a->cx = a->hc ? fmax(a->cx, b->cx) : b->cx;
    a->cm = a->hc ? fmax(a->cm, b->cm) : b->cm;
    a->hc = 1;
  }
  if (b->hr) {
    a->rx = a->hr ? fmin(a->rx, b->rx) : b->rx;
    a->rm = a->hr ? fmin(a->rm, b->rm) : b->rm;
    a->hr = 1;
  }
  a->ncyc += b->ncyc;
  a->ex += b->ex;
  a->em += b->em;
  if (!a->has_t) {
    a->t0 = b->t0;
    a->has_t = b->has_t;
  }
  if (b->has_t && !(a->t1 > b->t1))
    a->t1 = b->t1;
}

static void acc_finish(const struct acc *a, struct hsu_metrics *m)
{
  memset(m, 0, sizeof *m);
  m->samples = a->n;
  m->cycles = a->ncyc;
  m->t_start = a->t0;
  m->t_end = a->t1;
  double n = a->n ? (double)a->n : NAN;
  m->rms_error = sqrt(a->sse / n);
  m->mean_error = a->se / n;
  m->max_abs_error = a->maxabs;
  m->force_range = a->fmax - a->fmin;
  m->nrmse = m->force_range > 0 ? m->rms_error / m->force_range : NAN;
  m->r2 = a->m2 > 0 ? 1.0 - a->sse / a->m2 : NAN;
  m->has_compression = a->hc;
  m->compression_force_max_measured = a->hc ? a->cx : NAN;
  m->compression_force_max_model = a->hc ? a->cm : NAN;
  m->compression_force_max_error = a->hc ? a->cm - a->cx : NAN;
  m->has_rebound = a->hr;
  m->rebound_force_min_measured = a->hr ? a->rx : NAN;
  m->rebound_force_min_model = a->hr ? a->rm : NAN;
  m->rebound_force_min_error = a->hr ? a->rm - a->rx : NAN;
  if (a->ncyc > 0) {
    m->dissipated_energy_measured = a->ex / a->ncyc;
    m->dissipated_energy_model = a->em / a->ncyc;
    m->dissipated_energy_error = m->dissipated_energy_model - m->dissipated_energy_measured;
    m->has_energy_relative = m->dissipated_energy_measured != 0;
    m->dissipated_energy_relative_error =
        m->has_energy_relative ? m->dissipated_energy_error / fabs(m->dissipated_energy_measured)
                               : NAN;
  } else {
    m->dissipated_energy_measured = m->dissipated_energy_model = NAN;
    m->dissipated_energy_error = m->dissipated_energy_relative_error = NAN;
  }
}

/* Accumulates cycle [s, e) of a record (samples and the loop energy through sample e). */
static void acc_cycle(struct acc *a, const struct hsu_record *r, const double *v, double vthr,
                      const double *fm, size_t s, size_t e)
{
  double ex = 0, em = 0;
  for (size_t i = s; i < e; i++) {
    acc_sample(a, r->t[i], v[i], vthr, r->force[i], fm[i]);
    if (i + 1 < r->n) {
      double dz = r->z[i + 1] - r->z[i];
      ex += 0.5 * (r->force[i] + r->force[i + 1]) * dz;
      em += 0.5 * (fm[i] + fm[i + 1]) * dz;
    }
  }
  a->ncyc++;
  a->ex += ex;
  a->em += em;
}

/* ---- validation */

void hsu_validation_free(struct hsu_validation *v)
{
  if (!v)
    return;
  for (size_t k = 0; k < v->nrec && v->rec; k++) {
    struct hsu_record_fit *f = &v->rec[k];
    free(f->force_model);
    free(f->velocity);
    free(f->analysed);
    free(f->cycle_metrics);
    hsu_cycles_free(&f->cycles);
  }
  free(v->rec);
  memset(v, 0, sizeof *v);
}

/* Progress of record k of n mapped onto the caller's 0..1. */
struct sub_progress {
  const struct sim_control *ctl;
  double lo, span;
};

static void sub_progress_cb(void *ud, double fraction)
{
  const struct sub_progress *sp = ud;
  sp->ctl->progress(sp->ctl->progress_ud, sp->lo + sp->span * fraction);
}

static void record_prefix(struct sim_err *err, size_t k)
{
  char pre[32];
  snprintf(pre, sizeof pre, "/%zu", k);
  sim_err_prefix(err, pre);
}

void hsu_record_err(struct sim_err *err, size_t k, size_t nrec)
{
  if (!err)
    return;
  if (err->field[0]) {
    record_prefix(err, k);
  } else if (nrec > 1 && err->code != SIM_E_CANCELLED && err->code != SIM_E_TIMEOUT &&
             err->code != SIM_E_NOMEM) {
    char tmp[sizeof err->text];
    snprintf(tmp, sizeof tmp, "record %zu: %.170s", k, err->text);
    memcpy(err->text, tmp, sizeof tmp);
  }
}

int hsu_validate(const struct hsu_params *p, const struct hsu_record *recs, size_t nrec,
                 const struct sim_control *ctl, struct hsu_validation *out, struct sim_err *err)
{
  if (!out)
    return sim_err_set(err, SIM_E_INTERNAL, NULL, "hsu_validate: no output");
  memset(out, 0, sizeof *out);
  if (!p || !recs || nrec == 0)
    return sim_err_set(err, SIM_E_INVALID, "", "at least one record is needed");
  if (hsu_params_check(p, err))
    return -1;
  for (size_t k = 0; k < nrec; k++)
    if (hsu_record_check(&recs[k], err)) {
      record_prefix(err, k);
      return -1;
    }
  out->rec = calloc(nrec, sizeof *out->rec);
  if (!out->rec)
    return sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the validation");
  out->nrec = nrec;
  struct acc all;
  acc_init(&all);
  size_t k;
  for (k = 0; k < nrec; k++) {
    const struct hsu_record *r = &recs[k];
    struct hsu_record_fit *f = &out->rec[k];
    f->n = r->n;
    f->force_model = malloc(r->n * sizeof *f->force_model);
    f->velocity = malloc(r->n * sizeof *f->velocity);
    if (!f->force_model || !f->velocity) {
      sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the validation");
      goto fail;
    }
    if (find_cycles(r, &f->cycles, err))
      goto fail;
    f->analysed = calloc(f->cycles.n, sizeof *f->analysed);
    f->cycle_metrics = calloc(f->cycles.n, sizeof *f->cycle_metrics);
    if (!f->analysed || !f->cycle_metrics) {
      sim_err_set(err, SIM_E_NOMEM, NULL, "out of memory for the validation");
      goto fail;
    }
    struct sim_control sub;
    struct sub_progress sp;
    const struct sim_control *use = ctl;
    if (ctl && ctl->progress) {
      sub = *ctl;
      sp.ctl = ctl;
      sp.lo = (double)k / (double)nrec;
      sp.span = 1.0 / (double)nrec;
      sub.progress = sub_progress_cb;
      sub.progress_ud = &sp;
      use = &sub;
    }
    if (hsu_record_model(p, r, use, f->force_model, f->velocity, &f->solver, err))
      goto fail;
    double vmax = 0;
    for (size_t i = 0; i < r->n; i++)
      vmax = fmax(vmax, fabs(f->velocity[i]));
    double vthr = 1e-12 * vmax;
    struct acc rec_acc;
    acc_init(&rec_acc);
    for (size_t c = 0; c < f->cycles.n; c++) {
      struct acc ca;
      acc_init(&ca);
      acc_cycle(&ca, r, f->velocity, vthr, f->force_model, f->cycles.start[c],
                f->cycles.start[c + 1]);
      acc_finish(&ca, &f->cycle_metrics[c]);
      f->cycle_metrics[c].t_start = f->cycles.t_start[c];
      f->cycle_metrics[c].t_end = f->cycles.t_start[c + 1];
      f->analysed[c] = c >= (size_t)r->settle_cycles;
      if (f->analysed[c])
        acc_merge(&rec_acc, &ca);
    }
    f->first = f->cycles.start[r->settle_cycles];
    f->end = f->cycles.start[f->cycles.n];
    acc_finish(&rec_acc, &f->metrics);
    f->metrics.t_start = f->cycles.t_start[r->settle_cycles];
    f->metrics.t_end = f->cycles.t_start[f->cycles.n];
    acc_merge(&all, &rec_acc);
  }
  acc_finish(&all, &out->overall);
  out->overall.t_start = out->rec[0].metrics.t_start;
  out->overall.t_end = out->rec[0].metrics.t_end;
  return 0;
fail:
  hsu_record_err(err, k, nrec);
  hsu_validation_free(out);
  return -1;
}
