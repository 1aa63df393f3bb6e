"""What the FMU adapter (``fmi_adapter.DeclaredSlave``) needs from a model.

A model is plain Python with no FMI in it: the plant (``plant.simulator``), the
controller (``controller.controller``) and the reference trajectory
(``trajectory.TrajectorySource``).  ``Model`` states the interface; the optional
parts have defaults in ``ModelDefaults``, which a model inherits (and overrides
where it has them), so the adapter reads them directly instead of probing.
"""
from __future__ import annotations

from typing import Any, Mapping, Protocol, Sequence, Tuple, runtime_checkable


class ModelDefaults:
    """The optional parts of ``Model``, for a model that has none of them."""

    uses_host_time: bool = False
    """True for a source whose outputs are a function of the master's time: ``advance``
    then also takes ``t_end``, the master's time at the end of the step (no drift)."""
    watched_inputs: Tuple[str, ...] = ()
    """Inputs the model judges itself (a failed sensor): the adapter takes any value of
    them while stepping, with a warning, instead of refusing one out of range."""
    messages: Sequence[str] = ()
    """Warnings for the host's log; the adapter pops them (oldest first) after each
    doStep and at fmi2Terminate.  A model that warns keeps a list of its own here."""


@runtime_checkable
class Model(Protocol):
    """A model the adapter can drive.

    - ``outputs``: every declared output's value at the current instant (the adapter
      reads it after ``feedthrough``; a model may hand out the same dict each time).
    - ``calculated``: every declared calculated parameter's value.
    - ``advance(h, inputs)``: one communication step of ``h`` seconds with ``inputs``
      (every declared input by name) held; the adapter may pass the same mapping again
      while the inputs have not changed, so a model reads it and neither changes nor
      keeps it.  All or nothing: a FloatingPointError leaves the state as before the call
      (the FMU answers fmi2Discard); any other exception is a refusal (fmi2Error).
    - ``feedthrough(inputs)``: the outputs at the current instant for new inputs, for
      the outputs that depend on inputs directly; returns ``outputs``.
    - ``retune(name, value)``: a tunable parameter changed while stepping; an exception
      refuses the value.
    - ``get_state()`` / ``set_state(s)``: the whole state as plain JSON-able values and
      back; ``set_state`` on a model freshly built from the same parameters must
      continue bit for bit like the model the state came from.
    - ``uses_host_time``, ``watched_inputs``, ``messages``: optional, see ``ModelDefaults``.
    """

    outputs: Mapping[str, Any]
    calculated: Mapping[str, float]
    uses_host_time: bool
    watched_inputs: Tuple[str, ...]
    messages: Sequence[str]

    def advance(self, h: float, inputs: Mapping[str, Any]) -> None: ...

    def feedthrough(self, inputs: Mapping[str, Any]) -> Mapping[str, Any]: ...

    def retune(self, name: str, value: Any) -> None: ...

    def get_state(self) -> dict: ...

    def set_state(self, s: dict) -> None: ...



MEMBERS = ("outputs", "calculated", "uses_host_time", "watched_inputs", "messages",
           "advance", "feedthrough", "retune", "get_state", "set_state")
"""Everything ``Model`` asks for, for ``missing_members``."""


def missing_members(model) -> list:
    """The members of ``Model`` that ``model`` lacks (the adapter refuses such a model once,
    when it is built, instead of failing in a later call)."""
    return [name for name in MEMBERS if not hasattr(model, name)]
