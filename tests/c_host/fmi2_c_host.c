/* A minimal FMI 2.0 co-simulation host in C, with no Python in it: for the test that the
 * FMUs run in hosts such as Simulink or a Modelica tool (tests/test_c_host.py).
 *
 *   fmi2_c_host LIBRARY GUID RESOURCE_URI STEPS STEP_SIZE OUT_VR [VR=VALUE ...]
 *
 * Sets the Real inputs VR=VALUE before every step, reads the Real OUT_VR after setting
 * them (the value at that instant), prints it with 17 digits, one line per step, then
 * "done"; status failures, the FMU's log, the host's locale after fmi2Instantiate and the
 * version of the CPython the FMU loaded go to stdout too. */
#define _GNU_SOURCE                  /* RTLD_DEFAULT */
#include <dlfcn.h>
#include <locale.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    va_start(ap, message);
    printf("log %d %s: ", (int)status, category);
    vprintf(message, ap);
    printf("\n");
    va_end(ap);
}

#define LOAD(type, var, name)                                                   \
    type *var = (type *)dlsym(lib, name);                                       \
    if (!var) { printf("missing %s\n", name); return 3; }

int main(int argc, char **argv)
{
    if (argc < 7) return 2;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 1; }
    LOAD(fmi2InstantiateTYPE, instantiate, "fmi2Instantiate")
    LOAD(fmi2SetupExperimentTYPE, setup, "fmi2SetupExperiment")
    LOAD(fmi2EnterInitializationModeTYPE, enter, "fmi2EnterInitializationMode")
    LOAD(fmi2ExitInitializationModeTYPE, leave, "fmi2ExitInitializationMode")
    LOAD(fmi2SetRealTYPE, set_real, "fmi2SetReal")
    LOAD(fmi2GetRealTYPE, get_real, "fmi2GetReal")
    LOAD(fmi2DoStepTYPE, do_step, "fmi2DoStep")
    LOAD(fmi2TerminateTYPE, terminate, "fmi2Terminate")
    LOAD(fmi2FreeInstanceTYPE, free_instance, "fmi2FreeInstance")
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
    if (!c) { printf("fmi2Instantiate returned NULL\n"); return 4; }
    printf("locale %s\n", setlocale(LC_CTYPE, NULL));           /* the FMU must leave them alone */
    printf("env LC_CTYPE %s\n", getenv("LC_CTYPE") ? getenv("LC_CTYPE") : "unset");
    const char *(*version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
    if (version) printf("python %.20s\n", version());        /* the CPython the FMU took */
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    fmi2ValueReference out = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    int n = argc - 7;
    fmi2ValueReference *vr = calloc((size_t)n + 1, sizeof *vr);
    double *value = calloc((size_t)n + 1, sizeof *value);
    for (int i = 0; i < n; i++) {
        char *eq;
        vr[i] = (fmi2ValueReference)strtoul(argv[7 + i], &eq, 10);
        value[i] = atof(eq + 1);
    }
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning || enter(c) > fmi2Warning
        || leave(c) > fmi2Warning) { printf("initialization failed\n"); return 5; }
    for (int k = 0; k < steps; k++) {
        double y = 0.0;
        fmi2Status s = n ? set_real(c, vr, (size_t)n, value) : fmi2OK;
        if (s > fmi2Warning) { printf("fmi2SetReal: %d\n", (int)s); return 6; }
        s = get_real(c, &out, 1, &y);
        if (s > fmi2Warning) { printf("fmi2GetReal: %d\n", (int)s); return 6; }
        printf("%.17g\n", y);
        s = do_step(c, k * h, h, fmi2True);
        if (s > fmi2Warning) { printf("fmi2DoStep: %d\n", (int)s); return 6; }
    }
    terminate(c);
    free_instance(c);
    printf("done\n");
    return 0;
}
