/* Inner loop: sliding-mode pressure control of one chamber, eqs. (7)-(12), inverted through
 * the valve flow model (13)-(17): mirrors pressure_loop.py. */
#ifndef CTRL_PRESSURE_LOOP_H
#define CTRL_PRESSURE_LOOP_H

#include "filters.h"
#include "gas.h"
#include "pressure_observer.h"
#include "pymath.h"

/* invert_flow: signed effective area that passes the mass flow u into a chamber at p,
 * eq. (17), saturated at +-area_max; *saturated as Python's second value */
static inline double invert_flow(Raise *r, double u, double p, const OrificeFlow *flow, double p_supply,
                                 double p_atm, double area_max, int *saturated)
{
    double psi, area;
    if (u >= 0.0)
        psi = orifice_psi(r, flow, p_supply, p);      /* (17), A >= 0: supply -> chamber */
    else
        psi = orifice_psi(r, flow, p, p_atm);         /* (17), A < 0: chamber -> exhaust */
    if (psi <= 0.0) {
        *saturated = u != 0.0;
        return 0.0;
    }
    area = u / psi;
    if (area > area_max) {
        *saturated = 1;
        return area_max;
    }
    if (area < -area_max) {
        *saturated = 1;
        return -area_max;
    }
    *saturated = 0;
    return area;
}

/* SlidingModePressureLoop: one chamber */
typedef struct {
    double ps, patm, rt, r, lam, k_switch, pole, phi, area_max, ts;
    DifferentiatingFilter demand_rate;
    int has_observer;
    PressureObserver observer;
    double i1;   /* integral of e */
    double i2;   /* double integral of e */
    double s;
} SlidingModePressureLoop;

static inline SlidingModePressureLoop sliding_mode_pressure_loop(
    Raise *r, double p_supply, double p_atm, double rt, double r_poly, double lam, double k_switch,
    double boundary_layer_pole, double area_max, double sample_period, double demand_rate_cutoff,
    double observer_cutoff, int command_delay)
{
    SlidingModePressureLoop l;
    l.ps = p_supply;
    l.patm = p_atm;
    l.rt = rt;
    l.r = r_poly;
    l.lam = lam;
    l.k_switch = k_switch;
    l.pole = boundary_layer_pole;
    l.phi = 0.0;
    l.area_max = area_max;
    l.ts = sample_period;
    l.demand_rate = differentiating_filter(r, demand_rate_cutoff, sample_period);
    l.has_observer = observer_cutoff > 0.0;
    if (l.has_observer)
        l.observer = pressure_observer(r, observer_cutoff, sample_period, p_supply, p_atm, command_delay);
    else
        memset(&l.observer, 0, sizeof l.observer);
    l.i1 = 0.0;
    l.i2 = 0.0;
    l.s = 0.0;
    return l;
}

/* SlidingModePressureLoop.sat: sgn(s) smoothed to s/phi inside the boundary layer */
static inline double pressure_loop_sat(const SlidingModePressureLoop *l, double s)
{
    double q;
    if (l->phi <= 0.0)
        return 0.0;
    q = s / l->phi;
    return q < -1.0 ? -1.0 : (q > 1.0 ? 1.0 : q);
}

/* SlidingModePressureLoop.observe: the pressure this sample feeds back, the observer's
 * estimate from the reading (or the reading itself where the observer is off) */
static inline double pressure_loop_observe(Raise *r, SlidingModePressureLoop *l, const OrificeFlow *flow,
                                           double p_meas)
{
    return l->has_observer ? pressure_observer_update(r, &l->observer, flow, p_meas) : p_meas;
}

/* SlidingModePressureLoop.update: the observed pressure, demand, volume and its rate -> area;
 * Pd' of (12) is the rate of p_feedforward */
static inline double pressure_loop_update(Raise *r, SlidingModePressureLoop *l, const OrificeFlow *flow, double p,
                                          double p_demand, double volume, double dvolume, double p_feedforward)
{
    double lam = l->lam, ts = l->ts, pd_dot, f, b, e, i1, i2, u, area;
    int saturated;
    pd_dot = differentiating_update(&l->demand_rate, p_feedforward);
    f = -l->r * p * dvolume / volume;                        /* (7) f = -r P V'/V */
    b = l->r * l->rt / volume;                               /* (7) b = r R T / V */
    /* a layer scheduled with the chamber volume, phi = K b / pole, keeps the layer's pole */
    l->phi = l->k_switch * b / l->pole;
    e = p - p_demand;                                        /* e = P - Pd */
    i1 = l->i1 + e * ts;
    i2 = l->i2 + i1 * ts;
    l->s = e + 2.0 * lam * i1 + lam * lam * i2;              /* (8) */
    u = (pd_dot - f - 2.0 * lam * e - lam * lam * i1) / b - l->k_switch * pressure_loop_sat(l, l->s);  /* (12) */
    area = invert_flow(r, u, p, flow, l->ps, l->patm, l->area_max, &saturated);              /* (17) */
    if (l->has_observer)
        pressure_observer_commanded(&l->observer, area, f, b);
    /* anti-windup: freeze the integrals while the valve is saturated (or closed because the
     * flow asked for cannot be had) and the error would drive it further that way */
    if (!(saturated && ((u > 0.0 && e < 0.0) || (u < 0.0 && e > 0.0)))) {
        l->i1 = i1;
        /* the double integral stops while the switching term is saturated and would carry s
         * further out */
        if (!(py_abs(l->s) > l->phi && (i1 > 0.0) == (l->s > 0.0)))
            l->i2 = i2;
    }
    return area;
}

#endif
