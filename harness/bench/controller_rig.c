/* The controller FMU alone at its sample rate from a C host with no Python in it: what a
 * real-time rig's host costs per sample (harness/bench/rig_budget.py builds and runs it).
 *
 *   controller_rig LIBRARY GUID RESOURCE_URI JOB OUT
 *
 * JOB (native byte order): five int32 counts, parameters P, inputs I, Real outputs R,
 * Integer outputs N, samples S; the value references (uint32) of the P parameters, the I
 * inputs, the R and the N outputs; the P parameters' kinds (int32: 0 Real, 1 Integer,
 * 2 Boolean); then doubles: the sample period, the P parameter values, S rows of I input
 * values.  Per sample, as rig_budget.controller_samples does through fmpy: fmi2SetReal of
 * the inputs, fmi2GetReal of the Real outputs, fmi2GetInteger of the Integer outputs,
 * fmi2DoStep of one period, each sample timed with CLOCK_MONOTONIC.  OUT gets S doubles,
 * the seconds of each sample, then S rows of the R Real outputs read.  Exit status: 0, or
 * 2 usage, 3 a file, 4 the library, 5 a call failed (stderr says which). */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    (void)e, (void)n, (void)s, (void)c, (void)m;
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int fail(const char *what, long sample)
{
    fprintf(stderr, "controller_rig: %s failed at sample %ld\n", what, sample);
    return 5;
}

static int read_all(FILE *f, void *dst, size_t size, size_t n)
{
    return fread(dst, size, n, f) == n;
}

int main(int argc, char **argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: controller_rig LIBRARY GUID RESOURCE_URI JOB OUT\n");
        return 2;
    }
    FILE *job = fopen(argv[4], "rb");
    if (!job) return 3;
    int32_t count[5];
    if (!read_all(job, count, sizeof(int32_t), 5)) return 3;
    long np = count[0], ni = count[1], nr = count[2], nn = count[3], ns = count[4];
    unsigned int *vr = malloc(sizeof(unsigned int) * (size_t)(np + ni + nr + nn + 1));
    int32_t *kind = malloc(sizeof(int32_t) * (size_t)(np + 1));
    double *par = malloc(sizeof(double) * (size_t)(np + 1)), period;
    double *in = malloc(sizeof(double) * (size_t)(ni * ns + 1));
    double *spent = malloc(sizeof(double) * (size_t)(ns + 1)), *out = malloc(sizeof(double) * (size_t)(nr * ns + 1));
    int *ints = malloc(sizeof(int) * (size_t)(nn + 1));
    if (!vr || !kind || !par || !in || !spent || !out || !ints) return 3;
    if (!read_all(job, vr, sizeof(unsigned int), (size_t)(np + ni + nr + nn)) || !read_all(job, kind, sizeof(int32_t), (size_t)np)
        || !read_all(job, &period, sizeof(double), 1) || !read_all(job, par, sizeof(double), (size_t)np)
        || !read_all(job, in, sizeof(double), (size_t)(ni * ns)))
        return 3;
    fclose(job);
    const unsigned int *vr_par = vr, *vr_in = vr + np, *vr_real = vr + np + ni, *vr_int = vr + np + ni + nr;

    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "controller_rig: %s\n", dlerror());
        return 4;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
    fmi2GetIntegerTYPE *get_integer = (fmi2GetIntegerTYPE *)dlsym(lib, "fmi2GetInteger");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)dlsym(lib, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)dlsym(lib, "fmi2SetInteger");
    fmi2SetBooleanTYPE *set_boolean = (fmi2SetBooleanTYPE *)dlsym(lib, "fmi2SetBoolean");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)dlsym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    if (!instantiate || !setup || !enter || !leave || !get_real || !get_integer || !set_real || !set_integer
        || !set_boolean || !do_step || !terminate || !free_instance)
        return 4;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("controller", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
    if (!c) return fail("fmi2Instantiate", -1);
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) return fail("fmi2SetupExperiment", -1);
    if (enter(c) > fmi2Warning) return fail("fmi2EnterInitializationMode", -1);
    for (long k = 0; k < np; k++) {
        fmi2Status s;
        if (kind[k] == 0) {
            s = set_real(c, &vr_par[k], 1, &par[k]);
        } else if (kind[k] == 1) {
            fmi2Integer v = (fmi2Integer)par[k];
            s = set_integer(c, &vr_par[k], 1, &v);
        } else {
            fmi2Boolean v = par[k] != 0.0;
            s = set_boolean(c, &vr_par[k], 1, &v);
        }
        if (s > fmi2Warning) return fail("setting a parameter", -1);
    }
    if (leave(c) > fmi2Warning) return fail("fmi2ExitInitializationMode", -1);
    for (long i = 0; i < ns; i++) {
        double c0 = now();
        if (set_real(c, vr_in, (size_t)ni, in + i * ni) > fmi2Warning) return fail("fmi2SetReal", i);
        if (nr && get_real(c, vr_real, (size_t)nr, out + i * nr) > fmi2Warning) return fail("fmi2GetReal", i);
        if (nn && get_integer(c, vr_int, (size_t)nn, ints) > fmi2Warning) return fail("fmi2GetInteger", i);
        if (do_step(c, (double)i * period, period, fmi2True) > fmi2Warning) return fail("fmi2DoStep", i);
        spent[i] = now() - c0;
    }
    terminate(c);
    free_instance(c);
    FILE *f = fopen(argv[5], "wb");
    if (!f || fwrite(spent, sizeof(double), (size_t)ns, f) != (size_t)ns
        || fwrite(out, sizeof(double), (size_t)(nr * ns), f) != (size_t)(nr * ns) || fclose(f))
        return 3;
    return 0;
}
