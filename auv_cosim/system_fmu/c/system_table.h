/*
 * The table of one system that the native system FMU (system_fmu.c) runs: generated per system by
 * auv_cosim/builder/native_system_fmus.py into system_table.c from what the project's master computes from
 * the SSD (resources/system.json of the pythonfmu system FMU, auv_cosim/builder/system_fmus.py): the
 * components in SSD Element order, their outputs (the result columns), their connected inputs with the
 * columns they read and each connection's factor and offset, and the parameters the SSD binds.
 *
 * Value references of the system FMU (those of the pythonfmu system FMU): the outputs 0 .. output_count - 1,
 * then parameter k at output_count + k; parameter 0 is coupling (String, component -1).
 */
#ifndef AUV_COSIM_SYSTEM_TABLE_H
#define AUV_COSIM_SYSTEM_TABLE_H

#include <stddef.h>

#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

typedef struct {
    const char *name;             /* the SSD element, also its instance name */
    const char *fmu;              /* its FMU's file name, for the messages */
    const char *folder;           /* the FMU unpacked, relative to the system FMU's resources/ */
    const char *model_identifier;
    const char *guid;
    long first_column;            /* of its outputs in the result row */
    size_t output_count;
    const unsigned int *output_vrs;
    size_t input_count;           /* connected Real inputs, sorted by value reference */
    const unsigned int *input_vrs;
    const int *input_sources;     /* the component whose output it reads */
    const long *input_columns;    /* that output's column */
    const double *input_factors;  /* end = factor * start + offset (SSP 1.0, 5.3.3) */
    const double *input_offsets;
    long factor;                  /* base steps per communication step of its own (osp:StepSizeHint; 1: every base step) */
} ComponentInfo;

typedef struct {
    const char *name;             /* "<component>.<parameter>", or "coupling" */
    VariableType type;
    double real_start;
    int integer_start;            /* Integer, and Boolean as 0 or 1 */
    const char *string_start;
    int component;                /* the component it is bound to, -1 for coupling */
    unsigned int inner_vr;        /* its value reference in that component's FMU */
} ParameterInfo;

typedef struct {
    const char *system;           /* the SSD's name */
    const char *model_identifier;
    const char *guid;
    double start_time, stop_time, step_size; /* s: the DefaultExperiment */
    long width;                   /* result columns (outputs) */
    int component_count;
    const ComponentInfo *components;
    const char *const *output_names;
    int parameter_count;
    const ParameterInfo *parameters;
} SystemInfo;

extern const SystemInfo system_info;

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
