/*
 * Three-state linear plants with exact zero-order-hold discretisation, mirroring
 * plant_fmu/common/linear3.py operation for operation (the same sums in the same order, Python 3.11's sum()
 * of floats being plain left-to-right addition from 0.0), so that the numbers are bit-identical.
 */
#ifndef AUV_COSIM_LINEAR3_H
#define AUV_COSIM_LINEAR3_H

#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

#define EXPM_MAX 6 /* the augmented matrix of a 3-state plant */

/* e^a of the n x n matrix a (row-major, n <= EXPM_MAX) by scaling and squaring of a Taylor series;
 * 1 with the message if the norm of a is not finite. */
int expm(int n, const double *a, double *result, Message *message);

/* x+ = Phi x + g_u u + g_d d with u and d held over h; Phi and the gammas for the last h. */
typedef struct {
    double a[3][3], b_u[3], b_d[3]; /* x' = A x + b_u u + b_d d */
    double x[3];
    double h;          /* s, the step Phi belongs to; 0: none yet */
    double phi[3][3], g_u[3], g_d[3];
} LinearPlant3;

void linear_plant3_init(LinearPlant3 *plant, const double a[3][3], const double b_u[3], const double b_d[3],
                        const double x0[3]);
int linear_plant3_step(LinearPlant3 *plant, double u, double d, double h, Message *message);
/* model_check_state for a plant (named label): A and the b's as built, x finite, h 0 (with Phi and the gammas
 * as built) or a positive step with Phi and the gammas exactly those of h. */
int linear_plant3_check(const LinearPlant3 *state, const LinearPlant3 *built, const char *label, Message *message);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
