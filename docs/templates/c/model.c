/*
 * A controller template for `auv-cosim check`, in C (no Python): copy this folder, change `law`, run `make`.
 *
 * The law is that of the pythonfmu template (../pythonfmu/controller.py), operation for operation: the
 * sliding-mode equivalent control of eq. (16) of the paper, with an integral of sigma,
 *     sigma = S (x - x_r)
 *     u     = -(S B)^-1 [S A x + K sigma + Ki int sigma - S dx_r/dt], clamped to +-u_limit
 * Its parameters carry the names the systems bind on a controller (docs/your-own-fmu.md): A11..A33, B1..B3 (the
 * plane's nominal model), S1..S3 (the sliding surface), K and u_limit; each system's values arrive in
 * initialisation mode. Ki is this template's own (no system binds it: its start value applies, --set Ki=...
 * changes it). Inputs x1..x3, x_r1..x_r3, dx_r1..dx_r3 and the output u [rad] follow the contract of
 * docs/your-own-fmu.md; u is held by the plant over the next step.
 *
 * What is yours: the VR_ list and the variable table (each entry must match modelDescription.xml: name,
 * value reference, type, causality, start value), the state struct and the four model_ functions.
 * The FMI 2.0 layer (auv_cosim/fmi/c/fmi2_layer.c, linked by the Makefile) owns the values, checks every
 * parameter against its CHECK_ when initialisation mode is left and every input and output at every step
 * (fmi2Error naming the variable otherwise), follows the FMI 2.0 calling sequence, and saves, restores and
 * serialises the FMU state (the state struct copied byte for byte, model_check_state judging a restored one).
 */
#include <math.h>

#include "model.h"

/* Value references: 0, 1, ... in the order of modelDescription.xml (the layer indexes values by them). */
enum {
    VR_A11, VR_A12, VR_A13, VR_A21, VR_A22, VR_A23, VR_A31, VR_A32, VR_A33, /* nominal A, row by row */
    VR_B1, VR_B2, VR_B3,                                                    /* nominal B */
    VR_S1, VR_S2, VR_S3,                                                    /* sliding surface */
    VR_K, VR_Ki, VR_u_limit,
    VR_x1, VR_x2, VR_x3, VR_x_r1, VR_x_r2, VR_x_r3, VR_dx_r1, VR_dx_r2, VR_dx_r3, /* inputs */
    VR_u,                                                                         /* output */
    VARIABLE_COUNT
};

