"""Pinhole camera, stabilised gimbal and box detector."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import standoff_mj  # noqa: F401  (selects the GL backend before mujoco is imported)
from standoff_mj.frames import quat_from_yaw, quat_mul, quat_to_mat
from standoff_mj.sensing.camera import (
    Camera,
    CameraIntrinsics,
    CameraParams,
    Gimbal,
    back_project_to_plane,
    mount_offset_from_model,
    target_radius_from_model,
)

INTR = CameraIntrinsics(640, 480, math.radians(12.0))
I3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
MOUNT = (0.0, 0.0, -0.06)
R_B = 2.4  # bounding-sphere radius of the target [m]
# Noise-free, miss-free detector: every None below is due to geometry alone.
EXACT = CameraParams(pixel_noise_px=0.0, size_noise_px=0.0, miss_probability=0.0)


def _camera(params: CameraParams = EXACT, seed: int = 0) -> Camera:
    return Camera(INTR, params, MOUNT, R_B, np.random.default_rng(seed))


def _cols(r):
    """Camera x, y, z axes (columns of R_wc) in world."""
    m = np.asarray(r).reshape(3, 3)
    return m[:, 0], m[:, 1], m[:, 2]


def test_intrinsics_from_model(model):
    intr = CameraIntrinsics.from_model(model)
    assert (intr.width_px, intr.height_px) == (640, 480)
    assert intr.fovy_rad == pytest.approx(math.radians(12.0), rel=1e-15)
    assert intr.f_px == pytest.approx(240.0 / math.tan(math.radians(6.0)), rel=1e-14)
    assert (intr.cx, intr.cy) == (320.0, 240.0)
    assert mount_offset_from_model(model) == pytest.approx(MOUNT, abs=1e-15)
    assert target_radius_from_model(model) == pytest.approx(R_B, rel=1e-15)
    with pytest.raises(ValueError, match="nope"):
        CameraIntrinsics.from_model(model, "nope")


def test_gimbal_convention_matches_mujoco_camera(model):
    """At pan 0, tilt 0 the gimbal frame equals the model's camera (xyaxes 0 -1 0 0 0 1) on a
    level body: the same x right / y up / -z forward convention as MuJoCo's cam_xmat."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)
    cam = model.camera("gimbal").id
    g = Gimbal()
    g.point((0.0, 0.0, 0.0), (100.0, 0.0, 0.0))
    assert np.allclose(g.rotation_wc(), data.cam_xmat[cam], atol=1e-12)


@pytest.mark.parametrize(("pan", "tilt"), [(0.0, 0.0), (1.0, -0.4), (-2.5, -1.2), (3.0, 0.3)])
def test_gimbal_rotation_is_proper_and_points_at_aim(pan, tilt):
    g = Gimbal()
    mount = (10.0, -5.0, 100.0)
    fwd = (math.cos(tilt) * math.cos(pan), math.cos(tilt) * math.sin(pan), math.sin(tilt))
    g.point(mount, tuple(m + 300.0 * f for m, f in zip(mount, fwd, strict=True)))
    assert g.pan == pytest.approx(pan, abs=1e-12) and g.tilt == pytest.approx(tilt, abs=1e-12)
    r = np.asarray(g.rotation_wc()).reshape(3, 3)
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-14)  # orthonormal
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)  # right-handed
    x, y, z = _cols(g.rotation_wc())
    assert np.allclose(-z, fwd, atol=1e-14)  # looks along -z
    assert abs(x[2]) < 1e-15  # right axis always horizontal
    assert y[2] >= 0.0  # image up has a non-negative world-up component


