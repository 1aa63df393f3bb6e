/* The system ode.h integrates: the plant over one communication step, as simulator.c
 * defines it (PlantSimulator's _rhs and _events).  ode.h and simulator.c both include
 * this header; the functions are static, all in simulator.c's one translation unit. */
#ifndef PLANT_SYSTEM_H
#define PLANT_SYSTEM_H

#include "dynamics.h"
#include "params.h"
#include "pymath.h"
#include "spool.h"

struct System {
    const PlantParams *P;
    double ps, mode, f_ext, t0;
    SpoolHeld a, b;        /* the spools' response over the step */
    int n_friction;        /* events 0 .. n_friction - 1 change the friction mode */
};

/* PlantSimulator._rhs: (x', v', pa', pb') of the state y at t into dydt */
static void rhs(Raise *r, struct System *sys, double t, const double *y, double *dydt);
/* PlantSimulator._events: the i-th event function at y */
static double event(struct System *sys, int i, const double *y);

#endif
