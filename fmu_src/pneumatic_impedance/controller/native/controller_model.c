/* The discrete-time controller in C: mirrors controller.py (ImpedanceController) over
 * filters.h, motion_observer.h, pressure_loop.h, pressure_observer.h, spool_compensation.h, reference_model.h,
 * impedance_loop.h and monitor.h (the Python modules of the same names) and the shared
 * gas.h, cylinder.h, conventions.h, limits.h and pymath.h (../../native/).  The Python
 * controller is the reference: tests/test_controller_native.py requires both to agree bit
 * for bit, outputs and messages, at every step.
 *
 * The whole state is one plain struct (CtrlState): the constants each Python object
 * derives once, its mutable state, and a copy of both from before the current instant's
 * sample (ControllerState.before_sample), to redo it where its inputs change after its
 * outputs were read (computational_delay = false).  The parameters are read from
 * ctx->values (the tunable ones may change between calls). */
#include <string.h>

#include "conventions.h"
#include "ctrl_variables.h"
#include "cylinder.h"
#include "filters.h"
#include "gas.h"
#include "impedance_loop.h"
#include "work_limits.h"
#include "monitor.h"
#include "motion_observer.h"
#include "native_model.h"
#include "pressure_loop.h"
#include "pymath.h"
#include "reference_model.h"
#include "spool_compensation.h"

/* the modes (controller.py IMPEDANCE, PRESSURE, IMPEDANCE_LOADCELL) */
enum { CTRL_IMPEDANCE = 1, CTRL_PRESSURE = 2, CTRL_IMPEDANCE_LOADCELL = 3 };
#define GRID_TOL 1e-6    /* fraction of a sample period within which a communication point is a sample instant */
#define SAFE_VOLTS VALVE_MIN_VOLTS   /* safe state: both valves fully open to exhaust */
#define N_INPUTS 9

/* the outputs of one sample (ControllerState.outputs) */
typedef struct {
    double u_valve_a, u_valve_b, fd, pad, pbd, v_est, a_est, s_a, s_b;
    int fault, force_saturated;
} CtrlOutputs;

/* everything of the Python controller but ControllerState's before_sample and sample_inputs */
typedef struct {
    /* ImpedanceController.__init__ */
    int mode, delayed, reference_model, valve_compensation;
    double ts;
    Cylinder cyl;
    OrificeFlow flow;
    SlidingModePressureLoop loops[2];
    SpoolCompensator compensators[2];
    MeasurementMonitor monitor;
    DifferentiatingFilter velocity, acceleration;
    LowPassFilter force_estimate;
    int has_observer;            /* the motion observer runs (the reference model's motion loop) */
    MotionObserver observer;
    ReferenceModel reference;
    MotionLoop motion;
    double force_lo, force_hi;   /* force_limits */
    /* ControllerState */
    long long n_samples;
    double phase;                /* time since the last sample instant, 0 on an instant */
    int sampled_now;             /* the sample of the current instant is done (direct feedthrough) */
    int has_pending;
    CtrlOutputs pending;         /* computational_delay: the outputs of the last sample, waiting */
    CtrlOutputs outputs;
    int saturation_reported, long_step_reported, late_inputs_reported, off_grid_reported, stale_inputs;
} CtrlCore;

typedef struct {
    CtrlCore now;
    int has_before;              /* before_sample is set */
    CtrlCore before;             /* the controller before the current instant's sample */
    int before_messages;         /* the number of queued messages then */
    double sample_inputs[N_INPUTS];   /* the inputs it was computed from */
} CtrlState;

static const int INPUT_VRS[N_INPUTS] = {CTRL_VR_x_meas, CTRL_VR_pa_meas, CTRL_VR_pb_meas, CTRL_VR_xd,
                                        CTRL_VR_xd_dot, CTRL_VR_xd_ddot, CTRL_VR_f_loadcell, CTRL_VR_pa_demand,
                                        CTRL_VR_pb_demand};

#define PAR(name) (ctx->values[CTRL_VR_##name])

static CtrlOutputs initial_outputs(void)
{
    CtrlOutputs o;
    o.u_valve_a = VALVE_CENTRE_VOLTS;
    o.u_valve_b = VALVE_CENTRE_VOLTS;
    o.fd = o.pad = o.pbd = o.v_est = o.a_est = o.s_a = o.s_b = 0.0;
    o.fault = 0;
    o.force_saturated = 0;
    return o;
}

