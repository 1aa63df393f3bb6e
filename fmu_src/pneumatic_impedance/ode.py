"""Error-controlled Dormand-Prince 5(4) integration with event location.

Plain Python over short lists of floats: for a handful of states (the plant
integrates four) this is faster than numpy and keeps the FMU free of anything but
the standard library.  The integrator stops at the first event (a sign change of
one of the named event functions), located to ``event_tol`` seconds by the Illinois
method on re-taken partial steps, and returns the state just past it, so the caller
can switch a discrete mode and go on with a right-hand side that is smooth again.
``plant/native/ode.h`` mirrors this module for the plant's compiled step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Mapping, Optional, Sequence

# Dormand-Prince coefficients (Hairer, Norsett & Wanner, Solving ODEs I, table 5.2)
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40

# The step-size control (``integrate``); native/ode.h has the same constants by name
STEP_SAFETY = 0.9
"""Factor on the step size the error estimate predicts for an error norm of 1, so that the
next step is accepted with some margin."""
STEP_EXPONENT = -0.2
"""-1/5: the local error of the embedded 4th-order estimate grows as h**5, so the step
size for an error norm of 1 is h * norm ** (-1/5)."""
STEP_MIN_FACTOR = 0.2
"""The most a step size shrinks by at once (a rejected trial step, or after an accepted one)."""
STEP_MAX_FACTOR = 5.0
"""The most a step size grows by after an accepted step (also after one without error)."""
STEP_FAILED_ERROR_NORM = 1e10
"""The error norm of a trial step that overflowed or left the physical states: so large
that the step shrinks by STEP_MIN_FACTOR and is retried."""
STEP_END_SLACK = 1e-12
"""A step within this fraction of the time left is stretched to end exactly at t_end."""

Rhs = Callable[[float, List[float]], List[float]]
Event = Callable[[List[float]], float]


class StepSizeUnderflow(FloatingPointError):
    """The error control asked for a step below the smallest allowed one."""


class TooManySteps(FloatingPointError):
    """The step budget ran out: the problem is too stiff for this explicit method (a
    host must get an answer, a discarded step, rather than wait without end)."""


class StepBudget:
    """Internal steps (tried, accepted or not) left to several ``integrate`` calls together,
    e.g. all the pieces between the events of one communication step."""

    __slots__ = ("left", "subject")

    def __init__(self, steps: int, subject: str = "the problem"):
        self.left, self.subject = steps, subject

    def spend(self, t: float, h: float) -> None:
        """Take one step from the budget; TooManySteps once it is used up."""
        self.left -= 1
        if self.left < 0:
            raise TooManySteps(f"the internal step budget ran out at t = {t:.9g} s "
                               f"(step size {h:.3g} s): {self.subject} is too stiff for these parameters")


@dataclass
class OdeResult:
    """Where ``integrate`` stopped.

    ``event`` names the event function that fired (``event_index`` its position), or is
    None when ``t_end`` was reached; then ``dydt`` is f(t_end, y), Dormand-Prince's last
    stage (free), else None.  ``h_next``: the step size to go on with."""

    t: float
    y: List[float]
    h_next: float
    event: Optional[str] = None
    event_index: Optional[int] = None
    dydt: Optional[List[float]] = None

    @property
    def reached_end(self) -> bool:
        return self.event is None


def dopri_step(f: Rhs, t: float, y: List[float], k1: List[float], h: float,
               t_new: Optional[float] = None):
    """One Dormand-Prince step of size ``h`` from ``t``; returns (y_new, k7 = f(t_new, y_new),
    error vector).  ``t_new`` (default t + h) lets the caller land exactly on a step end."""
    n = range(len(y))
    k2 = f(t + C2 * h, [y[i] + h * A21 * k1[i] for i in n])
    k3 = f(t + C3 * h, [y[i] + h * (A31 * k1[i] + A32 * k2[i]) for i in n])
    k4 = f(t + C4 * h, [y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]) for i in n])
    k5 = f(t + C5 * h, [y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]) for i in n])
    t_end = t + h if t_new is None else t_new
    k6 = f(t_end, [y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
                   for i in n])
    y_new = [y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]) for i in n]
    k7 = f(t_end, y_new)
    err = [h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
           for i in n]
    return y_new, k7, err


def error_norm(err: Sequence[float], y0: Sequence[float], y1: Sequence[float],
               rtol: float, atol: Sequence[float]) -> float:
    """Hairer's RMS norm of the local error, scaled by atol + rtol |y|."""
    s = 0.0
    for e, a, b, at in zip(err, y0, y1, atol):
        sc = at + rtol * max(abs(a), abs(b))
        s += (e / sc) ** 2
    return math.sqrt(s / len(err))


