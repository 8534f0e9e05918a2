/*
 * CPython's random.Random in C (see python_random.h): Modules/_randommodule.c (MT19937 of Matsumoto and
 * Nishimura, seeded by init_by_array, genrand_res53) and Lib/random.py's gauss (Python 3.11).
 */
#include <math.h>
#include <stdio.h>

#include "python_random.h"

#define MT_M 397
#define MATRIX_A 0x9908b0dfU
#define UPPER_MASK 0x80000000U
#define LOWER_MASK 0x7fffffffU

static const double TWOPI = 6.283185307179586; /* Lib/random.py: TWOPI = 2.0 * pi */

static void init_genrand(PythonRandom *random, uint32_t seed)
{
    uint32_t *mt = random->state;
    mt[0] = seed;
    for (int i = 1; i < MT_N; i++)
        mt[i] = 1812433253U * (mt[i - 1] ^ (mt[i - 1] >> 30)) + (uint32_t)i;
    random->index = MT_N;
}

static void init_by_array(PythonRandom *random, const uint32_t *key, size_t key_length)
{
    uint32_t *mt = random->state;
    init_genrand(random, 19650218U);
    size_t i = 1, j = 0;
    for (size_t k = MT_N > key_length ? MT_N : key_length; k; k--) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1664525U)) + key[j] + (uint32_t)j;
        i++;
        j++;
        if (i >= MT_N) {
            mt[0] = mt[MT_N - 1];
            i = 1;
        }
        if (j >= key_length)
            j = 0;
    }
    for (size_t k = MT_N - 1; k; k--) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1566083941U)) - (uint32_t)i;
        i++;
        if (i >= MT_N) {
            mt[0] = mt[MT_N - 1];
            i = 1;
        }
    }
    mt[0] = 0x80000000U; /* MSB is 1, assuring a non-zero initial array */
}

void python_random_seed(PythonRandom *random, uint32_t seed)
{
    const uint32_t key[1] = {seed}; /* |seed| < 2^32: one 32-bit word (0 too: one word, 0) */
    init_by_array(random, key, 1);
    random->gauss_next = 0.0;
    random->has_gauss_next = 0;
}

static uint32_t genrand_uint32(PythonRandom *random)
{
    static const uint32_t mag01[2] = {0x0U, MATRIX_A};
    uint32_t *mt = random->state, y;
    if (random->index >= MT_N) {
        int k;
        for (k = 0; k < MT_N - MT_M; k++) {
            y = (mt[k] & UPPER_MASK) | (mt[k + 1] & LOWER_MASK);
            mt[k] = mt[k + MT_M] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        for (; k < MT_N - 1; k++) {
            y = (mt[k] & UPPER_MASK) | (mt[k + 1] & LOWER_MASK);
            mt[k] = mt[k + (MT_M - MT_N)] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        y = (mt[MT_N - 1] & UPPER_MASK) | (mt[0] & LOWER_MASK);
        mt[MT_N - 1] = mt[MT_M - 1] ^ (y >> 1) ^ mag01[y & 0x1U];
        random->index = 0;
    }
    y = mt[random->index++];
    y ^= y >> 11;
    y ^= (y << 7) & 0x9d2c5680U;
    y ^= (y << 15) & 0xefc60000U;
    y ^= y >> 18;
    return y;
}

double python_random_random(PythonRandom *random)
{
    uint32_t a = genrand_uint32(random) >> 5, b = genrand_uint32(random) >> 6;
    return ((double)a * 67108864.0 + (double)b) * (1.0 / 9007199254740992.0);
}

double python_random_gauss(PythonRandom *random, double mu, double sigma)
{
    double z = random->gauss_next;
    int cached = random->has_gauss_next;
    random->has_gauss_next = 0;
    if (!cached) {
        double x2pi = python_random_random(random) * TWOPI;
        double g2rad = sqrt(-2.0 * log(1.0 - python_random_random(random)));
        z = cos(x2pi) * g2rad;
        random->gauss_next = sin(x2pi) * g2rad;
        random->has_gauss_next = 1;
    }
    return mu + z * sigma;
}

int python_random_check(const PythonRandom *random, const char *label, Message *message)
{
    char name[200];
    if (!(0 <= random->index && random->index <= MT_N))
        return fail(message, "its model data %s.index = %d is not in [0, %d]", label, random->index, MT_N);
    if (random->has_gauss_next != 0 && random->has_gauss_next != 1)
        return fail(message, "its model data %s.has_gauss_next = %d is not 0 or 1", label, random->has_gauss_next);
    snprintf(name, sizeof name, "%s.gauss_next", label);
    return check_finite_field(random->gauss_next, name, message);
}

