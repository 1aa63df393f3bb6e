/* The boundary between the C FMI 2.0 layer (fmi2_native.c) and one model's C.
 *
 * A standalone FMU is the FMI layer compiled with exactly one model, which defines
 * ``const NmModel NM_MODEL``.  The model is plain C with no FMI in it, as the Python
 * models are plain Python (model_protocol.py): it mirrors the Python model's
 * ``__init__``, ``advance``, ``feedthrough`` and ``retune`` and keeps all of its state in
 * one struct of ``state_size`` bytes that holds no pointers, so the layer saves,
 * restores and serialises it by copying bytes (fmi2GetFMUstate, a discarded step's
 * rollback).
 *
 * Values: the layer keeps one double per variable, indexed by value reference (the order
 * of the model's declarations; Integer and Boolean values as whole doubles, Booleans 0 or
 * 1).  It range-checks every parameter and input against the declarations before the
 * model sees it (the generated ``<prefix>_variables.h``); the model reads parameters and
 * inputs from ``ctx->values`` and writes every output and calculated parameter there. */
#ifndef NM_NATIVE_MODEL_H
#define NM_NATIVE_MODEL_H

#include <stddef.h>

#if defined(_WIN32)
#define NM_EXPORT __declspec(dllexport)
#else
#define NM_EXPORT __attribute__((visibility("default")))
#endif

/* what a model function returns: as the Python model's call would end */
enum {
    NM_OK = 0,       /* returned */
    NM_DISCARD = 2,  /* a FloatingPointError: the state is as before the call (``atomic``) */
    NM_ERROR = 3     /* any other exception: a refusal, the reason in ctx->error */
};

/* variable kinds, as in declarations.py */
enum { NM_REAL = 0, NM_INTEGER = 1, NM_BOOLEAN = 2 };
enum { NM_PARAMETER = 0, NM_CALCULATED_PARAMETER = 1, NM_INPUT = 2, NM_OUTPUT = 3 };
enum { NM_FIXED = 0, NM_TUNABLE = 1, NM_DISCRETE = 2, NM_CONTINUOUS = 3 };

/* one declared variable (Var in declarations.py); min and max are Var.closed_range(), so a
 * finite x is allowed exactly when min <= x <= max */
typedef struct {
    const char *name;
    int type;          /* NM_REAL ... */
    int causality;     /* NM_PARAMETER ... */
    int variability;   /* NM_FIXED ... */
    double min, max;
    double start;      /* parameters and inputs; 0 for the others */
    const char *unit;
    const char *range_text;   /* Var.range_text(), for the refusal messages */
} NmVariable;

#define NM_MAX_MESSAGES 32
#define NM_MESSAGE_LENGTH 1024
#define NM_ERROR_LENGTH 1024

/* the model's warnings for the host's log (the Python model's ``messages``), oldest first;
 * the layer logs and empties them after each doStep and at fmi2Terminate.  A message
 * beyond NM_MAX_MESSAGES is counted in ``dropped``, not kept. */
typedef struct {
    int count;
    int dropped;
    char text[NM_MAX_MESSAGES][NM_MESSAGE_LENGTH];
} NmMessages;

typedef struct {
    double *values;          /* every variable by value reference */
    NmMessages *messages;
    char error[NM_ERROR_LENGTH];   /* why a call returned NM_ERROR or NM_DISCARD */
} NmContext;

typedef struct {
    const char *model_name;          /* the FMU's model name (modelIdentifier) */
    size_t state_size;
    int n_variables;
    const NmVariable *variables;     /* n_variables, by value reference */
    int uses_host_time;              /* advance takes the master's time at the step's end */
    /* the model for the parameters in ctx->values (ModelDefaults.__init__ of the Python
     * model: combination checks refused with NM_ERROR); sets the calculated parameters and
     * the outputs at the start */
    int (*instantiate)(void *state, NmContext *ctx);
    /* one communication step of h seconds with the inputs in ctx->values held; t_end is the
     * master's time at its end (used where uses_host_time); leaves the outputs in ctx->values */
    int (*advance)(void *state, NmContext *ctx, double h, double t_end);
    /* the outputs at the current instant for the inputs in ctx->values (changed since the
     * outputs were last written) */
    int (*feedthrough)(void *state, NmContext *ctx);
    /* a tunable parameter changed while stepping: value range-checked, not yet in ctx->values */
    int (*retune)(void *state, NmContext *ctx, int vr, double value);
    /* 1 if a value of input vr out of its range is taken with a warning (a failed sensor
     * the model's monitor judges: ModelDefaults.watched_inputs), 0 if it is refused */
    int (*watches)(const void *state, int vr);
    /* 1 if a call that returns NM_DISCARD or NM_ERROR has left the state as it was, or
     * changed it as the Python model's call would have before raising (the model works on
     * a copy, or fails before it changes anything): the layer then keeps no copy of its own
     * to restore (two memcpy a call); 0: the layer copies values and state before each call
     * and restores them on a failure */
    int atomic;
} NmModel;

extern const NmModel NM_MODEL;

/* a message into ctx->messages, printf-style */
void nm_message(NmContext *ctx, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* the reason of an NM_ERROR / NM_DISCARD into ctx->error; returns ``status`` */
int nm_fail(NmContext *ctx, int status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

#endif