#define PARAMETER(name, start, unit, check) \
    {#name, VR_##name, TYPE_REAL, CAUSALITY_PARAMETER, 0, start, 0, NULL, unit, check, 0.0, 0.0, NULL, NULL, 0}
#define INPUT(name) {#name, VR_##name, TYPE_REAL, CAUSALITY_INPUT, 0, 0.0, 0, NULL, "1", CHECK_NONE, 0.0, 0.0, NULL, NULL, 0}

static const VariableInfo variables[VARIABLE_COUNT] = {
    PARAMETER(A11, 0.0, "1", CHECK_FINITE), PARAMETER(A12, 0.0, "1", CHECK_FINITE), PARAMETER(A13, 0.0, "1", CHECK_FINITE),
    PARAMETER(A21, 0.0, "1", CHECK_FINITE), PARAMETER(A22, 0.0, "1", CHECK_FINITE), PARAMETER(A23, 0.0, "1", CHECK_FINITE),
    PARAMETER(A31, 0.0, "1", CHECK_FINITE), PARAMETER(A32, 0.0, "1", CHECK_FINITE), PARAMETER(A33, 0.0, "1", CHECK_FINITE),
    PARAMETER(B1, 0.0, "1", CHECK_FINITE), PARAMETER(B2, 0.0, "1", CHECK_FINITE), PARAMETER(B3, 1.0, "1", CHECK_FINITE),
    PARAMETER(S1, 0.0, "1", CHECK_FINITE), PARAMETER(S2, 0.0, "1", CHECK_FINITE), PARAMETER(S3, 1.0, "1", CHECK_FINITE),
    PARAMETER(K, 0.5, "1/s", CHECK_FINITE),         /* the rate sigma decays at */
    PARAMETER(Ki, 0.5, "1/s2", CHECK_FINITE),       /* the integral's gain */
    PARAMETER(u_limit, 0.349, "1", CHECK_POSITIVE), /* rad: the fins' limit (20 deg); unit "1" as the systems bind it */
    INPUT(x1), INPUT(x2), INPUT(x3), INPUT(x_r1), INPUT(x_r2), INPUT(x_r3), INPUT(dx_r1), INPUT(dx_r2), INPUT(dx_r3),
    {"u", VR_u, TYPE_REAL, CAUSALITY_OUTPUT, 0, 0.0, 0, NULL, "rad", CHECK_NONE, 0.0, 0.0, NULL, NULL, 0},
};

/* MODEL_IDENTIFIER and FMU_GUID come from modelDescription.xml (the Makefile reads them): one place for each. */
const FmuInfo fmu_info = {MODEL_IDENTIFIER, FMU_GUID, variables, VARIABLE_COUNT};

/* The model's state: one plain struct (no pointers), saved and restored byte for byte. */
typedef struct {
    double a[3][3], b[3], s[3]; /* fixed at build: the nominal model and the surface */
    double k, ki, u_limit;      /* fixed at build: the gains [1/s, 1/s2] and the limit [rad] */
    double integral;            /* int sigma dt since the start */
    double u;                   /* rad: the last output */
} Controller;

const size_t model_state_size = sizeof(Controller);

int model_build(void *state, const Values *p, Message *message)
{
    Controller *c = state;
    double s_b = 0.0;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            c->a[i][j] = real_value(p, VR_A11 + 3 * i + j);
        c->b[i] = real_value(p, VR_B1 + i);
        c->s[i] = real_value(p, VR_S1 + i);
        s_b += c->s[i] * c->b[i];
    }
    if (!(s_b != 0.0 && isfinite(1.0 / s_b)))
        return fail(message, "S.B = %.17g must be non-zero (with a finite inverse): the fin must move the surface "
                    "sigma = S (x - x_r)", s_b);
    c->k = real_value(p, VR_K);
    c->ki = real_value(p, VR_Ki);
    c->u_limit = real_value(p, VR_u_limit);
    c->integral = 0.0;
    return 0;
}

/* sigma and u from the inputs (x1..x3, x_r1..x_r3, dx_r1..dx_r3, in declaration order) and the integral. */
static double law(const Controller *c, const double *in, double *u)
{
    const double *x = in, *x_r = in + 3, *dx_r = in + 6;
    double sigma = 0.0, s_a_x = 0.0, s_b = 0.0, s_dx_r = 0.0;
    for (int i = 0; i < 3; i++) {
        double a_x = 0.0;
        for (int j = 0; j < 3; j++)
            a_x += c->a[i][j] * x[j];
        sigma += c->s[i] * (x[i] - x_r[i]);
        s_a_x += c->s[i] * a_x;
        s_b += c->s[i] * c->b[i];
        s_dx_r += c->s[i] * dx_r[i];
    }
    double demand = -(s_a_x + c->k * sigma + c->ki * c->integral - s_dx_r) / s_b;
    double held = demand < c->u_limit ? demand : c->u_limit;
    *u = held > -c->u_limit ? held : -c->u_limit;
    return sigma;
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    Controller *c = state;
    (void)t0;
    (void)message;
    law(c, inputs, &c->u);
    outputs[0] = c->u;
    return 0;
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    Controller *c = state;
    (void)t;
    (void)message;
    double sigma = law(c, inputs, &c->u);
    c->integral += h * sigma;
    outputs[0] = c->u;
    return 0;
}

/* A restored FMU state: what is fixed at build must be what its parameters build, the rest finite and in range. */
int model_check_state(const void *state_bytes, const void *built_bytes, const Values *values, double time,
                      Message *message)
{
    const Controller *state = state_bytes, *built = built_bytes;
    (void)time;
    return SAME(a) || SAME(b) || SAME(s) || SAME(k) || SAME(ki) || SAME(u_limit)
           || check_finite_field(state->integral, "integral", message)
           || check_within(state->u, -state->u_limit, state->u_limit, "u", message)
           || check_output(state->u, values, VR_u, "u", message);
}
