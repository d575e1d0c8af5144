"""The street scored on its own (world/scenes.py building_footprints; sim/track_metrics.py
among_buildings, street_section): the section read from the world's MJCF, and its figures
on a made-up log whose answers are known."""

from types import SimpleNamespace

import mujoco
import numpy as np

from standoff_mj.sim.track_metrics import among_buildings, street_section
from standoff_mj.world.scenes import building_footprints, models_dir


def test_the_street_section_is_read_from_the_mjcf():
    m = mujoco.MjModel.from_xml_path(str(models_dir() / "street.xml"))
    foot = building_footprints(m)
    # 24 buildings (40 x 18 m), the carport's roof and wall (30 m long) and its four posts,
    # nothing else: the ground, the road and the kerbs are below a car's roof.
    assert len(foot) == 30, len(foot)
    big = foot[(foot[:, 1] - foot[:, 0]) >= 30.0]
    assert len(big) == 26, len(big)
    assert big[:, 0].min() == 0.0 and big[:, 1].max() == 787.0  # bn00's west, bs11's east
    pts = np.array([[400.0, 0.0], [790.0, 0.0], [803.0, 0.0], [900.0, 0.0], [400.0, 40.0],
                    [-10.0, 0.0], [-16.0, 0.0]])  # fmt: skip
    # On the road between the facades (9 m), past the last building (9.5 m and 18.4 m from
    # its corner), far out, 13 m north of the north row, 13.5 / 18.4 m from the first one's
    # corner.
    np.testing.assert_array_equal(among_buildings(pts, foot),
                                  [True, True, False, False, True, True, False])  # fmt: skip
    assert not among_buildings(pts, np.zeros((0, 4))).any()


def test_street_section_figures_on_a_known_log():
    # 100 s at 10 Hz; the target at 5 m/s along the road from x = -200 m, 9 m from the one
    # building's side: among the buildings (15 m: x from -12 m, sqrt(15^2 - 9^2)) from
    # t = 37.6 s to the end. Tracking in every other sample; the
    # vehicle at R + 3 m from the target, inside the +-5 % ring (R = 100) from t = 50 s,
    # outside before; the estimate 2 m east of the truth.
    t = np.arange(0.0, 100.0, 0.1)
    tp = np.column_stack([-200.0 + 5.0 * t, np.zeros_like(t), np.zeros_like(t)])
    off = np.where(t >= 50.0, 103.0, 130.0)
    log = SimpleNamespace(
        t=t, target_pos=tp, target_est_pos=tp + (2.0, 0.0, 0.0),
        track_status=np.where(np.arange(len(t)) % 2 == 0, 1.0, 2.0),
        uav_pos=tp + np.column_stack([np.zeros_like(t), off, np.full_like(t, 100.0)]),
        target_los=(t >= 70.0).astype(float),
    )  # fmt: skip
    foot = np.array([[0.0, 787.0, 9.0, 27.0]])
    s = street_section(log, foot, 100.0)
    assert abs(s["street_start_s"] - 37.6) < 0.11 and s["street_end_s"] == t[-1]
    assert abs(s["street_s"] - 62.4) < 0.11
    assert abs(s["street_tracked_fraction"] - 0.5) < 0.01
    assert s["street_held_fraction"] == 1.0  # the other half coasting
    assert abs(s["street_visible_fraction"] - 30.0 / 62.4) < 0.01  # clear from 70 s
    assert abs(s["street_estimate_rms_m"] - 2.0) < 1e-9
    assert abs(s["street_standoff_rms_m"] - 3.0) < 1e-9  # only the ring part, from 50 s
    assert s["street_standoff_samples"] == 500
