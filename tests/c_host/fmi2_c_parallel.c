/* Several FMUs instantiated at once from threads of a C host with no Python in it, as a
 * multi-threaded system simulator may do (tests/test_c_host.py).
 *
 *   fmi2_c_parallel LIBRARY GUID RESOURCE_URI [LIBRARY GUID RESOURCE_URI ...]
 *
 * Each FMU is loaded, instantiated, initialised and stepped 200 times by 1 ms in its own
 * thread; prints "<i> ok" or "<i> failed ..." per FMU, then "done". */
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"

typedef struct { const char *lib, *guid, *res; int index, ok; } Job;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    if (status < fmi2Error) return;
    va_list ap;
    va_start(ap, message);
    printf("log %s: ", name);
    vprintf(message, ap);
    printf("\n");
    va_end(ap);
}

static void *run(void *arg)
{
    Job *j = arg;
    void *lib = dlopen(j->lib, RTLD_NOW | RTLD_LOCAL);
    if (!lib) return NULL;
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    char name[16];
    snprintf(name, sizeof name, "fmu%d", j->index);
    fmi2Component c = instantiate(name, fmi2CoSimulation, j->guid, j->res, &cb, fmi2False, fmi2False);
    if (!c) return NULL;
    int bad = setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning || enter(c) > fmi2Warning
              || leave(c) > fmi2Warning;
    for (int k = 0; k < 200 && !bad; k++) bad = do_step(c, k * 1e-3, 1e-3, fmi2True) > fmi2Warning;
    free_instance(c);
    j->ok = !bad;
    return NULL;
}

int main(int argc, char **argv)
{
    int n = (argc - 1) / 3;
    if (n < 1 || n > 16) return 2;
    Job jobs[16];
    pthread_t threads[16];
    for (int i = 0; i < n; i++) {
        jobs[i] = (Job){argv[1 + 3 * i], argv[2 + 3 * i], argv[3 + 3 * i], i, 0};
        pthread_create(&threads[i], NULL, run, &jobs[i]);
    }
    for (int i = 0; i < n; i++) pthread_join(threads[i], NULL);
    for (int i = 0; i < n; i++) printf("%d %s\n", i, jobs[i].ok ? "ok" : "failed");
    printf("done\n");
    return 0;
}
