/* FMI 2.0 co-simulation runtime for an FMU whose model is a Python class.
 *
 * This project's own replacement for the binary pythonfmu 0.7 ships.  It exists
 * because pythonfmu's turns every Python exception into fmi2Fatal and frees the
 * Python instance, so an FMU could never answer a bad call with fmi2Error and stay
 * usable.  Here:
 *   - each FMI call runs one method of the slave (``fmi_adapter.DeclaredSlave``,
 *     methods ``fmi2_*``) that returns its FMI status (0 ok .. 3 error);
 *   - a Python exception becomes fmi2Error (or the ``fmi_status`` the exception
 *     carries) with its message, and a traceback if it is not an expected refusal;
 *     the instance stays alive for fmi2GetXXX, fmi2SetFMUstate, fmi2Reset, fmi2FreeInstance;
 *   - messages the slave queued (``log_queue``) go to the host's logger after each
 *     call; warnings and errors always, ok-status messages only with debug logging on.
 * Like pythonfmu's binary it does not link libpython: the loader beside it
 * (fmi2_python_loader.c, the FMU's <modelIdentifier>.so) finds Python in the process or
 * loads the build's libpython first; where no interpreter runs yet, this runtime starts
 * it.  The Python slave is found through resources/slavemodule.txt (written by
 * pythonfmu's packager) and imported under a name private to the folder the FMU was
 * unpacked to; pythonfmu itself comes from the host's Python, or else from the copy
 * pythonfmu bundles in resources/.
 */
#define PY_SSIZE_T_CLEAN
#define Py_LIMITED_API 0x03090000    /* the stable ABI: one binary for CPython 3.9 or newer */
#include <Python.h>
#include <dlfcn.h>
#include <limits.h>
#include <locale.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2_glibc_floor.h"
#include "fmi2Functions.h"

#define OK fmi2OK
#define ERROR fmi2Error
#define N_CACHE 8

typedef struct {                 /* a value-reference array seen before, as a Python tuple */
    fmi2ValueReference *vr;
    size_t n;
    PyObject *tuple;
} VrCache;

typedef struct State State;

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

/* FMU states belong to the FMU, not to the instance that made them: any instance of the
 * same FMU (the same binary) can restore, serialize or free a state another one saved, also
 * after that one was freed.  All live states are listed in ``states``; a pointer the host
 * passes is used only if it is found there (another FMU's state, or one already freed, is
 * refused without being read).  They are freed by fmi2FreeFMUstate or, at the latest, when
 * the FMU's last instance is freed (then no call can reach them).  The GIL guards the list. */
struct State {
    PyObject *state;             /* what the slave's fmi2_get_state returned */
    PyObject *bytes;             /* its serialization, cached between Size and Serialize */
    State *prev, *next;
};
static State *states;            /* every live state of this FMU, in all its instances */
static size_t n_instances;       /* live instances of this FMU */
static void free_state(State *state);

/* load(): the slave class of the FMU unpacked at a resource URI.  Modules are loaded by the
 * import system (importlib.import_module through a finder for the one name), never put into
 * sys.modules by hand: the import system holds a module's own lock while it executes, so a
 * thread that asks for a module another thread is still executing waits for it to finish
 * (exec_module releases the GIL; modules put in place by hand were seen half-executed).  The
 * bundled pythonfmu's finder sits last on sys.meta_path: an installed pythonfmu wins. */
