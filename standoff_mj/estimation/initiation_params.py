"""Gated track initiation's parameters (the scenario's ``[initiation]`` section), apart from
the tracker so that loading a scenario imports no estimator."""

from __future__ import annotations

import math
from dataclasses import dataclass

from standoff_mj.validate import positive

__all__ = ["InitiationParams"]


@dataclass(frozen=True, slots=True)
class InitiationParams:
    """Track initiation (``[initiation]``).

    enabled: wrap the EKF in :class:`GatedInitiation` (false: the EKF initialises on the
    first detection, as before). confirm_m, confirm_n: M-of-N confirmation, camera frames,
    1 <= M <= N. gate_probability: chi-square gate (2 dof) on the candidate's horizontal
    position, in (0, 1). max_speed_m_s: the fastest plausible target [m/s] > 0 (the cue's
    growth while searching, candidate consistency). consistency_m: position noise of one
    back-projected candidate [m] > 0 (also the s_m of the gate). max_gate_m: cap on the gate
    radius [m] > 0. predict_std_m: cap on the 1-sigma of the lost track's prediction gate [m]
    > 0. motion_window_s [s] > 0, min_speed_m_s [m/s] > 0: outside that gate a candidate is
    confirmed only if it moved at min_speed to max_speed over motion_window (slower: clutter).
    clutter_radius_m: clutter-map cell [m] >= 0 (0: no map).
    clutter_memory_s: how long a clutter point is kept after last seen [s] > 0.
    continuity_test: once lost, confirm only a chain spanning ``motion_window_s`` whose
    straight-line fit (position and velocity) continues the last fix under the EKF's motion
    model (:meth:`GatedInitiation._continues_last_fix`), and while searching one beyond the
    cue's own gate only if it continues the cue; false: the earlier rule (M-of-N alone
    inside the prediction gate, and anywhere inside the searching gate).
    """

    enabled: bool = False
    confirm_m: int = 5
    confirm_n: int = 10
    gate_probability: float = 0.997
    max_speed_m_s: float = 6.0
    consistency_m: float = 2.0
    max_gate_m: float = 200.0
    predict_std_m: float = 8.0
    motion_window_s: float = 3.0
    min_speed_m_s: float = 1.0
    clutter_radius_m: float = 8.0
    clutter_memory_s: float = 120.0
    continuity_test: bool = True

    def __post_init__(self) -> None:
        own = "initiation"
        for name in ("confirm_m", "confirm_n"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{own}.{name} must be an integer >= 1, got {v!r}")
        if self.confirm_m > self.confirm_n:
            raise ValueError(
                f"{own}.confirm_m must be <= confirm_n = {self.confirm_n!r}, got {self.confirm_m!r}"
            )
        g = self.gate_probability
        if not isinstance(g, (int, float)) or not (0.0 < g < 1.0):
            raise ValueError(f"{own}.gate_probability must be in (0, 1), got {g!r}")
        for name in ("max_speed_m_s", "consistency_m", "max_gate_m", "clutter_memory_s",
                     "predict_std_m", "motion_window_s", "min_speed_m_s"):  # fmt: skip
            positive(own, name, getattr(self, name))
        c = self.clutter_radius_m
        if not (isinstance(c, (int, float)) and math.isfinite(c) and c >= 0.0):
            raise ValueError(f"{own}.clutter_radius_m must be >= 0 m, got {c!r}")
