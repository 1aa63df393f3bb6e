"""The controller's safe state in words, once: every description of it (faults.md, the
report, the run summary, the figures' legends, the docs) quotes ``SAFE_STATE``, built from
the controller's own ``SAFE_VOLTS`` (the valve command of its safe state), so that what is
said is what the FMU does."""
from __future__ import annotations

from fmu_src.pneumatic_impedance.controller.controller import SAFE_VOLTS

SAFE_STATE = f"both chambers vented (valves at {SAFE_VOLTS:g} V)"
"""What the monitor's trip leaves: both valves fully open to exhaust, latched."""

FAULT_NAMES = {1: "a measurement not finite", 2: "a measurement out of range", 3: "position frozen",
               4: "pressure tracking lost", 5: "valve commands oscillating"}
"""Monitor codes of the controller's ``fault`` output; every one leads to ``SAFE_STATE``."""


def codes_text() -> str:
    """The monitor codes and where they lead, in one sentence (faults.md)."""
    return ("Monitor codes: " + ", ".join(f"{c} {n}" for c, n in FAULT_NAMES.items())
            + f"; each leaves the controller in its safe state: {SAFE_STATE}, latched.")
