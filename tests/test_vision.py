"""The rendered camera: detections against the analytic projection and the segmentation
oracle, occlusion in both detectors, the street scene, bad input. Renders are few and small
(llvmpipe, 2 shared cores)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from standoff_mj.app import cli
from standoff_mj.config import scenario as sc
from standoff_mj.sensing.camera import Camera, CameraIntrinsics, CameraParams
from standoff_mj.sensing.occlusion import LineOfSight
from standoff_mj.world.physics import Simulation, load_model, models_dir

pytest.importorskip("scipy")
rendered = pytest.importorskip("standoff_mj.sensing.rendered")

CENTER = (0.0, 0.0, 0.75)  # target_center of a target at the origin [m]


def _cam(sim, detector="rendered", w=640, h=480, los=None):
    intr = CameraIntrinsics.from_model(sim.model)
    mount = tuple(float(v) for v in sim.model.cam_pos[sim.camera_id])
    p = CameraParams(detector=detector, render_width=w, render_height=h, pixel_noise_px=0.0,
                     size_noise_px=0.0, miss_probability=0.0)  # fmt: skip
    rng = np.random.default_rng(0)
    if detector == "rendered":
        return rendered.RenderedCamera(intr, p, mount, sim.target_radius, rng, sim.model, sim.data)
    return Camera(intr, p, mount, sim.target_radius, rng, line_of_sight=los)


def _look(sim, cam, uav, yaw_deg, aim=CENTER):
    sim.reset(uav)
    sim.set_target((0.0, 0.0, 0.0), math.radians(yaw_deg))
    mujoco.mj_forward(sim.model, sim.data)  # geom poses for mj_ray (the loop's last step)
    cam.reset()
    return cam.capture(0.0, sim.state(), aim, CENTER)


# Horizontal ranges up to the paper presets' standoff (300 m) at their 100 m altitude; yaws
# relative to the line of sight from end-on to side-on; the aim 3 m off the target (an
# estimate's error) so the car is not on the image centre.
POSES = [(r, az, yaw) for r in (100.0, 200.0, 300.0) for az, yaw in ((0.3, 0.0), (2.0, 60.0),
                                                                   (4.0, 150.0))]  # fmt: skip
# Bound on the centre: 1 px at the standoff ranges (200-300 m); closer, a pixel is < 5 cm and
# the silhouette's yaw ambiguity (the cabin sits 0.3 m aft: +-0.15 m after averaging the
# mates) dominates, so the bound there is 0.15 m at the target's image scale + 0.5 px.


def test_rendered_detections_match_the_projection_and_the_oracle():
    sim = Simulation(load_model())
    cam = _cam(sim)
    intr = cam.intrinsics
    try:
        for r, az, yaw in POSES:
            uav = (r * math.cos(az), r * math.sin(az), 100.0)
            det = _look(sim, cam, uav, yaw, aim=(3.0, -2.0, 0.75))
            assert det is not None and not det.is_outlier, (r, az, yaw)
            u, v, depth = intr.project(CENTER, det.cam_pos_w, det.R_wc)
            s_true = 2.0 * intr.f_px * sim.target_radius / math.dist(det.cam_pos_w, CENTER)
            # 1 px: the bounding box is quantised to whole pixels (+-0.5 px per edge) and the
            # cabin's offset is ambiguous (above); measured worst 0.92 px beyond 200 m.
            k = intr.f_px / depth  # [px/m]
            bound = 1.0 if r >= 200.0 else 0.15 * k + 0.5
            assert math.hypot(det.u_px - u, det.v_px - v) <= bound, (r, az, yaw, det, u, v)
            # 15 %: +-1 px on a box 16 px high at 316 m slant range (measured worst 11 %).
            assert abs(det.size_px / s_true - 1.0) <= 0.15, (r, az, yaw, det.size_px, s_true)
            # Oracle: the blob's box is the target geoms' pixels in MuJoCo's segmentation.
            seg = cam.frames.segmentation(det.cam_pos_w, det.R_wc)
            tb = sim.model.body("target").id
            ids = np.flatnonzero(sim.model.geom_bodyid == tb)
            wheels = [sim.model.geom(f"target_wheel_{k}").id for k in ("fl", "fr", "rl", "rr")]
            car = np.isin(seg[..., 0], np.setdiff1d(ids, wheels)) & (
                seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
            )
            ys, xs = np.nonzero(car)
            b = cam.last_blob
            # Across, the blob is the car without its tyres (+-1 px of colour blending at the
            # edges); every paint pixel the detector took is a car pixel (1 px of blending).
            assert abs((xs.max() + 1 - xs.min()) - b.width_px) <= 1.0
            img = cam.frames.render(det.cam_pos_w, det.R_wc)
            paint, _ = cam.detector.masks(img)
            near_car = ndimage.binary_dilation(car, np.ones((3, 3), bool))
            assert paint.any() and not (paint & ~near_car).any()
    finally:
        cam.close()


def _walled_model(with_wall: bool):
    from dm_control import mjcf

    scene = mjcf.from_path(str(models_dir() / "scene.xml"))
    if with_wall:  # 150 m from the target, between it and a camera at (300, 0, 100): 60 m up
        wall = dict(type="box", pos=[150, 0, 30], size=[1, 40, 30], rgba=[0.6, 0.6, 0.6, 1])
        scene.worldbody.add("geom", name="wall", contype=0, conaffinity=0, **wall)
    return mujoco.MjModel.from_xml_string(scene.to_xml_string(), assets=scene.get_assets())


@pytest.mark.parametrize("detector", ["model", "rendered"])
def test_a_wall_between_camera_and_target_stops_detections(detector):
    found = {}
    for wall in (False, True):
        sim = Simulation(_walled_model(wall))
        los = LineOfSight(sim.model, sim.data) if detector == "model" else None
        cam = _cam(sim, detector, 320, 240, los=los)
        try:
            found[wall] = _look(sim, cam, (300.0, 0.0, 100.0), 30.0)
        finally:
            if detector == "rendered":
                cam.close()
    assert found[False] is not None and found[True] is None


def test_line_of_sight_is_clear_in_the_open_and_hidden_behind_a_building():
    sim = Simulation(load_model(models_dir() / "street.xml"))
    los = LineOfSight(sim.model, sim.data)
    sim.reset((20.0, 150.0, 100.0))
    sim.set_target((20.0, 3.0, 0.0), 0.0)  # in front of building bn00 (x 0-40, y 9-27)
    mujoco.mj_forward(sim.model, sim.data)
    assert not los((20.0, 150.0, 99.94), (20.0, 3.0, 0.75))  # from the north: the roof
    # From the south at x = 60: the ray crosses bs00 (x 32-72, y -27..-9, 22 m) 8.5 m up.
    assert not los((60.0, -150.0, 100.0), (60.0, 3.0, 0.75))
    assert los((400.0, 3.0, 100.0), (20.0, 3.0, 0.75))  # along the street: clear


def test_street_distractors_move_with_the_target():
    from standoff_mj.world.scenes import distractors, load_scene

    sim = Simulation(load_scene("street"), movers=distractors("street"))
    sim.reset()
    sim.data.time = 10.0
    sim.set_target((0.0, 0.0, 0.0), 0.0)
    mid = sim.model.body("distractor0").mocapid[0]
    np.testing.assert_allclose(sim.data.mocap_pos[mid], (820.0, -3.0, 0.0))


def test_scenario_keys_round_trip_and_bad_values_name_the_key(scenario):
    s = scenario("paper-2d-moving")
    s2 = sc.apply_overrides(s, ['camera.detector="rendered"', "camera.render_width=640",
                                'world.scene="street"'])  # fmt: skip
    assert sc.parse_toml(sc.to_toml(s2)) == s2
    assert s2.camera.detector == "rendered" and s2.world.scene == "street"
    for bad, key in (
        ("camera.render_width=0", "render_width"),
        ('camera.detector="sonar"', "detector.*sonar"),
        ('world.scene="moon"', "world.scene"),
    ):
        with pytest.raises(sc.ScenarioError, match=key):
            sc.apply_overrides(s, [bad])


@pytest.mark.parametrize(
    ("extra", "key"),
    [(["--set", "camera.render_height=0"], "render_height"),
     (["--set", 'camera.detector="lidar"'], "lidar")],
)  # fmt: skip
def test_bad_vision_input_exits_2(tmp_path, capsys, extra, key):
    out = tmp_path / "out"
    assert cli.main(["run", "paper-2d-moving", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and not out.exists()


def test_rendered_detector_without_gl_exits_2_with_the_backend_message(tmp_path):
    # A fresh process whose MuJoCo must use GLFW with no display: no GL context here.
    env = dict(os.environ, MUJOCO_GL="glfw", DISPLAY="", WAYLAND_DISPLAY="")
    env.pop("PYOPENGL_PLATFORM", None)
    out = tmp_path / "out"
    p = subprocess.run(
        [sys.executable, "-m", "standoff_mj", "run", "paper-2d-moving", "--set",
         'camera.detector="rendered"', "--out", str(out)],
        env=env, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert p.returncode == 2, p.stderr[-2000:]
    assert "MuJoCo cannot render with MUJOCO_GL=glfw" in p.stderr
    assert not out.exists()


def test_occluded_street_model_detector_converges_through_the_occlusions(short_run):
    from standoff_mj.app.outputs import estimate_errors

    r = short_run("occluded-street", duration=None)  # test_search.py asks for it too
    log = r.log
    assert r.status == "ok", r.reason
    assert r.metrics.standoff_rms <= 0.01 * 200.0  # the presets' bound: 1 % R
    # The buildings hide it: coasting (gated prediction) for a good part of the run.
    coasting = float(np.mean(log.track_status == 2))
    assert 0.1 < coasting < 0.8, coasting
    assert estimate_errors(log).position_rmse < 10.0


def test_videos_of_a_street_run_render_the_street_with_its_look_alikes_moving(short_run):
    """The log names its scene (meta "scene"); LogRenderer loads it (not models/scene.xml)
    and moves the look-alikes on their profiles at each sample's time."""
    from standoff_mj.viz import render
    from standoff_mj.world.scenes import distractors, load_scene

    r = short_run("occluded-street", duration=4.0)
    assert r.log.meta["scene"] == "street"
    street = load_scene("street")
    with render.LogRenderer(r.log, quality="fast") as lr:
        assert lr.model.ngeom == street.ngeom  # buildings, street, carport, look-alikes
        i = len(r.log) - 1
        lr.prepare(i, "overview", 160, 120)
        for name, motion in distractors("street").items():
            mid = lr.model.body_mocapid[lr.model.body(name).id]
            want = motion.state(float(r.log.t[i])).position_w
            # Set from the same profile at the same time: equal to float precision.
            np.testing.assert_allclose(lr.data.mocap_pos[mid], want, atol=1e-9)
    # A default-scene log still renders the default scene.
    d = short_run("paper-2d-static", duration=1.0)
    with render.LogRenderer(d.log, quality="fast") as lr:
        assert lr.model.ngeom == load_scene("default").ngeom < street.ngeom


