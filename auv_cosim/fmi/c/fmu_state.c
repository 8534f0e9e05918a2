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
 * same binary. The bytes are untrusted input (a CRC-32 stops accidents, not a crafted state): setting a
 * state first decodes it with every length bounded by the bytes there are, then checks it completely
 * (header, identifier, length, CRC; the FMI state, one of those a state is set in, and the model flag it
 * implies; the times finite and in order; every value against its check; the fixed parameters of an
 * initialised instance; the model's data: empty before initialisation, after it what the model's own
 * model_check_state accepts against the model built from the state's parameters), and only then changes
 * the instance: a refused state leaves it as it was.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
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

uint32_t state_crc32(const unsigned char *bytes, size_t size)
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
    put_u32(&whole, state_crc32(whole.bytes, whole.size));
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

/* A decoded state, owning its copies: the strings NUL-terminated, the model's data in an aligned buffer. */
typedef struct {
    Mode mode;
    double start_time, time, previous_step;
    int model_ready;
    Value *values;
    void *model;
} Decoded;

static void free_decoded(Decoded *decoded)
{
    if (decoded->values)
        for (int i = 0; i < fmu_info.variable_count; i++)
            if (fmu_info.variables[i].type == TYPE_STRING)
                free(decoded->values[i].string);
    free(decoded->values);
    free(decoded->model);
}

/* The states in which an FMU state can be set: those in which it can be taken but error (FMI 2.0 gives the
 * values of an instance in the error state for debugging only; auv_cosim/fmi/fmu_state.py refuses it too). */
#define SETTABLE_MODES (STATE_instantiated | STATE_initializationMode | STATE_stepComplete | STATE_terminated)
#define INITIALISED_MODES (STATE_stepComplete | STATE_terminated) /* the model is built: its data is a state */

/* One state bit, of the states in which an FMU state can be set. */
static int is_mode(int32_t mode)
{
    unsigned bits = (unsigned)mode;
    return mode > 0 && (bits & (bits - 1)) == 0 && (bits & SETTABLE_MODES) == bits;
}

/* The header: magic, this FMU's identifier, the length, the CRC. 0, or 1 with the reason. */
static int check_header(const unsigned char *bytes, size_t size, Reader *payload, Message *message)
{
    size_t magic = strlen(MAGIC), identifier = strlen(fmu_info.model_identifier) + 1;
    if (size < magic || memcmp(bytes, MAGIC, magic) != 0)
        return fail(message, "it is not an FMU state of an auv-cosim native FMU (no state header)");
    const unsigned char *name = bytes + magic;
    size_t rest = size - magic;
    const unsigned char *end = memchr(name, '\0', rest < 256 ? rest : 256);
    if (end == NULL)
        return fail(message, "it is damaged: its model identifier is cut");
    if ((size_t)(end - name) + 1 != identifier || memcmp(name, fmu_info.model_identifier, identifier) != 0)
        return fail(message, "it is a state of %.64s, not of a %s", (const char *)name, fmu_info.model_identifier);
    Reader reader = {bytes, size, magic + identifier, 0};
    uint32_t length = take_u32(&reader);
    if (reader.short_read || size - reader.at < 4 || size - reader.at - 4 != (size_t)length)
        return fail(message, "it is damaged: %zu bytes where its header announces %zu", size,
                    reader.at + (size_t)length + 4);
    uint32_t stored;
    memcpy(&stored, bytes + size - 4, sizeof stored);
    if (state_crc32(bytes, size - 4) != stored)
        return fail(message, "its CRC-32 does not match: the bytes were changed");
    payload->bytes = bytes + reader.at;
    payload->size = length;
    payload->at = 0;
    payload->short_read = 0;
    return 0;
}

/* A String variable's bytes as a NUL-terminated copy; 1 if cut, holding a NUL, or out of memory. */
static int take_string(Reader *reader, const VariableInfo *info, char **text, Message *message)
{
    uint32_t length = take_u32(reader);
    const unsigned char *bytes = take(reader, length);
    if (reader->short_read)
        return fail(message, "it is damaged: cut at variable %s (a string of %u bytes announced)", info->name,
                    (unsigned)length);
    if (memchr(bytes, '\0', length) != NULL)
        return fail(message, "it is damaged: %s holds a NUL character", info->name);
    if ((*text = malloc((size_t)length + 1)) == NULL)
        return fail(message, "out of memory");
    memcpy(*text, bytes, length);
    (*text)[length] = '\0';
    return 0;
}

static int decode_values(Reader *reader, Decoded *decoded, Message *message)
{
    for (int i = 0; i < fmu_info.variable_count; i++) {
        const VariableInfo *info = &fmu_info.variables[i];
        if (info->type == TYPE_REAL)
            decoded->values[i].real = take_double(reader);
        else if (info->type == TYPE_STRING) {
            if (take_string(reader, info, &decoded->values[i].string, message))
                return 1;
        } else
            decoded->values[i].integer = take_i32(reader);
        if (reader->short_read)
            return fail(message, "it is damaged: cut at variable %s", info->name);
    }
    uint32_t size = take_u32(reader);
    if (reader->short_read || size != model_state_size)
        return fail(message, "its model data has %u bytes, this FMU's has %zu", (unsigned)size, model_state_size);
    const unsigned char *model = take(reader, model_state_size);
    if (reader->short_read || reader->at != reader->size)
        return fail(message, "it is damaged: its payload does not end where its length says");
    if ((decoded->model = malloc(model_state_size)) == NULL)
        return fail(message, "out of memory");
    memcpy(decoded->model, model, model_state_size);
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
    if (mode == (int32_t)STATE_error)
        return fail(message, "it was taken in state error, after a failure: FMI 2.0 gives the values of that state "
                    "for debugging only");
    if (!is_mode(mode))
        return fail(message, "its FMI state %d is not one of the states a state is set in (instantiated, "
                    "initializationMode, stepComplete, terminated)", (int)mode);
    decoded->mode = (Mode)mode;
    return decode_values(reader, decoded, message);
}

/* The times and the flags: finite, in order, and what the mode implies. */
static int check_times(const Decoded *decoded, Message *message)
{
    char shown[40], other[40];
    const double times[3] = {decoded->start_time, decoded->time, decoded->previous_step};
    const char *names[3] = {"start time", "time", "previous step"};
    for (int i = 0; i < 3; i++)
        if (!isfinite(times[i])) {
            format_real(shown, sizeof shown, times[i]);
            return fail(message, "its %s = %s is not a finite number", names[i], shown);
        }
    if (decoded->previous_step < 0.0) {
        format_real(shown, sizeof shown, decoded->previous_step);
        return fail(message, "its previous step %s is negative", shown);
    }
    int initialised = (decoded->mode & INITIALISED_MODES) != 0;
    if (decoded->model_ready != initialised)
        return fail(message, "it is damaged: model flag %d in state %s (the model is built exactly in stepComplete "
                    "and terminated)", (int)decoded->model_ready,
                    decoded->mode == STATE_instantiated ? "instantiated" : decoded->mode == STATE_initializationMode
                    ? "initializationMode" : decoded->mode == STATE_stepComplete ? "stepComplete" : "terminated");
    if (initialised && !(decoded->start_time <= decoded->time)) {
        format_real(shown, sizeof shown, decoded->start_time);
        format_real(other, sizeof other, decoded->time);
        return fail(message, "its start time %s is after its time %s", shown, other);
    }
    if (!initialised && (decoded->time != 0.0 || decoded->previous_step != 0.0)) {
        format_real(shown, sizeof shown, decoded->time);
        format_real(other, sizeof other, decoded->previous_step);
        return fail(message, "its time %s and previous step %s must be 0 before initialisation", shown, other);
    }
    return 0;
}

/* Every value of the state is one this FMU can hold; an initialised instance keeps its fixed parameters. */
static int check_variables(const Instance *instance, const Decoded *decoded, Message *message)
{
    int keeps_parameters = instance->model_ready;
    char shown[40], here[40];
    for (int i = 0; i < fmu_info.variable_count; i++) {
        const VariableInfo *info = &fmu_info.variables[i];
        Value value = decoded->values[i];
        if (info->type == TYPE_REAL && !isfinite(value.real)) {
            format_real(shown, sizeof shown, value.real);
            return fail(message, "%s = %s is not finite", info->name, shown);
        }
        if (info->type == TYPE_BOOLEAN && value.integer != 0 && value.integer != 1)
            return fail(message, "%s = %d is not a Boolean", info->name, value.integer);
        if (info->causality == CAUSALITY_PARAMETER && check_value(info, &value, message))
            return 1;
        if (!keeps_parameters || info->causality != CAUSALITY_PARAMETER || info->tunable)
            continue;
        const Value *current = &instance->values[i];
        if (info->type == TYPE_REAL && value.real != current->real) {
            format_real(shown, sizeof shown, value.real);
            format_real(here, sizeof here, current->real);
            return fail(message, "it was taken with other parameters: %s = %s (here %s)", info->name, shown, here);
        }
        if (info->type == TYPE_STRING && strcmp(value.string, current->string) != 0)
            return fail(message, "it was taken with other parameters: %s = '%.200s' (here '%s')", info->name,
                        value.string, current->string);
        if ((info->type == TYPE_INTEGER || info->type == TYPE_BOOLEAN) && value.integer != current->integer)
            return fail(message, "it was taken with other parameters: %s = %d (here %d)", info->name, value.integer,
                        current->integer);
    }
    return 0;
}

/* The model's data: none (all zero) before initialisation; after it, what model_check_state accepts against
 * the model built from the state's own parameters. */
static int check_model(const Decoded *decoded, Message *message)
{
    const unsigned char *bytes = decoded->model;
    if (!decoded->model_ready) {
        for (size_t i = 0; i < model_state_size; i++)
            if (bytes[i] != 0)
                return fail(message, "its model data is not empty (byte %zu), but the model is built only when "
                            "initialisation mode is left", i);
        return 0;
    }
    void *built = calloc(1, model_state_size);
    if (built == NULL)
        return fail(message, "out of memory");
    const Values values = {decoded->values};
    Message why;
    int problem = model_build(built, &values, &why) ? fail(message, "its parameters build no model: %s", why.text)
                                                    : model_check_state(decoded->model, built, &values,
                                                                        decoded->time, message);
    free(built);
    return problem;
}

/* Move the decoded state into the instance (the strings change owner): it cannot fail. */
static void apply(Instance *instance, Decoded *decoded)
{
    for (int i = 0; i < fmu_info.variable_count; i++) {
        if (fmu_info.variables[i].type == TYPE_STRING) {
            free(instance->values[i].string);
            instance->values[i].string = decoded->values[i].string;
            decoded->values[i].string = NULL;
        } else
            instance->values[i] = decoded->values[i];
    }
    instance->mode = decoded->mode;
    instance->start_time = decoded->start_time;
    instance->time = decoded->time;
    instance->previous_step = decoded->previous_step;
    instance->model_ready = decoded->model_ready;
    memcpy(instance->model, decoded->model, model_state_size);
}

int restore_state(Instance *instance, const unsigned char *bytes, size_t size, Message *message)
{
    Reader payload = {NULL, 0, 0, 0};
    if (bytes == NULL)
        return fail(message, "it is not an FMU state (NULL)");
    if (check_header(bytes, size, &payload, message))
        return 1;
    Decoded decoded = {0};
    decoded.values = calloc((size_t)fmu_info.variable_count, sizeof *decoded.values);
    int problem = decoded.values == NULL ? fail(message, "out of memory")
                  : decode(&payload, &decoded, message) || check_times(&decoded, message)
                        || check_variables(instance, &decoded, message) || check_model(&decoded, message);
    if (!problem)
        apply(instance, &decoded);
    free_decoded(&decoded);
    return problem;
}

/* -- the helpers of model_check_state (model.h) ------------------------------------------------------- */
int check_same(const void *field, const void *built_field, size_t size, const char *name, Message *message)
{
    if (memcmp(field, built_field, size) == 0)
        return 0;
    return fail(message, "its model data %s is not what the state's parameters build", name);
}

int check_finite_field(double value, const char *name, Message *message)
{
    char shown[40];
    if (isfinite(value))
        return 0;
    format_real(shown, sizeof shown, value);
    return fail(message, "its model data %s = %s is not finite", name, shown);
}

int check_finite_fields(const double *values, int count, const char *name, Message *message)
{
    char label[200];
    for (int i = 0; i < count; i++) {
        snprintf(label, sizeof label, "%s[%d]", name, i);
        if (check_finite_field(values[i], label, message))
            return 1;
    }
    return 0;
}

int check_within(double value, double low, double high, const char *name, Message *message)
{
    char shown[40], low_text[40], high_text[40];
    if (check_finite_field(value, name, message))
        return 1;
    if (low <= value && value <= high)
        return 0;
    format_real(shown, sizeof shown, value);
    format_real(low_text, sizeof low_text, low);
    format_real(high_text, sizeof high_text, high);
    return fail(message, "its model data %s = %s is outside [%s, %s], the range the model keeps it in", name, shown,
                low_text, high_text);
}

int check_output(double value, const Values *values, fmi2ValueReference vr, const char *name, Message *message)
{
    char shown[40], held[40];
    double output = real_value(values, vr);
    if (memcmp(&value, &output, sizeof value) == 0)
        return 0;
    format_real(shown, sizeof shown, value);
    format_real(held, sizeof held, output);
    return fail(message, "its model data %s = %s does not give its output %s = %s", name, shown,
                fmu_info.variables[vr].name, held);
}
