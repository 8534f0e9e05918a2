/*
 * OceanCurrent: the paper's lumped, matched disturbances, eqs. (49)-(51), one output per plane in input
 * units, and the water velocity Vc, beta_c, wc: plant_fmu/ocean_current/model.py and fmu.py in C.
 *
 * Each output has its own generator, evaluated at the end of each step (at the start time first):
 *   a sinusoid  d = bias + amplitude sin(omega t + phase): eq. (49) sin(0.2 t), eq. (50) 2.5 sin(t + pi/2),
 *               eq. (51) 2 + 5 sin(1.8 t - pi/2), the benchmark's 5 sin(1.2 t), a general 'sine', 'none',
 *               and the water channels' 'constant';
 *   or a first-order Gauss-Markov process sampled at t = n Ts: c_0 = 0,
 *               c_{n+1} = clamp(a c_n + std sqrt(1 - a^2) w_n, +-limit), a = exp(-Ts / time_constant),
 *               w_n ~ N(0, 1) from random.Random(seed) (python_random.c), the output mean + c(t)
 *               interpolated linearly between samples.
 * Seeds: d_y seed, d_z seed + 1, Vc, beta_c, wc seed + 2, + 3, + 4.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmu_variables.h"
#include "python_random.h"
#include "current_profiles.h" /* the paper's profiles of model.py PROFILES (generated) */

#define GENERATORS 5
#define MAX_SAMPLES_PER_CALL 1000000.0 /* a Gauss-Markov value that needs more draws is refused (about 1 s) */

typedef enum { SINUSOID, GAUSS_MARKOV } GeneratorKind;

typedef struct {
    GeneratorKind kind;
    double bias, amplitude, omega, phase; /* SINUSOID */
    double mean, std, limit, sample_time; /* GAUSS_MARKOV */
    uint32_t seed;
    double a, noise_gain;
    long long n;          /* the sample c_n is at t = n Ts */
    double c_n, c_next;   /* the samples around the last value */
    PythonRandom random;
} Generator;

typedef struct {
    Generator generators[GENERATORS];
} OceanCurrent;

const size_t model_state_size = sizeof(OceanCurrent);

static void sinusoid(Generator *g, double bias, double amplitude, double omega, double phase)
{
    g->kind = SINUSOID;
    g->bias = bias;
    g->amplitude = amplitude;
    g->omega = omega;
    g->phase = phase;
}

static double draw(Generator *g, double c)
{
    c = g->a * c + g->noise_gain * python_random_gauss(&g->random, 0.0, 1.0);
    return c > g->limit ? g->limit : c < -g->limit ? -g->limit : c;
}

static void reset(Generator *g)
{
    python_random_seed(&g->random, g->seed);
    g->n = 0;
    g->c_n = 0.0;
    g->c_next = draw(g, 0.0);
}

/* The Gauss-Markov settings of current_profile(...): the same checks, in the same order. */
typedef struct {
    double mean, std, time_constant, limit, sample_time;
    long long seed;
} GaussMarkovSettings;

static int gauss_markov(Generator *g, const GaussMarkovSettings *s, Message *message)
{
    const char *labels[3] = {"gm_time_constant", "gm_sample_time", "gm_limit"};
    const double values[3] = {s->time_constant, s->sample_time, s->limit};
    char shown[40];
    for (int i = 0; i < 3; i++)
        if (!(values[i] > 0.0)) {
            format_real(shown, sizeof shown, values[i]);
            return fail(message, "%s = %s must be positive", labels[i], shown);
        }
    if (!(s->std >= 0.0)) {
        format_real(shown, sizeof shown, s->std);
        return fail(message, "gm_std = %s must not be negative", shown);
    }
    g->kind = GAUSS_MARKOV;
    g->mean = s->mean;
    g->std = s->std;
    g->limit = s->limit;
    g->sample_time = s->sample_time;
    g->seed = (uint32_t)s->seed;
    g->a = exp(-s->sample_time / s->time_constant);
    g->noise_gain = s->std * sqrt(1.0 - g->a * g->a);
    reset(g);
    return 0;
}

