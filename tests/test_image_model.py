"""The camera image model (issue #26, ``[camera.image]``): noise statistics against the
model, the PSFs, the motion-blur length and direction, seeds, off = the rendered frame
untouched, the keys; and #26's int16 overflow on a real street view. Few renders (llvmpipe)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from standoff_mj.config import scenario as sc
from standoff_mj.sensing.camera import CameraIntrinsics, CameraParams, rotation_pan_tilt
from standoff_mj.sensing.image_model import (
    ImageModel,
    ImageModelParams,
    camera_rate_c,
    gaussian_psf,
    line_psf,
    motion_px,
)

rendered = pytest.importorskip("standoff_mj.sensing.rendered")

F_PX = 289.7  # the gimbal camera's focal length at 320x240 [px] (fovy 45 deg)


def _moments(k: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Total, centroid (row, col) and 2x2 covariance [px^2] of a kernel."""
    r, c = np.indices(k.shape)
    s = k.sum()
    mr, mc = (k * r).sum() / s, (k * c).sum() / s
    dr, dc = r - mr, c - mc
    cov = np.array([[(k * dc * dc).sum(), (k * dc * dr).sum()],
                    [(k * dc * dr).sum(), (k * dr * dr).sum()]]) / s  # fmt: skip
    return float(s), (float(mr), float(mc)), cov  # cov in (u, v) order


def test_defaults_are_off_and_bad_keys_name_their_path():
    p = ImageModelParams()
    assert not p.enabled and CameraParams().image == p
    s = sc.apply_overrides(sc.load("occluded-street"), ["camera.image.read_noise_dn=6.0"])
    assert s.camera.image.read_noise_dn == 6.0 and s.camera.image.enabled
    assert sc.parse_toml(sc.to_toml(s)) == s  # [camera.image] round-trips
    for kv, words in [
        ("camera.image.read_noise_dn=-1.0", "read_noise_dn must be >= 0"),
        ("camera.image.jpeg_quality=100", "jpeg_quality must be an integer in [0, 95]"),
        ("camera.image.offsamples=2.5", "camera.image.offsamples: must be an integer"),
        ("camera.image.body_rate_leak=1.5", "body_rate_leak must be in [0, 1]"),
        ("camera.image.exposure_s=0.04", "exposure_s must be below the camera period"),
        ("camera.image.nope=1", "camera.image.nope: unknown key"),
    ]:
        with pytest.raises(sc.ScenarioError, match=r"camera(\.image)?[.:]") as e:
            sc.apply_overrides(sc.load("occluded-street"), [kv])
        assert words in str(e.value), (kv, str(e.value))


@pytest.mark.parametrize("level", [20.0, 120.0, 200.0])
def test_noise_mean_and_variance_follow_read_plus_shot(level):
    read, shot = 4.0, 0.5
    m = ImageModel(ImageModelParams(read_noise_dn=read, shot_var_per_dn=shot), F_PX,
                   np.random.default_rng(3))  # fmt: skip
    img = np.full((240, 320, 3), int(level), np.uint8)
    out = m.apply(img, 0.0).astype(float)
    # Model: var = read^2 + shot S, plus the rounding's 1/12 DN^2. 230 400 samples: the
    # variance's standard error is sqrt(2/N) = 0.3 %, so 3 % is ~10 sigma; the mean's is
    # 0.02 DN (0.1 DN bound). Without shot noise the variance would be 16 DN^2, not 26-116.
    var = read**2 + shot * level + 1.0 / 12.0
    assert abs(out.mean() - level) < 0.1, out.mean()
    assert abs(out.var() / var - 1.0) < 0.03, (out.var(), var)


def test_psfs_sum_to_one_and_spread_a_point_by_their_width_and_length():
    g = gaussian_psf(1.5)
    s, (mr, mc), cov = _moments(g)
    assert abs(s - 1.0) < 1e-12 and g.shape == (13, 13) and np.allclose((mr, mc), 6.0)
    # A sampled Gaussian's variance is sigma^2 to ~exp(-2 pi^2 sigma^2): 0.5 % is loose.
    assert np.allclose(np.diag(cov), 2.25, rtol=5e-3) and abs(cov[0, 1]) < 1e-9
    assert gaussian_psf(0.0).tolist() == [[1.0]] and line_psf(0.0, 0.0).tolist() == [[1.0]]
    for du, dv in [(6.0, 0.0), (0.0, 4.5), (3.0, 4.0), (-5.0, 2.0)]:
        k = line_psf(du, dv)
        s, (mr, mc), cov = _moments(k)
        c = k.shape[0] // 2
        assert abs(s - 1.0) < 1e-12 and abs(mr - c) < 1e-9 and abs(mc - c) < 1e-9
        L = math.hypot(du, dv)
        e = np.array([du, dv]) / L
        n = np.array([-e[1], e[0]])
        # Along the streak: the uniform sweep's L^2/12 plus the bilinear split's f (1 - f),
        # in [0, 1/4] px^2 at a fractional position f, 1/6 on average over a streak that
        # crosses many pixels (3 %: measured within 0.5 %); across it: the split's alone.
        along, across = e @ cov @ e, n @ cov @ n
        assert abs(along / (L * L / 12.0 + 1.0 / 6.0) - 1.0) < 0.03, (du, dv, cov)
        assert L * L / 12.0 <= along <= L * L / 12.0 + 0.25 and -1e-12 <= across <= 0.25


