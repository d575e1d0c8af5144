"""The wind observer (standoff_mj/estimation/wind.py) against the drag physics it inverts.

The reference for every closed-loop check is the physics MuJoCo applies, written out here:
the drag sphere gives F = -(rho Cd pi r^2 |u| + 6 pi mu r) u (blunt drag and the Stokes
term of the ellipsoid fluid model; u = v - w, the airspeed), the rotor-speed model adds
-kd omega_i u_xy,i per rotor (body FLU). The observer's model is VehicleConstants': the
quadratic k measured at 20 m/s (so it holds the Stokes term as k(20) = k_t + b / 20) and
the rotors' drag at hover speed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import standoff_mj
from standoff_mj import VelocitySetpoint, build_rollout
from standoff_mj.config.scenario import ScenarioError
from standoff_mj.estimation.wind import (
    WindObserver,
    WindObserverParams,
    airspeed_from_drag,
    drag_specific_force,
)
from standoff_mj.frames import quat_to_mat
from standoff_mj.signals import VehicleConstants, VehicleState

R_SPHERE = 0.1  # [m] the drag sphere of models/quadrotor*.xml (geom "drag")
CD = 0.65  # its blunt drag coefficient (fluidcoef[0])


class _Hold:
    """Guidance that holds one ground velocity [m/s, world ENU], heading +x."""

    rate_hz = None

    def __init__(self, v):
        self.v = tuple(float(x) for x in v)

    def reset(self):
        pass

    def update(self, p, tp, tv):
        return VelocitySetpoint(self.v)


def _rollout(v, wind, extra=()):
    # The drag feed-forward on ground speed (drag_airspeed = false, the default when these
    # bounds were derived): the estimate does not act back on the flight, so the vehicle's
    # transient after the wind step is the one the bounds assume. With drag_airspeed = true
    # (the default since) test_time_constant_against_a_wind_step measured 1.18e-3 m/s
    # against its 1e-3 (its transient term assumes the loop without the estimate).
    ov = ["duration=60", 'estimation.source="truth"', 'wind_observer.source="observer"',
          "control.velocity.drag_airspeed=false",
          f"wind.velocity={list(map(float, wind))}", *extra]  # fmt: skip
    ro = build_rollout(standoff_mj.load_scenario("paper-2d-static", ov), guidance=_Hold(v))
    ro.start()
    return ro


def _physics_f(ro, wind_w) -> tuple[float, float, float]:
    """The body x, y specific force [m/s^2] MuJoCo's drag gives at the vehicle's current
    state in ``wind_w`` (sphere blunt + Stokes; the speed model's rotor drag at the actual
    rotor speeds with w x r)."""
    sim = ro.sim
    st = sim.state()
    R = np.array(quat_to_mat(st.quat_wb)).reshape(3, 3)
    u_b = R.T @ (np.array(st.velocity_w) - np.array(wind_w))
    rho, mu = sim.model.opt.density, sim.model.opt.viscosity
    kt = rho * CD * math.pi * R_SPHERE**2
    b = 6.0 * math.pi * mu * R_SPHERE
    F = -(kt * np.linalg.norm(u_b) + b) * u_b
    rc = sim.rotors
    if rc is not None:
        w_b = np.array(st.rate_b)
        omega = sim.data.act[sim.model.actuator_actadr[list(sim.actuator_ids)]]
        for om, r in zip(omega, rc.positions_b, strict=True):
            u_i = u_b + np.cross(w_b, r)
            F[:2] -= rc.drag_coefficient * om * u_i[:2]
    return (F[0] / sim.mass, F[1] / sim.mass, 0.0)


def test_inverse_of_the_drag_model_on_random_states():
    # solve() inverts the model exactly: the specific force of a random airspeed, attitude
    # (tilt to 50 deg) and vertical velocity gives back the wind, to the fixed point's
    # stopping rule: it stops when a step is < 1e-6 m/s, and with its contraction q < 0.3
    # (WindObserver.solve) the error left is < step q / (1 - q) < 0.43e-6 m/s (plus the
    # Newton tolerance, 1e-12 relative): 1e-6.
    rng = np.random.default_rng(1)
    for k, c in ((0.025, 0.0), (0.025, 0.244), (0.0, 0.244)):
        obs = WindObserver(WindObserverParams(), VehicleConstants(2.0, 9.81, 50.0, k, c))
        for _ in range(200):
            ang = rng.uniform(0.0, math.radians(50.0))  # tilt about a horizontal axis
            phi, yaw = rng.uniform(-math.pi, math.pi, 2)
            sa = math.sin(ang / 2)
            tilt = (math.cos(ang / 2), sa * math.cos(phi), sa * math.sin(phi), 0.0)
            q = _qmul((math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)), tilt)
            v = rng.uniform(-20.0, 20.0, 3) * (1.0, 1.0, 0.3)
            w = np.array([*rng.uniform(-8.0, 8.0, 2), 0.0])
            R = np.array(quat_to_mat(tuple(q))).reshape(3, 3)
            a_b = R.T @ (v - w)
            fx, fy = drag_specific_force(tuple(a_b), k / 2.0, c / 2.0)
            st = VehicleState(0.0, (0.0, 0.0, 0.0), tuple(v), tuple(q), (0.0, 0.0, 0.0))
            got = obs.solve(st, (fx, fy, 9.81))
            assert got[2] == 0.0
            assert np.allclose(got[:2], w[:2], atol=1e-6, rtol=0.0), (got, w)
    # Round trip of the in-plane inversion alone, with a body z airspeed.
    fx, fy = drag_specific_force((3.0, -4.0, 7.0), 0.0125, 0.122)
    assert airspeed_from_drag(fx, fy, 7.0, 0.0125, 0.122) == pytest.approx((3.0, -4.0), abs=1e-12)


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    q = np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])  # fmt: skip
    return q / np.linalg.norm(q)


@pytest.mark.parametrize("v", [(0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 2.0)])
def test_steady_wind_recovered_from_the_drag_model(v):
    # Force-lag model, ideal accelerometer (MuJoCo's imu_accel), flying on the truth: after
    # 30 s of steady flight in a steady 6 m/s wind the observer's solution is the physics'
    # inverse. The one model difference: the Stokes term 6 pi mu r |u| is linear, the
    # observer's k = k_t + b / 20 quadratic, so at airspeed s it errs by s - s_e along the
    # airspeed with k s_e^2 = k_t s^2 + b s (4.7e-4 m/s at 6 m/s, 0 at 20 m/s): the
    # reference below carries it. Left: the accelerometer's 1 ms age (MuJoCo evaluates it
    # before the step) times the steady flight's residual acceleration (< 1e-3 m/s^2 here),
    # under 1e-5 m/s.
    wind = (0.0, -6.0, 0.0)
    ro = _rollout(v, wind)
    ro.advance(30000)
    obs = ro.chains[0].wind_observer
    ref = obs.solve(ro.sim.state(), _physics_f(ro, wind))
    assert np.allclose(obs.raw, ref, atol=1e-5, rtol=0.0), (obs.raw, ref)
    # ... and the reference itself is the wind within the Stokes term's error.
    u = np.array(ro.sim.state().velocity_w) - wind
    s = float(np.linalg.norm(u))
    k = ro.sim.drag_coefficient
    b = 6.0 * math.pi * ro.sim.model.opt.viscosity * R_SPHERE
    kt = k - b / 20.0
    s_e = math.sqrt((kt * s * s + b * s) / k)
    stokes = (s - s_e) * u[:2] / s
    assert np.allclose(np.array(ref[:2]) - wind[:2], stokes, atol=2e-5, rtol=0.0)
    assert np.linalg.norm(np.array(obs.estimate) - wind) < 1e-3  # the filtered one


def test_time_constant_against_a_wind_step():
    # Still air, hold 10 m/s east; at t = 20 s the wind steps to 4 m/s from the north. The
    # drag acts on airspeed at once, so the solution steps (the physics' inverse as above)
    # and the estimate is the first-order low-pass of it: w(t) = w1 (1 - exp(-(t - t1) /
    # tau)) with t1 the first update that sees the new wind (the accelerometer is one
    # physics step old: the update at 20.02 s). Tolerance: the Stokes error of the
    # solution (< 5e-4 m/s at 10-11 m/s) plus the vehicle's transient as it rejects the step
    # (its acceleration x the sensor's 1 ms age: < 1e-2 m/s^2 x 1e-3 s), 1e-3 m/s.
    ro = _rollout((10.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    ro.advance(20000)
    obs = ro.chains[0].wind_observer
    tau = obs.params.time_constant_s
    w1 = np.array([0.0, -4.0])
    ro.sim.set_wind((0.0, -4.0, 0.0))
    t_seen = 20.02
    got, want = [], []
    for _ in range(int(round(4 * tau / 0.02)) + 2):
        ro.advance(20)  # one observer update each (50 Hz)
        t = ro.sim.data.time
        got.append(obs.estimate[:2])
        # The estimate of the update at the start of this 20 ms (the log's view).
        t_upd = round(t / 0.02) * 0.02 - 0.02
        n = round((t_upd - t_seen) / 0.02) + 1  # updates since the step was seen
        want.append(w1 * (1.0 - math.exp(-max(n, 0) * 0.02 / tau)))
    got, want = np.array(got), np.array(want)
    assert np.abs(got - want).max() < 1e-3, np.abs(got - want).max()
    # After one time constant: 63 % of the step.
    i = int(round(tau / 0.02))
    assert got[i, 1] / w1[1] == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)


def test_realistic_accelerometer_bias_and_noise():
    # sensors.profile = "realistic" without a navigator: the observer has its own IMU (the
    # BMI088 figures: 175 ug/sqrt(Hz), a 3 mg turn-on bias per axis) sampled at 50 Hz. Its
    # wind error is the drag model's inverse of that bias (the reference: solve() on the
    # physics' force plus the IMU's current bias) plus filtered white noise:
    # N / sqrt(dt) = 0.0121 m/s^2 a sample, times sqrt(alpha / (2 - alpha)) = 0.141 through
    # the low-pass (tau 0.5 s) = 1.7e-3 m/s^2; through the model's worst sensitivity
    # m / (k s) = 6.9 s at s = 11.7 m/s: sigma = 0.012 m/s. Bound 4 sigma + the Stokes 3e-4.
    wind = (0.0, -6.0, 0.0)
    ro = _rollout((10.0, 0.0, 0.0), wind, ['sensors.profile="realistic"'])
    ro.advance(30000)
    obs = ro.chains[0].wind_observer
    imu = ro.chains[0].specific_force.imu
    f = np.array(_physics_f(ro, wind))
    bias = imu.accel_error.bias
    st = ro.sim.state()
    ref = np.array(obs.solve(st, tuple(f + bias)))
    clean = np.array(obs.solve(st, tuple(f)))
    s = float(np.linalg.norm(np.array(st.velocity_w) - wind))
    sigma = 1.716e-3 / math.sqrt(0.02) * math.sqrt(0.0392 / (2 - 0.0392)) * 2.0 / (0.025 * s)
    err = np.array(obs.estimate[:2]) - ref[:2]
    assert np.linalg.norm(err) < 4 * sigma + 3e-4, (err, sigma)
    # The bias's effect is there and far above the noise (so the check above can fail).
    assert np.linalg.norm(ref[:2] - clean[:2]) > 8 * sigma


def test_vertical_wind_is_not_observed():
    # Hover in a wind with a 2 m/s updraft: the estimate's z is 0 (PX4's assumption), and
    # the horizontal one is the model's inverse with the body z airspeed computed for
    # w_z = 0: |u| taken as sqrt(s^2 + a_z^2) with the wrong a_z, so the 6 m/s reads
    # ~6.2 m/s. The reference (solve() on the physics' force in the true 3-D wind) carries
    # that error; tolerance as in the steady test.
    wind = (0.0, -6.0, 2.0)
    ro = _rollout((0.0, 0.0, 0.0), wind)
    ro.advance(30000)
    obs = ro.chains[0].wind_observer
    ref = obs.solve(ro.sim.state(), _physics_f(ro, wind))
    assert obs.raw[2] == 0.0 and obs.estimate[2] == 0.0
    assert np.allclose(obs.raw, ref, atol=1e-5, rtol=0.0)
    assert 0.1 < -(ref[1] - wind[1]) < 0.3  # the documented bias: 6.16 m/s read for 6


def test_speed_model_rotor_drag_at_the_rotor_speeds():
    # The rotor-speed model at 20 m/s in a 6 m/s crosswind: the rotors turn at ~830 rad/s,
    # not the hover speed's 566, so the rotors' drag is kd sum(omega_i) = 0.36 N/(m/s), not
    # VehicleConstants' 4 kd omega_h = 0.244. The observer reads the speeds (the actuators'
    # activations, as ESC RPM telemetry) each update.
    wind = (0.0, -6.0, 0.0)
    ro = _rollout((20.0, 0.0, 0.0), wind, ['rotors.model="speed"'])
    ro.advance(30000)
    c = ro.chains[0]
    obs, sim = c.wind_observer, ro.sim
    omega = sim.data.act[sim.model.actuator_actadr[list(sim.actuator_ids)]]
    assert c.rotor_drag() == pytest.approx(sim.rotors.drag_coefficient * omega.sum(), rel=1e-12)
    st = sim.state()
    # Bound from the physics: what the observer's model leaves out. (1) The Stokes term: the
    # model's k = k_t + b / 20 is exact at |u| = 20 m/s only; here |u| = 20.9, so the drag
    # errs by b (|u| / 20 - 1) |u| along u, and the wind by that over the model's slope
    # dF/ds = k (|u| + s^2 / |u|) + c (s: in-plane airspeed): computed below, ~2e-5 m/s.
    # (2) The rotors' w x r drag: rates < 1e-4 rad/s in steady flight, kd omega |w| |r| <
    # 2e-6 N, under 1e-5 m/s. (3) The 1 ms sensor age and the 4 ms hold of the rotor wrench:
    # steady flight, speeds constant. Bound: the Stokes figure + 1e-5 m/s for (2) and (3).
    u_b = np.array(quat_to_mat(st.quat_wb)).reshape(3, 3).T @ (np.array(st.velocity_w) - wind)
    U, s_ip = float(np.linalg.norm(u_b)), float(np.hypot(u_b[0], u_b[1]))
    b = 6.0 * math.pi * sim.model.opt.viscosity * R_SPHERE
    k = sim.drag_coefficient
    stokes = b * (U / 20.0 - 1.0) * U / (k * (U + s_ip * s_ip / U) + c.rotor_drag())
    assert 1e-6 < stokes < 1e-4
    err = float(np.linalg.norm(np.array(obs.estimate[:2]) - wind[:2]))
    assert err < stokes + 1e-5, (err, stokes)
    # The same accelerometer read with the hover-speed constant (the previous model): the
    # wind comes out > 1 m/s off, so the check above can fail.
    f_b = c.specific_force()
    old = float(np.linalg.norm(np.array(obs.solve(st, f_b, None)[:2]) - wind[:2]))
    assert old > 1.0, old


def test_navigator_feeds_its_bias_corrected_specific_force():
    ov = ["duration=1", 'wind_observer.source="observer"']
    ro = build_rollout(standoff_mj.load_scenario("paper-2d-moving-real", ov))
    ro.start()
    ro.advance(500)
    c = ro.chains[0]
    nav = ro.navigator
    # The observer reads the navigator's latest sample minus its bias estimate.
    assert c.specific_force() == nav.specific_force_b
    assert c.wind_observer.raw != (0.0, 0.0, 0.0)


def test_crosswind_closed_loop_on_the_observer():
    # crosswind (6 m/s steady) with the airspeed drag feed-forward on the observer against
    # the same feed-forward on the true wind: both converge; the observer's wind error over
    # the settled window is < 0.02 m/s (ideal sensors: the Stokes term and the sensor's 1 ms
    # age in the orbit's 1.3 m/s^2), which moves the feed-forward by (2 k s / m) 0.02 =
    # 0.01 m/s^2; through the velocity loop (low-frequency rejection s / ki at the orbit's
    # 0.067 rad/s) and back to position (1 / 0.067 s) that is < 0.01 m: the RMS stays within
    # 0.01 % R (0.03 m) of the truth-fed run's, against the 0.37 % R the feed-forward gains.
    on = ["control.velocity.drag_airspeed=true"]
    runs = {}
    for est in ("truth", "observer"):
        s = standoff_mj.load_scenario("crosswind", [*on, f'wind_observer.source="{est}"'])
        runs[est] = (s, standoff_mj.run(s))
    s, ro = runs["observer"]
    _, rt = runs["truth"]
    assert ro.status == rt.status == "ok"
    R = s.guidance.radius
    rms_o, rms_t = (100 * r.metrics.standoff_rms / R for r in (ro, rt))
    assert abs(rms_o - rms_t) < 0.01, (rms_o, rms_t)
    t = ro.log.t
    sel = t >= ro.metrics.settling_time
    e = ro.log.arrays["wind_est"][sel] - np.array(s.wind.velocity)
    assert np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1))) < 0.02
    assert "wind_est" not in rt.log.arrays  # the column is the observer's


@pytest.mark.parametrize(
    "override, needle",
    [('wind_observer.source="bogus"', "wind_observer.source must be one of"),
     ("wind_observer.time_constant=-1.0", "wind_observer.time_constant must be > 0, got -1.0"),
     ("wind_observer.time_constant=0.0", "wind_observer.time_constant must be > 0, got 0.0")],
)  # fmt: skip
def test_bad_wind_estimate_keys(override, needle):
    with pytest.raises(ScenarioError) as e:
        standoff_mj.load_scenario("crosswind", [override])
    assert needle in str(e.value)


def test_the_wind_keys_moved_to_their_section_and_the_old_ones_still_load(tmp_path):
    """The wind observer's keys wire a block the velocity loop never reads: they are
    [wind_observer] now. The old control.velocity ones load (file and override) with a
    warning naming the new key; both set to different values is an error naming both."""
    from standoff_mj.config import scenario as sc

    new = standoff_mj.load_scenario(
        "crosswind", ['wind_observer.source="truth"', "wind_observer.time_constant=2.0"]
    )
    assert (new.wind_observer.source, new.wind_observer.time_constant) == ("truth", 2.0)
    assert not hasattr(new.control.velocity, "wind_estimate")  # not the controller's
    with pytest.warns(sc.ScenarioWarning, match="control.velocity.wind_estimate is now "
                      "wind_observer.source"):  # fmt: skip
        old = standoff_mj.load_scenario(
            "crosswind",
            ['control.velocity.wind_estimate="truth"', "control.velocity.wind_time_constant=2.0"],
        )
    assert old == new
    path = tmp_path / "old.toml"
    path.write_text('[control.velocity]\nwind_estimate = "truth"\nwind_time_constant = 2.0\n')
    with pytest.warns(sc.ScenarioWarning, match="wind_observer.time_constant"):
        f = sc.load(path)
    assert f.wind_observer == new.wind_observer
    assert "wind_observer" in sc.to_toml(f) and "wind_estimate" not in sc.to_toml(f)
    with pytest.raises(ScenarioError, match=r"control.velocity.wind_estimate: 'truth' and "
                       r"wind_observer.source = 'observer' both set"):  # fmt: skip
        sc.from_dict(sc.Scenario, {"control": {"velocity": {"wind_estimate": "truth"}},
                                   "wind_observer": {"source": "observer"}})  # fmt: skip


def test_bad_wind_estimate_exits_2(tmp_path, capsys):
    from standoff_mj.app import cli

    out = tmp_path / "out"
    code = cli.main(["run", "crosswind", "--out", str(out),
                     "--set", 'wind_observer.source="ekf"'])  # fmt: skip
    assert code == 2
    assert "'ekf'" in capsys.readouterr().err
    assert not out.exists()


def test_fleet_every_vehicle_has_its_own_observer():
    # A 2-vehicle fleet in a steady 5 m/s wind: each chain has its own observer, fed by its
    # own vehicle's accelerometer (uav1/imu_accel for vehicle 1) and state, giving its own
    # controller's set_wind_estimate, logged per vehicle in fleet_wind_est (vehicle 0's
    # also in wind_est). After 60 s every estimate is the wind within 0.02 m/s (the orbit's
    # bound of test_crosswind_closed_loop_on_the_observer: Stokes term, 1 ms sensor age).
    wind = (3.0, -4.0, 0.0)
    ov = ["vehicles.count=2", "duration=60", 'estimation.source="truth"',
          "control.velocity.drag_airspeed=true", 'wind_observer.source="observer"',
          f"wind.velocity={list(wind)}"]  # fmt: skip
    ro = build_rollout(standoff_mj.load_scenario("coop-2d-moving", ov))
    c0, c1 = ro.chains
    assert c0.wind_observer is not None and c1.wind_observer is not None
    assert c0.wind_observer is not c1.wind_observer
    res = ro.run()
    assert ro.stopped is None  # flew the 60 s (too short to settle the orbit: 65 s)
    sim1 = c1.sim
    from standoff_mj.sensing.imu import sensor_slice

    a1 = sim1.data.sensordata[sensor_slice(sim1.model, "uav1/imu_accel")]
    a0 = sim1.data.sensordata[sensor_slice(sim1.model, "imu_accel")]
    assert c1.specific_force() == tuple(a1.tolist()) != tuple(a0.tolist())
    for c in ro.chains:
        w = np.array(c.wind_observer.estimate)
        assert np.linalg.norm(w[:2] - wind[:2]) < 0.02, (c.index, w)
        assert c.controller.velocity.wind_estimate_w == c.wind_observer.estimate
    a = res.log.arrays
    assert a["fleet_wind_est"].shape == (len(res.log.t), 2, 3)
    assert np.array_equal(a["fleet_wind_est"][:, 0], a["wind_est"])
    # The two vehicles fly different states, so their estimates differ sample by sample.
    assert not np.array_equal(a["fleet_wind_est"][:, 1], a["fleet_wind_est"][:, 0])
    assert np.linalg.norm(a["fleet_wind_est"][-1, 1, :2] - wind[:2]) < 0.02


def test_fleet_observers_with_realistic_imus_are_seeded_per_vehicle():
    # sensors.profile = "realistic" in a fleet: every vehicle's observer has its own noisy
    # IMU on its own sensors, from its own stream; the same seed gives the same estimates.
    ov = [
        "vehicles.count=2",
        "duration=2",
        'estimation.source="truth"',
        'sensors.profile="realistic"',
        'wind_observer.source="observer"',
    ]
    runs = [standoff_mj.run(standoff_mj.load_scenario("coop-2d-moving", ov)) for _ in range(2)]
    ro = build_rollout(standoff_mj.load_scenario("coop-2d-moving", ov))
    i0, i1 = (c.specific_force.imu for c in ro.chains)
    assert i1.accel_slice != i0.accel_slice  # vehicle 1 reads uav1/imu_accel
    assert not np.array_equal(i0.accel_error.bias, i1.accel_error.bias)
    w = [r.log.arrays["fleet_wind_est"] for r in runs]
    assert np.array_equal(w[0], w[1])
