"""The target EKF's pose-error steps as kernels (plain Python, compiled by numba): the
navigator-error block's follow (:meth:`standoff_mj.estimation.ekf.TargetEKF._follow_nav`),
the camera model's Jacobian columns of the pose states
(:meth:`~standoff_mj.estimation.ekf.TargetEKF._camera_model`) and the covariance the log
carries to its time (:meth:`~standoff_mj.estimation.ekf.TargetEKF.log_row`).

Arrays are C-contiguous float64. The sums run in index order, so compiled and interpreted
give the same bits (tests/test_sensor_kernels.py); against the numpy expressions they differ
by rounding only. Per camera frame of a 23-state navigator's block (a 30-state filter) the
follow costs ~14 us compiled against ~28 us with numpy (measured in a 60 s
``paper-2d-moving-real`` run; flop-bound at ~2 GFLOP/s on 23-wide rows).
"""

from __future__ import annotations

import numpy as np

from standoff_mj.jit import kernel_set

__all__ = ["carry_cv", "compiled", "follow_nav", "pose_jacobian"]


def follow_nav(P: np.ndarray, x: np.ndarray, A: np.ndarray, C: np.ndarray, prev: np.ndarray,
               b: int, Po: np.ndarray) -> None:  # fmt: skip
    """The navigator-error block (states ``b`` to ``b + nb``) moved by the transition ``A``
    (nb, nb): ``Po = T P T^T + cov(w)`` with ``T = diag(I, A, I)`` and the block's process
    noise ``cov(w) = C - A prev A^T`` (``C``: this model's covariance, ``prev``: the previous
    one's, both (nb, nb), already scaled; each taken symmetrised); ``x[b:b+nb] <- A x`` in
    place. ``Po`` (n, n) is written whole (``P`` is not touched).

    The block is formed as ``A (P_bb - prev) A^T + C``: one product of three instead of two
    (the same matrix; rounding aside). Each product runs as row updates ``out[i, :] += a
    B[k, :]`` in index order (contiguous rows the compiler vectorises), the terms of A's
    exact zeros skipped (the same bits: see kalman_kernel.mul)."""
    n = P.shape[0]
    nb = A.shape[0]
    AT = np.empty((nb, nb))
    for i in range(nb):
        for j in range(nb):
            AT[j, i] = A[i, j]
    for i in range(n):
        for j in range(n):
            Po[i, j] = P[i, j]
    # The block's own covariance less the previous model's: D = P_bb - sym(prev)
    D = np.empty((nb, nb))
    for i in range(nb):
        for j in range(nb):
            D[i, j] = P[b + i, b + j] - 0.5 * (prev[i, j] + prev[j, i])
    # Rows: Po[b + i, :] = sum_k A[i, k] P[b + k, :], with D in the block's columns
    for i in range(nb):
        for j in range(n):
            Po[b + i, j] = 0.0
        for k in range(nb):
            a = A[i, k]
            if a != 0.0:
                for j in range(n):
                    Po[b + i, j] += a * (D[k, j - b] if b <= j < b + nb else P[b + k, j])
    # Columns: Po[i, b + j] = sum_k Po[i, b + k] A[j, k] (rows already moved)
    row = np.empty(nb)
    for i in range(n):
        for j in range(nb):
            row[j] = 0.0
        for k in range(nb):
            p = Po[i, b + k]
            for j in range(nb):
                row[j] += p * AT[k, j]
        for j in range(nb):
            Po[i, b + j] = row[j]
    for i in range(nb):
        for j in range(nb):
            Po[b + i, b + j] += 0.5 * (C[i, j] + C[j, i])
    xb = np.zeros(nb)
    for i in range(nb):
        for k in range(nb):
            xb[i] += A[i, k] * x[b + k, 0]
    for i in range(nb):
        x[b + i, 0] = xb[i]


