/*
 * fmi2_host: a minimal FMI 2.0 co-simulation importer in plain C.
 *
 * It loads an extracted FMU's binaries/linux64/<identifier>.so, instantiates
 * it, sets parameters, initialises it, and then, for every line of a recorded
 * input file ("time v1 v2 ..."), sets the real inputs, calls
 * fmi2DoStep(time, step) and prints "time+step o1 o2 ..." with %.17g.
 * A first output line holds the outputs after initialisation (at the start time).
 *
 * usage: fmi2_host -d FMU_DIR -m MODEL_IDENTIFIER -g GUID -h STEP
 *                  [-n INSTANCE] [-t START_TIME] [-v]
 *                  [-p TYPE:VR=VALUE]... [-i VR,VR,...] [-o VR,VR,...] [-f INPUT_FILE]
 *   TYPE is r (Real), i (Integer), b (Boolean: 0/1) or s (String).
 *   -v turns the FMU's debug logging on (warnings and errors are always printed).
 *
 * Every FMU message goes to stderr. Any FMI status >= fmi2Error (or a failed
 * load/instantiation) ends the program with exit code 1 and a one-line message
 * naming the call; a usage error exits with 2.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_PARAMETERS 256
#define MAX_VARIABLES 256

typedef fmi2ValueReference HostValueReference;

static const char *status_name(fmi2Status status)
{
    switch (status) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    }
    return "unknown status";
}

static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)environment;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s] %s (%s): ", status_name(status), instance ? instance : "?", category ? category : "");
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static void usage(const char *message)
{
    fprintf(stderr, "fmi2_host: %s\n", message);
    fprintf(stderr, "usage: fmi2_host -d FMU_DIR -m MODEL_IDENTIFIER -g GUID -h STEP [-n INSTANCE] "
                    "[-t START_TIME] [-v] [-p TYPE:VR=VALUE]... [-i VR,...] [-o VR,...] [-f INPUT_FILE]\n");
    exit(2);
}

static void check(fmi2Status status, const char *call)
{
    if (status >= fmi2Error) {
        fprintf(stderr, "fmi2_host: %s returned %s\n", call, status_name(status));
        exit(1);
    }
}

#include "host_arguments.h"

static void set_parameter(fmi2Component c, Parameter p,
                          fmi2SetRealTYPE *set_real, fmi2SetIntegerTYPE *set_integer,
                          fmi2SetBooleanTYPE *set_boolean, fmi2SetStringTYPE *set_string)
{
    char what[64];
    snprintf(what, sizeof what, "parameter %u", (unsigned)p.vr);
    if (p.type == 'r') {
        fmi2Real value = parse_double(p.value, what);
        check(set_real(c, &p.vr, 1, &value), "fmi2SetReal (parameter)");
    } else if (p.type == 'i') {
        fmi2Integer value = (fmi2Integer)parse_double(p.value, what);
        check(set_integer(c, &p.vr, 1, &value), "fmi2SetInteger (parameter)");
    } else if (p.type == 'b') {
        fmi2Boolean value = parse_double(p.value, what) != 0.0;
        check(set_boolean(c, &p.vr, 1, &value), "fmi2SetBoolean (parameter)");
    } else {
        fmi2String value = p.value;
        check(set_string(c, &p.vr, 1, &value), "fmi2SetString (parameter)");
    }
}

static void *symbol(void *library, const char *name)
{
    void *address = dlsym(library, name);
    if (address == NULL) {
        fprintf(stderr, "fmi2_host: the FMU's library lacks %s\n", name);
        exit(1);
    }
    return address;
}

int main(int argc, char **argv)
{
    const char *fmu_dir = NULL, *identifier = NULL, *guid = NULL, *instance = "instance", *input_file = NULL;
    double step = 0.0, start_time = 0.0;
    int have_step = 0;
    fmi2Boolean logging_on = fmi2False;
    Parameter parameters[MAX_PARAMETERS];
    size_t n_parameters = 0, n_inputs = 0, n_outputs = 0;
    fmi2ValueReference inputs[MAX_VARIABLES], outputs[MAX_VARIABLES];

    for (int k = 1; k < argc; ++k) {
        const char *option = argv[k];
        if (strcmp(option, "-v") == 0) {
            logging_on = fmi2True;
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
        case 'g': guid = value; break;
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
    if (!fmu_dir || !identifier || !guid || !have_step) usage("-d, -m, -g and -h are required");
    if (!(step > 0.0)) usage("the step -h must be positive");

    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", fmu_dir, identifier);
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "fmi2_host: cannot load %s: %s\n", path, dlerror());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)symbol(library, "fmi2Instantiate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)symbol(library, "fmi2FreeInstance");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)symbol(library, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)symbol(library, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init = (fmi2ExitInitializationModeTYPE *)symbol(library, "fmi2ExitInitializationMode");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)symbol(library, "fmi2Terminate");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)symbol(library, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)symbol(library, "fmi2SetInteger");
    fmi2SetBooleanTYPE *set_boolean = (fmi2SetBooleanTYPE *)symbol(library, "fmi2SetBoolean");
    fmi2SetStringTYPE *set_string = (fmi2SetStringTYPE *)symbol(library, "fmi2SetString");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)symbol(library, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)symbol(library, "fmi2DoStep");

    FILE *input = stdin;
    if (input_file && strcmp(input_file, "-") != 0) {
        input = fopen(input_file, "r");
        if (input == NULL) {
            fprintf(stderr, "fmi2_host: cannot open input file %s: %s\n", input_file, strerror(errno));
            return 1;
        }
    }

    char resources[4200];
    snprintf(resources, sizeof resources, "file://%s/resources", fmu_dir);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate(instance, fmi2CoSimulation, guid, resources, &callbacks, fmi2False, logging_on);
    if (c == NULL) {
        fprintf(stderr, "fmi2_host: fmi2Instantiate failed\n");
        return 1;
    }
    for (size_t k = 0; k < n_parameters; ++k)
        set_parameter(c, parameters[k], set_real, set_integer, set_boolean, set_string);
    check(setup(c, fmi2False, 0.0, start_time, fmi2False, 0.0), "fmi2SetupExperiment");
    check(enter(c), "fmi2EnterInitializationMode");
    check(exit_init(c), "fmi2ExitInitializationMode");

    fmi2Real in_values[MAX_VARIABLES], out_values[MAX_VARIABLES];
    check(get_real(c, outputs, n_outputs, out_values), "fmi2GetReal");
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
            fprintf(stderr, "fmi2_host: input line %ld: no time value\n", line_number);
            return 1;
        }
        for (size_t k = 0; k < n_inputs; ++k) {
            cursor = end;
            in_values[k] = strtod(cursor, &end);
            if (end == cursor) {
                fprintf(stderr, "fmi2_host: input line %ld: expected %zu input values after the time\n",
                        line_number, n_inputs);
                return 1;
            }
        }
        if (n_inputs) check(set_real(c, inputs, n_inputs, in_values), "fmi2SetReal");
        char call[64];
        snprintf(call, sizeof call, "fmi2DoStep at t = %.17g", time);
        check(do_step(c, time, step, fmi2True), call);
        check(get_real(c, outputs, n_outputs, out_values), "fmi2GetReal");
        print_outputs(time + step, out_values, n_outputs);
    }
    if (ferror(input)) {
        fprintf(stderr, "fmi2_host: error reading the input file\n");
        return 1;
    }
    check(terminate(c), "fmi2Terminate");
    free_instance(c);
    if (fflush(stdout) != 0) {
        fprintf(stderr, "fmi2_host: cannot write the outputs\n");
        return 1;
    }
    return 0;
}
