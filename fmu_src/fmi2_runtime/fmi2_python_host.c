/* The Python host of the FMI runtime: the part of fmi2_python_runtime.so that embeds Python.
 *
 * It starts CPython where no interpreter runs yet (in a constructor; fmi2_python_start.c
 * for the headers' version), loads the runtime's helpers (fmi2_python_helpers.py: finding
 * the slave class, describing its exceptions) from the FMU's resources, calls the slave's
 * ``fmi2_*`` methods, turns what they return or raise into FMI statuses, and hands the
 * messages the slave queued to the host's logger.  The FMI functions themselves are in
 * fmi2_python_runtime.c; what they use from here is declared in fmi2_python_host.h.
 */
#include "fmi2_python_host.h"

#include <dlfcn.h>
#include <limits.h>
#include <locale.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2_glibc_floor.h"

static PyObject *helpers;       /* the module fmi2_python_helpers.py, loaded once per process */

/* ---- the slave --------------------------------------------------------------------- */

/* The slave's methods (the enum in fmi2_python_host.h), interned once by fmi2rt_ensure_python. */
static const char *NAMES[N_NAMES] = {
    "fmi2_get_real", "fmi2_get_integer", "fmi2_get_boolean", "fmi2_get_string", "fmi2_set_real",
    "fmi2_set_integer", "fmi2_set_boolean", "fmi2_set_string", "fmi2_do_step",
    "fmi2_setup_experiment", "fmi2_enter_initialization_mode", "fmi2_exit_initialization_mode",
    "fmi2_terminate", "fmi2_reset", "fmi2_get_state", "fmi2_set_state", "fmi2_serialize",
    "fmi2_deserialize", "log_queue", "fmi2_time", "fmi2_enter_error_state", "fmi2_terminated"};
PyObject *names[N_NAMES];

/* slave.<method>(a, b): a and b may be NULL (fewer arguments); returns a new reference. */
PyObject *call(const Instance *in, int method, PyObject *a, PyObject *b)
{
    return PyObject_CallMethodObjArgs(in->slave, names[method], a, b, NULL);   /* a NULL ends the list */
}

/* The UTF-8 of a str as a new bytes object (its buffer lives as long as it), else NULL. */
PyObject *utf8(PyObject *text)
{
    return (text && PyUnicode_Check(text)) ? PyUnicode_AsUTF8String(text) : NULL;
}

/* ---- logging to the host ------------------------------------------------------------ */

static int category_enabled(const Instance *in, const char *category)
{
    if (!in->logging_on) return 0;
    if (in->n_categories == 0) return 1;
    for (size_t i = 0; i < in->n_categories; i++)
        if (category && strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

/* The logger's message is a printf format: a literal '%' must be written '%%'. */
void emit(const Instance *in, fmi2Status status, const char *category, const char *msg)
{
    if (!in->cb.logger || !msg || !*msg) return;
    if (status == OK && !category_enabled(in, category)) return;
    size_t n = strlen(msg), extra = 0;
    for (size_t i = 0; i < n; i++) extra += msg[i] == '%';
    char *text = malloc(n + extra + 1), *p = text;
    if (!text) return;
    for (size_t i = 0; i < n; i++) {
        *p++ = msg[i];
        if (msg[i] == '%') *p++ = '%';
    }
    *p = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, status, category ? category : "logAll", text);
    free(text);
}

/* Hand the slave's queued messages (pythonfmu LogMsg: status, category, msg) to the host. */
void drain(const Instance *in)
{
    if (!in->slave) return;
    PyObject *queue = PyObject_GetAttr(in->slave, names[M_LOG_QUEUE]);
    if (!queue || !PyList_Check(queue)) {
        Py_XDECREF(queue);
        PyErr_Clear();
        return;
    }
    Py_ssize_t n = PyList_Size(queue);
    PyObject *items = n > 0 ? PyList_GetSlice(queue, 0, n) : NULL;   /* the logger may log again */
    if (items) PyList_SetSlice(queue, 0, n, NULL);
    n = items ? PyList_Size(items) : 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PyList_GetItem(items, i);
        PyObject *st = PyObject_GetAttrString(item, "status");
        PyObject *cat = PyObject_GetAttrString(item, "category");
        PyObject *msg = PyObject_GetAttrString(item, "msg");
        long status = st ? PyLong_AsLong(st) : ERROR;
        PyObject *c = utf8(cat), *m = utf8(msg);
        PyErr_Clear();
        if (status < OK || status > fmi2Fatal) status = ERROR;
        emit(in, (fmi2Status)status, c ? PyBytes_AsString(c) : NULL, m ? PyBytes_AsString(m) : NULL);
        Py_XDECREF(c);
        Py_XDECREF(m);
        Py_XDECREF(st);
        Py_XDECREF(cat);
        Py_XDECREF(msg);
    }
    Py_XDECREF(items);
    Py_DECREF(queue);
    PyErr_Clear();
}

