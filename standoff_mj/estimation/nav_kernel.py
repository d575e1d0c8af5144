"""The navigator's filter step as kernels (plain Python, compiled by numba).

:class:`standoff_mj.estimation.nav.InsGnssNavigator` runs :func:`step` compiled
(:func:`compiled`) once per IMU sample: the strapdown, the error-state covariance
propagation and the Joseph-form fusions of its module docstring, on the flat vectors of
:data:`STATE` and :data:`PRM` and the 23 x 23 covariance P and error transition A. The
sensors (and their random numbers) stay in Python: the step takes their samples.

The matrix products are explicit loops that skip the structural zeros of the transition
matrix and of ``I - K H`` (a 23 x 23 product costs ~1/7 of a dense one), each element
summed in index order; they round differently from numpy's BLAS calls (~1e-16 relative;
tests/test_nav_kernel.py bounds it against the numpy expressions), while compiled and
interpreted give the same bits.

Arrays are C-contiguous float64: X (STATE.size,), prm (PRM.size,), P and A (23, 23), hist
(L, 7): the last L IMU samples' (t, p - corr, v - corr) in a ring (STATE's ``hist_head``:
the next slot written; ``hist_n``: how many are held).
"""

from __future__ import annotations

import math

import numpy as np

from standoff_mj.estimation.kalman_kernel import inverse, mul, mul_t
from standoff_mj.frames import quat_mul, quat_to_mat
from standoff_mj.jit import kernel_set
from standoff_mj.kernel_layout import Layout

__all__ = [
    "ERROR",
    "N_STATES",
    "PRM",
    "STATE",
    "compiled",
    "correct",
    "normalise",
    "predict_cov",
    "rotvec_quat",
    "step",
    "transform",
]

# The error state dx (nav.py's module docstring), true minus estimate.
ERROR = Layout(
    "navigator error state",
    ("dp", 3),  # position [m], world ENU
    ("dv", 3),  # velocity [m/s], world ENU
    ("dtheta", 3),  # attitude, a world-frame rotation vector [rad]
    ("db_g", 3),  # gyro bias [rad/s], body FLU
    ("db_a", 3),  # accelerometer bias [m/s^2], body FLU
    ("db_m", 3),  # magnetometer bias [T], body FLU
    ("db_n", 3),  # GNSS position bias [m], world
    "db_h",  # barometer drift [m]
    "db_o",  # barometer offset [m]
)
N_STATES = ERROR.size
P, V, TH, BG, BA, BM, BN, BH, BO = ERROR.offsets(*ERROR.slots)

STATE = Layout(
    "navigator state",
    ("p", 3),  # position [m], world ENU
    ("v", 3),  # velocity [m/s], world ENU
    ("q", 4),  # attitude q_wb, wxyz
    ("bg", 3),  # gyro bias [rad/s], body FLU
    ("ba", 3),  # accelerometer bias [m/s^2], body FLU
    ("bm", 3),  # magnetometer bias [T], body FLU
    ("bn", 3),  # GNSS position bias [m], world
    "bh",  # barometer Gauss-Markov drift [m]
    "bo",  # barometer turn-on offset [m]
    ("corr", 6),  # position and velocity corrections injected since the history began
    ("f", 3),  # the latest specific force, accelerometer minus its bias [m/s^2], body FLU
    ("w", 3),  # the latest rate, gyro minus its bias [rad/s], body FLU (the estimate's)
    "dt_acc",  # IMU time since the last covariance step [s]
    "hist_head",
    "hist_n",
)
(X_P, X_V, X_Q, X_BG, X_BA, X_BM, X_BN, X_BH, X_BO, X_CORR, X_F, X_W, X_DTACC, X_HEAD,
 X_HN) = STATE.offsets(*STATE.slots)  # fmt: skip

