"""Sign conventions, written once.  Every module, FMU and report follows these.

Position ``x`` (m)
    0 at the fully retracted end stop, ``stroke`` at the fully extended one.
    Positive ``x`` and positive velocity mean the rod moves *out*
    (chamber a, the cap side, grows; chamber b, the rod side, shrinks).
    The contact wall stands at ``wall_position`` on the positive side.

Chambers
    ``a`` is the cap side (piston area Aa), ``b`` the rod side (Ab = Aa - Ar).
    Va = V0a + Aa x,  Vb = V0b + Ab (stroke - x).

Forces (N)
    Positive force pushes toward positive ``x``.
    Actuator force (18): F = Pa Aa - Pb Ab - Patm Ar.
    Fe is the force of the environment on the actuator: a wall at positive ``x``
    gives Fe <= 0.  ``f_ext`` (plant input) follows the same rule.
    ``f_contact`` and ``f_loadcell`` are the *magnitude* of the wall's push
    (compression of the load cell), so they are >= 0; Fe = -f_contact.
    Coulomb friction values ``coulomb_friction_pos/neg`` are positive
    magnitudes for motion in the positive / negative direction.

Mass flow (kg/s)
    Positive into the chamber.  Valve orifice area A (13)-(14) is signed:
    A > 0 connects supply to chamber, A < 0 connects chamber to exhaust.

Valve command (V)
    0..10 V, 5 V is the closed centre.  Above 5 V the spool opens supply to the
    chamber (A > 0), below 5 V the chamber to exhaust (A < 0); 10 V and 0 V are
    fully open.  The command maps linearly onto the signed area.

Pressures (Pa) are absolute everywhere, sensors included.
"""

VALVE_CENTRE_VOLTS = 5.0
"""Closed-centre command (V)."""
VALVE_SPAN_VOLTS = 5.0
"""Volts from the centre to a fully open spool."""
VALVE_MIN_VOLTS = 0.0
VALVE_MAX_VOLTS = 10.0


def volts_to_opening(u_volts: float) -> float:
    """Valve command (V) to the signed, normalised spool opening in [-1, 1]."""
    z = (u_volts - VALVE_CENTRE_VOLTS) / VALVE_SPAN_VOLTS
    return -1.0 if z < -1.0 else (1.0 if z > 1.0 else z)


def opening_to_volts(z: float) -> float:
    """Signed, normalised spool opening to the valve command (V), clipped."""
    u = VALVE_CENTRE_VOLTS + VALVE_SPAN_VOLTS * z
    return VALVE_MIN_VOLTS if u < VALVE_MIN_VOLTS else min(u, VALVE_MAX_VOLTS)


def contact_force_magnitude(fe: float) -> float:
    """Load-cell reading (compression, >= 0) from the environment force Fe."""
    return -fe if fe < 0.0 else 0.0