static const char *HELPERS =
    "import hashlib, importlib, importlib.util, sys, traceback\n"
    "from pathlib import Path\n"
    "from urllib.parse import unquote, urlparse\n"
    "class Finder:\n"
    "    def __init__(self, name, path, package=False):\n"
    "        self.name, self.path, self.package = name, path, package\n"
    "    def find_spec(self, fullname, path=None, target=None):\n"
    "        if fullname != self.name:\n"
    "            return None\n"
    "        where = [str(self.path.parent)] if self.package else None\n"
    "        return importlib.util.spec_from_file_location(fullname, self.path, submodule_search_locations=where)\n"
    "def load(uri):\n"
    "    res = Path(unquote(urlparse(uri).path) if uri.startswith('file:') else uri).resolve()\n"
    "    stem = (res / 'slavemodule.txt').read_text().strip()\n"
    "    if importlib.util.find_spec('pythonfmu') is None:\n"   /* the copy pythonfmu bundles */
    "        sys.meta_path.append(Finder('pythonfmu', res / 'pythonfmu' / '__init__.py', package=True))\n"
    "    name = f'_fmi2rt_{stem}_{hashlib.sha1(str(res).encode()).hexdigest()[:10]}'\n"
    "    finder = Finder(name, res / (stem + '.py'))\n"
    "    sys.meta_path.append(finder)\n"
    "    try:\n"
    "        module = importlib.import_module(name)\n"
    "    finally:\n"
    "        sys.meta_path.remove(finder)\n"
    "    found = [c for c in vars(module).values() if isinstance(c, type)\n"
    "             and c.__module__ == name and hasattr(c, 'fmi2_do_step')]\n"
    "    if len(found) != 1:\n"
    "        raise ImportError(f'{stem}.py must define one slave class with fmi2_do_step, not {len(found)}')\n"
    "    return found[0], str(res)\n"
    "def describe(exc):\n"
    "    status = getattr(exc, 'fmi_status', None)\n"
    "    if status is not None:\n"
    "        return int(status), '' if getattr(exc, 'logged', False) else str(exc)\n"
    "    if isinstance(exc, KeyboardInterrupt):\n"   /* the host's process is being stopped */
    "        return 3, 'interrupted: ' + (str(exc) or type(exc).__name__)\n"
    "    return 3, 'internal error: ' + ''.join(\n"
    "        traceback.format_exception(type(exc), exc, exc.__traceback__)).rstrip()\n";

static PyObject *helpers;       /* dict of the functions above */

/* The slave's methods, interned once: the hot calls then cost no string building. */
enum { M_GET_REAL, M_GET_INTEGER, M_GET_BOOLEAN, M_GET_STRING, M_SET_REAL, M_SET_INTEGER,
       M_SET_BOOLEAN, M_SET_STRING, M_DO_STEP, M_SETUP, M_ENTER, M_EXIT, M_TERMINATE, M_RESET,
       M_GET_STATE, M_SET_STATE, M_SERIALIZE, M_DESERIALIZE, M_LOG_QUEUE, M_TIME, M_ERROR_STATE,
       M_TERMINATED, N_NAMES };
static const char *NAMES[N_NAMES] = {
    "fmi2_get_real", "fmi2_get_integer", "fmi2_get_boolean", "fmi2_get_string", "fmi2_set_real",
    "fmi2_set_integer", "fmi2_set_boolean", "fmi2_set_string", "fmi2_do_step",
    "fmi2_setup_experiment", "fmi2_enter_initialization_mode", "fmi2_exit_initialization_mode",
    "fmi2_terminate", "fmi2_reset", "fmi2_get_state", "fmi2_set_state", "fmi2_serialize",
    "fmi2_deserialize", "log_queue", "fmi2_time", "fmi2_enter_error_state", "fmi2_terminated"};
static PyObject *names[N_NAMES];

/* slave.<method>(a, b): a and b may be NULL (fewer arguments); returns a new reference. */
static PyObject *call(const Instance *in, int method, PyObject *a, PyObject *b)
{
    return PyObject_CallMethodObjArgs(in->slave, names[method], a, b, NULL);   /* a NULL ends the list */
}

/* The UTF-8 of a str as a new bytes object (its buffer lives as long as it), else NULL. */
static PyObject *utf8(PyObject *text)
{
    return (text && PyUnicode_Check(text)) ? PyUnicode_AsUTF8String(text) : NULL;
}

/* ---- logging ------------------------------------------------------------------------ */

