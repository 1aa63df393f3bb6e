/* The plant's derived constants from its declared parameters, as the Python plant
 * derives them: PlantSimulator.__init__'s check_combination (variables.py), PlantModel
 * (dynamics.py) over Cylinder (cylinder.py), OrificeFlow (gas.py) and Spool (spool.py),
 * and the values CompiledStep (compiled.py) gathers into PlantParams.  Each expression
 * keeps Python's operation order and its libm calls (``x ** y`` is py_pow, math.sqrt is
 * sqrt), so every constant is Python's bit for bit.
 *
 * The parameters are read by value reference from the generated plant_variables.h. */
#ifndef PLANT_DERIVE_H
#define PLANT_DERIVE_H

#include "gas.h"
#include "params.h"
#include "plant_variables.h"
#include "pymath.h"

#define PLANT_PI 3.141592653589793        /* math.pi */
#define PLANT_RATING_SUPPLY 701325.0      /* dynamics.RATING_SUPPLY */
#define PLANT_ANR_DENSITY 1.185           /* variables.ANR_DENSITY */

/* PlantModel.calculated_parameters, in its order */
typedef struct {
    double area_a, area_rod, area_b, flow_c1, flow_c2, flow_cr, valve_leak_area, valve_nominal_flow;
} PlantCalculated;

/* variables.check_combination: a ValueError for parameters each in range but inconsistent */
static void plant_check_combination(Raise *r, const double *v)
{
    double x0 = v[PLANT_VR_x0], stroke = v[PLANT_VR_stroke], lo, hi;
    static const int names[2] = {PLANT_VR_pa0, PLANT_VR_pb0};
    int i;
    if (!(0.0 <= x0 && x0 <= stroke))
        py_raise(r, PY_VALUE_ERROR, "x0 = %g m lies outside the stroke [0, %g] m", x0, stroke);
    lo = 1e-3 * v[PLANT_VR_p_atm];
    hi = 10.0 * v[PLANT_VR_p_supply];
    for (i = 0; i < 2; i++) {
        double p = v[names[i]];
        if (!(lo < p && p < hi))
            py_raise(r, PY_VALUE_ERROR, "%s = %g Pa lies outside the physical range "
                     "(p_atm/1000, 10 p_supply) = (%g, %g) Pa", PLANT_VARIABLES[names[i]].name, p, lo, hi);
    }
}

