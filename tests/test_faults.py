"""Faults in flight (issue #27): ``[[faults]]`` as data, injection that changes nothing
before a fault starts, monitors that see it, and each fault preset's expected outcome."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import standoff_mj as smj
from standoff_mj.config.scenario import ScenarioError, apply_overrides, parse_toml, to_toml
from standoff_mj.faults.score import RECOVERY_BAND, score_faults
from standoff_mj.faults.spec import KINDS, FaultSpec

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ the data
def test_faults_round_trip_through_toml_and_overrides(scenario):
    s = scenario("fault-gnss-outage")
    assert s.faults == (FaultSpec("gnss_outage", 0, 200.0, 30.0),)
    assert parse_toml(to_toml(s, comments=True)) == s
    moved = apply_overrides(s, ["faults.0.start=150.0", "faults.0.duration=inf"])
    assert moved.faults[0].start == 150.0 and math.isinf(moved.faults[0].duration)
    two = apply_overrides(s, ['faults=[{kind="camera_blackout", start=10.0, duration=5.0}, '
                              '{kind="motor_degraded", motor=2, start=20.0}]'])  # fmt: skip
    assert [f.kind for f in two.faults] == ["camera_blackout", "motor_degraded"]
    assert two.faults[1].level == KINDS["motor_degraded"][1]  # unset magnitude: the default


@pytest.mark.parametrize(
    "override, named",
    [
        ('faults.0.kind="meteor"', "'meteor'"),
        ('faults.0.kind="link_lost"', "fleet's fault"),  # on one vehicle
        ('faults=[{kind="wind_gust", start=10.0}]', "finite"),  # a 1-cosine needs an end
        ("faults.0.axis=3", "axis"),
        ("faults.0.vehicle=2", "vehicle 2"),
        ("faults.0.start=-1.0", "-1.0"),
        ("faults.0.start=300.0", "300.0"),
        ("faults.0.duration=0.0", "0.0"),
        ("faults.0.magnitude=0.5", "takes none"),
        ("faults.3.start=1.0", "faults.3"),
        ('model="kinematic"', "6-DOF"),
        ('faults.0.kind="battery_low"', "needs the battery"),  # no power train flown
        ("failsafe.battery_critical=0.2", "must fall"),  # above battery_low's 0.15
    ],
)
def test_a_bad_fault_is_exit_2_naming_it(override, named, tmp_path):
    out = tmp_path / "never"
    r = subprocess.run([sys.executable, "-m", "standoff_mj", "run", "fault-gnss-outage",
                        "--set", override, "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert named in r.stderr and ("faults" in r.stderr or "failsafe" in r.stderr), r.stderr
    assert not out.exists()


def test_a_stuck_yaw_gyro_misleads_the_navigator(short_run):
    # The yaw-rate axis keeps its value from t = 6 s while the vehicle turns at
    # v / R ~ 0.07 rad/s on its way: the navigator's yaw error grows past what its
    # magnetometer alone would allow in a healthy run (measured: healthy < 2 deg).
    from standoff_mj.estimation.nav import attitude_error

    ok = short_run("paper-2d-moving-real", duration=20.0).log
    stuck = 'faults=[{kind="imu_stuck", start=6.0, axis=2}]'
    bad = short_run("paper-2d-moving-real", stuck, duration=20.0).log
    err_ok = np.degrees(np.abs(attitude_error(ok.arrays["uav_quat"], ok.arrays["nav_quat"])))
    err_bad = np.degrees(np.abs(attitude_error(bad.arrays["uav_quat"], bad.arrays["nav_quat"])))
    assert err_ok[:, 2].max() < 2.0
    assert err_bad[:, 2].max() > 5.0
    # ...and the navigator's innovation tests see it (nav_flags bits 1-2: the attitude error
    # shows in the magnetometer's and the GNSS's innovations): measured 0.72 s.
    assert bad.arrays["nav_flags"][bad.t < 6.0].max() == 0
    (sc,) = score_faults(bad, (FaultSpec("imu_stuck", start=6.0, axis=2),), 300.0, 1, False)
    assert sc.monitor == "nav_flags" and 0.0 < sc.time_to_detect_s < 2.0


@pytest.mark.parametrize(
    "fault, bound",
    [
        # 2e-5 T on x (40 % of the field): the first fusions' NIS (measured 0.04 s).
        ('{kind="mag_disturbed", start=6.0, duration=10.0}', 0.5),
        # 2e-6 T: 4 % of the field, still ~20 sigma of the magnetometer's noise (0.08 s).
        ('{kind="mag_disturbed", start=6.0, duration=10.0, magnitude=2e-6}', 0.5),
        # 0.05 rad/s on the yaw gyro for 2 s: 3 deg of heading a second (1.12 s).
        ('{kind="imu_spike", start=6.0, duration=2.0, axis=2, magnitude=0.05}', 2.0),
    ],
)
def test_magnetometer_and_gyro_faults_are_seen_by_the_innovation_tests(short_run, fault, bound):
    # The magnetometer's windowed NIS (25 fusions, chi2(75) at 1e-6; nav_flags bit 2) and
    # the GNSS one (bit 1). Bounds: the window's first second, twice for the gyro's slower
    # heading drift. No flag before the fault on a consistent navigator.
    r = short_run("paper-2d-moving-real", f"faults=[{fault}]", duration=12.0)
    s = r.scenario
    (sc,) = score_faults(r.log, s.faults, 300.0, 1, False)
    assert r.log.arrays["nav_flags"][r.log.t < 6.0].max() == 0
    assert sc.monitor == "nav_flags" and 0.0 < sc.time_to_detect_s < bound


def test_magnitudes_are_checked_against_the_kind():
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        FaultSpec("motor_degraded", magnitude=1.5)
    with pytest.raises(ValueError, match="rotor index"):
        FaultSpec("motor_failed", motor=4)
    with pytest.raises(ScenarioError, match="navigator"):
        smj.load_scenario("fault-camera-blackout", ['faults.0.kind="gnss_outage"'])


# ------------------------------------------------------------------ injection is clean
@pytest.mark.parametrize(
    "base, fault",
    [
        ("paper-2d-moving", '{kind="motor_degraded", start=6.0, magnitude=0.5}'),
        ("paper-2d-moving", '{kind="camera_frozen", start=6.0, duration=2.0}'),
        ("paper-2d-moving-real", '{kind="gnss_degraded", start=6.0, magnitude=10.0}'),
        ("paper-2d-moving-real", '{kind="imu_stuck", start=6.0, axis=2}'),
        ("paper-2d-moving-real", '{kind="mag_disturbed", start=6.0, magnitude=2e-5}'),
    ],
)
def test_nothing_changes_before_the_fault_starts(short_run, base, fault):
    # The wrappers and monitors are in place from t = 0; until the start every logged
    # sample equals the fault-free run's, bit for bit (the fault's own noise is a stream of
    # its own, spawned after every other). After it, the run differs.
    plain = short_run(base, duration=10.0).log  # one fault-free run per base, shared
    hit = short_run(base, f"faults=[{fault}]", duration=10.0).log
    before = plain.t < 6.0
    assert before.sum() > 100
    for k in ("uav_pos", "uav_vel", "uav_quat", "target_est_pos"):
        assert np.array_equal(plain.arrays[k][before], hit.arrays[k][before]), k
    assert not np.array_equal(plain.arrays["uav_pos"], hit.arrays["uav_pos"])


# ------------------------------------------------------------------ the presets
@pytest.fixture(scope="module")
def preset(short_run):
    """``preset(name) -> (Result, FaultScore)``: the fault preset's whole run and its fault's
    score."""

    def run(name: str):
        r = short_run(name, duration=None)
        s = r.scenario
        crashed = str(getattr(r.status, "value", r.status)) in ("crashed", "diverged")
        (sc,) = score_faults(r.log, s.faults, s.guidance.radius, 1, crashed)
        return r, sc

    return run


@pytest.fixture(scope="module")
def gnss_outage(preset):
    return preset("fault-gnss-outage")


def test_gnss_outage_is_detected_covered_and_survived(gnss_outage):
    r, sc = gnss_outage
    log, t = r.log, r.log.t
    # Seen within 1 s: three 5 Hz fix periods (0.6 s), the 0.2 s latency, a 20 ms log step.
    assert sc.time_to_detect_s is not None and sc.time_to_detect_s <= 0.6 + 0.2 + 0.02 + 1e-6
    out = (t >= 200.0) & (t < 230.0)
    std = np.sqrt(np.diagonal(log.arrays["nav_cov"], axis1=1, axis2=2)[:, :3])
    err = log.arrays["nav_pos"] - log.arrays["uav_pos"]
    # The INS coasts: the reported horizontal std grows (measured 0.71 -> 2.5 m in 30 s)...
    i0, i1 = np.flatnonzero(out)[[0, -1]]
    assert std[i1, 0] > 2.0 * std[i0, 0] and std[i1, 1] > 1.5 * std[i0, 1]
    # ...and covers the error: 3 dof position NEES over the outage, mean within the 99 %
    # band of chi2(3) for one sample (11.3): samples of one run are correlated, so this is a
    # per-sample bound, not the 30-seed ensemble test of docs/sensors-and-navigation.md.
    cov = log.arrays["nav_cov"][out][:, :3, :3]
    e = err[out]
    nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(cov), e)
    # Every sample under chi2(3)'s 99 % point; their mean (3 for a consistent filter) under
    # 4.5: one run's 30 s are ~a few independent errors (the INS error's correlation time
    # is the outage itself), so the mean of one run may sit well above 3 by chance, but an
    # overconfident covariance (the error outgrowing it) would put it far above.
    assert nees.mean() < 3.0 * 1.5 and nees.max() < 11.34
    # The orbit holds within 5 % R during it (measured 0.31 m of R = 300 m).
    assert sc.worst_standoff_error_m < RECOVERY_BAND * 300.0
    assert sc.survived and sc.time_to_recover_s < 1e-6  # within the band all along
    # The fixes come back: the flag clears within a fix period and a log step.
    flags = log.arrays["nav_flags"]
    assert flags[(t > 230.0 + 0.2 + 0.2 + 0.02)].max() == 0


def test_gnss_lost_for_good_holds_then_lands_without_a_crash(preset):
    r, sc = preset("fault-gnss-lost")
    log, t = r.log, r.log.t
    lost = sc.detected_at_s
    assert lost is not None and sc.time_to_detect_s <= 0.6 + 0.2 + 0.02 + 1e-6
    # PX4's order, on the preset's timeouts (10 s, 30 s), to the velocity loop's 20 ms tick.
    assert sc.failsafe_hold_at_s == pytest.approx(lost + 10.0, abs=0.021)
    assert sc.failsafe_land_at_s == pytest.approx(lost + 30.0, abs=0.021)
    # Holding on the INS: from 20 m/s the velocity loop brakes (0.48 m/s left 3 s after the
    # switch, measured); over the hold's last 5 s the true ground speed is the INS drift's
    # and the braking's tail: under 0.2 m/s (measured 0.05 m/s at the end).
    hold = (t > sc.failsafe_land_at_s - 5.0) & (t < sc.failsafe_land_at_s)
    assert np.abs(log.arrays["uav_vel"][hold, :2]).max() < 0.2
    # Landing at 1.5 m/s: never faster than 1.6 m/s down, on the ground before the end,
    # and not a crash (the failsafe may touch the ground).
    land = t > sc.failsafe_land_at_s + 3.0
    assert log.arrays["uav_vel"][land, 2].min() > -1.6
    assert log.arrays["uav_pos"][-1, 2] < 0.3 and sc.survived
    assert str(getattr(r.status, "value", r.status)) != "crashed"


def test_gnss_spoof_is_caught_by_the_ins_consistency_test(preset):
    r, sc = preset("fault-gnss-spoof")
    log, t = r.log, r.log.t
    flags = log.arrays["nav_flags"].astype(int)
    # 0.5 m/s of spoofed drift comes with a 0.5 m/s velocity step: the windowed NIS
    # (10 fixes, 6 dof, gate chi2 at 1e-6) crosses at once (measured 0.12 s); never before.
    assert sc.time_to_detect_s is not None and sc.time_to_detect_s < 1.0
    assert not (flags[t < 200.0] & 2).any()
    # Distrusted from then on: no fix fused, so "lost" follows (3 periods + latency after
    # the last fused fix) and the navigator coasts: its error when the landing starts is
    # the INS drift of ~30 s (measured 3.3 m), not the spoofer's 15 m.
    lost = t[(flags & 1) > 0][0]
    assert lost - sc.detected_at_s < 0.6 + 0.2 + 0.2 + 0.02
    err = np.linalg.norm((log.arrays["nav_pos"] - log.arrays["uav_pos"])[:, :2], axis=1)
    i = int(np.searchsorted(t, sc.failsafe_land_at_s))
    assert err[i] < 0.5 * 0.5 * (sc.failsafe_land_at_s - 200.0)  # half what it would follow
    assert sc.failsafe_hold_at_s == pytest.approx(lost + 10.0, abs=0.021)
    assert sc.survived and log.arrays["uav_pos"][-1, 2] < 0.3


def test_a_slow_spoof_goes_unseen_and_the_docs_say_so(short_run):
    # Below the detection floor (docs/faults.md: 0.1 and 0.2 m/s not seen in 100 s, 0.3
    # m/s in 0.72 s): the navigator follows 0.1 m/s unaware, with no false flag.
    r = short_run("fault-gnss-spoof", "faults.0.magnitude=0.1", duration=240.0)
    s = r.scenario
    (sc,) = score_faults(r.log, s.faults, s.guidance.radius, 1, False)
    assert sc.detected_at_s is None and sc.failsafe_hold_at_s is None
    err = np.linalg.norm((r.log.arrays["nav_pos"] - r.log.arrays["uav_pos"])[-1, :2])
    assert 0.5 * 0.1 * 40.0 < err < 2.0 * 0.1 * 40.0  # it follows the 4 m drift


def test_motor_degraded_is_absorbed(preset):
    r, sc = preset("fault-motor-degraded")
    # Rotor 0 at 60 % for good: the velocity loop's integrators take up the lost thrust and
    # torque; the orbit stays within 5 % R throughout (measured 2.2 m worst) and the run
    # flies to its end. The allocation residual sees it within 1 s (its 0.5 s low-pass
    # reaching the 0.4 N m threshold from ~0.9 N m: 0.5 ln(0.9 / 0.5) = 0.3 s, measured
    # 0.36 s) and names rotor 0 (column value 1 + rotor).
    assert sc.survived
    assert sc.worst_standoff_error_m < RECOVERY_BAND * 300.0
    assert sc.monitor == "motor_fault" and 0.0 < sc.time_to_detect_s < 1.0
    assert r.log.arrays["motor_fault"][-1] == 1.0
    assert r.log.arrays["motor_fault"][r.log.t < 200.0].max() == 0.0


def test_motor_failed_is_recorded_as_the_crash_it_is(preset):
    r, sc = preset("fault-motor-failed")
    # A quadrotor on three rotors cannot hold its attitude (no failsafe yet): from 100 m it
    # falls and hits the ground within ~10 s (free fall from 100 m: 4.5 s; measured 7.5 s).
    assert str(getattr(r.status, "value", r.status)) == "crashed"
    crash_t = float(r.log.t[-1])
    assert 200.0 < crash_t < 215.0
    assert not sc.survived and sc.recovered_at_s is None
    # Seen, and the right rotor named, long before the ground (measured 0.12 s): no
    # failsafe can save a quadrotor on three rotors, so none acts (docs/faults.md).
    assert sc.monitor == "motor_fault" and 0.0 < sc.time_to_detect_s < 0.5
    assert r.log.arrays["motor_fault"][-1] == 1.0
    # Named failed once its lost share of the (filtered) command passes 80 %: flight
    # termination (every motor cut, PX4's COM_ACT_FAIL_ACT 3), measured 0.50 s after the
    # stop; it then falls where it is instead of tumbling away.
    ev = r.log.meta["failsafe_events"]
    assert "terminate: rotor 0 failed" in ev
    t_cut = float(ev.split(" s: terminate")[0].split()[-1])
    assert 200.0 < t_cut < 201.0
    assert np.all(r.log.arrays["rotor_cmd"][r.log.t > t_cut + 0.05] == 0.0)


def test_motor_failure_action_none_keeps_the_motors_and_a_degraded_one_is_never_cut(short_run):
    r = short_run("fault-motor-failed", 'failsafe.motor_failure_action="none"', duration=None)
    assert "terminate" not in r.log.meta.get("failsafe_events", "")
    assert str(getattr(r.status, "value", r.status)) == "crashed"
    # 60 % on rotor 0 is a 40 % loss: flagged, never terminated (fault-motor-degraded).
    r = short_run("fault-motor-degraded", duration=230.0)
    assert r.log.arrays["motor_fault"][-1] == 1.0
    assert "terminate" not in r.log.meta.get("failsafe_events", "")


def test_camera_blackout_coasts_and_reacquires(preset):
    r, sc = preset("fault-camera-blackout")
    t, st = r.log.t, r.log.arrays["track_status"]
    # The filter notices at its first missed frame: coasting within 0.5 s (the track's
    # coasting rule) of the blackout's start.
    assert sc.time_to_detect_s is not None and sc.time_to_detect_s < 0.5
    # 20 s of prediction on the constant-velocity model of a constant-velocity target: the
    # orbit stays within 5 % R (measured 9.1 m worst of R = 300 m)...
    assert sc.worst_standoff_error_m < RECOVERY_BAND * 300.0 and sc.survived
    # ...and the track is back to tracking within 1 s of the end.
    assert np.all(st[(t > 221.0) & (t < 230.0)] == 1)


def test_camera_frozen_is_seen_in_two_frames_and_kept_out(preset):
    r, sc = preset("fault-camera-frozen")
    # The second identical box says "frozen": the first frame after the start (within one
    # camera period) is the one that freezes, the next repeats it; plus a 20 ms log step.
    cam_hz = r.scenario.camera.rate_hz
    assert sc.time_to_detect_s is not None and sc.time_to_detect_s <= 2.0 / cam_hz + 0.02 + 1e-6
    det = r.log.arrays["detections"]
    # The EKF accepted none of the stale boxes (column 5 of detections: accepted).
    during = (det[:, 0] > 200.0 + 2.0 / cam_hz - 1e-6) & (det[:, 0] < 220.0)
    assert during.sum() > 10 * cam_hz and not det[during, 5].any()
    assert sc.worst_standoff_error_m < RECOVERY_BAND * 300.0 and sc.survived
    flags = r.log.arrays["fault_flags"]
    assert flags[(r.log.t > 220.0 + 2.0 / cam_hz)].max() == 0  # fresh boxes clear it


def test_metrics_json_carries_the_scores(tmp_path):
    from standoff_mj.app import cli

    out = tmp_path / "run"
    code = cli.main(["run", "fault-camera-blackout", "--set", "duration=225", "--no-plots",
                     "--out", str(out)])  # fmt: skip
    assert code in (0, 1)
    m = json.loads((out / "metrics.json").read_text())
    (f,) = m["faults"]
    assert f["kind"] == "camera_blackout" and f["end_s"] == 220.0 and f["survived"] is True
    plain = tmp_path / "plain"
    cli.main(["run", "paper-2d-moving", "--set", "duration=2", "--no-plots", "--out", str(plain)])
    assert json.loads((plain / "metrics.json").read_text())["faults"] is None


def test_a_sweep_over_a_fault_scores_each_row(tmp_path):
    # The campaign path: --grid over a fault key; results.csv carries fault 0's score.
    import csv

    from standoff_mj.app import cli

    out = tmp_path / "sweep"
    code = cli.main(["sweep", "fault-camera-blackout", "--set", "duration=210",
                     "--set", "faults.0.start=205.0", "--grid", "faults.0.duration=1,3",
                     "--seeds", "0:1", "--workers", "1", "--out", str(out)])  # fmt: skip
    assert code == 0
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [r["faults.0.duration"] for r in rows] == ["1", "3"]
    for r in rows:
        assert r["fault_survived"] == "true" and float(r["fault_detect_s"]) < 0.5
    # A longer blackout, a larger worst error (the prediction drifts for longer).
    assert float(rows[1]["fault_worst_m"]) >= float(rows[0]["fault_worst_m"])
