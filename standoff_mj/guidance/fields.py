"""Lyapunov vector-field guidance for standoff tracking (paper sections 2, 4, 5).

Public, vectorised functions (leading dimensions broadcast; a ``(N, 2)`` or
``(N, 3)`` array of relative positions gives ``(N, 2)``/``(N, 3)`` commands):

* :func:`lyapunov_field_2d` - eq. (19)
* :func:`lyapunov_field_3d` - eq. (31), vertical sign corrected (ERRATA #4)
* :func:`ring_field` - eq. (9), corrected (ERRATA #1-2)
* :func:`speed_correction` - positive root of eq. (29), ``|g|^2`` leading (ERRATA #5-6)
* :func:`heading_rate_feedforward` - eq. (25)

Relative position ``rel = p_uav - p_target`` in world ENU metres; commands are
world ENU velocities [m/s]. ``direction=+1`` orbits counter-clockwise seen from
above, ``-1`` clockwise.

Singular points. Directly above/below the target (horizontal distance 0) the
radial direction is undefined; every function then uses the +x axis as the
radial direction, so the 2-D field returns ``(speed, 0)`` (fly outwards along
+x) and never NaN.

The closed-loop block that flies these equations is
:class:`standoff_mj.guidance.law.GuidanceLaw`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

# Importable from here as before (tests, benchmarks and docs name it so).
from standoff_mj.guidance.command import (
    corrected_command_acceleration as corrected_command_acceleration,
)
from standoff_mj.validate import positive_number

if TYPE_CHECKING:
    from standoff_mj.guidance.law import GuidanceParams


# --------------------------------------------------------------------------- checks
def _check_direction(direction: int) -> None:
    if direction not in (1, -1):
        raise ValueError(
            f"direction must be +1 (counter-clockwise) or -1 (clockwise), got {direction!r}"
        )


def _points(rel: np.ndarray, dim: int, name: str) -> np.ndarray:
    a = np.asarray(rel, dtype=float)
    if a.ndim == 0 or a.shape[-1] != dim:
        raise ValueError(f"{name} must have a last dimension of {dim}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a[~np.isfinite(a)].ravel()[:3]} in it")
    return a


def _unit_radial(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = np.hypot(x, y)
    # Scale by the larger component first: at subnormal x, y the rounded hypot loses the
    # ratio (hypot(5e-324, 5e-324) == 5e-324 gave |u| = sqrt(2)); x/s, y/s are O(1).
    s = np.maximum(np.abs(x), np.abs(y))
    safe = s > 0.0
    ss = np.where(safe, s, 1.0)
    xs, ys = x / ss, y / ss
    n = np.where(safe, np.hypot(xs, ys), 1.0)
    ux = np.where(safe, xs / n, 1.0)
    uy = np.where(safe, ys / n, 0.0)
    return r, ux, uy


# --------------------------------------------------------------------------- fields
def lyapunov_field_2d(rel_xy, radius: float, speed: float, direction: int = 1) -> np.ndarray:
    """Eq. (19): the 2-D Lyapunov guidance vector field [m/s].

    ``g = v0 / (r (r^2 + R^2)) [-x (r^2 - R^2) - d y 2 r R, -y (r^2 - R^2) + d x 2 r R]``
    with ``d = direction``; ``|g| = v0`` everywhere and the radial rate is
    ``-v0 (r^2 - R^2) / (r^2 + R^2)``. The factor ``r`` is divided out
    analytically (unit radial vector), so ``rel = 0`` gives ``(v0, 0)``.
    """
    positive_number("radius", radius)
    positive_number("speed", speed)
    _check_direction(direction)
    rel = _points(rel_xy, 2, "rel_xy")
    r, ux, uy = _unit_radial(rel[..., 0], rel[..., 1])
    r2, rr2 = r * r, radius * radius
    k = speed / (r2 + rr2)
    a = r2 - rr2
    b = 2.0 * radius * direction * r
    return np.stack((k * (-ux * a - uy * b), k * (-uy * a + ux * b)), axis=-1)


def lyapunov_field_3d(
    rel_xyz, radius: float, height: float, speed: float, kappa: float = 1.0, direction: int = 1
) -> np.ndarray:
    """Eq. (31) with ERRATA #4: the 3-D field [m/s].

    Horizontal part as eq. (19); vertical part
    ``g_z = -kappa v0 (z_r^2 - H^2) / (r^2 + R^2)`` (the printed ``+`` drives the
    UAV away from ``z_r = H``). The height equilibrium ``z_r = H`` attracts for
    ``z_r > 0`` (UAV above the target, the operating region; ERRATA #5).
    ``|g| >= v0``.
    """
    positive_number("height", height)
    positive_number("kappa", kappa)
    rel = _points(rel_xyz, 3, "rel_xyz")
    gxy = lyapunov_field_2d(rel[..., :2], radius, speed, direction)
    r2 = rel[..., 0] ** 2 + rel[..., 1] ** 2
    z = rel[..., 2]
    # eq. (31), sign corrected: ERRATA #4
    gz = -kappa * speed * (z * z - height * height) / (r2 + radius * radius)
    return np.concatenate((gxy, gz[..., None]), axis=-1)


def ring_field(rel_xyz, radius: float, speed: float, gamma: float) -> np.ndarray:
    """Eq. (9) with ERRATA #1-2: the section-2 ring field, ``|command| = speed`` everywhere.

    ``v / (rho D) [-(rho - R) x - gamma R y, -(rho - R) y + gamma R x, -z rho]`` with
    ``rho = hypot(x, y)`` and ``D = sqrt(z^2 + (rho - R)^2 + R^2 gamma^2)``.
    ``gamma`` (non-zero) sets the rotation strength; its sign the orbit sense
    (``gamma > 0`` counter-clockwise).
    """
    positive_number("radius", radius)
    positive_number("speed", speed)
    if not (isinstance(gamma, (int, float, np.floating)) and math.isfinite(gamma) and gamma != 0):
        raise ValueError(
            f"gamma must be a finite non-zero number (0 leaves the field undefined on the ring), "
            f"got {gamma!r}"
        )
    rel = _points(rel_xyz, 3, "rel_xyz")
    rho, ux, uy = _unit_radial(rel[..., 0], rel[..., 1])
    z = rel[..., 2]
    e = rho - radius
    d = np.sqrt(z * z + e * e + (radius * gamma) ** 2)
    k = speed / d
    # eq. (9), rotation-term sign corrected and alpha with its square root: ERRATA #1-2
    return np.stack(
        (k * (-e * ux - gamma * radius * uy), k * (-e * uy + gamma * radius * ux), -k * z), axis=-1
    )


def speed_correction(field, target_velocity, speed: float) -> np.ndarray:
    """Eq. (29): the positive correction factor alpha with ``|alpha g + v_t| = speed``.

    Solves ``alpha^2 |g|^2 + 2 alpha g.v_t + |v_t|^2 - v0^2 = 0`` (``|g|^2`` as the
    leading coefficient, valid in 3-D: ERRATA #5). The positive root exists only
    while ``|v_t| < v0`` (ERRATA #6); otherwise ``ValueError`` names both speeds.
    Returns alpha [-] with the leading shape of ``field``. The array form of
    :func:`~standoff_mj.guidance.command.speed_correction_root` (the kernel's), same bits.
    """
    positive_number("speed", speed)
    g = np.asarray(field, dtype=float)
    vt = np.asarray(target_velocity, dtype=float)
    if vt.shape[-1] != g.shape[-1]:
        raise ValueError(f"target_velocity has dimension {vt.shape[-1]}, field has {g.shape[-1]}")
    vt2 = np.sum(vt * vt, axis=-1)
    vmax = float(np.sqrt(np.max(vt2)))
    if not np.all(np.isfinite(vt2)) or vmax >= speed:
        raise ValueError(
            f"target speed {vmax:.6g} m/s must be below the UAV speed {speed:.6g} m/s "
            "for the speed correction of eq. (29) to have a positive root"
        )
    a = np.sum(g * g, axis=-1)
    if np.any(a <= 0):
        raise ValueError("field has zero magnitude somewhere; alpha is undefined")
    b = np.sum(g * vt, axis=-1)
    c = vt2 - speed * speed  # < 0, so the roots have opposite signs
    s = np.sqrt(b * b - a * c)
    # Cancellation-free form of the positive root for either sign of b.
    return np.where(b > 0, -c / np.where(b > 0, b + s, 1.0), (s - b) / a)


def heading_rate_feedforward(distance, radius: float, speed: float, direction: int = 1):
    """Eq. (25): heading rate [rad/s] of the 2-D field along its own flow (stationary target).

    ``4 v0 R^3 / (r^2 + R^2)^2`` times ``direction``; equals ``v0 / R`` on the
    circle (ERRATA #3). For a moving target use the corrected command instead
    (:class:`GuidanceLaw` differences it).
    """
    positive_number("radius", radius)
    positive_number("speed", speed)
    _check_direction(direction)
    r = np.asarray(distance, dtype=float)
    return direction * 4.0 * speed * radius**3 / (r * r + radius * radius) ** 2


def lyapunov_2d(rel_xy, radius: float) -> np.ndarray:
    """Eq. (17): ``V = (r^2 - R^2)^2`` [m^4]."""
    rel = np.asarray(rel_xy, dtype=float)
    return (rel[..., 0] ** 2 + rel[..., 1] ** 2 - radius * radius) ** 2


def lyapunov_3d(rel_xyz, radius: float, height: float) -> np.ndarray:
    """Eq. (30): ``V = (r^2 - R^2)^2 + (z_r^2 - H^2)^2`` [m^4]."""
    rel = np.asarray(rel_xyz, dtype=float)
    return lyapunov_2d(rel[..., :2], radius) + (rel[..., 2] ** 2 - height * height) ** 2


def corrected_command(rel, target_velocity, params: GuidanceParams) -> np.ndarray:
    """Eq. (26) (2-D) / (33) (3-D), vectorised: ``alpha g + v_t`` [m/s]. The scalar kernel is
    :func:`standoff_mj.guidance.command.corrected_command` (equal to rounding: its module
    docstring says why not to the bit)."""
    if params.dimension == 2:
        g = lyapunov_field_2d(
            np.asarray(rel)[..., :2], params.radius, params.speed, params.direction
        )
        vt = np.asarray(target_velocity, dtype=float)[..., :2]
    else:
        g = lyapunov_field_3d(
            rel, params.radius, params.height, params.speed, params.kappa, params.direction
        )
        vt = np.asarray(target_velocity, dtype=float)
    alpha = speed_correction(g, vt, params.speed)
    return alpha[..., None] * g + vt