PRM = Layout(
    "navigator parameters",
    "dt",  # IMU period [s]
    ("g", 3),  # gravity [m/s^2], world ENU
    "qg",  # gyro noise PSD [(rad/s)^2/Hz]
    "qa",  # accelerometer noise PSD [(m/s^2)^2/Hz]
    "qbg",  # bias random-walk PSDs: gyro, accelerometer, magnetometer
    "qba",
    "qbm",
    "phi_n",  # GNSS bias Gauss-Markov factor over one covariance step
    ("sbn", 3),  # GNSS bias stationary std [m], world
    "phi_h",  # barometer drift Gauss-Markov factor over one covariance step
    "sbh",  # barometer drift stationary std [m]
    "qbh_rw",  # barometer drift random-walk PSD [m^2/s]
    "r_mag",  # magnetometer noise variance per axis [T^2]
    ("m_w", 3),  # the magnetic field [T], world
    "r_baro",  # barometer noise variance [m^2]
    ("r_gnss", 6),  # GNSS position, velocity noise variances [m^2, (m/s)^2]
)
(K_DT, K_G, K_QG, K_QA, K_QBG, K_QBA, K_QBM, K_PHI_N, K_SBN, K_PHI_H, K_SBH, K_QBH_RW,
 K_R_MAG, K_M_W, K_R_BARO, K_R_GNSS) = PRM.offsets(*PRM.slots)  # fmt: skip


def rotvec_quat(r: tuple) -> tuple:
    """Unit quaternion (wxyz) of the rotation vector ``r`` [rad]."""
    a = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if a < 1e-12:
        return (1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2])
    s = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), s * r[0], s * r[1], s * r[2])


def normalise(q: tuple) -> tuple:
    """``q`` / |q| (wxyz)."""
    n = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] * n, q[1] * n, q[2] * n, q[3] * n)


