"""Scenario checks that are legal but doomed: said at load time, and named in the outcome.

A target faster than ``guidance.target_speed_margin * guidance.speed`` is accepted by the
scenario (only ``target speed >= guidance.speed`` has no solution of eq. 29), but guidance
clips its target-speed estimate at that margin, so the UAV flies as if the target were
slower, falls behind and cannot hold the circle.

:func:`check_limits` refuses, before any work, a run whose log would not fit in memory or
on the output's disk (the estimate of :mod:`standoff_mj.sim.budget`).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

from standoff_mj.config.scenario import Scenario, ScenarioError
from standoff_mj.sim import budget
from standoff_mj.sim.result import Result
from standoff_mj.sim.status import RunStatus

__all__ = ["followable_speed", "scenario_warnings", "explain_outcome", "check_limits"]


def followable_speed(s: Scenario) -> float:
    """Fastest target speed guidance follows [m/s]: margin x UAV speed (it clips above)."""
    return s.guidance.target_speed_margin * s.guidance.speed


def _infeasible_speed(s: Scenario) -> str | None:
    vt, vmax = s.target.max_speed(), followable_speed(s)
    if vt <= vmax:
        return None
    g = s.guidance
    return (
        f"target speed {vt:g} m/s is above the {vmax:g} m/s guidance follows "
        f"(guidance.target_speed_margin {g.target_speed_margin:g} x guidance.speed "
        f"{g.speed:g} m/s)"
    )


def scenario_warnings(s: Scenario) -> list[str]:
    """Warnings (one line each) for a valid scenario that cannot do what it asks."""
    out = []
    msg = _infeasible_speed(s)
    if msg:
        out.append(
            f"target.speed: {msg}; guidance clips its target-speed estimate there, so the UAV "
            "will fall behind and the run is not expected to converge"
        )
    return out


def explain_outcome(result: Result) -> Result:
    """``result`` with a reason naming an infeasible target speed if it did not converge."""
    if result.status != RunStatus.NOT_CONVERGED:
        return result
    msg = _infeasible_speed(result.scenario)
    if not msg:
        return result
    reason = f"infeasible target speed: {msg}; {result.reason}"
    result.log.meta["reason"] = reason
    return dataclasses.replace(result, reason=reason)


def _what(s: Scenario, f: budget.Footprint) -> str:
    if s.model == "kinematic":
        v = s.vehicles.count
        return (
            f"{f.steps:,} kinematic steps at kinematic.dt = {s.kinematic.dt:g} s, "
            f"{v} vehicle{'s' if v > 1 else ''}"
        )
    return (
        f"a log of {f.log_samples:,} samples x {f.log_columns} columns at "
        f"output.log_hz = {s.output.log_hz:g} Hz"
    )


def _existing_folder(out_dir: Path) -> Path:
    """The folder the output's bytes land in: ``out_dir`` or its first existing parent."""
    p = Path(os.path.realpath(out_dir))  # through a link: its target's disk
    while not p.is_dir() and p != p.parent:
        p = p.parent
    return p


def check_limits(s: Scenario, out_dir: str | os.PathLike) -> None:
    """Refuse (:class:`ScenarioError`, bad input) a run that would not fit in the memory
    available now or on the disk of ``out_dir``; the message has the estimate."""
    f = budget.footprint(s)
    size = budget.format_bytes
    fix = "raise kinematic.dt" if s.model == "kinematic" else "lower output.log_hz"
    avail = budget.available_memory()
    if avail is not None and f.memory > budget.MEMORY_FRACTION * avail:
        raise ScenarioError(
            f"duration = {s.duration:g} s: the run would need about {size(f.memory)} of "
            f"memory ({_what(s, f)}), more than the {size(avail)} available; "
            f"shorten duration or {fix}"
        )
    folder = _existing_folder(Path(out_dir))
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return  # unknown: the write itself will tell
    if f.disk > free:
        raise ScenarioError(
            f"duration = {s.duration:g} s: log.npz could take up to {size(f.disk)} "
            f"({_what(s, f)}), more than the {size(free)} free on {folder}; "
            f"shorten duration, {fix} or choose another --out"
        )