def test_apply_blurs_with_the_psf_it_reports():
    p = ImageModelParams(defocus_sigma_px=1.2, exposure_s=0.02)
    m = ImageModel(p, F_PX, np.random.default_rng(0))
    omega = (0.3, -0.8, 0.1)  # rad/s, camera frame
    img = np.random.default_rng(1).integers(0, 256, (60, 80, 3)).astype(np.uint8)
    out = m.apply(img, 0.0, omega)
    k = m.psf(omega)
    assert abs(k.sum() - 1.0) < 1e-12
    ref = ndimage.convolve(img.astype(float), k[:, :, None], mode="nearest")
    # Away from the borders (the kernel's radius, 9 px: there the two edge-repeating passes
    # of apply differ from one pass of their product), to 1 DN: float32 passes vs this
    # float64 convolution, then rounding (measured max 0).
    r = k.shape[0] // 2
    inner = (slice(r, -r), slice(r, -r))
    assert np.abs(out[inner].astype(float) - np.rint(ref[inner])).max() <= 1.0
    # So a point is spread by the PSF, whose widths and lengths the test above checks.


def test_motion_blur_is_rate_times_exposure_times_focal_length_along_the_image_motion():
    T, f = 0.02, F_PX
    assert motion_px((0.3, 1.2, 0.0), T, f) == pytest.approx((f * T * 1.2, f * T * 0.3))
    m = ImageModel(ImageModelParams(exposure_s=T), f, np.random.default_rng(0))
    m.apply(np.zeros((20, 20, 3), np.uint8), 0.0, (0.3, 1.2, 0.0))
    du, dv = m.last_motion_px
    L = math.hypot(du, dv)
    assert L == pytest.approx(f * T * math.hypot(0.3, 1.2))  # 7.2 px
    _, _, cov = _moments(m.psf((0.3, 1.2, 0.0)))
    evals, evecs = np.linalg.eigh(cov)
    assert evals[1] == pytest.approx(L * L / 12.0 + 1.0 / 6.0, rel=0.03)
    assert abs(abs(evecs[:, 1] @ np.array([du, dv]) / L) - 1.0) < 1e-3  # along the motion
    # Sign: the gimbal panning left (pan grows) then tilting up moves the scene right, then
    # down, in the image; the model's streak points where the centre's world point went.
    cam, dt = (0.0, 0.0, 100.0), 0.04
    R0 = rotation_pan_tilt(0.5, -0.4)
    for R1 in (rotation_pan_tilt(0.52, -0.4), rotation_pan_tilt(0.5, -0.38)):
        w = camera_rate_c(R0, R1, dt)
        intr = CameraIntrinsics(320, 240, math.radians(45.0))
        fwd = (-R0[2], -R0[5], -R0[8])
        point = tuple(cam[i] + 100.0 * fwd[i] for i in range(3))  # on the axis at frame 0
        u, v, _ = intr.project(point, cam, R1)
        du, dv = motion_px(w, dt, intr.f_px)  # "exposure" = the whole frame step
        # The model is first order in the turn (0.02 rad here: ~5 px); the exact projection
        # adds f theta^2 / 2 = 0.06 px: 2 % + 0.1 px.
        assert max(abs(du), abs(dv)) > 4.0 and du * (u - intr.cx) >= 0 <= dv * (v - intr.cy)
        assert du == pytest.approx(u - intr.cx, rel=0.02, abs=0.1), (du, u - intr.cx)
        assert dv == pytest.approx(v - intr.cy, rel=0.02, abs=0.1), (dv, v - intr.cy)


