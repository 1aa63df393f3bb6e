"""Wiring as data: a connection is (source, variable, destination, variable)."""
from __future__ import annotations

from typing import NamedTuple


class Connection(NamedTuple):
    src: str
    src_var: str
    dst: str
    dst_var: str


def wire(src: str, dst: str, *names: str):
    """Connections of equally named signals from ``src`` to ``dst``."""
    return [Connection(src, n, dst, n) for n in names]

