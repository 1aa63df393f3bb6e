/* Start CPython with PyConfig: the runtime's one part outside the stable ABI.
 *
 * The runtime (fmi2_python_runtime.c, fmi2_python_host.c) uses the limited API, so one
 * binary serves every CPython 3.9 or newer.  Starting Python is the exception: only PyConfig lets a start fail
 * with a status instead of ending the host (Py_InitializeEx calls Py_FatalError), and
 * leave the host's locale alone; but PyConfig's layout is that of the headers' version.
 * So the runtime calls this only when the running libpython is the headers' major.minor
 * (the build's Python, or another copy of that version); for any other version it starts
 * Python with Py_InitializeEx after checking that its standard library is there.
 *
 * Build-time string constants (-D, optional): PYTHON_LIBRARY (path of the build's libpython),
 * PYTHON_HOME (its prefix: given to that libpython only, and only where the host set no
 * PYTHONHOME).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_glibc_floor.h"

__attribute__((visibility("hidden"))) int fmi2rt_start_with_config(char *error, size_t size);

/* 1 if Python runs, else 0 with the reason in ``error``. */
int fmi2rt_start_with_config(char *error, size_t size)
{
    PyPreConfig pre;                     /* leave the host's locale and environment alone */
    PyPreConfig_InitPythonConfig(&pre);
    pre.configure_locale = 0;
    PyStatus st = Py_PreInitialize(&pre);
    if (PyStatus_Exception(st)) {
        snprintf(error, size, "Python could not start: %s", st.err_msg ? st.err_msg : "?");
        return 0;
    }
    PyConfig config;
    PyConfig_InitPythonConfig(&config);
    config.install_signal_handlers = 0;  /* the host owns the signals */
#if defined(PYTHON_HOME) && defined(PYTHON_LIBRARY)
    Dl_info info;
    char in_use[PATH_MAX], built[PATH_MAX];
    if (!getenv("PYTHONHOME") && dladdr((void *)&Py_IsInitialized, &info) && info.dli_fname
        && realpath(info.dli_fname, in_use) && realpath(PYTHON_LIBRARY, built) && strcmp(in_use, built) == 0)
        st = PyConfig_SetBytesString(&config, &config.home, PYTHON_HOME);
#endif
    if (!PyStatus_Exception(st)) st = Py_InitializeFromConfig(&config);
    PyConfig_Clear(&config);
    if (PyStatus_Exception(st)) {
        snprintf(error, size, "Python could not start: %s%s%s", st.func ? st.func : "", st.func ? ": " : "",
                 st.err_msg ? st.err_msg : "?");
        return 0;
    }
    return 1;
}
