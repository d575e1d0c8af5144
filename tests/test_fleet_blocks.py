"""Every vehicle of a fleet is a vehicle (issue #23): user blocks per vehicle, each vehicle's
own navigator, its own loss handling. 6-DOF flights of 60-120 s (3 vehicles: 2-5 s each)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import standoff_mj
from standoff_mj import build_rollout
from standoff_mj.control.cascade import Cascade
from standoff_mj.estimation.ekf import TargetEKF
from standoff_mj.estimation.initiation import GatedInitiation
from standoff_mj.estimation.nav import InsGnssNavigator
from standoff_mj.guidance.law import GuidanceLaw
from standoff_mj.guidance.search import ScanningSensor, SearchGuidance
from standoff_mj.sensing.build import build_sensor
from standoff_mj.signals import TrackStatus
from standoff_mj.world.fleet import fleet_simulations


def _horizontal_range(log, i: int) -> np.ndarray:
    """Vehicle ``i``'s horizontal distance to the true target per log sample [m]."""
    return np.linalg.norm(log.fleet_pos[:, i, :2] - log.target_pos[:, :2], axis=1)


def test_a_guidance_law_given_for_vehicle_2_only_flies_vehicle_2():
    # Vehicle 2 on our law with R = 200 m (its own altitude, as ours gives it), the others
    # on ours (R = 300 m). From the start at 940-1130 m the fleet reaches its circles in
    # ~80 s (the preset's own run: 3-9 m off R at 100 s), so the last 20 s of a 120 s run
    # show each vehicle's own radius within 15 m.
    s = standoff_mj.load_scenario("coop-2d-moving", ["duration=120"])
    g2 = GuidanceLaw(replace(s.guidance, radius=200.0, altitude=120.0))
    ro = build_rollout(s, guidance={2: g2})
    c0, c1, c2 = ro.chains
    assert c2.guidance is g2 and ro.guidance is c0.guidance
    for c in (c0, c1):  # ours, as without the mapping
        assert type(c.guidance) is GuidanceLaw and c.guidance.params.radius == 300.0
        assert type(c.estimator) is TargetEKF and type(c.controller) is Cascade
    assert c1.guidance.params.altitude == 110.0
    r = ro.run()
    assert ro.stopped is None, r.reason
    log = r.log
    late = log.t >= 100.0
    d = [_horizontal_range(log, i)[late] for i in range(3)]
    assert np.all(np.abs(d[2] - 200.0) < 15.0), (d[2].min(), d[2].max())
    for i in (0, 1):
        assert np.all(np.abs(d[i] - 300.0) < 15.0), (i, d[i].min(), d[i].max())
    # The coordinator sets vehicle 2's speed through the given law too (within the band).
    assert not np.all(log.fleet_speed[:, 2] == s.guidance.speed)


def test_one_block_is_vehicle_0s_and_a_mapping_of_0_is_the_same():
    s = standoff_mj.load_scenario("coop-2d-moving", ["duration=2"])
    g = GuidanceLaw(s.guidance)
    a = build_rollout(s, guidance=g)
    assert a.chains[0].guidance is g and a.chains[1].guidance is not g
    g = GuidanceLaw(s.guidance)
    la = build_rollout(s, guidance=g).run().log
    lb = build_rollout(s, guidance={0: GuidanceLaw(s.guidance)}).run().log
    for k in la.arrays:
        assert np.array_equal(la.arrays[k], lb.arrays[k], equal_nan=True), k


@pytest.mark.parametrize("index", [3, -1, True, "1"])
def test_a_vehicle_index_outside_the_fleet_is_refused_by_name(index):
    s = standoff_mj.load_scenario("coop-2d-moving", ["duration=2"])
    with pytest.raises(ValueError, match=rf"controller= names vehicle {index!r}: .* 0 \.\. 2"):
        build_rollout(s, controller={index: object()})


REAL_NAV = ['sensors.profile="realistic"', 'navigation.source="estimate"']