static const char *status_category(fmi2Status status)
{
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logStatusError";
    }
}

/* The pending Python exception, logged; returns the FMI status it stands for.  An fmi2Error
 * the slave did not log itself (an unexpected exception) enters the error state too. */
fmi2Status fail(const Instance *in, const char *call)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    if (value && tb) PyException_SetTraceback(value, tb);
    fmi2Status status = ERROR;
    char text[160];
    drain(in);
    PyObject *describe = helpers ? PyObject_GetAttrString(helpers, "describe") : NULL;
    PyObject *r = (describe && value) ? PyObject_CallFunctionObjArgs(describe, value, NULL) : NULL;
    PyObject *described = NULL;
    if (r && PyTuple_Check(r) && PyTuple_Size(r) == 2) {
        long s = PyLong_AsLong(PyTuple_GetItem(r, 0));
        described = utf8(PyTuple_GetItem(r, 1));
        const char *m = described ? PyBytes_AsString(described) : NULL;
        status = (s >= fmi2Warning && s <= fmi2Fatal) ? (fmi2Status)s : ERROR;
        if (m && *m && status == ERROR && in->slave) {
            refuse(in, call, m);
        } else if (m && *m) {
            size_t len = strlen(call) + strlen(m) + 3;
            char *full = malloc(len);
            if (full) {
                snprintf(full, len, "%s: %s", call, m);
                emit(in, status, status_category(status), full);
                free(full);
            }
        }
    } else if (in->slave) {
        PyErr_Clear();
        refuse(in, call, "a Python error that could not be described");
    } else {
        snprintf(text, sizeof text, "%s: a Python error that could not be described", call);
        emit(in, ERROR, "logStatusError", text);
    }
    Py_XDECREF(described);
    Py_XDECREF(r);
    Py_XDECREF(describe);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    PyErr_Clear();
    return status;
}

/* A slave method returned ``r`` (an int status, or None for ok). */
fmi2Status status_of(const Instance *in, PyObject *r, const char *call)
{
    if (!r) return fail(in, call);
    long s = (r == Py_None) ? OK : PyLong_AsLong(r);
    Py_DECREF(r);
    if (s == -1 && PyErr_Occurred()) return fail(in, call);
    drain(in);
    return (s >= OK && s <= fmi2Fatal) ? (fmi2Status)s : ERROR;
}

/* A call the runtime itself refuses (GIL held): the slave logs ``call: why`` and enters its
 * error state (FMI 2.0: after fmi2Error the instance goes on only after fmi2SetFMUstate of
 * a state saved before, or fmi2Reset), as for the refusals the slave makes itself. */
