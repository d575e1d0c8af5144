"""The learned car finder (``camera.finder = "learned"``): its targets and decoding agree,
the shipped weights find cars on held-out frames and on paints the colour finder cannot see,
bad input names its key, the training command runs end to end (where torch is installed)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from standoff_mj.app import cli
from standoff_mj.config import scenario as sc
from standoff_mj.sensing import learned, train_detector
from standoff_mj.sensing.camera import CameraIntrinsics, CameraParams
from standoff_mj.sensing.car_frames import labelled_frames
from standoff_mj.sensing.detector import CarModel
from standoff_mj.world.physics import Simulation, load_model

pytest.importorskip("onnxruntime")
rendered = pytest.importorskip("standoff_mj.sensing.rendered")


def test_training_targets_decode_back_to_their_boxes():
    boxes = np.array([[10.3, 20.7, 42.1, 37.9], [70.0, 5.0, 80.5, 11.0], [3.0, 90.0, 7.0, 96.0]],
                     np.float32)  # fmt: skip
    heat, reg, mask = train_detector.targets(boxes, 112, 112)
    assert mask.sum() == 3 and heat.max() == 1.0
    maps = np.zeros((5, 28, 28), np.float32)
    maps[0] = np.where(heat == 1.0, 10.0, -10.0)  # the net's logit at a perfect fit
    maps[1:] = reg
    out = learned.decode(maps, 0.5)
    got = sorted((round(b[0] - b[2] / 2, 3), round(b[1] - b[3] / 2, 3), round(b[0] + b[2] / 2, 3),
                  round(b[1] + b[3] / 2, 3)) for b in out)  # fmt: skip
    # float32 targets: 1e-3 px is rounding of the stored offsets and logs, nothing more.
    np.testing.assert_allclose(got, sorted(map(tuple, boxes.tolist())), atol=1e-3)


def test_a_box_inside_a_stronger_one_is_the_same_car():
    maps = np.full((5, 20, 20), -10.0, np.float32)
    maps[1:3] = 0.0  # on the cells' corners
    maps[3:] = math.log(6.0)  # 24 px boxes
    maps[0, 10, 10], maps[0, 10, 13] = 3.0, 2.0  # 12 px apart: inside the first's box
    maps[0, 2, 2] = 1.0  # a car of its own
    out = learned.decode(maps, 0.5)
    assert [(round(b[0]), round(b[1])) for b in out] == [(40, 40), (8, 8)]


@pytest.mark.slow
def test_shipped_weights_find_cars_on_frames_the_training_never_saw():
    # Seed 11: other scenes, paints, palettes and image models than training's seed 0.
    frames = labelled_frames(np.random.default_rng(11), 4, 15)
    det = learned.LearnedDetector(CarModel.from_model(load_model()))
    tp = fp = n = 0
    for img, boxes, ign in zip(frames.images, frames.boxes, frames.ignore, strict=True):
        n += len(boxes)
        used = set()
        for b in det.detect_all(img, -0.5):
            p = (b.box_u_px - b.width_px / 2, b.box_v_px - b.height_px / 2,
                 b.box_u_px + b.width_px / 2, b.box_v_px + b.height_px / 2)  # fmt: skip
            o = [(learned.box_iou(p, g), i) for i, g in enumerate(boxes) if i not in used]
            best = max(o, default=(0.0, -1))
            if best[0] >= 0.5:
                tp += 1
                used.add(best[1])
            elif not any(g[0] - 2 <= b.box_u_px <= g[2] + 2 and g[1] - 2 <= b.box_v_px <= g[3] + 2
                         for g in ign):  # fmt: skip
                fp += 1  # (on a car of under 10 visible pixels: unlabelled, neither way)
    prec, rec = tp / max(tp + fp, 1), tp / max(n, 1)
    # Measured on 1000 held-out frames (validation/learned_detector.py, seed 1, 950 cars):
    # precision 0.947, recall 0.904. Bounds: 3 binomial standard errors below each at this
    # sample's size (47 cars: ~0.10 and ~0.13).
    assert n >= 30, n
    print(f"precision {prec:.3f} ({tp} / {tp + fp}), recall {rec:.3f} ({tp} / {n})")
    assert prec >= 0.947 - 3 * math.sqrt(0.947 * 0.053 / max(tp + fp, 1)), (prec, tp, fp)
    assert rec >= 0.904 - 3 * math.sqrt(0.904 * 0.096 / n), (rec, tp, n)


@pytest.mark.slow
def test_a_blue_car_is_found_where_the_colour_finder_sees_nothing():
    sim = Simulation(load_model())
    intr = CameraIntrinsics.from_model(sim.model)
    mount = tuple(float(v) for v in sim.model.cam_pos[sim.camera_id])
    cams = {}
    for finder in ("colour", "learned"):
        p = CameraParams(detector="rendered", finder=finder, render_width=320,
                         render_height=240)  # fmt: skip
        c = rendered.RenderedCamera(intr, p, mount, sim.target_radius, np.random.default_rng(0),
                                    sim.model, sim.data)  # fmt: skip
        paint = c.frames.model.material("car_paint").id
        c.frames.model.mat_rgba[paint, :3] = (0.1, 0.25, 0.8)  # repainted blue
        cams[finder] = c
    centre = (0.0, 0.0, 0.75)
    try:
        for r, az, yaw in ((150.0, 0.3, 0.0), (200.0, 2.0, 60.0), (260.0, 4.0, 150.0)):
            sim.reset((r * math.cos(az), r * math.sin(az), 100.0))
            sim.set_target((0.0, 0.0, 0.0), math.radians(yaw))
            mujoco.mj_forward(sim.model, sim.data)
            dets = {}
            for finder, c in cams.items():
                c.reset()
                dets[finder] = c.capture(0.0, sim.state(), (3.0, -2.0, 0.75), centre)
            assert dets["colour"] is None, (r, az, dets["colour"])
            d = dets["learned"]
            assert d is not None and not d.is_outlier, (r, az, yaw, d)
            u, v, _ = intr.project(centre, d.cam_pos_w, d.R_wc)
            s_true = 2.0 * intr.f_px * sim.target_radius / math.dist(d.cam_pos_w, centre)
            # 4 sigma of the finder's in-flight centre noise (detector_noise: 1.06 px on a
            # 35 px box at 320x240), scaled with the box (39-61 px here): 0.12 of its size.
            # Measured 0.008-0.042.
            assert math.hypot(d.u_px - u, d.v_px - v) <= 0.12 * s_true, (r, d, u, v, s_true)
            # In flight the size is +2.2 +- 2.5 px on 35 px: +6 % +- 4 sigma (29 %) is 0.35
            # of the size on either side. Measured +2 to +7 %.
            assert abs(d.size_px / s_true - 1.0) <= 0.35, (r, d.size_px, s_true)
    finally:
        for c in cams.values():
            c.close()


def test_bad_finder_keys_name_the_key(scenario, tmp_path, capsys):
    s = scenario("paper-2d-moving")
    for bad, key in (('camera.finder="sonar"', "finder.*sonar"),
                     ("camera.finder_threshold=1.0", "finder_threshold")):  # fmt: skip
        with pytest.raises(sc.ScenarioError, match=key):
            sc.apply_overrides(s, [bad])
    out = tmp_path / "out"
    args = ["run", "paper-2d-moving", "--out", str(out), "--set", 'camera.detector="rendered"',
            "--set", 'camera.finder="learned"', "--set",
            'camera.finder_weights="nope.onnx"']  # fmt: skip
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "finder_weights" in err and "nope.onnx" in err, err
    assert not out.exists()


@pytest.mark.parametrize(("extra", "word"), [(["--steps", "0"], "--steps"),
                                             (["--out", "x.pt"], "--out")])  # fmt: skip
def test_train_detector_bad_arguments_exit_2(tmp_path, capsys, extra, word):
    assert cli.main(["train-detector", *extra]) == 2
    assert word in capsys.readouterr().err


def test_train_detector_end_to_end_writes_weights_the_finder_runs(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("onnx")
    outs = []
    for k in range(2):
        out = tmp_path / f"w{k}.onnx"
        args = ["train-detector", "--scenes", "2", "--frames", "3", "--steps", "4", "--batch",
                "4", "--threads", "1", "--out", str(out)]  # fmt: skip
        assert cli.main(args) == 0
        outs.append(out)
    frames = labelled_frames(np.random.default_rng(5), 1, 1)
    car = CarModel.from_model(load_model())
    maps = [learned.LearnedDetector(car, o).maps(frames.images[0]) for o in outs]
    assert maps[0].shape[0] == 5
    np.testing.assert_array_equal(maps[0], maps[1])  # same seed, same weights, same bits


@pytest.mark.slow
def test_a_small_frame_is_enlarged_so_a_far_car_is_still_found():
    # 160 x 120 at ~700 m slant range: the car is ~3 x 2 px, under the stride-4 net's
    # ~5 px; enlarged 2x the frame is searched as a 320 x 240 one (module docstring).
    sim = Simulation(load_model())
    intr = CameraIntrinsics.from_model(sim.model)
    mount = tuple(float(v) for v in sim.model.cam_pos[sim.camera_id])
    p = CameraParams(detector="rendered", finder="learned", render_width=160,
                     render_height=120)  # fmt: skip
    cam = rendered.RenderedCamera(intr, p, mount, sim.target_radius, np.random.default_rng(0),
                                  sim.model, sim.data)  # fmt: skip
    centre = (0.0, 0.0, 0.75)
    try:
        sim.reset((700.0, 0.0, 100.0))
        sim.set_target((0.0, 0.0, 0.0), 0.6)
        mujoco.mj_forward(sim.model, sim.data)
        cam.reset()
        d = cam.capture(0.0, sim.state(), centre, centre)
        assert cam.detector.last_maps.shape[1:] == (60, 80)  # searched at 320 x 240
        assert d is not None and not d.is_outlier, d
        u, v, _ = intr.project(centre, d.cam_pos_w, d.R_wc)
        # 4 sigma of the in-flight centre noise at 160x120 (1.33 px, detector_noise; not
        # scaled down with this ~15 px box, which a render pixel of 4 model px quantises).
        # Measured 1.4 px.
        assert math.hypot(d.u_px - u, d.v_px - v) <= 4 * 1.33, (d, u, v)
    finally:
        cam.close()


def test_box_iou():
    assert learned.box_iou((0, 0, 4, 4), (0, 0, 4, 4)) == 1.0
    assert learned.box_iou((0, 0, 4, 4), (4, 0, 8, 4)) == 0.0  # touching: no overlap
    assert learned.box_iou((0, 0, 4, 4), (2, 0, 6, 4)) == pytest.approx(8.0 / 24.0)
