"""The corrected command of eqs. 26/33 in plain floats: the guidance kernel's source of eq. 29.

:func:`speed_correction_root` is eq. (29) once, for :func:`corrected_command` (the command
:class:`~standoff_mj.guidance.law.GuidanceLaw` flies) and :func:`corrected_command_acceleration`
(its analytic feed-forward); numba compiles all three into the guidance kernel set
(:func:`standoff_mj.guidance.law.compiled`). :func:`standoff_mj.guidance.fields.speed_correction`
is the same root over arrays (input checks, broadcasting, ``np.where`` for the branch) and
gives the same bits (tests/test_guidance.py); the vectorised fields compute the unit radial
vector by a scaled ``hypot`` (safe at subnormal distances) where these use ``sqrt(x^2 + y^2)``
as the kernel always has, so the commands agree to rounding, not to the bit.
"""

from __future__ import annotations

import math

__all__ = ["corrected_command", "corrected_command_acceleration", "speed_correction_root"]


def speed_correction_root(
    gx: float, gy: float, gz: float, vtx: float, vty: float, vtz: float, v0: float
) -> tuple[float, float]:
    """Eq. (29) with ``|g|^2`` leading (ERRATA #5): the positive alpha with ``|alpha g + v_t|
    = v0`` for the field ``g`` [m/s] and target velocity ``v_t`` [m/s] (``|v_t| < v0``, the
    caller's to ensure: ERRATA #6), and the square root of the discriminant (``= g.(alpha g
    + v_t)``). Returns ``(alpha, sqrt)``."""
    ga = gx * gx + gy * gy + gz * gz
    gb = gx * vtx + gy * vty + gz * vtz
    gc = vtx * vtx + vty * vty + vtz * vtz - v0 * v0
    s = math.sqrt(gb * gb - ga * gc)
    # Cancellation-free form of the positive root for either sign of gb.
    alpha = -gc / (gb + s) if gb > 0 else (s - gb) / ga
    return alpha, s


def corrected_command(
    rx: float, ry: float, rz: float, vtx: float, vty: float, vtz: float, big_r: float,
    v0: float, direction: float, dimension: float, height: float, kappa: float,
) -> tuple[float, float, float]:  # fmt: skip
    """Corrected command (eq. 26/33) [m/s, world] for a relative position (rx, ry, rz) [m]
    and target velocity (vtx, vty, vtz) [m/s] (|v_t| < v0): the field of eq. 19 (2-D) or 31
    (3-D) with radius ``big_r`` [m], speed ``v0`` [m/s], ``direction`` +-1, ``height`` [m]
    and ``kappa`` [-], scaled by eq. 29 (a kernel)."""
    r2 = rx * rx + ry * ry
    r = math.sqrt(r2)
    if r > 0.0:
        ux, uy = rx / r, ry / r
    else:
        ux, uy = 1.0, 0.0
    rr2 = big_r * big_r
    k = v0 / (r2 + rr2)
    a = r2 - rr2
    b = 2.0 * big_r * direction * r
    gx = k * (-ux * a - uy * b)
    gy = k * (-uy * a + ux * b)
    if dimension == 3:
        gz = -kappa * v0 * (rz * rz - height * height) / (r2 + rr2)  # ERRATA #4
    else:
        gz = vtz = 0.0
    alpha = speed_correction_root(gx, gy, gz, vtx, vty, vtz, v0)[0]
    return alpha * gx + vtx, alpha * gy + vty, alpha * gz + vtz


def corrected_command_acceleration(
    rx: float,
    ry: float,
    rz: float,
    vtx: float,
    vty: float,
    vtz: float,
    radius: float,
    speed: float,
    direction: int = 1,
    dimension: int = 2,
    height: float = 100.0,
    kappa: float = 1.0,
) -> tuple[float, float, float]:
    """Derivative of the corrected command (eq. 26/33) along its own flow [m/s^2, world].

    Analytic form of the acceleration feed-forward (ERRATA #3) for a constant-velocity
    target: ``a = Dc w`` with ``c = alpha g + v_t`` and the relative flow ``w = c - v_t =
    alpha g``. Differentiating eq. (29) along ``w`` gives ``d alpha = -alpha c.dg / g.c``
    (``g.c = alpha |g|^2 + g.v_t`` is the square root of the discriminant of eq. 29, > 0), so

        a = alpha (dg - (c.dg / g.c) g),    dg = Dg w

    with ``Dg`` the Jacobian of eq. (19) / (31) written as ``g_xy = -f1(r) p + f2(r) J p``
    (``J`` the +90 deg rotation, ``f1 = v0 (r^2 - R^2) / (r (r^2 + R^2))``, ``f2 = 2 d R v0 /
    (r^2 + R^2)``). Inputs: relative position ``r = p_uav - p_target`` [m], target velocity
    [m/s] (``|v_t| < speed``), the field's parameters (``speed`` = v0 [m/s]). In 2-D the z
    inputs are ignored and ``az = 0``. Plain floats (the guidance block's hot path); at
    ``r = 0`` (field undefined there) it returns zeros.
    """
    r2 = rx * rx + ry * ry
    r = math.sqrt(r2)
    if r == 0.0:
        return 0.0, 0.0, 0.0
    rr2 = radius * radius
    q = r2 + rr2
    v0 = speed
    f1 = v0 * (r2 - rr2) / (r * q)
    f2 = 2.0 * direction * radius * v0 / q
    gx = -f1 * rx - f2 * ry
    gy = -f1 * ry + f2 * rx
    if dimension == 3:
        zz = rz * rz - height * height
        gz = -kappa * v0 * zz / q  # eq. (31), ERRATA #4
    else:
        gz = vtz = 0.0
    alpha, s = speed_correction_root(gx, gy, gz, vtx, vty, vtz, v0)
    wx, wy, wz = alpha * gx, alpha * gy, alpha * gz  # the relative flow
    # dg = Dg w. dr = (p.w) / r; f1' = v0 (R^4 + 4 R^2 r^2 - r^4) / (r^2 q^2), f2' = -2 r f2 / q.
    pw = rx * wx + ry * wy
    dr = pw / r
    df1 = v0 * (rr2 * rr2 + 4.0 * rr2 * r2 - r2 * r2) / (r2 * q * q) * dr
    df2 = -2.0 * r * f2 / q * dr
    dgx = -df1 * rx - f1 * wx - df2 * ry - f2 * wy
    dgy = -df1 * ry - f1 * wy + df2 * rx + f2 * wx
    if dimension == 3:
        # gz = -kappa v0 (z^2 - H^2) / q: d/dt through z and through q (dq = 2 p.w).
        dgz = -kappa * v0 * (2.0 * rz * wz / q - zz * 2.0 * pw / (q * q))
    else:
        dgz = 0.0
    cx, cy, cz = wx + vtx, wy + vty, wz + vtz
    ratio = (cx * dgx + cy * dgy + cz * dgz) / s  # s = g.c (positive root of eq. 29)
    return (
        alpha * (dgx - ratio * gx),
        alpha * (dgy - ratio * gy),
        alpha * (dgz - ratio * gz),
    )
