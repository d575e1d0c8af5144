"""The wind's parameters (the scenario's ``[wind]`` section) and the MIL-HDBK-1797 severity
table, apart from the Dryden generator so that loading a scenario imports no scipy."""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, field

from standoff_mj.params import key

__all__ = ["SEVERITIES", "TURBULENCE_MODELS", "WindParams", "log_shear_factor"]


def log_shear_factor(z: float, reference_height: float, roughness: float) -> float:
    """ln(z / z0) / ln(z_ref / z0) for z > z0, else 0 (logarithmic wind profile). Here, in
    the light parameter module, so the scenario loader uses it without the wind block."""
    if z <= roughness:
        return 0.0
    return math.log(z / roughness) / math.log(reference_height / roughness)


# MIL-HDBK-1797: wind speed at 20 ft for the three turbulence levels [kt].
SEVERITIES = {"light": 15.0, "moderate": 30.0, "severe": 45.0}

# How turbulence reaches the vehicles (world/wind.py, world/dryden_field.py).
TURBULENCE_MODELS = ("series", "field")


def _finite(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _fail(name: str, msg: str) -> typing.NoReturn:
    # ``from_dict`` passes a message that starts with the key path through unchanged.
    raise ValueError(f"wind.{name}: {msg}")


@dataclass(frozen=True)
class WindParams:
    """Wind of a run; the scenario's ``[wind]`` section is this dataclass
    (:class:`standoff_mj.config.scenario.WindSpec`), so the field names are its keys. Drag
    acts on velocity relative to the wind; turbulence is Dryden (MIL-HDBK-1797 low
    altitude), gusts are 1-cosine."""

    velocity: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0),
        metadata=key("m/s, world ENU", "steady wind (at shear_reference_height if sheared)"),
    )
    turbulence: str = field(
        default="none",
        metadata=key("", "Dryden turbulence: none, light, moderate, severe (MIL-HDBK-1797)"),
    )
    turbulence_altitude: float = field(
        default=100.0,
        metadata=key("m", "altitude above ground of the Dryden scales and intensities"),
    )
    turbulence_airspeed: float = field(
        default=20.0,
        metadata=key("m/s", "airspeed of Taylor's frozen turbulence (space to time), series only"),
    )
    turbulence_model: str = field(
        default="series",
        metadata=key(
            "",
            "series (one Dryden series at turbulence_airspeed, shared by every vehicle) or "
            "field (one frozen Dryden field carried by the mean wind, sampled at each "
            "vehicle's position: correlated by separation, crossed at its own airspeed)",
        ),
    )
    turbulence_modes: int = field(
        default=128,
        metadata=key("", "random Fourier modes per component field (turbulence_model field)"),
    )
    shear: str = field(
        default="none",
        metadata=key("", "wind shear with height: none or log (logarithmic profile)"),
    )
    shear_reference_height: float = field(
        default=6.096, metadata=key("m", "height at which wind.velocity holds (20 ft)")
    )
    roughness_length: float = field(
        default=0.0457, metadata=key("m", "surface roughness z0 of the log profile")
    )
    gust_amplitude: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0),
        metadata=key("m/s, world ENU", "peak of the 1-cosine gust (0: none)"),
    )
    gust_start: float = field(default=0.0, metadata=key("s", "start of the first gust"))
    gust_duration: float = field(default=1.0, metadata=key("s", "length of one 1-cosine gust"))
    gust_period: float = field(
        default=math.inf, metadata=key("s", "gust repeat period (inf: once)")
    )
    update_hz: float = field(
        default=100.0, metadata=key("Hz", "rate at which a varying wind is applied")
    )

    def __post_init__(self) -> None:
        # Errors name the scenario key (wind.*): the section is this dataclass.
        levels = ("none", *SEVERITIES)
        if self.turbulence not in levels:
            _fail("turbulence", f"must be one of {', '.join(levels)}, got {self.turbulence!r}")
        if self.turbulence_model not in TURBULENCE_MODELS:
            _fail(
                "turbulence_model",
                f"must be one of {', '.join(TURBULENCE_MODELS)}, got {self.turbulence_model!r}",
            )
        n = self.turbulence_modes
        # Fewer than 16 modes are far from a Gaussian field (a sum of so few sinusoids).
        if isinstance(n, bool) or not isinstance(n, int) or n < 16:
            _fail("turbulence_modes", f"must be an integer >= 16, got {n!r}")
        if self.shear not in ("none", "log"):
            _fail("shear", f"must be 'none' or 'log', got {self.shear!r}")
        h = self.turbulence_altitude
        if not (_finite(h) and h >= 0):
            _fail("turbulence_altitude", f"must be an altitude >= 0 m above ground, got {h!r}")
        for name in ("turbulence_airspeed", "shear_reference_height", "roughness_length",
                     "gust_duration", "gust_period", "update_hz"):  # fmt: skip
            v = getattr(self, name)
            ok = _finite(v) or (name == "gust_period" and v == math.inf)  # inf: one gust
            if not (ok and v > 0):
                _fail(name, f"must be > 0, got {v!r}")
        if self.shear_reference_height <= self.roughness_length:
            _fail(
                "shear_reference_height",
                f"must be above wind.roughness_length ({self.roughness_length!r} m), "
                f"got {self.shear_reference_height!r}",
            )
        if not (_finite(self.gust_start) and self.gust_start >= 0):
            _fail("gust_start", f"must be >= 0 s, got {self.gust_start!r}")
        if self.gust_duration > self.gust_period:
            _fail("gust_duration", f"must not exceed wind.gust_period, got {self.gust_duration!r}")

    @property
    def varies(self) -> bool:
        """True if the wind changes in time or with height (a block must update it)."""
        return self.turbulence != "none" or self.shear != "none" or any(self.gust_amplitude)
