"""Rendering: backend handling, camera/picture agreement, overview framing, video round trip."""

from __future__ import annotations

import ctypes.util
import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from standoff_mj.config.scenario import UavSpec
from standoff_mj.sensing.camera import CameraIntrinsics
from standoff_mj.sim import rollout
from standoff_mj.sim.log import Log
from standoff_mj.viz import render


def _orbit_scenario(s, duration: float = 20.0):
    """``s`` (paper-2d-static), started on the circle at speed: a converged orbit from t = 0."""
    r = s.guidance.radius
    return dataclasses.replace(
        s,
        duration=duration,
        uav=UavSpec(position=(r, 0.0, 100.0), yaw=0.5 * math.pi, velocity=(0.0, 20.0, 0.0)),
    )


@pytest.fixture(scope="module")
def orbit(scenario):
    """A short real 6-DOF run on the standoff circle, with detections."""
    res = rollout.run(_orbit_scenario(scenario("paper-2d-static")))
    assert res.log.meta["model"] == "6dof"
    assert len(res.log.detections) > 100
    return res


@pytest.fixture(scope="module")
def lr(orbit):
    with render.LogRenderer(orbit.log, quality="fast") as r:
        yield r


def _copy_arrays(log: Log) -> dict[str, np.ndarray]:
    return {k: v.copy() for k, v in log.arrays.items()}


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# ----------------------------------------------------------------------------- camera agreement
def test_onboard_target_pixels_inside_detection_box(orbit, lr):
    """The rendered target lies inside the detector's box: camera model and picture agree.

    Margin: 4 sigma of the box centre noise plus 4 sigma of the half-size noise, plus one
    pixel for rasterisation.
    """
    log, cam = orbit.log, orbit.scenario.camera
    margin = 4.0 * cam.pixel_noise_px + 4.0 * 0.5 * cam.size_noise_px + 1.0
    intr = lr.intrinsics
    checked = 0
    for i in range(10, len(log), 40):
        k = lr.detection_at(float(log.t[i]), exact=True)
        if k < 0:
            continue
        _, u, v, size, accepted, outlier = log.detections[k]
        if outlier:
            continue  # a false detection is placed at random, not on the target
        seg = lr.render_view(i, "onboard", intr.width_px, intr.height_px, segmentation=True)
        mask = (seg[..., 1] == int(render.import_mujoco().mjtObj.mjOBJ_GEOM)) & np.isin(
            seg[..., 0], lr.target_geom_ids
        )
        vs, us = np.nonzero(mask)
        assert mask.sum() > 100, f"target barely visible at sample {i}: {mask.sum()} px"
        half = 0.5 * size + margin
        # Pixel (c, r) covers [c, c + 1) x [r, r + 1) in the continuous pixel coordinates.
        assert us.min() >= u - half and us.max() + 1 <= u + half, (i, us.min(), us.max(), u, size)
        assert vs.min() >= v - half and vs.max() + 1 <= v + half, (i, vs.min(), vs.max(), v, size)
        checked += 1
    assert checked >= 8


def test_onboard_overlay_draws_box_colour(orbit, lr):
    log = orbit.log
    i = next(i for i in range(200, len(log)) if lr.detection_at(float(log.t[i]), False) >= 0)
    k = lr.detection_at(float(log.t[i]), exact=False)
    _, u, v, size, accepted, _ = log.detections[k]
    img = lr.render_view(i, "onboard", 640, 480)
    raw = lr.render_view(i, "onboard", 640, 480, overlay=False)
    top = int(round(v - 0.5 * size)) - 1  # the box's top edge row (2 px line above v - s/2)
    row = img[top, int(u) - 3 : int(u) + 3]
    want = render.GREEN if accepted else render.RED
    assert np.all(row == want)
    assert not np.array_equal(img, raw)