fmi2Status refuse(const Instance *in, const char *call, const char *why)
{
    size_t len = strlen(call) + strlen(why) + 3;
    char *msg = malloc(len);
    if (!msg) return ERROR;
    snprintf(msg, len, "%s: %s", call, why);
    PyObject *m = PyUnicode_FromString(msg);
    PyObject *r = m ? PyObject_CallMethodObjArgs(in->slave, names[M_ERROR_STATE], m, NULL) : NULL;
    Py_XDECREF(m);
    if (r) {
        Py_DECREF(r);
        drain(in);
    } else {                             /* a slave without the method: log it at least */
        PyErr_Clear();
        emit(in, ERROR, "logStatusError", msg);
    }
    free(msg);
    return ERROR;
}

/* ---- Python in the process ------------------------------------------------------- */

/* The minor version of the running Python 3 (Py_GetVersion: "3.12.1 (main, ..."), or -1. */
int fmi2rt_running_minor(void)
{
    int major = 0, minor = -1;
    return sscanf(Py_GetVersion(), "%d.%d", &major, &minor) == 2 && major == 3 ? minor : -1;
}

/* The running Python's version number alone ("3.8.10" of "3.8.10 (default, ...)"), whole:
 * messages quote it, never cut in its middle. */
const char *fmi2rt_python_version(void)
{
    static char version[32];
    const char *full = Py_GetVersion();
    size_t n = strcspn(full, " ");
    if (n >= sizeof version) n = sizeof version - 1;
    memcpy(version, full, n);
    version[n] = '\0';
    return version;
}

static char start_error[700];    /* why Python could not be started, if it could not */

const char *fmi2rt_start_error(void)
{
    return start_error;
}

int fmi2rt_start_with_config(char *error, size_t size);   /* fmi2_python_start.c */

/* Before Py_InitializeEx, which ends the process where it finds no standard library: is
 * there one where that Python will look (PYTHONHOME, or beside its libpython)? */
static int stdlib_found(int minor)
{
    char path[PATH_MAX], where[PATH_MAX + 64];
    const char *home = getenv("PYTHONHOME");
    Dl_info info;
    if (home && *home) {
        int len = (int)strcspn(home, ":");           /* PREFIX[:EXEC_PREFIX] */
        snprintf(where, sizeof where, "%.*s/lib/python3.%d/os.py", len, home, minor);
        if (access(where, R_OK) == 0) return 1;
        snprintf(start_error, sizeof start_error, "Python 3.%d could not start: PYTHONHOME=%.200s has no "
                 "standard library (no %.300s)", minor, home, where);
        return 0;
    }
    if (dladdr((void *)&Py_IsInitialized, &info) && info.dli_fname && realpath(info.dli_fname, path)) {
        char *slash = strrchr(path, '/');
        if (slash) *slash = '\0';                    /* the libpython's folder, e.g. <prefix>/lib */
        static const char *const BESIDE[] = {"%s/python3.%d/os.py", "%s/../python3.%d/os.py"};  /* Debian */
        for (int i = 0; i < 2; i++) {
            snprintf(where, sizeof where, BESIDE[i], path, minor);
            if (access(where, R_OK) == 0) return 1;
        }
        snprintf(start_error, sizeof start_error, "Python 3.%d could not start: no standard library beside "
                 "%.300s (no python3.%d/os.py in its folder or the one above); set PYTHONHOME to its prefix",
                 minor, info.dli_fname, minor);
        return 0;
    }
    return 1;                                        /* no way to tell: let Python look */
}

/* Where no interpreter runs yet (a C/C++ host: the loader has loaded libpython), start
 * one.  In a constructor: the dynamic linker runs constructors under its own lock, so two
 * FMUs (two copies of this runtime) that a host loads at once cannot both start it.  The
 * headers' version starts with PyConfig (fmi2_python_start.c: a failure is a status, the
 * host's locale is left alone); any other 3.x >= 3.9 with Py_InitializeEx once its standard
 * library is found, the host's LC_CTYPE put back after it (Python's compat start sets it
 * from the environment; it neither coerces the locale nor sets environment variables).  A
 * failure is kept, not fatal: the host gets NULL from fmi2Instantiate and the reason. */
