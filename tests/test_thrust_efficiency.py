"""The thrust-efficiency estimate (control/thrust_efficiency.py, issue #25): PX4's
hover-thrust estimator's job in newtons, the collective divided by m f_z / T_c."""

from __future__ import annotations

import math

import pytest

import standoff_mj
from standoff_mj.control.setpoints import AttitudeSetpoint
from standoff_mj.control.thrust_efficiency import ThrustEfficiency, ThrustEfficiencyParams
from standoff_mj.frames import quat_from_yaw


def test_the_estimate_is_the_first_order_low_pass_of_the_ratio():
    """A constant ratio eta0 = m f_z / T_c: after n samples eta0 + (1 - eta0) (1 - a)^n, a =
    1 - exp(-1 / (rate tau)) (the exact discretisation), to rounding."""
    p = ThrustEfficiencyParams(enabled=True, time_constant_s=1.0)
    e = ThrustEfficiency(p, mass=2.0, rate_hz=50.0, min_thrust=4.0)
    a = 1.0 - math.exp(-1.0 / 50.0)
    eta0 = 0.8
    for n in range(1, 151):
        got = e.update(0.8 * 20.0 / 2.0, 20.0)  # f_z = eta0 T_c / m
        assert got == pytest.approx(eta0 + (1.0 - eta0) * (1.0 - a) ** n, rel=1e-12), n
    # 3 time constants: within 5 % of the step.
    assert abs(e.eta - eta0) < 0.05 * (1.0 - eta0)


def test_idle_samples_are_skipped_and_the_ratio_is_clamped():
    p = ThrustEfficiencyParams(enabled=True, min_efficiency=0.5, max_efficiency=1.5)
    e = ThrustEfficiency(p, mass=2.0, rate_hz=50.0, min_thrust=4.0)
    assert e.update(9.81, 3.0) == 1.0  # below min_thrust: on the ground, no information
    for _ in range(2000):
        e.update(0.0, 20.0)  # free fall reads 0: clamped at 0.5, not 0
    assert e.eta == pytest.approx(0.5, abs=1e-9)
    e.reset()
    assert e.eta == 1.0


@pytest.mark.parametrize(
    "kw, msg",
    [({"time_constant_s": 0.0}, "time_constant_s"), ({"min_efficiency": 0.0}, "min_efficiency"),
     ({"max_efficiency": 0.9}, "min_efficiency, max_efficiency"), ({"enabled": 1}, "enabled")],
)  # fmt: skip
def test_bad_params_name_themselves(kw, msg):
    with pytest.raises(ValueError, match=msg):
        ThrustEfficiencyParams(**kw)


def test_it_needs_an_accelerometer():
    s = standoff_mj.load_scenario(
        "paper-2d-moving",
        ["control.thrust_efficiency.enabled=true", 'wind_observer.source="truth"'],
    )
    with pytest.raises(ValueError, match="control.thrust_efficiency.enabled needs"):
        standoff_mj.build_rollout(s)


def test_off_changes_nothing_on_it_scales_the_collective(monkeypatch):
    """Off (the default) the cascade has no estimate. On, the velocity loop's collective is
    divided by the estimate, which in hover on the force-lag rotors (no inflow) reads 1 to
    the accelerometer's noise and the body's drag."""
    off = standoff_mj.build_rollout(standoff_mj.load_scenario("paper-2d-static", ["duration=3"]))
    assert off.controller.thrust_efficiency is None
    sets = ["duration=3", "control.thrust_efficiency.enabled=true"]
    ro = standoff_mj.build_rollout(standoff_mj.load_scenario("paper-2d-static", sets))
    ro.start()
    ro.advance(1000)
    c = ro.controller
    eta = c.thrust_efficiency.eta
    assert 0.95 < eta < 1.05, eta
    fixed = AttitudeSetpoint(quat_from_yaw(0.3), 20.0)
    monkeypatch.setattr(c.velocity, "update", lambda state, sp: fixed)
    out = c.update_velocity(None, None)
    assert out.thrust == 20.0 / eta and out.quat_wb == fixed.quat_wb
    assert c.attitude_sp is out


def test_on_the_power_train_it_holds_a_static_orbit_tighter():
    """paper-2d-static-real as a real vehicle (realism = "real", 15 m/s, 2 m/s wind), seed 15
    (the worst of 30 without it): the standoff RMS over the final 60 s halves, 4.02 -> 2.14 m
    measured (ratio 0.53), and ends under the issue's 2 % R = 4 m; without it the thrust
    curve's loss sits in the velocity loop's integrators, which lag it around the orbit."""
    sets = ['realism="real"', "guidance.speed=15.0", "wind.velocity=[2.0, 0.0, 0.0]", "seed=15"]
    off = standoff_mj.run(standoff_mj.load_scenario("paper-2d-static-real", [
        *sets, "control.thrust_efficiency.enabled=false"])).metrics  # fmt: skip
    on = standoff_mj.run(standoff_mj.load_scenario("paper-2d-static-real", [
        *sets, "control.thrust_efficiency.enabled=true"])).metrics  # fmt: skip
    # 0.7: the measured 0.53 with room for seed-to-seed rounding changes, far from 1 (no
    # effect); the bound on `on` is the issue's.
    assert on.standoff_rms <= 0.7 * off.standoff_rms, (off.standoff_rms, on.standoff_rms)
    assert on.standoff_rms <= 0.02 * 200.0, on.standoff_rms
