"""#25: the paper's wind term (eqs. 11-13), ``guidance.wind = "observer"``: the field is
solved for the target's velocity relative to the air, so v0 is the airspeed all round the
orbit and the envelope is asked v0, not v0 + |w|."""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import replace

import numpy as np
import pytest

import standoff_mj
from standoff_mj.config.scenario import ScenarioWarning
from standoff_mj.guidance.law import GuidanceLaw, GuidanceParams


def test_the_wind_term_is_the_field_relative_to_the_air():
    """Command with wind w and target velocity v_t == the windless command for v_t - w, plus
    w (bit for bit); without ``wind = "observer"`` a wind estimate changes nothing."""
    p = GuidanceParams(radius=300.0, speed=20.0)
    w = (4.2, -1.5, 0.3)  # the vertical part is not used (not observed)
    uav, tgt, vt = (520.0, -140.0, 100.0), (10.0, 5.0, 0.0), (6.0, 2.0, 0.0)
    air = GuidanceLaw(replace(p, wind="observer"))
    air.set_wind_estimate(w)
    ref = GuidanceLaw(p)
    a = air.update(uav, tgt, vt)
    b = ref.update(uav, tgt, (vt[0] - w[0], vt[1] - w[1], vt[2]))
    assert a.velocity_w == (b.velocity_w[0] + w[0], b.velocity_w[1] + w[1], b.velocity_w[2])
    assert (a.accel_ff_w, a.yaw, a.yaw_rate_ff) == (b.accel_ff_w, b.yaw, b.yaw_rate_ff)
    # Far from the circle the field's command has the speed v0 (eq. 29): here in the air.
    ax, ay = a.velocity_w[0] - w[0], a.velocity_w[1] - w[1]
    assert abs(np.hypot(ax, ay) - 20.0) < 1e-9
    plain = GuidanceLaw(p)
    plain.set_wind_estimate(w)  # ignored: wind = "none"
    assert plain.update(uav, tgt, vt) == GuidanceLaw(p).update(uav, tgt, vt)


def _airspeed(wind_term: str):
    sets = ["duration=200", "rotors.model=speed", "wind.velocity=[4.2, 0.0, 0.0]",
            f"guidance.wind={wind_term!r}"]  # fmt: skip
    # The loader warns about the windless orbit (24.2 m/s asked of a 21 m/s envelope) only.
    with pytest.warns(ScenarioWarning) if wind_term == "none" else nullcontext():
        s = standoff_mj.load_scenario("paper-2d-moving", sets)
    r = standoff_mj.run(s)
    t, v = np.asarray(r.log.t), np.asarray(r.log.uav_vel)
    # One whole orbit (2 pi R / v0 = 94 s) after convergence (settled at 79.6 s, measured).
    sel = t >= t[-1] - 100.0
    return r, np.hypot(v[sel, 0] - 4.2, v[sel, 1]), np.hypot(v[sel, 0], v[sel, 1])


def test_in_wind_the_orbit_flies_constant_airspeed_inside_the_envelope():
    """paper-2d-moving on the rotor-speed model (21 m/s held, the tilt limit at 21.5) in a
    4.2 m/s wind. Without the wind term the ground speed is 20 and the upwind arc asks 24.2
    of airspeed: the vehicle runs into the tilt limit there (airspeed > 21). With it the
    airspeed stays at v0 within 0.2 m/s (1 % of v0, half the envelope's 2 % band: the wind
    observer's steady error and the velocity loop's lag in the turn; measured 0.03) and the
    ground speed swings by +-|w|."""
    r0, air0, _ = _airspeed("none")
    r1, air1, ground1 = _airspeed("observer")
    assert r0.status == "ok" and r1.status == "ok", (r0.reason, r1.reason)
    assert air0.max() > 21.0, air0.max()
    assert np.max(np.abs(air1 - 20.0)) <= 0.2, (air1.min(), air1.max())
    # The ground speed swings with the wind (20 - 4.2 to 20 + 4.2 at the extremes).
    assert ground1.max() - ground1.min() > 2 * 4.2 * 0.9, (ground1.min(), ground1.max())
    assert r1.metrics.standoff_rms <= 0.01 * 300.0
