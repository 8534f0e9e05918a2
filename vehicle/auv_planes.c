/*
 * The NPS AUV II's linearised planes, eqs. (2)-(5): plant_fmu/auv_plant/model.py and vehicle/nps_auv2.py in C
 * (see auv_planes.h).
 *
 * Steering, x = [v r psi], rudder delta_r (eqs. 2-3):
 *     [[m - Yv_dot, -Yr_dot], [-Nv_dot, Iz - Nr_dot]] [v' r']
 *         = [[Yv, Yr - m u0], [Nv, Nr]] [v r] + [Y_dr, N_dr] delta_r,   psi' = r
 * Diving, x = [q theta z], stern plane delta_s (eqs. 4-5, heave neglected):
 *     (Iy - Mq_dot) q' = Mq q - zG W theta + M_ds delta_s,   theta' = q,   z' = depth_sign u0 theta
 * A primed coefficient is made dimensional by primed * rho/2 * L^k * U^j.
 */
#include <math.h>

#include "auv_planes.h"
#include "python_random.h"
#include "vehicle_data.h" /* the numbers of vehicle/nps_auv2.py (generated) */

void nominal_coefficients(Coefficients *coefficients)
{
    for (int i = 0; i < COEFFICIENT_COUNT; i++)
        coefficients->value[i] = PRIMED[i];
}

void scale_by_uncertainty(Coefficients *coefficients, double p, unsigned seed)
{
    PythonRandom random;
    if (seed > 0)
        python_random_seed(&random, seed);
    for (int i = 0; i < COEFFICIENT_COUNT; i++) {
        /* random.uniform(-1.0, 1.0) = -1.0 + (1.0 - -1.0) random() */
        double factor = seed == 0 ? 1.0 + p : 1.0 + p * (-1.0 + 2.0 * python_random_random(&random));
        coefficients->value[i] = coefficients->value[i] * factor;
    }
}

/* primed * 0.5 * rho * L ** k * u0 ** j, Python's float ** int being libm's pow. */
static double dimensional(const Coefficients *c, int name, double rho, double u0)
{
    return c->value[name] * 0.5 * rho * pow(LENGTH, (double)SCALING[name][0]) * pow(u0, (double)SCALING[name][1]);
}

void steering_matrices(double u0, double rho, const Coefficients *c, double a[3][3], double b[3])
{
    double m = MASS, iz = IZ;
    double m11 = m - dimensional(c, YV_DOT, rho, u0), m12 = -dimensional(c, YR_DOT, rho, u0);
    double m21 = -dimensional(c, NV_DOT, rho, u0), m22 = iz - dimensional(c, NR_DOT, rho, u0);
    double det = m11 * m22 - m12 * m21;
    double inv[2][2] = {{m22 / det, -m12 / det}, {-m21 / det, m11 / det}};
    double damping[2][2] = {{dimensional(c, YV, rho, u0), dimensional(c, YR, rho, u0) - m * u0},
                            {dimensional(c, NV, rho, u0), dimensional(c, NR, rho, u0)}};
    double control[2] = {dimensional(c, Y_DR, rho, u0), dimensional(c, N_DR, rho, u0)};
    for (int i = 0; i < 2; i++) {
        a[i][0] = inv[i][0] * damping[0][0] + inv[i][1] * damping[1][0];
        a[i][1] = inv[i][0] * damping[0][1] + inv[i][1] * damping[1][1];
        a[i][2] = 0.0;
        b[i] = inv[i][0] * control[0] + inv[i][1] * control[1];
    }
    a[2][0] = 0.0, a[2][1] = 1.0, a[2][2] = 0.0;
    b[2] = 0.0;
}

void diving_matrices(double u0, double rho, int depth_sign, const Coefficients *c, double a[3][3], double b[3])
{
    double inertia = IY - dimensional(c, MQ_DOT, rho, u0);
    a[0][0] = dimensional(c, MQ, rho, u0) / inertia;
    a[0][1] = -ZG * WEIGHT / inertia;
    a[0][2] = 0.0;
    a[1][0] = 1.0, a[1][1] = 0.0, a[1][2] = 0.0;
    a[2][0] = 0.0, a[2][1] = (double)depth_sign * u0, a[2][2] = 0.0;
    b[0] = dimensional(c, M_DS, rho, u0) / inertia;
    b[1] = b[2] = 0.0;
}