def test_every_vehicle_flies_on_its_own_navigator():
    s = standoff_mj.load_scenario("coop-2d-moving", ["duration=60", *REAL_NAV])
    ro = build_rollout(s)
    navs = [c.navigator for c in ro.chains]
    assert all(type(nav) is InsGnssNavigator for nav in navs) and len({*map(id, navs)}) == 3
    # Each on its own vehicle's sensors (vehicle i reads uav{i}/imu_*), its camera pose too.
    assert len({nav.imu.accel_slice.start for nav in navs}) == 3
    assert len({nav.gnss.position_slice.start for nav in navs}) == 3
    assert all(c.sensor.pose.navigator is c.navigator for c in ro.chains)
    r = ro.run()
    assert ro.stopped is None, r.reason
    for c in ro.chains:  # the realistic profile's wind observers read their navigator's
        assert c.specific_force() == c.navigator.specific_force_b
    a = r.log.arrays
    for k, v in a.items():
        if v.dtype.kind == "f":
            assert np.all(np.isfinite(v)), k
    assert np.array_equal(a["fleet_nav_pos"][:, 0], a["nav_pos"])
    err = a["fleet_nav_pos"] - a["fleet_pos"]  # estimated - true position [m]
    # The navigator's position error is the GNSS receiver's: a bias of 0.8 m (horizontal)
    # and 1.5 m (vertical) 1-sigma per axis with a 300 s correlation time, plus 0.3 / 0.5 m
    # of noise the filter averages; 4 sigma of bias and noise together bounds every axis
    # of the 3 vehicles over the run (measured: 1.9 m horizontal, 1.4 m vertical).
    assert np.all(np.abs(err[..., :2]) < 4.0 * np.hypot(0.8, 0.3)), np.abs(err).max(axis=0)
    assert np.all(np.abs(err[..., 2]) < 4.0 * np.hypot(1.5, 0.5)), np.abs(err).max(axis=0)
    # Each vehicle holds its altitude on its own navigator's height: after the climb-out
    # (t >= 30 s) the estimated height is the commanded one within 0.25 m (the altitude
    # hold's error in the orbit, measured 0.07 m), so the true height is off by the
    # navigator's error: seed 0 puts vehicles 1 and 2 1.1 and 1.0 m off, beyond that
    # tolerance, so a vehicle flying on the truth would fail the first check.
    late = a["t"] >= 30.0
    for i in range(3):
        alt = s.guidance.altitude + i * s.vehicles.altitude_step
        z_nav, z = a["fleet_nav_pos"][late, i, 2], a["fleet_pos"][late, i, 2]
        assert np.all(np.abs(z_nav - alt) < 0.25), (i, np.abs(z_nav - alt).max())
        if i > 0:
            assert np.all(np.abs(z - alt) > 0.5), (i, np.abs(z - alt).min())


class _Blind:
    """Sensor: a camera that sees nothing in [t0, t1) s (its gimbal still runs)."""

    def __init__(self, camera, t0: float, t1: float) -> None:
        self.camera, self.t0, self.t1 = camera, t0, t1
        self.rate_hz = camera.rate_hz

    def reset(self) -> None:
        self.camera.reset()

    def capture(self, t, *args):
        det = self.camera.capture(t, *args)
        return None if self.t0 <= t < self.t1 else det


