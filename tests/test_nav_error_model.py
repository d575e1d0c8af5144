"""Issue #12, fourth pass: the navigator's linear error model (NavErrorModel) and the target
EKF's ``pose_model = "navigator"``, which carries the navigator's error states and moves them
with the navigator's own error transition between detections."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from standoff_mj.estimation.ekf import EKFParams
from standoff_mj.sensing.camera import CameraParams
from standoff_mj.signals import NavErrorModel
from tests.test_estimation import POSE_EKF, simulate

N = 23  # the navigator's error states
POS, ATT = 0, 6


def _chain(seed: int):
    """A synthetic navigator error model per call: cov C_k and transition A_k with C_k =
    A_k C_{k-1} A_k^T + Q_k (a stable A near I that couples the states, Q > 0)."""
    rng = np.random.default_rng(seed)
    sd = np.r_[[0.8, 0.8, 0.6], [0.05] * 3, [0.002, 0.002, 0.004], [1e-4] * 14]
    L = np.diag(sd) @ (np.eye(N) + 0.1 * rng.standard_normal((N, N)))
    state = {"C": L @ L.T, "t": math.nan}

    def tamper(det):
        A = 0.995 * np.eye(N) + 0.002 * rng.standard_normal((N, N))
        G = np.diag(sd) * 0.05 * rng.standard_normal((N, N))
        C = A @ state["C"] @ A.T + G @ G.T
        m = NavErrorModel(det.t_capture, state["t"], N, C.copy(), A.copy(), POS, ATT)
        state.update(C=C, t=det.t_capture, A=A, C_prev=state["C"])
        return replace(det, nav_error=m)

    return tamper, state


NAV_EKF = dict(POSE_EKF, pose_model="navigator")


@pytest.mark.parametrize("dim", [2, 3])
def test_navigator_pose_states_jacobian_matches_finite_differences(dim):
    """The pose block is the navigator's 23 states: H on its position and attitude columns
    is the analytic one (central difference of h in every column), zero on the others."""
    tamper, _ = _chain(1)
    params = EKFParams(dim=dim, **NAV_EKF)
    frames, ekf = simulate(3, 2.0, params, CameraParams(rate_hz=20.0, latency_s=0.1),
                           tamper=tamper)  # fmt: skip
    det = next(f.detection for f in reversed(frames) if f.detection is not None)
    det = tamper(det)
    age = ekf.t - det.t_capture + 0.05
    nt = 2 * dim
    x0 = ekf.state_vector()
    assert x0.size == nt + N + 3
    x0[nt + POS : nt + POS + 3] = (0.3, -0.2, 0.4)
    x0[nt + ATT : nt + ATT + 3] = (0.004, -0.003, 0.01)
    x0[nt + N :] = (0.003, -0.002, 0.0025)

    def h(x):
        ekf._kf.x = x.reshape(-1, 1).copy()
        assert ekf._camera_model(det, age)
        return ekf._hx.ravel().copy()

    h(x0)
    H = ekf._H.copy()
    num = np.empty_like(H)
    for j in range(x0.size):
        step = 1e-6 if (nt + ATT <= j < nt + ATT + 3 or j >= nt + N) else 1e-4
        xp, xm = x0.copy(), x0.copy()
        xp[j] += step
        xm[j] -= step
        num[:, j] = (h(xp) - h(xm)) / (2 * step)
    # As in test_pose_state_jacobian_matches_finite_differences_and_geometry: |H| up to
    # ~2300 px/rad, rounding / step ~ 1e-7.
    assert np.allclose(H, num, rtol=1e-6, atol=1e-6)
    others = [nt + j for j in range(N) if not (POS <= j < POS + 3 or ATT <= j < ATT + 3)]
    assert not H[:, others].any()  # velocity, bias errors: not seen by the camera


def test_follow_step_is_the_navigator_transition():
    """Between detections the block moves as b2 = A b1 - w: x_b <- A x_b and
    P <- T P T^T + (C2 - A C1 A^T), T = diag(I, A, I) (to rounding)."""
    tamper, st = _chain(2)
    params = EKFParams(dim=2, **NAV_EKF)
    frames, ekf = simulate(4, 1.0, params, tamper=tamper)
    assert ekf.status == "tracking" and ekf.n_nav_chain_breaks == 0
    x1, P1 = ekf.state_vector(), ekf.covariance()
    det = replace(
        next(f.detection for f in reversed(frames) if f.detection is not None), t_capture=ekf.t
    )  # no prediction: only the follow step acts
    det = tamper(det)
    ekf._follow_nav(det.nav_error)
    A, C1, C2 = st["A"], st["C_prev"], st["C"]
    b = 4
    T = np.eye(P1.shape[0])
    T[b : b + N, b : b + N] = A
    P_ref = T @ P1 @ T.T
    P_ref[b : b + N, b : b + N] += C2 - A @ C1 @ A.T
    # P entries up to 0.64 m^2; a dozen 30x30 products: 1e-12 relative.
    np.testing.assert_allclose(ekf.covariance(), P_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ekf.state_vector(), T @ x1, rtol=1e-12, atol=1e-15)
    # A model that does not start where the block is (a detection in between was lost):
    # the per-axis fallback, counted.
    det2 = tamper(det)
    ekf._follow_nav(replace(det2.nav_error, t_prev=det2.nav_error.t_prev - 1.0))
    assert ekf.n_nav_chain_breaks == 1


def test_navigator_pose_model_needs_the_error_model():
    params = EKFParams(dim=2, **NAV_EKF)
    with pytest.raises(ValueError, match="nav_error"):
        simulate(5, 0.5, params)
    with pytest.raises(ValueError) as err:
        EKFParams(pose_model="kalman")
    assert "pose_model" in str(err.value) and "'kalman'" in str(err.value)


def test_scenario_pose_model_keys_named():
    import standoff_mj
    from standoff_mj.config.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="ekf.pose_model"):
        standoff_mj.load_scenario("paper-2d-moving-real", ["navigation.source='truth'"])
    with pytest.raises(ScenarioError, match="ekf: EKFParams.pose_model .*'kalman'"):
        standoff_mj.load_scenario("paper-2d-moving-real", ["ekf.pose_model='kalman'"])


def _true_error(nav, mujoco):
    """truth - estimate of all 23 navigator states, from the sensors' own error processes.
    Position and velocity from the GNSS's truth (the imu site's sensors, as the navigator
    sees them), attitude from the free joint's current quaternion (the one the camera's
    true pose uses; the sensors' frame is one physics step older)."""
    from standoff_mj.estimation.nav import attitude_error

    d = nav.gnss.data
    m = d.model
    body = m.site_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "imu")]
    a = m.jnt_qposadr[m.body_jntadr[body]]  # the vehicle's free joint
    be = nav.baro.error
    return np.r_[d.sensordata[nav.gnss.position_slice] - nav.p,
                 d.sensordata[nav.gnss.velocity_slice] - nav.v,
                 attitude_error(d.qpos[a + 3 : a + 7], np.array(nav.q)),
                 np.array(nav.imu.gyro_error.bias) - nav.bg,
                 np.array(nav.imu.accel_error.bias) - nav.ba, nav.mag.error.bias - nav.bm,
                 nav.gnss.bias - nav.bn, be.bias[0] - be.turn_on[0] - nav.bh,
                 be.turn_on[0] - nav.bo]  # fmt: skip


