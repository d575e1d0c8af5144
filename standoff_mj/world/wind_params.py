"""The wind's parameters (the scenario's ``[wind]`` section) and the MIL-HDBK-1797 severity
table, apart from the Dryden generator so that loading a scenario imports no scipy."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from standoff_mj.params import key

__all__ = ["SEVERITIES", "WindParams"]


# MIL-HDBK-1797: wind speed at 20 ft for the three turbulence levels [kt].
SEVERITIES = {"light": 15.0, "moderate": 30.0, "severe": 45.0}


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
        default=20.0, metadata=key("m/s", "airspeed of Taylor's frozen turbulence (space to time)")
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

    @property
    def varies(self) -> bool:
        """True if the wind changes in time or with height (a block must update it)."""
        return self.turbulence != "none" or self.shear != "none" or any(self.gust_amplitude)
