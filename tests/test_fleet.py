"""Fleet (issue #14): the composed world, orbit phase, the speed law's linearised rate, CI,
the keys and their bad values. Fast; the 6-DOF fleet flights are in test_fleet_flight.py."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import standoff_mj
from standoff_mj.app import cli
from standoff_mj.config import keys
from standoff_mj.estimation.fusion import ci_fuse
from standoff_mj.guidance.coordination import (
    PhaseCoordinator,
    desired_gaps,
    orbit_phase,
    slowest_mode_rate,
    spacing_errors,
)
from standoff_mj.guidance.law import GuidanceParams
from standoff_mj.sim import kinematic
from standoff_mj.sim.log import Log
from standoff_mj.sim.rollout import build_rollout
from standoff_mj.world.fleet import compose_fleet, fleet_simulations
from standoff_mj.world.physics import load_model
from standoff_mj.world.target import ConstantVelocity, Stationary


def test_fleet_world_hovers_every_vehicle_from_the_rebuilt_keyframe():
    sims = fleet_simulations(3)
    m, d = sims[0].model, sims[0].data
    assert m.nq == 3 * 7 + 0 and m.nu == 12
    assert [s.actuator_ids for s in sims] == [(0, 1, 2, 3), (4, 5, 6, 7), (8, 9, 10, 11)]
    for s in sims[1:]:  # the same vehicle, read from the same MJCF
        assert s.mass == sims[0].mass and s.inertia_b == sims[0].inertia_b
        assert np.array_equal(s.allocation, sims[0].allocation)
        assert s.drag_coefficient == sims[0].drag_coefficient
    sims[0].reset_world()
    for i, s in enumerate(sims):
        s.place((50.0 * i, 0.0, 100.0 + 10 * i), 0.3 * i)
    mujoco.mj_forward(m, d)
    for _ in range(500):  # 0.5 s at the keyframe's hover thrust m g / 4 per rotor
        mujoco.mj_step(m, d)
    for i, s in enumerate(sims):
        st = s.state()
        # Hover thrust equals weight exactly: only rounding moves the vehicle.
        assert np.allclose(st.position_w, (50.0 * i, 0.0, 100.0 + 10 * i), atol=1e-9)


def test_one_vehicle_world_is_the_scene_file():
    a, b = compose_fleet(1), load_model()
    assert a.nq == b.nq == 7 and a.nu == b.nu == 4


def test_orbit_phase_is_the_bearing_for_a_stationary_target():
    phi = np.linspace(-3, 3, 13)
    rel = 300.0 * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    for direction in (1, -1):
        psi = orbit_phase(rel, (0.0, 0.0, 0.0), 20.0, direction)
        d = np.mod(psi - direction * phi - psi[0] + direction * phi[0] + math.pi, 2 * math.pi)
        assert np.allclose(d, math.pi, atol=1e-12)


def test_orbit_phase_runs_uniformly_for_a_field_follower_around_a_moving_target():
    # A point mass on the circle around the paper's 10 m/s target: its bearing rate varies
    # 3x (relative speed 10 to 30 m/s), its orbit phase must advance at a constant rate.
    p = GuidanceParams(radius=300.0, speed=20.0)
    target = ConstantVelocity((0.0, 0.0, 0.0), (10.0, 0.0, 0.0))
    klog = kinematic.simulate_point_mass(p, target, (300.0, 0.0, 100.0), 200.0, 0.005)
    rel = klog.uav_pos[:, :2] - klog.target_pos[:, :2]
    psi = np.unwrap(orbit_phase(rel, (10.0, 0.0, 0.0), 20.0, 1))
    rate = np.gradient(psi, klog.t)
    bearing_rate = np.gradient(np.unwrap(np.arctan2(rel[:, 1], rel[:, 0])), klog.t)
    assert bearing_rate.max() / bearing_rate.min() > 2.5  # the geometric angle is not uniform
    # Euler at 5 ms keeps the point within ~0.1 m of the circle: 1e-3 relative rate error.
    assert np.ptp(rate[10:-10]) / np.mean(rate) < 2e-3


def test_desired_gaps_and_spacing_errors():
    assert desired_gaps("equal", 4) == [math.pi / 2] * 4
    assert desired_gaps(math.pi / 2, 2) == [math.pi / 2, 1.5 * math.pi]
    with pytest.raises(ValueError, match="cannot fit"):
        desired_gaps(2.5, 4)
    psi = np.array([[0.0, 2.0, 4.0], [0.1, 2.2, 4.3]])
    e = spacing_errors(psi, "equal")
    assert np.allclose(e.sum(axis=1), 0.0)  # gaps always sum to 2 pi
    assert np.allclose(e[0], np.array([2.0, 2.0, 2 * math.pi - 4.0]) - 2 * math.pi / 3)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_linearised_convergence_rate_matches_the_kinematic_fleet(n):
    # Stationary target, point masses on the circle, the slowest spacing mode excited with
    # a 3 deg amplitude: far inside the band (k * 4 * 0.05 rad = 0.8 m/s < 4 m/s).
    big_r, k = 300.0, 4.0
    eps = math.radians(3.0)
    phases = [2 * math.pi * i / n + eps * math.sin(2 * math.pi * i / n + 0.3) for i in range(n)]
    starts = [(big_r * math.cos(a), big_r * math.sin(a), 100.0) for a in phases]
    params = [GuidanceParams(radius=big_r, speed=20.0)] * n
    coord = PhaseCoordinator(20.0, k, 0.2)
    flog = kinematic.simulate_fleet(params, Stationary((0.0, 0.0, 0.0)), starts, coord, 0.1,
                                    duration=90.0, dt=0.01)  # fmt: skip
    psi = orbit_phase(flog.fleet_pos[:, :, :2], (0.0, 0.0, 0.0), 20.0)
    err = np.sqrt(np.mean(spacing_errors(psi, "equal") ** 2, axis=1))
    sel = (flog.t >= 5.0) & (flog.t <= 85.0)
    measured = -np.polyfit(flog.t[sel], np.log(err[sel]), 1)[0]
    predicted = slowest_mode_rate(k, big_r, n)
    # The issue asks for 10 %; measured 0.15 % (N = 2, 3, 4): the residue is the 10 Hz
    # sampled coordinator and Euler at 10 ms, so 2 % still fails a wrong rate.
    assert measured == pytest.approx(predicted, rel=0.02)


def test_covariance_intersection_is_consistent_and_picks_the_better_estimate():
    pa, pb = np.diag([1.0, 4.0]), np.diag([4.0, 1.0])
    x, p, w = ci_fuse(np.zeros(2), pa, np.ones(2), pb)
    assert w == pytest.approx(0.5, abs=1e-6)  # symmetric: equal weights
    assert np.trace(p) < np.trace(pa)
    # Consistent for any correlation: P_ci - P_a' >= 0 for w P_a^-1 <= P^-1 (bound holds).
    assert np.all(np.linalg.eigvalsh(p - np.linalg.inv(w * np.linalg.inv(pa))) <= 1e-12)
    _, p2, w2 = ci_fuse(np.zeros(2), np.eye(2) * 0.01, np.ones(2), np.eye(2) * 100.0)
    assert w2 > 0.99 and np.trace(p2) <= 0.02 + 1e-9


def test_every_fleet_key_is_documented(scenario):
    s = scenario("coop-2d-moving")
    for sec in ("vehicles", "coop"):
        for f in type(getattr(s, sec)).__dataclass_fields__:
            assert f"{sec}.{f}" in keys.KEYS


BAD = [
    (["--set", "vehicles.count=0"], "vehicles.count"),
    (["--set", "coop.spacing=3.2"], "coop.spacing"),  # 2 * 3.2 rad > 2 pi for 3 vehicles
    (["--set", 'coop.spacing="tight"'], "coop.spacing"),
    (["--set", "coop.speed_band=0.5"], "coop.speed_band"),  # 10 m/s = the target's speed
    (["--set", 'coop.fusion="kalman"'], "coop.fusion"),
    (["--set", "coop.loss_probability=1.0"], "coop.loss_probability"),
]


@pytest.mark.parametrize(("extra", "key"), BAD, ids=[k for _, k in BAD])
def test_bad_fleet_input_exits_2_naming_the_key(tmp_path, capsys, extra, key):
    out = tmp_path / "out"
    assert cli.main(["run", "coop-2d-moving", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and key in err
    assert not out.exists()


# What a fleet still refuses (config/scenario.py): each key named in the one-line error.
def test_a_fleet_loads_what_one_vehicle_flies():
    """#23 lifted the fleet refusals (street scene, rotor-speed model, rendered camera, loss
    handling under fusion); tests/test_composition.py flies each pair."""
    for override in ('world.scene="street"', 'rotors.model="speed"', 'camera.detector="rendered"',
                     "search.enabled=true", "initiation.enabled=true"):  # fmt: skip
        s = standoff_mj.load_scenario("coop-2d-moving", [override, 'coop.fusion="ci"'])
        assert s.vehicles.count == 3


def test_a_fused_fleet_searches_on_the_fused_estimate(scenario):
    """With fusion every vehicle flies the shared estimate, so its search decides on that
    one (a vehicle whose own camera is blind while another sees the car keeps tracking);
    its gimbal still looks again at its own initiation's candidate."""
    from standoff_mj.guidance.search import SearchGuidance
    from standoff_mj.sim.loss import SharedEstimate

    for fusion in ("ci", "central"):
        s = scenario(
            "coop-2d-moving", "search.enabled=true", "initiation.enabled=true",
            f'coop.fusion="{fusion}"',
        )  # fmt: skip
        ro = build_rollout(s)
        for c in ro.chains:
            g = c.guidance
            assert isinstance(g, SearchGuidance) and isinstance(g.estimator, SharedEstimate)
            assert g.estimator.shared is ro.fusion and g.estimator.own is c.estimator
            assert g.estimator.tentative == c.estimator.tentative


