/*
 * A whole system as one FMI 2.0 co-simulation FMU in plain C: the native system FMU.
 *
 * It does what the pythonfmu system FMU (auv_cosim/system_fmu/slave.py and system.py, with the status shim
 * auv_cosim/fmi/c/fmi2_status_shim.c) does, with the same variables, value references, DefaultExperiment and
 * messages, but needs no Python: its inner FMUs (the project's native FMUs, unpacked in resources/) are
 * loaded with dlopen (LoadLibrary on Windows: binaries/win64/<id>.dll) and stepped by the master's own C
 * loop, run_steps of auv_cosim/master/master_loop.c, included here unchanged, with the wiring, factors, offsets
 * and parameter bindings of the system's table (system_table.c, generated per system by
 * auv_cosim/builder/native_system_fmus.py).
 *
 * - Instantiation checks the GUID; the inner FMUs are loaded, instantiated, set up, given their bound
 *   parameters and initialised when initialisation mode is left (or when an output is read in it), in SSD
 *   Element order, each after its inputs were set from the outputs of those already initialised (the
 *   master's order and arithmetic, auv_cosim.master.run).
 * - A doStep of communicationStepSize runs communicationStepSize / step inner steps, a whole number of at
 *   most MAX_INNER_STEPS; any other step is refused with fmi2Error before an inner FMU is called.
 * - Errors are fmi2Error with a message naming the component, its FMU, the call, the time and the inner
 *   FMU's own message; the FMI 2.0 calling sequence is the project's table (fmi2_calling_sequence.h).
 * - The FMU state covers the parameters, the outputs and every inner FMU's serialised state; a state being
 *   set is untrusted bytes: every length is bounded, a checksum guards them, every field is checked, and
 *   the inner FMUs check their own parts. It is set into all inner FMUs or into none.
 */
#define _GNU_SOURCE
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi2_calling_sequence.h"
#include "system_table.h"

/* The shared libraries of the inner FMUs: dlopen (POSIX) or LoadLibrary (Windows), their binaries/<platform>/. */
#ifdef _WIN32
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#define PLATFORM "win64"
#define LIBRARY_SUFFIX ".dll"
#else
#include <dlfcn.h>
#define PLATFORM "linux64"
#define LIBRARY_SUFFIX ".so"
#endif

/* The base steps a run can count: long has 64 bits on Linux, 32 on Windows (LLP64). */
#if LONG_MAX > 0x7fffffffL
#define UNBOUNDED_STEPS (1L << 62) /* the last base step of a run with no stop time (auv_cosim/master/stepping.py) */
#define MAX_RUN_STEPS (1L << 53)   /* the time grid start + n h holds every whole n up to 2^53 */
#else
#define UNBOUNDED_STEPS LONG_MAX
#define MAX_RUN_STEPS (LONG_MAX / 2) /* 2^30 steps: 12 days at a 1 ms step */
#endif

/* The master's stepping loop (struct slave, run_steps), the one copy of the master's rule. */
#include "master_loop.c"

#define MAX_INNER_STEPS 1000000L /* per doStep (1000 s at a 1 ms step), as auv_cosim/system_fmu/slave.py */
#define ROWS 1024                /* result rows in the buffer: the current row goes back to the top when full */
#define MAX_MESSAGES 256         /* inner messages kept between two forwards; later ones are dropped */
#define TEXT_SIZE 4096
#define MAX_STATE_STRING (1L << 20) /* bytes of one String in a state being set */

static const char *const COUPLINGS[] = {"gauss-seidel", "jacobi"};
static const char *const STATUS_NAMES[] = {"fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal",
                                           "fmi2Pending"};
static const char *const LOG_CATEGORIES[] = {"logStatusOk", "logStatusWarning", "logStatusDiscard",
                                             "logStatusError", "logStatusFatal"};

/* -- one inner FMU ---------------------------------------------------------------------------------- */
typedef struct {
    void *library;
    fmi2Component component;
    int fatal; /* it returned fmi2Fatal: no further call, not even to free it */
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetRealTYPE *GetReal;
    fmi2DoStepTYPE *DoStep;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
} Inner;

typedef struct {
    char *instance; /* the inner instance (component) that logged it */
    int status;
    char *text;     /* whitespace collapsed */
} InnerMessage;

/* The inner FMUs of one run, from initialisation (or a restored state) to free. */
typedef struct {
    Inner *inner;
    int loaded;              /* inner FMUs instantiated so far */
    slave *slaves;           /* the master loop's table */
    long *in_index;          /* per component input: its column, relative to the current row */
    double *stage;           /* the staging arrays of the inputs */
    double *buffer;          /* ROWS rows of width doubles */
    long width;
    long current;            /* the outputs at the current time are buffer[current .. current + width) */
    long steps_done;         /* the current time is start_time + steps_done * step_size */
    int ready;               /* the loop's table is set (initialised, or a state restored) */
    fmi2CallbackFunctions callbacks; /* of every inner FMU: the logger keeps their messages in the run */
    InnerMessage messages[MAX_MESSAGES];
    int message_count;
} Run;

typedef union {
    double real;
    int integer; /* Integer, and Boolean as 0 or 1 */
    char *string;
} ParameterValue;

typedef struct {
    char *name;
    fmi2CallbackFunctions callbacks;
    int logging_on;
    unsigned state;          /* the calling sequence's state: one STATE_ bit */
    char last_error[TEXT_SIZE];
    char cause[512];         /* the error that put the instance into state error */
    int error_logged;        /* an error was logged during the current call */
    char resources[4096];    /* the folder of fmuResourceLocation */
    ParameterValue *values;  /* per parameter of the table */
    int coupling;            /* the index in COUPLINGS the run uses */
    int stop_defined;
    double stop_time;        /* s, from fmi2SetupExperiment */
    Run *run;                /* NULL before initialisation */
    int failed;              /* initialisation failed, for the reason in failure */
    char failure[TEXT_SIZE];
    int initializing, terminated;
    int has_next;            /* the fast path: the same step again, checked before */
    double next_time, last_step, stop_bound;
    long last_count;
} System;

/* -- text ------------------------------------------------------------------------------------------- */
/* Python's repr of a str (ASCII control characters escaped), as the pythonfmu system FMU's messages show it. */
static void repr_string(const char *text, char *out, size_t size)
{
    char quote = strchr(text, '\'') != NULL && strchr(text, '"') == NULL ? '"' : '\'';
    size_t at = 0;
    if (size < 8) {
        if (size) out[0] = '\0';
        return;
    }
    out[at++] = quote;
    for (const unsigned char *c = (const unsigned char *)text; *c && at + 6 < size; c++) {
        if (*c == '\\' || *c == (unsigned char)quote) {
            out[at++] = '\\';
            out[at++] = (char)*c;
        } else if (*c == '\n' || *c == '\r' || *c == '\t') {
            out[at++] = '\\';
            out[at++] = *c == '\n' ? 'n' : *c == '\r' ? 'r' : 't';
        } else if (*c < 0x20 || *c == 0x7f)
            at += (size_t)snprintf(out + at, size - at, "\\x%02x", *c);
        else
            out[at++] = (char)*c;
    }
    out[at++] = quote;
    out[at] = '\0';
}

/* repr of a parameter's value (float, int, bool or str), as Python writes it. */
static void repr_value(VariableType type, const ParameterValue *value, char *out, size_t size)
{
    if (type == TYPE_REAL)
        format_real(out, size, value->real);
    else if (type == TYPE_INTEGER)
        snprintf(out, size, "%d", value->integer);
    else if (type == TYPE_BOOLEAN)
        snprintf(out, size, "%s", value->integer ? "True" : "False");
    else
        repr_string(value->string, out, size);
}

static const char *type_name(VariableType type)
{
    static const char *const names[] = {"Real", "Integer", "Boolean", "String"};
    return names[type];
}

static const char *state_name(unsigned state)
{
    for (unsigned bit = 0; bit < STATE_COUNT; bit++)
        if (state == 1u << bit) return STATE_NAMES[bit];
    return "unknown";
}

