/*
 * Observer-based sliding-mode control laws, eqs. (12)-(31): controller_fmu/common/sliding_mode.py in C (see
 * sliding_mode.h), operation for operation so that the numbers are bit-identical.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_variables.h"
#include "sliding_mode.h"

static double sign(double value) { return value > 0.0 ? 1.0 : value < 0.0 ? -1.0 : 0.0; }

/* True if a change of the demand pushes it further beyond the limit it is already beyond. */
static int winds_up(double outward, double change) { return outward * change > 0.0; }

double domain_factor(const char *domain, double sb)
{
    if (strcmp(domain, "sigma") == 0)
        return 1.0 / sb;
    if (strcmp(domain, "input") == 0)
        return sign(sb);
    return 1.0; /* "printed" (the parameter check admits these three) */
}

int sliding_mode_build(SlidingMode *smc, const Values *p, Message *message)
{
    const fmi2ValueReference a_vr[3][3] = {{VR_A11, VR_A12, VR_A13}, {VR_A21, VR_A22, VR_A23},
                                           {VR_A31, VR_A32, VR_A33}};
    double a[3][3], b[3] = {real_value(p, VR_B1), real_value(p, VR_B2), real_value(p, VR_B3)};
    char s_text[128], b_text[128], sa_text[128], a_text[400], rows[3][128], sb_text[40];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            a[i][j] = real_value(p, a_vr[i][j]);
    double *s = smc->s;
    s[0] = real_value(p, VR_S1);
    s[1] = real_value(p, VR_S2);
    s[2] = real_value(p, VR_S3);
    smc->k = real_value(p, VR_K);
    smc->sb = s[0] * b[0] + s[1] * b[1] + s[2] * b[2];
    if (!(smc->sb != 0.0 && isfinite(smc->sb) && isfinite(1.0 / smc->sb))) {
        format_real(sb_text, sizeof sb_text, smc->sb);
        format_tuple(s_text, sizeof s_text, s, 3);
        format_tuple(b_text, sizeof b_text, b, 3);
        return fail(message, "S*B = %s (S = %s, B = %s) must be non-zero with a finite inverse: else the sliding "
                    "surface does not see the input, (S B)^-1 in eq. (16) is singular", sb_text, s_text, b_text);
    }
    smc->inv_sb = 1.0 / smc->sb;
    for (int j = 0; j < 3; j++) {
        double sum = 0.0; /* Python's sum(s[i] * a[i][j] for i in range(3)) */
        for (int i = 0; i < 3; i++)
            sum += s[i] * a[i][j];
        smc->sa[j] = sum;
    }
    if (!(isfinite(smc->sa[0]) && isfinite(smc->sa[1]) && isfinite(smc->sa[2]))) {
        format_tuple(sa_text, sizeof sa_text, smc->sa, 3);
        format_tuple(s_text, sizeof s_text, s, 3);
        for (int i = 0; i < 3; i++)
            format_tuple(rows[i], sizeof rows[i], a[i], 3);
        snprintf(a_text, sizeof a_text, "(%s, %s, %s)", rows[0], rows[1], rows[2]);
        return fail(message, "S A = %s (S = %s, A = %s) is not finite: A or S too large", sa_text, s_text, a_text);
    }
    smc->limited = boolean_value(p, VR_u_saturation);
    smc->u_limit = real_value(p, VR_u_limit);
    smc->anti_windup = boolean_value(p, VR_anti_windup);
    smc->integral_gain = real_value(p, VR_integral_gain);
    smc->xi = smc->error = 0.0;
    smc->sigma = smc->u_eq = smc->u_n = smc->e_hat = smc->u = smc->demand = 0.0;
    return 0;
}

void sign_do_build(Observer *observer, double k1, const char *domain, double sb)
{
    observer->kind = OBSERVER_SIGN_DO;
    observer->k1 = k1;
    observer->factor = domain_factor(domain, sb);
}

