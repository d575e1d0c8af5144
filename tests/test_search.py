"""Target loss, search and reacquisition (issue #15): gated track initiation, the search
guidance and gimbal scan, the stop-and-turn target, the time to reacquire; the two street
presets on the model detector (a few seconds each)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import standoff_mj
from standoff_mj.app.outputs import record
from standoff_mj.config import scenario as sc
from standoff_mj.estimation.ekf import EKFParams, TargetEKF, chi2_ppf
from standoff_mj.estimation.initiation import GatedInitiation, InitiationParams
from standoff_mj.guidance.law import GuidanceLaw, GuidanceParams
from standoff_mj.guidance.search import HOLD, SEARCH, TRACK, SearchGuidance, SearchParams
from standoff_mj.sensing.camera import Camera, CameraIntrinsics, CameraParams, Gimbal
from standoff_mj.signals import Detection, TargetEstimate, TrackStatus, VehicleState
from standoff_mj.sim.log import Log
from standoff_mj.sim.track_metrics import track_losses
from standoff_mj.world.target import StopAndTurn

INTR = CameraIntrinsics(640, 480, math.radians(12.0))
CAM_W = (0.0, -200.0, 100.0)  # camera 200 m south of the origin, 100 m up [m]
DZ = 0.75  # target centre above its base [m]


def _det(t: float, ground_xy) -> Detection:
    """A noise-free detection of a car centred at ``ground_xy`` (base on z = 0)."""
    g = Gimbal()
    centre = (ground_xy[0], ground_xy[1], DZ)
    g.point(CAM_W, (0.0, 0.0, DZ))
    R = g.rotation_wc()
    u, v, depth = INTR.project(centre, CAM_W, R)
    rho = math.dist(centre, CAM_W)
    return Detection(t, u, v, 2.0 * INTR.f_px * 2.4 / rho, CAM_W, R)


def _driving_after(speed: float, rate: float = 25.0) -> float:
    """Span [s] of the shortest noise-free chain at ``speed`` [m/s] that the lost track's
    motion test (``GatedInitiation._moving``) takes for driving, default parameters."""
    p = InitiationParams(enabled=True)
    g = chi2_ppf(p.gate_probability, 2)
    n = 2
    while True:
        k = math.sqrt(g) * p.consistency_m / math.sqrt(n * (n * n - 1) / 12.0 / rate**2)
        # driving (above min_speed by k), and the fit resolving the target's speed range
        if speed - p.min_speed_m_s > k and 2.0 * k < p.max_speed_m_s - p.min_speed_m_s:
            return (n - 1) / rate
        n += 1


def _gated(**kw) -> GatedInitiation:
    ekf = TargetEKF(EKFParams(cue_position_std_m=20.0, lost_after_s=1.0), INTR, DZ, (0, 0, 0))
    return GatedInitiation(ekf, InitiationParams(enabled=True, **kw))


def _feed(g: GatedInitiation, t0: float, t1: float, where, rate: float = 25.0) -> list[bool]:
    out = []
    for k in range(int(round((t1 - t0) * rate))):
        t = t0 + k / rate
        g.predict(t)
        out.append(g.update(_det(t, where(t))))
    return out


def _hidden(g: GatedInitiation, t0: float, t1: float, rate: float = 25.0) -> None:
    """Camera frames from ``t0`` to ``t1`` [s] with no detection."""
    for k in range(int(round((t1 - t0) * rate))):
        g.predict(t0 + k / rate)


def test_initiation_needs_m_of_n_inside_the_cue_gate():
    g = _gated()
    # 100 m from the cue (gate: 3.4 sigma of 20 m plus 6 m/s since the start): refused.
    assert not any(_feed(g, 0.0, 1.0, lambda t: (100.0, 0.0)))
    assert g.n_gate_rejected == 25 and g.status == TrackStatus.SEARCHING
    # At the cue: the EKF starts on the M-th (5th) frame, not the first.
    acc = _feed(g, 1.0, 1.4, lambda t: (5.0, 0.0))
    assert acc == [False] * 4 + [True] + [True] * 5
    assert g.n_confirmed == 1 and g.status == TrackStatus.TRACKING


def test_a_lost_track_refuses_a_parked_look_alike_and_takes_the_target_when_it_moves():
    g = _gated()
    _feed(g, 0.0, 2.0, lambda t: (0.0, 0.0))  # tracking a target standing at the origin
    g.predict(4.0)
    assert g.status == TrackStatus.LOST  # lost_after_s = 1
    # A look-alike parked 32 m away: inside the reach set from t ~ 6 s (7 m + 6 m/s since the
    # last fix at 2 s), outside the prediction gate (8 m 1-sigma cap), standing still for the
    # motion window (3 s): clutter.
    acc = _feed(g, 4.0, 12.0, lambda t: (30.0, 10.0))
    assert not any(acc)
    assert g.n_clutter_rejected > 0 and g.clutter_points
    assert g.status == TrackStatus.LOST
    # The target drives off at 4 m/s from 40 m west (outside the prediction gate, 28 m):
    # confirmed once the motion shows.
    acc = _feed(g, 12.0, 17.0, lambda t: (-40.0 - 4.0 * (t - 12.0), 0.0))
    assert any(acc) and g.status == TrackStatus.TRACKING
    first = acc.index(True) / 25.0
    # Confirmed as soon as the chain's fit shows it driving, k = sqrt(gate) s_m / sqrt(stt)
    # below its speed - min_speed (3 m/s) and resolving the speed range (2 k < 5 m/s), stt
    # of n frames at 25 Hz = 0.04^2 n (n^2 - 1) / 12: the first n is 39 (its chain starts
    # at 12 s), 1.52 s, before the 3 s motion window.
    assert first == pytest.approx(_driving_after(4.0), abs=1e-9), first
    # A look-alike passing at 8 m/s (faster than max_speed_m_s), 40 m off the prediction,
    # never is. (Inside the prediction gate the M-of-N consistency is the only speed check.)
    g2 = _gated()
    _feed(g2, 0.0, 2.0, lambda t: (0.0, 0.0))
    g2.predict(4.0)
    acc = _feed(g2, 4.0, 14.0, lambda t: (-40.0 + 8.0 * (t - 4.0), 40.0))
    assert not any(acc) and g2.n_tentative > 25 and g2.status == TrackStatus.LOST


def test_a_clutter_point_stays_where_it_was_seen_and_a_car_driving_through_it_leaves_it():
    """A re-sighting refreshes a clutter point's time, not its place: a car driving through
    a parked look-alike's cell (8 m) at 4.76 m/s is refused while inside it and free once
    out; a point that moved to each re-sighting followed the car (the geometry
    sweep's occluded-street seed 4: 189 of the target's candidates refused as clutter from
    77.9 to 89.4 s, and the car was not found again)."""
    g = _gated()
    g._add_clutter((30.0, 10.0), 0.0)
    inside = [g._on_clutter((30.0 + 4.76 * k * 0.04, 10.0), k * 0.04) for k in range(100)]
    # 8 m / (4.76 m/s * 0.04 s) = 42 frames inside the cell (k = 0 .. 42), then out
    assert all(inside[:42]) and not any(inside[43:])
    assert g.clutter_points == [(30.0, 10.0)]


def test_initiation_params_name_the_bad_key():
    with pytest.raises(ValueError, match="initiation.confirm_m must be <= confirm_n"):
        InitiationParams(confirm_m=6, confirm_n=5)
    with pytest.raises(ValueError, match="initiation.gate_probability"):
        InitiationParams(gate_probability=1.0)
    with pytest.raises(ValueError, match="search.hold_std_m"):
        SearchParams(hold_std_m=0.0)


class _Est:
    """An estimator stub whose estimate the test sets."""

    def __init__(self):
        self.e = None

    def set(self, t, status, std_xy):
        cov = np.diag([std_xy**2, std_xy**2, 1.0, 1.0])
        std = (std_xy, std_xy, 0.0, 1.0, 1.0, 0.0)
        self.e = TargetEstimate(t, (10.0, 0.0, 0.0), (4.0, 0.0, 0.0), cov, std, status, 0.0)

    def estimate(self):
        return self.e


def test_search_guidance_tracks_holds_then_searches_a_frozen_expanding_orbit():
    est = _Est()
    law = GuidanceLaw(GuidanceParams(radius=200.0))
    sg = SearchGuidance(law, est, SearchParams(enabled=True, hold_std_m=15.0, expand_m_s=2.0))
    uav = (300.0, 0.0, 100.0)
    est.set(0.0, TrackStatus.TRACKING, 1.0)
    assert sg.update(uav, (10.0, 0.0, 0.0), (4.0, 0.0, 0.0)) == law.update(
        uav, (10.0, 0.0, 0.0), (4.0, 0.0, 0.0)
    )
    assert sg.phase == TRACK and sg.search_region() is None
    est.set(5.0, TrackStatus.LOST, 10.0)  # small uncertainty: orbit the prediction
    sp = sg.update(uav, (30.0, 0.0, 0.0), (4.0, 0.0, 0.0))
    assert sg.phase == HOLD and sp == law.update(uav, (30.0, 0.0, 0.0), (4.0, 0.0, 0.0))
    est.set(10.0, TrackStatus.LOST, 20.0)  # grown: search around the prediction of now
    sg.update(uav, (50.0, 0.0, 0.0), (4.0, 0.0, 0.0))
    assert sg.phase == SEARCH
    centre, r = sg.search_region()
    assert centre[:2] == (50.0, 0.0) and r == pytest.approx(3.0 * 20.0)
    est.set(20.0, TrackStatus.LOST, 40.0)  # the centre stays; orbit radius 200 + 2 * 10
    sp = sg.update(uav, (90.0, 0.0, 0.0), (4.0, 0.0, 0.0))
    assert sg.search_region()[0][:2] == (50.0, 0.0)
    ref = GuidanceLaw(GuidanceParams(radius=220.0)).update(uav, centre, (0.0, 0.0, 0.0))
    assert sp.velocity_w == pytest.approx(ref.velocity_w, abs=1e-12)
    est.set(21.0, TrackStatus.TRACKING, 1.0)
    sg.update(uav, (90.0, 0.0, 0.0), (4.0, 0.0, 0.0))
    assert sg.phase == TRACK and sg.search_region() is None


def test_the_scanning_camera_equals_the_camera_outside_the_search():
    from standoff_mj.guidance.search import ScanningSensor

    def cam():
        return Camera(INTR, CameraParams(), (0.0, 0.0, -0.06), 2.4, np.random.default_rng(4))

    est = _Est()
    est.set(0.0, TrackStatus.TRACKING, 1.0)
    sg = SearchGuidance(GuidanceLaw(GuidanceParams()), est, SearchParams(enabled=True))
    a, b = cam(), ScanningSensor(cam(), sg, SearchParams(enabled=True))
    st = VehicleState(0.0, CAM_W, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(40):
        t = k * 0.04
        aim = (1.0, 2.0, DZ)
        assert a.capture(t, st, aim, (0.0, 0.0, DZ)) == b.capture(t, st, aim, (0.0, 0.0, DZ))
    assert b.log_row(1.6)[:2] == a.log_row(1.6)


def test_stop_and_turn_profile_is_continuous_and_stops_where_asked():
    p = StopAndTurn((0.0, 3.0, 0.0), 0.0, 4.0, 315.0, 20.0, math.pi, 1.0)
    assert p.t_stop == pytest.approx((315.0 - 8.0) / 4.0 + 4.0)
    s = p.state(p.t_stop)
    assert s.position_w == pytest.approx((315.0, 3.0, 0.0), abs=1e-12)
    assert s.velocity_w == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert p.state(p.t_go - 1e-9).position_w == pytest.approx((315.0, 3.0, 0.0), abs=1e-9)
    # Position continuous and its derivative is the velocity (central difference, O(h^2)).
    for t in (10.0, p.t_stop - 3.0, p.t_go + 2.0, p.t_go + 10.0):
        h = 1e-4
        dp = (np.subtract(p.state(t + h).position_w, p.state(t - h).position_w)) / (2 * h)
        assert dp == pytest.approx(p.state(t).velocity_w, abs=1e-6)
    later = p.state(p.t_go + 30.0)
    assert later.velocity_w == pytest.approx((-4.0, 0.0, 0.0), abs=1e-12)
    with pytest.raises(ValueError, match="braking distance"):
        StopAndTurn((0, 0, 0), 0.0, 4.0, 5.0, 20.0, 0.0, 1.0)


def test_track_losses_from_status_and_line_of_sight():
    t = np.arange(0.0, 10.0, 1.0)
    status = np.array([1, 1, 3, 3, 3, 3, 1, 1, 3, 3], float)
    los = np.array([1, 1, 0, 0, 1, 1, 1, 1, 1, 1], float)
    log = Log({"t": t, "track_status": status, "target_los": los})
    out = track_losses(log)
    assert out["losses"][0] == {"t_lost": 2.0, "t_visible": 4.0, "t_reacquired": 6.0,
                                "time_to_reacquire_s": 2.0}  # fmt: skip
    assert out["losses"][1]["t_reacquired"] is None and not out["all_reacquired"]
    assert out["time_to_reacquire_s"] is None


def test_accepted_look_alikes_counts_detections_nearer_a_look_alike_or_off_the_target():
    from standoff_mj.sim.track_metrics import accepted_look_alikes
    from standoff_mj.world.target import ConstantVelocity

    target = ConstantVelocity((0.0, 0.0, 0.0), (4.0, 0.0, 0.0))
    other = ConstantVelocity((100.0, -6.0, 0.0), (-8.0, 0.0, 0.0))  # meets it at 8.33 s
    # t, ground x, y; accepted flag: on the target (1.5 m off), on the look-alike (accepted:
    # counted), on the look-alike (rejected: not counted), 5 m off the target in the open
    # (counted: beyond miss_m = 4 m), 3.5 m off but nearer the passing look-alike, 2.5 m
    # (counted).
    rows = [(1.0, 4.0, 1.5, 1), (2.0, 84.0, -6.0, 1), (3.0, 76.0, -6.0, 0), (4.0, 16.0, 5.0, 1),
            (25.0 / 3.0, 100.0 / 3.0, -3.5, 1)]  # fmt: skip
    det = np.array([[t, 0, 0, 10, a, 0] for t, _, _, a in rows], float)
    ground = np.array([[x, y, 0.75] for _, x, y, _ in rows], float)
    log = Log({"t": np.arange(10.0), "detections": det, "det_ground": ground})
    bad, worst = accepted_look_alikes(log, target, [other], miss_m=4.0)
    assert bad == 3 and worst == pytest.approx(math.hypot(84.0 - 8.0, 6.0))
    assert accepted_look_alikes(log, target, [], miss_m=100.0)[0] == 0


def test_a_declared_log_column_survives_save_and_load(tmp_path):
    log = Log({"t": np.arange(3.0), "search_phase": np.array([0.0, 2.0, 0.0])}, {"status": "ok"})
    back = Log.load_npz(log.save_npz(tmp_path / "log.npz"))
    assert back.search_phase.tolist() == [0.0, 2.0, 0.0] and back.meta["status"] == "ok"


def _stats(log):
    d = log.detections
    return int(d[:, 5].sum()), int((d[:, 4] * d[:, 5]).sum())


def test_occluded_street_gated_initiation_keeps_the_look_alikes_out(short_run):
    r = short_run("occluded-street", duration=None)
    log = r.log
    assert r.status == "ok", r.reason
    assert r.metrics.standoff_rms <= 0.01 * 200.0  # the presets' bound: 1 % R
    seen, taken = _stats(log)
    assert seen > 50 and taken == 0  # look-alikes detected, none accepted
    assert log.init_rejected[-1] > 0 and log.init_confirmed[-1] >= 1  # gate statistics
    # Without the gated initiation the first look-alike in view starts a false track.
    bare = short_run("occluded-street", "initiation.enabled=false", duration=None)
    assert _stats(bare.log)[1] > 0 and bare.status != "ok"


def test_lost_and_found_reacquires_within_60_s_and_converges_again(short_run):
    r = short_run("lost-and-found", duration=None)
    s = r.scenario
    log = r.log
    assert r.status == "ok", r.reason
    assert r.metrics.standoff_rms <= 0.01 * 200.0
    assert _stats(log)[1] == 0  # no look-alike accepted
    target = s.target.build(None, s.duration)
    rec = record(r)
    track = rec["track"]
    # The loss under the carport: lost before the target drives off, visible again after.
    loss = next(x for x in track["losses"] if x["t_lost"] < target.t_stop < x["t_reacquired"])
    assert loss["t_visible"] >= target.t_go
    assert loss["time_to_reacquire_s"] <= 60.0
    assert track["time_to_reacquire_s"] <= 60.0 and track["all_reacquired"]
    inside = (log.t > loss["t_lost"]) & (log.t < loss["t_reacquired"])
    assert np.any(log.search_phase[inside] == SEARCH)  # it searched, the gimbal scanning
    # After the reacquisition the estimate is on the target again.
    after = log.t > loss["t_reacquired"] + 5.0
    err = np.linalg.norm(log.target_est_pos[after, :2] - log.target_pos[after, :2], axis=1)
    assert np.median(err) < 5.0


def test_search_keys_round_trip_and_bad_values_name_the_key(scenario):
    s = scenario("lost-and-found")
    assert sc.parse_toml(sc.to_toml(s)) == s
    with pytest.raises(sc.ScenarioError, match="search.max_radius_m"):
        standoff_mj.load_scenario("lost-and-found", ["search.max_radius_m=100.0"])
    with pytest.raises(sc.ScenarioError, match="initiation.confirm_n"):
        standoff_mj.load_scenario("lost-and-found", ["initiation.confirm_n=0"])
    with pytest.raises(sc.ScenarioError, match="target.stop_distance|braking"):
        standoff_mj.load_scenario("lost-and-found", ["target.stop_distance=2.0"])


def test_a_track_restarted_from_a_moving_chain_coasts_at_the_chain_velocity():
    """The confirmed chain's velocity starts the track (not 0 +- 5 m/s): confirmed just before
    the target drives behind a building, the coast follows it."""
    g = _gated()
    _feed(g, 0.0, 2.0, lambda t: (0.0, 0.0))
    g.predict(4.0)
    assert g.status == TrackStatus.LOST

    def where(t):
        return (-40.0 - 4.0 * (t - 12.0), 0.0)

    t = 12.0
    while not g.update(_det(t, where(t))):
        t += 0.04
        g.predict(t)
        assert t < 17.0
    e = g.estimate()
    # Noise-free chain, confirmed once it shows driving (n frames at 25 Hz, 1.52 s): the fit
    # is exact; fused with the 0 +- 5 m/s prior it shrinks by k = 25 / (25 + s_m^2 / stt),
    # stt = 0.04^2 n (n^2 - 1) / 12 = 7.9 s^2: -3.92 m/s, 1-sigma sqrt(k s_m^2 / stt) = 0.7.
    n = round(_driving_after(4.0) * 25.0) + 1
    stt = 0.04**2 * n * (n**2 - 1) / 12.0
    k = 25.0 / (25.0 + 4.0 / stt)
    assert e.velocity_w[0] == pytest.approx(-4.0 * k, abs=1e-3) and abs(e.velocity_w[1]) < 1e-6
    assert e.std[2] < 1.0  # measured, not the 5 m/s prior
    # Hidden for 5 s: the coast stays on the target (started at rest it would be 20 m behind):
    # 5 s x 4 (1 - k) m/s = 0.4 m, plus a frame's rounding.
    g.predict(t + 5.0)
    e = g.estimate()
    assert math.dist(e.position_w[:2], where(t + 5.0)) < 5.0 * 4.0 * (1.0 - k) + 0.16


def test_a_tentative_candidate_unseen_for_confirm_n_frames_expires():
    """The search camera looks at ``tentative``: a look-alike that passed (never confirmable,
    faster than the target) must not hold the camera on its last spot."""
    g = _gated()
    _feed(g, 0.0, 2.0, lambda t: (0.0, 0.0))
    g.predict(4.0)
    # Inside the reach set from t ~ 5 s; 2 s of it: shorter than the motion window.
    _feed(g, 4.0, 6.0, lambda t: (-20.0 + 8.0 * (t - 4.0), 20.0))
    assert g.tentative is not None and g.status == TrackStatus.LOST
    n = g.params.confirm_n
    for k in range(1, n + 1):  # camera frames with no candidate
        g.predict(6.0 + k / 25.0)
        assert (g.tentative is None) == (k >= n), k


def test_after_a_long_loss_a_look_alike_on_another_road_is_refused_the_target_is_not():
    """#15, the shortened rendered lost-and-found: after a 27 s loss a look-alike driving
    east at 5.8 m/s on a road 117 m north was confirmed as the target (the position-only
    continuity gate, sigma^2 = q T^3 / 3, had grown to 212 m). Its path cannot be joined
    from the last fix (east at 4 m/s on y = 0) under the EKF's motion model once position
    and velocity are gated together; the target itself, stopped under cover for 20 s and
    driving back west, is."""
    g = _gated()
    _feed(g, 0.0, 6.0, lambda t: (4.0 * t, 0.0))  # tracked driving east at 4 m/s
    assert g.status == TrackStatus.TRACKING
    g.predict(33.0)  # hidden from 6 s: lost (lost_after_s = 1)
    assert g.status == TrackStatus.LOST

    def look_alike(t):
        return (-150.8 + 5.8 * t, 117.0)

    # In the reach set (118 m from the last fix at 33 s, gate 6 m/s x 27 s + 7 m) and moving
    # at 1-6 m/s: only the continuity test can refuse it. Its line run back to the fix time
    # (6 s) passes 182 m from the fix: inside the position-only gate (sqrt(11.6 q T^3 / 3) =
    # 228 m at T = 30 s, q = 0.5 m^2/s^3). With the velocity: the CV prediction is (144, 0)
    # at 4 m/s, the car at (58, 117) at 5.8 m/s: d2 = 22.8 > 16.0 (chi-square, 4 dof, 0.997).
    acc = _feed(g, 33.0, 39.0, look_alike)
    assert not any(acc) and g.status == TrackStatus.LOST
    # A tentative chain until its fit showed it driving (39 frames at 5.8 m/s), refused then
    # by the continuity test: from then on another car's track, which claims its candidates.
    n_drive = round(_driving_after(5.8) * 25.0) + 1
    assert n_drive <= g.n_tentative - 5 <= n_drive + 5, g.n_tentative
    assert g.n_claimed >= 150 - n_drive - 10 and g.log_row(39.0)[3] == 1.0
    # The target: drove on to x = 60 m (15 s), stood 20 s, drives back west at 4 m/s; seen
    # again from 40 s at x = 40 m: d2 = 3.4 (the velocity change explains the position).
    acc = _feed(g, 40.0, 46.0, lambda t: (40.0 - 4.0 * (t - 40.0), 0.0))
    assert any(acc) and g.status == TrackStatus.TRACKING
    e = g.estimate()
    assert math.dist(e.position_w[:2], (40.0 - 4.0 * 6.0, 0.0)) < 1.0  # noise-free: on it


def test_a_passing_look_alike_does_not_inherit_the_target_candidates():
    """#15, the rendered lost-and-found from the south: the target was seen for a moment (here 1 s:
    too short for its fit to show it driving) and hid; the oncoming look-alike (8 m/s, the other
    lane, 6 m off) came into view, was hidden for 1.2 s and, seen again past the target's last
    spot, was confirmed at once: it was counted and fitted with the target's candidates (the
    newest candidate within reach, consistency_m + max_speed_m_s dt, was the target's), so the
    mixed history spanned the window and met the last fix. Joined to the chain that predicts it
    best (its own, at its own velocity), it never spans the window (faster than max_speed_m_s),
    and the target is taken once it is seen again."""
    g = _gated()
    _feed(g, 0.0, 6.0, lambda t: (-4.0 * t, 0.0))  # tracked driving west at 4 m/s
    g.predict(16.0)
    assert g.status == TrackStatus.LOST

    def target(t):
        return (-4.0 * t, 0.0)

    def look_alike(t):  # 6 m south, 8 m/s west: passes the target's last spot at 19.6 s
        return (-73.6 - 8.0 * (t - 19.6), -6.0)

    assert _driving_after(4.0) > 1.0
    assert not any(_feed(g, 16.0, 17.0, target))  # seen 1 s, then hidden
    _hidden(g, 17.0, 18.4)
    assert not any(_feed(g, 18.4, 19.0, look_alike))  # 5 m east of where the target hid
    _hidden(g, 19.0, 20.2)  # the look-alike hidden 1.2 s: back 9.6 m on, 4.8 m past the target
    acc = _feed(g, 20.2, 23.2, look_alike)
    assert not any(acc) and g.status == TrackStatus.LOST
    acc = _feed(g, 25.0, 30.0, target)  # the target in the open again
    assert any(acc) and g.status == TrackStatus.TRACKING
    assert math.dist(g.estimate().position_w[:2], target(30.0 - 0.04)) < 1.0


def test_while_searching_a_look_alike_reached_only_by_the_gate_growth_must_continue_the_cue():
    """#15, rendered occluded-street seed 1: the target hidden from the start, the search
    gate (3.4 x 20 m + 6 m/s since the start) reached the look-alike on the parallel road
    (117 m north, 6 m/s east) at 6.8 s and it was confirmed after 5 frames: a false track
    for the whole run. Beyond the cue's own gate (68 m) a chain must span the motion window
    and continue the cue (at rest +- 5 m/s): 106 m north at 10 s while driving east is
    d2 = 21.9 > 16.0 (4 dof, 0.997). The target, inside the cue's gate, is taken at once."""
    g = _gated()

    def look_alike(t):
        return (-20.0 + 5.5 * t, 106.0)

    g.predict(0.0)  # the first frame: the cue's time
    # Inside the growing gate (68 m + 6 m/s since the start) from ~5.6 s.
    acc = _feed(g, 7.0, 13.0, look_alike)
    assert not any(acc) and g.status == TrackStatus.SEARCHING
    assert g.log_row(13.0)[3] == 1.0  # refused after the window: another car's track
    acc = _feed(g, 13.0, 14.0, lambda t: (4.0 * t - 10.0, 3.0))  # the target, 45 m from the cue
    assert acc.index(True) == 4 and g.status == TrackStatus.TRACKING  # M-of-N: 5th frame


