"""The wind's parameters (the scenario's ``[wind]`` section) and the MIL-HDBK-1797 severity
table, apart from the Dryden generator so that loading a scenario imports no scipy."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["SEVERITIES", "WindParams"]


# MIL-HDBK-1797: wind speed at 20 ft for the three turbulence levels [kt].
SEVERITIES = {"light": 15.0, "moderate": 30.0, "severe": 45.0}


@dataclass(frozen=True)
class WindParams:
    """Wind of a run; the scenario's ``[wind]`` section is this dataclass
    (:class:`standoff_mj.config.scenario.WindSpec`), so the field names are its keys.

    velocity [m/s, world ENU]: steady wind (at ``shear_reference_height`` when sheared);
    drag acts on velocity relative to the wind. turbulence: none / light / moderate /
    severe (Dryden, MIL-HDBK-1797 low altitude); turbulence_altitude [m above ground] and
    turbulence_airspeed [m/s] fix its scales; shear: none / log; shear_reference_height,
    roughness_length [m]; gust_amplitude [m/s, world ENU], gust_start, gust_duration,
    gust_period [s] (1-cosine; inf period: once); update_hz [Hz]: rate at which a varying
    wind is applied."""

    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = "none"
    turbulence_altitude: float = 100.0
    turbulence_airspeed: float = 20.0
    shear: str = "none"
    shear_reference_height: float = 6.096
    roughness_length: float = 0.0457
    gust_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_start: float = 0.0
    gust_duration: float = 1.0
    gust_period: float = math.inf
    update_hz: float = 100.0

    @property
    def varies(self) -> bool:
        """True if the wind changes in time or with height (a block must update it)."""
        return self.turbulence != "none" or self.shear != "none" or any(self.gust_amplitude)
