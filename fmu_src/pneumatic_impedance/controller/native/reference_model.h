/* The target impedance (19) as a reference model, and the motion loop that tracks it:
 * mirrors reference_model.py. */
#ifndef CTRL_REFERENCE_MODEL_H
#define CTRL_REFERENCE_MODEL_H

#include "pymath.h"

/* ReferenceModel: x_r of (19) driven by a force, stepped by the trapezoidal rule */
typedef struct {
    int started;         /* x is valid (None: takes the reference's first point) */
    double x, v, a;
} ReferenceModel;

static inline ReferenceModel reference_model(void)
{
    ReferenceModel m;
    m.started = 0;
    m.x = m.v = m.a = 0.0;
    return m;
}

/* ReferenceModel.step: advance by h with fe held; (xr, xr', xr'') */
static inline void reference_model_step(ReferenceModel *s, double fe, double xd, double xd_dot, double xd_ddot,
                                        double m, double b, double k, double h, double *xr, double *vr, double *ar)
{
    double x0, v0, a0, drive, v_pred, x_pred, a1, v1;
    if (!s->started) {
        s->x = xd;
        s->v = xd_dot;
        s->a = xd_ddot;
        s->started = 1;
    }
    x0 = s->x;
    v0 = s->v;
    a0 = s->a;
    /* m a1 = fe + m xd'' + b (xd' - v1) + k (xd - x1)                              (19)
     * v1 = v0 + h/2 (a0 + a1),  x1 = x0 + h/2 (v0 + v1)          (trapezoidal rule) */
    drive = fe + m * xd_ddot + b * xd_dot + k * xd;
    v_pred = v0 + 0.5 * h * a0;
    x_pred = x0 + h * v0 + 0.25 * h * h * a0;
    a1 = (drive - b * v_pred - k * x_pred) / (m + 0.5 * b * h + 0.25 * k * h * h);
    v1 = v_pred + 0.5 * h * a1;
    s->x = x0 + 0.5 * h * (v0 + v1);
    s->v = v1;
    s->a = a1;
    *xr = s->x;
    *vr = s->v;
    *ar = s->a;
}

/* MotionLoop: PID on xr - x with three real closed-loop poles at the bandwidth */
typedef struct {
    double kp, kd, ki, ts, integral;
} MotionLoop;

static inline MotionLoop motion_loop(Raise *r, double bandwidth_hz, double mass_est, double sample_period)
{
    MotionLoop l;
    double w = 2.0 * PY_PI * bandwidth_hz;
    l.kp = 3.0 * w * w * mass_est;
    l.kd = 3.0 * w * mass_est;
    l.ki = py_pow(r, w, 3.0) * mass_est;
    l.ts = sample_period;
    l.integral = 0.0;
    return l;
}

/* MotionLoop.force: the feedback force for the error e = xr - x and its rate */
static inline double motion_loop_force(const MotionLoop *l, double e, double e_dot)
{
    return l->kp * e + l->kd * e_dot + l->ki * (l->integral + e * l->ts);
}

/* MotionLoop.reference_force: the part of the force the reference motion alone gives */
static inline double motion_loop_reference_force(const MotionLoop *l, double xr, double vr)
{
    return l->kp * xr + l->kd * vr;
}

/* MotionLoop.integrate: anti-windup against a force saturated the way e pushes */
static inline void motion_loop_integrate(MotionLoop *l, double e, int saturation)
{
    if (saturation == 0 || (saturation > 0) != (e > 0.0))
        l->integral += e * l->ts;
}

#endif
