"""Issue #25: sensor errors the navigator does not model (``sensors.profile = "unmatched"``):
each against its own formula, the same bits per seed, the ``realistic`` path untouched, and
a short closed loop on them."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

import standoff_mj
from standoff_mj.config import scenario as sc
from standoff_mj.sensing.barometer import Barometer, static_pressure_height_error
from standoff_mj.sensing.imu import Imu
from standoff_mj.sensing.magnetometer import Magnetometer, ThrustCurrent, current_from_thrust
from standoff_mj.sensing.noise import ErrorSpec
from standoff_mj.sensing.profiles import (
    REALISTIC,
    UNMATCHED,
    AccelSpec,
    BaroSpec,
    GyroSpec,
    MagSpec,
)

_BASE = [f.name for f in dataclasses.fields(ErrorSpec)]


def _plain(spec) -> ErrorSpec:
    """The same figures as a plain :class:`ErrorSpec`: the code path before issue #25."""
    return ErrorSpec(**{n: getattr(spec, n) for n in _BASE})


def _set_motion(sim, rate_b=(0.0, 0.0, 0.0), velocity_w=(0.0, 0.0, 0.0), wind_w=(0.0,) * 3):
    """Hold the vehicle level at 100 m with a body rate [rad/s] and a velocity [m/s]; the
    sensors are evaluated by mj_forward (no step: the state is exactly the one set)."""
    sim.reset((0.0, 0.0, 100.0), 0.0, velocity_w)
    sim.attitude_views()[1][:] = rate_b  # a live view of the free joint's body-frame rates
    sim.model.opt.wind[:] = wind_w
    mujoco.mj_forward(sim.model, sim.data)


@pytest.fixture
def still_air(sim):
    yield sim
    sim.model.opt.wind[:] = 0.0  # the model is shared by the session's tests


def test_imu_scale_factor_and_misalignment_follow_their_formula(still_air):
    sim = still_air
    w = (0.5, -0.3, 0.2)
    _set_motion(sim, rate_b=w)
    # Scale factor alone: each axis reads (1 + s_i) times the true rate, s_i one draw.
    g = GyroSpec(scale_factor_ppm=3000.0)
    s = []
    for seed in range(400):
        imu = Imu(sim.model, sim.data, g, AccelSpec(), 250.0, np.random.default_rng(seed))
        wm, _ = imu.read()
        si = np.array(wm) / np.array(w) - 1.0
        # The draw and the reading agree to rounding (1e-12 of a 0.3 % term).
        assert si == pytest.approx(np.diag(imu.gyro_axes) - 1.0, abs=1e-12)
        s.append(si)
    # std of 1200 draws: 2 % relative std of the estimate; 8 % is 4 sigma.
    assert np.std(s) == pytest.approx(3000e-6, rel=0.08)
    # Misalignment alone: a rate about x alone shows on y and z as M[1,0] w_x, M[2,0] w_x.
    _set_motion(sim, rate_b=(0.5, 0.0, 0.0))
    a = AccelSpec(misalignment_rad=0.0035)
    m = []
    for seed in range(300):
        imu = Imu(sim.model, sim.data, GyroSpec(), a, 250.0, np.random.default_rng(seed))
        _, f = imu.read()
        fb = sim.data.sensordata[sim.model.sensor("imu_accel").adr[0] :][:3]
        # The reading is C f_true exactly (the accelerometer sees gravity, +g on z).
        assert f == pytest.approx(imu.accel_axes @ fb, abs=1e-12)
        assert np.diag(imu.accel_axes) == pytest.approx(1.0, abs=0.0)  # no scale factor
        m.append(imu.accel_axes[[0, 0, 1, 1, 2, 2], [1, 2, 0, 2, 0, 1]])
    # 1800 draws: 1.7 % relative std of the std; 8 % is > 4 sigma.
    assert np.std(m) == pytest.approx(0.0035, rel=0.08)


def test_imu_warm_up_drift_follows_its_exponential(still_air):
    sim = still_air
    _set_motion(sim)  # at rest: the gyro reads the drift alone
    tau, dt = 0.2, 1.0 / 250.0
    imu = Imu(sim.model, sim.data, GyroSpec(thermal_drift=1e-3, thermal_time_constant_s=tau),
              AccelSpec(), 250.0, np.random.default_rng(3))  # fmt: skip
    d = imu.gyro_drift
    assert np.all(d != 0.0)
    reads = np.array([imu.read()[0] for _ in range(501)])
    for k in (0, 50, 500):  # t = 0, tau, 10 tau
        # The drift is built by repeated products of exp(-dt / tau): 1e-15 relative per
        # step, 500 steps -> well under 1e-12 of d.
        assert reads[k] == pytest.approx(d * (1.0 - math.exp(-k * dt / tau)), abs=1e-12 * 1e-3)


