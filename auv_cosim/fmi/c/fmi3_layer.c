/*
 * The FMI 3.0 co-simulation functions of every native auv-cosim FMU, over the FMI 2.0 layer (fmi2_layer.c).
 *
 * An FMI 3.0 FMU of this project is the FMI 2.0 native FMU's C, unchanged (the same model.c, fmi2_layer.c,
 * values.c, fmu_state.c and generated variable table), with this file on top: every fmi3 function checks
 * what FMI 3.0 adds to the call and forwards it to its FMI 2.0 twin, so that the numbers, the checks of
 * parameters and inputs, the state machine and the FMU state (its bytes too) are the FMI 2.0 FMU's by
 * construction. What FMI 3.0 changes:
 * - fmi3InstantiateCoSimulation: an instantiationToken for the GUID; eventModeUsed and required intermediate
 *   variables are refused (hasEventMode and providesIntermediateUpdate are false); the logger is FMI 3.0's
 *   logMessage, reached through the FMI 2.0 layer's logger (log_message_forward below);
 * - fmi3EnterInitializationMode takes the experiment (fmi2SetupExperiment's arguments);
 * - Float64, Int32, Boolean and String for Real, Integer, Boolean and String, with nValues checked against
 *   the number of value references (every variable is a scalar); fmi3Boolean is a bool, converted;
 * - the independent variable time, value reference TIME_VR (one past the last variable: the variables keep
 *   the FMI 2.0 FMU's value references): read by fmi3GetFloat64, never set;
 * - fmi3DoStep's outputs (never an event, never early, lastSuccessfulTime the FMU's time);
 * - no variable of any other type, no clocks, event mode, configuration mode, derivatives or model exchange:
 *   those functions give fmi3Error naming why.
 * The FMI 2.0 layer's messages name FMI 2.0's functions, states and terms; they reach the importer in FMI
 * 3.0's (TRANSLATIONS). The FMI 2.0 functions stay inside the binary: only the fmi3 functions are exported
 * (the linker's version script fmi3_exports.map).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "layer.h"

/* The independent variable time: its value reference, one past the FMU's variables. */
#define TIME_VR ((fmi3ValueReference)fmu_info.variable_count)

/* What an instance keeps of FMI 3.0: its importer's environment and logger (the FMI 2.0 layer's instance
 * holds it as its componentEnvironment). */
typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Fmi3Environment;

/* The FMI 2.0 layer's words and their FMI 3.0 names, the first that matches at a position taken. */
static const char *const TRANSLATIONS[][2] = {
    {"fmi2Instantiate", "fmi3InstantiateCoSimulation"},
    {"fmi2SetupExperiment", "fmi3EnterInitializationMode"},
    {"fmi2GetReal", "fmi3GetFloat64"},
    {"fmi2SetReal", "fmi3SetFloat64"},
    {"fmi2GetInteger", "fmi3GetInt32"},
    {"fmi2SetInteger", "fmi3SetInt32"},
    {"fmi2GetFMUstate", "fmi3GetFMUState"},
    {"fmi2SetFMUstate", "fmi3SetFMUState"},
    {"fmi2FreeFMUstate", "fmi3FreeFMUState"},
    {"fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"},
    {"fmi2SerializeFMUstate", "fmi3SerializeFMUState"},
    {"fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"},
    {"fmi2", "fmi3"}, /* the others keep their names: fmi3DoStep, fmi3Terminate, fmi3Reset, ... */
    {"GUID", "instantiationToken"},
    {"stepComplete", "stepMode"},
    {"FMI 2.0", "FMI 3.0"},
    {" Real variable", " Float64 variable"},
    {" Integer variable", " Int32 variable"},
};

static void translate(const char *text, char *translated, size_t size)
{
    size_t at = 0;
    while (*text != '\0' && at + 1 < size) {
        const char *replacement = NULL;
        size_t length = 0;
        for (size_t i = 0; i < sizeof TRANSLATIONS / sizeof TRANSLATIONS[0] && replacement == NULL; i++) {
            length = strlen(TRANSLATIONS[i][0]);
            if (strncmp(text, TRANSLATIONS[i][0], length) == 0)
                replacement = TRANSLATIONS[i][1];
        }
        if (replacement == NULL) {
            translated[at++] = *text++;
            continue;
        }
        at += (size_t)snprintf(translated + at, size - at, "%s", replacement);
        text += length;
    }
    translated[at < size ? at : size - 1] = '\0';
}