def mul_sparse(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = A @ B``, skipping A's zero entries; each element summed in index order."""
    n, m = A.shape[0], B.shape[1]
    for i in range(n):
        for j in range(m):
            out[i, j] = 0.0
        for k in range(A.shape[1]):
            a = A[i, k]
            if a != 0.0:
                for j in range(m):
                    out[i, j] += a * B[k, j]


def mul_bt_sparse(M: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = M @ B^T``, skipping B's zero entries; element (i, j) is the sum over k in
    index order of M[i, k] B[j, k] (as ``(B @ M^T)^T``)."""
    n, m = M.shape[0], B.shape[0]
    T = np.empty((M.shape[1], n))
    for i in range(n):
        for k in range(M.shape[1]):
            T[k, i] = M[i, k]
    X = np.empty((m, n))
    mul_sparse(B, T, X)
    for i in range(n):
        for j in range(m):
            out[i, j] = X[j, i]


def transform(L: np.ndarray, P_: np.ndarray, A: np.ndarray, add: np.ndarray) -> None:
    """In place: ``P_ <- L P_ L^T + add`` and ``A <- L A`` (L's zeros skipped): a covariance
    step (L = Phi, add = Q) or a Joseph update (L = I - K H, add = K R K^T)."""
    n = P_.shape[0]
    M = np.empty((n, n))
    mul_sparse(L, P_, M)
    mul_bt_sparse(M, L, P_)
    for i in range(n):
        for j in range(n):
            P_[i, j] += add[i, j]
    mul_sparse(L, A, M)
    for i in range(n):
        for j in range(n):
            A[i, j] = M[i, j]


def predict_cov(X: np.ndarray, P_: np.ndarray, A: np.ndarray, prm: np.ndarray, dt: float) -> None:
    """Propagate P (and the error transition A) over ``dt`` [s] at the current attitude
    and specific force: first-order Phi, trapezoidal Q, the Gauss-Markov states exact;
    the Gauss-Markov biases' means decay with them."""
    n = N_STATES
    R = quat_to_mat((X[X_Q], X[X_Q + 1], X[X_Q + 2], X[X_Q + 3]))
    f0, f1, f2 = X[X_F], X[X_F + 1], X[X_F + 2]
    fw0 = R[0] * f0 + R[1] * f1 + R[2] * f2
    fw1 = R[3] * f0 + R[4] * f1 + R[5] * f2
    fw2 = R[6] * f0 + R[7] * f1 + R[8] * f2
    F = np.zeros((n, n))
    for i in range(3):
        F[P + i, V + i] = 1.0
        for j in range(3):
            F[V + i, BA + j] = -R[3 * i + j]
            F[TH + i, BG + j] = -R[3 * i + j]
    # -[f_w]x
    F[V, TH + 1], F[V, TH + 2] = fw2, -fw1
    F[V + 1, TH], F[V + 1, TH + 2] = -fw2, fw0
    F[V + 2, TH], F[V + 2, TH + 1] = fw1, -fw0
    FF = np.empty((n, n))
    mul_sparse(F, F, FF)
    Phi = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            Phi[i, j] = ((1.0 if i == j else 0.0) + F[i, j] * dt) + 0.5 * FF[i, j] * dt * dt
    phi_n, phi_h = prm[K_PHI_N], prm[K_PHI_H]
    for i in range(3):
        for j in range(3):
            Phi[BN + i, BN + j] = phi_n if i == j else 0.0
    Phi[BH, BH] = phi_h
    qd = np.zeros(n)
    for i in range(3):
        qd[V + i] = prm[K_QA] * dt
        qd[TH + i] = prm[K_QG] * dt
        qd[BG + i] = prm[K_QBG] * dt
        qd[BA + i] = prm[K_QBA] * dt
        qd[BM + i] = prm[K_QBM] * dt
    # Trapezoidal: (Phi Q Phi^T + Q) / 2 carries the noise into the coupled states.
    PQ = np.empty((n, n))
    for i in range(n):
        for k in range(n):
            PQ[i, k] = Phi[i, k] * qd[k]
    Q = np.empty((n, n))
    mul_bt_sparse(PQ, Phi, Q)
    for i in range(n):
        for j in range(n):
            Q[i, j] = 0.5 * (Q[i, j] + (qd[i] if i == j else 0.0))
    # Gauss-Markov states: exact discrete noise.
    for i in range(3):
        s = prm[K_SBN + i]
        Q[BN + i, BN + i] = s * s * (1.0 - phi_n * phi_n)
    s = prm[K_SBH]
    Q[BH, BH] = s * s * (1.0 - phi_h * phi_h) + prm[K_QBH_RW] * dt
    transform(Phi, P_, A, Q)
    for i in range(3):
        X[X_BN + i] *= phi_n
    X[X_BH] *= phi_h


def inject(X: np.ndarray, dx: np.ndarray) -> None:
    """Add the error estimate ``dx`` (23,) to the nominal state (the attitude by
    R <- Exp(dtheta) R) and to the history's running corrections."""
    for i in range(3):
        X[X_P + i] += dx[P + i]
        X[X_V + i] += dx[V + i]
        X[X_BG + i] += dx[BG + i]
        X[X_BA + i] += dx[BA + i]
        X[X_BM + i] += dx[BM + i]
        X[X_BN + i] += dx[BN + i]
    q = normalise(
        quat_mul(
            rotvec_quat((dx[TH], dx[TH + 1], dx[TH + 2])),
            (X[X_Q], X[X_Q + 1], X[X_Q + 2], X[X_Q + 3]),
        )
    )
    for i in range(4):
        X[X_Q + i] = q[i]
    X[X_BH] += dx[BH]
    X[X_BO] += dx[BO]
    # The history holds states minus the corrections injected so far (cheaper than
    # rewriting it): a state at an epoch = its entry + the corrections since.
    for i in range(6):
        X[X_CORR + i] += dx[i]


def correct(
    X: np.ndarray, P_: np.ndarray, A: np.ndarray, H: np.ndarray, y: np.ndarray, Rm: np.ndarray
) -> float:
    """Joseph-form update of P with the residual ``y`` (m,), ``H`` (m, 23), ``Rm`` (m, m);
    A <- (I - K H) A (e+ = (I - K H) e- - K v); injects and resets. Returns the NIS."""
    n, m = N_STATES, H.shape[0]
    PHt = np.empty((n, m))
    mul_bt_sparse(P_, H, PHt)
    S = np.empty((m, m))
    mul_sparse(H, PHt, S)
    for i in range(m):
        for j in range(m):
            S[i, j] += Rm[i, j]
    Si = inverse(S)
    K = np.empty((n, m))
    mul(PHt, Si, K)
    dx = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += K[i, k] * y[k]
        dx[i] = s
    IKH = np.empty((n, n))
    mul_sparse(K, H, IKH)
    for i in range(n):
        for j in range(n):
            IKH[i, j] = (1.0 if i == j else 0.0) - IKH[i, j]
    KR = np.empty((n, m))
    mul(K, Rm, KR)
    KRK = np.empty((n, n))
    mul_t(KR, K, KRK)
    transform(IKH, P_, A, KRK)
    inject(X, dx)
    nis = 0.0
    for j in range(m):
        s = 0.0
        for i in range(m):
            s += y[i] * Si[i, j]
        nis += s * y[j]
    return nis


def fuse_mag(X: np.ndarray, P_: np.ndarray, A: np.ndarray, prm: np.ndarray, m_b: tuple) -> float:
    """Fuse a magnetometer sample ``m_b`` [T, body FLU] (h = R^T m_w + b_m); the NIS."""
    R = quat_to_mat((X[X_Q], X[X_Q + 1], X[X_Q + 2], X[X_Q + 3]))
    m0, m1, m2 = prm[K_M_W], prm[K_M_W + 1], prm[K_M_W + 2]
    H = np.zeros((3, N_STATES))
    y = np.empty(3)
    for i in range(3):
        r0, r1, r2 = R[i], R[3 + i], R[6 + i]  # column i of R: row i of R^T
        y[i] = m_b[i] - ((r0 * m0 + r1 * m1 + r2 * m2) + X[X_BM + i])
        # (R^T [m_w]x)[i, :], [m_w]x = [[0, -m2, m1], [m2, 0, -m0], [-m1, m0, 0]]
        H[i, TH] = r1 * m2 - r2 * m1
        H[i, TH + 1] = r2 * m0 - r0 * m2
        H[i, TH + 2] = r0 * m1 - r1 * m0
        H[i, BM + i] = 1.0
    Rm = np.zeros((3, 3))
    for i in range(3):
        Rm[i, i] = prm[K_R_MAG]
    return correct(X, P_, A, H, y, Rm)


def fuse_baro(X: np.ndarray, P_: np.ndarray, A: np.ndarray, prm: np.ndarray, z: float) -> float:
    """Fuse a barometric height ``z`` [m] (h = p_z + b_h + b_o); the NIS."""
    H = np.zeros((1, N_STATES))
    H[0, P + 2] = 1.0
    H[0, BH] = 1.0
    H[0, BO] = 1.0
    y = np.empty(1)
    y[0] = z - (X[X_P + 2] + X[X_BH] + X[X_BO])
    Rm = np.empty((1, 1))
    Rm[0, 0] = prm[K_R_BARO]
    return correct(X, P_, A, H, y, Rm)


def fuse_gnss(
    X: np.ndarray, P_: np.ndarray, A: np.ndarray, hist: np.ndarray, prm: np.ndarray,
    fix: tuple,
) -> float:  # fmt: skip
    """Fuse a GNSS fix ``fix`` = (t_fix [s], position [m], velocity [m/s], world ENU) against
    the state at its epoch (the history's sample within half an IMU period of t_fix; the
    current state if none is); the NIS (6 dof)."""
    c = X[X_CORR : X_CORR + 6]
    ps = np.empty(6)
    for i in range(6):
        ps[i] = X[X_P + i]  # p, v are adjacent in STATE
    L = hist.shape[0]
    nh = int(X[X_HN])
    oldest = int(X[X_HEAD]) - nh
    half = 0.5 * prm[K_DT]
    for r in range(nh):
        e = (oldest + r) % L
        if abs(hist[e, 0] - fix[0]) < half:
            for i in range(6):
                ps[i] = hist[e, 1 + i] + c[i]
            break
    H = np.zeros((6, N_STATES))
    y = np.empty(6)
    Rm = np.zeros((6, 6))
    for i in range(3):
        H[i, P + i] = 1.0
        H[i, BN + i] = 1.0
        H[3 + i, V + i] = 1.0
        y[i] = fix[1 + i] - ps[i] - X[X_BN + i]
        y[3 + i] = fix[4 + i] - ps[3 + i]
    for i in range(6):
        Rm[i, i] = prm[K_R_GNSS + i]
    return correct(X, P_, A, H, y, Rm)


def step(
    X: np.ndarray, P_: np.ndarray, A: np.ndarray, hist: np.ndarray, prm: np.ndarray,
    t: float, w_m: tuple, f_m: tuple, first: bool, do_cov: bool, do_mag: bool, m_b: tuple,
    do_baro: bool, z: float, do_fix: bool, fix: tuple,
) -> tuple:  # fmt: skip
    """One IMU sample at ``t`` [s]: the gyro ``w_m`` [rad/s] and accelerometer ``f_m``
    [m/s^2] (body FLU) integrated (not on the ``first`` sample, which only sets the
    rates), the history appended; the covariance step when ``do_cov`` (and IMU time has
    passed since the last), then the magnetometer (``m_b`` [T]), barometer (``z`` [m]) and
    GNSS fix (``fix``, as :func:`fuse_gnss`) where due. Returns (the bias-corrected rate
    [rad/s] and specific force [m/s^2], body FLU; the magnetometer's and the fix's NIS,
    NaN where not fused)."""
    w0, w1, w2 = w_m[0] - X[X_BG], w_m[1] - X[X_BG + 1], w_m[2] - X[X_BG + 2]
    f0, f1, f2 = f_m[0] - X[X_BA], f_m[1] - X[X_BA + 1], f_m[2] - X[X_BA + 2]
    dt = prm[K_DT]
    if not first:
        q = normalise(
            quat_mul(
                (X[X_Q], X[X_Q + 1], X[X_Q + 2], X[X_Q + 3]),
                rotvec_quat((w0 * dt, w1 * dt, w2 * dt)),
            )
        )
        for i in range(4):
            X[X_Q + i] = q[i]
        R = quat_to_mat(q)
        for i in range(3):
            a = R[3 * i] * f0 + R[3 * i + 1] * f1 + R[3 * i + 2] * f2 + prm[K_G + i]
            v = X[X_V + i]
            X[X_P + i] += v * dt + 0.5 * a * dt * dt
            X[X_V + i] = v + a * dt
        X[X_DTACC] += dt
    X[X_F], X[X_F + 1], X[X_F + 2] = f0, f1, f2
    X[X_W], X[X_W + 1], X[X_W + 2] = w0, w1, w2
    L = hist.shape[0]
    e = int(X[X_HEAD])
    hist[e, 0] = t
    for i in range(6):
        hist[e, 1 + i] = X[X_P + i] - X[X_CORR + i]
    X[X_HEAD] = (e + 1) % L
    if X[X_HN] < L:
        X[X_HN] += 1.0
    if do_cov and X[X_DTACC] > 0.0:
        predict_cov(X, P_, A, prm, X[X_DTACC])
        X[X_DTACC] = 0.0
    nis_m = math.nan
    if do_mag:
        nis_m = fuse_mag(X, P_, A, prm, m_b)
    if do_baro:
        fuse_baro(X, P_, A, prm, z)
    nis_g = math.nan
    if do_fix:
        nis_g = fuse_gnss(X, P_, A, hist, prm, fix)
    return (w0, w1, w2, f0, f1, f2, nis_m, nis_g)


@kernel_set
def compiled(numba) -> dict:
    """:func:`step` (with the functions it calls, ``frames``' quaternion product and matrix
    and :mod:`~standoff_mj.estimation.kalman_kernel`'s inverse and products) compiled by
    numba, once per process, where a navigator is constructed (:mod:`standoff_mj.jit`)."""
    f, b = numba.float64, numba.boolean
    v, c = numba.float64[::1], numba.float64[:, ::1]
    t3, t4 = numba.types.UniTuple(f, 3), numba.types.UniTuple(f, 4)
    t7, t8, t9 = (numba.types.UniTuple(f, k) for k in (7, 8, 9))
    return {
        inverse: c(c),
        mul: numba.void(c, c, c),
        mul_t: numba.void(c, c, c),
        quat_mul: t4(t4, t4),
        quat_to_mat: t9(t4),
        rotvec_quat: t4(t3),
        normalise: t4(t4),
        mul_sparse: numba.void(c, c, c),
        mul_bt_sparse: numba.void(c, c, c),
        transform: numba.void(c, c, c, c),
        predict_cov: numba.void(v, c, c, v, f),
        inject: numba.void(v, v),
        correct: f(v, c, c, c, v, c),
        fuse_mag: f(v, c, c, v, t3),
        fuse_baro: f(v, c, c, v, f),
        fuse_gnss: f(v, c, c, c, v, t7),
        step: t8(v, c, c, c, v, f, t3, t3, b, b, b, t3, b, f, b, t7),
    }
