/* The plant's parameters as the compiled step reads them: values the Python model
 * derived once (all doubles), so the constants themselves (areas, flow constants, leak
 * area, spool poles) are Python's.  compiled.py mirrors the struct as the ctypes
 * Structure ``PlantParams`` and checks it against ``plant_layout`` (simulator.c) at load.
 *
 * The fields are listed once, in PLANT_PARAMS_FIELDS: F(name) is a double, A(name, n) an
 * array of n doubles (and S(name, type) a struct, in the lists of step_io.h); the struct
 * and its layout table are made from the list. */
#ifndef PLANT_PARAMS_H
#define PLANT_PARAMS_H

#define PLANT_PARAMS_FIELDS(F, A, S)                                                      \
    /* cylinder (cylinder.py) */                                                          \
    F(area_a) F(area_b) F(area_rod) F(dead_volume_a) F(dead_volume_b) F(stroke)           \
    /* gas and orifice flow (gas.py OrificeFlow) */                                       \
    F(p_atm) F(rt) F(c1) F(c2) F(cr) F(sqrt_t) F(linear_ratio) F(e1) F(e2) F(lin_slope)   \
    /* valves (dynamics.py PlantModel, spool.py Spool; kind: 0 under-, 1 critically,      \
     * 2 over-damped) */                                                                  \
    F(area_max) F(leak_area) F(r_fill) F(r_exhaust) F(r_volume)                           \
    F(wn2) F(alpha) F(two_alpha) F(w) F(kind)                                             \
    /* piston, friction, end stops, wall (dynamics.py PlantModel) */                      \
    F(mass) F(b_visc) F(fc_pos) F(fc_neg) F(fs_pos) F(fs_neg) F(k_stop) F(c_stop)         \
    F(wall_on) F(x_wall) F(k_wall) F(c_wall)                                              \
    /* integration (simulator.py PlantSimulator) */                                       \
    F(rtol) F(h_max) F(max_steps) A(atol, 4)                                              \
    /* the physical range's top (dynamics.py PlantModel.p_max) */                         \
    F(p_max)

/* the members of a struct made from a field list */
#define PLANT_DOUBLE(name) double name;
#define PLANT_DOUBLES(name, n) double name[n];
#define PLANT_MEMBER(name, type) type name;

typedef struct { PLANT_PARAMS_FIELDS(PLANT_DOUBLE, PLANT_DOUBLES, PLANT_MEMBER) } PlantParams;

#endif
