"""6-DOF reproduction of the paper's experiments, flown on the EKF estimate (issues 3 and 4)."""

import dataclasses

import numpy as np
import pytest

from standoff_mj.config import scenario as sc
from standoff_mj.sim.kinematic import simulate_point_mass
from standoff_mj.sim.metrics import metrics_of_log
from standoff_mj.sim.rollout import build_rollout, run

PRESETS = ("paper-2d-static", "paper-2d-moving", "paper-3d")


def point_mass_settling(s):
    """Settling time of the same preset in the kinematic point-mass model (the reference)."""
    p = dataclasses.replace(s.guidance)
    log = simulate_point_mass(p, s.target.build(), s.uav.position, s.duration, 0.01)
    return metrics_of_log(log, p.radius, p.height, p.dimension).settling_time


@pytest.mark.slow
@pytest.mark.parametrize("name", PRESETS)
def test_paper_preset_6dof_on_estimate(short_run, name):
    r = short_run(name, duration=None)
    s, m, log = r.scenario, r.metrics, r.log
    assert s.estimation.source == "ekf", "the default must fly on the estimate"
    assert r.status == "ok" and m.converged
    R = s.guidance.radius
    # Issue 3 bounds over the final 60 s: RMS <= 1 % R, max <= 2.5 % R.
    assert m.standoff_rms <= 0.01 * R
    assert m.standoff_max <= 0.025 * R
    if s.guidance.dimension == 3:
        assert m.height_rms <= 2.0
    # The multirotor starts from hover; it may take at most 1.3x the ideal point mass.
    assert m.settling_time <= 1.3 * point_mass_settling(s)
    lo, hi = 0.0, 12.5  # the model's ctrlrange
    assert np.all(log.rotor_cmd >= lo) and np.all(log.rotor_cmd <= hi)


@pytest.mark.slow
def test_ekf_beats_raw_detections_on_converged_orbit(short_run):
    """Issue 4: estimate RMSE <= half the raw back-projected RMSE; velocity RMSE < 1 m/s."""
    r = short_run("paper-2d-moving", duration=None)
    log = r.log
    t0 = 200.0  # converged orbit (settling ~80 s) and filter well past its transient
    sel = log.t >= t0
    e_est = np.linalg.norm((log.target_est_pos - log.target_pos)[sel][:, :2], axis=1)
    e_vel = np.linalg.norm((log.target_est_vel - log.target_vel)[sel][:, :2], axis=1)
    det = log.detections
    dsel = (det[:, 0] >= t0) & (det[:, 5] == 0) & np.isfinite(log.det_ground[:, 0])
    t_cap = det[dsel, 0]
    truth = np.stack([np.interp(t_cap, log.t, log.target_pos[:, i]) for i in range(2)], axis=1)
    e_raw = np.linalg.norm(log.det_ground[dsel, :2] - truth, axis=1)
    rmse_est, rmse_raw = np.sqrt(np.mean(e_est**2)), np.sqrt(np.mean(e_raw**2))
    assert rmse_est <= 0.5 * rmse_raw, (rmse_est, rmse_raw)
    assert np.sqrt(np.mean(e_vel**2)) < 1.0


@pytest.mark.slow
def test_clockwise_orbit_6dof(short_run):
    r = short_run("paper-2d-moving", "guidance.direction=-1", duration=None)
    assert r.status == "ok"
    assert r.metrics.standoff_rms <= 0.01 * 300 and r.metrics.standoff_max <= 0.025 * 300
    assert r.metrics.orbit_rate < 0  # clockwise, seen from above


@pytest.mark.slow
def test_start_inside_the_circle_6dof(short_run):
    # 20 m from the stationary target of paper-2d-static, hovering right next to it.
    r = short_run("paper-2d-static", "uav.position=[20.0, 0.0, 100.0]", duration=150.0)
    assert r.status == "ok"
    assert r.metrics.standoff_rms <= 0.01 * 200 and r.metrics.standoff_max <= 0.025 * 200


@pytest.mark.slow
def test_s_turn_target_8ms(short_run):
    r = short_run("s-turn-8ms", duration=None)
    assert r.metrics.standoff_rms < 0.05 * r.scenario.guidance.radius


