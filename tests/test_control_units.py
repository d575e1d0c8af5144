"""Each control loop on its own, without the simulator (PX4-style controller unit tests)."""

import math

import numpy as np
import pytest

from standoff_mj.control import (
    AttitudeController,
    AttitudeGains,
    AttitudeSetpoint,
    Cascade,
    ControlParams,
    Mixer,
    RateController,
    RateGains,
    RateSetpoint,
    TorqueSetpoint,
    VelocityController,
    VelocityGains,
)
from standoff_mj.frames import body_z_axis, quat_from_yaw, tilt_angle, yaw_from_quat
from standoff_mj.signals import VehicleConstants, VehicleState, VelocitySetpoint

VEH = VehicleConstants(mass=2.0, gravity=9.81, thrust_max=50.0, drag_coefficient=0.025)
LEVEL = (1.0, 0.0, 0.0, 0.0)
B = np.array(
    [
        [1, 1, 1, 1],
        [-0.18, 0.18, 0.18, -0.18],
        [-0.18, 0.18, -0.18, 0.18],
        [-0.016, -0.016, 0.016, 0.016],
    ]
)


def hover_state(v=(0.0, 0.0, 0.0), q=LEVEL):
    return VehicleState(0.0, (0.0, 0.0, 10.0), v, q, (0.0, 0.0, 0.0))


# ----------------------------------------------------------------------------- velocity
def test_velocity_hover_thrust_is_weight():
    c = VelocityController(VelocityGains(), VEH, 0.02)
    sp = c.update(hover_state(), VelocitySetpoint((0.0, 0.0, 0.0)))
    assert sp.thrust == pytest.approx(VEH.mass * VEH.gravity, rel=1e-12)
    assert tilt_angle(sp.quat_wb) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("axis", [0, 1])
def test_velocity_error_tilts_towards_it(axis):
    c = VelocityController(VelocityGains(), VEH, 0.02)
    v = [0.0, 0.0, 0.0]
    v[axis] = 1.0
    sp = c.update(hover_state(), VelocitySetpoint(tuple(v)))
    bz = body_z_axis(sp.quat_wb)
    assert bz[axis] > 0  # thrust axis leans toward the commanded velocity
    assert bz[1 - axis] == pytest.approx(0.0, abs=1e-12)


def test_velocity_tilt_limit_and_vertical_priority():
    g = VelocityGains(tilt_max=math.radians(30))
    c = VelocityController(g, VEH, 0.02)
    sp = c.update(hover_state(), VelocitySetpoint((100.0, 0.0, 0.0)))
    assert tilt_angle(sp.quat_wb) == pytest.approx(math.radians(30), abs=1e-9)
    assert c.saturated
    # Vertical priority: once the body has the setpoint attitude, the vertical component
    # of the thrust still carries the weight (thrust is projected on the current body z).
    sp = c.update(hover_state(q=sp.quat_wb), VelocitySetpoint((100.0, 0.0, 0.0)))
    assert sp.thrust * math.cos(tilt_angle(sp.quat_wb)) == pytest.approx(VEH.mass * VEH.gravity)


def test_velocity_thrust_never_exceeds_max_or_goes_below_min():
    c = VelocityController(VelocityGains(), VEH, 0.02)
    up = c.update(hover_state(), VelocitySetpoint((0.0, 0.0, 100.0)))
    down = c.update(hover_state(), VelocitySetpoint((0.0, 0.0, -100.0)))
    assert up.thrust == pytest.approx(VEH.thrust_max)
    assert down.thrust == pytest.approx(VelocityGains().thrust_min_fraction * VEH.thrust_max)


def test_velocity_integrator_anti_windup():
    c = VelocityController(VelocityGains(), VEH, 0.02)
    for _ in range(500):  # 10 s saturated on a huge horizontal error
        c.update(hover_state(), VelocitySetpoint((100.0, 0.0, 0.0)))
    assert c.integral[0] == 0.0, "the x integrator must not wind up while saturated"
    for _ in range(50):  # small error, unsaturated: integrates
        c.update(hover_state(), VelocitySetpoint((0.5, 0.0, 0.0)))
    assert 0 < c.integral[0] <= VelocityGains().integrator_limit


