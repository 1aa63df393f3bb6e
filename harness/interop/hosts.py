"""Foreign co-simulation hosts run on the project's FMUs: Ecos's command-line simulator
(a host process that is not Python, as Simulink, Dymola or OpenModelica are), OSP
libcosim (PyPI ``libcosimpy``) and fmu-manipulation-toolbox containers (PyPI
``fmu-manipulation-toolbox``), so that tests and users can compare them with our master.

The standalone C FMUs (``fmu_build.standalone``) hold no Python: a host needs nothing for
them.  The Python FMUs' own linux64 library (``fmu_src/fmi2_runtime``) finds or loads
Python by itself: such a host needs nothing either.  pythonfmu's library (the fallback where the runtime
could not be compiled) does not: it expects a process in which Python is loaded, so
for FMUs that carry it the host needs
  * ``LD_PRELOAD`` = the path of libpython3.x.so (Linux),
  * ``PYTHONHOME`` = that Python's prefix, and
  * ``PYTHONPATH`` = a site-packages that has the FMUs' imports (here: the standard
    library only, but pythonfmu's bundled copy is found through the FMU's resources).
``host_environment()`` computes these for the running interpreter.
"""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path


def libpython() -> Path:
    """The shared libpython of this interpreter."""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = Path(sysconfig.get_config_var("LIBDIR")) / name
    if not path.exists():
        raise FileNotFoundError(f"no shared libpython at {path}: a Python built with --enable-shared is needed")
    return path


def host_environment() -> dict:
    """Environment a non-Python FMI host needs to run pythonfmu FMUs with this Python."""
    import site
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(libpython())
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(site.getsitepackages())
    return env


def _carries_pythonfmus_binary(ssp: Path) -> bool:
    """True if a Python FMU in the SSP has pythonfmu's linux64 library instead of the
    project's (the standalone C FMUs carry no Python at all, and need nothing)."""
    import io
    import zipfile
    from fmu_build.standalone import kind_of
    from fmu_src.fmi2_runtime import has_native_runtime
    with zipfile.ZipFile(ssp) as outer:
        fmus = [io.BytesIO(outer.read(name)) for name in outer.namelist() if name.endswith(".fmu")]
        return any(kind_of(f) == "python" and not has_native_runtime(f) for f in fmus)


def ecos_executable() -> Path:
    import ecospy
    exe = Path(ecospy.__file__).resolve().parent / "binaries" / "ecos"
    if not os.access(exe, os.X_OK):
        exe.chmod(exe.stat().st_mode | 0o111)   # the wheel ships it without the x bit
    return exe


def run_ecos_cli(ssp: Path, parameter_set: str, step: float, stop_time: float, workdir: Path) -> Path:
    """Run ``ecos simulate`` on the SSP; returns the CSV it wrote."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    cmd = [str(ecos_executable()), "simulate", "--path", str(Path(ssp).resolve()), "--stepSize", repr(step),
           "--stopTime", repr(stop_time), "--parameterSet", parameter_set, "--noParallel"]
    env = host_environment() if _carries_pythonfmus_binary(ssp) else None
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"ecos failed ({proc.returncode}): {proc.stderr[-2000:]}")
    csvs = sorted(workdir.glob("*.csv"))
    if not csvs:
        raise RuntimeError(f"ecos wrote no CSV: {proc.stdout[-2000:]}")
    return csvs[-1]


def read_ecos_csv(path: Path) -> dict:
    """Columns of an Ecos CSV by 'instance::variable' (type suffix dropped), plus 'time'."""
    import numpy as np
    with open(path) as f:
        header = [h.strip().split("[")[0] for h in f.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def _fmi_name(fmus: dict) -> dict:
    """Instance -> FMU file name (the container tool names embedded FMUs by file)."""
    return {inst: Path(f).name for inst, f in fmus.items()}


# --- OSP libcosim (PyPI libcosimpy): a C++ fixed-step Jacobi master ---------------------

def _libcosim():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)
    from libcosimpy.CosimExecution import CosimExecution
    return CosimExecution


def _observe(ex, step_ns: int, n_steps: int, record: dict) -> dict:
    """Step ``ex`` n_steps times; the recorded Real variables after each step."""
    import numpy as np
    from libcosimpy.CosimObserver import CosimObserver
    index = {info.name.decode(): info.index for info in ex.slave_infos()}
    refs = {inst: {v.name.decode(): v.reference for v in ex.slave_variables(index[inst])} for inst in record}
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    names = [(inst, n) for inst, ns in record.items() for n in ns]
    rows = []
    for _ in range(n_steps):
        ex.step(1)
        rows.append([observer.last_real_values(index[inst], [refs[inst][n]])[0] for inst, n in names])
    table = np.array(rows)
    out = {"time": np.arange(1, n_steps + 1) * step_ns / 1e9}
    out.update({f"{inst}.{n}": table[:, j] for j, (inst, n) in enumerate(names)})
    return out


def run_libcosim(fmus: dict, connections, parameters: dict, step: float, stop_time: float,
                 record: dict) -> dict:
    """Run the system in libcosim, built with ``add_local_slave`` / ``connect_real_variables``;
    returns {"time": ..., "instance.variable": ...} after each step (libcosim observes no
    row at t0).

    libcosim counts time in integer nanoseconds and passes each FMU the step
    t[k+1] - t[k] of that clock in seconds, which differs from ``step`` in the last bit
    wherever k*step is not exact in binary."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimSlave import CosimLocalSlave

    step_ns = int(round(step * 1e9))
    ex = _libcosim().from_step_size(step_ns)
    index = {inst: ex.add_local_slave(CosimLocalSlave(fmu_path=str(Path(f).resolve()), instance_name=inst))
             for inst, f in fmus.items()}
    refs = {inst: {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(i)}
            for inst, i in index.items()}
    for c in connections:
        if ex.connect_real_variables(index[c.src], refs[c.src][c.src_var][0],
                                     index[c.dst], refs[c.dst][c.dst_var][0]) != 0:
            raise RuntimeError(f"libcosim refused the connection {c.src}.{c.src_var} -> {c.dst}.{c.dst_var}")
    setters = {CosimVariableType.REAL.value: (ex.real_initial_value, float),
               CosimVariableType.INTEGER.value: (ex.integer_initial_value, int),
               CosimVariableType.BOOLEAN.value: (ex.boolean_initial_value, bool)}
    for inst, values in parameters.items():
        for name, value in values.items():
            vr, kind = refs[inst][name]
            setter, cast = setters[kind]
            if not setter(index[inst], vr, cast(value)):
                raise RuntimeError(f"libcosim refused {inst}.{name} = {value!r}")
    return _observe(ex, step_ns, int(round(stop_time / step)), record)


