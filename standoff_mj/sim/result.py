"""The outcome of a run, computed in one place for the 6-DOF and the kinematic models.

:func:`finish` turns a log (and the loop's stop reason, if it stopped early) into a
:class:`Result`: metrics over the final window, status and reason (the table in
:mod:`standoff_mj.sim.status`), and the log's metadata (:func:`run_meta`).
:func:`failed` does the same for a run that raised.
"""

from __future__ import annotations

import dataclasses
import json
import signal
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from standoff_mj.sim.fleet_metrics import FleetMetrics, fleet_metrics
from standoff_mj.sim.log import Log, LogBuffer
from standoff_mj.sim.metrics import Metrics, compute_metrics, metrics_of_log
from standoff_mj.sim.status import RunStatus, exit_code, interrupt_signal, signal_name

if TYPE_CHECKING:
    from standoff_mj.config.scenario import Scenario

__all__ = ["Result", "run_meta", "finish", "failed", "empty_log", "METRICS_WINDOW_S"]

METRICS_WINDOW_S = 60.0  # the steady-state window; half the run if the run is shorter


@dataclass(frozen=True)
class Result:
    """Outcome of a run: the log, its metrics, a status and reason, wall time [s].

    status: a :class:`standoff_mj.sim.status.RunStatus` value; metrics: ``None`` if the log
    has fewer than two samples (vehicle 0's with a fleet), else over the final window of
    what was flown, an interrupted or failed run's too; fleet: the
    :class:`~standoff_mj.sim.fleet_metrics.FleetMetrics` of a fleet run (``None`` for one
    vehicle); signum: the signal that interrupted the run (``None`` otherwise); wall_time:
    the run's, from the scenario to this Result (model build and kernel compilation
    included, writing outputs not).
    """

    scenario: Scenario
    log: Log
    metrics: Metrics | None
    status: str
    reason: str
    wall_time: float
    fleet: FleetMetrics | None = None
    signum: int | None = None

    @property
    def exit_code(self) -> int:
        """Exit code of the status (:mod:`standoff_mj.sim.status`; 128 + the signal for an
        interrupted run)."""
        if self.status == RunStatus.INTERRUPTED.value and self.signum is not None:
            return 128 + self.signum
        return exit_code(self.status)


def run_meta(scenario: Scenario, *, log_hz: float, physics_dt: float, model: str) -> dict:
    """The scalars every ``log.npz`` carries (see :mod:`standoff_mj.sim.log`)."""
    g = scenario.guidance
    fleet = {}
    if scenario.vehicles.count > 1:
        v = scenario.vehicles
        fleet = {"vehicles": v.count, "coop_spacing": scenario.coop.spacing,
                 "drop_index": v.drop_index, "drop_time": v.drop_time}  # fmt: skip
    traffic = {}
    if scenario.traffic or not scenario.world.scene_cars:
        # The cars are not logged (their motion is data): a video replays them from these.

        cars = [c.to_table() for c in scenario.traffic]
        traffic = {"traffic": json.dumps(cars), "scene_cars": scenario.world.scene_cars}
    if scenario.world.building_colors:  # and the scene's paint
        traffic["building_colors"] = json.dumps([list(c) for c in scenario.world.building_colors])
    if scenario.world.street.active:  # and the drawn buildings (world.street)
        traffic["street_layout"] = json.dumps(dataclasses.asdict(scenario.world.street))
    return {
        **fleet,
        **traffic,
        "log_hz": float(log_hz),
        "physics_dt": float(physics_dt),
        "radius": g.radius,
        "height": g.height,
        "dimension": g.dimension,
        "scenario_name": scenario.name,
        "model": model,
        # The world flown in (world.scene): a video or replay renders the same scene.
        "scene": scenario.world.scene,
    }


def empty_log(scenario: Scenario, model: str) -> Log:
    """A log with no samples (a run that failed before its first sample)."""
    dt = scenario.kinematic.dt if model.startswith("kinematic") else float("nan")
    meta = run_meta(scenario, log_hz=scenario.output.log_hz, physics_dt=dt, model=model)
    return LogBuffer(0, 0).finish(meta)


