/* The pneumatic plant as a standalone C model (native_model.h's NM_MODEL): the whole of
 * simulator.py's PlantSimulator with no Python behind it, bit for bit.
 *
 * The derived constants come from derive.h (PlantModel and CompiledStep's PlantParams),
 * the integration of a step from simulator.c (included here without its ctypes entry
 * points), the sensors from sensors.h and their noise from pyrandom.h (CPython's
 * random.Random).  Around the step this file mirrors PlantSimulator: the input hold
 * (volts_to_opening, the spool's play, the valve and supply faults), the work limit
 * (limits.check_internal_steps), the position faults of _measure, the feedthrough of
 * f_ext and the initial state.  tests/test_plant_model_native.py holds it equal to the
 * Python plant.
 *
 * All of the plant's state is one PlantModelState: a call works on a copy and writes it
 * back only once it has succeeded, so a failed call leaves the state as it was (the
 * Python's rollback); only the sensors' reading after a step that succeeded works on
 * the state itself, as the Python's _measure does. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "native_model.h"

#define PLANT_STEP_NO_EXPORTS
#include "simulator.c"

#include "derive.h"
#include "plant_variables.h"
#include "pyrandom.h"
#include "sensors.h"

/* the outputs in PlantSimulator._measure's order */
enum { OUT_X_MEAS, OUT_PA_MEAS, OUT_PB_MEAS, OUT_F_LOADCELL, OUT_X, OUT_V, OUT_A, OUT_PA, OUT_PB, OUT_MDOT_A,
       OUT_MDOT_B, OUT_F_ACT, OUT_F_CONTACT, OUT_F_FRICTION, OUT_SPOOL_A, OUT_SPOOL_B, OUT_STUCK, N_OUTPUTS };

static const int OUTPUT_VR[N_OUTPUTS] = {
    PLANT_VR_x_meas, PLANT_VR_pa_meas, PLANT_VR_pb_meas, PLANT_VR_f_loadcell, PLANT_VR_x, PLANT_VR_v, PLANT_VR_a,
    PLANT_VR_pa, PLANT_VR_pb, PLANT_VR_mdot_a, PLANT_VR_mdot_b, PLANT_VR_f_act, PLANT_VR_f_contact,
    PLANT_VR_f_friction, PLANT_VR_spool_a, PLANT_VR_spool_b, PLANT_VR_stuck};

/* PlantState (state.py) with the model's constants */
typedef struct {
    PlantParams P;              /* the derived constants (CompiledStep's PlantParams) */
    PlantSensors sensors;
    double valve_hysteresis, fault_supply_time, fault_valve_a_stuck_time, fault_x_freeze_time,
        fault_x_spike_time, fault_x_spike;
    PlantStepState s;           /* t, y, spools, mode, z_cmd, h, f_ext, n_events, ps, last_rates */
    double x_frozen;            /* PlantState.x_frozen where x_frozen_set, else None */
    double x_frozen_set;
    double h_last;
    double outputs[N_OUTPUTS];  /* PlantState.outputs (stuck as 0 or 1) */
    PyRandom rng;               /* PlantState.rng */
} PlantModelState;

/* the kind of a Python exception raised in the C as the model's answer: a
 * FloatingPointError (and its subclasses TooManySteps, StepSizeUnderflow) discards the
 * step, anything else is a refusal with str() of the exception */
static int plant_raised(NmContext *ctx, const Raise *r)
{
    switch (r->kind) {
    case PY_FLOATING_POINT_ERROR:
    case PY_TOO_MANY_STEPS:
    case PY_STEP_SIZE_UNDERFLOW:
        return nm_fail(ctx, NM_DISCARD, "%s", r->message);
    case PY_OVERFLOW_ERROR:
        if (strncmp(r->message, "(34,", 4) == 0)     /* OSError-style args of float ** float */
            return nm_fail(ctx, NM_ERROR, "[Errno 34] Numerical result out of range");
        return nm_fail(ctx, NM_ERROR, "%s", r->message);
    default:
        return nm_fail(ctx, NM_ERROR, "%s", r->message);
    }
}

static void plant_write_outputs(const PlantModelState *m, NmContext *ctx)
{
    int i;
    for (i = 0; i < N_OUTPUTS; i++)
        ctx->values[OUTPUT_VR[i]] = m->outputs[i];
}

