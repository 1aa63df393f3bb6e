/* Differentiating and low-pass filters, discretised: mirrors filters.py. */
#ifndef CTRL_FILTERS_H
#define CTRL_FILTERS_H

#include "pymath.h"

/* DifferentiatingFilter: y[k] = p y[k-1] + (1 - p) (u[k] - u[k-1]) / T, p = exp(-wc T) */
typedef struct {
    double pole, gain;
    double u_prev;       /* valid where started (None before the first sample) */
    double y;
    int started;
} DifferentiatingFilter;

static inline DifferentiatingFilter differentiating_filter(Raise *r, double cutoff_hz, double sample_period)
{
    DifferentiatingFilter f;
    double wc = 2.0 * PY_PI * cutoff_hz;
    f.pole = py_exp(r, -wc * sample_period);
    f.gain = (1.0 - f.pole) / sample_period;
    f.u_prev = 0.0;
    f.y = 0.0;
    f.started = 0;
    return f;
}

/* DifferentiatingFilter.update: the first sample only initialises the filter (output 0) */
static inline double differentiating_update(DifferentiatingFilter *f, double u)
{
    if (f->started)
        f->y = f->pole * f->y + f->gain * (u - f->u_prev);
    f->u_prev = u;
    f->started = 1;
    return f->y;
}

/* LowPassFilter: y[k] = p y[k-1] + (1 - p) u[k], p = exp(-wc T); the first sample sets y */
typedef struct {
    double pole, cutoff, ts;
    double y;            /* valid where started */
    int started;
} LowPassFilter;

static inline LowPassFilter low_pass_filter(Raise *r, double cutoff_hz, double sample_period)
{
    LowPassFilter f;
    f.cutoff = cutoff_hz;
    f.ts = sample_period;
    f.pole = py_exp(r, -2.0 * PY_PI * cutoff_hz * sample_period);
    f.y = 0.0;
    f.started = 0;
    return f;
}

/* LowPassFilter.set_cutoff: move the cut-off between samples */
static inline void low_pass_set_cutoff(Raise *r, LowPassFilter *f, double cutoff_hz)
{
    if (cutoff_hz != f->cutoff) {
        f->cutoff = cutoff_hz;
        f->pole = py_exp(r, -2.0 * PY_PI * cutoff_hz * f->ts);
    }
}

static inline double low_pass_update(LowPassFilter *f, double u)
{
    f->y = !f->started ? u : f->pole * f->y + (1.0 - f->pole) * u;
    f->started = 1;
    return f->y;
}

#endif
