"""The command line's exit codes (``harness/cli.py``'s docstring says when each is given)
and the error that gives ``EXIT_MISSING``."""

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_TRIPPED, EXIT_MISSING, EXIT_UNSTABLE = 0, 1, 2, 3, 4, 5
EXIT_SIGNAL = 128
"""Stopped by a signal: 128 + its number (130 Ctrl-C, 143 SIGTERM), as shells report it."""


class MissingExtra(RuntimeError):
    """An optional dependency is missing: says which install line adds it."""
