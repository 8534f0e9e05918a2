/*
 * AuvSensors: the six plane states the controllers read, each measured by its own channel:
 * plant_fmu/auv_sensors/model.py and fmu.py in C, operation for operation.
 *
 * A channel samples its input x every N = sample_period / h base steps (N fixed by the first step h):
 *   s_j = Q(x + w_j + b_j), w_j ~ N(0, noise_std^2), b_{j+1} = b_j + bias_walk sqrt(sample_period) n_j,
 *   Q(y) = resolution round(y / resolution) (half to even, nearbyint in the default rounding mode);
 * the output is the held sample delayed by latency base steps, through a ring of latency + 1 values.
 * A term that is zero is not added, so that with no noise, bias, resolution and latency and N = 1 the
 * output is the input bit for bit. w_j before n_j, channel i from random.Random(seed + i) (python_random.c).
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmu_variables.h"
#include "python_random.h"

#define CHANNELS 6
#define MAX_LATENCY_STEPS 250
#define MAX_SAMPLE_STEPS 1000000
#define STEP_TOLERANCE 1e-6
#define TWO_52 4503599627370496.0

typedef struct {
    /* fixed when the model is built */
    double noise_std, bias_0, resolution, sample_period;
    double walk_gain; /* bias_walk sqrt(sample_period): the std of one sample's bias increment */
    int size;         /* latency + 1 */
    int has_bias;     /* bias_0 != 0 or bias_walk != 0 */
    /* evolving */
    double bias;
    double base_step; /* the first step's h; 0 before it */
    int every;        /* N, samples every N steps; 0 before the first step */
    int phase;        /* steps since the last sample, 0..N-1 */
    int head;         /* the ring index of the newest held sample, 0..size-1 */
    int unused;       /* keeps the ring aligned without padding */
    double ring[MAX_LATENCY_STEPS + 1];
    PythonRandom random;
} Channel;

typedef struct {
    Channel channels[CHANNELS];
} AuvSensors;

const size_t model_state_size = sizeof(AuvSensors);

static const char *const NAMES[CHANNELS] = {"v", "r", "psi", "q", "theta", "z"};
/* The value references of each channel's settings: noise_std, bias_0, bias_walk, resolution, latency,
 * sample_period. */
static const fmi2ValueReference SETTINGS[CHANNELS][6] = {
    {VR_v_noise_std, VR_v_bias_0, VR_v_bias_walk, VR_v_resolution, VR_v_latency, VR_v_sample_period},
    {VR_r_noise_std, VR_r_bias_0, VR_r_bias_walk, VR_r_resolution, VR_r_latency, VR_r_sample_period},
    {VR_psi_noise_std, VR_psi_bias_0, VR_psi_bias_walk, VR_psi_resolution, VR_psi_latency, VR_psi_sample_period},
    {VR_q_noise_std, VR_q_bias_0, VR_q_bias_walk, VR_q_resolution, VR_q_latency, VR_q_sample_period},
    {VR_theta_noise_std, VR_theta_bias_0, VR_theta_bias_walk, VR_theta_resolution, VR_theta_latency,
     VR_theta_sample_period},
    {VR_z_noise_std, VR_z_bias_0, VR_z_bias_walk, VR_z_resolution, VR_z_latency, VR_z_sample_period},
};

static const fmi2ValueReference OUTPUTS[CHANNELS] = {VR_v_m, VR_r_m, VR_psi_m, VR_q_m, VR_theta_m, VR_z_m};

static double quantise(double value, double resolution)
{
    if (resolution == 0.0)
        return value;
    double steps = value / resolution;
    /* + 0.0: Python's float(round(-0.3)) is 0.0, nearbyint(-0.3) is -0.0 */
    return resolution * (fabs(steps) < TWO_52 ? nearbyint(steps) + 0.0 : steps);
}

/* N = sample_period / h, a whole number of steps: model.py's samples_per_period. */
static int samples_per_period(const char *name, double sample_period, double h, int *every, Message *message)
{
    char shown[40], shown_h[40];
    double ratio = sample_period / h;
    format_real(shown, sizeof shown, sample_period);
    format_real(shown_h, sizeof shown_h, h);
    if (!(ratio < MAX_SAMPLE_STEPS + 0.5))
        return fail(message, "%s_sample_period = %s s is %.6g steps of %s s: at most %d steps per sample", name,
                    shown, ratio, shown_h, MAX_SAMPLE_STEPS);
    double rounded = nearbyint(ratio);
    if (rounded < 1.0 || fabs(sample_period - rounded * h) > STEP_TOLERANCE * h)
        return fail(message, "%s_sample_period = %s s is not a whole multiple of the step %s s (%.6g steps): the "
                    "sensor samples every N steps (to 1e-6 of a step)", name, shown, shown_h, ratio);
    *every = (int)rounded;
    return 0;
}

int model_build(void *state, const Values *p, Message *message)
{
    AuvSensors *model = state;
    long long seed = integer_value(p, VR_seed);
    for (int i = 0; i < CHANNELS; i++) {
        Channel *c = &model->channels[i];
        const fmi2ValueReference *vr = SETTINGS[i];
        int latency = integer_value(p, vr[4]);
        if (!(0 <= latency && latency <= MAX_LATENCY_STEPS))
            return fail(message, "%s_latency = %d must be in [0, %d] base steps", NAMES[i], latency,
                        MAX_LATENCY_STEPS);
        double bias_walk = real_value(p, vr[2]);
        c->noise_std = real_value(p, vr[0]);
        c->bias_0 = real_value(p, vr[1]);
        c->resolution = real_value(p, vr[3]);
        c->sample_period = real_value(p, vr[5]);
        c->walk_gain = bias_walk * sqrt(c->sample_period);
        c->size = latency + 1;
        c->has_bias = c->bias_0 != 0.0 || bias_walk != 0.0;
        c->bias = c->bias_0;
        python_random_seed(&c->random, (uint32_t)(seed + i));
    }
    return 0;
}

