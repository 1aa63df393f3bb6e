"""The master-side source of the reference trajectory (xd, xd', xd'') and pressure
demands; the shapes themselves live in ``fmu_src/pneumatic_impedance/trajectory.py``,
shared with the ReferenceTrajectory FMU that SSP-driven masters use."""
from fmu_src.pneumatic_impedance.trajectory import RampHold, Sine, SinePressure

__all__ = ["RampHold", "Sine", "SinePressure"]
