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

/* MODEL 3's quasi-static wheel rate of hsu station i: r^2 Ar dp/dz,
 * dp/dz = kg Ar/(Af + kg (V1 + V2)/beta), kg = n P0_i Af/V0. With the thermal gas (MODEL
 * 6.3) n = 1: a quasi-static (infinitely slow) stroke leaves the gas at the wall's
 * temperature whatever tau is, so its law is the isothermal pg Vg = const. */
static double hsu_station_rate(const struct ride_model *m, int i)
{
  const struct hsu_params *p = &m->unit[i];
  const double r = m->r[i];
  double n = p->gas_model == HSU_GAS_THERMAL ? 1.0 : p->polytropic_index;
  double kg = n * m->P0[i] * p->floating_piston_area / p->gas_volume;
  double dpdz = kg * p->rod_area /
                (p->floating_piston_area +
                 kg * (p->lower_chamber_volume + p->upper_chamber_volume) / p->bulk_modulus);
  return r * r * p->rod_area * dpdz;
}

int ride_hsu_linear_rates(const struct ride_vehicle *v, double k[RIDE_MAX_STATIONS],
                          struct sim_err *err)
{
  struct ride_model *m = malloc(sizeof *m);
  if (!m)
    return sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
  int rc = -1;
  if (ride_model_init(m, v, NULL, err) == 0) {
    if (m->type != RIDE_SUSP_HSU) {
      sim_err_set(err, SIM_E_INVALID, "/suspension/type", "linear rates need hsu stations");
    } else {
      for (int i = 0; i < m->n; i++)
        k[i] = hsu_station_rate(m, i);
      rc = 0;
    }
  }
  free(m);
  return rc;
}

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
    default:
      ks = hsu_station_rate(m, i);
      cs = r * r * m->unit[i].piston_friction;
      break;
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

/* The same criterion against a cluster of undamped modes (g shapes of one repeated
 * frequency w): the energy of psi's projection onto span{[phi_q; i phi_q]} over psi's
 * energy, and the projection's coefficients a[g]. For g = 1 it is mac(). */
static double subspace_mac(const struct ride_mode *modes, int j0, int g, const double complex *psi,
                           int nd, double complex *a)
{
  double w = 2.0 * M_PI * modes[j0].frequency;
  double G[RIDE_MAX_DOF][RIDE_MAX_DOF];
  double complex h[RIDE_MAX_DOF];
  double ss = 0.0;
  for (int r = 0; r < 2 * nd; r++) {
    double complex ps = r < nd ? psi[r] : psi[r] / w;
    ss += creal(ps * conj(ps));
  }
  for (int q = 0; q < g; q++) {
    const double *phi = modes[j0 + q].shape;
    h[q] = 0.0;
    for (int r = 0; r < nd; r++)
      h[q] += phi[r] * psi[r] - I * phi[r] * psi[nd + r] / w; /* b_q^H psi' */
    for (int p = 0; p < g; p++) {
      double d = 0.0;
      for (int r = 0; r < nd; r++)
        d += phi[r] * modes[j0 + p].shape[r];
      G[q][p] = 2.0 * d; /* b_q^H b_p */
    }
  }
  /* G a = h by Gaussian elimination with partial pivoting (G symmetric positive definite) */
  double complex rhs[RIDE_MAX_DOF];
  memcpy(rhs, h, sizeof(double complex) * (size_t)g);
  for (int k = 0; k < g; k++) {
    int pv = k;
    for (int i = k + 1; i < g; i++)
      if (fabs(G[i][k]) > fabs(G[pv][k]))
        pv = i;
    if (pv != k) {
      for (int c = 0; c < g; c++) {
        double t = G[k][c];
        G[k][c] = G[pv][c];
        G[pv][c] = t;
      }
      double complex t = rhs[k];
      rhs[k] = rhs[pv];
      rhs[pv] = t;
    }
    if (G[k][k] == 0.0)
      return 0.0;
    for (int i = k + 1; i < g; i++) {
      double f = G[i][k] / G[k][k];
      for (int c = k; c < g; c++)
        G[i][c] -= f * G[k][c];
      rhs[i] -= f * rhs[k];
    }
  }
  for (int k = g - 1; k >= 0; k--) {
    double complex t = rhs[k];
    for (int c = k + 1; c < g; c++)
      t -= G[k][c] * a[c];
    a[k] = t / G[k][k];
  }
  double complex e = 0.0;
  for (int q = 0; q < g; q++)
    e += conj(h[q]) * a[q];
  return ss > 0.0 ? creal(e) / ss : 0.0;
}