class _Fleet:
    """A fleet's shared estimate: the car tracked at ``pos`` (2-D), 2 m 1-sigma, at rest."""

    def __init__(self, pos, status=TrackStatus.TRACKING):
        self.pos, self.status = pos, status

    def estimate(self) -> TargetEstimate:
        c = np.diag([4.0, 4.0, 0.25, 0.25])
        return TargetEstimate(0.0, (*self.pos, 0.0), (0.0, 0.0, 0.0), c,
                              (2.0, 2.0, 0.0, 0.5, 0.5, 0.0), self.status, math.nan)  # fmt: skip


def test_in_a_fleet_a_candidate_must_agree_with_the_fleets_track_while_it_has_one():
    """#23, coop-street-real seed 2: a vehicle's own track lost (and drifted), its reach
    set admits a parked look-alike 40 m off the road while two other vehicles track the
    car. With the fleet's shared estimate tracking elsewhere the candidate is refused at
    the gate; at the fleet's estimate it is confirmed; with the fleet coasting (nobody sees
    the car) the vehicle's own gate alone decides, as without a fleet."""
    where = lambda t: (5.0, 0.0)  # noqa: E731  (inside the cue's gate)
    alone = _gated()
    assert any(_feed(alone, 0.0, 1.0, where))
    g = _gated()
    g.fleet = _Fleet((5.0, 40.0))  # the fleet sees the car 40 m away (d2 = 400 / 13 > 11.6)
    assert not any(_feed(g, 0.0, 1.0, where)) and g.n_gate_rejected == 25
    g = _gated()
    g.fleet = _Fleet((6.0, 1.0))  # the fleet's car is this one
    assert any(_feed(g, 0.0, 1.0, where))
    g = _gated()
    g.fleet = _Fleet((5.0, 40.0), TrackStatus.COASTING)
    assert any(_feed(g, 0.0, 1.0, where))


