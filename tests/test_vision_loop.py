"""The rendered detector in the closed loop (issue #15): a shortened ``lost-and-found`` on
rendered 320x240 frames. Slow (~45-60 s here: one rendered run); the full presets are
``make validate`` (validation/vision.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import standoff_mj
from standoff_mj.app.estimate import estimate_errors
from standoff_mj.guidance.search import SEARCH
from standoff_mj.sim.metrics import compute_metrics
from standoff_mj.sim.track_metrics import accepted_look_alikes, track_losses
from standoff_mj.world.scenes import distractors

pytest.importorskip("standoff_mj.sensing.rendered")

# The preset's target, from x = 200 m (stops under the carport at x = 315 m at ~30 s for 20
# s, drives back west along the street), the UAV on its 200 m circle south of it, so the
# track is up from the first second: in 160 s it loses the target behind buildings, under
# the carport (hidden the whole stop from the orbit: 26 deg elevation, the roof's edge), has
# the oncoming look-alike pass the spot where the target hid (~92 s), reacquires and settles.
SHORT = [
    'camera.detector="rendered"', "ekf.pixel_noise_px=0.6", "ekf.size_noise_px=2.0",
    "target.position=[200.0, 3.0, 0.0]", "target.stop_distance=115.0",
    "uav.position=[200.0, -200.0, 100.0]", "uav.yaw=0.0", "duration=160.0",
]  # fmt: skip
# Half an orbit (2 pi R / V = 63 s at R = 200 m, 20 m/s): the final window over which the
# re-converged orbit is judged; the run is too short for the presets' 60 s.
WINDOW_S = 30.0
# An accepted detection of the target lies within half the car's length (a partly hidden
# car's box centre moves to its visible half: 2.4 m) plus the rendered noise back-projected
# (~1.6 m at 300 m) of its centre; the look-alikes' lanes are >= 6 m from the target's.
MISS_M = 4.0


# 56 s on one core: in make validate (with validation/vision.py's full preset); make test
# keeps the rendered detector's shorter runs (tests/test_vision.py, the 3 s preset flights).
@pytest.mark.slow
@pytest.mark.validate
def test_rendered_lost_and_found_reacquires_after_the_carport_and_converges_again():
    s = standoff_mj.load_scenario("lost-and-found", SHORT)
    r = standoff_mj.run(s)
    log = r.log
    target = s.target.build(None, s.duration)
    # Never a look-alike: every accepted detection is the target's (nearer it than any
    # look-alike, within MISS_M of it).
    bad, worst = accepted_look_alikes(log, target, distractors("street").values(), MISS_M)
    assert bad == 0 and worst <= MISS_M, (bad, worst)
    # The carport: lost before the target stops, visible again only after it drives off,
    # reacquired within 60 s (the bound) of reappearing.
    track = track_losses(log)
    loss = next(x for x in track["losses"] if x["t_lost"] < target.t_stop < x["t_reacquired"])
    assert loss["t_visible"] >= target.t_go, loss  # hidden for the whole stop
    assert loss["time_to_reacquire_s"] <= 60.0, loss
    assert track["all_reacquired"], track
    # While tracking the estimate is on the target: a track on a look-alike would be >= 6 m
    # off (the nearest lane); 2 m is a third of that, twice the accepted detections' p99
    # miss (1.2 m, docs/vision.md).
    est = estimate_errors(log)
    assert est.status_rmse("tracking") < 2.0, est.to_dict()["horizontal_by_status"]
    # Converged again: inside the 5 % band (10 m) over the final half orbit, standoff RMS
    # <= 1.5 % R (the bound for the rendered detector).
    m = compute_metrics(log.t, log.uav_pos, log.target_pos, 200.0, window=WINDOW_S)
    print(f"carport {loss}; look-alikes accepted {bad}, worst miss {worst:.2f} m; EKF "
          f"{est.to_dict()['horizontal_by_status']}; settling {m.settling_time:.1f} s, "
          f"RMS {m.standoff_rms:.3f} m, max {m.standoff_max:.3f} m over the final "
          f"{WINDOW_S:g} s; {len(track['losses'])} losses; wall {r.wall_time:.1f} s")  # fmt: skip
    assert m.converged, m
    assert m.standoff_rms <= 0.015 * 200.0, m
    # It searched with the gimbal scanning during the carport loss.
    inside = (log.t > loss["t_lost"]) & (log.t < loss["t_reacquired"])
    assert np.any(log.search_phase[inside] == SEARCH)
    assert math.isfinite(est.status_rmse("lost"))  # the split is reported