static double sample(Channel *c, double x)
{
    double value = x;
    if (c->noise_std != 0.0)
        value = value + c->noise_std * python_random_gauss(&c->random, 0.0, 1.0);
    if (c->has_bias)
        value = value + c->bias;
    if (c->walk_gain != 0.0)
        c->bias = c->bias + c->walk_gain * python_random_gauss(&c->random, 0.0, 1.0);
    return quantise(value, c->resolution);
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)t0;
    (void)message;
    AuvSensors *model = state;
    for (int i = 0; i < CHANNELS; i++) {
        Channel *c = &model->channels[i];
        double first = sample(c, inputs[i]);
        for (int k = 0; k < c->size; k++)
            c->ring[k] = first;
        outputs[i] = first;
    }
    return 0;
}

/* model.py's Channel.check_step. */
static int check_step(const Channel *c, const char *name, double h, Message *message)
{
    int every;
    if (c->every == 0)
        return samples_per_period(name, c->sample_period, h, &every, message);
    if (fabs(h - c->base_step) > STEP_TOLERANCE * c->base_step) {
        char shown[40], base[40];
        format_real(shown, sizeof shown, h);
        format_real(base, sizeof base, c->base_step);
        return fail(message, "step %s s differs from the base step %s s of the first step: the sensor counts "
                    "%s_latency and %s_sample_period in base steps (to 1e-6 of a step)", shown, base, name, name);
    }
    return 0;
}

static double step_channel(Channel *c, double x, double h)
{
    if (c->every == 0) {
        Message ignored; /* check_step passed */
        c->base_step = h;
        samples_per_period("", c->sample_period, h, &c->every, &ignored);
    }
    double held = c->ring[c->head];
    c->phase++;
    if (c->phase == c->every) {
        c->phase = 0;
        held = sample(c, x);
    }
    c->head = (c->head + 1) % c->size;
    c->ring[c->head] = held;
    return c->ring[(c->head + 1) % c->size];
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)t;
    AuvSensors *model = state;
    for (int i = 0; i < CHANNELS; i++)
        if (check_step(&model->channels[i], NAMES[i], h, message))
            return 1;
    for (int i = 0; i < CHANNELS; i++)
        outputs[i] = step_channel(&model->channels[i], inputs[i], h);
    return 0;
}

/* model.py's Channel._state_problem, and what the C data holds beyond it: the ring's unused slots empty, every
 * used one finite, the output the ring's oldest value. */
static int check_channel(const Channel *c, const Channel *b, int i, const Values *values, Message *message)
{
    char name[64], shown[40], other[40];
    const char *label = NAMES[i];
    if (memcmp(c, b, offsetof(Channel, bias)) != 0)
        return fail(message, "its model data channels[%d] (%s: its settings) is not what the state's parameters "
                    "build", i, label);
    snprintf(name, sizeof name, "%s.bias", label);
    if (check_finite_field(c->bias, name, message))
        return 1;
    if (c->walk_gain == 0.0 && c->bias != c->bias_0) {
        format_real(shown, sizeof shown, c->bias);
        format_real(other, sizeof other, c->bias_0);
        return fail(message, "its model data %s = %s is not bias_0 = %s, but the bias does not walk", name, shown,
                    other);
    }
    if (!(0 <= c->head && c->head < c->size))
        return fail(message, "its model data %s.head = %d is outside [0, %d]", label, c->head, c->size - 1);
    if (c->unused != 0)
        return fail(message, "its model data %s.unused = %d is not 0", label, c->unused);
    if (c->base_step == 0.0) {
        if (c->every != 0 || c->phase != 0)
            return fail(message, "its model data %s.every and phase must be 0 before the first step", label);
    } else {
        int every = 0;
        Message why;
        if (!(c->base_step > 0.0 && isfinite(c->base_step))
            || samples_per_period(label, c->sample_period, c->base_step, &every, &why)) {
            format_real(shown, sizeof shown, c->base_step);
            return fail(message, "its model data %s.base_step = %s s is no base step of its sample period", label,
                        shown);
        }
        if (c->every != every)
            return fail(message, "its model data %s.every = %d is not the steps per sample of its base step (%d)",
                        label, c->every, every);
        if (!(0 <= c->phase && c->phase < c->every))
            return fail(message, "its model data %s.phase = %d is outside [0, %d]", label, c->phase, c->every - 1);
    }
    snprintf(name, sizeof name, "%s.ring", label);
    if (check_finite_fields(c->ring, c->size, name, message))
        return 1;
    for (int k = c->size; k <= MAX_LATENCY_STEPS; k++)
        if (memcmp(&c->ring[k], &b->ring[k], sizeof c->ring[k]) != 0)
            return fail(message, "its model data %s[%d] is beyond the latency but not empty", name, k);
    snprintf(name, sizeof name, "%s.ring[%d]", label, (c->head + 1) % c->size);
    if (check_output(c->ring[(c->head + 1) % c->size], values, OUTPUTS[i], name, message))
        return 1;
    snprintf(name, sizeof name, "%s.random", label);
    return python_random_check(&c->random, name, message);
}

int model_check_state(const void *state, const void *built, const Values *values, double time, Message *message)
{
    (void)time;
    const AuvSensors *model = state, *reference = built;
    for (int i = 0; i < CHANNELS; i++)
        if (check_channel(&model->channels[i], &reference->channels[i], i, values, message))
            return 1;
    return 0;
}
