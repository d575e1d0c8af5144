"""filterpy's EKF predict and update equations as kernels (plain Python, compiled by numba).

:class:`standoff_mj.estimation.ekf._EKF` (a filterpy ``ExtendedKalmanFilter``) runs these
compiled (:func:`compiled`): the equations are filterpy's own (``x = F x``,
``P = F P F^T + Q``; ``S = H P H^T + R``, ``K = P H^T S^-1``, the Joseph-form covariance
update), as explicit loops in a fixed order, with ``S^-1`` by Gauss-Jordan elimination with
partial pivoting (LAPACK's ``dgesv`` behind ``numpy.linalg.inv`` pivots the same way). The
loops sum in another order than numpy's BLAS calls, so the results differ from the numpy
expressions by rounding (~1e-16 relative; tests/test_kernels.py bounds it) while compiled and
interpreted give the same bits. Compiled, a camera frame's predict and update cost ~3 us
against ~45-50 us of numpy calls on 4-vectors (BENCHMARKS.md).

Arrays are float64: x (n, 1), P and F and Q (n, n), H (m, n), z and hx (m, 1), R (m, m).
"""

from __future__ import annotations

import types

import numpy as np

from standoff_mj.jit import compile_kernels

__all__ = ["compiled", "gated_update", "inverse", "predict"]


def predict(
    F: np.ndarray, x: np.ndarray, P: np.ndarray, Q: np.ndarray, xo: np.ndarray, Po: np.ndarray
) -> None:
    """``xo = F x`` and ``Po = F P F^T + Q`` (outputs passed in: numba's boxing of a returned
    array costs ~1 us, an ``np.empty`` ~0.2 us)."""
    n = x.shape[0]
    FP = np.empty((n, n))
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += F[i, k] * x[k, 0]
        xo[i, 0] = s
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += F[i, k] * P[k, j]
            FP[i, j] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += FP[i, k] * F[j, k]
            Po[i, j] = s + Q[i, j]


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
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += P[i, k] * H[j, k]
            PHT[i, j] = s
    for i in range(m):
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += H[i, k] * PHT[k, j]
            S[i, j] = s + R[i, j]
    SI[:, :] = inverse(S)
    for i in range(m):
        y[i, 0] = z[i, 0] - hx[i, 0]
    nis = 0.0
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += SI[i, j] * y[j, 0]
        nis += y[i, 0] * s
    if not nis <= gate:  # NaN is rejected too
        return nis, False
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += PHT[i, k] * SI[k, j]
            K[i, j] = s
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += K[i, k] * y[k, 0]
        xo[i, 0] = x[i, 0] + s
    # Joseph form: (I - K H) P (I - K H)^T + K R K^T.
    A = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(m):
                s += K[i, k] * H[k, j]
            A[i, j] = (1.0 if i == j else 0.0) - s
    AP = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += A[i, k] * P[k, j]
            AP[i, j] = s
    KR = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += K[i, k] * R[k, j]
            KR[i, j] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += AP[i, k] * A[j, k]
            t = 0.0
            for k in range(m):
                t += KR[i, k] * K[j, k]
            Po[i, j] = s + t
    return nis, True


_COMPILED = None


def compiled() -> types.SimpleNamespace:
    """:func:`predict`, :func:`inverse` and :func:`gated_update` compiled by numba (once
    per process, where an EKF is constructed; :mod:`standoff_mj.jit`)."""
    global _COMPILED
    if _COMPILED is None:

        def sigs(numba) -> dict:
            f, a = numba.float64, numba.float64[:, :]
            c = numba.float64[:, ::1]  # what the kernels allocate
            t = numba.types.Tuple
            return {
                predict: numba.void(a, a, a, a, a, a),
                inverse: c(a),
                gated_update: t((f, numba.boolean))(a, a, a, a, a, a, f, a, a, a, a, a, a),
            }

        _COMPILED = compile_kernels(sigs)
    return _COMPILED
