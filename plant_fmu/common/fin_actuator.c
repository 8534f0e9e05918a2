/*
 * The fin servo of the AUV, plant_fmu/common/fin_actuator.py in C (see fin_actuator.h):
 *     delta' = sat_R((c - delta) / T),   |delta| <= L
 * Under a command c held over a step: while |c - delta| > R T the fin ramps at R towards c, for
 * t_r = (|c - delta_0| - R T) / R; then c - delta(t) = (c - delta(t_r)) exp(-(t - t_r) / T) (with T = 0 it
 * ramps until it reaches c); the stops clip the monotone trajectory at the time it reaches +-L. The step
 * returns the exact mean angle over the step, the input of the plane's zero-order-hold map.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fin_actuator.h"

static double sign(double value) { return value > 0.0 ? 1.0 : value < 0.0 ? -1.0 : 0.0; }

static double python_min(double a, double b) { return b < a ? b : a; } /* Python's min(a, b) */

static double clip(const FinActuator *fin, double value)
{
    double limit = fin->limit;
    return value > limit ? limit : value < -limit ? -limit : value;
}

int fin_actuator_init(FinActuator *fin, double limit, double rate_limit, double time_constant, Message *message)
{
    const char *names[2] = {"fin_limit", "fin_rate_limit"};
    const double values[2] = {limit, rate_limit};
    char shown[40];
    for (int i = 0; i < 2; i++)
        if (!(isfinite(values[i]) && values[i] > 0.0)) {
            format_real(shown, sizeof shown, values[i]);
            return fail(message, "%s = %s must be positive and finite (0 < %s < inf)", names[i], shown, names[i]);
        }
    if (!(isfinite(time_constant) && time_constant >= 0.0)) {
        format_real(shown, sizeof shown, time_constant);
        return fail(message, "fin_time_constant = %s must be non-negative and finite (0 <= fin_time_constant < inf; "
                    "0: no lag)", shown);
    }
    fin->limit = limit;
    fin->rate_limit = rate_limit;
    fin->time_constant = time_constant;
    fin->ramp_band = rate_limit * time_constant;
    fin->angle = clip(fin, 0.0);
    return 0;
}

/* t_r: how long the rate limit binds for an initial gap |c - delta_0|. */
static double ramp_time(const FinActuator *fin, double gap)
{
    return gap > fin->ramp_band ? (gap - fin->ramp_band) / fin->rate_limit : 0.0;
}

/* delta(t) of the rate-limited lag from delta0 under the held command (no stops). */
static double free_angle(const FinActuator *fin, double delta0, double command, double t)
{
    double gap = fabs(command - delta0), direction = sign(command - delta0);
    double ramp = ramp_time(fin, gap);
    if (t <= ramp)
        return delta0 + direction * fin->rate_limit * t;
    if (fin->time_constant == 0.0)
        return command;
    double remaining = python_min(gap, fin->ramp_band);
    return command - direction * remaining * exp(-(t - ramp) / fin->time_constant);
}

/* int_0^t delta(s) ds of the free trajectory, in closed form. */
static double free_integral(const FinActuator *fin, double delta0, double command, double t)
{
    double gap = fabs(command - delta0), direction = sign(command - delta0);
    double ramp = ramp_time(fin, gap);
    double ramping = python_min(t, ramp);
    double integral = delta0 * ramping + 0.5 * direction * fin->rate_limit * ramping * ramping;
    double tail = t - ramping;
    if (tail > 0.0) {
        integral += command * tail;
        if (fin->time_constant > 0.0) {
            double remaining = python_min(gap, fin->ramp_band);
            integral += direction * remaining * fin->time_constant * expm1(-tail / fin->time_constant);
        }
    }
    return integral;
}

/* When the free trajectory reaches level, strictly between delta0 and the command (or at delta0). */
static double time_to_reach(const FinActuator *fin, double delta0, double command, double level)
{
    double gap = fabs(command - delta0), distance = fabs(level - delta0);
    double ramp = ramp_time(fin, gap);
    if (distance <= fin->rate_limit * ramp)
        return distance / fin->rate_limit;
    double remaining = python_min(gap, fin->ramp_band);
    return ramp + fin->time_constant * log(remaining / fabs(command - level));
}

double fin_actuator_step(FinActuator *fin, double command, double h)
{
    double delta0 = fin->angle, integral;
    int beyond = command > fin->limit || command < -fin->limit;
    double stop = command > fin->limit ? fin->limit : -fin->limit;
    double hit = beyond ? time_to_reach(fin, delta0, command, stop) : h;
    if (hit < h) {
        integral = free_integral(fin, delta0, command, hit) + stop * (h - hit);
        fin->angle = stop;
    } else {
        integral = free_integral(fin, delta0, command, h);
        fin->angle = clip(fin, free_angle(fin, delta0, command, h));
    }
    return clip(fin, integral / h);
}

int fin_actuator_check(const FinActuator *state, const FinActuator *built, const char *label, Message *message)
{
    char name[200];
    snprintf(name, sizeof name, "%s (its limit, rate limit, time constant and ramp band)", label);
    if (memcmp(state, built, offsetof(FinActuator, angle)) != 0)
        return fail(message, "its model data %s is not what the state's parameters build", name);
    snprintf(name, sizeof name, "%s.angle", label);
    return check_within(state->angle, -state->limit, state->limit, name, message);
}

