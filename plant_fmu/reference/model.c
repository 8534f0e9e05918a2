/*
 * Reference: x_r and dx_r/dt of the steering and diving planes from a heading and a depth signal,
 * plant_fmu/reference/model.py and fmu.py in C, operation for operation.
 *
 * A signal y(t) gives y and its first three derivatives:
 *   constant       y = offset
 *   steps          offset + amplitude * square wave switching at start_time and every period after it,
 *                  each switch through 1/(tau s + 1)^3 in closed form
 *   sine           offset + amplitude sin(omega t + phase)
 *   steps_limited  each switch the time-optimal seven-segment transition within the rate, acceleration
 *                  and jerk limits (Nguyen, Ng & Chen 2008), piecewise cubic in closed form
 * The plane references are trajectories of the nominal planes (eqs. 2-5):
 *   steering x_r = [v_r, psi', psi],      dx_r = [v_r', psi'', psi']
 *   diving   x_r = [z''/c, z'/c, z],      dx_r = [z'''/c, z''/c, z'],  c = depth_sign u0
 * with v_r the sway response v' = p v + q1 r + q2 r' (the rudder eliminated from eq. 3) to the heading.
 * Outputs v_r r_r psi_r dv_r dr_r dpsi_r q_r theta_r z_r dq_r dtheta_r dz_r at the end of each step.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "auv_planes.h"
#include "fmu_variables.h"

#define SETTLED 60.0             /* a response older than 60 time constants has settled to rounding */
#define SWITCH_TIME_TOLERANCE 1e-9 /* s: a time this close before a switch is at it (model.py) */
#define MAX_RECENT_SWITCHES 100  /* 'steps': switches summed per call at most */
#define SHORTEST_PERIOD 0.6      /* SETTLED / MAX_RECENT_SWITCHES */
#define MAX_KNOTS 7
#define MAX_SWITCHES 4611686018427387904.0 /* 2^62: a signal's switches are counted in a long long */

typedef enum { MODE_CONSTANT, MODE_STEPS, MODE_SINE, MODE_STEPS_LIMITED } SignalMode;

typedef struct {
    double start, jerk, y, dy, ddy; /* at the start of the segment */
} Knot;

typedef struct {
    double height;
    Knot knots[MAX_KNOTS];
    int knot_count;
    double duration;
} LimitedTransition;

typedef struct {
    SignalMode mode;
    double offset, amplitude, start_time, period, tau, omega, phase;
    LimitedTransition transition; /* 'steps_limited' */
} Signal;

typedef struct {
    double p, q1, q2;
    double sine_real, sine_imaginary; /* G of a 'sine' heading */
    double j_at_knots[MAX_KNOTS + 1]; /* J of a 'steps_limited' heading at its knots and its end */
} SwayDynamics;

typedef struct {
    Signal heading, depth;
    SwayDynamics sway;
    double u0;
    int depth_sign;
} Reference;

const size_t model_state_size = sizeof(Reference);

static double python_max(double a, double b) { return b > a ? b : a; }

/* (phi1, phi2, phi3)(x), the exponential-integrator functions, by their series where |x| < 1/2. */
static void phi(double x, double out[3])
{
    if (fabs(x) < 0.5) {
        double phi1 = 0.0, phi2 = 0.0, phi3 = 0.0, term = 1.0;
        for (int n = 0; n < 18; n++) {
            phi1 += term / (double)(n + 1);
            phi2 += term / (double)((n + 1) * (n + 2));
            phi3 += term / (double)((n + 1) * (n + 2) * (n + 3));
            term *= x / (double)(n + 1);
        }
        out[0] = phi1, out[1] = phi2, out[2] = phi3;
        return;
    }
    double phi1 = expm1(x) / x;
    double phi2 = (phi1 - 1.0) / x;
    out[0] = phi1, out[1] = phi2, out[2] = (phi2 - 0.5) / x;
}

