"""Fleet flights in 6-DOF on the estimates (issue #14 "Must show"); slow: each run flies N
quadrotors for 400-500 s (about N times one run)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import standoff_mj

pytestmark = pytest.mark.slow


def _run(name, *ov):
    return standoff_mj.run(standoff_mj.load_scenario(name, list(ov)))


def _check_fleet(r6, rk, s):
    f, fk = r6.fleet, rk.fleet
    assert r6.status == "ok", r6.reason
    big_r = s.guidance.radius
    # Every vehicle on its own EKF holds the standoff: the 1 % R.
    assert max(f.standoff_rms) <= 0.01 * big_r, f.standoff_rms
    # Orbit-phase spacing over the final 60 s: the 3 deg RMS and 8 deg max.
    assert f.phase_rms_deg <= 3.0 and f.phase_max_deg <= 8.0, (f.phase_rms_deg, f.phase_max_deg)
    # Phase lock (every gap within 5 deg) within 1.5x the kinematic point-mass fleet's.
    assert math.isfinite(fk.lock_time) and f.lock_time <= 1.5 * fk.lock_time, (
        f.lock_time, fk.lock_time)  # fmt: skip
    assert f.min_separation >= s.coop.min_separation
    return f


# N = 3 in make test; N = 2 and 4 (23 s more) in make validate.
_LONG = pytest.mark.validate


@pytest.mark.parametrize("n", [pytest.param(2, marks=_LONG), 3, pytest.param(4, marks=_LONG)])
def test_coop_2d_moving_phase_locks_n_vehicles(n):
    ov = (f"vehicles.count={n}",)
    s = standoff_mj.load_scenario("coop-2d-moving", list(ov))
    r6 = _run("coop-2d-moving", *ov)
    rk = _run("coop-2d-moving", *ov, 'model="kinematic"')
    f = _check_fleet(r6, rk, s)
    print(f"N={n}: lock {f.lock_time:.1f} s (kinematic {rk.fleet.lock_time:.1f} s), phase "
          f"{f.phase_rms_deg:.3f}/{f.phase_max_deg:.3f} deg, standoff {f.standoff_rms}, "
          f"geometric {f.geometric_rms_deg:.1f}/{f.geometric_max_deg:.1f} deg, "
          f"min sep {f.min_separation:.1f} m")  # fmt: skip


def test_coop_3d_phase_locks_three_vehicles_at_their_heights():
    s = standoff_mj.load_scenario("coop-3d")
    r6, rk = _run("coop-3d"), _run("coop-3d", 'model="kinematic"')
    f = _check_fleet(r6, rk, s)
    assert max(f.height_rms) <= 2.0, f.height_rms  # the presets' 2 m height bound
    print(
        f"3-D: lock {f.lock_time:.1f} s (kinematic {rk.fleet.lock_time:.1f} s), "
        f"phase {f.phase_rms_deg:.3f}/{f.phase_max_deg:.3f} deg, height {f.height_rms}"
    )


def test_central_fusion_beats_the_best_single_vehicle_and_survives_message_loss():
    # Smaller than the 20-seed sweep of docs/cooperative.md: 3 seeds, 150 s (the estimate
    # errors are taken from t = 20 s on; the fleet flies the standoff from ~80 s).
    fused, best = [], []
    for seed in range(3):
        r = _run("coop-2d-moving", f"seed={seed}", "duration=150", 'coop.fusion="central"')
        fused.append(r.fleet.fused_rmse)
        best.append(min(r.fleet.estimate_rmse))
    ratio = np.mean(fused) / np.mean(best)
    print(f"central / best single: {ratio:.3f} ({fused} vs {best})")
    assert ratio <= 0.8  # the bound
    r = _run("coop-2d-moving", 'coop.fusion="central"', "coop.loss_probability=0.2")
    assert r.status == "ok", r.reason
    assert r.fleet.phase_rms_deg <= 3.0 and max(r.fleet.standoff_rms) <= 3.0
    assert r.fleet.fused_rmse <= min(r.fleet.estimate_rmse)


def test_a_lost_vehicle_leaves_the_ring_and_the_others_respace():
    r = _run("coop-2d-moving", "vehicles.drop_index=2", "vehicles.drop_time=200")
    f = r.fleet
    assert f.ring == [0, 1]
    # Two vehicles left: half an orbit apart in orbit phase, held like any ring.
    assert f.phase_rms_deg <= 3.0 and f.phase_max_deg <= 8.0, (f.phase_rms_deg, f.phase_max_deg)
    assert math.isfinite(f.lock_time)  # re-locked after the drop (seconds after it)
    psi = r.log.fleet_phase[-1]
    gap = math.degrees((psi[1] - psi[0]) % (2 * math.pi))
    assert abs(abs(gap) - 180.0) <= 8.0
    print(f"re-lock {f.lock_time:.1f} s after the drop, gap {gap:.2f} deg")


def test_a_fleet_in_wind_flies_the_wind_term_and_locks_its_phase_relative_to_the_air():
    """guidance.wind = "observer" in a 5.4 m/s wind: each vehicle flies v0 of airspeed, so
    the phase it traverses uniformly is the one around the target's velocity relative to
    the air (v_t - w); the coordinator spaces that phase on each vehicle's wind estimate and
    the metric (``fleet_phase``) takes it around the true target in the mean wind. The
    spacing holds the issue's 3 deg RMS / 8 deg max over the final 60 s (measured 0.23 deg,
    the observer's noise in the phase), and the logged phase is the air-relative one."""
    from standoff_mj.guidance.coordination import orbit_phase

    sets = ["duration=300", "wind.velocity=[5.0, 2.0, 0.0]", "guidance.wind=observer"]
    s = standoff_mj.load_scenario("coop-2d-moving", sets)
    r = standoff_mj.run(s)
    f = r.fleet
    assert r.status == "ok", r.reason
    assert f.phase_rms_deg <= 3.0 and f.phase_max_deg <= 8.0, (f.phase_rms_deg, f.phase_max_deg)
    assert max(f.standoff_rms) <= 0.01 * s.guidance.radius, f.standoff_rms
    log = r.log
    rel = log.fleet_pos[:, :, :2] - log.target_pos[:, None, :2]
    air = orbit_phase(rel, log.target_vel - np.array([5.0, 2.0, 0.0]), 20.0, 1)
    assert np.array_equal(log.fleet_phase, air)
