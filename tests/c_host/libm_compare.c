/* The C library's maths functions over the arguments the standalone FMUs give them, for
 * tests/test_standalone_targets.py: built with gcc (glibc's libm) and with mingw-w64
 * (libmingwex; run under wine), each prints the same cases and the result's bits, so that
 * the two can be compared value by value.
 *
 *   libm_compare N        prints "CASE ARG_BITS RESULT_BITS" (hexadecimal) N times per case
 *
 * The arguments come from a fixed integer generator and exact scaling, the same doubles on
 * both targets.  Compile with -O2 -fno-builtin -ffp-contract=off, as the FMUs are. */
#if defined(_WIN32)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static uint64_t state = 0x9E3779B97F4A7C15ull;

static double uniform(void)      /* [0, 1) in steps of 2^-53 (xorshift64*) */
{
    state ^= state >> 12;
    state ^= state << 25;
    state ^= state >> 27;
    return (double)((state * 0x2545F4914F6CDD1Dull) >> 11) * 0x1p-53;
}

static uint64_t bits(double x)
{
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

static double e1(double x) { return pow(x, 1.0 / 1.4); }          /* gas flow: ratio^(1/kappa) */
static double e2(double x) { return pow(x, (1.4 - 1.0) / 1.4); }  /* ratio^((kappa-1)/kappa) */
static double square(double x) { return pow(x, 2.0); }            /* x ** 2 (error norm, areas) */
static double cube(double x) { return pow(x, 3.0); }              /* w ** 3 (reference model) */
static double step_factor(double x) { return pow(x, -0.2); }      /* err ** -0.2 (step control) */
static double mod2(double x) { return fmod(x, 2.0); }

typedef struct { const char *name; double (*f)(double); double lo, hi; } Case;

/* wn = 2 pi 95 rad/s, alpha = 0.7 wn, w = wn sqrt(1 - 0.7^2), tau <= 1e-3 s; the controller's
 * poles exp(-wc T); choked to linear flow ratios 0.528 .. 0.995 */
static const Case CASES[] = {
    {"exp_spool", exp, -0.42, 0.0}, {"exp_wide", exp, -40.0, 0.0},
    {"sin_spool", sin, 0.0, 0.43}, {"cos_spool", cos, 0.0, 0.43},
    {"sin_turn", sin, 0.0, 6.283185307179586}, {"cos_turn", cos, 0.0, 6.283185307179586},
    {"pow_e1", e1, 0.5282817877171742, 0.995}, {"pow_e2", e2, 0.5282817877171742, 0.995},
    {"pow_square", square, -10.0, 10.0}, {"pow_cube", cube, 1.0, 1000.0},
    {"pow_step", step_factor, 1e-6, 100.0},
    {"sqrt", sqrt, 0.0, 1.0}, {"log", log, 1e-9, 1.0},
    {"cosh", cosh, 0.0, 1.0}, {"sinh", sinh, 0.0, 1.0},
    {"floor", floor, -1e6, 1e6}, {"rint", rint, -1e6, 1e6}, {"fmod2", mod2, 0.0, 1e6},
};

int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 10000;
    for (size_t c = 0; c < sizeof CASES / sizeof CASES[0]; c++)
        for (long i = 0; i < n; i++) {
            double x = CASES[c].lo + (CASES[c].hi - CASES[c].lo) * uniform();
            printf("%s %016llx %016llx\n", CASES[c].name, (unsigned long long)bits(x),
                   (unsigned long long)bits(CASES[c].f(x)));
        }
    printf("done\n");
    return 0;
}