@pytest.fixture(scope="module")
def error_record():
    """(t, C, A, true error) at every detection of paper-3d-real, seed 0, 60 s (the
    approach: a 700 m descent, the strongest manoeuvres of the three presets)."""
    import mujoco

    import standoff_mj
    from standoff_mj.estimation import nav as N_

    rec = []
    orig = N_.InsGnssNavigator.take_error_model

    def take(self):
        m = orig(self)
        rec.append((m.t, np.reshape(m.covariance, (N, N)), np.reshape(m.transition, (N, N)),
                    _true_error(self, mujoco)))  # fmt: skip
        return m

    mp = pytest.MonkeyPatch()
    mp.setattr(N_.InsGnssNavigator, "take_error_model", take)
    try:
        standoff_mj.run(standoff_mj.load_scenario("paper-3d-real", ["duration=60"]))
    finally:
        mp.undo()
    return rec


def _increment_ratio(rec, k, identity=False):
    """Per component (position, attitude): mean true (e2 - A e1)^2 over the model's
    C2 - A C1 A^T, for increments of k detections after t = 10 s."""
    idx = [POS, POS + 1, POS + 2, ATT, ATT + 1, ATT + 2]
    w2, q = [], []
    for i in range(0, len(rec) - k, k):
        if rec[i][0] < 10.0:
            continue
        A = np.eye(N)
        if not identity:
            for j in range(i + 1, i + k + 1):
                A = rec[j][2] @ A
        w = rec[i + k][3] - A @ rec[i][3]
        Q = rec[i + k][1] - A @ rec[i][1] @ A.T
        w2.append(w[idx] ** 2)
        q.append(np.abs(np.diag(Q)[idx]))
    return np.mean(w2, axis=0) / np.mean(q, axis=0), len(w2)


