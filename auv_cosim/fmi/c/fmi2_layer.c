/*
 * The FMI 2.0 co-simulation functions of every native auv-cosim FMU: one small layer over a model
 * (model.h), with the guarantees of the pythonfmu FMUs (docs/fmu-guarantees.md, docs/native.md):
 * - every argument checked; a bad one gives fmi2Error and a logged message, and changes nothing;
 * - the FMI 2.0 state machine: the project's table (auv_cosim/fmi/calling_sequence.py, generated into
 *   fmi2_calling_sequence.h) says in which states each function is legal; any other call gives fmi2Error
 *   naming the function and the state;
 * - every parameter checked when initialisation mode is left, every input and output at every step:
 *   fmi2Error and a message naming the variable, its value and the accepted range; the outputs keep
 *   their values; the instance is then in the error state (FMI 2.0: go on from a saved FMU state, or
 *   reset);
 * - doStep refuses a step size <= 0 and a communication point that is not the FMU's time, to 1e-6 of a
 *   step + 4 ulps, as auv_cosim/fmi/slave.py does;
 * - get, set and serialise the FMU state bit for bit (fmu_state.c); a damaged state is refused and the
 *   instance stays as it was; fmi2SetFMUstate is legal in the Instantiated state too.
 * Errors are always logged, with category logStatusError; other messages only with logging on; their control
 * characters escaped.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layer.h"

/* The name of a state (one STATE_<state> bit). */
static const char *mode_name(Mode mode)
{
    for (int bit = 0; bit < STATE_COUNT; bit++)
        if (mode == 1u << bit)
            return STATE_NAMES[bit];
    return "unknown";
}

static const char *const INPUTS_MUST_BE_FINITE = "inputs must be finite";
static const char *const OVERFLOW =
    "not finite: floating-point overflow (state, inputs or parameters too large)";

/* text with its control characters escaped as Python's repr escapes them (\n, \r, \t, else \xNN): a value
 * of a String (a parameter, a state's bytes) cannot put line breaks or terminal codes into the importer's log. */
static void escape_controls(const char *text, char *escaped, size_t size)
{
    size_t at = 0;
    for (const unsigned char *c = (const unsigned char *)text; *c != '\0' && at + 5 < size; c++) {
        if (*c >= 0x20 && *c != 0x7f)
            escaped[at++] = (char)*c;
        else if (*c == '\n' || *c == '\r' || *c == '\t') {
            escaped[at++] = '\\';
            escaped[at++] = *c == '\n' ? 'n' : *c == '\r' ? 'r' : 't';
        } else
            at += (size_t)snprintf(escaped + at, size - at, "\\x%02x", *c);
    }
    escaped[at] = '\0';
}

static void log_message(Instance *instance, fmi2Status status, const char *category, const char *text)
{
    char escaped[8 * MESSAGE_SIZE];
    if (instance->callbacks.logger == NULL)
        return;
    escape_controls(text, escaped, sizeof escaped);
    instance->callbacks.logger(instance->callbacks.componentEnvironment, instance->instance_name, status, category,
                               "%s", escaped);
}

void log_error(Instance *instance, const char *format, ...)
{
    char text[2 * MESSAGE_SIZE];
    va_list arguments;
    va_start(arguments, format);
    vsnprintf(text, sizeof text, format, arguments);
    va_end(arguments);
    log_message(instance, fmi2Error, "logStatusError", text);
}

/* fmi2Error naming the function and the state, unless the call is legal in the instance's state (allowed:
 * the ALLOWED_<function> bits of the table). */
static int illegal(Instance *instance, unsigned allowed, const char *function)
{
    if (allowed & instance->mode)
        return 0;
    if (instance->mode == STATE_error)
        log_error(instance, "%s: %s is not allowed in state error (after: %s); set a saved FMU state, or call "
                  "fmi2Reset", instance->instance_name, function, instance->last_error);
    else
        log_error(instance, "%s: %s is not allowed in state %s", instance->instance_name, function,
                  mode_name(instance->mode));
    return 1;
}

/* Log a failure of the model or of the step, and put the instance into the error state. */
static fmi2Status enter_error(Instance *instance, const char *text)
{
    snprintf(instance->last_error, sizeof instance->last_error, "%s", text);
    log_error(instance, "%s", text);
    instance->mode = STATE_error;
    return fmi2Error;
}

