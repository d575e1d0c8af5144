"""Every vehicle's block columns with a vehicle axis: ``fleet_<name>`` (T, N, ...).

A block that fills log columns (:class:`standoff_mj.interfaces.LogSource`) declares them
once, per vehicle: vehicle 0's keep their own names (``rotor_cmd``, ``gimbal``,
``rotor_speed``, ...: what the first round's logs, plots and scripts read), and in a fleet
the same block kind of every vehicle is stacked into ``fleet_<name>`` of shape
``(N, *shape)`` (row 0 = vehicle 0's column). Stacked only where every vehicle's block of
that kind declares the same columns (a user's block for one vehicle with other columns is
logged for vehicle 0 only, as before).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from standoff_mj.interfaces import LogSource

__all__ = ["FleetStack", "stack"]


class FleetStack:
    """The log source ``fleet_<name>`` (N, *shape) of N same-kind blocks (module docstring).

    blocks: one LogSource per vehicle, in vehicle order, with equal ``log_columns``.
    skip: column names not stacked (declared elsewhere, e.g. ``fleet_nav_pos``).
    """

    def __init__(self, blocks: Sequence[LogSource], skip: frozenset[str] = frozenset()) -> None:
        self.blocks = tuple(blocks)
        n = len(self.blocks)
        cols = self.blocks[0].log_columns
        self.log_columns: dict[str, tuple] = {}
        self._spans: list[tuple[int, int]] = []  # (offset, size) of each kept column in a row
        off = 0
        for name, shape in cols.items():
            size = math.prod(shape)
            if f"fleet_{name}" not in skip:
                self.log_columns[f"fleet_{name}"] = (n, *tuple(shape))
                self._spans.append((off, size))
            off += size

    def log_row(self, t: float) -> tuple:
        rows = [b.log_row(t) for b in self.blocks]
        out: tuple = ()
        for off, size in self._spans:
            for r in rows:
                out += tuple(r[off : off + size])
        return out


def stack(blocks: Sequence[object], skip: frozenset[str] = frozenset()) -> FleetStack | None:
    """A :class:`FleetStack` of ``blocks`` (one per vehicle, N >= 2) if every one is a
    LogSource with the same columns and some column is left after ``skip``; else None."""
    if len(blocks) < 2 or not all(isinstance(b, LogSource) for b in blocks):
        return None
    cols = dict(blocks[0].log_columns)  # type: ignore[attr-defined]
    if not cols or any(dict(b.log_columns) != cols for b in blocks[1:]):  # type: ignore[attr-defined]
        return None
    st = FleetStack(blocks, skip)  # type: ignore[arg-type]
    return st if st.log_columns else None
