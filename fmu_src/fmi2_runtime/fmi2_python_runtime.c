/* FMI 2.0 co-simulation runtime for an FMU whose model is a Python class: the FMI functions.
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
 * loads the build's libpython first; where no interpreter runs yet, the Python host
 * (fmi2_python_host.c) starts it.  The Python slave is found through
 * resources/slavemodule.txt (written by pythonfmu's packager) by the runtime's helpers
 * (fmi2_python_helpers.py, in resources/ too) and imported under a name private to the
 * folder the FMU was unpacked to; pythonfmu itself comes from the host's Python, or else
 * from the copy pythonfmu bundles in resources/.
 *
 * Every call on an instance takes the GIL (``enter``) and gives it back (``leave``).
 */
#include "fmi2_python_host.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_glibc_floor.h"

/* FMU states belong to the FMU, not to the instance that made them: any instance of the
 * same FMU (the same binary) can restore, serialize or free a state another one saved, also
 * after that one was freed.  All live states are listed in ``states``; a pointer the host
 * passes is used only if it is found there (another FMU's state, or one already freed, is
 * refused without being read).  They are freed by fmi2FreeFMUstate or, at the latest, when
 * the FMU's last instance is freed (then no call can reach them).  The GIL guards the list. */
typedef struct State State;
struct State {
    PyObject *state;             /* what the slave's fmi2_get_state returned */
    PyObject *bytes;             /* its serialization, cached between Size and Serialize */
    State *prev, *next;
};
static State *states;            /* every live state of this FMU, in all its instances */
static size_t n_instances;       /* live instances of this FMU */
static void free_state(State *state);

/* ---- a call on an instance ------------------------------------------------------------ */

/* The instance a call is made on, the GIL taken for the call; NULL, with no GIL taken, for
 * no instance or one whose instantiation failed (the call then answers fmi2Error). */
static Instance *enter(fmi2Component c, PyGILState_STATE *gil)
{
    Instance *in = (Instance *)c;
    if (!in || !in->slave) return NULL;
    *gil = PyGILState_Ensure();
    return in;
}

/* The end of a call that ``enter`` began: the GIL given back, ``status`` answered. */
static fmi2Status leave(PyGILState_STATE gil, fmi2Status status)
{
    PyGILState_Release(gil);
    return status;
}

/* A call that is one slave method without arguments. */
static fmi2Status call0(fmi2Component c, const char *what, int method)
{
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    return leave(gil, status_of(in, call(in, method, NULL, NULL), what));
}

/* ---- FMI functions: common ------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* An instance that failed before it had a slave: its message logged, its memory freed. */
static fmi2Component not_instantiated(Instance *in, const char *msg)
{
    if (msg) emit(in, ERROR, "logStatusError", msg);
    free(in->name);
    free(in);
    return NULL;
}

