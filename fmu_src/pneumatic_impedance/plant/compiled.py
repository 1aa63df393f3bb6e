"""The plant's doStep compiled from C (``native/``), called through ctypes.

The C mirrors the Python plant module by module (``spool.h``, ``dynamics.h``, ``ode.h``,
``simulator.c`` <- ``simulator.py``; ``gas.h`` <- ``gas.py``, ``cylinder.h`` and Python's float
semantics ``pymath.h`` are shared with the controller's C in ``../native/``)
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
import platform
import struct
import sys
import subprocess
from pathlib import Path

from ..ode import StepSizeUnderflow, TooManySteps

SOURCE_DIR = Path(__file__).resolve().parent / "native"
SOURCE = SOURCE_DIR / "simulator.c"
SHARED_DIR = SOURCE_DIR.parent.parent / "native"
"""The headers shared with the controller's C (gas.h, cylinder.h, pymath.h)."""
LIBRARY = "pneumatic_plant_step.so"
"""File name of the compiled step in the FMU's binaries/linux64."""
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-fno-builtin",
          "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra", f"-I{SHARED_DIR}")
_D = ctypes.c_double
# The step's boundary: the C structs of native/params.h and native/step_io.h, mirrored here
# field by field and checked against the library's own layout table at load (``load``).


class PlantParams(ctypes.Structure):
    """native/params.h ``PlantParams``: the model's derived values (``CompiledStep``), the
    integration settings, ``p_max``."""
    _fields_ = [*((name, _D) for name in (
        "area_a", "area_b", "area_rod", "dead_volume_a", "dead_volume_b", "stroke",
        "p_atm", "rt", "c1", "c2", "cr", "sqrt_t", "linear_ratio", "e1", "e2", "lin_slope",
        "area_max", "leak_area", "r_fill", "r_exhaust", "r_volume",
        "wn2", "alpha", "two_alpha", "w", "kind",
        "mass", "b_visc", "fc_pos", "fc_neg", "fs_pos", "fs_neg", "k_stop", "c_stop",
        "wall_on", "x_wall", "k_wall", "c_wall",
        "rtol", "h_max", "max_steps")), ("atol", _D * 4), ("p_max", _D)]


class PlantStepState(ctypes.Structure):
    """native/step_io.h ``PlantStepState``: the ``PlantState`` fields the step reads and
    writes; ``last_*`` are ``PlantState.last_rates``, valid where ``last_valid`` is 1."""
    _fields_ = [("t", _D), ("y", _D * 4), ("spools", _D * 4), ("mode", _D), ("z_cmd", _D * 2), ("h", _D),
                ("f_ext", _D), ("n_events", _D), ("ps", _D), ("last_valid", _D), ("last_rates", _D * 4),
                ("last_mode", _D), ("last_f_ext", _D), ("last_ps", _D)]


class PlantStepInputs(ctypes.Structure):
    """native/step_io.h ``PlantStepInputs``: the state and the communication step (s)."""
    _fields_ = [("state", PlantStepState), ("step", _D)]


class PlantTrueOutputs(ctypes.Structure):
    """native/step_io.h ``PlantTrueOutputs``: ``PlantSimulator._true_values``, in its order."""
    _fields_ = [(name, _D) for name in ("x", "v", "a", "pa", "pb", "mdot_a", "mdot_b", "f_act", "f_contact",
                                        "f_friction", "spool_a", "spool_b", "stuck")]


class PlantStepOutputs(ctypes.Structure):
    """native/step_io.h ``PlantStepOutputs``: the state advanced, the true outputs."""
    _fields_ = [("state", PlantStepState), ("true_values", PlantTrueOutputs)]


BOUNDARY = (PlantParams, PlantStepState, PlantStepInputs, PlantTrueOutputs, PlantStepOutputs)
"""The structs at the boundary, in the order of the C's layout table (``plant_layout``)."""


class _LayoutEntry(ctypes.Structure):
    _fields_ = [("structure", ctypes.c_char_p), ("field", ctypes.c_char_p), ("offset", ctypes.c_long),
                ("size", ctypes.c_long)]