def pose_jacobian(Hp, phi0: float, phi1: float, phi2: float, r0: float, r1: float,
                  r2: float, R, dim: int, g: float, ic: int, ia: int, i_s: int,
                  H: np.ndarray) -> None:  # fmt: skip
    """The camera model's H (3, n) with the pose states, from ``Hp`` = dh/dd' (row-major
    9-tuple) at the seen point d' = d + b_c + phi x d: dh/dp = Hp (I + [phi]x) on the first
    ``dim`` target columns and ``g`` (= -age) times it on the velocity columns; dh/db_c = Hp
    at ``ic``; dh/db_phi = Hp (-[d]x) at ``ia``, d = (r0, r1, r2) = p - c (no bias); and,
    for ``i_s >= 0``, dh/ds = dh/db_phi R_wc at ``i_s`` (R: the camera's R_wc, row-major
    9-tuple).
    phi = (phi0, phi1, phi2) [rad, world]: the total pointing error."""
    M = np.empty((3, 3))
    M[0, 0], M[0, 1], M[0, 2] = 1.0, -phi2, phi1
    M[1, 0], M[1, 1], M[1, 2] = phi2, 1.0, -phi0
    M[2, 0], M[2, 1], M[2, 2] = -phi1, phi0, 1.0
    N = np.empty((3, 3))
    N[0, 0], N[0, 1], N[0, 2] = 0.0, r2, -r1
    N[1, 0], N[1, 1], N[1, 2] = -r2, 0.0, r0
    N[2, 0], N[2, 1], N[2, 2] = r1, -r0, 0.0
    for i in range(3):
        for j in range(3):
            hp = 0.0
            hf = 0.0
            for k in range(3):
                hp += Hp[3 * i + k] * M[k, j]
                hf += Hp[3 * i + k] * N[k, j]
            if j < dim:
                H[i, j] = hp
                H[i, dim + j] = g * hp
            H[i, ic + j] = Hp[3 * i + j]
            H[i, ia + j] = hf
        if i_s >= 0:
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += H[i, ia + k] * R[3 * k + j]
                H[i, i_s + j] = s


def carry_cv(P: np.ndarray, d: int, h: float, q: float, out: np.ndarray) -> None:
    """The target block of ``P`` (position then velocity, ``d`` axes each) carried ``h`` [s]
    ahead by the white-noise-acceleration model of intensity ``q`` [m^2/s^3]: F P F^T + Q,
    written into ``out`` (6, 6) in the order x y z vx vy vz (2-D: the z rows and columns
    zero). F's zero terms are skipped as in :func:`standoff_mj.estimation.kalman_kernel.mul`."""
    nt = 2 * d
    FP = np.empty((nt, nt))
    for i in range(nt):
        for j in range(nt):
            s = P[i, j]
            if i < d:
                s += h * P[d + i, j]
            FP[i, j] = s
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    # h * h * h, not h**3: numba and Python round a power differently
    q11, q12, q22 = q * (h * h * h) / 3.0, q * h * h / 2.0, q * h
    for i in range(nt):
        oi = i if d == 3 or i < 2 else i + 1  # 2-D: x y vx vy -> rows 0 1 3 4
        for j in range(nt):
            oj = j if d == 3 or j < 2 else j + 1
            s = FP[i, j]
            if j < d:
                s += FP[i, d + j] * h
            if i < d and j == i:
                s += q11
            elif (i < d and j == d + i) or (j < d and i == d + j):
                s += q12
            elif i >= d and j == i:
                s += q22
            out[oi, oj] = s


@kernel_set
def compiled(numba) -> dict:
    """:func:`follow_nav`, :func:`pose_jacobian` and :func:`carry_cv` compiled by numba
    (once per process; :mod:`standoff_mj.jit`)."""
    f, i, c = numba.float64, numba.int64, numba.float64[:, ::1]
    ro = numba.types.Array(f, 2, "C", readonly=True)  # the NavErrorModel's read-only A
    m = numba.types.UniTuple(f, 9)
    return {
        follow_nav: numba.void(c, c, ro, c, c, i, c),
        pose_jacobian: numba.void(m, f, f, f, f, f, f, m, i, f, i, i, i, c),
        carry_cv: numba.void(c, i, f, f, c),
    }
