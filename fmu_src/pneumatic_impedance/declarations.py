"""One declaration per FMU variable.

A :class:`Var` carries name, causality, type, unit, range, description and
start.  From it come the FMU's variables and modelDescription extras
(``fmi_adapter``), the range checks (:meth:`Var.check`), the default parameter
dictionaries of the models and the documentation tables
(:func:`markdown_table`).  The name is the same in Python, in the FMU and as
the CSV column.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Iterable, Optional, Sequence, Tuple, Union

Number = Union[float, int, bool]


def _inside(bound: float, toward: float) -> float:
    """The float next to an excluded ``bound`` on the side of ``toward``."""
    if bound == 0.0:
        return math.copysign(sys.float_info.min, toward)
    return math.nextafter(float(bound), toward)

# SI base-unit exponents (kg, m, s, A, K, rad) of every unit used; feeds <UnitDefinitions>.
UNITS = {
    "": None,        # a unit FMI cannot express (non-integer exponents): no unit attribute
    "1": {},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m2": {"m": 2},
    "m3": {"m": 3},
    "m3/s": {"m": 3, "s": -1},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "1/s": {"s": -1},
    "kg": {"kg": 1},
    "kg/s": {"kg": 1, "s": -1},
    "K": {"K": 1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Pa.s": {"kg": 1, "m": -1, "s": -1},
    "Pa.s2": {"kg": 1, "m": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "J/(kg.K)": {"m": 2, "s": -2, "K": -1},
}

DISPLAY_UNITS = {
    "Pa": {"kPa": (1e-3, 0.0), "bar": (1e-5, 0.0)},
    "m": {"mm": (1e3, 0.0)},
    "m/s": {"mm/s": (1e3, 0.0)},
    "m3": {"cm3": (1e6, 0.0)},
    "m3/s": {"l/min": (6e4, 0.0)},
    "K": {"degC": (1.0, -273.15)},
    "rad/s": {"rpm": (30.0 / math.pi, 0.0)},
}
"""Display units a host may offer: unit -> name -> (factor, offset), display = factor * value + offset."""


class RangeError(ValueError):
    """A value outside a variable's declared range, or not finite."""


@dataclass(frozen=True)
class Var:
    """Declaration of one FMU variable.

    ``causality`` is ``parameter``, ``input`` or ``output``.  ``depends_on``
    lists, for an output, the inputs it depends on directly (none: computed from
    states only).  ``labels`` names the values 1, 2, ... of an Integer choice; it stays a
    plain FMI Integer, since Ecos cannot set FMI Enumerations.
    ``strict_min``/``strict_max`` exclude the bound itself.
    """

    name: str
    causality: str
    unit: str
    description: str
    start: Optional[Number] = None
    min: Optional[float] = None
    max: Optional[float] = None
    type: str = "Real"
    nominal: Optional[float] = None
    variability: Optional[str] = None
    depends_on: Tuple[str, ...] = ()
    labels: Tuple[str, ...] = ()
    strict_min: bool = False
    strict_max: bool = False
    group: str = ""

    def __post_init__(self):
        if self.unit not in UNITS:
            raise ValueError(f"{self.name}: unit {self.unit!r} is not in UNITS")
        if self.causality not in ("parameter", "calculatedParameter", "input", "output"):
            raise ValueError(f"{self.name}: causality {self.causality!r}")
        if self.causality in ("parameter", "input") and self.start is None:
            raise ValueError(f"{self.name}: parameters and inputs need a start value")
        if self.labels:
            object.__setattr__(self, "min", 1)
            object.__setattr__(self, "max", len(self.labels))
        if self.start is not None and self.causality in ("parameter", "input"):
            self.check(self.start)

    @property
    def fmi_variability(self) -> str:
        if self.variability:
            return self.variability
        if self.causality in ("parameter", "calculatedParameter"):
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    def range_text(self) -> str:
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "+inf" if self.max is None else f"{self.max:g}"
        left = "(" if (self.strict_min or self.min is None) else "["
        right = ")" if (self.strict_max or self.max is None) else "]"
        return f"{left}{lo}, {hi}{right}"

    def closed_range(self) -> Tuple[float, float]:
        """(lo, hi) such that a finite x is allowed exactly when lo <= x <= hi: a strict bound
        moves to the next float inside (from 0: the smallest normal float, which every XML
        reader parses).  FMI 2.0 min and max are inclusive: the modelDescription declares
        these, so the range a host reads is the range the FMU checks."""
        lo = -math.inf if self.min is None else (_inside(self.min, math.inf)
                                                 if self.strict_min else float(self.min))
        hi = math.inf if self.max is None else (_inside(self.max, -math.inf)
                                                if self.strict_max else float(self.max))
        return lo, hi

    def check(self, value: Number) -> Number:
        """Return ``value`` converted to the variable's type, or raise RangeError."""
        if self.type == "Boolean":
            if isinstance(value, (bool, int)) and value in (0, 1, True, False):
                return bool(value)
            raise RangeError(f"{self.name} = {value!r}: a Boolean must be true or false")
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise RangeError(f"{self.name} = {value!r}: not a number") from None
        if not math.isfinite(x):
            raise RangeError(f"{self.name} = {x!r} is not finite; allowed range "
                             f"{self.range_text()} {self.unit}")
        lo, hi = self.closed_range()
        if not lo <= x <= hi:
            raise RangeError(f"{self.name} = {x:g} {self.unit} is outside the allowed range "
                             f"{self.range_text()} {self.unit}")
        if self.type == "Integer":
            if x != int(x):
                raise RangeError(f"{self.name} = {x!r}: must be a whole number")
            return int(x)
        return x

    def label(self, value: int) -> str:
        return self.labels[int(value) - 1] if self.labels else str(value)


