/*
 * The stepping loop of auv_cosim.master in C: per step and component, gather the
 * inputs from the result array (factor * value + offset), fmi2SetReal, fmi2DoStep
 * and fmi2GetReal straight into the result row. The master compiles this file
 * once (cached by content hash) and calls it through ctypes.PyDLL; the FMU
 * functions are the ones its FMU2Slave instances loaded. Arithmetic is plain
 * IEEE double (compiled with -ffp-contract=off), the same operations as the
 * Python loop and the monolithic reference: t_n = t0 + (n - 1) h.
 *
 * Integer and Boolean connections (only components that have them pay for them):
 * their values pass unchanged through int slots (fmi2Integer and fmi2Boolean are
 * C ints), two rows of discrete_count slots like the result array's previous and
 * current row: [values at the start of the step | latest values]. Before each
 * step the latest row is copied over the first; a component's inputs are set
 * after its Real inputs (fmi2SetInteger, then fmi2SetBoolean), its outputs read
 * after its Real outputs (fmi2GetInteger, then fmi2GetBoolean) into the latest row.
 *
 * Multi-rate (only components with factor > 1 pay for it): a component whose own
 * communication step is factor base steps sets its inputs and steps (doStep of
 * period = factor h) at the steps n with (n - 1) % factor == 0, and reads its outputs
 * at the last step of the period (n % factor == 0); at every other step its output
 * columns are copied from the previous row and its int slots keep their values (a
 * zero-order hold). A period beginning after last_start (it would end after the
 * stop time) is not begun.
 */
#include <stddef.h>
#include <string.h>

/* The calls of a component's step are inlined into the loop: a call per component and step costs the
 * native systems measurably (benchmarks/bench_native.py). */
#if defined(__GNUC__)
#define IN_LOOP static inline __attribute__((always_inline))
#else
#define IN_LOOP static inline
#endif

typedef int (*values_call)(void *component, const unsigned int *vr, size_t n, double *values);
typedef int (*ints_call)(void *component, const unsigned int *vr, size_t n, int *values);
typedef int (*step_call)(void *component, double t, double h, int no_set_prior_state);

typedef struct {
    ints_call set;            /* fmi2SetInteger or fmi2SetBoolean */
    ints_call get;            /* fmi2GetInteger or fmi2GetBoolean */
    const unsigned int *in_vrs;
    size_t in_count;
    const long *in_index;     /* per input: slot relative to the start of the latest row */
    int *stage;               /* in_count ints */
    const unsigned int *out_vrs;
    size_t out_count;
    long out_index;           /* first slot of the component's outputs in the latest row */
} discrete_ports;

typedef struct {
    void *component;
    values_call set_real;
    values_call get_real;
    step_call do_step;
    const unsigned int *in_vrs;
    size_t in_count;
    const long *in_index;     /* per input: index relative to the start of the current row */
    const double *in_factor;
    const double *in_offset;
    double *stage;            /* in_count doubles */
    const unsigned int *out_vrs;
    size_t out_count;
    long out_index;           /* first column of the component's outputs */
    int discrete;             /* 1 when the component has Integer or Boolean connections */
    discrete_ports integer;
    discrete_ports boolean;
    long factor;              /* base steps per communication step of the component (1: every base step) */
    long last_start;          /* the last base step a period may begin at */
    double period;            /* factor * h [s], its doStep's step size */
} slave;

/* Gather a component's Integer or Boolean inputs from the latest slots and set them; the FMI status. */
IN_LOOP int set_ports(void *component, const discrete_ports *p, const int *latest)
{
    if (!p->in_count)
        return 0;
    for (size_t k = 0; k < p->in_count; k++)
        p->stage[k] = latest[p->in_index[k]];
    return p->set(component, p->in_vrs, p->in_count, p->stage);
}

/* Read a component's connected Integer or Boolean outputs into the latest slots; the FMI status. */
IN_LOOP int get_ports(void *component, const discrete_ports *p, int *latest)
{
    if (!p->out_count)
        return 0;
    return p->get(component, p->out_vrs, p->out_count, latest + p->out_index);
}