__attribute__((constructor)) static void start_python(void)
{
    if (Py_IsInitialized()) return;      /* a Python host, or another FMU started it */
    int minor = fmi2rt_running_minor();
    if (minor < MIN_MINOR) {
        snprintf(start_error, sizeof start_error, "the libpython loaded is Python %s; this FMU needs "
                 "CPython 3.%d or newer", fmi2rt_python_version(), MIN_MINOR);
        return;
    }
    void *(*main_state)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyInterpreterState_Main");
    if (main_state && main_state()) {    /* a start failed before: CPython cannot start again */
        snprintf(start_error, sizeof start_error, "an earlier start of Python in this process failed "
                 "(see the first FMU's message)");
        return;
    }
    if (minor == PY_MINOR_VERSION && PY_MAJOR_VERSION == 3) {
        if (!fmi2rt_start_with_config(start_error, sizeof start_error)) return;
    } else {
        if (!stdlib_found(minor)) return;
        const char *now = setlocale(LC_CTYPE, NULL);
        char *saved = now ? strdup(now) : NULL;
        Py_InitializeEx(0);              /* 0: the host owns the signals */
        if (saved) setlocale(LC_CTYPE, saved);
        free(saved);
        if (!Py_IsInitialized()) {
            snprintf(start_error, sizeof start_error, "Python %s could not start", fmi2rt_python_version());
            return;
        }
    }
    PyEval_SaveThread();                 /* every call takes the GIL with PyGILState_Ensure */
}

/* The helpers module executed from the FMU's resources at ``resource_location`` (a new
 * reference), or NULL with a Python exception.  The folder is read from the URI as the
 * helpers' own ``resources`` reads it (a file: URI's unquoted path, through urllib); the
 * module gets a private name and is not put into sys.modules. */
static PyObject *load_helpers(const char *resource_location)
{
    PyObject *folder;
    if (strncmp(resource_location, "file:", 5) == 0) {
        PyObject *parse = PyImport_ImportModule("urllib.parse");
        PyObject *parts = parse ? PyObject_CallMethod(parse, "urlparse", "s", resource_location) : NULL;
        PyObject *path = parts ? PyObject_GetAttrString(parts, "path") : NULL;
        folder = path ? PyObject_CallMethod(parse, "unquote", "O", path) : NULL;
        Py_XDECREF(path);
        Py_XDECREF(parts);
        Py_XDECREF(parse);
    } else {
        folder = PyUnicode_DecodeFSDefault(resource_location);
    }
    PyObject *file = folder ? PyUnicode_FromFormat("%U/%s", folder, HELPERS_FILE) : NULL;
    PyObject *util = file ? PyImport_ImportModule("importlib.util") : NULL;
    PyObject *spec = util ? PyObject_CallMethod(util, "spec_from_file_location", "sO", "_fmi2rt_helpers", file)
                          : NULL;
    PyObject *module = spec ? PyObject_CallMethod(util, "module_from_spec", "O", spec) : NULL;
    PyObject *loader = module ? PyObject_GetAttrString(spec, "loader") : NULL;
    PyObject *done = loader ? PyObject_CallMethod(loader, "exec_module", "O", module) : NULL;
    if (!done) Py_CLEAR(module);
    Py_XDECREF(done);
    Py_XDECREF(loader);
    Py_XDECREF(spec);
    Py_XDECREF(util);
    Py_XDECREF(file);
    Py_XDECREF(folder);
    return module;
}

/* 1 once Python runs and the helpers are loaded (from the first FMU instantiated), else 0
 * (fmi2rt_start_error says why Python could not start; a failed load is printed). */
