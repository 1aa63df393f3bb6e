"""The machine's C compiler, for everything the project compiles: the plant's compiled
step (``pneumatic_impedance/plant/compiled.py``), the FMI runtime (``fmi2_runtime``) and
the master's stepping loop (``harness/cosim/stepping_loop.py``)."""
from __future__ import annotations

import os
import shlex
import shutil


def find_compiler() -> list:
    """The C compiler's command as a list: ``CC`` (split as a shell would, so it may carry
    options), else cc or gcc on PATH; [] if there is none."""
    return shlex.split(os.environ.get("CC", "")) or [c for c in (shutil.which("cc") or shutil.which("gcc"),) if c]