/* -- the jerk-limited transition ------------------------------------------------------------------ */
static void peaks(double height, double rate, double acceleration, double jerk, double *peak_acceleration,
                  double *peak_rate)
{
    double a = rate * jerk >= acceleration * acceleration ? acceleration : sqrt(rate * jerk);
    if (rate * (rate / a + a / jerk) <= height) {
        *peak_acceleration = a, *peak_rate = rate;
        return;
    }
    double ramp = acceleration * acceleration / jerk;
    double v = 2.0 * acceleration * height / (ramp + sqrt(ramp * ramp + 4.0 * acceleration * height));
    if (v >= ramp) {
        *peak_acceleration = acceleration, *peak_rate = v;
        return;
    }
    a = pow(0.5 * height * jerk * jerk, 1.0 / 3.0);
    *peak_acceleration = a, *peak_rate = a * a / jerk;
}

static void limited_transition(LimitedTransition *tr, double height, double rate, double acceleration, double jerk)
{
    tr->height = height;
    tr->knot_count = 0;
    tr->duration = 0.0;
    if (height == 0.0)
        return;
    double peak_acceleration, peak_rate;
    peaks(height, rate, acceleration, jerk, &peak_acceleration, &peak_rate);
    double t_jerk = peak_acceleration / jerk;
    double t_held = python_max(0.0, peak_rate / peak_acceleration - t_jerk);
    double t_cruise = python_max(0.0, height / peak_rate - (t_jerk + peak_rate / peak_acceleration));
    const double durations[7] = {t_jerk, t_held, t_jerk, t_cruise, t_jerk, t_held, t_jerk};
    const double jerks[7] = {jerk, 0.0, -jerk, 0.0, -jerk, 0.0, jerk};
    double t = 0.0, y = 0.0, dy = 0.0, ddy = 0.0;
    for (int i = 0; i < 7; i++) {
        double duration = durations[i], j = jerks[i];
        if (duration > 0.0) {
            tr->knots[tr->knot_count++] = (Knot){t, j, y, dy, ddy};
            y += duration * (dy + duration * (0.5 * ddy + duration * j / 6.0));
            dy += duration * (ddy + 0.5 * duration * j);
            ddy += duration * j;
            t += duration;
        }
    }
    tr->duration = t;
}

static void transition_at(const LimitedTransition *tr, double s, double out[4])
{
    out[0] = out[1] = out[2] = out[3] = 0.0;
    if (s < 0.0) {
        out[0] = 0.0;
        return;
    }
    if (s >= tr->duration) {
        out[0] = tr->height;
        return;
    }
    for (int k = tr->knot_count - 1; k >= 0; k--) {
        const Knot *knot = &tr->knots[k];
        if (s >= knot->start) {
            double u = s - knot->start, j = knot->jerk;
            out[0] = knot->y + u * (knot->dy + u * (0.5 * knot->ddy + u * j / 6.0));
            out[1] = knot->dy + u * (knot->ddy + 0.5 * u * j);
            out[2] = knot->ddy + u * j;
            out[3] = j;
            return;
        }
    }
}

/* -- signals ---------------------------------------------------------------------------------------- */
static int check_limit(const char *label, double value, Message *message)
{
    char shown[40];
    if (isfinite(value) && value > 0.0)
        return 0;
    format_real(shown, sizeof shown, value);
    return fail(message, "%s = %s must be positive and finite (0 < %s < inf)", label, shown, label);
}

static int check_period(const Signal *signal, const char *name, double settled_time, const char *explanation,
                        Message *message)
{
    char shown[40];
    double shortest = settled_time / MAX_RECENT_SWITCHES;
    if (!(0.0 < signal->period && signal->period < shortest))
        return 0;
    format_real(shown, sizeof shown, signal->period);
    return fail(message, "%s_period = %s must be 0 (a single step) or at least %.6g s (%s)", name, shown, shortest,
                explanation);
}

