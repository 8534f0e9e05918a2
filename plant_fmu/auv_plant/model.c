/*
 * AuvPlant: the NPS AUV II's linearised steering (v r psi, rudder) and diving (q theta z, stern plane)
 * planes, eqs. (2)-(5), with the paper's parametric uncertainty (eqs. 40, 45) and the true lumped
 * uncertainty (eqs. 10, 42): plant_fmu/auv_plant/model.py and fmu.py in C, operation for operation.
 *
 * Each plane: x' = A_p x + b_p delta + b d (A_p, b_p the perturbed plant, b the nominal input vector),
 * integrated by its zero-order-hold map driven by the fin input of the step: the command as is, clamped to
 * +-fin_limit (fin_saturation), or the exact mean angle of the fin actuator (fin_actuator.c) over the step.
 * e = (S b)^-1 S (dA x + db delta) + d with x, the fin angle and d at the end of the step.
 * Inputs delta_r, delta_s, d_y, d_z; outputs v r psi q theta z, e_y, e_z, the applied fin angles and the
 * saturation flags.
 */
#include <math.h>
#include <stdio.h>

#include "auv_planes.h"
#include "fin_actuator.h"
#include "fmu_variables.h"
#include "linear3.h"

typedef struct {
    LinearPlant3 plant;
    double inv_sb, s_da[3], s_db; /* the lumped uncertainty */
    int clamped;                  /* the fin is the command clamped to +-fin_limit (no actuator) */
    int has_actuator;
    double fin_limit;
    FinActuator actuator;
    double command; /* rad, held over the last step */
    double delta;   /* rad, the mean fin angle over the last step (the plane's input) */
    double d;       /* rad, the matched disturbance held over the last step */
} AuvPlane;

typedef struct {
    AuvPlane planes[2]; /* steering, diving */
} AuvPlant;

const size_t model_state_size = sizeof(AuvPlant);

/* LumpedUncertainty(surface, A, b, A_p, b_p, label). */
static int lumped(AuvPlane *plane, const double s[3], double a[3][3], const double b[3], double ap[3][3],
                  const double bp[3], const char *label, Message *message)
{
    char sb_text[40], s_text[128], b_text[128], all[200];
    double sb = s[0] * b[0] + s[1] * b[1] + s[2] * b[2];
    format_tuple(s_text, sizeof s_text, s, 3);
    if (!(sb != 0.0 && isfinite(sb) && isfinite(1.0 / sb))) {
        format_real(sb_text, sizeof sb_text, sb);
        format_tuple(b_text, sizeof b_text, b, 3);
        return fail(message, "S*b = %s for the surface %s = %s and the input b = %s: must be non-zero with a finite "
                    "inverse (the surface must see b)", sb_text, label, s_text, b_text);
    }
    plane->inv_sb = 1.0 / sb;
    double s_db = 0.0;
    for (int j = 0; j < 3; j++) {
        double sum = 0.0;
        for (int i = 0; i < 3; i++)
            sum += s[i] * (ap[i][j] - a[i][j]);
        plane->s_da[j] = sum;
    }
    for (int i = 0; i < 3; i++)
        s_db += s[i] * (bp[i] - b[i]);
    plane->s_db = s_db;
    const double values[4] = {plane->s_da[0], plane->s_da[1], plane->s_da[2], s_db};
    if (!(isfinite(values[0]) && isfinite(values[1]) && isfinite(values[2]) && isfinite(values[3]))) {
        format_tuple(all, sizeof all, values, 4);
        return fail(message, "%s (A_p - A, b_p - b) = %s: not finite, the surface %s = %s is too large", label, all,
                    label, s_text);
    }
    return 0;
}

typedef struct {
    int limited, actuated;
    double limit, rate_limit, time_constant;
} Fins;

static int plane_init(AuvPlane *plane, double a[3][3], const double b[3], double ap[3][3], const double bp[3],
                      const double s[3], const double x0[3], const Fins *fins, const char *label, Message *message)
{
    if (fins->actuated && fin_actuator_init(&plane->actuator, fins->limit, fins->rate_limit, fins->time_constant,
                                            message))
        return 1;
    linear_plant3_init(&plane->plant, (const double(*)[3])ap, bp, b, x0);
    if (lumped(plane, s, a, b, ap, bp, label, message))
        return 1;
    plane->has_actuator = fins->actuated;
    plane->clamped = fins->limited && !fins->actuated;
    plane->fin_limit = fins->limit;
    plane->command = plane->delta = plane->d = 0.0;
    return 0;
}

