/*
 * A structure-aware fuzz target for the FMU state of one native FMU, linked with the FMU's own sources and
 * built with -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all by
 * auv_cosim/build/native_fuzz.py, so that any out-of-bounds access, undefined behaviour or float-to-int
 * overflow aborts the run.
 *
 *     fuzz_state <seconds> <seed> <corpus folder> [name=value ...]
 *     fuzz_state write-seeds=<prefix> <seed> <corpus folder> [name=value ...]
 *
 * Seeds: every *.state file of the corpus folder, and the serialised states of an instance (built with the
 * given parameters) at its start and after 1, 7 and 40 steps of random inputs. Each case mutates a seed as
 * an attacker would (random bytes and bits; the doubles and integers of the payload set to inf, nan, -1,
 * 1e308, 2^53, INT_MAX ...; the times; cuts; lengths), mostly with the length and the CRC-32 recomputed so
 * that the case reaches the checks of the model's data. It sets the case into an initialised instance or
 * into one that was only instantiated, and steps what it accepts three times, by 1 ms or by a hostile step
 * (up to 1e308 s), then takes its state again. A case fails (exit 1, the case written to fuzz-failure.bin)
 * if a refused state changed the instance, if an accepted state does not serialise back to the same bytes,
 * or (exit 3) if it takes longer than the per-case limit (SIGALRM: a hang). Prints "cases N accepted A
 * refused R" at the end. With write-seeds=<prefix> it writes its states after 7 and 40 steps to <prefix>-<k>.state
 * (the committed corpus, native/fuzz/corpus/<FMU>/) instead.
 */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"
#include "layer.h" /* state_crc32: the FMU's own CRC, so a mutated state is made right as the FMU checks it */

#define MAX_SEEDS 64
#define CASE_SECONDS 2 /* a case that takes longer hangs */
#define STEPS_AFTER 3
#define H 1e-3

typedef struct {
    unsigned char *bytes;
    size_t size;
} Blob;

static Blob seeds[MAX_SEEDS];
static int seed_count;
static const Blob *current_case;
static uint64_t rng_state;

static uint64_t next_random(void) /* xorshift64* */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ULL;
}

static size_t below(size_t n) { return n ? (size_t)(next_random() % n) : 0; }

static void write_failure(void)
{
    FILE *file = fopen("fuzz-failure.bin", "wb");
    if (file && current_case) {
        fwrite(current_case->bytes, 1, current_case->size, file);
        fclose(file);
    }
}

static void on_alarm(int signal_number)
{
    (void)signal_number;
    static const char text[] = "fuzz_state: a case took longer than the per-case limit (hang)\n";
    write(2, text, sizeof text - 1);
    write_failure();
    _exit(3);
}

static void quiet_logger(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    (void)environment, (void)name, (void)status, (void)category, (void)message;
}

static const fmi2CallbackFunctions CALLBACKS = {quiet_logger, calloc, free, NULL, NULL};

static void finding(const char *what)
{
    fprintf(stderr, "fuzz_state: %s\n", what);
    write_failure();
    exit(1);
}

static const VariableInfo *variable(const char *name)
{
    for (int i = 0; i < fmu_info.variable_count; i++)
        if (strcmp(fmu_info.variables[i].name, name) == 0)
            return &fmu_info.variables[i];
    return NULL;
}

/* Set "name=value" with the setter of the variable's type; exit 2 if there is no such variable. */
static void set_parameter(fmi2Component c, const char *assignment)
{
    char name[200];
    const char *equals = strchr(assignment, '=');
    if (equals == NULL || (size_t)(equals - assignment) >= sizeof name) {
        fprintf(stderr, "fuzz_state: %s is not name=value\n", assignment);
        exit(2);
    }
    memcpy(name, assignment, (size_t)(equals - assignment));
    name[equals - assignment] = '\0';
    const VariableInfo *info = variable(name);
    if (info == NULL) {
        fprintf(stderr, "fuzz_state: %s has no variable %s\n", fmu_info.model_identifier, name);
        exit(2);
    }
    const char *text = equals + 1;
    fmi2Status status;
    if (info->type == TYPE_REAL) {
        fmi2Real value = strtod(text, NULL);
        status = fmi2SetReal(c, &info->vr, 1, &value);
    } else if (info->type == TYPE_STRING)
        status = fmi2SetString(c, &info->vr, 1, &text);
    else {
        fmi2Integer value = (fmi2Integer)strtol(text, NULL, 10);
        status = info->type == TYPE_INTEGER ? fmi2SetInteger(c, &info->vr, 1, &value)
                                            : fmi2SetBoolean(c, &info->vr, 1, &value);
    }
    if (status != fmi2OK) {
        fprintf(stderr, "fuzz_state: %s refused\n", assignment);
        exit(2);
    }
}

