/*
 * fmi3_host: a minimal FMI 3.0 co-simulation importer in plain C (the FMI 3.0 twin of fmi2_host.c).
 *
 * It loads an extracted FMU's binaries/x86_64-linux/<identifier>.so with dlopen (compiled with mingw-w64 for
 * wine or Windows: binaries/x86_64-windows/<identifier>.dll with LoadLibrary), instantiates it for
 * co-simulation (no event mode, no early return), sets start values in initialisation mode, initialises it,
 * and then, for every line of a recorded input file ("time v1 v2 ..."), sets the Float64 inputs, calls
 * fmi3DoStep(time, step) and prints "time+step o1 o2 ..." with %.17g. A first output line holds the
 * outputs after initialisation (at the start time).
 *
 * usage: fmi3_host -d FMU_DIR -m MODEL_IDENTIFIER -g INSTANTIATION_TOKEN -h STEP
 *                  [-n INSTANCE] [-t START_TIME] [-v]
 *                  [-p TYPE:VR=VALUE]... [-i VR,VR,...] [-o VR,VR,...] [-f INPUT_FILE]
 *   TYPE is r (Float64), i (Int32), b (Boolean: 0/1) or s (String).
 *   -v turns the FMU's debug logging on (warnings and errors are always printed).
 *
 * Every FMU message goes to stderr. Any FMI status >= fmi3Error (or a failed load/instantiation, or a
 * doStep asking for event handling, termination or returning early) ends the program with exit code 1 and
 * a one-line message naming the call; a usage error exits with 2.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#ifdef _WIN32
#include <windows.h>
#define PLATFORM "x86_64-windows"
#define SUFFIX ".dll"
static void *open_library(const char *path) { return (void *)LoadLibraryA(path); }
static void *library_symbol(void *library, const char *name) { return (void *)GetProcAddress((HMODULE)library, name); }
static const char *load_error(void)
{
    static char text[64];
    snprintf(text, sizeof text, "LoadLibrary error %lu", (unsigned long)GetLastError());
    return text;
}
#else
#include <dlfcn.h>
#define PLATFORM "x86_64-linux"
#define SUFFIX ".so"
static void *open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *library_symbol(void *library, const char *name) { return dlsym(library, name); }
static const char *load_error(void) { return dlerror(); }
#endif

#define MAX_PARAMETERS 256
#define MAX_VARIABLES 256

typedef fmi3ValueReference HostValueReference;

static const char *status_name(fmi3Status status)
{
    switch (status) {
    case fmi3OK: return "fmi3OK";
    case fmi3Warning: return "fmi3Warning";
    case fmi3Discard: return "fmi3Discard";
    case fmi3Error: return "fmi3Error";
    case fmi3Fatal: return "fmi3Fatal";
    }
    return "unknown status";
}

static void logger(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category, fmi3String message)
{
    fprintf(stderr, "[%s] %s (%s): %s\n", status_name(status), environment ? (const char *)environment : "?",
            category ? category : "", message ? message : "");
}

static void usage(const char *message)
{
    fprintf(stderr, "fmi3_host: %s\n", message);
    fprintf(stderr, "usage: fmi3_host -d FMU_DIR -m MODEL_IDENTIFIER -g INSTANTIATION_TOKEN -h STEP [-n INSTANCE] "
                    "[-t START_TIME] [-v] [-p TYPE:VR=VALUE]... [-i VR,...] [-o VR,...] [-f INPUT_FILE]\n");
    exit(2);
}

static void check(fmi3Status status, const char *call)
{
    if (status >= fmi3Error) {
        fprintf(stderr, "fmi3_host: %s returned %s\n", call, status_name(status));
        exit(1);
    }
}

#include "host_arguments.h"

typedef struct {
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3TerminateTYPE *terminate;
    fmi3SetFloat64TYPE *set_float64;
    fmi3SetInt32TYPE *set_int32;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3SetStringTYPE *set_string;
    fmi3GetFloat64TYPE *get_float64;
    fmi3DoStepTYPE *do_step;
} Api;

static void set_parameter(const Api *api, fmi3Instance c, Parameter p)
{
    char what[64];
    snprintf(what, sizeof what, "parameter %u", (unsigned)p.vr);
    if (p.type == 'r') {
        fmi3Float64 value = parse_double(p.value, what);
        check(api->set_float64(c, &p.vr, 1, &value, 1), "fmi3SetFloat64 (parameter)");
    } else if (p.type == 'i') {
        fmi3Int32 value = (fmi3Int32)parse_double(p.value, what);
        check(api->set_int32(c, &p.vr, 1, &value, 1), "fmi3SetInt32 (parameter)");
    } else if (p.type == 'b') {
        fmi3Boolean value = parse_double(p.value, what) != 0.0;
        check(api->set_boolean(c, &p.vr, 1, &value, 1), "fmi3SetBoolean (parameter)");
    } else {
        fmi3String value = p.value;
        check(api->set_string(c, &p.vr, 1, &value, 1), "fmi3SetString (parameter)");
    }
}

static void *symbol(void *library, const char *name)
{
    void *address = library_symbol(library, name);
    if (address == NULL) {
        fprintf(stderr, "fmi3_host: the FMU's library lacks %s\n", name);
        exit(1);
    }
    return address;
}

int main(int argc, char **argv)
{
    const char *fmu_dir = NULL, *identifier = NULL, *token = NULL, *instance = "instance", *input_file = NULL;
    double step = 0.0, start_time = 0.0;
    int have_step = 0;
    fmi3Boolean logging_on = fmi3False;
    Parameter parameters[MAX_PARAMETERS];
    size_t n_parameters = 0, n_inputs = 0, n_outputs = 0;
    fmi3ValueReference inputs[MAX_VARIABLES], outputs[MAX_VARIABLES];

    for (int k = 1; k < argc; ++k) {
        const char *option = argv[k];
        if (strcmp(option, "-v") == 0) {
            logging_on = fmi3True;
            continue;
        }
        if (option[0] != '-' || option[1] == '\0' || option[2] != '\0' || k + 1 >= argc) {
            char message[512];
            snprintf(message, sizeof message, "unknown option or missing value: %s", option);
            usage(message);
        }
        const char *value = argv[++k];
        switch (option[1]) {
        case 'd': fmu_dir = value; break;
        case 'm': identifier = value; break;
        case 'g': token = value; break;
        case 'n': instance = value; break;
        case 'f': input_file = value; break;
        case 'h': step = parse_double(value, "step"); have_step = 1; break;
        case 't': start_time = parse_double(value, "start time"); break;
        case 'p':
            if (n_parameters == MAX_PARAMETERS) usage("too many parameters");
            parameters[n_parameters++] = parse_parameter(value);
            break;
        case 'i': n_inputs = parse_vr_list(value, inputs); break;
        case 'o': n_outputs = parse_vr_list(value, outputs); break;
        default: {
            char message[512];
            snprintf(message, sizeof message, "unknown option %s", option);
            usage(message);
        }
        }
    }
    if (!fmu_dir || !identifier || !token || !have_step) usage("-d, -m, -g and -h are required");
    if (!(step > 0.0)) usage("the step -h must be positive");

    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM "/%s" SUFFIX, fmu_dir, identifier);
    void *library = open_library(path);
    if (library == NULL) {
        fprintf(stderr, "fmi3_host: cannot load %s: %s\n", path, load_error());
        return 1;
    }
    Api api;
    api.instantiate = (fmi3InstantiateCoSimulationTYPE *)symbol(library, "fmi3InstantiateCoSimulation");
    api.free_instance = (fmi3FreeInstanceTYPE *)symbol(library, "fmi3FreeInstance");
    api.enter = (fmi3EnterInitializationModeTYPE *)symbol(library, "fmi3EnterInitializationMode");
    api.exit_init = (fmi3ExitInitializationModeTYPE *)symbol(library, "fmi3ExitInitializationMode");
    api.terminate = (fmi3TerminateTYPE *)symbol(library, "fmi3Terminate");
    api.set_float64 = (fmi3SetFloat64TYPE *)symbol(library, "fmi3SetFloat64");
    api.set_int32 = (fmi3SetInt32TYPE *)symbol(library, "fmi3SetInt32");
    api.set_boolean = (fmi3SetBooleanTYPE *)symbol(library, "fmi3SetBoolean");
    api.set_string = (fmi3SetStringTYPE *)symbol(library, "fmi3SetString");
    api.get_float64 = (fmi3GetFloat64TYPE *)symbol(library, "fmi3GetFloat64");
    api.do_step = (fmi3DoStepTYPE *)symbol(library, "fmi3DoStep");

    FILE *input = stdin;
    if (input_file && strcmp(input_file, "-") != 0) {
        input = fopen(input_file, "r");
        if (input == NULL) {
            fprintf(stderr, "fmi3_host: cannot open input file %s: %s\n", input_file, strerror(errno));
            return 1;
        }
    }

    char resources[4200]; /* FMI 3.0: a native path with a trailing separator */
    snprintf(resources, sizeof resources, "%s/resources/", fmu_dir);
    fmi3Instance c = api.instantiate(instance, token, resources, fmi3False, logging_on, fmi3False, fmi3False, NULL, 0,
                                     (fmi3InstanceEnvironment)instance, logger, NULL);
    if (c == NULL) {
        fprintf(stderr, "fmi3_host: fmi3InstantiateCoSimulation failed\n");
        return 1;
    }
    check(api.enter(c, fmi3False, 0.0, start_time, fmi3False, 0.0), "fmi3EnterInitializationMode");
    for (size_t k = 0; k < n_parameters; ++k)
        set_parameter(&api, c, parameters[k]);
    check(api.exit_init(c), "fmi3ExitInitializationMode");

    fmi3Float64 in_values[MAX_VARIABLES], out_values[MAX_VARIABLES];
    check(api.get_float64(c, outputs, n_outputs, out_values, n_outputs), "fmi3GetFloat64");
    print_outputs(start_time, out_values, n_outputs);

    char line[65536];
    long line_number = 0;
    while (fgets(line, sizeof line, input)) {
        ++line_number;
        char *cursor = line;
        while (*cursor == ' ' || *cursor == '\t') ++cursor;
        if (*cursor == '\n' || *cursor == '\0' || *cursor == '#') continue;
        char *end;
        double time = strtod(cursor, &end);
        if (end == cursor) {
            fprintf(stderr, "fmi3_host: input line %ld: no time value\n", line_number);
            return 1;
        }
        for (size_t k = 0; k < n_inputs; ++k) {
            cursor = end;
            in_values[k] = strtod(cursor, &end);
            if (end == cursor) {
                fprintf(stderr, "fmi3_host: input line %ld: expected %zu input values after the time\n",
                        line_number, n_inputs);
                return 1;
            }
        }
        if (n_inputs) check(api.set_float64(c, inputs, n_inputs, in_values, n_inputs), "fmi3SetFloat64");
        char call[64];
        snprintf(call, sizeof call, "fmi3DoStep at t = %.17g", time);
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 reached = 0.0;
        check(api.do_step(c, time, step, fmi3True, &event, &terminate, &early, &reached), call);
        if (event || terminate || early) {
            fprintf(stderr, "fmi3_host: %s asked for%s%s%s\n", call, event ? " event handling" : "",
                    terminate ? " termination" : "", early ? " (returned early)" : "");
            return 1;
        }
        check(api.get_float64(c, outputs, n_outputs, out_values, n_outputs), "fmi3GetFloat64");
        print_outputs(time + step, out_values, n_outputs);
    }
    if (ferror(input)) {
        fprintf(stderr, "fmi3_host: error reading the input file\n");
        return 1;
    }
    check(api.terminate(c), "fmi3Terminate");
    api.free_instance(c);
    if (fflush(stdout) != 0) {
        fprintf(stderr, "fmi3_host: cannot write the outputs\n");
        return 1;
    }
    return 0;
}
