/* Plausibility monitor of the controller's measurements and commands, and its safe state:
 * mirrors monitor.py (MeasurementMonitor).  A trip latches; its reason is kept as the text
 * Python keeps (``message``), in the state. */
#ifndef CTRL_MONITOR_H
#define CTRL_MONITOR_H

#include "cylinder.h"
#include "native_model.h"
#include "pymath.h"

enum { MON_OK = 0, MON_NOT_FINITE = 1, MON_OUT_OF_RANGE = 2, MON_FROZEN = 3, MON_TRACKING_LOST = 4,
       MON_OSCILLATION = 5 };
#define MON_MIN_REVERSALS 4   /* reversals (two periods) an oscillation needs besides its duration */
#define MON_MESSAGE_LENGTH 640

/* one valve's reversal count (monitor.py _valves[i]: direction, extreme, run start,
 * reversals, and the lowest value before the first swing; None where has_* is 0) */
typedef struct {
    int direction;
    int has_extreme;
    double extreme, lowest;
    int has_run_start;
    long long run_start, reversals;
} MonitorValve;

typedef struct {
    int on;
    double x_lo, x_hi, p_lo, p_hi;
    double timeout, motion, ts, track_dp, track_timeout;
    Cylinder cyl;
    double p_atm, friction_pos, friction_neg, swing, swing_time, spool_gain;
    int vent_on_oscillation;
    int spool_set[2][2];        /* _spool: the commands as the spool follows them */
    double spool[2][2];
    int fault;
    char message[MON_MESSAGE_LENGTH];
    int has_last;               /* _last_x, _last_xd, _last_p are set (together) */
    double last_x, last_xd, last_pa, last_pb;
    double frozen_for;
    double xd_at_freeze;
    int p_alive;                /* a pressure reading changed since the stall began */
    long long off_demand_for[2];
    long long n;                /* samples checked */
    MonitorValve valves[2];
    int has_last_reversal[2];
    long long last_reversal[2];
    int oscillation_reported;
} MeasurementMonitor;

/* MeasurementMonitor.__init__ from the controller's parameters */
static inline void measurement_monitor(Raise *r, MeasurementMonitor *m, int on, double margin, double stroke,
                                       double p_atm, double p_supply, double frozen_timeout, double frozen_motion,
                                       double ts, double track_dp, double track_timeout, const Cylinder *cyl,
                                       double fc_pos_est, double fc_neg_est, double swing, double swing_time,
                                       double valve_frequency_est, int vent_on_oscillation)
{
    memset(m, 0, sizeof *m);
    m->on = on;
    m->x_lo = -margin;
    m->x_hi = stroke + margin;
    m->p_lo = 0.5 * p_atm;
    m->p_hi = 1.2 * p_supply;
    m->timeout = frozen_timeout;
    m->motion = frozen_motion;
    m->ts = ts;
    m->track_dp = track_dp;
    m->track_timeout = track_timeout;
    m->cyl = *cyl;
    m->p_atm = p_atm;
    m->friction_pos = fc_pos_est;
    m->friction_neg = fc_neg_est;
    m->swing = swing;
    m->swing_time = swing_time;
    /* the commands as the spool follows them: two first-order lags at its bandwidth */
    m->spool_gain = 1.0 - py_exp(r, -2.0 * PY_PI * valve_frequency_est * ts);
    m->vent_on_oscillation = vent_on_oscillation;
    m->fault = MON_OK;
    m->message[0] = '\0';
}

/* MeasurementMonitor._trip */
static inline int monitor_trip(MeasurementMonitor *m, int code, const char *detail)
{
    static const char *const reasons[] = {"", "not finite", "outside its plausible range", "frozen",
                                          "pressure tracking lost", "valve commands oscillating"};
    const char *kind = code == MON_TRACKING_LOST ? "control lost"
                       : code == MON_OSCILLATION ? "control unstable" : "implausible measurement";
    m->fault = code;
    snprintf(m->message, sizeof m->message,
             "%s (%s): %s; safe state: both chambers vented (valves at 0 V), latched", kind, reasons[code], detail);
    return code;
}