# ----------------------------------------------------------------------------- overview framing
def _in_frame(lr, log, view, width, height, indices) -> None:
    for i in indices:
        pos, rot, fovy = lr.view_camera(int(i), view, width, height)
        intr = CameraIntrinsics(width, height, fovy)
        pts = np.stack((log.uav_pos[i], log.target_pos[i] + lr.target_center_offset))
        uvd = intr.project_array(pts, pos, rot)
        assert np.all(uvd[:, 2] > 0), (i, uvd)
        assert np.all((uvd[:, 0] >= 0) & (uvd[:, 0] < width)), (i, uvd)
        assert np.all((uvd[:, 1] >= 0) & (uvd[:, 1] < height)), (i, uvd)


def test_overview_keeps_uav_and_target_in_every_frame(orbit, lr):
    log = orbit.log
    idx = render.frame_indices(log.t, 20.0, 8.0)
    _in_frame(lr, log, "overview", 320, 360, idx)
    _in_frame(lr, log, "overview", 640, 240, idx)


def test_overview_camera_matches_picture(orbit, lr):
    """The UAV marker is drawn where view_camera projects the UAV (the test's pose is MuJoCo's)."""
    log, i, w, h = orbit.log, 300, 480, 360
    img = lr.render_view(i, "overview", w, h)
    pos, rot, fovy = lr.view_camera(i, "overview", w, h)
    u, v, _ = CameraIntrinsics(w, h, fovy).project_array(log.uav_pos[i : i + 1], pos, rot)[0]
    patch = img[int(v) - 1 : int(v) + 2, int(u) - 1 : int(u) + 2].reshape(-1, 3).astype(int)
    want = (255 * render.UAV_RGBA[:3]).astype(int)
    assert np.min(np.abs(patch - want).sum(axis=1)) < 120, patch


@pytest.mark.slow
def test_onboard_view_never_shows_the_vehicle(short_run):
    """Tilting on the approach swings arms into the gimbal's view; the near plane clips them."""
    res = short_run("paper-2d-moving", duration=40.0)
    with render.LogRenderer(res.log, quality="fast") as r:
        own = np.flatnonzero(r.model.geom_bodyid == r.model.body(render.VEHICLE_BODY).id)
        geom = int(render.import_mujoco().mjtObj.mjOBJ_GEOM)
        for i in range(0, len(res.log), 25):
            seg = r.render_view(i, "onboard", 160, 120, segmentation=True)
            assert not np.isin(seg[..., 0], own)[seg[..., 1] == geom].any(), i


@pytest.mark.slow
def test_overview_frames_a_far_3d_approach(short_run):
    res = short_run("paper-3d", duration=30.0)
    with render.LogRenderer(res.log, quality="fast") as r:
        _in_frame(r, res.log, "overview", 320, 360, range(0, len(res.log), 10))


# ----------------------------------------------------------------------------- frames & video
def test_views_are_not_blank_and_composite_has_layout(orbit, lr):
    for view in render.VIEWS:
        img = lr.render_view(150, view, 320, 240)
        assert img.shape == (240, 320, 3) and img.dtype == np.uint8
        assert img.std() > 5.0, view
    comp = lr.render_composite(150, 480, 180)
    assert comp.shape == (180, 480, 3)
    # The onboard panel (middle) is letterboxed 4:3: 160x120 picture, black below but for text.
    assert comp[120:, 160:320].mean() < comp[:120, 160:320].mean()


def test_any_size_beyond_the_model_offscreen_buffer(lr):
    assert lr.model.vis.global_.offwidth < 1400  # scene.xml: 1280
    img = lr.render_view(5, "chase", 1400, 16)
    assert img.shape == (16, 1400, 3)
    assert lr.model.vis.global_.offwidth >= 1400


