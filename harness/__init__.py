"""Co-simulation master on fmpy, the paper's scenarios and the command line."""

import time as _time

STARTED = _time.perf_counter()
"""When the command started (this package is imported first), for "whole command" times."""
