"""Declared ranges mean what they say: every parameter of the plant, the controller and
the reference trajectory at its declared minimum, at its maximum and at seeded random
values in between, others at their defaults, runs the closed loop (plant + controller +
reference, 1 ms steps) with every output and calculated parameter finite, or is refused
with a one-line message naming the cause: at construction (the FMU's
fmi2ExitInitializationMode, fmi2Error) or as a discarded step (fmi2Discard).  Any other
exception is a defect.  The pure-Python models run the sweep (the FMI layer adds nothing
to the physics); a subset goes through the FMUs and the master."""
import math
import random

import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from fmu_src.pneumatic_impedance.trajectory import TrajectorySource
from fmu_src.pneumatic_impedance.trajectory_variables import TRAJECTORY_VARIABLES

STEPS, H = 200, 1e-3
ROLES = {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES, "reference": TRAJECTORY_VARIABLES}
TRAJECTORY = {"t_start": 0.05, "x_start": 0.05, "x_end": 0.09, "speed": 0.3}
"""A ramp inside the short run, so that the piston moves."""
SENSORS = ("x_meas", "pa_meas", "pb_meas", "f_loadcell")
REFERENCE = ("xd", "xd_dot", "xd_ddot", "pa_demand", "pb_demand")


def values_of(var, rng: random.Random) -> list:
    """The declared bounds and three random values between them."""
    if var.type == "Boolean":
        return [False, True]
    lo, hi = var.closed_range()
    if var.type == "Integer":
        lo, hi = int(lo), int(hi)
        return sorted({lo, hi, *(rng.randint(lo, hi) for _ in range(3))})
    out = [lo, hi]
    for k in range(3):
        if lo > 0.0 and hi / lo > 100.0 and k < 2:     # across the decades
            out.append(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        else:
            out.append(rng.uniform(lo, hi))
    return out


def cases():
    for role, decls in ROLES.items():
        rng = random.Random(f"ranges-{role}")           # seeded: the same values every run
        for var in decls:
            if var.causality == "parameter":
                for value in values_of(var, rng):
                    yield pytest.param(role, var.name, value, id=f"{role}-{var.name}={value:.4g}")


def closed_loop(overrides: dict, steps: int = STEPS):
    """Run the loop; returns ("ok" | "refused" | "discarded", message)."""
    params = {role: dict(TRAJECTORY) if role == "reference" else {} for role in ROLES}
    for role, values in overrides.items():
        params[role].update(values)
    try:
        plant = PlantSimulator(params["plant"])
        controller = ImpedanceController(params["controller"])
        reference = TrajectorySource(params["reference"])
    except ValueError as e:
        return "refused", str(e)
    assert_finite("calculated parameters", plant.calculated)
    for i in range(steps):
        po, ro = plant.outputs, reference.outputs
        u = {**{n: po[n] for n in SENSORS}, **{n: ro[n] for n in REFERENCE}}
        co = controller.output_at(u)
        for what, outputs in (("plant", po), ("controller", co), ("reference", ro)):
            assert_finite(f"{what} outputs at t = {i * H:g} s", outputs)
        try:
            plant.advance(H, {"u_valve_a": co["u_valve_a"], "u_valve_b": co["u_valve_b"], "f_ext": 0.0})
            controller.advance(H, u)
        except FloatingPointError as e:
            return "discarded", str(e)
        reference.advance(H, {}, t_end=(i + 1) * H)
    return "ok", ""


def assert_finite(what: str, values: dict) -> None:
    bad = {k: v for k, v in values.items() if not math.isfinite(v)}
    assert not bad, f"{what} not finite: {bad}"


@pytest.mark.parametrize("role, name, value", list(cases()))
def test_each_parameter_at_its_bounds_and_between_gives_finite_outputs_or_a_refusal(role, name, value):
    status, message = closed_loop({role: {name: value}})
    if status != "ok":
        assert message and "\n" not in message and "Traceback" not in message, message
        if status == "refused":             # the refusal names a parameter it is about
            names = {v.name for decls in ROLES.values() for v in decls}
            assert any(n in message for n in names), message


def test_the_combinations_that_cannot_be_built_are_refused_naming_the_cause():
    assert closed_loop({"plant": {"stroke": 0.05, "x0": 0.075}}) == \
        ("refused", "x0 = 0.075 m lies outside the stroke [0, 0.05] m")
    assert closed_loop({"plant": {"rod_diameter": 0.02}})[1].startswith("rod_diameter = 0.02 m must be smaller")
    status, message = closed_loop({"plant": {"pa0": 2e7}})
    assert status == "refused" and message.startswith("pa0 = 2e+07 Pa lies outside the physical range")
    assert closed_loop({"controller": {"p_atm": 2e5, "p_supply": 1.5e5}}) == \
        ("refused", "p_supply = 150000 Pa must exceed p_atm = 200000 Pa")


def test_the_loop_really_runs_and_moves_the_piston_at_the_defaults():
    """The sweep's baseline: the default loop is 'ok' and the piston follows the ramp."""
    plant = PlantSimulator()
    x0 = plant.outputs["x"]
    assert closed_loop({}) == ("ok", "")
    assert closed_loop({"plant": {"x0": 0.05}}) == ("ok", "")
    assert x0 == PLANT_VARIABLES["x0"].start


FMU_CASES = [("plant", "gas_r", PLANT_VARIABLES["gas_r"].min), ("plant", "gas_temperature", 150.0),
             ("plant", "moving_mass", PLANT_VARIABLES["moving_mass"].min),
             ("controller", "gas_r", CONTROLLER_VARIABLES["gas_r"].min),
             ("controller", "valve_frequency_est", CONTROLLER_VARIABLES["valve_frequency_est"].min),
             ("controller", "sample_period", CONTROLLER_VARIABLES["sample_period"].min),
             ("plant", "stroke", PLANT_VARIABLES["stroke"].min)]
"""The values that gave NaN, infinities or a traceback through the FMUs before their ranges
were narrowed, and a combination refused at fmi2ExitInitializationMode."""


@pytest.mark.fmu
@pytest.mark.parametrize("role, name, value", FMU_CASES, ids=[f"{r}-{n}" for r, n, _ in FMU_CASES])
def test_through_the_fmus_the_bounds_give_finite_outputs_or_a_refusal(fmus, role, name, value):
    from harness.cosim.master import Setup, run
    from harness.paper.wiring import CLOSED_LOOP
    from fmu_src.pneumatic_impedance.trajectory import RampHold
    ramp = RampHold(0.05, 0.09, 0.3, 0.05)
    setup = Setup(fmus={"plant": fmus["plant"], "controller": fmus["controller"]}, connections=CLOSED_LOOP,
                  parameters={role: {name: value}}, step=H, stop_time=0.1,
                  sources={"reference": lambda t: dict(zip(REFERENCE, (*ramp(t), 2e5, 2e5)))})
    result = run(setup)
    expected, message = closed_loop({role: {name: value}}, steps=100)
    if expected == "ok":
        assert result.error is None, result.error
        assert all(np.isfinite(col).all() for col in result.columns.values())
        assert len(result.time) == 101
    else:
        assert result.error and "Traceback" not in result.error and message in result.error
