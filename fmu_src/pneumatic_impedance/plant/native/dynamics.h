/* Right-hand side of the plant ODE: chambers (6), valves (13)-(14), piston (18).
 * Mirrors dynamics.py (PlantModel), function by function. */
#ifndef PLANT_DYNAMICS_H
#define PLANT_DYNAMICS_H

#include "params.h"
#include "pymath.h"
#include "shared.h"

/* the integrated states (dynamics.X .. PB) and their number */
enum { PLANT_X = 0, PLANT_V = 1, PLANT_PA = 2, PLANT_PB = 3 };
#define PLANT_N 4
/* the friction modes (dynamics.SLIDE_POS, STUCK, SLIDE_NEG) */
#define PLANT_SLIDE_POS 1.0
#define PLANT_STUCK 0.0
#define PLANT_SLIDE_NEG (-1.0)
#define PLANT_STICK_EDGE 4.9406564584124654e-324  /* dynamics.STICK_EDGE: the smallest positive double */

/* PlantModel.chamber_rate: (dP/dt, net mass flow in) of one chamber, eq. (6);
 * ps: the supply pressure (the parameter, or atmospheric after the supply fault) */
static void chamber_rate(Raise *r, const PlantParams *P, double ps, double z, double p, double volume,
                         double dvolume, double *dp, double *mdot)
{
    double area_in, area_out, q_in, q_out, inflow, outflow;
    if (volume <= 0.0) {
        char b[40];
        py_raise(r, PY_FLOATING_POINT_ERROR, "chamber volume %s m3 is not positive",
                 py_fmt(b, sizeof b, "%g", volume));
    }
    if (z > 1.0)
        z = 1.0;
    else if (z < -1.0)
        z = -1.0;
    area_in = (z > 0.0 ? z : 0.0) * P->area_max + P->leak_area;
    area_out = (z < 0.0 ? -z : 0.0) * P->area_max + P->leak_area;
    q_in = area_in * psi(r, P, ps, p);          /* (13)-(14) supply -> chamber; reverses if p > ps */
    q_out = area_out * psi(r, P, p, P->p_atm);  /* (13)-(14) chamber -> exhaust; reverses if p < patm */
    inflow = (q_in > 0.0 ? q_in : 0.0) + (q_out < 0.0 ? -q_out : 0.0);
    outflow = (q_in < 0.0 ? -q_in : 0.0) + (q_out > 0.0 ? q_out : 0.0);
    *dp = (P->rt / volume) * (P->r_fill * inflow - P->r_exhaust * outflow)
        - P->r_volume * p * dvolume / volume;                               /* (6) */
    *mdot = q_in - q_out;
}

/* PlantModel.wall_force: Fe of the built-in wall (<= 0), pushes, never pulls */
static double wall_force(const PlantParams *P, double x, double v)
{
    double push;
    if (!(P->wall_on != 0.0) || x <= P->x_wall)
        return 0.0;
    push = P->k_wall * (x - P->x_wall) + P->c_wall * v;
    return push > 0.0 ? -push : 0.0;
}

/* PlantModel.stop_force: the end stops at 0 and at the stroke */
static double stop_force(const PlantParams *P, double x, double v)
{
    double push;
    if (x < 0.0) {
        push = -P->k_stop * x - P->c_stop * v;
        return push > 0.0 ? push : 0.0;
    }
    if (x > P->stroke) {
        push = P->k_stop * (x - P->stroke) + P->c_stop * v;
        return push > 0.0 ? -push : 0.0;
    }
    return 0.0;
}

/* PlantModel.applied_force: actuator (18) + environment + f_ext */
static double applied_force(const PlantParams *P, const double *y, double f_ext)
{
    double x = y[PLANT_X], v = y[PLANT_V];
    return cylinder_force(P, y[PLANT_PA], y[PLANT_PB]) + wall_force(P, x, v) + stop_force(P, x, v) + f_ext;
}

/* PlantModel.friction */
static double friction(const PlantParams *P, double mode, double v, double f_applied)
{
    if (mode == PLANT_SLIDE_POS)
        return -P->b_visc * v - P->fc_pos;
    if (mode == PLANT_SLIDE_NEG)
        return -P->b_visc * v + P->fc_neg;
    return -f_applied;  /* stuck: static friction balances the applied force */
}

/* PlantModel.mode_from_rest: Karnopp stick test; no stick phase without breakaway force */
static double mode_from_rest(const PlantParams *P, double f_applied)
{
    if (f_applied > P->fs_pos)
        return PLANT_SLIDE_POS;
    if (f_applied < -P->fs_neg)
        return PLANT_SLIDE_NEG;
    if (P->fs_pos == 0.0 && P->fs_neg == 0.0)
        return PLANT_SLIDE_POS;
    return PLANT_STUCK;
}

/* PlantModel.break_away_pos / break_away_neg: never zero, the edge of the band inside it */
static double break_away_pos(const PlantParams *P, double f_applied)
{
    double d = f_applied - P->fs_pos;
    return d != 0.0 ? d : -PLANT_STICK_EDGE;
}

static double break_away_neg(const PlantParams *P, double f_applied)
{
    double d = f_applied + P->fs_neg;
    return d != 0.0 ? d : PLANT_STICK_EDGE;
}

/* PlantModel.piston_chamber_rates: (x', v', pa', pb') */
static void piston_chamber_rates(Raise *r, const PlantParams *P, double ps, const double *y, double mode,
                                 double z_a, double z_b, double f_ext, double *out)
{
    double x = y[PLANT_X];
    double v = mode == PLANT_STUCK ? 0.0 : y[PLANT_V];
    double va = P->dead_volume_a + P->area_a * x;
    double vb = P->dead_volume_b + P->area_b * (P->stroke - x);
    double dpa, dpb, unused, acc;
    chamber_rate(r, P, ps, z_a, y[PLANT_PA], va, P->area_a * v, &dpa, &unused);
    chamber_rate(r, P, ps, z_b, y[PLANT_PB], vb, -P->area_b * v, &dpb, &unused);
    if (mode == PLANT_STUCK) {
        acc = 0.0;
    } else {
        double f_app = applied_force(P, y, f_ext);
        acc = (f_app + friction(P, mode, v, f_app)) / P->mass;            /* (18) */
    }
    out[0] = v;
    out[1] = acc;
    out[2] = dpa;
    out[3] = dpb;
}

#endif