static void write_outputs(const CtrlState *st, NmContext *ctx)
{
    const CtrlOutputs *o = &st->now.outputs;
    double *v = ctx->values;
    v[CTRL_VR_u_valve_a] = o->u_valve_a;
    v[CTRL_VR_u_valve_b] = o->u_valve_b;
    v[CTRL_VR_fd] = o->fd;
    v[CTRL_VR_pad] = o->pad;
    v[CTRL_VR_pbd] = o->pbd;
    v[CTRL_VR_v_est] = o->v_est;
    v[CTRL_VR_a_est] = o->a_est;
    v[CTRL_VR_s_a] = o->s_a;
    v[CTRL_VR_s_b] = o->s_b;
    v[CTRL_VR_fault] = (double)o->fault;
    v[CTRL_VR_force_saturated] = (double)o->force_saturated;
}

/* _same: equal inputs, NaN equal to NaN */
static int same_inputs(const CtrlState *st, const NmContext *ctx)
{
    int i;
    for (i = 0; i < N_INPUTS; i++) {
        double x = ctx->values[INPUT_VRS[i]], y = st->sample_inputs[i];
        if (!(x == y || (x != x && y != y)))
            return 0;
    }
    return 1;
}

/* _on_grid: the step is a whole multiple or a whole divisor of the sample period */
static int on_grid(Raise *r, double h, double ts)
{
    double n = h >= ts ? py_round(r, h / ts) : py_round(r, ts / h);
    return n >= 1 && py_abs((h >= ts ? h : ts) - n * (h >= ts ? ts : h)) <= GRID_TOL * ts;
}

static void off_grid_message(NmContext *ctx, double h, double ts)
{
    char bh[40], bt[40];
    py_fmt(bh, sizeof bh, "%.6g", h);
    py_fmt(bt, sizeof bt, "%.6g", ts);
    nm_message(ctx, "communication step %s s is neither a whole multiple nor a whole divisor of the sample "
               "period %s s: the samples fall on the controller's own grid, inside the steps, so a "
               "sample uses the measurements set at the start of its step (up to %s s old) and its "
               "valve commands change inside a step (the plant gets them at the next communication point, "
               "up to one step late): the loop's delay varies from sample to sample; take a step that "
               "divides %s s or is a whole multiple of it; reported once", bh, bt, bh, bt);
}

/* --- one sample ------------------------------------------------------------------------ */

/* _safe_state: the monitor tripped: both chambers vented, reported once */
static void safe_state(CtrlCore *c, NmContext *ctx)
{
    if (!c->outputs.fault)
        nm_message(ctx, "%s", c->monitor.message);
    c->n_samples += 1;
    c->outputs.u_valve_a = SAFE_VOLTS;
    c->outputs.u_valve_b = SAFE_VOLTS;
    c->outputs.fault = c->monitor.fault;
}

/* _force_demand: the force the impedance law asks for; *has_error and *error: the tracking
 * error xr - x (None outside the reference model); *has_feedforward and *f_feedforward: the
 * force whose rate the pressure loops feed forward (None: the demand itself); pa, pb: the
 * pressures the loops feed back; ff: the friction compensation (25)-(26) */
static double force_demand(Raise *r, CtrlCore *c, NmContext *ctx, double x, double v, double a, double pa,
                           double pb, double ff,
                           int *has_error, double *error, int *has_feedforward, double *f_feedforward)
{
    double m = PAR(m), b = PAR(b), k = PAR(k), mass_est = PAR(mass_est), viscous_est = PAR(viscous_est);
    double xd = PAR(xd), xd_dot = PAR(xd_dot), xd_ddot = PAR(xd_ddot);
    double fe, xr, vr, ar, f_model;
    *has_error = 0;
    *error = 0.0;
    *has_feedforward = 0;
    *f_feedforward = 0.0;
    if (c->mode == CTRL_IMPEDANCE_LOADCELL)
        return loadcell_impedance_force(x, v, xd, xd_dot, xd_ddot, -PAR(f_loadcell), m, b, k, mass_est,
                                        viscous_est, ff);                                        /* (3)-(4) */
    if (!c->reference_model)
        return impedance_force(x, v, a, xd, xd_dot, xd_ddot, m, b, k, mass_est, viscous_est, ff);  /* (20) as printed */
    /* the estimate closes a loop of gain mass_est / m: its cut-off scales with m / mass_est below 1 */
    low_pass_set_cutoff(r, &c->force_estimate, PAR(force_estimate_cutoff) * py_min(1.0, m / mass_est));
    fe = low_pass_update(&c->force_estimate,
                         c->has_observer ? motion_observer_environment_force(&c->observer)
                                         : environment_force(a, v, cylinder_force_of(&c->cyl, pa, pb, PAR(p_atm)),
                                                             mass_est, viscous_est, ff));  /* (18) */
    reference_model_step(&c->reference, fe, xd, xd_dot, xd_ddot, m, b, k, c->ts, &xr, &vr, &ar);  /* (19) */
    *has_error = 1;
    *error = xr - (c->has_observer ? c->observer.x : x);
    f_model = model_force(ar, vr, mass_est, viscous_est, ff);                                /* (20) */
    /* the loops feed forward the rate of what the reference motion asks for */
    *has_feedforward = 1;
    *f_feedforward = f_model + motion_loop_reference_force(&c->motion, xr, vr);
    return f_model + motion_loop_force(&c->motion, *error, vr - v);                          /* (20) */
}