def layout() -> list:
    """The layout of ``BOUNDARY`` as ``plant_layout`` gives the C's: for each struct
    (name, "", 0, size), then (name, field, offset, size) for each field in order."""
    rows = []
    for struct_type in BOUNDARY:
        rows.append((struct_type.__name__, "", 0, ctypes.sizeof(struct_type)))
        rows += [(struct_type.__name__, name, getattr(struct_type, name).offset, getattr(struct_type, name).size)
                 for name, _ in struct_type._fields_]
    return rows


def _doubles(ctype) -> int:
    """How many doubles the ctypes type is, a struct without padding or an array of them;
    TypeError for anything else (the step packs and reads its structs as flat doubles)."""
    if ctype is _D:
        return 1
    if issubclass(ctype, ctypes.Array):
        return ctype._length_ * _doubles(ctype._type_)
    if issubclass(ctype, ctypes.Structure):
        n = sum(_doubles(field_type) for _, field_type in ctype._fields_)
        if ctypes.sizeof(ctype) == n * ctypes.sizeof(_D):
            return n
    raise TypeError(f"{ctype.__name__} is not made of doubles alone")


def _double_index(struct_type, path: str, base: int = 0):
    """Where the field ``path`` (e.g. "state.y") of a struct of doubles is in the struct
    read as a list of doubles: an index, or a slice for an array or a struct."""
    name, _, rest = path.partition(".")
    field = getattr(struct_type, name)
    offset = base + field.offset
    if rest:
        return _double_index(dict(struct_type._fields_)[name], rest, offset)
    start, n = offset // ctypes.sizeof(_D), field.size // ctypes.sizeof(_D)
    return start if n == 1 and dict(struct_type._fields_)[name] is _D else slice(start, start + n)


_INPUTS = struct.Struct(f"{_doubles(PlantStepInputs)}d")
"""PlantStepInputs as doubles: the state's fields in their order, then the step."""
_T, _Y, _SPOOLS, _MODE, _H, _N_EVENTS, _LAST_RATES, _LAST_MODE, _LAST_F_EXT, _LAST_PS, _TRUE = (
    _double_index(PlantStepOutputs, f) for f in (
        "state.t", "state.y", "state.spools", "state.mode", "state.h", "state.n_events", "state.last_rates",
        "state.last_mode", "state.last_f_ext", "state.last_ps", "true_values"))
_STUCK = _double_index(PlantTrueOutputs, "stuck")
"""Where the step's results are in PlantStepOutputs read as a list of doubles (and stuck
in the true outputs)."""
SPOOL_KINDS = {"under": 0.0, "critical": 1.0, "over": 2.0}
_NO_LAST_RATES = (0.0,) * (_double_index(PlantStepState, "last_ps") + 1 - _double_index(PlantStepState, "last_valid"))
"""PlantStepState's last_* fields before the first step: last_valid 0, rates, mode, f_ext, ps."""
_RAISES = {1: FloatingPointError, 2: TooManySteps, 3: StepSizeUnderflow, 4: OverflowError,
           5: ValueError, 6: ZeroDivisionError}
_LOADED = {}


class CompileError(RuntimeError):
    """The compiled step could not be built here (no compiler, or it failed)."""


