/* Sign conventions of the valve command: mirrors conventions.py (its constants and the
 * opening <-> volts maps). */
#ifndef CONVENTIONS_H
#define CONVENTIONS_H

#include "pymath.h"

#define VALVE_CENTRE_VOLTS 5.0   /* closed-centre command (V) */
#define VALVE_SPAN_VOLTS 5.0     /* volts from the centre to a fully open spool */
#define VALVE_MIN_VOLTS 0.0
#define VALVE_MAX_VOLTS 10.0

/* volts_to_opening: valve command (V) to the signed, normalised spool opening in [-1, 1] */
static inline double volts_to_opening(double u_volts)
{
    double z = (u_volts - VALVE_CENTRE_VOLTS) / VALVE_SPAN_VOLTS;
    return z < -1.0 ? -1.0 : (z > 1.0 ? 1.0 : z);
}

/* opening_to_volts: signed, normalised spool opening to the valve command (V), clipped */
static inline double opening_to_volts(double z)
{
    double u = VALVE_CENTRE_VOLTS + VALVE_SPAN_VOLTS * z;
    return u < VALVE_MIN_VOLTS ? VALVE_MIN_VOLTS : py_min(u, VALVE_MAX_VOLTS);
}

#endif
