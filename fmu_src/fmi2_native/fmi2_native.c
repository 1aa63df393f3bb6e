/* The FMI 2.0 co-simulation API in C over one model's C (native_model.h): the whole FMU,
 * with no Python inside.
 *
 * It answers every call as the Python FMUs do (fmu_src/pneumatic_impedance/fmi_adapter.py
 * behind fmu_src/fmi2_runtime/fmi2_python_runtime.c; docs/fmi-behaviour.md), with the same
 * message texts:
 *   - the call sequence instantiated -> initialization -> stepping -> terminated, each call
 *     refused with fmi2Error outside its phase;
 *   - every parameter and input range-checked against the declarations before the model
 *     sees it (declarations.Var.check's messages); the inputs the model watches (a failed
 *     sensor) taken with a warning while stepping; fixed parameters refused after
 *     initialization, tunable ones retuned;
 *   - after an fmi2Error the instance is in its error state: the calls that change it are
 *     refused until fmi2SetFMUstate restores a state saved before, or fmi2Reset;
 *   - a step the model cannot take (NM_DISCARD) is rolled back and answered fmi2Discard; the
 *     same step asked again unchanged is refused;
 *   - the model's messages go to the host's log as warnings after each doStep and at
 *     fmi2Terminate;
 *   - FMU states belong to the FMU (any instance of this binary may restore, serialize or
 *     free them; a pointer that is not a live state is refused without being read), and a
 *     serialized state carries a header (model, GUID, sizes, checksum) checked on reading;
 *   - NULL arguments and bad value references are refused with a message, never a crash.
 * Instances are independent: each may run in its own thread; the list of FMU states, the
 * one thing they share, is guarded by a lock (POSIX threads, or Windows SRW locks; none
 * where compiled with -DNM_SINGLE_THREADED, for a target without threads).
 */
#if defined(_WIN32)
#ifndef __USE_MINGW_ANSI_STDIO
#define __USE_MINGW_ANSI_STDIO 1   /* C99 printf (%zu, correctly rounded digits) and strtod */
#endif
#ifndef _WIN32_WINNT
#define _WIN32_WINNT 0x0600         /* SRW locks */
#endif
#define WIN32_LEAN_AND_MEAN
#define NOGDI
#define NOMINMAX
#include <windows.h>
#elif !defined(NM_SINGLE_THREADED)
#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200809L
#endif
#include <pthread.h>
#endif

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "native_model.h"
#include "nm_fmu.h"
#include "py_format.h"                 /* NM_GUID: written by build.py */

#define TIME_TOLERANCE 1e-9         /* fmi_adapter.TIME_TOLERANCE: of the FMU's time, never of the step */
#define ERROR_TEXT 2048

#if defined(_WIN32)
static SRWLOCK registry_lock = SRWLOCK_INIT;
#define LOCK() AcquireSRWLockExclusive(&registry_lock)
#define UNLOCK() ReleaseSRWLockExclusive(&registry_lock)
#elif defined(NM_SINGLE_THREADED)
/* a target without threads (cc -DNM_SINGLE_THREADED): all instances in one thread */
#define LOCK() ((void)0)
#define UNLOCK() ((void)0)
#else
static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
#define LOCK() pthread_mutex_lock(&registry_lock)
#define UNLOCK() pthread_mutex_unlock(&registry_lock)
#endif

enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED };
static const char *const PHASES[] = {"instantiated", "initialization", "stepping", "terminated"};
static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean"};
static const char *const CAUSALITY_NAMES[] = {"parameter", "calculatedParameter", "input", "output"};

/* What an FMU state holds besides the values and the model's state. */
typedef struct {
    double time;                    /* the FMU's time: the start time, then the end of the last step */
    int32_t phase;
    int32_t model_valid;            /* the model was built for the parameters in the values */
    int32_t inputs_fresh;           /* the inputs changed since the outputs were computed */
    int32_t has_error;              /* the error state, for the reason in ``error`` */
    char error[ERROR_TEXT];
} Core;

/* The head of a serialized state (and of every FMU state: a state is kept serialized). */
typedef struct {
    char magic[8];
    uint32_t format, byte_order;
    char model[64];
    char guid[64];
    uint64_t size, state_size;
    uint32_t n_variables, reserved;
    uint64_t checksum;              /* FNV-1a over the bytes after the header */
} Header;

#define MAGIC "NMFMU2S"
#define FORMAT 1u
#define BYTE_ORDER_MARK 0x01020304u

typedef struct {
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    size_t n_categories;
    char **categories;
    Core core;
    int model_stale;                /* parameters changed since the model was built */
    double *values, *spare_values;  /* every variable by value reference; a copy to roll back to */
    unsigned char *model, *spare_model;
    NmMessages *messages, *spare_messages;
    NmMessages message_buffers[2];
    NmContext ctx;
    unsigned long generation;       /* counts the models built or restored */
    int discarded;                  /* the last doStep was discarded: from these */
    double discarded_t, discarded_h;
    unsigned long discarded_generation;
    double *discarded_values;
} Instance;

typedef struct State {              /* a live FMU state of this FMU */
    struct State *prev, *next;
    size_t size;
    unsigned char *bytes;           /* Header, Core, values, model state */
} State;

