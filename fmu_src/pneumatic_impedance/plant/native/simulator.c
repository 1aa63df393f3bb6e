/* The plant's doStep in C: mirrors simulator.py (PlantSimulator._integrate and the true
 * outputs of _measure) over dynamics.h, spool.h, ode.h and the shared gas.h and cylinder.h
 * (../../native/, through shared.h), which mirror the Python modules of the same names.  The Python plant is the reference:
 * tests/test_plant_native.py requires both to agree bit for bit.
 *
 * The caller (compiled.py) applies the spool hysteresis and the faults first and reads
 * the sensors after; it passes the state in a PlantStepInputs (step_io.h) and gets it
 * back advanced in a PlantStepOutputs, or an exception kind (PY_*) and its message.
 * The standalone plant model (plant_model.c) includes this file with
 * PLANT_STEP_NO_EXPORTS defined and calls ``advance`` itself. */
#include <stddef.h>

#include "dynamics.h"
#include "ode.h"
#include "params.h"
#include "pymath.h"
#include "shared.h"
#include "spool.h"
#include "step_io.h"
#include "system.h"

#define EXPORT __attribute__((visibility("default")))

/* PlantSimulator._rhs: (x', v', pa', pb') inside the step, the spools from their held response */
static void rhs(Raise *r, struct System *s, double t, const double *y, double *dydt)
{
    double c, sn;
    spool_basis(r, s->P, t - s->t0, &c, &sn);
    piston_chamber_rates(r, s->P, s->ps, y, s->mode, s->a.z_cmd + c * s->a.e0 + sn * s->a.g0,
                         s->b.z_cmd + c * s->b.e0 + sn * s->b.g0, s->f_ext, dydt);
}

/* PlantSimulator._events: friction-mode changes first, then the end stops and the wall */
static double event(struct System *s, int i, const double *y)
{
    const PlantParams *P = s->P;
    if (i < s->n_friction) {
        if (s->mode == PLANT_STUCK)
            return i == 0 ? break_away_pos(P, applied_force(P, y, s->f_ext))
                          : break_away_neg(P, applied_force(P, y, s->f_ext));
        return y[PLANT_V];                                                    /* velocity_zero */
    }
    i -= s->n_friction;
    if (i == 0)
        return y[PLANT_X];                                                    /* stop_low */
    if (i == 1)
        return y[PLANT_X] - P->stroke;                                        /* stop_high */
    return y[PLANT_X] - P->x_wall;                                            /* wall */
}

static int n_events_of(const struct System *s)
{
    return s->n_friction + 2 + (s->P->wall_on != 0.0);
}

/* PlantSimulator._after_event */
static void after_event(struct System *s, int event_index, double *y)
{
    if (event_index >= s->n_friction)
        return;  /* contact made or lost: only the step boundary was needed */
    if (s->mode != PLANT_STUCK)
        y[PLANT_V] = 0.0;
    s->mode = mode_from_rest(s->P, applied_force(s->P, y, s->f_ext));
    s->n_friction = s->mode == PLANT_STUCK ? 2 : 1;
}

/* contact_force_magnitude (conventions.py) */
static double contact_force_magnitude(double fe) { return fe < 0.0 ? -fe : 0.0; }

static void advance(Raise *r, const PlantParams *P, const PlantStepInputs *in, PlantStepOutputs *out)
{
    const PlantStepState *st = &in->state;
    PlantStepState *next = &out->state;
    PlantTrueOutputs *o = &out->true_values;
    struct System s;
    StepBudget budget;
    OdeResult res;
    double y[PLANT_N], last[PLANT_N], *dydt = NULL, t = st->t, h = st->h, t_end, tau;
    double za = st->spools[0], zda = st->spools[1], zb = st->spools[2], zdb = st->spools[3];
    double spools[4], n_events = st->n_events, va, vb, v, f_app, unused;
    double mdot_a, mdot_b;
    int i;
    for (i = 0; i < PLANT_N; i++) y[i] = st->y[i];
    s.P = P;
    s.ps = st->ps;
    s.f_ext = st->f_ext;
    s.mode = st->mode;
    if (s.mode == PLANT_STUCK || y[PLANT_V] == 0.0)
        /* inputs jump at communication points: a piston at rest may break away now */
        s.mode = mode_from_rest(P, applied_force(P, y, s.f_ext));
    /* f at the start: the last step's final stage, where nothing it depends on has changed */
    if (st->last_valid != 0.0 && st->last_mode == s.mode && st->last_f_ext == s.f_ext && st->last_ps == s.ps) {
        for (i = 0; i < PLANT_N; i++) last[i] = st->last_rates[i];
        dydt = last;
    }
    t_end = t + in->step;
    s.t0 = t;
    s.a = spool_held(P, za, zda, st->z_cmd[0]);
    s.b = spool_held(P, zb, zdb, st->z_cmd[1]);
    s.n_friction = s.mode == PLANT_STUCK ? 2 : 1;
    budget.left = P->max_steps;          /* internal steps and events of this doStep */
    budget.subject = "the plant";
    for (;;) {
        integrate(r, &s, t, y, t_end, h, P->rtol, P->atol, P->h_max, n_events_of(&s), 1e-10, 1e-14,
                  &budget, dydt, &res);
        t = res.t;
        h = res.h_next;
        for (i = 0; i < PLANT_N; i++) y[i] = res.y[i];
        dydt = NULL;
        if (res.event < 0)
            break;
        n_events += 1;
        after_event(&s, res.event, y);
    }
    t = t_end;
    tau = t_end - s.t0;
    spool_response(r, P, za, zda, st->z_cmd[0], tau, &spools[0], &spools[1]);
    spool_response(r, P, zb, zdb, st->z_cmd[1], tau, &spools[2], &spools[3]);
    if (!(P->p_atm * 1e-3 < y[PLANT_PA] && y[PLANT_PA] < P->p_max && P->p_atm * 1e-3 < y[PLANT_PB]
          && y[PLANT_PB] < P->p_max)) {
        char ba[40], bb[40];
        py_raise(r, PY_FLOATING_POINT_ERROR, "chamber pressures pa = %s Pa, pb = %s Pa left the physical range",
                 py_fmt(ba, sizeof ba, "%.6g", y[PLANT_PA]), py_fmt(bb, sizeof bb, "%.6g", y[PLANT_PB]));
    }
    /* the true outputs of PlantSimulator._measure (the sensors are read in Python) */
    volumes(P, y[PLANT_X], &va, &vb);
    v = s.mode == PLANT_STUCK ? 0.0 : y[PLANT_V];
    chamber_rate(r, P, s.ps, spools[0], y[PLANT_PA], va, P->area_a * v, &unused, &mdot_a);
    chamber_rate(r, P, s.ps, spools[2], y[PLANT_PB], vb, -P->area_b * v, &unused, &mdot_b);
    f_app = applied_force(P, y, s.f_ext);
    /* success: nothing can fail any more; write the new state and the true outputs */
    *next = *st;
    next->t = t;
    for (i = 0; i < PLANT_N; i++) next->y[i] = y[i];
    for (i = 0; i < 4; i++) next->spools[i] = spools[i];
    next->mode = s.mode;
    next->h = h;
    next->n_events = n_events;
    next->last_valid = 1.0;
    for (i = 0; i < PLANT_N; i++) next->last_rates[i] = res.dydt[i];
    next->last_mode = s.mode;
    next->last_f_ext = s.f_ext;
    next->last_ps = s.ps;
    o->x = y[PLANT_X];
    o->v = v;
    o->a = res.dydt[PLANT_V];
    o->pa = y[PLANT_PA];
    o->pb = y[PLANT_PB];
    o->mdot_a = mdot_a;
    o->mdot_b = mdot_b;
    o->f_act = cylinder_force(P, y[PLANT_PA], y[PLANT_PB]);
    o->f_contact = contact_force_magnitude(wall_force(P, y[PLANT_X], v));
    o->f_friction = friction(P, s.mode, v, f_app);
    o->spool_a = spools[0];
    o->spool_b = spools[2];
    o->stuck = s.mode == PLANT_STUCK ? 1.0 : 0.0;
}

