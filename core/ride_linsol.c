/*
 * ride_linsol.c - a direct linear solver for the Newton matrices of the hsu vehicle that uses
 * their block structure (SUNDIALS' dense LU of the full 40 x 40 matrix was half the run time).
 *
 * With the state ordered [mechanical m (2 nd), unit 1 (nu), .., unit n (nu)] (ride_impl.h; nu
 * = 4, or 5 with the thermal gas's temperature), the Newton matrix A = I - gamma J has
 *   A_uu  block diagonal: unit i's states depend on no other unit;
 *   A_um  unit i's rows are nonzero only in the columns of zb, th, zw_i and their velocities
 *         (the rod motion r d_i, r d_i');
 *   A_mu  unit i's columns are nonzero only in the acceleration rows of zb, th, zw_i.
 * Eliminating the units (Schur complement):
 *   X_i = D_i^-1 A_{u_i m}   (D_i = A_{u_i u_i}, nu x nu, LU with partial pivoting)
 *   S   = A_mm - sum_i A_{m u_i} X_i            (2 nd x 2 nd, LU with partial pivoting)
 *   solve: w_i = D_i^-1 b_i,  S x_m = b_m - sum_i A_{m u_i} w_i,  x_i = w_i - X_i x_m.
 * Exact (same solution as the dense LU up to rounding). A zero pivot is reported as
 * recoverable (SUNLS_LUFACT_FAIL), so CVODE retries with a smaller step.
 *
 * The Newton matrix itself stays a dense SUNMatrix (the Jacobian writes it, the session checks
 * it), but its copy (the saved Jacobian to A at every linear setup) and A = I - gamma J touch
 * only the structural nonzeros above: the mechanical block, each D_i, A_{u_i m}'s six columns
 * and A_{m u_i}'s three rows, 568 of the 1,600 entries of the 6-station vehicle. Entries
 * outside it are zero in every Jacobian (CVODE zeroes A before each evaluation), are never
 * read, and the entries inside it get the same arithmetic as SUNDIALS' dense copy and
 * scale-add (c*a, plus 1 on the diagonal), so the matrices the solver factors are the same to
 * the bit. On bench_core_ride's 20 s sine road the dense copy, scale-add and zeroing were
 * 12 % of the CPU time (4,926 linear setups).
 */
/* the element loops of the triangular solves and eliminations vectorised (each element gets
 * the same operations in the same order; sums stay in order, no contraction into FMA) */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off", "tree-vectorize", "vect-cost-model=dynamic")
#endif

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "ride_impl.h"

#define NM_MAX (2 * RIDE_MAX_DOF)
#define NU_MAX HSU_MAX_NSTATE

struct ride_block_ls {
  int nd, n, nm, lda, nu;           /* nu: unit states per station */
  int cols[RIDE_MAX_STATIONS][6];   /* mechanical columns unit i depends on */
  int rows[RIDE_MAX_STATIONS][3];   /* mechanical rows depending on unit i */
  double D[RIDE_MAX_STATIONS][NU_MAX * NU_MAX]; /* LU of D_i, column-major nu x nu */
  int Dp[RIDE_MAX_STATIONS][NU_MAX];
  double X[RIDE_MAX_STATIONS][6][NU_MAX]; /* X_i restricted to its 6 nonzero columns */
  double S[NM_MAX * NM_MAX];        /* LU of the Schur complement, column-major */
  int Sp[NM_MAX];
};

/* In-place LU with partial pivoting of a column-major n x n matrix (LAPACK getrf's
 * convention: row k swapped with piv[k] at step k). Returns 0, or 1 for a zero pivot. */
static int lu_factor(double *a, int n, int lda, int *piv)
{
  for (int k = 0; k < n; k++) {
    int p = k;
    double big = fabs(a[k * lda + k]);
    for (int i = k + 1; i < n; i++)
      if (fabs(a[k * lda + i]) > big) {
        big = fabs(a[k * lda + i]);
        p = i;
      }
    piv[k] = p;
    if (!(big > 0.0) || !isfinite(big))
      return 1;
    if (p != k)
      for (int j = 0; j < n; j++) {
        double t = a[j * lda + k];
        a[j * lda + k] = a[j * lda + p];
        a[j * lda + p] = t;
      }
    double inv = 1.0 / a[k * lda + k];
    for (int i = k + 1; i < n; i++)
      a[k * lda + i] *= inv;
    for (int j = k + 1; j < n; j++) {
      double f = a[j * lda + k];
      if (f != 0.0)
        for (int i = k + 1; i < n; i++)
          a[j * lda + i] -= a[k * lda + i] * f;
    }
  }
  return 0;
}

