/*
 * The NPS AUV II's linearised planes, eqs. (2)-(5), from its data (vehicle/nps_auv2.py, Healey & Lienard
 * 1993 and Fossen 1994): plant_fmu/auv_plant/model.py's steering_matrices, diving_matrices and uncertainty_factors in C,
 * operation for operation.
 */
#ifndef AUV_COSIM_AUV_PLANES_H
#define AUV_COSIM_AUV_PLANES_H

#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

#define COEFFICIENT_COUNT 20 /* the steering coefficients, then the diving ones, in nps_auv2.py's order */

/* The primed hydrodynamic coefficients, each scaled by its factor (1 + p_i). */
typedef struct {
    double value[COEFFICIENT_COUNT];
} Coefficients;

void nominal_coefficients(Coefficients *coefficients);
/* Each coefficient times (1 + p), or (1 + p U(-1, 1)) drawn from random.Random(seed) when seed > 0. */
void scale_by_uncertainty(Coefficients *coefficients, double p, unsigned seed);

/* (A_y, b_y) of eq. (3) and (A_z, b_z) of eq. (5) at surge speed u0 [m/s] and water density rho [kg/m3]. */
void steering_matrices(double u0, double rho, const Coefficients *c, double a[3][3], double b[3]);
void diving_matrices(double u0, double rho, int depth_sign, const Coefficients *c, double a[3][3], double b[3]);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