/* sample: one sample period with the inputs in ctx->values */
static void sample(Raise *r, CtrlCore *c, NmContext *ctx)
{
    const Cylinder *cyl = &c->cyl;
    double x, v, a, fd = 0.0, ff = 0.0, f_demanded, pad, pbd, pa, pb, pa_ff, pb_ff, va, vb, area_a, area_b, amax;
    double z_a, z_b;
    double p_atm = PAR(p_atm), p_supply = PAR(p_supply), xc;
    int saturation = 0;
    CtrlOutputs o;
    if (c->monitor.fault || monitor_check(&c->monitor, ctx, PAR(x_meas), PAR(pa_meas), PAR(pb_meas), PAR(xd),
                                          c->outputs.u_valve_a, c->outputs.u_valve_b, c->outputs.force_saturated)) {
        safe_state(c, ctx);    /* the last sample's outputs */
        return;
    }
    x = PAR(x_meas);
    pa = pressure_loop_observe(r, &c->loops[0], &c->flow, PAR(pa_meas));
    pb = pressure_loop_observe(r, &c->loops[1], &c->flow, PAR(pb_meas));
    if (c->has_observer) {
        v = motion_observer_update(&c->observer, x);
        a = 0.0;     /* the observer's, once the demand is known */
    } else {
        v = differentiating_update(&c->velocity, x);
        a = differentiating_update(&c->acceleration, v);
    }
    if (c->mode == CTRL_PRESSURE) {
        clamp_demands(PAR(pa_demand), PAR(pb_demand), p_atm, p_supply, &pad, &pbd);
        pa_ff = pad;
        pb_ff = pbd;
    } else {
        int has_error, has_feedforward;
        double error, f_feedforward;
        ff = friction_compensation(PAR(xd_dot), PAR(fc_pos_est), PAR(fc_neg_est));           /* (25)-(26) */
        fd = force_demand(r, c, ctx, x, v, a, pa, pb, ff, &has_error, &error, &has_feedforward, &f_feedforward);
        saturation = split_within_limits(fd, PAR(psum), cyl, p_atm, p_supply, &pad, &pbd);
        pa_ff = pad;
        pb_ff = pbd;
        if (has_feedforward)
            split_within_limits(f_feedforward, PAR(psum), cyl, p_atm, p_supply, &pa_ff, &pb_ff);
        if (has_error)
            motion_loop_integrate(&c->motion, error, saturation);
    }
    f_demanded = cylinder_force_of(cyl, pad, pbd, p_atm);      /* the force of the demands: Fd after clamping */
    if (c->has_observer)                                       /* (the impedance mode only) */
        a = motion_observer_drive_with(&c->observer, f_demanded, ff);
    if (saturation && !c->saturation_reported) {
        char bf[40], bl[40], bh[40];
        c->saturation_reported = 1;
        nm_message(ctx, "force demand %s N exceeds what the supply and the piston areas give (%s .. %s N): "
                   "the actuator force saturates (output force_saturated); reported once",
                   py_fmt(bf, sizeof bf, "%.4g", fd), py_fmt(bl, sizeof bl, "%.4g", c->force_lo),
                   py_fmt(bh, sizeof bh, "%.4g", c->force_hi));
    }
    if (monitor_check_tracking(&c->monitor, PAR(pa_meas), PAR(pb_meas), pad, pbd)) {
        safe_state(c, ctx);
        return;
    }
    /* the chamber volumes (7) from a position held inside the stroke */
    xc = x < 0.0 ? 0.0 : (x > cyl->stroke ? cyl->stroke : x);
    cylinder_volumes(cyl, xc, &va, &vb);
    area_a = pressure_loop_update(r, &c->loops[0], &c->flow, pa, pad, va, cyl->area_a * v, pa_ff);
    area_b = pressure_loop_update(r, &c->loops[1], &c->flow, pb, pbd, vb, -cyl->area_b * v, pb_ff);
    amax = PAR(valve_area_max);
    z_a = area_a / amax;
    z_b = area_b / amax;
    if (c->valve_compensation) {
        z_a = spool_compensator_update(&c->compensators[0], z_a);
        z_b = spool_compensator_update(&c->compensators[1], z_b);
    }
    c->n_samples += 1;
    o.u_valve_a = opening_to_volts(z_a);
    o.u_valve_b = opening_to_volts(z_b);
    o.fd = f_demanded;
    o.pad = pad;
    o.pbd = pbd;
    o.v_est = v;
    o.a_est = a;
    o.s_a = c->loops[0].s;
    o.s_b = c->loops[1].s;
    o.fault = 0;
    o.force_saturated = saturation;
    c->outputs = o;
}

