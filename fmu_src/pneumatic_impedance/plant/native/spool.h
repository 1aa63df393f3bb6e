/* The valve spool's closed-form response to a held command: mirrors spool.py. */
#ifndef PLANT_SPOOL_H
#define PLANT_SPOOL_H

#include "params.h"
#include "pymath.h"

/* Spool.basis: (c, s) with e(tau) = c e0 + s (e0' + alpha e0) */
static void spool_basis(Raise *r, const PlantParams *P, double tau, double *c, double *s)
{
    double decay = py_exp(r, -P->alpha * tau), wt;
    if (P->kind == 0.0) {                       /* under-damped */
        wt = P->w * tau;
        *c = decay * py_cos(r, wt);
        *s = decay * py_sin(r, wt) / P->w;
        return;
    }
    if (P->kind == 1.0) {                       /* critically damped */
        *c = decay;
        *s = decay * tau;
        return;
    }
    wt = P->w * tau;                            /* over-damped */
    if (wt < 1.0) {                             /* near critical damping: no cancellation */
        *c = decay * py_cosh(r, wt);
        *s = decay * py_sinh(r, wt) / P->w;
        return;
    }
    {
        double fast = py_exp(r, -(P->alpha + P->w) * tau);
        double slow = py_exp(r, -(P->alpha - P->w) * tau);
        *c = 0.5 * (slow + fast);
        *s = 0.5 * (slow - fast) / P->w;
    }
}

/* Spool.held: coefficients (z_cmd, e0, e0' + alpha e0) of the response to a held command */
typedef struct { double z_cmd, e0, g0; } SpoolHeld;

static SpoolHeld spool_held(const PlantParams *P, double z0, double zd0, double z_cmd)
{
    SpoolHeld h;
    h.z_cmd = z_cmd;
    h.e0 = z0 - z_cmd;
    h.g0 = zd0 + P->alpha * h.e0;
    return h;
}

/* Spool.response: (z, z') at tau after (z0, zd0), the command held at z_cmd */
static void spool_response(Raise *r, const PlantParams *P, double z0, double zd0, double z_cmd, double tau,
                           double *z, double *zd)
{
    double c, s, e0;
    spool_basis(r, P, tau, &c, &s);
    e0 = z0 - z_cmd;
    *z = z_cmd + c * e0 + s * (zd0 + P->alpha * e0);
    *zd = c * zd0 - s * (P->alpha * zd0 + P->wn2 * e0);
}

#endif
