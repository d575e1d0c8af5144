"""Issue #25's acceptance in wind: ``paper-2d-moving-real`` as a real vehicle (the power train,
light turbulence; 15 m/s against the power train's 19 m/s) holds the standoff within 2 % R
in a steady wind of 60 % of the margin (0.6 x 4 m/s = 2.4 m/s) from every direction."""

from __future__ import annotations

import math

import pytest

import standoff_mj

MARGIN_FRACTION = 0.6  # the "up to 60 % of the margin between v0 and the envelope"
BOUND = 0.02  # standoff RMS over the final 60 s <= 2 % R


def _fly(direction_deg: float) -> tuple[float, float]:
    s0 = standoff_mj.load_scenario("paper-2d-moving-real")
    from standoff_mj.config.envelope import ENVELOPES, envelope_key

    held = ENVELOPES[envelope_key(s0.rotors)].airspeed_m_s
    w = MARGIN_FRACTION * (held - s0.guidance.speed)
    a = math.radians(direction_deg)
    s = standoff_mj.load_scenario(
        "paper-2d-moving-real", [f"wind.velocity=[{w * math.cos(a)!r}, {w * math.sin(a)!r}, 0.0]"]
    )
    r = standoff_mj.run(s)
    assert r.status == "ok" and r.metrics.converged, (direction_deg, r.status)
    return r.metrics.standoff_rms, s.guidance.radius


# Into the target's motion and with it (the orbit's upwind arc the hardest): measured 0.72
# and 1.70 m of 6 m (the field turbulence).
@pytest.mark.parametrize("direction_deg", [0.0, 180.0])
def test_the_orbit_holds_in_wind_along_the_target(direction_deg):
    rms, radius = _fly(direction_deg)
    assert rms <= BOUND * radius, rms


@pytest.mark.slow
@pytest.mark.validate
@pytest.mark.parametrize("direction_deg", [45.0 * k for k in range(8)])
def test_the_orbit_holds_in_wind_from_every_direction(direction_deg):
    # Measured 0.72-1.71 m of 6 m over the eight directions (docs/rotors-and-air.md).
    rms, radius = _fly(direction_deg)
    assert rms <= BOUND * radius, rms