/* inlined so that the unit blocks' solves (n = nu, a constant in block_setup/block_solve) are
 * unrolled; the arithmetic is the same */
static inline __attribute__((always_inline)) void lu_solve(const double *a, int n, int lda,
                                                           const int *piv, double *b)
{
  /* all row interchanges first (the stored L is in the final row order), then L y = Pb and
   * U x = y */
  for (int k = 0; k < n; k++) {
    int p = piv[k];
    if (p != k) {
      double t = b[k];
      b[k] = b[p];
      b[p] = t;
    }
  }
  for (int k = 0; k < n; k++) {
    double f = b[k];
    if (f != 0.0)
      for (int i = k + 1; i < n; i++)
        b[i] -= a[k * lda + i] * f;
  }
  for (int k = n - 1; k >= 0; k--) {
    b[k] /= a[k * lda + k];
    double f = b[k];
    if (f != 0.0)
      for (int i = 0; i < k; i++)
        b[i] -= a[k * lda + i] * f;
  }
}

struct ride_block_ls *ride_block_ls_new(const struct ride_model *m)
{
  struct ride_block_ls *L = calloc(1, sizeof *L);
  if (!L)
    return NULL;
  L->nd = m->ndof;
  L->n = m->n;
  L->nm = 2 * m->ndof;
  L->lda = m->neq;
  L->nu = m->nu;
  for (int i = 0; i < m->n; i++) {
    int nd = m->ndof;
    int c[6] = {0, 1, 2 + i, nd, nd + 1, nd + 2 + i};
    int r[3] = {nd, nd + 1, nd + 2 + i};
    memcpy(L->cols[i], c, sizeof c);
    memcpy(L->rows[i], r, sizeof r);
  }
  return L;
}

/* setup and solve are inlined with a constant nu (4 or 5): with a variable block size the
 * small loops were not unrolled and the 20 s hsu ride took 1.5 % more instructions */
static inline __attribute__((always_inline)) int block_setup(struct ride_block_ls *L,
                                                             const double *A, const int nu)
{
  const int nm = L->nm, lda = L->lda;
  for (int i = 0; i < L->n; i++) {
    int u = nm + nu * i;
    double *D = L->D[i];
    for (int c = 0; c < nu; c++)
      for (int r = 0; r < nu; r++)
        D[c * nu + r] = A[(size_t)(u + c) * lda + (u + r)];
    if (lu_factor(D, nu, nu, L->Dp[i]))
      return 1;
    for (int c = 0; c < 6; c++) {
      double *x = L->X[i][c];
      for (int r = 0; r < nu; r++)
        x[r] = A[(size_t)L->cols[i][c] * lda + (u + r)];
      lu_solve(D, nu, nu, L->Dp[i], x);
    }
  }
  for (int c = 0; c < nm; c++)
    for (int r = 0; r < nm; r++)
      L->S[c * nm + r] = A[(size_t)c * lda + r];
  for (int i = 0; i < L->n; i++) {
    int u = nm + nu * i;
    for (int rr = 0; rr < 3; rr++) {
      int row = L->rows[i][rr];
      double amu[NU_MAX];
      for (int a = 0; a < nu; a++)
        amu[a] = A[(size_t)(u + a) * lda + row];
      for (int c = 0; c < 6; c++) {
        const double *x = L->X[i][c];
        /* the first four terms summed as one expression, as before the thermal state */
        double sum = amu[0] * x[0] + amu[1] * x[1] + amu[2] * x[2] + amu[3] * x[3];
        for (int a = 4; a < nu; a++)
          sum += amu[a] * x[a];
        L->S[L->cols[i][c] * nm + row] -= sum;
      }
    }
  }
  return lu_factor(L->S, nm, nm, L->Sp);
}

