/*
 * sim_nvec.h - compiled replacements for the serial N_Vector's operations (sim_nvec.c).
 *
 * Debian's SUNDIALS 6.4.1 (libsundials-cvodes6 6.4.1+dfsg1-3) is built without optimisation:
 * its N_VLinearSum, N_VScale and N_VWrmsNorm run about 20 instructions an element, and on the
 * 40-state hsu vehicle they were about 40 % of the instructions of a ride run (valgrind
 * callgrind). sim_nvec_fast gives a serial vector the same operations compiled with the core,
 * element for element the same arithmetic (the same special cases, the same order of every
 * sum), so every result is unchanged to the bit. Clones inherit the operations (N_VClone copies
 * them), so installing them on the vector CVODE is initialised with covers its internal vectors.
 */
#ifndef SIM_NVEC_H
#define SIM_NVEC_H

#include <sundials/sundials_nvector.h>

/* Replaces the element loops of serial vector v's operations (v must be an N_VNew_Serial
 * vector). */
void sim_nvec_fast(N_Vector v);

#endif
