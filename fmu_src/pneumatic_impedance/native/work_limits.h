/* Work limits of one doStep: mirrors limits.py.  A step that would take more work than one
 * call may do is refused before anything changes (WorkLimitExceeded, a FloatingPointError:
 * PY_FLOATING_POINT_ERROR here). */
#ifndef NM_WORK_LIMITS_H
#define NM_WORK_LIMITS_H

#include "pymath.h"

#define MAX_SAMPLES_PER_STEP 100000   /* controller samples one doStep may run */

/* check_samples: refuse a step of h s that holds more than MAX_SAMPLES_PER_STEP samples */
static inline void check_samples(Raise *r, double h, double sample_period, double phase)
{
    double n = (phase + h) / sample_period;
    if (!(n <= MAX_SAMPLES_PER_STEP)) {       /* also NaN or inf */
        char bh[40], bn[40], bt[40];
        py_raise(r, PY_FLOATING_POINT_ERROR,
                 "step of %s s is %s samples of sample_period = %s s; at most %d per doStep "
                 "(take shorter communication steps)", py_fmt(bh, sizeof bh, "%g", h),
                 py_fmt(bn, sizeof bn, "%.3g", n), py_fmt(bt, sizeof bt, "%g", sample_period),
                 MAX_SAMPLES_PER_STEP);
    }
}

#endif
