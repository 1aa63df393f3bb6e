"""What the command line accepts: every option's value parsed and checked against the
declarations before anything is built or run; a mistake is one UsageError line naming the
option, the value and what is allowed."""
from __future__ import annotations

import difflib
import math
from pathlib import Path

from .paper.scenarios import FMU_KINDS, declarations_of

class UsageError(ValueError):
    """A user's mistake on the command line: reported in one line, exit code 2."""


def settable(fmu: str) -> list:
    return declarations_of(fmu).names("parameter")


def check_name(option: str, key: str, scenario=None) -> tuple:
    """(fmu, name) of ``FMU.NAME``, or UsageError with the nearest names."""
    fmu, dot, name = key.partition(".")
    if not dot or fmu not in FMU_KINDS or not name:
        close = difflib.get_close_matches(key, [f"{f}.{n}" for f in FMU_KINDS for n in settable(f)], 3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise UsageError(f"{option} {key!r}: a name is FMU.NAME with FMU one of plant, controller, reference{hint}")
    decls = declarations_of(fmu)
    if name not in decls.by_name or decls[name].causality != "parameter":
        if name in decls.by_name:
            raise UsageError(f"{option} {key}: {name} is a {decls[name].causality} of the {fmu}, not a parameter "
                             f"(`python -m harness params {fmu}` lists the parameters)")
        close = difflib.get_close_matches(name, settable(fmu), 3)
        hint = f"; did you mean {', '.join(f'{fmu}.{c}' for c in close)}?" if close else \
            f"; `python -m harness params {fmu}` lists them"
        raise UsageError(f"{option} {key}: the {fmu} has no parameter {name!r}{hint}")
    if fmu == "reference" and scenario is not None:
        allowed = list(scenario.reference_settings())
        if name not in allowed:
            raise UsageError(f"{option} {key}: the {scenario.name} scenario's reference takes "
                             f"{', '.join('reference.' + a for a in allowed)}")
    return fmu, name


def parse_value(option: str, key: str, text: str, shown: str = ""):
    """``text`` as the declared type of ``key`` (FMU.NAME), range-checked; errors name
    ``option`` and ``shown`` (default: key=text)."""
    from fmu_src.pneumatic_impedance.declarations import RangeError
    shown = shown or f"{key}={text}"
    fmu, name = key.split(".", 1)
    var = declarations_of(fmu)[name]
    raw = text.strip()
    if var.type == "Boolean":
        low = raw.lower()
        if low not in ("true", "false", "1", "0", "on", "off", "yes", "no"):
            raise UsageError(f"{option} {shown}: a Boolean is true or false")
        value = low in ("true", "1", "on", "yes")
    elif var.labels and raw in var.labels:
        value = var.labels.index(raw) + 1
    else:
        try:
            value = float(raw)
        except ValueError:
            kinds = f" or one of {', '.join(var.labels)}" if var.labels else ""
            raise UsageError(f"{option} {shown}: not a number{kinds}; allowed {var.range_text()} {var.unit}") \
                from None
    try:
        return var.check(value)
    except RangeError as e:
        raise UsageError(f"{option} {shown}: {e}") from None


def parse_settings(option: str, items, scenario=None) -> dict:
    """``["plant.p_supply=7e5", ...]`` -> {"plant.p_supply": 7e5, ...}, every name and value checked."""
    out = {}
    for item in items:
        key, eq, text = item.partition("=")
        if not eq or not text.strip():
            raise UsageError(f"{option} {item!r}: write FMU.NAME=VALUE, e.g. controller.psum=5e5")
        fmu, name = check_name(option, key.strip(), scenario)
        out[f"{fmu}.{name}"] = parse_value(option, f"{fmu}.{name}", text)
    return out


def number_list(option: str, text: str, positive: bool = False) -> list:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"{option} {text!r}: a comma-separated list of numbers, e.g. 0.5,1,2") from None
    if not values or not all(math.isfinite(v) and (v > 0 or not positive) for v in values):
        raise UsageError(f"{option} {text!r}: a comma-separated list of {'positive ' if positive else ''}numbers")
    return values


def check_positive(option: str, value, integer: bool = False, allow_zero: bool = False) -> None:
    if value is None:
        return
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise UsageError(f"{option} {value:g}: must be {'>= 0' if allow_zero else '> 0'}")


MAX_STEPS = 1e7
"""Communication steps one run may take: the master keeps every recorded row in memory
(about 0.3 KB a step with every output recorded, so 3 GB at this bound)."""