static fmi2Component instance(int initialised, int count, char **parameters)
{
    fmi2Component c = fmi2Instantiate("fuzz", fmi2CoSimulation, fmu_info.guid, "", &CALLBACKS, fmi2False, fmi2False);
    if (c == NULL)
        finding("fmi2Instantiate failed");
    if (!initialised)
        return c;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    for (int i = 0; i < count; i++)
        set_parameter(c, parameters[i]);
    if (fmi2ExitInitializationMode(c) != fmi2OK) {
        fprintf(stderr, "fuzz_state: the parameters do not initialise %s\n", fmu_info.model_identifier);
        exit(2);
    }
    return c;
}

/* The serialised current state of c (malloc'd). */
static Blob serialise(fmi2Component c)
{
    fmi2FMUstate state = NULL;
    Blob blob = {NULL, 0};
    if (fmi2GetFMUstate(c, &state) != fmi2OK || fmi2SerializedFMUstateSize(c, state, &blob.size) != fmi2OK)
        finding("fmi2GetFMUstate failed");
    blob.bytes = malloc(blob.size);
    if (blob.bytes == NULL || fmi2SerializeFMUstate(c, state, (fmi2Byte *)blob.bytes, blob.size) != fmi2OK)
        finding("fmi2SerializeFMUstate failed");
    fmi2FreeFMUstate(c, &state);
    return blob;
}

static void add_seed(Blob blob)
{
    if (seed_count < MAX_SEEDS)
        seeds[seed_count++] = blob;
    else
        free(blob.bytes);
}

static void set_random_inputs(fmi2Component c)
{
    for (int i = 0; i < fmu_info.variable_count; i++)
        if (fmu_info.variables[i].causality == CAUSALITY_INPUT) {
            fmi2Real value = ((double)below(2001) - 1000.0) / 1000.0;
            fmi2SetReal(c, &fmu_info.variables[i].vr, 1, &value);
        }
}

/* The seeds an instance gives: its state at the start, after 1, 7 and 40 steps, and a fresh instance's; for
 * the corpus (corpus_only) after 7 and 40 steps only. */
static void make_seeds(int count, char **parameters, int corpus_only)
{
    fmi2Component c = instance(1, count, parameters);
    if (!corpus_only)
        add_seed(serialise(c));
    double t = 0.0;
    for (int step = 1; step <= 40; step++) {
        set_random_inputs(c);
        if (fmi2DoStep(c, t, H, fmi2True) != fmi2OK)
            break;
        t += H;
        if ((step == 1 && !corpus_only) || step == 7 || step == 40)
            add_seed(serialise(c));
    }
    fmi2FreeInstance(c);
    if (corpus_only)
        return;
    fmi2Component fresh = instance(0, 0, NULL);
    add_seed(serialise(fresh));
    fmi2FreeInstance(fresh);
}

/* Every *.state file of the corpus folder (a missing folder: none). */
static void read_corpus(const char *folder)
{
    char path[4096];
    DIR *directory = opendir(folder);
    if (directory == NULL)
        return;
    struct dirent *entry;
    while ((entry = readdir(directory)) != NULL) {
        size_t length = strlen(entry->d_name);
        if (length < 6 || strcmp(entry->d_name + length - 6, ".state") != 0)
            continue;
        snprintf(path, sizeof path, "%s/%s", folder, entry->d_name);
        FILE *file = fopen(path, "rb");
        if (file == NULL)
            continue;
        Blob blob = {malloc(1 << 20), 0};
        if (blob.bytes)
            blob.size = fread(blob.bytes, 1, 1 << 20, file);
        fclose(file);
        add_seed(blob);
    }
    closedir(directory);
}

