"""Parameter checks shared by every module: errors name the owner, the field and the value.

``ValueError("CameraParams.rate_hz must be > 0, got -5.0")`` - the message carries
what the user typed so it can be found in a scenario file.
"""

from __future__ import annotations

import math

import numpy as np

from standoff_mj.frames import Vec3


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def finite(owner: str, name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number."""
    if not _number(value) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")


def positive(owner: str, name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number > 0."""
    if not _number(value) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{owner}.{name} must be > 0, got {value!r}")


def positive_number(key: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` (numpy scalars too) is a finite number > 0;
    ``key`` names it in the message (``guidance.radius``, or a function's argument)."""
    if not isinstance(value, (int, float, np.floating, np.integer)) or not (
        math.isfinite(value) and value > 0
    ):
        raise ValueError(f"{key} must be a finite number > 0, got {value!r}")


def non_negative(owner: str, name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number >= 0."""
    if not _number(value) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{owner}.{name} must be >= 0, got {value!r}")


def probability(owner: str, name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``0 <= value < 1``."""
    if not _number(value) or not (0.0 <= value < 1.0):
        raise ValueError(f"{owner}.{name} must be in [0, 1), got {value!r}")


def in_range(owner: str, name: str, value: float, lo: float, hi: float) -> None:
    """Raise ``ValueError`` unless ``lo < value <= hi``."""
    if not _number(value) or not (lo < value <= hi):
        raise ValueError(f"{owner}.{name} must be in ({lo}, {hi}], got {value!r}")


def vec3(owner: str, name: str, value) -> Vec3:
    """A finite 3-vector as a tuple of floats, or ``ValueError``."""
    try:
        vec = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} must be a 3-vector, got {value!r}") from None
    if len(vec) != 3 or not all(math.isfinite(c) for c in vec):
        raise ValueError(f"{owner}.{name} must be a finite 3-vector, got {value!r}")
    return vec  # type: ignore[return-value]


def steps_per_period(key: str, rate_hz: float, physics_dt: float) -> int:
    """Number of physics steps in one period of a loop running at ``rate_hz`` [Hz].

    ``key`` names the setting in errors (e.g. ``control.rate_hz``). Raises
    ``ValueError`` unless the rate is positive and its period a whole multiple of
    the physics step ``physics_dt`` [s] (to 1e-9 relative), as every loop must be.
    """
    if not _number(rate_hz) or not math.isfinite(rate_hz) or rate_hz <= 0:
        raise ValueError(f"{key} must be > 0 Hz, got {rate_hz!r}")
    ratio = 1.0 / (rate_hz * physics_dt)
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{key} = {rate_hz} Hz: its period {1.0 / rate_hz:.6g} s is not a whole "
            f"multiple of the physics step {physics_dt:.6g} s"
        )
    return n
