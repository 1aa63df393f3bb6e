/* Motion observer: mirrors motion_observer.py.  The plant model (18) driven by the force
 * demand, with an unknown acceleration d and its rate j as states, corrected by the position
 * reading with a fourfold error pole at the bandwidth. */
#ifndef CTRL_MOTION_OBSERVER_H
#define CTRL_MOTION_OBSERVER_H

#include "pymath.h"

typedef struct {
    double ts, mass, viscous, damping, l_x, l_v, l_d, l_j;
    int has_x;           /* the estimate is valid (None until the first reading) */
    double x, v, d, j;
    double drive;        /* (Fd - Ff~) / M~ of the last sample, acting to this one */
} MotionObserver;

static inline MotionObserver motion_observer(Raise *r, double bandwidth_hz, double sample_period, double mass_est,
                                             double viscous_est)
{
    MotionObserver o;
    double t = sample_period, q = py_exp(r, -2.0 * PY_PI * bandwidth_hz * t), rr = 1.0 - q;
    o.mass = mass_est;
    o.viscous = viscous_est;
    o.damping = t * viscous_est / mass_est;   /* B~ T / M~, taken implicitly */
    /* error dynamics (I - L C) A of the current estimator: a fourfold pole at q */
    o.ts = t;
    o.l_x = 1.0 - q * q * q * q;
    o.l_v = rr * rr * (11.0 * q * q + 14.0 * q + 11.0) / (6.0 * t);
    o.l_d = 2.0 * rr * rr * rr * (1.0 + q) / (t * t);
    o.l_j = rr * rr * rr * rr / (t * t * t);
    o.has_x = 0;
    o.x = o.v = o.d = o.j = 0.0;
    o.drive = 0.0;
    return o;
}

/* MotionObserver.update: the estimate at this sample from the reading x_meas; returns v */
static inline double motion_observer_update(MotionObserver *o, double x_meas)
{
    double t = o->ts, x_pred, v_pred, d_pred, innovation;
    if (!o->has_x) {
        o->x = x_meas;
        o->has_x = 1;
        return o->v;
    }
    /* (18) over one period, B~ v implicit and x by the trapezoidal rule */
    v_pred = (o->v + t * (o->drive + o->d) + 0.5 * t * t * o->j) / (1.0 + o->damping);  /* (18) */
    x_pred = o->x + 0.5 * t * (o->v + v_pred) - t * t * t / 12.0 * o->j;            /* (18) */
    d_pred = o->d + t * o->j;
    innovation = x_meas - x_pred;
    o->x = x_pred + o->l_x * innovation;
    o->v = v_pred + o->l_v * innovation;
    o->d = d_pred + o->l_d * innovation;
    o->j += o->l_j * innovation;
    return o->v;
}

/* MotionObserver.environment_force: Fe~ of (18), M~ d */
static inline double motion_observer_environment_force(const MotionObserver *o)
{
    return o->mass * o->d;                                                 /* (18) */
}

/* MotionObserver.drive_with: the model's acceleration (18) under this sample's force demand,
 * held to the next sample; returns the acceleration estimate */
static inline double motion_observer_drive_with(MotionObserver *o, double f_demand, double ff_est)
{
    o->drive = (f_demand - ff_est) / o->mass;                              /* (18) */
    return (f_demand - o->viscous * o->v - ff_est) / o->mass + o->d;       /* (18) */
}

#endif
