/* Outer loop: impedance laws (20) and (3)-(4), friction compensation (25)-(26), the
 * environment force from (18), and the pressure split (22)-(24) within what supply and
 * atmosphere allow: mirrors impedance_loop.py. */
#ifndef CTRL_IMPEDANCE_LOOP_H
#define CTRL_IMPEDANCE_LOOP_H

#include "cylinder.h"
#include "pymath.h"

/* friction_compensation: Ff~ of (25)-(26) with positive friction magnitudes */
static inline double friction_compensation(double xd_dot, double fc_pos, double fc_neg)
{
    if (xd_dot > 0.0)
        return fc_pos;
    if (xd_dot < 0.0)
        return -fc_neg;
    return 0.0;
}

/* impedance_force: desired actuator force (20) */
static inline double impedance_force(double x, double v, double a, double xd, double xd_dot, double xd_ddot,
                                     double m, double b, double k, double mass_est, double viscous_est, double ff_est)
{
    return ((mass_est - m) * a + (viscous_est - b) * v - k * (x - xd)
            + m * xd_ddot + b * xd_dot + ff_est);                                    /* (20) */
}

/* loadcell_impedance_force: classic impedance law (3)-(4), fe = -f_loadcell */
static inline double loadcell_impedance_force(double x, double v, double xd, double xd_dot, double xd_ddot,
                                              double fe, double m, double b, double k, double mass_est,
                                              double viscous_est, double ff_est)
{
    double q = mass_est / m * (fe - b * (v - xd_dot) - k * (x - xd) + m * xd_ddot);   /* (4) */
    return -fe + viscous_est * v + q + ff_est;                                         /* (3) */
}

/* pressure_split: (Pad, Pbd) with Pad + Pbd = Psum (22) giving Fd (23): eq. (24) */
static inline void pressure_split(double fd, double psum, const Cylinder *cyl, double p_atm, double *pad,
                                  double *pbd)
{
    *pad = (fd + psum * cyl->area_b + p_atm * cyl->area_rod) / (cyl->area_a + cyl->area_b);  /* (24) */
    *pbd = psum - *pad;                                                                       /* (22) */
}

/* model_force: the force (18) asks for to move the estimated plant in free space */
static inline double model_force(double a, double v, double mass_est, double viscous_est, double ff_est)
{
    return mass_est * a + viscous_est * v + ff_est;                                  /* (18) */
}

/* environment_force: Fe~ from the plant model (18) with the actuator force of the pressures */
static inline double environment_force(double a, double v, double f_actuator, double mass_est, double viscous_est,
                                       double ff_est)
{
    return model_force(a, v, mass_est, viscous_est, ff_est) - f_actuator;           /* (18) */
}

static inline double clamp_to(double p, double lo, double hi) { return p < lo ? lo : (p > hi ? hi : p); }

/* split_within_limits: pressure demands for fd inside [p_atm, p_supply]; returns the
 * saturation, +1 / -1 when fd exceeds what the chambers give in +x / -x, else 0 */
static inline int split_within_limits(double fd, double psum, const Cylinder *cyl, double p_atm, double p_supply,
                                      double *pad_out, double *pbd_out)
{
    double pad, pbd, lo = p_atm, hi = p_supply, aa = cyl->area_a, ab = cyl->area_b, ar = cyl->area_rod, pa, pb;
    pressure_split(fd, psum, cyl, p_atm, &pad, &pbd);                                /* (24) */
    if (lo <= pad && pad <= hi && lo <= pbd && pbd <= hi) {
        *pad_out = pad;
        *pbd_out = pbd;
        return 0;
    }
    if (!(lo <= pbd && pbd <= hi)) {     /* hold pbd at its limit, pad from (23) */
        pa = (fd + clamp_to(pbd, lo, hi) * ab + p_atm * ar) / aa;                      /* (23) */
        pb = clamp_to(pbd, lo, hi);
        if (lo <= pa && pa <= hi) {
            *pad_out = pa;
            *pbd_out = pb;
            return 0;
        }
    }
    if (!(lo <= pad && pad <= hi)) {     /* hold pad at its limit, pbd from (23) */
        pa = clamp_to(pad, lo, hi);
        pb = (clamp_to(pad, lo, hi) * aa - p_atm * ar - fd) / ab;                      /* (23) */
        if (lo <= pb && pb <= hi) {
            *pad_out = pa;
            *pbd_out = pb;
            return 0;
        }
    }
    /* the force the chambers can give at most */
    *pad_out = fd > 0.0 ? hi : lo;
    *pbd_out = fd > 0.0 ? lo : hi;
    return fd > 0.0 ? 1 : -1;
}

/* force_range: (F_min, F_max) with both chambers inside [p_atm, p_supply] */
static inline void force_range(const Cylinder *cyl, double p_atm, double p_supply, double *lo, double *hi)
{
    *lo = cylinder_force_of(cyl, p_atm, p_supply, p_atm);                            /* (18) */
    *hi = cylinder_force_of(cyl, p_supply, p_atm, p_atm);                            /* (18) */
}

/* clamp_demands: both demands into [p_atm, p_supply] */
static inline void clamp_demands(double pad, double pbd, double p_atm, double p_supply, double *pa, double *pb)
{
    *pa = clamp_to(pad, p_atm, p_supply);
    *pb = clamp_to(pbd, p_atm, p_supply);
}

#endif