def test_gains_are_a_gauss_markov_process_with_the_given_std_and_correlation_time():
    p = ImageModelParams(exposure_std=0.1, white_balance_std=0.05, gain_tau_s=0.2)
    m = ImageModel(p, F_PX, np.random.default_rng(5))
    dt, n = 0.04, 6000
    logs = np.log([m.gains(k * dt) for k in range(n)])  # (n, 3): e + w_c per channel
    # Each channel's log gain: std sqrt(0.1^2 + 0.05^2) = 0.112, lag-1 correlation
    # exp(-dt/tau) = 0.819. 6000 frames at tau/dt = 5 are ~550 independent samples: the
    # std's error is ~3 %, the correlation's ~0.02; bounds 10 % and 0.05.
    assert np.allclose(logs.std(axis=0), math.hypot(0.1, 0.05), rtol=0.1), logs.std(axis=0)
    for c in range(3):
        r = np.corrcoef(logs[:-1, c], logs[1:, c])[0, 1]
        assert abs(r - math.exp(-dt / 0.2)) < 0.05, r
    # The common part: channels correlate by 0.1^2 / 0.112^2 = 0.8.
    assert abs(np.corrcoef(logs[:, 0], logs[:, 1])[0, 1] - 0.8) < 0.1


def test_same_seed_same_image_bit_for_bit_and_off_is_untouched():
    p = ImageModelParams(read_noise_dn=6.0, shot_var_per_dn=0.25, defocus_sigma_px=0.7,
                         exposure_s=0.01, exposure_std=0.1, white_balance_std=0.05,
                         gain_tau_s=1.0, jpeg_quality=80)  # fmt: skip
    img = np.random.default_rng(2).integers(0, 256, (48, 64, 3)).astype(np.uint8)
    runs = []
    for seed in (7, 7, 8):
        m = ImageModel(p, F_PX, np.random.default_rng(seed))
        runs.append([m.apply(img, 0.04 * k, (0.1, 0.2, 0.0)) for k in range(3)])
    assert all(np.array_equal(a, b) for a, b in zip(runs[0], runs[1], strict=True))
    assert not any(np.array_equal(a, b) for a, b in zip(runs[0], runs[2], strict=True))
    off = ImageModel(ImageModelParams(), F_PX, np.random.default_rng(0))
    assert np.array_equal(off.apply(img, 0.0, (1.0, 1.0, 0.0)), img)
    jpeg = ImageModel(ImageModelParams(jpeg_quality=90), F_PX, np.random.default_rng(0))
    smooth = np.zeros((48, 64, 3), np.uint8)
    smooth[..., 0] = np.arange(64) * 4  # a ramp, and an orange car-sized block on it
    smooth[20:28, 30:42] = (200, 90, 20)
    d = np.abs(jpeg.apply(smooth, 0.0).astype(int) - smooth)
    # Lossy but close: the block's edges ring and its chroma is subsampled (measured mean
    # 0.6 DN); 4 DN would be a broken round trip.
    assert 0 < d.mean() < 4.0, d.mean()


def _rendered_cam(sim, image=None):
    intr = CameraIntrinsics.from_model(sim.model)
    mount = tuple(float(v) for v in sim.model.cam_pos[sim.camera_id])
    p = CameraParams(detector="rendered", miss_probability=0.0,
                     image=image or ImageModelParams())  # fmt: skip
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    cam = rendered.RenderedCamera(intr, p, mount, sim.target_radius, rng, sim.model, sim.data)
    assert rng.bit_generator.state == state  # the camera's stream is never drawn from
    return cam


def test_rendered_camera_applies_the_model_only_when_on():
    from standoff_mj.world.physics import Simulation, load_model

    sim = Simulation(load_model())
    centre = (0.0, 0.0, 0.75)
    sim.reset((150.0, 60.0, 100.0))
    sim.set_target((0.0, 0.0, 0.0), 0.4)
    mujoco.mj_forward(sim.model, sim.data)
    imgs, dets = [], []
    on = ImageModelParams(read_noise_dn=6.0, defocus_sigma_px=0.7, offsamples=4)
    for image in (None, on):
        cam = _rendered_cam(sim, image)
        try:
            assert (cam.image_model is None) == (image is None)
            assert cam.frames.model.vis.quality.offsamples == (4 if image else 0)
            seen = []

            def spy(img, tilt, detect_all=cam.detector.detect_all, seen=seen):
                seen.append(img.copy())  # the frame the detector is given
                return detect_all(img, tilt)

            cam.detector.detect_all = spy
            cam.reset()
            dets.append(cam.capture(0.0, sim.state(), centre, centre))
            imgs.append(seen[0])
            # What the detector saw is the frame the renderer made, untouched when off.
            raw = cam.frames.render(cam.cam_pos_w, dets[-1].R_wc)
            assert np.array_equal(seen[0], raw) == (image is None)
        finally:
            cam.close()
    # On: noise everywhere (6 DN: the mean absolute change is ~4.8 DN; >= 3 allows for
    # clipping at 0 and 255 and the blur); the car is still found, near the noise-free box.
    assert np.abs(imgs[1].astype(int) - imgs[0]).mean() > 3.0
    a, b = dets
    assert a is not None and b is not None and not b.is_outlier
    # 2 px (model pixels, 1 render px): the blur widens the box by ~1 px each side at most.
    assert math.hypot(a.u_px - b.u_px, a.v_px - b.v_px) < 2.0, (a, b)