def test_velocity_feedforward_and_drag_compensation():
    c = VelocityController(VelocityGains(ki_xy=0.0), VEH, 0.02)
    # At the setpoint, with 20 m/s of still-air drag to cancel: tilt = atan(k v^2 / m g).
    sp = c.update(hover_state(v=(20.0, 0.0, 0.0)), VelocitySetpoint((20.0, 0.0, 0.0)))
    expected = math.atan(VEH.drag_coefficient * 400 / (VEH.mass * VEH.gravity))
    assert tilt_angle(sp.quat_wb) == pytest.approx(expected, rel=1e-9)
    c.reset()
    ff = c.update(hover_state(), VelocitySetpoint((0.0, 0.0, 0.0), accel_ff_w=(0.0, 2.0, 0.0)))
    assert body_z_axis(ff.quat_wb)[1] == pytest.approx(2.0 / math.hypot(2.0, 9.81), rel=1e-9)


def test_velocity_yaw_setpoint_is_kept():
    c = VelocityController(VelocityGains(), VEH, 0.02)
    sp = c.update(hover_state(), VelocitySetpoint((3.0, 1.0, 0.0), yaw=1.2))
    # Body x stays in the vertical plane of the heading: the ZYX yaw is exact.
    assert yaw_from_quat(sp.quat_wb) == pytest.approx(1.2, abs=1e-12)
    assert tilt_angle(sp.quat_wb) > 0.3


@pytest.mark.parametrize(
    "field,value",
    [("kp_xy", 0.0), ("kp_z", -1.0), ("ki_xy", -0.1), ("tilt_max", 2.0), ("integrator_limit", 0)],
)
def test_velocity_gains_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=f"VelocityGains.{field}"):
        VelocityGains(**{field: value})


# ----------------------------------------------------------------------------- attitude
def test_attitude_error_direction_and_limits():
    c = AttitudeController(AttitudeGains())
    # Setpoint rolled +0.2 rad about x: positive roll-rate command, nothing on the others.
    q_sp = (math.cos(0.1), math.sin(0.1), 0.0, 0.0)
    r = c.update(LEVEL, AttitudeSetpoint(q_sp, 20.0))
    # The error is 2 vec(q_e) = 2 sin(theta/2) axis (the rotation vector to first order).
    assert r.rate_b[0] == pytest.approx(AttitudeGains().kp_rp * 2 * math.sin(0.1), rel=1e-12)
    assert r.rate_b[1] == 0 and r.rate_b[2] == 0 and r.thrust == 20.0
    # Large yaw error saturates at rate_max_yaw; the shorter way round is taken.
    r = c.update(LEVEL, AttitudeSetpoint(quat_from_yaw(-3.0), 20.0))
    assert r.rate_b[2] == pytest.approx(-AttitudeGains().rate_max_yaw)
    r = c.update(LEVEL, AttitudeSetpoint(quat_from_yaw(3.2), 20.0))  # 3.2 rad = -3.08 the short way
    assert r.rate_b[2] < 0


# ----------------------------------------------------------------------------- rate
def test_rate_controller_pid_directions():
    c = RateController(RateGains(ki_rp=0.0, ki_yaw=0.0, kd_rp=0.0), (0.02, 0.02, 0.04), 0.004)
    t = c.update((0.0, 0.0, 0.0), RateSetpoint((1.0, -1.0, 0.5), 20.0))
    assert t.torque_b[0] == pytest.approx(0.02 * RateGains().kp_rp)
    assert t.torque_b[1] == pytest.approx(-0.02 * RateGains().kp_rp)
    assert t.torque_b[2] == pytest.approx(0.04 * RateGains().kp_yaw * 0.5)
    assert t.thrust == 20.0