def finish(
    scenario: Scenario,
    log: Log,
    t0_wall: float,
    stop: tuple[str, str] | None = None,
    metrics_log=None,
    t_end: float | None = None,
) -> Result:
    """The :class:`Result` of a run that ended by itself.

    stop: ``(status, reason)`` if the loop stopped early (crash, divergence), else the
    status comes from the metrics. metrics_log: the series to compute metrics on, if not
    ``log`` itself (the kinematic model's full-rate record). t_end: the run's end time [s]
    for the metrics window (default: the last sample's). t0_wall: ``time.perf_counter()``
    at the start.
    """
    metrics, fleet = _metrics(scenario, log, metrics_log, t_end)
    if stop is not None:
        status, reason = stop
    elif metrics is not None and metrics.converged and (fleet is None or all(fleet.converged)):
        status, reason = RunStatus.OK.value, "converged"
    else:
        status = RunStatus.NOT_CONVERGED.value
        reason = "standoff band not held over the final window"
        if fleet is not None and metrics is not None and metrics.converged:
            bad = [i for i, c in enumerate(fleet.converged) if not c]
            reason = f"UAV {', '.join(map(str, bad))}: {reason}"
    if fleet is not None and fleet.min_separation < fleet.min_separation_required:
        reason += (
            f"; WARNING: two vehicles came {fleet.min_separation:.2f} m close, below "
            f"coop.min_separation = {fleet.min_separation_required:g} m"
        )
    log.meta.update(status=status, reason=reason)
    return Result(scenario, log, metrics, status, reason, time.perf_counter() - t0_wall, fleet)


def _metrics(
    scenario: Scenario, log: Log, metrics_log=None, t_end: float | None = None
) -> tuple[Metrics | None, FleetMetrics | None]:
    """Metrics (and fleet metrics) over the final window of what ``log`` holds; ``None``
    with fewer than two samples."""
    if len(log) < 2:
        return None, None
    src = log if metrics_log is None else metrics_log
    g = scenario.guidance
    end = float(log.t[-1]) if t_end is None else float(t_end)
    window = min(METRICS_WINDOW_S, 0.5 * end)
    metrics = metrics_of_log(src, g.radius, g.height, g.dimension, window)
    fleet = _fleet(scenario, log, window) if scenario.vehicles.count > 1 else None
    return metrics, fleet


def _fleet(scenario: Scenario, log: Log, window: float) -> FleetMetrics:
    g, step = scenario.guidance, scenario.vehicles.altitude_step
    fp = log.fleet_pos

    def converged(i: int) -> bool:
        h = g.height + i * step
        m = compute_metrics(log.t, fp[:, i], log.target_pos, g.radius, h, g.dimension, window)
        return m.converged

    return fleet_metrics(scenario, log, window, converged)


def failed(scenario: Scenario, log: Log, exc: BaseException, t0_wall: float) -> Result:
    """The :class:`Result` of a run that raised ``exc`` (status ``error``, or ``interrupted``
    for a KeyboardInterrupt or :class:`~standoff_mj.sim.status.Interrupted`), keeping the
    log up to the failure and the metrics over what it holds."""
    signum = None
    if isinstance(exc, KeyboardInterrupt):
        signum = interrupt_signal(exc)
        status = RunStatus.INTERRUPTED.value
        how = "the user (Ctrl-C, SIGINT)" if signum == signal.SIGINT else signal_name(signum)
        reason = f"interrupted by {how}"
    else:
        msg = " ".join(str(exc).split())
        status = RunStatus.ERROR.value
        reason = f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__
    if len(log):
        reason += f" at t = {float(log.t[-1]):.2f} s"
    log.meta.update(status=status, reason=reason)
    metrics, fleet = _metrics(scenario, log)
    wall = time.perf_counter() - t0_wall
    return Result(scenario, log, metrics, status, reason, wall, fleet, signum)
