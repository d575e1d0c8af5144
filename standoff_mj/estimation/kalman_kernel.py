"""filterpy's EKF predict and update equations as kernels (plain Python, compiled by numba).

:class:`standoff_mj.estimation.ekf._EKF` (a filterpy ``ExtendedKalmanFilter``) runs these
compiled (:func:`compiled`): the equations are filterpy's own (``x = F x``,
``P = F P F^T + Q``; ``S = H P H^T + R``, ``K = P H^T S^-1``, the Joseph-form covariance
update), as explicit loops in a fixed order, with ``S^-1`` by Gauss-Jordan elimination with
partial pivoting (LAPACK's ``dgesv`` behind ``numpy.linalg.inv`` pivots the same way). The
loops sum in another order than numpy's BLAS calls, so the results differ from the numpy
expressions by rounding (~1e-16 relative; tests/test_kernels.py bounds it) while compiled and
interpreted give the same bits. Compiled, a camera frame's predict and update cost 5.4-6.5 us
against ~25 us of numpy calls on 4-vectors (``timeit``; BENCHMARKS.md).

Arrays are C-contiguous float64: x (n, 1), P and F and Q (n, n), H (m, n), z and hx (m, 1),
R (m, m).
"""

from __future__ import annotations

import numpy as np

from standoff_mj.jit import kernel_set

__all__ = ["compiled", "gated_update", "inverse", "mul", "mul_t", "predict"]


def predict(
    F: np.ndarray, x: np.ndarray, P: np.ndarray, Q: np.ndarray, xo: np.ndarray, Po: np.ndarray
) -> None:
    """``xo = F x`` and ``Po = F P F^T + Q`` (outputs passed in: numba's boxing of a returned
    array costs ~1 us, an ``np.empty`` ~0.2 us). F's zero entries are skipped (:func:`mul`):
    a transition that is the identity but for its ``dt`` terms costs O(n^2), not O(n^3)."""
    n = x.shape[0]
    for i in range(n):
        s = 0.0
        for k in range(n):
            f = F[i, k]
            if f != 0.0:
                s += f * x[k, 0]
        xo[i, 0] = s
    FP = np.empty((n, n))
    mul(F, P, FP)
    mul_t(FP, F, Po)
    for i in range(n):
        for j in range(n):
            Po[i, j] += Q[i, j]


def inverse(S: np.ndarray) -> np.ndarray:
    """S^-1 by Gauss-Jordan elimination with partial pivoting (S square and invertible: here
    H P H^T + R with R positive definite)."""
    m = S.shape[0]
    A = S.copy()
    B = np.eye(m)
    for c in range(m):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, m):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                p = r
        if p != c:
            for j in range(m):
                A[c, j], A[p, j] = A[p, j], A[c, j]
                B[c, j], B[p, j] = B[p, j], B[c, j]
        d = A[c, c]
        for j in range(m):
            A[c, j] /= d
            B[c, j] /= d
        for r in range(m):
            if r != c:
                f = A[r, c]
                if f != 0.0:
                    for j in range(m):
                        A[r, j] -= f * A[c, j]
                        B[r, j] -= f * B[c, j]
    return B


def mul(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = A @ B``, each entry summed in index order, the terms with ``A[i, k] == 0``
    skipped. Skipping them gives the same bits as adding them: the sum starts at +0.0, so
    adding an exact zero leaves it unchanged (only a non-finite ``B[k, j]``, whose product
    with 0 is NaN, would differ). The filters' F, H and I - K H are mostly zeros."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            out[i, j] = 0.0
        for k in range(A.shape[1]):
            a = A[i, k]
            if a != 0.0:
                for j in range(B.shape[1]):
                    out[i, j] += a * B[k, j]


def mul_t(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = A @ B^T``, each entry summed in index order, the terms with ``B[j, k] == 0``
    skipped (the same bits, as in :func:`mul`)."""
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            out[i, j] = 0.0
    for j in range(B.shape[0]):
        for k in range(A.shape[1]):
            b = B[j, k]
            if b != 0.0:
                for i in range(A.shape[0]):
                    out[i, j] += A[i, k] * b


def gated_update(
    x: np.ndarray, P: np.ndarray, H: np.ndarray, z: np.ndarray, hx: np.ndarray,
    R: np.ndarray, gate: float, S: np.ndarray, SI: np.ndarray, y: np.ndarray, K: np.ndarray,
    xo: np.ndarray, Po: np.ndarray,
) -> tuple[float, bool]:  # fmt: skip
    """The innovation ``y = z - hx`` and its NIS ``y^T S^-1 y`` first; the state only if the
    NIS is <= ``gate``. Writes ``S`` (m, m), ``SI`` (m, m), ``y`` (m, 1) and, when accepted,
    ``K`` (n, m) and the updated ``xo`` (n, 1), ``Po`` (n, n); returns ``(nis, accepted)``."""
    n = x.shape[0]
    m = z.shape[0]
    PHT = np.empty((n, m))
    mul_t(P, H, PHT)
    mul(H, PHT, S)
    for i in range(m):
        for j in range(m):
            S[i, j] += R[i, j]
    inv = inverse(S)
    for i in range(m):
        for j in range(m):
            SI[i, j] = inv[i, j]
    for i in range(m):
        y[i, 0] = z[i, 0] - hx[i, 0]
    SIy = np.empty((m, 1))
    mul(SI, y, SIy)
    nis = 0.0
    for i in range(m):
        nis += y[i, 0] * SIy[i, 0]
    if not nis <= gate:  # NaN is rejected too
        return nis, False
    mul(PHT, SI, K)
    Ky = np.empty((n, 1))
    mul(K, y, Ky)
    for i in range(n):
        xo[i, 0] = x[i, 0] + Ky[i, 0]
    # Joseph form: (I - K H) P (I - K H)^T + K R K^T.
    A = np.empty((n, n))
    mul(K, H, A)
    for i in range(n):
        for j in range(n):
            A[i, j] = (1.0 if i == j else 0.0) - A[i, j]
    AP = np.empty((n, n))
    mul(A, P, AP)
    mul_t(AP, A, Po)
    KR = np.empty((n, m))
    mul(K, R, KR)
    KRK = np.empty((n, n))
    mul_t(KR, K, KRK)
    for i in range(n):
        for j in range(n):
            Po[i, j] += KRK[i, j]
    return nis, True


@kernel_set
def compiled(numba) -> dict:
    """:func:`predict`, :func:`inverse` and :func:`gated_update` compiled by numba (once
    per process, where an EKF is constructed; :mod:`standoff_mj.jit`)."""
    # C-contiguous 2-D arrays (what filterpy and the EKF allocate): the tighter type builds
    # faster (with any layout and a slice assignment, since removed, the set took 9 s; now
    # ~3 s).
    f, c = numba.float64, numba.float64[:, ::1]
    t = numba.types.Tuple
    return {
        mul: numba.void(c, c, c),
        mul_t: numba.void(c, c, c),
        predict: numba.void(c, c, c, c, c, c),
        inverse: c(c),
        gated_update: t((f, numba.boolean))(c, c, c, c, c, c, f, c, c, c, c, c, c),
    }
