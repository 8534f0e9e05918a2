/*
 * FMI 2.0 status shim for the project's pythonfmu FMUs.
 *
 * pythonfmu turns a Python exception into fmi2Fatal and a do_step that returns
 * False into fmi2Discard; it has no way to return fmi2Error. The slaves of this
 * project never raise: they log a message with status fmi2Error and return.
 * This library is the FMU's binary: it loads pythonfmu's library
 * (libpythonfmu-export.so, next to it), forwards every fmi2 call, and returns
 * fmi2Error from any call during which the FMU logged an error, so that an
 * importer sees a bad parameter or input as fmi2Error with the logged reason.
 * Messages of status fmi2OK reach the importer's logger only while logging is
 * on; warnings and errors always do.
 *
 * The shim also keeps the FMI 2.0 calling sequence (section 4.2.4 of the
 * standard): it tracks each instance's state and refuses a call outside the
 * states the table allows (fmi2Error, "fmi2DoStep is not allowed in state
 * terminated") before it reaches pythonfmu, which checks none. The table is
 * auv_cosim/fmi/calling_sequence.py, compiled in as fmi2_calling_sequence.h
 * (auv_cosim/builder/fmus.py writes it). After fmi2SetFMUstate the instance is in
 * the state the FMU state was taken in, which the slave reports in a log message
 * of category STATE_REPORT_CATEGORY (taken here, never passed on).
 *
 * Neither library is ever unloaded (this one is linked with -z nodelete, the
 * other opened with RTLD_NODELETE): importers such as fmpy dlclose an FMU's
 * binary when it is freed, and unloading pythonfmu's library runs the
 * use-after-free described at register_python_finalizer; the exit handler
 * registered there must also stay valid until the process ends.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi2_calling_sequence.h"

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions importer;
    fmi2CallbackFunctions to_inner;
    fmi2Boolean logging_on;
    int error_logged;
    unsigned state;          /* the instance's state in the calling sequence: one STATE_ bit */
    unsigned reported_state; /* the state the slave reported after setting an FMU state; 0: none */
    char last_error[1024];   /* the last error message logged */
    char cause[512];         /* the error message that put the instance in state error */
    char *instance_name;     /* for the messages the shim logs itself */
} Shim;

static struct {
    void *library;
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;
    fmi2GetVersionTYPE *GetVersion;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} inner;

static char load_error[8448];
static pthread_once_t load_once = PTHREAD_ONCE_INIT;

/* pythonfmu's library keeps its interpreter state in a static shared_ptr and resets it
 * again from a destructor (finalizePythonInterpreter) that runs in _dl_fini, after exit()
 * has already run the shared_ptr's own destructor: a write into freed memory at every
 * process exit, which corrupts the heap and makes glibc abort at random. Resetting it
 * from an exit handler registered after the library was loaded runs before that
 * destructor; both later calls then find it empty. */
static void register_python_finalizer(void *library)
{
    void (*finalize)(void) = (void (*)(void))dlsym(library, "finalizePythonInterpreter");
    if (finalize != NULL) atexit(finalize);
}