def test_body_rate_leaks_into_the_camera_rate_in_the_camera_frame():
    from standoff_mj.signals import VehicleState
    from standoff_mj.world.physics import Simulation, load_model

    sim = Simulation(load_model())
    cam = _rendered_cam(sim, ImageModelParams(exposure_s=0.01, body_rate_leak=0.1))
    try:
        # Level body yawing at 2 rad/s (body z = world up), camera level and looking along
        # +x: world up is the camera's +y, so 10 % of it is omega_c = (0, 0.2, 0).
        v = VehicleState(0.0, (0.0, 0.0, 50.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0),
                         (0.0, 0.0, 2.0))  # fmt: skip
        cam.capture(0.0, v, (100.0, 0.0, 50.0), (100.0, 0.0, 0.75))
        w = cam._camera_rate(1.0, rotation_pan_tilt(0.0, 0.0))
        assert cam._rate_w == pytest.approx((0.0, 0.0, 2.0))
    finally:
        cam.close()
    # t = 1 s after the previous frame at the same pose: the gimbal part is 0.
    assert w == pytest.approx((0.0, 0.2, 0.0), abs=1e-3), w


def test_sunlit_roof_is_not_merged_into_the_car_on_a_street_view():
    """#26: the int16 glass distance read sunlit roofs as glass; on this street view (target
    at x = 700 m, camera 200 m away at azimuth 170 deg, 100 m up) the car's box merged with
    a roof: 417 model px for a true 49, centre 106 px off. The int32 test finds the car."""
    from standoff_mj.world.physics import Simulation
    from standoff_mj.world.scenes import distractors, load_scene

    sim = Simulation(load_scene("street"), movers=distractors("street"))
    x, az = 700.0, math.radians(170.0)
    centre = (x, 3.0, 0.75)
    sim.reset((x + 200.0 * math.cos(az), 3.0 + 200.0 * math.sin(az), 100.0))
    sim.set_target((x, 3.0, 0.0), 0.0)
    mujoco.mj_forward(sim.model, sim.data)
    cam = _rendered_cam(sim)
    try:
        det = cam.capture(0.0, sim.state(), centre, centre)
        img = cam.frames.render(det.cam_pos_w, det.R_wc)
    finally:
        cam.close()
    intr = cam.intrinsics
    u, v, _ = intr.project(centre, det.cam_pos_w, det.R_wc)
    s_true = 2.0 * intr.f_px * sim.target_radius / math.dist(det.cam_pos_w, centre)
    # The old arithmetic on this very frame: thousands of bright pixels "near" the glass.
    glass = np.round(np.asarray(cam.detector.car.glass_rgb) * 255.0).astype(np.int16)
    d16 = img.astype(np.int16) - glass
    d16 *= d16
    d2 = int((cam.detector.params.glass_tol * 255.0) ** 2)  # the detector's glass threshold
    assert (d16.sum(axis=-1, dtype=np.int32) <= d2).sum() > 1000
    # 15 % and 6 px: the street's partial occlusion of the car (measured 7.5 %, 4.0 px).
    assert abs(det.size_px / s_true - 1.0) < 0.15, (det.size_px, s_true)
    assert math.hypot(det.u_px - u, det.v_px - v) < 6.0, (det, u, v)


def test_the_model_detector_warns_that_it_ignores_the_image_model():
    from standoff_mj.sensing.build import build_sensor
    from standoff_mj.world.physics import Simulation, load_model

    sim = Simulation(load_model())
    p = CameraParams(image=ImageModelParams(read_noise_dn=6.0))
    with pytest.warns(UserWarning, match="camera.image: the image model degrades rendered"):
        build_sensor(p, sim, np.random.default_rng(0), occlusion=False)