/* The undamped modes K v = w^2 M v from out->K and out->M (nd DOFs): frequencies, shapes
 * scaled so that their largest-magnitude entry is +1, and the repeated flags. Returns 0, or
 * -1 with err (K not definite, a non-positive stiffness mode). */
static int undamped_modes(struct ride_modes *out, int nd, struct sim_err *err)
{
  double Kc[RIDE_MAX_DOF * RIDE_MAX_DOF], Mc[RIDE_MAX_DOF * RIDE_MAX_DOF], w2[RIDE_MAX_DOF];
  memcpy(Kc, out->K, sizeof(double) * (size_t)(nd * nd));
  memcpy(Mc, out->M, sizeof(double) * (size_t)(nd * nd));
  lapack_int info = LAPACKE_dsygv(LAPACK_ROW_MAJOR, 1, 'V', 'U', nd, Kc, nd, Mc, nd, w2);
  if (info != 0)
    return sim_err_set(err, SIM_E_SOLVER, "/vehicle",
                       "the undamped eigenproblem failed (dsygv info %d): K not definite?",
                       (int)info);
  for (int j = 0; j < nd; j++) {
    struct ride_mode *md = &out->modes[j];
    if (w2[j] <= 0.0)
      return sim_err_set(err, SIM_E_INVALID, "/vehicle/suspension",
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
  return 0;
}

/* The damped candidates: eigen-decomposition of the state Jacobian at the static state, one
 * entry per real eigenvalue or conjugate pair (the one with positive imaginary part):
 * lam[c] and the mechanical part (2 nd positions and velocities) of its right eigenvector,
 * cand[c * 2 nd ..]. cand and lam hold m->neq entries. Returns the count, or -1 with err. */
static int damped_candidates(struct ride_model *m, double complex *cand, double complex *lam,
                             struct sim_err *err)
{
  const int nd = m->ndof, neq = m->neq;
  int nc = -1;
  size_t nn = (size_t)neq * (size_t)neq;
  double *A = calloc(nn, sizeof *A);
  double *vr = malloc(nn * sizeof *vr);
  double *wr = malloc((size_t)neq * sizeof *wr);
  double *wi = malloc((size_t)neq * sizeof *wi);
  double *y0 = malloc((size_t)neq * sizeof *y0);
  if (!A || !vr || !wr || !wi || !y0) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  ride_model_initial(m, y0);
  ride_model_jac(m, 0.0, y0, A, neq); /* column-major: A[col*neq + row] */
  lapack_int info = LAPACKE_dgeev(LAPACK_COL_MAJOR, 'N', 'V', neq, A, neq, wr, wi, NULL, 1, vr,
                                  neq);
  if (info != 0) {
    sim_err_set(err, SIM_E_SOLVER, "/vehicle", "the state-matrix eigenproblem failed (dgeev info %d)",
                (int)info);
    goto cleanup;
  }
  nc = 0;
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
cleanup:
  free(A);
  free(vr);
  free(wr);
  free(wi);
  free(y0);
  return nc;
}

/* A cluster's shapes (g > 1 modes of one repeated frequency from mode j0) rebuilt from the
 * damped modes it received: each projection coef[j0 + q] onto the cluster's basis, turned
 * real by the phase of its largest entry, M-orthogonalised against the ones before it and
 * scaled to +1 at its largest entry. Degenerate projections keep the eigensolver's basis. */
static void cluster_shapes(struct ride_modes *out, int nd, int j0, int g,
                           double complex coef[][RIDE_MAX_DOF])
{
  double basis[RIDE_MAX_DOF][RIDE_MAX_DOF], shapes[RIDE_MAX_DOF][RIDE_MAX_DOF];
  for (int q = 0; q < g; q++)
    memcpy(basis[q], out->modes[j0 + q].shape, sizeof(double) * (size_t)nd);
  for (int q = 0; q < g; q++) {
    /* the damped mode's projection, turned real by the phase of its largest entry */
    double complex pv[RIDE_MAX_DOF];
    double big = 0.0;
    int rb = 0;
    for (int r = 0; r < nd; r++) {
      pv[r] = 0.0;
      for (int p2 = 0; p2 < g; p2++)
        pv[r] += coef[j0 + q][p2] * basis[p2][r];
      if (cabs(pv[r]) > big) {
        big = cabs(pv[r]);
        rb = r;
      }
    }
    double complex rot = big > 0.0 ? conj(pv[rb]) / big : 1.0;
    double norm0 = 0.0;
    for (int r = 0; r < nd; r++) {
      shapes[q][r] = creal(pv[r] * rot);
      norm0 += out->M[r * nd + r] * shapes[q][r] * shapes[q][r];
    }
    /* M-orthogonal to the shapes before it (Gram-Schmidt; M is diagonal) */
    for (int p2 = 0; p2 < q; p2++) {
      double num = 0.0, den = 0.0;
      for (int r = 0; r < nd; r++) {
        num += out->M[r * nd + r] * shapes[p2][r] * shapes[q][r];
        den += out->M[r * nd + r] * shapes[p2][r] * shapes[p2][r];
      }
      for (int r = 0; r < nd; r++)
        shapes[q][r] -= num / den * shapes[p2][r];
    }
    double norm = 0.0;
    for (int r = 0; r < nd; r++)
      norm += out->M[r * nd + r] * shapes[q][r] * shapes[q][r];
    if (!(norm > 1e-12 * norm0))
      return; /* degenerate projections: keep the eigensolver's basis */
  }
  for (int q = 0; q < g; q++) {
    double bigs = 0.0;
    for (int r = 0; r < nd; r++)
      if (fabs(shapes[q][r]) > fabs(bigs))
        bigs = shapes[q][r];
    for (int r = 0; r < nd; r++)
      out->modes[j0 + q].shape[r] = shapes[q][r] / bigs;
  }
}

/* Pairs the nd undamped modes with the nc damped candidates: clusters of repeated
 * frequencies (contiguous: ascending order; a mode of its own is a cluster of one) receive
 * damped modes by the subspace MAC, greedily, as many as the cluster has modes; a cluster's
 * shapes are then rebuilt from the damped modes it received (any basis of a repeated
 * eigenspace is valid; this one matches them). Sets pair[j] (the candidate of mode j),
 * done[j] (1: paired), used[c] (1: candidate taken) and each paired mode's mac. */
static void pair_modes(struct ride_modes *out, int nd, const double complex *cand, int nc,
                       int *used, int *pair, int *done)
{
  int first[RIDE_MAX_DOF], size[RIDE_MAX_DOF], cap[RIDE_MAX_DOF];
  int got[RIDE_MAX_DOF][RIDE_MAX_DOF];
  double complex coef[RIDE_MAX_DOF][RIDE_MAX_DOF]; /* per mode slot: projection coefficients */
  int ncl = 0;
  for (int j = 0; j < nd; j++) {
    if (j > 0 && out->modes[j].repeated && out->modes[j - 1].repeated &&
        fabs(out->modes[j].frequency - out->modes[j - 1].frequency) <=
            1e-9 * out->modes[j].frequency) {
      size[ncl - 1]++;
      cap[ncl - 1]++;
      continue;
    }
    first[ncl] = j;
    size[ncl] = 1;
    cap[ncl] = 1;
    ncl++;
  }
  for (int round = 0; round < nd; round++) {
    double best = -1.0;
    int bk = -1, bc = -1;
    double complex ba[RIDE_MAX_DOF];
    for (int k = 0; k < ncl; k++) {
      if (cap[k] == 0)
        continue;
      for (int c = 0; c < nc; c++) {
        if (used[c])
          continue;
        double complex a[RIDE_MAX_DOF];
        double x = subspace_mac(out->modes, first[k], size[k], cand + (size_t)c * 2 * nd, nd, a);
        if (x > best) {
          best = x;
          bk = k;
          bc = c;
          memcpy(ba, a, sizeof(double complex) * (size_t)size[k]);
        }
      }
    }
    if (bk < 0)
      break;
    int slot = size[bk] - cap[bk];
    got[bk][slot] = bc;
    memcpy(coef[first[bk] + slot], ba, sizeof(double complex) * (size_t)size[bk]);
    cap[bk]--;
    used[bc] = 1;
  }
  for (int k = 0; k < ncl; k++) {
    if (cap[k] != 0)
      continue; /* reported by the caller as a mode without counterpart */
    int g = size[k], j0 = first[k];
    if (g > 1)
      cluster_shapes(out, nd, j0, g, coef);
    for (int q = 0; q < g; q++) {
      struct ride_mode *md = &out->modes[j0 + q];
      pair[j0 + q] = got[k][q];
      done[j0 + q] = 1;
      md->mac = mac(md->shape, 2.0 * M_PI * md->frequency, cand + (size_t)got[k][q] * 2 * nd, nd);
    }
  }
}

/* Damped frequency and damping ratio of mode md from its paired eigenvalue l1. An overdamped
 * mode (l1 real) takes the second real eigenvalue of the same mode, the best MAC among the
 * candidates not used (then marked used), or, without one, the ratio of a single real root. */
static void mode_damping(struct ride_mode *md, double complex l1, const double complex *cand,
                         const double complex *lam, int nc, int nd, int *used)
{
  if (cimag(l1) > 0.0) {
    md->damped_frequency = cimag(l1) / (2.0 * M_PI);
    md->damping_ratio = -creal(l1) / cabs(l1);
    return;
  }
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

int ride_modes(const struct ride_vehicle *v, struct ride_modes *out, struct sim_err *err)
{
  int ret = -1;
  double complex *cand = NULL;
  double complex *lam = NULL;
  memset(out, 0, sizeof *out);
  struct ride_model m;
  if (ride_model_init(&m, v, NULL, err)) {
    sim_err_prefix(err, "/vehicle");
    return -1;
  }
  const int nd = m.ndof, neq = m.neq;
  out->n_dof = nd;
  ride_model_matrices(&m, out->M, out->K, out->C);
  if (undamped_modes(out, nd, err) < 0)
    return -1;

  cand = malloc((size_t)neq * (size_t)(2 * nd) * sizeof *cand);
  lam = malloc((size_t)neq * sizeof *lam);
  if (!cand || !lam) {
    sim_err_set(err, SIM_E_NOMEM, "", "out of memory");
    goto cleanup;
  }
  int nc = damped_candidates(&m, cand, lam, err);
  if (nc < 0)
    goto cleanup;
  int used[2 * RIDE_MAX_DOF + HSU_MAX_NSTATE * RIDE_MAX_STATIONS] = {0};
  int pair[RIDE_MAX_DOF];
  int done[RIDE_MAX_DOF] = {0};
  pair_modes(out, nd, cand, nc, used, pair, done);
  for (int j = 0; j < nd; j++) {
    if (!done[j]) {
      sim_err_set(err, SIM_E_INTERNAL, "", "mode %d has no damped counterpart", j + 1);
      goto cleanup;
    }
    mode_damping(&out->modes[j], lam[pair[j]], cand, lam, nc, nd, used);
  }
  ret = 0;
cleanup:
  free(cand);
  free(lam);
  return ret;
}