def check_timing(step: float, duration: float) -> None:
    check_positive("--step", step)
    check_positive("--duration", duration)
    n = round(duration / step)
    if n > MAX_STEPS:
        raise UsageError(f"--duration {duration:g}: {n:.3g} steps of {step:g} s; a run records every step "
                         f"in memory, at most {MAX_STEPS:g} (a longer run: split it, or a longer --step)")
    if n < 1 or abs(n * step - duration) > 1e-9 * duration:
        near = nearby_steps(step, duration)
        hint = f" (e.g. --step {' or --step '.join(f'{s:g}' for s in near)})" if near else ""
        raise UsageError(f"--step {step:g}: must divide the duration {duration:g} s into whole steps{hint}")


def nearby_steps(step: float, duration: float) -> list:
    """Round steps that divide ``duration`` into whole steps, nearest ``step``: the nearest
    below it and the nearest above it among numbers of as few significant digits as will do
    (0.0007 in 4 s: 0.0005 and 0.0008)."""
    e = math.floor(math.log10(step))
    for digits in (1, 2, 3):
        unit = 10.0 ** (e - digits + 1)
        base = round(step / unit)
        cands = [float(f"{(base + d) * unit:.{digits + 2}g}") for d in range(1 - base, 10 ** digits)]
        good = [s for s in cands if s > 0 and _divides(s, duration)]
        below = [s for s in good if s < step]
        above = [s for s in good if s > step and s <= duration]
        near = ([max(below)] if below else []) + ([min(above)] if above else [])
        if near:
            return near
    return []


def _divides(step: float, duration: float) -> bool:
    n = round(duration / step)
    return n >= 1 and abs(n * step - duration) <= 1e-9 * duration


def check_output(option: str, folder: Path) -> None:
    """``folder`` exists (created if need be) and a file can be written in it."""
    import tempfile
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{option} {folder}: is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as e:
        raise UsageError(f"{option} {folder}: cannot write there ({e.strerror or e})") from None


def check_fmu_file(option: str, path: Path) -> None:
    import zipfile
    if not path.is_file():
        raise UsageError(f"{option} {path}: no such file")
    try:
        with zipfile.ZipFile(path) as z:
            z.getinfo("modelDescription.xml")
    except (zipfile.BadZipFile, KeyError):
        raise UsageError(f"{option} {path}: not an FMU (a zip with modelDescription.xml)") from None


def check_wall(scenario) -> None:
    """A wall after the start position (on it for the pressure experiment, which presses the
    piston onto it) and within the stroke."""
    wall = scenario.wall_position()
    if wall is None:
        return
    x0 = scenario.reference(0.0)[0]
    stroke = scenario.merged("plant")["stroke"]
    on_it = scenario.pressure_demand is not None
    if not (x0 <= wall if on_it else x0 < wall) or wall > stroke:
        raise UsageError(f"--wall-position / plant.wall_position {wall:g} m: the wall must lie in "
                         f"{'[' if on_it else '('}{x0:g}, {stroke:g}] m, after the start position and "
                         "within the stroke")


REFERENCE_SAMPLES = 2001
"""Points at which the reference is read over the run to find its travel."""


def reference_travel(scenario) -> tuple:
    """(lowest, highest) position the scenario's reference asks for over its run."""
    n = REFERENCE_SAMPLES
    xs = [scenario.reference(scenario.duration * i / (n - 1))[0] for i in range(n)]
    return min(xs), max(xs)


def check_scenario(scenario) -> list:
    """What a run can mean: a reference outside the stroke is refused (one line: nothing it
    gives could be compared with the reference); a wall the reference never reaches, and a
    controller whose model of the plant differs from the plant's settings, are warnings (the
    run still means something: a free-motion run, a robustness test).  Returns the warnings."""
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    plant, controller = scenario.merged("plant"), scenario.merged("controller")
    lo, hi = reference_travel(scenario)
    stroke = plant["stroke"]
    if lo < 0.0 or hi > stroke:
        raise UsageError(f"reference: it runs from {lo * 1e3:.4g} to {hi * 1e3:.4g} mm, outside the stroke "
                         f"[0, {stroke * 1e3:g}] mm of plant.stroke; the piston cannot follow it "
                         "(reference.* settings)")
    warnings = []
    wall = scenario.wall_position()
    if wall is not None and scenario.pressure_demand is None and hi < wall:
        warnings.append(f"the reference reaches at most {hi * 1e3:.4g} mm and never the wall at {wall * 1e3:.4g} mm: "
                        "no contact is expected, and the contact figures will be none")
    for v in CONTROLLER_VARIABLES:
        if v.group == "model" and v.name in plant and controller[v.name] != plant[v.name]:
            warnings.append(f"controller.{v.name} = {controller[v.name]:g} {v.unit} differs from plant.{v.name} = "
                            f"{plant[v.name]:g} {v.unit}: the controller's model is not the plant "
                            "(docs/integration.md); running as set")
    return warnings