def test_gimbal_is_stabilised_and_mount_rotates_with_body():
    target = (300.0, 40.0, 0.75)
    body = (0.0, 0.0, 100.0)
    level = _camera()
    tilted = _camera()
    # 30 deg roll about body x composed with a 1 rad yaw
    q = quat_mul(quat_from_yaw(1.0), (math.cos(0.2618), math.sin(0.2618), 0.0, 0.0))
    r_wb = quat_to_mat(q)
    a = level.capture_pose(0.0, body, I3, target, target)
    b = tilted.capture_pose(0.0, body, r_wb, target, target)
    # mount = body + R_wb @ offset
    expect = np.array(body) + np.asarray(r_wb).reshape(3, 3) @ np.array(MOUNT)
    assert np.allclose(b.cam_pos_w, expect, atol=1e-14)
    assert np.allclose(a.cam_pos_w, (0.0, 0.0, 99.94), atol=1e-14)
    # both aimed at the target: it sits at the image centre whatever the body attitude
    for det in (a, b):
        assert det.u_px == pytest.approx(INTR.cx, abs=1e-9)  # float rounding at 300 m
        assert det.v_px == pytest.approx(INTR.cy, abs=1e-9)


def test_gimbal_tilt_limits_and_slew():
    g = Gimbal(math.radians(-90), math.radians(20), max_slew_rate_rad_s=math.radians(10))
    g.point((0.0, 0.0, 0.0), (100.0, 0.0, 100.0))  # 45 deg up, dt None: no slew limit
    assert g.tilt == pytest.approx(math.radians(20), abs=1e-15)  # clamped to tilt_max
    g.point((0.0, 0.0, 0.0), (0.0, 100.0, -100.0), dt=0.05)  # pan +90 deg, tilt -45 deg
    step = math.radians(10) * 0.05  # slew rate * dt
    assert g.pan == pytest.approx(step, abs=1e-15)
    assert g.tilt == pytest.approx(math.radians(20) - step, abs=1e-15)
    g.point((0.0, 0.0, 0.0), (0.0, 0.0, -100.0))  # straight down: tilt -90, pan kept
    assert g.tilt == pytest.approx(-0.5 * math.pi, abs=1e-15) and g.pan == pytest.approx(step)


def test_projection_signs_and_pixels():
    g = Gimbal()
    cam = (0.0, 0.0, 100.0)
    tgt = (300.0, 0.0, 0.0)
    g.point(cam, tgt)
    r = g.rotation_wc()
    x, y, _ = _cols(r)
    u, v, depth = INTR.project(tgt, cam, r)
    assert (u, v) == pytest.approx((INTR.cx, INTR.cy), abs=1e-9)  # aimed at: image centre
    assert depth == pytest.approx(math.hypot(300.0, 100.0), rel=1e-14)
    right = tuple(np.add(tgt, 2.0 * x))  # 2 m along camera +x (to the right)
    up = tuple(np.add(tgt, 2.0 * y))  # 2 m along camera +y (up)
    ur, vr, _ = INTR.project(right, cam, r)
    uu, vu, _ = INTR.project(up, cam, r)
    k = INTR.f_px * 2.0 / depth  # pinhole: offset [px] = f * lateral / depth
    assert ur - INTR.cx == pytest.approx(k, rel=1e-12) and vr == pytest.approx(INTR.cy, abs=1e-9)
    assert INTR.cy - vu == pytest.approx(k, rel=1e-12) and uu == pytest.approx(INTR.cx, abs=1e-9)
    # a world point to the east of a north-looking camera is on the right
    g.point(cam, (0.0, 300.0, 0.0))
    ue, _, _ = INTR.project((20.0, 300.0, 0.0), cam, g.rotation_wc())
    assert ue > INTR.cx
    # behind the camera: negative depth, no pixel
    ub, vb, db = INTR.project((-300.0, 0.0, 0.0), cam, r)
    assert db < 0 and math.isnan(ub) and math.isnan(vb)
    # vectorised version agrees with the scalar one
    pts = np.array([tgt, right, up, (-300.0, 0.0, 0.0), (250.0, 30.0, 5.0)])
    arr = INTR.project_array(pts, cam, r)
    for row, p in zip(arr, pts, strict=True):
        assert np.allclose(row, INTR.project(tuple(p), cam, r), atol=1e-9, equal_nan=True)


