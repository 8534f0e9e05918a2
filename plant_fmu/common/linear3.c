/*
 * Three-state linear plants with exact zero-order-hold discretisation: plant_fmu/common/linear3.py in C,
 * operation for operation (see linear3.h).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linear3.h"

/* c = a b for n x n matrices: c_ij = sum_k a_ik b_kj from 0.0, k in order (Python's sum). */
static void matmul(int n, const double *a, const double *b, double *c)
{
    double product[EXPM_MAX * EXPM_MAX];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double sum = 0.0;
            for (int k = 0; k < n; k++)
                sum += a[i * n + k] * b[k * n + j];
            product[i * n + j] = sum;
        }
    memcpy(c, product, sizeof(double) * (size_t)(n * n));
}

int expm(int n, const double *a, double *result, Message *message)
{
    double norm = 0.0, scaled[EXPM_MAX * EXPM_MAX], term[EXPM_MAX * EXPM_MAX];
    int first = 1;
    for (int i = 0; i < n; i++) {
        double row = 0.0;
        for (int j = 0; j < n; j++)
            row += fabs(a[i * n + j]);
        if (first || row > norm) /* Python's max: the first of equal values, a later one only if larger */
            norm = row;
        first = 0;
    }
    if (!isfinite(norm)) {
        char shown[40];
        format_real(shown, sizeof shown, norm);
        return fail(message, "matrix exponential of a matrix with norm %s: not finite (A h overflows)", shown);
    }
    int squarings = 0;
    if (norm > 0.25) {
        double exponent = ceil(log2(norm / 0.25)); /* inf where norm / 0.25 overflows: Python's ceil raises */
        if (!(exponent <= 1100.0)) {
            char shown[40];
            format_real(shown, sizeof shown, norm);
            return fail(message, "matrix exponential of a matrix with norm %s: norm / 0.25 overflows (A h too large)",
                        shown);
        }
        squarings = exponent > 0.0 ? (int)exponent : 0;
    }
    double scale = pow(2.0, (double)-squarings);
    for (int i = 0; i < n * n; i++)
        scaled[i] = a[i] * scale;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++)
            result[i * n + j] = term[i * n + j] = i == j ? 1.0 : 0.0;
    for (int k = 1; k < 20; k++) {
        matmul(n, term, scaled, term);
        for (int i = 0; i < n * n; i++) {
            term[i] = term[i] / (double)k;
            result[i] = result[i] + term[i];
        }
    }
    for (int s = 0; s < squarings; s++)
        matmul(n, result, result, result);
    return 0;
}

/* g = psi b: sum_j psi_ij b_j from 0.0, j in order (linear3.matvec). */
static void matvec(double psi[3][3], const double *b, double *g)
{
    for (int i = 0; i < 3; i++) {
        double sum = 0.0;
        for (int j = 0; j < 3; j++)
            sum += psi[i][j] * b[j];
        g[i] = sum;
    }
}

/* Phi = e^(A h), gamma = int_0^h e^(A s) ds b for b_u and b_d, from e^([[A, I], [0, 0]] h). */
static int zoh_discretise(LinearPlant3 *plant, double h, Message *message)
{
    double augmented[36], e[36], psi[3][3];
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            augmented[i * 6 + j] = i >= 3 ? 0.0 : j < 3 ? plant->a[i][j] * h : (i == j - 3 ? h : 0.0);
    if (expm(6, augmented, e, message))
        return 1;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            plant->phi[i][j] = e[i * 6 + j];
            psi[i][j] = e[i * 6 + 3 + j];
        }
    matvec(psi, plant->b_u, plant->g_u);
    matvec(psi, plant->b_d, plant->g_d);
    plant->h = h;
    return 0;
}

void linear_plant3_init(LinearPlant3 *plant, const double a[3][3], const double b_u[3], const double b_d[3],
                        const double x0[3])
{
    memcpy(plant->a, a, sizeof plant->a);
    memcpy(plant->b_u, b_u, sizeof plant->b_u);
    memcpy(plant->b_d, b_d, sizeof plant->b_d);
    memcpy(plant->x, x0, sizeof plant->x);
    plant->h = 0.0;
}

int linear_plant3_step(LinearPlant3 *plant, double u, double d, double h, Message *message)
{
    if (h != plant->h && zoh_discretise(plant, h, message))
        return 1;
    double x1 = plant->x[0], x2 = plant->x[1], x3 = plant->x[2];
    for (int i = 0; i < 3; i++)
        plant->x[i] = plant->phi[i][0] * x1 + plant->phi[i][1] * x2 + plant->phi[i][2] * x3 + plant->g_u[i] * u
                      + plant->g_d[i] * d;
    return 0;
}

int linear_plant3_check(const LinearPlant3 *state, const LinearPlant3 *built, const char *label, Message *message)
{
    char name[200];
    Message why;
    snprintf(name, sizeof name, "%s.x", label);
    if (check_same(state->a, built->a, sizeof state->a, label, message)
        || check_same(state->b_u, built->b_u, sizeof state->b_u, label, message)
        || check_same(state->b_d, built->b_d, sizeof state->b_d, label, message)
        || check_finite_fields(state->x, 3, name, message))
        return 1;
    LinearPlant3 expected = *built;
    snprintf(name, sizeof name, "%s.h", label);
    if (state->h != 0.0) {
        if (check_within(state->h, 0.0, INFINITY, name, message))
            return 1;
        if (zoh_discretise(&expected, state->h, &why))
            return fail(message, "its model data %s = %g has no zero-order-hold map: %s", name, state->h, why.text);
    }
    snprintf(name, sizeof name, "%s (Phi and the gammas of its step h)", label);
    return check_same(state->phi, expected.phi, sizeof state->phi, name, message)
           || check_same(state->g_u, expected.g_u, sizeof state->g_u, name, message)
           || check_same(state->g_d, expected.g_d, sizeof state->g_d, name, message);
}
