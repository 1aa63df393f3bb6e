/* Compensation of the valve spool dynamics (an addition to the paper): mirrors
 * spool_compensation.py.  C(s) = (s^2 + 2 z wn s + wn^2)/wn^2 * wf^2/(s^2 + 2 z wf s + wf^2),
 * discretised with the bilinear (Tustin) transform. */
#ifndef CTRL_SPOOL_COMPENSATION_H
#define CTRL_SPOOL_COMPENSATION_H

#include "pymath.h"

typedef struct {
    double b[3], a[3];
    double x1, x2, y1, y2;
} SpoolCompensator;

/* the bilinear transform of p[0] s^2 + p[1] s + p[2] with c = 2/T */
static inline void spool_bilinear(const double *p, double c, double *out)
{
    out[0] = p[0] * c * c + p[1] * c + p[2];
    out[1] = 2 * p[2] - 2 * p[0] * c * c;
    out[2] = p[0] * c * c - p[1] * c + p[2];
}

/* SpoolCompensator.__init__: ValueError (PY_VALUE_ERROR) for a target at or beyond Nyquist */
static inline SpoolCompensator spool_compensator(Raise *r, double valve_hz, double valve_damping, double target_hz,
                                                 double sample_period)
{
    SpoolCompensator s;
    double wn = 2 * PY_PI * valve_hz, wf = 2 * PY_PI * target_hz, c, z, num[3], den[3], b[3], a[3];
    int i;
    if (wf * sample_period >= PY_PI) {
        char bt[40], bn[40];
        py_raise(r, PY_VALUE_ERROR, "valve_compensation_frequency = %s Hz must be below the Nyquist frequency %s Hz",
                 py_fmt(bt, sizeof bt, "%g", target_hz), py_fmt(bn, sizeof bn, "%g", 0.5 / sample_period));
    }
    c = 2.0 / sample_period;
    z = valve_damping;
    num[0] = 1.0 * wf * wf / (wn * wn);
    num[1] = 2 * z * wn * wf * wf / (wn * wn);
    num[2] = wf * wf;
    den[0] = 1.0;
    den[1] = 2 * z * wf;
    den[2] = wf * wf;
    spool_bilinear(num, c, b);
    spool_bilinear(den, c, a);
    for (i = 0; i < 3; i++) {
        s.b[i] = b[i] / a[0];
        s.a[i] = a[i] / a[0];
    }
    s.x1 = s.x2 = s.y1 = s.y2 = 0.0;
    return s;
}

static inline double spool_compensator_update(SpoolCompensator *s, double x)
{
    double y = s->b[0] * x + s->b[1] * s->x1 + s->b[2] * s->x2 - s->a[1] * s->y1 - s->a[2] * s->y2;
    s->x2 = s->x1;
    s->x1 = x;
    s->y2 = s->y1;
    s->y1 = y;
    return y;
}

#endif