def run_libcosim_ssp(ssp: Path, step: float, stop_time: float, record: dict) -> dict:
    """Run an SSP archive as shipped in libcosim (``CosimExecution.from_ssp_file``): its
    SystemStructure.ssd, of which libcosim applies a component's first ParameterBinding."""
    step_ns = int(round(step * 1e9))
    ex = _libcosim().from_ssp_file(str(Path(ssp).resolve()), step_size=step_ns)
    return _observe(ex, step_ns, int(round(stop_time / step)), record)


# --- fmu-manipulation-toolbox containers: several FMUs packed into one ------------------

def fmucontainer_executable() -> str:
    """The toolbox's ``fmucontainer`` command, next to this interpreter or on PATH."""
    import shutil
    exe = Path(sys.executable).parent / "fmucontainer"
    found = str(exe) if exe.exists() else shutil.which("fmucontainer")
    if not found:
        raise FileNotFoundError("fmucontainer not found: pip install fmu-manipulation-toolbox")
    return found


def container_description(fmus: dict, connections, parameters: dict, outputs: dict, step: float,
                          sequential: bool, name: str = "loop.fmu") -> dict:
    """The ``fmucontainer -container X.json`` description of the system.

    ``fmus`` is in stepping order (sequential mode steps the FMUs one after the other in
    the order of the "fmu" list, each with the outputs the previous ones just computed);
    parameters become start values; ``outputs`` {instance: [variables]} are exposed."""
    files = _fmi_name(fmus)

    def text(value):
        return ("true" if value else "false") if isinstance(value, bool) else repr(value)
    return {"name": name, "step_size": step, "sequential": sequential, "mt": False,
            "auto_link": False, "auto_input": False, "auto_output": False, "auto_parameter": False,
            "fmu": [files[inst] for inst in fmus],
            "link": [[files[c.src], c.src_var, files[c.dst], c.dst_var] for c in connections],
            "output": [[files[inst], v, v] for inst, vs in outputs.items() for v in vs],
            "start": [[files[inst], n, text(v)] for inst, vals in parameters.items() for n, v in vals.items()]}


def build_container(fmus: dict, connections, parameters: dict, outputs: dict, step: float,
                    sequential: bool, folder: Path, name: str = "loop") -> Path:
    """Build a container FMU with ``fmucontainer -container <name>.json -fmu-directory <folder>``."""
    import json
    import shutil
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for f in fmus.values():
        if not (folder / Path(f).name).exists():
            shutil.copy(f, folder)
    description = container_description(fmus, connections, parameters, outputs, step, sequential, f"{name}.fmu")
    (folder / f"{name}.json").write_text(json.dumps(description, indent=1), encoding="utf-8")
    cmd = [fmucontainer_executable(), "-container", f"{name}.json", "-fmu-directory", str(folder)]
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=300)
    fmu = folder / f"{name}.fmu"
    if proc.returncode != 0 or not fmu.exists():
        raise RuntimeError(f"fmucontainer failed ({proc.returncode}): {(proc.stdout + proc.stderr)[-2000:]}")
    return fmu


# --- the case every host runs ----------------------------------------------------------

def fig7_parameters(computational_delay: bool | None = True) -> dict:
    """{instance: {variable: value}} of the Fig. 7 contact experiment with the reference
    trajectory FMU; ``computational_delay`` set explicitly, or None for the controller's default."""
    from .ssp import paper_parameter_sets
    params = {inst: dict(values) for inst, values in paper_parameter_sets()["fig7_contact"].items()}
    if computational_delay is not None:
        params["controller"]["computational_delay"] = bool(computational_delay)
    return params


