/*
 * test_core_sim_nvec.c - the compiled serial vector operations (core/sim_nvec.c) against
 * SUNDIALS' own (nvector_serial, the second implementation): every replaced operation on the
 * same operands gives the same bits, in every special case N_VLinearSum and N_VScale take
 * (a, b = +-1, a == b, a == -b, the result aliasing an operand, x == y: the sign of a zero
 * difference), on vectors of mixed
 * magnitudes and signs (so that c*(x + y) and c*x + c*y round differently and a sum in another
 * order would show), at lengths 1..41 (the vectorised loops' remainders); the fused operations
 * SUNDIALS builds from them (N_VLinearCombination, N_VScaleAddMulti) give the same bits too;
 * and clones inherit the operations (CVODE's internal vectors are clones of the state).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include "sim_nvec.h"

#include "check.h"

static uint64_t rng = 0x1234567887654321ULL;

static double rnd(void)
{
  rng ^= rng << 13;
  rng ^= rng >> 7;
  rng ^= rng << 17;
  /* magnitudes over 12 decades, both signs, some exact zeros */
  double u = (double)(rng >> 11) * 0x1.0p-53;
  if ((rng & 31) == 0)
    return 0.0;
  double m = pow(10.0, 12.0 * u - 6.0);
  return (rng & 64) ? -m : m;
}

static int same(N_Vector a, N_Vector b)
{
  return memcmp(NV_DATA_S(a), NV_DATA_S(b), sizeof(double) * (size_t)NV_LENGTH_S(a)) == 0;
}