def test_navigator_error_transition_predicts_its_true_error_increments(error_record):
    """e(t2) = A e(t1) + w with cov w = C2 - A C1 A^T: the true increments of the camera-pose
    errors (navigator position, attitude) match the model over one and over 20 detections."""
    for k in (1, 20):
        ratio, n = _increment_ratio(error_record, k)
        # n independent increments per component: the ratio's std is sqrt(2 / n) (0.04 for
        # k = 1, n ~ 1000; 0.18 for k = 20, n ~ 60); 4 sigma.
        tol = 4.0 * math.sqrt(2.0 / n)
        assert np.all(np.abs(ratio - 1.0) < tol), (k, ratio, tol)
    # The same statistic with A = I (the error assumed to persist between detections, what
    # a fixed-correlation model does) is far off: it can fail.
    bad, _ = _increment_ratio(error_record, 20, identity=True)
    assert np.max(np.abs(bad - 1.0)) > 1.0, bad


def _long_range_start_nees(params: EKFParams, n_draws: int, n_frames: int) -> np.ndarray:
    """6-dof NEES after ``n_frames`` camera frames of a track started from the cue at the
    paper-3d-real hand-off geometry (camera at (800, 800, 800) m, a static target centre at
    (0, 0, DZ) at t = 0, 1386 m: an 8 px box of R_B = 2.4 m), one draw each of the target's
    velocity (from the filter's prior, init_velocity_std per axis), the cue error
    (cue_position_std_m per axis), a constant reported-pose error (the EKF's own pose
    figures) and the 1 px box noise per frame."""
    from standoff_mj.estimation.ekf import TargetEKF
    from standoff_mj.sensing.camera import rotation_pan_tilt
    from standoff_mj.sensing.pose_kernel import rotvec_mat
    from standoff_mj.signals import Detection
    from tests.test_estimation import DZ, INTR, R_B

    rng = np.random.default_rng(12)
    c_true = np.array([800.0, 800.0, 800.0])
    tgt = np.array([0.0, 0.0, DZ])
    d = tgt - c_true
    pan, tilt = math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1]))
    R_true = np.array(rotation_pan_tilt(pan, tilt)).reshape(3, 3)
    sd_c = np.array([params.pose_horizontal_std_m] * 2 + [params.pose_vertical_std_m])
    sd_phi = np.array([params.pose_tilt_std_rad] * 2 + [params.pose_yaw_std_rad])
    Rt = tuple(R_true.ravel().tolist())
    out = np.empty(n_draws)
    for i in range(n_draws):
        cue = tuple(tgt - (0.0, 0.0, DZ) + rng.normal(0.0, params.cue_position_std_m, 3))
        # Reported pose = truth + b (the EKF's convention: c = c_rep - b_c, R = Exp(-b_phi)
        # R_rep).
        b_c, b_phi = rng.normal(0.0, sd_c), rng.normal(0.0, sd_phi)
        c_rep = tuple((c_true + b_c).tolist())
        R_rep = tuple(
            (np.reshape(rotvec_mat(*np.asarray(b_phi, float).tolist()), (3, 3)) @ R_true)
            .ravel()
            .tolist()
        )
        vel = rng.normal(0.0, params.init_velocity_std, 3)
        ekf = TargetEKF(params, INTR, DZ, cue, R_B)
        for k in range(n_frames):
            t = k / 25.0
            p_t = tgt + vel * t
            u, v, _ = INTR.project(tuple(p_t), tuple(c_true), Rt)
            s = 2.0 * INTR.f_px * R_B / np.linalg.norm(p_t - c_true)
            ekf.predict(t)
            du, dv, ds = rng.standard_normal(3)
            ekf.update(Detection(t, u + du, v + dv, s + ds, c_rep, R_rep))
        out[i] = ekf.nees(tuple(vel * t), tuple(vel))
    return out