/* PlantSimulator._true_values where the step has not computed them (before the first
 * step: the acceleration from rates_now) */
static void plant_true_values(Raise *r, const PlantModelState *m, PlantTrueOutputs *o)
{
    const PlantParams *P = &m->P;
    const PlantStepState *s = &m->s;
    const double *y = s->y;
    double va, vb, v, unused, f_app, rates[PLANT_N];
    volumes(P, y[PLANT_X], &va, &vb);
    v = s->mode == PLANT_STUCK ? 0.0 : y[PLANT_V];
    chamber_rate(r, P, s->ps, s->spools[0], y[PLANT_PA], va, P->area_a * v, &unused, &o->mdot_a);
    chamber_rate(r, P, s->ps, s->spools[2], y[PLANT_PB], vb, -P->area_b * v, &unused, &o->mdot_b);
    f_app = applied_force(P, y, s->f_ext);
    o->f_contact = contact_force_magnitude(wall_force(P, y[PLANT_X], v));
    if (s->last_valid != 0.0) {
        o->a = s->last_rates[PLANT_V];
    } else {
        piston_chamber_rates(r, P, s->ps, y, s->mode, s->spools[0], s->spools[2], s->f_ext, rates);
        o->a = rates[PLANT_V];
    }
    o->x = y[PLANT_X];
    o->v = v;
    o->pa = y[PLANT_PA];
    o->pb = y[PLANT_PB];
    o->f_act = cylinder_force(P, y[PLANT_PA], y[PLANT_PB]);
    o->f_friction = friction(P, s->mode, v, f_app);
    o->spool_a = s->spools[0];
    o->spool_b = s->spools[2];
    o->stuck = s->mode == PLANT_STUCK ? 1.0 : 0.0;
}

/* PlantSimulator._measure: the sensors read the true values; the position faults */
static void plant_measure(Raise *r, PlantModelState *m, const PlantTrueOutputs *o)
{
    double truth[4], meas[4], *out = m->outputs;
    const PlantStepState *s = &m->s;
    truth[0] = o->x;
    truth[1] = o->pa;
    truth[2] = o->pb;
    truth[3] = o->f_contact;
    plant_sensors_read(r, &m->sensors, &m->rng, truth, meas);
    if (s->t >= m->fault_x_freeze_time) {              /* fault: position reading frozen */
        meas[0] = m->x_frozen_set != 0.0 ? m->x_frozen : meas[0];
        m->x_frozen = meas[0];
        m->x_frozen_set = 1.0;
    }
    if (m->fault_x_spike_time <= s->t && s->t < m->fault_x_spike_time + m->h_last)
        meas[0] += m->fault_x_spike;                    /* fault: one-step spike */
    out[OUT_X_MEAS] = meas[0];
    out[OUT_PA_MEAS] = meas[1];
    out[OUT_PB_MEAS] = meas[2];
    out[OUT_F_LOADCELL] = meas[3];
    out[OUT_X] = o->x;
    out[OUT_V] = o->v;
    out[OUT_A] = o->a;
    out[OUT_PA] = o->pa;
    out[OUT_PB] = o->pb;
    out[OUT_MDOT_A] = o->mdot_a;
    out[OUT_MDOT_B] = o->mdot_b;
    out[OUT_F_ACT] = o->f_act;
    out[OUT_F_CONTACT] = o->f_contact;
    out[OUT_F_FRICTION] = o->f_friction;
    out[OUT_SPOOL_A] = o->spool_a;
    out[OUT_SPOOL_B] = o->spool_b;
    out[OUT_STUCK] = o->stuck;
}