/* The instance of c, and fmi2Error unless the function is legal in its state. */
#define INSTANCE(c, function)                               \
    Instance *instance = (Instance *)(c);                   \
    if (instance == NULL)                                   \
        return fmi2Error;                                   \
    if (illegal(instance, ALLOWED_##function, #function))   \
        return fmi2Error

/* -- creation ------------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

static void set_start_values(Instance *instance)
{
    for (int i = 0; i < fmu_info.variable_count; i++) {
        const VariableInfo *info = &fmu_info.variables[i];
        Value *value = &instance->values[i];
        if (info->type == TYPE_REAL)
            value->real = info->real_start;
        else if (info->type == TYPE_STRING) {
            char *copy = malloc(strlen(info->string_start) + 1);
            if (copy) {
                strcpy(copy, info->string_start);
                free(value->string);
                value->string = copy;
            }
        } else
            value->integer = info->integer_start;
    }
    instance->start_time = instance->time = instance->previous_step = 0.0;
    instance->model_ready = 0;
    instance->last_error[0] = '\0';
}

static void free_instance(Instance *instance)
{
    if (instance->values)
        for (int i = 0; i < fmu_info.variable_count; i++)
            if (fmu_info.variables[i].type == TYPE_STRING)
                free(instance->values[i].string);
    free(instance->values);
    free(instance->model);
    free(instance->inputs);
    free(instance->outputs);
    free(instance->input_names);
    free(instance->output_names);
    free(instance->instance_name);
    free(instance);
}

/* The value references and names of the inputs and outputs, in declaration order. */
static int index_interface(Instance *instance)
{
    int count = fmu_info.variable_count;
    instance->inputs = calloc((size_t)count, sizeof *instance->inputs);
    instance->outputs = calloc((size_t)count, sizeof *instance->outputs);
    instance->input_names = calloc((size_t)count, sizeof *instance->input_names);
    instance->output_names = calloc((size_t)count, sizeof *instance->output_names);
    if (!instance->inputs || !instance->outputs || !instance->input_names || !instance->output_names)
        return 1;
    for (int i = 0; i < count; i++) {
        const VariableInfo *info = &fmu_info.variables[i];
        if (info->causality == CAUSALITY_INPUT) {
            instance->input_names[instance->input_count] = info->name;
            instance->inputs[instance->input_count++] = (int)info->vr;
        } else if (info->causality == CAUSALITY_OUTPUT) {
            instance->output_names[instance->output_count] = info->name;
            instance->outputs[instance->output_count++] = (int)info->vr;
        }
    }
    return 0;
}

static void log_without_instance(const fmi2CallbackFunctions *functions, fmi2String name, const char *text)
{
    if (functions && functions->logger)
        functions->logger(functions->componentEnvironment, name ? name : "?", fmi2Error, "logStatusError", "%s",
                          text);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char text[MESSAGE_SIZE];
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL)
        return NULL;
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_without_instance(functions, instanceName, "fmi2Instantiate: the instance name is missing");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        snprintf(text, sizeof text, "%s: fmi2Instantiate: fmuType %d is not fmi2CoSimulation: %s is a "
                 "co-simulation FMU only", instanceName, (int)fmuType, fmu_info.model_identifier);
        log_without_instance(functions, instanceName, text);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, fmu_info.guid) != 0) {
        snprintf(text, sizeof text, "%s: fmi2Instantiate: GUID %.64s is not this FMU's %s (its "
                 "modelDescription.xml and binary do not belong together)", instanceName,
                 fmuGUID ? fmuGUID : "(NULL)", fmu_info.guid);
        log_without_instance(functions, instanceName, text);
        return NULL;
    }
    Instance *instance = calloc(1, sizeof *instance);
    if (instance == NULL)
        return NULL;
    instance->callbacks = *functions;
    instance->logging_on = loggingOn != fmi2False;
    instance->mode = STATE_instantiated;
    instance->instance_name = malloc(strlen(instanceName) + 1);
    instance->values = calloc((size_t)fmu_info.variable_count, sizeof *instance->values);
    instance->model = calloc(1, model_state_size);
    if (!instance->instance_name || !instance->values || !instance->model || index_interface(instance)) {
        log_without_instance(functions, instanceName, "fmi2Instantiate: out of memory");
        free_instance(instance);
        return NULL;
    }
    strcpy(instance->instance_name, instanceName);
    set_start_values(instance);
    return instance;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || illegal(instance, ALLOWED_fmi2FreeInstance, "fmi2FreeInstance"))
        return;
    free_instance(instance);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    static const char *const known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
                                        "logAll"};
    INSTANCE(c, fmi2SetDebugLogging);
    if (nCategories > 0 && categories == NULL) {
        log_error(instance, "%s: fmi2SetDebugLogging: %zu categories but no array", instance->instance_name,
                  nCategories);
        return fmi2Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        int found = 0;
        for (size_t k = 0; k < sizeof known / sizeof known[0]; k++)
            found |= categories[i] != NULL && strcmp(categories[i], known[k]) == 0;
        if (!found) {
            log_error(instance, "%s: fmi2SetDebugLogging: log category %s is not one of logAll, logStatusDiscard, "
                      "logStatusError, logStatusFatal, logStatusWarning", instance->instance_name,
                      categories[i] ? categories[i] : "(NULL)");
            return fmi2Error;
        }
    }
    instance->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