static int limited(Signal *signal, const char *name, double rate, double acceleration, double jerk_time,
                   Message *message)
{
    char label[200], shown[40], height[40];
    const char *keys[3] = {"rate_limit", "acceleration_limit", "jerk_time"};
    const double values[3] = {rate, acceleration, jerk_time};
    for (int i = 0; i < 3; i++) {
        snprintf(label, sizeof label, "%s_%s", name, keys[i]);
        if (check_limit(label, values[i], message))
            return 1;
    }
    snprintf(label, sizeof label, "the jerk limit %s_acceleration_limit / %s_jerk_time", name, name);
    if (check_limit(label, acceleration / jerk_time, message))
        return 1;
    limited_transition(&signal->transition, fabs(signal->amplitude), rate, acceleration, acceleration / jerk_time);
    double duration = signal->transition.duration;
    if (!isfinite(duration)) {
        format_real(shown, sizeof shown, signal->amplitude);
        return fail(message, "%s_amplitude = %s: its transition within the limits lasts longer than floating point "
                    "counts", name, shown);
    }
    if (0.0 < signal->period && signal->period < duration) {
        format_real(shown, sizeof shown, signal->period);
        format_real(height, sizeof height, fabs(signal->amplitude));
        return fail(message, "%s_period = %s must be 0 (a single step) or at least %.6g s, the duration of one "
                    "transition of %s within the rate, acceleration and jerk limits (a switch waits for the last one)",
                    name, shown, duration, height);
    }
    return 0;
}

/* The parameters <name>_<key> of one signal, as fmu.py passes them to Signal. */
typedef struct {
    fmi2ValueReference mode, offset, amplitude, start_time, period, tau, omega, phase, rate_limit,
        acceleration_limit, jerk_time;
} SignalReferences;

static const SignalReferences HEADING = {VR_heading_mode, VR_heading_offset, VR_heading_amplitude,
                                         VR_heading_start_time, VR_heading_period, VR_heading_tau, VR_heading_omega,
                                         VR_heading_phase, VR_heading_rate_limit, VR_heading_acceleration_limit,
                                         VR_heading_jerk_time};
static const SignalReferences DEPTH = {VR_depth_mode, VR_depth_offset, VR_depth_amplitude, VR_depth_start_time,
                                       VR_depth_period, VR_depth_tau, VR_depth_omega, VR_depth_phase,
                                       VR_depth_rate_limit, VR_depth_acceleration_limit, VR_depth_jerk_time};

static int signal_init(Signal *signal, const Values *p, const SignalReferences *vr, const char *name,
                       Message *message)
{
    char shown[40], explanation[300];
    const char *mode = string_value(p, vr->mode);
    signal->mode = strcmp(mode, "constant") == 0 ? MODE_CONSTANT : strcmp(mode, "steps") == 0 ? MODE_STEPS
                   : strcmp(mode, "sine") == 0 ? MODE_SINE : MODE_STEPS_LIMITED;
    signal->offset = real_value(p, vr->offset);
    signal->amplitude = real_value(p, vr->amplitude);
    signal->start_time = real_value(p, vr->start_time);
    signal->period = real_value(p, vr->period);
    signal->tau = real_value(p, vr->tau);
    signal->omega = real_value(p, vr->omega);
    signal->phase = real_value(p, vr->phase);
    int steps = signal->mode == MODE_STEPS || signal->mode == MODE_STEPS_LIMITED;
    if (signal->mode == MODE_STEPS && !(signal->tau > 0.0)) {
        format_real(shown, sizeof shown, signal->tau);
        return fail(message, "filter time constant tau = %s must be positive", shown);
    }
    if (steps && !(signal->period >= 0.0)) {
        format_real(shown, sizeof shown, signal->period);
        return fail(message, "step period = %s must not be negative", shown);
    }
    memset(&signal->transition, 0, sizeof signal->transition);
    if (signal->mode == MODE_STEPS) {
        format_real(shown, sizeof shown, signal->tau);
        snprintf(explanation, sizeof explanation, "%g time constants of 1/(tau s + 1)^3, %s_tau = %s s",
                 SHORTEST_PERIOD, name, shown);
        if (check_period(signal, name, SETTLED * signal->tau, explanation, message))
            return 1;
    }
    if (signal->mode == MODE_STEPS_LIMITED)
        return limited(signal, name, real_value(p, vr->rate_limit), real_value(p, vr->acceleration_limit),
                       real_value(p, vr->jerk_time), message);
    return 0;
}