/* --- timing ---------------------------------------------------------------------------- */

/* output_at: the outputs at the current instant for the inputs in ctx->values */
static void output_at(Raise *r, CtrlState *st, NmContext *ctx)
{
    CtrlCore *c = &st->now;
    int i;
    if (c->delayed || c->phase != 0.0)
        return;
    if (c->sampled_now) {
        if (same_inputs(st, ctx))
            return;
        /* the state before the sample (a retune since then stays: the tunable parameters
         * are in ctx->values, not in the state) */
        *c = st->before;
        st->has_before = 0;
        if (ctx->messages->count > st->before_messages)   /* the redone sample reports for itself */
            ctx->messages->count = st->before_messages;
        if (c->n_samples && c->stale_inputs && !c->late_inputs_reported) {
            char bh[40];
            c->late_inputs_reported = 1;
            nm_message(ctx, "the inputs of an instant were set after its outputs had been read: with "
                       "computational_delay = false the commands read then were computed from measurements "
                       "set half a sample period (%s s) or more before the instant, and a plant "
                       "given them (as a Jacobi master gives them) can make the loop unstable (a 4 kg target rings at 19 Hz); set "
                       "computational_delay = true for such a master; reported once",
                       py_fmt(bh, sizeof bh, "%.6g", 0.5 * c->ts));
        }
    }
    st->before = *c;
    st->has_before = 1;
    st->before_messages = ctx->messages->count;
    sample(r, c, ctx);
    c->sampled_now = 1;
    for (i = 0; i < N_INPUTS; i++)
        st->sample_inputs[i] = ctx->values[INPUT_VRS[i]];
}

/* _run_sample: one sample; with computational_delay its outputs wait until the next instant */
static void run_sample(Raise *r, CtrlCore *c, NmContext *ctx)
{
    CtrlOutputs shown;
    if (!c->delayed) {
        sample(r, c, ctx);
        return;
    }
    shown = c->outputs;
    sample(r, c, ctx);
    c->pending = c->outputs;
    c->has_pending = 1;
    c->outputs = shown;
}

/* _publish: at a sample instant, the delayed outputs of the sample before it appear */
static void publish(CtrlCore *c)
{
    if (c->has_pending) {
        c->outputs = c->pending;
        c->has_pending = 0;
    }
}

