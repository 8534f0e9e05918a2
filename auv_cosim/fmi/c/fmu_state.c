/*
 * The FMU state of the shared FMI layer, saved bit for bit and refused when damaged.
 *
 * An fmi2FMUstate and its serialised form are the same bytes:
 *   "auv-cosim native FMU state 1\n", the model identifier and a NUL,
 *   the payload length (uint32), the payload, the CRC-32 (IEEE 802.3) of everything before it (uint32).
 * The payload holds the FMI state (mode), the start time, the FMU's time, the previous step, whether the
 * model is built, every variable's value (Real: 8 bytes, Integer and Boolean: 4, String: its length as
 * uint32 and its bytes), then the model's state struct (its size as uint32 and its bytes).
 * Integers are in the byte order of the machine that wrote them; a state moves between instances of the
 * same binary. Setting a state first decodes and checks it completely (header, identifier, length,
 * CRC, every value against its check, the fixed parameters of an initialised instance), and only then
 * changes the instance: a refused state leaves it as it was.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "layer.h"

static const char MAGIC[] = "auv-cosim native FMU state 1\n";

typedef struct {
    unsigned char *bytes;
    size_t size, capacity;
} Writer;

static void put(Writer *writer, const void *data, size_t size)
{
    if (writer->size + size > writer->capacity) {
        size_t capacity = 2 * (writer->size + size) + 256;
        unsigned char *grown = realloc(writer->bytes, capacity);
        if (grown == NULL) {
            free(writer->bytes);
            writer->bytes = NULL;
            writer->capacity = writer->size = 0;
            return;
        }
        writer->bytes = grown;
        writer->capacity = capacity;
    }
    if (writer->bytes == NULL && writer->capacity == 0)
        return;
    memcpy(writer->bytes + writer->size, data, size);
    writer->size += size;
}

static void put_u32(Writer *writer, uint32_t value) { put(writer, &value, sizeof value); }

static void put_i32(Writer *writer, int32_t value) { put(writer, &value, sizeof value); }

static void put_double(Writer *writer, double value) { put(writer, &value, sizeof value); }

static uint32_t crc32(const unsigned char *bytes, size_t size)
{
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < size; i++) {
        crc ^= bytes[i];
        for (int bit = 0; bit < 8; bit++)
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static void put_payload(Writer *writer, const Instance *instance)
{
    put_i32(writer, (int32_t)instance->mode);
    put_double(writer, instance->start_time);
    put_double(writer, instance->time);
    put_double(writer, instance->previous_step);
    put_i32(writer, instance->model_ready);
    for (int i = 0; i < fmu_info.variable_count; i++) {
        const Value *value = &instance->values[i];
        switch (fmu_info.variables[i].type) {
        case TYPE_REAL:
            put_double(writer, value->real);
            break;
        case TYPE_STRING:
            put_u32(writer, (uint32_t)strlen(value->string));
            put(writer, value->string, strlen(value->string));
            break;
        default:
            put_i32(writer, value->integer);
        }
    }
    put_u32(writer, (uint32_t)model_state_size);
    put(writer, instance->model, model_state_size);
}

SavedState *save_state(const Instance *instance)
{
    Writer payload = {NULL, 0, 0}, whole = {NULL, 0, 0};
    put_payload(&payload, instance);
    SavedState *state = calloc(1, sizeof *state);
    if (payload.bytes == NULL || state == NULL) {
        free(payload.bytes);
        free(state);
        return NULL;
    }
    put(&whole, MAGIC, strlen(MAGIC));
    put(&whole, fmu_info.model_identifier, strlen(fmu_info.model_identifier) + 1);
    put_u32(&whole, (uint32_t)payload.size);
    put(&whole, payload.bytes, payload.size);
    free(payload.bytes);
    if (whole.bytes == NULL) {
        free(state);
        return NULL;
    }
    put_u32(&whole, crc32(whole.bytes, whole.size));
    if (whole.bytes == NULL) {
        free(state);
        return NULL;
    }
    state->bytes = whole.bytes;
    state->size = whole.size;
    return state;
}

void free_saved_state(SavedState *state)
{
    if (state == NULL)
        return;
    free(state->bytes);
    free(state);
}

typedef struct {
    const unsigned char *bytes;
    size_t size, at;
    int short_read;
} Reader;

static const unsigned char *take(Reader *reader, size_t size)
{
    if (reader->short_read || reader->size - reader->at < size) {
        reader->short_read = 1;
        return NULL;
    }
    const unsigned char *data = reader->bytes + reader->at;
    reader->at += size;
    return data;
}

static uint32_t take_u32(Reader *reader)
{
    uint32_t value = 0;
    const unsigned char *data = take(reader, sizeof value);
    if (data)
        memcpy(&value, data, sizeof value);
    return value;
}

static int32_t take_i32(Reader *reader) { return (int32_t)take_u32(reader); }

static double take_double(Reader *reader)
{
    double value = 0.0;
    const unsigned char *data = take(reader, sizeof value);
    if (data)
        memcpy(&value, data, sizeof value);
    return value;
}

/* A decoded state: its values point into the bytes (strings are copied only when it is applied). */
typedef struct {
    Mode mode;
    double start_time, time, previous_step;
    int model_ready;
    Value *values;
    const unsigned char **string_bytes;
    uint32_t *string_lengths;
    const unsigned char *model;
} Decoded;