@dataclass(frozen=True)
class Declarations:
    """All variables of one model, in value-reference order."""

    variables: Tuple[Var, ...]
    by_name: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        names = [v.name for v in self.variables]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"declared twice: {sorted(dup)}")
        object.__setattr__(self, "by_name", {v.name: v for v in self.variables})
        inputs = set(self.names("input"))
        for v in self.variables:
            missing = set(v.depends_on) - inputs
            if missing:
                raise ValueError(f"{v.name} depends on undeclared inputs {sorted(missing)}")

    def __iter__(self):
        return iter(self.variables)

    def __getitem__(self, name: str) -> Var:
        return self.by_name[name]

    def names(self, causality: str) -> list:
        return [v.name for v in self.variables if v.causality == causality]

    def defaults(self, causality: str) -> dict:
        """Start values of all variables of one causality (a model's default dict)."""
        return {v.name: v.start for v in self.variables if v.causality == causality}

    def checked(self, values: dict, causality: Optional[str] = None) -> dict:
        """Defaults overridden by ``values``, every value range-checked."""
        out = {v.name: v.start for v in self.variables if v.causality in ("parameter", "input")
               and (causality is None or v.causality == causality)}
        for name, value in values.items():
            if name not in out:
                raise KeyError(f"unknown variable {name!r}; known: {sorted(out)}")
            out[name] = self.by_name[name].check(value)
        return out


def markdown_table(decls: Iterable[Var],
                   causalities: Sequence[str] = ("parameter", "calculatedParameter", "input", "output")) -> str:
    """A Markdown table of the variables, for docs/variables.md and the FMU documentation."""
    rows = ["| name | causality | unit | start | range | description |",
            "|---|---|---|---|---|---|"]
    for v in decls:
        if v.causality not in causalities:
            continue
        start = "" if v.start is None else (v.label(v.start) if v.labels else f"{v.start:g}"
                                            if not isinstance(v.start, bool) else str(v.start).lower())
        unbounded = v.min is None and v.max is None
        rng = "" if v.type == "Boolean" or unbounded else (", ".join(v.labels) if v.labels else v.range_text())
        desc = v.description.replace("|", "\\|")
        rows.append(f"| `{v.name}` | {v.causality} | {v.unit} | {start} | {rng} | {desc} |")
    return "\n".join(rows)