/* The FMI 2.0 layer's logger: the message, in FMI 3.0's words, to the importer's logMessage. */
static void log_message_forward(fmi2ComponentEnvironment environment, fmi2String instance_name, fmi2Status status,
                                fmi2String category, fmi2String format, ...)
{
    const Fmi3Environment *fmi3 = (const Fmi3Environment *)environment;
    char text[10 * MESSAGE_SIZE], translated[12 * MESSAGE_SIZE];
    va_list arguments;
    (void)instance_name; /* the layer's messages start with it */
    if (fmi3 == NULL || fmi3->log_message == NULL)
        return;
    va_start(arguments, format);
    vsnprintf(text, sizeof text, format, arguments);
    va_end(arguments);
    translate(text, translated, sizeof translated);
    fmi3->log_message(fmi3->environment, (fmi3Status)status, category, translated);
}

/* -- the FMI 3.0 checks of a call -------------------------------------------------------------------- */
static const char *mode_name(Mode mode)
{
    for (int bit = 0; bit < STATE_COUNT; bit++)
        if (mode == 1u << bit)
            return mode == STATE_stepComplete ? "stepMode" : STATE_NAMES[bit];
    return "unknown";
}

/* 0 if the call is legal in the instance's state (allowed: the mask of its FMI 2.0 twin); else 1, logged. */
static int illegal(Instance *instance, unsigned allowed, const char *function)
{
    if (allowed & instance->mode)
        return 0;
    log_error(instance, "%s: %s is not allowed in state %s", instance->instance_name, function,
              mode_name(instance->mode));
    return 1;
}

/* nValues must be nValueReferences: every variable is a scalar. */
static int bad_count(Instance *instance, size_t nvr, size_t n_values, const char *function)
{
    if (n_values == nvr)
        return 0;
    log_error(instance, "%s: %s: %zu values for %zu value references (every variable is a scalar: nValues must "
              "be nValueReferences)", instance->instance_name, function, n_values, nvr);
    return 1;
}

/* fmi3Error naming what the FMU does not provide, and why (its modelDescription.xml says so). */
static fmi3Status not_provided(fmi3Instance c, const char *function, const char *why)
{
    Instance *instance = (Instance *)c;
    if (instance != NULL)
        log_error(instance, "%s: %s is not provided: %s", instance->instance_name, function, why);
    return fmi3Error;
}

static const char *const NO_SUCH_TYPE = "the FMU has Float64, Int32, Boolean and String variables only";

/* A getter or setter of a type the FMU has no variable of: legal with no value reference, else fmi3Error. */
static fmi3Status no_variable_of(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, unsigned allowed,
                                 const char *function, const char *type)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || illegal(instance, allowed, function))
        return fmi3Error;
    if (nvr == 0)
        return fmi3OK;
    log_error(instance, "%s: %s: value reference %u is not a %s variable (%s)", instance->instance_name, function,
              vr ? (unsigned)vr[0] : 0u, type, NO_SUCH_TYPE);
    return fmi3Error;
}

