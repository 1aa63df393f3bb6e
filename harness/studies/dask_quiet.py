"""Keeping dask.distributed's own log off the console during a sweep (imported only where
dask is installed).

distributed logs its internal states to stderr: at Ctrl-C each worker warns that its
cancelled task "ended with CancelledError", and at the cluster's close a worker's heartbeat
that was on its way when the scheduler went reports a ``CommClosedError`` with its
traceback.  Neither is news to the person at the console: what a sweep did is in its table
and its closing line, and a case that failed for a reason of distributed's (a worker that
died under it) is a failed row with the reason in its ``error`` cell.  So for the time of
a sweep the loggers below let nothing through, in this process (the client, and the
scheduler and the nannies of a LocalCluster) and in the LocalCluster's worker processes
(``QuietWorker``).  Errors of the project's own are exceptions, not log records, and are
unaffected.
"""
from __future__ import annotations

import contextlib
import logging
import signal
import threading

from distributed.diagnostics.plugin import WorkerPlugin

LOGGERS = ("distributed", "tornado", "asyncio")
"""The loggers held back, with every logger below them."""

SILENT = logging.CRITICAL + 1


def _loggers() -> list:
    names = [n for n in logging.root.manager.loggerDict
             if any(n == root or n.startswith(root + ".") for root in LOGGERS)]
    return [logging.getLogger(n) for n in sorted(set(names) | set(LOGGERS))]


def silence() -> tuple:
    """Every record of those loggers dropped; returns what ``restore`` needs (a handler
    may serve several of them: its level is kept once, as it was before)."""
    loggers, handlers = [], {}
    for lg in _loggers():
        loggers.append((lg, lg.level))
        lg.setLevel(SILENT)
        for h in lg.handlers:
            handlers.setdefault(h, h.level)
            h.setLevel(SILENT)
    return loggers, handlers


def restore(saved: tuple) -> None:
    loggers, handlers = saved
    for lg, level in loggers:
        lg.setLevel(level)
    for h, level in handlers.items():
        h.setLevel(level)


@contextlib.contextmanager
def quiet():
    """distributed's log held back in this process for the block."""
    saved = silence()
    try:
        yield
    finally:
        restore(saved)


@contextlib.contextmanager
def signals_ignored(*signums):
    """The signals ignored for the block (main thread only; elsewhere nothing changes).  A
    worker process started meanwhile keeps SIGINT ignored: a Ctrl-C at the console reaches
    every process of its group, and the workers are closed by the client, not by it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in signums}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


class QuietWorker(WorkerPlugin):
    """In each worker process of our LocalCluster (also one restarted later): distributed's
    log held back, and SIGINT ignored (the Ctrl-C that stops the sweep is the client's to
    handle; a worker that took it would print its own traceback)."""

    name = "harness-quiet-worker"

    def setup(self, worker) -> None:
        silence()
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
