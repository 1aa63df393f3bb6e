/* The compiled step's inputs and outputs: the plant's state as the step reads and writes
 * it (state.py PlantState: the fields the integration needs), the communication step, and
 * the true outputs of simulator.py (PlantSimulator._true_values).  compiled.py mirrors
 * each struct as a ctypes Structure of the same name and checks it against
 * ``plant_layout`` (simulator.c) at load.
 *
 * Each struct's fields are listed once (as in params.h): F(name) a double, A(name, n) an
 * array of n doubles, S(name, type) a struct; the struct and its layout table are made
 * from the list.  All are doubles throughout, so compiled.py packs and reads each one as
 * a flat run of doubles. */
#ifndef PLANT_STEP_IO_H
#define PLANT_STEP_IO_H

#include "dynamics.h"
#include "params.h"

/* PlantState: mode is a friction mode (PLANT_STUCK ...), n_events a count; last_*: the
 * last step's final stage f(t, y) and the mode, f_ext and ps it holds for, valid where
 * last_valid is 1 (PlantState.last_rates) */
#define PLANT_STATE_FIELDS(F, A, S)                                                       \
    F(t) A(y, PLANT_N) A(spools, 4) F(mode) A(z_cmd, 2) F(h) F(f_ext) F(n_events) F(ps)   \
    F(last_valid) A(last_rates, PLANT_N) F(last_mode) F(last_f_ext) F(last_ps)

/* the step's inputs: the state, and the length of the communication step (s) */
#define PLANT_STEP_INPUTS_FIELDS(F, A, S) S(state, PlantStepState) F(step)

/* PlantSimulator._true_values, in its order (stuck: 1 or 0) */
#define PLANT_TRUE_OUTPUTS_FIELDS(F, A, S)                                                \
    F(x) F(v) F(a) F(pa) F(pb) F(mdot_a) F(mdot_b) F(f_act) F(f_contact) F(f_friction)    \
    F(spool_a) F(spool_b) F(stuck)

/* the step's outputs: the state advanced, and the true outputs at its end */
#define PLANT_STEP_OUTPUTS_FIELDS(F, A, S) S(state, PlantStepState) S(true_values, PlantTrueOutputs)

typedef struct { PLANT_STATE_FIELDS(PLANT_DOUBLE, PLANT_DOUBLES, PLANT_MEMBER) } PlantStepState;
typedef struct { PLANT_STEP_INPUTS_FIELDS(PLANT_DOUBLE, PLANT_DOUBLES, PLANT_MEMBER) } PlantStepInputs;
typedef struct { PLANT_TRUE_OUTPUTS_FIELDS(PLANT_DOUBLE, PLANT_DOUBLES, PLANT_MEMBER) } PlantTrueOutputs;
typedef struct { PLANT_STEP_OUTPUTS_FIELDS(PLANT_DOUBLE, PLANT_DOUBLES, PLANT_MEMBER) } PlantStepOutputs;

#endif