/* -- creation ----------------------------------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return (fmi3Status)fmi2SetDebugLogging(instance, loggingOn ? fmi2True : fmi2False, nCategories, categories);
}

/* Log a refusal of fmi3InstantiateCoSimulation, before there is an instance. */
static void refuse_instance(fmi3InstanceEnvironment environment, fmi3LogMessageCallback log_message,
                            fmi3String name, const char *why)
{
    char text[2 * MESSAGE_SIZE];
    if (log_message == NULL)
        return;
    snprintf(text, sizeof text, "%s: fmi3InstantiateCoSimulation: %s", name ? name : "?", why);
    log_message(environment, fmi3Error, "logStatusError", text);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)earlyReturnAllowed; /* the FMU never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        refuse_instance(instanceEnvironment, logMessage, instanceName, "eventModeUsed is true, but the FMU has no "
                        "event mode (hasEventMode is false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        refuse_instance(instanceEnvironment, logMessage, instanceName, "intermediate variables are required, but "
                        "the FMU provides no intermediate update (providesIntermediateUpdate is false)");
        return NULL;
    }
    Fmi3Environment *fmi3 = calloc(1, sizeof *fmi3);
    if (fmi3 == NULL) {
        refuse_instance(instanceEnvironment, logMessage, instanceName, "out of memory");
        return NULL;
    }
    fmi3->environment = instanceEnvironment;
    fmi3->log_message = logMessage;
    const fmi2CallbackFunctions callbacks = {log_message_forward, NULL, NULL, NULL, fmi3};
    fmi2Component instance = fmi2Instantiate(instanceName, fmi2CoSimulation, instantiationToken, resourcePath,
                                             &callbacks, visible ? fmi2True : fmi2False,
                                             loggingOn ? fmi2True : fmi2False);
    if (instance == NULL)
        free(fmi3);
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    refuse_instance(instanceEnvironment, logMessage, instanceName, "fmi3InstantiateModelExchange: the FMU is a "
                    "co-simulation FMU only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn, (void)clockUpdate;
    (void)lockPreemption, (void)unlockPreemption;
    refuse_instance(instanceEnvironment, logMessage, instanceName, "fmi3InstantiateScheduledExecution: the FMU is a "
                    "co-simulation FMU only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || illegal(instance, ALLOWED_fmi2FreeInstance, "fmi3FreeInstance"))
        return;
    Fmi3Environment *fmi3 = (Fmi3Environment *)instance->callbacks.componentEnvironment;
    fmi2FreeInstance(instance);
    free(fmi3);
}

/* -- initialisation, termination ------------------------------------------------------------------------ */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    fmi2Status status = fmi2SetupExperiment(instance, toleranceDefined ? fmi2True : fmi2False, tolerance, startTime,
                                            stopTimeDefined ? fmi2True : fmi2False, stopTime);
    return (fmi3Status)(status == fmi2OK ? fmi2EnterInitializationMode(instance) : status);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return (fmi3Status)fmi2ExitInitializationMode(instance); /* then in step mode: no event mode */
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)fmi2Terminate(instance); }

fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)fmi2Reset(instance); }

/* -- Float64: the Reals, and time ---------------------------------------------------------------------- */
static int has_time(const fmi3ValueReference vr[], size_t nvr)
{
    for (size_t i = 0; vr != NULL && i < nvr; i++)
        if (vr[i] == TIME_VR)
            return 1;
    return 0;
}

/* One value at a time, time among them: the FMU's time (the start time in initialisation mode). */
static fmi3Status get_with_time(Instance *instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[])
{
    if (illegal(instance, ALLOWED_fmi2GetReal, "fmi3GetFloat64"))
        return fmi3Error;
    if (values == NULL) {
        log_error(instance, "%s: fmi3GetFloat64: %zu value references but the value array is NULL",
                  instance->instance_name, nvr);
        return fmi3Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == TIME_VR)
            values[i] = instance->mode == STATE_initializationMode ? instance->start_time : instance->time;
        else if (fmi2GetReal(instance, &vr[i], 1, &values[i]) != fmi2OK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || bad_count(instance, nvr, nValues, "fmi3GetFloat64"))
        return fmi3Error;
    if (has_time(vr, nvr))
        return get_with_time(instance, vr, nvr, values);
    return (fmi3Status)fmi2GetReal(c, vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || bad_count(instance, nvr, nValues, "fmi3SetFloat64"))
        return fmi3Error;
    if (has_time(vr, nvr)) {
        log_error(instance, "%s: fmi3SetFloat64: value reference %u is time, the independent variable: it cannot "
                  "be set", instance->instance_name, (unsigned)TIME_VR);
        return fmi3Error;
    }
    return (fmi3Status)fmi2SetReal(c, vr, nvr, values);
}

