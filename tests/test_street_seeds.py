"""The street presets on the model detector reacquire their target on seeds that used to
lose it for good (issue #26): between buildings the car is in view for 2-5 s and the scan
finds it partway into that, so the lost track's motion test confirms a chain seen driving
(its fitted speed significantly above ``initiation.min_speed_m_s``) before it spans the
3 s motion window. The 20-seed table is ``make validate`` (validation/street_seeds.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from standoff_mj.estimation.ekf import chi2_ppf
from standoff_mj.estimation.initiation import GatedInitiation

ROOT = Path(__file__).resolve().parent.parent


def _script():
    spec = importlib.util.spec_from_file_location(
        "street_seeds", ROOT / "validation" / "street_seeds.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# Seeds on which, before the sequential motion test, lost-and-found never reacquired after
# the carport (last tracked at 76 s; chains of 2.0-2.6 s in the 4.7 s gaps between
# buildings, then the 200 m gate cap) and occluded-street lost its target at 160 s. Seed 1
# of lost-and-found, which converged before, fails now (seen 1.6 s before the cap): not
# listed; the 20-seed table says so.
FORMERLY_LOST = [("lost-and-found", 3), ("lost-and-found", 4), ("lost-and-found", 7),
                 ("occluded-street", 4)]  # fmt: skip


@pytest.mark.parametrize("preset, seed", FORMERLY_LOST)
def test_the_street_target_is_reacquired_and_no_look_alike_taken(preset, seed):
    o = _script().one((preset, seed))
    assert o["ok"], o
    assert o["look_alikes"] == 0 and o["all_reacquired"], o


def test_a_parked_chain_is_not_taken_for_driving():
    """_moving: a chain at rest, slower than min_speed or faster than max_speed is not seen driving
    however long; one at the target's 4 m/s is within 2 s of frames (25 Hz, 2 m of noise
    per axis: the fit's velocity 1-sigma 0.49 m/s, the test's margin 3.4 sigma; it also
    resolves the 1-6 m/s speed range from ~1.5 s on)."""
    import math

    import numpy as np

    from standoff_mj.estimation.ekf import EKFParams, TargetEKF
    from standoff_mj.estimation.initiation_params import InitiationParams
    from standoff_mj.sensing.camera import CameraIntrinsics

    intr = CameraIntrinsics(640, 480, math.radians(12.0))
    g = GatedInitiation(TargetEKF(EKFParams(), intr, 0.75, (0.0, 0.0, 0.0)),
                        InitiationParams(enabled=True))  # fmt: skip
    assert g._gate == chi2_ppf(g.params.gate_probability, 2)
    rng = np.random.default_rng(0)
    s_m = g.params.consistency_m
    for speed, want in ((0.0, False), (0.5, False), (4.0, True), (8.0, False)):
        for n in (10, 50, 75):  # 0.4, 2 and 3 s of frames
            t = np.arange(n) * 0.04
            pts = [(f, ti, speed * ti + rng.normal(0, s_m), 3.0 + rng.normal(0, s_m))
                   for f, ti in enumerate(t)]  # fmt: skip
            chain = [(f, ti, x, y, 1) for f, ti, x, y in pts[:-1]]
            g._frame = pts[-1][0]  # the newest candidate is this frame's
            got = g._moving(chain, pts[-1][2:], pts[-1][1])
            if want and n < 50:
                continue  # too short to tell at 2 m of noise: either answer is allowed
            assert got == want, (speed, n, got)
    # The same noise-free 4 m/s chain over 3 s, once unbroken (driving) and once with 11
    # frames missed in the middle (M-of-N allows 5 + 1): across the gap it may hold two
    # cars, not this shortcut's to decide, however clearly it moves.
    for gap, want in ((0, True), (11, False)):
        frames = [f if f < 40 else f + gap for f in range(76)]
        chain = [(f, 0.04 * f, 4.0 * 0.04 * f, 3.0, 1) for f in frames[:-1]]
        g._frame = frames[-1]
        z_t = 0.04 * frames[-1]
        assert g._moving(chain, (4.0 * z_t, 3.0), z_t) is want, gap


def test_a_target_faster_than_its_class_is_named_at_load(scenario):
    from standoff_mj.config.scenario import ScenarioWarning

    with pytest.warns(ScenarioWarning, match=r"target: it reaches 8 m/s, faster than initiation"):
        scenario("occluded-street", "target.velocity=[8.0, 0.0, 0.0]")
    with pytest.warns(ScenarioWarning, match=r"faster than search\.grow_m_s = 4\.0"):
        scenario("occluded-street", "target.velocity=[8.0, 0.0, 0.0]",
                 "initiation.max_speed_m_s=10.0")  # fmt: skip


def test_an_8_m_s_target_is_found_and_kept_with_its_speed_figures_raised(scenario):
    # The vision audit's 8 m/s car (model detector): with the search region growing at the
    # default 4 m/s, seed 1 found the target only at 110 s, on a look-alike driving the
    # other way, and kept it (3.9 km off at the end); with both speed figures at 10 m/s (what
    # the load-time warning asks) it is tracked from 4.5 s and to the end.
    import numpy as np

    import standoff_mj

    s = scenario("occluded-street", "target.velocity=[8.0, 0.0, 0.0]",
                 "initiation.max_speed_m_s=10.0", "search.grow_m_s=10.0", "seed=1")  # fmt: skip
    log = standoff_mj.run(s).log
    t, st = np.asarray(log.t), np.asarray(log.track_status)
    e = np.hypot(*(np.asarray(log.target_est_pos)[:, :2] - np.asarray(log.target_pos)[:, :2]).T)
    assert t[st == 1][0] < 10.0
    final = t >= t[-1] - 60.0
    # On the target at the end: tracking in 90 % of the final minute, within 4 m (the
    # look-alikes' lanes are >= 6 m away).
    assert np.mean(st[final] == 1) >= 0.9 and np.sqrt(np.mean(e[final] ** 2)) <= 4.0


def test_the_geometry_sweep_varies_the_street_the_starts_and_the_traffic():
    """``--geometry``: seed k's overrides load, the same k gives the same ones, and two seeds
    differ in the drawn buildings, the target's start and speed, the vehicle's start and the
    oncoming car; lost-and-found still stops under the carport (x = 315 m)."""
    from standoff_mj.config import scenario as sc

    mod = _script()
    seen = set()
    for k in range(4):
        for preset in mod.RUNS:
            sets = mod.geometry(preset, k)
            assert sets == mod.geometry(preset, k)
            s = sc.apply_overrides(sc.load(preset), sets)
            assert s.world.street.seed == k and len(s.traffic) == 1
            m = s.target.motion
            if preset == "lost-and-found":
                assert m.position[0] + m.stop_distance == pytest.approx(315.0)
                speed = m.speed
            else:
                speed = m.velocity[0]
            assert 3.0 <= speed <= 5.5 and -40.0 <= m.position[0] <= 40.0
            u = s.uav.position
            assert 400.0 <= ((u[0] - m.position[0]) ** 2 + (u[1] - 3.0) ** 2) ** 0.5 <= 700.0
            seen.add((preset, m.position[0], u[0], s.traffic[0].position[0]))
    assert len(seen) == 8  # every seed its own starts and traffic
