/* A small model for tests/test_native_probe.py that reaches every path of the FMI layer the
 * reference trajectory does not: inputs (one watched), a tunable parameter and a refused
 * retune, a calculated parameter, a combination of parameters refused at instantiation,
 * Integer and Boolean inputs and outputs, a feedthrough, a discarded step, and messages.
 * Its variables are declared in the test (PROBE in test_native_probe.py). */
#include <math.h>
#include <string.h>

#include "native_model.h"
#include "probe_variables.h"

typedef struct {
    double acc;          /* the integral of u */
    int count;           /* steps taken */
    int safe;            /* latched: a u that was not finite or out of its range came in */
} ProbeState;

static void outputs(const ProbeState *s, double *v)
{
    double u = v[PROBE_VR_u];
    v[PROBE_VR_y] = s->safe ? 0.0 : v[PROBE_VR_gain] * u + v[PROBE_VR_offset] + s->acc;
    v[PROBE_VR_count] = s->count;
    v[PROBE_VR_flag] = (!s->safe && u > 0.0) ? 1.0 : 0.0;
}

static int instantiate(void *state, NmContext *ctx)
{
    ProbeState *s = (ProbeState *)state;
    double *v = ctx->values;
    memset(s, 0, sizeof *s);
    if (v[PROBE_VR_mode] == 3.0 && v[PROBE_VR_offset] > 4.0)
        return nm_fail(ctx, NM_ERROR, "offset = %g cannot go with mode 3", v[PROBE_VR_offset]);
    v[PROBE_VR_double_gain] = 2.0 * v[PROBE_VR_gain];
    outputs(s, v);
    return NM_OK;
}

static int advance(void *state, NmContext *ctx, double h, double t_end)
{
    ProbeState *s = (ProbeState *)state;
    double *v = ctx->values;
    double u = v[PROBE_VR_u];
    (void)t_end;
    if (h > 0.5) {
        s->acc = 1e300;        /* changed, then rolled back by the layer */
        return nm_fail(ctx, NM_DISCARD, "a step of %g s is too long for the probe", h);
    }
    if (!isfinite(u) || fabs(u) > 1.0) {
        if (!s->safe) nm_message(ctx, "u = %g: the probe goes to its safe state", u);
        s->safe = 1;
    } else {
        s->acc += h * u * v[PROBE_VR_n];
    }
    s->count++;
    if (s->count % 5 == 0) nm_message(ctx, "%d steps taken", s->count);
    outputs(s, v);
    return NM_OK;
}

static int feedthrough(void *state, NmContext *ctx)
{
    outputs((const ProbeState *)state, ctx->values);
    return NM_OK;
}

static int retune(void *state, NmContext *ctx, int vr, double value)
{
    (void)state;
    if (vr != PROBE_VR_gain) return nm_fail(ctx, NM_ERROR, "%s cannot be retuned", PROBE_VARIABLES[vr].name);
    /* one value in range refused (a careful host, as the fuzzer's, never sends exactly 9.5) */
    if (value == 9.5) return nm_fail(ctx, NM_ERROR, "gain %g is refused by the probe", value);
    ctx->values[PROBE_VR_double_gain] = 2.0 * value;
    return NM_OK;
}

static int watches(const void *state, int vr)
{
    (void)state;
    return vr == PROBE_VR_u;
}

const NmModel NM_MODEL = {
    "Probe", sizeof(ProbeState), PROBE_N_VARIABLES, PROBE_VARIABLES, 0,
    instantiate, advance, feedthrough, retune, watches,
    0,   /* not atomic: the layer restores the state after a discarded step */
};