def compare_masters(fmus: dict, workdir: Path, stop_time: float = 4.0, step: float = 1e-3) -> dict:
    """The Fig. 7 contact experiment (computational_delay true) in every master tried:
    {master: (x, f_contact)}; hosts whose package is missing are left out."""
    import numpy as np
    from fmpy import simulate_fmu
    from ..cosim.master import Setup, run
    from ..paper.wiring import CLOSED_LOOP
    from .ssp import paper_parameter_sets, write_ssp

    workdir = Path(workdir)
    loop = {k: fmus[k] for k in ("plant", "controller", "reference")}
    params = fig7_parameters(True)
    record = {"plant": ["x", "f_contact"]}
    out = {}

    def ours(name, order, coupling, p=params, explicit=False):
        res = run(Setup(fmus={k: loop[k] for k in order}, connections=CLOSED_LOOP, parameters=p, step=step,
                        stop_time=stop_time, coupling=coupling, record=record,
                        order=order if explicit else None))
        out[name] = (res["x"], res["f_contact"])
    ours("fmpy master, jacobi", ("plant", "controller", "reference"), "jacobi")
    ours("fmpy master, gauss-seidel plant first", ("plant", "controller", "reference"), "gauss-seidel")
    ours("fmpy master, gauss-seidel controller first", ("controller", "reference", "plant"), "gauss-seidel",
         explicit=True)      # an explicit order: the data-flow order would serve the plant first
    ours("fmpy master, gauss-seidel, computational_delay false", ("plant", "controller", "reference"),
         "gauss-seidel", fig7_parameters(False))
    try:
        sets = paper_parameter_sets()
        sets["fig7_contact"] = params
        ssp = write_ssp(workdir / "loop.ssp", loop, parameter_sets=sets)
        from ecospy import EcosSimulation
        sim = EcosSimulation(ssp_path=str(ssp), step_size=step)
        sim.init(parameter_set="fig7_contact")
        rows = []
        for k in range(int(round(stop_time / step)) + 1):
            rows.append([sim.get_real("plant::x"), sim.get_real("plant::f_contact")])
            if k < int(round(stop_time / step)):
                sim.step(1)
        sim.terminate()
        rows = np.array(rows)
        out["Ecos (SSP)"] = (rows[:, 0], rows[:, 1])
    except (ImportError, OSError):
        pass
    try:
        lc = run_libcosim(loop, CLOSED_LOOP, params, step, stop_time, record)
        x0 = out["fmpy master, jacobi"][0][:1]           # libcosim observes no row at t0
        out["libcosim"] = (np.concatenate([x0, lc["plant.x"]]), np.concatenate([[0.0], lc["plant.f_contact"]]))
    except ImportError:
        pass
    try:
        for name, order, sequential in [
                ("container, parallel", ("plant", "controller", "reference"), False),
                ("container, sequential plant first", ("reference", "plant", "controller"), True),
                ("container, sequential controller first", ("controller", "reference", "plant"), True)]:
            fmu = build_container({k: loop[k] for k in order}, CLOSED_LOOP, params, record, step, sequential,
                                  workdir / "containers", "seq_" + "_".join(order) if sequential else "par")
            res = simulate_fmu(str(fmu), stop_time=stop_time, step_size=step, output_interval=step,
                               output=record["plant"])
            out[name] = (res["x"], res["f_contact"])
    except FileNotFoundError:
        pass
    return out


def main(argv=None) -> None:
    """Print the Fig. 7 peak contact force and the largest |x| difference from our Jacobi
    master, master by master."""
    import argparse
    import tempfile
    parser = argparse.ArgumentParser(prog="python -m harness.interop.hosts", description=(
        "The Fig. 7 contact experiment (computational_delay on) in every master installed here "
        "(the fmpy master in each coupling and order, Ecos, libcosim, fmu-manipulation-toolbox "
        "containers): its peak contact force and its largest |x| difference from the fmpy "
        "master's Jacobi run."))
    parser.add_argument("--fmus", choices=("python", "c"), default="python",
                        help="the Python FMUs (default) or the standalone C FMUs")
    args = parser.parse_args(argv)
    import numpy as np
    import build_fmu
    with tempfile.TemporaryDirectory(prefix="hosts_") as tmp:
        fmus, _ = build_fmu.current_kind(Path(tmp) / "fmus", args.fmus)
        runs = compare_masters(fmus, Path(tmp))
    x_ref = runs["fmpy master, jacobi"][0]
    print(f"{'master':55s} {'peak force N':>12s} {'max |dx| m':>11s} {'bitwise':>8s}")
    for name, (x, f) in runs.items():
        n = min(len(x), len(x_ref))
        print(f"{name:55s} {np.max(f):12.2f} {np.max(np.abs(x[:n] - x_ref[:n])):11.3g} "
              f"{str(bool(np.array_equal(x[:n], x_ref[:n]))):>8s}")


if __name__ == "__main__":
    main()