def test_detection_geometry_limits():
    body = (0.0, 0.0, 100.06)  # camera exactly at (0, 0, 100)
    tgt = (300.0, 0.0, 0.75)
    cam = _camera()
    det = cam.capture_pose(0.0, body, I3, tgt, tgt)
    assert det is not None and not det.is_outlier
    assert det.size_px == pytest.approx(2 * INTR.f_px * R_B / math.dist((0, 0, 100), tgt))
    # outside the FOV: with the camera level with the target (tilt 0), a pan offset `off`
    # puts the target at u - cx = f tan(off), so the image edge is at atan(cx / f) exactly
    half_fovx = math.atan(INTR.cx / INTR.f_px)
    level_body = (0.0, 0.0, 0.75 + 0.06)
    for off, seen in ((0.99 * half_fovx, True), (1.01 * half_fovx, False)):
        aim = (300.0 * math.cos(off), 300.0 * math.sin(off), 0.75)
        d = _camera().capture_pose(0.0, level_body, I3, aim, tgt)
        assert (d is not None) == seen, off
    # behind the camera
    assert _camera().capture_pose(0.0, body, I3, (-300.0, 0.0, 0.75), tgt) is None
    # beyond max range (2500 m) vs just inside
    far, near = (2600.0, 0.0, 0.75), (2400.0, 0.0, 0.75)
    assert _camera().capture_pose(0.0, body, I3, far, far) is None
    assert _camera().capture_pose(0.0, body, I3, near, near) is not None
    # apparent size below min_box_px (36.5 px at 316 m < 40 px)
    assert _camera(replace(EXACT, min_box_px=40.0)).capture_pose(0.0, body, I3, tgt, tgt) is None


def test_size_halves_when_range_doubles():
    body = (0.0, 0.0, 0.06)  # camera at the origin
    sizes = []
    for rng_m in (400.0, 800.0, 1600.0):
        tgt = (rng_m * math.cos(0.3), rng_m * math.sin(0.3), -0.2 * rng_m)
        sizes.append(_camera().capture_pose(0.0, body, I3, tgt, tgt).size_px)
    assert sizes[1] / sizes[0] == pytest.approx(0.5, rel=1e-13)  # s = 2 f r / rho, exact
    assert sizes[2] / sizes[1] == pytest.approx(0.5, rel=1e-13)


def test_back_projection_hits_the_true_centre():
    body = (10.0, -20.0, 120.06)
    tgt = (250.0, 130.0, 0.75)
    cam = _camera()
    aim = (tgt[0] + 5.0, tgt[1] - 8.0, 0.0)  # off-centre detection
    det = cam.capture_pose(0.0, body, I3, aim, tgt)
    p = back_project_to_plane(det, INTR, 0.75)
    assert p == pytest.approx(tgt, abs=1e-8)  # noise-free: exact up to rounding at ~300 m
    g = Gimbal()
    g.point((0.0, 0.0, 100.0), (300.0, 0.0, 150.0))  # looking up: ray never meets z = 0.75
    up = replace(det, u_px=320.0, v_px=240.0, cam_pos_w=(0.0, 0.0, 100.0), R_wc=g.rotation_wc())
    assert back_project_to_plane(up, INTR, 0.75) is None


def _scan(params: CameraParams, n: int, seed: int = 1):
    cam = _camera(params, seed)
    body = (0.0, 0.0, 100.06)
    out = []
    for k in range(n):
        t = k * params.period_s
        tgt = (300.0 + 2.0 * t, 10.0 * math.sin(t), 0.75)
        out.append(cam.capture_pose(t, body, I3, (300.0 + 2.0 * t, 0.0, 0.75), tgt))
    return out


