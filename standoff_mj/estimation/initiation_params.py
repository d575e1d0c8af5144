"""Gated track initiation's parameters (the scenario's ``[initiation]`` section), apart from
the tracker so that loading a scenario imports no estimator."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from standoff_mj.params import key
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

    enabled: bool = field(
        default=False, metadata=key("", "M-of-N gated track initiation before the EKF (re)starts")
    )
    confirm_m: int = field(
        default=5, metadata=key("frames", "M of M-of-N: consistent gated candidates needed")
    )
    confirm_n: int = field(
        default=10, metadata=key("frames", "N of M-of-N: within the last N camera frames")
    )
    gate_probability: float = field(
        default=0.997, metadata=key("-", "chi-square gate (2 dof) on a candidate's position")
    )
    max_speed_m_s: float = field(
        default=6.0, metadata=key("m/s", "fastest plausible target (gate growth, consistency)")
    )
    consistency_m: float = field(
        default=2.0, metadata=key("m", "position noise of one back-projected candidate")
    )
    max_gate_m: float = field(default=200.0, metadata=key("m", "largest gate radius (a long loss)"))
    predict_std_m: float = field(
        default=8.0, metadata=key("m", "1-sigma cap of a lost track's prediction gate")
    )
    motion_window_s: float = field(
        default=3.0, metadata=key("s", "outside that gate a candidate must move for this long")
    )
    min_speed_m_s: float = field(
        default=1.0, metadata=key("m/s", "... at least this fast (slower: a parked look-alike)")
    )
    clutter_radius_m: float = field(
        default=8.0, metadata=key("m", "clutter-map cell around rejected look-alikes; 0 off")
    )
    clutter_memory_s: float = field(
        default=120.0, metadata=key("s", "a clutter point is forgotten this long after last seen")
    )
    road_gate_m: float = field(
        default=0.0,
        metadata=key(
            "m",
            "refuse a candidate farther than this from the road the track was on (the cue's "
            "or the last fix's; the scene's road geoms); 0: off",
        ),
    )
    continuity_test: bool = field(
        default=True,
        metadata=key(
            "",
            "restart a lost track only on a car whose position and velocity continue the last fix",
        ),
    )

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
        c = self.road_gate_m
        if not (isinstance(c, (int, float)) and math.isfinite(c) and c >= 0.0):
            raise ValueError(f"{own}.road_gate_m must be >= 0 m, got {c!r}")
