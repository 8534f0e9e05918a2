/*
 * FMI 3.0 co-simulation FMUs in the master's loops (auv_cosim/master/fmi3_slave.py): each function here has
 * the FMI 2.0 prototype the loops call (master_loop.c's values_call, ints_call and step_call, the Python loop's
 * ctypes prototypes) and calls the FMI 3.0 function of one instance, whose entry points and handle the
 * component pointer holds (struct fmi3_slave). Values pass unchanged: fmi3Float64 is fmi2Real (double) and
 * fmi3Int32 fmi2Integer (int); fmi3Boolean (bool) is converted to and from the loops' int slots, 64 at a time
 * on the stack. fmi3DoStep: a requested end of the simulation or an early return (the instance was told
 * earlyReturnAllowed = false) fails the step with fmi3Error; eventHandlingNeeded, with event mode unused, is
 * the FMU's own business (FMI 3.0, section 4.2.2).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define FMI3_ERROR 3
#define BOOLEAN_CHUNK 64

typedef int (*set_float64_call)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*get_float64_call)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*set_int32_call)(void *, const uint32_t *, size_t, const int32_t *, size_t);
typedef int (*get_int32_call)(void *, const uint32_t *, size_t, int32_t *, size_t);
typedef int (*set_boolean_call)(void *, const uint32_t *, size_t, const bool *, size_t);
typedef int (*get_boolean_call)(void *, const uint32_t *, size_t, bool *, size_t);
typedef int (*do_step_call)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    void *instance;
    set_float64_call set_float64;
    get_float64_call get_float64;
    do_step_call do_step;
    set_int32_call set_int32;
    get_int32_call get_int32;
    set_boolean_call set_boolean;
    get_boolean_call get_boolean;
} fmi3_slave;

int fmi3_set_real(void *c, const unsigned int *vr, size_t n, const double *values)
{
    const fmi3_slave *s = c;
    return s->set_float64(s->instance, vr, n, values, n);
}

int fmi3_get_real(void *c, const unsigned int *vr, size_t n, double *values)
{
    const fmi3_slave *s = c;
    return s->get_float64(s->instance, vr, n, values, n);
}

int fmi3_do_step(void *c, double t, double h, int no_set_prior_state)
{
    const fmi3_slave *s = c;
    bool event = false, terminate = false, early = false;
    double reached = t;
    int status = s->do_step(s->instance, t, h, no_set_prior_state != 0, &event, &terminate, &early, &reached);
    return status < FMI3_ERROR && (terminate || early) ? FMI3_ERROR : status;
}

int fmi3_set_integer(void *c, const unsigned int *vr, size_t n, const int *values)
{
    const fmi3_slave *s = c;
    return s->set_int32(s->instance, vr, n, (const int32_t *)values, n);
}

int fmi3_get_integer(void *c, const unsigned int *vr, size_t n, int *values)
{
    const fmi3_slave *s = c;
    return s->get_int32(s->instance, vr, n, (int32_t *)values, n);
}

int fmi3_set_boolean(void *c, const unsigned int *vr, size_t n, const int *values)
{
    const fmi3_slave *s = c;
    bool chunk[BOOLEAN_CHUNK];
    int status = 0;
    for (size_t at = 0; at < n && status < FMI3_ERROR; at += BOOLEAN_CHUNK) {
        size_t count = n - at < BOOLEAN_CHUNK ? n - at : BOOLEAN_CHUNK;
        for (size_t i = 0; i < count; i++)
            chunk[i] = values[at + i] != 0;
        int called = s->set_boolean(s->instance, vr + at, count, chunk, count);
        status = called > status ? called : status;
    }
    return status;
}

int fmi3_get_boolean(void *c, const unsigned int *vr, size_t n, int *values)
{
    const fmi3_slave *s = c;
    bool chunk[BOOLEAN_CHUNK];
    int status = 0;
    for (size_t at = 0; at < n && status < FMI3_ERROR; at += BOOLEAN_CHUNK) {
        size_t count = n - at < BOOLEAN_CHUNK ? n - at : BOOLEAN_CHUNK;
        int called = s->get_boolean(s->instance, vr + at, count, chunk, count);
        for (size_t i = 0; i < count; i++)
            values[at + i] = chunk[i] ? 1 : 0;
        status = called > status ? called : status;
    }
    return status;
}