def integrate(f: Rhs, t: float, y: List[float], t_end: float, h: float, *, rtol: float,
              atol: Sequence[float], h_max: float, events: Optional[Mapping[str, Event]] = None,
              event_tol: float = 1e-10, h_min: float = 1e-14, budget: Optional[StepBudget] = None,
              dydt: Optional[List[float]] = None) -> OdeResult:
    """Integrate dy/dt = f(t, y) from ``t`` to ``t_end`` or to the first event.

    ``events``: name -> g(y); an event is a sign change of g (or g reaching zero from a
    nonzero value) over an accepted step; the first in the mapping's order wins.
    ``h``: the first step size to try.  ``dydt``: f(t, y), where the caller has it already.
    Raises FloatingPointError for a non-finite state, StepSizeUnderflow when the error
    control cannot make progress, and TooManySteps when ``budget`` runs out.
    """
    names = list(events) if events else []
    funcs = [events[n] for n in names]
    k1 = f(t, y) if dydt is None else dydt
    g_old = [g(y) for g in funcs]
    h = min(max(h, h_min), h_max)
    while t < t_end:
        if budget is not None:
            budget.spend(t, h)
        remaining = t_end - t
        last = h >= remaining * (1.0 - STEP_END_SLACK)
        h_try = remaining if last else h
        t_new = t_end if last else t + h_try
        try:
            y_new, k7, err = dopri_step(f, t, y, k1, h_try, t_new)
            en = error_norm(err, y, y_new, rtol, atol)
        except FloatingPointError:
            en = math.inf  # a stage left the physical states (e.g. a negative volume)
        if not math.isfinite(en):
            en = STEP_FAILED_ERROR_NORM  # overflow or an unphysical stage in a too-large trial step: shrink and retry
        if en > 1.0:
            h = h_try * max(STEP_MIN_FACTOR, STEP_SAFETY * en ** STEP_EXPONENT)
            if h < h_min:
                raise StepSizeUnderflow(f"step size {h:.3g} s below {h_min:g} s at t = {t:.9g} s")
            continue
        for i, g in enumerate(funcs):
            g_new = g(y_new)
            if g_old[i] != 0.0 and (g_new == 0.0 or (g_new > 0.0) != (g_old[i] > 0.0)):
                tau, y_ev = _locate(f, t, y, k1, h_try, g, g_old[i], g_new, y_new, event_tol)
                return OdeResult(t + tau, y_ev, max(h_try, h_min), names[i], i)
        factor = (STEP_MAX_FACTOR if en == 0.0
                  else min(STEP_MAX_FACTOR, max(STEP_MIN_FACTOR, STEP_SAFETY * en ** STEP_EXPONENT)))
        t = t_new
        y, k1 = y_new, k7
        if not all(map(math.isfinite, y)):
            raise FloatingPointError(f"non-finite state at t = {t:.9g} s")
        g_old = [g(y) for g in funcs]
        h = min(h_try * factor, h_max)
    return OdeResult(t, y, h, dydt=k1)


def _locate(f, t0, y0, k1, h, g, g0, g1, y1, tol):
    """Illinois regula falsi on the step length; returns (tau, y(tau)) with tau just past the root."""
    lo, hi, g_lo, g_hi, y_hi = 0.0, h, g0, g1, y1
    side = 0
    for _ in range(60):
        if hi - lo <= tol:
            break
        tau = hi - g_hi * (hi - lo) / (g_hi - g_lo) if g_hi != g_lo else 0.5 * (lo + hi)
        if not (lo < tau < hi):
            tau = 0.5 * (lo + hi)
        y_tau, _, _ = dopri_step(f, t0, y0, k1, tau)
        g_tau = g(y_tau)
        if g_tau != 0.0 and (g_tau > 0.0) == (g0 > 0.0):
            lo, g_lo = tau, g_tau
            if side == -1:
                g_hi *= 0.5
            side = -1
        else:
            hi, g_hi, y_hi = tau, g_tau, y_tau
            if side == 1:
                g_lo *= 0.5
            side = 1
    return hi, y_hi
