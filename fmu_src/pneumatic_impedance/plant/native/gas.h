/* Compressible mass flow through an orifice, eqs. (13)-(16): mirrors gas.py. */
#ifndef PLANT_GAS_H
#define PLANT_GAS_H

#include "params.h"
#include "pymath.h"

/* OrificeFlow.psi: signed mass flux from p_up to p_down */
static double psi(Raise *r, const PlantParams *P, double p_up, double p_down)
{
    double ratio, scale;
    if (p_down > p_up)
        return -psi(r, P, p_down, p_up);
    if (p_up <= 0.0)
        return 0.0;
    ratio = p_down / p_up;
    scale = p_up / P->sqrt_t;
    if (ratio <= P->cr)                                                 /* (15) choked */
        return P->c1 * scale;
    if (ratio > P->linear_ratio)                                        /* regularised */
        return scale * P->lin_slope * (1.0 - ratio);
    return P->c2 * scale * py_pow(r, ratio, P->e1) * py_sqrt(r, 1.0 - py_pow(r, ratio, P->e2));  /* (15) */
}

#endif
