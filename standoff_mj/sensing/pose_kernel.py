"""The camera's pose model in scalars (plain Python, compiled by numba): the true and the
reported camera orientation of :class:`standoff_mj.sensing.camera.CameraPose`.

Rotation matrices are row-major 9-tuples, world from camera (R_wc) or world from body
(R_wb); vectors 3-tuples. The products are written out in index order, so compiled and
interpreted give the same bits (tests/test_sensor_kernels.py); against numpy's 3 x 3 products
(BLAS, which may fuse multiply-adds) they differ by rounding only (~1e-16). Measured in a
60 s ``paper-2d-moving-real`` run, the two pose calls of a frame (their Python included)
cost 3.2 + 8.8 us against 22.4 + 20.6 us with numpy on 3 x 3 arrays.
"""

from __future__ import annotations

import math

from standoff_mj.frames import quat_to_mat, rotate
from standoff_mj.jit import kernel_set

__all__ = ["compiled", "mat3_mul", "mat3_mul_t", "mat3_t", "reported_rotation",
           "rotvec_mat", "true_rotation"]  # fmt: skip


def mat3_mul(A, B):
    """``A @ B`` of two row-major 3 x 3 matrices (9-tuples)."""
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6],
        A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
        A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6],
        A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
        A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6],
        A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
        A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )


def mat3_t(A):
    """The transpose of a row-major 3 x 3 matrix (9-tuple)."""
    return (A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8])


def mat3_mul_t(A, B):
    """``A @ B^T`` of two row-major 3 x 3 matrices (9-tuples)."""
    return mat3_mul(A, mat3_t(B))


def rotvec_mat(r0: float, r1: float, r2: float):
    """Rotation matrix (row-major 9-tuple) of the rotation vector ``r`` [rad] (Rodrigues:
    I + sin(a)/a K + (1 - cos a)/a^2 K^2, K = [r]x; I + K below 1e-12 rad)."""
    a = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if a < 1e-12:
        return (1.0, -r2, r1, r2, 1.0, -r0, -r1, r0, 1.0)
    s = math.sin(a) / a
    c = (1.0 - math.cos(a)) / (a * a)
    # K^2 = r r^T - a^2 I
    xx, yy, zz = r0 * r0, r1 * r1, r2 * r2
    xy, xz, yz = r0 * r1, r0 * r2, r1 * r2
    return (
        1.0 + c * (-yy - zz), -s * r2 + c * xy, s * r1 + c * xz,
        s * r2 + c * xy, 1.0 + c * (-xx - zz), -s * r0 + c * yz,
        -s * r1 + c * xz, s * r0 + c * yz, 1.0 + c * (-xx - yy),
    )  # fmt: skip


def _lag_rotation(R_b, rate_b, lag: float):
    """Exp(-omega_w lag): the stabiliser's lag rotation, omega_w = R_wb rate_b [rad/s]."""
    w0, w1, w2 = rotate(R_b, rate_b)
    return rotvec_mat(-(w0 * lag), -(w1 * lag), -(w2 * lag))


def true_rotation(R_pt, R_mis, has_mis: bool, q_true, rate_b, lag: float, q_est,
                  exact_att: bool):  # fmt: skip
    """The camera's true R_wc = Exp(dtheta) Exp(-omega_w lag) R(pan, tilt) R_mis.

    R_pt: R(pan, tilt) of the actual joint angles. R_mis: the mounting misalignment (camera
    frame; ignored unless ``has_mis``). q_true, q_est: the true and the navigator's
    attitude (wxyz); Exp(dtheta) = R_true R_est^T unless ``exact_att``. rate_b: the true
    body rate [rad/s, body FLU]; lag: the stabiliser's lag [s] (0: none).
    """
    R = mat3_mul(R_pt, R_mis) if has_mis else R_pt
    R_true = quat_to_mat(q_true)
    if lag > 0.0:
        R = mat3_mul(_lag_rotation(R_true, rate_b, lag), R)
    if not exact_att:
        R = mat3_mul(mat3_mul_t(R_true, quat_to_mat(q_est)), R)
    return R


def reported_rotation(R_pt, q_true, rate_b, lag: float):
    """The reported R_wc: R(pan, tilt) of the encoder reading with the stabiliser's lag
    rotation Exp(-omega_w lag) (from the true attitude and body rate), ``lag`` [s] > 0."""
    return mat3_mul(_lag_rotation(quat_to_mat(q_true), rate_b, lag), R_pt)


@kernel_set
def compiled(numba) -> dict:
    """The pose kernels compiled by numba (once per process; :mod:`standoff_mj.jit`)."""
    f, b = numba.float64, numba.boolean
    m, q, v = numba.types.UniTuple(f, 9), numba.types.UniTuple(f, 4), numba.types.UniTuple(f, 3)
    return {
        quat_to_mat: m(q),  # frames.quat_to_mat and frames.rotate, compiled into this set
        rotate: v(m, v),
        mat3_mul: m(m, m),
        mat3_t: m(m),
        mat3_mul_t: m(m, m),
        rotvec_mat: m(f, f, f),
        _lag_rotation: m(m, v, f),
        true_rotation: m(m, m, b, q, v, f, q, b),
        reported_rotation: m(m, q, v, f),
    }