/* advance: the samples of the communication step [t, t+h) with the inputs held */
static void advance_step(Raise *r, CtrlState *st, NmContext *ctx, double h)
{
    CtrlCore *c = &st->now;
    double ts = c->ts, end, whole, last, n;
    int on_instant;
    if (!(h > 0.0)) {
        char bh[PY_FORMAT_LENGTH];
        py_raise(r, PY_VALUE_ERROR, "communication step %s s must be positive", py_repr(h, bh));
    }
    check_samples(r, h, ts, c->phase);       /* bounded work per call, refused before any change */
    if (c->phase == 0.0) {                    /* t is a sample instant */
        if (c->sampled_now && !same_inputs(st, ctx))
            output_at(r, st, ctx);            /* its inputs changed after its outputs were read */
        if (!c->sampled_now)
            run_sample(r, c, ctx);
    }
    if (h > ts * (1.0 + GRID_TOL) && !c->long_step_reported) {
        char bh[40], bt[40];
        c->long_step_reported = 1;
        py_fmt(bt, sizeof bt, "%.6g", ts);
        nm_message(ctx, "communication step %s s is longer than the sample period %s s: the "
                   "samples inside a step run on measurements held from its start (stale), which can make "
                   "the loop unstable (the Fig. 7 set holds at 3 ms and is unstable at 4 ms with a 1 ms sample); exchange the "
                   "measurements at least every %s s (communication step <= sample_period); "
                   "reported once", py_fmt(bh, sizeof bh, "%.6g", h), bt, bt);
    }
    if (!c->off_grid_reported && !on_grid(r, h, ts)) {
        c->off_grid_reported = 1;
        off_grid_message(ctx, h, ts);
    }
    end = (c->phase + h) / ts;                /* the step's end, in periods after the last instant */
    whole = py_round(r, end);
    on_instant = whole >= 1 && py_abs(end - whole) <= GRID_TOL;
    last = on_instant ? whole : py_floor(r, end);
    for (n = on_instant ? last - 1 : last; n > 0; n -= 1) {   /* the instants strictly inside the step */
        publish(c);
        run_sample(r, c, ctx);
    }
    if (on_instant)
        publish(c);
    c->phase = on_instant ? 0.0 : (end - last) * ts;
    if (on_instant)
        c->stale_inputs = h >= 0.5 * ts * (1.0 - GRID_TOL);
    c->sampled_now = 0;
    st->has_before = 0;
}

/* --- the model (native_model.h) ---------------------------------------------------------- */

static void instantiate_state(Raise *r, CtrlState *st, NmContext *ctx)
{
    CtrlCore *c = &st->now;
    double ts = PAR(sample_period), rt;
    int i;
    char b1[40], b2[40];
    memset(st, 0, sizeof *st);
    /* check_combination */
    if (PAR(p_supply) <= PAR(p_atm))
        py_raise(r, PY_VALUE_ERROR, "p_supply = %s Pa must exceed p_atm = %s Pa", py_fmt(b1, sizeof b1, "%g", PAR(p_supply)),
                 py_fmt(b2, sizeof b2, "%g", PAR(p_atm)));
    c->mode = (int)PAR(mode);
    c->delayed = PAR(computational_delay) != 0.0;
    c->reference_model = PAR(reference_model) != 0.0;
    c->valve_compensation = PAR(valve_compensation) != 0.0;
    c->ts = ts;
    c->cyl = cylinder_of(r, PAR(bore), PAR(rod_diameter), PAR(stroke), PAR(dead_volume_a), PAR(dead_volume_b));
    if (c->cyl.area_b <= 0.0)
        py_raise(r, PY_VALUE_ERROR, "rod_diameter = %s m must be smaller than bore = %s m",
                 py_fmt(b1, sizeof b1, "%g", PAR(rod_diameter)), py_fmt(b2, sizeof b2, "%g", PAR(bore)));
    c->flow = orifice_flow(r, PAR(kappa), PAR(gas_r), PAR(gas_temperature), PAR(flow_linear_ratio));
    rt = PAR(gas_r) * PAR(gas_temperature);
    for (i = 0; i < 2; i++)
        c->loops[i] = sliding_mode_pressure_loop(r, PAR(p_supply), PAR(p_atm), rt, PAR(r_poly), PAR(lam), PAR(K),
                                                 PAR(boundary_layer_pole), PAR(valve_area_max), ts,
                                                 PAR(demand_rate_cutoff), PAR(pressure_observer_cutoff), c->delayed);
    if (c->valve_compensation)
        for (i = 0; i < 2; i++)
            c->compensators[i] = spool_compensator(r, PAR(valve_frequency_est), PAR(valve_damping_est),
                                                   PAR(valve_compensation_frequency), ts);
    measurement_monitor(r, &c->monitor, PAR(monitor_on) != 0.0, PAR(monitor_x_margin), PAR(stroke), PAR(p_atm),
                        PAR(p_supply), PAR(frozen_timeout), PAR(frozen_motion), ts, PAR(tracking_fault_pressure),
                        PAR(tracking_fault_timeout), &c->cyl, PAR(fc_pos_est), PAR(fc_neg_est),
                        PAR(oscillation_amplitude), PAR(oscillation_time), PAR(valve_frequency_est),
                        PAR(vent_on_oscillation) != 0.0);
    c->velocity = differentiating_filter(r, PAR(velocity_cutoff), ts);
    c->acceleration = differentiating_filter(r, PAR(acceleration_cutoff), ts);
    c->force_estimate = low_pass_filter(r, PAR(force_estimate_cutoff), ts);
    c->has_observer = c->mode == CTRL_IMPEDANCE && c->reference_model && PAR(motion_observer_bandwidth) > 0.0;
    if (c->has_observer)
        c->observer = motion_observer(r, PAR(motion_observer_bandwidth), ts, PAR(mass_est), PAR(viscous_est));
    c->reference = reference_model();
    c->motion = motion_loop(r, PAR(tracking_bandwidth), PAR(mass_est), ts);
    force_range(&c->cyl, PAR(p_atm), PAR(p_supply), &c->force_lo, &c->force_hi);
    c->outputs = initial_outputs();
    c->pending = initial_outputs();
}