def test_noise_miss_and_outlier_statistics():
    n = 4000
    truth = _scan(EXACT, n)
    noisy = _scan(CameraParams(pixel_noise_px=1.5, size_noise_px=0.7, miss_probability=0.1), n)
    hits = [(a, b) for a, b in zip(truth, noisy, strict=True) if b is not None]
    # miss fraction: binomial(n, 0.1); 4 sigma = 4 sqrt(0.1 * 0.9 / n) = 0.019
    assert abs(1.0 - len(hits) / n - 0.1) < 4 * math.sqrt(0.09 / n)
    du = np.array([b.u_px - a.u_px for a, b in hits])
    ds = np.array([b.size_px - a.size_px for a, b in hits])
    # sample std of N Gaussian draws: relative std error 1/sqrt(2N) ~ 1.2 %; allow 5 sigma
    tol = 5.0 / math.sqrt(2 * len(hits))
    assert np.std(du) == pytest.approx(1.5, rel=tol)
    assert np.std(ds) == pytest.approx(0.7, rel=tol)
    assert abs(np.mean(du)) < 5 * 1.5 / math.sqrt(len(hits))  # unbiased (5 sigma of the mean)
    out = _scan(CameraParams(outlier_probability=0.3, miss_probability=0.0), n)
    flags = [d.is_outlier for d in out if d is not None]
    assert len(flags) == n  # the target is always in view: outliers replace, never add
    assert abs(np.mean(flags) - 0.3) < 4 * math.sqrt(0.21 / n)  # binomial, 4 sigma
    for d in out:
        if d.is_outlier:
            assert 0 <= d.u_px < 640 and 0 <= d.v_px < 480 and d.size_px >= 3.0


def test_latency_delivers_the_earlier_frame():
    n = 40
    base = _scan(CameraParams(rate_hz=20.0), n, seed=5)
    late = _scan(CameraParams(rate_hz=20.0, latency_s=0.1), n, seed=5)  # 2 frames at 20 Hz
    assert late[0] is None and late[1] is None  # nothing captured 0.1 s before t = 0
    # same seed: the delayed stream is the undelayed one shifted by two frames, capture time
    # and camera pose included
    assert late[2:] == base[:-2]
    assert any(d is not None for d in late)


def test_determinism_same_seed_same_detections():
    p = CameraParams(outlier_probability=0.05)
    assert _scan(p, 600, seed=9) == _scan(p, 600, seed=9)
    assert _scan(p, 600, seed=9) != _scan(p, 600, seed=10)


@pytest.mark.parametrize(
    ("kwargs", "field", "bad"),
    [
        ({"rate_hz": -5.0}, "rate_hz", "-5.0"),
        ({"rate_hz": 0.0}, "rate_hz", "0.0"),
        ({"pixel_noise_px": -1.0}, "pixel_noise_px", "-1.0"),
        ({"size_noise_px": -0.1}, "size_noise_px", "-0.1"),
        ({"miss_probability": 1.0}, "miss_probability", "1.0"),
        ({"outlier_probability": -0.1}, "outlier_probability", "-0.1"),
        ({"latency_s": 0.07}, "latency_s", "0.07"),
        ({"latency_s": -0.05}, "latency_s", "-0.05"),
        ({"max_range_m": 0.0}, "max_range_m", "0.0"),
        ({"tilt_min_deg": -95.0}, "tilt_min_deg", "-95.0"),
        ({"tilt_min_deg": 30.0}, "tilt_min_deg", "30.0"),
        ({"max_slew_rate_deg_s": 0.0}, "max_slew_rate_deg_s", "0.0"),
    ],
)
def test_bad_camera_params_name_the_value(kwargs, field, bad):
    with pytest.raises(ValueError) as err:
        CameraParams(**kwargs)
    assert field in str(err.value) and bad in str(err.value)


@pytest.mark.parametrize("fov_deg", [0.0, -10.0, 180.0, 200.0])
def test_bad_field_of_view(fov_deg):
    with pytest.raises(ValueError, match="fovy_rad") as err:
        CameraIntrinsics(640, 480, math.radians(fov_deg))
    assert f"{fov_deg:.6g} deg" in str(err.value)


