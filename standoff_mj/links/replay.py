"""Replay a saved run: the frames of ``log.npz`` at the log rate, through the same links.

:func:`frames_from_log` rebuilds, for each log sample, the :class:`Frame` a live observer
sees at that instant (vehicle and target truth, the estimate guidance flew on, rotor
commands, gimbal); :func:`replay` paces them to the wall clock (``speed`` x) and streams
them through the same encoders as a live run, so a live run streamed at the log rate and
its replay send the same packets. Differences the log cannot remove: a live observer runs
last in its tick, after the inner loop and the camera, while the log row is written first;
so rotor commands (rpm, throttle), gimbal and estimate may be one update newer live. Not
logged, so rebuilt as zero: the target's acceleration; NaN body rates (the kinematic
models') are sent as zero.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from standoff_mj.links.observer import Link, LinkObserver, RealTimePacer
from standoff_mj.signals import (
    Frame,
    TargetEstimate,
    TargetState,
    TrackStatus,
    VehicleState,
)
from standoff_mj.sim.log import Log

__all__ = ["REPLAY_COLUMNS", "frames_from_log", "replay"]

# The log columns a frame is made of (frames_from_log reads each of them).
REPLAY_COLUMNS = (
    "t", "uav_pos", "uav_vel", "uav_quat", "uav_rate", "target_pos", "target_vel",
    "target_yaw", "target_est_pos", "target_est_vel", "target_est_std", "track_status",
    "rotor_cmd", "gimbal",
)  # fmt: skip


def _t(row) -> tuple[float, ...]:
    return tuple(float(x) for x in row)


def frames_from_log(log: Log) -> Iterator[Frame]:
    """One :class:`Frame` per log sample, in time order (see the module docstring)."""
    n = len(log)
    a = log.arrays
    cov = np.full((6, 6), math.nan)
    zero3 = (0.0, 0.0, 0.0)
    for i in range(n):
        t = float(a["t"][i])
        rate = _t(a["uav_rate"][i])
        if not all(math.isfinite(x) for x in rate):
            rate = zero3
        vehicle = VehicleState(
            t, _t(a["uav_pos"][i]), _t(a["uav_vel"][i]), _t(a["uav_quat"][i]), rate
        )
        target = TargetState(
            t, _t(a["target_pos"][i]), _t(a["target_vel"][i]), zero3, float(a["target_yaw"][i])
        )
        est_pos = _t(a["target_est_pos"][i])
        code = a["track_status"][i]
        status = TrackStatus.from_code(int(code)) if math.isfinite(code) else TrackStatus.TRUTH
        est = TargetEstimate(
            t, est_pos, _t(a["target_est_vel"][i]), cov, _t(a["target_est_std"][i]),
            status, math.nan,
        )  # fmt: skip
        rotors = _t(a["rotor_cmd"][i])
        gimbal = _t(a["gimbal"][i])
        yield Frame(
            t,
            vehicle,
            target,
            est,
            est_pos,
            rotors if all(math.isfinite(x) for x in rotors) else None,
            gimbal if all(math.isfinite(x) for x in gimbal) else None,
        )


def replay(
    log: Log, links: Sequence[Link], speed: float = 1.0, pacer: RealTimePacer | None = None
) -> RealTimePacer:
    """Stream every frame of ``log`` through ``links`` at ``speed`` x real time; returns the
    pacer (its ``summary()`` reports simulated vs wall time and lag)."""
    hz = float(log.meta.get("log_hz", 1.0)) or 1.0
    pacer = pacer if pacer is not None else RealTimePacer(hz, speed)
    stream = LinkObserver(hz, links)
    pacer.reset()
    stream.reset()
    for frame in frames_from_log(log):
        pacer.observe(frame)
        stream.observe(frame)
    return pacer
