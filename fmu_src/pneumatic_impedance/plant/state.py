"""All of the plant's state in one object, so that rollback, get_state and set_state
each take it whole and no field can be forgotten by one of them."""
from __future__ import annotations

import random
from dataclasses import dataclass, fields
from typing import Dict, List, Optional


@dataclass
class PlantState:
    """The plant at a communication point (``simulator.PlantSimulator`` advances it)."""

    t: float
    """Time (s)."""
    y: List[float]
    """Integrated states x, v, pa, pb (``dynamics.X`` .. ``dynamics.PB``)."""
    spools: List[float]
    """Spool openings and rates za, za', zb, zb' (closed-form response, not integrated)."""
    mode: int
    """Friction mode: ``dynamics.SLIDE_POS``, ``STUCK`` or ``SLIDE_NEG``."""
    z_cmd: List[float]
    """Spool commands after the hysteresis (play operator), a and b."""
    h: float
    """Internal step size carried from step to step."""
    f_ext: float
    """External force the outputs were computed for (N)."""
    n_events: int
    """Events located so far (friction-mode changes, contacts)."""
    ps: float
    """Supply pressure (Pa): the parameter, or atmospheric once the supply fault struck."""
    x_frozen: Optional[float]
    """The frozen position reading of the sensor fault, once it struck."""
    h_last: float
    """Length of the last communication step (the position spike lasts one)."""
    last_rates: Optional[list]
    """[f(t, y) at the end of the last step, mode, f_ext, ps it holds for], or None before the
    first step: the next step's first stage where nothing it depends on has changed."""
    rng: random.Random
    """Sensor-noise generator."""
    outputs: Dict[str, float]
    """Output values at ``t`` for ``f_ext``."""

    def copy(self) -> "PlantState":
        """A copy the next step may change while this one stays as it was: every field is
        a value or is replaced whole by a step, except ``y`` (an event zeroes ``v`` in
        place).  The noise generator is shared: a step draws from it only once it has
        succeeded, so a rolled-back step leaves it untouched."""
        return PlantState(self.t, list(self.y), self.spools, self.mode, self.z_cmd, self.h, self.f_ext,
                          self.n_events, self.ps, self.x_frozen, self.h_last, self.last_rates, self.rng,
                          self.outputs)

    def to_dict(self) -> dict:
        """Plain JSON-able values (the generator as its state, the lists copied)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        version, internal, gauss_next = self.rng.getstate()
        d.update(y=list(self.y), spools=list(self.spools), z_cmd=list(self.z_cmd), outputs=dict(self.outputs),
                 rng=[version, internal, gauss_next],
                 last_rates=None if self.last_rates is None else [list(self.last_rates[0]), *self.last_rates[1:]])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PlantState":
        """The inverse of ``to_dict`` (lists where JSON turned tuples into lists)."""
        rng = random.Random()
        version, internal, gauss_next = d["rng"]
        rng.setstate((version, tuple(internal), gauss_next))
        last = d["last_rates"]
        return cls(**{**d, "y": list(d["y"]), "spools": list(d["spools"]), "z_cmd": list(d["z_cmd"]),
                      "outputs": dict(d["outputs"]), "rng": rng,
                      "last_rates": None if last is None else [list(last[0]), *last[1:]]})
