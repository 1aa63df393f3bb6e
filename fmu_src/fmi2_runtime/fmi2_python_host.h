/* The Python host of the FMI runtime: what the FMI functions (fmi2_python_runtime.c) need
 * from the part that embeds Python (fmi2_python_host.c): starting the interpreter, the
 * helpers (fmi2_python_helpers.py, from the FMU's resources), calling the slave's methods,
 * turning its exceptions and return values into FMI statuses, and its log into the host's.
 *
 * Every function here but fmi2rt_ensure_python runs with the GIL held.  All are hidden
 * (the library is compiled with -fvisibility=hidden): only the FMI functions are exported.
 */
#ifndef FMI2_PYTHON_HOST_H
#define FMI2_PYTHON_HOST_H

#define PY_SSIZE_T_CLEAN
#define Py_LIMITED_API 0x03090000    /* the stable ABI: one binary for CPython 3.9 or newer */
#include <Python.h>
#include <stddef.h>

#include "fmi2Functions.h"

#define OK fmi2OK
#define ERROR fmi2Error
#define N_CACHE 8
#define MIN_MINOR 9                  /* the stable ABI's floor (Py_LIMITED_API above) */
#ifndef HELPERS_FILE                 /* the build passes it: fmi2_runtime.HELPERS, in the FMU's resources */
#define HELPERS_FILE "fmi2_python_helpers.py"
#endif

typedef struct {                 /* a value-reference array seen before, as a Python tuple */
    fmi2ValueReference *vr;
    size_t n;
    PyObject *tuple;
} VrCache;

typedef struct {
    PyObject *slave;
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    size_t n_categories;
    char **categories;
    VrCache cache[N_CACHE];
    int next_cache;
    PyObject *strings;           /* keeps the last fmi2GetString results alive */
} Instance;

/* The slave's methods, interned once (names[]): the hot calls then cost no string building. */
enum { M_GET_REAL, M_GET_INTEGER, M_GET_BOOLEAN, M_GET_STRING, M_SET_REAL, M_SET_INTEGER,
       M_SET_BOOLEAN, M_SET_STRING, M_DO_STEP, M_SETUP, M_ENTER, M_EXIT, M_TERMINATE, M_RESET,
       M_GET_STATE, M_SET_STATE, M_SERIALIZE, M_DESERIALIZE, M_LOG_QUEUE, M_TIME, M_ERROR_STATE,
       M_TERMINATED, N_NAMES };
extern PyObject *names[N_NAMES];

/* ---- Python in the process ---- */
int fmi2rt_ensure_python(const char *resource_location);   /* 1 once the helpers are loaded */
const char *fmi2rt_start_error(void);   /* why Python could not be started, "" if it could */
int fmi2rt_running_minor(void);         /* the running Python 3's minor version, or -1 */
const char *fmi2rt_python_version(void);   /* its version number alone, whole ("3.8.10") */
PyObject *fmi2rt_new_slave(const Instance *in, const char *resource_location, int visible);

/* ---- the slave ---- */
PyObject *call(const Instance *in, int method, PyObject *a, PyObject *b);
PyObject *utf8(PyObject *text);
fmi2Status fail(const Instance *in, const char *call);
fmi2Status status_of(const Instance *in, PyObject *r, const char *call);
fmi2Status refuse(const Instance *in, const char *call, const char *why);

/* ---- values ---- */
PyObject *vr_tuple(Instance *in, const fmi2ValueReference vr[], size_t n);
PyObject *get_values(Instance *in, int method, const fmi2ValueReference vr[], size_t nvr);
fmi2Integer as_integer(PyObject *item);

/* ---- logging to the host ---- */
void emit(const Instance *in, fmi2Status status, const char *category, const char *msg);
void drain(const Instance *in);

#endif