static int category_enabled(const Instance *in, const char *category)
{
    if (!in->logging_on) return 0;
    if (in->n_categories == 0) return 1;
    for (size_t i = 0; i < in->n_categories; i++)
        if (category && strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

/* The logger's message is a printf format: a literal '%' must be written '%%'. */
static void emit(const Instance *in, fmi2Status status, const char *category, const char *msg)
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
static void drain(const Instance *in)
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

static fmi2Status refuse(const Instance *in, const char *call, const char *why);

/* The pending Python exception, logged; returns the FMI status it stands for.  An fmi2Error
 * the slave did not log itself (an unexpected exception) enters the error state too. */
static fmi2Status fail(const Instance *in, const char *call)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    if (value && tb) PyException_SetTraceback(value, tb);
    fmi2Status status = ERROR;
    char text[160];
    drain(in);
    PyObject *describe = helpers ? PyDict_GetItemString(helpers, "describe") : NULL;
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
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    PyErr_Clear();
    return status;
}

/* A slave method returned ``r`` (an int status, or None for ok). */
static fmi2Status status_of(const Instance *in, PyObject *r, const char *call)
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
static fmi2Status refuse(const Instance *in, const char *call, const char *why)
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

/* ---- Python ----------------------------------------------------------------------- */

/* The running interpreter is the major.minor version the runtime was compiled for. */
#define MIN_MINOR 9               /* the stable ABI's floor (Py_LIMITED_API above) */

/* The minor version of the running Python 3 (Py_GetVersion: "3.12.1 (main, ..."), or -1. */
static int running_minor(void)
{
    int major = 0, minor = -1;
    return sscanf(Py_GetVersion(), "%d.%d", &major, &minor) == 2 && major == 3 ? minor : -1;
}

/* The running Python's version number alone ("3.8.10" of "3.8.10 (default, ...)"), whole:
 * messages quote it, never cut in its middle. */
static const char *python_version(void)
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
    int minor = running_minor();
    if (minor < MIN_MINOR) {
        snprintf(start_error, sizeof start_error, "the libpython loaded is Python %s; this FMU needs "
                 "CPython 3.%d or newer", python_version(), MIN_MINOR);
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
            snprintf(start_error, sizeof start_error, "Python %s could not start", python_version());
            return;
        }
    }
    PyEval_SaveThread();                 /* every call takes the GIL with PyGILState_Ensure */
}

static int ensure_python(void)
{
    if (!Py_IsInitialized()) return 0;   /* start_python failed: start_error says why */
    PyGILState_STATE g = PyGILState_Ensure();
    int ok = helpers != NULL;            /* the GIL serialises this part */
    if (!ok) {
        PyObject *d = PyDict_New();
        ok = d && PyDict_SetItemString(d, "__builtins__", PyEval_GetBuiltins()) == 0;  /* 3.9 */
        PyObject *code = ok ? Py_CompileString(HELPERS, "<fmi2_python_runtime>", Py_file_input) : NULL;
        PyObject *r = code ? PyEval_EvalCode(code, d, d) : NULL;
        Py_XDECREF(code);
        for (int i = 0; r && i < N_NAMES; i++)
            if (!names[i] && !(names[i] = PyUnicode_InternFromString(NAMES[i]))) Py_CLEAR(r);
        ok = r != NULL;
        if (ok && !helpers) {            /* the imports above may have let another thread in */
            helpers = d;
        } else if (ok) {
            Py_DECREF(d);
        } else {
            PyErr_Print();
            Py_XDECREF(d);
        }
        Py_XDECREF(r);
    }
    PyGILState_Release(g);
    return ok;
}


/* The value references as a tuple of ints, reused while the host repeats the same array. */
static PyObject *vr_tuple(Instance *in, const fmi2ValueReference vr[], size_t n)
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

#define ENTER(call)                                        \
    Instance *in = (Instance *)c;                          \
    const char *call_ = (call);                            \
    if (!in || !in->slave) return ERROR;                   \
    PyGILState_STATE gil_ = PyGILState_Ensure();           \
    fmi2Status st_ = OK;
#define LEAVE()                                            \
    PyGILState_Release(gil_);                              \
    return st_;

static fmi2Status call0(fmi2Component c, const char *what, int method)
{
    ENTER(what)
    st_ = status_of(in, call(in, method, NULL, NULL), call_);
    LEAVE()
}

