/* The shared gas flow and cylinder (../../native/gas.h, cylinder.h: gas.py, cylinder.py)
 * over the plant's PlantParams: the small structs filled from it, and the plant's calls
 * with the PlantParams they have always taken. */
#ifndef PLANT_SHARED_H
#define PLANT_SHARED_H

#include "cylinder.h"
#include "gas.h"
#include "params.h"
#include "pymath.h"

/* the plant's OrificeFlow (gas.py), from the values Python derived */
static inline OrificeFlow plant_flow(const PlantParams *P)
{
    OrificeFlow f;
    f.c1 = P->c1;
    f.c2 = P->c2;
    f.cr = P->cr;
    f.sqrt_t = P->sqrt_t;
    f.linear_ratio = P->linear_ratio;
    f.e1 = P->e1;
    f.e2 = P->e2;
    f.lin_slope = P->lin_slope;
    return f;
}

/* the plant's Cylinder (cylinder.py), its areas as Python derived them */
static inline Cylinder plant_cylinder(const PlantParams *P)
{
    Cylinder c;
    c.area_a = P->area_a;
    c.area_b = P->area_b;
    c.area_rod = P->area_rod;
    c.dead_volume_a = P->dead_volume_a;
    c.dead_volume_b = P->dead_volume_b;
    c.stroke = P->stroke;
    return c;
}

/* OrificeFlow.psi: signed mass flux from p_up to p_down */
static inline double psi(Raise *r, const PlantParams *P, double p_up, double p_down)
{
    OrificeFlow f = plant_flow(P);
    return orifice_psi(r, &f, p_up, p_down);
}

/* Cylinder.volumes */
static inline void volumes(const PlantParams *P, double x, double *va, double *vb)
{
    Cylinder c = plant_cylinder(P);
    cylinder_volumes(&c, x, va, vb);
}

/* Cylinder.force, eq. (18): F = Pa Aa - Pb Ab - Patm Ar */
static inline double cylinder_force(const PlantParams *P, double pa, double pb)
{
    Cylinder c = plant_cylinder(P);
    return cylinder_force_of(&c, pa, pb, P->p_atm);  /* (18) */
}

#endif