def test_white_and_bright_roofs_are_not_glass():
    """#26: ``masks`` squared channel differences in int16, which wrap past 181: white
    (255, 255, 255) and a sunlit concrete roof read as the car's dark glass (306 k false
    glass pixels over 120 views). In int32 no bright pixel is near the glass colour."""
    from standoff_mj.sensing.detector import BlobDetector, BlobParams, CarModel
    from standoff_mj.world.physics import load_model

    car = CarModel.from_model(load_model())
    det = BlobDetector(BlobParams(), car)
    glass = np.round(np.asarray(car.glass_rgb) * 255.0).astype(np.uint8)
    img = np.zeros((4, 4, 3), np.uint8)
    img[0] = (255, 255, 255)  # white
    img[1] = (214, 209, 199)  # concrete in the sun (material concrete 0.72 0.70 0.66, lit)
    img[2] = (250, 250, 20)  # saturated yellow
    img[3] = glass  # the glass colour itself
    _, silhouette = det.masks(img)
    assert not silhouette[:3].any(), silhouette[:3]
    assert silhouette[3].all()  # the glass itself still is


def test_a_box_too_large_for_a_car_on_the_ground_is_refused():
    # A box on the ray to a car 316 m away (paper-2d-moving's standoff) is ~35 px (model
    # pixels) across; the learned finder's worst false alarm in noise-blur/terracotta was 281
    # px there (a facade, 52 m off). max_box_ratio = 2: a van of 1.35x and the finder's
    # +8 % size bias pass, 2.5x does not.
    from standoff_mj.sensing.detector import Blob

    sim = Simulation(load_model())
    cam = _cam(sim, w=320, h=240)
    try:
        det = _look(sim, cam, (300.0, 0.0, 100.0), 30.0, aim=CENTER)
        assert det is not None
        ri, mi = cam.render_intrinsics, cam.intrinsics
        s_true = 2.0 * mi.f_px * sim.target_radius / math.dist(det.cam_pos_w, CENTER)
        k = ri.f_px / mi.f_px  # model px -> render px
        u, v, _ = mi.project(CENTER, det.cam_pos_w, det.R_wc)
        ur, vr = ri.cx + (u - mi.cx) * k, ri.cy + (v - mi.cy) * k

        def box(ratio):
            b = Blob(ur, vr, ratio * s_true * k, 1.0, 1.0, 1, 0.0, 1, ur, vr)
            return cam._box(0.0, det.cam_pos_w, det.R_wc, CENTER, b)

        assert box(1.0) is not None and box(1.9) is not None
        n = cam.n_oversize
        assert box(2.5) is None and cam.n_oversize == n + 1
    finally:
        cam.close()