/* --- instantiate: PlantSimulator.__init__ ------------------------------------------ */
static int plant_instantiate_body(Raise *r, PlantModelState *state, NmContext *ctx, double h)
{
    PlantModelState m;
    PlantCalculated c;
    PlantTrueOutputs o;
    const double *v = ctx->values;
    PlantStepState *s = &m.s;
    (void)h;
    memset(&m, 0, sizeof m);
    plant_check_combination(r, v);
    plant_derive(r, v, &m.P, &c);
    plant_sensors_init(&m.sensors, v);
    pyrandom_seed(&m.rng, (uint64_t)v[PLANT_VR_noise_seed]);
    m.valve_hysteresis = v[PLANT_VR_valve_hysteresis];
    m.fault_supply_time = v[PLANT_VR_fault_supply_time];
    m.fault_valve_a_stuck_time = v[PLANT_VR_fault_valve_a_stuck_time];
    m.fault_x_freeze_time = v[PLANT_VR_fault_x_freeze_time];
    m.fault_x_spike_time = v[PLANT_VR_fault_x_spike_time];
    m.fault_x_spike = v[PLANT_VR_fault_x_spike];
    s->y[PLANT_X] = v[PLANT_VR_x0];
    s->y[PLANT_V] = v[PLANT_VR_v0];
    s->y[PLANT_PA] = v[PLANT_VR_pa0];
    s->y[PLANT_PB] = v[PLANT_VR_pb0];
    s->mode = v[PLANT_VR_v0] > 0.0 ? PLANT_SLIDE_POS : v[PLANT_VR_v0] < 0.0 ? PLANT_SLIDE_NEG
              : mode_from_rest(&m.P, applied_force(&m.P, s->y, 0.0));
    if (s->mode == PLANT_STUCK)
        s->y[PLANT_V] = 0.0;
    s->t = 0.0;
    s->h = 1e-5;
    s->f_ext = 0.0;
    s->n_events = 0.0;
    s->ps = v[PLANT_VR_p_supply];
    s->last_valid = 0.0;
    m.h_last = 0.0;
    plant_true_values(r, &m, &o);
    plant_measure(r, &m, &o);
    ctx->values[PLANT_VR_area_a] = c.area_a;
    ctx->values[PLANT_VR_area_rod] = c.area_rod;
    ctx->values[PLANT_VR_area_b] = c.area_b;
    ctx->values[PLANT_VR_flow_c1] = c.flow_c1;
    ctx->values[PLANT_VR_flow_c2] = c.flow_c2;
    ctx->values[PLANT_VR_flow_cr] = c.flow_cr;
    ctx->values[PLANT_VR_valve_leak_area] = c.valve_leak_area;
    ctx->values[PLANT_VR_valve_nominal_flow] = c.valve_nominal_flow;
    plant_write_outputs(&m, ctx);
    memcpy(state, &m, sizeof m);
    return NM_OK;
}

/* a call's body with Python's exceptions caught: ``plant_raised`` makes the model's answer */
typedef int (*PlantBody)(Raise *r, PlantModelState *state, NmContext *ctx, double h);

static int plant_try(PlantBody body, void *state, NmContext *ctx, double h)
{
    Raise r;
    jmp_buf top;
    r.handler = &top;
    r.kind = PY_OK;
    r.message[0] = '\0';
    if (setjmp(top) != 0)
        return plant_raised(ctx, &r);
    return body(&r, (PlantModelState *)state, ctx, h);
}

static int plant_instantiate(void *state, NmContext *ctx)
{
    return plant_try(plant_instantiate_body, state, ctx, 0.0);
}

/* --- advance: PlantSimulator.step ---------------------------------------------------- */

/* conventions.volts_to_opening */
static double plant_volts_to_opening(double u)
{
    double z = (u - 5.0) / 5.0;
    return z < -1.0 ? -1.0 : (z > 1.0 ? 1.0 : z);
}

/* simulator.play: the spool's hysteresis as a play of total width ``width`` */
static double plant_play(double previous, double command, double width)
{
    double half = 0.5 * width;
    if (command > previous + half)
        return command - half;
    if (command < previous - half)
        return command + half;
    return previous;
}