static State *states;               /* every live state, of all instances; under the lock */
static size_t n_instances;          /* live instances; under the lock */

#define NOT_A_STATE "the FMU state given is not a live state of this FMU (another FMU's, or freed)"

/* ---- text ------------------------------------------------------------------------- */

static char *dup_text(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = (char *)malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

static char *vformat(const char *fmt, va_list ap)
{
    va_list copy;
    int n;
    char *text;
    va_copy(copy, ap);
    n = vsnprintf(NULL, 0, fmt, copy);
    va_end(copy);
    if (n < 0) return NULL;
    text = (char *)malloc((size_t)n + 1);
    if (text) vsnprintf(text, (size_t)n + 1, fmt, ap);
    return text;
}

/* repr of a value of variable ``v`` as Python holds it (float, int or bool) */
static const char *py_value(const NmVariable *v, double x, char out[48])
{
    if (v->type == NM_BOOLEAN) return strcpy(out, x != 0.0 ? "True" : "False");
    if (v->type == NM_INTEGER) {
        snprintf(out, 48, "%.0f", x);
        return out;
    }
    return py_repr(x, out);
}

/* ---- logging ---------------------------------------------------------------------- */

static int category_enabled(const Instance *in, const char *category)
{
    size_t i;
    if (!in->logging_on) return 0;
    if (in->n_categories == 0) return 1;
    for (i = 0; i < in->n_categories; i++)
        if (strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

/* The message to the host's logger: warnings and errors always, ok-status messages only with
 * debug logging on for their category.  The logger's message is a printf format: a literal
 * '%' is written '%%'. */
static void emit(const Instance *in, fmi2Status status, const char *category, const char *msg)
{
    size_t n, extra = 0, i;
    char *text, *p;
    if (!in->cb.logger || !msg || !*msg) return;
    if (status == fmi2OK && !category_enabled(in, category)) return;
    n = strlen(msg);
    for (i = 0; i < n; i++) extra += msg[i] == '%';
    text = (char *)malloc(n + extra + 1);
    if (!text) return;
    for (p = text, i = 0; i < n; i++) {
        *p++ = msg[i];
        if (msg[i] == '%') *p++ = '%';
    }
    *p = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, status, category, text);
    free(text);
}

static void emitf(const Instance *in, fmi2Status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
static void emitf(const Instance *in, fmi2Status status, const char *category, const char *fmt, ...)
{
    va_list ap;
    char *text;
    va_start(ap, fmt);
    text = vformat(fmt, ap);
    va_end(ap);
    emit(in, status, category, text ? text : fmt);
    free(text);
}

/* Log an error and enter the error state (the first reason is kept): fmi2Error. */
static fmi2Status refuse(Instance *in, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static fmi2Status refuse(Instance *in, const char *fmt, ...)
{
    va_list ap;
    char *text;
    va_start(ap, fmt);
    text = vformat(fmt, ap);
    va_end(ap);
    emit(in, fmi2Error, "logStatusError", text ? text : fmt);
    if (!in->core.has_error) {
        in->core.has_error = 1;
        snprintf(in->core.error, sizeof in->core.error, "%s", text ? text : fmt);
    }
    free(text);
    return fmi2Error;
}

static fmi2Status refuse_in_error_state(const Instance *in, const char *call)
{
    emitf(in, fmi2Error, "logStatusError", "%s refused: the FMU is in its error state since: %s (restore a "
          "state saved before it with fmi2SetFMUstate, or call fmi2Reset)", call, in->core.error);
    return fmi2Error;
}

/* fmi2OK if the FMU is in ``phase`` and not in its error state, else fmi2Error */
static fmi2Status expect_phase(Instance *in, const char *call, int phase)
{
    if (in->core.has_error) return refuse_in_error_state(in, call);
    if (in->core.phase != phase)
        return refuse(in, "%s is not allowed now: the FMU is %s (allowed when %s)", call,
                      PHASES[in->core.phase], PHASES[phase]);
    return fmi2OK;
}

/* ---- the model ---------------------------------------------------------------------- */

static size_t n_values(void) { return (size_t)NM_MODEL.n_variables; }
static size_t model_size(void) { return NM_MODEL.state_size ? NM_MODEL.state_size : 1; }

static void begin_call(Instance *in)
{
    in->ctx.values = in->values;
    in->ctx.messages = in->messages;
    in->ctx.error[0] = '\0';
}

/* the values and the model's state before a call, to restore them if it fails (a model
 * that is ``atomic`` leaves them as they were itself) */
static void backup(Instance *in)
{
    if (NM_MODEL.atomic) return;
    memcpy(in->spare_values, in->values, n_values() * sizeof(double));
    memcpy(in->spare_model, in->model, model_size());
}

static void roll_back(Instance *in)
{
    if (NM_MODEL.atomic) return;
    memcpy(in->values, in->spare_values, n_values() * sizeof(double));
    memcpy(in->model, in->spare_model, model_size());
}

static void reason(Instance *in, int status)
{
    if (!in->ctx.error[0])
        snprintf(in->ctx.error, sizeof in->ctx.error, "the model returned status %d", status);
}

/* A model for the parameters in the values, built aside: it takes over only once built
 * (Python: the model object replaced).  NM_OK, or the model's status with the reason in
 * ctx.error. */
static int build_model(Instance *in)
{
    void *swap;
    int st;
    memcpy(in->spare_values, in->values, n_values() * sizeof(double));
    in->spare_messages->count = in->spare_messages->dropped = 0;
    in->ctx.values = in->spare_values;
    in->ctx.messages = in->spare_messages;
    in->ctx.error[0] = '\0';
    st = NM_MODEL.instantiate(in->spare_model, &in->ctx);
    in->ctx.values = in->values;
    in->ctx.messages = in->messages;
    if (st != NM_OK) {
        reason(in, st);             /* the model as it was: a failed build changes nothing */
        return st;
    }
    swap = in->values, in->values = in->spare_values, in->spare_values = (double *)swap;
    swap = in->model, in->model = in->spare_model, in->spare_model = (unsigned char *)swap;
    swap = in->messages, in->messages = in->spare_messages, in->spare_messages = (NmMessages *)swap;
    begin_call(in);
    in->core.model_valid = 1;
    in->model_stale = 0;
    in->core.inputs_fresh = 1;
    in->generation++;
    return NM_OK;
}

/* fmi_adapter._ensure_model */
static int ensure_model(Instance *in)
{
    if (!in->core.model_valid || (in->model_stale && in->core.phase != STEPPING && in->core.phase != TERMINATED))
        return build_model(in);
    return NM_OK;
}

/* fmi_adapter._refresh_outputs: the feedthrough runs once per change of the inputs */
static int refresh_outputs(Instance *in)
{
    int st = ensure_model(in);
    if (st != NM_OK) return st;
    if (in->core.inputs_fresh) {
        backup(in);
        begin_call(in);
        st = NM_MODEL.feedthrough(in->model, &in->ctx);
        if (st != NM_OK) {
            reason(in, st);
            roll_back(in);
            return st;
        }
        in->core.inputs_fresh = 0;
    }
    return NM_OK;
}

/* The model's warnings to the host's log (status fmi2Warning; the call still returns fmi2OK). */
static void drain_messages(Instance *in)
{
    NmMessages *m = in->messages;
    int i;
    for (i = 0; i < m->count && i < NM_MAX_MESSAGES; i++) {
        m->text[i][NM_MESSAGE_LENGTH - 1] = '\0';
        emit(in, fmi2Warning, "logStatusWarning", m->text[i]);
    }
    if (m->dropped) emitf(in, fmi2Warning, "logStatusWarning", "%d further messages dropped", m->dropped);
    m->count = m->dropped = 0;
}

/* Back to the freshly instantiated FMU (fmi2Instantiate, fmi2Reset). */
static void reset_instance(Instance *in)
{
    int i;
    for (i = 0; i < NM_MODEL.n_variables; i++) {
        const NmVariable *v = &NM_MODEL.variables[i];
        in->values[i] = (v->causality == NM_PARAMETER || v->causality == NM_INPUT) ? v->start : 0.0;
    }
    memset(&in->core, 0, sizeof in->core);
    in->core.phase = INSTANTIATED;
    in->model_stale = 1;
    in->messages->count = in->messages->dropped = 0;
    in->discarded = 0;
    in->generation++;
    begin_call(in);
}

/* ---- variables ------------------------------------------------------------------------ */

/* The variable of value reference ``vr`` if it is of ``type``; else NULL and why. */
static const NmVariable *variable(fmi2ValueReference vr, int type, char *why, size_t n)
{
    const NmVariable *v;
    if (vr >= (fmi2ValueReference)NM_MODEL.n_variables) {
        snprintf(why, n, "no variable has value reference %u (this FMU has 0..%d)", (unsigned)vr,
                 NM_MODEL.n_variables - 1);
        return NULL;
    }
    v = &NM_MODEL.variables[vr];
    if (v->type != type) {
        snprintf(why, n, "%s (value reference %u) is a %s, not a %s", v->name, (unsigned)vr,
                 TYPE_NAMES[v->type], TYPE_NAMES[type]);
        return NULL;
    }
    return v;
}

/* declarations.Var.check: 0 if ``x`` is allowed, else 1 and the message */
static int check_value(const NmVariable *v, double x, char *why, size_t n)
{
    char a[48];
    if (v->type == NM_BOOLEAN) return 0;            /* fmi2Boolean: true or false */
    if (!isfinite(x)) {
        snprintf(why, n, "%s = %s is not finite; allowed range %s %s", v->name, py_repr(x, a), v->range_text,
                 v->unit);
        return 1;
    }
    if (!(v->min <= x && x <= v->max)) {
        snprintf(why, n, "%s = %s %s is outside the allowed range %s %s", v->name, py_g(x, 6, a), v->unit,
                 v->range_text, v->unit);
        return 1;
    }
    if (v->type == NM_INTEGER && x != floor(x)) {
        snprintf(why, n, "%s = %s: must be a whole number", v->name, py_repr(x, a));
        return 1;
    }
    return 0;
}

/* fmi_adapter._set: one value of a parameter or an input, checked */
static fmi2Status set_one(Instance *in, const NmVariable *v, int vr, double x)
{
    char why[NM_ERROR_LENGTH], a[48];
    int st;
    if (v->causality != NM_PARAMETER && v->causality != NM_INPUT)
        return refuse(in, "%s is a %s: it cannot be set; value %s refused", v->name, CAUSALITY_NAMES[v->causality],
                      py_value(v, x, a));
    if (check_value(v, x, why, sizeof why)) {
        if (v->causality == NM_INPUT && in->core.phase == STEPPING && v->type == NM_REAL && in->core.model_valid
            && NM_MODEL.watches(in->model, vr)) {
            /* a measurement the model watches: a failed sensor sends it to its safe state */
            emitf(in, fmi2Warning, "logStatusWarning", "%s; taken: the model's monitor judges it (safe state)", why);
            in->values[vr] = x;
            in->core.inputs_fresh = 1;
            return fmi2OK;
        }
        return refuse(in, "%s; value refused", why);
    }
    if (v->type == NM_BOOLEAN) x = x != 0.0 ? 1.0 : 0.0;
    if (v->causality == NM_PARAMETER) {
        if (in->core.phase == STEPPING || in->core.phase == TERMINATED) {
            if (v->variability != NM_TUNABLE)
                return refuse(in, "%s is a fixed parameter: it can only be set before "
                              "fmi2ExitInitializationMode; value %s refused", v->name, py_value(v, x, a));
            if (!in->core.model_valid && (st = build_model(in)) != NM_OK)
                return refuse(in, "%s = %s refused: %s", v->name, py_value(v, x, a), in->ctx.error);
            backup(in);
            begin_call(in);
            st = NM_MODEL.retune(in->model, &in->ctx, vr, x);
            if (st != NM_OK) {
                reason(in, st);
                roll_back(in);
                return refuse(in, "%s = %s refused: %s", v->name, py_value(v, x, a), in->ctx.error);
            }
        } else {
            in->model_stale = 1;
        }
    } else {
        in->core.inputs_fresh = 1;
    }
    in->values[vr] = x;
    return fmi2OK;
}

static double value_at(int type, const void *values, size_t i)
{
    if (type == NM_REAL) return ((const fmi2Real *)values)[i];
    if (type == NM_INTEGER) return (double)((const fmi2Integer *)values)[i];
    return ((const fmi2Boolean *)values)[i] != fmi2False ? 1.0 : 0.0;
}

/* fmi_adapter._set_many: nothing after a refused value is taken */
static fmi2Status set_values(fmi2Component c, const char *call, int type, const fmi2ValueReference vr[],
                             size_t nvr, const void *values)
{
    Instance *in = (Instance *)c;
    fmi2Status status = fmi2OK;
    char why[256];
    int taken = 0;
    size_t i;
    if (!in) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !values) return refuse(in, "%s: %s", call, !vr ? "no value references given (NULL)"
                                                              : "no values given (NULL)");
    if (in->core.has_error) return refuse_in_error_state(in, call);
    if (in->core.phase == TERMINATED) return refuse(in, "%s after fmi2Terminate is not allowed", call);
    for (i = 0; i < nvr; i++) {
        const NmVariable *v = variable(vr[i], type, why, sizeof why);
        double x = value_at(type, values, i);
        fmi2Status st;
        if (!v) {
            status = refuse(in, "%s: %s", call, why);
            break;
        }
        if (v->causality == NM_INPUT && v->type == NM_REAL && v->min <= x && x <= v->max && isfinite(x)) {
            in->values[vr[i]] = x;       /* the hot path: a Real input in range */
            taken = 1;
            continue;
        }
        st = set_one(in, v, (int)vr[i], x);
        if (st > status) status = st;
        if (status >= fmi2Error) break;
    }
    if (taken) in->core.inputs_fresh = 1;   /* the outputs are computed anew at the next get */
    return status;
}

/* fmi_adapter._get */
static fmi2Status get_values(fmi2Component c, const char *call, int type, const fmi2ValueReference vr[],
                             size_t nvr, void *out)
{
    Instance *in = (Instance *)c;
    char why[256];
    int outputs = 0, model = 0, st;
    size_t i;
    if (!in) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !out) return refuse(in, "%s: %s", call, !vr ? "no value references given (NULL)"
                                                           : "no place for the values (NULL)");
    for (i = 0; i < nvr; i++) {
        const NmVariable *v = variable(vr[i], type, why, sizeof why);
        if (!v) return refuse(in, "fmi2Get%s: %s", TYPE_NAMES[type], why);
        outputs |= v->causality == NM_OUTPUT;
        model |= v->causality == NM_OUTPUT || v->causality == NM_CALCULATED_PARAMETER;
    }
    if (model) {
        st = outputs ? refresh_outputs(in) : ensure_model(in);
        if (st != NM_OK) return refuse(in, "the outputs could not be computed: %s", in->ctx.error);
    }
    if (type == NM_INTEGER)
        for (i = 0; i < nvr; i++) {
            double x = in->values[vr[i]];
            char a[48];
            if (!(x >= -2147483648.0 && x <= 2147483647.0))   /* a model's bug: not an fmi2Integer */
                return refuse(in, "fmi2GetInteger: %s = %s does not fit fmi2Integer", NM_MODEL.variables[vr[i]].name,
                              py_repr(x, a));
        }
    for (i = 0; i < nvr; i++) {
        double x = in->values[vr[i]];
        if (type == NM_REAL) ((fmi2Real *)out)[i] = x;
        else if (type == NM_INTEGER) ((fmi2Integer *)out)[i] = (fmi2Integer)x;
        else ((fmi2Boolean *)out)[i] = x != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

/* ---- FMI functions: common ------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

static int guid_matches(const char *given)
{
    const char *want = NM_GUID;
    int braced = given[0] == '{';
    size_t n;
    if (braced) given++;
    n = strlen(given);
    if (braced && n && given[n - 1] == '}') n--;
    return n == strlen(want) && strncmp(given, want, n) == 0;
}

static void free_instance(Instance *in)
{
    size_t i;
    for (i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    free(in->values);
    free(in->spare_values);
    free(in->discarded_values);
    free(in->model);
    free(in->spare_model);
    free(in->name);
    free(in);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *in = (Instance *)calloc(1, sizeof *in);
    size_t n = n_values() ? n_values() : 1;
    (void)fmuResourceLocation;      /* the FMU needs no resources */
    (void)visible;
    if (!in) return NULL;
    if (functions) in->cb = *functions;
    in->name = dup_text(instanceName ? instanceName : "");
    in->logging_on = loggingOn != fmi2False;
    in->values = (double *)calloc(n, sizeof(double));
    in->spare_values = (double *)calloc(n, sizeof(double));
    in->discarded_values = (double *)calloc(n, sizeof(double));
    in->model = (unsigned char *)calloc(1, model_size());
    in->spare_model = (unsigned char *)calloc(1, model_size());
    in->messages = &in->message_buffers[0];
    in->spare_messages = &in->message_buffers[1];
    if (!in->name || !in->values || !in->spare_values || !in->discarded_values || !in->model || !in->spare_model) {
        emit(in, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        free_instance(in);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        emit(in, fmi2Error, "logStatusError", "fmi2Instantiate: this FMU supports co-simulation only");
        free_instance(in);
        return NULL;
    }
    if (fmuGUID && !guid_matches(fmuGUID)) {
        emitf(in, fmi2Error, "logStatusError", "fmi2Instantiate: GUID %.80s does not match this FMU's code (%.80s)",
              fmuGUID, NM_GUID);
        free_instance(in);
        return NULL;
    }
    reset_instance(in);
    LOCK();
    n_instances++;
    UNLOCK();
    return in;
}

static void free_state(State *s);

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (!in) return;
    LOCK();
    if (n_instances > 0 && --n_instances == 0)
        while (states) free_state(states);   /* no instance is left to reach them */
    UNLOCK();
    free_instance(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *in = (Instance *)c;
    size_t i;
    if (!in) return fmi2Error;
    for (i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
    in->logging_on = loggingOn != fmi2False;
    if (nCategories && categories) {
        in->categories = (char **)calloc(nCategories, sizeof *in->categories);
        if (!in->categories) {
            in->logging_on = 0;          /* not "all categories" by accident */
            return refuse(in, "fmi2SetDebugLogging: out of memory");
        }
        for (i = 0; i < nCategories; i++) {
            in->categories[i] = dup_text(categories[i] ? categories[i] : "");
            in->n_categories = i + 1;
            if (!in->categories[i]) {
                in->logging_on = 0;
                return refuse(in, "fmi2SetDebugLogging: out of memory");
            }
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *in = (Instance *)c;
    fmi2Status st;
    char a[48];
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (!in) return fmi2Error;
    st = expect_phase(in, "fmi2SetupExperiment", INSTANTIATED);
    if (st == fmi2OK && !isfinite(startTime))
        return refuse(in, "fmi2SetupExperiment: start time %s is not finite", py_repr(startTime, a));
    if (st == fmi2OK) in->core.time = startTime;
    return st;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *in = (Instance *)c;
    fmi2Status st;
    if (!in) return fmi2Error;
    st = expect_phase(in, "fmi2EnterInitializationMode", INSTANTIATED);
    if (st == fmi2OK) in->core.phase = INITIALIZATION;
    return st;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *in = (Instance *)c;
    fmi2Status st;
    if (!in) return fmi2Error;
    st = expect_phase(in, "fmi2ExitInitializationMode", INITIALIZATION);
    if (st != fmi2OK) return st;
    if (ensure_model(in) != NM_OK) return refuse(in, "parameters refused: %s", in->ctx.error);
    in->core.phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *in = (Instance *)c;
    fmi2Status st;
    if (!in) return fmi2Error;
    st = expect_phase(in, "fmi2Terminate", STEPPING);
    if (st != fmi2OK) return st;
    in->core.phase = TERMINATED;
    drain_messages(in);              /* what the last outputs reported */
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (!in) return fmi2Error;
    reset_instance(in);
    return fmi2OK;
}

/* ---- getting and setting values --------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values(c, "fmi2GetReal", NM_REAL, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_values(c, "fmi2GetInteger", NM_INTEGER, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_values(c, "fmi2GetBoolean", NM_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *in = (Instance *)c;
    (void)vr, (void)value;
    if (!in) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return refuse(in, "fmi2GetString: this FMU has no String variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values(c, "fmi2SetReal", NM_REAL, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return set_values(c, "fmi2SetInteger", NM_INTEGER, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return set_values(c, "fmi2SetBoolean", NM_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *in = (Instance *)c;
    (void)vr, (void)value;
    if (!in) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return refuse(in, "fmi2SetString: this FMU has no String variables");
}

/* ---- FMU state -------------------------------------------------------------------------- */

static size_t snapshot_size(void)
{
    return sizeof(Header) + sizeof(Core) + n_values() * sizeof(double) + NM_MODEL.state_size;
}

static uint64_t fnv1a(const unsigned char *p, size_t n)
{
    uint64_t h = 0xcbf29ce484222325u;
    size_t i;
    for (i = 0; i < n; i++) {
        h ^= p[i];
        h *= 0x100000001b3u;
    }
    return h;
}

/* The instance's whole condition, serialized (snapshot_size() bytes), or NULL. */
static unsigned char *snapshot(const Instance *in)
{
    size_t size = snapshot_size();
    unsigned char *bytes = (unsigned char *)calloc(1, size), *p;
    Header h;
    Core core = in->core;
    if (!bytes) return NULL;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, MAGIC, sizeof MAGIC);
    h.format = FORMAT;
    h.byte_order = BYTE_ORDER_MARK;
    snprintf(h.model, sizeof h.model, "%s", NM_MODEL.model_name);
    snprintf(h.guid, sizeof h.guid, "%s", NM_GUID);
    h.size = size;
    h.state_size = NM_MODEL.state_size;
    h.n_variables = (uint32_t)NM_MODEL.n_variables;
    core.model_valid = in->core.model_valid && !in->model_stale;   /* a stale model is built anew */
    p = bytes + sizeof h;
    memcpy(p, &core, sizeof core);
    p += sizeof core;
    memcpy(p, in->values, n_values() * sizeof(double));
    p += n_values() * sizeof(double);
    memcpy(p, in->model, NM_MODEL.state_size);
    h.checksum = fnv1a(bytes + sizeof h, size - sizeof h);
    memcpy(bytes, &h, sizeof h);
    return bytes;
}

/* NULL if ``bytes`` is a serialized state of this FMU, else why not. */
static const char *check_snapshot(const unsigned char *bytes, size_t size, char *why, size_t n)
{
    Header h;
    Core core;
    if (size < sizeof h) {
        snprintf(why, n, "it is %lu bytes, shorter than the header of %lu bytes", (unsigned long)size,
                 (unsigned long)sizeof h);
        return why;
    }
    memcpy(&h, bytes, sizeof h);
    if (memcmp(h.magic, MAGIC, sizeof MAGIC) != 0) return "it does not start with the header of a native FMU's state";
    if (h.format != FORMAT || h.byte_order != BYTE_ORDER_MARK) {
        snprintf(why, n, "it was written in another format (%lu) or byte order", (unsigned long)h.format);
        return why;
    }
    h.model[sizeof h.model - 1] = h.guid[sizeof h.guid - 1] = '\0';
    if (strcmp(h.model, NM_MODEL.model_name) != 0) {
        snprintf(why, n, "it is a state of %s, not of %s", h.model, NM_MODEL.model_name);
        return why;
    }
    if (strcmp(h.guid, NM_GUID) != 0) {
        snprintf(why, n, "it carries another FMU's GUID (%s, this FMU %s)", h.guid, NM_GUID);
        return why;
    }
    if (h.size != size || h.size != snapshot_size() || h.state_size != NM_MODEL.state_size
        || h.n_variables != (uint32_t)NM_MODEL.n_variables) {
        snprintf(why, n, "it is %lu bytes, its header says %lu and this FMU's states are %lu", (unsigned long)size,
                 (unsigned long)h.size, (unsigned long)snapshot_size());
        return why;
    }
    if (fnv1a(bytes + sizeof h, size - sizeof h) != h.checksum) return "its checksum does not match (garbled)";
    memcpy(&core, bytes + sizeof h, sizeof core);
    if (core.phase < INSTANTIATED || core.phase > TERMINATED || (core.model_valid & ~1) || (core.inputs_fresh & ~1)
        || (core.has_error & ~1) || memchr(core.error, '\0', sizeof core.error) == NULL)
        return "its contents are inconsistent";
    return NULL;
}

/* The instance as ``bytes`` (a checked snapshot) describe it: all of it. */
static void restore(Instance *in, const unsigned char *bytes)
{
    const unsigned char *p = bytes + sizeof(Header);
    memcpy(&in->core, p, sizeof in->core);
    p += sizeof in->core;
    memcpy(in->values, p, n_values() * sizeof(double));
    p += n_values() * sizeof(double);
    memcpy(in->model, p, NM_MODEL.state_size);
    in->model_stale = !in->core.model_valid;
    in->messages->count = in->messages->dropped = 0;
    in->generation++;               /* another model: a discarded step may be tried again */
    begin_call(in);
}

/* under the lock */
static State *live_state(const void *p)
{
    State *s;
    for (s = states; s; s = s->next)
        if ((const void *)s == p) return s;
    return NULL;
}

/* under the lock */
static void free_state(State *s)
{
    if (s->prev) s->prev->next = s->next;
    else states = s->next;
    if (s->next) s->next->prev = s->prev;
    free(s->bytes);
    free(s);
}

/* Keep ``bytes`` (malloc'd, ``size``) as the host's state *FMUstate: a new one, or the live
 * state the host passed, overwritten. */
static fmi2Status keep_state(Instance *in, const char *call, unsigned char *bytes, size_t size, fmi2FMUstate *FMUstate)
{
    State *s;
    LOCK();
    if (*FMUstate) {
        s = live_state(*FMUstate);
        if (s) {
            free(s->bytes);
            s->bytes = bytes, s->size = size;
        }
    } else {
        s = (State *)calloc(1, sizeof *s);
        if (s) {
            s->bytes = bytes, s->size = size;
            s->next = states;
            if (states) states->prev = s;
            states = s;
        }
    }
    UNLOCK();
    if (!s) {
        free(bytes);
        return refuse(in, "%s: %s", call, *FMUstate ? "*FMUstate is neither NULL nor a live state of this FMU"
                                                    : "out of memory for an FMU state");
    }
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = (Instance *)c;
    unsigned char *bytes;
    if (!in) return fmi2Error;
    if (!FMUstate) return refuse(in, "fmi2GetFMUstate: no place for the state (NULL)");
    bytes = snapshot(in);
    if (!bytes) return refuse(in, "fmi2GetFMUstate: out of memory for an FMU state");
    return keep_state(in, "fmi2GetFMUstate", bytes, snapshot_size(), FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Instance *in = (Instance *)c;
    State *s;
    if (!in) return fmi2Error;
    if (!FMUstate) return refuse(in, "fmi2SetFMUstate: no FMU state given (NULL)");
    LOCK();
    s = live_state(FMUstate);
    if (s) restore(in, s->bytes);   /* checked when it was made or read */
    UNLOCK();
    return s ? fmi2OK : refuse(in, "fmi2SetFMUstate: " NOT_A_STATE);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = (Instance *)c;
    State *s;
    if (!in) return fmi2Error;
    if (!FMUstate || !*FMUstate) return fmi2OK;
    LOCK();
    s = live_state(*FMUstate);
    if (s) free_state(s);
    UNLOCK();
    if (!s) return refuse(in, "fmi2FreeFMUstate: " NOT_A_STATE);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *in = (Instance *)c;
    State *s;
    size_t n = 0;
    if (!in) return fmi2Error;
    if (!size) return refuse(in, "fmi2SerializedFMUstateSize: no place for the size (NULL)");
    if (!FMUstate) return refuse(in, "fmi2SerializedFMUstateSize: no FMU state given (NULL)");
    LOCK();
    s = live_state(FMUstate);
    if (s) n = s->size;
    UNLOCK();
    if (!s) return refuse(in, "fmi2SerializedFMUstateSize: " NOT_A_STATE);
    *size = n;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    Instance *in = (Instance *)c;
    State *s;
    size_t n = 0;
    int fits = 0;
    if (!in) return fmi2Error;
    if (!serializedState) return refuse(in, "fmi2SerializeFMUstate: no buffer given (NULL)");
    if (!FMUstate) return refuse(in, "fmi2SerializeFMUstate: no FMU state given (NULL)");
    LOCK();
    s = live_state(FMUstate);
    if (s) {
        n = s->size;
        fits = n <= size;
        if (fits) memcpy(serializedState, s->bytes, n);
    }
    UNLOCK();
    if (!s) return refuse(in, "fmi2SerializeFMUstate: " NOT_A_STATE);
    if (!fits)
        return refuse(in, "fmi2SerializeFMUstate: the buffer of %lu bytes is smaller than the state's %lu bytes "
                      "(fmi2SerializedFMUstateSize)", (unsigned long)size, (unsigned long)n);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *in = (Instance *)c;
    char why[400];
    const char *bad;
    unsigned char *bytes;
    if (!in) return fmi2Error;
    if (!FMUstate) return refuse(in, "fmi2DeSerializeFMUstate: no place for the state (NULL)");
    if (!serializedState && size) return refuse(in, "fmi2DeSerializeFMUstate: no serialized state given (NULL)");
    bad = check_snapshot((const unsigned char *)serializedState, serializedState ? size : 0, why, sizeof why);
    if (bad) return refuse(in, "fmi2DeSerializeFMUstate: not a serialized state of this FMU: %s", bad);
    bytes = (unsigned char *)malloc(size);
    if (!bytes) return refuse(in, "fmi2DeSerializeFMUstate: out of memory for an FMU state");
    memcpy(bytes, serializedState, size);
    return keep_state(in, "fmi2DeSerializeFMUstate", bytes, size, FMUstate);
}

/* ---- co-simulation ------------------------------------------------------------------------ */

static int same_values(const Instance *in)
{
    int i;
    for (i = 0; i < NM_MODEL.n_variables; i++) {
        int c = NM_MODEL.variables[i].causality;
        double a = in->values[i], b = in->discarded_values[i];
        if ((c == NM_PARAMETER || c == NM_INPUT) && !(a == b || (isnan(a) && memcmp(&a, &b, sizeof a) == 0)))
            return 0;
    }
    return 1;
}

static fmi2Status do_step(Instance *in, double t, double h)
{
    char a[48], b[48];
    int st;
    if (in->core.has_error) {
        char call[80];
        snprintf(call, sizeof call, "fmi2DoStep at t = %s s", py_g(t, 9, a));
        return refuse_in_error_state(in, call);
    }
    if (in->core.phase != STEPPING)
        return refuse(in, "fmi2DoStep called when the FMU is %s: only allowed after fmi2ExitInitializationMode "
                      "and before fmi2Terminate", PHASES[in->core.phase]);
    if (!(isfinite(h) && h > 0 && isfinite(t)))
        return refuse(in, "fmi2DoStep at t = %s s: the communication step %s s must be positive and finite",
                      py_repr(t, a), py_repr(h, b));
    if (fabs(t - in->core.time) > TIME_TOLERANCE * fabs(in->core.time))
        return refuse(in, "fmi2DoStep at t = %s s, but the FMU is at t = %s s: a step must start where the last "
                      "one ended (or at a state restored with fmi2SetFMUstate)", py_g(t, 12, a),
                      py_g(in->core.time, 12, b));
    if (!in->core.model_valid && (st = build_model(in)) != NM_OK)
        return refuse(in, "step from t = %s s of %s s refused: %s", py_g(t, 9, a), py_g(h, 9, b), in->ctx.error);
    backup(in);
    begin_call(in);
    st = NM_MODEL.advance(in->model, &in->ctx, h, t + h);
    if (st == NM_DISCARD) {
        reason(in, st);
        roll_back(in);
        emitf(in, fmi2Discard, "logStatusDiscard", "step from t = %s s of %s s failed and was rolled back: %s",
              py_g(t, 9, a), py_g(h, 9, b), in->ctx.error);
        return fmi2Discard;
    }
    if (st != NM_OK) {
        reason(in, st);
        roll_back(in);
        return refuse(in, "step from t = %s s of %s s refused: %s", py_g(t, 9, a), py_g(h, 9, b), in->ctx.error);
    }
    in->core.inputs_fresh = 1;
    in->core.time = t + h;
    drain_messages(in);
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *in = (Instance *)c;
    double t = currentCommunicationPoint, h = communicationStepSize;
    fmi2Status st;
    char a[48], b[48];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!in) return fmi2Error;
    /* a step discarded before from the same state (the same model), inputs and parameters
     * would be discarded again: a host that retries it unchanged would loop for ever */
    if (in->discarded && !in->core.has_error && in->discarded_t == t && in->discarded_h == h
        && in->discarded_generation == in->generation && same_values(in))
        return refuse(in, "fmi2DoStep at t = %s s of %s s: this step was discarded before from the same state "
                      "and inputs and would be again; take smaller steps (or restore a state saved before)",
                      py_g(t, 9, a), py_g(h, 9, b));
    st = do_step(in, t, h);
    in->discarded = st == fmi2Discard;
    if (in->discarded) {
        in->discarded_t = t, in->discarded_h = h, in->discarded_generation = in->generation;
        memcpy(in->discarded_values, in->values, n_values() * sizeof(double));
    }
    return st;
}

/* A function the FMU does not offer (its modelDescription says so): fmi2Error, and like
 * every fmi2Error the instance enters its error state. */
static fmi2Status unsupported(fmi2Component c, const char *call)
{
    Instance *in = (Instance *)c;
    if (!in) return fmi2Error;
    return refuse(in, "%s: not supported by this FMU (see its modelDescription)", call);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep (doStep is synchronous)"); }

/* A status this FMU does not provide: fmi2Discard and a message, without the error state. */
static fmi2Status no_status(fmi2Component c, const char *call, fmi2StatusKind s)
{
    static const char *const KIND[] = {"fmi2DoStepStatus", "fmi2PendingStatus", "fmi2LastSuccessfulTime",
                                       "fmi2Terminated"};
    Instance *in = (Instance *)c;
    const char *kind = ((int)s >= 0 && (int)s <= 3) ? KIND[s] : "this status kind";
    if (!in) return fmi2Error;
    emitf(in, fmi2Discard, "logStatusDiscard", "%s: %s is not provided by this FMU (its fmi2DoStep is synchronous "
          "and never returns fmi2Pending)", call, kind);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)value;
    return no_status(c, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *in = (Instance *)c;
    if (s != fmi2LastSuccessfulTime) return no_status(c, "fmi2GetRealStatus", s);
    if (!in) return fmi2Error;
    if (!value) return refuse(in, "fmi2GetRealStatus: no place for the value (NULL)");
    *value = in->core.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *in = (Instance *)c;
    if (s != fmi2Terminated) return no_status(c, "fmi2GetBooleanStatus", s);
    if (!in) return fmi2Error;
    if (!value) return refuse(in, "fmi2GetBooleanStatus: no place for the value (NULL)");
    *value = in->core.has_error ? fmi2True : fmi2False;   /* the FMU cannot go on */
    return fmi2OK;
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
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
