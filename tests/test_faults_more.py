"""Faults in flight (issue #27), the second half: the power train's battery, fleet links,
the gimbal, gusts, the target-lost failsafe and the motor monitor's false-alarm check (a
file of its own so that the test runner's workers share the long runs)."""

from __future__ import annotations

import numpy as np
import pytest

import standoff_mj as smj
from standoff_mj.faults.score import RECOVERY_BAND, score_faults
from standoff_mj.faults.spec import FaultSpec


def test_battery_low_warns_returns_and_lands_with_charge_left():
    # To 240 s: on the ground by ~232 s (a landing from 100 m at 1.5 then 0.7 m/s), then
    # the 2 s disarm.
    r = smj.run(smj.load_scenario("fault-battery-low", ["duration=240"]))
    (sc,) = score_faults(r.log, r.scenario.faults, 300.0, 1, False)
    log, t = r.log, r.log.t
    a = log.arrays
    # The pack drops to 12 % at 150 s. The flight controller sees it through its 1 s
    # voltage filter: the estimate falls through the preset's 35 % within 3 filter time
    # constants (measured 1.9 s); return at 30 % and land at 20 % follow (measured 2.5 s and
    # 5.5 s after the drop), in that order.
    assert sc.time_to_detect_s is not None and sc.time_to_detect_s < 3.0
    assert sc.detected_at_s <= sc.failsafe_return_at_s < sc.failsafe_land_at_s < 160.0
    # Landing where it is (the launch point is over 1 km away: too far for the charge left),
    # at PX4's descent rates: 1.5 m/s down, and no faster than that plus the velocity loop's
    # overshoot of a step it takes while braking from 15 m/s (measured peak 1.62 m/s: a
    # fall would pass 1.8 within 0.2 s); touchdown under 1 m/s (0.7 m/s commanded), with
    # charge still in the pack (measured 5.5 %).
    down = t >= sc.failsafe_land_at_s
    assert a["uav_vel"][down, 2].min() > -1.8
    ground = np.flatnonzero(down & (a["uav_pos"][:, 2] < 0.3))
    assert len(ground), "never landed"
    g = ground[0]
    assert a["uav_vel"][g, 2] > -1.0 and a["battery_soc"][g] > 0.03
    assert sc.survived and str(getattr(r.status, "value", r.status)) != "crashed"
    # Disarmed on the ground 2 s later (COM_DISARM_LAND): every rotor at the ESC's idle
    # floor, the pack giving the avionics' 0.6 A and the idle spin (under 2 A in all).
    idle = 108.45  # rad/s: the MJCF's ctrlrange floor (models/quadrotor_rotors.xml)
    np.testing.assert_allclose(a["rotor_speed"][-1], idle, atol=1e-4)  # the log's float32
    assert a["battery_current"][-1] < 2.0
    # The true and the estimated charge are both logged, the estimate above the truth
    # before the drop (PX4's linear voltage model on a LiPo chart: 100 % until 4.05 V).
    before = t < 150.0
    assert np.all(a["battery_soc_est"][before] >= a["battery_soc"][before] - 1e-12)


def test_px4_default_battery_levels_run_this_pack_dry_and_land_hard():
    # The same fault on PX4's defaults (15 / 7 / 5 %): the estimate crosses 5 % with ~4 % of
    # true charge left, the 100 m descent needs ~6 %; the pack is empty ~2 m up and the
    # vehicle falls (measured 5.4 m/s): a crash, recorded as one.
    # The drop at 30 s instead of 150 s (the outcome is the pack's, not the orbit's).
    s = smj.load_scenario("fault-battery-low", ["failsafe.battery_low=0.15",
                                                "failsafe.battery_critical=0.07",
                                                "failsafe.battery_emergency=0.05",
                                                "faults.0.start=30.0"])  # fmt: skip
    r = smj.run(s)
    assert str(getattr(r.status, "value", r.status)) == "crashed"
    assert "while landing" in r.reason
    assert r.log.arrays["battery_soc"][-1] == 0.0