@pytest.mark.slow
def test_prediction_through_a_5s_detection_gap(scenario):
    s = scenario("paper-2d-moving", "duration=230.0")
    gap = (200.0, 205.0)

    class Blinded:
        """A user sensor: our camera, blind during the gap (the Sensor contract)."""

        def __init__(self, camera):
            self.camera, self.rate_hz = camera, camera.rate_hz
            self.log_columns = camera.log_columns

        def reset(self):
            self.camera.reset()

        def log_row(self, t):
            return self.camera.log_row(t)

        def capture(self, t, vehicle, aim_w, target_w):
            det = self.camera.capture(t, vehicle, aim_w, target_w)
            return None if gap[0] <= t < gap[1] else det

    sensor = Blinded(build_rollout(s).sensor)
    r = build_rollout(s, sensor=sensor).run()
    log = r.log
    R = s.guidance.radius
    during = (log.t >= gap[0]) & (log.t <= gap[1])
    d = np.hypot(*(log.uav_pos - log.target_pos)[:, :2].T)
    assert np.all(np.abs(d[during] - R) <= 0.10 * R)
    status = log.track_status
    assert np.any(status[during] == 2), "coasting during the gap"
    # The position error at the end of the gap is what the velocity error explains:
    # |e_p(end)| <= |e_p(start)| + 5 s |e_v(start)| + 3 sigma of 5 s of white acceleration.
    i0, i1 = np.flatnonzero(during)[[0, -1]]
    ep = np.linalg.norm((log.target_est_pos - log.target_pos)[:, :2], axis=1)
    ev = np.linalg.norm((log.target_est_vel - log.target_vel)[:, :2], axis=1)
    q = s.ekf.accel_intensity
    sigma_q = np.sqrt(q * 5.0**3 / 3.0)  # position std of 5 s of CWNA per axis [m]
    assert ep[i1] <= ep[i0] + 5.0 * ev[i0] + 3 * np.sqrt(2) * sigma_q
    after = log.t >= gap[1] + 2.0
    assert np.all(status[after] == 1), "track recovers when detections return"


def test_same_seed_same_log_bit_for_bit(scenario):
    s = scenario("paper-2d-moving", "duration=15.0", "seed=7")
    a, b = run(s).log, run(s).log  # two runs of their own: that they agree is the test
    assert a.arrays.keys() == b.arrays.keys()
    for k in a.arrays:
        assert np.array_equal(a.arrays[k], b.arrays[k], equal_nan=True), k
    c = run(dataclasses.replace(s, seed=8)).log
    assert not np.array_equal(a.detections, c.detections)


@pytest.mark.parametrize(
    "override,key",
    [
        ("camera.rate_hz=30.0", "camera.rate_hz"),  # 33.3 ms is not a whole number of 1 ms steps
        ("camera.rate_hz=-25.0", "rate_hz"),
        ("output.log_hz=300.0", "output.log_hz"),
        ("control.velocity_hz=0.0", "control.velocity_hz"),
    ],
)
def test_rates_that_do_not_fit_the_physics_step_are_named(override, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        build_rollout(sc.apply_overrides(sc.load("paper-2d-moving"), [override]))


def test_attitude_slower_than_rate_loop_still_flies(scenario):
    """Separate attitude and rate tasks (velocity 25, attitude 125, rate 250 Hz) converge too."""
    s = scenario(
        "paper-2d-static", "control.attitude_hz=125.0", "control.velocity_hz=25.0", "duration=120.0"
    )
    r = build_rollout(s)
    assert r.periods["velocity"] == 40 and r.periods["inner"] == 4
    assert r.controller.attitude_steps == 8  # inside the inner loop, every 2nd call
    res = r.run()
    assert res.status == "ok" and res.metrics.standoff_rms <= 0.01 * 200


def test_user_guidance_law_replaces_ours(scenario):
    """The extension point the README shows: any object with reset() and
    update(uav_pos_w, target_pos_w, target_vel_w) -> VelocitySetpoint flies the vehicle."""
    from standoff_mj.signals import VelocitySetpoint

    class HoverAbove:
        def reset(self):
            pass

        def update(self, uav_pos_w, target_pos_w, target_vel_w):
            e = [
                t + o - u for t, o, u in zip(target_pos_w, (0.0, 0.0, 50.0), uav_pos_w, strict=True)
            ]
            return VelocitySetpoint(tuple(max(-5.0, min(5.0, 0.5 * c)) for c in e))

    # Truth-fed: at 50 m the 12 deg camera sees +/-5 m, too narrow to track while hovering.
    s = scenario(
        "paper-2d-static", "uav.position=[30.0, 0.0, 60.0]", 'estimation.source="truth"',
        "duration=40.0",
    )  # fmt: skip
    ro = build_rollout(s, guidance=HoverAbove())
    log = ro.run().log
    # First-order approach, gain 0.5 1/s from 31.6 m (5 m/s cap for the first ~6 s): under
    # 1 cm is left after 40 s (exp(-0.5 * 34) * 30 m).
    assert np.linalg.norm(log.uav_pos[-1] - (log.target_pos[-1] + (0.0, 0.0, 50.0))) < 0.01


def test_a_rollout_runs_once(scenario):
    ro = build_rollout(scenario("paper-2d-static", "duration=1.0"))
    ro.run()
    with pytest.raises(RuntimeError, match="runs once"):
        ro.run()