def test_mag_iron_and_current_interference_follow_their_formula(sim):
    sim.reset((0.0, 0.0, 100.0), 0.7)
    m_true = np.array(sim.data.sensordata[sim.model.sensor("imu_mag").adr[0] :][:3])
    current = [0.0]
    spec = MagSpec(hard_iron_t=1e-6, soft_iron=0.01, interference_t_per_a=3e-8)
    mag = Magnetometer(sim.model, sim.data, spec, 25.0, np.random.default_rng(4),
                       current_source=lambda: current[0])  # fmt: skip
    S, h, u = mag.soft_iron, mag.hard_iron_t, mag.interference_b
    assert np.allclose(S, S.T, atol=0.0) and np.linalg.norm(u) == pytest.approx(1.0, abs=1e-15)
    m0 = np.array(mag.read())
    # At zero current: (I + S) m + h (1e-18 T = rounding of a 5e-5 T field).
    assert m0 == pytest.approx((np.eye(3) + S) @ m_true + h, abs=1e-18)
    for amps in (10.0, 33.2):
        current[0] = amps
        # The shift is k I along u (the white noise is off: the same error every read).
        assert np.array(mag.read()) - m0 == pytest.approx(3e-8 * amps * u, abs=1e-18)
    # Without a current source it says what it needs instead of guessing.
    bare = Magnetometer(sim.model, sim.data, spec, 25.0, np.random.default_rng(4))
    with pytest.raises(ValueError, match="current_source"):
        bare.read()


def test_thrust_current_is_the_hover_current_at_hover_thrust(sim):
    sim.reset((0.0, 0.0, 100.0))
    th = sim.mass * sim.gravity / 4.0
    sim.set_rotor_thrusts((th,) * 4)
    # docs/rotors-and-air.md: 8.3 A per motor at hover.
    assert ThrustCurrent(sim, 8.3)() == pytest.approx(4 * 8.3, rel=1e-12)
    # Momentum theory: current ~ power ~ T^1.5.
    assert current_from_thrust([2 * th, 0.0, -1.0, th], th, 8.3) == pytest.approx(
        8.3 * (2**1.5 + 1.0), rel=1e-12
    )


def test_baro_error_is_proportional_to_dynamic_pressure(still_air):
    sim = still_air
    spec = BaroSpec(static_pressure_coefficient=0.075)
    g = float(-sim.model.opt.gravity[2])
    errs = []
    # Airspeed = velocity - wind: 12 - (-8) = 20 m/s and 7 - (-3) = 10 m/s along x.
    for v, w in ((12.0, -8.0), (7.0, -3.0)):
        _set_motion(sim, velocity_w=(v, 0.0, 0.0), wind_w=(w, 0.0, 0.0))
        baro = Barometer(sim.model, sim.data, spec, 25.0, np.random.default_rng(0))
        z = float(sim.data.sensordata[sim.model.sensor("imu_pos").adr[0] + 2])
        assert baro.airspeed() == pytest.approx(v - w, rel=1e-12)
        errs.append(baro.read() - z)
    # -C V^2 / (2 g): -1.529 m at 20 m/s (the profile's figure), 4x less at 10 m/s.
    assert errs[0] == pytest.approx(-0.075 * 400.0 / (2.0 * g), rel=1e-9)
    assert errs[0] == pytest.approx(-1.53, abs=0.005)
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=1e-9)
    assert static_pressure_height_error(0.075, 20.0, g) == pytest.approx(errs[0], rel=1e-12)


def _record(sim, gyro, accel, mag, baro, seed, n=300, current=20.0):
    rng = np.random.default_rng(seed)
    ri, rm, rb = rng.spawn(3)
    imu = Imu(sim.model, sim.data, gyro, accel, 250.0, ri)
    m = Magnetometer(sim.model, sim.data, mag, 25.0, rm, current_source=lambda: current)
    b = Barometer(sim.model, sim.data, baro, 25.0, rb)
    return [(*imu.read(), m.read(), b.read()) for _ in range(n)], imu


def test_same_seed_same_bits_and_the_realistic_path_is_untouched(still_air):
    sim = still_air
    _set_motion(sim, rate_b=(0.1, 0.2, 0.3), velocity_w=(15.0, 5.0, 0.0), wind_w=(2.0, 1.0, 0.0))
    U = UNMATCHED
    a, _ = _record(sim, U.gyro, U.accel, U.mag, U.baro, seed=7)
    b, _ = _record(sim, U.gyro, U.accel, U.mag, U.baro, seed=7)
    c, _ = _record(sim, U.gyro, U.accel, U.mag, U.baro, seed=8)
    assert a == b and a != c
    # With the new fields at 0 (realistic), the outputs are those of plain ErrorSpecs, the
    # code path before issue #25, bit for bit.
    R = REALISTIC
    new, imu_r = _record(sim, R.gyro, R.accel, R.mag, R.baro, seed=7)
    old, _ = _record(sim, *(_plain(x) for x in (R.gyro, R.accel, R.mag, R.baro)), seed=7)
    assert new == old
    # The new draws come from streams of their own: the unmatched IMU's noise is the
    # realistic one's, sample for sample.
    _, imu_u = _record(sim, U.gyro, U.accel, U.mag, U.baro, seed=7, n=0)
    _, imu_r = _record(sim, R.gyro, R.accel, R.mag, R.baro, seed=7, n=0)
    assert np.array_equal(imu_u.gyro_error.record(64), imu_r.gyro_error.record(64))
    assert np.array_equal(imu_u.accel_error.turn_on, imu_r.accel_error.turn_on)


