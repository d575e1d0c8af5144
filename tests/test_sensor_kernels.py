"""The sensor task's kernels (issue #29): the camera's pose model (sensing/pose_kernel.py),
the target EKF's pose-block follow, Jacobian and log carry (estimation/ekf_kernel.py), the
Kalman products' zero skipping (estimation/kalman_kernel.py) and the IMU's Gauss-Markov
filter (sensing/noise.py): compiled and interpreted bit for bit, and each against the numpy
(or scipy) expression it replaced, within rounding or bit for bit where the claim is
bits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from standoff_mj.estimation import ekf_kernel as ek
from standoff_mj.estimation import kalman_kernel as kk
from standoff_mj.frames import quat_to_mat
from standoff_mj.sensing import noise
from standoff_mj.sensing import pose_kernel as pk
from standoff_mj.sensing.camera import rotation_pan_tilt


def _rotvec_mat(r) -> np.ndarray:
    """scipy's Rodrigues, an independent reference (3, 3)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.asarray(r, dtype=float)).as_matrix()


# Rounding: each entry below is a sum of at most a few dozen products of O(1) numbers (or,
# for the covariances, of terms as large as the largest entry); numpy's BLAS sums in another
# order and may fuse multiply-adds, ~1e-16 relative per operation. 1e-12 of the largest
# entry leaves a wide margin while a wrong index or sign misses it by orders.
TOL = 1e-12


def _unit(rng, n=4):
    q = rng.normal(size=n)
    return tuple((q / np.linalg.norm(q)).tolist())


def _spd(rng, n):
    a = rng.normal(size=(n, n)) * np.logspace(-3, 0, n)
    return a @ a.T + np.diag(np.full(n, 1e-6))


def _m(t):
    return np.array(t).reshape(3, 3)


