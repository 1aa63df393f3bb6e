"""The plant's doStep compiled from C (``native/``), called through ctypes.

The C mirrors the Python plant module by module (``native/gas.h`` <- ``gas.py``,
``cylinder.h``, ``spool.h``, ``dynamics.h``, ``ode.h``, ``simulator.c`` <- ``simulator.py``)
and gives the same results bit for bit; the Python stays the reference and the
fallback.  The build compiles it with the machine's C compiler into the plant FMU's
``binaries/linux64`` (``compile_library``); the FMU finds it there (``library_in_fmu``)
and runs the Python step where it is missing.  The flags are pinned (``CFLAGS``): -O2
without -march=native or -ffast-math (which change results at 1e-15), no fused
multiply-add, and no built-in maths, so pow, exp, sin, ... are libm's, as in CPython.
"""
from __future__ import annotations

import ctypes
import errno
import os
import shlex
import shutil
import struct
import subprocess
from pathlib import Path

from ..ode import StepSizeUnderflow, TooManySteps

SOURCE_DIR = Path(__file__).resolve().parent / "native"
SOURCE = SOURCE_DIR / "simulator.c"
LIBRARY = "pneumatic_plant_step.so"
"""File name of the compiled step in the FMU's binaries/linux64."""
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-fno-builtin",
          "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra")
PARAMETERS = ("area_a", "area_b", "area_rod", "dead_volume_a", "dead_volume_b", "stroke",
              "p_atm", "rt", "c1", "c2", "cr", "sqrt_t", "linear_ratio", "e1", "e2", "lin_slope",
              "area_max", "leak_area", "r_fill", "r_exhaust", "r_volume",
              "wn2", "alpha", "two_alpha", "w", "kind",
              "mass", "b_visc", "fc_pos", "fc_neg", "fs_pos", "fs_neg", "k_stop", "c_stop",
              "wall_on", "x_wall", "k_wall", "c_wall",
              "rtol", "h_max", "max_steps", "atol0", "atol1", "atol2", "atol3", "p_max")
"""The fields of ``PlantParams`` (native/params.h), in its order."""
IO_STATE, IO_SIZE = 25, 38
"""``io`` of plant_step (native/simulator.c, IO_*): the state, the step, the 13 true outputs."""
SPOOL_KINDS = {"under": 0.0, "critical": 1.0, "over": 2.0}
_NO_LAST_RATES = (0.0,) * 8
"""io's last-rates fields before the first step: flag 0, rates, mode, f_ext, ps."""
_RAISES = {1: FloatingPointError, 2: TooManySteps, 3: StepSizeUnderflow, 4: OverflowError,
           5: ValueError, 6: ZeroDivisionError}
_LOADED = {}


class CompileError(RuntimeError):
    """The compiled step could not be built here (no compiler, or it failed)."""


def find_compiler() -> list:
    """The machine's C compiler: ``CC``, else cc or gcc on PATH; [] if there is none."""
    return shlex.split(os.environ.get("CC", "")) or [c for c in (shutil.which("cc") or shutil.which("gcc"),) if c]