/* -- initialisation --------------------------------------------------------------------------------- */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    INSTANCE(c, fmi2SetupExperiment);
    instance->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    INSTANCE(c, fmi2EnterInitializationMode);
    instance->mode = STATE_initializationMode;
    return fmi2OK;
}

static void read_inputs(const Instance *instance, double *inputs)
{
    for (int i = 0; i < instance->input_count; i++)
        inputs[i] = instance->values[instance->inputs[i]].real;
}

static void write_outputs(Instance *instance, const double *outputs)
{
    for (int i = 0; i < instance->output_count; i++)
        instance->values[instance->outputs[i]].real = outputs[i];
}

/* Check every parameter, build and start the model, check its inputs and outputs (as
 * auv_cosim/fmi/slave.py's _initialise): 0, or 1 with the reason; on a failure the outputs keep their
 * values. */
static int initialise(Instance *instance, Message *message)
{
    static const VariableInfo start_time = {"start time (fmi2SetupExperiment)", 0, TYPE_REAL, CAUSALITY_PARAMETER,
                                            0, 0.0, 0, NULL, "s", CHECK_FINITE, 0.0, 0.0, NULL, NULL, 0};
    double inputs[fmu_info.variable_count + 1], outputs[fmu_info.variable_count + 1];
    Value time = {.real = instance->start_time};
    const Values values = {instance->values};
    instance->model_ready = 0;
    if (check_value(&start_time, &time, message))
        return 1;
    for (int i = 0; i < fmu_info.variable_count; i++)
        if (fmu_info.variables[i].causality == CAUSALITY_PARAMETER
            && check_value(&fmu_info.variables[i], &instance->values[i], message))
            return 1;
    read_inputs(instance, inputs);
    memset(instance->model, 0, model_state_size);
    if (model_build(instance->model, &values, message)
        || model_start(instance->model, instance->start_time, inputs, outputs, message)
        || check_finite("input", instance->input_names, inputs, instance->input_count, INPUTS_MUST_BE_FINITE,
                        message)
        || check_finite("output", instance->output_names, outputs, instance->output_count, OVERFLOW, message))
        return 1;
    write_outputs(instance, outputs);
    instance->model_ready = 1;
    return 0;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Message message;
    char text[2 * MESSAGE_SIZE];
    INSTANCE(c, fmi2ExitInitializationMode);
    instance->time = instance->start_time;
    instance->previous_step = 0.0;
    if (initialise(instance, &message)) {
        snprintf(text, sizeof text, "%s: initialisation failed: %s", instance->instance_name, message.text);
        return enter_error(instance, text);
    }
    instance->mode = STATE_stepComplete;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    INSTANCE(c, fmi2Terminate);
    instance->mode = STATE_terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    INSTANCE(c, fmi2Reset);
    set_start_values(instance);
    memset(instance->model, 0, model_state_size);
    instance->mode = STATE_instantiated;
    return fmi2OK;
}

/* -- get and set ------------------------------------------------------------------------------------ */
static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};

/* The variable of a value reference, if it is one of the given type; else NULL and fmi2Error logged. */
static const VariableInfo *variable_of(Instance *instance, fmi2ValueReference vr, VariableType type,
                                       const char *function)
{
    if (vr < (fmi2ValueReference)fmu_info.variable_count && fmu_info.variables[vr].type == type)
        return &fmu_info.variables[vr];
    log_error(instance, "%s: %s: value reference %u is not a %s variable", instance->instance_name, function,
              (unsigned)vr, TYPE_NAMES[type]);
    return NULL;
}