int ude_build(Observer *observer, double tau, double k2, double sb, Message *message)
{
    observer->kind = OBSERVER_UDE;
    observer->gain = 1.0 / (sb * tau);
    if (!isfinite(observer->gain)) {
        char gain[40], sb_text[40], tau_text[40];
        format_real(gain, sizeof gain, observer->gain);
        format_real(sb_text, sizeof sb_text, sb);
        format_real(tau_text, sizeof tau_text, tau);
        return fail(message, "1/(S B tau) = %s with S*B = %s, tau = %s is not finite: tau too small", gain, sb_text,
                    tau_text);
    }
    observer->k2 = k2;
    observer->integral = 0.0;
    return 0;
}

int sta_build(Observer *observer, double k3, double k4, const char *domain, double sb, const char *discretisation,
              Message *message)
{
    observer->kind = OBSERVER_STA;
    observer->implicit = strcmp(discretisation, "implicit") == 0;
    if (observer->implicit && strcmp(domain, "sigma") != 0)
        return fail(message, "discretisation = 'implicit' needs gain_domain = 'sigma', not '%s': the implicit step "
                    "solves sigma' = -K sigma + S B e + w, the sigma reading u_n = w / (S B)", domain);
    observer->k3 = k3;
    observer->k4 = k4;
    observer->factor = domain_factor(domain, sb);
    observer->v = observer->selection = observer->h = 0.0;
    return 0;
}

/* One implicit super-twisting step (laws.implicit_sta_step): w_k, and the selection g_k of Sgn. */
static double implicit_sta_step(double sigma, double v, double h, double k1, double k2, double *selection)
{
    double b = sigma + h * v;
    double cell = h * h * k2;
    if (fabs(b) <= cell) {
        *selection = cell > 0.0 ? b / cell : 0.0;
        return v - b / h;
    }
    double s = sign(b);
    double excess = fabs(b) - cell;
    double r = 2.0 * excess / (h * k1 + sqrt(pow(h * k1, 2.0) + 4.0 * excess));
    *selection = s;
    return -k1 * r * s + v - h * k2 * s;
}

static double observer_u_n(Observer *o, double sigma)
{
    switch (o->kind) {
    case OBSERVER_SIGN_DO: /* (21) */
        return -o->factor * o->k1 * sign(sigma);
    case OBSERVER_UDE: /* (26) */
        return -o->gain * (sigma + o->k2 * o->integral);
    default: /* STA, (31) */
        if (o->implicit && o->h > 0.0)
            return o->factor * implicit_sta_step(sigma, o->v, o->h, o->k3, o->k4, &o->selection);
        o->selection = sign(sigma);
        return o->factor * (-o->k3 * sqrt(fabs(sigma)) * sign(sigma) + o->v);
    }
}

/* Move the observer's integrator over the step h after the sample of sigma, unless that winds up. */
static void observer_advance(Observer *o, double sigma, double h, double outward)
{
    if (o->kind == OBSERVER_UDE) {
        double increment = h * sigma;
        if (!winds_up(outward, -o->gain * o->k2 * increment))
            o->integral += increment;
    } else if (o->kind == OBSERVER_STA) {
        double decrement = h * o->k4 * (o->implicit ? o->selection : sign(sigma));
        if (!winds_up(outward, -o->factor * decrement))
            o->v -= decrement;
        o->h = h;
    }
}

static void update(SlidingMode *smc, const double *in)
{
    const double *s = smc->s, *sa = smc->sa;
    double s_i = smc->integral_gain;
    double sigma = s[0] * (in[0] - in[3]) + s[1] * (in[1] - in[4]) + s[2] * (in[2] - in[5]); /* (12) */
    if (s_i != 0.0)
        sigma += s_i * smc->xi; /* the integral surface */
    smc->sigma = sigma;
    double bracket = sa[0] * in[0] + sa[1] * in[1] + sa[2] * in[2] + smc->k * sigma
                     - (s[0] * in[6] + s[1] * in[7] + s[2] * in[8]);
    if (s_i != 0.0) {
        smc->error = in[2] - in[5];
        bracket += s_i * smc->error; /* d/dt of S_I xi */
    }
    smc->u_eq = -smc->inv_sb * bracket; /* (16) */
    double u_n = observer_u_n(&smc->observer, sigma);
    smc->u_n = u_n;
    smc->e_hat = -u_n; /* (17) */
    double u = smc->demand = smc->u_eq + u_n; /* (14) */
    if (smc->limited) {
        double limit = smc->u_limit;
        u = u > limit ? limit : u < -limit ? -limit : u;
    }
    smc->u = u;
}

