"""An independent integration of the plant (for the step-size test and the benchmark's
accuracy figure): scipy's DOP853 at tight tolerance (rtol 1e-11), restarted at every
friction-mode change located by its own event finder.  Shares only the physics (``PlantModel``) with
the FMU.  Also the case both integrate: valve commands held for 5 ms over a 0.6 s run
with wall contacts, stick phases and flow reversals."""
import math

import numpy as np
from scipy.integrate import solve_ivp

from fmu_src.pneumatic_impedance.conventions import volts_to_opening
from fmu_src.pneumatic_impedance.plant.dynamics import (SLIDE_NEG, SLIDE_POS, SPOOL_NOMINALS, STATE_NOMINALS,
                                                        STUCK, V, PlantModel)
from fmu_src.pneumatic_impedance.plant.simulator import play
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES

PLANT = dict(x0=0.045, pa0=2e5, pb0=2.2e5, wall_on=True, wall_position=0.0556)
"""Plant parameters of the step-size case."""
HOLD = 5e-3
"""Seconds each valve command is held."""
DURATION = 0.6


def commands(t):
    """Valve commands, constant over each 5 ms, so every step size sees the same input."""
    s = 0.4 * math.sin(2 * math.pi * 1.5 * (HOLD * math.floor(t / HOLD + 1e-9)))
    return 5 + s, 5 - s


def reference_run(params: dict, commands, hold: float, duration: float, rtol=1e-11, method="DOP853",
                  feedback=None):
    """Plant response to valve commands ``commands(t) -> (ua, ub)`` held for ``hold`` seconds,
    or, with ``feedback``, to ``feedback(t, state) -> (ua, ub)`` (a controller in the loop;
    ``commands`` is then unused).  ``rtol``, ``method``: scipy's ``solve_ivp`` (DOP853 at
    1e-11 unless told).  Returns (times, states) at every multiple of ``hold``."""
    p = PLANT_VARIABLES.checked(params, "parameter")
    m = PlantModel(p)
    y = np.array([p["x0"], p["v0"], p["pa0"], p["pb0"], 0, 0, 0, 0], dtype=float)
    mode = m.mode_from_rest(m.applied_force(list(y), 0.0))
    z = [0.0, 0.0]
    atol = rtol * np.array(STATE_NOMINALS + SPOOL_NOMINALS + SPOOL_NOMINALS)
    width = 2 * p["valve_hysteresis"]
    n = int(round(duration / hold))
    times, states = [0.0], [y.copy()]
    for k in range(n):
        t, t_end = k * hold, (k + 1) * hold
        ua, ub = commands(t) if feedback is None else feedback(t, y)
        z = [play(z[0], volts_to_opening(ua), width), play(z[1], volts_to_opening(ub), width)]
        if mode == STUCK or y[V] == 0.0:
            mode = m.mode_from_rest(m.applied_force(list(y), 0.0))
        while t < t_end:
            def rhs(_t, yy, mode=mode):
                return m.derivatives(list(yy), mode, z[0], z[1], 0.0)
            if mode == STUCK:
                def e1(_t, yy):
                    return m.applied_force(list(yy), 0.0) - m.fs_pos

                def e2(_t, yy):
                    return m.applied_force(list(yy), 0.0) + m.fs_neg
                e1.direction, e2.direction = 1, -1
                events = [e1, e2]
            else:
                def ev(_t, yy):
                    return yy[V]
                ev.direction = -1 if mode == SLIDE_POS else 1
                events = [ev]
            for e in events:
                e.terminal = True
            sol = solve_ivp(rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol, events=events,
                            max_step=1e-3)
            if sol.status == 1:  # a mode change
                t = float(sol.t[-1])
                y = sol.y[:, -1].copy()
                if mode == STUCK:  # the event says which way it breaks away
                    mode = SLIDE_POS if len(sol.t_events[0]) else SLIDE_NEG
                else:
                    y[V] = 0.0
                    mode = m.mode_from_rest(m.applied_force(list(y), 0.0))
            else:
                t, y = t_end, sol.y[:, -1].copy()
        times.append(t_end)
        states.append(y.copy())
    return np.array(times), np.array(states)