/* The number of switches up to t and the first of those younger than settled_time (Signal.switches, whose
 * counts are Python integers): 0, or 1 with the message where t is so far past the start that the count
 * would pass MAX_SWITCHES. The counts are integers, so that a loop over switches always ends. A switch
 * within SWITCH_TIME_TOLERANCE after t counts, at age 0 (switch_age). */
static int switches(const Signal *signal, double t, double settled_time, long long *count, long long *oldest,
                    Message *message)
{
    *count = *oldest = 0;
    if (t < signal->start_time - SWITCH_TIME_TOLERANCE)
        return 0;
    if (!(signal->period > 0.0)) {
        *count = 1;
        return 0;
    }
    double periods = floor((t + SWITCH_TIME_TOLERANCE - signal->start_time) / signal->period);
    if (!(periods < MAX_SWITCHES)) {
        char shown_t[40], shown_period[40];
        format_real(shown_t, sizeof shown_t, t);
        format_real(shown_period, sizeof shown_period, signal->period);
        return fail(message, "t = %s is %.3g periods of %s s past the first switch: at most 2^62 switches are "
                    "counted", shown_t, periods, shown_period);
    }
    *count = (long long)periods + 1;
    long long recent = (long long)ceil(settled_time / signal->period); /* <= MAX_RECENT_SWITCHES: check_period */
    *oldest = *count - 1 - recent > 0 ? *count - 1 - recent : 0;
    return 0;
}

static double switch_sign(long long k) { return k % 2 == 0 ? 1.0 : -1.0; }

static double switch_age(const Signal *signal, double t, long long k)
{
    return python_max(0.0, t - (signal->start_time + (double)k * signal->period));
}

static double direction(const Signal *signal, double sign)
{
    return signal->amplitude >= 0.0 ? sign : -sign;
}

static int limited_steps(const Signal *signal, double t, double out[4], Message *message)
{
    long long oldest, count;
    if (switches(signal, t, 0.0, &count, &oldest, message))
        return 1;
    if (count == 0) {
        out[0] = signal->offset, out[1] = out[2] = out[3] = 0.0;
        return 0;
    }
    long long last = count - 1;
    double y[4];
    transition_at(&signal->transition, switch_age(signal, t, last), y);
    double way = direction(signal, switch_sign(last));
    out[0] = signal->offset + signal->amplitude * (double)(last % 2) + way * y[0];
    out[1] = way * y[1], out[2] = way * y[2], out[3] = way * y[3];
    return 0;
}

static int smoothed_steps(const Signal *signal, double t, double out[4], Message *message)
{
    long long oldest, count;
    if (switches(signal, t, SETTLED * signal->tau, &count, &oldest, message))
        return 1;
    double a = 1.0 / signal->tau;
    double a3 = a * a * a;
    double y = (double)(count % 2), dy = 0.0, ddy = 0.0, dddy = 0.0;
    for (long long k = oldest; k < count; k++) {
        double sign = switch_sign(k), s = switch_age(signal, t, k);
        double decay = exp(-a * s);
        double a_s = a * s;
        y -= sign * decay * (1.0 + a_s + 0.5 * a_s * a_s);
        dy += sign * a * decay * 0.5 * a_s * a_s;
        ddy += sign * a3 * decay * (s - 0.5 * a * s * s);
        dddy += sign * a3 * decay * (1.0 - 2.0 * a_s + 0.5 * a_s * a_s);
    }
    double amp = signal->amplitude;
    out[0] = signal->offset + amp * y, out[1] = amp * dy, out[2] = amp * ddy, out[3] = amp * dddy;
    return 0;
}