/* The seeds this run made, as <prefix>-<k>.state. */
static int write_seeds(const char *prefix)
{
    char path[4096];
    for (int i = 0; i < seed_count; i++) {
        snprintf(path, sizeof path, "%s-%d.state", prefix, i);
        FILE *file = fopen(path, "wb");
        if (file == NULL || fwrite(seeds[i].bytes, 1, seeds[i].size, file) != seeds[i].size) {
            fprintf(stderr, "fuzz_state: cannot write %s\n", path);
            return 2;
        }
        fclose(file);
    }
    printf("wrote %d seeds to %s-*.state\n", seed_count, prefix);
    return 0;
}

/* Where the payload starts (after magic, identifier and length), or 0 if the seed has no header. */
static size_t payload_start(const Blob *blob)
{
    const unsigned char *end = memchr(blob->bytes, '\n', blob->size < 64 ? blob->size : 64);
    if (end == NULL)
        return 0;
    size_t at = (size_t)(end - blob->bytes) + 1;
    const unsigned char *nul = memchr(blob->bytes + at, '\0', blob->size - at);
    return nul ? (size_t)(nul - blob->bytes) + 1 + 4 : 0;
}

static const double SPECIAL_DOUBLES[] = {INFINITY, -INFINITY, NAN, -1.0, 0.0, -0.0, 1e308, -1e308, 1e300, 9007199254740992.0,
                                         9007199254740993.0, 4.9e-324, 1e-300, 2.0, 0.5, 100.0, 1e18, -1e-3};
static const int32_t SPECIAL_INTEGERS[] = {-1, 0, 1, 2, 3, 7, 8, 99, 624, 625, 1000, INT32_MAX, INT32_MIN, 65536};

/* One mutation of the payload [start, end) of the case. */
static void mutate_once(Blob *blob, size_t start, size_t end)
{
    if (end <= start + 8)
        return;
    size_t span = end - start;
    switch (below(7)) {
    case 0: /* a random bit */
        blob->bytes[start + below(span)] ^= (unsigned char)(1u << below(8));
        break;
    case 1: /* a random byte */
        blob->bytes[start + below(span)] = (unsigned char)below(256);
        break;
    case 2:
    case 3: { /* an aligned double of the model's data or the header set to a special value */
        size_t at = start + 8 * below(span / 8);
        double value = SPECIAL_DOUBLES[below(sizeof SPECIAL_DOUBLES / sizeof SPECIAL_DOUBLES[0])];
        if (at + 8 <= end)
            memcpy(blob->bytes + at, &value, 8);
        break;
    }
    case 4:
    case 5: { /* an int32 set to a special value */
        size_t at = start + 4 * below(span / 4);
        int32_t value = SPECIAL_INTEGERS[below(sizeof SPECIAL_INTEGERS / sizeof SPECIAL_INTEGERS[0])];
        if (at + 4 <= end)
            memcpy(blob->bytes + at, &value, 4);
        break;
    }
    default: { /* a double scaled */
        size_t at = start + 8 * below(span / 8);
        double value;
        if (at + 8 <= end) {
            memcpy(&value, blob->bytes + at, 8);
            value *= below(2) ? -1e3 : 1e-3;
            memcpy(blob->bytes + at, &value, 8);
        }
    }
    }
}

/* A mutated copy of a seed, usually with its length and CRC made right again. */
static Blob mutated(const Blob *seed)
{
    Blob blob = {malloc(seed->size + 64), seed->size};
    if (blob.bytes == NULL)
        finding("out of memory");
    memcpy(blob.bytes, seed->bytes, seed->size);
    size_t start = payload_start(seed);
    if (start == 0 || seed->size < start + 4) {
        mutate_once(&blob, 0, blob.size);
        return blob;
    }
    size_t end = blob.size - 4, choice = below(20);
    int mutations = 1 + (int)below(4);
    size_t model = end - start > model_state_size ? end - model_state_size : start; /* the model's data */
    for (int i = 0; i < mutations; i++)
        mutate_once(&blob, below(4) ? model : start, end);
    if (choice == 17 && start + 28 <= end) { /* the start time, the time or the previous step (payload 4, 12, 20) */
        double value = below(2) ? SPECIAL_DOUBLES[below(sizeof SPECIAL_DOUBLES / sizeof SPECIAL_DOUBLES[0])]
                                : ldexp(1.0, (int)below(80)) * (below(2) ? 1.0 : 3.0);
        memcpy(blob.bytes + start + 4 + 8 * below(3), &value, 8);
    }
    if (choice == 14) /* cut */
        blob.size = start + below(blob.size - start);
    if (choice == 15) { /* a wrong length */
        uint32_t length = (uint32_t)next_random();
        memcpy(blob.bytes + start - 4, &length, 4);
    }
    if (choice != 16 && choice != 14 && blob.size >= start + 4) { /* the CRC made right */
        uint32_t crc = state_crc32(blob.bytes, blob.size - 4);
        memcpy(blob.bytes + blob.size - 4, &crc, 4);
    }
    return blob;
}

