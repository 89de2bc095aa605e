/*
 * ride_modes.c - natural modes of the half vehicle (MODEL 2.7, 3).
 *
 * Mechanical matrices, DOF order q = [zb, th, zw_1..zw_n], with e_i the gradient of the
 * deflection d_i = e_i . q (e_i = -1 at zb, -l_i at th, +1 at zw_i):
 *   M = diag(mb, Jy, mw, .., mw)
 *   K = sum_i k_i e_i e_i^T + kw (wheel diagonal),  C = sum_i c_i e_i e_i^T + cw (wheel diagonal)
 *   k_i: torsion_bar k_i; hsu_polynomial r^2 P'(0); hsu the quasi-static r^2 Ar dp/dz,
 *        dp/dz = kg Ar/(Af + kg (V1 + V2)/beta), kg = n P0_i Af/V0
 *   c_i: torsion_bar, hsu_polynomial c_i; hsu r^2 Cv
 * Undamped: K v = w^2 M v (LAPACKE_dsygv). Damped: eigenvalues and right eigenvectors of the
 * Jacobian of the full RHS at the static state (LAPACKE_dgeev; for hsu stations it includes
 * the unit states, so the orifice's linearised damping appears), each undamped mode paired
 * with the eigenvector whose displacement part has the largest modal assurance criterion
 *   MAC = |phi^T psi|^2 / ((phi^T phi)(psi^H psi))
 * (greedy, one to one). Shapes are scaled so their largest-magnitude entry is +1.
 */
#include <complex.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ride_impl.h"

void ride_model_matrices(const struct ride_model *m, double *M, double *K, double *C)
{
  const int nd = m->ndof;
  memset(M, 0, sizeof(double) * (size_t)(nd * nd));
  memset(K, 0, sizeof(double) * (size_t)(nd * nd));
  memset(C, 0, sizeof(double) * (size_t)(nd * nd));
  M[0] = m->mb;
  M[nd + 1] = m->jy;
  for (int i = 0; i < m->n; i++) {
    int w = 2 + i;
    M[w * nd + w] = m->mw;
    K[w * nd + w] += m->kw;
    C[w * nd + w] += m->cw;
    double ks, cs;
    const double r = m->r[i];
    switch (m->type) {
    case RIDE_SUSP_TORSION_BAR:
      ks = m->k[i];
      cs = m->c[i];
      break;
    case RIDE_SUSP_HSU_POLYNOMIAL:
      ks = r * r * m->poly[1];
      cs = m->c[i];
      break;
    default: {
      const struct hsu_params *p = &m->unit[i];
      double kg = p->polytropic_index * m->P0[i] * p->floating_piston_area / p->gas_volume;
      double dpdz = kg * p->rod_area /
                    (p->floating_piston_area +
                     kg * (p->lower_chamber_volume + p->upper_chamber_volume) / p->bulk_modulus);
      ks = r * r * p->rod_area * dpdz;
      cs = r * r * p->piston_friction;
    } break;
    }
    int idx[3] = {0, 1, w};
    double e[3] = {-1.0, -m->l[i], 1.0};
    for (int a = 0; a < 3; a++)
      for (int b = 0; b < 3; b++) {
        K[idx[a] * nd + idx[b]] += ks * e[a] * e[b];
        C[idx[a] * nd + idx[b]] += cs * e[a] * e[b];
      }
  }
}

/* MAC of the mechanical state vectors: chi = [phi; i phi] (the undamped mode, velocities
 * divided by w) against psi = the eigenvector's positions and velocities/w (2 nd entries).
 * An eigenvector of eigenvalue lambda has velocities lambda*positions, so a mode of another
 * frequency with a similar displacement pattern (the units' 800 Hz floating-piston modes move
 * the wheels like the 10 Hz wheel hop) scores |1 + |lambda|/w|^2 / (2 (1 + |lambda/w|^2)),
 * about 1/2, while lambda = i w scores 1. */
static double mac(const double *phi, double w, const double complex *psi, int nd)
{
  double complex dot = 0.0;
  double pp = 0.0, ss = 0.0;
  for (int j = 0; j < 2 * nd; j++) {
    double complex chi = j < nd ? phi[j] : I * phi[j - nd];
    double complex ps = j < nd ? psi[j] : psi[j] / w;
    dot += conj(chi) * ps;
    pp += creal(chi * conj(chi));
    ss += creal(ps * conj(ps));
  }
  if (pp <= 0.0 || ss <= 0.0)
    return 0.0;
  return creal(dot * conj(dot)) / (pp * ss);
}

