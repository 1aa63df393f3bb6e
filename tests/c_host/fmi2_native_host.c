/* A plain C host of a standalone FMU's binary, for Linux (dlopen) and Windows (LoadLibraryA):
 * tests/test_native_fmu.py builds it with gcc for the linux64 .so and with mingw for the
 * win64 .dll (run under wine) and compares what the two print.
 *
 *     fmi2_native_host <binary> <guid> <kind> <steps> <step size>
 *
 * Instantiates the ReferenceTrajectory, sets kind (1 ramp_hold, 2 sine) and a pressure
 * amplitude, steps <steps> times from t = 0 (t = k h), and prints each step's outputs as
 * the bits of the doubles ("step k xd xd_dot xd_ddot pa_demand pb_demand", 16 hex digits
 * each); then a refused value, the error state, fmi2Reset, and an FMU state saved,
 * serialized, read back and restored half-way, after which the second half is stepped again
 * and must give the same bits ("replay equal 1"). */
#if defined(_WIN32)
#define __USE_MINGW_ANSI_STDIO 1
#include <windows.h>
#else
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#endif
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

static void *lib;

static void *sym(const char *name)
{
#if defined(_WIN32)
    void *f = (void *)GetProcAddress((HMODULE)lib, name);
#else
    void *f = dlsym(lib, name);
#endif
    if (!f) {
        printf("missing %s\n", name);
        exit(2);
    }
    return f;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list ap;
    (void)env;
    printf("log %s %d %s: ", name, (int)status, category);
    va_start(ap, message);
    vprintf(message, ap);
    va_end(ap);
    printf("\n");
}

static unsigned long long bits(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return (unsigned long long)u;
}

#define N_OUT 5
static const fmi2ValueReference OUTPUTS[N_OUT] = {12, 13, 14, 15, 16};

int main(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2ResetTYPE *reset;
    fmi2TerminateTYPE *terminate;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *state_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2Component c;
    fmi2FMUstate saved = NULL, back = NULL;
    fmi2Byte *buffer;
    size_t size = 0;
    int steps, kind, k, i, equal = 1;
    double h, y[N_OUT];
    unsigned long long *first;
    const fmi2ValueReference speed = 3, kind_vr = 0, pa_amplitude = 9;
    double zero = 0.0, amplitude = 5e4;
    fmi2Integer kind_value;

    if (argc != 6) {
        printf("usage: %s binary guid kind steps h\n", argv[0]);
        return 2;
    }
#if defined(_WIN32)
    lib = (void *)LoadLibraryA(argv[1]);
#else
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
#endif
    if (!lib) {
        printf("cannot load %s\n", argv[1]);
        return 2;
    }
    kind = atoi(argv[3]);
    steps = atoi(argv[4]);
    h = atof(argv[5]);
    instantiate = (fmi2InstantiateTYPE *)sym("fmi2Instantiate");
    free_instance = (fmi2FreeInstanceTYPE *)sym("fmi2FreeInstance");
    setup = (fmi2SetupExperimentTYPE *)sym("fmi2SetupExperiment");
    enter = (fmi2EnterInitializationModeTYPE *)sym("fmi2EnterInitializationMode");
    exit_init = (fmi2ExitInitializationModeTYPE *)sym("fmi2ExitInitializationMode");
    set_real = (fmi2SetRealTYPE *)sym("fmi2SetReal");
    set_integer = (fmi2SetIntegerTYPE *)sym("fmi2SetInteger");
    get_real = (fmi2GetRealTYPE *)sym("fmi2GetReal");
    do_step = (fmi2DoStepTYPE *)sym("fmi2DoStep");
    reset = (fmi2ResetTYPE *)sym("fmi2Reset");
    terminate = (fmi2TerminateTYPE *)sym("fmi2Terminate");
    get_state = (fmi2GetFMUstateTYPE *)sym("fmi2GetFMUstate");
    set_state = (fmi2SetFMUstateTYPE *)sym("fmi2SetFMUstate");
    free_state = (fmi2FreeFMUstateTYPE *)sym("fmi2FreeFMUstate");
    state_size = (fmi2SerializedFMUstateSizeTYPE *)sym("fmi2SerializedFMUstateSize");
    serialize = (fmi2SerializeFMUstateTYPE *)sym("fmi2SerializeFMUstate");
    deserialize = (fmi2DeSerializeFMUstateTYPE *)sym("fmi2DeSerializeFMUstate");

    c = instantiate("host", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) {
        printf("instantiate failed\n");
        return 1;
    }
    /* a refused value, the error state, and the way out */
    printf("set speed = 0: %d\n", (int)set_real(c, &speed, 1, &zero));
    printf("enter in the error state: %d\n", (int)enter(c));
    printf("reset: %d\n", (int)reset(c));

    kind_value = kind;
    printf("setup %d\n", (int)setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    printf("set kind %d\n", (int)set_integer(c, &kind_vr, 1, &kind_value));
    printf("set pa_amplitude %d\n", (int)set_real(c, &pa_amplitude, 1, &amplitude));
    printf("enter %d\n", (int)enter(c));
    printf("exit %d\n", (int)exit_init(c));
    first = (unsigned long long *)calloc((size_t)(steps + 1) * N_OUT, sizeof *first);
    for (k = 0; k <= steps; k++) {
        if (k > 0 && do_step(c, (k - 1) * h, h, fmi2True) != fmi2OK) {
            printf("step %d failed\n", k);
            return 1;
        }
        if (k == steps / 2 && get_state(c, &saved) != fmi2OK) return 1;
        get_real(c, OUTPUTS, N_OUT, y);
        printf("step %d", k);
        for (i = 0; i < N_OUT; i++) {
            first[k * N_OUT + i] = bits(y[i]);
            printf(" %016llx", bits(y[i]));
        }
        printf("\n");
    }
    /* the state half-way, serialized, read back and restored: the second half again */
    if (state_size(c, saved, &size) != fmi2OK) return 1;
    buffer = (fmi2Byte *)malloc(size);
    if (serialize(c, saved, buffer, size) != fmi2OK || deserialize(c, buffer, size, &back) != fmi2OK
        || set_state(c, back) != fmi2OK)
        return 1;
    for (k = steps / 2 + 1; k <= steps; k++) {
        do_step(c, (k - 1) * h, h, fmi2True);
        get_real(c, OUTPUTS, N_OUT, y);
        for (i = 0; i < N_OUT; i++) equal &= first[k * N_OUT + i] == bits(y[i]);
    }
    printf("state size %lu replay equal %d\n", (unsigned long)size, equal);
    printf("terminate %d\n", (int)terminate(c));
    free_state(c, &saved);
    free_state(c, &back);
    free(buffer);
    free(first);
    free_instance(c);
    return 0;
}