def test_the_road_sweep_runs_back_and_forth_along_the_tracks_road_inside_the_region():
    """search.pattern = "road": the road nearest the search centre (not the parallel one),
    clipped to the region, swept end to end and back at scan_speed_m_s; the spiral where no
    road crosses the region; the street's roads read from its road geoms."""
    from standoff_mj.guidance.search import ScanningSensor
    from standoff_mj.world.roads import nearest_road, road_centrelines, road_chords
    from standoff_mj.world.scenes import load_world

    roads = road_centrelines(load_world("street"))
    assert roads.tolist() == [[-200.0, 0.0, 1800.0, 0.0], [-200.0, 120.0, 1800.0, 120.0]]
    assert len(road_centrelines(load_world("default"))) == 0
    assert [list(r) for r in nearest_road(roads.tolist(), (300.0, 20.0))] == [
        [-200.0, 0.0, 1800.0, 0.0]
    ]
    # A disc of 100 m about (300, 20) cuts the street's centreline over 2 sqrt(100^2 - 20^2)
    (c,) = road_chords(nearest_road(roads.tolist(), (300.0, 20.0)), (300.0, 20.0), 100.0)
    half = math.sqrt(100.0**2 - 20.0**2)
    assert c == pytest.approx((300.0 - half, 0.0, 300.0 + half, 0.0))
    assert road_chords(roads.tolist(), (300.0, 500.0), 100.0) == []  # no road in reach

    est = _Est()
    params = SearchParams(enabled=True, pattern="road", scan_speed_m_s=100.0)
    sg = SearchGuidance(GuidanceLaw(GuidanceParams()), est, params)
    cam = Camera(INTR, CameraParams(), (0.0, 0.0, -0.06), 2.4, np.random.default_rng(4))
    sc_ = ScanningSensor(cam, sg, params, roads=roads.tolist())
    region = ((300.0, 20.0, 0.0), 100.0)
    xs = []
    for k in range(60):  # 100 m/s for 0.04 s: 4 m a frame, 196 m end to end
        sc_._t_last = None if k == 0 else (k - 1) * 0.04
        x, y, _ = sc_.scan_aim(k * 0.04, region)
        assert y == 0.0  # on the street, never on the road 120 m north
        xs.append(x)
    steps = np.diff(xs)
    # 4 m a frame but at the bounce (the frame that reaches the end and comes back)
    turns = np.count_nonzero(np.diff(np.sign(steps)))
    assert (steps > 0).any() and (steps < 0).any() and turns >= 1
    assert np.count_nonzero(~np.isclose(np.abs(steps), 4.0)) <= turns
    assert min(xs) >= 300.0 - half - 1e-9 and max(xs) <= 300.0 + half + 1e-9
    far = sc_.scan_aim(3.0, ((300.0, 500.0, 0.0), 100.0))  # no road: the spiral's point
    assert math.hypot(far[0] - 300.0, far[1] - 500.0) <= 100.0
    with pytest.raises(ValueError, match="search.pattern"):
        SearchParams(pattern="zigzag")


def test_the_road_gate_refuses_a_candidate_off_the_tracks_road():
    """initiation.road_gate_m: while searching, a chain 30 m off the cue's road (y = 0) is
    refused, one on it confirmed; with the gate off (0) the off-road chain is confirmed."""
    roads = ((-500.0, 0.0, 500.0, 0.0), (-500.0, 120.0, 500.0, 120.0))
    for gate, off_road_confirmed in ((15.0, False), (0.0, True)):
        g = _gated(road_gate_m=gate)
        g.roads = roads
        acc = _feed(g, 0.0, 1.0, lambda t: (10.0, 30.0))  # inside the cue's gate, off the road
        assert any(acc) is off_road_confirmed
        if gate:
            assert g.n_gate_rejected == 25 and g.status == TrackStatus.SEARCHING
            assert any(_feed(g, 1.0, 2.0, lambda t: (10.0, 2.0)))  # on the road: taken
    with pytest.raises(ValueError, match="road_gate_m"):
        InitiationParams(road_gate_m=-1.0)
