"""Fleet views: the overview draws every vehicle's trail and marker; chase and onboard
follow the chosen vehicle."""

import numpy as np
import pytest

from standoff_mj.config import scenario as sc
from standoff_mj.sim.rollout import run
from standoff_mj.viz.render import fleet as fv


@pytest.fixture(scope="module")
def fleet_log():
    s = sc.apply_overrides(sc.load("coop-2d-moving"), ["duration=12.0"])
    return run(s).log


def test_vehicle_log_follows_the_chosen_vehicle(fleet_log):
    log = fleet_log
    n = fv.vehicle_count(log)
    assert n == 3
    assert fv.vehicle_log(log, 0) is log
    v2 = fv.vehicle_log(log, 2)
    assert np.array_equal(v2.uav_pos, log.fleet_pos[:, 2]) and v2.meta["vehicle"] == 2
    # Its own attitude, rates, commands and gimbal (the fleet-native columns), bit for bit.
    for name, col in (("uav_quat", "fleet_quat"), ("uav_rate", "fleet_rate"),
                      ("rotor_cmd", "fleet_rotor_cmd"), ("gimbal", "fleet_gimbal")):  # fmt: skip
        assert np.array_equal(v2.arrays[name], log.arrays[col][:, 2]), name
    # Vehicle 0's stacked row is its own column: the same attitude the chase view flies.
    assert np.array_equal(log.fleet_quat[:, 0], log.uav_quat)
    assert not np.array_equal(v2.uav_quat, log.uav_quat)
    # Its own detections (fleet_detections' rows of vehicle 2), no camera pose logged.
    rows = log.fleet_detections[:, 0] == 2
    assert rows.sum() > 10 and np.array_equal(v2.detections, log.fleet_detections[rows, 1:])
    assert np.array_equal(v2.det_ground, log.fleet_det_ground[rows])
    assert v2.det_cam_pos.shape == (rows.sum(), 3) and np.isnan(v2.det_cam_pos).all()
    with pytest.raises(ValueError, match=r"vehicle must be an int in \[0, 3\), got 3"):
        fv.vehicle_log(log, 3)


def test_vehicle_log_of_an_older_fleet_log_faces_its_velocity(fleet_log):
    """A log from before fleet_quat / fleet_gimbal / fleet_detections: level, facing its
    velocity, NaN gimbal (the onboard view looks at the target), no detections."""
    from standoff_mj.sim.log import Log

    old = {k: v for k, v in fleet_log.arrays.items() if k not in (
        "fleet_quat", "fleet_rate", "fleet_gimbal", "fleet_rotor_cmd", "fleet_detections",
        "fleet_det_ground")}  # fmt: skip
    log = Log(old, dict(fleet_log.meta))
    v2 = fv.vehicle_log(log, 2)
    yaw = 2.0 * np.arctan2(v2.uav_quat[:, 3], v2.uav_quat[:, 0])
    heading = np.arctan2(log.fleet_vel[:, 2, 1], log.fleet_vel[:, 2, 0])
    assert np.allclose(np.angle(np.exp(1j * (yaw - heading))), 0.0, atol=1e-12)
    assert np.isnan(v2.gimbal).all() and len(v2.detections) == 0


@pytest.mark.slow
def test_overview_draws_every_vehicle_and_chase_follows_the_chosen(fleet_log):
    from standoff_mj.viz.render.views import LogRenderer

    log = fleet_log
    i = len(log) - 1
    for k in (0, 2):
        with LogRenderer(fv.vehicle_log(log, k), quality="fast") as lr:
            lr.render_view(i, "overview", 320, 240)
            # Markers (spheres) for the two other vehicles beside the followed one's.
            others = lr.decorations._others
            assert sorted(others) == sorted(set(range(3)) - {k})
            cam = lr.chase_camera(i)
            # The chase camera looks at the followed vehicle (within its look-ahead).
            d = np.linalg.norm(np.asarray(cam.lookat) - log.fleet_pos[i, k])
            assert d < 20.0, (k, d)
            img = lr.render_view(i, "overview", 320, 240, overlay=False)
            for j in others:
                if j == 0:
                    continue  # vehicle 0 is drawn in the views' own colour
                col = np.asarray(fv.FLEET_RGB[(j - 1) % len(fv.FLEET_RGB)]) * 255
                close = np.abs(img.astype(float) - col).max(axis=-1) < 40
                assert close.sum() > 0, f"vehicle {j}'s marker/trail not seen (following {k})"