static int derivatives(const Signal *signal, double t, double out[4], Message *message)
{
    if (signal->mode == MODE_CONSTANT) {
        out[0] = signal->offset, out[1] = out[2] = out[3] = 0.0;
        return 0;
    }
    if (signal->mode == MODE_SINE) {
        double a = signal->amplitude, w = signal->omega;
        double angle = w * t + signal->phase;
        if (isinf(angle)) { /* Python's math.sin(inf) raises: omega t overflowed */
            char shown_t[40], shown_w[40];
            format_real(shown_t, sizeof shown_t, t);
            format_real(shown_w, sizeof shown_w, w);
            return fail(message, "sin(omega t + phase) at t = %s with omega = %s: the angle overflows floating point",
                        shown_t, shown_w);
        }
        double s = sin(angle), c = cos(angle);
        out[0] = signal->offset + a * s, out[1] = a * w * c, out[2] = -a * w * w * s, out[3] = -a * w * w * w * c;
        return 0;
    }
    if (signal->mode == MODE_STEPS_LIMITED)
        return limited_steps(signal, t, out, message);
    return smoothed_steps(signal, t, out, message);
}

/* -- the sway response ------------------------------------------------------------------------------ */
static int sway_init(SwayDynamics *sway, double a[3][3], const double b[3], Message *message)
{
    if (b[1] == 0.0)
        return fail(message, "b[2] = 0: the rudder does not reach the yaw rate");
    sway->p = a[0][0] - b[0] * a[1][0] / b[1];
    sway->q1 = a[0][1] - b[0] * a[1][1] / b[1];
    sway->q2 = b[0] / b[1];
    if (!(sway->p < 0.0)) {
        char shown[40];
        format_real(shown, sizeof shown, sway->p);
        return fail(message, "sway dynamics pole p = %s is not stable: no bounded v_r", shown);
    }
    return 0;
}

static double settled_time(const SwayDynamics *sway, const Signal *heading)
{
    if (heading->mode == MODE_STEPS_LIMITED)
        return heading->transition.duration - SETTLED / sway->p;
    return SETTLED * python_max(heading->tau, -1.0 / sway->p);
}

static int check_heading(const SwayDynamics *sway, const Signal *heading, Message *message)
{
    char explanation[400], shown[40];
    if (heading->mode == MODE_STEPS) {
        format_real(shown, sizeof shown, heading->tau);
        snprintf(explanation, sizeof explanation, "%g time constants of the sway response (1/|p| = %.3g s), "
                 "heading_tau = %s s", SHORTEST_PERIOD, -1.0 / sway->p, shown);
        return check_period(heading, "heading", settled_time(sway, heading), explanation, message);
    }
    if (heading->mode == MODE_STEPS_LIMITED) {
        snprintf(explanation, sizeof explanation, "%d switches while the sway response settles: the transition's "
                 "%.6g s and %g/|p| = %.6g s, p the pole of the sway dynamics", MAX_RECENT_SWITCHES,
                 heading->transition.duration, SETTLED, -SETTLED / sway->p);
        return check_period(heading, "heading", settled_time(sway, heading), explanation, message);
    }
    return 0;
}

/* CPython's complex division (Objects/complexobject.c, _Py_c_quot): (a_re + i a_im) / (b_re + i b_im). */
static void complex_quotient(double a_re, double a_im, double b_re, double b_im, double *re, double *im)
{
    double abs_re = b_re < 0 ? -b_re : b_re, abs_im = b_im < 0 ? -b_im : b_im;
    if (abs_re >= abs_im) {
        if (abs_re == 0.0) {
            *re = *im = 0.0;
            return;
        }
        double ratio = b_im / b_re, denominator = b_re + b_im * ratio;
        *re = (a_re + a_im * ratio) / denominator;
        *im = (a_im - a_re * ratio) / denominator;
    } else if (abs_im >= abs_re) {
        double ratio = b_re / b_im, denominator = b_re * ratio + b_im;
        *re = (a_re * ratio + a_im) / denominator;
        *im = (a_im * ratio - a_re) / denominator;
    } else
        *re = *im = NAN;
}