def test_rate_integrator_is_bounded():
    g = RateGains()
    c = RateController(g, (0.02, 0.02, 0.04), 0.004)
    for _ in range(10000):
        c.update((0.0, 0.0, 0.0), RateSetpoint((10.0, 0.0, 0.0), 20.0))
    assert c.integral[0] == pytest.approx(g.integrator_limit)


def test_rate_d_term_low_pass_noise_gain():
    # Default d_cutoff_hz = 30 at 250 Hz: a = dt / (dt + 1 / (2 pi fc)), b = 1 - a. White
    # gyro noise n (sigma) gives the derivative (n_k - n_k-1) / dt (variance 2 sigma^2 / dt^2);
    # through a / (1 - b z^-1) its variance is a^2 (1 + a^2 / (1 - b^2)) sigma^2 / dt^2, so the
    # D term's std falls to a sqrt((1 + a^2 / (1 - b^2)) / 2) = 0.343 of the unfiltered one.
    # With the setpoint equal to the measured rate the torque is the D term alone.
    # 40000 samples: the std ratio's standard error is ~1 % (the series is correlated over a
    # few samples); bound 4 %.
    dt, sigma, n = 0.004, 0.02, 40000
    noise = np.random.default_rng(3).normal(0.0, sigma, n)
    stds = []
    for g in (RateGains(), RateGains(d_cutoff_hz=math.inf)):
        c = RateController(g, (0.02, 0.02, 0.04), dt)
        tx = [c.torque((x, 0.0, 0.0), (x, 0.0, 0.0))[0] for x in noise]
        stds.append(np.std(tx[10:]))
    a = dt / (dt + 1.0 / (2.0 * math.pi * 30.0))
    b = 1.0 - a
    expect = a * math.sqrt((1.0 + a * a / (1.0 - b * b)) / 2.0)
    assert stds[0] / stds[1] == pytest.approx(expect, rel=0.04)
    assert stds[1] == pytest.approx(0.02 * 0.3 * math.sqrt(2) * sigma / dt, rel=0.04)