/* 1 if s is well-formed UTF-8 (no overlong forms, no surrogates, at most U+10FFFF), as the status shim checks. */
static int is_utf8(const unsigned char *s)
{
    while (*s) {
        unsigned c = *s, length = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
        if (length == 0) return 0;
        unsigned long code = length == 1 ? c : c & (0x7Fu >> length);
        for (unsigned k = 1; k < length; k++) {
            if ((s[k] & 0xC0) != 0x80) return 0;
            code = (code << 6) | (s[k] & 0x3F);
        }
        static const unsigned long smallest[5] = {0, 0, 0x80, 0x800, 0x10000};
        if (code < smallest[length] || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
        s += length;
    }
    return 1;
}

/* -- logging and the calling sequence (as the status shim keeps it for the pythonfmu system FMU) ---------- */
static void log_text(System *s, fmi2Status status, const char *text)
{
    if (status >= fmi2Error) {
        s->error_logged = 1;
        snprintf(s->last_error, sizeof s->last_error, "%s", text);
    }
    if (s->callbacks.logger == NULL || (status == fmi2OK && !s->logging_on)) return;
    s->callbacks.logger(s->callbacks.componentEnvironment, s->name, status, LOG_CATEGORIES[status], "%s", text);
}

/* Log "<instance>: <message>" with status fmi2Error (the slave's _error). */
static void log_error(System *s, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void log_error(System *s, const char *format, ...)
{
    char message[TEXT_SIZE], text[TEXT_SIZE + 260];
    va_list arguments;
    va_start(arguments, format);
    vsnprintf(message, sizeof message, format, arguments);
    va_end(arguments);
    snprintf(text, sizeof text, "%.255s: %s", s->name, message);
    log_text(s, fmi2Error, text);
}

/* The state after a call that returned status: error after fmi2Error, fatal after fmi2Fatal, else next. */
static fmi2Status settle(System *s, fmi2Status status, unsigned next)
{
    if (status == fmi2Fatal)
        s->state = STATE_fatal;
    else if (status == fmi2Error && s->state != STATE_fatal) {
        if (s->state != STATE_error) snprintf(s->cause, sizeof s->cause, "%.511s", s->last_error);
        s->state = STATE_error;
    } else if (status < fmi2Error && next != 0)
        s->state = next;
    return status;
}

/* 1 if the instance's state is one of states, else logs "<call> is not allowed in state <state>" (error). */
static int allowed(System *s, unsigned states, const char *call)
{
    char text[TEXT_SIZE + 700];
    if (s->state & states) return 1;
    int length = snprintf(text, sizeof text, "%.200s: %s is not allowed in state %s", s->name, call,
                          state_name(s->state));
    if (s->state == STATE_error && length >= 0 && (size_t)length < sizeof text)
        snprintf(text + length, sizeof text - (size_t)length, " (entered on: %s)", s->cause);
    log_text(s, fmi2Error, text);
    settle(s, fmi2Error, 0);
    return 0;
}

/* An error of the FMU's own (a NULL pointer, a call not provided): "<instance>: <call>: <why>". */
static fmi2Status refuse(System *s, const char *call, const char *why)
{
    char text[TEXT_SIZE];
    snprintf(text, sizeof text, "%.200s: %s: %.250s", s->name, call, why);
    log_text(s, fmi2Error, text);
    return settle(s, fmi2Error, 0);
}

#define BEGIN(function)                                                   \
    System *s = (System *)c;                                              \
    if (s == NULL) return fmi2Error;                                      \
    if (!allowed(s, ALLOWED_##function, #function)) return fmi2Error;     \
    s->error_logged = 0

/* The status of a call: fmi2Error if it logged an error; the state after it. */
#define END(next) return settle(s, s->error_logged ? fmi2Error : fmi2OK, next)

/* -- the inner FMUs' messages ------------------------------------------------------------------------- */
/* Whitespace runs collapsed to one space, none at the ends (Python's " ".join(text.split())). */
static void collapse_whitespace(char *text)
{
    static const char *const spaces = " \t\n\r\v\f\x1c\x1d\x1e\x1f";
    char *out = text;
    int pending = 0;
    for (char *c = text; *c; c++) {
        if (strchr(spaces, *c)) {
            pending = out != text;
            continue;
        }
        if (pending) *out++ = ' ';
        pending = 0;
        *out++ = *c;
    }
    *out = '\0';
}

static char *copy_text(const char *text)
{
    char *copy = malloc(strlen(text) + 1);
    if (copy) strcpy(copy, text);
    return copy;
}

/* The fmi2CallbackLogger of the inner FMUs: the message formatted and kept until it is forwarded. */
static void inner_logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    Run *run = (Run *)environment;
    (void)category;
    if (run == NULL || run->message_count >= MAX_MESSAGES) return;
    char fixed[1024], *text = fixed;
    va_list arguments;
    va_start(arguments, message);
    int length = vsnprintf(fixed, sizeof fixed, message ? message : "", arguments);
    va_end(arguments);
    if (length < 0)
        fixed[0] = '\0';
    else if (length >= (int)sizeof fixed && (text = malloc((size_t)length + 1)) != NULL) {
        va_start(arguments, message);
        vsnprintf(text, (size_t)length + 1, message, arguments);
        va_end(arguments);
    }
    if (text == NULL) text = fixed;
    collapse_whitespace(text);
    InnerMessage *entry = &run->messages[run->message_count];
    entry->instance = copy_text(instance ? instance : "");
    entry->text = copy_text(text);
    entry->status = status;
    if (entry->instance && entry->text)
        run->message_count++;
    else {
        free(entry->instance);
        free(entry->text);
    }
    if (text != fixed) free(text);
}

static void drop_message(Run *run, int k)
{
    free(run->messages[k].instance);
    free(run->messages[k].text);
    memmove(&run->messages[k], &run->messages[k + 1], (size_t)(run->message_count - k - 1) * sizeof run->messages[0]);
    run->message_count--;
}

/* Hand the inner FMUs' messages to the importer: "<inner instance>: <text>" with their status. */
static void forward_messages(System *s, Run *run)
{
    char text[TEXT_SIZE];
    if (run == NULL) return;
    while (run->message_count > 0) {
        const InnerMessage *entry = &run->messages[0];
        int status = entry->status < 0 ? 0 : entry->status > 4 ? 4 : entry->status;
        snprintf(text, sizeof text, "%s: %s", entry->instance, entry->text);
        log_text(s, (fmi2Status)status, text);
        drop_message(run, 0);
    }
}

/* "component 'plant' (ThirdOrderPlant.fmu)". */
static void label(int index, char *out, size_t size)
{
    char name[600];
    repr_string(system_info.components[index].name, name, sizeof name);
    snprintf(out, size, "component %s (%s)", name, system_info.components[index].fmu);
}

/* Why a call of component index failed, into s->failure: the component, its FMU, the call, the status (if
 * status >= 0), the time (if has_time) and what it logged (its errors, else its last message); those messages
 * are taken out of the ones to forward (system.py's _failure). */
static const char *failure_text(System *s, Run *run, int index, const char *call, int has_time, double t,
                                int status)
{
    const char *name = system_info.components[index].name;
    char who[700], why[TEXT_SIZE] = "", with_status[32] = "", where[64] = "", shown[40];
    size_t used = 0;
    int errors = 0;
    for (int k = 0; k < run->message_count; k++)
        errors += strcmp(run->messages[k].instance, name) == 0 && run->messages[k].status >= 3;
    for (int k = 0; k < run->message_count;) {
        InnerMessage *entry = &run->messages[k];
        if (strcmp(entry->instance, name) != 0) {
            k++;
            continue;
        }
        if (!errors) /* no error logged: its last message */
            snprintf(why, sizeof why, "%s", entry->text);
        else if (entry->status >= 3 && used < sizeof why)
            used += (size_t)snprintf(why + used, sizeof why - used, "%s%s", used ? " | " : "", entry->text);
        drop_message(run, k);
    }
    if (why[0] == '\0') snprintf(why, sizeof why, "no message logged");
    if (status >= 0 && status < 6) snprintf(with_status, sizeof with_status, " with %s", STATUS_NAMES[status]);
    if (has_time) {
        format_real(shown, sizeof shown, t);
        snprintf(where, sizeof where, " at t = %s", shown);
    }
    label(index, who, sizeof who);
    snprintf(s->failure, sizeof s->failure, "%s: %s failed%s%s: %s", who, call, with_status, where, why);
    return s->failure;
}

/* -- loading the inner FMUs ----------------------------------------------------------------------------- */
/* The folder of a file: URI (file:///a/b, file:/a/b, file://localhost/a/b), percent-decoded; 0 if none. */
static int uri_path(const char *uri, char *path, size_t size)
{
    if (uri == NULL || strncmp(uri, "file:", 5) != 0) return 0;
    const char *at = uri + 5;
    if (strncmp(at, "///", 3) == 0) at += 2;
    else if (strncmp(at, "//localhost/", 12) == 0) at += 11;
    else if (strncmp(at, "//", 2) == 0) return 0; /* another host */
    size_t length = 0;
    for (; *at != '\0'; at++) {
        unsigned value;
        if (length + 1 >= size) return 0;
        if (*at == '%' && sscanf(at + 1, "%2x", &value) == 1 && value != 0) {
            path[length++] = (char)value;
            at += 2;
        } else
            path[length++] = *at;
    }
    while (length > 1 && path[length - 1] == '/') length--;
    path[length] = '\0';
#ifdef _WIN32
    if (length > 2 && path[0] == '/' && path[2] == ':') /* file:///C:/a/b: the folder is C:/a/b */
        memmove(path, path + 1, length--);
#endif
    return length > 0;
}

/* A file: URI of a folder, percent-encoded. */
static void folder_uri(const char *path, char *uri, size_t size)
{
#ifdef _WIN32
    static const char *const safe = "-._~/:";
    size_t at = (size_t)snprintf(uri, size, path[0] == '/' ? "file://" : "file:///"); /* file:///C:/a/b */
#else
    static const char *const safe = "-._~/";
    size_t at = (size_t)snprintf(uri, size, "file://");
#endif
    for (const unsigned char *c = (const unsigned char *)path; *c && at + 4 < size; c++) {
        if ((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') || (*c >= '0' && *c <= '9') || strchr(safe, *c))
            uri[at++] = (char)*c;
        else
            at += (size_t)snprintf(uri + at, size - at, "%%%02X", *c);
    }
    uri[at] = '\0';
}

#ifdef _WIN32
/* LoadLibraryW of the UTF-8 path (backslashes, as LoadLibrary asks); NULL with why in error. */
static void *open_library(const char *path, char *error, size_t size)
{
    wchar_t wide[8192];
    int length = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, wide, 8192);
    if (length == 0) {
        snprintf(error, size, "%s: not a UTF-8 path of at most 8191 characters", path);
        return NULL;
    }
    for (wchar_t *c = wide; *c; c++)
        if (*c == L'/') *c = L'\\';
    HMODULE library = LoadLibraryExW(wide, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    if (library == NULL) {
        char text[512] = "";
        DWORD code = GetLastError();
        FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code, 0, text, sizeof text,
                       NULL);
        text[strcspn(text, "\r\n")] = '\0';
        snprintf(error, size, "%s: LoadLibrary failed with error %lu%s%s", path, (unsigned long)code,
                 text[0] ? ": " : "", text);
    }
    return (void *)library;
}
static void *library_function(void *library, const char *name)
{
    return (void *)GetProcAddress((HMODULE)library, name);
}
static void close_library(void *library) { FreeLibrary((HMODULE)library); }
static void function_error(const char *name, char *error, size_t size)
{
    snprintf(error, size, "GetProcAddress found no %s (error %lu)", name, (unsigned long)GetLastError());
}
#else
static void *open_library(const char *path, char *error, size_t size)
{
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) snprintf(error, size, "%s", dlerror());
    return library;
}
static void *library_function(void *library, const char *name) { return dlsym(library, name); }
static void close_library(void *library) { dlclose(library); }
static void function_error(const char *name, char *error, size_t size)
{
    const char *why = dlerror();
    snprintf(error, size, "%s", why ? why : name);
}
#endif

#define BIND(inner, name) ((*(void **)&(inner)->name = library_function((inner)->library, missing = "fmi2" #name)) \
                           != NULL)

/* Load and instantiate component index; 0, or 1 with why in s->failure. */
static int load_component(System *s, Run *run, int index)
{
    const ComponentInfo *info = &system_info.components[index];
    Inner *inner = &run->inner[index];
    char path[8192], uri[16384], who[700], error[2048];
    label(index, who, sizeof who);
    snprintf(path, sizeof path, "%s/%s/binaries/" PLATFORM "/%s" LIBRARY_SUFFIX, s->resources, info->folder,
             info->model_identifier);
    inner->library = open_library(path, error, sizeof error);
    if (inner->library == NULL) {
        snprintf(s->failure, sizeof s->failure, "%s: cannot load its binary: %s", who, error);
        return 1;
    }
    const char *missing = "fmi2Instantiate";
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)library_function(inner->library, missing);
    if (!instantiate || !BIND(inner, FreeInstance) || !BIND(inner, SetupExperiment)
        || !BIND(inner, EnterInitializationMode) || !BIND(inner, ExitInitializationMode) || !BIND(inner, Terminate)
        || !BIND(inner, SetReal) || !BIND(inner, SetInteger) || !BIND(inner, SetBoolean) || !BIND(inner, SetString)
        || !BIND(inner, GetReal) || !BIND(inner, DoStep) || !BIND(inner, GetFMUstate) || !BIND(inner, SetFMUstate)
        || !BIND(inner, FreeFMUstate) || !BIND(inner, SerializedFMUstateSize) || !BIND(inner, SerializeFMUstate)
        || !BIND(inner, DeSerializeFMUstate)) {
        function_error(missing, error, sizeof error);
        snprintf(s->failure, sizeof s->failure, "%s: cannot load its binary: %s", who, error);
        close_library(inner->library);
        inner->library = NULL;
        return 1;
    }
    snprintf(path, sizeof path, "%s/%s/resources", s->resources, info->folder);
    folder_uri(path, uri, sizeof uri);
    inner->component = instantiate(info->name, fmi2CoSimulation, info->guid, uri, &run->callbacks, fmi2False,
                                   fmi2False);
    if (inner->component == NULL) {
        failure_text(s, run, index, "fmi2Instantiate", 0, 0.0, -1);
        close_library(inner->library);
        inner->library = NULL;
        return 1;
    }
    return 0;
}

static void free_run(Run *run)
{
    if (run == NULL) return;
    for (int i = 0; i < run->loaded; i++) {
        Inner *inner = &run->inner[i];
        if (!inner->fatal) inner->FreeInstance(inner->component);
    }
    for (int i = 0; i < run->loaded; i++)
        close_library(run->inner[i].library);
    while (run->message_count > 0) drop_message(run, 0);
    free(run->inner);
    free(run->slaves);
    free(run->in_index);
    free(run->stage);
    free(run->buffer);
    free(run);
}

/* The run's memory and every inner FMU loaded and instantiated; NULL with why in s->failure. */
static Run *new_run(System *s)
{
    int count = system_info.component_count;
    size_t inputs = 1;
    for (int i = 0; i < count; i++) inputs += system_info.components[i].input_count;
    Run *run = calloc(1, sizeof *run);
    if (run == NULL) {
        snprintf(s->failure, sizeof s->failure, "out of memory");
        return NULL;
    }
    run->width = system_info.width > 0 ? system_info.width : 1;
    run->callbacks = (fmi2CallbackFunctions){inner_logger, calloc, free, NULL, run};
    run->inner = calloc((size_t)count + 1, sizeof *run->inner);
    run->slaves = calloc((size_t)count + 1, sizeof *run->slaves);
    run->in_index = calloc(inputs, sizeof *run->in_index);
    run->stage = calloc(inputs, sizeof *run->stage);
    run->buffer = calloc((size_t)ROWS * (size_t)run->width, sizeof *run->buffer);
    if (!run->inner || !run->slaves || !run->in_index || !run->stage || !run->buffer) {
        free_run(run);
        snprintf(s->failure, sizeof s->failure, "out of memory");
        return NULL;
    }
    for (int i = 0; i < count; i++) {
        if (load_component(s, run, i)) {
            free_run(run);
            return NULL;
        }
        run->loaded++;
    }
    return run;
}

/* The master loop's table for a coupling: per component its inputs' columns relative to the current row
 * (a source stepped before it in Gauss-Seidel: this step's row, else the previous one). */
static void use_coupling(Run *run, int coupling, int stop_defined, double stop_time)
{
    size_t at = 0;
    /* the base steps of the run: a component with a step of its own begins no period ending after them
     * (auv_cosim/master/stepping.py, last_starts; auv_cosim/system_fmu/system.py, System.steps) */
    double grid = floor((stop_time - system_info.start_time) / system_info.step_size + 1e-6);
    long steps = stop_defined && grid <= (double)MAX_RUN_STEPS ? (long)grid : -1; /* -1: unbounded */
    for (int i = 0; i < system_info.component_count; i++) {
        const ComponentInfo *info = &system_info.components[i];
        slave *entry = &run->slaves[i];
        memset(entry, 0, sizeof *entry);
        entry->component = run->inner[i].component;
        entry->set_real = (values_call)run->inner[i].SetReal;
        entry->get_real = (values_call)run->inner[i].GetReal;
        entry->do_step = (step_call)run->inner[i].DoStep;
        entry->factor = info->factor > 1 ? info->factor : 1;
        entry->period = (double)entry->factor * system_info.step_size;
        entry->last_start = steps < 0 ? UNBOUNDED_STEPS : steps - entry->factor + 1;
        for (size_t k = 0; k < info->input_count; k++) {
            int current = coupling == 0 && info->input_sources[k] < i;
            run->in_index[at + k] = info->input_columns[k] - (current ? 0 : run->width);
        }
        entry->in_vrs = info->input_vrs;
        entry->in_count = info->input_count;
        entry->in_index = run->in_index + at;
        entry->in_factor = info->input_factors;
        entry->in_offset = info->input_offsets;
        entry->stage = run->stage + at;
        entry->out_vrs = info->output_vrs;
        entry->out_count = info->output_count;
        entry->out_index = info->first_column;
        at += info->input_count;
    }
    run->ready = 1;
}

/* -- initialisation (system.py's start and _initialise) --------------------------------------------------- */
static fmi2Status set_parameter(Inner *inner, const ParameterInfo *p, const ParameterValue *value)
{
    const fmi2ValueReference vr = p->inner_vr;
    switch (p->type) {
    case TYPE_REAL: return inner->SetReal(inner->component, &vr, 1, &value->real);
    case TYPE_INTEGER: return inner->SetInteger(inner->component, &vr, 1, &value->integer);
    case TYPE_BOOLEAN: return inner->SetBoolean(inner->component, &vr, 1, &value->integer);
    default: {
        fmi2String text = value->string;
        return inner->SetString(inner->component, &vr, 1, &text);
    }
    }
}

/* Set up, parameterise and initialise every component; 0, or 1 with why in s->failure. */
static int start_run(System *s, Run *run)
{
    double t0 = system_info.start_time;
    int count = system_info.component_count;
    for (int i = 0; i < count; i++) {
        fmi2Status status = run->inner[i].SetupExperiment(run->inner[i].component, fmi2False, 0.0, t0,
                                                          s->stop_defined, s->stop_defined ? s->stop_time : 0.0);
        if (status > fmi2Discard) {
            run->inner[i].fatal = status == fmi2Fatal;
            failure_text(s, run, i, "fmi2SetupExperiment", 1, t0, status);
            return 1;
        }
    }
    for (int i = 0; i < count; i++) {
        fmi2Status status = run->inner[i].EnterInitializationMode(run->inner[i].component);
        if (status > fmi2Discard) {
            run->inner[i].fatal = status == fmi2Fatal;
            failure_text(s, run, i, "fmi2EnterInitializationMode", 1, t0, status);
            return 1;
        }
    }
    for (int i = 0; i < count; i++)
        for (int k = 0; k < system_info.parameter_count; k++) {
            const ParameterInfo *p = &system_info.parameters[k];
            if (p->component != i) continue;
            fmi2Status status = set_parameter(&run->inner[i], p, &s->values[k]);
            if (status > fmi2Discard) {
                char call[1200], shown[600];
                repr_value(p->type, &s->values[k], shown, sizeof shown);
                snprintf(call, sizeof call, "setting parameter %s = %s: fmi2Set%s", strchr(p->name, '.') + 1, shown,
                         type_name(p->type));
                run->inner[i].fatal = status == fmi2Fatal;
                failure_text(s, run, i, call, 1, t0, status);
                return 1;
            }
        }
    double *row = run->buffer;
    run->current = 0;
    for (int i = 0; i < count; i++) {
        const ComponentInfo *info = &system_info.components[i];
        Inner *inner = &run->inner[i];
        unsigned int vrs[info->input_count + 1];
        double values[info->input_count + 1];
        size_t ready = 0;
        for (size_t k = 0; k < info->input_count; k++)
            if (info->input_sources[k] < i) {
                vrs[ready] = info->input_vrs[k];
                values[ready++] = row[info->input_columns[k]] * info->input_factors[k] + info->input_offsets[k];
            }
        fmi2Status status = ready ? inner->SetReal(inner->component, vrs, ready, values) : fmi2OK;
        const char *call = "fmi2SetReal (inputs before exitInitializationMode)";
        if (status <= fmi2Discard) {
            status = inner->ExitInitializationMode(inner->component);
            call = "fmi2ExitInitializationMode";
        }
        if (status <= fmi2Discard && info->output_count) {
            status = inner->GetReal(inner->component, info->output_vrs, info->output_count, row + info->first_column);
            call = "fmi2GetReal";
        }
        if (status > fmi2Discard) {
            inner->fatal = status == fmi2Fatal;
            failure_text(s, run, i, call, 1, t0, status);
            return 1;
        }
    }
    run->steps_done = 0;
    use_coupling(run, s->coupling, s->stop_defined, s->stop_time);
    return 0;
}

/* Instantiate, parameterise and initialise the inner FMUs; on a failure log why and keep it (slave.py's _start). */
static int start_system(System *s)
{
    const ParameterValue *coupling = &s->values[0];
    char shown[600];
    s->coupling = -1;
    for (int k = 0; k < 2; k++)
        if (strcmp(coupling->string, COUPLINGS[k]) == 0) s->coupling = k;
    if (s->coupling < 0) {
        repr_string(coupling->string, shown, sizeof shown);
        snprintf(s->failure, sizeof s->failure, "coupling = %s must be one of gauss-seidel, jacobi", shown);
        s->failed = 1;
        log_error(s, "%s", s->failure);
        return 1;
    }
    Run *run = new_run(s);
    if (run == NULL || start_run(s, run)) {
        s->failed = 1;
        forward_messages(s, run);
        free_run(run);
        log_error(s, "%s", s->failure);
        return 1;
    }
    s->run = run;
    forward_messages(s, run);
    return 0;
}

/* -- stepping (system.py's step) ---------------------------------------------------------------------------- */
/* Run count steps; 0, or 1 with why in s->failure (the outputs then those after the last complete step). */
static int step_run(System *s, Run *run, long count)
{
    static const char *const calls[] = {"fmi2SetReal", "fmi2DoStep", "fmi2GetReal"};
    long width = run->width, last_row = ROWS - 1, end = run->steps_done + count, failure[3];
    int discrete[2] = {0, 0};
    double t0 = system_info.start_time, h = system_info.step_size;
    while (run->steps_done < end) {
        long row = run->current / width;
        if (row == last_row) {
            memmove(run->buffer, run->buffer + run->current, (size_t)width * sizeof(double));
            run->current = row = 0;
        }
        long n = run->steps_done;
        long last = end < n + last_row - row ? end : n + last_row - row;
        int status = run_steps(run->slaves, system_info.component_count, run->buffer, width, n - row, n + 1, last, t0,
                               h, failure, discrete, 0);
        long done = status ? failure[0] - 1 : last;
        run->current += width * (done - n);
        run->steps_done = done;
        if (status) {
            double t = t0 + (double)(failure[0] - 1) * h;
            int index = (int)failure[1];
            run->inner[index].fatal = status == fmi2Fatal;
            failure_text(s, run, index, calls[failure[2]], 1, failure[2] == 2 ? t + h : t, status);
            return 1;
        }
    }
    return 0;
}

static double ulp(double x)
{
    x = fabs(x);
    return isinf(x) ? x : nextafter(x, INFINITY) - x;
}

/* Why a doStep cannot run (slave.py's _not_ready). */
static void not_ready(System *s, const char *action)
{
    if (s->failed)
        log_error(s, "%s: initialisation failed: %s", action, s->failure);
    else if (s->terminated)
        log_error(s, "%s: the FMU was terminated", action);
    else
        log_error(s, "%s: not initialised (call fmi2ExitInitializationMode first)", action);
}

/* The number of inner steps of a doStep, after every check of slave.py's do_step; 0 after logging why not. */
static long inner_steps(System *s, double t, double step)
{
    char shown[40], shown_h[40], shown_t[40], shown_now[40], shown_end[40], shown_stop[40];
    double h = system_info.step_size;
    Run *run = s->run;
    if (run == NULL || s->terminated || s->initializing) {
        not_ready(s, "doStep");
        return 0;
    }
    format_real(shown, sizeof shown, step);
    format_real(shown_h, sizeof shown_h, h);
    if (!(0.0 < step && step < INFINITY)) {
        log_error(s, "communication step size %s s must be positive and finite", shown);
        return 0;
    }
    double count = nearbyint(step / h); /* Python's round: to the nearest, ties to even */
    if (!(count <= (double)MAX_INNER_STEPS)) {
        log_error(s, "communication step size %s s needs %.6g inner steps of %s s: at most %ld per doStep (take "
                  "shorter communication steps)", shown, step / h, shown_h, MAX_INNER_STEPS);
        return 0;
    }
    if (count < 1 || fabs(step - count * h) > 1e-6 * h) {
        log_error(s, "communication step size %s s is not a whole multiple of the system's step %s s (to 1e-6 of it)",
                  shown, shown_h);
        return 0;
    }
    double now = system_info.start_time + (double)run->steps_done * h;
    if (fabs(t - now) > 1e-6 * h + 4.0 * ulp(now)) {
        format_real(shown_t, sizeof shown_t, t);
        format_real(shown_now, sizeof shown_now, now);
        log_error(s, "doStep from t = %s s, but the system is at t = %s s: the communication point must match it "
                  "to 1e-6 of the step %s s", shown_t, shown_now, shown_h);
        return 0;
    }
    if ((double)run->steps_done + count > (double)MAX_RUN_STEPS) {
        format_real(shown_t, sizeof shown_t, t);
        log_error(s, "doStep from t = %s s by %s s would pass the %ld steps of %s s a run can count on this "
                  "platform", shown_t, shown, (long)MAX_RUN_STEPS, shown_h);
        return 0;
    }
    double end = system_info.start_time + (double)(run->steps_done + (long)count) * h;
    if (s->stop_defined && end > s->stop_time + 1e-6 * h) {
        format_real(shown_t, sizeof shown_t, t);
        format_real(shown_end, sizeof shown_end, end);
        format_real(shown_stop, sizeof shown_stop, s->stop_time);
        log_error(s, "doStep from t = %s s by %s s ends at %s s, after the stop time %s s set by fmi2SetupExperiment",
                  shown_t, shown, shown_end, shown_stop);
        return 0;
    }
    return (long)count;
}

/* -- creation ------------------------------------------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

static void set_start_values(System *s)
{
    for (int k = 0; k < system_info.parameter_count; k++) {
        const ParameterInfo *p = &system_info.parameters[k];
        if (p->type == TYPE_REAL)
            s->values[k].real = p->real_start;
        else if (p->type == TYPE_STRING) {
            char *copy = copy_text(p->string_start);
            if (copy) {
                free(s->values[k].string);
                s->values[k].string = copy;
            }
        } else
            s->values[k].integer = p->integer_start;
    }
}

static int strings_allocated(const System *s)
{
    for (int k = 0; k < system_info.parameter_count; k++)
        if (system_info.parameters[k].type == TYPE_STRING && s->values[k].string == NULL) return 0;
    return 1;
}

static void free_values(ParameterValue *values)
{
    if (values == NULL) return;
    for (int k = 0; k < system_info.parameter_count; k++)
        if (system_info.parameters[k].type == TYPE_STRING) free(values[k].string);
    free(values);
}

static void without_instance(const fmi2CallbackFunctions *functions, fmi2String name, const char *text)
{
    if (functions->logger)
        functions->logger(functions->componentEnvironment, name ? name : "?", fmi2Error, "logStatusError", "%s", text);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char text[TEXT_SIZE];
    const char *name = instanceName ? instanceName : "";
    (void)visible;
    if (functions == NULL) return NULL;
    if (fmuGUID == NULL || strcmp(fmuGUID, system_info.guid) != 0) {
        snprintf(text, sizeof text, "%.255s: fmi2Instantiate: GUID %.64s is not this FMU's %s (its modelDescription.xml "
                 "and binary do not belong together)", name, fmuGUID ? fmuGUID : "(NULL)", system_info.guid);
        without_instance(functions, instanceName, text);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        snprintf(text, sizeof text, "%.255s: fmi2Instantiate: fmuType %d is not fmi2CoSimulation: %s is a "
                 "co-simulation FMU only", name, (int)fmuType, system_info.model_identifier);
        without_instance(functions, instanceName, text);
        return NULL;
    }
    System *s = calloc(1, sizeof *s);
    if (s == NULL) return NULL;
    if (!uri_path(fmuResourceLocation, s->resources, sizeof s->resources - 1024)) {
        snprintf(text, sizeof text, "%.255s: fmi2Instantiate: the resource location %.1024s is not a local file: URI "
                 "(the inner FMUs are in the FMU's resources/)", name, fmuResourceLocation ? fmuResourceLocation
                 : "(NULL)");
        without_instance(functions, instanceName, text);
        free(s);
        return NULL;
    }
    s->name = copy_text(name);
    s->values = calloc((size_t)system_info.parameter_count + 1, sizeof *s->values);
    if (s->name == NULL || s->values == NULL || (set_start_values(s), !strings_allocated(s))) {
        without_instance(functions, instanceName, "fmi2Instantiate: out of memory");
        free_values(s->values);
        free(s->name);
        free(s);
        return NULL;
    }
    s->callbacks = *functions;
    s->logging_on = loggingOn != fmi2False;
    s->state = STATE_instantiated;
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    System *s = (System *)c;
    if (s == NULL || !allowed(s, ALLOWED_fmi2FreeInstance, "fmi2FreeInstance")) return;
    free_run(s->run);
    free_values(s->values);
    free(s->name);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories, (void)categories;
    BEGIN(fmi2SetDebugLogging);
    s->logging_on = loggingOn != fmi2False;
    END(0);
}

/* -- initialisation ------------------------------------------------------------------------------------- */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    char shown[40], own[40];
    (void)toleranceDefined, (void)tolerance;
    BEGIN(fmi2SetupExperiment);
    if (startTime != system_info.start_time) {
        format_real(shown, sizeof shown, startTime);
        format_real(own, sizeof own, system_info.start_time);
        log_error(s, "start time %s s is not the system's start time %s s (the inner FMUs run on the system's time "
                  "grid)", shown, own);
    } else {
        s->stop_defined = stopTimeDefined != fmi2False;
        s->stop_time = stopTime;
    }
    END(0);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN(fmi2EnterInitializationMode);
    s->initializing = 1;
    END(STATE_initializationMode);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BEGIN(fmi2ExitInitializationMode);
    s->initializing = 0;
    if (s->run == NULL && !s->failed) start_system(s);
    END(STATE_stepComplete);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN(fmi2Terminate);
    Run *run = s->run;
    if (run != NULL && !s->terminated) {
        for (int i = 0; i < system_info.component_count; i++) {
            fmi2Status status = run->inner[i].Terminate(run->inner[i].component);
            if (status > fmi2Discard) {
                run->inner[i].fatal = status == fmi2Fatal;
                log_error(s, "%s", failure_text(s, run, i, "fmi2Terminate", 0, 0.0, status));
                break;
            }
        }
        forward_messages(s, run);
    }
    s->terminated = 1;
    s->has_next = 0;
    END(STATE_terminated);
}