/* dynamics.blocked_chamber_pressure (bisection) */
static double plant_blocked_chamber_pressure(Raise *r, const PlantParams *P, double p_supply, double p_atm,
                                             double r_fill, double r_exhaust)
{
    double lo = p_atm, hi = p_supply, mid;
    int i;
    for (i = 0; i < 200; i++) {
        mid = 0.5 * (lo + hi);
        if (mid == lo || mid == hi)
            break;
        if (r_fill * psi(r, P, p_supply, mid) > r_exhaust * psi(r, P, mid, p_atm))
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* x / y of Python floats */
static double plant_divide(Raise *r, double x, double y)
{
    if (y == 0.0)
        py_raise(r, PY_ZERO_DIVISION_ERROR, "float division by zero");
    return x / y;
}

/* PlantModel.__init__ (with Cylinder, OrificeFlow, Spool) and CompiledStep's PlantParams;
 * the calculated parameters into ``c``.  Refusals as PlantModel's ValueErrors. */
static void plant_derive(Raise *r, const double *v, PlantParams *P, PlantCalculated *c)
{
    double kappa = v[PLANT_VR_kappa], gas_r = v[PLANT_VR_gas_r], lr = v[PLANT_VR_flow_linear_ratio];
    double g, wn, q, damping = v[PLANT_VR_valve_damping], p_blocked, mass_flow_half;
    int i;
    static const double nominals[PLANT_N] = {0.15, 1.0, 1e5, 1e5};   /* dynamics.STATE_NOMINALS */
    memset(P, 0, sizeof *P);
    /* Cylinder.__post_init__ */
    P->area_a = PLANT_PI / 4.0 * py_pow(r, v[PLANT_VR_bore], 2.0);
    P->area_rod = PLANT_PI / 4.0 * py_pow(r, v[PLANT_VR_rod_diameter], 2.0);
    P->area_b = P->area_a - P->area_rod;
    P->dead_volume_a = v[PLANT_VR_dead_volume_a];
    P->dead_volume_b = v[PLANT_VR_dead_volume_b];
    P->stroke = v[PLANT_VR_stroke];
    /* OrificeFlow.__init__, flow_constants (16) */
    P->c1 = py_sqrt(r, kappa / gas_r * py_pow(r, 2.0 / (kappa + 1.0), (kappa + 1.0) / (kappa - 1.0)));
    P->c2 = py_sqrt(r, 2.0 * kappa / (gas_r * (kappa - 1.0)));
    P->cr = py_pow(r, 2.0 / (kappa + 1.0), kappa / (kappa - 1.0));
    P->sqrt_t = py_sqrt(r, v[PLANT_VR_gas_temperature]);
    P->linear_ratio = lr;
    P->e1 = 1.0 / kappa;
    P->e2 = (kappa - 1.0) / kappa;
    g = P->c2 * py_pow(r, lr, P->e1) * py_sqrt(r, 1.0 - py_pow(r, lr, P->e2));
    P->lin_slope = g / (1.0 - lr);
    /* PlantModel.__init__ */
    if (P->area_b <= 0.0)
        py_raise(r, PY_VALUE_ERROR, "rod_diameter = %g m must be smaller than bore = %g m",
                 v[PLANT_VR_rod_diameter], v[PLANT_VR_bore]);
    P->rt = gas_r * v[PLANT_VR_gas_temperature];
    P->p_atm = v[PLANT_VR_p_atm];
    P->p_max = 10.0 * v[PLANT_VR_p_supply];
    if (v[PLANT_VR_p_supply] <= P->p_atm)
        py_raise(r, PY_VALUE_ERROR, "p_supply = %g Pa must exceed p_atm = %g Pa", v[PLANT_VR_p_supply], P->p_atm);
    P->area_max = v[PLANT_VR_valve_area_max];
    /* PlantModel.leak_area_for */
    p_blocked = plant_blocked_chamber_pressure(r, P, PLANT_RATING_SUPPLY, v[PLANT_VR_p_atm], v[PLANT_VR_r_fill],
                                               v[PLANT_VR_r_exhaust]);
    mass_flow_half = 0.5 * v[PLANT_VR_valve_leakage] * PLANT_ANR_DENSITY;
    P->leak_area = plant_divide(r, mass_flow_half, psi(r, P, PLANT_RATING_SUPPLY, p_blocked));
    /* Spool.__init__ */
    wn = 2.0 * PLANT_PI * v[PLANT_VR_valve_frequency];
    P->wn2 = wn * wn;
    P->alpha = damping * wn;
    P->two_alpha = 2.0 * P->alpha;
    q = 1.0 - damping * damping;
    P->w = wn * py_sqrt(r, fabs(q));
    P->kind = q > 0.0 ? 0.0 : q < 0.0 ? 2.0 : 1.0;     /* compiled.SPOOL_KINDS */
    P->mass = v[PLANT_VR_moving_mass];
    P->b_visc = v[PLANT_VR_viscous_friction];
    P->fc_pos = v[PLANT_VR_coulomb_friction_pos];
    P->fc_neg = v[PLANT_VR_coulomb_friction_neg];
    P->fs_pos = v[PLANT_VR_breakaway_ratio] * P->fc_pos;
    P->fs_neg = v[PLANT_VR_breakaway_ratio] * P->fc_neg;
    P->k_stop = v[PLANT_VR_end_stop_stiffness];
    P->c_stop = v[PLANT_VR_end_stop_damping];
    P->wall_on = v[PLANT_VR_wall_on] != 0.0 ? 1.0 : 0.0;
    P->x_wall = v[PLANT_VR_wall_position];
    P->k_wall = v[PLANT_VR_wall_stiffness];
    P->c_wall = v[PLANT_VR_wall_damping];
    P->r_fill = v[PLANT_VR_r_fill];
    P->r_exhaust = v[PLANT_VR_r_exhaust];
    P->r_volume = v[PLANT_VR_r_volume];
    /* PlantSimulator.__init__: the integration settings */
    P->rtol = v[PLANT_VR_rtol];
    P->h_max = v[PLANT_VR_max_internal_step];
    P->max_steps = (double)(long long)v[PLANT_VR_max_internal_steps];
    for (i = 0; i < PLANT_N; i++)
        P->atol[i] = P->rtol * nominals[i];
    /* PlantModel.calculated_parameters */
    c->area_a = P->area_a;
    c->area_rod = P->area_rod;
    c->area_b = P->area_b;
    c->flow_c1 = P->c1;
    c->flow_c2 = P->c2;
    c->flow_cr = P->cr;
    c->valve_leak_area = P->leak_area;
    c->valve_nominal_flow = P->area_max * psi(r, P, PLANT_RATING_SUPPLY, PLANT_RATING_SUPPLY - 1e5) / PLANT_ANR_DENSITY;
}

#endif