/* MeasurementMonitor._trip_implausible: trip on the first measurement not finite or out of range */
static inline int monitor_trip_implausible(MeasurementMonitor *m, double x, double pa, double pb)
{
    static const char *const names[] = {"x_meas", "pa_meas", "pb_meas"};
    double values[3], los[3], his[3];
    char detail[256], bv[PY_FORMAT_LENGTH], bl[40], bh[40];
    int i;
    values[0] = x;
    values[1] = pa;
    values[2] = pb;
    los[0] = m->x_lo;
    his[0] = m->x_hi;
    los[1] = los[2] = m->p_lo;
    his[1] = his[2] = m->p_hi;
    for (i = 0; i < 3; i++) {
        double value = values[i];
        if (!isfinite(value)) {
            snprintf(detail, sizeof detail, "%s = %s", names[i], py_repr(value, bv));
            return monitor_trip(m, MON_NOT_FINITE, detail);
        }
        if (!(los[i] <= value && value <= his[i])) {
            snprintf(detail, sizeof detail, "%s = %s outside [%s, %s]", names[i], py_fmt(bv, sizeof bv, "%.6g", value),
                     py_fmt(bl, sizeof bl, "%.6g", los[i]), py_fmt(bh, sizeof bh, "%.6g", his[i]));
            return monitor_trip(m, MON_OUT_OF_RANGE, detail);
        }
    }
    return m->fault;   /* not reached: a measurement outside its range is found again above */
}

/* MeasurementMonitor._stall_explained */
static inline int monitor_stall_explained(const MeasurementMonitor *m, double travel, double force, int saturation)
{
    int d;
    if (travel == 0.0 || !m->p_alive)
        return 0;
    d = travel > 0.0 ? 1 : -1;
    if (saturation == d)
        return 1;
    return d * force > (d > 0 ? m->friction_pos : m->friction_neg);
}

/* MeasurementMonitor._check_oscillation: count the reversals; 1 if a sustained oscillation
 * trips the monitor (a warning into ctx's messages where it only warns) */
static inline int monitor_check_oscillation(MeasurementMonitor *m, NmContext *ctx, double ua, double ub)
{
    double g = m->spool_gain, commands[2];
    int i, j;
    if (m->oscillation_reported)
        return 0;
    commands[0] = ua;
    commands[1] = ub;
    for (i = 0; i < 2; i++) {
        double u = commands[i], extreme, lasted;
        MonitorValve *v = &m->valves[i];
        int direction;
        for (j = 0; j < 2; j++) {
            m->spool[i][j] = !m->spool_set[i][j] ? u : m->spool[i][j] + g * (u - m->spool[i][j]);
            m->spool_set[i][j] = 1;
            u = m->spool[i][j];
        }
        direction = v->direction;
        extreme = v->extreme;
        if (!v->has_extreme) {
            v->extreme = v->lowest = u;      /* until a first swing: the highest and lowest value */
            v->has_extreme = 1;
            continue;
        }
        if (direction == 0) {
            v->extreme = py_max(extreme, u);
            v->lowest = py_min(v->lowest, u);
            if (v->extreme - v->lowest > m->swing) {   /* the first swing sets the direction */
                v->direction = u == v->extreme ? 1 : -1;
                v->extreme = u;
            }
            continue;
        }
        if ((direction > 0 && u >= extreme) || (direction < 0 && u <= extreme)) {
            v->extreme = u;                  /* further the same way: a new extreme */
            continue;
        }
        if (py_abs(u - extreme) <= m->swing)
            continue;
        v->direction = -direction;           /* a reversal: swung back by more than the amplitude */
        v->extreme = u;
        if (!m->has_last_reversal[i] || (double)(m->n - m->last_reversal[i]) * m->ts > 0.5 * m->swing_time) {
            v->run_start = m->n;             /* too long since the last one: a new run */
            v->has_run_start = 1;
            v->reversals = 0;
        }
        v->reversals += 1;
        m->last_reversal[i] = m->n;
        m->has_last_reversal[i] = 1;
        lasted = (double)(m->n - v->run_start) * m->ts;
        if (v->reversals >= MON_MIN_REVERSALS && lasted > m->swing_time && !m->oscillation_reported) {
            char detail[300], bs[40], bl[40];
            m->oscillation_reported = 1;
            snprintf(detail, sizeof detail,
                     "u_valve_%c reversed %lld times by more than %s V within %s s (a sustained valve "
                     "oscillation: the loop is unstable or marginal)", "ab"[i], v->reversals,
                     py_fmt(bs, sizeof bs, "%.3g", m->swing), py_fmt(bl, sizeof bl, "%.3g", lasted));
            if (m->vent_on_oscillation) {
                monitor_trip(m, MON_OSCILLATION, detail);
                return 1;
            }
            nm_message(ctx, "%s; vent_on_oscillation = false: warning only, reported once", detail);
        }
    }
    return 0;
}

