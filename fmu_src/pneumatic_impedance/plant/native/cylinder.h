/* Cylinder geometry and force: mirrors cylinder.py. */
#ifndef PLANT_CYLINDER_H
#define PLANT_CYLINDER_H

#include "params.h"

/* Cylinder.volumes */
static void volumes(const PlantParams *P, double x, double *va, double *vb)
{
    *va = P->dead_volume_a + P->area_a * x;
    *vb = P->dead_volume_b + P->area_b * (P->stroke - x);
}

/* Cylinder.force, eq. (18): F = Pa Aa - Pb Ab - Patm Ar */
static double cylinder_force(const PlantParams *P, double pa, double pb)
{
    return pa * P->area_a - pb * P->area_b - P->p_atm * P->area_rod;  /* (18) */
}

#endif
