"""The run's log: which blocks fill it, in which order, its buffers, and what is computed
after the run.

:func:`log_sources` lists the :class:`~standoff_mj.interfaces.LogSource` s of a rollout
(vehicle 0's state, the target, setpoints, the estimate, vehicle 0's blocks that log, the
fleet columns, then every kind of block stacked over the vehicles as ``fleet_<name>``,
:mod:`standoff_mj.sim.fleet_log`); :func:`log_buffers` makes the buffers (a column
declared twice is an error). After the run: :func:`back_project` (the detections on the
target's plane), :func:`orbit_phases`, :func:`fleet_events` (the further vehicles'
detections), :func:`run_meta`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from standoff_mj.config.envelope import mean_wind_at
from standoff_mj.guidance.coordination import orbit_phase
from standoff_mj.interfaces import LogSource, Observer, TargetMotion, WorldBlock
from standoff_mj.sensing.camera import CameraIntrinsics, back_project_to_plane
from standoff_mj.signals import Detection
from standoff_mj.sim import fleet_log
from standoff_mj.sim import result as _result
from standoff_mj.sim.chain import VehicleChain
from standoff_mj.sim.log import Log, LogBuffer
from standoff_mj.sim.log_sources import (
    estimate_source,
    fleet_source,
    setpoint_source,
    target_source,
    vehicle_source,
)

__all__ = [
    "back_project",
    "failsafe_events",
    "fleet_events",
    "log_buffers",
    "log_sources",
    "orbit_phases",
    "run_meta",
]

# The kinds of a chain's blocks whose columns stack over the vehicles (fleet_<name>).
_KINDS = ("controller", "sensor", "navigator", "wind_observer", "guidance", "estimator")


def log_sources(
    chains: Sequence[VehicleChain],
    truth,
    world: Sequence[WorldBlock],
    own_world: Sequence[Sequence[WorldBlock]],
    coordinator,
) -> list[LogSource]:
    """The log's sources in column order: vehicle 0's state, the target (``truth``), vehicle
    0's setpoints and estimate; vehicle 0's blocks, the whole ``world``'s blocks and vehicle
    0's own (``own_world[0]``) and the ``coordinator`` where they are LogSources; the fleet
    columns; then each kind of block over every vehicle (``fleet_<name>``, a column vehicle
    0 already fills under another name left out)."""
    c0 = chains[0]
    out: list[LogSource] = [vehicle_source(c0), target_source(truth)]
    out += [setpoint_source(c0), estimate_source(c0)]
    first_world = own_world[0] if own_world else ()
    for block in (*(getattr(c0, k) for k in _KINDS), *world, *first_world, coordinator):
        if isinstance(block, LogSource):
            out.append(block)
    out.append(fleet_source(chains))
    taken = frozenset(out[-1].log_columns)
    per_kind = [[getattr(c, k) for c in chains] for k in _KINDS]
    if len(own_world) == len(chains):
        per_kind += [list(blocks) for blocks in zip(*own_world, strict=True)]
    for blocks in per_kind:
        st = fleet_log.stack(blocks, taken)
        if st is not None:
            out.append(st)
    return out


def log_buffers(
    sources: Sequence[LogSource],
    chains: Sequence[VehicleChain],
    n_steps: int,
    periods: dict[str, int],
) -> LogBuffer:
    """The run's buffer of every source's columns (``ValueError`` naming a column two
    blocks declare), sized for ``n_steps`` physics steps at ``periods["log"]`` with room for
    vehicle 0's detections at ``periods["sensor"]``; every further vehicle with a sensor
    gets a detections-only buffer of its own (``chain.buf``)."""
    c0 = chains[0]
    series: dict[str, tuple] = {}
    for src in sources:
        for name, shape in src.log_columns.items():
            if name in series:
                raise ValueError(f"log column {name!r} is declared by two blocks")
            series[name] = tuple(shape)
    n_det = n_steps // periods["sensor"] + 2 if c0.sensor is not None else 0
    buf = LogBuffer(n_steps // periods["log"] + 2, n_det, series)
    c0.buf = buf
    for c in chains[1:]:
        if c.sensor is not None:
            c.buf = LogBuffer(0, n_steps // periods["sensor"] + 2, {})
    return buf


def back_project(
    b: LogBuffer, target: TargetMotion, intrinsics: CameraIntrinsics, center_dz: float
) -> None:
    """Back-project every detection of ``b`` onto the target's plane at its capture time
    (the paper's raw position measurement), into ``b.det_ground`` [m, world ENU, the
    target's ground point]; ``center_dz`` [m]: the target's centre above that point."""
    for i in range(b.m):
        row = b.event_rows[i]
        t_cap = float(row[0])
        det = Detection(
            t_cap, float(row[1]), float(row[2]), float(row[3]),
            tuple(row[6:9].tolist()), tuple(row[9:18].tolist()), bool(row[5]),
        )  # fmt: skip
        z = target.state(t_cap).position_w[2] + center_dz
        g = back_project_to_plane(det, intrinsics, z)
        if g is not None:
            b.det_ground[i] = (g[0], g[1], g[2] - center_dz)


def orbit_phases(b: LogBuffer, scenario) -> None:
    """Every vehicle's orbit phase [rad] around the true target, per sample, into
    ``b.fleet_phase``; with ``guidance.wind = "observer"`` relative to the air (the mean
    wind at the flight altitude, as :func:`standoff_mj.sim.world_tasks.coordinate` flies
    it on the observer's estimate)."""
    n = b.n
    if n == 0:
        return
    s = scenario
    g = s.guidance
    rel = b.fleet_pos[:n, :, :2] - b.target_pos[:n, None, :2]
    vt = b.target_vel[:n]
    if g.wind == "observer":
        w = mean_wind_at(s.wind, g.altitude if g.dimension == 2 else g.height)
        vt = vt - np.array([w[0], w[1], 0.0])
    b.fleet_phase[:n] = orbit_phase(rel, vt, g.speed, g.direction)


def fleet_events(
    log: Log,
    chains: Sequence[VehicleChain],
    target: TargetMotion,
    intrinsics: CameraIntrinsics,
    center_dz: float,
) -> Log:
    """``log`` with the further vehicles' detections: ``fleet_detections`` (M, 7): the
    vehicle's index, then the six ``detections`` columns; ``fleet_det_ground`` (M, 3) as
    ``det_ground``. In vehicle order, each vehicle's in capture order."""
    bufs = [(c.index, c.buf) for c in chains[1:] if c.buf is not None]
    if not bufs:
        return log
    det, ground = [], []
    for i, b in bufs:
        back_project(b, target, intrinsics, center_dz)
        d = b.detections[: b.m]
        det.append(np.column_stack([np.full(len(d), float(i)), d]))
        ground.append(b.det_ground[: b.m])
    log.arrays["fleet_detections"] = np.concatenate(det).reshape(-1, 7)
    log.arrays["fleet_det_ground"] = np.concatenate(ground).reshape(-1, 3)
    return log


def run_meta(
    scenario,
    physics_dt: float,
    chains: Sequence[VehicleChain],
    observers: Sequence[Observer],
    world: Sequence[WorldBlock],
    min_separation: float,
) -> dict:
    """The log's metadata (:func:`standoff_mj.sim.result.run_meta`), with a fleet's
    ``min_separation`` [m], what the observers record (``meta()``, the offboard endpoint),
    every failsafe event and the world blocks' warnings (the vortex-ring regime)."""
    s = scenario
    meta = _result.run_meta(s, log_hz=s.output.log_hz, physics_dt=physics_dt, model="6dof")
    if len(chains) > 1:
        meta["min_separation"] = min_separation
    for ob in observers:
        more = getattr(ob, "meta", None)
        if callable(more):
            meta.update(more())
    events = failsafe_events(chains)
    if events:
        meta["failsafe_events"] = "; ".join(events)
    warnings = [w for w in (getattr(wb, "warning", None) for wb in world) if w]
    if warnings:
        meta["warnings"] = "; ".join(warnings)
    return meta


def failsafe_events(chains: Sequence[VehicleChain]) -> list[str]:
    """``"v<i> <t> s: <text>"`` for every event of every vehicle's failsafe blocks (a
    guidance or controller wrapper with ``events`` or ``disarmed_at``, down its ``inner``
    chain; :mod:`standoff_mj.faults`), in time order."""
    out = []
    for i, c in enumerate(chains):
        for block in (c.guidance, c.controller):
            while block is not None:
                own = getattr(block, "__dict__", {})
                for t, text in own.get("events", ()):
                    out.append((t, f"v{i} {t:.2f} s: {text}"))
                if own.get("disarmed_at") is not None:
                    t = own["disarmed_at"]
                    out.append((t, f"v{i} {t:.2f} s: disarmed on the ground"))
                block = own.get("inner")
    return [text for _, text in sorted(out)]
