/* Compressible mass flow through an orifice, eqs. (13)-(16): mirrors gas.py.  Shared by
 * the plant's compiled step (which fills an OrificeFlow from its PlantParams) and the
 * controller's C (which derives one from its parameters as OrificeFlow.__init__ does). */
#ifndef GAS_H
#define GAS_H

#include "pymath.h"

/* OrificeFlow: the constants of Psi (15) for one gas */
typedef struct {
    double c1, c2, cr;          /* C1, C2, Cr of (16) */
    double sqrt_t, linear_ratio, e1, e2, lin_slope;
} OrificeFlow;

/* OrificeFlow.__init__ with flow_constants: the constants of (16) and the regularisation */
static inline OrificeFlow orifice_flow(Raise *r, double kappa, double gas_r, double temperature, double linear_ratio)
{
    OrificeFlow f;
    double g;
    f.c1 = py_sqrt(r, kappa / gas_r * py_pow(r, 2.0 / (kappa + 1.0), (kappa + 1.0) / (kappa - 1.0)));  /* (16) */
    f.c2 = py_sqrt(r, 2.0 * kappa / (gas_r * (kappa - 1.0)));                                         /* (16) */
    f.cr = py_pow(r, 2.0 / (kappa + 1.0), kappa / (kappa - 1.0));                                     /* (16) */
    f.sqrt_t = py_sqrt(r, temperature);
    f.linear_ratio = linear_ratio;
    f.e1 = 1.0 / kappa;
    f.e2 = (kappa - 1.0) / kappa;
    /* Psi/(Pu/sqrt T) at linear_ratio, divided by the ratio span down to 1 */
    g = f.c2 * py_pow(r, linear_ratio, f.e1) * py_sqrt(r, 1.0 - py_pow(r, linear_ratio, f.e2));
    f.lin_slope = g / (1.0 - linear_ratio);
    return f;
}

/* OrificeFlow.psi: signed mass flux from p_up to p_down */
static inline double orifice_psi(Raise *r, const OrificeFlow *f, double p_up, double p_down)
{
    double ratio, scale;
    if (p_down > p_up)
        return -orifice_psi(r, f, p_down, p_up);
    if (p_up <= 0.0)
        return 0.0;
    ratio = p_down / p_up;
    scale = p_up / f->sqrt_t;
    if (ratio <= f->cr)                                                 /* (15) choked */
        return f->c1 * scale;
    if (ratio > f->linear_ratio)                                        /* regularised */
        return scale * f->lin_slope * (1.0 - ratio);
    return f->c2 * scale * py_pow(r, ratio, f->e1) * py_sqrt(r, 1.0 - py_pow(r, ratio, f->e2));  /* (15) */
}

/* OrificeFlow.valve_flux: Psi of eq. (14) for a 3-way valve of signed area */
static inline double orifice_valve_flux(Raise *r, const OrificeFlow *f, double area, double p_chamber, double p_supply,
                                 double p_atm)
{
    if (area >= 0.0)
        return orifice_psi(r, f, p_supply, p_chamber);                  /* (14) */
    return orifice_psi(r, f, p_chamber, p_atm);                         /* (14) */
}

/* OrificeFlow.valve_mass_flow: mass flow into the chamber (kg/s), eq. (13) */
static inline double orifice_valve_mass_flow(Raise *r, const OrificeFlow *f, double area, double p_chamber,
                                      double p_supply, double p_atm)
{
    return area * orifice_valve_flux(r, f, area, p_chamber, p_supply, p_atm);   /* (13) */
}

#endif