int ride_block_ls_setup(struct ride_block_ls *L, const double *A)
{
  return L->nu == 4 ? block_setup(L, A, 4) : block_setup(L, A, HSU_MAX_NSTATE);
}

static inline __attribute__((always_inline)) void block_solve(const struct ride_block_ls *L,
                                                              const double *A, double *b,
                                                              const int nu)
{
  const int nm = L->nm, lda = L->lda;
  for (int i = 0; i < L->n; i++) {
    int u = nm + nu * i;
    double *w = b + u;
    lu_solve(L->D[i], nu, nu, L->Dp[i], w);
    for (int rr = 0; rr < 3; rr++) {
      int row = L->rows[i][rr];
      double s = 0.0;
      for (int a = 0; a < nu; a++)
        s += A[(size_t)(u + a) * lda + row] * w[a];
      b[row] -= s;
    }
  }
  lu_solve(L->S, nm, nm, L->Sp, b);
  for (int i = 0; i < L->n; i++) {
    double *w = b + nm + nu * i;
    for (int c = 0; c < 6; c++) {
      double xm = b[L->cols[i][c]];
      const double *x = L->X[i][c];
      for (int a = 0; a < nu; a++)
        w[a] -= x[a] * xm;
    }
  }
}

void ride_block_ls_solve(const struct ride_block_ls *L, const double *A, double *b)
{
  if (L->nu == 4)
    block_solve(L, A, b, 4);
  else
    block_solve(L, A, b, HSU_MAX_NSTATE);
}

void ride_block_ls_free(struct ride_block_ls *L) { free(L); }

/* ---- as a SUNDIALS linear solver (matrix-based direct solver on a dense SUNMatrix) */

static SUNLinearSolver_Type ls_gettype(SUNLinearSolver S) { return SUNLINEARSOLVER_DIRECT; }
static SUNLinearSolver_ID ls_getid(SUNLinearSolver S) { return SUNLINEARSOLVER_CUSTOM; }
static int ls_initialize(SUNLinearSolver S) { return SUNLS_SUCCESS; }

static int ls_setup(SUNLinearSolver S, SUNMatrix A)
{
  return ride_block_ls_setup(S->content, SUNDenseMatrix_Data(A)) ? SUNLS_LUFACT_FAIL
                                                                 : SUNLS_SUCCESS;
}

static int ls_solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b, sunrealtype tol)
{
  const struct ride_block_ls *L = S->content;
  double *xv = N_VGetArrayPointer(x), *bv = N_VGetArrayPointer(b);
  if (xv != bv)
    memcpy(xv, bv, sizeof(double) * (size_t)L->lda);
  ride_block_ls_solve(L, SUNDenseMatrix_Data(A), xv);
  return SUNLS_SUCCESS;
}

static int ls_free(SUNLinearSolver S)
{
  if (!S)
    return SUNLS_SUCCESS;
  ride_block_ls_free(S->content);
  S->content = NULL;
  SUNLinSolFreeEmpty(S);
  return SUNLS_SUCCESS;
}

/* ---- the dense Newton matrix's operations on the structural nonzeros */

/* A->ops points at the first member, so SUNMatFreeEmpty's free(A->ops) frees it all. */
struct pattern_ops {
  struct _generic_SUNMatrix_Ops ops;
  size_t nnz, ndiag;   /* entries of the pattern (column-major indices), diagonal entries */
  size_t idx[];        /* nnz pattern indices, then ndiag diagonal indices */
};

static int install_pattern(SUNMatrix A, const struct pattern_ops *tmpl);

static int pm_copy(SUNMatrix A, SUNMatrix B)
{
  const struct pattern_ops *po = (const struct pattern_ops *)A->ops;
  const double *a = SUNDenseMatrix_Data(A);
  double *b = SUNDenseMatrix_Data(B);
  for (size_t k = 0; k < po->nnz; k++)
    b[po->idx[k]] = a[po->idx[k]];
  return SUNMAT_SUCCESS;
}