def test_fleet_link_loss_is_noticed_respaced_and_taken_back():
    from standoff_mj.faults.links import SILENT_AFTER_PERIODS

    r = smj.run(smj.load_scenario("fault-fleet-link-loss", ["duration=345"]))
    s, log, t = r.scenario, r.log, r.log.t
    a = log.arrays
    (sc,) = score_faults(log, s.faults, s.guidance.radius, 3, False)
    # Vehicle 1's radio down 200-260 s. Its neighbours notice by message age: 5 broadcasts
    # missed at 10 Hz, plus one period and a log step (measured 0.44 s).
    bound = SILENT_AFTER_PERIODS / s.coop.comm_rate_hz + 1.0 / s.coop.comm_rate_hz + 0.02
    assert sc.monitor == "fleet_silent" and 0.0 < sc.time_to_detect_s <= bound
    assert a["fleet_silent"][t < 200.0].max() == 0  # no false alarm on a clean link
    psi = np.mod(a["fleet_phase"], 2 * np.pi)

    def gap(i, j, when):
        k = np.searchsorted(t, when)
        return np.degrees(np.mod(psi[k, j] - psi[k, i], 2 * np.pi))

    # Without it the two others re-space to 180 deg (the phase loop's slowest mode, k = 4
    # m/s per rad at R = 300 m: ~20 s; measured 178 deg at 259 s); vehicle 1, hearing no
    # one, flies its nominal 20 m/s exactly.
    assert abs(gap(0, 2, 259.0) - 180.0) < 5.0
    during = (t > sc.detected_at_s + 0.1) & (t < 260.0)
    assert np.all(a["fleet_speed"][during, 1] == s.guidance.speed)
    # Heard again, it is taken back: 120 deg gaps within 5 deg by 340 s (measured 118/123
    # at 320 s), and nobody counts a silent neighbour any more.
    for i, j in ((0, 2), (2, 1)):
        assert abs(gap(i, j, 340.0) - 120.0) < 5.0, (i, j, gap(i, j, 340.0))
    assert a["fleet_silent"][t > 261.0].max() == 0
    # Every vehicle stays on its circle throughout (measured 0.25 m worst for vehicle 1).
    assert sc.worst_standoff_error_m < RECOVERY_BAND * s.guidance.radius
    for v in range(3):
        d = np.linalg.norm(a["fleet_pos"][:, v, :2] - a["target_pos"][:, :2], axis=1)
        assert np.abs(d - s.guidance.radius)[(t > 150.0)].max() < RECOVERY_BAND * 300.0


def test_a_degraded_link_is_noticed_and_reproducible():
    # 90 % of vehicle 2's broadcasts lost for 30 s: message ages pass the timeout now and
    # then (silence noticed, then cleared); the run is reproducible bit for bit.
    over = ["duration=60", 'faults=[{kind="link_degraded", vehicle=2, start=30.0, '
            'duration=20.0, magnitude=0.9}]']  # fmt: skip
    a = smj.run(smj.load_scenario("fault-fleet-link-loss", over)).log
    b = smj.run(smj.load_scenario("fault-fleet-link-loss", over)).log
    for k in a.arrays:
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    sil = a.arrays["fleet_silent"]
    fault = (a.t >= 30.0) & (a.t < 50.0)
    # Cleared by the first broadcast after the fault (one period, 0.1 s, and a log step).
    assert sil[fault][:, 0].max() >= 1
    assert sil[a.t < 30.0].max() == 0 and sil[a.t > 50.0 + 0.1 + 0.02].max() == 0


def test_gimbal_stuck_coasts_and_reacquires():
    s = smj.load_scenario("fault-camera-blackout", ['faults.0.kind="gimbal_stuck"'])
    r = smj.run(s)
    (sc,) = score_faults(r.log, s.faults, s.guidance.radius, 1, False)
    # The pan and tilt freeze at 200 s; the vehicle orbits on, the target leaves the 12 deg
    # field of view, the filter coasts (measured 4.3 s after the start on paper-2d-moving:
    # about the time the orbit turns the line of sight by the half field of view, 6 deg at
    # 20 m/s on R = 300 m: 1.6 s, plus the slack of the aim); back to tracking after it.
    assert sc.monitor == "track_status" and 0.0 < sc.time_to_detect_s < 10.0
    g = r.log.arrays["gimbal"]
    frozen = (r.log.t > 200.1) & (r.log.t < s.faults[0].end)
    assert np.all(g[frozen] == g[frozen][0])  # pan and tilt held
    assert sc.survived and sc.time_to_recover_s is not None and sc.time_to_recover_s < 5.0


