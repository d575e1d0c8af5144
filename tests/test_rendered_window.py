"""The rendered camera's window (``camera.window_px``, issue #29): while a box is held only a
square around it is rendered and searched; the detections are the whole frames' ones."""

from __future__ import annotations

import numpy as np
import pytest

import standoff_mj
from standoff_mj.sensing.camera import CameraParams

pytest.importorskip("standoff_mj.sensing.rendered")

RENDERED = ['camera.detector="rendered"']


def _rollout(name: str, sets: list[str]):
    ro = standoff_mj.build_rollout(standoff_mj.load_scenario(name, RENDERED + sets))
    return ro


def test_a_window_is_the_whole_frames_crop():
    """render_window's pixels are the whole frame's at the same place: the frustum cut by a
    sensor size and principal point, not a second camera."""
    ro = _rollout("paper-2d-moving", ["duration=2"])
    ro.start()
    ro.advance(1000)
    fr = ro.sensor.frames
    cam = np.array(fr._src.xpos[fr.model.body("quadrotor").id])
    tgt = np.array(fr._src.xpos[fr.model.body("target").id])
    z = (cam - tgt) / np.linalg.norm(cam - tgt)  # camera z backward: looking at the car
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1).ravel()
    full = fr.render(tuple(cam), R).copy()
    assert full.std() > 10.0  # a view with structure (the car, the ground's texture)
    for u0, v0, side in ((128, 96, 64), (37, 151, 48), (100, 20, 100), (256, 176, 64)):
        win = fr.render_window(tuple(cam), R, u0, v0, side).astype(int)
        crop = full[v0 : v0 + side, u0 : u0 + side].astype(int)
        d = np.abs(win - crop)
        # The same pixels but for float32 rounding of the two frusta at triangle edges and
        # texel lookups: measured 0.0001-0.026 DN on average (0.046 in a street view), 95-
        # 99.9 % of the pixels exact.
        assert d.mean() <= 0.06, (u0, v0, d.mean())
        assert (d.max(axis=2) == 0).mean() >= 0.9, (u0, v0)
        # The bound can fail: a window misplaced by one pixel is 0.1-0.7 DN off here.
        if u0 > 0:
            shifted = full[v0 : v0 + side, u0 - 1 : u0 - 1 + side].astype(int)
            assert np.abs(win - shifted).mean() > 0.06, (u0, v0)
    ro.finish()


def test_windowed_detections_are_the_whole_frames():
    """paper-2d-moving on rendered frames, 20 s: with a 64 px window the same frames give a
    detection, at the same box to rounding, and most frames are windows."""
    logs, cams = {}, {}
    for w in (0, 64):
        ro = _rollout("paper-2d-moving", ["duration=20", f"camera.window_px={w}"])
        logs[w] = ro.run().log.arrays["detections"]
        cams[w] = ro.sensor
    a, b = np.asarray(logs[0]), np.asarray(logs[64])
    assert a.shape == b.shape and np.array_equal(a[:, 0], b[:, 0])
    # The window's offset added back in floats: ~1e-13 px.
    assert np.max(np.abs(a[:, 1:4] - b[:, 1:4])) <= 1e-9
    assert cams[0].n_window_frames == 0
    c = cams[64]
    # The first box comes from a whole frame, then every 10th frame is whole (the default
    # full_frame_every): at most ~90 % windows.
    assert 0.8 * c.n_frames <= c.n_window_frames <= 0.9 * c.n_frames + 1, (
        c.n_frames, c.n_window_frames)  # fmt: skip


@pytest.mark.slow
@pytest.mark.validate
def test_windowed_street_detections_are_the_whole_frames():
    """occluded-street, 120 s (the street: buildings hide the target, it comes back at the
    window's edge): the same detections; boxes cut by the window's edge fall back to the
    whole frame (measured 52 of 1247 windows)."""
    logs, cams = {}, {}
    for w in (0, 64):
        ro = _rollout("occluded-street", ["duration=120", f"camera.window_px={w}"])
        logs[w] = np.asarray(ro.run().log.arrays["detections"])
        cams[w] = ro.sensor
    a, b = logs[0], logs[64]
    assert a.shape == b.shape and np.array_equal(a[:, 0], b[:, 0])
    assert np.max(np.abs(a[:, 1:4] - b[:, 1:4])) <= 1e-9
    assert cams[64].n_window_fallbacks > 0 and cams[64].n_window_frames > 500


@pytest.mark.parametrize(
    "kw, msg",
    [
        ({"window_px": 8}, "window_px must be 0 or an integer in [16, 240]"),
        ({"window_px": 300}, "window_px must be 0 or an integer in [16, 240]"),
        ({"window_px": 32.0}, "window_px"),
        ({"full_frame_every": 0}, "full_frame_every must be an integer >= 1"),
    ],
)
def test_bad_window_keys_name_themselves(kw, msg):
    with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        CameraParams(**kw)


def test_bad_window_key_from_the_cli_exits_2(tmp_path):
    import subprocess
    import sys

    p = subprocess.run(
        [sys.executable, "-m", "standoff_mj", "run", "paper-2d-moving", "--set",
         "camera.window_px=8", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2, p.stderr
    assert "camera.window_px" in p.stderr or "window_px" in p.stderr
    assert not (tmp_path / "o").exists()