/* auv_planes(...)'s checks of its arguments, in its order. */
static int check_arguments(double u0, double rho, int depth_sign, double uncertainty, const Fins *fins,
                           Message *message)
{
    char shown[40];
    const char *names[2] = {"u0", "rho"};
    const double values[2] = {u0, rho};
    for (int i = 0; i < 2; i++)
        if (!(isfinite(values[i]) && values[i] > 0.0)) {
            format_real(shown, sizeof shown, values[i]);
            return fail(message, "%s = %s must be a positive finite number", names[i], shown);
        }
    if (depth_sign != 1 && depth_sign != -1)
        return fail(message, "depth_sign = %d must be +1 (z up) or -1 (z down, NED)", depth_sign);
    if (!(isfinite(uncertainty) && -1.0 < uncertainty && uncertainty < 1.0)) {
        format_real(shown, sizeof shown, uncertainty);
        return fail(message, "uncertainty = %s must lie in (-1, 1)", shown);
    }
    if (fins->limited && !(isfinite(fins->limit) && fins->limit > 0.0)) {
        format_real(shown, sizeof shown, fins->limit);
        return fail(message, "fin_limit = %s must be a positive finite angle", shown);
    }
    return 0;
}

static int all_finite(double a[3][3], const double b[3])
{
    int finite = 1;
    for (int i = 0; i < 3; i++) {
        finite = finite && isfinite(b[i]);
        for (int j = 0; j < 3; j++)
            finite = finite && isfinite(a[i][j]);
    }
    return finite;
}

int model_build(void *state, const Values *p, Message *message)
{
    AuvPlant *model = state;
    double u0 = real_value(p, VR_u0), rho = real_value(p, VR_rho), uncertainty = real_value(p, VR_uncertainty);
    int depth_sign = integer_value(p, VR_depth_sign);
    int actuated = boolean_value(p, VR_fin_actuator);
    const Fins fins = {boolean_value(p, VR_fin_saturation) || actuated, actuated, real_value(p, VR_fin_limit),
                       real_value(p, VR_fin_rate_limit), real_value(p, VR_fin_time_constant)};
    if (check_arguments(u0, rho, depth_sign, uncertainty, &fins, message))
        return 1;
    Coefficients nominal, plant;
    nominal_coefficients(&nominal);
    nominal_coefficients(&plant);
    scale_by_uncertainty(&plant, uncertainty, (unsigned)integer_value(p, VR_uncertainty_seed));
    double a_y[3][3], b_y[3], a_z[3][3], b_z[3], ap_y[3][3], bp_y[3], ap_z[3][3], bp_z[3];
    steering_matrices(u0, rho, &nominal, a_y, b_y);
    diving_matrices(u0, rho, depth_sign, &nominal, a_z, b_z);
    steering_matrices(u0, rho, &plant, ap_y, bp_y);
    diving_matrices(u0, rho, depth_sign, &plant, ap_z, bp_z);
    if (!(all_finite(a_y, b_y) && all_finite(a_z, b_z) && all_finite(ap_y, bp_y) && all_finite(ap_z, bp_z))) {
        char u0_text[40], rho_text[40];
        format_real(u0_text, sizeof u0_text, u0);
        format_real(rho_text, sizeof rho_text, rho);
        return fail(message, "u0 = %s, rho = %s: the plane matrices overflow floating point", u0_text, rho_text);
    }
    const double s_y[3] = {real_value(p, VR_S_y1), real_value(p, VR_S_y2), real_value(p, VR_S_y3)};
    const double s_z[3] = {real_value(p, VR_S_z1), real_value(p, VR_S_z2), real_value(p, VR_S_z3)};
    const double x0_y[3] = {real_value(p, VR_v_0), real_value(p, VR_r_0), real_value(p, VR_psi_0)};
    const double x0_z[3] = {real_value(p, VR_q_0), real_value(p, VR_theta_0), real_value(p, VR_z_0)};
    return plane_init(&model->planes[0], a_y, b_y, ap_y, bp_y, s_y, x0_y, &fins, "S_y", message)
           || plane_init(&model->planes[1], a_z, b_z, ap_z, bp_z, s_z, x0_z, &fins, "S_z", message);
}

/* The fin angle the plant sees without actuator: the command, clamped if a limit is set. */
static double applied(const AuvPlane *plane, double command)
{
    if (!plane->clamped)
        return command;
    double limit = plane->fin_limit;
    return command > limit ? limit : command < -limit ? -limit : command;
}