def test_quality_profiles(orbit):
    with render.LogRenderer(orbit.log, quality="fast") as fast:
        r = fast.renderer(64, 48)
        assert fast.model.vis.quality.offsamples == 0
        mj = render.import_mujoco()
        assert r.scene.flags[mj.mjtRndFlag.mjRND_SHADOW] == 0
        assert r.scene.flags[mj.mjtRndFlag.mjRND_REFLECTION] == 0
    with render.LogRenderer(orbit.log, quality="full") as full:
        r = full.renderer(64, 48)
        assert full.model.vis.quality.offsamples == 4
        assert r.scene.flags[mj.mjtRndFlag.mjRND_SHADOW] == 1
    with render.LogRenderer(orbit.log, quality="auto") as auto:
        soft = any(s in auto.gl_renderer.lower() for s in render.SOFTWARE_RENDERERS)
        assert auto.quality == ("fast" if soft else "full")


def test_render_frame_single_view_and_rendering_keeps_log(orbit):
    before = _copy_arrays(orbit.log)
    img = render.render_frame(orbit.log, 40, "onboard", 160, 120, quality="fast")
    assert img.shape == (120, 160, 3) and img.std() > 2
    _assert_same(before, orbit.log.arrays)


def _decode(path) -> np.ndarray:
    """All frames of a video, (N, H, W, 3) uint8, via imageio-ffmpeg's reader.

    (mediapy.read_video passes ``-vsync``, which the ffmpeg 9 bundled with imageio-ffmpeg
    no longer accepts; writing is unaffected.)
    """
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    return np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])


@pytest.mark.slow
def test_video_round_trip_and_run_unchanged(tmp_path, orbit):
    log = orbit.log
    before = _copy_arrays(log)
    fps, lapse, w, h = 10.0, 4.0, 384, 144
    path = render.render_video(
        log, tmp_path / "orbit.mp4", fps=fps, time_lapse=lapse, width=w, height=h,
        quality="fast", progress=False,
    )  # fmt: skip
    assert path.is_file() and not (tmp_path / "orbit.part.mp4").exists()
    video = _decode(path)
    n_expected = int(math.floor(log.t[-1] / (lapse / fps) + 1e-9)) + 1
    assert video.shape == (n_expected, h, w, 3)
    assert all(f.std() > 5.0 for f in video)  # not blank
    assert np.abs(video[0].astype(int) - video[-1].astype(int)).mean() > 2.0  # time passes
    # Rendering reads the log only, and a rerun after rendering is bit-identical.
    _assert_same(before, log.arrays)
    _assert_same(before, rollout.run(orbit.scenario).log.arrays)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width": 385}, "width must be even"),
        ({"height": 0}, "height must be a positive int"),
        ({"fps": 0.0}, "fps must be"),
        ({"time_lapse": math.nan}, "time_lapse must be"),
        ({"views": ("chase", "sideways")}, "view must be one of"),
        ({"views": ()}, "at least one view"),
    ],
)
def test_render_video_validates(tmp_path, orbit, kwargs, match):
    with pytest.raises(ValueError, match=match):
        render.render_video(orbit.log, tmp_path / "x.mp4", progress=False, **kwargs)


def test_bad_quality_and_index(orbit, lr):
    with pytest.raises(ValueError, match="quality must be one of"):
        render.LogRenderer(orbit.log, quality="ultra")
    with pytest.raises(ValueError, match="index must be an int"):
        lr.render_view(len(orbit.log), "chase", 32, 32)
    with pytest.raises(ValueError, match="ViewParams.chase_tau_s"):
        render.ViewParams(chase_tau_s=0.0)


def test_frame_indices():
    t = np.arange(0, 401) * 0.05  # 20 s at 20 Hz
    idx = render.frame_indices(t, 20.0, 8.0)  # one frame per 0.4 s
    assert len(idx) == 51 and idx[0] == 0 and idx[-1] == 400
    np.testing.assert_allclose(np.diff(t[idx]), 0.4, atol=1e-9)


def test_kinematic_log_renders(short_run, lr):
    """A kinematic log (no gimbal, no detections) renders: the gimbal aims at the estimate."""
    res = short_run("paper-2d-moving", 'model="kinematic"', duration=5.0)
    with render.LogRenderer(res.log, quality="fast") as r:
        assert r.render_composite(50, 240, 90).std() > 5