/* G = A w (q1 + i w q2) / (i w - p), as Python's float * complex / complex computes it. */
static void sine_gain(SwayDynamics *sway, const Signal *heading)
{
    double w = heading->omega, aw = heading->amplitude * w;
    double c_re = sway->q1, c_im = w * sway->q2;
    double product_re = aw * c_re - 0.0 * c_im, product_im = aw * c_im + 0.0 * c_re; /* (aw + 0i)(c_re + i c_im) */
    complex_quotient(product_re, product_im, -sway->p, w, &sway->sine_real, &sway->sine_imaginary);
}

static double segment_integral(const SwayDynamics *sway, double j_start, double u, double rate, double acceleration,
                               double jerk)
{
    double f[3];
    phi(sway->p * u, f);
    return exp(sway->p * u) * j_start + u * (rate * f[0] + u * (acceleration * f[1] + u * jerk * f[2]));
}

static void limited_table(SwayDynamics *sway, const LimitedTransition *tr)
{
    sway->j_at_knots[0] = 0.0;
    for (int k = 0; k < tr->knot_count; k++) {
        const Knot *knot = &tr->knots[k];
        double end = k + 1 < tr->knot_count ? tr->knots[k + 1].start : tr->duration;
        sway->j_at_knots[k + 1] = segment_integral(sway, sway->j_at_knots[k], end - knot->start, knot->dy, knot->ddy,
                                                   knot->jerk);
    }
}

static double limited_switch(const SwayDynamics *sway, const LimitedTransition *tr, double s)
{
    if (s <= 0.0)
        return 0.0;
    if (s >= tr->duration)
        return (sway->q1 + sway->p * sway->q2) * exp(sway->p * (s - tr->duration)) * sway->j_at_knots[tr->knot_count];
    for (int k = tr->knot_count - 1; k >= 0; k--) {
        const Knot *knot = &tr->knots[k];
        if (s >= knot->start) {
            double u = s - knot->start;
            double j = segment_integral(sway, sway->j_at_knots[k], u, knot->dy, knot->ddy, knot->jerk);
            double r = knot->dy + u * (knot->ddy + 0.5 * u * knot->jerk);
            return sway->q2 * r + (sway->q1 + sway->p * sway->q2) * j;
        }
    }
    return 0.0; /* unreachable: the first knot is at age 0 */
}

static double smoothed_switch(const SwayDynamics *sway, double s, double a)
{
    double p = sway->p, beta = a + sway->p;
    double a_s = a * s;
    double g1 = 0.5 * a * a_s * a_s * exp(-a_s);
    double bs = beta * s, j;
    if (fabs(bs) < 1e-3)
        j = a_s * a_s * a_s * exp(-a_s) * (1.0 / 6.0 + bs / 24.0 + bs * bs / 120.0);
    else {
        double ratio = a / beta;
        j = ratio * ratio * ratio * (exp(p * s) - exp(-a_s) * (1.0 + bs + 0.5 * bs * bs));
    }
    return sway->q2 * g1 + (sway->q1 + p * sway->q2) * j;
}