def test_bad_sizes_and_camera_args():
    with pytest.raises(ValueError, match="width_px"):
        CameraIntrinsics(0, 480, 0.2)
    with pytest.raises(ValueError, match="target_radius_m"):
        Camera(INTR, CameraParams(), MOUNT, 0.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        Camera(INTR, CameraParams(), MOUNT, R_B, 42)
    assert CameraParams(rate_hz=20.0, latency_s=0.15).latency_frames == 3  # whole multiple


# --------------------------------------------------------------------- box errors (#25)
def _box_series(errors, n=50_000, seed=3):
    """u, v, size of ``n`` frames of a static car 400 m ahead, centred (gimbal aimed at it):
    the boxes minus their true values, and the true size [px]."""
    from standoff_mj.sensing.camera import BoxErrorParams

    p = CameraParams(pixel_noise_px=1.0, size_noise_px=1.0, miss_probability=0.0,
                     errors=errors or BoxErrorParams())  # fmt: skip
    cam = _camera(p, seed)
    body, tgt = (0.0, 0.0, 100.0), (400.0, 0.0, 0.06)
    out = []
    for k in range(n):
        d = cam.capture_pose(k * p.period_s, body, I3, tgt, tgt)
        out.append((d.u_px, d.v_px, d.size_px))
    exact = _camera(EXACT).capture_pose(0.0, body, I3, tgt, tgt)
    a = np.array(out) - (exact.u_px, exact.v_px, exact.size_px)
    return a, exact.size_px


def test_box_errors_off_are_the_papers_white_noise_bit_for_bit():
    """Off (the default), the box is the truth plus 1 px times the camera stream's own
    normals, frame by frame (the stream drawn in blocks of 256 x 3 normals and 256 x 5
    uniforms): the paper's white noise, to the bit, whatever [camera.errors] adds when on."""
    a, _ = _box_series(None, n=512)
    rng = np.random.default_rng(3)
    normals = []
    for _ in range(2):
        normals.append(rng.standard_normal((256, 3)))
        rng.random((256, 5))
    nrm = np.concatenate(normals)
    # The truth is subtracted after the noise is added: equal to the last bits of a sum.
    assert np.allclose(a, nrm, rtol=0, atol=1e-12)
    on, _ = _box_series(_errors(correlation_s=0.4), n=512)
    assert not np.allclose(on, nrm, rtol=0, atol=1e-3)  # and the errors change it when on


def _errors(**kw):
    from standoff_mj.sensing.camera import BoxErrorParams

    return BoxErrorParams(**kw)


def test_box_errors_grow_with_the_box_correlate_and_bias():
    """size_fraction 0.05, correlation 0.4 s at 25 Hz, bias 2 px: the centre's noise is
    1 + 0.05 s_true px, its lag-1 correlation exp(-0.04 / 0.4), its mean the bias drawn from
    the camera stream's first child; the size's noise 1 + 0.05 s_true."""
    from standoff_mj.sensing.camera import BoxErrorParams

    err = BoxErrorParams(size_fraction=0.05, correlation_s=0.4, bias_px=2.0)
    a, s_true = _box_series(err)
    n, rho = len(a), math.exp(-0.04 / 0.4)
    sig = 1.0 + 0.05 * s_true
    bias = np.random.default_rng(3).spawn(1)[0].standard_normal(2) * 2.0
    # A Gauss-Markov series of n samples carries ~n (1 - rho) / (1 + rho) independent ones:
    # the sample std within 4 of its relative standard errors 1 / sqrt(2 n_eff), the mean
    # within 4 sigma sqrt(1 / n_eff) of the bias, the lag-1 correlation within 4 (1 - rho^2)
    # / sqrt(n) of rho.
    n_eff = n * (1 - rho) / (1 + rho)
    for j in (0, 1):
        x = a[:, j] - bias[j]
        assert abs(x.std() / sig - 1) < 4 / math.sqrt(2 * n_eff), (j, x.std(), sig)
        assert abs(x.mean()) < 4 * sig / math.sqrt(n_eff), (j, x.mean())
        r1 = np.corrcoef(x[:-1], x[1:])[0, 1]
        assert abs(r1 - rho) < 4 * (1 - rho**2) / math.sqrt(n), (j, r1)
    assert abs(a[:, 2].std() / sig - 1) < 4 / math.sqrt(2 * n_eff)
    assert s_true > 20  # the growth is what dominates: 0.05 s_true > 1 px


def test_box_error_keys_are_checked():
    from standoff_mj.config import scenario as sc

    with pytest.raises(sc.ScenarioError, match=r"camera.errors.size_fraction must be >= 0"):
        sc.apply_overrides(sc.load("paper-2d-moving"), ["camera.errors.size_fraction=-0.1"])
    s = sc.apply_overrides(sc.load("paper-2d-moving"), ["camera.errors.correlation_s=0.5"])
    assert s.camera.errors.correlation_s == 0.5 and s.camera.errors.active


# --------------------------------------------------------------------- measured noise (#26)
def test_the_filter_takes_the_detectors_measured_noise_unless_told():
    """No hand keys: the EKF's R is the model detector's own keys, or the rendered one's
    measured figures at its render size (interpolated in log height between the measured
    sizes, constant beyond); keys set in [ekf] win; a filter without a scenario, 1 px."""
    from standoff_mj.config import scenario as sc
    from standoff_mj.estimation.ekf_params import EKFParams
    from standoff_mj.sensing.detector_noise import (
        LEARNED_NOISE,
        RENDERED_NOISE,
        measurement_noise,
    )

    base = sc.load("paper-2d-moving")
    assert (base.ekf.pixel_noise_px, base.ekf.size_noise_px) == (None, None)
    p = base.ekf_params()
    assert (p.pixel_noise_px, p.size_noise_px) == (1.0, 1.0)  # the camera's keys
    noisy = sc.apply_overrides(base, ["camera.pixel_noise_px=2.5", "camera.size_noise_px=1.5"])
    assert (noisy.ekf_params().pixel_noise_px, noisy.ekf_params().size_noise_px) == (2.5, 1.5)
    for h, (pix, size) in RENDERED_NOISE.items():
        r = sc.apply_overrides(base, ['camera.detector="rendered"',
                                      f"camera.render_height={h}"])  # fmt: skip
        assert (r.ekf_params().pixel_noise_px, r.ekf_params().size_noise_px) == (pix, size)
    for h, (pix, size) in LEARNED_NOISE.items():  # the learned finder's own figures
        r = sc.apply_overrides(base, ['camera.detector="rendered"', 'camera.finder="learned"',
                                      f"camera.render_height={h}"])  # fmt: skip
        assert (r.ekf_params().pixel_noise_px, r.ekf_params().size_noise_px) == (pix, size)
    mid = measurement_noise(replace(CameraParams(), detector="rendered", render_height=339))
    w = (math.log(339) - math.log(240)) / (math.log(480) - math.log(240))  # 0.5
    assert mid[0] == pytest.approx(RENDERED_NOISE[240][0] + w * (0.42 - 0.58), rel=1e-12)
    big = measurement_noise(replace(CameraParams(), detector="rendered", render_height=2000))
    assert big == RENDERED_NOISE[480]
    told = sc.apply_overrides(base, ['camera.detector="rendered"', "ekf.size_noise_px=5.0"])
    assert (told.ekf_params().pixel_noise_px, told.ekf_params().size_noise_px) == (0.58, 5.0)
    assert EKFParams().resolved(None).pixel_noise_px == 1.0
    with pytest.raises(sc.ScenarioError, match=r"EKFParams.pixel_noise_px must be > 0"):
        sc.apply_overrides(base, ["ekf.pixel_noise_px=0"])


@pytest.mark.validate
def test_the_rendered_detectors_table_is_what_it_measures():
    """Another seed's orbit at 320x240 (120-240 s, ~3000 boxes, two orbits of 63 s: the box
    error depends on the car's aspect, which cycles with the orbit, so a window shorter
    than one orbit misses by 30 %) against the table's figures (seed 0's). Correlated
    errors (lag-1 0.3-0.55): the stds carry ~5 % (1 sigma) of sampling error; bound 20 %.
    The old default's 1 px size noise, or 1 px for the centre, fails it. make validate:
    a 240 s rendered run (~30 s here)."""
    import importlib.util
    from pathlib import Path

    from standoff_mj.sensing.detector_noise import RENDERED_NOISE

    path = Path(__file__).resolve().parent.parent / "validation" / "detector_noise.py"
    spec = importlib.util.spec_from_file_location("detector_noise_tool", path)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    m = tool.measure(320, 240, duration=240.0, seed=1, after=120.0)
    pix, size = RENDERED_NOISE[240]
    assert m["n"] > 2500
    centre = max(m["u"][1], m["v"][1])
    size_rms = math.hypot(m["size"][0], m["size"][1])
    assert abs(centre / pix - 1) < 0.20, (centre, pix)
    assert abs(size_rms / size - 1) < 0.20, (size_rms, size)
