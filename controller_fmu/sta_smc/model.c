/*
 * StaSmc: SMC (16) with the super-twisting disturbance observer (31),
 * u_n = -K3 |sigma|^(1/2) sign(sigma) + v, v' = -K4 sign(sigma), in a gain domain; explicit (the paper's)
 * or implicit (Brogliato, Polyakov & Efimov 2020) discretisation; v integrated conditionally when limited.
 * controller_fmu/sta_smc/fmu.py in C; the law is in sliding_mode.c.
 */
#include "fmu_variables.h"
#include "sliding_mode.h"

const size_t model_state_size = sizeof(SlidingMode);

int model_build(void *state, const Values *p, Message *message)
{
    SlidingMode *smc = state;
    if (sliding_mode_build(smc, p, message))
        return 1;
    return sta_build(&smc->observer, real_value(p, VR_K3), real_value(p, VR_K4), string_value(p, VR_gain_domain),
                     smc->sb, string_value(p, VR_discretisation), message);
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
