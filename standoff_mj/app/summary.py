"""The end-of-run summary the ``run`` command prints: only what is true of this run.

A run that stopped early is not judged for convergence; a run too short for the metrics
window says so; the estimate line says whether guidance flew on the EKF, on truth, or on a
cue without detections; the wall time comes with the real-time factor, both for the whole
run (one definition everywhere: from the scenario to the Result, the model's build and the
kernels' compilation included, writing the outputs not; RTF = simulated / that wall time).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from standoff_mj.app.estimate import estimate_errors, flew_on_truth
from standoff_mj.sim.result import Result
from standoff_mj.sim.status import EXIT_ARTIFACT_FAILED, RunStatus

__all__ = ["fmt", "real_time_factor", "format_summary", "outputs_text"]

_FULL_WINDOW_S = 60.0  # sim/rollout: window = min(60 s, half the flown time)


def fmt(v: float | None, unit: str = "", digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits with its unit; ``-`` if missing or not finite."""
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v:.{digits}g} {unit}".rstrip()


def real_time_factor(simulated_s: float, wall_s: float) -> float:
    """Simulated seconds per wall second (NaN without a wall time)."""
    return simulated_s / wall_s if wall_s > 0 else math.nan


def _status_name(result: Result) -> str:
    return str(getattr(result.status, "value", result.status))


def _finished(result: Result) -> bool:
    return _status_name(result) in (RunStatus.OK.value, RunStatus.NOT_CONVERGED.value)


def _convergence(result: Result, t_end: float) -> str:
    m = result.metrics
    if not _finished(result):
        return (
            f"not judged: the run stopped at t = {t_end:.1f} of {result.scenario.duration:g} s "
            f"({_status_name(result)})"
        )
    if m is None:
        return "not judged: fewer than 2 samples were logged"
    short = (
        f" (window shortened to half the run: {m.window:g} s instead of {_FULL_WINDOW_S:g} s)"
        if m.window < _FULL_WINDOW_S
        else ""
    )
    band = "the ±5 % band"
    if m.converged:
        ts = fmt(m.settling_time, "s")
        return f"yes: settled at {ts}, held {band} over the final {m.window:g} s{short}"
    if math.isfinite(m.settling_time):
        inside = t_end - m.settling_time
        return (
            f"no: inside {band} only from {fmt(m.settling_time, 's')}, {inside:.3g} s before the "
            f"end; converging needs the final {m.window:g} s{short}"
        )
    return f"no: outside {band} at the end of the run{short}"


def _estimate(result: Result) -> str:
    s, log = result.scenario, result.log
    if len(log) == 0:
        return "- (no samples: the run stopped at t = 0)"
    ekf_run = s.model != "kinematic" and s.estimation.source == "ekf"
    if flew_on_truth(log) and not ekf_run:
        return "- (guidance flew on target truth)"
    est = estimate_errors(log)
    if est.n == 0:
        return "- (no estimate samples logged)"
    n_det = len(log.detections) if "detections" in log.arrays else 0
    if n_det:
        n_acc = int((log.detections[:, 4] > 0.5).sum())
        dets = f"{n_det} detections, {n_acc} accepted"
    else:
        dets = "no detections: the estimate is the hand-off cue"
    since = f"t >= {est.horizontal_from_s:g} s"
    if est.n_horizontal < 2:  # an RMSE of one sample is one error, not a statistic
        hor = (
            f"EKF horizontal position RMSE - (it counts from {since}; the run logged "
            f"{est.n_horizontal} sample{'' if est.n_horizontal == 1 else 's'} there)"
        )
    elif math.isfinite(est.horizontal_rmse):
        n_h = est.n_horizontal
        hor = (
            f"EKF horizontal position RMSE {fmt(est.horizontal_rmse, 'm')} ({since}, {n_h} samples)"
        )
        if len(est.by_status) > 1:  # coasts or losses: their extrapolation apart from tracking
            parts = ", ".join(f"{name} {fmt(rms, 'm')}" for name, rms, _, _ in est.by_status)
            hor += f" [{parts}]"
    else:
        hor = f"EKF horizontal position RMSE - (no samples at {since})"
    return (
        f"{hor}; whole run: 3-D position RMSE {fmt(est.position_rmse, 'm')}, velocity RMSE "
        f"{fmt(est.velocity_rmse, 'm/s')} ({est.n} samples, {dets})"
    )


def outputs_text(out_dir: Path, files: Sequence[str]) -> str:
    """``DIR/  (log.npz, metrics.json, ..., 7 plots)`` from the file names under ``out_dir``."""
    top = sorted({Path(f).parts[0] for f in files})
    names = [n for n in top if not n.endswith(".png")]
    if len(names) < len(top):
        names.append(f"{len(top) - len(names)} plots")
    return f"{out_dir}/  ({', '.join(names)})"


def _exit_text(result: Result, code: int) -> str:
    if code == EXIT_ARTIFACT_FAILED:
        return f"{code} (a requested video/plot failed; the run itself: {_status_name(result)})"
    return f"{code} ({_status_name(result)})"


def format_summary(
    result: Result,
    out_dir: Path,
    paths: Mapping[str, Path],
    problems: Sequence[str],
    exit_code: int,
) -> str:
    """The one-screen end-of-run summary (the last line names the exit code)."""
    s, m, log = result.scenario, result.metrics, result.log
    t_end = float(log.t[-1]) if len(log) else 0.0
    rtf = real_time_factor(t_end, result.wall_time)
    lines = [
        f"{s.name} ({s.model}, seed {s.seed}): simulated {t_end:.1f} of {s.duration:g} s in "
        f"{result.wall_time:.2f} s wall, real-time factor {fmt(rtf)} (the whole run: model "
        "and kernels included, outputs not)"
    ]

    def add(label: str, text: str) -> None:
        lines.append(f"  {label:<11} {text}")

    add("status", f"{_status_name(result)}: {result.reason}")
    add("converged", _convergence(result, t_end))
    if m is not None:
        part = "" if _finished(result) else " of the flown part"
        add(
            "standoff",
            f"|d - R| RMS {fmt(m.standoff_rms, 'm')}, max {fmt(m.standoff_max, 'm')} "
            f"over the final {m.window:g} s{part} (R = {m.radius:g} m)",
        )
        if m.dimension == 3:
            add(
                "height",
                f"|h - H| RMS {fmt(m.height_rms, 'm')}, max {fmt(m.height_max, 'm')} "
                f"(H = {m.height:g} m)",
            )
        else:
            add("height", "- (2-D: altitude hold)")
    add("estimate", _estimate(result))
    files = [str(Path(p).relative_to(out_dir)) for p in paths.values()]
    add("outputs", outputs_text(out_dir, files))
    for note in problems:
        add("warning", note)
    add("exit", _exit_text(result, exit_code))
    return "\n".join(lines)
