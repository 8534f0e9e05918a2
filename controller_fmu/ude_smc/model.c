/*
 * UdeSmc: SMC (16) with the uncertainty and disturbance estimator (26),
 * u_n = -(S B)^-1 / tau [sigma + K2 int sigma], int sigma by explicit Euler, integrated conditionally
 * when limited. controller_fmu/ude_smc/fmu.py in C; the law is in sliding_mode.c.
 */
#include "fmu_variables.h"
#include "sliding_mode.h"

const size_t model_state_size = sizeof(SlidingMode);

int model_build(void *state, const Values *p, Message *message)
{
    SlidingMode *smc = state;
    if (sliding_mode_build(smc, p, message))
        return 1;
    return ude_build(&smc->observer, real_value(p, VR_tau), real_value(p, VR_K2), smc->sb, message);
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    return sliding_mode_start(state, t0, inputs, outputs, message);
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    return sliding_mode_step(state, t, h, inputs, outputs, message);
}

int model_check_state(const void *state, const void *built, const Values *values, double time, Message *message)
{
    (void)time;
    return sliding_mode_check_state(state, built, values, message);
}
