/*
 * step_host: the cost per step of an FMI 2.0 co-simulation FMU, measured in plain C (no Python in the process).
 *
 *   step_host UNZIPPED_FMU MODEL_IDENTIFIER GUID STEP_SIZE STEPS EVERY
 *
 * Instantiates the extracted FMU, initialises it at t = 0, then runs STEPS / EVERY doSteps of EVERY * STEP_SIZE,
 * reading every Real output (value references 0 .. count - 1 after the first doStep: the native system FMUs'
 * outputs) into memory after each, and prints the time per system step in microseconds over the stepping
 * loop only (clock_gettime), then a checksum of the outputs so that nothing is optimised away.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)e, (void)category;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, name, message);
}

#define BIND(name) fmi2##name##TYPE *name = (fmi2##name##TYPE *)dlsym(library, "fmi2" #name)

int main(int argc, char **argv)
{
    if (argc != 8) {
        fprintf(stderr, "usage: step_host UNZIPPED ID GUID STEP STEPS EVERY OUTPUTS\n");
        return 2;
    }
    char path[8192], uri[8300];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    double h = atof(argv[4]);
    long steps = atol(argv[5]), every = atol(argv[6]);
    size_t outputs = (size_t)atol(argv[7]);
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 1;
    }
    BIND(Instantiate); BIND(SetupExperiment); BIND(EnterInitializationMode); BIND(ExitInitializationMode);
    BIND(DoStep); BIND(GetReal); BIND(FreeInstance);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = Instantiate("bench", fmi2CoSimulation, argv[3], uri, &callbacks, fmi2False, fmi2False);
    if (c == NULL || SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning
        || EnterInitializationMode(c) > fmi2Warning || ExitInitializationMode(c) > fmi2Warning)
        return 1;
    fmi2ValueReference *vr = malloc(outputs * sizeof *vr);
    double *values = malloc(outputs * sizeof *values), checksum = 0.0;
    for (size_t k = 0; k < outputs; k++) vr[k] = (fmi2ValueReference)k;
    struct timespec start, end;
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (long n = 0; n < steps / every; n++) {
        if (DoStep(c, (double)(n * every) * h, (double)every * h, fmi2True) > fmi2Warning
            || GetReal(c, vr, outputs, values) > fmi2Warning)
            return 1;
        checksum += values[n % outputs];
    }
    clock_gettime(CLOCK_MONOTONIC, &end);
    double seconds = (double)(end.tv_sec - start.tv_sec) + 1e-9 * (double)(end.tv_nsec - start.tv_nsec);
    printf("%.6f %.17g\n", seconds / (double)(steps / every * every) * 1e6, checksum);
    FreeInstance(c);
    return 0;
}
