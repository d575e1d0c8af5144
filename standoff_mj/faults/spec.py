"""A fault as scenario data: ``[[faults]]``, one table per fault (docs/faults.md).

``kind`` names what breaks; ``vehicle`` which vehicle (-1: every one); ``start`` [s] and
``duration`` [s] (``inf``: permanent) when; ``magnitude`` how badly, in the kind's own
unit (unset: the kind's default); ``motor`` which rotor for a motor fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from standoff_mj.params import key

__all__ = ["FaultSpec", "FailsafeSpec", "KINDS", "PLANNED_KINDS"]

# kind -> (unit of magnitude, default, (low, high) allowed, meaning of magnitude)
KINDS: dict[str, tuple[str, float, tuple[float, float], str]] = {
    "motor_degraded": ("-", 0.7, (0.0, 1.0), "fraction of its thrust the motor still gives"),
    "motor_failed": ("-", 0.0, (0.0, 0.0), "unused (the motor gives no thrust)"),
    "gnss_outage": ("-", 0.0, (0.0, 0.0), "unused (no fixes at all)"),
    "gnss_degraded": ("-", 5.0, (1.0, 100.0), "factor on the receiver's noise and bias"),
    "gnss_spoofed": ("m/s", 0.5, (0.0, 50.0), "drift rate of the spoofed position (east)"),
    "camera_blackout": ("-", 0.0, (0.0, 0.0), "unused (no detections)"),
    "camera_frozen": ("-", 0.0, (0.0, 0.0), "unused (the last frame repeats)"),
    "imu_spike": ("rad/s", 1.0, (-20.0, 20.0), "offset on the gyro axis `axis`"),
    "imu_stuck": ("-", 0.0, (0.0, 0.0), "unused (the gyro axis `axis` keeps its value)"),
    "mag_disturbed": ("T", 2e-5, (-1e-3, 1e-3), "field offset on the magnetometer axis `axis`"),
}
# Kinds of issue #27 not built yet: refused by name, so a scenario cannot silently fly
# without the fault it asks for.
PLANNED_KINDS = ("gimbal_stuck", "link_lost", "link_degraded", "battery_low",
                 "wind_gust")  # fmt: skip
_MOTORS = 4


@dataclass(frozen=True)
class FaultSpec:
    """One fault (``[[faults]]``). Times are simulated [s]; a fault is active on
    ``start <= t < start + duration``."""

    kind: str = field(
        default="gnss_outage",
        metadata=key("", "what breaks: " + ", ".join(KINDS)),
    )
    vehicle: int = field(
        default=0, metadata=key("", "the vehicle it hits (0 .. vehicles.count - 1; -1: all)")
    )
    start: float = field(default=0.0, metadata=key("s", "when it begins (simulated time)"))
    duration: float = field(
        default=math.inf, metadata=key("s", "how long it lasts (inf: to the end of the run)")
    )
    magnitude: float | None = field(
        default=None,
        metadata=key(
            "kind's", "how badly, in the kind's unit (unset: the kind's default; docs/faults.md)"
        ),  # fmt: skip
    )
    motor: int = field(default=0, metadata=key("", "the rotor of a motor fault (0 .. 3)"))
    axis: int = field(
        default=0, metadata=key("", "the body axis of an IMU or magnetometer fault (0 x, 1 y, 2 z)")
    )

    def __post_init__(self) -> None:
        if self.kind in PLANNED_KINDS:
            raise ValueError(f"kind {self.kind!r} is not built yet (issue #27); "
                             f"built: {', '.join(KINDS)}")  # fmt: skip
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, "
                             f"got {self.kind!r}")  # fmt: skip
        v = self.vehicle
        if isinstance(v, bool) or not isinstance(v, int) or v < -1:
            raise ValueError(f"vehicle must be an index >= 0 or -1 (all), got {v!r}")
        if not (math.isfinite(self.start) and self.start >= 0):
            raise ValueError(f"start must be a finite time >= 0 s, got {self.start!r}")
        if not (self.duration > 0):
            raise ValueError(f"duration must be > 0 s (inf: permanent), "
                             f"got {self.duration!r}")  # fmt: skip
        m = self.motor
        if isinstance(m, bool) or not isinstance(m, int) or not 0 <= m < _MOTORS:
            raise ValueError(f"motor must be a rotor index in [0, 3], got {m!r}")
        a = self.axis
        if isinstance(a, bool) or not isinstance(a, int) or not 0 <= a < 3:
            raise ValueError(f"axis must be a body axis in [0, 2], got {a!r}")
        unit, _, (lo, hi), meaning = KINDS[self.kind]
        x = self.magnitude
        if x is not None and not (math.isfinite(x) and lo <= x <= hi):
            if lo == hi:
                raise ValueError(f"magnitude: {self.kind} takes none ({meaning}), "
                                 f"got {x!r}")  # fmt: skip
            raise ValueError(f"magnitude of {self.kind} ({meaning}) must be in "
                             f"[{lo:g}, {hi:g}] {unit}, got {x!r}")  # fmt: skip

    @property
    def level(self) -> float:
        """The magnitude, or the kind's default where unset."""
        return KINDS[self.kind][1] if self.magnitude is None else float(self.magnitude)

    @property
    def end(self) -> float:
        """``start + duration`` [s] (inf: permanent)."""
        return self.start + self.duration

    def active(self, t: float) -> bool:
        """Whether the fault is on at ``t`` [s]."""
        return self.start <= t < self.end

    def hits(self, vehicle: int) -> bool:
        """Whether it hits vehicle ``vehicle``."""
        return self.vehicle in (-1, vehicle)


@dataclass(frozen=True)
class FailsafeSpec:
    """What a vehicle does when its GNSS is lost (``[failsafe]``, PX4's semantics: coast on
    the INS, then hold, then land; times from the monitor's "lost" flag). Active only in a
    run with ``[[faults]]`` (the monitors come with them)."""

    gnss_hold_after_s: float = field(
        default=60.0,
        metadata=key("s", "GNSS lost this long: stop the mission and hold (inf: never)"),
    )
    gnss_land_after_s: float = field(
        default=120.0,
        metadata=key("s", "GNSS lost this long: land where it is (inf: never)"),
    )
    land_speed: float = field(
        default=0.7, metadata=key("m/s", "failsafe descent rate (PX4 MPC_LAND_SPEED)")
    )

    def __post_init__(self) -> None:
        for name in ("gnss_hold_after_s", "gnss_land_after_s", "land_speed"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if self.gnss_land_after_s < self.gnss_hold_after_s:
            land, hold = self.gnss_land_after_s, self.gnss_hold_after_s
            raise ValueError(f"gnss_land_after_s ({land!r} s) must not come before "
                             f"gnss_hold_after_s ({hold!r} s)")  # fmt: skip
        if not math.isfinite(self.land_speed):
            raise ValueError(f"land_speed must be finite, got {self.land_speed!r}")
