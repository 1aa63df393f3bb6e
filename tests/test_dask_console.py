"""The console of a run on Dask, as a user sees it (a subprocess): Ctrl-C in a sweep ends in
one line that says what the table keeps, and neither Ctrl-C nor the cluster's close lets
distributed's own log (a cancelled task's warning, a heartbeat's CommClosedError) through,
while a case's own error still reaches the table and the console."""
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("dask.distributed")

from test_cli import ROOT

LEAKS = ("Traceback", "CancelledError", "CommClosedError", "distributed.")


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _fmu_dir(fmus):
    return ["--plant", str(fmus["plant"]), "--controller", str(fmus["controller"])]


def _leaks(text: str) -> list:
    return [ln for ln in text.splitlines() if any(word in ln for word in LEAKS)]


@pytest.mark.fmu
@pytest.mark.parametrize("to", ["group", "parent"])
def test_ctrl_c_in_a_sweep_says_what_the_table_keeps_and_nothing_of_dask(fmus, tmp_path, to):
    """``group``: the whole process group, as Ctrl-C at a terminal does (the workers get it
    too); ``parent``: ``kill -INT`` of the command alone.  The signal goes once the first
    case's progress line is out, so the sweep is running whatever the machine's speed."""
    masses = "0.5,0.75,1,1.25,1.5,1.75,2,2.25"
    cmd = [sys.executable, "-m", "harness", "sweep", "--grid", f"controller.m={masses}", "--workers", "2",
           "--duration", "2.0", "--name", "stopped", *_fmu_dir(fmus)]
    child = subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
    watchdog = threading.Timer(420, lambda: os.killpg(child.pid, signal.SIGKILL))
    watchdog.start()
    err, sent = [], False
    try:
        for line in child.stderr:
            err.append(line)
            if not sent and line.startswith("sweep 1/8"):
                if to == "group":
                    os.killpg(child.pid, signal.SIGINT)
                else:
                    child.send_signal(signal.SIGINT)
                sent = True
        out = child.stdout.read()
        child.wait(timeout=120)
    finally:
        watchdog.cancel()
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    err = "".join(err)
    assert sent, err
    assert child.returncode == 130, err
    assert not _leaks(err), err
    assert out == ""
    last = err.strip().splitlines()[-1]
    m = re.fullmatch(r"python -m harness sweep: stopped by SIGINT, the sweep was interrupted \(not an FMU's fault\); "
                     r"results/sweep/stopped\.csv keeps the rows of the (\d) of 8 cases that finished \((\d) now\); "
                     r"no plot or Parquet copy was made; the same command runs the (\d) others and skips those in "
                     r"the table", last)
    assert m, last
    done = int(m[1])
    assert 1 <= done < 8 and int(m[2]) == done and int(m[3]) == 8 - done
    table = tmp_path / "results" / "sweep" / "stopped.csv"
    assert len(table.read_text().splitlines()) == 1 + done           # the header and the finished cases
    assert sorted(p.name for p in table.parent.iterdir()) == ["stopped.csv"]
    # no worker is left behind (multiprocessing's helper processes go a moment after the command)
    deadline = time.monotonic() + 60
    while (left := subprocess.run(["pgrep", "-a", "-s", str(child.pid)], capture_output=True, text=True).stdout) \
            and time.monotonic() < deadline:
        time.sleep(0.5)
    assert left == ""


@pytest.mark.fmu
def test_a_small_envelope_ends_without_a_word_of_dask(fmus, tmp_path):
    cmd = [sys.executable, "-m", "harness", "envelope", "--masses", "1", "--stiffnesses", "1600",
           "--centres", "0.06", "--walls", "0.06", "--wall-stiffnesses", "1e5", "--frictions", "1",
           "--noise", "off", "--couplings", "gauss-seidel", "--duration", "0.3", "--workers", "2", *_fmu_dir(fmus)]
    r = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert not _leaks(r.stderr), r.stderr
    assert [ln for ln in r.stderr.splitlines() if not re.fullmatch(r"envelope \d/2 \d+\.\d s ", ln)] == [], r.stderr
    assert "2 cases (2 run now" in r.stdout


