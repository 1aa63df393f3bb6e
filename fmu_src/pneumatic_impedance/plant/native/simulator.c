/* The plant's doStep in C: mirrors simulator.py (PlantSimulator._integrate and the true
 * outputs of _measure) over dynamics.h, spool.h, gas.h, cylinder.h and ode.h, which
 * mirror the Python modules of the same names.  The Python plant is the reference:
 * tests/test_plant_native.py requires both to agree bit for bit.
 *
 * The caller (compiled.py) applies the spool hysteresis and the faults first and reads the
 * sensors after; it passes the state in ``io`` (layout: IO_* below) and
 * gets it back advanced, or untouched with an exception kind (PY_*) and its message. */
#include "dynamics.h"
#include "ode.h"
#include "params.h"
#include "pymath.h"
#include "spool.h"
#include "system.h"

#define EXPORT __attribute__((visibility("default")))

enum {
    IO_T = 0, IO_Y = 1, IO_SPOOLS = 5, IO_MODE = 9, IO_Z_CMD = 10, IO_H = 12, IO_F_EXT = 13,
    IO_N_EVENTS = 14, IO_PS = 15, IO_LAST_VALID = 16, IO_LAST_RATES = 17, IO_LAST_MODE = 21,
    IO_LAST_F_EXT = 22, IO_LAST_PS = 23, IO_STEP = 24,
    /* true outputs, in simulator.py's order */
    IO_OUT = 25, IO_SIZE = IO_OUT + 13
};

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

static void advance(Raise *r, const PlantParams *P, double *io)
{
    struct System s;
    StepBudget budget;
    OdeResult res;
    double y[PLANT_N], last[PLANT_N], *dydt = NULL, t = io[IO_T], h = io[IO_H], t_end, tau;
    double za = io[IO_SPOOLS], zda = io[IO_SPOOLS + 1], zb = io[IO_SPOOLS + 2], zdb = io[IO_SPOOLS + 3];
    double spools[4], n_events = io[IO_N_EVENTS], *out = io + IO_OUT, va, vb, v, f_app, unused;
    double mdot_a, mdot_b;
    int i;
    for (i = 0; i < PLANT_N; i++) y[i] = io[IO_Y + i];
    s.P = P;
    s.ps = io[IO_PS];
    s.f_ext = io[IO_F_EXT];
    s.mode = io[IO_MODE];
    if (s.mode == PLANT_STUCK || y[PLANT_V] == 0.0)
        /* inputs jump at communication points: a piston at rest may break away now */
        s.mode = mode_from_rest(P, applied_force(P, y, s.f_ext));
    /* f at the start: the last step's final stage, where nothing it depends on has changed */
    if (io[IO_LAST_VALID] != 0.0 && io[IO_LAST_MODE] == s.mode && io[IO_LAST_F_EXT] == s.f_ext
        && io[IO_LAST_PS] == s.ps) {
        for (i = 0; i < PLANT_N; i++) last[i] = io[IO_LAST_RATES + i];
        dydt = last;
    }
    t_end = t + io[IO_STEP];
    s.t0 = t;
    s.a = spool_held(P, za, zda, io[IO_Z_CMD]);
    s.b = spool_held(P, zb, zdb, io[IO_Z_CMD + 1]);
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
    spool_response(r, P, za, zda, io[IO_Z_CMD], tau, &spools[0], &spools[1]);
    spool_response(r, P, zb, zdb, io[IO_Z_CMD + 1], tau, &spools[2], &spools[3]);
    if (!(P->p_atm * 1e-3 < y[PLANT_PA] && y[PLANT_PA] < P->p_max && P->p_atm * 1e-3 < y[PLANT_PB] && y[PLANT_PB] < P->p_max)) {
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
    /* success: nothing can fail any more; write the new state */
    io[IO_T] = t;
    for (i = 0; i < PLANT_N; i++) io[IO_Y + i] = y[i];
    for (i = 0; i < 4; i++) io[IO_SPOOLS + i] = spools[i];
    io[IO_MODE] = s.mode;
    io[IO_H] = h;
    io[IO_N_EVENTS] = n_events;
    io[IO_LAST_VALID] = 1.0;
    for (i = 0; i < PLANT_N; i++) io[IO_LAST_RATES + i] = res.dydt[i];
    io[IO_LAST_MODE] = s.mode;
    io[IO_LAST_F_EXT] = s.f_ext;
    io[IO_LAST_PS] = s.ps;
    out[0] = y[PLANT_X];
    out[1] = v;
    out[2] = res.dydt[1];                                   /* a */
    out[3] = y[PLANT_PA];
    out[4] = y[PLANT_PB];
    out[5] = mdot_a;
    out[6] = mdot_b;
    out[7] = cylinder_force(P, y[PLANT_PA], y[PLANT_PB]);               /* f_act */
    out[8] = contact_force_magnitude(wall_force(P, y[PLANT_X], v));
    out[9] = friction(P, s.mode, v, f_app);
    out[10] = spools[0];
    out[11] = spools[2];
    out[12] = s.mode == PLANT_STUCK ? 1.0 : 0.0;
}

/* One communication step: returns PY_OK with ``io`` advanced, or the kind of exception
 * Python would raise with its message in ``message``, ``io`` left as it was. */
EXPORT int plant_step(const double *params, double *io, char *message, int message_size)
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
    advance(&r, (const PlantParams *)params, io);
    return PY_OK;
}

/* Layout checks for the caller */
EXPORT int plant_n_params(void) { return PLANT_N_PARAMS; }
EXPORT int plant_io_size(void) { return IO_SIZE; }
