/* The reference trajectory (xd, xd', xd'') and the pressure demands, in C: the model of the
 * standalone ReferenceTrajectory FMU (native_model.h), bit for bit the Python
 * ``trajectory.TrajectorySource`` (RampHold, Sine, SinePressure), its time rounded to 1 ns
 * as ``on_the_ns_grid`` rounds it (Python's round(t, 9)).
 *
 * The expressions keep Python's order of operations; compiled without contraction into
 * fused multiply-adds (-ffp-contract=off) and with the C library's sin and cos, the same
 * functions CPython's math module calls. */
#include <math.h>
#include <string.h>

#include "native_model.h"
#include "ref_variables.h"

#define PI 0x1.921fb54442d18p+1   /* math.pi */

typedef struct {
    double t;                      /* the model's time: the master's, rounded to 1 ns */
    int kind;                      /* 1 ramp_hold, 2 sine */
    double x_start, x_end, speed, t_start;
    double centre, amplitude, frequency;
    double pa_mean, pa_amplitude, pa_frequency, pb_mean;
} TrajectoryState;

/* a * b as the exact sum hi + lo (Dekker's product with Veltkamp's split; exact for doubles
 * whose product neither overflows nor underflows, in IEEE double arithmetic) */
static void two_product(double a, double b, double *hi, double *lo)
{
    const double split = 134217729.0;   /* 2^27 + 1 */
    double p = a * b;
    double ca = split * a, cb = split * b;
    double ah = ca - (ca - a), al = a - ah;
    double bh = cb - (cb - b), bl = b - bh;
    *hi = p;
    *lo = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
}

static int is_even(double n) { return floor(n / 2.0) * 2.0 == n; }

/* ``t`` rounded to 1 ns as Python's round(t, 9) rounds it: the exact decimal value of t to
 * 9 places, ties to even (|err| <= ulp(p)/2 <= 0.5, so t 1e9 lies within half a unit of f or
 * f + 1), read back correctly rounded (the integer count of nanoseconds N
 * divided by 1e9, both exact doubles, is correctly rounded by IEEE division).  Beyond 2^23 s
 * a double's spacing exceeds 2 ns and round(t, 9) is t itself. */
static double nm_on_the_ns_grid(double t)
{
    double p, err, f, frac, above, n;
    if (!(fabs(t) < 8388608.0) || t == 0.0) return t;   /* also inf and nan */
    two_product(t, 1e9, &p, &err);                      /* t 1e9 = p + err exactly */
    f = floor(p);
    frac = p - f;                                       /* exact: 0 <= frac < 1 */
    above = (frac - 0.5) + err;                         /* its sign is that of (t 1e9 - f - 0.5) */
    if (above > 0.0) {
        n = f + 1.0;
    } else if (above == 0.0) {
        n = is_even(f) ? f : f + 1.0;
    } else if (frac == 0.0 && err == -0.5) {             /* halfway between f - 1 and f */
        n = is_even(f) ? f : f - 1.0;
    } else {
        n = f;
    }
    if (n == 0.0) return t < 0.0 ? -0.0 : 0.0;
    return n / 1e9;
}

static void position(const TrajectoryState *s, double t, double out[3])
{
    t = nm_on_the_ns_grid(t);
    if (s->kind == 1) {            /* RampHold.__call__ */
        double t_ramp = fabs(s->x_end - s->x_start) / s->speed;
        double direction = s->x_end >= s->x_start ? 1.0 : -1.0;
        if (t <= s->t_start) {
            out[0] = s->x_start, out[1] = 0.0, out[2] = 0.0;
        } else if (t >= s->t_start + t_ramp) {
            out[0] = s->x_end, out[1] = 0.0, out[2] = 0.0;
        } else {
            out[0] = s->x_start + direction * s->speed * (t - s->t_start);
            out[1] = direction * s->speed;
            out[2] = 0.0;
        }
    } else {                       /* Sine.__call__ */
        if (t < s->t_start) {
            out[0] = s->centre, out[1] = 0.0, out[2] = 0.0;
        } else {
            double w = 2.0 * PI * s->frequency;
            double ph = w * (t - s->t_start);
            out[0] = s->centre + s->amplitude * sin(ph);
            out[1] = s->amplitude * w * cos(ph);
            out[2] = -s->amplitude * w * w * sin(ph);
        }
    }
}

/* TrajectorySource._update: the outputs at the model's time */
static void update(const TrajectoryState *s, double *v)
{
    double x[3];
    double t = nm_on_the_ns_grid(s->t);   /* SinePressure.__call__ */
    position(s, s->t, x);
    v[REF_VR_xd] = x[0];
    v[REF_VR_xd_dot] = x[1];
    v[REF_VR_xd_ddot] = x[2];
    v[REF_VR_pa_demand] = s->pa_mean + s->pa_amplitude * sin(2.0 * PI * s->pa_frequency * t);
    v[REF_VR_pb_demand] = s->pb_mean;
}

static int instantiate(void *state, NmContext *ctx)
{
    TrajectoryState *s = (TrajectoryState *)state;
    const double *v = ctx->values;
    memset(s, 0, sizeof *s);
    s->kind = v[REF_VR_kind] == 1.0 ? 1 : 2;   /* KINDS[kind - 1] == "ramp_hold" */
    s->x_start = v[REF_VR_x_start];
    s->x_end = v[REF_VR_x_end];
    s->speed = v[REF_VR_speed];
    s->t_start = v[REF_VR_t_start];
    s->centre = v[REF_VR_centre];
    s->amplitude = v[REF_VR_amplitude];
    s->frequency = v[REF_VR_frequency];
    s->pa_mean = v[REF_VR_pa_mean];
    s->pa_amplitude = v[REF_VR_pa_amplitude];
    s->pa_frequency = v[REF_VR_pa_frequency];
    s->pb_mean = v[REF_VR_pb_mean];
    s->t = 0.0;
    update(s, ctx->values);
    return NM_OK;
}

static int advance(void *state, NmContext *ctx, double h, double t_end)
{
    TrajectoryState *s = (TrajectoryState *)state;
    (void)h;
    s->t = nm_on_the_ns_grid(t_end);   /* uses_host_time: the master's time at the step's end */
    update(s, ctx->values);
    return NM_OK;
}

static int feedthrough(void *state, NmContext *ctx)
{
    update((const TrajectoryState *)state, ctx->values);   /* no inputs: the same outputs */
    return NM_OK;
}

static int retune(void *state, NmContext *ctx, int vr, double value)
{
    (void)state;
    (void)value;
    return nm_fail(ctx, NM_ERROR, "%s: the trajectory has no tunable parameters",
                   vr >= 0 && vr < REF_N_VARIABLES ? REF_VARIABLES[vr].name : "?");
}

static int watches(const void *state, int vr)
{
    (void)state;
    (void)vr;
    return 0;
}

const NmModel NM_MODEL = {
    "ReferenceTrajectory", sizeof(TrajectoryState), REF_N_VARIABLES, REF_VARIABLES,
    1, instantiate, advance, feedthrough, retune, watches,
    0,
};