static void load_inner(void)
{
    Dl_info info;
    if (!dladdr((void *)&load_inner, &info) || info.dli_fname == NULL) {
        snprintf(load_error, sizeof load_error, "status shim: cannot locate its own library");
        return;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    size_t dir_length = slash ? (size_t)(slash - path + 1) : 0;
    snprintf(path + dir_length, sizeof path - dir_length, "libpythonfmu-export.so");
    inner.library = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (inner.library == NULL) {
        snprintf(load_error, sizeof load_error, "status shim: cannot load %s: %s", path, dlerror());
        return;
    }
    register_python_finalizer(inner.library);
#define BIND(name) inner.name = (fmi2##name##TYPE *)dlsym(inner.library, "fmi2" #name)
    BIND(GetTypesPlatform); BIND(GetVersion); BIND(SetDebugLogging); BIND(Instantiate);
    BIND(FreeInstance); BIND(SetupExperiment); BIND(EnterInitializationMode);
    BIND(ExitInitializationMode); BIND(Terminate); BIND(Reset); BIND(GetReal); BIND(GetInteger);
    BIND(GetBoolean); BIND(GetString); BIND(SetReal); BIND(SetInteger); BIND(SetBoolean);
    BIND(SetString); BIND(GetFMUstate); BIND(SetFMUstate); BIND(FreeFMUstate);
    BIND(SerializedFMUstateSize); BIND(SerializeFMUstate); BIND(DeSerializeFMUstate);
    BIND(GetDirectionalDerivative); BIND(SetRealInputDerivatives); BIND(GetRealOutputDerivatives);
    BIND(DoStep); BIND(CancelStep); BIND(GetStatus); BIND(GetRealStatus); BIND(GetIntegerStatus);
    BIND(GetBooleanStatus); BIND(GetStringStatus);
#undef BIND
}

static int loaded(void)
{
    pthread_once(&load_once, load_inner);
    return inner.library != NULL;
}

/* The STATE_ bit of a state name, or 0 for none. */
static unsigned state_named(const char *name)
{
    for (unsigned bit = 0; bit < STATE_COUNT; bit++)
        if (strcmp(STATE_NAMES[bit], name) == 0) return 1u << bit;
    return 0;
}

static const char *state_name(unsigned state)
{
    for (unsigned bit = 0; bit < STATE_COUNT; bit++)
        if (state == 1u << bit) return STATE_NAMES[bit];
    return "unknown";
}

static void shim_logger(fmi2ComponentEnvironment environment, fmi2String instance_name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    Shim *shim = (Shim *)environment;
    if (category != NULL && strcmp(category, STATE_REPORT_CATEGORY) == 0) {
        shim->reported_state = state_named(message);
        return;
    }
    if (status >= fmi2Error) shim->error_logged = 1;
    if (shim->importer.logger == NULL || (status == fmi2OK && !shim->logging_on)) return;
    va_list args;
    va_start(args, message);
    char fixed[1024];
    char *text = fixed;
    int length = vsnprintf(fixed, sizeof fixed, message, args);
    va_end(args);
    if (length >= (int)sizeof fixed && (text = malloc((size_t)length + 1)) != NULL) {
        va_start(args, message);
        vsnprintf(text, (size_t)length + 1, message, args);
        va_end(args);
    }
    if (status >= fmi2Error) snprintf(shim->last_error, sizeof shim->last_error, "%.1023s", text ? text : fixed);
    shim->importer.logger(shim->importer.componentEnvironment, instance_name, status, category, "%s",
                          text ? text : fixed);
    if (text != fixed) free(text);
}

static void shim_step_finished(fmi2ComponentEnvironment environment, fmi2Status status)
{
    Shim *shim = (Shim *)environment;
    if (shim->importer.stepFinished) shim->importer.stepFinished(shim->importer.componentEnvironment, status);
}

/* The instance's state after a call that returned status: error after fmi2Error, fatal after fmi2Fatal,
 * else next (0: unchanged). */
static fmi2Status settle(Shim *shim, fmi2Status status, unsigned next)
{
    if (status == fmi2Fatal) {
        shim->state = STATE_fatal;
    } else if (status == fmi2Error && shim->state != STATE_fatal) {
        if (shim->state != STATE_error) snprintf(shim->cause, sizeof shim->cause, "%.511s", shim->last_error);
        shim->state = STATE_error;
    } else if (status < fmi2Error && next != 0) {
        shim->state = next;
    }
    return status;
}

/* Log an error from the shim itself (the instance then is in state error): "<instance>: <call>: <why>". */
static fmi2Status refuse(Shim *shim, const char *call, const char *why)
{
    snprintf(shim->last_error, sizeof shim->last_error, "%.200s: %s: %.250s", shim->instance_name, call, why);
    if (shim->importer.logger != NULL)
        shim->importer.logger(shim->importer.componentEnvironment, shim->instance_name, fmi2Error,
                              "logStatusError", "%s", shim->last_error);
    return settle(shim, fmi2Error, 0);
}

/* 1 if the instance's state is one of states; else logs "<call> is not allowed in state <state>" and leaves
 * the instance in state error (fatal stays fatal), as any call returning fmi2Error does. */
static int allowed(Shim *shim, unsigned states, const char *call)
{
    if (shim->state & states) return 1;
    int length = snprintf(shim->last_error, sizeof shim->last_error, "%.200s: %s is not allowed in state %s",
                          shim->instance_name, call, state_name(shim->state));
    if (shim->state == STATE_error && length >= 0 && (size_t)length < sizeof shim->last_error)
        snprintf(shim->last_error + length, sizeof shim->last_error - (size_t)length, " (entered on: %s)",
                 shim->cause);
    if (shim->importer.logger != NULL)
        shim->importer.logger(shim->importer.componentEnvironment, shim->instance_name, fmi2Error,
                              "logStatusError", "%s", shim->last_error);
    settle(shim, fmi2Error, 0);
    return 0;
}

#define CHECK_STATE(name)                                                             \
    Shim *shim = (Shim *)c;                                                           \
    if (shim == NULL) return fmi2Error;                                               \
    if (!allowed(shim, ALLOWED_fmi2##name, "fmi2" #name)) return fmi2Error

/* Call the inner library's function on the instance (the errors it logs are counted from here). */
#define CALL_INNER(name, ...)                                                         \
    (shim->error_logged = 0, inner.name(shim->inner, ##__VA_ARGS__))

/* The status of a forwarded call: fmi2Error if the FMU logged an error during it. */
static fmi2Status logged(const Shim *shim, fmi2Status status)
{
    return status < fmi2Error && shim->error_logged ? fmi2Error : status;
}

/* Forward a call on component c allowed in its state; next: the state after fmi2OK (0: unchanged). */
#define FORWARD(name, next, ...)                                                      \
    do {                                                                              \
        CHECK_STATE(name);                                                            \
        fmi2Status status = CALL_INNER(name, ##__VA_ARGS__);                          \
        return settle(shim, logged(shim, status), next);                              \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return loaded() ? inner.GetTypesPlatform() : fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return loaded() ? inner.GetVersion() : fmi2Version; }

/* The folder of a file: URI (file:///a/b, file:/a/b), percent-decoded, into path; 0 if it is none. */
static int uri_path(const char *uri, char *path, size_t size)
{
    if (uri == NULL || strncmp(uri, "file:", 5) != 0) return 0;
    const char *at = uri + 5;
    if (strncmp(at, "///", 3) == 0) at += 2;
    else if (strncmp(at, "//localhost/", 12) == 0) at += 11;
    size_t length = 0;
    for (; *at != '\0' && length + 1 < size; at++) {
        unsigned value;
        if (*at == '%' && sscanf(at + 1, "%2x", &value) == 1) {
            path[length++] = (char)value;
            at += 2;
        } else
            path[length++] = *at;
    }
    path[length] = '\0';
    return length > 0;
}

/* 1 with the reason if the FMU's resources hold the GUID it was built with (auv_cosim/build/fmus.py,
 * GUID_RESOURCE) and guid is another one; 0 otherwise (also when the resource cannot be read). */
static int guid_mismatch(const char *guid, const char *resources, char *why, size_t size)
{
    char path[4096], own[128] = "";
    if (!uri_path(resources, path, sizeof path - 32)) return 0;
    strcat(path, "/auv_cosim_guid");
    FILE *file = fopen(path, "r");
    if (file == NULL) return 0;
    size_t read = fread(own, 1, sizeof own - 1, file);
    fclose(file);
    own[read] = '\0';
    if (guid != NULL && strcmp(guid, own) == 0) return 0;
    snprintf(why, size, "GUID %.64s is not this FMU's %s (its modelDescription.xml and binary do not belong "
             "together)", guid ? guid : "(NULL)", own);
    return 1;
}

fmi2Component fmi2Instantiate(fmi2String instance_name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging_on)
{
    if (!loaded()) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instance_name, fmi2Fatal, "logStatusFatal", "%s",
                              load_error);
        else
            fprintf(stderr, "%s\n", load_error);
        return NULL;
    }
    if (functions == NULL) return NULL;
    char why[400];
    if (guid_mismatch(guid, resources, why, sizeof why)) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instance_name, fmi2Error, "logStatusError",
                              "%s: fmi2Instantiate: %s", instance_name ? instance_name : "?", why);
        return NULL;
    }
    Shim *shim = calloc(1, sizeof *shim);
    if (shim == NULL) return NULL;
    shim->importer = *functions;
    shim->to_inner = *functions;
    shim->to_inner.logger = shim_logger;
    shim->to_inner.stepFinished = functions->stepFinished ? shim_step_finished : NULL;
    shim->to_inner.componentEnvironment = shim;
    shim->logging_on = logging_on;
    shim->state = STATE_instantiated;
    shim->instance_name = strdup(instance_name ? instance_name : "");
    shim->inner = inner.Instantiate(instance_name, type, guid, resources, &shim->to_inner, visible, fmi2True);
    if (shim->inner == NULL || shim->instance_name == NULL) {
        if (shim->inner != NULL) inner.FreeInstance(shim->inner);
        free(shim->instance_name);
        free(shim);
        return NULL;
    }
    return shim;
}

/* 1 if s is well-formed UTF-8 (no overlong forms, no surrogates, at most U+10FFFF), else 0. */
static int is_utf8(const unsigned char *s)
{
    while (*s) {
        unsigned int c = *s, length = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
        if (length == 0) return 0;
        unsigned long code = length == 1 ? c : c & (0x7F >> length);
        for (unsigned int k = 1; k < length; k++) {
            if ((s[k] & 0xC0) != 0x80) return 0;
            code = (code << 6) | (s[k] & 0x3F);
        }
        static const unsigned long smallest[5] = {0, 0, 0x80, 0x800, 0x10000};
        if (code < smallest[length] || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
        s += length;
    }
    return 1;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim *shim = (Shim *)c;
    if (shim == NULL || !allowed(shim, ALLOWED_fmi2FreeInstance, "fmi2FreeInstance")) return;
    inner.FreeInstance(shim->inner);
    free(shim->instance_name);
    free(shim);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean logging_on, size_t n, const fmi2String categories[])
{
    CHECK_STATE(SetDebugLogging);
    shim->logging_on = logging_on;
    return settle(shim, logged(shim, CALL_INNER(SetDebugLogging, fmi2True, n, categories)), 0);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start_time, fmi2Boolean stop_time_defined, fmi2Real stop_time)
{
    FORWARD(SetupExperiment, 0, tolerance_defined, tolerance, start_time, stop_time_defined, stop_time);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(EnterInitializationMode, STATE_initializationMode); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(ExitInitializationMode, STATE_stepComplete); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(Terminate, STATE_terminated); }
fmi2Status fmi2Reset(fmi2Component c) { FORWARD(Reset, STATE_instantiated); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{ FORWARD(GetReal, 0, vr, n, value); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{ FORWARD(GetInteger, 0, vr, n, value); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{ FORWARD(GetBoolean, 0, vr, n, value); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{ FORWARD(GetString, 0, vr, n, value); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{ FORWARD(SetReal, 0, vr, n, value); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[])
{ FORWARD(SetInteger, 0, vr, n, value); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[])
{ FORWARD(SetBoolean, 0, vr, n, value); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[])
{
    CHECK_STATE(SetString);
    for (size_t k = 0; k < n; k++) {
        int missing = value == NULL || value[k] == NULL;
        if (missing || !is_utf8((const unsigned char *)value[k])) {
            char why[96];
            snprintf(why, sizeof why, "the value for value reference %u is %s", vr ? vr[k] : 0,
                     missing ? "a NULL pointer" : "not UTF-8 text (a String must be)");
            return refuse(shim, "fmi2SetString", why);
        }
    }
    return settle(shim, logged(shim, CALL_INNER(SetString, vr, n, value)), 0);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CHECK_STATE(GetFMUstate);
    if (state == NULL) return refuse(shim, "fmi2GetFMUstate", "the pointer for the FMU state is NULL");
    return settle(shim, logged(shim, CALL_INNER(GetFMUstate, state)), 0);
}

/* After a successful fmi2SetFMUstate the instance is in the state the FMU state was taken in, as the slave
 * reports it (a slave that reports none keeps the instance's state). */
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    CHECK_STATE(SetFMUstate);
    if (state == NULL) return refuse(shim, "fmi2SetFMUstate", "the FMU state is NULL (none was got or deserialised)");
    shim->reported_state = 0;
    fmi2Status status = logged(shim, CALL_INNER(SetFMUstate, state));
    return settle(shim, status, shim->reported_state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CHECK_STATE(FreeFMUstate);
    if (state == NULL || *state == NULL) return fmi2OK; /* FMI 2.0: freeing no state does nothing */
    return settle(shim, logged(shim, CALL_INNER(FreeFMUstate, state)), 0);
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{ FORWARD(SerializedFMUstateSize, 0, state, size); }
/* pythonfmu copies the state into the array whatever its size: the shim refuses an array too small for it
 * (fmi2SerializedFMUstateSize) before pythonfmu writes past its end. */
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    CHECK_STATE(SerializeFMUstate);
    if (state == NULL || bytes == NULL)
        return refuse(shim, "fmi2SerializeFMUstate", state == NULL ? "the FMU state is NULL" : "the byte array is NULL");
    size_t needed = 0;
    fmi2Status status = logged(shim, CALL_INNER(SerializedFMUstateSize, state, &needed));
    if (status != fmi2OK)
        return settle(shim, status, 0);
    if (size < needed) {
        char why[160];
        snprintf(why, sizeof why, "the array holds %zu bytes, the state needs %zu (fmi2SerializedFMUstateSize)", size,
                 needed);
        return refuse(shim, "fmi2SerializeFMUstate", why);
    }
    return settle(shim, logged(shim, CALL_INNER(SerializeFMUstate, state, bytes, size)), 0);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    CHECK_STATE(DeSerializeFMUstate);
    if (state == NULL || (bytes == NULL && size > 0))
        return refuse(shim, "fmi2DeSerializeFMUstate", "a NULL pointer for the bytes or the state");
    return settle(shim, logged(shim, CALL_INNER(DeSerializeFMUstate, bytes, size, state)), 0);
}

/* Calls the FMU's capability flags exclude (modelDescription.xml): allowed in the state, refused as unsupported. */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t n_unknown,
                                        const fmi2ValueReference known[], size_t n_known,
                                        const fmi2Real dv_known[], fmi2Real dv_unknown[])
{
    CHECK_STATE(GetDirectionalDerivative);
    (void)unknown, (void)n_unknown, (void)known, (void)n_known, (void)dv_known, (void)dv_unknown;
    return refuse(shim, "fmi2GetDirectionalDerivative", "the FMU provides no directional derivatives "
                                                        "(providesDirectionalDerivative is false)");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    CHECK_STATE(SetRealInputDerivatives);
    (void)vr, (void)n, (void)order, (void)value;
    return refuse(shim, "fmi2SetRealInputDerivatives", "the FMU holds its inputs over a step and cannot "
                                                       "interpolate them (canInterpolateInputs is false)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[])
{
    CHECK_STATE(GetRealOutputDerivatives);
    (void)vr, (void)n, (void)order, (void)value;
    return refuse(shim, "fmi2GetRealOutputDerivatives", "the FMU provides no output derivatives "
                                                        "(maxOutputDerivativeOrder is 0)");
}

/* fmi2DoStep: after fmi2OK stepComplete, after fmi2Discard stepFailed, while fmi2Pending stepInProgress. */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real current_time, fmi2Real step_size, fmi2Boolean no_prior_state)
{
    CHECK_STATE(DoStep);
    fmi2Status status = logged(shim, CALL_INNER(DoStep, current_time, step_size, no_prior_state));
    unsigned next = status == fmi2Discard ? STATE_stepFailed : status == fmi2Pending ? STATE_stepInProgress
                                                                                       : STATE_stepComplete;
    return settle(shim, status, next);
}
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(CancelStep, STATE_stepCanceled); }

/* FMI 2.0, section 4.2.3: a status the slave cannot give is answered with fmi2Discard. fmi2DoStep of these
 * FMUs completes within the call and refuses with fmi2Error: no pending step, no last successful time of a
 * discarded step, no request to terminate. */
static fmi2Status no_status(fmi2Component c, unsigned states, const char *call, fmi2StatusKind kind)
{
    Shim *shim = (Shim *)c;
    if (shim == NULL || !allowed(shim, states, call)) return fmi2Error;
    if (shim->importer.logger != NULL)
        shim->importer.logger(shim->importer.componentEnvironment, shim->instance_name, fmi2Discard,
                              "logStatusDiscard", "%s: %s: no status of kind %d: fmi2DoStep always completes "
                              "within the call (never fmi2Pending or fmi2Discard)", shim->instance_name, call,
                              (int)kind);
    return fmi2Discard;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value)
{ (void)value; return no_status(c, ALLOWED_fmi2GetStatus, "fmi2GetStatus", kind); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value)
{ (void)value; return no_status(c, ALLOWED_fmi2GetRealStatus, "fmi2GetRealStatus", kind); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value)
{ (void)value; return no_status(c, ALLOWED_fmi2GetIntegerStatus, "fmi2GetIntegerStatus", kind); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value)
{ (void)value; return no_status(c, ALLOWED_fmi2GetBooleanStatus, "fmi2GetBooleanStatus", kind); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value)
{ (void)value; return no_status(c, ALLOWED_fmi2GetStringStatus, "fmi2GetStringStatus", kind); }