static double fin_now(const AuvPlane *plane) { return plane->has_actuator ? plane->actuator.angle : plane->delta; }

static double saturated(const AuvPlane *plane)
{
    int limited = plane->clamped || plane->has_actuator;
    double limit = plane->has_actuator ? plane->actuator.limit : plane->fin_limit;
    return limited && fabs(plane->command) >= limit ? 1.0 : 0.0;
}

static double lumped_value(const AuvPlane *plane)
{
    const double *s = plane->s_da, *x = plane->plant.x;
    return plane->inv_sb * (s[0] * x[0] + s[1] * x[1] + s[2] * x[2] + plane->s_db * fin_now(plane)) + plane->d;
}

static void write_outputs(const AuvPlant *model, double *outputs)
{
    const AuvPlane *steering = &model->planes[0], *diving = &model->planes[1];
    for (int i = 0; i < 3; i++) {
        outputs[i] = steering->plant.x[i];
        outputs[3 + i] = diving->plant.x[i];
    }
    outputs[6] = lumped_value(steering);
    outputs[7] = lumped_value(diving);
    outputs[8] = steering->delta;
    outputs[9] = diving->delta;
    outputs[10] = saturated(steering);
    outputs[11] = saturated(diving);
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)t0;
    (void)message;
    AuvPlant *model = state;
    for (int i = 0; i < 2; i++) {
        AuvPlane *plane = &model->planes[i];
        plane->command = inputs[i];
        plane->delta = plane->has_actuator ? plane->actuator.angle : applied(plane, inputs[i]);
        plane->d = inputs[2 + i];
    }
    write_outputs(model, outputs);
    return 0;
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)t;
    AuvPlant *model = state;
    for (int i = 0; i < 2; i++) {
        AuvPlane *plane = &model->planes[i];
        plane->command = inputs[i];
        plane->delta = plane->has_actuator ? fin_actuator_step(&plane->actuator, inputs[i], h)
                                           : applied(plane, inputs[i]);
        plane->d = inputs[2 + i];
        if (linear_plant3_step(&plane->plant, plane->delta, plane->d, h, message))
            return 1;
    }
    write_outputs(model, outputs);
    return 0;
}

static int plane_check(const AuvPlane *state, const AuvPlane *built, const char *label, Message *message)
{
    char name[200];
    snprintf(name, sizeof name, "%s.plant", label);
    if (linear_plant3_check(&state->plant, &built->plant, name, message) || SAME(inv_sb) || SAME(s_da)
        || SAME(s_db) || SAME(clamped) || SAME(has_actuator) || SAME(fin_limit))
        return 1;
    snprintf(name, sizeof name, "%s.actuator", label);
    if (state->has_actuator ? fin_actuator_check(&state->actuator, &built->actuator, name, message)
                            : SAME(actuator))
        return 1;
    const double held[3] = {state->command, state->delta, state->d};
    snprintf(name, sizeof name, "%s (command, delta, d)", label);
    if (check_finite_fields(held, 3, name, message))
        return 1;
    snprintf(name, sizeof name, "%s.delta", label);
    if (state->has_actuator)
        return check_within(state->delta, -state->actuator.limit, state->actuator.limit, name, message);
    if (state->clamped)
        return check_within(state->delta, -state->fin_limit, state->fin_limit, name, message);
    return 0;
}

int model_check_state(const void *state, const void *built, const Values *values, double time, Message *message)
{
    (void)time;
    const AuvPlant *model = state, *reference = built;
    const fmi2ValueReference outputs[2][3] = {{VR_v, VR_r, VR_psi}, {VR_q, VR_theta, VR_z}};
    const fmi2ValueReference applied[2] = {VR_delta_r_applied, VR_delta_s_applied};
    const char *labels[2] = {"planes[0]", "planes[1]"};
    char name[200];
    for (int i = 0; i < 2; i++) {
        const AuvPlane *plane = &model->planes[i];
        if (plane_check(plane, &reference->planes[i], labels[i], message))
            return 1;
        for (int k = 0; k < 3; k++) {
            snprintf(name, sizeof name, "%s.plant.x[%d]", labels[i], k);
            if (check_output(plane->plant.x[k], values, outputs[i][k], name, message))
                return 1;
        }
        snprintf(name, sizeof name, "%s.delta", labels[i]);
        if (check_output(plane->delta, values, applied[i], name, message))
            return 1;
    }
    return 0;
}