/* 1 if the slave's GUID is ``fmuGUID`` (with or without braces), else 0 with a message. */
static int guid_matches(const Instance *in, PyObject *slave, fmi2String fmuGUID)
{
    PyObject *guid = PyObject_GetAttrString(slave, "guid");
    PyObject *text = guid ? PyObject_Str(guid) : NULL;
    PyObject *bytes = utf8(text);
    const char *s = bytes ? PyBytes_AsString(bytes) : NULL;
    const char *want = fmuGUID[0] == '{' ? fmuGUID + 1 : fmuGUID;
    size_t len = strlen(want) - (fmuGUID[0] == '{' && strlen(want) && want[strlen(want) - 1] == '}');
    int ok = 1;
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
    return ok;
}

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
    if (fmuType != fmi2CoSimulation)
        return not_instantiated(in, "fmi2Instantiate: this FMU supports co-simulation only");
    if (!fmuResourceLocation || !fmi2rt_ensure_python(fmuResourceLocation)) {
        char msg[700];
        snprintf(msg, sizeof msg, "fmi2Instantiate: %s", !fmuResourceLocation ? "no resource location"
                 : *fmi2rt_start_error() ? fmi2rt_start_error() : "the runtime's Python helpers could not be set up");
        return not_instantiated(in, msg);
    }
    if (fmi2rt_running_minor() < MIN_MINOR) {    /* a Python host older than the stable ABI's floor */
        char msg[200];
        snprintf(msg, sizeof msg, "fmi2Instantiate: this FMU needs CPython 3.%d or newer; the host runs "
                 "Python %s", MIN_MINOR, fmi2rt_python_version());
        return not_instantiated(in, msg);
    }
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *slave = fmi2rt_new_slave(in, fmuResourceLocation, visible);
    int ok = slave != NULL;
    if (!ok) fail(in, "fmi2Instantiate");
    if (ok && fmuGUID) ok = guid_matches(in, slave, fmuGUID);   /* the modelDescription must be this code's */
    if (ok) {
        in->slave = slave;
        n_instances++;
        drain(in);
    } else {
        Py_XDECREF(slave);
    }
    PyGILState_Release(g);
    return ok ? in : not_instantiated(in, NULL);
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
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    PyObject *tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : (Py_INCREF(Py_None), Py_None);
    PyObject *stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : (Py_INCREF(Py_None), Py_None);
    PyObject *start = PyFloat_FromDouble(startTime);
    fmi2Status st = status_of(in, (tol && stop && start)
                                  ? PyObject_CallMethodObjArgs(in->slave, names[M_SETUP], start, stop, tol, NULL)
                                  : NULL, "fmi2SetupExperiment");
    Py_XDECREF(tol);
    Py_XDECREF(stop);
    Py_XDECREF(start);
    return leave(gil, st);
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

/* Store a value the slave returned as ``values[i]`` (a Python exception set if it cannot). */
typedef void (*Store)(PyObject *item, void *values, size_t i);
/* A new reference to ``values[i]`` as a Python object, or NULL with a Python exception. */
typedef PyObject *(*Box)(const void *values, size_t i);

static void store_real(PyObject *item, void *values, size_t i) { ((fmi2Real *)values)[i] = PyFloat_AsDouble(item); }
static void store_integer(PyObject *item, void *values, size_t i) { ((fmi2Integer *)values)[i] = as_integer(item); }
static void store_boolean(PyObject *item, void *values, size_t i)
{
    ((fmi2Boolean *)values)[i] = PyObject_IsTrue(item) == 1;
}

static PyObject *box_real(const void *values, size_t i) { return PyFloat_FromDouble(((const fmi2Real *)values)[i]); }
static PyObject *box_integer(const void *values, size_t i) { return PyLong_FromLong(((const fmi2Integer *)values)[i]); }
static PyObject *box_boolean(const void *values, size_t i) { return PyBool_FromLong(((const fmi2Boolean *)values)[i]); }
static PyObject *box_string(const void *values, size_t i)   /* bytes that are not UTF-8: the slave judges the text */
{
    const char *text = ((const fmi2String *)values)[i];
    return PyUnicode_DecodeUTF8(text ? text : "", (Py_ssize_t)strlen(text ? text : ""), "replace");
}