int ride_modes(const struct ride_vehicle *v, struct ride_modes *out, struct hsu_err *err)
{
  int ret = -1;
  double *A = NULL, *wr = NULL, *wi = NULL, *vr = NULL, *y0 = NULL;
  double complex *cand = NULL;
  double complex *lam = NULL;
  memset(out, 0, sizeof *out);
  struct ride_model m;
  if (ride_model_init(&m, v, NULL, err)) {
    hsu_err_prefix(err, "/vehicle");
    return -1;
  }
  const int nd = m.ndof, neq = m.neq;
  out->n_dof = nd;
  ride_model_matrices(&m, out->M, out->K, out->C);

  /* undamped: K v = w^2 M v */
  double Kc[RIDE_MAX_DOF * RIDE_MAX_DOF], Mc[RIDE_MAX_DOF * RIDE_MAX_DOF], w2[RIDE_MAX_DOF];
  memcpy(Kc, out->K, sizeof(double) * (size_t)(nd * nd));
  memcpy(Mc, out->M, sizeof(double) * (size_t)(nd * nd));
  lapack_int info = LAPACKE_dsygv(LAPACK_ROW_MAJOR, 1, 'V', 'U', nd, Kc, nd, Mc, nd, w2);
  if (info != 0)
    return hsu_err_set(err, HSU_E_SOLVER, "/vehicle",
                       "the undamped eigenproblem failed (dsygv info %d): K not definite?",
                       (int)info);
  for (int j = 0; j < nd; j++) {
    struct ride_mode *md = &out->modes[j];
    if (w2[j] <= 0.0)
      return hsu_err_set(err, HSU_E_INVALID, "/vehicle/suspension",
                         "the linearised vehicle has a non-positive stiffness mode "
                         "(w^2 = %g): no natural frequency", w2[j]);
    md->frequency = sqrt(w2[j]) / (2.0 * M_PI);
    double big = 0.0;
    for (int r = 0; r < nd; r++)
      if (fabs(Kc[r * nd + j]) > fabs(big))
        big = Kc[r * nd + j];
    for (int r = 0; r < nd; r++)
      md->shape[r] = Kc[r * nd + j] / big;
  }
  for (int j = 0; j < nd; j++)
    for (int k = 0; k < nd; k++)
      if (k != j && fabs(out->modes[j].frequency - out->modes[k].frequency) <=
                        1e-9 * fmax(out->modes[j].frequency, out->modes[k].frequency))
        out->modes[j].repeated = 1;

  /* damped: eigen-decomposition of the state Jacobian at the static state */
  size_t nn = (size_t)neq * (size_t)neq;
  A = calloc(nn, sizeof *A);
  vr = malloc(nn * sizeof *vr);
  wr = malloc((size_t)neq * sizeof *wr);
  wi = malloc((size_t)neq * sizeof *wi);
  y0 = malloc((size_t)neq * sizeof *y0);
  cand = malloc((size_t)neq * (size_t)(2 * nd) * sizeof *cand);
  lam = malloc((size_t)neq * sizeof *lam);
  if (!A || !vr || !wr || !wi || !y0 || !cand || !lam) {
    hsu_err_set(err, HSU_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  ride_model_initial(&m, y0);
  ride_model_jac(&m, 0.0, y0, A, neq); /* column-major: A[col*neq + row] */
  info = LAPACKE_dgeev(LAPACK_COL_MAJOR, 'N', 'V', neq, A, neq, wr, wi, NULL, 1, vr, neq);
  if (info != 0) {
    hsu_err_set(err, HSU_E_SOLVER, "/vehicle", "the state-matrix eigenproblem failed (dgeev info %d)",
                (int)info);
    goto cleanup;
  }
  int nc = 0;
  for (int j = 0; j < neq; j++) {
    if (wi[j] < 0.0)
      continue; /* the conjugate of the previous one */
    for (int r = 0; r < 2 * nd; r++) {
      double re = vr[(size_t)j * neq + r];
      double im = wi[j] > 0.0 ? vr[(size_t)(j + 1) * neq + r] : 0.0;
      cand[(size_t)nc * 2 * nd + r] = re + I * im;
    }
    lam[nc] = wr[j] + I * wi[j];
    nc++;
  }
  int used[2 * RIDE_MAX_DOF + 4 * RIDE_MAX_STATIONS] = {0};
  int pair[RIDE_MAX_DOF];
  int done[RIDE_MAX_DOF] = {0};
  for (int round = 0; round < nd; round++) {
    double best = -1.0;
    int bj = -1, bc = -1;
    for (int j = 0; j < nd; j++) {
      if (done[j])
        continue;
      for (int c = 0; c < nc; c++) {
        if (used[c])
          continue;
        double x = mac(out->modes[j].shape, 2.0 * M_PI * out->modes[j].frequency,
                       cand + (size_t)c * 2 * nd, nd);
        if (x > best) {
          best = x;
          bj = j;
          bc = c;
        }
      }
    }
    if (bj < 0)
      break;
    done[bj] = 1;
    used[bc] = 1;
    pair[bj] = bc;
    out->modes[bj].mac = best;
  }
  for (int j = 0; j < nd; j++) {
    struct ride_mode *md = &out->modes[j];
    if (!done[j]) {
      hsu_err_set(err, HSU_E_INTERNAL, "", "mode %d has no damped counterpart", j + 1);
      goto cleanup;
    }
    double complex l1 = lam[pair[j]];
    if (cimag(l1) > 0.0) {
      md->damped_frequency = cimag(l1) / (2.0 * M_PI);
      md->damping_ratio = -creal(l1) / cabs(l1);
    } else {
      /* overdamped: the second real eigenvalue of the same mode, best MAC among the rest */
      double best = -1.0;
      int bc = -1;
      for (int c = 0; c < nc; c++)
        if (!used[c] && cimag(lam[c]) == 0.0) {
          double x = mac(md->shape, 2.0 * M_PI * md->frequency, cand + (size_t)c * 2 * nd, nd);
          if (x > best) {
            best = x;
            bc = c;
          }
        }
      double a = creal(l1);
      md->damped_frequency = 0.0;
      if (bc >= 0 && a * creal(lam[bc]) > 0.0) {
        double b = creal(lam[bc]);
        used[bc] = 1;
        md->damping_ratio = -(a + b) / (2.0 * sqrt(a * b));
      } else {
        double w = 2.0 * M_PI * md->frequency;
        md->damping_ratio = -0.5 * (a / w + w / a);
      }
    }
  }
  ret = 0;
cleanup:
  free(A);
  free(vr);
  free(wr);
  free(wi);
  free(y0);
  free(cand);
  free(lam);
  return ret;
}
