"""Nothing half-written: a run's CSV streams to disk and its JSON says whether the run is
complete; an FMU build renames finished files into place.  The kills happen at known
points (the writer stops itself after a given number of rows, a build kills itself at a
given zip write), never after a sleep."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness.cosim.connections import wire
from harness.cosim.master import Setup, run
from harness.cosim.results import RunFiles, write_csv

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.fmu


def _table(path: Path):
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _child_run(fmus, out: Path, stop_after: int) -> subprocess.Popen:
    """A child running the contact experiment (2.5 s, 1 ms) that stops itself (SIGSTOP) once
    ``stop_after`` rows are on disk."""
    code = textwrap.dedent(f"""
        from pathlib import Path
        from harness.paper.experiment import run_scenario
        from harness.paper.scenarios import CONTACT
        run_scenario(CONTACT, {{"plant": {str(fmus["plant"])!r}, "controller": {str(fmus["controller"])!r}}},
                     Path({str(out)!r}), name="run", duration=2.5)
    """)
    env = dict(os.environ, ZB_RESULTS_STOP_AFTER_ROWS=str(stop_after), PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _stopped(child: subprocess.Popen) -> None:
    _, status = os.waitpid(child.pid, os.WUNTRACED)
    assert os.WIFSTOPPED(status), status


def _terminated(child: subprocess.Popen):
    """Once the child has stopped itself: SIGTERM, let it go on to handle it; its stderr."""
    try:
        _stopped(child)
        child.send_signal(signal.SIGTERM)
        child.send_signal(signal.SIGCONT)
        _, err = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
    return err


def _assert_rows_are_the_first_steps(csv: Path, n: int) -> None:
    names, table = _table(csv)
    assert names[0] == "time" and len(names) > 10
    assert table.shape == (n, len(names))
    assert np.array_equal(table[:, 0], np.round(np.arange(n) * 1e-3, 10))   # consecutive steps
    assert np.isfinite(table).all()


def test_a_run_killed_outright_leaves_whole_rows_and_a_json_that_says_incomplete(fmus, tmp_path):
    child = _child_run(fmus, tmp_path, stop_after=1024)
    try:
        _stopped(child)
        child.kill()                                   # SIGKILL: no handler runs
        child.wait()
    finally:
        if child.poll() is None:
            child.kill()
    doc = json.loads((tmp_path / "run.json").read_text())
    assert doc["complete"] is False and "did not finish" in doc["reason"] and doc["scenario"] == "contact"
    _assert_rows_are_the_first_steps(tmp_path / "run.csv", 1024)


def test_a_run_ended_by_sigterm_writes_what_it_has_and_says_why(fmus, tmp_path):
    child = _child_run(fmus, tmp_path, stop_after=1024)
    err = _terminated(child)
    assert child.returncode != 0 and b"Terminated" in err
    doc = json.loads((tmp_path / "run.json").read_text())
    assert doc["complete"] is False and doc["reason"] == "Terminated: terminated by SIGTERM"
    assert doc["rows"] == 1024
    _assert_rows_are_the_first_steps(tmp_path / "run.csv", 1024)


def _plant_run(fmus, sink, fail_after=None):
    def cmd(t):
        if fail_after is not None and t > fail_after:
            return {}                                  # the master stops: the source gave nothing
        return {"u_valve_a": 6.0, "u_valve_b": 4.0}
    return run(Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a", "u_valve_b"),
                     sources={"cmd": cmd}, step=1e-3, stop_time=1.5, sink=sink))


def test_a_run_that_fails_keeps_its_rows_up_to_the_last_completed_step(fmus, tmp_path):
    files = RunFiles(tmp_path / "failed")
    result = _plant_run(fmus, files, fail_after=1.2)
    files.finish(result)
    assert result.error and "gave no u_valve_a" in result.error
    doc = json.loads((tmp_path / "failed.json").read_text())
    assert doc["complete"] is False and doc["reason"] == result.error and doc["rows"] == len(result.time) == 1201
    names, table = _table(tmp_path / "failed.csv")
    assert np.allclose(table[:, 0], result.time, rtol=1e-9, atol=0)   # 10 digits in the CSV
    assert np.allclose(table[:, names.index("pa")], result["pa"], rtol=1e-9)


def test_a_complete_run_streams_the_same_csv_the_one_shot_writer_writes(fmus, tmp_path):
    files = RunFiles(tmp_path / "streamed", {"what": "plant alone"})
    result = _plant_run(fmus, files)
    files.finish(result)
    doc = json.loads((tmp_path / "streamed.json").read_text())
    assert doc["complete"] is True and "reason" not in doc and doc["rows"] == 1501 and doc["what"] == "plant alone"
    assert (tmp_path / "streamed.csv").read_bytes() == write_csv(result, tmp_path / "whole.csv").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["streamed.csv", "streamed.json", "whole.csv"]


KILLING_BUILD = """
import os, signal, sys, zipfile
import build_fmu
n, calls = int(sys.argv[2]), [0]
def killing(original):
    def write(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] == n:
            os.kill(os.getpid(), signal.SIGKILL)
        return original(self, *args, **kwargs)
    return write
zipfile.ZipFile.write = killing(zipfile.ZipFile.write)           # pythonfmu's packing
zipfile.ZipFile.writestr = killing(zipfile.ZipFile.writestr)     # the runtime's install
build_fmu.build(sys.argv[1])
"""
"""Builds the FMUs into argv[1] and kills itself (SIGKILL) at the argv[2]-th zip write."""


@pytest.mark.parametrize("kill_at", [3, 200])   # in pythonfmu's packing of the plant, in the reference's
def test_a_build_killed_at_any_zip_write_leaves_only_whole_fmus(fmus, tmp_path, kill_at):
    dest = tmp_path / "fmus"
    dest.mkdir()
    before = {}
    for role in ("plant", "controller"):             # the FMUs of an earlier build
        target = dest / fmus[role].name
        target.write_bytes(fmus[role].read_bytes())
        before[target.name] = target.read_bytes()
    done = subprocess.run([sys.executable, "-c", KILLING_BUILD, str(dest), str(kill_at)], cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, timeout=300)
    assert done.returncode == -signal.SIGKILL, done.stderr
    found = sorted(p.name for p in dest.glob("*.fmu"))
    assert set(before) <= set(found)
    for name in found:                              # old ones whole, new ones whole
        with zipfile.ZipFile(dest / name) as z:
            assert z.testzip() is None and "modelDescription.xml" in z.namelist()
        if name in before and (dest / name).read_bytes() != before[name]:
            with zipfile.ZipFile(dest / name) as z:
                assert any(n.endswith("fmi2_python_runtime.so") for n in z.namelist())   # finished
    assert not [p for p in dest.iterdir() if not p.name.startswith(".") and p.suffix != ".fmu"]


def test_the_command_line_stopped_by_sigterm_says_so_in_one_line_and_exits_143(fmus, tmp_path):
    """As a user's SIGTERM (or Ctrl-C) ends a run: no traceback, one line, the shell's 128 + 15."""
    env = dict(os.environ, ZB_RESULTS_STOP_AFTER_ROWS="1024", PYTHONPATH=str(ROOT))
    child = subprocess.Popen([sys.executable, "-m", "harness", "run", "contact", "--duration", "2.5",
                              "--plant", str(fmus["plant"]), "--controller", str(fmus["controller"]),
                              "--out", str(tmp_path)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    err = _terminated(child)
    assert child.returncode == 143, err
    assert "Traceback" not in err and "stopped by SIGTERM" in err, err
    assert json.loads((tmp_path / "contact.json").read_text())["complete"] is False
