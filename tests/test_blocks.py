"""Each documented replacement, passed to the composition root, flies (or fails as expected)
at its own rate; the loop reads nothing of a block beyond its contract."""

import dataclasses
import math

import numpy as np
import pytest

from standoff_mj import build_rollout, interfaces
from standoff_mj.control.cascade import Cascade, ControlParams
from standoff_mj.guidance.law import GuidanceLaw
from standoff_mj.sensing.camera import Camera, CameraIntrinsics
from standoff_mj.signals import TargetEstimate, TargetState, TrackStatus
from standoff_mj.world.physics import Simulation


@pytest.fixture(scope="module")
def static(scenario):
    """paper-2d-static for 120 s: it settles in ~49 s (point mass 47.6 s); 120 s leaves the
    60 s window after it."""
    return scenario("paper-2d-static", "duration=120.0")


def _converged(res):
    # The tests' bound for every preset: RMS standoff error <= 1 % of R over the final window
    # (R: the run's scenario's, paper-2d-static's here).
    assert res.status == "ok", res.reason
    assert res.metrics.standoff_rms <= 0.01 * res.scenario.guidance.radius


def test_our_blocks_meet_their_contracts(static):
    ro = build_rollout(static)
    assert isinstance(ro.target, interfaces.TargetMotion)
    assert isinstance(ro.sensor, interfaces.Sensor)
    assert isinstance(ro.estimator, interfaces.Estimator)
    assert isinstance(ro.guidance, interfaces.Guidance)
    assert isinstance(ro.controller, interfaces.FlightController)
    with pytest.raises(AttributeError):
        ro.guidance = GuidanceLaw(static.guidance)  # wiring is done: pass it to build_rollout


class Counting:
    """Wraps a block and counts calls of one method (to check the rate it really ran at)."""

    def __init__(self, inner, method):
        self._inner, self._method, self.calls = inner, method, 0

    def __getattr__(self, name):
        attr = getattr(self._inner, name)
        if name == self._method:

            def counted(*a, **k):
                self.calls += 1
                return attr(*a, **k)

            return counted
        return attr


def test_user_guidance_at_its_own_rate(static):
    class SlowGuidance:
        rate_hz = 10.0  # slower than the 50 Hz velocity loop: a task of its own

        def __init__(self):
            self.law, self.calls = GuidanceLaw(static.guidance), 0

        def reset(self):
            self.law.reset()

        def update(self, uav_pos_w, target_pos_w, target_vel_w):
            self.calls += 1
            return self.law.update(uav_pos_w, target_pos_w, target_vel_w)

    g = SlowGuidance()
    ro = build_rollout(static, guidance=g)
    assert ro.periods["guidance"] == 100 and ro.periods["velocity"] == 20
    _converged(ro.run())
    assert g.calls == 10 * 120  # t = 0, 0.1, ..., 119.9 s


def test_user_estimator_with_its_own_rate_needs_no_sensor(static):
    class NoisyTruth:
        """Truth with 0.5 m of white position noise, read at 10 Hz (no camera needed)."""

        rate_hz = 10.0

        def __init__(self, target, rng):
            self.target, self.rng, self.calls = target, rng, 0

        def reset(self):
            self._e = None

        def predict(self, t):
            self.calls += 1
            ts = self.target.state(t)
            p = tuple(np.add(ts.position_w, self.rng.normal(0, 0.5, 3) * (1, 1, 0)))
            self._e = TargetEstimate(t, p, ts.velocity_w, np.eye(4), (0.5,) * 6,
                                     TrackStatus.TRACKING, math.nan)  # fmt: skip

        def update(self, detection):
            return False

        def estimate(self):
            return self._e

    target = static.target.build()
    est = NoisyTruth(target, np.random.default_rng(1))
    ro = build_rollout(static, estimator=est, target=target)
    assert ro.sensor is None and ro.periods["estimator"] == 100
    res = ro.run()
    _converged(res)
    assert est.calls == 10 * 120 + 1  # + the start-time predict
    assert set(np.unique(res.log.track_status)) == {TrackStatus.TRACKING.code}
    assert np.isnan(res.log.gimbal).all()  # no sensor: its log column stays NaN


