/* The runtime's cost per FMI call from a C host with no Python in it: the cheapest calls
 * (fmi2GetReal and fmi2SetReal of one value) and a controller step with its exchange.
 *
 *   fmi2_c_bench LIBRARY GUID RESOURCE_URI VR N
 *
 * Prints the mean wall time per call in microseconds: "getReal", "setReal", then
 * "step" (setReal of VR, doStep of 1 ms, getReal of VR), each over N calls. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc < 6) return 2;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) return 1;
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)dlsym(lib, "fmi2SetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("bench", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
    if (!c || setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || enter(c) || leave(c)) return 3;
    fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    long n = atol(argv[5]);
    double v = 0.0, t0 = now();
    for (long k = 0; k < n; k++) get_real(c, &vr, 1, &v);
    double t1 = now();
    for (long k = 0; k < n; k++) set_real(c, &vr, 1, &v);
    double t2 = now();
    for (long k = 0; k < n; k++) {
        set_real(c, &vr, 1, &v);
        if (do_step(c, k * 1e-3, 1e-3, fmi2True) > fmi2Warning) return 4;
        get_real(c, &vr, 1, &v);
    }
    double t3 = now();
    printf("getReal %.3f\nsetReal %.3f\nstep %.3f\n", 1e6 * (t1 - t0) / n, 1e6 * (t2 - t1) / n, 1e6 * (t3 - t2) / n);
    return 0;
}
