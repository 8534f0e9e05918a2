/*
 * The fin servo of the AUV: first-order lag -> rate limit -> deflection stops, integrated exactly under a
 * held command; plant_fmu/common/fin_actuator.py in C, operation for operation.
 */
#ifndef AUV_COSIM_FIN_ACTUATOR_H
#define AUV_COSIM_FIN_ACTUATOR_H

#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

typedef struct {
    double limit;         /* L, rad */
    double rate_limit;    /* R, rad/s */
    double time_constant; /* T, s (0: no lag) */
    double ramp_band;     /* R T, rad: beyond it the rate limit binds */
    double angle;         /* delta, rad, in [-L, L] */
} FinActuator;

/* FinActuator(limit, rate_limit, time_constant) with its fin centred; 1 with the message for a bad value. */
int fin_actuator_init(FinActuator *fin, double limit, double rate_limit, double time_constant, Message *message);
/* Move the fin over h under the held command; returns the exact mean angle over the step. */
double fin_actuator_step(FinActuator *fin, double command, double h);
/* model_check_state for a fin (named label): its constants as built, its angle within the stops. */
int fin_actuator_check(const FinActuator *state, const FinActuator *built, const char *label, Message *message);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