HOLD_8787 = r'''
import logging, socket, sys
from distributed import LocalCluster
if __name__ == "__main__":
    c = LocalCluster(n_workers=0, processes=False, dashboard_address=None, silence_logs=logging.CRITICAL)
    print("held" if socket.socket().connect_ex(("127.0.0.1", 8787)) == 0 else "free", flush=True)
    sys.stdin.read()
    c.close()
'''


@pytest.mark.fmu
def test_a_sweep_beside_another_cluster_says_nothing_of_its_port(fmus, tmp_path):
    """Another dask cluster on the machine holds port 8787 (distributed's default for the
    scheduler's HTTP server, even without a dashboard): the sweep's own cluster takes a free
    port without a word ("Port 8787 is already in use" was the warning)."""
    script = tmp_path / "hold.py"
    script.write_text(HOLD_8787)
    holder = subprocess.Popen([sys.executable, str(script)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        cmd = [sys.executable, "-m", "harness", "envelope", "--masses", "1", "--stiffnesses", "1600",
               "--centres", "0.06", "--walls", "0.06", "--wall-stiffnesses", "1e5", "--frictions", "1",
               "--noise", "off", "--couplings", "gauss-seidel", "--duration", "0.3", "--workers", "1",
               *_fmu_dir(fmus)]
        r = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=600)
    finally:
        holder.communicate("", timeout=60)
    assert r.returncode == 0, r.stderr
    assert [ln for ln in r.stderr.splitlines() if not re.fullmatch(r"envelope \d/2 \d+\.\d s ", ln)] == [], r.stderr


WORKER_LOGS = r'''
import logging, sys
from pathlib import Path
from harness.studies import sweep as sw

def extra(scenario, result, summary):
    # what distributed's worker logs when a heartbeat meets a closed scheduler, from inside a worker
    logging.getLogger("distributed.worker").error("Failed to communicate with scheduler during heartbeat.")
    if scenario.controller["m"] == 2.0:
        raise ValueError("our own error")
    return {}

fmus = {"plant": sys.argv[1], "controller": sys.argv[2]}
stats = sw.sweep("contact", [{"controller.m": 1.0}, {"controller.m": 2.0}], Path("t.csv"), fmus, workers=2,
                 duration=0.2, extra=extra)
print(stats["failed"], [r["error"] for r in sw.read_table(Path("t.csv"))])
'''


@pytest.mark.fmu
def test_a_workers_dask_log_is_held_back_and_a_cases_own_error_kept(fmus, tmp_path):
    r = subprocess.run([sys.executable, "-c", WORKER_LOGS, str(fmus["plant"]), str(fmus["controller"])],
                       cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "heartbeat" not in r.stderr and not _leaks(r.stderr), r.stderr
    assert r.stdout.startswith("1 ") and "ValueError: our own error" in r.stdout, r.stdout


CLIENT_LOGS = r'''
import logging
from harness.studies import dask_quiet
log = logging.getLogger("distributed.scheduler")
with dask_quiet.quiet():
    log.error("Failed to communicate with scheduler during heartbeat.")
    logging.getLogger("distributed.client").warning("a client warning")
log.error("after the sweep")
'''


def test_the_clients_dask_log_is_held_back_for_the_sweep_only(tmp_path):
    r = subprocess.run([sys.executable, "-c", CLIENT_LOGS], cwd=tmp_path, env=_env(), capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].endswith("distributed.scheduler - ERROR - after the sweep"), r.stderr


@pytest.mark.fmu
def test_a_scheduler_that_does_not_answer_is_one_line(fmus, tmp_path):
    import socket
    with socket.socket() as s:                  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**_env(), "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
    r = subprocess.run([sys.executable, "-m", "harness", "sweep", "--grid", "controller.m=1,2", "--scheduler",
                        f"tcp://127.0.0.1:{port}", *_fmu_dir(fmus)], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [
        f"python -m harness sweep: error: --scheduler tcp://127.0.0.1:{port}: no dask scheduler answered "
        f"(Timed out trying to connect to tcp://127.0.0.1:{port} after 2 s)"], r.stderr
