"""Python's cyclic garbage collector, paused while a run steps.

A collection of the oldest generation walks every tracked object of the process (tens of
thousands once numpy, fmpy and the FMUs are loaded): milliseconds that would otherwise
fall into a run wherever the allocation count happens to trigger them.  A run's loop and
the FMUs' steps make no reference cycles, so their garbage is freed by reference counting,
which goes on; the master pauses only the cycle collector, for the run, and restores it
after.  Runs in several threads share one pause, which ends with the last of them.
"""
from __future__ import annotations

import gc
import threading
from contextlib import contextmanager

_lock = threading.Lock()
_runs = 0                 # runs inside the pause now
_was_enabled = False      # the collector's state when the pause began


@contextmanager
def collector_paused():
    """The cyclic garbage collector off inside the block (as it was before once the last
    concurrent block ends); reference counting frees garbage as usual."""
    global _runs, _was_enabled
    with _lock:
        if _runs == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
        _runs += 1
    try:
        yield
    finally:
        with _lock:
            _runs -= 1
            if _runs == 0 and _was_enabled:
                gc.enable()