static int pm_scaleaddi(sunrealtype c, SUNMatrix A)
{
  const struct pattern_ops *po = (const struct pattern_ops *)A->ops;
  double *a = SUNDenseMatrix_Data(A);
  for (size_t k = 0; k < po->nnz; k++)
    a[po->idx[k]] *= c;
  for (size_t k = 0; k < po->ndiag; k++)
    a[po->idx[po->nnz + k]] += 1.0;
  return SUNMAT_SUCCESS;
}

static SUNMatrix pm_clone(SUNMatrix A)
{
  SUNMatrix B = SUNDenseMatrix(SUNDenseMatrix_Rows(A), SUNDenseMatrix_Columns(A), A->sunctx);
  if (B && install_pattern(B, (const struct pattern_ops *)A->ops)) {
    SUNMatDestroy(B);
    return NULL;
  }
  return B;
}

/* Gives the dense matrix A the pattern operations of tmpl (its other operations stay the
 * dense ones). Returns 0, or -1 out of memory (A unchanged). */
static int install_pattern(SUNMatrix A, const struct pattern_ops *tmpl)
{
  size_t size = sizeof *tmpl + (tmpl->nnz + tmpl->ndiag) * sizeof tmpl->idx[0];
  struct pattern_ops *po = malloc(size);
  if (!po)
    return -1;
  memcpy(po, tmpl, size);
  po->ops = *A->ops;
  po->ops.copy = pm_copy;
  po->ops.scaleaddi = pm_scaleaddi;
  po->ops.clone = pm_clone;
  free(A->ops);
  A->ops = &po->ops;
  return 0;
}

int ride_block_matrix(SUNMatrix A, const struct ride_model *m)
{
  const int nm = 2 * m->ndof, nu = m->nu, lda = m->neq, nd = m->ndof;
  /* marks, column-major, of the entries the block solver reads */
  unsigned char *mark = calloc((size_t)lda * (size_t)lda, 1);
  if (!mark)
    return -1;
  for (int c = 0; c < nm; c++)
    for (int r = 0; r < nm; r++)
      mark[(size_t)c * lda + r] = 1;
  for (int i = 0; i < m->n; i++) {
    int u = nm + nu * i;
    int cols[6] = {0, 1, 2 + i, nd, nd + 1, nd + 2 + i}, rows[3] = {nd, nd + 1, nd + 2 + i};
    for (int a = 0; a < nu; a++) {
      for (int b = 0; b < nu; b++)
        mark[(size_t)(u + a) * lda + (u + b)] = 1; /* D_i */
      for (int c = 0; c < 6; c++)
        mark[(size_t)cols[c] * lda + (u + a)] = 1; /* A_{u_i m} */
      for (int r = 0; r < 3; r++)
        mark[(size_t)(u + a) * lda + rows[r]] = 1; /* A_{m u_i} */
    }
  }
  size_t nnz = 0;
  for (size_t k = 0; k < (size_t)lda * (size_t)lda; k++)
    nnz += mark[k];
  struct pattern_ops *t = malloc(sizeof *t + (nnz + (size_t)lda) * sizeof t->idx[0]);
  if (!t) {
    free(mark);
    return -1;
  }
  t->nnz = 0;
  t->ndiag = (size_t)lda;
  for (size_t k = 0; k < (size_t)lda * (size_t)lda; k++)
    if (mark[k])
      t->idx[t->nnz++] = k;
  for (int j = 0; j < lda; j++)
    t->idx[nnz + (size_t)j] = (size_t)j * lda + j; /* every diagonal entry is in the pattern */
  free(mark);
  int rc = install_pattern(A, t);
  free(t);
  return rc;
}

SUNLinearSolver ride_block_linsol_new(const struct ride_model *m, SUNContext ctx)
{
  SUNLinearSolver S = SUNLinSolNewEmpty(ctx);
  if (!S)
    return NULL;
  S->content = ride_block_ls_new(m);
  if (!S->content) {
    SUNLinSolFreeEmpty(S);
    return NULL;
  }
  S->ops->gettype = ls_gettype;
  S->ops->getid = ls_getid;
  S->ops->initialize = ls_initialize;
  S->ops->setup = ls_setup;
  S->ops->solve = ls_solve;
  S->ops->free = ls_free;
  return S;
}
