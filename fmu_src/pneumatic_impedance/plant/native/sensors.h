/* The sensors of sensors.py (Sensors.read): Gaussian noise drawn from the plant's
 * generator (pyrandom.h), quantisation, and clipping to each sensor's range. */
#ifndef PLANT_SENSORS_H
#define PLANT_SENSORS_H

#include <math.h>

#include "plant_variables.h"
#include "pymath.h"
#include "pyrandom.h"

/* Sensors.__init__: position, pressure a, pressure b, load cell */
typedef struct {
    double noise_on, quantization_on, p_atm;
    double std[4], quantum[4], lo[4], hi[4];
} PlantSensors;

static void plant_sensors_init(PlantSensors *s, const double *v)
{
    double p_atm = v[PLANT_VR_p_atm], p_top = v[PLANT_VR_p_atm] + v[PLANT_VR_p_sensor_max];
    int i;
    s->noise_on = v[PLANT_VR_noise_on] != 0.0 ? 1.0 : 0.0;
    s->quantization_on = v[PLANT_VR_quantization_on] != 0.0 ? 1.0 : 0.0;
    s->p_atm = p_atm;
    s->std[0] = v[PLANT_VR_x_noise_std];
    s->std[1] = s->std[2] = v[PLANT_VR_p_noise_std];
    s->std[3] = v[PLANT_VR_f_noise_std];
    s->quantum[0] = v[PLANT_VR_x_quantum];
    s->quantum[1] = s->quantum[2] = v[PLANT_VR_p_quantum];
    s->quantum[3] = v[PLANT_VR_f_quantum];
    s->lo[0] = 0.0;
    s->hi[0] = v[PLANT_VR_stroke];
    for (i = 1; i < 3; i++) {
        s->lo[i] = p_atm;
        s->hi[i] = p_top;
    }
    s->lo[3] = 0.0;
    s->hi[3] = INFINITY;
}

/* round(x) of a Python float (float.__round__ without ndigits: half to even), as the
 * float the int it returns converts back to */
static double plant_py_round(Raise *r, double x)
{
    double rounded = round(x);
    if (fabs(x - rounded) == 0.5)
        rounded = 2.0 * round(x / 2.0);
    if (isinf(rounded))
        py_raise(r, PY_OVERFLOW_ERROR, "cannot convert float infinity to integer");
    if (isnan(rounded))
        py_raise(r, PY_VALUE_ERROR, "cannot convert float NaN to integer");
    return rounded;
}

/* Sensors.read: measured (x, pa, pb, f_loadcell) from the true (x, pa, pb, f_contact).
 * Without noise and quantisation the loop only clips, as the Python's shortcut does. */
static void plant_sensors_read(Raise *r, const PlantSensors *s, PyRandom *rng, const double *truth, double *out)
{
    int i;
    for (i = 0; i < 4; i++) {
        double value = truth[i], q = s->quantum[i];
        if (s->noise_on != 0.0 && s->std[i] > 0.0)
            value += pyrandom_gauss(rng, 0.0, s->std[i]);
        if (s->quantization_on != 0.0 && q > 0.0) {
            double offset = (i == 1 || i == 2) ? s->p_atm : 0.0;   /* gauge sensors: quantise gauge value */
            value = offset + q * plant_py_round(r, (value - offset) / q);
        }
        out[i] = value < s->lo[i] ? s->lo[i] : (value > s->hi[i] ? s->hi[i] : value);
    }
}

#endif
