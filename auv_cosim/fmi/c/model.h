/*
 * The contract between the shared FMI 2.0 co-simulation layer (fmi2_layer.c) and one component model.
 *
 * The build (auv_cosim/builder/native.py) generates, per FMU, fmu_variables.h and fmu_variables.c from the
 * same FMU description as the pythonfmu FMU: the value references VR_<name>, and the table of every
 * variable (type, causality, start value, unit, the check of its values). The layer owns the values of
 * the variables, checks parameters and inputs, keeps the FMU's time and its FMI state, and saves and
 * restores the model's state; the model only computes, mirroring the Python model operation for
 * operation.
 *
 * A model defines its state as one plain struct (no pointers), so that saving the FMU state copies
 * it byte for byte, and the three functions below. Each returns 0, or 1 after writing what is wrong
 * into the Message (naming the parameter, the value and the accepted range).
 */
#ifndef AUV_COSIM_MODEL_H
#define AUV_COSIM_MODEL_H

#include <stddef.h>

#include "fmi2Functions.h"

/* Only the FMI functions leave the binary: the layer's and the model's own names stay inside it. */
#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

#define MESSAGE_SIZE 1024

typedef struct {
    char text[MESSAGE_SIZE];
} Message;

typedef enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN, TYPE_STRING } VariableType;
typedef enum { CAUSALITY_PARAMETER, CAUSALITY_INPUT, CAUSALITY_OUTPUT } Causality;
typedef enum {
    CHECK_NONE,
    CHECK_FINITE,               /* -inf < value < inf */
    CHECK_POSITIVE,             /* 0 < value < inf */
    CHECK_NON_NEGATIVE,         /* 0 <= value < inf */
    CHECK_OPEN_INTERVAL,        /* low < value < high */
    CHECK_NON_NEGATIVE_INTEGER, /* 0 <= value <= 2147483647 */
    CHECK_ONE_OF                /* one of the listed strings or integers */
} CheckKind;

/* One FMI variable, as the FMU description declares it. */
typedef struct {
    const char *name;
    fmi2ValueReference vr;
    VariableType type;
    Causality causality;
    int tunable;              /* parameters: may change after initialisation */
    double real_start;        /* TYPE_REAL */
    int integer_start;        /* TYPE_INTEGER and TYPE_BOOLEAN */
    const char *string_start; /* TYPE_STRING */
    const char *unit;         /* TYPE_REAL: "1" when dimensionless */
    CheckKind check;
    double low, high;                  /* CHECK_OPEN_INTERVAL */
    const char *const *string_choices; /* CHECK_ONE_OF on a String, sorted */
    const int *integer_choices;        /* CHECK_ONE_OF on an Integer, sorted */
    int choice_count;
} VariableInfo;

/* The FMU: its identifier, GUID and variables (generated into fmu_variables.c). */
typedef struct {
    const char *model_identifier;
    const char *guid;
    const VariableInfo *variables;
    int variable_count;
} FmuInfo;

extern const FmuInfo fmu_info;

/* The value of one variable, as the layer holds it. */
typedef union {
    double real;
    int integer; /* Integer, and Boolean as 0 or 1 */
    char *string;
} Value;

/* The values of the FMU's variables, indexed by value reference. */
typedef struct {
    const Value *by_vr;
} Values;

double real_value(const Values *values, fmi2ValueReference vr);
int integer_value(const Values *values, fmi2ValueReference vr);
int boolean_value(const Values *values, fmi2ValueReference vr);
const char *string_value(const Values *values, fmi2ValueReference vr);

/* printf into the message; returns 1, so that a model can write `return fail(message, ...)`. */
int fail(Message *message, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* The shortest text that reads back to the same double, as Python's repr(float) writes it. */
void format_real(char *text, size_t size, double value);
/* "(a, b, c)": count doubles as Python's repr writes a tuple of them. */
void format_tuple(char *text, size_t size, const double *values, int count);

/* Each model defines these. */
extern const size_t model_state_size; /* sizeof its state struct */
/* Build the model from the parameters (each already passed its own check): combinations, constants. */
int model_build(void *state, const Values *parameters, Message *message);
/* The outputs at the start time t0 from the inputs set so far (inputs and outputs in declaration order). */
int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message);
/* Advance from t over h > 0 with the inputs held; the outputs at t + h. */
int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message);
/* Whether state, the internal data of an FMU state being set (untrusted bytes, copied into an aligned
 * struct), is data this model can hold at the FMU state's time: built is the model built by model_build from
 * the FMU state's own parameters (already checked), so every field fixed at build time must equal built's,
 * and every field that evolves must lie within what the model's invariants allow (finite, in its range,
 * consistent with values, the FMU state's variables, and with time). 0, or 1 naming the field in the
 * message. Called only for a state taken after initialisation; nothing of it is used before this returns 0. */
int model_check_state(const void *state, const void *built, const Values *values, double time, Message *message);

/* Helpers of model_check_state; each returns 0, or 1 naming the field (its model data <name>) and why. */
int check_same(const void *field, const void *built_field, size_t size, const char *name, Message *message);
int check_finite_field(double value, const char *name, Message *message);
int check_finite_fields(const double *values, int count, const char *name, Message *message);
/* low <= value <= high, value finite. */
int check_within(double value, double low, double high, const char *name, Message *message);
/* value equals the FMI variable's value in the state bit for bit (an output is what the model's data gives). */
int check_output(double value, const Values *values, fmi2ValueReference vr, const char *name, Message *message);
/* A field fixed when the model is built: it must be bit for bit what model_build gives for the parameters. */
#define SAME(field) check_same(&state->field, &built->field, sizeof state->field, #field, message)

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
