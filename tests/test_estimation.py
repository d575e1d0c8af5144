"""Target EKF: accuracy, consistency (NIS/NEES), prediction, gating, variants, validation.

Synthetic geometry (no MuJoCo): the UAV flies a perfect circle about the TRUE target,
p_uav = p_target + 300 m (cos wt, sin wt) + (0, 0, 100 m), w = 10/300 rad/s, so for the
10 m/s target of ``paper-2d-moving`` its ground speed is |(10, 0) + 300 w (-sin, cos)| <= 20 m/s
(the simpler geometry allowed in place of the converged vector-field orbit). The gimbal aims
at the current estimate, the camera runs at its default rate, default noises (1 px centre and
size, 5 % misses); range ~316 m, so one raw back-projection is good to ~0.14 m across and
~0.44 m along the line of sight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.stats import chi2

from standoff_mj.estimation.ekf import EKFParams, TargetEKF, chi2_ppf
from standoff_mj.sensing.camera import Camera, CameraIntrinsics, CameraParams, back_project_to_plane
from standoff_mj.world.target import ConstantVelocity, RandomAcceleration

INTR = CameraIntrinsics(640, 480, math.radians(12.0))
I3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
MOUNT = (0.0, 0.0, -0.06)
R_B = 2.4  # bounding-sphere radius [m]
DZ = 0.75  # target centre height above its origin [m]
W_ORBIT = 10.0 / 300.0  # rad/s: UAV ground speed <= 10 + 300 w = 20 m/s
CUE_ERR = (12.0, -9.0, 0.0)  # hand-off error of the cue [m]: inside the 44 m x 33 m footprint
# After the first detection the velocity starts at 0 +- 5 m/s against a true 10 m/s; the
# filter's velocity settles in ~2 s (velocity std ~0.5 m/s from then on). Statistics skip the
# first 10 s, 5x that.
T_CONVERGE = 10.0


DEFAULT_EKF = EKFParams()
DEFAULT_CAMERA = CameraParams()


@dataclass
class Frame:
    t: float
    true_pos: tuple
    true_vel: tuple
    est_pos: tuple
    est_vel: tuple
    status: str
    detection: object
    accepted: bool | None
    nis: float
    nees: float
    std: tuple


def simulate(
    seed,
    duration,
    ekf_params=DEFAULT_EKF,
    cam_params=DEFAULT_CAMERA,
    truth=None,
    hover=False,
    gap=(math.inf, math.inf),
    tamper=None,
):
    """Closed loop camera -> EKF on the synthetic orbit; returns one Frame per camera frame.

    truth: a profile, or a callable rng -> profile (RandomAcceleration), default 10 m/s +x.
    hover: UAV fixed at (300, 0, 100) instead of orbiting. gap: [t0, t1) without updates.
    tamper: optional detection -> detection applied before the update.
    """
    truth_seq, cam_seq = np.random.SeedSequence(seed).spawn(2)
    if truth is None:
        truth = ConstantVelocity((0.0, 0.0, 0.0), (10.0, 0.0, 0.0))
    elif callable(truth) and not hasattr(truth, "state"):
        truth = truth(np.random.default_rng(truth_seq))
    cam = Camera(INTR, cam_params, MOUNT, R_B, np.random.default_rng(cam_seq))
    p0 = truth.state(0.0).position_w
    cue = tuple(a + b for a, b in zip(p0, CUE_ERR, strict=True))
    ekf = TargetEKF(ekf_params, INTR, DZ, cue, R_B)
    frames = []
    for k in range(round(duration * cam_params.rate_hz)):
        t = k / cam_params.rate_hz
        ts = truth.state(t)
        p = ts.position_w
        if hover:
            body = (300.0, 0.0, 100.0)
        else:
            wt = W_ORBIT * t
            body = (p[0] + 300.0 * math.cos(wt), p[1] + 300.0 * math.sin(wt), p[2] + 100.0)
        ekf.predict(t)
        e = ekf.estimate()
        aim = (e.position_w[0], e.position_w[1], e.position_w[2] + DZ)
        det = cam.capture_pose(t, body, I3, aim, (p[0], p[1], p[2] + DZ))
        accepted = None
        nis = math.nan
        if det is not None and not (gap[0] <= t < gap[1]):
            if tamper is not None:
                det = tamper(det)
            was = ekf.status
            accepted = ekf.update(det)
            if was not in ("searching", "lost"):
                nis = ekf.last_nis  # gated innovations only, accepted or not
        e = ekf.estimate()
        nees = ekf.nees(p, ts.velocity_w) if e.status != "searching" else math.nan
        frames.append(
            Frame(t, p, ts.velocity_w, e.position_w, e.velocity_w, e.status, det, accepted,
                  nis, nees, e.std)
        )  # fmt: skip
    return frames, ekf


def _horiz_err(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


def rmse(frames, t0=T_CONVERGE):
    """Horizontal position and velocity RMSE of the estimate after t0."""
    sel = [f for f in frames if f.t >= t0]
    ep = math.sqrt(np.mean([_horiz_err(f.est_pos, f.true_pos) ** 2 for f in sel]))
    ev = math.sqrt(np.mean([_horiz_err(f.est_vel, f.true_vel) ** 2 for f in sel]))
    return ep, ev


def raw_rmse(frames, t0=T_CONVERGE):
    """RMSE of the raw back-projected (true, non-outlier) detections after t0."""
    err = []
    for f in frames:
        d = f.detection
        if f.t >= t0 and d is not None and not d.is_outlier:
            g = back_project_to_plane(d, INTR, DZ)
            err.append(_horiz_err(g, f.true_pos) ** 2)
    return math.sqrt(np.mean(err))


# ----------------------------------------------------------------------------- basics


@pytest.mark.parametrize("dof", [1, 2, 3, 4])
def test_chi2_ppf_matches_scipy(dof):
    for p in (0.025, 0.5, 0.95, 0.997):
        assert chi2_ppf(p, dof) == pytest.approx(chi2.ppf(p, dof), rel=1e-10)  # bisection to 1e-13


def test_searching_estimate_is_the_cue():
    ekf = TargetEKF(EKFParams(), INTR, DZ, (100.0, 50.0, 0.0))
    ekf.predict(0.0)
    ekf.predict(1.0)
    e = ekf.estimate()
    assert e.status == "searching"
    assert e.position_w == (100.0, 50.0, 0.0) and e.velocity_w == (0.0, 0.0, 0.0)
    assert e.std[0] == 50.0 and e.std[2] == 0.0  # cue std; known height in 2-D
    assert e.t == 1.0


def _h_camera(x, det, age, dim, plane_z):
    """Reference measurement function: project the centre at capture time."""
    d = dim
    p = [x[i] - x[d + i] * age for i in range(d)]
    if d == 2:
        p.append(plane_z)
    u, v, _ = INTR.project(tuple(p), det.cam_pos_w, det.R_wc)
    return np.array([u, v, 2 * INTR.f_px * R_B / math.dist(p, det.cam_pos_w)])


@pytest.mark.parametrize("dim", [2, 3])
def test_camera_jacobian_matches_finite_differences(dim):
    frames, ekf = simulate(3, 2.0, EKFParams(dim=dim), CameraParams(rate_hz=20.0, latency_s=0.1))
    det = next(f.detection for f in reversed(frames) if f.detection is not None)
    age = ekf.t - det.t_capture + 0.05  # exercise the velocity columns with a non-zero age
    assert ekf._camera_model(det, age)
    x = ekf.state_vector()
    h0 = _h_camera(x, det, age, dim, DZ)
    assert np.allclose(ekf._hx.ravel(), h0, rtol=0, atol=1e-9)
    num = np.empty_like(ekf._H)
    for j in range(2 * dim):
        step = 1e-4  # central difference: truncation ~ step^2 |h'''| ~ 1e-8 * |H| / rho^2
        xp, xm = x.copy(), x.copy()
        xp[j] += step
        xm[j] -= step
        num[:, j] = (_h_camera(xp, det, age, dim, DZ) - _h_camera(xm, det, age, dim, DZ)) / (
            2 * step
        )
    # |H| ~ f / rho ~ 7 px/m; rounding eps |u| / step ~ 1e-9: 1e-6 relative is far above both
    assert np.allclose(ekf._H, num, rtol=1e-6, atol=1e-9)


def test_ground_measurement_covariance_matches_monte_carlo():
    """R of the back-projected position = G diag(sigma^2) G^T: check against sampling."""
    frames, ekf = simulate(4, 1.0, EKFParams(measurement="ground"))
    det = next(f.detection for f in frames if f.detection is not None)
    pos, cov = ekf._pseudo_position(det)
    rng = np.random.default_rng(0)
    n = 20000
    pts = np.array(
        [
            back_project_to_plane(replace(det, u_px=det.u_px + a, v_px=det.v_px + b), INTR, DZ)[:2]
            for a, b in rng.standard_normal((n, 2))
        ]
    )
    assert np.allclose(pts.mean(axis=0), pos, atol=5 * 0.5 / math.sqrt(n))  # 5 sigma of a mean
    # sample covariance: each entry's relative std error ~ sqrt(2/n) = 1 % -> 5 % (5 sigma),
    # plus the first-order linearisation (pixel angle 4e-4 rad: < 0.1 %)
    emp = np.cov(pts.T)
    c = np.reshape(cov, (2, 2))
    scale = math.sqrt(c[0, 0] * c[1, 1])
    assert np.allclose(emp, c, atol=0.05 * scale)


# ----------------------------------------------------------------------------- accuracy


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_accuracy_on_the_moving_target_orbit(seed):
    frames, ekf = simulate(seed, 60.0)
    ep, ev = rmse(frames)
    raw = raw_rmse(frames)
    print(
        f"seed {seed}: EKF {ep:.3f} m vs raw {raw:.3f} m (ratio {ep / raw:.3f}), vel {ev:.3f} m/s"
    )
    # a filter worth running must at least halve the per-frame back-projection error
    assert ep <= 0.5 * raw
    # spec: velocity good to better than 1 m/s (10 % of the target speed) after convergence
    assert ev < 1.0
    assert all(f.status == "tracking" for f in frames if f.t >= T_CONVERGE)


def test_ground_variant_works_and_compares():
    frames_c, _ = simulate(0, 60.0)
    frames_g, _ = simulate(0, 60.0, EKFParams(measurement="ground"))
    (ep_c, ev_c), (ep_g, ev_g) = rmse(frames_c), rmse(frames_g)
    raw = raw_rmse(frames_g)
    print(
        f"camera {ep_c:.3f} m {ev_c:.3f} m/s | ground {ep_g:.3f} m {ev_g:.3f} m/s | raw {raw:.3f}"
    )
    assert ep_g <= 0.5 * raw and ev_g < 1.0  # same requirements as the camera variant
    # Same detections; to first order the two are the same linear-Gaussian update (the size
    # adds ~9 m range information, negligible against 0.44 m): within 10 %.
    assert ep_g == pytest.approx(ep_c, rel=0.1)


def test_3d_filter_tracks_the_climbing_target():
    truth = ConstantVelocity((0.0, 0.0, 0.0), (10.0, 0.0, 2.0))  # paper section 6.3
    sel = []
    for seed in range(5):
        frames, _ = simulate(seed, 60.0, EKFParams(dim=3), truth=truth)
        sel += [f for f in frames if f.t >= T_CONVERGE]
    ep = math.sqrt(np.mean([_horiz_err(f.est_pos, f.true_pos) ** 2 for f in sel]))
    ez = math.sqrt(np.mean([(f.est_pos[2] - f.true_pos[2]) ** 2 for f in sel]))
    ev = math.sqrt(np.mean([np.sum(np.subtract(f.est_vel, f.true_vel) ** 2) for f in sel]))
    sp = math.sqrt(np.mean([f.std[0] ** 2 + f.std[1] ** 2 for f in sel]))
    sz = math.sqrt(np.mean([f.std[2] ** 2 for f in sel]))
    print(f"3-D: horizontal {ep:.3f} m (std {sp:.3f}), z {ez:.3f} m (std {sz:.3f}), {ev:.3f} m/s")
    # Range comes only from the box size (sigma_rho = rho sigma_s / s ~ 9 m per frame), so 3-D
    # is much looser than 2-D; but the errors must match what the filter claims. The truth
    # (constant velocity) is tamer than the q = 0.5 model, so the claimed std bounds the RMSE,
    # up to the sampling spread of a pooled RMSE (5 runs x ~10 correlation times: ~7 %; 25 %
    # = 3.5 sigma).
    assert ep <= 1.25 * sp and ez <= 1.25 * sz
    assert ev < 1.0  # same velocity requirement as in 2-D


# ----------------------------------------------------------------------------- consistency


def _consistency(n_runs, q, hover, dim=2, measurement="camera", duration=30.0):
    """Monte Carlo NEES (per-instant run average) and NIS (pooled) with chi-square bounds."""
    n_x = 2 * dim
    nees = []
    nis = []
    for i in range(n_runs):
        v0 = (0.0, 0.0, 0.0) if hover else (10.0, 0.0, 0.0)

        def truth(rng, v0=v0):
            return RandomAcceleration((0.0, 0.0, 0.0), v0, q, 0.05, duration + 1.0, rng, dim)

        params = EKFParams(dim=dim, measurement=measurement, accel_intensity=q)
        frames, _ = simulate(1000 + i, duration, params, truth=truth, hover=hover)
        sel = [f for f in frames if f.t >= T_CONVERGE]
        nees.append([f.nees for f in sel])
        nis.extend(f.nis for f in sel if not math.isnan(f.nis))
    nees_k = np.mean(nees, axis=0)  # N-run average at each instant: N * it ~ chi2(N n_x)
    lo, hi = chi2.ppf([0.025, 0.975], n_runs * n_x) / n_runs
    n_z = 3 if measurement == "camera" else dim
    m = len(nis)
    nis_lo, nis_hi = chi2.ppf([0.025, 0.975], m * n_z) / m
    frac = float(np.mean((nees_k >= lo) & (nees_k <= hi)))
    return float(nees_k.mean()), (lo, hi), frac, float(np.mean(nis)), (nis_lo, nis_hi)


@pytest.mark.parametrize(
    ("case", "q", "hover", "dim", "n_runs"),
    [
        ("static: hovering UAV, slow random target", 0.01, True, 2, 30),
        ("moving orbit", 0.5, False, 2, 30),
        ("moving orbit, 3-D filter", 0.5, False, 3, 20),
    ],
)
def test_nees_and_nis_consistency(case, q, hover, dim, n_runs):
    """Truth = RandomAcceleration with the filter's own q (the exact process model).

    NEES: N * (run-average at one instant) ~ chi2(N n); its time average has the same mean
    and no larger variance, so the per-instant 95 % bounds are conservative for it.
    NIS: innovations of a consistent filter are white and independent across runs, so the
    sum of all M pooled NIS values ~ chi2(M n_z): the time-averaged NIS gets those bounds.
    """
    nees, (lo, hi), frac, nis, (nlo, nhi) = _consistency(n_runs, q, hover, dim)
    print(
        f"{case}: NEES {nees:.3f} in [{lo:.3f}, {hi:.3f}] ({frac:.0%} of instants inside); "
        f"NIS {nis:.4f} in [{nlo:.4f}, {nhi:.4f}]"
    )
    assert lo <= nees <= hi
    assert nlo <= nis <= nhi


def test_ground_variant_consistency():
    nees, (lo, hi), frac, nis, (nlo, nhi) = _consistency(20, 0.5, False, measurement="ground")
    print(
        f"ground: NEES {nees:.3f} in [{lo:.3f}, {hi:.3f}]; NIS {nis:.4f} in [{nlo:.4f}, {nhi:.4f}]"
    )
    assert lo <= nees <= hi
    # R is evaluated at the measured (noisy) pixel: a second-order effect (4e-4 rad), and
    # the pooled bound is tight (+-2 %), so this checks the propagated R to ~2 %.
    assert nlo <= nis <= nhi


# ----------------------------------------------------------------------------- prediction


def test_prediction_through_a_gap_constant_velocity_truth_is_exact():
    """Pure prediction of a constant-velocity model: with a constant-velocity truth the error
    evolves exactly as e_p(t1) = e_p(t0) + (t1 - t0) e_v(t0)."""
    params = EKFParams(lost_after_s=10.0)
    frames, _ = simulate(5, 35.0, params, gap=(20.0, 25.0))
    before = max((f for f in frames if f.t < 20.0 and f.accepted), key=lambda f: f.t)
    end = max((f for f in frames if f.t < 25.0), key=lambda f: f.t)
    e0 = np.subtract(before.est_pos, before.true_pos)[:2]
    ev0 = np.subtract(before.est_vel, before.true_vel)[:2]
    e1 = np.subtract(end.est_pos, end.true_pos)[:2]
    # float rounding of ~350 m coordinates over ~100 predict steps: < 1e-9 m
    assert np.allclose(e1, e0 + (end.t - before.t) * ev0, atol=1e-9)


def test_prediction_through_a_gap_random_truth_and_recovery():
    q = 0.5
    params = EKFParams(lost_after_s=10.0, accel_intensity=q)
    gap = (20.0, 25.0)

    def truth(rng):
        return RandomAcceleration((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), q, 0.05, 41.0, rng)

    for seed in range(3):
        frames, ekf = simulate(20 + seed, 40.0, params, truth=truth, gap=gap)
        before = max((f for f in frames if f.t < gap[0] and f.accepted), key=lambda f: f.t)
        end = max((f for f in frames if f.t < gap[1]), key=lambda f: f.t)
        dt = end.t - before.t
        ep0 = _horiz_err(before.est_pos, before.true_pos)
        ev0 = _horiz_err(before.est_vel, before.true_vel)
        ep1 = _horiz_err(end.est_pos, end.true_pos)
        # e_p(t1) = e_p(t0) + dt e_v(t0) - w, w = the truth's integrated white accel,
        # per axis N(0, q dt^3 / 3); |w| (2 axes) < sqrt(chi2_2(0.997)) sigma with p 0.997.
        slack = math.sqrt(chi2.ppf(0.997, 2)) * math.sqrt(q * dt**3 / 3.0)
        print(f"gap seed {seed}: |e_p| {ep0:.2f} -> {ep1:.2f} m <= {ep0 + dt * ev0 + slack:.2f}")
        assert ep1 <= ep0 + dt * ev0 + slack
        in_gap = [f.status for f in frames if gap[0] + 0.3 <= f.t < gap[1]]
        assert set(in_gap) == {"coasting"}  # > coast_after_s (0.25 s) since the last update
        after = [f for f in frames if f.t >= gap[1] and f.detection is not None]
        assert after[0].accepted  # the predicted track still gates the returning target in
        assert after[0].status == "tracking"
        # recovered: 5 s after the gap the error is back at the steady-state level (RMSE
        # ~0.2 m; the gap leaves its own ~5 m error to be re-absorbed): < 1 m
        late = [f for f in frames if f.t >= gap[1] + 5.0]
        assert max(_horiz_err(f.est_pos, f.true_pos) for f in late) < 1.0


def test_lost_track_reinitialises():
    frames, ekf = simulate(6, 35.0, EKFParams(), gap=(15.0, 20.0))  # lost_after_s = 3
    st = {round(f.t, 2): f.status for f in frames}
    assert st[15.2] == "tracking" or st[15.2] == "coasting"
    assert st[17.52] == "coasting"  # 2.5 s without an update (frames every 40 ms)
    assert st[18.52] == "lost"  # > 3 s
    first = next(f for f in frames if f.t >= 20.0 and f.detection is not None)
    assert first.accepted and first.status == "tracking"  # re-initialised on it
    assert math.isnan(first.nis)  # an initialisation, not a gated update
    ep, ev = rmse(frames, t0=30.0)
    assert ep < 0.5 and ev < 1.0  # back to steady state (0.2 m, 0.3 m/s) 10 s later


# ----------------------------------------------------------------------------- outliers


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_outliers_are_gated(seed):
    clean, _ = simulate(seed, 60.0)
    dirty, ekf = simulate(seed, 60.0, cam_params=CameraParams(outlier_probability=0.05))
    n_out = sum(1 for f in dirty if f.detection is not None and f.detection.is_outlier)
    n_acc = sum(
        1 for f in dirty if f.detection is not None and f.detection.is_outlier and f.accepted
    )
    ep_clean, _ = rmse(clean)
    ep_dirty, _ = rmse(dirty)
    print(f"seed {seed}: {n_out} outliers, {n_acc} accepted; RMSE {ep_clean:.3f} -> {ep_dirty:.3f}")
    assert n_out > 30  # ~5 % of ~1140 detections: the test has outliers to reject
    # An outlier uniform in the 640x480 image falls inside the NIS < 14.2 gate (an ellipse of
    # ~pi * 14.2 * 1.2 px^2 ~ 55 px^2, before the size check) with p ~ 2e-4: expected < 0.02.
    assert n_acc == 0
    # Same seed -> same noise on the true detections; only the lost 5 % of updates differ.
    assert ep_dirty <= 1.2 * ep_clean


# ----------------------------------------------------------------------------- latency


def test_latency_is_compensated():
    cam = CameraParams(rate_hz=20.0, latency_s=0.15)  # 3 frames
    frames, _ = simulate(7, 60.0, cam_params=cam)
    stale, _ = simulate(
        7, 60.0, cam_params=cam, tamper=lambda d: replace(d, t_capture=d.t_capture + 0.15)
    )
    ep, ev = rmse(frames)
    ep_stale, _ = rmse(stale)
    print(f"latency 0.15 s: compensated {ep:.3f} m vs ignored {ep_stale:.3f} m")
    # with h(x) = project(p - v age) the estimate is as good as without latency (0.2 m);
    # ignoring the age lags by v * age = 1.5 m along track
    assert ep < 0.5 and ev < 1.0
    assert ep_stale > 1.0


# ----------------------------------------------------------------------------- misc


def test_determinism():
    a, _ = simulate(11, 20.0, cam_params=CameraParams(outlier_probability=0.05))
    b, _ = simulate(11, 20.0, cam_params=CameraParams(outlier_probability=0.05))
    c, _ = simulate(12, 20.0, cam_params=CameraParams(outlier_probability=0.05))
    key = [(f.detection, f.est_pos, f.est_vel, f.status) for f in a]
    assert key == [(f.detection, f.est_pos, f.est_vel, f.status) for f in b]  # bit-identical
    assert key != [(f.detection, f.est_pos, f.est_vel, f.status) for f in c]


def test_reset_forgets_the_track():
    frames, ekf = simulate(0, 5.0)
    assert ekf.status == "tracking" and ekf.n_accepted > 50
    ekf.reset()
    e = ekf.estimate()
    assert e.status == "searching" and e.position_w == tuple(np.add((0, 0, 0), CUE_ERR))
    assert ekf.n_accepted == 0


@pytest.mark.parametrize(
    ("kwargs", "field", "bad"),
    [
        ({"dim": 4}, "dim", "4"),
        ({"measurement": "radar"}, "measurement", "'radar'"),
        ({"accel_intensity": 0.0}, "accel_intensity", "0.0"),
        ({"init_velocity_std": -1.0}, "init_velocity_std", "-1.0"),
        ({"gate_probability": 1.0}, "gate_probability", "1.0"),
        ({"lost_after_s": 0.0}, "lost_after_s", "0.0"),
        ({"coast_after_s": 5.0}, "coast_after_s", "5.0"),
        ({"pixel_noise_px": 0.0}, "pixel_noise_px", "0.0"),
        ({"size_noise_px": -2.0}, "size_noise_px", "-2.0"),
        ({"pose_misalignment_std_rad": -1e-3}, "pose_misalignment_std_rad", "-0.001"),
    ],
)
def test_bad_ekf_params_name_the_value(kwargs, field, bad):
    with pytest.raises(ValueError) as err:
        EKFParams(**kwargs)
    assert field in str(err.value) and bad in str(err.value)


def test_ekf_params_for_camera_and_bad_time():
    p = EKFParams.for_camera(CameraParams(pixel_noise_px=2.0, size_noise_px=0.5), dim=3)
    assert (p.pixel_noise_px, p.size_noise_px, p.dim) == (2.0, 0.5, 3)
    with pytest.raises(ValueError, match="pixel_noise_px"):  # a noise-free camera: R singular
        EKFParams.for_camera(CameraParams(pixel_noise_px=0.0))
    ekf = TargetEKF(EKFParams(), INTR, DZ, (0.0, 0.0, 0.0))
    ekf.predict(5.0)
    with pytest.raises(ValueError, match="before the filter time"):
        ekf.predict(4.0)


def test_fast_update_equals_filterpy_update():
    """The subclass's update is filterpy's own to rounding (only the 3x3 inverse differs)."""
    from filterpy.kalman import ExtendedKalmanFilter

    from standoff_mj.estimation.ekf import _EKF

    rng = np.random.default_rng(0)
    a, b = ExtendedKalmanFilter(4, 3), _EKF(4, 3)
    x = rng.normal(size=(4, 1))
    p0 = rng.normal(size=(4, 4))
    p0 = p0 @ p0.T + np.eye(4)
    h = rng.normal(size=(3, 4))
    r = np.diag([1.0, 2.0, 0.5])
    z = rng.normal(size=(3, 1))
    for f in (a, b):
        f.x, f.P = x.copy(), p0.copy()
        f.update(z, lambda s: h, lambda s: h @ s, R=r)
    # float64 rounding through a handful of 4x4 products: 1e-12 relative.
    np.testing.assert_allclose(b.x, a.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.P, a.P, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.SI, a.SI, rtol=1e-12)


def _rotvec(r):
    """Rotation matrix of the rotation vector r (Rodrigues)."""
    r = np.asarray(r, dtype=float)
    a = float(np.linalg.norm(r))
    k = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    return np.eye(3) + math.sin(a) / a * k + (1.0 - math.cos(a)) / (a * a) * (k @ k)


POSE_EKF = dict(pose_horizontal_std_m=0.8, pose_vertical_std_m=0.6, pose_tilt_std_rad=0.004,
                pose_yaw_std_rad=0.015, pose_misalignment_std_rad=0.0035)  # fmt: skip


@pytest.mark.parametrize("dim", [2, 3])
def test_pose_state_jacobian_matches_finite_differences_and_geometry(dim):
    """With the 6 world pose states and the 3 camera-frame misalignment states: (1) the
    analytic H equals a central difference of the filter's own h(x) in every column;
    (2) h(x) with the misalignment state s = -m equals the exact projection through the
    misaligned camera R_wc Exp(m) to second order in m (the model is first order)."""
    params = EKFParams(dim=dim, **POSE_EKF)
    frames, ekf = simulate(3, 2.0, params, CameraParams(rate_hz=20.0, latency_s=0.1))
    det = next(f.detection for f in reversed(frames) if f.detection is not None)
    age = ekf.t - det.t_capture + 0.05
    nt = 2 * dim
    x0 = ekf.state_vector()
    assert x0.size == nt + 9
    x0[nt:] = (0.3, -0.2, 0.4, 0.004, -0.003, 0.01, 0.003, -0.002, 0.0025)

    def h(x):
        ekf._kf.x = x.reshape(-1, 1).copy()
        assert ekf._camera_model(det, age)
        return ekf._hx.ravel().copy()

    h(x0)
    H = ekf._H.copy()
    num = np.empty_like(H)
    for j in range(x0.size):
        step = 1e-4 if j < nt + 3 else 1e-6  # metres / radians: truncation ~ step^2 |h'''|
        xp, xm = x0.copy(), x0.copy()
        xp[j] += step
        xm[j] -= step
        num[:, j] = (h(xp) - h(xm)) / (2 * step)
    # |H| up to f ~ 2300 px/rad on the angle columns; rounding eps |u| / 1e-6 ~ 1e-7 px/rad
    assert np.allclose(H, num, rtol=1e-6, atol=1e-6)

    # (2) geometry: only the misalignment on, the true camera is R_wc Exp(m).
    m = np.array([0.003, -0.002, 0.0025])
    x = x0.copy()
    x[nt:] = 0.0
    x[nt + 6 :] = -m
    hm = h(x)
    R_true = np.reshape(det.R_wc, (3, 3)) @ _rotvec(m)
    plane_z = ekf.cue_position_w[2] + ekf.target_center_height_m  # the 2-D centre plane
    p = [x[i] - x[dim + i] * age for i in range(dim)] + ([] if dim == 3 else [plane_z])
    u, v, _ = INTR.project(tuple(p), det.cam_pos_w, tuple(R_true.ravel().tolist()))
    # Second-order error: f |m|^2 ~ 2300 px * 2e-5 = 0.05 px; first order would be ~10 px.
    assert abs(hm[0] - u) < 0.05 and abs(hm[1] - v) < 0.05
    assert abs(h(x0 * np.r_[np.ones(nt), np.zeros(9)])[0] - u) > 1.0  # m matters


def test_estimate_errors_split_by_track_status():
    """#15: metrics.json reports the horizontal error while tracking apart from coasting and
    lost time (a lost track's extrapolation drifts; the run-wide figure mixes both)."""
    from standoff_mj.app.estimate import estimate_errors
    from standoff_mj.sim.log import Log

    t = np.arange(0.0, 100.0, 0.5)  # 200 samples; t >= 20 s from index 40
    n = len(t)
    status = np.full(n, 1.0)  # tracking
    status[:10] = 0.0  # searching (before 20 s: left out of the horizontal figures)
    status[100:120] = 2.0  # coasting
    status[120:160] = 3.0  # lost
    err = np.zeros((n, 3))
    err[:, 0] = np.where(status == 1.0, 0.3, 0.0)  # tracked: 0.3 m east
    err[status == 2.0, 1] = 4.0  # coasting: 4 m north
    err[status == 3.0, :2] = [60.0, 80.0]  # lost: 100 m off
    err[:, 2] = 7.0  # unobserved height: in the 3-D figures only
    zeros = np.zeros((n, 3))
    arrays = {"t": t, "track_status": status, "target_pos": zeros, "target_vel": zeros,
              "target_est_pos": err, "target_est_vel": zeros}  # fmt: skip
    est = estimate_errors(Log(arrays))
    d = est.to_dict()["horizontal_by_status"]
    assert set(d) == {"tracking", "coasting", "lost"}  # no searching sample after 20 s
    assert d["tracking"] == {"horizontal_rmse": pytest.approx(0.3), "horizontal_max": 0.3, "n": 100}
    assert d["coasting"]["horizontal_rmse"] == pytest.approx(4.0) and d["coasting"]["n"] == 20
    assert d["lost"]["horizontal_rmse"] == pytest.approx(100.0) and d["lost"]["n"] == 40
    assert est.status_rmse("tracking") == pytest.approx(0.3)
    assert math.isnan(est.status_rmse("searching"))
    # The parts recombine into the run-wide horizontal figure (same samples, same weights).
    total = sum(v["n"] * v["horizontal_rmse"] ** 2 for v in d.values())
    assert est.n_horizontal == 160 and total == pytest.approx(160 * est.horizontal_rmse**2)
