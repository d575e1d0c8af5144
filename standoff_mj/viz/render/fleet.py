"""Views of a fleet run: which vehicle the chase and onboard views follow, and the others.

A log holds vehicle 0 in its ``uav_*`` columns and every vehicle's position and velocity in
``fleet_pos`` / ``fleet_vel`` (``(T, N, 3)``, world ENU). :func:`vehicle_log` makes the log
of vehicle ``k`` as the views see it; the overview draws every vehicle's trail and marker
from ``fleet_pos`` (:mod:`standoff_mj.viz.render.decorations`).
"""

from __future__ import annotations

import numpy as np

from standoff_mj.frames import quat_from_yaw_array
from standoff_mj.sim.log import Log

__all__ = ["vehicle_count", "vehicle_log", "FLEET_RGB"]

# Trail and marker colours of vehicles 1, 2, ... (vehicle 0 keeps the views' own).
FLEET_RGB = ((1.0, 0.3, 0.8), (0.55, 1.0, 0.2), (1.0, 1.0, 1.0), (0.6, 0.4, 1.0))


def vehicle_count(log: Log) -> int:
    """Vehicles in the log (1 without ``fleet_pos``)."""
    fp = log.arrays.get("fleet_pos")
    return 1 if fp is None or fp.ndim != 3 else int(fp.shape[1])


def vehicle_log(log: Log, k: int) -> Log:
    """The log as vehicle ``k`` sees it: its state, commands, gimbal and detections in the
    ``uav_*``, ``rotor_cmd``, ``gimbal`` and detection columns.

    Vehicle 0 is ``log`` itself. For another vehicle: its attitude and rates from
    ``fleet_quat`` / ``fleet_rate``, its rotor commands and gimbal from ``fleet_rotor_cmd`` /
    ``fleet_gimbal`` and its detections from ``fleet_detections`` / ``fleet_det_ground``
    (their camera poses are not logged: the onboard view poses the camera from the
    vehicle's attitude and gimbal). A log without them (before the fleet-native columns)
    gets a level attitude facing the velocity, NaN rates, commands and gimbal (the onboard
    view then looks at the target) and no detections. ``meta["vehicle"]`` records ``k``.
    Raises ``ValueError`` naming ``k``.
    """
    n = vehicle_count(log)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < n:
        raise ValueError(f"vehicle must be an int in [0, {n}), got {k!r}")
    if k == 0:
        return log
    a = log.arrays
    arrays = dict(a)
    pos, vel = log.fleet_pos[:, k], log.fleet_vel[:, k]
    arrays["uav_pos"] = pos.copy()
    arrays["uav_vel"] = vel.copy()
    if "fleet_quat" in a:
        arrays["uav_quat"] = a["fleet_quat"][:, k].copy()
        arrays["uav_rate"] = a["fleet_rate"][:, k].copy()
    else:
        arrays["uav_quat"] = quat_from_yaw_array(np.arctan2(vel[:, 1], vel[:, 0]))
        arrays["uav_rate"] = np.full_like(log.uav_rate, np.nan)
    for name in ("gimbal", "rotor_cmd"):
        own = a.get("fleet_" + name)
        if name in a:
            arrays[name] = own[:, k].copy() if own is not None else np.full_like(a[name], np.nan)
    fd = a.get("fleet_detections")
    rows = fd[:, 0] == k if fd is not None else None
    for name in ("detections", "det_cam_pos", "det_cam_rot", "det_ground"):
        if name not in arrays:
            continue
        if rows is None:
            arrays[name] = arrays[name][:0]
        elif name == "detections":
            arrays[name] = fd[rows, 1:].copy()
        elif name == "det_ground":
            arrays[name] = a["fleet_det_ground"][rows].copy()
        else:  # not logged per vehicle: NaN (the onboard camera falls back to the pose)
            arrays[name] = np.full((int(rows.sum()), *a[name].shape[1:]), np.nan)
    if "fleet_est_pos" in arrays:
        arrays["target_est_pos"] = log.fleet_est_pos[:, k].copy()
    return Log(arrays, {**log.meta, "vehicle": int(k)})