def test_user_controller_loop_rates_come_from_the_controller_used(static):
    sim = Simulation()
    params = dataclasses.replace(ControlParams(), velocity_hz=25.0, attitude_hz=125.0,
                                 rate_hz=500.0)  # fmt: skip
    ctrl = Counting(Cascade.for_simulation(params, sim), "update_inner")
    ro = build_rollout(static, controller=ctrl, sim=sim)
    assert ro.periods["velocity"] == 40 and ro.periods["inner"] == 2
    _converged(ro.run())
    assert ctrl.calls == 500 * 120


def test_a_controller_without_thrust_crashes_as_expected(static):
    class Off:
        velocity_rate_hz, inner_rate_hz = 50.0, 250.0

        def reset(self, yaw):
            pass

        def update_velocity(self, state, setpoint):
            pass

        def update_inner(self, quat_wb, rate_b):
            return (0.0, 0.0, 0.0, 0.0)

    res = build_rollout(static, controller=Off()).run()
    # A fall from 100 m with the body's quadratic drag (k = 0.025 N/(m/s)^2, terminal speed
    # v_t = sqrt(m g / k) = 28 m/s) takes t = v_t / g acosh(exp(g h / v_t^2)) = 5.48 s; +0.03 s
    # of motor lag, and the crash is seen at the next 25 Hz log sample (+0.04 s).
    assert res.status == "crashed" and res.exit_code == 3
    assert 5.45 < res.log.t[-1] < 5.6
    assert np.isnan(res.log.rotor_cmd).all()  # Off is no LogSource: column left NaN


def test_user_sensor_at_its_own_rate(static):
    sim = Simulation()
    cam_params = dataclasses.replace(static.camera, rate_hz=10.0)
    mount = tuple(float(v) for v in sim.model.cam_pos[sim.camera_id])
    cam = Camera(CameraIntrinsics.from_model(sim.model), cam_params, mount, sim.target_radius,
                 np.random.default_rng(3))  # fmt: skip
    ro = build_rollout(static, sensor=cam, sim=sim)
    assert ro.periods["sensor"] == 100 and ro.periods["target"] == 100
    res = ro.run()
    _converged(res)
    det_t = res.log.detections[:, 0]
    frames = det_t / 0.1  # every capture on the 10 Hz grid
    assert np.allclose(frames, np.round(frames), atol=1e-6)
    # 5 % misses (camera.miss_probability): 1201 frames, the count within 5 sigma of 95 %.
    n, p = 10 * 120 + 1, 1 - static.camera.miss_probability
    assert abs(len(det_t) - n * p) <= 5 * math.sqrt(n * p * (1 - p))


def test_user_target_sets_cue_and_first_aim(static):
    class Weave:
        """A target weaving in y at 3 m/s: the cue and the gimbal's first aim come from it."""

        def state(self, t):
            y = 60.0 * math.sin(0.05 * t)
            vy = 3.0 * math.cos(0.05 * t)
            return TargetState(t, (50.0, y, 0.0), (0.0, vy, 0.0), (0.0, 0.0, 0.0),
                               math.atan2(vy, 0.0))  # fmt: skip

    ro = build_rollout(static, target=Weave())
    # Cue error 10 m per horizontal axis (target.cue_error): within 5 sigma of the start.
    assert math.hypot(ro.cue[0] - 50.0, ro.cue[1]) < 5 * 10.0 * math.sqrt(2)
    res = ro.run()
    _converged(res)
    t = res.log.t
    assert np.allclose(res.log.target_pos[:, 1], 60.0 * np.sin(0.05 * t))
    assert res.log.track_status[0] == TrackStatus.SEARCHING.code  # aimed at the cue first
    assert np.mean(res.log.track_status[t > 20] == TrackStatus.TRACKING.code) > 0.9