def test_wind_gust_shape_and_a_gust_past_the_tilt_envelope():
    from standoff_mj.faults.inject import GustFault
    from standoff_mj.world.physics import Simulation, load_model

    f = FaultSpec("wind_gust", start=10.0, duration=4.0, magnitude=-20.0, axis=1)
    g = GustFault(Simulation(load_model()), [f], 50.0)
    # MIL-HDBK-1797's discrete gust: 1-cosine, 0 at both ends, the peak at mid-duration.
    assert np.array_equal(g.gust_w(9.99), np.zeros(3)) and np.array_equal(
        g.gust_w(14.0), np.zeros(3)
    )
    np.testing.assert_allclose(g.gust_w(12.0), (0.0, -20.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(g.gust_w(11.0), (0.0, -10.0, 0.0), atol=1e-12)
    # 25 m/s east over 2 min on paper-2d-moving: flying upwind the 45 deg tilt limit cannot
    # hold 20 m/s against the drag of ~37 m/s of airspeed, so the orbit leaves the 5 % R band
    # (measured 22.7 m worst) and comes back once the gust has passed (measured 0.04 s
    # after its end); the vehicle survives.
    s = smj.load_scenario("paper-2d-moving", ["duration=330", 'faults=[{kind="wind_gust", '
                          'start=200.0, duration=120.0, magnitude=25.0}]'])  # fmt: skip
    r = smj.run(s)
    (sc,) = score_faults(r.log, s.faults, s.guidance.radius, 1, False)
    assert sc.worst_standoff_error_m > RECOVERY_BAND * 300.0 and sc.survived
    assert sc.time_to_recover_s is not None and sc.time_to_recover_s < 5.0
    w = r.log.arrays["wind_est"][(r.log.t > 255) & (r.log.t < 265), 0]
    # The wind observer's estimate peaks at the gust's 25 m/s: at the peak the gust's slope
    # is zero and at its steepest it is only 0.65 m/s per s, so the observer's lag costs
    # little (measured 5e-4 m/s); 0.25 m/s would be a lag of 0.4 s at the steepest slope.
    assert abs(w.max() - 25.0) < 0.25


@pytest.mark.parametrize("action", ["return", "land"])
def test_target_lost_beyond_the_search_budget_returns_or_lands(action):
    # The camera blind for good from 200 s, the search on, a 30 s budget: the filter
    # coasts, the hold ends when the prediction's sigma passes hold_std_m, the search runs
    # 30 s, then the failsafe acts, with its reason in metrics' failsafe_events.
    s = smj.load_scenario("fault-camera-blackout", [
        "faults.0.duration=inf", "search.enabled=true", "failsafe.search_budget_s=30.0",
        f'failsafe.target_lost_action="{action}"', "duration=330"])  # fmt: skip
    r = smj.run(s)
    log, t = r.log, r.log.t
    a = log.arrays
    (sc,) = score_faults(log, s.faults, s.guidance.radius, 1, False)
    search = a["search_phase"] == 2
    t_search = t[np.flatnonzero(search)[0]]
    col = a["search_failsafe"]
    acted = t[np.flatnonzero(col > 0)[0]]
    # 30 s of search on the estimate's clock, to a guidance tick and a log step.
    assert acted == pytest.approx(t_search + 30.0, abs=0.1)
    assert "target lost: searched 30.0 s" in log.meta["failsafe_events"]
    after = t > acted + 10.0
    if action == "return":
        assert sc.failsafe_return_at_s == pytest.approx(acted, abs=0.05)
        home = a["uav_pos"][0, :2]
        to_home = home - a["uav_pos"][after, :2]
        v = a["uav_vel"][after, :2]
        # Flying home at the return speed (5 m/s; the P term only near the point).
        speed = np.linalg.norm(v, axis=1)
        assert np.all(np.abs(speed - 5.0) < 0.3)
        cosang = np.einsum("ij,ij->i", v, to_home) / (speed * np.linalg.norm(to_home, axis=1))
        assert cosang.min() > 0.99
    else:
        assert sc.failsafe_land_at_s == pytest.approx(acted, abs=0.05)
        # Lands where it is: 100 m at 1.5 m/s then 10 m at 0.7 m/s, ~74 s; on the ground
        # and disarmed before 330 s, not a crash.
        assert a["uav_pos"][-1, 2] < 0.3 and sc.survived
        assert "disarmed on the ground" in log.meta["failsafe_events"]
        assert str(getattr(r.status, "value", r.status)) != "crashed"


def test_motor_monitor_raises_no_false_alarm_in_turbulence():
    # Moderate turbulence on the rotor-speed model: the worst fault-free residual measured
    # (0.18 N m; rotor drag and inflow moments are outside the allocation) stays under the
    # 0.4 N m threshold for 300 s. A fault at the very end only brings the monitors in.
    s = smj.load_scenario(
        "paper-2d-moving-turbulent",
        ["duration=300", 'faults=[{kind="camera_blackout", start=299.0, duration=0.5}]'],
    )
    a = smj.run(s).log.arrays
    from standoff_mj.faults.inject import MotorMonitor

    assert a["motor_fault"].max() == 0.0
    assert a["motor_residual"].max() < MotorMonitor.THRESHOLD_NM


def test_a_delayed_link_ages_its_messages_and_past_the_timeout_goes_silent():
    # LinkCoordinator on its own (a recording inner coordinator): vehicle 1's messages
    # delayed 0.2 s are heard 0.2 s old (the others use its position of then); delayed
    # 1.0 s, past the 0.5 s timeout, it counts as silent for its neighbours.
    from standoff_mj.faults.links import LinkCoordinator, LinkState

    class Inner:
        def speeds(self, t, pos, est, active):
            self.seen = (t, [tuple(p) for p in pos], list(active))
            return [20.0] * len(pos)

    for lat, silent in ((0.2, False), (1.0, True)):
        f = FaultSpec("link_degraded", vehicle=1, start=0.0, duration=100.0, magnitude=0.0,
                      latency_s=lat)  # fmt: skip
        inner = Inner()
        c = LinkCoordinator(inner, LinkState([f], 2, np.random.default_rng(0)), 0.5)
        for k in range(31):  # 3 s at 10 Hz; vehicle 1 at x = t
            t = 0.1 * k
            c.speeds(t, [(0.0, 0.0, 0.0), (t, 0.0, 0.0)], [None, None], [True, True])
        assert (c.silent[0] == 1) == silent  # vehicle 0's count of silent neighbours
        if not silent:  # what vehicle 0 last heard of vehicle 1: its position 0.2 s ago
            assert c.heard[1][0] == pytest.approx(3.0 - 0.2, abs=1e-9)
            assert c.heard[1][1][0] == pytest.approx(3.0 - 0.2, abs=1e-9)
    with pytest.raises(ValueError, match="latency_s applies to link_degraded"):
        FaultSpec("link_lost", latency_s=0.1)


def test_a_gust_on_top_of_turbulence_is_in_the_wind_at_every_wind_tick():
    # The wind field rewrites option/wind at 100 Hz; the gust ticked at 50 Hz, so every other
    # 10 ms the vehicle flew without it. Now it ticks at the field's rate: after every wind
    # tick option/wind is the field's wind plus the gust (to the rounding of one sum).
    from standoff_mj.faults.inject import GustFault
    from standoff_mj.sim.build import build_rollout
    from standoff_mj.world.wind import WindField

    fault = 'faults=[{kind="wind_gust", start=1.0, duration=1.5, magnitude=6.0}]'
    s = smj.load_scenario("paper-2d-moving", ["duration=3.0", 'wind.turbulence="light"', fault])
    ro = build_rollout(s)
    wf = next(b for b in ro.world if isinstance(b, WindField))
    gust = next(b for b in ro.world if isinstance(b, GustFault))
    ro.start()
    wind = ro.sim.model.opt.wind
    peak = 0.0
    for _ in range(300):  # 10 ms at a time: each chunk ends after a wind tick
        ro.advance(10)
        peak = max(peak, float(np.abs(gust._applied).max()))
        np.testing.assert_allclose(wind, np.add(wf.wind_w, gust._applied), rtol=0, atol=1e-12)
    assert peak > 5.9  # the gust did blow (6 m/s peak at 1.75 s)