/* MeasurementMonitor.check: one sample's inputs and the outputs of the sample before (their
 * valve commands and force saturation); returns the (latched) fault code */
static inline int monitor_check(MeasurementMonitor *m, NmContext *ctx, double x, double pa, double pb, double xd,
                                double last_ua, double last_ub, int last_saturated)
{
    if (!m->on || m->fault != MON_OK)
        return m->fault;
    if (!(m->x_lo <= x && x <= m->x_hi && m->p_lo <= pa && pa <= m->p_hi && m->p_lo <= pb && pb <= m->p_hi))
        return monitor_trip_implausible(m, x, pa, pb);     /* NaN fails too */
    m->n += 1;
    if (monitor_check_oscillation(m, ctx, last_ua, last_ub))
        return m->fault;
    if (!m->has_last || x != m->last_x) {
        m->frozen_for = 0.0;
        m->xd_at_freeze = xd;
        m->p_alive = 0;
    } else {
        m->p_alive = m->p_alive || pa != m->last_pa || pb != m->last_pb;
        if (xd != m->last_xd) {      /* frozen position while the reference moves */
            double travel = xd - m->xd_at_freeze;
            double force = cylinder_force_of(&m->cyl, pa, pb, m->p_atm);
            if (!monitor_stall_explained(m, travel, force, last_saturated))
                m->frozen_for += m->ts;
            if (m->frozen_for > m->timeout && py_abs(travel) > m->motion) {
                char why[160], detail[400], bx[40], bf[40], bt[40], bfo[40];
                if (m->p_alive)
                    snprintf(why, sizeof why, "actuator force %s N not pressing beyond friction in the direction "
                             "of travel", py_fmt(bfo, sizeof bfo, "%.3g", force));
                else
                    snprintf(why, sizeof why, "pressure readings frozen too");
                snprintf(detail, sizeof detail, "x_meas = %s m unchanged during %s s of reference motion (%s mm), %s",
                         py_fmt(bx, sizeof bx, "%.6g", x), py_fmt(bf, sizeof bf, "%.3g", m->frozen_for),
                         py_fmt(bt, sizeof bt, "%.3g", py_abs(travel) * 1e3), why);
                return monitor_trip(m, MON_FROZEN, detail);
            }
        } else {
            m->xd_at_freeze = xd;    /* reference at rest: nothing to compare with */
        }
    }
    m->last_x = x;
    m->last_xd = xd;
    m->last_pa = pa;
    m->last_pb = pb;
    m->has_last = 1;
    return MON_OK;
}

/* MeasurementMonitor.check_tracking: one sample's chamber pressures and their demands */
static inline int monitor_check_tracking(MeasurementMonitor *m, double pa, double pb, double pad, double pbd)
{
    double ps[2], pds[2], dp = m->track_dp, ts = m->ts;
    int i;
    if (!m->on || m->fault != MON_OK)
        return m->fault;
    ps[0] = pa;
    ps[1] = pb;
    pds[0] = pad;
    pds[1] = pbd;
    for (i = 0; i < 2; i++) {
        long long *off = &m->off_demand_for[i];
        *off = py_abs(ps[i] - pds[i]) > dp ? *off + 1 : 0;
        if ((double)*off * ts > m->track_timeout) {
            char detail[300], bp[40], bdp[40], bpd[40], bt[40];
            snprintf(detail, sizeof detail, "p%c_meas = %s Pa stayed more than %s Pa from its demand %s Pa for %s s "
                     "(stuck valve, lost supply or a leak)", "ab"[i], py_fmt(bp, sizeof bp, "%.6g", ps[i]),
                     py_fmt(bdp, sizeof bdp, "%.6g", dp), py_fmt(bpd, sizeof bpd, "%.6g", pds[i]),
                     py_fmt(bt, sizeof bt, "%.3g", (double)*off * ts));
            return monitor_trip(m, MON_TRACKING_LOST, detail);
        }
    }
    return MON_OK;
}

#endif