def _same_log(a, b):
    assert sorted(a.arrays) == sorted(b.arrays)
    for k in a.arrays:
        assert a.arrays[k].tobytes() == b.arrays[k].tobytes(), k  # bit for bit, NaNs included


def test_observers_see_frames_at_their_rate_and_change_nothing(scenario, short_run):
    s = scenario("paper-2d-static", "duration=10.0")

    class Recorder:
        rate_hz = 20.0

        def reset(self):
            self.frames = []

        def observe(self, frame):
            self.frames.append(frame)

    rec = Recorder()
    with_obs = build_rollout(s, observers=[rec]).run()
    _same_log(with_obs.log, short_run("paper-2d-static", duration=10.0).log)
    assert len(rec.frames) == 20 * 10  # t = 0, 0.05, ..., 9.95 s
    f = rec.frames[-1]
    assert f.t == pytest.approx(9.95) and f.vehicle.t == f.t and f.target.t == f.t
    assert len(f.rotor_thrusts) == 4 and len(f.gimbal) == 2


def test_stepwise_rollout_equals_one_run(scenario, short_run):
    """start / advance in control steps / finish (what an environment does) is the same run."""
    s = scenario("paper-2d-static", "duration=6.0")
    ro = build_rollout(s)
    ro.start()
    while ro.advance(37):  # a chunk that is no multiple of any task period
        pass
    assert ro.steps == 6000
    _same_log(ro.finish().log, short_run("paper-2d-static", duration=6.0).log)


def test_navigator_the_vehicle_flies_on(static, scenario, short_run):
    """A navigator that reports the truth is the default run, bit for bit; one with a 20 m
    east bias: guidance and the cascade fly on the estimate, and the camera reports the
    estimated pose too (issue #12), so the bias is common to the vehicle and the target
    estimate: the target estimate sits 20 m east and the true orbit stays on the target."""
    import dataclasses as dc

    s = scenario("paper-2d-static", "duration=6.0")

    class Nav:
        rate_hz = 250.0

        def __init__(self, sim, bias=(0.0, 0.0, 0.0)):
            self.sim, self.bias, self.calls = sim, bias, 0

        def reset(self, initial):
            self.calls = 0

        def update(self, t):
            self.calls += 1

        def estimate(self):
            st = self.sim.state()
            p = tuple(a + b for a, b in zip(st.position_w, self.bias, strict=True))
            return dc.replace(st, position_w=p)

    sim = Simulation()
    nav = Nav(sim)
    truth_nav = build_rollout(s, sim=sim, navigator=nav).run()
    a = truth_nav.log
    # The navigator's own estimate is logged (fleet_nav_pos): here the truth, bit for bit.
    assert a.fleet_nav_pos.tobytes() == a.fleet_pos.tobytes()
    a.arrays.pop("fleet_nav_pos")
    _same_log(a, short_run("paper-2d-static", duration=6.0).log)
    assert nav.calls == 250 * 6
    sim = Simulation()
    res = build_rollout(static, sim=sim, navigator=Nav(sim, (20.0, 0.0, 0.0))).run()
    rel = res.log.uav_pos[:, :2] - res.log.target_pos[:, :2]
    late = res.log.t > 80.0
    # The camera's pose is 20 m east of the truth, so is the target estimate (to the EKF's
    # few-decimetre error); vehicle and target estimate share the bias, which cancels in
    # the relative vector guidance flies on: the true orbit holds R about the true target
    # (to 1 m; the unbiased orbit's RMS error is 0.04 m).
    est_off = res.log.target_est_pos[late, :2] - res.log.target_pos[late, :2]
    assert np.allclose(est_off.mean(axis=0), (20.0, 0.0), atol=1.0)
    d_target = np.hypot(rel[late, 0], rel[late, 1])
    R = static.guidance.radius
    assert np.sqrt(np.mean((d_target - R) ** 2)) < 1.0