/* Back to the instantiated state with the start values: the inner FMUs go (they come again at initialisation). */
fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN(fmi2Reset);
    free_run(s->run);
    s->run = NULL;
    set_start_values(s);
    s->failed = s->initializing = s->terminated = s->has_next = s->stop_defined = 0;
    END(STATE_instantiated);
}

/* -- get and set ----------------------------------------------------------------------------------------- */
/* The parameter of a value reference, or -1. */
static int parameter_of(fmi2ValueReference vr)
{
    long k = (long)vr - (long)system_info.width;
    return vr >= (fmi2ValueReference)system_info.width && k < system_info.parameter_count ? (int)k : -1;
}

static int null_arrays(System *s, const char *call, const fmi2ValueReference vr[], size_t n, const void *values)
{
    if (n == 0 || (vr != NULL && values != NULL)) return 0;
    refuse(s, call, vr == NULL ? "the value reference array is NULL" : "the value array is NULL");
    return 1;
}

/* The value of a parameter of the given type into value (its start type's default otherwise, with an error). */
static void get_parameter(System *s, fmi2ValueReference vr, VariableType type, void *value)
{
    int k = parameter_of(vr);
    if (k < 0 || system_info.parameters[k].type != type) {
        log_error(s, "get%s: value reference %u is not a %s variable", type_name(type), vr, type_name(type));
        return;
    }
    switch (type) {
    case TYPE_REAL: *(fmi2Real *)value = s->values[k].real; break;
    case TYPE_STRING: *(fmi2String *)value = s->values[k].string; break;
    default: *(int *)value = s->values[k].integer;
    }
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    BEGIN(fmi2GetReal);
    if (null_arrays(s, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)system_info.width) {
            value[i] = 0.0;
            get_parameter(s, vr[i], TYPE_REAL, &value[i]);
            continue;
        }
        if (s->run == NULL && s->initializing && !s->failed)
            start_system(s); /* outputs read in initialisation mode follow the parameters set so far */
        if (s->run == NULL) {
            log_error(s, "getReal: output %s has no value before initialisation", system_info.output_names[vr[i]]);
            value[i] = 0.0;
        } else
            value[i] = s->run->buffer[s->run->current + (long)vr[i]];
    }
    END(0);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    BEGIN(fmi2GetInteger);
    if (null_arrays(s, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        value[i] = 0;
        get_parameter(s, vr[i], TYPE_INTEGER, &value[i]);
    }
    END(0);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    BEGIN(fmi2GetBoolean);
    if (null_arrays(s, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        value[i] = fmi2False;
        get_parameter(s, vr[i], TYPE_BOOLEAN, &value[i]);
    }
    END(0);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    BEGIN(fmi2GetString);
    if (null_arrays(s, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        value[i] = "";
        get_parameter(s, vr[i], TYPE_STRING, &value[i]);
    }
    END(0);
}

/* Set parameters of one type: every value reference checked first; one that is no parameter of the type, or
 * a parameter after initialisation (fixed), gives fmi2Error naming it, and nothing is set. */
static fmi2Status set_parameters(System *s, const fmi2ValueReference vr[], size_t nvr, const void *values,
                                 VariableType type)
{
    int bad = 0;
    for (size_t i = 0; i < nvr; i++) {
        int k = parameter_of(vr[i]);
        if (k < 0 || system_info.parameters[k].type != type) {
            log_error(s, "set%s: value reference %u is not a %s parameter", type_name(type), vr[i], type_name(type));
            bad = 1;
        } else if (s->run != NULL || s->failed) {
            log_error(s, "parameter %s is fixed: it cannot change after initialisation", system_info.parameters[k].name);
            bad = 1;
        }
    }
    for (size_t i = 0; i < nvr && !bad; i++) {
        ParameterValue *value = &s->values[parameter_of(vr[i])];
        if (type == TYPE_REAL)
            value->real = ((const fmi2Real *)values)[i];
        else if (type == TYPE_INTEGER)
            value->integer = ((const fmi2Integer *)values)[i];
        else if (type == TYPE_BOOLEAN)
            value->integer = ((const fmi2Boolean *)values)[i] != fmi2False;
        else {
            char *copy = copy_text(((const fmi2String *)values)[i]);
            if (copy == NULL) {
                log_error(s, "fmi2SetString: out of memory");
                break;
            }
            free(value->string);
            value->string = copy;
        }
    }
    return s->error_logged ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    BEGIN(fmi2SetReal);
    if (null_arrays(s, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    return settle(s, set_parameters(s, vr, nvr, value, TYPE_REAL), 0);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    BEGIN(fmi2SetInteger);
    if (null_arrays(s, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    return settle(s, set_parameters(s, vr, nvr, value, TYPE_INTEGER), 0);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    BEGIN(fmi2SetBoolean);
    if (null_arrays(s, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    return settle(s, set_parameters(s, vr, nvr, value, TYPE_BOOLEAN), 0);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    BEGIN(fmi2SetString);
    if (nvr > 0 && vr == NULL) return refuse(s, "fmi2SetString", "the value reference array is NULL");
    for (size_t k = 0; k < nvr; k++) {
        int missing = value == NULL || value[k] == NULL;
        if (missing || !is_utf8((const unsigned char *)value[k])) {
            char why[96];
            snprintf(why, sizeof why, "the value for value reference %u is %s", vr[k],
                     missing ? "a NULL pointer" : "not UTF-8 text (a String must be)");
            return refuse(s, "fmi2SetString", why);
        }
    }
    return settle(s, set_parameters(s, vr, nvr, value, TYPE_STRING), 0);
}

/* -- stepping ---------------------------------------------------------------------------------------------- */
static fmi2Status step_failed(System *s)
{
    s->has_next = 0;
    forward_messages(s, s->run);
    log_error(s, "%s", s->failure);
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    double t = currentCommunicationPoint, step = communicationStepSize, h = system_info.step_size;
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi2DoStep);
    Run *run = s->run;
    if (s->has_next && t == s->next_time && step == s->last_step && t + step <= s->stop_bound) {
        if (step_run(s, run, s->last_count)) /* the fast path: the same step again, checked before */
            return settle(s, step_failed(s), 0);
        s->next_time = system_info.start_time + (double)run->steps_done * h;
        if (run->message_count) forward_messages(s, run);
        END(STATE_stepComplete);
    }
    long count = inner_steps(s, t, step);
    if (count == 0) return settle(s, fmi2Error, 0);
    double end = system_info.start_time + (double)(run->steps_done + count) * h;
    if (step_run(s, run, count)) return settle(s, step_failed(s), 0);
    forward_messages(s, run);
    s->has_next = 1;
    s->next_time = end;
    s->last_step = step;
    s->last_count = count;
    s->stop_bound = s->stop_defined ? s->stop_time - 2.0 * step * 1e-6 : INFINITY;
    END(STATE_stepComplete);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN(fmi2CancelStep);
    END(STATE_stepCanceled);
}

/* FMI 2.0, section 4.2.3: a status the slave cannot give is answered with fmi2Discard. */
static fmi2Status no_status(fmi2Component c, unsigned states, const char *call, fmi2StatusKind kind)
{
    System *s = (System *)c;
    char text[600];
    if (s == NULL || !allowed(s, states, call)) return fmi2Error;
    snprintf(text, sizeof text, "%.255s: %s: no status of kind %d: fmi2DoStep always completes within the call "
             "(never fmi2Pending or fmi2Discard)", s->name, call, (int)kind);
    log_text(s, fmi2Discard, text);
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

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    BEGIN(fmi2GetDirectionalDerivative);
    return refuse(s, "fmi2GetDirectionalDerivative", "the FMU provides no directional derivatives "
                                                     "(providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    BEGIN(fmi2SetRealInputDerivatives);
    return refuse(s, "fmi2SetRealInputDerivatives", "the FMU holds its inputs over a step and cannot interpolate "
                                                    "them (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    BEGIN(fmi2GetRealOutputDerivatives);
    return refuse(s, "fmi2GetRealOutputDerivatives", "the FMU provides no output derivatives "
                                                     "(maxOutputDerivativeOrder is 0)");
}

/* -- the FMU state -------------------------------------------------------------------------------------------
 * Serialised (native byte order, the FMU's own platform):
 *   "auv-cosim native system FMU state 1\n"; string system; u32 mode (STATE_ bit number); string coupling;
 *   u8 stop defined, f64 stop time; u32 parameter count, per parameter u32 type and its value (f64, i32, or
 *   string); u8 run; with a run: u64 steps done, u32 width, width f64 outputs, u32 components, per component
 *   u64 size and its inner FMU's serialised state; then u64 FNV-1a of all the bytes before it.
 *   A string is u32 length and its bytes (no NUL). */
static const char MAGIC[] = "auv-cosim native system FMU state 1\n";

typedef struct {
    size_t size;
    unsigned char *bytes;
} SavedState;

typedef struct {
    unsigned char *bytes;
    size_t size, capacity;
    int failed;
} Writer;

static void put(Writer *w, const void *data, size_t size)
{
    if (w->failed) return;
    if (w->size + size > w->capacity) {
        size_t capacity = (w->capacity ? 2 * w->capacity : 4096) + size;
        unsigned char *bytes = realloc(w->bytes, capacity);
        if (bytes == NULL) {
            w->failed = 1;
            return;
        }
        w->bytes = bytes, w->capacity = capacity;
    }
    memcpy(w->bytes + w->size, data, size);
    w->size += size;
}

static void put_u32(Writer *w, uint32_t v) { put(w, &v, sizeof v); }
static void put_u64(Writer *w, uint64_t v) { put(w, &v, sizeof v); }
static void put_f64(Writer *w, double v) { put(w, &v, sizeof v); }
static void put_string(Writer *w, const char *text)
{
    put_u32(w, (uint32_t)strlen(text));
    put(w, text, strlen(text));
}

static uint64_t fnv1a(const unsigned char *bytes, size_t size)
{
    uint64_t hash = 14695981039346656037ULL;
    for (size_t i = 0; i < size; i++) hash = (hash ^ bytes[i]) * 1099511628211ULL;
    return hash;
}

static int mode_number(unsigned state)
{
    for (int bit = 0; bit < STATE_COUNT; bit++)
        if (state == 1u << bit) return bit;
    return -1;
}

/* The serialised state of an inner FMU (malloc'd, *size bytes); NULL with why in s->failure. */
static unsigned char *inner_state(System *s, Run *run, int index, size_t *size)
{
    Inner *inner = &run->inner[index];
    fmi2FMUstate state = NULL;
    fmi2Status status = inner->GetFMUstate(inner->component, &state);
    const char *call = "fmi2GetFMUstate";
    unsigned char *bytes = NULL;
    if (status <= fmi2Discard) {
        call = "fmi2SerializedFMUstateSize";
        status = inner->SerializedFMUstateSize(inner->component, state, size);
    }
    if (status <= fmi2Discard) {
        bytes = malloc(*size ? *size : 1);
        call = "fmi2SerializeFMUstate";
        status = bytes == NULL ? fmi2Error : inner->SerializeFMUstate(inner->component, state, (fmi2Byte *)bytes, *size);
    }
    if (state != NULL) inner->FreeFMUstate(inner->component, &state);
    if (status > fmi2Discard) {
        free(bytes);
        inner->fatal = status == fmi2Fatal;
        failure_text(s, run, index, call, 0, 0.0, status);
        return NULL;
    }
    return bytes;
}

/* Set serialised bytes into an inner FMU; 0, or 1 with why in s->failure. */
static int set_inner_state(System *s, Run *run, int index, const unsigned char *bytes, size_t size)
{
    Inner *inner = &run->inner[index];
    fmi2FMUstate state = NULL;
    fmi2Status status = inner->DeSerializeFMUstate(inner->component, (const fmi2Byte *)bytes, size, &state);
    const char *call = "fmi2DeSerializeFMUstate";
    if (status <= fmi2Discard) {
        call = "fmi2SetFMUstate";
        status = inner->SetFMUstate(inner->component, state);
    }
    if (state != NULL) inner->FreeFMUstate(inner->component, &state);
    if (status > fmi2Discard) {
        inner->fatal = status == fmi2Fatal;
        failure_text(s, run, index, call, 0, 0.0, status);
        return 1;
    }
    return 0;
}

/* The mode a state is taken in (slave.py's _mode). */
static unsigned taken_mode(const System *s)
{
    if (s->run == NULL) return s->initializing ? STATE_initializationMode : STATE_instantiated;
    return s->terminated ? STATE_terminated : STATE_stepComplete;
}

static void write_state(System *s, Writer *w)
{
    put(w, MAGIC, sizeof MAGIC - 1);
    put_string(w, system_info.system);
    put_u32(w, (uint32_t)mode_number(taken_mode(s)));
    put_string(w, COUPLINGS[s->coupling < 0 ? 0 : s->coupling]);
    unsigned char stop = (unsigned char)s->stop_defined;
    put(w, &stop, 1);
    put_f64(w, s->stop_time);
    put_u32(w, (uint32_t)system_info.parameter_count);
    for (int k = 0; k < system_info.parameter_count; k++) {
        VariableType type = system_info.parameters[k].type;
        put_u32(w, (uint32_t)type);
        if (type == TYPE_REAL) put_f64(w, s->values[k].real);
        else if (type == TYPE_STRING) put_string(w, s->values[k].string);
        else put_u32(w, (uint32_t)s->values[k].integer);
    }
    unsigned char has_run = s->run != NULL;
    put(w, &has_run, 1);
    if (!has_run) return;
    Run *run = s->run;
    put_u64(w, (uint64_t)run->steps_done);
    put_u32(w, (uint32_t)run->width);
    put(w, run->buffer + run->current, (size_t)run->width * sizeof(double));
    put_u32(w, (uint32_t)system_info.component_count);
    for (int i = 0; i < system_info.component_count && !w->failed; i++) {
        size_t size = 0;
        unsigned char *bytes = inner_state(s, run, i, &size);
        if (bytes == NULL) {
            w->failed = 2;
            return;
        }
        put_u64(w, (uint64_t)size);
        put(w, bytes, size);
        free(bytes);
    }
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2GetFMUstate);
    if (FMUstate == NULL) return refuse(s, "fmi2GetFMUstate", "the pointer for the FMU state is NULL");
    if (s->failed) {
        not_ready(s, "no FMU state to get");
        END(0);
    }
    Writer w = {NULL, 0, 0, 0};
    write_state(s, &w);
    if (w.failed == 2) {
        forward_messages(s, s->run);
        log_error(s, "no FMU state to get: %s", s->failure);
    }
    uint64_t hash = fnv1a(w.bytes, w.size);
    put_u64(&w, hash);
    SavedState *state = w.failed ? NULL : malloc(sizeof *state);
    if (state == NULL) {
        free(w.bytes);
        if (!s->error_logged) log_error(s, "fmi2GetFMUstate: out of memory");
        END(0);
    }
    state->bytes = w.bytes, state->size = w.size;
    if (*FMUstate != NULL) {
        free(((SavedState *)*FMUstate)->bytes);
        free(*FMUstate);
    }
    *FMUstate = state;
    END(0);
}

/* -- reading a state: untrusted bytes ------------------------------------------------------------------ */
typedef struct {
    const unsigned char *at, *end;
    int bad;
} Reader;

static int take(Reader *r, void *out, size_t size)
{
    if (r->bad || (size_t)(r->end - r->at) < size) {
        r->bad = 1;
        memset(out, 0, size);
        return 0;
    }
    memcpy(out, r->at, size);
    r->at += size;
    return 1;
}

static uint32_t get_u32(Reader *r) { uint32_t v; take(r, &v, sizeof v); return v; }
static uint64_t get_u64(Reader *r) { uint64_t v; take(r, &v, sizeof v); return v; }
static double get_f64(Reader *r) { double v; take(r, &v, sizeof v); return v; }
static unsigned char get_u8(Reader *r) { unsigned char v; take(r, &v, 1); return v; }

/* A string of at most MAX_STATE_STRING bytes, NUL-free UTF-8, malloc'd; NULL when bad. */
static char *get_string(Reader *r)
{
    uint32_t length = get_u32(r);
    if (r->bad || length > MAX_STATE_STRING || (size_t)(r->end - r->at) < length) {
        r->bad = 1;
        return NULL;
    }
    char *text = malloc((size_t)length + 1);
    if (text == NULL) {
        r->bad = 1;
        return NULL;
    }
    memcpy(text, r->at, length);
    text[length] = '\0';
    r->at += length;
    if (memchr(text, '\0', length) != NULL || !is_utf8((const unsigned char *)text)) {
        free(text);
        r->bad = 1;
        return NULL;
    }
    return text;
}

typedef struct {
    char *system, *coupling;
    unsigned mode;
    int stop_defined;
    double stop_time;
    ParameterValue *values;
    int has_run;
    uint64_t steps_done;
    double *row;
    const unsigned char **inner;
    size_t *inner_sizes;
} ParsedState;

static void free_parsed(ParsedState *p)
{
    free(p->system);
    free(p->coupling);
    free_values(p->values);
    free(p->row);
    free(p->inner);
    free(p->inner_sizes);
}

/* Parse the bytes into p; NULL, or why they are no state of this FMU (slave.py's _state_problem), into why. */
static const char *parse_state(System *s, const unsigned char *bytes, size_t size, ParsedState *p, char *why,
                               size_t why_size)
{
    char shown[600], here[600];
    memset(p, 0, sizeof *p);
    if (bytes == NULL || size < sizeof MAGIC - 1 + 8 || memcmp(bytes, MAGIC, sizeof MAGIC - 1) != 0)
        return "the serialised bytes are not a system FMU state (they are not one of this FMU's native states)";
    uint64_t hash;
    memcpy(&hash, bytes + size - 8, 8);
    if (fnv1a(bytes, size - 8) != hash)
        return "the serialised bytes are not a system FMU state (its checksum does not match: the bytes are damaged)";
    Reader r = {bytes + sizeof MAGIC - 1, bytes + size - 8, 0};
    p->system = get_string(&r);
    if (r.bad) return "the serialised bytes are not a system FMU state (its system name is unreadable)";
    if (strcmp(p->system, system_info.system) != 0) {
        repr_string(p->system, shown, sizeof shown);
        repr_string(system_info.system, here, sizeof here);
        snprintf(why, why_size, "it is a state of %s, not of the system %s", shown, here);
        return why;
    }
    uint32_t mode = get_u32(&r);
    p->coupling = get_string(&r);
    p->stop_defined = get_u8(&r);
    p->stop_time = get_f64(&r);
    uint32_t count = get_u32(&r);
    if (r.bad) return "the serialised bytes are not a system FMU state (they end too early)";
    if (count != (uint32_t)system_info.parameter_count) return "its parameters are not those of this system";
    p->values = calloc((size_t)count + 1, sizeof *p->values);
    if (p->values == NULL) return "out of memory";
    for (uint32_t k = 0; k < count; k++) {
        const ParameterInfo *info = &system_info.parameters[k];
        uint32_t type = get_u32(&r);
        if (!r.bad && type != (uint32_t)info->type) {
            snprintf(why, why_size, "its parameter %s is not a %s", info->name, type_name(info->type));
            return why;
        }
        if (type == TYPE_REAL) p->values[k].real = get_f64(&r);
        else if (type == TYPE_STRING) p->values[k].string = get_string(&r);
        else p->values[k].integer = (int)get_u32(&r);
        if (type == TYPE_BOOLEAN && (p->values[k].integer & ~1)) {
            snprintf(why, why_size, "its parameter %s = %d is not a Boolean", info->name, p->values[k].integer);
            return why;
        }
        if (r.bad) return "the serialised bytes are not a system FMU state (a parameter is unreadable)";
    }
    if (strcmp(p->coupling, COUPLINGS[0]) != 0 && strcmp(p->coupling, COUPLINGS[1]) != 0) {
        repr_string(p->coupling, shown, sizeof shown);
        snprintf(why, why_size, "its coupling %s is not one of gauss-seidel, jacobi", shown);
        return why;
    }
    if (p->stop_defined > 1 || (p->stop_defined && !isfinite(p->stop_time))) {
        format_real(shown, sizeof shown, p->stop_time);
        snprintf(why, why_size, "its stop time %s is not a finite number", shown);
        return why;
    }
    p->has_run = get_u8(&r);
    if (r.bad || p->has_run > 1) return "the serialised bytes are not a system FMU state (its run is unreadable)";
    p->mode = mode < STATE_COUNT ? 1u << mode : 0;
    if (p->mode == STATE_instantiated || p->mode == STATE_initializationMode) {
        if (p->has_run) {
            snprintf(why, why_size, "a state taken in %s holds a run", state_name(p->mode));
            return why;
        }
        return r.at == r.end ? NULL : "the serialised bytes are not a system FMU state (bytes after its end)";
    }
    if (p->mode != STATE_stepComplete && p->mode != STATE_terminated) {
        snprintf(why, why_size, "its mode %u is not one in which a state is taken", (unsigned)mode);
        return why;
    }
    if (s->run != NULL) {
        size_t used = (size_t)snprintf(why, why_size, "it was taken with other parameters: ");
        int changed = 0;
        for (int k = 0; k < system_info.parameter_count && used < why_size; k++) {
            const ParameterInfo *info = &system_info.parameters[k];
            int same = info->type == TYPE_REAL ? p->values[k].real == s->values[k].real
                     : info->type == TYPE_STRING ? strcmp(p->values[k].string, s->values[k].string) == 0
                     : p->values[k].integer == s->values[k].integer;
            if (same) continue;
            repr_value(info->type, &p->values[k], shown, sizeof shown);
            repr_value(info->type, &s->values[k], here, sizeof here);
            used += (size_t)snprintf(why + used, why_size - used, "%s%s = %s (here %s)", changed ? ", " : "",
                                     info->name, shown, here);
            changed = 1;
        }
        if (changed) return why; /* fixed parameters: FMI 2.0 lets none change after initialisation */
    }
    if (!p->has_run) return "it holds no run";
    p->steps_done = get_u64(&r);
    uint32_t width = get_u32(&r);
    if (r.bad || (long)width != (system_info.width > 0 ? system_info.width : 1))
        return "its outputs are not the system's outputs (a list of finite numbers, one per output)";
    p->row = calloc(width, sizeof *p->row);
    if (p->row == NULL) return "out of memory";
    for (uint32_t k = 0; k < width; k++) {
        p->row[k] = get_f64(&r);
        if (r.bad || !isfinite(p->row[k]))
            return "its outputs are not the system's outputs (a list of finite numbers, one per output)";
    }
    uint32_t components = get_u32(&r);
    if (r.bad || components != (uint32_t)system_info.component_count) return "it does not hold one state per component";
    p->inner = calloc(components + 1, sizeof *p->inner);
    p->inner_sizes = calloc(components + 1, sizeof *p->inner_sizes);
    if (p->inner == NULL || p->inner_sizes == NULL) return "out of memory";
    for (uint32_t i = 0; i < components; i++) {
        uint64_t length = get_u64(&r);
        if (r.bad || length > (uint64_t)(r.end - r.at)) return "it does not hold one state per component";
        p->inner[i] = r.at;
        p->inner_sizes[i] = (size_t)length;
        r.at += length;
    }
    if (r.at != r.end) return "the serialised bytes are not a system FMU state (bytes after its end)";
    if (p->steps_done > (uint64_t)MAX_RUN_STEPS) {
        snprintf(why, why_size, "its step count %llu is not a whole number >= 0 that the time grid holds",
                 (unsigned long long)p->steps_done);
        return why;
    }
    return NULL;
}

/* Set every inner FMU's state or, when one refuses, none (each set so far gets its own back); 0 or 1. */
static int restore_inner(System *s, Run *run, const ParsedState *p)
{
    int count = system_info.component_count;
    unsigned char **before = calloc((size_t)count + 1, sizeof *before);
    size_t *sizes = calloc((size_t)count + 1, sizeof *sizes);
    int failed = before == NULL || sizes == NULL;
    if (failed) snprintf(s->failure, sizeof s->failure, "out of memory");
    for (int i = 0; i < count && !failed && run->ready; i++)
        failed = (before[i] = inner_state(s, run, i, &sizes[i])) == NULL;
    int set = 0;
    for (; set < count && !failed; set++)
        failed = set_inner_state(s, run, set, p->inner[set], p->inner_sizes[set]);
    if (failed && run->ready && before != NULL) {
        char kept[TEXT_SIZE];
        snprintf(kept, sizeof kept, "%s", s->failure);
        for (int i = 0; i < set && before[i] != NULL; i++) set_inner_state(s, run, i, before[i], sizes[i]);
        snprintf(s->failure, sizeof s->failure, "%s", kept);
    }
    for (int i = 0; before != NULL && i < count; i++) free(before[i]);
    free(before);
    free(sizes);
    return failed;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    char why[TEXT_SIZE];
    BEGIN(fmi2SetFMUstate);
    if (FMUstate == NULL) return refuse(s, "fmi2SetFMUstate", "the FMU state is NULL (none was got or deserialised)");
    const SavedState *saved = (const SavedState *)FMUstate;
    ParsedState p;
    const char *problem = parse_state(s, saved->bytes, saved->size, &p, why, sizeof why);
    if (problem != NULL) {
        log_error(s, "FMU state not set: %s", problem);
        free_parsed(&p);
        END(0);
    }
    if (!p.has_run) {
        free_run(s->run); /* back to before initialisation: the inner FMUs go */
        s->run = NULL;
    } else {
        Run *run = s->run;
        int fresh = run == NULL;
        if (fresh && (run = new_run(s)) == NULL) {
            log_error(s, "FMU state not set: %s", s->failure);
            free_parsed(&p);
            END(0);
        }
        if (restore_inner(s, run, &p)) {
            forward_messages(s, run);
            if (fresh) free_run(run);
            log_error(s, "FMU state not set: %s", s->failure);
            free_parsed(&p);
            END(0);
        }
        s->run = run;
        run->steps_done = (long)p.steps_done;
        run->current = 0;
        memcpy(run->buffer, p.row, (size_t)run->width * sizeof(double));
        use_coupling(run, strcmp(p.coupling, COUPLINGS[0]) == 0 ? 0 : 1, p.stop_defined, p.stop_time);
    }
    s->coupling = strcmp(p.coupling, COUPLINGS[0]) == 0 ? 0 : 1;
    s->failed = 0;
    s->initializing = p.mode == STATE_initializationMode;
    s->terminated = p.mode == STATE_terminated;
    s->has_next = 0;
    s->stop_defined = p.stop_defined;
    s->stop_time = p.stop_time;
    unsigned mode = p.mode;
    ParameterValue *old = s->values;
    s->values = p.values;
    p.values = old;
    free_parsed(&p);
    forward_messages(s, s->run);
    END(mode); /* the instance is in the state the FMU state was taken in */
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2FreeFMUstate);
    if (FMUstate == NULL || *FMUstate == NULL) END(0); /* FMI 2.0: freeing no state does nothing */
    free(((SavedState *)*FMUstate)->bytes);
    free(*FMUstate);
    *FMUstate = NULL;
    END(0);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN(fmi2SerializedFMUstateSize);
    if (FMUstate == NULL || size == NULL)
        return refuse(s, "fmi2SerializedFMUstateSize", FMUstate == NULL ? "the FMU state is NULL" : "the size pointer is NULL");
    *size = ((const SavedState *)FMUstate)->size;
    END(0);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    BEGIN(fmi2SerializeFMUstate);
    const SavedState *state = (const SavedState *)FMUstate;
    if (state == NULL || serializedState == NULL)
        return refuse(s, "fmi2SerializeFMUstate", state == NULL ? "the FMU state is NULL" : "the byte array is NULL");
    if (size < state->size) {
        char why[160];
        snprintf(why, sizeof why, "the array holds %zu bytes, the state needs %zu (fmi2SerializedFMUstateSize)", size,
                 state->size);
        return refuse(s, "fmi2SerializeFMUstate", why);
    }
    memcpy(serializedState, state->bytes, state->size);
    END(0);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2DeSerializeFMUstate);
    if (FMUstate == NULL || (serializedState == NULL && size > 0))
        return refuse(s, "fmi2DeSerializeFMUstate", "a NULL pointer for the bytes or the state");
    SavedState *state = malloc(sizeof *state);
    unsigned char *bytes = malloc(size ? size : 1);
    if (state == NULL || bytes == NULL) {
        free(state);
        free(bytes);
        return refuse(s, "fmi2DeSerializeFMUstate", "out of memory");
    }
    if (size) memcpy(bytes, serializedState, size);
    state->bytes = bytes, state->size = size;
    if (*FMUstate != NULL) {
        free(((SavedState *)*FMUstate)->bytes);
        free(*FMUstate);
    }
    *FMUstate = state; /* checked when set: bytes that are no state of this FMU are refused by fmi2SetFMUstate */
    END(0);
}