/* Arguments of a get or set: the arrays are there when nvr > 0, every reference is of the type. */
static int bad_arguments(Instance *instance, const fmi2ValueReference vr[], size_t nvr, const void *values,
                         VariableType type, const char *function)
{
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        log_error(instance, "%s: %s: %zu value references but the %s array is NULL", instance->instance_name,
                  function, nvr, vr == NULL ? "value reference" : "value");
        return 1;
    }
    for (size_t i = 0; i < nvr; i++)
        if (variable_of(instance, vr[i], type, function) == NULL)
            return 1;
    return 0;
}

/* In initialisation mode the outputs follow the parameters and inputs set so far (importers such as
 * libcosim and Ecos read outputs before they leave it), as the Python FMUs compute them. */
static void refresh_in_initialization(Instance *instance)
{
    Message ignored;
    if (instance->mode == STATE_initializationMode)
        initialise(instance, &ignored);
}

static fmi2Status get_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, void *values,
                             VariableType type, const char *function)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || illegal(instance, ALLOWED_fmi2GetReal, function)) /* every getter: the same states */
        return fmi2Error;
    if (bad_arguments(instance, vr, nvr, values, type, function))
        return fmi2Error;
    refresh_in_initialization(instance);
    for (size_t i = 0; i < nvr; i++) {
        const Value *value = &instance->values[vr[i]];
        switch (type) {
        case TYPE_REAL: ((fmi2Real *)values)[i] = value->real; break;
        case TYPE_INTEGER: ((fmi2Integer *)values)[i] = value->integer; break;
        case TYPE_BOOLEAN: ((fmi2Boolean *)values)[i] = value->integer ? fmi2True : fmi2False; break;
        default: ((fmi2String *)values)[i] = value->string;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values(c, vr, nvr, value, TYPE_REAL, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_values(c, vr, nvr, value, TYPE_INTEGER, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_values(c, vr, nvr, value, TYPE_BOOLEAN, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return get_values(c, vr, nvr, value, TYPE_STRING, "fmi2GetString");
}

/* Whether the variable may be set in the instance's state (FMI 2.0 footnotes of the table): outputs
 * never; after initialisation only inputs and tunable parameters. */
static int settable(Instance *instance, const VariableInfo *info, const char *function)
{
    if (info->causality == CAUSALITY_OUTPUT) {
        log_error(instance, "%s: %s: value reference %u (%s) is an output, not an input or parameter",
                  instance->instance_name, function, (unsigned)info->vr, info->name);
        return 0;
    }
    if (instance->mode == STATE_stepComplete && info->causality == CAUSALITY_PARAMETER && !info->tunable) {
        log_error(instance, "%s: parameter %s is fixed: it cannot change after initialisation",
                  instance->instance_name, info->name);
        return 0;
    }
    return 1;
}

static fmi2Status set_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const void *values,
                             VariableType type, const char *function)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || illegal(instance, ALLOWED_fmi2SetReal, function)) /* every setter: the same states */
        return fmi2Error;
    if (bad_arguments(instance, vr, nvr, values, type, function))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!settable(instance, &fmu_info.variables[vr[i]], function))
            return fmi2Error;
        if (type == TYPE_STRING && ((const fmi2String *)values)[i] == NULL) {
            log_error(instance, "%s: %s: the value of %s is NULL", instance->instance_name, function,
                      fmu_info.variables[vr[i]].name);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) {
        Value *value = &instance->values[vr[i]];
        if (type == TYPE_REAL)
            value->real = ((const fmi2Real *)values)[i];
        else if (type == TYPE_INTEGER)
            value->integer = ((const fmi2Integer *)values)[i];
        else if (type == TYPE_BOOLEAN)
            value->integer = ((const fmi2Boolean *)values)[i] != fmi2False;
        else {
            const char *text = ((const fmi2String *)values)[i];
            char *copy = malloc(strlen(text) + 1);
            if (copy == NULL) {
                log_error(instance, "%s: %s: out of memory", instance->instance_name, function);
                return fmi2Error;
            }
            strcpy(copy, text);
            free(value->string);
            value->string = copy;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values(c, vr, nvr, value, TYPE_REAL, "fmi2SetReal");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return set_values(c, vr, nvr, value, TYPE_INTEGER, "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return set_values(c, vr, nvr, value, TYPE_BOOLEAN, "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return set_values(c, vr, nvr, value, TYPE_STRING, "fmi2SetString");
}

/* -- stepping --------------------------------------------------------------------------------------- */
/* The distance from |x| to the next larger double (Python's math.ulp). */
static double ulp(double x)
{
    x = fabs(x);
    return isinf(x) ? x : nextafter(x, INFINITY) - x;
}

/* 0 if the communication point is the FMU's time to rounding; else 1 with why (as slave.py). */
static int time_mismatch(const Instance *instance, double t, double h, Message *message)
{
    double reference = instance->previous_step > 0.0 ? instance->previous_step : h;
    double tolerance = 1e-6 * reference + 4.0 * ulp(instance->time);
    if (fabs(t - instance->time) <= tolerance)
        return 0;
    char shown_t[40], shown_time[40];
    format_real(shown_t, sizeof shown_t, t);
    format_real(shown_time, sizeof shown_time, instance->time);
    int first = instance->previous_step == 0.0;
    return fail(message, "%s: doStep from t = %s, but the FMU is at t = %s (%s): the communication point must "
                "match it to %.3g s (1e-6 of the %s step + 4 ulps)", instance->instance_name, shown_t, shown_time,
                first ? "the start time" : "the end of the previous step", tolerance, first ? "first" : "previous");
}

/* The step's inputs, the model's step and its outputs, each checked: 0, or 1 with the reason. */
static int step_model(Instance *instance, double t, double h, Message *message)
{
    double inputs[fmu_info.variable_count + 1], outputs[fmu_info.variable_count + 1];
    Message why;
    char shown_t[40];
    read_inputs(instance, inputs);
    if (check_finite("input", instance->input_names, inputs, instance->input_count, INPUTS_MUST_BE_FINITE, &why)
        || model_step(instance->model, t, h, inputs, outputs, &why)
        || check_finite("output", instance->output_names, outputs, instance->output_count, OVERFLOW, &why)) {
        format_real(shown_t, sizeof shown_t, t);
        return fail(message, "%s at t = %s: %s", instance->instance_name, shown_t, why.text);
    }
    write_outputs(instance, outputs);
    return 0;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Message message;
    char shown[40], shown_t[40];
    (void)noSetFMUStatePriorToCurrentPoint;
    INSTANCE(c, fmi2DoStep);
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (!(0.0 < h && h < INFINITY)) {
        format_real(shown, sizeof shown, h);
        fail(&message, "%s: communication step size %s must be positive and finite", instance->instance_name, shown);
        return enter_error(instance, message.text);
    }
    if (t != instance->time && time_mismatch(instance, t, h, &message))
        return enter_error(instance, message.text);
    double end = t + h;
    if (isinf(end)) {
        format_real(shown_t, sizeof shown_t, t);
        format_real(shown, sizeof shown, h);
        fail(&message, "%s: doStep from t = %s by %s: the end of the step overflows floating point",
             instance->instance_name, shown_t, shown);
        return enter_error(instance, message.text);
    }
    if (step_model(instance, t, h, &message))
        return enter_error(instance, message.text);
    instance->time = end;
    instance->previous_step = h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    INSTANCE(c, fmi2CancelStep);
    return fmi2Error;
}

static fmi2Status status_query(fmi2Component c, const char *function, fmi2StatusKind kind, void *value,
                               VariableType type)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || illegal(instance, ALLOWED_fmi2GetStatus, function)) /* every status query: the same */
        return fmi2Error;
    if (value == NULL) {
        log_error(instance, "%s: %s: the value pointer is NULL", instance->instance_name, function);
        return fmi2Error;
    }
    if (type == TYPE_REAL && kind == fmi2LastSuccessfulTime) {
        *(fmi2Real *)value = instance->time;
        return fmi2OK;
    }
    if (type == TYPE_BOOLEAN && kind == fmi2Terminated) {
        *(fmi2Boolean *)value = fmi2False; /* the FMU never asks to end the simulation */
        return fmi2OK;
    }
    return fmi2Discard; /* no asynchronous doStep: no other status to report */
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    return status_query(c, "fmi2GetStatus", s, value, TYPE_INTEGER);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    return status_query(c, "fmi2GetRealStatus", s, value, TYPE_REAL);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    return status_query(c, "fmi2GetIntegerStatus", s, value, TYPE_INTEGER);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    return status_query(c, "fmi2GetBooleanStatus", s, value, TYPE_BOOLEAN);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    return status_query(c, "fmi2GetStringStatus", s, value, TYPE_STRING);
}

/* -- what the FMU does not provide (modelDescription.xml: canInterpolateInputs="false",
 *    maxOutputDerivativeOrder 0, no providesDirectionalDerivative) ------------------------------------- */
static fmi2Status not_provided(Instance *instance, const char *function, const char *why)
{
    log_error(instance, "%s: %s is not provided: %s", instance->instance_name, function, why);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    INSTANCE(c, fmi2GetDirectionalDerivative);
    return not_provided(instance, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE(c, fmi2SetRealInputDerivatives);
    return not_provided(instance, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false (inputs are "
                        "held over each step)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE(c, fmi2GetRealOutputDerivatives);
    return not_provided(instance, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

/* -- the FMU state ---------------------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    INSTANCE(c, fmi2GetFMUstate);
    if (FMUstate == NULL) {
        log_error(instance, "%s: fmi2GetFMUstate: the FMUstate pointer is NULL", instance->instance_name);
        return fmi2Error;
    }
    SavedState *state = save_state(instance);
    if (state == NULL) {
        log_error(instance, "%s: fmi2GetFMUstate: out of memory", instance->instance_name);
        return fmi2Error;
    }
    free_saved_state((SavedState *)*FMUstate);
    *FMUstate = state;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Message message;
    INSTANCE(c, fmi2SetFMUstate);
    const SavedState *state = (const SavedState *)FMUstate;
    if (restore_state(instance, state ? state->bytes : NULL, state ? state->size : 0, &message)) {
        log_error(instance, "%s: FMU state not set: %s", instance->instance_name, message.text);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    INSTANCE(c, fmi2FreeFMUstate);
    if (FMUstate == NULL) {
        log_error(instance, "%s: fmi2FreeFMUstate: the FMUstate pointer is NULL", instance->instance_name);
        return fmi2Error;
    }
    free_saved_state((SavedState *)*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    INSTANCE(c, fmi2SerializedFMUstateSize);
    if (FMUstate == NULL || size == NULL) {
        log_error(instance, "%s: fmi2SerializedFMUstateSize: the %s is NULL", instance->instance_name,
                  FMUstate == NULL ? "FMU state" : "size pointer");
        return fmi2Error;
    }
    *size = ((const SavedState *)FMUstate)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    INSTANCE(c, fmi2SerializeFMUstate);
    const SavedState *state = (const SavedState *)FMUstate;
    if (state == NULL || serializedState == NULL) {
        log_error(instance, "%s: fmi2SerializeFMUstate: the %s is NULL", instance->instance_name,
                  state == NULL ? "FMU state" : "byte array");
        return fmi2Error;
    }
    if (size < state->size) {
        log_error(instance, "%s: fmi2SerializeFMUstate: the array holds %zu bytes, the state needs %zu "
                  "(fmi2SerializedFMUstateSize)", instance->instance_name, size, state->size);
        return fmi2Error;
    }
    memcpy(serializedState, state->bytes, state->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    INSTANCE(c, fmi2DeSerializeFMUstate);
    if (serializedState == NULL || FMUstate == NULL) {
        log_error(instance, "%s: fmi2DeSerializeFMUstate: the %s is NULL", instance->instance_name,
                  serializedState == NULL ? "byte array" : "FMUstate pointer");
        return fmi2Error;
    }
    SavedState *state = calloc(1, sizeof *state);
    unsigned char *bytes = malloc(size ? size : 1);
    if (state == NULL || bytes == NULL) {
        free(state);
        free(bytes);
        log_error(instance, "%s: fmi2DeSerializeFMUstate: out of memory", instance->instance_name);
        return fmi2Error;
    }
    memcpy(bytes, serializedState, size);
    state->bytes = bytes;
    state->size = size;
    free_saved_state((SavedState *)*FMUstate);
    *FMUstate = state; /* checked when set: a damaged state is refused by fmi2SetFMUstate */
    return fmi2OK;
}
