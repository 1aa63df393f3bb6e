/* CPython's random.Random in C, bit for bit: the Mersenne Twister MT19937 of
 * Modules/_randommodule.c (seeded from an int as random.seed(int) seeds it), random()
 * with 53-bit resolution, and Random.gauss of Lib/random.py (Box-Muller, the second
 * value kept for the next call).  The generator is a plain struct with no pointers, so
 * it lives in the plant's state and is saved and restored with it (sensors.py draws the
 * sensor noise from it). */
#ifndef PLANT_PYRANDOM_H
#define PLANT_PYRANDOM_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#define PYRANDOM_N 624
#define PYRANDOM_M 397

typedef struct {
    uint32_t mt[PYRANDOM_N];   /* Random.getstate()[1][:624] */
    int32_t index;             /* Random.getstate()[1][624] */
    int32_t has_gauss_next;    /* 0 while Random.gauss_next is None */
    double gauss_next;
} PyRandom;

/* _randommodule.c init_genrand */
static void pyrandom_init_genrand(PyRandom *g, uint32_t s)
{
    int i;
    g->mt[0] = s;
    for (i = 1; i < PYRANDOM_N; i++)
        g->mt[i] = 1812433253U * (g->mt[i - 1] ^ (g->mt[i - 1] >> 30)) + (uint32_t)i;
    g->index = PYRANDOM_N;
}

/* _randommodule.c init_by_array */
static void pyrandom_init_by_array(PyRandom *g, const uint32_t *key, size_t key_length)
{
    size_t i = 1, j = 0, k;
    uint32_t *mt = g->mt;
    pyrandom_init_genrand(g, 19650218U);
    for (k = PYRANDOM_N > key_length ? PYRANDOM_N : key_length; k; k--) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1664525U)) + key[j] + (uint32_t)j;
        i++;
        j++;
        if (i >= PYRANDOM_N) {
            mt[0] = mt[PYRANDOM_N - 1];
            i = 1;
        }
        if (j >= key_length)
            j = 0;
    }
    for (k = PYRANDOM_N - 1; k; k--) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1566083941U)) - (uint32_t)i;
        i++;
        if (i >= PYRANDOM_N) {
            mt[0] = mt[PYRANDOM_N - 1];
            i = 1;
        }
    }
    mt[0] = 0x80000000U;
}

/* random.Random(seed) for an int 0 <= seed < 2**64: random_seed splits abs(seed) into
 * 32-bit words from the least significant one (one word for 0) and clears gauss_next */
static void pyrandom_seed(PyRandom *g, uint64_t seed)
{
    uint32_t key[2];
    size_t n = 1;
    key[0] = (uint32_t)(seed & 0xffffffffU);
    key[1] = (uint32_t)(seed >> 32);
    if (key[1] != 0)
        n = 2;
    pyrandom_init_by_array(g, key, n);
    g->has_gauss_next = 0;
    g->gauss_next = 0.0;
}

/* _randommodule.c genrand_uint32 */
static uint32_t pyrandom_genrand(PyRandom *g)
{
    static const uint32_t mag01[2] = {0x0U, 0x9908b0dfU};
    uint32_t y, *mt = g->mt;
    if (g->index >= PYRANDOM_N) {
        int kk;
        for (kk = 0; kk < PYRANDOM_N - PYRANDOM_M; kk++) {
            y = (mt[kk] & 0x80000000U) | (mt[kk + 1] & 0x7fffffffU);
            mt[kk] = mt[kk + PYRANDOM_M] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        for (; kk < PYRANDOM_N - 1; kk++) {
            y = (mt[kk] & 0x80000000U) | (mt[kk + 1] & 0x7fffffffU);
            mt[kk] = mt[kk + (PYRANDOM_M - PYRANDOM_N)] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        y = (mt[PYRANDOM_N - 1] & 0x80000000U) | (mt[0] & 0x7fffffffU);
        mt[PYRANDOM_N - 1] = mt[PYRANDOM_M - 1] ^ (y >> 1) ^ mag01[y & 0x1U];
        g->index = 0;
    }
    y = mt[g->index++];
    y ^= (y >> 11);
    y ^= (y << 7) & 0x9d2c5680U;
    y ^= (y << 15) & 0xefc60000U;
    y ^= (y >> 18);
    return y;
}

/* Random.random (_random_Random_random_impl): [0, 1) with 53-bit resolution */
static double pyrandom_random(PyRandom *g)
{
    uint32_t a = pyrandom_genrand(g) >> 5, b = pyrandom_genrand(g) >> 6;
    return ((double)a * 67108864.0 + (double)b) * (1.0 / 9007199254740992.0);
}

/* Random.gauss(mu, sigma) of Lib/random.py (3.11); TWOPI is math.tau.  log's argument
 * 1.0 - random() lies in (0, 1], where math.log is libm's log. */
static double pyrandom_gauss(PyRandom *g, double mu, double sigma)
{
    double z = g->gauss_next;
    int had = g->has_gauss_next;
    g->has_gauss_next = 0;
    g->gauss_next = 0.0;
    if (!had) {
        double x2pi = pyrandom_random(g) * 6.283185307179586;
        double g2rad = sqrt(-2.0 * log(1.0 - pyrandom_random(g)));
        z = cos(x2pi) * g2rad;
        g->gauss_next = sin(x2pi) * g2rad;
        g->has_gauss_next = 1;
    }
    return mu + z * sigma;
}

#endif
