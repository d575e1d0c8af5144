"""A scenario in the paper's kinematic model (point mass or unicycle): the log and the
:class:`~standoff_mj.sim.result.Result` of the 6-DOF run's layout, on target truth."""

from __future__ import annotations

import time

import numpy as np

from standoff_mj.frames import quat_from_yaw_array
from standoff_mj.guidance.coordination import PhaseCoordinator, orbit_phase
from standoff_mj.signals import TrackStatus
from standoff_mj.sim import kinematic
from standoff_mj.sim import result as _result
from standoff_mj.sim.fleet_metrics import min_pair_distance
from standoff_mj.sim.log import SERIES, LogBuffer
from standoff_mj.sim.placement import start_position, vehicle_guidance
from standoff_mj.sim.result import Result

__all__ = ["run_kinematic"]


def run_kinematic(scenario) -> Result:
    """The scenario in the paper's kinematic model (point mass or unicycle), on target truth;
    a fleet (``vehicles.count > 1``) phase-coordinated on the truth."""
    s = scenario
    t_wall = time.perf_counter()
    target = s.target.build(np.random.default_rng(s.seed).spawn(3)[2], s.duration)
    k = s.kinematic
    n_v = s.vehicles.count
    fleet = None
    if n_v > 1:
        g = s.guidance
        fleet = kinematic.simulate_fleet(
            [vehicle_guidance(s, i) for i in range(n_v)], target,
            [start_position(s, i) for i in range(n_v)],
            PhaseCoordinator(g.speed, s.coop.gain, s.coop.speed_band, s.coop.spacing,
                             g.direction),
            1.0 / s.coop.comm_rate_hz, model=k.model, heading0=s.uav.yaw, w_max=k.w_max,
            k1=k.k1, duration=s.duration, dt=k.dt,
            drop=(s.vehicles.drop_index, s.vehicles.drop_time),
        )  # fmt: skip
        klog = fleet.vehicle(0)
    elif k.model == "unicycle":
        klog = kinematic.simulate_unicycle(
            s.guidance, target, s.uav.position[:2], s.uav.yaw, k.w_max, k.k1, s.duration, k.dt
        )
    else:
        klog = kinematic.simulate_point_mass(s.guidance, target, s.uav.position, s.duration, k.dt)
    every = max(1, int(round(1.0 / (s.output.log_hz * k.dt))))
    idx = np.arange(0, len(klog.t), every)
    fleet_cols = {"fleet_pos": (n_v, 3), "fleet_vel": (n_v, 3), "fleet_phase": (n_v,),
                  "fleet_speed": (n_v,), "fleet_est_pos": (n_v, 3)}  # fmt: skip
    buf = LogBuffer(len(idx), 0, {**SERIES, **fleet_cols})
    buf.t[:] = klog.t[idx]
    buf.uav_pos[:] = klog.uav_pos[idx]
    buf.uav_vel[:] = klog.uav_vel[idx]
    buf.vel_cmd[:] = klog.uav_vel[idx]
    buf.target_pos[:] = klog.target_pos[idx]
    buf.target_vel[:] = klog.target_vel[idx]
    buf.target_est_pos[:] = klog.target_pos[idx]
    buf.target_est_vel[:] = klog.target_vel[idx]
    buf.target_yaw[:] = np.arctan2(klog.target_vel[idx, 1], klog.target_vel[idx, 0])
    buf.uav_quat[:] = quat_from_yaw_array(klog.heading[idx])
    buf.track_status[:] = TrackStatus.TRUTH.code
    if fleet is not None:
        buf.fleet_pos[:] = fleet.fleet_pos[idx]
        buf.fleet_vel[:] = fleet.fleet_vel[idx]
        buf.fleet_speed[:] = fleet.fleet_speed[idx]
    else:
        buf.fleet_pos[:] = klog.uav_pos[idx, None]
        buf.fleet_vel[:] = klog.uav_vel[idx, None]
        buf.fleet_speed[:] = s.guidance.speed
    buf.fleet_est_pos[:] = klog.target_pos[idx, None]
    g = s.guidance
    rel = buf.fleet_pos[:, :, :2] - buf.target_pos[:, None, :2]
    buf.fleet_phase[:] = orbit_phase(rel, buf.target_vel, g.speed, g.direction)
    buf.n = len(idx)
    meta = _result.run_meta(
        s, log_hz=1.0 / (every * k.dt), physics_dt=k.dt, model=f"kinematic-{k.model}"
    )
    if fleet is not None:
        meta["min_separation"] = min_pair_distance(fleet.fleet_pos)
    log = buf.finish(meta)
    # Metrics on the full-rate record, over the same window rule as the 6-DOF run.
    return _result.finish(s, log, t_wall, metrics_log=klog, t_end=s.duration)
