"""The flight envelope of our vehicle with our flight controller, per rotor model, as flown.

The figures are what ``benchmarks/envelope.py`` measures (straight, level flight in still
air at 100 m; climbs; docs/rotors-and-air.md, "The envelope"), declared here once so that
loading a scenario can warn, without MuJoCo, when its orbit asks for more;
``tests/test_envelope.py`` flies each model at its figure (held) and above it (not held),
so a change of the model or the controller that moves a figure fails there.

* airspeed: the fastest level airspeed held within 2 % over 10 s [m/s];
* climb: the fastest climb held within 2 % [m/s];
* descent: the vortex-ring boundary, 0.5 v_h = 3.1 m/s along world z (v_h = 6.29 m/s, the
  hover induced velocity of the MJCF's rotors): faster axial descents fly in the model
  (its thrust holds the value at 0.5 v_h, and the rotor-speed model logs ``vortex_ring``)
  but not in the air, where thrust is lost and the vehicle drops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from standoff_mj.world.wind_params import log_shear_factor

__all__ = ["Envelope", "ENVELOPES", "envelope_key", "mean_wind_at", "orbit_airspeed"]


@dataclass(frozen=True, slots=True)
class Envelope:
    """airspeed_m_s: level airspeed held [m/s]; climb_m_s: climb rate held [m/s];
    descent_m_s: the vortex-ring boundary [m/s]; limit: what bounds the airspeed."""

    airspeed_m_s: float
    climb_m_s: float
    descent_m_s: float
    limit: str


_VRS = 3.1  # 0.5 v_h, v_h = 6.29 m/s (world.rotors.RotorSpeedModel.v_h of the MJCF)

ENVELOPES = {
    # Body drag only: 28 held at the 45 deg tilt limit (sqrt(m g / k) = 28.0).
    "force_lag": Envelope(28.0, 16.0, _VRS, "tilt limit (45 deg) at 28.0 m/s"),
    # Rotor drag as well: 21 held at 43.6 deg, the tilt limit reached at 21.5.
    "speed": Envelope(21.0, 14.0, _VRS, "tilt limit (45 deg) at 21.5 m/s"),
    # Throttle through PX4's static thrust curve, which knows no inflow: at 20 m/s and
    # 39 deg the rotors give ~63 % of the commanded thrust, the integrators run out (19.3
    # of 20); the rotors' speed ceiling at 20.9.
    "esc": Envelope(19.0, 7.5, _VRS, "thrust map without inflow; rotor speed ceiling at 20.9 m/s"),
}


def envelope_key(rotors) -> str:
    """``ENVELOPES`` key of a ``[rotors]`` section: its model, or ``esc`` for the power train."""
    if rotors.model == "speed" and rotors.thrust_map == "esc":
        return "esc"
    return "speed" if rotors.model == "speed" else "force_lag"


def mean_wind_at(wind, altitude: float) -> tuple[float, float]:
    """Horizontal mean wind [m/s, world ENU] of a ``[wind]`` section at ``altitude`` [m]:
    ``wind.velocity`` times the log profile's ``ln(z / z0) / ln(z_ref / z0)`` if
    ``wind.shear = "log"`` (turbulence and gusts left out)."""
    wx, wy = float(wind.velocity[0]), float(wind.velocity[1])
    if wind.shear == "log":
        f = log_shear_factor(altitude, wind.shear_reference_height, wind.roughness_length)
        wx, wy = wx * f, wy * f
    return wx, wy


def orbit_airspeed(speed: float, wind, altitude: float) -> float:
    """Largest airspeed [m/s] of an orbit flown at ground speed ``speed`` [m/s] in the mean
    wind of ``wind`` (a ``[wind]`` section) at ``altitude`` [m]: ``speed + |w|``, with the
    log profile's factor ``ln(z / z0) / ln(z_ref / z0)`` if ``wind.shear = "log"``
    (turbulence and gusts left out: they are not a steady demand)."""
    return speed + math.hypot(*mean_wind_at(wind, altitude))
