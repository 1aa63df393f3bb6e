/* Chamber pressure observer: mirrors pressure_observer.py.  The chamber model (6)-(7)
 * driven by the valve flow (13)-(14) the loop commanded, corrected by the sensor with a
 * double error pole at the cut-off. */
#ifndef CTRL_PRESSURE_OBSERVER_H
#define CTRL_PRESSURE_OBSERVER_H

#include "gas.h"
#include "pymath.h"

typedef struct {
    double ps, patm, ts, gain_p, gain_w;
    int delay;           /* samples from a command to the valve: 1 with the computational delay */
    int has_p;           /* the estimate p is valid (None until the first reading) */
    double p;            /* the estimate */
    double w;            /* the pressure rate the model does not know (Pa/s) */
    double rate;         /* f of (7) at the last sample */
    double gain_b;       /* b of (7) at the last sample */
    double acting;       /* the area acting during the period to the next sample */
    double waiting;      /* with a delay: the area commanded last, acting from the next sample on */
} PressureObserver;

static inline PressureObserver pressure_observer(Raise *r, double cutoff_hz, double sample_period, double p_supply,
                                                 double p_atm, int delay)
{
    PressureObserver o;
    double q = py_exp(r, -2.0 * PY_PI * cutoff_hz * sample_period);
    o.ps = p_supply;
    o.patm = p_atm;
    o.ts = sample_period;
    /* error dynamics z^2 - (2 - gp - gw) z + (1 - gp): a double pole at q */
    o.gain_p = 1.0 - q * q;
    o.gain_w = py_pow(r, 1.0 - q, 2.0);
    o.delay = delay;
    o.has_p = 0;
    o.p = 0.0;
    o.w = 0.0;
    o.rate = 0.0;
    o.gain_b = 0.0;
    o.acting = 0.0;
    o.waiting = 0.0;
    return o;
}

/* PressureObserver.update: the estimate at this sample from the reading p_meas */
static inline double pressure_observer_update(Raise *r, PressureObserver *o, const OrificeFlow *flow, double p_meas)
{
    double mdot, predicted, innovation;
    if (!o->has_p) {
        o->p = p_meas;
        o->has_p = 1;
        return o->p;
    }
    mdot = orifice_valve_mass_flow(r, flow, o->acting, o->p, o->ps, o->patm);         /* (13)-(14) */
    predicted = o->p + o->ts * (o->rate + o->gain_b * mdot + o->w);                    /* (6) */
    innovation = p_meas - predicted;
    o->p = predicted + o->gain_p * innovation;
    o->w += o->gain_w * innovation / o->ts;
    return o->p;
}

/* PressureObserver.commanded: this sample's area and the chamber's f and b of (7) */
static inline void pressure_observer_commanded(PressureObserver *o, double area, double rate, double gain_b)
{
    if (o->delay) {
        o->acting = o->waiting;
        o->waiting = area;
    } else {
        o->acting = area;
    }
    o->rate = rate;
    o->gain_b = gain_b;
}

#endif
