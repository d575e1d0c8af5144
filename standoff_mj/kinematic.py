"""The paper's kinematic models (section 4), for reproduction and fast studies.

* :func:`simulate_unicycle` - eqs. (11)-(16), (21), (24): constant airspeed,
  heading driven by the turn rate ``u2``, limited to ``w_max``; heading loop
  ``u2 = phi_d_dot - k1 (phi - phi_d)`` with the feed-forward of eq. (25) for a
  stationary target and the time derivative of the corrected heading otherwise
  (ERRATA #3). Wind is zero, as in the paper.
* :func:`simulate_point_mass` - a point that follows the corrected command of
  eq. (26)/(33) exactly (2-D or 3-D); the reference the 6-DOF run is held to.

Both are tight plain-float loops (Euler at ``dt``): a 400 s run at 100 Hz takes
about a tenth of a second. They return a :class:`KinematicLog` whose fields
match the rollout log's names, so :mod:`standoff_mj.metrics` reads either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from standoff_mj.frames import wrap_angle
from standoff_mj.guidance import GuidanceLaw, GuidanceParams, heading_rate_feedforward


@dataclass(frozen=True)
class KinematicLog:
    """Time series of a kinematic run (N samples, every ``dt``).

    t [s]; uav_pos (N, 3) world ENU [m]; uav_vel (N, 3) [m/s]; target_pos (N, 3) [m];
    target_vel (N, 3) [m/s]; heading (N,) [rad] (unicycle; velocity heading for the
    point mass); turn_rate (N,) [rad/s] (unicycle u2; heading rate for the point mass).
    """

    t: np.ndarray
    uav_pos: np.ndarray
    uav_vel: np.ndarray
    target_pos: np.ndarray
    target_vel: np.ndarray
    heading: np.ndarray
    turn_rate: np.ndarray


def _check(duration: float, dt: float) -> int:
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise ValueError(f"dt must be in (0, duration], got {dt!r}")
    return int(round(duration / dt)) + 1


def _target_table(target, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    for i in range(n):
        s = target.state(i * dt)
        pos[i] = s.position_w
        vel[i] = s.velocity_w
    return pos, vel


def simulate_unicycle(
    params: GuidanceParams,
    target,
    uav_position: tuple[float, float],
    heading0: float = 0.0,
    w_max: float = 0.1,
    k1: float = 0.5,
    duration: float = 400.0,
    dt: float = 0.01,
) -> KinematicLog:
    """Eqs. (11)-(16), (24): unicycle at airspeed ``params.speed`` [m/s], ``|u2| <= w_max``.

    ``target`` is a motion profile (``state(t)``, see :mod:`standoff_mj.target`);
    ``uav_position`` (x, y) [m]; ``heading0`` [rad]; ``k1`` [1/s] heading gain.
    """
    if not (math.isfinite(w_max) and w_max > 0):
        raise ValueError(f"w_max must be > 0 rad/s, got {w_max!r}")
    if not (math.isfinite(k1) and k1 > 0):
        raise ValueError(f"k1 must be > 0 1/s, got {k1!r}")
    n = _check(duration, dt)
    tpos, tvel = _target_table(target, n, dt)
    p2 = GuidanceParams(**{**_fields(params), "dimension": 2})
    law = GuidanceLaw(p2)
    v0 = p2.speed
    stationary = not np.any(tvel[:, :2])
    tp, tv = tpos.tolist(), tvel.tolist()
    xs = np.empty(n)
    ys = np.empty(n)
    hs = np.empty(n)
    us = np.empty(n)
    x, y = float(uav_position[0]), float(uav_position[1])
    phi = heading0
    phi_d_prev = None
    cmd = law.command
    for i in range(n):
        txp, typ = tp[i][0], tp[i][1]
        vtx, vty = tv[i][0], tv[i][1]
        cx, cy, _ = cmd(x - txp, y - typ, 0.0, vtx, vty, 0.0)
        phi_d = math.atan2(cy, cx)  # eq. (21)
        if stationary:
            r = math.hypot(x - txp, y - typ)
            ff = float(heading_rate_feedforward(r, p2.radius, v0, p2.direction))  # eq. (25)
        elif phi_d_prev is None:
            ff = 0.0
        else:
            ff = wrap_angle(phi_d - phi_d_prev) / dt  # ERRATA #3: derivative of eq. (26)
        phi_d_prev = phi_d
        u2 = ff - k1 * wrap_angle(phi - phi_d)  # eq. (24)
        u2 = min(w_max, max(-w_max, u2))  # eq. (16)
        xs[i], ys[i], hs[i], us[i] = x, y, phi, u2
        x += v0 * math.cos(phi) * dt  # eqs. (11), (12), (14), zero wind
        y += v0 * math.sin(phi) * dt
        phi += u2 * dt
    t = np.arange(n) * dt
    uav_pos = np.stack((xs, ys, np.full(n, p2.altitude)), axis=-1)
    uav_vel = np.stack((v0 * np.cos(hs), v0 * np.sin(hs), np.zeros(n)), axis=-1)
    return KinematicLog(t, uav_pos, uav_vel, tpos, tvel, hs, us)


def simulate_point_mass(
    params: GuidanceParams,
    target,
    uav_position: tuple[float, float, float],
    duration: float = 400.0,
    dt: float = 0.01,
) -> KinematicLog:
    """A point whose velocity equals the corrected command of eq. (26)/(33) exactly.

    2-D (``params.dimension == 2``): horizontal command, altitude held at
    ``uav_position[2]``. 3-D: the full command of eq. (33).
    """
    n = _check(duration, dt)
    tpos, tvel = _target_table(target, n, dt)
    law = GuidanceLaw(params)
    tp, tv = tpos.tolist(), tvel.tolist()
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    x, y, z = (float(v) for v in uav_position)
    three_d = params.dimension == 3
    cmd = law.command
    for i in range(n):
        t_i, v_i = tp[i], tv[i]
        cx, cy, cz = cmd(
            x - t_i[0], y - t_i[1], z - t_i[2], v_i[0], v_i[1], v_i[2] if three_d else 0.0
        )
        if not three_d:
            cz = 0.0
        pos[i] = (x, y, z)
        vel[i] = (cx, cy, cz)
        x += cx * dt
        y += cy * dt
        z += cz * dt
    t = np.arange(n) * dt
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    turn = np.gradient(np.unwrap(heading), dt)
    return KinematicLog(t, pos, vel, tpos, tvel, heading, turn)


def _fields(p: GuidanceParams) -> dict:
    return {name: getattr(p, name) for name in p.__dataclass_fields__}