def compile_library(folder: Path) -> Path:
    """Compile the step into ``folder``/LIBRARY with the machine's C compiler
    (``fmu_src/c_compiler.py``) and the pinned flags; returns the library's path.
    CompileError if it cannot."""
    from ...c_compiler import find_compiler   # here, not above: the FMU carries this package alone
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
    (``<fmu>/resources/pneumatic_impedance/plant/`` -> ``<fmu>/binaries/linux64/``), if any.
    The build compiles it for linux64 only: on any other platform (a win64 host runs the
    FMU's pythonfmu binary) there is none to load, and the Python step runs."""
    if not (sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")):
        return None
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


def _check_layout(lib, path: str) -> None:
    """OSError unless the library's structs are laid out as ``layout()`` says."""
    try:
        plant_layout = lib.plant_layout
    except AttributeError:
        raise OSError(f"{path}: built for another boundary (it has no plant_layout)") from None
    plant_layout.restype = ctypes.c_int
    entries = ctypes.POINTER(_LayoutEntry)()
    n = plant_layout(ctypes.byref(entries))
    theirs = [(e.structure.decode(), e.field.decode(), e.offset, e.size) for e in entries[:n]]
    ours = layout()
    if theirs != ours:
        i = next((i for i, (a, b) in enumerate(zip(theirs, ours)) if a != b), min(len(theirs), len(ours)))
        have = theirs[i] if i < len(theirs) else "nothing more"
        want = ours[i] if i < len(ours) else "nothing more"
        raise OSError(f"{path}: built for another boundary: (struct, field, offset, size) {i} is {have} "
                      f"in the library but {want} in compiled.py")


def load(path: Path):
    """The library at ``path`` (loaded once per process), checked against ``layout()``."""
    path = str(Path(path).resolve())
    lib = _LOADED.get(path)
    if lib is None:
        lib = ctypes.CDLL(path)
        _check_layout(lib, path)
        # plant_step(const PlantParams *, const PlantStepInputs *, PlantStepOutputs *, char *message,
        # int size) -> int: called only from CompiledStep with its own structs, so without argtypes,
        # whose conversions cost a third of the call
        lib.plant_step.restype = ctypes.c_int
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
            rtol=rtol, h_max=h_max, max_steps=float(max_steps), atol=tuple(atol), p_max=m.p_max)
        fields = [name for name, _ in PlantParams._fields_]
        if sorted(values) != sorted(fields) or len(atol) != PlantParams.atol.size // ctypes.sizeof(_D):
            raise TypeError(f"the values for PlantParams are {sorted(values)} ({len(atol)} atol), "
                            f"not its fields {sorted(fields)}")
        self._params = PlantParams(**values)
        self._inputs = PlantStepInputs()
        self._outputs = PlantStepOutputs()
        self._pack_inputs = _INPUTS.pack_into                    # the state into the inputs, in one call
        self._output_values = memoryview(self._outputs).cast("B").cast("d").tolist   # as a list of floats
        self._message = ctypes.create_string_buffer(512)
        self._message_size = len(self._message)
        self._step = lib.plant_step
        # the structs by reference, made once: a byref is the cheapest argument to pass
        self._params_ref, self._inputs_ref = ctypes.byref(self._params), ctypes.byref(self._inputs)
        self._outputs_ref = ctypes.byref(self._outputs)

    def advance(self, s, h: float) -> list:
        """Advance the state ``s`` (a ``PlantState`` whose spool commands, supply and f_ext
        the caller has set) by ``h``; returns the true outputs x .. stuck of
        ``PlantSimulator._true_values``.  On failure raises what the Python step raises,
        with ``s`` as it was."""
        last = s.last_rates
        last = _NO_LAST_RATES if last is None else (1.0, *last[0], last[1], last[2], last[3])
        self._pack_inputs(self._inputs, 0, s.t, *s.y, *s.spools, s.mode, *s.z_cmd, s.h, s.f_ext, s.n_events,
                          s.ps, *last, h)
        kind = self._step(self._params_ref, self._inputs_ref, self._outputs_ref, self._message, self._message_size)
        if kind:
            message = self._message.value.decode("utf-8", "replace")
            if kind == 4 and message.startswith("(34,"):   # float ** float out of range
                raise OverflowError(errno.ERANGE, os.strerror(errno.ERANGE))
            raise _RAISES.get(kind, FloatingPointError)(message)
        v = self._output_values()
        s.t, s.y, s.spools, s.mode, s.h, s.n_events = v[_T], v[_Y], v[_SPOOLS], int(v[_MODE]), v[_H], int(v[_N_EVENTS])
        s.last_rates = [v[_LAST_RATES], int(v[_LAST_MODE]), v[_LAST_F_EXT], v[_LAST_PS]]
        true = v[_TRUE]
        true[_STUCK] = int(true[_STUCK])
        return true