def test_every_vehicle_handles_its_own_loss():
    # Search and gated initiation on every vehicle, each around its own blocks; vehicle 2's
    # camera (given, so not wrapped in a scanning sensor) goes blind at 80 s: its own track
    # coasts, is lost after ekf.lost_after_s = 5 s and its own search guidance holds, then
    # searches, while vehicles 0 and 1 keep tracking.
    ov = ["duration=100", "search.enabled=true", "initiation.enabled=true", "ekf.lost_after_s=5"]
    s = standoff_mj.load_scenario("coop-2d-moving", ov)
    sims = fleet_simulations(3)
    cam = build_sensor(s.camera, sims[2], np.random.default_rng(1), occlusion=False)
    ro = build_rollout(s, sim=sims[0], sensor={2: _Blind(cam, 80.0, 200.0)})
    c = ro.chains
    assert all(type(ch.guidance) is SearchGuidance for ch in c)
    assert all(type(ch.estimator) is GatedInitiation for ch in c)
    assert [type(ch.sensor) for ch in c] == [ScanningSensor, ScanningSensor, _Blind]
    assert c[1].guidance.estimator is c[1].estimator and c[1].sensor.search is c[1].guidance
    assert c[1].sensor.line_of_sight.excluded_body == sims[1].body_id  # rays from its own camera
    ro.start()
    phases, status = [], []
    while ro.advance(int(round(1.0 / sims[0].dt))):  # one sample per second
        phases.append([ch.guidance.phase for ch in c])
        status.append([ch.estimator.estimate().status for ch in c])
    assert ro.stopped is None
    phases, t = np.array(phases), np.arange(1, len(phases) + 1)
    tracking = [[st == TrackStatus.TRACKING for st in row] for row in status]
    # Every vehicle acquires within 10 s of the hand-off and tracks until 80 s.
    assert np.all(np.array(tracking)[(t >= 10) & (t <= 80)])
    assert np.all(phases[t >= 10, :2] == 0) and np.all(np.array(tracking)[t >= 10, :2])
    lost = [row[2] for row in status]
    assert TrackStatus.COASTING in lost[80:85] and lost[-1] == TrackStatus.LOST
    assert 1 in phases[80:, 2] and phases[-1, 2] == 2  # hold, then search
    # The coordinator still sets the searching vehicle's speed (SearchGuidance.speed, here
    # at the band's edge), on its search orbit too.
    g2 = c[2].guidance
    assert g2.law.speed != s.guidance.speed and g2.orbit_law.speed == g2.law.speed


class _FixedSpeeds:
    """A user coordinator: each vehicle at its own constant speed [m/s]."""

    def __init__(self, speeds):
        self.v = list(speeds)
        self.calls = 0

    def speeds(self, t, positions_w, estimates, active):
        self.calls += 1
        return list(self.v)


class _Vehicle1Fusion:
    """A user fusion: every vehicle flies vehicle 1's own estimate (a 'leader' scheme)."""

    def __init__(self):
        self.source = None
        self.updates = 0

    def reset(self):
        self.updates = 0

    def start(self, t):
        pass

    def update(self, t):
        self.updates += 1

    def estimate(self):
        return self.source()


def test_a_users_fusion_and_coordinator_are_blocks_like_the_others():
    """#23: fusion and coordination have Protocols (interfaces.Fusion, Coordinator) and go
    to build_rollout as blocks; the log shows the coordinator's speeds, and every vehicle
    flies the fusion's estimate."""
    from standoff_mj.interfaces import Coordinator, Fusion

    s = standoff_mj.load_scenario("coop-2d-moving", ["duration=5"])
    coord, fus = _FixedSpeeds([18.0, 19.0, 21.0]), _Vehicle1Fusion()
    assert isinstance(coord, Coordinator) and isinstance(fus, Fusion)
    ro = build_rollout(s, fusion=fus, coordinator=coord)
    fus.source = ro.chains[1].estimator.estimate
    assert ro.fusion is fus and all(c.shared is fus for c in ro.chains)
    r = ro.run()
    log = r.log
    assert coord.calls > 0 and fus.updates > 0
    # After the first coordination tick (coop.comm_rate_hz = 10 Hz: by t = 0.1 s).
    late = log.t >= 0.2
    assert np.array_equal(log.fleet_speed[late], np.tile([18.0, 19.0, 21.0], (late.sum(), 1)))
    # Every vehicle flies vehicle 1's estimate: target_est_pos (what is flown) is its own.
    assert np.allclose(log.target_est_pos[late], log.fleet_est_pos[late, 1], atol=1e-9)
    with pytest.raises(ValueError, match="fleet's blocks"):
        build_rollout(standoff_mj.load_scenario("paper-2d-moving"), coordinator=coord)