def compile_library(folder: Path) -> Path:
    """Compile the step into ``folder``/LIBRARY with the machine's C compiler
    (``find_compiler``) and the pinned flags; returns the library's path.  CompileError
    if it cannot."""
    cc = find_compiler()
    if not cc:
        raise CompileError("no C compiler (cc or gcc) on PATH")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / LIBRARY
    cmd = [*cc, *CFLAGS, str(SOURCE), "-o", str(out), "-lm"]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise CompileError(f"the C compiler {cc!r} could not be run: {e}") from None
    if done.returncode != 0:
        raise CompileError(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return out


def library_in_fmu() -> Path | None:
    """The compiled step in the binaries folder of the FMU this package was unpacked from
    (``<fmu>/resources/pneumatic_impedance/plant/`` -> ``<fmu>/binaries/linux64/``), if any."""
    path = Path(__file__).resolve().parents[3] / "binaries" / "linux64" / LIBRARY
    return path if path.is_file() else None


def library_from_fmu(fmu, folder: Path) -> Path | None:
    """The compiled step of a built plant FMU, extracted into ``folder`` (for running the
    same step outside the FMU, e.g. in a monolithic comparison), or None if it has none."""
    import zipfile
    with zipfile.ZipFile(fmu) as z:
        name = "binaries/linux64/" + LIBRARY
        if name not in z.namelist():
            return None
        z.extract(name, folder)
    return Path(folder) / name


def load(path: Path):
    """The library at ``path`` (loaded once per process), checked against this layout."""
    path = str(Path(path).resolve())
    lib = _LOADED.get(path)
    if lib is None:
        lib = ctypes.CDLL(path)
        # plant_step(const double *params, double *io, char *message, int size) -> int: called
        # only from CompiledStep with its own arrays, so without argtypes, whose conversions
        # cost a third of the call
        lib.plant_step.restype = ctypes.c_int
        if lib.plant_n_params() != len(PARAMETERS) or lib.plant_io_size() != IO_SIZE:
            raise OSError(f"{path}: built for another layout of the plant's parameters or state")
        _LOADED[path] = lib
    return lib


class CompiledStep:
    """``PlantSimulator``'s integration of one communication step, in C."""

    def __init__(self, lib, model, rtol: float, h_max: float, max_steps: int, atol):
        m, f, sp = model, model.flow, model.spool
        values = dict(
            area_a=m.aa, area_b=m.ab, area_rod=m.ar, dead_volume_a=m.cyl.dead_volume_a,
            dead_volume_b=m.cyl.dead_volume_b, stroke=m.stroke, p_atm=m.patm, rt=m.rt,
            c1=f.c1, c2=f.c2, cr=f.cr, sqrt_t=f.sqrt_t, linear_ratio=f.linear_ratio, e1=f._e1, e2=f._e2,
            lin_slope=f._lin_slope, area_max=m.area_max, leak_area=m.leak_area, r_fill=m.r_fill,
            r_exhaust=m.r_exhaust, r_volume=m.r_volume, wn2=sp.wn2, alpha=sp.alpha, two_alpha=sp.two_alpha,
            w=sp.w, kind=SPOOL_KINDS[sp.kind], mass=m.mass, b_visc=m.b_visc, fc_pos=m.fc_pos,
            fc_neg=m.fc_neg, fs_pos=m.fs_pos, fs_neg=m.fs_neg, k_stop=m.k_stop, c_stop=m.c_stop,
            wall_on=float(m.wall_on), x_wall=m.x_wall, k_wall=m.k_wall, c_wall=m.c_wall,
            rtol=rtol, h_max=h_max, max_steps=float(max_steps), p_max=m.p_max,
            **{f"atol{i}": a for i, a in enumerate(atol)})
        self._params = (ctypes.c_double * len(PARAMETERS))(*(values[n] for n in PARAMETERS))
        self._io = (ctypes.c_double * IO_SIZE)()
        self._pack_state = struct.Struct(f"{IO_STATE}d").pack_into    # the state into io, in one call
        self._io_values = memoryview(self._io).cast("B").cast("d").tolist   # io as a list of floats
        self._message = ctypes.create_string_buffer(512)
        self._message_size = len(self._message)
        self._step = lib.plant_step

    def advance(self, s, h: float) -> list:
        """Advance the state ``s`` (a ``PlantState`` whose spool commands, supply and f_ext
        the caller has set) by ``h``; returns the true outputs x .. stuck of
        ``PlantSimulator._true_values``.  On failure raises what the Python step raises,
        with ``s`` as it was."""
        io = self._io
        last = s.last_rates
        last = _NO_LAST_RATES if last is None else (1.0, *last[0], last[1], last[2], last[3])
        self._pack_state(io, 0, s.t, *s.y, *s.spools, s.mode, *s.z_cmd, s.h, s.f_ext, s.n_events, s.ps,
                         *last, h)
        kind = self._step(self._params, io, self._message, self._message_size)
        if kind:
            message = self._message.value.decode("utf-8", "replace")
            if kind == 4 and message.startswith("(34,"):   # float ** float out of range
                raise OverflowError(errno.ERANGE, os.strerror(errno.ERANGE))
            raise _RAISES.get(kind, FloatingPointError)(message)
        v = self._io_values()
        s.t, s.y, s.spools, s.mode, s.h, s.n_events = v[0], v[1:5], v[5:9], int(v[9]), v[12], int(v[14])
        s.last_rates = [v[17:21], int(v[21]), v[22], v[23]]
        true = v[25:38]
        true[12] = int(true[12])
        return true