/* ---- FMI functions: common ------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    if (functions) in->cb = *functions;
    in->name = strdup(instanceName ? instanceName : "");
    if (!in->name) {
        free(in);
        return NULL;
    }
    in->logging_on = loggingOn;
    if (fmuType != fmi2CoSimulation) {
        emit(in, ERROR, "logStatusError", "fmi2Instantiate: this FMU supports co-simulation only");
        free(in->name);
        free(in);
        return NULL;
    }
    if (!fmuResourceLocation || !ensure_python()) {
        char msg[700];
        snprintf(msg, sizeof msg, "fmi2Instantiate: %s", !fmuResourceLocation ? "no resource location"
                 : *start_error ? start_error : "the runtime's Python helpers could not be set up");
        emit(in, ERROR, "logStatusError", msg);
        free(in->name);
        free(in);
        return NULL;
    }
    if (running_minor() < MIN_MINOR) {    /* a Python host older than the stable ABI's floor */
        char msg[200];
        snprintf(msg, sizeof msg, "fmi2Instantiate: this FMU needs CPython 3.%d or newer; the host runs "
                 "Python %s", MIN_MINOR, python_version());
        emit(in, ERROR, "logStatusError", msg);
        free(in->name);
        free(in);
        return NULL;
    }
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *found = PyObject_CallFunction(PyDict_GetItemString(helpers, "load"), "s", fmuResourceLocation);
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
    int ok = slave != NULL;
    if (!ok) fail(in, "fmi2Instantiate");
    if (ok && fmuGUID) {                 /* the modelDescription must be this code's */
        PyObject *guid = PyObject_GetAttrString(slave, "guid");
        PyObject *text = guid ? PyObject_Str(guid) : NULL;
        PyObject *bytes = utf8(text);
        const char *s = bytes ? PyBytes_AsString(bytes) : NULL;
        const char *want = fmuGUID[0] == '{' ? fmuGUID + 1 : fmuGUID;
        size_t len = strlen(want) - (fmuGUID[0] == '{' && strlen(want) && want[strlen(want) - 1] == '}');
        if (!s || !*s || strlen(s) != len || strncmp(s, want, len) != 0) {
            char msg[256];
            snprintf(msg, sizeof msg, "fmi2Instantiate: GUID %.80s does not match this FMU's code (%.80s)",
                     fmuGUID, s ? s : "?");
            emit(in, ERROR, "logStatusError", msg);
            ok = 0;
        }
        Py_XDECREF(bytes);
        Py_XDECREF(text);
        Py_XDECREF(guid);
        PyErr_Clear();
    }
    if (ok) {
        in->slave = slave;
        n_instances++;
        drain(in);
    } else {
        Py_XDECREF(slave);
    }
    PyGILState_Release(g);
    if (!ok) {
        free(in->name);
        free(in);
        return NULL;
    }
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (!in) return;
    if (in->slave) {
        PyGILState_STATE g = PyGILState_Ensure();
        drain(in);
        for (int i = 0; i < N_CACHE; i++) {
            Py_XDECREF(in->cache[i].tuple);
            free(in->cache[i].vr);
        }
        Py_XDECREF(in->strings);
        if (--n_instances == 0)
            while (states) free_state(states);   /* no instance is left to reach them */
        Py_CLEAR(in->slave);
        PyGILState_Release(g);
    }
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    free(in->name);
    free(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *in = (Instance *)c;
    if (!in) return ERROR;
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
    in->logging_on = loggingOn;
    if (nCategories && categories) {
        in->categories = calloc(nCategories, sizeof *in->categories);
        for (size_t i = 0; in->categories && i < nCategories; i++) {
            in->categories[i] = strdup(categories[i] ? categories[i] : "");
            in->n_categories = i + 1;
            if (!in->categories[i]) {
                in->logging_on = 0;      /* not "all categories" by accident */
                return ERROR;
            }
        }
        if (!in->categories) {
            in->logging_on = 0;
            return ERROR;
        }
    }
    return OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment")
    PyObject *tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : (Py_INCREF(Py_None), Py_None);
    PyObject *stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : (Py_INCREF(Py_None), Py_None);
    PyObject *start = PyFloat_FromDouble(startTime);
    st_ = status_of(in, (tol && stop && start) ? PyObject_CallMethodObjArgs(in->slave, names[M_SETUP], start, stop, tol, NULL)
                                               : NULL, call_);
    Py_XDECREF(tol);
    Py_XDECREF(stop);
    Py_XDECREF(start);
    LEAVE()
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return call0(c, "fmi2EnterInitializationMode", M_ENTER);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return call0(c, "fmi2ExitInitializationMode", M_EXIT);
}

fmi2Status fmi2Terminate(fmi2Component c) { return call0(c, "fmi2Terminate", M_TERMINATE); }

fmi2Status fmi2Reset(fmi2Component c) { return call0(c, "fmi2Reset", M_RESET); }

/* ---- getting and setting values ----------------------------------------------------- */