static int same(const Blob *a, const Blob *b) { return a->size == b->size && memcmp(a->bytes, b->bytes, a->size) == 0; }

/* Set the case into c: a refusal must change nothing, an acceptance must serialise back to the case. */
static int try_case(fmi2Component c, const Blob *blob)
{
    Blob before = serialise(c);
    fmi2FMUstate state = NULL;
    int accepted = 0;
    if (fmi2DeSerializeFMUstate(c, (const fmi2Byte *)blob->bytes, blob->size, &state) == fmi2OK) {
        accepted = fmi2SetFMUstate(c, state) == fmi2OK;
        fmi2FreeFMUstate(c, &state);
    }
    Blob after = serialise(c);
    if (!accepted && !same(&before, &after))
        finding("a refused state changed the instance");
    if (accepted && !same(blob, &after))
        finding("an accepted state does not serialise back to its bytes");
    free(before.bytes);
    free(after.bytes);
    if (accepted) {
        static const double STEPS[] = {H, H, H, 0.1, 7.0, 1e6, 1e300, 5e307, 1e308}; /* s: hostile step sizes too */
        fmi2Real t;
        for (int step = 0; step < STEPS_AFTER; step++) {
            set_random_inputs(c);
            double h = STEPS[below(sizeof STEPS / sizeof STEPS[0])];
            if (fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) != fmi2OK || fmi2DoStep(c, t, h, fmi2True) != fmi2OK)
                break;
        }
        Blob again = serialise(c);
        free(again.bytes);
    }
    return accepted;
}

/* Seconds of the monotonic clock: the fuzzing time to the nanosecond (time() would round it to whole seconds). */
static double monotonic_seconds(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: fuzz_state <seconds> <seed> <corpus folder> [name=value ...]\n");
        return 2;
    }
    rng_state = strtoull(argv[2], NULL, 10) * 0x9E3779B97F4A7C15ULL + 1;
    if (strncmp(argv[1], "write-seeds=", 12) == 0) {
        make_seeds(argc - 4, argv + 4, 1);
        return write_seeds(argv[1] + 12);
    }
    double seconds = strtod(argv[1], NULL);
    read_corpus(argv[3]);
    make_seeds(argc - 4, argv + 4, 0);
    signal(SIGALRM, on_alarm);
    long cases = 0, accepted = 0;
    double end = monotonic_seconds() + seconds;
    fmi2Component initialised = instance(1, argc - 4, argv + 4), fresh = instance(0, 0, NULL);
    while (monotonic_seconds() < end) {
        Blob blob = mutated(&seeds[below((size_t)seed_count)]);
        current_case = &blob;
        alarm(CASE_SECONDS);
        fmi2Component c = below(4) ? initialised : fresh;
        accepted += try_case(c, &blob);
        fmi2Reset(fresh);
        if (c == initialised) { /* back to an initialised instance with the parameters */
            fmi2FreeInstance(initialised);
            initialised = instance(1, argc - 4, argv + 4);
        }
        alarm(0);
        current_case = NULL;
        free(blob.bytes);
        cases++;
    }
    fmi2FreeInstance(initialised);
    fmi2FreeInstance(fresh);
    for (int i = 0; i < seed_count; i++)
        free(seeds[i].bytes);
    printf("cases %ld accepted %ld refused %ld\n", cases, accepted, cases - accepted);
    return 0;
}