/* One state bit, of the states in which an FMU state can be taken. */
static int is_mode(int32_t mode)
{
    unsigned bits = (unsigned)mode;
    return mode > 0 && (bits & (bits - 1)) == 0 && (bits & ALLOWED_fmi2GetFMUstate) == bits;
}

/* The header: magic, this FMU's identifier, the length, the CRC. 0, or 1 with the reason. */
static int check_header(const unsigned char *bytes, size_t size, Reader *payload, Message *message)
{
    size_t magic = strlen(MAGIC), identifier = strlen(fmu_info.model_identifier) + 1;
    if (size < magic || memcmp(bytes, MAGIC, magic) != 0)
        return fail(message, "it is not an FMU state of an auv-cosim native FMU (no state header)");
    const unsigned char *name = bytes + magic;
    size_t rest = size - magic;
    const unsigned char *end = memchr(name, '\0', rest);
    if (end == NULL)
        return fail(message, "it is damaged: its model identifier is cut");
    if ((size_t)(end - name) + 1 != identifier || memcmp(name, fmu_info.model_identifier, identifier) != 0)
        return fail(message, "it is a state of %.64s, not of a %s", (const char *)name, fmu_info.model_identifier);
    Reader reader = {bytes, size, magic + identifier, 0};
    uint32_t length = take_u32(&reader);
    if (reader.short_read || size - reader.at != (size_t)length + 4)
        return fail(message, "it is damaged: %zu bytes where its header announces %zu", size,
                    reader.at + (size_t)length + 4);
    uint32_t stored;
    memcpy(&stored, bytes + size - 4, sizeof stored);
    if (crc32(bytes, size - 4) != stored)
        return fail(message, "its CRC-32 does not match: the bytes were changed");
    payload->bytes = bytes + reader.at;
    payload->size = length;
    payload->at = 0;
    payload->short_read = 0;
    return 0;
}

static int decode_values(Reader *reader, Decoded *decoded, Message *message)
{
    for (int i = 0; i < fmu_info.variable_count; i++) {
        const VariableInfo *info = &fmu_info.variables[i];
        if (info->type == TYPE_REAL)
            decoded->values[i].real = take_double(reader);
        else if (info->type == TYPE_STRING) {
            decoded->string_lengths[i] = take_u32(reader);
            decoded->string_bytes[i] = take(reader, decoded->string_lengths[i]);
        } else
            decoded->values[i].integer = take_i32(reader);
        if (reader->short_read)
            return fail(message, "it is damaged: cut at variable %s", info->name);
    }
    uint32_t size = take_u32(reader);
    if (size != model_state_size)
        return fail(message, "its model state has %u bytes, this FMU's has %zu", (unsigned)size, model_state_size);
    decoded->model = take(reader, model_state_size);
    if (reader->short_read || reader->at != reader->size)
        return fail(message, "it is damaged: its payload does not end where its length says");
    return 0;
}

static int decode(Reader *reader, Decoded *decoded, Message *message)
{
    int32_t mode = take_i32(reader);
    decoded->start_time = take_double(reader);
    decoded->time = take_double(reader);
    decoded->previous_step = take_double(reader);
    decoded->model_ready = take_i32(reader);
    if (reader->short_read)
        return fail(message, "it is damaged: cut in its header");
    if (!is_mode(mode))
        return fail(message, "its FMI state %d is not one of the FMU's states", (int)mode);
    decoded->mode = (Mode)mode;
    return decode_values(reader, decoded, message);
}

/* The string of a decoded String variable as a NUL-terminated copy (NULL if out of memory). */
static char *string_copy(const Decoded *decoded, int i)
{
    char *text = malloc(decoded->string_lengths[i] + 1);
    if (text) {
        memcpy(text, decoded->string_bytes[i], decoded->string_lengths[i]);
        text[decoded->string_lengths[i]] = '\0';
    }
    return text;
}

static int check_times(const Decoded *decoded, Message *message)
{
    char shown[40];
    const double times[3] = {decoded->start_time, decoded->time, decoded->previous_step};
    const char *names[3] = {"start time", "time", "previous step"};
    for (int i = 0; i < 3; i++)
        if (!isfinite(times[i])) {
            format_real(shown, sizeof shown, times[i]);
            return fail(message, "its %s = %s is not a finite number", names[i], shown);
        }
    if (decoded->previous_step < 0.0)
        return fail(message, "its previous step %g is negative", decoded->previous_step);
    if (decoded->model_ready != 0 && decoded->model_ready != 1)
        return fail(message, "it is damaged: model flag %d", decoded->model_ready);
    if ((decoded->mode & (STATE_stepComplete | STATE_stepFailed | STATE_stepCanceled)) && !decoded->model_ready)
        return fail(message, "it is damaged: stepping without a model");
    return 0;
}

