/*
 * CPython's random.Random in C, for the seeded Gauss-Markov current: the Mersenne Twister MT19937 seeded
 * from an integer as CPython's random_seed does it (init_by_array on the 32-bit words of |seed|),
 * random() = (a 67108864 + b) / 9007199254740992 with a = genrand >> 5, b = genrand >> 6, and gauss()
 * with its cached second value, as Lib/random.py (Python 3.11) computes them, so that a generator seeded
 * with the same integer gives the same doubles bit for bit.
 */
#ifndef AUV_COSIM_PYTHON_RANDOM_H
#define AUV_COSIM_PYTHON_RANDOM_H

#include <stdint.h>

#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

#define MT_N 624

typedef struct {
    uint32_t state[MT_N];
    int index;          /* the next word of state to temper; MT_N: regenerate first */
    double gauss_next;  /* gauss()'s cached second value ... */
    int has_gauss_next; /* ... if there is one (Python's gauss_next is not None) */
} PythonRandom;

/* random.Random(seed) for a seed 0 <= seed < 2^32. */
void python_random_seed(PythonRandom *random, uint32_t seed);
/* random.Random.random(): a double in [0, 1) with 53 random bits. */
double python_random_random(PythonRandom *random);
/* random.Random.gauss(mu, sigma). */
double python_random_gauss(PythonRandom *random, double mu, double sigma);
/* model_check_state for a generator (named label): its index within the state words, its cache a flag and a
 * finite value. */
int python_random_check(const PythonRandom *random, const char *label, Message *message);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