def test_a_fleet_may_fly_on_navigators():
    # Issue #23: every vehicle has its own navigator (tests/test_fleet_blocks.py flies it).
    ov = ['sensors.profile="realistic"', 'navigation.source="estimate"']
    s = standoff_mj.load_scenario("coop-2d-moving", ov)
    assert s.vehicles.count == 3 and s.navigation.source == "estimate"


def test_one_vehicle_logs_fleet_columns_equal_to_its_own(short_run):
    r = short_run("paper-2d-static", duration=4.0)
    s, log = r.scenario, r.log
    assert log.fleet_pos.shape == (len(log), 1, 3) and log.fleet_phase.shape == (len(log), 1)
    assert np.array_equal(log.fleet_pos[:, 0], log.uav_pos)
    assert np.array_equal(log.fleet_vel[:, 0], log.uav_vel)
    assert np.all(log.fleet_speed == s.guidance.speed)


def test_short_fleet_run_logs_every_vehicle_and_saves(short_run, tmp_path):
    r = short_run("coop-2d-moving", 'coop.fusion="central"', duration=6.0)
    log = r.log
    assert log.fleet_pos.shape == (len(log), 3, 3)
    # Vehicle 0's columns are the fleet's first; the others fly 10 m and 20 m higher.
    assert np.array_equal(log.fleet_pos[:, 0], log.uav_pos)
    assert np.allclose(log.fleet_pos[0, :, 2], (100.0, 110.0, 120.0))
    assert r.fleet is not None and r.fleet.count == 3
    path = log.save_npz(tmp_path / "log.npz")
    back = Log.load_npz(path)
    assert np.array_equal(back.fleet_phase, log.fleet_phase, equal_nan=True)


