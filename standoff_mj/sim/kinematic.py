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
match the rollout log's names, so :mod:`standoff_mj.sim.metrics` reads either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from standoff_mj.guidance.law import GuidanceLaw, GuidanceParams
from standoff_mj.sim import budget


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


def _check(duration: float, dt: float, vehicles: int = 1) -> int:
    """The step count; MemoryError before any work if its record would not fit in memory
    (the record grows by a bounded amount per step, sim/budget.py)."""
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise ValueError(f"dt must be in (0, duration], got {dt!r}")
    n = int(round(duration / dt)) + 1
    need = n * budget.kinematic_step_bytes(vehicles)
    avail = budget.available_memory()
    if avail is not None and need > budget.MEMORY_FRACTION * avail:
        raise MemoryError(
            f"a kinematic run of {n} steps (duration {duration:g} s at dt {dt:g} s) would "
            f"need about {budget.format_bytes(need)}; {budget.format_bytes(avail)} available"
        )
    return n


def _target_table(target, n: int, dt: float) -> tuple[list, list]:
    """Target positions and velocities at every step, as lists of 3-tuples (cheap to index)."""
    states = [target.state(i * dt) for i in range(n)]
    return [s.position_w for s in states], [s.velocity_w for s in states]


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

    ``target`` is a motion profile (``state(t)``, see :mod:`standoff_mj.world.target`);
    ``uav_position`` (x, y) [m]; ``heading0`` [rad]; ``k1`` [1/s] heading gain.
    """
    if not (math.isfinite(w_max) and w_max > 0):
        raise ValueError(f"w_max must be > 0 rad/s, got {w_max!r}")
    if not (math.isfinite(k1) and k1 > 0):
        raise ValueError(f"k1 must be > 0 1/s, got {k1!r}")
    n = _check(duration, dt)
    tp, tv = _target_table(target, n, dt)
    p2 = GuidanceParams(**{**_fields(params), "dimension": 2})
    law = GuidanceLaw(p2)
    v0 = p2.speed
    stationary = not any(v[0] or v[1] for v in tv)
    big_r, direction = p2.radius, p2.direction
    # Plain lists in the loop: a numpy element write costs ~0.1 us, an append ~0.03 us.
    xs, ys, hs, us = [], [], [], []
    x, y = float(uav_position[0]), float(uav_position[1])
    phi = heading0
    phi_d_prev = None
    cmd = law.command
    atan2, cos, sin, pi, tau = math.atan2, math.cos, math.sin, math.pi, 2.0 * math.pi
    for (txp, typ, _), (vtx, vty, _) in zip(tp, tv, strict=True):
        cx, cy, _ = cmd(x - txp, y - typ, 0.0, vtx, vty, 0.0)
        phi_d = atan2(cy, cx)  # eq. (21)
        if stationary:
            r2 = (x - txp) ** 2 + (y - typ) ** 2
            # eq. (25), heading_rate_feedforward() in floats
            ff = direction * 4.0 * v0 * big_r**3 / (r2 + big_r * big_r) ** 2
        elif phi_d_prev is None:
            ff = 0.0
        else:
            # ERRATA #3: derivative of the eq. (26) heading; wrap_angle() inlined
            ff = ((phi_d - phi_d_prev + pi) % tau - pi) / dt
        phi_d_prev = phi_d
        u2 = ff - k1 * ((phi - phi_d + pi) % tau - pi)  # eq. (24)
        u2 = w_max if u2 > w_max else (-w_max if u2 < -w_max else u2)  # eq. (16)
        xs.append(x)
        ys.append(y)
        hs.append(phi)
        us.append(u2)
        x += v0 * cos(phi) * dt  # eqs. (11), (12), (14), zero wind
        y += v0 * sin(phi) * dt
        phi += u2 * dt
    t = np.arange(n) * dt
    hs, us = np.array(hs), np.array(us)
    uav_pos = np.stack((xs, ys, np.full(n, p2.altitude)), axis=-1)
    uav_vel = np.stack((v0 * np.cos(hs), v0 * np.sin(hs), np.zeros(n)), axis=-1)
    return KinematicLog(t, uav_pos, uav_vel, np.array(tp), np.array(tv), hs, us)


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
    tp, tv = _target_table(target, n, dt)
    law = GuidanceLaw(params)
    pos, vel = [], []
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
        pos.append((x, y, z))
        vel.append((cx, cy, cz))
        x += cx * dt
        y += cy * dt
        z += cz * dt
    t = np.arange(n) * dt
    pos, vel = np.array(pos), np.array(vel)
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    turn = np.gradient(np.unwrap(heading), dt)
    return KinematicLog(t, pos, vel, np.array(tp), np.array(tv), heading, turn)


def _fields(p: GuidanceParams) -> dict:
    return {name: getattr(p, name) for name in p.__dataclass_fields__}


@dataclass(frozen=True)
class FleetKinematicLog:
    """Time series of a kinematic fleet (T samples every ``dt``, N vehicles).

    t [s]; fleet_pos (T, N, 3) [m]; fleet_vel (T, N, 3) [m/s]; fleet_speed (T, N)
    commanded speed [m/s]; heading (T, N) [rad]; turn_rate (T, N) [rad/s]; target_pos,
    target_vel (T, 3).
    """

    t: np.ndarray
    fleet_pos: np.ndarray
    fleet_vel: np.ndarray
    fleet_speed: np.ndarray
    heading: np.ndarray
    turn_rate: np.ndarray
    target_pos: np.ndarray
    target_vel: np.ndarray

    def vehicle(self, i: int) -> KinematicLog:
        """Vehicle ``i`` as a single-vehicle :class:`KinematicLog` (for the metrics)."""
        return KinematicLog(self.t, self.fleet_pos[:, i], self.fleet_vel[:, i], self.target_pos,
                            self.target_vel, self.heading[:, i], self.turn_rate[:, i])  # fmt: skip


def simulate_fleet(
    params: list[GuidanceParams],
    target,
    starts: list[tuple[float, float, float]],
    coordinator,
    comm_dt: float,
    *,
    model: str = "point_mass",
    heading0: float = 0.0,
    w_max: float = 0.1,
    k1: float = 0.5,
    duration: float = 400.0,
    dt: float = 0.01,
    drop: tuple[int, float] = (-1, math.inf),
) -> FleetKinematicLog:
    """N kinematic vehicles (point mass or unicycle, as above) phase-coordinated on the
    target's truth: every ``comm_dt`` [s] ``coordinator.speeds`` (a
    :class:`standoff_mj.guidance.coordination.PhaseCoordinator`) sets each vehicle's speed,
    within its band. params: each vehicle's guidance (altitude / height per vehicle);
    starts: each vehicle's start position [m]; drop: (index, time [s]) of a vehicle that
    leaves the ring. The unicycle flies at its commanded speed as airspeed (2-D)."""
    n_v = len(params)
    n = _check(duration, dt, n_v)
    tp, tv = _target_table(target, n, dt)
    laws = [GuidanceLaw(p) for p in params]
    every = max(1, int(round(comm_dt / dt)))
    three_d = params[0].dimension == 3
    uni = model == "unicycle"
    pos = [list(map(float, s)) for s in starts]
    if uni:
        for p, law in zip(pos, laws, strict=True):
            p[2] = law.params.altitude
    phi = [heading0] * n_v
    phi_prev = [None] * n_v
    out_p = np.empty((n, n_v, 3))
    out_v = np.empty((n, n_v, 3))
    out_s = np.empty((n, n_v))
    out_h = np.empty((n, n_v))
    out_u = np.empty((n, n_v))
    pi, tau = math.pi, 2.0 * math.pi
    active = [True] * n_v
    for k in range(n):
        t = k * dt
        txp, typ, tzp = tp[k]
        vtx, vty, vtz = tv[k]
        if k % every == 0:
            if drop[0] >= 0 and t >= drop[1]:
                active[drop[0]] = False
            est = [((txp, typ, tzp), (vtx, vty, vtz))] * n_v
            for law, v in zip(laws, coordinator.speeds(t, pos, est, active), strict=True):
                law.speed = v
        for i, law in enumerate(laws):
            x, y, z = pos[i]
            cx, cy, cz = law.command(x - txp, y - typ, z - tzp, vtx, vty, vtz if three_d else 0.0)
            if not three_d:
                cz = 0.0
            if uni:
                v0 = law.speed
                phi_d = math.atan2(cy, cx)
                ff = 0.0 if phi_prev[i] is None else ((phi_d - phi_prev[i] + pi) % tau - pi) / dt
                phi_prev[i] = phi_d
                u2 = ff - k1 * ((phi[i] - phi_d + pi) % tau - pi)
                u2 = w_max if u2 > w_max else (-w_max if u2 < -w_max else u2)
                vx, vy, vz = v0 * math.cos(phi[i]), v0 * math.sin(phi[i]), 0.0
                out_h[k, i], out_u[k, i] = phi[i], u2
                phi[i] += u2 * dt
            else:
                vx, vy, vz = cx, cy, cz
                out_h[k, i], out_u[k, i] = math.atan2(cy, cx), math.nan
            out_p[k, i] = (x, y, z)
            out_v[k, i] = (vx, vy, vz)
            out_s[k, i] = law.speed
            pos[i] = [x + vx * dt, y + vy * dt, z + vz * dt]
    if not uni:
        out_u = np.gradient(np.unwrap(out_h, axis=0), dt, axis=0)
    t = np.arange(n) * dt
    return FleetKinematicLog(t, out_p, out_v, out_s, out_h, out_u, np.array(tp), np.array(tv))
