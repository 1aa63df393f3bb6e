/* The plant's parameters as the compiled step reads them: values the Python model
 * derived once (``compiled.PARAMETERS`` names them in this order, all doubles), so the
 * constants themselves (areas, flow constants, leak area, spool poles) are Python's. */
#ifndef PLANT_PARAMS_H
#define PLANT_PARAMS_H

typedef struct {
    /* cylinder (cylinder.py) */
    double area_a, area_b, area_rod, dead_volume_a, dead_volume_b, stroke;
    /* gas and orifice flow (gas.py OrificeFlow) */
    double p_atm, rt, c1, c2, cr, sqrt_t, linear_ratio, e1, e2, lin_slope;
    /* valves (dynamics.py PlantModel, spool.py Spool; kind: 0 under-, 1 critically, 2 over-damped) */
    double area_max, leak_area, r_fill, r_exhaust, r_volume;
    double wn2, alpha, two_alpha, w, kind;
    /* piston, friction, end stops, wall (dynamics.py PlantModel) */
    double mass, b_visc, fc_pos, fc_neg, fs_pos, fs_neg, k_stop, c_stop;
    double wall_on, x_wall, k_wall, c_wall;
    /* integration (simulator.py PlantSimulator) */
    double rtol, h_max, max_steps, atol[4];
    /* the physical range's top (dynamics.py PlantModel.p_max) */
    double p_max;
} PlantParams;

#define PLANT_N_PARAMS ((int)(sizeof(PlantParams) / sizeof(double)))

#endif