def test_fleet_plots_only_for_fleets(short_run, tmp_path):
    from standoff_mj.viz.plots import figure_fleet_phase, plot_run

    one = short_run("paper-2d-static", duration=4.0).log  # the test above's run
    assert figure_fleet_phase(one) is None
    coop = short_run("coop-2d-moving", 'model="kinematic"', duration=60.0)
    paths = plot_run(coop.log, tmp_path, "coop")
    assert {"fleet_phase", "fleet_relative"} <= set(paths) and all(
        p.is_file() for p in paths.values()
    )


def test_ci_fusion_leaves_out_the_vehicle_on_a_look_alike():
    """#23 (coop-street-real): one vehicle's track on a look-alike 120 m away, with a tight
    covariance, pulled the CI estimate ~1 km off in 150 s (the look-alike drove away). The
    consensus gate keeps the two estimates that agree; with all three consistent the fused
    estimate is the plain CI of all (the same bits as before the gate)."""
    from standoff_mj.estimation.fusion import GATE_CHI2, CIFusion, consensus
    from standoff_mj.signals import TargetEstimate, TrackStatus

    cov = np.diag([4.0, 4.0, 0.25, 0.25])
    std = (2.0, 2.0, 0.0, 0.5, 0.5, 0.0)

    def est(x, y):
        return TargetEstimate(0.0, (x, y, 0.0), (4.0, 0.0, 0.0), cov, std, TrackStatus.TRACKING,
                              math.nan)  # fmt: skip

    good_a, good_b, look_alike = est(100.0, 3.0), est(101.0, 2.0), est(100.0, 123.0)
    x = lambda e: (np.array([*e.position_w[:2], *e.velocity_w[:2]]), cov)  # noqa: E731
    assert consensus([x(look_alike), x(good_a), x(good_b)], GATE_CHI2[4]) == [1, 2]
    assert consensus([x(good_a), x(good_b), x(look_alike)], GATE_CHI2[4]) == [0, 1]
    a, b = x(good_a), x(good_b)
    both = tuple(float(v) for v in ci_fuse(a[0], a[1], b[0], b[1])[0][:2])
    srcs = [lambda e=e: e for e in (look_alike, good_a, good_b)]
    f = CIFusion(srcs, 2, 1e-4, 0.0, 0.0, np.random.default_rng(0))
    f.update(0.0)
    # The look-alike left out: exactly the CI of the two that agree.
    assert f.rejected == 1 and f.estimate().position_w[:2] == both
    f = CIFusion(srcs[1:], 2, 1e-4, 0.0, 0.0, np.random.default_rng(0))
    f.update(0.0)
    assert f.rejected == 0 and f.estimate().position_w[:2] == both


def test_ci_fusion_of_coasting_estimates_is_coasting():
    """The fused estimate said "tracking" while every vehicle only predicted (all coasting),
    so no vehicle's search ever started on it (coop-street-real, seed 0: the car lost to
    all three, the fused estimate drifted 1.7 km)."""
    from standoff_mj.estimation.fusion import CIFusion
    from standoff_mj.signals import TargetEstimate, TrackStatus

    cov = np.diag([4.0, 4.0, 0.25, 0.25])

    def est(status):
        return TargetEstimate(0.0, (0.0, 0.0, 0.0), (4.0, 0.0, 0.0), cov, (2.0,) * 6, status,
                              math.nan)  # fmt: skip

    coast = [lambda: est(TrackStatus.COASTING)] * 2
    f = CIFusion(coast, 2, 1e-4, 0.0, 0.0, np.random.default_rng(0))
    f.update(0.0)
    assert f.estimate().status == TrackStatus.COASTING
    f = CIFusion([coast[0], lambda: est(TrackStatus.TRACKING)], 2, 1e-4, 0.0, 0.0,
                 np.random.default_rng(0))  # fmt: skip
    f.update(0.0)
    assert f.estimate().status == TrackStatus.TRACKING
