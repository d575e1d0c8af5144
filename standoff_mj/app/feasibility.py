"""Scenario checks that are legal but doomed: said at load time, and named in the outcome.

A target faster than ``guidance.target_speed_margin * guidance.speed`` is accepted by the
scenario (only ``target speed >= guidance.speed`` has no solution of eq. 29), but guidance
clips its target-speed estimate at that margin, so the UAV flies as if the target were
slower, falls behind and cannot hold the circle.
"""

from __future__ import annotations

import dataclasses

from standoff_mj.config.scenario import Scenario
from standoff_mj.sim.result import Result
from standoff_mj.sim.status import RunStatus

__all__ = ["followable_speed", "scenario_warnings", "explain_outcome"]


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
