/*
 * The shared FMI 2.0 co-simulation layer's own declarations: the FMU instance, its FMI states and the
 * functions its source files share (values.c, fmu_state.c, fmi2_layer.c).
 */
#ifndef AUV_COSIM_LAYER_H
#define AUV_COSIM_LAYER_H

#include <stdint.h>

#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

/* The states of an FMI 2.0 co-simulation slave, one bit each (STATE_<state>), their names (STATE_NAMES) and
 * the states in which each function is legal (ALLOWED_<function>): the project's one table,
 * auv_cosim/fmi/calling_sequence.py (FMI 2.0.4, section 4.2.4), generated into fmi2_calling_sequence.h. */
#include "fmi2_calling_sequence.h"

typedef unsigned Mode; /* one STATE_<state> bit */

typedef struct {
    char *instance_name;
    fmi2CallbackFunctions callbacks;
    int logging_on;
    Mode mode;
    Value *values;        /* by value reference */
    double start_time;    /* s, from fmi2SetupExperiment */
    double time;          /* s, the communication point the next doStep must start from */
    double previous_step; /* s, the step size of the last successful doStep (0: none yet) */
    int model_ready;      /* the model was built and started successfully */
    void *model;          /* model_state_size bytes: the model's state */
    int *inputs;          /* value references of the inputs, in declaration order */
    int *outputs;         /* ... of the outputs */
    const char **input_names;
    const char **output_names;
    int input_count, output_count;
    char last_error[2 * MESSAGE_SIZE]; /* why the instance went into the error state */
} Instance;

int check_value(const VariableInfo *info, const Value *value, Message *message);
/* 1 and "<kind> a = inf, b = nan: <consequence>" in the message if any value is not finite. */
int check_finite(const char *kind, const char *const *names, const double *values, int count,
                 const char *consequence, Message *message);

void log_error(Instance *instance, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* The saved FMU state: the serialised bytes, which an fmi2FMUstate points to. */
typedef struct {
    size_t size;
    unsigned char *bytes;
} SavedState;

SavedState *save_state(const Instance *instance);
void free_saved_state(SavedState *state);
/* Set a saved state into the instance; on a problem, 1 with the reason, and the instance unchanged. */
int restore_state(Instance *instance, const unsigned char *bytes, size_t size, Message *message);
/* CRC-32 (IEEE 802.3, reflected, as zlib's crc32) of a serialised state's bytes: its last 4 bytes hold it. */
uint32_t state_crc32(const unsigned char *bytes, size_t size);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
