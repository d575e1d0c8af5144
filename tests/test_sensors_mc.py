"""Issue #12: the magnetometer and barometer against their spec, the own-state estimator
on a manoeuvring record, and Monte Carlo consistency of both filters (the ensemble-average
NEES from the logged full covariances inside its 95 % chi-square band), which fails with
a wrong Q or R. The full 30-seed x 400 s version is ``make validate``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from standoff_mj.app import consistency as mc
from standoff_mj.sensing.barometer import Barometer
from standoff_mj.sensing.magnetometer import Magnetometer
from standoff_mj.sensing.noise import GM_STD_PER_B, allan_deviation
from standoff_mj.sensing.profiles import REALISTIC


def test_scene_magnetic_field_is_the_documented_one(model):
    # 21 uT north (+y), 43 uT down: a lost option/magnetic (MuJoCo's default is 0.5 T
    # along -y) made the navigator's attitude 10^4 x overconfident.
    assert tuple(model.opt.magnetic) == pytest.approx((0.0, 2.1e-5, -4.3e-5), abs=1e-12)


def _static(sim):
    sim.reset((0.0, 0.0, 50.0), 0.7)  # hover pose, yaw 0.7 rad
    import mujoco

    mujoco.mj_forward(sim.model, sim.data)  # sensors of the static state


def test_magnetometer_against_its_spec(sim):
    _static(sim)
    spec = REALISTIC.mag
    m = Magnetometer(sim.model, sim.data, spec, 25.0, np.random.default_rng(4))
    # The truth it adds errors to: the world field seen in body FLU (yaw 0.7 rad about z).
    c, s = math.cos(0.7), math.sin(0.7)
    f = np.array(sim.model.opt.magnetic)
    truth = np.array([c * f[0] + s * f[1], -s * f[0] + c * f[1], f[2]])
    x = np.array([m.read() for _ in range(20_000)]) - truth  # 800 s at 25 Hz
    # White noise: 0.3 uT RMS at 25 Hz (the spec); sample-to-sample differences see it
    # (the bias moves 1e-5 of that per sample). 20 000 samples: 0.5 % std; 3 % bound.
    assert np.diff(x, axis=0).std(0) / math.sqrt(2) == pytest.approx([0.3e-6] * 3, rel=0.03)
    # The bias (hard-iron residual + Gauss-Markov) is the record's mean.
    assert x.mean(0) == pytest.approx(m.error.bias, abs=4 * 0.3e-6 / math.sqrt(20_000) + 2e-8)
    # Noise density from the Allan deviation at tau = 1 s (white: 99.9 % of it there).
    ad = allan_deviation(x[:, 0], 1.0 / 25.0, np.array([1.0]))
    assert ad[0] == pytest.approx(spec.noise_density, rel=0.05)  # ~800 clusters: 2.5 %
    # Hard-iron residual across seeds: 1-sigma 0.3 uT per axis (300 axis draws: 4 %
    # std; 15 % bound).
    b = [Magnetometer(sim.model, sim.data, spec, 25.0, np.random.default_rng(i)).error.bias
         for i in range(100)]  # fmt: skip
    assert np.std(b) == pytest.approx(spec.bias_std(0.0), rel=0.15)


def test_barometer_against_its_spec(sim):
    _static(sim)
    spec = REALISTIC.baro
    b = Barometer(sim.model, sim.data, spec, 25.0, np.random.default_rng(5))
    x = np.array([b.read() for _ in range(10_000)]) - 50.0
    # White 0.1 m RMS at 25 Hz (sample differences; 1 % std of the estimate, 4 % bound).
    assert np.diff(x).std() / math.sqrt(2) == pytest.approx(0.1, rel=0.04)
    # Bias instability: 30 h record of the same error process; its Allan deviation at
    # 1.89 T is the floor 0.664 B (white part 2e-4 m there, negligible). ~190 clusters:
    # 7 % std; 25 % is 3.5 sigma.
    rec = b.error.record(30 * 3600 * 25)[:, 0]
    tau = np.array([1.0, 1.89 * spec.bias_correlation_time_s])
    ad = allan_deviation(rec, 1.0 / 25.0, tau)
    # At tau = 1 s the drift is a third of the Allan variance (0.3 m over T = 300 s):
    # compare with the analytic white + Gauss-Markov curve (IEEE 952); 1e5 clusters, 2 %.
    assert ad[0] == pytest.approx(math.sqrt(_avar_model(spec, tau[:1])[0]), rel=0.02)
    b_hat = math.sqrt(ad[1] ** 2 - spec.noise_density**2 / tau[1]) / 0.6171 / GM_STD_PER_B
    assert b_hat == pytest.approx(spec.bias_instability, rel=0.25)
    # Offset against the true height across seeds: sqrt(0.5^2 + 0.3^2) = 0.58 m (turn-on
    # offset and the stationary drift); 200 draws: 5 % std, 20 % bound.
    off = [Barometer(sim.model, sim.data, spec, 25.0, np.random.default_rng(i)).error.bias[0]
           for i in range(200)]  # fmt: skip
    assert np.std(off) == pytest.approx(spec.bias_std(0.0), rel=0.2)


def _avar_model(spec, tau: np.ndarray) -> np.ndarray:
    """Analytic Allan variance of white + Gauss-Markov + random walk (IEEE 952)."""
    T, s = spec.bias_correlation_time_s, spec.gm_std
    x = tau / T
    gm = 2.0 * s * s / x * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))
    return spec.noise_density**2 / tau + gm + spec.bias_random_walk**2 * tau / 3.0


def _mc(preset, seeds, duration, *extra):
    return [mc.run_seed((preset, s, duration, extra)) for s in range(seeds)]


@pytest.fixture(scope="module")
def moving():
    """4 seeds x 60 s of paper-2d-moving-real: the approach at 15 m/s, the turn-in."""
    return _mc("paper-2d-moving-real", 4, 60.0)


@pytest.mark.slow
def test_navigator_on_a_manoeuvring_record_within_its_covariance(moving):
    import standoff_mj
    from standoff_mj.estimation.nav import attitude_error

    # 90 s: at the preset's 15 m/s the turn onto the orbit is past 60 s.
    r = standoff_mj.run(standoff_mj.load_scenario("paper-2d-moving-real", ["duration=90"]))
    L = r.log
    # The record manoeuvres: horizontal accelerations of several m/s^2 and a turn of more
    # than 90 deg of course.
    acc = np.gradient(L.uav_vel[:, :2], L.t, axis=0)
    course = np.unwrap(np.arctan2(L.uav_vel[:, 1], L.uav_vel[:, 0]))
    assert np.hypot(acc[:, 0], acc[:, 1]).max() > 2.0 and np.ptp(course[L.t > 5]) > math.pi / 2
    sig = np.sqrt(np.diagonal(L.nav_cov, axis1=1, axis2=2))
    e = np.concatenate([L.uav_pos - L.nav_pos, L.uav_vel - L.nav_vel,
                        attitude_error(L.uav_quat, L.nav_quat)], axis=1)  # fmt: skip
    # Each error within 3 sigma of its own covariance 99.7 % of the time if Gaussian; the
    # bias-driven errors are one draw per seed, so allow 3 % of samples outside.
    assert np.mean(np.abs(e) <= 3.0 * sig, axis=0).min() >= 0.97
    # And on the ensemble: the 9-dof NEES averaged over the 4 seeds in its 95 % band.
    s = mc.summarise(moving)
    assert s["nav"]["fraction_in_band"] >= 0.9


@pytest.mark.slow
def test_monte_carlo_target_and_navigator_consistent(moving):
    s = mc.summarise(moving)
    # Issue #12 criterion on the small ensemble: the average NEES inside its 95 % band
    # (chi2(4 n) / n for the 4-dof target, chi2(9 n) / n for the navigator) >= 90 % of the
    # time from t = 0.
    assert s["target"]["fraction_in_band"] >= 0.9, s["target"]
    assert s["nav"]["fraction_in_band"] >= 0.9, s["nav"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("extra", "which", "side"),
    [
        # R wrong: the target EKF believes the camera pose 10x (variance) better than the
        # navigator says -> overconfident. (R and the navigator's case in make validate;
        # make test keeps Q: the test can fail either way it is wrong.)
        pytest.param(
            ("ekf.pose_cov_scale=0.1",), "target", "fraction_high", marks=pytest.mark.validate
        ),
        # Q wrong: the target EKF's process noise 100x too large -> too cautious (low).
        (("ekf.accel_intensity=1.0",), "target", "fraction_low"),
        # Q and R wrong in the navigator: it believes its sensors 5x better -> overconfident.
        pytest.param(
            ("navigation.noise_scale=0.2",), "nav", "fraction_high", marks=pytest.mark.validate
        ),
    ],
    ids=["target-R", "target-Q", "nav-QR"],
)
def test_monte_carlo_fails_with_a_wrong_q_or_r(extra, which, side):
    s = mc.summarise(_mc("paper-2d-moving-real", 4, 60.0, *extra))
    assert s[which]["fraction_in_band"] < 0.9 and s[which][side] > 0.1, s[which]