def test_rate_integrators_freeze_while_the_mixer_saturates():
    # Default freeze_on_saturation: the cascade links its mixer to the rate loop, and each
    # integrator holds while the mixer clipped its axes on the last tick.
    casc = Cascade(ControlParams(), VEH, (0.02, 0.02, 0.04), B, 12.5, 0.001)
    rate, mixer = casc.rate, casc.mixer
    assert rate.mixer is mixer
    mixer.saturated_rp, mixer.saturated_yaw = True, False
    for _ in range(100):
        rate.torque((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    assert rate.integral[:2] == (0.0, 0.0) and rate.integral[2] > 0.0
    mixer.saturated_rp, mixer.saturated_yaw = False, True
    iz = rate.integral[2]
    rate.torque((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    assert rate.integral[0] > 0.0 and rate.integral[2] == iz
    off = Cascade(
        ControlParams(rate=RateGains(freeze_on_saturation=False)), VEH, (0.02, 0.02, 0.04), B,
        12.5, 0.001,
    )  # fmt: skip
    assert off.rate.mixer is None


def test_rate_yaw_integrator_bound_below_the_yaw_authority():
    # The yaw integrator winds up to integrator_limit_yaw, and that torque (Jz * limit) is below
    # what the mixer can give at hover thrust: km m g (two rotors at twice hover, two at 0).
    g = RateGains()
    c = RateController(g, (0.02, 0.02, 0.04), 0.004)
    for _ in range(10000):
        c.update((0.0, 0.0, 0.0), RateSetpoint((0.0, 0.0, 10.0), 20.0))
    assert c.integral[2] == pytest.approx(g.integrator_limit_yaw)
    km = abs(B[3, 0])
    assert 0.04 * g.integrator_limit_yaw < km * VEH.mass * VEH.gravity


# ----------------------------------------------------------------------------- mixer
def test_mixer_inverts_allocation_when_unsaturated():
    m = Mixer(B, 12.5)
    f = m.update(TorqueSetpoint((0.1, -0.2, 0.05), 20.0))
    np.testing.assert_allclose(B @ np.array(f), [20.0, 0.1, -0.2, 0.05], atol=1e-12)


def test_mixer_keeps_roll_pitch_and_sacrifices_yaw():
    m = Mixer(B, 12.5)
    f = np.array(m.update(TorqueSetpoint((0.5, 0.0, 5.0), 25.0)))  # absurd yaw demand
    w = B @ f
    assert np.all(f >= 0) and np.all(f <= 12.5)
    assert w[0] == pytest.approx(25.0) and w[1] == pytest.approx(0.5) and w[2] == pytest.approx(0.0)
    assert 0 < w[3] < 5.0  # yaw got what headroom was left


def test_mixer_saturation_keeps_roll_over_thrust():
    m = Mixer(B, 12.5)
    f = np.array(m.update(TorqueSetpoint((2.0, 0.0, 0.0), 48.0)))  # near full thrust + roll
    w = B @ f
    assert np.all(f <= 12.5 + 1e-12) and np.all(f >= 0)
    assert w[1] == pytest.approx(2.0)  # roll kept
    assert w[0] < 48.0  # thrust given up
    f = np.array(m.update(TorqueSetpoint((20.0, 0.0, 0.0), 20.0)))  # roll alone too big
    assert np.all(f >= 0) and np.all(f <= 12.5 + 1e-12)
    assert (B @ f)[1] > 0


def test_mixer_rejects_rank_deficient_allocation():
    bad = B.copy()
    bad[3] = 0.016 / 0.18 * bad[1]  # yaw row parallel to roll: the X2 sign bug
    with pytest.raises(ValueError, match="rank"):
        Mixer(bad, 12.5)


# ----------------------------------------------------------------------------- cascade
def test_cascade_rates_must_divide_physics_step():
    with pytest.raises(ValueError, match="rate_hz = 300"):
        Cascade(ControlParams(rate_hz=300.0), VEH, (0.02, 0.02, 0.04), B, 12.5, 0.001)
    with pytest.raises(ValueError, match="velocity_hz"):
        Cascade(ControlParams(velocity_hz=-5.0), VEH, (0.02, 0.02, 0.04), B, 12.5, 0.001)
    with pytest.raises(ValueError, match="nest"):
        Cascade(
            ControlParams(velocity_hz=40.0, attitude_hz=250.0),
            VEH,
            (0.02, 0.02, 0.04),
            B,
            12.5,
            0.001,
        )


def test_attitude_inlined_error_matches_reference():
    from standoff_mj.control.attitude import attitude_error

    rng = np.random.default_rng(3)
    c = AttitudeController(AttitudeGains(kp_rp=1.0, kp_yaw=1.0, rate_max_rp=1e9, rate_max_yaw=1e9))
    for _ in range(100):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        qs = rng.normal(size=4)
        qs /= np.linalg.norm(qs)
        r = c.update(tuple(q), AttitudeSetpoint(tuple(qs), 1.0))
        np.testing.assert_allclose(r.rate_b, attitude_error(tuple(q), tuple(qs)), atol=1e-12)


def test_fused_inner_path_equals_separate_loops():
    """Cascade.update_inner is update_attitude + update_rate to the last bit."""
    rng = np.random.default_rng(4)
    a = Cascade(ControlParams(), VEH, (0.02, 0.02, 0.04), B, 12.5, 0.001)
    b = Cascade(ControlParams(), VEH, (0.02, 0.02, 0.04), B, 12.5, 0.001)
    for _ in range(200):
        q = rng.normal(size=4)
        q = tuple(q / np.linalg.norm(q))
        w = tuple(rng.normal(0, 0.5, 3))
        sp = VelocitySetpoint(tuple(rng.normal(0, 5, 3)), yaw=float(rng.uniform(-3, 3)))
        st = VehicleState(0.0, (0.0, 0.0, 10.0), (1.0, 0.0, 0.0), q, w)
        a.update_velocity(st, sp)
        b.update_velocity(st, sp)
        a.update_attitude(q)
        assert a.update_rate(w) == b.update_inner(q, w)