/* Call slave.<method>(vrs) and check that it returned a sequence of nvr values. */
static PyObject *get_values(Instance *in, int method, const fmi2ValueReference vr[], size_t nvr)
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

static fmi2Integer as_integer(PyObject *item)
{
    long v = PyLong_AsLong(item);
    if (!PyErr_Occurred() && (v < INT_MIN || v > INT_MAX))
        PyErr_Format(PyExc_OverflowError, "Integer value %ld does not fit fmi2Integer", v);
    return (fmi2Integer)v;
}

#define GETTER(NAME, CTYPE, METHOD, CONVERT)                                                  \
    fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CTYPE value[]) \
    {                                                                                         \
        ENTER(#NAME)                                                                          \
        if (nvr) {                                                                            \
            PyObject *seq = get_values(in, METHOD, vr, nvr);                                  \
            if (!seq) {                                                                       \
                st_ = fail(in, call_);                                                        \
            } else {                                                                          \
                for (size_t i = 0; i < nvr && !PyErr_Occurred(); i++) {                       \
                    PyObject *item = PyTuple_GetItem(seq, (Py_ssize_t)i);                     \
                    value[i] = CONVERT;                                                       \
                }                                                                             \
                Py_DECREF(seq);                                                               \
                st_ = PyErr_Occurred() ? fail(in, call_) : (drain(in), OK);                   \
            }                                                                                 \
        }                                                                                     \
        LEAVE()                                                                               \
    }

GETTER(fmi2GetReal, fmi2Real, M_GET_REAL, PyFloat_AsDouble(item))
GETTER(fmi2GetInteger, fmi2Integer, M_GET_INTEGER, as_integer(item))
GETTER(fmi2GetBoolean, fmi2Boolean, M_GET_BOOLEAN, PyObject_IsTrue(item) == 1)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER("fmi2GetString")
    if (nvr) {
        PyObject *seq = get_values(in, M_GET_STRING, vr, nvr);
        if (!seq) {
            st_ = fail(in, call_);
        } else {
            PyObject *texts = PyTuple_New((Py_ssize_t)nvr);   /* their UTF-8, kept until the next call */
            for (size_t i = 0; texts && i < nvr && !PyErr_Occurred(); i++) {
                PyObject *b = PyUnicode_AsUTF8String(PyTuple_GetItem(seq, (Py_ssize_t)i));
                value[i] = b ? PyBytes_AsString(b) : NULL;
                if (b) PyTuple_SetItem(texts, (Py_ssize_t)i, b);
            }
            Py_DECREF(seq);
            Py_XDECREF(in->strings);
            in->strings = texts;
            st_ = PyErr_Occurred() || !texts ? fail(in, call_) : (drain(in), OK);
        }
    }
    LEAVE()
}