#ifndef PLANT_STEP_NO_EXPORTS   /* plant_model.c includes the step without the ctypes entry points */
/* One communication step: returns PY_OK with ``out`` written, or the kind of exception
 * Python would raise with its message in ``message`` (``out`` then as it was). */
EXPORT int plant_step(const PlantParams *params, const PlantStepInputs *in, PlantStepOutputs *out, char *message,
                      int message_size)
{
    Raise r;
    jmp_buf top;
    r.handler = &top;
    r.kind = PY_OK;
    r.message[0] = '\0';
    if (setjmp(top) != 0) {
        snprintf(message, (size_t)message_size, "%s", r.message);
        return r.kind;
    }
    advance(&r, params, in, out);
    return PY_OK;
}

/* The layout of the structs at the boundary, which compiled.py checks its ctypes
 * Structures against at load: for each struct an entry with no field name and the
 * struct's size, then an entry a field, in order, with its offset and size. */
typedef struct { const char *structure, *field; long offset, size; } PlantLayoutEntry;

#define PLANT_STR_(x) #x
#define PLANT_STR(x) PLANT_STR_(x)
#define LAYOUT_SIZE {PLANT_STR(LAYOUT_OF), "", 0, (long)sizeof(LAYOUT_OF)},
#define LAYOUT_FIELD(name) \
    {PLANT_STR(LAYOUT_OF), #name, (long)offsetof(LAYOUT_OF, name), (long)sizeof(((LAYOUT_OF *)0)->name)},
#define LAYOUT_ARRAY(name, n) LAYOUT_FIELD(name)
#define LAYOUT_STRUCT(name, type) LAYOUT_FIELD(name)

static const PlantLayoutEntry layout[] = {
#define LAYOUT_OF PlantParams
    LAYOUT_SIZE PLANT_PARAMS_FIELDS(LAYOUT_FIELD, LAYOUT_ARRAY, LAYOUT_STRUCT)
#undef LAYOUT_OF
#define LAYOUT_OF PlantStepState
    LAYOUT_SIZE PLANT_STATE_FIELDS(LAYOUT_FIELD, LAYOUT_ARRAY, LAYOUT_STRUCT)
#undef LAYOUT_OF
#define LAYOUT_OF PlantStepInputs
    LAYOUT_SIZE PLANT_STEP_INPUTS_FIELDS(LAYOUT_FIELD, LAYOUT_ARRAY, LAYOUT_STRUCT)
#undef LAYOUT_OF
#define LAYOUT_OF PlantTrueOutputs
    LAYOUT_SIZE PLANT_TRUE_OUTPUTS_FIELDS(LAYOUT_FIELD, LAYOUT_ARRAY, LAYOUT_STRUCT)
#undef LAYOUT_OF
#define LAYOUT_OF PlantStepOutputs
    LAYOUT_SIZE PLANT_STEP_OUTPUTS_FIELDS(LAYOUT_FIELD, LAYOUT_ARRAY, LAYOUT_STRUCT)
#undef LAYOUT_OF
};

/* The layout table (into ``*entries``) and its number of entries */
EXPORT int plant_layout(const PlantLayoutEntry **entries)
{
    *entries = layout;
    return (int)(sizeof layout / sizeof layout[0]);
}
#endif