int fmi2rt_ensure_python(const char *resource_location)
{
    if (!Py_IsInitialized()) return 0;   /* start_python failed: start_error says why */
    PyGILState_STATE g = PyGILState_Ensure();
    int ok = helpers != NULL;            /* the GIL serialises this part */
    if (!ok) {
        PyObject *module = load_helpers(resource_location);
        ok = module != NULL;
        for (int i = 0; ok && i < N_NAMES; i++)
            if (!names[i] && !(names[i] = PyUnicode_InternFromString(NAMES[i]))) ok = 0;
        if (ok && !helpers) {            /* loading may have let another thread in */
            helpers = module;
        } else {
            if (!ok) PyErr_Print();
            Py_XDECREF(module);
        }
    }
    PyGILState_Release(g);
    return ok;
}

/* A new instance of the slave class of the FMU at ``resource_location`` (a new reference),
 * or NULL with a Python exception. */
PyObject *fmi2rt_new_slave(const Instance *in, const char *resource_location, int visible)
{
    PyObject *load = PyObject_GetAttrString(helpers, "load");
    PyObject *found = load ? PyObject_CallFunction(load, "s", resource_location) : NULL;
    PyObject *slave = NULL;
    if (found) {
        PyObject *kwargs = Py_BuildValue("{s:s,s:O,s:O}", "instance_name", in->name,
                                         "resources", PyTuple_GetItem(found, 1),
                                         "visible", visible ? Py_True : Py_False);
        PyObject *args = PyTuple_New(0);
        slave = (kwargs && args) ? PyObject_Call(PyTuple_GetItem(found, 0), args, kwargs) : NULL;
        Py_XDECREF(kwargs);
        Py_XDECREF(args);
        Py_DECREF(found);
    }
    Py_XDECREF(load);
    return slave;
}

/* ---- values ------------------------------------------------------------------------ */

/* The value references as a tuple of ints, reused while the host repeats the same array. */
PyObject *vr_tuple(Instance *in, const fmi2ValueReference vr[], size_t n)
{
    for (int i = 0; i < N_CACHE; i++) {
        VrCache *e = &in->cache[i];
        if (e->tuple && e->n == n && memcmp(e->vr, vr, n * sizeof *vr) == 0) return e->tuple;
    }
    PyObject *t = PyTuple_New((Py_ssize_t)n);
    if (!t) return NULL;
    for (size_t i = 0; i < n; i++) {
        PyObject *o = PyLong_FromUnsignedLong(vr[i]);
        if (!o) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SetItem(t, (Py_ssize_t)i, o);   /* steals o */
    }
    VrCache *e = &in->cache[in->next_cache];
    in->next_cache = (in->next_cache + 1) % N_CACHE;
    Py_XDECREF(e->tuple);
    free(e->vr);
    e->vr = malloc(n * sizeof *vr + 1);
    if (!e->vr) {
        e->tuple = NULL;
        Py_DECREF(t);
        return PyErr_NoMemory();
    }
    memcpy(e->vr, vr, n * sizeof *vr);
    e->n = n;
    e->tuple = t;
    return t;
}

/* Call slave.<method>(vrs) and check that it returned a sequence of nvr values. */
PyObject *get_values(Instance *in, int method, const fmi2ValueReference vr[], size_t nvr)
{
    PyObject *vrs = vr_tuple(in, vr, nvr);          /* borrowed from the cache */
    if (!vrs) return NULL;
    PyObject *r = call(in, method, vrs, NULL);
    if (!r) return NULL;
    PyObject *seq = PySequence_Tuple(r);            /* a snapshot the slave cannot change */
    Py_DECREF(r);
    if (seq && (size_t)PyTuple_Size(seq) != nvr) {
        Py_DECREF(seq);
        PyErr_Format(PyExc_ValueError, "%s returned the wrong number of values", NAMES[method]);
        return NULL;
    }
    return seq;
}

fmi2Integer as_integer(PyObject *item)
{
    long v = PyLong_AsLong(item);
    if (!PyErr_Occurred() && (v < INT_MIN || v > INT_MAX))
        PyErr_Format(PyExc_OverflowError, "Integer value %ld does not fit fmi2Integer", v);
    return (fmi2Integer)v;
}