static int plant_advance_body(Raise *r, PlantModelState *state, NmContext *ctx, double h)
{
    PlantModelState m;
    PlantStepInputs in;
    PlantStepOutputs out;
    PlantStepState *s = &m.s;
    double n, width, z_a, z_b;
    char b[PY_FORMAT_LENGTH];
    if (!(h > 0.0))
        return nm_fail(ctx, NM_ERROR, "communication step %s s must be positive", py_repr(h, b));
    memcpy(&m, state, sizeof m);
    n = h / m.P.h_max;            /* limits.check_internal_steps: a budget sure to run out, refused now */
    if (!(n <= m.P.max_steps))
        return nm_fail(ctx, NM_DISCARD, "step of %g s needs at least %.3g internal steps of max_internal_step = "
                       "%g s; at most max_internal_steps = %lld per doStep (take shorter communication steps)",
                       h, n, m.P.h_max, (long long)m.P.max_steps);
    /* _hold_inputs: spool commands through the hysteresis, faults, f_ext */
    width = m.valve_hysteresis * 2.0;
    z_a = plant_play(s->z_cmd[0], plant_volts_to_opening(ctx->values[PLANT_VR_u_valve_a]), width);
    if (s->t >= m.fault_valve_a_stuck_time)
        z_a = s->z_cmd[0];                              /* fault: spool a stuck */
    z_b = plant_play(s->z_cmd[1], plant_volts_to_opening(ctx->values[PLANT_VR_u_valve_b]), width);
    s->z_cmd[0] = z_a;
    s->z_cmd[1] = z_b;
    if (s->t >= m.fault_supply_time)
        s->ps = m.P.p_atm;                              /* fault: supply lost */
    s->f_ext = ctx->values[PLANT_VR_f_ext];
    /* the integration (simulator.c) */
    in.state = *s;
    in.step = h;
    advance(r, &m.P, &in, &out);
    *s = out.state;
    m.h_last = h;
    /* the step has succeeded: from here on the Python's state is the new one, even if a
     * sensor's quantisation then fails (round() of an infinity), which leaves the outputs
     * of the last step and the noise drawn so far */
    memcpy(state, &m, sizeof m);
    plant_measure(r, state, &out.true_values);
    plant_write_outputs(state, ctx);
    return NM_OK;
}

static int plant_advance(void *state, NmContext *ctx, double h, double t_end)
{
    (void)t_end;
    return plant_try(plant_advance_body, state, ctx, h);
}

/* --- feedthrough: PlantSimulator.feedthrough ------------------------------------------ */
static int plant_feedthrough_body(Raise *r, PlantModelState *state, NmContext *ctx, double h)
{
    PlantModelState m;
    const PlantParams *P = &m.P;
    PlantStepState *s = &m.s;
    double f_ext = ctx->values[PLANT_VR_f_ext], v, rates[PLANT_N];
    (void)h;
    if (f_ext == state->s.f_ext) {
        /* every call that changes the state leaves the outputs computed for the current f_ext */
        plant_write_outputs(state, ctx);
        return NM_OK;
    }
    memcpy(&m, state, sizeof m);
    s->f_ext = f_ext;
    v = s->mode == PLANT_STUCK ? 0.0 : s->y[PLANT_V];
    piston_chamber_rates(r, P, s->ps, s->y, s->mode, s->spools[0], s->spools[2], s->f_ext, rates);
    m.outputs[OUT_A] = rates[PLANT_V];
    m.outputs[OUT_F_FRICTION] = friction(P, s->mode, v, applied_force(P, s->y, s->f_ext));
    memcpy(state, &m, sizeof m);
    plant_write_outputs(&m, ctx);
    return NM_OK;
}

static int plant_feedthrough(void *state, NmContext *ctx)
{
    return plant_try(plant_feedthrough_body, state, ctx, 0.0);
}

/* --- retune, watches ------------------------------------------------------------------- */
static int plant_retune(void *state, NmContext *ctx, int vr, double value)
{
    (void)state;
    (void)value;
    return nm_fail(ctx, NM_ERROR, "%s: the plant has no tunable parameters",
                   vr >= 0 && vr < PLANT_N_VARIABLES ? PLANT_VARIABLES[vr].name : "?");
}

static int plant_watches(const void *state, int vr)
{
    (void)state;
    (void)vr;
    return 0;     /* the plant judges none of its inputs itself */
}

const NmModel NM_MODEL = {
    "PneumaticPlant",
    sizeof(PlantModelState),
    PLANT_N_VARIABLES,
    PLANT_VARIABLES,
    0,
    plant_instantiate,
    plant_advance,
    plant_feedthrough,
    plant_retune,
    plant_watches,
    1,   /* atomic: each call works on a copy of the state */
};