/* current_profile(name, ...): a paper profile, 'none', 'sine' or 'gauss_markov' (names checked already). */
static int current_profile(Generator *g, const char *name, const double sine[4], const GaussMarkovSettings *s,
                           Message *message)
{
    for (size_t i = 0; i < sizeof PROFILES / sizeof PROFILES[0]; i++)
        if (strcmp(name, PROFILES[i].name) == 0) {
            sinusoid(g, PROFILES[i].bias, PROFILES[i].amplitude, PROFILES[i].omega, PROFILES[i].phase);
            return 0;
        }
    if (strcmp(name, "none") == 0) {
        sinusoid(g, 0.0, 0.0, 0.0, 0.0);
        return 0;
    }
    if (strcmp(name, "sine") == 0) {
        sinusoid(g, sine[0], sine[1], sine[2], sine[3]);
        return 0;
    }
    if (strcmp(name, "gauss_markov") == 0)
        return gauss_markov(g, s, message);
    return fail(message, "profile '%s' is not a profile of this FMU", name);
}

static int plane_generator(Generator *g, const Values *p, const char *plane, long long seed, Message *message)
{
    int y = strcmp(plane, "y") == 0;
    const double sine[4] = {real_value(p, y ? VR_bias_y : VR_bias_z), real_value(p, y ? VR_amplitude_y : VR_amplitude_z),
                            real_value(p, y ? VR_omega_y : VR_omega_z), real_value(p, y ? VR_phase_y : VR_phase_z)};
    const GaussMarkovSettings s = {real_value(p, VR_gm_mean), real_value(p, VR_gm_std),
                                   real_value(p, VR_gm_time_constant), real_value(p, VR_gm_limit),
                                   real_value(p, VR_gm_sample_time), seed};
    return current_profile(g, string_value(p, y ? VR_profile_y : VR_profile_z), sine, &s, message);
}

/* The value references of one water channel's parameters: profile, mean, amplitude, omega, phase, std,
 * time_constant, limit. */
static const fmi2ValueReference WATER[3][8] = {
    {VR_Vc_profile, VR_Vc_mean, VR_Vc_amplitude, VR_Vc_omega, VR_Vc_phase, VR_Vc_std, VR_Vc_time_constant,
     VR_Vc_limit},
    {VR_beta_c_profile, VR_beta_c_mean, VR_beta_c_amplitude, VR_beta_c_omega, VR_beta_c_phase, VR_beta_c_std,
     VR_beta_c_time_constant, VR_beta_c_limit},
    {VR_wc_profile, VR_wc_mean, VR_wc_amplitude, VR_wc_omega, VR_wc_phase, VR_wc_std, VR_wc_time_constant,
     VR_wc_limit},
};

/* water_profile(name, ...): 'constant' (mean), else current_profile with the channel's settings. */
static int water_generator(Generator *g, const Values *p, const fmi2ValueReference vr[8], long long seed,
                           Message *message)
{
    const char *name = string_value(p, vr[0]);
    double mean = real_value(p, vr[1]);
    if (strcmp(name, "constant") == 0) {
        sinusoid(g, mean, 0.0, 0.0, 0.0);
        return 0;
    }
    const double sine[4] = {mean, real_value(p, vr[2]), real_value(p, vr[3]), real_value(p, vr[4])};
    const GaussMarkovSettings s = {mean, real_value(p, vr[5]), real_value(p, vr[6]), real_value(p, vr[7]),
                                   real_value(p, VR_gm_sample_time), seed};
    return current_profile(g, name, sine, &s, message);
}

int model_build(void *state, const Values *p, Message *message)
{
    OceanCurrent *model = state;
    long long seed = integer_value(p, VR_seed);
    if (plane_generator(&model->generators[0], p, "y", seed, message)
        || plane_generator(&model->generators[1], p, "z", seed + 1, message))
        return 1;
    for (int i = 0; i < 3; i++)
        if (water_generator(&model->generators[2 + i], p, WATER[i], seed + 2 + i, message))
            return 1;
    return 0;
}

