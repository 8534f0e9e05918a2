/*
 * LqiController: the LQI baseline for one plane of order 3, controller_fmu/lqi_controller/model.py in C, operation for
 * operation.
 *     e    = x - x_r
 *     xi'  = e3                                 (explicit Euler over the step after each sample)
 *     u_ff = b.(dx_r - A x_r) / (b.b)           feedforward of the nominal model (A, b)
 *     u_fb = -Kx e - Ki xi
 *     u    = u_ff + u_fb, clamped to +-u_limit when u_saturation, xi then integrated conditionally
 * Inputs x1..x3, x_r1..x_r3, dx_r1..dx_r3; outputs u, u_ff, u_fb, xi.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_variables.h"

typedef struct {
    double row_dx[3], row_x[3]; /* b / b.b and b^T A / b.b */
    double kx[3], ki;
    int limited;
    double u_limit;
    double xi;     /* integral of x3 - x_r3 since the start */
    double error;  /* x3 - x_r3 at the last sample */
    double demand; /* u_ff + u_fb at the last sample, before the limit */
    double u_ff, u_fb, u;
} Lqi;

const size_t model_state_size = sizeof(Lqi);

/* lqi.feedforward_row: b.b non-zero with a finite inverse, the rows finite. */
static int feedforward_row(Lqi *law, double a[3][3], const double b[3], Message *message)
{
    char b_text[128], bb_text[40], row_text[128], rows[3][128], a_text[400];
    double bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];
    format_tuple(b_text, sizeof b_text, b, 3);
    if (!(bb != 0.0 && isfinite(bb) && isfinite(1.0 / bb))) {
        format_real(bb_text, sizeof bb_text, bb);
        return fail(message, "B.B = %s (B = %s) must be non-zero with a finite inverse: the input must reach the "
                    "plane for the feedforward b.(dx_r - A x_r) / (b.b)", bb_text, b_text);
    }
    double inverse = 1.0 / bb;
    int finite = 1;
    for (int j = 0; j < 3; j++) {
        double sum = 0.0;
        for (int i = 0; i < 3; i++)
            sum += b[i] * a[i][j];
        law->row_dx[j] = b[j] * inverse;
        law->row_x[j] = inverse * sum;
        finite = finite && isfinite(law->row_dx[j]) && isfinite(law->row_x[j]);
    }
    if (!finite) {
        format_tuple(row_text, sizeof row_text, law->row_x, 3);
        for (int i = 0; i < 3; i++)
            format_tuple(rows[i], sizeof rows[i], a[i], 3);
        snprintf(a_text, sizeof a_text, "(%s, %s, %s)", rows[0], rows[1], rows[2]);
        return fail(message, "B^T A / (B.B) = %s (A = %s, B = %s) is not finite: A or B too large", row_text, a_text,
                    b_text);
    }
    return 0;
}

int model_build(void *state, const Values *p, Message *message)
{
    Lqi *law = state;
    const fmi2ValueReference a_vr[3][3] = {{VR_A11, VR_A12, VR_A13}, {VR_A21, VR_A22, VR_A23},
                                           {VR_A31, VR_A32, VR_A33}};
    double a[3][3], b[3] = {real_value(p, VR_B1), real_value(p, VR_B2), real_value(p, VR_B3)};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            a[i][j] = real_value(p, a_vr[i][j]);
    if (feedforward_row(law, a, b, message))
        return 1;
    law->kx[0] = real_value(p, VR_Kx1);
    law->kx[1] = real_value(p, VR_Kx2);
    law->kx[2] = real_value(p, VR_Kx3);
    law->ki = real_value(p, VR_Ki);
    law->limited = boolean_value(p, VR_u_saturation);
    law->u_limit = real_value(p, VR_u_limit);
    law->xi = law->error = law->demand = law->u_ff = law->u_fb = law->u = 0.0;
    return 0;
}

static void sample(Lqi *law, const double *in, double *outputs)
{
    const double *f = law->row_dx, *g = law->row_x, *k = law->kx;
    double e3 = in[2] - in[5];
    law->u_ff = f[0] * in[6] + f[1] * in[7] + f[2] * in[8] - (g[0] * in[3] + g[1] * in[4] + g[2] * in[5]);
    law->u_fb = -(k[0] * (in[0] - in[3]) + k[1] * (in[1] - in[4]) + k[2] * e3) - law->ki * law->xi;
    law->error = e3;
    double demand = law->u_ff + law->u_fb;
    law->demand = demand;
    if (law->limited) {
        double limit = law->u_limit;
        demand = demand > limit ? limit : demand < -limit ? -limit : demand;
    }
    law->u = demand;
    outputs[0] = law->u;
    outputs[1] = law->u_ff;
    outputs[2] = law->u_fb;
    outputs[3] = law->xi;
}

/* Conditional integration: the demand beyond +-limit and the integrator's push further out. */
static int winds_up(double demand, double push, double limit)
{
    return (demand > limit && push > 0.0) || (demand < -limit && push < 0.0);
}

static void advance(Lqi *law, double h)
{
    double increment = h * law->error;
    if (law->limited && winds_up(law->demand, -law->ki * increment, law->u_limit))
        return;
    law->xi += increment;
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)t0;
    (void)message;
    sample(state, inputs, outputs);
    return 0;
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)t;
    (void)message;
    advance(state, h);
    sample(state, inputs, outputs);
    return 0;
}

int model_check_state(const void *state_bytes, const void *built_bytes, const Values *values, double time,
                      Message *message)
{
    (void)time;
    const Lqi *state = state_bytes, *built = built_bytes;
    const double sample[6] = {state->xi, state->error, state->demand, state->u_ff, state->u_fb, state->u};
    if (SAME(row_dx) || SAME(row_x) || SAME(kx) || SAME(ki) || SAME(limited) || SAME(u_limit)
        || check_finite_fields(sample, 6, "(xi, error, demand, u_ff, u_fb, u)", message))
        return 1;
    double demand = state->u_ff + state->u_fb, limit = state->u_limit, u = state->demand;
    if (state->limited)
        u = u > limit ? limit : u < -limit ? -limit : u;
    if (memcmp(&demand, &state->demand, sizeof demand) != 0)
        return fail(message, "its model data demand is not u_ff + u_fb");
    if (memcmp(&u, &state->u, sizeof u) != 0)
        return fail(message, "its model data u is not the demand as the limit gives it");
    return check_output(state->u, values, VR_u, "u", message) || check_output(state->u_ff, values, VR_u_ff, "u_ff", message)
           || check_output(state->u_fb, values, VR_u_fb, "u_fb", message)
           || check_output(state->xi, values, VR_xi, "xi", message);
}