static int same_d(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

static void fill(N_Vector r, N_Vector f)
{
  for (sunindextype i = 0; i < NV_LENGTH_S(r); i++)
    NV_Ith_S(r, i) = NV_Ith_S(f, i) = rnd();
}

int main(void)
{
  SUNContext ctx;
  CHECK(SUNContext_Create(NULL, &ctx) == 0, "context");
  static const double coef[] = {1.0, -1.0, 0.5, -0.5, 3.25, 0.0, 1e-300, -7.0 / 3.0};
  const int nc = (int)(sizeof coef / sizeof *coef);
  long compared = 0;
  for (int n = 1; n <= 41; n++) {
    /* r*: SUNDIALS' operations, f*: the compiled ones; the same values */
    N_Vector rx = N_VNew_Serial(n, ctx), ry = N_VClone(rx), rz = N_VClone(rx), rw = N_VClone(rx);
    N_Vector fx = N_VNew_Serial(n, ctx);
    sim_nvec_fast(fx);
    N_Vector fy = N_VClone(fx), fz = N_VClone(fx), fw = N_VClone(fx);
    CHECK(fy->ops->nvlinearsum == fx->ops->nvlinearsum &&
              fy->ops->nvlinearsum != rx->ops->nvlinearsum,
          "clones inherit the compiled operations");
    for (int rep = 0; rep < 3; rep++) {
      for (int ia = 0; ia < nc; ia++)
        for (int ib = 0; ib < nc; ib++) {
          double a = coef[ia], b = coef[ib];
          if (ib == nc - 1)
            b = -a; /* a == -b */
          if (ib == nc - 2)
            b = a; /* a == b */
          /* z distinct, z == y, z == x; and y with x's values (x - y = +0: a = -1, b = 1
           * gives -x + y = +0, c*(x - y) would give -0) */
          for (int alias = 0; alias < 4; alias++) {
            fill(rx, fx);
            fill(ry, fy);
            fill(rz, fz);
            if (alias == 3) {
              N_VScale(1.0, rx, ry);
              N_VScale(1.0, fx, fy);
            }
            N_Vector r3 = alias == 0 || alias == 3 ? rz : alias == 1 ? ry : rx;
            N_Vector f3 = alias == 0 ? fz : alias == 1 ? fy : fx;
            N_VLinearSum(a, rx, b, ry, r3);
            N_VLinearSum(a, fx, b, fy, f3);
            CHECK(same(r3, f3), "N_VLinearSum n %d a %g b %g alias %d", n, a, b, alias);
            compared++;
          }
          fill(rx, fx);
          fill(rz, fz);
          N_VScale(a, rx, ia % 2 ? rx : rz);
          N_VScale(a, fx, ia % 2 ? fx : fz);
          CHECK(same(ia % 2 ? rx : rz, ia % 2 ? fx : fz), "N_VScale n %d c %g", n, a);
          compared++;
        }
      fill(rx, fx);
      fill(ry, fy);
      fill(rw, fw);
      for (sunindextype i = 0; i < n; i++) /* positive weights, a mask of both signs */
        NV_Ith_S(rw, i) = NV_Ith_S(fw, i) = fabs(NV_Ith_S(rw, i)) + 1.0;
#define SAME_V(call_r, call_f, what)                                                          \
  do {                                                                                        \
    call_r;                                                                                   \
    call_f;                                                                                   \
    CHECK(same(rz, fz), "%s n %d", what, n);                                                  \
    compared++;                                                                               \
  } while (0)
#define SAME_D(expr_r, expr_f, what)                                                          \
  do {                                                                                        \
    double vr_ = (expr_r), vf_ = (expr_f);                                                    \
    CHECK(same_d(vr_, vf_), "%s n %d: %.17g vs %.17g", what, n, vr_, vf_);                    \
    compared++;                                                                               \
  } while (0)
      SAME_V(N_VConst(coef[rep], rz), N_VConst(coef[rep], fz), "N_VConst");
      SAME_V(N_VProd(rx, ry, rz), N_VProd(fx, fy, fz), "N_VProd");
      SAME_V(N_VDiv(rx, rw, rz), N_VDiv(fx, fw, fz), "N_VDiv");
      SAME_V(N_VAbs(rx, rz), N_VAbs(fx, fz), "N_VAbs");
      SAME_V(N_VInv(rw, rz), N_VInv(fw, fz), "N_VInv");
      SAME_V(N_VAddConst(rx, 0.75, rz), N_VAddConst(fx, 0.75, fz), "N_VAddConst");
      SAME_V(N_VCompare(0.01, rx, rz), N_VCompare(0.01, fx, fz), "N_VCompare");
      {
        booleantype tr = N_VInvTest(rx, rz), tf = N_VInvTest(fx, fz);
        CHECK(tr == tf && same(rz, fz), "N_VInvTest n %d", n);
        compared++;
      }
      SAME_D(N_VDotProd(rx, ry), N_VDotProd(fx, fy), "N_VDotProd");
      SAME_D(N_VMaxNorm(rx), N_VMaxNorm(fx), "N_VMaxNorm");
      SAME_D(N_VWrmsNorm(rx, rw), N_VWrmsNorm(fx, fw), "N_VWrmsNorm");
      SAME_D(N_VWrmsNormMask(rx, rw, ry), N_VWrmsNormMask(fx, fw, fy), "N_VWrmsNormMask");
      SAME_D(N_VMin(rx), N_VMin(fx), "N_VMin");
      SAME_D(N_VWL2Norm(rx, rw), N_VWL2Norm(fx, fw), "N_VWL2Norm");
      SAME_D(N_VL1Norm(rx), N_VL1Norm(fx), "N_VL1Norm");
      SAME_D(N_VWSqrSumLocal(rx, rw), N_VWSqrSumLocal(fx, fw), "N_VWSqrSumLocal");
      SAME_D(N_VWSqrSumMaskLocal(rx, rw, ry), N_VWSqrSumMaskLocal(fx, fw, fy),
             "N_VWSqrSumMaskLocal");
      SAME_D(N_VDotProdLocal(rx, ry), N_VDotProdLocal(fx, fy), "N_VDotProdLocal");
      SAME_D(N_VMaxNormLocal(rx), N_VMaxNormLocal(fx), "N_VMaxNormLocal");
      SAME_D(N_VMinLocal(rx), N_VMinLocal(fx), "N_VMinLocal");
      SAME_D(N_VL1NormLocal(rx), N_VL1NormLocal(fx), "N_VL1NormLocal");
      /* the fused operations SUNDIALS makes of these (CVODE's predictor and corrector) */
      {
        double c[3] = {coef[rep + 2], -1.0, coef[rep + 3]};
        N_Vector RX[3] = {rx, ry, rw}, FX[3] = {fx, fy, fw};
        SAME_V(N_VLinearCombination(3, c, RX, rz), N_VLinearCombination(3, c, FX, fz),
               "N_VLinearCombination");
        N_Vector RY[2] = {ry, rz}, FY[2] = {fy, fz};
        fill(rz, fz);
        N_VScaleAddMulti(2, c, rx, RY, RY);
        N_VScaleAddMulti(2, c, fx, FY, FY);
        CHECK(same(ry, fy) && same(rz, fz), "N_VScaleAddMulti n %d", n);
        compared++;
      }
    }
    N_VDestroy(rx), N_VDestroy(ry), N_VDestroy(rz), N_VDestroy(rw);
    N_VDestroy(fx), N_VDestroy(fy), N_VDestroy(fz), N_VDestroy(fw);
  }
  printf("compiled serial vector operations: %ld comparisons with SUNDIALS' own, bit for bit\n",
         compared);
  SUNContext_Free(&ctx);
  return check_summary("test_core_sim_nvec");
}