static int sinusoid_value(const Generator *g, double t, double *value, Message *message)
{
    double angle = g->omega * t + g->phase;
    if (isinf(angle)) { /* Python's math.sin(inf) raises: omega t overflowed */
        char shown_t[40], shown_omega[40];
        format_real(shown_t, sizeof shown_t, t);
        format_real(shown_omega, sizeof shown_omega, g->omega);
        return fail(message, "sin(omega t + phase) at t = %s with omega = %s: the angle overflows floating point",
                    shown_t, shown_omega);
    }
    *value = g->bias + g->amplitude * sin(angle);
    return 0;
}

static int gauss_markov_value(Generator *g, double t, double *value, Message *message)
{
    double position = t / g->sample_time;
    double ahead = position >= (double)g->n ? position - (double)g->n : position; /* draws needed */
    if (!(ahead <= MAX_SAMPLES_PER_CALL)) {
        char shown_t[40], shown_ts[40];
        format_real(shown_t, sizeof shown_t, t);
        format_real(shown_ts, sizeof shown_ts, g->sample_time);
        return fail(message, "t = %s needs %.3g Gauss-Markov samples of %s s in one call: at most %d (take shorter "
                    "steps or a longer sample time)", shown_t, ahead, shown_ts, (int)MAX_SAMPLES_PER_CALL);
    }
    double n = floor(position);
    if (n < (double)g->n)
        reset(g);
    while ((double)g->n < n) {
        g->n++;
        g->c_n = g->c_next;
        g->c_next = draw(g, g->c_n);
    }
    double fraction = position - n;
    *value = g->mean + g->c_n + fraction * (g->c_next - g->c_n);
    return 0;
}

static int values_at(OceanCurrent *model, double t, double *outputs, Message *message)
{
    for (int i = 0; i < GENERATORS; i++) {
        Generator *g = &model->generators[i];
        if (g->kind == SINUSOID ? sinusoid_value(g, t, &outputs[i], message)
                                : gauss_markov_value(g, t, &outputs[i], message))
            return 1;
    }
    return 0;
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)inputs;
    return values_at(state, t0, outputs, message);
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)inputs;
    double end = t + h;
    return values_at(state, end, outputs, message);
}

/* A Gauss-Markov generator's samples: c_n the sample at n = floor(t / Ts) of the state's time (0 before the
 * first), both within the limit, its random generator readable. */
static int gauss_markov_check(const Generator *g, const char *label, double time, Message *message)
{
    char name[200], shown[40];
    double position = floor(time / g->sample_time);
    if (!(position < 4611686018427387904.0)) { /* 2^62: n is a long long */
        format_real(shown, sizeof shown, time);
        return fail(message, "its time %s is more Gauss-Markov samples after 0 than %s counts", shown, label);
    }
    long long expected = position > 0.0 ? (long long)position : 0;
    if (g->n != expected)
        return fail(message, "its model data %s.n = %lld is not the sample of its time (%lld)", label, g->n, expected);
    snprintf(name, sizeof name, "%s.c_n", label);
    if (check_within(g->c_n, -g->limit, g->limit, name, message))
        return 1;
    snprintf(name, sizeof name, "%s.c_next", label);
    if (check_within(g->c_next, -g->limit, g->limit, name, message))
        return 1;
    snprintf(name, sizeof name, "%s.random", label);
    return python_random_check(&g->random, name, message);
}

int model_check_state(const void *state, const void *built, const Values *values, double time, Message *message)
{
    (void)values;
    const OceanCurrent *model = state, *reference = built;
    char label[64];
    for (int i = 0; i < GENERATORS; i++) {
        const Generator *g = &model->generators[i], *b = &reference->generators[i];
        snprintf(label, sizeof label, "generators[%d]", i);
        if (memcmp(g, b, offsetof(Generator, n)) != 0)
            return fail(message, "its model data %s (its kind and settings) is not what the state's parameters "
                        "build", label);
        if (g->kind == SINUSOID ? memcmp(g, b, sizeof *g) != 0 : gauss_markov_check(g, label, time, message))
            return g->kind == SINUSOID ? fail(message, "its model data %s holds samples, but it is a sinusoid", label)
                                       : 1;
    }
    return 0;
}
