/* Cylinder geometry and force: mirrors cylinder.py.  Shared by the plant's compiled step
 * (which fills a Cylinder from its PlantParams) and the controller's C (which derives the
 * areas as Cylinder.__post_init__ does). */
#ifndef CYLINDER_H
#define CYLINDER_H

#include "pymath.h"

typedef struct {
    double area_a, area_b, area_rod;       /* Aa, Ab = Aa - Ar, Ar (m^2) */
    double dead_volume_a, dead_volume_b, stroke;
} Cylinder;

/* Cylinder.__post_init__: the areas from bore and rod diameter */
static inline Cylinder cylinder_of(Raise *r, double bore, double rod_diameter, double stroke, double dead_volume_a,
                            double dead_volume_b)
{
    Cylinder c;
    c.area_a = PY_PI / 4.0 * py_pow(r, bore, 2.0);
    c.area_rod = PY_PI / 4.0 * py_pow(r, rod_diameter, 2.0);
    c.area_b = c.area_a - c.area_rod;
    c.dead_volume_a = dead_volume_a;
    c.dead_volume_b = dead_volume_b;
    c.stroke = stroke;
    return c;
}

/* Cylinder.volumes: chamber volumes (Va, Vb) at position x */
static inline void cylinder_volumes(const Cylinder *c, double x, double *va, double *vb)
{
    *va = c->dead_volume_a + c->area_a * x;
    *vb = c->dead_volume_b + c->area_b * (c->stroke - x);
}

/* Cylinder.force, eq. (18): F = Pa Aa - Pb Ab - Patm Ar */
static inline double cylinder_force_of(const Cylinder *c, double pa, double pb, double p_atm)
{
    return pa * c->area_a - pb * c->area_b - p_atm * c->area_rod;  /* (18) */
}

#endif
