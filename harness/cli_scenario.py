"""A run's scenario from the command line: the scenario named, with every ``--set`` and
short option merged in and checked (each value against its declaration, the values
together against the models)."""
from __future__ import annotations

from dataclasses import replace

from .cli_input import UsageError, check_wall, parse_settings, parse_value
from .paper.scenarios import SCENARIOS, split_settings

SHORTHANDS = {"m": "controller.m", "b": "controller.b", "k": "controller.k",
              "wall_position": "plant.wall_position", "wall_stiffness": "plant.wall_stiffness"}
"""``run``'s short options and the setting each stands for."""


def scenario_from(args, name: str):
    """The scenario of ``name`` with every setting of the command line merged in, checked."""
    scenario = SCENARIOS[name]
    settings = parse_settings("--set", getattr(args, "settings", []), scenario)
    for short, key in SHORTHANDS.items():
        value = getattr(args, short, None)
        if value is not None:
            settings[key] = parse_value(f"--{short.replace('_', '-')}", key, repr(value), f"{value:g}")
    plant, controller, reference = split_settings(settings)
    scenario = scenario.with_settings(plant, controller, reference)
    _unused_shorthands(args, scenario)
    if getattr(args, "duration", None) is not None:
        scenario = replace(scenario, duration=args.duration)
    check_wall(scenario)
    check_models(scenario)
    return scenario, settings


def check_models(scenario) -> None:
    """Settings each in range but inconsistent together (x0 beyond the stroke, a rod as wide as
    the bore, a supply not above atmosphere): refused now, as the models would refuse them in
    the FMUs once the run had started."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    for option, build, params in (("--set plant.*", PlantSimulator, scenario.plant_parameters()),
                                  ("--set controller.*", ImpedanceController, scenario.controller_parameters())):
        try:
            build(params)
        except ValueError as e:              # RangeError included
            raise UsageError(f"{option}: {e}") from None


def _unused_shorthands(args, scenario) -> None:
    """A short option the scenario would not use is an error, not silently ignored."""
    from fmu_src.pneumatic_impedance.controller.variables import MODES
    mode = MODES[int(scenario.merged("controller")["mode"]) - 1]
    for short in ("m", "b", "k"):
        if getattr(args, short, None) is not None and mode == "pressure":
            raise UsageError(f"--{short}: the {scenario.name} scenario runs the controller in pressure mode, "
                             "which has no target impedance")
    for short in ("wall_position", "wall_stiffness"):
        if getattr(args, short, None) is not None and scenario.wall_position() is None:
            raise UsageError(f"--{short.replace('_', '-')}: the {scenario.name} scenario has no wall "
                             "(add --set plant.wall_on=true for one)")
