"""The log columns the rollout itself fills: vehicle 0's state, the target truth, the
command and the estimate flown, and every vehicle's ``fleet_*`` summary (the blocks' own
columns come from the blocks, :class:`standoff_mj.interfaces.LogSource`; their vehicle
axis from :mod:`standoff_mj.sim.fleet_log`). Each is a :class:`LogSource`; the log's
layout is the concatenation of its sources' columns in the rollout's order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from standoff_mj.interfaces import LogSource, Navigator
from standoff_mj.signals import TargetState, TrackStatus, extrapolate
from standoff_mj.sim.chain import VehicleChain

__all__ = ["vehicle_source", "target_source", "setpoint_source", "estimate_source",
           "fleet_source", "nav_position"]  # fmt: skip


def vehicle_source(c0: VehicleChain) -> LogSource:
    """Vehicle 0's true state: ``t``, ``uav_pos``, ``uav_vel``, ``uav_quat``, ``uav_rate``."""

    class _Vehicle:
        log_columns = {"t": (), "uav_pos": (3,), "uav_vel": (3,), "uav_quat": (4,),
                       "uav_rate": (3,)}  # fmt: skip

        def log_row(self, t: float) -> tuple:
            st = c0.tick_state()
            return (st.t, *st.position_w, *st.velocity_w, *st.quat_wb, *st.rate_b)

    return _Vehicle()


def target_source(truth: Callable[[float], TargetState]) -> LogSource:
    """The target truth ``truth(t)``: ``target_pos``, ``target_vel``, ``target_yaw``."""

    class _Truth:
        log_columns = {"target_pos": (3,), "target_vel": (3,), "target_yaw": ()}

        def log_row(self, t: float) -> tuple:
            ts = truth(t)
            return (*ts.position_w, *ts.velocity_w, ts.yaw)

    return _Truth()


def setpoint_source(c0: VehicleChain) -> LogSource:
    """Vehicle 0's guidance command ``vel_cmd``."""

    class _Setpoint:
        log_columns = {"vel_cmd": (3,)}

        def log_row(self, t: float) -> tuple:
            return c0.vel_sp.velocity_w

    return _Setpoint()


def estimate_source(c0: VehicleChain) -> LogSource:
    """The estimate vehicle 0 flies on (its own or the shared one), at the log time."""

    class _Estimate:
        log_columns = {"target_est_pos": (3,), "target_est_vel": (3,),
                       "target_est_std": (6,), "track_status": ()}  # fmt: skip

        def log_row(self, t: float) -> tuple:
            e = c0.est if c0.shared is None else c0.shared.estimate()
            # At the log time: the constant-velocity extrapolation guidance uses.
            code = float(TrackStatus(e.status).code)
            return (*extrapolate(e, t), *e.velocity_w, *e.std, code)

    return _Estimate()


def fleet_source(chains: Sequence[VehicleChain]) -> LogSource:
    """Every vehicle's state, speed and own estimate (``fleet_*``; fleet_phase after the run)."""
    n = len(chains)
    observers = [c.wind_observer for c in chains if c.wind_observer is not None]
    # Every vehicle's wind observer (wind_observer.source = "observer"), or none.
    winds = observers if len(observers) == n else []
    navs = [c.navigator for c in chains if c.navigator is not None]
    # Every vehicle's navigator, or none. Navigators that log their own nav_pos give
    # fleet_nav_pos through the fleet's stacked columns (sim.fleet_log) instead.
    own = all(isinstance(v, LogSource) and "nav_pos" in v.log_columns for v in navs)
    navs = [nav_position(nav) for nav in navs] if len(navs) == n and not own else []

    class _Fleet:
        # fleet_phase is filled after the run (finish), from fleet_pos and the truth.
        log_columns = {"fleet_pos": (n, 3), "fleet_vel": (n, 3), "fleet_phase": (n,),
                       "fleet_speed": (n,), "fleet_est_pos": (n, 3)}  # fmt: skip
        if winds:
            log_columns["fleet_wind_est"] = (n, 3)  # [m/s, world ENU] per vehicle
        if navs:
            log_columns["fleet_nav_pos"] = (n, 3)  # [m, world ENU] per vehicle
        if n > 1:  # what a view of vehicle k needs (viz.render.fleet.vehicle_log)
            log_columns["fleet_quat"] = (n, 4)  # attitude, wxyz, body FLU -> world ENU
            log_columns["fleet_rate"] = (n, 3)  # [rad/s, body FLU]
        nan = (math.nan,) * n

        def log_row(self, t: float) -> tuple:
            pos: tuple = ()
            vel: tuple = ()
            spd: tuple = ()
            est: tuple = ()
            att: tuple = ()
            rate: tuple = ()
            for c in chains:
                st = c.tick_state()
                pos += st.position_w
                vel += st.velocity_w
                spd += (getattr(c.guidance, "speed", math.nan),)
                est += extrapolate(c.est, t)
                att += st.quat_wb
                rate += st.rate_b
            for w in winds:
                est += w.estimate
            for nav in navs:
                est += nav(t)
            if n > 1:
                est += att + rate
            return pos + vel + self.nan + spd + est

    return _Fleet()


def nav_position(nav: Navigator) -> Callable[[float], tuple[float, float, float]]:
    """``(t)`` -> the position estimate [m, world ENU] of a navigator that logs none itself
    (ours logs ``nav_pos``, carried to the log time, and is stacked instead)."""
    return lambda t: nav.estimate().position_w