def test_profiles_select_and_key_paths_name_the_key():
    s = sc.apply_overrides(sc.load("paper-2d-moving-real"), ['sensors.profile="unmatched"'])
    assert s.sensors == UNMATCHED
    assert sc.parse_toml(sc.to_toml(s)) == s
    assert sc.load("paper-2d-moving-real").sensors == REALISTIC
    assert not (REALISTIC.gyro.unmodelled or REALISTIC.accel.unmodelled or REALISTIC.mag.unmodelled)
    # The u-blox 2.0 m CEP: CEP = 1.1774 sigma of a circular Gaussian of sigma per axis.
    g = UNMATCHED.gnss
    assert 1.1774 * math.hypot(g.horizontal_noise_m, g.horizontal_bias_m) == pytest.approx(
        2.0, abs=0.05
    )
    bad = [("sensors.baro.static_pressure_coefficient=1.5", "static_pressure_coefficient"),
           ("sensors.mag.soft_iron=-0.01", "soft_iron"),
           ("sensors.gyro.scale_factor_ppm=-1.0", "scale_factor_ppm"),
           ("sensors.accel.thermal_time_constant_s=0.0", "thermal_time_constant_s")]  # fmt: skip
    for item, name in bad:
        with pytest.raises(sc.ScenarioError, match=rf"sensors\.\w+\.?{name}|{name}"):
            sc.apply_overrides(s, [item])


def test_unmatched_closed_loop_stays_within_the_gnss_error_budget():
    s = sc.apply_overrides(
        sc.load("paper-2d-moving-real"), ['sensors.profile="unmatched"', "duration=25.0"]
    )
    r = standoff_mj.run(s)
    assert r.status in ("ok", "not_converged")  # flew the whole 25 s (the orbit is later)
    L = r.log
    e = L.uav_pos - L.nav_pos
    assert np.all(np.isfinite(e)) and L.t[-1] >= 24.9
    # Error budget: the navigator cannot see the GNSS error (1.6 m bias, 0.5 m white per
    # axis: sigma 1.68 m); the unmodelled IMU and magnetometer errors add centimetres
    # (attitude errors of tenths of a degree, fixed by GNSS velocity at 5 Hz). A circular
    # Gaussian of sigma per axis exceeds 4.29 sigma with probability 1e-4: 7.2 m.
    g = UNMATCHED.gnss
    sigma_h = math.hypot(g.horizontal_noise_m, g.horizontal_bias_m)
    assert np.max(np.hypot(e[:, 0], e[:, 1])) < 4.29 * sigma_h
    # Vertical: the barometer carries the height (0.1 m white at 25 Hz against GNSS's
    # 0.8 m at 5 Hz): its offset and drift (sigma 0.58 m, 4.29 sigma = 2.5 m) plus the
    # static-pressure error at up to 22 m/s, 0.075 x 22^2 / (2 g) = 1.85 m.
    b = UNMATCHED.baro
    sigma_b = math.hypot(b.turn_on_bias, b.gm_std)
    assert np.max(np.abs(e[:, 2])) < 4.29 * sigma_b + 0.075 * 22.0**2 / (2 * 9.81)


def test_the_power_train_feeds_its_motor_currents_to_the_magnetometer():
    from standoff_mj.sim.build import build_rollout
    from standoff_mj.world.rotors import RotorSpeedModel

    s = sc.apply_overrides(
        sc.load("paper-2d-moving-real"),
        ['sensors.profile="unmatched"', 'rotors.model="force_lag"', 'rotors.thrust_map="inflow"'],
    )
    # Without a power train: the thrust-command estimate (ThrustCurrent).
    ro = build_rollout(s)
    assert isinstance(ro.chains[0].navigator.mag.current_source, ThrustCurrent)
    s = sc.apply_overrides(s, ['rotors.model="speed"', 'rotors.thrust_map="esc"'])
    ro = build_rollout(s)
    rm = [b for b in ro.world if isinstance(b, RotorSpeedModel)][0]
    ro.start()
    ro.advance(100)  # 0.1 s of hover: the power train has drawn its currents
    src = ro.chains[0].navigator.mag.current_source
    # The power train's own currents (the log's motor_current summed), not the estimate.
    assert not isinstance(src, ThrustCurrent) and src() == rm.motor_current > 0.0
