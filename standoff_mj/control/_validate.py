"""Parameter checks shared by the control loops: errors name the field and the value."""

from __future__ import annotations

import math


def positive(owner: str, name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number > 0."""
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")


def non_negative(owner: str, name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number >= 0."""
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{owner}.{name} must be a finite number >= 0, got {value!r}")


def in_range(owner: str, name: str, value: float, lo: float, hi: float) -> None:
    """Raise ``ValueError`` unless ``lo < value <= hi``."""
    if not isinstance(value, (int, float)) or not (lo < value <= hi):
        raise ValueError(f"{owner}.{name} must be in ({lo}, {hi}], got {value!r}")


def steps_per_period(name: str, rate_hz: float, physics_dt: float) -> int:
    """Number of physics steps in one period of a loop running at ``rate_hz``.

    Raises ``ValueError`` unless the period is a whole multiple of the physics
    step (to 1e-9 relative), as every loop must be.
    """
    positive("rates", name, rate_hz)
    ratio = 1.0 / (rate_hz * physics_dt)
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"rates.{name} = {rate_hz} Hz: its period {1.0 / rate_hz:.6g} s is not a whole "
            f"multiple of the physics step {physics_dt:.6g} s"
        )
    return n