/* +1 or -1 while the last raw demand is beyond +u_limit or -u_limit and anti-windup is on, else 0. */
static double outward(const SlidingMode *smc)
{
    if (!smc->limited || !smc->anti_windup)
        return 0.0;
    double limit = smc->u_limit, demand = smc->demand;
    return demand > limit ? 1.0 : demand < -limit ? -1.0 : 0.0;
}

static void sample(SlidingMode *smc, const double *inputs, double *outputs)
{
    update(smc, inputs);
    outputs[0] = smc->u;
    outputs[1] = smc->u_eq;
    outputs[2] = smc->u_n;
    outputs[3] = smc->sigma;
    outputs[4] = smc->e_hat;
}

int sliding_mode_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)t0;
    (void)message;
    sample(state, inputs, outputs);
    return 0;
}

int sliding_mode_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)t;
    (void)message;
    SlidingMode *smc = state;
    double out = outward(smc);
    observer_advance(&smc->observer, smc->sigma, h, out);
    if (smc->integral_gain != 0.0) {
        double increment = h * smc->error;
        if (!winds_up(out, -smc->inv_sb * smc->k * smc->integral_gain * increment))
            smc->xi += increment;
    }
    sample(smc, inputs, outputs);
    return 0;
}

/* u as the limit gives it from the demand. */
static double limited_demand(const SlidingMode *smc, double demand)
{
    if (!smc->limited)
        return demand;
    return demand > smc->u_limit ? smc->u_limit : demand < -smc->u_limit ? -smc->u_limit : demand;
}

static int check_sample(const SlidingMode *state, const Values *values, Message *message)
{
    const double sample[6] = {state->sigma, state->u_eq, state->u_n, state->e_hat, state->u, state->demand};
    if (check_finite_fields(sample, 6, "(sigma, u_eq, u_n, e_hat, u, demand)", message))
        return 1;
    double e_hat = -state->u_n, demand = state->u_eq + state->u_n, u = limited_demand(state, state->demand);
    if (memcmp(&e_hat, &state->e_hat, sizeof e_hat) != 0)
        return fail(message, "its model data e_hat is not -u_n (eq. 17)");
    if (memcmp(&demand, &state->demand, sizeof demand) != 0)
        return fail(message, "its model data demand is not u_eq + u_n (eq. 14)");
    if (memcmp(&u, &state->u, sizeof u) != 0)
        return fail(message, "its model data u is not the demand as the limit gives it");
    return check_output(state->u, values, VR_u, "u", message) || check_output(state->u_eq, values, VR_u_eq, "u_eq", message)
           || check_output(state->u_n, values, VR_u_n, "u_n", message)
           || check_output(state->sigma, values, VR_sigma, "sigma", message)
           || check_output(state->e_hat, values, VR_e_hat, "e_hat", message);
}

int sliding_mode_check_state(const SlidingMode *state, const SlidingMode *built, const Values *values,
                             Message *message)
{
    const Observer *o = &state->observer;
    if (SAME(s) || SAME(sb) || SAME(inv_sb) || SAME(sa) || SAME(k) || SAME(limited) || SAME(u_limit)
        || SAME(anti_windup) || SAME(integral_gain) || SAME(observer.kind) || SAME(observer.factor) || SAME(observer.k1)
        || SAME(observer.gain) || SAME(observer.k2) || SAME(observer.k3) || SAME(observer.k4)
        || SAME(observer.implicit) || check_sample(state, values, message))
        return 1;
    if (o->kind != OBSERVER_UDE && SAME(observer.integral))
        return 1;
    if (state->integral_gain == 0.0 && (SAME(xi) || SAME(error)))
        return 1;
    if (o->kind != OBSERVER_STA && (SAME(observer.v) || SAME(observer.selection) || SAME(observer.h)))
        return 1;
    return check_finite_field(state->xi, "xi", message) || check_finite_field(state->error, "error", message)
           || check_finite_field(o->integral, "observer.integral", message)
           || check_finite_field(o->v, "observer.v", message)
           || check_within(o->selection, -1.0, 1.0, "observer.selection", message)
           || check_within(o->h, 0.0, INFINITY, "observer.h", message);
}

