"""The FMI 2.0 call sequence of one FMU instance: its states, which call is legal in which,
and the error state.

An instance goes instantiated -> initialization -> stepping -> terminated.  A call made
in a state that does not allow it is refused: logged (naming the call and the state) and
answered with fmi2Error, after which the instance stays in its error state, as FMI 2.0
prescribes, until fmi2SetFMUstate restores a state saved before the error, or fmi2Reset.
``fmi_adapter.DeclaredSlave`` keeps one ``CallSequence`` and asks it before every call.
"""
from __future__ import annotations

from pythonfmu.enums import Fmi2Status

OK, WARNING, DISCARD, ERROR = (int(Fmi2Status.ok), int(Fmi2Status.warning),
                               int(Fmi2Status.discard), int(Fmi2Status.error))


class FmiCallError(Exception):
    """A call refused with an FMI status; ``logged``: the message is already in the log."""

    def __init__(self, message: str, fmi_status: int = ERROR, logged: bool = False):
        super().__init__(message)
        self.fmi_status, self.logged = fmi_status, logged


class CallSequence:
    """Where an instance is in the FMI call sequence (``phase``) and why it is in its error
    state (``error``, None when it is not).  ``log(message, status)`` is the slave's logger."""

    def __init__(self, log):
        self._log = log
        self.reset()

    def reset(self) -> None:
        """Back to a freshly instantiated FMU (fmi2Instantiate, fmi2Reset)."""
        self.phase = "instantiated"  # -> initialization -> stepping -> terminated
        self.error = None            # why the FMU is in its error state, if it is

    def enter(self, phase: str) -> None:
        """A call that was allowed moved the instance on to ``phase``."""
        self.phase = phase

    # --- the error state -------------------------------------------------------------
    def refuse(self, msg: str) -> int:
        """Log an error and enter the error state (the first reason is kept)."""
        self._log(msg, Fmi2Status.error)
        if self.error is None:
            self.error = msg
        return ERROR

    def refuse_in_error_state(self, call: str) -> int:
        self._log(f"{call} refused: the FMU is in its error state since: {self.error} "
                  f"(restore a state saved before it with fmi2SetFMUstate, or call fmi2Reset)",
                  Fmi2Status.error)
        return ERROR

    # --- which call is legal when ----------------------------------------------------
    def expect(self, call: str, *phases: str) -> int:
        """OK if the FMU is in one of ``phases`` and not in its error state, else ERROR."""
        if self.error is not None:
            return self.refuse_in_error_state(call)
        if self.phase not in phases:
            return self.refuse(f"{call} is not allowed now: the FMU is {self.phase} "
                               f"(allowed when {' or '.join(phases)})")
        return OK

    def expect_set(self, call: str) -> int:
        """fmi2SetXXX: OK in every state but the error state and after fmi2Terminate."""
        if self.error is not None:
            return self.refuse_in_error_state(call)
        if self.phase == "terminated":
            return self.refuse(f"{call} after fmi2Terminate is not allowed")
        return OK

    def expect_step(self, current_time: float) -> int:
        """fmi2DoStep: OK only between fmi2ExitInitializationMode and fmi2Terminate."""
        if self.error is not None:
            return self.refuse_in_error_state(f"fmi2DoStep at t = {current_time:.9g} s")
        if self.phase != "stepping":
            return self.refuse(f"fmi2DoStep called when the FMU is {self.phase}: only allowed "
                               f"after fmi2ExitInitializationMode and before fmi2Terminate")
        return OK
