/*
 * win64_host: a plain Windows FMI 2.0 co-simulation importer (for wine), no dlopen, no Python.
 *
 * It loads the DLL with LoadLibrary, instantiates it (with the resource location given, "" for none),
 * initialises it with its defaults, prints the outputs after initialisation when asked (-0 as the first
 * argument), then for each of the steps reads a line of the input file ("v1 v2 ..."; "-" for no inputs),
 * sets the inputs, calls fmi2DoStep and prints the outputs (%.17g, one line per step).
 *
 * usage: win64_host [-0] DLL GUID RESOURCE_URI STEP STEPS INPUT_FILE N_IN VR... N_OUT VR...
 * Every FMU message goes to stderr; a failed load or call exits with 1.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <windows.h>

#include "fmi2Functions.h"

#define MAX_VARIABLES 256

static void logger(fmi2ComponentEnvironment e, fmi2String i, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    (void)e; (void)i; (void)s; (void)c;
    va_list a;
    va_start(a, m);
    vfprintf(stderr, m, a);
    va_end(a);
    fputc('\n', stderr);
}

static void print_outputs(fmi2GetRealTYPE *get_real, fmi2Component c, const fmi2ValueReference *out, int n_out)
{
    double values[MAX_VARIABLES];
    get_real(c, out, (size_t)n_out, values);
    for (int i = 0; i < n_out; i++) printf("%.17g%c", values[i], i + 1 < n_out ? ' ' : '\n');
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)GetProcAddress(library, #name)

int main(int argc, char **argv)
{
    int at = 1, initial = argc > 1 && strcmp(argv[1], "-0") == 0;
    at += initial;
    if (argc < at + 7) {
        fprintf(stderr, "usage: win64_host [-0] DLL GUID URI STEP STEPS INPUTS N_IN VR... N_OUT VR...\n");
        return 2;
    }
    HMODULE library = LoadLibraryA(argv[at]);
    if (!library) { fprintf(stderr, "LoadLibrary failed: %lu\n", GetLastError()); return 1; }
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2GetReal); LOAD(fmi2DoStep);
    LOAD(fmi2Terminate); LOAD(fmi2FreeInstance);
    const char *guid = argv[at + 1], *uri = argv[at + 2];
    double h = atof(argv[at + 3]);
    long steps = atol(argv[at + 4]);
    FILE *file = strcmp(argv[at + 5], "-") == 0 ? NULL : fopen(argv[at + 5], "r");
    at += 6;
    int n_in = atoi(argv[at++]);
    fmi2ValueReference in[MAX_VARIABLES], out[MAX_VARIABLES];
    double in_values[MAX_VARIABLES];
    for (int i = 0; i < n_in && i < MAX_VARIABLES && at < argc; i++) in[i] = (fmi2ValueReference)atol(argv[at++]);
    int n_out = at < argc ? atoi(argv[at++]) : 0;
    for (int i = 0; i < n_out && i < MAX_VARIABLES && at < argc; i++) out[i] = (fmi2ValueReference)atol(argv[at++]);
    if (n_in > MAX_VARIABLES || n_out > MAX_VARIABLES || at != argc || (n_in > 0 && !file)) {
        fprintf(stderr, "win64_host: bad arguments or no input file\n");
        return 2;
    }
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("win64", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    if (fmi2ExitInitializationMode(c) != fmi2OK) { fprintf(stderr, "fmi2ExitInitializationMode failed\n"); return 1; }
    if (initial) print_outputs(fmi2GetReal, c, out, n_out);
    for (long n = 0; n < steps; n++) {
        for (int i = 0; i < n_in; i++)
            if (fscanf(file, "%lf", &in_values[i]) != 1) return 1;
        if (n_in > 0) fmi2SetReal(c, in, (size_t)n_in, in_values);
        if (fmi2DoStep(c, n * h, h, fmi2True) != fmi2OK) {
            fprintf(stderr, "fmi2DoStep failed at step %ld\n", n);
            return 1;
        }
        print_outputs(fmi2GetReal, c, out, n_out);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