def test_cue_start_is_consistent_at_the_3d_hand_off_range():
    """ekf.init_fuse_cue: the track starts from the cue (prior) and fuses the first box as
    an ordinary update linearised at the cue. Fusing the cue with the box's back-
    projection instead linearised the start at the box's range 2 f r_b / s (13 % off at
    8 px) and the pose errors' lever arm with it; the next frames then drove the NEES up
    (paper-3d-real seeds 25 and 35: 6-dof NEES 26 and 52 over 5-17 s). 300 draws, the NEES
    after 2 and 10 frames (0.04, 0.36 s), the pose figures of paper-3d-real (no misalignment
    states)."""
    p = EKFParams(dim=3, init_fuse_cue=True, cue_position_std_m=10.0, init_velocity_std=15.0,
                  accel_intensity=1e-8, pose_horizontal_std_m=0.85, pose_vertical_std_m=0.6,
                  pose_tilt_std_rad=0.0045, pose_yaw_std_rad=0.015,
                  pose_attitude_time_constant_s=300.0)  # fmt: skip
    n = 300
    lo, hi = chi2.ppf(0.005, 6 * n) / n, chi2.ppf(0.995, 6 * n) / n  # 99 %: [5.50, 6.53]
    # One frame after the start: the mean of n chi2(6) draws inside its two-sided 99 % band
    # chi2(6 n) / n (measured 6.00; the back-projection start: 9.33, its 99th percentile 42).
    two = _long_range_start_nees(p, n, 2)
    assert lo <= two.mean() <= hi, (two.mean(), lo, hi)
    # Nine frames on: not overconfident (measured 4.96; back-projection start 11.4) and no
    # heavy tail (a chi2(6) draw exceeds 22.5 with probability 1e-3; back-projection start:
    # 99th percentile 56).
    ten = _long_range_start_nees(p, n, 10)
    assert ten.mean() <= hi and np.mean(ten > 22.5) < 0.01, (ten.mean(), np.sort(ten)[-5:])


def test_initialise_takes_the_navigator_error_model_as_update_does():
    """The gated initiation starts a track through ``initialise`` (a measured velocity
    prior), not ``update``: with ``pose_model = "navigator"`` both must take the
    detection's navigator error model first (``initialise`` once skipped it and crashed on
    the first confirmed chain: coop-street-real with pose states). Same detection, same
    velocity prior 0 +- init_velocity_std: the same state and covariance, bit for bit."""
    tamper, _ = _chain(3)
    params = EKFParams(dim=2, **NAV_EKF)
    frames, ekf = simulate(6, 0.3, params, tamper=tamper)
    det = tamper(next(f.detection for f in frames if f.detection is not None))
    a, b = ekf, copy.deepcopy(ekf)
    a.reset()
    b.reset()
    assert a.update(det)
    v0 = params.init_velocity_std**2
    assert b.initialise(det, np.zeros(2), np.eye(2) * v0)
    assert a.state_vector().shape == (4 + N + 3,)
    np.testing.assert_array_equal(a.state_vector(), b.state_vector())
    np.testing.assert_array_equal(a.covariance(), b.covariance())


def test_every_blob_of_a_frame_carries_the_frames_pose_error_model():
    """A frame's other car-like blobs (``Detection.others``: the rendered detector's, for
    the association) share its pose, so they must carry its pose covariance and navigator
    error model too: the association may feed one of them to a ``pose_model =
    "navigator"`` filter (coop-street-real once stopped at 105 s with "needs detections
    carrying the navigator's error model"). A second blob is added to each frame of
    ``paper-2d-moving-real``'s camera before the pose is attached."""
    import standoff_mj
    from standoff_mj.sim.build import build_rollout

    seen = []

    def with_blob(i, cam, sim):
        own = cam._detect

        def detect(*a):
            d = own(*a)
            return None if d is None else replace(d, others=(replace(d, u_px=d.u_px + 40.0),))

        cam._detect = detect
        return cam

    class Record:
        def __init__(self, est):
            self.est = est

        def update(self, det):
            seen.append(det)
            return self.est.update(det)

        def __getattr__(self, name):
            return getattr(self.est, name)

    s = standoff_mj.load_scenario("paper-2d-moving-real", ["duration=0.5"])
    ro = build_rollout(s, wrap={"sensor": with_blob, "estimator": lambda i, e, sim: Record(e)})
    ro.run()
    assert len(seen) >= 5  # 25 Hz for 0.5 s, some missed
    for det in seen:
        (o,) = det.others
        assert det.nav_error is not None and o.nav_error is det.nav_error
        assert det.pose_cov is not None and o.pose_cov == det.pose_cov


def test_the_error_model_is_read_only_and_the_navigators_own():
    # The arrays a detection carries are the navigator's at that instant: read-only, and
    # not the filter's live P (it goes on changing) nor the next interval's A.
    import standoff_mj

    ro = standoff_mj.build_rollout(
        standoff_mj.load_scenario("paper-2d-moving-real", ["duration=1"])
    )
    ro.run()
    nav = ro.chains[0].navigator
    m = nav.take_error_model()
    for a in (m.covariance, m.transition):
        assert a.shape == (m.n, m.n) and not a.flags.writeable
    assert m.covariance is not nav.P and m.transition is not nav._A
    P0 = m.covariance.copy()
    nav.update(nav._t + 0.004)
    assert np.array_equal(m.covariance, P0)
