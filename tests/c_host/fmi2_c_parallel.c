/* Several FMUs instantiated at once from threads of a C host with no Python in it, as a
 * multi-threaded system simulator may do (tests/test_c_host.py).
 *
 *   fmi2_c_parallel [-s STEPS] LIBRARY GUID RESOURCE_URI [LIBRARY GUID RESOURCE_URI ...]
 *
 * Each FMU is loaded in its own thread; all threads then call fmi2Instantiate at the same
 * moment (a barrier), initialise and step STEPS times (default 200) by 1 ms; prints
 * "<i> ok" or "<i> failed" per FMU, then "done". */
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

typedef struct { const char *lib, *guid, *res; int index, ok; } Job;

static pthread_barrier_t start;       /* every thread instantiates at once */
static int steps = 200;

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
    pthread_barrier_wait(&start);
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
    for (int k = 0; k < steps && !bad; k++) bad = do_step(c, k * 1e-3, 1e-3, fmi2True) > fmi2Warning;
    free_instance(c);
    j->ok = !bad;
    return NULL;
}

int main(int argc, char **argv)
{
    int first = 1;
    if (argc > 2 && strcmp(argv[1], "-s") == 0) {
        steps = atoi(argv[2]);
        first = 3;
    }
    int n = (argc - first) / 3;
    if (n < 1 || n > 16) return 2;
    Job jobs[16];
    pthread_t threads[16];
    pthread_barrier_init(&start, NULL, (unsigned)n);
    for (int i = 0; i < n; i++) {
        jobs[i] = (Job){argv[first + 3 * i], argv[first + 1 + 3 * i], argv[first + 2 + 3 * i], i, 0};
        pthread_create(&threads[i], NULL, run, &jobs[i]);
    }
    for (int i = 0; i < n; i++) pthread_join(threads[i], NULL);
    for (int i = 0; i < n; i++) printf("%d %s\n", i, jobs[i].ok ? "ok" : "failed");
    printf("done\n");
    return 0;
}