/* fmi2GetReal, fmi2GetInteger, fmi2GetBoolean: slave.<method>(vrs), each value stored. */
static fmi2Status get_numbers(fmi2Component c, const char *what, int method, const fmi2ValueReference vr[],
                              size_t nvr, void *value, Store store)
{
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st = OK;
    if (nvr) {
        PyObject *seq = get_values(in, method, vr, nvr);
        if (!seq) {
            st = fail(in, what);
        } else {
            for (size_t i = 0; i < nvr && !PyErr_Occurred(); i++)
                store(PyTuple_GetItem(seq, (Py_ssize_t)i), value, i);
            Py_DECREF(seq);
            st = PyErr_Occurred() ? fail(in, what) : (drain(in), OK);
        }
    }
    return leave(gil, st);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_numbers(c, "fmi2GetReal", M_GET_REAL, vr, nvr, value, store_real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_numbers(c, "fmi2GetInteger", M_GET_INTEGER, vr, nvr, value, store_integer);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_numbers(c, "fmi2GetBoolean", M_GET_BOOLEAN, vr, nvr, value, store_boolean);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    const char *what = "fmi2GetString";
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st = OK;
    if (nvr) {
        PyObject *seq = get_values(in, M_GET_STRING, vr, nvr);
        if (!seq) {
            st = fail(in, what);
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
            st = PyErr_Occurred() || !texts ? fail(in, what) : (drain(in), OK);
        }
    }
    return leave(gil, st);
}

/* fmi2SetXXX: slave.<method>(vrs, values), the values boxed one by one. */
static fmi2Status set_values(fmi2Component c, const char *what, int method, const fmi2ValueReference vr[],
                             size_t nvr, const void *value, Box box)
{
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st = OK;
    if (nvr) {
        PyObject *vrs = vr_tuple(in, vr, nvr);
        PyObject *vals = vrs ? PyTuple_New((Py_ssize_t)nvr) : NULL;
        for (size_t i = 0; vals && i < nvr; i++) {
            PyObject *o = box(value, i);
            if (!o) {
                Py_CLEAR(vals);
                break;
            }
            PyTuple_SetItem(vals, (Py_ssize_t)i, o);
        }
        st = status_of(in, vals ? call(in, method, vrs, vals) : NULL, what);
        Py_XDECREF(vals);
    }
    return leave(gil, st);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values(c, "fmi2SetReal", M_SET_REAL, vr, nvr, value, box_real);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return set_values(c, "fmi2SetInteger", M_SET_INTEGER, vr, nvr, value, box_integer);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return set_values(c, "fmi2SetBoolean", M_SET_BOOLEAN, vr, nvr, value, box_boolean);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return set_values(c, "fmi2SetString", M_SET_STRING, vr, nvr, value, box_string);
}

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
static fmi2Status keep_state(Instance *in, const char *what, PyObject *s, fmi2FMUstate *FMUstate)
{
    State *state = *FMUstate ? live_state(*FMUstate) : new_state();
    if (!state) {
        Py_DECREF(s);
        return refuse(in, what, *FMUstate ? "*FMUstate is neither NULL nor a live state of this FMU"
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
    const char *what = "fmi2GetFMUstate";
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st;
    if (!FMUstate) {
        st = refuse(in, what, "no place for the state (NULL)");
    } else {
        PyObject *s = call(in, M_GET_STATE, NULL, NULL);
        st = s ? keep_state(in, what, s, FMUstate) : fail(in, what);
    }
    return leave(gil, st);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    const char *what = "fmi2SetFMUstate";
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    State *state = live_state(FMUstate);
    fmi2Status st;
    if (!state || !state->state) {
        st = refuse(in, what, FMUstate ? NOT_A_STATE : "no FMU state given (NULL)");
    } else {
        st = status_of(in, call(in, M_SET_STATE, state->state, NULL), what);
    }
    return leave(gil, st);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st = OK;
    if (FMUstate && *FMUstate) {
        State *state = live_state(*FMUstate);
        if (state) {
            free_state(state);
            *FMUstate = NULL;
        } else {
            st = refuse(in, "fmi2FreeFMUstate", NOT_A_STATE);
        }
    }
    return leave(gil, st);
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
    const char *what = "fmi2SerializedFMUstateSize";
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st = OK;
    const char *why = "no place for the size (NULL)";
    PyObject *b = size ? serialized(in, FMUstate, &why) : NULL;
    if (!b) {
        st = why ? refuse(in, what, why) : fail(in, what);
    } else {
        *size = (size_t)PyBytes_Size(b);
        drain(in);
    }
    return leave(gil, st);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    const char *what = "fmi2SerializeFMUstate";
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st = OK;
    const char *why = "no buffer given (NULL)";
    PyObject *b = serializedState ? serialized(in, FMUstate, &why) : NULL;
    if (!b) {
        st = why ? refuse(in, what, why) : fail(in, what);
    } else if ((size_t)PyBytes_Size(b) > size) {
        char msg[200];
        snprintf(msg, sizeof msg, "the buffer of %zu bytes is smaller than the state's %zu bytes "
                 "(fmi2SerializedFMUstateSize)", size, (size_t)PyBytes_Size(b));
        st = refuse(in, what, msg);
    } else {
        memcpy(serializedState, PyBytes_AsString(b), (size_t)PyBytes_Size(b));
        drain(in);
    }
    return leave(gil, st);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    const char *what = "fmi2DeSerializeFMUstate";
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    fmi2Status st;
    if (!FMUstate || (!serializedState && size)) {
        st = refuse(in, what, !FMUstate ? "no place for the state (NULL)" : "no serialized state given (NULL)");
    } else {
        PyObject *b = PyBytes_FromStringAndSize(serializedState ? serializedState : "", (Py_ssize_t)size);
        PyObject *s = b ? call(in, M_DESERIALIZE, b, NULL) : NULL;
        Py_XDECREF(b);
        st = s ? keep_state(in, what, s, FMUstate) : fail(in, what);
    }
    return leave(gil, st);
}

/* ---- co-simulation ------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    PyObject *t = PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *h = PyFloat_FromDouble(communicationStepSize);
    fmi2Status st = status_of(in, (t && h) ? call(in, M_DO_STEP, t, h) : NULL, "fmi2DoStep");
    Py_XDECREF(t);
    Py_XDECREF(h);
    return leave(gil, st);
}

/* A function the FMU does not offer (its modelDescription says so): fmi2Error, and like every
 * fmi2Error the instance enters its error state. */
static fmi2Status unsupported(fmi2Component c, const char *what)
{
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    return leave(gil, refuse(in, what, "not supported by this FMU (see its modelDescription)"));
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep (doStep is synchronous)"); }

/* Status queries (FMI 2.0, 4.2.3).  A status this FMU does not provide is answered with
 * fmi2Discard and a message, without the error state (as the Modelica Reference-FMUs do):
 * fmi2DoStepStatus and fmi2PendingStatus exist for an asynchronous doStep that returned
 * fmi2Pending, which this FMU never does; it has no Integer status.  fmi2LastSuccessfulTime
 * is the end of the last step that was taken (after fmi2Discard: the start of the refused
 * step, which was rolled back); fmi2Terminated is true when the FMU cannot go on (its
 * error state, e.g. after a discarded step was requested again unchanged). */
static fmi2Status no_status(fmi2Component c, const char *what, fmi2StatusKind s)
{
    static const char *const KIND[] = {"fmi2DoStepStatus", "fmi2PendingStatus", "fmi2LastSuccessfulTime",
                                       "fmi2Terminated"};
    const char *kind = (s >= 0 && s <= 3) ? KIND[s] : "this status kind";
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    char msg[300];
    snprintf(msg, sizeof msg, "%s: %s is not provided by this FMU (its fmi2DoStep is synchronous and never "
             "returns fmi2Pending)", what, kind);
    emit(in, fmi2Discard, "logStatusDiscard", msg);
    return leave(gil, fmi2Discard);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)value;
    return no_status(c, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    const char *what = "fmi2GetRealStatus";
    if (s != fmi2LastSuccessfulTime) return no_status(c, what, s);
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    if (!value) return leave(gil, refuse(in, what, "no place for the value (NULL)"));
    PyObject *t = PyObject_GetAttr(in->slave, names[M_TIME]);   /* the slave's own clock */
    double v = t ? PyFloat_AsDouble(t) : 0.0;
    Py_XDECREF(t);
    fmi2Status st = OK;
    if (PyErr_Occurred()) st = fail(in, what);
    else *value = v;
    return leave(gil, st);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    const char *what = "fmi2GetBooleanStatus";
    if (s != fmi2Terminated) return no_status(c, what, s);
    PyGILState_STATE gil;
    Instance *in = enter(c, &gil);
    if (!in) return ERROR;
    if (!value) return leave(gil, refuse(in, what, "no place for the value (NULL)"));
    PyObject *t = PyObject_GetAttr(in->slave, names[M_TERMINATED]);
    int v = t ? PyObject_IsTrue(t) : -1;
    Py_XDECREF(t);
    fmi2Status st = OK;
    if (v < 0) st = fail(in, what);
    else *value = v ? fmi2True : fmi2False;
    return leave(gil, st);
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