/* Set a component's inputs (Real, then Integer and Boolean) from row and the latest slots; 0, else the failing
 * status with *call set (0 set real, 3 set integer, 4 set boolean). */
IN_LOOP int set_inputs(const slave *s, const double *row, const int *latest, long *call)
{
    int status = 0;
    if (s->in_count) {
        for (size_t k = 0; k < s->in_count; k++)
            s->stage[k] = row[s->in_index[k]] * s->in_factor[k] + s->in_offset[k];
        status = s->set_real(s->component, s->in_vrs, s->in_count, s->stage);
        if (status > 1) { *call = 0; return status; }
    }
    if (s->discrete) {
        status = set_ports(s->component, &s->integer, latest);
        if (status > 1) { *call = 3; return status; }
        status = set_ports(s->component, &s->boolean, latest);
        if (status > 1) { *call = 4; return status; }
    }
    return 0;
}

/* Read a component's outputs (Real into row, then Integer and Boolean into the latest slots); 0, else the
 * failing status with *call set (2 get real, 5 get integer, 6 get boolean). */
IN_LOOP int get_outputs(const slave *s, double *row, int *latest, long *call)
{
    int status = 0;
    if (s->out_count) {
        status = s->get_real(s->component, s->out_vrs, s->out_count, row + s->out_index);
        if (status > 1) { *call = 2; return status; }
    }
    if (s->discrete) {
        status = get_ports(s->component, &s->integer, latest);
        if (status > 1) { *call = 5; return status; }
        status = get_ports(s->component, &s->boolean, latest);
        if (status > 1) { *call = 6; return status; }
    }
    return 0;
}

/* One base step n of a component stepped every s->factor base steps (t: the step's start time [s]). */
static int step_slower(const slave *s, long n, double t, double *row, long width, int *latest, long *call)
{
    long phase = (n - 1) % s->factor;
    long begun = n - phase;   /* the base step its period began at */
    int status;
    if (phase == 0 && n <= s->last_start) {
        status = set_inputs(s, row, latest, call);
        if (status > 1) return status;
        status = s->do_step(s->component, t, s->period, 1);
        if (status > 1) { *call = 1; return status; }
    }
    if (phase == s->factor - 1 && begun <= s->last_start)
        return get_outputs(s, row, latest, call);
    if (s->out_count)
        memcpy(row + s->out_index, row - width + s->out_index, s->out_count * sizeof(double));
    return 0;
}

/* Steps n_first..n_last into a buffer whose first row holds step row0 (row0 < n_first);
 * discrete: 2 * discrete_count int slots (one unused slot and 0 without Integer or Boolean connections).
 * 0 when all calls succeeded, else the failing status with failure[0] = step n,
 * failure[1] = component index, failure[2] = call (0 set real, 1 step, 2 get real,
 * 3 set integer, 4 set boolean, 5 get integer, 6 get boolean). */
int run_steps(const slave *slaves, int count, double *data, long width, long row0, long n_first, long n_last,
              double t0, double h, long *failure, int *discrete, long discrete_count)
{
    int *latest = discrete + discrete_count;
    for (long n = n_first; n <= n_last; n++) {
        double t = t0 + (double)(n - 1) * h;
        double *row = data + (n - row0) * width;
        if (discrete_count)
            memcpy(discrete, latest, (size_t)discrete_count * sizeof(int));
        for (int i = 0; i < count; i++) {
            const slave *s = &slaves[i];
            long call = 1;
            int status;
            if (s->factor != 1) {
                status = step_slower(s, n, t, row, width, latest, &call);
            } else {
                status = set_inputs(s, row, latest, &call);
                if (status <= 1) {
                    status = s->do_step(s->component, t, h, 1);
                    if (status <= 1)
                        status = get_outputs(s, row, latest, &call);
                }
            }
            if (status > 1) { failure[0] = n; failure[1] = i; failure[2] = call; return status; }
        }
    }
    return 0;
}