/* Every value of the state is one this FMU can hold; an initialised instance keeps its fixed parameters. */
static int check_decoded(const Instance *instance, Decoded *decoded, Message *message)
{
    if (check_times(decoded, message))
        return 1;
    int keeps_parameters = instance->model_ready;
    char shown[40], here[40];
    for (int i = 0; i < fmu_info.variable_count; i++) {
        const VariableInfo *info = &fmu_info.variables[i];
        Value value = decoded->values[i];
        char *text = NULL;
        if (info->type == TYPE_STRING) {
            text = string_copy(decoded, i);
            if (text == NULL)
                return fail(message, "out of memory");
            if (strlen(text) != decoded->string_lengths[i]) {
                free(text);
                return fail(message, "it is damaged: %s holds a NUL character", info->name);
            }
            value.string = text;
        }
        int problem = 0;
        if (info->type == TYPE_REAL && !isfinite(value.real)) {
            format_real(shown, sizeof shown, value.real);
            problem = fail(message, "%s = %s is not finite", info->name, shown);
        } else if (info->type == TYPE_BOOLEAN && value.integer != 0 && value.integer != 1)
            problem = fail(message, "%s = %d is not a Boolean", info->name, value.integer);
        else if (info->causality == CAUSALITY_PARAMETER)
            problem = check_value(info, &value, message);
        if (!problem && keeps_parameters && info->causality == CAUSALITY_PARAMETER && !info->tunable) {
            const Value *current = &instance->values[i];
            int same = info->type == TYPE_REAL     ? value.real == current->real
                       : info->type == TYPE_STRING ? strcmp(value.string, current->string) == 0
                                                   : value.integer == current->integer;
            if (!same) {
                if (info->type == TYPE_REAL) {
                    format_real(shown, sizeof shown, value.real);
                    format_real(here, sizeof here, current->real);
                    problem = fail(message, "it was taken with other parameters: %s = %s (here %s)", info->name,
                                   shown, here);
                } else if (info->type == TYPE_STRING)
                    problem = fail(message, "it was taken with other parameters: %s = '%s' (here '%s')",
                                   info->name, value.string, current->string);
                else
                    problem = fail(message, "it was taken with other parameters: %s = %d (here %d)", info->name,
                                   value.integer, current->integer);
            }
        }
        free(text);
        if (problem)
            return 1;
    }
    return 0;
}

/* Copy the decoded state into the instance; 1 only if out of memory (the instance then unchanged). */
static int apply(Instance *instance, const Decoded *decoded, Message *message)
{
    int count = fmu_info.variable_count;
    char **strings = calloc((size_t)count, sizeof *strings);
    if (strings == NULL)
        return fail(message, "out of memory");
    for (int i = 0; i < count; i++)
        if (fmu_info.variables[i].type == TYPE_STRING && (strings[i] = string_copy(decoded, i)) == NULL) {
            for (int j = 0; j < i; j++)
                free(strings[j]);
            free(strings);
            return fail(message, "out of memory");
        }
    for (int i = 0; i < count; i++) {
        if (fmu_info.variables[i].type == TYPE_STRING) {
            free(instance->values[i].string);
            instance->values[i].string = strings[i];
        } else
            instance->values[i] = decoded->values[i];
    }
    free(strings);
    instance->mode = decoded->mode;
    instance->start_time = decoded->start_time;
    instance->time = decoded->time;
    instance->previous_step = decoded->previous_step;
    instance->model_ready = decoded->model_ready;
    memcpy(instance->model, decoded->model, model_state_size);
    return 0;
}

int restore_state(Instance *instance, const unsigned char *bytes, size_t size, Message *message)
{
    Reader payload = {NULL, 0, 0, 0};
    if (bytes == NULL)
        return fail(message, "it is not an FMU state (NULL)");
    if (check_header(bytes, size, &payload, message))
        return 1;
    int count = fmu_info.variable_count;
    Decoded decoded = {0};
    decoded.values = calloc((size_t)count, sizeof *decoded.values);
    decoded.string_bytes = calloc((size_t)count, sizeof *decoded.string_bytes);
    decoded.string_lengths = calloc((size_t)count, sizeof *decoded.string_lengths);
    int problem = decoded.values == NULL || decoded.string_bytes == NULL || decoded.string_lengths == NULL
                      ? fail(message, "out of memory")
                      : decode(&payload, &decoded, message) || check_decoded(instance, &decoded, message)
                            || apply(instance, &decoded, message);
    free(decoded.values);
    free(decoded.string_bytes);
    free(decoded.string_lengths);
    return problem;
}