/* (v_r, v_r') driven by the heading signal, whose r = psi' and r' = psi'' at t are given. */
static int sway_response(const SwayDynamics *sway, const Signal *heading, double t, double r, double dr,
                         double out[2], Message *message)
{
    double v = 0.0;
    long long oldest, count;
    if (heading->mode == MODE_SINE) {
        double angle = heading->omega * t + heading->phase;
        v = sway->sine_real * cos(angle) - sway->sine_imaginary * sin(angle);
    } else if (heading->mode == MODE_STEPS_LIMITED) {
        if (switches(heading, t, settled_time(sway, heading), &count, &oldest, message))
            return 1;
        for (long long k = oldest; k < count; k++)
            v += direction(heading, switch_sign(k)) * limited_switch(sway, &heading->transition,
                                                                     switch_age(heading, t, k));
    } else if (heading->mode == MODE_STEPS) {
        double sum = 0.0;
        if (switches(heading, t, settled_time(sway, heading), &count, &oldest, message))
            return 1;
        for (long long k = oldest; k < count; k++)
            sum += switch_sign(k) * smoothed_switch(sway, switch_age(heading, t, k), 1.0 / heading->tau);
        v = heading->amplitude * sum;
    }
    out[0] = v;
    out[1] = sway->p * v + sway->q1 * r + sway->q2 * dr;
    return 0;
}

/* -- the model -------------------------------------------------------------------------------------- */
int model_build(void *state, const Values *p, Message *message)
{
    Reference *model = state;
    double u0 = real_value(p, VR_u0), rho = real_value(p, VR_rho), a[3][3], b[3];
    Coefficients nominal;
    nominal_coefficients(&nominal);
    steering_matrices(u0, rho, &nominal, a, b);
    Message why;
    if (sway_init(&model->sway, a, b, &why)) {
        char u0_text[40], rho_text[40];
        format_real(u0_text, sizeof u0_text, u0);
        format_real(rho_text, sizeof rho_text, rho);
        return fail(message, "u0 = %s, rho = %s: %s", u0_text, rho_text, why.text);
    }
    if (signal_init(&model->heading, p, &HEADING, "heading", message)
        || signal_init(&model->depth, p, &DEPTH, "depth", message)
        || check_heading(&model->sway, &model->heading, message))
        return 1;
    if (model->heading.mode == MODE_SINE)
        sine_gain(&model->sway, &model->heading);
    if (model->heading.mode == MODE_STEPS_LIMITED)
        limited_table(&model->sway, &model->heading.transition);
    model->u0 = u0;
    model->depth_sign = integer_value(p, VR_depth_sign);
    return 0;
}

static int reference_at(const Reference *model, double t, double *outputs, Message *message)
{
    double heading[4], depth[4], sway[2];
    if (derivatives(&model->heading, t, heading, message))
        return 1;
    if (sway_response(&model->sway, &model->heading, t, heading[1], heading[2], sway, message)
        || derivatives(&model->depth, t, depth, message))
        return 1;
    double c = (double)model->depth_sign * model->u0;
    const double values[12] = {sway[0], heading[1], heading[0], sway[1], heading[2], heading[1],
                               depth[2] / c, depth[1] / c, depth[0], depth[3] / c, depth[2] / c, depth[1]};
    memcpy(outputs, values, sizeof values);
    return 0;
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)inputs;
    return reference_at(state, t0, outputs, message);
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)inputs;
    double end = t + h;
    return reference_at(state, end, outputs, message);
}

/* Each signal's mode and data are what its parameters build (the model holds nothing else), and its outputs
 * at the state's time those the state holds. */
int model_check_state(const void *state_bytes, const void *built_bytes, const Values *values, double time,
                      Message *message)
{
    const Reference *state = state_bytes, *built = built_bytes;
    static const fmi2ValueReference OUTPUTS[12] = {VR_v_r, VR_r_r, VR_psi_r, VR_dv_r, VR_dr_r, VR_dpsi_r,
                                                   VR_q_r, VR_theta_r, VR_z_r, VR_dq_r, VR_dtheta_r, VR_dz_r};
    double outputs[12];
    Message why;
    if (SAME(heading) || SAME(depth) || SAME(sway) || SAME(u0) || SAME(depth_sign))
        return 1;
    if (reference_at(state, time, outputs, &why))
        return fail(message, "its time is one the reference cannot give: %s", why.text);
    for (int i = 0; i < 12; i++)
        if (check_output(outputs[i], values, OUTPUTS[i], "the reference at the state's time", message))
            return 1;
    return 0;
}

