"""Work limits of one doStep, so that every FMI call returns in bounded time.

A communication step is refused before anything changes when it would take more
work than one call may do (more controller samples, more plant integration steps
than its budget); the FMU adapter answers fmi2Discard with the message, so a host
can go on with shorter steps.  The message names the step, not a symptom.
"""
from __future__ import annotations

MAX_SAMPLES_PER_STEP = 100_000
"""Controller samples one doStep may run (about 8 us each here: under 1 s a call)."""


class WorkLimitExceeded(FloatingPointError):
    """A doStep would need more work than one call may do (refused, nothing changed)."""


def check_samples(h: float, sample_period: float, phase: float = 0.0) -> None:
    """Refuse a step of ``h`` s that holds more than ``MAX_SAMPLES_PER_STEP`` samples."""
    n = (phase + h) / sample_period
    if not n <= MAX_SAMPLES_PER_STEP:        # also NaN or inf
        raise WorkLimitExceeded(
            f"step of {h:g} s is {n:.3g} samples of sample_period = {sample_period:g} s; "
            f"at most {MAX_SAMPLES_PER_STEP} per doStep (take shorter communication steps)")


def check_internal_steps(h: float, max_internal_step: float, max_internal_steps: int) -> None:
    """Refuse a step of ``h`` s that cannot be integrated within the budget of internal
    steps even at the largest internal step (a budget that would run out for sure)."""
    n = h / max_internal_step
    if not n <= max_internal_steps:
        raise WorkLimitExceeded(
            f"step of {h:g} s needs at least {n:.3g} internal steps of max_internal_step = "
            f"{max_internal_step:g} s; at most max_internal_steps = {max_internal_steps} per doStep "
            f"(take shorter communication steps)")
