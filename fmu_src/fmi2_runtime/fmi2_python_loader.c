/* The FMU's linux64 library: finds or starts Python, then hands every FMI call to the runtime.
 *
 * The runtime (fmi2_python_runtime.c over fmi2_python_host.c) calls the Python C API, so
 * it can only be loaded into a process that has Python in it.  A Python host (fmpy, a
 * Python master) has; a C or C++ host (Simulink, a Modelica tool, OMSimulator, a plain C
 * master) has not.
 * This library references no Python symbol, so any host can load it.  At the first
 * fmi2Instantiate it takes the first CPython of:
 *   1. the one already in the process (a Python host, or a preloaded libpython);
 *   2. the libpython named by the environment variable PNEUMATIC_FMU_LIBPYTHON (a path or
 *      a file name the dynamic loader finds), if set: then only that one;
 *   3. the libpython the FMU was built with, by its path;
 *   4. libpython3.N.so.1.0 as the dynamic loader finds it (ld.so.conf, LD_LIBRARY_PATH),
 *      newest first, N from PYTHON_MINOR_NEWEST down to 9 (the runtime uses the stable
 *      ABI of CPython 3.9).
 * It is loaded with its symbols global (RTLD_GLOBAL); the runtime then starts it.  Then it
 * loads the runtime, which sits beside it (PYTHON_RUNTIME_FILE, exporting the same FMI
 * functions, bound to its own definitions with -Bsymbolic), and forwards each call to it.
 *
 * Build-time string constants (-D): PYTHON_LIBRARY (path of libpython), PYTHON_SONAME,
 * PYTHON_RUNTIME_FILE (file name of the runtime).
 */
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_glibc_floor.h"
#include "fmi2Functions.h"


static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded;                      /* 1: runtime loaded; else load_error says why not */
static char load_error[1024];

/* The runtime's functions, one pointer per FMI function. */
#define FMI_FUNCTIONS(X)                                                                      \
    X(SetDebugLogging) X(Instantiate) X(FreeInstance) X(SetupExperiment)                      \
    X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal)     \
    X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean)           \
    X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize)      \
    X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative)                   \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep)            \
    X(GetStatus) X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)
#define POINTER(name) static fmi2##name##TYPE *p_##name;
FMI_FUNCTIONS(POINTER)

#define LIBPYTHON_VARIABLE "PNEUMATIC_FMU_LIBPYTHON"
#define PYTHON_MINOR_OLDEST 9
#ifndef PYTHON_MINOR_NEWEST
#define PYTHON_MINOR_NEWEST 20
#endif

static int open_global(const char *library)
{
    return dlopen(library, RTLD_NOW | RTLD_GLOBAL) != NULL;
}

/* A CPython for the runtime (see the top of this file); the runtime starts it. */
static int ensure_libpython(void)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) return 1;      /* a Python host, or preloaded */
    const char *named = getenv(LIBPYTHON_VARIABLE);
    if (named && *named) {
        if (open_global(named)) return 1;
        snprintf(load_error, sizeof load_error, "%s=%.300s could not be loaded: %.300s", LIBPYTHON_VARIABLE,
                 named, dlerror());
        return 0;
    }
    if (open_global(PYTHON_LIBRARY) || open_global(PYTHON_SONAME)) return 1;
    for (int minor = PYTHON_MINOR_NEWEST; minor >= PYTHON_MINOR_OLDEST; minor--) {
        char soname[32];
        snprintf(soname, sizeof soname, "libpython3.%d.so.1.0", minor);
        if (open_global(soname)) return 1;
    }
    snprintf(load_error, sizeof load_error,
             "this FMU runs its model in CPython 3.%d or newer: the host has no Python loaded, the build's "
             "%.300s cannot be loaded, and the dynamic loader finds no libpython3.N.so.1.0 (N = %d..%d); "
             "install one (e.g. the package libpython3.11), or name its library in %s",
             PYTHON_MINOR_OLDEST, PYTHON_LIBRARY, PYTHON_MINOR_OLDEST, PYTHON_MINOR_NEWEST, LIBPYTHON_VARIABLE);
    return 0;
}

static int load_runtime(void)
{
    pthread_mutex_lock(&load_lock);
    if (loaded == 0) {
        Dl_info self;
        char path[4096];
        void *rt = NULL;
        if (!dladdr((void *)&load_runtime, &self) || !self.dli_fname) {
            snprintf(load_error, sizeof load_error, "the FMU's library cannot find its own folder");
        } else if (ensure_libpython()) {
            const char *slash = strrchr(self.dli_fname, '/');
            int dir = slash ? (int)(slash - self.dli_fname) : 1;
            snprintf(path, sizeof path, "%.*s/%s", dir, slash ? self.dli_fname : ".", PYTHON_RUNTIME_FILE);
            rt = dlopen(path, RTLD_NOW | RTLD_LOCAL);
            if (!rt) snprintf(load_error, sizeof load_error, "the FMU's Python runtime %.600s could not be "
                              "loaded: %.300s", path, dlerror());
        }
        int ok = rt != NULL;
#define RESOLVE(name)                                                                          \
        if (ok && !(p_##name = (fmi2##name##TYPE *)dlsym(rt, "fmi2" #name))) {   \
            snprintf(load_error, sizeof load_error, "the FMU's Python runtime lacks fmi2" #name); \
            ok = 0;                                                                              \
        }
        FMI_FUNCTIONS(RESOLVE)
        if (ok) loaded = 1;            /* a failure is not kept: a later call tries again */
        else if (rt) dlclose(rt);
    }
    pthread_mutex_unlock(&load_lock);
    return loaded == 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!load_runtime()) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError", "fmi2Instantiate: %s", load_error);
        return NULL;
    }
    return p_Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
}

/* Every other call needs an instance, hence a loaded runtime. */
void fmi2FreeInstance(fmi2Component c) { if (loaded == 1) p_FreeInstance(c); }

#define FORWARD(name, params, args)                                                            \
    fmi2Status fmi2##name params { return loaded == 1 ? p_##name args : fmi2Error; }

FORWARD(SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (c, on, n, cat))
FORWARD(SetupExperiment, (fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1),
        (c, td, tol, t0, sd, t1))
FORWARD(EnterInitializationMode, (fmi2Component c), (c))
FORWARD(ExitInitializationMode, (fmi2Component c), (c))
FORWARD(Terminate, (fmi2Component c), (c))
FORWARD(Reset, (fmi2Component c), (c))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v))
FORWARD(GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v))
FORWARD(GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v))
FORWARD(GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v))
FORWARD(SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v))
FORWARD(SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (c, vr, n, v))
FORWARD(SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (c, vr, n, v))
FORWARD(SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (c, vr, n, v))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size), (c, s, size))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size), (c, s, b, size))
FORWARD(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s), (c, b, size, s))
FORWARD(GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu,
        const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]), (c, u, nu, k, nk, dk, du))
FORWARD(SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
        const fmi2Integer order[], const fmi2Real v[]), (c, vr, n, order, v))
FORWARD(GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
        const fmi2Integer order[], fmi2Real v[]), (c, vr, n, order, v))
FORWARD(DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior), (c, t, h, no_prior))
FORWARD(CancelStep, (fmi2Component c), (c))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v), (c, s, v))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v), (c, s, v))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v), (c, s, v))