/* run one of the calls above with Python's exceptions caught: FloatingPointError is
 * NM_DISCARD (the layer restores the state), any other NM_ERROR */
#define CTRL_TRY(call)                                                                      \
    do {                                                                                    \
        Raise r;                                                                            \
        jmp_buf top;                                                                        \
        r.handler = &top;                                                                   \
        r.kind = PY_OK;                                                                     \
        r.message[0] = '\0';                                                                \
        if (setjmp(top) != 0) {                                                             \
            write_outputs(st, ctx);                                                         \
            return nm_fail(ctx, r.kind == PY_FLOATING_POINT_ERROR ? NM_DISCARD : NM_ERROR,  \
                           "%s", r.message);                                                \
        }                                                                                   \
        call;                                                                               \
        write_outputs(st, ctx);                                                             \
        return NM_OK;                                                                       \
    } while (0)

static int ctrl_instantiate(void *state, NmContext *ctx)
{
    CtrlState *st = state;
    CTRL_TRY(instantiate_state(&r, st, ctx));
}

static int ctrl_advance(void *state, NmContext *ctx, double h, double t_end)
{
    CtrlState *st = state;
    (void)t_end;
    CTRL_TRY(advance_step(&r, st, ctx, h));
}

static int ctrl_feedthrough(void *state, NmContext *ctx)
{
    CtrlState *st = state;
    CTRL_TRY(output_at(&r, st, ctx));
}

/* retune: the tunable parameters are read from ctx->values at each sample; nothing is
 * derived from them once, so only the name is checked here (KeyError otherwise) */
static int ctrl_retune(void *state, NmContext *ctx, int vr, double value)
{
    char names[256];
    size_t n = 0;
    int i;
    (void)state;
    (void)value;
    if (vr >= 0 && vr < CTRL_N_VARIABLES && CTRL_VARIABLES[vr].causality == NM_PARAMETER
        && CTRL_VARIABLES[vr].variability == NM_TUNABLE)
        return NM_OK;
    names[0] = '\0';
    for (i = 0; i < CTRL_N_VARIABLES; i++)     /* TUNABLE, in the order of the declarations */
        if (CTRL_VARIABLES[i].causality == NM_PARAMETER && CTRL_VARIABLES[i].variability == NM_TUNABLE && n < sizeof names)
            n += (size_t)snprintf(names + n, sizeof names - n, "%s%s", n ? ", " : "", CTRL_VARIABLES[i].name);
    return nm_fail(ctx, NM_ERROR, "%s is not tunable; tunable: %s",
                   vr >= 0 && vr < CTRL_N_VARIABLES ? CTRL_VARIABLES[vr].name : "?", names);
}

/* watched_inputs: the measurements the monitor judges, where it is on */
static int ctrl_watches(const void *state, int vr)
{
    const CtrlState *st = state;
    return st->now.monitor.on && (vr == CTRL_VR_x_meas || vr == CTRL_VR_pa_meas || vr == CTRL_VR_pb_meas);
}

const NmModel NM_MODEL = {
    "ImpedanceController", sizeof(CtrlState), CTRL_N_VARIABLES, CTRL_VARIABLES, 0,
    ctrl_instantiate, ctrl_advance, ctrl_feedthrough, ctrl_retune, ctrl_watches,
    1,   /* atomic: a FloatingPointError only from check_samples, before any change */
};