/* -- Int32, Boolean, String ---------------------------------------------------------------------------- */
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    if (c == NULL || bad_count((Instance *)c, nvr, nValues, "fmi3GetInt32"))
        return fmi3Error;
    return (fmi3Status)fmi2GetInteger(c, vr, nvr, (fmi2Integer *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    if (c == NULL || bad_count((Instance *)c, nvr, nValues, "fmi3SetInt32"))
        return fmi3Error;
    return (fmi3Status)fmi2SetInteger(c, vr, nvr, (const fmi2Integer *)values);
}

/* fmi3Boolean is a bool, fmi2Boolean an int: the values go through a copy (Booleans are parameters, set and
 * read outside the steps). */
static fmi2Boolean *boolean_copy(Instance *instance, size_t nvr, const char *function)
{
    fmi2Boolean *copy = calloc(nvr ? nvr : 1, sizeof *copy);
    if (copy == NULL)
        log_error(instance, "%s: %s: out of memory", instance->instance_name, function);
    return copy;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || bad_count(instance, nvr, nValues, "fmi3GetBoolean"))
        return fmi3Error;
    fmi2Boolean *copy = boolean_copy(instance, nvr, "fmi3GetBoolean");
    if (copy == NULL)
        return fmi3Error;
    fmi2Status status = fmi2GetBoolean(c, vr, nvr, values ? copy : NULL);
    for (size_t i = 0; status == fmi2OK && i < nvr; i++)
        values[i] = copy[i] != fmi2False;
    free(copy);
    return (fmi3Status)status;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL || bad_count(instance, nvr, nValues, "fmi3SetBoolean"))
        return fmi3Error;
    fmi2Boolean *copy = boolean_copy(instance, nvr, "fmi3SetBoolean");
    if (copy == NULL)
        return fmi3Error;
    for (size_t i = 0; values != NULL && i < nvr; i++)
        copy[i] = values[i] ? fmi2True : fmi2False;
    fmi2Status status = fmi2SetBoolean(c, vr, nvr, values ? copy : NULL);
    free(copy);
    return (fmi3Status)status;
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues)
{
    if (c == NULL || bad_count((Instance *)c, nvr, nValues, "fmi3GetString"))
        return fmi3Error;
    return (fmi3Status)fmi2GetString(c, vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues)
{
    if (c == NULL || bad_count((Instance *)c, nvr, nValues, "fmi3SetString"))
        return fmi3Error;
    return (fmi3Status)fmi2SetString(c, vr, nvr, values);
}

/* -- the types the FMU has no variable of ---------------------------------------------------------------- */
#define NO_GETTER(function, type, ctype)                                                                        \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, ctype values[], size_t nValues) \
    {                                                                                                           \
        (void)values, (void)nValues;                                                                            \
        return no_variable_of(c, vr, nvr, ALLOWED_fmi2GetReal, #function, type);                                \
    }
#define NO_SETTER(function, type, ctype)                                                                        \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const ctype values[],        \
                        size_t nValues)                                                                         \
    {                                                                                                           \
        (void)values, (void)nValues;                                                                            \
        return no_variable_of(c, vr, nvr, ALLOWED_fmi2SetReal, #function, type);                                \
    }
NO_GETTER(fmi3GetFloat32, "Float32", fmi3Float32)
NO_GETTER(fmi3GetInt8, "Int8", fmi3Int8)
NO_GETTER(fmi3GetUInt8, "UInt8", fmi3UInt8)
NO_GETTER(fmi3GetInt16, "Int16", fmi3Int16)
NO_GETTER(fmi3GetUInt16, "UInt16", fmi3UInt16)
NO_GETTER(fmi3GetUInt32, "UInt32", fmi3UInt32)
NO_GETTER(fmi3GetInt64, "Int64", fmi3Int64)
NO_GETTER(fmi3GetUInt64, "UInt64", fmi3UInt64)
NO_SETTER(fmi3SetFloat32, "Float32", fmi3Float32)
NO_SETTER(fmi3SetInt8, "Int8", fmi3Int8)
NO_SETTER(fmi3SetUInt8, "UInt8", fmi3UInt8)
NO_SETTER(fmi3SetInt16, "Int16", fmi3Int16)
NO_SETTER(fmi3SetUInt16, "UInt16", fmi3UInt16)
NO_SETTER(fmi3SetUInt32, "UInt32", fmi3UInt32)
NO_SETTER(fmi3SetInt64, "Int64", fmi3Int64)
NO_SETTER(fmi3SetUInt64, "UInt64", fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return no_variable_of(c, vr, nvr, ALLOWED_fmi2GetReal, "fmi3GetBinary", "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return no_variable_of(c, vr, nvr, ALLOWED_fmi2SetReal, "fmi3SetBinary", "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)values;
    return no_variable_of(c, vr, nvr, ALLOWED_fmi2GetReal, "fmi3GetClock", "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    (void)values;
    return no_variable_of(c, vr, nvr, ALLOWED_fmi2SetReal, "fmi3SetClock", "Clock");
}

/* -- stepping ------------------------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Instance *instance = (Instance *)c;
    if (instance == NULL)
        return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        log_error(instance, "%s: fmi3DoStep: the %s pointer is NULL", instance->instance_name,
                  !eventHandlingNeeded ? "eventHandlingNeeded" : !terminateSimulation ? "terminateSimulation"
                  : !earlyReturn ? "earlyReturn" : "lastSuccessfulTime");
        return fmi3Error;
    }
    fmi2Status status = fmi2DoStep(c, currentCommunicationPoint, communicationStepSize,
                                   noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = instance->time; /* the end of the step, or where the FMU stayed */
    return (fmi3Status)status;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    return not_provided(c, "fmi3EnterStepMode", "the FMU has no event mode (hasEventMode is false): it is in step "
                        "mode once initialisation mode is left");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return not_provided(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

/* -- the FMU state: the FMI 2.0 layer's, the same bytes ------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    return (fmi3Status)fmi2GetFMUstate(c, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) { return (fmi3Status)fmi2SetFMUstate(c, FMUState); }

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    return (fmi3Status)fmi2FreeFMUstate(c, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    return (fmi3Status)fmi2SerializedFMUstateSize(c, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    return (fmi3Status)fmi2SerializeFMUstate(c, FMUState, (fmi2Byte *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return (fmi3Status)fmi2DeSerializeFMUstate(c, (const fmi2Byte *)serializedState, size, (fmi2FMUstate *)FMUState);
}

/* -- what the FMU does not provide (its modelDescription.xml) ------------------------------------------ */
static const char *const NO_DEPENDENCIES = "providesPerElementDependencies is false (the ModelStructure of "
                                           "modelDescription.xml gives the dependencies)";
static const char *const NO_CLOCKS = "the FMU has no clocks";
static const char *const NO_EVENT_MODE = "the FMU has no event mode (hasEventMode is false)";
static const char *const CO_SIMULATION_ONLY = "the FMU is a co-simulation FMU only (no model exchange)";

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return not_provided(c, "fmi3GetNumberOfVariableDependencies", NO_DEPENDENCIES);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return not_provided(c, "fmi3GetVariableDependencies", NO_DEPENDENCIES);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return not_provided(c, "fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return not_provided(c, "fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return not_provided(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return not_provided(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    return not_provided(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr, (void)nvr, (void)intervals;
    return not_provided(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    return not_provided(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return not_provided(c, "fmi3ActivateModelPartition", NO_CLOCKS);
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { return not_provided(c, "fmi3EnterEventMode", NO_EVENT_MODE); }

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return not_provided(c, "fmi3EvaluateDiscreteStates", NO_EVENT_MODE);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    return not_provided(c, "fmi3UpdateDiscreteStates", NO_EVENT_MODE);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    return not_provided(c, "fmi3EnterContinuousTimeMode", CO_SIMULATION_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return not_provided(c, "fmi3CompletedIntegratorStep", CO_SIMULATION_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    return not_provided(c, "fmi3SetTime", CO_SIMULATION_ONLY);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(c, "fmi3SetContinuousStates", CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives, (void)nContinuousStates;
    return not_provided(c, "fmi3GetContinuousStateDerivatives", CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators, (void)nEventIndicators;
    return not_provided(c, "fmi3GetEventIndicators", CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(c, "fmi3GetContinuousStates", CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals, (void)nContinuousStates;
    return not_provided(c, "fmi3GetNominalsOfContinuousStates", CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return not_provided(c, "fmi3GetNumberOfEventIndicators", CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return not_provided(c, "fmi3GetNumberOfContinuousStates", CO_SIMULATION_ONLY);
}