def test_benchmark_render_reports_overhead():
    b = render.benchmark_render(160, 120, n=3, quality="fast")
    for k in (*render.VIEWS, "composite"):
        assert b["ms"][k] > 0 and b["bare_ms"][k] > 0 and k in b["overhead_pct"]


# ----------------------------------------------------------------------------- backend
_CHILD = """
import sys
from standoff_mj.sim.log import Log
from standoff_mj.viz.render import RenderBackendError, render_frame
img = render_frame(Log.load_npz(sys.argv[1]), 3, "chase", 64, 48, quality="fast")
print("rendered", img.shape, float(img.std()))
"""


def _child(env_over: dict, drop: tuple[str, ...], npz) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(env_over)
    return subprocess.run(
        [sys.executable, "-c", _CHILD, str(npz)], env=env, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip


@pytest.fixture(scope="module")
def small_npz(tmp_path_factory, orbit):
    return orbit.log.save_npz(tmp_path_factory.mktemp("log") / "log.npz")


@pytest.mark.slow
def test_renders_with_mujoco_gl_unset(small_npz):
    p = _child({}, ("MUJOCO_GL", "PYOPENGL_PLATFORM"), small_npz)
    assert p.returncode == 0, p.stderr
    assert "rendered (48, 64, 3)" in p.stdout


_IMPOSSIBLE = ["bogus"] + (["osmesa"] if ctypes.util.find_library("OSMesa") is None else [])


@pytest.mark.slow
@pytest.mark.parametrize("backend", _IMPOSSIBLE)
def test_impossible_backend_gives_one_clear_error(small_npz, backend):
    p = _child({"MUJOCO_GL": backend}, ("PYOPENGL_PLATFORM",), small_npz)
    assert p.returncode != 0
    err = p.stderr
    assert "RenderBackendError" in err and f"MUJOCO_GL={backend}" in err
    assert "libosmesa6" in err and "libegl1" in err  # how to install
    assert "GL libraries found" in err
    # No deep OpenGL traceback: the frames shown are the caller's and our render layers' only.
    frames = [ln for ln in err.splitlines() if ln.strip().startswith("File ")]
    ours = ("<string>", "standoff_mj/viz/render/", "standoff_mj/offscreen/")
    assert all(any(o in f for o in ours) for f in frames), frames
    if backend == "osmesa":
        assert "libOSMesa is not installed" in err
    if ctypes.util.find_library("EGL"):
        assert "MUJOCO_GL=egl works here" in err


# ----------------------------------------------------------------------------- issue #11.11
def _synthetic(**kw):
    from standoff_mj.viz.render.synthetic import synthetic_orbit_log

    return synthetic_orbit_log(**kw)


def _without_detection(log: Log, k: int) -> Log:
    arrays = dict(log.arrays)
    for name in ("detections", "det_cam_pos", "det_cam_rot", "det_ground"):
        arrays[name] = np.delete(arrays[name], k, axis=0)
    return Log(arrays, dict(log.meta))


def _colour_mask(img, colour, tol=30):
    return np.abs(img.astype(int) - np.asarray(colour, int)).sum(axis=-1) < tol


def test_far_target_box_is_drawn_and_cross_leaves_the_target_visible():
    """A few-px detection still gets a box of ViewParams.min_box_px; neither the box nor the
    hollow EKF cross covers a pixel of the target."""
    log = _synthetic(duration=2.0, radius=1500.0, altitude=300.0)  # a far target
    i = len(log) // 2
    assert log.detections[i, 3] < render.ViewParams().min_box_px  # ~7 px at 1.5 km
    with render.LogRenderer(log, quality="fast") as r:
        img = r.render_view(i, "onboard", 640, 480)
        _, u, v, _, _, _ = log.detections[r.detection_at(float(log.t[i]), exact=False)]
        green = np.argwhere(_colour_mask(img, render.GREEN))
        assert len(green) > 0
        side = green[:, 1].max() - green[:, 1].min() + 1
        assert side >= render.ViewParams().min_box_px
        yellow = _colour_mask(img, render.YELLOW)
        assert yellow.sum() > 20  # the cross is drawn ...
        seg = r.render_view(i, "onboard", 640, 480, segmentation=True)
        geom = int(render.import_mujoco().mjtObj.mjOBJ_GEOM)
        target = (seg[..., 1] == geom) & np.isin(seg[..., 0], r.target_geom_ids)
        assert target.sum() >= 4
        raw = r.render_view(i, "onboard", 640, 480, overlay=False)
        assert np.array_equal(img[target], raw[target])  # ... and leaves the target as it is


def test_a_missed_frame_keeps_the_box():
    """paper-2d-moving at t = 240 s: the frame at that sample was missed (5 % misses); the
    previous detection's box stays drawn for ViewParams.box_hold_s."""
    full = _synthetic(duration=2.0)
    i = 20
    log = _without_detection(full, i)  # the capture at sample i missed
    with render.LogRenderer(log, quality="fast") as r:
        assert r.detection_at(float(log.t[i]), exact=True) < 0
        img = r.render_view(i, "onboard", 320, 240)
        assert _colour_mask(img, render.GREEN).sum() > 20
    with render.LogRenderer(log, quality="fast", params=render.ViewParams(box_hold_s=0)) as r:
        img = r.render_view(i, "onboard", 320, 240)
        assert _colour_mask(img, render.GREEN).sum() == 0


def test_trail_is_target_relative_for_a_moving_target():
    moving = _synthetic(duration=20.0, target_velocity=(10.0, 0.0))
    still = _synthetic(duration=20.0)
    with render.LogRenderer(moving, quality="fast") as r:
        assert r.decorations.frame == "target"
        i = len(moving) - 1
        idx = np.arange(0, i + 1, 10)
        pts = r.decorations.trail_points(idx, i)
        d = np.hypot(*(pts[:, :2] - moving.target_pos[i, :2]).T)
        np.testing.assert_allclose(d, 300.0, rtol=1e-9)  # on the circle, not across it
    with render.LogRenderer(still, quality="fast") as r:
        assert r.decorations.frame == "world"
    params = render.ViewParams(trail_frame="world")
    with render.LogRenderer(moving, quality="fast", params=params) as r:
        assert r.decorations.frame == "world"
    with pytest.raises(ValueError, match="trail_frame"):
        render.ViewParams(trail_frame="body")


def _sky_fraction(img: np.ndarray) -> float:
    px = img.reshape(-1, 3).astype(int)
    sky = (px[:, 2] > 170) & (px[:, 2] > px[:, 0] + 25)  # the skybox: bright, blue over red
    return float(sky.mean())


def test_ground_reaches_wherever_the_uav_flies(model):
    """At 4.5 km from the origin (the scene's plane is 8 km wide) no view shows the sky
    below the horizon: the render copy's ground covers the log plus a margin."""
    log = _synthetic(duration=30.0, target_velocity=(150.0, 0.0), model=model)
    i = len(log) - 1
    assert log.uav_pos[:, 0].max() > 4300
    with render.LogRenderer(log, quality="fast") as r:
        assert r.ground_half_m >= np.abs(log.uav_pos[:, :2]).max() + 5000 - 1e-6
        assert model.geom("ground").size[0] == 4000  # the caller's model is untouched
        over = r.render_view(i, "overview", 160, 120)
        assert _sky_fraction(over) < 0.01
        chase = r.render_view(i, "chase", 160, 120)
        assert _sky_fraction(chase[70:]) < 0.01  # below the horizon: ground only


def test_render_package_exports_only_public_names():
    import inspect

    from standoff_mj.viz.render import video

    assert all(not n.startswith("_") for n in render.__all__)
    assert "synthetic_orbit_log" not in render.__all__
    assert "lr._" not in inspect.getsource(video)  # video uses the renderer's public API