# ---------------------------------------------------------------- kalman_kernel
def _mul_full(A, B):
    """``A @ B`` summed over every k in index order (the kernel before zero skipping)."""
    out = np.empty((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            s = 0.0
            for k in range(A.shape[1]):
                s += A[i, k] * B[k, j]
            out[i, j] = s
    return out


@pytest.mark.parametrize("density", [0.15, 0.5, 1.0])
def test_zero_skipping_products_give_the_full_sums_bits(density):
    """Skipping the exact-zero terms of a sum that starts at +0.0 changes no bit (a zero
    term adds nothing and cannot turn the sum into -0.0): mul and mul_t, compiled and
    interpreted, equal the full index-order sums on matrices with structural zeros."""
    jit = kk.compiled()
    rng = np.random.default_rng(int(density * 100))
    for _ in range(20):
        n, m = int(rng.integers(2, 31)), int(rng.integers(1, 8))
        A = rng.normal(size=(n, m)) * (rng.random((n, m)) < density)
        B = rng.normal(size=(m, n)) * (rng.random((m, n)) < density)
        ref = _mul_full(A, B)
        for f in (kk.mul, jit.mul):
            out = np.full((n, n), np.nan)
            f(A, B, out)
            assert np.array_equal(out, ref)
        ref_t = _mul_full(A, np.ascontiguousarray(A.T))
        for f in (kk.mul_t, jit.mul_t):
            out = np.full((n, n), np.nan)
            f(A, A, out)
            assert np.array_equal(out, ref_t)


def test_predict_with_a_sparse_transition_gives_the_full_sums_bits():
    """predict on the filter's F (identity but for its dt terms): the same bits as the full
    F x and F P F^T + Q sums in index order."""
    jit = kk.compiled()
    rng = np.random.default_rng(3)
    for n, d in ((4, 2), (6, 3), (30, 2)):
        F = np.eye(n)
        for i in range(d):
            F[i, d + i] = 0.04
        x, P, Q = rng.normal(size=(n, 1)), _spd(rng, n), 0.01 * _spd(rng, n)
        ref_x = _mul_full(F, x)
        ref_P = _mul_full(_mul_full(F, P), np.ascontiguousarray(F.T)) + Q
        for f in (kk.predict, jit.predict):
            xo, Po = np.full((n, 1), np.nan), np.full((n, n), np.nan)
            f(F, x, P, Q, xo, Po)
            assert np.array_equal(xo, ref_x) and np.array_equal(Po, ref_P)


# ---------------------------------------------------------------- pose_kernel
def _true_rotation_numpy(pan, tilt, R_mis, q_true, rate_b, lag, q_est):
    """CameraPose.true_rotation as it was in numpy (before the kernel)."""
    R = np.array(rotation_pan_tilt(pan, tilt)).reshape(3, 3)
    if R_mis is not None:
        R = R @ R_mis
    R_true = _m(quat_to_mat(q_true))
    rot = np.zeros(3)
    if lag > 0.0:
        rot -= R_true @ np.array(rate_b) * lag
    R_est = _m(quat_to_mat(q_est))
    return R_true @ R_est.T @ _rotvec_mat(rot) @ R


def test_pose_kernels_compiled_equal_interpreted_and_the_numpy_model():
    """true_rotation and reported_rotation over random attitudes, rates, lags and mounts
    (every branch: with and without misalignment, lag, attitude error): compiled ==
    interpreted bit for bit; against the numpy model within rounding."""
    jit = pk.compiled()
    rng = np.random.default_rng(11)
    for trial in range(80):
        pan, tilt = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 0.3)
        R_pt = rotation_pan_tilt(pan, tilt)
        has_mis = trial % 2 == 0
        R_mis = _rotvec_mat(rng.normal(size=3) * 0.01) if has_mis else np.eye(3)
        mis = tuple(R_mis.ravel().tolist())
        q_true = _unit(rng)
        exact = trial % 3 == 0
        q_est = q_true if exact else _unit(np.random.default_rng(trial))
        rate = tuple(rng.normal(size=3).tolist())
        lag = 0.0 if trial % 5 == 0 else float(rng.uniform(1e-3, 2e-2))
        args = (R_pt, mis, has_mis, q_true, rate, lag, q_est, exact)
        a, b = pk.true_rotation(*args), jit.true_rotation(*args)
        assert a == b
        ref = _true_rotation_numpy(pan, tilt, R_mis if has_mis else None, q_true, rate, lag,
                                   q_est)  # fmt: skip
        np.testing.assert_allclose(_m(b), ref, rtol=0, atol=TOL)
        if lag > 0.0:
            a, b = pk.reported_rotation(R_pt, q_true, rate, lag), jit.reported_rotation(
                R_pt, q_true, rate, lag)  # fmt: skip
            assert a == b
            w = -(_m(quat_to_mat(q_true)) @ np.array(rate)) * lag
            np.testing.assert_allclose(_m(b), _rotvec_mat(w) @ _m(R_pt), rtol=0, atol=TOL)


def test_rotvec_mat_is_rodrigues_and_orthonormal():
    """rotvec_mat against the numpy Rodrigues of the camera module (small and large angles,
    the 1e-12 rad branch) and R R^T = I."""
    jit = pk.compiled()
    rng = np.random.default_rng(2)
    for scale in (1e-14, 1e-6, 1e-2, 1.0, 3.0):
        r = rng.normal(size=3) * scale
        a = jit.rotvec_mat(*r.tolist())
        assert a == pk.rotvec_mat(*r.tolist())
        np.testing.assert_allclose(_m(a), _rotvec_mat(r), rtol=0, atol=TOL)
        np.testing.assert_allclose(_m(a) @ _m(a).T, np.eye(3), rtol=0, atol=TOL)


# ---------------------------------------------------------------- ekf_kernel
@pytest.mark.parametrize("b, nb, n_after", [(4, 23, 3), (6, 23, 3), (4, 9, 0)])
def test_follow_nav_compiled_equals_interpreted_and_the_numpy_expression(b, nb, n_after):
    """The navigator-error block's follow: compiled == interpreted (P out and x in place);
    against T P T^T + sym(C - A prev A^T) and A x_b in numpy (the code it replaced),
    within rounding of the covariance's scale; the states outside the block untouched."""
    jit = ek.compiled()
    rng = np.random.default_rng(b * 100 + nb)
    n = b + nb + n_after
    for _ in range(10):
        A = np.eye(nb) + 0.05 * rng.normal(size=(nb, nb))
        A[:, nb // 2 : nb // 2 + 2] = 0.0  # structural zeros, as a navigator's A has
        A.flags.writeable = False
        prev, C, P = _spd(rng, nb), _spd(rng, nb), _spd(rng, n)
        x = rng.normal(size=(n, 1))
        outs = []
        for f in (ek.follow_nav, jit.follow_nav):
            xx, Po = x.copy(), np.full((n, n), np.nan)
            f(P, xx, A, C, prev, b, Po)
            outs.append((xx, Po))
        assert np.array_equal(outs[0][0], outs[1][0]) and np.array_equal(outs[0][1], outs[1][1])
        T = np.eye(n)
        T[b : b + nb, b : b + nb] = A
        ref = T @ P @ T.T
        Qw = C - A @ prev @ A.T
        ref[b : b + nb, b : b + nb] += 0.5 * (Qw + Qw.T)
        xx, Po = outs[1]
        np.testing.assert_allclose(Po, ref, rtol=0, atol=TOL * np.abs(ref).max())
        np.testing.assert_allclose(xx[b : b + nb], A @ x[b : b + nb], rtol=0, atol=TOL)
        assert np.array_equal(np.delete(xx, range(b, b + nb)), np.delete(x, range(b, b + nb)))


def test_pose_jacobian_equals_the_numpy_blocks():
    """The camera model's pose columns: compiled == interpreted, and the numpy blocks it
    replaced (Hp (I + [phi]x), g times it, Hp, Hp (-[d]x), and that times R_wc)."""
    jit = ek.compiled()
    rng = np.random.default_rng(7)
    for dim, nm in ((2, 3), (3, 3), (2, 0), (3, 0)):
        nt, nb = 2 * dim, 23
        n = nt + nb + nm
        ic, ia, i_s = nt + 0, nt + 6, (nt + nb) if nm else -1
        Hp = tuple(rng.normal(size=9).tolist())
        phi = rng.normal(size=3) * 1e-3
        r = rng.normal(size=3) * 300.0
        R = tuple(_rotvec_mat(rng.normal(size=3)).ravel().tolist())
        g = -float(rng.uniform(0, 0.1))
        outs = []
        for f in (ek.pose_jacobian, jit.pose_jacobian):
            H = np.zeros((3, n))
            f(Hp, *phi.tolist(), *r.tolist(), R, dim, g, ic, ia, i_s, H)
            outs.append(H)
        assert np.array_equal(outs[0], outs[1])
        H, Hp3 = outs[1], _m(Hp)
        f0, f1, f2 = phi
        Hpos = Hp3 @ np.array(((1.0, -f2, f1), (f2, 1.0, -f0), (-f1, f0, 1.0)))
        rx, ry, rz = r
        Hphi = Hp3 @ np.array(((0.0, rz, -ry), (-rz, 0.0, rx), (ry, -rx, 0.0)))
        ref = np.zeros((3, n))
        ref[:, :dim] = Hpos[:, :dim]
        ref[:, dim:nt] = g * Hpos[:, :dim]
        ref[:, ic : ic + 3] = Hp3
        ref[:, ia : ia + 3] = Hphi
        if nm:
            ref[:, i_s : i_s + 3] = Hphi @ _m(R)
        np.testing.assert_allclose(H, ref, rtol=0, atol=TOL * np.abs(ref).max())


@pytest.mark.parametrize("d", [2, 3])
def test_carry_cv_is_the_white_noise_acceleration_prediction(d):
    """The log's covariance carry: compiled == interpreted; F P F^T + Q of the constant-
    velocity model in numpy, in the log's x y z vx vy vz order (2-D: z rows zero)."""
    jit = ek.compiled()
    rng = np.random.default_rng(d)
    nt = 2 * d
    for h in (0.0, 0.004, 0.04, 1.3):
        P, q = _spd(rng, nt + 5), float(rng.uniform(0.01, 2.0))
        outs = []
        for f in (ek.carry_cv, jit.carry_cv):
            out = np.full((6, 6), np.nan)
            f(np.ascontiguousarray(P[:nt, :nt]), d, h, q, out)
            outs.append(out)
        assert np.array_equal(outs[0], outs[1])
        F = np.eye(nt)
        F[:d, d:] = np.eye(d) * h
        Q = np.zeros((nt, nt))
        Q[:d, :d] = np.eye(d) * q * h**3 / 3.0
        Q[:d, d:] = Q[d:, :d] = np.eye(d) * q * h * h / 2.0
        Q[d:, d:] = np.eye(d) * q * h
        ref = np.zeros((6, 6))
        ix = [0, 1, 2, 3, 4, 5] if d == 3 else [0, 1, 3, 4]
        ref[np.ix_(ix, ix)] = F @ P[:nt, :nt] @ F.T + Q
        np.testing.assert_allclose(outs[1], ref, rtol=0, atol=TOL * np.abs(ref).max())


# ---------------------------------------------------------------- noise
def test_gauss_markov_gives_scipy_lfilters_bits():
    """The IMU's Gauss-Markov filter: compiled == interpreted == scipy's lfilter([drive],
    [1, -phi], zi = state), samples and final state, bit for bit (the error streams of
    every realistic run kept their bits when lfilter, and scipy.signal's 0.7 s import, left
    the run)."""
    from scipy.signal import lfilter

    jit = noise.compiled()
    rng = np.random.default_rng(4)
    for _ in range(30):
        n, axes = int(rng.integers(1, 300)), int(rng.integers(1, 4))
        z = rng.standard_normal((n, axes))
        phi = math.exp(-rng.uniform(1e-6, 3.0))
        drive, g0 = float(rng.uniform(1e-7, 1.0)), rng.standard_normal(axes)
        ref, zf = lfilter([drive], [1.0, -phi], z, axis=0, zi=(phi * g0)[None, :])
        for f in (noise.gauss_markov, jit.gauss_markov):
            out, state = np.full((n, axes), np.nan), phi * g0
            f(z, drive, phi, state, out)
            assert np.array_equal(out, ref) and np.array_equal(state, zf[0])