#define SETTER(NAME, CTYPE, METHOD, BOX)                                                      \
    fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,               \
                    const CTYPE value[])                                                      \
    {                                                                                         \
        ENTER(#NAME)                                                                          \
        if (nvr) {                                                                            \
            PyObject *vrs = vr_tuple(in, vr, nvr);                                            \
            PyObject *vals = vrs ? PyTuple_New((Py_ssize_t)nvr) : NULL;                       \
            for (size_t i = 0; vals && i < nvr; i++) {                                        \
                PyObject *o = BOX;                                                            \
                if (!o) {                                                                     \
                    Py_CLEAR(vals);                                                           \
                    break;                                                                    \
                }                                                                             \
                PyTuple_SetItem(vals, (Py_ssize_t)i, o);                                      \
            }                                                                                 \
            st_ = status_of(in, vals ? call(in, METHOD, vrs, vals) : NULL, call_);            \
            Py_XDECREF(vals);                                                                 \
        }                                                                                     \
        LEAVE()                                                                               \
    }

SETTER(fmi2SetReal, fmi2Real, M_SET_REAL, PyFloat_FromDouble(value[i]))
SETTER(fmi2SetInteger, fmi2Integer, M_SET_INTEGER, PyLong_FromLong(value[i]))
SETTER(fmi2SetBoolean, fmi2Boolean, M_SET_BOOLEAN, PyBool_FromLong(value[i]))
SETTER(fmi2SetString, fmi2String, M_SET_STRING,   /* bytes that are not UTF-8: the slave judges the text */
       PyUnicode_DecodeUTF8(value[i] ? value[i] : "", (Py_ssize_t)strlen(value[i] ? value[i] : ""), "replace"))

/* ---- FMU state ----------------------------------------------------------------------- */

static State *new_state(void)
{
    State *state = calloc(1, sizeof(State));
    if (state) {
        state->next = states;
        if (states) states->prev = state;
        states = state;
    }
    return state;
}

static void free_state(State *state)
{
    if (state->prev) state->prev->next = state->next;
    else states = state->next;
    if (state->next) state->next->prev = state->prev;
    Py_XDECREF(state->state);
    Py_XDECREF(state->bytes);
    free(state);
}

/* The host's fmi2FMUstate if it is a live state of this FMU, else NULL (not dereferenced). */
static State *live_state(fmi2FMUstate FMUstate)
{
    for (State *s = states; s; s = s->next)
        if ((void *)s == FMUstate) return s;
    return NULL;
}

#define NOT_A_STATE "the FMU state given is not a live state of this FMU (another FMU's, or freed)"

/* Put ``s`` (a new reference) into *FMUstate, reusing the host's state if it passed one. */
static fmi2Status keep_state(Instance *in, const char *call, PyObject *s, fmi2FMUstate *FMUstate)
{
    State *state = *FMUstate ? live_state(*FMUstate) : new_state();
    if (!state) {
        Py_DECREF(s);
        return refuse(in, call, *FMUstate ? "*FMUstate is neither NULL nor a live state of this FMU"
                                          : "out of memory for an FMU state");
    }
    Py_XDECREF(state->state);
    state->state = s;
    Py_CLEAR(state->bytes);
    *FMUstate = state;
    drain(in);
    return OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate")
    if (!FMUstate) {
        st_ = refuse(in, call_, "no place for the state (NULL)");
    } else {
        PyObject *s = call(in, M_GET_STATE, NULL, NULL);
        st_ = s ? keep_state(in, call_, s, FMUstate) : fail(in, call_);
    }
    LEAVE()
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ENTER("fmi2SetFMUstate")
    State *state = live_state(FMUstate);
    if (!state || !state->state) {
        st_ = refuse(in, call_, FMUstate ? NOT_A_STATE : "no FMU state given (NULL)");
    } else {
        st_ = status_of(in, call(in, M_SET_STATE, state->state, NULL), call_);
    }
    LEAVE()
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2FreeFMUstate")
    if (FMUstate && *FMUstate) {
        State *state = live_state(*FMUstate);
        if (state) {
            free_state(state);
            *FMUstate = NULL;
        } else {
            st_ = refuse(in, call_, NOT_A_STATE);
        }
    }
    LEAVE()
}

/* The state's serialization (borrowed, cached in the state); NULL with the reason in *why
 * (a refusal), or NULL with a Python exception set. */
static PyObject *serialized(Instance *in, fmi2FMUstate FMUstate, const char **why)
{
    State *state = live_state(FMUstate);
    *why = NULL;
    if (!state || !state->state) {
        *why = FMUstate ? NOT_A_STATE : "no FMU state given (NULL)";
        return NULL;
    }
    if (!state->bytes) {
        PyObject *b = call(in, M_SERIALIZE, state->state, NULL);
        if (b && !PyBytes_Check(b)) {
            Py_DECREF(b);
            PyErr_SetString(PyExc_TypeError, "fmi2_serialize must return bytes");
            return NULL;
        }
        state->bytes = b;
    }
    return state->bytes;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize")
    const char *why = "no place for the size (NULL)";
    PyObject *b = size ? serialized(in, FMUstate, &why) : NULL;
    if (!b) {
        st_ = why ? refuse(in, call_, why) : fail(in, call_);
    } else {
        *size = (size_t)PyBytes_Size(b);
        drain(in);
    }
    LEAVE()
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    ENTER("fmi2SerializeFMUstate")
    const char *why = "no buffer given (NULL)";
    PyObject *b = serializedState ? serialized(in, FMUstate, &why) : NULL;
    if (!b) {
        st_ = why ? refuse(in, call_, why) : fail(in, call_);
    } else if ((size_t)PyBytes_Size(b) > size) {
        char msg[200];
        snprintf(msg, sizeof msg, "the buffer of %zu bytes is smaller than the state's %zu bytes "
                 "(fmi2SerializedFMUstateSize)", size, (size_t)PyBytes_Size(b));
        st_ = refuse(in, call_, msg);
    } else {
        memcpy(serializedState, PyBytes_AsString(b), (size_t)PyBytes_Size(b));
        drain(in);
    }
    LEAVE()
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate")
    if (!FMUstate || (!serializedState && size)) {
        st_ = refuse(in, call_, !FMUstate ? "no place for the state (NULL)" : "no serialized state given (NULL)");
    } else {
        PyObject *b = PyBytes_FromStringAndSize(serializedState ? serializedState : "", (Py_ssize_t)size);
        PyObject *s = b ? call(in, M_DESERIALIZE, b, NULL) : NULL;
        Py_XDECREF(b);
        st_ = s ? keep_state(in, call_, s, FMUstate) : fail(in, call_);
    }
    LEAVE()
}

/* ---- co-simulation ------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep")
    (void)noSetFMUStatePriorToCurrentPoint;
    PyObject *t = PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *h = PyFloat_FromDouble(communicationStepSize);
    st_ = status_of(in, (t && h) ? call(in, M_DO_STEP, t, h) : NULL, call_);
    Py_XDECREF(t);
    Py_XDECREF(h);
    LEAVE()
}

/* A function the FMU does not offer (its modelDescription says so): fmi2Error, and like every
 * fmi2Error the instance enters its error state. */
static fmi2Status unsupported(fmi2Component c, const char *what)
{
    ENTER(what)
    st_ = refuse(in, call_, "not supported by this FMU (see its modelDescription)");
    LEAVE()
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep (doStep is synchronous)"); }

/* Status queries (FMI 2.0, 4.2.3).  A status this FMU does not provide is answered with
 * fmi2Discard and a message, without the error state (as the Modelica Reference-FMUs do):
 * fmi2DoStepStatus and fmi2PendingStatus exist for an asynchronous doStep that returned
 * fmi2Pending, which this FMU never does; it has no Integer status.  fmi2LastSuccessfulTime
 * is the end of the last step that was taken (after fmi2Discard: the start of the refused
 * step, which was rolled back); fmi2Terminated is true when the FMU cannot go on (its
 * error state, e.g. after a discarded step was requested again unchanged). */
static fmi2Status no_status(fmi2Component c, const char *call, fmi2StatusKind s)
{
    static const char *const KIND[] = {"fmi2DoStepStatus", "fmi2PendingStatus", "fmi2LastSuccessfulTime",
                                       "fmi2Terminated"};
    const char *kind = (s >= 0 && s <= 3) ? KIND[s] : "this status kind";
    ENTER(call)
    char msg[300];
    snprintf(msg, sizeof msg, "%s: %s is not provided by this FMU (its fmi2DoStep is synchronous and never "
             "returns fmi2Pending)", call_, kind);
    emit(in, fmi2Discard, "logStatusDiscard", msg);
    st_ = fmi2Discard;
    LEAVE()
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)value;
    return no_status(c, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (s != fmi2LastSuccessfulTime) return no_status(c, "fmi2GetRealStatus", s);
    ENTER("fmi2GetRealStatus")
    if (!value) {
        st_ = refuse(in, call_, "no place for the value (NULL)");
        LEAVE()
    }
    PyObject *t = PyObject_GetAttr(in->slave, names[M_TIME]);   /* the slave's own clock */
    double v = t ? PyFloat_AsDouble(t) : 0.0;
    Py_XDECREF(t);
    if (PyErr_Occurred()) st_ = fail(in, call_);
    else *value = v;
    LEAVE()
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (s != fmi2Terminated) return no_status(c, "fmi2GetBooleanStatus", s);
    ENTER("fmi2GetBooleanStatus")
    if (!value) {
        st_ = refuse(in, call_, "no place for the value (NULL)");
        LEAVE()
    }
    PyObject *t = PyObject_GetAttr(in->slave, names[M_TERMINATED]);
    int v = t ? PyObject_IsTrue(t) : -1;
    Py_XDECREF(t);
    if (v < 0) st_ = fail(in, call_);
    else *value = v ? fmi2True : fmi2False;
    LEAVE()
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)value;
    return no_status(c, "fmi2GetStringStatus", s);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
