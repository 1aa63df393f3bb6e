"""Writing a run's results: CSV (first column ``time``) and a JSON of its settings.

Nothing is ever half-written: a whole file goes to a temporary name beside its
destination and is renamed into place (``os.replace``), so a reader sees the old file or
the new one.  ``RunFiles`` streams a run's rows as it goes: its JSON says
``"complete": false`` from the start and ``true`` only at the end, so a run that ends early
(an error, Ctrl-C, SIGTERM, even SIGKILL) leaves its rows so far and says so.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import tempfile
import threading
from pathlib import Path
from typing import Optional

import numpy as np

from .master import Result

CSV_FORMAT = "%.10g"


def atomic_write(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def _csv_lines(table: np.ndarray) -> bytes:
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt=CSV_FORMAT)
    return buf.getvalue().encode()


def write_csv(result: Result, path: Path) -> Path:
    """CSV as the FMI cross-check rules ask: first column ``time``, then variable names."""
    names = list(result.columns)
    table = np.column_stack([result.time] + [result.columns[n] for n in names]) if len(result.time) \
        else np.zeros((0, len(names) + 1))
    return atomic_write(path, (",".join(["time"] + names) + "\n").encode() + _csv_lines(table))


def _json_doc(result: Optional[Result], extra: Optional[dict]) -> dict:
    if result is None:
        return dict(extra or {})
    return {"settings": result.settings, "error": result.error, "wall_time_s": result.wall_time,
            "retries": [{"time": t, "fmu": fmu, "substeps": n} for t, fmu, n in result.retries],
            **(extra or {})}


def write_json(result: Optional[Result], path: Path, extra: dict | None = None) -> Path:
    return atomic_write(path, (json.dumps(_json_doc(result, extra), indent=2, default=str) + "\n").encode())


class RunFiles:
    """``<stem>.csv`` and ``<stem>.json`` of one run, written as it goes (a ``Setup.sink``).

    The JSON is written first with ``"complete": false``; the CSV gets its header at
    ``begin`` and each block of complete rows at ``rows``, whole lines in one write; at
    ``finish`` the JSON is replaced by the final one (``complete`` and, if not, ``reason``).
    Killed outright (SIGKILL), the run leaves a CSV of whole rows (up to the last block the
    master flushed, every 1024 rows) and a JSON that still says it is incomplete.
    """

    RUNNING = "the run did not finish: the process ended while it was running"

    def __init__(self, stem: Path, extra: Optional[dict] = None, units=None):
        """``units(names)``, if given: the CSV columns' units (name -> unit), written into
        the final JSON as ``units``."""
        stem = Path(stem)
        # appended, not with_suffix: a name like "freespace_estimates_x0.8" keeps its dot
        self.csv, self.json = stem.with_name(stem.name + ".csv"), stem.with_name(stem.name + ".json")
        self.extra = dict(extra or {})
        self.rows_written = 0
        self._fd = None
        self._units, self.units = units, None
        write_json(None, self.json, {**self.extra, "complete": False, "reason": self.RUNNING})
        with contextlib.suppress(FileNotFoundError):
            self.csv.unlink()                    # an older run's table must not pass for this one

    def begin(self, names) -> None:
        if self._units is not None:
            self.units = self._units(list(names))
        self._fd = os.open(self.csv, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._write((",".join(names) + "\n").encode())

    def rows(self, times, block) -> None:
        self._write(_csv_lines(np.column_stack([times, block])))
        self.rows_written += len(block)
        _pause_hook(self.rows_written)

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]

    def finish(self, result: Optional[Result], reason: Optional[str] = None,
               extra: Optional[dict] = None) -> None:
        """Close the CSV and write the final JSON; ``reason`` (or ``result.error``) marks the
        run incomplete."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        reason = reason or (result.error if result is not None else None)
        doc = {**self.extra, **(extra or {}), "complete": reason is None, "rows": self.rows_written}
        if self.units is not None:
            doc["units"] = self.units
        if reason is not None:
            doc["reason"] = reason
        write_json(result, self.json, doc)


def _pause_hook(rows: int) -> None:
    """Test hook: with ``ZB_RESULTS_STOP_AFTER_ROWS=N`` the process stops itself (SIGSTOP)
    once N rows are on disk, so a test can kill it at a known point."""
    limit = os.environ.get("ZB_RESULTS_STOP_AFTER_ROWS")
    if limit and rows >= int(limit):
        os.kill(os.getpid(), signal.SIGSTOP)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an interrupt so that a run ends the way Ctrl-C ends it."""


_SEEN: list = []
"""The signals ``interrupts_raised`` has turned into interrupts in this process so far."""


def interrupted() -> Optional[str]:
    """The name of the signal that interrupted this process's run, or None: an FMU's failed
    call after it is the interrupt's doing, not the FMU's."""
    return _SEEN[0] if _SEEN else None


class Interrupts:
    """What ``interrupts_raised`` caught: ``signal`` is the name of the first one, or None."""

    signal: Optional[str] = None

    def reraise(self) -> None:
        """Raise the interrupt again where it was swallowed: a handler runs in whatever Python
        code is running, which may be an FMU's (the FMUs run in this interpreter), and the FMU
        turns it into a failed call instead of letting it through."""
        if self.signal == "SIGTERM":
            raise Terminated("terminated by SIGTERM")
        if self.signal == "SIGINT":
            raise KeyboardInterrupt("interrupted by SIGINT")


@contextlib.contextmanager
def interrupts_raised():
    """Within the block, SIGTERM raises ``Terminated`` and SIGINT ``KeyboardInterrupt``, and the
    yielded ``Interrupts`` remembers which came (main thread only; elsewhere nothing changes)."""
    caught = Interrupts()
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return

    def _raise(signum, frame):
        name = signal.Signals(signum).name
        caught.signal = caught.signal or name
        _SEEN.append(name)
        if name == "SIGTERM":
            raise Terminated("terminated by SIGTERM")
        raise KeyboardInterrupt("interrupted by SIGINT")
    previous = {s: signal.signal(s, _raise) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield caught
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
