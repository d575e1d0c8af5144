"""One sweep task: run a scenario and turn its result into a CSV row."""

from __future__ import annotations

import dataclasses
import math
import time

from standoff_mj.app.sweep.spec import (
    Row,
    Task,
)
from standoff_mj.app.text import exc_line, one_line
from standoff_mj.config.scenario import (
    apply_overrides,
    parse_toml,
)
from standoff_mj.sim.status import RunStatus, exit_code


# ----------------------------------------------------------------------------- one task
def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def run_task(task: Task) -> Row:
    """Run one task and return its row (all values as CSV strings); never raises."""
    # Imported here: worker processes only pay for what a run needs.
    from standoff_mj.app import guarded
    from standoff_mj.app.estimate import estimate_errors

    t0 = time.perf_counter()
    row: Row = {"task_id": str(task.task_id), "point": str(task.point), "seed": str(task.seed)}
    row.update({k: v for k, v in task.params})
    try:
        overrides = [f"{k}={v}" for k, v in task.params] + [f"seed={task.seed}"]
        s = apply_overrides(parse_toml(task.base_toml, "sweep base"), overrides)
        result = guarded.run_guarded(s)
        row["status"] = str(getattr(result.status, "value", result.status))
        row["reason"] = one_line(result.reason)
        if result.metrics is not None:
            row.update({k: _cell(v) for k, v in dataclasses.asdict(result.metrics).items()})
        est = estimate_errors(result.log)
        row["ekf_hpos_rmse"] = _cell(est.horizontal_rmse)
        row["ekf_pos_rmse"] = _cell(est.position_rmse)
        row["ekf_vel_rmse"] = _cell(est.velocity_rmse)
        if s.faults:
            from standoff_mj.faults.score import score_faults

            crashed = row["status"] in (RunStatus.CRASHED.value, RunStatus.DIVERGED.value)
            sc = score_faults(result.log, s.faults[:1], s.guidance.radius, s.vehicles.count,
                              crashed)  # fmt: skip
            if sc:
                f = sc[0]
                row["fault_detect_s"] = _cell(f.time_to_detect_s)
                row["fault_recover_s"] = _cell(f.time_to_recover_s)
                row["fault_worst_m"] = _cell(f.worst_standoff_error_m)
                row["fault_survived"] = _cell(f.survived)
    except Exception as exc:  # a sweep records failures as rows; it never loses them
        row["status"] = RunStatus.ERROR.value
        row["reason"] = exc_line(exc)
    row["exit_code"] = str(exit_code(row["status"]))
    row["wall_time_s"] = _cell(time.perf_counter() - t0)
    return row
